"""``udmc-sumo benchmark``: routes on a town (a leaderboard route file, or drawn at random),
each driven by every driver variant in the same traffic, scored by the CARLA leaderboard 1.0
rules (``metrics.leaderboard``). Resumable like a sweep: the same command runs only what is
missing from ``--out``."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Any

from udmc_sumo.cli.common import (
    EXIT_RUN_FAILED,
    UsageError,
    integer_arg,
    number_arg,
    seed_arg,
)

DEFAULT_LENGTHS_M = (200.0, 600.0)
"""Road length range of random routes [m] (issue 11)."""


def add_parser(sub: Any) -> None:
    from udmc_sumo.cli.sweep import add_execution_options, list_arg

    p = sub.add_parser(
        "benchmark", help="score drivers on routes of a town (CARLA leaderboard rules)",
        description="Drive routes on a town with each driver in the same seeded traffic and "
        "score them as the CARLA leaderboard 1.0 does: Route Completion, Infraction Penalty, "
        "Driving Score. Writes routes.csv, summary.json, benchmark.md, routes.xml and "
        "index.html into --out.")
    p.add_argument("--town", required=True, metavar="MAP",
                   help="an OpenDRIVE (.xodr) or SUMO (.net.xml) file, or a built-in network's "
                        "name (ml_acc, sig_inter, ...)")
    src = p.add_mutually_exclusive_group(required=True)
    src.add_argument("--route-file", type=Path, metavar="ROUTES.xml",
                     help="a CARLA leaderboard 1.0 route file (its routes for this town)")
    src.add_argument("--routes", type=integer_arg(1, 10000), metavar="N",
                     help="draw N random routes (seeded by --seed)")
    p.add_argument("--seed", type=seed_arg, default=0, metavar="S",
                   help="seeds the random routes; route k's traffic has seed S + k (default 0)")
    p.add_argument("--lengths", type=list_arg(float), default=DEFAULT_LENGTHS_M,
                   metavar="MIN,MAX", help="[m] road length of random routes (default 200,600)")
    p.add_argument("--driver", action="append", default=None, metavar="VARIANT",
                   help="a driver with options, e.g. 'udmc --no-ttc' (repeat for several; "
                        "default udmc)")
    p.add_argument("--vehicles", type=integer_arg(0, 1000), default=40, metavar="N",
                   help="random background vehicles (default 40)")
    p.add_argument("--pedestrians", type=integer_arg(0, 1000), default=0, metavar="N",
                   help="random pedestrians on the sidewalks near each route's start "
                        "(default 0)")
    p.add_argument("--spawn-range", type=list_arg(float), default=(10.0, 200.0),
                   metavar="MIN,MAX",
                   help="[m] distance from the ego where they are spawned (default 10,200)")
    p.add_argument("--target-speed", type=number_arg(low=0, strict=True, what="a speed"),
                   default=30.0, metavar="KMH",
                   help="the ego's cruise speed, capped by each lane's limit (default 30)")
    add_execution_options(p, max_time=False)
    p.set_defaults(func=command)


def resolve_town(text: str) -> Path:
    """The map file of ``--town``: a file, or a built-in network's name."""
    from udmc_sumo.resources import builtin_dir

    path = Path(text).expanduser()
    if path.is_file():
        return path.resolve()
    builtin = builtin_dir("networks") / f"{text}.xodr"
    if builtin.is_file():
        return builtin.resolve()
    names = ", ".join(sorted(p.stem for p in builtin_dir("networks").glob("*.xodr")))
    raise UsageError(f"--town: {text!r} is neither a map file nor a built-in network "
                     f"({names})")


def build_benchmark(args: argparse.Namespace) -> Any:
    """The benchmark the arguments ask for (its routes snapped and planned)."""
    from udmc_sumo.cli.variants import parse_variant
    from udmc_sumo.experiments.benchmark import Benchmark, file_routes
    from udmc_sumo.experiments.route_trials import RouteTraffic, load_town
    from udmc_sumo.maps.random_routes import draw_routes
    from udmc_sumo.maps.route_file import plan_route

    town = resolve_town(args.town)
    try:
        variants = tuple(parse_variant(v) for v in (args.driver or ["udmc"]))
        if len({v.label for v in variants}) < len(variants):
            raise ValueError("--driver: the same variant is given twice")
        if len(args.spawn_range) != 2 or len(args.lengths) != 2:
            raise ValueError("--spawn-range and --lengths take MIN,MAX")
        traffic = RouteTraffic(vehicles=args.vehicles, spawn_min_m=args.spawn_range[0],
                               spawn_max_m=args.spawn_range[1],
                               target_speed_kmh=args.target_speed,
                               pedestrians=args.pedestrians)
    except ValueError as exc:
        raise UsageError(str(exc)) from None
    network = load_town(town)
    name = town.name.removesuffix(".net.xml").removesuffix(".xodr")
    try:
        if args.route_file is not None:
            if not args.route_file.is_file():
                raise ValueError(f"--route-file: {args.route_file} not found")
            specs, planned = file_routes(network, args.route_file, name)
            source = str(args.route_file)
        else:
            drawn = draw_routes(network, args.routes, args.seed, *args.lengths, town=name)
            specs = [p.to_spec(network.net_offset) for p in drawn]
            # What every trial's process will plan from the spec, so the report matches it.
            planned = [plan_route(network, s) for s in specs]
            source = f"random {args.routes} seed {args.seed} {args.lengths[0]:g}-" \
                     f"{args.lengths[1]:g} m"
    except ValueError as exc:
        raise UsageError(str(exc)) from None
    return Benchmark(town=town, specs=tuple(specs), routes=tuple(planned), variants=variants,
                     seed=args.seed, traffic=traffic, source=source)


def command(args: argparse.Namespace) -> int:
    from udmc_sumo.cli.sweep import SweepStopped, run_trials
    from udmc_sumo.experiments.benchmark import write_results, write_routes_xml
    from udmc_sumo.viz.index import write_index

    bench = build_benchmark(args)
    args.out.mkdir(parents=True, exist_ok=True)
    written = [write_routes_xml(bench, args.out)]
    snaps = [d for r in bench.routes for d in r.snap_distances]
    print(f"benchmark {bench.town.name}: {len(bench.routes)} route(s), "
          f"{sum(r.length_m for r in bench.routes) / 1000:.1f} km, waypoints snapped within "
          f"{max(snaps):.2f} m; drivers: {', '.join(v.label for v in bench.variants)}",
          file=sys.stderr)
    trials = bench.trials()
    try:
        outcome = run_trials(trials, args)
    except SweepStopped as exc:
        return exc.code
    table, files, n_errors = write_results(bench, trials, args.out)
    written += [*files, write_index(args.out)]
    print(table)
    print(f"{outcome.ran} run(s) ({outcome.failed} failed) and {outcome.skipped} stored, in "
          f"{outcome.wall_s / 60:.1f} min; written: " + ", ".join(str(p) for p in written))
    if n_errors:
        print(f"udmc-sumo: {n_errors} route run(s) ended in an error (scored 0; see "
              f"{args.out / 'routes.csv'}); --retry-failed runs them again", file=sys.stderr)
    return EXIT_RUN_FAILED if n_errors else 0
