"""OpenDRIVE -> SUMO network: the netconvert call and the cache of its results, keyed by content.

The cache key hashes the OpenDRIVE file's bytes, netconvert's version, its options and
``postprocess.POSTPROCESS_VERSION``: an unchanged input is converted once, a changed one again.
"""

from __future__ import annotations

import hashlib
import logging
import os
import subprocess
import tempfile
import xml.etree.ElementTree as ET
from functools import cache
from pathlib import Path

from udmc_sumo.maps.opendrive.postprocess import POSTPROCESS_VERSION, postprocess
from udmc_sumo.maps.opendrive.repair import repair_road_links
from udmc_sumo.resources import cache_dir as project_cache
from udmc_sumo.sumo_install import sumo_binary, sumo_home

log = logging.getLogger(__name__)

NETCONVERT_OPTIONS: tuple[str, ...] = (
    "--opendrive.import-all-lanes", "true",
    "--crossings.guess", "true",
    "--tls.guess", "true",
    "--output.original-names", "true",
    "--offset.disable-normalization", "true",
)
"""Options passed to netconvert besides the input and output files."""


class NetconvertError(RuntimeError):
    """netconvert failed; the message names the input file and netconvert's first error."""


def default_cache_dir() -> Path:
    """``$UDMC_SUMO_CACHE/networks`` if that variable is set, else ``~/.cache/udmc-sumo/networks``.

    ``UDMC_SUMO_CACHE`` names the project's cache root (its default being ``~/.cache/udmc-sumo``),
    so both give the same directory when the variable is unset.
    """
    return project_cache("networks")


@cache
def netconvert_version() -> str:
    """First line of ``netconvert --version`` (part of the cache key).

    Asking netconvert takes about 0.3 s, once per process; the answer is kept in the network
    cache beside the networks, under the binary's path, size and modification time, so another
    netconvert (or a reinstalled one) is asked again."""
    binary = sumo_binary("netconvert")
    memo = _version_memo(binary)
    if memo is not None and memo.is_file():
        known = memo.read_text().strip()
        if known:
            return known
    version = _ask_netconvert_version(binary)
    if memo is not None and version != "unknown":
        try:
            memo.parent.mkdir(parents=True, exist_ok=True)
            with tempfile.NamedTemporaryFile("w", dir=memo.parent, delete=False) as f:
                f.write(version + "\n")
            os.replace(f.name, memo)
        except OSError as exc:  # a read-only cache: ask again next time
            log.debug("netconvert version not stored (%s)", exc)
    return version


def _version_memo(binary: Path) -> Path | None:
    """Where ``binary``'s version is kept (``None``: it cannot be stat'ed)."""
    try:
        st = binary.stat()
    except OSError:
        return None
    stamp = hashlib.sha256(f"{binary.resolve()}\0{st.st_size}\0{st.st_mtime_ns}".encode())
    return default_cache_dir() / f".netconvert-version-{stamp.hexdigest()[:16]}"


def _ask_netconvert_version(binary: Path) -> str:
    proc = subprocess.run([str(binary), "--version"], capture_output=True,
                          text=True, check=False, env=_sumo_env())
    first = (proc.stdout or proc.stderr).strip().splitlines()
    return first[0] if first else "unknown"


def _sumo_env() -> dict[str, str]:
    # Without SUMO_HOME netconvert warns and falls back to built-in type maps; be explicit.
    env = dict(os.environ)
    env["SUMO_HOME"] = str(sumo_home())
    return env


def cache_key(content: bytes) -> str:
    """Hash of everything that determines the converted network."""
    h = hashlib.sha256()
    for part in (content, netconvert_version().encode(), "\0".join(NETCONVERT_OPTIONS).encode(),
                 str(POSTPROCESS_VERSION).encode()):
        h.update(len(part).to_bytes(8, "little"))
        h.update(part)
    return h.hexdigest()[:20]


def convert(xodr: Path, cache_dir: Path | None = None) -> Path:
    """Convert ``xodr`` to a post-processed ``.net.xml`` in ``cache_dir``; return its path.

    The file name carries a hash of the input's content, the netconvert version, the options and
    the post-processing version, so an unchanged input is converted once and a changed one again.
    The result appears atomically (written to a temporary file in the same directory, then
    renamed), so concurrent callers never read a partial file; two processes racing on the same
    input both convert and the last rename wins, with identical content.
    """
    xodr = Path(xodr)
    if not xodr.is_file():
        raise FileNotFoundError(f"OpenDRIVE file not found: {xodr}")
    content = xodr.read_bytes()
    cache_dir = default_cache_dir() if cache_dir is None else Path(cache_dir)
    out = cache_dir / f"{xodr.stem}-{cache_key(content)}.net.xml"
    if out.is_file():
        log.debug("network cache hit: %s", out)
        return out
    try:
        odr = ET.fromstring(content)
    except ET.ParseError as exc:
        raise NetconvertError(f"{xodr} is not an OpenDRIVE (XML) file: {exc}") from exc
    repairs = repair_road_links(odr)
    cache_dir.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory(prefix=".convert-", dir=cache_dir) as tmp_name:
        tmp = Path(tmp_name)
        # Convert the very bytes we hashed (or their repaired form), so a file edited meanwhile
        # cannot end up under this key.
        src = tmp / xodr.name
        if repairs:
            ET.ElementTree(odr).write(src, encoding="UTF-8", xml_declaration=True)
        else:
            src.write_bytes(content)
        raw = tmp / "raw.net.xml"
        _run_netconvert(src, raw, shown_name=str(xodr))
        final = tmp / "final.net.xml"
        stats = postprocess(raw, odr, final,
                            header_paths={str(src): str(xodr), str(raw): str(out)})
        os.replace(final, out)
    if repairs:
        log.info("%s: repaired %d one-sided road link(s): %s", xodr.name, len(repairs),
                 "; ".join(repairs))
    log.info("converted %s -> %s (%s)", xodr, out, stats)
    return out


def _run_netconvert(src: Path, dst: Path, shown_name: str) -> None:
    cmd = [str(sumo_binary("netconvert")), "--opendrive-files", str(src), *NETCONVERT_OPTIONS,
           "--output-file", str(dst)]
    log.debug("running %s", " ".join(cmd))
    try:
        proc = subprocess.run(cmd, capture_output=True, text=True, check=False, env=_sumo_env())
    except OSError as exc:
        raise NetconvertError(f"netconvert could not run on {shown_name}: {exc}") from exc
    lines = [ln.strip() for ln in (proc.stderr + "\n" + proc.stdout).splitlines() if ln.strip()]
    warnings = [ln for ln in lines if ln.startswith("Warning")]
    for ln in warnings:
        log.debug("netconvert: %s", ln)
    if warnings:
        log.info("netconvert: %d warning line(s) for %s (debug log has them)", len(warnings),
                 shown_name)
    if proc.returncode != 0 or not dst.is_file():
        errors = [ln for ln in lines if ln.startswith(("Error", "Quitting"))]
        first = (errors or [ln for ln in lines if not ln.startswith("Warning")] or lines
                 or [f"exit code {proc.returncode}"])[0]
        raise NetconvertError(f"netconvert failed on {shown_name}: {first}")
