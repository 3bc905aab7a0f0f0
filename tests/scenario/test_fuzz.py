"""Property-based: arbitrary TOML trees and values never give a traceback, only a Scenario or a
one-line ScenarioError naming the file; odd CLI arguments are exit 2 (issue 10)."""

from __future__ import annotations

import copy
import json
import math
import tempfile
from pathlib import Path
from typing import Any

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from udmc_sumo import cli
from udmc_sumo.scenario import Scenario, ScenarioError, load_scenario

GOOD: dict[str, Any] = {
    "name": "t", "network": "ml_acc", "target_speed_kmh": 36, "duration_s": 20,
    "ego": {"start": [10.0, -1.75], "goal": [200.0, -1.75]},
    "vehicles": [{"id": "a", "start": [60.0, -1.75], "goal": [300.0, -1.75], "speed_kmh": 20}],
    "pedestrians": [{"id": "p", "start": [5.0, 3.0], "goal": [10.0, 3.0]}],
    "traffic": {"count": 3, "spawn_distance_m": [10, 150]},
    "lights": [{"junction": "ego", "phases": [["red", 4.5], ["green", 60]]}],
}


def toml_value(v: Any) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        return "nan" if math.isnan(v) else ("inf" if v > 0 else "-inf") if math.isinf(v) \
            else repr(v)
    if isinstance(v, str):
        return json.dumps(v)  # a JSON string with \\uXXXX escapes is a TOML basic string
    if isinstance(v, list):
        return "[" + ", ".join(toml_value(x) for x in v) + "]"
    return "{" + ", ".join(f"{json.dumps(k)} = {toml_value(x)}" for k, x in v.items()) + "}"


def to_toml(tree: dict[str, Any]) -> str:
    return "\n".join(f"{json.dumps(k)} = {toml_value(v)}" for k, v in tree.items()) + "\n"


SCALARS = (st.integers(min_value=-2**63, max_value=2**63 - 1) | st.floats()
           | st.text(max_size=20) | st.booleans())
VALUES = st.recursive(SCALARS, lambda inner: st.lists(inner, max_size=4)
                      | st.dictionaries(st.text(max_size=8), inner, max_size=4), max_leaves=12)


def paths(tree: Any, prefix: tuple = ()) -> list[tuple]:
    out = [prefix] if prefix else []
    items = tree.items() if isinstance(tree, dict) else enumerate(tree) \
        if isinstance(tree, list) else ()
    for k, v in items:
        out += paths(v, (*prefix, k))
    return out


@st.composite
def mutated(draw: st.DrawFn) -> dict[str, Any]:
    tree = copy.deepcopy(GOOD)
    for _ in range(draw(st.integers(1, 3))):
        path = draw(st.sampled_from(paths(tree)))
        parent = tree
        for k in path[:-1]:
            parent = parent[k]
        action = draw(st.sampled_from(["replace", "delete", "add"]))
        if action == "delete":
            del parent[path[-1]]
        elif action == "add" and isinstance(parent, dict):
            parent[draw(st.text(max_size=8))] = draw(VALUES)
        else:
            parent[path[-1]] = draw(VALUES)
        if not paths(tree):
            break
    return tree


def check_one_line_or_scenario(path: Path) -> None:
    try:
        assert isinstance(load_scenario(path), Scenario)
    except ScenarioError as exc:
        message = str(exc)
        assert len(message.splitlines()) == 1 and "\n" not in message
        assert message.startswith(f"{path.name}: ") or "network file" in message, message


FUZZ = settings(max_examples=150, deadline=None,
                suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture])


@FUZZ
@given(tree=mutated())
def test_mutated_scenarios_load_or_fail_in_one_line(tree: dict[str, Any]) -> None:
    with tempfile.TemporaryDirectory() as d:
        path = Path(d) / "case.toml"
        path.write_text(to_toml(tree), encoding="utf-8")
        check_one_line_or_scenario(path)


@FUZZ
@given(tree=st.dictionaries(st.text(max_size=10), VALUES, max_size=6))
def test_arbitrary_trees_fail_in_one_line(tree: dict[str, Any]) -> None:
    with tempfile.TemporaryDirectory() as d:
        path = Path(d) / "case.toml"
        path.write_text(to_toml(tree), encoding="utf-8")
        with pytest.raises(ScenarioError) as info:  # without network, speeds, ego: never valid
            load_scenario(path)
        assert len(str(info.value).splitlines()) == 1


@FUZZ
@given(data=st.binary(max_size=200) | st.text(max_size=200).map(str.encode))
def test_arbitrary_bytes_fail_in_one_line(data: bytes) -> None:
    with tempfile.TemporaryDirectory() as d:
        path = Path(d) / "case.toml"
        path.write_bytes(data)
        with pytest.raises(ScenarioError) as info:
            load_scenario(path)
        assert len(str(info.value).splitlines()) == 1


@settings(max_examples=60, deadline=None)
@given(option=st.sampled_from(["--seed", "--max-time", "--out"]), value=st.text(max_size=12))
def test_odd_arguments_are_exit_2(option: str, value: str) -> None:
    # an unknown scenario, so that every value, good or bad, ends in exit 2 before any run
    if value.startswith("-"):
        value = " " + value  # argparse would read it as an option
    try:
        code = cli.main(["run", "no_such_scenario", option, value])
    except SystemExit as exc:
        code = exc.code
    assert code == 2
