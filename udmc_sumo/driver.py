"""The ``Driver`` protocol: every controller, UDMC or baseline, steps the same way."""

from __future__ import annotations

from dataclasses import dataclass, field
from enum import StrEnum
from typing import TYPE_CHECKING, Protocol

import numpy as np

from udmc_sumo.vehicle import VehicleParams

if TYPE_CHECKING:
    from udmc_sumo.maps.network import RoadNetwork
    from udmc_sumo.maps.routing import Route
    from udmc_sumo.observation import Observation


class EgoMode(StrEnum):
    """Who moves the ego in SUMO."""

    SUMO = "sumo"
    """SUMO's own car-following and lane-change models drive it (the reference autopilot)."""
    MOVED = "moved"
    """The Driver's control is integrated with the bicycle model and the ego is placed there."""


@dataclass(frozen=True)
class DriverContext:
    """What a Driver learns once, before the first step: the map, its own route and car, and
    the control period. Not the scenario: the other agents' scripted routes and goals are what
    a real car would not know, so a Driver sees them only through the Observations."""

    network: RoadNetwork
    route: Route
    dt: float
    """Control period, the one time step of the closed loop [s]."""
    vehicle: VehicleParams
    target_speed: float
    """[m/s]"""
    seed: int


@dataclass(frozen=True)
class SolverStats:
    """How one step's optimisation went (do-mpc's ``store_solver_stats``)."""

    status: str
    """The solver's own return status."""
    success: bool
    """The solver returned a usable solution; a step without one is a solver failure."""
    iterations: int
    solve_ms: float
    """Wall time of the solve (retries included) [ms]."""
    prep_ms: float
    """Wall time from the Observation to the filled parameters [ms]."""
    fallback: bool
    """The control came from the fallback (previous plan or braking), not from this solve."""


@dataclass(frozen=True)
class Command:
    """A Driver's answer for one step. Baselines fill what they have."""

    control: np.ndarray | None = None
    """``[a, delta]`` [m/s^2, rad]; ``None`` when SUMO drives the ego."""
    planned_states: np.ndarray | None = None
    """Planned ego states, shape (N+1, 6)."""
    predictions: dict[str, np.ndarray] = field(default_factory=dict)
    """Agent id -> predicted ``[x, y, yaw]`` rows used by the plan."""
    potentials: dict[str, float] = field(default_factory=dict)
    """Per-term cost values of the plan, by the names of ``control.cost.COST_TERMS``."""
    solver: SolverStats | None = None
    """``None`` for Drivers without a solver."""


class Driver(Protocol):
    name: str
    ego_mode: EgoMode

    def reset(self, context: DriverContext) -> None: ...

    def step(self, observation: Observation) -> Command: ...
