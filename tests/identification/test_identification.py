"""Identification: recovers known parameters from a noisy synthetic log, the plant's (not the
controller's) from a closed-loop run with a wrong model, and refuses a bad log in one line."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from udmc_sumo.cli import main
from udmc_sumo.identification.drive_log import DriveLogError, read_drive_log
from udmc_sumo.identification.fit import FitConfig, identify
from udmc_sumo.sim.plant import params_dict
from udmc_sumo.vehicle import VehicleParams, step_numpy

TRUE = VehicleParams(kf=-80000.0, kr=-115000.0, lf=1.15, lr=1.74, m=1450.0, iz=2150.0)
DT = 0.05
NOISE = np.array([0.01, 0.01, 0.002, 0.01, 0.002, 0.001])
"""Measurement noise (standard deviation) of x, y, yaw, vx, vy, omega [m, rad, m/s, rad/s]."""


def _synthetic_csv(path: Path, n: int = 1200) -> Path:
    """A drive of the TRUE car under weaving steering and varying speed, noisy states."""
    rng = np.random.default_rng(0)
    t = np.arange(n) * DT
    a = 0.8 * np.sin(0.3 * t) + 0.3 * np.sin(1.1 * t)
    delta = 0.08 * np.sin(0.7 * t) + 0.04 * np.sin(1.9 * t + 1.0)
    s = np.zeros((n, 6))
    s[0] = [0.0, 0.0, 0.0, 6.0, 0.0, 0.0]
    for i in range(n - 1):
        s[i + 1] = step_numpy(s[i], np.array([a[i], delta[i]]), TRUE, DT)
    meas = s + rng.normal(size=s.shape) * NOISE
    meas[:, 2] = np.remainder(meas[:, 2] + np.pi, 2 * np.pi) - np.pi  # a log's wrapped yaw
    pd.DataFrame({"time": t, "x": meas[:, 0], "y": meas[:, 1], "yaw": meas[:, 2],
                  "vx": meas[:, 3], "vy": meas[:, 4], "yaw_rate": meas[:, 5],
                  "acceleration": a, "steering": delta}).to_csv(path, index=False)
    return path


@pytest.mark.parametrize("horizon", [1, 10])
def test_synthetic_log_gives_every_parameter_within_5_percent(tmp_path: Path,
                                                              horizon: int) -> None:
    log_file = _synthetic_csv(tmp_path / "drive.csv")
    out = tmp_path / "fit.json"
    code = main(["identify", str(log_file), "--json", str(out), "--mass", str(TRUE.m),
                 "--multi-step", str(horizon), "--figure", str(tmp_path / "fig.png")])
    assert code == 0
    got = json.loads(out.read_text())
    assert got["fit"]["success"] and got["fit"]["horizon"] == horizon
    for name, value in params_dict(TRUE).items():
        assert got["params"][name] == pytest.approx(value, rel=0.05), name
    # the initial guess (the controller's Table I) is far off: the fit did the work
    assert got["fit"]["rmse_test"]["vy"] < 0.5 * got["fit"]["rmse_test_initial"]["vy"]
    assert got["params"]["lf"] + got["params"]["lr"] == pytest.approx(TRUE.lf + TRUE.lr)
    assert (tmp_path / "fig.png").stat().st_size > 0


def test_without_the_mass_the_fit_is_one_of_a_scaled_family(tmp_path: Path) -> None:
    drive = read_drive_log(_synthetic_csv(tmp_path / "drive.csv"))
    r = identify(drive, FitConfig())
    ratios = [getattr(r.params, k) / getattr(TRUE, k) for k in ("kf", "kr", "m", "iz")]
    assert max(ratios) / min(ratios) == pytest.approx(1.0, abs=0.05)
    assert r.params.lf == pytest.approx(TRUE.lf, rel=0.02)
    assert r.notes


@pytest.mark.slow  # a closed-loop SUMO run
def test_closed_loop_log_gives_the_plants_parameters_not_the_controllers(
        tmp_path: Path) -> None:
    """mix_t_u (a T-junction turn and a U-turn): the first 30 s, 70 % of it fitted."""
    from udmc_sumo.drivers import make_driver
    from udmc_sumo.experiments.episode import run_episode
    from udmc_sumo.scenario import load_scenario
    from udmc_sumo.sim.plant import PlantConfig

    run = tmp_path / "run"
    result = run_episode(load_scenario("mix_t_u"), make_driver("udmc"), out_dir=run,
                         max_time=30.0, plant=PlantConfig(model_error=0.2))
    assert result.summary["plant"]["config"]["model_error"] == 0.2
    plant = result.summary["plant"]["params"]
    assert result.steps["a_applied"].notna().sum() >= len(result.steps) - 1
    out = tmp_path / "fit.json"
    assert main(["identify", str(run / "steps.parquet"), "--mass", str(plant["m"]),
                 "--json", str(out), "--no-figure"]) == 0
    got = json.loads(out.read_text())["params"]
    controller = params_dict(VehicleParams())
    for name, value in plant.items():
        if name == "m":
            continue  # given
        assert got[name] == pytest.approx(value, rel=0.05), name
        assert abs(got[name] - value) < abs(got[name] - controller[name]), name


def test_a_lagged_plants_log_is_fitted_with_the_applied_control(tmp_path: Path) -> None:
    """A log as the episode writes it: a_cmd/delta_cmd commanded, a_applied/delta_applied
    after the plant's 0.2 s lag. Fitting the commanded control would blame the tyres."""
    from udmc_sumo.sim.plant import Plant, PlantConfig

    plant = Plant(PlantConfig(actuator_lag_s=0.2), TRUE, DT)
    n = 900
    t = np.arange(n) * DT
    cmd = np.column_stack([0.8 * np.sin(0.3 * t), 0.1 * np.sign(np.sin(0.6 * t))])
    s, applied = np.zeros((n, 6)), np.zeros((n, 2))
    s[0] = [0.0, 0.0, 0.0, 7.0, 0.0, 0.0]
    for i in range(n - 1):
        s[i + 1] = plant.step(s[i], cmd[i])
        applied[i] = plant.applied
    applied[-1] = np.nan  # the last row has no step after it, as in steps.parquet
    log_file = tmp_path / "steps.parquet"
    pd.DataFrame({"t": t, **{c: s[:, i] for i, c in enumerate(("x", "y", "yaw", "vx", "vy",
                                                                 "omega"))},
                  "accel": np.gradient(s[:, 3], DT), "a_cmd": cmd[:, 0],
                  "delta_cmd": cmd[:, 1], "a_applied": applied[:, 0],
                  "delta_applied": applied[:, 1]}).to_parquet(log_file)
    drive = read_drive_log(log_file)
    assert drive.columns["a"] == "a_applied" and drive.columns["delta"] == "delta_applied"
    r = identify(drive, FitConfig(mass=TRUE.m))
    for name, value in params_dict(TRUE).items():
        assert params_dict(r.params)[name] == pytest.approx(value, rel=0.01), name


