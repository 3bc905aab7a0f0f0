"""The agents' states estimated from noisy, late V2X observations, before prediction uses them.

A V2X receiver gets each agent's message (position, velocity, heading) with the sender's
measurement noise and some latency. The UDMC fields and the predictor read an agent's pose
and its last ``HISTORY_LEN`` states; fed the raw messages, 0.5 m of position noise moves a
neighbour's field by that much every step and the history's last row jumps against the rows
before it. ``AgentTracker`` keeps one Kalman filter per agent over the messages it received
and gives the Driver the filtered agents instead, each predicted forward by the known latency:

- heading: state ``[yaw, yaw_rate]``, constant turn rate with white yaw acceleration,
  measured yaw (innovation wrapped);
- position and velocity: state ``[x, y, vx, vy]``, the velocity turning at the filtered yaw
  rate (a linear CTRV: exact for a constant turn) and changing by the acceleration the message
  reports (a known input, so a braking leader is followed without lag), plus white
  acceleration along and across the heading with separate spreads (vehicles keep their lane
  far better than their speed); measured position and velocity;
- a message identical to the last one from the same agent (a lost message whose last known
  state is held) is no measurement: the track is only predicted;
- a position innovation beyond ``gate_sigma`` (an instantaneous SUMO lane change, an agent
  teleported) restarts the track from the message;
- the history given to the predictor is the track's own filtered rows, ending at the latency
  extrapolation: it is consistent with the pose, whatever the message's own history held.

With zero measurement noise the filter follows each message's position exactly (gain 1) and
its velocity within ``VELOCITY_SD_FLOOR``; the tracking stays a switch of the Driver
(``UdmcConfig.track_agents``, off by default), so noise-free runs are not touched.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass, replace

import numpy as np

from udmc_sumo.checks import check_positive, check_range
from udmc_sumo.observation import HISTORY_LEN, Agent, AgentKind
from udmc_sumo.prediction.base import wrap_angle

VELOCITY_SD_FLOOR = 0.05
"""[m/s] Smallest velocity measurement spread: keeps the innovation covariance invertible
when no speed noise is told, and covers the velocity across the heading."""
YAW_SD_FLOOR = 1e-3
"""[rad] Smallest heading measurement spread (the messages' yaw is taken as nearly exact)."""
INITIAL_YAW_RATE_SD = 0.5
"""[rad/s] Spread of a new track's yaw rate, which starts at zero."""


@dataclass(frozen=True)
class AgentFilterConfig:
    """What the tracker assumes about the messages and about how agents move."""

    position_sd: float = 0.5
    """[m] Measurement noise of a message's position, on each axis."""
    speed_sd: float = 0.5
    """[m/s] Measurement noise of a message's speed, along the heading."""
    latency_steps: int = 0
    """Control steps a message is late: each agent is predicted this far forward."""
    vehicle_accel_sd: tuple[float, float] = (1.5, 0.5)
    """[m/s^2] White-acceleration spread of a vehicle along and across its heading, beyond
    the acceleration its messages report."""
    person_accel_sd: tuple[float, float] = (1.0, 1.0)
    """[m/s^2] The same for a pedestrian."""
    yaw_accel_sd: float = 1.0
    """[rad/s^2] White yaw-acceleration spread."""
    margin_sigma: float = 2.0
    """The agents' fields widen by this many standard deviations of the estimated position
    (``AgentTracker.margin``)."""
    gate_sigma: float = 5.0
    """A position innovation beyond this many standard deviations restarts the track."""
    max_missed_steps: int = 20
    """A track not seen for more steps than this is forgotten."""

    def __post_init__(self) -> None:
        check_positive(self, ("yaw_accel_sd", "gate_sigma"),
                       ("position_sd", "speed_sd", "margin_sigma"))
        check_range(self, "latency_steps", 0, 1000, integer=True)
        check_range(self, "max_missed_steps", 0, 100000, integer=True)
        for name in ("vehicle_accel_sd", "person_accel_sd"):
            value = getattr(self, name)
            if (not isinstance(value, tuple) or len(value) != 2
                    or not all(isinstance(v, int | float) and v > 0 for v in value)):
                raise ValueError(f"AgentFilterConfig.{name} must be two positive numbers "
                                 f"(along, across the heading), got {value!r}")


def _rotations(angles: np.ndarray) -> np.ndarray:
    """``(m, 2, 2)`` rotation matrices by ``angles`` ``(m,)``."""
    c, s = np.cos(angles), np.sin(angles)
    return np.stack([np.stack([c, -s], -1), np.stack([s, c], -1)], -2)


def _turn_transitions(rates: np.ndarray, tau: float) -> np.ndarray:
    """``(m, 4, 4)`` ``F`` of ``[x, y, vx, vy]`` over ``tau`` [s], each velocity turning at its
    yaw rate ``rates`` ``(m,)`` [rad/s]."""
    theta = rates * tau
    small = np.abs(theta) < 1e-6
    w = np.where(small, 1.0, rates)
    # Position moves by M v, the integral of the turning velocity (its series for a small turn).
    m11 = np.where(small, tau, np.sin(theta) / w)
    m21 = np.where(small, 0.5 * theta * tau, (1.0 - np.cos(theta)) / w)
    f = np.tile(np.eye(4), (len(rates), 1, 1))
    f[:, 0, 2], f[:, 0, 3], f[:, 1, 2], f[:, 1, 3] = m11, -m21, m21, m11
    f[:, 2:, 2:] = _rotations(theta)
    return f


def _accel_noises(yaws: np.ndarray, accel_sd: np.ndarray, tau: float) -> np.ndarray:
    """``(m, 4, 4)`` ``Q`` of a piecewise-constant white acceleration with spreads
    ``accel_sd`` ``(m, 2)`` along and across each heading ``yaws``."""
    r = _rotations(yaws)
    a = np.einsum("mij,mj,mkj->mik", r, accel_sd**2, r)
    q = np.empty((len(yaws), 4, 4))
    q[:, :2, :2] = 0.25 * tau**4 * a
    q[:, :2, 2:] = q[:, 2:, :2] = 0.5 * tau**3 * a
    q[:, 2:, 2:] = tau**2 * a
    return q


def _step_states(state: np.ndarray, yaws: np.ndarray, rates: np.ndarray, accel: np.ndarray,
                 tau: float) -> np.ndarray:
    """``(m, 4)`` ``[x, y, vx, vy]`` after ``tau`` [s] turning at ``rates`` with the reported
    ``accel`` along ``yaws``; braking ends at a standstill (SUMO's vehicles do not reverse)."""
    out = np.einsum("mij,mj->mi", _turn_transitions(rates, tau), state)
    heading = np.stack([np.cos(yaws), np.sin(yaws)], -1)
    along = np.einsum("mi,mi->m", state[:, 2:], heading)
    out[:, :2] += heading * (0.5 * accel * tau**2)[:, None]
    out[:, 2:] += heading * (accel * tau)[:, None]
    stops = (accel < 0) & (along >= 0) & (along + accel * tau <= 0)
    if stops.any():
        t_stop = along[stops] / -accel[stops]
        h = heading[stops]
        out[stops, :2] = state[stops, :2] + h * (0.5 * along[stops] * t_stop)[:, None]
        out[stops, 2:] = state[stops, 2:] - h * along[stops, None]
    return out


def _largest_sd(cov: np.ndarray) -> np.ndarray:
    """``(m,)`` the larger semi-axis of each ``(m, 2, 2)`` covariance's ellipse (closed form)."""
    half_trace = 0.5 * (cov[:, 0, 0] + cov[:, 1, 1])
    det = cov[:, 0, 0] * cov[:, 1, 1] - cov[:, 0, 1] * cov[:, 1, 0]
    return np.sqrt(np.maximum(half_trace + np.sqrt(np.maximum(half_trace**2 - det, 0.0)), 0.0))


@dataclass
class _Track:
    """One agent's filter state at ``time`` (the time its last message was taken)."""

    state: np.ndarray
    """``[x, y, vx, vy]``"""
    cov: np.ndarray
    heading: np.ndarray
    """``[yaw, yaw_rate]``"""
    heading_cov: np.ndarray
    time: float
    rows: deque[np.ndarray]
    """Filtered history rows ``[x, y, yaw, vx, vy]``, oldest first, one per step."""
    last_message: np.ndarray
    accel: float = 0.0
    """[m/s^2] The acceleration along the heading the last message reported."""
    missed: int = 0
    margin: float = 0.0
    """[m] ``margin_sigma`` standard deviations of the position given to the Driver."""


class AgentTracker:
    """``tracker.update(agents, time)`` is the agents with filtered, latency-compensated states
    (module docstring); one instance per episode (``reset`` starts afresh). The filters of all
    agents run as one batch of arrays per step."""

    def __init__(self, config: AgentFilterConfig, dt: float) -> None:
        if not dt > 0:
            raise ValueError(f"AgentTracker: dt must be positive, got {dt}")
        self.config = config
        self.dt = dt
        self._tracks: dict[str, _Track] = {}
        self._pos_var = config.position_sd**2
        self._vel_var = np.array([max(config.speed_sd, VELOCITY_SD_FLOOR) ** 2,
                                  VELOCITY_SD_FLOOR**2])

    def reset(self) -> None:
        self._tracks.clear()

    def margin(self, agent_id: str) -> float:
        """[m] How much wider the agent's field should be for the uncertainty of its estimated
        position (0 for an agent not tracked)."""
        track = self._tracks.get(agent_id)
        return 0.0 if track is None else track.margin

    def update(self, agents: tuple[Agent, ...], time: float) -> tuple[Agent, ...]:
        """Filter this step's messages; the agents in the same order, estimated now."""
        if not agents:
            self._forget(set())
            return ()
        messages = np.array([_message(a) for a in agents])
        accel = np.array([float(a.accel) for a in agents])
        accel_sd = np.array([self.config.person_accel_sd if a.kind is AgentKind.PERSON
                             else self.config.vehicle_accel_sd for a in agents], dtype=float)
        known = [i for i, a in enumerate(agents) if a.id in self._tracks]
        for i, a in enumerate(agents):
            if a.id not in self._tracks:
                self._tracks[a.id] = self._start(messages[i], time)
        tracks = [self._tracks[a.id] for a in agents]
        if known:
            batch = [tracks[i] for i in known]
            self._advance(batch, accel_sd[known], time)
            fresh = [k for k, i in enumerate(known)
                     if not np.array_equal(messages[i], batch[k].last_message)]
            if fresh:
                self._correct([batch[k] for k in fresh], messages[[known[k] for k in fresh]],
                              time)
        for track, a in zip(tracks, accel, strict=True):
            track.accel = float(a)
            track.missed = 0
        self._forget({a.id for a in agents})
        return self._estimates(agents, tracks, accel_sd)

    def _forget(self, seen: set[str]) -> None:
        for agent_id in [k for k in self._tracks if k not in seen]:
            track = self._tracks[agent_id]
            track.missed += 1
            if track.missed > self.config.max_missed_steps:
                del self._tracks[agent_id]

    # -- the filter ---------------------------------------------------------------------------
    def _start(self, message: np.ndarray, time: float) -> _Track:
        x, y, yaw, vx, vy = message
        cov = np.zeros((4, 4))
        cov[:2, :2] = self._pos_var * np.eye(2)
        cov[2:, 2:] = self._velocity_covs(np.array([yaw]))[0]
        return _Track(state=np.array([x, y, vx, vy]), cov=cov, heading=np.array([yaw, 0.0]),
                      heading_cov=np.diag([YAW_SD_FLOOR**2, INITIAL_YAW_RATE_SD**2]),
                      time=time, rows=deque([message.copy()], maxlen=HISTORY_LEN),
                      last_message=message.copy())

    def _advance(self, tracks: list[_Track], accel_sd: np.ndarray, time: float) -> None:
        """Predict ``tracks`` to ``time``, one step at a time (several if messages were
        missed), appending a history row per step."""
        tau = self.dt
        steps = np.array([round((time - t.time) / tau) for t in tracks])
        state = np.stack([t.state for t in tracks])
        cov = np.stack([t.cov for t in tracks])
        heading = np.stack([t.heading for t in tracks])
        heading_cov = np.stack([t.heading_cov for t in tracks])
        accel = np.array([t.accel for t in tracks])
        f_h = np.array([[1.0, tau], [0.0, 1.0]])
        q_h = self.config.yaw_accel_sd**2 * np.outer([0.5 * tau**2, tau], [0.5 * tau**2, tau])
        for k in range(int(steps.max(initial=0))):
            on = steps > k
            yaw, rate = heading[on, 0], heading[on, 1]
            f = _turn_transitions(rate, tau)
            state[on] = _step_states(state[on], yaw, rate, accel[on], tau)
            cov[on] = f @ cov[on] @ f.transpose(0, 2, 1) + _accel_noises(yaw, accel_sd[on], tau)
            heading[on, 0] = wrap_angle(yaw + rate * tau)
            heading_cov[on] = f_h @ heading_cov[on] @ f_h.T + q_h
            for i in np.flatnonzero(on):
                tracks[i].rows.append(np.array([*state[i, :2], heading[i, 0], *state[i, 2:]]))
        for i, t in enumerate(tracks):
            t.state, t.cov, t.heading, t.heading_cov = state[i], cov[i], heading[i], heading_cov[i]
            t.time = time

    def _correct(self, tracks: list[_Track], messages: np.ndarray, time: float) -> None:
        """Update ``tracks`` with their messages ``(m, 5)``; each last history row becomes the
        corrected state."""
        state = np.stack([t.state for t in tracks])
        cov = np.stack([t.cov for t in tracks])
        heading = np.stack([t.heading for t in tracks])
        heading_cov = np.stack([t.heading_cov for t in tracks])
        # Heading: scalar measurement of the yaw.
        innov_h = wrap_angle(messages[:, 2] - heading[:, 0])
        gain_h = heading_cov[:, :, 0] / (heading_cov[:, 0, 0] + YAW_SD_FLOOR**2)[:, None]
        heading = heading + gain_h * innov_h[:, None]
        heading[:, 0] = wrap_angle(heading[:, 0])
        heading_cov = heading_cov - gain_h[:, :, None] * heading_cov[:, None, 0, :]
        # Position and velocity: the whole state is measured (H = I).
        r = np.zeros((len(tracks), 4, 4))
        r[:, :2, :2] = self._pos_var * np.eye(2)
        r[:, 2:, 2:] = self._velocity_covs(messages[:, 2])
        innov = messages[:, [0, 1, 3, 4]] - state
        s = cov + r
        gain = np.linalg.solve(s.transpose(0, 2, 1), cov.transpose(0, 2, 1)).transpose(0, 2, 1)
        state = state + np.einsum("mij,mj->mi", gain, innov)
        i_k = np.eye(4) - gain
        # Joseph form: the covariance stays symmetric and positive with a gain near 1.
        cov = (i_k @ cov @ i_k.transpose(0, 2, 1)
               + gain @ r @ gain.transpose(0, 2, 1))
        gate = np.zeros(len(tracks), dtype=bool)
        if self._pos_var > 0:
            d2 = np.einsum("mi,mi->m", innov[:, :2],
                           np.linalg.solve(s[:, :2, :2], innov[:, :2, None])[..., 0])
            gate = d2 > self.config.gate_sigma**2
        for i, t in enumerate(tracks):
            if gate[i]:
                # An instantaneous lane change or a teleport: start afresh from the message.
                fresh = self._start(messages[i], time)
                t.state, t.cov, t.heading = fresh.state, fresh.cov, fresh.heading
                t.heading_cov, t.rows = fresh.heading_cov, fresh.rows
            else:
                t.state, t.cov, t.heading, t.heading_cov = (state[i], cov[i], heading[i],
                                                            heading_cov[i])
                t.rows[-1] = np.array([*state[i, :2], heading[i, 0], *state[i, 2:]])
            t.last_message = messages[i].copy()

    def _velocity_covs(self, yaws: np.ndarray) -> np.ndarray:
        r = _rotations(yaws)
        return np.einsum("mij,j,mkj->mik", r, self._vel_var, r)

    # -- what the Driver is given -------------------------------------------------------------
    def _estimates(self, agents: tuple[Agent, ...], tracks: list[_Track],
                   accel_sd: np.ndarray) -> tuple[Agent, ...]:
        """The agents with their tracks' states extrapolated by the latency, their histories
        and margins."""
        state = np.stack([t.state for t in tracks])
        heading = np.stack([t.heading for t in tracks])
        accel = np.array([t.accel for t in tracks])
        latency = self.config.latency_steps
        extra = np.empty((latency, len(tracks), 5))
        yaw = heading[:, 0].copy()
        for k in range(latency):
            state = _step_states(state, yaw, heading[:, 1], accel, self.dt)
            yaw = wrap_angle(yaw + heading[:, 1] * self.dt)
            extra[k, :, :2], extra[k, :, 2], extra[k, :, 3:] = state[:, :2], yaw, state[:, 2:]
        cov = np.stack([t.cov for t in tracks])
        if latency:
            lag = latency * self.dt
            f = _turn_transitions(heading[:, 1], lag)
            cov = f @ cov @ f.transpose(0, 2, 1) + _accel_noises(heading[:, 0], accel_sd, lag)
        margins = self.config.margin_sigma * _largest_sd(cov[:, :2, :2])
        out = []
        for i, (agent, track) in enumerate(zip(agents, tracks, strict=True)):
            track.margin = float(margins[i])
            rows = [*track.rows, *extra[:, i]][-HISTORY_LEN:]
            history = np.stack([rows[0]] * (HISTORY_LEN - len(rows)) + rows)
            x, y, yaw_now, vx, vy = history[-1]
            speed = vx * math.cos(yaw_now) + vy * math.sin(yaw_now)
            out.append(replace(agent, pose=np.array([x, y, yaw_now]),
                               velocity=np.array([vx, vy]), speed=float(speed),
                               history=history))
        return tuple(out)


def _message(agent: Agent) -> np.ndarray:
    """What one message says: ``[x, y, yaw, vx, vy]`` of the agent's current state."""
    return np.array([agent.pose[0], agent.pose[1], agent.pose[2],
                     agent.velocity[0], agent.velocity[1]], dtype=float)
