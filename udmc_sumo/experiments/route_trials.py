"""One route of a benchmark with one driver: the trial, its run and its leaderboard score.

``RouteTrial`` is the benchmark's counterpart of a sweep's ``Trial``: the same key, run-folder
name and record shape, so the sweep's store and executors (``trial_store``, ``trial_worker``,
``sweep``) run it unchanged. It carries the route itself (its waypoints, CARLA frame, as in a
route file), so a trial is re-planned identically in its own process and its key changes when
the route does. ``run_route`` is the run: the episode with the route's end conditions
(``route_monitor``), scored by ``metrics.leaderboard``.
"""

from __future__ import annotations

import json
import logging
import math
import re
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any, ClassVar

from udmc_sumo.driver import Driver
from udmc_sumo.experiments.trials import check_count, record_key
from udmc_sumo.maps.network import RoadNetwork
from udmc_sumo.maps.route_file import PlannedRoute, RouteSpec, RouteWaypoint
from udmc_sumo.metrics.leaderboard import EndReason, RouteScore, error_route, score_route
from udmc_sumo.scenario.model import EgoSpec, LightProgram, Point, Scenario, TrafficSpec

log = logging.getLogger(__name__)

EPISODE_KEYS = ("end_reason", "sim_time_s", "steps", "collisions", "rule_violations",
                "rule_violations_by_kind", "step_ms_mean", "solver_failures", "error")
"""What a route record keeps of the episode's summary.json (the whole one is in its run
folder)."""


@dataclass(frozen=True)
class RouteTraffic:
    """The background traffic of every route of a benchmark."""

    vehicles: int = 40
    spawn_min_m: float = 10.0
    spawn_max_m: float = 200.0
    target_speed_kmh: float = 30.0
    """The ego's cruise speed (capped by each lane's limit)."""
    pedestrians: int = 0
    """Random pedestrians on the sidewalks within the spawn range of the route's start."""

    def __post_init__(self) -> None:
        check_count(self, "vehicles")
        check_count(self, "pedestrians")
        if not (0 <= self.spawn_min_m < self.spawn_max_m and math.isfinite(self.spawn_max_m)):
            raise ValueError(f"spawn range {self.spawn_min_m:g} to {self.spawn_max_m:g} m: "
                             "needs 0 <= MIN < MAX")
        if not (0 < self.target_speed_kmh <= 200):
            raise ValueError(f"target speed must be in (0, 200] km/h, got "
                             f"{self.target_speed_kmh!r}")


@dataclass(frozen=True)
class RouteTrial:
    kind: ClassVar[str] = "route"
    town: str
    """The map: an OpenDRIVE file or a SUMO .net.xml (absolute path)."""
    route: RouteSpec
    driver: str
    options: dict[str, Any] = field(default_factory=dict)
    variant: str = ""
    seed: int = 0
    """Seeds the traffic (and anything random in the driver)."""
    traffic: RouteTraffic = field(default_factory=RouteTraffic)

    @property
    def label(self) -> str:
        return self.variant or self.driver

    def to_dict(self) -> dict[str, Any]:
        return {"kind": self.kind, **asdict(self)}

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> RouteTrial:
        data = {k: v for k, v in data.items() if k != "kind"}
        r = data["route"]
        route = RouteSpec(r["id"], r["town"], tuple(RouteWaypoint(**w) for w in r["waypoints"]))
        return cls(**{**data, "route": route, "traffic": RouteTraffic(**data["traffic"])})

    @property
    def key(self) -> str:
        return record_key(self.to_dict())

    @property
    def run_name(self) -> str:
        slug = re.sub(r"[^A-Za-z0-9_.=-]+", "_", f"{self.route.id}-{self.label}").strip("_")
        return f"{slug}-s{self.seed}-{self.key[:8]}"

    def run(self, run_dir: Path) -> dict[str, Any]:
        return run_route_trial(self, run_dir)


