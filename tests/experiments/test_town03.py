"""The paper's four scenarios on CARLA's Town03, driven by SUMO's own driver to their goals."""

from __future__ import annotations

import pytest

from udmc_sumo.drivers import make_driver
from udmc_sumo.experiments.episode import run_episode
from udmc_sumo.resources import data_dirs
from udmc_sumo.scenario import load_scenario

TOWN03 = next((d / "carla" / "Town03.xodr" for d in data_dirs()
               if (d / "carla" / "Town03.xodr").is_file()), None)
pytestmark = [
    pytest.mark.slow,  # closed-loop SUMO runs
    pytest.mark.skipif(TOWN03 is None, reason="CARLA Town03.xodr not found in "
                       "../shared/data/carla or $UDMC_SUMO_DATA/carla"),
]


@pytest.mark.parametrize("name", ["town03_ml_acc", "town03_roundabout", "town03_sig_inter",
                                  "town03_mix_t_u"])
def test_town03_scenario_reaches_its_goal_with_sumo_driver(name: str) -> None:
    scenario = load_scenario(name)
    result = run_episode(scenario, make_driver("sumo"))
    s = result.summary
    assert s["end_reason"] == "goal", s
    assert s["collisions_sumo"] == 0
    # The paper's points lie on (or within a few metres of) a lane the route can use.
    assert s["start_offset_m"] < 0.5
    assert s["goal_offset_m"] < 5.0
    assert 50.0 < s["route_length_m"] < 450.0


def test_sig_inter_waits_for_green_at_the_first_light() -> None:
    result = run_episode(load_scenario("town03_sig_inter"), make_driver("sumo"))
    steps = result.steps
    red = steps[steps["tls_state"] == "red"]
    assert not red.empty and red["t"].max() < 4.5 + 1e-6  # the ego's light turns at 4.5 s
    # While red, the ego never passes its stop line.
    assert (red["tls_distance_m"] > 0).all()
