"""The path's lane changes wait for a gap in the target lane (``control.rules.lane_change_gap``)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from udmc_testing import DATA, EGO, TOWN03, TOWN03_MISSING, carla_town, carla_town_missing

from udmc_sumo.control.rules.lane_change_gap import (
    LaneChangeGapConfig,
    LaneChangeGate,
    gap_is_safe,
    held_lines,
    held_reference,
    target_gap,
)
from udmc_sumo.control.rules.replan import path_from_here, path_from_lane
from udmc_sumo.drivers import make_driver
from udmc_sumo.experiments.episode import load_network, run_episode
from udmc_sumo.maps.lane_graph import LaneGraph
from udmc_sumo.maps.lane_lines import lines_around
from udmc_sumo.maps.reference_path import ReferencePath
from udmc_sumo.observation import Agent, AgentKind
from udmc_sumo.scenario import load_scenario

CONFIG = LaneChangeGapConfig()
HALF_LENGTH = 2.345


@pytest.fixture(scope="module")
def ml_acc():
    """ml_acc's path starts on lane -1_0 and changes left onto -1_1 over its first 40 m."""
    network = load_network(load_scenario("ml_acc"))
    start, heading, goal = EGO["ml_acc"]
    path = ReferencePath.from_route(network, network.route(start, goal, start_heading=heading))
    assert path.lane_change_spans[0][0] == 0.0
    assert (path.lane_at(0.0).id, path.lane_at(45.0).id) == ("-1_0", "-1_1")
    return network, path


def car(network, lane_id: str, s: float, speed: float) -> Agent:
    lane = network.lane(lane_id)
    xy, yaw = np.array(lane.position(s)), float(lane.heading_at(s))
    v = speed * np.array([math.cos(yaw), math.sin(yaw)])
    return Agent(id="c", kind=AgentKind.VEHICLE, pose=np.array([*xy, yaw]), velocity=v,
                 speed=speed, accel=0.0, length=5.0, width=1.8,
                 history=np.tile([*xy, yaw, *v], (15, 1)), lane_id=lane_id)


def ego_at(network, s: float, v: float) -> np.ndarray:
    lane = network.lane("-1_0")
    return np.array([*lane.position(s), float(lane.heading_at(s)), v, 0.0, 0.0])


@pytest.mark.parametrize(("s", "speed", "safe"), [
    (30.0 - 28.0, 15.0, False),  # a fast follower 28 m behind: it would run into the ego
    (30.0 - 40.0, 5.0, True),  # a slow one further back
    (30.0 + 1.0, 0.0, False),  # beside the ego
    (30.0 + 15.0, 5.0, True),  # a leader with room
])
def test_the_gap_check_reads_followers_and_leaders_in_the_target_lane(ml_acc, s, speed,
                                                                      safe) -> None:
    network, _ = ml_acc
    target = network.lane("-1_1")
    assert gap_is_safe(target, network, [car(network, "-1_1", s, speed)],
                       ego_at(network, 30.0, 0.0)[:2], 0.0, HALF_LENGTH, CONFIG) is safe


def test_at_the_lane_end_a_car_just_into_the_junction_counts(ml_acc) -> None:
    # Held at the end of -1_0, the ego is level with a car that has just left -1_1 onto its
    # junction lane: it is beside the ego, not gone.
    network, _ = ml_acc
    end = network.lane("-1_0").length - 3.0
    via = next(c.via_lane for c in network.connections_from("-1_1") if c.via_lane)
    just_in = car(network, via, 1.0, 2.0)
    assert not gap_is_safe(network.lane("-1_1"), network, [just_in],
                           ego_at(network, end, 0.0)[:2], 0.0, HALF_LENGTH, CONFIG)
    far_in = car(network, via, 12.0, 8.0)
    assert gap_is_safe(network.lane("-1_1"), network, [far_in],
                       ego_at(network, end, 0.0)[:2], 0.0, HALF_LENGTH, CONFIG)


def test_a_car_in_another_lane_does_not_count(ml_acc) -> None:
    network, _ = ml_acc
    beside_in_own_lane = car(network, "-1_0", 31.0, 0.0)
    assert gap_is_safe(network.lane("-1_1"), network, [beside_in_own_lane],
                       ego_at(network, 30.0, 0.0)[:2], 0.0, HALF_LENGTH, CONFIG)


