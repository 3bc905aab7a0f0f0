"""``fsm``: a hierarchical rule-based driver in the spirit of CARLA's BehaviorAgent, with PID
trackers (the paper's "FSM + PID" baseline, Table III).

Each step the behaviour layer picks one state from what it sees in the reference path's frame:

- ``stop``: a red light (or a yellow one it can stop for), a pedestrian on or about to step onto
  its lane, a junction where a foe with the right of way is coming, or the goal: the desired speed
  is the one from which it stops at the line with ``comfort_decel``. The three rules are the same
  pure functions UDMC's rules use (``control.stops``, ``control.rules``), so both decide alike
  what to stop for and differ in how they drive;
- ``follow``: a leader in its corridor: the desired speed closes the gap to the safe gap (here
  a time gap plus a standstill gap; ``rss`` swaps in RSS's distances);
- ``change_lane``: blocked by a slower leader on a stretch without junctions, with a crossable
  line to a neighbour lane whose gap is free ahead and behind: the lateral target moves one lane
  over, and back once the path's own lane is free again;
- ``cruise``: the target speed, capped by the curvature ahead (``a_lat_max``).

The slowest of the applicable desired speeds wins and names the state. A PID on speed and a PID
on the path's cross-track and heading error (``baselines.pid``) turn it into ``[a, delta]``;
the harness moves the ego through the same bicycle model as UDMC (``EgoMode.MOVED``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from enum import StrEnum
from typing import Protocol

import numpy as np

from udmc_sumo.baselines.path_frame import PathAgent, in_corridor, on_path
from udmc_sumo.baselines.pid import PathTrackers, PidConfig
from udmc_sumo.checks import check_positive, check_range
from udmc_sumo.control.rules.pedestrian_stop import PedestrianStopConfig, pedestrian_stop
from udmc_sumo.control.rules.red_light_stop import red_light_stop_s
from udmc_sumo.control.rules.right_of_way import JunctionYield, RightOfWayConfig
from udmc_sumo.control.stops import light_to_stop_for
from udmc_sumo.driver import Command, DriverContext, EgoMode
from udmc_sumo.maps.reference_path import ReferencePath
from udmc_sumo.observation import Observation

LANE_CHANGE_DONE_M = 0.3
"""A lane change is over when the ego is this close to the target offset [m]."""
CURVE_SAMPLE_M = 1.0
"""Spacing of the curvature samples of the curve speed limit [m]."""


class BehaviourState(StrEnum):
    CRUISE = "cruise"
    FOLLOW = "follow"
    CHANGE_LANE = "change_lane"
    STOP = "stop"


class GapPolicy(Protocol):
    """The safe distances a rule-based driver keeps (``TimeGap`` here, ``rss.RssGap``)."""

    def longitudinal(self, v_rear: float, v_front: float) -> float:
        """Safe bumper-to-bumper gap of a car at ``v_rear`` behind one at ``v_front`` [m]."""
        ...

    def lateral(self, v_lat_ego: float, v_lat_other: float) -> float:
        """Safe lateral clearance between the ego and a car beside it, their lateral speeds
        towards each other given [m]."""
        ...

    def response_decel(self, gap: float, v_rear: float, v_front: float) -> float | None:
        """Braking the ego must apply at least at ``gap`` [m] (``None``: no such rule) [m/s^2]."""
        ...


@dataclass(frozen=True)
class TimeGap:
    """The ``fsm`` driver's distances: a time gap, a standstill gap, a fixed lateral margin."""

    time_gap: float = 1.5
    """Headway kept to a leader [s]."""
    standstill_gap: float = 3.0
    """Gap kept to a standing leader [m]."""
    lateral_margin: float = 0.3
    """Clearance to a car beside [m]."""

    def __post_init__(self) -> None:
        check_positive(self, ("time_gap", "standstill_gap"), ("lateral_margin",))

    def longitudinal(self, v_rear: float, v_front: float) -> float:
        return self.standstill_gap + self.time_gap * max(v_rear, 0.0)

    def lateral(self, v_lat_ego: float, v_lat_other: float) -> float:
        return self.lateral_margin

    def response_decel(self, gap: float, v_rear: float, v_front: float) -> float | None:
        return None


