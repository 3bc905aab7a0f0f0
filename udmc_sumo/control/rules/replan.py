"""The path planned again from a lane the ego is on, for the rules that need it.

The reference path is planned once from the route (``ReferencePath.from_route``). Two rules
plan it again where the ego's lane is not the path's: the lane change gap rule
(``lane_change_gap``), held long at a lane's end or past it, and lane adoption
(``lane_adoption``), settled on the lane beside the path's.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from udmc_sumo.angles import wrap_angle
from udmc_sumo.maps.lane import Lane
from udmc_sumo.maps.lane_graph import LaneGraph
from udmc_sumo.maps.reference_path import ReferencePath
from udmc_sumo.maps.routing import Route


def path_from_lane(graph: LaneGraph, route: Route, lane: Lane, xy: np.ndarray,
                   direct: bool = True) -> ReferencePath | None:
    """The path along ``route``'s roads from the point ``xy`` on ``lane`` (one of the route's
    edges); when ``direct``, only if it enters the next junction from ``lane`` itself: a path
    that still changes lanes first would need the gap the ego has been waiting for (``None``
    then)."""
    if lane.edge_id not in route.edges:
        return None
    s = float(np.clip(lane.local_coordinates(xy)[0], 0.0, lane.length))
    rest = replace(route, edges=route.edges[route.edges.index(lane.edge_id):],
                   start_lane=lane, start_s=s)
    try:
        path = ReferencePath(graph.astar_route(rest, leave_route=False))
    except ValueError:
        return None
    entry = path.junction_spans[0][0] if path.junction_spans else path.length
    if direct and any(a < entry for a, _ in path.lane_change_spans):
        return None
    return path


def path_from_here(graph: LaneGraph, route: Route, lane: Lane, ego: np.ndarray
                   ) -> ReferencePath | None:
    """The path to ``route``'s goal, on any lanes, from the ego's point on the junction lane it
    entered from ``lane`` (of ``lane``'s links, the one nearest the ego): the module's second
    paragraph. ``None`` where there is none. Snapped freely, the start took the path's own
    link 3 m to the side, and the ego cut across to it unchecked."""
    links = [graph.network.lane(c.via_lane) for c in graph.network.connections_from(lane.id)
             if c.via_lane]
    if not links:
        return None

    def at(ln: Lane) -> float:
        return float(np.clip(ln.local_coordinates(ego[:2])[0], 0.0, ln.length))

    def misfit(ln: Lane) -> float:  # [m] off it, plus [rad] off its heading there
        return ln.distance(ego[:2]) + abs(wrap_angle(float(ln.heading_at(at(ln)))
                                                     - float(ego[2])))

    link = min(links, key=misfit)
    s = at(link)
    try:
        return ReferencePath(graph.astar_from(link, s, route.goal_lane.position(route.goal_s)))
    except ValueError:
        return None
