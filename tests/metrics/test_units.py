"""Metrics on constructed data, no simulator: footprints, TTC, comfort, timing, events, the
episode aggregator, and the rule checks on synthetic drives over the built-in networks."""

from __future__ import annotations

import dataclasses
import json
import math
import subprocess

import numpy as np
import pytest
from udmc_testing import carla_town, carla_town_missing

from udmc_sumo.driver import Command, SolverStats
from udmc_sumo.experiments.episode import load_network, plan_route
from udmc_sumo.facts import StepFacts, SumoContact
from udmc_sumo.maps.lane import Marking
from udmc_sumo.maps.network import RoadNetwork
from udmc_sumo.metrics.comfort import ComfortMonitor
from udmc_sumo.metrics.config import MetricsConfig
from udmc_sumo.metrics.episode_metrics import EpisodeMetrics
from udmc_sumo.metrics.events import EventTracker
from udmc_sumo.metrics.geometry import (
    distances,
    overlap,
    overlaps,
    rectangle,
    rectangles,
    wheel_points,
)
from udmc_sumo.metrics.timing import TimingMonitor
from udmc_sumo.metrics.ttc import time_to_collision
from udmc_sumo.observation import HISTORY_LEN, Agent, AgentKind, LightState, Observation
from udmc_sumo.scenario import load_scenario
from udmc_sumo.sim.convert import link_states_from_sumo
from udmc_sumo.sumo_install import sumo_binary
from udmc_sumo.vehicle import VehicleParams

DT = 0.05
CAR = VehicleParams()


def agent(ident: str, x: float, y: float, yaw: float = 0.0, speed: float = 0.0,
          accel: float = 0.0, length: float = 5.0, width: float = 1.8,
          kind: AgentKind = AgentKind.VEHICLE, lane_id: str = "") -> Agent:
    row = np.array([x, y, yaw, speed * math.cos(yaw), speed * math.sin(yaw)])
    return Agent(id=ident, kind=kind, pose=row[:3].copy(), velocity=row[3:].copy(), speed=speed,
                 accel=accel, length=length, width=width,
                 history=np.repeat(row[None], HISTORY_LEN, axis=0), lane_id=lane_id)


def obs_at(k: int, x: float, y: float, yaw: float = 0.0, v: float = 10.0,
           agents: tuple[Agent, ...] = ()) -> Observation:
    return Observation(step=k, time=k * DT, ego=np.array([x, y, yaw, v, 0.0, 0.0]),
                       agents=agents)


# -- geometry ---------------------------------------------------------------------------------
def test_rectangle_corners_and_wheels() -> None:
    c = rectangle(10.0, 5.0, math.pi / 2, 4.0, 2.0)  # pointing north
    assert np.allclose(c, [[9.0, 7.0], [9.0, 3.0], [11.0, 3.0], [11.0, 7.0]])
    assert np.allclose(rectangles(np.array([[10.0, 5.0, math.pi / 2]]), [4.0], [2.0])[0], c)
    w = wheel_points(0.0, 0.0, 0.0, 1.2, 1.6, 2.0)
    assert np.allclose(w, [[1.2, 1.0], [1.2, -1.0], [-1.6, 1.0], [-1.6, -1.0]])


def test_separating_axes_overlap() -> None:
    a = rectangle(0.0, 0.0, 0.0, 4.0, 2.0)
    assert overlap(a, rectangle(3.9, 0.0, 0.0, 4.0, 2.0))  # rear-end, 0.1 m deep
    assert not overlap(a, rectangle(4.1, 0.0, 0.0, 4.0, 2.0))  # 0.1 m gap
    assert not overlap(a, rectangle(4.0, 0.0, 0.0, 4.0, 2.0))  # touching is no contact
    # Rotated 45 deg next to the corner: the bounding boxes overlap, the rectangles do not,
    # which only the diagonal's own axes can tell.
    b = rectangle(3.2, 2.2, math.pi / 4, 2.0, 2.0)
    assert not overlap(a, b)
    assert overlap(a, rectangle(2.5, 1.5, math.pi / 4, 2.0, 2.0))
    many = overlaps(a, np.stack([rectangle(3.9, 0, 0, 4, 2), b, rectangle(0, 0, 1.0, 1, 1)]))
    assert many.tolist() == [True, False, True]
    assert overlaps(a, np.zeros((0, 4, 2))).shape == (0,)


