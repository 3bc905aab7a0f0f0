"""What a sweep runs: scenarios x driver variants x seeds x traffic x V2X perturbations.

A ``SweepSpec`` comes from the command line or a TOML sweep file (``read_sweep_file``)::

    scenarios = ["ml_acc", "sig_inter"]        # built-in names or scenario files
    drivers = ["udmc", "udmc --no-ttc"]        # a driver and its command-line options
    seeds = "0-39"                             # or a list [0, 1, 2]
    max_time_s = 60                            # optional: cut each episode short
    [traffic]
    vehicles = [50, 100]                       # every list is swept
    pedestrians = [0, 20]                      # random pedestrians on the sidewalks
    spawn_min_m = 5
    spawn_max_m = 300
    [perturbation]
    position_sd_m = [0.0, 0.5]
    speed_sd_mps = [0.0]
    latency_steps = [0, 2]
    drop_probability = [0.0]

The defaults are the paper's Table V: the four built-in scenarios, ``udmc``, 40 seeds, 100
vehicles spawned 5 to 300 m from the ego. Every list of values is a swept parameter: the trials
are the Cartesian product.
"""

from __future__ import annotations

import itertools
import tomllib
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from udmc_sumo.experiments.trials import TrafficOverride, Trial
from udmc_sumo.scenario.model import SEED_MAX
from udmc_sumo.sim.perturb import Perturbation

TABLE_V_SCENARIOS = ("ml_acc", "roundabout", "sig_inter", "mix_t_u")
TABLE_V_SEEDS = tuple(range(40))
TABLE_V_VEHICLES = 100
TABLE_V_SPAWN_M = (5.0, 300.0)

SWEPT = ("vehicles", "pedestrians", "position_sd_m", "speed_sd_mps", "latency_steps",
         "drop_probability")
"""Parameters a sweep may give several values of (the report plots success against each)."""


class SweepSpecError(ValueError):
    """A bad sweep specification: one line naming the file, the key and the problem."""


@dataclass(frozen=True)
class Variant:
    driver: str
    options: dict[str, Any] = field(default_factory=dict)
    label: str = ""


VariantParser = Callable[[str], Variant]
"""``"udmc --no-ttc"`` -> ``Variant``; raises ValueError with one line for a bad one."""


@dataclass(frozen=True)
class SweepSpec:
    scenarios: tuple[str, ...] = TABLE_V_SCENARIOS
    variants: tuple[Variant, ...] = (Variant("udmc", {}, "udmc"),)
    seeds: tuple[int, ...] = TABLE_V_SEEDS
    vehicles: tuple[int | None, ...] = (TABLE_V_VEHICLES,)
    pedestrians: tuple[int | None, ...] = (None,)
    """``None``: the scenario's own count (0 in the built-in ones)."""
    spawn_m: tuple[float | None, float | None] = TABLE_V_SPAWN_M
    position_sd_m: tuple[float, ...] = (0.0,)
    speed_sd_mps: tuple[float, ...] = (0.0,)
    latency_steps: tuple[int, ...] = (0,)
    drop_probability: tuple[float, ...] = (0.0,)
    max_time: float | None = None

    def trials(self) -> list[Trial]:
        """Every trial, in a stable order: seed first, so that a sweep stopped part-way has
        covered every scenario, variant and parameter value about equally."""
        out = []
        for seed, scenario, variant, vehicles, peds, pos, spd, lat, drop in itertools.product(
                self.seeds, self.scenarios, self.variants, self.vehicles, self.pedestrians,
                self.position_sd_m, self.speed_sd_mps, self.latency_steps,
                self.drop_probability):
            out.append(Trial(scenario=scenario, driver=variant.driver, options=variant.options,
                             variant=variant.label, seed=seed,
                             traffic=TrafficOverride(vehicles, *self.spawn_m, pedestrians=peds),
                             perturbation=Perturbation(pos, spd, lat, drop),
                             max_time=self.max_time))
        return out


def parse_seeds(text: str) -> tuple[int, ...]:
    """``"3"``, ``"0-39"`` (inclusive) or ``"1,4,7"``; ValueError for anything else."""
    try:
        if "-" in text.strip().lstrip("-"):
            lo, hi = (int(v) for v in text.split("-", 1))
            seeds = tuple(range(lo, hi + 1))
        else:
            seeds = tuple(int(v) for v in text.split(","))
    except ValueError:
        raise ValueError(f"expected N, A-B or A,B,C, got {text!r}") from None
    if not seeds or min(seeds) < 0 or max(seeds) > SEED_MAX:
        raise ValueError(f"no seeds in [0, {SEED_MAX}] in {text!r}")
    return seeds


