"""Fields of the other road users (paper Sec. IV-A-3/4): the vehicle fields F_VC (eq. 17, two
circles, eq. 18) and F_VE (eq. 19, an ellipse), the leader's F_TTC (eqs. 20-21) and the
pedestrians' F_PD (eq. 22).

Deviations from the paper, all for smoothness or finiteness and each detailed at its function:
the heading rotation and ``eps_q`` in the ellipse (``f_ve``), distance guards (``f_vc``,
``f_pd``), a smoothed positive closing speed in the TTC field (``f_ttc``).
"""

from __future__ import annotations

from typing import Any

import casadi as ca

from udmc_sumo.control.potentials.config import PotentialConfig
from udmc_sumo.control.potentials.geometry import (
    Expr,
    check_non_negative_if_numeric,
    pose,
    power,
)

_TINY = 1e-12
# Added to the ellipse field's denominator so that a zero-size ellipse (an OCP slot left at
# r_a = r_b = 0) gives 0 instead of 0/0; against the eps_q guard (>= 1e-2 (r_a r_b)^2 for real
# sizes) it changes nothing measurable.


def ego_circles(
    x: Expr, y: Expr, yaw: Expr, cfg: PotentialConfig
) -> tuple[tuple[Expr, Expr], tuple[Expr, Expr]]:
    """Front and rear circle centres of a vehicle, eq. 18 (``CalcCircleCenters``):
    ``(x, y) +- r_V (cos yaw, sin yaw)``."""
    dx, dy = cfg.r_v * ca.cos(yaw), cfg.r_v * ca.sin(yaw)
    return (x + dx, y + dy), (x - dx, y - dy)


def f_ve(
    ego_xy_yaw: Any,
    agent_x: Expr,
    agent_y: Expr,
    agent_yaw: Expr,
    cfg: PotentialConfig,
    r_a: Expr | None = None,
    r_b: Expr | None = None,
    inflate: Expr = 0.0,
) -> Expr:
    """Ellipse-wrapped vehicle field F_VE, eq. 19 (``Vehicle_PF_ellip``), summed over the ego's
    circles.

    For each ego circle centre the offset to the agent's centre is rotated into the agent's
    heading frame (longitudinal ``l``, lateral ``t``) and
    ``F = a_V (r_a r_b)^2 / ((r_a r_b)^2 (q + eps_q))^b_V`` with ``q = l^2/r_a^2 + t^2/r_b^2``,
    which is the paper's ``a_V (r_a r_b)^2 / (r_b^2 l^2 + r_a^2 t^2)^b_V`` when ``eps_q = 0``.
    It is evaluated in that division-free form, so a zero-size ellipse (``r_a = r_b = 0``, e.g.
    an unused OCP slot) gives exactly 0 rather than ``nan``.

    ``r_a``/``r_b`` default to the config's (per-agent sizes may be passed, also as symbols);
    ``inflate`` [m] widens both semi-axes, e.g. by the prediction's position uncertainty.

    Deviations: the rotation into the agent's frame (the paper's formula uses map-frame
    offsets, which only describes an agent heading along +x; the authors' code rotates), and
    ``eps_q`` (the paper's field is singular at ``q = 0``).
    """
    check_non_negative_if_numeric("r_a", r_a)
    check_non_negative_if_numeric("r_b", r_b)
    check_non_negative_if_numeric("inflate", inflate)
    ra = (cfg.r_a if r_a is None else r_a) + inflate
    rb = (cfg.r_b if r_b is None else r_b) + inflate
    ra2, rb2 = ra * ra, rb * rb
    num = ra2 * rb2
    c, s = ca.cos(agent_yaw), ca.sin(agent_yaw)
    total: Expr = 0.0
    for cx, cy in ego_circles(*pose(ego_xy_yaw), cfg):
        dx, dy = cx - agent_x, cy - agent_y
        lon = c * dx + s * dy
        lat = -s * dx + c * dy
        # (r_a r_b)^2 (q + eps_q), with q = lon^2/r_a^2 + lat^2/r_b^2, without dividing by sizes
        den = rb2 * lon * lon + ra2 * lat * lat + cfg.eps_q * num
        total = total + cfg.a_v * num / (power(den, cfg.b_v) + _TINY)
    return total


