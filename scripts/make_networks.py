"""Generate the hand-designed OpenDRIVE networks used by the udmc-sumo scenarios.

Run ``python scripts/make_networks.py`` from the repository root; it (re)writes

* ``networks/ml_acc.xodr``      multi-lane road ending at a T-section,
* ``networks/roundabout.xodr``  two-lane roundabout with four arms,
* ``networks/sig_inter.xodr``   signalised four-way crossing with left-turn lanes,
* ``networks/mix_t_u.xodr``     T-junction with sidewalks and crosswalks, then a U-turn.

Conventions (see networks/README.md): right-hand traffic, lane width 3.5 m, the
OpenDRIVE frame is the map frame (the project converts with
``--offset.disable-normalization``), plan views use only lines and arcs.  The output
is fully deterministic (no timestamps, fixed number formatting).

Everything here is built from a few small pieces:

* :class:`PlanView` - a reference line made of lines and arcs, with an exact end pose;
* :func:`fillet` - line/arc/line reference line joining two poses (junction paths);
* :class:`Lane` / :class:`Road` - lanes with width, roadMarks and lane links;
* :meth:`Network.connect` - a one-lane connecting road inside a junction that joins
  one incoming lane to one outgoing lane, plus the matching ``<connection>``.
"""

from __future__ import annotations

import argparse
import itertools
import math
import xml.etree.ElementTree as ET
from dataclasses import dataclass, field
from pathlib import Path

LANE_W = 3.5  # driving lane width [m]
SIDEWALK_W = 2.0  # sidewalk width [m]
EPS = 1e-9


def fmt(value: float) -> str:
    """Fixed, platform independent number formatting (deterministic output)."""
    text = f"{value:.9f}".rstrip("0").rstrip(".")
    return "0" if text in ("-0", "") else text


def wrap(angle: float) -> float:
    """Wrap an angle to (-pi, pi]."""
    angle = math.fmod(angle + math.pi, 2.0 * math.pi)
    if angle <= 0.0:
        angle += 2.0 * math.pi
    return angle - math.pi


# --------------------------------------------------------------------------- geometry


@dataclass(frozen=True)
class Pose:
    """A point with heading (radians, CCW from +x)."""

    x: float
    y: float
    hdg: float

    def ahead(self, dist: float) -> Pose:
        return Pose(
            self.x + dist * math.cos(self.hdg), self.y + dist * math.sin(self.hdg), self.hdg
        )

    def right(self, dist: float) -> Pose:
        """Shift ``dist`` metres to the right of the heading (negative: left)."""
        return Pose(
            self.x + dist * math.sin(self.hdg), self.y - dist * math.cos(self.hdg), self.hdg
        )

    def reversed(self) -> Pose:
        return Pose(self.x, self.y, wrap(self.hdg + math.pi))


@dataclass(frozen=True)
class Segment:
    """One planView geometry: a line (curvature 0) or an arc."""

    length: float
    curvature: float = 0.0


@dataclass
class PlanView:
    """Reference line built from consecutive lines and arcs."""

    start: Pose
    segments: list[Segment] = field(default_factory=list)

    def line(self, length: float) -> PlanView:
        if length > 1e-6:
            self.segments.append(Segment(length))
        return self

    def arc(self, radius: float, angle_deg: float) -> PlanView:
        """Arc of ``radius``; positive angle turns left (CCW), negative turns right."""
        angle = math.radians(angle_deg)
        self.segments.append(Segment(radius * abs(angle), math.copysign(1.0 / radius, angle)))
        return self

    @property
    def length(self) -> float:
        return sum(seg.length for seg in self.segments)

    def geometries(self) -> list[tuple[float, Pose, Segment]]:
        """(s, start pose, segment) of every geometry record."""
        out = []
        s, pose = 0.0, self.start
        for seg in self.segments:
            out.append((s, pose, seg))
            pose = advance(pose, seg)
            s += seg.length
        return out

    def pose_at(self, s: float) -> Pose:
        for s0, pose, seg in self.geometries():
            if s <= s0 + seg.length + 1e-9:
                return advance(pose, Segment(max(0.0, s - s0), seg.curvature))
        raise ValueError(f"s={s} beyond reference line length {self.length}")

    @property
    def end(self) -> Pose:
        return self.pose_at(self.length)


