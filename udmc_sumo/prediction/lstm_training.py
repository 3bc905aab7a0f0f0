"""Fitting the LSTM predictor (training only; needs PyTorch; inference never imports this).

The windows come the IGPR's way (``training.categorise`` / ``select_windows``: the same category
quotas on the history, future jumps left out; the CARLA recording's training vehicles added for
vehicles), only many more of them: a network needs tens of thousands where the GP takes one
thousand. Every epoch draws fresh tracker noise (``augment.py``) on the training histories, so
the network never sees the same noisy history twice.

Loss, in targets scaled per step and group by their root mean square: the squared error of the
mean (what ADE/FDE score) plus the Gaussian negative log likelihood of the log std given the
mean held fixed, so that learning the spread does not pull the mean towards the easy windows.
The epoch kept is the one with the lowest validation FDE (windows of held-out seeds, clean and
with tracker noise, averaged).
"""

from __future__ import annotations

import logging
import time
from dataclasses import asdict, dataclass, field, replace
from typing import Any

import numpy as np

from udmc_sumo.prediction.augment import TrackerNoise, add_tracker_noise
from udmc_sumo.prediction.base import DEFAULT_DT, PredictionKind
from udmc_sumo.prediction.data import ade_fde, split_windows
from udmc_sumo.prediction.features import BASES, targets
from udmc_sumo.prediction.lstm import (
    LSTM_FRAME,
    LSTMModel,
    LSTMPredictor,
    LSTMSizes,
    import_torch,
    metadata,
    network_class,
    sequence_inputs,
)
from udmc_sumo.prediction.recorded import CARLA_TRAIN_VEHICLES, carla_windows
from udmc_sumo.prediction.training import CATEGORIES, categorise, select_windows

log = logging.getLogger(__name__)

LOG_STD_BOUNDS = (-7.0, 4.0)
"""Clamp of the predicted log std [scaled units] while training (keeps the NLL finite)."""


@dataclass(frozen=True)
class LSTMTrainConfig:
    """Data and optimiser settings of one LSTM fit."""

    sizes: LSTMSizes = field(default_factory=LSTMSizes)
    n_windows: int = 60000
    """SUMO training windows (by the category quotas of ``training.DEFAULT_QUOTAS``)."""
    carla_share: float = 0.0
    """CARLA training-vehicle windows added, as a share of ``n_windows`` (vehicles only)."""
    noise: TrackerNoise = field(default_factory=TrackerNoise)
    epochs: int = 40
    batch: int = 256
    lr: float = 2e-3
    weight_decay: float = 1e-5
    seed: int = 0
    base: str = LSTM_FRAME.base
    """Extrapolation the network corrects (``features.BASES``), as the IGPR's ``base``."""

    def __post_init__(self) -> None:
        for name in ("n_windows", "epochs", "batch"):
            if getattr(self, name) < 1:
                raise ValueError(f"LSTMTrainConfig.{name} must be >= 1, got "
                                 f"{getattr(self, name)}")
        if self.base not in BASES:
            raise ValueError(f"LSTMTrainConfig.base must be one of {BASES}, got {self.base!r}")
        if self.lr <= 0 or self.weight_decay < 0 or self.carla_share < 0:
            raise ValueError(f"LSTMTrainConfig: bad lr, weight_decay or carla_share: {self}")


def choose_windows(data: dict[str, np.ndarray], kind: PredictionKind | str,
                   val_seeds: tuple[int, ...], cfg: LSTMTrainConfig
                   ) -> tuple[np.ndarray, np.ndarray, dict[str, Any]]:
    """(training windows, validation windows, what was chosen) from a ``train.npz``'s arrays.

    Validation: the moving windows of ``val_seeds`` (none of them trains)."""
    k = PredictionKind.parse(kind)
    sel = data["kind"] == (0 if k is PredictionKind.VEHICLE else 1)
    val = sel & np.isin(data["seed"], val_seeds)
    pool = np.flatnonzero(sel & ~val)
    cats = categorise(data["windows"][pool])
    chosen = select_windows(cats, cfg.n_windows, seed=cfg.seed)
    W = data["windows"][pool[chosen]]
    n_carla = 0
    if k is PredictionKind.VEHICLE and cfg.carla_share > 0:
        cw = carla_windows(CARLA_TRAIN_VEHICLES, stride=1)
        if cw is None:
            log.warning("CARLA recording not found: training on SUMO windows only")
        else:
            n_carla = min(len(cw), round(cfg.carla_share * len(W)))
            pick = np.random.default_rng(cfg.seed).choice(len(cw), n_carla, replace=False)
            W = np.concatenate([W, cw[np.sort(pick)]])
    V = data["windows"][val & ~data["stationary"]]
    info = {"kind": k.value, "sumo_windows": len(chosen), "carla_windows": n_carla,
            "carla_vehicles": [CARLA_TRAIN_VEHICLES.start, CARLA_TRAIN_VEHICLES.stop - 1],
            "categories": {c: int((cats[chosen] == i).sum()) for i, c in enumerate(CATEGORIES)},
            "training_networks": sorted(set(data["network"][pool].tolist())),
            "training_seeds": sorted({int(s) for s in data["seed"][pool]}),
            "validation_seeds": list(val_seeds), "validation_windows": len(V)}
    return W, V, info


