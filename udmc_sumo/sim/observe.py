"""SUMO state -> ``Observation``: agents near the ego with histories, lights ahead, lane context."""

from __future__ import annotations

import logging
import math
from collections import deque
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from udmc_sumo.checks import check_positive
from udmc_sumo.observation import (
    HISTORY_LEN,
    Agent,
    AgentKind,
    LaneContext,
    Observation,
    TrafficLight,
)
from udmc_sumo.sim.convert import (
    centre_from_front,
    light_state_from_sumo,
    link_states_from_sumo,
    yaw_from_sumo,
)
from udmc_sumo.sim.ego import EGO_ID
from udmc_sumo.sim.ego_shadow import SHADOW_ID
from udmc_sumo.sim.route_lights import RouteLights

if TYPE_CHECKING:
    from udmc_sumo.maps.network import RoadNetwork
    from udmc_sumo.maps.routing import Route
    from udmc_sumo.sim.ego import Ego
    from udmc_sumo.sim.session import SumoSession

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class ObserverConfig:
    radius: float = 50.0
    """Agents within this distance of the ego's centre are observed [m] (the paper's r_p); > 0."""
    history_margin: float = 30.0
    """Histories are kept this much farther out, so an agent entering the radius has a full one
    [m]; >= 0."""
    lights_ahead: float = 150.0
    """Signals farther ahead along the route than this are not reported [m]; > 0."""
    far_radius: float = 120.0
    """Vehicles out to this distance are reported as ``Observation.far_vehicles`` [m]: a car
    at 15 m/s 50 m away reaches a junction in 3 s, less than a left turn from rest takes
    (sig_inter with 100 cars, seed 32: hit by a car 49 m away when the ego set off)."""

    def __post_init__(self) -> None:
        check_positive(self, ("radius", "lights_ahead"), ("history_margin", "far_radius"))


