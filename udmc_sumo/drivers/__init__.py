"""Drivers behind the one ``Driver`` protocol, found by name."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

from udmc_sumo.driver import Driver


def _sumo(**options: Any) -> Driver:
    from udmc_sumo.drivers.sumo_driver import SumoDriver

    if options:
        raise ValueError(f"the sumo driver takes no options (got {', '.join(options)})")
    return SumoDriver()


def _udmc(**options: Any) -> Driver:
    """Options name fields of ``OcpConfig`` (``vehicle_shape``, ``use_ttc``, ``solver``),
    ``RulesConfig`` (``right_of_way=None``, ...) or ``UdmcConfig`` (``predictor``, ...)."""
    from dataclasses import fields

    from udmc_sumo.control.ocp import OcpConfig
    from udmc_sumo.control.rules.switches import RulesConfig
    from udmc_sumo.control.udmc import UdmcConfig, UDMCDriver

    ocp_keys = {"vehicle_shape", "use_ttc", "solver"}
    rule_keys = {f.name for f in fields(RulesConfig)}
    ocp = OcpConfig(**{k: v for k, v in options.items() if k in ocp_keys})
    rules = RulesConfig(**{k: v for k, v in options.items() if k in rule_keys})
    rest = {k: v for k, v in options.items() if k not in ocp_keys | rule_keys}
    return UDMCDriver(UdmcConfig(ocp=ocp, rules=rules, **rest))


def _fsm(**options: Any) -> Driver:
    """Options name fields of ``FsmConfig`` (``time_gap``... go in ``gap=TimeGap(...)``)."""
    from udmc_sumo.baselines.fsm import FsmConfig, FsmDriver

    return FsmDriver(FsmConfig(**options))


def _rss(**options: Any) -> Driver:
    """Options name fields of ``FsmConfig``; ``gap`` defaults to ``RssGap()``."""
    from udmc_sumo.baselines.fsm import FsmConfig
    from udmc_sumo.baselines.rss import RssDriver, RssGap

    options.setdefault("gap", RssGap())
    return RssDriver(FsmConfig(**options))


# name -> (factory, one-line description); factories import lazily so that listing is cheap.
DRIVERS: dict[str, tuple[Callable[..., Driver], str]] = {
    "sumo": (_sumo, "SUMO's own car-following and lane-change models (reference autopilot)"),
    "udmc": (_udmc, "UDMC: one nonlinear MPC with potential fields (the paper's method)"),
    "fsm": (_fsm, "rule-based state machine with PID trackers (the paper's FSM baseline)"),
    "rss": (_rss, "the fsm driver with RSS safe distances (the paper's RSS baseline)"),
}


def make_driver(name: str, **options: Any) -> Driver:
    """A Driver by name; ``options`` go to its configuration (e.g. ``predictor="cv"``)."""
    if name not in DRIVERS:
        raise ValueError(f"unknown driver '{name}' (known: {', '.join(DRIVERS)})")
    try:
        return DRIVERS[name][0](**options)
    except TypeError as exc:
        raise ValueError(f"driver '{name}': {exc}") from None
