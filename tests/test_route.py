"""Global path (lane graph + A*), the smoothed reference path, the horizon reference and the lane
lines with their virtual fields, on the built-in networks (points from networks/README.md) and,
when available, CARLA's Town03 with the paper's four routes."""

from __future__ import annotations

import math
import subprocess
import time
from pathlib import Path

import numpy as np
import pytest

from udmc_sumo.angles import wrap_angle
from udmc_sumo.control.reference import SpeedProfileConfig, reference_horizon, speed_profile
from udmc_sumo.maps.lane_graph import GraphConfig, LaneGraph, Waypoint
from udmc_sumo.maps.lane_lines import LaneLineConfig, lane_lines
from udmc_sumo.maps.network import RoadNetwork
from udmc_sumo.maps.opendrive.convert import convert
from udmc_sumo.maps.reference_path import PathConfig, ReferencePath
from udmc_sumo.resources import data_dirs
from udmc_sumo.scenario import load_scenario
from udmc_sumo.sumo_install import sumo_binary, sumo_home

NETWORKS = Path(__file__).resolve().parents[1] / "networks"
TOWN03 = next((d / "carla" / "Town03.xodr" for d in data_dirs()
               if (d / "carla" / "Town03.xodr").is_file()), None)

# (start, start heading, goal) of the ego in networks/README.md.
EGO = {
    "ml_acc": ((30.0, -5.25), 0.0, (413.75, 80.0)),
    "roundabout": ((5.25, -100.0), math.pi / 2, (5.25, 100.0)),
    "sig_inter": ((1.75, -72.0), math.pi / 2, (-52.0, 1.75)),
    "mix_t_u": ((40.0, -1.75), 0.0, (70.0, 1.75)),
}


@pytest.fixture(scope="module")
def nets(tmp_path_factory: pytest.TempPathFactory) -> dict[str, RoadNetwork]:
    cache = tmp_path_factory.mktemp("net-cache")
    return {n: RoadNetwork.load(convert(NETWORKS / f"{n}.xodr", cache)) for n in EGO}


@pytest.fixture(scope="module")
def graphs(nets: dict[str, RoadNetwork]) -> dict[str, LaneGraph]:
    return {n: LaneGraph.build(net) for n, net in nets.items()}


@pytest.fixture(scope="module")
def paths(graphs: dict[str, LaneGraph]) -> dict[str, ReferencePath]:
    return {n: ReferencePath(graphs[n].astar(EGO[n][0], EGO[n][2], EGO[n][1])) for n in EGO}


def _lane_ids(wps: list[Waypoint]) -> list[str]:
    out: list[str] = []
    for w in wps:
        if not out or out[-1] != w.lane.id:
            out.append(w.lane.id)
    return out


def _max_lane_offset(path: ReferencePath) -> float:
    """Largest distance of the path from the centreline of the lane it is on, away from lane
    changes."""
    worst = 0.0
    for s, xy in zip(path.sample_s, path.sample_xy, strict=True):
        if any(a - 1.0 <= s <= b + 1.0 for a, b in path.lane_change_spans):
            continue
        worst = max(worst, path.lane_at(float(s)).distance(xy))
    return worst


def _heading_jumps(path: ReferencePath) -> np.ndarray:
    return np.abs([wrap_angle(d) for d in np.diff(path.heading_at(path.sample_s))])


# -- configs -----------------------------------------------------------------------------------
@pytest.mark.parametrize(("make", "name"), [
    (lambda: GraphConfig(change_length=0.0), "change_length"),
    (lambda: GraphConfig(change_cost=-1.0), "change_cost"),
    (lambda: GraphConfig(min_change_length=50.0), "min_change_length"),
    (lambda: PathConfig(sample_step=0.0), "sample_step"),
    (lambda: PathConfig(smoothing=-1.0), "smoothing"),
    (lambda: SpeedProfileConfig(a_max=float("nan")), "a_max"),
    (lambda: SpeedProfileConfig(d_max=-3.0), "d_max"),
    (lambda: LaneLineConfig(turn_angle=0.0), "turn_angle"),
    (lambda: LaneLineConfig(turn_angle=4.0), "turn_angle"),
    (lambda: LaneLineConfig(max_tilt=2.0), "max_tilt"),
    (lambda: LaneLineConfig(vclass=""), "vclass"),
    (lambda: GraphConfig(vclass="car"), "vclass"),
    (lambda: PathConfig(window=float("inf")), "window"),
])
def test_configs_reject_bad_values_naming_the_field(make, name: str) -> None:
    with pytest.raises(ValueError, match=name):
        make()


