"""Run scenarios with one driver, each episode in its own process, and print one row each.

    python scripts/run_scenarios.py --driver udmc [--jobs 2] [--out runs/all]
        [--seeds 0-9] [--run-args="--solver fatrop"] [NAME ...]

Prints the wall time of every full run beside its metric row, then the Table III layout of all
of them (``udmc-sumo table``: one row per scenario, its runs averaged, so ``--seeds`` makes a
robustness sweep). Exit code 1 when any episode missed its goal, 2 for bad arguments.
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


def run_one(name: str, seed: int | None, driver: str, out: Path, extra: list[str]
            ) -> tuple[str, float, dict]:
    label = name if seed is None else f"{name}-s{seed}"
    run_dir = out / f"{label}-{driver}"
    seed_args = [] if seed is None else ["--seed", str(seed)]
    t0 = time.perf_counter()
    proc = subprocess.run([sys.executable, "-m", "udmc_sumo", "run", name, "--driver", driver,
                           "--out", str(run_dir), "-q", *seed_args, *extra],
                          capture_output=True, text=True)
    wall = time.perf_counter() - t0
    summary_file = run_dir / "summary.json"
    if not summary_file.is_file():
        return label, wall, {"end_reason": "error", "error": proc.stderr.strip()[-300:]}
    return label, wall, json.loads(summary_file.read_text())


def parse_seeds(text: str) -> list[int]:
    """``"3"``, ``"0-9"`` (inclusive) or ``"1,4,7"``."""
    try:
        if "-" in text:
            lo, hi = (int(v) for v in text.split("-", 1))
            seeds = list(range(lo, hi + 1))
        else:
            seeds = [int(v) for v in text.split(",")]
    except ValueError:
        msg = f"expected N, A-B or A,B,C, got {text!r}"
        raise argparse.ArgumentTypeError(msg) from None
    if not seeds or min(seeds) < 0:
        raise argparse.ArgumentTypeError(f"no non-negative seeds in {text!r}")
    return seeds


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("names", nargs="*", help="scenarios (default: all built-in)")
    ap.add_argument("--driver", default="sumo")
    ap.add_argument("--jobs", type=int, default=1, help="episodes in parallel (processes)")
    ap.add_argument("--out", type=Path, default=Path("runs/all"))
    ap.add_argument("--run-args", default="",
                    help="more options for 'udmc-sumo run'; write --run-args=\"--no-ttc\" "
                    "(with '=') when they begin with a dash")
    ap.add_argument("--seeds", type=parse_seeds, default=None,
                    help="run every scenario with each of these traffic seeds: N, A-B or A,B,C")
    args = ap.parse_args()
    names = args.names or list(builtin_scenarios())
    extra = shlex.split(args.run_args)
    jobs = [(n, seed) for n in names for seed in (args.seeds or [None])]
    print(f"{'scenario':<20} {'wall_s':>7} " + " ".join(f"{k:>14}" for k in KEYS), flush=True)
    failed = 0
    with ThreadPoolExecutor(max_workers=max(1, args.jobs)) as pool:
        for name, wall, s in pool.map(lambda j: run_one(*j, args.driver, args.out, extra), jobs):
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
