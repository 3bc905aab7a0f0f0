"""``udmc-sumo sweep`` (many seeded trials into a resumable store) and ``udmc-sumo sweep-report``
(the store as the paper's Table V and the failures by class)."""

from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path
from typing import Any

from udmc_sumo.cli.common import (
    EXIT_RUN_FAILED,
    UsageError,
    add_verbose,
    out_dir_arg,
    positive_seconds,
)
from udmc_sumo.cli.driver_options import add_codegen_option


def seeds_arg(text: str) -> tuple[int, ...]:
    from udmc_sumo.experiments.sweep_spec import parse_seeds

    try:
        return parse_seeds(text)
    except ValueError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None


def list_arg(kind: type) -> Any:
    def parse(text: str) -> tuple[Any, ...]:
        try:
            return tuple(kind(v) for v in text.split(","))
        except ValueError:
            raise argparse.ArgumentTypeError(f"expected comma-separated "
                                             f"{kind.__name__}s, got {text!r}") from None
    return parse


def add_execution_options(p: argparse.ArgumentParser, max_time: bool = True) -> None:
    """Where and how trials run: shared by ``sweep``, ``compare`` and ``benchmark`` (whose
    routes have their own time limits: no ``--max-time``)."""
    p.add_argument("--out", type=out_dir_arg, required=True, metavar="DIR",
                   help="the sweep folder: trials/ (one record per trial), runs/, the report")
    p.add_argument("--workers", type=int, default=os.cpu_count() or 1, metavar="N",
                   help="trials at once on this machine (default: the number of cores)")
    p.add_argument("--scheduler", default=None, metavar="ADDRESS",
                   help="run the trials on this Dask distributed cluster instead")
    p.add_argument("--dask-local", type=int, default=None, metavar="N",
                   help="start a local Dask cluster of N workers (127.0.0.1) and use it")
    if max_time:
        p.add_argument("--max-time", type=positive_seconds, default=None, metavar="S",
                       help="cut every episode after S simulated seconds")
    p.add_argument("--trial-time-limit", type=positive_seconds, default=None, metavar="S",
                   help="wall seconds one trial may take before it is killed and recorded as "
                        "a time-out (default: 1800)")
    p.add_argument("--retry-failed", action="store_true",
                   help="run again the trials recorded as failed (time-out, died, error)")
    p.add_argument("-q", "--quiet", action="store_true", help="no progress bar")
    add_codegen_option(p)
    add_verbose(p)


def add_parser(sub: Any) -> None:
    p = sub.add_parser("sweep", help="run many seeded trials (resumable, local or Dask)",
                       description="Scenarios x driver variants x seeds x traffic x V2X "
                       "perturbations; defaults: the paper's Table V (4 built-in scenarios, "
                       "udmc, seeds 0-39, 100 vehicles 5 to 300 m away). Running it again runs "
                       "only the trials missing from --out.")
    p.add_argument("--spec", type=Path, default=None, metavar="FILE",
                   help="a TOML sweep file; the options below override what it says")
    p.add_argument("--scenarios", type=list_arg(str), default=None, metavar="A,B",
                   help="built-in names or .toml files")
    p.add_argument("--driver", action="append", default=None, metavar="VARIANT",
                   help="a driver with options, e.g. 'udmc --no-ttc' (repeat for several)")
    p.add_argument("--seeds", type=seeds_arg, default=None, help="N, A-B or A,B,C")
    p.add_argument("--vehicles", type=list_arg(int), default=None, metavar="N[,M]",
                   help="random vehicles (each value is swept)")
    p.add_argument("--pedestrians", type=list_arg(int), default=None, metavar="N[,M]",
                   help="random pedestrians on the sidewalks (each value is swept; default: "
                        "the scenario's own)")
    p.add_argument("--spawn-range", type=list_arg(float), default=None, metavar="MIN,MAX",
                   help="[m] distance from the ego where random vehicles and pedestrians "
                        "are spawned")
    p.add_argument("--position-noise", type=list_arg(float), default=None, metavar="SD[,SD]",
                   help="[m] Gaussian noise on agents' observed positions")
    p.add_argument("--speed-noise", type=list_arg(float), default=None, metavar="SD[,SD]",
                   help="[m/s] Gaussian noise on agents' observed speeds")
    p.add_argument("--latency-steps", type=list_arg(int), default=None, metavar="K[,K]",
                   help="the Driver sees the agents K control steps late (0.05 s each)")
    p.add_argument("--drop-probability", type=list_arg(float), default=None, metavar="P[,P]",
                   help="probability an agent's observation is lost in a step")
    add_execution_options(p)
    p.set_defaults(func=command)

    r = sub.add_parser("sweep-report", help="a sweep folder as the paper's Table V",
                       description="Success rate (95 %% CI), collisions, rule violations, "
                       "travel and step time per scenario and variant, the failures by class; "
                       "writes report.md, report.csv and success_vs_PARAM.png into DIR.")
    r.add_argument("dir", type=Path, metavar="DIR")
    r.add_argument("--no-figures", action="store_true", help="skip the figures")
    add_verbose(r)
    r.set_defaults(func=report_command)


