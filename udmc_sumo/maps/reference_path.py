"""The global path as a smooth curve with the lane frame of a ``Lane`` (paper Sec. III-A-2).

``ReferencePath``: a C2 cubic spline x(s), y(s) through a ``LaneGraph`` path's waypoints over
arc length, with heading and curvature from its derivatives, the lane-frame verbs of a lane
(``position(s, r)``, ``local_coordinates(xy) -> (s, r)``, ``heading_at(s)``, ``width_at(s)``),
the network lane it runs on at every s, its junctions and lane changes, and the turn it takes
at the next junction.

Frames: map frame (x east, y north, metres), headings in radians CCW from +x wrapped to
(-pi, pi], lateral offsets positive to the left of the driving direction. ``s`` on a
``ReferencePath`` is its own arc length (0 at the start, ``length`` at the goal), not a SUMO lane
position.
"""

from __future__ import annotations

import logging
import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from scipy.interpolate import CubicSpline, make_smoothing_spline

from udmc_sumo.angles import wrap_angle
from udmc_sumo.checks import check_positive
from udmc_sumo.maps.lane import Lane
from udmc_sumo.maps.lane_graph import LaneGraph, Waypoint
from udmc_sumo.maps.network import RoadNetwork
from udmc_sumo.maps.routing import Route

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class PathConfig:
    """Sampling of a ``ReferencePath``."""

    smoothing: float = 4.0
    """Smoothing of the waypoints [m^3], the lambda of scipy's ``make_smoothing_spline`` over the
    waypoints' chord length (0: interpolate them exactly, as the paper does). netconvert draws
    junction lanes with a few chords meeting at 20-35 deg; an interpolating spline through 2 m
    waypoints on them bends sharply at every corner (curvature spikes of 0.35 1/m on a 14 m
    radius turn), which would slow the car and jerk the reference heading. 4 spreads each
    corner over a few metres: on the built-in maps curvature stays within 0.14 1/m and the path
    within 0.23 m of junction lanes, 0.1 m of normal ones."""
    sample_step: float = 0.25
    """Spacing of the dense samples used for projection [m]."""
    min_knot_gap: float = 0.5
    """Waypoints closer than this to the previous kept one are dropped [m]: two knots almost on
    top of each other make the spline swing."""
    min_junction_length: float = 2.0
    """Runs of junction lanes shorter than this [m] are links, not junctions: netconvert puts a
    junction lane of a few centimetres at every lane-section boundary and between roads joined
    end to end (0.1-1.5 m on the built-in maps and Town03), where the road's lines go on."""
    window: float = 10.0
    """With a hint, ``local_coordinates`` searches s in [hint - window, hint + window] [m]: one
    control step moves far less, and the other pass of a path that comes back (U-turn, the
    same junction twice) lies far outside."""

    def __post_init__(self) -> None:
        check_positive(self, ("sample_step", "min_knot_gap", "window"),
                        ("smoothing", "min_junction_length"))


_LANE_MEMO_SIZE = 512
"""Positions whose ``lane_at`` a path remembers (then it starts again)."""


