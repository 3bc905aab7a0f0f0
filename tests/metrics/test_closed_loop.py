"""Metrics in real SUMO runs on constructed situations whose right answer is known.

Each test writes a small scenario on a built-in network and drives a moved ego with a scripted
lane-keeping controller, so the events are produced by the simulation, not by hand: a rear-end
collision, wheels over the road edge, a crossing to the opposing side, a clean lane change, a red
light run, a cut-in that makes a SUMO follower brake, and a leader followed at a known TTC.
"""

from __future__ import annotations

import json
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from udmc_sumo.driver import Command, DriverContext, EgoMode
from udmc_sumo.drivers import make_driver
from udmc_sumo.experiments.episode import EpisodeResult, run_episode
from udmc_sumo.observation import Observation
from udmc_sumo.scenario import load_scenario
from udmc_sumo.vehicle import VehicleParams

pytestmark = pytest.mark.slow  # closed-loop SUMO runs

CAR = VehicleParams()
DT = 0.05


class LaneKeeper:
    """A moved-mode Driver: holds a speed and steers towards ``target_y(observation)`` on a road
    along +x (simple heading-over-lateral-error cascade; enough for gentle lane changes)."""

    name = "lane_keeper"
    ego_mode = EgoMode.MOVED

    def __init__(self, speed: float, target_y: Callable[[Observation], float]) -> None:
        self.speed, self.target_y = speed, target_y
        self.seen: list[Observation] = []

    def reset(self, context: DriverContext) -> None:
        self.context = context

    def step(self, observation: Observation) -> Command:
        self.seen.append(observation)
        _, y, yaw, vx = observation.ego[:4]
        a = float(np.clip(2.0 * (self.speed - vx), -3.0, 2.0))
        yaw_ref = float(np.clip(0.1 * (self.target_y(observation) - y), -0.12, 0.12))
        delta = float(np.clip(1.2 * (yaw_ref - yaw), -0.25, 0.25))
        return Command(control=np.array([a, delta]))


def scenario_file(tmp_path: Path, network: str, ego: str, extra: str = "",
                  duration: float = 30.0) -> Path:
    path = tmp_path / "case.toml"
    path.write_text(f'name = "case"\nnetwork = "{network}"\ntarget_speed_kmh = 40\n'
                    f"duration_s = {duration}\n\n[ego]\n{ego}\n{extra}")
    return path


def ego_spec(start: tuple[float, float], goal: tuple[float, float], speed: float) -> str:
    return (f"start = [{start[0]}, {start[1]}]\nstart_heading_deg = 0\n"
            f"goal = [{goal[0]}, {goal[1]}]\nstart_speed_kmh = {speed * 3.6:.4f}\n")


def vehicle_spec(ident: str, start: tuple[float, float], goal: tuple[float, float],
                 speed_kmh: float) -> str:
    return (f'\n[[vehicles]]\nid = "{ident}"\nstart = [{start[0]}, {start[1]}]\n'
            f"goal = [{goal[0]}, {goal[1]}]\nspeed_kmh = {speed_kmh}\nlane_change = false\n")


def run(path: Path, driver: LaneKeeper, max_time: float, out: Path | None = None,
        **kwargs) -> EpisodeResult:
    return run_episode(load_scenario(path), driver, max_time=max_time, out_dir=out, **kwargs)


def kinds(summary: dict) -> list[tuple[str, str]]:
    return [(e["kind"], e.get("marking", "")) for e in summary["events"]]


