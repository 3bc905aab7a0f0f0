"""Figure of an identification: measured states of the held-out log against the states the
fitted model predicted for them (``udmc-sumo identify``)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from udmc_sumo.identification.drive_log import STATE_COLUMNS

_UNITS = {"x": "m", "y": "m", "yaw": "rad", "vx": "m/s", "vy": "m/s", "omega": "rad/s"}


def plot_identification(t: np.ndarray, measured: np.ndarray, predicted: np.ndarray,
                        horizon: int, path: Path, title: str = "") -> Path:
    """Six panels, one per state: measured and ``horizon``-step predicted; written to ``path``."""
    import matplotlib

    matplotlib.use("Agg")  # files only, no display
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(3, 2, figsize=(10, 8), sharex=True)
    ahead = "one step" if horizon == 1 else f"{horizon} steps"
    for i, (ax, name) in enumerate(zip(axes.ravel(), STATE_COLUMNS, strict=True)):
        meas, pred = measured[:, i], predicted[:, i]
        if name == "yaw":
            meas, pred = np.unwrap(meas), np.unwrap(pred)
        ax.plot(t, meas, lw=1.2, label="measured")
        ax.plot(t, pred, lw=1.0, ls="--", label=f"predicted {ahead} ahead")
        ax.set_ylabel(f"{name} [{_UNITS[name]}]")
        ax.grid(alpha=0.3)
    axes[0, 0].legend(fontsize=8)
    for ax in axes[-1]:
        ax.set_xlabel("t [s]")
    fig.suptitle(title or "identification: held-out part of the log")
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path
