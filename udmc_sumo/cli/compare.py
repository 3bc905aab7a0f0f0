"""``udmc-sumo compare``: drivers and ablations on scenarios x seeds, on the sweep's engine and
store, written as the paper's Tables III (methods) and IV (ablations)."""

from __future__ import annotations

import argparse
from typing import Any

from udmc_sumo.cli.common import EXIT_RUN_FAILED, UsageError

METHODS = ("udmc", "udmc --preset paper", "fsm", "rss", "sumo")
"""Table III's rows by default; the first is the full method Table IV ablates."""
ABLATIONS = ("udmc --no-prediction", "udmc --vehicle-shape double-circle", "udmc --no-ttc")
SEEDS = "0-4"


def add_parser(sub: Any) -> None:
    from udmc_sumo.cli.sweep import add_execution_options, list_arg, seeds_arg

    p = sub.add_parser("compare", help="methods and ablations as the paper's Tables III and IV",
                       description="Runs every variant on every scenario and seed (the scenarios' "
                       "own traffic), resumable like 'sweep', and writes compare.md, "
                       "table_iii.md/.csv and table_iv.md/.csv into --out. Defaults: methods "
                       f"{', '.join(METHODS)}; ablations {', '.join(ABLATIONS)}; the four "
                       f"built-in scenarios; seeds {SEEDS}.")
    p.add_argument("--method", action="append", default=None, metavar="VARIANT",
                   help="a driver with options for Table III (repeat; the first is the full "
                        "method of Table IV)")
    p.add_argument("--ablation", action="append", default=None, metavar="VARIANT",
                   help="a variant for Table IV (repeat); --ablation none for no Table IV")
    p.add_argument("--scenarios", type=list_arg(str), default=None, metavar="A,B")
    p.add_argument("--seeds", type=seeds_arg, default=seeds_arg(SEEDS), help="N, A-B or A,B,C")
    add_execution_options(p)
    p.set_defaults(func=command)


def command(args: argparse.Namespace) -> int:
    from udmc_sumo.cli.sweep import SweepStopped, check_scenarios, run_trials
    from udmc_sumo.cli.variants import parse_variant
    from udmc_sumo.experiments.compare_tables import write_compare_tables
    from udmc_sumo.experiments.sweep_spec import TABLE_V_SCENARIOS, SweepSpec
    from udmc_sumo.viz.index import write_index

    methods = tuple(args.method or METHODS)
    ablations = () if args.ablation == ["none"] else tuple(args.ablation or ABLATIONS)
    try:
        variant_of = {text: parse_variant(text) for text in dict.fromkeys((*methods, *ablations))}
    except ValueError as exc:
        raise UsageError(str(exc)) from None
    scenarios = args.scenarios or TABLE_V_SCENARIOS
    check_scenarios(scenarios)
    unique = {v.label: v for v in variant_of.values()}
    spec = SweepSpec(scenarios=scenarios, variants=tuple(unique.values()), seeds=args.seeds,
                     vehicles=(None,), spawn_m=(None, None), max_time=args.max_time)
    trials = spec.trials()
    try:
        outcome = run_trials(trials, args)
    except SweepStopped as exc:
        return exc.code
    text, written = write_compare_tables(
        args.out, [variant_of[m].label for m in methods], [variant_of[a].label for a in ablations],
        keys={t.key for t in trials})
    written = [*written, write_index(args.out)]
    print(text)
    print(f"{outcome.ran} trial(s) run ({outcome.failed} failed), {outcome.skipped} stored; "
          "written: " + ", ".join(str(p) for p in written))
    return EXIT_RUN_FAILED if outcome.failed else 0

