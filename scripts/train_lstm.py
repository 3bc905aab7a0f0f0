"""Train the LSTM predictors shipped in ``udmc_sumo/prediction/models/`` (the paper's ablation).

Reads ``train.npz`` written by ``scripts/collect_prediction_data.py``, as
``scripts/train_predictors.py`` does for the IGPR: the same training split (never the test
split, never the NGSIM US-101 tracks; CARLA vehicles 0-49 only), the same window categories and
tracker noise, seeds ``--val-seeds`` held out to pick the epoch and to score against CV and CTRV.
Needs PyTorch (``pip install torch==2.13.0``, the CPU wheel).

    # the shipped models (the vehicle one in about 4 min on a loaded 2-core machine, one
    # thread; the pedestrian one is from before --base, on constant velocity):
    python scripts/train_lstm.py --kinds vehicle --val-seeds 3 --carla-share 0.4 \
        --noise-pos 0.02 --noise-yaw 0.01 --noise-speed 0.1 --base ctra
    python scripts/train_lstm.py --kinds pedestrian --val-seeds 3 \
        --noise-pos 0.02 --noise-yaw 0.01 --noise-speed 0.1
    python scripts/train_lstm.py --val-seeds 3 --out /tmp/m --epochs 5   # a quick experiment
"""

from __future__ import annotations

import argparse
import logging
import sys
import time
from pathlib import Path

import numpy as np

_ROOT = Path(__file__).resolve().parents[1]
if str(_ROOT) not in sys.path:
    sys.path.insert(0, str(_ROOT))

from udmc_sumo.prediction import make_predictor  # noqa: E402
from udmc_sumo.prediction.augment import TrackerNoise, add_tracker_noise  # noqa: E402
from udmc_sumo.prediction.base import PredictionKind  # noqa: E402
from udmc_sumo.prediction.data import ade_fde, calibration, split_windows  # noqa: E402
from udmc_sumo.prediction.features import BASES  # noqa: E402
from udmc_sumo.prediction.igpr import MODELS_DIR  # noqa: E402
from udmc_sumo.prediction.lstm import (  # noqa: E402
    TORCH_HINT,
    LSTMPredictor,
    LSTMSizes,
    save_lstm,
    torch_available,
)
from udmc_sumo.resources import cache_dir  # noqa: E402

DEFAULT_N = {"vehicle": 60000, "pedestrian": 40000}
VAL_LIMIT = 20000


def default_data() -> Path:
    return cache_dir("prediction")


def evaluate(kind: str, lstm: LSTMPredictor, windows: np.ndarray, label: str) -> None:
    h, f = split_windows(windows)
    print(f"  {label}: {len(h)} windows")
    for name, pred in (("lstm", lstm), *((k, make_predictor(k, kind))
                                         for k in ("cv", "ctrv", "ctra"))):
        p = pred.predict(h)
        ade, fde = ade_fde(p.mean, f)
        c1, c2 = calibration(p.mean, p.std, f)
        print(f"    {name:>5}: ADE {ade:.4f} m  FDE {fde:.4f} m  in 1 sigma {c1:.3f}  "
              f"in 2 sigma {c2:.3f}")


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--data", type=Path, default=default_data(), help="folder with train.npz")
    ap.add_argument("--out", type=Path, default=MODELS_DIR, help="where the models go")
    ap.add_argument("--kinds", nargs="*", default=["vehicle", "pedestrian"],
                    choices=[k.value for k in PredictionKind])
    ap.add_argument("--n", type=int, default=0, help=f"SUMO training windows (default "
                    f"{DEFAULT_N})")
    ap.add_argument("--hidden", type=int, default=LSTMSizes.hidden)
    ap.add_argument("--layers", type=int, default=LSTMSizes.layers)
    ap.add_argument("--epochs", type=int, default=40)
    ap.add_argument("--batch", type=int, default=256)
    ap.add_argument("--lr", type=float, default=2e-3)
    ap.add_argument("--noise-pos", type=float, default=TrackerNoise.position)
    ap.add_argument("--noise-yaw", type=float, default=TrackerNoise.yaw)
    ap.add_argument("--noise-speed", type=float, default=TrackerNoise.speed)
    ap.add_argument("--carla-share", type=float, default=0.0,
                    help="CARLA training-vehicle windows added, as a share of the SUMO ones")
    ap.add_argument("--val-seeds", type=int, nargs="+", default=[3],
                    help="training seeds held out to pick the epoch and to score on")
    ap.add_argument("--base", default="cv", choices=list(BASES),
                    help="extrapolation the network corrects (as the IGPR's --base)")
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args(argv)
    logging.basicConfig(level=logging.INFO, format="%(levelname)s %(name)s: %(message)s")
    if not torch_available():
        print(f"error: {TORCH_HINT}", file=sys.stderr)
        return 2
    import torch

    from udmc_sumo.prediction.lstm_training import LSTMTrainConfig, choose_windows, fit_lstm

    torch.set_num_threads(1)  # the machine's cores are shared: one worker at most
    path = args.data / "train.npz"
    if not path.is_file():
        print(f"error: {path} not found; run scripts/collect_prediction_data.py first",
              file=sys.stderr)
        return 2
    with np.load(path) as z:
        data = {k: z[k] for k in z.files}
    t0 = time.perf_counter()
    for kind in args.kinds:
        cfg = LSTMTrainConfig(sizes=LSTMSizes(hidden=args.hidden, layers=args.layers),
                              n_windows=args.n or DEFAULT_N[kind],
                              carla_share=args.carla_share if kind == "vehicle" else 0.0,
                              noise=TrackerNoise(args.noise_pos, args.noise_yaw,
                                                 args.noise_speed),
                              epochs=args.epochs, batch=args.batch, lr=args.lr, seed=args.seed,
                              base=args.base)
        train, val, info = choose_windows(data, kind, tuple(args.val_seeds), cfg)
        if len(val) > VAL_LIMIT:
            val = val[np.random.default_rng(args.seed).choice(len(val), VAL_LIMIT,
                                                              replace=False)]
        print(f"\n== {kind}: {info['sumo_windows']} SUMO + {info['carla_windows']} CARLA "
              f"training windows, {len(val)} validation windows (seeds {args.val_seeds})",
              flush=True)
        model, history = fit_lstm(train, val, kind, cfg, info)
        pt, js = save_lstm(args.out, model.net, model.meta)
        print(f"  best epoch {model.meta['info']['best_epoch']}: val FDE "
              f"{history[model.meta['info']['best_epoch']]['val_fde']:.4f} m; wrote {pt} "
              f"({pt.stat().st_size / 1e3:.0f} kB) and {js.name}")
        lstm = LSTMPredictor.from_folder(args.out, kind)
        evaluate(kind, lstm, val, "validation (moving)")
        evaluate(kind, lstm, add_tracker_noise(val, cfg.noise,
                                               np.random.default_rng(args.seed + 11)),
                 "validation with tracker noise (moving)")
    print(f"\ndone in {time.perf_counter() - t0:.0f} s")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
