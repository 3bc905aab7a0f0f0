"""The horizon reference (speed profile and tracking points) along the built-in paths."""

from __future__ import annotations

import math

import numpy as np
import pytest

from udmc_sumo.control.reference import SpeedProfileConfig, reference_horizon, speed_profile
from udmc_sumo.maps.network import RoadNetwork
from udmc_sumo.maps.reference_path import ReferencePath


@pytest.mark.parametrize(("make", "name"), [
    (lambda: SpeedProfileConfig(a_max=float("nan")), "a_max"),
    (lambda: SpeedProfileConfig(d_max=-3.0), "d_max"),
])
def test_config_rejects_bad_values_naming_the_field(make, name: str) -> None:
    with pytest.raises(ValueError, match=name):
        make()


def test_horizon_from_standstill_advances_with_bounded_acceleration(
        paths: dict[str, ReferencePath]) -> None:
    path, cfg, dt = paths["ml_acc"], SpeedProfileConfig(a_max=2.0), 0.05
    ref = reference_horizon(path, 100.0, 0.0, 12.5, n=10, dt=dt, config=cfg)
    assert ref.shape == (11, 6) and np.all(ref[:, 4:] == 0.0)
    assert ref[0, :2] == pytest.approx(path.position(100.0))
    s, v = speed_profile(path, 100.0, 0.0, 12.5, n=10, dt=dt, config=cfg)
    assert np.all(np.diff(s) > 0.0)  # the points move, unlike a collapsed reference
    assert np.all(np.diff(v) <= cfg.a_max * dt + 1e-9)
    assert v == pytest.approx(np.arange(11) * cfg.a_max * dt)
    assert s[-1] - s[0] == pytest.approx(0.5 * cfg.a_max * (10 * dt) ** 2, rel=1e-6)
    assert np.all(np.diff(ref[:, 0]) > 0.0)


def test_horizon_at_target_speed_is_spaced_by_it(paths: dict[str, ReferencePath]) -> None:
    path = paths["ml_acc"]
    ref = reference_horizon(path, 150.0, 12.5, 12.5, n=10, dt=0.05)
    steps = np.hypot(*np.diff(ref[:, :2], axis=0).T)
    assert steps == pytest.approx(np.full(10, 12.5 * 0.05), abs=1e-3)
    assert ref[:, 3] == pytest.approx(np.full(11, 12.5))
    # Faster than the target: slows down at d_max, not at once.
    _, v = speed_profile(path, 150.0, 15.0, 12.5, n=10, dt=0.05)
    assert np.diff(v) == pytest.approx(np.full(10, -3.0 * 0.05))


def test_horizon_stops_at_the_goal(paths: dict[str, ReferencePath]) -> None:
    path, cfg, dt = paths["ml_acc"], SpeedProfileConfig(d_max=3.0), 0.05
    s, v = speed_profile(path, path.end_s - 30.0, 12.5, 12.5, n=400, dt=dt, config=cfg)
    assert np.all(s <= path.end_s + 1e-9) and np.all(np.diff(s) >= 0.0)
    assert np.all(np.diff(v) >= -cfg.d_max * dt - 1e-9)
    assert v[-1] == 0.0 and s[-1] == pytest.approx(path.end_s, abs=0.05)
    # It slows well before the goal and never speeds up on the way there.
    assert np.all(np.diff(v[v < 12.5]) <= 1e-9)
    assert v[np.searchsorted(s, path.end_s - 5.0)] < math.sqrt(2 * cfg.d_max * 5.0) + 0.2


def test_horizon_slows_for_curvature(paths: dict[str, ReferencePath]) -> None:
    cfg = SpeedProfileConfig(a_lat_max=2.0)
    for name in ("roundabout", "ml_acc", "mix_t_u"):
        path = paths[name]
        for s0 in np.arange(0.0, path.end_s - 5.0, 7.0):
            s, v = speed_profile(path, float(s0), 8.0, 20.0, n=10, dt=0.05, config=cfg)
            limit = np.sqrt(cfg.a_lat_max / np.maximum(np.abs(path.curvature(s)), 1e-9))
            # Row 0 is the current speed; after it the profile brakes at d_max towards the limit.
            assert np.all(v[1:] <= np.maximum(limit[1:], v[:-1] - cfg.d_max * 0.05) + 0.05)
    # On the ring (r ~ 26.75 m) the reference speed settles at sqrt(a_lat * r) ~ 7.3 m/s.
    ring = paths["roundabout"]
    s_ring = next(float(s) for s in ring.sample_s if ring.lane_at(float(s)).id == "-5_0") + 3.0
    _, v = speed_profile(ring, s_ring, 7.0, 20.0, n=10, dt=0.05, config=cfg)
    assert 6.0 < v[-1] < 8.0


def test_horizon_yaw_is_continuous_across_pi(nets: dict[str, RoadNetwork]) -> None:
    path = ReferencePath.from_route(nets["ml_acc"], ((380.0, 1.75), (20.0, 1.75)), math.pi)
    ref = reference_horizon(path, 100.0, 10.0, 12.5)
    assert np.max(np.abs(np.diff(ref[:, 2]))) < 1e-3
    assert abs(abs(ref[0, 2]) - math.pi) < 1e-3




def test_the_profiles_interpolation_is_numpys_to_the_bit() -> None:
    from udmc_sumo.control.reference import _interp

    rng = np.random.default_rng(0)
    for _ in range(300):
        xp = np.cumsum(rng.uniform(0.01, 1.0, rng.integers(1, 40))) + rng.uniform(-5.0, 5.0)
        fp = rng.uniform(0.0, 30.0, len(xp))
        for x in [*rng.uniform(xp[0] - 1.0, xp[-1] + 1.0, 30).tolist(), *xp.tolist()]:
            assert _interp(x, xp.tolist(), fp.tolist()) == float(np.interp(x, xp, fp))
