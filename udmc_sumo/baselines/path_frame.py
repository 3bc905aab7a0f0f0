"""Surrounding vehicles seen in the reference path's lane frame: where along the path, how far
to its side, how fast along it. The rule-based drivers decide on these alone."""

from __future__ import annotations

import math
from collections.abc import Iterable
from dataclasses import dataclass

from udmc_sumo.maps.reference_path import ReferencePath
from udmc_sumo.observation import Agent


@dataclass(frozen=True)
class PathAgent:
    """A vehicle in the path frame."""

    agent: Agent
    s: float
    """Path position of its centre [m]."""
    r: float
    """Lateral offset of its centre from the path, left positive [m]."""
    v_along: float
    """Its velocity along the path's heading there [m/s] (negative: oncoming)."""
    v_lateral: float
    """Its velocity across the path, left positive [m/s]."""

    def gap_ahead_of(self, s_ego: float, ego_length: float) -> float:
        """Bumper-to-bumper distance from the ego's front to this vehicle's rear [m]."""
        return self.s - s_ego - 0.5 * (ego_length + self.agent.length)

    def gap_behind(self, s_ego: float, ego_length: float) -> float:
        """Bumper-to-bumper distance from this vehicle's front to the ego's rear [m]."""
        return s_ego - self.s - 0.5 * (ego_length + self.agent.length)


def on_path(path: ReferencePath, vehicles: Iterable[Agent], s_ego: float, behind: float,
            ahead: float) -> tuple[PathAgent, ...]:
    """The vehicles whose projection lies from ``behind`` [m] before to ``ahead`` [m] after the
    ego's path position ``s_ego``, nearest the path first."""
    out = []
    window = max(behind, ahead)
    for a in vehicles:
        s, r = path.local_coordinates(a.pose[:2], s_hint=s_ego, window=window)
        if not -behind <= s - s_ego <= ahead:
            continue
        if s <= 0.0 or s >= path.end_s:
            # Beyond the path's ends the projection is the end point; the offset is not lateral.
            continue
        h = float(path.heading_at(s))
        vx, vy = float(a.velocity[0]), float(a.velocity[1])
        out.append(PathAgent(agent=a, s=s, r=r, v_along=vx * math.cos(h) + vy * math.sin(h),
                             v_lateral=-vx * math.sin(h) + vy * math.cos(h)))
    return tuple(out)


def in_corridor(agent: PathAgent, r_centre: float, half_width: float) -> bool:
    """The vehicle's body reaches into the corridor ``half_width`` [m] either side of the
    offset ``r_centre`` [m]."""
    return abs(agent.r - r_centre) < half_width + 0.5 * agent.agent.width
