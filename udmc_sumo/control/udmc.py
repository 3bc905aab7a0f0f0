"""``UDMCDriver``: Observation -> one OCP solve -> Command (paper Sec. IV).

Each step reads as: observe (the ego on the reference path, projected once), predict (the
nearest vehicles and pedestrians, in fixed masked slots), choose the stop (a red light, or a
virtual stop line before a pedestrian or a junction the ego must give way at), fill the OCP's
parameters (the horizon's reference from the smoothed global path, the lane lines of every
horizon step with the virtual fields in junctions and turning lanes, the agents, the leader for
the TTC field, the light), solve warm-started from the shifted previous solution, and fall back
to the shifted previous plan (or, without one, to braking along the lane) when the solver fails.
The rules that are not in the paper are switched in ``UdmcConfig.rules`` (``control.rules``).
"""

from __future__ import annotations

import logging
import math
import time
from dataclasses import dataclass, replace
from typing import TYPE_CHECKING

import numpy as np

from udmc_sumo.angles import wrap_angle
from udmc_sumo.control.actuators import ActuatorEstimate
from udmc_sumo.control.agent_filter import AgentFilterConfig, AgentTracker
from udmc_sumo.control.agent_slots import (
    PredictedAgents,
    fill_agent_slots,
    leader_index,
    nearest,
    predict_agents,
)
from udmc_sumo.control.horizon_lines import horizon_lane_lines
from udmc_sumo.control.ocp import UdmcOcp, shift_guess
from udmc_sumo.control.reference import speed_profile
from udmc_sumo.control.rules.curve_speed_cap import curve_speed
from udmc_sumo.control.rules.followers import is_follower
from udmc_sumo.control.rules.junction_approach import lock_approach
from udmc_sumo.control.rules.lane_adoption import LaneAdoption
from udmc_sumo.control.rules.lane_change_gap import (
    LaneChangeGate,
    LaneEndStop,
    held_lines,
    held_reference,
)
from udmc_sumo.control.rules.line_relief import relieve_for_body, relieve_lines
from udmc_sumo.control.rules.pedestrian_stop import pedestrian_stop
from udmc_sumo.control.rules.red_light_stop import red_light_stop_s
from udmc_sumo.control.rules.replan import path_from_here, path_from_lane
from udmc_sumo.control.rules.right_of_way import JunctionYield
from udmc_sumo.control.rules.standing_vehicle_stop import keep_lane, standing_vehicle_line
from udmc_sumo.control.stops import (
    Stop,
    light_to_stop_for,
    nearest_stop,
    queue_light_line,
    virtual_stop_line,
)
from udmc_sumo.control.udmc_config import UdmcConfig
from udmc_sumo.driver import Command, DriverContext, EgoMode, SolverStats
from udmc_sumo.maps.lane_graph import LaneGraph
from udmc_sumo.maps.lane_lines import LaneLineConfig
from udmc_sumo.maps.reference_path import ReferencePath
from udmc_sumo.observation import Observation
from udmc_sumo.vehicle import rollout_numpy

if TYPE_CHECKING:
    from udmc_sumo.prediction import Predictor

log = logging.getLogger(__name__)

_NO_TURN_LOCK = LaneLineConfig(turn_lookahead=0.0, pass_room=0.0)
"""Lane lines without the lock before a turn or a solid line (for an ego out of the path's
lane: it comes back over the line while it is crossable)."""

PURSUIT_POINT = 3
"""The braking fallback steers towards this reference point of the horizon (pure pursuit)."""
PURSUIT_MIN_LOOKAHEAD_M = 1.0
"""Pure pursuit's look-ahead distance is at least this [m]."""
STANDSTILL_SPEED = 0.1
"""Below this speed the braking fallback stops braking (the ego stands) [m/s]."""


@dataclass(frozen=True)
class PathPose:
    """The ego on the reference path, found once per step."""

    s: float
    """Path position [m]."""
    r: float
    """Lateral offset, left positive [m]."""
    half_width: float
    """Half the width of the lane the path runs on there [m]."""


