"""The built-in networks (``networks/*.xodr``) against their documentation (networks/README.md).

Everything goes through the project's own pipeline: ``opendrive.convert`` (netconvert plus the
road-mark / sidewalk post-processing) and ``RoadNetwork``. The point, route and crosswalk tables
below are copied from networks/README.md: when the README changes, change them too.
"""

from __future__ import annotations

import itertools
import math
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from udmc_sumo.angles import wrap_angle
from udmc_sumo.maps.lane import Lane, LaneMatch, Marking
from udmc_sumo.maps.network import RoadNetwork
from udmc_sumo.maps.opendrive.convert import convert

ROOT = Path(__file__).resolve().parents[2]
NETWORKS = ROOT / "networks"
SCRIPT = ROOT / "scripts" / "make_networks.py"
NAMES = ("ml_acc", "roundabout", "sig_inter", "mix_t_u")

POINT_TOL_M = 0.2
"""A documented point may lie this far from its lane's centreline."""
HEADING_TOL_DEG = 3.0
POS_TOL_M = 0.05
"""The README gives lane positions to 2 decimals."""
ROUTE_LENGTH_TOL_M = 1.0


@pytest.fixture(scope="module")
def nets(tmp_path_factory: pytest.TempPathFactory) -> dict[str, RoadNetwork]:
    """All four networks, converted afresh (own cache dir) and loaded."""
    cache = tmp_path_factory.mktemp("net-cache")
    return {name: RoadNetwork.load(convert(NETWORKS / f"{name}.xodr", cache)) for name in NAMES}


# ------------------------------------------------------------------------------------------
# 1. generator
# ------------------------------------------------------------------------------------------
@pytest.mark.parametrize("hash_seed", ["0", "12345"])
def test_make_networks_reproduces_committed_files(tmp_path: Path, hash_seed: str) -> None:
    """Deterministic (also across hash seeds) and networks/ is up to date with the script."""
    env = {**os.environ, "PYTHONHASHSEED": hash_seed}
    proc = subprocess.run([sys.executable, str(SCRIPT), "--out-dir", str(tmp_path)],
                          capture_output=True, text=True, timeout=60, env=env, check=False)
    assert proc.returncode == 0, proc.stderr
    generated = sorted(p.name for p in tmp_path.glob("*.xodr"))
    committed = sorted(p.name for p in NETWORKS.glob("*.xodr"))
    assert generated == committed == sorted(f"{n}.xodr" for n in NAMES)
    stale = [name for name in committed
             if (tmp_path / name).read_bytes() != (NETWORKS / name).read_bytes()]
    assert not stale, f"networks/ out of date, rerun scripts/make_networks.py: {stale}"


