"""The transfer gate: which of the IGPR's learned corrections may ship.

The GP learns, per output group (``lon``, ``lat``, ``yaw``: the deviation of the future from the
base extrapolation), a correction fitted to simulated traffic. A correction that lowers the error
on the training simulator can raise it on traffic it was not fitted to: issue 15 measured
exactly that, learned longitudinal corrections that damped every acceleration because some
training tracks were noisy. The gate keeps a group's learned mean only if it lowers the error on
*every* validation set it is given (say clean and noisy SUMO tracks of held-out seeds and the
held-out CARLA vehicles) by more than two standard errors of the paired difference: a gain
within the noise of a few hundred windows is no evidence (a lateral correction that passed a
plain "lower" test by 0.7 mm raised the error on all three test sets of the benchmark). A group
that fails keeps the base extrapolation as its mean and the GP for its standard deviation only,
which needs no learned mean.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np

from udmc_sumo.prediction.base import wrap_angle
from udmc_sumo.prediction.data import split_windows
from udmc_sumo.prediction.features import targets
from udmc_sumo.prediction.igpr import GROUPS, IGPRModel


@dataclass(frozen=True)
class GroupScore:
    """One group's error on one validation set, with and without its learned correction."""

    group: str
    set_name: str
    base: float
    """Error of the base extrapolation: FDE [m] for ``lon`` and ``lat`` (the other group's
    correction left out), mean absolute final yaw error [rad] for ``yaw``."""
    learned: float
    """The same with this group's learned correction added."""
    se: float = 0.0
    """Standard error of ``learned - base`` (from the per-window paired differences)."""

    @property
    def helps(self) -> bool:
        """The correction lowers the error by more than two standard errors."""
        return self.learned < self.base - 2.0 * self.se


def group_scores(model: IGPRModel, sets: Mapping[str, np.ndarray]) -> list[GroupScore]:
    """Every group's score on every set of ``(N, 25, 5)`` windows (empty sets are skipped)."""
    out = []
    for name, windows in sets.items():
        if len(windows) == 0:
            continue
        h, f = split_windows(windows)
        truth = targets(h, f, model.features, model.dt)[:, -1]  # agent frame, final step
        learned, _ = model.predict_local(model.inputs(h), with_std=False)
        learned = learned[:, -1]
        for j, g in enumerate(GROUPS):
            if g == "yaw":
                base = np.abs(wrap_angle(truth[:, 2]))
                with_g = np.abs(wrap_angle(truth[:, 2] - learned[:, 2]))
            else:
                only = np.zeros_like(learned[:, :2])
                only[:, j] = learned[:, j]
                base = np.hypot(truth[:, 0], truth[:, 1])
                with_g = np.hypot(*(truth[:, :2] - only).T)
            diff = with_g - base
            se = float(diff.std(ddof=1) / np.sqrt(len(diff))) if len(diff) > 1 else np.inf
            out.append(GroupScore(g, name, float(base.mean()), float(with_g.mean()), se))
    return out


def passing_groups(scores: list[GroupScore]) -> list[str]:
    """The groups whose correction helps on every set they were scored on."""
    return [g for g in GROUPS if all(s.helps for s in scores if s.group == g)
            and any(s.group == g for s in scores)]


def without_groups(arrays: Mapping[str, np.ndarray], groups: list[str]) -> dict[str, np.ndarray]:
    """A copy of a model file's arrays whose ``groups`` predict no correction: their ``alpha``
    is zero, so their mean is the prior mean (zero: the base extrapolation), while their
    variance, which does not read ``alpha``, is unchanged. Write it with ``igpr.save_model``,
    which redoes the checksum."""
    out = dict(arrays)
    for g in groups:
        if g not in GROUPS:
            raise ValueError(f"unknown output group {g!r} (known: {', '.join(GROUPS)})")
        out[f"{g}_alpha"] = np.zeros_like(np.asarray(arrays[f"{g}_alpha"]))
    return out
