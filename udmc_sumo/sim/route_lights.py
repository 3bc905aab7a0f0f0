"""Lights on the ego's own route, for the steps when SUMO's route is not the ego's.

In moved mode the ego is placed on the nearest lane every step. Inside a junction that can be a
junction lane of another link, and SUMO then cuts the ego's route down to that link (``Ego``
gives the route back once the ego is out of the junction). Until then ``getNextTLS`` follows
the cut route and reports nothing: a red light a few metres after the junction was seen again
only 1.9 m before its line, at 7.5 m/s, and run (Town03 seed-3000 routes 24 and 9).

These are the lights the map says lie ahead on the ego's own route: those of the links from one
route edge to the next, after the last route edge the ego was on, whose stop line is still ahead
of its front. An earlier fix carried the lights last seen by SUMO into the junction instead, and
carried a red of a link the ego was not on with it (Town03 route 14, blocked); a light found
here is one of the route's by construction.
"""

from __future__ import annotations

import itertools
import math
from collections import defaultdict
from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    from udmc_sumo.maps.connections import StopLine
    from udmc_sumo.maps.network import RoadNetwork


class RouteLights:
    """The signalised links of one route, and where along it the ego last was."""

    def __init__(self, network: RoadNetwork, route_edges: tuple[str, ...]) -> None:
        self.edges = route_edges
        self._index = 0
        pairs = set(itertools.pairwise(route_edges))
        self._by_pair: dict[tuple[str, str], list[StopLine]] = defaultdict(list)
        for sl in network.stop_lines:
            lane, to = network.lanes.get(sl.lane_id), network.lanes.get(sl.to_lane)
            if lane is None or to is None:
                continue
            if (lane.edge_id, to.edge_id) in pairs:
                self._by_pair[(lane.edge_id, to.edge_id)].append(sl)

    def update(self, edge_id: str) -> None:
        """The ego is on ``edge_id`` (SUMO's edge id; internal and unknown ones are ignored).
        Only forward: a route may come back over an edge it used before."""
        if edge_id in self.edges[self._index:]:
            self._index = self.edges.index(edge_id, self._index)

    def ahead(self, front_xy: np.ndarray, reach: float) -> list[tuple[StopLine, float]]:
        """``(stop line, distance [m] from the ego's front)`` of each light within ``reach``
        on the route from the last edge the ego was on, nearest first; of the lanes of one
        link, the stop line nearest the ego."""
        out: list[tuple[StopLine, float]] = []
        fx, fy = float(front_xy[0]), float(front_xy[1])
        for k in range(self._index, len(self.edges) - 1):
            lines = self._by_pair.get((self.edges[k], self.edges[k + 1]))
            if not lines:
                continue
            best: tuple[StopLine, float] | None = None
            for sl in lines:
                dx, dy = sl.xy[0] - fx, sl.xy[1] - fy
                if dx * math.cos(sl.heading) + dy * math.sin(sl.heading) <= 0.0:
                    continue  # its line is behind the front: passed
                d = math.hypot(dx, dy)
                if best is None or d < best[1]:
                    best = (sl, d)
            if best is None:
                continue
            if best[1] > reach:
                break
            out.append(best)
        return out
