"""Curve speed cap: the reference speed of each horizon point is at most sqrt(a_lat / |kappa|).

The paper's reference speed is the target speed; the OCP alone slows for a curve, when the
tracking and lane fields make it, which on the 0.5 s horizon comes late. Capping the desired
speed with the lateral acceleration ``a_lat_max`` of the speed profile slows the ego before a
curve or a turn instead of in it. The switch acts on the speed the tracking term asks for; the
speed profile that spaces the reference points keeps its own curve limit.
"""

from __future__ import annotations

import numpy as np


def curve_speed(kappa: np.ndarray, a_lat_max: float) -> np.ndarray:
    """Speed at which curvature ``kappa`` [1/m] gives lateral acceleration ``a_lat_max``
    [m/s^2]; infinite on straight pieces [m/s]."""
    with np.errstate(divide="ignore"):
        return np.sqrt(a_lat_max / np.abs(kappa))
