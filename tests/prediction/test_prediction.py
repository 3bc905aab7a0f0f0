"""Motion prediction: interface, frames, yaw wrap, batching, model files (no datasets needed)."""

from __future__ import annotations

import importlib.util
import math
import shutil
from pathlib import Path

import numpy as np
import pytest
from udmc_testing import DT, hist, track

from udmc_sumo.observation import HISTORY_LEN, Agent, AgentKind
from udmc_sumo.prediction import (
    PREDICTOR_NAMES,
    Prediction,
    PredictionKind,
    Predictor,
    histories_of,
    make_predictor,
    wrap_angle,
)
from udmc_sumo.prediction.data import (
    WINDOW_LEN,
    ade_fde,
    calibration,
    is_stationary,
    load_sv_history,
    split_windows,
    windows_from_track,
)
from udmc_sumo.prediction.igpr import (
    FORMAT_VERSION,
    MODELS_DIR,
    IGPRPredictor,
    ModelFileError,
    checksum,
    load_model,
    shipped_model_path,
)
from udmc_sumo.prediction.kinematic import CTRV, turn_rate

KINDS = ("vehicle", "pedestrian")
NO_TORCH = pytest.mark.skipif(importlib.util.find_spec("torch") is None,
                              reason="the lstm predictor needs PyTorch (pip install torch==2.13.0)")
NAMES = [pytest.param(n, marks=NO_TORCH) if n == "lstm" else n for n in PREDICTOR_NAMES]
"""Every predictor; ``lstm`` skips without PyTorch."""
LEARNED = ["igpr", pytest.param("lstm", marks=NO_TORCH)]
SV_HISTORY = Path(__file__).resolve().parents[3] / "shared" / "data" / "udmc_upstream" / \
    "sv_history.npy"


# -- interface ---------------------------------------------------------------------------------
@pytest.mark.parametrize("kind", KINDS)
@pytest.mark.parametrize("name", NAMES)
def test_every_predictor_gives_mean_and_std_of_every_state(name: str, kind: str) -> None:
    pred = make_predictor(name, kind)
    assert isinstance(pred, Predictor)
    assert pred.name == name and pred.kind is PredictionKind(kind)
    h = hist(track(1.2 if kind == "pedestrian" else 8.0, 0.3), track(0.0), track(5.0, -2.0, 0.4))
    p = pred.predict(h)
    assert isinstance(p, Prediction)
    assert p.mean.shape == p.std.shape == (3, 10, 3)
    assert np.isfinite(p.mean).all() and (p.std >= 0).all()
    assert (np.abs(p.mean[..., 2]) <= math.pi).all()
    assert pred.predict(h, horizon=4).mean.shape == (3, 4, 3)
    empty = pred.predict(np.zeros((0, HISTORY_LEN, 5)))
    assert empty.mean.shape == (0, 10, 3)
    # The mean alone (the UDMC Driver's default) is the same mean.
    fast = pred.predict(h, with_std=False)
    assert np.array_equal(fast.mean, p.mean) and fast.std.shape == p.std.shape


def test_bad_input_is_refused_with_a_clear_message() -> None:
    pred = make_predictor("igpr", "vehicle")
    with pytest.raises(ValueError, match="add the batch axis"):
        pred.predict(track(5.0)[:HISTORY_LEN])
    with pytest.raises(ValueError, match="exactly 15 rows"):
        pred.predict(np.zeros((2, 10, 5)))
    with pytest.raises(ValueError, match="NaN"):
        pred.predict(np.full((1, HISTORY_LEN, 5), np.nan))
    with pytest.raises(ValueError, match="trained for dt"):
        pred.predict(hist(track(5.0)), dt=0.1)
    with pytest.raises(ValueError, match="at most 10 steps"):
        pred.predict(hist(track(5.0)), horizon=20)
    with pytest.raises(ValueError, match="unknown predictor"):
        make_predictor("transformer", "vehicle")
    with pytest.raises(ValueError, match="unknown agent kind"):
        make_predictor("cv", "bicycle")


def test_kind_accepts_the_observation_agent_kind() -> None:
    assert make_predictor("cv", AgentKind.PERSON).kind is PredictionKind.PEDESTRIAN
    assert make_predictor("cv", "person").kind is PredictionKind.PEDESTRIAN
    assert make_predictor("igpr", AgentKind.VEHICLE).kind is PredictionKind.VEHICLE


