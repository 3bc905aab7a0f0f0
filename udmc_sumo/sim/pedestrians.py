"""Random pedestrians: ``[traffic] pedestrians = N`` seeded persons on the sidewalks around the ego.

Each one starts on a sidewalk (a normal lane open to pedestrians) within the traffic's spawn
range of the ego's start and walks a few hundred metres to another sidewalk along SUMO's
intermodal router, which takes the network's walking areas and crossings, so the walks cross
roads wherever the network has crossings. Where a person ends its walk, SUMO removes it.

The candidates are laid out on the network alone and drawn with a generator of their own, seeded
by the traffic seed, so the same seed gives the same persons whatever the vehicle count.
"""

from __future__ import annotations

import logging
import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from udmc_sumo.scenario.model import RESERVED_PREFIX
from udmc_sumo.sim.footprint import Footprint

if TYPE_CHECKING:
    from udmc_sumo.maps.lane import Lane
    from udmc_sumo.maps.network import RoadNetwork
    from udmc_sumo.scenario import TrafficSpec
    from udmc_sumo.sim.session import SumoSession

log = logging.getLogger(__name__)

PEDESTRIAN_PREFIX = f"{RESERVED_PREFIX}ped_"
"""ids of the random pedestrians (under the random traffic's reserved prefix)"""
PEDESTRIAN_TYPE = "DEFAULT_PEDTYPE"
_STREAM = 0x9ED
"""Mixed into the traffic seed: the pedestrians' own random stream."""
_SPACING = 3.0  # [m] between start candidates along a sidewalk: persons on one lane stay apart
_END_MARGIN = 1.0  # [m] kept from a sidewalk's ends, where it meets a walking area
_MIN_LANE = 2 * _END_MARGIN + 0.5  # [m] shorter sidewalk pieces (netconvert's slivers) are skipped
_WALK_M = (100.0, 400.0)  # [m] length of a walking route
_SPEED_MPS = (1.0, 1.5)  # [m/s] walking speeds, drawn uniformly
_GAP = 1.0  # [m] kept free ahead of and behind every person at the start
_DESTINATION_TRIES = 8


@dataclass(frozen=True)
class SidewalkPoint:
    """A place on a sidewalk: lane, position along it [m], centre [m] and the lane's width."""

    lane: Lane
    s: float
    x: float
    y: float
    width: float

    def footprint(self, length: float) -> Footprint:
        """Where the person may stand: the whole width of the sidewalk, since SUMO's striping
        model puts it on a stripe of its own choosing."""
        return Footprint(self.x, self.y, float(self.lane.heading_at(self.s)), length, self.width)


@dataclass(frozen=True)
class PlacedPedestrian:
    id: str
    start: SidewalkPoint
    goal: SidewalkPoint
    walk_m: float
    """[m] length of its walking route"""
    speed: float
    """[m/s]"""


def sidewalk_points(network: RoadNetwork) -> list[SidewalkPoint]:
    """Every ``_SPACING`` metres along every sidewalk (closed to road vehicles) of the network,
    in a stable order."""
    out = []
    for edge_id in sorted({lane.edge_id for lane in network.lanes.values()
                           if not lane.is_internal}):
        lane = sidewalk(network.edge_lanes(edge_id))
        if lane is None or lane.is_vehicle_lane or lane.length < _MIN_LANE:
            continue  # where persons would walk on the road, none is spawned
        for s in np.arange(_END_MARGIN, lane.length - _END_MARGIN, _SPACING):
            x, y = lane.position(float(s), 0.0)
            out.append(SidewalkPoint(lane, float(s), float(x), float(y),
                                     float(lane.width_at(float(s)))))
    return out