class ReferencePath:
    """Smoothed global path (paper Sec. III-A-2), built once per episode.

    A cubic spline (scipy ``CubicSpline``, not-a-knot ends, C2) of x(s) and y(s) through the
    waypoints, lightly smoothed first (``PathConfig.smoothing``; start and goal stay put),
    parametrised by arc length: chord lengths first, then refitted on that spline's own arc
    length at the knots. Heading and curvature come from the spline's derivatives, unfiltered.
    """

    def __init__(self, waypoints: Sequence[Waypoint], config: PathConfig | None = None) -> None:
        self.config = cfg = config or PathConfig()
        wps = _thin(list(waypoints), cfg.min_knot_gap)
        if len(wps) < 2:
            raise ValueError(f"a reference path needs two waypoints at least "
                             f"{cfg.min_knot_gap:g} m apart, got {len(waypoints)} waypoint(s)")
        self.waypoints: tuple[Waypoint, ...] = tuple(wps)
        pts = np.array([[w.x, w.y] for w in wps])
        chord = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(pts, axis=0), axis=1))])
        if cfg.smoothing > 0 and len(pts) >= 5:  # make_smoothing_spline needs five points
            weight = np.ones(len(pts))
            weight[[0, -1]] = 1e3  # pin the start and the goal to their lane points
            pts = make_smoothing_spline(chord, pts, w=weight, lam=cfg.smoothing)(chord)
        # The path leaves the start and reaches the goal along their lanes: with free ends a
        # lane change right after the start, whose next knot is 20 m away, tilted the start
        # tangent by up to 28 deg (Town03 sig_inter). Unit tangents: s is near arc length.
        ends = tuple((1, np.array([math.cos(w.heading), math.sin(w.heading)]))
                     for w in (wps[0], wps[-1]))
        first = CubicSpline(chord, pts, axis=0, bc_type=ends)
        # Refit on the spline's own arc length at the knots, so s is (very nearly) arc length.
        knots = np.concatenate([[0.0], np.cumsum(_arc_lengths(first, chord))])
        self._spline = CubicSpline(knots, pts, axis=0, bc_type=ends)
        self._d1 = self._spline.derivative(1)
        self._d2 = self._spline.derivative(2)
        self.knot_s = knots
        self._length = float(knots[-1])
        m = max(2, math.ceil(self._length / cfg.sample_step) + 1)
        self.sample_s = np.linspace(0.0, self._length, m)
        self.sample_xy = self._spline(self.sample_s)
        self.sample_curvature = self._curvature(self.sample_s)
        # The sample polyline's segments, for local_coordinates: start, unit direction, length.
        seg = self.sample_xy[1:] - self.sample_xy[:-1]
        self._seg_len = np.maximum(np.hypot(seg[:, 0], seg[:, 1]), 1e-12)
        self._seg_dir = seg / self._seg_len[:, None]
        for arr in (self.knot_s, self.sample_s, self.sample_xy, self.sample_curvature,
                    self._seg_len, self._seg_dir):
            arr.setflags(write=False)
        self._knot_lanes = [w.lane for w in wps]
        self.lane_change_spans: tuple[tuple[float, float], ...] = tuple(
            (float(knots[i]), float(knots[i + 1])) for i in range(len(wps) - 1)
            if wps[i + 1].via in ("left", "right"))
        """(s_begin, s_end) of every lane change [m]."""
        self.lane_change_sides: tuple[str, ...] = tuple(
            w.via for w in wps[1:] if w.via in ("left", "right"))
        """``left`` / ``right``: the side of each lane change (a change may end on the lane
        its target goes on into through a lane-section link, ``maps.lane_links``)."""
        self.junction_spans: tuple[tuple[float, float, int], ...] = self._junctions()
        """(s_entry, s_exit, first knot index) of every run of junction lanes [m]."""
        self._turns: dict[tuple[int, bool, float], int] = {}  # turn of each junction, once
        # lane_at of recent positions: one Driver step asks for the same few positions several
        # times (the lane lines, the line relief, the junction approach), between lanes each
        # answer is two projections.
        self._lane_memo: dict[float, Lane] = {}

    # -- construction ------------------------------------------------------------------------
    @classmethod
    def from_route(cls, network: RoadNetwork,
                   route: Route | tuple[Sequence[float], Sequence[float]],
                   start_heading: float | None = None, *, graph: LaneGraph | None = None,
                   config: PathConfig | None = None) -> ReferencePath:
        """Path of an episode: along a ``RoadNetwork.route`` result (its lanes and edges), or
        from a ``(start_xy, goal_xy)`` pair planned freely with ``LaneGraph.astar``. Builds the
        lane graph when none is given (milliseconds on the built-in maps, ~50 ms on Town03)."""
        graph = graph or LaneGraph.build(network)
        if graph.network is not network:
            raise ValueError("graph was built for another network")
        if isinstance(route, Route):
            return cls(graph.astar_route(route), config)
        start_xy, goal_xy = route
        return cls(graph.astar(start_xy, goal_xy, start_heading), config)

    def _junctions(self) -> tuple[tuple[float, float, int], ...]:
        out = []
        lanes, knots = self._knot_lanes, self.knot_s
        i = 0
        while i < len(lanes):
            if not lanes[i].is_internal:
                i += 1
                continue
            j = i
            while j + 1 < len(lanes) and lanes[j + 1].is_internal:
                j += 1
            run = {ln.id: ln.length for ln in lanes[i:j + 1]}
            if sum(run.values()) >= self.config.min_junction_length:
                exit_s = float(knots[j + 1]) if j + 1 < len(knots) else self._length
                out.append((float(knots[i]), exit_s, i))
            i = j + 1
        return tuple(out)

    def junction_lanes(self, k: int) -> tuple[Lane | None, tuple[Lane, ...]]:
        """The normal lane the path enters junction span ``k`` from (None at the path's start)
        and the junction lanes it takes through it, in order."""
        _, _, i = self.junction_spans[k]
        lanes = self._knot_lanes
        j = i
        inside = []
        while j < len(lanes) and lanes[j].is_internal:
            if not inside or lanes[j] is not inside[-1]:
                inside.append(lanes[j])
            j += 1
        return (lanes[i - 1] if i > 0 and not lanes[i - 1].is_internal else None), tuple(inside)

    # -- geometry ----------------------------------------------------------------------------
    @property
    def length(self) -> float:
        """Arc length of the path [m]."""
        return self._length

    @property
    def end_s(self) -> float:
        """Path position of the goal [m] (the path ends at the goal's projection on its lane)."""
        return self._length

    def _clip(self, s: Any) -> np.ndarray:
        return np.clip(np.asarray(s, dtype=float), 0.0, self._length)

    def position(self, s: float | np.ndarray, r: float | np.ndarray = 0.0) -> np.ndarray:
        """Point(s) at ``s`` [m], clipped to the path, ``r`` [m] to its left: (2,) for a scalar
        ``s``, (m, 2) for an array."""
        p = np.asarray(self._spline(self._clip(s)))
        r_arr = np.asarray(r, dtype=float)
        if not np.any(r_arr):
            return p
        h = np.asarray(self.heading_at(s))
        normal = np.stack([-np.sin(h), np.cos(h)], axis=-1)
        return p + np.broadcast_to(r_arr, h.shape)[..., None] * normal

    def heading_at(self, s: float | np.ndarray) -> Any:
        """Tangent direction at ``s`` [rad], wrapped to (-pi, pi]; float in, float out."""
        d = self._d1(self._clip(s))
        h = np.arctan2(d[..., 1], d[..., 0])
        return float(h) if np.ndim(s) == 0 else h

    def width_at(self, s: float | np.ndarray) -> Any:
        """Width of the lane the path is on at ``s`` (``lane_at``) [m]; float in, float out."""
        if np.ndim(s) == 0:
            return self.lane_at(float(s)).width
        return np.array([self.lane_at(float(v)).width for v in np.ravel(s)]).reshape(np.shape(s))

    def _curvature(self, s: np.ndarray) -> np.ndarray:
        d1, d2 = self._d1(s), self._d2(s)
        num = d1[..., 0] * d2[..., 1] - d1[..., 1] * d2[..., 0]
        den = np.maximum(np.hypot(d1[..., 0], d1[..., 1]) ** 3, 1e-12)
        return num / den

    def curvature(self, s: float | np.ndarray) -> Any:
        """Signed curvature at ``s`` [1/m], positive turning left; float in, float out."""
        k = self._curvature(self._clip(s))
        return float(k) if np.ndim(s) == 0 else k

    def local_coordinates(self, xy: Sequence[float] | np.ndarray, s_hint: float | None = None,
                          window: float | None = None) -> tuple[float, float]:
        """``(s, r)`` of a point: nearest path position [m] and signed lateral offset [m], left
        positive. With ``s_hint`` only s within ``window`` [m] (default ``config.window``) of it
        is searched, so a point near a later (or earlier) part of the path that comes back close
        by does not make s jump there."""
        s, r = self.local_coordinates_many(np.asarray(xy, dtype=float)[None, :2], s_hint, window)
        return float(s[0]), float(r[0])

    def local_coordinates_many(self, xy: np.ndarray, s_hint: float | None = None,
                               window: float | None = None) -> tuple[np.ndarray, np.ndarray]:
        """``local_coordinates`` of (m, 2) points at once (one ``s_hint`` for all): (m,) s and
        (m,) r."""
        p = np.asarray(xy, dtype=float).reshape(-1, 2)
        ss, pts = self.sample_s, self.sample_xy
        lo, hi = 0, len(ss) - 1
        if s_hint is not None:
            w = self.config.window if window is None else float(window)
            lo = max(0, int(np.searchsorted(ss, s_hint - w)) - 1)
            hi = min(len(ss) - 1, int(np.searchsorted(ss, s_hint + w)) + 1)
            if hi <= lo:
                lo, hi = max(0, hi - 1), min(len(ss) - 1, lo + 1)
        a, seg_len, u = pts[lo:hi], self._seg_len[lo:hi], self._seg_dir[lo:hi]
        v = p[:, None, :] - a[None]  # (m, segments, 2)
        along = np.clip(v[..., 0] * u[:, 0] + v[..., 1] * u[:, 1], 0.0, seg_len)
        foot = a + along[..., None] * u
        dist2 = np.sum((p[:, None, :] - foot) ** 2, axis=2)
        j = np.argmin(dist2, axis=1)
        rows = np.arange(len(p))
        s = ss[lo + j] + along[rows, j] * (ss[lo + j + 1] - ss[lo + j]) / seg_len[j]
        r = u[j, 0] * v[rows, j, 1] - u[j, 1] * v[rows, j, 0]
        return s, r

    def lane_at(self, s: float) -> Lane:
        """The network lane the path runs on at ``s``: of the two waypoints around s, the lane
        whose centreline is nearer the path point (so during a lane change the lane switches
        where the path crosses the line)."""
        s = float(min(max(s, 0.0), self._length))
        known = self._lane_memo.get(s)
        if known is not None:
            return known
        i = int(np.searchsorted(self.knot_s, s, side="right")) - 1
        i = min(max(i, 0), len(self._knot_lanes) - 2)
        a, b = self._knot_lanes[i], self._knot_lanes[i + 1]
        if a is not b:
            p = self.position(s)
            a = a if a.distance(p) <= b.distance(p) else b
        if len(self._lane_memo) >= _LANE_MEMO_SIZE:
            self._lane_memo.clear()
        self._lane_memo[s] = a
        return a

    def changes_lanes_in(self, s0: float, s1: float) -> bool:
        """Does a lane change of the path overlap ``(s0, s1)`` [m]?"""
        return any(b > s0 and a < s1 for a, b in self.lane_change_spans)

    def in_junction(self, s: float) -> bool:
        """The path is on a junction lane at ``s`` (links shorter than ``min_junction_length``
        do not count)."""
        return self.lane_at(s).is_internal and any(
            a <= s <= b for a, b, _ in self.junction_spans)

    def on_one_lane(self, s_a: float, s_b: float) -> bool:
        """Every waypoint from the one before ``s_a`` to the one after ``s_b`` is on the same
        lane, so ``lane_at`` and ``road_lane_at`` are that lane throughout (cheap check)."""
        i, j = np.searchsorted(self.knot_s, [s_a, s_b], side="right") - 1
        lanes = self._knot_lanes[max(int(i), 0):min(int(j) + 2, len(self._knot_lanes))]
        return all(lane is lanes[0] for lane in lanes)

    def road_lane_at(self, s: float) -> Lane:
        """``lane_at(s)``, except on a short link between two roads: the normal lane the path
        came from (or, at the very start, goes onto), whose lines carry on across the link."""
        lane = self.lane_at(s)
        if not lane.is_internal or self.in_junction(s):
            return lane
        i = int(np.searchsorted(self.knot_s, s, side="right")) - 1
        lanes = self._knot_lanes
        for k in [*range(min(i, len(lanes) - 1), -1, -1), *range(i + 1, len(lanes))]:
            if not lanes[k].is_internal:
                return lanes[k]
        return lane

    def turn_ahead(self, s: float, lookahead: float, min_angle: float,
                   network: RoadNetwork | None = None) -> int:
        """+1 (left) / -1 (right) when the next junction begins within ``lookahead`` [m] after
        ``s``, the path turns there and it is already on the lane it turns from (no lane
        change left before it, or the path at ``s`` is past the middle of the last one); else 0.

        The turn is SUMO's direction of the connection the path takes (``l``/``L``/``t`` left,
        ``r``/``R`` right; netconvert derives it from the whole junction, so going round a
        roundabout's ring is straight on), when ``network`` is given and has the connection;
        otherwise the path's heading change across the junction of at least ``min_angle``.
        """
        for k, (entry, exit_s, knot) in enumerate(self.junction_spans):
            if entry < s:
                continue
            if entry - s > lookahead:
                return 0
            if (self.changes_lanes_in(s, entry)
                    and self.road_lane_at(s) is not self._knot_lanes[knot - 1]):
                # Still to change into the turning lane: do not lock this one. Once on it,
                # lock it even while the path finishes the change (Town03 sig_inter changes
                # lanes up to 2 m before the junction; unlocked, the ego was pushed back out).
                return 0
            key = (k, network is not None, min_angle)
            if key not in self._turns:
                self._turns[key] = self._turn(exit_s, entry, knot, min_angle, network)
            return self._turns[key]
        return 0

    def _turn(self, exit_s: float, entry: float, knot: int, min_angle: float,
              network: RoadNetwork | None) -> int:
        lanes = self._knot_lanes
        if network is not None and knot > 0 and not lanes[knot - 1].is_internal:
            conn = network.connection_via(lanes[knot - 1].id, lanes[knot].id)
            if conn is not None:
                return conn.turn
        turn = wrap_angle(self.heading_at(exit_s) - self.heading_at(entry))
        return 0 if abs(turn) < min_angle else (1 if turn > 0 else -1)


