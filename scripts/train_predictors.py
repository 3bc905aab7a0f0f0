"""Train the IGPR models shipped in ``udmc_sumo/prediction/models/`` from the SUMO windows.

Reads ``train.npz`` written by ``scripts/collect_prediction_data.py`` (never the test split; with
``--carla-share`` also windows of the CARLA recording's training vehicles
``recorded.CARLA_TRAIN_VEHICLES``, never its check vehicles; never the NGSIM US-101 tracks, which
are the benchmark's transfer check), adds tracker-like noise to the training histories
(``prediction/augment.py``), chooses a modest training set per agent kind by window category
(turning, accelerating, braking, cruising, standing, jumps), fits one GP per output group (lon,
lat, yaw deviation from the extrapolation) with hyperparameters by marginal likelihood: restarts on
a subset, then a final optimisation on the whole set from the best of them, picks inducing points
for the fast variance and writes the model file. It then checks the NumPy inference against
scikit-learn's own prediction and prints the results.

    python scripts/train_predictors.py                       # both kinds, into the package
    # the shipped vehicle model (about 2 min on this 2-core machine):
    python scripts/train_predictors.py --kinds vehicle --val-seeds 3 --carla-val-vehicles 10 \
        --n 1500 --carla-share 0.7 --subset 300 --restarts 1 --final-iter 60 --base ctra \
        --heading yaw --fit-rows 0 --pos-steps 0 7 --yaw-steps --vel-steps 14 \
        --speed-steps 0 7 14 --kinematic-features --noise-pos 0.05 --noise-yaw 0.03 \
        --noise-speed 0.2 --gate --calibrate
    python scripts/train_predictors.py --val-seeds 3 --out /tmp/m --n 800   # design experiments

With ``--val-seeds`` those training seeds are held out and the model is scored on them against
CV, CTRV and CTRA (model selection without touching the test split). ``--gate`` then applies the
transfer gate (``prediction/transfer_gate.py``): a group's learned mean is kept only where it
lowers the error on every validation set (those seeds clean and with tracker noise, and the
``--carla-val-vehicles``) by more than two standard errors. For the shipped vehicle model it
kept none: the longitudinal correction raised the error on clean held-out SUMO tracks (it had
learned to damp every acceleration, because some training tracks were noisy), the yaw one on
clean SUMO and CARLA, and the lateral one's gain was within the noise. The shipped model's mean
is therefore CTRA's; the GP gives its standard deviation. ``--calibrate`` scales that std, per
group and step, so that 68.3 % of the validation sets' true deviations lie within 1 std
(``prediction/std_calibration.py``; uncalibrated, 90 % did).
"""

from __future__ import annotations

import argparse
import json
import logging
import sys
import time
from dataclasses import asdict, replace
from pathlib import Path

import numpy as np

_ROOT = Path(__file__).resolve().parents[1]
if str(_ROOT) not in sys.path:
    sys.path.insert(0, str(_ROOT))

from udmc_sumo.prediction import make_predictor  # noqa: E402
from udmc_sumo.prediction.augment import TrackerNoise, add_tracker_noise  # noqa: E402
from udmc_sumo.prediction.base import DEFAULT_DT, DEFAULT_HORIZON, PredictionKind  # noqa: E402
from udmc_sumo.prediction.data import ade_fde, calibration, split_windows  # noqa: E402
from udmc_sumo.prediction.features import (  # noqa: E402
    BASES,
    HEADINGS,
    FeatureConfig,
    features,
    targets,
)
from udmc_sumo.prediction.igpr import (  # noqa: E402
    GROUPS,
    MODELS_DIR,
    IGPRPredictor,
    load_model,
    read_arrays,
    save_model,
)
from udmc_sumo.prediction.recorded import CARLA_TRAIN_VEHICLES, carla_windows  # noqa: E402
from udmc_sumo.prediction.std_calibration import ONE_SIGMA, with_std_scales  # noqa: E402
from udmc_sumo.prediction.training import (  # noqa: E402
    CATEGORIES,
    GPFitConfig,
    categorise,
    choose_inducing,
    fit_group,
    projected_process_matrix,
    select_windows,
    sklearn_reference,
)
from udmc_sumo.prediction.transfer_gate import (  # noqa: E402
    GroupScore,
    group_scores,
    passing_groups,
    without_groups,
)
from udmc_sumo.resources import cache_dir  # noqa: E402

