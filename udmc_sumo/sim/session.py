"""Start, step and close one SUMO run: the only module that chooses between libsumo and traci.

libsumo (in-process, fast) is the default. ``gui=True`` runs the same simulation through traci and
``sumo-gui``, which needs a display. libsumo holds one simulation per process, so does this class.
"""

from __future__ import annotations

import contextlib
import logging
import os
import sys
import tempfile
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path
from types import ModuleType
from typing import Any
from xml.sax.saxutils import escape

from udmc_sumo.checks import check_positive, check_range
from udmc_sumo.sumo_install import sumo_binary, sumo_home

log = logging.getLogger(__name__)

_ACTIVE: SumoSession | None = None


class SumoStartError(RuntimeError):
    """SUMO could not be started (no display for the GUI, bad network, second simulation...)."""


HARNESS_OPTIONS = frozenset((
    "--net-file", "--step-length", "--seed", "--collision.check-junctions", "--collision.action",
    "--collision.mingap-factor", "--time-to-teleport", "--time-to-teleport.remove",
    "--additional-files", "--pedestrian.model", "--no-step-log",
    "--duration-log.disable", "--log", "--no-warnings", "--start", "--quit-on-end", "--delay",
    "--configuration-file", "--remote-port"))
"""SUMO options the session sets itself (or that would replace them all: a configuration file,
a TraCI port); ``extra_args`` may not repeat them."""
_ALIASES = {"-n": "--net-file", "-a": "--additional-files", "-l": "--log", "--log-file": "--log",
            "-W": "--no-warnings", "-c": "--configuration-file", "-S": "--start",
            "-Q": "--quit-on-end", "-D": "--delay"}


def clashing_options(args: tuple[str, ...] | list[str]) -> list[str]:
    """The options among ``args`` that the session sets itself, as written."""
    out = []
    for arg in args:
        name = arg.split("=", 1)[0]
        if name.startswith("-") and _ALIASES.get(name, name) in HARNESS_OPTIONS:
            out.append(arg)
    return out


def _check_type(obj: Any, name: str, types: type | tuple[type, ...], what: str) -> None:
    value = getattr(obj, name)
    if not isinstance(value, types):
        raise ValueError(f"{type(obj).__name__}.{name} must be {what}, got {value!r}")


def _check_strings(obj: Any, name: str) -> None:
    value = getattr(obj, name)
    if not isinstance(value, tuple) or not all(isinstance(a, str) for a in value):
        raise ValueError(f"{type(obj).__name__}.{name} must be a tuple of strings, got {value!r}")


@dataclass(frozen=True)
class SessionConfig:
    net_file: Path
    """SUMO network (``.net.xml``) to simulate."""
    step_length: float = 0.05
    """Simulation step [s], in (0, 1]; the paper's Ts."""
    seed: int = 0
    """SUMO's random seed (an integer >= 0; the traffic's generator takes the same)."""
    gui: bool = False
    """Run ``sumo-gui`` through traci instead of libsumo (needs a display)."""
    log_file: Path | None = None
    """SUMO's own messages (warnings, collisions) go here; else they are discarded."""
    jam_removal_time: float = 120.0
    """[s] a background vehicle that has stood this long at the head of its queue is taken to
    be in a gridlock and removed by SUMO (``--time-to-teleport`` with ``.remove``); 0 turns jam
    handling off. Longer than any built-in scenario's duration (at most 90 s), so their cars
    waiting at a held red are never removed, and shorter than the benchmark's 180 s "blocked"
    rule, so a deadlock ahead of the ego clears before the ego's route would be ended. The ego
    itself is exempt: see ``jam_exempt_types``."""
    jam_exempt_types: tuple[str, ...] = ("ego_type",)
    """Vehicle types that jam handling never removes, by default the ego's (``sim.ego.EGO_TYPE``):
    SUMO would otherwise remove an ego that waits at a long red, however it is driven. The
    session declares them before the start with SUMO's ``timeToTeleport="-1"``; whoever adds
    such a type later sets its attributes on the declared type instead of creating it."""
    additional_files: tuple[Path, ...] = field(default_factory=tuple)
    """The user's SUMO additional files (vehicle types, detectors), loaded after the
    session's own; ``--additional-files`` itself is the session's option."""
    extra_args: tuple[str, ...] = field(default_factory=tuple)
    """Further SUMO command-line arguments, appended after the project's own."""

    def __post_init__(self) -> None:
        _check_type(self, "net_file", Path, "a pathlib.Path")
        check_positive(self, ("step_length",))
        check_range(self, "step_length", high=1.0)
        check_range(self, "seed", 0, integer=True)
        check_range(self, "jam_removal_time", 0.0)
        _check_type(self, "gui", bool, "True or False")
        _check_type(self, "log_file", (Path, type(None)), "a pathlib.Path or None")
        _check_strings(self, "jam_exempt_types")
        _check_strings(self, "extra_args")
        if not isinstance(self.additional_files, tuple) or not all(
                isinstance(f, Path) for f in self.additional_files):
            raise ValueError("SessionConfig.additional_files must be a tuple of pathlib.Path, "
                             f"got {self.additional_files!r}")
        clash = clashing_options(self.extra_args)
        if clash:
            raise ValueError(f"SessionConfig.extra_args: {', '.join(clash)} set by the session "
                             "itself (the closed loop depends on them)")

    def _jam_args(self) -> list[str]:
        """SUMO's gridlock handling: remove, never teleport, so no car reappears elsewhere."""
        if self.jam_removal_time == 0.0:
            return ["--time-to-teleport", "-1"]
        return ["--time-to-teleport", f"{self.jam_removal_time:g}",
                "--time-to-teleport.remove", "true"]

    def exempt_types_xml(self) -> str | None:
        """The additional file that declares ``jam_exempt_types``, or None if there is none."""
        if self.jam_removal_time == 0.0 or not self.jam_exempt_types:
            return None
        types = "".join(f'    <vType id="{escape(t)}" timeToTeleport="-1"/>\n'
                        for t in self.jam_exempt_types)
        return f"<additional>\n{types}</additional>\n"

    def sumo_args(self, additional: Path | None = None) -> list[str]:
        """SUMO's command line; ``additional`` is the written ``exempt_types_xml()``."""
        args = [
            "-n", str(self.net_file),
            "--step-length", f"{self.step_length:g}",
            "--seed", str(self.seed),
            # Every contact counts: junctions are checked too, nobody is teleported or removed
            # for a collision, and only physical overlap (not a min-gap violation) is one.
            "--collision.check-junctions", "true",
            "--collision.action", "warn",
            "--collision.mingap-factor", "0",
            *self._jam_args(),
            "--pedestrian.model", "striping",
            "--no-step-log", "true",
            "--duration-log.disable", "true",
        ]
        files = ([] if additional is None else [additional]) + list(self.additional_files)
        if files:
            args += ["--additional-files", ",".join(str(f) for f in files)]
        if self.log_file is not None:
            args += ["--log", str(self.log_file)]
        else:
            args += ["--no-warnings", "true"]
        if self.gui:
            args += ["--start", "true", "--quit-on-end", "true", "--delay", "50"]
        return args + list(self.extra_args)


