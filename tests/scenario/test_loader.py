"""Scenario files: every built-in one loads, and bad files fail with one precise line."""

from __future__ import annotations

import math
from pathlib import Path

import pytest
from udmc_testing import MINIMAL_SCENARIO as GOOD

from udmc_sumo.scenario import ScenarioError, builtin_scenarios, load_scenario


def write(tmp_path: Path, text: str) -> Path:
    p = tmp_path / "case.toml"
    p.write_text(text)
    return p


def test_builtin_scenarios_are_all_there() -> None:
    names = set(builtin_scenarios())
    assert {"ml_acc", "roundabout", "sig_inter", "mix_t_u", "town03_ml_acc",
            "town03_roundabout", "town03_sig_inter", "town03_mix_t_u"} <= names


@pytest.mark.parametrize("name", ["ml_acc", "roundabout", "sig_inter", "mix_t_u"])
def test_builtin_scenarios_load(name: str) -> None:
    s = load_scenario(name)
    assert s.network.is_file() and s.target_speed > 0 and s.duration > 0


def test_good_file_loads_with_units_converted(tmp_path: Path) -> None:
    s = load_scenario(write(tmp_path, GOOD))
    assert s.target_speed == pytest.approx(10.0)
    assert s.ego.start.x == 10.0 and s.ego.start_heading is None


def test_traffic_pedestrians_are_read_and_default_to_none(tmp_path: Path) -> None:
    assert load_scenario(write(tmp_path, GOOD)).traffic.pedestrians == 0
    s = load_scenario(write(tmp_path, GOOD + "\n[traffic]\ncount = 3\npedestrians = 5\n"))
    assert (s.traffic.count, s.traffic.pedestrians) == (3, 5)


def test_carla_frame_flips_y_and_heading(tmp_path: Path) -> None:
    text = (GOOD.replace("duration_s = 20", 'duration_s = 20\nframe = "carla"')
            .replace("start = [10.0, -1.75]", "start = [10.0, -1.75]\nstart_heading_deg = 30"))
    s = load_scenario(write(tmp_path, text))
    m = s.in_map_frame((100.0, 50.0))
    assert (m.ego.start.x, m.ego.start.y) == pytest.approx((110.0, 51.75))
    assert m.ego.start_heading == pytest.approx(-math.radians(30))


@pytest.mark.parametrize(("edit", "message"), [
    (lambda t: t.replace('duration_s = 20\n', ''), r"case.toml: duration_s: missing required"),
    (lambda t: t.replace('target_speed_kmh = 36', 'target_speed_kmh = "fast"'),
     r"case.toml: target_speed_kmh: expected a number, got 'fast'"),
    (lambda t: t.replace('target_speed_kmh = 36', 'target_speed_kmh = -3'),
     r"target_speed_kmh: must be positive"),
    (lambda t: t.replace('network = "ml_acc"', 'network = "atlantis"'),
     r"case.toml: network: unknown network 'atlantis'"),
    (lambda t: t.replace('network = "ml_acc"', 'network = "maps/none.xodr"'),
     r"case.toml: network: file 'maps/none.xodr' not found"),
    (lambda t: t.replace('goal = [200.0, -1.75]', 'goal = "north"'),
     r"case.toml: ego.goal: expected \[x, y\] numbers, got 'north'"),
    (lambda t: "colour = 'red'\n" + t, r"case.toml: colour: unknown field"),
    (lambda t: t + "\ncolour = 'red'\n", r"case.toml: ego.colour: unknown field"),
    (lambda t: t + '\n[[lights]]\nphases = [["purple", 3]]\n',
     r"case.toml: lights\[0\].phases\[0\]: expected \[state, duration_s\]"),
    (lambda t: t + '\n[traffic]\ncount = 3\nspawn_distance_m = [50, 10]\n',
     r"traffic.spawn_distance_m: expected \[min, max\]"),
    (lambda t: t + '\n[[vehicles]]\nid="a"\nstart=[0,0]\ngoal=[1,1]\nspeed_kmh=10\n'
                   '[[vehicles]]\nid="a"\nstart=[0,0]\ngoal=[1,1]\nspeed_kmh=10\n',
     r"vehicles\[1\].id: duplicate id 'a'"),
    (lambda t: t.replace("[ego]", "[ego]\nstart_speed_kmh = true"),
     r"ego.start_speed_kmh: expected a number, got True"),
    (lambda t: "not = [valid", r"case.toml: not valid TOML"),
])
def test_bad_files_fail_with_one_line_naming_file_and_field(tmp_path: Path, edit, message) -> None:
    with pytest.raises(ScenarioError, match=message) as info:
        load_scenario(write(tmp_path, edit(GOOD)))
    assert "\n" not in str(info.value)


def test_unknown_scenario_name_lists_builtins() -> None:
    with pytest.raises(ScenarioError, match=r"unknown scenario 'nope'.*ml_acc"):
        load_scenario("nope")
