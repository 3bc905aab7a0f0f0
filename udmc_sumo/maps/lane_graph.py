"""The global path's waypoint graph and its A* search (paper Sec. III-A-1).

``LaneGraph``: waypoints every ~2 m along every vehicle lane (junction lanes included), joined
along their lane, from a lane's end to each lane it connects to, and sideways to a waypoint a
lane-change length ahead on a neighbour lane where the marking allows it. ``astar`` finds the
cheapest waypoint path between two points; lane changes cost extra, so they happen only when
the route needs them, and as early as possible (there is then the most room left before the
turn that needs them).

``Waypoint.s`` is the SUMO lane position on ``Waypoint.lane``; points are in the map frame (x
east, y north, metres), headings in radians CCW from +x.
"""

from __future__ import annotations

import heapq
import logging
import math
from collections.abc import Sequence
from dataclasses import dataclass, replace
from typing import Any

import numpy as np

from udmc_sumo.maps.lane import Lane, LaneMatch
from udmc_sumo.maps.lane_graph_parts import GraphConfig, Waypoint  # re-exported here too
from udmc_sumo.maps.lane_links import continuation
from udmc_sumo.maps.network import RoadNetwork
from udmc_sumo.maps.routing import Route, route_lanes

log = logging.getLogger(__name__)

