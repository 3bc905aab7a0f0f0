"""``udmc-sumo sweep``, ``sweep-report`` and ``compare``: the spec, the store that resumes, dead
and hanging workers, the Dask path, the reports. Tiny sweeps: SUMO's own driver, a few seconds of
simulated time each."""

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

from udmc_sumo.experiments.sweep_report import wilson_interval
from udmc_sumo.experiments.sweep_spec import SweepSpec, SweepSpecError, read_sweep_file
from udmc_sumo.experiments.trial_store import TrialStore
from udmc_sumo.experiments.trial_worker import FAULT_ENV

ROOT = Path(__file__).resolve().parents[2]
TINY = ("--scenarios", "ml_acc", "--driver", "sumo", "--vehicles", "5", "--max-time", "2",
        "--workers", "1", "-q")


def cli(*args: str, env: dict[str, str] | None = None) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "udmc_sumo", *args], capture_output=True,
                          text=True, cwd=ROOT, env={**os.environ, **(env or {})}, timeout=600)


def records(out: Path) -> dict[str, dict]:
    return TrialStore(out).records()


def by_seed(out: Path) -> dict[int, dict]:
    return {r["trial"]["seed"]: r for r in records(out).values()}


def no_variant(text: str) -> object:
    raise ValueError(f"no variants in this test ({text})")


def test_defaults_are_table_v() -> None:
    trials = SweepSpec().trials()
    assert len(trials) == 4 * 40
    assert {t.scenario for t in trials} == {"ml_acc", "roundabout", "sig_inter", "mix_t_u"}
    assert {(t.driver, t.traffic.vehicles, t.traffic.spawn_min_m, t.traffic.spawn_max_m)
            for t in trials} == {("udmc", 100, 5.0, 300.0)}
    assert len({t.key for t in trials}) == len(trials)


def test_sweep_file_is_read_and_swept(tmp_path: Path) -> None:
    f = tmp_path / "s.toml"
    f.write_text('scenarios = ["ml_acc"]\nseeds = "0-2"\n[traffic]\nvehicles = [10, 20]\n'
                 'spawn_max_m = 120\n[perturbation]\nlatency_steps = [0, 2]\n')
    spec = read_sweep_file(f, no_variant)
    trials = spec.trials()
    assert len(trials) == 3 * 2 * 2
    assert {t.traffic.spawn_max_m for t in trials} == {120.0}
    assert {t.perturbation.latency_steps for t in trials} == {0, 2}


def test_sweep_file_sweeps_pedestrians(tmp_path: Path) -> None:
    f = tmp_path / "s.toml"
    f.write_text('scenarios = ["mix_t_u"]\nseeds = [0]\n[traffic]\npedestrians = [0, 20]\n')
    trials = read_sweep_file(f, no_variant).trials()
    assert sorted(t.traffic.pedestrians for t in trials) == [0, 20]
    assert {t.traffic.pedestrians for t in SweepSpec().trials()} == {None}  # the scenario's own


@pytest.mark.slow  # two short closed-loop runs
def test_pedestrians_option_reaches_the_trials_and_the_report(tmp_path: Path) -> None:
    import pandas as pd

    out = tmp_path / "sw"
    res = cli("sweep", "--out", str(out), "--scenarios", "mix_t_u", "--driver", "sumo",
              "--seeds", "0", "--vehicles", "0", "--pedestrians", "0,6", "--spawn-range", "5,40",
              "--max-time", "1", "--workers", "1", "-q")
    assert res.returncode == 0, res.stderr
    seen = {}
    for rec in records(out).values():
        steps = pd.read_parquet(out / "runs" / rec["run_dir"] / "steps.parquet")
        seen[rec["trial"]["traffic"]["pedestrians"]] = int(steps["n_persons"].max())
    # mix_t_u's two scripted pedestrians set off after 3 s: the persons seen are random ones.
    assert seen[0] == 0 and seen[6] >= 1, seen
    report = cli("sweep-report", str(out), "--no-figures")
    assert report.returncode == 0 and "pedestrians" in report.stdout, report.stdout


@pytest.mark.parametrize("text, where", [
    ("seeds = [0, 1", "not valid TOML"),
    ("sedes = [0]", "sedes: unknown key"),
    ("seeds = [0, -1]", "seeds"),
    ("[traffic]\nvehicles = [1.5]", "traffic.vehicles"),
    ("[traffic]\npedestrians = [2.5]", "traffic.pedestrians"),
    ("[traffic]\npedestrians = [-1]", "pedestrians must be an integer in"),
    ("[perturbation]\ndrop_probability = [2.0]", "drop_probability"),
    ("scenarios = []", "scenarios"),
])
def test_bad_sweep_file_is_one_named_line(tmp_path: Path, text: str, where: str) -> None:
    f = tmp_path / "bad.toml"
    f.write_text(text + "\n")
    with pytest.raises(SweepSpecError, match=where) as info:
        read_sweep_file(f, no_variant)
    assert "\n" not in str(info.value)


