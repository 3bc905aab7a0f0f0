"""The smoothed reference path on the built-in networks: it follows the lanes, its lane-frame
verbs, projection."""

from __future__ import annotations

import math

import numpy as np
import pytest
from udmc_testing import EGO, heading_jumps, max_lane_offset

from udmc_sumo.angles import wrap_angle
from udmc_sumo.maps.lane_graph import Waypoint
from udmc_sumo.maps.network import RoadNetwork
from udmc_sumo.maps.reference_path import ReferencePath


@pytest.mark.parametrize("name", ["roundabout", "mix_t_u", "sig_inter", "ml_acc"])
def test_path_follows_the_lanes(paths: dict[str, ReferencePath], name: str) -> None:
    path = paths[name]
    assert max_lane_offset(path) < 0.3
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
    assert np.max(heading_jumps(path)) < 0.1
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




@pytest.mark.parametrize("name", ["roundabout", "ml_acc"])
def test_projection_of_many_points_is_each_points_projection(
        paths: dict[str, ReferencePath], name: str) -> None:
    path = paths[name]
    rng = np.random.default_rng(3)
    for s0 in np.linspace(0.0, path.length, 15):
        pts = path.position(np.clip(s0 + rng.uniform(-20, 60, 9), 0, path.length)) \
            + rng.normal(0.0, 3.0, (9, 2))
        for hint, window in ((None, None), (s0, None), (s0, 60.0)):
            s, r = path.local_coordinates_many(pts, s_hint=hint, window=window)
            one = [path.local_coordinates(p, s_hint=hint, window=window) for p in pts]
            assert s.shape == r.shape == (9,)
            assert list(zip(s.tolist(), r.tolist(), strict=True)) == one  # bit for bit
