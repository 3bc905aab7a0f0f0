"""Time to collision with the ego's leader, the paper's "Dur. for TTC < 1.5 (s) (valid %)".

The leader is SUMO's ``vehicle.getLeader(ego)``: the nearest vehicle ahead on the ego's route,
also inside junctions (the authors' own lead-vehicle detector saw none there). Per step:

* a step is *valid* when the ego has a leader within ``leader_range_m`` (bumper gap);
* ``TTC = gap / (v_ego - v_leader)`` while the ego closes in (``v_ego > v_leader``), ``inf``
  while it does not, ``0`` once the bumpers touch; ``v_ego`` is the ego's longitudinal speed;
* ``ttc_alarm_s`` is the number of steps with ``TTC < ttc_threshold_s`` times the step length;
  ``ttc_valid_fraction`` is the number of valid steps over all steps.
"""

from __future__ import annotations

import math
from typing import Any

from udmc_sumo.facts import StepFacts
from udmc_sumo.metrics.config import MetricsConfig
from udmc_sumo.observation import Observation

_CLOSING_EPS = 1e-6
"""[m/s] slower closing than this is no closing (TTC would be astronomically large)."""


def time_to_collision(gap: float, v_ego: float, v_leader: float) -> float:
    """TTC [s] of a follower at speed ``v_ego`` behind a leader at ``v_leader`` with bumper gap
    ``gap`` [m]; ``inf`` when not closing in, 0 when already touching."""
    if gap <= 0.0:
        return 0.0
    closing = v_ego - v_leader
    return gap / closing if closing > _CLOSING_EPS else math.inf


class TtcMonitor:
    def __init__(self, dt: float, config: MetricsConfig) -> None:
        self.dt, self.config = dt, config
        self.steps = 0
        self.valid = 0
        self.alarms = 0
        self.min_ttc = math.inf

    def step(self, obs: Observation, facts: StepFacts) -> dict[str, Any]:
        self.steps += 1
        lead = facts.ego_leader
        if lead is None or lead[1] > self.config.leader_range_m:
            return {"leader_id": "", "leader_gap_m": math.nan, "leader_speed": math.nan,
                    "ttc_s": math.nan}
        leader_id, gap, v_lead = lead
        ttc = time_to_collision(gap, float(obs.ego[3]), v_lead)
        self.valid += 1
        if ttc < self.config.ttc_threshold_s:
            self.alarms += 1
        self.min_ttc = min(self.min_ttc, ttc)
        return {"leader_id": leader_id, "leader_gap_m": gap, "leader_speed": v_lead,
                "ttc_s": ttc}

    def summary(self) -> dict[str, Any]:
        return {
            "ttc_alarm_s": round(self.alarms * self.dt, 4),
            "ttc_valid_fraction": round(self.valid / self.steps, 6) if self.steps else None,
            "ttc_min_s": None if math.isinf(self.min_ttc) else round(self.min_ttc, 4),
        }