# -- lane graph and A* ---------------------------------------------------------------------------
def test_astar_ml_acc_changes_to_the_left_lane_before_the_left_turn(
        nets: dict[str, RoadNetwork], graphs: dict[str, LaneGraph]) -> None:
    net, graph = nets["ml_acc"], graphs["ml_acc"]
    start, heading, goal = EGO["ml_acc"]
    wps = graph.astar(start, goal, heading)
    lanes = _lane_ids(wps)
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
    assert _lane_ids(wps) == ["-1_0", ":100_4_0", "2_0"]


def test_astar_snaps_by_heading_not_distance_alone(graphs: dict[str, LaneGraph]) -> None:
    # Midway between the westbound lanes' centre line and the eastbound left lane: the heading
    # decides which direction the path starts in.
    east = graphs["ml_acc"].astar((100.0, 0.0), (380.0, -1.75), 0.0)
    assert east[0].lane.id == "-1_1" and east[-1].lane.id == "-1_1"
    west = graphs["ml_acc"].astar((300.0, 0.0), (100.0, 1.75), math.pi)
    assert west[0].lane.id == "1_1" and _lane_ids(west) == ["1_1"]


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


# -- reference path ------------------------------------------------------------------------------
@pytest.mark.parametrize("name", ["roundabout", "mix_t_u", "sig_inter", "ml_acc"])
def test_path_follows_the_lanes(paths: dict[str, ReferencePath], name: str) -> None:
    path = paths[name]
    assert _max_lane_offset(path) < 0.3
    # Smoothing keeps the path on course: curvature well below a 5 m radius anywhere.
    assert np.max(np.abs(path.sample_curvature)) < 0.2


def test_path_passes_through_the_route_lanes(paths: dict[str, ReferencePath]) -> None:
    lanes = {paths["roundabout"].lane_at(float(s)).id for s in paths["roundabout"].sample_s}
    assert {"-4_0", "-8_0", "-5_0", "2_0"} <= lanes
    lanes = {paths["mix_t_u"].lane_at(float(s)).id for s in paths["mix_t_u"].sample_s}
    assert {"-1_1", ":100_4_0", "-2_1", "-5_1", "-4_1", ":100_3_0", "1_1"} <= lanes


@pytest.mark.parametrize(("name", "start", "heading", "goal"), [
    ("ml_acc", (380.0, 1.75), math.pi, (20.0, 1.75)),       # westbound, heading +-pi
    ("ml_acc", (30.0, -5.25), 0.0, (410.25, -100.0)),       # right turn, then -pi/2
    ("mix_t_u", *EGO["mix_t_u"]),                            # U-turn through +-pi
    ("roundabout", *EGO["roundabout"]),
])
def test_heading_is_continuous_and_follows_the_lane(nets: dict[str, RoadNetwork], name: str,
                                                    start, heading, goal) -> None:
    path = ReferencePath.from_route(nets[name], (start, goal), heading)
    assert np.max(_heading_jumps(path)) < 0.1
    # On straight normal lanes the heading is the lane's, whatever its sign (no freezing).
    checked = 0
    for s in path.sample_s[::8]:
        lane = path.lane_at(float(s))
        if lane.is_internal or abs(path.curvature(float(s))) > 1e-3:
            continue
        ls, _ = lane.local_coordinates(path.position(float(s)))
        err = wrap_angle(path.heading_at(float(s)) - lane.heading_at(min(max(ls, 0), lane.length)))
        assert abs(err) < 0.02, (s, lane.id)
        checked += 1
    assert checked > 20
    if name == "ml_acc" and heading == math.pi:
        assert abs(abs(path.heading_at(100.0)) - math.pi) < 1e-3
    if goal == (410.25, -100.0):
        assert path.heading_at(path.end_s) == pytest.approx(-math.pi / 2, abs=1e-3)


def test_waypoint_thinning_drops_near_duplicates_by_spacing_not_origin(
        nets: dict[str, RoadNetwork]) -> None:
    # Westbound towards the origin (every point nearer to it than the last): all points stay.
    lane = nets["ml_acc"].lane("1_1")
    wps = [Waypoint(lane, s, *lane.position(s), lane.heading_at(s)) for s in range(0, 101, 2)]
    wps.insert(10, Waypoint(lane, 18.1, *lane.position(18.1), lane.heading_at(18.1)))
    path = ReferencePath(wps)
    assert len(path.waypoints) == len(wps) - 1
    assert path.length == pytest.approx(100.0, abs=1e-6)


