"""OpenDRIVE (.xodr) -> SUMO network (.net.xml), converted once and cached by content.

``convert`` runs ``netconvert`` with a fixed set of options and corrects four things for us:

* **One-sided road links repaired** (before netconvert): where road A names road B as its
  neighbour but B's end names a junction that never leads into B, B is pointed back at A
  (``repair_road_links``; CARLA's Town03 cuts off its roundabout's southern exit otherwise).
* **Lane-change permissions from road marks.** netconvert ignores OpenDRIVE ``roadMark`` elements,
  so every lane border would be crossable in SUMO. We read the marks ourselves and write SUMO's
  ``changeLeft`` / ``changeRight`` lane attributes, so that SUMO's own traffic honours solid lines
  too (``network.RoadNetwork`` reads them back to classify lane markings).
* **Sidewalks for pedestrians only.** With ``--opendrive.import-all-lanes`` netconvert imports
  ``sidewalk`` lanes without any permission, i.e. open to every vehicle class; SUMO cars would then
  use sidewalks as extra lanes. We restrict them (and the junction-internal lanes that only
  continue them) to pedestrians.
* **Overshooting lane ends trimmed.** netconvert sometimes runs a lane's last segment on past
  the start of the lane it connects to and joins the two by a junction lane that goes back
  (Town03's road 66 ends where road 53 begins, but every lane of SUMO's ``-66`` runs 13 m on, to
  x = 104, and ``:66.53_0_*`` comes back). A car following the road then crosses a sliver that
  is on no lane and in no junction. Where a lane's only link goes back like that, the lane is cut
  at the vertex before the overshoot and ends 0.1 m before the next lane's start, joined by a
  straight 0.1 m link (``trim_overshoots``).

Road-mark semantics used here (OpenDRIVE 1.4-1.8):

* A lane's ``roadMark`` describes its *outer* border (away from the reference line); the border
  between lanes -1 and -2 is lane -1's mark, between 1 and 2 lane 1's mark. The centre lane's mark
  separates the two driving directions and never becomes a SUMO lane-change permission (SUMO lanes
  of opposite directions belong to different edges).
* Combined types (``"solid broken"``, ``"broken solid"``) name their lines from the +t side to
  the -t side, i.e. left to right when looking along the reference line (increasing s). The
  standard leaves the order open; this reading is the one consistent with CARLA's maps, whose
  explicit ``laneChange`` attributes on such marks (Town03: centre ``"broken solid"`` with
  ``laneChange="decrease"``, left lane ``"solid broken"`` with ``"increase"``) allow crossing
  exactly from the side of the broken line. A vehicle may cross a double line from the side
  whose line (the one nearer to it) is crossable.
* The optional ``laneChange`` attribute (``increase`` / ``decrease`` / ``both`` / ``none``, lane
  ids ascending from right to left; default ``both``) restricts further: a crossing is allowed
  only if both the line type and ``laneChange`` allow it.
* Crossable line types: ``broken``, ``broken broken``, ``botts dots``, ``none`` (no paint, nothing
  forbids changing) and unknown/``custom`` types (we do not invent restrictions). Not crossable:
  ``solid``, ``solid solid``, ``curb``, ``grass``, ``edge``.
* A SUMO edge holds one side of one lane section (or part of one); where several marks govern a
  lane within the edge's s-range, the permission that holds over most of its length wins (CARLA
  roads often end with a few metres of a different mark before a junction; forbidding changes
  along the whole edge for those would make SUMO's traffic miss its turns).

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

import hashlib
import itertools
import logging
import math
import os
import re
import subprocess
import tempfile
import xml.etree.ElementTree as ET
from collections import defaultdict
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from functools import cache
from pathlib import Path

from udmc_sumo.sumo_install import sumo_binary, sumo_home

log = logging.getLogger(__name__)

NETCONVERT_OPTIONS: tuple[str, ...] = (
    "--opendrive.import-all-lanes", "true",
    "--crossings.guess", "true",
    "--tls.guess", "true",
    "--output.original-names", "true",
    "--offset.disable-normalization", "true",
)
"""Options passed to netconvert besides the input and output files."""

POSTPROCESS_VERSION = 3
"""Bump whenever the pre- or post-processing changes what it writes: it is part of the cache
key."""

CHANGE_FORBIDDEN = "ignoring"
"""``changeLeft``/``changeRight`` value that forbids a lane change for every vehicle class."""

_CROSSABLE_WORDS = {"broken": True, "solid": False}
_CROSSABLE_TYPES = {
    "none": True, "broken": True, "broken broken": True, "botts dots": True,
    "solid": False, "solid solid": False, "curb": False, "grass": False, "edge": False,
}


class NetconvertError(RuntimeError):
    """netconvert failed; the message names the input file and netconvert's first error."""