# -- collisions -------------------------------------------------------------------------------
def test_driving_into_a_stopped_car_is_one_collision(tmp_path: Path) -> None:
    # A car creeping at 0.1 km/h at x = 60; the ego comes at 8 m/s and drives on through it
    # (moved mode, SUMO only warns): ~1.2 s of overlap, reported by SUMO at many steps.
    path = scenario_file(tmp_path, "ml_acc", ego_spec((20.0, -5.25), (390.0, -5.25), 8.0),
                         vehicle_spec("stopped", (60.0, -5.25), (390.0, -5.25), 0.1))
    result = run(path, LaneKeeper(8.0, lambda o: -5.25), 8.0, out=tmp_path / "out",
                 stop_on_collision=False)
    s = result.summary
    assert s["collisions"] == 1, s["events"]
    ev = next(e for e in s["events"] if e["kind"] == "collision")
    assert ev["other"] == "stopped" and ev["sources"] == ["geometry", "sumo"]
    steps = pd.read_parquet(tmp_path / "out" / "steps.parquet")
    touching = steps[steps["contacts"] == "stopped"]
    assert len(touching) > 15  # many steps of contact ...
    assert ev["t"] == pytest.approx(touching["t"].iloc[0], abs=DT)  # ... one event
    assert (steps["sumo_collision"] == "stopped").sum() > 5
    assert json.loads((tmp_path / "out" / "summary.json").read_text())["collisions"] == 1


def test_collision_ends_the_episode_and_counts_once(tmp_path: Path) -> None:
    path = scenario_file(tmp_path, "ml_acc", ego_spec((20.0, -5.25), (390.0, -5.25), 8.0),
                         vehicle_spec("stopped", (60.0, -5.25), (390.0, -5.25), 0.1))
    s = run(path, LaneKeeper(8.0, lambda o: -5.25), 8.0).summary
    assert s["end_reason"] == "collision" and s["collisions"] == 1


def test_a_contact_sumo_misses_still_ends_the_episode(tmp_path: Path,
                                                     monkeypatch: pytest.MonkeyPatch) -> None:
    # SUMO checks collisions per lane (and not in junctions): stand in for a contact it misses.
    monkeypatch.setattr("udmc_sumo.experiments.episode._ego_collisions", lambda api, t: [])
    path = scenario_file(tmp_path, "ml_acc", ego_spec((20.0, -5.25), (390.0, -5.25), 8.0),
                         vehicle_spec("stopped", (60.0, -5.25), (390.0, -5.25), 0.1))
    s = run(path, LaneKeeper(8.0, lambda o: -5.25), 8.0).summary
    assert s["end_reason"] == "collision" and s["collisions"] == 1
    ev = next(e for e in s["events"] if e["kind"] == "collision")
    assert ev["other"] == "stopped"
    assert s["sim_time_s"] < 6.0  # ended at the contact, not at the time limit


# -- markings ---------------------------------------------------------------------------------
def test_wheels_over_the_solid_road_edge(tmp_path: Path) -> None:
    # Lane 0 of ml_acc is bounded by the solid road edge at y = -7; steer out to y = -8.2 for a
    # while, then back.
    path = scenario_file(tmp_path, "ml_acc", ego_spec((20.0, -5.25), (390.0, -5.25), 10.0))
    driver = LaneKeeper(10.0, lambda o: -8.2 if 1.0 <= o.time < 5.0 else -5.25)
    result = run(path, driver, 10.0)
    s = result.summary
    assert kinds(s) == [("marking", "road_edge"), ("off_road", "")], s["events"]
    edge = s["events"][0]
    assert edge["side"] == "right" and edge["lane"] == "-1_0"
    st = result.steps
    # y of the front-right wheel (the ego steers right: it leads)
    wheel_y = st["y"] + CAR.lf * np.sin(st["yaw"]) - 0.5 * CAR.width * np.cos(st["yaw"])
    first = int(np.flatnonzero(st["marking_over"] != "")[0])
    assert wheel_y.iloc[first] < -7.0 <= wheel_y.iloc[first - 1]  # flagged the step it crossed
    assert result.steps["off_road"].any() and (result.steps["y"] < -7.0).any()


