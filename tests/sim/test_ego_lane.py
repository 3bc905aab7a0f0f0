"""While the moved ego changes lanes, SUMO keeps it on the lane its body is still in, so that a
SUMO car from the lane beyond does not jump into that lane onto the ego's rear."""

from __future__ import annotations

import math
import subprocess
from pathlib import Path

import numpy as np
import pytest

from udmc_sumo.driver import EgoMode
from udmc_sumo.maps.network import RoadNetwork
from udmc_sumo.maps.routing import plan_route
from udmc_sumo.sim.ego import EGO_ID, Ego
from udmc_sumo.sim.ego_lane import LaneShape, body_corners, kept_lane_point
from udmc_sumo.sim.session import SessionConfig, SumoSession
from udmc_sumo.sumo_install import sumo_binary
from udmc_sumo.vehicle import VehicleParams

LANE = LaneShape("e_1", np.array([[0.0, 0.0], [100.0, 0.0]]), 3.2)
"""A straight lane along +x, 3.2 m wide, centred on y = 0."""


def _point(y: float, x: float = 50.0, yaw: float = 0.0) -> np.ndarray | None:
    """Where the front of a 4.6 x 1.8 m car with its centre at (x, y) is mapped."""
    front = np.array([x + 2.3 * math.cos(yaw), y + 2.3 * math.sin(yaw)])
    return kept_lane_point(LANE, front, body_corners(x, y, yaw, 4.6, 1.8))


def test_inside_its_lane_the_ego_is_mapped_where_it_is() -> None:
    assert _point(0.0) is None
    assert _point(1.3) is None  # its front 0.3 m from the lane's edge: still nearest


def test_half_across_the_ego_is_mapped_just_inside_the_lane_it_is_leaving() -> None:
    for y in (1.7, 2.2, 2.45):  # centre past the lane's edge, right side still in the lane
        point = _point(y)
        assert point is not None
        assert point[0] == pytest.approx(52.3)
        assert point[1] == pytest.approx(1.6 - 0.2)
    point = _point(-2.0)  # the same to the right
    assert point is not None and point[1] == pytest.approx(-1.4)


def test_once_its_body_has_left_the_lane_the_ego_is_mapped_where_it_is() -> None:
    assert _point(2.6) is None  # right side 1.7 m left of the centre: out of the lane
    assert _point(-2.6) is None
    assert _point(2.2, x=99.0) is None  # its front past the lane's end


def test_a_turned_body_counts_by_its_corners() -> None:
    # Heading 20 deg to the left across the edge: the rear right corner is still in the lane.
    assert _point(2.3, yaw=math.radians(20.0)) is not None


def _three_lane_net(folder: Path) -> Path:
    (folder / "n.nod.xml").write_text(
        '<nodes><node id="a" x="0" y="0"/><node id="b" x="600" y="0"/></nodes>')
    (folder / "n.edg.xml").write_text(
        '<edges><edge id="e" from="a" to="b" numLanes="3" speed="20"/></edges>')
    net = folder / "n.net.xml"
    subprocess.run([str(sumo_binary("netconvert")), "-n", str(folder / "n.nod.xml"),
                    "-e", str(folder / "n.edg.xml"), "-o", str(net), "--no-warnings"],
                   check=True, capture_output=True)
    return net


@pytest.mark.parametrize("keep", [True, False])
def test_a_car_from_the_lane_beyond_does_not_cut_into_the_lane_the_ego_is_leaving(
        tmp_path: Path, keep: bool) -> None:
    network = RoadNetwork.load(_three_lane_net(tmp_path))
    # The ego starts in the middle lane (e_1, y = -4.8) and changes right to e_0 (y = -8.0) at
    # 5 m/s; a car in the left lane (e_2), 6 m behind at the same speed, is told to change
    # into the middle lane halfway through: SUMO lets it only into an empty lane there.
    route = plan_route(network, (80.0, -4.8), (500.0, -4.8))
    assert route.start_lane.id == "e_1"
    params = VehicleParams()
    with SumoSession(SessionConfig(net_file=network.path)) as session:
        api = session.api
        ego = Ego(session, params, EgoMode.MOVED)
        ego.keep_lane = keep
        ego.insert(route, 5.0, 8.0)
        api.route.add("car_route", ["e"])
        api.vehicle.add("car", "car_route", departLane="2", departPos="71.6", departSpeed="5")
        api.vehicle.setSpeed("car", 5.0)
        session.step()
        ego.on_inserted()
        cut_in = None
        lanes = []
        for k in range(120):
            # Two S-curves to the right: after the first the ego straddles the lane edge,
            # after the second it is in e_0.
            delta = {0: -0.22, 1: 0.22, 3: -0.2, 4: 0.2}.get(k // 20, 0.0)
            ego.apply(np.array([0.0, delta]))
            if k == 30:
                api.vehicle.changeLane("car", 1, 6.0)  # SUMO's safety checks stay on
            session.step()
            x, y, yaw = ego.state()[:3]
            y_corners = body_corners(x, y, yaw, params.length, params.width)[:, 1]
            in_middle = y_corners.max() > -6.4
            lanes.append((api.vehicle.getLaneID(EGO_ID), in_middle))
            if cut_in is None and api.vehicle.getLaneID("car") == "e_1":
                cut_in = (k, in_middle)
        if keep:
            assert all(lane == "e_1" for lane, in_middle in lanes if in_middle)
            assert lanes[-1] == ("e_0", False)  # let go once out of the lane
            # SUMO saw the ego still in the middle lane: the car waited until it had left it.
            assert cut_in is None or not cut_in[1]
        else:
            assert cut_in is not None and cut_in[1], lanes  # the class this fixes, reproduced