def test_footprint_distance() -> None:
    a = rectangle(0.0, 0.0, 0.0, 4.0, 2.0)
    others = np.stack([rectangle(7.0, 0.0, 0.0, 4.0, 2.0),       # 3 m behind along x
                       rectangle(0.0, 4.0, 0.0, 4.0, 2.0),       # 2 m to the side
                       rectangle(5.0, 4.0, 0.0, 4.0, 2.0),       # corner to corner: (1, 2)
                       rectangle(1.0, 0.0, 0.3, 4.0, 2.0)])      # overlapping
    assert np.allclose(distances(a, others), [3.0, 2.0, math.sqrt(5.0), 0.0])


# -- TTC, comfort, timing, events -------------------------------------------------------------
def test_time_to_collision() -> None:
    assert time_to_collision(20.0, 15.0, 10.0) == pytest.approx(4.0)
    assert time_to_collision(20.0, 10.0, 12.0) == math.inf  # leader pulls away
    assert time_to_collision(20.0, 10.0, 10.0) == math.inf
    assert time_to_collision(-0.1, 10.0, 12.0) == 0.0  # bumpers already touch


def test_comfort_constant_jerk_and_circle() -> None:
    # a = j t with j = 2 m/s^3: every jerk sample is 2, the peak too.
    mon = ComfortMonitor(DT)
    for k in range(40):
        t = k * DT
        mon.step(np.array([0.0, 0.0, 0.0, 5.0 + t * t, 0.0, 0.0]))
    assert np.allclose(mon.jerk, 2.0)
    s = mon.summary()
    assert s["jerk_long_rms"] == pytest.approx(2.0) and s["jerk_long_peak"] == pytest.approx(2.0)
    # Steady circle: v = 10 m/s, omega = 0.2 rad/s -> a_y = 2 m/s^2, no jerk.
    mon = ComfortMonitor(DT)
    for _ in range(20):
        mon.step(np.array([0.0, 0.0, 0.0, 10.0, 0.0, 0.2]))
    s = mon.summary()
    assert s["accel_lat_rms"] == pytest.approx(2.0) and s["accel_lat_peak"] == pytest.approx(2.0)
    assert s["jerk_long_peak"] == pytest.approx(0.0)


def test_timing_and_solver_failures() -> None:
    mon = TimingMonitor()
    def stats(success: bool, status: str = "") -> SolverStats:
        return SolverStats(status=status, success=success, iterations=5, solve_ms=1.0,
                           prep_ms=0.5, fallback=not success)

    for ms, solver in [(10.0, stats(True)), (20.0, stats(False)), (30.0, None),
                       (40.0, stats(False, "Maximum_Iterations_Exceeded"))]:
        mon.step(Command(solver=solver), ms)
    s = mon.summary()
    assert s["solver_failures"] == 2 and s["solver_steps"] == 3
    assert s["step_ms_mean"] == pytest.approx(25.0)
    assert s["step_ms_std"] == pytest.approx(np.std([10, 20, 30, 40], ddof=1), abs=1e-4)
    assert s["step_ms_p50"] == pytest.approx(25.0) and s["step_ms_max"] == 40.0
    assert TimingMonitor().summary()["step_ms_mean"] is None


def test_event_tracker_merges_one_condition_into_one_event() -> None:
    tr = EventTracker("x", DT, merge_s=0.2)
    for k in [*range(0, 10), *range(13, 20), *range(30, 32)]:  # gaps of 3 and 10 steps
        tr.update(k * DT, k, {"car": {}})
    assert [(e.step, round(e.t_end / DT)) for e in tr.events] == [(0, 19), (30, 31)]
    tr = EventTracker("x", DT, merge_s=0.0)
    tr.update(0.0, 0, {"a": {}})
    tr.update(DT, 1, {"a": {}, "b": {}})  # consecutive steps: same event; a new key: new event
    tr.update(3 * DT, 3, {"a": {}})
    assert [(e.other, e.step) for e in tr.events] == [("a", 0), ("b", 1), ("a", 3)]


