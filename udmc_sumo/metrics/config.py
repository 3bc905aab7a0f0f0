"""Settings of the driving metrics (one frozen dataclass, SI units)."""

from __future__ import annotations

from dataclasses import dataclass

from udmc_sumo.checks import check_positive, check_range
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
    sumo_confirm_m: float = 0.25
    """A collision SUMO reports counts only when the two footprints are at most this far
    apart [m] (``metrics.collisions``)."""
    marking_tolerance_m: float = 0.0
    """A point counts as over a lane's side when it is more than half the lane width plus this
    from the centreline [m]; 0 means the line's centre is the boundary."""
    wrong_way_heading_deg: float = 135.0
    """The ego drives against a lane when its heading differs from the lane's by more than this
    [deg] (and it is on no lane of its own direction)."""

    def __post_init__(self) -> None:
        check_positive(self, ("ttc_threshold_s", "leader_range_m", "impolite_decel_mps2",
                              "impolite_range_m", "cause_range_m"),
                       ("event_merge_s", "marking_tolerance_m", "sumo_confirm_m"))
        check_range(self, "wrong_way_heading_deg", 90.0, 180.0)
        if self.cause_range_m < self.impolite_range_m:
            raise ValueError(f"MetricsConfig.cause_range_m must be >= impolite_range_m "
                             f"({self.impolite_range_m}), got {self.cause_range_m!r}")
