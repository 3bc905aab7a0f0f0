"""Where built-in networks and scenarios live, in a source checkout and in an installed wheel."""

from __future__ import annotations

import os
from pathlib import Path

_PACKAGE = Path(__file__).resolve().parent
_CHECKOUT = _PACKAGE.parent


def builtin_dir(kind: str) -> Path:
    """Folder of built-in ``networks`` or ``scenarios``.

    A wheel carries them under ``udmc_sumo/_data/``; a source checkout (editable install, tests)
    has them at the top level of the repository.
    """
    for candidate in (_PACKAGE / "_data" / kind, _CHECKOUT / kind):
        if candidate.is_dir():
            return candidate
    raise FileNotFoundError(f"built-in {kind} folder not found (package installed incompletely?)")


def data_dirs() -> list[Path]:
    """Folders searched for external map data such as ``carla/Town03.xodr``.

    ``UDMC_SUMO_DATA`` (``os.pathsep``-separated) first, then ``../shared/data`` beside a checkout.
    """
    dirs = [Path(p) for p in os.environ.get("UDMC_SUMO_DATA", "").split(os.pathsep) if p]
    dirs.append(_CHECKOUT.parent / "shared" / "data")
    return [d for d in dirs if d.is_dir()]


def cache_dir(kind: str) -> Path:
    """The project's cache folder for ``kind`` (``networks``, ``solvers``, ``prediction``):
    under ``$UDMC_SUMO_CACHE`` if that variable is set, else under ``~/.cache/udmc-sumo``."""
    root = os.environ.get("UDMC_SUMO_CACHE")
    base = Path(root).expanduser() if root else Path.home() / ".cache" / "udmc-sumo"
    return base / kind
