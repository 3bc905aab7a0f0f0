"""The scene log against SUMO's own record (FCD output), and its files on every way a run ends."""

from __future__ import annotations

import json
import math
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from udmc_testing import Exploding

from udmc_sumo.drivers import make_driver
from udmc_sumo.experiments.episode import run_episode
from udmc_sumo.scenario import load_scenario
from udmc_sumo.sim.session import SessionConfig, clashing_options


def _fcd(path: Path) -> dict[float, list[ET.Element]]:
    return {round(float(ts.get("time")), 4): list(ts)
            for ts in ET.parse(path).getroot().iter("timestep")}


@pytest.mark.slow
def test_agents_match_sumo_fcd_output_at_sampled_steps(tmp_path: Path) -> None:
    fcd_file = tmp_path / "fcd.xml"
    out = tmp_path / "run"
    result = run_episode(load_scenario("mix_t_u"), make_driver("sumo"), out_dir=out,
                         max_time=12.0, sumo_args=("--fcd-output", str(fcd_file)))
    agents = pd.read_parquet(out / "agents.parquet")
    scene = json.loads((out / "scene.json").read_text())
    fcd = _fcd(fcd_file)
    n = result.summary["steps"]
    assert sorted(agents["step"].unique()) == list(range(n))
    assert list(agents.columns) == ["step", "t", "id", "kind", "x", "y", "yaw", "speed",
                                    "length", "width", "lane"]
    checked_persons = 0
    for step in (1, n // 3, n // 2, n - 1):
        rows = agents[agents["step"] == step].set_index("id")
        stamp = round(scene["sumo_t0"] + (step - 1) * scene["dt"], 4)
        sumo = {e.get("id"): e for e in fcd[stamp]}
        assert set(rows.index) == set(sumo), f"step {step}"
        for ident, e in sumo.items():
            row = rows.loc[ident]
            assert row["kind"] == ("ego" if ident == "ego" else e.tag)
            # FCD gives the front bumper with 2 decimals; the log the centre.
            fx = row["x"] + 0.5 * row["length"] * math.cos(row["yaw"])
            fy = row["y"] + 0.5 * row["length"] * math.sin(row["yaw"])
            assert fx == pytest.approx(float(e.get("x")), abs=0.011), (step, ident)
            assert fy == pytest.approx(float(e.get("y")), abs=0.011), (step, ident)
            assert row["speed"] == pytest.approx(float(e.get("speed")), abs=0.011)
            checked_persons += e.tag == "person"
    assert checked_persons > 0, "the sampled steps should include pedestrians"


@pytest.mark.slow
def test_udmc_plans_and_predictions_per_step(tmp_path: Path) -> None:
    result = run_episode(load_scenario("mix_t_u"), make_driver("udmc"), out_dir=tmp_path,
                         max_time=3.0)
    with np.load(tmp_path / "plans.npz") as z:
        plans = {k: z[k] for k in z.files}
    n = result.summary["steps"]
    assert plans["step"].tolist() == list(range(n))
    assert plans["planned"].shape[0] == n and plans["planned"].shape[2] == 6
    assert np.isfinite(plans["planned"]).all()
    # The plan starts at the ego's state of its step.
    np.testing.assert_allclose(plans["planned"][:, 0, :2], result.steps[["x", "y"]], atol=1e-3)
    agents = pd.read_parquet(tmp_path / "agents.parquet")
    ids = {i for i in plans["pred_ids"].ravel() if i}
    assert ids and ids <= set(agents["id"])
    steps = result.steps
    for col in ("solver_status", "solver_solve_ms", "solver_prep_ms", "solver_fallback"):
        assert steps[col].notna().all(), col
    assert (steps["solver_solve_ms"] > 0).all()


@pytest.mark.slow
def test_scene_written_when_the_driver_fails_and_absent_when_off(tmp_path: Path) -> None:
    with pytest.raises(RuntimeError, match="boom"):
        run_episode(load_scenario("ml_acc"), Exploding(lambda t: (0.5, 0.0)),
                    out_dir=tmp_path / "failed")
    agents = pd.read_parquet(tmp_path / "failed" / "agents.parquet")
    assert sorted(agents["step"].unique()) == list(range(10))
    assert not list((tmp_path / "failed").glob(".*part*"))
    run_episode(load_scenario("ml_acc"), make_driver("sumo"), out_dir=tmp_path / "off",
                max_time=0.5, log_scene=False)
    assert (tmp_path / "off" / "summary.json").is_file()
    assert not (tmp_path / "off" / "agents.parquet").exists()


@pytest.mark.parametrize("args", [("--seed", "3"), ("-n", "x.net.xml"), ("--log=x.log",),
                                  ("--step-length", "0.1"), ("-c", "a.sumocfg")])
def test_session_refuses_options_it_sets_itself(args: tuple[str, ...]) -> None:
    assert clashing_options(args) == [args[0]]
    with pytest.raises(ValueError, match="set by the session"):
        SessionConfig(net_file=Path("x.net.xml"), extra_args=args)


def test_session_takes_other_sumo_options() -> None:
    args = ("--fcd-output", "fcd.xml", "--device.ssm.probability", "1")
    config = SessionConfig(net_file=Path("x.net.xml"), extra_args=args)
    assert config.sumo_args()[-4:] == list(args)
    assert clashing_options(args) == []
