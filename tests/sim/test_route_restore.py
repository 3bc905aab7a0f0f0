"""Wherever the moved ego goes, the harness keeps SUMO's route for it without ever raising."""

from __future__ import annotations

from pathlib import Path
from types import SimpleNamespace
from typing import Any

from udmc_sumo.driver import EgoMode
from udmc_sumo.sim.ego import EGO_ID, Ego
from udmc_sumo.sim.session import SessionConfig
from udmc_sumo.vehicle import VehicleParams

PLAN = ("a", "b", "c", "d")


class FakeTraCIError(Exception):
    pass


class FakeVehicles:
    """SUMO's vehicle domain as far as the route restore uses it, with SUMO's own rule: a new
    route must hold the edge the vehicle's route position is at."""

    def __init__(self, road: str, route: tuple[str, ...], index: int) -> None:
        self.road, self.route, self.index = road, route, index
        self.set_calls: list[tuple[str, ...]] = []
        self.refuse = False

    def getRoadID(self, _vid: str) -> str:  # SUMO's method names
        return self.road

    def getRoute(self, _vid: str) -> tuple[str, ...]:
        return self.route

    def getRouteIndex(self, _vid: str) -> int:
        return self.index

    def setRoute(self, _vid: str, edges: list[str]) -> None:
        self.set_calls.append(tuple(edges))
        if self.refuse or self.route[self.index] not in edges:
            raise FakeTraCIError(f"Route replacement failed for vehicle '{EGO_ID}' (current "
                                 f"edge '{self.route[self.index]}' not found in new route)")
        self.route, self.index = tuple(edges), edges.index(self.route[self.index])

    def __getattr__(self, _name: str) -> Any:  # add, setSpeedMode...: accepted, ignored
        return lambda *args, **kwargs: None


class FakeTypes:
    def getIDList(self) -> tuple[str, ...]:
        return ()

    def __getattr__(self, _name: str) -> Any:
        return lambda *args, **kwargs: None


class FakeSimulation:
    def __init__(self, routes: dict[tuple[str, str], tuple[str, ...]]) -> None:
        self.routes = routes
        self.asked: list[tuple[str, str]] = []

    def findRoute(self, start: str, goal: str, vType: str = "") -> Any:
        self.asked.append((start, goal))
        return SimpleNamespace(edges=self.routes.get((start, goal), ()))


def _ego(vehicles: FakeVehicles, routes: dict[tuple[str, str], tuple[str, ...]] | None = None
         ) -> tuple[Ego, FakeSimulation]:
    simulation = FakeSimulation(routes or {})
    api = SimpleNamespace(vehicle=vehicles, vehicletype=FakeTypes(), route=FakeTypes(),
                          simulation=simulation, TraCIException=FakeTraCIError)
    session = SimpleNamespace(api=api, config=SessionConfig(net_file=Path("n.net.xml")))
    ego = Ego(session, VehicleParams(), EgoMode.MOVED)  # type: ignore[arg-type]
    lane = SimpleNamespace(index=0, length=100.0)
    ego.insert(SimpleNamespace(edges=PLAN, start_lane=lane, start_s=5.0,  # type: ignore[arg-type]
                               goal_s=50.0), 0.0, 10.0)
    return ego, simulation


def test_a_planned_edge_that_sumos_route_position_is_not_at_raises_nothing() -> None:
    # The crash of issue 18: the ego is on planned edge "c" while SUMO's route position is at
    # "x" (where a free placement left it); SUMO refuses the rest of the plan from "c" then.
    vehicles = FakeVehicles(road="c", route=("x", "c"), index=0)
    ego, _ = _ego(vehicles)
    ego.sync_from_sumo()
    assert vehicles.set_calls == [] and ego.route_restores == 0


def test_a_route_sumo_refuses_anyway_is_logged_not_raised() -> None:
    vehicles = FakeVehicles(road="c", route=("c",), index=0)
    vehicles.refuse = True
    ego, _ = _ego(vehicles)
    ego.sync_from_sumo()
    assert vehicles.set_calls == [("c", "d")] and ego.route_restores == 0


def test_the_rest_of_the_plan_is_set_again_once() -> None:
    vehicles = FakeVehicles(road="c", route=("c",), index=0)
    ego, _ = _ego(vehicles)
    ego.sync_from_sumo()
    ego.sync_from_sumo()
    assert vehicles.set_calls == [("c", "d")] and ego.route_restores == 1


def test_off_the_plan_sumos_route_is_planned_anew_to_the_goal_once() -> None:
    vehicles = FakeVehicles(road="y", route=("y",), index=0)
    ego, simulation = _ego(vehicles, {("y", "d"): ("y", "z", "d")})
    ego.sync_from_sumo()
    ego.sync_from_sumo()
    assert vehicles.set_calls == [("y", "z", "d")] and ego.route_replans == 1
    assert simulation.asked == [("y", "d")]


def test_off_the_plan_with_no_way_to_the_goal_the_ego_goes_on() -> None:
    vehicles = FakeVehicles(road="y", route=("y",), index=0)
    ego, simulation = _ego(vehicles)
    for _ in range(3):
        ego.sync_from_sumo()
    assert vehicles.set_calls == [] and ego.route_replans == 0
    assert simulation.asked == [("y", "d")]  # asked once for that edge, not every step
    vehicles.road, vehicles.route = "b", ("b",)  # back on the plan: restored
    ego.sync_from_sumo()
    assert vehicles.set_calls == [("b", "c", "d")] and ego.route_restores == 1


def test_in_a_junction_nothing_is_set() -> None:
    vehicles = FakeVehicles(road=":j_0", route=("b",), index=0)
    ego, simulation = _ego(vehicles)
    ego.sync_from_sumo()
    assert vehicles.set_calls == [] and simulation.asked == []
