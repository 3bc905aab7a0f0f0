"""One trial in a process of its own: ``execute_trial`` starts
``python -m udmc_sumo.experiments.trial_worker`` and turns whatever happens to it into a record.

libsumo runs one simulation per process, and a trial may hang or take its process down (a
crash in SUMO or a solver); a fresh child per trial keeps every trial apart. The child writes
its record atomically to a result file; the parent records ``timeout`` when the child outlives
the wall-time limit (it is killed) and ``worker died`` when it ends without a record.
``subprocess`` rather than ``multiprocessing``: Dask's worker processes are daemons, which may
not have ``multiprocessing`` children, and the same function serves both executors.

``UDMC_SUMO_TRIAL_FAULT=KIND[:SEED]`` (tests only) makes the child of every trial, or of the
trials with that seed, fail on purpose: ``exit`` (``os._exit``, a dying worker), ``hang``,
``raise`` (an exception in the run: a trial that errors).
A child whose parent is gone ends itself (nobody would record its result).
"""

from __future__ import annotations

import contextlib
import json
import os
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path
from typing import Any

from udmc_sumo.experiments.trials import TrialLike, failure_record, trial_from_dict

FAULT_ENV = "UDMC_SUMO_TRIAL_FAULT"
WORKER_LOG = "worker.log"
EXIT_WORKER_FAULT = 70
EXIT_ORPHANED = 71

_live: set[subprocess.Popen[bytes]] = set()
_live_lock = threading.Lock()


def execute_trial(trial: TrialLike, runs_root: Path, time_limit_s: float | None) -> dict[str, Any]:
    """Run ``trial`` in a child process; its record, also when the child fails."""
    run_dir = Path(runs_root) / trial.run_name
    run_dir.mkdir(parents=True, exist_ok=True)
    fd, result_name = tempfile.mkstemp(prefix=".result-", suffix=".json", dir=run_dir)
    os.close(fd)
    result_file = Path(result_name)
    result_file.unlink()
    t0 = time.perf_counter()
    cmd = [sys.executable, "-m", "udmc_sumo.experiments.trial_worker",
           json.dumps(trial.to_dict()), str(run_dir), str(result_file), str(os.getpid())]
    try:
        with open(run_dir / WORKER_LOG, "wb") as log_file:
            proc = subprocess.Popen(cmd, stdin=subprocess.DEVNULL, stdout=log_file,
                                    stderr=subprocess.STDOUT, env=_child_env())
            with _live_lock:
                _live.add(proc)
            try:
                code = proc.wait(timeout=time_limit_s)
            except subprocess.TimeoutExpired:
                proc.kill()
                proc.wait()
                return failure_record(trial, "timeout", f"still running after "
                                      f"{time_limit_s:g} s of wall time; killed",
                                      time.perf_counter() - t0)
            finally:
                with _live_lock:
                    _live.discard(proc)
        if result_file.is_file():
            record = json.loads(result_file.read_text(encoding="utf-8"))
            # Filed under the key the parent asked for: a child running other code (a checkout
            # updated mid-sweep) must not store its result where the sweep never looks.
            record["key"] = trial.key
            return record
        tail = _last_line(run_dir / WORKER_LOG)
        return failure_record(trial, "worker died", f"exit code {code}" +
                              (f": {tail}" if tail else ""), time.perf_counter() - t0)
    finally:
        with contextlib.suppress(FileNotFoundError):
            result_file.unlink()


def _child_env() -> dict[str, str]:
    """This process's environment, with this very copy of the package first on the path: the
    child runs the code the sweep was started with, also from a checkout."""
    here = str(Path(__file__).resolve().parents[2])
    path = os.environ.get("PYTHONPATH", "")
    return {**os.environ, "PYTHONPATH": here + (os.pathsep + path if path else "")}


def stop_all_trials(grace_s: float = 5.0) -> None:
    """Ask every child of this process to stop (SIGTERM: it writes its partial run), then kill
    those still running after ``grace_s``."""
    with _live_lock:
        procs = list(_live)
    for p in procs:
        with contextlib.suppress(OSError):
            p.terminate()
    deadline = time.monotonic() + grace_s
    for p in procs:
        try:
            p.wait(timeout=max(0.0, deadline - time.monotonic()))
        except subprocess.TimeoutExpired:
            p.kill()


def _last_line(path: Path) -> str:
    try:
        lines = path.read_text(encoding="utf-8", errors="replace").strip().splitlines()
    except OSError:
        return ""
    return lines[-1][:300] if lines else ""


def _inject_fault(trial: TrialLike) -> None:
    spec = os.environ.get(FAULT_ENV, "")
    if not spec:
        return
    kind, _, seed = spec.partition(":")
    if seed and int(seed) != trial.seed:
        return
    if kind == "exit":
        os._exit(EXIT_WORKER_FAULT)
    if kind == "hang":
        time.sleep(1e6)
    if kind == "raise":
        raise RuntimeError(f"{FAULT_ENV}={spec}: failing on purpose")


def _exit_with_parent(parent: int, poll_s: float = 1.0) -> None:
    """End this child when ``parent``, the process that started it, is gone (a Dask worker
    closed with its cluster, a sweep killed by SIGKILL): an orphaned trial would run on with no
    one to record it. The pid comes from the parent, as it may be gone before this runs."""
    def watch() -> None:
        while os.getppid() == parent:
            time.sleep(poll_s)
        os._exit(EXIT_ORPHANED)

    threading.Thread(target=watch, name="parent-watch", daemon=True).start()


def _main(argv: list[str]) -> int:
    import logging

    from udmc_sumo.experiments.run_folder import write_text_atomic
    from udmc_sumo.experiments.signals import Interrupted

    logging.basicConfig(level=logging.WARNING, format="%(levelname)s %(name)s: %(message)s")
    trial = trial_from_dict(json.loads(argv[0]))
    run_dir, result_file = Path(argv[1]), Path(argv[2])
    _exit_with_parent(int(argv[3]))
    t0 = time.perf_counter()
    try:
        _inject_fault(trial)
        record = trial.run(run_dir)
    except Interrupted as exc:
        return exc.exit_code  # stopped with the sweep: not a result, run again next time
    except Exception as exc:
        logging.getLogger(__name__).exception("trial %s", trial.key)
        record = failure_record(trial, "error", f"{type(exc).__name__}: {exc}",
                                time.perf_counter() - t0)
    write_text_atomic(result_file, json.dumps(record, default=str) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(_main(sys.argv[1:]))