# ------------------------------------------------------------------------------------------
# 2. points of the README tables
# ------------------------------------------------------------------------------------------
# (network, point, x, y, heading [deg] or None, kind, SUMO lane, SUMO lane position)
POINTS: tuple[tuple[str, str, float, float, float | None, str, str, float], ...] = (
    ("ml_acc", "ego start", 30.0, -5.25, 0.0, "vehicle", "-1_0", 30.0),
    ("ml_acc", "ego goal", 413.75, 80.0, 90.0, "vehicle", "-3_0", 68.0),
    ("ml_acc", "car L1", 70.0, -1.75, 0.0, "vehicle", "-1_1", 70.0),
    ("ml_acc", "car L2", 130.0, -1.75, 0.0, "vehicle", "-1_1", 130.0),
    ("ml_acc", "car R1", 90.0, -5.25, 0.0, "vehicle", "-1_0", 90.0),
    ("ml_acc", "car R2", 150.0, -5.25, 0.0, "vehicle", "-1_0", 150.0),
    ("ml_acc", "goal left lane", 380.0, -1.75, 0.0, "vehicle", "-1_1", 380.0),
    ("ml_acc", "goal right lane", 380.0, -5.25, 0.0, "vehicle", "-1_0", 380.0),
    ("roundabout", "ego start", 5.25, -100.0, 90.0, "vehicle", "-4_0", 70.0),
    ("roundabout", "ego goal", 5.25, 100.0, 90.0, "vehicle", "2_0", 60.0),
    ("roundabout", "merging car", 60.0, 1.75, 180.0, "vehicle", "-1_1", 110.0),
    ("roundabout", "merging car goal", -100.0, 5.25, 180.0, "vehicle", "3_0", 60.0),
    ("roundabout", "ring car", -16.44, -16.44, 315.0, "vehicle", "-7_1", 6.39),
    ("roundabout", "ring car goal", 1.75, 120.0, 90.0, "vehicle", "2_1", 80.0),
    ("roundabout", "leaving car", 18.915, -18.915, 45.0, "vehicle", "-8_0", 6.37),
    ("roundabout", "leaving car goal", 100.0, -5.25, 0.0, "vehicle", "1_0", 60.0),
    ("sig_inter", "ego start", 1.75, -72.0, 90.0, "vehicle", "-4#0_1", 60.0),
    ("sig_inter", "ego goal", -52.0, 1.75, 180.0, "vehicle", "3#0_1", 10.0),
    ("sig_inter", "west, straight", -50.0, -5.25, 0.0, "vehicle", "-3#0_0", 82.0),
    ("sig_inter", "west, straight goal", 60.0, -5.25, 0.0, "vehicle", "1#0_0", 18.0),
    ("sig_inter", "east, straight", 50.0, 5.25, 180.0, "vehicle", "-1#0_0", 82.0),
    ("sig_inter", "east, straight goal", -60.0, 5.25, 180.0, "vehicle", "3#0_0", 18.0),
    ("sig_inter", "north, straight", -5.25, 50.0, 270.0, "vehicle", "-2#0_0", 82.0),
    ("sig_inter", "north, straight goal", -5.25, -60.0, 270.0, "vehicle", "4#0_0", 18.0),
    ("sig_inter", "north, left", -1.75, 70.0, 270.0, "vehicle", "-2#0_1", 62.0),
    ("sig_inter", "north, left goal", 60.0, -1.75, 0.0, "vehicle", "1#0_1", 18.0),
    ("sig_inter", "east, left", 60.0, 1.75, 180.0, "vehicle", "-1#0_1", 72.0),
    ("sig_inter", "east, left goal", -1.75, -60.0, 270.0, "vehicle", "4#0_1", 18.0),
    ("mix_t_u", "ego start", 40.0, -1.75, 0.0, "vehicle", "-1_1", 40.0),
    ("mix_t_u", "ego goal", 70.0, 1.75, 180.0, "vehicle", "1_1", 30.0),
    ("mix_t_u", "leader", 70.0, -1.75, 0.0, "vehicle", "-1_1", 70.0),
    ("mix_t_u", "leader goal", 40.0, 1.75, 180.0, "vehicle", "1_1", 60.0),
    ("mix_t_u", "pedestrian 1 start", 96.0, 4.5, 180.0, "sidewalk", "1_0", 4.0),
    ("mix_t_u", "pedestrian 1 goal", 96.0, -4.5, 0.0, "sidewalk", "-1_0", 96.0),
    ("mix_t_u", "pedestrian 2 start", 125.0, -4.5, 0.0, "sidewalk", "-2_0", 5.0),
    ("mix_t_u", "pedestrian 2 goal", 125.0, 4.5, 180.0, "sidewalk", "-4_0", 45.96),
)


def _is_sidewalk(lane: Lane) -> bool:
    return lane.allowed == {"pedestrian"} and lane.lane_type == "sidewalk"


def _heading_error_deg(match: LaneMatch, heading_deg: float) -> float:
    """|heading - lane heading| at the point (s clamped to the lane: no extrapolation) [deg]."""
    s = min(max(match.s, 0.0), match.lane.length)
    return abs(math.degrees(wrap_angle(math.radians(heading_deg) - match.lane.heading_at(s))))


@pytest.mark.parametrize(("name", "point", "x", "y", "heading", "kind", "lane_id", "pos"),
                         POINTS, ids=[f"{p[0]}-{p[1]}" for p in POINTS])
def test_documented_point_lies_on_its_lane(nets: dict[str, RoadNetwork], name: str, point: str,
                                           x: float, y: float, heading: float | None, kind: str,
                                           lane_id: str, pos: float) -> None:
    net = nets[name]
    vclass = "pedestrian" if kind == "sidewalk" else "passenger"
    matches = net.locate((x, y), vclass=vclass, max_dist=POINT_TOL_M, include_internal=False)
    right_kind = [m for m in matches
                  if (_is_sidewalk(m.lane) if kind == "sidewalk" else m.lane.is_vehicle_lane)]
    assert right_kind, f"{point}: no {kind} lane within {POINT_TOL_M} m of ({x}, {y})"
    if heading is not None:
        errors = {m.lane.id: round(_heading_error_deg(m, heading), 2) for m in right_kind}
        right_kind = [m for m in right_kind if _heading_error_deg(m, heading) <= HEADING_TOL_DEG]
        assert right_kind, (f"{point}: no {kind} lane near ({x}, {y}) within {HEADING_TOL_DEG} "
                            f"deg of {heading} deg; lane heading errors {errors}")
    best = min(right_kind, key=lambda m: m.distance)
    assert best.lane.id == lane_id, f"{point}: on {best.lane.id}, documented {lane_id}"
    assert best.s == pytest.approx(pos, abs=POS_TOL_M), f"{point}: lane position"


