"""Shared pieces of the fields: the lane-frame coordinates of eqs. 12-14 (``cordinate transform
of rd``) and small expression helpers.

Every function here returns an expression in its inputs, which may be ``ca.SX`` or ``ca.MX``
symbols or plain floats (then the result is a float). Frames: right-handed map frame, yaw
counter-clockwise from +x, lateral coordinates positive to the left of their reference direction.
The ego state is indexable as ``[x, y, yaw, vx, ...]`` (a 6x1 ``SX``/``MX`` column of the
bicycle model, a tuple or an array), ``vx`` being body-frame.
"""

from __future__ import annotations

from typing import Any

import casadi as ca

Expr = float | ca.SX | ca.MX
"""A scalar expression: a float, or a 1x1 CasADi symbol/expression."""


def power(x: Any, p: float) -> Any:
    """``x**p`` without a ``pow`` call for the common integer exponents."""
    if p == 1:
        return x
    if p == 2:
        return x * x
    return x**p


def pose(state: Any) -> tuple[Any, Any, Any]:
    """``(x, y, yaw)`` of a state."""
    return state[0], state[1], state[2]


def check_non_negative_if_numeric(name: str, value: Any) -> None:
    """ValueError for a negative size; sizes may be NLP parameters (symbols), and only numbers
    can be checked at build time."""
    if isinstance(value, int | float) and not value >= 0:
        raise ValueError(f"{name} must be >= 0, got {value!r}")


def lateral_coordinate(x: Expr, y: Expr, px: Expr, py: Expr, phi: Expr) -> Expr:
    """Signed lateral position of ``(x, y)`` relative to the point ``(px, py)`` with tangent
    angle ``phi``, positive to the left [m].

    This is the paper's ``y^ev(x, p) - p_y^ev(p)`` (eqs. 13-14, under eq. 12 ``cordinate
    transform of rd``): the difference of the two points' lateral coordinates in the
    heading-angle-paralleled frame.
    Deviation: the paper writes that coordinate as ``p_x sin(phi) + p_y cos(phi)``, a rotation
    by ``+phi``; bringing a road of heading ``phi`` onto the x-axis is a rotation by ``-phi``,
    ``-p_x sin(phi) + p_y cos(phi)`` (the two agree only for ``phi = 0``; the authors' code uses
    the correct one).
    """
    return -(x - px) * ca.sin(phi) + (y - py) * ca.cos(phi)


def line_gap(ego_lat: Expr, line_lat: Expr, side: int) -> Expr:
    """Distance ``s_R`` from the ego to a lane line on its free side (positive = not crossed).

    ``ego_lat`` and ``line_lat`` are lateral coordinates in the same frame (see
    ``lateral_coordinate``); ``side`` is +1 for a line on the ego's left, -1 on its right
    (eq. 12, ``cordinate transform of rd``, with the line at ``p_y^ev +- w_R/2``).
    """
    if side not in (1, -1):
        raise ValueError(f"side must be +1 (left) or -1 (right), got {side!r}")
    return side * (line_lat - ego_lat)
