"""Standing vehicle stop line: the ego stops before a standing vehicle whose body is in its way.

Not in the paper. There F_VE (eq. 19) and F_TTC (eqs. 20-21) alone keep the ego off other
vehicles; F_VE is felt over the 0.5 s horizon, 4 m at 8 m/s, too late to stop, and F_TTC acts on
the leader only, a vehicle whose centre is in the ego's lane heading its way. A car standing at
an angle inside a junction (waiting to turn across, its nose in the ego's lane, its centre
beside it) is neither: on a Town04 route the ego drove into one at 5 m/s, braking only when
F_VE rose in the last metres. Here a vehicle standing on the path ahead, by its footprint, not
its centre, puts a virtual stop line ``gap`` before its nearest point in the ego's way: the TL
field switches on there and the reference stops, as for a red light or a pedestrian.

A car standing in the ego's lane, heading its way, is left to F_TTC where the ego may pass it
in the next lane. Where it may not, F_TTC and F_VE alone let the ego creep on: at walking pace
the 0.5 s horizon sees 0.2 m of the road, the fields' pull there is smaller than the tracking
cost's, and the gap closes by centimetres a second until contact (Town10HD, a car stuck in the
junction ahead; a queue at a red light on a two-lane road). So that car gets the line too when
it stands in a junction (no lane changes there), on a lane with no neighbour the ego may change
to, or in the queue before a light ahead (the ego stops behind a queue, not in it).

A car crossing the ego's way slowly inside a junction, starting up or creeping through, is as
much in its way for the next seconds: over the 0.5 s horizon F_VE felt one at 2 m/s about 5 m
off, too late (Town10HD seed-2500 route 29). It gets the line before its body swept along its
velocity over ``crossing_time``.

Stopping behind such a car, the ego keeps its lane (``keep_lane``): the car's F_VE, rising as
the ego closes in at walking pace, pushed it sideways over the broken line, and it stood at the
light in the next lane; at green it cut back across to its path, into the car there (Town03
seed-2500 route 24). Its lane's crossable lines are non-crossable up to the stop, unless the
path itself changes lanes before it or the ego is partly out of its lane already.
"""

from __future__ import annotations

import math
from collections.abc import Iterable
from dataclasses import dataclass

import numpy as np

from udmc_sumo.checks import check_positive
from udmc_sumo.control.agent_slots import LEADER_LANE_MARGIN, LEADER_SAME_WAY_COS
from udmc_sumo.control.rules.followers import SAME_WAY_COS
from udmc_sumo.maps.lane_lines import LineKind
from udmc_sumo.maps.network import RoadNetwork
from udmc_sumo.maps.reference_path import ReferencePath
from udmc_sumo.observation import Agent

_OUTLINE = np.array([(u, v) for u in (-0.5, 0.0, 0.5) for v in (-0.5, 0.5)]
                    + [(-0.5, 0.0), (0.5, 0.0)])
"""Points of a vehicle's rectangle, in units of its length (first) and width: corners, side
midpoints and the middles of its ends."""


@dataclass(frozen=True)
class StandingVehicleStopConfig:
    max_speed: float = 0.5
    """Vehicles slower than this are standing [m/s]."""
    clearance: float = 0.4
    """A standing vehicle's body within the ego's half width plus this of the path is in the
    ego's way [m]."""
    gap: float = 2.0
    """Distance kept between the ego's front and the standing vehicle's body [m]."""
    lookahead: float = 40.0
    """Standing vehicles are looked for this far along the path ahead [m]."""
    min_gap: float = 0.5
    """Closer than ``gap`` already, the line stands this far before the vehicle, if the ego can
    still stop there [m]."""
    brake_decel: float = 4.0
    """Deceleration for that late stop [m/s^2]."""
    crossing_max_speed: float = 3.0
    """A vehicle slower than this crossing the ego's way inside a junction (heading more than
    45 deg off the path's) counts too, its body swept along its velocity [m/s]."""
    crossing_time: float = 2.0
    """... over this time [s]."""
    keep_lane: bool = True
    """Stopping behind the vehicle, the ego's lane's crossable lines are non-crossable."""

    def __post_init__(self) -> None:
        check_positive(self, ("max_speed", "gap", "lookahead", "min_gap", "brake_decel"),
                       ("clearance", "crossing_max_speed", "crossing_time"))
        if self.min_gap > self.gap:
            raise ValueError("min_gap must be at most gap")


def keep_lane(kind: np.ndarray, path: ReferencePath, s0: float, stop_s: float) -> np.ndarray:
    """Line kinds (``maps.lane_lines.LineKind`` values, one row per horizon step) with the
    crossable ones non-crossable, unless the path changes lanes between ``s0`` and ``stop_s``
    (the module's last paragraph)."""
    if path.changes_lanes_in(s0, stop_s):
        return kind
    out = kind.copy()
    out[out == int(LineKind.CROSSABLE)] = int(LineKind.NON_CROSSABLE)
    return out


def outline(vehicle: Agent) -> np.ndarray:
    """(8, 2) points of the vehicle's rectangle in the map frame [m]."""
    x, y, yaw = (float(v) for v in vehicle.pose)
    c, s = math.cos(yaw), math.sin(yaw)
    u = _OUTLINE[:, 0] * vehicle.length
    v = _OUTLINE[:, 1] * vehicle.width
    return np.stack([x + c * u - s * v, y + s * u + c * v], axis=1)


def _swept_outline(vehicle: Agent, config: StandingVehicleStopConfig) -> np.ndarray:
    """The vehicle's outline points where its velocity takes them over ``crossing_time``."""
    pts = outline(vehicle)
    shifts = np.linspace(0.0, config.crossing_time, 5)[:, None] * np.asarray(
        vehicle.velocity[:2], dtype=float)
    return (pts[None, :, :] + shifts[:, None, :]).reshape(-1, 2)


