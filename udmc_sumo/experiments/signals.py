"""SIGINT and SIGTERM during an episode: stop between two steps, keep what was done.

A handler that raises inside the closed loop is not enough: CasADi polls Python's signal handlers
during a solve (``PyErr_CheckSignals``) and turns the raised ``KeyboardInterrupt`` into a failed
solve, which the UDMC driver then survives by its fallback, so the interrupt is lost. Inside
``InterruptGuard.deferred()`` the handler therefore only records the signal; the closed loop looks
at ``requested`` between steps and ends the episode; the whole SUMO session is deferred, so that no
exception lands between two SUMO calls that belong together (stderr silenced and restored, the
simulation closed). Outside it (network conversion, route planning) and inside
``InterruptGuard.immediate()`` (the driver's reset, seconds of building the NLP) the handler
raises ``Interrupted`` at once, so ``with``/``finally`` clean-ups (temporary folders) run on
SIGTERM as they do on Ctrl-C.
"""

from __future__ import annotations

import contextlib
import signal
import threading
from collections.abc import Iterator
from dataclasses import dataclass
from types import FrameType
from typing import Any

SIGNALS = (signal.SIGINT, signal.SIGTERM)


class Interrupted(BaseException):
    """The run was ended by a signal; ``result`` holds what was written, if anything.

    A ``BaseException`` like ``KeyboardInterrupt``, so that ``except Exception`` blocks do not
    swallow it.
    """

    def __init__(self, signum: int, result: Any = None) -> None:
        super().__init__(signal.Signals(signum).name)
        self.signum = signum
        self.result = result

    @property
    def name(self) -> str:
        return signal.Signals(self.signum).name

    @property
    def exit_code(self) -> int:
        """The shell's convention: 128 + the signal number (130 SIGINT, 143 SIGTERM)."""
        return 128 + self.signum


@dataclass
class InterruptGuard:
    """The first SIGINT/SIGTERM received while installed, and whether to raise for it now."""

    signum: int | None = None
    _deferring: bool = False

    @property
    def requested(self) -> bool:
        return self.signum is not None

    def handle(self, signum: int, _frame: FrameType | None) -> None:
        if self.signum is None:
            self.signum = signum
        if not self._deferring:
            raise Interrupted(signum)

    def raise_if_requested(self) -> None:
        if self.signum is not None:
            raise Interrupted(self.signum)

    @contextlib.contextmanager
    def deferred(self) -> Iterator[None]:
        """Signals inside this block are only recorded (see the module docstring)."""
        previous, self._deferring = self._deferring, True
        try:
            yield
        finally:
            self._deferring = previous

    @contextlib.contextmanager
    def immediate(self) -> Iterator[None]:
        """Signals inside this block raise at once, also one received just before it: for long
        work inside a deferred block that leaves nothing half-done (building the NLP)."""
        previous, self._deferring = self._deferring, False
        try:
            self.raise_if_requested()
            yield
        finally:
            self._deferring = previous


@contextlib.contextmanager
def catch_interrupts() -> Iterator[InterruptGuard]:
    """Install the guard's handler for SIGINT and SIGTERM; the previous handlers come back after.

    Off the main thread Python cannot install handlers; the guard is then inert (never
    ``requested``) and signals keep their usual effect.
    """
    guard = InterruptGuard()
    if threading.current_thread() is not threading.main_thread():
        yield guard
        return
    previous = {s: signal.getsignal(s) for s in SIGNALS}
    for s in SIGNALS:
        signal.signal(s, guard.handle)
    try:
        yield guard
    finally:
        for s, handler in previous.items():
            # None: a handler installed outside Python; the default is the closest we can restore.
            signal.signal(s, signal.SIG_DFL if handler is None else handler)
