"""One trial of a sweep: a scenario, a driver variant, a seed, traffic overrides and V2X
perturbations, with the stable key the results store files it under.

``Trial.key`` is a hash of the trial's canonical JSON, so the same trial asked for again (the
same command run twice, a sweep extended by seeds) is recognised as already done. ``run_trial``
runs one in the calling process; ``trial_worker`` runs it in a process of its own.
"""

from __future__ import annotations

import hashlib
import json
import logging
import re
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path
from typing import Any, Protocol

from udmc_sumo.checks import check_positive
from udmc_sumo.sim.perturb import Perturbation

log = logging.getLogger(__name__)

SUMMARY_KEYS = ("reached_goal", "end_reason", "travel_time_s", "sim_time_s", "collisions",
                "rule_violations", "rule_violations_by_kind", "impolite", "ttc_alarm_s",
                "ttc_valid_fraction", "step_ms_mean", "step_ms_std", "step_ms_p99",
                "metric_steps", "steps", "solver_failures", "startup_s", "error")
"""What a trial's record keeps of the episode's summary.json (the whole one is in its run
folder)."""


MAX_COUNT = 1000
"""Most random vehicles (or pedestrians) a trial may ask for."""


def check_count(owner: object, name: str) -> None:
    """ValueError unless ``owner.name`` is an integer in ``[0, MAX_COUNT]``."""
    value = getattr(owner, name)
    if isinstance(value, bool) or not isinstance(value, int) or not 0 <= value <= MAX_COUNT:
        raise ValueError(f"{type(owner).__name__}.{name} must be an integer in "
                         f"[0, {MAX_COUNT}], got {value!r}")


def record_key(data: dict[str, Any]) -> str:
    """The store's key of a trial: a hash of its canonical JSON (``to_dict``)."""
    canonical = json.dumps(data, sort_keys=True, separators=(",", ":"))
    return hashlib.sha256(canonical.encode()).hexdigest()[:16]


@dataclass(frozen=True)
class TrafficOverride:
    """Random traffic replacing the scenario's own ``[traffic]`` (``None``: keep its value)."""

    vehicles: int | None = None
    spawn_min_m: float | None = None
    spawn_max_m: float | None = None
    pedestrians: int | None = None
    """Random pedestrians on the sidewalks (``[traffic] pedestrians``)."""

    def __post_init__(self) -> None:
        given = [n for n in ("spawn_min_m", "spawn_max_m") if getattr(self, n) is not None]
        check_positive(self, (), allow_zero=given)
        for name in ("vehicles", "pedestrians"):
            if getattr(self, name) is not None:
                check_count(self, name)
        if None not in (self.spawn_min_m, self.spawn_max_m) and \
                self.spawn_min_m >= self.spawn_max_m:  # type: ignore[operator]
            raise ValueError(f"TrafficOverride: spawn_min_m {self.spawn_min_m} must be below "
                             f"spawn_max_m {self.spawn_max_m}")


@dataclass(frozen=True)
class Trial:
    scenario: str
    """A built-in scenario name or a TOML file's path."""
    driver: str
    options: dict[str, Any] = field(default_factory=dict)
    variant: str = ""
    """Short label of the driver with its options (``udmc --no-ttc``); the driver's name if ''."""
    seed: int = 0
    traffic: TrafficOverride = TrafficOverride()
    perturbation: Perturbation = field(default_factory=Perturbation)
    max_time: float | None = None
    """[s] cuts the scenario's duration limit short."""

    @property
    def label(self) -> str:
        return self.variant or self.driver

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> Trial:
        return cls(**{**data, "traffic": TrafficOverride(**data["traffic"]),
                      "perturbation": Perturbation(**data["perturbation"])})

    @property
    def key(self) -> str:
        data = self.to_dict()
        if data["traffic"]["pedestrians"] is None:
            # Trials stored before the field existed keep their keys, so a sweep resumes.
            del data["traffic"]["pedestrians"]
        return record_key(data)

    def run(self, run_dir: Path) -> dict[str, Any]:
        return run_trial(self, run_dir)

    @property
    def run_name(self) -> str:
        """Folder name of its run: readable, and unique through the key."""
        stem = Path(self.scenario).stem if self.scenario.endswith(".toml") else self.scenario
        slug = re.sub(r"[^A-Za-z0-9_.=-]+", "_", self.label).strip("_")
        return f"{stem}-{slug}-s{self.seed}-{self.key[:8]}"


