"""``udmc-sumo identify LOG``: fit the bicycle model's parameters to a driving log."""

from __future__ import annotations

import argparse
import json
from pathlib import Path
from typing import Any

from udmc_sumo.cli.common import (
    EXIT_RUN_FAILED,
    UsageError,
    add_verbose,
    integer_arg,
    number_arg,
)

_POSITIVE = number_arg(low=0, strict=True)

_UNITS = {"kf": "N/rad", "kr": "N/rad", "lf": "m", "lr": "m", "m": "kg", "Iz": "kg m^2"}




def add_parser(sub: Any) -> None:
    from udmc_sumo.identification.fit import FitConfig

    d = FitConfig()
    p = sub.add_parser(
        "identify", help="fit kf, kr, lf, lr, m, Iz of the bicycle model to a driving log",
        description="Fit the dynamic bicycle model (paper eq. 1) to LOG with SLSQP: lf + lr = "
                    "wheelbase, negative cornering stiffnesses, mass and inertia in ranges. "
                    "The first part of the log is fitted, the rest held out for the error. "
                    "The model cannot tell the mass from a log (kf, kr, m, Iz scaled together "
                    "predict the same): give --mass for a unique answer.")
    p.add_argument("log", type=Path, metavar="LOG",
                   help="a run's steps.parquet, or a CSV with time, x, y, yaw, vx, vy, "
                        "yaw_rate, acceleration, steering (SI units, radians)")
    p.add_argument("--json", type=Path, default=None, metavar="FILE",
                   help='write {"params": {...}, "fit": {...}} to FILE')
    p.add_argument("--wheelbase", type=_POSITIVE, default=d.wheelbase, metavar="L",
                   help=f"lf + lr [m] (default {d.wheelbase:g})")
    p.add_argument("--multi-step", type=integer_arg(1, 200), default=1, metavar="K",
                   help="fit the K-step prediction error (default 1: one-step)")
    p.add_argument("--mass", type=_POSITIVE, default=None, metavar="KG",
                   help="the known mass (default: free within --mass-range)")
    p.add_argument("--mass-range", type=_POSITIVE, nargs=2, default=d.mass_range,
                   metavar=("LO", "HI"), help="mass bounds [kg] (default %(default)s)")
    p.add_argument("--inertia-range", type=_POSITIVE, nargs=2, default=d.inertia_range,
                   metavar=("LO", "HI"), help="Iz bounds [kg m^2] (default %(default)s)")
    p.add_argument("--stiffness-range", type=_POSITIVE, nargs=2, default=d.stiffness_range,
                   metavar=("LO", "HI"),
                   help="bounds of |kf|, |kr| [N/rad]; both are negative in the model "
                        "(default %(default)s)")
    p.add_argument("--test-fraction", type=float, default=d.test_fraction, metavar="F",
                   help="last part of the log held out (default %(default)s)")
    p.add_argument("--figure", type=Path, default=None, metavar="FILE",
                   help="measured against predicted states (default: LOG's folder, "
                        "identify.png)")
    p.add_argument("--no-figure", action="store_true", help="no figure")
    add_verbose(p)
    p.set_defaults(func=command)


def command(args: argparse.Namespace) -> int:
    from udmc_sumo.identification.drive_log import DriveLogError, read_drive_log
    from udmc_sumo.identification.fit import FitConfig, held_out_prediction, identify
    from udmc_sumo.sim.plant import params_dict

    try:
        config = FitConfig(wheelbase=args.wheelbase, horizon=args.multi_step, mass=args.mass,
                           mass_range=tuple(args.mass_range),
                           inertia_range=tuple(args.inertia_range),
                           stiffness_range=tuple(args.stiffness_range),
                           test_fraction=args.test_fraction)
    except ValueError as exc:
        raise UsageError(str(exc)) from None
    try:
        drive = read_drive_log(args.log)
        result = identify(drive, config)
    except DriveLogError as exc:
        raise UsageError(str(exc)) from None
    ahead = "one-step" if config.horizon == 1 else f"{config.horizon}-step"
    state = ("converged" if result.success else "did NOT converge") + \
        f" in {result.iterations} iterations"
    print(f"identified from {args.log}: {result.train_samples} fitted and "
          f"{result.test_samples} held-out samples, {ahead} error, SLSQP {state}")
    initial = params_dict(result.initial)
    for name, value in params_dict(result.params).items():
        print(f"  {name:<3} = {value:14.4f} {_UNITS[name]:<7} (initial {initial[name]:.4f})")
    for label, rmse in (("fitted", result.rmse_test), ("initial", result.rmse_test_initial)):
        print(f"held-out {ahead} RMSE, {label:<7}: "
              + ", ".join(f"{k} {v:.4g}" for k, v in rmse.items()))
    for note in result.notes:
        print(f"note: {note}")
    if args.json is not None:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps(result.as_json(config), indent=2) + "\n",
                             encoding="utf-8")
        print(f"json: {args.json}")
    if not args.no_figure:
        from udmc_sumo.viz.identify_figure import plot_identification

        figure = args.figure or args.log.parent / "identify.png"
        t, measured, predicted = held_out_prediction(drive, result.params, config)
        plot_identification(t, measured, predicted, config.horizon, figure,
                            title=f"{args.log.name}: held-out states, {ahead} prediction")
        print(f"figure: {figure}")
    return 0 if result.success else EXIT_RUN_FAILED
