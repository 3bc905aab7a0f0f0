"""Lane-section links: where a road goes on straight through a junction of a few metres.

netconvert ends a road at every OpenDRIVE lane-section boundary and joins the pieces with a
junction whose lanes run straight on for 0.1 to 4 m (Town03, Town10HD). For driving these are
no junctions: the road's lines go on across them. A lane change that may not span one is
squeezed into the pieces on either side: on Town10HD, road 19 (8 m between junction 189 and the
link to road 18) gave a 3.5 m change over 8 m, the ego stopped mid-change at 38 deg to its
lane, its front wheel on the road edge, and stood there for the rest of the run.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from udmc_sumo.angles import wrap_angle
from udmc_sumo.maps.lane import Lane
from udmc_sumo.maps.network import RoadNetwork

LINK_MAX_LENGTH = 4.5
"""Longest junction lane of a lane-section link [m]: a junction of real roads crossing is
longer (a two-lane road is 7 m across)."""

LINK_MAX_TURN = math.radians(10.0)
"""Largest heading change from a lane's end to its continuation's start [rad]."""


@dataclass(frozen=True)
class Continuation:
    """The lane a lane goes on into through a lane-section link."""

    lane: Lane
    offset: float
    """Geometric distance from the first lane's start to the continuation's start [m]."""


def continuation(network: RoadNetwork, lane: Lane) -> Continuation | None:
    """Where ``lane`` goes straight on through a lane-section link (``None``: it ends at a
    junction, or at none)."""
    for conn in network.connections_from(lane.id):
        if not conn.via_lane or conn.direction != "s":
            continue
        via = network.lane(conn.via_lane)
        if via.geometric_length > LINK_MAX_LENGTH:
            continue
        nxt = network.lane(conn.to_lane)
        if nxt.is_internal:
            continue
        turn = wrap_angle(float(nxt.heading_at(0.0)) - float(lane.heading_at(lane.length)))
        if abs(turn) <= LINK_MAX_TURN:
            return Continuation(nxt, lane.geometric_length + via.geometric_length)
    return None