def test_histories_of_agents_stacks_observation_histories() -> None:
    t = track(6.0)[:HISTORY_LEN]
    agent = Agent(id="a", kind=AgentKind.VEHICLE, pose=t[-1, :3], velocity=t[-1, 3:],
                  speed=6.0, accel=0.0, length=4.5, width=1.8, history=t)
    assert histories_of([agent, agent]).shape == (2, HISTORY_LEN, 5)
    assert histories_of([]).shape == (0, HISTORY_LEN, 5)


# -- frames ------------------------------------------------------------------------------------
@pytest.mark.parametrize("name", [*LEARNED, "cv", "ctrv"])
@pytest.mark.parametrize("kind,speed", [("vehicle", 10.0), ("vehicle", 3.0),
                                        ("pedestrian", 1.3)])
def test_straight_constant_speed_is_predicted_within_centimetres(name: str, kind: str,
                                                                 speed: float) -> None:
    headings = np.linspace(-math.pi, math.pi, 9)
    tracks = [track(speed, yaw, x0=40.0 * math.cos(3 * yaw), y0=-25.0 + 7 * yaw)
              for yaw in headings]
    h = hist(*tracks)
    p = make_predictor(name, kind).predict(h)
    truth = np.stack([t[HISTORY_LEN:] for t in tracks])
    err = np.hypot(*(p.mean[..., :2] - truth[..., :2]).transpose(2, 0, 1))
    assert err.max() < 0.05, f"{name}: {err.max():.3f} m"
    # Pedestrians' learned yaw wanders by a degree or so (SUMO walkers turn at lane corners);
    # so does the LSTM's for slow vehicles (its yaw output is one of 30 fitted at once).
    yaw_tol = 0.01 if kind == "vehicle" and name != "lstm" else 0.03
    assert np.abs(wrap_angle(p.mean[..., 2] - truth[..., 2])).max() < yaw_tol


def test_igpr_prediction_moves_with_the_frame() -> None:
    """Rotating and shifting the whole history rotates and shifts the prediction (and std)."""
    pred = make_predictor("igpr", "vehicle")
    base = hist(track(7.0, 0.2, turn=0.3, accel=-1.0), track(4.0, 1.0, accel=1.5))
    a, dx, dy = 2.1, 130.0, -60.0
    c, s = math.cos(a), math.sin(a)
    moved = base.copy()
    moved[..., 0] = c * base[..., 0] - s * base[..., 1] + dx
    moved[..., 1] = s * base[..., 0] + c * base[..., 1] + dy
    moved[..., 2] = wrap_angle(base[..., 2] + a)
    moved[..., 3] = c * base[..., 3] - s * base[..., 4]
    moved[..., 4] = s * base[..., 3] + c * base[..., 4]
    p0, p1 = pred.predict(base), pred.predict(moved)
    expect_x = c * p0.mean[..., 0] - s * p0.mean[..., 1] + dx
    expect_y = s * p0.mean[..., 0] + c * p0.mean[..., 1] + dy
    np.testing.assert_allclose(p1.mean[..., 0], expect_x, atol=1e-6)
    np.testing.assert_allclose(p1.mean[..., 1], expect_y, atol=1e-6)
    np.testing.assert_allclose(wrap_angle(p1.mean[..., 2] - p0.mean[..., 2] - a), 0, atol=1e-9)
    # The position std is a rotated agent-frame Gaussian: its total variance is frame-free.
    np.testing.assert_allclose(np.hypot(p1.std[..., 0], p1.std[..., 1]),
                               np.hypot(p0.std[..., 0], p0.std[..., 1]), rtol=1e-9)
    np.testing.assert_allclose(p1.std[..., 2], p0.std[..., 2], rtol=1e-9)


def test_igpr_falls_back_to_constant_velocity_far_from_its_training_data() -> None:
    """A history unlike any training one (200 m/s) gets the extrapolation, not a wild guess."""
    h = hist(track(200.0, 0.4))
    igpr = make_predictor("igpr", "vehicle").predict(h)
    cv = make_predictor("cv", "vehicle").predict(h)
    np.testing.assert_allclose(igpr.mean, cv.mean, atol=1e-6)


