"""Lane change gap: the path's lane change waits for a gap in the target lane.

Not in the paper, whose reference path is given and whose fields see the other vehicles over
the 0.5 s horizon only: a car coming up the target lane at 15 m/s is 7.5 m nearer at the
horizon's end, so F_VE (eq. 19) rises when the ego is already half across, and F_TTC (eqs.
20-21) looks ahead only. On Town10HD the ego, starting from rest, followed its path into the next
lane in front of cars 25 to 30 m behind at 9 to 15 m/s, and was hit in the first 4 s.

Here, while a lane change of the path lies ahead (or is under way and the ego's centre is still
nearer its lane of origin), the vehicles in the target lane are checked as a driver checks the
mirror: one behind must stay ``rear_time_gap`` (plus what it needs to brake to the ego's speed
at ``safe_decel``) behind the ego's rear, one ahead ``front_time_gap`` ahead of its front.
Without such a gap the reference is held on the lane of origin, its speed capped to stop at the
lane's end (before a junction also at a virtual stop line there, ``LaneEndStop``), and once the
gap opens it returns to the path over ``release_time``.

Held standing that long with its front past its lane's end at a junction (it could not stop in
time), the change is not made: the path is planned again from where the ego is, on any lanes
(``replan.path_from_here``), and the ego drives on along the link it is on. Held there instead, it
stood 155 s inside junction 532, then followed its path across to the other link, into a car
(Town10HD seed-1500 route 9). Still moving there, it is let across when the gap opens.

Held standing for ``replan_after`` seconds, the ego asks whether it needs the change at all:
where its own lane also leads to the route's next road (Town03: both lanes of road 76 turn
right onto road 36, the path had chosen the left one for a later turn), the path is planned
again from where the ego stands, along the same roads (``replan.path_from_lane``). Beside a queue
that SUMO's drivers never open (they do not know the ego wants in) the ego had waited 170 s.
"""

from __future__ import annotations

import math
from collections.abc import Iterable
from dataclasses import dataclass

import numpy as np

from udmc_sumo.checks import check_positive
from udmc_sumo.control.rules.followers import SAME_WAY_COS
from udmc_sumo.maps.lane import Lane
from udmc_sumo.maps.lane_lines import LineKind, lines_around
from udmc_sumo.maps.lane_links import continuation
from udmc_sumo.maps.network import RoadNetwork
from udmc_sumo.maps.reference_path import ReferencePath
from udmc_sumo.observation import Agent


@dataclass(frozen=True)
class LaneChangeGapConfig:
    lookahead_time: float = 3.0
    """Lane changes starting within this time at the ego's speed are checked [s]."""
    min_lookahead: float = 10.0
    """... and within at least this distance [m]."""
    rear_time_gap: float = 1.0
    """Time gap a follower in the target lane keeps behind the ego [s]."""
    front_time_gap: float = 0.5
    """Time gap the ego keeps behind a leader in the target lane [s]."""
    min_gap: float = 2.0
    """Bumper gap kept on both sides, whatever the speeds [m]."""
    safe_decel: float = 2.0
    """The faster of the two brakes to the other's speed at this [m/s^2]."""
    release_time: float = 3.0
    """After a hold, the reference returns to the path over this time [s]."""
    end_margin: float = 3.0
    """While held, the ego's front stops this far before the end of its lane [m]."""
    replan_after: float = 5.0
    """Held this long standing (``stuck_speed``), the path is planned again from the ego's
    lane if that lane enters the next junction towards the route's next road [s]."""
    stuck_speed: float = 0.5
    """Slower than this the held ego is standing [m/s]."""
    line_decel: float = 4.0
    """A held ego gets the stop line before its lane's end (``LaneEndStop``) if it can still
    stop there braking at this, and keeps it until its front is past it (``keeps_line``);
    the reference's stop needs the speed profile's ``d_max`` [m/s^2]."""
    pull_away_speed: float = 1.0
    """A leader in the target lane faster than the ego by more than this is overtaking it,
    not a queue: the held ego does not stop behind it [m/s]."""

    def __post_init__(self) -> None:
        check_positive(self, ("lookahead_time", "min_lookahead", "safe_decel", "release_time",
                              "line_decel"),
                       ("rear_time_gap", "front_time_gap", "min_gap", "end_margin",
                        "pull_away_speed", "replan_after", "stuck_speed"))


