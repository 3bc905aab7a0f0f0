"""CARLA world frame -> map frame (the SUMO network's, = OpenDRIVE's shifted by ``netOffset``).

CARLA's world frame is left-handed: x forward as in OpenDRIVE, y mirrored, yaw in degrees
clockwise (seen from above). The map frame is right-handed, yaw in radians counter-clockwise from
+x. netconvert adds ``netOffset`` to every OpenDRIVE coordinate (zero with
``--offset.disable-normalization``, as ``opendrive.convert`` runs it, but read it from the network
rather than assuming so).
"""

from __future__ import annotations

import math

from udmc_sumo.angles import wrap_angle


def carla_to_map(x: float, y: float, yaw_deg: float,
                 net_offset: tuple[float, float] = (0.0, 0.0)) -> tuple[float, float, float]:
    """CARLA ``(x, y, yaw [deg])`` -> map ``(x, y, heading [rad])``, heading in (-pi, pi]."""
    ox, oy = net_offset
    return x + ox, oy - y, wrap_angle(-math.radians(yaw_deg))


def map_to_carla(x: float, y: float, heading: float,
                 net_offset: tuple[float, float] = (0.0, 0.0)) -> tuple[float, float, float]:
    """Inverse of ``carla_to_map``: yaw in degrees, in (-180, 180] (route files are written in
    CARLA's frame)."""
    ox, oy = net_offset
    yaw = -math.degrees(wrap_angle(heading))
    return x - ox, oy - y, 180.0 if yaw == -180.0 else yaw + 0.0