def test_bad_sweep_file_exits_2_with_one_line(tmp_path: Path) -> None:
    f = tmp_path / "bad.toml"
    f.write_text('drivers = ["udmc --no-such-option"]\n')
    out = cli("sweep", "--spec", str(f), "--out", str(tmp_path / "o"))
    assert out.returncode == 2
    lines = out.stderr.strip().splitlines()
    assert len(lines) == 1 and "--no-such-option" in lines[0], out.stderr
    assert not (tmp_path / "o" / "trials").exists()


def test_unregistered_variant_fails_at_spec_time(tmp_path: Path) -> None:
    out = cli("compare", "--out", str(tmp_path), "--method", "sumo", "--method", "nosuch",
              "--ablation", "none")
    assert out.returncode == 2
    assert out.stderr.strip().splitlines() == [
        "udmc-sumo: error: driver variant 'nosuch': unknown driver 'nosuch' (known: "
        + ", ".join(sorted(__import__("udmc_sumo.drivers").drivers.DRIVERS)) + ")"]


def test_wilson_interval() -> None:
    lo, hi = wilson_interval(5, 10)
    assert (lo, hi) == (pytest.approx(0.2366, abs=1e-4), pytest.approx(0.7634, abs=1e-4))
    assert wilson_interval(10, 10)[1] == pytest.approx(1.0)
    assert wilson_interval(0, 10)[0] == 0.0
    assert wilson_interval(38, 40)[0] == pytest.approx(0.8346, abs=1e-3)


def test_sweep_killed_part_way_resumes_each_trial_exactly_once(tmp_path: Path) -> None:
    out = tmp_path / "sw"
    proc = subprocess.Popen([sys.executable, "-m", "udmc_sumo", "sweep", "--out", str(out),
                             "--seeds", "0-3", *TINY], cwd=ROOT, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)
    deadline = time.monotonic() + 300
    while not records(out) and time.monotonic() < deadline and proc.poll() is None:
        time.sleep(0.2)
    proc.send_signal(signal.SIGTERM)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 128 + signal.SIGTERM, err
    first = set(records(out))
    assert f"sweep stopped by SIGTERM; {len(first)} finished trial(s) are stored" in err
    assert 1 <= len(first) < 4
    again = cli("sweep", "--out", str(out), "--seeds", "0-3", *TINY)
    assert again.returncode == 0, again.stderr
    assert f"4 trials, {len(first)} already stored, {4 - len(first)} run" in again.stdout
    stored = records(out)
    assert sorted(r["trial"]["seed"] for r in stored.values()) == [0, 1, 2, 3]
    assert all(r["status"] == "ok" and r["end_reason"] == "time_limit"
               for r in stored.values())
    assert len(list((out / "runs").glob("*/summary.json"))) == 4
    assert cli("sweep", "--out", str(out), "--seeds", "0-3", *TINY).stdout.count(
        "4 already stored, 0 run") == 1


def test_dead_worker_is_recorded_and_retried(tmp_path: Path) -> None:
    out = tmp_path / "sw"
    died = cli("sweep", "--out", str(out), "--seeds", "0-1", *TINY, env={FAULT_ENV: "exit:1"})
    assert died.returncode == 1
    seeds = by_seed(out)
    assert seeds[0]["status"] == "ok"
    assert (seeds[1]["status"], seeds[1]["failure"]) == ("failed", "worker died")
    assert "exit code 70" in seeds[1]["error"]
    assert "0 run" in cli("sweep", "--out", str(out), "--seeds", "0-1", *TINY).stdout
    retried = cli("sweep", "--out", str(out), "--seeds", "0-1", *TINY, "--retry-failed")
    assert retried.returncode == 0, retried.stderr
    assert "1 already stored, 1 run (0 failed)" in retried.stdout
    assert by_seed(out)[1]["status"] == "ok"
    report = cli("sweep-report", str(out), "--no-figures")
    assert report.returncode == 0, report.stderr
    assert "goal not reached: time_limit" in report.stdout
    # Cut at 2 s, no trial reached the goal; none collided: safe by the paper's criterion.
    row = pd.read_csv(out / "report.csv").iloc[0]
    assert (row["Success (%)"], row["Safe (%)"]) == (0.0, 100.0)


