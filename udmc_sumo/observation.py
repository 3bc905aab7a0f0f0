"""What the simulation tells a Driver each step: the ``Observation`` contract.

Frozen dataclasses of NumPy arrays in SI units, right-handed map frame (the OpenDRIVE frame of the
network), yaw in radians counter-clockwise from +x, positions at the vehicle's centre. SUMO's own
conventions (degrees clockwise from north, front-bumper positions) are converted in ``sim/`` and
nowhere else.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from enum import StrEnum

import numpy as np

HISTORY_LEN = 15
"""Past states kept per agent (the paper's IGPR input: 15 states at 20 Hz)."""

AGENT_STATE = ("x", "y", "yaw", "vx", "vy")
"""Columns of an agent's history row; ``vx``/``vy`` are world-frame velocity components."""


class AgentKind(StrEnum):
    VEHICLE = "vehicle"
    PERSON = "person"


class LightState(StrEnum):
    """What a signal shows one link (``sim.convert.link_states_from_sumo`` decodes SUMO's)."""

    RED = "red"
    """Stop; also red-yellow, which comes before green."""
    YELLOW = "yellow"
    GREEN = "green"
    """Go, with or without priority over the links in conflict."""
    OFF = "off"
    """No signal: the junction's own right of way applies."""


@dataclass(frozen=True)
class Agent:
    """A surrounding vehicle or person near the ego."""

    id: str
    kind: AgentKind
    pose: np.ndarray
    """``[x, y, yaw]`` of the centre [m, m, rad]."""
    velocity: np.ndarray
    """World-frame ``[vx, vy]`` [m/s]."""
    speed: float
    """Speed along its heading [m/s]."""
    accel: float
    """Longitudinal acceleration as SUMO reports it [m/s^2]."""
    length: float
    width: float
    history: np.ndarray
    """Last ``HISTORY_LEN`` rows of ``AGENT_STATE``, oldest first, the current state last;
    front-padded with the oldest known row while the agent is new."""
    lane_id: str = ""
    z: float = 0.0
    """Height of its lane under it [m] (0 on a flat network)."""


@dataclass(frozen=True)
class TrafficLight:
    """A signal on the ego's path ahead."""

    tls_id: str
    link_index: int
    state: LightState
    distance: float
    """Distance along the route from the ego's front to the stop line [m]."""
    stop_line: np.ndarray
    """``[x, y, heading]`` of the stop line's centre on the ego's approach lane."""
    link_states: tuple[LightState, ...] = ()
    """What this traffic light shows each of its links, indexed by link index: what the other
    approaches are shown, e.g. whether oncoming traffic has green."""


@dataclass(frozen=True)
class LaneContext:
    """Where the ego is on the road network."""

    lane_id: str
    edge_id: str
    lane_index: int
    s: float
    """Arc length of the ego's centre along its lane [m]."""
    offset: float
    """Signed lateral offset of the ego's centre from the lane centreline, left positive [m]."""
    left_crossable: bool
    right_crossable: bool
    left_lane_id: str | None
    right_lane_id: str | None
    in_junction: bool


@dataclass(frozen=True)
class Observation:
    """Everything a Driver may use at one control step."""

    step: int
    time: float
    """Simulation time [s] (``step * dt``)."""
    ego: np.ndarray
    """Ego state ``[x, y, yaw, vx, vy, omega]`` with body-frame velocities
    [m, m, rad, m/s, m/s, rad/s]."""
    agents: tuple[Agent, ...] = ()
    far_vehicles: tuple[Agent, ...] = ()
    """Vehicles beyond the observation radius, out to ``ObserverConfig.far_radius``, nearest
    first, for the Driver's rules that look farther ahead in time than the fields do (who has
    right of way at a junction); the fields, the predictor and the metrics see ``agents``."""
    lights: tuple[TrafficLight, ...] = ()
    lane: LaneContext | None = None
    route_progress: float = 0.0
    """Distance driven along the route from the start [m]."""
    distance_to_goal: float = float("inf")
    """Remaining distance along the route to the goal [m]."""
    extras: dict[str, float] = field(default_factory=dict)
    ego_z: float = 0.0
    """Height of the ego's lane under it [m]: on a bridge, the cars on the road below are not
    in its way (``metrics.collisions``)."""

    def vehicles(self) -> tuple[Agent, ...]:
        return tuple(a for a in self.agents if a.kind is AgentKind.VEHICLE)

    def persons(self) -> tuple[Agent, ...]:
        return tuple(a for a in self.agents if a.kind is AgentKind.PERSON)
