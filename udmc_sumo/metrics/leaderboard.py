"""Route benchmark scoring by the CARLA leaderboard 1.0 rules: pure functions on plain data.

What is followed, and where it comes from:

* **Infraction Penalty** (IP): starts at 1.0 and is multiplied, per event, by 0.50 for a collision
  with a pedestrian, 0.60 with a vehicle, 0.65 with the static layout, 0.70 per red light run and
  0.80 per stop sign run (leaderboard 1.0 "Evaluation and metrics": the infraction penalty is a
  geometric series over the infractions; the same coefficients are the constants
  ``PENALTY_COLLISION_PEDESTRIAN`` ... ``PENALTY_STOP`` of its ``statistics_manager.py``).
* **Route Completion** (RC) [%]: the share of the route's length driven; 100 once the goal is
  reached. **Off-route driving** has no coefficient: "if an agent drives off-road, that percentage
  of the route will not be considered towards the computation of the route completion score"
  (leaderboard 1.0 docs), so the distance driven outside the route's lanes (one ``OFF_ROUTE``
  infraction per stretch, ``off_route_stretches``) is taken off RC. The
  1.0 *code* multiplies IP by (1 - off-route share) instead; DS = RC x IP is the same either way,
  only the split between RC and IS differs, and here it follows the documentation (as issue 11
  asks).
* **Driving Score** (DS) [%] = RC x IP.
* **Route end conditions** (the docs' "additional events" that stop a route): the agent is
  *blocked* (no progress along the route for 180 s of simulated time; leaderboard 1.0 tests the
  speed, below 0.1 m/s for 180 s, which a stopped ego also fails: progress also catches an ego that
  moves without getting anywhere), it *deviates* more than 30 m from the route (``InRouteTest``'s
  ``offroad_max``), or it runs past the route's *time limit* ``0.8 s/m x length + 5 s`` (1.0's
  ``route_scenario.py``: ``SECONDS_GIVEN_PER_METERS = 0.8``, ``INITIAL_SECONDS_DELAY = 5 s``;
  the docs give the 0.8 s/m factor: 4.5 km/h on average, generous for lights and queues, plus a
  few seconds to get going). The *goal* is reached past 99 % of the route within 10 m of its
  end (1.0's ``RouteCompletionTest``), so a car that stops a few metres short still completes.
* **Averages over routes**: DS, RC and IS (the mean IP) over all routes. A route whose run raised
  an exception scores 0 in all three, as the leaderboard's default ``RouteRecord`` does for a
  route that crashed, and is counted in ``n_errors``.
* **Repeated contact** with the same actor within 5 s is one collision (``CollisionTest``'s
  ``MAX_ID_TIME = 5 s``): ``merge_repeated_collisions``.
"""

from __future__ import annotations

import enum
import math
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field
from typing import Any

from udmc_sumo.checks import check_positive, check_range


class InfractionKind(enum.Enum):
    COLLISION_PEDESTRIAN = "collision_pedestrian"
    COLLISION_VEHICLE = "collision_vehicle"
    COLLISION_LAYOUT = "collision_layout"
    RED_LIGHT = "red_light"
    STOP_SIGN = "stop_sign"
    OFF_ROUTE = "off_route"
    """Driving outside the route's lanes: reduces RC by ``Infraction.distance_m``, no IP factor."""


PENALTY: dict[InfractionKind, float] = {
    InfractionKind.COLLISION_PEDESTRIAN: 0.50,
    InfractionKind.COLLISION_VEHICLE: 0.60,
    InfractionKind.COLLISION_LAYOUT: 0.65,
    InfractionKind.RED_LIGHT: 0.70,
    InfractionKind.STOP_SIGN: 0.80,
}
"""IP factor of one event of each kind (leaderboard 1.0)."""

COLLISION_KINDS = frozenset({InfractionKind.COLLISION_PEDESTRIAN,
                             InfractionKind.COLLISION_VEHICLE, InfractionKind.COLLISION_LAYOUT})


class EndReason(enum.Enum):
    GOAL = "goal"
    """Reached the end of the route."""
    BLOCKED = "blocked"
    ROUTE_DEVIATION = "route_deviation"
    TIMEOUT = "timeout"
    ERROR = "error"
    """The run raised an exception."""


@dataclass(frozen=True)
class Infraction:
    """One infraction of a route run, in the map frame."""

    kind: InfractionKind
    t: float
    """Simulated time of the event [s]."""
    x: float
    """Where it happened [m]."""
    y: float
    other: str = ""
    """Id of the other party (vehicle, pedestrian, light), '' if none."""
    distance_m: float = 0.0
    """For ``OFF_ROUTE``: the distance driven outside the route's lanes [m]; 0 otherwise."""
    detail: str = ""

    def __post_init__(self) -> None:
        if not isinstance(self.kind, InfractionKind):
            object.__setattr__(self, "kind", InfractionKind(self.kind))
        if not (math.isfinite(self.distance_m) and self.distance_m >= 0):
            raise ValueError(f"Infraction.distance_m must be a finite number >= 0, got "
                             f"{self.distance_m!r}")
        if self.distance_m > 0 and self.kind is not InfractionKind.OFF_ROUTE:
            raise ValueError(f"Infraction.distance_m is for off_route only, got "
                             f"{self.distance_m} m on {self.kind.value}")

    def as_dict(self) -> dict[str, Any]:
        return {"kind": self.kind.value, "t": self.t, "x": self.x, "y": self.y,
                "other": self.other, "distance_m": self.distance_m, "detail": self.detail}


