"""Wall time of the UDMC Driver's step: our solver configuration against the paper's.

    python scripts/bench_controller.py [--json FILE] [--max-time S] [--codegen MODE] [--rti]
                                       [--agents N,N,...] [SCENARIO ...]

Runs the four built-in scenarios (default) with the ``udmc`` driver in closed loop, its OCP
compiled (``--codegen build``: compiled and cached on the first run, tens of seconds), timing
each ``Driver.step`` and recording the NLP it solved (parameters, initial guess). After each
episode the *same* NLPs are solved again, in order, by our configuration interpreted
(``codegen="off"``, the before of the compiled build) and by the paper's configuration: IPOPT,
``max_iter`` 30 and the authors' options (tol and acceptable_tol 1e-8, no multiplier warm
start), interpreted as the authors ran it, each warm-started from its own previous solution.
So all are timed on identical inputs; our closed loop decides the trajectory. A replayed step is
the parameter preparation (ours, the same work) plus its solve. The replay runs after the
episode rather than interleaved, so that neither
solver's timings are disturbed by the other's cache footprint (interleaved, ours measured
0.7 ms slower at the median). Prints median, p99 and max of each and the ratio of the medians
(paper over ours), and the mean of every cost term (``control.cost.COST_TERMS``, the names of
``Command.potentials``) over the steps of both, so a difference in time can be read against a
difference in the plans. Episodes run one after another (2-core machine).

Then the split of our step (``UDMCDriver.last_split_ms``: prediction, the rest of the
preparation, solve, fallback; mean and p50 over all steps), and its growth with the number of
agents in range: the first scenario's recorded observations are replayed open loop (the ego as
it drove) with their agents replaced by 0, 10, 20 and 30 synthetic vehicles (``--agents``) on a
fixed grid around the ego, 7 to 47 m away and moving with it, each replay by a fresh Driver
warm-starting from its own solutions; prints p50/p99 per count and p50 at the most over p50 at
none. The script imports this checkout, not an installed copy.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from dataclasses import replace
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # this checkout first

from udmc_sumo.control.cost import COST_TERMS
from udmc_sumo.control.ocp import OcpConfig, UdmcOcp, shift_guess
from udmc_sumo.control.solver_cache import CODEGEN_MODES
from udmc_sumo.control.udmc import UdmcConfig, UDMCDriver
from udmc_sumo.driver import Command, DriverContext
from udmc_sumo.experiments.episode import run_episode
from udmc_sumo.observation import HISTORY_LEN, Agent, AgentKind, Observation
from udmc_sumo.scenario import load_scenario

BUILTIN = ("ml_acc", "roundabout", "sig_inter", "mix_t_u")


class RecordingUDMC(UDMCDriver):
    """Our Driver, timed, recording each step's NLP inputs for the paper's configuration."""

    def reset(self, context: DriverContext) -> None:
        super().reset(context)
        self.ours_ms: list[float] = []
        self.terms: list[dict[str, float]] = []
        self.inputs: list[tuple[np.ndarray, np.ndarray, tuple[np.ndarray, np.ndarray], float]] = []
        self.splits: list[dict[str, float]] = []
        self.observations: list[Observation] = []

    def step(self, observation: Observation) -> Command:
        t0 = time.perf_counter()
        command = super().step(observation)
        self.ours_ms.append((time.perf_counter() - t0) * 1e3)
        self.splits.append(dict(self.last_split_ms))
        self.observations.append(observation)
        self.terms.append(command.potentials)
        x, u = self.last_guess
        self.inputs.append((self.last_params.copy(), observation.ego.copy(), (x.copy(), u.copy()),
                            command.solver.prep_ms))
        return command


def paper_config(ours: OcpConfig) -> OcpConfig:
    """The paper's solver configuration, interpreted as the authors ran it."""
    return replace(ours, solver="ipopt", max_iter=30, paper_solver_options=True, codegen="off",
                   rti=False)