def test_a_car_overtaking_the_ego_is_no_queue_to_stop_behind(ml_acc) -> None:
    # Town03 seed-2000 route 7: a car at 13 m/s drew level with the held ego at 8.6 m/s. Its
    # centre 0.2 m ahead made it the leader, and "stop behind the leader" put the stop 5 m
    # behind the ego: the reference ran backwards, the solve failed, the ego swerved into it.
    network, path = ml_acc
    target = network.lane("-1_1")
    ego = ego_at(network, 30.0, 8.6)
    overtaking = car(network, "-1_1", 30.2, 13.0)
    gap = target_gap(target, network, [overtaking], ego[:2], 8.6, HALF_LENGTH, CONFIG)
    assert not gap.safe and math.isinf(gap.leader_rear)
    slower = car(network, "-1_1", 30.2, 8.0)
    gap = target_gap(target, network, [slower], ego[:2], 8.6, HALF_LENGTH, CONFIG)
    assert not gap.safe and gap.leader_rear == pytest.approx(30.2 - 2.5, abs=0.05)
    # Behind a slower car level with it, the held ego stops where it is, not behind itself.
    gate = LaneChangeGate(path, network, CONFIG)
    hold = gate.hold(0.0, 0.05, 10, ego, path.local_coordinates(ego[:2])[0], [slower],
                     HALF_LENGTH)
    assert hold is not None and hold.stop_s == pytest.approx(30.0, abs=0.05)
    s0 = path.local_coordinates(ego[:2])[0]
    s_steps = s0 + 0.05 * np.arange(1, 11) * 8.6
    ref = np.column_stack([path.position(s_steps), path.heading_at(s_steps), np.full(10, 8.6)])
    held, _ = held_reference(ref, hold, d_max=3.0)
    s_held = network.lane("-1_0").local_coordinates_many(held[:, :2])[0]
    assert np.all(s_held >= 30.0 - 0.05) and np.all(held[:, 3] == 0.0)


def test_without_a_gap_the_reference_stays_on_the_lane_and_returns_after(ml_acc) -> None:
    network, path = ml_acc
    gate = LaneChangeGate(path, network, CONFIG)
    ego = ego_at(network, 30.0, 5.0)
    s0 = path.local_coordinates(ego[:2])[0]
    follower = car(network, "-1_1", 2.0, 15.0)
    assert gate.hold(0.0, 0.05, 10, ego, s0, [], HALF_LENGTH) is None  # free: the path
    hold = gate.hold(0.0, 0.05, 10, ego, s0, [follower], HALF_LENGTH)
    assert hold is not None and hold.lane.id == "-1_0" and np.all(hold.weight == 0.0)
    s_steps = s0 + 0.25 * np.arange(1, 11) * 5.0
    ref = np.column_stack([path.position(s_steps), path.heading_at(s_steps), np.full(10, 8.0)])
    held, off_path = held_reference(ref, hold, d_max=3.0)
    assert off_path.all()
    source = network.lane("-1_0")
    assert max(source.distance(p) for p in held[:, :2]) < 0.05
    # Its lines are the held lane's, in the held points' frames: the ego keeps to that lane.
    offset, kind = lines_around(network, source, held[:, :2], held[:, 2], slots=4)
    for row, kinds in zip(offset, kind, strict=True):
        real = row[kinds > 0]
        assert np.min(np.abs(real - 1.75)) < 0.05 and np.min(np.abs(real + 1.75)) < 0.05
    assert max(source.distance(p) for p in ref[:, :2]) > 0.5  # the path moves across
    # The follower has gone by: back to the path over release_time, not at once.
    later = gate.hold(1.0, 0.05, 10, ego, s0, [], HALF_LENGTH)
    assert later is not None and 0.0 < later.weight[0] < later.weight[-1] < 1.0
    assert gate.hold(1.0 + CONFIG.release_time, 0.05, 10, ego, s0, [], HALF_LENGTH) is None


def test_standing_held_for_replan_after_the_ego_is_stuck_once(ml_acc) -> None:
    network, path = ml_acc
    gate = LaneChangeGate(path, network, CONFIG)
    moving, standing = ego_at(network, 30.0, 2.0), ego_at(network, 30.0, 0.0)
    s0 = path.local_coordinates(standing[:2])[0]
    beside = car(network, "-1_1", 28.0, 0.0)  # a standing queue's car, level with the ego
    t = 0.0
    for _ in range(20):  # held while moving: not stuck, however long
        assert gate.hold(t, 0.05, 10, moving, s0, [beside], HALF_LENGTH) is not None
        assert gate.stuck_on(t) is None
        t += 0.5
    start = t
    while t < start + CONFIG.replan_after + 1.0:
        gate.hold(t, 0.05, 10, standing, s0, [beside], HALF_LENGTH)
        stuck = gate.stuck_on(t)
        if t - start < CONFIG.replan_after:
            assert stuck is None
        else:
            assert stuck is not None and stuck.id == "-1_0"
            break
        t += 0.5
    gate.hold(t + 0.5, 0.05, 10, standing, s0, [beside], HALF_LENGTH)
    assert gate.stuck_on(t + 0.5) is None  # asked once per hold