def test_projection(paths: dict[str, ReferencePath]) -> None:
    path = paths["roundabout"]
    for s in (5.0, 70.0, 110.0, 150.0, 200.0):
        p = path.position(s)
        h = path.heading_at(s)
        q = p + 0.8 * np.array([-math.sin(h), math.cos(h)])
        s_est, d = path.local_coordinates(q)
        assert s_est == pytest.approx(s, abs=0.05) and d == pytest.approx(0.8, abs=0.02)
        assert path.local_coordinates(p - (q - p), s_hint=s - 2.0)[1] == pytest.approx(-0.8,
                                                                                     abs=0.02)


def test_lane_frame_verbs_match_a_lane(paths: dict[str, ReferencePath]) -> None:
    # The path answers in its frame as a Lane does in its own: position(s, r) and
    # local_coordinates are inverse, r positive to the left of heading_at.
    path = paths["sig_inter"]
    s = np.array([3.0, 40.0, 70.0, 100.0])
    for r in (-1.2, 0.0, 0.9):
        pts = path.position(s, r)
        assert pts.shape == (4, 2)
        for si, p in zip(s, pts, strict=True):
            s_est, r_est = path.local_coordinates(p, s_hint=float(si))
            assert s_est == pytest.approx(si, abs=0.05) and r_est == pytest.approx(r, abs=0.02)
    h = path.heading_at(70.0)
    left = path.position(70.0, 1.5) - path.position(70.0)
    assert left == pytest.approx(1.5 * np.array([-math.sin(h), math.cos(h)]))
    assert path.position(70.0, np.array(0.0)) == pytest.approx(path.position(70.0))
    # width_at: the width of the lane the path is on, scalar or per s.
    assert path.width_at(40.0) == path.lane_at(40.0).width
    widths = path.width_at(s)
    assert widths.shape == (4,)
    assert widths.tolist() == [path.lane_at(float(v)).width for v in s]


def test_projection_with_hint_never_jumps_to_the_other_pass(
        paths: dict[str, ReferencePath]) -> None:
    path = paths["mix_t_u"]
    uturn = [float(s) for s in path.sample_s if path.lane_at(float(s)).id == "-5_1"]
    u0, u1 = uturn[0], uturn[-1]
    assert u1 - u0 > 20.0

    def point(s: float, d: float) -> np.ndarray:
        h = path.heading_at(s)
        return path.position(s) + d * np.array([-math.sin(h), math.cos(h)])

    # Drive the whole path 2 m left of it (towards the other pass at the T, towards the U-turn's
    # centre): with the previous s as hint, s follows the truth everywhere.
    s_hint = 0.0
    for s in np.arange(0.0, path.end_s, 0.5):
        s_est, d = path.local_coordinates(point(float(s), 2.0), s_hint=s_hint)
        assert s_est == pytest.approx(s, abs=0.3) and d == pytest.approx(2.0, abs=0.1)
        s_hint = s_est
    # Points 9 m left of the leg before the U-turn are nearer the leg after it (16 m apart):
    # without a hint they project there; with one they stay.
    for s in (u0 - 12.0, u0 - 8.0):
        assert path.local_coordinates(point(s, 9.0))[0] > u1
        assert path.local_coordinates(point(s, 9.0), s_hint=s - 0.5)[0] == pytest.approx(s, abs=0.3)
    # Inside the U-turn, near its centre.
    s_hint = u0 - 1.0
    for s in np.arange(u0, u1, 0.5):
        s_est, _ = path.local_coordinates(point(float(s), 7.0), s_hint=s_hint)
        assert s_est == pytest.approx(s, abs=0.5)
        s_hint = s_est


