"""The motion-prediction contract the controller uses: ``Predictor`` and ``Prediction``.

Every predictor takes a batch of agent histories in the ``Observation`` layout (rows of
``[x, y, yaw, vx, vy]``, world frame, oldest first, the current state last) and returns the next
``horizon`` poses ``[x, y, yaw]`` of every agent with a standard deviation per predicted number.
Step ``k`` of the prediction (``k = 0 .. horizon-1``) is the state ``(k + 1) * dt`` after the last
history row: there is no gap between history and future.
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass
from enum import StrEnum
from typing import TYPE_CHECKING, Protocol, runtime_checkable

import numpy as np

from udmc_sumo.observation import AGENT_STATE, HISTORY_LEN

if TYPE_CHECKING:
    from udmc_sumo.observation import Agent

STATE_DIM = len(AGENT_STATE)
"""Columns of a history row (``x, y, yaw, vx, vy``)."""
POSE_DIM = 3
"""Columns of a predicted row (``x, y, yaw``)."""
DEFAULT_DT = 0.05
"""Step between history rows and between predicted rows [s] (20 Hz, the paper's Ts)."""
DEFAULT_HORIZON = 10
"""Predicted steps (0.5 s at 20 Hz, the paper's choice)."""


class PredictionKind(StrEnum):
    """Which model family an agent needs."""

    VEHICLE = "vehicle"
    PEDESTRIAN = "pedestrian"

    @classmethod
    def parse(cls, kind: str) -> PredictionKind:
        """``"vehicle"``, ``"pedestrian"`` or the observation's ``AgentKind`` value ``"person"``."""
        text = str(getattr(kind, "value", kind)).lower()
        if text == "person":
            return cls.PEDESTRIAN
        try:
            return cls(text)
        except ValueError:
            raise ValueError(f"unknown agent kind {kind!r} (expected 'vehicle' or "
                             "'pedestrian')") from None


@dataclass(frozen=True)
class Prediction:
    """Predicted poses of ``n`` agents over ``horizon`` steps."""

    mean: np.ndarray
    """``(n, horizon, 3)``: ``[x, y, yaw]`` [m, m, rad], yaw wrapped to (-pi, pi]."""
    std: np.ndarray
    """``(n, horizon, 3)``: standard deviation of each number of ``mean`` [m, m, rad]
    (marginal, per world axis; correlations between axes are not reported)."""
    dt: float = DEFAULT_DT
    """Time between predicted steps [s]; step ``k`` lies ``(k + 1) * dt`` ahead."""

    def __post_init__(self) -> None:
        if self.mean.ndim != 3 or self.mean.shape[2] != POSE_DIM:
            raise ValueError(f"Prediction.mean must be (n, horizon, 3), got {self.mean.shape}")
        if self.std.shape != self.mean.shape:
            raise ValueError(f"Prediction.std {self.std.shape} differs from mean "
                             f"{self.mean.shape}")

    @property
    def n(self) -> int:
        return int(self.mean.shape[0])

    @property
    def horizon(self) -> int:
        return int(self.mean.shape[1])

    def __len__(self) -> int:
        return self.n


@runtime_checkable
class Predictor(Protocol):
    """Anything that predicts a batch of agents in one call."""

    name: str
    """Short name (``igpr``, ``cv``, ``ctrv``, ``none``)."""
    kind: PredictionKind

    def predict(self, histories: np.ndarray, dt: float = DEFAULT_DT,
                horizon: int = DEFAULT_HORIZON, *, with_std: bool = True) -> Prediction:
        """Predict ``horizon`` steps of ``dt`` seconds for every history in the batch.

        ``histories``: ``(n, 15, 5)`` rows ``[x, y, yaw, vx, vy]``, oldest first. With
        ``with_std=False`` a predictor may skip its uncertainty (``std`` is then NaN), for
        callers that use the mean only.
        """
        ...


def wrap_angle(a: np.ndarray | float) -> np.ndarray:
    """Wrap angles to (-pi, pi] (exact pi, element-wise)."""
    w = np.mod(np.asarray(a, dtype=float) + np.pi, 2.0 * np.pi)
    # mod gives [0, 2pi); map its 0 (i.e. a = -pi) to 2pi so the result is (-pi, pi].
    return np.where(w <= 0.0, w + 2.0 * np.pi, w) - np.pi


def check_histories(histories: np.ndarray, min_len: int = 1,
                    exact_len: int | None = None) -> np.ndarray:
    """``histories`` as a float ``(n, L, 5)`` array, with a clear error if it is not one."""
    h = np.asarray(histories, dtype=float)
    if h.ndim == 2 and h.shape[1] == STATE_DIM:
        raise ValueError(f"histories must be (n, {HISTORY_LEN}, {STATE_DIM}); got one history "
                         f"{h.shape}: add the batch axis (histories[None])")
    if h.ndim != 3 or h.shape[2] != STATE_DIM:
        raise ValueError(f"histories must be (n, {HISTORY_LEN}, {STATE_DIM}) rows of "
                         f"{list(AGENT_STATE)}, got shape {h.shape}")
    if exact_len is not None and h.shape[1] != exact_len:
        raise ValueError(f"this predictor needs histories of exactly {exact_len} rows, "
                         f"got {h.shape[1]}")
    if h.shape[1] < min_len:
        raise ValueError(f"histories need at least {min_len} rows, got {h.shape[1]}")
    if not np.isfinite(h).all():
        raise ValueError("histories contain NaN or infinite values")
    return h


def check_horizon(dt: float, horizon: int) -> None:
    if not dt > 0:
        raise ValueError(f"dt must be positive, got {dt}")
    if isinstance(horizon, bool) or int(horizon) != horizon or horizon < 1:
        raise ValueError(f"horizon must be a positive integer, got {horizon!r}")


def histories_of(agents: Iterable[Agent]) -> np.ndarray:
    """The ``history`` of each agent stacked into one ``(n, 15, 5)`` batch (``(0, 15, 5)``
    if there are none)."""
    rows = [np.asarray(a.history, dtype=float) for a in agents]
    if not rows:
        return np.zeros((0, HISTORY_LEN, STATE_DIM))
    return np.stack(rows)
