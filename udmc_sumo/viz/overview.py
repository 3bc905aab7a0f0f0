"""``RUN/overview.png``: the map with the route, the ego's path coloured by speed and every event,
beside the signals against time: speed, acceleration, steering (the paper's Fig. 7), each
potential term (Fig. 6), the TTC and the solver's time and iterations."""

from __future__ import annotations

import logging
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from udmc_sumo.experiments.run_folder import OVERVIEW_FILE
from udmc_sumo.viz.figure import pyplot, save_png
from udmc_sumo.viz.map_layer import box_around, draw_map, set_view
from udmc_sumo.viz.run_data import RunData, RunDataError

log = logging.getLogger(__name__)

SIZE_IN = (16.0, 10.0)
DPI = 100
"""The overview is SIZE_IN * DPI pixels: 1600 x 1000."""
MAP_MARGIN_M = 25.0
TTC_SHOWN_S = 10.0
"""TTC above this is drawn at the top of its panel: the interesting part is near zero."""

EVENT_MARKERS = {
    "collision": ("X", "#d62728"),
    "marking": ("d", "#ff7f0e"),
    "off_road": ("s", "#8c564b"),
    "wrong_way": ("v", "#9467bd"),
    "red_light": ("o", "#e31a1c"),
    "impolite": ("^", "#e377c2"),
}
"""Event kind -> (marker, colour); another kind is drawn as a black star."""


def _col(steps: pd.DataFrame, name: str) -> np.ndarray:
    if name not in steps:
        return np.full(len(steps), np.nan)
    return pd.to_numeric(steps[name], errors="coerce").to_numpy(dtype=float)


def _map_panel(ax: Any, run: RunData) -> None:
    steps = run.steps
    xy = steps[["x", "y"]].to_numpy(dtype=float)
    box = box_around(xy, MAP_MARGIN_M) if len(xy) else None
    draw_map(ax, run.network, box, run.summary.get("route_edges", ()))
    if len(xy) >= 2:
        from matplotlib.collections import LineCollection

        speed = np.hypot(_col(steps, "vx"), _col(steps, "vy")) * 3.6
        segs = np.stack([xy[:-1], xy[1:]], axis=1)
        path = LineCollection(segs, cmap="viridis", linewidths=3.0, zorder=8)
        path.set_array(speed[:-1])
        ax.add_collection(path)
        ax.figure.colorbar(path, ax=ax, fraction=0.04, pad=0.01, label="ego speed [km/h]")
        ax.plot(*xy[0], "o", color="white", mec="black", zorder=9, label="start")
        ax.plot(*xy[-1], "s", color="white", mec="black", zorder=9, label="end")
    shown: set[str] = set()
    for e in run.summary.get("events") or []:
        where = run.ego_at_step(int(e.get("step", -1)))
        if where is None:
            continue
        kind = str(e.get("kind", "?"))
        marker, colour = EVENT_MARKERS.get(kind, ("*", "black"))
        ax.plot(*where, marker, color=colour, mec="black", ms=11, zorder=10,
                label=None if kind in shown else kind)
        shown.add(kind)
    if box is not None:
        set_view(ax, box)
    ax.legend(loc="upper left", fontsize=8, framealpha=0.8)
    s = run.summary
    ax.set_title(f"{s.get('scenario')} / {s.get('driver')} / seed {s.get('seed')}: "
                 f"{s.get('end_reason')} at {s.get('sim_time_s')} s, "
                 f"{s.get('collisions', 0)} collision(s), "
                 f"{s.get('rule_violations', 0)} violation(s), {s.get('impolite', 0)} impolite")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")


def _event_lines(ax: Any, run: RunData) -> None:
    for e in run.summary.get("events") or []:
        colour = EVENT_MARKERS.get(str(e.get("kind")), ("*", "black"))[1]
        ax.axvline(float(e.get("t", np.nan)), color=colour, lw=0.8, alpha=0.7)


def _signal_panels(axes: list[Any], run: RunData) -> None:
    steps, t = run.steps, _col(run.steps, "t")
    ax = axes[0]
    ax.plot(t, np.hypot(_col(steps, "vx"), _col(steps, "vy")) * 3.6, label="speed")
    ax.set_ylabel("speed\n[km/h]")
    ax = axes[1]
    ax.plot(t, _col(steps, "accel"), label="a (ego)")
    ax.plot(t, _col(steps, "a_cmd"), "--", lw=0.9, label="a command")
    ax.set_ylabel("accel.\n[m/s²]")
    ax.legend(fontsize=7, loc="upper right")
    ax = axes[2]
    ax.plot(t, np.degrees(_col(steps, "delta_cmd")))
    ax.set_ylabel("steering\n[deg]")
    ax = axes[3]
    for name in [c for c in steps.columns if c.startswith("pf_")]:
        ax.plot(t, _col(steps, name), lw=1.0, label=name[3:])
    ax.set_yscale("symlog", linthresh=1e-2)
    ax.set_ylabel("potential\nterms")
    if any(c.startswith("pf_") for c in steps.columns):
        ax.legend(fontsize=7, ncol=3, loc="upper right")
    ax = axes[4]
    ax.plot(t, np.minimum(_col(steps, "ttc_s"), TTC_SHOWN_S))
    ax.set_ylim(0, TTC_SHOWN_S * 1.05)
    ax.set_ylabel("TTC [s]")
    ax = axes[5]
    ax.plot(t, _col(steps, "solver_solve_ms"), lw=0.9, label="solve")
    ax.plot(t, _col(steps, "solver_prep_ms"), lw=0.9, label="preparation")
    ax.plot(t, _col(steps, "step_ms"), lw=0.6, alpha=0.6, label="whole step")
    ax.set_ylabel("time [ms]")
    ax.legend(fontsize=7, loc="upper left")
    fallback = _col(steps, "solver_fallback") > 0
    if fallback.any():
        ax.plot(t[fallback], np.zeros(int(fallback.sum())), "|", color="red", ms=12,
                label="fallback")
    twin = ax.twinx()
    twin.plot(t, _col(steps, "solver_iterations"), color="grey", lw=0.7)
    twin.set_ylabel("iterations", color="grey")
    for ax in axes:
        _event_lines(ax, run)
        ax.grid(alpha=0.3)
    axes[-1].set_xlabel("t [s]")


def write_overview(folder: Path) -> Path:
    """Draw the run in ``folder`` into ``folder/overview.png`` and return its path."""
    run = RunData.load(folder)
    if run.steps.empty:
        raise RunDataError(f"{folder}: the run has no steps to draw (it ended by "
                           f"{run.summary.get('end_reason')} before its first step)")
    plt = pyplot()
    fig = plt.figure(figsize=SIZE_IN, layout="constrained")
    grid = fig.add_gridspec(6, 2, width_ratios=(1.15, 1.0))
    _map_panel(fig.add_subplot(grid[:, 0]), run)
    first = fig.add_subplot(grid[0, 1])
    axes = [first, *(fig.add_subplot(grid[i, 1], sharex=first) for i in range(1, 6))]
    _signal_panels(axes, run)
    path = save_png(fig, Path(folder) / OVERVIEW_FILE, DPI)
    log.info("wrote %s", path)
    return path
