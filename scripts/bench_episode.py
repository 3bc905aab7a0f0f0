"""A whole episode's wall time: real-time factor, start-up and where the closed loop spends it.

    python scripts/bench_episode.py [SCENARIO ...] [--driver SPEC ...] [--json FILE]

Runs each scenario (default ``ml_acc``) in-process with each driver (default ``udmc``, then the
baselines ``udmc:codegen=off`` (the same OCP interpreted) and ``sumo`` in the same run), one
after another (2-core machine). A UDMC driver's compiled OCP is built into the solver cache
first when missing, so that start-up is measured with warm caches. The loop's calls are
wrapped with timers: SUMO stepping (``SumoSession.step``), the observation
(``Observer.observe``), ``Driver.step`` (for UDMC split further into its preparation, solve and
the rest, from ``SolverStats``), the metrics (``collect_facts`` and ``EpisodeMetrics.record``)
and the ego's move; ``other`` is what is left of the loop (the step log's rows, the progress
checks). Prints, per run: steps, simulated time, the loop's and the whole episode's real-time
factor (simulated time over wall time), ``startup_s`` (from ``run_episode``'s start to the first
control step, the episode's own summary field), and each part's milliseconds per step and share
of the loop. The imports of a fresh interpreter are timed once in a subprocess. A driver spec is
``NAME[:key=value,...]`` (values as Python literals or strings, e.g. ``udmc:preset=paper``;
``codegen`` and ``rti`` set those fields of ``OcpConfig``, e.g. ``udmc:rti=True``). Each run's
outcome (end reason, collisions, rule violations, travel time) is printed beside its times, so
a faster configuration is judged by what it drives too.
"""

from __future__ import annotations

import argparse
import ast
import json
import math
import os
import subprocess
import sys
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from dataclasses import replace
from pathlib import Path
from typing import Any

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # this checkout, not an installed one

from udmc_sumo.control.ocp import UdmcOcp
from udmc_sumo.control.udmc import UdmcConfig
from udmc_sumo.drivers import make_driver
from udmc_sumo.experiments import episode
from udmc_sumo.metrics.episode_metrics import EpisodeMetrics
from udmc_sumo.scenario import load_scenario
from udmc_sumo.sim.ego import Ego
from udmc_sumo.sim.observe import Observer
from udmc_sumo.sim.session import SumoSession
from udmc_sumo.vehicle import VehicleParams

ROOT = Path(__file__).resolve().parents[1]
DT = 0.05
"""The control period ``run_episode`` uses by default [s]."""
OCP_FIELDS = ("codegen", "rti")
"""Driver-spec keys that set fields of the Driver's ``OcpConfig`` (``rti``: a checkout with it)."""
PARTS = ("sumo", "observe", "driver", "metrics", "ego")
DRIVER_PARTS = ("prep", "solve", "driver_rest")
IMPORTS = ("udmc_sumo.experiments.episode", "udmc_sumo.drivers", "udmc_sumo.control.udmc",
           "udmc_sumo.prediction.igpr")


class LoopTimers:
    """Seconds spent in each part while the closed loop runs."""

    def __init__(self) -> None:
        self.seconds = dict.fromkeys(PARTS, 0.0)
        self.active = False

    def wrap(self, owner: Any, attr: str, part: str) -> Callable[[], None]:
        """Time ``owner.attr`` (a function or method) as ``part``; returns the undo."""
        original = getattr(owner, attr)

        def timed(*args: Any, **kwargs: Any) -> Any:
            if not self.active:
                return original(*args, **kwargs)
            t0 = time.perf_counter()
            try:
                return original(*args, **kwargs)
            finally:
                self.seconds[part] += time.perf_counter() - t0

        setattr(owner, attr, timed)
        return lambda: setattr(owner, attr, original)


@contextmanager
def instrumented(timers: LoopTimers, loop_wall: list[float]) -> Iterator[None]:
    """The loop's parts wrapped with ``timers`` while the context is open."""
    undo = [timers.wrap(SumoSession, "step", "sumo"),
            timers.wrap(Observer, "observe", "observe"),
            timers.wrap(episode, "collect_facts", "metrics"),
            timers.wrap(EpisodeMetrics, "record", "metrics"),
            timers.wrap(Ego, "apply", "ego"),
            timers.wrap(Ego, "sync_from_sumo", "ego")]
    closed_loop = episode._closed_loop

    def timed_loop(*args: Any, **kwargs: Any) -> None:
        driver = args[3]
        step = driver.step

        def timed_step(obs: Any) -> Any:
            t0 = time.perf_counter()
            try:
                return step(obs)
            finally:
                timers.seconds["driver"] += time.perf_counter() - t0

        driver.step = timed_step
        timers.active = True
        t0 = time.perf_counter()
        try:
            closed_loop(*args, **kwargs)
        finally:
            loop_wall.append(time.perf_counter() - t0)
            timers.active = False
            del driver.step

    episode._closed_loop = timed_loop
    try:
        yield
    finally:
        episode._closed_loop = closed_loop
        for u in undo:
            u()


def parse_driver(spec: str) -> tuple[str, dict[str, Any]]:
    name, _, rest = spec.partition(":")
    options: dict[str, Any] = {}
    for item in filter(None, rest.split(",")):
        key, _, value = item.partition("=")
        try:
            options[key] = ast.literal_eval(value)
        except (ValueError, SyntaxError):
            options[key] = value
    return name, options