SHORTEST_CHANGE = 2.0
"""Shortest lane change [m] of a route whose lanes connect by no longer one
(``LaneGraph.astar_route``)."""
BRISK_CHANGE = 10.0
"""Planned length of each lane change [m] of such a route: several changes in a row before a
split (three lanes over in 50 m) fit only when each is brisk."""
EASED_CHANGE = 20.0
"""... tried first: three changes in 93 m planned 10 m each put the path 23 deg off its road
at 8 m/s, and the ego swung from lane to lane (Town04 seed-1500 route 28)."""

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
        n_change = 0
        for i, lane in enumerate(lanes):
            f, c, h = int(first[i]), int(count[i]), float(step[i])
            for k in range(f, f + c - 1):
                adj[k].append((k + 1, h, _FOLLOW))
            last = f + c - 1
            seen: set[int] = set()
            for conn in network.connections_from(lane.id):
                # From a normal lane the connection runs through its junction lane (via); from a
                # junction lane to the next junction lane of a chain or onto the normal lane.
                nxt = conn.via_lane or conn.to_lane
                j = index.get(nxt)
                if j is None or j in seen:
                    continue
                seen.add(j)
                target = int(first[j])
                gap = float(np.hypot(*(node_xy[target] - node_xy[last])))
                # Cost never below the straight distance, or A*'s heuristic would overestimate.
                adj[last].append((target, max(h, gap), _FOLLOW))
            for kind, nb, allowed in ((_LEFT, network.left_of(lane),
                                       lane.can_change_left(cfg.vclass)
                                       or not cfg.obey_markings),
                                      (_RIGHT, network.right_of(lane),
                                       lane.can_change_right(cfg.vclass)
                                       or not cfg.obey_markings)):
                j = index.get(nb.id) if (allowed and nb is not None) else None
                if j is None:
                    continue
                n_change += cls._add_changes(adj, node_xy, f, c, nb, int(first[j]),
                                             int(count[j]), float(step[j]), kind, cfg)
                # A change may also end beyond a lane-section link the neighbour goes on
                # through (``lane_links``), rather than being squeezed into its few metres.
                on = continuation(network, nb)
                j2 = None if on is None else index.get(on.lane.id)
                if j2 is not None:
                    n_change += cls._add_changes(adj, node_xy, f, c, nb, int(first[j2]),
                                                 int(count[j2]), float(step[j2]), kind, cfg,
                                                 beyond=on.offset)
        graph = cls(network, float(spacing), cfg, lanes, first, count, step, node_lane, node_s,
                    node_xy, adj)
        log.debug("lane graph of %s: %d lanes, %d waypoints, %d edges (%d lane changes)",
                  network.path.name, len(lanes), graph.num_nodes, graph.num_edges, n_change)
        return graph

    @staticmethod
    def _add_changes(adj: list[list[tuple[int, float, int]]], node_xy: np.ndarray, f: int, c: int,
                     nb: Lane, nb_first: int, nb_count: int, nb_step: float, kind: int,
                     cfg: GraphConfig, beyond: float | None = None) -> int:
        """Lane-change edges from lane nodes ``f..f+c-1`` to ``nb`` (with ``beyond``: to the
        lane of nodes ``nb_first..`` that ``nb`` goes on into, starting ``beyond`` metres after
        ``nb``'s start, only where ``nb`` itself is too short for ``change_length``); returns
        how many."""
        xy = node_xy[f:f + c]
        s_nb, _ = nb.local_coordinates_many(xy)
        g_nb = s_nb / nb.length_factor  # geometric position of the node beside us on nb
        start = 0.0 if beyond is None else beyond
        j = np.clip(np.rint((g_nb + cfg.change_length - start) / nb_step), 0,
                    nb_count - 1).astype(int)
        ahead = start + j * nb_step - g_nb
        ok = ahead >= cfg.min_change_length - 1e-9
        if beyond is not None:
            ok &= g_nb + cfg.change_length > nb.geometric_length
        added = 0
        for k in np.nonzero(ok)[0]:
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

    def astar_from(self, lane: Lane, s: float, goal_xy: Sequence[float] | np.ndarray
                   ) -> list[Waypoint]:
        """Cheapest waypoint path from SUMO position ``s`` on ``lane`` to ``goal_xy`` (snapped
        as in ``astar``), on any lanes; ValueError when there is none."""
        start = self._route_end(lane, s, "start")
        return self._search([start], self._ends(goal_xy, None, "goal"), None,
                            (lane.position(s), goal_xy))

    def astar_route(self, route: Route, leave_route: bool = True) -> list[Waypoint]:
        """Waypoint path along a ``RoadNetwork.route`` result: from its start lane and position
        to its goal lane and position, on its edges and the junction lanes between them (so the
        path and SUMO's route agree); lanes may change on the way.

        When the route's lanes do not connect with lane changes of at least
        ``min_change_length`` (a turn whose lane is reached only over short edges, as at a
        junction right after another; several lanes to cross before a split), each change is
        planned ``EASED_CHANGE`` long, else ``BRISK_CHANGE``, and may be as short as
        ``SHORTEST_CHANGE``; when
        they connect only across a line that forbids the change (a start in a turn lane whose
        turn the route does not take), the path crosses it (with a warning). A change on the
        route beats a path that leaves it, which SUMO's route and the benchmark's judge would
        call off the route. Only when that fails too does the path leave the route's lanes
        (ValueError instead when ``leave_route`` is false)."""
        starts = [self._route_end(route.start_lane, route.start_s, "start")]
        goals = [self._route_end(route.goal_lane, route.goal_s, "goal")]
        points = (route.start_lane.position(route.start_s), route.goal_lane.position(route.goal_s))
        mask = self._route_mask(route)
        try:
            return self._search(starts, goals, mask, points)
        except ValueError as exc:
            first = exc
        short = min(self.config.min_change_length, SHORTEST_CHANGE)
        eased = min(self.config.change_length, EASED_CHANGE)
        brisk = min(self.config.change_length, BRISK_CHANGE)
        for markings, length, how in (
                (True, eased, f"with lane changes of {short:g} m or more, {eased:g} m planned"),
                (True, brisk, f"with lane changes of {short:g} m or more, {brisk:g} m planned"),
                (False, brisk, "across a line that forbids the lane change")):
            relaxed = replace(self.config, change_length=length, min_change_length=short,
                              obey_markings=markings)
            if relaxed == self.config:
                continue
            try:
                path = LaneGraph.build(self.network, self.spacing, relaxed)._search(
                    starts, goals, mask, points)
            except ValueError:
                continue
            (log.info if markings else log.warning)("%s; planned %s", first, how)
            return path
        if not leave_route:
            raise first
        log.warning("%s; planning on all lanes instead", first)
        return self._search(starts, goals, None, points)

    def _route_end(self, lane: Lane, s: float, what: str) -> _End:
        li = self._lane_index.get(lane.id)
        if li is None:
            raise ValueError(f"route {what} lane {lane.id} is not open to {self.config.vclass}")
        return _End(li, min(max(s, 0.0), lane.length), 0.0)

    def _route_mask(self, route: Route) -> list[bool]:
        """Lanes of the route's edges and of the junction lanes linking consecutive ones."""
        keep = route_lanes(self.network, route)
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



def _fmt(xy: Sequence[float] | np.ndarray) -> str:
    return f"{float(xy[0]):.2f}, {float(xy[1]):.2f}"
