"""The simulated vehicle (the plant): not necessarily the vehicle the controller believes in.

The controller predicts with ``VehicleParams`` (the paper's Table I). The plant moves the ego by
the same eq. (1) (``udmc_sumo.vehicle``) but with its own parameters, drawn off the controller's
by a seeded factor within ``±model_error``, and behind actuators that lag (first order, time
constant ``actuator_lag_s``), saturate and are rate limited, as a real car behind its low-level
controllers does (the paper's CARLA car sits behind a PID and a low-pass filter).

With the default ``PlantConfig`` the plant is the controller's model exactly and the applied
control is the commanded one bit for bit, so the closed loop is the one of before.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from udmc_sumo.checks import check_positive, check_range
from udmc_sumo.vehicle import VehicleParams, step_numpy

MAX_MODEL_ERROR = 0.5
"""Largest relative parameter error: beyond it the drawn wheelbase split or tyre stiffnesses
would no longer describe a car (a centre of mass near an axle, tyres that barely grip)."""

IDENTIFIED = ("kf", "kr", "lf", "lr", "m", "iz")
"""The six parameters of eq. (1) that the plant draws and identification fits."""


@dataclass(frozen=True)
class PlantConfig:
    """How the simulated vehicle differs from the controller's model."""

    model_error: float = 0.0
    """F: kf, kr, lf, m, Iz are each scaled by a seeded factor in [1 - F, 1 + F]; lr follows
    as wheelbase - lf, so the wheelbase (a measured length) stays and only the centre of mass
    moves (lr's relative error is then within lf/lr * F < F)."""
    actuator_lag_s: float = 0.0
    """S [s]: first-order lag of both acceleration and steering (0: none)."""
    accel_min: float | None = None
    """[m/s^2] strongest braking the plant can apply (negative; None: no limit)."""
    accel_max: float | None = None
    """[m/s^2] strongest acceleration (None: no limit)."""
    steer_max: float | None = None
    """[rad] largest road-wheel angle either side (None: no limit)."""
    accel_rate_max: float | None = None
    """[m/s^3] fastest change of the applied acceleration (None: no limit)."""
    steer_rate_max: float | None = None
    """[rad/s] fastest change of the applied steering angle (None: no limit)."""
    seed: int | None = None
    """Seed of the parameter draw (None: the episode's seed)."""

    def __post_init__(self) -> None:
        check_range(self, "model_error", 0.0, MAX_MODEL_ERROR)
        check_range(self, "actuator_lag_s", 0.0, 10.0)
        for name in ("accel_max", "steer_max", "accel_rate_max", "steer_rate_max"):
            if getattr(self, name) is not None:
                check_positive(self, (name,))
        if self.accel_min is not None:
            check_range(self, "accel_min", high=0.0)
            if self.accel_min == 0:
                raise ValueError("PlantConfig.accel_min must be negative (a braking limit), "
                                 "got 0")
        if self.seed is not None:
            check_range(self, "seed", 0, 2**32 - 1, integer=True)

    @property
    def is_ideal(self) -> bool:
        """True when the plant is the controller's model with the commanded control."""
        return self == PlantConfig(seed=self.seed)

    def as_dict(self) -> dict[str, Any]:
        return dataclasses.asdict(self)


def draw_params(nominal: VehicleParams, model_error: float, seed: int) -> VehicleParams:
    """The plant's parameters: ``nominal`` with kf, kr, lf, m, Iz off by factors drawn
    uniformly in ``[1 - F, 1 + F]`` and lr = wheelbase - lf."""
    if model_error == 0.0:
        return nominal  # exactly the controller's model, not a round trip through the wheelbase
    rng = np.random.default_rng(seed)
    f_kf, f_kr, f_lf, f_m, f_iz = 1.0 + rng.uniform(-model_error, model_error, 5)
    wheelbase = nominal.lf + nominal.lr
    lf = nominal.lf * f_lf
    return dataclasses.replace(nominal, kf=nominal.kf * f_kf, kr=nominal.kr * f_kr, lf=lf,
                               lr=wheelbase - lf, m=nominal.m * f_m, iz=nominal.iz * f_iz)


def params_dict(p: VehicleParams) -> dict[str, float]:
    """The six identified parameters by name (``iz`` as the paper's ``Iz``)."""
    return {("Iz" if k == "iz" else k): float(getattr(p, k)) for k in IDENTIFIED}


class Plant:
    """The ego's dynamics: actuators (limits, first-order lag, rate limits), then eq. (1)."""

    def __init__(self, config: PlantConfig, params: VehicleParams, dt: float) -> None:
        self.config, self.params, self.dt = config, params, dt
        lag = config.actuator_lag_s
        # Exact discretisation of the first-order lag for a control held over one step.
        self._alpha = 1.0 if lag == 0.0 else 1.0 - math.exp(-dt / lag)
        self.applied = np.zeros(2)
        """The control ``[a, delta]`` the plant applied in its last step."""

    @classmethod
    def build(cls, config: PlantConfig, nominal: VehicleParams, dt: float,
              episode_seed: int) -> Plant:
        seed = episode_seed if config.seed is None else config.seed
        return cls(config, draw_params(nominal, config.model_error, seed), dt)

    def reset(self, applied: np.ndarray | None = None) -> None:
        """Start with the actuators at ``applied`` (default: no acceleration, straight)."""
        self.applied = np.zeros(2) if applied is None else np.asarray(applied, dtype=float)

    def actuate(self, control: np.ndarray) -> np.ndarray:
        """The control the actuators deliver this step for the commanded ``control``."""
        c = self.config
        target = np.array(control, dtype=float)
        if c.accel_min is not None or c.accel_max is not None:
            target[0] = np.clip(target[0], c.accel_min, c.accel_max)
        if c.steer_max is not None:
            target[1] = np.clip(target[1], -c.steer_max, c.steer_max)
        prev = self.applied
        out = target if self._alpha == 1.0 else prev + self._alpha * (target - prev)
        for i, rate in enumerate((c.accel_rate_max, c.steer_rate_max)):
            if rate is not None:
                out[i] = prev[i] + np.clip(out[i] - prev[i], -rate * self.dt, rate * self.dt)
        self.applied = out
        return out

    def step(self, state: np.ndarray, control: np.ndarray) -> np.ndarray:
        """Next state ``[x, y, yaw, vx, vy, omega]`` after one step commanded ``control``."""
        nxt = step_numpy(state, self.actuate(control), self.params, self.dt)
        if nxt[3] < 0.0:
            # The model is for forward driving; a braking command stops the car, never reverses.
            nxt[3] = 0.0
            nxt[4] = nxt[5] = 0.0
        return nxt

    def describe(self) -> dict[str, Any]:
        """What summary.json records: the configuration and the parameters drawn."""
        return {"config": self.config.as_dict(), "params": params_dict(self.params)}
