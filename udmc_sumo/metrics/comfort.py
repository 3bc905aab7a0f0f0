"""Ride comfort of the ego: longitudinal jerk and lateral acceleration, RMS and peak.

From the ego state ``[x, y, yaw, vx, vy, omega]`` (body-frame velocities) of consecutive steps:
``a_x = dvx/dt - vy omega`` and ``a_y = dvy/dt + vx omega`` (acceleration of the centre in the
body frame, velocities and yaw rate taken at the middle of the step), and the longitudinal jerk
``j = da_x/dt``. The first step has no acceleration and the first two no jerk.

For an ego that SUMO drives, the state is SUMO's: its speed changes in steps (Krauss, with driver
imperfection) and its yaw rate is the difference of SUMO's angles, which jumps where a lane's
shape has a vertex (sharpest on junction lanes), so its peaks show SUMO's kinematics rather than a
car's. A moved ego's state comes from the bicycle model and is smooth.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np


class ComfortMonitor:
    def __init__(self, dt: float) -> None:
        self.dt = dt
        self._prev: np.ndarray | None = None
        self._prev_ax: float | None = None
        self.ax: list[float] = []
        self.ay: list[float] = []
        self.jerk: list[float] = []

    def step(self, ego: np.ndarray) -> dict[str, Any]:
        ego = np.asarray(ego, dtype=float)
        prev, self._prev = self._prev, ego.copy()
        if prev is None:
            return {"ax_body": math.nan, "ay_body": math.nan, "jerk_long": math.nan}
        vx, vy, om = 0.5 * (ego[3:6] + prev[3:6])
        ax = float((ego[3] - prev[3]) / self.dt - vy * om)
        ay = float((ego[4] - prev[4]) / self.dt + vx * om)
        self.ax.append(ax)
        self.ay.append(ay)
        jerk = math.nan
        if self._prev_ax is not None:
            jerk = (ax - self._prev_ax) / self.dt
            self.jerk.append(jerk)
        self._prev_ax = ax
        return {"ax_body": ax, "ay_body": ay, "jerk_long": jerk}

    def summary(self) -> dict[str, Any]:
        def rms(v: list[float]) -> float | None:
            return round(float(np.sqrt(np.mean(np.square(v)))), 4) if v else None

        def peak(v: list[float]) -> float | None:
            return round(float(np.max(np.abs(v))), 4) if v else None

        return {"jerk_long_rms": rms(self.jerk), "jerk_long_peak": peak(self.jerk),
                "accel_lat_rms": rms(self.ay), "accel_lat_peak": peak(self.ay),
                "accel_long_rms": rms(self.ax), "accel_long_peak": peak(self.ax)}
