"""PID trackers of the rule-based baselines: steering on the reference path, acceleration on
speed.

The lateral tracker reads the ego's cross-track error and heading error in the reference path's
lane frame (``ReferencePath.local_coordinates`` / ``heading_at``), relative to a lateral target
offset (0 on the path's lane, one lane width for a lane change), and adds the path curvature's
kinematic feed-forward ``atan(L kappa)``. The longitudinal tracker turns a speed error into an
acceleration, with the feed-forward acceleration the behaviour layer asks for (braking towards a
stop, the leader's acceleration). Both clip to the same bounds as UDMC's OCP.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from udmc_sumo.checks import check_positive, check_range
from udmc_sumo.maps.reference_path import ReferencePath
from udmc_sumo.vehicle import VehicleParams

HEADING_LOOKAHEAD_S = 0.15
"""The heading error and the curvature feed-forward are taken this far ahead [s]."""


@dataclass(frozen=True)
class PidGains:
    """One PID loop."""

    kp: float
    """Proportional gain."""
    ki: float = 0.0
    """Integral gain [1/s]."""
    kd: float = 0.0
    """Derivative gain [s]."""
    i_limit: float = 1.0
    """The integral term is clipped to +- this (anti wind-up), in the output's unit."""

    def __post_init__(self) -> None:
        check_positive(self, ("kp", "i_limit"), ("ki", "kd"))


@dataclass(frozen=True)
class PidConfig:
    """Both trackers and their output bounds (UDMC's OCP bounds, ``OcpConfig``)."""

    lateral: PidGains = PidGains(kp=0.35, ki=0.02, kd=0.08, i_limit=0.05)
    """Cross-track error [m] -> steering [rad]."""
    heading_gain: float = 0.9
    """Heading error [rad] -> steering [rad]."""
    longitudinal: PidGains = PidGains(kp=1.2, ki=0.1, kd=0.0, i_limit=1.0)
    """Speed error [m/s] -> acceleration [m/s^2]."""
    a_min: float = -6.0
    """Strongest braking [m/s^2]."""
    a_max: float = 3.0
    """Strongest acceleration [m/s^2]."""
    delta_max: float = 0.7
    """Steering bound [rad]."""
    ddelta_max: float = 0.2
    """Steering change per step [rad] (the OCP's ``ddelta_max``)."""

    def __post_init__(self) -> None:
        for name in ("lateral", "longitudinal"):
            if not isinstance(getattr(self, name), PidGains):
                raise ValueError(f"PidConfig.{name} must be a PidGains, "
                                 f"got {getattr(self, name)!r}")
        check_positive(self, ("heading_gain", "a_max", "delta_max", "ddelta_max"))
        check_range(self, "a_min", high=-1e-9)


class Pid:
    """A discrete PID loop with a clipped integral."""

    def __init__(self, gains: PidGains, dt: float) -> None:
        self.gains, self.dt = gains, dt
        self.reset()

    def reset(self) -> None:
        self._integral = 0.0
        self._before = 0.0
        self._last: float | None = None

    def hold_integral(self) -> None:
        """Take back the last step's integration: the output saturated (anti wind-up)."""
        self._integral = self._before

    def __call__(self, error: float) -> float:
        g = self.gains
        self._before = self._integral
        if g.ki > 0:
            self._integral = min(max(self._integral + g.ki * error * self.dt, -g.i_limit),
                                 g.i_limit)
        derivative = 0.0 if self._last is None else (error - self._last) / self.dt
        self._last = error
        return g.kp * error + self._integral + g.kd * derivative


def _wrap(angle: float) -> float:
    return (angle + math.pi) % (2.0 * math.pi) - math.pi


class PathTrackers:
    """The lateral and longitudinal PID loops of one Driver, reset per episode."""

    def __init__(self, config: PidConfig, path: ReferencePath, vehicle: VehicleParams,
                 dt: float) -> None:
        self.config, self.path, self.vehicle, self.dt = config, path, vehicle, dt
        self.lateral = Pid(config.lateral, dt)
        self.longitudinal = Pid(config.longitudinal, dt)
        self._delta = 0.0

    def steering(self, s: float, r: float, yaw: float, speed: float, r_target: float) -> float:
        """Steering [rad] that brings the ego at path position ``s`` [m], offset ``r`` [m] and
        heading ``yaw`` [rad] to the offset ``r_target`` [m]."""
        cfg = self.config
        # The path's heading and curvature where the ego will be a moment later.
        s_ahead = s + HEADING_LOOKAHEAD_S * max(speed, 0.0)
        heading_error = _wrap(yaw - float(self.path.heading_at(s_ahead)))
        wheelbase = self.vehicle.lf + self.vehicle.lr
        feed_forward = math.atan(wheelbase * float(self.path.curvature(s_ahead)))
        # Left positive: too far left (r > r_target) or heading left of the path steers right.
        delta = (feed_forward - self.lateral(r - r_target) - cfg.heading_gain * heading_error)
        step = cfg.ddelta_max
        limited = min(max(delta, self._delta - step, -cfg.delta_max), self._delta + step,
                      cfg.delta_max)
        if limited != delta:
            self.lateral.hold_integral()
        delta = limited
        self._delta = delta
        return delta

    def acceleration(self, speed: float, v_desired: float, a_feed_forward: float = 0.0
                     ) -> float:
        """Acceleration [m/s^2] towards ``v_desired`` [m/s] from ``speed`` [m/s]."""
        cfg = self.config
        a = a_feed_forward + self.longitudinal(v_desired - speed)
        if v_desired <= 0.0 and speed < 0.3:
            self.longitudinal.reset()  # standing: hold, with no integral left to creep on
            a = min(a, 0.0)
        if not cfg.a_min <= a <= cfg.a_max:
            self.longitudinal.hold_integral()
        return min(max(a, cfg.a_min), cfg.a_max)
