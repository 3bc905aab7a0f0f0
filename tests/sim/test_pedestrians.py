"""Random pedestrians (``[traffic] pedestrians``): on sidewalks within the spawn range, apart from
each other and the ego, seeded, walking routes over the crossings; none where there are no
sidewalks; seen by the Driver."""

from __future__ import annotations

import dataclasses
import itertools
import logging
import math
from typing import Any

import pytest
from udmc_testing import TOWN03, TOWN03_MISSING

from udmc_sumo.driver import EgoMode
from udmc_sumo.drivers import make_driver
from udmc_sumo.experiments.episode import load_network, plan_route, run_episode
from udmc_sumo.observation import Observation
from udmc_sumo.scenario import Scenario, load_scenario
from udmc_sumo.sim.convert import centre_from_front, yaw_from_sumo
from udmc_sumo.sim.ego import EGO_ID, Ego
from udmc_sumo.sim.pedestrians import PEDESTRIAN_PREFIX, sidewalk
from udmc_sumo.sim.session import SessionConfig, SumoSession
from udmc_sumo.sim.traffic import Traffic
from udmc_sumo.vehicle import VehicleParams

town03 = pytest.mark.skipif(TOWN03 is None, reason=TOWN03_MISSING)


def with_traffic(name: str, **traffic: Any) -> Scenario:
    scenario = load_scenario(name)
    return dataclasses.replace(scenario, traffic=dataclasses.replace(scenario.traffic, **traffic))


def populate(scenario: Scenario, seed: int, steps: int = 1) -> dict[str, Any]:
    """Ego and traffic in a fresh session, ``steps`` steps on: what SUMO shows of the random
    pedestrians, the ego's centre and what Traffic says it placed."""
    network = load_network(scenario)
    scenario = scenario.in_map_frame(network.net_offset)
    route = plan_route(scenario, network)
    with SumoSession(SessionConfig(net_file=network.path, seed=seed)) as session:
        Ego(session, VehicleParams(), EgoMode.MOVED).insert(route, 0.0, 8.0)
        traffic = Traffic(session, network, scenario, route, seed)
        traffic.populate()
        for _ in range(steps):
            session.step()
        api = session.api
        persons = {pid: (api.person.getPosition(pid), api.person.getLaneID(pid))
                   for pid in api.person.getIDList() if pid.startswith(PEDESTRIAN_PREFIX)}
        yaw = yaw_from_sumo(api.vehicle.getAngle(EGO_ID))
        ego = centre_from_front(*api.vehicle.getPosition(EGO_ID), yaw,
                                api.vehicle.getLength(EGO_ID))
    return {"persons": persons, "ego": ego, "placed": traffic.random_pedestrians,
            "network": network, "start": (scenario.ego.start.x, scenario.ego.start.y)}


@dataclasses.dataclass(frozen=True)
class StubLane:
    index: int
    allowed: frozenset[str]

    def allows(self, vclass: str) -> bool:
        return vclass in self.allowed


def test_persons_walk_on_the_first_pedestrian_only_lane_of_an_edge() -> None:
    # SUMO's getSidewalk: CARLA's wide sidewalks are three pedestrian lanes, persons use one.
    shared, walk = frozenset({"passenger", "pedestrian"}), frozenset({"pedestrian"})
    assert sidewalk([StubLane(2, walk), StubLane(0, shared), StubLane(1, walk)]).index == 1
    assert sidewalk([StubLane(1, shared), StubLane(0, shared)]).index == 0
    assert sidewalk([StubLane(0, frozenset({"passenger"}))]) is None


def placed_key(run: dict[str, Any]) -> list[tuple[Any, ...]]:
    return [(p.id, p.start.lane.id, p.start.s, p.goal.lane.id, p.goal.s, p.speed)
            for p in run["placed"]]


