"""The Drivers' options on the command line, shared by every command that runs a driver."""

from __future__ import annotations

import argparse
import os

from udmc_sumo.cli.common import UsageError, integer_arg, number_arg
from udmc_sumo.drivers import UDMC_PRESETS
from udmc_sumo.prediction import PREDICTOR_NAMES


def add_driver_options(parser: argparse.ArgumentParser) -> None:
    udmc = parser.add_argument_group("udmc driver options")
    udmc.add_argument("--preset", choices=UDMC_PRESETS, default=None,
                      help="tuned: UDMC as shipped (default); paper: the paper's method alone, "
                           "every rule it does not have off, the TTC between centres")
    udmc.add_argument("--predictor", choices=PREDICTOR_NAMES, default=None,
                      help="motion predictor of surrounding agents (default: igpr; lstm, the "
                           "paper's ablation, needs PyTorch)")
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
    udmc.add_argument("--track-agents", action="store_true",
                      help="filter the agents' observed states (one Kalman filter each) before "
                           "prediction and fields use them; for noisy or late V2X observations")
    udmc.add_argument("--agent-position-sd", type=number_arg(low=0), default=None, metavar="SD",
                      help="[m] position noise of the observations the filter assumes (default "
                           "0.5); implies --track-agents")
    udmc.add_argument("--agent-speed-sd", type=number_arg(low=0), default=None, metavar="SD",
                      help="[m/s] speed noise of the observations the filter assumes (default "
                           "0.5); implies --track-agents")
    udmc.add_argument("--agent-latency-steps", type=integer_arg(0, 1000), default=None,
                      metavar="K", help="control steps the observations are late: the filter "
                                        "predicts the agents this far (default 0); implies "
                                        "--track-agents")
    udmc.add_argument("--solver", choices=("ipopt", "fatrop"), default=None,
                      help="NLP solver (default: fatrop, retried with ipopt on failure)")
    # Not --actuator-lag: that is the simulated vehicle's (plant options), and the two stay
    # independent, so that a controller told nothing meets a lagging car.
    udmc.add_argument("--mpc-actuator-lag", type=number_arg(low=0), default=None,
                      metavar="S",
                      help="[s] time constant of the first-order actuator lag the MPC models "
                           "(its state gains the applied acceleration and steering); default 0, "
                           "the paper's OCP. Independent of the plant's --actuator-lag")


CODEGEN_CHOICES = ("off", "cached", "build")
"""``control.solver_cache.CODEGEN_MODES`` (not imported: that module imports casadi)."""


def add_codegen_option(parser: argparse.ArgumentParser) -> None:
    """``--codegen``: how a UDMC driver's OCP is built, for this command and its workers."""
    parser.add_argument(
        "--codegen", choices=CODEGEN_CHOICES, default=None,
        help="UDMC's OCP compiled to C: build (compiled once per configuration into the "
             "solver cache, about a minute, then every run solves twice as fast), cached (only "
             "if already compiled), off (interpreted); default: $UDMC_SUMO_CODEGEN, else build")


def apply_codegen(args: argparse.Namespace) -> None:
    """A ``--codegen`` given becomes ``$UDMC_SUMO_CODEGEN`` (``OcpConfig.codegen``'s default),
    so the worker processes of a sweep build their OCPs the same way. Not a driver option: the
    build does not change the numbers, so it stays out of variant labels and trial keys."""
    if getattr(args, "codegen", None) is not None:
        os.environ["UDMC_SUMO_CODEGEN"] = args.codegen


def driver_options(args: argparse.Namespace) -> dict[str, object]:
    """Driver options given on the command line (only those the user set)."""
    opts: dict[str, object] = {}
    if args.preset is not None:
        opts["preset"] = args.preset
    if args.no_prediction and args.predictor not in (None, "none"):
        raise UsageError("--no-prediction contradicts --predictor " + args.predictor)
    if args.no_prediction:
        opts["predictor"] = "none"
    elif args.predictor is not None:
        if args.predictor == "lstm":
            from udmc_sumo.prediction.lstm import TORCH_HINT, torch_available

            if not torch_available():
                raise UsageError(f"--predictor lstm: {TORCH_HINT}")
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
    if args.mpc_actuator_lag is not None:
        opts["actuator_lag"] = args.mpc_actuator_lag
    told = {key: value for key, value in (
        ("agent_position_sd", args.agent_position_sd), ("agent_speed_sd", args.agent_speed_sd),
        ("agent_latency_steps", args.agent_latency_steps)) if value is not None}
    if args.track_agents or told:
        opts["track_agents"] = True
        opts.update(told)
    return opts
