"""Scenario values outside their stated ranges fail at load, one line naming file and field
(issue 10: each of these once reached SUMO or Python and came back as exit 1)."""

from __future__ import annotations

from pathlib import Path

import pytest
from udmc_testing import MINIMAL_SCENARIO as GOOD

from udmc_sumo.scenario import ScenarioError, load_scenario

VEHICLE = '\n[[vehicles]]\nid = "{id}"\nstart = [60, -1.75]\ngoal = [300, -1.75]\nspeed_kmh = 20\n'
PEDESTRIAN = '\n[[pedestrians]]\nid = "p"\nstart = [{x}, 3]\ngoal = [10, 3]\n'
LIGHT = '\n[[lights]]\nphases = [["red", {d}], ["green", 60]]\n'


def write(tmp_path: Path, text: str | bytes, name: str = "case.toml") -> Path:
    p = tmp_path / name
    if isinstance(text, bytes):
        p.write_bytes(text)
    else:
        p.write_text(text, encoding="utf-8")
    return p


@pytest.mark.parametrize(("text", "message"), [
    (GOOD.replace("duration_s = 20", "duration_s = 20\nseed = 2147483648"),
     r"case.toml: seed: must be in \[0, 2147483647\], got 2147483648"),
    (GOOD.replace("duration_s = 20", "duration_s = 20\nseed = -1"), r"case.toml: seed: must be"),
    (GOOD + VEHICLE.format(id="ego"), r"case.toml: vehicles\[0\].id: 'ego' is reserved"),
    (GOOD + VEHICLE.format(id="traffic_0"), r"vehicles\[0\].id: 'traffic_0' is reserved"),
    (GOOD + VEHICLE.format(id="   "), r"case.toml: vehicles\[0\].id: expected a non-blank"),
    (GOOD + VEHICLE.format(id="a b"), r"vehicles\[0\].id: 'a b' contains ' ', not allowed"),
    (GOOD + VEHICLE.format(id="p") + PEDESTRIAN.format(x=5),
     r"case.toml: pedestrians\[0\].id: duplicate id 'p'"),
    (GOOD + VEHICLE.format(id="a").replace("speed_kmh = 20", "speed_kmh = 20\ndepart_s = 1e300"),
     r"case.toml: vehicles\[0\].depart_s: must be in \[0, 86400\], got 1e\+300"),
    (GOOD + PEDESTRIAN.format(x="nan"),
     r"case.toml: pedestrians\[0\].start: expected finite \[x, y\] numbers, got \[nan, 3\]"),
    (GOOD + PEDESTRIAN.format(x="1e300"), r"pedestrians\[0\].start: coordinates beyond"),
    (GOOD.replace("target_speed_kmh = 36", "target_speed_kmh = 1e300"),
     r"case.toml: target_speed_kmh: must be in \(0, 200\], got 1e\+300"),
    (GOOD.replace("target_speed_kmh = 36", "target_speed_kmh = inf"),
     r"case.toml: target_speed_kmh: expected a finite number, got inf"),
    (GOOD.replace("[ego]", "[ego]\nstart_speed_kmh = 300"),
     r"case.toml: ego.start_speed_kmh: must be in \[0, 200\], got 300"),
    (GOOD + LIGHT.format(d="nan"), r"case.toml: lights\[0\].phases\[0\]: expected \[state"),
    (GOOD + LIGHT.format(d="inf"), r"case.toml: lights\[0\].phases\[0\]: .*duration <= 86400"),
    (GOOD + LIGHT.format(d="1e300"), r"case.toml: lights\[0\].phases\[0\]: expected"),
    (GOOD.replace('name = "t"', 'name = "   "'), r"case.toml: name: expected a non-blank"),
    (GOOD.replace('name = "t"', 'name = "../up"'), r"case.toml: name: .* no slashes"),
    (GOOD + '\n[traffic]\ncount = 10\nspawn_distance_m = [0, inf]\n',
     r"case.toml: traffic.spawn_distance_m: expected \[min, max\]"),
    (GOOD + '\n[traffic]\ncount = 100000\n', r"case.toml: traffic.count: must be in \[0, 1000\]"),
    (GOOD + '\n[traffic]\npedestrians = -1\n',
     r"case.toml: traffic.pedestrians: must be in \[0, 1000\], got -1"),
    (GOOD + '\n[traffic]\npedestrians = 2.5\n',
     r"case.toml: traffic.pedestrians: expected an integer, got 2.5"),
    (GOOD + '\n[traffic]\npedestrians = "five"\n',
     r"case.toml: traffic.pedestrians: expected an integer, got 'five'"),
    (GOOD + '\n[traffic]\npedestrians = true\n',
     r"case.toml: traffic.pedestrians: expected an integer, got True"),
    (GOOD.replace("[ego]", '"two\\nlines" = 1\n[ego]'),
     r"case.toml: two\\nlines: unknown field"),
    ("x = " + "[" * 5000 + "]" * 5000, r"case.toml: nested more than 8 deep"),
    ("x = " + "[" * 20 + "]" * 20, r"case.toml: x\[0\]\[0\].*: nested more than 8 deep"),
    (GOOD.replace('name = "t"', 'name = "café"').encode("latin-1"),
     r"case.toml: not UTF-8 text \(byte 0xe9 at offset \d+\); save the file as UTF-8"),
])
def test_out_of_range_values_are_one_line_errors(tmp_path: Path, text: str | bytes,
                                                 message: str) -> None:
    with pytest.raises(ScenarioError, match=message) as info:
        load_scenario(write(tmp_path, text))
    assert len(str(info.value).splitlines()) == 1


@pytest.mark.parametrize(("content", "message"), [
    ("", r"empty.xodr: not an XML file"),
    ("<html></html>", r"empty.xodr: not a OpenDRIVE file \(its root element is <html>\)"),
])
def test_broken_network_file_is_a_scenario_error(tmp_path: Path, content: str,
                                                 message: str) -> None:
    (tmp_path / "empty.xodr").write_text(content)
    scenario = write(tmp_path, GOOD.replace('network = "ml_acc"', 'network = "empty.xodr"'))
    with pytest.raises(ScenarioError, match="case.toml: network: .*" + message):
        load_scenario(scenario)
    with pytest.raises(ScenarioError, match=r"empty.xodr: --map: "):
        load_scenario(write(tmp_path, GOOD), network_override=tmp_path / "empty.xodr")


def test_in_range_values_still_load(tmp_path: Path) -> None:
    text = (GOOD.replace("duration_s = 20", "duration_s = 20\nseed = 2147483647")
            + VEHICLE.format(id="a-1.x") + LIGHT.format(d=86400))
    s = load_scenario(write(tmp_path, text))
    assert s.seed == 2**31 - 1 and s.vehicles[0].id == "a-1.x"
    assert s.lights[0].phases[0] == ("red", 86400.0)