def advance(pose: Pose, seg: Segment) -> Pose:
    """Pose after driving along ``seg`` from ``pose`` (exact for lines and arcs)."""
    if abs(seg.curvature) < EPS:
        return pose.ahead(seg.length)
    k, h0 = seg.curvature, pose.hdg
    h1 = h0 + k * seg.length
    return Pose(
        pose.x + (math.sin(h1) - math.sin(h0)) / k,
        pose.y + (math.cos(h0) - math.cos(h1)) / k,
        wrap(h1),
    )


def fillet(a: Pose, b: Pose, max_radius: float = math.inf) -> PlanView:
    """Reference line from pose ``a`` to pose ``b`` using line + arc + line.

    The arc is tangent to both heading rays (largest radius up to ``max_radius``);
    parallel opposite headings give a half circle (U-turn), equal headings a line.
    """
    pv = PlanView(a)
    delta = wrap(b.hdg - a.hdg)
    wx, wy = b.x - a.x, b.y - a.y
    ca, sa = math.cos(a.hdg), math.sin(a.hdg)
    along, left = wx * ca + wy * sa, -wx * sa + wy * ca
    if abs(delta) < 1e-6:
        if abs(left) > 1e-6 or along <= 0.0:
            raise ValueError("collinear poses required for a straight connection")
        pv.line(along)
    elif abs(abs(delta) - math.pi) < 1e-6:
        # U-turn: half circle whose diameter is the lateral gap; lines take the rest.
        radius = abs(left) / 2.0
        pv.line(along).arc(radius, math.copysign(180.0, left)).line(-along)
    else:
        cb, sb = math.cos(b.hdg), math.sin(b.hdg)
        det = math.sin(delta)  # cross(dir_a, dir_b)
        t = (wx * sb - wy * cb) / det  # distance a -> tangent intersection
        u = (ca * wy - sa * wx) / det  # distance tangent intersection -> b
        if t <= 0.0 or u <= 0.0:
            raise ValueError(f"no fillet between {a} and {b} (t={t:.2f}, u={u:.2f})")
        tan_half = math.tan(abs(delta) / 2.0)
        tangent = min(t, u, max_radius * tan_half)
        pv.line(t - tangent).arc(tangent / tan_half, math.degrees(delta)).line(u - tangent)
    end = pv.end
    if math.hypot(end.x - b.x, end.y - b.y) > 1e-6 or abs(wrap(end.hdg - b.hdg)) > 1e-6:
        raise AssertionError(f"fillet missed its target: {end} != {b}")
    return pv


# --------------------------------------------------------------------------- lanes/roads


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

    # ----------------------------------------------------------------------- output

    def to_xml(self) -> ET.Element:
        root = ET.Element("OpenDRIVE")
        ET.SubElement(
            root,
            "header",
            revMajor="1",
            revMinor="6",
            name=self.name,
            version="1",
            vendor="udmc-sumo scripts/make_networks.py",
        )
        for road in self.roads:
            root.append(road_xml(road))
        for junction in self.junctions:
            root.append(junction_xml(junction))
        ET.indent(root)
        return root

    def write(self, path: Path) -> None:
        path.parent.mkdir(parents=True, exist_ok=True)
        text = ET.tostring(self.to_xml(), encoding="unicode")
        path.write_text('<?xml version="1.0" encoding="UTF-8"?>\n' + text + "\n", encoding="utf-8")


def link_xml(parent: ET.Element, tag: str, link: Link | None) -> None:
    if link is None:
        return
    attrs = {"elementType": link.element_type, "elementId": link.element_id}
    if link.contact:
        attrs["contactPoint"] = link.contact
    ET.SubElement(parent, tag, attrs)


def road_mark_xml(parent: ET.Element, marks: list[tuple[float, str]]) -> None:
    for s_offset, mark in marks:
        ET.SubElement(
            parent,
            "roadMark",
            sOffset=fmt(s_offset),
            type=mark,
            weight="standard",
            color="standard",
            width="0.15" if mark != "none" else "0",
            laneChange=lane_change_for(mark),
        )


