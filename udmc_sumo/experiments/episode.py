"""Run one scenario with one Driver: the closed loop observe -> Driver -> Command -> SUMO step.

An episode leaves its evidence in ``out_dir``: ``steps.parquet`` (one row per control step),
``summary.json`` (one row of results), ``sumo.log`` (SUMO's own messages) and, unless
``log_scene`` is off, the whole scene (``scene_log``: every agent, the lights, the plans). They are
written even when the episode fails part-way (``end_reason = "error"``) or is ended by SIGINT or
SIGTERM (``end_reason = "interrupted"``, then ``Interrupted`` is raised with the result).
Everything that can be checked without SUMO (arguments, routes, agent placement, the output
folder) is checked before SUMO starts.
"""

from __future__ import annotations

import json
import logging
import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from udmc_sumo import __version__
from udmc_sumo.driver import Command, Driver, DriverContext, EgoMode
from udmc_sumo.experiments.provenance import provenance
from udmc_sumo.experiments.run_folder import (
    STEPS_FILE,
    SUMMARY_FILE,
    SUMO_LOG_FILE,
    check_run_folder,
    prepare_run_folder,
    write_parquet_atomic,
    write_text_atomic,
)
from udmc_sumo.experiments.run_warnings import collect_warnings
from udmc_sumo.experiments.scene_log import SceneLog
from udmc_sumo.experiments.signals import Interrupted, InterruptGuard, catch_interrupts
from udmc_sumo.maps.network import RoadNetwork
from udmc_sumo.maps.opendrive.convert import convert
from udmc_sumo.maps.routing import Route
from udmc_sumo.metrics.episode_metrics import EpisodeMetrics
from udmc_sumo.observation import AgentKind, Observation
from udmc_sumo.scenario import SEED_MAX, Scenario
from udmc_sumo.sim.ego import EGO_ID, Ego
from udmc_sumo.sim.ego_shadow import SHADOW_ID
from udmc_sumo.sim.facts import collect_facts
from udmc_sumo.sim.observe import Observer, ObserverConfig
from udmc_sumo.sim.plant import Plant, PlantConfig
from udmc_sumo.sim.scene import SceneReader
from udmc_sumo.sim.session import SessionConfig, SumoSession
from udmc_sumo.sim.traffic import Traffic, plan_agents
from udmc_sumo.vehicle import VehicleParams

log = logging.getLogger(__name__)

Progress = Callable[[float, float, float], None]
"""progress(sim_time [s], duration limit [s], distance to goal [m])"""

ObservationFilter = Callable[[Observation], Observation]
"""What the Driver is given instead of the true Observation (``sim.perturb``)."""

EndCheck = Callable[[Observation], str | None]
"""Called with each step's true Observation before the Driver: an end reason (``"goal"``,
``"blocked"`` ...) ends the episode there; None lets it go on (``experiments.route_monitor``)."""

SNAP_WARNING_M = 2.0
"""[m] a start or goal point this far from the lane it is taken on is worth a warning"""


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
    warnings: list[str] = field(default_factory=list)
    signal: str = ""
    scene: SceneLog | None = None
    plant: dict[str, Any] = field(default_factory=dict)
    first_step_wall: float | None = None
    """``perf_counter`` when the first control step began (start-up ends there)."""


def load_network(scenario: Scenario) -> RoadNetwork:
    """The scenario's network, converted from OpenDRIVE (cached) when needed."""
    path = scenario.network
    net_file = path if path.name.endswith(".net.xml") else convert(path)
    return RoadNetwork.load(net_file)