def route_scenario(town: Path, planned: PlannedRoute, traffic: RouteTraffic, seed: int,
                   duration_s: float, lights: tuple[LightProgram, ...] = ()) -> Scenario:
    """The episode's scenario of a route: its first and last waypoints as start and goal,
    the benchmark's traffic, ``duration_s`` as the time limit."""
    first, last = planned.waypoints[0], planned.waypoints[-1]
    start = first.lane.position(first.match.s)
    goal = last.lane.position(last.match.s)
    return Scenario(
        name=planned.id, source=town, network=town,
        target_speed=traffic.target_speed_kmh / 3.6, duration=duration_s,
        ego=EgoSpec(start=Point(float(start[0]), float(start[1])),
                    goal=Point(float(goal[0]), float(goal[1])),
                    start_heading=float(first.lane.heading_at(first.match.s))),
        description=f"benchmark route {planned.id}", seed=seed,
        traffic=TrafficSpec(count=traffic.vehicles, spawn_min=traffic.spawn_min_m,
                            spawn_max=traffic.spawn_max_m, pedestrians=traffic.pedestrians),
        lights=lights)


@dataclass
class RouteRun:
    """What ``run_route`` found: the score and the episode's summary."""

    score: RouteScore
    summary: dict[str, Any]


def run_route(town: Path, network: RoadNetwork, planned: PlannedRoute, driver: Driver,
              seed: int, traffic: RouteTraffic, out_dir: Path | None = None,
              lights: tuple[LightProgram, ...] = ()) -> RouteRun:
    """Drive ``planned`` with ``driver`` under the leaderboard's end conditions and score it.
    A collision does not end the route (the leaderboard's rule); a run that raises scores 0
    (``error_route``) with the error in the summary."""
    from udmc_sumo.experiments.episode import run_episode
    from udmc_sumo.experiments.route_monitor import END_REASONS, RouteMonitor, route_infractions

    monitor = RouteMonitor(network, planned.route)
    # A step past the monitor's own time limit: the monitor ends the run, not the scenario.
    scenario = route_scenario(town, planned, traffic, seed, monitor.time_limit_s + 1.0, lights)
    try:
        result = run_episode(scenario, driver, seed, out_dir=out_dir, route=planned.route,
                             end_check=monitor, stop_on_collision=False)
        summary = result.summary
    except Exception as exc:
        log.debug("route %s failed", planned.id, exc_info=True)
        summary = _written_summary(out_dir) or {"end_reason": "error"}
        summary["error"] = summary.get("error") or f"{type(exc).__name__}: {exc}"
        summary["end_reason"] = "error"
        return RouteRun(error_route(planned.id, planned.length_m, summary["error"]), summary)
    reason = monitor.end_reason or END_REASONS.get(summary["end_reason"], EndReason.TIMEOUT)
    infractions = route_infractions(monitor, summary.get("events", ()))
    return RouteRun(score_route(planned.id, planned.length_m, monitor.progress_m, reason,
                                infractions), summary)


def _written_summary(out_dir: Path | None) -> dict[str, Any] | None:
    from udmc_sumo.experiments.run_folder import SUMMARY_FILE

    if out_dir is None or not (out_dir / SUMMARY_FILE).is_file():
        return None
    return json.loads((out_dir / SUMMARY_FILE).read_text(encoding="utf-8"))


def run_route_trial(trial: RouteTrial, run_dir: Path) -> dict[str, Any]:
    """Plan ``trial``'s route on its town, run it and return its record."""
    from udmc_sumo.drivers import make_driver
    from udmc_sumo.maps.route_file import plan_route

    t0 = time.perf_counter()
    town = Path(trial.town)
    network = load_town(town)
    planned = plan_route(network, trial.route)
    driver = make_driver(trial.driver, **trial.options)
    run = run_route(town, network, planned, driver, trial.seed, trial.traffic, run_dir)
    errored = run.score.errored
    return {"key": trial.key, "trial": trial.to_dict(), "status": "failed" if errored else "ok",
            "failure": "error" if errored else "", "error": run.summary.get("error", ""),
            "wall_s": round(time.perf_counter() - t0, 3), "run_dir": trial.run_name,
            "score": run.score.as_dict(),
            "snap_distances_m": [round(d, 3) for d in planned.snap_distances],
            "episode": {k: run.summary.get(k) for k in EPISODE_KEYS}}


def load_town(town: Path) -> RoadNetwork:
    """The town's network, converted from OpenDRIVE (cached) when it is not a .net.xml."""
    from udmc_sumo.maps.opendrive.convert import convert

    return RoadNetwork.load(town if town.name.endswith(".net.xml") else convert(town))
