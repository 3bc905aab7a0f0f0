"""CARLA leaderboard 1.0 route files: read and write them, snap their waypoints to the network's
lanes and plan the lane-level route through them.

A route file is ``<routes>`` holding ``<route id=".." town="..">`` elements, each with
``<waypoint x y z pitch roll yaw/>`` children in CARLA's left-handed world frame (metres, yaw in
degrees clockwise seen from above). Waypoints are sparse (one every junction or so), lie up to
several metres off the lane centre and sometimes inside junctions.

Snapping does what CARLA's ``Map.get_waypoint`` does for the leaderboard (the nearest lane of
the driving type) among the lanes open to cars, ranked in this order:

1. heading within 90 deg of the waypoint's yaw (added: a waypoint beside the centre line of a
   two-way road lands in its own direction; with no such lane in reach, the nearest, logged);
2. a driving lane (OpenDRIVE type ``driving``, or untyped) before others cars may use, such as
   parking lanes, as ``get_waypoint``'s ``LaneType.Driving``;
3. the best ``LaneMatch.score`` (distance plus 2 m per radian of heading error), plus
   ``JUNCTION_LANE_PENALTY`` on junction lanes: inside a junction this picks the connection the
   yaw follows, at its edge the lane leading in or out.

No lane open to cars within ``SNAP_RADIUS`` refuses the waypoint.

Planning joins ``RoadNetwork.route`` legs between consecutive waypoints. Each waypoint is first
put on a normal lane, where a route can begin and end: on its own lane, kept ``END_MARGIN`` from
the lane's ends (so a point on the seam of two lanes belongs to one leg end only); a waypoint on
a junction lane is put at the start of the lane that junction lane leads onto (the turn it
asks for is then the exit it forces), except the last, which is put at the end of the lane
leading into it (SUMO routes cannot end inside a junction; ``RoadNetwork.route`` does the same).
Consecutive waypoints that end up within ``_SAME_PLACE`` (1 m) of each other get no leg: CARLA
towns have edges of a few decimetres, where two waypoints can land a hair apart in either order.
"""

from __future__ import annotations

import logging
import math
import xml.etree.ElementTree as ET
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

from udmc_sumo.angles import wrap_angle
from udmc_sumo.maps.carla_frame import carla_to_map, map_to_carla
from udmc_sumo.maps.lane import Lane, LaneMatch
from udmc_sumo.maps.network import RoadNetwork
from udmc_sumo.maps.routing import Route

log = logging.getLogger(__name__)

SNAP_RADIUS = 15.0
"""A waypoint farther than this from every lane open to the vehicle class is refused [m]."""

DRIVING_LANE_TYPES = frozenset({"driving", ""})
"""OpenDRIVE lane types of lanes for driving along ('' where the network has no types, and on
junction lanes)."""

JUNCTION_LANE_PENALTY = 1.0
"""[m] added to a junction lane's match score: a normal lane at most this much farther wins."""

END_MARGIN = 1.0
"""Leg ends stay this far inside their lane's ends (at most half the lane) [m]."""

_LEG_RADIUS = 0.5
"""Search radius of the legs' ``RoadNetwork.route`` calls [m]: the leg ends lie on their lane's
centreline, and the next lane (3 m or more away) must not compete."""

_SAME_PLACE = 1.0
"""Leg ends closer than this are one place: no leg between them [m]."""

_SEAM = 0.3
"""Where a junction lane ends, the next lane's start lies within this [m]."""

_MAX_HOPS = 8
"""Junction lanes chain at most this many times."""


# ------------------------------------------------------------------------------------------
# The file
# ------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class RouteWaypoint:
    """One ``<waypoint>``, CARLA frame: position [m], angles [deg]."""

    x: float
    y: float
    z: float = 0.0
    pitch: float = 0.0
    roll: float = 0.0
    yaw: float | None = None
    """None when the file gives none (then no heading preference when snapping)."""

    def map_pose(self, net_offset: tuple[float, float]) -> tuple[float, float, float | None]:
        """``(x, y, heading [rad] or None)`` in the network's map frame."""
        x, y, h = carla_to_map(self.x, self.y, 0.0 if self.yaw is None else self.yaw, net_offset)
        return x, y, None if self.yaw is None else h

    @classmethod
    def from_map(cls, x: float, y: float, heading: float,
                 net_offset: tuple[float, float]) -> RouteWaypoint:
        cx, cy, yaw = map_to_carla(x, y, heading, net_offset)
        return cls(round(cx, 3), round(cy, 3), 0.0, 0.0, 0.0, round(yaw, 3))