def infraction_penalty(infractions: Iterable[Infraction]) -> float:
    """IP in [0, 1]: the product of ``PENALTY`` over the events (off-route ones have none)."""
    ip = 1.0
    for inf in infractions:
        ip *= PENALTY.get(inf.kind, 1.0)
    return ip


def route_completion(progress_m: float, length_m: float, reached_goal: bool = False,
                     off_route_m: float = 0.0) -> float:
    """RC [%] in [0, 100]: ``progress_m`` of ``length_m`` driven (100 at the goal), minus the
    share ``off_route_m`` driven outside the route's lanes."""
    if not (length_m > 0 and math.isfinite(length_m)):
        raise ValueError(f"route_completion needs a route length > 0, got {length_m!r}")
    if not (math.isfinite(progress_m) and math.isfinite(off_route_m) and off_route_m >= 0):
        raise ValueError(f"route_completion needs finite progress and off-route distance >= 0, "
                         f"got {progress_m!r} and {off_route_m!r}")
    done = 1.0 if reached_goal else min(max(progress_m / length_m, 0.0), 1.0)
    return 100.0 * max(done - off_route_m / length_m, 0.0)


def merge_repeated_collisions(infractions: Sequence[Infraction], window_s: float = 5.0
                              ) -> list[Infraction]:
    """Drop a collision with the same ``other`` within ``window_s`` [s] of the last one kept
    for it (the contact goes on, or flickers); other kinds pass unchanged; in time order."""
    last: dict[tuple[InfractionKind, str], float] = {}
    out = []
    for inf in sorted(infractions, key=lambda i: i.t):
        if inf.kind in COLLISION_KINDS and inf.other:
            key = (inf.kind, inf.other)
            if key in last and inf.t - last[key] <= window_s:
                continue
            last[key] = inf.t
        out.append(inf)
    return out


def off_route_stretches(t: Sequence[float], xy: Sequence[Sequence[float]],
                        on_route: Sequence[bool]) -> list[Infraction]:
    """One ``OFF_ROUTE`` infraction per stretch of consecutive steps off the route's lanes, its
    ``distance_m`` the path length driven in it [m] (the step into the stretch counts, the
    step back out does not), at the time [s] and place [m] it began. Leaderboard 1.0's
    ``OutsideRouteLanesTest`` sums the same distance (off the road, or on a lane the route
    does not use) and takes it off RC as a share of the route."""
    if not len(t) == len(xy) == len(on_route):
        raise ValueError(f"off_route_stretches needs as many times, points and flags, got "
                         f"{len(t)}, {len(xy)} and {len(on_route)}")
    out: list[Infraction] = []
    start: int | None = None
    dist = 0.0
    for k in range(len(t)):
        if not on_route[k]:
            if start is None:
                start, dist = k, 0.0
            if k > 0:
                dist += math.dist(xy[k - 1], xy[k])
        elif start is not None:
            out.append(_stretch(t, xy, start, dist))
            start = None
    if start is not None:
        out.append(_stretch(t, xy, start, dist))
    return out


def _stretch(t: Sequence[float], xy: Sequence[Sequence[float]], k: int, dist: float
             ) -> Infraction:
    return Infraction(InfractionKind.OFF_ROUTE, float(t[k]), float(xy[k][0]), float(xy[k][1]),
                      distance_m=dist, detail=f"{dist:.1f} m outside the route's lanes")


# ------------------------------------------------------------------------------------------
# One route
# ------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class RouteScore:
    """The leaderboard's record of one route run."""

    route_id: str
    length_m: float
    """Planned route length [m]."""
    route_completion: float
    """RC [%]."""
    infraction_penalty: float
    """IP in [0, 1]."""
    driving_score: float
    """DS = RC x IP [%]."""
    end_reason: EndReason
    infractions: tuple[Infraction, ...] = ()
    error: str = ""
    """The exception's message, for ``EndReason.ERROR``."""

    @property
    def errored(self) -> bool:
        return self.end_reason is EndReason.ERROR

    def as_dict(self) -> dict[str, Any]:
        return {"route_id": self.route_id, "length_m": self.length_m,
                "route_completion": self.route_completion,
                "infraction_penalty": self.infraction_penalty,
                "driving_score": self.driving_score, "end_reason": self.end_reason.value,
                "infractions": [i.as_dict() for i in self.infractions], "error": self.error}