def replay(driver: RecordingUDMC, config: OcpConfig
           ) -> tuple[list[float], int, list[dict[str, float]]]:
    """Solve every recorded step's NLP with the OCP configuration ``config``, warm-started from
    its own previous solution (shifted), as in its own closed loop; returns step times (our
    preparation plus its solve), failures and the cost terms of each solution."""
    assert driver.ocp is not None
    ctx = driver.context
    paper = UdmcOcp(config, ctx.vehicle, driver.ocp.rules, ctx.dt)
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


GRID_DX = (-40.0, -25.0, -10.0, 10.0, 25.0, 40.0)
GRID_DY = (-14.0, -10.5, -7.0, 7.0, 10.5)
"""Synthetic vehicles sit at these ego-frame offsets [m] (ahead, left positive): 30 places
in range of the vehicle fields (60 m), none in the ego's lane."""


def with_synthetic_vehicles(obs: Observation, count: int, order: np.ndarray, dt: float
                            ) -> Observation:
    """``obs`` with its agents replaced by ``count`` vehicles moving with the ego, taken from
    the grid in the fixed (shuffled) ``order``."""
    x, y, yaw, v = (float(obs.ego[i]) for i in range(4))
    c, s = np.cos(yaw), np.sin(yaw)
    grid = [(dx, dy) for dx in GRID_DX for dy in GRID_DY]
    back = np.arange(HISTORY_LEN - 1, -1, -1) * dt * v  # metres driven since each history row
    agents = []
    for i in order[:count]:
        dx, dy = grid[i]
        px, py = x + c * dx - s * dy, y + s * dx + c * dy
        hist = np.column_stack([px - c * back, py - s * back, np.full(HISTORY_LEN, yaw),
                                np.full(HISTORY_LEN, v * c), np.full(HISTORY_LEN, v * s)])
        agents.append(Agent(id=f"synthetic{i}", kind=AgentKind.VEHICLE,
                            pose=np.array([px, py, yaw]), velocity=np.array([v * c, v * s]),
                            speed=v, accel=0.0, length=4.7, width=1.85, history=hist))
    return replace(obs, agents=tuple(agents))