@dataclass(frozen=True)
class Hold:
    """The lane the reference keeps to, how far it has returned to the path (0: on the lane,
    1: on the path) at each horizon step, and where on the lane the ego's centre stops while
    held [m along the lane]."""

    lane: Lane
    weight: np.ndarray
    stop_s: float = math.inf
    toward: str | None = None
    """The side (``left``/``right``) of the target lane that has no gap (``None``: none, or
    released): that line is a wall while held (``held_lines``)."""


@dataclass(frozen=True)
class LaneEndStop:
    """Where a lane with a change pending on it ends: the path positions of a stop line
    ``end_margin`` before its end and of the ego's centre stopped at it (``half_length``
    before) [m]; ``room``: the path's change ends before that line. While the change is held,
    a virtual stop line (the TL field, as a red light has) stands there, or at the lane's very
    end without ``room`` (``held_line_s``): with the reference's stop alone the speed tracking
    lagged the braking curve, and held egos ran past their stop into the junction, onto a
    link off their route (Town03 seed-4500 route 14, 5 m past; Town04 seed-5000 route 12;
    Town10HD seed-4000 route 0, whose change runs on into the junction)."""

    line_s: float
    stop_s: float
    room: bool
    lane_id: str = ""
    """The lane that ends there."""
    end_s: float = math.inf
    """Path position of the lane's very end (the junction's entry) [m]."""

    @property
    def held_line_s(self) -> float:
        """Where a held ego's virtual stop line stands: ``line_s`` when the path's change
        ends before it, else at the lane's end (the change runs on into the junction; a line
        before it would leave no room to move over once the gap opens)."""
        return self.line_s if self.room else self.end_s

    def reachable(self, s0: float, v0: float, decel: float) -> bool:
        """Can the ego at ``s0`` [m], ``v0`` [m/s] stop there braking at ``decel``?"""
        return can_stop(v0, decel, self.stop_s - s0)


def can_stop(v0: float, decel: float, distance: float) -> bool:
    """Does ``v0`` [m/s] come to rest within ``distance`` [m] braking at ``decel`` [m/s^2]?"""
    return v0 * v0 <= 2.0 * decel * max(distance, 0.0)


@dataclass(frozen=True)
class Gap:
    """What the target lane offers: room or not, and the rear of the nearest vehicle ahead
    of the ego in it that is not pulling away [m along the lane] (``inf``: none), which a
    held ego stops behind."""

    safe: bool
    leader_rear: float = math.inf


def gap_is_safe(lane: Lane, network: RoadNetwork, vehicles: Iterable[Agent], ego_xy: np.ndarray,
                v0: float, half_length: float, config: LaneChangeGapConfig) -> bool:
    """Is there room for the ego (centre ``ego_xy``, speed ``v0``, ``half_length`` [m] to its
    bumpers) in ``lane``, among the vehicles on it or on the lanes leading into it?"""
    return target_gap(lane, network, vehicles, ego_xy, v0, half_length, config).safe


def target_gap(lane: Lane, network: RoadNetwork, vehicles: Iterable[Agent], ego_xy: np.ndarray,
               v0: float, half_length: float, config: LaneChangeGapConfig) -> Gap:
    """``gap_is_safe``'s answer with the leader's rear in the lane."""
    s_ego = lane.local_coordinates(ego_xy)[0]
    behind_start = {lid: network.lane(lid).length for lid in network.incoming_lanes(lane.id)}
    # Held at the lane's end, the ego is level with the cars that just left it: those on the
    # junction lanes it leads to count too (Town10HD seed-1500 route 20 was hit by one), the
    # whole chain of them (route 9: by one on the second, creeping at 1.2 m/s).
    ahead_from = _junction_chains(network, lane)
    safe, leader_rear = True, math.inf
    for a in vehicles:
        if a.lane_id == lane.id:
            s_a = lane.local_coordinates(a.pose[:2])[0]
        elif a.lane_id in behind_start:
            s_a = network.lane(a.lane_id).local_coordinates(a.pose[:2])[0] \
                - behind_start[a.lane_id]
        elif a.lane_id in ahead_from:
            s_a = ahead_from[a.lane_id] + network.lane(a.lane_id).local_coordinates(
                a.pose[:2])[0]
        else:
            continue
        if math.cos(float(a.pose[2]) - float(lane.heading_at(max(s_a, 0.0)))) < SAME_WAY_COS:
            continue
        reach = half_length + 0.5 * a.length
        if s_a <= s_ego:  # a follower: it must not run into the ego
            gap = s_ego - s_a - reach
            need = a.speed * config.rear_time_gap + _braking(a.speed, v0, config.safe_decel)
        else:  # a leader: the ego must not run into it
            gap = s_a - s_ego - reach
            need = v0 * config.front_time_gap + _braking(v0, a.speed, config.safe_decel)
            # A car overtaking the ego has its centre ahead as it draws level: stopping
            # behind its rear meant a stop behind the ego (Town03, seed-2000 route 7: the
            # reference jumped back, the solve failed and the ego swerved into the car).
            if a.speed <= v0 + config.pull_away_speed:
                leader_rear = min(leader_rear, s_a - 0.5 * a.length)
        if gap < config.min_gap + need:
            safe = False
    return Gap(safe=safe, leader_rear=leader_rear)


