"""IGPR inference in NumPy from a model file: no scikit-learn object at run time.

A model (one per agent kind) holds, for each output group (``lon``, ``lat``, ``yaw``: the
deviation of the next 10 agent-frame positions and yaws from the extrapolation, see
``features.py``), the fitted kernel hyperparameters, the standardised training inputs and the
vector ``alpha = (K + noise I)^-1 y``. The predictive mean is then one kernel row per agent times
``alpha``: exactly the GP mean.

The predictive variance of an exact GP costs a solve with the full n x n factor per agent (about
2.5 ms for 30 agents at n = 1500 here, per group, memory bound). We use the projected-process
(DTC) variance on ``m`` inducing points instead, a subset of the training inputs chosen by
pivoted Cholesky when training (Quinonero-Candela & Rasmussen 2005): with the kernel row to the
inducing points (a column subset of the row the mean needs anyway) it costs one m x m product.
It equals the exact variance when m = n; ``scripts/train_predictors.py`` sizes m per group (the
smallest of 200..300 within 5% of the exact std for 95% of held-out windows, else 300: the stored m
x m matrix and the time grow as m^2) and prints the deviation. Variances include the fitted white
noise, so they describe where the true future lies, not only where the mean function does. The m x
m matrix ``P`` of that variance is computed when training and stored in the file: loading
factorises nothing.

Fallback where the model does not know: the learned deviation is scaled by
``(1 - var_f / a^2)^shrink`` (``var_f`` the latent variance on the group's first
``shrink_m`` inducing points, ``a^2`` the prior variance), so it fades to the bare extrapolation
as a history leaves the training data, faster than the RBF mean alone returns to its zero prior.
The few inducing points keep this cheap enough for the mean-only path (a prefix of the pivoted
Cholesky order; fewer points overstate var_f, which errs towards the extrapolation).

File format (``.npz``, ``FORMAT_VERSION``): see ``REQUIRED_KEYS``/``GROUP_KEYS``;
``<g>_std_scale`` (horizon,), the std's calibration factors (``std_calibration.py``), is optional
(absent, as in files written before it: 1). ``checksum`` is the SHA-256 of every other array
(name, dtype, shape, bytes, in name order). ``load_model`` checks
version, keys, checksum and shapes and raises ``ModelFileError`` with one line that says which.
"""

from __future__ import annotations

import hashlib
import logging
import zipfile
from collections.abc import Mapping
from dataclasses import dataclass
from functools import cache
from pathlib import Path

import numpy as np

from udmc_sumo.observation import HISTORY_LEN
from udmc_sumo.prediction.base import (
    DEFAULT_DT,
    DEFAULT_HORIZON,
    Prediction,
    PredictionKind,
)
from udmc_sumo.prediction.features import FeatureConfig, features, residual_prediction

log = logging.getLogger(__name__)

FORMAT_VERSION = 2
"""Bump when the meaning or layout of a model file changes."""
GROUPS = ("lon", "lat", "yaw")
"""Output groups, the last axis of a local prediction ``[lon, lat, dyaw]``."""
MODELS_DIR = Path(__file__).resolve().parent / "models"
"""Where the shipped models live (inside the package, so a wheel carries them)."""

_LOG_KERNEL_FLOOR = -60.0

REQUIRED_KEYS = ("format_version", "kind", "dt", "history_len", "horizon", "x_mean", "x_scale",
                 "X", "info", "checksum", "feat_centre", "feat_base", "feat_heading",
                 "feat_fit_rows", "feat_pos_steps", "feat_yaw_steps", "feat_vel_steps",
                 "feat_speed_steps", "shrink")
GROUP_KEYS = ("amp2", "length", "lin_amp2", "lin_sigma0", "noise", "jitter", "alpha", "y_mean",
              "y_std", "inducing", "P", "shrink_P")


class ModelFileError(ValueError):
    """A model file is missing, unreadable or inconsistent (the message says what and where)."""


def shipped_model_path(kind: PredictionKind | str) -> Path:
    return MODELS_DIR / f"{PredictionKind.parse(kind).value}.npz"


