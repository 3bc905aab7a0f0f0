"""UDMC against a simulated ego that is not its model: actuator lag and parameter error.

    python scripts/bench_plant.py [--out FILE.jsonl] [--seeds N] [--workers 1|2]
                                  [--condition F,S,T ...] [--deadline HH:MM] [--table-only]

Runs the ``udmc`` driver on the four built-in scenarios, seeds 0 .. N-1 (the seed also draws the
plant's parameters, so each seed is another wrong car), under each condition of ``CONDITIONS``:
actuator lag 0, 0.1, 0.2, 0.3 s without parameter error, parameter error 10 and 20 % without
lag, and 20 % with 0.2 s lag, each with the driver told nothing (its OCP is the paper's); and the
lagged conditions again with the driver told the plant's time constant (``udmc
--mpc-actuator-lag S``: its OCP models the lag, ``control.actuators``). ``--condition`` runs only
the given (error F, plant lag S, driver's lag T) triples. One JSON line per episode is appended
to ``--out`` as it finishes (a cut-short sweep keeps what finished; a rerun skips episodes
already there), then a table per condition: success (goal reached without collision),
collisions, other ends, and the mean lateral tracking error, the mean |lane_offset| of the steps
(distance of the ego's centre from the centre of the lane SUMO maps it to). ``--deadline`` (UTC)
starts no episode after that time. At most two worker processes: the machine is shared.
"""

from __future__ import annotations

import argparse
import datetime as dt
import json
import sys
from collections import defaultdict
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
from pathlib import Path
from typing import Any

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # this checkout, not an installed one

BUILTIN = ("ml_acc", "roundabout", "sig_inter", "mix_t_u")
CONDITIONS: tuple[tuple[float, float, float], ...] = (
    # (model error F, plant's actuator lag S [s], the lag the driver is told T [s]); ordered so
    # that a cut-short sweep has the ends first
    (0.0, 0.0, 0.0), (0.2, 0.2, 0.2), (0.2, 0.2, 0.0), (0.0, 0.3, 0.3), (0.0, 0.3, 0.0),
    (0.2, 0.0, 0.0), (0.0, 0.2, 0.2), (0.0, 0.2, 0.0), (0.0, 0.1, 0.1), (0.0, 0.1, 0.0),
    (0.1, 0.0, 0.0),
)
Key = tuple[str, int, float, float, float]


def run_one(scenario: str, seed: int, error: float, lag: float,
            driver_lag: float) -> dict[str, Any]:
    from udmc_sumo.drivers import make_driver
    from udmc_sumo.experiments.episode import run_episode
    from udmc_sumo.scenario import load_scenario
    from udmc_sumo.sim.plant import PlantConfig

    row: dict[str, Any] = {"scenario": scenario, "seed": seed, "model_error": error,
                           "actuator_lag_s": lag, "driver_lag_s": driver_lag}
    options = {"actuator_lag": driver_lag} if driver_lag else {}
    try:
        result = run_episode(load_scenario(scenario), make_driver("udmc", **options), seed,
                             plant=PlantConfig(model_error=error, actuator_lag_s=lag))
    except Exception as exc:  # a crashed episode is a result of the sweep, not its end
        row.update(reached_goal=False, end_reason="error", collisions=0,
                   error=f"{type(exc).__name__}: {exc}")
        return row
    s, steps = result.summary, result.steps
    offset = np.abs(steps["lane_offset"].to_numpy(float))
    row.update(reached_goal=bool(s["reached_goal"]), end_reason=s["end_reason"],
               collisions=int(s.get("collisions", 0)), sim_time_s=s["sim_time_s"],
               lateral_error_mean_m=float(np.nanmean(offset)),
               lateral_error_max_m=float(np.nanmax(offset)),
               rule_violations=s.get("rule_violations"),
               solver_failures=s.get("solver_failures"), error=s.get("error", ""),
               plant_params=s["plant"]["params"])
    return row


def _key(row: dict[str, Any]) -> Key:
    # Rows written before the driver could be told the lag have no driver_lag_s: told nothing.
    return (row["scenario"], row["seed"], row["model_error"], row["actuator_lag_s"],
            row.get("driver_lag_s", 0.0))


