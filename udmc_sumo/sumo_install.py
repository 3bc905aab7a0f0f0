"""Locate the SUMO installation (binaries and ``SUMO_HOME``).

The ``eclipse-sumo`` wheel ships SUMO inside the ``sumo`` Python package; a user who installed SUMO
by other means sets ``SUMO_HOME`` as usual. Both are honoured, the user's setting first.
"""

from __future__ import annotations

import logging
import os
import shutil
from functools import cache
from pathlib import Path

log = logging.getLogger(__name__)


class SumoNotFoundError(RuntimeError):
    """SUMO (or one of its programs) cannot be found on this machine."""


@cache
def sumo_home() -> Path:
    """Return SUMO_HOME, setting the environment variable from the installed wheel if unset."""
    env = os.environ.get("SUMO_HOME")
    if env and Path(env).is_dir():
        return Path(env)
    try:
        import sumo  # the eclipse-sumo wheel

        home = Path(sumo.SUMO_HOME)
    except (ImportError, AttributeError) as exc:
        raise SumoNotFoundError(
            "SUMO not found: install the 'eclipse-sumo' package or set SUMO_HOME"
        ) from exc
    os.environ["SUMO_HOME"] = str(home)
    log.debug("SUMO_HOME set to %s from the eclipse-sumo package", home)
    return home


@cache
def sumo_binary(name: str) -> Path:
    """Path of a SUMO program such as ``netconvert``, ``sumo`` or ``sumo-gui``."""
    home = sumo_home()
    for candidate in (home / "bin" / name, home / "bin" / f"{name}.exe"):
        if candidate.is_file() and os.access(candidate, os.X_OK):
            return candidate
    found = shutil.which(name)
    if found:
        return Path(found)
    raise SumoNotFoundError(f"SUMO program '{name}' not found under {home / 'bin'} or on PATH")
