"""The benchmark's route monitor: end conditions fed from Observations, on-route lanes and the
leaderboard infractions of a run (synthetic events, no SUMO)."""

from __future__ import annotations

import numpy as np
import pytest
from udmc_testing import EGO

from udmc_sumo.experiments.route_monitor import RouteMonitor, route_infractions
from udmc_sumo.metrics.leaderboard import EndConditions, EndReason, InfractionKind
from udmc_sumo.observation import LaneContext, Observation


def _obs(t: float, xy: tuple[float, float], to_goal: float, edge: str | None) -> Observation:
    lane = None if edge is None else LaneContext(
        lane_id=f"{edge}_0", edge_id=edge, lane_index=0, s=0.0, offset=0.0,
        left_crossable=False, right_crossable=False, left_lane_id=None, right_lane_id=None,
        in_junction=edge.startswith(":"))
    return Observation(step=round(t / 0.05), time=t,
                       ego=np.array([xy[0], xy[1], 0.0, 5.0, 0.0, 0.0]), lane=lane,
                       distance_to_goal=to_goal)


@pytest.fixture(scope="module")
def sig_route(nets):
    net = nets["sig_inter"]
    start, heading, goal = EGO["sig_inter"]
    return net, net.route(start, goal, start_heading=heading)


def test_junction_lanes_are_on_the_route_and_other_roads_are_not(sig_route) -> None:
    net, route = sig_route
    mon = RouteMonitor(net, route)
    start = route.start_lane.position(route.start_s)
    other = next(ln.edge_id for ln in net.lanes.values()
                 if not ln.is_internal and ln.edge_id not in route.edges)
    for k, edge in enumerate((route.edges[0], ":any_junction_lane", other, None)):
        mon(_obs(0.05 * k, start, route.length_m, edge))
    assert mon.on_route == [True, True, False, False]


def test_monitor_ends_on_deviation_and_records_where_the_ego_drove(sig_route) -> None:
    net, route = sig_route
    mon = RouteMonitor(net, route, EndConditions(max_deviation_m=10.0))
    start = route.start_lane.position(route.start_s)
    assert mon(_obs(0.0, start, route.length_m, route.edges[0])) is None
    far = (start[0] + 40.0, start[1])
    assert mon(_obs(0.05, far, route.length_m, None)) == "route_deviation"
    assert mon.end_reason is EndReason.ROUTE_DEVIATION
    assert mon.on_route == [True, False]
    assert mon.deviation_m[0] < 0.5 and mon.deviation_m[1] > 30.0


def test_monitor_reaches_the_goal_at_the_route_end(sig_route) -> None:
    net, route = sig_route
    mon = RouteMonitor(net, route)
    goal = route.goal_lane.position(route.goal_s)
    assert mon(_obs(30.0, goal, 0.5, route.edges[-1])) == "goal"
    assert mon.progress_m == pytest.approx(route.length_m - 0.5)


def test_infractions_of_a_run(sig_route) -> None:
    net, route = sig_route
    mon = RouteMonitor(net, route)
    start = np.asarray(route.start_lane.position(route.start_s))
    for k in range(40):  # 2 s on the route, then 1 s off every lane, then back
        edge = None if 20 <= k < 30 else route.edges[0]
        mon(_obs(0.05 * k, tuple(start + np.array([0.0, 0.5 * k])), route.length_m - 0.5 * k, edge))
    events = [
        {"kind": "collision", "t": 0.5, "other": "car_1", "other_kind": "vehicle"},
        {"kind": "collision", "t": 3.0, "other": "car_1", "other_kind": "vehicle"},  # same: merged
        {"kind": "collision", "t": 1.0, "other": "ped_0", "other_kind": "person"},
        {"kind": "red_light", "t": 1.5, "other": "tls_0"},
        {"kind": "off_road", "t": 1.0},
        {"kind": "marking", "t": 1.2},  # a traffic rule, not a leaderboard infraction
    ]
    infs = route_infractions(mon, events)
    kinds = [i.kind for i in infs]
    assert kinds.count(InfractionKind.COLLISION_VEHICLE) == 1
    assert kinds.count(InfractionKind.COLLISION_PEDESTRIAN) == 1
    assert kinds.count(InfractionKind.RED_LIGHT) == 1
    assert kinds.count(InfractionKind.COLLISION_LAYOUT) == 1
    off = [i for i in infs if i.kind is InfractionKind.OFF_ROUTE]
    assert len(off) == 1 and off[0].distance_m == pytest.approx(10 * 0.5)
    red = next(i for i in infs if i.kind is InfractionKind.RED_LIGHT)
    assert (red.x, red.y) == pytest.approx(tuple(start + np.array([0.0, 0.5 * 30])))
    assert [i.t for i in infs] == sorted(i.t for i in infs)
