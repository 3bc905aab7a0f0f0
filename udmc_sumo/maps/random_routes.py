"""Seeded random benchmark routes on any network: start and goal on lanes open to cars, a given
road length apart.

Each draw picks a start and a goal independently: a normal driving lane (OpenDRIVE type
``driving``, or untyped; not a parking lane) open to the vehicle class, with
probability proportional to its length (so every metre of road is equally likely, and a long
road is not under-represented against many junction stubs), and a position on it uniformly,
``END_MARGIN`` inside its ends. The pair is kept when ``RoadNetwork.route`` connects them with a
driving distance in ``[min_length, max_length]``; else it is drawn again, up to
``attempts_per_route`` times the routes asked for. Routes that turn back (a U-turn: SUMO's
turnaround at a dead end, which netconvert adds at every free road end) are drawn again unless
``turnarounds`` is set: leaderboard routes never have them. Nor are routes kept whose start lane
does not lead the route's way and leaves too little room to change lanes before the first
junction (less than ``START_CHANGE_ROOM`` per change, ``cramped_start``): no car changes lanes
in 3 m from rest at a stop line. The same network and seed give the
same routes (NumPy's PCG64 generator; lanes taken in id order).
"""

from __future__ import annotations

import itertools
import logging
import math

import numpy as np

from udmc_sumo.angles import wrap_angle
from udmc_sumo.maps.lane import Lane, LaneMatch
from udmc_sumo.maps.lane_graph import GraphConfig, LaneGraph
from udmc_sumo.maps.network import RoadNetwork
from udmc_sumo.maps.reference_path import ReferencePath
from udmc_sumo.maps.route_file import (
    DRIVING_LANE_TYPES,
    END_MARGIN,
    PlannedRoute,
    SnappedWaypoint,
    plan_through,
)

log = logging.getLogger(__name__)

ATTEMPTS_PER_ROUTE = 200
"""Default bound on draws per route asked for."""

TURN_BACK = math.radians(150.0)
"""Heading change from one edge of a route to the next that is turning back [rad]."""


def draw_routes(network: RoadNetwork, n: int, seed: int, min_length: float = 200.0,
                max_length: float = 600.0, vclass: str = "passenger", town: str = "",
                attempts_per_route: int = ATTEMPTS_PER_ROUTE, turnarounds: bool = False
                ) -> list[PlannedRoute]:
    """``n`` routes with driving distance in ``[min_length, max_length]`` [m], seeded.

    Route ids are ``random_<seed>_<k>``; ``town`` is carried into each route. ValueError when the
    arguments make no sense or when ``attempts_per_route * n`` draws did not find ``n`` routes
    (the network has no, or too few, pairs of car lanes that far apart and connected).
    """
    if isinstance(n, bool) or not isinstance(n, int) or n < 1:
        raise ValueError(f"draw_routes needs n >= 1 routes, got {n!r}")
    if not 0.0 <= min_length <= max_length:
        raise ValueError(f"draw_routes needs 0 <= min_length <= max_length, got "
                         f"{min_length!r} and {max_length!r}")
    if attempts_per_route < 1:
        raise ValueError(f"draw_routes needs attempts_per_route >= 1, got {attempts_per_route}")
    lanes = sorted((ln for ln in network.lanes.values()
                    if not ln.is_internal and ln.allows(vclass) and ln.length > 0.0
                    and ln.lane_type in DRIVING_LANE_TYPES),
                   key=lambda ln: ln.id)
    if not lanes:
        raise ValueError(f"{network.path.name} has no driving lane open to {vclass}")
    by_edge = {ln.edge_id: ln for ln in reversed(lanes)}  # one lane per edge, for headings
    lengths = np.array([ln.length for ln in lanes])
    weights = lengths / lengths.sum()
    rng = np.random.default_rng(seed)
    graph = LaneGraph.build(network, config=GraphConfig(vclass=vclass))
    routes: list[PlannedRoute] = []
    budget = attempts_per_route * n
    draws = 0
    while len(routes) < n and draws < budget:
        draws += 1
        ends = [_draw_point(lanes, weights, rng, k) for k in range(2)]
        rid = f"random_{seed}_{len(routes)}"
        try:
            planned = plan_through(network, rid, town, ends, vclass)
        except ValueError:
            continue  # not connected for vclass: draw again
        if not min_length <= planned.length_m <= max_length:
            continue
        if not turnarounds and _turns_back(network, planned.route.edges, by_edge):
            continue
        try:
            # The driver's lane path must keep to the route's lanes from the start lane on: a
            # start lane whose only way on leaves the route (a lane that exits before the
            # route's next edge) would be judged off route within seconds.
            path = ReferencePath(graph.astar_route(planned.route, leave_route=False))
        except ValueError:
            continue
        if cramped_start(path):
            continue
        routes.append(planned)
    if len(routes) < n:
        raise ValueError(
            f"{network.path.name}: found {len(routes)} of {n} routes between lanes open to "
            f"{vclass} with a driving distance of {min_length:g} to {max_length:g} m in {draws} "
            f"draws (seed {seed}); the network may have no such pairs: try other lengths")
    log.info("drew %d routes (seed %d) in %d draws, %.0f to %.0f m", n, seed, draws,
             min(r.length_m for r in routes), max(r.length_m for r in routes))
    return routes


START_CHANGE_ROOM = 20.0
"""Road before the first junction a route's start needs per lane change its path makes there
[m]: a change in traffic takes 3 to 4 s, 15 to 20 m at the 5 m/s of a car setting off."""


def cramped_start(path: ReferencePath, room: float = START_CHANGE_ROOM) -> bool:
    """Does ``path`` make more lane changes before its first junction than fit ``room`` [m]
    each? The lane graph squeezes them in where nothing else connects the route's lanes: a
    start 1.4 m before a stop line in the lane beside its turn's (Town10HD, road 20) asked for
    a 3.5 m shift in 3.8 m from rest, one on Town04 road 40 for three changes in 35 m. SUMO's
    driver makes them by moving sideways on the spot; a car cannot, and the ego stood held
    there or crossed the lanes in the junction."""
    entry = path.junction_spans[0][0] if path.junction_spans else path.length
    changes = sum(1 for a, _ in path.lane_change_spans if a < entry)
    return changes > 0 and entry < changes * room


def _turns_back(network: RoadNetwork, edges: tuple[str, ...], by_edge: dict[str, Lane]
                ) -> bool:
    """Does the route reverse its heading (by more than ``TURN_BACK``) from an edge to the
    next?"""
    for a, b in itertools.pairwise(edges):
        la = by_edge.get(a) or _any_lane(network, a)
        lb = by_edge.get(b) or _any_lane(network, b)
        turn = wrap_angle(float(lb.heading_at(0.0)) - float(la.heading_at(la.length)))
        if abs(turn) > TURN_BACK:
            return True
    return False


def _any_lane(network: RoadNetwork, edge_id: str) -> Lane:
    """A lane of an edge none of whose lanes is a driving lane (routes may pass such edges)."""
    return next(ln for ln in network.lanes.values() if ln.edge_id == edge_id)


def _draw_point(lanes: list[Lane], weights: np.ndarray, rng: np.random.Generator, index: int
                ) -> SnappedWaypoint:
    lane = lanes[int(rng.choice(len(lanes), p=weights))]
    margin = min(END_MARGIN, 0.5 * lane.length)
    s = float(rng.uniform(margin, lane.length - margin))
    x, y = lane.position(s)
    heading = float(lane.heading_at(s))
    return SnappedWaypoint(index, (x, y), heading, LaneMatch(lane, s, 0.0, 0.0, 0.0))
