"""The maps configs reject bad values, naming the field."""

from __future__ import annotations

import pytest

from udmc_sumo.maps.lane_graph import GraphConfig
from udmc_sumo.maps.lane_lines import LaneLineConfig
from udmc_sumo.maps.reference_path import PathConfig


@pytest.mark.parametrize(("make", "name"), [
    (lambda: GraphConfig(change_length=0.0), "change_length"),
    (lambda: GraphConfig(change_cost=-1.0), "change_cost"),
    (lambda: GraphConfig(min_change_length=50.0), "min_change_length"),
    (lambda: PathConfig(sample_step=0.0), "sample_step"),
    (lambda: PathConfig(smoothing=-1.0), "smoothing"),
    (lambda: LaneLineConfig(turn_angle=0.0), "turn_angle"),
    (lambda: LaneLineConfig(turn_angle=4.0), "turn_angle"),
    (lambda: LaneLineConfig(max_tilt=2.0), "max_tilt"),
    (lambda: LaneLineConfig(vclass=""), "vclass"),
    (lambda: GraphConfig(vclass="car"), "vclass"),
    (lambda: PathConfig(window=float("inf")), "window"),
])
def test_configs_reject_bad_values_naming_the_field(make, name: str) -> None:
    with pytest.raises(ValueError, match=name):
        make()


