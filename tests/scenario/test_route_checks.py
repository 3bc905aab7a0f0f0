"""What a scenario means on its network is checked before SUMO starts, the same for every driver
(issue 10: start = goal "reached the goal in 0.00 s" with sumo and raised deep inside udmc)."""

from __future__ import annotations

import json
import signal
from pathlib import Path

import pytest

from udmc_sumo.drivers import make_driver
from udmc_sumo.experiments.episode import load_network, plan_route, run_episode
from udmc_sumo.scenario import ScenarioError, load_scenario

GOOD = """
name = "t"
network = "ml_acc"
target_speed_kmh = 36
duration_s = 20
[ego]
start = [20.0, -5.25]
goal = [200.0, -5.25]
"""


def scenario(tmp_path: Path, text: str):
    p = tmp_path / "case.toml"
    p.write_text(text)
    return load_scenario(p)


@pytest.mark.parametrize(("goal", "message"), [
    ("[20.0, -5.25]", r"case.toml: ego.goal: only 0.0 m from the start"),
    ("[21.0, -5.25]", r"case.toml: ego.goal: only 1.0 m from the start"),
])
def test_start_and_goal_must_be_apart(tmp_path: Path, goal: str, message: str) -> None:
    sc = scenario(tmp_path, GOOD.replace("goal = [200.0, -5.25]", f"goal = {goal}"))
    with pytest.raises(ScenarioError, match=message):
        plan_route(sc, load_network(sc))


@pytest.mark.slow
@pytest.mark.parametrize("driver", ["sumo", "udmc"])
def test_same_verdict_for_every_driver(tmp_path: Path, driver: str) -> None:
    sc = scenario(tmp_path, GOOD.replace("goal = [200.0, -5.25]", "goal = [20.0, -5.25]"))
    with pytest.raises(ScenarioError, match=r"ego.goal: only 0.0 m"):
        run_episode(sc, make_driver(driver), out_dir=tmp_path / "run")
    assert not (tmp_path / "run").exists()  # refused before anything was written


def test_start_speed_above_the_lane_limit(tmp_path: Path) -> None:
    sc = scenario(tmp_path, GOOD.replace("target_speed_kmh = 36", "target_speed_kmh = 150")
                  .replace("[ego]", "[ego]\nstart_speed_kmh = 150"))
    with pytest.raises(ScenarioError, match=r"case.toml: ego.start_speed_kmh: 150 km/h is above"):
        plan_route(sc, load_network(sc))


def test_scripted_vehicle_off_the_map_fails_before_sumo(tmp_path: Path, monkeypatch) -> None:
    import udmc_sumo.experiments.episode as episode

    def no_sumo(*_a, **_k):
        raise AssertionError("SUMO started for an invalid scenario")

    monkeypatch.setattr(episode, "SumoSession", no_sumo)
    sc = scenario(tmp_path, GOOD + '\n[[vehicles]]\nid = "a"\nstart = [60, -500]\n'
                                   'goal = [300, -5.25]\nspeed_kmh = 20\n')
    with pytest.raises(ScenarioError, match=r"case.toml: vehicles\[0\]"):
        run_episode(sc, make_driver("sumo"))


@pytest.mark.parametrize(("kwargs", "error", "message"), [
    ({"driver": "sumo"}, TypeError, r"driver must be a Driver \(e.g. make_driver\('sumo'\)"),
    ({"seed": -1}, ValueError, r"seed must be an integer in \[0, 2147483647\]"),
    ({"max_time": float("nan")}, ValueError, r"max_time must be a positive finite"),
])
def test_caller_mistakes_are_named_at_once(kwargs: dict, error: type, message: str) -> None:
    args = {"driver": make_driver("sumo"), **kwargs}
    with pytest.raises(error, match=message):
        run_episode(load_scenario("ml_acc"), args.pop("driver"), **args)
    with pytest.raises(TypeError, match=r"scenario must be a Scenario"):
        run_episode("ml_acc", make_driver("sumo"))  # type: ignore[arg-type]


@pytest.mark.slow
def test_unplaced_vehicles_are_a_warning_in_the_summary(tmp_path: Path) -> None:
    sc = scenario(tmp_path, GOOD + "\n[traffic]\ncount = 1000\n")
    result = run_episode(sc, make_driver("sumo"), out_dir=tmp_path / "run", max_time=0.2)
    summary = json.loads((tmp_path / "run" / "summary.json").read_text())
    assert any(w.startswith("placed ") and " of 1000 random vehicles" in w
               for w in summary["warnings"]), summary["warnings"]
    assert summary["warnings"] == result.summary["warnings"]
    # library use: the handlers the caller had are back
    assert signal.getsignal(signal.SIGINT) is signal.default_int_handler


def test_unknown_signal_fails_before_sumo(tmp_path: Path) -> None:
    sc = scenario(tmp_path, GOOD + '\n[[lights]]\njunction = "nowhere"\nphases = [["red", 3]]\n')
    with pytest.raises(ScenarioError, match=r"case.toml: lights\[0\].junction: no traffic light "
                                            r"'nowhere'"):
        run_episode(sc, make_driver("sumo"), out_dir=tmp_path / "run")
    assert not (tmp_path / "run").exists()
