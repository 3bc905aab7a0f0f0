"""Fitting the IGPR models with scikit-learn (training only; inference never imports this).

One Gaussian process per output group of a model (longitudinal, lateral, yaw deviation over the
10 predicted steps), each with the kernel

    k(x, x') = a^2 exp(-0.5 sum_j ((x_j - x'_j) / l_j)^2) + noise delta(x, x')

on standardised features: an RBF with one length scale per feature (ARD, which also switches
irrelevant features off by growing their scale) plus white noise. An optional linear part
``b^2 (s0^2 + x . x')`` is implemented but off by default (``GPFitConfig.linear``). The outputs of
a group share the kernel and are scaled per column.

The hyperparameters maximise the log marginal likelihood, through
``sklearn.gaussian_process.GaussianProcessRegressor`` with restarts from random points in the
bounds. sklearn's own gradient of the ARD kernel builds an (n, n, d) tensor and takes seconds per
evaluation at n = 1500; the optimizer handed to sklearn evaluates the same likelihood with the
gradient written as matrix products (checked against sklearn's value after the fit).
"""

from __future__ import annotations

import logging
import math
import warnings
from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np
import scipy.linalg as sla
import scipy.optimize

from udmc_sumo.observation import HISTORY_LEN

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class GPFitConfig:
    """Kernel structure, bounds and optimiser settings of one output group's GP."""

    linear: bool = False
    """Add the linear (dot-product) kernel part. Off: it extrapolates without bound, and a
    history unlike any training one (a lane-change jump, a fast car) then got a deviation of
    metres; the RBF alone reverts to the extrapolation there."""
    length_bounds: tuple[float, float] = (1.0, 1e4)
    """Bounds of each ARD length scale [standardised feature units]. The likelihood alone
    drives some scales of the lateral and yaw groups to 0.1 and below (it fits SUMO's
    polyline kinks); held-out windows were predicted best with scales of at least 1 (FDE on
    validation seeds: 0.112 m at 0.1, 0.113 at 0.5, 0.105 at 1, 0.111 at 2)."""
    amp_bounds: tuple[float, float] = (1e-3, 1e3)
    """Bounds of a^2 and b^2 [standardised output units squared]."""
    sigma0_bounds: tuple[float, float] = (1e-3, 1e2)
    """Bounds of the linear part's offset s0."""
    noise_bounds: tuple[float, float] = (1e-6, 1.0)
    """Bounds of the white-noise variance [standardised output units squared]."""
    n_restarts: int = 3
    """Optimiser restarts from random points in the bounds (besides the initial point)."""
    max_iter: int = 300
    """L-BFGS-B iterations per start."""
    jitter: float = 1e-8
    """Added to the kernel diagonal for numerical stability (sklearn's ``alpha``)."""
    seed: int = 0


@dataclass(frozen=True)
class GroupFit:
    """A fitted output group: what the inference needs, in standardised units."""

    amp2: float
    length: np.ndarray
    lin_amp2: float
    lin_sigma0: float
    noise: float
    jitter: float
    alpha: np.ndarray
    """``(n, k)`` (K + (noise + jitter) I)^-1 y for the standardised outputs."""
    y_mean: np.ndarray
    y_std: np.ndarray
    lml: float
    """Log marginal likelihood at the optimum."""
    kernel_repr: str


def _unpack(theta: np.ndarray, d: int, linear: bool) -> tuple[float, np.ndarray, float, float,
                                                              float]:
    p = np.exp(theta)
    if linear:
        return float(p[0]), p[1:1 + d], float(p[1 + d]), float(p[2 + d]), float(p[3 + d])
    return float(p[0]), p[1:1 + d], 0.0, 0.0, float(p[1 + d])