@dataclass(frozen=True)
class RouteSpec:
    """One ``<route>``: its id, town and waypoints in order."""

    id: str
    town: str
    waypoints: tuple[RouteWaypoint, ...]


_ATTRS = ("x", "y", "z", "pitch", "roll", "yaw")


def read_route_file(path: Path | str) -> list[RouteSpec]:
    """All routes of a leaderboard 1.0 route file, in file order.

    FileNotFoundError if missing; ValueError (naming the file, route and waypoint) if it is not
    such a file: not XML, root not ``<routes>``, a route without id or waypoints, a repeated id, a
    coordinate that is not a finite number.
    """
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"route file not found: {path}")
    try:
        root = ET.parse(path).getroot()
    except ET.ParseError as exc:
        raise ValueError(f"{path}: not an XML route file: {exc}") from exc
    if root.tag != "routes":
        raise ValueError(f"{path}: expected a <routes> root element, got <{root.tag}>")
    out: list[RouteSpec] = []
    seen: set[str] = set()
    for k, elem in enumerate(root.iter("route")):
        rid = elem.get("id")
        if not rid:
            raise ValueError(f"{path}: route number {k} has no id")
        if rid in seen:
            raise ValueError(f"{path}: route id {rid!r} appears twice")
        seen.add(rid)
        wps = tuple(_read_waypoint(w, path, rid, i) for i, w in enumerate(elem.iter("waypoint")))
        if not wps:
            raise ValueError(f"{path}: route {rid} has no <waypoint>")
        out.append(RouteSpec(rid, elem.get("town", ""), wps))
    if not out:
        raise ValueError(f"{path}: no <route> in the file")
    return out


def _read_waypoint(elem: ET.Element, path: Path, rid: str, index: int) -> RouteWaypoint:
    values: dict[str, float] = {}
    for name in _ATTRS:
        text = elem.get(name)
        if text is None:
            if name in ("x", "y"):
                raise ValueError(f"{path}: route {rid} waypoint {index} has no {name}")
            continue
        try:
            v = float(text)
        except ValueError:
            v = math.nan
        if not math.isfinite(v):
            raise ValueError(f"{path}: route {rid} waypoint {index}: {name}={text!r} is not a "
                             f"finite number")
        values[name] = v
    return RouteWaypoint(**values)


def write_route_file(path: Path | str, routes: Sequence[RouteSpec], comment: str = "") -> None:
    """Write ``routes`` as a leaderboard 1.0 route file (``comment`` goes in an XML comment
    after the declaration: where the routes come from)."""
    root = ET.Element("routes")
    for spec in routes:
        r = ET.SubElement(root, "route", id=spec.id, town=spec.town)
        for w in spec.waypoints:
            attrs = {"x": w.x, "y": w.y, "z": w.z, "pitch": w.pitch, "roll": w.roll}
            if w.yaw is not None:
                attrs["yaw"] = w.yaw
            ET.SubElement(r, "waypoint", {k: _number(v) for k, v in attrs.items()})
    ET.indent(root, space="   ")
    body = ET.tostring(root, encoding="unicode")
    note = f"<!-- {comment.replace('--', '- -')} -->\n" if comment else ""
    Path(path).write_text(f'<?xml version="1.0" encoding="UTF-8"?>\n{note}{body}\n',
                          encoding="utf-8")


def _number(v: float) -> str:
    """Shortest text for ``v`` to the micrometre (route files are written by hand too)."""
    text = f"{v:.6f}".rstrip("0").rstrip(".")
    return "0" if text in ("-0", "") else text


# ------------------------------------------------------------------------------------------
# Snapping
# ------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class SnappedWaypoint:
    """A waypoint put on a lane (map frame)."""

    index: int
    """Position of the waypoint in its route."""
    xy: tuple[float, float]
    """The waypoint as given, in the map frame [m]."""
    heading: float | None
    """Its heading [rad], None if the file gave no yaw."""
    match: LaneMatch
    """The lane it snapped to, with its position ``s``, offset ``r`` and ``distance`` [m]."""

    @property
    def lane(self) -> Lane:
        return self.match.lane

    @property
    def distance_m(self) -> float:
        """Snapping distance: from the waypoint to the lane's centreline [m]."""
        return self.match.distance