def test_sidewalk_points_are_not_on_vehicle_lanes(nets: dict[str, RoadNetwork]) -> None:
    for name, point, x, y, _, kind, _, _ in POINTS:
        if kind == "sidewalk":
            cars = nets[name].locate((x, y), vclass="passenger", max_dist=1.0)
            assert not cars, f"{point}: a car lane within a sidewalk's half width: {cars}"


# ------------------------------------------------------------------------------------------
# 3. ego routes
# ------------------------------------------------------------------------------------------
# network: (start xy, start heading [deg], goal xy, start lane, goal lane, edges, length [m])
EGO_ROUTES: dict[str, tuple[tuple[float, float], float, tuple[float, float], str, str,
                            tuple[str, ...], float]] = {
    "ml_acc": ((30.0, -5.25), 0.0, (413.75, 80.0), "-1_0", "-3_0", ("-1", "-3"), 460.2),
    "roundabout": ((5.25, -100.0), 90.0, (5.25, 100.0), "-4_0", "2_0",
                   ("-4", "-8", "-5", "2"), 209.8),
    "sig_inter": ((1.75, -72.0), 90.0, (-52.0, 1.75), "-4#0_1", "3#0_1",
                  ("-4#0", "-4#1", "3#1", "3#0"), 122.4),
    "mix_t_u": ((40.0, -1.75), 0.0, (70.0, 1.75), "-1_1", "1_1",
                ("-1", "-2", "-5", "-4", "1"), 261.4),
}


@pytest.mark.parametrize("name", NAMES)
def test_ego_route_edges(nets: dict[str, RoadNetwork], name: str) -> None:
    start, heading, goal, start_lane, goal_lane, edges, _ = EGO_ROUTES[name]
    route = nets[name].route(start, goal, start_heading=math.radians(heading))
    assert route.edges == edges
    assert (route.start_lane.id, route.goal_lane.id) == (start_lane, goal_lane)
    assert route.start_offset_m <= POINT_TOL_M and route.goal_offset_m <= POINT_TOL_M


@pytest.mark.parametrize("name", [
    "ml_acc",
    "roundabout",
    "sig_inter",
    "mix_t_u",
])
def test_ego_route_length(nets: dict[str, RoadNetwork], name: str) -> None:
    start, heading, goal, _, _, _, length = EGO_ROUTES[name]
    route = nets[name].route(start, goal, start_heading=math.radians(heading))
    assert route.length_m == pytest.approx(length, abs=ROUTE_LENGTH_TOL_M)


# ------------------------------------------------------------------------------------------
# 4. markings and the signal
# ------------------------------------------------------------------------------------------
SIG_ARMS = (1, 2, 3, 4)  # east, north, west, south


def test_sig_inter_junction_is_a_traffic_light(nets: dict[str, RoadNetwork]) -> None:
    net = nets["sig_inter"]
    assert net.sumolib_net.getNode("100").getType() == "traffic_light"
    assert [t.getID() for t in net.sumolib_net.getTrafficLights()] == ["100"]
    assert "100" in net.junction_areas
    for other in ("ml_acc", "roundabout", "mix_t_u"):
        assert not nets[other].stop_lines, f"{other} should have no traffic light"


def test_sig_inter_stop_lines_on_all_approaches(nets: dict[str, RoadNetwork]) -> None:
    stops = nets["sig_inter"].stop_lines
    assert {s.tls_id for s in stops} == {"100"}
    assert {s.lane_id for s in stops} == {f"-{k}#1_{i}" for k in SIG_ARMS for i in (0, 1)}
    # Link order of the README: 0-2 north, 3-5 east, 6-8 south, 9-11 west.
    assert sorted(s.link_index for s in stops) == list(range(12))
    by_link = {s.link_index: s for s in stops}
    for first, arm in zip((0, 3, 6, 9), (2, 1, 4, 3), strict=True):
        assert {by_link[first + i].lane_id.split("_")[0] for i in range(3)} == {f"-{arm}#1"}
    assert (by_link[8].lane_id, by_link[8].to_lane) == ("-4#1_1", "3#1_1")  # the ego's left turn
    for s in stops:
        arm = int(s.lane_id[1])
        theta = math.radians(90.0 * (arm - 1))  # direction from the centre to the arm
        x, y = s.xy
        # 12 m from the centre along the arm, pointing at the centre.
        assert x * math.cos(theta) + y * math.sin(theta) == pytest.approx(12.0, abs=0.01)
        assert abs(wrap_angle(s.heading - (theta + math.pi))) < math.radians(0.5)


