"""The agents' slots: the leader for F_TTC among the vehicles projected onto the path."""

from __future__ import annotations

import math

import numpy as np
import pytest

from udmc_sumo.control.agent_slots import leader_index, nearest
from udmc_sumo.maps.reference_path import ReferencePath
from udmc_sumo.observation import Agent, AgentKind


def _car(ident: str, xy: np.ndarray, yaw: float) -> Agent:
    v = 5.0 * np.array([math.cos(yaw), math.sin(yaw)])
    row = np.array([*xy, yaw, *v])
    return Agent(id=ident, kind=AgentKind.VEHICLE, pose=np.array([*xy, yaw]), velocity=v,
                 speed=5.0, accel=0.0, length=4.5, width=1.8, history=np.tile(row, (15, 1)))


def _on_path(path: ReferencePath, ident: str, s: float, r: float = 0.0,
             turned: float = 0.0) -> Agent:
    h = float(path.heading_at(s))
    xy = path.position(s) + r * np.array([-math.sin(h), math.cos(h)])
    return _car(ident, xy, h + turned)


def test_the_leader_is_the_nearest_same_way_car_ahead_in_the_lane(
        paths: dict[str, ReferencePath]) -> None:
    path = paths["ml_acc"]
    s0 = 40.0
    cars = (_on_path(path, "far", s0 + 35.0), _on_path(path, "behind", s0 - 8.0),
            _on_path(path, "beside", s0 + 10.0, r=3.5),
            _on_path(path, "oncoming", s0 + 12.0, turned=math.pi),
            _on_path(path, "near", s0 + 20.0, r=0.4), _on_path(path, "beyond", s0 + 70.0))
    assert cars[leader_index(path, cars, s0, 60.0)].id == "near"
    assert cars[leader_index(path, cars[:1], s0, 60.0)].id == "far"
    assert leader_index(path, cars[1:4], s0, 60.0) is None
    assert leader_index(path, cars[5:], s0, 60.0) is None  # out of range
    assert leader_index(path, (), s0, 60.0) is None


def test_nearest_keeps_the_closest_within_the_radius() -> None:
    cars = tuple(_car(str(d), np.array([d, 0.0]), 0.0) for d in (30.0, 5.0, 80.0, 12.0))
    assert [a.id for a in nearest(cars, np.zeros(6), 60.0, 2)] == ["5.0", "12.0"]
    assert [a.id for a in nearest(cars, np.zeros(6), 60.0, 8)] == ["5.0", "12.0", "30.0"]
    assert nearest((), np.zeros(6), 60.0, 8) == ()


@pytest.mark.parametrize("s0", [10.0, 100.0])
def test_no_leader_when_every_car_is_behind(paths: dict[str, ReferencePath], s0: float) -> None:
    path = paths["ml_acc"]
    cars = tuple(_on_path(path, str(k), s0 - d) for k, d in enumerate((3.0, 9.0)))
    assert leader_index(path, cars, s0, 60.0) is None
