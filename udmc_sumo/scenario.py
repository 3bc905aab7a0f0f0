"""Scenarios: a TOML file -> validated, frozen dataclasses.

Every problem with a file is reported as one ``ScenarioError`` line naming the file, the field and
what is wrong, e.g. ``ml_acc.toml: ego.goal: expected [x, y] numbers, got 'north'``.
The file format is documented in ``scenarios/README.md``.
"""

from __future__ import annotations

import math
import tomllib
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

from udmc_sumo.resources import builtin_dir, data_dirs

NETWORK_SUFFIXES = (".xodr", ".net.xml")
LIGHT_STATES = ("red", "yellow", "green")


class ScenarioError(ValueError):
    """A scenario file is malformed or does not fit its network."""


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


# ----------------------------------------------------------------------------------------------
class _Reader:
    """Typed access to a TOML table with errors that name the file and the dotted field."""

    def __init__(self, source: Path, table: dict[str, Any], prefix: str = "") -> None:
        self.source, self.table, self.prefix = source, table, prefix
        self.used: set[str] = set()

    def fail(self, key: str, problem: str) -> ScenarioError:
        return ScenarioError(f"{self.source.name}: {self.prefix}{key}: {problem}")

    def _get(self, key: str, required: bool) -> Any:
        self.used.add(key)
        if key not in self.table:
            if required:
                raise self.fail(key, "missing required field")
            return None
        return self.table[key]

    def number(self, key: str, default: float | None = None, *, positive: bool = False,
               min_value: float | None = None) -> float:
        value = self._get(key, default is None)
        if value is None:
            return float(default)  # type: ignore[arg-type]
        if (isinstance(value, bool) or not isinstance(value, int | float)
                or not math.isfinite(value)):
            raise self.fail(key, f"expected a number, got {value!r}")
        if positive and value <= 0:
            raise self.fail(key, f"must be positive, got {value!r}")
        if min_value is not None and value < min_value:
            raise self.fail(key, f"must be at least {min_value}, got {value!r}")
        return float(value)

    def integer(self, key: str, default: int | None = None, *, min_value: int = 0) -> int:
        value = self._get(key, default is None)
        if value is None:
            return int(default)  # type: ignore[arg-type]
        if isinstance(value, bool) or not isinstance(value, int):
            raise self.fail(key, f"expected an integer, got {value!r}")
        if value < min_value:
            raise self.fail(key, f"must be at least {min_value}, got {value!r}")
        return value

    def string(self, key: str, default: str | None = None) -> str:
        value = self._get(key, default is None)
        if value is None:
            return str(default)
        if not isinstance(value, str) or not value:
            raise self.fail(key, f"expected a non-empty string, got {value!r}")
        return value

    def boolean(self, key: str, default: bool) -> bool:
        value = self._get(key, False)
        if value is None:
            return default
        if not isinstance(value, bool):
            raise self.fail(key, f"expected true or false, got {value!r}")
        return value

    def point(self, key: str) -> Point:
        value = self._get(key, True)
        if (
            not isinstance(value, list)
            or len(value) != 2
            or not all(isinstance(v, int | float) and not isinstance(v, bool) for v in value)
        ):
            raise self.fail(key, f"expected [x, y] numbers, got {value!r}")
        return Point(float(value[0]), float(value[1]))

    def table_(self, key: str) -> _Reader | None:
        value = self._get(key, False)
        if value is None:
            return None
        if not isinstance(value, dict):
            raise self.fail(key, f"expected a table, got {value!r}")
        return _Reader(self.source, value, f"{self.prefix}{key}.")

    def tables(self, key: str) -> list[_Reader]:
        value = self._get(key, False)
        if value is None:
            return []
        if not isinstance(value, list) or not all(isinstance(v, dict) for v in value):
            raise self.fail(key, "expected an array of tables ([[" + key + "]])")
        return [_Reader(self.source, v, f"{self.prefix}{key}[{i}].") for i, v in enumerate(value)]

    def done(self) -> None:
        unknown = sorted(set(self.table) - self.used)
        if unknown:
            raise self.fail(unknown[0], "unknown field (misspelt?)")


# ----------------------------------------------------------------------------------------------
def builtin_scenarios() -> dict[str, Path]:
    """Built-in scenario name -> file."""
    return {p.stem: p for p in sorted(builtin_dir("scenarios").glob("*.toml"))}


def resolve_scenario(name_or_path: str) -> Path:
    """A built-in scenario name or a path to a TOML file."""
    builtin = builtin_scenarios()
    if name_or_path in builtin:
        return builtin[name_or_path]
    path = Path(name_or_path)
    if path.suffix == ".toml" and path.is_file():
        return path
    known = ", ".join(builtin)
    raise ScenarioError(f"unknown scenario '{name_or_path}' (built-in: {known}; or a .toml path)")


def _resolve_network(value: str, source: Path, reader: _Reader, override: Path | None) -> Path:
    if override is not None:
        if not override.is_file():
            raise ScenarioError(f"network file not found: {override}")
        return override
    builtin = builtin_dir("networks") / f"{value}.xodr"
    if "/" not in value and builtin.is_file():
        return builtin
    if not value.endswith(NETWORK_SUFFIXES):
        names = ", ".join(sorted(p.stem for p in builtin_dir("networks").glob("*.xodr")))
        raise reader.fail("network", f"unknown network '{value}' (built-in: {names}; or a path "
                                     "to a .xodr or .net.xml file)")
    candidates = [Path(value)] if Path(value).is_absolute() else [
        source.parent / value, *(d / value for d in data_dirs())
    ]
    for candidate in candidates:
        if candidate.is_file():
            return candidate
    raise reader.fail("network", f"file '{value}' not found (looked in "
                                 f"{', '.join(str(c.parent) for c in candidates)}); "
                                 "pass --map PATH to give it")


