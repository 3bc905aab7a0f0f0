"""Lane lines of the horizon with their virtual fields, on the built-in networks."""

from __future__ import annotations

import math

import numpy as np
import pytest

from udmc_sumo.angles import wrap_angle
from udmc_sumo.maps.lane_graph import Waypoint
from udmc_sumo.maps.lane_lines import LaneLineConfig, lane_lines
from udmc_sumo.maps.network import RoadNetwork
from udmc_sumo.maps.reference_path import ReferencePath


def test_lane_lines_ml_acc_right_lane(nets: dict[str, RoadNetwork]) -> None:
    net = nets["ml_acc"]
    path = ReferencePath.from_route(net, ((30.0, -5.25), (380.0, -5.25)), 0.0)
    lines = lane_lines(path, net, [10.0, 100.0, 300.0], slots=4)
    # Eastbound lanes at y = -5.25 (ours) and -1.75: opposing boundary y = 0, broken y = -3.5,
    # road edge y = -7.
    assert lines.offset == pytest.approx(np.tile([5.25, 1.75, -1.75, 0.0], (3, 1)), abs=1e-6)
    assert lines.kind.tolist() == [[2, 1, 2, 0]] * 3
    assert lines.lane_width == pytest.approx([3.5] * 3)
    assert lines.own_left == pytest.approx([1.75] * 3) and lines.own_right == pytest.approx(
        [-1.75] * 3)
    assert not lines.virtual.any() and not lines.turn.any()
    # Fewer slots keep the lines nearest the path.
    assert lane_lines(path, net, [100.0], slots=2).offset[0] == pytest.approx([1.75, -1.75])


def test_lane_lines_follow_the_path_offset_from_the_lane(nets: dict[str, RoadNetwork]) -> None:
    net = nets["ml_acc"]
    lane = net.lane("-1_0")
    wps = [Waypoint(lane, s, *lane.position(s, 0.3), 0.0) for s in np.arange(50.0, 151.0, 2.0)]
    path = ReferencePath(wps)
    lines = lane_lines(path, net, [20.0, 50.0])
    assert lines.offset[:, :3] == pytest.approx(np.tile([4.95, 1.45, -2.05], (2, 1)), abs=1e-6)
    assert lines.own_left == pytest.approx([1.45, 1.45]) and lines.own_right == pytest.approx(
        [-2.05, -2.05])


def test_lane_lines_follow_the_curved_ring(paths: dict[str, ReferencePath],
                                           nets: dict[str, RoadNetwork]) -> None:
    path, net = paths["roundabout"], nets["roundabout"]
    ring = [float(s) for s in path.sample_s[::4] if path.lane_at(float(s)).id in ("-8_0", "-5_0")]
    lines = lane_lines(path, net, ring)
    assert len(ring) > 10
    for i, s in enumerate(ring):
        lane = path.lane_at(s)
        _, r = lane.local_coordinates(path.position(s))
        # Outer ring lane: left the inner lane (broken) and its edge, right the ring's edge.
        assert lines.offset[i, :3] == pytest.approx(np.array([5.25, 1.75, -1.75]) - r, abs=0.02)
        # SUMO calls going on round the ring straight (no lock on -8_0, though the heading turns
        # by 60 deg across junction 10) and leaving it at junction 20 a right turn (-5_0 locked).
        assert lines.turn[i] == (0 if lane.id == "-8_0" else -1)
        assert lines.kind[i].tolist() == [2, 1 if lane.id == "-8_0" else 2, 2, 0]
    assert {path.lane_at(s).id for s in ring} == {"-8_0", "-5_0"}


def test_lane_lines_sig_inter_solid_section_and_turn_lock(paths: dict[str, ReferencePath],
                                                          nets: dict[str, RoadNetwork]) -> None:
    path, net = paths["sig_inter"], nets["sig_inter"]
    entry = path.junction_spans[0][0]  # the stop line
    before, last30 = [entry - 55.0, entry - 40.0], [entry - 25.0, entry - 10.0, entry - 2.0]
    # The left-turn lane's right line: broken for 90 m, solid over the last 30 m.
    plain = lane_lines(path, net, before + last30,
                       config=LaneLineConfig(turn_lookahead=0.0, pass_room=0.0))
    assert plain.kind[:, 1].tolist() == [1, 1, 2, 2, 2]
    assert plain.offset[:, 1] == pytest.approx([-1.75] * 5, abs=0.05)
    lines = lane_lines(path, net, before + last30)
    # 26 and 11 m before the solid section: no room to pass (pass_room, 30 m).
    assert lines.kind[:, 1].tolist() == [2, 2, 2, 2, 2]
    assert lines.turn.tolist() == [0, 0, 1, 1, 1]


def test_lane_lines_turn_vpf_locks_the_turning_lane(paths: dict[str, ReferencePath],
                                                    nets: dict[str, RoadNetwork]) -> None:
    path, net = paths["ml_acc"], nets["ml_acc"]
    entry = path.junction_spans[0][0]
    s = [entry - 65.0, entry - 45.0, entry - 31.0, entry - 25.0, entry - 3.0]
    lines = lane_lines(path, net, s)
    # In the left lane before the left turn: left the opposing boundary, right the broken line
    # to the right lane, locked (non-crossable) within the last 30 m, and no pass begun within
    # pass_room (30 m) before the lock: it would end beside the turning lane.
    assert lines.offset[:, :2] == pytest.approx(np.tile([1.75, -1.75], (5, 1)), abs=0.05)
    assert lines.kind[:, 1].tolist() == [1, 2, 2, 2, 2]
    assert lines.turn.tolist() == [0, 0, 0, 1, 1]
    no_room = lane_lines(path, net, s, config=LaneLineConfig(pass_room=0.0))
    assert no_room.kind[:, 1].tolist() == [1, 1, 1, 2, 2]
    s = s[1:]
    unlocked = lane_lines(path, net, s, config=LaneLineConfig(turn_lookahead=0.0, pass_room=0.0))
    assert unlocked.kind[:, 1].tolist() == [1, 1, 1, 1]
    # No lock while the lane change into the turning lane is still ahead ...
    change_start, change_end = path.lane_change_spans[-1]
    far = LaneLineConfig(turn_lookahead=entry - change_start + 5.0)
    assert lane_lines(path, net, [change_start + 1.0], config=far).turn.tolist() == [0]
    # ... but once the path is on the turning lane, also while it finishes the change.
    approach = path.road_lane_at(entry - 1.0)
    on = next(float(x) for x in np.linspace(change_start, change_end, 50)
              if path.road_lane_at(float(x)) is approach)
    assert on < change_end
    assert lane_lines(path, net, [on], config=far).turn.tolist() == [1]


