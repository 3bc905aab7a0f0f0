"""The UDMC optimal control problem (paper eqs. 29 ``basic_cost`` and 30 ``NMPCOptProb``), built
once.

Direct multiple shooting over N steps of the dynamic bicycle model: the decision vector is
``[x_0, u_0, x_1, u_1, ..., x_N]`` (stage-ordered, which structure-exploiting solvers such as
fatrop detect), the constraints are the dynamics gaps ``x_{k+1} - f(x_k, u_k)`` and the input
rates, stage by stage. Everything that changes from step to step -- the initial state, the
reference, the lane lines of every horizon step, the predicted agents in fixed masked slots, the
leader, the light -- is a parameter, so the NLP and its derivatives are generated once per
configuration and each control step only fills one parameter vector. The cost is the table of
``control.cost``.
"""

from __future__ import annotations

import logging
import time
from dataclasses import dataclass, field, replace
from typing import Any

import casadi as ca
import numpy as np

from udmc_sumo.checks import check_choice, check_positive, check_range
from udmc_sumo.control import solver_cache
from udmc_sumo.control.actuators import applied_rollout, lag_factor, lagged
from udmc_sumo.control.buffered_call import BufferedCalls
from udmc_sumo.control.cost import active_terms, make_stage
from udmc_sumo.control.param_layout import ParamLayout
from udmc_sumo.control.potentials.config import PotentialConfig
from udmc_sumo.control.rules.switches import RulesConfig
from udmc_sumo.vehicle import VehicleParams, step_casadi, step_numpy

log = logging.getLogger(__name__)

NX, NU = 6, 2
NXA = NX + NU
"""The NLP's stage state: the vehicle state plus the previous input, so the input-rate limit is
a constraint of one stage (``u_k - x~_k[6:8]``), which structure-exploiting solvers require; an
OCP with ``actuator_lag`` carries the applied control too (``UdmcOcp.nxs`` = NXA + NU)."""
_IPOPT_SUCCESS = ("Solve_Succeeded", "Solved_To_Acceptable_Level")
_RTI_DONE = "Maximum_Iterations_Exceeded"
"""sqpmethod's status after its one iteration: the real-time iteration's normal end."""
SOLVERS = ("fatrop", "ipopt")
VEHICLE_SHAPES = ("ellipse", "double-circle")
_PARKED_M = 1e3
"""An unused agent slot is parked this far from the ego (in x and y) [m]."""
_NO_LINE_M = 100.0
"""An unused lane-line slot lies this far to the side [m]."""
_NO_LIGHT_HALF_WIDTH = 1.75
"""Lateral walls of the switched-off TL field [m] (any positive value is well posed)."""


