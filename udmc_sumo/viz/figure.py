"""matplotlib behind one door: the Agg backend (no display needed) chosen before pyplot loads."""

from __future__ import annotations

from pathlib import Path
from typing import Any

from udmc_sumo.experiments.run_folder import atomic_path


def pyplot() -> Any:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def save_png(fig: Any, path: Path, dpi: float) -> Path:
    """Write ``fig`` to ``path`` atomically and close it."""
    plt = pyplot()
    try:
        with atomic_path(path) as tmp:
            fig.savefig(tmp, dpi=dpi)
    finally:
        plt.close(fig)
    return path