def fit_lstm(train: np.ndarray, val: np.ndarray, kind: PredictionKind | str,
             cfg: LSTMTrainConfig, info: dict[str, Any] | None = None
             ) -> tuple[LSTMModel, list[dict[str, float]]]:
    """Train on ``train`` windows ``(N, 25, 5)``, keep the epoch best on ``val``; the model
    and one line of numbers per epoch."""
    torch = import_torch()
    torch.manual_seed(cfg.seed)
    rng = np.random.default_rng(cfg.seed)
    h0, f0 = split_windows(train)
    x_raw = sequence_inputs(h0)
    x_mean = x_raw.reshape(-1, x_raw.shape[-1]).mean(axis=0)
    x_scale = np.maximum(x_raw.reshape(-1, x_raw.shape[-1]).std(axis=0), 1e-6)
    frame = replace(LSTM_FRAME, base=cfg.base)
    y0 = targets(h0, f0, frame, DEFAULT_DT)
    y_scale = np.maximum(np.sqrt(np.mean(y0**2, axis=0)), 1e-6)  # (horizon, 3), not centred:
    # a zero output is the bare base extrapolation, as the IGPR's prior mean.
    net = network_class()(cfg.sizes)
    opt = torch.optim.AdamW(net.parameters(), lr=cfg.lr, weight_decay=cfg.weight_decay)
    sched = torch.optim.lr_scheduler.CosineAnnealingLR(opt, T_max=cfg.epochs)
    meta = metadata(kind, cfg.sizes, x_mean, x_scale, y_scale, {
        **(info or {}), "train_config": {k: v for k, v in asdict(cfg).items()},
        "n_train": len(train)}, frame=frame)
    val_noisy = add_tracker_noise(val, cfg.noise, np.random.default_rng(cfg.seed + 11))
    best: tuple[float, dict[str, Any]] | None = None
    history: list[dict[str, float]] = []
    for epoch in range(cfg.epochs):
        t0 = time.perf_counter()
        net.train()
        noisy = add_tracker_noise(train, cfg.noise, rng)
        h, f = split_windows(noisy)
        x = torch.from_numpy(((sequence_inputs(h) - x_mean) / x_scale).astype(np.float32))
        y = torch.from_numpy((targets(h, f, frame, DEFAULT_DT) / y_scale)
                             .astype(np.float32))
        order = torch.from_numpy(rng.permutation(len(x)))
        total = 0.0
        for i in range(0, len(x), cfg.batch):
            idx = order[i:i + cfg.batch]
            mean, log_std = net(x[idx])
            log_std = log_std.clamp(*LOG_STD_BOUNDS)
            mse = ((mean - y[idx]) ** 2).mean()
            nll = (0.5 * ((y[idx] - mean.detach()) * torch.exp(-log_std)) ** 2
                   + log_std).mean()
            loss = mse + nll
            opt.zero_grad()
            loss.backward()
            torch.nn.utils.clip_grad_norm_(net.parameters(), 5.0)
            opt.step()
            total += float(loss.detach()) * len(idx)
        sched.step()
        model = LSTMModel(net, meta)
        row = {"epoch": epoch, "loss": total / len(x),
               "val_fde": _fde(model, val), "val_fde_noisy": _fde(model, val_noisy),
               "seconds": time.perf_counter() - t0}
        history.append(row)
        log.info("epoch %(epoch)d: loss %(loss).4f, val FDE %(val_fde).4f, noisy "
                 "%(val_fde_noisy).4f [%(seconds).0f s]", row)
        score = 0.5 * (row["val_fde"] + row["val_fde_noisy"])
        if best is None or score < best[0]:
            best = (score, {k: v.detach().clone() for k, v in net.state_dict().items()})
    assert best is not None
    net.load_state_dict(best[1])
    meta["info"]["epochs_run"] = cfg.epochs
    meta["info"]["best_epoch"] = int(min(range(len(history)), key=lambda i: 0.5 * (
        history[i]["val_fde"] + history[i]["val_fde_noisy"])))
    return LSTMModel(net, meta), history


def _fde(model: LSTMModel, windows: np.ndarray) -> float:
    if len(windows) == 0:
        return float("nan")
    model.net.eval()
    h, f = split_windows(windows)
    out = []
    for i in range(0, len(h), 8192):
        out.append(LSTMPredictor(model).predict(h[i:i + 8192], with_std=False).mean)
    return ade_fde(np.concatenate(out), f)[1]