def test_a_lane_that_does_not_lead_on_keeps_the_change(ml_acc) -> None:
    # ml_acc's -1_0 leads only to 2_0, off the route (-1, -3): the change must be made.
    network, _ = ml_acc
    start, heading, goal = EGO["ml_acc"]
    route = network.route(start, goal, start_heading=heading)
    lane = network.lane("-1_0")
    assert path_from_lane(LaneGraph.build(network), route, lane,
                          np.array(lane.position(30.0))) is None


@pytest.mark.skipif(TOWN03 is None, reason=TOWN03_MISSING)
def test_at_a_lane_end_that_leads_on_the_path_is_planned_from_the_ego() -> None:
    # Town03 seed-2000 route 13: both lanes of road 76 turn right onto road 36; the path took
    # the left one (-76_4) and the ego stood 170 s at the end of -76_3 beside a queue.
    from udmc_sumo.experiments.route_trials import load_town

    network = load_town(TOWN03)
    graph = LaneGraph.build(network)
    lane = network.lane("-76_3")
    route = network.route(lane.position(200.0), network.lane("33_5").position(20.0))
    assert route.edges[:2] == ("-76", "36")
    planned = ReferencePath.from_route(network, route, graph=graph)
    assert planned.lane_change_spans[0][0] < planned.junction_spans[0][0]
    at_end = np.array(lane.position(lane.length - 4.0))
    path = path_from_lane(graph, route, lane, at_end)
    assert path is not None
    entry = path.junction_spans[0][0]
    assert path.lane_at(0.0).id == "-76_3" and path.road_lane_at(entry - 0.5).id == "-76_3"
    assert all(a > entry for a, _ in path.lane_change_spans)
    assert np.linalg.norm(path.position(0.0) - at_end) < 0.1
    # 100 m before the end the change can still be made: no new path.
    assert path_from_lane(graph, route, lane, np.array(lane.position(lane.length - 100.0))) \
        is None


def test_while_held_the_line_toward_the_target_lane_is_a_wall(ml_acc) -> None:
    # Town03 seed-2000 route 24: held beside a car in the target lane, the ego was pushed
    # round a leader braking ahead (F_VE), over the broken line into that car.
    network, path = ml_acc
    gate = LaneChangeGate(path, network, CONFIG)
    ego = ego_at(network, 30.0, 5.0)
    s0 = path.local_coordinates(ego[:2])[0]
    hold = gate.hold(0.0, 0.05, 10, ego, s0, [car(network, "-1_1", 2.0, 15.0)], HALF_LENGTH)
    assert hold is not None and hold.toward == "left"  # -1_1 is left of -1_0
    s_steps = s0 + 0.25 * np.arange(1, 11) * 5.0
    ref = np.column_stack([path.position(s_steps), path.heading_at(s_steps), np.full(10, 5.0)])
    held, _ = held_reference(ref, hold, d_max=3.0)
    source = network.lane("-1_0")
    free_offset, free_kind = lines_around(network, source, held[:, :2], held[:, 2], slots=4)
    weight = np.r_[np.zeros(8), 0.5, 0.5]  # the last two rows already on their way back
    offset, kind = held_lines(network, hold, held, weight, ego[:2], 0.9, slots=4)
    left = [int(np.argmin(np.where(row > 0, row, np.inf))) for row in free_offset]
    assert all(free_kind[i, j] == 1 for i, j in enumerate(left))  # a broken line
    assert [int(kind[i, j]) for i, j in enumerate(left)] == [2] * 8 + [1, 1]
    assert offset == pytest.approx(free_offset)  # the ego is inside its lane
    right = [int(np.argmax(np.where(row < 0, row, -np.inf))) for row in free_offset]
    assert [int(kind[i, j]) for i, j in enumerate(right)] == \
        [int(free_kind[i, j]) for i, j in enumerate(right)]  # the other side as it was
    # The body over the line already: the wall stands beyond it as far as the lane's line
    # stands from a centred ego (1.75 - 0.9 m), no push back across (Town04 seed-4500 route
    # 25: 0.3 m from the body it threw the ego across its lane into a car in the next one).
    over = np.array([*source.position(30.0, 1.2), ego[2], 5.0, 0.0, 0.0])
    offset, kind = held_lines(network, hold, held, weight, over[:2], 0.9, slots=4)
    assert offset[0, left[0]] == pytest.approx(1.2 + 0.5 * source.width, abs=0.02)
    assert kind[0, left[0]] == 2


