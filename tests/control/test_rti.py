"""The real-time iteration option (``OcpConfig.rti``): one SQP step a period, warm-started,
counts as solved, tracks a lane, and is built apart from the full solve."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from udmc_sumo.control.ocp import OcpConfig, UdmcOcp
from udmc_sumo.control.rules.switches import RulesConfig
from udmc_sumo.vehicle import VehicleParams, step_numpy

N, DT, V = 10, 0.05, 10.0


def drive(ocp: UdmcOcp, x0: np.ndarray, steps: int, edit=None, v: float = V):
    """Closed loop on the model itself on a straight two-lane road (the reference in the right
    lane, y = -1.75), each solve warm-started from the last; returns states, results."""
    u_prev, xg, ug, lam = np.zeros(2), np.tile(x0, (N + 1, 1)), np.zeros((N, 2)), None
    states, results = [x0], []
    for _ in range(steps):
        vals = ocp.neutral_values(x0)
        vals["u_prev"] = u_prev
        vals["ref"] = np.c_[x0[0] + np.arange(1, N + 1) * v * DT, np.full(N, -1.75),
                            np.zeros(N), np.full(N, v)]
        vals["line_offset"] = np.tile([5.25, 1.75, -1.75, 100.0], (N, 1))
        vals["line_nr"] = np.tile([1.0, 0.0, 1.0, 0.0], (N, 1))
        vals["line_cr"] = np.tile([0.0, 1.0, 0.0, 0.0], (N, 1))
        if edit is not None:
            edit(vals, x0)
        res = ocp.solve(ocp.layout.pack(vals), xg, ug, 1.1 * v, lam)
        results.append(res)
        u_prev, lam = res.u[0], res.lam_g
        x0 = step_numpy(x0, res.u[0], ocp.vehicle, DT)
        xg, ug = np.vstack([res.x[1:], res.x[-1:]]), np.vstack([res.u[1:], res.u[-1:]])
        xg[0] = x0
        states.append(x0)
    return np.array(states), results


@pytest.fixture(scope="module")
def rti() -> UdmcOcp:
    return UdmcOcp(replace(OcpConfig(), rti=True, codegen="off"), VehicleParams(),
                   RulesConfig(), DT)


def test_rti_steps_count_as_solved_and_track_the_reference(rti: UdmcOcp) -> None:
    states, results = drive(rti, np.array([0.0, -0.95, 0.0, 8.0, 0.0, 0.0]), 80)
    assert all(r.success and r.iterations == 1 for r in results)
    assert {r.status for r in results} == {"Maximum_Iterations_Exceeded"}
    assert states[-1, 1] == pytest.approx(-1.75, abs=0.05)
    assert states[-1, 3] == pytest.approx(V, abs=0.2)
    assert np.all(np.abs(np.diff(states[:, 1])) < 0.1)


def test_rti_is_a_separate_build() -> None:
    from udmc_sumo.control import solver_cache

    a = UdmcOcp(replace(OcpConfig(), codegen="off"), VehicleParams(), RulesConfig(), DT)
    b = UdmcOcp(replace(OcpConfig(), codegen="off", rti=True), VehicleParams(), RulesConfig(), DT)
    assert solver_cache.cache_key(a._identity()) != solver_cache.cache_key(b._identity())
    with pytest.raises(ValueError, match="rti"):
        OcpConfig(rti=1)  # type: ignore[arg-type]
