"""Prediction windows (15 history + 10 future states) and the error measures on them.

A *track* is one agent's consecutive states ``(T, 5)`` (``[x, y, yaw, vx, vy]``, the
``Observation`` layout) at a fixed step; a *window* is 25 consecutive rows of a track: the first
15 are the history, the next 10 the future, with no gap between them. Pure NumPy, no simulator:
``scripts/collect_prediction_data.py`` makes the tracks, the training and benchmark scripts and
the tests use these helpers.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from udmc_sumo.observation import HISTORY_LEN
from udmc_sumo.prediction.base import DEFAULT_HORIZON, STATE_DIM, wrap_angle

FUTURE_LEN = DEFAULT_HORIZON
"""Future rows per window."""
WINDOW_LEN = HISTORY_LEN + FUTURE_LEN
"""Rows per window (25)."""

SV_HISTORY_PI = 3.14
"""The UDMC authors' recording scaled degrees by 3.14/180 instead of pi/180."""


@dataclass(frozen=True)
class MotionThresholds:
    """What counts as a stationary window."""

    speed: float = 0.2
    """A window whose every speed stays below this is stationary [m/s]..."""
    travel: float = 0.1
    """...and whose positions stay within this of its first one [m]."""


def windows_from_track(track: np.ndarray, stride: int = 1) -> np.ndarray:
    """``(N, 25, 5)`` windows starting every ``stride`` rows of ``track`` ``(T, 5)``."""
    track = np.asarray(track, dtype=float)
    if track.ndim != 2 or track.shape[1] != STATE_DIM:
        raise ValueError(f"a track must be (T, {STATE_DIM}), got {track.shape}")
    if stride < 1:
        raise ValueError(f"stride must be at least 1, got {stride}")
    if len(track) < WINDOW_LEN:
        return np.zeros((0, WINDOW_LEN, STATE_DIM))
    starts = np.arange(0, len(track) - WINDOW_LEN + 1, stride)
    return track[starts[:, None] + np.arange(WINDOW_LEN)[None, :]]


def split_windows(windows: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(histories ``(N, 15, 5)``, futures ``(N, 10, 5)``) of ``(N, 25, 5)`` windows."""
    w = np.asarray(windows, dtype=float)
    if w.ndim != 3 or w.shape[1:] != (WINDOW_LEN, STATE_DIM):
        raise ValueError(f"windows must be (N, {WINDOW_LEN}, {STATE_DIM}), got {w.shape}")
    return w[:, :HISTORY_LEN], w[:, HISTORY_LEN:]


def is_stationary(windows: np.ndarray, thresholds: MotionThresholds = MotionThresholds()
                  ) -> np.ndarray:
    """``(N,)`` True where the agent stands still over the whole window."""
    w = np.asarray(windows, dtype=float)
    speed = np.hypot(w[..., 3], w[..., 4]).max(axis=1)
    travel = np.hypot(w[..., 0] - w[:, :1, 0], w[..., 1] - w[:, :1, 1]).max(axis=1)
    return (speed < thresholds.speed) & (travel < thresholds.travel)


def load_sv_history(path: Path) -> np.ndarray:
    """The authors' CARLA recording ``(vehicles, steps, 5)`` with the exact-pi yaw restored."""
    arr = np.load(Path(path))
    if arr.ndim != 3 or arr.shape[2] != STATE_DIM:
        raise ValueError(f"{path}: expected (vehicles, steps, {STATE_DIM}), got {arr.shape}")
    out = arr.astype(float).copy()
    out[..., 2] = wrap_angle(out[..., 2] * np.pi / SV_HISTORY_PI)
    return out


def displacement_errors(mean: np.ndarray, future: np.ndarray) -> np.ndarray:
    """``(N, horizon)`` Euclidean position error [m] of predicted ``mean`` against ``future``."""
    return np.hypot(mean[..., 0] - future[..., 0], mean[..., 1] - future[..., 1])


def ade_fde(mean: np.ndarray, future: np.ndarray) -> tuple[float, float]:
    """Average and final displacement error [m] over all windows."""
    err = displacement_errors(mean, future)
    if err.size == 0:
        return float("nan"), float("nan")
    return float(err.mean()), float(err[:, -1].mean())


def calibration(mean: np.ndarray, std: np.ndarray, future: np.ndarray) -> tuple[float, float]:
    """Share of true x and y coordinates within 1 and 2 predicted std of the mean.

    Pooled over both axes and every step; a calibrated Gaussian gives 0.683 and 0.954. A zero
    std counts a coordinate as inside only if it is predicted exactly.
    """
    z = np.abs(mean[..., :2] - future[..., :2])
    s = std[..., :2]
    if z.size == 0:
        return float("nan"), float("nan")
    return float(np.mean(z <= s)), float(np.mean(z <= 2.0 * s))