DEFAULT_N = {"vehicle": 1500, "pedestrian": 1200}
INDUCING_SIZES = (200, 250, 300, 400, 500, 600, 700, 800, 1000)


def default_data() -> Path:
    return cache_dir("prediction")


def train_kind(kind: str, data: dict[str, np.ndarray], args: argparse.Namespace) -> dict:
    code = 0 if kind == "vehicle" else 1
    sel = data["kind"] == code
    seeds = data["seed"]
    val_mask = sel & np.isin(seeds, args.val_seeds) if args.val_seeds else np.zeros_like(sel)
    pool = np.flatnonzero(sel & ~val_mask)
    windows = data["windows"][pool]
    cats = categorise(windows)
    n = args.n or DEFAULT_N[kind]
    chosen = select_windows(cats, n, seed=args.seed)
    W = windows[chosen]
    counts = {c: int((cats[chosen] == i).sum()) for i, c in enumerate(CATEGORIES)}
    report_cv_std(kind, data["windows"][pool][~data["stationary"][pool]])
    n_carla = 0
    if kind == "vehicle" and args.carla_share > 0:
        cw = carla_windows(carla_train_vehicles(args), stride=2)
        if cw is None:
            print("  CARLA recording not found: training on SUMO windows only")
        else:
            n_carla = min(len(cw), round(args.carla_share * len(W)))
            pick = np.random.default_rng(args.seed).choice(len(cw), n_carla, replace=False)
            W = np.concatenate([W, cw[np.sort(pick)]])
    print(f"\n== {kind}: {len(chosen)} SUMO training windows of {len(pool)} "
          f"({', '.join(f'{c} {v}' for c, v in counts.items())}) + {n_carla} from CARLA "
          f"vehicles {carla_train_vehicles(args).start}-{carla_train_vehicles(args).stop - 1}",
          flush=True)
    cfg = feature_config(args)
    noise = TrackerNoise(args.noise_pos, args.noise_yaw, args.noise_speed)
    W = add_tracker_noise(W, noise, np.random.default_rng(args.seed + 7))
    h, f = split_windows(W)
    F = features(h, cfg, DEFAULT_DT)
    x_mean, x_scale = F.mean(axis=0), F.std(axis=0)
    x_scale = np.where(x_scale < 1e-9, 1.0, x_scale)
    X = (F - x_mean) / x_scale
    T = targets(h, f, cfg, DEFAULT_DT)
    rng = np.random.default_rng(args.seed)
    sub = np.sort(rng.choice(len(X), size=min(args.subset, len(X)), replace=False))
    fit_cfg = GPFitConfig(linear=args.linear, n_restarts=args.restarts, seed=args.seed,
                          length_bounds=(args.min_length, 1e4))
    arrays: dict[str, np.ndarray] = {
        "kind": np.array(kind), "dt": np.array(DEFAULT_DT), "history_len": np.array(15),
        "horizon": np.array(DEFAULT_HORIZON), "x_mean": x_mean, "x_scale": x_scale, "X": X,
        "shrink": np.array(args.shrink), **cfg.to_array()}
    # Held-out windows of the same pool (not in the training set) to size the inducing sets.
    rest = np.setdiff1d(np.flatnonzero(~data["stationary"][pool]), chosen)
    check = rng.choice(rest, size=min(1000, len(rest)), replace=False)
    Xq = (features(split_windows(add_tracker_noise(windows[check], noise, rng))[0], cfg,
                   DEFAULT_DT) - x_mean) / x_scale
    fits = {}
    inducing: dict[str, dict] = {}
    for j, g in enumerate(GROUPS):
        t0 = time.perf_counter()
        first = fit_group(X[sub], T[sub, :, j], fit_cfg)
        final = fit_group(X, T[:, :, j], replace(fit_cfg, n_restarts=0,
                                                 max_iter=args.final_iter), init=first)
        choice = choose_inducing(X, final, Xq, sizes=tuple(
            m for m in INDUCING_SIZES if m <= args.max_inducing), tolerance=args.std_tolerance)
        idx = choice.indices
        fits[g] = final
        print(f"  {g:>3}: lml subset {first.lml:9.1f} (n={len(sub)}, {args.restarts} restarts), "
              f"full {final.lml:9.1f}; {final.kernel_repr}; {len(idx)} inducing points (std vs "
              f"exact: median {choice.median_rel:.3f}, 95% {choice.p95_rel:.3f}) "
              f"[{time.perf_counter() - t0:.0f} s]", flush=True)
        inducing[g] = {"m": len(idx), "median_rel": choice.median_rel,
                       "p95_rel": choice.p95_rel}
        arrays |= {f"{g}_amp2": np.array(final.amp2), f"{g}_length": final.length,
                   f"{g}_lin_amp2": np.array(final.lin_amp2),
                   f"{g}_lin_sigma0": np.array(final.lin_sigma0),
                   f"{g}_noise": np.array(final.noise), f"{g}_jitter": np.array(final.jitter),
                   f"{g}_alpha": final.alpha, f"{g}_y_mean": final.y_mean,
                   f"{g}_y_std": final.y_std, f"{g}_inducing": idx,
                   **stored_variance(g, X, final, idx, args.shrink_m)}
    info = {"kind": kind, "n_train": len(X), "categories": counts, "features": cfg.n_features,
            "feature_config": {k: (v.tolist() if v.ndim else str(v))
                               for k, v in cfg.to_array().items()},
            "training_networks": sorted(set(data["network"][pool].tolist())),
            "training_seeds": sorted({int(s) for s in seeds[pool]}),
            "kernels": {g: fits[g].kernel_repr for g in GROUPS},
            "lml": {g: fits[g].lml for g in GROUPS}, "inducing": inducing,
            "carla_windows": n_carla, "carla_vehicles": [carla_train_vehicles(args).start,
                                                         carla_train_vehicles(args).stop - 1],
            "tracker_noise": asdict(noise), "shrink": args.shrink,
            "mean_groups": list(args.mean_groups),
            "shrink_m": args.shrink_m,
            "source": "SUMO 1.28 windows from scripts/collect_prediction_data.py (varied "
                      "vehicle types, sublane model on odd seeds)"}
    arrays["info"] = np.array(json.dumps(info))
    path = save_model(args.out / f"{kind}.npz", arrays)
    print(f"  wrote {path} ({path.stat().st_size / 1e3:.0f} kB)")
    check_against_sklearn(path, X, fits, data, sel & ~val_mask, args.seed)
    scores = (gate_scores(path, validation_sets(kind, data, val_mask, noise, args))
              if args.gate else None)
    keep = [g for g in args.mean_groups if scores is None or g in passing_groups(scores)]
    if keep != list(GROUPS):
        path = keep_means(path, arrays, info, keep, scores)
    if args.calibrate:
        path = calibrate(path, validation_sets(kind, data, val_mask, noise, args))
    if kind == "vehicle" and args.carla_val_vehicles:
        cv_w = carla_windows(carla_val_vehicles(args), stride=5)
        if cv_w is not None:
            evaluate(kind, path, cv_w, f"validation: CARLA vehicles {carla_val_vehicles(args)}")
    if args.val_seeds:
        evaluate(kind, path, data["windows"][val_mask & ~data["stationary"]],
                 "validation (moving)")
        evaluate(kind, path, add_tracker_noise(data["windows"][val_mask & ~data["stationary"]],
                                               noise, np.random.default_rng(args.seed + 11)),
                 "validation with tracker noise (moving)")
    return info