def snap_waypoint(network: RoadNetwork, xy: Sequence[float], heading: float | None,
                  label: str, vclass: str = "passenger", max_dist: float = SNAP_RADIUS
                  ) -> LaneMatch:
    """The lane a waypoint lies on (see the module docstring); ValueError, one line starting
    with ``label`` (e.g. "route 3 waypoint 5"), when no lane open to ``vclass`` is within
    ``max_dist`` [m]."""
    near = network.locate(xy, heading=None, vclass=vclass, max_dist=max_dist)
    if not near:
        raise ValueError(f"{label} at map ({xy[0]:.2f}, {xy[1]:.2f}) is not within "
                         f"{max_dist:g} m of a lane open to {vclass} in {network.path.name}")
    if heading is not None:
        near = [LaneMatch(m.lane, m.s, m.r, m.distance,
                          wrap_angle(heading - m.lane.heading_at(min(max(m.s, 0.0),
                                                                     m.lane.length))))
                for m in near]
    best = min(near, key=_rank)
    if best.heading_error is not None and abs(best.heading_error) > math.pi / 2:
        log.warning("%s: no lane within %g m runs its way (yaw off by > 90 deg); took the "
                    "nearest, %s at %.2f m, %.0f deg off", label, max_dist, best.lane.id,
                    best.distance, math.degrees(best.heading_error))
    return best


def _rank(m: LaneMatch) -> tuple[bool, bool, float]:
    """Sort key of a snapping candidate, best lowest: heading within 90 deg of the waypoint's,
    then a driving lane (CARLA's ``get_waypoint`` looks for ``LaneType.Driving``: parking lanes
    that cars may use come after), then ``score`` plus ``JUNCTION_LANE_PENALTY`` on junction
    lanes. The junction lanes that start where a lane ends overlap it and each other there and
    lead off in every direction the junction has; CARLA towns have lanes of a few decimetres at
    junctions, beside which a waypoint with a metre of offset is as near to a junction lane as
    to its own."""
    against = m.heading_error is not None and abs(m.heading_error) > math.pi / 2
    driving = m.lane.lane_type in DRIVING_LANE_TYPES
    return against, not driving, m.score + (JUNCTION_LANE_PENALTY if m.lane.is_internal
                                            else 0.0)


# ------------------------------------------------------------------------------------------
# Planning
# ------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class PlannedRoute:
    """A route of a benchmark: where its waypoints snapped and the lane-level route through
    them."""

    id: str
    town: str
    waypoints: tuple[SnappedWaypoint, ...]
    route: Route
    """Joined route through every waypoint in order; ``start_offset_m`` / ``goal_offset_m``
    are the first and last waypoints' snapping distances."""

    @property
    def snap_distances(self) -> tuple[float, ...]:
        """Snapping distance of each waypoint [m]."""
        return tuple(w.distance_m for w in self.waypoints)

    @property
    def length_m(self) -> float:
        return self.route.length_m

    def to_spec(self, net_offset: tuple[float, float]) -> RouteSpec:
        """This route as a route-file entry: its waypoints on their lanes' centrelines, CARLA
        frame, yaw along the lane."""
        wps = []
        for w in self.waypoints:
            lane, s = w.lane, min(max(w.match.s, 0.0), w.lane.length)
            x, y = lane.position(s)
            wps.append(RouteWaypoint.from_map(x, y, float(lane.heading_at(s)), net_offset))
        return RouteSpec(self.id, self.town, tuple(wps))


def plan_route(network: RoadNetwork, spec: RouteSpec, vclass: str = "passenger",
               max_dist: float = SNAP_RADIUS) -> PlannedRoute:
    """Snap every waypoint of ``spec`` and plan the route through all of them in order.

    ValueError naming the route (and waypoint) when a waypoint cannot be snapped, when two
    consecutive waypoints are not connected for ``vclass``, or when a route has one waypoint.
    """
    if len(spec.waypoints) < 2:
        raise ValueError(f"route {spec.id} has {len(spec.waypoints)} waypoint(s); a route needs "
                         f"a start and a goal")
    snaps = []
    for i, w in enumerate(spec.waypoints):
        x, y, h = w.map_pose(network.net_offset)
        m = snap_waypoint(network, (x, y), h, f"route {spec.id} waypoint {i}", vclass, max_dist)
        snaps.append(SnappedWaypoint(i, (x, y), h, m))
        log.debug("route %s waypoint %d -> %s s=%.1f (%.2f m)", spec.id, i, m.lane.id, m.s,
                  m.distance)
    return plan_through(network, spec.id, spec.town, snaps, vclass)


