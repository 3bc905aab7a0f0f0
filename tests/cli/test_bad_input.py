"""Odd arguments and output folders: exit 2 and one line, before SUMO starts (issue 10)."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pandas as pd
import pytest

ROOT = Path(__file__).resolve().parents[2]


def cli(*args: str, cwd: Path = ROOT) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "udmc_sumo", *args], capture_output=True,
                          text=True, cwd=cwd, env={**os.environ, "PYTHONPATH": str(ROOT)},
                          timeout=300)


def one_line_exit_2(out: subprocess.CompletedProcess, needle: str) -> None:
    assert out.returncode == 2, out.stderr
    assert len(out.stderr.strip().splitlines()) == 1, out.stderr
    assert needle in out.stderr and "Traceback" not in out.stderr


@pytest.mark.parametrize(("args", "needle"), [
    (["--max-time", "nan"], "--max-time: must be positive and finite, got 'nan'"),
    (["--max-time", "inf"], "--max-time: must be positive and finite"),
    (["--seed", "-1"], "--seed: must be in [0, 2147483647], got -1"),
    (["--seed", str(2**31)], "--seed: must be in [0, 2147483647], got 2147483648"),
    (["--out", ""], "--out: empty folder name"),
    (["--out", "/proc/udmc-sumo/run"], "output folder: cannot write there"),
    (["--driver", "nobody"], "argument --driver: invalid choice"),
])
def test_bad_arguments(args: list[str], needle: str) -> None:
    one_line_exit_2(cli("run", "ml_acc", "-q", *args), needle)


def test_out_to_a_file(tmp_path: Path) -> None:
    target = tmp_path / "afile"
    target.write_text("x")
    one_line_exit_2(cli("run", "ml_acc", "--out", str(target / "sub")),
                    f"{target} is a file, not a folder")
    assert target.read_text() == "x"


def test_scenario_errors_found_on_the_network_are_exit_2(tmp_path: Path) -> None:
    text = (ROOT / "scenarios" / "ml_acc.toml").read_text()
    fast = tmp_path / "fast.toml"
    fast.write_text(text.replace("[ego]", "[ego]\nstart_speed_kmh = 190"))
    one_line_exit_2(cli("run", str(fast), "--out", str(tmp_path / "r")),
                    "fast.toml: ego.start_speed_kmh: 190 km/h is above")
    (tmp_path / "empty.xodr").write_text("")
    one_line_exit_2(cli("run", "ml_acc", "--map", str(tmp_path / "empty.xodr")),
                    "empty.xodr: --map: not an XML file")


@pytest.mark.slow
def test_a_run_folder_never_mixes_two_runs(tmp_path: Path) -> None:
    (tmp_path / "summary.json").write_text(json.dumps({"scenario": "earlier", "seed": 99}))
    (tmp_path / "steps.parquet").write_text("not parquet")
    (tmp_path / "keep.txt").write_text("mine")
    out = cli("run", "ml_acc", "--out", str(tmp_path), "--max-time", "0.5", "--seed", "4", "-q")
    assert out.returncode == 1, out.stderr
    assert "removing the earlier run's summary.json, steps.parquet" in out.stderr
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert summary["seed"] == 4 and summary["scenario"] == "ml_acc"
    assert len(pd.read_parquet(tmp_path / "steps.parquet")) == summary["steps"]
    assert (tmp_path / "keep.txt").read_text() == "mine"  # not a file of a run: left alone
    assert not [p for p in tmp_path.iterdir() if p.name.endswith(".part")]


@pytest.mark.slow
def test_unplaced_vehicles_reach_stderr(tmp_path: Path) -> None:
    text = (ROOT / "scenarios" / "ml_acc.toml").read_text()
    busy = tmp_path / "busy.toml"
    busy.write_text(text.replace("[ego]", "[traffic]\ncount = 1000\n\n[ego]", 1))
    out = cli("run", str(busy), "--out", str(tmp_path / "r"), "--max-time", "0.2", "-q")
    assert out.returncode == 1
    assert "of 1000 random vehicles" in out.stderr
