"""Drivers behind the one ``Driver`` protocol, found by name."""

from __future__ import annotations

from collections.abc import Callable

from udmc_sumo.driver import Driver


def _sumo() -> Driver:
    from udmc_sumo.drivers.sumo_driver import SumoDriver

    return SumoDriver()


# name -> (factory, one-line description); factories import lazily so that listing is cheap.
DRIVERS: dict[str, tuple[Callable[[], Driver], str]] = {
    "sumo": (_sumo, "SUMO's own car-following and lane-change models (reference autopilot)"),
}


def make_driver(name: str) -> Driver:
    if name not in DRIVERS:
        raise ValueError(f"unknown driver '{name}' (known: {', '.join(DRIVERS)})")
    return DRIVERS[name][0]()