def validation_sets(kind: str, data: dict[str, np.ndarray], val_mask: np.ndarray,
                    noise: TrackerNoise, args: argparse.Namespace, limit: int = 15000
                    ) -> dict[str, np.ndarray]:
    """The held-out windows the transfer gate scores on: the validation seeds' moving windows,
    clean and with tracker noise, and (vehicles) the CARLA validation vehicles."""
    idx = np.flatnonzero(val_mask & ~data["stationary"])
    if len(idx) > limit:
        idx = np.sort(np.random.default_rng(args.seed).choice(idx, limit, replace=False))
    w = data["windows"][idx]
    sets = {"SUMO validation seeds": w,
            "the same with tracker noise": add_tracker_noise(w, noise, np.random.default_rng(
                args.seed + 13))}
    if kind == "vehicle" and args.carla_val_vehicles:
        cw = carla_windows(carla_val_vehicles(args), stride=5)
        if cw is not None:
            sets[f"CARLA vehicles {carla_val_vehicles(args).start}-"
                 f"{carla_val_vehicles(args).stop - 1}"] = cw
    return sets


def gate_scores(path: Path, sets: dict[str, np.ndarray]) -> list[GroupScore]:
    """The transfer gate's scores (``prediction/transfer_gate.py``), printed."""
    scores = group_scores(load_model(path), sets)
    print("  transfer gate (error of the base, then with the group's learned correction):")
    for s in scores:
        print(f"    {s.group:>3} on {s.set_name}: {s.base:.4f} -> {s.learned:.4f} (se "
              f"{s.se:.4f}) {'helps' if s.helps else 'no clear gain'}")
    return scores