def neg_lml(theta: np.ndarray, X: np.ndarray, Y: np.ndarray, linear: bool, jitter: float,
            gram: np.ndarray | None = None) -> tuple[float, np.ndarray]:
    """Negative log marginal likelihood of standardised ``Y`` (n, k) and its gradient in theta.

    theta = log [a^2, l_1..l_d, (b^2, s0,) noise], the order of sklearn's
    ``C * RBF + C * DotProduct + WhiteKernel``. The likelihood is summed over the k outputs.
    """
    n, d = X.shape
    k_out = Y.shape[1]
    amp2, length, lin2, s0, noise = _unpack(theta, d, linear)
    Xl = X / length
    sq = np.einsum("ij,ij->i", Xl, Xl)
    d2 = np.maximum(sq[:, None] + sq[None, :] - 2.0 * (Xl @ Xl.T), 0.0)
    R = np.exp(-0.5 * d2)
    K = amp2 * R
    if linear:
        G = X @ X.T if gram is None else gram
        K = K + lin2 * (s0**2 + G)
    K[np.diag_indices(n)] += noise + jitter
    try:
        L = sla.cholesky(K, lower=True, check_finite=False)
    except np.linalg.LinAlgError:
        return 1e25, np.zeros_like(theta)
    A = sla.cho_solve((L, True), Y, check_finite=False)
    lml = (-0.5 * float(np.sum(Y * A)) - k_out * float(np.log(np.diag(L)).sum())
           - 0.5 * k_out * n * math.log(2.0 * math.pi))
    Kinv, info = sla.lapack.dpotri(L, lower=1)
    if info != 0:
        return 1e25, np.zeros_like(theta)
    Kinv = np.tril(Kinv) + np.tril(Kinv, -1).T
    W = A @ A.T - k_out * Kinv  # d lml / dK = 0.5 W
    WR = W * R
    grad = np.empty_like(theta)
    grad[0] = 0.5 * amp2 * WR.sum()
    # d K / d log l_j = a^2 R (x_ij - x_kj)^2 / l_j^2; summed against W that is
    # 2 sum_i xl_ij^2 (WR 1)_i - 2 xl_j' WR xl_j, two matrix products instead of an (n, n, d) one.
    row = WR.sum(axis=1)
    grad[1:1 + d] = 0.5 * amp2 * (2.0 * (Xl**2).T @ row - 2.0 * np.einsum(
        "ij,ij->j", Xl, WR @ Xl))
    if linear:
        G = X @ X.T if gram is None else gram
        grad[1 + d] = 0.5 * lin2 * float(np.sum(W * (s0**2 + G)))
        grad[2 + d] = 0.5 * lin2 * 2.0 * s0**2 * float(W.sum())
        grad[3 + d] = 0.5 * noise * float(np.trace(W))
    else:
        grad[1 + d] = 0.5 * noise * float(np.trace(W))
    return -lml, -grad


