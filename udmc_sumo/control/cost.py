"""The OCP's cost as one named table of terms (paper eq. 29 ``basic_cost`` with the fields of
eq. 28 ``eq:sum_PFs_time``).

``J = sum_k tracking + terminal + input + input_rate + F(P, X)``: each row of ``COST_TERMS``
names a term, the config fields that weight it, and the builder of its value at one horizon
step. The OCP sums the active rows into its objective (the field rows first into ``F``, as in
eq. 29), evaluates the same rows for the per-step log (``Command.potentials``), and the
controller benchmark reports them by the same names.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import casadi as ca

from udmc_sumo.control.potentials.agents import f_pd, f_ttc, f_vc, f_ve
from udmc_sumo.control.potentials.geometry import lateral_coordinate
from udmc_sumo.control.potentials.lanes import f_cr, f_nr
from udmc_sumo.control.potentials.lights import f_tl
from udmc_sumo.control.rules import bumper_ttc, overtake_bias, wheel_nr
from udmc_sumo.vehicle import VehicleParams

if TYPE_CHECKING:
    from udmc_sumo.control.ocp import OcpConfig
    from udmc_sumo.control.rules.switches import RulesConfig


@dataclass(frozen=True)
class Stage:
    """What a term is built from at horizon step ``k + 1``."""

    k: int
    last: bool
    """``k + 1 == N``: the terminal state."""
    x: Any
    """State x_{k+1} (6x1 SX)."""
    u: Any
    """Input u_k (2x1)."""
    du: Any
    """Input rate u_k - u_{k-1} (2x1)."""
    P: dict[str, Any]
    """The parameter blocks (``ParamLayout.symbol``)."""
    ref: Any
    """Reference row ``[x, y, yaw, v]`` of this step."""
    r: Any
    """Lateral coordinate of the ego in the reference frame, left positive [m]."""
    config: OcpConfig
    vehicle: VehicleParams
    rules: RulesConfig

    @property
    def pose(self) -> Any:
        return ca.vertcat(self.x[0], self.x[1], self.x[2])


def make_stage(k: int, n: int, x: Any, u: Any, du: Any, P: dict[str, Any], config: OcpConfig,
               vehicle: VehicleParams, rules: RulesConfig) -> Stage:
    ref = P["ref"][k, :]
    return Stage(k=k, last=k == n - 1, x=x, u=u, du=du, P=P, ref=ref,
                 r=lateral_coordinate(x[0], x[1], ref[0], ref[1], ref[2]), config=config,
                 vehicle=vehicle, rules=rules)


@dataclass(frozen=True)
class CostTerm:
    name: str
    """Its key in the per-step log and the benchmark."""
    weights: tuple[str, ...]
    """The config fields that weight it: ``OcpConfig`` for the tracking and input terms, the
    intensity in ``PotentialConfig`` for a field."""
    build: Callable[[Stage], Any]
    is_field: bool
    """Part of the potential field ``F(P, X)`` of eq. 28."""
    paper: str
    """Where the paper defines it."""
    active: Callable[[OcpConfig], bool] = lambda config: True


# -- the basic cost, eq. 29 -----------------------------------------------------------------
def _tracking_error(st: Stage) -> Any:
    """``||x_ref - x||_Q^2``, the position error split along and across the reference."""
    c, x1, ref = st.config, st.x, st.ref
    ex, ey = x1[0] - ref[0], x1[1] - ref[1]
    cr, sr = ca.cos(ref[2]), ca.sin(ref[2])
    e_lon, e_lat = cr * ex + sr * ey, -sr * ex + cr * ey
    return (c.q_lon * e_lon**2 + c.q_lat * e_lat**2
            + c.q_yaw * (x1[2] - ref[2]) ** 2 + c.q_v * (x1[3] - ref[3]) ** 2
            + c.q_vy * x1[4] ** 2)


def _tracking(st: Stage) -> Any:
    return 0 if st.last else _tracking_error(st)


def _terminal(st: Stage) -> Any:
    return st.config.q_terminal * _tracking_error(st) if st.last else 0


def _input(st: Stage) -> Any:
    c, u = st.config, st.u
    return c.r_accel * u[0] ** 2 + c.r_steer * u[1] ** 2


def _input_rate(st: Stage) -> Any:
    c, du = st.config, st.du
    return c.rd_accel * du[0] ** 2 + c.rd_steer * du[1] ** 2


# -- the potential fields, eq. 28 -----------------------------------------------------------
def _lines(st: Stage) -> range:
    return range(st.config.line_slots)


def _side(offset: Any) -> Any:
    """+1 for a line left of the reference path, -1 right: its free side faces the path."""
    return ca.sign(offset) + (offset == 0)


def _f_nr(st: Stage) -> Any:
    pc, P, k = st.config.potentials, st.P, st.k
    wheels = st.rules.wheel_nr
    if wheels is not None:
        dpsi = st.x[2] - st.ref[2]
        sd, cd = ca.sin(dpsi), ca.cos(dpsi)
        wheel_cfg = wheel_nr.wheel_field_config(pc, wheels)
    total: Any = 0
    for j in _lines(st):
        off, nr = P["line_offset"][k, j], P["line_nr"][k, j]
        side = _side(off)
        total += nr * f_nr(side * (off - st.r), pc)
        if wheels is not None:
            for term in wheel_nr.wheel_nr_terms(st.r, off, side, sd, cd, st.vehicle, wheel_cfg):
                total += nr * term
    return total


def _f_cr(st: Stage) -> Any:
    total: Any = 0
    for j in _lines(st):
        total += st.P["line_cr"][st.k, j] * f_cr(st.P["line_offset"][st.k, j] - st.r,
                                                 st.config.potentials)
    return total


def _vehicles(st: Stage, ellipse: bool) -> Any:
    total: Any = 0
    pc, k = st.config.potentials, st.k
    for i in range(st.config.max_vehicles):
        ax, ay, ayaw = (st.P["veh"][i, 3 * k + m] for m in range(3))
        mask, ra, rb, infl = (st.P["veh_shape"][i, m] for m in range(4))
        if ellipse:
            total += mask * f_ve(st.pose, ax, ay, ayaw, pc, r_a=ra, r_b=rb, inflate=infl)
        else:
            total += mask * f_vc(st.pose, ax, ay, ayaw, pc)
    return total


def _f_ttc(st: Stage) -> Any:
    lx, ly = st.P["lead"][st.k, 0], st.P["lead"][st.k, 1]
    bias = st.rules.overtake_bias
    if bias is not None:
        lx, ly = overtake_bias.biased_leader_point(lx, ly, st.ref[2], bias)
    info = st.P["lead_info"]
    ego = (bumper_ttc.ego_front(st.x, 0.5 * st.vehicle.length) if st.rules.bumper_ttc
           else st.x)
    return info[0] * f_ttc(ego, lx, ly, info[1], info[2], st.config.potentials)


def _f_pd(st: Stage) -> Any:
    total: Any = 0
    P, k = st.P, st.k
    for i in range(st.config.max_pedestrians):
        total += P["ped_shape"][i, 0] * f_pd(st.pose, P["ped"][i, 2 * k], P["ped"][i, 2 * k + 1],
                                             st.config.potentials, inflate=P["ped_shape"][i, 1])
    return total


def _f_tl(st: Stage) -> Any:
    tl = st.P["tl"]
    return tl[0] * f_tl(st.pose, tl[1], tl[2], tl[3], tl[4], tl[5], st.config.potentials,
                        front_offset=0.5 * st.vehicle.length)


COST_TERMS: tuple[CostTerm, ...] = (
    CostTerm("tracking", ("q_lon", "q_lat", "q_yaw", "q_v", "q_vy"), _tracking, False,
             "eq. 29, ||x_ref - x||_Q^2, steps 1..N-1"),
    CostTerm("terminal", ("q_terminal",), _terminal, False,
             "eq. 29's tracking at x_N, times q_terminal (the paper weights it like the rest)"),
    CostTerm("input", ("r_accel", "r_steer"), _input, False, "eq. 29, ||u||_R^2"),
    CostTerm("input_rate", ("rd_accel", "rd_steer"), _input_rate, False,
             "eq. 29, ||u_k - u_{k-1}||_Rd^2"),
    CostTerm("F_NR", ("a_nr",), _f_nr, True, "eq. 15, on painted and VPF lines (eq. 24)"),
    CostTerm("F_CR", ("a_cr",), _f_cr, True, "eq. 16"),
    CostTerm("F_VE", ("a_v",), lambda st: _vehicles(st, ellipse=True), True, "eq. 19",
             active=lambda c: c.vehicle_shape == "ellipse"),
    CostTerm("F_VC", ("a_v",), lambda st: _vehicles(st, ellipse=False), True, "eqs. 17-18",
             active=lambda c: c.vehicle_shape == "double-circle"),
    CostTerm("F_TTC", ("a_t",), _f_ttc, True, "eqs. 20-21", active=lambda c: c.use_ttc),
    CostTerm("F_PD", ("a_pd",), _f_pd, True, "eq. 22"),
    CostTerm("F_TL", ("a_tl1", "a_tl2"), _f_tl, True, "eq. 23"),
)


def active_terms(config: OcpConfig) -> tuple[CostTerm, ...]:
    """The rows of ``COST_TERMS`` that an OCP of ``config`` contains, in table order."""
    return tuple(t for t in COST_TERMS if t.active(config))
