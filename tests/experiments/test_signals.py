"""SIGINT and SIGTERM end a run at once, with its results written (issue 10: Ctrl-C was lost
inside CasADi, SIGTERM wrote nothing and left the previous run's summary in place)."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pandas as pd
import pytest

from udmc_sumo import cli
from udmc_sumo.drivers import make_driver
from udmc_sumo.experiments import episode
from udmc_sumo.experiments.episode import run_episode
from udmc_sumo.experiments.signals import Interrupted
from udmc_sumo.scenario import load_scenario

pytestmark = pytest.mark.slow  # closed-loop SUMO runs

ROOT = Path(__file__).resolve().parents[2]


def interrupt_a_udmc_run(out: Path, signum: int, after_s: float) -> tuple[int, float, str]:
    """Send ``signum`` ``after_s`` into the closed loop; (exit code, latency [s], stderr)."""
    proc = subprocess.Popen(
        [sys.executable, "-m", "udmc_sumo", "run", "ml_acc", "--driver", "udmc", "--out",
         str(out)], stderr=subprocess.PIPE, stdout=subprocess.DEVNULL, text=True, cwd=ROOT,
        env={**os.environ, "PYTHONPATH": str(ROOT)})
    assert proc.stderr is not None
    for line in proc.stderr:  # the first progress line: the closed loop is running
        if " s to goal" in line or "m to goal" in line:
            break
    time.sleep(after_s)
    t0 = time.perf_counter()
    proc.send_signal(signum)
    rest = proc.stderr.read()
    code = proc.wait(timeout=30)
    return code, time.perf_counter() - t0, rest


@pytest.mark.parametrize(("signum", "code"), [(signal.SIGINT, 130), (signal.SIGTERM, 143)])
def test_signal_ends_a_udmc_run_with_its_results(tmp_path: Path, signum: int, code: int) -> None:
    (tmp_path / "summary.json").write_text(json.dumps({"end_reason": "goal", "seed": 99}))
    rc, latency, stderr = interrupt_a_udmc_run(tmp_path, signum, 0.3)
    assert rc == code, stderr
    assert latency < 2.0  # 1 s is the promise (scripts/check_signals.py); slack for a busy CI
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert summary["end_reason"] == "interrupted" and summary["seed"] == 0
    assert summary["signal"] == signal.Signals(signum).name and summary["steps"] > 0
    assert len(pd.read_parquet(tmp_path / "steps.parquet")) == summary["steps"]
    assert "partial results were written to" in stderr and "Traceback" not in stderr


def test_interrupt_before_the_run_writes_nothing_and_says_so(tmp_path: Path, monkeypatch,
                                                            capsys) -> None:
    real = episode.load_network

    def interrupted_conversion(scenario):
        os.kill(os.getpid(), signal.SIGINT)  # arrives while the network is being converted
        return real(scenario)

    monkeypatch.setattr(episode, "load_network", interrupted_conversion)
    out = tmp_path / "run"
    code = cli.main(["run", "ml_acc", "--out", str(out), "-q"])
    assert code == 130
    assert not out.exists()
    err = capsys.readouterr().err
    assert "before the run started; no results were written" in err
    assert "partial results" not in err
    assert signal.getsignal(signal.SIGINT) is signal.default_int_handler


def test_library_run_raises_interrupted_with_the_result(tmp_path: Path) -> None:
    def progress(t: float, _limit: float, _d: float) -> None:
        if t >= 1.0:
            os.kill(os.getpid(), signal.SIGTERM)

    previous = signal.getsignal(signal.SIGTERM)
    with pytest.raises(Interrupted) as info:
        run_episode(load_scenario("ml_acc"), make_driver("sumo"), out_dir=tmp_path,
                    progress=progress)
    assert info.value.exit_code == 143 and info.value.result is not None
    assert info.value.result.summary["end_reason"] == "interrupted"
    assert 0.9 <= info.value.result.summary["sim_time_s"] <= 1.1  # stopped at the next step
    assert signal.getsignal(signal.SIGTERM) is previous


def test_sigterm_during_network_conversion_leaves_no_temporary_folder(tmp_path: Path) -> None:
    cache = tmp_path / "cache" / "networks"  # $UDMC_SUMO_CACHE/networks
    net = tmp_path / "fresh.xodr"  # new content, so it is converted rather than found cached
    net.write_text((ROOT / "networks" / "ml_acc.xodr").read_text() + "<!-- fresh -->\n")
    proc = subprocess.Popen(
        [sys.executable, "-m", "udmc_sumo", "run", "ml_acc", "--map", str(net), "--out",
         str(tmp_path / "run"), "-q"], stderr=subprocess.PIPE, text=True, cwd=ROOT,
        env={**os.environ, "PYTHONPATH": str(ROOT), "UDMC_SUMO_CACHE": str(cache.parent)})
    deadline = time.monotonic() + 60
    while not (cache.is_dir() and list(cache.glob(".convert-*"))):
        assert proc.poll() is None and time.monotonic() < deadline, "no conversion seen"
        time.sleep(0.005)
    proc.send_signal(signal.SIGTERM)
    _, stderr = proc.communicate(timeout=30)
    assert proc.returncode == 143, stderr
    assert "no results were written" in stderr
    assert not list(cache.glob(".convert-*"))
    assert not (tmp_path / "run").exists()