def _read(path: Path) -> list[dict[str, Any]]:
    if not path.is_file():
        return []
    return [json.loads(line) for line in path.read_text().splitlines() if line.strip()]


def table(rows: list[dict[str, Any]]) -> str:
    groups: dict[tuple[float, float, float], list[dict[str, Any]]] = defaultdict(list)
    for r in rows:
        groups[_key(r)[2:]].append(r)
    out = ["| error F | plant lag S [s] | driver told T [s] | runs | success | collisions | "
           "other ends | lat. err. mean [m] | worst scenario (success) |",
           "|---:|---:|---:|---:|---:|---:|---|---:|---|"]
    for (err, lag, told) in sorted(groups):
        g = groups[(err, lag, told)]
        ok = [r["reached_goal"] and not r["collisions"] for r in g]
        ends = defaultdict(int)
        for r in g:
            if not r["reached_goal"]:
                ends[r["end_reason"]] += 1
        per: dict[str, list[bool]] = defaultdict(list)
        for r, o in zip(g, ok, strict=True):
            per[r["scenario"]].append(o)
        worst = min(per, key=lambda k: np.mean(per[k]))
        lat = [r["lateral_error_mean_m"] for r in g if "lateral_error_mean_m" in r]
        out.append(f"| {err:.0%} | {lag:.1f} | {told:.1f} | {len(g)} | {np.mean(ok):.0%} | "
                   f"{sum(r['collisions'] > 0 for r in g)} | "
                   f"{', '.join(f'{k} {v}' for k, v in sorted(ends.items())) or '-'} | "
                   f"{f'{np.mean(lat):.3f}' if lat else '-'} | "
                   f"{worst} ({sum(per[worst])}/{len(per[worst])}) |")
    return "\n".join(out)


def _condition(text: str) -> tuple[float, float, float]:
    try:
        err, lag, told = (float(v) for v in text.split(","))
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected F,S,T (three numbers), got {text!r}") from None
    return err, lag, told


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--out", type=Path, default=Path("runs/bench_plant.jsonl"))
    p.add_argument("--seeds", type=int, default=5)
    p.add_argument("--workers", type=int, choices=(1, 2), default=1)
    p.add_argument("--deadline", default=None, metavar="HH:MM",
                   help="UTC time after which no episode is started")
    p.add_argument("--condition", type=_condition, action="append", default=None,
                   metavar="F,S,T", help="run only this (model error, plant lag, driver's lag); "
                                         "repeatable (default: all of CONDITIONS)")
    p.add_argument("--table-only", action="store_true", help="only print the table of --out")
    args = p.parse_args(argv)
    done = {_key(r) for r in _read(args.out)}
    todo = [(sc, seed, *cond) for cond in (args.condition or CONDITIONS) for sc in BUILTIN
            for seed in range(args.seeds) if (sc, seed, *cond) not in done]
    deadline = None
    if args.deadline:
        hh, mm = (int(v) for v in args.deadline.split(":"))
        now = dt.datetime.now(dt.UTC)
        deadline = now.replace(hour=hh, minute=mm, second=0, microsecond=0)
    if not args.table_only:
        args.out.parent.mkdir(parents=True, exist_ok=True)
        with ProcessPoolExecutor(max_workers=args.workers) as pool, args.out.open("a") as f:
            running: set[Future[dict[str, Any]]] = set()
            while todo or running:
                while todo and len(running) < args.workers and (
                        deadline is None or dt.datetime.now(dt.UTC) < deadline):
                    running.add(pool.submit(run_one, *todo.pop(0)))
                if not running:
                    print(f"deadline reached: {len(todo)} episode(s) not run", file=sys.stderr)
                    break
                finished, running = wait(running, return_when=FIRST_COMPLETED)
                for fut in finished:
                    row = fut.result()
                    f.write(json.dumps(row) + "\n")
                    f.flush()
                    print(f"{row['scenario']:<10} s{row['seed']} F={row['model_error']:.1f} "
                          f"S={row['actuator_lag_s']:.1f} T={row['driver_lag_s']:.1f}: "
                          f"{row['end_reason']}, "
                          f"{row['collisions']} collision(s)", file=sys.stderr, flush=True)
    print(table(_read(args.out)))
    return 0


if __name__ == "__main__":
    sys.exit(main())