# -- horizon reference -----------------------------------------------------------------------
def test_horizon_from_standstill_advances_with_bounded_acceleration(
        paths: dict[str, ReferencePath]) -> None:
    path, cfg, dt = paths["ml_acc"], SpeedProfileConfig(a_max=2.0), 0.05
    ref = reference_horizon(path, 100.0, 0.0, 12.5, n=10, dt=dt, config=cfg)
    assert ref.shape == (11, 6) and np.all(ref[:, 4:] == 0.0)
    assert ref[0, :2] == pytest.approx(path.position(100.0))
    s, v = speed_profile(path, 100.0, 0.0, 12.5, n=10, dt=dt, config=cfg)
    assert np.all(np.diff(s) > 0.0)  # the points move, unlike a collapsed reference
    assert np.all(np.diff(v) <= cfg.a_max * dt + 1e-9)
    assert v == pytest.approx(np.arange(11) * cfg.a_max * dt)
    assert s[-1] - s[0] == pytest.approx(0.5 * cfg.a_max * (10 * dt) ** 2, rel=1e-6)
    assert np.all(np.diff(ref[:, 0]) > 0.0)


def test_horizon_at_target_speed_is_spaced_by_it(paths: dict[str, ReferencePath]) -> None:
    path = paths["ml_acc"]
    ref = reference_horizon(path, 150.0, 12.5, 12.5, n=10, dt=0.05)
    steps = np.hypot(*np.diff(ref[:, :2], axis=0).T)
    assert steps == pytest.approx(np.full(10, 12.5 * 0.05), abs=1e-3)
    assert ref[:, 3] == pytest.approx(np.full(11, 12.5))
    # Faster than the target: slows down at d_max, not at once.
    _, v = speed_profile(path, 150.0, 15.0, 12.5, n=10, dt=0.05)
    assert np.diff(v) == pytest.approx(np.full(10, -3.0 * 0.05))


def test_horizon_stops_at_the_goal(paths: dict[str, ReferencePath]) -> None:
    path, cfg, dt = paths["ml_acc"], SpeedProfileConfig(d_max=3.0), 0.05
    s, v = speed_profile(path, path.end_s - 30.0, 12.5, 12.5, n=400, dt=dt, config=cfg)
    assert np.all(s <= path.end_s + 1e-9) and np.all(np.diff(s) >= 0.0)
    assert np.all(np.diff(v) >= -cfg.d_max * dt - 1e-9)
    assert v[-1] == 0.0 and s[-1] == pytest.approx(path.end_s, abs=0.05)
    # It slows well before the goal and never speeds up on the way there.
    assert np.all(np.diff(v[v < 12.5]) <= 1e-9)
    assert v[np.searchsorted(s, path.end_s - 5.0)] < math.sqrt(2 * cfg.d_max * 5.0) + 0.2


def test_horizon_slows_for_curvature(paths: dict[str, ReferencePath]) -> None:
    cfg = SpeedProfileConfig(a_lat_max=2.0)
    for name in ("roundabout", "ml_acc", "mix_t_u"):
        path = paths[name]
        for s0 in np.arange(0.0, path.end_s - 5.0, 7.0):
            s, v = speed_profile(path, float(s0), 8.0, 20.0, n=10, dt=0.05, config=cfg)
            limit = np.sqrt(cfg.a_lat_max / np.maximum(np.abs(path.curvature(s)), 1e-9))
            # Row 0 is the current speed; after it the profile brakes at d_max towards the limit.
            assert np.all(v[1:] <= np.maximum(limit[1:], v[:-1] - cfg.d_max * 0.05) + 0.05)
    # On the ring (r ~ 26.75 m) the reference speed settles at sqrt(a_lat * r) ~ 7.3 m/s.
    ring = paths["roundabout"]
    s_ring = next(float(s) for s in ring.sample_s if ring.lane_at(float(s)).id == "-5_0") + 3.0
    _, v = speed_profile(ring, s_ring, 7.0, 20.0, n=10, dt=0.05, config=cfg)
    assert 6.0 < v[-1] < 8.0


def test_horizon_yaw_is_continuous_across_pi(nets: dict[str, RoadNetwork]) -> None:
    path = ReferencePath.from_route(nets["ml_acc"], ((380.0, 1.75), (20.0, 1.75)), math.pi)
    ref = reference_horizon(path, 100.0, 10.0, 12.5)
    assert np.max(np.abs(np.diff(ref[:, 2]))) < 1e-3
    assert abs(abs(ref[0, 2]) - math.pi) < 1e-3


