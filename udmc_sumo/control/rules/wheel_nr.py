"""The wheel F_NR: non-crossable lines also repel the front and rear wheel on their side.

The paper's F_NR (eq. 15) acts on the ego's centre only. While the car turns, its front or rear
corner swings out by up to ``lf sin(dpsi)`` plus half its width, and a centre-only field lets a
wheel cross a solid line; a short-range copy of F_NR (``range``, ``floor``) on those two wheel
points keeps them inside without moving the centre's field.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from typing import Any

from udmc_sumo.checks import check_positive
from udmc_sumo.control.potentials.config import PotentialConfig
from udmc_sumo.control.potentials.lanes import f_nr
from udmc_sumo.vehicle import VehicleParams


@dataclass(frozen=True)
class WheelNrConfig:
    range: float = 0.5
    """The wheel field is 0 beyond this distance from the line [m] (its ``nr_range``)."""
    floor: float = 0.05
    """Below this distance it continues linearly [m] (its ``nr_floor``)."""

    def __post_init__(self) -> None:
        check_positive(self, ("range", "floor"))
        if self.floor >= self.range:
            raise ValueError("WheelNrConfig.floor must be smaller than range")


def wheel_field_config(potentials: PotentialConfig, config: WheelNrConfig) -> PotentialConfig:
    """The F_NR parameters of the wheel field: the line's, with the short range."""
    return replace(potentials, nr_range=config.range, nr_floor=config.floor)


def wheel_nr_terms(r: Any, offset: Any, side: Any, sin_dpsi: Any, cos_dpsi: Any,
                   vehicle: VehicleParams, field: PotentialConfig) -> list[Any]:
    """F_NR of the front and rear wheel on the line's side, for a line at lateral ``offset``
    and an ego centre at ``r`` (both in the reference frame) whose heading differs from the
    reference's by ``dpsi``; ``field`` from ``wheel_field_config``."""
    half_w = 0.5 * vehicle.width
    out = []
    for lon in (vehicle.lf, -vehicle.lr):
        r_wheel = r + lon * sin_dpsi + side * half_w * cos_dpsi
        out.append(f_nr(side * (offset - r_wheel), field))
    return out
