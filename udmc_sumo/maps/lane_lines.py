"""Lane lines along the reference path, per horizon step, with the virtual fields (paper Sec.
IV-A-3 and IV-A-6).

``lane_lines``: the real lane lines at every horizon step relative to the reference point
(offsets from the lane's own geometry and width), plus the virtual potential field (VPF): two
non-crossable lines around the path inside junctions, and non-crossable lane boundaries before
a turn. Offsets are lateral [m], positive to the left of the path's driving direction.
"""

from __future__ import annotations

import enum
import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from udmc_sumo.angles import wrap_angle
from udmc_sumo.checks import check_choice, check_positive, check_range
from udmc_sumo.maps.lane import ALL_CLASSES, Lane, Marking
from udmc_sumo.maps.network import RoadNetwork
from udmc_sumo.maps.reference_path import ReferencePath


class LineKind(enum.IntEnum):
    NONE = 0
    CROSSABLE = 1
    """Broken line to a same-direction lane the vehicle class may change to (CR field)."""
    NON_CROSSABLE = 2
    """Solid line, road edge, opposing boundary or virtual line (NR field)."""


@dataclass(frozen=True)
class LaneLineConfig:
    """Virtual fields of ``lane_lines`` (paper Sec. IV-A-6)."""

    r_offset: float = 0.25
    """VPF relaxation [m]: in junctions the virtual lines sit at +-(w/2 + r_offset)."""
    turn_lookahead: float = 30.0
    """A turn whose junction begins within this distance ahead locks the lane [m]."""
    turn_angle: float = math.radians(30.0)
    """Heading change across a junction that counts as a turn [rad], where SUMO's connection
    direction is not available."""
    vclass: str = "passenger"
    """Vehicle class whose lane-change permissions make a line crossable."""
    pass_room: float = 30.0
    """A broken line is crossable only if it stays crossable this far ahead, up to the next
    junction, and no turn's lock (``turn_lookahead``) begins in it, unless the path itself
    changes lanes there [m]: a pass needs room to come back.
    With 100 cars on sig_inter the ego passed a slow car into the right lane 16 m before the
    line between the lanes turned solid; beyond it F_NR threw the ego back across at full lock
    into the oncoming lane (seeds 1 and 3). Three seconds at 30 km/h is 25 m."""
    max_tilt: float = math.radians(15.0)
    """A lane whose centreline runs more than this off the path's heading at the path's point
    is not where the path goes: some converted maps have a lane that overshoots the lane it
    connects to (Town03's road 66 runs 13 m past roads 53/54, the path cuts across). Lines
    measured off that strip would sit up to a metre inside the path's way, so the VPF around
    the path replaces them, as in a junction [rad]. A lane change tilts the path by 12 deg at
    most on the shipped maps (Town03 sig_inter's, 3.5 m over 23 m)."""

    def __post_init__(self) -> None:
        check_positive(self, ("turn_angle", "max_tilt"),
                       ("r_offset", "turn_lookahead", "pass_room"))
        check_range(self, "turn_angle", high=math.pi)
        # Beyond 90 deg a lane runs against the path: never where the path goes.
        check_range(self, "max_tilt", high=math.pi / 2)
        check_choice(self, "vclass", sorted(ALL_CLASSES))


@dataclass(frozen=True)
class LaneLines:
    """Lane lines at ``n`` path positions, in each reference point's frame."""

    offset: np.ndarray
    """(n, slots) lateral offsets of the lines from the reference point [m], left positive,
    left to right; unused slots 0."""
    kind: np.ndarray
    """(n, slots) ``LineKind`` values (0 none, 1 crossable, 2 non-crossable)."""
    lane_width: np.ndarray
    """(n,) width of the lane under the path [m]."""
    own_left: np.ndarray
    """(n,) offset of that lane's left edge [m] (real edge, also in junctions)."""
    own_right: np.ndarray
    """(n,) offset of its right edge [m]."""
    virtual: np.ndarray
    """(n,) the VPF lines replace the real ones: the path is on a junction lane, or on a lane
    that runs elsewhere (``LaneLineConfig.max_tilt``)."""
    turn: np.ndarray
    """(n,) +1 / -1 when the lane is locked for a left / right turn ahead, else 0."""


def _line_kind(lane: Lane, side: str, vclass: str) -> int:
    marking = lane.left if side == "left" else lane.right
    if marking is Marking.NONE:
        return int(LineKind.NONE)
    ok = lane.can_change_left(vclass) if side == "left" else lane.can_change_right(vclass)
    return int(LineKind.CROSSABLE if ok else LineKind.NON_CROSSABLE)