def _target(network: RoadNetwork, source: Lane, end: Lane, side: str) -> Lane:
    """The lane a change from ``source`` toward ``side`` moves into: the neighbour beside it,
    where the change ends on the lane that neighbour goes on into (``maps.lane_links``)."""
    if end.edge_id == source.edge_id:
        return end
    beside = network.left_of(source) if side == "left" else network.right_of(source)
    return beside if beside is not None else end


def _junction_chains(network: RoadNetwork, lane: Lane, max_hops: int = 4) -> dict[str, float]:
    """The junction lanes of ``lane``'s links, each with where it starts along ``lane``'s
    position axis (past its end) [m]."""
    out: dict[str, float] = {}
    todo = [(c.via_lane, lane.length) for c in network.connections_from(lane.id) if c.via_lane]
    for _ in range(max_hops):
        nxt = []
        for lid, start in todo:
            if lid in out:
                continue
            out[lid] = start
            after = start + network.lane(lid).length
            nxt += [(c.via_lane or c.to_lane, after) for c in network.connections_from(lid)]
        todo = [(lid, st) for lid, st in nxt if network.lane(lid).is_internal]
    return out


def _is(a: Lane | None, b: Lane) -> bool:
    return a is not None and a.id == b.id


def _braking(v_fast: float, v_slow: float, decel: float) -> float:
    """Distance for ``v_fast`` to slow to ``v_slow`` at ``decel`` (0 if already slower) [m]."""
    dv = max(v_fast - v_slow, 0.0)
    return dv * (v_fast + v_slow) / (2.0 * decel) if dv > 0.0 else 0.0


