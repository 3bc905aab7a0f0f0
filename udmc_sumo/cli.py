"""Command line: ``udmc-sumo scenarios`` and ``udmc-sumo run SCENARIO``.

Argument parsing and reporting only; the work is in ``experiments``. Bad input gives one line on
stderr and a non-zero exit: 2 for a bad scenario or argument, 1 for a failed run, 130 / 143 for a
run ended by SIGINT / SIGTERM (its results written, see ``experiments.signals``).
"""

from __future__ import annotations

import argparse
import gc
import logging
import math
import os
import signal
import sys
import time
from pathlib import Path

from udmc_sumo import __version__
from udmc_sumo.experiments.signals import Interrupted, catch_interrupts

log = logging.getLogger("udmc_sumo")

EXIT_RUN_FAILED = 1
EXIT_BAD_INPUT = 2


class UsageError(Exception):
    """A bad command-line argument."""


def _seed(text: str) -> int:
    from udmc_sumo.scenario import SEED_MAX

    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected an integer, got {text!r}") from None
    if not 0 <= value <= SEED_MAX:
        raise argparse.ArgumentTypeError(f"must be in [0, {SEED_MAX}], got {value}")
    return value


def _positive_seconds(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number of seconds, got {text!r}") from None
    if not math.isfinite(value) or value <= 0:
        # nan compares false with every limit: it would switch the time limit off.
        raise argparse.ArgumentTypeError(f"must be positive and finite, got {text!r}")
    return value


def _out_dir(text: str) -> Path:
    if not text.strip():
        # Path("") is ".": the results would land in the current directory unannounced.
        raise argparse.ArgumentTypeError("empty folder name")
    return Path(text)


class _OneLineParser(argparse.ArgumentParser):
    """argparse's errors as the tool's other errors: one line, exit 2."""

    def error(self, message: str) -> None:  # type: ignore[override]
        self.exit(EXIT_BAD_INPUT, f"udmc-sumo: error: {message} (see {self.prog} --help)\n")


def _parser() -> argparse.ArgumentParser:
    from udmc_sumo.drivers import DRIVERS

    p = _OneLineParser(prog="udmc-sumo", description="UDMC on the SUMO traffic "
                                "simulator: run scenarios with a driver in closed loop.")
    p.add_argument("--version", action="version", version=f"udmc-sumo {__version__}")
    sub = p.add_subparsers(dest="command", required=True, metavar="COMMAND",
                           parser_class=_OneLineParser)

    sub.add_parser("scenarios", help="list the built-in scenarios, one per line")
    sub.add_parser("drivers", help="list the available drivers, one per line")
    table = sub.add_parser("table", help="results of many runs in the layout of the paper's "
                                         "Table III (Markdown)")
    table.add_argument("paths", nargs="+", type=Path, metavar="DIR",
                       help="run folders or summary.json files (folders searched recursively)")
    table.add_argument("--csv", type=Path, default=None, metavar="FILE",
                       help="also write the table as CSV")

    run = sub.add_parser("run", help="run one episode of a scenario",
                         description="Run one episode and write steps.parquet, summary.json and "
                                     "sumo.log into the output folder.")
    run.add_argument("scenario", metavar="SCENARIO",
                     help="a built-in scenario name (see 'udmc-sumo scenarios') or a .toml path")
    run.add_argument("--driver", default="sumo", choices=sorted(DRIVERS),
                     help="who drives the ego (default: sumo)")
    run.add_argument("--seed", type=_seed, default=None,
                     help="seed of SUMO and the random traffic (default: the scenario's)")
    run.add_argument("--out", type=_out_dir, default=None, metavar="DIR",
                     help="output folder (default: runs/SCENARIO-DRIVER-sSEED)")
    run.add_argument("--gui", action="store_true", help="watch it in sumo-gui (needs a display)")
    run.add_argument("--map", type=Path, default=None, metavar="PATH",
                     help="use this .xodr/.net.xml instead of the scenario's network file")
    run.add_argument("--max-time", type=_positive_seconds, default=None, metavar="S",
                     help="stop after S simulated seconds (default: the scenario's limit)")
    run.add_argument("-q", "--quiet", action="store_true", help="no progress line")
    udmc = run.add_argument_group("udmc driver options")
    udmc.add_argument("--predictor", choices=("igpr", "cv", "ctrv", "none"), default=None,
                      help="motion predictor of surrounding agents (default: igpr)")
    udmc.add_argument("--no-prediction", action="store_true",
                      help="agents stay where they are (the paper's w/o-prediction ablation)")
    udmc.add_argument("--vehicle-shape", choices=("ellipse", "double-circle"), default=None,
                      help="vehicle potential field (default: ellipse)")
    udmc.add_argument("--no-ttc", action="store_true", help="drop the TTC field (ablation)")
    udmc.add_argument("--no-yield", action="store_true",
                      help="no right-of-way rule at junctions: crossing traffic is left to the "
                           "vehicle fields alone, as in the paper (ablation)")
    udmc.add_argument("--uncertainty-aware", action="store_true",
                      help="widen agent fields by the predictor's standard deviation")
    udmc.add_argument("--solver", choices=("ipopt", "fatrop"), default=None,
                      help="NLP solver (default: fatrop, retried with ipopt on failure)")
    for sp in (run,):
        sp.add_argument("-v", "--verbose", action="store_true", help="debug logging and "
                        "tracebacks")
    return p


def _cmd_scenarios() -> int:
    from udmc_sumo.scenario import ScenarioError, builtin_scenarios, load_scenario

    for name, path in builtin_scenarios().items():
        try:
            s = load_scenario(path)
            net = s.network.stem
            line = f"{name:<20} {net:<12} {s.target_speed * 3.6:>4.0f} km/h  {s.description}"
        except ScenarioError as exc:
            line = f"{name:<20} (unavailable: {exc})"
        print(line)
    return 0


def _cmd_table(args: argparse.Namespace) -> int:
    from udmc_sumo.experiments.table import summaries_table, to_markdown

    try:
        frame = summaries_table(args.paths)
    except FileNotFoundError as exc:
        raise UsageError(str(exc)) from None
    if frame.empty:
        raise UsageError("no summary.json found under " + ", ".join(map(str, args.paths)))
    print(to_markdown(frame))
    if args.csv is not None:
        frame.to_csv(args.csv, index=False)
    return 0


def _cmd_drivers() -> int:
    from udmc_sumo.drivers import DRIVERS

    for name, (_, text) in DRIVERS.items():
        print(f"{name:<10} {text}")
    return 0


class _ProgressLine:
    def __init__(self, label: str, enabled: bool) -> None:
        self.label, self.enabled = label, enabled
        self.tty = sys.stderr.isatty()
        self.last = -1e9

    def __call__(self, t: float, limit: float, d_goal: float) -> None:
        if not self.enabled:
            return
        text = f"{self.label}: t = {t:6.2f} / {limit:.0f} s, {d_goal:7.1f} m to goal"
        if self.tty:
            sys.stderr.write("\r" + text)
            sys.stderr.flush()
        elif t - self.last >= 5.0:
            print(text, file=sys.stderr, flush=True)
            self.last = t

    def done(self) -> None:
        if self.enabled and self.tty:
            sys.stderr.write("\n")


def _cmd_run(args: argparse.Namespace) -> int:
    from udmc_sumo.drivers import make_driver
    from udmc_sumo.experiments.episode import run_episode
    from udmc_sumo.experiments.run_folder import check_run_folder
    from udmc_sumo.scenario import load_scenario

    scenario = load_scenario(args.scenario, network_override=args.map)
    seed = scenario.seed if args.seed is None else args.seed
    out = args.out or Path("runs") / f"{scenario.name}-{args.driver}-s{seed}"
    check_run_folder(out)
    try:
        driver = make_driver(args.driver, **_driver_options(args))
    except ValueError as exc:
        raise UsageError(str(exc)) from None
    progress = _ProgressLine(f"{scenario.name}/{args.driver}", not args.quiet)
    t0 = time.perf_counter()
    try:
        result = run_episode(scenario, driver, seed, out_dir=out, gui=args.gui,
                             max_time=args.max_time, progress=progress)
    finally:
        progress.done()
    s = result.summary
    outcome = (f"goal reached in {s['travel_time_s']:.2f} s" if s["reached_goal"]
               else f"ended by {s['end_reason']} at {s['sim_time_s']:.2f} s")
    print(f"{scenario.name} / {args.driver} / seed {seed}: {outcome}, "
          f"{s['collisions']} collision(s); wall {time.perf_counter() - t0:.1f} s; "
          f"results in {out}")
    return 0 if s["reached_goal"] else EXIT_RUN_FAILED


def _driver_options(args: argparse.Namespace) -> dict[str, object]:
    """Driver options given on the command line (only those the user set)."""
    opts: dict[str, object] = {}
    if args.no_prediction and args.predictor not in (None, "none"):
        raise UsageError("--no-prediction contradicts --predictor " + args.predictor)
    if args.no_prediction:
        opts["predictor"] = "none"
    elif args.predictor is not None:
        opts["predictor"] = args.predictor
    if args.vehicle_shape is not None:
        opts["vehicle_shape"] = args.vehicle_shape
    if args.no_ttc:
        opts["use_ttc"] = False
    if args.no_yield:
        opts["right_of_way"] = None
    if args.uncertainty_aware:
        opts["uncertainty_aware"] = True
    if args.solver is not None:
        opts["solver"] = args.solver
    return opts


def _stderr_handler() -> logging.Handler:
    """Log records to a duplicate of stderr: SUMO's messages are silenced by pointing fd 2 at
    /dev/null for a while, and the warnings logged meanwhile must still be seen."""
    try:
        stream = os.fdopen(os.dup(2), "w", buffering=1, encoding="utf-8", errors="replace")
    except OSError:  # no stderr to duplicate (closed): log to whatever sys.stderr is
        return logging.StreamHandler()
    return logging.StreamHandler(stream)


def _interrupted(exc: Interrupted) -> int:
    result = exc.result
    if result is not None and result.out_dir is not None:
        s = result.summary
        what = (f"at t = {s['sim_time_s']:.2f} s; partial results were written to "
                f"{result.out_dir}")
    else:
        what = "before the run started; no results were written"
    print(f"udmc-sumo: interrupted by {exc.name} {what}", file=sys.stderr)
    # A signal asks to stop now, and the files are written: skip the interpreter's last garbage
    # collection, which takes about 0.5 s over scikit-learn's and pandas' objects at exit.
    gc.freeze()
    return exc.exit_code


def main(argv: list[str] | None = None) -> int:
    with catch_interrupts():
        try:
            return _main(argv)
        except Interrupted as exc:
            return _interrupted(exc)
        except KeyboardInterrupt:  # a SIGINT raised by code with its own handler
            return _interrupted(Interrupted(signal.SIGINT))


def _main(argv: list[str] | None) -> int:
    args = _parser().parse_args(argv)
    verbose = getattr(args, "verbose", False)
    if not logging.getLogger().handlers:  # else basicConfig is a no-op: no stderr copy to leak
        logging.basicConfig(level=logging.DEBUG if verbose else logging.WARNING,
                            format="%(levelname)s %(name)s: %(message)s",
                            handlers=[_stderr_handler()])
    from udmc_sumo.experiments.run_folder import RunFolderError
    from udmc_sumo.maps.opendrive.convert import NetconvertError
    from udmc_sumo.scenario import ScenarioError

    try:
        if args.command == "scenarios":
            return _cmd_scenarios()
        if args.command == "drivers":
            return _cmd_drivers()
        if args.command == "table":
            return _cmd_table(args)
        return _cmd_run(args)
    except (ScenarioError, UsageError, RunFolderError, NetconvertError) as exc:
        # netconvert refusing the file is a broken network: bad input like a missing one.
        if verbose:
            raise
        print(f"udmc-sumo: error: {exc}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except Exception as exc:
        if verbose:
            raise
        from udmc_sumo.sim.session import SumoStartError
        from udmc_sumo.sumo_install import SumoNotFoundError

        if isinstance(exc, SumoStartError | SumoNotFoundError):
            print(f"udmc-sumo: error: {exc}", file=sys.stderr)  # says what to do already
        else:
            print(f"udmc-sumo: error: {type(exc).__name__}: {exc} (run with -v for details)",
                  file=sys.stderr)
        return EXIT_RUN_FAILED


if __name__ == "__main__":
    sys.exit(main())
