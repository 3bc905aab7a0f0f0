"""Agent-frame features and targets of the IGPR, shared by training and inference.

Each history is expressed in the agent's own frame: translated (by the paper's centring, at its
first or its last history position) and rotated by the yaw of the last history row, so that
"driving along +x" looks the same everywhere on the map. Targets are the deviation of the future
from a kinematic extrapolation (constant velocity by default) in the same frame, so the learned
part is only what the extrapolation misses; where the GP knows nothing (far from its training
inputs) its mean falls back to the prior mean and the prediction to the extrapolation.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from udmc_sumo.observation import HISTORY_LEN
from udmc_sumo.prediction.base import wrap_angle
from udmc_sumo.prediction.kinematic import CTRVConfig, lead_times, turn_rate

BASES = ("cv", "ctrv", "zero")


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
    """Extrapolation the GP corrects: ``"cv"``, ``"ctrv"`` or ``"zero"`` (the GP predicts the
    whole future displacement, as the paper does)."""

    def __post_init__(self) -> None:
        if self.centre not in ("first", "last"):
            raise ValueError(f"centre must be 'first' or 'last', got {self.centre!r}")
        if self.base not in BASES:
            raise ValueError(f"base must be one of {BASES}, got {self.base!r}")
        for steps in (self.pos_steps, self.yaw_steps, self.vel_steps):
            if any(not 0 <= s < HISTORY_LEN for s in steps):
                raise ValueError(f"history rows must be in 0..{HISTORY_LEN - 1}, got {steps}")

    @property
    def n_features(self) -> int:
        return 2 * len(self.pos_steps) + len(self.yaw_steps) + 2 * len(self.vel_steps)

    def to_array(self) -> dict[str, np.ndarray]:
        """This config as plain arrays (for a model file)."""
        return {"feat_centre": np.array(self.centre), "feat_base": np.array(self.base),
                "feat_pos_steps": np.array(self.pos_steps, dtype=np.int64),
                "feat_yaw_steps": np.array(self.yaw_steps, dtype=np.int64),
                "feat_vel_steps": np.array(self.vel_steps, dtype=np.int64)}

    @classmethod
    def from_arrays(cls, d: dict[str, np.ndarray]) -> FeatureConfig:
        return cls(centre=str(d["feat_centre"]), base=str(d["feat_base"]),
                   pos_steps=tuple(int(v) for v in d["feat_pos_steps"]),
                   yaw_steps=tuple(int(v) for v in d["feat_yaw_steps"]),
                   vel_steps=tuple(int(v) for v in d["feat_vel_steps"]))


def _rotate(xy: np.ndarray, c: np.ndarray, s: np.ndarray) -> np.ndarray:
    """World -> agent frame for ``xy`` ``(n, k, 2)``, cos/sin ``(n, 1)`` of the agent's yaw."""
    return np.stack([c * xy[..., 0] + s * xy[..., 1], -s * xy[..., 0] + c * xy[..., 1]], axis=-1)


def features(h: np.ndarray, cfg: FeatureConfig) -> np.ndarray:
    """``(n, cfg.n_features)`` GP inputs of histories ``h`` ``(n, 15, 5)``."""
    yaw = h[:, -1, 2]
    c, s = np.cos(yaw)[:, None], np.sin(yaw)[:, None]
    origin = h[:, :1, :2] if cfg.centre == "first" else h[:, -1:, :2]
    pos = _rotate(h[:, list(cfg.pos_steps), :2] - origin, c, s)
    dyaw = wrap_angle(h[:, list(cfg.yaw_steps), 2] - yaw[:, None])
    vel = _rotate(h[:, list(cfg.vel_steps), 3:5], c, s)
    return np.concatenate([pos.reshape(len(h), -1), dyaw, vel.reshape(len(h), -1)], axis=1)


def base_trajectory(h: np.ndarray, cfg: FeatureConfig, dt: float, horizon: int) -> np.ndarray:
    """``(n, horizon, 3)`` extrapolation in the agent frame: ``[lon, lat, dyaw]`` from the
    current pose."""
    n = len(h)
    out = np.zeros((n, horizon, 3))
    if cfg.base == "zero":
        return out
    t = lead_times(dt, horizon)
    yaw = h[:, -1, 2]
    c, s = np.cos(yaw)[:, None], np.sin(yaw)[:, None]
    v = _rotate(h[:, -1:, 3:5], c, s)[:, 0]  # agent-frame velocity (n, 2)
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
    yaw = h[:, -1, 2]
    c, s = np.cos(yaw)[:, None], np.sin(yaw)[:, None]
    rel = _rotate(future[..., :2] - h[:, -1:, :2], c, s)
    dyaw = wrap_angle(future[..., 2] - yaw[:, None])
    out = np.concatenate([rel, dyaw[..., None]], axis=-1)
    return out - base_trajectory(h, cfg, dt, future.shape[1])


def to_world(h: np.ndarray, local_mean: np.ndarray, local_std: np.ndarray
             ) -> tuple[np.ndarray, np.ndarray]:
    """Agent-frame ``[lon, lat, dyaw]`` mean and std ``(n, k, 3)`` -> world ``[x, y, yaw]``.

    The std of a world axis is that of the rotated agent-frame Gaussian (lon and lat taken as
    independent), so it stays right for any heading.
    """
    yaw = h[:, -1, 2]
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
