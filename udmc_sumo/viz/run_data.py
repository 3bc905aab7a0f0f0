"""A finished run folder read back for figures: summary, steps, the scene log and the network."""

from __future__ import annotations

import json
from dataclasses import dataclass
from functools import cached_property
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from udmc_sumo.experiments.run_folder import (
    AGENTS_FILE,
    LIGHTS_FILE,
    PLANS_FILE,
    SCENE_FILE,
    STEPS_FILE,
    SUMMARY_FILE,
)
from udmc_sumo.maps.network import RoadNetwork


class RunDataError(ValueError):
    """The folder is not a run folder with a scene log (or its network is gone)."""


@dataclass(frozen=True)
class RunData:
    folder: Path
    summary: dict[str, Any]
    steps: pd.DataFrame
    agents: pd.DataFrame
    lights: pd.DataFrame
    plans: dict[str, np.ndarray]
    scene: dict[str, Any]

    @classmethod
    def load(cls, folder: Path) -> RunData:
        folder = Path(folder)
        if not folder.is_dir():
            raise RunDataError(f"{folder}: not a folder (give a run folder, e.g. runs/NAME)")
        missing = [n for n in (SUMMARY_FILE, STEPS_FILE, AGENTS_FILE, LIGHTS_FILE, PLANS_FILE,
                               SCENE_FILE) if not (folder / n).is_file()]
        if missing:
            raise RunDataError(f"{folder}: not a run folder with a scene log (missing "
                               f"{', '.join(missing)}; run it again with this version)")
        try:
            with np.load(folder / PLANS_FILE) as z:
                plans = {k: z[k] for k in z.files}
            return cls(
                folder=folder,
                summary=json.loads((folder / SUMMARY_FILE).read_text(encoding="utf-8")),
                steps=pd.read_parquet(folder / STEPS_FILE),
                agents=pd.read_parquet(folder / AGENTS_FILE),
                lights=pd.read_parquet(folder / LIGHTS_FILE),
                plans=plans,
                scene=json.loads((folder / SCENE_FILE).read_text(encoding="utf-8")),
            )
        except (OSError, ValueError) as exc:  # truncated or foreign files
            raise RunDataError(f"{folder}: cannot read the run's files ({exc})") from None

    @cached_property
    def network(self) -> RoadNetwork:
        try:
            return RoadNetwork.load(self.scene["net_file"])
        except (OSError, ValueError) as exc:
            raise RunDataError(f"{self.folder}: the run's network cannot be loaded ({exc})") \
                from None

    @property
    def dt(self) -> float:
        return float(self.scene["dt"])

    def ego_at_step(self, step: int) -> tuple[float, float] | None:
        """The ego's centre at episode step ``step``, if the run has that step."""
        rows = self.steps[self.steps["step"] == step]
        if rows.empty:
            return None
        return float(rows["x"].iloc[0]), float(rows["y"].iloc[0])
