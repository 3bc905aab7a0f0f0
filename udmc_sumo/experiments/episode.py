"""Run one scenario with one Driver: the closed loop observe -> Driver -> Command -> SUMO step.

An episode leaves its evidence in ``out_dir``: ``steps.parquet`` (one row per control step),
``summary.json`` (one row of results) and ``sumo.log`` (SUMO's own messages). Both files are
written even when the episode fails part-way, with ``end_reason = "error"``.
"""

from __future__ import annotations

import json
import logging
import math
import os
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from udmc_sumo import __version__
from udmc_sumo.driver import Command, Driver, DriverContext
from udmc_sumo.maps.network import RoadNetwork
from udmc_sumo.maps.opendrive.convert import convert
from udmc_sumo.maps.routing import Route
from udmc_sumo.metrics.episode_metrics import EpisodeMetrics
from udmc_sumo.observation import AgentKind, Observation
from udmc_sumo.scenario import Scenario
from udmc_sumo.sim.ego import EGO_ID, Ego
from udmc_sumo.sim.facts import collect_facts
from udmc_sumo.sim.observe import Observer, ObserverConfig
from udmc_sumo.sim.session import SessionConfig, SumoSession
from udmc_sumo.sim.traffic import Traffic
from udmc_sumo.vehicle import VehicleParams

log = logging.getLogger(__name__)

Progress = Callable[[float, float, float], None]
"""progress(sim_time [s], duration limit [s], distance to goal [m])"""


@dataclass
class EpisodeResult:
    summary: dict[str, Any]
    steps: pd.DataFrame
    out_dir: Path | None = None

    @property
    def reached_goal(self) -> bool:
        return bool(self.summary["reached_goal"])


@dataclass
class _Loop:
    """Mutable state of a running episode."""

    rows: list[dict[str, Any]] = field(default_factory=list)
    step_ms: list[float] = field(default_factory=list)
    collisions: list[dict[str, Any]] = field(default_factory=list)
    end_reason: str = "running"
    error: str = ""
    metrics: EpisodeMetrics | None = None


def load_network(scenario: Scenario) -> RoadNetwork:
    """The scenario's network, converted from OpenDRIVE (cached) when needed."""
    path = scenario.network
    net_file = path if path.name.endswith(".net.xml") else convert(path)
    return RoadNetwork.load(net_file)


def plan_route(scenario: Scenario, network: RoadNetwork) -> Route:
    ego = scenario.ego
    try:
        return network.route((ego.start.x, ego.start.y), (ego.goal.x, ego.goal.y),
                             start_heading=ego.start_heading)
    except ValueError as exc:
        raise scenario.error("ego", str(exc)) from None


def run_episode(
    scenario: Scenario,
    driver: Driver,
    seed: int | None = None,
    *,
    out_dir: Path | None = None,
    gui: bool = False,
    dt: float = 0.05,
    max_time: float | None = None,
    stop_on_collision: bool = True,
    observer_config: ObserverConfig = ObserverConfig(),
    vehicle: VehicleParams = VehicleParams(),
    progress: Progress | None = None,
) -> EpisodeResult:
    """Run ``scenario`` with ``driver`` until the goal, a collision or the time limit.

    ``max_time`` cuts the scenario's own duration limit short (smoke tests); ``seed`` defaults to
    the scenario's.
    """
    seed = scenario.seed if seed is None else seed
    wall0 = time.perf_counter()
    network = load_network(scenario)
    scenario = scenario.in_map_frame(network.net_offset)
    route = plan_route(scenario, network)
    limit = scenario.duration if max_time is None else min(max_time, scenario.duration)
    if out_dir is not None:
        out_dir.mkdir(parents=True, exist_ok=True)
    config = SessionConfig(net_file=network.path, step_length=dt, seed=seed, gui=gui,
                           log_file=None if out_dir is None else out_dir / "sumo.log")
    loop = _Loop(metrics=EpisodeMetrics(network, route, vehicle, dt))
    goal_xy = np.asarray(route.goal_lane.position(route.goal_s, 0.0))
    try:
        with SumoSession(config) as session:
            ego = Ego(session, vehicle, driver.ego_mode)
            ego.insert(route, scenario.ego.start_speed, scenario.target_speed)
            traffic = Traffic(session, network, scenario, route, seed)
            with session.quiet():
                traffic.populate()
            session.step()
            ego.on_inserted()
            with session.quiet():
                traffic.start_lights()
            observer = Observer(session, network, route, ego, observer_config)
            driver.reset(DriverContext(network=network, route=route, dt=dt, vehicle=vehicle,
                                       target_speed=scenario.target_speed,
                                       seed=seed))
            _closed_loop(session, ego, observer, driver, scenario, loop, goal_xy, limit,
                         stop_on_collision, progress)
    except BaseException as exc:
        loop.end_reason = "error"
        loop.error = f"{type(exc).__name__}: {exc}"
        _finish(scenario, driver, seed, route, loop, wall0, dt, out_dir)
        raise
    return _finish(scenario, driver, seed, route, loop, wall0, dt, out_dir)


