"""The OCP compiled to C and cached on disk: same numbers as interpreted, a key per NLP, a
logged fallback without a compiler, an unreadable cache rebuilt."""

from __future__ import annotations

import logging
import os
import subprocess
import sys
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from udmc_sumo.control import solver_cache
from udmc_sumo.control.ocp import OcpConfig, UdmcOcp
from udmc_sumo.control.rules.switches import RulesConfig
from udmc_sumo.vehicle import VehicleParams

DT = 0.05
# A small NLP (two steps, one vehicle slot, no retry) compiles in seconds.
SMALL = OcpConfig(horizon=2, max_vehicles=1, max_pedestrians=0, line_slots=2,
                  ipopt_retry=False)


def _ocp(config: OcpConfig = SMALL, **changes: object) -> UdmcOcp:
    return UdmcOcp(replace(config, **changes), VehicleParams(), RulesConfig(), DT)


def _solve(ocp: UdmcOcp):
    x0 = np.array([0.0, -1.5, 0.05, 8.0, 0.0, 0.0])
    vals = ocp.neutral_values(x0)
    vals["ref"] = np.c_[x0[0] + 0.5 * np.arange(1, 3), np.full(2, -1.75), np.zeros(2),
                        np.full(2, 10.0)]
    vals["veh"][0] = np.tile([15.0, -1.75, 0.0], 2)
    vals["veh_shape"][0, 0] = 1.0
    return ocp.solve(ocp.layout.pack(vals), np.tile(x0, (3, 1)), np.zeros((2, 2)), 11.0)