def agent_growth(recorded: RecordingUDMC, counts: list[int]) -> dict[int, dict[str, float]]:
    """Step times of fresh Drivers replaying ``recorded``'s observations with ``count``
    synthetic vehicles in range, for each count."""
    order = np.random.default_rng(0).permutation(len(GRID_DX) * len(GRID_DY))
    out = {}
    for count in counts:
        driver = UDMCDriver(recorded.config)
        driver.ocp = recorded.ocp  # the same configuration: no rebuild
        driver.reset(recorded.context)
        ms = []
        for obs in recorded.observations:
            seen = with_synthetic_vehicles(obs, count, order, recorded.context.dt)
            t0 = time.perf_counter()
            driver.step(seen)
            ms.append((time.perf_counter() - t0) * 1e3)
        out[count] = stats(ms)
    return out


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
    ap.add_argument("--codegen", default="build", choices=CODEGEN_MODES,
                    help="our OCP's build (OcpConfig.codegen; default: compiled, cached)")
    ap.add_argument("--rti", action="store_true",
                    help="our OCP as a real-time iteration (OcpConfig.rti: one SQP step a step)")
    ap.add_argument("--agents", default="0,10,20,30", metavar="N,N,...",
                    help="agent counts of the growth replay")
    args = ap.parse_args()
    args.agents = [int(n) for n in args.agents.split(",")]
    splits: list[dict[str, float]] = []
    interpreted: list[float] = []
    first: RecordingUDMC | None = None
    ours: list[float] = []
    paper: list[float] = []
    ours_terms: list[dict[str, float]] = []
    paper_terms: list[dict[str, float]] = []
    print(f"{'scenario':<12} {'steps':>6} {'end':>10}  {'ours p50/p99/max ms':>24}  "
          f"{'interpreted p50/p99/max':>24}  {'paper p50/p99/max ms':>24}  paper fails")
    ocp_config = replace(OcpConfig(), codegen=args.codegen)
    config = UdmcConfig(ocp=replace(ocp_config, rti=True) if args.rti else ocp_config)
    for name in args.scenarios:
        driver = RecordingUDMC(config)
        result = run_episode(load_scenario(name), driver, max_time=args.max_time)
        if driver.ocp is not None and not driver.ocp.compiled and args.codegen != "off":
            print("(ours is NOT compiled: see the log)")
        interp_ms, _, _ = replay(driver, replace(config.ocp, codegen="off"))
        paper_ms, paper_failures, replay_terms = replay(driver, paper_config(config.ocp))
        o, i, p = stats(driver.ours_ms), stats(interp_ms), stats(paper_ms)
        print(f"{name:<12} {len(driver.ours_ms):>6} {result.summary['end_reason']:>10}  "
              + "  ".join(f"{x['p50_ms']:7.2f} {x['p99_ms']:7.2f} {x['max_ms']:8.2f}"
                          for x in (o, i, p))
              + f"  {paper_failures:>5}", flush=True)
        ours += driver.ours_ms
        interpreted += interp_ms
        splits += driver.splits
        first = first or driver
        paper += paper_ms
        ours_terms += driver.terms
        paper_terms += replay_terms
    o, i, p = stats(ours), stats(interpreted), stats(paper)
    ratio = p["p50_ms"] / o["p50_ms"]
    print(f"\nall {len(ours)} steps: ours p50 {o['p50_ms']:.2f} ms, p99 {o['p99_ms']:.2f} ms, "
          f"max {o['max_ms']:.2f} ms | interpreted p50 {i['p50_ms']:.2f} ms, "
          f"p99 {i['p99_ms']:.2f} ms | paper p50 {p['p50_ms']:.2f} ms, p99 {p['p99_ms']:.2f} ms, "
          f"max {p['max_ms']:.2f} ms | ratio p50 paper/ours {ratio:.2f}")
    mo, mp = term_means(ours_terms), term_means(paper_terms)
    print("mean cost terms (ours | paper): " + ", ".join(
        f"{name} {mo[name]:.3g} | {mp.get(name, float('nan')):.3g}" for name in mo))
    split = {part: {"mean_ms": float(np.mean([s[part] for s in splits])),
                    "p50_ms": float(np.median([s[part] for s in splits]))}
             for part in splits[0]}
    print("step split (mean / p50 ms): " + ", ".join(
        f"{part} {v['mean_ms']:.2f} / {v['p50_ms']:.2f}" for part, v in split.items()))
    growth = agent_growth(first, args.agents)
    for count, g in growth.items():
        print(f"{count:>3} agents in range: p50 {g['p50_ms']:.2f} ms, p99 {g['p99_ms']:.2f} ms, "
              f"max {g['max_ms']:.2f} ms")
    counts = sorted(growth)
    rise = growth[counts[-1]]["p50_ms"] / growth[counts[0]]["p50_ms"]
    print(f"p50 growth {counts[0]} -> {counts[-1]} agents: {rise:.2f}x")
    print("targets (ours): p50 <= 1.5 ms " + ("met" if o["p50_ms"] <= 1.5 else "NOT met")
          + ", p99 <= 6 ms " + ("met" if o["p99_ms"] <= 6 else "NOT met")
          + ", paper/ours >= 4 " + ("met" if ratio >= 4 else "NOT met")
          + ", growth <= 1.5x " + ("met" if rise <= 1.5 else "NOT met"))
    if args.json is not None:
        args.json.write_text(json.dumps({"ours": o, "interpreted": i, "paper": p,
                                         "ratio_p50": ratio,
                                         "terms": {"ours": mo, "paper": mp}, "split": split,
                                         "agents": {str(k): v for k, v in growth.items()},
                                         "growth_p50": rise}, indent=2) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
