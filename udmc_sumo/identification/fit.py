"""Fit kf, kr, lf, lr, m, Iz of eq. (1) (``eq:bicycle_dynamics``) to a driving log with SLSQP.

The problem the paper's Sec. V-B states, with bounds that describe a car and can all hold at once:
lf + lr equal to the wheelbase (an equality), cornering stiffnesses negative (the model's sign
convention, see ``udmc_sumo.vehicle``), lf and lr each a share of the wheelbase, mass and inertia
in given ranges. The variables are the parameters divided by the initial guess, so each is near 1
and SLSQP's finite-difference gradients and its quasi-Newton matrix are well scaled.

The cost is the weighted squared prediction error of the states, ``horizon`` steps ahead from
every valid sample with the log's own controls (``horizon = 1``: one-step error). Eq. (1) is
unchanged by scaling kf, kr, m and Iz together (vy and omega depend on kf/m, kr/m, kf/Iz, kr/Iz
only), so a log alone cannot tell the mass: it must be given (``mass``) or the result is one
member of that family, within the mass range.
"""

from __future__ import annotations

import dataclasses
import logging
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from udmc_sumo.identification.drive_log import STATE_COLUMNS, DriveLog, DriveLogError
from udmc_sumo.sim.plant import IDENTIFIED, params_dict
from udmc_sumo.vehicle import VehicleParams, step_components

log = logging.getLogger(__name__)

_YAW = STATE_COLUMNS.index("yaw")

_SCALE_FLOOR = np.array([1e-3, 1e-3, 1e-4, 1e-3, 1e-3, 1e-4])
"""Smallest residual scale per state [m, m, rad, m/s, m/s, rad/s]: a channel that never moves
in the log must not get an unbounded weight."""


@dataclass(frozen=True)
class FitConfig:
    wheelbase: float = VehicleParams().lf + VehicleParams().lr
    """lf + lr [m] (the equality constraint)."""
    horizon: int = 1
    """Prediction steps of the cost: 1 is the one-step error, K > 1 the K-step error."""
    mass: float | None = None
    """[kg] the mass when it is known (weighed); None: free within ``mass_range``."""
    mass_range: tuple[float, float] = (800.0, 3000.0)
    inertia_range: tuple[float, float] = (500.0, 6000.0)
    """[kg m^2] range of Iz."""
    stiffness_range: tuple[float, float] = (10_000.0, 400_000.0)
    """[N/rad] range of |kf| and |kr| (both are negative in the model)."""
    axle_share: tuple[float, float] = (0.25, 0.75)
    """Range of lf / wheelbase and lr / wheelbase: a centre of mass between the axles."""
    test_fraction: float = 0.3
    """Last part of the log held out to report the fit error on."""
    v_min: float = 1.0
    """[m/s] samples slower than this are left out (at standstill eq. 1 has nothing to fit)."""
    max_iter: int = 300

    def __post_init__(self) -> None:
        if not (self.wheelbase > 0 and np.isfinite(self.wheelbase)):
            raise ValueError(f"FitConfig.wheelbase must be positive, got {self.wheelbase!r}")
        if not (isinstance(self.horizon, int) and 1 <= self.horizon <= 200):
            raise ValueError(f"FitConfig.horizon must be an integer in [1, 200], "
                             f"got {self.horizon!r}")
        for name in ("mass_range", "inertia_range", "stiffness_range", "axle_share"):
            lo, hi = getattr(self, name)
            if not (0 < lo <= hi and np.isfinite(hi)):
                raise ValueError(f"FitConfig.{name} must be 0 < low <= high, got {(lo, hi)}")
        if self.axle_share[1] >= 1 or self.axle_share[0] + self.axle_share[1] < 1:
            raise ValueError(f"FitConfig.axle_share must allow lf + lr = wheelbase inside "
                             f"(0, 1), got {self.axle_share}")
        if self.mass is not None and not (self.mass > 0 and np.isfinite(self.mass)):
            raise ValueError(f"FitConfig.mass must be positive, got {self.mass!r}")
        if not 0 < self.test_fraction < 1:
            raise ValueError(f"FitConfig.test_fraction must be in (0, 1), "
                             f"got {self.test_fraction!r}")


