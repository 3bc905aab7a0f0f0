"""The simulated vehicle's options (``sim.plant.PlantConfig``) on the command line, for every
command that runs episodes."""

from __future__ import annotations

import argparse

from udmc_sumo.cli.common import UsageError, number_arg
from udmc_sumo.sim.plant import MAX_MODEL_ERROR, PlantConfig

_FINITE = number_arg()



def add_plant_options(parser: argparse.ArgumentParser) -> None:
    g = parser.add_argument_group(
        "simulated vehicle (plant) options",
        "the ego SUMO shows is moved by a plant that may differ from the controller's model "
        "(moved-mode drivers such as udmc)")
    g.add_argument("--model-error", type=_FINITE, default=0.0, metavar="F",
                   help=f"kf, kr, lf, m, Iz each off by a seeded factor in [1-F, 1+F], "
                        f"lr = wheelbase - lf (0 <= F <= {MAX_MODEL_ERROR}; default 0)")
    g.add_argument("--actuator-lag", type=_FINITE, default=0.0, metavar="S",
                   help="first-order lag of acceleration and steering, time constant S "
                        "seconds (default 0)")
    g.add_argument("--plant-seed", type=int, default=None, metavar="N",
                   help="seed of the parameter draw (default: the episode's seed)")
    g.add_argument("--accel-limits", type=_FINITE, nargs=2, default=None,
                   metavar=("MIN", "MAX"),
                   help="applied acceleration limits [m/s^2], MIN < 0 < MAX (default: none)")
    g.add_argument("--steer-limit", type=_FINITE, default=None, metavar="RAD",
                   help="applied steering angle limit either side [rad] (default: none)")
    g.add_argument("--accel-rate-limit", type=_FINITE, default=None, metavar="J",
                   help="fastest change of the applied acceleration [m/s^3] (default: none)")
    g.add_argument("--steer-rate-limit", type=_FINITE, default=None, metavar="R",
                   help="fastest change of the applied steering [rad/s] (default: none)")


def plant_config(args: argparse.Namespace) -> PlantConfig:
    """The PlantConfig the options describe (UsageError naming a bad value)."""
    lo, hi = args.accel_limits if args.accel_limits is not None else (None, None)
    try:
        return PlantConfig(model_error=args.model_error, actuator_lag_s=args.actuator_lag,
                           accel_min=lo, accel_max=hi, steer_max=args.steer_limit,
                           accel_rate_max=args.accel_rate_limit,
                           steer_rate_max=args.steer_rate_limit, seed=args.plant_seed)
    except ValueError as exc:
        raise UsageError(str(exc)) from None