def _bad_logs(tmp_path: Path) -> dict[str, Path]:
    short = tmp_path / "short.csv"
    pd.DataFrame({c: [0.0, 1.0] for c in ("t", "x", "y", "yaw", "vx", "vy", "omega", "a",
                                          "delta")}).to_csv(short, index=False)
    no_steer = tmp_path / "no_steer.csv"
    pd.DataFrame({c: np.arange(60.0) for c in ("t", "x", "y", "yaw", "vx", "vy", "omega",
                                               "a")}).to_csv(no_steer, index=False)
    garbage = tmp_path / "steps.parquet"
    garbage.write_bytes(b"not a parquet file\n")
    text = tmp_path / "text.csv"
    text.write_text("t,x,y,yaw,vx,vy,omega,a,delta\n" + "a,b,c,d,e,f,g,h,i\n" * 60)
    backwards = tmp_path / "backwards.csv"
    pd.DataFrame({c: -np.arange(60.0) for c in ("t", "x", "y", "yaw", "vx", "vy", "omega",
                                                "a", "delta")}).to_csv(backwards, index=False)
    standstill = tmp_path / "standstill.csv"
    cols = {c: np.zeros(100) for c in ("x", "y", "yaw", "vx", "vy", "omega", "a", "delta")}
    pd.DataFrame({"t": np.arange(100) * DT, **cols}).to_csv(standstill, index=False)
    return {"missing": tmp_path / "nope.parquet", "short": short, "no_steer": no_steer,
            "garbage": garbage, "text": text, "backwards": backwards,
            "standstill": standstill}


@pytest.mark.parametrize("case", ["missing", "short", "no_steer", "garbage", "text",
                                  "backwards", "standstill"])
def test_bad_log_is_one_line_exit_2(tmp_path: Path, case: str,
                                    capsys: pytest.CaptureFixture[str]) -> None:
    path = _bad_logs(tmp_path)[case]
    assert main(["identify", str(path), "--no-figure"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and str(path) in err[0], err


def test_drive_log_error_is_a_value_error() -> None:
    assert issubclass(DriveLogError, ValueError)


@pytest.mark.parametrize("kwargs", [{"wheelbase": 0.0}, {"horizon": 0},
                                    {"mass_range": (2000.0, 1000.0)},
                                    {"axle_share": (0.1, 0.3)}, {"test_fraction": 1.0}])
def test_bad_fit_configuration_is_named(kwargs: dict[str, object]) -> None:
    with pytest.raises(ValueError, match="FitConfig." + next(iter(kwargs))):
        FitConfig(**kwargs)  # type: ignore[arg-type]
