"""A driving log as identification reads it: states and the controls that moved them.

Two formats: a run's ``steps.parquet`` (its applied controls when the plant shaped them, else the
commanded ones) and a CSV with a header naming time, x, y, yaw, vx, vy, yaw rate, acceleration
and steering (the aliases below). Units are SI, angles in radians, velocities in the body frame.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd

STATE_COLUMNS = ("x", "y", "yaw", "vx", "vy", "omega")

_ALIASES: dict[str, tuple[str, ...]] = {
    # the run's own names first: in steps.parquet "accel" is the measured acceleration, the
    # control that moved the plant is a_applied (or a_cmd without a plant)
    "t": ("t", "time", "time_s"),
    "x": ("x",), "y": ("y",), "yaw": ("yaw", "psi", "heading"),
    "vx": ("vx",), "vy": ("vy",),
    "omega": ("omega", "yaw_rate", "yawrate", "r"),
    "a": ("a_applied", "a_cmd", "a", "acceleration", "accel"),
    "delta": ("delta_applied", "delta_cmd", "delta", "steering", "steer"),
}


class DriveLogError(ValueError):
    """A log identification cannot use; the message names the file and what is wrong."""


@dataclass(frozen=True)
class DriveLog:
    """Samples at a fixed step: ``states`` (n, 6) as ``STATE_COLUMNS``, ``controls`` (n, 2)
    ``[a, delta]`` applied from sample i to i + 1."""

    t: np.ndarray
    states: np.ndarray
    controls: np.ndarray
    dt: float
    source: str
    columns: dict[str, str]
    """Which log column each quantity was read from."""

    def __len__(self) -> int:
        return len(self.t)

    def transitions(self, v_min: float) -> np.ndarray:
        """Indices i whose step i -> i + 1 eq. (1) describes: one step of time apart, finite,
        and moving forward (at standstill the plant clamps the speed and there is nothing to
        fit)."""
        ok = np.isfinite(self.states).all(axis=1) & np.isfinite(self.controls).all(axis=1)
        step_ok = np.abs(np.diff(self.t) - self.dt) < 0.01 * self.dt
        moving = self.states[:, 3] > v_min
        good = ok[:-1] & ok[1:] & step_ok & moving[:-1] & moving[1:]
        return np.flatnonzero(good)

    def part(self, start: int, stop: int) -> DriveLog:
        return DriveLog(self.t[start:stop], self.states[start:stop],
                        self.controls[start:stop], self.dt, self.source, self.columns)


def _read_table(path: Path) -> pd.DataFrame:
    if not path.is_file():
        raise DriveLogError(f"{path}: no such file")
    try:
        if path.suffix == ".parquet":
            return pd.read_parquet(path)
        return pd.read_csv(path, skipinitialspace=True)
    except Exception as exc:  # pandas/pyarrow raise many kinds for a file that is not a table
        raise DriveLogError(f"{path}: not a readable {path.suffix.lstrip('.') or 'CSV'} "
                            f"table ({type(exc).__name__}: {exc})".replace("\n", " ")) from None


def read_drive_log(path: Path, min_rows: int = 50) -> DriveLog:
    """The log at ``path`` (.parquet or CSV), checked: every quantity present and numeric, time
    increasing at a constant step, at least ``min_rows`` samples."""
    df = _read_table(path)
    lower = {str(c).strip().lower(): c for c in df.columns}
    used: dict[str, str] = {}
    missing = []
    for name, aliases in _ALIASES.items():
        found = next((lower[a] for a in aliases if a in lower), None)
        if found is None:
            missing.append(f"{name} ({' / '.join(aliases)})")
        else:
            used[name] = str(found)
    if missing:
        raise DriveLogError(f"{path}: no column for {', '.join(missing)}")
    try:
        data = {k: pd.to_numeric(df[c], errors="raise").to_numpy(float)
                for k, c in used.items()}
    except (ValueError, TypeError) as exc:
        raise DriveLogError(f"{path}: a column is not numeric ({exc})") from None
    t = data["t"]
    if len(t) < min_rows:
        raise DriveLogError(f"{path}: {len(t)} samples, identification needs at least "
                            f"{min_rows}")
    steps = np.diff(t)
    if not np.isfinite(t).all() or not (steps > 0).all():
        raise DriveLogError(f"{path}: time must be finite and increasing")
    dt = float(np.median(steps))
    states = np.column_stack([data[k] for k in STATE_COLUMNS])
    controls = np.column_stack([data["a"], data["delta"]])
    return DriveLog(t, states, controls, dt, str(path), used)
