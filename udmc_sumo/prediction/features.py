"""Agent-frame features and targets of the IGPR, shared by training and inference.

Each history is expressed in the agent's own frame: translated (by the paper's centring, at its
first or its last history position) and rotated by its heading, so that "driving along +x"
looks the same everywhere on the map. The heading is the yaw of the last history row, or (for
tracks whose yaw is noisy, as a video tracker's is) the direction of travel of a quadratic
least-squares fit to the latest positions, which a single noisy yaw sample does not move.
Targets are the deviation of the future from a kinematic extrapolation (constant velocity by
default) in the same frame, so the learned part is only what the extrapolation misses; where
the GP knows nothing (far from its training inputs) its mean falls back to the prior mean and
the prediction to the extrapolation.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from functools import cache

import numpy as np

from udmc_sumo.observation import HISTORY_LEN
from udmc_sumo.prediction.base import (
    Prediction,
    check_histories,
    check_horizon,
    wrap_angle,
)
from udmc_sumo.prediction.kinematic import (
    CTRVConfig,
    ctra_estimate,
    ctra_motion,
    lead_times,
    turn_rate,
)

BASES = ("cv", "ctrv", "ctra", "zero", "path")
HEADINGS = ("yaw", "path")
SE_FLOOR = (0.01, 0.001)
"""[m/s^2, rad/s] Added to the standard errors of CTRA's acceleration and turn rate before their
log is taken: an exact track's zero error would be minus infinity."""
PATH_BLEND_SPEED = 0.5
"""[m/s] The path heading is that of the fitted velocity plus this much along the last yaw, so
that it turns smoothly into the yaw for a standing agent, whose fitted velocity is noise."""


@dataclass(frozen=True)
class FeatureConfig:
    """Which history rows become GP inputs, and what the GP predicts."""

    centre: str = "last"
    """``"first"`` (the paper: positions relative to the first history row) or ``"last"``
    (relative to the current position)."""
    pos_steps: tuple[int, ...] = (0, 4, 8, 11, 13)
    """History rows whose agent-frame position is an input (0 = oldest, 14 = current)."""
    yaw_steps: tuple[int, ...] = (0, 4, 8, 11, 13)
    """History rows whose yaw relative to the current yaw is an input."""
    vel_steps: tuple[int, ...] = (0, 7, 11, 14)
    """History rows whose agent-frame velocity is an input."""
    base: str = "cv"
    """Extrapolation the GP corrects: ``"cv"``, ``"ctrv"``, ``"ctra"``, ``"zero"`` (the GP
    predicts the whole future displacement, as the paper does) or ``"path"`` (the last reported
    speed along the frame's heading: constant velocity that a noisy yaw does not turn)."""
    heading: str = "yaw"
    """Heading of the agent frame: ``"yaw"`` (the last history row's) or ``"path"`` (of the
    quadratic fit over the last ``fit_rows`` positions)."""
    fit_rows: int = 0
    """Latest history rows of the quadratic position fit (0: none). With a fit, its velocity
    and acceleration at the current time, in the agent frame, are four more inputs."""
    speed_steps: tuple[int, ...] = ()
    """History rows whose reported speed is an input (a speed does not depend on the yaw)."""
    kinematic: bool = False
    """Four more inputs: CTRA's acceleration and turn rate, and the log of their standard
    errors. The errors tell a clean track from a tracker's noisy one, so that the GP can
    learn how far to trust the extrapolated rates instead of damping them for every track
    because some training tracks were noisy."""

    def __post_init__(self) -> None:
        if self.centre not in ("first", "last"):
            raise ValueError(f"centre must be 'first' or 'last', got {self.centre!r}")
        if self.base not in BASES:
            raise ValueError(f"base must be one of {BASES}, got {self.base!r}")
        if self.heading not in HEADINGS:
            raise ValueError(f"heading must be one of {HEADINGS}, got {self.heading!r}")
        if self.fit_rows != 0 and not 3 <= self.fit_rows <= HISTORY_LEN:
            raise ValueError(f"fit_rows must be 0 or in 3..{HISTORY_LEN}, got {self.fit_rows}")
        if self.heading == "path" and self.fit_rows == 0:
            raise ValueError("heading 'path' needs fit_rows > 0 (the fit gives the path)")
        for steps in (self.pos_steps, self.yaw_steps, self.vel_steps, self.speed_steps):
            if any(not 0 <= s < HISTORY_LEN for s in steps):
                raise ValueError(f"history rows must be in 0..{HISTORY_LEN - 1}, got {steps}")

    @property
    def n_features(self) -> int:
        return (2 * len(self.pos_steps) + len(self.yaw_steps) + 2 * len(self.vel_steps)
                + len(self.speed_steps) + (4 if self.fit_rows else 0)
                + (4 if self.kinematic else 0))

    def to_array(self) -> dict[str, np.ndarray]:
        """This config as plain arrays (for a model file)."""
        return {"feat_centre": np.array(self.centre), "feat_base": np.array(self.base),
                "feat_heading": np.array(self.heading),
                "feat_fit_rows": np.array(self.fit_rows, dtype=np.int64),
                "feat_pos_steps": np.array(self.pos_steps, dtype=np.int64),
                "feat_yaw_steps": np.array(self.yaw_steps, dtype=np.int64),
                "feat_vel_steps": np.array(self.vel_steps, dtype=np.int64),
                "feat_speed_steps": np.array(self.speed_steps, dtype=np.int64),
                "feat_kinematic": np.array(self.kinematic)}

    @classmethod
    def from_arrays(cls, d: dict[str, np.ndarray]) -> FeatureConfig:
        return cls(centre=str(d["feat_centre"]), base=str(d["feat_base"]),
                   heading=str(d["feat_heading"]), fit_rows=int(d["feat_fit_rows"]),
                   pos_steps=tuple(int(v) for v in d["feat_pos_steps"]),
                   yaw_steps=tuple(int(v) for v in d["feat_yaw_steps"]),
                   vel_steps=tuple(int(v) for v in d["feat_vel_steps"]),
                   speed_steps=tuple(int(v) for v in d["feat_speed_steps"]),
                   kinematic=bool(d.get("feat_kinematic", False)))


