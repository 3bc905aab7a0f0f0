"""Every agent and every signal SUMO simulates at one step, in our conventions (for the scene log).

The Observation holds only the agents near the ego; a replay needs all of them. Sizes never change
during a trip, so they are read once per agent; the rest is a handful of libsumo getters per agent
and step, which costs well under a millisecond for the built-in scenarios.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import TYPE_CHECKING, NamedTuple

import numpy as np

from udmc_sumo.sim.convert import centre_from_front, link_states_from_sumo, yaw_from_sumo
from udmc_sumo.sim.ego import EGO_ID
from udmc_sumo.sim.ego_shadow import SHADOW_ID

if TYPE_CHECKING:
    from udmc_sumo.sim.session import SumoSession

EGO_KIND = "ego"
"""``kind`` of the ego's row; the others are ``AgentKind`` values (``vehicle``, ``person``)."""


class AgentPose(NamedTuple):
    id: str
    kind: str
    x: float
    """Centre [m]."""
    y: float
    yaw: float
    """[rad], counter-clockwise from +x."""
    speed: float
    """[m/s]"""
    length: float
    width: float
    lane: str


class SceneReader:
    """Reads the whole scene of one session, step after step."""

    def __init__(self, session: SumoSession,
                 ego_state: Callable[[], np.ndarray] | None = None) -> None:
        self.session = session
        self.ego_state = ego_state
        """The ego's own pose (``Ego.state``): SUMO's may be moved sideways into the lane it
        keeps the ego on (``sim.ego_lane``)."""
        self._size: dict[tuple[str, str], tuple[float, float]] = {}

    def agents(self) -> list[AgentPose]:
        """Every vehicle (the ego included, kind ``ego``) and every person now in the simulation."""
        api = self.session.api
        out: list[AgentPose] = []
        for domain, kind in ((api.vehicle, "vehicle"), (api.person, "person")):
            for ident in domain.getIDList():
                if ident == SHADOW_ID:
                    continue  # part of the ego, not an agent
                key = (kind, ident)
                size = self._size.get(key)
                if size is None:
                    size = self._size[key] = (float(domain.getLength(ident)),
                                              float(domain.getWidth(ident)))
                if kind == "vehicle" and ident == EGO_ID and self.ego_state is not None:
                    x, y, yaw = (float(v) for v in self.ego_state()[:3])
                else:
                    fx, fy = domain.getPosition(ident)
                    yaw = yaw_from_sumo(float(domain.getAngle(ident)))
                    x, y = centre_from_front(fx, fy, yaw, size[0])
                out.append(AgentPose(
                    ident, EGO_KIND if kind == "vehicle" and ident == EGO_ID else kind, x, y, yaw,
                    float(domain.getSpeed(ident)), size[0], size[1], domain.getLaneID(ident)))
        return out

    def lights(self) -> dict[str, str]:
        """Signal id -> one letter per link index: the first letter of its ``LightState``
        (``r``ed, ``y``ellow, ``g``reen, ``o``ff)."""
        tls = self.session.api.trafficlight
        return {tid: "".join(s.value[0] for s in link_states_from_sumo(
            tls.getRedYellowGreenState(tid))) for tid in tls.getIDList()}