# -- yaw wrap ----------------------------------------------------------------------------------
def test_wrap_angle_uses_exact_pi_and_the_half_open_interval() -> None:
    assert wrap_angle(math.pi) == pytest.approx(math.pi)
    assert wrap_angle(-math.pi) == pytest.approx(math.pi)
    assert wrap_angle(3 * math.pi) == pytest.approx(math.pi)
    assert wrap_angle(-0.5) == pytest.approx(-0.5)
    assert wrap_angle(2 * math.pi + 0.25) == pytest.approx(0.25)


@pytest.mark.parametrize("name", [*LEARNED, "cv", "ctrv"])
def test_heading_across_the_pi_seam(name: str) -> None:
    """Driving along -x with the yaw flickering between +pi and -pi in the history."""
    t = track(9.0, math.pi, x0=50.0)
    t[::2, 2] = math.pi - 1e-4
    t[1::2, 2] = -math.pi + 1e-4
    p = make_predictor(name, "vehicle").predict(hist(t))
    assert np.abs(wrap_angle(p.mean[..., 2] - math.pi)).max() < 0.01
    assert (np.abs(p.mean[..., 2]) <= math.pi).all()
    err = np.hypot(*(p.mean[0, :, :2] - t[HISTORY_LEN:, :2]).T)
    assert err.max() < 0.05


def test_ctrv_turn_rate_through_the_seam() -> None:
    """A left turn whose yaw crosses +pi -> -pi keeps its turn rate, and CTRV follows the arc."""
    t = track(6.0, math.pi - 0.3, turn=0.5)
    assert np.ptp(t[:HISTORY_LEN, 2]) > math.pi  # the history really crosses the seam
    assert turn_rate(hist(t), DT)[0] == pytest.approx(0.5, abs=1e-6)
    p = CTRV("vehicle").predict(hist(t))
    err = np.hypot(*(p.mean[0, :, :2] - t[HISTORY_LEN:, :2]).T)
    assert err.max() < 1e-3


# -- batching ------------------------------------------------------------------------------------
@pytest.mark.parametrize("kind", KINDS)
@pytest.mark.parametrize("name", [*LEARNED, "cv", "ctrv", "none"])
def test_batch_equals_one_by_one(name: str, kind: str) -> None:
    rng = np.random.default_rng(3)
    tracks = [track(float(rng.uniform(0, 14 if kind == "vehicle" else 1.8)),
                    float(rng.uniform(-math.pi, math.pi)), turn=float(rng.normal(0, 0.3)),
                    accel=float(rng.normal(0, 1.0)), x0=float(rng.uniform(-200, 200)),
                    y0=float(rng.uniform(-200, 200))) for _ in range(25)]
    h = hist(*tracks)
    pred = make_predictor(name, kind)
    batch = pred.predict(h)
    for i in range(len(h)):
        one = pred.predict(h[i:i + 1])
        # The LSTM computes in float32: a batch may sum in another order.
        tol = 1e-5 if name == "lstm" else 1e-9
        np.testing.assert_allclose(one.mean[0], batch.mean[i], rtol=0, atol=tol)
        np.testing.assert_allclose(one.std[0], batch.std[i], rtol=0, atol=tol)


# -- model files ---------------------------------------------------------------------------------
def test_shipped_models_exist_are_small_and_describe_themselves() -> None:
    files = sorted(MODELS_DIR.glob("*.npz"))
    assert {f.stem for f in files} >= {"vehicle", "pedestrian"}
    # The stored m x m variance matrices (float32) are most of it: load computes nothing.
    assert sum(f.stat().st_size for f in MODELS_DIR.iterdir()) < 4e6
    for kind in KINDS:
        model = load_model(shipped_model_path(kind))
        assert model.kind is PredictionKind(kind)
        assert model.dt == DT and model.horizon == 10
        # Inference is linear in the training inputs (30 vehicles in about 1.2 ms at 2550).
        assert 100 <= model.n_train <= 3000
        assert "training_networks" in model.info


def _arrays(path: Path) -> dict[str, np.ndarray]:
    with np.load(path) as z:
        return {k: z[k] for k in z.files}


def _write(path: Path, arrays: dict[str, np.ndarray], fix_checksum: bool) -> Path:
    if fix_checksum:
        arrays["checksum"] = np.array(checksum(arrays))
    np.savez(path, **arrays)
    return path


