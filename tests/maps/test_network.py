"""RoadNetwork: markings, the lane frame, locate/route, stop lines, junction areas, connections
and which of them yield to which."""

from __future__ import annotations

import math
import subprocess
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pytest

from udmc_sumo.maps.connections import Connection
from udmc_sumo.maps.lane import Lane, LaneMatch, Marking
from udmc_sumo.maps.network import RoadNetwork
from udmc_sumo.maps.opendrive.convert import convert
from udmc_sumo.sumo_install import sumo_binary, sumo_home

MARKS = Path(__file__).resolve().parents[1] / "data" / "marks.xodr"


@pytest.fixture(scope="module")
def net(tmp_path_factory: pytest.TempPathFactory) -> RoadNetwork:
    return RoadNetwork.load(convert(MARKS, tmp_path_factory.mktemp("cache")))


@pytest.fixture(scope="module")
def tls_net(tmp_path_factory: pytest.TempPathFactory) -> RoadNetwork:
    """A four-arm signalised crossing from plain XML (netconvert normalises its offset)."""
    d = tmp_path_factory.mktemp("tls")
    (d / "n.nod.xml").write_text("""<nodes>
  <node id="C" x="500" y="500" type="traffic_light"/>
  <node id="W" x="400" y="500"/><node id="E" x="600" y="500"/>
  <node id="S" x="500" y="400"/><node id="N" x="500" y="600"/>
</nodes>""")
    edges = "".join(f'<edge id="{a}2{b}" from="{a}" to="{b}" numLanes="2" speed="13.9"/>'
                    for a, b in (("W", "C"), ("C", "E"), ("E", "C"), ("C", "W"), ("S", "C"),
                                 ("C", "N"), ("N", "C"), ("C", "S")))
    (d / "e.edg.xml").write_text(f"<edges>{edges}</edges>")
    out = d / "cross.net.xml"
    subprocess.run([str(sumo_binary("netconvert")), "-n", str(d / "n.nod.xml"), "-e",
                    str(d / "e.edg.xml"), "-o", str(out), "--no-warnings"], check=True,
                   capture_output=True, env={"SUMO_HOME": str(sumo_home()), "PATH": "/usr/bin"})
    return RoadNetwork.load(out)


# -- loading ----------------------------------------------------------------------------------
def test_load_errors(tmp_path: Path) -> None:
    with pytest.raises(FileNotFoundError, match=r"nope\.net\.xml"):
        RoadNetwork.load(tmp_path / "nope.net.xml")
    bad = tmp_path / "bad.net.xml"
    bad.write_text("<net><edge id='x'")
    with pytest.raises(ValueError, match="not a valid SUMO network"):
        RoadNetwork.load(bad)
    empty = tmp_path / "empty.net.xml"
    empty.write_text('<net version="1.20"><location netOffset="0.00,0.00" convBoundary="0,0,1,1" '
                     'origBoundary="0,0,1,1" projParameter="!"/></net>')
    with pytest.raises(ValueError, match="no edges"):
        RoadNetwork.load(empty)


def test_lane_attributes(net: RoadNetwork) -> None:
    lane = net.lanes["-10_2"]
    assert (lane.edge_id, lane.index, lane.function, lane.orig_id) == ("-10", 2, "normal",
                                                                       "10_-2")
    assert lane.width == pytest.approx(3.5) and lane.speed_limit > 0
    assert lane.allows("passenger") and not lane.allows("pedestrian") and lane.is_vehicle_lane
    assert not lane.is_internal and lane.shape.shape[1] == 2
    sidewalk = net.lanes["-10_0"]
    assert sidewalk.allows("pedestrian") and not sidewalk.allows("passenger")
    assert not sidewalk.is_vehicle_lane
    internal = next(ln for ln in net.lanes.values() if ln.function == "internal")
    assert internal.is_internal and internal.left is Marking.NONE is internal.right
    assert net.left_of(lane) is net.lanes["-10_3"] and net.right_of(lane) is net.lanes["-10_1"]
    assert net.right_of(sidewalk) is None and net.left_of(net.lanes["-10_3"]) is None


# -- markings ----------------------------------------------------------------------------------
@pytest.mark.parametrize(("lane_id", "right", "left"), [
    ("-10_1", Marking.ROAD_EDGE, Marking.SOLID),   # lane -3: sidewalk right, solid to -2
    ("-10_2", Marking.SOLID, Marking.BROKEN),      # lane -2
    ("-10_3", Marking.BROKEN, Marking.OPPOSING),   # lane -1: opposite direction on its left
    ("10_1", Marking.ROAD_EDGE, Marking.OPPOSING),  # lane 1
    ("-30_0", Marking.ROAD_EDGE, Marking.ROAD_EDGE),  # one-way single lane
    ("-20#0_0", Marking.ROAD_EDGE, Marking.BROKEN),  # "solid broken": crossable from lane -2
    ("-20#0_1", Marking.SOLID, Marking.OPPOSING),    # ... not from lane -1
    ("20#0_0", Marking.ROAD_EDGE, Marking.SOLID),    # left side, lane 2
    ("20#0_1", Marking.BROKEN, Marking.OPPOSING),    # left side, lane 1
])
def test_markings(net: RoadNetwork, lane_id: str, right: Marking, left: Marking) -> None:
    lane = net.lanes[lane_id]
    assert (lane.right, lane.left) == (right, left)


