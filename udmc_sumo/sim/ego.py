"""The ego vehicle in SUMO: inserted with its full route, then driven by SUMO or moved by us.

In ``EgoMode.MOVED`` the Driver's control ``[a, delta]`` is integrated by the ``Plant``
(``sim.plant``: the dynamic bicycle model of the MPC, with the plant's own parameters and
actuators) and the ego is placed at the new pose with ``moveToXY``, so SUMO's traffic sees it
where the plant says it is and reacts to it.
"""

from __future__ import annotations

import logging
import math
from typing import TYPE_CHECKING

import numpy as np

from udmc_sumo.driver import EgoMode
from udmc_sumo.sim.convert import (
    centre_from_front,
    front_from_centre,
    sumo_from_yaw,
    wrap_angle,
    yaw_from_sumo,
)
from udmc_sumo.sim.ego_shadow import EgoShadow, body_corners
from udmc_sumo.sim.plant import Plant, PlantConfig
from udmc_sumo.vehicle import VehicleParams

if TYPE_CHECKING:
    from udmc_sumo.maps.network import RoadNetwork
    from udmc_sumo.maps.routing import Route
    from udmc_sumo.sim.session import SumoSession

log = logging.getLogger(__name__)

EGO_ID = "ego"
EGO_TYPE = "ego_type"
ROUTE_ID = "ego_route"
# moveToXY keepRoute=2: place the ego exactly where the model puts it, even between lanes or
# off the road; SUMO still maps it onto the nearest lane so that others perceive it.
_FREE_PLACEMENT = 2


class EgoLostError(RuntimeError):
    """The ego left the simulation unexpectedly."""


