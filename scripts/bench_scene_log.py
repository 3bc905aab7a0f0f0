"""What the scene log costs: one scenario run with it off and on, the same seeded run each time.

    python scripts/bench_scene_log.py [--scenario ml_acc] [--driver udmc] [--repeat 2]
                                      [--max-time S]

Runs alternate (off, on, off, on, ...) so that a slow spell of a shared machine hits both. Prints
the wall time of each run, the median of both settings and the slowdown, and, measured inside the
runs with logging on, the time spent in ``SceneLog.record`` (per step) and ``SceneLog.write``:
that direct cost is what the wall times' difference estimates, without their noise.
"""

from __future__ import annotations

import argparse
import statistics
import sys
import tempfile
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

from udmc_sumo.drivers import make_driver
from udmc_sumo.experiments.episode import run_episode
from udmc_sumo.experiments.scene_log import SceneLog
from udmc_sumo.scenario import load_scenario


def _timed(fn: Callable[..., Any], into: list[float]) -> Callable[..., Any]:
    def wrapper(*args: Any, **kwargs: Any) -> Any:
        t0 = time.perf_counter()
        try:
            return fn(*args, **kwargs)
        finally:
            into.append(time.perf_counter() - t0)
    return wrapper


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--scenario", default="ml_acc")
    p.add_argument("--driver", default="udmc")
    p.add_argument("--repeat", type=int, default=2, help="runs of each setting (default 2)")
    p.add_argument("--max-time", type=float, default=None, help="cut the runs short [s]")
    args = p.parse_args(argv)
    scenario = load_scenario(args.scenario)
    record_s: list[float] = []
    write_s: list[float] = []
    SceneLog.record = _timed(SceneLog.record, record_s)  # type: ignore[method-assign]
    SceneLog.write = _timed(SceneLog.write, write_s)  # type: ignore[method-assign]
    walls: dict[bool, list[float]] = {False: [], True: []}
    steps = 0
    with tempfile.TemporaryDirectory(prefix="bench_scene_log-") as tmp:
        for k in range(args.repeat):
            for on in (False, True):
                t0 = time.perf_counter()
                result = run_episode(scenario, make_driver(args.driver),
                                     out_dir=Path(tmp) / f"run{k}-{int(on)}",
                                     max_time=args.max_time, log_scene=on)
                walls[on].append(time.perf_counter() - t0)
                steps = result.summary["steps"]
                print(f"run {k + 1} scene log {'on ' if on else 'off'}: "
                      f"{walls[on][-1]:7.2f} s wall, {steps} steps", flush=True)
    off, on = statistics.median(walls[False]), statistics.median(walls[True])
    direct = sum(record_s) + sum(write_s)
    runs_on = len(walls[True])
    print(f"\n{args.scenario} / {args.driver}, {steps} steps, median of {args.repeat} run(s) each")
    print(f"  scene log off: {off:7.2f} s wall")
    print(f"  scene log on:  {on:7.2f} s wall  ({100 * (on / off - 1):+.1f} %)")
    print(f"  direct cost: record {1e3 * sum(record_s) / max(1, len(record_s)):.3f} ms per step, "
          f"write {1e3 * sum(write_s) / max(1, len(write_s)):.0f} ms per run; "
          f"{direct / runs_on:.2f} s per run = {100 * direct / runs_on / off:.1f} % of a run")
    return 0


if __name__ == "__main__":
    sys.exit(main())
