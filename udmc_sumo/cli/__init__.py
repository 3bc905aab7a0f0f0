"""Command line: ``udmc-sumo COMMAND``. One module per command (``run``, ``listing`` ...), each
with ``add_parser(sub)`` that registers its sub-parser and sets ``func``.

Argument parsing and reporting only; the work is in ``experiments``. Bad input gives one line on
stderr and a non-zero exit: 2 for a bad scenario or argument, 1 for a failed run, 130 / 143 for a
run ended by SIGINT / SIGTERM (its results written, see ``experiments.signals``).
"""

from __future__ import annotations

import gc
import logging
import os
import signal
import sys
from collections.abc import Callable
from typing import Any

from udmc_sumo import __version__
from udmc_sumo.cli import benchmark, compare, identify, listing, plot, run, sweep
from udmc_sumo.cli.common import EXIT_BAD_INPUT, EXIT_RUN_FAILED, OneLineParser, UsageError
from udmc_sumo.cli.driver_options import apply_codegen
from udmc_sumo.experiments.signals import Interrupted, catch_interrupts

log = logging.getLogger("udmc_sumo")

COMMANDS: tuple[Callable[[Any], None], ...] = (listing.add_parser, run.add_parser,
                                               plot.add_parser, identify.add_parser,
                                               sweep.add_parser, compare.add_parser,
                                               benchmark.add_parser)
"""Each command module's ``add_parser``, in the order ``--help`` lists them."""


def _parser() -> OneLineParser:
    p = OneLineParser(prog="udmc-sumo", description="UDMC on the SUMO traffic "
                               "simulator: run scenarios with a driver in closed loop.")
    p.add_argument("--version", action="version", version=f"udmc-sumo {__version__}")
    sub = p.add_subparsers(dest="command", required=True, metavar="COMMAND",
                           parser_class=OneLineParser)
    for add in COMMANDS:
        add(sub)
    return p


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
    apply_codegen(args)
    verbose = getattr(args, "verbose", False)
    if not logging.getLogger().handlers:  # else basicConfig is a no-op: no stderr copy to leak
        logging.basicConfig(level=logging.DEBUG if verbose else logging.WARNING,
                            format="%(levelname)s %(name)s: %(message)s",
                            handlers=[_stderr_handler()])
    from udmc_sumo.experiments.run_folder import RunFolderError
    from udmc_sumo.maps.opendrive.convert import NetconvertError
    from udmc_sumo.scenario import ScenarioError

    try:
        return int(args.func(args))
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

