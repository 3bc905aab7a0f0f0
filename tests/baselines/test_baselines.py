"""The rule-based baselines: RSS's distances in closed form, the PID trackers' signs, no casadi,
and in closed loop in SUMO: the goal on an empty road, a stop at a red light, a slow leader
followed without collision."""

from __future__ import annotations

import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from udmc_sumo.baselines.fsm import FsmConfig, TimeGap
from udmc_sumo.baselines.pid import PidGains
from udmc_sumo.baselines.rss import RssDriver, RssGap
from udmc_sumo.drivers import make_driver
from udmc_sumo.experiments.episode import run_episode
from udmc_sumo.scenario import load_scenario

BASELINES = ("fsm", "rss")

ROAD = """\
name = "{name}"
description = "ml_acc's straight road"
network = "ml_acc"
target_speed_kmh = 45
duration_s = 40

[ego]
start = [20.0, -5.25]
start_heading_deg = 0
goal = [{goal_x}, -5.25]
"""

SLOW_CAR = """
[[vehicles]]
id = "{id}"
start = [{x}, {y}]
goal = [{goal_x}, {y}]
speed_kmh = 20
lane_change = false
"""


def test_rss_longitudinal_distance_in_closed_form() -> None:
    rss = RssGap(response_time=1.0, a_max_accel=2.0, a_min_brake=4.0, a_max_brake=8.0,
                 standstill_gap=0.0)
    # 10 m/s behind a standing car: 10 + 1 + 12^2 / 8 = 29 m.
    assert rss.safe_longitudinal(10.0, 0.0) == pytest.approx(29.0)
    # Behind an equally fast car the front car's braking distance (100 / 16) is subtracted.
    assert rss.safe_longitudinal(10.0, 10.0) == pytest.approx(29.0 - 6.25)
    assert rss.safe_longitudinal(0.0, 30.0) == 0.0  # never negative
    assert rss.response_decel(20.0, 10.0, 0.0) == 4.0  # too close and closing in: brake
    assert rss.response_decel(40.0, 10.0, 0.0) is None


def test_rss_lateral_distance_grows_with_lateral_speed() -> None:
    rss = RssGap(response_time=0.5, a_lat_max_accel=0.0, a_lat_min_brake=1.0, lateral_mu=0.3)
    assert rss.lateral(0.0, 0.0) == pytest.approx(0.3)
    # 1 m/s towards the other: 0.5 m during the response, then 1 / 2 m braking.
    assert rss.lateral(1.0, 0.0) == pytest.approx(0.3 + 0.5 + 0.5)
    assert rss.lateral(-1.0, 0.0) == pytest.approx(0.3)  # moving away


def test_time_gap_and_configs_are_validated() -> None:
    assert TimeGap(time_gap=2.0, standstill_gap=4.0).longitudinal(10.0, 3.0) == 24.0
    with pytest.raises(ValueError, match=r"TimeGap\.time_gap"):
        TimeGap(time_gap=0.0)
    with pytest.raises(ValueError, match=r"PidGains\.kp"):
        PidGains(kp=-1.0)
    with pytest.raises(ValueError, match=r"FsmConfig\.blocked_ratio"):
        FsmConfig(blocked_ratio=1.5)
    with pytest.raises(ValueError, match=r"FsmConfig\.gap"):
        FsmConfig(gap="rss")  # type: ignore[arg-type]
    with pytest.raises(ValueError, match=r"RssGap\.a_max_brake"):
        RssGap(a_min_brake=5.0, a_max_brake=4.0)
    with pytest.raises(ValueError, match="RssGap"):
        RssDriver(FsmConfig())
    with pytest.raises(ValueError, match="driver 'fsm'"):
        make_driver("fsm", no_such_option=1)


