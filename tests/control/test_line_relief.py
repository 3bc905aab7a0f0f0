"""Line relief: a non-crossable line the ego's centre is beyond no longer throws it back."""

from __future__ import annotations

import math

import numpy as np
import pytest

from udmc_sumo.control.ocp import OcpConfig, UdmcOcp
from udmc_sumo.control.rules.line_relief import LineReliefConfig, relieve_for_body, relieve_lines
from udmc_sumo.control.rules.switches import RulesConfig
from udmc_sumo.vehicle import VehicleParams, step_numpy

# Three lanes 3.5 m wide, the path in the middle one: road edges at +-5.25, lines at +-1.75.
OFFSET = np.array([[5.25, 1.75, -1.75, -5.25]])
CFG = LineReliefConfig()


def relieve(kind: list[int], r0: float, virtual: bool = False,
            offset: np.ndarray = OFFSET) -> tuple[np.ndarray, np.ndarray, int]:
    return relieve_lines(offset, np.array([kind]), np.array([virtual]), r0, 0.9, CFG)


def test_lines_the_ego_is_inside_are_kept() -> None:
    for r0 in (0.0, 1.0, -1.5):  # straddling a line is not beyond it
        offset, kind, n = relieve([2, 2, 2, 2], r0)
        assert n == 0 and kind.tolist() == [[2, 2, 2, 2]] and offset == pytest.approx(OFFSET)


def test_a_solid_line_between_lanes_the_ego_is_beyond_becomes_crossable() -> None:
    # The ego passed into the right lane, then the line turned solid.
    _, kind, n = relieve([2, 1, 2, 2], -3.4)
    assert n == 1 and kind.tolist() == [[2, 1, 1, 2]]


def test_the_road_edge_is_never_relieved() -> None:
    # Off the road beyond the right edge: the edge keeps pushing it back; the line between
    # the lanes it went over is relieved.
    _, kind, n = relieve([2, 1, 2, 2], -6.0)
    assert n == 1 and kind.tolist() == [[2, 1, 1, 2]]


def test_a_virtual_line_moves_out_beyond_the_ego() -> None:
    # In a junction a lane off its path: the VPF's lines at +-2.0 around the path.
    vpf = np.array([[2.0, -2.0, 0.0, 0.0]])
    offset, kind, n = relieve([2, 2, 0, 0], 3.3, virtual=True, offset=vpf)
    assert n == 1 and kind.tolist() == [[2, 2, 0, 0]]
    assert offset[0, :2] == pytest.approx([3.3 + 0.9 + 0.3, -2.0])


def test_config_is_checked() -> None:
    with pytest.raises(ValueError, match="clearance"):
        LineReliefConfig(clearance=-0.1)


def test_lines_under_the_wheels_move_out_beyond_them() -> None:
    # At 38 deg to the path, the front-left wheel 8 cm inside the left line.
    veh = VehicleParams()
    offset = np.array([[1.77, -1.75, -5.26, 0.0]])
    out = relieve_for_body(offset, np.array([[2, 2, 2, 0]]), 0.17, 0.67, veh, CFG)
    front_left = 0.17 + veh.lf * math.sin(0.67) + 0.5 * veh.width * math.cos(0.67)
    rear_right = 0.17 - veh.lr * math.sin(0.67) - 0.5 * veh.width * math.cos(0.67)
    assert out[0, 0] == pytest.approx(front_left + CFG.body_clearance)
    assert out[0, 1] == pytest.approx(rear_right - CFG.body_clearance)  # 0.2 m from it
    assert out[0, 2:].tolist() == [-5.26, 0.0]  # the next lane's edge: far
    straight = relieve_for_body(offset, np.array([[2, 2, 2, 0]]), 0.0, 0.0, veh, CFG)
    assert straight.tolist() == offset.tolist()


def test_a_standing_ego_wedged_at_an_angle_drives_out() -> None:
    """Town10HD seed-2500 route 20, Town03 seed-1500 route 17: stopped mid-change at 38 deg,
    its front wheel at the line, the ego stood for good (any motion moved that wheel out).
    With the lines under its wheels relieved while slow, it straightens up and drives on."""
    veh, n, dt = VehicleParams(), 10, 0.05
    ocp = UdmcOcp(OcpConfig(), veh, RulesConfig(), dt)
    lines, kind = np.tile([1.77, -1.75, -5.26, 0.0], (n, 1)), np.tile([2, 2, 2, 0], (n, 1))

    def solve(x0, u, guess, relieve):
        vals = ocp.neutral_values(x0)
        vals["u_prev"] = u
        vals["ref"] = np.c_[x0[0] + 0.3 * np.arange(1, n + 1), np.zeros((n, 2)),
                            np.full(n, 6.5)]
        off = relieve_for_body(lines, kind, x0[1], x0[2], veh, CFG) \
            if relieve and x0[3] < CFG.body_speed else lines
        vals["line_offset"], vals["line_nr"] = off, (kind == 2).astype(float)
        vals["line_cr"] = np.zeros((n, 4))
        return ocp.solve(ocp.layout.pack(vals), *guess, 8.0, None)

    for relieve in (False, True):
        x0, u = np.array([0.0, 0.17, 0.67, 0.0, 0.0, 0.0]), np.zeros(2)
        guess = (np.tile(x0, (n + 1, 1)), np.zeros((n, 2)))
        for _ in range(100):
            res = solve(x0, u, guess, relieve)
            u = res.u[0]
            x0 = step_numpy(x0, u, veh, dt)
            guess = (np.vstack([res.x[1:], res.x[-1:]]), np.vstack([res.u[1:], res.u[-1:]]))
        if relieve:
            assert x0[0] > 3.0 and abs(x0[2]) < 0.2 and abs(x0[1]) < 1.0
        else:
            assert x0[0] < 0.1  # the wedge itself: it does not move