def _closed_loop(session: SumoSession, ego: Ego, observer: Observer, driver: Driver,
                 scenario: Scenario, loop: _Loop, goal_xy: np.ndarray, limit: float,
                 stop_on_collision: bool, progress: Progress | None) -> None:
    api = session.api
    report_every = max(1, round(0.5 / session.config.step_length))
    while True:
        obs = observer.observe()
        if math.hypot(*(obs.ego[:2] - goal_xy)) <= scenario.goal_tolerance or (
                0.0 <= obs.distance_to_goal <= scenario.goal_tolerance):
            loop.end_reason = "goal"
            break
        if obs.time >= limit - 1e-9:
            loop.end_reason = "time_limit"
            break
        t0 = time.perf_counter()
        command = driver.step(obs)
        loop.step_ms.append((time.perf_counter() - t0) * 1e3)
        loop.rows.append(_row(obs, command, ego, loop.step_ms[-1]))
        if loop.metrics is not None:
            cfg = loop.metrics.config
            facts = collect_facts(session, obs, leader_range=cfg.leader_range_m,
                                  cause_range=cfg.cause_range_m)
            loop.rows[-1].update(loop.metrics.record(obs, command, facts, loop.step_ms[-1]))
            # SUMO's own check is lane-based and misses contacts across lanes and in junctions;
            # the metrics' footprint overlap does not.
            if loop.rows[-1].get("contacts") and stop_on_collision:
                loop.end_reason = "collision"
                break
        ego.apply(command.control)
        session.step()
        collided = _ego_collisions(api, obs.time + session.config.step_length)
        loop.collisions += collided
        if EGO_ID in api.simulation.getArrivedIDList() or not ego.present():
            # SUMO ends the ego's trip at the goal position of its route.
            loop.end_reason = "goal" if obs.distance_to_goal < 2 * scenario.goal_tolerance + \
                obs.ego[3] * session.config.step_length else "ego_removed"
            break
        ego.sync_from_sumo()
        if collided and stop_on_collision:
            loop.end_reason = "collision"
            break
        if progress is not None and session.step_count % report_every == 0:
            progress(session.time, limit, obs.distance_to_goal)


def _ego_collisions(api: Any, t: float) -> list[dict[str, Any]]:
    out = []
    for c in api.simulation.getCollisions():
        if EGO_ID in (c.collider, c.victim):
            other = c.victim if c.collider == EGO_ID else c.collider
            out.append({"t": round(t, 4), "other": other, "other_type": c.victimType
                        if c.collider == EGO_ID else c.colliderType, "kind": c.type,
                        "lane": c.lane})
    return out


