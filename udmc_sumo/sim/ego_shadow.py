"""The moved ego's shadow: while it straddles two lanes, SUMO's vehicles see it on both.

Without the sublane model SUMO puts a vehicle on one lane at a time, and free placement
(``moveToXY``) maps the moved ego onto the lane nearest its front bumper. Halfway through a lane
change the ego's rear still stood in the lane it was leaving, but SUMO's vehicles saw that lane
empty, and SUMO's lane changes are instantaneous: a car in the lane beyond jumped into it a few
metres behind the ego (Town04, seed-1500 routes 13 and 17, hit at 11 and 15 m/s from 3.6 and
4.3 m behind). Keeping the ego on the lane it leaves instead hides it from the followers of the
lane it enters.

So while the ego's body overlaps a neighbour of the lane SUMO maps it to, a second vehicle of the
ego's type, the shadow, stands on that neighbour level with the ego (as SUMO's own continuous
lane changes keep a shadow on the other lane). It is part of the ego: the Observation, the scene
log and the metrics leave it out, and it is removed once the ego's body has left the lane.
"""

from __future__ import annotations

import contextlib
import logging
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

if TYPE_CHECKING:
    from udmc_sumo.sim.session import SumoSession

log = logging.getLogger(__name__)

SHADOW_ID = "ego_shadow"
INSIDE_MARGIN = 0.2
"""How far inside its lane's edges the shadow is placed [m]."""
MIN_DEPTH = 0.3
"""The body must reach this far into a lane for a shadow there [m]: a corner grazing the line
is not in the lane, and a shadow appearing 2 m ahead of a car alongside made SUMO brake it at
9 m/s^2 (``ml_acc``)."""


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
        d2 = np.sum((p - self._seg[None] * t[..., None]) ** 2, axis=2)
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


def body_corners(x: float, y: float, yaw: float, length: float, width: float) -> np.ndarray:
    """The four corners of the ego's footprint (centre ``x, y``) [m]."""
    c, s = np.cos(yaw), np.sin(yaw)
    lon = np.array([1.0, 1.0, -1.0, -1.0]) * 0.5 * length
    lat = np.array([1.0, -1.0, -1.0, 1.0]) * 0.5 * width
    return np.column_stack([x + c * lon - s * lat, y + s * lon + c * lat])


def shadow_point(lanes: list[LaneShape], front: np.ndarray, corners: np.ndarray
                 ) -> tuple[LaneShape, np.ndarray] | None:
    """Among side-by-side ``lanes``, the one the ego's body overlaps besides the lane its
    ``front`` is nearest (where SUMO maps it), and where on it the shadow's front goes; ``None``
    when the body is on one lane only."""
    found = []
    for lane in lanes:
        s, r, seg = lane.project(np.vstack([front[None, :], corners]))
        half = 0.5 * lane.width
        overlaps = (r[1:].min() < half - MIN_DEPTH and r[1:].max() > -half + MIN_DEPTH
                    and 0.0 < s[0] < lane.length)
        found.append((abs(r[0]), overlaps, lane, s[0], r[0], seg[0]))
    if not found:
        return None
    mapped = min(found, key=lambda f: f[0])
    others = [f for f in found if f is not mapped and f[1]]
    if not others:
        return None
    _, _, lane, s, r, seg = min(others, key=lambda f: f[0])
    half = 0.5 * lane.width
    inside = float(np.clip(r, -half + INSIDE_MARGIN, half - INSIDE_MARGIN))
    return lane, lane.point(float(s), inside, int(seg))


class EgoShadow:
    """Places, moves and removes the ego's shadow in one session."""

    def __init__(self, session: SumoSession, type_id: str) -> None:
        self.session = session
        self.type_id = type_id
        self.lane_id = ""
        """The lane the shadow is on ('' while there is none)."""
        self.steps = 0
        """Steps the shadow stood beside the ego."""
        self._shapes: dict[str, LaneShape] = {}
        self._routes: set[str] = set()

    def _shape(self, lane_id: str) -> LaneShape | None:
        shape = self._shapes.get(lane_id)
        if shape is None:
            api = self.session.api
            try:
                shape = LaneShape(lane_id, np.asarray(api.lane.getShape(lane_id), dtype=float),
                                  float(api.lane.getWidth(lane_id)))
            except api.TraCIException:
                return None
            self._shapes[lane_id] = shape
        return shape

    def lanes_around(self, lane_id: str) -> list[LaneShape]:
        """``lane_id`` and its neighbours on the same edge (none for a junction lane, whose
        neighbours are other links crossing the same space)."""
        if not lane_id or lane_id.startswith(":"):
            return []
        edge, _, index = lane_id.rpartition("_")
        out = []
        for k in (int(index) - 1, int(index), int(index) + 1):
            shape = self._shape(f"{edge}_{k}") if k >= 0 else None
            if shape is not None:
                out.append(shape)
        return out if len(out) > 1 else []

    def update(self, ego_lane: str, front: np.ndarray, corners: np.ndarray, angle: float,
               speed: float) -> None:
        """After the ego's move: the shadow beside it on the lane its body also overlaps, or
        no shadow. ``ego_lane`` is the lane SUMO has the ego on, ``angle`` SUMO's heading."""
        found = shadow_point(self.lanes_around(ego_lane), front, corners)
        if found is None:
            self.remove()
            return
        lane, point = found
        api = self.session.api
        edge, _, index = lane.lane_id.rpartition("_")
        try:
            if not self.lane_id:
                self._add(edge, int(index), lane, point)
            api.vehicle.moveToXY(SHADOW_ID, edge, int(index), float(point[0]), float(point[1]),
                                 angle, keepRoute=2)
            api.vehicle.setPreviousSpeed(SHADOW_ID, speed)
        except api.TraCIException as exc:
            log.debug("ego shadow not placed on %s: %s", lane.lane_id, exc)
            self.remove()
            return
        self.lane_id = lane.lane_id
        self.steps += 1

    def _add(self, edge: str, index: int, lane: LaneShape, point: np.ndarray) -> None:
        api = self.session.api
        route = f"{SHADOW_ID}_{edge}"
        if route not in self._routes:
            api.route.add(route, [edge])
            self._routes.add(route)
        s = float(lane.project(point)[0][0])
        api.vehicle.add(SHADOW_ID, route, typeID=self.type_id, depart="now",
                        departLane=str(index), departPos=f"{s:.3f}")
        api.vehicle.setSpeedMode(SHADOW_ID, 0)
        api.vehicle.setLaneChangeMode(SHADOW_ID, 0)

    def remove(self) -> None:
        if not self.lane_id:
            return
        api: Any = self.session.api
        with contextlib.suppress(api.TraCIException):  # gone already: arrived or removed
            api.vehicle.remove(SHADOW_ID)
        self.lane_id = ""
