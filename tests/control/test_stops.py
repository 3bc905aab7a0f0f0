"""Where the ego stops (``control.stops``): the TL field's parameters for a light ahead."""

from __future__ import annotations

import math

import numpy as np
import pytest
from udmc_testing import DATA, EGO, carla_town_missing

from udmc_sumo.control.stops import light_to_stop_for, light_walls, queue_light_line
from udmc_sumo.drivers import make_driver
from udmc_sumo.experiments.episode import load_network, run_episode
from udmc_sumo.maps.reference_path import ReferencePath
from udmc_sumo.observation import LightState, TrafficLight
from udmc_sumo.scenario import load_scenario

HALF_WIDTH = 1.75


@pytest.fixture(scope="module")
def sig_inter() -> tuple[ReferencePath, np.ndarray]:
    """sig_inter's path (north on the south arm, left through the crossing, west) and the stop
    line of its light, as the Observation gives it."""
    network = load_network(load_scenario("sig_inter"))
    start, heading, goal = EGO["sig_inter"]
    path = ReferencePath.from_route(network, network.route(start, goal, start_heading=heading))
    entry, _, _ = path.junction_spans[0]
    approach = path.lane_at(entry - 1.0).id
    sl = next(sl for sl in network.stop_lines if sl.lane_id == approach)
    return path, np.array([sl.xy[0], sl.xy[1], sl.heading])


def line_at(path: ReferencePath, s: float) -> np.ndarray:
    x, y = path.position(s)
    return np.array([x, y, float(path.heading_at(s))])


def red(line: np.ndarray, distance: float) -> TrafficLight:
    return TrafficLight(tls_id="t", link_index=0, state=LightState.RED, distance=distance,
                        stop_line=line)


def test_walls_span_the_lane_on_a_straight_way_to_the_line(sig_inter) -> None:
    path, line = sig_inter
    line_s, _ = path.local_coordinates(line[:2])
    left, right = light_walls(path, line_s - 40.0, line_s, line, HALF_WIDTH)
    assert left == pytest.approx(HALF_WIDTH, abs=0.1)
    assert right == pytest.approx(-HALF_WIDTH, abs=0.1)
    stop = light_to_stop_for([red(line, 37.0)], path, line_s - 40.0, 5.0, HALF_WIDTH, 3.0)
    assert stop is not None and stop.tl[4:].tolist() == [left, right]
    assert abs(stop.line_s - line_s) < 0.5


def test_the_queue_of_a_light_ends_at_its_line_whatever_its_colour(sig_inter) -> None:
    # Cars standing before a light that has just turned green are its queue starting up, not
    # cars to pass (Town10HD: the ego passed one a second after green and reached the junction
    # in the lane beside its turn); so the queue's end is the line at every colour but OFF.
    path, line = sig_inter
    line_s, _ = path.local_coordinates(line[:2])
    s0 = line_s - 40.0
    for state in (LightState.RED, LightState.YELLOW, LightState.GREEN):
        light = TrafficLight(tls_id="t", link_index=0, state=state, distance=37.0,
                             stop_line=line)
        assert queue_light_line([light], path, s0) == pytest.approx(line_s, abs=0.5)
    off = TrafficLight(tls_id="t", link_index=0, state=LightState.OFF, distance=37.0,
                       stop_line=line)
    assert queue_light_line([off], path, s0) is None
    behind = red(line, -3.0)  # passed already
    assert queue_light_line([behind], path, s0) is None
    assert light_to_stop_for([TrafficLight(tls_id="t", link_index=0, state=LightState.GREEN,
                                           distance=37.0, stop_line=line)],
                             path, s0, 5.0, HALF_WIDTH, 3.0) is None