def score_route(route_id: str, length_m: float, progress_m: float, end_reason: EndReason,
                infractions: Sequence[Infraction] = ()) -> RouteScore:
    """Score one finished run: RC from the progress (100 when ``end_reason`` is the goal) less
    the off-route distance, IP from the other infractions, DS = RC x IP."""
    if end_reason is EndReason.ERROR:
        raise ValueError("score_route: a run that raised is scored by error_route")
    off = sum(i.distance_m for i in infractions if i.kind is InfractionKind.OFF_ROUTE)
    rc = route_completion(progress_m, length_m, end_reason is EndReason.GOAL, off)
    ip = infraction_penalty(infractions)
    return RouteScore(route_id, length_m, rc, ip, rc * ip, end_reason, tuple(infractions))


def error_route(route_id: str, length_m: float, message: str) -> RouteScore:
    """A run that raised: 0 in DS, RC and IP (the leaderboard's empty record)."""
    return RouteScore(route_id, length_m, 0.0, 0.0, 0.0, EndReason.ERROR, (), message)


# ------------------------------------------------------------------------------------------
# End conditions
# ------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class EndConditions:
    """When a route run stops before its goal (leaderboard 1.0 values)."""

    blocked_s: float = 180.0
    """No progress along the route for this long ends it [s]."""
    min_progress_m: float = 0.5
    """Progress counts when the route position passes its best so far by this much [m]
    (position noise of a standing car does not)."""
    max_deviation_m: float = 30.0
    """Farther than this from the route ends it [m]."""
    seconds_per_m: float = 0.8
    """Time limit per metre of route [s/m]."""
    initial_delay_s: float = 5.0
    """Time limit added to every route [s]."""
    goal_share: float = 0.99
    """The goal needs this share of the route driven (``RouteCompletionTest``: 99 %)."""
    goal_distance_m: float = 10.0
    """... and the ego this close to the route's end [m] (its ``DISTANCE_THRESHOLD``)."""

    def __post_init__(self) -> None:
        check_positive(self, ("blocked_s", "min_progress_m", "max_deviation_m",
                              "seconds_per_m", "goal_distance_m"), ("initial_delay_s",))
        check_range(self, "goal_share", 0.0, 1.0)

    def time_limit(self, length_m: float) -> float:
        """Simulated time allowed for a route of ``length_m`` [m] [s]."""
        return self.seconds_per_m * length_m + self.initial_delay_s


@dataclass
class RouteEndChecker:
    """Fed each step's route position and distance from the route, says when the run ends.

    Pure: no simulator, only the numbers given; ``check`` returns None while the run goes on.
    The goal is reached as leaderboard 1.0's ``RouteCompletionTest`` has it: past
    ``goal_share`` of the route and within ``goal_distance_m`` of its end.
    """

    length_m: float
    """Route length [m]."""
    conditions: EndConditions = field(default_factory=EndConditions)
    best_progress_m: float = field(default=-math.inf, init=False)
    """Farthest route position reached so far [m]."""
    _mark_m: float = field(default=-math.inf, init=False, repr=False)
    """Route position when progress was last counted [m]."""
    _mark_t: float | None = field(default=None, init=False, repr=False)

    def __post_init__(self) -> None:
        check_positive(self, ("length_m",))

    @property
    def time_limit_s(self) -> float:
        return self.conditions.time_limit(self.length_m)

    def check(self, t: float, progress_m: float, deviation_m: float) -> EndReason | None:
        """End reason at time ``t`` [s] with the ego at route position ``progress_m`` [m],
        ``deviation_m`` [m] from the route; the goal wins over the others at the same step."""
        c = self.conditions
        if self._mark_t is None or progress_m >= self._mark_m + c.min_progress_m:
            self._mark_t, self._mark_m = t, progress_m
        self.best_progress_m = max(self.best_progress_m, progress_m)
        to_go = max(self.length_m - progress_m, 0.0)
        if (progress_m >= c.goal_share * self.length_m
                and math.hypot(to_go, deviation_m) <= c.goal_distance_m):
            return EndReason.GOAL
        if deviation_m > c.max_deviation_m:
            return EndReason.ROUTE_DEVIATION
        if t - self._mark_t >= c.blocked_s:
            return EndReason.BLOCKED
        if t > self.time_limit_s:
            return EndReason.TIMEOUT
        return None


# ------------------------------------------------------------------------------------------
# Over routes
# ------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class BenchmarkSummary:
    driving_score: float
    """Mean DS over all routes [%]."""
    route_completion: float
    """Mean RC [%]."""
    infraction_score: float
    """Mean IP, in [0, 1]."""
    n_routes: int
    n_errors: int
    """Routes whose run raised (each counted as 0)."""

    def as_dict(self) -> dict[str, Any]:
        return {"driving_score": self.driving_score, "route_completion": self.route_completion,
                "infraction_score": self.infraction_score, "n_routes": self.n_routes,
                "n_errors": self.n_errors}


def summarize(scores: Sequence[RouteScore]) -> BenchmarkSummary:
    """Averages over routes; ValueError for no routes (there is no mean of nothing)."""
    n = len(scores)
    if n == 0:
        raise ValueError("summarize needs at least one route score")
    return BenchmarkSummary(
        driving_score=sum(s.driving_score for s in scores) / n,
        route_completion=sum(s.route_completion for s in scores) / n,
        infraction_score=sum(s.infraction_penalty for s in scores) / n,
        n_routes=n, n_errors=sum(s.errored for s in scores))
