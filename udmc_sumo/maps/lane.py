"""A lane of the road network: its Frenet-like frame, its markings, and a point matched to it.

Lane frame (the HighwayEnv lane contract): ``s`` runs along the centreline, ``r`` is the signed
lateral offset, positive to the left of the driving direction. ``s`` is measured in SUMO's lane
positions, i.e. the 2-D arc length scaled by ``length / geometric length`` (the two differ only
on sloped lanes or lanes whose length netconvert set explicitly), so ``s`` can go straight into
TraCI (``departPos``, ``moveTo``, ``getDrivingDistance``). The frame is piecewise linear: on the
inner side of a bend, points near a shape vertex belong to both adjacent segments and map to the
nearer one, and on the outer side the wedge between two segment normals maps to the vertex.
Off the ends, ``s < 0`` and ``s > length`` extrapolate the first and last segments.

Markings (``Lane.left`` / ``Lane.right``) describe each side of a lane as seen from the lane:

* ``BROKEN``: a crossable line to a same-direction vehicle lane (SUMO lets vehicles change);
* ``SOLID``: a line to a same-direction vehicle lane that must not be crossed (SUMO's
  ``changeLeft``/``changeRight`` forbid it; ``opendrive.convert`` writes them from road marks);
* ``ROAD_EDGE``: the edge of the carriageway: curb, shoulder, sidewalk, median, or nothing;
* ``OPPOSING``: the boundary to the opposite direction (a reverse edge runs alongside);
* ``NONE``: lanes inside junctions (internal lanes, crossings, walking areas) have no lines.

``crossable`` is true for ``BROKEN`` only. ``NONE`` is *not* crossable: inside a junction there is
no neighbour lane to change to (SUMO does not change lanes on internal lanes either); a controller
that needs to know it is free of lines there should test ``marking is Marking.NONE``.

A *vehicle lane* is a lane open to at least one road motor vehicle class (passenger, bus, truck,
motorcycle, ...); sidewalks (pedestrian-only), shoulders and medians (closed to all) and parking
lanes closed to ordinary traffic are not.
"""

from __future__ import annotations

import enum
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from sumolib.net.lane import (
    SUMO_ROAD_MOTOR_CLASSES,
    SUMO_VEHICLE_CLASSES,
    SUMO_VEHICLE_CLASSES_DEPRECATED,
)

VEHICLE_CLASSES: frozenset[str] = frozenset(SUMO_ROAD_MOTOR_CLASSES)
"""Classes that make a lane a vehicle lane."""

ALL_CLASSES: frozenset[str] = frozenset(SUMO_VEHICLE_CLASSES - SUMO_VEHICLE_CLASSES_DEPRECATED)

HEADING_WEIGHT = 2.0
"""Metres of distance one radian of heading error is worth when ranking lane matches."""

SEAM_TOLERANCE = 0.05
"""How far past a lane's ends a point still counts as on it [m]."""


class Marking(enum.Enum):
    BROKEN = "broken"
    SOLID = "solid"
    ROAD_EDGE = "road_edge"
    OPPOSING = "opposing"
    NONE = "none"

    @property
    def crossable(self) -> bool:
        """A lane change across this side is allowed (there is a lane and no line forbids it)."""
        return self is Marking.BROKEN

    @property
    def is_boundary(self) -> bool:
        """The side ends the drivable carriageway of this direction."""
        return self in (Marking.ROAD_EDGE, Marking.OPPOSING)


