"""SIGINT and SIGTERM at random moments of `udmc-sumo run ml_acc --driver udmc` (issue 10).

Each run gets its signal a random 0-3 s into the closed loop (after the first progress line);
it must exit with 130 / 143 within 1 s, with summary.json (end_reason "interrupted") and
steps.parquet written. Prints x/N per signal and the latencies.

    python3 scripts/check_signals.py [--runs 20] [--seed 0]
"""

from __future__ import annotations

import argparse
import json
import os
import random
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import pandas as pd

ROOT = Path(__file__).resolve().parents[1]
LIMIT_S = 1.0


def one_run(signum: int, delay: float, out: Path) -> tuple[bool, float, str]:
    proc = subprocess.Popen(
        [sys.executable, "-m", "udmc_sumo", "run", "ml_acc", "--driver", "udmc", "--out",
         str(out)], stderr=subprocess.PIPE, stdout=subprocess.DEVNULL, text=True, cwd=ROOT,
        env={**os.environ, "PYTHONPATH": str(ROOT)})
    assert proc.stderr is not None
    for line in proc.stderr:
        if "m to goal" in line:
            break
    time.sleep(delay)
    t0 = time.perf_counter()
    proc.send_signal(signum)
    rest = proc.stderr.read()
    code = proc.wait(timeout=60)
    latency = time.perf_counter() - t0
    try:
        summary = json.loads((out / "summary.json").read_text())
        steps = len(pd.read_parquet(out / "steps.parquet"))
    except (OSError, ValueError) as exc:
        return False, latency, f"no results: {exc}; {rest.strip()[-200:]}"
    ok = (code == 128 + signum and summary["end_reason"] == "interrupted"
          and steps == summary["steps"] and latency <= LIMIT_S)
    return ok, latency, (f"exit {code}, {summary['end_reason']}, {steps} steps, "
                         f"{latency:.3f} s")


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=20, help="runs per signal")
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args()
    rng = random.Random(args.seed)
    all_ok = True
    with tempfile.TemporaryDirectory(prefix="udmc-signals-") as tmp:
        for signum in (signal.SIGINT, signal.SIGTERM):
            name = signal.Signals(signum).name
            results = []
            for i in range(args.runs):
                ok, latency, what = one_run(signum, rng.uniform(0.0, 3.0), Path(tmp) / f"r{i}")
                results.append((ok, latency))
                if not ok:
                    print(f"  {name} run {i}: FAILED: {what}")
            good = sum(ok for ok, _ in results)
            lat = sorted(latency for _, latency in results)
            print(f"{name}: {good}/{args.runs} ended within {LIMIT_S:g} s with results written; "
                  f"latency median {lat[len(lat) // 2]:.3f} s, max {lat[-1]:.3f} s")
            all_ok &= good == args.runs
    return 0 if all_ok else 1


if __name__ == "__main__":
    sys.exit(main())