def plan_route(scenario: Scenario, network: RoadNetwork) -> Route:
    """The ego's route, checked the same way for every driver: start and goal apart."""
    ego = scenario.ego
    try:
        route = network.route((ego.start.x, ego.start.y), (ego.goal.x, ego.goal.y),
                              start_heading=ego.start_heading)
    except ValueError as exc:
        raise scenario.error("ego", str(exc)) from None
    goal_xy = route.goal_lane.position(route.goal_s, 0.0)
    apart = min(route.length_m, math.hypot(goal_xy[0] - ego.start.x, goal_xy[1] - ego.start.y))
    if apart <= scenario.goal_tolerance:
        raise scenario.error("ego.goal", f"only {apart:.1f} m from the start (route "
                             f"{route.length_m:.1f} m), within the goal tolerance of "
                             f"{scenario.goal_tolerance:g} m: nothing to drive")
    limit = min(route.start_lane.speed_limit, scenario.target_speed)
    if ego.start_speed > limit + 1e-9:
        raise scenario.error("ego.start_speed_kmh", f"{ego.start_speed * 3.6:g} km/h is above "
                             f"{limit * 3.6:.0f} km/h (the start lane's speed limit or the "
                             "target speed, whichever is lower)")
    for what, offset in (("start", route.start_offset_m), ("goal", route.goal_offset_m)):
        if offset > SNAP_WARNING_M:
            log.warning("ego.%s is %.1f m from the lane it is taken on (%s)", what, offset,
                        route.start_lane.id if what == "start" else route.goal_lane.id)
    return route


def _check_arguments(scenario: object, driver: object, seed: object,
                     max_time: object) -> None:
    """Mistakes of the caller, named at once rather than deep inside the loop."""
    if not isinstance(scenario, Scenario):
        raise TypeError(f"run_episode: scenario must be a Scenario (from load_scenario), got "
                        f"{type(scenario).__name__} {scenario!r}")
    if isinstance(driver, str) or not all(callable(getattr(driver, m, None))
                                          for m in ("reset", "step")):
        raise TypeError(f"run_episode: driver must be a Driver (e.g. make_driver({driver!r}) "
                        f"if that is its name), got {type(driver).__name__}")
    if seed is not None and (isinstance(seed, bool) or not isinstance(seed, int)
                             or not 0 <= seed <= SEED_MAX):
        raise ValueError(f"run_episode: seed must be an integer in [0, {SEED_MAX}], got {seed!r}")
    if max_time is not None and (isinstance(max_time, bool)
                                 or not isinstance(max_time, int | float)
                                 or not math.isfinite(max_time) or max_time <= 0):
        raise ValueError(f"run_episode: max_time must be a positive finite number of seconds, "
                         f"got {max_time!r}")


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
    plant: PlantConfig | None = None,
    progress: Progress | None = None,
    log_scene: bool = True,
    sumo_args: tuple[str, ...] = (),
    observation_filter: ObservationFilter | None = None,
    route: Route | None = None,
    end_check: EndCheck | None = None,
) -> EpisodeResult:
    """Run ``scenario`` with ``driver`` until the goal, a collision or the time limit.

    ``max_time`` cuts the scenario's own duration limit short (smoke tests); ``seed`` defaults to
    the scenario's. ``plant`` is the simulated ego when it is not ``vehicle`` itself (moved-mode
    drivers only; its parameter draw is seeded by ``seed`` unless it has its own). SIGINT and
    SIGTERM end the episode between two steps: its files are written and ``Interrupted``
    (carrying the result) is raised; the previous signal handlers are back when this returns.
    ``log_scene`` keeps the whole scene for the run folder (no effect without ``out_dir``);
    ``sumo_args`` are further SUMO options (``SessionConfig.extra_args``).
    ``observation_filter`` changes what the Driver sees (V2X perturbations); the metrics and the
    step log keep the true Observation. ``route`` is the ego's route when it is not the one
    from the scenario's start to its goal (a benchmark route through waypoints); ``end_check``
    may end the episode with a reason of its own (the benchmark's end conditions).
    """
    _check_arguments(scenario, driver, seed, max_time)
    seed = scenario.seed if seed is None else seed
    if out_dir is not None:
        check_run_folder(out_dir)
    wall0 = time.perf_counter()
    loop = _Loop()
    with catch_interrupts() as guard, collect_warnings() as warnings:
        try:
            network = load_network(scenario)
            scenario = scenario.in_map_frame(network.net_offset)
            route = plan_route(scenario, network) if route is None else route
            agents = plan_agents(scenario, network)
            if out_dir is not None:
                prepare_run_folder(out_dir)
        except Interrupted as exc:
            raise Interrupted(exc.signum, None) from None  # nothing of this run was written
        with guard.deferred():  # from here on, a signal ends the run with its files written
            limit = scenario.duration if max_time is None else min(max_time, scenario.duration)
            config = SessionConfig(net_file=network.path, step_length=dt, seed=seed, gui=gui,
                                   log_file=None if out_dir is None else out_dir / SUMO_LOG_FILE,
                                   extra_args=tuple(sumo_args))
            loop.metrics = EpisodeMetrics(network, route, vehicle, dt)
            loop.warnings = warnings
            ego_plant = Plant.build(plant or PlantConfig(), vehicle, dt, seed)
            if not ego_plant.config.is_ideal and driver.ego_mode is not EgoMode.MOVED:
                log.warning("the plant options have no effect: driver %s does not move the "
                            "ego by a model (SUMO drives it)", driver.name)
            loop.plant = ego_plant.describe()
            goal_xy = np.asarray(route.goal_lane.position(route.goal_s, 0.0))
            try:
                with SumoSession(config) as session:
                    ego = Ego(session, vehicle, driver.ego_mode, ego_plant, network)
                    ego.insert(route, scenario.ego.start_speed, scenario.target_speed)
                    traffic = Traffic(session, network, scenario, route, seed, agents)
                    with session.quiet():
                        traffic.populate()
                    session.step()
                    ego.on_inserted()
                    with session.quiet():
                        traffic.start_lights()
                    observer = Observer(session, network, route, ego, observer_config)
                    if log_scene and out_dir is not None:
                        loop.scene = SceneLog(SceneReader(session, ego.state), network.path, dt,
                                              session.time)
                    with guard.immediate():
                        driver.reset(DriverContext(
                            network=network, route=route, dt=dt, vehicle=vehicle,
                            target_speed=scenario.target_speed, seed=seed))
                    _closed_loop(session, ego, observer, driver, scenario, loop, goal_xy, limit,
                                 stop_on_collision, progress, guard, observation_filter,
                                 end_check)
            except Interrupted:  # raised in the driver's reset
                loop.end_reason = "interrupted"
            except BaseException as exc:
                loop.end_reason = "error"
                loop.error = f"{type(exc).__name__}: {exc}"
                _finish(scenario, driver, seed, route, loop, wall0, dt, out_dir)
                raise
            if guard.signum is not None:
                loop.signal = Interrupted(guard.signum).name
            result = _finish(scenario, driver, seed, route, loop, wall0, dt, out_dir)
    if guard.signum is not None:
        raise Interrupted(guard.signum, result)
    return result