def checksum(arrays: Mapping[str, np.ndarray]) -> str:
    """SHA-256 over every array except ``checksum``: name, dtype, shape and bytes."""
    h = hashlib.sha256()
    for key in sorted(k for k in arrays if k != "checksum"):
        a = np.ascontiguousarray(arrays[key])
        h.update(key.encode())
        h.update(a.dtype.str.encode())
        h.update(repr(a.shape).encode())
        h.update(a.tobytes())
    return h.hexdigest()


def save_model(path: Path, arrays: Mapping[str, np.ndarray]) -> Path:
    """Write ``arrays`` plus version and checksum to ``path``; validates by loading it back."""
    out = {k: np.asarray(v) for k, v in arrays.items()}
    out["format_version"] = np.array(FORMAT_VERSION, dtype=np.int64)
    out["checksum"] = np.array(checksum(out))
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(path.name + ".tmp.npz")
    np.savez_compressed(tmp, **out)
    tmp.replace(path)
    load_model(path)
    return path


@dataclass(frozen=True)
class _Group:
    """One output group, precomputed for fast queries."""

    Xl: np.ndarray
    """Training inputs divided by the length scales (n, d)."""
    Xl_sq: np.ndarray
    length: np.ndarray
    amp2: float
    lin_amp2: float
    lin_sigma0: float
    noise_total: float
    alpha_y: np.ndarray
    """``alpha * y_std`` (n, horizon): the mean in raw units is ``K alpha_y + y_mean``."""
    y_mean: np.ndarray
    y_std: np.ndarray
    inducing: np.ndarray
    P: np.ndarray
    """(m, m) with var_f(x) = k(x, x) - k_m(x)' P k_m(x)."""
    shrink_P: np.ndarray
    """The same on the first ``shrink_m`` inducing points (for the fallback weight)."""


