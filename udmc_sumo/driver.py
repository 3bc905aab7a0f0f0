"""The ``Driver`` protocol: every controller, UDMC or baseline, steps the same way."""

from __future__ import annotations

from dataclasses import dataclass, field
from enum import StrEnum
from typing import TYPE_CHECKING, Any, Protocol

import numpy as np

from udmc_sumo.vehicle import VehicleParams

if TYPE_CHECKING:
    from udmc_sumo.maps.network import RoadNetwork, Route
    from udmc_sumo.observation import Observation
    from udmc_sumo.scenario import Scenario


class EgoMode(StrEnum):
    """Who moves the ego in SUMO."""

    SUMO = "sumo"
    """SUMO's own car-following and lane-change models drive it (the reference autopilot)."""
    MOVED = "moved"
    """The Driver's control is integrated with the bicycle model and the ego is placed there."""


@dataclass(frozen=True)
class DriverContext:
    """What a Driver learns once, before the first step."""

    scenario: Scenario
    network: RoadNetwork
    route: Route
    dt: float
    vehicle: VehicleParams
    target_speed: float
    """[m/s]"""
    seed: int


@dataclass
class Command:
    """A Driver's answer for one step. Baselines fill what they have."""

    control: np.ndarray | None = None
    """``[a, delta]`` [m/s^2, rad]; ``None`` when SUMO drives the ego."""
    planned_states: np.ndarray | None = None
    """Planned ego states, shape (N+1, 6)."""
    predictions: dict[str, np.ndarray] = field(default_factory=dict)
    """Agent id -> predicted ``[x, y, yaw]`` rows used by the plan."""
    potentials: dict[str, float] = field(default_factory=dict)
    """Per-term cost values (``F_NR``, ``F_VE``, ...)."""
    solver: dict[str, Any] = field(default_factory=dict)
    """Solver statistics: ``status``, ``success``, ``iterations``, ``solve_ms``."""


class Driver(Protocol):
    name: str
    ego_mode: EgoMode

    def reset(self, context: DriverContext) -> None: ...

    def step(self, observation: Observation) -> Command: ...
