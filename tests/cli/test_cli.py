"""The command line as a user meets it: listings, one-line errors, exit codes, outputs."""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]


def cli(*args: str, env: dict[str, str] | None = None,
        cwd: Path = ROOT) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "udmc_sumo", *args], capture_output=True,
                          text=True, cwd=cwd, env={**os.environ, **(env or {})}, timeout=300)


def test_scenarios_lists_one_line_each() -> None:
    out = cli("scenarios")
    assert out.returncode == 0, out.stderr
    lines = out.stdout.strip().splitlines()
    names = {line.split()[0] for line in lines}
    assert {"ml_acc", "roundabout", "sig_inter", "mix_t_u", "town03_ml_acc"} <= names
    assert any("45 km/h" in line for line in lines if line.startswith("ml_acc "))


@pytest.mark.slow
def test_run_writes_log_and_summary(tmp_path: Path) -> None:
    out = cli("run", "ml_acc", "--out", str(tmp_path), "--max-time", "2", "--seed", "7")
    assert out.returncode == 1  # cut short by --max-time: the goal is not reached
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert summary["seed"] == 7 and summary["end_reason"] == "time_limit"
    assert (tmp_path / "steps.parquet").stat().st_size > 0
    assert "time_limit" in out.stdout


@pytest.mark.slow
def test_full_run_exits_zero_at_the_goal(tmp_path: Path) -> None:
    out = cli("run", "sig_inter", "--out", str(tmp_path), "-q")
    assert out.returncode == 0, out.stdout + out.stderr
    assert "goal reached" in out.stdout


@pytest.mark.parametrize(("args", "needle"), [
    (["run", "no_such_scenario"], "unknown scenario 'no_such_scenario'"),
    (["run", "ml_acc", "--max-time", "-1"], "--max-time: must be positive"),
    (["run", "ml_acc", "--map", "/nonexistent/map.xodr"], "network file not found"),
])
def test_bad_input_is_one_line_and_exit_2(args: list[str], needle: str) -> None:
    out = cli(*args)
    assert out.returncode == 2
    assert needle in out.stderr
    assert len(out.stderr.strip().splitlines()) == 1
    assert "Traceback" not in out.stderr


def test_bad_scenario_file_names_file_and_field(tmp_path: Path) -> None:
    bad = tmp_path / "broken.toml"
    bad.write_text('network = "ml_acc"\ntarget_speed_kmh = "fast"\nduration_s = 5\n'
                   '[ego]\nstart = [20, -5.25]\ngoal = [100, -5.25]\n')
    out = cli("run", str(bad))
    assert out.returncode == 2
    assert out.stderr.strip() == ("udmc-sumo: error: broken.toml: target_speed_kmh: expected a "
                                  "number, got 'fast'")


def test_gui_without_display_says_why(tmp_path: Path) -> None:
    env = {k: v for k, v in os.environ.items() if k not in ("DISPLAY", "WAYLAND_DISPLAY")}
    out = subprocess.run([sys.executable, "-m", "udmc_sumo", "run", "ml_acc", "--gui", "--out",
                          str(tmp_path)], capture_output=True, text=True, cwd=ROOT, env=env,
                         timeout=120)
    assert out.returncode == 1
    assert "no display" in out.stderr and len(out.stderr.strip().splitlines()) == 1


@pytest.mark.skipif(shutil.which("xvfb-run") is None,
                    reason="xvfb-run not installed (Debian package xvfb): no virtual display")
def test_gui_runs_the_same_episode_through_sumo_gui(tmp_path: Path) -> None:
    out = subprocess.run(["xvfb-run", "-a", sys.executable, "-m", "udmc_sumo", "run", "ml_acc",
                          "--gui", "--max-time", "2", "--out", str(tmp_path), "-q"],
                         capture_output=True, text=True, cwd=ROOT, timeout=180)
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert summary["end_reason"] == "time_limit", out.stderr
    assert summary["steps"] == 40
