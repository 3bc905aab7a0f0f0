"""Lane graph, reference path and lane lines on CARLA's Town03 with the paper's four routes
(skipped without the shared map)."""

from __future__ import annotations

import math
import time

import numpy as np
import pytest
from udmc_testing import TOWN03, TOWN03_MISSING, heading_jumps

from udmc_sumo.angles import wrap_angle
from udmc_sumo.maps.lane_graph import LaneGraph
from udmc_sumo.maps.lane_lines import lane_lines
from udmc_sumo.maps.network import RoadNetwork
from udmc_sumo.maps.opendrive.convert import convert
from udmc_sumo.maps.reference_path import ReferencePath
from udmc_sumo.scenario import load_scenario


@pytest.fixture(scope="module")
def town03(tmp_path_factory: pytest.TempPathFactory) -> tuple[RoadNetwork, LaneGraph, float]:
    if TOWN03 is None:
        pytest.skip(TOWN03_MISSING)
    net = RoadNetwork.load(convert(TOWN03, tmp_path_factory.mktemp("town03")))
    t0 = time.perf_counter()
    graph = LaneGraph.build(net)
    return net, graph, time.perf_counter() - t0


def test_town03_graph_builds_quickly(town03: tuple[RoadNetwork, LaneGraph, float]) -> None:
    _, graph, seconds = town03
    assert seconds < 2.0
    assert graph.num_nodes > 5000 and graph.num_edges > graph.num_nodes


@pytest.mark.parametrize("name", ["town03_ml_acc", "town03_roundabout", "town03_sig_inter",
                                  "town03_mix_t_u"])
def test_town03_paper_routes(town03: tuple[RoadNetwork, LaneGraph, float], name: str) -> None:
    net, graph, _ = town03
    sc = load_scenario(name).in_map_frame(net.net_offset)
    start, goal = (sc.ego.start.x, sc.ego.start.y), (sc.ego.goal.x, sc.ego.goal.y)
    t0 = time.perf_counter()
    wps = graph.astar(start, goal, sc.ego.start_heading)
    search = time.perf_counter() - t0
    assert search < 0.1
    path = ReferencePath(wps)
    route = net.route(start, goal, start_heading=sc.ego.start_heading)
    edges: list[str] = []
    for w in wps:
        if not w.lane.is_internal and (not edges or edges[-1] != w.lane.edge_id):
            edges.append(w.lane.edge_id)
    assert edges == list(route.edges)
    assert math.dist(wps[0].xy, start) < 0.5 and math.dist(wps[-1].xy, goal) < 5.0
    assert path.length > 50.0
    # Smooth and drivable: no reversal spurs (Town03's road 66 overshoots 53/54), no kinks.
    assert np.max(np.abs(path.sample_curvature)) < 0.3
    assert np.max(heading_jumps(path)) < 0.1
    assert path.local_coordinates(path.position(path.end_s / 2))[0] == pytest.approx(path.end_s / 2,
                                                                             abs=0.05)
    lines = lane_lines(path, net, np.linspace(0.0, path.end_s, 40))
    assert (lines.kind[:, :2] > 0).all() and (lines.own_left > lines.own_right).all()
    # The start is along the start lane, also where a lane change begins at once (sig_inter:
    # its next knot is 23 m away, and a free spline end tilted the start by 28 deg).
    assert abs(wrap_angle(path.heading_at(0.0) - wps[0].heading)) < 1e-3


@pytest.mark.parametrize("name", ["town03_ml_acc", "town03_roundabout", "town03_sig_inter",
                                  "town03_mix_t_u"])
def test_town03_paths_stay_on_the_road(town03: tuple[RoadNetwork, LaneGraph, float],
                                       name: str) -> None:
    # A car on the path keeps its wheels on the road (a lane or a junction): also where
    # netconvert ran road 66 on past road 53 and the path cuts across (trim_overshoots).
    net, graph, _ = town03
    sc = load_scenario(name).in_map_frame(net.net_offset)
    path = ReferencePath(graph.astar((sc.ego.start.x, sc.ego.start.y),
                                     (sc.ego.goal.x, sc.ego.goal.y), sc.ego.start_heading))
    s = np.arange(0.0, path.end_s, 0.5)
    xy, h = path.position(s), path.heading_at(s)
    fwd, left = np.c_[np.cos(h), np.sin(h)], np.c_[-np.sin(h), np.cos(h)]
    off = []
    for lon, lat in ((1.4, 0.9), (1.4, -0.9), (-1.4, 0.9), (-1.4, -0.9)):
        for i, p in enumerate(xy + lon * fwd + lat * left):
            on = any(m.inside and m.lane.is_vehicle_lane
                     for m in net.locate(p, vclass=None, max_dist=5.0))
            if not on and net.junction_at(p) is None:
                off.append((round(float(s[i]), 1), lon, lat))
    assert not off
