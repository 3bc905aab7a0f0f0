"""Lane adoption: the path follows the ego into the lane it has moved to.

Not in the paper, whose reference path is fixed. Its fields let the ego leave the path's lane
to pass (crossable lines, F_TTC's overtaking bias); once past, the tracking term pulls it back
onto the path. Where the path's lane stays occupied beside it, the ego reaches the next junction
a lane off its path, and there the VPF's lines lie around the path, not around the ego: it
turned back across inside the junction, into the car beside it (Town10HD seed-4500 route 0:
it passed a queue starting up at green 45 m before a junction both lanes go straight across,
the queue's car stayed level with it, and at the junction it steered back across at 0.65 rad).

Here, when the ego, ``junction_within`` or nearer to the path's next junction, has kept its
centre within ``centre_tolerance`` of the centreline of a same-direction neighbour of the
path's lane for ``settle_time``, heading along it, the path is planned again from that lane,
along the route's roads (``replan.path_from_lane``). A way back that the route needs (a turn taken
from the old lane) is then a lane change of the path, which the lane change gap rule
(``lane_change_gap``) checks for a gap and, without one, stops the ego for.
Not while that rule is dealing with a change of the path (pending or held): there the ego
is where it is for the change. Farther from a junction the ego is left to come back: there the
tracking term brings it back once it is past (``ml_acc``: made to keep the lane it passed a slow
car in, it was stuck behind the next one and arrived 7 s later).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from udmc_sumo.angles import wrap_angle
from udmc_sumo.checks import check_positive
from udmc_sumo.control.rules.replan import path_from_lane
from udmc_sumo.maps.lane import Lane
from udmc_sumo.maps.lane_graph import LaneGraph
from udmc_sumo.maps.network import RoadNetwork
from udmc_sumo.maps.reference_path import ReferencePath
from udmc_sumo.maps.routing import Route


@dataclass(frozen=True)
class LaneAdoptionConfig:
    settle_time: float = 1.0
    """The ego keeps to the other lane this long before the path follows it [s]."""
    centre_tolerance: float = 0.6
    """... with its centre at most this far from that lane's centreline [m]."""
    max_heading: float = math.radians(10.0)
    """... and its heading at most this far off the lane's [rad]."""
    max_lanes: int = 2
    """Neighbour lanes looked at on each side of the path's lane."""
    junction_within: float = 40.0
    """Only this near the path's next junction (its entry) [m]: the 30 m of the junction
    approach lock (``junction_approach``), where the ego no longer changes back, and 10 m."""

    def __post_init__(self) -> None:
        check_positive(self, ("centre_tolerance", "max_heading", "max_lanes",
                              "junction_within"), ("settle_time",))


def neighbour_lane_at(network: RoadNetwork, path_lane: Lane, ego: np.ndarray,
                      config: LaneAdoptionConfig) -> Lane | None:
    """The same-direction neighbour of ``path_lane`` (a road lane) whose centreline the ego
    (``[x, y, yaw, ...]``) keeps to, within the config's tolerances; ``None`` if none."""
    for step in (network.left_of, network.right_of):
        lane = path_lane
        for _ in range(config.max_lanes):
            nxt = step(lane)
            if nxt is None or not nxt.is_vehicle_lane:
                break
            lane = nxt
            s, r = lane.local_coordinates(ego[:2])
            if not 0.0 <= s <= lane.length or abs(r) > config.centre_tolerance:
                continue
            if abs(wrap_angle(float(lane.heading_at(s)) - float(ego[2]))) <= config.max_heading:
                return lane
    return None


def worth_following(path: ReferencePath) -> bool:
    """Is ``path``, planned again from the adopted lane, one to take? It must reach the
    junction ahead (a goal before it leaves the route no way to the goal's lane but a swerve
    across: ``town03_ml_acc``'s goal is 7 m past a lane-section link, on the lane beside the
    one the ego had passed in, and the new path cut across into the car there), and each of
    its lane changes before that junction must run between normal lanes, where the lane change
    gap rule checks them."""
    if not path.junction_spans:
        return False
    entry = path.junction_spans[0][0]
    return all(not path.lane_at(a).is_internal and not path.lane_at(b).is_internal
               for a, b in path.lane_change_spans if a < entry)


class LaneAdoption:
    """Watches, step by step, whether the ego has settled on a lane beside the path's."""

    def __init__(self, network: RoadNetwork, config: LaneAdoptionConfig) -> None:
        self.network = network
        self.config = config
        self._lane: Lane | None = None
        self._since = math.inf

    def reset(self) -> None:
        self._lane, self._since = None, math.inf

    def settled_lane(self, t: float, path_lane: Lane, ego: np.ndarray, to_junction: float
                     ) -> Lane | None:
        """The neighbour lane the ego has kept to for ``settle_time`` by time ``t`` (``None``:
        not so). ``path_lane`` is the path's lane at the ego, ``to_junction`` the path's
        distance to its next junction [m]; a junction lane there (the path's lines are the
        VPF's), or a junction farther than ``junction_within``, restarts the watch."""
        near = 0.0 <= to_junction <= self.config.junction_within
        lane = None if path_lane.is_internal or not near else neighbour_lane_at(
            self.network, path_lane, ego, self.config)
        if lane is None or lane is not self._lane:
            self._lane, self._since = lane, (t if lane is not None else math.inf)
            return None
        return lane if t - self._since >= self.config.settle_time - 1e-9 else None

    def new_path(self, t: float, path: ReferencePath, ego: np.ndarray, s0: float,
                 graph: LaneGraph, route: Route) -> ReferencePath | None:
        """The path planned again from the lane beside ``path``'s that the ego (at path
        position ``s0``) has settled on by time ``t``, along ``route``'s roads, if there is
        one worth following (``None``: keep ``path``)."""
        entry = next((a for a, _, _ in path.junction_spans if a >= s0), math.inf)
        lane = self.settled_lane(t, path.road_lane_at(s0), ego, entry - s0)
        if lane is None:
            return None
        self.reset()
        new = path_from_lane(graph, route, lane, ego[:2], direct=False)
        return new if new is not None and worth_following(new) else None