# -- the aggregator on synthetic steps ---------------------------------------------------------
@pytest.fixture(scope="module")
def ml_acc():
    scenario = load_scenario("ml_acc")
    network = load_network(scenario)
    return network, plan_route(scenario.in_map_frame(network.net_offset), network)


def _drive(network, route, path, facts_at=lambda k, o: StepFacts(),
           agents_at=lambda k: ()) -> EpisodeMetrics:
    """Feed (x, y, yaw, v) samples to a fresh EpisodeMetrics."""
    m = EpisodeMetrics(network, route, CAR, DT)
    for k, (x, y, yaw, v) in enumerate(path):
        o = obs_at(k, x, y, yaw, v, agents_at(k))
        m.record(o, Command(), facts_at(k, o), 1.0)
    return m


def _straight(x0: float, y_of_x, n: int, v: float = 10.0):
    """Samples along y = y_of_x(x) at speed v, yaw following the path."""
    xs = x0 + v * DT * np.arange(n)
    ys = np.array([y_of_x(x) for x in xs])
    yaw = np.arctan2(np.gradient(ys), np.gradient(xs))
    return list(zip(xs, ys, yaw, np.full(n, v), strict=True))


def _smooth_step(x, x0, x1, y0, y1):
    u = min(max((x - x0) / (x1 - x0), 0.0), 1.0)
    return y0 + (y1 - y0) * (3 * u * u - 2 * u ** 3)


def test_collision_with_a_stopped_car_is_one_event(ml_acc) -> None:
    # The ego drives through a stopped car at x = 60 (no physics here): contact for ~1 s.
    net, route = ml_acc
    parked = agent("parked", 60.0, -5.25)
    m = _drive(net, route, _straight(30.0, lambda x: -5.25, 80), agents_at=lambda k: (parked,))
    s = m.summary()
    assert s["collisions"] == 1
    ev = [e for e in s["events"] if e["kind"] == "collision"]
    assert ev[0]["other"] == "parked" and ev[0]["sources"] == ["geometry"]
    # first contact when the ego's front (x + 2.345) reaches the rear of the car (57.5)
    assert ev[0]["t"] == pytest.approx((55.155 - 30.0) / 10.0, abs=DT + 1e-9)
    assert ev[0]["t_end"] - ev[0]["t"] == pytest.approx((5.0 + CAR.length) / 10.0, abs=2 * DT)


def _sumo_reports(ks: range):
    def facts(k, o):
        return StepFacts(sumo_collisions=(SumoContact("parked", "t", "collision", "-1_0"),)) \
            if k in ks else StepFacts()
    return facts


def test_a_car_on_the_road_under_a_bridge_is_no_collision(ml_acc) -> None:
    # The same footprints in the map's plane, 11 m apart in height (Town04's roads 39 and 47).
    net, route = ml_acc
    below = dataclasses.replace(agent("below", 60.0, -5.25), z=-11.0)
    m = _drive(net, route, _straight(30.0, lambda x: -5.25, 80), agents_at=lambda k: (below,))
    s = m.summary()
    assert s["collisions"] == 0, s["events"]
    level = dataclasses.replace(below, z=-1.0)  # a slope, not another level
    m = _drive(net, route, _straight(30.0, lambda x: -5.25, 80), agents_at=lambda k: (level,))
    assert m.summary()["collisions"] == 1


def test_sumo_reports_merge_with_geometric_contacts(ml_acc) -> None:
    net, route = ml_acc
    parked = agent("parked", 60.0, -5.25)
    # The ego's front (x = 30 + 0.5 k + 2.345) is 0.155 m from the car's rear at k = 50.
    m = _drive(net, route, _straight(30.0, lambda x: -5.25, 80), facts_at=_sumo_reports(
        range(50, 61)), agents_at=lambda k: (parked,))
    # the loop's own record repeats what the facts had, and adds a late contact far away
    s = m.summary([{"t": 55 * DT, "other": "parked", "other_type": "t", "kind": "collision"},
                   {"t": 300 * DT, "other": "ghost", "other_type": "t", "kind": "side"}])
    col = [e for e in s["events"] if e["kind"] == "collision"]
    assert [(e["other"], e["sources"]) for e in col] == [("parked", ["geometry", "sumo"]),
                                                         ("ghost", ["sumo"])]
    assert col[0]["t"] == pytest.approx(50 * DT)  # SUMO's report, 0.155 m away, came first
    assert s["collisions"] == 2 and s["sumo_unconfirmed"] == 0


