"""The actuators between UDMC's command and the vehicle, as the OCP models them.

The paper's eq. (1) takes the control ``u = [a, delta]`` as applied the instant it is chosen. A
real car's acceleration and steering follow their commands behind low-level controllers (the
paper's CARLA car: a PID and a low-pass filter); with ``OcpConfig.actuator_lag > 0`` the OCP's
state is augmented by the applied control ``u^a``, which follows the command ``u`` (the decision
variable) by a first-order lag with time constant T, discretised exactly for a command held over
one step Ts:

    u^a_k = u^a_{k-1} + alpha (u_k - u^a_{k-1}),   alpha = 1 - exp(-Ts / T),
    x_{k+1} = f(x_k, u^a_k)                        (eq. 1 driven by the applied control)

This is the order in which ``sim.plant.Plant`` applies its lag, so an OCP told the plant's time
constant predicts the plant's applied control exactly (saturation and rate limits aside).

The applied control at the start of the horizon is not part of the ``Observation``; the Driver
keeps its own estimate (``ActuatorEstimate``) by passing its commands through the same lag, which
is exact for a plant whose actuators are that lag and needs no measurement of the car's pedal or
steering-wheel position.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

NU = 2
"""The controls ``[a, delta]``."""


def lag_factor(lag_s: float, dt: float) -> float:
    """``alpha = 1 - exp(-Ts / T)`` of the exact discretisation; 1 (no lag) for ``T = 0``."""
    if lag_s < 0 or not dt > 0:
        raise ValueError(f"lag_factor: need lag >= 0 s and dt > 0 s, got {lag_s!r}, {dt!r}")
    return 1.0 if lag_s == 0.0 else 1.0 - math.exp(-dt / lag_s)


def lagged(applied: Any, command: Any, alpha: float) -> Any:
    """The control applied this step: ``applied`` (the last step's) moved the fraction ``alpha``
    towards ``command``. NumPy arrays or CasADi columns alike."""
    return applied + alpha * (command - applied)


def applied_rollout(applied: np.ndarray, commands: np.ndarray, alpha: float,
                    with_start: bool = False) -> np.ndarray:
    """The applied controls ``u^a_0 .. u^a_{N-1}`` (shape (N, 2)) for the commands ``u_0 ..
    u_{N-1}`` from ``applied`` (``u^a_{-1}``, the last step's); ``with_start``: ``applied``
    first (shape (N+1, 2)), as the OCP's stage states carry them."""
    prev = np.asarray(applied, dtype=float)
    out = [prev]
    for u in np.asarray(commands, dtype=float):
        prev = lagged(prev, u, alpha)
        out.append(prev)
    return np.array(out[0 if with_start else 1:]).reshape(-1, NU)


class ActuatorEstimate:
    """The Driver's estimate of the control the actuators applied in the last step: its own
    commands passed through the lag the OCP models."""

    def __init__(self, lag_s: float, dt: float) -> None:
        self.alpha = lag_factor(lag_s, dt)
        self.applied = np.zeros(NU)
        """``[a, delta]`` applied in the last step (a car at rest with its wheels straight at
        the start, as ``sim.plant.Plant`` starts)."""

    def reset(self) -> None:
        self.applied = np.zeros(NU)

    def update(self, command: np.ndarray) -> np.ndarray:
        """Pass this step's ``command`` through the lag; returns the new applied control."""
        self.applied = np.asarray(lagged(self.applied, np.asarray(command, dtype=float),
                                         self.alpha), dtype=float)
        return self.applied.copy()
