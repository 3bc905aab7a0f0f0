"""What every command shares: exit codes, argument types, the one-line parser, progress."""

from __future__ import annotations

import argparse
import math
import sys
from collections.abc import Callable
from pathlib import Path

EXIT_RUN_FAILED = 1
EXIT_BAD_INPUT = 2


class UsageError(Exception):
    """A bad command-line argument."""


def number_arg(*, low: float | None = None, strict: bool = False,
               what: str = "a number") -> Callable[[str], float]:
    """An argparse type: a finite float, at least ``low`` (above it if ``strict``). nan compares
    false with every limit, so it is refused rather than switching a limit off."""
    bound = ("positive" if strict and low == 0 else f">= {low:g}" if low is not None else "")

    def parse(text: str) -> float:
        try:
            value = float(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"expected {what}, got {text!r}") from None
        ok = math.isfinite(value) and (low is None or (value > low if strict else value >= low))
        if not ok:
            need = f"{bound} and finite" if bound else "finite"
            raise argparse.ArgumentTypeError(f"must be {need}, got {text!r}")
        return value

    return parse


def integer_arg(low: int, high: int | None = None) -> Callable[[str], int]:
    """An argparse type: an integer in ``[low, high]`` (no upper bound if ``high`` is None)."""

    def parse(text: str) -> int:
        try:
            value = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"expected an integer, got {text!r}") from None
        if value < low or (high is not None and value > high):
            need = f"in [{low}, {high}]" if high is not None else f">= {low}"
            raise argparse.ArgumentTypeError(f"must be {need}, got {value}")
        return value

    return parse


def seed_arg(text: str) -> int:
    from udmc_sumo.scenario import SEED_MAX

    return integer_arg(0, SEED_MAX)(text)


positive_seconds = number_arg(low=0, strict=True, what="a number of seconds")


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