def sidewalk(lanes: Sequence[Lane]) -> Lane | None:
    """The lane of an edge that SUMO's persons walk on: the first one (from the right) open to
    pedestrians only, else the first one open to them (SUMO's ``getSidewalk``). CARLA's wide
    sidewalks are several pedestrian lanes side by side, and persons keep to the first."""
    walkable = sorted((lane for lane in lanes if lane.allows("pedestrian")),
                      key=lambda lane: lane.index)
    only = [lane for lane in walkable if lane.allowed == {"pedestrian"}]
    return (only or walkable or [None])[0]


def in_spawn_range(points: Sequence[SidewalkPoint], centre: tuple[float, float],
                   traffic: TrafficSpec) -> list[SidewalkPoint]:
    """The points whose whole sidewalk width lies within the spawn range of ``centre``."""
    out = []
    for p in points:
        d = math.hypot(p.x - centre[0], p.y - centre[1])
        if traffic.spawn_min <= d - 0.5 * p.width and d + 0.5 * p.width <= traffic.spawn_max:
            out.append(p)
    return out


def spawn_pedestrians(session: SumoSession, network: RoadNetwork, traffic: TrafficSpec,
                      ego_start: tuple[float, float], seed: int,
                      vehicles: Sequence[Footprint] = ()) -> list[PlacedPedestrian]:
    """Add ``traffic.pedestrians`` random persons (fewer, with a warning, where there is not
    enough room, none on a network without sidewalks); they enter with the next step.

    ``vehicles`` are the footprints of the vehicles present at the start (the ego among them):
    no person starts on one of them, nor on another person.
    """
    count = traffic.pedestrians
    if count == 0:
        return []
    points = sidewalk_points(network)
    if not points:
        log.warning("%d random pedestrians asked for, but %s has no sidewalks: none spawned",
                    count, network.path.name)
        return []
    starts = in_spawn_range(points, ego_start, traffic)
    api = session.api
    length = float(api.vehicletype.getLength(PEDESTRIAN_TYPE))
    rng = np.random.default_rng([seed, _STREAM])
    taken = list(vehicles)
    placed: list[PlacedPedestrian] = []
    for idx in rng.permutation(len(starts)):
        if len(placed) == count:
            break
        start = starts[idx]
        footprint = start.footprint(length)
        if any(footprint.overlaps(other, gap=_GAP) for other in taken):
            continue
        walk = _walk(session, rng, start, points)
        if walk is None:
            continue
        goal, edges, walk_m = walk
        pid = f"{PEDESTRIAN_PREFIX}{len(placed)}"
        speed = float(rng.uniform(*_SPEED_MPS))
        api.person.add(pid, start.lane.edge_id, start.s, typeID=PEDESTRIAN_TYPE)
        api.person.appendWalkingStage(pid, edges, goal.s, speed=speed)
        taken.append(footprint)
        placed.append(PlacedPedestrian(pid, start, goal, walk_m, speed))
    if len(placed) < count:
        log.warning("placed %d of %d random pedestrians (not enough sidewalk %g-%g m from the "
                    "ego)", len(placed), count, traffic.spawn_min, traffic.spawn_max)
    return placed


def _walk(session: SumoSession, rng: np.random.Generator, start: SidewalkPoint,
          points: Sequence[SidewalkPoint]) -> tuple[SidewalkPoint, list[str], float] | None:
    """A goal ``_WALK_M`` metres of walking from ``start``, the route's edges and its length."""
    lo, hi = _WALK_M
    # A walk is never shorter than the straight line: goals beyond ``hi`` cannot do.
    near = [p for p in points
            if p.lane.edge_id != start.lane.edge_id
            and 0.5 * lo <= math.hypot(p.x - start.x, p.y - start.y) <= hi]
    for _ in range(_DESTINATION_TRIES if near else 0):
        goal = near[int(rng.integers(len(near)))]
        stages = session.api.simulation.findIntermodalRoute(
            start.lane.edge_id, goal.lane.edge_id, departPos=start.s, arrivalPos=goal.s)
        edges = [e for stage in stages for e in stage.edges]
        walk_m = sum(stage.length for stage in stages)
        if edges and lo <= walk_m <= hi:
            return goal, edges, walk_m
    return None