def keep_means(path: Path, arrays: dict[str, np.ndarray], info: dict, keep: list[str],
               scores: list[GroupScore] | None) -> Path:
    """Rewrite the model with a learned mean only for the groups in ``keep`` (``--mean-groups``
    and, with ``--gate``, those that passed it): the others' mean is the base extrapolation,
    their variance still the GP's, which needs no alpha."""
    dropped = [g for g in GROUPS if g not in keep]
    print(f"  learned means kept: {', '.join(keep) or 'none'}; base mean for: "
          f"{', '.join(dropped)}")
    info = info | {"mean_groups": keep}
    if scores is not None:
        info["transfer_gate"] = [{"group": s.group, "set": s.set_name, "base": s.base,
                                  "learned": s.learned, "se": s.se} for s in scores]
    out = without_groups(arrays, dropped) | {"info": np.array(json.dumps(info))}
    return save_model(path, out)


def calibrate(path: Path, sets: dict[str, np.ndarray]) -> Path:
    """Rewrite the model with its std calibrated on the validation sets
    (``prediction/std_calibration.py``), the factors printed."""
    model = load_model(path)
    arrays = with_std_scales(read_arrays(path), model, sets)
    print("  std calibration on " + ", ".join(f"{k} ({len(v)})" for k, v in sets.items())
          + ": factors at steps 1 / 5 / 10")
    for g in GROUPS:
        f = arrays[f"{g}_std_scale"]
        print(f"    {g:>3}: {f[0]:.3f} / {f[4]:.3f} / {f[9]:.3f}")
    info = json.loads(str(arrays["info"])) | {
        "std_calibration": {"sets": {k: len(v) for k, v in sets.items()},
                            "coverage": ONE_SIGMA}}
    return save_model(path, arrays | {"info": np.array(json.dumps(info))})


def calibrate_existing(kind: str, data: dict[str, np.ndarray], args: argparse.Namespace
                       ) -> Path:
    """``--calibrate-only``: calibrate ``--out``'s model of ``kind`` as it is. Its validation
    seeds must have been held out of its training (else the std would be fitted in-sample)."""
    path = args.out / f"{kind}.npz"
    trained_on = set(json.loads(str(read_arrays(path)["info"])).get("training_seeds", []))
    if trained_on & set(args.val_seeds):
        raise SystemExit(f"error: {path} was trained on seeds {sorted(trained_on)}: the "
                         f"validation seeds {args.val_seeds} are not held out")
    print(f"\n== {kind}: calibrating {path}")
    code = 0 if kind == "vehicle" else 1
    val_mask = (data["kind"] == code) & np.isin(data["seed"], args.val_seeds)
    noise = TrackerNoise(args.noise_pos, args.noise_yaw, args.noise_speed)
    return calibrate(path, validation_sets(kind, data, val_mask, noise, args))


def carla_train_vehicles(args: argparse.Namespace) -> range:
    """The CARLA training vehicles less the last ``--carla-val-vehicles`` of them."""
    return range(CARLA_TRAIN_VEHICLES.start, CARLA_TRAIN_VEHICLES.stop - args.carla_val_vehicles)


def carla_val_vehicles(args: argparse.Namespace) -> range:
    return range(CARLA_TRAIN_VEHICLES.stop - args.carla_val_vehicles, CARLA_TRAIN_VEHICLES.stop)


