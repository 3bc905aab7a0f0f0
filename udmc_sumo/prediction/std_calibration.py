"""Calibrating the IGPR's standard deviation on held-out windows.

The GP's predictive std is fitted by marginal likelihood to the training windows, whose
histories carry tracker noise, with the learned mean it had then. Shipped, the mean may be the
base extrapolation instead (the transfer gate, ``transfer_gate.py``), and the windows it meets
are not the training ones: issue 15 measured 90 % of true coordinates within 1 std on held-out
SUMO, CARLA and real (US-101) tracks, where a calibrated Gaussian has 68.3 %. An std that wide
makes the uncertainty-aware variant's inflated shapes (``control/agent_slots.py``) too large.

The fix is the usual recalibration: per output group and predicted step, one factor on the std
so that, on the validation sets, the chosen share of the true deviations lies within 1 std. Each
set weighs the same, whatever its number of windows (so the few hundred CARLA validation windows
count as much as 15000 SUMO ones). The factors are stored in the model file as
``<g>_std_scale`` (absent: 1). They never see a check set: ``scripts/train_predictors.py`` passes
its validation sets (held-out SUMO seeds, clean and with tracker noise, the CARLA validation
vehicles).

A single factor cannot fix both the 1 and the 2 std share when the errors are heavier-tailed
than a Gaussian (they are: a car that starts braking inside the horizon is far in the tail), so
the 2 std share stays under 95.4 %; the 1 std share is the one a user reads as "the std".
"""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np

from udmc_sumo.prediction.base import wrap_angle
from udmc_sumo.prediction.data import split_windows
from udmc_sumo.prediction.features import targets
from udmc_sumo.prediction.igpr import GROUPS, IGPRModel

ONE_SIGMA = 0.6827
"""Share of a Gaussian within one standard deviation of its mean."""


def normalised_errors(model: IGPRModel, windows: np.ndarray) -> np.ndarray:
    """``|truth - mean| / std`` (n, horizon, 3) of the model's agent-frame deviation (lon, lat,
    yaw) on ``(n, 25, 5)`` windows, with the model's stored std factors applied."""
    h, f = split_windows(windows)
    truth = targets(h, f, model.features, model.dt)
    mean, std = model.predict_local(model.inputs(h))
    err = truth - mean
    err[..., 2] = wrap_angle(err[..., 2])
    return np.abs(err) / std


def weighted_quantile(values: list[np.ndarray], q: float) -> float:
    """The ``q`` quantile of the pooled ``values``, each array weighing the same in total."""
    v = np.concatenate(values)
    w = np.concatenate([np.full(len(a), 1.0 / len(a)) for a in values])
    order = np.argsort(v)
    cum = np.cumsum(w[order]) / w.sum()
    return float(v[order][min(np.searchsorted(cum, q), len(v) - 1)])


def std_scales(model: IGPRModel, sets: Mapping[str, np.ndarray], coverage: float = ONE_SIGMA
               ) -> dict[str, np.ndarray]:
    """Per group, the factors (horizon,) on the model's current std that put ``coverage`` of
    the true deviations of every set (equally weighted) within 1 std. Empty sets are skipped."""
    errors = [normalised_errors(model, w) for w in sets.values() if len(w)]
    if not errors:
        raise ValueError("no validation windows to calibrate the std on")
    return {g: np.array([weighted_quantile([e[:, k, j] for e in errors], coverage)
                         for k in range(model.horizon)])
            for j, g in enumerate(GROUPS)}


def with_std_scales(arrays: Mapping[str, np.ndarray], model: IGPRModel,
                    sets: Mapping[str, np.ndarray], coverage: float = ONE_SIGMA
                    ) -> dict[str, np.ndarray]:
    """A copy of a model file's arrays with its std calibrated on ``sets``: the new factors are
    the old ones (``model``'s, loaded from ``arrays``) times the ones ``std_scales`` finds, so
    calibrating twice changes nothing. Write it with ``igpr.save_model``."""
    out = dict(arrays)
    for g, s in std_scales(model, sets, coverage).items():
        out[f"{g}_std_scale"] = model.std_scale(g) * s
    return out
