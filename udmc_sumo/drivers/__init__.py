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


UDMC_PRESETS = ("tuned", "paper")
"""``tuned``: UDMC as shipped, with the rules the paper does not have (``control.rules``);
``paper``: the paper's method alone, every such rule off (``RulesConfig.paper()``: no reference
stops, no right of way, followers seen, no TTC overtaking bias, no wheel F_NR, the TTC between
centres, no curve cap), with Table II's field parameters (``PotentialConfig()``)."""


def _udmc(preset: str = "tuned", **options: Any) -> Driver:
    """``preset`` is one of ``UDMC_PRESETS``; options name fields of ``OcpConfig``
    (``vehicle_shape``, ``use_ttc``, ``solver``, ``actuator_lag``), ``RulesConfig``
    (``right_of_way=None``, ...) or ``UdmcConfig`` (``predictor``, ...), and override the
    preset's."""
    from dataclasses import fields, replace

    from udmc_sumo.control.ocp import OcpConfig
    from udmc_sumo.control.potentials.config import PotentialConfig
    from udmc_sumo.control.rules.switches import RulesConfig
    from udmc_sumo.control.udmc import UdmcConfig, UDMCDriver

    if preset not in UDMC_PRESETS:
        raise ValueError(f"unknown preset {preset!r} (known: {', '.join(UDMC_PRESETS)})")
    ocp_keys = {"vehicle_shape", "use_ttc", "solver", "actuator_lag"}
    rule_keys = {f.name for f in fields(RulesConfig)}
    ocp = OcpConfig(potentials=PotentialConfig(),
                    **{k: v for k, v in options.items() if k in ocp_keys})
    base = RulesConfig.paper() if preset == "paper" else RulesConfig()
    rules = replace(base, **{k: v for k, v in options.items() if k in rule_keys})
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
    """A Driver by name; ``options`` go to its configuration (e.g. ``predictor="cv"``) and are
    kept as its ``options`` (``drivers.variants`` labels the run by them)."""
    if name not in DRIVERS:
        raise ValueError(f"unknown driver '{name}' (known: {', '.join(DRIVERS)})")
    try:
        driver = DRIVERS[name][0](**options)
    except TypeError as exc:
        raise ValueError(f"driver '{name}': {exc}") from None
    driver.options = dict(options)  # type: ignore[attr-defined]
    return driver
