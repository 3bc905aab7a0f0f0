"""``RUN/replay.gif`` (and ``replay.mp4`` when ffmpeg is installed): the run from above, as in the
paper's Fig. 5: lanes, the ego, vehicles and pedestrians as oriented boxes, the signals' stop
lines in their colours, the MPC's planned trajectory and the predicted agent poses as dots."""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from udmc_sumo.checks import check_positive
from udmc_sumo.experiments.run_folder import REPLAY_FILE, REPLAY_VIDEO_FILE, atomic_path
from udmc_sumo.viz.figure import pyplot
from udmc_sumo.viz.map_layer import GROUND, box_around, draw_map, set_view
from udmc_sumo.viz.run_data import RunData, RunDataError

log = logging.getLogger(__name__)

KIND_COLOUR = {"ego": "#d62728", "vehicle": "#1f77b4", "person": "#ff9f1c"}
PLAN_COLOUR = "#00e5ff"
PREDICTION_COLOUR = "#e040fb"
PATH_MARGIN_M = 30.0
"""[m] around the ego's path in a replay that does not follow it"""
LIGHT_COLOUR = {"r": "#e31a1c", "y": "#ffd000", "g": "#2ca02c", "o": "#aaaaaa"}


@dataclass(frozen=True)
class ReplayConfig:
    t_from: float = 0.0
    """First frame's time [s]; >= 0."""
    t_to: float = math.inf
    """Last frame's time at most [s]; >= ``t_from``."""
    follow: bool = False
    """Camera centred on the ego (``view_m`` wide) instead of the whole path."""
    stride: int = 2
    """Every ``stride``-th control step is a frame; the replay plays in real time; >= 1."""
    view_m: float = 40.0
    """Width of the view when following [m]; > 0."""
    size_px: int = 640
    """Frames are ``size_px`` square; >= 100."""

    def __post_init__(self) -> None:
        check_positive(self, ("view_m",), ("t_from",))
        if isinstance(self.stride, bool) or not isinstance(self.stride, int) or self.stride < 1:
            raise ValueError(f"ReplayConfig.stride must be an integer >= 1, got {self.stride!r}")
        if not isinstance(self.size_px, int) or self.size_px < 100:
            raise ValueError(f"ReplayConfig.size_px must be an integer >= 100, got "
                             f"{self.size_px!r}")
        if not self.t_to >= self.t_from:  # equal: one frame
            raise ValueError(f"ReplayConfig: t_to ({self.t_to}) must not be before t_from "
                             f"({self.t_from})")


def frame_steps(run: RunData, config: ReplayConfig) -> np.ndarray:
    """The episode steps that become frames."""
    steps = np.unique(run.agents["step"].to_numpy())
    t = steps * run.dt
    chosen = steps[(t >= config.t_from - 1e-9) & (t <= config.t_to + 1e-9)]
    return chosen[::config.stride]


def _box_corners(x: np.ndarray, y: np.ndarray, yaw: np.ndarray, length: np.ndarray,
                 width: np.ndarray) -> np.ndarray:
    """(n, 4, 2) corners of oriented boxes centred at (x, y)."""
    c, s = np.cos(yaw), np.sin(yaw)
    hl, hw = length / 2, width / 2
    local = np.array([[1, 1], [1, -1], [-1, -1], [-1, 1]], dtype=float)
    dx = local[None, :, 0] * hl[:, None]
    dy = local[None, :, 1] * hw[:, None]
    return np.stack([x[:, None] + c[:, None] * dx - s[:, None] * dy,
                     y[:, None] + s[:, None] * dx + c[:, None] * dy], axis=-1)