def test_crossing_the_boundary_to_opposing_traffic(tmp_path: Path) -> None:
    path = scenario_file(tmp_path, "ml_acc", ego_spec((20.0, -1.75), (390.0, -1.75), 10.0))
    driver = LaneKeeper(10.0, lambda o: 1.75 if o.time >= 1.0 else -1.75)
    s = run(path, driver, 8.0).summary
    assert sorted(kinds(s)) == [("marking", "opposing"), ("wrong_way", "")], s["events"]
    assert s["rule_violations"] == 2


def test_clean_lane_change_over_the_broken_line(tmp_path: Path) -> None:
    path = scenario_file(tmp_path, "ml_acc", ego_spec((20.0, -5.25), (390.0, -5.25), 10.0))
    driver = LaneKeeper(10.0, lambda o: -1.75 if o.time >= 1.0 else -5.25)
    result = run(path, driver, 8.0)
    assert result.summary["rule_violations"] == 0, result.summary["events"]
    last = driver.seen[-1]
    assert abs(last.ego[1] + 1.75) < 0.2 and last.lane is not None
    assert last.lane.lane_id == "-1_1"  # it did change lanes
    assert (result.steps["home_lane"] == "-1_1").any()


def test_changing_lanes_over_a_solid_line(tmp_path: Path) -> None:
    # sig_inter's west arm: solid line between its two lanes over the last 30 m (x > -42).
    path = scenario_file(tmp_path, "sig_inter", ego_spec((-60.0, -5.25), (60.0, -5.25), 6.0))
    driver = LaneKeeper(6.0, lambda o: -1.75 if o.ego[0] > -38.0 else -5.25)
    s = run(path, driver, 7.0).summary
    assert kinds(s) == [("marking", "solid")], s["events"]


# -- red light --------------------------------------------------------------------------------
@pytest.mark.parametrize(("colour", "expected"), [("red", 1), ("green", 0)])
def test_running_a_red_light(tmp_path: Path, colour: str, expected: int) -> None:
    lights = f'\n[[lights]]\njunction = "ego"\nphases = [["{colour}", 60]]\n'
    path = scenario_file(tmp_path, "sig_inter",
                         ego_spec((-60.0, -5.25), (60.0, -5.25), 8.0), lights)
    result = run(path, LaneKeeper(8.0, lambda o: -5.25), 8.0)
    s = result.summary
    assert s["rule_violations_by_kind"]["red_light"] == expected, s["events"]
    assert s["rule_violations"] == expected
    assert (result.steps["x"] > 0.0).any()  # it did cross the junction
    if expected:
        ev = next(e for e in s["events"] if e["kind"] == "red_light")
        assert ev["other"] == "100" and ev["lane"] == "-3#1_0"
        row = result.steps[result.steps["red_light"]].iloc[0]
        front = row["x"] + 0.5 * CAR.length
        assert -12.0 <= front < -12.0 + 8.0 * DT + 1e-6  # just past the stop line


# -- impolite ---------------------------------------------------------------------------------
def _cut_in(tmp_path: Path, follower_speed_kmh: float, trigger_gap: float):
    # Ego in the left lane at 8 m/s; a follower in the right lane behind it. The ego moves over
    # once the follower's centre is within trigger_gap behind its own.
    path = scenario_file(tmp_path, "ml_acc", ego_spec((60.0, -1.75), (390.0, -1.75), 8.0),
                         vehicle_spec("follower", (20.0, -5.25), (390.0, -5.25),
                                      follower_speed_kmh))
    state = {"go": False}

    def target(o: Observation) -> float:
        for a in o.vehicles():
            if a.id == "follower" and 0.0 < o.ego[0] - a.pose[0] <= trigger_gap:
                state["go"] = True
        return -5.25 if state["go"] else -1.75

    driver = LaneKeeper(8.0, target)
    return run(path, driver, 14.0), state["go"]


def test_cutting_in_front_of_a_follower_is_impolite(tmp_path: Path) -> None:
    result, moved_over = _cut_in(tmp_path, 43.2, 14.0)
    s = result.summary
    assert moved_over
    assert s["impolite"] == 1, s["events"]
    ev = next(e for e in s["events"] if e["kind"] == "impolite")
    assert ev["other"] == "follower" and ev["peak_decel_mps2"] > 3.0
    assert s["collisions"] == 0 and s["rule_violations"] == 0


