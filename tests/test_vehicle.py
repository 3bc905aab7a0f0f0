"""The bicycle model against hand-computed steps (paper eq. 1, Table I parameters)."""

import math

import numpy as np
import pytest

from udmc_sumo.vehicle import (
    VehicleParams,
    rollout_numpy,
    step_casadi,
    step_numpy,
)

P = VehicleParams()
TS = 0.05


def test_straight_constant_speed_two_seconds_gives_forty_metres() -> None:
    states = rollout_numpy(np.array([0, 0, 0, 20.0, 0, 0]), np.zeros((40, 2)), P, TS)
    assert states[-1, 0] == pytest.approx(40.0)
    assert np.allclose(states[-1, [1, 2, 4, 5]], 0.0)


def test_acceleration_integrates_speed_then_position() -> None:
    s1 = step_numpy(np.array([1.0, 2.0, math.pi / 2, 10.0, 0, 0]), np.array([2.0, 0.0]), P, TS)
    # heading +y: the position moves along y with the *old* speed, then the speed increases.
    assert s1[0] == pytest.approx(1.0)
    assert s1[1] == pytest.approx(2.0 + 0.05 * 10.0)
    assert s1[3] == pytest.approx(10.1)


def test_steering_step_matches_hand_computation() -> None:
    # vx = 10 m/s, vy = omega = 0, delta = 0.1 rad: only the delta terms survive.
    vx, d = 10.0, 0.1
    s1 = step_numpy(np.array([0, 0, 0, vx, 0, 0]), np.array([0.0, d]), P, TS)
    kf, kr, lf, lr, m, iz = -102129.83, -89999.98, 1.287, 1.603, 1699.98, 2699.98
    vy_hand = (-TS * kf * d * vx) / (m * vx - TS * (kf + kr))
    om_hand = (-TS * lf * kf * d * vx) / (iz * vx - TS * (lf**2 * kf + lr**2 * kr))
    assert s1[4] == pytest.approx(vy_hand, rel=1e-12)
    assert s1[5] == pytest.approx(om_hand, rel=1e-12)
    assert vy_hand > 0 and om_hand > 0  # positive steering turns left (CCW)
    assert vy_hand == pytest.approx(5106.49 / 26606.29, rel=1e-5)  # worked by hand
    assert om_hand == pytest.approx(6572.05 / 47021.43, rel=1e-4)


def test_well_posed_at_standstill() -> None:
    s1 = step_numpy(np.zeros(6), np.array([0.0, 0.5]), P, TS)
    assert np.all(np.isfinite(s1))
    assert np.allclose(s1, 0.0)


def test_steady_turn_converges_to_kinematic_yaw_rate_at_low_speed() -> None:
    # At low speed, tyre slip is small: yaw rate tends to v * tan(delta) / wheelbase.
    v, d = 3.0, 0.05
    states = rollout_numpy(np.array([0, 0, 0, v, 0, 0]), np.tile([0.0, d], (200, 1)), P, TS)
    kinematic = v * math.tan(d) / (P.lf + P.lr)
    assert states[-1, 5] == pytest.approx(kinematic, rel=0.05)


def test_casadi_and_numpy_agree() -> None:
    ca = pytest.importorskip("casadi")
    x = ca.SX.sym("x", 6)
    u = ca.SX.sym("u", 2)
    f = ca.Function("f", [x, u], [step_casadi(x, u, P, TS)])
    x0 = np.array([3.0, -1.0, 0.7, 8.0, 0.3, 0.2])
    u0 = np.array([1.5, -0.2])
    assert np.allclose(np.array(f(x0, u0)).ravel(), step_numpy(x0, u0, P, TS), atol=1e-12)


def test_invalid_parameters_are_refused() -> None:
    with pytest.raises(ValueError, match="kf"):
        VehicleParams(kf=1000.0)
    with pytest.raises(ValueError, match="m must"):
        VehicleParams(m=-1.0)
