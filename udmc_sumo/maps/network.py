"""The road network as the controller sees it: lanes with a Frenet-like frame, lane markings,
point-to-lane lookup, routes, stop lines and junction areas, read from a SUMO ``.net.xml``.

Lane frame (the HighwayEnv lane contract): ``s`` runs along the centreline, ``r`` is the signed
lateral offset, positive to the left of the driving direction. ``s`` is measured in SUMO's lane
positions, i.e. the 2-D arc length scaled by ``length / geometric length`` (the two differ only
on sloped lanes or lanes whose length netconvert set explicitly), so ``s`` can go straight into
TraCI (``departPos``, ``moveTo``, ``getDrivingDistance``). The frame is piecewise linear: on the
inner side of a bend, points near a shape vertex belong to both adjacent segments and map to the
nearer one, and on the outer side the wedge between two segment normals maps to the vertex.
Off the ends, ``s < 0`` and ``s > length`` extrapolate the first and last segments.

Markings (``Lane.left`` / ``Lane.right``) describe each side of a lane as seen from the lane:

* ``BROKEN``: a crossable line to a same-direction vehicle lane (SUMO lets vehicles change);
* ``SOLID``: a line to a same-direction vehicle lane that must not be crossed (SUMO's
  ``changeLeft``/``changeRight`` forbid it; ``opendrive.convert`` writes them from road marks);
* ``ROAD_EDGE``: the edge of the carriageway: curb, shoulder, sidewalk, median, or nothing;
* ``OPPOSING``: the boundary to the opposite direction (a reverse edge runs alongside);
* ``NONE``: lanes inside junctions (internal lanes, crossings, walking areas) have no lines.

``crossable`` is true for ``BROKEN`` only. ``NONE`` is *not* crossable: inside a junction there is
no neighbour lane to change to (SUMO does not change lanes on internal lanes either); a controller
that needs to know it is free of lines there should test ``marking is Marking.NONE``.

A *vehicle lane* is a lane open to at least one road motor vehicle class (passenger, bus, truck,
motorcycle, ...); sidewalks (pedestrian-only), shoulders and medians (closed to all) and parking
lanes closed to ordinary traffic are not.
"""

from __future__ import annotations

import enum
import itertools
import logging
import math
import xml.etree.ElementTree as ET
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from types import MappingProxyType
from typing import Any

import numpy as np
import sumolib
from scipy.spatial import cKDTree
from sumolib.net.lane import (
    SUMO_ROAD_MOTOR_CLASSES,
    SUMO_VEHICLE_CLASSES,
    SUMO_VEHICLE_CLASSES_DEPRECATED,
)

from udmc_sumo.angles import wrap_angle

log = logging.getLogger(__name__)

VEHICLE_CLASSES: frozenset[str] = frozenset(SUMO_ROAD_MOTOR_CLASSES)
"""Classes that make a lane a vehicle lane."""

ALL_CLASSES: frozenset[str] = frozenset(SUMO_VEHICLE_CLASSES - SUMO_VEHICLE_CLASSES_DEPRECATED)

INDEX_SPACING = 0.5
"""Spacing of the centreline samples in the spatial index [m]."""

HEADING_WEIGHT = 2.0
"""Metres of distance one radian of heading error is worth when ranking lane matches."""

ROUTE_LENGTH_WEIGHT = 0.01
"""Metres of match distance one metre of route length is worth when choosing start/goal lanes:
among reachable candidates the closest match wins unless another is much shorter to drive."""

LANE_FOLLOW_PENALTY = 2.0
"""[m] added to a start lane from which the route's next edge cannot be reached by the lane
changes the markings allow (SUMO's traffic would get stuck; the ego would have to cross a line)."""


class Marking(enum.Enum):
    BROKEN = "broken"
    SOLID = "solid"
    ROAD_EDGE = "road_edge"
    OPPOSING = "opposing"
    NONE = "none"

    @property
    def crossable(self) -> bool:
        """A lane change across this side is allowed (there is a lane and no line forbids it)."""
        return self is Marking.BROKEN

    @property
    def is_boundary(self) -> bool:
        """The side ends the drivable carriageway of this direction."""
        return self in (Marking.ROAD_EDGE, Marking.OPPOSING)


