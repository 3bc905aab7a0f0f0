"""Runs say what produced them: variant labels, the udmc presets, the provenance in
summary.json; the paper preset on every built-in scenario."""

from __future__ import annotations

import hashlib
import json
from pathlib import Path

import pytest

from udmc_sumo.cli import _parser
from udmc_sumo.cli.driver_options import driver_options
from udmc_sumo.control.rules.right_of_way import RightOfWayConfig
from udmc_sumo.control.rules.switches import RulesConfig
from udmc_sumo.drivers import make_driver
from udmc_sumo.drivers.variants import plain, resolved_options, variant_label
from udmc_sumo.experiments.episode import run_episode
from udmc_sumo.scenario import load_scenario

BUILTIN = ["ml_acc", "roundabout", "sig_inter", "mix_t_u"]


@pytest.mark.parametrize(("options", "label"), [
    ({}, "udmc"),
    ({"preset": "tuned"}, "udmc"),
    ({"preset": "paper"}, "udmc[paper]"),
    ({"use_ttc": False, "predictor": "cv"}, "udmc[no_ttc,predictor=cv]"),
    ({"predictor": "none", "preset": "paper"}, "udmc[paper,no_prediction]"),
    ({"right_of_way": None, "vehicle_shape": "double-circle", "uncertainty_aware": True},
     "udmc[no_yield,uncertainty_aware,vehicle_shape=double-circle]"),
])
def test_variant_label(options: dict, label: str) -> None:
    assert variant_label("udmc", options) == label


def test_command_line_options_give_the_label() -> None:
    args = _parser().parse_args(["run", "ml_acc", "--driver", "udmc", "--preset", "paper",
                                 "--no-ttc", "--predictor", "cv"])
    assert variant_label(args.driver, driver_options(args)) == "udmc[paper,no_ttc,predictor=cv]"


def test_telling_the_observation_noise_switches_agent_tracking_on() -> None:
    def options(*flags: str) -> dict:
        return driver_options(_parser().parse_args(["run", "ml_acc", "--driver", "udmc", *flags]))

    assert "track_agents" not in options()
    assert options("--track-agents") == {"track_agents": True}
    told = options("--agent-position-sd", "0.3", "--agent-latency-steps", "2")
    assert told == {"track_agents": True, "agent_position_sd": 0.3, "agent_latency_steps": 2}
    assert variant_label("udmc", told) == \
        "udmc[agent_latency_steps=2,agent_position_sd=0.3,track_agents]"
    driver = make_driver("udmc", **told)
    assert driver.config.track_agents and driver.config.agent_latency_steps == 2  # type: ignore[attr-defined]


def test_paper_preset_switches_every_rule_off_and_options_still_apply() -> None:
    paper = make_driver("udmc", preset="paper")
    assert paper.config.rules == RulesConfig.paper()  # type: ignore[attr-defined]
    assert make_driver("udmc").config.rules == RulesConfig()  # type: ignore[attr-defined]
    with_yield = make_driver("udmc", preset="paper", right_of_way=RightOfWayConfig())
    assert with_yield.config.rules.right_of_way == RightOfWayConfig()  # type: ignore[attr-defined]
    assert with_yield.config.rules.red_light_stop is False  # type: ignore[attr-defined]
    with pytest.raises(ValueError, match="unknown preset 'fast'"):
        make_driver("udmc", preset="fast")
    with pytest.raises(ValueError, match="driver 'fsm'"):
        make_driver("fsm", preset="paper")


def test_resolved_options_are_plain_json() -> None:
    opts = resolved_options(make_driver("udmc", preset="paper", use_ttc=False))
    assert json.loads(json.dumps(opts)) == opts
    assert opts["preset"] == "paper" and opts["ocp"]["use_ttc"] is False
    assert opts["rules"]["bumper_ttc"] is False and opts["rules"]["right_of_way"] is None
    assert resolved_options(make_driver("sumo")) == {}
    assert plain((1, float("inf"))) == [1, "inf"]


def test_summary_records_variant_options_version_and_hashes(tmp_path: Path) -> None:
    scenario = load_scenario("ml_acc")
    run_episode(scenario, make_driver("fsm", lane_change=False), out_dir=tmp_path / "run",
                max_time=0.5)
    s = json.loads((tmp_path / "run" / "summary.json").read_text())
    assert s["variant"] == "fsm[no_lane_change]"
    assert s["driver_options"]["lane_change"] is False
    assert s["driver_options"]["gap"]["time_gap"] == 1.5
    assert s["version"]
    assert s["scenario_sha256"] == hashlib.sha256(scenario.source.read_bytes()).hexdigest()
    assert s["network_sha256"] == hashlib.sha256(scenario.network.read_bytes()).hexdigest()


@pytest.mark.slow
@pytest.mark.parametrize("name", BUILTIN)
def test_paper_preset_runs_every_builtin_scenario(name: str) -> None:
    # Its outcomes are the paper's method's, rules off: it may collide (ml_acc, mix_t_u do at
    # the default seed); it must run, solve, and say what it was.
    s = run_episode(load_scenario(name), make_driver("udmc", preset="paper"),
                    max_time=12.0).summary
    assert s["end_reason"] in ("goal", "collision", "time_limit"), s.get("error")
    assert s["variant"] == "udmc[paper]"
    assert s["driver_options"]["rules"] == plain(RulesConfig.paper())
    assert s["solver_failures"] <= 0.02 * s["steps"]
