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
    far = (start[0] + 40.0, start[1] + 40.0)
    other = next(ln for ln in net.lanes.values()
                 if not ln.is_internal and ln.edge_id not in route.edges
                 and mon._centrelines.query(ln.position(0.5 * ln.length))[0] > 2 * ln.width)
    cases = ((start, route.edges[0]), (far, ":any_junction_lane"),
             (other.position(0.5 * other.length), other.edge_id), (far, None))
    for k, (xy, edge) in enumerate(cases):
        mon(_obs(0.05 * k, xy, route.length_m, edge))
    assert mon.on_route == [True, True, False, False]


def test_a_centre_on_a_route_lane_is_on_the_route_whatever_lane_sumo_names(sig_route) -> None:
    """On the seam of a lane and a junction SUMO may name no lane for the moved ego, or the
    opposite road's lane, for a step (Town03: '85_4', 3.9 m away, between junction 268 and
    the route's edge -85): the leaderboard finds the lane by position, and so does the
    monitor. Half a lane width beside the route's outermost lane is off it."""
    net, route = sig_route
    mon = RouteMonitor(net, route)
    lane = route.start_lane
    on = lane.position(route.start_s, 0.4 * lane.width)
    other = next(ln.edge_id for ln in net.lanes.values()
                 if not ln.is_internal and ln.edge_id not in route.edges)
    mon(_obs(0.0, on, route.length_m, None))
    mon(_obs(0.05, on, route.length_m, other))
    rightmost = next(ln for ln in net.edge_lanes(lane.edge_id) if ln.index == 0)
    mon(_obs(0.1, rightmost.position(route.start_s, -rightmost.width), route.length_m, None))
    assert mon.on_route == [True, True, False]


def test_off_every_lane_inside_a_junction_is_on_the_route(sig_route) -> None:
    # As leaderboard 1.0 has it, a junction's lanes are not judged: a swerve through the
    # junction's area off its lanes (Town03 seed-1500 route 6, 2.4 m off :604_7_0, SUMO
    # naming no lane) is not driving off the route. Off the area it is.
    net, route = sig_route
    mon = RouteMonitor(net, route)
    jid, poly = max(net.junction_areas.items(), key=lambda kv: np.ptp(kv[1], axis=0).prod())
    lo, hi = poly.min(axis=0), poly.max(axis=0)
    grid = np.stack(np.meshgrid(np.linspace(lo[0], hi[0], 40), np.linspace(lo[1], hi[1], 40)),
                    axis=-1).reshape(-1, 2)
    inside = [p for p in grid if net.junction_at(p) == jid]
    far = max(inside, key=lambda p: mon._centrelines.query(p)[0])
    assert mon._centrelines.query(far)[0] > 2.5  # off every route lane
    mon(_obs(0.0, tuple(far), route.length_m, None))
    outside = (hi[0] + 20.0, hi[1] + 20.0)
    assert net.junction_at(outside) is None
    mon(_obs(0.05, outside, route.length_m, None))
    assert mon.on_route == [True, False]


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


def test_progress_counts_on_the_route_lanes_and_never_beyond_the_distance_driven(
        sig_route) -> None:
    """Into the wrong link of its first junction, SUMO planned the ego's route anew and its
    distance to the goal fell by 297 m: a run that drove 2 m scored RC 69.5 (Town10HD
    seed-2500 route 13). Progress counts on the route's lanes only, and never runs ahead of
    the odometer."""
    net, route = sig_route
    mon = RouteMonitor(net, route)
    lane = route.start_lane
    start = lane.position(route.start_s)
    mon(_obs(0.0, start, route.length_m, route.edges[0]))
    other = next(ln for ln in net.lanes.values()
                 if ln.is_internal and ln.index == 0 and ln.id not in mon._lane_ids)
    mon(_obs(0.05, lane.position(route.start_s + 1.0), 20.0, other.edge_id))  # SUMO: 20 m to go
    assert mon.progress_m < 1.0
    # Back on the route's own lane, SUMO's distance still along a shorter route: capped.
    mon(_obs(0.1, lane.position(route.start_s + 2.0), 20.0, route.edges[0]))
    assert mon.progress_m == pytest.approx(1.1 * 2.0 + 10.0, abs=0.1)
    assert mon.end_reason is None


def test_infractions_of_a_run(sig_route) -> None:
    net, route = sig_route
    mon = RouteMonitor(net, route)
    start = np.asarray(route.start_lane.position(route.start_s))
    for k in range(40):  # 2 s on the route, then 1 s off every lane 15 m east, then back
        off = 20 <= k < 30
        edge = None if off else route.edges[0]
        xy = start + np.array([15.0 if off else 0.0, 0.5 * k])
        mon(_obs(0.05 * k, tuple(xy), route.length_m - 0.5 * k, edge))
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
    assert len(off) == 1 and off[0].distance_m == pytest.approx(np.hypot(15.0, 0.5) + 9 * 0.5)
    red = next(i for i in infs if i.kind is InfractionKind.RED_LIGHT)
    assert (red.x, red.y) == pytest.approx(tuple(start + np.array([0.0, 0.5 * 30])))
    assert [i.t for i in infs] == sorted(i.t for i in infs)