def test_once_across_the_ego_finishes_the_change(ml_acc) -> None:
    network, path = ml_acc
    gate = LaneChangeGate(path, network, CONFIG)
    lane = network.lane("-1_1")
    ego = np.array([*lane.position(30.0, 0.8), float(lane.heading_at(30.0)), 5.0, 0.0, 0.0])
    s0 = path.local_coordinates(ego[:2])[0]
    assert gate.hold(0.0, 0.05, 10, ego, s0, [car(network, "-1_1", 2.0, 15.0)],
                     HALF_LENGTH) is None


@pytest.mark.slow
@pytest.mark.skipif(carla_town_missing("Town10HD") is not None,
                    reason=str(carla_town_missing("Town10HD")))
def test_the_ego_lets_a_fast_follower_by_before_it_changes_lanes() -> None:
    result = run_episode(load_scenario(DATA / "town10hd_merge_before_fast_follower.toml"),
                         make_driver("udmc"))
    s = result.summary
    assert s["collisions"] == 0, s["events"]
    assert s["end_reason"] == "goal"


@pytest.mark.skipif(carla_town_missing("Town10HD") is not None,
                    reason=str(carla_town_missing("Town10HD")))
def test_a_lane_change_spans_a_lane_section_link_and_its_gap_is_beside_the_ego() -> None:
    """Town10HD seed-2500 route 20: road 19 is 9 m from junction 189 to the 4 m link onto
    road 18. Squeezed into road 19, the change into lane 4 shifted 3.5 m in 8 m; the ego
    stopped mid-change at 38 deg, its front wheel on the opposing line, and stood there 140 s.
    The change now runs on across the link into road 18 (at least 15 m), and the gate checks
    the lane beside the ego (19_4), not the one the change ends on."""
    from udmc_sumo.experiments.route_trials import load_town

    network = load_town(carla_town("Town10HD"))
    lane = network.lane("19_3")
    route = network.route(lane.position(1.0), network.lane("18_4").position(8.0))
    path = ReferencePath.from_route(network, route, graph=LaneGraph.build(network))
    (a, b), = path.lane_change_spans
    assert b - a >= 15.0
    assert path.lane_at(a).id == "19_3" and path.lane_at(b).id == "18_4"
    gate = LaneChangeGate(path, network, LaneChangeGapConfig())
    (_, _, source, target), = gate._spans
    assert (source.id, target.id) == ("19_3", "19_4")


def test_past_the_held_lane_end_the_path_is_planned_again_from_its_link(ml_acc) -> None:
    """Town10HD seed-1500 route 9: held on -2_3, the ego could not stop before junction 532,
    stood 155 s inside it, then followed its path across to the other link, into a car. Held
    standing past the lane's end, the new path starts on the link the ego entered, not on the
    path's own link beside it."""
    network, path = ml_acc
    gate = LaneChangeGate(path, network, CONFIG)
    source = network.lane("-1_0")
    held_at = ego_at(network, 30.0, 2.0)
    assert not gate.past_end(source, held_at, HALF_LENGTH)
    link = network.lane(next(c.via_lane for c in network.connections_from("-1_0")
                             if c.via_lane))
    inside = np.array([*link.position(1.0), float(link.heading_at(1.0)), 0.0, 0.0, 0.0])
    assert gate.past_end(source, inside, HALF_LENGTH)
    start, heading, goal = EGO["ml_acc"]
    route = network.route(start, goal, start_heading=heading)
    new = path_from_here(LaneGraph.build(network), route, source, inside)
    assert new is not None and new.lane_at(0.0).id == link.id
    assert np.linalg.norm(new.position(0.0) - inside[:2]) < 0.1


@pytest.mark.skipif(carla_town_missing("Town10HD") is not None,
                    reason=str(carla_town_missing("Town10HD")))
def test_a_car_on_the_second_junction_lane_of_the_target_counts() -> None:
    """Town10HD seed-1500 route 9: let across to its path's link at junction 532, the ego hit
    a car creeping on the link's second junction lane (:532_16_*), which the gap check did not
    look at. A car standing just onto it is a leader 8 m ahead of the held ego."""
    from udmc_sumo.experiments.route_trials import load_town

    network = load_town(carla_town("Town10HD"))
    target = network.lane("-2_4")
    ego = np.array([*network.lane("-2_3").position(7.5), float(target.heading_at(7.5))])
    standing = car(network, ":532_16_0", 0.5, 0.0)
    assert not gap_is_safe(target, network, [standing], ego[:2], 3.0, HALF_LENGTH, CONFIG)
    assert gap_is_safe(target, network, [standing], ego[:2], 0.5, HALF_LENGTH, CONFIG)


