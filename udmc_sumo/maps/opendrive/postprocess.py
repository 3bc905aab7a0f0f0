"""Corrections of netconvert's ``.net.xml``: lane-change permissions from the road marks,
pedestrian-only sidewalks, overshooting lane ends trimmed.

SUMO's side of it: with ``--output.original-names`` every lane carries a parameter ``origId`` of
the form ``"<roadId>_<laneId>"`` (e.g. ``"17_-2"``); edges are named ``-<roadId>`` for the right
(negative) lanes and ``<roadId>`` for the left ones, with ``#<k>`` appended when netconvert
splits a road (at lane sections, for instance; the s range of each piece is recovered from the
chain of edges). Lane index 0 is the rightmost lane in driving direction, which is the outermost
OpenDRIVE lane (largest ``|laneId|``) on either side. A lane's ``changeLeft`` is the permission
to move to index+1 (towards the reference line), ``changeRight`` to index-1. To forbid a change
for every ordinary vehicle class we write ``"ignoring"``: the special class of vehicles that
ignore all restrictions, so no real vehicle class may change (checked against SUMO 1.28: a fast
car stuck behind a slow one overtakes with no attribute or with ``changeLeft="all"``, and stays
put with ``changeLeft="ignoring"``).
"""

from __future__ import annotations

import itertools
import logging
import math
import re
import xml.etree.ElementTree as ET
from collections import defaultdict
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from pathlib import Path

from udmc_sumo.maps.opendrive.road_marks import OdrRoad, border_allowed, read_road_marks, xml_float

log = logging.getLogger(__name__)

POSTPROCESS_VERSION = 3
"""Bump whenever the pre- or post-processing changes what it writes: it is part of the cache
key."""

CHANGE_FORBIDDEN = "ignoring"
"""``changeLeft``/``changeRight`` value that forbids a lane change for every vehicle class."""


@dataclass(frozen=True)
class PostprocessStats:
    forbidden_changes: int
    """Lane-change directions set to forbidden."""
    sidewalks_restricted: int
    internal_restricted: int
    overshoots_trimmed: int = 0
    """Lanes whose overshooting end was cut back."""

    def __str__(self) -> str:
        return (f"{self.forbidden_changes} lane changes forbidden by road marks, "
                f"{self.sidewalks_restricted} sidewalks + {self.internal_restricted} internal "
                f"lanes restricted to pedestrians, {self.overshoots_trimmed} overshooting "
                f"lane end(s) trimmed")


def _parse_orig_id(lane: ET.Element) -> tuple[str, int] | None:
    for p in lane.findall("param"):
        if p.get("key") == "origId":
            road, _, lid = (p.get("value") or "").rpartition("_")
            try:
                return road, int(lid)
            except ValueError:
                return None
    return None


def _polyline_length(points: list[tuple[float, float]]) -> float:
    return sum(math.dist(a, b) for a, b in itertools.pairwise(points))


def _format_shape(points: Sequence[tuple[float, float]]) -> str:
    return " ".join(f"{x:.2f},{y:.2f}" for x, y in points)


def _parse_shape(text: str) -> list[tuple[float, float]]:
    out = []
    for tok in text.split():
        xy = tok.split(",")
        out.append((float(xy[0]), float(xy[1])))
    return out


def _edge_s_ranges(edges: list[ET.Element], junction_xy: dict[str, tuple[float, float]],
                   side: int, road_length: float) -> dict[str, tuple[float, float]]:
    """Road-s range covered by each edge of one side of one road.

    The edges of a side form a chain from node to node (in driving direction: increasing s on the
    right side, decreasing on the left). Their geometry follows the reference line, so cumulative
    lengths along the chain, scaled to the road's length, give the s ranges. Anything that is not
    a simple chain gets the whole road.
    """
    whole = {e.get("id", ""): (0.0, road_length) for e in edges}
    if len(edges) == 1:
        return whole
    by_from = {e.get("from"): e for e in edges}
    tos = {e.get("to") for e in edges}
    heads = [e for e in edges if e.get("from") not in tos]
    if len(by_from) != len(edges) or len(heads) != 1:
        return whole
    chain, seen = [heads[0]], {heads[0].get("id")}
    while (nxt := by_from.get(chain[-1].get("to"))) is not None and nxt.get("id") not in seen:
        chain.append(nxt)
        seen.add(nxt.get("id"))
    if len(chain) != len(edges):
        return whole
    lengths = []
    for e in chain:
        shape = e.get("shape")
        pts = (_parse_shape(shape) if shape else
               [junction_xy.get(e.get("from", ""), (0.0, 0.0)),
                junction_xy.get(e.get("to", ""), (0.0, 0.0))])
        lengths.append(_polyline_length(pts))
    total = sum(lengths)
    if total <= 0:
        return whole
    scale = (road_length if road_length > 0 else total) / total
    out, acc = {}, 0.0
    for e, ln in zip(chain, lengths, strict=True):
        a, b = acc * scale, (acc + ln) * scale
        acc += ln
        L = road_length if road_length > 0 else total
        out[e.get("id", "")] = (a, b) if side < 0 else (L - b, L - a)
    return out