@dataclass(frozen=True)
class OcpConfig:
    """Structure, weights, bounds and solver of the OCP. Fields marked *structural* change the
    NLP's shape; all others may differ between two OCPs of the same structure. The step Ts is
    the control period of the closed loop (``DriverContext.dt``), given to ``UdmcOcp``."""

    horizon: int = 10
    """N, number of control steps (structural)."""
    max_vehicles: int = 8
    """Vehicle slots (structural); the nearest ones are used."""
    max_pedestrians: int = 4
    """Pedestrian slots (structural)."""
    line_slots: int = 4
    """Lane-line slots per horizon step (structural)."""
    vehicle_shape: str = "ellipse"
    """``ellipse`` (F_VE, the paper's choice) or ``double-circle`` (F_VC) (structural)."""
    use_ttc: bool = True
    """Add F_TTC for the leader (structural; ``False`` is the paper's w/o-TTC ablation)."""
    q_lon: float = 1.0
    """Longitudinal position error weight [1/m^2] (along the reference heading)."""
    q_lat: float = 2.0
    """Lateral position error weight [1/m^2]. Staying a lane (3.5 m) off the reference must
    cost less over the horizon than following a much slower car (q_v dv^2), or overtaking can
    never emerge from the cost; the authors' 10 on x and y makes the ego queue instead."""
    q_yaw: float = 10.0
    """Heading error weight [1/rad^2]."""
    q_v: float = 1.5
    """Speed error weight [s^2/m^2]."""
    q_vy: float = 0.1
    """Lateral velocity weight [s^2/m^2]."""
    q_terminal: float = 5.0
    """Factor on the tracking weights of the last state x_N: a short horizon (0.5 s) needs it
    to damp lateral corrections (the authors' code left x_N out of the cost entirely)."""
    r_accel: float = 1.0
    """Acceleration weight (R) [s^4/m^2]."""
    r_steer: float = 1.0
    """Steering weight (R) [1/rad^2]."""
    rd_accel: float = 1.0
    """Acceleration-rate weight (R_d), per step [s^4/m^2]."""
    rd_steer: float = 1000.0
    """Steering-rate weight (R_d), per step [1/rad^2]."""
    a_min: float = -6.0
    """Acceleration bound, braking [m/s^2] (negative)."""
    a_max: float = 3.0
    """Acceleration bound [m/s^2]."""
    delta_max: float = 0.7
    """Steering bound [rad]."""
    da_max: float = 0.9
    """Acceleration change per step [m/s^2] (18 m/s^3 at 20 Hz)."""
    ddelta_max: float = 0.2
    """Steering change per step [rad]."""
    actuator_lag: float = 0.0
    """T [s], the actuators' first-order lag the OCP models (structural; 0: the paper's OCP):
    eq. 1's state gains the applied control, which lags the command (``control.actuators``)."""
    solver: str = "fatrop"
    """``fatrop`` (structure-exploiting interior point, the default: about twice as fast as
    IPOPT here) or ``ipopt`` (the paper's solver)."""
    fatrop_max_iter: int = 40
    """Fatrop's iteration limit. Most solves take 5 iterations; the hard 2 % (a fresh plan,
    a crowded scene) take 20 to 40, at 0.3 ms each, still cheaper than IPOPT's 0.7 ms. On the
    61 such solves of the built-in scenarios, a limit of 10 solved none (all went on to a
    20 ms IPOPT retry), 20 solved 23 and 40 solved 57, in 8.5 ms (median)."""
    ipopt_retry: bool = True
    """With fatrop: solve again with IPOPT (same guess) when fatrop fails; only a failure of
    both counts. Fatrop is about twice as fast but fails more often in crowded scenes."""
    max_iter: int = 30
    """IPOPT's iteration limit (the authors used 30)."""
    rti: bool = False
    """Real-time iteration instead of ``solver``: one SQP step a control period from the
    shifted previous plan and multipliers (CasADi's ``sqpmethod``, exact Hessian regularised,
    OSQP for the QP); a failed step is retried as ``ipopt_retry`` says. Not clean: of the
    eight built-in scenarios it drove one cleanly, collided in three and timed out in three
    (the full solve: all eight clean); one step is too weak against the steep fields (it ran
    a hand-built red light the full solve stops at)."""
    tol: float = 1e-6
    """Solver tolerance [-]."""
    paper_solver_options: bool = False
    """Use the authors' IPOPT options (tol 1e-8, acceptable_tol 1e-8), for comparisons."""
    potentials: PotentialConfig = field(default_factory=PotentialConfig)
    codegen: str = field(default_factory=solver_cache.default_codegen)
    """The NLP's functions compiled to C (``control.solver_cache``): ``off`` (interpreted),
    ``cached`` (compiled when the on-disk cache holds this configuration's build, else
    interpreted) or ``build`` (compile and cache it when missing, once, about a minute;
    interpreted, with a warning, without a C compiler). Compiled and interpreted solves give
    the same numbers. Default: ``$UDMC_SUMO_CODEGEN``, else ``build``."""

    def __post_init__(self) -> None:
        for name in ("horizon", "max_iter", "line_slots", "fatrop_max_iter"):
            check_range(self, name, 1, integer=True)
        for name in ("max_vehicles", "max_pedestrians"):
            check_range(self, name, 0, integer=True)
        check_choice(self, "vehicle_shape", VEHICLE_SHAPES)
        check_choice(self, "solver", SOLVERS)
        check_choice(self, "codegen", solver_cache.CODEGEN_MODES)
        for name in ("use_ttc", "ipopt_retry", "paper_solver_options", "rti"):
            if not isinstance(getattr(self, name), bool):
                raise ValueError(f"OcpConfig.{name} must be True or False, "
                                 f"got {getattr(self, name)!r}")
        check_positive(self, ("q_terminal", "a_max", "delta_max", "da_max", "ddelta_max", "tol"),
                       ("q_lon", "q_lat", "q_yaw", "q_v", "q_vy", "r_accel", "r_steer",
                        "rd_accel", "rd_steer"))
        check_range(self, "a_min", high=0.0)
        check_range(self, "actuator_lag", 0.0, 10.0)
        if self.a_min == 0.0:
            raise ValueError("OcpConfig.a_min must be negative, got 0.0")
        if not isinstance(self.potentials, PotentialConfig):
            raise ValueError(f"OcpConfig.potentials must be a PotentialConfig, "
                             f"got {self.potentials!r}")


