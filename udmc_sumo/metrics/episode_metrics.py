"""All driving metrics of one episode: ``EpisodeMetrics.record`` each step, ``summary`` at the end.

Metrics observe and never steer: they read the Observation, the Driver's Command and SUMO's
``StepFacts`` of each step, return the raw per-step signals (merged into the episode's step row)
and keep what the summary needs. The rules of each metric are in its module's docstring:
``collisions``, ``rules``, ``impolite``, ``ttc``, ``comfort``, ``timing``.

Summary keys (counts are numbers of distinct events):

``collisions`` (and ``sumo_unconfirmed``: SUMO's reports the footprints did not confirm),
``rule_violations`` (with ``rule_violations_by_kind``: ``marking``, ``off_road``,
``wrong_way``, ``red_light``), ``impolite``, ``ttc_alarm_s``, ``ttc_valid_fraction``,
``ttc_min_s``, ``step_ms_mean``/``_std``/``_p50``/``_p99``/``_max``, ``solver_failures``,
``jerk_long_rms``/``_peak`` [m/s^3], ``accel_lat_rms``/``_peak`` and ``accel_long_rms``/``_peak``
[m/s^2], ``metric_steps``, and ``events``: every event as a dict with ``kind``, ``t``, ``t_end``,
``step``, ``other`` and kind-specific details, in time order. Undefined values (no steps) are
``None``, so that ``summary.json`` is strict JSON.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping
from typing import Any

from udmc_sumo.driver import Command
from udmc_sumo.facts import StepFacts
from udmc_sumo.maps.network import RoadNetwork
from udmc_sumo.maps.routing import Route
from udmc_sumo.metrics.collisions import CollisionMonitor
from udmc_sumo.metrics.comfort import ComfortMonitor
from udmc_sumo.metrics.config import MetricsConfig
from udmc_sumo.metrics.geometry import rectangle
from udmc_sumo.metrics.impolite import ImpoliteMonitor
from udmc_sumo.metrics.rules import RuleMonitor
from udmc_sumo.metrics.timing import TimingMonitor
from udmc_sumo.metrics.ttc import TtcMonitor
from udmc_sumo.observation import Observation
from udmc_sumo.vehicle import VehicleParams

DEFAULT_CONFIG = MetricsConfig()

RULE_KINDS = ("marking", "off_road", "wrong_way", "red_light")


def _json_safe(value: Any) -> Any:
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return value


class EpisodeMetrics:
    """Collects the metrics of one episode (one per run; not reusable)."""

    def __init__(self, network: RoadNetwork, route: Route, vehicle_params: VehicleParams,
                 dt: float, config: MetricsConfig = DEFAULT_CONFIG) -> None:
        if dt <= 0:
            raise ValueError(f"dt must be positive, got {dt}")
        self.vehicle, self.dt, self.config = vehicle_params, dt, config
        self.collisions = CollisionMonitor(dt, config)
        self.rules = RuleMonitor(network, route, vehicle_params, dt, config)
        self.impolite = ImpoliteMonitor(network, dt, config)
        self.ttc = TtcMonitor(dt, config)
        self.comfort = ComfortMonitor(dt)
        self.timing = TimingMonitor()
        self.steps = 0

    def record(self, obs: Observation, command: Command, facts: StepFacts,
               step_ms: float) -> dict[str, Any]:
        """Take one step into account; returns its raw signals for the per-step log."""
        self.steps += 1
        x, y, yaw = (float(v) for v in obs.ego[:3])
        ego = rectangle(x, y, yaw, self.vehicle.length, self.vehicle.width)
        row: dict[str, Any] = {"sumo_lane": facts.ego_lane_id,
                               "sumo_collision": ",".join(sorted(
                                   {c.other for c in facts.sumo_collisions}))}
        row.update(self.collisions.step(obs, facts, ego))
        row.update(self.rules.step(obs, facts))
        row.update(self.impolite.step(obs, facts, ego))
        row.update(self.ttc.step(obs, facts))
        row.update(self.comfort.step(obs.ego))
        row.update(self.timing.step(command, step_ms))
        return row

    def summary(self, sumo_collisions: Iterable[Mapping[str, Any]] = ()) -> dict[str, Any]:
        """The summary keys (module docstring). ``sumo_collisions`` are the episode loop's own
        records of SUMO collisions (``t``, ``other``, ``other_type``, ``kind``), which include
        the last simulation step."""
        self.collisions.add_sumo_reports(sumo_collisions)
        rule_events = self.rules.events
        by_kind = {k: sum(e.kind == k for e in rule_events) for k in RULE_KINDS}
        events = [*self.collisions.tracker.events, *self.collisions.unconfirmed.events,
                  *rule_events, *self.impolite.tracker.events]
        events.sort(key=lambda e: (e.t, e.kind, e.other))
        out: dict[str, Any] = {
            "collisions": len(self.collisions.tracker),
            "sumo_unconfirmed": len(self.collisions.unconfirmed),
            "rule_violations": len(rule_events),
            "rule_violations_by_kind": by_kind,
            "impolite": len(self.impolite.tracker),
            **self.ttc.summary(),
            **self.timing.summary(),
            **self.comfort.summary(),
            "metric_steps": self.steps,
            "events": [{k: _json_safe(v) for k, v in e.as_dict().items()} for e in events],
        }
        return {k: _json_safe(v) for k, v in out.items()}
