"""Settings of the driving metrics (one frozen dataclass, SI units)."""

from __future__ import annotations

from dataclasses import dataclass

from udmc_sumo.facts import DEFAULT_CAUSE_RANGE, DEFAULT_LEADER_RANGE


@dataclass(frozen=True)
class MetricsConfig:
    """Thresholds of the metrics. Defaults follow the paper where it states one."""

    ttc_threshold_s: float = 1.5
    """A TTC below this is an alarm [s] (the paper's 1.5 s, after Yan et al. 2024)."""
    leader_range_m: float = DEFAULT_LEADER_RANGE
    """A vehicle ahead on the ego's path within this bumper gap is its leader [m]; steps with a
    leader are the "valid" TTC steps."""
    impolite_decel_mps2: float = 3.0
    """A surrounding vehicle decelerating harder than this brakes hard [m/s^2]."""
    impolite_range_m: float = 30.0
    """The ego can be the cause of a hard brake only within this gap ahead of the braking
    vehicle's front bumper [m]."""
    cause_range_m: float = DEFAULT_CAUSE_RANGE
    """Look-ahead for the surrounding vehicles' own leaders [m]; at least ``impolite_range_m``."""
    event_merge_s: float = 1.0
    """The same condition (contact with the same agent, the same kind of violation) resuming
    within this time is the same event [s]."""
    marking_tolerance_m: float = 0.0
    """A point counts as over a lane's side when it is more than half the lane width plus this
    from the centreline [m]; 0 means the line's centre is the boundary."""
    wrong_way_heading_deg: float = 135.0
    """The ego drives against a lane when its heading differs from the lane's by more than this
    [deg] (and it is on no lane of its own direction)."""

    def __post_init__(self) -> None:
        for name in ("ttc_threshold_s", "leader_range_m", "impolite_decel_mps2",
                     "impolite_range_m", "cause_range_m"):
            if not getattr(self, name) > 0:
                raise ValueError(f"MetricsConfig.{name} must be positive, got "
                                 f"{getattr(self, name)!r}")
        if self.event_merge_s < 0:
            raise ValueError(f"MetricsConfig.event_merge_s must be >= 0, got {self.event_merge_s}")
        if self.marking_tolerance_m < 0:
            raise ValueError("MetricsConfig.marking_tolerance_m must be >= 0, got "
                             f"{self.marking_tolerance_m}")
        if not 90.0 <= self.wrong_way_heading_deg <= 180.0:
            raise ValueError("MetricsConfig.wrong_way_heading_deg must be in [90, 180], got "
                             f"{self.wrong_way_heading_deg}")
        if self.cause_range_m < self.impolite_range_m:
            raise ValueError("MetricsConfig.cause_range_m must be >= impolite_range_m")