def standing_vehicle_line(path: ReferencePath, vehicles: Iterable[Agent], s0: float,
                          ego_half_width: float, half_length: float,
                          config: StandingVehicleStopConfig, *, v0: float = 0.0,
                          network: RoadNetwork | None = None,
                          queue_end_s: float | None = None) -> float | None:
    """Path position of the virtual stop line before the nearest standing vehicle in the ego's
    way ahead (the ego's centre at ``s0``, ``half_length`` [m] to its front, speed ``v0``), or
    ``None`` when there is none or when it is too late to stop before it.

    ``network`` tells which lanes have a neighbour to pass a car in (without it, every lane
    outside junctions has one); ``queue_end_s``: the stop line of a red light ahead, before
    which cars in the ego's lane are queued for it."""
    corridor = ego_half_width + config.clearance
    front = s0 + half_length
    best: float | None = None
    here = path.position(s0)
    near: list[tuple[Agent, bool, float]] = []
    for a in vehicles:
        crossing = (config.max_speed <= a.speed < config.crossing_max_speed
                    and a.lane_id.startswith(":"))
        if a.speed >= config.max_speed and not crossing:
            continue
        reach = 0.5 * math.hypot(a.length, a.width)  # from its centre to a corner
        if crossing:
            reach += a.speed * config.crossing_time
        if math.dist(a.pose[:2], here) > half_length + config.lookahead + reach:
            continue  # cheap: in a jam most standing cars are far off the path ahead
        near.append((a, crossing, reach))
    if not near:
        return None
    s_centres, d_centres = path.local_coordinates_many(
        np.array([a.pose[:2] for a, _, _ in near]), s_hint=s0, window=config.lookahead)
    for (a, crossing, reach), sc, dc in zip(near, s_centres.tolist(), d_centres.tolist(),
                                            strict=True):
        if abs(dc) > corridor + reach and math.dist(a.pose[:2], path.position(sc)) \
                > corridor + reach:
            continue
        if crossing and math.cos(float(a.pose[2]) - float(path.heading_at(sc))) \
                >= SAME_WAY_COS:
            continue  # going the ego's way: a leader, for F_TTC and F_VE
        if not crossing and _leader_like(path, a, sc, dc) \
                and _passable(path, network, s0, sc, queue_end_s):
            continue
        points = _swept_outline(a, config) if crossing else outline(a)
        s_points, _ = path.local_coordinates_many(points, s_hint=s0, window=config.lookahead)
        ahead = (front < s_points) & (s_points <= front + config.lookahead)
        if best is not None:
            ahead &= s_points < best
        if not ahead.any():
            continue
        # The distance to the path point, not the lateral coordinate: a point beyond the
        # search window projects onto its end with any lateral coordinate.
        gap = points[ahead] - path.position(s_points[ahead])
        inside = np.hypot(gap[:, 0], gap[:, 1]) < corridor
        if inside.any():
            best = float(s_points[ahead][inside].min())
    if best is None:
        return None
    line_s = best - config.gap
    if line_s > front:
        return _outside_junctions(path, line_s, front, 2.0 * half_length, v0, config)
    # Closer than the gap (crept up, or the car backed or turned into the way): still a line
    # if the ego can stop before touching; else F_VE and F_TTC must keep the distance.
    line_s = best - config.min_gap
    if line_s - front > v0 * v0 / (2.0 * config.brake_decel):
        return line_s
    return None


def _outside_junctions(path: ReferencePath, line_s: float, front: float, length: float,
                       v0: float, config: StandingVehicleStopConfig) -> float:
    """``line_s``, or the entry of the junction the ego (``length`` [m] long, front at ``front``,
    speed ``v0``) would stand in, stopped there: a queue that reaches back into a junction is
    waited for before it, not in it, where the crossing traffic's way is (Town01: stopped in
    the junction behind a queue, the ego was hit by the cross traffic when its light turned
    green). Kept when the ego can no longer stop before that entry."""
    for a, b, _ in path.junction_spans:
        if a < line_s and line_s - length < b:
            if a - front > v0 * v0 / (2.0 * config.brake_decel):
                return a
            break
    return line_s


def _leader_like(path: ReferencePath, vehicle: Agent, s: float, d: float) -> bool:
    """Is the vehicle's centre (path coordinates ``s``, ``d``) in the ego's lane, heading its
    way (``agent_slots.leader_index``'s test)? Such a car gets F_TTC, and the OCP decides
    between stopping behind it and passing it in the next lane (Multi-lane ACC's standing cars);
    a stop line would forbid the pass."""
    return (abs(d) <= 0.5 * float(path.lane_at(s).width) + LEADER_LANE_MARGIN
            and math.cos(float(vehicle.pose[2]) - float(path.heading_at(s)))
            >= LEADER_SAME_WAY_COS)


def _passable(path: ReferencePath, network: RoadNetwork | None, s0: float, s: float,
              queue_end_s: float | None) -> bool:
    """May the ego (centre at ``s0``) pass a car standing in its lane at path position ``s``
    in a neighbouring lane?"""
    if queue_end_s is not None and s < queue_end_s:
        return False
    if path.in_junction(s) or path.in_junction(s0):
        return False
    if network is None:
        return True
    lane = path.lane_at(s)
    left, right = network.left_of(lane), network.right_of(lane)
    return ((left is not None and left.allows("passenger") and lane.can_change_left())
            or (right is not None and right.allows("passenger") and lane.can_change_right()))