# ------------------------------------------------------------------------------------------
# Cache and subprocess
# ------------------------------------------------------------------------------------------
def default_cache_dir() -> Path:
    """``$UDMC_SUMO_CACHE/networks`` if that variable is set, else ``~/.cache/udmc-sumo/networks``.

    ``UDMC_SUMO_CACHE`` names the project's cache root (its default being ``~/.cache/udmc-sumo``),
    so both give the same directory when the variable is unset.
    """
    root = os.environ.get("UDMC_SUMO_CACHE")
    base = Path(root).expanduser() if root else Path.home() / ".cache" / "udmc-sumo"
    return base / "networks"


@cache
def netconvert_version() -> str:
    """First line of ``netconvert --version`` (part of the cache key)."""
    proc = subprocess.run([str(sumo_binary("netconvert")), "--version"], capture_output=True,
                          text=True, check=False, env=_sumo_env())
    first = (proc.stdout or proc.stderr).strip().splitlines()
    return first[0] if first else "unknown"


def _sumo_env() -> dict[str, str]:
    # Without SUMO_HOME netconvert warns and falls back to built-in type maps; be explicit.
    env = dict(os.environ)
    env["SUMO_HOME"] = str(sumo_home())
    return env


def cache_key(content: bytes) -> str:
    """Hash of everything that determines the converted network."""
    h = hashlib.sha256()
    for part in (content, netconvert_version().encode(), "\0".join(NETCONVERT_OPTIONS).encode(),
                 str(POSTPROCESS_VERSION).encode()):
        h.update(len(part).to_bytes(8, "little"))
        h.update(part)
    return h.hexdigest()[:20]


def convert(xodr: Path, cache_dir: Path | None = None) -> Path:
    """Convert ``xodr`` to a post-processed ``.net.xml`` in ``cache_dir``; return its path.

    The file name carries a hash of the input's content, the netconvert version, the options and
    the post-processing version, so an unchanged input is converted once and a changed one again.
    The result appears atomically (written to a temporary file in the same directory, then
    renamed), so concurrent callers never read a partial file; two processes racing on the same
    input both convert and the last rename wins, with identical content.
    """
    xodr = Path(xodr)
    if not xodr.is_file():
        raise FileNotFoundError(f"OpenDRIVE file not found: {xodr}")
    content = xodr.read_bytes()
    cache_dir = default_cache_dir() if cache_dir is None else Path(cache_dir)
    out = cache_dir / f"{xodr.stem}-{cache_key(content)}.net.xml"
    if out.is_file():
        log.debug("network cache hit: %s", out)
        return out
    try:
        odr = ET.fromstring(content)
    except ET.ParseError as exc:
        raise NetconvertError(f"{xodr} is not an OpenDRIVE (XML) file: {exc}") from exc
    repairs = repair_road_links(odr)
    cache_dir.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory(prefix=".convert-", dir=cache_dir) as tmp_name:
        tmp = Path(tmp_name)
        # Convert the very bytes we hashed (or their repaired form), so a file edited meanwhile
        # cannot end up under this key.
        src = tmp / xodr.name
        if repairs:
            ET.ElementTree(odr).write(src, encoding="UTF-8", xml_declaration=True)
        else:
            src.write_bytes(content)
        raw = tmp / "raw.net.xml"
        _run_netconvert(src, raw, shown_name=str(xodr))
        final = tmp / "final.net.xml"
        stats = postprocess(raw, odr, final,
                            header_paths={str(src): str(xodr), str(raw): str(out)})
        os.replace(final, out)
    if repairs:
        log.info("%s: repaired %d one-sided road link(s): %s", xodr.name, len(repairs),
                 "; ".join(repairs))
    log.info("converted %s -> %s (%s)", xodr, out, stats)
    return out


def _run_netconvert(src: Path, dst: Path, shown_name: str) -> None:
    cmd = [str(sumo_binary("netconvert")), "--opendrive-files", str(src), *NETCONVERT_OPTIONS,
           "--output-file", str(dst)]
    log.debug("running %s", " ".join(cmd))
    try:
        proc = subprocess.run(cmd, capture_output=True, text=True, check=False, env=_sumo_env())
    except OSError as exc:
        raise NetconvertError(f"netconvert could not run on {shown_name}: {exc}") from exc
    lines = [ln.strip() for ln in (proc.stderr + "\n" + proc.stdout).splitlines() if ln.strip()]
    warnings = [ln for ln in lines if ln.startswith("Warning")]
    for ln in warnings:
        log.debug("netconvert: %s", ln)
    if warnings:
        log.info("netconvert: %d warning line(s) for %s (debug log has them)", len(warnings),
                 shown_name)
    if proc.returncode != 0 or not dst.is_file():
        errors = [ln for ln in lines if ln.startswith(("Error", "Quitting"))]
        first = (errors or [ln for ln in lines if not ln.startswith("Warning")] or lines
                 or [f"exit code {proc.returncode}"])[0]
        raise NetconvertError(f"netconvert failed on {shown_name}: {first}")


