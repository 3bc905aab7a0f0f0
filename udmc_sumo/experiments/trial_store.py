"""A sweep's results store: one JSON record per finished trial in ``DIR/trials/KEY.json``.

Each record is written under a temporary name and renamed into place, so a crash or a signal
never leaves half a record, and a record on disk is a finished trial. The trials' run folders
(the episodes' own files) are in ``DIR/runs/``.
"""

from __future__ import annotations

import json
import logging
from collections.abc import Iterable
from pathlib import Path
from typing import Any

from udmc_sumo.experiments.run_folder import write_text_atomic
from udmc_sumo.experiments.trials import TrialLike

log = logging.getLogger(__name__)

TRIALS_DIR = "trials"
RUNS_DIR = "runs"


class TrialStore:
    def __init__(self, root: Path) -> None:
        self.root = Path(root)
        self.trials_dir = self.root / TRIALS_DIR
        self.runs_dir = self.root / RUNS_DIR

    def create(self) -> TrialStore:
        self.trials_dir.mkdir(parents=True, exist_ok=True)
        self.runs_dir.mkdir(parents=True, exist_ok=True)
        return self

    def put(self, record: dict[str, Any]) -> None:
        write_text_atomic(self.trials_dir / f"{record['key']}.json",
                          json.dumps(record, indent=1, default=str) + "\n")

    def records(self) -> dict[str, dict[str, Any]]:
        """Every stored record by key (an unreadable file is skipped with a warning)."""
        out: dict[str, dict[str, Any]] = {}
        if not self.trials_dir.is_dir():
            return out
        for path in sorted(self.trials_dir.glob("*.json")):
            try:
                record = json.loads(path.read_text(encoding="utf-8"))
                out[record["key"]] = record
            except (OSError, ValueError, KeyError, TypeError) as exc:
                log.warning("%s: unreadable trial record, it will run again (%s)", path, exc)
        return out

    def pending(self, trials: Iterable[TrialLike], retry_failed: bool = False) -> list[TrialLike]:
        """The trials with no record, and with ``retry_failed`` those whose record failed."""
        done = self.records()
        out, seen = [], set()
        for t in trials:
            if t.key in seen:
                continue
            seen.add(t.key)
            rec = done.get(t.key)
            if rec is None or (retry_failed and rec.get("status") != "ok"):
                out.append(t)
        return out