def f_vc(
    ego_xy_yaw: Any, agent_x: Expr, agent_y: Expr, agent_yaw: Expr, cfg: PotentialConfig
) -> Expr:
    """Double-circle vehicle field F_VC, eq. 17 (``Vehicle_PF``): ``a_V / (d^2 + eps_d2)^b_V``
    summed over the 2x2 pairs of ego and agent circle centres (eq. 18).

    Deviation: ``eps_d2`` guards the pole of the paper's ``a_V / d^(2 b_V)`` at coincident
    centres.
    """
    agent = ego_circles(agent_x, agent_y, agent_yaw, cfg)
    total: Expr = 0.0
    for ex, ey in ego_circles(*pose(ego_xy_yaw), cfg):
        for ax, ay in agent:
            d2 = (ex - ax) ** 2 + (ey - ay) ** 2
            total = total + cfg.a_v / power(d2 + cfg.eps_d2, cfg.b_v)
    return total


def f_ttc(
    ego_state: Any,
    lead_x: Expr,
    lead_y: Expr,
    lead_vx: Expr,
    lead_vy: Expr,
    cfg: PotentialConfig,
) -> Expr:
    """Time-to-collision field F_TTC of the leading vehicle, eqs. 20-21, without its ``F_Vl``.

    ``F_TTC = a_T (exp(b_T (t_alarm^2 - TTC^2)) - 1)`` with ``TTC^2 = d^2 / v_c^2``, ``d`` the
    ego-leader centre distance and ``v_c`` the closing speed: the ego's ``vx`` (body frame,
    ``ego_state[3]``) minus the leader's world-frame velocity ``(lead_vx, lead_vy)`` projected on
    the ego's heading ``ego_state[2]``.

    The paper's ``F_TTC`` also contains ``F_Vl``, the leader's ellipse field; the OCP adds that
    through ``f_ve`` with the other vehicles, so it is left out here to avoid counting it twice.

    Deviations: ``v_c`` is replaced by its smooth positive part
    ``v_+ = (v_c + sqrt(v_c^2 + v_eps^2)) / 2`` and the denominator by ``v_+^2 + v_eps^2``.
    The paper's ratio is singular at ``v_c = 0`` and, for a receding leader (``v_c < 0``),
    treats it like an approaching one; the authors' code switches to 0 there, a jump from about
    ``-a_T``. Here a receding or equally fast leader has a large TTC and the field tends
    smoothly to the constant ``-a_T``, which does not move the optimum (it only offsets the
    logged value; the paper keeps the ``-1`` so that large TTCs give a small negative field).
    The exponent is at most ``b_T t_alarm^2`` (``TTC^2 >= 0``), which the config bounds, so
    ``exp`` cannot overflow and needs no clip.
    """
    x, y, yaw = pose(ego_state)
    vx = ego_state[3]
    v_lead = lead_vx * ca.cos(yaw) + lead_vy * ca.sin(yaw)
    v_c = vx - v_lead
    v_eps2 = cfg.v_eps * cfg.v_eps
    v_pos = 0.5 * (v_c + ca.sqrt(v_c * v_c + v_eps2))
    ttc2 = ((x - lead_x) ** 2 + (y - lead_y) ** 2) / (v_pos * v_pos + v_eps2)
    return cfg.a_t * (ca.exp(cfg.b_t * (cfg.t_alarm**2 - ttc2)) - 1.0)


def f_pd(
    ego_xy_yaw: Any, ped_x: Expr, ped_y: Expr, cfg: PotentialConfig, inflate: Expr = 0.0
) -> Expr:
    """Pedestrian field F_PD, eq. 22 (``Pedestrian_PF``), summed over the ego's two circles:
    ``a_PD ((r_pd + inflate)^2 / (d^2 + eps_d2))^b_PD``.

    With ``r_pd = 1`` m and ``inflate = 0`` this is the paper's ``a_PD / d^(2 b_PD)`` up to the
    guard ``eps_d2`` (deviation: the paper's field is singular at the pedestrian). ``inflate``
    [m] widens the field's radius as in ``f_ve``. Which ego points the paper uses is not stated
    ("similar to F_VC"); both circles are used, as for vehicles.
    """
    check_non_negative_if_numeric("inflate", inflate)
    r = cfg.r_pd + inflate
    total: Expr = 0.0
    for ex, ey in ego_circles(*pose(ego_xy_yaw), cfg):
        d2 = (ex - ped_x) ** 2 + (ey - ped_y) ** 2
        total = total + cfg.a_pd * power(r * r / (d2 + cfg.eps_d2), cfg.b_pd)
    return total
