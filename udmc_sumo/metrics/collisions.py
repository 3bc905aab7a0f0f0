"""Collisions (the paper's Col.): distinct contact events between the ego and another agent.

The ego is in contact with an agent at a step when their footprints overlap with positive depth
(``geometry.overlaps``: the ego's ``length x width`` rectangle at its centre and heading against
the agent's rectangle, vehicles and persons alike), or when SUMO reports a collision between the
two for the simulation step that led to this one and their footprints are at most
``sumo_confirm_m`` apart. SUMO's check is lane-based and misses contacts between lanes; and it
outlines the moved ego along the lane it is mapped to, not at its pose, so in a junction or
across lanes it reported contacts where the footprints were 0.4 to 1.6 m apart (seed-1500 and
seed-1234 benchmark routes). Such a report is kept as a ``sumo_unconfirmed`` event, not counted.
Contact with the same agent that lasts many steps, or resumes within ``event_merge_s``, is one
event; each event records the other's id and kind, when it began and ended, and which sources
saw it (``geometry``, ``sumo``).
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping
from typing import Any

import numpy as np

from udmc_sumo.facts import StepFacts
from udmc_sumo.metrics.config import MetricsConfig
from udmc_sumo.metrics.events import Detail, EventTracker
from udmc_sumo.metrics.geometry import distances, overlaps, rectangles
from udmc_sumo.observation import AgentKind, Observation

LEVEL_M = 3.0
"""Agents whose lane is this much higher or lower than the ego's are on another level [m]."""


def _merge_sources(old: Detail, new: Detail) -> Detail:
    merged = dict(old)
    merged["sources"] = sorted(set(old["sources"]) | set(new["sources"]))
    for key in ("sumo_kind", "other_type"):
        if not merged.get(key) and new.get(key):
            merged[key] = new[key]
    return merged


class CollisionMonitor:
    def __init__(self, dt: float, config: MetricsConfig) -> None:
        self.dt = dt
        self.tracker = EventTracker("collision", dt, config.event_merge_s, _merge_sources)
        self.unconfirmed = EventTracker("sumo_unconfirmed", dt, config.event_merge_s,
                                        _merge_sources)
        self.confirm_m = config.sumo_confirm_m
        self._sumo_seen: set[tuple[str, float]] = set()

    def step(self, obs: Observation, facts: StepFacts, ego_corners: np.ndarray
             ) -> dict[str, Any]:
        agents = obs.agents
        active: dict[Any, Detail] = {}
        row: dict[str, Any] = {"clearance_vehicle_m": math.nan, "clearance_person_m": math.nan}
        gap_of: dict[str, float] = {}
        if agents:
            corners = rectangles(np.array([a.pose for a in agents]),
                                 np.array([a.length for a in agents]),
                                 np.array([a.width for a in agents]))
            # Footprints overlap in the map's plane; on a bridge over a road (Town04's roads 39
            # and 47, 11 m apart) the cars below are not touching the ego.
            level = np.abs(np.array([a.z for a in agents]) - obs.ego_z) < LEVEL_M
            hit = overlaps(ego_corners, corners) & level
            gap = np.where(level, distances(ego_corners, corners, hit), np.inf)
            vehicle = np.array([a.kind is AgentKind.VEHICLE for a in agents])
            for key, mask in (("clearance_vehicle_m", vehicle), ("clearance_person_m", ~vehicle)):
                if mask.any():
                    row[key] = float(gap[mask].min())
            gap_of = {a.id: float(g) for a, g in zip(agents, gap, strict=True)}
            for i in np.flatnonzero(hit):
                a = agents[i]
                active[a.id] = {"other_kind": a.kind.value, "sources": ["geometry"]}
        # The log's "contacts" are the geometric ones only: SUMO goes on re-reporting (same
        # position, every step) a collision of a moved ego that has driven through the other car.
        row["contacts"] = ",".join(sorted(active))
        kinds = {a.id: a.kind.value for a in agents}
        unconfirmed: dict[Any, Detail] = {}
        for c in facts.sumo_collisions:
            self._sumo_seen.add((c.other, round(obs.time, 3)))
            if gap_of.get(c.other, 0.0) > self.confirm_m:
                unconfirmed[c.other] = {"other_kind": kinds.get(c.other, ""), "sources": ["sumo"],
                                        "sumo_kind": c.kind, "other_type": c.other_type,
                                        "gap_m": round(gap_of[c.other], 3)}
                continue
            d = active.setdefault(c.other, {"other_kind": kinds.get(c.other, ""), "sources": []})
            d["sources"] = sorted({*d["sources"], "sumo"})
            d["sumo_kind"], d["other_type"] = c.kind, c.other_type
        self.tracker.update(obs.time, obs.step, active)
        self.unconfirmed.update(obs.time, obs.step, unconfirmed)
        return row

    def add_sumo_reports(self, reports: Iterable[Mapping[str, Any]]) -> None:
        """SUMO collisions collected by the episode loop (``t``, ``other``, ``other_type``,
        ``kind``); those already seen through the facts are skipped. The loop's record covers
        the last simulation step, after which no facts were collected."""
        for rep in sorted(reports, key=lambda r: float(r["t"])):
            t = float(rep["t"])
            if (rep["other"], round(t, 3)) in self._sumo_seen:
                continue
            self._sumo_seen.add((rep["other"], round(t, 3)))
            # No footprints for this step: a report goes on as the report before it did.
            tracker = self.unconfirmed if self.unconfirmed.open_event(rep["other"], t) \
                else self.tracker
            tracker.update(t, round(t / self.dt), {rep["other"]: {
                "other_kind": "", "sources": ["sumo"], "sumo_kind": rep.get("kind", ""),
                "other_type": rep.get("other_type", "")}})