def _row(obs: Observation, command: Command, ego: Ego, step_ms: float) -> dict[str, Any]:
    x, y, yaw, vx, vy, om = (float(v) for v in obs.ego)
    row: dict[str, Any] = {
        "step": obs.step, "t": round(obs.time, 6), "x": x, "y": y, "yaw": yaw, "vx": vx,
        "vy": vy, "omega": om, "accel": ego.accel,
        "a_cmd": np.nan if command.control is None else float(command.control[0]),
        "delta_cmd": np.nan if command.control is None else float(command.control[1]),
        "lane_id": obs.lane.lane_id if obs.lane else "",
        "lane_offset": obs.lane.offset if obs.lane else np.nan,
        "in_junction": bool(obs.lane.in_junction) if obs.lane else False,
        "progress_m": obs.route_progress, "dist_to_goal_m": obs.distance_to_goal,
        "n_vehicles": 0, "n_persons": 0,
        "nearest_vehicle_m": np.nan, "nearest_person_m": np.nan,
        "tls_state": obs.lights[0].state.value if obs.lights else "",
        "tls_distance_m": obs.lights[0].distance if obs.lights else np.nan,
        "step_ms": step_ms,
    }
    for a in obs.agents:
        kind = "vehicle" if a.kind is AgentKind.VEHICLE else "person"
        d = math.hypot(a.pose[0] - x, a.pose[1] - y)
        row[f"n_{kind}s"] += 1
        key = f"nearest_{kind}_m"
        if not d >= row[key]:  # NaN-aware minimum
            row[key] = d
    for name, value in command.potentials.items():
        row[f"pf_{name}"] = float(value)
    if command.solver is not None:
        row["solver_success"] = command.solver.success
        row["solver_iterations"] = command.solver.iterations
    return row


def _finish(scenario: Scenario, driver: Driver, seed: int, route: Route, loop: _Loop,
            wall0: float, dt: float, out_dir: Path | None) -> EpisodeResult:
    steps = pd.DataFrame(loop.rows)
    ms = np.asarray(loop.step_ms)
    sim_time = len(loop.rows) * dt
    reached = loop.end_reason == "goal"
    summary: dict[str, Any] = {
        "scenario": scenario.name, "driver": driver.name, "seed": seed,
        "version": __version__,
        "reached_goal": reached, "end_reason": loop.end_reason,
        "travel_time_s": round(sim_time, 4) if reached else None,
        "sim_time_s": round(sim_time, 4), "steps": len(loop.rows),
        "wall_time_s": round(time.perf_counter() - wall0, 3),
        "route_length_m": round(route.length_m, 2),
        "route_edges": list(route.edges),
        "start_offset_m": round(route.start_offset_m, 3),
        "goal_offset_m": round(route.goal_offset_m, 3),
        "collisions_sumo": len({c["other"] for c in loop.collisions}),
        "collision_events": loop.collisions,
        "step_ms_mean": float(ms.mean()) if ms.size else None,
        "step_ms_max": float(ms.max()) if ms.size else None,
        "error": loop.error,
    }
    if loop.metrics is not None:
        try:
            summary.update(loop.metrics.summary(loop.collisions))
        except Exception as exc:  # the evidence must still be written, and an error not masked
            log.exception("metrics summary failed")
            summary["metrics_error"] = f"{type(exc).__name__}: {exc}"
    if out_dir is not None:
        _write_atomic(out_dir / "summary.json", json.dumps(summary, indent=2, default=str))
        tmp = out_dir / "steps.parquet.tmp"
        steps.to_parquet(tmp, index=False)
        os.replace(tmp, out_dir / "steps.parquet")
    return EpisodeResult(summary=summary, steps=steps, out_dir=out_dir)


def _write_atomic(path: Path, text: str) -> None:
    tmp = path.with_suffix(path.suffix + ".tmp")
    tmp.write_text(text + "\n", encoding="utf-8")
    os.replace(tmp, path)