def _edges_in_path_frame(lanes: Sequence[Lane], points: np.ndarray, path_headings: np.ndarray
                         ) -> list[tuple[float, float, float]]:
    """For each ``lanes[i]`` and point ``points[i]``: the (left, right) edge offsets of the lane
    from the point along the path's normal [m], and the lane's heading there minus the path's
    ``path_headings[i]`` [rad]. Each lane projects all its points at once."""
    ls, r = np.zeros(len(lanes)), np.zeros(len(lanes))
    lane_heading = np.zeros(len(lanes))
    groups: dict[int, list[int]] = {}
    for i, lane in enumerate(lanes):
        groups.setdefault(id(lane), []).append(i)
    for idx in groups.values():
        lane = lanes[idx[0]]
        ls[idx], r[idx] = lane.local_coordinates_many(points[idx])
        lane_heading[idx] = lane.heading_at(np.clip(ls[idx], 0.0, lane.length))
    out = []
    for i, lane in enumerate(lanes):
        tilt = wrap_angle(float(lane_heading[i]) - float(path_headings[i]))
        # The edges run along the lane: measured along the path's normal they are 1/cos(tilt)
        # farther (a lane change tilts the path by a few degrees at most; guard anyway).
        c = max(math.cos(tilt), 0.5)
        half, ri = 0.5 * lane.width, float(r[i])
        out.append(((half - ri) / c, (-half - ri) / c, tilt))
    return out


def lane_lines(path: ReferencePath, network: RoadNetwork, s_values: Sequence[float] | np.ndarray,
               slots: int = 4, config: LaneLineConfig | None = None) -> LaneLines:
    """Lane lines at each path position in ``s_values`` (paper Sec. IV-A-3/6).

    On a normal lane: the lane's own two lines, then outwards the lines of the same-direction
    neighbour lanes (as far as the markings say there is a neighbour: broken or solid), each from
    that lane's real geometry and width at the point; the ``slots`` lines nearest the path are
    kept, sorted left to right. Kinds: broken and changeable for ``vclass`` -> crossable, else
    non-crossable (solid, road edge, opposing boundary). Before a turn (the path's next junction
    begins within ``turn_lookahead`` and turns left or right there, see
    ``ReferencePath.turn_ahead``; no lane change left before it) both lines of the lane become
    non-crossable: the car keeps its turning lane (the paper locks only the side towards the
    adjacent lane; locking both also covers the middle one of several turning lanes). On a
    junction lane, or a lane that runs elsewhere than the path (``LaneLineConfig.max_tilt``):
    the VPF, two non-crossable lines at +-(w/2 + r_offset) around the path.
    """
    cfg = config or LaneLineConfig()
    if slots < 2:
        raise ValueError(f"lane_lines needs slots >= 2, got {slots}")
    s_arr = np.atleast_1d(np.asarray(s_values, dtype=float))
    n = len(s_arr)
    offset = np.zeros((n, slots))
    kind = np.zeros((n, slots), dtype=np.int64)
    width = np.zeros(n)
    own_l = np.zeros(n)
    own_r = np.zeros(n)
    virtual = np.zeros(n, dtype=bool)
    turn = np.zeros(n, dtype=np.int64)
    nr = int(LineKind.NON_CROSSABLE)
    points, headings = path.position(s_arr), path.heading_at(s_arr)
    lanes = [path.road_lane_at(float(s)) for s in s_arr]
    own = _edges_in_path_frame(lanes, points, headings)
    lines: list[list[tuple[float, int]]] = []
    outer: list[tuple[int, Lane, str]] = []  # (point, neighbour lane, side) of real lines
    for i, s in enumerate(s_arr):
        lane, (left, right, tilt) = lanes[i], own[i]
        width[i], own_l[i], own_r[i] = lane.width, left, right
        if lane.is_internal or abs(tilt) > cfg.max_tilt:
            virtual[i] = True
            rg = 0.5 * lane.width + cfg.r_offset
            lines.append([(rg, nr), (-rg, nr)])
            continue
        lk, rk = _line_kind(lane, "left", cfg.vclass), _line_kind(lane, "right", cfg.vclass)
        turn[i] = path.turn_ahead(float(s), cfg.turn_lookahead, cfg.turn_angle, network)
        if turn[i]:
            lk = rk = nr
        elif int(LineKind.CROSSABLE) in (lk, rk) and cfg.pass_room > 0.0:
            if path.turn_ahead(float(s), cfg.turn_lookahead + cfg.pass_room, cfg.turn_angle,
                               network):
                # The turn's lock lies within pass_room: a pass begun here would end beside
                # the turning lane (Town10HD: the ego passed a queue starting up at green
                # 42 m before its right turn and reached the junction in the next lane).
                lk, rk = nr, nr
            else:
                lk, rk = _no_room_to_pass(path, float(s), lk, rk, cfg)
        lines.append([(left, lk), (right, rk)])
        outer += [(i, nb, side) for nb, side in _neighbours(network, lane)]
    edges = _edges_in_path_frame([nb for _, nb, _ in outer], points[[i for i, _, _ in outer]],
                                 headings[[i for i, _, _ in outer]])
    for (i, nb, side), (nl, nrr, _) in zip(outer, edges, strict=True):
        lines[i].append((nl if side == "left" else nrr, _line_kind(nb, side, cfg.vclass)))
    for i, point_lines in enumerate(lines):
        _fill_slots(offset[i], kind[i], point_lines)
    return LaneLines(offset, kind, width, own_l, own_r, virtual, turn)