def lane_change_for(mark: str) -> str:
    """OpenDRIVE ``laneChange`` attribute implied by a mark type (both/none)."""
    return "both" if mark in ("broken", "none") else "none"


def marks_between(marks: list[tuple[float, str]], s0: float, s1: float) -> list[tuple[float, str]]:
    """The roadMarks of [s0, s1) with sOffsets relative to s0 (a section's marks)."""
    active = [mark for offset, mark in marks if offset <= s0 + EPS][-1]
    later = [(offset - s0, mark) for offset, mark in marks if s0 + EPS < offset < s1 - EPS]
    return [(0.0, active), *later]


def lane_xml(lane: Lane, s0: float, s1: float, first: bool, last: bool) -> ET.Element:
    """``lane`` within the lane section [s0, s1); inside a road, lanes continue by id."""
    elem = ET.Element("lane", id=str(lane.id), type=lane.type, level="false")
    link = ET.SubElement(elem, "link")
    pred = lane.pred if first else lane.id
    succ = lane.succ if last else lane.id
    if pred is not None:
        ET.SubElement(link, "predecessor", id=str(pred))
    if succ is not None:
        ET.SubElement(link, "successor", id=str(succ))
    ET.SubElement(elem, "width", sOffset="0", a=fmt(lane.width), b="0", c="0", d="0")
    road_mark_xml(elem, marks_between(lane.marks, s0, s1))
    if lane.speed_kmh is not None:
        ET.SubElement(elem, "speed", sOffset="0", max=fmt(lane.speed_kmh), unit="km/h")
    if lane.allow_only is not None:
        ET.SubElement(elem, "access", sOffset="0", rule="allow", restriction=lane.allow_only)
    return elem


def road_xml(road: Road) -> ET.Element:
    elem = ET.Element(
        "road", name=road.name, length=fmt(road.length), id=road.id, junction=road.junction
    )
    link = ET.SubElement(elem, "link")
    link_xml(link, "predecessor", road.pred)
    link_xml(link, "successor", road.succ)
    ET.SubElement(elem, "type", s="0", type="town")
    plan = ET.SubElement(elem, "planView")
    for s, pose, seg in road.plan.geometries():
        geom = ET.SubElement(
            plan,
            "geometry",
            s=fmt(s),
            x=fmt(pose.x),
            y=fmt(pose.y),
            hdg=fmt(pose.hdg),
            length=fmt(seg.length),
        )
        if abs(seg.curvature) < EPS:
            ET.SubElement(geom, "line")
        else:
            ET.SubElement(geom, "arc", curvature=fmt(seg.curvature))
    ET.SubElement(elem, "elevationProfile")
    ET.SubElement(elem, "lateralProfile")
    lanes = ET.SubElement(elem, "lanes")
    bounds = [*road.sections, road.length]
    for k, (s0, s1) in enumerate(itertools.pairwise(bounds)):
        first, last = k == 0, k == len(road.sections) - 1
        section = ET.SubElement(lanes, "laneSection", s=fmt(s0))
        if road.left:
            left = ET.SubElement(section, "left")
            for lane in reversed(road.left):  # outermost first, as usual in OpenDRIVE
                left.append(lane_xml(lane, s0, s1, first, last))
        center = ET.SubElement(section, "center")
        centre_lane = ET.SubElement(center, "lane", id="0", type="none", level="false")
        ET.SubElement(centre_lane, "link")
        road_mark_xml(centre_lane, marks_between(road.center_marks, s0, s1))
        if road.right:
            right = ET.SubElement(section, "right")
            for lane in road.right:
                right.append(lane_xml(lane, s0, s1, first, last))
    return elem


def junction_xml(junction: Junction) -> ET.Element:
    elem = ET.Element("junction", id=junction.id, name=junction.name)
    for idx, conn in enumerate(junction.connections):
        c = ET.SubElement(
            elem,
            "connection",
            id=str(idx),
            incomingRoad=conn.incoming,
            connectingRoad=conn.connecting,
            contactPoint="start",
        )
        for frm, to in conn.lane_links:
            ET.SubElement(c, "laneLink", {"from": str(frm), "to": str(to)})
    return elem