def _closed_loop(session: SumoSession, ego: Ego, observer: Observer, driver: Driver,
                 scenario: Scenario, loop: _Loop, goal_xy: np.ndarray, limit: float,
                 stop_on_collision: bool, progress: Progress | None,
                 guard: InterruptGuard, observation_filter: ObservationFilter | None,
                 end_check: EndCheck | None) -> None:
    api = session.api
    report_every = max(1, round(0.5 / session.config.step_length))
    while True:
        if guard.requested:
            loop.end_reason = "interrupted"
            break
        obs = observer.observe()
        if math.hypot(*(obs.ego[:2] - goal_xy)) <= scenario.goal_tolerance or (
                0.0 <= obs.distance_to_goal <= scenario.goal_tolerance):
            loop.end_reason = "goal"
            break
        if obs.time >= limit - 1e-9:
            loop.end_reason = "time_limit"
            break
        if end_check is not None and (reason := end_check(obs)) is not None:
            loop.end_reason = reason
            break
        seen = obs if observation_filter is None else observation_filter(obs)
        t0 = time.perf_counter()
        if loop.first_step_wall is None:
            loop.first_step_wall = t0
        command = driver.step(seen)
        loop.step_ms.append((time.perf_counter() - t0) * 1e3)
        loop.rows.append(_row(obs, command, ego, loop.step_ms[-1]))
        if loop.scene is not None:
            loop.scene.record(obs, command)
        if loop.metrics is not None:
            cfg = loop.metrics.config
            facts = collect_facts(session, obs, leader_range=cfg.leader_range_m,
                                  cause_range=cfg.cause_range_m)
            counted = len(loop.metrics.collisions.tracker)
            loop.rows[-1].update(loop.metrics.record(obs, command, facts, loop.step_ms[-1]))
            # SUMO's own check is lane-based and misses contacts across lanes and in junctions;
            # the metrics' footprint overlap does not, and it confirms or rejects SUMO's reports.
            if stop_on_collision and (loop.rows[-1].get("contacts")
                                      or len(loop.metrics.collisions.tracker) > counted):
                loop.end_reason = "collision"
                break
        ego.apply(command.control)
        applied = ego.applied_control
        if applied is not None:  # what moved the ego: the command after the plant's actuators
            loop.rows[-1].update(a_applied=float(applied[0]), delta_applied=float(applied[1]))
        session.step()
        collided = _ego_collisions(api, obs.time + session.config.step_length)
        loop.collisions += collided
        if EGO_ID in api.simulation.getArrivedIDList() or not ego.present():
            # SUMO ends the ego's trip at the goal position of its route.
            loop.end_reason = "goal" if obs.distance_to_goal < 2 * scenario.goal_tolerance + \
                obs.ego[3] * session.config.step_length else "ego_removed"
            break
        ego.sync_from_sumo()
        if collided and stop_on_collision and loop.metrics is None:
            loop.end_reason = "collision"
            break
        if progress is not None and session.step_count % report_every == 0:
            progress(session.time, limit, obs.distance_to_goal)


