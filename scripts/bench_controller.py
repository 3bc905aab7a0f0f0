"""Wall time of the UDMC Driver's step: our solver configuration against the paper's.

    python scripts/bench_controller.py [--json FILE] [--max-time S] [SCENARIO ...]

Runs the four built-in scenarios (default) with the ``udmc`` driver in closed loop. At every
step, after our Driver has solved, the *same* NLP with the *same* parameters is solved again
with the paper's configuration: IPOPT, ``max_iter`` 30 and the authors' options (tol and
acceptable_tol 1e-8, no multiplier warm start), warm-started from its own previous solution.
So both are timed on identical inputs; our closed loop decides the trajectory. A Driver step is
the parameter preparation (shared) plus the solve. Prints median, p99 and max for both and the
ratio of the medians (paper over ours). Episodes run one after another so that timings are not
disturbed by each other (2-core machine).
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from dataclasses import replace
from pathlib import Path

import numpy as np

from udmc_sumo.control.ocp import UdmcOcp, shift_guess
from udmc_sumo.control.udmc import UdmcConfig, UDMCDriver
from udmc_sumo.driver import Command, DriverContext
from udmc_sumo.experiments.episode import run_episode
from udmc_sumo.observation import Observation
from udmc_sumo.scenario import load_scenario

BUILTIN = ("ml_acc", "roundabout", "sig_inter", "mix_t_u")


class ShadowedUDMC(UDMCDriver):
    """Our Driver, plus a timed solve of the paper's configuration on each step's inputs."""

    def reset(self, context: DriverContext) -> None:
        super().reset(context)
        assert self.ocp is not None
        self.paper = UdmcOcp(replace(self.ocp.config, solver="ipopt", max_iter=30,
                                     paper_solver_options=True), context.vehicle)
        self._paper_plan: tuple[np.ndarray, np.ndarray] | None = None
        self.ours_ms: list[float] = []
        self.paper_ms: list[float] = []
        self.paper_failures = 0

    def step(self, observation: Observation) -> Command:
        t0 = time.perf_counter()
        command = super().step(observation)
        self.ours_ms.append((time.perf_counter() - t0) * 1e3)
        if self._paper_plan is not None:
            x, u = shift_guess(*self._paper_plan, self.context.vehicle, self.context.dt)
            x[0] = observation.ego
        else:
            x, u = self.last_guess
        res = self.paper.solve(self.last_params, x, u, self.v_max)
        self.paper_ms.append(command.solver["prep_ms"] + res.solve_ms)
        self.paper_failures += not res.success
        self._paper_plan = (res.x, res.u) if res.success else None
        return command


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
    print(f"{'scenario':<12} {'steps':>6} {'end':>10}  {'ours p50/p99/max ms':>24}  "
          f"{'paper p50/p99/max ms':>24}  paper fails")
    for name in args.scenarios:
        driver = ShadowedUDMC(UdmcConfig())
        result = run_episode(load_scenario(name), driver, max_time=args.max_time)
        o, p = stats(driver.ours_ms), stats(driver.paper_ms)
        print(f"{name:<12} {len(driver.ours_ms):>6} {result.summary['end_reason']:>10}  "
              f"{o['p50_ms']:7.2f} {o['p99_ms']:7.2f} {o['max_ms']:8.2f}  "
              f"{p['p50_ms']:7.2f} {p['p99_ms']:7.2f} {p['max_ms']:8.2f}  "
              f"{driver.paper_failures:>5}", flush=True)
        ours += driver.ours_ms
        paper += driver.paper_ms
    o, p = stats(ours), stats(paper)
    ratio = p["p50_ms"] / o["p50_ms"]
    print(f"\nall {len(ours)} steps: ours p50 {o['p50_ms']:.2f} ms, p99 {o['p99_ms']:.2f} ms, "
          f"max {o['max_ms']:.2f} ms | paper p50 {p['p50_ms']:.2f} ms, p99 {p['p99_ms']:.2f} ms, "
          f"max {p['max_ms']:.2f} ms | ratio p50 paper/ours {ratio:.2f}")
    print("targets (ours): p50 <= 5 ms " + ("met" if o["p50_ms"] <= 5 else "NOT met")
          + ", p99 <= 20 ms " + ("met" if o["p99_ms"] <= 20 else "NOT met"))
    if args.json is not None:
        args.json.write_text(json.dumps({"ours": o, "paper": p, "ratio_p50": ratio}, indent=2)
                             + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
