"""The sim/ configs refuse every bad field with a ValueError that names it."""

from __future__ import annotations

from pathlib import Path

import pytest

from udmc_sumo.sim.observe import ObserverConfig
from udmc_sumo.sim.session import SessionConfig

NET = Path("n.net.xml")


@pytest.mark.parametrize(("field", "value"), [
    ("radius", 0.0), ("radius", -1.0), ("radius", float("nan")),
    ("history_margin", -0.5), ("history_margin", float("inf")),
    ("lights_ahead", 0.0), ("lights_ahead", "150"),
])
def test_observer_config_names_the_bad_field(field: str, value: object) -> None:
    with pytest.raises(ValueError, match=f"ObserverConfig.{field} "):
        ObserverConfig(**{field: value})


def test_observer_config_takes_a_zero_history_margin() -> None:
    assert ObserverConfig(history_margin=0.0).history_margin == 0.0


@pytest.mark.parametrize(("field", "value"), [
    ("net_file", "n.net.xml"), ("net_file", None),
    ("step_length", 0.0), ("step_length", 1.5), ("step_length", float("nan")),
    ("seed", -1), ("seed", 1.0), ("seed", True),
    ("gui", 1),
    ("log_file", "sumo.log"),
    ("extra_args", ["--threads", "2"]), ("extra_args", ("--threads", 2)),
    ("additional_files", ["types.add.xml"]), ("additional_files", ("types.add.xml",)),
])
def test_session_config_names_the_bad_field(field: str, value: object) -> None:
    kwargs: dict[str, object] = {"net_file": NET, field: value}
    with pytest.raises(ValueError, match=f"SessionConfig.{field} "):
        SessionConfig(**kwargs)  # type: ignore[arg-type]


def test_session_config_passes_its_fields_to_sumo() -> None:
    cfg = SessionConfig(net_file=NET, step_length=1.0, seed=7, log_file=Path("s.log"),
                        extra_args=("--threads", "2"))
    args = cfg.sumo_args()
    assert args[:2] == ["-n", "n.net.xml"]
    assert args[args.index("--step-length") + 1] == "1" and args[args.index("--seed") + 1] == "7"
    assert args[args.index("--log") + 1] == "s.log" and args[-2:] == ["--threads", "2"]


def test_the_users_additional_files_load_after_the_sessions_own() -> None:
    cfg = SessionConfig(net_file=NET, additional_files=(Path("types.add.xml"),))
    args = cfg.sumo_args(additional=Path("exempt.add.xml"))
    assert args[args.index("--additional-files") + 1] == "exempt.add.xml,types.add.xml"
    assert args.count("--additional-files") == 1
    only = SessionConfig(net_file=NET, additional_files=(Path("types.add.xml"),)).sumo_args()
    assert only[only.index("--additional-files") + 1] == "types.add.xml"
