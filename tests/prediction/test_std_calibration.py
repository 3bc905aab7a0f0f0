"""The IGPR's std calibration (``prediction/std_calibration.py``, issue 15)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from udmc_sumo.prediction import make_predictor
from udmc_sumo.prediction.data import calibration, split_windows
from udmc_sumo.prediction.igpr import (
    GROUPS,
    ModelFileError,
    load_model,
    read_arrays,
    save_model,
    shipped_model_path,
)
from udmc_sumo.prediction.recorded import real_files, recorded_windows
from udmc_sumo.prediction.std_calibration import (
    ONE_SIGMA,
    normalised_errors,
    std_scales,
    weighted_quantile,
    with_std_scales,
)

HELD_OUT = Path(__file__).resolve().parent / "data" / "sumo_heldout_vehicles.npz"


def _held_out() -> np.ndarray:
    with np.load(HELD_OUT) as z:
        return z["windows"]


def _uncalibrated(tmp_path: Path) -> Path:
    arrays = {k: v for k, v in read_arrays(shipped_model_path("vehicle")).items()
              if not k.endswith("_std_scale")}
    return save_model(tmp_path / "uncalibrated.npz", arrays)


def test_each_set_weighs_the_same_in_the_pooled_quantile() -> None:
    many, few = np.zeros(1000), np.ones(10)
    # Pooled plainly, 99 % of the values are 0; weighed per set, half are.
    assert weighted_quantile([many, few], 0.4) == 0.0
    assert weighted_quantile([many, few], 0.6) == 1.0


def test_calibrated_std_holds_the_one_sigma_share_of_the_set_it_was_fitted_on(
        tmp_path: Path) -> None:
    path = _uncalibrated(tmp_path)
    model = load_model(path)
    windows = _held_out()
    before = normalised_errors(model, windows)
    assert np.mean(before <= 1.0) > 0.8  # the GP's own std is too wide here
    calibrated = load_model(save_model(tmp_path / "calibrated.npz", with_std_scales(
        read_arrays(path), model, {"held out": windows})))
    after = normalised_errors(calibrated, windows)
    inside = np.mean(after <= 1.0, axis=0)  # (horizon, group)
    np.testing.assert_allclose(inside, ONE_SIGMA, atol=0.01)
    # Calibrating the calibrated model again changes (almost) nothing.
    again = std_scales(calibrated, {"held out": windows})
    for g in GROUPS:
        np.testing.assert_allclose(again[g], 1.0, atol=0.02)
    # The mean is untouched: only the std moves.
    m0, _ = model.predict_local(model.inputs(split_windows(windows)[0]))
    m1, _ = calibrated.predict_local(calibrated.inputs(split_windows(windows)[0]))
    np.testing.assert_array_equal(m0, m1)


def test_a_file_without_factors_reads_as_uncalibrated_and_bad_factors_are_refused(
        tmp_path: Path) -> None:
    model = load_model(_uncalibrated(tmp_path))
    for g in GROUPS:
        np.testing.assert_array_equal(model.std_scale(g), np.ones(model.horizon))
    arrays = read_arrays(shipped_model_path("vehicle"))
    arrays["lat_std_scale"] = np.zeros(model.horizon)
    with pytest.raises(ModelFileError, match="lat_std_scale' must be positive"):
        load_model(save_model(tmp_path / "bad.npz", arrays))
    arrays["lat_std_scale"] = np.ones(3)
    with pytest.raises(ModelFileError, match="shape mismatch: 'lat_std_scale'"):
        load_model(save_model(tmp_path / "short.npz", arrays))


def test_shipped_vehicle_std_is_calibrated_on_held_out_sumo_windows() -> None:
    """Fitted on validation seeds, the std holds roughly a Gaussian's 1 std share on other
    held-out windows too (uncalibrated: 0.91 here)."""
    h, f = split_windows(_held_out())
    p = make_predictor("igpr", "vehicle").predict(h)
    one, two = calibration(p.mean, p.std, f)
    assert 0.6 < one < 0.85 and two > one


@pytest.mark.skipif(not real_files(), reason="needs ../shared/data/real/ (NGSIM US-101)")
def test_shipped_vehicle_std_is_calibrated_on_people_s_driving() -> None:
    h, f = split_windows(recorded_windows(real_files()))
    p = make_predictor("igpr", "vehicle").predict(h)
    one, _ = calibration(p.mean, p.std, f)
    assert 0.6 < one < 0.8  # uncalibrated it was 0.91