def warm_solver_cache(driver: Any) -> bool | None:
    """Compile and cache a UDMC driver's OCP unless the cache has it (start-up is measured with
    warm caches); whether it is compiled (``None``: not an OCP driver)."""
    config = getattr(driver, "config", None)
    if not isinstance(config, UdmcConfig):
        return None
    if getattr(config.ocp, "codegen", "off") == "off":  # "off", or a checkout from before it
        return False
    ocp = UdmcOcp(replace(config.ocp, codegen="build"), VehicleParams(), config.rules, DT)
    return ocp.compiled


def run_one(scenario: str, spec: str, max_time: float | None) -> dict[str, Any]:
    name, options = parse_driver(spec)
    # Not driver options: set on its OcpConfig.
    ocp_fields = {k: options.pop(k) for k in OCP_FIELDS if k in options}
    driver = make_driver(name, **options)
    if ocp_fields:
        driver.config = replace(driver.config, ocp=replace(driver.config.ocp, **ocp_fields))
    compiled = warm_solver_cache(driver)
    timers, loop_wall = LoopTimers(), []
    with instrumented(timers, loop_wall):
        result = episode.run_episode(load_scenario(scenario), driver, max_time=max_time)
    s, steps = result.summary, result.steps
    n = max(len(steps), 1)
    loop_s = loop_wall[0]
    ms = {part: 1e3 * sec / n for part, sec in timers.seconds.items()}
    if "solver_solve_ms" in steps:
        ms["prep"] = float(steps["solver_prep_ms"].mean())
        ms["solve"] = float(steps["solver_solve_ms"].mean())
        ms["driver_rest"] = ms["driver"] - ms["prep"] - ms["solve"]
    ms["other"] = 1e3 * loop_s / n - sum(ms[p] for p in PARTS)
    return {"scenario": scenario, "driver": spec, "compiled": compiled,
            "end_reason": s["end_reason"], "collisions": s["collisions"],
            "rule_violations": s["rule_violations"], "travel_time_s": s.get("travel_time_s"),
            "steps": len(steps), "sim_time_s": s["sim_time_s"], "wall_time_s": s["wall_time_s"],
            "startup_s": s.get("startup_s"), "loop_s": round(loop_s, 3),
            "rtf_loop": s["sim_time_s"] / loop_s, "rtf_episode": s["sim_time_s"] / s["wall_time_s"],
            "ms_per_step": ms}


def import_seconds() -> float:
    """Wall time of the package's imports in a fresh interpreter."""
    code = ("import time; t = time.perf_counter(); import " + ", ".join(IMPORTS)
            + "; print(time.perf_counter() - t)")
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True, env=env, cwd=ROOT)
    return float(out.stdout.strip())


def report(r: dict[str, Any]) -> str:
    ms = r["ms_per_step"]
    loop_ms = 1e3 * r["loop_s"] / max(r["steps"], 1)
    parts = [p for p in (*PARTS, *DRIVER_PARTS, "other") if p in ms]
    split = ", ".join(f"{p} {ms[p]:.2f} ({100 * ms[p] / loop_ms:.0f} %)" for p in parts)
    build = {True: "compiled", False: "interpreted", None: ""}[r["compiled"]]
    startup = "n/a" if r["startup_s"] is None else f"{r['startup_s']:.2f} s"
    return (f"{r['scenario']:<10} {r['driver']:<18} {build:<11} {r['end_reason']:>10} "
            f"{r['steps']:>5} steps "
            f"{r['sim_time_s']:6.2f} s sim | loop {r['loop_s']:6.2f} s = {r['rtf_loop']:5.1f}x "
            f"real time, episode {r['wall_time_s']:6.2f} s = {r['rtf_episode']:5.1f}x, "
            f"startup {startup}\n    outcome: {r['collisions']} collision(s), "
            f"{r['rule_violations']} rule violation(s), travel time {r['travel_time_s']} s"
            f"\n    ms/step: {loop_ms:.2f} = {split}")


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("scenarios", nargs="*", default=["ml_acc"])
    ap.add_argument("--driver", action="append", default=None, metavar="SPEC",
                    help="driver spec (repeatable); default: udmc, udmc:codegen=off, sumo")
    ap.add_argument("--max-time", type=float, default=None, metavar="S")
    ap.add_argument("--json", type=Path, default=None, metavar="FILE")
    args = ap.parse_args()
    drivers = args.driver or ["udmc", "udmc:codegen=off", "sumo"]
    imports = import_seconds()
    print(f"imports in a fresh interpreter: {imports:.2f} s ({', '.join(IMPORTS)})")
    runs = []
    for scenario in args.scenarios:
        for spec in drivers:
            runs.append(run_one(scenario, spec, args.max_time))
            print(report(runs[-1]), flush=True)
    first = runs[0]
    print(f"targets ({first['driver']} on {first['scenario']}): loop >= 30x real time "
          + ("met" if first["rtf_loop"] >= 30 else "NOT met")
          + ", start-up <= 1 s " + ("met" if (first["startup_s"] or math.inf) <= 1.0
                                     else "NOT met"))
    if args.json is not None:
        args.json.write_text(json.dumps({"imports_s": imports, "runs": runs}, indent=2) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