def test_sumo_reports_of_footprints_metres_apart_are_not_collisions(ml_acc) -> None:
    # SUMO outlines the moved ego along the lane it is mapped to: its reports where the two
    # footprints are apart are kept as events, and not counted.
    net, route = ml_acc
    parked = agent("parked", 60.0, -5.25)
    m = _drive(net, route, _straight(30.0, lambda x: -5.25, 80), facts_at=_sumo_reports(
        range(27, 41)), agents_at=lambda k: (parked,))
    s = m.summary([{"t": 41 * DT, "other": "parked", "other_type": "t", "kind": "collision"}])
    assert s["collisions"] == 1  # the geometric contact from k = 51 on
    col = [e for e in s["events"] if e["kind"] == "collision"]
    assert col[0]["sources"] == ["geometry"]
    ghost = [e for e in s["events"] if e["kind"] == "sumo_unconfirmed"]
    assert s["sumo_unconfirmed"] == 1 and len(ghost) == 1
    assert ghost[0]["t"] == pytest.approx(27 * DT) and ghost[0]["t_end"] == pytest.approx(41 * DT)
    assert ghost[0]["gap_m"] == pytest.approx(57.5 - (30 + 0.5 * 27 + 2.345), abs=0.01)


def test_broken_line_lane_change_is_clean(ml_acc) -> None:
    net, route = ml_acc
    m = _drive(net, route, _straight(20.0, lambda x: _smooth_step(x, 50, 90, -5.25, -1.75), 120))
    s = m.summary()
    assert s["rule_violations"] == 0, s["events"]


def test_leaving_over_the_road_edge(ml_acc) -> None:
    # Drift right over the solid road edge (y = -7), stay off the road, come back.
    net, route = ml_acc

    def y(x):
        return _smooth_step(x, 40, 70, -5.25, -9.0) if x < 100 else \
            _smooth_step(x, 100, 130, -9.0, -5.25)

    m = _drive(net, route, _straight(20.0, y, 140))
    s = m.summary()
    kinds = [(e["kind"], e.get("marking")) for e in s["events"]]
    assert kinds == [("marking", "road_edge"), ("off_road", None)], s["events"]
    assert s["rule_violations_by_kind"]["marking"] == 1
    assert s["rule_violations_by_kind"]["off_road"] == 1
    edge = s["events"][0]
    # the right wheels reach y = -7 first: centre at -7 + 0.925
    assert edge["side"] == "right" and set(edge["points"]) >= {"front_right", "rear_right"}


@pytest.mark.skipif(carla_town("Town04") is None, reason=str(carla_town_missing("Town04")))
def test_a_centre_on_the_sliver_between_two_lanes_is_on_the_road() -> None:
    # Town04 seed-2500 route 16: changing lanes on a curve of road 35, the centre was 1.2 mm
    # beyond the side of both lanes (their polylines do not share the side exactly), and that
    # one step counted as a collision with the layout. A metre off the road still counts.
    from udmc_sumo.experiments.route_trials import load_town

    net = load_town(carla_town("Town04"))
    seam = (263.693183, 386.475078)
    assert not any(m.inside for m in net.locate(seam, vclass=None, max_dist=4.0))
    lane = net.lane("35_3")
    s, _ = lane.local_coordinates(seam)
    route = net.route(lane.position(s - 30.0), lane.position(s + 30.0))
    outer = min((ln for ln in net.edge_lanes("35") if ln.is_vehicle_lane),
                key=lambda ln: ln.index)  # the rightmost: beyond it the road's edge
    off = outer.position(outer.local_coordinates(seam)[0], -(0.5 * outer.width + 1.0))
    assert net.junction_at(off) is None
    assert not any(m.lane.is_vehicle_lane for m in net.locate(off, vclass=None, max_dist=1.0))
    m = _drive(net, route, [(*seam, 2.95, 8.3), (*off, 2.95, 8.3)])
    offs = [e for e in m.summary()["events"] if e["kind"] == "off_road"]
    assert len(offs) == 1 and offs[0]["t"] == pytest.approx(DT), offs


