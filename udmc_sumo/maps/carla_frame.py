"""CARLA world frame <-> map frame (the SUMO network's, = OpenDRIVE's shifted by ``netOffset``).

CARLA's world frame is left-handed: x forward as in OpenDRIVE, y mirrored, yaw in degrees
clockwise (seen from above). The map frame is right-handed, yaw in radians counter-clockwise from
+x. netconvert adds ``netOffset`` to every OpenDRIVE coordinate (zero with
``--offset.disable-normalization``, as ``opendrive.convert`` runs it, but read it from the network
rather than assuming so).
"""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from pathlib import Path


def _wrap(a: float) -> float:
    w = math.remainder(a, 2.0 * math.pi)
    return math.pi if w == -math.pi else w


def carla_to_map(x: float, y: float, yaw_deg: float,
                 net_offset: tuple[float, float] = (0.0, 0.0)) -> tuple[float, float, float]:
    """CARLA ``(x, y, yaw [deg])`` -> map ``(x, y, heading [rad])``, heading in (-pi, pi]."""
    ox, oy = net_offset
    return x + ox, oy - y, _wrap(-math.radians(yaw_deg))


def map_to_carla(x: float, y: float, heading: float,
                 net_offset: tuple[float, float] = (0.0, 0.0)) -> tuple[float, float, float]:
    """Inverse of ``carla_to_map``: yaw in degrees, in (-180, 180]."""
    ox, oy = net_offset
    yaw = -math.degrees(_wrap(heading))
    return x - ox, oy - y, 180.0 if yaw == -180.0 else yaw + 0.0


def read_net_offset(net_file: Path) -> tuple[float, float]:
    """``netOffset`` of a ``.net.xml`` (its ``location`` element), without loading the network."""
    for _, elem in ET.iterparse(net_file, events=("start",)):
        if elem.tag == "location":
            text = elem.get("netOffset", "0,0")
            ox, oy = (float(v) for v in text.split(","))
            return ox, oy
        if elem.tag in ("edge", "junction"):
            break  # location comes first in a net file
    return 0.0, 0.0
