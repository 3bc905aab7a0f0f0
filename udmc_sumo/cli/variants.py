"""A driver variant as text, ``"udmc --no-ttc --predictor cv"``: the driver's name and the
options ``udmc-sumo run`` takes, checked at once (an unknown driver or option is one line)."""

from __future__ import annotations

import argparse
import shlex

from udmc_sumo.cli.common import UsageError
from udmc_sumo.cli.driver_options import add_driver_options, driver_options
from udmc_sumo.experiments.sweep_spec import Variant


class _RaisingParser(argparse.ArgumentParser):
    def error(self, message: str) -> None:  # type: ignore[override]
        raise ValueError(message)


def parse_variant(text: str) -> Variant:
    """``Variant`` of ``text``; ValueError naming the variant when it cannot run."""
    from udmc_sumo.drivers import DRIVERS, make_driver

    try:
        words = shlex.split(text)
    except ValueError as exc:
        raise ValueError(f"driver variant {text!r}: {exc}") from None
    if not words:
        raise ValueError("empty driver variant")
    name, rest = words[0], words[1:]
    if name not in DRIVERS:
        raise ValueError(f"driver variant {text!r}: unknown driver '{name}' (known: "
                         f"{', '.join(sorted(DRIVERS))})")
    parser = _RaisingParser(prog=name, add_help=False)
    add_driver_options(parser)
    try:
        options = driver_options(parser.parse_args(rest))
    except (ValueError, UsageError) as exc:
        raise ValueError(f"driver variant {text!r}: {exc}") from None
    try:
        make_driver(name, **options)  # the driver's own checks of its options, before any run
    except ValueError as exc:
        raise ValueError(f"driver variant {text!r}: {exc}") from None
    return Variant(driver=name, options=options, label=" ".join(words))
