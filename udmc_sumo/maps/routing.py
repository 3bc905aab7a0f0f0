"""Routes over the SUMO edge graph: which lanes near two points to start and end on, and the
edges between them (``RoadNetwork.route``).

Start and goal lanes are chosen among all lanes near the points by whether the goal can be
reached from the start at all, then by match quality, with route length as a weak tie-breaker
(``ROUTE_LENGTH_WEIGHT``); a start lane from which the next edge cannot be reached by allowed
lane changes costs ``LANE_FOLLOW_PENALTY`` more. Routes begin and end on normal lanes (SUMO's
cannot begin or end inside a junction).
"""

from __future__ import annotations

import itertools
import logging
import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from udmc_sumo.angles import wrap_angle
from udmc_sumo.maps.lane import Lane, LaneMatch

if TYPE_CHECKING:
    from udmc_sumo.maps.network import RoadNetwork

log = logging.getLogger(__name__)

ROUTE_LENGTH_WEIGHT = 0.01
"""Metres of match distance one metre of route length is worth when choosing start/goal lanes:
among reachable candidates the closest match wins unless another is much shorter to drive."""

LANE_FOLLOW_PENALTY = 2.0
"""[m] added to a start lane from which the route's next edge cannot be reached by the lane
changes the markings allow (SUMO's traffic would get stuck; the ego would have to cross a line)."""


@dataclass(frozen=True)
class Route:
    """A route over normal edges, with the lanes and positions it starts and ends at."""

    edges: tuple[str, ...]
    """Normal SUMO edges from start to goal (no internal edges)."""
    start_lane: Lane
    start_s: float
    """SUMO lane position on ``start_lane`` [m]."""
    goal_lane: Lane
    goal_s: float
    """SUMO lane position on ``goal_lane`` [m]."""
    start_offset_m: float
    """Distance of the requested start point from the start lane's centreline [m]."""
    goal_offset_m: float
    """Distance of the requested goal point from the goal lane's centreline [m]."""
    length_m: float
    """Driving distance from start to goal along the route (SUMO lengths) [m]."""


def plan_route(network: RoadNetwork, start_xy: Sequence[float] | np.ndarray,
               goal_xy: Sequence[float] | np.ndarray, start_heading: float | None = None,
               vclass: str = "passenger", search_radius: float = 5.0) -> Route:
    """A route from the lane at ``start_xy`` to the lane at ``goal_xy``.

    Start and goal lanes are chosen among all lanes within ``search_radius`` by whether the
    goal can be reached from the start at all (SUMO edge graph, ``vclass`` permissions), then
    by match quality (distance, and heading at the start when given), with route length as a
    weak tie-breaker. Raises ValueError if a point is near no suitable lane or no candidate
    pair is connected.
    """
    starts = _route_candidates(network, start_xy, start_heading, vclass, search_radius, "start")
    goals = _route_candidates(network, goal_xy, None, vclass, search_radius, "goal")
    best: tuple[float, Route] | None = None
    for (sm, s_lane, s_pos), (gm, g_lane, g_pos) in itertools.product(starts, goals):
        path, length = _path(network, s_lane, s_pos, g_lane, g_pos, vclass)
        if path is None:
            continue
        cost = sm.score + gm.distance + ROUTE_LENGTH_WEIGHT * length
        if len(path) > 1 and not _lane_reaches(network, s_lane, path[1], vclass):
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
            f"lanes {sorted({c[1].id for c in goals})} in {network.path.name}")
    route = best[1]
    log.debug("route %s -> %s: %d edges, %.1f m (offsets %.2f / %.2f m)", route.start_lane.id,
              route.goal_lane.id, len(route.edges), route.length_m, route.start_offset_m,
              route.goal_offset_m)
    return route

def _route_candidates(network: RoadNetwork, xy: Sequence[float] | np.ndarray, heading: float | None,
                      vclass: str, radius: float, what: str
                      ) -> list[tuple[LaneMatch, Lane, float]]:
    """(match, normal lane, position on it) candidates for a route end, best per edge."""
    matches = network.locate(xy, heading=heading, vclass=vclass, max_dist=radius)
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
            for lane, pos in ((network.approach_lane(m.lane), None),
                              (_downstream_normal(network, m.lane), 0.0)):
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
            + f" in {network.path.name}")
    best: dict[str, tuple[LaneMatch, Lane, float]] = {}
    for cand in out:
        edge = cand[1].edge_id
        if edge not in best or cand[0].score < best[edge][0].score:
            best[edge] = cand
    return list(best.values())

def _downstream_normal(network: RoadNetwork, lane: Lane) -> Lane | None:
    """The normal lane a junction lane leads onto (following chained internal lanes)."""
    lane_id = lane.id
    for _ in range(8):  # internal lanes chain at most a few times
        outgoing = network.connections_from(lane_id)
        if not outgoing:
            return None
        lane_id = outgoing[0].to_lane
        nxt = network.lanes.get(lane_id)
        if nxt is not None and not nxt.is_internal:
            return nxt
    return None


def _path(network: RoadNetwork, s_lane: Lane, s_pos: float, g_lane: Lane, g_pos: float,
          vclass: str) -> tuple[list[str] | None, float]:
    net = network.sumolib_net
    e0, e1 = net.getEdge(s_lane.edge_id), net.getEdge(g_lane.edge_id)
    if e0 is e1 and g_pos >= s_pos:
        return [e0.getID()], g_pos - s_pos
    path, cost = net.getShortestPath(e0, e1, vClass=vclass, fromPos=s_pos, toPos=g_pos)
    if path is None:
        return None, math.inf
    edges = [e.getID() for e in path if e.getFunction() == ""]
    return edges, float(cost)

def _lane_reaches(network: RoadNetwork, lane: Lane, next_edge: str, vclass: str) -> bool:
    """Can a vehicle on ``lane`` reach a connection to ``next_edge`` by allowed changes?"""
    seen: set[str] = set()
    todo = [lane]
    while todo:
        ln = todo.pop()
        if ln.id in seen:
            continue
        seen.add(ln.id)
        if any(c.to_edge == next_edge and network.lanes[c.to_lane].allows(vclass)
               for c in network.connections_from(ln.id)):
            return True
        for nb, ok in ((network.left_of(ln), ln.can_change_left(vclass)),
                       (network.right_of(ln), ln.can_change_right(vclass))):
            if ok and nb is not None and nb.allows(vclass):
                todo.append(nb)
    return False


def _fmt(xy: Sequence[float] | np.ndarray) -> str:
    return f"{float(xy[0]):.2f}, {float(xy[1]):.2f}"


def route_lanes(network: RoadNetwork, route: Route, max_hops: int = 8) -> frozenset[str]:
    """Ids of the lanes a car on ``route`` may use: every lane of its edges and the junction
    lanes of the connections between consecutive edges (a chain of up to ``max_hops``)."""
    keep: set[str] = set()
    edges = list(route.edges)
    for a, b in zip(edges, [*edges[1:], None], strict=True):
        for lane in network.edge_lanes(a):
            keep.add(lane.id)
            if b is None:
                continue
            for conn in network.connections_from(lane.id):
                if conn.to_edge != b:
                    continue
                via, hops = conn.via_lane, 0
                while via and hops < max_hops:
                    keep.add(via)
                    nxt = network.connections_from(via)
                    via, hops = (nxt[0].via_lane if nxt else ""), hops + 1
    return frozenset(keep)