class Observer:
    def __init__(self, session: SumoSession, network: RoadNetwork, route: Route, ego: Ego,
                 config: ObserverConfig = ObserverConfig()) -> None:
        self.session, self.network, self.route, self.ego = session, network, route, ego
        self.config = config
        self._hist: dict[str, deque[np.ndarray]] = {}
        self._stop_lines = {(s.tls_id, s.link_index): s for s in network.stop_lines}
        self._route_lights = RouteLights(network, route.edges)
        self._subscribed = False
        # Episode time starts when the ego is on the road (the step after its insertion).
        self._step0 = session.step_count

    def _subscribe(self) -> None:
        api, tc = self.session.api, self.session.constants
        r = max(self.config.radius + self.config.history_margin, self.config.far_radius)
        api.vehicle.subscribeContext(EGO_ID, tc.CMD_GET_VEHICLE_VARIABLE, r, [
            tc.VAR_POSITION, tc.VAR_ANGLE, tc.VAR_SPEED, tc.VAR_ACCELERATION, tc.VAR_LENGTH,
            tc.VAR_WIDTH, tc.VAR_LANE_ID, tc.VAR_POSITION3D])
        self._subscribed = True

    def observe(self) -> Observation:
        if not self._subscribed:
            self._subscribe()
        ego = self.ego.state()
        agents, far = self._agents(ego)
        return Observation(
            step=self.session.step_count - self._step0,
            time=(self.session.step_count - self._step0) * self.session.config.step_length,
            ego=ego,
            agents=agents,
            far_vehicles=far,
            lights=self._lights(ego),
            lane=self._lane_context(ego),
            route_progress=float(self.session.api.vehicle.getDistance(EGO_ID)),
            distance_to_goal=self.distance_to_goal(ego),
            ego_z=float(self.session.api.vehicle.getPosition3D(EGO_ID)[2]),
        )

    # ----------------------------------------------------------------------------------------
    def _agents(self, ego: np.ndarray) -> tuple[tuple[Agent, ...], tuple[Agent, ...]]:
        """The agents within the radius, and the vehicles beyond it out to ``far_radius``."""
        api, tc = self.session.api, self.session.constants
        seen: list[tuple[str, AgentKind, dict[int, object]]] = [
            (ident, AgentKind.VEHICLE, values)
            for ident, values in (api.vehicle.getContextSubscriptionResults(EGO_ID) or {}).items()
            if ident not in (EGO_ID, SHADOW_ID)
        ]
        # Pedestrians are few: plain getters are simpler than a second context subscription on
        # the ego, which would share the ego's result slot with the vehicle one.
        reach = self.config.radius + self.config.history_margin
        for ident in api.person.getIDList():
            pos = api.person.getPosition(ident)
            if math.hypot(pos[0] - ego[0], pos[1] - ego[1]) > reach:
                continue
            seen.append((ident, AgentKind.PERSON, {
                tc.VAR_POSITION: pos, tc.VAR_ANGLE: api.person.getAngle(ident),
                tc.VAR_SPEED: api.person.getSpeed(ident),
                tc.VAR_LENGTH: api.person.getLength(ident),
                tc.VAR_WIDTH: api.person.getWidth(ident),
                tc.VAR_LANE_ID: api.person.getLaneID(ident),
                tc.VAR_POSITION3D: api.person.getPosition3D(ident),
            }))
        current: set[str] = set()
        agents: list[Agent] = []
        far: list[Agent] = []
        keep = self.config.radius + self.config.history_margin
        for ident, kind, v in seen:
            fx, fy = v[tc.VAR_POSITION]  # type: ignore[misc]
            yaw = yaw_from_sumo(float(v[tc.VAR_ANGLE]))  # type: ignore[arg-type]
            length, width = float(v[tc.VAR_LENGTH]), float(v[tc.VAR_WIDTH])  # type: ignore[arg-type]
            x, y = centre_from_front(fx, fy, yaw, length)
            speed = float(v[tc.VAR_SPEED])  # type: ignore[arg-type]
            vel = np.array([speed * math.cos(yaw), speed * math.sin(yaw)])
            row = np.array([x, y, yaw, vel[0], vel[1]])
            d = math.hypot(x - ego[0], y - ego[1])
            is_far = kind is AgentKind.VEHICLE and d <= self.config.far_radius
            if d > keep:  # far: no history kept (its rules read the present only)
                if is_far:
                    far.append(self._agent(ident, kind, v, row, speed, length, width,
                                           np.repeat(row[None, :], HISTORY_LEN, axis=0)))
                continue
            key = f"{kind.value}:{ident}"
            current.add(key)
            buf = self._hist.setdefault(key, deque(maxlen=HISTORY_LEN))
            buf.append(row)
            if d > self.config.radius:
                if is_far:
                    far.append(self._agent(ident, kind, v, row, speed, length, width,
                                           self._padded(buf)))
                continue
            agents.append(self._agent(ident, kind, v, row, speed, length, width,
                                      self._padded(buf)))
        # An agent that left the history radius starts afresh if it comes back: no gaps.
        for key in set(self._hist) - current:
            del self._hist[key]
        def dist(a: Agent) -> float:
            return math.hypot(a.pose[0] - ego[0], a.pose[1] - ego[1])
        return tuple(sorted(agents, key=dist)), tuple(sorted(far, key=dist))

    @staticmethod
    def _padded(buf: deque[np.ndarray]) -> np.ndarray:
        hist = np.array(buf)
        if len(hist) < HISTORY_LEN:
            hist = np.vstack([np.repeat(hist[:1], HISTORY_LEN - len(hist), axis=0), hist])
        return hist

    def _agent(self, ident: str, kind: AgentKind, v: dict[int, object], row: np.ndarray,
               speed: float, length: float, width: float, history: np.ndarray) -> Agent:
        tc = self.session.constants
        return Agent(id=ident, kind=kind, pose=row[:3].copy(), velocity=row[3:5].copy(),
                     speed=speed,
                     accel=float(v.get(tc.VAR_ACCELERATION, 0.0)),  # type: ignore[arg-type]
                     length=length, width=width, history=history,
                     lane_id=str(v.get(tc.VAR_LANE_ID, "")),
                     z=float(v.get(tc.VAR_POSITION3D, (0.0, 0.0, 0.0))[2]))  # type: ignore[index]

    def _lights(self, ego: np.ndarray) -> tuple[TrafficLight, ...]:
        """SUMO's next lights along its route; inside a junction where SUMO cut that route to
        another link's lanes, also the lights ahead on the ego's own route (``RouteLights``)."""
        api = self.session.api
        out = []
        for tls_id, link_index, dist, state in api.vehicle.getNextTLS(EGO_ID):
            if dist > self.config.lights_ahead:
                break
            out.append(self._light(tls_id, int(link_index), float(dist), state))
        lane = api.vehicle.getLaneID(EGO_ID)
        edge = self.network.lanes[lane].edge_id if lane in self.network.lanes else ""
        self._route_lights.update(edge)
        if lane and not lane.startswith(":"):
            return tuple(out)  # on a road: SUMO's route starts where the ego is
        sumo_route = api.vehicle.getRoute(EGO_ID)
        if sumo_route and sumo_route[-1] == self.route.edges[-1]:
            return tuple(out)
        yaw, half = float(ego[2]), 0.5 * self.ego.params.length
        front = np.array([ego[0] + half * math.cos(yaw), ego[1] + half * math.sin(yaw)])
        seen = {tl.tls_id for tl in out if tl.distance > 0.0}
        for sl, dist in self._route_lights.ahead(front, self.config.lights_ahead):
            if sl.tls_id not in seen:
                out.append(self._light(sl.tls_id, sl.link_index, dist))
        return tuple(sorted(out, key=lambda tl: tl.distance))

    def _light(self, tls_id: str, link_index: int, dist: float, state: str | None = None
               ) -> TrafficLight:
        """One light as the Observation has it; ``state`` (SUMO's letter) defaults to the
        link's in the signal's state string."""
        sl = self._stop_lines.get((tls_id, link_index))
        pose = (np.array([sl.xy[0], sl.xy[1], sl.heading]) if sl is not None
                else np.full(3, np.nan))
        signals = self.session.api.trafficlight.getRedYellowGreenState(tls_id)
        return TrafficLight(tls_id=tls_id, link_index=link_index,
                            state=light_state_from_sumo(state or signals[link_index]),
                            distance=dist, stop_line=pose,
                            link_states=link_states_from_sumo(signals))

    def _lane_context(self, ego: np.ndarray) -> LaneContext | None:
        api = self.session.api
        lane_id = api.vehicle.getLaneID(EGO_ID)
        lane = self.network.lanes.get(lane_id)
        if lane is None:
            return None
        s, r = lane.local_coordinates(ego[:2])
        left = self.network.lanes.get(f"{lane.edge_id}_{lane.index + 1}")
        right = self.network.lanes.get(f"{lane.edge_id}_{lane.index - 1}") if lane.index else None
        return LaneContext(
            lane_id=lane_id, edge_id=lane.edge_id, lane_index=lane.index, s=float(s),
            offset=float(r), left_crossable=lane.left.crossable,
            right_crossable=lane.right.crossable,
            left_lane_id=left.id if left is not None and left.allows("passenger") else None,
            right_lane_id=right.id if right is not None and right.allows("passenger") else None,
            in_junction=lane.is_internal,
        )

    def distance_to_goal(self, ego: np.ndarray) -> float:
        """Route distance from the ego's centre to the goal [m]; straight-line once past it."""
        api, tc = self.session.api, self.session.constants
        d = api.vehicle.getDrivingDistance(EGO_ID, self.route.edges[-1], self.route.goal_s)
        if d == tc.INVALID_DOUBLE_VALUE or d < -1e6:
            goal = self.route.goal_lane.position(self.route.goal_s, 0.0)
            return float(math.hypot(goal[0] - ego[0], goal[1] - ego[1]))
        return float(d) + 0.5 * self.ego.params.length

