"""Global path and per-step reference for the controller (paper Sec. III-A and Sec. IV-A-6).

* ``LaneGraph``: waypoints every ~2 m along every vehicle lane (junction lanes included), joined
  along their lane, from a lane's end to each lane it connects to, and sideways to a waypoint a
  lane-change length ahead on a neighbour lane where the marking allows it. ``astar`` finds the
  cheapest waypoint path between two points; lane changes cost extra, so they happen only when
  the route needs them, and as early as possible (there is then the most room left before the
  turn that needs them).
* ``ReferencePath``: a C2 cubic spline x(s), y(s) through those waypoints over arc length, with
  heading and curvature from its derivatives, projection of points onto it, and the network lane
  it runs on at every s.
* ``reference_horizon``: the MPC's reference points, spaced by a speed profile that ramps from
  the current speed towards the target speed with bounded acceleration, slows for curvature and
  stops at the goal.
* ``lane_lines``: the real lane lines at every horizon step relative to the reference point
  (offsets from the lane's own geometry and width), plus the virtual fields: two non-crossable
  lines around the path inside junctions and non-crossable lane boundaries before a turn.

Frames: map frame (x east, y north, metres), headings in radians CCW from +x wrapped to
(-pi, pi], lateral offsets positive to the left of the driving direction. ``s`` on a
``ReferencePath`` is its own arc length (0 at the start, ``length`` at the goal), not a SUMO lane
position; ``Waypoint.s`` is the SUMO lane position on ``Waypoint.lane``.
"""

from __future__ import annotations

import enum
import heapq
import logging
import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from scipy.interpolate import CubicSpline, make_smoothing_spline

from udmc_sumo.checks import check_positive
from udmc_sumo.maps.network import (
    ROUTE_LENGTH_WEIGHT,
    Lane,
    LaneMatch,
    Marking,
    RoadNetwork,
    Route,
    wrap_angle,
)

log = logging.getLogger(__name__)

__all__ = [
    "GraphConfig",
    "HorizonConfig",
    "LaneGraph",
    "LaneLineConfig",
    "LaneLines",
    "LineKind",
    "PathConfig",
    "ReferencePath",
    "Waypoint",
    "lane_lines",
    "reference_horizon",
    "speed_profile",
]


# ------------------------------------------------------------------------------------------
# Waypoint graph and A*
# ------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class GraphConfig:
    """How the waypoint graph is connected and how A* weighs its choices."""

    change_length: float = 40.0
    """Longitudinal length of a lane change [m]. Long, because the spline through the two lanes'
    waypoints turns a lane change of 3.5 m over L metres into a curvature of about 21/L^2 [1/m]:
    40 m keeps it near 0.013 (12 m/s at 2 m/s^2 lateral) instead of slowing the car for it."""
    min_change_length: float = 10.0
    """Shortest lane change [m], used only where the neighbour lane is too short for
    ``change_length``; such a change costs ``change_cost * change_length / length``."""
    change_cost: float = 30.0
    """Cost of a lane change on top of its length [m of driving]: A* changes lanes only when the
    route needs it, not to cut a corner."""
    change_early_weight: float = 0.01
    """Extra lane-change cost per metre already driven [-]: among equally long routes the one
    changing lanes first wins, leaving the most room before the turn that needs the change. It
    grows with the distance driven, so A*'s optimality argument still holds."""
    match_weight: float = 1.0 / ROUTE_LENGTH_WEIGHT
    """Metres of route length one metre of snapping distance is worth [-] (start: distance plus
    heading error as ``RoadNetwork.locate`` scores it). Large: the lanes nearest the points win
    unless they cannot reach each other, as in ``RoadNetwork.route``."""
    search_radius: float = 5.0
    """Start and goal snap to lanes within this distance [m]."""
    vclass: str = "passenger"
    """SUMO vehicle class whose lanes, connections and lane-change permissions are used."""

    def __post_init__(self) -> None:
        check_positive(self, ("change_length", "min_change_length", "match_weight",
                               "search_radius"), ("change_cost", "change_early_weight"))
        if self.min_change_length > self.change_length:
            raise ValueError(f"GraphConfig.min_change_length ({self.min_change_length}) must not "
                             f"exceed change_length ({self.change_length})")
        if not self.vclass:
            raise ValueError("GraphConfig.vclass must name a SUMO vehicle class")


@dataclass(frozen=True)
class Waypoint:
    """A point on a lane centreline, as a node of a ``LaneGraph`` or an end of a planned path."""

    lane: Lane
    s: float
    """SUMO lane position on ``lane`` [m]."""
    x: float
    """[m]"""
    y: float
    """[m]"""
    heading: float
    """Lane heading at ``s`` [rad]."""
    node: int = -1
    """Graph node index; -1 for the exact start and goal points of a path."""
    via: str = "lane"
    """How a path reached this point: ``start``, ``lane`` (along the lane or onto a lane it
    connects to), ``left`` / ``right`` (lane change), ``goal``."""

    @property
    def xy(self) -> np.ndarray:
        return np.array([self.x, self.y])


_FOLLOW, _LEFT, _RIGHT = 0, 1, 2
_VIA = {_FOLLOW: "lane", _LEFT: "left", _RIGHT: "right"}


@dataclass(frozen=True)
class _End:
    """A snapped start or goal: lane, position on it, and its snapping cost [m]."""

    lane_index: int
    s: float
    cost: float


