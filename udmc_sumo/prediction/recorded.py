"""Recorded human driving as prediction windows: CommonRoad scenario files (NGSIM US-101).

The files in ``../shared/data/real/`` hold vehicle tracks transcribed from video at 0.1 s. Each
track is resampled to the controller's 0.05 s (positions, unwrapped orientation and speed
interpolated linearly between the recorded states) and turned into the ``Observation`` layout
``[x, y, yaw, vx, vy]`` with the world-frame velocity ``speed * (cos yaw, sin yaw)``, as the
``Observer`` builds it from SUMO. These windows are the check that a predictor transfers from
simulated traffic to people's driving: only the benchmark reads them, nothing is trained or
tuned on them.
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from collections.abc import Iterable
from pathlib import Path

import numpy as np

from udmc_sumo.prediction.base import DEFAULT_DT, wrap_angle
from udmc_sumo.prediction.data import is_stationary, load_sv_history, windows_from_track
from udmc_sumo.resources import data_dirs

REAL_DIR = "real"
"""Folder of the recorded scenario files under a data directory."""
MOVING_SPEED = 1.0
"""A window counts as moving when its mean speed exceeds this [m/s] (the data README's rule)."""


def _state(el: ET.Element) -> tuple[float, float, float, float, float]:
    """(step, x, y, orientation, speed) of one CommonRoad ``<state>`` / ``<initialState>``."""
    def num(path: str) -> float:
        node = el.find(path)
        if node is None or node.text is None:
            raise ValueError(f"CommonRoad state without {path}")
        return float(node.text)

    return (num("time/exact"), num("position/point/x"), num("position/point/y"),
            num("orientation/exact"), num("velocity/exact"))


def read_tracks(path: Path, dt: float = DEFAULT_DT) -> list[np.ndarray]:
    """The moving obstacles of one CommonRoad file as ``(T, 5)`` tracks at ``dt``.

    Both the 2018b ``<dynamicObstacle>`` and the older ``<obstacle>`` with role ``dynamic`` are
    read; obstacles of fewer than two states are skipped.
    """
    root = ET.parse(path).getroot()
    step = float(root.get("timeStepSize", "0.1"))
    obstacles = list(root.iter("dynamicObstacle")) + [
        o for o in root.iter("obstacle") if (o.findtext("role") or "").strip() == "dynamic"]
    tracks = []
    for obs in obstacles:
        states = [obs.find("initialState"), *obs.findall("trajectory/state")]
        rows = np.array(sorted(_state(s) for s in states if s is not None))
        if len(rows) < 2:
            continue
        t = rows[:, 0] * step
        tq = np.arange(t[0], t[-1] + 1e-9, dt)
        yaw = np.interp(tq, t, np.unwrap(rows[:, 3]))
        speed = np.interp(tq, t, rows[:, 4])
        tracks.append(np.stack([np.interp(tq, t, rows[:, 1]), np.interp(tq, t, rows[:, 2]),
                                wrap_angle(yaw), speed * np.cos(yaw), speed * np.sin(yaw)],
                               axis=1))
    return tracks


def real_files(dirs: Iterable[Path] | None = None) -> list[Path]:
    """The CommonRoad files in ``real/`` of the first data directory that has any."""
    for d in data_dirs() if dirs is None else dirs:
        files = sorted((Path(d) / REAL_DIR).glob("*.xml"))
        if files:
            return files
    return []


def recorded_windows(files: Iterable[Path], stride: int = 5,
                     moving_speed: float = MOVING_SPEED) -> np.ndarray:
    """``(N, 25, 5)`` windows of moving vehicles (mean speed above ``moving_speed``) from
    ``files``, one every ``stride`` rows of each track."""
    parts = [windows_from_track(track, stride) for f in files for track in read_tracks(f)]
    parts = [w for w in parts if len(w)]
    if not parts:
        return np.zeros((0, 25, 5))
    w = np.concatenate(parts)
    return w[np.hypot(w[..., 3], w[..., 4]).mean(axis=1) > moving_speed]


# -- the UDMC authors' CARLA recording ----------------------------------------------------------
SV_HISTORY = "udmc_upstream/sv_history.npy"
"""The authors' CARLA autopilot recording under a data directory (see ``data.load_sv_history``)."""
CARLA_TRAIN_VEHICLES = range(0, 50)
"""Vehicles of the CARLA recording that training may use..."""
CARLA_CHECK_VEHICLES = range(50, 100)
"""...and the ones held out for the benchmark's CARLA row (never trained on)."""


def sv_history_path(dirs: Iterable[Path] | None = None) -> Path | None:
    """The CARLA recording in the first data directory that has it, else None."""
    for d in data_dirs() if dirs is None else dirs:
        p = Path(d) / SV_HISTORY
        if p.is_file():
            return p
    return None


def carla_windows(vehicles: Iterable[int], stride: int = 5) -> np.ndarray | None:
    """``(N, 25, 5)`` moving windows of the given vehicles of the CARLA recording (None if the
    file is absent); stationary windows (``data.is_stationary``) are left out."""
    path = sv_history_path()
    if path is None:
        return None
    arr = load_sv_history(path)
    w = np.concatenate([windows_from_track(arr[i], stride) for i in vehicles])
    return w[~is_stationary(w)]