@dataclass
class FitResult:
    params: VehicleParams
    initial: VehicleParams
    success: bool
    message: str
    iterations: int
    cost: float
    train_samples: int
    test_samples: int
    rmse_test: dict[str, float]
    rmse_test_initial: dict[str, float]
    bounds: dict[str, list[float]] = field(default_factory=dict)
    notes: list[str] = field(default_factory=list)

    def as_json(self, config: FitConfig) -> dict[str, Any]:
        return {
            "params": params_dict(self.params),
            "fit": {
                "method": "one-step" if config.horizon == 1 else "multi-step",
                "horizon": config.horizon, "wheelbase": config.wheelbase,
                "mass_given": config.mass is not None,
                "success": self.success, "message": self.message,
                "iterations": self.iterations, "cost_train": self.cost,
                "train_samples": self.train_samples, "test_samples": self.test_samples,
                "test_fraction": config.test_fraction,
                "rmse_test": self.rmse_test, "rmse_test_initial": self.rmse_test_initial,
                "initial": params_dict(self.initial), "bounds": self.bounds,
                "notes": self.notes,
            },
        }


def _vehicle(z: np.ndarray, p0: np.ndarray, base: VehicleParams) -> VehicleParams:
    p = z * p0
    return dataclasses.replace(base, **{k: float(v) for k, v in zip(IDENTIFIED, p, strict=True)})


def predict(states: np.ndarray, controls: np.ndarray, starts: np.ndarray,
            p: VehicleParams, dt: float, horizon: int) -> np.ndarray:
    """States ``horizon`` steps after each of ``starts`` (rows of the log), eq. (1) rolled out
    with the log's controls: shape (len(starts), 6)."""
    s = states[starts].T.copy()
    for k in range(horizon):
        u = controls[starts + k].T
        s = np.array(step_components(s, u, p, dt, np))
        s[3] = np.maximum(s[3], 0.0)  # the plant stops, it does not reverse
    return s.T


def _residuals(drive: DriveLog, starts: np.ndarray, p: VehicleParams,
               horizon: int) -> np.ndarray:
    pred = predict(drive.states, drive.controls, starts, p, drive.dt, horizon)
    r = pred - drive.states[starts + horizon]
    r[:, _YAW] = np.remainder(r[:, _YAW] + np.pi, 2 * np.pi) - np.pi
    return r


def window_starts(drive: DriveLog, horizon: int, v_min: float) -> np.ndarray:
    """Samples from which ``horizon`` consecutive valid steps follow."""
    good = np.zeros(len(drive), dtype=bool)
    good[drive.transitions(v_min)] = True
    # a window is valid when all its steps are: a running minimum over `horizon` steps
    run = np.ones(len(drive) - horizon + 1 if len(drive) >= horizon else 0, dtype=bool)
    for k in range(horizon):
        run &= good[k:k + len(run)]
    return np.flatnonzero(run)


def _bounds(config: FitConfig, p0: np.ndarray) -> tuple[list[tuple[float, float]], dict]:
    s_lo, s_hi = config.stiffness_range
    share_lo, share_hi = config.axle_share
    L = config.wheelbase
    m_lo, m_hi = (config.mass, config.mass) if config.mass is not None else config.mass_range
    phys = {"kf": (-s_hi, -s_lo), "kr": (-s_hi, -s_lo), "lf": (share_lo * L, share_hi * L),
            "lr": (share_lo * L, share_hi * L), "m": (m_lo, m_hi), "Iz": config.inertia_range}
    scaled = []
    for (lo, hi), scale in zip(phys.values(), p0, strict=True):
        a, b = lo / scale, hi / scale
        scaled.append((min(a, b), max(a, b)))  # dividing by a negative guess swaps the ends
    return scaled, {k: [float(lo), float(hi)] for k, (lo, hi) in phys.items()}