@dataclass(frozen=True)
class OcpResult:
    u: np.ndarray
    """(N, 2) controls"""
    x: np.ndarray
    """(N+1, 6) states"""
    success: bool
    status: str
    iterations: int
    solve_ms: float
    cost: float
    terms: dict[str, float]
    """Each cost term of the plan summed over the horizon, by its ``control.cost`` name."""
    lam_g: np.ndarray | None = None


class UdmcOcp:
    """The NLP, its solver and the per-term potential evaluator, built once."""

    def __init__(self, config: OcpConfig, vehicle: VehicleParams, rules: RulesConfig,
                 dt: float) -> None:
        if not dt > 0:
            raise ValueError(f"UdmcOcp: dt must be > 0 s, got {dt!r}")
        self.config, self.vehicle, self.rules, self.dt = config, vehicle, rules, float(dt)
        self.terms = active_terms(config)
        """The rows of the cost table in this OCP, in the order ``OcpResult.terms`` lists."""
        t0 = time.perf_counter()
        self.layout = self._make_layout()
        self._build()
        self.build_s = time.perf_counter() - t0
        log.debug("OCP built in %.2f s (%d variables, %d constraints, %d parameters)",
                  self.build_s, self.nw, self.ng, self.layout.size)

    # -- structure ----------------------------------------------------------------------------
    def _make_layout(self) -> ParamLayout:
        c = self.config
        n, k, q, nl = c.horizon, c.max_vehicles, c.max_pedestrians, c.line_slots
        lay = ParamLayout()
        lay.add("x0", NX)
        lay.add("u_prev", NU)
        if c.actuator_lag > 0:
            lay.add("applied", NU)  # the control the actuators applied in the last step
        lay.add("ref", n, 4)  # x, y, yaw, v of horizon steps 1..N
        lay.add("line_offset", n, nl)  # lateral offset in the reference frame, left positive
        lay.add("line_nr", n, nl)  # 1 where the line is non-crossable (F_NR)
        lay.add("line_cr", n, nl)  # 1 where the line is crossable (F_CR)
        lay.add("veh", k, n * 3)  # predicted x, y, yaw per step
        lay.add("veh_shape", k, 4)  # mask, r_a, r_b, inflate
        lay.add("lead", n, 2)  # predicted position of the leader's rear bumper per step
        lay.add("lead_info", 3)  # mask, leader world-frame velocity vx, vy
        lay.add("ped", q, n * 2)  # predicted x, y per step
        lay.add("ped_shape", q, 2)  # mask, inflate
        lay.add("tl", 6)  # c_TL, stop px, py, phi, left edge, right edge
        return lay

    def _build(self) -> None:
        c, n = self.config, self.config.horizon
        self.nxs = NXA + (NU if c.actuator_lag > 0 else 0)
        self._alpha = lag_factor(c.actuator_lag, self.dt)
        self.nw = (n + 1) * self.nxs + n * NU
        self.ng = n * (self.nxs + NU)
        self._g_eq = ([True] * self.nxs + [False] * NU) * n
        self._index_helpers()
        self._expressions: dict[str, ca.SX] | None = None
        key = solver_cache.cache_key(self._identity())
        cached = solver_cache.obtain(key, c.codegen, self._symbolic_solvers,
                                     retry_fallback=lambda: self._retry_solver({}))
        self._solver, self._retry, self._terms = cached.solver, cached.retry, cached.terms
        self._call = BufferedCalls()
        self.compiled = cached.compiled

    def _identity(self) -> tuple[str, ...]:
        """What determines the NLP and its solvers (the cache key's parts)."""
        return (repr(replace(self.config, codegen="off")), repr(self.vehicle), repr(self.rules),
                repr(self.dt))

    def _symbolic_solvers(self, jit: dict[str, Any]) -> solver_cache.SolverSet:
        c, nlp = self.config, self._nlp
        method = "sqpmethod" if c.rti else c.solver
        solver = ca.nlpsol("udmc", method, nlp, {**self._solver_options(), **jit})
        retry = (self._retry_solver(jit) if (c.solver == "fatrop" or c.rti) and c.ipopt_retry
                 else None)
        terms = ca.Function("terms", [nlp["x"], nlp["p"]], [self._term_totals], jit)
        return solver_cache.SolverSet(solver, retry, terms, compiled=bool(jit))

    def _retry_solver(self, jit: dict[str, Any]) -> ca.Function:
        # A cold IPOPT (no multipliers from fatrop to warm it): standard barrier start.
        retry_opts = self._solver_options(replace(self.config, solver="ipopt", rti=False))
        retry_opts["ipopt"].update({"warm_start_init_point": "no", "mu_init": 1e-1})
        return ca.nlpsol("udmc_retry", "ipopt", self._nlp, {**retry_opts, **jit})

    @property
    def _nlp(self) -> dict[str, ca.SX]:
        """The NLP's expressions ``{x, p, f, g}``, built on first use (a cached solver needs
        none)."""
        if self._expressions is None:
            self._expressions = self._build_expressions()
        return self._expressions

    def _build_expressions(self) -> dict[str, ca.SX]:
        c, n = self.config, self.config.horizon
        p = ca.SX.sym("p", self.layout.size)
        P = {name: self.layout.symbol(p, name) for name in self.layout.blocks}
        xs = [ca.SX.sym(f"x{k}", self.nxs) for k in range(n + 1)]
        us = [ca.SX.sym(f"u{k}", NU) for k in range(n)]
        w: list[ca.SX] = []
        for k in range(n):
            w += [xs[k], us[k]]
        w.append(xs[n])
        g: list[ca.SX] = []
        cost = 0
        totals = [0] * len(self.terms)
        for k in range(n):
            # Stage k: the dynamics gap (eq. 1 driven by the applied control), the input rate.
            ua = us[k] if self.nxs == NXA else lagged(xs[k][NXA:], us[k], self._alpha)
            carried = [us[k]] if self.nxs == NXA else [us[k], ua]
            nxt = ca.vertcat(step_casadi(xs[k][:NX], ua, self.vehicle, self.dt), *carried)
            g.append(xs[k + 1] - nxt)
            du = us[k] - xs[k][NX:NXA]
            g.append(du)
            stage = make_stage(k, n, xs[k + 1][:NX], us[k], du, P, c, self.vehicle, self.rules)
            values = [term.build(stage) for term in self.terms]
            for i, v in enumerate(values):
                totals[i] += v
            # J of eq. 29: the basic terms one by one, then the field F(P, X) as one sum.
            for term, v in zip(self.terms, values, strict=True):
                if not term.is_field:
                    cost += v
            cost += sum(v for term, v in zip(self.terms, values, strict=True) if term.is_field)
        self._term_totals = ca.vertcat(*totals)
        return {"x": ca.vertcat(*w), "p": p, "f": cost, "g": ca.vertcat(*g)}

    def _index_helpers(self) -> None:
        """Indices into the stage-ordered decision vector, and the constraint bounds."""
        c, n = self.config, self.config.horizon
        stride = self.nxs + NU
        self._ix = np.array([[k * stride + i for i in range(NX)] for k in range(n + 1)])
        self._ia = np.array([[k * stride + NX + i for i in range(NU)] for k in range(n + 1)])
        self._iapp = (self._ia + NU)[:, :self.nxs - NXA]  # the applied control, if modelled
        self._iu = np.array([[k * stride + self.nxs + i for i in range(NU)] for k in range(n)])
        self._lbg, self._ubg = np.zeros(self.ng), np.zeros(self.ng)
        for k in range(n):
            r0 = k * stride + self.nxs
            self._lbg[r0:r0 + NU] = [-c.da_max, -c.ddelta_max]
            self._ubg[r0:r0 + NU] = [c.da_max, c.ddelta_max]

    def _solver_options(self, config: OcpConfig | None = None) -> dict[str, Any]:
        c = config or self.config
        common: dict[str, Any] = {"print_time": False, "error_on_fail": False}
        if c.rti:
            return {**common, "max_iter": 1, "convexify_strategy": "regularize",
                    "print_header": False, "print_iteration": False, "print_status": False,
                    "qpsol": "osqp", "qpsol_options": {
                        "error_on_fail": False,
                        "osqp": {"verbose": False, "eps_abs": c.tol, "eps_rel": c.tol}}}
        if c.solver == "fatrop":
            return {**common, "structure_detection": "auto", "equality": self._g_eq,
                    "fatrop": {"print_level": 0, "max_iter": c.fatrop_max_iter, "tol": c.tol,
                               "mu_init": 1e-1}}
        if c.paper_solver_options:
            ipopt = {"max_iter": c.max_iter, "print_level": 0, "acceptable_tol": 1e-8,
                     "acceptable_obj_change_tol": 1e-6, "sb": "yes"}
        else:
            ipopt = {"max_iter": c.max_iter, "print_level": 0, "tol": c.tol,
                     "acceptable_tol": 1e-4, "acceptable_iter": 3,
                     "warm_start_init_point": "yes", "mu_init": 1e-2,
                     "warm_start_bound_push": 1e-6, "warm_start_mult_bound_push": 1e-6,
                     "sb": "yes"}
        return {**common, "ipopt": ipopt}

    def neutral_values(self, x0: np.ndarray) -> dict[str, np.ndarray]:
        """Parameter blocks with every optional term switched off and well posed.

        Masked slots still enter the expressions (times 0), so they must evaluate finitely:
        agents are parked 1 km away with the default shape, lines 100 m to the side.
        """
        c, pc = self.config, self.config.potentials
        n, k, q, nl = c.horizon, c.max_vehicles, c.max_pedestrians, c.line_slots
        far = np.asarray(x0[:2], dtype=float) + _PARKED_M
        veh = np.zeros((k, n * 3))
        veh[:, 0::3], veh[:, 1::3] = far
        ped = np.zeros((q, n * 2))
        ped[:, 0::2], ped[:, 1::2] = far
        return {
            "x0": np.asarray(x0, dtype=float), "u_prev": np.zeros(NU),
            **({"applied": np.zeros(NU)} if "applied" in self.layout.blocks else {}),
            "ref": np.tile(np.r_[x0[:3], 0.0], (n, 1)),
            "line_offset": np.full((n, nl), _NO_LINE_M), "line_nr": np.zeros((n, nl)),
            "line_cr": np.zeros((n, nl)),
            "veh": veh, "veh_shape": np.tile([0.0, pc.r_a, pc.r_b, 0.0], (k, 1)),
            "lead": np.tile(far, (n, 1)), "lead_info": np.zeros(3),
            "ped": ped, "ped_shape": np.zeros((q, 2)),
            "tl": np.array([0.0, *far, 0.0, _NO_LIGHT_HALF_WIDTH, -_NO_LIGHT_HALF_WIDTH]),
        }

    # -- solving ------------------------------------------------------------------------------
    def bounds(self, x0: np.ndarray, v_max: float, u_prev: np.ndarray | None = None,
               applied: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
        c = self.config
        lbx, ubx = np.full(self.nw, -np.inf), np.full(self.nw, np.inf)
        lbx[self._ix[0]] = ubx[self._ix[0]] = x0
        lbx[self._ia[0]] = ubx[self._ia[0]] = np.zeros(NU) if u_prev is None else u_prev
        lbx[self._iapp[0]] = ubx[self._iapp[0]] = 0.0 if applied is None else applied
        lbx[self._ix[1:, 3]], ubx[self._ix[1:, 3]] = 0.0, v_max
        lbx[self._iu[:, 0]], ubx[self._iu[:, 0]] = c.a_min, c.a_max
        lbx[self._iu[:, 1]], ubx[self._iu[:, 1]] = -c.delta_max, c.delta_max
        return lbx, ubx

    def solve(self, params: np.ndarray, x_guess: np.ndarray, u_guess: np.ndarray,
              v_max: float, lam_g: np.ndarray | None = None) -> OcpResult:
        """Solve from the initial state ``params['x0']`` with the given initial guess."""
        x0 = params[self.layout.blocks["x0"][0]]
        u_prev = params[self.layout.blocks["u_prev"][0]]
        w0 = np.zeros(self.nw)
        w0[self._ix] = x_guess
        w0[self._iu] = u_guess
        w0[self._ia] = np.vstack([u_prev[None, :], u_guess])
        w0[self._ix[0]] = x0
        applied = params[self.layout.blocks["applied"][0]] if self._iapp.size else None
        if applied is not None:
            w0[self._iapp] = applied_rollout(applied, u_guess, self._alpha, with_start=True)
        lbx, ubx = self.bounds(x0, v_max, u_prev, applied)
        w0 = np.clip(w0, lbx, ubx)
        args: dict[str, Any] = {"x0": w0, "p": params, "lbx": lbx, "ubx": ubx,
                                "lbg": self._lbg, "ubg": self._ubg}
        if lam_g is not None and (self.config.solver == "ipopt" or self.config.rti):
            args["lam_g0"] = lam_g
        t0 = time.perf_counter()
        sol, success, status, iters = self._run(self._solver, args, self.config.rti)
        if not success and self._retry is not None:
            sol, success, retry_status, more = self._run(self._retry, args)
            status, iters = f"fatrop: {status}; ipopt: {retry_status}", iters + more
        solve_ms = (time.perf_counter() - t0) * 1e3
        w = sol["x"]
        terms = self._evaluate_terms(w, params)
        return OcpResult(
            u=w[self._iu], x=w[self._ix], success=success, status=status,
            iterations=iters, solve_ms=solve_ms, cost=float(sol["f"][0]),
            terms={t.name: float(v) for t, v in zip(self.terms, terms, strict=True)},
            lam_g=sol["lam_g"],
        )

    def term_values(self, params: np.ndarray, x: np.ndarray, u: np.ndarray,
                    u_prev: np.ndarray | None = None) -> dict[str, float]:
        """Each cost term summed over the horizon for the states ``x`` (N+1, 6) and inputs
        ``u`` (N, 2), by its ``control.cost`` name (what ``OcpResult.terms`` holds)."""
        w = np.zeros(self.nw)
        w[self._ix], w[self._iu] = x, u
        w[self._ia] = np.vstack([np.zeros((1, NU)) if u_prev is None else u_prev[None, :], u])
        values = self._evaluate_terms(w, params)
        return {t.name: float(v) for t, v in zip(self.terms, values, strict=True)}

    def _evaluate_terms(self, w: np.ndarray, params: np.ndarray) -> np.ndarray:
        call = self._call(self._terms)
        return call(w, params)[call.names_out[0]]

    def _run(self, solver: ca.Function | solver_cache.LazyFunction, args: dict[str, Any],
             rti: bool = False) -> tuple[dict[str, np.ndarray], bool, str, int]:
        call = self._call(solver)
        sol = call(**args)
        stats = call.stats()
        status = str(stats.get("return_status", stats.get("success", "")))
        success = (bool(stats.get("success", False)) or status in _IPOPT_SUCCESS
                   or (rti and status == _RTI_DONE))
        if not np.all(np.isfinite(sol["x"])):
            success, status = False, f"{status} (non-finite solution)"
        return sol, success, status, int(stats.get("iter_count", 0))


def shift_guess(x: np.ndarray, u: np.ndarray, vehicle: VehicleParams,
                dt: float) -> tuple[np.ndarray, np.ndarray]:
    """The previous plan shifted one step, its tail extended by repeating the last input.

    Only successful (finite) plans are kept by the Driver, so the shifted one is finite too.
    """
    u_new = np.vstack([u[1:], u[-1:]])
    x_new = np.vstack([x[1:], step_numpy(x[-1], u[-1], vehicle, dt)[None, :]])
    return x_new, u_new
