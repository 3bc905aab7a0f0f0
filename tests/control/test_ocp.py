"""The UDMC OCP on hand-built situations: tracking, a blocked lane, the built-once contract."""

from __future__ import annotations

import numpy as np
import pytest

from udmc_sumo.control.cost import COST_TERMS, active_terms
from udmc_sumo.control.ocp import OcpConfig, UdmcOcp
from udmc_sumo.control.rules.switches import RulesConfig
from udmc_sumo.vehicle import VehicleParams, step_numpy

N, DT, V = 10, 0.05, 10.0


@pytest.fixture(scope="module")
def ocp() -> UdmcOcp:
    return UdmcOcp(OcpConfig(), VehicleParams(), RulesConfig(), DT)


def straight_road(ocp: UdmcOcp, x0: np.ndarray, u_prev: np.ndarray,
                  v: float = V) -> dict[str, np.ndarray]:
    """Two eastbound lanes: right centre y = -1.75 (the reference), left centre y = +1.75."""
    vals = ocp.neutral_values(x0)
    vals["u_prev"] = u_prev
    s = x0[0] + np.arange(1, N + 1) * v * DT
    vals["ref"] = np.c_[s, np.full(N, -1.75), np.zeros(N), np.full(N, v)]
    vals["line_offset"] = np.tile([5.25, 1.75, -1.75, 100.0], (N, 1))
    vals["line_nr"] = np.tile([1.0, 0.0, 1.0, 0.0], (N, 1))
    vals["line_cr"] = np.tile([0.0, 1.0, 0.0, 0.0], (N, 1))
    return vals


def drive(ocp: UdmcOcp, x0: np.ndarray, steps: int, edit=None, v: float = V):
    """Closed loop on the model itself; returns states, results."""
    u_prev, xg, ug, lam = np.zeros(2), None, np.zeros((N, 2)), None
    states, results = [x0], []
    for _ in range(steps):
        vals = straight_road(ocp, x0, u_prev, v)
        if edit is not None:
            edit(vals, x0)
        if xg is None:
            xg = np.tile(x0, (N + 1, 1))
        res = ocp.solve(ocp.layout.pack(vals), xg, ug, 1.1 * v, lam)
        results.append(res)
        u_prev, lam = res.u[0], res.lam_g
        x0 = step_numpy(x0, res.u[0], ocp.vehicle, DT)
        xg, ug = np.vstack([res.x[1:], res.x[-1:]]), np.vstack([res.u[1:], res.u[-1:]])
        states.append(x0)
    return np.array(states), results


def test_empty_straight_road_tracks_the_reference(ocp: UdmcOcp) -> None:
    # Start 0.8 m off the lane centre at 8 m/s: converge to the centre and to 10 m/s.
    states, results = drive(ocp, np.array([0.0, -0.95, 0.0, 8.0, 0.0, 0.0]), 80)
    assert all(r.success for r in results)
    assert states[-1, 1] == pytest.approx(-1.75, abs=0.05)
    assert states[-1, 3] == pytest.approx(V, abs=0.2)
    assert abs(states[-1, 2]) < 0.03
    assert np.all(np.abs(np.diff(states[:, 1])) < 0.1)  # no lateral jumps


def test_stopped_car_in_the_lane_makes_it_change_lanes(ocp: UdmcOcp) -> None:
    def obstacle(vals: dict[str, np.ndarray], x0: np.ndarray) -> None:
        vals["veh"][0, 0::3], vals["veh"][0, 1::3], vals["veh"][0, 2::3] = 60.0, -1.75, 0.0
        vals["veh_shape"][0] = (1.0, 2.4, 1.0, 0.0)
        vals["lead"][:, 0], vals["lead"][:, 1] = 60.0, -1.75
        vals["lead_info"] = np.array([1.0, 0.0, 0.0])

    states, results = drive(ocp, np.array([0.0, -1.75, 0.0, V, 0.0, 0.0]), 400, obstacle)
    passing = states[np.abs(states[:, 0] - 60.0) < 2.5]
    assert len(passing) > 0, "the ego should get past the stopped car"
    assert np.all(passing[:, 1] > 0.0), "it passes in the left lane, clear of the car"
    assert np.all(states[:, 1] < 3.5)  # and stays on the road
    assert sum(not r.success for r in results) <= 2


def test_red_light_stops_before_the_line(ocp: UdmcOcp) -> None:
    # At the sig_inter scenario's 25 km/h; the reference itself ignores the light (paper).
    def red(vals: dict[str, np.ndarray], x0: np.ndarray) -> None:
        vals["tl"] = np.array([1.0, 40.0, -1.75, 0.0, 1.75, -1.75])

    v = 25 / 3.6
    states, _ = drive(ocp, np.array([0.0, -1.75, 0.0, v, 0.0, 0.0]), 200, red, v=v)
    front = states[:, 0] + 0.5 * ocp.vehicle.length
    assert front.max() < 40.0
    assert states[-1, 3] < 0.3
    assert front[-1] > 30.0  # it stops near the line, not far before it


def test_parameters_are_checked_by_name_and_shape(ocp: UdmcOcp) -> None:
    vals = ocp.neutral_values(np.zeros(6))
    vals["ref"] = np.zeros((N, 3))
    with pytest.raises(ValueError, match="'ref': shape"):
        ocp.layout.pack(vals)
    del vals["ref"]
    with pytest.raises(KeyError, match="ref"):
        ocp.layout.pack(vals)


def test_invalid_config_is_refused() -> None:
    with pytest.raises(ValueError, match="vehicle_shape"):
        OcpConfig(vehicle_shape="square")
    with pytest.raises(ValueError, match="solver"):
        OcpConfig(solver="magic")


def test_the_cost_table_is_the_whole_cost(ocp: UdmcOcp) -> None:
    x0 = np.array([0.0, -2.6, 0.05, 8.0, 0.0, 0.0])  # 0.9 m from the road edge
    vals = straight_road(ocp, x0, np.zeros(2))
    vals["veh"][0, 0::3], vals["veh"][0, 1::3] = 20.0, 1.75
    vals["veh_shape"][0] = (1.0, 2.4, 1.0, 0.0)
    res = ocp.solve(ocp.layout.pack(vals), np.tile(x0, (N + 1, 1)), np.zeros((N, 2)), 11.0)
    assert list(res.terms) == [t.name for t in active_terms(ocp.config)]
    assert sum(res.terms.values()) == pytest.approx(res.cost, rel=1e-9)
    assert res.terms["F_VE"] > 0.0 and res.terms["F_NR"] > 0.0
    assert ocp.term_values(ocp.layout.pack(vals), res.x, res.u) == pytest.approx(res.terms)


def test_cost_terms_follow_the_structure() -> None:
    names = [t.name for t in active_terms(OcpConfig(vehicle_shape="double-circle",
                                                    use_ttc=False))]
    assert names == ["tracking", "terminal", "input", "input_rate", "F_NR", "F_CR", "F_VC",
                     "F_PD", "F_TL"]
    assert {t.name for t in COST_TERMS} >= {"F_VE", "F_VC", "F_TTC"}
    assert all(t.weights for t in COST_TERMS)