def quadratic_fit(h: np.ndarray, rows: int, dt: float) -> tuple[np.ndarray, np.ndarray]:
    """World-frame velocity and acceleration ``(n, 2)`` at the last history row of the
    least-squares fit ``p(t) = p0 + v t + a t^2 / 2`` to its last ``rows`` positions.

    A fit over several rows averages a tracker's position noise out, where a finite difference
    of two rows would double it."""
    coef = np.einsum("ck,nkd->ncd", _fit_matrix(rows, dt), h[:, -rows:, :2])
    return coef[:, 1], coef[:, 2]


@cache
def _fit_matrix(rows: int, dt: float) -> np.ndarray:
    """(3, rows) least-squares solution operator of the quadratic fit (computed once)."""
    t = dt * np.arange(-rows + 1, 1, dtype=float)
    A = np.stack([np.ones_like(t), t, 0.5 * t**2], axis=1)
    out = np.linalg.pinv(A)
    out.flags.writeable = False
    return out


def frame_yaw(h: np.ndarray, cfg: FeatureConfig, dt: float) -> np.ndarray:
    """``(n,)`` heading of the agent frame of each history."""
    yaw = h[:, -1, 2]
    if cfg.heading == "yaw":
        return yaw
    v, _a = quadratic_fit(h, cfg.fit_rows, dt)
    return np.arctan2(v[:, 1] + PATH_BLEND_SPEED * np.sin(yaw),
                      v[:, 0] + PATH_BLEND_SPEED * np.cos(yaw))


def rotate_to_frame(xy: np.ndarray, c: np.ndarray, s: np.ndarray) -> np.ndarray:
    """World -> agent frame for ``xy`` ``(n, k, 2)``, cos/sin ``(n, 1)`` of the agent's yaw."""
    return np.stack([c * xy[..., 0] + s * xy[..., 1], -s * xy[..., 0] + c * xy[..., 1]], axis=-1)


def features(h: np.ndarray, cfg: FeatureConfig, dt: float) -> np.ndarray:
    """``(n, cfg.n_features)`` GP inputs of histories ``h`` ``(n, 15, 5)`` at step ``dt``."""
    yaw = frame_yaw(h, cfg, dt)
    c, s = np.cos(yaw)[:, None], np.sin(yaw)[:, None]
    origin = h[:, :1, :2] if cfg.centre == "first" else h[:, -1:, :2]
    pos = rotate_to_frame(h[:, list(cfg.pos_steps), :2] - origin, c, s)
    dyaw = wrap_angle(h[:, list(cfg.yaw_steps), 2] - yaw[:, None])
    vel = rotate_to_frame(h[:, list(cfg.vel_steps), 3:5], c, s)
    speed = np.hypot(h[:, list(cfg.speed_steps), 3], h[:, list(cfg.speed_steps), 4])
    parts = [pos.reshape(len(h), -1), dyaw, vel.reshape(len(h), -1), speed]
    if cfg.fit_rows:
        v, a = quadratic_fit(h, cfg.fit_rows, dt)
        parts += [rotate_to_frame(v[:, None], c, s)[:, 0], rotate_to_frame(a[:, None], c, s)[:, 0]]
    if cfg.kinematic:
        est = ctra_estimate(h, dt)
        parts.append(np.stack([est.accel, est.rate, np.log(est.accel_se + SE_FLOOR[0]),
                               np.log(est.rate_se + SE_FLOOR[1])], axis=1))
    return np.concatenate(parts, axis=1)


