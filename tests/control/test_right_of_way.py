"""Right of way at junctions: which links the ego yields to, and when a foe makes it wait."""

from __future__ import annotations

import math

import numpy as np
import pytest

from udmc_sumo.control.rules.right_of_way import (
    RightOfWayConfig,
    crossing_time,
    must_yield,
    yield_points,
)
from udmc_sumo.experiments.episode import load_network, plan_route
from udmc_sumo.maps.reference_path import ReferencePath
from udmc_sumo.observation import Agent, AgentKind, LightState, TrafficLight
from udmc_sumo.scenario import load_scenario
from udmc_sumo.sim.convert import link_states_from_sumo


@pytest.fixture(scope="module")
def sig_inter():
    sc = load_scenario("sig_inter")
    net = load_network(sc)
    sc = sc.in_map_frame(net.net_offset)
    path = ReferencePath.from_route(net, plan_route(sc, net))
    return net, path, yield_points(path, net)


def car(ident: str, lane_id: str, xy: tuple[float, float], yaw: float, speed: float,
        accel: float = 0.0) -> Agent:
    v = speed * np.array([math.cos(yaw), math.sin(yaw)])
    row = np.array([xy[0], xy[1], yaw, v[0], v[1]])
    return Agent(id=ident, kind=AgentKind.VEHICLE, pose=np.array([*xy, yaw]), velocity=v,
                 speed=speed, accel=accel, length=5.0, width=1.8,
                 history=np.tile(row, (15, 1)), lane_id=lane_id)


def before_the_junction(net, lane_id: str, d: float) -> tuple[tuple[float, float], float]:
    """Position ``d`` metres before the end of ``lane_id``, and the lane's heading there."""
    lane = net.lanes[lane_id]
    yaw = float(lane.heading_at(lane.length))
    end = np.asarray(lane.position(lane.length, 0.0))
    return tuple(end - d * np.array([math.cos(yaw), math.sin(yaw)])), yaw


def light(signals: str) -> TrafficLight:
    """Traffic light 100 as the Observer reports it when SUMO's state string is ``signals``."""
    return TrafficLight(tls_id="100", link_index=8, state=LightState.GREEN, distance=10.0,
                        stop_line=np.zeros(3), link_states=link_states_from_sumo(signals))


def test_permissive_left_turn_yields_to_oncoming_straight_traffic(sig_inter) -> None:
    _net, path, points = sig_inter
    assert len(points) == 1
    p = points[0]
    assert p.node_id == "100"
    # The oncoming straight lane, and the lanes leading into it, are foes with priority.
    assert "-2#1_0" in p.foe_lanes and p.foe_lanes["-2#1_0"].offset == 0.0
    assert p.foe_lanes["-2#1_0"].strict
    upstream = [lid for lid, f in p.foe_lanes.items() if f.offset > 0]
    assert upstream and all(p.foe_lanes[lid].offset <= 120.0 for lid in upstream)
    # Nothing on the ego's own way is a foe.
    assert not {w.lane.id for w in path.waypoints} & set(p.foe_lanes)
    assert p.v_cross < 8.0  # a left turn is taken slower than straight on


def test_when_an_oncoming_car_makes_the_ego_wait(sig_inter) -> None:
    net, _path, points = sig_inter
    entry = points[0].entry_s
    yaw = before_the_junction(net, "-2#1_0", 0.0)[1]

    def at(d: float) -> tuple[float, float]:
        return before_the_junction(net, "-2#1_0", d)[0]

    green = light("G" * 16)
    s0, half = entry - 10.0, 2.4  # the ego's front 7.6 m before the junction, at 3 m/s

    def waits(vehicles, lights=(green,), s=s0, v=3.0):
        return must_yield(points, vehicles, lights, net, s, v, half, 6.9) is not None

    assert waits([car("near", "-2#1_0", at(30.0), yaw, 11.0)])
    # The ego needs about 7 s to clear the junction from here, plus the 2 s gap.
    assert not waits([car("far", "-2#1_0", at(150.0), yaw, 11.0)])
    assert not waits([])
    # Red for the oncoming lane: it stops at its line, the ego goes.
    red = light("r" * 16)
    assert not waits([car("near", "-2#1_0", at(30.0), yaw, 11.0)], lights=(red,))
    # Braking to a stop before the junction: not coming.
    assert not waits([car("stopping", "-2#1_0", at(30.0), yaw, 8.0, accel=-3.0)])
    # Standing at the line on green: it is about to go, the ego waits.
    assert waits([car("queued", "-2#1_0", at(3.0), yaw, 0.0)])
    # Far before the junction the ego does not decide yet; too fast to stop, it is committed.
    assert not waits([car("near", "-2#1_0", at(30.0), yaw, 11.0)], s=entry - 80.0)
    assert not waits([car("near", "-2#1_0", at(30.0), yaw, 11.0)], v=9.0)