# ------------------------------------------------------------------------------------------
# Lane
# ------------------------------------------------------------------------------------------
@dataclass(frozen=True, eq=False)
class Lane:
    """One SUMO lane with its frame. Compared by identity (one object per lane in a network)."""

    id: str
    edge_id: str
    index: int
    shape: np.ndarray
    """(n, 2) centreline vertices [m], read-only."""
    length: float
    """SUMO's lane length [m]; ``s`` runs from 0 to this."""
    width: float
    speed_limit: float
    allowed: frozenset[str]
    """Vehicle classes allowed on the lane."""
    function: str
    """``normal``, ``internal``, ``crossing`` or ``walkingarea``."""
    left: Marking = Marking.NONE
    right: Marking = Marking.NONE
    change_left: frozenset[str] = ALL_CLASSES
    """Classes allowed to change to the left neighbour (SUMO ``changeLeft``)."""
    change_right: frozenset[str] = ALL_CLASSES
    lane_type: str = ""
    """netconvert's lane type (the OpenDRIVE one: ``driving``, ``sidewalk``, ...), if any."""
    orig_id: str = ""
    """``"<roadId>_<laneId>"`` of the OpenDRIVE lane, if the network was converted from one."""

    _seg_start: np.ndarray = field(init=False, repr=False)
    _seg_dir: np.ndarray = field(init=False, repr=False)
    _seg_len: np.ndarray = field(init=False, repr=False)
    _cum: np.ndarray = field(init=False, repr=False)
    _scale: float = field(init=False, repr=False)

    def __post_init__(self) -> None:
        pts = np.asarray(self.shape, dtype=float).reshape(-1, 2)
        if len(pts) == 0:
            raise ValueError(f"lane {self.id} has an empty shape")
        # Repeated vertices give zero-length segments without a direction: drop them.
        keep = np.ones(len(pts), dtype=bool)
        keep[1:] = np.linalg.norm(np.diff(pts, axis=0), axis=1) > 1e-9
        pts = pts[keep]
        if len(pts) == 1:
            pts = np.vstack([pts, pts + np.array([1e-6, 0.0])])
        pts.setflags(write=False)
        d = np.diff(pts, axis=0)
        seg_len = np.linalg.norm(d, axis=1)
        cum = np.concatenate([[0.0], np.cumsum(seg_len)])
        geo = float(cum[-1])
        scale = self.length / geo if self.length > 0 and geo > 0 else 1.0
        for name, value in (("shape", pts), ("_seg_start", pts[:-1]),
                            ("_seg_dir", d / seg_len[:, None]), ("_seg_len", seg_len),
                            ("_cum", cum), ("_scale", scale)):
            if isinstance(value, np.ndarray):
                value.setflags(write=False)
            object.__setattr__(self, name, value)

    # -- properties ------------------------------------------------------------------------
    @property
    def is_internal(self) -> bool:
        """Inside a junction: internal lanes, crossings and walking areas."""
        return self.function != "normal"

    @property
    def is_vehicle_lane(self) -> bool:
        return bool(self.allowed & VEHICLE_CLASSES)

    @property
    def geometric_length(self) -> float:
        """2-D length of the centreline [m]."""
        return float(self._cum[-1])

    @property
    def length_factor(self) -> float:
        """``length / geometric_length``: SUMO lane positions per metre of centreline."""
        return float(self._scale)

    def allows(self, vclass: str) -> bool:
        return vclass in self.allowed

    def can_change_left(self, vclass: str = "passenger") -> bool:
        return self.left.crossable and vclass in self.change_left

    def can_change_right(self, vclass: str = "passenger") -> bool:
        return self.right.crossable and vclass in self.change_right

    # -- frame -----------------------------------------------------------------------------
    def _project(self, xy: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(s, r, distance to the centreline) of (m, 2) points."""
        p = np.asarray(xy, dtype=float).reshape(-1, 2)
        v = p[:, None, :] - self._seg_start[None, :, :]  # (m, k, 2)
        along = np.einsum("mkj,kj->mk", v, self._seg_dir)
        # z-component of dir x v: positive to the left of the driving direction.
        across = v[..., 1] * self._seg_dir[None, :, 0] - v[..., 0] * self._seg_dir[None, :, 1]
        clamped = np.clip(along, 0.0, self._seg_len[None, :])
        dist2 = (along - clamped) ** 2 + across**2
        j = np.argmin(dist2, axis=1)
        rows = np.arange(len(p))
        t = clamped[rows, j]
        # Off the ends the frame extrapolates the first/last segment.
        first, last = j == 0, j == len(self._seg_len) - 1
        t = np.where(first & (along[rows, j] < 0), along[rows, j], t)
        t = np.where(last & (along[rows, j] > self._seg_len[j]), along[rows, j], t)
        s = (self._cum[j] + t) * self._scale
        return s, across[rows, j], np.sqrt(dist2[rows, j])

    def local_coordinates(self, xy: Sequence[float] | np.ndarray) -> tuple[float, float]:
        """``(s, r)`` of a point: position along the lane and signed offset (left positive)."""
        s, r, _ = self._project(np.asarray(xy, dtype=float)[:2])
        return float(s[0]), float(r[0])

    def local_coordinates_many(self, xy: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Vectorised ``local_coordinates`` of (m, 2) points."""
        s, r, _ = self._project(xy)
        return s, r

    def distance(self, xy: Sequence[float] | np.ndarray) -> float:
        """Euclidean distance of a point to the centreline (ends included, not extrapolated)."""
        return float(self._project(np.asarray(xy, dtype=float)[:2])[2][0])

    def _segment(self, s: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        g = np.asarray(s, dtype=float) / self._scale
        j = np.clip(np.searchsorted(self._cum, g, side="right") - 1, 0, len(self._seg_len) - 1)
        return j, g - self._cum[j]

    def position(self, s: float, r: float = 0.0) -> tuple[float, float]:
        """Map point at ``s`` along the lane, ``r`` to its left."""
        x, y = self.positions(np.array([s]), np.array([r]))[0]
        return float(x), float(y)

    def positions(self, s: np.ndarray, r: np.ndarray | float = 0.0) -> np.ndarray:
        """Vectorised ``position``: (m, 2) points."""
        s = np.atleast_1d(np.asarray(s, dtype=float))
        j, t = self._segment(s)
        d = self._seg_dir[j]
        normal = np.column_stack([-d[:, 1], d[:, 0]])
        r_arr = np.broadcast_to(np.asarray(r, dtype=float), s.shape)
        return self._seg_start[j] + t[:, None] * d + r_arr[:, None] * normal

    def heading_at(self, s: float | np.ndarray) -> Any:
        """Direction of the centreline at ``s`` [rad, CCW from +x]; float in, float out."""
        j, _ = self._segment(np.atleast_1d(s))
        d = self._seg_dir[j]
        h = np.arctan2(d[:, 1], d[:, 0])
        return float(h[0]) if np.ndim(s) == 0 else h

    def width_at(self, s: float | np.ndarray) -> Any:
        """Lane width at ``s`` [m] (SUMO lanes have one width); float in, float out."""
        return self.width if np.ndim(s) == 0 else np.full(np.shape(s), self.width)


# ------------------------------------------------------------------------------------------
# Results
# ------------------------------------------------------------------------------------------
SEAM_TOLERANCE = 0.05
"""How far past a lane's ends a point still counts as on it [m]."""


@dataclass(frozen=True)
class LaneMatch:
    lane: Lane
    s: float
    r: float
    distance: float
    """Distance from the point to the lane's centreline [m]."""
    heading_error: float | None
    """Heading minus lane heading, wrapped to (-pi, pi]; None when no heading was given."""

    @property
    def inside(self) -> bool:
        """The point lies on the lane's surface (within its width, between its ends).

        The ends get ``SEAM_TOLERANCE``: where one lane ends and the next begins, a point on
        the seam came out at s = -1e-12 on one and 6.913 on the other, whose SUMO length (the
        shape's, rounded to 0.01 m) is 6.91: on neither, i.e. off the road.
        """
        return (abs(self.r) <= 0.5 * self.lane.width
                and -SEAM_TOLERANCE <= self.s <= self.lane.length + SEAM_TOLERANCE)

    @property
    def score(self) -> float:
        """Ranking key (lower is better): distance plus weighted heading error."""
        return self.distance + (0.0 if self.heading_error is None
                                else HEADING_WEIGHT * abs(self.heading_error))


@dataclass(frozen=True)
class Route:
    edges: tuple[str, ...]
    """Normal SUMO edges from start to goal (no internal edges)."""
    start_lane: Lane
    start_s: float
    goal_lane: Lane
    goal_s: float
    start_offset_m: float
    """Distance of the requested start point from the start lane's centreline."""
    goal_offset_m: float
    length_m: float
    """Driving distance from start to goal along the route (SUMO lengths)."""


@dataclass(frozen=True)
class StopLine:
    """Where a traffic-light controlled link leaves its incoming lane."""

    tls_id: str
    link_index: int
    lane_id: str
    """Incoming lane."""
    via_lane: str
    """Internal lane of the link ('' if the network has none)."""
    to_lane: str
    xy: tuple[float, float]
    """End of the incoming lane (centre of the stop line)."""
    heading: float
    """Driving direction at the stop line [rad]."""
    width: float
    """Width of the incoming lane, i.e. of the stop line."""


# ------------------------------------------------------------------------------------------
# RoadNetwork
# ------------------------------------------------------------------------------------------
class RoadNetwork:
    """A SUMO network with lanes, markings, a spatial index, stop lines and junction areas."""

    def __init__(self, path: Path, sumolib_net: Any, lane_attrs: Mapping[str, dict[str, str]]):
        self.path = Path(path)
        self.sumolib_net = sumolib_net
        ox, oy = sumolib_net.getLocationOffset()
        self.net_offset: tuple[float, float] = (float(ox), float(oy))
        self._lanes: dict[str, Lane] = self._build_lanes(lane_attrs)
        self.lanes: Mapping[str, Lane] = MappingProxyType(self._lanes)
        self._build_index()
        self.stop_lines: tuple[StopLine, ...] = self._build_stop_lines()
        self.junction_areas: Mapping[str, np.ndarray] = MappingProxyType(
            self._build_junction_areas())
        self._junction_bbox = {j: (p.min(axis=0), p.max(axis=0))
                               for j, p in self.junction_areas.items()}
        self._upstream: dict[str, str] | None = None

    # -- loading ---------------------------------------------------------------------------
    @classmethod
    def load(cls, path: Path | str) -> RoadNetwork:
        """Read a ``.net.xml``; FileNotFoundError if missing, ValueError if not a SUMO network."""
        path = Path(path)
        if not path.is_file():
            raise FileNotFoundError(f"SUMO network not found: {path}")
        try:
            net = sumolib.net.readNet(str(path), withInternal=True, withPedestrianConnections=True)
            lane_attrs = _read_lane_attrs(path)
        except Exception as exc:  # sumolib raises whatever its XML parser raises
            raise ValueError(f"{path} is not a valid SUMO network: {exc}") from exc
        if not net.getEdges():
            raise ValueError(f"{path} is not a valid SUMO network: it has no edges")
        return cls(path, net, lane_attrs)

    def _build_lanes(self, lane_attrs: Mapping[str, dict[str, str]]) -> dict[str, Lane]:
        raw: list[tuple[Any, Any, str, frozenset[str]]] = []
        for edge in self.sumolib_net.getEdges(withInternal=True):
            function = edge.getFunction() or "normal"
            for sl in edge.getLanes():
                raw.append((edge, sl, function, frozenset(sl.getPermissions())))
        vehicle = {sl.getID(): bool(perm & VEHICLE_CLASSES) for _, sl, _, perm in raw}
        opposing = self._opposing_edges(vehicle)
        lanes: dict[str, Lane] = {}
        for edge, sl, function, perm in raw:
            lid = sl.getID()
            attrs = lane_attrs.get(lid, {})
            change_left = _classes(attrs.get("changeLeft"))
            change_right = _classes(attrs.get("changeRight"))
            left = right = Marking.NONE
            if function == "normal":
                left, right = _markings(edge, sl, vehicle, change_left, change_right,
                                        edge.getID() in opposing)
            lanes[lid] = Lane(
                id=lid, edge_id=edge.getID(), index=sl.getIndex(),
                shape=np.asarray(sl.getShape(), dtype=float), length=float(sl.getLength()),
                width=float(sl.getWidth()), speed_limit=float(sl.getSpeed()), allowed=perm,
                function=function, left=left, right=right, change_left=change_left,
                change_right=change_right, lane_type=attrs.get("type", ""),
                orig_id=sl.getParam("origId", "") or "",
            )
        return lanes

    def _opposing_edges(self, vehicle: Mapping[str, bool]) -> set[str]:
        """Normal edges with vehicle traffic in the opposite direction right next to them."""
        def has_vehicles(e: Any) -> bool:
            return any(vehicle[sl.getID()] for sl in e.getLanes())

        def road_side(e: Any) -> tuple[str, int] | None:
            for sl in e.getLanes():
                road, _, lid = (sl.getParam("origId", "") or "").rpartition("_")
                if road and lid.lstrip("-").isdigit():
                    return road, (-1 if lid.startswith("-") else 1)
            return None

        normal = [e for e in self.sumolib_net.getEdges(withInternal=False) if has_vehicles(e)]
        by_nodes: dict[tuple[str, str], list[Any]] = {}
        by_node: dict[str, list[Any]] = {}
        for e in normal:
            a, b = e.getFromNode().getID(), e.getToNode().getID()
            by_nodes.setdefault((a, b), []).append(e)
            by_node.setdefault(a, []).append(e)
            by_node.setdefault(b, []).append(e)
        out: set[str] = set()
        for e in normal:
            a, b = e.getFromNode().getID(), e.getToNode().getID()
            if by_nodes.get((b, a)):
                out.add(e.getID())
                continue
            # Split roads: the two directions of one OpenDRIVE road may be cut at different
            # places, so look for the other side of the same road at either end.
            rs = road_side(e)
            if rs is None:
                continue
            for other in itertools.chain(by_node.get(a, []), by_node.get(b, [])):
                ors = road_side(other)
                if ors is not None and ors[0] == rs[0] and ors[1] != rs[1]:
                    out.add(e.getID())
                    break
        return out

    def _build_index(self) -> None:
        pts: list[np.ndarray] = []
        owner: list[np.ndarray] = []
        self._indexed: list[Lane] = [
            ln for ln in self._lanes.values() if ln.function in ("normal", "internal", "crossing")]
        for k, lane in enumerate(self._indexed):
            n = max(2, math.ceil(lane.length / INDEX_SPACING) + 1)
            pts.append(lane.positions(np.linspace(0.0, lane.length, n)))
            owner.append(np.full(n, k))
        self._points = np.vstack(pts) if pts else np.zeros((0, 2))
        self._owner = np.concatenate(owner) if owner else np.zeros(0, dtype=int)
        self._tree = cKDTree(self._points) if len(self._points) else None
        # Samples of one lane lie at most this far apart in the map, whatever its length factor.
        self._max_gap = max((ln.geometric_length / max(1, math.ceil(ln.length / INDEX_SPACING))
                             for ln in self._indexed), default=INDEX_SPACING)

    def _build_stop_lines(self) -> tuple[StopLine, ...]:
        out: list[StopLine] = []
        for tls in self.sumolib_net.getTrafficLights():
            for in_lane, out_lane, link in tls.getConnections():
                lane = self._lanes.get(in_lane.getID())
                if lane is None or lane.function != "normal" or not lane.is_vehicle_lane:
                    continue  # pedestrian crossings have their own links
                via = next((c.getViaLaneID() for c in in_lane.getOutgoing()
                            if c.getToLane() is out_lane and c.getTLLinkIndex() == link), "")
                end = lane.shape[-1]
                out.append(StopLine(
                    tls_id=tls.getID(), link_index=int(link), lane_id=lane.id, via_lane=via or "",
                    to_lane=out_lane.getID(), xy=(float(end[0]), float(end[1])),
                    heading=float(lane.heading_at(lane.length)), width=lane.width))
        out.sort(key=lambda s: (s.tls_id, s.link_index, s.lane_id))
        return tuple(out)

    def _build_junction_areas(self) -> dict[str, np.ndarray]:
        out: dict[str, np.ndarray] = {}
        for node in self.sumolib_net.getNodes():
            if node.getType() in ("internal", "dead_end"):
                continue
            poly = np.asarray(node.getShape() or [], dtype=float).reshape(-1, 2)
            if len(poly) >= 3 and abs(_polygon_area(poly)) > 1e-3:
                poly.setflags(write=False)
                out[node.getID()] = poly
        return out

    # -- queries ---------------------------------------------------------------------------
    def lane(self, lane_id: str) -> Lane:
        try:
            return self._lanes[lane_id]
        except KeyError:
            raise KeyError(f"no lane '{lane_id}' in {self.path.name}") from None

    def left_of(self, lane: Lane) -> Lane | None:
        """The next lane to the left on the same edge, if any."""
        return self._lanes.get(f"{lane.edge_id}_{lane.index + 1}")

    def right_of(self, lane: Lane) -> Lane | None:
        return self._lanes.get(f"{lane.edge_id}_{lane.index - 1}") if lane.index > 0 else None

    def locate(self, xy: Sequence[float] | np.ndarray, heading: float | None = None,
               vclass: str | None = "passenger", max_dist: float = 3.0,
               max_heading_error: float = math.pi / 2,
               include_internal: bool = True) -> list[LaneMatch]:
        """Lanes near a point, best first.

        Lanes open to ``vclass`` (any lane if None) whose centreline passes within ``max_dist``;
        with a ``heading``, lanes pointing more than ``max_heading_error`` away are dropped and
        the rest ranked by distance plus ``HEADING_WEIGHT`` x heading error, else by distance.
        Walking areas are not indexed (their shape is an outline, not a centreline).
        """
        if self._tree is None:
            return []
        p = np.asarray(xy, dtype=float)[:2]
        near = self._tree.query_ball_point(p, r=max_dist + self._max_gap)
        matches: list[LaneMatch] = []
        for k in sorted({int(self._owner[i]) for i in near}):
            lane = self._indexed[k]
            if vclass is not None and not lane.allows(vclass):
                continue
            if not include_internal and lane.is_internal:
                continue
            s_arr, r_arr, d_arr = lane._project(p)
            s, r, dist = float(s_arr[0]), float(r_arr[0]), float(d_arr[0])
            if dist > max_dist:
                continue
            err = None
            if heading is not None:
                s_in = min(max(s, 0.0), lane.length)
                err = wrap_angle(heading - lane.heading_at(s_in))
                if abs(err) > max_heading_error:
                    continue
            matches.append(LaneMatch(lane, s, r, dist, err))
        matches.sort(key=lambda m: (m.score, m.lane.is_internal, m.lane.id))
        return matches

    def route(self, start_xy: Sequence[float] | np.ndarray, goal_xy: Sequence[float] | np.ndarray,
              start_heading: float | None = None, vclass: str = "passenger",
              search_radius: float = 5.0) -> Route:
        """A route from the lane at ``start_xy`` to the lane at ``goal_xy``.

        Start and goal lanes are chosen among all lanes within ``search_radius`` by whether the
        goal can be reached from the start at all (SUMO edge graph, ``vclass`` permissions), then
        by match quality (distance, and heading at the start when given), with route length as a
        weak tie-breaker. Raises ValueError if a point is near no suitable lane or no candidate
        pair is connected.
        """
        starts = self._route_candidates(start_xy, start_heading, vclass, search_radius, "start")
        goals = self._route_candidates(goal_xy, None, vclass, search_radius, "goal")
        best: tuple[float, Route] | None = None
        for (sm, s_lane, s_pos), (gm, g_lane, g_pos) in itertools.product(starts, goals):
            path, length = self._path(s_lane, s_pos, g_lane, g_pos, vclass)
            if path is None:
                continue
            cost = sm.score + gm.distance + ROUTE_LENGTH_WEIGHT * length
            if len(path) > 1 and not self._lane_reaches(s_lane, path[1], vclass):
                cost += LANE_FOLLOW_PENALTY
            if best is None or cost < best[0] - 1e-9:
                best = (cost, Route(
                    edges=tuple(path), start_lane=s_lane, start_s=s_pos, goal_lane=g_lane,
                    goal_s=g_pos, start_offset_m=sm.distance, goal_offset_m=gm.distance,
                    length_m=length))
        if best is None:
            raise ValueError(
                f"no route for {vclass} from ({_fmt(start_xy)}) to ({_fmt(goal_xy)}): none of "
                f"the start lanes {sorted({c[1].id for c in starts})} reaches any of the goal "
                f"lanes {sorted({c[1].id for c in goals})} in {self.path.name}")
        route = best[1]
        log.debug("route %s -> %s: %d edges, %.1f m (offsets %.2f / %.2f m)", route.start_lane.id,
                  route.goal_lane.id, len(route.edges), route.length_m, route.start_offset_m,
                  route.goal_offset_m)
        return route

    def _route_candidates(self, xy: Sequence[float] | np.ndarray, heading: float | None,
                          vclass: str, radius: float, what: str
                          ) -> list[tuple[LaneMatch, Lane, float]]:
        """(match, normal lane, position on it) candidates for a route end, best per edge."""
        matches = self.locate(xy, heading=heading, vclass=vclass, max_dist=radius)
        out: list[tuple[LaneMatch, Lane, float]] = []
        for m in matches:
            if not m.lane.is_internal:
                out.append((m, m.lane, min(max(m.s, 0.0), m.lane.length)))
        if not out:
            # Only junction lanes nearby (routes cannot begin or end inside a junction): use the
            # end of the lane leading into the junction lane or the start of the one it leads
            # onto, with the honest distance from the point to there.
            p = np.asarray(xy, dtype=float)[:2]
            for m in matches:
                for lane, pos in ((self._upstream_normal(m.lane), None),
                                  (self._downstream_normal(m.lane), 0.0)):
                    if lane is None or not lane.allows(vclass):
                        continue
                    s = lane.length if pos is None else pos
                    q = np.asarray(lane.position(s))
                    _, r = lane.local_coordinates(p)
                    err = (None if heading is None
                           else wrap_angle(heading - lane.heading_at(s)))
                    out.append((LaneMatch(lane, s, r, float(np.linalg.norm(p - q)), err),
                                lane, s))
        if not out:
            raise ValueError(
                f"{what} ({_fmt(xy)}) is not within {radius:g} m of a lane open to {vclass}"
                + ("" if heading is None else
                   f" heading within 90 deg of {math.degrees(heading):.1f} deg")
                + f" in {self.path.name}")
        best: dict[str, tuple[LaneMatch, Lane, float]] = {}
        for cand in out:
            edge = cand[1].edge_id
            if edge not in best or cand[0].score < best[edge][0].score:
                best[edge] = cand
        return list(best.values())

    def _downstream_normal(self, lane: Lane) -> Lane | None:
        """The normal lane a junction lane leads onto (following chained internal lanes)."""
        sl = self.sumolib_net.getLane(lane.id)
        for _ in range(8):  # internal lanes chain at most a few times
            outgoing = sl.getOutgoing()
            if not outgoing:
                return None
            sl = outgoing[0].getToLane()
            if sl.getEdge().getFunction() == "":
                return self._lanes.get(sl.getID())
        return None

    def _upstream_normal(self, lane: Lane) -> Lane | None:
        """The normal lane whose connection runs through this junction lane."""
        if self._upstream is None:
            up: dict[str, str] = {}
            for edge in self.sumolib_net.getEdges(withInternal=False):
                for ln in edge.getLanes():
                    for c in ln.getOutgoing():
                        via, hops = c.getViaLaneID(), 0
                        while via and via not in up and hops < 8:  # chained internal lanes
                            up[via] = ln.getID()
                            nxt = self.sumolib_net.getLane(via).getOutgoing()
                            via, hops = (nxt[0].getViaLaneID() if nxt else ""), hops + 1
            self._upstream = up
        lid = self._upstream.get(lane.id)
        return self._lanes.get(lid) if lid else None

    def _path(self, s_lane: Lane, s_pos: float, g_lane: Lane, g_pos: float, vclass: str
              ) -> tuple[list[str] | None, float]:
        net = self.sumolib_net
        e0, e1 = net.getEdge(s_lane.edge_id), net.getEdge(g_lane.edge_id)
        if e0 is e1 and g_pos >= s_pos:
            return [e0.getID()], g_pos - s_pos
        path, cost = net.getShortestPath(e0, e1, vClass=vclass, fromPos=s_pos, toPos=g_pos)
        if path is None:
            return None, math.inf
        edges = [e.getID() for e in path if e.getFunction() == ""]
        return edges, float(cost)

    def _lane_reaches(self, lane: Lane, next_edge: str, vclass: str) -> bool:
        """Can a vehicle on ``lane`` reach a connection to ``next_edge`` by allowed changes?"""
        seen: set[str] = set()
        todo = [lane]
        while todo:
            ln = todo.pop()
            if ln.id in seen:
                continue
            seen.add(ln.id)
            sl = self.sumolib_net.getLane(ln.id)
            if any(c.getTo().getID() == next_edge and c.getToLane().allows(vclass)
                   for c in sl.getOutgoing()):
                return True
            for nb, ok in ((self.left_of(ln), ln.can_change_left(vclass)),
                           (self.right_of(ln), ln.can_change_right(vclass))):
                if ok and nb is not None and nb.allows(vclass):
                    todo.append(nb)
        return False

    def stop_lines_on(self, edges: Iterable[str]) -> list[StopLine]:
        """Stop lines of the links a route uses (incoming edge followed by the next one), in
        route order."""
        seq = list(edges)
        order = {(a, b): i for i, (a, b) in enumerate(itertools.pairwise(seq))}
        found = []
        for sl in self.stop_lines:
            key = (self._lanes[sl.lane_id].edge_id, sl.to_lane.rsplit("_", 1)[0])
            if key in order:
                found.append((order[key], sl))
        found.sort(key=lambda t: (t[0], t[1].tls_id, t[1].link_index))
        return [sl for _, sl in found]

    def junction_at(self, xy: Sequence[float] | np.ndarray) -> str | None:
        """Id of the junction whose area contains the point (the smallest, if several)."""
        x, y = float(xy[0]), float(xy[1])
        hits = []
        for jid, (lo, hi) in self._junction_bbox.items():
            if lo[0] <= x <= hi[0] and lo[1] <= y <= hi[1]:
                poly = self.junction_areas[jid]
                if _point_in_polygon(x, y, poly):
                    hits.append((abs(_polygon_area(poly)), jid))
        return min(hits)[1] if hits else None


# ------------------------------------------------------------------------------------------
# helpers
# ------------------------------------------------------------------------------------------
def _read_lane_attrs(path: Path) -> dict[str, dict[str, str]]:
    """Lane attributes sumolib does not keep: changeLeft, changeRight, type."""
    keys = ("changeLeft", "changeRight", "type")
    out: dict[str, dict[str, str]] = {}
    for _, elem in ET.iterparse(path, events=("start",)):
        if elem.tag == "lane":
            found = {k: elem.get(k) for k in keys if elem.get(k) is not None}
            if found:
                out[elem.get("id", "")] = found  # type: ignore[assignment]
    return out


def _classes(text: str | None) -> frozenset[str]:
    if text is None or text.strip() == "all":
        return ALL_CLASSES
    return frozenset(text.split())


def _markings(edge: Any, sl: Any, vehicle: Mapping[str, bool], change_left: frozenset[str],
              change_right: frozenset[str], opposing: bool) -> tuple[Marking, Marking]:
    lid = sl.getID()
    if not vehicle[lid]:
        return Marking.ROAD_EDGE, Marking.ROAD_EDGE
    lanes = edge.getLanes()
    i = sl.getIndex()
    right_nb = lanes[i - 1] if i > 0 else None
    left_nb = lanes[i + 1] if i + 1 < len(lanes) else None
    if right_nb is not None and vehicle[right_nb.getID()]:
        right = Marking.BROKEN if change_right & VEHICLE_CLASSES else Marking.SOLID
    else:
        right = Marking.ROAD_EDGE
    if left_nb is not None and vehicle[left_nb.getID()]:
        left = Marking.BROKEN if change_left & VEHICLE_CLASSES else Marking.SOLID
    elif opposing and not any(vehicle[ln.getID()] for ln in lanes[i + 1:]):
        left = Marking.OPPOSING
    else:
        left = Marking.ROAD_EDGE
    return left, right


def _polygon_area(poly: np.ndarray) -> float:
    x, y = poly[:, 0], poly[:, 1]
    return 0.5 * float(np.dot(x, np.roll(y, -1)) - np.dot(y, np.roll(x, -1)))


def _point_in_polygon(x: float, y: float, poly: np.ndarray) -> bool:
    xs, ys = poly[:, 0], poly[:, 1]
    xn, yn = np.roll(xs, -1), np.roll(ys, -1)
    crosses = (ys > y) != (yn > y)
    with np.errstate(divide="ignore", invalid="ignore"):
        x_at = xs + (y - ys) * (xn - xs) / (yn - ys)
    return bool(np.count_nonzero(crosses & (x < x_at)) % 2)


def _fmt(xy: Sequence[float] | np.ndarray) -> str:
    return f"{float(xy[0]):.2f}, {float(xy[1]):.2f}"
