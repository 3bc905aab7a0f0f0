"""The road network as the controller sees it, read from a SUMO ``.net.xml``: its lanes (with
their frames and markings, ``lane.Lane``), point-to-lane lookup, the connections between lanes
and which of them yield to which (``connections``), stop lines, junction areas and routes
(``routing``).

sumolib's network stays behind ``RoadNetwork``: everything the controller needs comes out as
the project's own frozen dataclasses (``Lane``, ``Connection``, ``StopLine``, ``Route``).
"""

from __future__ import annotations

import logging
import math
from collections.abc import Mapping, Sequence
from pathlib import Path
from types import MappingProxyType
from typing import Any

import numpy as np
import sumolib
from scipy.spatial import cKDTree

from udmc_sumo.angles import wrap_angle
from udmc_sumo.maps.connections import Connection, Links, StopLine
from udmc_sumo.maps.lane import Lane, LaneMatch
from udmc_sumo.maps.markings import build_lanes, read_lane_attrs
from udmc_sumo.maps.routing import Route, plan_route

log = logging.getLogger(__name__)

INDEX_SPACING = 0.5
"""Spacing of the centreline samples in the spatial index [m]."""



class RoadNetwork:
    """A SUMO network with lanes, markings, a spatial index, connections, stop lines and
    junction areas. Build with ``load``."""

    def __init__(self, path: Path, sumolib_net: Any, lanes: dict[str, Lane]) -> None:
        self.path = Path(path)
        self.sumolib_net = sumolib_net
        ox, oy = sumolib_net.getLocationOffset()
        self.net_offset: tuple[float, float] = (float(ox), float(oy))
        self._lanes = lanes
        self.lanes: Mapping[str, Lane] = MappingProxyType(self._lanes)
        self._build_index()
        self.stop_lines: tuple[StopLine, ...] = self._build_stop_lines()
        self.junction_areas: Mapping[str, np.ndarray] = MappingProxyType(
            self._build_junction_areas())
        self._junction_bbox = {j: (p.min(axis=0), p.max(axis=0))
                               for j, p in self.junction_areas.items()}
        self._links = Links(sumolib_net)
        edge_lanes: dict[str, list[Lane]] = {}
        for ln in lanes.values():
            edge_lanes.setdefault(ln.edge_id, []).append(ln)
        self._edge_lanes = {e: tuple(sorted(v, key=lambda ln: ln.index))
                            for e, v in edge_lanes.items()}

    # -- loading ---------------------------------------------------------------------------
    @classmethod
    def load(cls, path: Path | str) -> RoadNetwork:
        """Read a ``.net.xml``; FileNotFoundError if missing, ValueError if not a SUMO network."""
        path = Path(path)
        if not path.is_file():
            raise FileNotFoundError(f"SUMO network not found: {path}")
        try:
            net = sumolib.net.readNet(str(path), withInternal=True, withPedestrianConnections=True)
            lane_attrs = read_lane_attrs(path)
        except Exception as exc:  # sumolib raises whatever its XML parser raises
            raise ValueError(f"{path} is not a valid SUMO network: {exc}") from exc
        if not net.getEdges():
            raise ValueError(f"{path} is not a valid SUMO network: it has no edges")
        return cls(path, net, build_lanes(net, lane_attrs))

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
        """A route from the lane at ``start_xy`` to the lane at ``goal_xy`` (``routing.plan_route``:
        the reachable pair of nearby lanes that matches best). ValueError if a point is near no
        suitable lane or no candidate pair is connected."""
        return plan_route(self, start_xy, goal_xy, start_heading, vclass, search_radius)

    # -- connections -----------------------------------------------------------------------
    def edge_lanes(self, edge_id: str) -> tuple[Lane, ...]:
        """The lanes of an edge, right to left (index order); KeyError for an unknown edge."""
        try:
            return self._edge_lanes[edge_id]
        except KeyError:
            raise KeyError(f"no edge '{edge_id}' in {self.path.name}") from None

    def connections_from(self, lane_id: str) -> tuple[Connection, ...]:
        """Connections leaving a lane, in the network file's order (from a normal lane through
        its junction lane, from a junction lane to the next one or onto a normal lane)."""
        return self._links.outgoing(lane_id)

    def incoming_lanes(self, lane_id: str) -> tuple[str, ...]:
        """Ids of the lanes with a connection onto a lane."""
        return self._links.incoming_lanes(lane_id)

    def approach_lane(self, lane: Lane) -> Lane | None:
        """The normal lane whose connection runs through a junction lane, if any."""
        lid = self._links.approach_lane(lane.id)
        return self._lanes.get(lid) if lid else None

    def connection_via(self, from_lane: str, via_lane: str) -> Connection | None:
        """The connection from a lane that runs through the junction lane ``via_lane``."""
        return next((c for c in self.connections_from(from_lane) if c.via_lane == via_lane),
                    None)

    def yields_to(self, connection: Connection) -> tuple[Connection, ...]:
        """The connections of its junction that ``connection`` must let go first (SUMO's
        junction logic, ``connections`` module)."""
        return self._links.yields_to(connection)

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