class LaneGraph:
    """Waypoint graph of a network's vehicle lanes (paper Sec. III-A-1). Build with ``build``."""

    def __init__(self, network: RoadNetwork, spacing: float, config: GraphConfig,
                 lanes: list[Lane], first: np.ndarray, count: np.ndarray, step: np.ndarray,
                 node_lane: np.ndarray, node_s: np.ndarray, node_xy: np.ndarray,
                 adjacency: list[list[tuple[int, float, int]]]) -> None:
        self.network = network
        self.spacing = spacing
        self.config = config
        self.lanes = lanes
        self._lane_index = {ln.id: i for i, ln in enumerate(lanes)}
        self._first, self._count, self._step = first, count, step
        self.node_lane, self.node_s, self.node_xy = node_lane, node_s, node_xy
        self._adj = adjacency
        # Python floats: the search reads them one at a time, where numpy scalars are slow.
        self._x = node_xy[:, 0].tolist()
        self._y = node_xy[:, 1].tolist()
        self._lane_of = node_lane.tolist()

    @property
    def num_nodes(self) -> int:
        return len(self.node_s)

    @property
    def num_edges(self) -> int:
        return sum(len(a) for a in self._adj)

    # -- building ----------------------------------------------------------------------------
    @classmethod
    def build(cls, network: RoadNetwork, spacing: float = 2.0,
              config: GraphConfig | None = None) -> LaneGraph:
        """Waypoints every ~``spacing`` m [m] on every lane open to ``config.vclass``."""
        if not (isinstance(spacing, int | float) and math.isfinite(spacing) and spacing > 0):
            raise ValueError(f"spacing must be a finite number > 0, got {spacing!r}")
        cfg = config or GraphConfig()
        lanes = [ln for ln in network.lanes.values()
                 if ln.is_vehicle_lane and ln.allows(cfg.vclass)]
        index = {ln.id: i for i, ln in enumerate(lanes)}
        # Waypoints at s = k * length / n, k < n: a lane's end is where the lanes it connects to
        # begin, so it is not a waypoint of its own (no duplicate points at lane joins).
        count = np.array([max(1, round(ln.geometric_length / spacing)) for ln in lanes],
                         dtype=int)
        first = np.concatenate([[0], np.cumsum(count)[:-1]]).astype(int)
        step = np.array([ln.geometric_length / c for ln, c in zip(lanes, count, strict=True)])
        node_lane = np.repeat(np.arange(len(lanes)), count)
        node_s = np.concatenate([np.arange(c) * (ln.length / c)
                                 for ln, c in zip(lanes, count, strict=True)])
        node_xy = np.vstack([ln.positions(node_s[f:f + c])
                             for ln, f, c in zip(lanes, first, count, strict=True)])
        adj: list[list[tuple[int, float, int]]] = [[] for _ in range(len(node_s))]
        sn = network.sumolib_net
        n_change = 0
        for i, lane in enumerate(lanes):
            f, c, h = int(first[i]), int(count[i]), float(step[i])
            for k in range(f, f + c - 1):
                adj[k].append((k + 1, h, _FOLLOW))
            last = f + c - 1
            seen: set[int] = set()
            for conn in sn.getLane(lane.id).getOutgoing():
                # From a normal lane the connection runs through its junction lane (via); from a
                # junction lane to the next junction lane of a chain or onto the normal lane.
                nxt = conn.getViaLaneID() or conn.getToLane().getID()
                j = index.get(nxt)
                if j is None or j in seen:
                    continue
                seen.add(j)
                target = int(first[j])
                gap = float(np.hypot(*(node_xy[target] - node_xy[last])))
                # Cost never below the straight distance, or A*'s heuristic would overestimate.
                adj[last].append((target, max(h, gap), _FOLLOW))
            for kind, nb, allowed in ((_LEFT, network.left_of(lane),
                                       lane.can_change_left(cfg.vclass)),
                                      (_RIGHT, network.right_of(lane),
                                       lane.can_change_right(cfg.vclass))):
                j = index.get(nb.id) if (allowed and nb is not None) else None
                if j is None:
                    continue
                n_change += cls._add_changes(adj, node_xy, f, c, nb, int(first[j]),
                                             int(count[j]), float(step[j]), kind, cfg)
        graph = cls(network, float(spacing), cfg, lanes, first, count, step, node_lane, node_s,
                    node_xy, adj)
        log.debug("lane graph of %s: %d lanes, %d waypoints, %d edges (%d lane changes)",
                  network.path.name, len(lanes), graph.num_nodes, graph.num_edges, n_change)
        return graph

    @staticmethod
    def _add_changes(adj: list[list[tuple[int, float, int]]], node_xy: np.ndarray, f: int, c: int,
                     nb: Lane, nb_first: int, nb_count: int, nb_step: float, kind: int,
                     cfg: GraphConfig) -> int:
        """Lane-change edges from lane nodes ``f..f+c-1`` to ``nb``; returns how many."""
        xy = node_xy[f:f + c]
        s_nb, _ = nb.local_coordinates_many(xy)
        g_nb = s_nb / nb.length_factor  # geometric position of the node beside us on nb
        j = np.clip(np.rint((g_nb + cfg.change_length) / nb_step), 0, nb_count - 1).astype(int)
        ahead = j * nb_step - g_nb
        added = 0
        for k in np.nonzero(ahead >= cfg.min_change_length - 1e-9)[0]:
            target = nb_first + int(j[k])
            dist = float(np.hypot(*(node_xy[target] - xy[k])))
            # Shorter than planned (the neighbour ends soon): costlier, so used only if needed.
            extra = cfg.change_cost * max(1.0, cfg.change_length / float(ahead[k]))
            adj[f + int(k)].append((target, dist + extra, kind))
            added += 1
        return added

    # -- snapping ----------------------------------------------------------------------------
    def _node_at(self, li: int, s: float) -> tuple[int, float]:
        """Last node of lane ``li`` at or before SUMO position ``s``, and the geometric distance
        from it to ``s`` [m]."""
        lane = self.lanes[li]
        c = int(self._count[li])
        ds = lane.length / c
        k = min(c - 1, max(0, math.floor(s / ds + 1e-9))) if ds > 0 else 0
        return int(self._first[li]) + k, max(0.0, (s - k * ds) / lane.length_factor)

    def _ends(self, xy: Sequence[float] | np.ndarray, heading: float | None, what: str
              ) -> list[_End]:
        cfg = self.config
        matches: list[LaneMatch] = self.network.locate(
            xy, heading=heading, vclass=cfg.vclass, max_dist=cfg.search_radius)
        if what == "goal" and any(not m.lane.is_internal for m in matches):
            # A goal is a place on a road (SUMO routes cannot end in a junction either); a start
            # may be inside one, where the car is on the junction lane and nowhere else.
            matches = [m for m in matches if not m.lane.is_internal]
        out = []
        for m in matches:
            li = self._lane_index.get(m.lane.id)
            if li is None:
                continue
            score = m.score if what == "start" else m.distance
            out.append(_End(li, min(max(m.s, 0.0), m.lane.length), cfg.match_weight * score))
        if not out:
            raise ValueError(
                f"{what} ({_fmt(xy)}) is not within {cfg.search_radius:g} m of a lane open to "
                f"{cfg.vclass}" + ("" if heading is None else
                                   f" heading within 90 deg of {math.degrees(heading):.1f} deg")
                + f" in {self.network.path.name}")
        return out

    # -- search ------------------------------------------------------------------------------
    def astar(self, start_xy: Sequence[float] | np.ndarray, goal_xy: Sequence[float] | np.ndarray,
              start_heading: float | None = None) -> list[Waypoint]:
        """Cheapest waypoint path from ``start_xy`` to ``goal_xy`` (map frame [m]).

        Start and goal snap to every lane within ``search_radius`` (the start only to lanes
        within 90 deg of ``start_heading`` when given, the goal only to normal lanes when there
        are any); one search from all start candidates to
        all goal candidates then weighs snapping distance (and the start's heading error, as
        ``RoadNetwork.locate`` ranks them) by ``match_weight`` against route length, so the
        nearest lanes win unless they cannot reach each other. The path begins at the start's
        projection on its lane and ends at the goal's. ValueError when no candidate pair is
        connected.
        """
        starts = self._ends(start_xy, start_heading, "start")
        goals = self._ends(goal_xy, None, "goal")
        return self._search(starts, goals, None, (start_xy, goal_xy))

    def astar_route(self, route: Route) -> list[Waypoint]:
        """Waypoint path along a ``RoadNetwork.route`` result: from its start lane and position
        to its goal lane and position, on its edges and the junction lanes between them (so the
        path and SUMO's route agree); lanes may change on the way. Falls back to any lanes, with
        a warning, when the route's own lanes do not connect at lane level."""
        starts = [self._route_end(route.start_lane, route.start_s, "start")]
        goals = [self._route_end(route.goal_lane, route.goal_s, "goal")]
        points = (route.start_lane.position(route.start_s), route.goal_lane.position(route.goal_s))
        try:
            return self._search(starts, goals, self._route_mask(route), points)
        except ValueError as exc:
            log.warning("%s; planning on all lanes instead", exc)
            return self._search(starts, goals, None, points)

    def _route_end(self, lane: Lane, s: float, what: str) -> _End:
        li = self._lane_index.get(lane.id)
        if li is None:
            raise ValueError(f"route {what} lane {lane.id} is not open to {self.config.vclass}")
        return _End(li, min(max(s, 0.0), lane.length), 0.0)

    def _route_mask(self, route: Route) -> list[bool]:
        """Lanes of the route's edges and of the junction lanes linking consecutive ones."""
        sn = self.network.sumolib_net
        keep: set[str] = set()
        edges = list(route.edges)
        for a, b in zip(edges, [*edges[1:], None], strict=True):
            for sl in sn.getEdge(a).getLanes():
                keep.add(sl.getID())
                if b is None:
                    continue
                for conn in sl.getOutgoing():
                    if conn.getTo().getID() != b:
                        continue
                    via, hops = conn.getViaLaneID(), 0
                    while via and hops < 8:  # chained junction lanes
                        keep.add(via)
                        nxt = sn.getLane(via).getOutgoing()
                        via, hops = (nxt[0].getViaLaneID() if nxt else ""), hops + 1
        return [ln.id in keep for ln in self.lanes]

    def _search(self, starts: list[_End], goals: list[_End], mask: list[bool] | None,
                points: tuple[Any, Any]) -> list[Waypoint]:
        cfg = self.config
        xs, ys, adj, node_lane = self._x, self._y, self._adj, self._lane_of
        lane_ok = mask
        # Goal terms: reaching goal node n costs term[n] more (snapping + the rest of the lane).
        term: dict[int, tuple[float, _End]] = {}
        targets = []
        for e in goals:
            if lane_ok is not None and not lane_ok[e.lane_index]:
                continue
            node, along = self._node_at(e.lane_index, e.s)
            t = e.cost + along
            if node not in term or t < term[node][0]:
                term[node] = (t, e)
            gx, gy = self.lanes[e.lane_index].position(e.s)
            targets.append((gx, gy, e.cost))

        def h(n: int) -> float:
            # Straight distance to a goal's point plus its snapping cost: never more than the
            # true remaining cost (lane costs are at least the straight distance), so A* is exact.
            x, y = xs[n], ys[n]
            return min(math.hypot(x - gx, y - gy) + c for gx, gy, c in targets)

        inf = math.inf
        n_nodes = self.num_nodes
        g = [inf] * n_nodes
        parent = [-1] * n_nodes
        via = [_FOLLOW] * n_nodes
        closed = bytearray(n_nodes)
        source: dict[int, _End] = {}
        heap: list[tuple[float, int, int]] = []
        counter = 0
        for e in starts:
            if lane_ok is not None and not lane_ok[e.lane_index]:
                continue
            node, along = self._node_at(e.lane_index, e.s)
            g0 = e.cost - along  # the path starts ``along`` metres after the node
            if g0 < g[node]:
                g[node] = g0
                source[node] = e
                heapq.heappush(heap, (g0 + h(node) if targets else g0, counter, node))
                counter += 1
        best, best_node = inf, -1
        expanded = 0
        while heap and targets:
            _, _, u = heapq.heappop(heap)
            if u < 0:
                break  # the goal entry: its cost is exact and no open node can beat it
            if closed[u]:
                continue
            closed[u] = 1
            expanded += 1
            gu = g[u]
            tg = term.get(u)
            if tg is not None:
                s_end = source.get(u) if parent[u] < 0 else None
                # A start and goal sharing a node need the goal ahead of the start.
                if s_end is None or s_end.lane_index != tg[1].lane_index or tg[1].s >= s_end.s:
                    cand = gu + tg[0]
                    if cand < best:
                        best, best_node = cand, u
                        heapq.heappush(heap, (cand, counter, -1))
                        counter += 1
            for v, c, kind in adj[u]:
                if closed[v] or (lane_ok is not None and not lane_ok[node_lane[v]]):
                    continue
                if kind != _FOLLOW:
                    c += cfg.change_early_weight * max(gu, 0.0)
                ng = gu + c
                if ng < g[v]:
                    g[v] = ng
                    parent[v] = u
                    via[v] = kind
                    heapq.heappush(heap, (ng + h(v), counter, v))
                    counter += 1
        if best_node < 0:
            start_ids = sorted({self.lanes[e.lane_index].id for e in starts})
            goal_ids = sorted({self.lanes[e.lane_index].id for e in goals})
            raise ValueError(
                f"no lane path for {cfg.vclass} from ({_fmt(points[0])}) to ({_fmt(points[1])})"
                f": none of the start lanes {start_ids} reaches any of the goal lanes {goal_ids}"
                f" in {self.network.path.name}" + ("" if mask is None else " on the route"))
        chain = [best_node]
        while parent[chain[-1]] >= 0:
            chain.append(parent[chain[-1]])
        chain.reverse()
        s_end, g_end = source[chain[0]], term[best_node][1]
        out = [self._end_waypoint(s_end, "start")]
        out += [self._waypoint(n, _VIA[via[n]]) for n in chain[1:]]
        out.append(self._end_waypoint(g_end, "goal"))
        log.debug("A*: %s -> %s, %d waypoints, cost %.1f, %d nodes expanded",
                  out[0].lane.id, out[-1].lane.id, len(out), best, expanded)
        return out

    def _waypoint(self, n: int, via: str) -> Waypoint:
        lane = self.lanes[int(self.node_lane[n])]
        s = float(self.node_s[n])
        return Waypoint(lane, s, float(self.node_xy[n, 0]), float(self.node_xy[n, 1]),
                        float(lane.heading_at(s)), n, via)

    def _end_waypoint(self, e: _End, via: str) -> Waypoint:
        lane = self.lanes[e.lane_index]
        x, y = lane.position(e.s)
        return Waypoint(lane, e.s, x, y, float(lane.heading_at(e.s)), -1, via)


