"""OpenDRIVE road marks, and whether they let a vehicle cross a lane border.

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
"""

from __future__ import annotations

import logging
import xml.etree.ElementTree as ET
from collections import defaultdict
from dataclasses import dataclass

log = logging.getLogger(__name__)

_CROSSABLE_WORDS = {"broken": True, "solid": False}
_CROSSABLE_TYPES = {
    "none": True, "broken": True, "broken broken": True, "botts dots": True,
    "solid": False, "solid solid": False, "curb": False, "grass": False, "edge": False,
}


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
        length = xml_float(road.get("length"), 0.0)
        sections = road.findall("lanes/laneSection")
        starts = [xml_float(sec.get("s"), 0.0) for sec in sections]
        marks: dict[int, list[MarkSpan]] = defaultdict(list)
        for k, sec in enumerate(sections):
            sec_s0 = starts[k]
            sec_s1 = starts[k + 1] if k + 1 < len(sections) else max(length, sec_s0)
            for lane in sec.iter("lane"):
                try:
                    lid = int(lane.get("id", ""))
                except ValueError:
                    continue
                rms = sorted(((sec_s0 + xml_float(m.get("sOffset"), 0.0), i, m)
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


def xml_float(text: str | None, default: float) -> float:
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