def test_hanging_trial_is_a_timeout(tmp_path: Path) -> None:
    out = tmp_path / "sw"
    t0 = time.perf_counter()
    res = cli("sweep", "--out", str(out), "--seeds", "0", *TINY, "--trial-time-limit", "3",
              env={FAULT_ENV: "hang"})
    assert res.returncode == 1
    assert time.perf_counter() - t0 < 60
    (rec,) = records(out).values()
    assert (rec["status"], rec["failure"]) == ("failed", "timeout")
    report = cli("sweep-report", str(out), "--no-figures")
    assert "time-out (wall-time limit)" in report.stdout
    assert (out / "report.md").is_file() and (out / "report.csv").is_file()
    index = (out / "index.html").read_text()  # the report's tables, then the trials' runs
    assert "killed" in index and "Runs (0)" in index  # the hung trial left no run folder


def test_dask_local_gives_the_pool_outcomes(tmp_path: Path) -> None:
    pytest.importorskip("distributed", reason="Dask distributed is not installed "
                        "(pip install 'udmc-sumo[cluster]')")
    args = ("--seeds", "0-1", "--scenarios", "ml_acc,sig_inter", "--driver", "sumo",
            "--vehicles", "10", "--max-time", "2", "-q")
    pool = cli("sweep", "--out", str(tmp_path / "pool"), *args, "--workers", "2")
    dask = cli("sweep", "--out", str(tmp_path / "dask"), *args, "--dask-local", "2")
    assert pool.returncode == 0, pool.stderr
    assert dask.returncode == 0, dask.stderr
    keys = ("status", "reached_goal", "end_reason", "sim_time_s", "steps", "collisions",
            "rule_violations", "collision_events")
    a, b = records(tmp_path / "pool"), records(tmp_path / "dask")
    assert set(a) == set(b) and len(a) == 4
    assert {k: {f: r[f] for f in keys} for k, r in a.items()} == \
        {k: {f: r[f] for f in keys} for k, r in b.items()}


def test_compare_writes_tables_iii_and_iv(tmp_path: Path) -> None:
    res = cli("compare", "--out", str(tmp_path), "--method", "sumo", "--ablation", "sumo",
              "--scenarios", "ml_acc", "--seeds", "0", "--max-time", "2", "--workers", "1", "-q")
    assert res.returncode == 0, res.stderr
    iii = (tmp_path / "table_iii.md").read_text()
    assert "| sumo" in iii and "ML-ACC" in iii and "0/1" in iii
    assert (tmp_path / "table_iv.csv").is_file() and (tmp_path / "compare.md").is_file()
    assert "table_iii.md" in (tmp_path / "index.html").read_text()
    assert json.loads(next((tmp_path / "trials").glob("*.json")).read_text())["trial"][
        "traffic"]["vehicles"] is None  # the scenarios' own traffic


def _alive(pid: int) -> bool:
    try:
        state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except (FileNotFoundError, ProcessLookupError):
        return False
    return state not in ("Z", "X")  # a zombie has ended; only its exit status waits


@pytest.mark.skipif(not Path("/proc/self/task").is_dir(), reason="needs Linux /proc")
def test_a_trial_child_ends_when_its_parent_is_killed(tmp_path: Path) -> None:
    code = ("import sys; from pathlib import Path; "
            "from udmc_sumo.experiments.trial_worker import execute_trial; "
            "from udmc_sumo.experiments.trials import Trial; "
            "execute_trial(Trial('ml_acc', 'sumo'), Path(sys.argv[1]), None)")
    parent = subprocess.Popen([sys.executable, "-c", code, str(tmp_path)], cwd=ROOT,
                              env={**os.environ, FAULT_ENV: "hang"})
    children: list[int] = []
    deadline = time.monotonic() + 60
    while not children and time.monotonic() < deadline:
        time.sleep(0.2)
        text = Path(f"/proc/{parent.pid}/task/{parent.pid}/children").read_text()
        children = [int(p) for p in text.split()]
    assert children, "the trial child did not start"
    time.sleep(1.0)  # past the child's imports: its parent watch is running
    parent.kill()
    parent.wait()
    deadline = time.monotonic() + 20
    while _alive(children[0]) and time.monotonic() < deadline:
        time.sleep(0.2)
    assert not _alive(children[0])


def test_failure_classes_name_the_other_party_and_the_place() -> None:
    from udmc_sumo.experiments.sweep_report import failure_kinds

    record = {"status": "ok", "reached_goal": False, "collisions": 2, "solver_failures": 3,
              "rule_violations_by_kind": {"marking": 1, "red_light": 0},
              "collision_events": [
                  {"other_kind": "person", "in_junction": True},
                  {"other_kind": "", "other_type": "DEFAULT_VEHTYPE", "in_junction": False}]}
    assert failure_kinds(record) == ["collision with a pedestrian (junction)",
                                      "collision with a vehicle (lane)",
                                      "rule violation: marking", "solver fallbacks"]
    assert failure_kinds({"status": "failed", "failure": "timeout"}) == [
        "time-out (wall-time limit)"]