def test_a_change_not_made_yet_keeps_the_ego_able_to_stop_before_its_lanes_end(ml_acc) -> None:
    """Town04 seed-4000 route 23: the change waited for a gap at the target speed; the gap
    closed 7 m before the end at 8 m/s, the ego braked at 6 m/s^2 into the junction and took
    the wrong link. While the change is pending, a stop line stands ``end_margin`` before the
    lane's end, and the ego's centre stops half its length before it."""
    network, path = ml_acc
    gate = LaneChangeGate(path, network, CONFIG)
    source = network.lane("-1_0")
    ego = ego_at(network, 20.0, 6.0)
    s0 = path.local_coordinates(ego[:2])[0]
    found = gate.lane_end_stop(ego, s0, HALF_LENGTH)
    line_xy = np.asarray(source.position(source.length - CONFIG.end_margin))
    assert found is not None
    line_s, stop_s = found.line_s, found.stop_s
    assert found.room  # the path's change (its first 40 m) ends well before the line
    assert found.reachable(s0, 6.0, 3.0)
    assert np.linalg.norm(path.position(line_s) - line_xy) < 3.6  # a lane across
    assert path.local_coordinates(line_xy)[0] == pytest.approx(line_s, abs=0.5)
    assert stop_s == pytest.approx(line_s - HALF_LENGTH)
    # Too fast to stop there at 3 m/s^2 any more (the hold takes over as before).
    assert not found.reachable(s0, math.sqrt(2.0 * 3.0 * (stop_s - s0)) + 0.5, 3.0)
    # Across in the target lane the change is made: nothing to stop for.
    target = network.lane("-1_1")
    across = np.array([*target.position(20.0), float(target.heading_at(20.0)), 6.0, 0.0, 0.0])
    assert gate.lane_end_stop(across, path.local_coordinates(across[:2])[0], HALF_LENGTH) \
        is None


@pytest.mark.slow
@pytest.mark.skipif(carla_town_missing("Town03") is not None,
                    reason=str(carla_town_missing("Town03")))
def test_held_for_the_whole_lane_the_ego_stops_before_the_junction() -> None:
    """Town03 benchmark route random_4500_14 (see the scenario file): with the reference's stop
    alone the held ego ran into junction 702 on its lane's own link, and left its route."""
    result = run_episode(load_scenario(DATA / "town03_held_to_the_lane_end.toml"),
                         make_driver("udmc"))
    s, steps = result.summary, result.steps
    assert s["collisions"] == 0, s["events"]
    assert set(steps["lane_id"]) == {"76_3"}  # it waits on its lane, before the junction
    assert steps["vx"].iloc[-1] < 0.5


def test_a_held_ego_keeps_its_lane_end_line_until_its_front_is_past(ml_acc) -> None:
    """Tested afresh each step, the line went 0.4 m past the ego's stop at 3 m/s and it rolled
    into the junction (Town03 seed-4500 route 14)."""
    network, path = ml_acc
    ego = ego_at(network, 20.0, 6.0)
    s0 = path.local_coordinates(ego[:2])[0]
    beside = car(network, "-1_1", 20.0, 0.0)
    end = LaneChangeGate(path, network, CONFIG).lane_end_stop(ego, s0, HALF_LENGTH)
    assert end is not None
    stop_s = end.held_line_s - HALF_LENGTH - 1.0
    assert not LaneChangeGate(path, network, CONFIG).keeps_line(end, s0, 6.0, HALF_LENGTH,
                                                                stop_s)  # not held: none
    gate = LaneChangeGate(path, network, CONFIG)
    assert gate.hold(0.0, 0.05, 10, ego, s0, [beside], HALF_LENGTH) is not None
    assert gate.holding
    assert not gate.keeps_line(end, s0, 60.0, HALF_LENGTH, stop_s)  # too fast to get it
    assert gate.keeps_line(end, s0, 6.0, HALF_LENGTH, stop_s)
    assert gate.keeps_line(end, stop_s + 0.5, 3.0, HALF_LENGTH, stop_s)  # past the stop
    assert not gate.keeps_line(end, end.held_line_s - HALF_LENGTH + 0.1, 1.0, HALF_LENGTH,
                               stop_s)  # its front past the line
