"""The Table III helper: summary.json files -> one table, and its Markdown form."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from udmc_sumo.experiments.table import summaries_frame, summaries_table, to_markdown


def write(folder: Path, **fields) -> Path:
    folder.mkdir(parents=True)
    base = {"scenario": "ml_acc", "driver": "udmc", "seed": 0, "reached_goal": True,
            "end_reason": "goal", "travel_time_s": 16.65, "steps": 333, "metric_steps": 333,
            "collisions": 0, "rule_violations": 0, "impolite": 0, "ttc_alarm_s": 0.0,
            "ttc_valid_fraction": 0.2312, "step_ms_mean": 35.07, "step_ms_std": 13.0}
    (folder / "summary.json").write_text(json.dumps({**base, **fields}))
    return folder / "summary.json"


def test_one_run_per_cell_gives_the_paper_layout(tmp_path: Path) -> None:
    write(tmp_path / "a")
    write(tmp_path / "b", scenario="sig_inter", travel_time_s=16.5, collisions=1,
          rule_violations=2, impolite=3, ttc_alarm_s=0.2, ttc_valid_fraction=0.278,
          step_ms_mean=25.44, step_ms_std=14.32)
    write(tmp_path / "c", scenario="roundabout", driver="fsm", reached_goal=False,
          end_reason="collision", travel_time_s=None)
    table = summaries_table([tmp_path])
    assert list(table.columns) == ["Method", "Scenario", "Success", "Comp. Time (ms)", "Col.",
                                   "TRV", "IB", "TTC < 1.5 s (s) (valid %)", "Travel Time (s)"]
    rows = table.to_dict("records")
    assert [(r["Method"], r["Scenario"]) for r in rows] == [
        ("fsm", "Roundabout"), ("udmc", "ML-ACC"), ("udmc", "Sig-Inter")]
    assert rows[1]["Comp. Time (ms)"] == "35.07 ± 13.00"
    assert rows[1]["TTC < 1.5 s (s) (valid %)"] == "0.00 ± 0.00 (23.1%)"
    assert [r["Success"] for r in rows] == ["0/1", "1/1", "0/1"]  # Sig-Inter: a collision
    assert (rows[2]["Col."], rows[2]["TRV"], rows[2]["IB"]) == ("1", "2", "3")
    assert rows[2]["TTC < 1.5 s (s) (valid %)"] == "0.20 ± 0.00 (27.8%)"
    assert rows[2]["Travel Time (s)"] == "16.50 ± 0.00"
    assert rows[0]["Travel Time (s)"] == "n/a"  # never reached the goal
    md = to_markdown(table).splitlines()
    assert md[0].startswith("| Method") and md[1].startswith("|:")
    assert len(md) == 5 and all(line.count("|") == 10 for line in md)


def test_several_seeds_pool_the_step_times(tmp_path: Path) -> None:
    # Two runs of 3 steps each: [1, 2, 3] and [5, 6, 7] -> pooled mean 4, sd sqrt(5.6)
    write(tmp_path / "s0", step_ms_mean=2.0, step_ms_std=1.0, metric_steps=3, collisions=1,
          travel_time_s=10.0)
    write(tmp_path / "s1", seed=1, step_ms_mean=6.0, step_ms_std=1.0, metric_steps=3,
          collisions=2, travel_time_s=12.0, ttc_alarm_s=0.5, ttc_valid_fraction=0.5)
    row = summaries_table([tmp_path / "s0" / "summary.json", tmp_path / "s1"]).iloc[0]
    assert row["Comp. Time (ms)"] == f"4.00 ± {5.6 ** 0.5:.2f}"
    assert row["Col."] == "3" and row["Success"] == "0/2"
    assert row["Travel Time (s)"] == f"11.00 ± {2 ** 0.5:.2f}"
    assert row["TTC < 1.5 s (s) (valid %)"] == (f"0.25 ± {0.5 / 2 ** 0.5:.2f} "
                                                f"({100 * (0.2312 + 0.5) / 2:.1f}%)")
    assert len(summaries_frame([tmp_path])) == 2


def test_two_variants_of_one_driver_are_two_rows_with_their_success_counts(
        tmp_path: Path) -> None:
    # A time-limit run is a failure, and its sim time is no travel time.
    write(tmp_path / "d0", variant="udmc")
    write(tmp_path / "d1", variant="udmc", seed=1, reached_goal=False, end_reason="time_limit",
          travel_time_s=None)
    write(tmp_path / "d2", variant="udmc", seed=2, travel_time_s=18.65)
    write(tmp_path / "p0", variant="udmc[no_ttc,predictor=cv]")
    write(tmp_path / "p1", variant="udmc[no_ttc,predictor=cv]", seed=1, rule_violations=1)
    write(tmp_path / "old", driver="sumo")  # no variant recorded: its driver's name
    rows = summaries_table([tmp_path]).to_dict("records")
    assert [(r["Method"], r["Success"]) for r in rows] == [
        ("sumo", "1/1"), ("udmc", "2/3"), ("udmc[no_ttc,predictor=cv]", "1/2")]
    assert rows[1]["Travel Time (s)"] == f"17.65 ± {2 ** 0.5:.2f}"


def test_missing_path_is_an_error(tmp_path: Path) -> None:
    with pytest.raises(FileNotFoundError, match="nope"):
        summaries_table([tmp_path / "nope"])
    assert summaries_table([tmp_path]).empty
