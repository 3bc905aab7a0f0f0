"""UDMC in closed loop in SUMO: its decisions, checked from the per-step log, not internals."""

from __future__ import annotations

import itertools
from pathlib import Path

import pandas as pd
import pytest
from udmc_testing import hold_red

from udmc_sumo.drivers import make_driver
from udmc_sumo.experiments.episode import run_episode
from udmc_sumo.resources import data_dirs
from udmc_sumo.scenario import load_scenario
from udmc_sumo.sim.observe import ObserverConfig

pytestmark = pytest.mark.slow  # closed-loop SUMO runs

BUILTIN = ["ml_acc", "roundabout", "sig_inter", "mix_t_u"]
TOWN03 = ["town03_ml_acc", "town03_roundabout", "town03_sig_inter", "town03_mix_t_u"]
HAVE_TOWN03 = any((d / "carla" / "Town03.xodr").is_file() for d in data_dirs())


@pytest.fixture(scope="module")
def runs() -> dict:
    return {name: run_episode(load_scenario(name), make_driver("udmc")) for name in BUILTIN}


def lane_sequence(steps) -> list[str]:
    return [k for k, _ in itertools.groupby(steps["lane_id"])]


@pytest.mark.parametrize("name", BUILTIN)
def test_reaches_the_goal_without_collision_violation_or_impoliteness(runs, name: str) -> None:
    s = runs[name].summary
    assert s["end_reason"] == "goal", s["events"]
    assert (s["collisions"], s["rule_violations"], s["impolite"]) == (0, 0, 0), s["events"]
    assert s["solver_failures"] <= 0.01 * s["steps"]


@pytest.mark.skipif(not HAVE_TOWN03, reason="CARLA Town03.xodr not found in ../shared/data/carla "
                    "or $UDMC_SUMO_DATA")
@pytest.mark.parametrize("name", TOWN03)
def test_town03_reaches_the_goal_without_collision_violation_or_impoliteness(name: str) -> None:
    s = run_episode(load_scenario(name), make_driver("udmc")).summary
    assert s["end_reason"] == "goal", s["events"]
    assert (s["collisions"], s["rule_violations"], s["impolite"]) == (0, 0, 0), s["events"]
    assert s["solver_failures"] <= 0.01 * s["steps"]


def test_ml_acc_overtakes_the_slow_car_and_returns_to_its_lane(runs) -> None:
    result = runs["ml_acc"]
    on_main = [lane for lane in lane_sequence(result.steps) if lane.startswith("-1_")]
    assert on_main[:3] == ["-1_0", "-1_1", "-1_0"], on_main
    # Stuck behind slow_right_1 (25 km/h) the 442 m route would take over 60 s.
    assert result.summary["travel_time_s"] < 57.0


def test_sig_inter_turns_left_from_its_turning_lane(runs) -> None:
    lanes = lane_sequence(runs["sig_inter"].steps)
    # Start in the left-turn lane, through the left-turn connection, onto the west arm.
    assert lanes[:3] == ["-4#0_1", "-4#1_1", ":100_8_0"], lanes
    assert all(not lane.startswith("-4#1_0") for lane in lanes)  # never into the other lane


def test_sig_inter_stops_smoothly_before_a_red_line() -> None:
    # The built-in light turns green before the ego reaches it; hold red longer.
    long_red = hold_red(load_scenario("sig_inter"), 14.0)
    result = run_episode(long_red, make_driver("udmc"), max_time=14.0)
    steps = result.steps
    assert result.summary["rule_violations"] == 0
    assert steps["tls_distance_m"].min() > 0.0  # front never past the stop line
    stopped = steps[(steps["vx"] < 0.05) & (steps["t"] > 2.0)]  # not the standing start
    assert not stopped.empty and stopped["tls_distance_m"].max() < 6.0  # stops near the line
    assert steps["a_cmd"].min() > -5.5  # braking, not an emergency stop


def test_mix_t_u_gives_the_pedestrians_room(runs) -> None:
    steps = runs["mix_t_u"].steps
    assert steps["n_persons"].max() >= 1  # they were there
    assert steps["clearance_person_m"].min() > 2.0


