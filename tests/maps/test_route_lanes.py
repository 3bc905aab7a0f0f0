"""The lane-level path of a route keeps to the route's lanes when the lane changes it needs are
short or cross a line that forbids them (``LaneGraph.astar_route``'s relaxations), instead of
leaving the route for another way to the goal."""

from __future__ import annotations

import logging
import math

import pytest
from udmc_testing import carla_town, carla_town_missing

from udmc_sumo.maps.carla_frame import carla_to_map
from udmc_sumo.maps.lane_graph import LaneGraph
from udmc_sumo.maps.network import RoadNetwork
from udmc_sumo.maps.opendrive.convert import convert
from udmc_sumo.maps.random_routes import SnappedWaypoint
from udmc_sumo.maps.reference_path import ReferencePath
from udmc_sumo.maps.route_file import plan_through, snap_waypoint
from udmc_sumo.maps.routing import route_lanes


def _route(net: RoadNetwork, points: list[tuple[float, float, float]]):
    ends = [SnappedWaypoint(k, (x, y), h, snap_waypoint(net, (x, y), h, f"waypoint {k}"))
            for k, (x, y, h) in enumerate(points)]
    return plan_through(net, "r", net.path.stem, ends).route


def _lanes(path) -> list[str]:
    out: list[str] = []
    for w in path:
        if not out or out[-1] != w.lane.id:
            out.append(w.lane.id)
    return out


def test_a_start_in_a_turn_lane_crosses_its_line_to_go_straight(
        nets, caplog: pytest.LogCaptureFixture) -> None:
    """sig_inter's left-turn lane is walled off by a solid line: a route straight on from it
    changes lanes across the line (with a warning), not turn left and come back."""
    net = nets["sig_inter"]
    route = _route(net, [(1.75, -40.0, math.pi / 2), (5.25, 60.0, math.pi / 2)])
    start = net.lanes[route.start_lane.id]
    assert not start.can_change_right("passenger")  # the line the path must cross
    with caplog.at_level(logging.WARNING):
        path = LaneGraph.build(net).astar_route(route)
    assert set(_lanes(path)) <= route_lanes(net, route)
    assert any(w.via == "right" for w in path)
    assert "across a line that forbids the lane change" in caplog.text


def test_a_turn_reached_over_short_edges_changes_lanes_on_them(
        tmp_path_factory, caplog: pytest.LogCaptureFixture) -> None:
    """Town10HD: a right turn two junctions after a start in the left lane, with 9 m and 3 m
    edges between, too short for a 10 m lane change (a random benchmark route). The edges are
    joined by lane-section links, which a change may span (``maps.lane_links``): no relaxed
    planning is needed, and every change is 10 m at least."""
    town = carla_town("Town10HD")
    if town is None:
        pytest.skip(carla_town_missing("Town10HD"))
    net = RoadNetwork.load(convert(town, tmp_path_factory.mktemp("town10")))
    pts = [carla_to_map(101.535, -33.558, 74.876, net.net_offset),
           carla_to_map(-26.147, 140.556, 0.344, net.net_offset)]
    route = _route(net, [(float(x), float(y), float(h)) for x, y, h in pts])
    with caplog.at_level(logging.INFO):
        path = LaneGraph.build(net).astar_route(route)
    assert "planned with lane changes" not in caplog.text
    spans = ReferencePath(path).lane_change_spans
    assert spans and all(b - a >= 9.0 for a, b in spans), spans
    lanes = _lanes(path)
    assert set(lanes) <= route_lanes(net, route), lanes
    assert lanes[-1] == route.goal_lane.id


def test_three_lanes_over_before_a_split_fit_in_56_m(tmp_path_factory,
                                                      caplog: pytest.LogCaptureFixture) -> None:
    """Town04: a start in the leftmost of four lanes 56 m before the split whose right branch
    the route takes (a random benchmark route): three brisk changes, not the other branch."""
    town = carla_town("Town04")
    if town is None:
        pytest.skip(carla_town_missing("Town04"))
    net = RoadNetwork.load(convert(town, tmp_path_factory.mktemp("town04")))
    pts = [carla_to_map(-75.153, 383.879, -36.646, net.net_offset),
           carla_to_map(360.035, 113.804, -42.614, net.net_offset)]
    route = _route(net, [(float(x), float(y), float(h)) for x, y, h in pts])
    with caplog.at_level(logging.INFO):
        path = LaneGraph.build(net).astar_route(route)
    lanes = _lanes(path)
    assert set(lanes) <= route_lanes(net, route), lanes
    assert sum(w.via in ("left", "right") for w in path) == 3
    assert "planning on all lanes" not in caplog.text


def test_three_lanes_over_in_93_m_are_planned_20_m_each(tmp_path_factory,
                                                        caplog: pytest.LogCaptureFixture) -> None:
    """Town04 seed-1500 route 28: from road -35's lane 4 to lane 1, 93 m before junction 850.
    Planned 10 m each, the changes put the path 23 deg off its road at 8 m/s and the ego swung
    from lane to lane into a U-turn link; 20 m changes fit and are planned first."""
    town = carla_town("Town04")
    if town is None:
        pytest.skip(carla_town_missing("Town04"))
    net = RoadNetwork.load(convert(town, tmp_path_factory.mktemp("town04")))
    pts = [carla_to_map(387.457, -272.562, 74.3, net.net_offset),
           carla_to_map(73.184, -249.07, -64.737, net.net_offset)]
    route = _route(net, [(float(x), float(y), float(h)) for x, y, h in pts])
    with caplog.at_level(logging.INFO):
        path = ReferencePath(LaneGraph.build(net).astar_route(route))
    assert "20 m planned" in caplog.text
    spans = path.lane_change_spans
    assert len(spans) == 3 and all(b - a >= 18.0 for a, b in spans), spans
    assert spans[-1][1] < path.junction_spans[0][0]
