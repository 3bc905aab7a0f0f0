"""The OCP's solvers compiled to C once per configuration and kept on disk.

CasADi generates the C code of the NLP's functions and their derivatives (``jit``), a C compiler
builds it, and the solvers are serialized with the binary embedded (``jit_serialize="embed"``), so
a later process loads them in a tenth of a second instead of building the NLP and compiling it
again. The compiled functions evaluate the same expression graph in the same order as CasADi's
interpreter (no fused multiply-add: ``-ffp-contract=off``), so a compiled solve gives the
interpreted one's numbers.

The key hashes everything that determines the NLP and its solvers: the OCP, vehicle and rules
configurations, the control period, CasADi's version and the source of the modules the NLP is
built from (``control/`` and ``vehicle.py``), so an edited cost term never meets a stale build.
The cache lives in ``$UDMC_SUMO_CACHE/solvers`` (default ``~/.cache/udmc-sumo/solvers``), one
folder per key, written under a temporary name and renamed. Processes that need the same missing
build (a sweep's workers) take turns on a lock file: one compiles, the others then load it.

``OcpConfig.codegen``'s default is ``$UDMC_SUMO_CODEGEN``, else ``build``: compiling costs 45 s
of CPU once per configuration (and after each edit of ``control/``; 83 s of wall time on a busy
2-core machine: the fatrop solver 28 s, the IPOPT retry 44 s, the term evaluator 7 s), and every
later episode then solves in half the time (``ml_acc``: 2.5 -> 1.2 ms a solve, 1.4 s an
episode). That repays itself after some 30 to 60 episodes: a sweep or a route benchmark, or a
user's second day; ``udmc-sumo run/sweep/compare/benchmark --codegen`` set it for a command.
"""

from __future__ import annotations

import contextlib
import fcntl
import hashlib
import logging
import os
import shutil
import tempfile
import time
from collections.abc import Callable, Iterable, Iterator
from dataclasses import dataclass
from functools import cache
from pathlib import Path
from typing import Any

import casadi as ca

from udmc_sumo.resources import cache_dir as project_cache

log = logging.getLogger(__name__)

CODEGEN_MODES = ("off", "cached", "build")
"""``off``: the interpreted build; ``cached``: the compiled build when the cache holds it, else
the interpreted one; ``build``: compile what the cache lacks (tens of seconds, once)."""
CODEGEN_ENV = "UDMC_SUMO_CODEGEN"
"""Environment variable holding the default of ``OcpConfig.codegen`` (one of
``CODEGEN_MODES``), read when an ``OcpConfig`` is made; inherited by worker processes."""
DEFAULT_CODEGEN = "build"
COMPILERS = ("gcc", "cc", "clang")
"""C compilers tried, in this order."""
COMPILER_FLAGS = ("-O1", "-ffp-contract=off")
"""At -O1 the ``ml_acc`` NLPs solved in a fifth of the interpreted time, after about 30 s of
compiling per solver. -O2 and -O3 compiled the fatrop solver in 76 and 90 s (-O1: 35 s) and
solved sig_inter's NLPs no faster (p50 1.12 and 1.09 ms, -O1 1.02 ms), to the same bits."""
KEEP_BUILDS = 16
"""Compiled builds kept in the cache (about 30 MB each with the retry), the newest."""
_FILES = ("solver", "retry", "terms")
_SOURCE_ROOT = Path(__file__).resolve().parents[1]


class LazyFunction:
    """A serialized Function read on its first call: the IPOPT retry is needed in a few
    episodes only, and reading it is a third of a cached start-up. Unreadable, it is replaced
    by ``fallback()`` (logged)."""

    def __init__(self, path: Path, fallback: Callable[[], ca.Function]) -> None:
        self.path, self._fallback = path, fallback
        self._function: ca.Function | None = None

    def function(self) -> ca.Function:
        if self._function is None:
            try:
                self._function = ca.Function.load(str(self.path))
            except RuntimeError as exc:
                log.warning("solver cache %s unreadable (%s): building it anew", self.path, exc)
                self._function = self._fallback()
        return self._function

    def __call__(self, *args: Any, **kwargs: Any) -> Any:
        return self.function()(*args, **kwargs)

    def stats(self) -> dict[str, Any]:
        return self.function().stats()


@dataclass(frozen=True)
class SolverSet:
    """The functions an OCP solves and evaluates with."""

    solver: ca.Function
    retry: ca.Function | LazyFunction | None
    """IPOPT after a failed fatrop solve (``None``: no retry)."""
    terms: ca.Function
    """Each cost term summed over the horizon, of ``(w, p)``."""
    compiled: bool


def default_codegen() -> str:
    """``$UDMC_SUMO_CODEGEN`` when set (checked), else ``DEFAULT_CODEGEN``."""
    mode = os.environ.get(CODEGEN_ENV, "").strip() or DEFAULT_CODEGEN
    if mode not in CODEGEN_MODES:
        raise ValueError(f"${CODEGEN_ENV} must be one of {', '.join(CODEGEN_MODES)}, "
                         f"got {mode!r}")
    return mode


def cache_dir() -> Path:
    """``$UDMC_SUMO_CACHE/solvers``, else ``~/.cache/udmc-sumo/solvers``."""
    return project_cache("solvers")


@cache
def _source_digest() -> bytes:
    """Hash of the source the NLP is built from (read once per process)."""
    h = hashlib.sha256()
    files = [*sorted((_SOURCE_ROOT / "control").rglob("*.py")), _SOURCE_ROOT / "vehicle.py"]
    for f in files:
        h.update(str(f.relative_to(_SOURCE_ROOT)).encode() + b"\0" + f.read_bytes())
    return h.digest()


