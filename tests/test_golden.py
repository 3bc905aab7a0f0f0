"""Golden runs: seeded episodes of the built-in (and, with the shared maps, Town03) scenarios
whose results must not move under refactoring.

Each ``tests/golden/<scenario>-<driver>.json`` holds the fields below, taken from a run at the
scenario's own seed, plus the ego's state sampled every 2 s of simulated time. A change of
behaviour shows as a failed comparison; a deliberate one is re-recorded with
``python tests/test_golden.py --write`` and explained in its commit.

Tolerances: outcomes (goal, end reason, collisions, rule violations by kind, impolite events,
route) are exact; times are within one control step either side of 0.25 s; the sampled states
within 0.3 m / 0.3 m/s / 0.05 rad; the comfort figures within 5 %. A refactoring that keeps
the arithmetic gives identical numbers; the tolerances absorb a reordered floating-point sum.
"""

from __future__ import annotations

import json
import math
import sys
from pathlib import Path
from typing import Any

import pytest

GOLDEN_DIR = Path(__file__).with_name("golden")
BUILTIN = ("ml_acc", "roundabout", "sig_inter", "mix_t_u")
TOWN03 = tuple(f"town03_{name}" for name in BUILTIN)
DRIVERS = ("udmc", "sumo")
SAMPLE_EVERY_S = 2.0

EXACT = ("reached_goal", "end_reason", "collisions", "rule_violations",
         "rule_violations_by_kind", "impolite", "route_edges")
ABSOLUTE = {"travel_time_s": 0.25, "sim_time_s": 0.25, "route_length_m": 0.05,
            "ttc_alarm_s": 0.25}
RELATIVE = {"accel_long_rms": 0.05, "accel_lat_rms": 0.05}
STATE_TOL = {"x": 0.3, "y": 0.3, "yaw": 0.05, "vx": 0.3}


def _town03_available() -> bool:
    from udmc_sumo.resources import data_dirs

    return any((d / "carla" / "Town03.xodr").is_file() for d in data_dirs())


def record(scenario_name: str, driver_name: str) -> dict[str, Any]:
    """Run one golden episode and keep what the comparison reads."""
    from udmc_sumo.drivers import make_driver
    from udmc_sumo.experiments.episode import run_episode
    from udmc_sumo.scenario import load_scenario

    result = run_episode(load_scenario(scenario_name), make_driver(driver_name))
    s = result.summary
    keep = {k: s.get(k) for k in (*EXACT, *ABSOLUTE, *RELATIVE)}
    steps = result.steps
    every = max(1, round(SAMPLE_EVERY_S / float(steps["t"].diff().median())))
    sampled = steps.iloc[::every]
    keep["samples"] = {
        "t": [round(float(t), 4) for t in sampled["t"]],
        **{c: [round(float(v), 4) for v in sampled[c]] for c in STATE_TOL},
    }
    return keep


def _angle_diff(a: float, b: float) -> float:
    return abs(math.remainder(a - b, math.tau))


def compare(golden: dict[str, Any], got: dict[str, Any]) -> list[str]:
    """Every field that moved beyond its tolerance, as a readable line."""
    bad = []
    for k in EXACT:
        if golden[k] != got[k]:
            bad.append(f"{k}: {got[k]!r} != golden {golden[k]!r}")
    for k, tol in ABSOLUTE.items():
        g, v = golden[k], got[k]
        if (g is None) != (v is None) or (g is not None and abs(g - v) > tol):
            bad.append(f"{k}: {v} vs golden {g} (tolerance {tol})")
    for k, tol in RELATIVE.items():
        g, v = golden[k], got[k]
        if abs(g - v) > tol * max(abs(g), 1e-9):
            bad.append(f"{k}: {v} vs golden {g} (tolerance {tol:.0%})")
    gs, vs = golden["samples"], got["samples"]
    n = min(len(gs["t"]), len(vs["t"]))
    for c, tol in STATE_TOL.items():
        diff = _angle_diff if c == "yaw" else (lambda a, b: abs(a - b))
        for i in range(n):
            if diff(gs[c][i], vs[c][i]) > tol:
                bad.append(f"{c} at t={gs['t'][i]}: {vs[c][i]} vs golden {gs[c][i]}")
                break
    return bad


def _cases() -> list[Any]:
    cases = []
    for name in (*BUILTIN, *TOWN03):
        marks = [pytest.mark.slow]
        if name in TOWN03:
            marks.append(pytest.mark.skipif(
                not _town03_available(),
                reason="CARLA Town03.xodr not found in ../shared/data/carla or $UDMC_SUMO_DATA"))
        cases += [pytest.param(name, d, marks=marks, id=f"{name}-{d}") for d in DRIVERS]
    return cases


@pytest.mark.parametrize(("scenario_name", "driver_name"), _cases())
def test_golden_run_unchanged(scenario_name: str, driver_name: str) -> None:
    path = GOLDEN_DIR / f"{scenario_name}-{driver_name}.json"
    golden = json.loads(path.read_text(encoding="utf-8"))
    assert compare(golden, record(scenario_name, driver_name)) == []


def _write(names: list[str]) -> None:
    GOLDEN_DIR.mkdir(exist_ok=True)
    for name in names:
        for d in DRIVERS:
            got = record(name, d)
            path = GOLDEN_DIR / f"{name}-{d}.json"
            path.write_text(json.dumps(got, indent=1) + "\n", encoding="utf-8")
            print(f"{path}: {got['end_reason']} in {got['sim_time_s']} s")


if __name__ == "__main__":
    if sys.argv[1:2] != ["--write"]:
        sys.exit("usage: python tests/test_golden.py --write [SCENARIO ...]")
    sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
    chosen = sys.argv[2:] or [*BUILTIN, *(TOWN03 if _town03_available() else ())]
    _write(chosen)
