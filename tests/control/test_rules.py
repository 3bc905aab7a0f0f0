"""Each rule that the paper does not have, switched on and off: the switch changes what the
Driver or the OCP does (``control.rules``, ``UdmcConfig.rules``)."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

from udmc_sumo.control.ocp import OcpConfig, UdmcOcp
from udmc_sumo.control.rules.overtake_bias import OvertakeBiasConfig
from udmc_sumo.control.rules.pedestrian_stop import PedestrianStopConfig
from udmc_sumo.control.rules.switches import RulesConfig
from udmc_sumo.control.rules.wheel_nr import WheelNrConfig
from udmc_sumo.control.udmc import UdmcConfig, UDMCDriver
from udmc_sumo.driver import DriverContext
from udmc_sumo.experiments.episode import load_network, plan_route
from udmc_sumo.observation import Agent, AgentKind, LightState, Observation, TrafficLight
from udmc_sumo.scenario import load_scenario
from udmc_sumo.vehicle import VehicleParams

SMALL_OCP = OcpConfig(horizon=4, max_vehicles=2, max_pedestrians=2)
DT = 0.05


@pytest.fixture(scope="module")
def context() -> DriverContext:
    sc = load_scenario("sig_inter")
    net = load_network(sc)
    sc = sc.in_map_frame(net.net_offset)
    return DriverContext(network=net, route=plan_route(sc, net), dt=DT, vehicle=VehicleParams(),
                         target_speed=sc.target_speed, seed=sc.seed)


def driver(context: DriverContext, **rules: object) -> UDMCDriver:
    d = UDMCDriver(UdmcConfig(ocp=SMALL_OCP, predictor="cv", rules=RulesConfig(**rules)))
    d.reset(context)
    return d


def ego_at(d: UDMCDriver, s: float, v: float) -> np.ndarray:
    x, y = d.path.position(s)
    return np.array([x, y, float(d.path.heading_at(s)), v, 0.0, 0.0])


def agent(ident: str, kind: AgentKind, xy: np.ndarray, yaw: float, speed: float,
          lane_id: str = "") -> Agent:
    v = speed * np.array([math.cos(yaw), math.sin(yaw)])
    row = np.array([xy[0], xy[1], yaw, v[0], v[1]])
    size = (4.5, 1.8) if kind is AgentKind.VEHICLE else (0.5, 0.5)
    return Agent(id=ident, kind=kind, pose=np.array([xy[0], xy[1], yaw]), velocity=v,
                 speed=speed, accel=0.0, length=size[0], width=size[1],
                 history=np.tile(row, (15, 1)), lane_id=lane_id)


def test_red_light_stop_moves_the_reference_stop_to_the_line(context) -> None:
    on, off = driver(context), driver(context, red_light_stop=False)
    s0 = 20.0
    ego = ego_at(on, s0, 8.0)
    line = np.array([*on.path.position(s0 + 30.0), float(on.path.heading_at(s0 + 30.0))])
    red = TrafficLight(tls_id="100", link_index=0, state=LightState.RED, distance=30.0,
                       stop_line=line)
    obs = Observation(step=0, time=0.0, ego=ego, lights=(red,))
    stop_on = on._choose_stop(obs, on._observe(obs))
    stop_off = off._choose_stop(obs, off._observe(obs))
    assert stop_on is not None and stop_off is not None
    assert stop_on.tl[0] == stop_off.tl[0] == 1.0  # the paper's F_TL is on either way
    assert stop_on.s == pytest.approx(s0 + 30.0 - 0.5 * context.vehicle.length - 1.0, abs=0.1)
    assert stop_off.s is None


def test_pedestrian_stop_puts_a_stop_line_before_a_person_on_the_path(context) -> None:
    on, off = driver(context), driver(context, pedestrian_stop=None)
    s0 = 20.0
    ego = ego_at(on, s0, 8.0)
    person = agent("p", AgentKind.PERSON, on.path.position(s0 + 20.0), 0.0, 0.0)
    obs = Observation(step=0, time=0.0, ego=ego, agents=(person,))
    stop = on._choose_stop(obs, on._observe(obs))
    gap = PedestrianStopConfig().gap
    assert stop is not None
    assert stop.s == pytest.approx(s0 + 20.0 - gap - 0.5 * context.vehicle.length - 1.0, abs=0.1)
    assert off._choose_stop(obs, off._observe(obs)) is None


def test_right_of_way_makes_the_ego_wait_for_an_oncoming_car(context) -> None:
    on, off = driver(context), driver(context, right_of_way=None)
    assert on.junctions is not None and off.junctions is None
    entry = on.junctions.points[0].entry_s
    lane = context.network.lanes["-2#1_0"]
    yaw = float(lane.heading_at(lane.length))
    xy = np.asarray(lane.position(lane.length, 0.0)) - 30.0 * np.array([math.cos(yaw),
                                                                         math.sin(yaw)])
    oncoming = agent("c", AgentKind.VEHICLE, xy, yaw, 11.0, lane_id="-2#1_0")
    obs = Observation(step=0, time=0.0, ego=ego_at(on, entry - 10.0, 3.0), agents=(oncoming,))
    stop = on._choose_stop(obs, on._observe(obs))
    assert stop is not None and stop.s is not None and stop.s < entry
    assert off._choose_stop(obs, off._observe(obs)) is None


def test_standing_vehicle_stop_puts_a_stop_line_before_a_car_across_the_way(context) -> None:
    on, off = driver(context), driver(context, standing_vehicle_stop=None)
    s0 = 20.0
    ego = ego_at(on, s0, 8.0)
    # Standing at 40 degrees, its centre 2.6 m right of the path, its nose in the ego's lane.
    h = float(on.path.heading_at(s0 + 25.0))
    xy = on.path.position(s0 + 25.0) + 2.6 * np.array([math.sin(h), -math.cos(h)])
    across = agent("c", AgentKind.VEHICLE, xy, h + math.radians(40.0), 0.0)
    obs = Observation(step=0, time=0.0, ego=ego, agents=(across,))
    stop = on._choose_stop(obs, on._observe(obs))
    assert stop is not None and stop.s is not None and s0 < stop.s < s0 + 25.0
    assert off._choose_stop(obs, off._observe(obs)) is None


def test_ignore_followers_drops_the_car_behind_in_the_lane(context) -> None:
    on, off = driver(context), driver(context, ignore_followers=False)
    s0 = 40.0
    ego = ego_at(on, s0, 8.0)
    behind = agent("f", AgentKind.VEHICLE, on.path.position(s0 - 8.0),
                   float(on.path.heading_at(s0 - 8.0)), 8.0)
    obs = Observation(step=0, time=0.0, ego=ego, agents=(behind,))
    assert on._predict(obs, on._observe(obs)).vehicles == ()
    assert [a.id for a in off._predict(obs, off._observe(obs)).vehicles] == ["f"]


def test_curve_speed_cap_slows_the_reference_in_the_turn(context) -> None:
    on, off = driver(context), driver(context, curve_speed_cap=False)
    entry, exit_s, _ = on.path.junction_spans[0]
    s_steps = np.linspace(entry, exit_s, SMALL_OCP.horizon)
    yaw = float(on.path.heading_at(entry))
    capped, free = on._reference(s_steps, yaw, None), off._reference(s_steps, yaw, None)
    assert np.all(capped[:, 3] <= free[:, 3])
    assert capped[:, 3].min() < free[:, 3].min() - 1.0  # the left turn caps it well below


# -- the rules inside the OCP's fields ---------------------------------------------------------
TINY = OcpConfig(horizon=2, max_vehicles=1, max_pedestrians=1, line_slots=2)


def tiny_ocp(**rules: object) -> UdmcOcp:
    return UdmcOcp(TINY, VehicleParams(), RulesConfig(**rules), DT)


def terms_at(ocp: UdmcOcp, x: np.ndarray, edit) -> dict[str, float]:
    """The cost terms of the state ``x`` held over the horizon, with parameters ``edit``ed."""
    vals = ocp.neutral_values(x)
    n = TINY.horizon
    vals["ref"] = np.tile([x[0], 0.0, 0.0, x[3]], (n, 1))
    edit(vals)
    return ocp.term_values(ocp.layout.pack(vals), np.tile(x, (n + 1, 1)), np.zeros((n, 2)))


def leader_ahead(vals: dict[str, np.ndarray]) -> None:
    vals["lead"] = np.tile([12.0, 0.0], (TINY.horizon, 1))
    vals["lead_info"] = np.array([1.0, 2.0, 0.0])


def test_overtake_bias_and_bumper_ttc_change_the_ttc_field() -> None:
    x = np.array([0.0, 0.0, 0.0, 10.0, 0.0, 0.0])
    default = terms_at(tiny_ocp(), x, leader_ahead)["F_TTC"]
    no_bias = terms_at(tiny_ocp(overtake_bias=None), x, leader_ahead)["F_TTC"]
    centres = terms_at(tiny_ocp(bumper_ttc=False), x, leader_ahead)["F_TTC"]
    # Bumpers are 2.3 m closer than centres: a shorter TTC, a stronger field.
    assert default > centres
    # The biased point lies beside the leader's: a little farther, a little weaker.
    assert no_bias > default
    assert terms_at(tiny_ocp(overtake_bias=OvertakeBiasConfig(offset=2.0)), x,
                    leader_ahead)["F_TTC"] < default


def test_wheel_nr_repels_a_wheel_near_a_solid_line() -> None:
    # Heading 0.2 rad towards a solid line 1.2 m to the left: the centre is 1.2 m from it, the
    # front-left wheel (lf sin 0.2 + half the width across) only 0.04 m.
    x = np.array([0.0, 0.0, 0.2, 5.0, 0.0, 0.0])

    def solid_left(vals: dict[str, np.ndarray]) -> None:
        vals["line_offset"][:, 0] = 1.2
        vals["line_nr"][:, 0] = 1.0

    with_wheels = terms_at(tiny_ocp(), x, solid_left)["F_NR"]
    centre_only = terms_at(tiny_ocp(wheel_nr=None), x, solid_left)["F_NR"]
    assert with_wheels > centre_only > 0.0
    short = terms_at(tiny_ocp(wheel_nr=WheelNrConfig(range=0.2, floor=0.05)), x,
                     solid_left)["F_NR"]
    assert centre_only < short < with_wheels


def test_paper_rules_switch_every_rule_off() -> None:
    paper = RulesConfig.paper()
    assert not paper.red_light_stop and not paper.ignore_followers
    assert paper.pedestrian_stop is paper.right_of_way is paper.overtake_bias is None
    assert paper.wheel_nr is None and not paper.bumper_ttc and not paper.curve_speed_cap
    assert paper.standing_vehicle_stop is paper.junction_approach is None
    assert replace(paper, bumper_ttc=True).bumper_ttc