# ------------------------------------------------------------------------------------------
# Reference path
# ------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class PathConfig:
    """Sampling of a ``ReferencePath``."""

    smoothing: float = 4.0
    """Smoothing of the waypoints [m^3], the lambda of scipy's ``make_smoothing_spline`` over the
    waypoints' chord length (0: interpolate them exactly, as the paper does). netconvert draws
    junction lanes with a few chords meeting at 20-35 deg; an interpolating spline through 2 m
    waypoints on them bends sharply at every corner (curvature spikes of 0.35 1/m on a 14 m
    radius turn), which would slow the car and jerk the reference heading. 4 spreads each
    corner over a few metres: on the built-in maps curvature stays within 0.14 1/m and the path
    within 0.23 m of junction lanes, 0.1 m of normal ones."""
    sample_step: float = 0.25
    """Spacing of the dense samples used for projection [m]."""
    min_knot_gap: float = 0.5
    """Waypoints closer than this to the previous kept one are dropped [m]: two knots almost on
    top of each other make the spline swing."""
    min_junction_length: float = 2.0
    """Runs of junction lanes shorter than this [m] are links, not junctions: netconvert puts a
    junction lane of a few centimetres at every lane-section boundary and between roads joined
    end to end (0.1-1.5 m on the built-in maps and Town03), where the road's lines go on."""
    window: float = 10.0
    """With a hint, ``project`` searches s in [hint - window, hint + window] [m]: one control
    step moves far less, and the other pass of a path that comes back (U-turn, the same
    junction twice) lies far outside."""

    def __post_init__(self) -> None:
        check_positive(self, ("sample_step", "min_knot_gap", "window"),
                        ("smoothing", "min_junction_length"))


