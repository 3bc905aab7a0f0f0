"""Pedestrian stop line: the ego stops before a pedestrian who is, or soon will be, on its path.

The paper has only F_PD (eq. 22), felt over the 0.5 s horizon, which made the ego swerve round
people on a crosswalk at speed. Here a pedestrian whose position, or straight-line walk over
``lookahead``, comes within the lane plus ``corridor`` of the path ahead puts a virtual stop line
``gap`` before their crossing point: the TL field switches on there and the reference stops, as
for a red light. Once the ego can no longer stop before that line, F_PD keeps the distance.
"""

from __future__ import annotations

import math
from collections.abc import Iterable
from dataclasses import dataclass

import numpy as np

from udmc_sumo.checks import check_positive
from udmc_sumo.maps.reference_path import ReferencePath
from udmc_sumo.observation import Agent


@dataclass(frozen=True)
class PedestrianStopConfig:
    corridor: float = 1.5
    """A pedestrian within this distance of the ego's lane (beside the lane's half width), or
    predicted there within ``lookahead``, makes the ego stop before it [m]."""
    lookahead: float = 2.0
    """How far ahead a pedestrian's walk is extrapolated [s]."""
    gap: float = 2.0
    """Distance kept between the ego's front and the pedestrian's crossing point [m]."""

    def __post_init__(self) -> None:
        check_positive(self, ("lookahead", "gap"), ("corridor",))


@dataclass(frozen=True)
class PedestrianStop:
    line_s: float
    """Path position of the virtual stop line [m]."""
    stop_s: float
    """Path position where the ego's centre stops [m]."""


def pedestrian_stop(path: ReferencePath, persons: Iterable[Agent], ego_xy: np.ndarray,
                    s0: float, half_width: float, radius: float, half_length: float,
                    stop_margin: float, config: PedestrianStopConfig) -> PedestrianStop | None:
    """The stop before the nearest pedestrian on the path ahead of the ego (path position
    ``s0``, lane half width ``half_width`` [m]), among those within ``radius`` [m]; ``None``
    when there is none, or when it is too late to stop before them."""
    half = half_width + config.corridor
    best: float | None = None
    for a in persons:
        if math.hypot(a.pose[0] - ego_xy[0], a.pose[1] - ego_xy[1]) > radius:
            continue
        for t in (0.0, 0.5 * config.lookahead, config.lookahead):
            xy = a.pose[:2] + t * a.velocity
            sp, dp = path.local_coordinates(xy, s_hint=s0, window=radius)
            if abs(dp) < half and sp > s0 and (best is None or sp < best):
                best = sp
    if best is None:
        return None
    line_s = best - config.gap
    if line_s - half_length <= s0:
        return None  # too late to stop before them: F_PD must keep the distance
    return PedestrianStop(line_s=line_s, stop_s=line_s - half_length - stop_margin)