def test_sig_inter_lane_use(nets: dict[str, RoadNetwork]) -> None:
    """Inner incoming lane: left turn only; outer: straight and right."""
    links: dict[str, set[str]] = {}
    for s in nets["sig_inter"].stop_lines:
        links.setdefault(s.lane_id, set()).add(s.to_lane)
    for k in SIG_ARMS:
        right, straight, left = (k % 4 + 1, (k + 1) % 4 + 1, (k + 2) % 4 + 1)
        assert links[f"-{k}#1_1"] == {f"{left}#1_1"}
        assert links[f"-{k}#1_0"] == {f"{straight}#1_0", f"{right}#1_0"}


@pytest.mark.parametrize("arm", SIG_ARMS)
def test_sig_inter_solid_and_broken_sections(nets: dict[str, RoadNetwork], arm: int) -> None:
    net = nets["sig_inter"]
    # Solid: the last 30 m before the stop line, its own edge; no change either way.
    outer, inner = net.lane(f"-{arm}#1_0"), net.lane(f"-{arm}#1_1")
    assert outer.length == pytest.approx(30.0, abs=0.01)
    assert (outer.left, inner.right) == (Marking.SOLID, Marking.SOLID)
    assert not outer.can_change_left() and not inner.can_change_right()
    assert net.left_of(outer) is inner
    # Broken: the first 90 m; changes allowed both ways.
    outer, inner = net.lane(f"-{arm}#0_0"), net.lane(f"-{arm}#0_1")
    assert outer.length == pytest.approx(90.0, abs=0.01)
    assert (outer.left, inner.right) == (Marking.BROKEN, Marking.BROKEN)
    assert outer.can_change_left() and inner.can_change_right()
    # Both sections: opposing traffic on the left, road edge on the right.
    for sec in (0, 1):
        assert net.lane(f"-{arm}#{sec}_1").left is Marking.OPPOSING
        assert net.lane(f"-{arm}#{sec}_0").right is Marking.ROAD_EDGE
        # Outgoing lanes are broken between them over their whole length.
        assert net.lane(f"{arm}#{sec}_0").can_change_left()
        assert net.lane(f"{arm}#{sec}_1").can_change_right()


@pytest.mark.parametrize("edge", ["-1", "1"])
def test_ml_acc_main_road_markings(nets: dict[str, RoadNetwork], edge: str) -> None:
    net = nets["ml_acc"]
    outer, inner = net.lane(f"{edge}_0"), net.lane(f"{edge}_1")
    assert inner.left is Marking.OPPOSING
    assert (outer.left, inner.right) == (Marking.BROKEN, Marking.BROKEN)
    assert outer.can_change_left() and inner.can_change_right()
    assert outer.right is Marking.ROAD_EDGE
    assert not inner.can_change_left() and not outer.can_change_right()


@pytest.mark.parametrize("name", ["ml_acc", "roundabout"])
def test_no_solid_lines_between_same_direction_lanes(nets: dict[str, RoadNetwork],
                                                     name: str) -> None:
    solid = [ln.id for ln in nets[name].lanes.values()
             if Marking.SOLID in (ln.left, ln.right)]
    assert not solid


# ------------------------------------------------------------------------------------------
# 5. mix_t_u: crosswalks and sidewalks
# ------------------------------------------------------------------------------------------
# crosswalk edge: (x range, y range) of its centreline, from the README table
CROSSWALKS = {
    ":100_c0": ((106.5, 113.5), (8.0, 8.0)),
    ":100_c1": ((118.0, 118.0), (-3.5, 3.5)),
    ":100_c2": ((102.0, 102.0), (-3.5, 3.5)),
}
MIX_EDGES = {"-1", "1", "-2", "-3", "3", "-4", "-5"}


def test_mix_t_u_crosswalks(nets: dict[str, RoadNetwork]) -> None:
    crossings = {ln.edge_id: ln for ln in nets["mix_t_u"].lanes.values()
                 if ln.function == "crossing"}
    assert set(crossings) == set(CROSSWALKS)
    for edge, ((x0, x1), (y0, y1)) in CROSSWALKS.items():
        lane = crossings[edge]
        assert lane.allowed == {"pedestrian"}
        lo, hi = lane.shape.min(axis=0), lane.shape.max(axis=0)
        assert (lo[0], hi[0], lo[1], hi[1]) == pytest.approx((x0, x1, y0, y1), abs=0.1), edge


