"""Benchmark the motion predictors on held-out windows: ADE/FDE, calibration, inference time.

Scores IGPR (the shipped models), CV and CTRV on the test windows of moving agents written by
``scripts/collect_prediction_data.py`` (maps and seeds never used in training), for vehicles and
pedestrians, with the breakdown by test group and the stationary windows apart; then on the UDMC
authors' CARLA recording ``sv_history.npy`` (cross-simulator check, vehicles, exact pi restored);
then IGPR's batched inference time for 1, 10 and 30 agents.

    python scripts/bench_prediction.py [--json results.json]

ADE: mean distance over the 10 predicted positions; FDE: at the last (0.5 s); both in metres,
averaged over windows. Calibration: share of true x and y coordinates within 1 and 2 predicted
standard deviations (a calibrated Gaussian gives 0.683 and 0.954; CV/CTRV std are heuristics).
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from pathlib import Path

import numpy as np

_ROOT = Path(__file__).resolve().parents[1]
if str(_ROOT) not in sys.path:
    sys.path.insert(0, str(_ROOT))

from udmc_sumo.prediction import make_predictor  # noqa: E402
from udmc_sumo.prediction.base import Predictor  # noqa: E402
from udmc_sumo.prediction.data import (  # noqa: E402
    ade_fde,
    calibration,
    is_stationary,
    load_sv_history,
    split_windows,
    windows_from_track,
)
from udmc_sumo.prediction.igpr import IGPRPredictor  # noqa: E402
from udmc_sumo.resources import data_dirs  # noqa: E402

NAMES = ("igpr", "cv", "ctrv")
KINDS = ("vehicle", "pedestrian")
CHUNK = 4096  # windows per predict call (bounds the kernel matrix in memory)


def default_data() -> Path:
    root = os.environ.get("UDMC_SUMO_CACHE")
    base = Path(root).expanduser() if root else Path.home() / ".cache" / "udmc-sumo"
    return base / "prediction"


def predictors(kind: str, models: Path | None) -> dict[str, Predictor]:
    igpr = (IGPRPredictor.from_file(models / f"{kind}.npz") if models is not None
            else make_predictor("igpr", kind))
    return {"igpr": igpr, "cv": make_predictor("cv", kind), "ctrv": make_predictor("ctrv", kind)}


def score(pred: Predictor, windows: np.ndarray) -> dict[str, float]:
    h, f = split_windows(windows)
    means, stds = [], []
    for i in range(0, len(h), CHUNK):
        p = pred.predict(h[i:i + CHUNK])
        means.append(p.mean)
        stds.append(p.std)
    mean, std = np.concatenate(means), np.concatenate(stds)
    ade, fde = ade_fde(mean, f)
    c1, c2 = calibration(mean, std, f)
    return {"ade": ade, "fde": fde, "in_1_sigma": c1, "in_2_sigma": c2}


def table(title: str, rows: dict[str, dict[str, float]], n: int, compare: bool = True) -> None:
    print(f"\n{title}  ({n} windows)")
    print(f"  {'':>6} {'ADE [m]':>9} {'FDE [m]':>9} {'in 1 sd':>8} {'in 2 sd':>8}")
    for name, r in rows.items():
        print(f"  {name:>6} {r['ade']:9.4f} {r['fde']:9.4f} {r['in_1_sigma']:8.3f} "
              f"{r['in_2_sigma']:8.3f}")
    if compare and "igpr" in rows:
        best = min(("cv", "ctrv"), key=lambda k: rows[k]["fde"])
        gain = 1.0 - rows["igpr"]["fde"] / rows[best]["fde"]
        word = "lower" if gain >= 0 else "HIGHER"
        print(f"  IGPR FDE vs the better yardstick ({best}): {100 * abs(gain):.1f}% {word}")


def timing(pred: Predictor, pool: np.ndarray, counts: tuple[int, ...] = (1, 10, 30),
           repeats: int = 300) -> dict[str, float]:
    """Median wall time of one batched predict call [ms]."""
    rng = np.random.default_rng(0)
    out = {}
    for n in counts:
        batch = pool[rng.choice(len(pool), size=n, replace=False)]
        for _ in range(20):  # warm caches and BLAS threads
            pred.predict(batch)
        samples = []
        for _ in range(repeats):
            t0 = time.perf_counter()
            pred.predict(batch)
            samples.append(time.perf_counter() - t0)
        out[str(n)] = float(np.median(samples) * 1e3)
    return out


def sv_history_windows(stride: int) -> np.ndarray | None:
    for d in data_dirs():
        p = d / "udmc_upstream" / "sv_history.npy"
        if p.is_file():
            arr = load_sv_history(p)
            return np.concatenate([windows_from_track(track, stride) for track in arr])
    return None


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--data", type=Path, default=default_data(), help="folder with test.npz")
    ap.add_argument("--models", type=Path, default=None,
                    help="folder with vehicle.npz/pedestrian.npz (default: the shipped ones)")
    ap.add_argument("--json", type=Path, default=None, help="write the results here")
    ap.add_argument("--sv-stride", type=int, default=5, help="window stride on sv_history")
    args = ap.parse_args(argv)
    path = args.data / "test.npz"
    if not path.is_file():
        print(f"error: {path} not found; run scripts/collect_prediction_data.py first",
              file=sys.stderr)
        return 2
    with np.load(path) as z:
        data = {k: z[k] for k in z.files}
    result: dict = {}
    extra: dict = {"calibration": {}, "by_group": {}, "stationary": {}, "counts": {}}
    for code, kind in enumerate(KINDS):
        preds = predictors(kind, args.models)
        sel = data["kind"] == code
        moving = sel & ~data["stationary"]
        rows = {name: score(p, data["windows"][moving]) for name, p in preds.items()}
        table(f"{kind}s, test windows of moving agents", rows, int(moving.sum()))
        result[kind] = {n: {"ade": r["ade"], "fde": r["fde"]} for n, r in rows.items()}
        extra["calibration"][kind] = {n: {"in_1_sigma": r["in_1_sigma"],
                                          "in_2_sigma": r["in_2_sigma"]} for n, r in rows.items()}
        extra["counts"][kind] = {"moving": int(moving.sum()),
                                 "stationary": int((sel & data["stationary"]).sum())}
        extra["by_group"][kind] = {}
        for group in sorted(set(data["group"][moving].tolist())):
            m = moving & (data["group"] == group)
            nets = ", ".join(sorted(set(data["network"][m].tolist())))
            g_rows = {name: score(p, data["windows"][m]) for name, p in preds.items()}
            table(f"  {kind}s, {group} ({nets})", g_rows, int(m.sum()))
            extra["by_group"][kind][group] = g_rows
        st = sel & data["stationary"]
        if st.any():
            s_rows = {name: score(p, data["windows"][st]) for name, p in preds.items()}
            table(f"  {kind}s, stationary windows (reported apart)", s_rows, int(st.sum()),
                  compare=False)
            extra["stationary"][kind] = s_rows
    sv = sv_history_windows(args.sv_stride)
    if sv is None:
        print("\nsv_history.npy not found (looked in udmc_upstream/ of "
              f"{[str(d) for d in data_dirs()]}): cross-simulator check skipped")
    else:
        st = is_stationary(sv)
        preds = predictors("vehicle", args.models)
        rows = {name: score(p, sv[~st]) for name, p in preds.items()}
        table(f"CARLA sv_history.npy (cross-simulator, vehicles, moving; {int(st.sum())} "
              "stationary windows left out)", rows, int((~st).sum()))
        extra["carla_sv_history"] = rows
    h_pool, _ = split_windows(data["windows"][(data["kind"] == 0) & ~data["stationary"]])
    igpr = predictors("vehicle", args.models)["igpr"]
    result["inference_ms"] = timing(igpr, h_pool)
    extra["inference_ms_pedestrian"] = timing(predictors("pedestrian", args.models)["igpr"],
                                              split_windows(data["windows"][
                                                  data["kind"] == 1])[0])
    extra["inference_ms_cv"] = timing(make_predictor("cv", "vehicle"), h_pool)
    extra["inference_ms_ctrv"] = timing(make_predictor("ctrv", "vehicle"), h_pool)
    print("\nbatched inference, median of 300 calls [ms]:")
    print(f"  {'agents':>12} " + " ".join(f"{n:>7}" for n in result["inference_ms"]))
    for label, t in (("igpr vehicle", result["inference_ms"]),
                     ("igpr ped.", extra["inference_ms_pedestrian"]),
                     ("cv", extra["inference_ms_cv"]), ("ctrv", extra["inference_ms_ctrv"])):
        print(f"  {label:>12} " + " ".join(f"{v:7.3f}" for v in t.values()))
    if args.json is not None:
        args.json.write_text(json.dumps({**result, "extra": extra}, indent=2) + "\n")
        print(f"\nwrote {args.json}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
