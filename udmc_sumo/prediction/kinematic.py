"""Kinematic yardsticks: constant velocity (CV), constant turn rate and velocity (CTRV),
constant turn rate and acceleration (CTRA), none.

They need no training, so they also serve as the fallback when no learned model is wanted. Their
standard deviation is a documented heuristic (``KinematicStd``), not a learned quantity: position
uncertainty grows like an unknown constant acceleration, ``0.5 * accel_std * t^2``, on top of a
floor, and yaw uncertainty like an unknown constant turn rate, ``yaw_rate_std * t``.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from udmc_sumo.observation import HISTORY_LEN
from udmc_sumo.prediction.base import (
    DEFAULT_DT,
    DEFAULT_HORIZON,
    Prediction,
    PredictionKind,
    check_histories,
    check_horizon,
    wrap_angle,
)


@dataclass(frozen=True)
class KinematicStd:
    """Heuristic standard deviation of a kinematic prediction."""

    pos_floor: float
    """Position std at zero lead time [m] (sensing and discretisation)."""
    accel_std: float
    """Std of the unknown acceleration that moves the agent off its extrapolation [m/s^2]."""
    yaw_floor: float
    """Yaw std at zero lead time [rad]."""
    yaw_rate_std: float
    """Std of the unknown turn rate [rad/s]."""

    def __post_init__(self) -> None:
        if min(self.pos_floor, self.accel_std, self.yaw_floor, self.yaw_rate_std) < 0:
            raise ValueError("KinematicStd fields must be non-negative")

    def of(self, n: int, times: np.ndarray) -> np.ndarray:
        """``(n, len(times), 3)`` std for lead times ``times`` [s]."""
        pos = np.hypot(self.pos_floor, 0.5 * self.accel_std * times**2)
        yaw = np.hypot(self.yaw_floor, self.yaw_rate_std * times)
        one = np.stack([pos, pos, yaw], axis=-1)
        return np.broadcast_to(one, (n, *one.shape)).copy()


# Position terms chosen so that, on the SUMO training windows of moving agents, 68% of CV's
# per-axis errors at 0.5 s lie inside 1 sigma (vehicles 0.14 m, pedestrians 0.027 m;
# scripts/train_predictors.py prints the check). The error distribution is heavy-tailed, so the
# 2-sigma band holds fewer than 95%. The yaw terms are round guesses (yaw is not scored).
DEFAULT_STD: dict[PredictionKind, KinematicStd] = {
    PredictionKind.VEHICLE: KinematicStd(pos_floor=0.005, accel_std=1.1, yaw_floor=0.002,
                                         yaw_rate_std=0.1),
    PredictionKind.PEDESTRIAN: KinematicStd(pos_floor=0.003, accel_std=0.22, yaw_floor=0.005,
                                            yaw_rate_std=0.3),
}


@dataclass(frozen=True)
class CTRVConfig:
    """How CTRV estimates the turn rate from a history."""

    window: int = 6
    """Number of the latest yaw differences the turn rate is estimated from."""
    min_speed: float = 0.5
    """Below this speed the turn rate is taken as zero: a standing agent's yaw only jitters
    [m/s]."""
    max_turn_rate: float = 1.5
    """Estimated turn rates are clipped to +-this [rad/s]."""


def lead_times(dt: float, horizon: int) -> np.ndarray:
    """``(horizon,)`` lead times ``dt, 2 dt, ...`` [s]."""
    return dt * np.arange(1, horizon + 1, dtype=float)


def turn_rate(histories: np.ndarray, dt: float, config: CTRVConfig = CTRVConfig()) -> np.ndarray:
    """``(n,)`` turn rate [rad/s]: the median of the last ``window`` wrapped yaw differences.

    Wrapping each difference makes the estimate blind to the +-pi seam; the median ignores the
    odd jump of a heading that follows a polyline (SUMO lanes are 2 m chords in curves).
    """
    h = check_histories(histories, min_len=2)
    diffs = wrap_angle(np.diff(h[:, -(config.window + 1):, 2], axis=1))
    rate = np.median(diffs, axis=1) / dt
    speed = np.hypot(h[:, -1, 3], h[:, -1, 4])
    rate = np.where(speed < config.min_speed, 0.0, rate)
    return np.clip(rate, -config.max_turn_rate, config.max_turn_rate)


class ConstantVelocity:
    """Keeps the last world-frame velocity and yaw."""

    name = "cv"

    def __init__(self, kind: PredictionKind | str = PredictionKind.VEHICLE,
                 std: KinematicStd | None = None) -> None:
        self.kind = PredictionKind.parse(kind)
        self.std = DEFAULT_STD[self.kind] if std is None else std

    def predict(self, histories: np.ndarray, dt: float = DEFAULT_DT,
                horizon: int = DEFAULT_HORIZON, *, with_std: bool = True) -> Prediction:
        h = check_histories(histories)
        check_horizon(dt, horizon)
        t = lead_times(dt, horizon)
        last = h[:, -1]
        mean = np.empty((len(h), horizon, 3))
        mean[..., 0] = last[:, None, 0] + t * last[:, None, 3]
        mean[..., 1] = last[:, None, 1] + t * last[:, None, 4]
        mean[..., 2] = wrap_angle(last[:, None, 2] + 0.0 * t)
        return Prediction(mean=mean, std=self.std.of(len(h), t), dt=dt)


class _RateModel:
    """What CTRV and CTRA are set up with: the agent kind, the model's configuration (the
    defaults of its ``config_type`` unless given) and the heuristic std."""

    config_type: type

    def __init__(self, kind: PredictionKind | str = PredictionKind.VEHICLE,
                 config: Any = None, std: KinematicStd | None = None) -> None:
        self.kind = PredictionKind.parse(kind)
        self.config = self.config_type() if config is None else config
        self.std = DEFAULT_STD[self.kind] if std is None else std


class CTRV(_RateModel):
    """Constant turn rate and (speed) velocity: the velocity vector turns at the history's rate."""

    name = "ctrv"
    config_type = CTRVConfig
    config: CTRVConfig

    def predict(self, histories: np.ndarray, dt: float = DEFAULT_DT,
                horizon: int = DEFAULT_HORIZON, *, with_std: bool = True) -> Prediction:
        h = check_histories(histories, min_len=2)
        check_horizon(dt, horizon)
        t = lead_times(dt, horizon)
        last = h[:, -1]
        w = turn_rate(h, dt, self.config)[:, None]
        v = (last[:, 3] + 1j * last[:, 4])[:, None]
        wt = w * t
        # Displacement of a velocity vector rotating at w: v * (exp(i w t) - 1) / (i w). Its
        # series, v * t * (1 + i wt/2 - wt^2/6 - i wt^3/24), is used where w t is tiny, so that
        # straight driving has no 0/0.
        small = np.abs(wt) < 1e-4
        safe_w = np.where(small, 1.0, w)
        exact = v * (np.exp(1j * wt) - 1.0) / (1j * safe_w)
        series = v * t * (1.0 + 0.5j * wt - wt**2 / 6.0 - 1j * wt**3 / 24.0)
        disp = np.where(small, series, exact)
        mean = np.empty((len(h), horizon, 3))
        mean[..., 0] = last[:, None, 0] + disp.real
        mean[..., 1] = last[:, None, 1] + disp.imag
        mean[..., 2] = wrap_angle(last[:, None, 2] + wt)
        return Prediction(mean=mean, std=self.std.of(len(h), t), dt=dt)


