"""What every command shares: exit codes, argument types, the one-line parser, progress."""

from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path

EXIT_RUN_FAILED = 1
EXIT_BAD_INPUT = 2


class UsageError(Exception):
    """A bad command-line argument."""


def seed_arg(text: str) -> int:
    from udmc_sumo.scenario import SEED_MAX

    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected an integer, got {text!r}") from None
    if not 0 <= value <= SEED_MAX:
        raise argparse.ArgumentTypeError(f"must be in [0, {SEED_MAX}], got {value}")
    return value


def positive_seconds(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number of seconds, got {text!r}") from None
    if not math.isfinite(value) or value <= 0:
        # nan compares false with every limit: it would switch the time limit off.
        raise argparse.ArgumentTypeError(f"must be positive and finite, got {text!r}")
    return value


def out_dir_arg(text: str) -> Path:
    if not text.strip():
        # Path("") is ".": the results would land in the current directory unannounced.
        raise argparse.ArgumentTypeError("empty folder name")
    return Path(text)


class OneLineParser(argparse.ArgumentParser):
    """argparse's errors as the tool's other errors: one line, exit 2."""

    def error(self, message: str) -> None:  # type: ignore[override]
        self.exit(EXIT_BAD_INPUT, f"udmc-sumo: error: {message} (see {self.prog} --help)\n")


def add_verbose(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("-v", "--verbose", action="store_true",
                        help="debug logging and tracebacks")


class ProgressLine:
    """One episode's progress on stderr: rewritten in place on a terminal, every 5 s of
    simulated time otherwise (logs)."""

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