def _permission_set(lane: ET.Element, all_classes: frozenset[str]) -> frozenset[str]:
    allow, disallow = lane.get("allow"), lane.get("disallow")
    if allow is not None:
        return all_classes if allow.strip() == "all" else frozenset(allow.split())
    if disallow is not None:
        return frozenset() if disallow.strip() == "all" else all_classes - set(disallow.split())
    return all_classes


def _vehicle_classes() -> frozenset[str]:
    from sumolib.net.lane import SUMO_VEHICLE_CLASSES, SUMO_VEHICLE_CLASSES_DEPRECATED

    return frozenset(SUMO_VEHICLE_CLASSES - SUMO_VEHICLE_CLASSES_DEPRECATED)


def _set_permissions(lane: ET.Element, allowed: frozenset[str],
                     all_classes: frozenset[str]) -> None:
    lane.attrib.pop("allow", None)
    lane.attrib.pop("disallow", None)
    if allowed >= all_classes:
        return
    if allowed:
        lane.set("allow", " ".join(sorted(allowed)))
    else:
        lane.set("disallow", "all")


def postprocess(net_in: Path, odr_root: ET.Element, net_out: Path,
                header_paths: dict[str, str] | None = None) -> PostprocessStats:
    """Write ``net_in`` with road-mark lane-change permissions and pedestrian-only sidewalks.

    ``header_paths`` replaces paths in netconvert's header comment (temporary -> real names).
    """
    text = net_in.read_text(encoding="utf-8")
    parser = ET.XMLParser(target=ET.TreeBuilder(insert_comments=True))
    net = ET.fromstring(text, parser=parser)
    roads = read_road_marks(odr_root)
    all_classes = _vehicle_classes()

    lanes: dict[str, ET.Element] = {}
    normal_edges: list[ET.Element] = []
    for edge in net.iter("edge"):
        for lane in edge.iter("lane"):
            lanes[lane.get("id", "")] = lane
        if edge.get("function") in (None, "normal"):
            normal_edges.append(edge)
    junction_xy = {j.get("id", ""): (xml_float(j.get("x"), 0.0), xml_float(j.get("y"), 0.0))
                   for j in net.iter("junction")}

    sidewalks, internal = _restrict_sidewalks(net, normal_edges, lanes, all_classes)
    forbidden = _apply_lane_change_permissions(normal_edges, roads, junction_xy)
    trimmed = trim_overshoots(net, lanes)

    note = ET.Comment(
        f" post-processed by udmc_sumo.maps.opendrive v{POSTPROCESS_VERSION}: changeLeft/"
        f"changeRight from OpenDRIVE road marks, sidewalks pedestrian-only, overshooting "
        f"lane ends trimmed ")
    note.tail = "\n\n    "
    net.insert(0, note)
    # ElementTree drops what precedes the root element; keep netconvert's header comment (it
    # records the options used) by copying that prefix verbatim.
    root_tag = re.search(r"^\s*<net[\s>]", text, re.MULTILINE)
    prolog = text[:root_tag.start()] if root_tag else ""
    for tmp_path, real in (header_paths or {}).items():
        prolog = prolog.replace(tmp_path, real)
    if not prolog.lstrip().startswith("<?xml"):
        prolog = '<?xml version="1.0" encoding="UTF-8"?>\n' + prolog
    net_out.write_text(prolog + ET.tostring(net, encoding="unicode") + "\n", encoding="utf-8")
    return PostprocessStats(forbidden, sidewalks, internal, trimmed)


_MIN_OVERSHOOT = 2.0
"""A lane must run on this far past the next lane's start to count as overshooting [m]."""
_OVERSHOOT_BESIDE = 4.0
"""... and the next lane's first point must lie within this distance of the lane [m]."""
_TRIM_LINK = 0.1
"""Length of the link that replaces an overshoot's junction lane [m] (SUMO's POSITION_EPS)."""