class IGPRModel:
    """A loaded model file, ready for batched queries."""

    def __init__(self, arrays: Mapping[str, np.ndarray], source: str = "<arrays>") -> None:
        self.source = source
        self.kind = PredictionKind.parse(str(arrays["kind"]))
        self.dt = float(arrays["dt"])
        self.horizon = int(arrays["horizon"])
        self.features = FeatureConfig.from_arrays(dict(arrays))
        self.x_mean = np.asarray(arrays["x_mean"], dtype=float)
        self.x_scale = np.asarray(arrays["x_scale"], dtype=float)
        self.X = np.asarray(arrays["X"], dtype=float)
        self.info = str(arrays["info"])
        self.shrink = float(arrays["shrink"])
        self.uses_linear = False
        groups = []
        for name in GROUPS:
            g = {k: np.asarray(arrays[f"{name}_{k}"]) for k in GROUP_KEYS}
            length = g["length"].astype(float)
            Xl = self.X / length
            idx = g["inducing"].astype(np.int64)
            self.uses_linear |= float(g["lin_amp2"]) > 0
            groups.append(_Group(
                Xl=Xl, Xl_sq=np.sum(Xl**2, axis=1), length=length, amp2=float(g["amp2"]),
                lin_amp2=float(g["lin_amp2"]), lin_sigma0=float(g["lin_sigma0"]),
                noise_total=float(g["noise"]) + float(g["jitter"]),
                alpha_y=g["alpha"].astype(float) * g["y_std"].astype(float),
                y_mean=g["y_mean"].astype(float), y_std=g["y_std"].astype(float),
                inducing=idx, P=g["P"].astype(float), shrink_P=g["shrink_P"].astype(float)))
        self.groups = tuple(groups)
        self._std_scale = np.stack([
            np.asarray(arrays[f"{g}_std_scale"], dtype=float) if f"{g}_std_scale" in arrays
            else np.ones(self.horizon) for g in GROUPS])
        # Batched queries: per group, the training points are reordered so that its inducing
        # points come first (the kernel row to them is then a slice of the row the mean needs),
        # and the squared distance is folded into one matrix product:
        # log(a^2) - |z - x|^2 / 2 = [z, 1, -|z|^2/2] . [x, log(a^2) - |x|^2/2, 1].
        self._perm = [np.concatenate([g.inducing, np.setdiff1d(np.arange(self.n_train),
                                                                 g.inducing)])
                      for g in groups]
        self._XT = np.stack([np.vstack([g.Xl[p].T, (np.log(g.amp2) - 0.5 * g.Xl_sq[p])[None],
                                        np.ones((1, self.n_train))])
                             for g, p in zip(groups, self._perm, strict=True)])
        self._inv_length = np.stack([1.0 / g.length for g in groups])
        self._alpha = np.stack([g.alpha_y[p] for g, p in zip(groups, self._perm, strict=True)])
        self._y_mean = np.stack([g.y_mean for g in groups])
        self._y_std = np.stack([g.y_std for g in groups])
        self._amp2 = np.array([g.amp2 for g in groups])
        self._noise = np.array([g.noise_total for g in groups])
        self._shrink_P = np.stack([g.shrink_P for g in groups]) if self.shrink > 0 else None
        # A group the transfer gate dropped has alpha = 0: its mean is the prior mean, and a
        # query that wants means only needs no kernel row at all.
        self.learns_mean = bool(any(np.any(g.alpha_y != 0) for g in groups))
        self._variance_columns = max(len(g.inducing) for g in groups)

    @property
    def n_train(self) -> int:
        return int(self.X.shape[0])

    def std_scale(self, group: str) -> np.ndarray:
        """The calibration factors (horizon,) on group ``group``'s std (1 if uncalibrated)."""
        return self._std_scale[GROUPS.index(group)].copy()

    def inputs(self, h: np.ndarray) -> np.ndarray:
        """Standardised GP inputs of histories ``h`` (n, 15, 5)."""
        return (features(h, self.features, self.dt) - self.x_mean) / self.x_scale

    def predict_local(self, Z: np.ndarray, horizon: int | None = None, with_std: bool = True,
                      shrink: bool = True) -> tuple[np.ndarray, np.ndarray]:
        """Mean and std ``(n, horizon, 3)`` of the deviation from the extrapolation for
        standardised inputs ``Z`` (n, d), agent frame ``[lon, lat, dyaw]``. Without
        ``with_std`` the std is NaN: the variance's ``K P K^T`` is 85 % of the time. Without
        ``shrink`` the mean is the plain GP mean (no fallback weight)."""
        k = self.horizon if horizon is None else horizon
        n = len(Z)
        prior = None if self.learns_mean else np.repeat(self._y_mean[:, None, :k], n, axis=1)
        if prior is not None and not with_std:
            return np.moveaxis(prior, 0, -1), np.full((n, k, 3), np.nan)
        Zl = Z[None, :, :] * self._inv_length[:, None, :]  # (3, n, d)
        Zaug = np.concatenate([Zl, np.ones((3, n, 1)),
                               -0.5 * np.einsum("gij,gij->gi", Zl, Zl)[:, :, None]], axis=2)
        # Without a learned mean (alpha = 0) only the kernel row to the inducing points, which
        # come first, enters the result: the variance's (vehicle model: 300 of 2550 columns).
        # The linear kernel's rows are kept whole.
        cols = self.n_train if self.learns_mean or self.uses_linear else self._variance_columns
        K = np.matmul(Zaug, self._XT[:, :, :cols])  # (3, n, cols): log of the kernel row
        # exp underflows slowly (20x) far into the negatives, as for an agent unlike any
        # training one; below exp(-60) a kernel value is nothing anyway.
        np.maximum(K, _LOG_KERNEL_FLOOR, out=K)
        np.exp(K, out=K)
        mean = prior if prior is not None else (np.matmul(K, self._alpha[:, :, :k])
                                                + self._y_mean[:, None, :k])
        lin_rows: list[np.ndarray] = []
        if self.uses_linear:
            lin = Z @ self.X.T
            for j, g in enumerate(self.groups):
                lin_rows.append(g.lin_amp2 * (g.lin_sigma0**2 + lin[:, self._perm[j]]))
                mean[j] += lin_rows[j] @ self._alpha[j, :, :k]
        if shrink and self._shrink_P is not None and prior is None:  # a prior needs no weight
            ms = self._shrink_P.shape[1]
            Ks = K[:, :, :ms]
            frac = np.einsum("gij,gij->gi", np.matmul(Ks, self._shrink_P), Ks) / self._amp2[:, None]
            weight = np.clip(frac, 0.0, 1.0) ** self.shrink  # 1 - var_f / a^2
            mean = (mean - self._y_mean[:, None, :k]) * weight[:, :, None] + self._y_mean[:, None,
                                                                                       :k]
        if not with_std:
            return np.moveaxis(mean, 0, -1), np.full((n, k, 3), np.nan)
        var_f = np.empty((3, n))
        for j, g in enumerate(self.groups):
            Km = K[j, :, :len(g.inducing)]
            kqq: float | np.ndarray = g.amp2
            if lin_rows:
                Km = Km + lin_rows[j][:, :len(g.inducing)]
                kqq = g.amp2 + g.lin_amp2 * (g.lin_sigma0**2 + np.sum(Z**2, axis=1))
            var_f[j] = kqq - np.einsum("ij,ij->i", Km @ g.P, Km)
        sd = np.sqrt(np.maximum(var_f, 0.0) + self._noise[:, None])  # (3, n)
        std = sd[:, :, None] * (self._y_std * self._std_scale)[:, None, :k]
        return np.moveaxis(mean, 0, -1), np.moveaxis(std, 0, -1)


