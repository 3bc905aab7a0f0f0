"""The horizon's lane lines: computed at a few points, interpolated along a lane, taken from the
nearest sample on the point's own lane across a change of lane."""

from __future__ import annotations

import numpy as np
import pytest

from udmc_sumo.control.horizon_lines import horizon_lane_lines
from udmc_sumo.maps.lane_lines import lane_lines
from udmc_sumo.maps.network import RoadNetwork
from udmc_sumo.maps.reference_path import ReferencePath


def _horizons(path: ReferencePath) -> list[np.ndarray]:
    return [s0 + 0.55 * np.arange(1, 11) for s0 in np.arange(0.0, path.end_s - 6.0, 1.3)]


@pytest.mark.parametrize("name", ["ml_acc", "sig_inter"])
def test_samples_are_exact_and_between_them_a_lane_keeps_its_lines(
        name: str, nets: dict[str, RoadNetwork], paths: dict[str, ReferencePath]) -> None:
    path, net = paths[name], nets[name]
    crossed = 0
    for s in _horizons(path):
        got = horizon_lane_lines(path, net, s, 4)
        full = lane_lines(path, net, s, slots=4)
        lanes = [path.road_lane_at(float(v)) for v in s]
        samples = {0, 5, 9} | {k for k in range(1, 10) if lanes[k] is not lanes[k - 1]} \
            | {k - 1 for k in range(1, 10) if lanes[k] is not lanes[k - 1]}
        crossed += len(samples) > 3
        for k in range(10):
            if k in samples:
                np.testing.assert_array_equal(got.offset[k], full.offset[k])
            # Every point keeps the kinds of lines of its own lane.
            assert got.virtual[k] == full.virtual[k] or k not in samples
            own = [j for j in samples if lanes[j] is lanes[k]]
            assert any(np.array_equal(got.kind[k], full.kind[j]) for j in own)
        # Interpolated offsets move smoothly: within the span of the real ones on this horizon.
        assert np.all(np.abs(got.offset - full.offset) < 1.0)
    assert crossed > 0  # the routes change lanes (junctions) somewhere