@dataclass(frozen=True)
class FsmConfig:
    """The behaviour layer and its trackers, shared by ``fsm`` and ``rss``."""

    pid: PidConfig = field(default_factory=PidConfig)
    comfort_decel: float = 2.0
    """Deceleration of planned stops and of closing on a leader [m/s^2]."""
    a_lat_max: float = 2.0
    """Lateral acceleration allowed in curves [m/s^2] (as UDMC's speed profile)."""
    gap_gain: float = 0.4
    """Desired speed per metre of gap beyond the safe gap [1/s]."""
    lookahead: float = 60.0
    """Vehicles this far ahead along the path are considered [m]."""
    look_behind: float = 30.0
    """Vehicles this far behind are considered for lane changes [m]."""
    lane_change: bool = True
    """Overtake a slower leader by a lane change."""
    blocked_ratio: float = 0.8
    """A leader slower than this fraction of the target speed blocks the ego [-]."""
    lane_change_length: float = 40.0
    """A lane change needs the path on one lane for at least this long ahead [m]."""
    return_distance: float = 20.0
    """Off the path's lane, the ego is back in it this far before the path's next junction or
    lane change, or waits there for a gap [m]."""
    return_clearance: float = 10.0
    """Back into the path's lane when it is free this far beyond the safe gap [m]."""
    stop_margin: float = 1.0
    """The ego's front stops this far before a stop line [m]."""
    yellow_decel: float = 3.0
    """Stop for yellow when the line can be reached with this deceleration [m/s^2]."""
    pedestrian_radius: float = 30.0
    """Pedestrians farther than this are not considered [m]."""
    pedestrian_stop: PedestrianStopConfig = field(default_factory=PedestrianStopConfig)
    right_of_way: RightOfWayConfig = field(default_factory=RightOfWayConfig)
    gap: GapPolicy = field(default_factory=TimeGap)
    """The safe distances: a time gap (``fsm``), or RSS's (``rss.RssGap``)."""

    def __post_init__(self) -> None:
        for name, kind in (("pid", PidConfig), ("pedestrian_stop", PedestrianStopConfig),
                           ("right_of_way", RightOfWayConfig)):
            if not isinstance(getattr(self, name), kind):
                raise ValueError(f"{type(self).__name__}.{name} must be a {kind.__name__}, "
                                 f"got {getattr(self, name)!r}")
        if not all(callable(getattr(self.gap, m, None))
                   for m in ("longitudinal", "lateral", "response_decel")):
            raise ValueError(f"{type(self).__name__}.gap must be a GapPolicy (TimeGap, RssGap), "
                             f"got {self.gap!r}")
        check_positive(self, ("comfort_decel", "a_lat_max", "gap_gain", "lookahead",
                              "look_behind", "lane_change_length", "return_distance",
                              "yellow_decel", "pedestrian_radius"),
                       ("return_clearance", "stop_margin"))
        check_range(self, "blocked_ratio", 0.0, 1.0)
        if not isinstance(self.lane_change, bool):
            raise ValueError(f"{type(self).__name__}.lane_change must be True or False, "
                             f"got {self.lane_change!r}")


@dataclass(frozen=True)
class Decision:
    """What the behaviour layer asks the trackers for."""

    state: BehaviourState
    v_desired: float
    """[m/s]"""
    a_feed_forward: float
    """[m/s^2]"""