# ------------------------------------------------------------------------------------------
# OpenDRIVE pre-processing
# ------------------------------------------------------------------------------------------
def repair_road_links(root: ET.Element) -> list[str]:
    """Make one-sided road-to-road links mutual, in place; return what was changed.

    OpenDRIVE links a road to a road from both sides. When road A names road B as its successor
    (or predecessor) but B's link on that end names a junction that never leads into B, or
    nothing, netconvert wires B's end to that junction and A becomes a dead end. CARLA's Town03
    has exactly this: road 13 (15 um long) leads to road 14, whose predecessor is junction 678,
    so the roundabout exit towards the south is cut off (edge -14 gets no incoming edge). We point
    B's end back at A (and add the matching lane links B lacks); links that name another road are
    left alone.
    """
    roads = {r.get("id", ""): r for r in root.iter("road")}
    into_junction: dict[str, set[tuple[str, str]]] = defaultdict(set)
    """junction id -> {(road id, 'start'|'end')} reached through that junction."""
    for road in roads.values():
        jid = road.get("junction", "-1")
        if jid == "-1":
            continue
        for tag in ("predecessor", "successor"):
            link = road.find(f"link/{tag}")
            if link is not None and link.get("elementType") == "road":
                into_junction[jid].add((link.get("elementId", ""),
                                        link.get("contactPoint", "start")))
    for junction in root.iter("junction"):
        for conn in junction.findall("connection"):
            into_junction[junction.get("id", "")].add((conn.get("incomingRoad", ""), "*"))

    changes: list[str] = []
    for a_id, a in roads.items():
        for tag in ("predecessor", "successor"):
            link = a.find(f"link/{tag}")
            if link is None or link.get("elementType") != "road":
                continue
            b = roads.get(link.get("elementId", ""))
            contact = link.get("contactPoint", "")
            if b is None or contact not in ("start", "end"):
                continue
            a_end = "end" if tag == "successor" else "start"
            b_tag = "predecessor" if contact == "start" else "successor"
            b_link = b.find(f"link/{b_tag}")
            if b_link is not None and b_link.get("elementType") == "road":
                continue  # mutual, or pointing at yet another road: not ours to judge
            if b_link is not None and b_link.get("elementType") == "junction":
                jid = b_link.get("elementId", "")
                served = into_junction.get(jid, set())
                if (b.get("id"), contact) in served or (b.get("id"), "*") in served:
                    continue  # the junction does lead into B there: a genuine fork
            if b_link is None:
                link_parent = b.find("link")
                if link_parent is None:
                    link_parent = ET.SubElement(b, "link")
                b_link = ET.SubElement(link_parent, b_tag)
            old = (f"{b_link.get('elementType')} {b_link.get('elementId')}"
                   if b_link.get("elementType") else "nothing")
            b_link.attrib.clear()
            b_link.set("elementType", "road")
            b_link.set("elementId", a_id)
            b_link.set("contactPoint", a_end)
            _mirror_lane_links(a, tag, b, b_tag, a_end, contact)
            changes.append(f"road {b.get('id')} {b_tag} {old} -> road {a_id}")
    return changes


def _mirror_lane_links(a: ET.Element, a_tag: str, b: ET.Element, b_tag: str, a_end: str,
                       b_end: str) -> None:
    """Give B's lanes at ``b_end`` the links back to A's lanes that A's lanes declare."""
    a_secs, b_secs = a.findall("lanes/laneSection"), b.findall("lanes/laneSection")
    if not a_secs or not b_secs:
        return
    a_sec = a_secs[-1] if a_end == "end" else a_secs[0]
    b_sec = b_secs[0] if b_end == "start" else b_secs[-1]
    b_lanes = {ln.get("id"): ln for ln in b_sec.iter("lane")}
    for lane in a_sec.iter("lane"):
        target = lane.find(f"link/{a_tag}")
        if target is None or target.get("id") not in b_lanes:
            continue
        b_lane = b_lanes[target.get("id")]
        link = b_lane.find("link")
        if link is None:
            # <link> comes right after the lane's attributes in the schema's element order.
            link = ET.Element("link")
            b_lane.insert(0, link)
        if link.find(b_tag) is None:
            ET.SubElement(link, b_tag).set("id", lane.get("id", ""))


# ------------------------------------------------------------------------------------------
# OpenDRIVE road marks
# ------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class MarkSpan:
    """One road mark of one lane over ``[s0, s1)`` (road s coordinates)."""

    s0: float
    s1: float
    type: str
    lane_change: str  # increase | decrease | both | none