# -- lane lines ------------------------------------------------------------------------------
def test_lane_lines_ml_acc_right_lane(nets: dict[str, RoadNetwork]) -> None:
    net = nets["ml_acc"]
    path = ReferencePath.from_route(net, ((30.0, -5.25), (380.0, -5.25)), 0.0)
    lines = lane_lines(path, net, [10.0, 100.0, 300.0], slots=4)
    # Eastbound lanes at y = -5.25 (ours) and -1.75: opposing boundary y = 0, broken y = -3.5,
    # road edge y = -7.
    assert lines.offset == pytest.approx(np.tile([5.25, 1.75, -1.75, 0.0], (3, 1)), abs=1e-6)
    assert lines.kind.tolist() == [[2, 1, 2, 0]] * 3
    assert lines.lane_width == pytest.approx([3.5] * 3)
    assert lines.own_left == pytest.approx([1.75] * 3) and lines.own_right == pytest.approx(
        [-1.75] * 3)
    assert not lines.virtual.any() and not lines.turn.any()
    # Fewer slots keep the lines nearest the path.
    assert lane_lines(path, net, [100.0], slots=2).offset[0] == pytest.approx([1.75, -1.75])


def test_lane_lines_follow_the_path_offset_from_the_lane(nets: dict[str, RoadNetwork]) -> None:
    net = nets["ml_acc"]
    lane = net.lane("-1_0")
    wps = [Waypoint(lane, s, *lane.position(s, 0.3), 0.0) for s in np.arange(50.0, 151.0, 2.0)]
    path = ReferencePath(wps)
    lines = lane_lines(path, net, [20.0, 50.0])
    assert lines.offset[:, :3] == pytest.approx(np.tile([4.95, 1.45, -2.05], (2, 1)), abs=1e-6)
    assert lines.own_left == pytest.approx([1.45, 1.45]) and lines.own_right == pytest.approx(
        [-2.05, -2.05])


def test_lane_lines_follow_the_curved_ring(paths: dict[str, ReferencePath],
                                           nets: dict[str, RoadNetwork]) -> None:
    path, net = paths["roundabout"], nets["roundabout"]
    ring = [float(s) for s in path.sample_s[::4] if path.lane_at(float(s)).id in ("-8_0", "-5_0")]
    lines = lane_lines(path, net, ring)
    assert len(ring) > 10
    for i, s in enumerate(ring):
        lane = path.lane_at(s)
        _, r = lane.local_coordinates(path.position(s))
        # Outer ring lane: left the inner lane (broken) and its edge, right the ring's edge.
        assert lines.offset[i, :3] == pytest.approx(np.array([5.25, 1.75, -1.75]) - r, abs=0.02)
        # SUMO calls going on round the ring straight (no lock on -8_0, though the heading turns
        # by 60 deg across junction 10) and leaving it at junction 20 a right turn (-5_0 locked).
        assert lines.turn[i] == (0 if lane.id == "-8_0" else -1)
        assert lines.kind[i].tolist() == [2, 1 if lane.id == "-8_0" else 2, 2, 0]
    assert {path.lane_at(s).id for s in ring} == {"-8_0", "-5_0"}


def test_lane_lines_sig_inter_solid_section_and_turn_lock(paths: dict[str, ReferencePath],
                                                          nets: dict[str, RoadNetwork]) -> None:
    path, net = paths["sig_inter"], nets["sig_inter"]
    entry = path.junction_spans[0][0]  # the stop line
    before, last30 = [entry - 55.0, entry - 40.0], [entry - 25.0, entry - 10.0, entry - 2.0]
    # The left-turn lane's right line: broken for 90 m, solid over the last 30 m.
    plain = lane_lines(path, net, before + last30, config=LaneLineConfig(turn_lookahead=0.0))
    assert plain.kind[:, 1].tolist() == [1, 1, 2, 2, 2]
    assert plain.offset[:, 1] == pytest.approx([-1.75] * 5, abs=0.05)
    lines = lane_lines(path, net, before + last30)
    assert lines.kind[:, 1].tolist() == [1, 1, 2, 2, 2]
    assert lines.turn.tolist() == [0, 0, 1, 1, 1]


