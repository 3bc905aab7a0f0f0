"""The simulated vehicle: parameter draw, actuator lag, limits and rate limits."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from udmc_sumo.sim.plant import Plant, PlantConfig, draw_params
from udmc_sumo.vehicle import VehicleParams, step_numpy

DT = 0.05
STATE = np.array([1.0, 2.0, 0.3, 8.0, 0.1, 0.05])


def test_ideal_plant_is_the_controllers_model_bit_for_bit() -> None:
    p = VehicleParams()
    plant = Plant.build(PlantConfig(), p, DT, episode_seed=7)
    assert plant.params is p
    u = np.array([0.7, -0.04])
    assert np.array_equal(plant.step(STATE, u), step_numpy(STATE, u, p, DT))
    assert np.array_equal(plant.applied, u)


def test_drawn_parameters_stay_within_the_error_and_keep_the_wheelbase() -> None:
    nominal = VehicleParams()
    f = 0.2
    for seed in range(30):
        p = draw_params(nominal, f, seed)
        for name in ("kf", "kr", "lf", "lr", "m", "iz"):
            ratio = getattr(p, name) / getattr(nominal, name)
            assert 1 - f - 1e-12 <= ratio <= 1 + f + 1e-12, (name, seed, ratio)
        assert p.lf + p.lr == pytest.approx(nominal.lf + nominal.lr, abs=1e-12)
        assert p.kf < 0 and p.kr < 0
    assert draw_params(nominal, f, 3) == draw_params(nominal, f, 3)
    assert draw_params(nominal, f, 3) != draw_params(nominal, f, 4)
    # the configuration's own seed overrides the episode's
    a = Plant.build(PlantConfig(model_error=f, seed=5), nominal, DT, episode_seed=1).params
    assert a == draw_params(nominal, f, 5)


def test_first_order_lag_reaches_63_percent_after_one_time_constant() -> None:
    lag = 0.2
    plant = Plant(PlantConfig(actuator_lag_s=lag), VehicleParams(), DT)
    u = np.array([2.0, 0.1])
    for _ in range(round(lag / DT)):
        applied = plant.actuate(u)
    assert applied == pytest.approx(u * (1 - math.exp(-1)), rel=1e-9)
    for _ in range(200):
        applied = plant.actuate(u)
    assert applied == pytest.approx(u, rel=1e-6)


def test_limits_clip_the_applied_control() -> None:
    cfg = PlantConfig(accel_min=-4.0, accel_max=2.0, steer_max=0.3)
    plant = Plant(cfg, VehicleParams(), DT)
    assert list(plant.actuate(np.array([5.0, -0.9]))) == [2.0, -0.3]
    assert list(plant.actuate(np.array([-9.0, 0.9]))) == [-4.0, 0.3]
    assert list(plant.actuate(np.array([1.0, 0.1]))) == [1.0, 0.1]


def test_rate_limits_bound_the_change_per_step() -> None:
    cfg = PlantConfig(accel_rate_max=10.0, steer_rate_max=0.5)
    plant = Plant(cfg, VehicleParams(), DT)
    steps = [plant.actuate(np.array([3.0, -0.2])).copy() for _ in range(8)]
    assert steps[0] == pytest.approx([0.5, -0.025])
    assert steps[5] == pytest.approx([3.0, -0.15])  # acceleration there, steering still going
    assert steps[7] == pytest.approx([3.0, -0.2])


def test_a_lagged_plant_turns_later_than_the_model() -> None:
    u = np.array([0.0, 0.1])
    ideal = Plant(PlantConfig(), VehicleParams(), DT)
    lagged = Plant(PlantConfig(actuator_lag_s=0.3), VehicleParams(), DT)
    s_i = s_l = STATE.copy()
    for _ in range(10):
        s_i, s_l = ideal.step(s_i, u), lagged.step(s_l, u)
    assert 0 < s_l[5] < s_i[5]


@pytest.mark.parametrize("kwargs", [{"model_error": -0.1}, {"model_error": 0.6},
                                    {"actuator_lag_s": -0.1}, {"actuator_lag_s": math.nan},
                                    {"accel_min": 1.0}, {"accel_min": 0.0},
                                    {"accel_max": -1.0}, {"steer_max": 0.0},
                                    {"steer_rate_max": math.inf}, {"seed": -1}])
def test_bad_configuration_is_named(kwargs: dict[str, float]) -> None:
    with pytest.raises(ValueError, match="PlantConfig." + next(iter(kwargs))):
        PlantConfig(**kwargs)


def test_bad_plant_option_is_one_line_exit_2(tmp_path: Path,
                                             capsys: pytest.CaptureFixture[str]) -> None:
    from udmc_sumo.cli import main

    code = main(["run", "roundabout", "--driver", "udmc", "--model-error", "0.9",
                 "--out", str(tmp_path / "r")])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and len(err) == 1 and "model_error" in err[0]
    assert not (tmp_path / "r").exists()


@pytest.mark.slow  # a closed-loop SUMO run
def test_plant_options_with_a_sumo_driven_ego_are_named_and_recorded(
        caplog: pytest.LogCaptureFixture) -> None:
    from udmc_sumo.drivers import make_driver
    from udmc_sumo.experiments.episode import run_episode
    from udmc_sumo.scenario import load_scenario

    cfg = PlantConfig(actuator_lag_s=0.1)
    with caplog.at_level("WARNING"):
        result = run_episode(load_scenario("roundabout"), make_driver("sumo"), max_time=0.5,
                             plant=cfg)
    assert "plant options have no effect" in caplog.text
    assert result.summary["plant"]["config"] == cfg.as_dict()
    assert "a_applied" not in result.steps