class Ego:
    def __init__(self, session: SumoSession, params: VehicleParams, mode: EgoMode,
                 plant: Plant | None = None, network: RoadNetwork | None = None) -> None:
        self.session = session
        self.params = params
        self.mode = mode
        self.dt = session.config.step_length
        self.plant = plant or Plant(PlantConfig(), params, self.dt)
        """What moves the ego in moved mode (default: the controller's own model)."""
        self._state = np.zeros(6)
        self._accel = 0.0
        self.arrived = False
        self._edges: tuple[str, ...] = ()
        self._goal_edge = ""
        self._no_route_from: set[str] = set()
        self.route_restores = 0
        """Times SUMO had cut the moved ego's route short and it was set again."""
        self.route_replans = 0
        """Times the moved ego was off its planned edges and SUMO's route was planned anew from
        where it was to the goal."""
        self.shadow: EgoShadow | None = (None if network is None
                                         else EgoShadow(session, EGO_TYPE, network))
        """Moved mode: the ego's shadow on the second lane its body overlaps
        (``sim.ego_shadow``, on ``network``'s lanes); ``None``: no shadow."""

    # -- set-up -----------------------------------------------------------------------------
    def insert(self, route: Route, start_speed: float, target_speed: float) -> None:
        api = self.session.api
        if EGO_TYPE not in api.vehicletype.getIDList():
            # Declared by the session when jam handling is on, so that it never removes the
            # ego; with the same defaults as SUMO's DEFAULT_VEHTYPE, copied here otherwise.
            api.vehicletype.copy("DEFAULT_VEHTYPE", EGO_TYPE)
        api.vehicletype.setLength(EGO_TYPE, self.params.length)
        api.vehicletype.setWidth(EGO_TYPE, self.params.width)
        api.vehicletype.setSpeedFactor(EGO_TYPE, 1.0)
        api.vehicletype.setSpeedDeviation(EGO_TYPE, 0.0)
        api.vehicletype.setMaxSpeed(EGO_TYPE, target_speed)
        api.vehicletype.setColor(EGO_TYPE, (220, 30, 30, 255))
        api.route.add(ROUTE_ID, list(route.edges))
        self._edges = tuple(route.edges)
        self._goal_edge = route.edges[-1]
        lane_index = route.start_lane.index
        # SUMO positions vehicles by the front bumper: the centre sits half a length behind.
        depart_pos = min(route.start_s + 0.5 * self.params.length, route.start_lane.length)
        api.vehicle.add(
            EGO_ID, ROUTE_ID, typeID=EGO_TYPE, depart="now", departLane=str(lane_index),
            departPos=f"{depart_pos:.3f}", departSpeed=f"{start_speed:.3f}",
            arrivalPos=f"{route.goal_s:.3f}",
        )
        if self.mode is EgoMode.MOVED:
            api.vehicle.setSpeedMode(EGO_ID, 0)  # no SUMO safety checks: the Driver decides
            api.vehicle.setLaneChangeMode(EGO_ID, 0)
        self._start_speed = start_speed

    def on_inserted(self) -> None:
        """Read the ego's first pose after the insertion step."""
        api = self.session.api
        if EGO_ID not in api.vehicle.getIDList():
            raise EgoLostError("the ego could not be inserted at its start (blocked or off-lane)")
        x, y, yaw = self._pose_from_sumo()
        self._state = np.array([x, y, yaw, self._start_speed, 0.0, 0.0])

    # -- each step --------------------------------------------------------------------------
    def _pose_from_sumo(self) -> tuple[float, float, float]:
        api = self.session.api
        fx, fy = api.vehicle.getPosition(EGO_ID)
        yaw = yaw_from_sumo(api.vehicle.getAngle(EGO_ID))
        x, y = centre_from_front(fx, fy, yaw, self.params.length)
        return x, y, yaw

    def present(self) -> bool:
        return EGO_ID in self.session.api.vehicle.getIDList()

    def state(self) -> np.ndarray:
        """``[x, y, yaw, vx, vy, omega]`` now."""
        return self._state.copy()

    @property
    def accel(self) -> float:
        return self._accel

    @property
    def applied_control(self) -> np.ndarray | None:
        """Moved mode: the control ``[a, delta]`` the plant applied in the last step."""
        return self.plant.applied.copy() if self.mode is EgoMode.MOVED else None

    def sync_from_sumo(self) -> None:
        """SUMO mode: SUMO moved the ego; read where it went (vy = 0: SUMO has no side slip).
        Moved mode: give the ego back its route if SUMO's mapping cut it short."""
        if self.mode is EgoMode.MOVED:
            self._restore_route()
            return
        if self.mode is not EgoMode.SUMO:
            return
        api = self.session.api
        x, y, yaw = self._pose_from_sumo()
        omega = wrap_angle(yaw - self._state[2]) / self.dt
        speed = api.vehicle.getSpeed(EGO_ID)
        self._accel = api.vehicle.getAcceleration(EGO_ID)
        self._state = np.array([x, y, yaw, speed, 0.0, omega])

    def _restore_route(self) -> None:
        """Free placement maps the ego onto the nearest lane; inside a junction that may be a
        junction lane of another link, and SUMO then cuts the ego's route down to that edge.
        SUMO's cars judge the ego by the links of its route (SUMO issue #6140), so once the
        ego is back on an edge of its own route, the rest of the route is set again; on a
        normal edge off the plan, SUMO's route is planned anew from there to the goal edge.
        Never raises: where no route fits, the ego goes on with the route SUMO gave it."""
        api = self.session.api
        edge = api.vehicle.getRoadID(EGO_ID)
        if not edge or edge.startswith(":"):
            return  # in a junction: nothing to anchor the route to until it is out
        current = tuple(api.vehicle.getRoute(EGO_ID))
        index = api.vehicle.getRouteIndex(EGO_ID)
        if not 0 <= index < len(current):
            return
        # A new route must hold the edge SUMO's route position is at, which after a free
        # placement need not be the edge the ego is on.
        at = current[index]
        if edge in self._edges:
            wanted = self._edges[self._edges.index(edge):]
            if current[index:] == wanted:
                return
            if at not in wanted:
                log.debug("ego on %s, SUMO's route at %s: route restore deferred", edge, at)
            elif self._set_route(wanted):
                self.route_restores += 1
            return
        if at != edge or current[-1] == self._goal_edge or edge in self._no_route_from:
            return  # already planned anew from here, or known to have no way to the goal
        found = api.simulation.findRoute(edge, self._goal_edge, vType=EGO_TYPE)
        if not found.edges or found.edges[0] != edge:
            self._no_route_from.add(edge)
            log.info("ego on edge %s off its route, with no route from there to the goal "
                     "edge %s: going on without a route restore", edge, self._goal_edge)
            return
        if self._set_route(tuple(found.edges)):
            self.route_replans += 1
            log.debug("ego off its route on %s: SUMO route planned anew (%d edges)", edge,
                      len(found.edges))

    def _set_route(self, edges: tuple[str, ...]) -> bool:
        try:
            self.session.api.vehicle.setRoute(EGO_ID, list(edges))
        except self.session.api.TraCIException as exc:
            log.info("ego route not set (%s): going on with SUMO's route", exc)
            return False
        return True

    def apply(self, control: np.ndarray | None) -> None:
        """Moved mode: integrate one step with ``control`` and place the ego there."""
        if self.mode is not EgoMode.MOVED:
            return
        if control is None:
            raise ValueError("a Driver in moved mode must return a control")
        nxt = self.plant.step(self._state, np.asarray(control, dtype=float))
        nxt[2] = wrap_angle(nxt[2])
        self._accel = (nxt[3] - self._state[3]) / self.dt
        self._state = nxt
        fx, fy = front_from_centre(nxt[0], nxt[1], nxt[2], self.params.length)
        api = self.session.api
        lane = api.vehicle.getLaneID(EGO_ID) if self.shadow is not None else ""
        angle = sumo_from_yaw(nxt[2])
        api.vehicle.moveToXY(EGO_ID, "", -1, fx, fy, angle, keepRoute=_FREE_PLACEMENT)
        speed = math.hypot(nxt[3], nxt[4])
        api.vehicle.setPreviousSpeed(EGO_ID, speed, self._accel)
        if self.shadow is not None:
            corners = body_corners(nxt[0], nxt[1], nxt[2], self.params.length,
                                   self.params.width)
            self.shadow.update(lane, np.array([fx, fy]), corners, angle, speed)
