"""Run a sweep's trials that are not in its store yet, on a local pool or a Dask cluster.

Every trial runs in a child process of its own (``trial_worker``); the executor only decides
where that happens: ``LocalExecutor`` keeps ``workers`` children running at once, ``DaskExecutor``
submits the same function to a Dask distributed cluster (an existing one by address, or a
``LocalCluster`` bound to 127.0.0.1). Each record is written to the store the moment its trial
ends, by this process alone. A signal (SIGINT, SIGTERM) stops the running children and ends the
sweep; what was stored stays, and the same command later runs only the rest.
"""

from __future__ import annotations

import logging
import os
import time
from collections.abc import Callable, Iterator
from concurrent.futures import ThreadPoolExecutor, as_completed
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Protocol

from udmc_sumo.experiments.trial_store import TrialStore
from udmc_sumo.experiments.trial_worker import execute_trial, stop_all_trials
from udmc_sumo.experiments.trials import TrialLike

log = logging.getLogger(__name__)

DEFAULT_TRIAL_TIME_LIMIT_S = 1800.0
"""[s] of wall time one trial may take before it is killed and recorded as a time-out."""


class Executor(Protocol):
    def run(self, trials: list[TrialLike], runs_root: Path, time_limit_s: float | None
            ) -> Iterator[dict[str, Any]]:
        """Each trial's record as it finishes, in any order."""
        ...


@dataclass
class LocalExecutor:
    workers: int = max(1, os.cpu_count() or 1)

    def run(self, trials: list[TrialLike], runs_root: Path, time_limit_s: float | None
            ) -> Iterator[dict[str, Any]]:
        pool = ThreadPoolExecutor(max_workers=max(1, self.workers))
        try:
            futures = [pool.submit(execute_trial, t, runs_root, time_limit_s) for t in trials]
            for fut in as_completed(futures):
                yield fut.result()
        finally:
            pool.shutdown(wait=False, cancel_futures=True)
            stop_all_trials()
            pool.shutdown(wait=True)


class DistributedMissing(RuntimeError):
    pass


def _distributed() -> Any:
    try:
        import distributed
    except ImportError:
        raise DistributedMissing("Dask distributed is not installed: pip install "
                                 "'udmc-sumo[cluster]' (or dask[distributed])") from None
    return distributed


@dataclass
class DaskExecutor:
    """``scheduler``: an existing cluster's address; else ``local_workers`` processes on
    127.0.0.1 (one thread each: a worker runs one trial child at a time)."""

    scheduler: str | None = None
    local_workers: int = 2

    def run(self, trials: list[TrialLike], runs_root: Path, time_limit_s: float | None
            ) -> Iterator[dict[str, Any]]:
        distributed = _distributed()
        cluster = None
        if self.scheduler is None:
            cluster = distributed.LocalCluster(n_workers=self.local_workers,
                                               threads_per_worker=1, host="127.0.0.1",
                                               dashboard_address=None, processes=True)
        client = distributed.Client(cluster if cluster is not None else self.scheduler)
        futures = []
        try:
            futures = [client.submit(execute_trial, t, runs_root.resolve(), time_limit_s,
                                     key=f"trial-{t.key}", pure=False) for t in trials]
            for fut in distributed.as_completed(futures):
                yield fut.result()
        finally:
            client.cancel(futures)
            client.close()
            if cluster is not None:
                cluster.close()


@dataclass
class SweepOutcome:
    total: int
    skipped: int
    ran: int
    failed: int
    wall_s: float


Progress = Callable[[dict[str, Any]], None]


def run_sweep(trials: list[TrialLike], out: Path, executor: Executor, *,
              retry_failed: bool = False, time_limit_s: float | None = None,
              on_record: Progress | None = None) -> SweepOutcome:
    """Run the ``trials`` missing from the store in ``out`` (and with ``retry_failed`` the
    failed ones); ``on_record`` is called with each record as it is stored."""
    store = TrialStore(out).create()
    todo = store.pending(trials, retry_failed)
    t0 = time.perf_counter()
    failed = ran = 0
    if todo:
        for record in executor.run(todo, store.runs_dir, time_limit_s):
            store.put(record)
            ran += 1
            failed += record.get("status") != "ok"
            if on_record is not None:
                on_record(record)
    return SweepOutcome(total=len(trials), skipped=len(trials) - len(todo), ran=ran,
                        failed=failed, wall_s=time.perf_counter() - t0)
