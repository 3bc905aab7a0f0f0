"""The closed loop in real SUMO runs: smoke runs, goal reaching, the moved ego, the evidence."""

from __future__ import annotations

import json
import math
import time
from dataclasses import replace
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from udmc_testing import Exploding, ScriptedControl

from udmc_sumo.driver import DriverContext, EgoMode
from udmc_sumo.drivers import make_driver
from udmc_sumo.experiments.episode import run_episode
from udmc_sumo.scenario import Point, ScenarioError, VehicleSpec, load_scenario
from udmc_sumo.vehicle import VehicleParams, rollout_numpy

pytestmark = pytest.mark.slow  # closed-loop SUMO runs

BUILTIN = ["ml_acc", "roundabout", "sig_inter", "mix_t_u"]


@pytest.mark.parametrize("name", BUILTIN)
def test_smoke_run_each_builtin_scenario(name: str, tmp_path: Path) -> None:
    result = run_episode(load_scenario(name), make_driver("sumo"), out_dir=tmp_path,
                         max_time=3.0)
    assert result.summary["end_reason"] == "time_limit"
    steps = pd.read_parquet(tmp_path / "steps.parquet")
    assert len(steps) == pytest.approx(3.0 / 0.05, abs=2)
    assert steps["progress_m"].iloc[-1] > 1.0  # the ego started moving
    assert json.loads((tmp_path / "summary.json").read_text())["scenario"] == name


@pytest.mark.parametrize("name", BUILTIN)
def test_sumo_driver_reaches_the_goal(name: str) -> None:
    result = run_episode(load_scenario(name), make_driver("sumo"))
    assert result.summary["end_reason"] == "goal", result.summary
    assert result.summary["collisions_sumo"] == 0
    assert result.summary["travel_time_s"] < load_scenario(name).duration


def test_moved_ego_follows_the_bicycle_model_in_sumo() -> None:
    # Accelerate straight, then steer gently left: SUMO must show the ego where the model says.
    def control(t: float) -> tuple[float, float]:
        return (1.5, 0.0) if t < 2.0 else (0.0, 0.02)

    driver = ScriptedControl(control)
    run_episode(load_scenario("ml_acc"), driver, max_time=3.0)
    seen = np.array([o.ego for o in driver.seen])
    controls = np.array([control(o.time) for o in driver.seen[:-1]])
    expected = rollout_numpy(seen[0], controls, VehicleParams(), 0.05)
    assert np.allclose(seen[:, :2], expected[:, :2], atol=1e-6)
    assert seen[-1, 3] == pytest.approx(3.0, abs=0.1)  # 1.5 m/s^2 for 2 s
    assert seen[-1, 1] > seen[0, 1]  # steered left
    assert driver.seen[-1].lane is not None and driver.seen[-1].lane.lane_id.startswith("-1_")


def test_sumo_traffic_reacts_to_a_moved_ego() -> None:
    # The ego stands still in its lane; a scripted vehicle behind it must stop, not drive through.
    base = load_scenario("ml_acc")
    follower = VehicleSpec(id="follower", start=Point(0.0, -5.25), goal=Point(390.0, -5.25),
                           speed=40 / 3.6, lane_change=False)
    scenario = replace(base, ego=replace(base.ego, start=Point(60.0, -5.25)),
                       vehicles=(follower,))
    driver = ScriptedControl(lambda t: (0.0, 0.0))
    result = run_episode(scenario, driver, max_time=15.0)
    assert result.summary["collisions_sumo"] == 0
    follower = [a for a in driver.seen[-1].vehicles() if a.id == "follower"]
    assert follower, "the follower should be near the ego"
    assert follower[0].speed < 0.5
    gap = driver.seen[-1].ego[0] - follower[0].pose[0]
    assert 4.0 < gap < 15.0  # about one car length plus SUMO's minimum gap behind the ego


def test_failure_part_way_still_writes_the_evidence(tmp_path: Path) -> None:
    with pytest.raises(RuntimeError, match="boom"):
        run_episode(load_scenario("ml_acc"), Exploding(lambda t: (0.0, 0.0)), out_dir=tmp_path)
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert summary["end_reason"] == "error" and "boom" in summary["error"]
    assert len(pd.read_parquet(tmp_path / "steps.parquet")) == 10  # steps 0..9


def test_start_off_the_road_is_a_scenario_error(tmp_path: Path) -> None:
    text = Path(load_scenario("ml_acc").source).read_text()
    bad = tmp_path / "offroad.toml"
    bad.write_text(text.replace("start = [20.0, -5.25]", "start = [20.0, -60.0]"))
    with pytest.raises(ScenarioError, match=r"offroad.toml: ego.*start"):
        run_episode(load_scenario(bad), make_driver("sumo"), max_time=1.0)


