"""Traffic is never spawned overlapping the ego or another vehicle, on any lane."""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path

import pytest

from udmc_sumo.driver import EgoMode
from udmc_sumo.experiments.episode import load_network, plan_route
from udmc_sumo.resources import data_dirs
from udmc_sumo.scenario import Point, ScenarioError, load_scenario
from udmc_sumo.sim.convert import centre_from_front, yaw_from_sumo
from udmc_sumo.sim.ego import Ego
from udmc_sumo.sim.footprint import Footprint
from udmc_sumo.sim.session import SessionConfig, SumoSession
from udmc_sumo.sim.traffic import Traffic
from udmc_sumo.vehicle import VehicleParams

OVERPASS = Path(__file__).resolve().parents[1] / "data" / "town04_overpass.toml"


def car(x: float, y: float, yaw_deg: float = 0.0) -> Footprint:
    return Footprint(x, y, math.radians(yaw_deg), 5.0, 1.8)


@pytest.mark.parametrize(("other", "overlap"), [
    (car(6.0, 0.0), True),                 # bumpers 1 m apart: inside the 2 m gap
    (car(9.5, 0.0), False),                # 4.5 m apart
    (car(-6.0, 0.0), True),                # behind counts the same
    (car(0.0, 3.5), False),                # side by side on the next lane
    (car(0.0, 1.5), True),                 # half a lane over
    (car(0.0, 0.0, 90.0), True),           # crossing it
    (car(6.0, 6.0, 90.0), False),          # past its corner, gaps included
    (car(3.0, 3.0, 45.0), True),           # diagonal corner to corner
])
def test_footprints_overlap_along_the_lane_with_a_gap(other: Footprint, overlap: bool) -> None:
    assert car(0.0, 0.0).overlaps(other) is overlap
    assert other.overlaps(car(0.0, 0.0)) is overlap


def _plane_boxes(api) -> dict[str, Footprint]:  # api: libsumo or traci
    boxes = {}
    for vid in api.vehicle.getIDList():
        yaw = yaw_from_sumo(api.vehicle.getAngle(vid))
        length = api.vehicle.getLength(vid)
        x, y = centre_from_front(*api.vehicle.getPosition(vid), yaw, length)
        boxes[vid] = Footprint(x, y, yaw, length, api.vehicle.getWidth(vid))
    return boxes


@pytest.mark.skipif(not any((d / "carla" / "Town04.xodr").is_file() for d in data_dirs()),
                    reason="CARLA Town04.xodr not found in ../shared/data/carla or "
                           "$UDMC_SUMO_DATA")
def test_no_vehicle_starts_on_another_where_roads_cross_without_a_junction() -> None:
    # Town04's bridge: SUMO's insertion check only looks along a lane, so without the footprint
    # check cars were spawned on the road below right under other cars (seeds 0, 4, 5).
    scenario = load_scenario(OVERPASS)
    network = load_network(scenario)
    scenario = scenario.in_map_frame(network.net_offset)
    route = plan_route(scenario, network)
    for seed in range(6):
        with SumoSession(SessionConfig(net_file=network.path, seed=seed)) as session:
            Ego(session, VehicleParams(), EgoMode.MOVED).insert(route, 0.0, 8.0)
            traffic = Traffic(session, network, scenario, route, seed)
            with session.quiet():
                traffic.populate()
            session.step()
            boxes = _plane_boxes(session.api)
            assert len(boxes) > 20
            touching = [(a, b) for a in boxes for b in boxes
                        if a < b and boxes[a].overlaps(boxes[b], gap=0.0)]
            assert touching == [], (seed, touching)


def test_a_scripted_vehicle_on_the_ego_at_the_start_is_a_scenario_error() -> None:
    scenario = load_scenario("ml_acc")
    network = load_network(scenario)
    scenario = scenario.in_map_frame(network.net_offset)
    ego_start = scenario.ego.start
    on_ego = dataclasses.replace(scenario.vehicles[0], start=Point(ego_start.x + 3.0, ego_start.y))
    later = dataclasses.replace(on_ego, id="later", depart=5.0)
    route = plan_route(scenario, network)
    with SumoSession(SessionConfig(net_file=network.path)) as session:
        Ego(session, VehicleParams(), EgoMode.MOVED).insert(route, 0.0, 8.0)
        # Departing later, SUMO's insertion holds it back while its place is taken: allowed.
        Traffic(session, network, dataclasses.replace(scenario, vehicles=(later,)), route,
                0).populate()
        with pytest.raises(ScenarioError, match=r"vehicles\[0\]: starts overlapping vehicle 'ego'"):
            Traffic(session, network, dataclasses.replace(scenario, vehicles=(on_ego,)), route,
                    0).populate()
