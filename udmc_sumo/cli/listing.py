"""``udmc-sumo scenarios``, ``udmc-sumo drivers`` and ``udmc-sumo table DIR...``."""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

from udmc_sumo.cli.common import UsageError


def add_parser(sub: Any) -> None:
    sub.add_parser("scenarios", help="list the built-in scenarios, one per line"
                   ).set_defaults(func=scenarios)
    sub.add_parser("drivers", help="list the available drivers, one per line"
                   ).set_defaults(func=drivers)
    table = sub.add_parser("table", help="results of many runs in the layout of the paper's "
                                         "Table III (Markdown)")
    table.add_argument("paths", nargs="+", type=Path, metavar="DIR",
                       help="run folders or summary.json files (folders searched recursively)")
    table.add_argument("--csv", type=Path, default=None, metavar="FILE",
                       help="also write the table as CSV")
    table.set_defaults(func=summaries)


def scenarios(args: argparse.Namespace) -> int:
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


def drivers(args: argparse.Namespace) -> int:
    from udmc_sumo.drivers import DRIVERS

    for name, (_, text) in DRIVERS.items():
        print(f"{name:<10} {text}")
    return 0


def summaries(args: argparse.Namespace) -> int:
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
