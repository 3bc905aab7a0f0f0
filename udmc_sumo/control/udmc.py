"""``UDMCDriver``: Observation -> one OCP solve -> Command (paper Sec. IV).

Each step fills the OCP's parameter vector from the Observation: the reference of the horizon
from the smoothed global path, the lane lines of every horizon step (real markings, plus the
virtual fields in junctions and turning lanes), the surrounding vehicles and pedestrians with
their predicted next N poses in fixed masked slots, the leader for the TTC field and the red
light, or a virtual stop line where it must let a pedestrian or a vehicle with the right of way
go first (``right_of_way``). It warm-starts from the shifted previous solution, checks the
solver's status and falls back to the shifted previous plan (or, without one, to braking along
the lane), counting every fallback as a solver failure.
"""

from __future__ import annotations

import logging
import math
import time
from dataclasses import dataclass, field, replace
from typing import TYPE_CHECKING

import numpy as np

from udmc_sumo.control.ocp import OcpConfig, UdmcOcp, shift_guess
from udmc_sumo.control.right_of_way import RightOfWayConfig, must_yield, yield_points
from udmc_sumo.driver import Command, DriverContext, EgoMode, SolverStats
from udmc_sumo.maps.route import (
    HorizonConfig,
    LaneLines,
    ReferencePath,
    lane_lines,
    speed_profile,
)
from udmc_sumo.observation import Agent, LightState, Observation
from udmc_sumo.vehicle import rollout_numpy

if TYPE_CHECKING:
    from udmc_sumo.prediction import Predictor

log = logging.getLogger(__name__)

_REF_VEH_LENGTH, _REF_VEH_WIDTH = 4.69, 1.85  # the car Table II's r_a, r_b were tuned for
_VIRTUAL_LINE_HALF_WIDTH = 50.0
"""Lateral walls of a virtual stop line's TL field [m]: the field's walls are straight lines
in the stop line's frame, and a line placed ahead on a curve (a junction entry, a crosswalk
round the corner) would put the ego outside them; the lane lines keep it in lane anyway."""


@dataclass(frozen=True)
class UdmcConfig:
    """Options of the UDMC Driver around its OCP."""

    ocp: OcpConfig = field(default_factory=OcpConfig)
    horizon: HorizonConfig = field(default_factory=lambda: HorizonConfig(d_max=2.0))
    """Reference speed profile; stops (goal, red light) are planned at 2 m/s^2, so that the
    OCP, which follows the reference with some lag, never has to brake hard at the end."""
    predictor: str = "igpr"
    """Motion predictor of surrounding agents: ``igpr``, ``cv``, ``ctrv`` or ``none``."""
    uncertainty_aware: bool = False
    """Widen vehicle and pedestrian fields by the predictor's standard deviation."""
    vehicle_radius: float = 60.0
    """Vehicles farther than this from the ego are ignored [m]."""
    pedestrian_radius: float = 30.0
    """[m]"""
    yield_corridor: float = 1.5
    """A pedestrian within this distance of the ego's lane (beside the lane's half width), or
    predicted there within ``yield_time``, makes the ego stop before it [m]."""
    yield_time: float = 2.0
    """How far ahead a pedestrian's walk is extrapolated for yielding [s]."""
    yield_gap: float = 2.0
    """Distance kept between the ego's front and the pedestrian's crossing point [m]."""
    leader_range: float = 60.0
    """Look this far ahead along the path for a leader [m]."""
    speed_margin: float = 1.05
    """Hard speed bound = target speed times this."""
    max_fallback_steps: int = 5
    """Consecutive failures served from the previous plan before braking."""
    fallback_decel: float = 3.0
    """Deceleration when braking along the lane [m/s^2]."""
    yellow_decel: float = 3.0
    """Stop for yellow when the stop line can be reached with this deceleration [m/s^2]."""
    stop_margin: float = 1.0
    """The reference stops the ego's front this far before a red light's stop line [m]."""
    right_of_way: RightOfWayConfig | None = field(default_factory=RightOfWayConfig)
    """Yield at junctions to the links SUMO's logic gives priority (``right_of_way``); None
    leaves crossing traffic to the vehicle fields alone, as in the paper."""