def plan_through(network: RoadNetwork, route_id: str, town: str,
                 snaps: Sequence[SnappedWaypoint], vclass: str = "passenger") -> PlannedRoute:
    """The route through already snapped waypoints (see ``plan_route``)."""
    ends = [_leg_end(network, w, k == len(snaps) - 1, route_id, vclass)
            for k, w in enumerate(snaps)]
    legs: list[Route] = []
    k = 0  # waypoint the next leg starts from
    for j in range(1, len(ends)):
        (p, h), (q, _) = ends[k], ends[j]
        if math.dist(p, q) < _SAME_PLACE:
            # Two waypoints in one place (on the seam of a short edge, say): a leg between them
            # would be a loop when the second lands a hair behind the first.
            log.debug("route %s: waypoint %d is where waypoint %d is; no leg", route_id, j, k)
            continue
        try:
            leg = network.route(p, q, start_heading=h, vclass=vclass, search_radius=_LEG_RADIUS)
        except ValueError as exc:
            raise ValueError(f"route {route_id}: no way from waypoint {k} to waypoint {j}: "
                             f"{exc}") from exc
        legs.append(leg)
        k = j
    if not legs:
        raise ValueError(f"route {route_id}: all its waypoints lie within {_SAME_PLACE:g} m of "
                         f"one place; a route needs a start and a goal")
    edges: list[str] = list(legs[0].edges)
    for leg in legs[1:]:
        # A leg begins where the previous one ended, on the same edge (END_MARGIN keeps both
        # ends off the seams between edges).
        edges.extend(leg.edges[1:] if leg.edges[0] == edges[-1] else leg.edges)
    first, last = legs[0], legs[-1]
    route = Route(edges=tuple(edges), start_lane=first.start_lane, start_s=first.start_s,
                  goal_lane=last.goal_lane, goal_s=last.goal_s,
                  start_offset_m=snaps[0].distance_m, goal_offset_m=snaps[-1].distance_m,
                  length_m=sum(leg.length_m for leg in legs))
    log.info("route %s: %d waypoints, %d edges, %.1f m, snapped within %.2f m", route_id,
             len(snaps), len(edges), route.length_m, max(w.distance_m for w in snaps))
    return PlannedRoute(route_id, town, tuple(snaps), route)


def _leg_end(network: RoadNetwork, w: SnappedWaypoint, last: bool, route_id: str, vclass: str
             ) -> tuple[tuple[float, float], float]:
    """Point on a normal lane's centreline where the legs meet at waypoint ``w``, and the
    lane's heading there."""
    lane = w.lane
    if lane.is_internal:
        lane = _leave_junction(network, lane, forward=not last, vclass=vclass)
        if lane is None:
            raise ValueError(f"route {route_id} waypoint {w.index} lies on junction lane "
                             f"{w.lane.id}, which joins no normal lane open to {vclass}")
        s = 0.0 if not last else lane.length
    else:
        s = w.match.s
    margin = min(END_MARGIN, 0.5 * lane.length)
    s = min(max(s, margin), lane.length - margin)
    x, y = lane.position(s)
    return (x, y), float(lane.heading_at(s))


def _leave_junction(network: RoadNetwork, lane: Lane, forward: bool, vclass: str
                    ) -> Lane | None:
    """The normal lane a junction lane leads onto (``forward``) or comes from, following
    chained junction lanes; found geometrically, where one lane's end meets the other's start
    heading the same way."""
    for _ in range(_MAX_HOPS):
        at = lane.length if forward else 0.0
        p, h = lane.position(at), float(lane.heading_at(at))
        near = network.locate(p, heading=h, vclass=vclass, max_dist=_SEAM,
                              max_heading_error=math.pi / 4)
        joined = [m for m in near if m.lane is not lane
                  and abs(m.s - (0.0 if forward else m.lane.length)) <= _SEAM]
        if not joined:
            return None
        normal = [m for m in joined if not m.lane.is_internal]
        if normal:
            return normal[0].lane
        lane = joined[0].lane
    return None
