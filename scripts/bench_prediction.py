"""Benchmark the motion predictors on held-out windows: ADE/FDE, calibration, inference time.

Scores IGPR (the shipped models), the LSTM (the paper's ablation; skipped, with the reason
printed, when PyTorch is not installed), CV, CTRV and CTRA on three sets of vehicles, each its own
row (the targets compare IGPR with the better of CV and CTRV, as the issue states them):

* real: people's driving, the NGSIM US-101 tracks in ``real/`` of the data directory
  (``udmc_sumo.prediction.recorded``; resampled to 0.05 s, stride 5, moving windows). These are
  the transfer check: no model is trained or tuned on them, this script is their only reader;
* CARLA: the UDMC authors' recording ``sv_history.npy``, its held-out vehicles
  (``recorded.CARLA_CHECK_VEHICLES``; training may use only the others);
* SUMO: the test windows of moving agents written by ``scripts/collect_prediction_data.py``
  (maps and seeds never used in training), vehicles and pedestrians, by test group and with the
  stationary windows apart. This row needs that earlier collection step; the real and CARLA
  rows do not, and are printed without it.

Then the batched inference time (mean only, as the controller calls it) for 1, 10, 30 agents, with
BLAS (and torch) held to one thread, as on a machine whose other cores run the simulator.

    python scripts/bench_prediction.py [--json results.json]

ADE: mean distance over the 10 predicted positions; FDE: at the last (0.5 s); both in metres,
averaged over windows. Calibration: share of true x and y coordinates within 1 and 2 predicted
standard deviations (a calibrated Gaussian gives 0.683 and 0.954; the kinematic std are heuristics).
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np

_ROOT = Path(__file__).resolve().parents[1]
if str(_ROOT) not in sys.path:
    sys.path.insert(0, str(_ROOT))

from udmc_sumo.prediction import make_predictor  # noqa: E402
from udmc_sumo.prediction.base import Predictor  # noqa: E402
from udmc_sumo.prediction.data import ade_fde, calibration, split_windows  # noqa: E402
from udmc_sumo.prediction.igpr import IGPRPredictor  # noqa: E402
from udmc_sumo.prediction.lstm import TORCH_HINT, LSTMPredictor, torch_available  # noqa: E402
from udmc_sumo.prediction.recorded import (  # noqa: E402
    CARLA_CHECK_VEHICLES,
    carla_windows,
    read_tracks,
    real_files,
    recorded_windows,
)
from udmc_sumo.resources import cache_dir, data_dirs  # noqa: E402

HAS_TORCH = torch_available()
KINDS = ("vehicle", "pedestrian")
CHUNK = 4096  # windows per predict call (bounds the kernel matrix in memory)


def default_data() -> Path:
    return cache_dir("prediction")


def predictors(kind: str, models: Path | None) -> dict[str, Predictor]:
    """IGPR, LSTM (if torch is there), CV, CTRV, CTRA; the learned ones from ``models`` if
    given."""
    out: dict[str, Predictor] = {"igpr": IGPRPredictor.from_file(models / f"{kind}.npz")
                                 if models is not None else make_predictor("igpr", kind)}
    if HAS_TORCH:
        out["lstm"] = (LSTMPredictor.from_folder(models, kind) if models is not None
                       else make_predictor("lstm", kind))
    return out | {k: make_predictor(k, kind) for k in ("cv", "ctrv", "ctra")}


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


def table(title: str, rows: dict[str, dict[str, float]], n: int, compare: bool = True,
          target: float | None = None) -> None:
    """Print one set's rows; with ``target``, whether IGPR's FDE is at most ``target`` times
    the better yardstick's."""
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
        if target is not None:
            ok = rows["igpr"]["fde"] <= target * rows[best]["fde"]
            print(f"  target IGPR FDE <= {target:g} x {best}: {'met' if ok else 'NOT MET'}")


def timing(pred: Predictor, pool: np.ndarray, counts: tuple[int, ...] = (1, 10, 30),
           repeats: int = 300) -> dict[str, float]:
    """Median wall time of one batched mean-only predict call [ms]."""
    rng = np.random.default_rng(0)
    out = {}
    for n in counts:
        batch = pool[rng.choice(len(pool), size=n, replace=len(pool) < n)]
        for _ in range(20):  # warm caches and BLAS threads
            pred.predict(batch, with_std=False)
        samples = []
        for _ in range(repeats):
            t0 = time.perf_counter()
            pred.predict(batch, with_std=False)
            samples.append(time.perf_counter() - t0)
        out[str(n)] = float(np.median(samples) * 1e3)
    return out


def real_rows(models: Path | None, extra: dict) -> np.ndarray | None:
    files = real_files()
    if not files:
        print(f"\nreal/ (NGSIM US-101) not found in {[str(d) for d in data_dirs()]}: real-data "
              "check skipped")
        return None
    w = recorded_windows(files)
    n_vehicles = sum(len(read_tracks(f)) for f in files)
    rows = {name: score(p, w) for name, p in predictors("vehicle", models).items()}
    table(f"real: NGSIM US-101 ({', '.join(f.name for f in files)}; {n_vehicles} vehicles, "
          "moving windows, never trained on)", rows, len(w), target=0.9)
    extra["real_us101"] = rows | {"vehicles": n_vehicles, "windows": len(w)}
    return w


