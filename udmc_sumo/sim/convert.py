"""SUMO's conventions to ours and back; nowhere else in the package sees degrees-from-north.

SUMO: angle in degrees clockwise from north (+y), positions at the front bumper.
Ours: yaw in radians counter-clockwise from +x, positions at the vehicle's centre.
"""

from __future__ import annotations

import math

from udmc_sumo.angles import wrap_angle

__all__ = ["centre_from_front", "front_from_centre", "sumo_from_yaw", "wrap_angle",
           "yaw_from_sumo"]


def yaw_from_sumo(angle_deg: float) -> float:
    return wrap_angle(math.radians(90.0 - angle_deg))


def sumo_from_yaw(yaw: float) -> float:
    return (90.0 - math.degrees(yaw)) % 360.0


def centre_from_front(x: float, y: float, yaw: float, length: float) -> tuple[float, float]:
    return x - 0.5 * length * math.cos(yaw), y - 0.5 * length * math.sin(yaw)


def front_from_centre(x: float, y: float, yaw: float, length: float) -> tuple[float, float]:
    return x + 0.5 * length * math.cos(yaw), y + 0.5 * length * math.sin(yaw)
