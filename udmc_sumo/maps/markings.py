"""Lanes read from a SUMO network, with the markings on each side (``lane.Marking``).

A side is ``BROKEN`` or ``SOLID`` towards a same-direction vehicle lane (by SUMO's
``changeLeft`` / ``changeRight``, which ``opendrive.postprocess`` writes from the road marks),
``OPPOSING`` where the edge of the other direction runs alongside (also across a road that
netconvert split at different places on its two sides), ``ROAD_EDGE`` otherwise; lanes inside
junctions have ``NONE``. sumolib keeps neither the change permissions nor the lane type, so
they are read from the XML directly.
"""

from __future__ import annotations

import itertools
import xml.etree.ElementTree as ET
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

from udmc_sumo.maps.lane import ALL_CLASSES, VEHICLE_CLASSES, Lane, Marking


def build_lanes(sumolib_net: Any, lane_attrs: Mapping[str, dict[str, str]]) -> dict[str, Lane]:
    """Every lane of a sumolib network (internal ones included) with its markings;
    ``lane_attrs`` as ``read_lane_attrs`` returns them."""
    raw: list[tuple[Any, Any, str, frozenset[str]]] = []
    for edge in sumolib_net.getEdges(withInternal=True):
        function = edge.getFunction() or "normal"
        for sl in edge.getLanes():
            raw.append((edge, sl, function, frozenset(sl.getPermissions())))
    vehicle = {sl.getID(): bool(perm & VEHICLE_CLASSES) for _, sl, _, perm in raw}
    opposing = _opposing_edges(sumolib_net, vehicle)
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

def _opposing_edges(sumolib_net: Any, vehicle: Mapping[str, bool]) -> set[str]:
    """Normal edges with vehicle traffic in the opposite direction right next to them."""
    def has_vehicles(e: Any) -> bool:
        return any(vehicle[sl.getID()] for sl in e.getLanes())

    def road_side(e: Any) -> tuple[str, int] | None:
        for sl in e.getLanes():
            road, _, lid = (sl.getParam("origId", "") or "").rpartition("_")
            if road and lid.lstrip("-").isdigit():
                return road, (-1 if lid.startswith("-") else 1)
        return None

    normal = [e for e in sumolib_net.getEdges(withInternal=False) if has_vehicles(e)]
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


def read_lane_attrs(path: Path) -> dict[str, dict[str, str]]:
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