@dataclass(frozen=True)
class CTRAConfig:
    """How CTRA estimates the acceleration and turn rate from a history.

    Both are least-squares slopes over the latest rows, not differences of two samples: the
    speeds and yaws of recorded traffic carry a tracker's noise, and a slope over ``n`` rows
    has ``sqrt(12 / n^3)`` of one sample's noise per row step. Each slope is then shrunk by its
    own standard error ``se`` (from the fit's residuals): ``b * b^2 / (b^2 + shrink * se^2)``,
    so a slope the history does not show clearly above its noise fades towards zero (constant
    speed, straight on) instead of being extrapolated. The row counts and ``shrink`` were chosen
    on the training data only (SUMO windows with and without tracker noise and the CARLA
    training vehicles): 5 speeds (0.2 s), 10 yaws (0.45 s), ``shrink`` 4 (a slope counts in full
    only well beyond two standard errors).
    """

    accel_rows: int = 5
    """Latest reported speeds the acceleration is fitted to."""
    yaw_rows: int = 10
    """Latest yaws the turn rate is fitted to."""
    min_speed: float = 0.5
    """Below this speed the turn rate is taken as zero [m/s] (as CTRV's)."""
    max_turn_rate: float = 1.5
    """Fitted turn rates are clipped to +-this [rad/s]."""
    shrink: float = 4.0
    """Weight of a slope's squared standard error in its shrinkage (0: no shrinkage)."""
    accel_bounds: tuple[float, float] = (-6.0, 4.0)
    """Fitted accelerations are clipped to this range [m/s^2]: a car brakes harder than it
    accelerates, and neither beyond its tyres."""

    def __post_init__(self) -> None:
        if not 2 <= self.accel_rows <= HISTORY_LEN or not 2 <= self.yaw_rows <= HISTORY_LEN:
            raise ValueError(f"CTRA rows must be in 2..{HISTORY_LEN}, got {self}")
        if self.shrink < 0:
            raise ValueError(f"shrink must be >= 0, got {self.shrink}")
        if self.accel_bounds[0] > 0 or self.accel_bounds[1] < 0:
            raise ValueError(f"accel_bounds must contain 0, got {self.accel_bounds}")


def slope_fit(values: np.ndarray, dt: float) -> tuple[np.ndarray, np.ndarray]:
    """``(n,)`` least-squares slopes of ``values`` ``(n, k)`` sampled every ``dt``, and their
    squared standard errors from the fit's residuals (zero for ``k`` = 2)."""
    k = values.shape[1]
    t = dt * (np.arange(k) - 0.5 * (k - 1))
    tt = float(t @ t)
    b = values @ t / tt
    if k <= 2:
        return b, np.zeros_like(b)
    resid = values - values.mean(axis=1, keepdims=True) - b[:, None] * t
    return b, (resid**2).sum(axis=1) / ((k - 2) * tt)