def trim_overshoots(net: ET.Element, lanes: dict[str, ET.Element]) -> int:
    """Cut back lanes that run on past the lane they lead into (see the module docstring).

    A lane qualifies when it has exactly one link with a junction lane, the next lane's first
    point lies beside it (within ``_OVERSHOOT_BESIDE``) at least ``_MIN_OVERSHOOT`` before its
    end, and the junction lane's first segment points backwards. Returns the number of lanes
    trimmed.

    SUMO keeps one length for all lanes of an edge (netconvert writes the mean of their shape
    lengths); an edge with a trimmed lane gets the new mean on every lane.
    """
    edge_of = {lane.get("id", ""): edge for edge in net.iter("edge") for lane in edge.iter("lane")}
    touched: dict[str, ET.Element] = {}
    links: dict[str, list[ET.Element]] = {}
    for c in net.iter("connection"):
        if c.get("via"):
            links.setdefault(f"{c.get('from')}_{c.get('fromLane')}", []).append(c)
    trimmed = 0
    for lane_id, conns in links.items():
        lane = lanes.get(lane_id)
        if lane is None or len(conns) != 1 or lane_id.startswith(":"):
            continue
        c = conns[0]
        nxt, via = lanes.get(f"{c.get('to')}_{c.get('toLane')}"), lanes.get(c.get("via", ""))
        if nxt is None or via is None:
            continue
        pts = _parse_shape(lane.get("shape", ""))
        via_pts = _parse_shape(via.get("shape", ""))
        q = _parse_shape(nxt.get("shape", ""))[:1]
        if len(pts) < 2 or len(via_pts) < 2 or not q:
            continue
        cut = _overshoot_vertex(pts, q[0])
        last = (pts[-1][0] - pts[-2][0], pts[-1][1] - pts[-2][1])
        back = (via_pts[1][0] - via_pts[0][0], via_pts[1][1] - via_pts[0][1])
        if cut is None or last[0] * back[0] + last[1] * back[1] >= 0.0:
            continue
        qx, qy = q[0]
        vx, vy = pts[cut]
        d = math.hypot(qx - vx, qy - vy)
        if d <= 2 * _TRIM_LINK:
            continue
        end = (qx - _TRIM_LINK * (qx - vx) / d, qy - _TRIM_LINK * (qy - vy) / d)
        new = [*pts[:cut + 1], end]
        lane.set("shape", _format_shape(new))
        touched[lane_id] = edge_of[lane_id]
        via.set("shape", _format_shape([end, (qx, qy)]))
        via.set("length", f"{_TRIM_LINK:.2f}")
        log.debug("trimmed overshooting lane %s: %.1f m -> %.1f m", lane_id,
                  _polyline_length(pts), _polyline_length(new))
        trimmed += 1
    for edge in {id(e): e for e in touched.values()}.values():
        edge_lanes = list(edge.iter("lane"))
        mean = sum(_polyline_length(_parse_shape(ln.get("shape", ""))) for ln in edge_lanes)
        for ln in edge_lanes:
            ln.set("length", f"{mean / len(edge_lanes):.2f}")
    return trimmed


def _overshoot_vertex(pts: list[tuple[float, float]], q: tuple[float, float]) -> int | None:
    """Index of the vertex that begins the segment beside which ``q`` lies, when that is at
    least ``_MIN_OVERSHOOT`` before the polyline's end and ``q`` near it."""
    total = _polyline_length(pts)
    best: tuple[float, int, float] | None = None  # (distance, segment, arc position)
    acc = 0.0
    for i, (a, b) in enumerate(itertools.pairwise(pts)):
        seg = math.dist(a, b)
        if seg > 0:
            t = ((q[0] - a[0]) * (b[0] - a[0]) + (q[1] - a[1]) * (b[1] - a[1])) / seg**2
            t = min(max(t, 0.0), 1.0)
            px, py = a[0] + t * (b[0] - a[0]), a[1] + t * (b[1] - a[1])
            dist = math.hypot(q[0] - px, q[1] - py)
            if best is None or dist < best[0]:
                best = (dist, i, acc + t * seg)
        acc += seg
    if best is None or best[0] > _OVERSHOOT_BESIDE or total - best[2] < _MIN_OVERSHOOT:
        return None
    return best[1]