class LaneChangeGate:
    """Holds the path's lane changes until the target lane has a gap (the module's rule); one
    per episode: it remembers a hold to release it smoothly."""

    def __init__(self, path: ReferencePath, network: RoadNetwork,
                 config: LaneChangeGapConfig) -> None:
        self.path, self.network, self.config = path, network, config
        self._held: Lane | None = None
        self._released_at: float | None = None
        self._standing_since: float | None = None
        self._line_lane: str | None = None
        self._lane_ends: dict[tuple[float, float, float], LaneEndStop | None] = {}
        self._spans = [(a, b, source, _target(network, source, path.lane_at(b), side))
                       for (a, b), side in zip(path.lane_change_spans, path.lane_change_sides,
                                               strict=True)
                       for source in (path.lane_at(a),)]

    def hold(self, t: float, dt: float, n: int, ego: np.ndarray, s0: float,
             vehicles: Iterable[Agent], half_length: float) -> Hold | None:
        """The hold of this step (``None``: follow the path). ``t`` [s] is the time, ``dt``
        and ``n`` the horizon's step and length, ``ego`` the ego's state, ``s0`` its path
        position."""
        cfg = self.config
        pending = self._pending(ego, s0)
        if pending is not None:
            lane, target, _, _ = pending
            gap = target_gap(target, self.network, vehicles, ego[:2], float(ego[3]),
                             half_length, cfg)
            if not gap.safe:
                self._held, self._released_at = lane, None
                if float(ego[3]) >= cfg.stuck_speed:
                    self._standing_since = None
                elif self._standing_since is None:
                    self._standing_since = t
                # Stop at the lane's end, or behind the leader in the target lane (a queue
                # there): alongside it the gap would never open.
                stop = lane.length - cfg.end_margin - half_length
                if math.isfinite(gap.leader_rear):
                    rear_xy = target.position(gap.leader_rear)
                    stop = min(stop, lane.local_coordinates(rear_xy)[0] - cfg.min_gap
                               - half_length)
                # Never behind the ego: a reference that runs backwards is no stop.
                stop = max(stop, lane.local_coordinates(ego[:2])[0])
                toward = ("left" if _is(self.network.left_of(lane), target) else
                          "right" if _is(self.network.right_of(lane), target) else None)
                return Hold(lane=lane, weight=np.zeros(n), stop_s=stop, toward=toward)
        self._standing_since = None
        if self._held is None:
            return None
        if self._released_at is None:
            self._released_at = t
        w = (t - self._released_at + dt * np.arange(1, n + 1)) / cfg.release_time
        if w[0] >= 1.0:
            self._held = self._released_at = None
            return None
        return Hold(lane=self._held, weight=np.clip(w, 0.0, 1.0))

    def lane_end_stop(self, ego: np.ndarray, s0: float, half_length: float
                      ) -> LaneEndStop | None:
        """Where the ego must stay able to stop while a change it has not made yet is pending
        on a lane that ends at a junction (``None``: no such change).

        A hold stops the ego before its lane's end; a gap that closes late must still find it
        able to. Driving on at the target speed while the change waited for a gap, the ego was
        held 7 m before the end at 8 m/s, braked at 6 m/s^2 into the junction and then took
        the wrong link (Town04, seed-4000 route 23)."""
        pending = self._pending(ego, s0)
        if pending is None:
            return None
        lane, _, span_start, span_end = pending
        key = (span_start, span_end, half_length)
        if key not in self._lane_ends:  # fixed for the span: projected once, not every step
            self._lane_ends[key] = self._lane_end(lane, span_start, span_end, half_length)
        return self._lane_ends[key]

    def _lane_end(self, lane: Lane, span_start: float, span_end: float, half_length: float
                  ) -> LaneEndStop | None:
        if continuation(self.network, lane) is not None:
            return None  # a lane-section link: the change may end beyond it
        ends = np.asarray([lane.position(lane.length - self.config.end_margin),
                           lane.position(lane.length)], dtype=float)
        # The path runs along the lane where its change begins: the lane's end is within a
        # lane's length of there (from the ego, a lane starting ahead was searched short).
        (line_s, end_s), _ = self.path.local_coordinates_many(
            ends, s_hint=span_start, window=lane.length + half_length)
        return LaneEndStop(float(line_s), float(line_s) - half_length, span_end <= line_s,
                           lane.id, float(end_s))

    def keeps_line(self, stop: LaneEndStop, s0: float, v0: float, half_length: float,
                   stop_s: float) -> bool:
        """Does the ego (centre at path position ``s0``, ``v0`` [m/s]) get ``stop``'s virtual
        stop line (at ``held_line_s``; its centre stops at ``stop_s``)? Only while its change
        is held. At first only if it can stop there braking at ``line_decel``; once it has the
        line, until its front is past it, as at a red light (tested each step, the line went
        0.4 m before the stop at 3 m/s, and the ego rolled on into the junction)."""
        if not self.holding:
            self._line_lane = None
            return False
        if self._line_lane != stop.lane_id:
            ok = can_stop(v0, self.config.line_decel, stop_s - s0)
            self._line_lane = stop.lane_id if ok else None
            return ok
        return s0 + half_length < stop.held_line_s

    def past_end(self, lane: Lane, ego: np.ndarray, half_length: float) -> bool:
        """Is the ego's front (``half_length`` [m] ahead of its centre) past the end of
        ``lane`` at a junction? Not at a lane-section link: the change may end beyond it."""
        if lane.local_coordinates(ego[:2])[0] + half_length <= lane.length:
            return False
        return continuation(self.network, lane) is None

    @property
    def holding(self) -> bool:
        """Did the last ``hold`` hold a change (no gap), not release one?"""
        return self._held is not None and self._released_at is None

    def busy(self, ego: np.ndarray, s0: float) -> bool:
        """Is a lane change of the path pending, held or being released?"""
        return self._held is not None or self._pending(ego, s0) is not None

    def stuck_on(self, t: float) -> Lane | None:
        """The lane the ego has stood held on for ``replan_after`` seconds by time ``t``
        (``None``: not so). Asked once per hold: after it the hold goes on as before."""
        since = self._standing_since
        if self._held is None or since is None or t - since < self.config.replan_after:
            return None
        self._standing_since = math.inf
        return self._held

    def _pending(self, ego: np.ndarray, s0: float) -> tuple[Lane, Lane, float, float] | None:
        """The lanes of origin and target of a lane change ahead that the ego has not made
        yet, and where on the path it begins and ends [m]."""
        reach = max(self.config.min_lookahead, self.config.lookahead_time * float(ego[3]))
        for a, b, source, target in self._spans:
            # A held change stays pending past its span while the ego is still on its lane.
            if a > s0 + reach or (b <= s0 and source is not self._held):
                continue
            if source.is_internal or target.is_internal:
                return None
            if abs(target.local_coordinates(ego[:2])[1]) < abs(source.local_coordinates(
                    ego[:2])[1]):
                return None  # across already: finishing is safer than turning back
            return source, target, a, b
        return None