def _ego_collisions(api: Any, t: float) -> list[dict[str, Any]]:
    out = []
    for c in api.simulation.getCollisions():
        if EGO_ID in (c.collider, c.victim) and SHADOW_ID not in (c.collider, c.victim):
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
        row["solver_status"] = command.solver.status
        row["solver_solve_ms"] = command.solver.solve_ms
        row["solver_prep_ms"] = command.solver.prep_ms
        row["solver_fallback"] = command.solver.fallback
    return row


def _finish(scenario: Scenario, driver: Driver, seed: int, route: Route, loop: _Loop,
            wall0: float, dt: float, out_dir: Path | None) -> EpisodeResult:
    steps = pd.DataFrame(loop.rows)
    ms = np.asarray(loop.step_ms)
    sim_time = len(loop.rows) * dt
    reached = loop.end_reason == "goal"
    summary: dict[str, Any] = {
        "scenario": scenario.name, "driver": driver.name, "seed": seed,
        "version": __version__, **provenance(scenario, driver),
        "reached_goal": reached, "end_reason": loop.end_reason,
        "travel_time_s": round(sim_time, 4) if reached else None,
        "sim_time_s": round(sim_time, 4), "steps": len(loop.rows),
        "wall_time_s": round(time.perf_counter() - wall0, 3),
        # From the call to the first control step: network, SUMO, traffic, the Driver's reset.
        "startup_s": None if loop.first_step_wall is None
        else round(loop.first_step_wall - wall0, 3),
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
    if summary.get("solver_failures"):
        log.warning("%d solver failure(s): the driver fell back to its safe control there",
                    summary["solver_failures"])
    summary["warnings"] = list(loop.warnings)
    summary["plant"] = loop.plant
    if loop.signal:
        summary["signal"] = loop.signal
    if out_dir is not None:
        # Summary last: a summary.json on disk means this run's steps and scene are there too.
        write_parquet_atomic(out_dir / STEPS_FILE, steps)
        if loop.scene is not None:
            loop.scene.write(out_dir)
        write_text_atomic(out_dir / SUMMARY_FILE,
                          json.dumps(summary, indent=2, default=str) + "\n")
    return EpisodeResult(summary=summary, steps=steps, out_dir=out_dir)
