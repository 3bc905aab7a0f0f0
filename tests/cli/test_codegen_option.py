"""``--codegen`` on the commands that run UDMC: it sets the OCP's build for the process and its
workers, and stays out of the driver's options (labels, trial keys)."""

from __future__ import annotations

import os

import pytest

from udmc_sumo.cli import _parser
from udmc_sumo.cli.driver_options import CODEGEN_CHOICES, apply_codegen, driver_options
from udmc_sumo.control import solver_cache
from udmc_sumo.control.ocp import OcpConfig


def test_choices_are_the_solver_cache_modes() -> None:
    assert CODEGEN_CHOICES == solver_cache.CODEGEN_MODES


@pytest.mark.parametrize("argv", [["run", "ml_acc", "--driver", "udmc"],
                                  ["sweep", "--out", "x"], ["compare", "--out", "x"],
                                  ["benchmark", "--out", "x", "--town", "Town03", "--routes", "1"]])
def test_codegen_sets_the_default_build(argv: list[str], monkeypatch: pytest.MonkeyPatch
                                        ) -> None:
    monkeypatch.delenv(solver_cache.CODEGEN_ENV, raising=False)
    args = _parser().parse_args([*argv, "--codegen", "off"])
    apply_codegen(args)
    assert os.environ[solver_cache.CODEGEN_ENV] == "off"
    assert OcpConfig().codegen == "off"


def test_without_codegen_the_environment_is_left_alone(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv(solver_cache.CODEGEN_ENV, "cached")
    args = _parser().parse_args(["run", "ml_acc", "--driver", "udmc"])
    apply_codegen(args)
    assert os.environ[solver_cache.CODEGEN_ENV] == "cached"
    assert "codegen" not in driver_options(args)
