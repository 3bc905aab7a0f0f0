"""The scenario dataclasses, the limits every value is checked against, and ScenarioError."""

from __future__ import annotations

import math
import re
from dataclasses import dataclass, replace
from pathlib import Path

NETWORK_SUFFIXES = (".xodr", ".net.xml")
NETWORK_ROOTS = {".xodr": "OpenDRIVE", ".net.xml": "net"}
LIGHT_STATES = ("red", "yellow", "green")
SEED_MAX = 2**31 - 1
"""SUMO's --seed is a signed 32-bit integer."""
RESERVED_ID = "ego"
RESERVED_PREFIX = "traffic_"
"""ids of the random vehicles"""
MAX_SPEED_KMH = 200.0
MAX_TIME_S = 86400.0
"""[s] longest duration, departure or light phase: a day of simulated time"""
MAX_COORDINATE = 1e6
"""[m] no network spans more"""
MAX_PEDESTRIAN_SPEED = 10.0
"""[m/s]"""
MAX_GOAL_TOLERANCE = 50.0
"""[m]"""
MAX_RANDOM_VEHICLES = 1000
MAX_RANDOM_PEDESTRIANS = 1000
MAX_SPAWN_DISTANCE = 1e4
"""[m]"""
MAX_FILE_BYTES = 1_000_000
MAX_NESTING = 8
"""tables and arrays inside each other; the format needs 4"""
# SUMO refuses these in ids (SUMOXMLDefinitions::isValidVehicleID).
ID_FORBIDDEN = frozenset(" \t\n\r|\\;,'\"<>&")
_LINE_BREAKS = re.compile(r"[\n\r\v\f\x1c-\x1e\x85\u2028\u2029]")


class ScenarioError(ValueError):
    """A scenario file is malformed or does not fit its network; always one line."""

    def __init__(self, message: str) -> None:
        super().__init__(_LINE_BREAKS.sub(lambda m: repr(m.group())[1:-1], message))


@dataclass(frozen=True)
class Point:
    x: float
    y: float


@dataclass(frozen=True)
class EgoSpec:
    start: Point
    goal: Point
    start_heading: float | None = None
    """[rad] in the scenario's frame; ``None`` lets the lane decide."""
    start_speed: float = 0.0
    """[m/s]"""


@dataclass(frozen=True)
class VehicleSpec:
    id: str
    start: Point
    goal: Point
    speed: float
    """Maximum (desired) speed [m/s]."""
    start_heading: float | None = None
    depart: float = 0.0
    """[s]"""
    lane_change: bool = True
    """Whether SUMO may change its lane on its own."""


@dataclass(frozen=True)
class TrafficSpec:
    count: int = 0
    spawn_min: float = 10.0
    """[m] from the ego's start"""
    spawn_max: float = 150.0
    seed: int | None = None
    """Overrides the scenario seed for traffic only."""
    pedestrians: int = 0
    """Random pedestrians on the sidewalks in the same spawn range (``sim.pedestrians``)."""


@dataclass(frozen=True)
class PedestrianSpec:
    id: str
    start: Point
    goal: Point
    speed: float = 1.2
    depart: float = 0.0


@dataclass(frozen=True)
class LightProgram:
    junction: str
    """``"ego"``: the first signalised junction on the ego's route; ``"route"``: every one on
    it; ``"all"``: every signal of the network (only with ``off``); else a SUMO tls id."""
    phases: tuple[tuple[str, float], ...] = ()
    """(state of the ego's signal, duration [s]); the last phase is held."""
    off: bool = False
    """Switch the signal off: the junction's own right-of-way rules apply."""


@dataclass(frozen=True)
class Scenario:
    name: str
    source: Path
    network: Path
    target_speed: float
    """[m/s]"""
    duration: float
    """[s] time limit of an episode"""
    ego: EgoSpec
    description: str = ""
    frame: str = "map"
    seed: int = 0
    vehicles: tuple[VehicleSpec, ...] = ()
    traffic: TrafficSpec = TrafficSpec()
    pedestrians: tuple[PedestrianSpec, ...] = ()
    lights: tuple[LightProgram, ...] = ()
    goal_tolerance: float = 3.0
    """[m] the goal counts as reached within this distance."""

    def error(self, field: str, problem: str) -> ScenarioError:
        return ScenarioError(f"{self.source.name}: {field}: {problem}")

    def in_map_frame(self, net_offset: tuple[float, float]) -> Scenario:
        """This scenario with every point and heading in the network's map frame.

        Points of a ``frame = "carla"`` file are in CARLA's left-handed world frame and are
        converted with the network's ``netOffset``; ``map`` points are returned unchanged.
        """
        if self.frame == "map":
            return self
        from udmc_sumo.maps.carla_frame import carla_to_map

        def pt(p: Point) -> Point:
            x, y, _ = carla_to_map(p.x, p.y, 0.0, net_offset)
            return Point(float(x), float(y))

        def hd(h: float | None) -> float | None:
            return None if h is None else float(carla_to_map(0.0, 0.0, math.degrees(h),
                                                             net_offset)[2])

        return replace(
            self,
            frame="map",
            ego=replace(self.ego, start=pt(self.ego.start), goal=pt(self.ego.goal),
                        start_heading=hd(self.ego.start_heading)),
            vehicles=tuple(replace(v, start=pt(v.start), goal=pt(v.goal),
                                   start_heading=hd(v.start_heading)) for v in self.vehicles),
            pedestrians=tuple(replace(p, start=pt(p.start), goal=pt(p.goal))
                              for p in self.pedestrians),
        )