def test_lane_change_far_ahead_of_a_follower_is_polite(tmp_path: Path) -> None:
    # The follower drives as fast as the ego and the gap is ~40 m: no need to brake.
    result, moved_over = _cut_in(tmp_path, 28.8, 45.0)
    assert moved_over
    assert result.summary["impolite"] == 0, result.summary["events"]


# -- TTC --------------------------------------------------------------------------------------
def test_following_a_slower_leader_at_a_known_ttc(tmp_path: Path) -> None:
    # Leader at 5 m/s 40 m ahead, ego at 10 m/s: the gap closes at ~5 m/s (the leader's own
    # speed varies a little: SUMO's driver imperfection), TTC = gap / closing speed.
    path = scenario_file(tmp_path, "ml_acc", ego_spec((20.0, -5.25), (390.0, -5.25), 10.0),
                         vehicle_spec("leader", (65.0, -5.25), (390.0, -5.25), 18.0))
    driver = LaneKeeper(10.0, lambda o: -5.25)
    result = run(path, driver, 7.0)
    steps = result.steps.set_index("step")
    expected = []
    for o in driver.seen:
        lead = next(a for a in o.vehicles() if a.id == "leader")
        gap = (lead.pose[0] - 0.5 * lead.length) - (o.ego[0] + 0.5 * CAR.length)
        expected.append((o.step, gap, gap / (o.ego[3] - lead.speed)))
    exp = pd.DataFrame(expected, columns=["step", "gap", "ttc"]).set_index("step")
    got = steps.loc[exp.index]
    assert (got["leader_id"] == "leader").all()
    assert np.allclose(got["leader_gap_m"], exp["gap"], atol=1e-3)
    assert np.allclose(got["ttc_s"], exp["ttc"], rtol=1e-3)
    s = result.summary
    assert s["ttc_valid_fraction"] == pytest.approx(1.0)
    n_alarm = int((exp["ttc"] < 1.5).sum())
    assert n_alarm > 5  # the run ends close behind the leader
    assert s["ttc_alarm_s"] == pytest.approx(n_alarm * DT)
    assert s["ttc_min_s"] == pytest.approx(exp["ttc"].min(), rel=1e-3)


# -- the summary of a SUMO-driven run -----------------------------------------------------------
SUMMARY_KEYS = ("scenario", "driver", "seed", "version", "collisions", "rule_violations",
                "impolite", "ttc_alarm_s", "ttc_valid_fraction", "travel_time_s",
                "reached_goal", "route_length_m", "end_reason", "step_ms_mean", "step_ms_std",
                "step_ms_p50", "step_ms_p99", "step_ms_max", "solver_failures", "jerk_long_rms",
                "jerk_long_peak", "accel_lat_rms", "accel_lat_peak", "events")
STEP_COLUMNS = ("x", "y", "yaw", "vx", "a_cmd", "delta_cmd", "ttc_s", "leader_gap_m",
                "nearest_vehicle_m", "clearance_vehicle_m", "marking_over", "contacts",
                "ax_body", "ay_body", "jerk_long", "step_ms")


def test_sumo_driver_summary_has_every_metric(tmp_path: Path) -> None:
    run_episode(load_scenario("ml_acc"), make_driver("sumo"), out_dir=tmp_path, max_time=4.0)
    summary = json.loads((tmp_path / "summary.json").read_text(),
                         parse_constant=lambda c: pytest.fail(f"not strict JSON: {c}"))
    missing = [k for k in SUMMARY_KEYS if k not in summary]
    assert not missing
    assert summary["metric_steps"] == summary["steps"] > 0
    steps = pd.read_parquet(tmp_path / "steps.parquet")
    assert not [c for c in STEP_COLUMNS if c not in steps.columns]
