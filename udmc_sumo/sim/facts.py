"""SUMO facts for the metrics (``udmc_sumo.facts.StepFacts``), read once per step.

Kept cheap: only the vehicles already in the Observation (within its radius) are queried, with
one ``getLeader`` each, and ``getNextTLS`` only for those that are slowing down.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

from udmc_sumo.facts import (
    DEFAULT_CAUSE_RANGE,
    DEFAULT_LEADER_RANGE,
    StepFacts,
    SumoContact,
)
from udmc_sumo.observation import LightState
from udmc_sumo.sim.convert import light_state_from_sumo, link_states_from_sumo
from udmc_sumo.sim.ego import EGO_ID
from udmc_sumo.sim.ego_shadow import SHADOW_ID

if TYPE_CHECKING:
    from udmc_sumo.observation import Observation
    from udmc_sumo.sim.session import SumoSession


def _leader(api: Any, vid: str, dist: float) -> tuple[str, float] | None:
    """(leader id, bumper gap) or None. SUMO's gap excludes the follower's minGap: add it back."""
    found = api.vehicle.getLeader(vid, dist)
    if not found or not found[0]:
        return None
    # The ego's shadow (sim.ego_shadow) is the ego, on the other lane it straddles.
    leader = EGO_ID if found[0] == SHADOW_ID else found[0]
    return leader, float(found[1]) + float(api.vehicle.getMinGap(vid))


def collect_facts(session: SumoSession, observation: Observation, *,
                  leader_range: float = DEFAULT_LEADER_RANGE,
                  cause_range: float = DEFAULT_CAUSE_RANGE) -> StepFacts:
    """What SUMO knows at ``observation``'s step that the Observation does not carry.

    ``leader_range`` is the look-ahead for the ego's leader, ``cause_range`` that for the
    leaders of the observed vehicles [m].
    """
    api = session.api
    ego_leader = None
    lead = _leader(api, EGO_ID, leader_range)
    if lead is not None:
        ego_leader = (lead[0], lead[1], float(api.vehicle.getSpeed(lead[0])))
    leader_of: dict[str, tuple[str, float]] = {}
    signal_stop_of: dict[str, float] = {}
    for agent in observation.vehicles():
        found = _leader(api, agent.id, cause_range)
        if found is not None:
            leader_of[agent.id] = found
        if agent.accel < 0.0:
            for _tls, _link, dist, state in api.vehicle.getNextTLS(agent.id):
                if light_state_from_sumo(state) in (LightState.RED, LightState.YELLOW):
                    signal_stop_of[agent.id] = float(dist)
                    break
    contacts = []
    for c in api.simulation.getCollisions():
        if EGO_ID in (c.collider, c.victim) and SHADOW_ID not in (c.collider, c.victim):
            ego_first = c.collider == EGO_ID
            contacts.append(SumoContact(
                other=c.victim if ego_first else c.collider,
                other_type=c.victimType if ego_first else c.colliderType,
                kind=c.type, lane=c.lane))
    tls = api.trafficlight
    return StepFacts(
        ego_id=EGO_ID,
        ego_lane_id=api.vehicle.getLaneID(EGO_ID),
        ego_leader=ego_leader,
        leader_of=leader_of,
        signal_stop_of=signal_stop_of,
        sumo_collisions=tuple(contacts),
        tls_states={tid: link_states_from_sumo(tls.getRedYellowGreenState(tid))
                    for tid in tls.getIDList()},
    )