def initial_guess(config: FitConfig, base: VehicleParams = VehicleParams()) -> VehicleParams:
    """``base`` moved into the bounds: the wheelbase split kept, mass and inertia clipped."""
    share = base.lf / (base.lf + base.lr)
    m = config.mass if config.mass is not None else float(np.clip(base.m, *config.mass_range))
    s_lo, s_hi = config.stiffness_range
    return dataclasses.replace(
        base, kf=-float(np.clip(-base.kf, s_lo, s_hi)), kr=-float(np.clip(-base.kr, s_lo, s_hi)),
        lf=share * config.wheelbase, lr=(1 - share) * config.wheelbase, m=m,
        iz=float(np.clip(base.iz, *config.inertia_range)))


def _rmse(r: np.ndarray) -> dict[str, float]:
    return {c: float(np.sqrt(np.mean(r[:, i] ** 2))) for i, c in enumerate(STATE_COLUMNS)}


def identify(drive: DriveLog, config: FitConfig = FitConfig()) -> FitResult:
    """Fit the six parameters to the first part of ``drive``; the error on the held-out rest."""
    n_train = round(len(drive) * (1 - config.test_fraction))
    train, test = drive.part(0, n_train), drive.part(n_train, len(drive))
    h = config.horizon
    starts_train = window_starts(train, h, config.v_min)
    starts_test = window_starts(test, h, config.v_min)
    if len(starts_train) < 20 or len(starts_test) < 5:
        raise DriveLogError(f"{drive.source}: only {len(starts_train)} training and "
                            f"{len(starts_test)} test windows of {h} step(s) above "
                            f"{config.v_min:g} m/s: not enough driving to identify from")
    guess = initial_guess(config)
    p0 = np.array([getattr(guess, k) for k in IDENTIFIED])
    bounds, phys_bounds = _bounds(config, p0)
    # Residuals in natural units: each state's typical change per step in this log.
    scale = np.maximum(np.std(np.diff(train.states, axis=0), axis=0), _SCALE_FLOOR)
    scale[_YAW] = max(float(np.std(np.diff(np.unwrap(train.states[:, _YAW])))), 1e-4)

    def cost(z: np.ndarray) -> float:
        r = _residuals(train, starts_train, _vehicle(z, p0, guess), h) / scale
        return float(np.mean(r**2))

    i_lf, i_lr = IDENTIFIED.index("lf"), IDENTIFIED.index("lr")
    wheelbase = {"type": "eq", "fun": lambda z: (z[i_lf] * p0[i_lf] + z[i_lr] * p0[i_lr]
                                                 - config.wheelbase) / config.wheelbase}
    from scipy.optimize import minimize  # 0.5 s to import: not for every command line

    res = minimize(cost, np.ones(6), method="SLSQP", bounds=bounds, constraints=[wheelbase],
                   options={"maxiter": config.max_iter, "ftol": 1e-12})
    fitted = _vehicle(np.asarray(res.x), p0, guess)
    notes = []
    if config.mass is None:
        notes.append("mass not given: eq. (1) is unchanged by scaling kf, kr, m and Iz "
                     "together, so these four are one member of a family (give --mass)")
        log.warning(notes[-1])
    if not res.success:
        log.warning("SLSQP did not converge: %s", res.message)
    return FitResult(
        params=fitted, initial=guess, success=bool(res.success), message=str(res.message),
        iterations=int(res.nit), cost=float(res.fun), train_samples=len(starts_train),
        test_samples=len(starts_test),
        rmse_test=_rmse(_residuals(test, starts_test, fitted, h)),
        rmse_test_initial=_rmse(_residuals(test, starts_test, guess, h)),
        bounds=phys_bounds, notes=notes)


def held_out_prediction(drive: DriveLog, params: VehicleParams,
                        config: FitConfig) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """For the held-out part: times, measured states and the states predicted ``horizon``
    steps earlier with ``params`` (each shape (n,) / (n, 6)), for the figure."""
    n_train = round(len(drive) * (1 - config.test_fraction))
    test = drive.part(n_train, len(drive))
    starts = window_starts(test, config.horizon, config.v_min)
    pred = predict(test.states, test.controls, starts, params, test.dt, config.horizon)
    end = starts + config.horizon
    return test.t[end], test.states[end], pred