def feature_config(args: argparse.Namespace) -> FeatureConfig:
    return FeatureConfig(centre=args.centre, base=args.base, heading=args.heading,
                         fit_rows=args.fit_rows, pos_steps=tuple(args.pos_steps),
                         yaw_steps=tuple(args.yaw_steps), vel_steps=tuple(args.vel_steps),
                         speed_steps=tuple(args.speed_steps),
                         kinematic=args.kinematic_features)


def stored_variance(g: str, X: np.ndarray, fit, idx: np.ndarray, shrink_m: int
                    ) -> dict[str, np.ndarray]:
    """The projected-process matrices of group ``g`` that inference reads from the file."""
    params = {"amp2": fit.amp2, "lin_amp2": fit.lin_amp2, "lin_sigma0": fit.lin_sigma0,
              "noise": fit.noise, "jitter": fit.jitter}
    Xl = X / fit.length
    # float32 halves the file; the variance k(x,x) - k' P k loses nothing that matters next to
    # the fitted noise it is added to.
    return {f"{g}_P": projected_process_matrix(X, params, Xl, idx).astype(np.float32),
            f"{g}_shrink_P": projected_process_matrix(
                X, params, Xl, idx[:min(shrink_m, len(idx))]).astype(np.float32)}


def report_cv_std(kind: str, windows: np.ndarray) -> None:
    """How CV's heuristic std (kinematic.DEFAULT_STD) fits the training pool at each step."""
    h, f = split_windows(windows[::5])
    p = make_predictor("cv", kind).predict(h)
    err = np.abs(p.mean[..., :2] - f[..., :2])
    q68 = np.percentile(err, 68.3, axis=(0, 2))
    inside = np.mean(err <= p.std[..., :2], axis=(0, 2))
    print(f"\n{kind} CV heuristic std on {len(h)} training windows (moving), steps 1/5/10: "
          f"68.3% error quantile {q68[0]:.4f}/{q68[4]:.4f}/{q68[9]:.4f} m, std "
          f"{p.std[0, 0, 0]:.4f}/{p.std[0, 4, 0]:.4f}/{p.std[0, 9, 0]:.4f} m, inside 1 sigma "
          f"{inside[0]:.3f}/{inside[4]:.3f}/{inside[9]:.3f}")


def check_against_sklearn(path: Path, X: np.ndarray, fits: dict, data: dict, mask: np.ndarray,
                          seed: int) -> None:
    """NumPy inference == sklearn's mean; DTC std vs sklearn's exact std."""
    model = load_model(path)
    rng = np.random.default_rng(seed + 1)
    idx = rng.choice(np.flatnonzero(mask), size=min(500, int(mask.sum())), replace=False)
    h, _ = split_windows(data["windows"][idx])
    Z = model.inputs(h)
    mean, std = model.predict_local(Z, shrink=False)
    for j, g in enumerate(GROUPS):
        ref_mean, ref_std = sklearn_reference(X, fits[g], Z)
        dm = np.abs(mean[..., j] - ref_mean).max()
        rel = np.abs(std[..., j] / ref_std - 1.0)
        print(f"  check {g:>3}: |mean - sklearn| max {dm:.1e}; DTC std / exact std - 1: "
              f"median {np.median(rel):.3f}, 95% {np.percentile(rel, 95):.3f}, max "
              f"{rel.max():.3f}")
        if dm > 1e-6 * max(1.0, float(np.abs(ref_mean).max())):
            raise RuntimeError(f"NumPy inference differs from sklearn for {g}: {dm}")


