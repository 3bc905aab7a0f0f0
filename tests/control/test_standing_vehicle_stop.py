"""The standing vehicle stop line (``control.rules.standing_vehicle_stop``)."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from udmc_testing import DATA, EGO, carla_town_missing

from udmc_sumo.control.rules.standing_vehicle_stop import (
    StandingVehicleStopConfig,
    keep_lane,
    outline,
    standing_vehicle_line,
)
from udmc_sumo.drivers import make_driver
from udmc_sumo.experiments.episode import load_network, run_episode
from udmc_sumo.maps.reference_path import ReferencePath
from udmc_sumo.observation import Agent, AgentKind
from udmc_sumo.scenario import load_scenario

CONFIG = StandingVehicleStopConfig()
EGO_HALF_WIDTH, EGO_HALF_LENGTH = 0.925, 2.345
S0 = 10.0


@pytest.fixture(scope="module")
def path() -> ReferencePath:
    network = load_network(load_scenario("sig_inter"))
    start, heading, goal = EGO["sig_inter"]
    return ReferencePath.from_route(network, network.route(start, goal, start_heading=heading))


def car(path: ReferencePath, s: float, right: float, angle_deg: float, speed: float) -> Agent:
    """A 5 x 1.8 m car centred ``right`` [m] right of the path at ``s``, turned ``angle_deg``
    to the path's left."""
    h = float(path.heading_at(s))
    xy = path.position(s) + right * np.array([math.sin(h), -math.cos(h)])
    yaw = h + math.radians(angle_deg)
    v = speed * np.array([math.cos(yaw), math.sin(yaw)])
    return Agent(id="c", kind=AgentKind.VEHICLE, pose=np.array([*xy, yaw]), velocity=v,
                 speed=speed, accel=0.0, length=5.0, width=1.8,
                 history=np.tile([*xy, yaw, *v], (15, 1)))


def line(path: ReferencePath, *vehicles: Agent) -> float | None:
    return standing_vehicle_line(path, vehicles, S0, EGO_HALF_WIDTH, EGO_HALF_LENGTH, CONFIG)


def test_outline_is_the_rectangle_of_the_car(path) -> None:
    pts = outline(car(path, 30.0, 0.0, 0.0, 0.0))
    s, d = zip(*(path.local_coordinates(p, s_hint=30.0) for p in pts), strict=True)
    assert min(s) == pytest.approx(27.5, abs=0.05) and max(s) == pytest.approx(32.5, abs=0.05)
    assert min(d) == pytest.approx(-0.9, abs=0.05) and max(d) == pytest.approx(0.9, abs=0.05)


def test_a_car_standing_across_the_way_gets_a_line_before_its_nose(path) -> None:
    across = car(path, 35.0, 2.6, 40.0, 0.0)
    nose = min(path.local_coordinates(p, s_hint=35.0)[0] for p in outline(across)
               if abs(path.local_coordinates(p, s_hint=35.0)[1])
               < EGO_HALF_WIDTH + CONFIG.clearance)
    assert line(path, across) == pytest.approx(nose - CONFIG.gap, abs=1e-9)


def test_a_parked_car_beside_the_way_a_moving_one_or_one_too_close_get_none(path) -> None:
    assert line(path, car(path, 35.0, 3.5, 0.0, 0.0)) is None  # the next lane over
    assert line(path, car(path, 35.0, 2.6, 40.0, 3.0)) is None  # moving: F_VE, F_TTC
    assert line(path, car(path, S0 + 60.0, 0.0, 90.0, 0.0)) is None  # beyond the lookahead