def base_trajectory(h: np.ndarray, cfg: FeatureConfig, dt: float, horizon: int) -> np.ndarray:
    """``(n, horizon, 3)`` extrapolation in the agent frame: ``[lon, lat, dyaw]`` from the
    current pose."""
    n = len(h)
    out = np.zeros((n, horizon, 3))
    if cfg.base == "zero":
        return out
    t = lead_times(dt, horizon)
    if cfg.base == "path":
        out[..., 0] = np.hypot(h[:, -1:, 3], h[:, -1:, 4]) * t
        return out
    yaw = frame_yaw(h, cfg, dt)
    c, s = np.cos(yaw)[:, None], np.sin(yaw)[:, None]
    if cfg.base == "ctra":
        motion = ctra_motion(h, dt, horizon)
        out[..., :2] = rotate_to_frame(motion[..., :2], c, s)
        out[..., 2] = wrap_angle(motion[..., 2] + h[:, -1:, 2] - yaw[:, None])
        return out
    v = rotate_to_frame(h[:, -1:, 3:5], c, s)[:, 0]  # agent-frame velocity (n, 2)
    if cfg.base == "cv":
        out[..., 0] = v[:, :1] * t
        out[..., 1] = v[:, 1:] * t
        return out
    w = turn_rate(h, dt, CTRVConfig())[:, None]
    wt = w * t
    small = np.abs(wt) < 1e-4
    vc = (v[:, 0] + 1j * v[:, 1])[:, None]
    disp = np.where(small, vc * t * (1.0 + 0.5j * wt - wt**2 / 6.0),
                    vc * (np.exp(1j * wt) - 1.0) / (1j * np.where(small, 1.0, w)))
    out[..., 0], out[..., 1], out[..., 2] = disp.real, disp.imag, wt
    return out


def targets(h: np.ndarray, future: np.ndarray, cfg: FeatureConfig, dt: float) -> np.ndarray:
    """``(n, horizon, 3)`` what the GP learns: the future's agent-frame ``[lon, lat, dyaw]``
    minus the base extrapolation."""
    yaw = frame_yaw(h, cfg, dt)
    c, s = np.cos(yaw)[:, None], np.sin(yaw)[:, None]
    rel = rotate_to_frame(future[..., :2] - h[:, -1:, :2], c, s)
    dyaw = wrap_angle(future[..., 2] - yaw[:, None])
    out = np.concatenate([rel, dyaw[..., None]], axis=-1)
    return out - base_trajectory(h, cfg, dt, future.shape[1])


def to_world(h: np.ndarray, cfg: FeatureConfig, dt: float, local_mean: np.ndarray,
             local_std: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Agent-frame ``[lon, lat, dyaw]`` mean and std ``(n, k, 3)`` -> world ``[x, y, yaw]``.

    The std of a world axis is that of the rotated agent-frame Gaussian (lon and lat taken as
    independent), so it stays right for any heading.
    """
    yaw = frame_yaw(h, cfg, dt)
    c, s = np.cos(yaw)[:, None], np.sin(yaw)[:, None]
    mean = np.empty_like(local_mean)
    mean[..., 0] = h[:, -1:, 0] + c * local_mean[..., 0] - s * local_mean[..., 1]
    mean[..., 1] = h[:, -1:, 1] + s * local_mean[..., 0] + c * local_mean[..., 1]
    mean[..., 2] = wrap_angle(yaw[:, None] + local_mean[..., 2])
    var_l, var_t = local_std[..., 0] ** 2, local_std[..., 1] ** 2
    std = np.empty_like(local_std)
    std[..., 0] = np.sqrt(c**2 * var_l + s**2 * var_t)
    std[..., 1] = np.sqrt(s**2 * var_l + c**2 * var_t)
    std[..., 2] = local_std[..., 2]
    return mean, std


def residual_prediction(model: str, histories: np.ndarray, dt: float, horizon: int,
                        model_dt: float, max_horizon: int, cfg: FeatureConfig,
                        predict_local: Callable[[np.ndarray], tuple[np.ndarray, np.ndarray]]
                        ) -> Prediction:
    """``predict`` of a model that learns the residual from the base extrapolation (the IGPR,
    the LSTM): the checks, ``predict_local(h)``'s agent-frame mean and std of ``horizon``
    steps added to ``base_trajectory`` and turned into the world frame. ``model`` names it in
    the errors; it was trained for ``model_dt`` and up to ``max_horizon`` steps."""
    check_horizon(dt, horizon)
    if abs(dt - model_dt) > 1e-9:
        raise ValueError(f"the {model} model was trained for dt = {model_dt:g} s, got {dt:g} s")
    if horizon > max_horizon:
        raise ValueError(f"the {model} model predicts at most {max_horizon} steps, asked for "
                         f"{horizon}")
    h = check_histories(histories, exact_len=HISTORY_LEN)
    if len(h) == 0:
        empty = np.zeros((0, horizon, 3))
        return Prediction(mean=empty, std=empty.copy(), dt=dt)
    res_mean, res_std = predict_local(h)
    local = res_mean + base_trajectory(h, cfg, model_dt, horizon)
    mean, std = to_world(h, cfg, model_dt, local, res_std)
    return Prediction(mean=mean, std=std, dt=dt)