def evaluate(kind: str, path: Path, windows: np.ndarray, label: str, limit: int = 30000
             ) -> None:
    idx = np.arange(len(windows))
    if len(idx) > limit:
        idx = np.random.default_rng(0).choice(idx, size=limit, replace=False)
    h, f = split_windows(windows[idx])
    print(f"  {label}: {len(idx)} windows")
    for name, pred in (("igpr", IGPRPredictor.from_file(path)),
                       *((k, make_predictor(k, kind)) for k in ("cv", "ctrv", "ctra"))):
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
    ap.add_argument("--n", type=int, default=0, help="training windows per model "
                    f"(default {DEFAULT_N})")
    ap.add_argument("--subset", type=int, default=600, help="windows for the restarts")
    ap.add_argument("--restarts", type=int, default=5, help="optimiser restarts on the subset")
    ap.add_argument("--final-iter", type=int, default=150, help="L-BFGS-B iterations, full set")
    ap.add_argument("--max-inducing", type=int, default=300,
                    help="most inducing points per group for the std (time and the stored "
                    "m x m matrix grow as m^2)")
    ap.add_argument("--std-tolerance", type=float, default=0.05,
                    help="inducing sets grow until 95%% of check stds are this close to exact")
    ap.add_argument("--centre", default="last", choices=["first", "last"])
    ap.add_argument("--base", default="path", choices=list(BASES))
    ap.add_argument("--heading", default="path", choices=list(HEADINGS))
    ap.add_argument("--fit-rows", type=int, default=15, help="rows of the quadratic fit")
    ap.add_argument("--pos-steps", type=int, nargs="*", default=[0, 4, 8, 11, 13])
    ap.add_argument("--yaw-steps", type=int, nargs="*", default=[14])
    ap.add_argument("--vel-steps", type=int, nargs="*", default=[])
    ap.add_argument("--speed-steps", type=int, nargs="*", default=[0, 7, 11, 14])
    ap.add_argument("--mean-groups", nargs="*", default=list(GROUPS), choices=list(GROUPS),
                    help="output groups whose mean the GP corrects; the others keep the base "
                    "extrapolation as their mean and the GP only for their std")
    ap.add_argument("--gate", action="store_true",
                    help="transfer gate: keep a group's learned mean only where it lowers the "
                    "error on every validation set (needs --val-seeds; vehicles also score on "
                    "--carla-val-vehicles)")
    ap.add_argument("--calibrate", action="store_true",
                    help="scale the std so that 68.3%% of the validation sets' true deviations "
                         "lie within it (prediction/std_calibration.py)")
    ap.add_argument("--calibrate-only", action="store_true",
                    help="calibrate the model files already in --out (no refit); the "
                         "validation settings must be those they were trained with")
    ap.add_argument("--kinematic-features", action="store_true",
                    help="CTRA's acceleration and turn rate and their standard errors as inputs")
    ap.add_argument("--noise-pos", type=float, default=TrackerNoise.position,
                    help="largest std of the position noise added to training histories [m]")
    ap.add_argument("--noise-yaw", type=float, default=TrackerNoise.yaw, help="... yaw [rad]")
    ap.add_argument("--noise-speed", type=float, default=TrackerNoise.speed,
                    help="... speed [m/s]")
    ap.add_argument("--carla-share", type=float, default=0.0,
                    help="CARLA recording windows (training vehicles only) added, as a share "
                    "of the SUMO training windows (vehicles)")
    ap.add_argument("--carla-val-vehicles", type=int, default=0,
                    help="hold the last K CARLA training vehicles out and score on them (model "
                    "selection on the CARLA side; the check vehicles 50-99 stay untouched)")
    ap.add_argument("--shrink", type=float, default=1.0,
                    help="exponent of the fallback weight (1 - var_f / a^2); 0: off")
    ap.add_argument("--shrink-m", type=int, default=150,
                    help="inducing points of the fallback weight's variance")
    ap.add_argument("--linear", action="store_true", help="add a linear kernel part")
    ap.add_argument("--min-length", type=float, default=GPFitConfig.length_bounds[0],
                    help="lower bound of the ARD length scales (standardised units)")
    ap.add_argument("--val-seeds", type=int, nargs="*", default=[],
                    help="hold these training seeds out and score on them")
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args(argv)
    if args.gate and not args.val_seeds:
        ap.error("--gate needs --val-seeds (the gate scores on held-out seeds)")
    args.calibrate |= args.calibrate_only
    if args.calibrate and not args.val_seeds:
        ap.error("--calibrate needs --val-seeds (it calibrates on held-out seeds)")
    logging.basicConfig(level=logging.WARNING, format="%(levelname)s %(name)s: %(message)s")
    path = args.data / "train.npz"
    if not path.is_file():
        print(f"error: {path} not found; run scripts/collect_prediction_data.py first",
              file=sys.stderr)
        return 2
    with np.load(path) as z:
        data = {k: z[k] for k in z.files}
    t0 = time.perf_counter()
    for kind in args.kinds:
        if args.calibrate_only:
            calibrate_existing(kind, data, args)
        else:
            train_kind(kind, data, args)
    print(f"\ndone in {time.perf_counter() - t0:.0f} s")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
