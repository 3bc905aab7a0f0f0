"""Line relief: a non-crossable line the ego's centre is beyond no longer throws it back."""

from __future__ import annotations

import numpy as np
import pytest

from udmc_sumo.control.rules.line_relief import LineReliefConfig, relieve_lines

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
