"""SUMO's conventions to ours and back; nowhere else in the package sees degrees-from-north.

SUMO: angle in degrees clockwise from north (+y), positions at the front bumper, a signal's
state as one character per link. Ours: yaw in radians counter-clockwise from +x, positions at the
vehicle's centre, a ``LightState`` per link.
"""

from __future__ import annotations

import functools
import math

from udmc_sumo.angles import wrap_angle
from udmc_sumo.observation import LightState

__all__ = ["centre_from_front", "front_from_centre", "light_state_from_sumo",
           "link_states_from_sumo", "sumo_from_yaw", "wrap_angle", "yaw_from_sumo"]

_LIGHT_OF_CHAR = {
    **dict.fromkeys("rRu", LightState.RED),  # u: red-yellow, still stop
    **dict.fromkeys("yY", LightState.YELLOW),
    **dict.fromkeys("gGs", LightState.GREEN),  # s: green right-turn arrow
}
"""SUMO's signal characters; any other (o blinking, O off) is ``LightState.OFF``."""


def yaw_from_sumo(angle_deg: float) -> float:
    return wrap_angle(math.radians(90.0 - angle_deg))


def sumo_from_yaw(yaw: float) -> float:
    return (90.0 - math.degrees(yaw)) % 360.0


def centre_from_front(x: float, y: float, yaw: float, length: float) -> tuple[float, float]:
    return x - 0.5 * length * math.cos(yaw), y - 0.5 * length * math.sin(yaw)


def front_from_centre(x: float, y: float, yaw: float, length: float) -> tuple[float, float]:
    return x + 0.5 * length * math.cos(yaw), y + 0.5 * length * math.sin(yaw)


def light_state_from_sumo(char: str) -> LightState:
    """One character of SUMO's signal state string."""
    return _LIGHT_OF_CHAR.get(char, LightState.OFF)


@functools.lru_cache(maxsize=1024)
def link_states_from_sumo(state: str) -> tuple[LightState, ...]:
    """SUMO's signal state string (``"rrGgyu..."``), one ``LightState`` per link index.

    Cached: a signal cycles through a few phases, each read again at every step.
    """
    return tuple(light_state_from_sumo(c) for c in state)