def cache_key(identity: Iterable[str]) -> str:
    """Key of the NLP described by ``identity`` (the reprs of its configurations)."""
    h = hashlib.sha256()
    for part in (*identity, ca.__version__, _source_digest().hex(), " ".join(COMPILER_FLAGS)):
        data = part.encode()
        h.update(len(data).to_bytes(8, "little"))
        h.update(data)
    return h.hexdigest()[:20]


@cache
def find_compiler() -> str | None:
    """The first C compiler of ``COMPILERS`` on the PATH, or ``None``."""
    return next((c for c in COMPILERS if shutil.which(c)), None)


def jit_options(compiler: str, directory: Path) -> dict[str, Any]:
    """Function options that compile with ``compiler`` in ``directory`` and embed the binary."""
    # The caller removes ``directory``; CasADi's own clean-up would run after that and warn.
    return {"jit": True, "compiler": "shell", "jit_serialize": "embed", "jit_cleanup": False,
            "jit_options": {"compiler": compiler, "flags": list(COMPILER_FLAGS),
                            "directory": str(directory), "cleanup": False, "verbose": False}}


def obtain(key: str, mode: str, make: Callable[[dict[str, Any]], SolverSet],
           retry_fallback: Callable[[], ca.Function]) -> SolverSet:
    """The solvers of ``key`` as ``mode`` (one of ``CODEGEN_MODES``) asks: read from the cache,
    compiled into it (``build``; one process at a time per key) or ``make({})``, interpreted."""
    if mode == "off":
        return make({})
    cached = load(key, retry_fallback)
    if cached is not None:
        return cached
    if mode != "build" or find_compiler() is None:
        return build(key, make, with_compiler=mode == "build")
    with _key_lock(key):
        # Another process may have compiled it while this one waited for the lock.
        return load(key, retry_fallback) or build(key, make, with_compiler=True)


@contextlib.contextmanager
def _key_lock(key: str) -> Iterator[None]:
    """An exclusive lock on ``key``'s build, across processes (released when it closes)."""
    base = cache_dir()
    base.mkdir(parents=True, exist_ok=True)
    with open(base / f".{key}.lock", "w") as handle:
        fcntl.flock(handle, fcntl.LOCK_EX)
        try:
            yield
        finally:
            fcntl.flock(handle, fcntl.LOCK_UN)


def build(key: str, make: Callable[[dict[str, Any]], SolverSet], with_compiler: bool
          ) -> SolverSet:
    """``make(jit_options)`` compiled and saved under ``key`` when ``with_compiler``, else (or
    when no C compiler is found, or compiling fails: logged) ``make({})``, interpreted."""
    compiler = find_compiler() if with_compiler else None
    if with_compiler and compiler is None:
        log.warning("no C compiler (%s) found: the OCP's functions stay interpreted",
                    ", ".join(COMPILERS))
    if compiler is not None:
        with tempfile.TemporaryDirectory(prefix="udmc-jit-") as tmp:
            try:
                t0 = time.perf_counter()
                log.warning("compiling the OCP's solvers with %s into %s (once per "
                            "configuration, about a minute; --codegen off or cached skips it)",
                            compiler, cache_dir())
                # CasADi writes some of its generated sources to the working directory.
                with contextlib.chdir(tmp):
                    solvers = make(jit_options(compiler, Path(tmp)))
                save(key, solvers)
                log.warning("OCP compiled in %.0f s and cached (%s)",
                            time.perf_counter() - t0, key)
                return solvers
            except RuntimeError as exc:  # the compiler failed: the interpreter still works
                log.warning("compiling the OCP failed (%s): its functions stay interpreted", exc)
    return make({})


def load(key: str, retry_fallback: Callable[[], ca.Function],
         root: Path | None = None) -> SolverSet | None:
    """The compiled solvers of ``key``, or ``None`` when the cache lacks (or cannot read) them;
    the retry is read when first used (``retry_fallback`` builds it if it cannot be)."""
    folder = (root or cache_dir()) / key
    if not all((folder / f"{name}.casadi").is_file() for name in ("solver", "terms")):
        return None
    try:
        solver = ca.Function.load(str(folder / "solver.casadi"))
        terms = ca.Function.load(str(folder / "terms.casadi"))
    except RuntimeError as exc:  # truncated or from another build of CasADi
        log.warning("solver cache %s unreadable (%s): building anew", folder, exc)
        return None
    retry_file = folder / "retry.casadi"
    retry = LazyFunction(retry_file, retry_fallback) if retry_file.is_file() else None
    log.debug("solver cache hit: %s", folder)
    return SolverSet(solver, retry, terms, compiled=True)


def save(key: str, solvers: SolverSet, root: Path | None = None) -> None:
    """Store compiled ``solvers`` under ``key``; a concurrent writer of the same key wins."""
    base = root or cache_dir()
    base.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix=f".{key}-", dir=base))
    try:
        for name in _FILES:
            f = getattr(solvers, name)
            if f is not None:
                f.save(str(tmp / f"{name}.casadi"))
        try:
            tmp.rename(base / key)
        except OSError:  # another process stored the same build first
            log.debug("solver cache %s written meanwhile by another process", base / key)
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    _evict(base, keep=KEEP_BUILDS)


def _evict(base: Path, keep: int) -> None:
    """Remove all but the ``keep`` newest builds (each edit of ``control/`` makes a new one).

    A process still using an evicted build has it in memory; only its not yet read retry is
    then rebuilt interpreted (``LazyFunction``)."""
    builds = sorted((d for d in base.iterdir() if d.is_dir() and not d.name.startswith(".")),
                    key=lambda d: d.stat().st_mtime, reverse=True)
    for old in builds[keep:]:
        shutil.rmtree(old, ignore_errors=True)
        (base / f".{old.name}.lock").unlink(missing_ok=True)
