"""The lane graph's settings and its points: ``GraphConfig`` (how ``maps.lane_graph.LaneGraph``
is connected and how its A* weighs its choices) and ``Waypoint`` (a node of it, or an end of a
planned path, as ``maps.reference_path`` reads them)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from udmc_sumo.checks import check_choice, check_positive
from udmc_sumo.maps.lane import ALL_CLASSES, Lane
from udmc_sumo.maps.routing import ROUTE_LENGTH_WEIGHT


@dataclass(frozen=True)
class GraphConfig:
    """How the waypoint graph is connected and how A* weighs its choices."""

    change_length: float = 40.0
    """Longitudinal length of a lane change [m]. Long, because the spline through the two lanes'
    waypoints turns a lane change of 3.5 m over L metres into a curvature of about 21/L^2 [1/m]:
    40 m keeps it near 0.013 (12 m/s at 2 m/s^2 lateral) instead of slowing the car for it."""
    min_change_length: float = 10.0
    """Shortest lane change [m], used only where the neighbour lane is too short for
    ``change_length``; such a change costs ``change_cost * change_length / length``."""
    change_cost: float = 30.0
    """Cost of a lane change on top of its length [m of driving]: A* changes lanes only when the
    route needs it, not to cut a corner."""
    change_early_weight: float = 0.01
    """Extra lane-change cost per metre already driven [-]: among equally long routes the one
    changing lanes first wins, leaving the most room before the turn that needs the change. It
    grows with the distance driven, so A*'s optimality argument still holds."""
    match_weight: float = 1.0 / ROUTE_LENGTH_WEIGHT
    """Metres of route length one metre of snapping distance is worth [-] (start: distance plus
    heading error as ``RoadNetwork.locate`` scores it). Large: the lanes nearest the points win
    unless they cannot reach each other, as in ``RoadNetwork.route``."""
    search_radius: float = 5.0
    """Start and goal snap to lanes within this distance [m]."""
    obey_markings: bool = True
    """Lane changes only where the markings (and SUMO's change permissions) allow them; off:
    wherever a neighbour lane open to ``vclass`` is (a route's last resort)."""
    vclass: str = "passenger"
    """SUMO vehicle class whose lanes, connections and lane-change permissions are used."""

    def __post_init__(self) -> None:
        check_positive(self, ("change_length", "min_change_length", "match_weight",
                               "search_radius"), ("change_cost", "change_early_weight"))
        if self.min_change_length > self.change_length:
            raise ValueError(f"GraphConfig.min_change_length ({self.min_change_length}) must not "
                             f"exceed change_length ({self.change_length})")
        check_choice(self, "vclass", sorted(ALL_CLASSES))


@dataclass(frozen=True)
class Waypoint:
    """A point on a lane centreline, as a node of a ``LaneGraph`` or an end of a planned path."""

    lane: Lane
    s: float
    """SUMO lane position on ``lane`` [m]."""
    x: float
    """[m]"""
    y: float
    """[m]"""
    heading: float
    """Lane heading at ``s`` [rad]."""
    node: int = -1
    """Graph node index; -1 for the exact start and goal points of a path."""
    via: str = "lane"
    """How a path reached this point: ``start``, ``lane`` (along the lane or onto a lane it
    connects to), ``left`` / ``right`` (lane change), ``goal``."""

    @property
    def xy(self) -> np.ndarray:
        return np.array([self.x, self.y])