def test_marking_properties() -> None:
    assert [m for m in Marking if m.crossable] == [Marking.BROKEN]
    assert {m for m in Marking if m.is_boundary} == {Marking.ROAD_EDGE, Marking.OPPOSING}


def test_lane_change_queries(net: RoadNetwork) -> None:
    assert net.lanes["-10_2"].can_change_left() and not net.lanes["-10_2"].can_change_right()
    assert not net.lanes["-10_1"].can_change_left()
    assert not net.lanes["-10_3"].can_change_left()  # opposing traffic


# -- lane frame ----------------------------------------------------------------------------------
def _arc_lane(radius: float = 50.0, n: int = 40) -> Lane:
    a = np.linspace(0.0, math.pi / 2, n)
    shape = np.column_stack([radius * np.sin(a), radius * (1 - np.cos(a))])  # left turn
    length = float(np.sum(np.linalg.norm(np.diff(shape, axis=0), axis=1)))
    return Lane(id="arc_0", edge_id="arc", index=0, shape=shape, length=length, width=3.2,
                speed_limit=10.0, allowed=frozenset({"passenger"}), function="normal")


def _segment_midpoints(lane: Lane) -> np.ndarray:
    cum = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(lane.shape, axis=0), axis=1))])
    return 0.5 * (cum[:-1] + cum[1:]) * lane.length / cum[-1]


@pytest.mark.parametrize("r", [-1.6, -0.4, 0.0, 0.7, 1.6])
def test_round_trip_on_curved_lanes(net: RoadNetwork, r: float) -> None:
    for lane in (_arc_lane(), net.lanes["-10_2"], net.lanes["10_1"]):
        for s in _segment_midpoints(lane):
            s2, r2 = lane.local_coordinates(lane.position(float(s), r))
            assert (s2, r2) == pytest.approx((s, r), abs=1e-9)


def test_round_trip_anywhere_on_a_bend() -> None:
    lane = _arc_lane()
    rng = np.random.default_rng(0)
    s = rng.uniform(0.0, lane.length, 500)
    r = rng.uniform(-1.6, 1.6, 500)
    s2, r2 = lane.local_coordinates_many(lane.positions(s, r))
    # Near vertices on the inside of the bend two segments claim a point (piecewise frame).
    assert np.max(np.abs(r2 - r)) < 1e-3
    assert np.max(np.abs(s2 - s)) < 0.1
    assert np.median(np.abs(s2 - s)) < 1e-9


def test_frame_conventions() -> None:
    lane = _arc_lane()
    # Left of the +x heading is +y (the first chord of the arc is tilted by half a step).
    assert lane.position(0.0, 1.0) == pytest.approx((0.0, 1.0), abs=0.05)
    assert lane.local_coordinates((10.0, -2.0))[1] < 0  # right is negative
    assert lane.heading_at(0.0) == pytest.approx(0.0, abs=0.05)
    assert lane.heading_at(lane.length) == pytest.approx(math.pi / 2, abs=0.05)
    assert lane.heading_at(np.array([0.0, lane.length])).shape == (2,)
    assert lane.width_at(3.0) == 3.2 and np.all(lane.width_at(np.zeros(4)) == 3.2)
    # Beyond the ends the frame extrapolates the end segments.
    before = lane.position(-5.0, 0.3)
    assert before[0] < 0
    assert lane.local_coordinates(before) == pytest.approx((-5.0, 0.3), abs=1e-9)
    end = lane.position(lane.length + 4.0, 0.0)
    assert lane.local_coordinates(end) == pytest.approx((lane.length + 4.0, 0.0), abs=1e-9)
    assert lane.positions(np.array([1.0, 2.0]), 0.5) == pytest.approx(
        np.array([lane.position(1.0, 0.5), lane.position(2.0, 0.5)]))


def test_s_is_in_sumo_lane_positions() -> None:
    shape = np.array([[0.0, 0.0], [100.0, 0.0]])
    lane = Lane(id="x_0", edge_id="x", index=0, shape=shape, length=101.0, width=3.0,
                speed_limit=10.0, allowed=frozenset(), function="normal")
    assert lane.geometric_length == pytest.approx(100.0)
    assert lane.length_factor == pytest.approx(1.01)
    assert lane.local_coordinates((50.0, 0.0))[0] == pytest.approx(50.5)
    assert lane.position(101.0) == pytest.approx((100.0, 0.0))


