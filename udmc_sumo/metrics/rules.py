"""Traffic rule violations (the paper's TRV), judged geometrically on the road network.

Five points of the ego are watched: its centre and its four wheels (on the axles, ``lf`` ahead of
and ``lr`` behind the centre, at the body's sides). Four kinds of violation are events:

``marking``
    A point is beyond a line it must not cross: a ``SOLID`` line to a same-direction lane, the
    ``ROAD_EDGE`` or the ``OPPOSING`` boundary (``maps.lane.Marking``). The lines are the sides
    of the ego's *home lane*: the same-direction vehicle lane that contains the ego's centre (kept
    while the centre is off every lane). A point is beyond a side when its lateral offset from the
    home lane's centreline exceeds half the lane width (plus ``marking_tolerance_m``) while it is
    level with the lane (``0 <= s <= length``). Crossing a ``BROKEN`` line is allowed; lanes inside
    junctions have no lines. While the ego straddles the line of a lane change, the line is judged
    as seen from the lane the ego came from, so a line that may be crossed one way only is judged
    by the side the crossing started from. A point beyond a ``ROAD_EDGE`` that is on another
    same-direction vehicle lane (split or merging roads) or in a junction area, or beyond an
    ``OPPOSING`` boundary but on a same-direction lane, is on the road and not counted. One event
    per kind of line lasts while any point is beyond such a line.
``off_road``
    The ego's centre is on no vehicle lane (of either direction) and in no junction area.
``wrong_way``
    The ego's centre is on a normal lane whose direction differs from the ego's heading by more
    than ``wrong_way_heading_deg`` and on no lane within 90 deg of its heading.
``red_light``
    The ego's front bumper passes a stop line (from before it to at or beyond it, within the stop
    line's width, heading within 90 deg of the lane) while the signal of the link the ego takes was
    red (``LightState.RED``, red-yellow included) at the step before the crossing, i.e. what the
    Driver saw when it decided to go on. Entering on yellow is allowed, whatever the light shows
    once the ego is in the junction. The link is the one from the stop line's lane to the next edge
    of the ego's route; off the route (no such link), the most permissive link of that lane
    decides, so that a violation is never claimed on a guess.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from udmc_sumo.facts import StepFacts
from udmc_sumo.maps.connections import StopLine
from udmc_sumo.maps.lane import SEAM_TOLERANCE, Lane, LaneMatch, Marking
from udmc_sumo.maps.network import RoadNetwork
from udmc_sumo.maps.routing import Route
from udmc_sumo.metrics.config import MetricsConfig
from udmc_sumo.metrics.events import Detail, Event, EventTracker
from udmc_sumo.metrics.geometry import wheel_points
from udmc_sumo.observation import LightState, Observation
from udmc_sumo.vehicle import VehicleParams

POINT_NAMES = ("centre", "front_left", "front_right", "rear_left", "rear_right")

_LANE_SEARCH = 4.5
"""[m] around the centre searched for lanes: more than half the widest lane."""

_PERMISSIVE = {LightState.GREEN: 0, LightState.OFF: 1, LightState.YELLOW: 2, LightState.RED: 3}


def _wrap(a: float) -> float:
    w = math.remainder(a, 2.0 * math.pi)
    return math.pi if w == -math.pi else w


@dataclass(frozen=True)
class _StopGroup:
    """The links leaving one incoming lane's stop line."""

    lane_id: str
    edge_id: str
    xy: np.ndarray
    direction: np.ndarray
    width: float
    links: tuple[StopLine, ...]


def _heading_error(m: LaneMatch, yaw: float) -> float:
    s = min(max(m.s, 0.0), m.lane.length)
    return abs(_wrap(yaw - m.lane.heading_at(s)))


def _union_points(old: Detail, new: Detail) -> Detail:
    merged = dict(old)
    merged["points"] = sorted(set(old.get("points", [])) | set(new.get("points", [])))
    return merged


def _on_a_seam(m: LaneMatch) -> bool:
    """Is the matched point on the sliver beside the lane, within ``SEAM_TOLERANCE`` of its
    side? Neighbouring lanes' polylines do not share their sides exactly: on a curve of
    Town04's road 35 a centre changing lanes was 1.2 mm beyond the side of both lanes, and
    counted a collision with the layout."""
    return (abs(m.r) <= 0.5 * m.lane.width + SEAM_TOLERANCE
            and -SEAM_TOLERANCE <= m.s <= m.lane.length + SEAM_TOLERANCE)


