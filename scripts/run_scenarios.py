"""Run scenarios with one driver, each episode in its own process, and print one row each.

    python scripts/run_scenarios.py --driver udmc [--jobs 2] [--out runs/all]
        [--run-args "--solver fatrop"] [NAME ...]

Prints the wall time of every full run beside its metric row, then the Table III layout of all
of them (``udmc-sumo table``). Exit code 1 when any episode missed its goal.
"""

from __future__ import annotations

import argparse
import json
import shlex
import subprocess
import sys
import time
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

from udmc_sumo.scenario import builtin_scenarios

KEYS = ("end_reason", "travel_time_s", "collisions", "rule_violations", "impolite",
        "ttc_alarm_s", "ttc_valid_fraction", "step_ms_p50", "step_ms_p99", "solver_failures")


def run_one(name: str, driver: str, out: Path, extra: list[str]) -> tuple[str, float, dict]:
    t0 = time.perf_counter()
    proc = subprocess.run([sys.executable, "-m", "udmc_sumo", "run", name, "--driver", driver,
                           "--out", str(out / f"{name}-{driver}"), "-q", *extra],
                          capture_output=True, text=True)
    wall = time.perf_counter() - t0
    summary_file = out / f"{name}-{driver}" / "summary.json"
    if not summary_file.is_file():
        return name, wall, {"end_reason": "error", "error": proc.stderr.strip()[-300:]}
    return name, wall, json.loads(summary_file.read_text())


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("names", nargs="*", help="scenarios (default: all built-in)")
    ap.add_argument("--driver", default="sumo")
    ap.add_argument("--jobs", type=int, default=1, help="episodes in parallel (processes)")
    ap.add_argument("--out", type=Path, default=Path("runs/all"))
    ap.add_argument("--run-args", default="", help="more options for 'udmc-sumo run'")
    args = ap.parse_args()
    names = args.names or list(builtin_scenarios())
    extra = shlex.split(args.run_args)
    print(f"{'scenario':<20} {'wall_s':>7} " + " ".join(f"{k:>14}" for k in KEYS), flush=True)
    failed = 0
    with ThreadPoolExecutor(max_workers=max(1, args.jobs)) as pool:
        for name, wall, s in pool.map(lambda n: run_one(n, args.driver, args.out, extra), names):
            failed += s.get("end_reason") != "goal"
            cells = [s.get(k) for k in KEYS]
            text = " ".join(f"{(f'{c:.3g}' if isinstance(c, float) else str(c)):>14}"
                            for c in cells)
            print(f"{name:<20} {wall:7.1f} {text}", flush=True)
            if s.get("error"):
                print(f"    error: {s['error']}", flush=True)
    from udmc_sumo.experiments.table import summaries_table, to_markdown

    print()
    print(to_markdown(summaries_table([args.out])))
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
