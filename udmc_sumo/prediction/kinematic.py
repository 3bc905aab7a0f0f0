"""Kinematic yardsticks: constant velocity (CV), constant turn rate and velocity (CTRV), none.

They need no training, so they also serve as the fallback when no learned model is wanted. Their
standard deviation is a documented heuristic (``KinematicStd``), not a learned quantity: position
uncertainty grows like an unknown constant acceleration, ``0.5 * accel_std * t^2``, on top of a
floor, and yaw uncertainty like an unknown constant turn rate, ``yaw_rate_std * t``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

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


class CTRV:
    """Constant turn rate and (speed) velocity: the velocity vector turns at the history's rate."""

    name = "ctrv"

    def __init__(self, kind: PredictionKind | str = PredictionKind.VEHICLE,
                 config: CTRVConfig = CTRVConfig(), std: KinematicStd | None = None) -> None:
        self.kind = PredictionKind.parse(kind)
        self.config = config
        self.std = DEFAULT_STD[self.kind] if std is None else std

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
