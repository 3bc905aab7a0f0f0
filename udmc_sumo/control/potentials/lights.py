"""The traffic-light field F_TL (paper Sec. IV-A-5, eq. 23) and its tangent-continued barrier."""

from __future__ import annotations

from typing import Any

import casadi as ca

from udmc_sumo.control.potentials.config import PotentialConfig
from udmc_sumo.control.potentials.geometry import Expr, lateral_coordinate, pose


def _barrier(d: Expr, a: float, floor: float) -> Expr:
    """``a / d`` for ``d >= floor``, continued below ``floor`` by its tangent (C1, finite).

    The tangent keeps the force of the barrier at ``floor`` (``a / floor^2``) on the far side,
    so an iterate past the wall is pushed back instead of meeting the pole or the attractive
    ``-inf`` branch of ``a / d``.
    """
    d_clamped = ca.fmax(d, floor)
    return a / d_clamped - (a / floor**2) * ca.fmin(d - floor, 0.0)


def f_tl(
    ego_xy_yaw: Any,
    stop_px: Expr,
    stop_py: Expr,
    stop_phi: Expr,
    left_edge: Expr,
    right_edge: Expr,
    cfg: PotentialConfig,
    front_offset: Expr = 0.0,
) -> Expr:
    """Traffic-light field F_TL, eq. 23 (``TL_equation``), without the light-state factor ``c_TL``
    (the OCP multiplies by its 0/1 parameter).

    ``a_TL1 / d_x + a_TL2 / d_yl + a_TL2 / d_yr`` where, in the frame of the stop line's centre
    ``(stop_px, stop_py)`` and the approach direction ``stop_phi``:

    * ``d_x``: distance along ``stop_phi`` from the ego's front point (the centre moved
      ``front_offset`` [m] along the ego's heading) to the stop line, positive before it;
    * ``d_yl = left_edge - e`` and ``d_yr = e - right_edge``: distances of the ego's centre
      (lateral coordinate ``e``) to the lane's edges, given as lateral offsets
      ``left_edge > 0 > right_edge`` [m] in that frame.

    Deviation: each ``a / d`` is continued below ``tl_floor`` by its tangent (``_barrier``).
    The paper's walls are poles, and past the stop line ``a_TL1 / d_x`` turns into an attractive
    ``-inf``; here the field stays finite, C1, and keeps rising past the line and the edges.
    """
    numeric_edges = isinstance(left_edge, int | float) and isinstance(right_edge, int | float)
    if numeric_edges and not left_edge > right_edge:
        raise ValueError("left_edge must be greater than right_edge")
    x, y, yaw = pose(ego_xy_yaw)
    fx = x + front_offset * ca.cos(yaw)
    fy = y + front_offset * ca.sin(yaw)
    d_x = (stop_px - fx) * ca.cos(stop_phi) + (stop_py - fy) * ca.sin(stop_phi)
    e = lateral_coordinate(x, y, stop_px, stop_py, stop_phi)
    return (
        _barrier(d_x, cfg.a_tl1, cfg.tl_floor)
        + _barrier(left_edge - e, cfg.a_tl2, cfg.tl_floor)
        + _barrier(e - right_edge, cfg.a_tl2, cfg.tl_floor)
    )