_TOP = {"scenarios", "drivers", "seeds", "max_time_s", "traffic", "perturbation"}
_TRAFFIC = {"vehicles", "pedestrians", "spawn_min_m", "spawn_max_m"}
_PERTURBATION = {"position_sd_m", "speed_sd_mps", "latency_steps", "drop_probability"}


def read_sweep_file(path: Path, parse_variant: VariantParser,
                    base: SweepSpec = SweepSpec()) -> SweepSpec:
    """The spec a TOML sweep file gives (module docstring); keys it leaves out keep ``base``."""
    def fail(key: str, problem: str) -> SweepSpecError:
        return SweepSpecError(f"{path}: {key}: {problem}" if key else f"{path}: {problem}")

    try:
        data = tomllib.loads(Path(path).read_text(encoding="utf-8"))
    except OSError as exc:
        raise fail("", f"cannot read it ({exc.strerror or exc})") from None
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as exc:
        raise fail("", f"not valid TOML ({str(exc).splitlines()[0]})") from None
    for table, allowed, prefix in ((data, _TOP, ""),
                                   (data.get("traffic", {}), _TRAFFIC, "traffic."),
                                   (data.get("perturbation", {}), _PERTURBATION,
                                    "perturbation.")):
        if not isinstance(table, dict):
            raise fail(prefix.rstrip("."), "must be a table")
        unknown = sorted(set(table) - allowed)
        if unknown:
            raise fail(prefix + unknown[0], f"unknown key (known: {', '.join(sorted(allowed))})")
    spec: dict[str, Any] = {}
    try:
        if "scenarios" in data:
            spec["scenarios"] = tuple(_strings(data["scenarios"]))
        if "drivers" in data:
            spec["variants"] = tuple(parse_variant(v) for v in _strings(data["drivers"]))
        if "seeds" in data:
            seeds = data["seeds"]
            spec["seeds"] = parse_seeds(seeds) if isinstance(seeds, str) else \
                tuple(_numbers(seeds, int))
            if not all(0 <= v <= SEED_MAX for v in spec["seeds"]):
                raise ValueError(f"seeds must be in [0, {SEED_MAX}]")
        if "max_time_s" in data:
            spec["max_time"] = float(_numbers([data["max_time_s"]], float)[0])
    except (ValueError, TypeError) as exc:
        key = _culprit(data, spec)
        raise fail(key, str(exc)) from None
    traffic, pert = data.get("traffic", {}), data.get("perturbation", {})
    for key, kind in (("vehicles", int), ("pedestrians", int)):
        if key in traffic:
            spec[key] = tuple(_wrapped(traffic[key], kind, fail, f"traffic.{key}"))
    lo, hi = base.spawn_m
    for key in ("spawn_min_m", "spawn_max_m"):
        if key in traffic:
            value = _wrapped(traffic[key], float, fail, f"traffic.{key}")
            if len(value) != 1:
                raise fail(f"traffic.{key}", "one number, not a list")
            lo, hi = (value[0], hi) if key == "spawn_min_m" else (lo, value[0])
    spec["spawn_m"] = (lo, hi)
    for key in _PERTURBATION:
        if key in pert:
            spec[key] = tuple(_wrapped(pert[key], int if key == "latency_steps" else float,
                                       fail, f"perturbation.{key}"))
    result = SweepSpec(**{**base.__dict__, **spec})
    try:
        result.trials()  # the values' own checks (ranges) name the field
    except ValueError as exc:
        raise fail("", str(exc)) from None
    return result


def _culprit(data: dict[str, Any], spec: dict[str, Any]) -> str:
    """The first top-level key, in reading order, that was not taken into ``spec``."""
    taken = {"scenarios": "scenarios", "drivers": "variants", "seeds": "seeds",
             "max_time_s": "max_time"}
    return next((k for k, s in taken.items() if k in data and s not in spec), "")


def _strings(value: Any) -> list[str]:
    if not isinstance(value, list) or not value or not all(isinstance(v, str) and v.strip()
                                                           for v in value):
        raise ValueError("expected a non-empty list of strings")
    return value


def _numbers(values: Sequence[Any], kind: type) -> list[Any]:
    if not isinstance(values, list | tuple) or not values:
        raise ValueError("expected a non-empty list of numbers")
    out = []
    for v in values:
        ok = isinstance(v, int) if kind is int else isinstance(v, int | float)
        if isinstance(v, bool) or not ok:
            raise ValueError(f"expected {'an integer' if kind is int else 'a number'}, "
                             f"got {v!r}")
        out.append(kind(v))
    return out


def _wrapped(value: Any, kind: type, fail: Callable[[str, str], SweepSpecError],
             key: str) -> list[Any]:
    try:
        return _numbers(value if isinstance(value, list) else [value], kind)
    except ValueError as exc:
        raise fail(key, str(exc)) from None