class ReferencePath:
    """Smoothed global path (paper Sec. III-A-2), built once per episode.

    A cubic spline (scipy ``CubicSpline``, not-a-knot ends, C2) of x(s) and y(s) through the
    waypoints, lightly smoothed first (``PathConfig.smoothing``; start and goal stay put),
    parametrised by arc length: chord lengths first, then refitted on that spline's own arc
    length at the knots. Heading and curvature come from the spline's derivatives, unfiltered.
    """

    def __init__(self, waypoints: Sequence[Waypoint], config: PathConfig | None = None) -> None:
        self.config = cfg = config or PathConfig()
        wps = _thin(list(waypoints), cfg.min_knot_gap)
        if len(wps) < 2:
            raise ValueError(f"a reference path needs two waypoints at least "
                             f"{cfg.min_knot_gap:g} m apart, got {len(waypoints)} waypoint(s)")
        self.waypoints: tuple[Waypoint, ...] = tuple(wps)
        pts = np.array([[w.x, w.y] for w in wps])
        chord = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(pts, axis=0), axis=1))])
        if cfg.smoothing > 0 and len(pts) >= 5:  # make_smoothing_spline needs five points
            weight = np.ones(len(pts))
            weight[[0, -1]] = 1e3  # pin the start and the goal to their lane points
            pts = make_smoothing_spline(chord, pts, w=weight, lam=cfg.smoothing)(chord)
        # The path leaves the start and reaches the goal along their lanes: with free ends a
        # lane change right after the start, whose next knot is 20 m away, tilted the start
        # tangent by up to 28 deg (Town03 sig_inter). Unit tangents: s is near arc length.
        ends = tuple((1, np.array([math.cos(w.heading), math.sin(w.heading)]))
                     for w in (wps[0], wps[-1]))
        first = CubicSpline(chord, pts, axis=0, bc_type=ends)
        # Refit on the spline's own arc length at the knots, so s is (very nearly) arc length.
        knots = np.concatenate([[0.0], np.cumsum(_arc_lengths(first, chord))])
        self._spline = CubicSpline(knots, pts, axis=0, bc_type=ends)
        self.knot_xy = pts
        self._d1 = self._spline.derivative(1)
        self._d2 = self._spline.derivative(2)
        self.knot_s = knots
        self._length = float(knots[-1])
        m = max(2, math.ceil(self._length / cfg.sample_step) + 1)
        self.sample_s = np.linspace(0.0, self._length, m)
        self.sample_xy = self._spline(self.sample_s)
        self.sample_heading = np.arctan2(*self._d1(self.sample_s).T[::-1])
        self.sample_curvature = self._curvature(self.sample_s)
        for arr in (self.knot_s, self.knot_xy, self.sample_s, self.sample_xy, self.sample_heading,
                    self.sample_curvature):
            arr.setflags(write=False)
        self._knot_lanes = [w.lane for w in wps]
        self.lane_change_spans: tuple[tuple[float, float], ...] = tuple(
            (float(knots[i]), float(knots[i + 1])) for i in range(len(wps) - 1)
            if wps[i + 1].via in ("left", "right"))
        """(s_begin, s_end) of every lane change [m]."""
        self.junction_spans: tuple[tuple[float, float, int], ...] = self._junctions()
        """(s_entry, s_exit, first knot index) of every run of junction lanes [m]."""
        self._turns: dict[tuple[int, bool, float], int] = {}  # turn of each junction, once

    # -- construction ------------------------------------------------------------------------
    @classmethod
    def from_route(cls, network: RoadNetwork,
                   route: Route | tuple[Sequence[float], Sequence[float]],
                   start_heading: float | None = None, *, graph: LaneGraph | None = None,
                   config: PathConfig | None = None) -> ReferencePath:
        """Path of an episode: along a ``RoadNetwork.route`` result (its lanes and edges), or
        from a ``(start_xy, goal_xy)`` pair planned freely with ``LaneGraph.astar``. Builds the
        lane graph when none is given (milliseconds on the built-in maps, ~50 ms on Town03)."""
        graph = graph or LaneGraph.build(network)
        if graph.network is not network:
            raise ValueError("graph was built for another network")
        if isinstance(route, Route):
            return cls(graph.astar_route(route), config)
        start_xy, goal_xy = route
        return cls(graph.astar(start_xy, goal_xy, start_heading), config)

    def _junctions(self) -> tuple[tuple[float, float, int], ...]:
        out = []
        lanes, knots = self._knot_lanes, self.knot_s
        i = 0
        while i < len(lanes):
            if not lanes[i].is_internal:
                i += 1
                continue
            j = i
            while j + 1 < len(lanes) and lanes[j + 1].is_internal:
                j += 1
            run = {ln.id: ln.length for ln in lanes[i:j + 1]}
            if sum(run.values()) >= self.config.min_junction_length:
                exit_s = float(knots[j + 1]) if j + 1 < len(knots) else self._length
                out.append((float(knots[i]), exit_s, i))
            i = j + 1
        return tuple(out)

    def junction_lanes(self, k: int) -> tuple[Lane | None, tuple[Lane, ...]]:
        """The normal lane the path enters junction span ``k`` from (None at the path's start)
        and the junction lanes it takes through it, in order."""
        _, _, i = self.junction_spans[k]
        lanes = self._knot_lanes
        j = i
        inside = []
        while j < len(lanes) and lanes[j].is_internal:
            if not inside or lanes[j] is not inside[-1]:
                inside.append(lanes[j])
            j += 1
        return (lanes[i - 1] if i > 0 and not lanes[i - 1].is_internal else None), tuple(inside)

    # -- geometry ----------------------------------------------------------------------------
    @property
    def length(self) -> float:
        """Arc length of the path [m]."""
        return self._length

    @property
    def end_s(self) -> float:
        """Path position of the goal [m] (the path ends at the goal's projection on its lane)."""
        return self._length

    def _clip(self, s: Any) -> np.ndarray:
        return np.clip(np.asarray(s, dtype=float), 0.0, self._length)

    def position(self, s: float | np.ndarray) -> np.ndarray:
        """Point(s) at ``s`` [m], clipped to the path: (2,) for a scalar, (m, 2) for an array."""
        return np.asarray(self._spline(self._clip(s)))

    def heading(self, s: float | np.ndarray) -> Any:
        """Tangent direction at ``s`` [rad], wrapped to (-pi, pi]; float in, float out."""
        d = self._d1(self._clip(s))
        h = np.arctan2(d[..., 1], d[..., 0])
        return float(h) if np.ndim(s) == 0 else h

    def _curvature(self, s: np.ndarray) -> np.ndarray:
        d1, d2 = self._d1(s), self._d2(s)
        num = d1[..., 0] * d2[..., 1] - d1[..., 1] * d2[..., 0]
        den = np.maximum(np.hypot(d1[..., 0], d1[..., 1]) ** 3, 1e-12)
        return num / den

    def curvature(self, s: float | np.ndarray) -> Any:
        """Signed curvature at ``s`` [1/m], positive turning left; float in, float out."""
        k = self._curvature(self._clip(s))
        return float(k) if np.ndim(s) == 0 else k

    def project(self, xy: Sequence[float] | np.ndarray, s_hint: float | None = None,
                window: float | None = None) -> tuple[float, float]:
        """``(s, d)`` of a point: nearest path position [m] and signed lateral offset [m], left
        positive. With ``s_hint`` only s within ``window`` (default ``config.window``) of it is
        searched, so a point near a later (or earlier) part of the path that comes back close by
        does not make s jump there."""
        p = np.asarray(xy, dtype=float)[:2]
        ss, pts = self.sample_s, self.sample_xy
        lo, hi = 0, len(ss) - 1
        if s_hint is not None:
            w = self.config.window if window is None else float(window)
            lo = max(0, int(np.searchsorted(ss, s_hint - w)) - 1)
            hi = min(len(ss) - 1, int(np.searchsorted(ss, s_hint + w)) + 1)
            if hi <= lo:
                lo, hi = max(0, hi - 1), min(len(ss) - 1, lo + 1)
        a, b = pts[lo:hi], pts[lo + 1:hi + 1]
        seg = b - a
        seg_len = np.maximum(np.hypot(seg[:, 0], seg[:, 1]), 1e-12)
        u = seg / seg_len[:, None]
        v = p - a
        along = np.clip(v[:, 0] * u[:, 0] + v[:, 1] * u[:, 1], 0.0, seg_len)
        foot = a + along[:, None] * u
        dist2 = np.sum((p - foot) ** 2, axis=1)
        j = int(np.argmin(dist2))
        s = float(ss[lo + j] + along[j] * (ss[lo + j + 1] - ss[lo + j]) / seg_len[j])
        d = float(u[j, 0] * v[j, 1] - u[j, 1] * v[j, 0])
        return s, d

    def lane_at(self, s: float) -> Lane:
        """The network lane the path runs on at ``s``: of the two waypoints around s, the lane
        whose centreline is nearer the path point (so during a lane change the lane switches
        where the path crosses the line)."""
        s = float(min(max(s, 0.0), self._length))
        i = int(np.searchsorted(self.knot_s, s, side="right")) - 1
        i = min(max(i, 0), len(self._knot_lanes) - 2)
        a, b = self._knot_lanes[i], self._knot_lanes[i + 1]
        if a is b:
            return a
        p = self.position(s)
        return a if a.distance(p) <= b.distance(p) else b

    def in_junction(self, s: float) -> bool:
        """The path is on a junction lane at ``s`` (links shorter than ``min_junction_length``
        do not count)."""
        return self.lane_at(s).is_internal and any(
            a <= s <= b for a, b, _ in self.junction_spans)

    def on_one_lane(self, s_a: float, s_b: float) -> bool:
        """Every waypoint from the one before ``s_a`` to the one after ``s_b`` is on the same
        lane, so ``lane_at`` and ``road_lane_at`` are that lane throughout (cheap check)."""
        i, j = np.searchsorted(self.knot_s, [s_a, s_b], side="right") - 1
        lanes = self._knot_lanes[max(int(i), 0):min(int(j) + 2, len(self._knot_lanes))]
        return all(lane is lanes[0] for lane in lanes)

    def road_lane_at(self, s: float) -> Lane:
        """``lane_at(s)``, except on a short link between two roads: the normal lane the path
        came from (or, at the very start, goes onto), whose lines carry on across the link."""
        lane = self.lane_at(s)
        if not lane.is_internal or self.in_junction(s):
            return lane
        i = int(np.searchsorted(self.knot_s, s, side="right")) - 1
        lanes = self._knot_lanes
        for k in [*range(min(i, len(lanes) - 1), -1, -1), *range(i + 1, len(lanes))]:
            if not lanes[k].is_internal:
                return lanes[k]
        return lane

    def turn_ahead(self, s: float, lookahead: float, min_angle: float,
                   network: RoadNetwork | None = None) -> int:
        """+1 (left) / -1 (right) when the next junction begins within ``lookahead`` [m] after
        ``s``, the path turns there and it is already on the lane it turns from (no lane
        change left before it, or the path at ``s`` is past the middle of the last one); else 0.

        The turn is SUMO's direction of the connection the path takes (``l``/``L``/``t`` left,
        ``r``/``R`` right; netconvert derives it from the whole junction, so going round a
        roundabout's ring is straight on), when ``network`` is given and has the connection;
        otherwise the path's heading change across the junction of at least ``min_angle``.
        """
        for k, (entry, exit_s, knot) in enumerate(self.junction_spans):
            if entry < s:
                continue
            if entry - s > lookahead:
                return 0
            if (any(b > s and a < entry for a, b in self.lane_change_spans)
                    and self.road_lane_at(s) is not self._knot_lanes[knot - 1]):
                # Still to change into the turning lane: do not lock this one. Once on it,
                # lock it even while the path finishes the change (Town03 sig_inter changes
                # lanes up to 2 m before the junction; unlocked, the ego was pushed back out).
                return 0
            key = (k, network is not None, min_angle)
            if key not in self._turns:
                self._turns[key] = self._turn(exit_s, entry, knot, min_angle, network)
            return self._turns[key]
        return 0

    def _turn(self, exit_s: float, entry: float, knot: int, min_angle: float,
              network: RoadNetwork | None) -> int:
        lanes = self._knot_lanes
        if network is not None and knot > 0 and not lanes[knot - 1].is_internal:
            for conn in network.sumolib_net.getLane(lanes[knot - 1].id).getOutgoing():
                if conn.getViaLaneID() == lanes[knot].id:
                    d = conn.getDirection()
                    return 1 if d in ("l", "L", "t") else -1 if d in ("r", "R") else 0
        turn = wrap_angle(self.heading(exit_s) - self.heading(entry))
        return 0 if abs(turn) < min_angle else (1 if turn > 0 else -1)