PASS_SAMPLE = 5.0
"""Spacing of the points ahead at which ``pass_room`` is checked [m]."""


def _no_room_to_pass(path: ReferencePath, s: float, lk: int, rk: int, cfg: LaneLineConfig
                     ) -> tuple[int, int]:
    """``(lk, rk)`` with a crossable line made non-crossable where, within ``pass_room``
    ahead and before the next junction, the line on that side of the path's lane is not
    crossable; as they are where the path itself changes lanes within that stretch."""
    end = s + cfg.pass_room
    if path.changes_lanes_in(s, end):
        return lk, rk
    cr, nr = int(LineKind.CROSSABLE), int(LineKind.NON_CROSSABLE)
    for s_ahead in np.arange(s + PASS_SAMPLE, min(end, path.end_s) + 1e-9, PASS_SAMPLE):
        sa = float(s_ahead)
        lane = path.lane_at(sa)  # once: in_junction and road_lane_at would look it up again
        if lane.is_internal:
            if any(a <= sa <= b for a, b, _ in path.junction_spans):
                break  # the road ends: beyond the junction is another road's marking
            lane = path.road_lane_at(sa)  # a short link between two roads
        if lk == cr and _line_kind(lane, "left", cfg.vclass) == nr:
            lk = nr
        if rk == cr and _line_kind(lane, "right", cfg.vclass) == nr:
            rk = nr
    return lk, rk


def _fill_slots(offset: np.ndarray, kind: np.ndarray, lines: list[tuple[float, int]]) -> None:
    """Write the ``len(offset)`` lines nearest the reference point, left to right, into one
    row of slots."""
    if len(lines) > len(offset):
        lines = sorted(lines, key=lambda t: abs(t[0]))[:len(offset)]
    for j, (off, k) in enumerate(sorted(lines, key=lambda t: -t[0])):
        offset[j], kind[j] = off, k


def _neighbours(network: RoadNetwork, lane: Lane) -> list[tuple[Lane, str]]:
    """The same-direction neighbour lanes whose outer lines count, walking out on both sides,
    each with its side (``left``/``right``), nearest first on each side."""
    out = []
    for side, step in (("left", network.left_of), ("right", network.right_of)):
        cur = lane
        for _ in range(16):  # no road has more lanes; guards against a malformed network
            marking = cur.left if side == "left" else cur.right
            if marking not in (Marking.BROKEN, Marking.SOLID):
                break  # a road edge or the opposing boundary: nothing beyond belongs to us
            nb = step(cur)
            if nb is None or not nb.is_vehicle_lane:
                break
            out.append((nb, side))
            cur = nb
    return out


def lines_around(network: RoadNetwork, lane: Lane, points: np.ndarray, headings: np.ndarray,
                 slots: int, vclass: str = "passenger") -> tuple[np.ndarray, np.ndarray]:
    """(offset, kind), each (n, slots), of the lines of ``lane`` and its same-direction
    neighbours in the frames of reference points ``points`` (n, 2) with ``headings`` (n,), as
    ``lane_lines`` gives them on a normal lane, without the lock before a turn: for a reference
    held on a lane the path is leaving (``control.rules.lane_change_gap``)."""
    n = len(points)
    offset, kind = np.zeros((n, slots)), np.zeros((n, slots), dtype=np.int64)
    neighbours = _neighbours(network, lane)
    own = _edges_in_path_frame([lane] * n, points, headings)
    outer = [_edges_in_path_frame([nb] * n, points, headings) for nb, _ in neighbours]
    for i in range(n):
        left, right, _ = own[i]
        lines = [(left, _line_kind(lane, "left", vclass)),
                 (right, _line_kind(lane, "right", vclass))]
        for (nb, side), edges in zip(neighbours, outer, strict=True):
            nl, nrr, _ = edges[i]
            lines.append((nl if side == "left" else nrr, _line_kind(nb, side, vclass)))
        _fill_slots(offset[i], kind[i], lines)
    return offset, kind
