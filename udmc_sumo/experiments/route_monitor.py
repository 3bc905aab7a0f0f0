"""Watch a benchmark route run step by step: its end conditions and where the ego drove.

``RouteMonitor`` is the episode's ``end_check``: fed each step's true Observation, it measures
the ego's progress along the route (the route's length less SUMO's driving distance to the
goal, counted only on the route's own lanes and never beyond the distance driven: see
``progress_m``), its deviation from the route (distance from the nearest centreline of the
route's lanes, ``routing.route_lanes``: the route as SUMO has it, whatever path the driver
plans) and whether it is on the route's lanes, and asks ``metrics.leaderboard.RouteEndChecker``
whether the run ends (goal, blocked, route deviation, time limit). After the run,
``route_infractions`` turns its record and the episode's metric events into the leaderboard's
infractions.

On the route's lanes means, as leaderboard 1.0's ``OutsideRouteLanesTest`` has it, on a lane
of one of the route's roads (any lane of a route edge: a lane change is not off the route), or
inside a junction, where that test does not judge lanes (SUMO's junction lanes overlap, and the
lane it names for a car moved by position is often another turn's). That test finds the lane by
position; SUMO's lane for the moved ego is not always it: on the seam where a lane meets a
junction it may name no lane, or a lane of the opposite road 4 m away, for a step. So a centre
within half a lane's width of a route lane's centreline is on the route whatever SUMO names.
Off every lane (the centre on no lane SUMO knows, on no route lane and in no junction's area)
is off the route too.
A wrong turn is judged where it leads: on a road of no route edge, or 30 m from the route
(``RouteEndChecker``'s deviation).
"""

from __future__ import annotations

import bisect
import math
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from scipy.spatial import cKDTree

from udmc_sumo.maps.network import RoadNetwork
from udmc_sumo.maps.routing import Route, route_lanes
from udmc_sumo.metrics.leaderboard import (
    EndConditions,
    EndReason,
    Infraction,
    InfractionKind,
    RouteEndChecker,
    merge_repeated_collisions,
    off_route_stretches,
)
from udmc_sumo.observation import Observation

PROGRESS_PER_M = 1.1
PROGRESS_SLACK_M = 10.0
"""The route position may run ahead of the distance driven by this factor and slack [m]:
SUMO's lane lengths are not the geometry's (up to 3.4 % and 16.5 m more at the goal over 472
goal runs in four towns)."""

CENTRELINE_STEP_M = 1.0
"""Spacing of the points the deviation from the route is measured to [m]."""

END_REASONS = {"goal": EndReason.GOAL, "blocked": EndReason.BLOCKED,
               "route_deviation": EndReason.ROUTE_DEVIATION, "timeout": EndReason.TIMEOUT,
               "time_limit": EndReason.TIMEOUT, "error": EndReason.ERROR}
"""Episode end reasons -> the leaderboard's. Others (``collision``, ``ego_removed``,
``interrupted``) end a route like a time-out: the run stopped short of the goal."""

COLLISION_KIND = {"vehicle": InfractionKind.COLLISION_VEHICLE,
                  "person": InfractionKind.COLLISION_PEDESTRIAN}
"""A metrics collision event's ``other_kind`` -> its infraction (others: a vehicle)."""


