"""The lane SUMO keeps the moved ego on while it changes lanes.

Without the sublane model SUMO puts a vehicle on one lane at a time, and its own vehicles change
lanes at once: on the lane they leave until the step they jump. Free placement (``moveToXY``)
maps the moved ego onto the lane nearest its front bumper, so halfway through a lane change SUMO
took the ego off the lane it was leaving while its rear still stood in it; a car in the lane
beyond then saw that lane empty and jumped into it a few metres behind the ego. On Town04 two
routes were hit that way, at 11 and 15 m/s, by cars 3.6 and 4.3 m behind.

So the ego is held, for SUMO, on the lane it is on while its body still overlaps that lane, as
SUMO's own vehicles are: the point handed to ``moveToXY`` is moved sideways just inside the lane.
SUMO's vehicles judge one another by lane and distance along it, never by the lateral position,
so nothing else of what they see changes; the ego's pose itself stays the plant's. The target
lane's followers see the ego once it has left the lane; their gap is the lane-change gate's
(``control.rules.lane_change_gap``).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

INSIDE_MARGIN = 0.2
"""How far inside the kept lane's edge the mapped point is put [m]."""


@dataclass(frozen=True)
class LaneShape:
    """A lane's centre line and width, as SUMO gives them."""

    lane_id: str
    points: np.ndarray
    width: float

    def __post_init__(self) -> None:
        seg = np.diff(self.points, axis=0)
        length = np.hypot(seg[:, 0], seg[:, 1])
        object.__setattr__(self, "_seg", seg)
        object.__setattr__(self, "_len", np.maximum(length, 1e-9))
        object.__setattr__(self, "_start", np.concatenate(([0.0], np.cumsum(length)[:-1])))

    @property
    def length(self) -> float:
        return float(self._start[-1] + self._len[-1])

    def project(self, xy: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """For points ``xy`` (k, 2): distance along the lane, signed offset (left positive)
        and the nearest segment's index."""
        p = np.atleast_2d(xy)[:, None, :] - self.points[None, :-1, :]
        t = np.clip(np.einsum("kij,ij->ki", p, self._seg) / self._len ** 2, 0.0, 1.0)
        foot = self._seg[None] * t[..., None]
        d2 = np.sum((p - foot) ** 2, axis=2)
        i = np.argmin(d2, axis=1)
        k = np.arange(len(i))
        pk, seg = p[k, i], self._seg[i]
        r = (seg[:, 0] * pk[:, 1] - seg[:, 1] * pk[:, 0]) / self._len[i]
        return self._start[i] + t[k, i] * self._len[i], r, i

    def point(self, s: float, r: float, segment: int) -> np.ndarray:
        """The point ``r`` [m] left of the lane at ``s`` on ``segment``."""
        seg, n = self._seg[segment], self._len[segment]
        base = self.points[segment] + seg * (s - self._start[segment]) / n
        return base + r * np.array([-seg[1], seg[0]]) / n


def kept_lane_point(shape: LaneShape, front: np.ndarray, corners: np.ndarray) -> np.ndarray | None:
    """Where to map the ego's ``front`` bumper so that SUMO keeps it on ``shape``'s lane:
    ``None`` when it need not be moved (its front is inside the lane) or must not be (its body
    has left the lane, or its front is past the lane's end)."""
    s, r, seg = shape.project(np.vstack([front[None, :], corners]))
    half = 0.5 * shape.width
    if abs(r[0]) <= half - INSIDE_MARGIN:
        return None
    if not 0.0 < s[0] < shape.length or r[1:].min() >= half or r[1:].max() <= -half:
        return None
    inside = float(np.clip(r[0], -half + INSIDE_MARGIN, half - INSIDE_MARGIN))
    return shape.point(float(s[0]), inside, int(seg[0]))


def body_corners(x: float, y: float, yaw: float, length: float, width: float) -> np.ndarray:
    """The four corners of the ego's footprint (centre ``x, y``) [m]."""
    c, s = np.cos(yaw), np.sin(yaw)
    lon = np.array([1.0, 1.0, -1.0, -1.0]) * 0.5 * length
    lat = np.array([1.0, -1.0, -1.0, 1.0]) * 0.5 * width
    return np.column_stack([x + c * lon - s * lat, y + s * lon + c * lat])