def standardise(Y: np.ndarray, centre: bool = False
                ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(scaled Y, column offset, column scale) with a guard for constant columns.

    Not centred by default: the targets are deviations from an extrapolation, so a prior mean of
    zero makes the GP fall back to that extrapolation where it has seen nothing alike (a centred
    one would add the training set's average deviation there). The scale is then the root mean
    square rather than the standard deviation.
    """
    mean = Y.mean(axis=0) if centre else np.zeros(Y.shape[1])
    std = np.sqrt(np.mean((Y - mean) ** 2, axis=0))
    std = np.where(std < 1e-12, 1.0, std)
    return (Y - mean) / std, mean, std


def fit_group(X: np.ndarray, Y: np.ndarray, config: GPFitConfig = GPFitConfig(),
              init: GroupFit | None = None) -> GroupFit:
    """Fit one output group's GP on standardised features ``X`` (n, d), raw targets ``Y``.

    ``init`` (e.g. the fit on a subset, with restarts) is the first start of the optimiser.
    """
    from sklearn.exceptions import ConvergenceWarning
    from sklearn.gaussian_process import GaussianProcessRegressor
    from sklearn.gaussian_process.kernels import RBF, DotProduct, WhiteKernel
    from sklearn.gaussian_process.kernels import ConstantKernel as C

    n, d = X.shape
    Ys, y_mean, y_std = standardise(Y)
    def clip(v: float | np.ndarray, bounds: tuple[float, float]) -> float | np.ndarray:
        return np.clip(v, bounds[0] * 1.0001, bounds[1] * 0.9999)

    if init is None:
        p0 = (1.0, np.full(d, 3.0), 0.1, 1.0, 0.05)
    else:
        # An init without a linear part starts the linear amplitude small but inside the bounds.
        p0 = (init.amp2, init.length, max(init.lin_amp2, 1e-2), max(init.lin_sigma0, 1.0),
              init.noise)
    kernel = C(clip(p0[0], config.amp_bounds), config.amp_bounds) * RBF(
        clip(p0[1], config.length_bounds), config.length_bounds)
    if config.linear:
        kernel = kernel + C(clip(p0[2], config.amp_bounds), config.amp_bounds) * DotProduct(
            clip(p0[3], config.sigma0_bounds), config.sigma0_bounds)
    kernel = kernel + WhiteKernel(clip(p0[4], config.noise_bounds), config.noise_bounds)
    names = [h.name for h in kernel.hyperparameters]
    assert names[0].endswith("constant_value") and names[-1].endswith("noise_level"), names
    gram = X @ X.T if config.linear else None
    calls = [0]

    def optimizer(_obj_func, initial_theta, bounds):  # sklearn's optimizer protocol
        def f(theta: np.ndarray) -> tuple[float, np.ndarray]:
            calls[0] += 1
            return neg_lml(theta, X, Ys, config.linear, config.jitter, gram)

        res = scipy.optimize.minimize(f, initial_theta, jac=True, method="L-BFGS-B",
                                      bounds=bounds, options={"maxiter": config.max_iter})
        log.debug("start -> -lml %.3f after %d evaluations", res.fun, res.nfev)
        return res.x, float(res.fun)

    gpr = GaussianProcessRegressor(kernel=kernel, alpha=config.jitter, optimizer=optimizer,
                                   n_restarts_optimizer=config.n_restarts, normalize_y=False,
                                   random_state=config.seed)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", ConvergenceWarning)
        gpr.fit(X, Ys)
    theta = gpr.kernel_.theta
    # The fast likelihood must be the one sklearn defines: check at the optimum.
    ours = -neg_lml(theta, X, Ys, config.linear, config.jitter, gram)[0]
    theirs = float(gpr.log_marginal_likelihood(theta))
    if not math.isclose(ours, theirs, rel_tol=1e-6, abs_tol=1e-6):
        raise RuntimeError(f"fast log marginal likelihood {ours} != sklearn's {theirs}")
    amp2, length, lin2, s0, noise = _unpack(theta, d, config.linear)
    log.info("fitted %s (lml %.2f, %d likelihood evaluations)", gpr.kernel_, theirs, calls[0])
    return GroupFit(amp2=amp2, length=length.copy(), lin_amp2=lin2, lin_sigma0=s0, noise=noise,
                    jitter=config.jitter, alpha=np.asarray(gpr.alpha_, dtype=float).reshape(n, -1),
                    y_mean=y_mean, y_std=y_std, lml=theirs, kernel_repr=str(gpr.kernel_))


def sklearn_reference(X: np.ndarray, fit: GroupFit, Xq: np.ndarray
                      ) -> tuple[np.ndarray, np.ndarray]:
    """sklearn's own exact prediction (mean, std of y incl. noise) for ``fit``, in raw units.

    Used to check the NumPy inference; refits nothing (``optimizer=None``).
    """
    from sklearn.gaussian_process import GaussianProcessRegressor
    from sklearn.gaussian_process.kernels import RBF, DotProduct, WhiteKernel
    from sklearn.gaussian_process.kernels import ConstantKernel as C

    kernel = C(fit.amp2, "fixed") * RBF(fit.length, "fixed")
    if fit.lin_amp2 > 0:
        kernel = kernel + C(fit.lin_amp2, "fixed") * DotProduct(fit.lin_sigma0, "fixed")
    kernel = kernel + WhiteKernel(fit.noise, "fixed")
    gpr = GaussianProcessRegressor(kernel=kernel, alpha=fit.jitter, optimizer=None)
    gpr.fit(X, fit.alpha * 0.0 + 1.0)  # placeholder targets: we only need the factorisation
    gpr.alpha_ = fit.alpha
    mean, std = gpr.predict(Xq, return_std=True)
    mean = mean.reshape(len(Xq), -1) * fit.y_std + fit.y_mean
    std = std.reshape(len(Xq), -1) * fit.y_std if std.ndim == 2 else std[:, None] * fit.y_std
    return mean, std


def pivoted_cholesky_indices(X: np.ndarray, fit: GroupFit, m: int) -> np.ndarray:
    """``m`` training rows chosen greedily where the kernel is least explained by those already
    chosen (partial pivoted Cholesky): the inducing points of the fast predictive variance."""
    n = len(X)
    m = min(m, n)
    Xl = X / fit.length
    diag = np.full(n, fit.amp2) + (fit.lin_amp2 * (fit.lin_sigma0**2 + np.einsum(
        "ij,ij->i", X, X)) if fit.lin_amp2 > 0 else 0.0)
    F = np.zeros((m, n))
    chosen: list[int] = []
    free = np.ones(n, dtype=bool)
    for j in range(m):
        i = int(np.argmax(np.where(free, diag, -np.inf)))
        chosen.append(i)
        free[i] = False
        if diag[i] <= 1e-12:
            # The kernel is already spanned: any further point adds nothing; keep the count.
            continue
        d2 = np.sum((Xl - Xl[i]) ** 2, axis=1)
        col = fit.amp2 * np.exp(-0.5 * d2)
        if fit.lin_amp2 > 0:
            col = col + fit.lin_amp2 * (fit.lin_sigma0**2 + X @ X[i])
        col = (col - F[:j].T @ F[:j, i]) / math.sqrt(diag[i])
        F[j] = col
        diag = np.maximum(diag - col**2, 0.0)
    return np.asarray(chosen, dtype=np.int64)


# -- choosing the training windows ---------------------------------------------------------------
CATEGORIES = ("stationary", "jump", "jump_hist", "turn", "accel", "brake", "cruise")
"""Window categories, in order of precedence (a turning and braking history counts as turn).

All but ``jump`` are judged on the history alone: choosing training windows by what their
future does (say, more windows that brake) would teach the GP that histories like theirs brake
more often than they do, i.e. bias its mean. ``jump``: a jump in the future; ``jump_hist``: one
in the history."""

DEFAULT_QUOTAS: dict[str, float] = {"stationary": 0.05, "jump": 0.0, "jump_hist": 0.02,
                                    "turn": 0.30, "accel": 0.20, "brake": 0.20, "cruise": 0.23}
"""Share of the training set per category; what a category lacks goes to the others.

Future jumps (SUMO's instantaneous lane changes, pedestrians moved between lanes) cannot be
foreseen from the history; as outliers of metres they would dominate the scaled lateral
target, so they are left out (the one selection by outcome, about 0.5% of the windows). Jumps in
the history are kept, so the GP learns to carry on after one."""


@dataclass(frozen=True)
class CategoryThresholds:
    """How windows are sorted into categories (on their 15 history rows)."""

    turn: float = 0.05
    """Summed yaw change over the history that makes it a turn [rad]."""
    speed_change: float = 0.3
    """Speed change over the history that makes it accelerating or braking [m/s]."""
    jump: float = 0.5
    """A step farther than speed * dt plus this is a jump (SUMO's instant lane change, a
    pedestrian moved between lanes) [m]."""
    stationary_speed: float = 0.2
    """A history whose speeds all stay below this is stationary [m/s]."""


def categorise(windows: np.ndarray, dt: float = 0.05,
               thresholds: CategoryThresholds = CategoryThresholds()) -> np.ndarray:
    """``(N,)`` category index into ``CATEGORIES`` of each ``(N, 25, 5)`` window."""
    from udmc_sumo.prediction.base import wrap_angle

    w = np.asarray(windows, dtype=float)
    hist = w[:, :HISTORY_LEN]
    speed = np.hypot(w[..., 3], w[..., 4])
    step = np.hypot(np.diff(w[..., 0], axis=1), np.diff(w[..., 1], axis=1))
    jumps = step > speed[:, 1:] * dt + thresholds.jump
    n_hist = HISTORY_LEN - 1  # steps between history rows; the rest end in the future
    jump_future = jumps[:, n_hist:].any(axis=1)
    jump_hist = jumps[:, :n_hist].any(axis=1)
    dyaw = np.abs(wrap_angle(np.diff(hist[..., 2], axis=1))).sum(axis=1)
    h_speed = speed[:, :HISTORY_LEN]
    dv = h_speed[:, -1] - h_speed[:, 0]
    cat = np.full(len(w), CATEGORIES.index("cruise"))
    cat[dv < -thresholds.speed_change] = CATEGORIES.index("brake")
    cat[dv > thresholds.speed_change] = CATEGORIES.index("accel")
    cat[dyaw > thresholds.turn] = CATEGORIES.index("turn")
    cat[h_speed.max(axis=1) < thresholds.stationary_speed] = CATEGORIES.index("stationary")
    cat[jump_hist] = CATEGORIES.index("jump_hist")
    cat[jump_future] = CATEGORIES.index("jump")
    return cat


def select_windows(categories: np.ndarray, n: int, quotas: dict[str, float] = DEFAULT_QUOTAS,
                   seed: int = 0) -> np.ndarray:
    """Indices of ``n`` windows drawn per category by ``quotas`` (uniformly within one)."""
    rng = np.random.default_rng(seed)
    pools = {c: rng.permutation(np.flatnonzero(categories == i))
             for i, c in enumerate(CATEGORIES)}
    want = {c: round(n * quotas.get(c, 0.0)) for c in CATEGORIES}
    take = {c: min(want[c], len(pools[c])) for c in CATEGORIES}
    # Categories short of windows hand their share to the others in proportion to the quotas;
    # a category with quota 0 is never drawn.
    target = min(n, sum(len(pools[c]) for c in CATEGORIES if quotas.get(c, 0.0) > 0))
    while sum(take.values()) < target:
        spare = [c for c in CATEGORIES if quotas.get(c, 0.0) > 0 and take[c] < len(pools[c])]
        short = target - sum(take.values())
        weights = np.array([quotas[c] for c in spare])
        extra = np.maximum(1, np.floor(short * weights / weights.sum())).astype(int)
        for c, e in zip(spare, extra, strict=True):
            take[c] = min(len(pools[c]), take[c] + int(e), take[c] + target - sum(take.values()))
    idx = np.concatenate([pools[c][:take[c]] for c in CATEGORIES])
    if len(idx) > n:
        idx = rng.choice(idx, size=n, replace=False)
    return np.sort(idx)


def projected_process_matrix(X: np.ndarray, g: Mapping[str, np.ndarray], Xl: np.ndarray,
                             idx: np.ndarray) -> np.ndarray:
    """P = Kmm^-1 - s^2 (s^2 Kmm + Kmn Knm)^-1, via Cholesky factors (stable)."""
    amp2, lin2, s0 = float(g["amp2"]), float(g["lin_amp2"]), float(g["lin_sigma0"])
    noise = float(g["noise"]) + float(g["jitter"])
    Zl = Xl[idx]
    d2 = np.maximum(np.sum(Zl**2, 1)[:, None] + np.sum(Xl**2, 1)[None, :] - 2.0 * Zl @ Xl.T, 0.0)
    Kmn = amp2 * np.exp(-0.5 * d2) + lin2 * (s0**2 + X[idx] @ X.T)
    Kmm = Kmn[:, idx]
    m = len(idx)
    Lm = sla.cholesky(Kmm + 1e-8 * np.trace(Kmm) / m * np.eye(m), lower=True)
    A = sla.solve_triangular(Lm, Kmn, lower=True)
    B = np.eye(m) + A @ A.T / noise
    inner = np.eye(m) - sla.cho_solve(sla.cho_factor(B, lower=True), np.eye(m))
    T1 = sla.solve_triangular(Lm, inner, lower=True, trans="T")
    P = sla.solve_triangular(Lm, T1.T, lower=True, trans="T").T
    return 0.5 * (P + P.T)


def _rbf(A: np.ndarray, B: np.ndarray, fit: GroupFit) -> np.ndarray:
    Al, Bl = A / fit.length, B / fit.length
    d2 = np.sum(Al**2, 1)[:, None] + np.sum(Bl**2, 1)[None, :] - 2.0 * Al @ Bl.T
    K = fit.amp2 * np.exp(-0.5 * np.maximum(d2, 0.0))
    if fit.lin_amp2 > 0:
        K += fit.lin_amp2 * (fit.lin_sigma0**2 + A @ B.T)
    return K


def exact_latent_var(X: np.ndarray, fit: GroupFit, Xq: np.ndarray) -> np.ndarray:
    """Exact GP variance of the latent function at ``Xq`` [standardised units]."""
    K = _rbf(X, X, fit)
    K[np.diag_indices_from(K)] += fit.noise + fit.jitter
    L = sla.cholesky(K, lower=True)
    Kq = _rbf(Xq, X, fit)
    v = sla.solve_triangular(L, Kq.T, lower=True)
    kqq = fit.amp2 + (fit.lin_amp2 * (fit.lin_sigma0**2 + np.sum(Xq**2, 1))
                      if fit.lin_amp2 > 0 else 0.0)
    return np.maximum(kqq - np.sum(v * v, axis=0), 0.0)


def dtc_latent_var(X: np.ndarray, fit: GroupFit, idx: np.ndarray, Xq: np.ndarray
                   ) -> np.ndarray:
    """Projected-process (DTC) variance on inducing rows ``idx`` (what inference computes)."""
    g = {"amp2": fit.amp2, "lin_amp2": fit.lin_amp2, "lin_sigma0": fit.lin_sigma0,
         "noise": fit.noise, "jitter": fit.jitter}
    P = projected_process_matrix(X, g, X / fit.length, idx)
    Km = _rbf(Xq, X[idx], fit)
    kqq = fit.amp2 + (fit.lin_amp2 * (fit.lin_sigma0**2 + np.sum(Xq**2, 1))
                      if fit.lin_amp2 > 0 else 0.0)
    return np.maximum(kqq - np.einsum("ij,jk,ik->i", Km, P, Km), 0.0)


@dataclass(frozen=True)
class InducingChoice:
    """The inducing points picked for one group and how close their std is to the exact one."""

    indices: np.ndarray
    median_rel: float
    """Median of |DTC std / exact std - 1| on the check queries."""
    p95_rel: float
    """Its 95th percentile."""


def choose_inducing(X: np.ndarray, fit: GroupFit, Xq: np.ndarray,
                    sizes: tuple[int, ...] = (200, 300, 400, 500, 600, 700),
                    tolerance: float = 0.05) -> InducingChoice:
    """The smallest inducing set (of ``sizes``, pivoted-Cholesky order) whose predictive std
    (noise included) is within ``tolerance`` of the exact one for 95% of ``Xq``; the largest
    size if none is. Each size costs inference time in proportion to its square."""
    exact = np.sqrt(exact_latent_var(X, fit, Xq) + fit.noise + fit.jitter)
    order = pivoted_cholesky_indices(X, fit, max(sizes))
    best = None
    for m in sizes:
        idx = order[:m]
        dtc = np.sqrt(dtc_latent_var(X, fit, idx, Xq) + fit.noise + fit.jitter)
        rel = np.abs(dtc / exact - 1.0)
        best = InducingChoice(indices=idx, median_rel=float(np.median(rel)),
                              p95_rel=float(np.percentile(rel, 95)))
        if best.p95_rel <= tolerance:
            break
    assert best is not None
    return best
