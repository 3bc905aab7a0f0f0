"""``RulesConfig``: one switch for each rule the paper does not have (``None`` or ``False``
switches it off; the defaults are the project's driver)."""

from __future__ import annotations

from dataclasses import dataclass, field, fields

from udmc_sumo.control.rules.junction_approach import JunctionApproachConfig
from udmc_sumo.control.rules.lane_adoption import LaneAdoptionConfig
from udmc_sumo.control.rules.lane_change_gap import LaneChangeGapConfig
from udmc_sumo.control.rules.line_relief import LineReliefConfig
from udmc_sumo.control.rules.overtake_bias import OvertakeBiasConfig
from udmc_sumo.control.rules.pedestrian_stop import PedestrianStopConfig
from udmc_sumo.control.rules.right_of_way import RightOfWayConfig
from udmc_sumo.control.rules.standing_vehicle_stop import StandingVehicleStopConfig
from udmc_sumo.control.rules.wheel_nr import WheelNrConfig

_KINDS: dict[str, type] = {
    "red_light_stop": bool, "pedestrian_stop": PedestrianStopConfig,
    "right_of_way": RightOfWayConfig, "ignore_followers": bool,
    "overtake_bias": OvertakeBiasConfig, "wheel_nr": WheelNrConfig, "bumper_ttc": bool,
    "curve_speed_cap": bool, "standing_vehicle_stop": StandingVehicleStopConfig,
    "junction_approach": JunctionApproachConfig, "lane_change_gap": LaneChangeGapConfig,
    "line_relief": LineReliefConfig, "lane_adoption": LaneAdoptionConfig,
}


@dataclass(frozen=True)
class RulesConfig:
    red_light_stop: bool = True
    """The reference stops before a red light's stop line (``red_light_stop``)."""
    pedestrian_stop: PedestrianStopConfig | None = field(default_factory=PedestrianStopConfig)
    """A virtual stop line before pedestrians on the path (``pedestrian_stop``)."""
    right_of_way: RightOfWayConfig | None = field(default_factory=RightOfWayConfig)
    """Wait at junctions for the links SUMO's logic gives priority (``right_of_way``)."""
    ignore_followers: bool = True
    """No field for vehicles behind the ego in its lane (``followers``)."""
    overtake_bias: OvertakeBiasConfig | None = field(default_factory=OvertakeBiasConfig)
    """The TTC field sits to the right of the leader (``overtake_bias``)."""
    wheel_nr: WheelNrConfig | None = field(default_factory=WheelNrConfig)
    """Non-crossable lines also repel the wheels (``wheel_nr``)."""
    bumper_ttc: bool = True
    """TTC from the ego's front to the leader's rear, not between centres (``bumper_ttc``)."""
    curve_speed_cap: bool = True
    """The desired speed is capped by the curvature ahead (``curve_speed_cap``)."""
    standing_vehicle_stop: StandingVehicleStopConfig | None = field(
        default_factory=StandingVehicleStopConfig)
    """A virtual stop line before a standing vehicle in the ego's way
    (``standing_vehicle_stop``)."""
    junction_approach: JunctionApproachConfig | None = field(
        default_factory=JunctionApproachConfig)
    """No lane change in the last metres before a junction (``junction_approach``)."""
    lane_change_gap: LaneChangeGapConfig | None = field(default_factory=LaneChangeGapConfig)
    """The path's lane changes wait for a gap in the target lane (``lane_change_gap``)."""
    line_relief: LineReliefConfig | None = field(default_factory=LineReliefConfig)
    """A non-crossable line the ego's centre is beyond no longer throws it back
    (``line_relief``)."""
    lane_adoption: LaneAdoptionConfig | None = field(default_factory=LaneAdoptionConfig)
    """The path follows the ego into a lane beside it that the ego has settled on
    (``lane_adoption``)."""

    def __post_init__(self) -> None:
        for f in fields(self):
            value, kind = getattr(self, f.name), _KINDS[f.name]
            ok = isinstance(value, bool) if kind is bool else (value is None
                                                                or isinstance(value, kind))
            if not ok:
                what = "True or False" if kind is bool else f"a {kind.__name__} or None"
                raise ValueError(f"RulesConfig.{f.name} must be {what}, got {value!r}")

    @classmethod
    def paper(cls) -> RulesConfig:
        """Every rule off: the controller of the paper."""
        return cls(red_light_stop=False, pedestrian_stop=None, right_of_way=None,
                   ignore_followers=False, overtake_bias=None, wheel_nr=None, bumper_ttc=False,
                   curve_speed_cap=False, standing_vehicle_stop=None,
                   junction_approach=None, lane_change_gap=None, line_relief=None,
                   lane_adoption=None)