@dataclass
class RouteMonitor:
    """The benchmark's ``end_check`` for one route (see the module docstring)."""

    network: RoadNetwork
    route: Route
    conditions: EndConditions = field(default_factory=EndConditions)
    t: list[float] = field(default_factory=list, init=False)
    xy: list[tuple[float, float]] = field(default_factory=list, init=False)
    on_route: list[bool] = field(default_factory=list, init=False)
    deviation_m: list[float] = field(default_factory=list, init=False)
    end_reason: EndReason | None = field(default=None, init=False)

    def __post_init__(self) -> None:
        self.checker = RouteEndChecker(self.route.length_m, self.conditions)
        self.edges = frozenset(self.route.edges)
        self._lane_ids = route_lanes(self.network, self.route)
        self._counted = self._lane_ids | {self.route.start_lane.id}  # a start in a junction
        self._progress = 0.0
        self._odometer = 0.0
        self._base: float | None = None
        lanes = [self.network.lanes[i] for i in sorted(self._lane_ids)]
        samples = [ln.positions(np.linspace(0.0, ln.length, max(
            2, math.ceil(ln.length / CENTRELINE_STEP_M) + 1))) for ln in lanes]
        self._centrelines = cKDTree(np.vstack(samples))
        self._half_widths = np.concatenate([np.full(len(p), 0.5 * ln.width)
                                            for p, ln in zip(samples, lanes, strict=True)])

    @property
    def progress_m(self) -> float:
        """Farthest route position reached [m] (0 before the first step).

        SUMO's distance to the goal is along SUMO's route of the moment, and on a lane off the
        route that route is planned anew: into the wrong link of its first junction, the ego
        was 297 m nearer the goal by SUMO's new route, and a run that drove 2 m scored RC 69.5
        (Town10HD seed-2500 route 13). So, as the leaderboard counts route points passed in
        order, the position counts only on the route's own lanes, and never runs more than
        the distance driven (``PROGRESS_PER_M``, ``PROGRESS_SLACK_M``) past the first step's."""
        return max(self.checker.best_progress_m, 0.0)

    def _route_position(self, obs: Observation, x: float, y: float) -> float:
        if self.xy:
            self._odometer += math.hypot(x - self.xy[-1][0], y - self.xy[-1][1])
        if (obs.lane is None or obs.lane.lane_id not in self._counted
                or not math.isfinite(obs.distance_to_goal)):
            return self._progress
        sumo = self.route.length_m - obs.distance_to_goal
        if self._base is None:
            self._base = sumo
        self._progress = max(self._progress,
                             min(sumo, self._base + PROGRESS_PER_M * self._odometer
                                 + PROGRESS_SLACK_M))
        return self._progress

    @property
    def time_limit_s(self) -> float:
        return self.checker.time_limit_s

    def __call__(self, obs: Observation) -> str | None:
        x, y = float(obs.ego[0]), float(obs.ego[1])
        dist, nearest = self._centrelines.query((x, y))
        deviation = float(dist)
        progress = self._route_position(obs, x, y)
        self.t.append(float(obs.time))
        self.xy.append((x, y))
        self.on_route.append(deviation <= self._half_widths[nearest]
                             or (obs.lane is not None and (obs.lane.in_junction
                                                           or obs.lane.edge_id in self.edges))
                             or (obs.lane is None
                                 and self.network.junction_at((x, y)) is not None))
        self.deviation_m.append(deviation)
        reason = self.checker.check(obs.time, progress, deviation)
        if reason is None:
            return None
        self.end_reason = reason
        return reason.value


def route_infractions(monitor: RouteMonitor, events: Iterable[Mapping[str, Any]]
                      ) -> list[Infraction]:
    """The leaderboard's infractions of a run: collisions (repeated contact with one actor
    within 5 s merged), red lights run, layout contact and off-route stretches.

    SUMO has no static layout (walls, poles, kerbs); the ego's centre off every lane and
    junction (the metrics' ``off_road`` event) is where a car in a town would hit it, so each
    such event counts as a collision with the layout. Stop signs are not judged: netconvert
    gives CARLA's towns no stop-controlled links.
    """
    out: list[Infraction] = []
    for e in events:
        kind, t = e.get("kind"), float(e.get("t", 0.0))
        x, y = _where(monitor, t)
        if kind == "collision":
            other_kind = str(e.get("other_kind", "")) or "vehicle"
            out.append(Infraction(COLLISION_KIND.get(other_kind,
                                                     InfractionKind.COLLISION_VEHICLE),
                                  t, x, y, other=str(e.get("other", "")),
                                  detail=f"with {other_kind} {e.get('other', '')}"))
        elif kind == "red_light":
            out.append(Infraction(InfractionKind.RED_LIGHT, t, x, y,
                                  other=str(e.get("other", "")), detail="red light run"))
        elif kind == "off_road":
            out.append(Infraction(InfractionKind.COLLISION_LAYOUT, t, x, y,
                                  detail="centre off the road"))
    out = merge_repeated_collisions(out)
    out += off_route_stretches(monitor.t, monitor.xy, monitor.on_route)
    return sorted(out, key=lambda i: i.t)


def _where(monitor: RouteMonitor, t: float) -> tuple[float, float]:
    """The ego's position at time ``t`` [s] of the run (the nearest recorded step)."""
    if not monitor.t:
        return (math.nan, math.nan)
    k = min(bisect.bisect_left(monitor.t, t), len(monitor.t) - 1)
    return monitor.xy[k]