class IGPRPredictor:
    """The ``igpr`` predictor: batched, mean and std of every predicted state."""

    name = "igpr"

    def __init__(self, model: IGPRModel) -> None:
        self.model = model
        self.kind = model.kind

    @classmethod
    def shipped(cls, kind: PredictionKind | str) -> IGPRPredictor:
        """The model shipped in the package for ``kind``."""
        return cls(load_model(shipped_model_path(kind)))

    @classmethod
    def from_file(cls, path: Path | str) -> IGPRPredictor:
        return cls(load_model(Path(path)))

    def predict(self, histories: np.ndarray, dt: float = DEFAULT_DT,
                horizon: int = DEFAULT_HORIZON, *, with_std: bool = True) -> Prediction:
        m = self.model
        # Without a learned mean a mean-only query reads no inputs: skip computing them.
        needs_inputs = with_std or m.learns_mean
        return residual_prediction(
            "IGPR", histories, dt, horizon, m.dt, m.horizon, m.features,
            lambda h: m.predict_local(m.inputs(h) if needs_inputs else np.zeros((len(h), 0)),
                                      horizon, with_std))


# -- loading and checking ---------------------------------------------------------------------
def read_arrays(path: Path) -> dict[str, np.ndarray]:
    """The arrays of a model file, unchecked (``load_model`` checks them)."""
    if not path.is_file():
        raise ModelFileError(f"{path}: model file not found (train one with "
                             "scripts/train_predictors.py)")
    try:
        with np.load(path, allow_pickle=False) as z:
            return {k: z[k] for k in z.files}
    except (zipfile.BadZipFile, OSError, ValueError, EOFError, KeyError) as exc:
        raise ModelFileError(f"{path}: not a readable model file ({type(exc).__name__}: "
                             f"{exc})") from None