# --------------------------------------------------------------------------- networks


def polar(radius: float, angle_deg: float) -> tuple[float, float]:
    a = math.radians(angle_deg)
    return radius * math.cos(a), radius * math.sin(a)


def inbound_plan(angle_deg: float, inner: float, length: float) -> PlanView:
    """Straight arm along the ray at ``angle_deg``, driven towards the centre:
    starts ``inner + length`` from the origin and ends ``inner`` from it."""
    x, y = polar(inner + length, angle_deg)
    return PlanView(Pose(x, y, wrap(math.radians(angle_deg + 180.0)))).line(length)


def make_ml_acc() -> Network:
    """Two lanes each way, 400 m long, ending at a T-section with a north-south road.

    Main road 1 runs along +x from (0, 0) to (400, 0): lanes -1/-2 eastbound
    (y = -1.75 / -5.25), 1/2 westbound.  The crossing road has one lane each way,
    centred on x = 412; its arms end 12 m from the main road axis so that the
    turning paths get radii of 8.5-12 m.
    """
    net = Network("ml_acc")
    jid = "100"
    main = net.add(
        two_way_road("1", "main", PlanView(Pose(0.0, 0.0, 0.0)).line(400.0), 2, "solid solid", 60.0)
    )
    main.succ = Link("junction", jid)
    south = net.add(
        two_way_road(
            "2",
            "south_arm",
            PlanView(Pose(412.0, -112.0, math.pi / 2)).line(100.0),
            1,
            "broken",
            50.0,
        )
    )
    south.succ = Link("junction", jid)
    north = net.add(
        two_way_road(
            "3",
            "north_arm",
            PlanView(Pose(412.0, 12.0, math.pi / 2)).line(100.0),
            1,
            "broken",
            50.0,
        )
    )
    north.pred = Link("junction", jid)

    junction = net.junction(jid, "t_section")
    net.connect(junction, main, -1, north, -1)  # left turn from the left lane
    net.connect(junction, main, -2, south, 1)  # right turn from the right lane
    net.connect(junction, south, -1, north, -1)  # straight on
    net.connect(junction, south, -1, main, 1)  # left into the main road
    net.connect(junction, north, 1, south, 1)  # straight on
    net.connect(junction, north, 1, main, 2)  # right into the main road's outer lane
    return net


RING_INNER = 21.5  # ring reference line = inner ring edge; lane centres 23.25 / 26.75 m
RING_HALF_GAP = 30.0  # each arm junction spans +-30 deg of the ring
ARM_END = 40.0  # arms stop 40 m from the centre (room for the entry/exit curves)
ARM_LEN = 130.0


def make_roundabout() -> Network:
    """Two-lane roundabout (counter-clockwise) centred at the origin with four arms.

    Ring road k (k = 0..3) runs counter-clockwise from arm k to arm k+1 (arms at
    0/90/180/270 deg = east/north/west/south).  Its reference line is the inner ring
    edge, so its right lanes -1 (inner) and -2 (outer) lie outside it, centreline of
    the ring carriageway at r = 25 m.  Each arm k is a straight two-way road pointing
    at the centre: lanes -1/-2 inbound, 1/2 outbound.  Junction 10k joins ring k-1,
    ring k and arm k: ring through, entry (arm -> ring) and exit (ring -> arm) for
    both lanes.
    """
    net = Network("roundabout")
    arms: list[Road] = []
    rings: list[Road] = []
    for k in range(4):
        phi = 90.0 * k
        arm = two_way_road(
            f"{k + 1}", f"arm_{k}", inbound_plan(phi, ARM_END, ARM_LEN), 2, "solid solid", 50.0
        )
        arm.succ = Link("junction", f"{10 * (k + 1)}")
        arms.append(net.add(arm))
    for k in range(4):
        start = 90.0 * k + RING_HALF_GAP
        x, y = polar(RING_INNER, start)
        plan = PlanView(Pose(x, y, wrap(math.radians(start + 90.0)))).arc(
            RING_INNER, 90.0 - 2 * RING_HALF_GAP
        )
        ring = Road(
            f"{k + 5}",
            f"ring_{k}",
            plan,
            right=[driving(-1, "broken", 30.0), driving(-2, "solid", 30.0)],
            center_marks=[(0.0, "solid")],
            pred=Link("junction", f"{10 * (k + 1)}"),
            succ=Link("junction", f"{10 * ((k + 1) % 4 + 1)}"),
        )
        rings.append(net.add(ring))
    for k in range(4):
        junction = net.junction(f"{10 * (k + 1)}", f"ring_arm_{k}")
        ring_in, ring_out, arm = rings[k - 1], rings[k], arms[k]
        for lane in (-1, -2):
            net.connect(junction, ring_in, lane, ring_out, lane)  # stay on the ring
        for lane in (-1, -2):
            net.connect(junction, ring_in, lane, arm, -lane)  # leave the ring
        for lane in (-1, -2):
            net.connect(junction, arm, lane, ring_out, lane)  # enter the ring
    return net


