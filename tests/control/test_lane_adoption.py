"""The path follows the ego into the lane beside it that it settled on
(``control.rules.lane_adoption``)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from udmc_testing import DATA, EGO, carla_town_missing

from udmc_sumo.control.rules.lane_adoption import (
    LaneAdoption,
    LaneAdoptionConfig,
    neighbour_lane_at,
    worth_following,
)
from udmc_sumo.control.rules.replan import path_from_lane
from udmc_sumo.drivers import make_driver
from udmc_sumo.experiments.episode import load_network, run_episode
from udmc_sumo.maps.lane_graph import LaneGraph
from udmc_sumo.maps.reference_path import ReferencePath
from udmc_sumo.scenario import load_scenario

CONFIG = LaneAdoptionConfig()


@pytest.fixture(scope="module")
def ml_acc():
    """ml_acc's road -1 has lanes -1_0 (leads off the route) and -1_1 (leads on)."""
    network = load_network(load_scenario("ml_acc"))
    start, heading, goal = EGO["ml_acc"]
    return network, network.route(start, goal, start_heading=heading)


def on_lane(lane, s: float, r: float = 0.0, dyaw: float = 0.0, v: float = 6.0) -> np.ndarray:
    xy = np.asarray(lane.position(s))
    yaw = float(lane.heading_at(s))
    xy = xy + r * np.array([-math.sin(yaw), math.cos(yaw)])
    return np.array([*xy, yaw + dyaw, v, 0.0, 0.0])


def test_the_lane_the_ego_keeps_to_is_found_beside_the_paths(ml_acc) -> None:
    network, _ = ml_acc
    left, right = network.lane("-1_1"), network.lane("-1_0")
    s = right.length - 30.0
    assert neighbour_lane_at(network, right, on_lane(left, s), CONFIG) is left
    assert neighbour_lane_at(network, left, on_lane(right, s, r=0.4), CONFIG) is right
    # On the line between the two, or crossing it at an angle: changing, not settled.
    assert neighbour_lane_at(network, right, on_lane(right, s, r=0.5 * right.width),
                             CONFIG) is None
    assert neighbour_lane_at(network, right, on_lane(left, s, dyaw=math.radians(20)),
                             CONFIG) is None
    # On the path's own lane: nothing beside it to adopt.
    assert neighbour_lane_at(network, right, on_lane(right, s), CONFIG) is None


def test_only_after_settle_time_near_a_junction_and_on_the_same_lane(ml_acc) -> None:
    network, _ = ml_acc
    left, right = network.lane("-1_1"), network.lane("-1_0")
    ego = on_lane(left, left.length - 30.0)
    watch = LaneAdoption(network, CONFIG)
    t = 0.0
    while t < CONFIG.settle_time:
        assert watch.settled_lane(t, right, ego, to_junction=30.0) is None
        t += 0.05
    assert watch.settled_lane(t, right, ego, to_junction=30.0) is left
    # Far from the next junction the tracking term brings the ego back: no adoption.
    far = LaneAdoption(network, CONFIG)
    for k in range(40):
        assert far.settled_lane(0.05 * k, right, ego, CONFIG.junction_within + 20.0) is None
    # Leaving the lane for a moment restarts the watch.
    back = LaneAdoption(network, CONFIG)
    back.settled_lane(0.0, right, ego, 30.0)
    back.settled_lane(0.5, right, on_lane(right, right.length - 30.0), 30.0)
    assert back.settled_lane(1.2, right, ego, 30.0) is None
    assert back.settled_lane(2.2, right, ego, 30.0) is left


def test_from_a_lane_that_leads_off_the_route_the_new_path_changes_back(ml_acc) -> None:
    """The route goes on from -1_1 only: planned again from -1_0 the path has a lane change
    back, which the lane change gap rule checks (``direct=False``); the held rule's replan
    (``direct=True``) refuses such a path."""
    network, route = ml_acc
    graph = LaneGraph.build(network)
    lane = network.lane("-1_0")
    xy = np.asarray(lane.position(lane.length - 60.0))
    assert path_from_lane(graph, route, lane, xy) is None
    path = path_from_lane(graph, route, lane, xy, direct=False)
    assert path is not None and path.lane_at(0.0).id == "-1_0"
    assert path.lane_change_spans and path.road_lane_at(path.lane_change_spans[0][1]).id == "-1_1"
    assert np.linalg.norm(path.position(0.0) - xy) < 0.1
    assert worth_following(path)  # a change between two normal lanes: the gap rule checks it


def test_a_path_that_ends_before_the_next_junction_is_not_taken(ml_acc) -> None:
    """Its goal's lane can only be reached by a swerve across (town03_ml_acc)."""
    network, _ = ml_acc
    lane = network.lane("-1_1")
    short = network.route(lane.position(20.0), lane.position(60.0),
                          start_heading=float(lane.heading_at(20.0)))
    path = ReferencePath.from_route(network, short)
    assert not path.junction_spans and not worth_following(path)


@pytest.mark.slow
@pytest.mark.skipif(carla_town_missing("Town10HD") is not None,
                    reason=str(carla_town_missing("Town10HD")))
def test_beside_its_path_at_a_junction_the_ego_does_not_cut_back_across() -> None:
    """Town10HD benchmark route random_4500_0 (see the scenario file): before, the ego steered
    back onto its path inside junction 189, into the car beside it, at 60.05 s."""
    result = run_episode(load_scenario(DATA / "town10hd_settled_beside_path.toml"),
                         make_driver("udmc"))
    s, steps = result.summary, result.steps
    assert s["collisions"] == 0, s["events"]
    assert steps["clearance_vehicle_m"].min() > 1.0
    assert "20_4" in set(steps["lane_id"])  # it did drive beside its path
    assert any(lane.startswith(":189_") for lane in steps["lane_id"])  # and on through 189