def load_scenario(name_or_path: str | Path, network_override: Path | None = None) -> Scenario:
    """Read and validate a scenario; ``network_override`` replaces its network file."""
    source = resolve_scenario(str(name_or_path))
    try:
        raw = tomllib.loads(source.read_text(encoding="utf-8"))
    except tomllib.TOMLDecodeError as exc:
        raise ScenarioError(f"{source.name}: not valid TOML: {exc}") from None
    r = _Reader(source, raw)
    frame = r.string("frame", "map")
    if frame not in ("map", "carla"):
        raise r.fail("frame", f"expected 'map' or 'carla', got {frame!r}")

    def heading(t: _Reader, key: str) -> float | None:
        if key not in t.table:
            t.used.add(key)
            return None
        return math.radians(t.number(key))

    ego_r = r.table_("ego")
    if ego_r is None:
        raise r.fail("ego", "missing required table [ego]")
    ego = EgoSpec(
        start=ego_r.point("start"),
        goal=ego_r.point("goal"),
        start_heading=heading(ego_r, "start_heading_deg"),
        start_speed=ego_r.number("start_speed_kmh", 0.0, min_value=0.0) / 3.6,
    )
    ego_r.done()

    vehicles = []
    for t in r.tables("vehicles"):
        vehicles.append(VehicleSpec(
            id=t.string("id"), start=t.point("start"), goal=t.point("goal"),
            speed=t.number("speed_kmh", positive=True) / 3.6,
            start_heading=heading(t, "start_heading_deg"),
            depart=t.number("depart_s", 0.0, min_value=0.0),
            lane_change=t.boolean("lane_change", True),
        ))
        t.done()
    _unique_ids(r, "vehicles", [v.id for v in vehicles])

    traffic = TrafficSpec()
    tr = r.table_("traffic")
    if tr is not None:
        dist = tr._get("spawn_distance_m", False)
        lo, hi = 10.0, 150.0
        if dist is not None:
            if (not isinstance(dist, list) or len(dist) != 2
                    or not all(isinstance(v, int | float) and not isinstance(v, bool) for v in dist)
                    or not 0 <= dist[0] < dist[1]):
                raise tr.fail("spawn_distance_m", f"expected [min, max] with 0 <= min < max, "
                                                  f"got {dist!r}")
            lo, hi = float(dist[0]), float(dist[1])
        seed = tr.integer("seed", -1, min_value=0) if "seed" in tr.table else None
        traffic = TrafficSpec(count=tr.integer("count", 0), spawn_min=lo, spawn_max=hi, seed=seed)
        tr.done()

    pedestrians = []
    for t in r.tables("pedestrians"):
        pedestrians.append(PedestrianSpec(
            id=t.string("id"), start=t.point("start"), goal=t.point("goal"),
            speed=t.number("speed", 1.2, positive=True), depart=t.number("depart_s", 0.0,
                                                                            min_value=0.0),
        ))
        t.done()
    _unique_ids(r, "pedestrians", [p.id for p in pedestrians])

    lights = []
    for t in r.tables("lights"):
        junction = t.string("junction", "ego")
        if t.boolean("off", False):
            if "phases" in t.table:
                raise t.fail("phases", "give either phases or off = true, not both")
            lights.append(LightProgram(junction=junction, off=True))
            t.done()
            continue
        if junction == "all":
            raise t.fail("junction", "'all' only goes with off = true")
        phases_raw = t._get("phases", True)
        phases: list[tuple[str, float]] = []
        if not isinstance(phases_raw, list) or not phases_raw:
            raise t.fail("phases", "expected a list of [state, duration_s] pairs")
        for i, ph in enumerate(phases_raw):
            if (not isinstance(ph, list) or len(ph) != 2 or ph[0] not in LIGHT_STATES
                    or isinstance(ph[1], bool) or not isinstance(ph[1], int | float)
                    or ph[1] <= 0):
                raise t.fail(f"phases[{i}]", f"expected [state, duration_s] with state in "
                                             f"{LIGHT_STATES} and duration > 0, got {ph!r}")
            phases.append((ph[0], float(ph[1])))
        lights.append(LightProgram(junction=junction, phases=tuple(phases)))
        t.done()

    scenario = Scenario(
        name=r.string("name", source.stem),
        source=source,
        description=r.string("description", ""),
        network=_resolve_network(r.string("network"), source, r, network_override),
        frame=frame,
        target_speed=r.number("target_speed_kmh", positive=True) / 3.6,
        duration=r.number("duration_s", positive=True),
        seed=r.integer("seed", 0),
        goal_tolerance=r.number("goal_tolerance_m", 3.0, positive=True),
        ego=ego,
        vehicles=tuple(vehicles),
        traffic=traffic,
        pedestrians=tuple(pedestrians),
        lights=tuple(lights),
    )
    r.done()
    return scenario


def _unique_ids(r: _Reader, key: str, ids: list[str]) -> None:
    seen: set[str] = set()
    for i, ident in enumerate(ids):
        if ident in seen:
            raise r.fail(f"{key}[{i}].id", f"duplicate id {ident!r}")
        seen.add(ident)
