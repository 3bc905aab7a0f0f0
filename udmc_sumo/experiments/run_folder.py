"""The output folder of one run: checked before the run, cleared of an earlier run, written
atomically.

A folder never mixes two runs: the files an earlier run left (``RUN_FILES``) are removed before the
new run starts, and every file is written under a temporary name and renamed into place, so a
reader sees the whole file of this run or none.
"""

from __future__ import annotations

import contextlib
import logging
import os
import tempfile
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pandas as pd

log = logging.getLogger(__name__)

SUMMARY_FILE = "summary.json"
STEPS_FILE = "steps.parquet"
SUMO_LOG_FILE = "sumo.log"
AGENTS_FILE = "agents.parquet"
LIGHTS_FILE = "lights.parquet"
PLANS_FILE = "plans.npz"
SCENE_FILE = "scene.json"
OVERVIEW_FILE = "overview.png"
REPLAY_FILE = "replay.gif"
REPLAY_VIDEO_FILE = "replay.mp4"
RUN_FILES = (SUMMARY_FILE, STEPS_FILE, SUMO_LOG_FILE, AGENTS_FILE, LIGHTS_FILE, PLANS_FILE,
             SCENE_FILE, OVERVIEW_FILE, REPLAY_FILE, REPLAY_VIDEO_FILE)
_TMP_SUFFIX = ".part"


class RunFolderError(ValueError):
    """The output folder cannot hold a run (a file, not writable, cannot be created)."""


def check_run_folder(path: Path) -> None:
    """The mistakes that show without touching anything: no name, a file in the way."""
    if str(path).strip() == "":
        raise RunFolderError("output folder: empty path (give a folder name)")
    for p in (path, *path.parents):
        if p.exists():
            if not p.is_dir():
                raise RunFolderError(f"{path}: output folder: {p} is a file, not a folder")
            break


def prepare_run_folder(path: Path) -> Path:
    """Create ``path`` if needed, check it takes files, and remove an earlier run's files."""
    check_run_folder(path)
    try:
        path.mkdir(parents=True, exist_ok=True)
        # Root passes every os.access test; only a real file says whether the folder takes one.
        with tempfile.NamedTemporaryFile(dir=path, prefix=".probe-", suffix=_TMP_SUFFIX):
            pass
    except OSError as exc:
        raise RunFolderError(f"{path}: output folder: cannot write there "
                             f"({exc.strerror or exc})") from None
    earlier = [path / name for name in RUN_FILES if (path / name).exists()]
    earlier += sorted(path.glob(f".*{_TMP_SUFFIX}*"))
    if earlier:
        log.warning("%s: removing the earlier run's %s", path, ", ".join(p.name for p in earlier))
    for p in earlier:
        try:
            p.unlink()
        except OSError as exc:
            raise RunFolderError(f"{p}: output folder: cannot remove the earlier run's file "
                                 f"({exc.strerror or exc})") from None
    return path


def _temporary(path: Path) -> Path:
    return path.with_name(f".{path.name}.{os.getpid()}{_TMP_SUFFIX}")


@contextlib.contextmanager
def atomic_path(path: Path) -> Iterator[Path]:
    """A temporary path with ``path``'s suffix (writers that pick the format by it), renamed to
    ``path`` when the block ends without an exception."""
    tmp = _temporary(path).with_name(_temporary(path).name + path.suffix)
    try:
        yield tmp
        os.replace(tmp, path)
    finally:
        with contextlib.suppress(FileNotFoundError):
            tmp.unlink()


def write_npz_atomic(path: Path, arrays: dict[str, np.ndarray]) -> None:
    with atomic_path(path) as tmp, tmp.open("wb") as f:
        np.savez_compressed(f, **arrays)


def write_text_atomic(path: Path, text: str) -> None:
    tmp = _temporary(path)
    try:
        tmp.write_text(text, encoding="utf-8")
        os.replace(tmp, path)
    finally:
        with contextlib.suppress(FileNotFoundError):
            tmp.unlink()


def write_parquet_atomic(path: Path, frame: pd.DataFrame) -> None:
    tmp = _temporary(path)
    try:
        frame.to_parquet(tmp, index=False)
        os.replace(tmp, path)
    finally:
        with contextlib.suppress(FileNotFoundError):
            tmp.unlink()
