"""CTRA (the IGPR's base extrapolation and a yardstick) and the transfer gate of the IGPR."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from udmc_testing import DT, hist, track

from udmc_sumo.observation import HISTORY_LEN
from udmc_sumo.prediction import make_predictor
from udmc_sumo.prediction.data import ade_fde, split_windows
from udmc_sumo.prediction.features import FeatureConfig, features
from udmc_sumo.prediction.igpr import (
    GROUPS,
    load_model,
    save_model,
    shipped_model_path,
)
from udmc_sumo.prediction.kinematic import CTRAConfig, ctra_estimate, slope_fit
from udmc_sumo.prediction.transfer_gate import (
    GroupScore,
    group_scores,
    passing_groups,
    without_groups,
)


def _final_error(name: str, t: np.ndarray) -> float:
    p = make_predictor(name, "vehicle").predict(hist(t))
    return float(np.hypot(*(p.mean[0, -1, :2] - t[-1, :2])))


def test_ctra_follows_an_accelerating_turn_that_cv_and_ctrv_miss() -> None:
    t = track(8.0, 0.7, turn=0.35, accel=1.5)
    assert _final_error("ctra", t) < 0.01
    assert _final_error("cv", t) > 0.2 and _final_error("ctrv", t) > 0.15


def test_ctra_brakes_to_a_stop_and_does_not_reverse() -> None:
    t = track(3.0, -1.2, accel=-6.0, rows=60)
    p = make_predictor("ctra", "vehicle").predict(hist(t))
    travel = np.hypot(p.mean[0, :, 0] - t[HISTORY_LEN - 1, 0],
                      p.mean[0, :, 1] - t[HISTORY_LEN - 1, 1])
    v0 = np.hypot(*t[HISTORY_LEN - 1, 3:5])
    assert np.all(np.diff(travel) >= -1e-12)  # never backwards
    assert travel[-1] == pytest.approx(v0**2 / 12.0, abs=0.01)  # the stopping distance


def test_a_slope_hidden_in_noise_is_shrunk_and_a_clear_one_is_kept() -> None:
    rng = np.random.default_rng(3)
    flat = 8.0 + 0.3 * rng.normal(size=(2000, 5))
    raw, se2 = slope_fit(flat, DT)
    h = np.zeros((2000, HISTORY_LEN, 5))
    h[:, -5:, 3] = flat
    est = ctra_estimate(h, DT)
    # Five noisy speeds give a slope of 1.5 m/s^2 on average; shrunk, under 40 % of it.
    assert np.abs(est.accel).mean() < 0.4 * np.abs(raw).mean()
    np.testing.assert_allclose(est.accel_se, np.sqrt(se2))
    ramp = hist(track(8.0, accel=2.0))
    assert ctra_estimate(ramp, DT).accel[0] == pytest.approx(2.0, abs=1e-6)
    plain = ctra_estimate(h, DT, CTRAConfig(shrink=0.0))
    np.testing.assert_allclose(plain.accel, np.clip(raw, -6.0, 4.0))


def test_kinematic_features_are_four_more_inputs_and_survive_the_model_file() -> None:
    cfg = FeatureConfig(base="ctra", kinematic=True, pos_steps=(0, 7), yaw_steps=(),
                        vel_steps=(14,), speed_steps=(0, 7, 14))
    plain = FeatureConfig(base="ctra", pos_steps=(0, 7), yaw_steps=(), vel_steps=(14,),
                          speed_steps=(0, 7, 14))
    assert cfg.n_features == plain.n_features + 4
    h = hist(track(8.0, accel=1.0), track(5.0, turn=0.2))
    assert features(h, cfg, DT).shape == (2, cfg.n_features)
    assert FeatureConfig.from_arrays(cfg.to_array()) == cfg
    # Files written before the flag existed read as without it.
    old = {k: v for k, v in plain.to_array().items() if k != "feat_kinematic"}
    assert FeatureConfig.from_arrays(old) == plain


def test_the_gate_keeps_only_groups_that_clearly_help_everywhere() -> None:
    scores = [GroupScore("lon", "a", 0.2, 0.19), GroupScore("lon", "b", 0.2, 0.21),
              GroupScore("lat", "a", 0.2, 0.18, se=0.002), GroupScore("lat", "b", 0.2, 0.19),
              GroupScore("yaw", "a", 0.03, 0.029, se=0.001)]
    assert passing_groups(scores) == ["lat"]  # yaw's gain is within two standard errors


def test_a_gated_group_predicts_the_base_and_keeps_its_std(tmp_path: Path) -> None:
    with np.load(shipped_model_path("vehicle")) as z:
        arrays = {k: z[k] for k in z.files}
    # A learned mean in every group (the shipped model has none left after its gate).
    rng = np.random.default_rng(0)
    for g in GROUPS:
        arrays[f"{g}_alpha"] = rng.normal(size=arrays[f"{g}_alpha"].shape)
    learned = load_model(save_model(tmp_path / "learned.npz", arrays))
    Z = learned.X[:50] + 0.2
    mean0, std0 = learned.predict_local(Z)
    assert learned.learns_mean and (np.abs(mean0) > 1e-6).all(axis=(0, 1)).all()
    gated = load_model(save_model(tmp_path / "gated.npz", without_groups(arrays, ["lon"])))
    mean1, std1 = gated.predict_local(Z)
    np.testing.assert_allclose(mean1[..., 0], 0.0, atol=1e-12)
    np.testing.assert_allclose(mean1[..., 1:], mean0[..., 1:])
    np.testing.assert_allclose(std1, std0)
    none = load_model(save_model(tmp_path / "none.npz", without_groups(arrays, list(GROUPS))))
    assert not none.learns_mean
    fast, nan_std = none.predict_local(Z, with_std=False)
    np.testing.assert_allclose(fast, 0.0, atol=1e-12)
    assert np.isnan(nan_std).all()
    # With no learned mean the kernel row is computed to the inducing points alone: the same
    # std as from the whole row.
    mean2, std2 = none.predict_local(Z)
    np.testing.assert_allclose(mean2, 0.0, atol=1e-12)
    np.testing.assert_allclose(std2, std0, rtol=1e-12)
    with pytest.raises(ValueError, match="unknown output group"):
        without_groups(arrays, ["speed"])


def test_gate_scores_compare_against_the_base_extrapolation(tmp_path: Path) -> None:
    """A group's base score is the FDE of the model with no learned mean at all."""
    tracks = [track(v, yaw, turn=w, accel=a, rows=40)
              for v, yaw, w, a in ((8.0, 0.3, 0.2, 1.0), (5.0, -2.0, -0.3, -1.5),
                                   (11.0, 1.0, 0.0, 0.5))]
    windows = np.stack([t[i:i + 25] for t in tracks for i in range(0, 15, 3)])
    with np.load(shipped_model_path("vehicle")) as z:
        arrays = {k: z[k] for k in z.files}
    base_path = save_model(tmp_path / "base.npz", without_groups(arrays, list(GROUPS)))
    from udmc_sumo.prediction.igpr import IGPRPredictor

    h, f = split_windows(windows)
    base_fde = ade_fde(IGPRPredictor.from_file(base_path).predict(h).mean, f)[1]
    scores = group_scores(load_model(shipped_model_path("vehicle")), {"synthetic": windows})
    lon = next(s for s in scores if s.group == "lon")
    assert lon.base == pytest.approx(base_fde, rel=1e-9)
    assert {s.group for s in scores} == set(GROUPS)
    assert math.isfinite(lon.learned)
