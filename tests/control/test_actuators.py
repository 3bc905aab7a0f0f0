"""The actuator lag the OCP models (``control.actuators``, ``OcpConfig.actuator_lag``): the
first-order model, the plant it stands for, the augmented OCP, and UDMC against a lagging car."""

from __future__ import annotations

import math

import numpy as np
import pytest

from udmc_sumo.control.actuators import (
    ActuatorEstimate,
    applied_rollout,
    lag_factor,
    lagged,
)
from udmc_sumo.control.ocp import NU, NX, NXA, OcpConfig, UdmcOcp
from udmc_sumo.control.rules.switches import RulesConfig
from udmc_sumo.sim.plant import Plant, PlantConfig
from udmc_sumo.vehicle import VehicleParams, rollout_numpy

DT, LAG = 0.05, 0.2
SMALL = dict(horizon=6, max_vehicles=1, max_pedestrians=0, line_slots=2, codegen="off")


def test_lag_factor_is_the_exact_discretisation() -> None:
    assert lag_factor(0.0, DT) == 1.0
    assert lag_factor(LAG, DT) == pytest.approx(1.0 - math.exp(-0.25))
    for bad in ((-0.1, DT), (LAG, 0.0)):
        with pytest.raises(ValueError):
            lag_factor(*bad)


def test_applied_control_follows_a_step_command_as_a_first_order_system() -> None:
    alpha, steps = lag_factor(LAG, DT), 40
    command = np.tile([2.0, -0.1], (steps, 1))
    applied = applied_rollout(np.zeros(NU), command, alpha)
    t = DT * np.arange(1, steps + 1)
    expected = (1.0 - np.exp(-t / LAG))[:, None] * command
    np.testing.assert_allclose(applied, expected, rtol=1e-12)
    # After one time constant (4 steps): 63 % of the way; the start row is kept on request.
    assert applied[3] / command[0] == pytest.approx(1 - math.exp(-1.0))
    with_start = applied_rollout(np.array([1.0, 0.0]), command, alpha, with_start=True)
    assert with_start.shape == (steps + 1, NU) and list(with_start[0]) == [1.0, 0.0]
    np.testing.assert_array_equal(lagged(np.array([1.0, 0.0]), command[0], 1.0), command[0])


def test_the_model_is_the_plants_lag_step_for_step() -> None:
    rng = np.random.default_rng(3)
    commands = rng.uniform([-4.0, -0.3], [2.0, 0.3], (30, NU))
    plant = Plant(PlantConfig(actuator_lag_s=LAG), VehicleParams(), DT)
    from_plant = np.array([plant.actuate(u) for u in commands])
    estimate = ActuatorEstimate(LAG, DT)
    from_estimate = np.array([estimate.update(u) for u in commands])
    model = applied_rollout(np.zeros(NU), commands, lag_factor(LAG, DT))
    np.testing.assert_allclose(from_plant, model, rtol=1e-12, atol=1e-15)
    np.testing.assert_allclose(from_estimate, model, rtol=1e-12, atol=1e-15)
    estimate.reset()
    assert list(estimate.applied) == [0.0, 0.0]


def test_without_lag_the_estimate_is_the_command() -> None:
    estimate = ActuatorEstimate(0.0, DT)
    assert list(estimate.update(np.array([1.5, 0.2]))) == [1.5, 0.2]


def test_config_refuses_a_negative_or_absurd_lag() -> None:
    for bad in (-0.1, math.nan, 11.0):
        with pytest.raises(ValueError, match="actuator_lag"):
            OcpConfig(actuator_lag=bad)


def lane_change(ocp: UdmcOcp, x0: np.ndarray, applied: np.ndarray) -> dict[str, np.ndarray]:
    """A reference 3 m to the left, faster than the ego: the plan must steer and accelerate."""
    n = ocp.config.horizon
    vals = ocp.neutral_values(x0)
    vals["ref"] = np.c_[x0[0] + 12.0 * DT * np.arange(1, n + 1), np.full(n, 3.0), np.zeros(n),
                        np.full(n, 12.0)]
    if "applied" in vals:
        vals["applied"] = applied
    return vals


@pytest.fixture(scope="module")
def lagging() -> UdmcOcp:
    return UdmcOcp(OcpConfig(actuator_lag=LAG, **SMALL), VehicleParams(), RulesConfig(), DT)