def display_available() -> tuple[bool, str]:
    """Whether a GUI can open here, and if not, why."""
    if sys.platform.startswith("linux") and not (
        os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY")
    ):
        return False, "no display (DISPLAY is not set); run on a desktop or under xvfb-run"
    return True, ""


class SumoSession:
    """One running simulation. Use as a context manager; ``api`` is libsumo or traci."""

    def __init__(self, config: SessionConfig) -> None:
        self.config = config
        self.api: Any = None
        self.step_count = 0
        self._null_fd: int | None = None
        self._saved_fd: int | None = None
        self._additional: Path | None = None

    @property
    def constants(self) -> ModuleType:
        return self.api.constants

    @property
    def time(self) -> float:
        """Simulation time [s] as integer steps times the step length (no float drift)."""
        return self.step_count * self.config.step_length

    def start(self) -> SumoSession:
        global _ACTIVE
        if _ACTIVE is not None:
            raise SumoStartError("a SUMO simulation is already running in this process "
                                 "(libsumo allows one; run episodes in separate processes)")
        sumo_home()  # sets SUMO_HOME for SUMO's own tools when the wheel provides it
        if self.config.gui:
            ok, why = display_available()
            if not ok:
                raise SumoStartError(f"--gui: {why}")
        self._additional = self._write_additional()
        if self.config.gui:
            import traci

            self.api = traci
            cmd = [str(sumo_binary("sumo-gui")), *self.config.sumo_args(self._additional)]
        else:
            import libsumo

            self.api = libsumo
            cmd = [str(sumo_binary("sumo")), *self.config.sumo_args(self._additional)]
        log.debug("starting %s", " ".join(cmd))
        try:
            self.api.start(cmd)
        except Exception as exc:  # libsumo raises its own TraCIException / FatalTraCIError
            self._remove_additional()
            raise SumoStartError(f"SUMO failed to start on {self.config.net_file}: {exc}") from exc
        _ACTIVE = self
        self.step_count = 0
        if self.config.log_file is not None and not self.config.gui:
            # In-process SUMO writes its warnings to this process's stderr as well as to the
            # log file; keep them in the file only, so progress and errors stay readable.
            self._null_fd = os.open(os.devnull, os.O_WRONLY)
            self._saved_fd = os.dup(2)
        return self

    def _write_additional(self) -> Path | None:
        text = self.config.exempt_types_xml()
        if text is None:
            return None
        fd, name = tempfile.mkstemp(prefix="udmc_sumo_types_", suffix=".add.xml")
        with os.fdopen(fd, "w", encoding="utf-8") as f:
            f.write(text)
        return Path(name)

    def _remove_additional(self) -> None:
        if self._additional is not None:
            self._additional.unlink(missing_ok=True)
            self._additional = None

    @contextlib.contextmanager
    def quiet(self) -> Iterator[None]:
        """SUMO's console messages (already in the log file) are dropped inside this block."""
        if self._null_fd is None or self._saved_fd is None:
            yield
            return
        sys.stderr.flush()
        os.dup2(self._null_fd, 2)
        try:
            yield
        finally:
            os.dup2(self._saved_fd, 2)

    def step(self) -> None:
        with self.quiet():
            self.api.simulationStep()
        self.step_count += 1

    def close(self) -> None:
        global _ACTIVE
        if _ACTIVE is self:
            try:
                with self.quiet():
                    self.api.close()
            except Exception as exc:  # closing a crashed simulation must not mask the crash
                log.warning("closing SUMO failed: %s", exc)
            _ACTIVE = None
        self._remove_additional()
        for fd in (self._null_fd, self._saved_fd):
            if fd is not None:
                os.close(fd)
        self._null_fd = self._saved_fd = None

    def __enter__(self) -> SumoSession:
        return self.start()

    def __exit__(self, *exc: object) -> None:
        self.close()
