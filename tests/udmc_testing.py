"""Helpers and fixed points shared by several test modules (not a test module itself)."""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import replace
from pathlib import Path

import numpy as np

from udmc_sumo.angles import wrap_angle
from udmc_sumo.driver import Command, DriverContext, EgoMode
from udmc_sumo.maps.lane_graph import Waypoint
from udmc_sumo.maps.reference_path import ReferencePath
from udmc_sumo.observation import HISTORY_LEN, Observation
from udmc_sumo.prediction.data import WINDOW_LEN
from udmc_sumo.resources import data_dirs
from udmc_sumo.scenario import Scenario

ROOT = Path(__file__).resolve().parents[1]
"""The checkout."""
NETWORKS = ROOT / "networks"
DATA = Path(__file__).resolve().parent / "data"
"""Small test fixtures made for this suite (tests/data)."""
TOWN03 = next((d / "carla" / "Town03.xodr" for d in data_dirs()
               if (d / "carla" / "Town03.xodr").is_file()), None)
"""CARLA's Town03 from the shared data, or None: tests that need it skip."""
TOWN03_MISSING = "CARLA Town03.xodr not found in ../shared/data/carla or $UDMC_SUMO_DATA"


def carla_town(name: str) -> Path | None:
    """CARLA's ``name``.xodr from the shared data, or None (tests that need it skip)."""
    return next((d / "carla" / f"{name}.xodr" for d in data_dirs()
                 if (d / "carla" / f"{name}.xodr").is_file()), None)


def carla_town_missing(town: str) -> str | None:
    """Why a test that needs CARLA's ``town`` map (e.g. ``"Town10HD"``) skips, or None when the
    map is in the shared data."""
    if any((d / "carla" / f"{town}.xodr").is_file() for d in data_dirs()):
        return None
    return f"CARLA {town}.xodr not found in ../shared/data/carla or $UDMC_SUMO_DATA"

MINIMAL_SCENARIO = """
name = "t"
network = "ml_acc"
target_speed_kmh = 36
duration_s = 20
[ego]
start = [10.0, -1.75]
goal = [200.0, -1.75]
"""
"""The smallest valid scenario file: the loader tests vary it."""

# (start, start heading, goal) of the ego in networks/README.md.
EGO = {
    "ml_acc": ((30.0, -5.25), 0.0, (413.75, 80.0)),
    "roundabout": ((5.25, -100.0), math.pi / 2, (5.25, 100.0)),
    "sig_inter": ((1.75, -72.0), math.pi / 2, (-52.0, 1.75)),
    "mix_t_u": ((40.0, -1.75), 0.0, (70.0, 1.75)),
}


def lane_ids(wps: list[Waypoint]) -> list[str]:
    """The lanes a waypoint list runs on, in order, each once per visit."""
    out: list[str] = []
    for w in wps:
        if not out or out[-1] != w.lane.id:
            out.append(w.lane.id)
    return out


def max_lane_offset(path: ReferencePath) -> float:
    """Largest distance of the path from the centreline of the lane it is on, away from lane
    changes."""
    worst = 0.0
    for s, xy in zip(path.sample_s, path.sample_xy, strict=True):
        if any(a - 1.0 <= s <= b + 1.0 for a, b in path.lane_change_spans):
            continue
        worst = max(worst, path.lane_at(float(s)).distance(xy))
    return worst


def heading_jumps(path: ReferencePath) -> np.ndarray:
    return np.abs([wrap_angle(d) for d in np.diff(path.heading_at(path.sample_s))])


def hold_red(scenario: Scenario, seconds: float) -> Scenario:
    """``scenario`` with the first light program's opening red held for ``seconds``."""
    light = scenario.lights[0]
    assert light.phases[0][0] == "red", light
    phases = ((light.phases[0][0], seconds), *light.phases[1:])
    return replace(scenario, lights=(replace(light, phases=phases), *scenario.lights[1:]))


class ScriptedControl:
    """A moved-mode Driver that plays back a fixed control and records what it saw."""

    name = "scripted"
    ego_mode = EgoMode.MOVED

    def __init__(self, control_at: Callable[[float], tuple[float, float]]) -> None:
        self.control_at = control_at
        self.seen: list[Observation] = []

    def reset(self, context: DriverContext) -> None:
        self.context = context

    def step(self, observation: Observation) -> Command:
        self.seen.append(observation)
        return Command(control=np.asarray(self.control_at(observation.time), dtype=float))


class Exploding(ScriptedControl):
    """Fails at its tenth step, to test what a failed run leaves behind."""

    def step(self, observation: Observation) -> Command:
        if observation.step >= 10:
            raise RuntimeError("boom")
        return super().step(observation)


# -- motion prediction ------------------------------------------------------------------------
DT = 0.05
"""The controller step, of every prediction history row [s]."""


def track(speed: float, yaw0: float = 0.0, turn: float = 0.0, accel: float = 0.0,
          x0: float = 0.0, y0: float = 0.0, rows: int = WINDOW_LEN) -> np.ndarray:
    """Exact kinematic track (rows, 5) at DT with SUMO-like velocity (along the heading)."""
    out = np.zeros((rows, 5))
    x, y, yaw, v = x0, y0, yaw0, speed
    for k in range(rows):
        out[k] = [x, y, wrap_angle(yaw), v * math.cos(yaw), v * math.sin(yaw)]
        # Midpoint sub-steps: the track is the true curve to well below a millimetre.
        for _ in range(20):
            h = DT / 20
            v_mid, yaw_mid = max(0.0, v + 0.5 * accel * h), yaw + 0.5 * turn * h
            x += v_mid * math.cos(yaw_mid) * h
            y += v_mid * math.sin(yaw_mid) * h
            yaw += turn * h
            v = max(0.0, v + accel * h)
    return out


def hist(*tracks: np.ndarray) -> np.ndarray:
    return np.stack([t[:HISTORY_LEN] for t in tracks])
