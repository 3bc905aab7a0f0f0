"""The whole scene of an episode, one record per control step, for figures and replays.

Files in the run folder (names in ``run_folder``):

- ``agents.parquet``: every agent SUMO simulates at every step, the ego included (kind ``ego``):
  ``step, t, id, kind, x, y, yaw, speed, length, width, lane`` (centre, yaw in radians CCW
  from +x).
- ``lights.parquet``: ``step, t, tls_id, state``, the state one letter per link index
  (``r``/``y``/``g``/``o``, see ``sim.scene.SceneReader.lights``).
- ``plans.npz``: fixed-shape arrays, NaN where a step has nothing: ``step`` (n,), ``planned``
  (n, P, 6) the Driver's planned ego states, ``pred_ids`` (n, K) the ids of the predicted agents
  ('' padding) and ``pred`` (n, K, M, 3) their predicted ``[x, y, yaw]``.
- ``scene.json``: what a figure needs to place the scene: the network file, the control period
  ``dt`` and ``sumo_t0``, SUMO's clock at episode step 0. SUMO's own outputs (``--fcd-output``)
  stamp a state with the time of the step that made it: step k is at ``sumo_t0 + (k - 1) dt``.

Rows are taken at the Observation's time, the state the Driver answered, like ``steps.parquet``.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from udmc_sumo.driver import Command
from udmc_sumo.experiments.run_folder import (
    AGENTS_FILE,
    LIGHTS_FILE,
    PLANS_FILE,
    SCENE_FILE,
    write_npz_atomic,
    write_parquet_atomic,
    write_text_atomic,
)
from udmc_sumo.observation import Observation
from udmc_sumo.sim.scene import AgentPose, SceneReader

AGENT_COLUMNS = ("step", "t", *AgentPose._fields)
STATE_DIM = 6
"""Columns of a planned ego state: ``[x, y, yaw, vx, vy, omega]``."""


@dataclass
class SceneLog:
    """Collects one episode's scene; ``write`` puts it in the run folder."""

    reader: SceneReader
    net_file: Path
    dt: float
    """Control period [s]."""
    sumo_t0: float
    """SUMO's clock at episode step 0 [s]."""
    _agents: list[tuple[Any, ...]] = field(default_factory=list)
    _lights: list[tuple[int, float, str, str]] = field(default_factory=list)
    _steps: list[int] = field(default_factory=list)
    _planned: list[np.ndarray | None] = field(default_factory=list)
    _predictions: list[dict[str, np.ndarray]] = field(default_factory=list)

    def record(self, obs: Observation, command: Command) -> None:
        step, t = obs.step, round(obs.time, 6)
        self._agents.extend((step, t, *a) for a in self.reader.agents())
        self._lights.extend((step, t, tid, s) for tid, s in self.reader.lights().items())
        self._steps.append(step)
        self._planned.append(command.planned_states)
        self._predictions.append(command.predictions)

    def agents_frame(self) -> pd.DataFrame:
        frame = pd.DataFrame(self._agents, columns=list(AGENT_COLUMNS))
        for col in ("kind", "lane"):
            frame[col] = frame[col].astype("category")
        return frame

    def plans(self) -> dict[str, np.ndarray]:
        n = len(self._steps)
        p = max((len(s) for s in self._planned if s is not None), default=0)
        k = max((len(d) for d in self._predictions), default=0)
        m = max((len(v) for d in self._predictions for v in d.values()), default=0)
        planned = np.full((n, p, STATE_DIM), np.nan, dtype=np.float32)
        pred = np.full((n, k, m, 3), np.nan, dtype=np.float32)
        ids = np.full((n, k), "", dtype=object)
        for i, (states, preds) in enumerate(zip(self._planned, self._predictions, strict=True)):
            if states is not None:
                planned[i, :len(states)] = states
            for j, (ident, rows) in enumerate(preds.items()):
                ids[i, j] = ident
                pred[i, j, :len(rows)] = np.asarray(rows)[:, :3]
        return {"step": np.asarray(self._steps, dtype=np.int64), "planned": planned,
                "pred_ids": ids.astype(str), "pred": pred}

    def write(self, out_dir: Path) -> None:
        write_parquet_atomic(out_dir / AGENTS_FILE, self.agents_frame())
        write_parquet_atomic(out_dir / LIGHTS_FILE, pd.DataFrame(
            self._lights, columns=["step", "t", "tls_id", "state"]))
        write_npz_atomic(out_dir / PLANS_FILE, self.plans())
        write_text_atomic(out_dir / SCENE_FILE, json.dumps({
            "net_file": str(self.net_file), "dt": self.dt, "sumo_t0": self.sumo_t0}, indent=2)
            + "\n")
