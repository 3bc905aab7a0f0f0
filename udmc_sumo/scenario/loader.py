"""The scenario file format (``scenarios/README.md``): TOML tree -> ``Scenario``."""

from __future__ import annotations

import math
from pathlib import Path

from udmc_sumo.resources import builtin_dir, data_dirs
from udmc_sumo.scenario.model import (
    LIGHT_STATES,
    MAX_GOAL_TOLERANCE,
    MAX_PEDESTRIAN_SPEED,
    MAX_RANDOM_PEDESTRIANS,
    MAX_RANDOM_VEHICLES,
    MAX_SPAWN_DISTANCE,
    MAX_SPEED_KMH,
    MAX_TIME_S,
    NETWORK_SUFFIXES,
    EgoSpec,
    LightProgram,
    PedestrianSpec,
    Scenario,
    ScenarioError,
    TrafficSpec,
    VehicleSpec,
)
from udmc_sumo.scenario.reader import Reader, check_network_file, is_number, read_toml, show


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


def _resolve_network(value: str, source: Path, reader: Reader, override: Path | None) -> Path:
    if override is not None:
        if not override.is_file():
            raise ScenarioError(f"network file not found: {override}")
        problem = check_network_file(override)
        if problem:
            raise ScenarioError(f"{override}: --map: {problem}")
        return override
    builtin = builtin_dir("networks") / f"{value}.xodr"
    if "/" not in value and builtin.is_file():
        return builtin
    if not value.endswith(NETWORK_SUFFIXES):
        names = ", ".join(sorted(p.stem for p in builtin_dir("networks").glob("*.xodr")))
        raise reader.fail("network", f"unknown network {show(value)} (built-in: {names}; or a "
                                     "path to a .xodr or .net.xml file)")
    candidates = [Path(value)] if Path(value).is_absolute() else [
        source.parent / value, *(d / value for d in data_dirs())
    ]
    for candidate in candidates:
        if candidate.is_file():
            problem = check_network_file(candidate)
            if problem:
                raise reader.fail("network", f"{candidate}: {problem}")
            return candidate
    raise reader.fail("network", f"file {show(value)} not found (looked in "
                                 f"{', '.join(str(c.parent) for c in candidates)}); "
                                 "pass --map PATH to give it")


def load_scenario(name_or_path: str | Path, network_override: Path | None = None) -> Scenario:
    """Read and validate a scenario; ``network_override`` replaces its network file."""
    source = resolve_scenario(str(name_or_path))
    r = Reader(source, read_toml(source))
    frame = r.string("frame", "map")
    if frame not in ("map", "carla"):
        raise r.fail("frame", f"expected 'map' or 'carla', got {show(frame)}")

    def heading(t: Reader, key: str) -> float | None:
        if key not in t.table:
            t.used.add(key)
            return None
        return math.radians(t.number(key, low=-360.0, high=360.0))

    def speed_kmh(t: Reader, key: str, default: float | None = None) -> float:
        """[m/s] from a km/h field."""
        return t.number(key, default, low=0.0, high=MAX_SPEED_KMH, open_low=True) / 3.6

    def depart(t: Reader) -> float:
        return t.number("depart_s", 0.0, low=0.0, high=MAX_TIME_S)

    ego_r = r.table_("ego")
    if ego_r is None:
        raise r.fail("ego", "missing required table [ego]")
    ego = EgoSpec(
        start=ego_r.point("start"),
        goal=ego_r.point("goal"),
        start_heading=heading(ego_r, "start_heading_deg"),
        start_speed=ego_r.number("start_speed_kmh", 0.0, low=0.0, high=MAX_SPEED_KMH) / 3.6,
    )
    ego_r.done()

    vehicles = []
    for t in r.tables("vehicles"):
        vehicles.append(VehicleSpec(
            id=t.ident("id"), start=t.point("start"), goal=t.point("goal"),
            speed=speed_kmh(t, "speed_kmh"),
            start_heading=heading(t, "start_heading_deg"),
            depart=depart(t),
            lane_change=t.boolean("lane_change", True),
        ))
        t.done()

    traffic = TrafficSpec()
    tr = r.table_("traffic")
    if tr is not None:
        dist = tr._get("spawn_distance_m", False)
        lo, hi = 10.0, 150.0
        if dist is not None:
            if (not isinstance(dist, list) or len(dist) != 2
                    or not all(is_number(v) and math.isfinite(v) for v in dist)
                    or not 0 <= dist[0] < dist[1] <= MAX_SPAWN_DISTANCE):
                raise tr.fail("spawn_distance_m", f"expected [min, max] with 0 <= min < max <= "
                                                  f"{MAX_SPAWN_DISTANCE:g}, got {show(dist)}")
            lo, hi = float(dist[0]), float(dist[1])
        seed = tr.integer("seed", 0) if "seed" in tr.table else None
        traffic = TrafficSpec(count=tr.integer("count", 0, high=MAX_RANDOM_VEHICLES),
                              spawn_min=lo, spawn_max=hi, seed=seed,
                              pedestrians=tr.integer("pedestrians", 0,
                                                     high=MAX_RANDOM_PEDESTRIANS))
        tr.done()

    pedestrians = []
    for t in r.tables("pedestrians"):
        pedestrians.append(PedestrianSpec(
            id=t.ident("id"), start=t.point("start"), goal=t.point("goal"),
            speed=t.number("speed", 1.2, low=0.0, high=MAX_PEDESTRIAN_SPEED, open_low=True),
            depart=depart(t),
        ))
        t.done()
    _unique_ids(r, [("vehicles", v.id) for v in vehicles]
                + [("pedestrians", p.id) for p in pedestrians])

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
                    or not is_number(ph[1]) or not 0 < ph[1] <= MAX_TIME_S):
                raise t.fail(f"phases[{i}]", f"expected [state, duration_s] with state in "
                                             f"{LIGHT_STATES} and 0 < duration <= "
                                             f"{MAX_TIME_S:g}, got {show(ph)}")
            phases.append((ph[0], float(ph[1])))
        lights.append(LightProgram(junction=junction, phases=tuple(phases)))
        t.done()

    name = r.string("name", source.stem)
    if any(c in name for c in "/\\") or not name.isprintable() or name.strip() != name:
        raise r.fail("name", f"{show(name)}: a name is part of the run folder's name: no "
                             "slashes, control characters or surrounding spaces")
    scenario = Scenario(
        name=name,
        source=source,
        description=r.string("description", ""),
        network=_resolve_network(r.string("network"), source, r, network_override),
        frame=frame,
        target_speed=speed_kmh(r, "target_speed_kmh"),
        duration=r.number("duration_s", low=0.0, high=MAX_TIME_S, open_low=True),
        seed=r.integer("seed", 0),
        goal_tolerance=r.number("goal_tolerance_m", 3.0, low=0.0, high=MAX_GOAL_TOLERANCE,
                                open_low=True),
        ego=ego,
        vehicles=tuple(vehicles),
        traffic=traffic,
        pedestrians=tuple(pedestrians),
        lights=tuple(lights),
    )
    r.done()
    return scenario


def _unique_ids(r: Reader, ids: list[tuple[str, str]]) -> None:
    """Vehicles and pedestrians share one namespace: observations key agents by id."""
    seen: set[str] = set()
    counts: dict[str, int] = {}
    for key, ident in ids:
        i = counts.get(key, 0)
        counts[key] = i + 1
        if ident in seen:
            raise r.fail(f"{key}[{i}].id", f"duplicate id {show(ident)}")
        seen.add(ident)