@dataclass(frozen=True, eq=False)
class Lane:
    """One SUMO lane with its frame. Compared by identity (one object per lane in a network)."""

    id: str
    edge_id: str
    index: int
    shape: np.ndarray
    """(n, 2) centreline vertices [m], read-only."""
    length: float
    """SUMO's lane length [m]; ``s`` runs from 0 to this."""
    width: float
    speed_limit: float
    allowed: frozenset[str]
    """Vehicle classes allowed on the lane."""
    function: str
    """``normal``, ``internal``, ``crossing`` or ``walkingarea``."""
    left: Marking = Marking.NONE
    right: Marking = Marking.NONE
    change_left: frozenset[str] = ALL_CLASSES
    """Classes allowed to change to the left neighbour (SUMO ``changeLeft``)."""
    change_right: frozenset[str] = ALL_CLASSES
    lane_type: str = ""
    """netconvert's lane type (the OpenDRIVE one: ``driving``, ``sidewalk``, ...), if any."""
    orig_id: str = ""
    """``"<roadId>_<laneId>"`` of the OpenDRIVE lane, if the network was converted from one."""

    _seg_start: np.ndarray = field(init=False, repr=False)
    _seg_dir: np.ndarray = field(init=False, repr=False)
    _seg_len: np.ndarray = field(init=False, repr=False)
    _cum: np.ndarray = field(init=False, repr=False)
    _scale: float = field(init=False, repr=False)

    def __post_init__(self) -> None:
        pts = np.asarray(self.shape, dtype=float).reshape(-1, 2)
        if len(pts) == 0:
            raise ValueError(f"lane {self.id} has an empty shape")
        # Repeated vertices give zero-length segments without a direction: drop them.
        keep = np.ones(len(pts), dtype=bool)
        keep[1:] = np.linalg.norm(np.diff(pts, axis=0), axis=1) > 1e-9
        pts = pts[keep]
        if len(pts) == 1:
            pts = np.vstack([pts, pts + np.array([1e-6, 0.0])])
        pts.setflags(write=False)
        d = np.diff(pts, axis=0)
        seg_len = np.linalg.norm(d, axis=1)
        cum = np.concatenate([[0.0], np.cumsum(seg_len)])
        geo = float(cum[-1])
        scale = self.length / geo if self.length > 0 and geo > 0 else 1.0
        for name, value in (("shape", pts), ("_seg_start", pts[:-1]),
                            ("_seg_dir", d / seg_len[:, None]), ("_seg_len", seg_len),
                            ("_cum", cum), ("_scale", scale)):
            if isinstance(value, np.ndarray):
                value.setflags(write=False)
            object.__setattr__(self, name, value)

    # -- properties ------------------------------------------------------------------------
    @property
    def is_internal(self) -> bool:
        """Inside a junction: internal lanes, crossings and walking areas."""
        return self.function != "normal"

    @property
    def is_vehicle_lane(self) -> bool:
        return bool(self.allowed & VEHICLE_CLASSES)

    @property
    def geometric_length(self) -> float:
        """2-D length of the centreline [m]."""
        return float(self._cum[-1])

    @property
    def length_factor(self) -> float:
        """``length / geometric_length``: SUMO lane positions per metre of centreline."""
        return float(self._scale)

    def allows(self, vclass: str) -> bool:
        return vclass in self.allowed

    def can_change_left(self, vclass: str = "passenger") -> bool:
        return self.left.crossable and vclass in self.change_left

    def can_change_right(self, vclass: str = "passenger") -> bool:
        return self.right.crossable and vclass in self.change_right

    # -- frame -----------------------------------------------------------------------------
    def _project(self, xy: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(s, r, distance to the centreline) of (m, 2) points."""
        p = np.asarray(xy, dtype=float).reshape(-1, 2)
        v = p[:, None, :] - self._seg_start[None, :, :]  # (m, k, 2)
        along = np.einsum("mkj,kj->mk", v, self._seg_dir)
        # z-component of dir x v: positive to the left of the driving direction.
        across = v[..., 1] * self._seg_dir[None, :, 0] - v[..., 0] * self._seg_dir[None, :, 1]
        clamped = np.clip(along, 0.0, self._seg_len[None, :])
        dist2 = (along - clamped) ** 2 + across**2
        j = np.argmin(dist2, axis=1)
        rows = np.arange(len(p))
        t = clamped[rows, j]
        # Off the ends the frame extrapolates the first/last segment.
        first, last = j == 0, j == len(self._seg_len) - 1
        t = np.where(first & (along[rows, j] < 0), along[rows, j], t)
        t = np.where(last & (along[rows, j] > self._seg_len[j]), along[rows, j], t)
        s = (self._cum[j] + t) * self._scale
        return s, across[rows, j], np.sqrt(dist2[rows, j])

    def local_coordinates(self, xy: Sequence[float] | np.ndarray) -> tuple[float, float]:
        """``(s, r)`` of a point: position along the lane and signed offset (left positive)."""
        s, r, _ = self._project(np.asarray(xy, dtype=float)[:2])
        return float(s[0]), float(r[0])

    def local_coordinates_many(self, xy: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Vectorised ``local_coordinates`` of (m, 2) points."""
        s, r, _ = self._project(xy)
        return s, r

    def distance(self, xy: Sequence[float] | np.ndarray) -> float:
        """Euclidean distance of a point to the centreline (ends included, not extrapolated)."""
        return float(self._project(np.asarray(xy, dtype=float)[:2])[2][0])

    def _segment(self, s: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        g = np.asarray(s, dtype=float) / self._scale
        j = np.clip(np.searchsorted(self._cum, g, side="right") - 1, 0, len(self._seg_len) - 1)
        return j, g - self._cum[j]

    def position(self, s: float, r: float = 0.0) -> tuple[float, float]:
        """Map point at ``s`` along the lane, ``r`` to its left."""
        x, y = self.positions(np.array([s]), np.array([r]))[0]
        return float(x), float(y)

    def positions(self, s: np.ndarray, r: np.ndarray | float = 0.0) -> np.ndarray:
        """Vectorised ``position``: (m, 2) points."""
        s = np.atleast_1d(np.asarray(s, dtype=float))
        j, t = self._segment(s)
        d = self._seg_dir[j]
        normal = np.column_stack([-d[:, 1], d[:, 0]])
        r_arr = np.broadcast_to(np.asarray(r, dtype=float), s.shape)
        return self._seg_start[j] + t[:, None] * d + r_arr[:, None] * normal

    def heading_at(self, s: float | np.ndarray) -> Any:
        """Direction of the centreline at ``s`` [rad, CCW from +x]; float in, float out."""
        j, _ = self._segment(np.atleast_1d(s))
        d = self._seg_dir[j]
        h = np.arctan2(d[:, 1], d[:, 0])
        return float(h[0]) if np.ndim(s) == 0 else h

    def width_at(self, s: float | np.ndarray) -> Any:
        """Lane width at ``s`` [m] (SUMO lanes have one width); float in, float out."""
        return self.width if np.ndim(s) == 0 else np.full(np.shape(s), self.width)


@dataclass(frozen=True)
class LaneMatch:
    """A lane near a point, with the point in the lane's frame."""

    lane: Lane
    s: float
    r: float
    distance: float
    """Distance from the point to the lane's centreline [m]."""
    heading_error: float | None
    """Heading minus lane heading, wrapped to (-pi, pi]; None when no heading was given."""

    @property
    def inside(self) -> bool:
        """The point lies on the lane's surface (within its width, between its ends).

        The ends get ``SEAM_TOLERANCE``: where one lane ends and the next begins, a point on
        the seam came out at s = -1e-12 on one and 6.913 on the other, whose SUMO length (the
        shape's, rounded to 0.01 m) is 6.91: on neither, i.e. off the road.
        """
        return (abs(self.r) <= 0.5 * self.lane.width
                and -SEAM_TOLERANCE <= self.s <= self.lane.length + SEAM_TOLERANCE)

    @property
    def score(self) -> float:
        """Ranking key (lower is better): distance plus weighted heading error."""
        return self.distance + (0.0 if self.heading_error is None
                                else HEADING_WEIGHT * abs(self.heading_error))

