"""netconvert's version (part of the network cache key) is asked once per binary, then read
from the cache."""

from __future__ import annotations

from pathlib import Path

import pytest

from udmc_sumo.maps.opendrive import convert


def test_the_version_is_asked_once_and_then_read(tmp_path: Path,
                                                 monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("UDMC_SUMO_CACHE", str(tmp_path))
    asked: list[Path] = []

    def ask(binary: Path) -> str:
        asked.append(binary)
        return "Eclipse SUMO netconvert Version 9.9.9"

    monkeypatch.setattr(convert, "_ask_netconvert_version", ask)
    first = convert.netconvert_version.__wrapped__()
    second = convert.netconvert_version.__wrapped__()
    assert first == second == "Eclipse SUMO netconvert Version 9.9.9"
    assert len(asked) == 1
    memos = list((tmp_path / "networks").glob(".netconvert-version-*"))
    assert len(memos) == 1
    memos[0].write_text("")  # an empty record is asked again
    assert convert.netconvert_version.__wrapped__() == first and len(asked) == 2


def test_an_unknown_version_is_not_kept(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("UDMC_SUMO_CACHE", str(tmp_path))
    monkeypatch.setattr(convert, "_ask_netconvert_version", lambda binary: "unknown")
    assert convert.netconvert_version.__wrapped__() == "unknown"
    assert not list(tmp_path.glob("networks/.netconvert-version-*"))