def test_the_ego_does_not_wait_for_ever_or_where_it_cannot_stop(sig_inter) -> None:
    net, _path, points = sig_inter
    entry = points[0].entry_s
    xy, yaw = before_the_junction(net, "-2#1_0", 3.0)
    queued = car("queued", "-2#1_0", xy, yaw, 0.0)
    green, half = light("G" * 16), 2.4

    def waits(s0, v0, standing=0.0, margin=0.0):
        return must_yield(points, [queued], [green], net, s0, v0, half, 6.9,
                          stop_margin=margin, standing_for=lambda i: standing) is not None

    # A queued foe on green is about to start, until it has stood for the patience (4 s).
    assert waits(entry - 10.0, 0.0, standing=1.0)
    assert not waits(entry - 10.0, 0.0, standing=5.0)
    # 4.4 m/s with the front 4.2 m before the entry: stopping at the entry takes 2.3 m/s^2,
    # stopping 2 m before it (the stop margin) 4.4 m/s^2, more than max_decel: it goes on.
    assert waits(entry - 6.6, 4.4)
    assert not waits(entry - 6.6, 4.4, margin=2.0)


def test_a_wait_is_not_let_go_because_the_ego_rolled_on_towards_it(sig_inter) -> None:
    """Town01 seed-3500 route 7: waiting for an oncoming car, the ego rolled on under the soft
    TL field to 5.2 m/s 3 m before the entry; max_decel's commitment test let the wait go, and
    it turned in front of the car."""
    net, _path, points = sig_inter
    entry = points[0].entry_s
    xy, yaw = before_the_junction(net, "-2#1_0", 30.0)
    oncoming, green, half = car("near", "-2#1_0", xy, yaw, 11.0), light("G" * 16), 2.4
    s0, v0 = entry - half - 3.0, 5.2  # 5.2^2 / (2 * 3 m): 4.5 m/s^2, over max_decel

    def waits(holding):
        return must_yield(points, [oncoming], [green], net, s0, v0, half, 6.9,
                          holding=holding) is not None

    assert not waits(None)  # not waiting yet: committed, as before
    assert waits(entry)  # already waiting there: it can still stop (hold_decel 7 m/s^2)
    assert not waits(entry - 50.0)  # a wait at another entry does not count
    # Too fast even for hold_decel (8 m/s needs 10.7 m/s^2): it goes on.
    assert must_yield(points, [oncoming], [green], net, s0, 8.0, half, 6.9,
                      holding=entry) is None


def test_crossing_time() -> None:
    assert crossing_time(0.0, 5.0, 10.0, 2.0) == 0.0
    assert crossing_time(20.0, 10.0, 10.0, 2.0) == pytest.approx(2.0)
    # From a standstill: 1/2 a t^2 = d until v_max.
    assert crossing_time(4.0, 0.0, 10.0, 2.0) == pytest.approx(2.0)
    # 25 m reached at 5 m/s after 2.5 s (6.25 m), then 18.75 m at 5 m/s.
    assert crossing_time(25.0, 0.0, 5.0, 2.0) == pytest.approx(2.5 + 3.75)


def test_config_is_checked() -> None:
    with pytest.raises(ValueError, match="gap_s"):
        RightOfWayConfig(gap_s=0.0)