def shrunk(b: np.ndarray, se2: np.ndarray, shrink: float) -> np.ndarray:
    """Slopes ``b`` shrunk by their squared standard errors as ``CTRAConfig`` says."""
    if shrink <= 0:
        return b
    return b * b**2 / np.maximum(b**2 + shrink * se2, 1e-12)


@dataclass(frozen=True)
class CTRAEstimate:
    """What CTRA reads from each of ``n`` histories (all ``(n,)``)."""

    speed: np.ndarray
    """Last reported speed [m/s]."""
    accel: np.ndarray
    """Shrunk and clipped acceleration [m/s^2]."""
    rate: np.ndarray
    """Shrunk and clipped turn rate [rad/s] (zero below ``min_speed``)."""
    accel_se: np.ndarray
    """Standard error of the fitted acceleration before shrinkage [m/s^2]."""
    rate_se: np.ndarray
    """Standard error of the fitted turn rate before shrinkage [rad/s]."""


def ctra_estimate(h: np.ndarray, dt: float, config: CTRAConfig = CTRAConfig()) -> CTRAEstimate:
    """The speed, acceleration and turn rate CTRA extrapolates, from histories ``h``."""
    speeds = np.hypot(h[:, -config.accel_rows:, 3], h[:, -config.accel_rows:, 4])
    accel, accel_se2 = slope_fit(speeds, dt)
    rate, rate_se2 = slope_fit(np.unwrap(h[:, -config.yaw_rows:, 2], axis=1), dt)
    speed = speeds[:, -1]
    rate = np.clip(shrunk(rate, rate_se2, config.shrink), -config.max_turn_rate,
                   config.max_turn_rate)
    return CTRAEstimate(
        speed=speed,
        accel=np.clip(shrunk(accel, accel_se2, config.shrink), *config.accel_bounds),
        rate=np.where(speed < config.min_speed, 0.0, rate),
        accel_se=np.sqrt(accel_se2), rate_se=np.sqrt(rate_se2))


def ctra_motion(histories: np.ndarray, dt: float, horizon: int,
                config: CTRAConfig = CTRAConfig()) -> np.ndarray:
    """``(n, horizon, 3)`` world-frame ``[dx, dy, dyaw]`` of each agent from its current pose.

    The speed changes at the fitted acceleration (and stays at zero once braked to a stop), the
    velocity vector turns at the fitted rate; the path is integrated by the trapezoid rule on
    ``dt`` (its error is ``(w dt)^2 / 12`` of the step, under 0.05 % at the largest rate).
    """
    h = check_histories(histories, min_len=max(config.accel_rows, config.yaw_rows))
    last = h[:, -1]
    est = ctra_estimate(h, dt, config)
    t = dt * np.arange(horizon + 1, dtype=float)
    s = np.maximum(est.speed[:, None] + est.accel[:, None] * t, 0.0)
    # The direction of travel is the reported velocity's (the yaw where the agent stands).
    direction = np.where(est.speed > 1e-9, np.arctan2(last[:, 4], last[:, 3]), last[:, 2])
    vel = s * np.exp(1j * (direction[:, None] + est.rate[:, None] * t))
    disp = np.cumsum(0.5 * (vel[:, 1:] + vel[:, :-1]) * dt, axis=1)
    return np.stack([disp.real, disp.imag, est.rate[:, None] * t[1:]], axis=-1)


class CTRA(_RateModel):
    """Constant turn rate and acceleration: CTRV whose speed changes at the history's rate."""

    name = "ctra"
    config_type = CTRAConfig
    config: CTRAConfig

    def predict(self, histories: np.ndarray, dt: float = DEFAULT_DT,
                horizon: int = DEFAULT_HORIZON, *, with_std: bool = True) -> Prediction:
        h = check_histories(histories, min_len=max(self.config.accel_rows,
                                                   self.config.yaw_rows))
        check_horizon(dt, horizon)
        motion = ctra_motion(h, dt, horizon, self.config)
        mean = h[:, -1:, :3] + motion
        mean[..., 2] = wrap_angle(mean[..., 2])
        return Prediction(mean=mean, std=self.std.of(len(h), lead_times(dt, horizon)), dt=dt)


class Stationary:
    """``none``: every agent stays at its current pose (std zero)."""

    name = "none"

    def __init__(self, kind: PredictionKind | str = PredictionKind.VEHICLE) -> None:
        self.kind = PredictionKind.parse(kind)

    def predict(self, histories: np.ndarray, dt: float = DEFAULT_DT,
                horizon: int = DEFAULT_HORIZON, *, with_std: bool = True) -> Prediction:
        h = check_histories(histories)
        check_horizon(dt, horizon)
        mean = np.repeat(h[:, -1:, :3], horizon, axis=1)
        mean[..., 2] = wrap_angle(mean[..., 2])
        return Prediction(mean=mean, std=np.zeros_like(mean), dt=dt)
