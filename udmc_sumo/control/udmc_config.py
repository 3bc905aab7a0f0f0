"""``UdmcConfig``: the options of the UDMC Driver (``control.udmc``) around its OCP."""

from __future__ import annotations

from dataclasses import dataclass, field

from udmc_sumo.checks import check_choice, check_positive, check_range
from udmc_sumo.control.ocp import OcpConfig
from udmc_sumo.control.reference import SpeedProfileConfig
from udmc_sumo.control.rules.switches import RulesConfig
from udmc_sumo.prediction import PREDICTOR_NAMES


@dataclass(frozen=True)
class UdmcConfig:
    """Options of the UDMC Driver around its OCP."""

    ocp: OcpConfig = field(default_factory=OcpConfig)
    speed_profile: SpeedProfileConfig = field(
        default_factory=lambda: SpeedProfileConfig(d_max=2.0, a_lat_max=3.0))
    """Reference speed profile; stops (goal, red light) are planned at 2 m/s^2, so that the
    OCP, which follows the reference with some lag, never has to brake hard at the end. Curves
    are taken at up to 3 m/s^2 laterally: at 2 m/s^2 the curve cap held the ego at 5-7 m/s
    round Town03's roundabout and Mix-T-U's long bend, 1.2 to 2.6 s slower than at 3 m/s^2
    (the paper's runs drove the ring at about 5 m/s^2); 3.5 m/s^2 took the built-in U-turn too
    fast and left the route."""
    predictor: str = "igpr"
    """Motion predictor of surrounding agents: ``igpr``, ``lstm``, ``cv``, ``ctrv``, ``ctra`` or
    ``none``."""
    uncertainty_aware: bool = False
    """Widen vehicle and pedestrian fields by the predictor's standard deviation."""
    vehicle_radius: float = 60.0
    """Vehicles farther than this from the ego are ignored [m]."""
    pedestrian_radius: float = 30.0
    """Pedestrians farther than this from the ego are ignored [m]."""
    leader_range: float = 60.0
    """Look this far ahead along the path for a leader [m]."""
    speed_margin: float = 1.05
    """Hard speed bound = target speed times this [-] (at least 1)."""
    max_fallback_steps: int = 5
    """Consecutive failures served from the previous plan before braking."""
    fallback_decel: float = 3.0
    """Deceleration when braking along the lane [m/s^2]."""
    yellow_decel: float = 3.0
    """Stop for yellow when the stop line can be reached with this deceleration [m/s^2]."""
    yellow_commit_decel: float = 5.0
    """... and, once stopping for it, while it can be reached with this [m/s^2]."""
    stop_margin: float = 1.0
    """The reference stops the ego's front this far before a stop line [m]."""
    rules: RulesConfig = field(default_factory=RulesConfig)
    """The rules the paper does not have, one switch each."""
    track_agents: bool = False
    """Estimate the agents' states with one Kalman filter each (``control.agent_filter``)
    before prediction, stops and fields use them: for noisy or late V2X observations."""
    agent_position_sd: float = 0.5
    """[m] Position noise of the agents' observations the filter assumes."""
    agent_speed_sd: float = 0.5
    """[m/s] Speed noise of the agents' observations the filter assumes."""
    agent_latency_steps: int = 0
    """Control steps the agents' observations are late; the filter predicts them this far."""

    def __post_init__(self) -> None:
        for name, kind in (("ocp", OcpConfig), ("speed_profile", SpeedProfileConfig),
                           ("rules", RulesConfig)):
            if not isinstance(getattr(self, name), kind):
                raise ValueError(f"UdmcConfig.{name} must be a {kind.__name__}, "
                                 f"got {getattr(self, name)!r}")
        check_choice(self, "predictor", PREDICTOR_NAMES)
        if not isinstance(self.uncertainty_aware, bool):
            raise ValueError(f"UdmcConfig.uncertainty_aware must be True or False, "
                             f"got {self.uncertainty_aware!r}")
        check_positive(self, ("vehicle_radius", "pedestrian_radius", "leader_range",
                              "fallback_decel", "yellow_decel", "yellow_commit_decel"),
                       ("stop_margin", "agent_position_sd", "agent_speed_sd"))
        if not isinstance(self.track_agents, bool):
            raise ValueError(f"UdmcConfig.track_agents must be True or False, "
                             f"got {self.track_agents!r}")
        check_range(self, "agent_latency_steps", 0, 1000, integer=True)
        check_range(self, "speed_margin", 1.0)
        check_range(self, "max_fallback_steps", 0, integer=True)
