"""The MPC's reference from the global path: a speed profile along the ``ReferencePath`` and
the horizon's reference states at its points.

The paper's tracking points (Sec. III-A-2: spaced by the time step and the speed, adapted to the
vehicle's current speed) are the x_ref,tau of the OCP's tracking term (Sec. IV-C, the cost J).
Here the speed ramps from the current speed towards the target speed with bounded
acceleration, slows for curvature and stops at the goal (or at an earlier stop, a red light's
line); the curve limit and the stop are not in the paper.
"""

from __future__ import annotations

import bisect
import math
from dataclasses import dataclass

import numpy as np

from udmc_sumo.checks import check_positive
from udmc_sumo.maps.reference_path import ReferencePath


@dataclass(frozen=True)
class SpeedProfileConfig:
    """Speed profile of the horizon's reference points."""

    a_max: float = 2.0
    """Acceleration of the ramp towards the target speed [m/s^2]."""
    d_max: float = 3.0
    """Deceleration for curves and for the stop at the goal [m/s^2]."""
    a_lat_max: float = 2.0
    """Lateral acceleration allowed in curves [m/s^2]: v <= sqrt(a_lat_max / |curvature|)."""

    def __post_init__(self) -> None:
        check_positive(self, ("a_max", "d_max", "a_lat_max"))


_AT_GOAL = 0.01
"""[m] a horizon point that has stopped this close to the goal is at the goal."""


def speed_profile(path: ReferencePath, s0: float, v0: float, target_speed: float, n: int = 10,
                  dt: float = 0.05, config: SpeedProfileConfig | None = None,
                  stop_s: float | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Path positions [m] and speeds [m/s] of the ``n + 1`` horizon points, the first at ``s0``.

    The speed ramps from ``v0`` towards ``target_speed`` by at most ``a_max * dt`` a step, never
    exceeds the curve limit sqrt(a_lat_max / |kappa|) nor the speed from which the car can still
    stop at the goal with ``d_max`` (a backward pass over the path samples makes these limits
    reachable with ``d_max``), and drops by at most ``d_max * dt`` a step. Positions follow the
    speeds (trapezoidal), clipped at the goal. ``stop_s`` [m] stops it there instead, if earlier.
    """
    cfg = config or SpeedProfileConfig()
    if n < 1 or dt <= 0 or target_speed < 0 or not math.isfinite(v0 + target_speed + s0):
        raise ValueError(f"speed_profile needs n >= 1, dt > 0, target_speed >= 0 and finite "
                         f"s0, v0 (got n={n}, dt={dt}, target_speed={target_speed}, s0={s0}, "
                         f"v0={v0})")
    # A stop before the goal (a red light's stop line) ends the profile the same way the goal does.
    end = path.end_s if stop_s is None else min(path.end_s, max(float(stop_s), 0.0))
    s0 = min(max(float(s0), 0.0), end)
    v0 = max(float(v0), 0.0)
    v_top = max(v0, target_speed)
    reach = v_top * n * dt + 0.5 * cfg.a_max * (n * dt) ** 2
    window = reach + v_top**2 / (2.0 * cfg.d_max) + 1.0
    ss = path.sample_s
    i0 = max(0, int(np.searchsorted(ss, s0)) - 1)
    i1 = min(len(ss), int(np.searchsorted(ss, s0 + window)) + 1)
    s_w = ss[i0:i1]
    kappa = np.abs(path.sample_curvature[i0:i1])
    with np.errstate(divide="ignore"):
        v_lim = np.minimum(target_speed, np.sqrt(cfg.a_lat_max / kappa))
    # Backward pass, closed form: v(s)^2 = min over s' >= s of v_lim(s')^2 + 2 d (s' - s).
    q = v_lim**2 + 2.0 * cfg.d_max * s_w
    v_cap = np.sqrt(np.maximum(np.minimum.accumulate(q[::-1])[::-1] - 2.0 * cfg.d_max * s_w,
                               0.0))
    half_d = 0.5 * cfg.d_max * dt
    # Python floats in the loop: ten steps of NumPy scalars cost more than the arithmetic.
    xp, fp = s_w.tolist(), v_cap.tolist()
    a_step, d_step, two_d = cfg.a_max * dt, cfg.d_max * dt, 2.0 * cfg.d_max
    s_k, v_k = [s0], [v0]
    for k in range(n):
        sk, vk0 = s_k[k], v_k[k]
        cap = _interp(sk + vk0 * dt, xp, fp)
        # Fastest next speed from which braking at d_max still ends at the goal, exactly for
        # these trapezoidal steps (s' + v'^2 / 2d <= end), so the profile stops in finite
        # steps instead of creeping up on it.
        room = max(end - sk - 0.5 * vk0 * dt, 0.0)
        stop = math.sqrt(half_d**2 + two_d * room) - half_d
        vk = max(min(vk0 + a_step, cap, stop), vk0 - d_step, 0.0)
        s_next = sk + 0.5 * (vk0 + vk) * dt
        if s_next >= end or (vk == 0.0 and s_next >= end - _AT_GOAL):
            s_next, vk = end, 0.0
        s_k.append(s_next)
        v_k.append(vk)
    return np.array(s_k), np.array(v_k)


def _interp(x: float, xp: list[float], fp: list[float]) -> float:
    """``np.interp(x, xp, fp)`` of one finite ``x``, with NumPy's arithmetic (the same
    numbers), without its call's overhead; ``xp`` ascending."""
    if x >= xp[-1]:
        return fp[-1]
    if x <= xp[0]:
        return fp[0]
    j = bisect.bisect_right(xp, x) - 1
    if xp[j] == x:
        return fp[j]
    slope = (fp[j + 1] - fp[j]) / (xp[j + 1] - xp[j])
    value = slope * (x - xp[j]) + fp[j]
    if math.isnan(value):
        value = slope * (x - xp[j + 1]) + fp[j + 1]
        if math.isnan(value) and fp[j] == fp[j + 1]:
            value = fp[j]
    return value


def reference_horizon(path: ReferencePath, s0: float, v0: float, target_speed: float,
                      n: int = 10, dt: float = 0.05, config: SpeedProfileConfig | None = None
                      ) -> np.ndarray:
    """(n + 1, 6) reference rows ``[x, y, yaw, v_ref, 0, 0]`` at the ``speed_profile`` points,
    row 0 at ``s0`` (the ego's projection). Yaw is made continuous along the rows (row 0 wrapped
    to (-pi, pi]), so a horizon crossing +-pi does not jump by 2 pi."""
    s, v = speed_profile(path, s0, v0, target_speed, n, dt, config)
    out = np.zeros((n + 1, 6))
    out[:, :2] = path.position(s)
    out[:, 2] = np.unwrap(path.heading_at(s))
    out[:, 3] = v
    return out
