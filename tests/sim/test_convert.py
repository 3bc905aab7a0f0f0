import math

import pytest

from udmc_sumo.observation import LightState
from udmc_sumo.sim.convert import (
    centre_from_front,
    front_from_centre,
    light_state_from_sumo,
    link_states_from_sumo,
    sumo_from_yaw,
    wrap_angle,
    yaw_from_sumo,
)


@pytest.mark.parametrize(("sumo_deg", "yaw"), [(0, math.pi / 2), (90, 0.0), (180, -math.pi / 2),
                                               (270, math.pi), (45, math.pi / 4)])
def test_sumo_angle_is_clockwise_from_north(sumo_deg: float, yaw: float) -> None:
    assert wrap_angle(yaw_from_sumo(sumo_deg) - yaw) == pytest.approx(0.0, abs=1e-12)
    assert sumo_from_yaw(yaw) == pytest.approx(sumo_deg % 360)


def test_wrap_angle_range() -> None:
    for a in (-7.0, -math.pi, 0.0, math.pi, 3 * math.pi, 10.0):
        w = wrap_angle(a)
        assert -math.pi < w <= math.pi
        assert math.sin(w) == pytest.approx(math.sin(a)) and math.cos(w) == pytest.approx(
            math.cos(a))


def test_front_bumper_and_centre_round_trip() -> None:
    fx, fy = front_from_centre(10.0, 5.0, math.pi / 2, 4.0)
    assert (fx, fy) == pytest.approx((10.0, 7.0))
    assert centre_from_front(fx, fy, math.pi / 2, 4.0) == pytest.approx((10.0, 5.0))


@pytest.mark.parametrize(("char", "state"), [
    ("r", LightState.RED), ("R", LightState.RED), ("u", LightState.RED),  # u: red-yellow
    ("y", LightState.YELLOW), ("Y", LightState.YELLOW),
    ("G", LightState.GREEN), ("g", LightState.GREEN), ("s", LightState.GREEN),
    ("o", LightState.OFF), ("O", LightState.OFF),
])
def test_each_sumo_signal_character(char: str, state: LightState) -> None:
    assert light_state_from_sumo(char) is state


def test_signal_string_decodes_per_link_index() -> None:
    states = link_states_from_sumo("GgruyO")
    assert states == (LightState.GREEN, LightState.GREEN, LightState.RED, LightState.RED,
                      LightState.YELLOW, LightState.OFF)
    assert link_states_from_sumo("") == ()
