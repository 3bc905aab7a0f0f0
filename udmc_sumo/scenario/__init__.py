"""Scenarios: a TOML file -> validated, frozen dataclasses.

``model`` holds the dataclasses and the stated limits, ``reader`` the typed, checked access to the
TOML tree, ``loader`` the file format itself.

Every problem with a file is reported as one ``ScenarioError`` line naming the file, the field and
what is wrong, e.g. ``ml_acc.toml: ego.goal: expected [x, y] numbers, got 'north'``.
The file format is documented in ``scenarios/README.md``. Every number has a stated range (the
``Reader.number(..., low=, high=)`` calls in ``loader``, the limits in ``model``), so a value
that loads is one SUMO and the controller can work with; what depends on the network (start and
goal apart along the route, a start speed the lane allows, agents on lanes) is checked by route
planning before SUMO starts.
"""


from udmc_sumo.scenario.loader import builtin_scenarios, load_scenario, resolve_scenario
from udmc_sumo.scenario.model import (
    LIGHT_STATES,
    NETWORK_SUFFIXES,
    RESERVED_ID,
    SEED_MAX,
    EgoSpec,
    LightProgram,
    PedestrianSpec,
    Point,
    Scenario,
    ScenarioError,
    TrafficSpec,
    VehicleSpec,
)

__all__ = [
    "LIGHT_STATES", "NETWORK_SUFFIXES", "RESERVED_ID", "SEED_MAX", "EgoSpec", "LightProgram",
    "PedestrianSpec", "Point", "Scenario", "ScenarioError", "TrafficSpec", "VehicleSpec",
    "builtin_scenarios", "load_scenario", "resolve_scenario",
]