def validate(arrays: Mapping[str, np.ndarray], source: str) -> None:
    """Raise ``ModelFileError`` unless ``arrays`` are a complete, intact, consistent model."""
    if "format_version" not in arrays:
        raise ModelFileError(f"{source}: missing key 'format_version' (not an IGPR model file?)")
    version = int(np.asarray(arrays["format_version"]))
    if version != FORMAT_VERSION:
        raise ModelFileError(f"{source}: format version {version}, this code reads version "
                             f"{FORMAT_VERSION} (retrain with scripts/train_predictors.py)")
    required = [*REQUIRED_KEYS, *(f"{g}_{k}" for g in GROUPS for k in GROUP_KEYS)]
    missing = [k for k in required if k not in arrays]
    if missing:
        raise ModelFileError(f"{source}: missing key '{missing[0]}'"
                             + (f" (and {len(missing) - 1} more)" if len(missing) > 1 else ""))
    stored = str(np.asarray(arrays["checksum"]))
    actual = checksum(arrays)
    if stored != actual:
        raise ModelFileError(f"{source}: checksum mismatch (stored {stored[:12]}..., content "
                             f"{actual[:12]}...): the file is corrupt or was edited")
    try:
        cfg = FeatureConfig.from_arrays(dict(arrays))
        kind = PredictionKind.parse(str(arrays["kind"]))
    except (ValueError, TypeError) as exc:
        raise ModelFileError(f"{source}: bad feature settings or kind: {exc}") from None
    d, horizon = cfg.n_features, int(arrays["horizon"])
    n = int(np.asarray(arrays["X"]).shape[0]) if np.asarray(arrays["X"]).ndim == 2 else -1
    expected: dict[str, tuple[int, ...]] = {"X": (n, d), "x_mean": (d,), "x_scale": (d,),
                                            "dt": (), "horizon": (), "history_len": (),
                                            "shrink": ()}
    for g in GROUPS:
        expected |= {f"{g}_length": (d,), f"{g}_alpha": (n, horizon), f"{g}_y_mean": (horizon,),
                     f"{g}_y_std": (horizon,), f"{g}_amp2": (), f"{g}_lin_amp2": (),
                     f"{g}_lin_sigma0": (), f"{g}_noise": (), f"{g}_jitter": ()}
        if f"{g}_std_scale" in arrays:
            expected[f"{g}_std_scale"] = (horizon,)
    for key, shape in expected.items():
        got = tuple(np.asarray(arrays[key]).shape)
        if got != shape or n < 1:
            raise ModelFileError(f"{source}: shape mismatch: '{key}' is {got}, expected {shape} "
                                 f"(n = {n} training inputs, d = {d} features, horizon "
                                 f"{horizon})")
    if int(arrays["history_len"]) != HISTORY_LEN:
        raise ModelFileError(f"{source}: history_len {int(arrays['history_len'])}, the "
                             f"observation keeps {HISTORY_LEN}")
    for g in GROUPS:
        idx = np.asarray(arrays[f"{g}_inducing"])
        if (idx.ndim != 1 or len(idx) == 0 or idx.dtype.kind not in "iu" or idx.min() < 0
                or idx.max() >= n or len(np.unique(idx)) != len(idx)):
            raise ModelFileError(f"{source}: '{g}_inducing' must index distinct rows of the "
                                 f"{n} training inputs")
        m, ms = len(idx), np.asarray(arrays[f"{g}_shrink_P"]).shape
        if np.asarray(arrays[f"{g}_P"]).shape != (m, m) or len(ms) != 2 or ms[0] != ms[1] or \
                not 1 <= ms[0] <= m:
            raise ModelFileError(f"{source}: '{g}_P' must be ({m}, {m}) and '{g}_shrink_P' "
                                 f"square and at most that, got "
                                 f"{np.asarray(arrays[f'{g}_P']).shape} and {ms}")
    for g in GROUPS:
        if f"{g}_std_scale" in arrays and not np.all(np.asarray(arrays[f"{g}_std_scale"]) > 0):
            raise ModelFileError(f"{source}: '{g}_std_scale' must be positive")
    numeric = [k for k in arrays if np.asarray(arrays[k]).dtype.kind == "f"]
    bad = [k for k in numeric if not np.isfinite(np.asarray(arrays[k])).all()]
    if bad:
        raise ModelFileError(f"{source}: non-finite values in '{bad[0]}'")
    log.debug("%s: %s model, %d training inputs", source, kind.value, n)


def load_model(path: Path | str) -> IGPRModel:
    """Read, check and prepare a model file (cached per path and modification time)."""
    path = Path(path).resolve()
    try:
        st = path.stat()
    except OSError:
        return _load(path, -1, -1)
    return _load(path, st.st_mtime_ns, st.st_size)


@cache
def _load(path: Path, _mtime_ns: int, _size: int) -> IGPRModel:
    arrays = read_arrays(path)
    validate(arrays, str(path))
    try:
        return IGPRModel(arrays, str(path))
    except (np.linalg.LinAlgError, ValueError) as exc:
        raise ModelFileError(f"{path}: model does not factorise ({exc})") from None