def _thin(wps: list[Waypoint], gap: float) -> list[Waypoint]:
    """Knots for the spline: waypoints at least ``gap`` apart (measured between consecutive kept
    points, not from the map origin), without reversals; the first and last always stay.

    A reversal is a waypoint behind the last kept one (more than 90 deg off the direction the
    path was going): some converted maps have a lane that runs on past the start of the lane it
    connects to, joined by a junction lane going back (Town03's road 66 overshoots roads 53/54
    by 13 m). Kept waypoints are dropped from the end until the new one lies ahead again, which
    cuts such a spur off where the path comes back to it.
    """
    if not wps:
        return []
    out = [wps[0]]
    dropped = 0

    def ahead(w: Waypoint) -> bool:
        a = out[-1]
        if len(out) >= 2:
            dx, dy = a.x - out[-2].x, a.y - out[-2].y
        else:
            dx, dy = math.cos(a.heading), math.sin(a.heading)
        return (w.x - a.x) * dx + (w.y - a.y) * dy > 0.0

    for k, w in enumerate(wps[1:], start=1):
        while len(out) > 1 and not ahead(w):
            out.pop()
            dropped += 1
        if len(out) > 1 and math.hypot(w.x - out[-1].x, w.y - out[-1].y) < gap:
            # Of two close waypoints the later wins: at a lane join the lane just entered
            # (rather than a link of a few centimetres), at the end the goal itself.
            out.pop()
        near_start = math.hypot(w.x - out[-1].x, w.y - out[-1].y) < (
            1e-6 if k == len(wps) - 1 else gap)
        if near_start:
            continue
        if ahead(w):
            out.append(w)
        else:
            dropped += 1  # behind the start
    if dropped:
        log.debug("reference path: dropped %d waypoint(s) of reversals", dropped)
    return out