def build_spec(args: argparse.Namespace) -> Any:
    from udmc_sumo.cli.variants import parse_variant
    from udmc_sumo.experiments.sweep_spec import SweepSpec, SweepSpecError, read_sweep_file

    try:
        spec = SweepSpec() if args.spec is None else read_sweep_file(args.spec, parse_variant)
        given: dict[str, Any] = {}
        if args.driver is not None:
            given["variants"] = tuple(parse_variant(v) for v in args.driver)
        for name, field in (("scenarios", "scenarios"), ("seeds", "seeds"),
                            ("vehicles", "vehicles"), ("pedestrians", "pedestrians"),
                            ("position_noise", "position_sd_m"),
                            ("speed_noise", "speed_sd_mps"), ("latency_steps", "latency_steps"),
                            ("drop_probability", "drop_probability"), ("max_time", "max_time")):
            if getattr(args, name) is not None:
                given[field] = getattr(args, name)
        if args.spawn_range is not None:
            if len(args.spawn_range) != 2:
                raise ValueError("--spawn-range: expected MIN,MAX")
            given["spawn_m"] = args.spawn_range
        spec = SweepSpec(**{**spec.__dict__, **given})
        spec.trials()  # every value's own check
    except (SweepSpecError, ValueError) as exc:
        raise UsageError(str(exc)) from None
    check_scenarios(spec.scenarios)
    return spec


def check_scenarios(names: tuple[str, ...]) -> None:
    from udmc_sumo.scenario import load_scenario

    for name in names:
        load_scenario(name)  # a ScenarioError is one line, exit 2


def executor(args: argparse.Namespace) -> Any:
    from udmc_sumo.experiments.sweep import DaskExecutor, LocalExecutor

    if args.scheduler is not None and args.dask_local is not None:
        raise UsageError("--scheduler and --dask-local exclude each other")
    if args.workers < 1 or (args.dask_local is not None and args.dask_local < 1):
        raise UsageError("--workers and --dask-local need at least 1")
    if args.scheduler is not None or args.dask_local is not None:
        from udmc_sumo.experiments.sweep import _distributed

        try:
            _distributed()
        except RuntimeError as exc:
            raise UsageError(str(exc)) from None
        return DaskExecutor(scheduler=args.scheduler, local_workers=args.dask_local or 2)
    return LocalExecutor(workers=args.workers)


def run_trials(trials: list[Any], args: argparse.Namespace) -> Any:
    """Run what is missing of ``trials`` into ``args.out`` with a progress bar; the outcome."""
    from udmc_sumo.experiments.signals import Interrupted
    from udmc_sumo.experiments.sweep import DEFAULT_TRIAL_TIME_LIMIT_S, run_sweep
    from udmc_sumo.experiments.trial_store import TrialStore

    ex = executor(args)
    todo = TrialStore(args.out).pending(trials, args.retry_failed)
    bar = None
    if not args.quiet and todo:
        from tqdm import tqdm

        bar = tqdm(total=len(todo), unit="trial", file=sys.stderr, dynamic_ncols=True,
                   desc=f"{len(trials) - len(todo)} stored")
    failed = 0

    def on_record(record: dict[str, Any]) -> None:
        nonlocal failed
        failed += record.get("status") != "ok"
        if bar is not None:
            bar.set_postfix_str(f"failed {failed}", refresh=False)
            bar.update(1)

    limit = args.trial_time_limit or DEFAULT_TRIAL_TIME_LIMIT_S
    try:
        return run_sweep(trials, args.out, ex, retry_failed=args.retry_failed,
                         time_limit_s=limit, on_record=on_record)
    except Interrupted as exc:
        if bar is not None:
            bar.close()
            bar = None
        stored = len(TrialStore(args.out).records())
        print(f"udmc-sumo: sweep stopped by {exc.name}; {stored} finished trial(s) are stored in "
              f"{args.out}: the same command runs the rest", file=sys.stderr)
        raise SweepStopped(exc.exit_code) from None
    finally:
        if bar is not None:
            bar.close()


class SweepStopped(Exception):
    """A signal ended the sweep (its message printed); ``code`` is the exit code."""

    def __init__(self, code: int) -> None:
        super().__init__(code)
        self.code = code


def command(args: argparse.Namespace) -> int:
    spec = build_spec(args)
    trials = spec.trials()
    try:
        outcome = run_trials(trials, args)
    except SweepStopped as exc:
        return exc.code
    print(f"sweep {args.out}: {outcome.total} trials, {outcome.skipped} already stored, "
          f"{outcome.ran} run ({outcome.failed} failed) in {outcome.wall_s / 60:.1f} min"
          + (f", {60 * outcome.ran / outcome.wall_s:.1f} trials/min" if outcome.ran else "")
          + f"; report: udmc-sumo sweep-report {args.out}")
    return EXIT_RUN_FAILED if outcome.failed else 0


def report_command(args: argparse.Namespace) -> int:
    from udmc_sumo.experiments.sweep_report import write_report
    from udmc_sumo.viz.index import write_index

    try:
        text, written = write_report(args.dir, figures=not args.no_figures)
    except FileNotFoundError as exc:
        raise UsageError(str(exc)) from None
    written = [*written, write_index(args.dir)]  # the tables above the runs' figures
    print(text)
    print("written: " + ", ".join(str(p) for p in written))
    return 0
