"""Lanes, roads and junctions of a generated network, and the one-lane junction connector.

The data model the OpenDRIVE writer (``odr.py``) turns into XML; distances in metres, speeds in
km/h as OpenDRIVE's ``<speed unit="km/h">``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from netgen.geometry import PlanView, Pose, fillet

LANE_W = 3.5  # driving lane width [m]
SIDEWALK_W = 2.0  # sidewalk width [m]


@dataclass
class Lane:
    """One OpenDRIVE lane. ``marks`` are (sOffset, roadMark type) of its outer border."""

    id: int
    type: str = "driving"
    width: float = LANE_W
    marks: list[tuple[float, str]] = field(default_factory=lambda: [(0.0, "none")])
    speed_kmh: float | None = None
    pred: int | None = None
    succ: int | None = None
    allow_only: str | None = None  # OpenDRIVE <access rule="allow"> road user, if any


@dataclass
class Link:
    """Road predecessor/successor: another road (with contact point) or a junction."""

    element_type: str
    element_id: str
    contact: str | None = None


@dataclass
class Road:
    id: str
    name: str
    plan: PlanView
    left: list[Lane] = field(default_factory=list)  # ids 1, 2, ... (inner to outer)
    right: list[Lane] = field(default_factory=list)  # ids -1, -2, ... (inner to outer)
    center_marks: list[tuple[float, str]] = field(default_factory=lambda: [(0.0, "none")])
    junction: str = "-1"
    pred: Link | None = None
    succ: Link | None = None
    # Start s of each laneSection (same lanes in all). netconvert makes one SUMO edge per
    # section, so a section boundary where a roadMark changes gives that mark its own edge.
    sections: list[float] = field(default_factory=lambda: [0.0])

    @property
    def length(self) -> float:
        return self.plan.length

    def lane(self, lane_id: int) -> Lane:
        lanes = self.left if lane_id > 0 else self.right
        return lanes[abs(lane_id) - 1]

    def lane_border(self, lane_id: int, at_end: bool) -> Pose:
        """Pose on the inner border of ``lane_id`` at the road start/end, heading
        along the lane's travel direction (right lanes with s, left lanes against)."""
        ref = self.plan.end if at_end else self.plan.start
        inner = sum(
            lane.width for lane in (self.left if lane_id > 0 else self.right)[: abs(lane_id) - 1]
        )
        if lane_id < 0:
            return ref.right(inner)
        return ref.right(-inner).reversed()

    def exit_pose(self, lane_id: int) -> Pose:
        """Where traffic on ``lane_id`` leaves this road (inner lane border)."""
        return self.lane_border(lane_id, at_end=lane_id < 0)

    def entry_pose(self, lane_id: int) -> Pose:
        """Where traffic on ``lane_id`` enters this road (inner lane border)."""
        return self.lane_border(lane_id, at_end=lane_id > 0)


@dataclass
class Connection:
    incoming: str
    connecting: str
    lane_links: list[tuple[int, int]]


@dataclass
class Junction:
    id: str
    name: str
    connections: list[Connection] = field(default_factory=list)


def driving(
    lane_id: int, mark: str | list[tuple[float, str]], speed_kmh: float | None = None
) -> Lane:
    marks = [(0.0, mark)] if isinstance(mark, str) else mark
    return Lane(lane_id, "driving", LANE_W, marks, speed_kmh)


def sidewalk(lane_id: int) -> Lane:
    # Without the access rule netconvert (with --opendrive.import-all-lanes but no
    # type map) imports sidewalks open to every vehicle class.
    return Lane(lane_id, "sidewalk", SIDEWALK_W, [(0.0, "none")], 5.0, allow_only="pedestrian")


def two_way_road(
    rid: str,
    name: str,
    plan: PlanView,
    lanes_per_side: int,
    centre: str,
    speed_kmh: float,
    between: str = "broken",
) -> Road:
    """Bidirectional road: ``lanes_per_side`` lanes each way, solid outer edges,
    ``between`` marks between same-direction lanes, ``centre`` mark on the centre."""

    def side(sign: int) -> list[Lane]:
        return [
            driving(sign * k, "solid" if k == lanes_per_side else between, speed_kmh)
            for k in range(1, lanes_per_side + 1)
        ]

    return Road(rid, name, plan, left=side(1), right=side(-1), center_marks=[(0.0, centre)])


@dataclass
class Network:
    name: str
    roads: list[Road] = field(default_factory=list)
    junctions: list[Junction] = field(default_factory=list)

    def add(self, road: Road) -> Road:
        self.roads.append(road)
        return road

    def junction(self, jid: str, name: str) -> Junction:
        junction = Junction(jid, name)
        self.junctions.append(junction)
        return junction

    def connect(
        self,
        junction: Junction,
        inc: Road,
        in_lane: int,
        out: Road,
        out_lane: int,
        max_radius: float = math.inf,
        speed_kmh: float | None = None,
    ) -> Road:
        """Add a one-lane connecting road ``inc:in_lane -> out:out_lane``.

        Its reference line runs along the inner (left, in travel direction) border
        of the connected lanes, so a single right lane -1 of the same width covers
        exactly the incoming lane at its start and the outgoing lane at its end.
        """
        plan = fillet(inc.exit_pose(in_lane), out.entry_pose(out_lane), max_radius)
        rid = f"{junction.id}{len(junction.connections):02d}"
        lane = Lane(
            -1, "driving", inc.lane(in_lane).width, [(0.0, "none")], speed_kmh, in_lane, out_lane
        )
        road = Road(
            rid,
            f"{inc.name}[{in_lane}]->{out.name}[{out_lane}]",
            plan,
            right=[lane],
            junction=junction.id,
            pred=Link("road", inc.id, "end" if in_lane < 0 else "start"),
            succ=Link("road", out.id, "start" if out_lane < 0 else "end"),
        )
        self.add(road)
        junction.connections.append(Connection(inc.id, rid, [(in_lane, -1)]))
        return road
