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
from typing import TYPE_CHECKING, Any

import numpy as np

if TYPE_CHECKING:
    from udmc_sumo.maps.lane import Lane
    from udmc_sumo.maps.network import RoadNetwork
    from udmc_sumo.sim.session import SumoSession

log = logging.getLogger(__name__)

SHADOW_ID = "ego_shadow"
INSIDE_MARGIN = 0.2
"""How far inside its lane's edges the shadow is placed [m]."""
MIN_DEPTH = 0.3
"""The body must reach this far into a lane for a shadow there [m]: a corner grazing the line
is not in the lane, and a shadow appearing 2 m ahead of a car alongside made SUMO brake it at
9 m/s^2 (``ml_acc``)."""


def body_corners(x: float, y: float, yaw: float, length: float, width: float) -> np.ndarray:
    """The four corners of the ego's footprint (centre ``x, y``) [m]."""
    c, s = np.cos(yaw), np.sin(yaw)
    lon = np.array([1.0, 1.0, -1.0, -1.0]) * 0.5 * length
    lat = np.array([1.0, -1.0, -1.0, 1.0]) * 0.5 * width
    return np.column_stack([x + c * lon - s * lat, y + s * lon + c * lat])


def shadow_point(lanes: list[Lane], front: np.ndarray, corners: np.ndarray
                 ) -> tuple[Lane, np.ndarray] | None:
    """Among side-by-side ``lanes``, the one the ego's body overlaps besides the lane its
    ``front`` is nearest (where SUMO maps it), and where on it the shadow's front goes; ``None``
    when the body is on one lane only."""
    found = []
    for lane in lanes:
        s, r = lane.local_coordinates_many(np.vstack([front[None, :], corners]))
        half = 0.5 * lane.width
        overlaps = (r[1:].min() < half - MIN_DEPTH and r[1:].max() > -half + MIN_DEPTH
                    and 0.0 < s[0] < lane.length)
        found.append((abs(r[0]), overlaps, lane, s[0], r[0]))
    if not found:
        return None
    mapped = min(found, key=lambda f: f[0])
    others = [f for f in found if f is not mapped and f[1]]
    if not others:
        return None
    _, _, lane, s, r = min(others, key=lambda f: f[0])
    half = 0.5 * lane.width
    inside = float(np.clip(r, -half + INSIDE_MARGIN, half - INSIDE_MARGIN))
    return lane, np.array(lane.position(float(s), inside))


class EgoShadow:
    """Places, moves and removes the ego's shadow in one session on ``network``."""

    def __init__(self, session: SumoSession, type_id: str, network: RoadNetwork) -> None:
        self.session = session
        self.type_id = type_id
        self.network = network
        self.lane_id = ""
        """The lane the shadow is on ('' while there is none)."""
        self.steps = 0
        """Steps the shadow stood beside the ego."""
        self._routes: set[str] = set()

    def lanes_around(self, lane_id: str) -> list[Lane]:
        """``lane_id`` and its neighbours on the same edge that vehicles drive on (none for a
        junction lane, whose neighbours are other links crossing the same space). A kerb or
        sidewalk strip is no neighbour: Town10HD's 0.5 m lane 20_5 had its centreline nearest
        the front of an ego standing at 56 deg to its lane, so the ego counted as mapped there
        and its shadow went onto the ego's own lane instead of the one its rear stood in,
        where a car drove into it (seed-4500 route 1)."""
        lane = self.network.lanes.get(lane_id)
        if lane is None or lane.is_internal:
            return []
        out = [nb for nb in (self.network.right_of(lane), lane, self.network.left_of(lane))
               if nb is not None and nb.is_vehicle_lane]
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
        edge, index = lane.edge_id, lane.index
        try:
            if not self.lane_id:
                self._add(edge, index, lane, point)
            api.vehicle.moveToXY(SHADOW_ID, edge, index, float(point[0]), float(point[1]),
                                 angle, keepRoute=2)
            api.vehicle.setPreviousSpeed(SHADOW_ID, speed)
        except api.TraCIException as exc:
            log.debug("ego shadow not placed on %s: %s", lane.id, exc)
            self.remove()
            return
        self.lane_id = lane.id
        self.steps += 1

    def _add(self, edge: str, index: int, lane: Lane, point: np.ndarray) -> None:
        api = self.session.api
        route = f"{SHADOW_ID}_{edge}"
        if route not in self._routes:
            api.route.add(route, [edge])
            self._routes.add(route)
        s = lane.local_coordinates(point)[0]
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