class _Scene:
    """The artists of one replay, updated frame by frame."""

    def __init__(self, ax: Any, run: RunData) -> None:
        from matplotlib.collections import LineCollection, PolyCollection

        self.ax, self.run = ax, run
        self.by_step = {int(k): g for k, g in run.agents.groupby("step", observed=True)}
        self.lights = {int(k): dict(zip(g["tls_id"], g["state"], strict=True))
                       for k, g in run.lights.groupby("step")}
        self.plan_row = {int(s): i for i, s in enumerate(run.plans["step"])}
        # The ego's own state: SUMO reports a moved ego's speed capped at its type's maximum.
        self.ego_speed = dict(zip(run.steps["step"].astype(int), np.hypot(
            run.steps["vx"].to_numpy(dtype=float), run.steps["vy"].to_numpy(dtype=float)),
            strict=True))
        self.stop_lines = list(run.network.stop_lines)
        self.boxes = PolyCollection([], zorder=12, edgecolors="black", linewidths=0.6)
        ax.add_collection(self.boxes)
        segs = []
        for sl in self.stop_lines:
            nx, ny = -math.sin(sl.heading) * sl.width / 2, math.cos(sl.heading) * sl.width / 2
            segs.append([(sl.xy[0] - nx, sl.xy[1] - ny), (sl.xy[0] + nx, sl.xy[1] + ny)])
        self.signals = LineCollection(segs, linewidths=3.0, zorder=11)
        ax.add_collection(self.signals)
        # A pedestrian's box is a few pixels: a ring around it shows where it is.
        (self.persons,) = ax.plot([], [], "o", ms=9, mfc="none", mec=KIND_COLOUR["person"],
                                  mew=1.8, zorder=12, label="pedestrian")
        (self.plan,) = ax.plot([], [], "o-", color=PLAN_COLOUR, ms=3.5, lw=1.0, mec="black",
                               mew=0.3, zorder=13, label="planned (ego)")
        (self.pred,) = ax.plot([], [], "o", color=PREDICTION_COLOUR, ms=3.5, mec="black",
                               mew=0.3, zorder=13, label="predicted (agents)")
        self.text = ax.text(0.01, 0.99, "", transform=ax.transAxes, va="top", fontsize=9,
                            zorder=20, bbox=dict(facecolor="white", alpha=0.8, lw=0))
        ax.legend(loc="lower right", fontsize=8)

    def ego_xy(self, step: int) -> tuple[float, float] | None:
        rows = self.by_step.get(step)
        if rows is None:
            return None
        ego = rows[rows["kind"] == "ego"]
        return None if ego.empty else (float(ego["x"].iloc[0]), float(ego["y"].iloc[0]))

    def draw(self, step: int) -> None:
        rows = self.by_step.get(step, self.run.agents.iloc[:0])
        cols = [rows[c].to_numpy(dtype=float) for c in ("x", "y", "yaw", "length", "width")]
        self.boxes.set_verts(list(_box_corners(*cols)))
        self.boxes.set_facecolor([KIND_COLOUR.get(str(k), "grey") for k in rows["kind"]])
        states = self.lights.get(step, {})
        self.signals.set_color([LIGHT_COLOUR.get(
            states.get(sl.tls_id, "")[sl.link_index:sl.link_index + 1], "none")
            for sl in self.stop_lines])
        person = (rows["kind"] == "person").to_numpy()
        self.persons.set_data(cols[0][person], cols[1][person])
        i = self.plan_row.get(step)
        plans = self.run.plans
        if i is None:
            self.plan.set_data([], [])
            self.pred.set_data([], [])
        else:
            planned = plans["planned"][i]
            self.plan.set_data(planned[:, 0], planned[:, 1])
            pred = plans["pred"][i].reshape(-1, 3)
            self.pred.set_data(pred[:, 0], pred[:, 1])
        speed = self.ego_speed.get(step, math.nan) * 3.6
        self.text.set_text(f"t = {step * self.run.dt:6.2f} s   ego {speed:5.1f} km/h   "
                           f"{int((rows['kind'] == 'vehicle').sum())} vehicles, "
                           f"{int((rows['kind'] == 'person').sum())} persons")


def _writer(fps: float, video: bool) -> Any:
    from matplotlib import animation

    if video:
        return animation.FFMpegWriter(fps=fps)

    class PalettePillowWriter(animation.PillowWriter):
        """PillowWriter keeping each frame as a 256-colour image: a GIF is stored that way in
        the end anyway, and full RGBA frames of a 40 s run would take a gigabyte of memory."""

        def grab_frame(self, **savefig_kwargs: Any) -> None:
            super().grab_frame(**savefig_kwargs)
            self._frames[-1] = self._frames[-1].convert("RGB").quantize(colors=255)

    return PalettePillowWriter(fps=fps)


def write_replay(folder: Path, config: ReplayConfig = ReplayConfig()) -> list[Path]:
    """Render the run in ``folder`` to ``replay.gif`` (+ ``replay.mp4`` with ffmpeg)."""
    from matplotlib import animation

    run = RunData.load(folder)
    steps = frame_steps(run, config)
    if not len(steps):
        raise RunDataError(f"{folder}: no step between {config.t_from:g} s and "
                           f"{config.t_to:g} s (the run lasts {run.summary.get('sim_time_s')} s)")
    plt = pyplot()
    dpi = 100
    fig = plt.figure(figsize=(config.size_px / dpi, config.size_px / dpi), dpi=dpi,
                     facecolor=GROUND)
    ax = fig.add_axes((0.0, 0.0, 1.0, 1.0))
    ax.set_axis_off()
    ego = run.agents[run.agents["kind"] == "ego"]
    path_box = box_around(ego[["x", "y"]].to_numpy(dtype=float), PATH_MARGIN_M)
    half = config.view_m / 2
    if config.follow:  # draw the map around the whole path once, the camera moves over it
        path_box = (path_box[0] - half, path_box[1] - half, path_box[2] + half,
                    path_box[3] + half)
    draw_map(ax, run.network, path_box, run.summary.get("route_edges", ()))
    set_view(ax, path_box)
    scene = _Scene(ax, run)

    def frame(step: int) -> None:
        scene.draw(int(step))
        if config.follow:
            xy = scene.ego_xy(int(step))
            if xy is not None:
                set_view(ax, (xy[0] - half, xy[1] - half, xy[0] + half, xy[1] + half))

    fps = 1.0 / (config.stride * run.dt)
    outputs = [Path(folder) / REPLAY_FILE]
    if animation.writers.is_available("ffmpeg"):
        outputs.append(Path(folder) / REPLAY_VIDEO_FILE)
    try:
        for out in outputs:
            writer = _writer(fps, video=out.suffix == ".mp4")
            with atomic_path(out) as tmp, writer.saving(fig, str(tmp), dpi):
                for step in steps:
                    frame(step)
                    writer.grab_frame()
            log.info("wrote %s (%d frames)", out, len(steps))
    finally:
        plt.close(fig)
    return outputs

