"""Seeded random routes on the built-in networks."""

from __future__ import annotations

import itertools
from pathlib import Path

import pytest
from udmc_testing import carla_town, carla_town_missing

from udmc_sumo.maps.lane_graph import LaneGraph
from udmc_sumo.maps.network import RoadNetwork
from udmc_sumo.maps.opendrive.convert import convert
from udmc_sumo.maps.random_routes import SnappedWaypoint, draw_routes
from udmc_sumo.maps.route_file import plan_route, plan_through, snap_waypoint

NETWORKS = Path(__file__).resolve().parents[2] / "networks"


@pytest.fixture(scope="module")
def nets(tmp_path_factory: pytest.TempPathFactory) -> dict[str, RoadNetwork]:
    cache = tmp_path_factory.mktemp("cache")
    return {name: RoadNetwork.load(convert(NETWORKS / f"{name}.xodr", cache))
            for name in ("ml_acc", "roundabout", "sig_inter")}


def key(routes: list) -> list:
    return [(r.id, r.route.edges, r.route.start_lane.id, round(r.route.start_s, 9),
             r.route.goal_lane.id, round(r.route.goal_s, 9)) for r in routes]


def test_same_seed_same_routes_other_seed_other_routes(nets: dict[str, RoadNetwork]) -> None:
    net = nets["sig_inter"]
    a, b = draw_routes(net, 6, seed=3), draw_routes(net, 6, seed=3)
    assert key(a) == key(b)
    assert [r.id for r in a] == [f"random_3_{k}" for k in range(6)]
    assert key(draw_routes(net, 6, seed=4)) != key(a)
    # The first routes of a longer draw are the same routes.
    assert key(draw_routes(net, 8, seed=3))[:6] == key(a)


@pytest.mark.parametrize("name", ["ml_acc", "roundabout", "sig_inter"])
def test_lengths_in_range_on_car_lanes_and_every_route_plannable(
        nets: dict[str, RoadNetwork], name: str) -> None:
    net = nets[name]
    routes = draw_routes(net, 10, seed=0, min_length=150.0, max_length=450.0, town=name)
    assert len(routes) == 10
    for r in routes:
        assert 150.0 <= r.length_m <= 450.0
        assert r.town == name and r.snap_distances == (0.0, 0.0)
        for lane in (r.route.start_lane, r.route.goal_lane):
            assert lane.allows("passenger") and not lane.is_internal
            assert lane.lane_type == "driving"
        # Written as a route file entry and planned again: the same route.
        again = plan_route(net, r.to_spec(net.net_offset))
        assert again.route.edges == r.route.edges
        assert again.length_m == pytest.approx(r.length_m, abs=0.05)


def test_no_turnarounds_unless_asked(nets: dict[str, RoadNetwork]) -> None:
    # ml_acc is one 400 m road with dead ends: most pairs 200-600 m apart need SUMO's
    # turnaround at a road end, where the route turns back onto the other direction.
    net = nets["ml_acc"]

    def turns_back(edges: tuple[str, ...]) -> bool:
        return any(b == f"-{a}" or a == f"-{b}" for a, b in itertools.pairwise(edges))

    assert not any(turns_back(r.route.edges) for r in draw_routes(net, 10, seed=0))
    assert any(turns_back(r.route.edges) for r in draw_routes(net, 10, seed=0, turnarounds=True))


def test_no_such_pair_is_a_clear_error(nets: dict[str, RoadNetwork]) -> None:
    with pytest.raises(ValueError, match=r"found 0 of 2 routes .* 5000 to 6000 m in 40 draws"):
        draw_routes(nets["ml_acc"], 2, seed=0, min_length=5000.0, max_length=6000.0,
                    attempts_per_route=20)
    with pytest.raises(ValueError, match="n >= 1"):
        draw_routes(nets["ml_acc"], 0, seed=0)
    with pytest.raises(ValueError, match="min_length <= max_length"):
        draw_routes(nets["ml_acc"], 1, seed=0, min_length=600.0, max_length=200.0)
    with pytest.raises(ValueError, match="no driving lane open to tram"):
        draw_routes(nets["ml_acc"], 1, seed=0, vclass="tram")


@pytest.mark.skipif(carla_town_missing("Town04") is not None,
                    reason=str(carla_town_missing("Town04")))
def test_every_route_drawn_keeps_to_its_lanes_from_the_start_lane() -> None:
    """Town04: a start lane whose only way on leaves the route's lanes (it exits before the
    route's next edge) made a route judged off route 5 s after its start; such draws are
    drawn again."""
    net = RoadNetwork.load(convert(carla_town("Town04")))
    graph = LaneGraph.build(net)
    trap = plan_through(net, "trap", "Town04", [
        SnappedWaypoint(k, xy, h, snap_waypoint(net, xy, h, f"waypoint {k}"))
        for k, (xy, h) in enumerate((((388.12, 85.89), -1.58), ((258.79, 287.32), None)))])
    with pytest.raises(ValueError, match="none of the start lanes"):
        graph.astar_route(trap.route, leave_route=False)
    for r in draw_routes(net, 30, seed=1234, town="Town04"):
        graph.astar_route(r.route, leave_route=False)  # raises if it must leave the route


@pytest.mark.skipif(carla_town_missing("Town10HD") is not None,
                    reason=str(carla_town_missing("Town10HD")))
def test_no_route_starts_where_its_first_lane_change_cannot_be_made() -> None:
    """Town10HD seed-2500 route 13 started 1.4 m before road 20's stop line in the lane beside
    its right turn's: its path shifted 3.5 m in 3.8 m from rest, which SUMO's driver did by
    moving sideways on the spot and the ego never could. Such draws are drawn again."""
    from udmc_sumo.maps.random_routes import cramped_start
    from udmc_sumo.maps.reference_path import ReferencePath

    net = RoadNetwork.load(convert(carla_town("Town10HD")))
    graph = LaneGraph.build(net)
    trap = plan_through(net, "trap", "Town10HD", [
        SnappedWaypoint(k, xy, h, snap_waypoint(net, xy, h, f"waypoint {k}"))
        for k, (xy, h) in enumerate((((-23.458, -16.611), 3.1385), ((40.137, -130.574), None)))])
    path = ReferencePath(graph.astar_route(trap.route, leave_route=False))
    assert cramped_start(path)
    for r in draw_routes(net, 30, seed=2500, town="Town10HD"):
        path = ReferencePath(graph.astar_route(r.route, leave_route=False))
        assert not cramped_start(path), r.id


@pytest.mark.skipif(carla_town_missing("Town04") is not None,
                    reason=str(carla_town_missing("Town04")))
def test_no_route_starts_with_more_lane_changes_than_room_before_its_junction() -> None:
    """Town04 seed-1500 route 2 started on road 40's lane 4 with three changes to lane 1 in the
    35 m before junction 1176: held by the traffic, the ego crossed the lanes in the junction
    and hit a car."""
    from udmc_sumo.maps.random_routes import cramped_start
    from udmc_sumo.maps.reference_path import ReferencePath

    net = RoadNetwork.load(convert(carla_town("Town04")))
    trap = plan_through(net, "trap", "Town04", [
        SnappedWaypoint(k, xy, h, snap_waypoint(net, xy, h, f"waypoint {k}"))
        for k, (xy, h) in enumerate((((-154.008, -26.741), -0.0013), ((4.958, -4.861), None)))])
    path = ReferencePath(LaneGraph.build(net).astar_route(trap.route, leave_route=False))
    assert len(path.lane_change_spans) >= 3 and cramped_start(path)
