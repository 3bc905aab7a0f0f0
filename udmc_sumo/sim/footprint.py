"""A vehicle's or a person's rectangle where it is spawned, and whether two overlap."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    from udmc_sumo.maps.lane import Lane

SPAWN_GAP = 2.0  # [m] kept free ahead of and behind every vehicle when traffic is spawned
SIDE_MARGIN = 0.2  # [m] added to widths: side by side on adjacent lanes stays allowed


@dataclass(frozen=True)
class Footprint:
    """A vehicle's (or a person's) rectangle where it is spawned: centre [m], heading [rad],
    size [m]."""

    x: float
    y: float
    yaw: float
    length: float
    width: float

    @classmethod
    def behind_front(cls, lane: Lane, front_s: float, length: float, width: float) -> Footprint:
        """The footprint of a vehicle whose front bumper is at ``front_s`` on ``lane`` (SUMO's
        departPos)."""
        s = min(max(front_s - 0.5 * length, 0.0), lane.length)
        x, y = lane.position(s, 0.0)
        return cls(float(x), float(y), float(lane.heading_at(s)), length, width)

    def overlaps(self, other: Footprint, gap: float = SPAWN_GAP) -> bool:
        """Whether the two rectangles, each ``gap`` longer at both ends and a small margin
        wider, intersect (separating axis test: disjoint iff some edge normal separates)."""
        boxes = [(f, 0.5 * f.length + gap, 0.5 * (f.width + SIDE_MARGIN))
                 for f in (self, other)]
        centre = np.array([other.x - self.x, other.y - self.y])
        for f, _, _ in boxes:
            for axis in (np.array([math.cos(f.yaw), math.sin(f.yaw)]),
                         np.array([-math.sin(f.yaw), math.cos(f.yaw)])):
                reach = sum(half_l * abs(math.cos(g.yaw) * axis[0] + math.sin(g.yaw) * axis[1])
                            + half_w * abs(-math.sin(g.yaw) * axis[0] + math.cos(g.yaw) * axis[1])
                            for g, half_l, half_w in boxes)
                if abs(float(centre @ axis)) > reach:
                    return False
        return True
