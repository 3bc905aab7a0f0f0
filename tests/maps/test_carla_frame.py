"""CARLA frame conversion, and the paper's Town03 start/goal points on the converted map."""

from __future__ import annotations

import math
import time

import pytest
from udmc_testing import carla_town, carla_town_missing

from udmc_sumo.angles import wrap_angle
from udmc_sumo.maps.carla_frame import carla_to_map, map_to_carla
from udmc_sumo.maps.network import RoadNetwork
from udmc_sumo.maps.opendrive.convert import convert

TOWN03 = carla_town("Town03")
"""From the shared data wherever it is (``UDMC_SUMO_DATA`` or next to the checkout)."""

# name: ((x, y, yaw_deg) start, (x, y) goal), CARLA frame, from the paper's experiments.
PAPER_POINTS = {
    "roundabout": ((1.69, 70.00, -87.98), (-6.85, 37.58)),
    "multilaneACC": ((48.46, 7.32, 0.025), (225.20, 9.39)),
    "crossroad": ((8.914989, -96.977425, -88.5864), (-46.57, -139.27)),
    "mixed_traffic": ((170.7, 94.3, -85.0), (126.4, 62.5)),
}


# -- the transform --------------------------------------------------------------------------------
def test_carla_to_map_mirrors_y_and_yaw() -> None:
    assert carla_to_map(10.0, 5.0, 30.0) == pytest.approx((10.0, -5.0, -math.radians(30.0)))
    x, y, h = carla_to_map(10.0, 5.0, 90.0, net_offset=(100.0, 200.0))
    assert (x, y) == pytest.approx((110.0, 195.0)) and h == pytest.approx(-math.pi / 2)


@pytest.mark.parametrize("yaw", [-180.0, 180.0, 540.0, -540.0])
def test_heading_is_wrapped(yaw: float) -> None:
    h = carla_to_map(0.0, 0.0, yaw)[2]
    assert -math.pi < h <= math.pi and h == pytest.approx(math.pi)


@pytest.mark.parametrize("yaw", [-179.0, -87.98, 0.0, 0.025, 45.0, 179.0])
def test_heading_points_where_the_carla_yaw_points(yaw: float) -> None:
    # A metre along CARLA's yaw (x forward, y to the right, yaw clockwise) is a metre along the
    # map heading.
    off = (3.5, -7.25)
    x0, y0, h = carla_to_map(48.46, 7.32, yaw, off)
    ahead = (48.46 + math.cos(math.radians(yaw)), 7.32 + math.sin(math.radians(yaw)))
    x1, y1, _ = carla_to_map(*ahead, yaw, off)
    assert (x1 - x0, y1 - y0) == pytest.approx((math.cos(h), math.sin(h)))


@pytest.mark.parametrize("yaw", [-179.0, -87.98, 0.0, 0.025, 45.0, 179.0])
def test_round_trip(yaw: float) -> None:
    off = (3.5, -7.25)
    x, y, h = carla_to_map(48.46, 7.32, yaw, off)
    assert map_to_carla(x, y, h, off) == pytest.approx((48.46, 7.32, yaw))


def test_wrap_angle_range() -> None:
    for a in (-7.0, -math.pi, 0.0, math.pi, 3 * math.pi):
        w = wrap_angle(a)
        assert -math.pi < w <= math.pi and math.cos(w) == pytest.approx(math.cos(a))


# -- Town03 -------------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def town03(tmp_path_factory: pytest.TempPathFactory) -> tuple[RoadNetwork, float]:
    if TOWN03 is None:
        pytest.skip(str(carla_town_missing("Town03")))
    net_file = convert(TOWN03, tmp_path_factory.mktemp("cache"))
    t0 = time.perf_counter()
    net = RoadNetwork.load(net_file)
    return net, time.perf_counter() - t0


def test_town03_loads_quickly(town03: tuple[RoadNetwork, float]) -> None:
    net, seconds = town03
    assert seconds < 5.0
    assert net.net_offset == (0.0, 0.0)
    assert len(net.stop_lines) > 50 and len(net.junction_areas) > 20


@pytest.mark.parametrize("name", list(PAPER_POINTS))
def test_paper_start_points_lie_on_a_vehicle_lane(town03: tuple[RoadNetwork, float],
                                                  name: str) -> None:
    net, _ = town03
    (x, y, yaw), _goal = PAPER_POINTS[name]
    mx, my, heading = carla_to_map(x, y, yaw, net.net_offset)
    matches = net.locate((mx, my), heading=heading, vclass="passenger", max_dist=0.5,
                         max_heading_error=math.radians(30.0))
    assert matches, f"{name}: no passenger lane within 0.5 m heading within 30 deg"
    best = matches[0]
    assert best.lane.is_vehicle_lane and not best.lane.is_internal
    assert best.distance <= 0.5
    assert best.heading_error is not None and abs(best.heading_error) <= math.radians(30.0)


@pytest.mark.parametrize("name", list(PAPER_POINTS))
def test_paper_routes_exist(town03: tuple[RoadNetwork, float], name: str) -> None:
    net, _ = town03
    (x, y, yaw), (gx, gy) = PAPER_POINTS[name]
    sx, sy, heading = carla_to_map(x, y, yaw, net.net_offset)
    goal = carla_to_map(gx, gy, 0.0, net.net_offset)[:2]
    route = net.route((sx, sy), goal, start_heading=heading)
    assert route.edges[0] == route.start_lane.edge_id
    assert route.edges[-1] == route.goal_lane.edge_id
    assert route.start_offset_m <= 0.5 and route.goal_offset_m <= 5.0
    assert route.length_m > 50.0
    # Consecutive route edges are connected for passenger cars.
    sn = net.sumolib_net
    for a, b in zip(route.edges, route.edges[1:], strict=False):
        assert sn.getEdge(b) in sn.getEdge(a).getAllowedOutgoing("passenger")


def test_roundabout_exit_is_connected(town03: tuple[RoadNetwork, float]) -> None:
    """CARLA's road 13 -> 14 link is one-sided; unrepaired, edge -14 has no way in."""
    net, _ = town03
    sn = net.sumolib_net
    assert sn.getEdge("-14").getAllowedIncoming("passenger")