@dataclass(frozen=True)
class OdrRoad:
    id: str
    length: float
    marks: dict[int, tuple[MarkSpan, ...]]
    """lane id -> its road marks along the whole road, in s order."""


def read_road_marks(root: ET.Element) -> dict[str, OdrRoad]:
    """Road marks of every lane of every road of an OpenDRIVE document."""
    roads: dict[str, OdrRoad] = {}
    for road in root.iter("road"):
        rid = road.get("id", "")
        length = _float(road.get("length"), 0.0)
        sections = road.findall("lanes/laneSection")
        starts = [_float(sec.get("s"), 0.0) for sec in sections]
        marks: dict[int, list[MarkSpan]] = defaultdict(list)
        for k, sec in enumerate(sections):
            sec_s0 = starts[k]
            sec_s1 = starts[k + 1] if k + 1 < len(sections) else max(length, sec_s0)
            for lane in sec.iter("lane"):
                try:
                    lid = int(lane.get("id", ""))
                except ValueError:
                    continue
                rms = sorted(((sec_s0 + _float(m.get("sOffset"), 0.0), i, m)
                              for i, m in enumerate(lane.findall("roadMark"))),
                             key=lambda t: (t[0], t[1]))
                for j, (s0, _, m) in enumerate(rms):
                    s1 = rms[j + 1][0] if j + 1 < len(rms) else sec_s1
                    s0c, s1c = max(s0, sec_s0), min(s1, sec_s1)
                    if s1c > s0c:
                        marks[lid].append(MarkSpan(
                            s0c, s1c, " ".join((m.get("type") or "none").lower().split()),
                            (m.get("laneChange") or "both").lower()))
        roads[rid] = OdrRoad(rid, length, {k: tuple(v) for k, v in marks.items()})
    return roads


def _float(text: str | None, default: float) -> float:
    try:
        return float(text) if text is not None else default
    except ValueError:
        return default


def _line_crossable(mark_type: str) -> tuple[bool, bool]:
    """Crossability of a mark from its +t side and from its -t side."""
    words = mark_type.split()
    if len(words) == 2 and all(w in _CROSSABLE_WORDS for w in words):
        return _CROSSABLE_WORDS[words[0]], _CROSSABLE_WORDS[words[1]]
    known = _CROSSABLE_TYPES.get(mark_type)
    if known is None:
        log.debug("road mark type %r not known: treated as crossable", mark_type)
        known = True
    return known, known


def crossing_allowed(mark: MarkSpan, side: int, outward: bool) -> bool:
    """May a vehicle cross ``mark`` (the outer border of a lane on ``side``)?

    ``side`` is the sign of the lane ids (-1 right, +1 left of the reference line); ``outward``
    is the direction of the change: away from the reference line (from the lane owning the mark
    to its outer neighbour) or towards it.
    """
    from_plus_t, from_minus_t = _line_crossable(mark.type)
    # On the right side the inner lane lies on the mark's +t side, on the left side on its -t side.
    inner_ok, outer_ok = (from_plus_t, from_minus_t) if side < 0 else (from_minus_t, from_plus_t)
    type_ok = inner_ok if outward else outer_ok
    # Outward means decreasing lane ids on the right, increasing ones on the left.
    direction = ("decrease" if side < 0 else "increase") if outward else (
        "increase" if side < 0 else "decrease")
    return type_ok and mark.lane_change in ("both", direction)


def border_allowed(road: OdrRoad, lane_id: int, s0: float, s1: float, outward: bool) -> bool:
    """Majority (by length over ``[s0, s1]``) permission of crossing lane ``lane_id``'s mark."""
    spans = road.marks.get(lane_id, ())
    allowed_len = forbidden_len = 0.0
    for m in spans:
        overlap = min(m.s1, s1) - max(m.s0, s0)
        if overlap <= 0:
            continue
        if crossing_allowed(m, -1 if lane_id < 0 else 1, outward):
            allowed_len += overlap
        else:
            forbidden_len += overlap
    if allowed_len == forbidden_len == 0.0 and spans and s1 - s0 <= 1e-9:
        # A degenerate range: use whatever mark sits there.
        mid = 0.5 * (s0 + s1)
        near = min(spans, key=lambda m: abs(0.5 * (m.s0 + m.s1) - mid))
        return crossing_allowed(near, -1 if lane_id < 0 else 1, outward)
    # No mark at all: nothing forbids the change.
    return forbidden_len <= allowed_len


# ------------------------------------------------------------------------------------------
# Post-processing of the .net.xml
# ------------------------------------------------------------------------------------------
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
    junction_xy = {j.get("id", ""): (_float(j.get("x"), 0.0), _float(j.get("y"), 0.0))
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
