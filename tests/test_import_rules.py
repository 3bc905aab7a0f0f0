"""The package's import rules, read from the source with ``ast`` (nothing is imported).

Every import counts, also one inside a function or under ``TYPE_CHECKING``: each is a dependency
of the room that writes it.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

PACKAGE = Path(__file__).resolve().parent.parent / "udmc_sumo"

SIM_MUST_NOT_IMPORT = ("udmc_sumo.metrics", "udmc_sumo.control", "udmc_sumo.experiments",
                       "udmc_sumo.drivers", "udmc_sumo.prediction")
"""sim/ is the lowest room that runs anything: it knows no room that uses what it produces."""

ONLY_IN = {
    "sumolib": ("maps", "sim"),
    "libsumo": ("maps", "sim"),
    "traci": ("maps", "sim"),
    # vehicle.py writes eq. 1 once for CasADi and NumPy; it imports casadi only inside the
    # CasADi step, which the simulator never calls.
    "casadi": ("control", "vehicle.py"),
    "sklearn": ("prediction",),
    "torch": ("prediction",),
    "matplotlib": ("viz",),
}
"""Heavy third-party packages and the rooms of the package that may import them."""


def _module_name(path: Path) -> str:
    parts = path.relative_to(PACKAGE.parent).with_suffix("").parts
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def imported_modules(path: Path) -> set[str]:
    """Absolute names of every module ``path`` imports (relative imports resolved)."""
    tree = ast.parse(path.read_text(encoding="utf-8"), filename=str(path))
    package = _module_name(path).split(".")
    if path.name != "__init__.py":
        package = package[:-1]
    out: set[str] = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            out.update(alias.name for alias in node.names)
        elif isinstance(node, ast.ImportFrom):
            base = package[:len(package) - node.level + 1] if node.level else []
            module = ".".join([*base, *([node.module] if node.module else [])])
            # ``from udmc_sumo.sim import ego`` imports the module udmc_sumo.sim.ego.
            out.add(module)
            out.update(f"{module}.{alias.name}" for alias in node.names)
    return out


def _within(name: str, prefix: str) -> bool:
    return name == prefix or name.startswith(prefix + ".")


def _room(path: Path) -> str:
    """First folder under udmc_sumo/ (``sim``, ``control``...), '' for a top-level module."""
    parts = path.relative_to(PACKAGE).parts
    return parts[0] if len(parts) > 1 else ""


SOURCES = sorted(PACKAGE.rglob("*.py"))


def test_the_scanner_sees_imports_of_every_kind() -> None:
    # Top-level, inside a function, and under TYPE_CHECKING: if the scanner missed these, every
    # rule below would pass on nothing.
    assert "libsumo" in imported_modules(PACKAGE / "sim" / "session.py")
    assert "casadi" in imported_modules(PACKAGE / "control" / "ocp.py")
    assert "udmc_sumo.sim.session" in imported_modules(PACKAGE / "sim" / "ego.py")
    assert "sklearn.gaussian_process" in imported_modules(PACKAGE / "prediction" / "training.py")


def test_sim_imports_no_higher_room() -> None:
    bad = {}
    for path in SOURCES:
        if _room(path) != "sim":
            continue
        wrong = sorted(
            m for m in imported_modules(path)
            if any(_within(m, p) for p in SIM_MUST_NOT_IMPORT))
        if wrong:
            bad[str(path.relative_to(PACKAGE))] = wrong
    assert not bad, f"sim/ imports a higher room: {bad}"


@pytest.mark.parametrize("package", sorted(ONLY_IN))
def test_heavy_packages_stay_in_their_rooms(package: str) -> None:
    rooms = ONLY_IN[package]
    bad = sorted(str(path.relative_to(PACKAGE)) for path in SOURCES
                 if _room(path) not in rooms and str(path.relative_to(PACKAGE)) not in rooms
                 and any(_within(m, package) for m in imported_modules(path)))
    assert not bad, f"{package} imported outside {'/, '.join(rooms)}/: {bad}"


def test_sumolib_objects_stay_in_maps_and_sim() -> None:
    # RoadNetwork keeps its sumolib net for maps/ and sim/; any other room reads the project's
    # own types (Connection, StopLine, Lane) instead.
    bad = []
    for path in SOURCES:
        if _room(path) in ("maps", "sim"):
            continue
        tree = ast.parse(path.read_text(encoding="utf-8"), filename=str(path))
        if any(isinstance(n, ast.Attribute) and n.attr == "sumolib_net" for n in ast.walk(tree)):
            bad.append(str(path.relative_to(PACKAGE)))
    assert not bad, f"sumolib objects used outside maps/ and sim/: {bad}"