SIG_HALF = 12.0  # arms end 12 m from the crossing centre (stop lines)
SIG_ARM = 120.0
SIG_SOLID = 30.0  # last 30 m before the stop line: no lane changes between -1 and -2


def make_sig_inter() -> Network:
    """Signalised four-way crossing centred at the origin.

    Arm k (east/north/west/south) points at the centre.  Incoming lanes: -1 is the
    dedicated left-turn lane (left turn only), -2 goes straight or right; outgoing
    lanes 1/2.  The line between -1 and -2 is broken upstream and solid over the
    last 30 m, which is a lane section of its own (so its own SUMO edge).  Eight
    incoming lanes at 50 km/h exceed netconvert's ``--tls.guess.threshold``
    (250 km/h), so the node becomes a traffic light.
    """
    net = Network("sig_inter")
    jid = "100"
    arms: list[Road] = []
    for k in range(4):
        road = Road(
            f"{k + 1}",
            ("east_arm", "north_arm", "west_arm", "south_arm")[k],
            inbound_plan(90.0 * k, SIG_HALF, SIG_ARM),
            left=[driving(1, "broken", 50.0), driving(2, "solid", 50.0)],
            right=[
                driving(-1, [(0.0, "broken"), (SIG_ARM - SIG_SOLID, "solid")], 50.0),
                driving(-2, "solid", 50.0),
            ],
            center_marks=[(0.0, "solid solid")],
            succ=Link("junction", jid),
            sections=[0.0, SIG_ARM - SIG_SOLID],
        )
        arms.append(net.add(road))
    junction = net.junction(jid, "crossing")
    for k, arm in enumerate(arms):
        left, opposite, right = arms[(k - 1) % 4], arms[(k + 2) % 4], arms[(k + 1) % 4]
        net.connect(junction, arm, -1, left, 1)
        net.connect(junction, arm, -2, opposite, 2)
        net.connect(junction, arm, -2, right, 2)
    return net


MIX_SPEED = 30.0  # km/h; below --crossings.guess.speed-threshold (50 km/h) and tls guessing
UTURN_HALF = 6.25  # carriageway reference lines at y = +-6.25 -> U-turn lane radius 8 m
SCURVE_R = 30.0  # radius of the two arcs that open the median on the east arm


def street(rid: str, name: str, plan: PlanView, two_way: bool = True) -> Road:
    """Town street: one lane each way (broken centre, solid kerb lines) with 2 m
    sidewalks, or (``two_way=False``) a one-way carriageway: lane -1 plus its
    sidewalk, the reference line being the median kerb (solid)."""
    right = [driving(-1, "solid", MIX_SPEED), sidewalk(-2)]
    if not two_way:
        return Road(rid, name, plan, right=right, center_marks=[(0.0, "solid")])
    left = [driving(1, "solid", MIX_SPEED), sidewalk(2)]
    return Road(rid, name, plan, left=left, right=right, center_marks=[(0.0, "broken")])


def chain(first: Road, second: Road) -> None:
    """Link the end of ``first`` directly to the start of ``second`` (no junction);
    both must be one-way roads with the same right lanes."""
    first.succ = Link("road", second.id, "start")
    second.pred = Link("road", first.id, "end")
    for lane_a, lane_b in zip(first.right, second.right, strict=True):
        lane_a.succ, lane_b.pred = lane_b.id, lane_a.id


