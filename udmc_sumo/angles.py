"""Angle helpers shared by every room (no heavy imports)."""

from __future__ import annotations

import math


def wrap_angle(a: float) -> float:
    """Angle wrapped to (-pi, pi] [rad]."""
    w = math.remainder(a, 2.0 * math.pi)
    return math.pi if w == -math.pi else w
