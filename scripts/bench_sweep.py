"""Trials per minute of a tiny sweep with 1 and 2 workers (the local process pool).

    python scripts/bench_sweep.py [--driver udmc] [--seeds 4] [--max-time 5] [--json FILE]

Each worker count runs the same trials (the four built-in scenarios x ``--seeds`` seeds, the
scenarios' own traffic, episodes cut at ``--max-time`` simulated seconds) into a fresh temporary
store, so nothing is reused between the two; the figure includes each trial's process start,
which a sweep pays too.
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
from pathlib import Path

from udmc_sumo.experiments.sweep import LocalExecutor, run_sweep
from udmc_sumo.experiments.sweep_spec import SweepSpec, Variant


def bench(workers: int, spec: SweepSpec) -> dict[str, float]:
    with tempfile.TemporaryDirectory(prefix="bench-sweep-") as tmp:
        outcome = run_sweep(spec.trials(), Path(tmp), LocalExecutor(workers))
    return {"workers": workers, "trials": outcome.ran, "failed": outcome.failed,
            "wall_s": round(outcome.wall_s, 2),
            "trials_per_min": round(60 * outcome.ran / outcome.wall_s, 2)}


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--driver", default="udmc")
    ap.add_argument("--seeds", type=int, default=1, help="seeds per scenario (default 1)")
    ap.add_argument("--max-time", type=float, default=5.0)
    ap.add_argument("--json", type=Path, default=None)
    args = ap.parse_args()
    spec = SweepSpec(variants=(Variant(args.driver, {}, args.driver),),
                     seeds=tuple(range(args.seeds)), vehicles=(None,), spawn_m=(None, None),
                     max_time=args.max_time)
    rows = [bench(w, spec) for w in (1, 2)]
    for r in rows:
        print(f"{r['workers']} worker(s): {r['trials']} trials ({r['failed']} failed) in "
              f"{r['wall_s']:.1f} s: {r['trials_per_min']:.2f} trials/min", flush=True)
    print(f"speed-up with 2 workers: {rows[1]['trials_per_min'] / rows[0]['trials_per_min']:.2f}x")
    if args.json is not None:
        args.json.write_text(json.dumps(rows, indent=2) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