def test_crossing_to_the_opposing_side(ml_acc) -> None:
    net, route = ml_acc
    m = _drive(net, route, _straight(20.0, lambda x: _smooth_step(x, 40, 80, -1.75, 1.75), 120))
    s = m.summary()
    kinds = sorted((e["kind"], e.get("marking")) for e in s["events"])
    assert kinds == [("marking", "opposing"), ("wrong_way", None)], s["events"]


@pytest.fixture(scope="module")
def sig_inter():
    scenario = load_scenario("sig_inter")
    network = load_network(scenario)
    return network


def _west_route(network):
    return network.route((-100.0, -5.25), (60.0, -5.25), start_heading=0.0)


def test_solid_line_between_same_direction_lanes(sig_inter) -> None:
    # sig_inter west arm: the line between -3#1_0 and -3#1_1 is solid over the last 30 m
    # (x > -42), broken before. Change lanes over each part.
    route = _west_route(sig_inter)
    solid = _drive(sig_inter, route, _straight(
        -60.0, lambda x: _smooth_step(x, -38, -20, -5.25, -1.75), 110, v=8.0))
    s = solid.summary()
    assert [(e["kind"], e["marking"]) for e in s["events"]] == [("marking", "solid")]
    assert s["events"][0]["lane"] == "-3#1_0" and s["events"][0]["side"] == "left"
    broken = _drive(sig_inter, route, _straight(
        -120.0, lambda x: _smooth_step(x, -110, -90, -5.25, -1.75), 80, v=8.0))
    assert broken.summary()["rule_violations"] == 0


def _tls(link_state: str, link: int = 10, n: int = 12) -> dict[str, tuple[LightState, ...]]:
    state = ["r"] * n
    state[link] = link_state
    return {"100": link_states_from_sumo("".join(state))}


@pytest.mark.parametrize(("state", "violations"), [("r", 1), ("u", 1), ("y", 0), ("G", 0)])
def test_stop_line_on_red(sig_inter, state: str, violations: int) -> None:
    # Straight on from -3#1_0 (link 10) through the stop line at x = -12.
    route = _west_route(sig_inter)
    m = _drive(sig_inter, route, _straight(-40.0, lambda x: -5.25, 60),
               facts_at=lambda k, o: StepFacts(tls_states=_tls(state)))
    s = m.summary()
    assert s["rule_violations_by_kind"]["red_light"] == violations
    if violations:
        ev = next(e for e in s["events"] if e["kind"] == "red_light")
        assert ev["other"] == "100" and ev["link"] == 10 and ev["lane"] == "-3#1_0"
        # the front bumper (x + 2.345) passes x = -12 between the step before and this one
        assert ev["t"] == pytest.approx(math.ceil((-12.0 - 2.345 + 40.0) / (10 * DT)) * DT)


def test_yellow_then_red_inside_is_allowed(sig_inter) -> None:
    route = _west_route(sig_inter)
    cross_k = math.ceil((-12.0 - 2.345 + 40.0) / (10 * DT))  # first step past the line

    def facts(k, o):
        # yellow until the step before the crossing, red from the crossing step on
        return StepFacts(tls_states=_tls("y" if k < cross_k else "r"))

    m = _drive(sig_inter, route, _straight(-40.0, lambda x: -5.25, 60), facts_at=facts)
    assert m.summary()["rule_violations"] == 0

    def late(k, o):
        return StepFacts(tls_states=_tls("y" if k < cross_k - 1 else "r"))

    m = _drive(sig_inter, route, _straight(-40.0, lambda x: -5.25, 60), facts_at=late)
    assert m.summary()["rule_violations_by_kind"]["red_light"] == 1