def make_mix_t_u() -> Network:
    """T-junction with sidewalks and three crosswalks, followed by a U-turn.

    West road 1 (x = 0..100 on y = 0) and the east arm (x = 120..170) form the top
    bar of the T; the stem road 3 leaves northwards from x = 110.  The east arm is a
    divided road: one-way roads 2 (eastbound, south) and 4 (westbound, north) leave
    the T side by side, an S-curve opens a 12.5 m median, and the U-turn road 5 (a
    half circle, lane centre radius 8 m) joins their ends.

    Why this shape: the U-turn is an ordinary road, chained to roads 2 and 4
    without a junction, so SUMO keeps its geometry (netconvert re-shapes junction
    paths itself and would make a 1.75 m turn on an undivided road).  And
    netconvert's --crossings.guess builds crosswalks at a node whenever, walking
    round it, the vehicle lanes form two or more separate runs between sidewalks
    (a loop hung on the end of a two-way road with sidewalks gets crosswalks at its
    neck).  Round a chain node of two one-way roads all vehicle lanes form a single
    run, as at a dead end, so the only crosswalks are the three at the T-junction.
    """
    net = Network("mix_t_u")
    west = net.add(street("1", "west", PlanView(Pose(0.0, 0.0, 0.0)).line(100.0)))
    stem = net.add(street("3", "stem", PlanView(Pose(110.0, 10.0, math.pi / 2)).line(100.0)))
    west.succ = Link("junction", "100")
    stem.pred = Link("junction", "100")

    # S-curve: right arc then left arc of equal angle shifts the carriageway by
    # 2 R (1 - cos a) = UTURN_HALF; a 10 m straight first keeps the crosswalk square.
    bend = math.degrees(math.acos(1.0 - UTURN_HALF / (2.0 * SCURVE_R)))
    straight_end = 50.0 - 10.0 - 2.0 * SCURVE_R * math.sin(math.radians(bend))
    east_plan = PlanView(Pose(120.0, 0.0, 0.0)).line(10.0)
    east_plan.arc(SCURVE_R, -bend).arc(SCURVE_R, bend).line(straight_end)
    uturn_plan = PlanView(east_plan.end).arc(UTURN_HALF, 180.0)
    back_plan = PlanView(uturn_plan.end).line(straight_end)
    back_plan.arc(SCURVE_R, bend).arc(SCURVE_R, -bend).line(10.0)
    eastbound = net.add(street("2", "east_eastbound", east_plan, two_way=False))
    uturn = net.add(street("5", "uturn", uturn_plan, two_way=False))
    westbound = net.add(street("4", "east_westbound", back_plan, two_way=False))
    chain(eastbound, uturn)
    chain(uturn, westbound)
    eastbound.pred, westbound.succ = Link("junction", "100"), Link("junction", "100")
    end = westbound.plan.end
    if math.hypot(end.x - 120.0, end.y) > 1e-6:
        raise AssertionError("westbound carriageway must end at the T-junction")

    t_junction = net.junction("100", "t_junction")
    for inc, in_lane, out, out_lane in (
        (west, -1, eastbound, -1),  # straight east
        (west, -1, stem, -1),  # left into the stem
        (westbound, -1, west, 1),  # straight west
        (westbound, -1, stem, -1),  # right into the stem
        (stem, 1, west, 1),  # right out of the stem
        (stem, 1, eastbound, -1),  # left out of the stem
    ):
        net.connect(t_junction, inc, in_lane, out, out_lane, speed_kmh=MIX_SPEED)
    return net


BUILDERS = {
    "ml_acc": make_ml_acc,
    "roundabout": make_roundabout,
    "sig_inter": make_sig_inter,
    "mix_t_u": make_mix_t_u,
}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument(
        "--out-dir",
        type=Path,
        default=Path(__file__).resolve().parent.parent / "networks",
        help="where to write the .xodr files (default: the repository's networks/)",
    )
    out_dir = parser.parse_args().out_dir
    for name, build in BUILDERS.items():
        path = out_dir / f"{name}.xodr"
        build().write(path)
        print(f"wrote {path}")


if __name__ == "__main__":
    main()