def test_lane_lines_vpf_inside_junctions(paths: dict[str, ReferencePath],
                                         nets: dict[str, RoadNetwork]) -> None:
    for name in ("ml_acc", "sig_inter", "roundabout"):
        path, net = paths[name], nets[name]
        for entry, exit_s, _ in path.junction_spans:
            s = [entry + 0.3 * (exit_s - entry), entry + 0.6 * (exit_s - entry)]
            lines = lane_lines(path, net, s, config=LaneLineConfig(r_offset=0.25))
            w = path.lane_at(s[0]).width
            assert lines.virtual.all()
            assert lines.offset[:, :2] == pytest.approx(np.tile([w / 2 + 0.25, -w / 2 - 0.25],
                                                                (2, 1)))
            assert lines.kind.tolist() == [[2, 2, 0, 0]] * 2


def test_lane_lines_vpf_where_the_lane_runs_elsewhere(paths: dict[str, ReferencePath],
                                                      nets: dict[str, RoadNetwork]) -> None:
    # Mid lane change the path crosses its lane at a few degrees: real lines by default; a lane
    # more than max_tilt off the path's heading gets the VPF around the path instead.
    path, net = paths["ml_acc"], nets["ml_acc"]
    a, b = path.lane_change_spans[0]
    s = [0.5 * (a + b)]
    assert not lane_lines(path, net, s).virtual.any()
    steep = lane_lines(path, net, s, config=LaneLineConfig(max_tilt=math.radians(0.5)))
    w = path.road_lane_at(s[0]).width
    assert steep.virtual.all()
    assert steep.offset[0, :2] == pytest.approx([w / 2 + 0.25, -w / 2 - 0.25])
    assert steep.kind[0].tolist() == [2, 2, 0, 0]


def test_paths_leave_the_start_and_reach_the_goal_along_their_lanes(
        paths: dict[str, ReferencePath]) -> None:
    for name, path in paths.items():
        first, last = path.waypoints[0], path.waypoints[-1]
        assert abs(wrap_angle(path.heading_at(0.0) - first.heading)) < 1e-3, name
        assert abs(wrap_angle(path.heading_at(path.end_s) - last.heading)) < 1e-3, name


def test_short_links_are_not_junctions(paths: dict[str, ReferencePath],
                                       nets: dict[str, RoadNetwork]) -> None:
    # mix_t_u joins its roads 2-5-4 directly (0.4-0.5 m links); sig_inter's lane sections meet
    # in 0.1 m links. The road's lines carry on there.
    path, net = paths["mix_t_u"], nets["mix_t_u"]
    assert len(path.junction_spans) == 2  # the T-junction, twice
    link = next(float(s) for s in path.sample_s if path.lane_at(float(s)).id == "-5_1")
    lines = lane_lines(path, net, [link - 0.1, link + 0.1])
    assert not lines.virtual.any()
    assert lines.kind.tolist() == [[2, 2, 0, 0]] * 2
    assert np.abs(lines.offset[:, :2]).max() < 1.75 + 0.15
    assert len(paths["sig_inter"].junction_spans) == 1




def test_no_pass_toward_a_line_that_turns_solid_ahead(paths: dict[str, ReferencePath],
                                                      nets: dict[str, RoadNetwork]) -> None:
    # sig_inter: the ego's lane (-4#0_1) and the lane on its right share a broken line that
    # turns solid where the turning lanes begin (-4#1, 31 m along the path). Within pass_room
    # (30 m) of that, the line is not crossable: a pass there would end beyond the solid line.
    path, net = paths["sig_inter"], nets["sig_inter"]
    assert path.lane_at(30.0).id == "-4#0_1" and path.lane_at(32.0).id == "-4#1_1"
    lines = lane_lines(path, net, [0.0, 10.0, 25.0])
    assert lines.offset[:, 1] == pytest.approx([-1.75] * 3, abs=0.05)  # the right line
    assert lines.kind[:, 1].tolist() == [1, 2, 2]
    free = lane_lines(path, net, [10.0, 25.0], config=LaneLineConfig(pass_room=0.0))
    assert free.kind[:, 1].tolist() == [1, 1]


def test_the_paths_own_lane_change_keeps_its_line_crossable(
        nets: dict[str, RoadNetwork]) -> None:
    # A path changing lanes just before the line turns solid still may: pass_room does not
    # apply where the path itself crosses.
    net = nets["sig_inter"]
    path = ReferencePath.from_route(net, ((5.25, -80.0), (1.75, -20.0)), math.pi / 2)
    (a, b), = path.lane_change_spans
    assert b < 60.0  # before -4#1 begins, 31 m or less from its solid line
    lines = lane_lines(path, net, [max(a - 5.0, 0.0), a])
    assert (lines.kind == 1).any(axis=1).all()