def test_the_augmented_ocp_carries_the_applied_control(lagging: UdmcOcp) -> None:
    plain = UdmcOcp(OcpConfig(**SMALL), VehicleParams(), RulesConfig(), DT)
    n = SMALL["horizon"]
    assert "applied" not in plain.layout.blocks and plain.nxs == NXA
    assert plain.nw == (n + 1) * NXA + n * NU
    assert lagging.nxs == NXA + NU and lagging.layout.blocks["applied"][1] == (NU,)
    assert lagging.nw == (n + 1) * (NXA + NU) + n * NU
    assert lagging.layout.size == plain.layout.size + NU


def test_the_augmented_ocp_predicts_the_vehicle_driven_by_the_lagged_command(
        lagging: UdmcOcp) -> None:
    x0 = np.array([0.0, 0.0, 0.0, 10.0, 0.0, 0.0])
    applied0 = np.array([-1.0, 0.05])  # still braking, steering a little left
    params = lagging.layout.pack(lane_change(lagging, x0, applied0))
    n = lagging.config.horizon
    res = lagging.solve(params, np.tile(x0, (n + 1, 1)), np.zeros((n, NU)), v_max=15.0)
    assert res.success, res.status
    assert res.u[0, 1] > 0.0 and res.u[0, 0] > 0.0  # left and faster
    applied = applied_rollout(applied0, res.u, lag_factor(LAG, DT))
    np.testing.assert_allclose(res.x, rollout_numpy(x0, applied, VehicleParams(), DT),
                               atol=1e-6)
    # The lag matters here: driven by the command itself, the ego would end elsewhere.
    by_command = rollout_numpy(x0, res.u, VehicleParams(), DT)
    assert np.max(np.abs(by_command[-1, :2] - res.x[-1, :2])) > 0.01
    # The applied control at the start of the horizon is a bound, not a decision.
    lbx, ubx = lagging.bounds(x0, 15.0, np.zeros(NU), applied0)
    np.testing.assert_array_equal(lbx[lagging._iapp[0]], applied0)
    np.testing.assert_array_equal(ubx[lagging._iapp[0]], applied0)
    assert res.x.shape == (n + 1, NX)


def test_the_drivers_lag_and_the_plants_are_separate_options() -> None:
    from udmc_sumo.cli import _parser
    from udmc_sumo.cli.driver_options import driver_options
    from udmc_sumo.cli.plant_options import plant_config
    from udmc_sumo.drivers import make_driver
    from udmc_sumo.drivers.variants import variant_label

    def parse(*flags: str):
        args = _parser().parse_args(["run", "ml_acc", "--driver", "udmc", *flags])
        return driver_options(args), plant_config(args)

    opts, plant = parse("--actuator-lag", "0.3")
    assert "actuator_lag" not in opts and plant.actuator_lag_s == 0.3
    opts, plant = parse("--mpc-actuator-lag", "0.2")
    assert opts == {"actuator_lag": 0.2} and plant.actuator_lag_s == 0.0
    assert variant_label("udmc", opts) == "udmc[actuator_lag=0.2]"
    assert make_driver("udmc", **opts).config.ocp.actuator_lag == 0.2  # type: ignore[attr-defined]
    with pytest.raises(SystemExit):
        parse("--mpc-actuator-lag", "-0.1")


@pytest.mark.slow
@pytest.mark.parametrize("model_error", [0.0, 0.2])
def test_udmc_told_the_lag_drives_ml_acc_behind_a_lagging_wrong_car(model_error: float) -> None:
    """ml_acc, seed 0, behind 0.2 s actuators (with and without 20 % parameter error): told
    nothing, UDMC's steering oscillated in the overtaking lane change and the ego crashed."""
    from udmc_sumo.drivers import make_driver
    from udmc_sumo.experiments.episode import run_episode
    from udmc_sumo.scenario import load_scenario

    plant = PlantConfig(model_error=model_error, actuator_lag_s=LAG)
    s = run_episode(load_scenario("ml_acc"), make_driver("udmc", actuator_lag=LAG), 0,
                    plant=plant).summary
    assert s["end_reason"] == "goal", s["events"]
    assert s["collisions"] == 0, s["events"]
    assert s["plant"]["config"]["actuator_lag_s"] == LAG