_GAUSS_X, _GAUSS_W = np.polynomial.legendre.leggauss(5)


def _arc_lengths(spline: CubicSpline, t: np.ndarray) -> np.ndarray:
    """Arc length of each knot interval of a 2-D spline (5-point Gauss-Legendre)."""
    h = np.diff(t)
    u = t[:-1, None] + 0.5 * h[:, None] * (_GAUSS_X[None, :] + 1.0)
    d = spline(u, 1)
    speed = np.hypot(d[..., 0], d[..., 1])
    return 0.5 * h * (speed @ _GAUSS_W)


# ------------------------------------------------------------------------------------------
# Horizon reference
# ------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class HorizonConfig:
    """Speed profile of the horizon's reference points."""

    a_max: float = 2.0
    """Acceleration of the ramp towards the target speed [m/s^2]."""
    d_max: float = 3.0
    """Deceleration for curves and for the stop at the goal [m/s^2]."""
    a_lat_max: float = 2.0
    """Lateral acceleration allowed in curves [m/s^2]: v <= sqrt(a_lat_max / |curvature|)."""

    def __post_init__(self) -> None:
        check_positive(self, ("a_max", "d_max", "a_lat_max"))


_AT_GOAL = 0.01
"""[m] a horizon point that has stopped this close to the goal is at the goal."""