def _thin(wps: list[Waypoint], gap: float) -> list[Waypoint]:
    """Knots for the spline: waypoints at least ``gap`` apart (measured between consecutive kept
    points, not from the map origin), without reversals; the first and last always stay.

    A reversal is a waypoint behind the last kept one (more than 90 deg off the direction the
    path was going): some converted maps have a lane that runs on past the start of the lane it
    connects to, joined by a junction lane going back (Town03's road 66 overshoots roads 53/54
    by 13 m). Kept waypoints are dropped from the end until the new one lies ahead again, which
    cuts such a spur off where the path comes back to it.
    """
    if not wps:
        return []
    out = [wps[0]]
    dropped = 0

    def ahead(w: Waypoint) -> bool:
        a = out[-1]
        if len(out) >= 2:
            dx, dy = a.x - out[-2].x, a.y - out[-2].y
        else:
            dx, dy = math.cos(a.heading), math.sin(a.heading)
        return (w.x - a.x) * dx + (w.y - a.y) * dy > 0.0

    for k, w in enumerate(wps[1:], start=1):
        while len(out) > 1 and not ahead(w):
            out.pop()
            dropped += 1
        if len(out) > 1 and math.hypot(w.x - out[-1].x, w.y - out[-1].y) < gap:
            # Of two close waypoints the later wins: at a lane join the lane just entered
            # (rather than a link of a few centimetres), at the end the goal itself.
            out.pop()
        near_start = math.hypot(w.x - out[-1].x, w.y - out[-1].y) < (
            1e-6 if k == len(wps) - 1 else gap)
        if near_start:
            continue
        if ahead(w):
            out.append(w)
        else:
            dropped += 1  # behind the start
    if dropped:
        log.debug("reference path: dropped %d waypoint(s) of reversals", dropped)
    return out


_GAUSS_X, _GAUSS_W = np.polynomial.legendre.leggauss(5)


def _arc_lengths(spline: CubicSpline, t: np.ndarray) -> np.ndarray:
    """Arc length of each knot interval of a 2-D spline (5-point Gauss-Legendre)."""
    h = np.diff(t)
    u = t[:-1, None] + 0.5 * h[:, None] * (_GAUSS_X[None, :] + 1.0)
    d = spline(u, 1)
    speed = np.hypot(d[..., 0], d[..., 1])
    return 0.5 * h * (speed @ _GAUSS_W)

