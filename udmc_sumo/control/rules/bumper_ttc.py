"""Bumper-to-bumper TTC: the TTC field measures from the ego's front to the leader's rear.

The paper's TTC (eq. 20) divides the centre distance by the closing speed. Between centres a
slowly closing car keeps a long TTC until the bodies nearly touch (4.7 m of car lie between the
centres), so the field "alarms" too late; between the bumpers the distance is the gap itself.
"""

from __future__ import annotations

from typing import Any

import casadi as ca
import numpy as np


def ego_front(x: Any, half_length: float) -> Any:
    """``[x, y, yaw, vx]`` of the ego's front bumper point (state ``x``, CasADi)."""
    yaw = x[2]
    return ca.vertcat(x[0] + half_length * ca.cos(yaw), x[1] + half_length * ca.sin(yaw), yaw,
                      x[3])


def leader_rear(mean: np.ndarray, length: float) -> np.ndarray:
    """Rear bumper points ``(N, 2)`` of a leader predicted at ``mean`` rows ``[x, y, yaw]``."""
    half = 0.5 * length
    return mean[:, :2] - half * np.c_[np.cos(mean[:, 2]), np.sin(mean[:, 2])]