def held_reference(ref: np.ndarray, hold: Hold, d_max: float) -> tuple[np.ndarray, np.ndarray]:
    """Reference rows ``[x, y, yaw, v]`` moved from the path onto the held lane by the hold's
    weights (while held, they end at its stop and the speed is capped to stop there at
    ``d_max`` [m/s^2]), and which rows are off the path: their lane lines must be the held
    lane's (``maps.lane_lines.lines_around``), not the path's."""
    lane = hold.lane
    s_lane, _ = lane.local_coordinates_many(ref[:, :2])
    # Points before the lane (still in the junction it starts at) stay on the path: the lane's
    # frame extrapolates its first segment there, not the junction's curve.
    weight = np.where(s_lane < 0.0, 1.0, hold.weight[: len(ref)])
    held = weight <= 0.0
    s_lane = np.clip(s_lane, 0.0, lane.length)
    s_lane = np.where(held, np.minimum(s_lane, max(hold.stop_s, 0.0)), s_lane)
    on_lane = lane.positions(s_lane)
    w = weight[:, None]
    out = ref.copy()
    out[:, :2] = w * ref[:, :2] + (1.0 - w) * on_lane
    yaw = np.asarray(lane.heading_at(s_lane), dtype=float)
    yaw = ref[:, 2] + np.angle(np.exp(1j * (yaw - ref[:, 2])))  # the path's branch
    out[:, 2] = w[:, 0] * ref[:, 2] + (1.0 - w[:, 0]) * yaw
    room = np.maximum(min(hold.stop_s, lane.length) - s_lane, 0.0)
    out[:, 3] = np.where(held, np.minimum(ref[:, 3], np.sqrt(2.0 * d_max * room)), ref[:, 3])
    return out, weight < 1.0


WALL_MARGIN = 0.3
"""A held ego's body already over its line keeps at least this much room to the wall [m]."""


def held_lines(network: RoadNetwork, hold: Hold, ref: np.ndarray, weight: np.ndarray,
               ego_xy: np.ndarray, ego_half_width: float, slots: int
               ) -> tuple[np.ndarray, np.ndarray]:
    """(offset, kind) of the lines around reference rows ``ref`` held on ``hold.lane``
    (``maps.lane_lines.lines_around``), rows held fully (``weight`` 0) with the lane's line
    toward the gapless target lane made non-crossable: no gap means no crossing. Over the
    0.5 s horizon F_VE of a leader braking to a stop ahead pushed the held ego round it, over
    the broken line and into the car beside it in the target lane (Town03 seed-2000 route 24).
    Where the ego's body is over the line already, the wall stands beyond it as far as the
    lane's line stands from a centred ego (at least ``WALL_MARGIN``): no push back across at
    full lock (``line_relief``'s lesson), no further either."""
    offset, kind = lines_around(network, hold.lane, ref[:, :2], ref[:, 2], slots)
    if hold.toward is None:
        return offset, kind
    sign = 1.0 if hold.toward == "left" else -1.0
    # As far from the body as the lane's own line is from a centred ego, not nearer: F_NR
    # (eq. 15) there is what it always is, 0.3 m from the body it was 16 times that (a held
    # ego already over the line was thrown across its lane into a car passing in the next:
    # Town04 seed-4500 route 25).
    room = max(WALL_MARGIN, 0.5 * hold.lane.width - ego_half_width)
    edge = float(hold.lane.local_coordinates(ego_xy)[1]) + sign * (ego_half_width + room)
    for i in np.flatnonzero(weight <= 0.0):
        side = (kind[i] > 0) & (sign * offset[i] > 0.0)
        if not side.any():
            continue
        j = int(np.flatnonzero(side)[np.argmin(sign * offset[i][side])])  # the lane's own
        offset[i, j] = sign * max(sign * offset[i, j], sign * edge)
        kind[i, j] = int(LineKind.NON_CROSSABLE)
    return offset, kind
