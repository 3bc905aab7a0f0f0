"""What the metrics need from SUMO beyond the ``Observation``: the ``StepFacts`` contract.

Plain data, no libsumo. ``udmc_sumo.sim.facts.collect_facts`` fills a ``StepFacts`` once per
control step, right after the Observation of the same step; the metrics read only these two (and
the Driver's ``Command``). It sits beside ``observation.py`` so that ``sim/`` (which writes it)
and ``metrics/`` (which reads it) both import it and neither imports the other.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from types import MappingProxyType
from typing import NamedTuple

from udmc_sumo.observation import LightState

DEFAULT_LEADER_RANGE = 45.0
"""Look-ahead for the ego's leader [m]: the authors' lead-vehicle detection range
(``_vehicle_obstacle_detected(..., 45 m)``), which decides the paper's TTC "valid %"."""

DEFAULT_CAUSE_RANGE = 50.0
"""Look-ahead for the leaders of the surrounding vehicles [m] (the observation radius)."""


class SumoContact(NamedTuple):
    """One collision SUMO reported for the ego in the simulation step that led here."""

    other: str
    other_type: str
    """SUMO's vehicle type (or person type) of the other party."""
    kind: str
    """SUMO's collision type (``collision``, ``frontal``, ``side``, ``crossing``, ...)."""
    lane: str


def _frozen(d: Mapping | None) -> Mapping:
    return MappingProxyType(dict(d or {}))


@dataclass(frozen=True)
class StepFacts:
    """SUMO's view of one step, as far as the Observation does not carry it."""

    ego_id: str = "ego"
    """SUMO's id of the ego, as other vehicles' ``leader_of`` name it."""
    ego_lane_id: str = ""
    """The lane SUMO has the ego on (for a moved ego: the one ``moveToXY`` mapped it to)."""
    ego_leader: tuple[str, float, float] | None = None
    """``(id, bumper gap [m], leader speed [m/s])`` of the vehicle ahead on the ego's route
    (``vehicle.getLeader``, which follows the route through junctions); ``None`` if none."""
    leader_of: Mapping[str, tuple[str, float]] = field(default_factory=dict)
    """Surrounding vehicle id -> ``(its leader's id, bumper gap [m])`` for the observed vehicles
    that have a leader."""
    signal_stop_of: Mapping[str, float] = field(default_factory=dict)
    """Surrounding vehicle id -> distance [m] from its front to the next stop line whose signal
    is not green (red or yellow), for observed vehicles that are slowing down; a reason to brake
    that is not the ego."""
    sumo_collisions: tuple[SumoContact, ...] = ()
    tls_states: Mapping[str, tuple[LightState, ...]] = field(default_factory=dict)
    """Traffic light id -> what it shows each of its links, indexed by link index."""

    def __post_init__(self) -> None:
        # Facts are shared read-only between the metric modules.
        for name in ("leader_of", "signal_stop_of", "tls_states"):
            object.__setattr__(self, name, _frozen(getattr(self, name)))