class UDMCDriver:
    name = "udmc"
    ego_mode = EgoMode.MOVED

    def __init__(self, config: UdmcConfig | None = None) -> None:
        self.config = config if config is not None else UdmcConfig()
        self.ocp: UdmcOcp | None = None
        self.predictors: dict[str, Predictor] = {}
        self.last_split_ms: dict[str, float] = {}
        self.tracker: AgentTracker | None = None

    # -- set-up -------------------------------------------------------------------------------
    def reset(self, context: DriverContext) -> None:
        from udmc_sumo.prediction import make_predictor

        self.context = context
        cfg = self.config
        ocp = self.ocp
        if (ocp is None or ocp.config != cfg.ocp or ocp.vehicle != context.vehicle
                or ocp.rules != cfg.rules or ocp.dt != context.dt):
            self.ocp = UdmcOcp(cfg.ocp, context.vehicle, cfg.rules, context.dt)
        self.predictors = {kind: make_predictor(cfg.predictor, kind)
                           for kind in ("vehicle", "pedestrian")}
        self._graph = LaneGraph.build(context.network)
        adoption = cfg.rules.lane_adoption
        self.adoption = None if adoption is None else LaneAdoption(context.network, adoption)
        self._follow(ReferencePath.from_route(context.network, context.route, graph=self._graph))
        self._plan_x: np.ndarray | None = None
        self._plan_u: np.ndarray | None = None
        self._lam_g: np.ndarray | None = None
        self._since_success = 0
        self._u_prev = np.zeros(2)
        # The applied control is not observed: the commands through the modelled lag.
        self._applied = ActuatorEstimate(cfg.ocp.actuator_lag, context.dt)
        self.v_max = context.target_speed * cfg.speed_margin
        self.tracker = (AgentTracker(AgentFilterConfig(
            position_sd=cfg.agent_position_sd, speed_sd=cfg.agent_speed_sd,
            latency_steps=cfg.agent_latency_steps), context.dt) if cfg.track_agents else None)

    def _follow(self, path: ReferencePath) -> None:
        """Take ``path`` as the reference, with the rules that read it."""
        net, rules = self.context.network, self.config.rules
        self.path = path
        row, gap = rules.right_of_way, rules.lane_change_gap
        self.junctions = None if row is None else JunctionYield(path, net, row)
        self.lane_gate = None if gap is None else LaneChangeGate(path, net, gap)
        self._s: float | None = None
        self._yellow_stop: str | None = None
        """The light showing yellow the ego stops for (``stops.light_to_stop_for``)."""
        if self.adoption is not None:
            self.adoption.reset()

    # -- one step -----------------------------------------------------------------------------
    def step(self, obs: Observation) -> Command:
        if self.ocp is None:
            raise RuntimeError("UDMCDriver: reset() first")
        t0 = time.perf_counter()
        if self.tracker is not None:
            obs = replace(obs, agents=self.tracker.update(obs.agents, obs.time))
        stuck = None if self.lane_gate is None else self.lane_gate.stuck_on(obs.time)
        if stuck is not None:  # held long at a lane's end: is the change needed at all?
            path = path_from_lane(self._graph, self.context.route, stuck, obs.ego[:2])
            if path is None and self.lane_gate.past_end(  # type: ignore[union-attr]
                    stuck, obs.ego, 0.5 * self.context.vehicle.length):
                path = path_from_here(self._graph, self.context.route, stuck, obs.ego)
            if path is not None:
                log.info("t=%.2f s: held on %s, planning again from it", obs.time, stuck.id)
                self._follow(path)
        pose = self._observe(obs)
        if self._adopt_lane(obs, pose):
            pose = self._observe(obs)
        agents = self._predict(obs, pose)
        t1 = time.perf_counter()
        lane_end = None if self.lane_gate is None else self.lane_gate.lane_end_stop(
            obs.ego, pose.s, 0.5 * self.context.vehicle.length)
        stop = self._choose_stop(obs, pose, lane_end)
        values = self._fill(obs, pose, agents, stop, lane_end)
        params = self.ocp.layout.pack(values)
        x_guess, u_guess = self._guess(obs.ego, values["ref"])
        t2 = time.perf_counter()
        prep_ms = (t2 - t0) * 1e3
        # Kept for shadow solves of other solver configurations on identical inputs (benchmarks).
        self.last_params, self.last_guess = params, (x_guess, u_guess)
        res = self.ocp.solve(params, x_guess, u_guess, self.v_max, self._lam_g)
        t3 = time.perf_counter()
        if res.success:
            self._plan_x, self._plan_u, self._lam_g = res.x, res.u, res.lam_g
            self._since_success = 0
            control, planned = res.u[0], res.x
        else:
            self._lam_g = None
            control, planned = self._fallback(obs.ego, values["ref"])
        t4 = time.perf_counter()
        # Where this step's time went [ms] (the benchmarks read it): prediction (the path pose
        # included), the rest of the preparation, the solve (with its cost-term evaluation and
        # any retry) and the fallback.
        self.last_split_ms = {"predict": (t1 - t0) * 1e3, "prepare": (t2 - t1) * 1e3,
                              "solve": (t3 - t2) * 1e3, "fallback": (t4 - t3) * 1e3}
        self._u_prev = np.asarray(control, dtype=float)
        self._applied.update(self._u_prev)
        return Command(
            control=self._u_prev.copy(), planned_states=planned, predictions=agents.means(),
            potentials=res.terms,
            solver=SolverStats(status=res.status, success=res.success,
                               iterations=res.iterations, solve_ms=res.solve_ms,
                               prep_ms=prep_ms, fallback=not res.success),
        )

    def _adopt_lane(self, obs: Observation, pose: PathPose) -> bool:
        """``rules.lane_adoption``: the path planned again from the lane beside it that the
        ego has settled on; not while the path's own lane change is under way. Replanned?"""
        if self.adoption is None:
            return False
        if self.lane_gate is not None and self.lane_gate.busy(obs.ego, pose.s):
            self.adoption.reset()
            return False
        path = self.adoption.new_path(obs.time, self.path, obs.ego, pose.s, self._graph,
                                      self.context.route)
        if path is None:
            return False
        log.info("t=%.2f s: settled beside the path, planning again from %s", obs.time,
                 path.lane_at(0.0).id)
        self._follow(path)
        return True

    def _observe(self, obs: Observation) -> PathPose:
        s, r = self.path.local_coordinates(obs.ego[:2], s_hint=self._s)
        self._s = s
        return PathPose(s=s, r=r, half_width=0.5 * float(self.path.lane_at(s).width))

    def _predict(self, obs: Observation, pose: PathPose) -> PredictedAgents:
        c, cfg = self.ocp.config, self.config  # type: ignore[union-attr]
        ego = obs.ego
        vehicles = obs.vehicles()
        if cfg.rules.ignore_followers:
            vehicles = tuple(a for a in vehicles if not is_follower(a, ego, pose.half_width))
        return predict_agents(nearest(vehicles, ego, cfg.vehicle_radius, c.max_vehicles),
                              nearest(obs.persons(), ego, cfg.pedestrian_radius,
                                      c.max_pedestrians),
                              self.predictors, self.context.dt, c.horizon, cfg.uncertainty_aware)

    def _choose_stop(self, obs: Observation, pose: PathPose, lane_end: LaneEndStop | None = None
                     ) -> Stop | None:
        """The TL field and the reference stop of this step (``None``: neither)."""
        cfg, rules = self.config, self.config.rules
        front = 0.5 * self.context.vehicle.length
        s0, v0 = pose.s, float(obs.ego[3])
        light = light_to_stop_for(obs.lights, self.path, s0, v0, pose.half_width,
                                  cfg.yellow_decel, obs.ego[:2], self._yellow_stop,
                                  max(cfg.yellow_commit_decel, cfg.yellow_decel))
        self._yellow_stop = light.tls_id if light is not None and light.yellow else None
        # A standing vehicle in the ego's way may stand before the red line (queued or
        # waiting across the junction): the nearer stop counts.
        standing: Stop | None = None
        if rules.standing_vehicle_stop is not None:
            # At green the queue starts up one car after another, its head first: the ego
            # waits its turn (Town10HD: passing a queue's last car a second after green, the
            # ego reached the junction in the lane beside its turn and cut across a car).
            # The light to stop for is that first light: its line is found already.
            queue_end = None if not rules.red_light_stop else (
                light.line_s if light is not None
                else queue_light_line(obs.lights, self.path, s0))
            line_s = standing_vehicle_line(self.path, obs.vehicles(), s0,
                                           0.5 * self.context.vehicle.width, front,
                                           rules.standing_vehicle_stop, v0=v0,
                                           network=self.context.network,
                                           queue_end_s=queue_end)
            if line_s is not None:
                standing = Stop(virtual_stop_line(self.path, line_s),
                                red_light_stop_s(line_s, s0, front, cfg.stop_margin),
                                behind_vehicle=True)
        # A change not made yet before a lane's end at a junction (``lane_end``): while it is
        # held, a virtual stop line where the path's change ends before it (``LaneEndStop``).
        end_line: Stop | None = None
        gate = self.lane_gate
        if gate is not None and lane_end is not None:
            line_s = lane_end.held_line_s
            stop_s = red_light_stop_s(line_s, s0, front, cfg.stop_margin)
            if gate.keeps_line(lane_end, s0, v0, front, stop_s):
                end_line = Stop(virtual_stop_line(self.path, line_s), stop_s)
        if light is not None and rules.red_light_stop:
            return nearest_stop([standing, end_line, Stop(light.tl, red_light_stop_s(
                light.line_s, s0, front, cfg.stop_margin))])
        # A pedestrian in the ego's way, or a junction it must give way at, is a red light
        # for it: same field, same stop; the nearer one counts.
        candidates: list[Stop | None] = [standing, end_line]
        if rules.pedestrian_stop is not None:
            ped = pedestrian_stop(self.path, obs.persons(), obs.ego, s0, pose.half_width,
                                  cfg.pedestrian_radius, front, cfg.stop_margin,
                                  rules.pedestrian_stop)
            if ped is not None:
                candidates.append(Stop(virtual_stop_line(self.path, ped.line_s), ped.stop_s))
        if self.junctions is not None:
            # Moving foes are judged out to the far range: a car 60 m off at 15 m/s arrives in
            # 4 s. A standing one that far is no foe about to start (the rule's assumption).
            far = tuple(a for a in obs.far_vehicles
                        if a.speed >= self.junctions.config.min_speed)
            entry = self.junctions.wait_at(obs.time, obs.vehicles() + far,
                                           obs.lights, s0, v0, front,
                                           self.context.target_speed, cfg.stop_margin)
            if entry is not None:
                candidates.append(Stop(virtual_stop_line(self.path, entry),
                                       max(entry - front - cfg.stop_margin, s0)))
        best = nearest_stop(candidates)
        if best is not None:
            return best
        return None if light is None else Stop(light.tl, None)

    def _fill(self, obs: Observation, pose: PathPose, agents: PredictedAgents,
              stop: Stop | None, lane_end: LaneEndStop | None) -> dict[str, np.ndarray]:
        """The OCP's parameter blocks: every optional term starts switched off and well posed,
        then the reference, lane lines, agents and stop are filled in."""
        ocp, cfg = self.ocp, self.config
        if ocp is None:
            raise RuntimeError("UDMCDriver: reset() first")
        n, ego = ocp.config.horizon, obs.ego
        values = ocp.neutral_values(ego)
        stop_s = None if stop is None else stop.s
        if lane_end is not None and lane_end.reachable(pose.s, float(ego[3]),
                                                       cfg.speed_profile.d_max):
            # A change not made yet before a lane's end: the ego stays able to stop there.
            stop_s = lane_end.stop_s if stop_s is None else min(stop_s, lane_end.stop_s)
        s_steps, _ = speed_profile(self.path, pose.s, float(ego[3]), self.context.target_speed,
                                   n=n, dt=self.context.dt, config=cfg.speed_profile,
                                   stop_s=stop_s)
        s_steps = s_steps[1:]
        values["ref"] = self._reference(s_steps, float(ego[2]), stop_s)
        # Partly out of the path's lane (passing a car), the lock before a turn would wall the
        # ego off from its own lane, or put a solid line under its wheels: F_NR then threw it
        # back across at full lock (Town03, before a red light). It comes back over the lane's
        # crossable line instead.
        out_of_lane = abs(pose.r) + 0.5 * self.context.vehicle.width > pose.half_width
        lines = horizon_lane_lines(self.path, self.context.network, s_steps,
                                   ocp.config.line_slots, _NO_TURN_LOCK if out_of_lane else None)
        line_offset, kind = lines.offset, lines.kind
        queue = self.config.rules.standing_vehicle_stop
        if (stop is not None and stop.behind_vehicle and not out_of_lane
                and queue is not None and queue.keep_lane):
            kind = keep_lane(kind, self.path, pose.s, float(stop.s))
        on_path = np.ones(n, dtype=bool)
        if self.lane_gate is not None:
            front = 0.5 * self.context.vehicle.length
            hold = self.lane_gate.hold(obs.time, self.context.dt, n, ego, pose.s,
                                       obs.vehicles(), front)
            if hold is not None:
                values["ref"], off_path = held_reference(values["ref"], hold,
                                                         cfg.speed_profile.d_max)
                line_offset, kind = line_offset.copy(), kind.copy()
                line_offset[off_path], kind[off_path] = held_lines(
                    self.context.network, hold, values["ref"][off_path],
                    hold.weight[:n][off_path], ego[:2], 0.5 * self.context.vehicle.width,
                    ocp.config.line_slots)
                on_path = ~off_path
        lead = leader_index(self.path, agents.vehicles, pose.s, cfg.leader_range)
        fill_agent_slots(values, agents, lambda vehicles: lead,
                         ocp.config.potentials, cfg.uncertainty_aware, cfg.rules.bumper_ttc)
        if self.tracker is not None:
            # Widen the fields (eq. 19's r_a, r_b; eq. 22's r_PD) by the estimates' uncertainty.
            for i, a in enumerate(agents.vehicles):
                values["veh_shape"][i, 3] += self.tracker.margin(a.id)
            for i, a in enumerate(agents.persons):
                values["ped_shape"][i, 1] += self.tracker.margin(a.id)
        if stop is not None:
            values["tl"] = stop.tl
        values["u_prev"] = self._u_prev
        if "applied" in values:
            values["applied"] = self._applied.applied
        if cfg.rules.junction_approach is not None:
            kind = lock_approach(self.path, s_steps, kind, pose.r,
                                 pose.half_width - 0.5 * self.context.vehicle.width,
                                 cfg.rules.junction_approach,
                                 None if lead is None else agents.vehicles[lead].speed)
        if cfg.rules.line_relief is not None and on_path.any():
            # Rows held on another lane have that lane's lines, around the ego already.
            relief = cfg.rules.line_relief
            rel_offset, rel_kind, _ = relieve_lines(
                line_offset[on_path], kind[on_path], lines.virtual[on_path], pose.r,
                0.5 * self.context.vehicle.width, relief)
            if float(ego[3]) < relief.body_speed:
                dpsi = wrap_angle(float(ego[2]) - float(self.path.heading_at(pose.s)))
                rel_offset = relieve_for_body(rel_offset, rel_kind, pose.r, dpsi,
                                              self.context.vehicle, relief)
            line_offset, kind = line_offset.copy(), kind.copy()
            line_offset[on_path], kind[on_path] = rel_offset, rel_kind
        values["line_offset"] = line_offset
        values["line_nr"] = (kind == 2).astype(float)
        values["line_cr"] = (kind == 1).astype(float)
        return values

    def _reference(self, s_steps: np.ndarray, ego_yaw: float, stop_s: float | None
                   ) -> np.ndarray:
        """Reference rows ``[x, y, yaw, v]`` of horizon steps 1..N at path positions
        ``s_steps``.

        Points ramp from the current speed, but the speed term asks for the desired speed
        (target, curve and goal limits): with the ramp's own speeds in the cost, a slow car
        is told it is nearly on target and accelerates at a fraction of what it may.
        """
        n, hz = len(s_steps), self.config.speed_profile
        ref = np.empty((n, 4))
        ref[:, :2] = self.path.position(s_steps)
        ref[:, 2] = _unwrap_near(np.asarray(self.path.heading_at(s_steps)), ego_yaw)
        end = self.path.end_s if stop_s is None else min(stop_s, self.path.end_s)
        limits = [np.full(n, self.context.target_speed)]
        if self.config.rules.curve_speed_cap:
            limits.append(curve_speed(np.asarray(self.path.curvature(s_steps)), hz.a_lat_max))
        limits.append(np.sqrt(2.0 * hz.d_max * np.maximum(end - s_steps, 0.0)))
        ref[:, 3] = np.minimum.reduce(limits)
        return ref

    def _guess(self, ego: np.ndarray, ref: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        n = self.ocp.config.horizon  # type: ignore[union-attr]
        if self._plan_x is not None and self._plan_u is not None:
            x, u = shift_guess(self._plan_x, self._plan_u, self.context.vehicle,
                               self.context.dt)
            # The ego's yaw is wrapped to (-pi, pi]; the plan's is continuous. Bring the plan
            # into the ego's branch, or the guess would start 2 pi away from x0.
            x[:, 2] += 2 * math.pi * round((float(ego[2]) - x[0, 2]) / (2 * math.pi))
            x[0] = ego
            return x, u
        x = np.zeros((n + 1, 6))
        x[0] = ego
        x[1:, :3] = ref[:, :3]
        x[1:, 3] = ref[:, 3]
        return x, np.zeros((n, 2))

    def _fallback(self, ego: np.ndarray, ref: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Shifted previous plan while it lasts; else brake and steer towards the reference."""
        self._since_success += 1
        cfg, c = self.config, self.ocp.config  # type: ignore[union-attr]
        if (self._plan_u is not None and self._since_success <= cfg.max_fallback_steps
                and self._since_success < c.horizon):
            u = self._plan_u[self._since_success]
            x = self._plan_x[self._since_success:]  # type: ignore[index]
            return np.asarray(u, dtype=float), x
        # The old plan is used up: the next solve starts afresh from the reference.
        self._plan_x = self._plan_u = None
        tx, ty = ref[min(PURSUIT_POINT, len(ref) - 1), :2]
        alpha = math.atan2(ty - ego[1], tx - ego[0]) - ego[2]
        look = max(math.hypot(tx - ego[0], ty - ego[1]), PURSUIT_MIN_LOOKAHEAD_M)
        wheelbase = self.context.vehicle.lf + self.context.vehicle.lr
        delta = float(np.clip(math.atan2(2 * wheelbase * math.sin(alpha), look),
                              -c.delta_max, c.delta_max))
        a = -cfg.fallback_decel if ego[3] > STANDSTILL_SPEED else 0.0
        u = np.array([a, delta])
        return u, rollout_numpy(ego, np.tile(u, (c.horizon, 1)), self.context.vehicle,
                                self.context.dt)


def _unwrap_near(yaws: np.ndarray, anchor: float) -> np.ndarray:
    """Headings made continuous and within pi of ``anchor`` (the ego's yaw)."""
    out = np.unwrap(np.asarray(yaws, dtype=float))
    out += 2 * math.pi * round((anchor - out[0]) / (2 * math.pi))
    return out
