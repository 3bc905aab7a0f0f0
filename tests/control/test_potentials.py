"""Potential fields (paper Sec. IV-A): hand-computed values, C1 at every breakpoint, finiteness
at the singular configurations, monotonicity, ellipse orientation, inflation."""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any

import casadi as ca
import numpy as np
import pytest

from udmc_sumo.control.potentials.agents import ego_circles, f_pd, f_ttc, f_vc, f_ve
from udmc_sumo.control.potentials.config import PotentialConfig
from udmc_sumo.control.potentials.geometry import lateral_coordinate, line_gap
from udmc_sumo.control.potentials.lanes import f_cr, f_nr
from udmc_sumo.control.potentials.lights import f_tl

CFG = PotentialConfig()
EDGE = 1.75  # half of the paper's lane width w_R = 3.5 m


# ----------------------------------------------------------------------------------------------
# helpers


def value_and_slope(build: Callable[[Any], Any]) -> ca.Function:
    """``t -> (F(t), dF/dt)`` for a potential built on one scalar SX symbol."""
    t = ca.SX.sym("t")
    e = build(t)
    return ca.Function("f", [t], [e, ca.gradient(e, t)])


def assert_c1_at(build: Callable[[Any], Any], t0: float, h: float = 1e-9) -> None:
    """Value and slope just left and right of ``t0`` agree to 1e-6 (relative, scale >= 1)."""
    f = value_and_slope(build)
    vl, gl = (float(v) for v in f(t0 - h))
    vr, gr = (float(v) for v in f(t0 + h))
    assert abs(vl - vr) <= 1e-6 * max(1.0, abs(vl), abs(vr)), (vl, vr)
    assert abs(gl - gr) <= 1e-6 * max(1.0, abs(gl), abs(gr)), (gl, gr)