# -- locate / route ------------------------------------------------------------------------------
def test_locate_uses_heading(net: RoadNetwork) -> None:
    between = (30.0, 0.0)  # on the centre line: -10_3 at y = -1.75, 10_1 at y = +1.75
    east = net.locate(between, heading=0.0)
    west = net.locate(between, heading=math.pi)
    assert east[0].lane.id == "-10_3" and all(m.lane.id != "10_1" for m in east)
    assert west[0].lane.id == "10_1"
    assert west[0].heading_error == pytest.approx(0.0, abs=1e-9)
    assert east[0].distance == pytest.approx(1.75, abs=1e-6) and east[0].inside
    on_lane = net.locate((30.0, -5.25))[0]
    assert on_lane.lane.id == "-10_2" and on_lane.distance < 1e-6
    # s is a SUMO lane position: all lanes of an edge share one length, so the geometric arc
    # length is scaled per lane.
    assert on_lane.s == pytest.approx(30.0 * on_lane.lane.length_factor, abs=1e-6)
    assert on_lane.lane.length_factor != pytest.approx(1.0, abs=1e-4)
    assert on_lane.heading_error is None
    walk = net.locate((30.0, -12.0), vclass="pedestrian")
    assert walk and all(m.lane.allows("pedestrian") for m in walk)
    assert walk[0].lane.id == "-10_0"


def test_locate_off_road(net: RoadNetwork) -> None:
    assert net.locate((30.0, 150.0), max_dist=3.0) == []


def test_route_along_a_lane(net: RoadNetwork) -> None:
    route = net.route((20.0, -5.0), (80.0, -5.5), start_heading=0.0)
    assert route.edges == ("-10",)
    assert route.start_lane.id == "-10_2" and route.goal_lane.id == "-10_2"
    f = route.start_lane.length_factor
    assert route.start_s == pytest.approx(20.0 * f, abs=1e-6)
    assert route.goal_s == pytest.approx(80.0 * f, abs=1e-6)
    assert route.length_m == pytest.approx(route.goal_s - route.start_s, abs=1e-6)
    assert route.start_offset_m == pytest.approx(0.25, abs=1e-6)
    assert route.goal_offset_m == pytest.approx(0.25, abs=1e-6)


def test_route_picks_a_reachable_goal_lane(net: RoadNetwork) -> None:
    goal = (40.0, 6.0)  # 1.25 m from road 30's lane (unconnected), 4.25 m from lane 10_1
    assert net.locate(goal)[0].lane.id == "-30_0"
    route = net.route((20.0, -1.75), goal, start_heading=0.0)
    assert route.goal_lane.id == "10_1"
    assert route.edges[0] == "-10" and route.edges[-1] == "10"  # U-turn at the dead end
    assert route.goal_offset_m == pytest.approx(4.25, abs=1e-6)
    assert route.length_m > 2 * 200


def test_route_errors(net: RoadNetwork) -> None:
    with pytest.raises(ValueError, match=r"start .* not within"):
        net.route((30.0, 150.0), (80.0, -5.5))
    with pytest.raises(ValueError, match=r"goal .* not within"):
        net.route((20.0, -5.0), (1000.0, 1000.0))
    with pytest.raises(ValueError, match="no route"):
        net.route((20.0, 7.25), (80.0, -5.5), start_heading=0.0)  # from road 30: unconnected


# -- stop lines, junctions ------------------------------------------------------------------------
def test_stop_lines(tls_net: RoadNetwork) -> None:
    lines = tls_net.stop_lines
    assert lines and {s.tls_id for s in lines} == {"C"}
    assert len({s.link_index for s in lines}) == len(lines)
    for s in lines:
        lane = tls_net.lanes[s.lane_id]
        assert s.xy == pytest.approx(tuple(lane.shape[-1]))
        assert s.heading == pytest.approx(lane.heading_at(lane.length))
        assert s.width == lane.width
        assert tls_net.lanes[s.via_lane].function == "internal"
        assert tls_net.lanes[s.to_lane].function == "normal"


def test_junction_areas(tls_net: RoadNetwork, net: RoadNetwork) -> None:
    assert set(tls_net.junction_areas) == {"C"}  # dead ends have no area
    ox, oy = tls_net.net_offset
    location = next(ET.parse(tls_net.path).iter("location"))
    assert f"{ox:.2f},{oy:.2f}" == location.get("netOffset") != "0.00,0.00"
    assert tls_net.junction_at((500 + ox, 500 + oy)) == "C"
    assert tls_net.junction_at((450 + ox, 500 + oy)) is None
    assert net.net_offset == (0.0, 0.0)



