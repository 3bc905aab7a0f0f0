"""Wall time of the UDMC Driver's step: our solver configuration against the paper's.

    python scripts/bench_controller.py [--json FILE] [--max-time S] [SCENARIO ...]

Runs the four built-in scenarios (default) with the ``udmc`` driver in closed loop, timing each
``Driver.step`` and recording the NLP it solved (parameters, initial guess). After each episode
the *same* NLPs are solved again, in order, with the paper's configuration: IPOPT, ``max_iter``
30 and the authors' options (tol and acceptable_tol 1e-8, no multiplier warm start),
warm-started from its own previous solution. So both are timed on identical inputs; our closed
loop decides the trajectory. A paper step is the parameter preparation (ours, the same work)
plus its solve. The replay runs after the episode rather than interleaved, so that neither
solver's timings are disturbed by the other's cache footprint (interleaved, ours measured
0.7 ms slower at the median). Prints median, p99 and max for both and the ratio of the medians
(paper over ours), and the mean of every cost term (``control.cost.COST_TERMS``, the names of
``Command.potentials``) over the steps of both, so a difference in time can be read against a
difference in the plans. Episodes run one after another (2-core machine).
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from dataclasses import replace
from pathlib import Path

import numpy as np

from udmc_sumo.control.cost import COST_TERMS
from udmc_sumo.control.ocp import UdmcOcp, shift_guess
from udmc_sumo.control.udmc import UdmcConfig, UDMCDriver
from udmc_sumo.driver import Command, DriverContext
from udmc_sumo.experiments.episode import run_episode
from udmc_sumo.observation import Observation
from udmc_sumo.scenario import load_scenario

BUILTIN = ("ml_acc", "roundabout", "sig_inter", "mix_t_u")


class RecordingUDMC(UDMCDriver):
    """Our Driver, timed, recording each step's NLP inputs for the paper's configuration."""

    def reset(self, context: DriverContext) -> None:
        super().reset(context)
        self.ours_ms: list[float] = []
        self.terms: list[dict[str, float]] = []
        self.inputs: list[tuple[np.ndarray, np.ndarray, tuple[np.ndarray, np.ndarray], float]] = []

    def step(self, observation: Observation) -> Command:
        t0 = time.perf_counter()
        command = super().step(observation)
        self.ours_ms.append((time.perf_counter() - t0) * 1e3)
        self.terms.append(command.potentials)
        x, u = self.last_guess
        self.inputs.append((self.last_params.copy(), observation.ego.copy(), (x.copy(), u.copy()),
                            command.solver.prep_ms))
        return command


def replay_paper(driver: RecordingUDMC
                 ) -> tuple[list[float], int, list[dict[str, float]]]:
    """Solve every recorded step's NLP with the paper's configuration, warm-started from its
    own previous solution (shifted), as in its own closed loop; returns step times, failures
    and the cost terms of each solution."""
    assert driver.ocp is not None
    ctx = driver.context
    paper = UdmcOcp(replace(driver.ocp.config, solver="ipopt", max_iter=30,
                            paper_solver_options=True), ctx.vehicle, driver.ocp.rules, ctx.dt)
    plan: tuple[np.ndarray, np.ndarray] | None = None
    times, failures, terms = [], 0, []
    for params, ego, guess, prep_ms in driver.inputs:
        if plan is not None:
            x, u = shift_guess(*plan, ctx.vehicle, ctx.dt)
            x[0] = ego
        else:
            x, u = guess
        res = paper.solve(params, x, u, driver.v_max)
        times.append(prep_ms + res.solve_ms)
        failures += not res.success
        terms.append(res.terms)
        plan = (res.x, res.u) if res.success else None
    return times, failures, terms


def term_means(steps: list[dict[str, float]]) -> dict[str, float]:
    """Mean of each cost term over the steps, in the order of the cost table."""
    names = [t.name for t in COST_TERMS if steps and t.name in steps[0]]
    return {name: float(np.mean([s[name] for s in steps])) for name in names}


def stats(ms: list[float]) -> dict[str, float]:
    a = np.asarray(ms)
    return {"p50_ms": float(np.median(a)), "p99_ms": float(np.percentile(a, 99)),
            "max_ms": float(a.max())}


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("scenarios", nargs="*", default=list(BUILTIN))
    ap.add_argument("--json", type=Path, default=None, metavar="FILE")
    ap.add_argument("--max-time", type=float, default=None, metavar="S",
                    help="cut each episode after S simulated seconds")
    args = ap.parse_args()
    ours: list[float] = []
    paper: list[float] = []
    ours_terms: list[dict[str, float]] = []
    paper_terms: list[dict[str, float]] = []
    print(f"{'scenario':<12} {'steps':>6} {'end':>10}  {'ours p50/p99/max ms':>24}  "
          f"{'paper p50/p99/max ms':>24}  paper fails")
    for name in args.scenarios:
        driver = RecordingUDMC(UdmcConfig())
        result = run_episode(load_scenario(name), driver, max_time=args.max_time)
        paper_ms, paper_failures, replay_terms = replay_paper(driver)
        o, p = stats(driver.ours_ms), stats(paper_ms)
        print(f"{name:<12} {len(driver.ours_ms):>6} {result.summary['end_reason']:>10}  "
              f"{o['p50_ms']:7.2f} {o['p99_ms']:7.2f} {o['max_ms']:8.2f}  "
              f"{p['p50_ms']:7.2f} {p['p99_ms']:7.2f} {p['max_ms']:8.2f}  "
              f"{paper_failures:>5}", flush=True)
        ours += driver.ours_ms
        paper += paper_ms
        ours_terms += driver.terms
        paper_terms += replay_terms
    o, p = stats(ours), stats(paper)
    ratio = p["p50_ms"] / o["p50_ms"]
    print(f"\nall {len(ours)} steps: ours p50 {o['p50_ms']:.2f} ms, p99 {o['p99_ms']:.2f} ms, "
          f"max {o['max_ms']:.2f} ms | paper p50 {p['p50_ms']:.2f} ms, p99 {p['p99_ms']:.2f} ms, "
          f"max {p['max_ms']:.2f} ms | ratio p50 paper/ours {ratio:.2f}")
    mo, mp = term_means(ours_terms), term_means(paper_terms)
    print("mean cost terms (ours | paper): " + ", ".join(
        f"{name} {mo[name]:.3g} | {mp.get(name, float('nan')):.3g}" for name in mo))
    print("targets (ours): p50 <= 5 ms " + ("met" if o["p50_ms"] <= 5 else "NOT met")
          + ", p99 <= 20 ms " + ("met" if o["p99_ms"] <= 20 else "NOT met"))
    if args.json is not None:
        args.json.write_text(json.dumps({"ours": o, "paper": p, "ratio_p50": ratio,
                                              "terms": {"ours": mo, "paper": mp}}, indent=2)
                             + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