def on_grid(build: Callable[[Any], Any], ts: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    f = value_and_slope(build)
    out = np.array([[float(v) for v in f(t)] for t in ts])
    return out[:, 0], out[:, 1]


def state_function(build: Callable[[Any], Any]) -> ca.Function:
    """``x -> (F(x), grad_x F)`` for a potential of a symbolic 6-state ``x``."""
    x = ca.SX.sym("x", 6)
    e = build(x)
    return ca.Function("f", [x], [e, ca.gradient(e, x)])


def assert_finite_with_gradient(build: Callable[[Any], Any], state: list[float]) -> float:
    value, grad = state_function(build)(state)
    assert np.isfinite(float(value))
    assert np.all(np.isfinite(np.asarray(grad)))
    return float(value)


# ----------------------------------------------------------------------------------------------
# config, registry, geometry


def test_defaults_are_table_ii() -> None:
    table = {"a_nr": 100.0, "b_nr": 2.0, "a_cr": 10.0, "b_cr": 0.5, "a_v": 500.0, "b_v": 1.0}
    table |= {"r_a": 2.4, "r_b": 1.0, "a_tl1": 200.0, "a_tl2": 1000.0}
    for name, value in table.items():
        assert getattr(CFG, name) == value, name
    assert (CFG.nr_floor, CFG.nr_range, CFG.r_v) == (0.1, 1.5, 1.4)
    assert (CFG.a_t, CFG.b_t) == (100.0, 1.0)
    assert CFG.t_alarm**2 == pytest.approx(6.0)


POSITIVE_FIELDS = [
    *("a_nr", "b_nr", "nr_floor", "a_cr", "b_cr", "cr_eps", "a_v", "r_a", "r_b", "r_v"),
    *("eps_q", "eps_d2", "a_t", "t_alarm", "v_eps", "a_pd", "r_pd", "a_tl1", "tl_floor"),
]


@pytest.mark.parametrize("field", POSITIVE_FIELDS)
def test_config_rejects_non_positive_fields_by_name(field: str) -> None:
    with pytest.raises(ValueError, match=field):
        PotentialConfig(**{field: 0.0})
    with pytest.raises(ValueError, match=field):
        PotentialConfig(**{field: float("nan")})


def test_config_cross_checks() -> None:
    with pytest.raises(ValueError, match="nr_floor"):
        PotentialConfig(nr_floor=1.5)
    with pytest.raises(ValueError, match="b_t"):
        PotentialConfig(t_alarm=30.0)  # e^(900) would overflow a double


def test_lateral_coordinate_is_positive_to_the_left() -> None:
    # A road heading +y: a point at x = -1 is on its left. (The paper's printed projection,
    # p_x sin(phi) + p_y cos(phi), would give -1 here.)
    assert lateral_coordinate(-1.0, 5.0, 0.0, 0.0, math.pi / 2) == pytest.approx(1.0)
    assert lateral_coordinate(1.0, 0.0, 0.0, 0.0, math.pi / 2) == pytest.approx(-1.0)
    assert lateral_coordinate(3.0, 2.0, 0.0, 0.0, 0.0) == pytest.approx(2.0)
    # Heading 45 deg through (1, 1): the point 2 m along the left normal, plus 5 m along the road.
    n, t = np.array([-1.0, 1.0]) / math.sqrt(2), np.array([1.0, 1.0]) / math.sqrt(2)
    p = np.array([1.0, 1.0]) + 2.0 * n + 5.0 * t
    assert lateral_coordinate(p[0], p[1], 1.0, 1.0, math.pi / 4) == pytest.approx(2.0)


def test_line_gap_sign_convention() -> None:
    assert line_gap(0.25, EDGE, +1) == pytest.approx(1.5)
    assert line_gap(0.25, -EDGE, -1) == pytest.approx(2.0)
    assert line_gap(2.0, EDGE, +1) == pytest.approx(-0.25)  # crossed: negative
    with pytest.raises(ValueError, match="side"):
        line_gap(0.0, EDGE, 0)


def test_circles_lie_along_the_heading() -> None:
    (xf, yf), (xr, yr) = ego_circles(1.0, 2.0, math.pi / 2, CFG)
    assert (xf, yf) == pytest.approx((1.0, 3.4))
    assert (xr, yr) == pytest.approx((1.0, 0.6))


# ----------------------------------------------------------------------------------------------
# non-crossable lines, eq:NR_Def

E_S = 100.0 / 1.5**2
K = 2 * 100.0 / 1.5**3  # minus the slope of 100/s^2 at 1.5 m
SLOPE_FLOOR = -2 * 100.0 / 0.1**3 + K


def nr_middle(s: float) -> float:
    return 100.0 / s**2 - E_S + K * (s - 1.5)


def test_nr_hand_values() -> None:
    assert f_nr(0.5, CFG) == pytest.approx(400.0 - 44.4444444 - 59.2592593, rel=1e-9)
    assert f_nr(1.0, CFG) == pytest.approx(100.0 - E_S - 0.5 * K, rel=1e-12)
    assert f_nr(0.1, CFG) == pytest.approx(10000.0 - E_S - 1.4 * K, rel=1e-12)
    assert f_nr(0.0, CFG) == pytest.approx(nr_middle(0.1) - 0.1 * SLOPE_FLOOR, rel=1e-12)
    assert f_nr(-1.0, CFG) == pytest.approx(nr_middle(0.1) - 1.1 * SLOPE_FLOOR, rel=1e-12)
    assert f_nr(1.5, CFG) == 0.0
    assert f_nr(4.0, CFG) == 0.0


@pytest.mark.parametrize("s0", [0.1, 1.5])
def test_nr_is_c1_at_breakpoints(s0: float) -> None:
    assert_c1_at(lambda s: f_nr(s, CFG), s0)


def test_nr_keeps_growing_past_the_line() -> None:
    s = np.linspace(-3.0, 1.49, 2000)
    v, g = on_grid(lambda t: f_nr(t, CFG), s)
    assert np.all(np.diff(v) < 0)  # strictly decreasing in s, i.e. growing as s decreases
    assert np.all(g < 0)  # a restoring force everywhere inside the range, also for s < 0
    assert g[0] == pytest.approx(SLOPE_FLOOR)
    assert np.all(np.isfinite(v))
    _, g_out = on_grid(lambda t: f_nr(t, CFG), np.array([1.6, 3.0]))
    assert np.all(g_out == 0.0)


# ----------------------------------------------------------------------------------------------
# crossable lines, CR-PF

D_STAR = math.sqrt(0.55**2 - 0.05**2)  # edge of the support with the smoothed |d|


def test_cr_hand_values() -> None:
    assert f_cr(0.0, CFG) == pytest.approx(2.5)
    u = math.sqrt(0.3**2 + 0.05**2) - 0.05
    assert f_cr(0.3, CFG) == pytest.approx(10.0 * (u - 0.5) ** 2, rel=1e-12)
    assert f_cr(-0.3, CFG) == f_cr(0.3, CFG)  # symmetric: no push back after a lane change
    assert f_cr(0.6, CFG) == 0.0
    assert f_cr(-1.0, CFG) == 0.0


@pytest.mark.parametrize("d0", [0.0, D_STAR, -D_STAR])
def test_cr_is_c1_at_crest_and_edges(d0: float) -> None:
    assert_c1_at(lambda d: f_cr(d, CFG), d0)


def test_cr_pushes_away_from_the_line() -> None:
    d = np.linspace(0.01, D_STAR - 0.01, 200)
    v, g = on_grid(lambda t: f_cr(t, CFG), d)
    assert np.all(np.diff(v) < 0) and np.all(g < 0)
    v_neg, g_neg = on_grid(lambda t: f_cr(t, CFG), -d)
    assert np.allclose(v_neg, v) and np.all(g_neg > 0)


# ----------------------------------------------------------------------------------------------
# vehicles, Vehicle_PF_ellip and Vehicle_PF


def test_ve_hand_values() -> None:
    # Ego across the agent (yaw 90 deg) at its centre: circles at (0, +-1.4), q = 1.4^2 / r_b^2.
    assert f_ve((0.0, 0.0, math.pi / 2), 0.0, 0.0, 0.0, CFG, r_b=1.4) == pytest.approx(
        2 * 500.0 / (1.0 + 0.01)
    )
    # Beside it: circles at (2.4, +-1.4), q = 1 + 1.96.
    assert f_ve((2.4, 0.0, math.pi / 2), 0.0, 0.0, 0.0, CFG) == pytest.approx(
        2 * 500.0 / (2.96 + 0.01)
    )
    # The paper's general exponent: a_V (r_a r_b)^2 / (r_b^2 l^2 + r_a^2 t^2 + guard)^b_V.
    cfg2 = PotentialConfig(b_v=2.0)
    ab2 = (2.4 * 1.0) ** 2
    denom = 1.0**2 * 2.4**2 + 2.4**2 * 1.4**2 + ab2 * 0.01
    assert f_ve((2.4, 0.0, math.pi / 2), 0.0, 0.0, 0.0, cfg2) == pytest.approx(
        2 * 500.0 * ab2 / denom**2
    )


def test_ve_is_finite_with_the_ego_on_the_agent() -> None:
    # Ego centre 1.4 m ahead: its rear circle sits exactly on the agent's centre (q = 0).
    v = f_ve((1.4, 0.0, 0.0), 0.0, 0.0, 0.0, CFG)
    assert v == pytest.approx(500.0 / 0.01 + 500.0 / ((2.8 / 2.4) ** 2 + 0.01))
    assert_finite_with_gradient(lambda x: f_ve(x, 1.4, 0.0, 0.0, CFG), [0.0, 0, 0, 0, 0, 0])
    assert_finite_with_gradient(lambda x: f_ve(x, 0.0, 0.0, 0.3, CFG), [0.0, 0, 0.3, 0, 0, 0])


def test_ve_zero_size_slot_is_zero_not_nan() -> None:
    # An OCP slot whose size parameters were left at 0 must not poison the objective with nan.
    size = ca.SX.sym("size", 2)
    x = ca.SX.sym("x", 6)
    e = f_ve(x, 0.0, 0.0, 0.0, CFG, r_a=size[0], r_b=size[1])
    f = ca.Function("f", [x, size], [e, ca.gradient(e, x)])
    for state in ([3.0, 1.0, 0.2, 0, 0, 0], [1.4, 0.0, 0.0, 0, 0, 0]):
        value, grad = f(state, [0.0, 0.0])
        assert float(value) == 0.0
        assert np.all(np.asarray(grad) == 0.0)
    with pytest.raises(ValueError, match="r_a"):
        f_ve((0.0, 0.0, 0.0), 5.0, 0.0, 0.0, CFG, r_a=-1.0)


def test_ellipse_is_longer_along_the_agents_heading() -> None:
    along = f_ve((5.0, 0.0, 0.0), 0.0, 0.0, 0.0, CFG)  # 5 m ahead of an agent heading +x
    across = f_ve((0.0, 5.0, math.pi / 2), 0.0, 0.0, 0.0, CFG)  # 5 m beside it (same pose)
    assert along > 2.0 * across
    # Rotating the agent by 90 deg swaps the two: the field follows the agent's heading.
    assert f_ve((0.0, 5.0, math.pi / 2), 0.0, 0.0, math.pi / 2, CFG) == pytest.approx(along)
    assert f_ve((5.0, 0.0, 0.0), 0.0, 0.0, math.pi / 2, CFG) == pytest.approx(across)


POINTS = [(3.0, 1.0, 0.3), (0.0, 4.0, 1.0), (-6.0, -2.0, 2.0), (1.4, 0.0, 0.0)]


@pytest.mark.parametrize("pose", POINTS)
def test_inflate_increases_the_vehicle_field(pose: tuple[float, float, float]) -> None:
    base = f_ve(pose, 0.5, -0.2, 0.4, CFG)
    wider = f_ve(pose, 0.5, -0.2, 0.4, CFG, inflate=0.5)
    assert wider > base
    assert wider == pytest.approx(f_ve(pose, 0.5, -0.2, 0.4, CFG, r_a=2.9, r_b=1.5))
    with pytest.raises(ValueError, match="inflate"):
        f_ve(pose, 0.5, -0.2, 0.4, CFG, inflate=-0.1)


def test_vc_hand_value_and_on_top() -> None:
    # Agent at the origin heading +x, ego 3 m to its left with the same heading: two pairs face
    # each other (d^2 = 9) and two are offset by 2 r_V (d^2 = 9 + 2.8^2).
    expected = 500.0 * (2 / (9.0 + 0.01) + 2 / (9.0 + 2.8**2 + 0.01))
    assert f_vc((0.0, 3.0, 0.0), 0.0, 0.0, 0.0, CFG) == pytest.approx(expected)
    on_top = assert_finite_with_gradient(lambda x: f_vc(x, 0.0, 0.0, 0.0, CFG), [0.0] * 6)
    assert on_top == pytest.approx(500.0 * (2 / 0.01 + 2 / (2.8**2 + 0.01)))


# ----------------------------------------------------------------------------------------------
# time to collision


def ttc_hand(d: float, v_c: float) -> float:
    v_pos = 0.5 * (v_c + math.sqrt(v_c**2 + 0.01))
    return 100.0 * (math.exp(6.0 - d**2 / (v_pos**2 + 0.01)) - 1.0)


def test_ttc_hand_values() -> None:
    ego = (0.0, 0.0, 0.0, 10.0, 0.0, 0.0)
    assert f_ttc(ego, 20.0, 0.0, 5.0, 0.0, CFG) == pytest.approx(ttc_hand(20.0, 5.0))
    assert ttc_hand(20.0, 5.0) == pytest.approx(100.0 * (math.exp(-10.0) - 1.0), rel=1e-4)
    # Ego heading +y, leader 10 m ahead at 5 m/s along +y: TTC = 2 s.
    ego_n = (0.0, 0.0, math.pi / 2, 10.0, 0.0, 0.0)
    assert f_ttc(ego_n, 0.0, 10.0, 0.0, 5.0, CFG) == pytest.approx(ttc_hand(10.0, 5.0))
    assert ttc_hand(10.0, 5.0) == pytest.approx(100.0 * (math.exp(2.0) - 1.0), rel=1e-2)


def test_ttc_uses_the_leaders_speed_along_the_ego_heading() -> None:
    ego = (0.0, 0.0, 0.0, 10.0, 0.0, 0.0)
    standing = f_ttc(ego, 15.0, 0.0, 0.0, 0.0, CFG)
    assert f_ttc(ego, 15.0, 0.0, 0.0, 5.0, CFG) == pytest.approx(standing)  # crossing: no help
    assert f_ttc(ego, 15.0, 0.0, 5.0, 0.0, CFG) < standing


@pytest.mark.parametrize(
    "state,lead",
    [
        ([0.0, 0, 0, 5.0, 0, 0], (10.0, 0.0, 5.0, 0.0)),  # zero closing speed
        ([0.0, 0, 0, 5.0, 0, 0], (10.0, 0.0, 35.0, 0.0)),  # leader pulls away at 30 m/s
        ([0.0, 0, 0, 5.0, 0, 0], (0.0, 0.0, 5.0, 0.0)),  # on the leader, zero closing speed
        ([0.0, 0, 0, 0.0, 0, 0], (0.0, 0.0, 30.0, 0.0)),  # on the leader, receding
        ([0.0, 0, 0, 0.0, 0, 0], (0.0, 0.0, 0.0, 0.0)),  # on a standing leader, standing
    ],
)
def test_ttc_is_finite_at_singular_configurations(
    state: list[float], lead: tuple[float, float, float, float]
) -> None:
    v = assert_finite_with_gradient(lambda x: f_ttc(x, *lead, CFG), state)
    assert -100.0 <= v <= 100.0 * (math.exp(6.0) - 1.0) + 1e-9


def test_ttc_receding_leader_gives_the_constant_minus_a_t() -> None:
    ego = (0.0, 0.0, 0.0, 10.0, 0.0, 0.0)
    assert f_ttc(ego, 20.0, 0.0, 15.0, 0.0, CFG) == pytest.approx(-100.0, abs=1e-9)
    assert f_ttc(ego, 20.0, 0.0, 10.0, 0.0, CFG) == pytest.approx(-100.0, abs=1e-9)


def test_ttc_is_c1_through_zero_closing_speed() -> None:
    # Leader 3 m ahead at 5 m/s; the ego's speed sweeps through 5 m/s.
    def build(vx: Any) -> Any:
        return f_ttc(ca.vertcat(0.0, 0.0, 0.0, vx, 0.0, 0.0), 3.0, 0.0, 5.0, 0.0, CFG)

    assert_c1_at(build, 5.0)
    v, _ = on_grid(build, np.linspace(0.0, 12.0, 200))
    assert np.all(np.diff(v) >= 0) and v[-1] > v[0]  # faster ego, higher field


def test_ttc_grows_as_the_leader_gets_closer() -> None:
    def build(d: Any) -> Any:
        return f_ttc((0.0, 0.0, 0.0, 10.0, 0.0, 0.0), d, 0.0, 5.0, 0.0, CFG)

    v, g = on_grid(build, np.linspace(25.0, 0.5, 300))
    assert np.all(np.diff(v) > 0)
    assert np.all(g < 0)


# ----------------------------------------------------------------------------------------------
# pedestrians


def test_pd_hand_values_and_on_top() -> None:
    assert f_pd((0.0, 0.0, 0.0), 0.0, 2.0, CFG) == pytest.approx(2 * 500.0 / (5.96 + 0.01))
    assert f_pd((0.0, 0.0, 0.0), 1.4, 0.0, CFG) == pytest.approx(
        500.0 / 0.01 + 500.0 / (2.8**2 + 0.01)
    )
    assert_finite_with_gradient(lambda x: f_pd(x, 1.4, 0.0, CFG), [0.0] * 6)


def test_pd_inflate_increases_the_field() -> None:
    base = f_pd((0.0, 0.0, 0.3), 1.0, 2.0, CFG)
    assert f_pd((0.0, 0.0, 0.3), 1.0, 2.0, CFG, inflate=0.5) == pytest.approx(2.25 * base)
    with pytest.raises(ValueError, match="inflate"):
        f_pd((0.0, 0.0, 0.3), 1.0, 2.0, CFG, inflate=-1.0)


def test_pd_grows_as_the_pedestrian_gets_closer() -> None:
    v, _ = on_grid(lambda d: f_pd((0.0, 0.0, 0.0), 0.0, d, CFG), np.linspace(10.0, 0.0, 200))
    assert np.all(np.diff(v) > 0)


# ----------------------------------------------------------------------------------------------
# traffic lights


def tl(x: Any, y: Any = 0.0, yaw: Any = 0.0, **kw: Any) -> Any:
    """The TL field of a stop line at (10, 0) facing +x in a 3.5 m lane."""
    return f_tl((x, y, yaw), 10.0, 0.0, 0.0, EDGE, -EDGE, CFG, **kw)


LATERAL_AT_CENTRE = 2 * 1000.0 / EDGE


def test_tl_hand_values() -> None:
    assert tl(0.0) == pytest.approx(20.0 + LATERAL_AT_CENTRE)
    assert tl(0.0, front_offset=2.0) == pytest.approx(25.0 + LATERAL_AT_CENTRE)
    assert tl(9.9) == pytest.approx(2000.0 + LATERAL_AT_CENTRE)
    # 1 m past the line: the barrier continues with its slope at the floor, 200 / 0.1^2.
    assert tl(11.0) == pytest.approx(2000.0 + 20000.0 * 1.1 + LATERAL_AT_CENTRE)
    # A stop line at (0, 10) facing +y, the ego 0.5 m right of the lane centre.
    v = f_tl((0.5, 0.0, math.pi / 2), 0.0, 10.0, math.pi / 2, EDGE, -EDGE, CFG)
    assert v == pytest.approx(20.0 + 1000.0 / 2.25 + 1000.0 / 1.25)
    with pytest.raises(ValueError, match="left_edge"):
        f_tl((0.0, 0.0, 0.0), 10.0, 0.0, 0.0, -EDGE, EDGE, CFG)


def test_tl_grows_towards_and_past_the_stop_line() -> None:
    v, g = on_grid(lambda x: tl(x), np.linspace(0.0, 15.0, 600))
    assert np.all(np.diff(v) > 0)
    assert np.all(g > 0)
    v, _ = on_grid(lambda y: tl(5.0, y), np.linspace(0.0, 3.0, 300))  # and past the edge
    assert np.all(np.diff(v) > 0)


@pytest.mark.parametrize(
    "build,t0",
    [
        (lambda x: tl(x), 10.0 - 0.1),  # the longitudinal barrier's floor
        (lambda y: tl(5.0, y), EDGE - 0.1),  # left edge
        (lambda y: tl(5.0, y), -EDGE + 0.1),  # right edge
    ],
)
def test_tl_is_c1_at_the_floors(build: Callable[[Any], Any], t0: float) -> None:
    assert_c1_at(build, t0)


@pytest.mark.parametrize(
    "state", [[10.0, 0, 0, 0, 0, 0], [5.0, EDGE, 0, 0, 0, 0], [12.0, -3.0, 0.5, 0, 0, 0]]
)
def test_tl_is_finite_on_the_line_and_the_edges(state: list[float]) -> None:
    assert_finite_with_gradient(
        lambda x: f_tl(x, 10.0, 0.0, 0.0, EDGE, -EDGE, CFG, front_offset=2.3), state
    )


# ----------------------------------------------------------------------------------------------
# every builder gives the same numbers on floats, SX and MX

BUILDERS: dict[str, Callable[[Any], Any]] = {
    "F_NR": lambda x: f_nr(x[1] - 0.3, CFG),
    "F_CR": lambda x: f_cr(x[1], CFG),
    "F_VE": lambda x: f_ve(x, 4.0, 1.0, 0.2, CFG, inflate=0.3),
    "F_VC": lambda x: f_vc(x, 4.0, 1.0, 0.2, CFG),
    "F_TTC": lambda x: f_ttc(x, 12.0, 0.5, 3.0, 0.4, CFG),
    "F_PD": lambda x: f_pd(x, 3.0, -1.0, CFG),
    "F_TL": lambda x: f_tl(x, 10.0, 0.0, 0.1, EDGE, -EDGE, CFG, front_offset=1.0),
}


@pytest.mark.parametrize("term", BUILDERS)
def test_float_sx_and_mx_agree(term: str) -> None:
    state = [1.0, 0.2, 0.1, 8.0, 0.1, 0.05]
    as_float = BUILDERS[term](state)
    assert isinstance(as_float, float)
    for sym in (ca.SX, ca.MX):
        x = sym.sym("x", 6)
        f = ca.Function("f", [x], [BUILDERS[term](x)])
        assert float(f(state)) == pytest.approx(as_float, rel=1e-12)