class FsmDriver:
    """The rule-based driver; ``config.gap`` decides how far is safe."""

    name = "fsm"
    ego_mode = EgoMode.MOVED

    def __init__(self, config: FsmConfig | None = None) -> None:
        self.config = config or FsmConfig()
        self.state = BehaviourState.CRUISE

    def reset(self, context: DriverContext) -> None:
        self.context = context
        self.path = ReferencePath.from_route(context.network, context.route)
        self.trackers = PathTrackers(self.config.pid, self.path, context.vehicle, context.dt)
        self.junctions = JunctionYield(self.path, context.network, self.config.right_of_way)
        self.state = BehaviourState.CRUISE
        self.r_target = 0.0
        self._s: float | None = None

    def step(self, obs: Observation) -> Command:
        s, r = self.path.local_coordinates(obs.ego[:2], s_hint=self._s)
        self._s = s
        v = float(obs.ego[3])
        width = float(self.path.lane_at(s).width)
        cfg = self.config
        vehicles = on_path(self.path, obs.vehicles(), s, cfg.look_behind, cfg.lookahead)
        self._plan_lane(obs, s, r, v, width, vehicles)
        decision = min((self._cruise(s), self._stop(obs, s, v, width),
                        self._follow(s, r, v, vehicles)),
                       key=lambda d: (math.inf if d is None else d.v_desired))
        if decision is None:  # cruise always applies; kept for the type checker
            raise RuntimeError("no behaviour applies")
        self.state = (BehaviourState.CHANGE_LANE if decision.state is BehaviourState.CRUISE
                      and abs(r - self.r_target) > LANE_CHANGE_DONE_M else decision.state)
        a = self.trackers.acceleration(v, decision.v_desired, decision.a_feed_forward)
        a = self._respond(a, s, r, v, vehicles)
        delta = self.trackers.steering(s, r, float(obs.ego[2]), v, self.r_target)
        return Command(control=np.array([a, delta]))

    # -- longitudinal -------------------------------------------------------------------------
    def _cruise(self, s: float) -> Decision:
        """The target speed, capped so that every curve ahead is reached at a speed within
        ``a_lat_max``, braking at ``comfort_decel`` [m/s]."""
        cfg, v_top = self.config, self.context.target_speed
        reach = v_top * v_top / (2.0 * cfg.comfort_decel) + 5.0
        ahead = np.arange(0.0, reach, CURVE_SAMPLE_M)
        kappa = np.abs(np.asarray(self.path.curvature(s + ahead)))
        with np.errstate(divide="ignore"):
            v_lim = np.minimum(v_top, np.sqrt(cfg.a_lat_max / kappa))
        v = float(np.min(np.sqrt(v_lim**2 + 2.0 * cfg.comfort_decel * ahead)))
        return Decision(BehaviourState.CRUISE, v, 0.0)

    def _stop_s(self, obs: Observation, s: float, v: float, width: float) -> float:
        """Path position where the ego's centre must stop (the goal, if nothing else) [m]."""
        cfg, front = self.config, 0.5 * self.context.vehicle.length
        stops = [self.path.end_s]
        light = light_to_stop_for(obs.lights, self.path, s, v, 0.5 * width, cfg.yellow_decel)
        if light is not None:
            stops.append(red_light_stop_s(light.line_s, s, front, cfg.stop_margin))
        ped = pedestrian_stop(self.path, obs.persons(), obs.ego, s, 0.5 * width,
                              cfg.pedestrian_radius, front, cfg.stop_margin, cfg.pedestrian_stop)
        if ped is not None:
            stops.append(ped.stop_s)
        if self.r_target != 0.0:
            # Off the path's lane: back in it before the next junction or lane change of the
            # path, waiting for a gap there if need be.
            back = self._stretch_end(s) - cfg.return_distance
            stops.append(max(back - front - cfg.stop_margin, s))
        entry = self.junctions.wait_at(obs.time, obs.vehicles(), obs.lights, s, v, front,
                                       self.context.target_speed, cfg.stop_margin)
        if entry is not None:
            stops.append(max(entry - front - cfg.stop_margin, s))
        return min(stops)

    def _stretch_end(self, s: float) -> float:
        """Where the path next enters a junction or changes lanes after ``s`` [m]."""
        starts = [a for a, _, _ in self.path.junction_spans if a > s]
        starts += [a for a, _ in self.path.lane_change_spans if a > s]
        return min(starts, default=self.path.end_s)

    def _stop(self, obs: Observation, s: float, v: float, width: float) -> Decision:
        """The speed from which the ego stops at the nearest stop with ``comfort_decel``, and the
        braking that follows that curve [m/s, m/s^2]."""
        dist = max(self._stop_s(obs, s, v, width) - s, 0.0)
        decel = self.config.comfort_decel
        v_des = math.sqrt(2.0 * decel * dist)
        a_ff = -min(v * v / (2.0 * max(dist, 0.1)), -self.config.pid.a_min) if v > v_des else 0.0
        return Decision(BehaviourState.STOP, v_des, a_ff)

    def _leader(self, s: float, r: float, vehicles: tuple[PathAgent, ...]) -> PathAgent | None:
        """The nearest vehicle ahead in the corridor of the ego's offset and, while changing
        lanes, of the target offset."""
        margin = self.config.gap.lateral(0.0, 0.0)
        half = 0.5 * self.context.vehicle.width + margin
        length = self.context.vehicle.length
        centres = {r, self.r_target}
        ahead = [a for a in vehicles if a.gap_ahead_of(s, length) > -0.5 * length
                 and any(in_corridor(a, c, half) for c in centres)]
        return min(ahead, key=lambda a: a.s, default=None)

    def _follow(self, s: float, r: float, v: float, vehicles: tuple[PathAgent, ...]
                ) -> Decision | None:
        leader = self._leader(s, r, vehicles)
        if leader is None:
            return None
        cfg = self.config
        gap = leader.gap_ahead_of(s, self.context.vehicle.length)
        v_l = max(leader.v_along, 0.0)
        safe = self.config.gap.longitudinal(v, v_l)
        # Close the gap proportionally, and never faster than a stop behind it at the standstill
        # gap with comfort_decel allows.
        standstill = self.config.gap.longitudinal(0.0, 0.0)
        v_gap = v_l + cfg.gap_gain * (gap - safe)
        v_brake = math.sqrt(max(v_l * v_l + 2.0 * cfg.comfort_decel * (gap - standstill), 0.0))
        v_des = max(min(v_gap, v_brake), 0.0)
        a_ff = min(leader.agent.accel, 0.0) if v_des > 0 else 0.0
        return Decision(BehaviourState.FOLLOW, v_des, a_ff)

    def _respond(self, a: float, s: float, r: float, v: float,
                 vehicles: tuple[PathAgent, ...]) -> float:
        """The gap policy's proper response to a leader closer than safe (RSS), if it has one."""
        leader = self._leader(s, r, vehicles)
        if leader is None:
            return a
        gap = leader.gap_ahead_of(s, self.context.vehicle.length)
        decel = self.config.gap.response_decel(gap, v, max(leader.v_along, 0.0))
        if decel is None or v <= 0.0:
            return a
        return max(min(a, -decel), self.config.pid.a_min)

    # -- lateral ------------------------------------------------------------------------------
    def _gap_free(self, s: float, v: float, r_lane: float, width: float,
                  vehicles: tuple[PathAgent, ...], extra_ahead: float = 0.0) -> bool:
        """No vehicle in the lane at offset ``r_lane`` closer than safe, ahead or behind."""
        policy, length = self.config.gap, self.context.vehicle.length
        for a in vehicles:
            # Its lateral speed towards the lane at r_lane (RSS's lateral distance grows with it).
            towards = -a.v_lateral if a.r > r_lane else a.v_lateral
            half = 0.5 * self.context.vehicle.width + policy.lateral(0.0, towards)
            if not in_corridor(a, r_lane, min(half, 0.5 * width)):
                continue
            ahead = a.gap_ahead_of(s, length)
            behind = a.gap_behind(s, length)
            if ahead > -0.5 * length and ahead < policy.longitudinal(v, a.v_along) + extra_ahead:
                return False
            if behind > -0.5 * length and behind < policy.longitudinal(a.v_along, v):
                return False
            if ahead <= -0.5 * length and behind <= -0.5 * length:
                return False  # beside the ego
        return True

    def _plan_lane(self, obs: Observation, s: float, r: float, v: float, width: float,
                   vehicles: tuple[PathAgent, ...]) -> None:
        """Start a lane change round a slow leader, or go back to the path's lane."""
        cfg = self.config
        clear_stretch = self._stretch_end(s) - s > (cfg.lane_change_length
                                                    + cfg.return_distance) and not (
            self.path.in_junction(s))
        if self.r_target != 0.0:
            must_return = not clear_stretch
            if (must_return or self._lane_is_free(s, v, width, vehicles)) and self._gap_free(
                    s, v, 0.0, width, vehicles):
                self.r_target = 0.0
            return
        if not cfg.lane_change or not clear_stretch or obs.lane is None:
            return
        leader = self._leader(s, r, vehicles)
        v_top = self.context.target_speed
        if leader is None or leader.v_along >= cfg.blocked_ratio * v_top:
            return
        gap = leader.gap_ahead_of(s, self.context.vehicle.length)
        if gap > self.config.gap.longitudinal(v, leader.v_along) + cfg.return_clearance:
            return  # not blocked yet
        for side, crossable, lane_id in ((1.0, obs.lane.left_crossable, obs.lane.left_lane_id),
                                         (-1.0, obs.lane.right_crossable,
                                          obs.lane.right_lane_id)):
            if not crossable or lane_id is None:
                continue
            target = side * width
            if self._gap_free(s, v, target, width, vehicles) and self._faster_there(
                    s, target, leader, vehicles):
                self.r_target = target
                return

    def _lane_is_free(self, s: float, v: float, width: float,
                      vehicles: tuple[PathAgent, ...]) -> bool:
        return self._gap_free(s, v, 0.0, width, vehicles,
                              extra_ahead=self.config.return_clearance)

    def _faster_there(self, s: float, r_lane: float, leader: PathAgent,
                      vehicles: tuple[PathAgent, ...]) -> bool:
        """The lane at ``r_lane`` moves faster than ``leader`` (no slower car ahead in it)."""
        half = 0.5 * self.context.vehicle.width
        there = [a for a in vehicles if a.s > s and in_corridor(a, r_lane, half)]
        nxt = min(there, key=lambda a: a.s, default=None)
        return nxt is None or nxt.v_along > leader.v_along + 0.5