def test_a_yellow_stop_once_begun_is_kept_while_a_firmer_brake_still_makes_it(sig_inter) -> None:
    """Town01 seed-5000 route 10: braking for yellow along the 3 m/s^2 curve the ego lagged,
    the test at 3 m/s^2 let the stop go 3.9 m before the line at 5.1 m/s, and it crossed on
    red 0.5 s later."""
    path, line = sig_inter
    line_s, _ = path.local_coordinates(line[:2])
    yellow = TrafficLight(tls_id="t", link_index=0, state=LightState.YELLOW, distance=3.86,
                          stop_line=line)
    s0, v0 = line_s - 3.86 - 2.3, 5.11  # 2 v0^2 / d = 3.4 m/s^2
    far = TrafficLight(tls_id="t", link_index=0, state=LightState.YELLOW, distance=24.0,
                       stop_line=line)
    begun = light_to_stop_for([far], path, line_s - 26.3, 8.3, HALF_WIDTH, 3.0)
    assert begun is not None and begun.yellow and begun.tls_id == "t"
    # Not stopping for it yet: too close for 3 m/s^2, yellow lets the ego pass.
    assert light_to_stop_for([yellow], path, s0, v0, HALF_WIDTH, 3.0) is None
    # Stopping for it already: kept, since 5 m/s^2 still makes the line.
    kept = light_to_stop_for([yellow], path, s0, v0, HALF_WIDTH, 3.0, committed="t",
                             commit_decel=5.0)
    assert kept is not None and kept.yellow
    # Another light's stop commits nothing here; and past what 5 m/s^2 makes, it goes.
    assert light_to_stop_for([yellow], path, s0, v0, HALF_WIDTH, 3.0, committed="u",
                             commit_decel=5.0) is None
    assert light_to_stop_for([yellow], path, s0, 8.0, HALF_WIDTH, 3.0, committed="t",
                             commit_decel=5.0) is None


def test_walls_enclose_an_ego_on_the_next_lane(sig_inter) -> None:
    # Passing a car, the ego is a lane to the right of its path when the light turns red: the
    # walls must hold it inside, not in F_TL's tangent-continued region that pushes it on.
    path, line = sig_inter
    line_s, _ = path.local_coordinates(line[:2])
    s0 = line_s - 40.0
    h = float(path.heading_at(s0))
    beside = path.position(s0) + 3.5 * np.array([math.sin(h), -math.cos(h)])
    left, right = light_walls(path, s0, line_s, line, HALF_WIDTH, beside)
    assert left == pytest.approx(HALF_WIDTH, abs=0.1)
    assert right == pytest.approx(-3.5 - HALF_WIDTH, abs=0.15)
    stop = light_to_stop_for([red(line, 37.0)], path, s0, 5.0, HALF_WIDTH, 3.0, beside)
    assert stop is not None and stop.tl[5] == right


def test_walls_enclose_the_turn_before_the_line_and_close_in_after_it(sig_inter) -> None:
    # A light 15 m past the left turn: from inside the turn the ego's way to it comes from
    # metres to the line's left, and its walls must leave that way a lane wide; they close in
    # steadily as the ego comes out of the turn, and span the lane once the way is straight.
    path, _ = sig_inter
    entry, exit_s, _ = path.junction_spans[0]
    line_s = exit_s + 15.0
    line = line_at(path, line_s)
    assert abs(math.remainder(float(path.heading_at(entry)) - line[2], math.tau)) > 1.0
    s0 = np.linspace(entry, exit_s + 2.0, 12)
    walls = np.array([light_walls(path, s, line_s, line, HALF_WIDTH) for s in s0])
    assert walls[0, 1] == pytest.approx(-HALF_WIDTH, abs=0.1)
    assert walls[0, 0] > 5.0 + HALF_WIDTH  # the turn comes from the left of the west arm
    assert np.all(np.diff(walls[:, 0]) <= 1e-9)  # closing in, never jumping out
    assert walls[-1, 0] == pytest.approx(HALF_WIDTH, abs=0.1)
    stop = light_to_stop_for([red(line, line_s - entry)], path, entry, 5.0, HALF_WIDTH, 3.0)
    assert stop is not None and stop.tl[4] == walls[0, 0]


@pytest.mark.slow
@pytest.mark.skipif(carla_town_missing("Town10HD") is not None,
                    reason=str(carla_town_missing("Town10HD")))
def test_a_red_light_after_a_turn_does_not_push_the_ego_into_its_leader() -> None:
    result = run_episode(load_scenario(DATA / "town10hd_light_after_turn.toml"),
                         make_driver("udmc"))
    s, steps = result.summary, result.steps
    assert (s["collisions"], s["rule_violations"]) == (0, 0), s["events"]
    assert steps["lane_id"].iloc[-1] == "-9_3"  # through the turn, waiting at the red line
    assert steps["pf_F_TL"].max() < 1e6  # never deep in the walls' tangent region