def test_fallback_serves_the_old_plan_then_brakes_when_the_solver_fails() -> None:
    from dataclasses import replace

    import casadi as ca
    import numpy as np

    from udmc_sumo.control.udmc import UDMCDriver

    class Failing(UDMCDriver):
        """Solves normally for 3 s, then every solve fails (IPOPT limited to one iteration)."""

        def step(self, obs):
            if obs.time >= 3.0 and not getattr(self, "broken", False):
                ocp = self.ocp
                opts = ocp._solver_options(replace(ocp.config, solver="ipopt", max_iter=1))
                ocp._solver = ca.nlpsol("broken", "ipopt", ocp._nlp, opts)
                ocp._retry = None
                self.broken = True
            return super().step(obs)

    driver = Failing()
    result = run_episode(load_scenario("ml_acc"), driver, max_time=7.0)
    steps = result.steps
    failed = steps[steps["t"] >= 3.0]
    assert not failed["solver_success"].any()
    assert result.summary["solver_failures"] == len(failed)
    # First the shifted previous plan (smooth), then firm braking along the lane.
    braking = failed[failed["t"] >= 3.0 + 0.05 * (driver.config.max_fallback_steps + 1)]
    assert np.allclose(braking["a_cmd"][braking["vx"] > 0.2], -driver.config.fallback_decel)
    assert steps["vx"].iloc[-1] < steps["vx"][steps["t"] < 3.0].iloc[-1]
    assert result.summary["collisions"] == 0 and result.summary["rule_violations"] == 0


def test_sig_inter_left_turn_after_a_long_red_waits_for_oncoming_traffic() -> None:
    # Held red for 10 s, the green comes just as north_straight approaches at 40 km/h: turning
    # at once would cut across it (the vehicle fields see it 0.5 s ahead only). The ego waits.
    long_red = hold_red(load_scenario("sig_inter"), 10.0)
    result = run_episode(long_red, make_driver("udmc"))
    s = result.summary
    assert s["end_reason"] == "goal", s["events"]
    assert (s["collisions"], s["rule_violations"]) == (0, 0), s["events"]
    steps = result.steps
    turning = steps[steps["lane_id"].str.startswith(":100_")]
    assert turning["clearance_vehicle_m"].min() > 2.0


def _oncoming_case(tmp_path: Path) -> Path:
    # Green from the start, the ego at the line; one car comes the other way at 38 km/h, 53 m
    # from the junction, 82 m from the ego: beyond the 50 m observation radius.
    case = tmp_path / "far_oncoming.toml"
    case.write_text(
        'name = "far_oncoming"\nnetwork = "sig_inter"\ntarget_speed_kmh = 25\nduration_s = 30\n\n'
        "[ego]\nstart = [1.75, -17.5]\nstart_heading_deg = 90\ngoal = [-52.0, 1.75]\n\n"
        '[[lights]]\njunction = "ego"\nphases = [["green", 60]]\n\n'
        '[[vehicles]]\nid = "oncoming"\nstart = [-5.25, 65.0]\ngoal = [-5.25, -60.0]\n'
        "speed_kmh = 38\nlane_change = false\n\n[traffic]\ncount = 0\n")
    return case


@pytest.mark.parametrize("far_radius", [120.0, 0.0])
def test_a_left_turn_gives_way_to_an_oncoming_car_beyond_the_fields_radius(
        tmp_path: Path, far_radius: float) -> None:
    out = tmp_path / "run"
    result = run_episode(load_scenario(_oncoming_case(tmp_path)), make_driver("udmc"),
                         out_dir=out, observer_config=ObserverConfig(far_radius=far_radius))
    steps = result.steps
    entered = float(steps.loc[steps["in_junction"], "t"].min())
    agents = pd.read_parquet(out / "agents.parquet")
    car = agents[agents["id"] == "oncoming"]
    passed = float(car.loc[car["y"] < -14.0, "t"].min())  # through the junction
    assert result.summary["collisions"] == 0
    if far_radius:
        # The rule saw it coming (moving, in the far range): the ego let it pass first, and
        # the car, which has the right of way, never had to slow down.
        assert entered > passed, (entered, passed)
        assert car["speed"].min() > 10.0
    else:
        # Blind to it, the ego turned in front of it and the car braked to 6.5 m/s for it.
        assert entered < passed - 5.0, (entered, passed)
        assert car["speed"].min() < 8.0
