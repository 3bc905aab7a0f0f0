"""The control configs refuse bad values at construction, with a ValueError naming the field."""

from __future__ import annotations

import pytest

from udmc_sumo.control.ocp import OcpConfig, UdmcOcp
from udmc_sumo.control.rules.overtake_bias import OvertakeBiasConfig
from udmc_sumo.control.rules.pedestrian_stop import PedestrianStopConfig
from udmc_sumo.control.rules.right_of_way import RightOfWayConfig
from udmc_sumo.control.rules.switches import RulesConfig
from udmc_sumo.control.rules.wheel_nr import WheelNrConfig
from udmc_sumo.control.udmc import UdmcConfig
from udmc_sumo.drivers import make_driver
from udmc_sumo.vehicle import VehicleParams

OCP_BAD = [
    ("horizon", 0), ("horizon", 2.5), ("max_vehicles", -1), ("max_pedestrians", 1.0),
    ("line_slots", 0), ("fatrop_max_iter", 0), ("max_iter", 0),
    ("vehicle_shape", "square"), ("solver", "magic"), ("use_ttc", "yes"),
    ("ipopt_retry", 1), ("paper_solver_options", None),
    ("q_lon", -1.0), ("q_lat", float("nan")), ("q_yaw", -0.1), ("q_v", -1.0), ("q_vy", -1.0),
    ("q_terminal", 0.0), ("r_accel", -1.0), ("r_steer", -1.0), ("rd_accel", -1.0),
    ("rd_steer", -1.0), ("a_min", 0.0), ("a_min", 1.0), ("a_max", 0.0), ("delta_max", 0.0),
    ("da_max", -0.1), ("ddelta_max", 0.0), ("tol", 0.0), ("potentials", {}),
]


@pytest.mark.parametrize(("name", "value"), OCP_BAD)
def test_ocp_config_names_the_bad_field(name: str, value: object) -> None:
    with pytest.raises(ValueError, match=f"OcpConfig.{name}"):
        OcpConfig(**{name: value})


UDMC_BAD = [
    ("predictor", "foo"), ("uncertainty_aware", "no"), ("vehicle_radius", 0.0),
    ("pedestrian_radius", -1.0), ("leader_range", 0.0), ("speed_margin", 0.9),
    ("max_fallback_steps", -1), ("max_fallback_steps", 2.0), ("fallback_decel", 0.0),
    ("yellow_decel", float("inf")), ("stop_margin", -0.5), ("ocp", None),
    ("speed_profile", {}), ("rules", None),
]


@pytest.mark.parametrize(("name", "value"), UDMC_BAD)
def test_udmc_config_names_the_bad_field(name: str, value: object) -> None:
    with pytest.raises(ValueError, match=f"UdmcConfig.{name}"):
        UdmcConfig(**{name: value})


def test_an_unknown_predictor_fails_when_the_driver_is_made() -> None:
    with pytest.raises(ValueError, match=r"predictor.*igpr"):
        make_driver("udmc", predictor="foo")
    with pytest.raises(ValueError, match=r"RulesConfig\.right_of_way"):
        make_driver("udmc", right_of_way="off")
    assert make_driver("udmc", right_of_way=None, predictor="cv").config.rules.right_of_way is None


@pytest.mark.parametrize("name", ["red_light_stop", "pedestrian_stop", "right_of_way",
                                  "ignore_followers", "overtake_bias", "wheel_nr", "bumper_ttc",
                                  "curve_speed_cap"])
def test_rules_config_refuses_a_switch_of_the_wrong_kind(name: str) -> None:
    with pytest.raises(ValueError, match=f"RulesConfig.{name}"):
        RulesConfig(**{name: "on"})


@pytest.mark.parametrize(("make", "match"), [
    (lambda: OvertakeBiasConfig(offset=0.0), "OvertakeBiasConfig.offset"),
    (lambda: WheelNrConfig(range=0.0), "WheelNrConfig.range"),
    (lambda: WheelNrConfig(floor=0.5, range=0.5), "WheelNrConfig.floor"),
    (lambda: PedestrianStopConfig(gap=0.0), "PedestrianStopConfig.gap"),
    (lambda: PedestrianStopConfig(lookahead=-1.0), "PedestrianStopConfig.lookahead"),
    (lambda: PedestrianStopConfig(corridor=-1.0), "PedestrianStopConfig.corridor"),
    (lambda: RightOfWayConfig(gap_s=0.0), "RightOfWayConfig.gap_s"),
    (lambda: VehicleParams(kf=0.0), "VehicleParams.kf"),
    (lambda: VehicleParams(width=0.0), "VehicleParams.width"),
])
def test_rule_and_vehicle_configs_name_the_bad_field(make, match: str) -> None:
    with pytest.raises(ValueError, match=match):
        make()


def test_the_ocp_takes_its_step_from_the_closed_loop() -> None:
    with pytest.raises(ValueError, match="dt"):
        UdmcOcp(OcpConfig(horizon=2), VehicleParams(), RulesConfig(), 0.0)
    assert UdmcOcp(OcpConfig(horizon=2), VehicleParams(), RulesConfig(), 0.1).dt == 0.1