class UDMCDriver:
    name = "udmc"
    ego_mode = EgoMode.MOVED

    def __init__(self, config: UdmcConfig = UdmcConfig()) -> None:
        self.config = config
        self.ocp: UdmcOcp | None = None
        self.predictors: dict[str, Predictor] = {}

    # -- set-up -------------------------------------------------------------------------------
    def reset(self, context: DriverContext) -> None:
        from udmc_sumo.prediction import make_predictor

        self.context = context
        cfg = self.config
        ocp_cfg = replace(cfg.ocp, dt=context.dt)
        if self.ocp is None or self.ocp.config != ocp_cfg or self.ocp.vehicle != context.vehicle:
            self.ocp = UdmcOcp(ocp_cfg, context.vehicle)
        self.predictors = {kind: make_predictor(cfg.predictor, kind)
                           for kind in ("vehicle", "pedestrian")}
        route = context.route
        self.path = ReferencePath.from_route(context.network, route)
        self.yield_points = (() if cfg.right_of_way is None else
                             yield_points(self.path, context.network, cfg.right_of_way))
        self._standing_since: dict[str, float] = {}
        self._s: float | None = None
        self._plan_x: np.ndarray | None = None
        self._plan_u: np.ndarray | None = None
        self._lam_g: np.ndarray | None = None
        self._since_success = 0
        self._u_prev = np.zeros(2)
        self.v_max = context.target_speed * cfg.speed_margin

    # -- one step -----------------------------------------------------------------------------
    def step(self, obs: Observation) -> Command:
        assert self.ocp is not None, "reset() first"
        t0 = time.perf_counter()
        n = self.ocp.config.horizon
        ego = obs.ego
        s0, _ = self.path.project(ego[:2], s_hint=self._s)
        self._s = s0
        dt, target = self.ocp.config.dt, self.context.target_speed
        # Every optional term starts switched off and well posed; the steps below fill in.
        values = self.ocp.neutral_values(ego)
        tl, stop_s = self._light(obs, s0, values["tl"])
        if stop_s is None:
            # A pedestrian in the ego's way, or a junction it must give way at, is a red light
            # for it: same field, same stop; the nearer one counts.
            stops = [self._yield_to_pedestrians(obs, s0, tl), self._yield_to_vehicles(obs, s0, tl)]
            tl, stop_s = min(stops, key=lambda t: math.inf if t[1] is None else t[1])
        hz = self.config.horizon
        s_steps, _ = speed_profile(self.path, s0, float(ego[3]), target, n=n, dt=dt,
                                   config=hz, stop_s=stop_s)
        s_steps = s_steps[1:]
        ref = np.empty((n, 4))
        ref[:, :2] = self.path.position(s_steps)
        ref[:, 2] = _unwrap_near(np.asarray(self.path.heading(s_steps)), float(ego[2]))
        # Points ramp from the current speed, but the speed term asks for the desired speed
        # (target, curve and goal limits): with the ramp's own speeds in the cost, a slow car
        # is told it is nearly on target and accelerates at a fraction of what it may.
        end = self.path.end_s if stop_s is None else min(stop_s, self.path.end_s)
        kappa = np.abs(np.asarray(self.path.curvature(s_steps)))
        with np.errstate(divide="ignore"):
            ref[:, 3] = np.minimum.reduce([
                np.full(n, target), np.sqrt(hz.a_lat_max / kappa),
                np.sqrt(2.0 * hz.d_max * np.maximum(end - s_steps, 0.0))])
        lines = self._lines(s_steps)
        predictions = self._agents(obs, s0, values)
        values["tl"] = tl
        values["u_prev"] = self._u_prev
        values["ref"] = ref
        values["line_offset"] = lines.offset
        values["line_nr"] = (lines.kind == 2).astype(float)
        values["line_cr"] = (lines.kind == 1).astype(float)
        params = self.ocp.layout.pack(values)
        x_guess, u_guess = self._guess(ego, ref)
        prep_ms = (time.perf_counter() - t0) * 1e3
        # Kept for shadow solves of other solver configurations on identical inputs (benchmarks).
        self.last_params, self.last_guess = params, (x_guess, u_guess)
        res = self.ocp.solve(params, x_guess, u_guess, self.v_max, self._lam_g)
        if res.success:
            self._plan_x, self._plan_u, self._lam_g = res.x, res.u, res.lam_g
            self._since_success = 0
            control, planned = res.u[0], res.x
        else:
            self._lam_g = None
            control, planned = self._fallback(ego, ref)
        self._u_prev = np.asarray(control, dtype=float)
        return Command(
            control=self._u_prev.copy(), planned_states=planned, predictions=predictions,
            potentials=res.terms,
            solver=SolverStats(status=res.status, success=res.success,
                               iterations=res.iterations, solve_ms=res.solve_ms,
                               prep_ms=prep_ms, fallback=not res.success),
        )

    def _lines(self, s_steps: np.ndarray) -> LaneLines:
        """Lane lines of the horizon, computed at its first, middle and last point and where
        the path moves onto another lane.

        Lines change slowly along one lane, so in between offsets are interpolated (a third of
        the cost of all ten points); across a change of lane they may jump, so a point takes the
        lines of the nearest sample on its own lane.
        """
        n = len(s_steps)
        idx = {0, n // 2, n - 1}
        if not self.path.on_one_lane(float(s_steps[0]), float(s_steps[-1])):
            lanes = [self.path.road_lane_at(float(s)) for s in s_steps]
            for k in range(1, n):
                if lanes[k] is not lanes[k - 1]:
                    idx |= {k - 1, k}
        idx_arr = np.array(sorted(idx))
        few = lane_lines(self.path, self.context.network, s_steps[idx_arr],
                         slots=self.ocp.config.line_slots)  # type: ignore[union-attr]
        if len(idx_arr) == n:
            return few
        offset = np.empty((n, few.offset.shape[1]))
        pick = np.empty(n, dtype=np.int64)
        for k in range(n):
            j = int(np.searchsorted(idx_arr, k))
            if idx_arr[j] == k:
                offset[k], pick[k] = few.offset[j], j
                continue
            # Samples on both sides, on this lane (a lane's run begins and ends with a sample).
            a, b = j - 1, j
            w = (k - idx_arr[a]) / (idx_arr[b] - idx_arr[a])
            pick[k] = a if w < 0.5 else b
            if np.array_equal(few.kind[a], few.kind[b]) and few.virtual[a] == few.virtual[b]:
                offset[k] = (1 - w) * few.offset[a] + w * few.offset[b]
            else:
                offset[k] = few.offset[pick[k]]
        return LaneLines(offset=offset, kind=few.kind[pick], lane_width=few.lane_width[pick],
                         own_left=few.own_left[pick], own_right=few.own_right[pick],
                         virtual=few.virtual[pick], turn=few.turn[pick])

    def _guess(self, ego: np.ndarray, ref: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        n = self.ocp.config.horizon  # type: ignore[union-attr]
        if self._plan_x is not None and self._plan_u is not None:
            x, u = shift_guess(self._plan_x, self._plan_u, self.context.vehicle,
                               self.context.dt)
            # The ego's yaw is wrapped to (-pi, pi]; the plan's is continuous. Bring the plan
            # into the ego's branch, or the guess would start 2 pi away from x0.
            x[:, 2] += 2 * math.pi * round((float(ego[2]) - x[0, 2]) / (2 * math.pi))
            x[0] = ego
            return x, u
        x = np.zeros((n + 1, 6))
        x[0] = ego
        x[1:, :3] = ref[:, :3]
        x[1:, 3] = ref[:, 3]
        return x, np.zeros((n, 2))

    def _fallback(self, ego: np.ndarray, ref: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Shifted previous plan while it lasts; else brake and steer towards the reference."""
        self._since_success += 1
        cfg, c = self.config, self.ocp.config  # type: ignore[union-attr]
        if (self._plan_u is not None and self._since_success <= cfg.max_fallback_steps
                and self._since_success < c.horizon):
            u = self._plan_u[self._since_success]
            x = self._plan_x[self._since_success:]  # type: ignore[index]
            return np.asarray(u, dtype=float), x
        # The old plan is used up: the next solve starts afresh from the reference.
        self._plan_x = self._plan_u = None
        # Pure pursuit on the reference point two steps ahead, braking firmly.
        tx, ty = ref[min(3, len(ref) - 1), :2]
        alpha = math.atan2(ty - ego[1], tx - ego[0]) - ego[2]
        look = max(math.hypot(tx - ego[0], ty - ego[1]), 1.0)
        wheelbase = self.context.vehicle.lf + self.context.vehicle.lr
        delta = float(np.clip(math.atan2(2 * wheelbase * math.sin(alpha), look),
                              -c.delta_max, c.delta_max))
        a = -cfg.fallback_decel if ego[3] > 0.1 else 0.0
        u = np.array([a, delta])
        return u, rollout_numpy(ego, np.tile(u, (c.horizon, 1)), self.context.vehicle,
                                self.context.dt)

    # -- parameters from the Observation -----------------------------------------------------
    def _agents(self, obs: Observation, s0: float,
                out: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
        """Fill the vehicle, leader and pedestrian slots of ``out``; returns the predictions."""
        c, cfg = self.ocp.config, self.config  # type: ignore[union-attr]
        n, k, q = c.horizon, c.max_vehicles, c.max_pedestrians
        ego = obs.ego
        predictions: dict[str, np.ndarray] = {}

        def near(agents: tuple[Agent, ...], radius: float, slots: int) -> list[Agent]:
            d = [(math.hypot(a.pose[0] - ego[0], a.pose[1] - ego[1]), a) for a in agents]
            return [a for dist, a in sorted(d, key=lambda t: t[0]) if dist <= radius][:slots]

        vehicles = near(tuple(a for a in obs.vehicles() if not self._is_follower(a, ego, s0)),
                        cfg.vehicle_radius, k)
        if vehicles:
            pred = self.predictors["vehicle"].predict(np.stack([a.history for a in vehicles]),
                                                      dt=c.dt, horizon=n,
                                                      with_std=cfg.uncertainty_aware)
            for i, a in enumerate(vehicles):
                m = pred.mean[i]
                out["veh"][i] = m.ravel()
                infl = float(np.max(pred.std[i, :, :2])) if cfg.uncertainty_aware else 0.0
                pcfg = c.potentials
                out["veh_shape"][i] = (1.0, pcfg.r_a * a.length / _REF_VEH_LENGTH,
                                       pcfg.r_b * a.width / _REF_VEH_WIDTH, infl)
                predictions[a.id] = m
            lead = self._leader(vehicles, s0)
            if lead is not None:
                m, half = pred.mean[lead], 0.5 * vehicles[lead].length
                out["lead"] = m[:, :2] - half * np.c_[np.cos(m[:, 2]), np.sin(m[:, 2])]
                out["lead_info"] = np.array([1.0, *vehicles[lead].velocity])
        persons = near(obs.persons(), cfg.pedestrian_radius, q)
        if persons:
            pred = self.predictors["pedestrian"].predict(np.stack([a.history for a in persons]),
                                                         dt=c.dt, horizon=n,
                                                         with_std=cfg.uncertainty_aware)
            for i, a in enumerate(persons):
                out["ped"][i] = pred.mean[i, :, :2].ravel()
                infl = float(np.max(pred.std[i, :, :2])) if cfg.uncertainty_aware else 0.0
                out["ped_shape"][i] = (1.0, infl)
                predictions[a.id] = pred.mean[i]
        return predictions

    def _yield_to_pedestrians(self, obs: Observation, s0: float, tl: np.ndarray
                              ) -> tuple[np.ndarray, float | None]:
        """Stop position before the nearest pedestrian who is, or will soon be, on the path.

        Not in the paper, where F_PD alone (felt 0.5 s ahead) made the ego swerve round people
        on a crosswalk at speed. Here a pedestrian whose position, or straight-line walk over
        ``yield_time``, comes within the lane plus ``yield_corridor`` of the path ahead turns on
        the TL field at a virtual stop line before them, and the reference stops there.
        """
        cfg = self.config
        half = 0.5 * float(self.path.lane_at(s0).width) + cfg.yield_corridor
        ego = obs.ego
        best: float | None = None
        for a in obs.persons():
            if math.hypot(a.pose[0] - ego[0], a.pose[1] - ego[1]) > cfg.pedestrian_radius:
                continue
            for t in (0.0, 0.5 * cfg.yield_time, cfg.yield_time):
                xy = a.pose[:2] + t * a.velocity
                sp, dp = self.path.project(xy, s_hint=s0, window=cfg.pedestrian_radius)
                if abs(dp) < half and sp > s0 and (best is None or sp < best):
                    best = sp
        if best is None:
            return tl, None
        front = 0.5 * self.context.vehicle.length
        line_s = best - cfg.yield_gap
        if line_s - front <= s0:
            return tl, None  # too late to stop before them: F_PD must keep the distance
        x, y = self.path.position(line_s)
        w = _VIRTUAL_LINE_HALF_WIDTH
        tl = np.array([1.0, x, y, float(self.path.heading(line_s)), w, -w])
        return tl, line_s - front - cfg.stop_margin

    def _yield_to_vehicles(self, obs: Observation, s0: float, tl: np.ndarray
                           ) -> tuple[np.ndarray, float | None]:
        """Stop at the entry of the next junction while a foe with the right of way is coming
        (``right_of_way.must_yield``)."""
        cfg = self.config.right_of_way
        if cfg is None or not self.yield_points:
            return tl, None
        front = 0.5 * self.context.vehicle.length
        vehicles = obs.vehicles()
        standing = self._standing_since
        for gone in set(standing) - {a.id for a in vehicles if a.speed < cfg.min_speed}:
            del standing[gone]
        for a in vehicles:
            if a.speed < cfg.min_speed:
                standing.setdefault(a.id, obs.time)
        point = must_yield(self.yield_points, vehicles, obs.lights, self.context.network,
                           s0, float(obs.ego[3]), front, self.context.target_speed, cfg,
                           stop_margin=self.config.stop_margin,
                           standing_for=lambda i: obs.time - standing.get(i, obs.time))
        if point is None:
            return tl, None
        line_s = point.entry_s
        x, y = self.path.position(line_s)
        w = _VIRTUAL_LINE_HALF_WIDTH
        tl = np.array([1.0, x, y, float(self.path.heading(line_s)), w, -w])
        return tl, max(line_s - front - self.config.stop_margin, s0)

    def _is_follower(self, agent: Agent, ego: np.ndarray, s0: float) -> bool:
        """A vehicle behind the ego in the ego's own lane, going the same way.

        Its field would push the ego forward (into a red light, onto its leader); keeping the
        distance is the follower's job. Vehicles behind in other lanes stay: they matter for
        lane changes.
        """
        dx, dy = agent.pose[0] - ego[0], agent.pose[1] - ego[1]
        c, s = math.cos(ego[2]), math.sin(ego[2])
        behind, lateral = dx * c + dy * s, -dx * s + dy * c
        same_way = math.cos(agent.pose[2] - ego[2]) > math.cos(math.radians(45))
        half = 0.5 * float(self.path.lane_at(s0).width)
        return behind < 0.0 and abs(lateral) < half and same_way

    def _leader(self, vehicles: list[Agent], s0: float) -> int | None:
        """Index of the nearest vehicle ahead on the path, moving the same way."""
        best: tuple[float, int] | None = None
        for i, a in enumerate(vehicles):
            s, d = self.path.project(a.pose[:2], s_hint=s0, window=self.config.leader_range)
            if not 0.0 < s - s0 <= self.config.leader_range:
                continue
            if abs(d) > 0.5 * self.path.lane_at(s).width + 0.3:
                continue
            rel = math.cos(a.pose[2] - float(self.path.heading(s)))
            if rel < math.cos(math.radians(60)):
                continue  # crossing or oncoming: the vehicle fields handle it, not TTC
            if best is None or s < best[0]:
                best = (s, i)
        return None if best is None else best[1]

    def _light(self, obs: Observation, s0: float, tl: np.ndarray
               ) -> tuple[np.ndarray, float | None]:
        """The TL field's parameters and, when the ego must stop, the path position to stop at.

        The field (c_TL = 1) is on for a red light, and for a yellow one the ego can still stop
        for comfortably. Unlike the paper, the reference also stops at the line: with a 0.5 s
        horizon the field alone is felt only metres before the line and forces hard braking.
        """
        for light in obs.lights:
            if light.distance <= 0.0 or not np.all(np.isfinite(light.stop_line)):
                continue
            if light.state is LightState.GREEN or light.state is LightState.OFF:
                break
            v = float(obs.ego[3])
            if light.state is LightState.YELLOW and v**2 > 2 * self.config.yellow_decel * \
                    light.distance:
                break  # too close to stop comfortably: yellow lets us pass
            half = 0.5 * float(self.path.lane_at(s0).width)
            tl = np.array([1.0, *light.stop_line, half, -half])
            s_line, _ = self.path.project(light.stop_line[:2], s_hint=s0,
                                          window=light.distance + 20.0)
            margin = 0.5 * self.context.vehicle.length + self.config.stop_margin
            return tl, max(s_line - margin, s0)
        return tl, None

def _unwrap_near(yaws: np.ndarray, anchor: float) -> np.ndarray:
    """Headings made continuous and within pi of ``anchor`` (the ego's yaw)."""
    out = np.unwrap(np.asarray(yaws, dtype=float))
    out += 2 * math.pi * round((anchor - out[0]) / (2 * math.pi))
    return out