def test_closer_than_the_gap_a_line_stands_just_before_the_car_if_the_ego_can_stop(path) -> None:
    close = car(path, S0 + EGO_HALF_LENGTH + 2.0, 0.0, 90.0, 0.0)  # its side 1.1 m ahead
    nearest = S0 + EGO_HALF_LENGTH + 2.0 - 0.9
    crept = standing_vehicle_line(path, [close], S0, EGO_HALF_WIDTH, EGO_HALF_LENGTH, CONFIG,
                                  v0=0.3)
    assert crept == pytest.approx(nearest - CONFIG.min_gap, abs=0.05)
    # At 8 m/s it is too late to stop there: F_VE and F_TTC must keep the distance.
    assert standing_vehicle_line(path, [close], S0, EGO_HALF_WIDTH, EGO_HALF_LENGTH, CONFIG,
                                 v0=8.0) is None


def test_a_car_standing_in_the_lane_is_left_to_the_ttc_field_where_it_may_be_passed(
        path) -> None:
    # The OCP may pass it in the next lane: a stop line would forbid that.
    assert line(path, car(path, 30.0, 0.0, 0.0, 0.0)) is None
    assert line(path, car(path, 30.0, 0.0, 90.0, 0.0)) is not None  # across the lane


def test_a_car_crossing_slowly_inside_the_junction_gets_a_line(path) -> None:
    # Town10HD seed-2500 route 29: a car at 2 m/s crossed the ego's way inside junction 719;
    # over the 0.5 s horizon F_VE felt it about 5 m off, and the ego touched it at 5.7 m/s.
    entry = next(a for a, _, _ in path.junction_spans)

    def at(right: float, angle: float, speed: float, lane: str = ":j_0_0") -> Agent:
        return dataclasses.replace(car(path, 72.0, right, angle, speed), lane_id=lane)

    def stop(a: Agent) -> float | None:
        return standing_vehicle_line(path, [a], 45.0, EGO_HALF_WIDTH, EGO_HALF_LENGTH, CONFIG)

    coming = at(4.0, 90.0, 2.0)  # 4 m right of the path, heading across it at 2 m/s
    assert stop(coming) == pytest.approx(entry, abs=1e-9)  # waited for before the junction
    assert stop(at(4.0, -90.0, 2.0)) is None  # going away from the path
    assert stop(at(4.0, 90.0, 4.0)) is None  # faster: a crossing foe, for the right of way
    assert stop(at(0.0, 0.0, 2.0)) is None  # going the ego's way: a leader
    assert stop(at(4.0, 90.0, 2.0, lane="-4#1_0")) is None  # not inside a junction


def test_a_car_standing_in_the_lane_gets_a_line_in_a_junction_or_in_a_queue(path) -> None:
    # sig_inter's path is on the junction's lanes from about 65 to 80 m: no lane changes.
    assert path.in_junction(72.0) and not path.in_junction(30.0)
    in_junction = car(path, 72.0, 0.0, 0.0, 0.0)
    entry = next(a for a, _, _ in path.junction_spans)
    # The ego waits before the junction, not in it behind the car.
    assert standing_vehicle_line(path, [in_junction], 45.0, EGO_HALF_WIDTH, EGO_HALF_LENGTH,
                                 CONFIG) == pytest.approx(entry, abs=1e-9)
    # Queued before a red light's line at 50 m: the ego stops behind it, not beside it.
    queued = car(path, 30.0, 0.0, 0.0, 0.0)
    assert line(path, queued) is None
    assert standing_vehicle_line(path, [queued], S0, EGO_HALF_WIDTH, EGO_HALF_LENGTH, CONFIG,
                                 queue_end_s=50.0) == pytest.approx(27.5 - CONFIG.gap, abs=0.1)
    assert standing_vehicle_line(path, [queued], S0, EGO_HALF_WIDTH, EGO_HALF_LENGTH, CONFIG,
                                 queue_end_s=20.0) is None  # beyond the light's line