@pytest.fixture()
def cache(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> Path:
    monkeypatch.setenv("UDMC_SUMO_CACHE", str(tmp_path))
    return tmp_path / "solvers"


def test_key_names_the_nlp_not_how_it_is_built() -> None:
    a, b = _ocp(codegen="off"), _ocp(codegen="cached")
    key = solver_cache.cache_key
    assert key(a._identity()) == key(b._identity())
    assert key(a._identity()) != key(_ocp(q_lat=3.0, codegen="off")._identity())
    assert key(a._identity()) != key(UdmcOcp(SMALL, VehicleParams(), RulesConfig(),
                                             0.1)._identity())
    assert key(a._identity()) != key(UdmcOcp(SMALL, VehicleParams(), RulesConfig.paper(),
                                             DT)._identity())


@pytest.mark.slow  # compiles C code
@pytest.mark.skipif(solver_cache.find_compiler() is None, reason="no C compiler")
def test_compiled_build_is_cached_and_solves_as_the_interpreted_one(
        cache: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    cwd = tmp_path / "cwd"
    cwd.mkdir()
    monkeypatch.chdir(cwd)
    interpreted = _ocp(codegen="off")
    assert not interpreted.compiled
    assert not _ocp(codegen="cached").compiled  # nothing cached yet: interpreted
    built = _ocp(codegen="build")
    assert built.compiled
    assert len([d for d in cache.iterdir() if d.is_dir()]) == 1  # and its lock file
    assert not list(cwd.iterdir())  # CasADi's generated sources stayed in the build folder
    loaded = _ocp(codegen="cached")
    assert loaded.compiled
    want = _solve(interpreted)
    for ocp in (built, loaded):
        got = _solve(ocp)
        assert got.success and want.success
        np.testing.assert_allclose(got.u, want.u, rtol=0, atol=1e-12)
        np.testing.assert_allclose(got.x, want.x, rtol=0, atol=1e-12)
        assert got.terms == pytest.approx(want.terms, abs=1e-9)


def test_without_a_compiler_the_build_stays_interpreted_and_says_so(
        cache: Path, monkeypatch: pytest.MonkeyPatch, caplog: pytest.LogCaptureFixture) -> None:
    monkeypatch.setattr(solver_cache, "find_compiler", lambda: None)
    with caplog.at_level(logging.WARNING):
        ocp = _ocp(codegen="build")
    assert not ocp.compiled
    assert "no C compiler" in caplog.text
    assert not cache.exists() or not list(cache.iterdir())
    assert _solve(ocp).success


def test_an_unreadable_cache_entry_is_rebuilt(cache: Path,
                                              caplog: pytest.LogCaptureFixture) -> None:
    key = solver_cache.cache_key(_ocp(codegen="off")._identity())
    (cache / key).mkdir(parents=True)
    (cache / key / "solver.casadi").write_bytes(b"not a serialized function")
    (cache / key / "terms.casadi").write_bytes(b"nor this")
    with caplog.at_level(logging.WARNING):
        ocp = _ocp(codegen="cached")
    assert not ocp.compiled
    assert "unreadable" in caplog.text
    assert _solve(ocp).success


def test_codegen_mode_is_checked() -> None:
    with pytest.raises(ValueError, match="codegen"):
        OcpConfig(codegen="always")


@pytest.mark.slow  # compiles C code
@pytest.mark.skipif(solver_cache.find_compiler() is None, reason="no C compiler")
def test_the_retry_is_read_on_first_use_and_rebuilt_when_unreadable(
        cache: Path, caplog: pytest.LogCaptureFixture) -> None:
    config = replace(SMALL, ipopt_retry=True)
    _ocp(config, codegen="build")
    loaded = _ocp(config, codegen="cached")
    retry = loaded._retry
    assert isinstance(retry, solver_cache.LazyFunction)
    assert retry._function is None  # not read at start-up
    retry.path.write_bytes(b"truncated")
    with caplog.at_level(logging.WARNING):
        function = retry.function()
    assert "unreadable" in caplog.text
    assert function.name() == "udmc_retry"
    assert _solve(loaded).success


def test_only_the_newest_builds_are_kept(tmp_path: Path) -> None:
    for i in range(solver_cache.KEEP_BUILDS + 3):
        d = tmp_path / f"key{i:02d}"
        d.mkdir()
        os.utime(d, (1000 + i, 1000 + i))
    solver_cache._evict(tmp_path, solver_cache.KEEP_BUILDS)
    kept = sorted(d.name for d in tmp_path.iterdir())
    assert kept == [f"key{i:02d}" for i in range(3, solver_cache.KEEP_BUILDS + 3)]


def test_the_default_build_comes_from_the_environment(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv(solver_cache.CODEGEN_ENV, "off")
    assert OcpConfig().codegen == "off"
    monkeypatch.delenv(solver_cache.CODEGEN_ENV)
    assert OcpConfig().codegen == solver_cache.DEFAULT_CODEGEN == "build"
    monkeypatch.setenv(solver_cache.CODEGEN_ENV, "sometimes")
    with pytest.raises(ValueError, match=solver_cache.CODEGEN_ENV):
        OcpConfig()


@pytest.mark.slow  # compiles C code
@pytest.mark.skipif(solver_cache.find_compiler() is None, reason="no C compiler")
def test_a_build_waits_for_another_process_compiling_the_same_key(cache: Path) -> None:
    key = solver_cache.cache_key(_ocp(codegen="off")._identity())
    script = ("import sys; sys.path.insert(0, sys.argv[1]); "
              "from tests.control.test_solver_cache import _ocp; "
              "print(_ocp(codegen='build').compiled)")
    root = str(Path(__file__).resolve().parents[2])
    env = {**os.environ, "UDMC_SUMO_CACHE": str(cache.parent)}
    procs = [subprocess.Popen([sys.executable, "-c", script, root], env=env, cwd=cache.parent,
                              stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
             for _ in range(2)]
    outputs = [p.communicate(timeout=600) for p in procs]
    assert [out.strip() for out, _ in outputs] == ["True", "True"]
    compiles = sum(err.count("compiling the OCP") for _, err in outputs)
    assert compiles == 1, [err for _, err in outputs]
    assert [d.name for d in cache.iterdir() if d.is_dir()] == [key]
