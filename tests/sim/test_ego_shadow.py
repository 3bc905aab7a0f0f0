"""While the moved ego straddles two lanes, SUMO's vehicles see it on both: a SUMO car from the
lane beyond does not jump into the lane it is leaving, onto its rear."""

from __future__ import annotations

import math
import subprocess
from pathlib import Path

import numpy as np
import pytest

from udmc_sumo.driver import EgoMode
from udmc_sumo.maps.lane import Lane
from udmc_sumo.maps.network import RoadNetwork
from udmc_sumo.maps.routing import plan_route
from udmc_sumo.sim.ego import EGO_ID, Ego
from udmc_sumo.sim.ego_shadow import MIN_DEPTH, SHADOW_ID, body_corners, shadow_point
from udmc_sumo.sim.session import SessionConfig, SumoSession
from udmc_sumo.sumo_install import sumo_binary
from udmc_sumo.vehicle import VehicleParams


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


@pytest.fixture(scope="module")
def lanes(tmp_path_factory: pytest.TempPathFactory) -> list[Lane]:
    """The three lanes, along +x, 3.2 m wide, centred on y = -8.0 (e_0), -4.8, -1.6."""
    network = RoadNetwork.load(_three_lane_net(tmp_path_factory.mktemp("three_lanes")))
    return [network.lane(f"e_{k}") for k in range(3)]


def _shadow(lanes: list[Lane], y: float, x: float = 50.0,
            yaw: float = 0.0) -> tuple[str, np.ndarray] | None:
    """Where the shadow of a 4.6 x 1.8 m car with its centre at (x, y + MIDDLE) goes, y [m]
    from the middle lane's centre."""
    y += MIDDLE
    front = np.array([x + 2.3 * math.cos(yaw), y + 2.3 * math.sin(yaw)])
    found = shadow_point(lanes, front, body_corners(x, y, yaw, 4.6, 1.8))
    return None if found is None else (found[0].id, found[1])


MIDDLE = -4.8


def test_inside_one_lane_the_ego_has_no_shadow(lanes) -> None:
    assert _shadow(lanes, 0.0) is None
    assert _shadow(lanes, 0.6) is None  # its left side 1.5 m left of the centre: still in e_1
    assert _shadow(lanes, -2.6) is None  # nearly across: only its left side touches e_1's edge


def test_across_a_lane_edge_the_shadow_stands_inside_the_other_lane(lanes) -> None:
    # Centre 0.5 m before the edge: mapped to e_1, its left side in e_2.
    lane, point = _shadow(lanes, 1.1)
    assert lane == "e_2" and point == pytest.approx([52.3, MIDDLE + 1.6 + 0.2])
    # Centre 0.5 m past the edge: mapped to e_2, its right side still in e_1.
    lane, point = _shadow(lanes, 2.1)
    assert lane == "e_1" and point == pytest.approx([52.3, MIDDLE + 1.6 - 0.2])
    lane, _ = _shadow(lanes, -1.1)
    assert lane == "e_0"


def test_the_shadow_goes_once_the_body_has_left_the_lane_or_past_its_end(lanes) -> None:
    assert _shadow(lanes, 2.6) is None  # right side 1.7 m left of e_1's centre: out of it
    end = lanes[1].position(lanes[1].length)[0]
    assert _shadow(lanes, 2.1, x=end - 1.0) is None  # its front past the lanes' end


def test_a_turned_body_counts_by_its_corners(lanes) -> None:
    # Heading 20 deg to the left: the rear right corner is still in e_1.
    assert _shadow(lanes, 2.55, yaw=math.radians(20.0)) is not None
    assert _shadow(lanes, 2.55) is None