def test_lane_lines_turn_vpf_locks_the_turning_lane(paths: dict[str, ReferencePath],
                                                    nets: dict[str, RoadNetwork]) -> None:
    path, net = paths["ml_acc"], nets["ml_acc"]
    entry = path.junction_spans[0][0]
    s = [entry - 45.0, entry - 31.0, entry - 25.0, entry - 3.0]
    lines = lane_lines(path, net, s)
    # In the left lane before the left turn: left the opposing boundary, right the broken line
    # to the right lane, locked (non-crossable) within the last 30 m.
    assert lines.offset[:, :2] == pytest.approx(np.tile([1.75, -1.75], (4, 1)), abs=0.05)
    assert lines.kind[:, 1].tolist() == [1, 1, 2, 2]
    assert lines.turn.tolist() == [0, 0, 1, 1]
    unlocked = lane_lines(path, net, s, config=LaneLineConfig(turn_lookahead=0.0))
    assert unlocked.kind[:, 1].tolist() == [1, 1, 1, 1]
    # No lock while the lane change into the turning lane is still ahead ...
    change_start, change_end = path.lane_change_spans[-1]
    far = LaneLineConfig(turn_lookahead=entry - change_start + 5.0)
    assert lane_lines(path, net, [change_start + 1.0], config=far).turn.tolist() == [0]
    # ... but once the path is on the turning lane, also while it finishes the change.
    approach = path.road_lane_at(entry - 1.0)
    on = next(float(x) for x in np.linspace(change_start, change_end, 50)
              if path.road_lane_at(float(x)) is approach)
    assert on < change_end
    assert lane_lines(path, net, [on], config=far).turn.tolist() == [1]


def test_lane_lines_vpf_inside_junctions(paths: dict[str, ReferencePath],
                                         nets: dict[str, RoadNetwork]) -> None:
    for name in ("ml_acc", "sig_inter", "roundabout"):
        path, net = paths[name], nets[name]
        for entry, exit_s, _ in path.junction_spans:
            s = [entry + 0.3 * (exit_s - entry), entry + 0.6 * (exit_s - entry)]
            lines = lane_lines(path, net, s, config=LaneLineConfig(r_offset=0.25))
            w = path.lane_at(s[0]).width
            assert lines.virtual.all()
            assert lines.offset[:, :2] == pytest.approx(np.tile([w / 2 + 0.25, -w / 2 - 0.25],
                                                                (2, 1)))
            assert lines.kind.tolist() == [[2, 2, 0, 0]] * 2


def test_lane_lines_vpf_where_the_lane_runs_elsewhere(paths: dict[str, ReferencePath],
                                                      nets: dict[str, RoadNetwork]) -> None:
    # Mid lane change the path crosses its lane at a few degrees: real lines by default; a lane
    # more than max_tilt off the path's heading gets the VPF around the path instead.
    path, net = paths["ml_acc"], nets["ml_acc"]
    a, b = path.lane_change_spans[0]
    s = [0.5 * (a + b)]
    assert not lane_lines(path, net, s).virtual.any()
    steep = lane_lines(path, net, s, config=LaneLineConfig(max_tilt=math.radians(0.5)))
    w = path.road_lane_at(s[0]).width
    assert steep.virtual.all()
    assert steep.offset[0, :2] == pytest.approx([w / 2 + 0.25, -w / 2 - 0.25])
    assert steep.kind[0].tolist() == [2, 2, 0, 0]


def test_paths_leave_the_start_and_reach_the_goal_along_their_lanes(
        paths: dict[str, ReferencePath]) -> None:
    for name, path in paths.items():
        first, last = path.waypoints[0], path.waypoints[-1]
        assert abs(wrap_angle(path.heading_at(0.0) - first.heading)) < 1e-3, name
        assert abs(wrap_angle(path.heading_at(path.end_s) - last.heading)) < 1e-3, name


def test_short_links_are_not_junctions(paths: dict[str, ReferencePath],
                                       nets: dict[str, RoadNetwork]) -> None:
    # mix_t_u joins its roads 2-5-4 directly (0.4-0.5 m links); sig_inter's lane sections meet
    # in 0.1 m links. The road's lines carry on there.
    path, net = paths["mix_t_u"], nets["mix_t_u"]
    assert len(path.junction_spans) == 2  # the T-junction, twice
    link = next(float(s) for s in path.sample_s if path.lane_at(float(s)).id == "-5_1")
    lines = lane_lines(path, net, [link - 0.1, link + 0.1])
    assert not lines.virtual.any()
    assert lines.kind.tolist() == [[2, 2, 0, 0]] * 2
    assert np.abs(lines.offset[:, :2]).max() < 1.75 + 0.15
    assert len(paths["sig_inter"].junction_spans) == 1


# -- Town03 ----------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def town03(tmp_path_factory: pytest.TempPathFactory) -> tuple[RoadNetwork, LaneGraph, float]:
    if TOWN03 is None:
        pytest.skip("CARLA Town03.xodr not found in ../shared/data/carla or $UDMC_SUMO_DATA")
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
    assert np.max(_heading_jumps(path)) < 0.1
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