class RuleMonitor:
    """Watches one episode's ego for the rule violations described in the module docstring."""

    def __init__(self, network: RoadNetwork, route: Route, vehicle: VehicleParams, dt: float,
                 config: MetricsConfig) -> None:
        self.network, self.vehicle, self.dt, self.config = network, vehicle, dt, config
        self._next_edge = dict(itertools.pairwise(route.edges))
        self._home: Lane | None = None
        self._came_from: Lane | None = None
        self._prev_front: np.ndarray | None = None
        self._prev_tls: dict[str, tuple[LightState, ...]] = {}
        self._wrong_way_cos = math.cos(math.radians(config.wrong_way_heading_deg))
        merge = config.event_merge_s
        self.marking = EventTracker("marking", dt, merge, _union_points)
        self.off_road = EventTracker("off_road", dt, merge)
        self.wrong_way = EventTracker("wrong_way", dt, merge)
        # Each crossing of a stop line is its own event: no merging.
        self.red_light = EventTracker("red_light", dt, 0.0)
        self._stops = self._stop_groups(network.stop_lines)
        self._stop_xy = (np.array([g.xy for g in self._stops]) if self._stops
                         else np.zeros((0, 2)))

    @staticmethod
    def _stop_groups(stop_lines: Sequence[StopLine]) -> list[_StopGroup]:
        by_lane: dict[str, list[StopLine]] = {}
        for sl in stop_lines:
            by_lane.setdefault(sl.lane_id, []).append(sl)
        out = []
        for lane_id, links in sorted(by_lane.items()):
            first = links[0]
            out.append(_StopGroup(
                lane_id=lane_id, edge_id=lane_id.rsplit("_", 1)[0], xy=np.asarray(first.xy),
                direction=np.array([math.cos(first.heading), math.sin(first.heading)]),
                width=first.width, links=tuple(links)))
        return out

    @property
    def events(self) -> list[Event]:
        return [*self.marking.events, *self.off_road.events, *self.wrong_way.events,
                *self.red_light.events]

    # -- each step ----------------------------------------------------------------------------
    def step(self, obs: Observation, facts: StepFacts) -> dict[str, Any]:
        x, y, yaw = (float(v) for v in obs.ego[:3])
        centre = np.array([x, y])
        near = [m for m in self.network.locate(centre, vclass=None, max_dist=_LANE_SEARCH)
                if m.lane.is_vehicle_lane]
        matches = [m for m in near if m.inside]
        errors = [_heading_error(m, yaw) for m in matches]  # once per match: a lane lookup each
        same = [m for _, _, m in sorted(
            ((m.distance + 2.0 * e, m.lane.id, m) for m, e in zip(matches, errors, strict=True)
             if e <= 0.5 * math.pi), key=lambda t: (t[0], t[1]))]
        self._update_home(centre, same)

        # off the drivable area / against the traffic
        off_road = (not matches and self.network.junction_at(centre) is None
                    and not any(_on_a_seam(m) for m in near))
        opposite = [m for m, e in zip(matches, errors, strict=True) if not m.lane.is_internal
                    and math.cos(e) < self._wrong_way_cos]
        wrong_way = bool(opposite) and not same
        if off_road:
            self.off_road.update(obs.time, obs.step, {"off_road": {
                "lane": self._home.id if self._home is not None else ""}}, other=lambda k: "")
        if wrong_way:
            self.wrong_way.update(obs.time, obs.step, {"wrong_way": {
                "lane": opposite[0].lane.id}}, other=lambda k: "")

        # lines
        points = np.vstack([centre, wheel_points(x, y, yaw, self.vehicle.lf, self.vehicle.lr,
                                                 self.vehicle.width)])
        over = self._over_lines(points, yaw)
        active: dict[Any, Detail] = {}
        for name, side, marking, lane_id in over:
            d = active.setdefault(marking.value, {"marking": marking.value, "side": side,
                                                  "lane": lane_id, "points": []})
            d["points"].append(name)
        self.marking.update(obs.time, obs.step, active, other=lambda k: "")

        # stop lines
        red = self._red_light(obs, facts, centre, yaw)
        return {
            "home_lane": self._home.id if self._home is not None else "",
            "marking_over": ",".join(sorted(active)),
            "points_over": len({name for name, *_ in over}),
            "off_road": off_road,
            "wrong_way": wrong_way,
            "red_light": red,
        }

    def _update_home(self, centre: np.ndarray, same: list[LaneMatch]) -> None:
        home = self._home
        if home is not None and any(m.lane is home for m in same):
            return
        if not same:
            return  # off every lane of its direction: the lane it left keeps its lines
        neighbours = () if home is None else (self.network.left_of(home),
                                              self.network.right_of(home))
        # A lane change lands on a neighbour; among overlapping lanes prefer it.
        new = next((m.lane for m in same if m.lane in neighbours), same[0].lane)
        lateral = home is not None and not home.is_internal and new in neighbours
        self._came_from = home if lateral else None
        self._home = new

    def _over_lines(self, points: np.ndarray, yaw: float
                    ) -> list[tuple[str, str, Marking, str]]:
        """(point name, side, marking, lane id) of the points beyond a line they must not cross."""
        home = self._home
        if home is None or home.is_internal:
            self._came_from = None
            return []
        s, r = home.local_coordinates_many(points)
        half = 0.5 * home.width + self.config.marking_tolerance_m
        came = self._came_from
        left_nb, right_nb = self.network.left_of(home), self.network.right_of(home)
        out = []
        straddling = False
        for name, si, ri in zip(POINT_NAMES, s, r, strict=True):
            if not 0.0 <= si <= home.length or abs(ri) <= half:
                continue
            side = "left" if ri > 0 else "right"
            marking, lane = (home.left, home) if side == "left" else (home.right, home)
            if came is not None and came is (left_nb if side == "left" else right_nb):
                # Still straddling the line of the lane change: judge it from where it began.
                straddling = True
                marking, lane = (came.right if side == "left" else came.left), came
            if marking.crossable or marking is Marking.NONE:
                continue
            if marking.is_boundary and self._on_road_anyway(points[POINT_NAMES.index(name)],
                                                            yaw, marking):
                continue
            out.append((name, side, marking, lane.id))
        if not straddling:
            self._came_from = None
        return out

    def _on_road_anyway(self, p: np.ndarray, yaw: float, marking: Marking) -> bool:
        """Is a point beyond a boundary still on a same-direction road (or in a junction)?"""
        for m in self.network.locate(p, vclass=None, max_dist=_LANE_SEARCH):
            if m.inside and m.lane.is_vehicle_lane and _heading_error(m, yaw) <= 0.5 * math.pi:
                return True
        return marking is Marking.ROAD_EDGE and self.network.junction_at(p) is not None

    def _red_light(self, obs: Observation, facts: StepFacts, centre: np.ndarray,
                   yaw: float) -> bool:
        heading = np.array([math.cos(yaw), math.sin(yaw)])
        front = centre + 0.5 * self.vehicle.length * heading
        prev_front, prev_tls = self._prev_front, self._prev_tls
        self._prev_front, self._prev_tls = front, dict(facts.tls_states)
        if prev_front is None or not self._stops:
            return False
        reach = float(np.linalg.norm(front - prev_front)) + 5.0
        near = np.flatnonzero(np.linalg.norm(self._stop_xy - front, axis=1) <= reach)
        crossed_red = False
        for i in near:
            g = self._stops[i]
            if float(heading @ g.direction) <= 0.0:
                continue
            before = float((prev_front - g.xy) @ g.direction)
            after = float((front - g.xy) @ g.direction)
            if not (before < 0.0 <= after):
                continue
            # Where the front passed the line, by linear interpolation between the two steps.
            cross = prev_front + (front - prev_front) * (-before / (after - before))
            normal = np.array([-g.direction[1], g.direction[0]])
            if abs(float((cross - g.xy) @ normal)) > 0.5 * g.width:
                continue
            state, link = self._link_state(g, prev_tls)
            if state is LightState.RED:
                crossed_red = True
                self.red_light.update(obs.time, obs.step, {(link.tls_id, g.lane_id): {
                    "lane": g.lane_id, "link": link.link_index,
                    "speed_mps": round(float(obs.ego[3]), 3)}}, other=lambda k: k[0])
        return crossed_red

    def _link_state(self, g: _StopGroup, tls: dict[str, tuple[LightState, ...]]
                    ) -> tuple[LightState, StopLine]:
        """State of the link the ego takes at stop line ``g`` (see the module docstring)."""
        nxt = self._next_edge.get(g.edge_id)
        links = [sl for sl in g.links if sl.to_lane.rsplit("_", 1)[0] == nxt] or list(g.links)

        def state(sl: StopLine) -> LightState:
            states = tls.get(sl.tls_id, ())
            return states[sl.link_index] if sl.link_index < len(states) else LightState.OFF

        best = min(links, key=lambda sl: _PERMISSIVE[state(sl)])
        return state(best), best
