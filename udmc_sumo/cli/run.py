"""``udmc-sumo run SCENARIO``: one episode, its files in a run folder."""

from __future__ import annotations

import argparse
import shlex
import time
from pathlib import Path
from typing import Any

from udmc_sumo.cli.common import (
    EXIT_RUN_FAILED,
    ProgressLine,
    UsageError,
    add_verbose,
    out_dir_arg,
    positive_seconds,
    seed_arg,
)
from udmc_sumo.cli.driver_options import add_codegen_option, add_driver_options, driver_options
from udmc_sumo.cli.plant_options import add_plant_options, plant_config


def add_parser(sub: Any) -> None:
    from udmc_sumo.drivers import DRIVERS

    run = sub.add_parser("run", help="run one episode of a scenario",
                         description="Run one episode and write steps.parquet, summary.json and "
                                     "sumo.log into the output folder.")
    run.add_argument("scenario", metavar="SCENARIO",
                     help="a built-in scenario name (see 'udmc-sumo scenarios') or a .toml path")
    run.add_argument("--driver", default="sumo", choices=sorted(DRIVERS),
                     help="who drives the ego (default: sumo)")
    run.add_argument("--seed", type=seed_arg, default=None,
                     help="seed of SUMO and the random traffic (default: the scenario's)")
    run.add_argument("--out", type=out_dir_arg, default=None, metavar="DIR",
                     help="output folder (default: runs/SCENARIO-DRIVER-sSEED)")
    run.add_argument("--gui", action="store_true", help="watch it in sumo-gui (needs a display)")
    run.add_argument("--map", type=Path, default=None, metavar="PATH",
                     help="use this .xodr/.net.xml instead of the scenario's network file")
    run.add_argument("--max-time", type=positive_seconds, default=None, metavar="S",
                     help="stop after S simulated seconds (default: the scenario's limit)")
    run.add_argument("--plots", action="store_true",
                     help="draw the overview and the replay into the output folder afterwards")
    run.add_argument("--sumo-args", default="", metavar="'ARGS'",
                     help="further options for SUMO, one quoted string, e.g. "
                          "\"--fcd-output fcd.xml --device.ssm.probability 1\"")
    run.add_argument("-q", "--quiet", action="store_true", help="no progress line")
    add_driver_options(run)
    add_codegen_option(run)
    add_plant_options(run)
    add_verbose(run)
    run.set_defaults(func=command)


def command(args: argparse.Namespace) -> int:
    from udmc_sumo.drivers import make_driver
    from udmc_sumo.experiments.episode import run_episode
    from udmc_sumo.experiments.run_folder import check_run_folder
    from udmc_sumo.scenario import load_scenario

    sumo_args = _sumo_args(args.sumo_args)
    scenario = load_scenario(args.scenario, network_override=args.map)
    seed = scenario.seed if args.seed is None else args.seed
    out = args.out or Path("runs") / f"{scenario.name}-{args.driver}-s{seed}"
    check_run_folder(out)
    plant = plant_config(args)
    try:
        driver = make_driver(args.driver, **driver_options(args))
    except ValueError as exc:
        raise UsageError(str(exc)) from None
    progress = ProgressLine(f"{scenario.name}/{args.driver}", not args.quiet)
    t0 = time.perf_counter()
    try:
        result = run_episode(scenario, driver, seed, out_dir=out, gui=args.gui,
                             max_time=args.max_time, plant=plant, progress=progress,
                             sumo_args=sumo_args)
    finally:
        progress.done()
    s = result.summary
    outcome = (f"goal reached in {s['travel_time_s']:.2f} s" if s["reached_goal"]
               else f"ended by {s['end_reason']} at {s['sim_time_s']:.2f} s")
    print(f"{scenario.name} / {args.driver} / seed {seed}: {outcome}, "
          f"{s['collisions']} collision(s); wall {time.perf_counter() - t0:.1f} s; "
          f"results in {out}")
    if args.plots:
        from udmc_sumo.cli.plot import make_plots

        print("wrote " + ", ".join(str(p) for p in make_plots(out)))
    return 0 if s["reached_goal"] else EXIT_RUN_FAILED


def _sumo_args(text: str) -> tuple[str, ...]:
    """``--sumo-args``: split like a shell; options the session sets itself are refused."""
    from udmc_sumo.sim.session import clashing_options

    try:
        args = tuple(shlex.split(text))
    except ValueError as exc:
        raise UsageError(f"--sumo-args: {exc}") from None
    clash = clashing_options(args)
    if clash:
        raise UsageError(f"--sumo-args: {', '.join(clash)} cannot be changed: udmc-sumo sets it "
                         "itself (the closed loop depends on it; see --seed, --out)")
    return args
