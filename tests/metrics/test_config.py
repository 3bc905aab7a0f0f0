"""MetricsConfig refuses every bad field with a ValueError that names it."""

from __future__ import annotations

import pytest

from udmc_sumo.metrics.config import MetricsConfig


@pytest.mark.parametrize(("field", "value"), [
    ("ttc_threshold_s", 0.0), ("ttc_threshold_s", float("nan")),
    ("leader_range_m", -1.0),
    ("impolite_decel_mps2", 0.0),
    ("impolite_range_m", 0.0),
    ("cause_range_m", 0.0), ("cause_range_m", 29.0),  # below impolite_range_m (30 m)
    ("event_merge_s", -0.1),
    ("marking_tolerance_m", -0.01), ("marking_tolerance_m", float("inf")),
    ("wrong_way_heading_deg", 89.0), ("wrong_way_heading_deg", 181.0),
    ("wrong_way_heading_deg", "135"),
])
def test_metrics_config_names_the_bad_field(field: str, value: object) -> None:
    with pytest.raises(ValueError, match=f"MetricsConfig.{field} "):
        MetricsConfig(**{field: value})


def test_metrics_config_bounds_are_inclusive_where_documented() -> None:
    cfg = MetricsConfig(event_merge_s=0.0, marking_tolerance_m=0.0, wrong_way_heading_deg=180.0,
                        impolite_range_m=40.0, cause_range_m=40.0)
    assert cfg.wrong_way_heading_deg == 180.0 and cfg.cause_range_m == cfg.impolite_range_m