@pytest.mark.slow
@pytest.mark.parametrize(("name", "count", "spawn"), [
    ("mix_t_u", 5, (30.0, 150.0)),
    pytest.param("town03_mix_t_u", 20, (10.0, 150.0), marks=town03),
])
def test_pedestrians_start_on_sidewalks_apart_and_in_the_spawn_range(
        name: str, count: int, spawn: tuple[float, float]) -> None:
    run = populate(with_traffic(name, pedestrians=count, spawn_min=spawn[0],
                                spawn_max=spawn[1]), seed=0)
    persons, network = run["persons"], run["network"]
    assert len(persons) == count
    sx, sy = run["start"]
    for (x, y), lane_id in persons.values():
        lane = network.lanes[lane_id]
        assert lane.allows("pedestrian") and not lane.is_vehicle_lane, lane_id
        assert spawn[0] <= math.hypot(x - sx, y - sy) <= spawn[1]
        assert math.hypot(x - run["ego"][0], y - run["ego"][1]) >= spawn[0]
    for (a, _), (b, _) in itertools.combinations(persons.values(), 2):
        assert math.dist(a, b) >= 1.0, (a, b)
    for p in run["placed"]:
        assert 100.0 <= p.walk_m <= 400.0 and 1.0 <= p.speed <= 1.5


@pytest.mark.slow
def test_same_seed_same_pedestrians_other_seed_others() -> None:
    scenario = with_traffic("mix_t_u", pedestrians=5)
    first, again, other = (populate(scenario, seed) for seed in (0, 0, 1))
    assert placed_key(first) == placed_key(again) and len(placed_key(first)) == 5
    assert first["persons"] == again["persons"]
    assert placed_key(other) != placed_key(first)
    # Their own random stream: more vehicles around leave the pedestrians as they were.
    busier = populate(dataclasses.replace(scenario, traffic=dataclasses.replace(
        scenario.traffic, count=scenario.traffic.count + 10)), 0)
    assert placed_key(busier) == placed_key(first)


@pytest.mark.slow
def test_pedestrians_walk_over_the_crossings() -> None:
    scenario = with_traffic("mix_t_u", pedestrians=5)
    network = load_network(scenario)
    scenario = scenario.in_map_frame(network.net_offset)
    route = plan_route(scenario, network)
    crossed: set[str] = set()
    with SumoSession(SessionConfig(net_file=network.path, seed=0)) as session:
        Ego(session, VehicleParams(), EgoMode.MOVED).insert(route, 0.0, 8.0)
        Traffic(session, network, scenario, route, 0).populate()
        for _ in range(int(120 / session.config.step_length)):
            session.step()
            for pid in session.api.person.getIDList():
                lane_id = session.api.person.getLaneID(pid)
                if pid.startswith(PEDESTRIAN_PREFIX) and lane_id in network.lanes and \
                        network.lanes[lane_id].function == "crossing":
                    crossed.add(pid)
    assert len(crossed) >= 3, crossed


@pytest.mark.slow
def test_network_without_sidewalks_spawns_none_with_one_warning(
        caplog: pytest.LogCaptureFixture) -> None:
    with caplog.at_level(logging.WARNING, logger="udmc_sumo.sim.pedestrians"):
        run = populate(with_traffic("ml_acc", pedestrians=5), seed=0)
    assert run["persons"] == {} and run["placed"] == []
    warnings = [r for r in caplog.records if r.name == "udmc_sumo.sim.pedestrians"]
    assert len(warnings) == 1 and "no sidewalks" in warnings[0].getMessage()


@pytest.mark.slow
def test_udmc_sees_the_random_pedestrians() -> None:
    seen: list[Observation] = []

    def record(observation: Observation) -> Observation:
        seen.append(observation)
        return observation

    scenario = with_traffic("mix_t_u", pedestrians=8, spawn_min=5.0, spawn_max=40.0)
    result = run_episode(scenario, make_driver("udmc"), seed=0, max_time=2.0,
                         observation_filter=record)
    assert result.summary["end_reason"] == "time_limit", result.summary
    random_seen = {a.id for o in seen for a in o.persons() if a.id.startswith(PEDESTRIAN_PREFIX)}
    assert len(random_seen) >= 4, random_seen
