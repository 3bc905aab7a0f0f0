"""Shared pytest setup: the checkout importable when the package is not installed, the shared
helpers (tests/udmc_testing.py) importable, and the built-in networks' fixtures."""

import os
import sys
from pathlib import Path

# CI installs the package; a bare `pytest` from a checkout (no `pip install -e .`) should work too.
_ROOT = Path(__file__).resolve().parents[1]
if str(_ROOT) not in sys.path:
    sys.path.insert(0, str(_ROOT))
# The helpers module beside this file, for every test module wherever it sits in the tree.
_TESTS = str(Path(__file__).resolve().parent)
if _TESTS not in sys.path:
    sys.path.insert(1, _TESTS)

# A clean machine (CI) would compile every OCP configuration the tests make (a minute each):
# they use what the solver cache already holds, else the interpreted build (the same numbers).
# The solver cache's own tests ask for builds explicitly, into a temporary cache.
os.environ.setdefault("UDMC_SUMO_CODEGEN", "cached")

import pytest  # noqa: E402
from udmc_testing import EGO, NETWORKS  # noqa: E402


@pytest.fixture(scope="session")
def nets(tmp_path_factory: pytest.TempPathFactory):  # -> dict[str, RoadNetwork]
    """The four built-in networks, converted into a private cache once per test session."""
    from udmc_sumo.maps.network import RoadNetwork
    from udmc_sumo.maps.opendrive.convert import convert

    cache = tmp_path_factory.mktemp("net-cache")
    return {n: RoadNetwork.load(convert(NETWORKS / f"{n}.xodr", cache)) for n in EGO}


@pytest.fixture(scope="session")
def graphs(nets):  # -> dict[str, LaneGraph]
    from udmc_sumo.maps.lane_graph import LaneGraph

    return {n: LaneGraph.build(net) for n, net in nets.items()}


@pytest.fixture(scope="session")
def paths(graphs):  # -> dict[str, ReferencePath]
    """The ego's reference path on each built-in network (networks/README.md's points)."""
    from udmc_sumo.maps.reference_path import ReferencePath

    return {n: ReferencePath(graphs[n].astar(EGO[n][0], EGO[n][2], EGO[n][1])) for n in EGO}
