"""``rss``: the ``fsm`` driver's structure with Responsibility-Sensitive Safety's distances (the
paper's "RSS + PID" baseline, Table III; Shalev-Shwartz, Shammah and Shashua 2017).

Longitudinal (same direction), the rear car at ``v_r`` behind the front car at ``v_f``:

    d_min = v_r rho + a_accel rho^2 / 2 + (v_r + rho a_accel)^2 / (2 b_min) - v_f^2 / (2 b_max)

(the rear car may accelerate at ``a_max_accel`` for the response time ``rho``, then brakes at
least at ``a_min_brake``, while the front car brakes at most at ``a_max_brake``), clipped at 0.
Lateral, two cars approaching each other at lateral speeds ``v1`` and ``v2`` (towards the
other positive):

    d_lat = mu + sum_i [ (2 v_i + rho a_lat_accel) rho / 2 + (v_i + rho a_lat_accel)^2
            / (2 a_lat_min_brake) ]

(each keeps approaching for ``rho`` then brakes laterally; ``mu`` is the fluctuation margin).
A gap below d_min is a dangerous situation and RSS's proper response applies: brake at least
at ``a_min_brake`` while closing in. The driver adds ``standstill_gap`` to d_min as its desired gap,
so the proper response is a last resort, not its way of following.
"""

from __future__ import annotations

from dataclasses import dataclass

from udmc_sumo.baselines.fsm import FsmConfig, FsmDriver
from udmc_sumo.checks import check_positive


@dataclass(frozen=True)
class RssGap:
    """RSS's parameters (``GapPolicy`` of the ``rss`` driver)."""

    response_time: float = 0.5
    """rho: the ego's response time [s]."""
    a_max_accel: float = 2.0
    """Acceleration of the rear car during the response time [m/s^2]."""
    a_min_brake: float = 3.0
    """Braking the rear car applies at least after responding [m/s^2]."""
    a_max_brake: float = 6.0
    """Braking the front car applies at most [m/s^2]."""
    standstill_gap: float = 3.0
    """Added to d_min as the gap the driver keeps [m]."""
    lateral_mu: float = 0.3
    """mu: lateral fluctuation margin [m]."""
    a_lat_max_accel: float = 0.5
    """Lateral acceleration during the response time [m/s^2]."""
    a_lat_min_brake: float = 1.0
    """Lateral braking after responding [m/s^2]."""

    def __post_init__(self) -> None:
        check_positive(self, ("response_time", "a_min_brake", "a_max_brake", "a_lat_min_brake"),
                       ("a_max_accel", "standstill_gap", "lateral_mu", "a_lat_max_accel"))
        if self.a_max_brake < self.a_min_brake:
            raise ValueError(f"RssGap.a_max_brake must be >= a_min_brake ({self.a_min_brake}), "
                             f"got {self.a_max_brake!r}")

    def safe_longitudinal(self, v_rear: float, v_front: float) -> float:
        """RSS's d_min between a rear car at ``v_rear`` and a front car at ``v_front`` [m]."""
        rho, acc = self.response_time, self.a_max_accel
        v_r, v_f = max(v_rear, 0.0), max(v_front, 0.0)
        d = (v_r * rho + 0.5 * acc * rho * rho + (v_r + rho * acc) ** 2 / (2 * self.a_min_brake)
             - v_f * v_f / (2 * self.a_max_brake))
        return max(d, 0.0)

    def longitudinal(self, v_rear: float, v_front: float) -> float:
        return self.standstill_gap + self.safe_longitudinal(v_rear, v_front)

    def lateral(self, v_lat_ego: float, v_lat_other: float) -> float:
        rho, acc, brake = self.response_time, self.a_lat_max_accel, self.a_lat_min_brake
        d = self.lateral_mu
        for v in (max(v_lat_ego, 0.0), max(v_lat_other, 0.0)):
            d += 0.5 * (2 * v + rho * acc) * rho + (v + rho * acc) ** 2 / (2 * brake)
        return d

    def response_decel(self, gap: float, v_rear: float, v_front: float) -> float | None:
        if gap < self.safe_longitudinal(v_rear, v_front) and v_rear > v_front:
            return self.a_min_brake
        return None


def _rss_config() -> FsmConfig:
    return FsmConfig(gap=RssGap())


class RssDriver(FsmDriver):
    """The ``rss`` driver: ``FsmDriver`` whose ``config.gap`` is an ``RssGap``."""

    name = "rss"

    def __init__(self, config: FsmConfig | None = None) -> None:
        config = config or _rss_config()
        if not isinstance(config.gap, RssGap):
            raise ValueError(f"RssDriver needs FsmConfig.gap to be an RssGap, got {config.gap!r}")
        super().__init__(config)

