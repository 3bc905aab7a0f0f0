"""Tracker-like measurement noise added to simulated histories before training.

SUMO reports every agent exactly; a video tracker or a perception stack does not. Training on
exact histories taught the GP to trust single-sample details (the last yaw, a one-step velocity
change) that are noise on recorded traffic. Each training history gets its own noise level,
drawn uniformly between zero and the configured maximum, so the model sees clean and noisy
tracks alike. Only the history is perturbed: the future stays the true one the GP must learn.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from udmc_sumo.observation import HISTORY_LEN
from udmc_sumo.prediction.base import wrap_angle


@dataclass(frozen=True)
class TrackerNoise:
    """Largest per-history standard deviations of the added white noise."""

    position: float = 0.05
    """Of each position coordinate [m]."""
    yaw: float = 0.03
    """Of the yaw [rad]; the velocity is rebuilt from it, as the observer builds it."""
    speed: float = 0.2
    """Of the speed [m/s]."""

    def __post_init__(self) -> None:
        if min(self.position, self.yaw, self.speed) < 0:
            raise ValueError(f"TrackerNoise levels must be >= 0, got {self}")


def add_tracker_noise(windows: np.ndarray, noise: TrackerNoise, rng: np.random.Generator
                      ) -> np.ndarray:
    """A copy of ``(N, 25, 5)`` windows with noise in their 15 history rows."""
    w = np.array(windows, dtype=float)
    h = w[:, :HISTORY_LEN]
    n, rows = h.shape[:2]

    def level(top: float) -> np.ndarray:
        return rng.uniform(0.0, top, (n, 1))

    h[..., 0] += rng.normal(size=(n, rows)) * level(noise.position)
    h[..., 1] += rng.normal(size=(n, rows)) * level(noise.position)
    speed = np.hypot(h[..., 3], h[..., 4])
    speed = np.maximum(speed + rng.normal(size=(n, rows)) * level(noise.speed), 0.0)
    h[..., 2] = wrap_angle(h[..., 2] + rng.normal(size=(n, rows)) * level(noise.yaw))
    h[..., 3], h[..., 4] = speed * np.cos(h[..., 2]), speed * np.sin(h[..., 2])
    w[:, :HISTORY_LEN] = h
    return w