class TrialLike(Protocol):
    """What the store and the executors need of a trial: a sweep's ``Trial`` or a benchmark's
    ``route_trials.RouteTrial``."""

    seed: int

    @property
    def key(self) -> str: ...

    @property
    def run_name(self) -> str: ...

    def to_dict(self) -> dict[str, Any]: ...

    def run(self, run_dir: Path) -> dict[str, Any]: ...


def trial_from_dict(data: dict[str, Any]) -> TrialLike:
    """The trial ``to_dict`` gave: a ``RouteTrial`` when its ``kind`` is ``route``."""
    if data.get("kind") == "route":
        from udmc_sumo.experiments.route_trials import RouteTrial

        return RouteTrial.from_dict(data)
    return Trial.from_dict(data)


def failure_record(trial: TrialLike, failure: str, error: str, wall_s: float) -> dict[str, Any]:
    """The record of a trial that produced no episode result (or a broken one)."""
    return {"key": trial.key, "trial": trial.to_dict(), "status": "failed", "failure": failure,
            "error": error, "wall_s": round(wall_s, 3), "run_dir": trial.run_name}


def run_trial(trial: Trial, run_dir: Path) -> dict[str, Any]:
    """Run ``trial`` in this process and return its record (``status`` ``ok`` or ``failed``).

    A trial is ``ok`` when its episode ended on its own terms (goal, collision, time limit ...);
    an error inside the episode makes it ``failed`` with failure ``error``.
    """
    import time

    from udmc_sumo.drivers import make_driver
    from udmc_sumo.experiments.episode import run_episode
    from udmc_sumo.scenario import load_scenario
    from udmc_sumo.sim.perturb import ObservationPerturber

    t0 = time.perf_counter()
    scenario = load_scenario(trial.scenario)
    t = trial.traffic
    traffic = replace(scenario.traffic, **{name: value for name, value in (
        ("count", t.vehicles), ("spawn_min", t.spawn_min_m), ("spawn_max", t.spawn_max_m),
        ("pedestrians", t.pedestrians))
        if value is not None})
    if traffic.spawn_min >= traffic.spawn_max:
        raise ValueError(f"{trial.scenario}: spawn range {traffic.spawn_min:g} to "
                         f"{traffic.spawn_max:g} m is empty")
    scenario = replace(scenario, traffic=traffic)
    driver = make_driver(trial.driver, **trial.options)
    perturber = (ObservationPerturber(trial.perturbation, trial.seed)
                 if trial.perturbation.active else None)
    steps = None
    try:
        result = run_episode(scenario, driver, trial.seed, out_dir=run_dir,
                             max_time=trial.max_time, observation_filter=perturber)
        summary, steps = result.summary, result.steps
    except Exception as exc:
        from udmc_sumo.experiments.run_folder import SUMMARY_FILE

        written = run_dir / SUMMARY_FILE
        if not written.is_file():
            raise
        log.debug("trial %s failed", trial.key, exc_info=True)
        summary = json.loads(written.read_text(encoding="utf-8"))
        summary["error"] = summary.get("error") or f"{type(exc).__name__}: {exc}"
    record = {"key": trial.key, "trial": trial.to_dict(),
              "status": "failed" if summary["end_reason"] == "error" else "ok",
              "failure": "error" if summary["end_reason"] == "error" else "",
              "wall_s": round(time.perf_counter() - t0, 3), "run_dir": trial.run_name,
              **{k: summary.get(k) for k in SUMMARY_KEYS},
              "collision_events": [_where(e, steps) for e in summary.get("events", ())
                                   if e.get("kind") == "collision"]}
    return record


def _where(event: dict[str, Any], steps: Any) -> dict[str, Any]:
    """A collision event with where the ego was then (lane, junction, position)."""
    if steps is None or steps.empty or "step" not in steps:
        return event
    at = steps[steps["step"] <= event.get("step", 0)]
    row = (at if len(at) else steps).iloc[-1]
    return {**event, "lane_id": str(row.get("lane_id", "")),
            "in_junction": bool(row.get("in_junction", False)),
            "x": round(float(row["x"]), 2), "y": round(float(row["y"]), 2)}
