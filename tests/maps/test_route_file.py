"""Leaderboard route files on the built-in networks: reading, writing, snapping, planning.

ml_acc (networks/README.md): road 1 from (0, 0) to (400, 0), eastbound lanes -1_0 / -1_1 at
y = -5.25 / -1.75, westbound 1_1 / 1_0 at y = 1.75 / 5.25; T-junction 100 at x = 412 with the
north arm -3_0 (x = 413.75, northbound) reached from -1_1 by the left turn :100_5_0.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from udmc_sumo.maps.lane import Lane, LaneMatch
from udmc_sumo.maps.network import RoadNetwork
from udmc_sumo.maps.opendrive.convert import convert
from udmc_sumo.maps.route_file import (
    PlannedRoute,
    RouteSpec,
    RouteWaypoint,
    plan_route,
    read_route_file,
    snap_waypoint,
    write_route_file,
)

NETWORKS = Path(__file__).resolve().parents[2] / "networks"
EAST, WEST, NORTH = 0.0, math.pi, math.pi / 2


@pytest.fixture(scope="module")
def ml_acc(tmp_path_factory: pytest.TempPathFactory) -> RoadNetwork:
    return RoadNetwork.load(convert(NETWORKS / "ml_acc.xodr", tmp_path_factory.mktemp("cache")))


@pytest.fixture(scope="module")
def sig_inter(tmp_path_factory: pytest.TempPathFactory) -> RoadNetwork:
    return RoadNetwork.load(convert(NETWORKS / "sig_inter.xodr",
                                    tmp_path_factory.mktemp("cache")))


def spec(net: RoadNetwork, *poses: tuple[float, float, float], rid: str = "0") -> RouteSpec:
    return RouteSpec(rid, "test", tuple(RouteWaypoint.from_map(x, y, h, net.net_offset)
                                        for x, y, h in poses))


# -- snapping ------------------------------------------------------------------------------
def test_point_beside_a_lane_snaps_to_it_with_its_distance(ml_acc: RoadNetwork) -> None:
    m = snap_waypoint(ml_acc, (150.0, -7.0), EAST, "t")  # 1.75 m outside the right lane
    assert m.lane.id == "-1_0"
    assert m.distance == pytest.approx(1.75, abs=1e-6)
    assert m.s == pytest.approx(150.0, abs=0.01)
    m = snap_waypoint(ml_acc, (150.0, -2.5), EAST, "t")
    assert (m.lane.id, round(m.distance, 6)) == ("-1_1", 0.75)


def test_heading_picks_the_direction_on_a_two_way_road(ml_acc: RoadNetwork) -> None:
    # 0.5 m left of the centre line: 1.25 m from the westbound lane, 2.25 m from the eastbound.
    assert snap_waypoint(ml_acc, (100.0, 0.5), WEST, "t").lane.id == "1_1"
    east = snap_waypoint(ml_acc, (100.0, 0.5), EAST, "t")
    assert (east.lane.id, round(east.distance, 6)) == ("-1_1", 2.25)
    assert snap_waypoint(ml_acc, (100.0, 0.5), None, "t").lane.id == "1_1"  # no yaw: nearest
    # A yaw against every lane in reach falls back to the nearest lane.
    assert snap_waypoint(ml_acc, (413.0, 60.0), 0.0, "t").lane.id in ("-3_0", "3_0")


def test_point_in_a_junction_snaps_to_the_connection_its_yaw_follows(ml_acc: RoadNetwork
                                                                   ) -> None:
    turn = ml_acc.lane(":100_5_0")  # left turn -1_1 -> -3_0
    x, y = turn.position(0.5 * turn.length)
    h = float(turn.heading_at(0.5 * turn.length))
    assert ml_acc.junction_at((x, y)) == "100"
    m = snap_waypoint(ml_acc, (x + 0.3, y - 0.3), h, "t")
    assert m.lane is turn and m.distance < 0.5
    # Heading south in the same spot: the right turn -1_0 -> 2_0 or the straight 3_0 -> 2_0.
    south = snap_waypoint(ml_acc, (x, y), -NORTH, "t")
    assert south.lane.is_internal and south.lane.id in (":100_4_0", ":100_1_0")
    assert abs(south.heading_error) < math.radians(60.0)


class _Candidates:
    """Stands in for a RoadNetwork whose ``locate`` finds the given lanes (nearest first)."""

    path = Path("stub.net.xml")

    def __init__(self, *matches: LaneMatch) -> None:
        self.matches = list(matches)

    def locate(self, xy: object, heading: object = None, vclass: object = None,
               max_dist: float = 3.0) -> list[LaneMatch]:
        return [m for m in self.matches if m.distance <= max_dist]


def _lane(lane_id: str, function: str = "normal", lane_type: str = "driving") -> Lane:
    return Lane(id=lane_id, edge_id=lane_id.rsplit("_", 1)[0], index=0,
                shape=np.array([[0.0, 0.0], [0.2, 0.0]]), length=0.2, width=3.0,
                speed_limit=10.0, allowed=frozenset({"passenger"}), function=function,
                lane_type=lane_type)


def test_a_normal_lane_a_metre_farther_beats_the_junction_lanes_at_its_end() -> None:
    # CARLA towns have lanes of a few decimetres at junctions: beside one, the junction lanes
    # starting at its end (each turning a different way) are as near as the lane itself.
    short, turn = _lane("86_0"), _lane(":87_0_0", function="internal", lane_type="")
    net = _Candidates(LaneMatch(turn, 0.5, -0.7, 0.7, None), LaneMatch(short, 0.1, -1.0, 1.0, None))
    assert snap_waypoint(net, (0.1, -1.0), 0.0, "t").lane is short  # type: ignore[arg-type]
    far = _Candidates(LaneMatch(turn, 0.5, -0.7, 0.7, None), LaneMatch(short, 0.1, -1.8, 1.8, None))
    assert snap_waypoint(far, (0.1, -1.8), 0.0, "t").lane is turn  # type: ignore[arg-type]


def test_a_driving_lane_beats_a_nearer_parking_lane() -> None:
    parking, driving = _lane("5_0", lane_type="parking"), _lane("5_1")
    net = _Candidates(LaneMatch(parking, 0.1, 0.2, 0.2, None),
                      LaneMatch(driving, 0.1, 2.8, 2.8, None))
    assert snap_waypoint(net, (0.1, 0.2), 0.0, "t").lane is driving  # type: ignore[arg-type]
    alone = _Candidates(LaneMatch(parking, 0.1, 0.2, 0.2, None))
    assert snap_waypoint(alone, (0.1, 0.2), 0.0, "t").lane is parking  # type: ignore[arg-type]


def test_point_with_no_lane_near_is_refused_in_one_line(ml_acc: RoadNetwork) -> None:
    with pytest.raises(ValueError, match=r"^route 7 waypoint 2 at map \(200\.00, 40\.00\) is "
                                         r"not within 15 m of a lane open to passenger") as e:
        snap_waypoint(ml_acc, (200.0, 40.0), EAST, "route 7 waypoint 2")
    assert "\n" not in str(e.value)
    # 14 m from the outer westbound lane is still within reach.
    assert snap_waypoint(ml_acc, (200.0, 19.25), WEST, "t").distance == pytest.approx(14.0)


def test_plan_route_refuses_an_unsnappable_waypoint_by_route_and_index(ml_acc: RoadNetwork
                                                                      ) -> None:
    bad = spec(ml_acc, (50.0, -1.75, EAST), (200.0, -40.0, EAST), rid="r5")
    with pytest.raises(ValueError, match=r"^route r5 waypoint 1 at map"):
        plan_route(ml_acc, bad)


# -- planning ------------------------------------------------------------------------------
def test_route_through_a_junction_waypoint_takes_its_turn(ml_acc: RoadNetwork) -> None:
    turn = ml_acc.lane(":100_5_0")
    x, y = turn.position(0.5 * turn.length)
    planned = plan_route(ml_acc, spec(ml_acc, (300.0, -1.0, EAST),
                                      (x, y, float(turn.heading_at(0.5 * turn.length))),
                                      (413.8, 60.0, NORTH)))
    r = planned.route
    assert r.edges == ("-1", "-3")
    assert (r.start_lane.id, r.goal_lane.id) == ("-1_1", "-3_0")
    assert r.length_m == pytest.approx(100.0 + turn.length + 48.0, abs=0.5)
    assert planned.snap_distances == pytest.approx((0.75, 0.0, 0.05), abs=1e-6)
    assert r.start_offset_m == pytest.approx(0.75) and r.goal_offset_m == pytest.approx(0.05)


def test_last_waypoint_in_a_junction_ends_the_route_before_it(ml_acc: RoadNetwork) -> None:
    turn = ml_acc.lane(":100_5_0")
    x, y = turn.position(0.5 * turn.length)
    r = plan_route(ml_acc, spec(ml_acc, (300.0, -1.75, EAST),
                                (x, y, float(turn.heading_at(0.5 * turn.length))))).route
    assert r.edges == ("-1",) and r.goal_lane.id == "-1_1"
    assert r.goal_s == pytest.approx(400.0 - 1.0, abs=0.05)  # END_MARGIN before the junction


def test_multi_waypoint_route_passes_every_waypoint_in_order(sig_inter: RoadNetwork) -> None:
    # sig_inter: in on the east arm (-1#0 then -1#1, westbound, y = 1.75 / 5.25), left turn at
    # the crossing, out on the north arm (2#1 then 2#0, northbound, x = 1.75 / 5.25); one
    # or two waypoints on each of the four edges, one 0.75 m beside its lane.
    wps = [(120.0, 1.0, WEST), (60.0, 2.5, WEST), (30.0, 1.75, WEST), (1.75, 30.0, NORTH),
           (2.0, 100.0, NORTH)]
    planned = plan_route(sig_inter, spec(sig_inter, *wps))
    edges = planned.route.edges
    assert edges == ("-1#0", "-1#1", "2#1", "2#0")
    assert len(planned.waypoints) == 5
    # Every waypoint's lane lies on the route, in order.
    order = [edges.index(w.lane.edge_id) for w in planned.waypoints]
    assert order == sorted(order)
    assert planned.route.length_m == pytest.approx(
        sig_inter.route((120.0, 1.75), (1.75, 100.0), start_heading=WEST).length_m, abs=1.0)


def test_waypoint_behind_the_previous_one_on_its_lane_loops_round(ml_acc: RoadNetwork) -> None:
    # Back along the eastbound lane: round the north arm's turnaround and back west and east.
    planned = plan_route(ml_acc, spec(ml_acc, (300.0, -1.75, EAST), (200.0, -1.75, EAST)))
    r = planned.route
    assert r.edges[0] == r.edges[-1] == "-1" and "-3" in r.edges and "1" in r.edges
    assert r.length_m > 2 * 100.0 + 2 * 400.0 - 100.0


def test_waypoints_in_one_place_get_no_loop_between_them(ml_acc: RoadNetwork) -> None:
    # The second lands 0.4 m behind the first (as on the seam of a short edge): one place, not a
    # loop round the T-junction and back.
    r = plan_route(ml_acc, spec(ml_acc, (100.0, -1.75, EAST), (99.6, -2.0, EAST),
                                (300.0, -1.75, EAST))).route
    assert r.edges == ("-1",) and r.length_m == pytest.approx(200.0, abs=0.01)


def test_a_route_needs_two_waypoints(ml_acc: RoadNetwork) -> None:
    with pytest.raises(ValueError, match="needs a start and a goal"):
        plan_route(ml_acc, spec(ml_acc, (300.0, -1.75, EAST)))
    with pytest.raises(ValueError, match=r"^route 0: all its waypoints lie within 1 m"):
        plan_route(ml_acc, spec(ml_acc, (300.0, -1.75, EAST), (300.5, -1.75, EAST)))


# -- the file ------------------------------------------------------------------------------
def test_route_file_round_trip_in_carla_frame(tmp_path: Path, ml_acc: RoadNetwork) -> None:
    routes = [RouteSpec("0", "Town03", (RouteWaypoint(8.914989, -96.977425, 0.3, 0.0, -0.0, 90.0),
                                        RouteWaypoint(10.0, 4.0, yaw=-45.5))),
              RouteSpec("b", "Town05", (RouteWaypoint(0.0, 0.0), RouteWaypoint(3.0, 4.0)))]
    path = tmp_path / "r.xml"
    write_route_file(path, routes, comment="made by a test -- twice")
    text = path.read_text()
    assert text.startswith('<?xml version="1.0"') and "made by a test" in text
    assert read_route_file(path) == routes
    # CARLA is left-handed: y mirrored, yaw clockwise.
    x, y, h = routes[0].waypoints[0].map_pose(ml_acc.net_offset)
    assert (x, y, h) == pytest.approx((8.914989, 96.977425, -math.pi / 2))
    assert 'x="8.914989" y="-96.977425" z="0.3" pitch="0" roll="0" yaw="90"' in text
    assert routes[1].waypoints[0].map_pose((0.0, 0.0))[2] is None


def test_planned_route_writes_back_as_a_route_file(tmp_path: Path, ml_acc: RoadNetwork) -> None:
    planned: PlannedRoute = plan_route(ml_acc, spec(ml_acc, (50.0, -2.0, EAST),
                                                    (350.0, -6.0, EAST)))
    path = tmp_path / "back.xml"
    write_route_file(path, [planned.to_spec(ml_acc.net_offset)])
    again = plan_route(ml_acc, read_route_file(path)[0])
    assert again.route.edges == planned.route.edges
    assert max(again.snap_distances) < 0.01  # written on the lanes' centrelines


def test_reads_the_leaderboard_layout_and_skips_other_elements(tmp_path: Path) -> None:
    # The leaderboard's own files list the attributes alphabetically, one route after another;
    # elements other than waypoints (weather, scenarios of later versions) are not routes.
    path = tmp_path / "lb.xml"
    path.write_text(
        '<?xml version="1.0" encoding="UTF-8"?>\n<routes>\n'
        '  <route id="16" town="Town05">\n'
        '    <weather cloudiness="5.0" precipitation="0.0"/>\n'
        '    <waypoint pitch="360.0" roll="0.0" x="-188.5" y="-89.7" yaw="-89.9" z="0.0"/>\n'
        '    <waypoint pitch="0.0" roll="0.0" x="-140.2" y="-45.1" yaw="0.3" z="1.5"/>\n'
        '  </route>\n  <route id="17" town="Town05">\n'
        '    <waypoint pitch="0.0" roll="0.0" x="1.0" y="2.0" yaw="180.0" z="0.0"/>\n'
        '    <waypoint pitch="0.0" roll="0.0" x="3.0" y="4.0" yaw="180.0" z="0.0"/>\n'
        '  </route>\n</routes>\n')
    routes = read_route_file(path)
    assert [(r.id, r.town, len(r.waypoints)) for r in routes] == [("16", "Town05", 2),
                                                                    ("17", "Town05", 2)]
    assert routes[0].waypoints[1] == RouteWaypoint(-140.2, -45.1, 1.5, 0.0, 0.0, 0.3)


@pytest.mark.parametrize(("text", "message"), [
    ("<routes><route", "not an XML route file"),
    ("<scenarios/>", "expected a <routes> root"),
    ("<routes/>", "no <route>"),
    ('<routes><route town="T"><waypoint x="1" y="2"/></route></routes>', "has no id"),
    ('<routes><route id="4" town="T"/></routes>', "route 4 has no <waypoint>"),
    ('<routes><route id="4"><waypoint x="1"/></route></routes>', "route 4 waypoint 0 has no y"),
    ('<routes><route id="4"><waypoint x="1" y="2"/><waypoint x="a" y="2"/></route></routes>',
     r"route 4 waypoint 1: x='a' is not a finite number"),
    ('<routes><route id="4"><waypoint x="1" y="2"/></route><route id="4"><waypoint x="1" y="2"/>'
     '</route></routes>', "route id '4' appears twice"),
])
def test_malformed_route_files_are_refused(tmp_path: Path, text: str, message: str) -> None:
    path = tmp_path / "bad.xml"
    path.write_text(text)
    with pytest.raises(ValueError, match=message):
        read_route_file(path)


def test_missing_route_file(tmp_path: Path) -> None:
    with pytest.raises(FileNotFoundError, match="route file not found"):
        read_route_file(tmp_path / "none.xml")