def speed_profile(path: ReferencePath, s0: float, v0: float, target_speed: float, n: int = 10,
                  dt: float = 0.05, config: HorizonConfig | None = None,
                  stop_s: float | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Path positions [m] and speeds [m/s] of the ``n + 1`` horizon points, the first at ``s0``.

    The speed ramps from ``v0`` towards ``target_speed`` by at most ``a_max * dt`` a step, never
    exceeds the curve limit sqrt(a_lat_max / |kappa|) nor the speed from which the car can still
    stop at the goal with ``d_max`` (a backward pass over the path samples makes these limits
    reachable with ``d_max``), and drops by at most ``d_max * dt`` a step. Positions follow the
    speeds (trapezoidal), clipped at the goal. ``stop_s`` [m] stops it there instead, if earlier.
    """
    cfg = config or HorizonConfig()
    if n < 1 or dt <= 0 or target_speed < 0 or not math.isfinite(v0 + target_speed + s0):
        raise ValueError(f"speed_profile needs n >= 1, dt > 0, target_speed >= 0 and finite "
                         f"s0, v0 (got n={n}, dt={dt}, target_speed={target_speed}, s0={s0}, "
                         f"v0={v0})")
    # A stop before the goal (a red light's stop line) ends the profile the same way the goal does.
    end = path.end_s if stop_s is None else min(path.end_s, max(float(stop_s), 0.0))
    s0 = min(max(float(s0), 0.0), end)
    v0 = max(float(v0), 0.0)
    v_top = max(v0, target_speed)
    reach = v_top * n * dt + 0.5 * cfg.a_max * (n * dt) ** 2
    window = reach + v_top**2 / (2.0 * cfg.d_max) + 1.0
    ss = path.sample_s
    i0 = max(0, int(np.searchsorted(ss, s0)) - 1)
    i1 = min(len(ss), int(np.searchsorted(ss, s0 + window)) + 1)
    s_w = ss[i0:i1]
    kappa = np.abs(path.sample_curvature[i0:i1])
    with np.errstate(divide="ignore"):
        v_lim = np.minimum(target_speed, np.sqrt(cfg.a_lat_max / kappa))
    # Backward pass, closed form: v(s)^2 = min over s' >= s of v_lim(s')^2 + 2 d (s' - s).
    q = v_lim**2 + 2.0 * cfg.d_max * s_w
    v_cap = np.sqrt(np.maximum(np.minimum.accumulate(q[::-1])[::-1] - 2.0 * cfg.d_max * s_w,
                               0.0))
    half_d = 0.5 * cfg.d_max * dt
    s = np.empty(n + 1)
    v = np.empty(n + 1)
    s[0], v[0] = s0, v0
    for k in range(n):
        cap = float(np.interp(s[k] + v[k] * dt, s_w, v_cap))
        # Fastest next speed from which braking at d_max still ends at the goal, exactly for
        # these trapezoidal steps (s' + v'^2 / 2d <= end), so the profile stops in finite
        # steps instead of creeping up on it.
        room = max(end - s[k] - 0.5 * v[k] * dt, 0.0)
        stop = math.sqrt(half_d**2 + 2.0 * cfg.d_max * room) - half_d
        vk = max(min(v[k] + cfg.a_max * dt, cap, stop), v[k] - cfg.d_max * dt, 0.0)
        s[k + 1] = s[k] + 0.5 * (v[k] + vk) * dt
        if s[k + 1] >= end or (vk == 0.0 and s[k + 1] >= end - _AT_GOAL):
            s[k + 1], vk = end, 0.0
        v[k + 1] = vk
    return s, v


def reference_horizon(path: ReferencePath, s0: float, v0: float, target_speed: float,
                      n: int = 10, dt: float = 0.05, config: HorizonConfig | None = None
                      ) -> np.ndarray:
    """(n + 1, 6) reference rows ``[x, y, yaw, v_ref, 0, 0]`` at the ``speed_profile`` points,
    row 0 at ``s0`` (the ego's projection). Yaw is made continuous along the rows (row 0 wrapped
    to (-pi, pi]), so a horizon crossing +-pi does not jump by 2 pi."""
    s, v = speed_profile(path, s0, v0, target_speed, n, dt, config)
    out = np.zeros((n + 1, 6))
    out[:, :2] = path.position(s)
    out[:, 2] = np.unwrap(path.heading(s))
    out[:, 3] = v
    return out


# ------------------------------------------------------------------------------------------
# Lane lines
# ------------------------------------------------------------------------------------------
class LineKind(enum.IntEnum):
    NONE = 0
    CROSSABLE = 1
    """Broken line to a same-direction lane the vehicle class may change to (CR field)."""
    NON_CROSSABLE = 2
    """Solid line, road edge, opposing boundary or virtual line (NR field)."""


@dataclass(frozen=True)
class LaneLineConfig:
    """Virtual fields of ``lane_lines`` (paper Sec. IV-A-6)."""

    r_offset: float = 0.25
    """VPF relaxation [m]: in junctions the virtual lines sit at +-(w/2 + r_offset)."""
    turn_lookahead: float = 30.0
    """A turn whose junction begins within this distance ahead locks the lane [m]."""
    turn_angle: float = math.radians(30.0)
    """Heading change across a junction that counts as a turn [rad], where SUMO's connection
    direction is not available."""
    vclass: str = "passenger"
    """Vehicle class whose lane-change permissions make a line crossable."""
    max_tilt: float = math.radians(15.0)
    """A lane whose centreline runs more than this off the path's heading at the path's point
    is not where the path goes: some converted maps have a lane that overshoots the lane it
    connects to (Town03's road 66 runs 13 m past roads 53/54, the path cuts across). Lines
    measured off that strip would sit up to a metre inside the path's way, so the VPF around
    the path replaces them, as in a junction [rad]. A lane change tilts the path by 12 deg at
    most on the shipped maps (Town03 sig_inter's, 3.5 m over 23 m)."""

    def __post_init__(self) -> None:
        check_positive(self, ("turn_angle", "max_tilt"), ("r_offset", "turn_lookahead"))
        if not self.vclass:
            raise ValueError("LaneLineConfig.vclass must name a SUMO vehicle class")


@dataclass(frozen=True)
class LaneLines:
    """Lane lines at ``n`` path positions, in each reference point's frame."""

    offset: np.ndarray
    """(n, slots) lateral offsets of the lines from the reference point [m], left positive,
    left to right; unused slots 0."""
    kind: np.ndarray
    """(n, slots) ``LineKind`` values (0 none, 1 crossable, 2 non-crossable)."""
    lane_width: np.ndarray
    """(n,) width of the lane under the path [m]."""
    own_left: np.ndarray
    """(n,) offset of that lane's left edge [m] (real edge, also in junctions)."""
    own_right: np.ndarray
    """(n,) offset of its right edge [m]."""
    virtual: np.ndarray
    """(n,) the VPF lines replace the real ones: the path is on a junction lane, or on a lane
    that runs elsewhere (``LaneLineConfig.max_tilt``)."""
    turn: np.ndarray
    """(n,) +1 / -1 when the lane is locked for a left / right turn ahead, else 0."""


def _line_kind(lane: Lane, side: str, vclass: str) -> int:
    marking = lane.left if side == "left" else lane.right
    if marking is Marking.NONE:
        return int(LineKind.NONE)
    ok = lane.can_change_left(vclass) if side == "left" else lane.can_change_right(vclass)
    return int(LineKind.CROSSABLE if ok else LineKind.NON_CROSSABLE)


def _edges_in_path_frame(lane: Lane, p: np.ndarray, path_heading: float
                         ) -> tuple[float, float, float]:
    """(left, right) edge offsets of ``lane`` from point ``p`` along the path's normal [m],
    and the lane's heading there minus the path's [rad]."""
    ls, r = lane.local_coordinates(p)
    tilt = wrap_angle(lane.heading_at(min(max(ls, 0.0), lane.length)) - path_heading)
    # The edges run along the lane: measured along the path's normal they are 1/cos(tilt)
    # farther (a lane change tilts the path by a few degrees at most; guard anyway).
    c = max(math.cos(tilt), 0.5)
    half = 0.5 * lane.width
    return (half - r) / c, (-half - r) / c, tilt


def lane_lines(path: ReferencePath, network: RoadNetwork, s_values: Sequence[float] | np.ndarray,
               slots: int = 4, config: LaneLineConfig | None = None) -> LaneLines:
    """Lane lines at each path position in ``s_values`` (paper Sec. IV-A-3/6).

    On a normal lane: the lane's own two lines, then outwards the lines of the same-direction
    neighbour lanes (as far as the markings say there is a neighbour: broken or solid), each from
    that lane's real geometry and width at the point; the ``slots`` lines nearest the path are
    kept, sorted left to right. Kinds: broken and changeable for ``vclass`` -> crossable, else
    non-crossable (solid, road edge, opposing boundary). Before a turn (the path's next junction
    begins within ``turn_lookahead`` and turns left or right there, see
    ``ReferencePath.turn_ahead``; no lane change left before it) both lines of the lane become
    non-crossable: the car keeps its turning lane (the paper locks only the side towards the
    adjacent lane; locking both also covers the middle one of several turning lanes). On a
    junction lane, or a lane that runs elsewhere than the path (``LaneLineConfig.max_tilt``):
    the VPF, two non-crossable lines at +-(w/2 + r_offset) around the path.
    """
    cfg = config or LaneLineConfig()
    if slots < 2:
        raise ValueError(f"lane_lines needs slots >= 2, got {slots}")
    s_arr = np.atleast_1d(np.asarray(s_values, dtype=float))
    n = len(s_arr)
    offset = np.zeros((n, slots))
    kind = np.zeros((n, slots), dtype=np.int64)
    width = np.zeros(n)
    own_l = np.zeros(n)
    own_r = np.zeros(n)
    virtual = np.zeros(n, dtype=bool)
    turn = np.zeros(n, dtype=np.int64)
    nr = int(LineKind.NON_CROSSABLE)
    points, headings = path.position(s_arr), path.heading(s_arr)
    for i, s in enumerate(s_arr):
        p, hp = points[i], float(headings[i])
        lane = path.road_lane_at(s)
        left, right, tilt = _edges_in_path_frame(lane, p, hp)
        width[i], own_l[i], own_r[i] = lane.width, left, right
        if lane.is_internal or abs(tilt) > cfg.max_tilt:
            virtual[i] = True
            rg = 0.5 * lane.width + cfg.r_offset
            lines = [(rg, nr), (-rg, nr)]
        else:
            lk, rk = _line_kind(lane, "left", cfg.vclass), _line_kind(lane, "right", cfg.vclass)
            turn[i] = path.turn_ahead(float(s), cfg.turn_lookahead, cfg.turn_angle, network)
            if turn[i]:
                lk = rk = nr
            lines = [(left, lk), (right, rk)]
            lines += _outer_lines(network, lane, p, hp, cfg.vclass)
        if len(lines) > slots:
            lines = sorted(lines, key=lambda t: abs(t[0]))[:slots]
        lines.sort(key=lambda t: -t[0])
        for j, (off, k) in enumerate(lines):
            offset[i, j], kind[i, j] = off, k
    return LaneLines(offset, kind, width, own_l, own_r, virtual, turn)


def _outer_lines(network: RoadNetwork, lane: Lane, p: np.ndarray, hp: float, vclass: str
                 ) -> list[tuple[float, int]]:
    """Outer lines of the same-direction neighbour lanes, walking out on both sides."""
    out = []
    for side, step in (("left", network.left_of), ("right", network.right_of)):
        cur = lane
        for _ in range(16):  # no road has more lanes; guards against a malformed network
            marking = cur.left if side == "left" else cur.right
            if marking not in (Marking.BROKEN, Marking.SOLID):
                break  # a road edge or the opposing boundary: nothing beyond belongs to us
            nb = step(cur)
            if nb is None or not nb.is_vehicle_lane:
                break
            nl, nrr, _ = _edges_in_path_frame(nb, p, hp)
            out.append((nl if side == "left" else nrr, _line_kind(nb, side, vclass)))
            cur = nb
    return out


def _fmt(xy: Sequence[float] | np.ndarray) -> str:
    return f"{float(xy[0]):.2f}, {float(xy[1]):.2f}"
