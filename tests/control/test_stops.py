"""The light a UDMC ego stops for, and the walls of its F_TL field (eq. 23)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from udmc_sumo.control.stops import light_to_stop_for
from udmc_sumo.observation import LightState, TrafficLight


def _red(paths, name: str, s: float) -> tuple[TrafficLight, float]:
    path = paths[name]
    x, y = path.position(s)
    line = np.array([x, y, float(path.heading_at(s))])
    return TrafficLight(tls_id="t", link_index=0, state=LightState.RED, distance=s,
                        stop_line=line), s


def test_walls_span_the_lane_about_the_ego_on_a_straight_approach(paths) -> None:
    light, s = _red(paths, "sig_inter", 45.0)
    path = paths["sig_inter"]
    ego = path.position(10.0, 0.3)  # 35 m before the line, a little off centre
    stop = light_to_stop_for([light], path, 10.0, 5.0, 1.75, 3.0, ego_xy=ego)
    assert stop is not None
    # The lane's walls, moved out by the ego's 0.3 m off the axis so it stays as far inside.
    assert stop.tl[4] == -stop.tl[5] == pytest.approx(1.75 + 0.3, abs=0.02)
    assert abs(stop.line_s - s) < 0.5


def test_walls_open_for_an_ego_off_the_stop_lines_axis(paths) -> None:
    """A red light after a turn: the ego, still before the bend, is far off the line's axis;
    lane-wide walls would put it outside them (a barrier of millions)."""
    path = paths["sig_inter"]
    # The ego's route turns left in the crossing: a line on the exit road, the ego before it.
    end = path.length - 5.0
    light, _ = _red(paths, "sig_inter", end)
    ego = path.position(20.0)
    across = abs(-(ego[0] - light.stop_line[0]) * math.sin(light.stop_line[2])
                 + (ego[1] - light.stop_line[1]) * math.cos(light.stop_line[2]))
    assert across > 10.0
    stop = light_to_stop_for([light], path, 20.0, 5.0, 1.75, 3.0, ego_xy=ego)
    assert stop is not None
    # Just wide enough to hold the ego, a lane's half width inside them.
    assert stop.tl[4] == stop.tl[5] * -1 == pytest.approx(across + 1.75)
    # Without the ego's position (the FSM baseline's use) the walls stay the lane's.
    plain = light_to_stop_for([light], path, 20.0, 5.0, 1.75, 3.0)
    assert plain is not None and plain.tl[4] == 1.75