def test_a_point_on_the_seam_between_two_lanes_is_on_the_road(net: RoadNetwork) -> None:
    # SUMO lengths are the shapes' rounded to 0.01 m. On Town03 (junction 786 into road 57) a
    # point exactly at the hand-over came out at s = -1e-12 on the next lane and at 6.913 on
    # the junction lane of length 6.91: on neither, so the metrics called it off-road.
    lane = next(ln for ln in net.lanes.values() if ln.is_vehicle_lane and not ln.is_internal)
    on = LaneMatch(lane=lane, s=-1e-12, r=0.2, distance=0.2, heading_error=None)
    assert on.inside
    assert LaneMatch(lane=lane, s=lane.length + 0.003, r=0.2, distance=0.2,
                     heading_error=None).inside
    assert not LaneMatch(lane=lane, s=-0.5, r=0.2, distance=0.5, heading_error=None).inside
    assert not LaneMatch(lane=lane, s=1.0, r=0.6 * lane.width, distance=2.0,
                         heading_error=None).inside


# -- connections and right of way ------------------------------------------------------------
NETWORKS = Path(__file__).resolve().parents[2] / "networks"


@pytest.fixture(scope="module")
def built_in(tmp_path_factory: pytest.TempPathFactory) -> dict[str, RoadNetwork]:
    cache = tmp_path_factory.mktemp("built-in")
    return {n: RoadNetwork.load(convert(NETWORKS / f"{n}.xodr", cache))
            for n in ("sig_inter", "roundabout")}


def _into(net: RoadNetwork, from_edge: str, to_edge: str) -> list[Connection]:
    return [c for ln in net.edge_lanes(from_edge) for c in net.connections_from(ln.id)
            if c.to_edge == to_edge]


def test_connections_of_a_signalised_left_turn(built_in: dict[str, RoadNetwork]) -> None:
    net = built_in["sig_inter"]
    # networks/README.md: the ego comes in on -4 and turns left onto 3 from the left-turn lane.
    (left,) = _into(net, "-4#1", "3#1")
    assert (left.from_lane, left.to_lane, left.from_edge) == ("-4#1_1", "3#1_1", "-4#1")
    assert left.direction == "l" and left.turn == 1
    assert left.tls_id == "100" and left.junction_id == "100" and left.link_index >= 0
    assert net.lanes[left.via_lane].is_internal
    assert net.connection_via(left.from_lane, left.via_lane) == left
    assert net.connection_via(left.from_lane, "no-such-lane") is None
    (right,) = _into(net, "-4#1", "1#1")
    assert right.turn == -1 and _into(net, "-4#1", "2#1")[0].turn == 0
    assert net.approach_lane(net.lanes[left.via_lane]) is net.lanes[left.from_lane]
    assert left.from_lane in net.incoming_lanes(left.via_lane)
    # Every link of the light has its own index into the state string.
    signalled = [c for ln in net.lanes.values() for c in net.connections_from(ln.id)
                 if c.tls_id == "100" and not ln.is_internal and ln.is_vehicle_lane]
    assert len({c.link_index for c in signalled}) == len(signalled) >= 12


def test_a_permissive_left_turn_yields_to_the_oncoming_straight(
        built_in: dict[str, RoadNetwork]) -> None:
    net = built_in["sig_inter"]
    (left,) = _into(net, "-4#1", "3#1")
    oncoming = _into(net, "-2#1", "4#1")
    straight = next(c for c in oncoming if c.direction == "s")
    foes = net.yields_to(left)
    assert straight in foes
    assert all(f.junction_id == "100" and f != left for f in foes)
    assert left not in net.yields_to(straight)  # the straight has priority, not the turn
    assert net.yields_to(left) is foes  # computed once


def test_a_roundabout_entry_yields_to_the_ring(built_in: dict[str, RoadNetwork]) -> None:
    net = built_in["roundabout"]
    # networks/README.md: ring edges -5 .. -8; arm -4 enters the ring at node 40 onto -8.
    entries = _into(net, "-4", "-8")
    ring = _into(net, "-7", "-8")
    assert entries and ring and all(c.turn == 0 for c in ring)
    for entry in entries:
        foes = net.yields_to(entry)
        assert foes and all(f in ring for f in foes)
    for c in ring:
        assert not set(net.yields_to(c)) & set(entries)


def test_connection_errors(built_in: dict[str, RoadNetwork]) -> None:
    net = built_in["roundabout"]
    with pytest.raises(KeyError, match="no edge"):
        net.edge_lanes("no-such-edge")
    ghost = Connection(from_lane="a", to_lane="b", via_lane="", from_edge="x", to_edge="y",
                       junction_id="40", direction="s", tls_id="", link_index=-1)
    with pytest.raises(KeyError, match="no connection a -> b"):
        net.yields_to(ghost)
    assert net.connections_from("no-such-lane") == ()