def test_a_good_copy_loads_and_predicts_like_the_shipped_model(tmp_path: Path) -> None:
    dst = tmp_path / "copy.npz"
    shutil.copy(shipped_model_path("vehicle"), dst)
    h = hist(track(8.0, 0.5, turn=0.2))
    np.testing.assert_array_equal(IGPRPredictor.from_file(dst).predict(h).mean,
                                  make_predictor("igpr", "vehicle").predict(h).mean)


def test_corrupt_model_files_give_one_clear_error(tmp_path: Path) -> None:
    src = shipped_model_path("vehicle")
    good = _arrays(src)

    with pytest.raises(ModelFileError, match="model file not found"):
        load_model(tmp_path / "absent.npz")

    truncated = tmp_path / "truncated.npz"
    truncated.write_bytes(src.read_bytes()[: src.stat().st_size // 2])
    with pytest.raises(ModelFileError, match="not a readable model file"):
        load_model(truncated)

    text = tmp_path / "text.npz"
    text.write_text("not a model\n")
    with pytest.raises(ModelFileError, match="not a readable model file"):
        load_model(text)

    a = dict(good)
    del a["lon_alpha"]
    with pytest.raises(ModelFileError, match="missing key 'lon_alpha'"):
        load_model(_write(tmp_path / "missing.npz", a, fix_checksum=True))

    a = dict(good)
    a["format_version"] = np.array(FORMAT_VERSION + 1)
    with pytest.raises(ModelFileError, match=f"format version {FORMAT_VERSION + 1}"):
        load_model(_write(tmp_path / "version.npz", a, fix_checksum=True))

    a = dict(good)
    a["lat_alpha"] = a["lat_alpha"] + 1e-3
    with pytest.raises(ModelFileError, match="checksum mismatch"):
        load_model(_write(tmp_path / "edited.npz", a, fix_checksum=False))

    a = dict(good)
    a["yaw_alpha"] = a["yaw_alpha"][:, :5]
    with pytest.raises(ModelFileError, match="shape mismatch: 'yaw_alpha'"):
        load_model(_write(tmp_path / "shape.npz", a, fix_checksum=True))

    a = dict(good)
    a["lon_inducing"] = a["lon_inducing"] + len(a["X"])
    with pytest.raises(ModelFileError, match="'lon_inducing' must index distinct rows"):
        load_model(_write(tmp_path / "inducing.npz", a, fix_checksum=True))


def test_a_model_file_error_is_a_value_error_with_the_path() -> None:
    err = ModelFileError("x")
    assert isinstance(err, ValueError)
    with pytest.raises(ModelFileError, match=r"nowhere\.npz"):
        load_model(Path("/nowhere.npz"))


# -- NumPy inference against scikit-learn ---------------------------------------------------------
def test_numpy_inference_matches_sklearn_and_dtc_is_exact_with_all_points() -> None:
    pytest.importorskip("sklearn")
    from udmc_sumo.prediction.igpr import IGPRModel
    from udmc_sumo.prediction.training import (
        GPFitConfig,
        fit_group,
        neg_lml,
        pivoted_cholesky_indices,
        projected_process_matrix,
        sklearn_reference,
    )

    rng = np.random.default_rng(0)
    X = rng.normal(size=(60, 3))
    Y = np.sin(X[:, :1] * 1.5) + 0.3 * X[:, 1:2] * np.arange(1, 5) + rng.normal(0, 0.05, (60, 4))
    fit = fit_group(X, Y, GPFitConfig(n_restarts=1, max_iter=100))
    # Our likelihood gradient is sklearn's (checked at a point away from the optimum).
    from sklearn.gaussian_process import GaussianProcessRegressor
    from sklearn.gaussian_process.kernels import RBF, WhiteKernel
    from sklearn.gaussian_process.kernels import ConstantKernel as C

    gpr = GaussianProcessRegressor(C(1.0) * RBF(np.ones(3)) + WhiteKernel(0.1), alpha=1e-8,
                                   optimizer=None).fit(X, Y)
    theta = gpr.kernel_.theta + 0.2
    lml, grad = gpr.log_marginal_likelihood(theta, eval_gradient=True)
    ours, our_grad = neg_lml(theta, X, Y, linear=False, jitter=1e-8)
    assert -ours == pytest.approx(lml, rel=1e-9)
    np.testing.assert_allclose(-our_grad, grad, rtol=1e-7, atol=1e-9)

    Xq = rng.normal(size=(7, 3))
    ref_mean, ref_std = sklearn_reference(X, fit, Xq)
    # A model whose three groups are this one fit, with every training point as inducing point.
    arrays = {"kind": np.array("vehicle"), "dt": np.array(DT), "horizon": np.array(4),
              "history_len": np.array(15), "x_mean": np.zeros(3), "x_scale": np.ones(3), "X": X,
              "info": np.array("{}"), "feat_centre": np.array("last"), "feat_base": np.array("cv"),
              "feat_heading": np.array("yaw"), "feat_fit_rows": np.array(0),
              "feat_pos_steps": np.array([14]), "feat_yaw_steps": np.array([0]),
              "feat_vel_steps": np.zeros(0, dtype=np.int64),
              "feat_speed_steps": np.zeros(0, dtype=np.int64), "shrink": np.array(0.0)}
    idx = pivoted_cholesky_indices(X, fit, len(X))
    assert sorted(idx.tolist()) == list(range(len(X)))
    params = {"amp2": fit.amp2, "lin_amp2": 0.0, "lin_sigma0": 0.0, "noise": fit.noise,
              "jitter": fit.jitter}
    P = projected_process_matrix(X, params, X / fit.length, idx)
    for g in ("lon", "lat", "yaw"):
        arrays |= {f"{g}_P": P, f"{g}_shrink_P": P[:5, :5],
                   f"{g}_amp2": np.array(fit.amp2), f"{g}_length": fit.length,
                   f"{g}_lin_amp2": np.array(0.0), f"{g}_lin_sigma0": np.array(0.0),
                   f"{g}_noise": np.array(fit.noise), f"{g}_jitter": np.array(fit.jitter),
                   f"{g}_alpha": fit.alpha, f"{g}_y_mean": fit.y_mean, f"{g}_y_std": fit.y_std,
                   f"{g}_inducing": idx}
    mean, std = IGPRModel(arrays).predict_local(Xq)
    np.testing.assert_allclose(mean[..., 0], ref_mean, rtol=1e-8, atol=1e-10)
    np.testing.assert_allclose(std[..., 0], ref_std, rtol=1e-4)  # up to the Kmm jitter


# -- data helpers --------------------------------------------------------------------------------
def test_windows_have_no_gap_between_history_and_future() -> None:
    t = track(5.0, rows=60)
    w = windows_from_track(t, stride=7)
    assert w.shape == (len(range(0, 60 - WINDOW_LEN + 1, 7)), WINDOW_LEN, 5)
    h, f = split_windows(w)
    np.testing.assert_array_equal(h[1], t[7:22])
    np.testing.assert_array_equal(f[1], t[22:32])  # the row right after the last history row
    assert windows_from_track(t[:10]).shape == (0, WINDOW_LEN, 5)


def test_stationary_windows_and_scores() -> None:
    w = np.stack([track(0.0), track(6.0)])
    assert is_stationary(w).tolist() == [True, False]
    h, f = split_windows(w)
    p = make_predictor("cv", "vehicle").predict(h)
    ade, fde = ade_fde(p.mean, f)
    assert ade < 1e-9 and fde < 1e-9
    assert calibration(p.mean, p.std, f) == (1.0, 1.0)


@pytest.mark.skipif(not SV_HISTORY.is_file(),
                    reason="needs ../shared/data/udmc_upstream/sv_history.npy (not in the repo)")
def test_sv_history_yaw_is_restored_to_exact_pi() -> None:
    arr = load_sv_history(SV_HISTORY)
    assert arr.shape == (100, 254, 5)
    assert (np.abs(arr[..., 2]) <= math.pi).all()
    speed = np.hypot(arr[..., 3], arr[..., 4])
    fast = speed > 3.0
    heading = np.arctan2(arr[..., 4], arr[..., 3])
    # With pi restored, the yaw matches the direction of travel of moving cars.
    assert np.median(np.abs(wrap_angle(arr[..., 2][fast] - heading[fast]))) < 0.02
