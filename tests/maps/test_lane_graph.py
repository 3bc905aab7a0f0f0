"""Lane graph and A* on the built-in networks (points from networks/README.md)."""

from __future__ import annotations

import math
import subprocess
from pathlib import Path

import pytest
from udmc_testing import EGO, lane_ids

from udmc_sumo.maps.lane_graph import LaneGraph
from udmc_sumo.maps.network import RoadNetwork
from udmc_sumo.maps.reference_path import ReferencePath
from udmc_sumo.sumo_install import sumo_binary, sumo_home


def test_astar_ml_acc_changes_to_the_left_lane_before_the_left_turn(
        nets: dict[str, RoadNetwork], graphs: dict[str, LaneGraph]) -> None:
    net, graph = nets["ml_acc"], graphs["ml_acc"]
    start, heading, goal = EGO["ml_acc"]
    wps = graph.astar(start, goal, heading)
    lanes = lane_ids(wps)
    assert lanes[0] == "-1_0" and lanes[-1] == "-3_0"
    assert lanes == ["-1_0", "-1_1", ":100_5_0", "-3_0"]
    vias = [w.via for w in wps]
    assert vias.count("left") == 1 and "right" not in vias
    change = vias.index("left")
    junction = next(i for i, w in enumerate(wps) if w.lane.is_internal)
    assert change < junction and wps[junction - 1].lane.id == "-1_1"
    # The path begins and ends at the points' projections on their lanes.
    assert (wps[0].x, wps[0].y) == pytest.approx(start, abs=1e-6)
    assert (wps[-1].x, wps[-1].y) == pytest.approx(goal, abs=1e-6)
    route = net.route(start, goal, start_heading=heading)
    assert ReferencePath(wps).length == pytest.approx(route.length_m, abs=3.0)


def test_astar_changes_lanes_only_when_needed(graphs: dict[str, LaneGraph]) -> None:
    wps = graphs["ml_acc"].astar((30.0, -5.25), (380.0, -5.25), 0.0)
    assert {w.lane.id for w in wps} == {"-1_0"}
    assert all(w.via in ("start", "lane", "goal") for w in wps)
    # Right turn at the T from the right lane: no change either.
    wps = graphs["ml_acc"].astar((30.0, -5.25), (410.25, -60.0), 0.0)
    assert lane_ids(wps) == ["-1_0", ":100_4_0", "2_0"]


def test_astar_snaps_by_heading_not_distance_alone(graphs: dict[str, LaneGraph]) -> None:
    # Midway between the westbound lanes' centre line and the eastbound left lane: the heading
    # decides which direction the path starts in.
    east = graphs["ml_acc"].astar((100.0, 0.0), (380.0, -1.75), 0.0)
    assert east[0].lane.id == "-1_1" and east[-1].lane.id == "-1_1"
    west = graphs["ml_acc"].astar((300.0, 0.0), (100.0, 1.75), math.pi)
    assert west[0].lane.id == "1_1" and lane_ids(west) == ["1_1"]


def test_astar_unreachable_goal_is_a_clear_error(tmp_path: Path) -> None:
    (tmp_path / "n.nod.xml").write_text(
        '<nodes><node id="A" x="0" y="0"/><node id="B" x="100" y="0"/>'
        '<node id="C" x="0" y="50"/><node id="D" x="100" y="50"/></nodes>')
    (tmp_path / "e.edg.xml").write_text(
        '<edges><edge id="AB" from="A" to="B" numLanes="1" speed="13.9"/>'
        '<edge id="CD" from="C" to="D" numLanes="1" speed="13.9"/></edges>')
    out = tmp_path / "apart.net.xml"
    subprocess.run([str(sumo_binary("netconvert")), "-n", str(tmp_path / "n.nod.xml"), "-e",
                    str(tmp_path / "e.edg.xml"), "-o", str(out), "--no-turnarounds", "true",
                    "--no-warnings"], check=True, capture_output=True,
                   env={"SUMO_HOME": str(sumo_home()), "PATH": "/usr/bin"})
    net = RoadNetwork.load(out)
    graph = LaneGraph.build(net)
    ox, oy = net.net_offset  # netconvert normalised the plain-XML coordinates
    with pytest.raises(ValueError, match=r"no lane path .*AB_0.*CD_0"):
        graph.astar((10.0 + ox, oy), (90.0 + ox, 50.0 + oy), 0.0)
    with pytest.raises(ValueError, match="not within 5 m"):
        graph.astar((10.0 + ox, 20.0 + oy), (90.0 + ox, oy))
    assert len(graph.astar((10.0 + ox, oy), (90.0 + ox, oy))) >= 2


def test_path_along_a_network_route_keeps_its_edges(nets: dict[str, RoadNetwork],
                                                    graphs: dict[str, LaneGraph]) -> None:
    for name, (start, heading, goal) in EGO.items():
        route = nets[name].route(start, goal, start_heading=heading)
        path = ReferencePath.from_route(nets[name], route, graph=graphs[name])
        edges: list[str] = []
        for w in graphs[name].astar_route(route):
            if not w.lane.is_internal and (not edges or edges[-1] != w.lane.edge_id):
                edges.append(w.lane.edge_id)
        assert edges == list(route.edges), name
        assert path.waypoints[0].lane is route.start_lane
        assert path.waypoints[-1].lane is route.goal_lane