def _restrict_sidewalks(net: ET.Element, normal_edges: Iterable[ET.Element],
                        lanes: dict[str, ET.Element], all_classes: frozenset[str]
                        ) -> tuple[int, int]:
    ped = frozenset({"pedestrian"})
    restricted: set[str] = set()
    for edge in normal_edges:
        for lane in edge.iter("lane"):
            if (lane.get("type") == "sidewalk" and lane.get("allow") is None
                    and lane.get("disallow") is None):
                _set_permissions(lane, ped, all_classes)
                restricted.add(lane.get("id", ""))
    sidewalks = len(restricted)
    if not restricted:
        return 0, 0
    # A junction-internal lane is open to what both ends of its connection allow (netconvert's own
    # rule); recompute it for connections touching a restricted lane. Internal lanes may chain
    # (via -> via), hence the loop until nothing changes.
    conns = [c for c in net.iter("connection") if c.get("via")]
    internal = 0
    changed = True
    while changed:
        changed = False
        for c in conns:
            from_id = f"{c.get('from')}_{c.get('fromLane')}"
            to_id = f"{c.get('to')}_{c.get('toLane')}"
            via_id = c.get("via", "")
            if via_id in restricted or (from_id not in restricted and to_id not in restricted):
                continue
            via, src, dst = lanes.get(via_id), lanes.get(from_id), lanes.get(to_id)
            if via is None or src is None or dst is None:
                continue
            allowed = (_permission_set(src, all_classes) & _permission_set(dst, all_classes)
                       & _permission_set(via, all_classes))
            if allowed != _permission_set(via, all_classes):
                _set_permissions(via, allowed, all_classes)
                internal += 1
            restricted.add(via_id)
            changed = True
    return sidewalks, internal


def _apply_lane_change_permissions(normal_edges: list[ET.Element], roads: dict[str, OdrRoad],
                                   junction_xy: dict[str, tuple[float, float]]) -> int:
    # Group edges by (road, side) to find the s range each one covers.
    groups: dict[tuple[str, int], list[ET.Element]] = defaultdict(list)
    edge_road: dict[str, tuple[str, int]] = {}
    for edge in normal_edges:
        ids = [_parse_orig_id(lane) for lane in edge.findall("lane")]
        ids_ok = [i for i in ids if i is not None]
        if not ids_ok:
            continue
        road, lid = ids_ok[0]
        side = -1 if lid < 0 else 1
        if any(r != road or (li < 0) != (side < 0) for r, li in ids_ok):
            log.debug("edge %s mixes OpenDRIVE roads or sides: lane changes left as they are",
                      edge.get("id"))
            continue
        groups[(road, side)].append(edge)
        edge_road[edge.get("id", "")] = (road, side)

    ranges: dict[str, tuple[float, float]] = {}
    for (road, side), edges in groups.items():
        odr = roads.get(road)
        ranges.update(_edge_s_ranges(edges, junction_xy, side, odr.length if odr else 0.0))

    forbidden = 0
    for edge in normal_edges:
        eid = edge.get("id", "")
        if eid not in edge_road:
            continue
        road_id, side = edge_road[eid]
        odr = roads.get(road_id)
        if odr is None:
            log.debug("edge %s: OpenDRIVE road %s not found", eid, road_id)
            continue
        s0, s1 = ranges[eid]
        lane_elems = sorted(edge.findall("lane"), key=lambda ln: int(ln.get("index", "0")))
        for outer, inner in itertools.pairwise(lane_elems):
            oid, iid = _parse_orig_id(outer), _parse_orig_id(inner)
            if oid is None or iid is None or abs(oid[1]) <= abs(iid[1]):
                log.debug("edge %s: lanes %s/%s not in OpenDRIVE order", eid, outer.get("id"),
                          inner.get("id"))
                continue
            # The border between the two is made of the outer borders of the inner lane and of
            # any lane netconvert dropped between them; every one of them must allow the change.
            between = [side * k for k in range(abs(iid[1]), abs(oid[1]))]
            inward = all(border_allowed(odr, lid, s0, s1, outward=False) for lid in between)
            outward = all(border_allowed(odr, lid, s0, s1, outward=True) for lid in between)
            if not inward:
                outer.set("changeLeft", CHANGE_FORBIDDEN)
                forbidden += 1
            if not outward:
                inner.set("changeRight", CHANGE_FORBIDDEN)
                forbidden += 1
    return forbidden