def _segments_cross(p: np.ndarray, q: np.ndarray) -> bool:
    """Does polyline ``p`` cross polyline ``q``?"""
    def side(o: np.ndarray, a: np.ndarray, b: np.ndarray) -> float:
        return float((a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0]))

    for a, b in itertools.pairwise(p):
        for c, d in itertools.pairwise(q):
            if side(c, d, a) * side(c, d, b) < 0 and side(a, b, c) * side(a, b, d) < 0:
                return True
    return False


@pytest.mark.parametrize("crossing", [":100_c1", ":100_c2"])
def test_mix_t_u_ego_path_crosses_crosswalk_both_ways(nets: dict[str, RoadNetwork],
                                                      crossing: str) -> None:
    net = nets["mix_t_u"]
    walk = net.lane(f"{crossing}_0").shape
    for via in (":100_4_0", ":100_3_0"):  # eastbound into the T, westbound back
        assert net.lane(via).is_vehicle_lane
        assert _segments_cross(net.lane(via).shape, walk), f"{via} does not cross {crossing}"


def test_mix_t_u_sidewalks_are_pedestrian_only(nets: dict[str, RoadNetwork]) -> None:
    net = nets["mix_t_u"]
    edges: dict[str, list[Lane]] = {}
    for ln in net.lanes.values():
        if ln.function == "normal":
            edges.setdefault(ln.edge_id, []).append(ln)
    assert set(edges) == MIX_EDGES
    for edge, lanes in edges.items():
        by_index = {ln.index: ln for ln in lanes}
        assert sorted(by_index) == [0, 1], edge
        sidewalk, road = by_index[0], by_index[1]
        assert sidewalk.lane_type == "sidewalk", edge
        assert sidewalk.allowed == {"pedestrian"}, f"{edge}: sidewalk open to {sidewalk.allowed}"
        assert not sidewalk.is_vehicle_lane
        assert road.is_vehicle_lane and road.lane_type == "driving", edge
        # The kerb line: no lane change onto the sidewalk.
        assert not road.can_change_right()


# ------------------------------------------------------------------------------------------
# 6. roundabout connectivity
# ------------------------------------------------------------------------------------------
ARM_PROBE_R = 100.0
"""Distance of the probe points from the roundabout centre [m] (arms run from 40 to 170 m)."""


def _arm_point(arm: int, inbound: bool) -> tuple[tuple[float, float], float]:
    """Right-lane centre of arm 1-4 (east, north, west, south) and its heading [rad]."""
    theta = math.radians(90.0 * (arm - 1))
    side = 5.25 if inbound else -5.25  # inbound drives towards the centre
    x = ARM_PROBE_R * math.cos(theta) - side * math.sin(theta)
    y = ARM_PROBE_R * math.sin(theta) + side * math.cos(theta)
    return (x, y), theta + (math.pi if inbound else 0.0)


ARM_PAIRS = list(itertools.permutations((1, 2, 3, 4), 2))


@pytest.mark.parametrize(("src", "dst"), ARM_PAIRS, ids=[f"{a}to{b}" for a, b in ARM_PAIRS])
def test_roundabout_inbound_arm_reaches_outbound_arm(nets: dict[str, RoadNetwork], src: int,
                                                     dst: int) -> None:
    net = nets["roundabout"]
    start, heading = _arm_point(src, inbound=True)
    goal, _ = _arm_point(dst, inbound=False)
    route = net.route(start, goal, start_heading=heading)
    # Arm k enters ring road 4+k (-5: 10 -> 20, ...); counter-clockwise to the exit.
    ring = tuple(f"-{5 + (src - 1 + i) % 4}" for i in range((dst - src) % 4))
    assert route.edges == (f"-{src}", *ring, str(dst))
    assert route.start_offset_m < 0.01 and route.goal_offset_m < 0.01


def test_roundabout_is_rotationally_symmetric(nets: dict[str, RoadNetwork]) -> None:
    """Route lengths depend only on how many arms the route passes."""
    net = nets["roundabout"]
    lengths: dict[int, list[float]] = {}
    for src, dst in ARM_PAIRS:
        start, heading = _arm_point(src, inbound=True)
        goal, _ = _arm_point(dst, inbound=False)
        lengths.setdefault((dst - src) % 4, []).append(
            net.route(start, goal, start_heading=heading).length_m)
    for n, values in lengths.items():
        assert max(values) - min(values) < 0.05, (n, values)
    means = [float(np.mean(lengths[n])) for n in (1, 2, 3)]
    assert means == sorted(means) and means[0] > 2 * (ARM_PROBE_R - 40.0)