def test_a_queue_reaching_back_into_a_junction_is_waited_for_before_it(path) -> None:
    entry, exit_s, _ = path.junction_spans[0]
    queued = car(path, exit_s + 4.0, 0.0, 90.0, 0.0)  # across the lane, 3.1 m past the exit
    # Stopped 2 m behind it, the ego's 4.7 m would stand in the junction: the line moves to
    # its entry, while the ego can still stop there ...
    assert standing_vehicle_line(path, [queued], entry - 12.0, EGO_HALF_WIDTH,
                                 EGO_HALF_LENGTH, CONFIG, v0=6.0) == pytest.approx(entry)
    # ... and stays behind the car once it cannot (6 m/s, its front 2 m before the entry).
    late = standing_vehicle_line(path, [queued], entry - EGO_HALF_LENGTH - 2.0, EGO_HALF_WIDTH,
                                 EGO_HALF_LENGTH, CONFIG, v0=6.0)
    assert late == pytest.approx(exit_s + 3.1 - CONFIG.gap, abs=0.1)


def test_a_car_standing_on_a_lane_with_no_neighbour_gets_a_line() -> None:
    network = load_network(load_scenario("ml_acc"))
    start, heading, goal = EGO["ml_acc"]
    path = ReferencePath.from_route(network, network.route(start, goal, start_heading=heading))
    one_lane, two_lanes = 410.0, 200.0  # after the junction, its exit road has one lane
    assert network.left_of(path.lane_at(one_lane)) is None
    assert network.right_of(path.lane_at(one_lane)) is None
    for s, expected_line in ((one_lane, True), (two_lanes, False)):
        got = standing_vehicle_line(path, [car(path, s, 0.0, 0.0, 0.0)], s - 20.0,
                                    EGO_HALF_WIDTH, EGO_HALF_LENGTH, CONFIG, network=network)
        assert (got is not None) is expected_line


def test_the_nearest_standing_car_counts(path) -> None:
    near, far = car(path, 30.0, 2.6, 40.0, 0.0), car(path, 45.0, 0.0, 90.0, 0.0)
    assert line(path, far, near) == pytest.approx(line(path, near), abs=1e-9)
    assert line(path, far) is not None and line(path, far) > line(path, near)


@pytest.mark.slow
@pytest.mark.skipif(carla_town_missing("Town04") is not None,
                    reason=str(carla_town_missing("Town04")))
def test_the_ego_waits_for_a_car_standing_across_its_way_in_a_junction() -> None:
    result = run_episode(load_scenario(DATA / "town04_standing_in_junction.toml"),
                         make_driver("udmc"))
    s, steps = result.summary, result.steps
    assert s["collisions"] == 0, s["events"]
    at_junction = steps[steps["t"] > 22.0]  # it came there at 8 m/s, the car stood across
    assert at_junction["clearance_vehicle_m"].min() > 1.0
    assert at_junction["vx"].min() < 0.1  # and it waited
    assert steps["progress_m"].max() > 150.0  # it drove, up to that junction


def test_stopping_behind_a_standing_car_the_ego_keeps_its_lane(path) -> None:
    """Town03 seed-2500 route 24: closing in on a car standing in the junction ahead, its
    F_VE pushed the ego over the broken line; it stood at the light in the next lane and at
    green cut back to its path, into the car there. Up to the stop the lane's crossable lines
    are walls, unless the path itself changes lanes before it."""
    broken, solid, none = 1, 2, 0
    kind = np.array([[solid, broken, broken, none]] * 10)
    kept = keep_lane(kind, path, S0, S0 + 20.0)
    assert kept.tolist() == [[solid, solid, solid, none]] * 10
    assert kind[0, 1] == broken  # the caller's rows are not changed
    network = load_network(load_scenario("ml_acc"))
    start, heading, goal = EGO["ml_acc"]
    changing = ReferencePath.from_route(network, network.route(start, goal,
                                                               start_heading=heading))
    (a, b), = changing.lane_change_spans[:1]
    assert keep_lane(kind, changing, a - 5.0, b).tolist() == kind.tolist()
    assert keep_lane(kind, changing, b + 1.0, b + 20.0).tolist() == kept.tolist()
