"""The road network drawn onto a matplotlib axes: junctions, lanes, sidewalks, crossings, the
lane markings (solid, broken, opposing in yellow, road edges) and the ego's route."""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import numpy as np

from udmc_sumo.maps.lane import Lane, Marking
from udmc_sumo.maps.network import RoadNetwork

ROAD = "#5a5a5a"
SIDEWALK = "#c9c3b6"
JUNCTION = "#6b6b6b"
ROUTE = "#3d7be0"
GROUND = "#dfe8d8"
SAMPLE_M = 2.0
"""[m] spacing of the points drawn along a lane"""

_MARK_STYLE = {
    Marking.SOLID: ("white", "-", 1.0),
    Marking.BROKEN: ("white", (0, (4, 6)), 0.8),
    Marking.OPPOSING: ("#f2c230", "-", 1.2),
    Marking.ROAD_EDGE: ("white", "-", 0.6),
}
"""Marking -> (colour, line style, width [pt])"""

Box = tuple[float, float, float, float]
"""(x_min, y_min, x_max, y_max) [m]"""


def _edges(lane: Lane) -> tuple[np.ndarray, np.ndarray]:
    """The lane's left and right border polylines."""
    n = max(2, math.ceil(lane.geometric_length / SAMPLE_M) + 1)
    s = np.linspace(0.0, lane.length, n)
    half = 0.5 * np.asarray(lane.width_at(s), dtype=float)
    return lane.positions(s, half), lane.positions(s, -half)


def _visible(lane: Lane, box: Box | None) -> bool:
    return box is None or _box_overlaps(lane.shape, box)


def draw_map(ax: Any, network: RoadNetwork, box: Box | None = None,
             route_edges: Sequence[str] = ()) -> None:
    """Draw the lanes within ``box`` (all without), the route's lanes tinted."""
    from matplotlib.collections import LineCollection, PolyCollection

    junctions = [p for p in network.junction_areas.values()
                 if box is None or _box_overlaps(p, box)]
    ax.add_collection(PolyCollection(junctions, facecolors=JUNCTION, edgecolors="none",
                                     zorder=0))
    polys: dict[str, list[np.ndarray]] = {"road": [], "walk": [], "crossing": [], "route": []}
    lines: dict[Marking, list[np.ndarray]] = {m: [] for m in _MARK_STYLE}
    route = set(route_edges)
    for lane in network.lanes.values():
        if not _visible(lane, box):
            continue
        left, right = _edges(lane)
        poly = np.vstack([left, right[::-1]])
        if lane.function == "crossing":
            polys["crossing"].append(poly)
            continue
        polys["road" if lane.is_vehicle_lane else "walk"].append(poly)
        if lane.edge_id in route and lane.is_vehicle_lane:
            polys["route"].append(poly)
        if lane.function == "normal" and lane.is_vehicle_lane:
            # The left line of a lane is the right line of its left neighbour: draw it once,
            # and the right side only where it ends the carriageway.
            if lane.left in lines:
                lines[lane.left].append(left)
            if lane.right.is_boundary:
                lines[lane.right].append(right)
    style = {"road": dict(facecolors=ROAD), "walk": dict(facecolors=SIDEWALK),
             "crossing": dict(facecolors="#e8e8e8", hatch="||||", edgecolors="#9a9a9a",
                              linewidths=0.0),
             "route": dict(facecolors=ROUTE, alpha=0.25)}
    for z, key in enumerate(("walk", "road", "crossing", "route"), start=1):
        kw: dict[str, Any] = {"edgecolors": "none", **style[key]}
        ax.add_collection(PolyCollection(polys[key], zorder=z, **kw))
    for mark, segs in lines.items():
        colour, ls, lw = _MARK_STYLE[mark]
        ax.add_collection(LineCollection(segs, colors=colour, linestyles=ls, linewidths=lw,
                                         zorder=5))
    ax.set_aspect("equal")
    ax.set_facecolor(GROUND)


def _box_overlaps(poly: np.ndarray, box: Box) -> bool:
    lo, hi = poly.min(axis=0), poly.max(axis=0)
    return not (hi[0] < box[0] or lo[0] > box[2] or hi[1] < box[1] or lo[1] > box[3])


def box_around(xy: np.ndarray, margin: float) -> Box:
    """The bounding box of the points ``xy`` (n, 2), grown by ``margin`` [m] and made square."""
    lo, hi = np.nanmin(xy, axis=0), np.nanmax(xy, axis=0)
    centre, half = (lo + hi) / 2, max(hi[0] - lo[0], hi[1] - lo[1]) / 2 + margin
    return (centre[0] - half, centre[1] - half, centre[0] + half, centre[1] + half)


def set_view(ax: Any, box: Box) -> None:
    ax.set_xlim(box[0], box[2])
    ax.set_ylim(box[1], box[3])
