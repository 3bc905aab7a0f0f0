"""Impolite behaviour (the paper's IB): surrounding vehicles braking hard because of the ego.

The paper counts "any sudden braking of a surrounding vehicle resulting from the motion of the
AV". The exact rule here: an observed vehicle V brakes hard because of the ego at a step when

1. V's longitudinal acceleration (SUMO's, as in the Observation) is below
   ``-impolite_decel_mps2`` (default -3 m/s^2), and
2. the ego is directly ahead of V, within ``impolite_range_m`` (default 30 m) of V's front bumper,
   either
   a. as SUMO's leader of V (``vehicle.getLeader(V)`` is the ego; it follows V's route, also
      through junctions), cause ``leader``, or
   b. by occupying V's lane: V is on a normal lane (not inside a junction, where crossing paths
      are right-of-way conflicts, not merges) and a corner of the ego's footprint lies on that
      lane (within its width and ends), ahead of V's centre and at most ``impolite_range_m``
      beyond V's front bumper (a cut-in that SUMO has not yet mapped onto V's lane), cause
      ``cut_in``;
3. and nothing nearer explains the braking: V's own SUMO leader is not another vehicle closer
   than the ego, and no red or yellow signal on V's way is closer than the ego.

Consecutive such steps of the same V are one event (gaps up to ``event_merge_s`` included); an
event records the time, V's id, the cause, the peak deceleration and the smallest gap.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from udmc_sumo.facts import StepFacts
from udmc_sumo.maps.network import RoadNetwork
from udmc_sumo.metrics.config import MetricsConfig
from udmc_sumo.metrics.events import Detail, EventTracker
from udmc_sumo.observation import Agent, Observation


def _peak(old: Detail, new: Detail) -> Detail:
    merged = dict(old)
    merged["peak_decel_mps2"] = max(old["peak_decel_mps2"], new["peak_decel_mps2"])
    merged["min_gap_m"] = min(old["min_gap_m"], new["min_gap_m"])
    return merged


class ImpoliteMonitor:
    def __init__(self, network: RoadNetwork, dt: float, config: MetricsConfig) -> None:
        self.network, self.config = network, config
        self.tracker = EventTracker("impolite", dt, config.event_merge_s, _peak)

    def cause(self, agent: Agent, facts: StepFacts, ego_corners: np.ndarray
              ) -> tuple[str, float] | None:
        """``(cause, gap [m])`` if the ego is what ``agent`` brakes for (rule 2 and 3), else None.
        """
        reach = self.config.impolite_range_m
        lead = facts.leader_of.get(agent.id)
        found: tuple[str, float] | None = None
        if lead is not None and lead[0] == facts.ego_id and lead[1] <= reach:
            found = ("leader", lead[1])
        else:
            gap = self._gap_in_lane(agent, ego_corners)
            if gap is not None and gap <= reach:
                found = ("cut_in", gap)
            if found is not None and lead is not None and lead[1] < found[1]:
                return None  # another vehicle is nearer: V brakes for that one
        if found is None:
            return None
        stop = facts.signal_stop_of.get(agent.id)
        if stop is not None and stop < found[1]:
            return None  # V stops for a light before it would reach the ego
        return found

    def _gap_in_lane(self, agent: Agent, ego_corners: np.ndarray) -> float | None:
        lane = self.network.lanes.get(agent.lane_id)
        if lane is None or lane.is_internal:
            # Inside junctions crossing paths are right-of-way conflicts, not lane merges: there
            # only SUMO's leader relation counts.
            return None
        s_v, _ = lane.local_coordinates(agent.pose[:2])
        s, r = lane.local_coordinates_many(ego_corners)
        # Only the lane's own extent: its frame extrapolates beyond the ends, into junctions.
        in_lane = (np.abs(r) <= 0.5 * lane.width) & (s > s_v) & (s <= lane.length)
        if not in_lane.any():
            return None
        return max(0.0, float(s[in_lane].min() - (s_v + 0.5 * agent.length)))

    def step(self, obs: Observation, facts: StepFacts, ego_corners: np.ndarray
             ) -> dict[str, Any]:
        active: dict[Any, Detail] = {}
        for agent in obs.vehicles():
            if agent.accel >= -self.config.impolite_decel_mps2:
                continue
            found = self.cause(agent, facts, ego_corners)
            if found is not None:
                active[agent.id] = {"cause": found[0],
                                    "peak_decel_mps2": round(-agent.accel, 3),
                                    "min_gap_m": round(found[1], 3)}
        self.tracker.update(obs.time, obs.step, active)
        return {"impolite_ids": ",".join(sorted(active))}
