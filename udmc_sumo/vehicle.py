"""The dynamic bicycle model of the paper (eq. 1, ``eq:bicycle_dynamics``), written once.

The same function body serves NumPy (the ego's integration in the simulation, baselines) and
CasADi (the OCP): it only uses ``+ - * /`` and the ``cos``/``sin`` of the math module it is given.
The model is the semi-implicit (backward Euler) scheme of Ge et al. 2021, which stays well posed at
standstill because the cornering stiffnesses are negative, so the denominators never vanish for
``vx >= 0``.
"""

from __future__ import annotations

from dataclasses import dataclass
from types import ModuleType
from typing import Any

import numpy as np

from udmc_sumo.checks import check_positive, check_range


@dataclass(frozen=True)
class VehicleParams:
    """Parameters of the dynamic bicycle model; defaults are the paper's Table I."""

    kf: float = -102129.83
    """Front cornering stiffness [N/rad] (negative by the model's sign convention)."""
    kr: float = -89999.98
    """Rear cornering stiffness [N/rad]."""
    lf: float = 1.287
    """Centre of mass to front axle [m]."""
    lr: float = 1.603
    """Centre of mass to rear axle [m]."""
    m: float = 1699.98
    """Mass [kg]."""
    iz: float = 2699.98
    """Yaw moment of inertia [kg m^2]."""
    length: float = 4.69
    """Body length [m] (Tesla Model 3, the paper's ego), used for footprints, not dynamics."""
    width: float = 1.85
    """Body width [m]."""

    def __post_init__(self) -> None:
        for name in ("kf", "kr"):
            # Negative by the model's sign convention; zero would make no tyre at all.
            check_range(self, name, high=0.0)
            if getattr(self, name) == 0:
                raise ValueError(f"VehicleParams.{name} must be negative, got 0")
        check_positive(self, ("lf", "lr", "m", "iz", "length", "width"))

    @property
    def lk(self) -> float:
        """``L_k = lf kf - lr kr`` of the paper [N m/rad]."""
        return self.lf * self.kf - self.lr * self.kr


def step_components(
    state: Any, control: Any, p: VehicleParams, ts: float, math: ModuleType
) -> tuple[Any, ...]:
    """One step of eq. (1): returns the six components of the next state.

    ``state`` is indexable as ``[x, y, yaw, vx, vy, omega]`` and ``control`` as ``[a, delta]``;
    ``math`` is ``numpy`` or ``casadi``.
    """
    x, y, yaw, vx, vy, om = (state[i] for i in range(6))
    a, delta = control[0], control[1]
    c, s = math.cos(yaw), math.sin(yaw)
    # eq:bicycle_dynamics, rows 1-6
    x_next = x + ts * (vx * c - vy * s)
    y_next = y + ts * (vy * c + vx * s)
    yaw_next = yaw + ts * om
    vx_next = vx + ts * a
    vy_next = (p.m * vx * vy + ts * p.lk * om - ts * p.kf * delta * vx - ts * p.m * vx**2 * om) / (
        p.m * vx - ts * (p.kf + p.kr)
    )
    om_next = (p.iz * vx * om + ts * p.lk * vy - ts * p.lf * p.kf * delta * vx) / (
        p.iz * vx - ts * (p.lf**2 * p.kf + p.lr**2 * p.kr)
    )
    return x_next, y_next, yaw_next, vx_next, vy_next, om_next


def step_numpy(
    state: np.ndarray, control: np.ndarray, p: VehicleParams, ts: float
) -> np.ndarray:
    """Next state as a NumPy array (shape (6,))."""
    return np.array(step_components(state, control, p, ts, np), dtype=float)


def step_casadi(state: Any, control: Any, p: VehicleParams, ts: float) -> Any:
    """Next state as a CasADi column (``state`` 6x1 and ``control`` 2x1 SX/MX)."""
    import casadi as ca  # only the OCP needs CasADi; keep it out of the simulator's import path

    return ca.vertcat(*step_components(state, control, p, ts, ca))


def rollout_numpy(
    state: np.ndarray, controls: np.ndarray, p: VehicleParams, ts: float
) -> np.ndarray:
    """States ``x_0 .. x_N`` (shape (N+1, 6)) from ``x_0`` under controls of shape (N, 2)."""
    out = np.empty((len(controls) + 1, 6))
    out[0] = state
    for k, u in enumerate(controls):
        out[k + 1] = step_numpy(out[k], u, p, ts)
    return out