@pytest.mark.parametrize("shadow", [True, False])
def test_a_car_from_the_lane_beyond_does_not_cut_into_the_lane_the_ego_is_leaving(
        tmp_path: Path, shadow: bool) -> None:
    network = RoadNetwork.load(_three_lane_net(tmp_path))
    # The ego starts in the middle lane (e_1, y = -4.8) and changes right to e_0 (y = -8.0) at
    # 5 m/s; a car in the left lane (e_2), 6 m behind at the same speed, is told to change
    # into the middle lane halfway through: SUMO lets it only into an empty lane there.
    route = plan_route(network, (80.0, -4.8), (500.0, -4.8))
    assert route.start_lane.id == "e_1"
    params = VehicleParams()
    with SumoSession(SessionConfig(net_file=network.path)) as session:
        api = session.api
        ego = Ego(session, params, EgoMode.MOVED, network=network)
        if not shadow:
            ego.shadow = None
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
            # In a lane: at least MIN_DEPTH (0.3 m) past its edge at y = -6.4.
            in_middle = y_corners.max() > -6.4 + MIN_DEPTH
            in_right = y_corners.min() < -6.4 - MIN_DEPTH
            lanes.append((api.vehicle.getLaneID(EGO_ID), in_middle, in_right,
                          api.vehicle.getLaneID(SHADOW_ID)
                          if SHADOW_ID in api.vehicle.getIDList() else ""))
            if cut_in is None and api.vehicle.getLaneID("car") == "e_1":
                cut_in = (k, in_middle)
        if shadow:
            # SUMO has the ego, or its shadow, on every lane the body overlaps...
            for lane, in_middle, in_right, shadow_lane in lanes:
                assert (lane == "e_1" or shadow_lane == "e_1") == in_middle
                assert (lane == "e_0" or shadow_lane == "e_0") == in_right
            assert any(s for *_, s in lanes) and lanes[-1][3] == ""  # ... and no more
            # The car waited until the ego had left the middle lane.
            assert cut_in is None or not cut_in[1]
        else:
            assert cut_in is not None and cut_in[1], lanes  # the class this fixes, reproduced


def test_a_kerb_strip_is_no_lane_for_the_mapping_or_the_shadow(tmp_path: Path) -> None:
    """Town10HD seed-4500 route 1: the ego stood at 56 deg to its lane, its front over a
    0.5 m kerb strip and its rear in the next lane. Nearest the front was the strip's
    centreline: the ego counted as mapped there, the shadow went onto the ego's own lane, and
    a car in the lane of its rear drove into it."""
    (tmp_path / "k.nod.xml").write_text(
        '<nodes><node id="a" x="0" y="0"/><node id="b" x="300" y="0"/></nodes>')
    (tmp_path / "k.edg.xml").write_text(
        '<edges><edge id="k" from="a" to="b" numLanes="3" speed="20">'
        '<lane index="0" allow="pedestrian" width="0.5"/>'
        '<lane index="1" width="3.5"/><lane index="2" width="3.5"/></edge></edges>')
    net = tmp_path / "k.net.xml"
    subprocess.run([str(sumo_binary("netconvert")), "-n", str(tmp_path / "k.nod.xml"),
                    "-e", str(tmp_path / "k.edg.xml"), "-o", str(net), "--no-warnings"],
                   check=True, capture_output=True)
    network = RoadNetwork.load(net)
    kerb, own, beside = (network.lane(f"k_{i}") for i in range(3))
    from udmc_sumo.sim.ego_shadow import EgoShadow

    shadow = EgoShadow(None, "ego_type", network)  # type: ignore[arg-type]
    assert [ln.id for ln in shadow.lanes_around(own.id)] == [own.id, beside.id]
    # Heading 56 deg to the right of the lane, the front on the kerb strip's centreline.
    yaw = math.radians(-56.0)
    front = np.array(kerb.position(100.0))
    centre = front - 2.345 * np.array([math.cos(yaw), math.sin(yaw)])
    corners = body_corners(*centre, yaw, 4.69, 1.85)
    found = shadow_point(shadow.lanes_around(own.id), front, corners)
    assert found is not None and found[0].id == beside.id
    # Counting the strip as a lane, the shadow went onto the ego's own lane.
    wrong = shadow_point([kerb, own, beside], front, corners)
    assert wrong is not None and wrong[0].id == own.id