def test_impolite_needs_hard_braking_because_of_the_ego(ml_acc) -> None:
    net, route = ml_acc
    # a follower 8 m behind the ego's rear in the ego's lane
    def run(accel, leader_of, lane_id="-1_0", ego_y=-5.25, signal=None):
        follower = agent("f", 50.0 - 2.345 - 8.0 - 2.5, -5.25, speed=12.0, accel=accel,
                         lane_id=lane_id)
        facts = StepFacts(leader_of=leader_of,
                          signal_stop_of={} if signal is None else {"f": signal})
        return _drive(net, route, [(50.0, ego_y, 0.0, 8.0)] * 10,
                      facts_at=lambda k, o: facts, agents_at=lambda k: (follower,)).summary()

    hard = run(-4.5, {"f": ("ego", 8.0)})
    assert hard["impolite"] == 1
    ev = next(e for e in hard["events"] if e["kind"] == "impolite")
    assert (ev["other"], ev["cause"], ev["peak_decel_mps2"]) == ("f", "leader", 4.5)
    assert run(-2.5, {"f": ("ego", 8.0)})["impolite"] == 0  # not hard enough
    assert run(-4.5, {"f": ("other", 3.0)})["impolite"] == 0  # brakes for someone else
    assert run(-4.5, {"f": ("ego", 8.0)}, signal=5.0)["impolite"] == 0  # for a red light
    # cut-in before SUMO maps the ego onto the lane: the ego straddles the line at y = -3.8
    cut = run(-4.5, {}, ego_y=-3.8)
    assert cut["impolite"] == 1 and cut["events"][-1]["cause"] == "cut_in"
    assert run(-4.5, {}, ego_y=-1.75)["impolite"] == 0  # fully in the other lane


def test_summary_is_strict_json(ml_acc) -> None:
    net, route = ml_acc
    m = EpisodeMetrics(net, route, CAR, DT)
    s = m.summary()
    assert s["step_ms_mean"] is None and s["ttc_valid_fraction"] is None
    json.loads(json.dumps(s), parse_constant=lambda c: pytest.fail(f"non-JSON {c}"))
    with pytest.raises(ValueError, match="impolite_decel_mps2"):
        MetricsConfig(impolite_decel_mps2=0.0)


def test_one_way_line_is_judged_from_where_the_crossing_began(tmp_path) -> None:
    # Two lanes; only lane 0 is barred from changing left (a solid/broken double line): crossing
    # from lane 0 to lane 1 is a violation, from lane 1 to lane 0 is not, although the ego's rear
    # wheels are still over lane 0's solid side once its centre is in lane 0.
    (tmp_path / "n.nod.xml").write_text(
        '<nodes><node id="a" x="0" y="0"/><node id="b" x="300" y="0"/></nodes>')
    (tmp_path / "e.edg.xml").write_text(
        '<edges><edge id="e" from="a" to="b" numLanes="2" speed="20">'
        '<lane index="0" changeLeft="bicycle"/></edge></edges>')
    net_file = tmp_path / "one_way.net.xml"
    subprocess.run([str(sumo_binary("netconvert")), "-n", str(tmp_path / "n.nod.xml"),
                    "-e", str(tmp_path / "e.edg.xml"), "-o", str(net_file)], check=True,
                   capture_output=True)
    net = RoadNetwork.load(net_file)
    y0, y1 = (float(net.lanes[f"e_{i}"].shape[0][1]) for i in (0, 1))
    assert net.lanes["e_0"].left is Marking.SOLID and net.lanes["e_1"].right is Marking.BROKEN
    route = net.route((10.0, y0), (290.0, y0))
    up = _drive(net, route, _straight(20.0, lambda x: _smooth_step(x, 60, 100, y0, y1), 150))
    assert [(e["kind"], e["marking"]) for e in up.summary()["events"]] == [("marking", "solid")]
    down = _drive(net, route, _straight(20.0, lambda x: _smooth_step(x, 60, 100, y1, y0), 150))
    assert down.summary()["rule_violations"] == 0, down.summary()["events"]