@pytest.mark.parametrize("name", ["sig_inter", "town03_sig_inter"])
def test_random_traffic_can_leave_the_lane_it_starts_in(name: str) -> None:
    # A car spawned in a turning lane with a route straight on would wait at the line for a
    # lane change that the solid line forbids, and block the ego behind it for good.
    from udmc_sumo.experiments.episode import load_network, plan_route
    from udmc_sumo.resources import data_dirs
    from udmc_sumo.sim.session import SessionConfig, SumoSession
    from udmc_sumo.sim.traffic import Traffic

    if name.startswith("town03") and not any((d / "carla" / "Town03.xodr").is_file()
                                             for d in data_dirs()):
        pytest.skip("CARLA Town03.xodr not found in ../shared/data/carla or $UDMC_SUMO_DATA")
    scenario = load_scenario(name)
    network = load_network(scenario)
    scenario = scenario.in_map_frame(network.net_offset)
    route = plan_route(scenario, network)
    sn = network.sumolib_net
    checked = 0
    for seed in range(6):
        with SumoSession(SessionConfig(net_file=network.path, step_length=0.05,
                                       seed=seed)) as session:
            with session.quiet():
                Traffic(session, network, scenario, route, seed).populate()
            session.step()
            api = session.api
            for vid in api.vehicle.getIDList():
                if not vid.startswith("traffic_"):
                    continue
                edges = api.vehicle.getRoute(vid)
                lane = api.vehicle.getLaneID(vid)
                exits = {c.getTo().getID() for c in sn.getLane(lane).getOutgoing()}
                assert len(edges) == 1 or edges[1] in exits, (seed, vid, lane, edges[:2])
                checked += 1
    assert checked > 30


def test_moved_ego_gets_its_route_back_after_sumo_cut_it_short() -> None:
    # Free placement maps the moved ego onto the nearest lane; on a lane off its route SUMO cuts
    # the route down to that edge, and its cars would no longer know where the ego is going.
    from udmc_sumo.experiments.episode import load_network, plan_route
    from udmc_sumo.sim.ego import EGO_ID, Ego
    from udmc_sumo.sim.session import SessionConfig, SumoSession

    scenario = load_scenario("ml_acc")
    network = load_network(scenario)
    route = plan_route(scenario.in_map_frame(network.net_offset), network)
    assert len(route.edges) >= 2
    with SumoSession(SessionConfig(net_file=network.path, step_length=0.05)) as session:
        ego = Ego(session, VehicleParams(), EgoMode.MOVED)
        ego.insert(route, 5.0, 10.0)
        session.step()
        ego.on_inserted()
        api = session.api
        home = route.start_lane
        other = next(lane for lane in network.lanes.values() if lane.is_vehicle_lane
                     and not lane.is_internal and lane.edge_id not in route.edges)
        for lane, s in ((other, 0.5 * other.length), (home, route.start_s + 10.0)):
            x, y = lane.position(s, 0.0)
            angle = 90.0 - math.degrees(lane.heading_at(s))
            api.vehicle.moveToXY(EGO_ID, "", -1, x, y, angle, keepRoute=2)
            session.step()
            ego.sync_from_sumo()
            if lane is other:
                # SUMO cut the route down to that edge; the harness planned it anew from there
                # to the goal.
                assert api.vehicle.getRoadID(EGO_ID) == other.edge_id
                replanned = tuple(api.vehicle.getRoute(EGO_ID))
                assert replanned[0] == other.edge_id and replanned[-1] == route.edges[-1]
        assert api.vehicle.getRoadID(EGO_ID) == home.edge_id
        assert tuple(api.vehicle.getRoute(EGO_ID)) == tuple(route.edges)  # and set again
        assert ego.route_restores == 1 and ego.route_replans == 1


class _SlowReset(ScriptedControl):
    """Takes 0.3 s to reset, as a Driver building its solver would."""

    def reset(self, context: DriverContext) -> None:
        time.sleep(0.3)
        super().reset(context)


def test_startup_time_covers_the_drivers_reset_and_ends_at_the_first_step() -> None:
    result = run_episode(load_scenario("ml_acc"), _SlowReset(lambda t: (0.0, 0.0)),
                         max_time=1.0)
    s = result.summary
    assert 0.3 <= s["startup_s"] < s["wall_time_s"]
