"""The collision monitor's per-step row: the nearest clearance per kind of agent and the
agents in contact."""

from __future__ import annotations

import math

import numpy as np
import pytest

from udmc_sumo.facts import StepFacts
from udmc_sumo.metrics.collisions import CollisionMonitor
from udmc_sumo.metrics.config import MetricsConfig
from udmc_sumo.metrics.geometry import rectangle
from udmc_sumo.observation import HISTORY_LEN, Agent, AgentKind, Observation

DT = 0.05


def _agent(ident: str, x: float, y: float, kind: AgentKind = AgentKind.VEHICLE) -> Agent:
    length, width = (5.0, 1.8) if kind is AgentKind.VEHICLE else (0.5, 0.5)
    row = np.array([x, y, 0.0, 0.0, 0.0])
    return Agent(id=ident, kind=kind, pose=row[:3].copy(), velocity=row[3:].copy(), speed=0.0,
                 accel=0.0, length=length, width=width,
                 history=np.repeat(row[None], HISTORY_LEN, axis=0))


def _row(agents: tuple[Agent, ...]) -> dict:
    monitor = CollisionMonitor(DT, MetricsConfig())
    obs = Observation(step=0, time=0.0, ego=np.zeros(6), agents=agents)
    return monitor.step(obs, StepFacts(), rectangle(0.0, 0.0, 0.0, 5.0, 2.0))


def test_clearance_is_the_nearest_of_each_kind() -> None:
    # The ego spans x in [-2.5, 2.5], y in [-1, 1].
    row = _row((_agent("far", 20.0, 0.0), _agent("near", 10.0, 0.0),
                _agent("p", 0.0, 4.0, AgentKind.PERSON), _agent("beside", 0.0, -8.0),
                _agent("q", 0.0, -9.0, AgentKind.PERSON)))
    assert row["clearance_vehicle_m"] == pytest.approx(10.0 - 2.5 - 2.5)
    assert row["clearance_person_m"] == pytest.approx(4.0 - 0.25 - 1.0)
    assert row["contacts"] == ""


def test_without_an_agent_of_a_kind_its_clearance_is_nan() -> None:
    row = _row((_agent("near", 10.0, 0.0),))
    assert math.isnan(row["clearance_person_m"])
    assert math.isnan(_row(())["clearance_vehicle_m"])


def test_overlapping_agents_are_contacts_at_zero_clearance() -> None:
    row = _row((_agent("b", 3.0, 0.0), _agent("far", 30.0, 0.0),
                _agent("a", -1.0, 1.2, AgentKind.PERSON)))
    assert row["contacts"] == "a,b"
    assert row["clearance_vehicle_m"] == 0.0 and row["clearance_person_m"] == 0.0