def carla_rows(models: Path | None, stride: int, extra: dict) -> np.ndarray | None:
    w = carla_windows(CARLA_CHECK_VEHICLES, stride)
    if w is None:
        print("\nsv_history.npy not found (looked in udmc_upstream/ of "
              f"{[str(d) for d in data_dirs()]}): cross-simulator check skipped")
        return None
    rows = {name: score(p, w) for name, p in predictors("vehicle", models).items()}
    table(f"CARLA sv_history.npy, held-out vehicles {CARLA_CHECK_VEHICLES.start}-"
          f"{CARLA_CHECK_VEHICLES.stop - 1} (cross-simulator, moving)", rows, len(w), target=0.9)
    extra["carla_sv_history"] = rows | {"windows": len(w)}
    return w


def sumo_rows(data: dict[str, np.ndarray], models: Path | None, result: dict,
              extra: dict) -> None:
    for code, kind in enumerate(KINDS):
        preds = predictors(kind, models)
        sel = data["kind"] == code
        moving = sel & ~data["stationary"]
        rows = {name: score(p, data["windows"][moving]) for name, p in preds.items()}
        table(f"SUMO: {kind}s, test windows of moving agents", rows, int(moving.sum()))
        result[kind] = {n: {"ade": r["ade"], "fde": r["fde"]} for n, r in rows.items()}
        if kind == "vehicle":
            gain = 1.0 - rows["igpr"]["fde"] / rows["ctrv"]["fde"]
            print(f"  target IGPR FDE at least 25% under CTRV: {100 * gain:.1f}% under, "
                  f"{'met' if gain >= 0.25 else 'NOT MET'}")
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


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--data", type=Path, default=default_data(), help="folder with test.npz")
    ap.add_argument("--models", type=Path, default=None,
                    help="folder with vehicle.npz/pedestrian.npz and, with torch, "
                    "lstm_<kind>.pt/.json (default: the shipped ones)")
    ap.add_argument("--json", type=Path, default=None, help="write the results here")
    ap.add_argument("--sv-stride", type=int, default=5, help="window stride on sv_history")
    args = ap.parse_args(argv)
    if not HAS_TORCH:
        print(f"LSTM column skipped: {TORCH_HINT}")
    result: dict = {}
    extra: dict = {"calibration": {}, "by_group": {}, "stationary": {}, "counts": {}}
    pools = [w for w in (real_rows(args.models, extra),
                         carla_rows(args.models, args.sv_stride, extra)) if w is not None]
    path = args.data / "test.npz"
    if path.is_file():
        with np.load(path) as z:
            data = {k: z[k] for k in z.files}
        sumo_rows(data, args.models, result, extra)
        pools.insert(0, data["windows"][(data["kind"] == 0) & ~data["stationary"]])
        ped_pool = split_windows(data["windows"][data["kind"] == 1])[0]
    else:
        print(f"\nSUMO row skipped: {path} not found (the cached test windows; run "
              "scripts/collect_prediction_data.py to make them)")
        ped_pool = None
    if not pools:
        print("no data for the timing either", file=sys.stderr)
        return 2
    h_pool = split_windows(pools[0])[0]
    from threadpoolctl import threadpool_limits

    with threadpool_limits(limits=1):
        vehicles = predictors("vehicle", args.models)
        result["inference_ms"] = timing(vehicles["igpr"], h_pool)
        times = {"igpr vehicle": result["inference_ms"]}
        if ped_pool is not None:
            times["igpr ped."] = extra["inference_ms_pedestrian"] = timing(
                predictors("pedestrian", args.models)["igpr"], ped_pool)
        if "lstm" in vehicles:
            times["lstm vehicle"] = extra["inference_ms_lstm"] = timing(vehicles["lstm"], h_pool)
        times["cv"] = extra["inference_ms_cv"] = timing(vehicles["cv"], h_pool)
        times["ctrv"] = extra["inference_ms_ctrv"] = timing(vehicles["ctrv"], h_pool)
        times["ctra"] = extra["inference_ms_ctra"] = timing(vehicles["ctra"], h_pool)
    print("\nbatched inference (mean only, one BLAS thread), median of 300 calls [ms]:")
    print(f"  {'agents':>12} " + " ".join(f"{n:>7}" for n in result["inference_ms"]))
    for label, t in times.items():
        print(f"  {label:>12} " + " ".join(f"{v:7.3f}" for v in t.values()))
    print(f"  target 30 vehicles <= 1.5 ms: "
          f"{'met' if result['inference_ms']['30'] <= 1.5 else 'NOT MET'}")
    if args.json is not None:
        args.json.write_text(json.dumps({**result, "extra": extra}, indent=2) + "\n")
        print(f"\nwrote {args.json}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