def test_lateral_pid_steers_back_to_the_path() -> None:
    from types import SimpleNamespace

    from udmc_sumo.baselines.pid import PathTrackers, PidConfig
    from udmc_sumo.vehicle import VehicleParams

    straight = SimpleNamespace(heading_at=lambda s: 0.0, curvature=lambda s: 0.0)
    left = PathTrackers(PidConfig(), straight, VehicleParams(), 0.05)  # type: ignore[arg-type]
    assert left.steering(10.0, 1.0, 0.0, 5.0, r_target=0.0) < 0.0  # left of it: steer right
    right = PathTrackers(PidConfig(), straight, VehicleParams(), 0.05)  # type: ignore[arg-type]
    assert right.steering(10.0, 0.0, 0.0, 5.0, r_target=3.5) > 0.0  # target to the left
    assert abs(right.steering(10.0, 0.0, 0.0, 5.0, r_target=3.5)) <= 0.4  # rate-limited
    speed = PathTrackers(PidConfig(), straight, VehicleParams(), 0.05)  # type: ignore[arg-type]
    assert speed.acceleration(5.0, 10.0) > 0.0 > speed.acceleration(10.0, 5.0)
    assert speed.acceleration(0.0, 0.0) <= 0.0  # standing still stays standing


def test_baselines_do_not_import_casadi() -> None:
    code = ("import sys, udmc_sumo.baselines.fsm, udmc_sumo.baselines.rss; "
            "sys.exit('casadi' in sys.modules)")
    assert subprocess.run([sys.executable, "-c", code], check=False).returncode == 0


def _scenario(tmp_path: Path, name: str, text: str):
    path = tmp_path / f"{name}.toml"
    path.write_text(text)
    return load_scenario(path)


@pytest.mark.slow
@pytest.mark.parametrize("driver", BASELINES)
def test_reaches_the_goal_on_an_empty_road(driver: str, tmp_path: Path) -> None:
    scenario = _scenario(tmp_path, "empty", ROAD.format(name="empty", goal_x=200.0))
    result = run_episode(scenario, make_driver(driver))
    s = result.summary
    assert s["end_reason"] == "goal", s["events"]
    assert (s["collisions"], s["rule_violations"]) == (0, 0), s["events"]
    steps = result.steps
    # Up to the 45 km/h target (within UDMC's 5 % speed margin), on the lane's centreline.
    assert 12.0 < steps["vx"].max() <= 12.5 * 1.05
    assert steps["lane_offset"].abs().max() < 0.3


@pytest.mark.slow
@pytest.mark.parametrize("driver", BASELINES)
def test_stops_for_a_red_light(driver: str, tmp_path: Path) -> None:
    text = load_scenario("sig_inter").source.read_text()
    long_red = _scenario(tmp_path, "long_red", text.replace('["red", 4.5]', '["red", 14]'))
    result = run_episode(long_red, make_driver(driver), max_time=14.0)
    steps = result.steps
    assert result.summary["rule_violations"] == 0
    assert result.summary["collisions"] == 0
    assert steps["tls_distance_m"].min() > 0.0  # front never past the stop line
    stopped = steps[(steps["vx"] < 0.05) & (steps["t"] > 2.0)]
    assert not stopped.empty and stopped["tls_distance_m"].max() < 6.0  # stops near the line


@pytest.mark.slow
@pytest.mark.parametrize("driver", BASELINES)
def test_follows_a_slow_leader_without_collision(driver: str, tmp_path: Path) -> None:
    # A 20 km/h car in each lane, side by side: no way round, the ego must follow.
    text = ROAD.format(name="slow", goal_x=300.0) + "".join(
        SLOW_CAR.format(id=f"slow_{i}", x=x, y=y, goal_x=400.0)
        for i, (x, y) in enumerate(((50.0, -5.25), (52.0, -1.75))))
    result = run_episode(_scenario(tmp_path, "slow", text), make_driver(driver), max_time=20.0)
    s, steps = result.summary, result.steps
    assert (s["collisions"], s["rule_violations"]) == (0, 0), s["events"]
    assert steps["clearance_vehicle_m"].min() > 5.0
    late = steps[steps["t"] > 15.0]
    assert np.all(np.abs(late["vx"] - 20 / 3.6) < 0.5)  # at the leader's speed
    assert math.isclose(late["lane_offset"].abs().max(), 0.0, abs_tol=0.3)  # in its lane
