"""Prediction beyond SUMO: recorded tracks, noise-robust features, the fallback, the checks.

The last two tests score the shipped vehicle model on recorded driving (NGSIM US-101 and the
held-out vehicles of the authors' CARLA recording); they skip when ``../shared/data`` is absent.
They guard, with a margin, what the shipped model reaches: at least 5 % under the better of CV
and CTRV (it is 10.1 % under CV on US-101 and 11.1 % under CTRV on CARLA; the first model was 14 %
and 23 % worse). Issue 15's target is 10 % under; ``scripts/bench_prediction.py`` prints where it
stands.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from udmc_sumo.observation import HISTORY_LEN
from udmc_sumo.prediction import make_predictor, wrap_angle
from udmc_sumo.prediction.augment import TrackerNoise, add_tracker_noise
from udmc_sumo.prediction.data import WINDOW_LEN, ade_fde, split_windows
from udmc_sumo.prediction.features import FeatureConfig, frame_yaw, quadratic_fit
from udmc_sumo.prediction.igpr import checksum, load_model, shipped_model_path
from udmc_sumo.prediction.recorded import (
    CARLA_CHECK_VEHICLES,
    CARLA_TRAIN_VEHICLES,
    carla_windows,
    read_tracks,
    real_files,
    recorded_windows,
)

DT = 0.05
ROBUST = FeatureConfig(heading="path", fit_rows=15, base="path", yaw_steps=(14,),
                       vel_steps=(), speed_steps=(0, 14))


def _state(tag: str, k: int, x: float, y: float, yaw: float, v: float) -> str:
    return (f"<{tag}><position><point><x>{x}</x><y>{y}</y></point></position>"
            f"<orientation><exact>{yaw}</exact></orientation><time><exact>{k}</exact></time>"
            f"<velocity><exact>{v}</exact></velocity></{tag}>")


def _obstacle(tag: str, role: bool, yaw: float, v: float, steps: int) -> str:
    c, s = math.cos(yaw), math.sin(yaw)
    states = [_state("state", k, c * v * 0.1 * k, s * v * 0.1 * k, yaw, v)
              for k in range(1, steps)]
    return (f"<{tag} id='1'>" + ("<role>dynamic</role>" if role else "") + "<type>car</type>"
            + _state("initialState", 0, 0.0, 0.0, yaw, v)
            + "<trajectory>" + "".join(states) + f"</trajectory></{tag}>")


def test_commonroad_tracks_are_resampled_to_the_controller_step(tmp_path: Path) -> None:
    """Both obstacle spellings are read, at 0.05 s, with velocity along the orientation."""
    xml = ("<commonRoad timeStepSize='0.1'>" + _obstacle("dynamicObstacle", False, 0.5, 10.0, 30)
           + _obstacle("obstacle", True, 3.1, 2.0, 30)
           + "<obstacle id='9'><role>static</role></obstacle></commonRoad>")
    path = tmp_path / "x.xml"
    path.write_text(xml)
    tracks = read_tracks(path)
    assert [len(t) for t in tracks] == [59, 59]  # 2.9 s at 0.05 s, both ends included
    t = tracks[0]
    np.testing.assert_allclose(np.hypot(*np.diff(t[:, :2], axis=0).T), 10.0 * DT, atol=1e-9)
    np.testing.assert_allclose(t[:, 3:5], [[10 * math.cos(0.5), 10 * math.sin(0.5)]] * len(t))
    w = recorded_windows([path], stride=5)
    assert w.shape[1:] == (WINDOW_LEN, 5) and len(w) == 2 * len(range(0, 59 - 25 + 1, 5))
    assert len(recorded_windows([path], moving_speed=5.0)) == len(w) // 2


def test_quadratic_fit_recovers_velocity_and_acceleration() -> None:
    t = DT * np.arange(-HISTORY_LEN + 1, 1)
    h = np.zeros((1, HISTORY_LEN, 5))
    h[0, :, 0] = 3.0 + 8.0 * t - 0.5 * 1.5 * t**2
    h[0, :, 1] = -1.0 + 0.5 * t + 0.5 * 0.4 * t**2
    v, a = quadratic_fit(h, 15, DT)
    np.testing.assert_allclose(v[0], [8.0, 0.5], atol=1e-9)
    np.testing.assert_allclose(a[0], [-1.5, 0.4], atol=1e-9)


def test_path_heading_ignores_a_noisy_yaw_and_turns_into_it_when_standing() -> None:
    rng = np.random.default_rng(0)
    h = np.zeros((2, HISTORY_LEN, 5))
    h[0, :, 0] = 10.0 * DT * np.arange(HISTORY_LEN)  # along +x at 10 m/s
    h[0, :, 2] = rng.normal(0.0, 0.1, HISTORY_LEN)  # a tracker's yaw
    h[1, :, 2] = 1.2  # standing, facing 1.2 rad
    yaw = frame_yaw(h, ROBUST, DT)
    assert abs(yaw[0]) < 0.02  # the last yaw sample alone is off by up to 0.3 rad
    assert yaw[1] == pytest.approx(1.2)


def test_tracker_noise_perturbs_the_history_only() -> None:
    w = np.zeros((50, WINDOW_LEN, 5))
    w[..., 0] = np.arange(WINDOW_LEN) * 0.5
    w[..., 3] = 10.0
    out = add_tracker_noise(w, TrackerNoise(0.05, 0.03, 0.2), np.random.default_rng(1))
    np.testing.assert_array_equal(out[:, HISTORY_LEN:], w[:, HISTORY_LEN:])
    assert np.abs(out[:, :HISTORY_LEN, :2] - w[:, :HISTORY_LEN, :2]).max() > 0.01
    speed = np.hypot(out[..., 3], out[..., 4])
    assert (np.abs(wrap_angle(np.arctan2(out[..., 4], out[..., 3]) - out[..., 2]))
            [speed > 0] < 1e-9).all()
    with pytest.raises(ValueError, match=">= 0"):
        TrackerNoise(position=-1.0)


def test_features_need_a_fit_for_the_path_heading() -> None:
    with pytest.raises(ValueError, match="needs fit_rows"):
        FeatureConfig(heading="path")
    with pytest.raises(ValueError, match="fit_rows"):
        FeatureConfig(fit_rows=2)
    assert ROBUST.n_features == 2 * 5 + 1 + 0 + 2 + 4


def test_the_fallback_weight_takes_the_learned_part_away_far_from_the_data() -> None:
    """With the weight, an input far from every training one gets exactly the extrapolation;
    near the training inputs the weight is close to one."""
    model = load_model(shipped_model_path("vehicle"))
    if model.shrink == 0:
        pytest.skip("the shipped vehicle model has no fallback weight")
    far = model.X[:3] + 40.0
    mean, _ = model.predict_local(far, with_std=False)
    np.testing.assert_allclose(mean, 0.0, atol=1e-9)
    near = model.X[:200]
    with_w, _ = model.predict_local(near, with_std=False)
    without, _ = model.predict_local(near, with_std=False, shrink=False)
    assert np.median(np.abs(with_w - without) / (np.abs(without) + 1e-6)) < 0.1


def test_loading_reads_the_stored_variance_matrices(tmp_path: Path) -> None:
    """The projected-process matrix is in the file, not recomputed: scaling it changes the
    predicted variance, and nothing is factorised at load."""
    with np.load(shipped_model_path("vehicle")) as z:
        arrays = {k: z[k] for k in z.files}
    Z = load_model(shipped_model_path("vehicle")).X[:5] + 0.3
    _, std0 = load_model(shipped_model_path("vehicle")).predict_local(Z)
    arrays["lon_P"] = arrays["lon_P"] * 0.5
    arrays["checksum"] = np.array(checksum(arrays))
    path = tmp_path / "scaled.npz"
    np.savez(path, **arrays)
    _, std1 = load_model(path).predict_local(Z)
    assert (std1[..., 0] > std0[..., 0]).all()
    np.testing.assert_allclose(std1[..., 1:], std0[..., 1:])


def test_carla_vehicles_for_training_and_for_the_check_do_not_overlap() -> None:
    assert not set(CARLA_TRAIN_VEHICLES) & set(CARLA_CHECK_VEHICLES)
    assert set(CARLA_TRAIN_VEHICLES) | set(CARLA_CHECK_VEHICLES) == set(range(100))


def _fde(name: str, windows: np.ndarray) -> float:
    h, f = split_windows(windows)
    return ade_fde(make_predictor(name, "vehicle").predict(h, with_std=False).mean, f)[1]


@pytest.mark.skipif(not real_files(), reason="needs ../shared/data/real/ (NGSIM US-101)")
def test_shipped_igpr_beats_constant_velocity_on_people_s_driving() -> None:
    w = recorded_windows(real_files())
    assert len(w) > 400
    assert _fde("igpr", w) <= 0.95 * min(_fde("cv", w), _fde("ctrv", w))


@pytest.mark.skipif(carla_windows(range(1)) is None,
                    reason="needs ../shared/data/udmc_upstream/sv_history.npy")
def test_shipped_igpr_beats_the_yardsticks_on_held_out_carla_vehicles() -> None:
    w = carla_windows(CARLA_CHECK_VEHICLES)
    assert w is not None
    assert _fde("igpr", w) <= 0.95 * min(_fde("cv", w), _fde("ctrv", w))
