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

With zero measurement noise the filter follows each message exactly (gain 1), so a tracked
noise-free run differs from an untracked one only by the latency extrapolation.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass, replace

import numpy as np

from udmc_sumo.angles import wrap_angle
from udmc_sumo.checks import check_positive, check_range
from udmc_sumo.observation import HISTORY_LEN, Agent, AgentKind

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


def _rotation(angle: float) -> np.ndarray:
    c, s = math.cos(angle), math.sin(angle)
    return np.array([[c, -s], [s, c]])


def _turn_transition(yaw_rate: float, tau: float) -> np.ndarray:
    """``F`` of ``[x, y, vx, vy]`` over ``tau`` [s], the velocity turning at ``yaw_rate``."""
    theta = yaw_rate * tau
    if abs(theta) < 1e-6:
        m = tau * np.eye(2)
    else:
        # Integral of the turning velocity: position moves by M v.
        m = np.array([[math.sin(theta), -(1.0 - math.cos(theta))],
                      [1.0 - math.cos(theta), math.sin(theta)]]) / yaw_rate
    f = np.eye(4)
    f[:2, 2:] = m
    f[2:, 2:] = _rotation(theta)
    return f


def _accel_noise(yaw: float, accel_sd: tuple[float, float], tau: float) -> np.ndarray:
    """``Q`` of a piecewise-constant white acceleration with spreads along and across ``yaw``."""
    r = _rotation(yaw)
    a = r @ np.diag([accel_sd[0] ** 2, accel_sd[1] ** 2]) @ r.T
    q = np.empty((4, 4))
    q[:2, :2] = 0.25 * tau**4 * a
    q[:2, 2:] = q[2:, :2] = 0.5 * tau**3 * a
    q[2:, 2:] = tau**2 * a
    return q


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
    (module docstring); one instance per episode (``reset`` starts afresh)."""

    def __init__(self, config: AgentFilterConfig, dt: float) -> None:
        if not dt > 0:
            raise ValueError(f"AgentTracker: dt must be positive, got {dt}")
        self.config = config
        self.dt = dt
        self._tracks: dict[str, _Track] = {}
        self._pos_var = config.position_sd**2
        self._vel_var = (max(config.speed_sd, VELOCITY_SD_FLOOR) ** 2,
                         VELOCITY_SD_FLOOR**2)

    def reset(self) -> None:
        self._tracks.clear()

    def margin(self, agent_id: str) -> float:
        """[m] How much wider the agent's field should be for the uncertainty of its estimated
        position (0 for an agent not tracked)."""
        track = self._tracks.get(agent_id)
        return 0.0 if track is None else track.margin

    def update(self, agents: tuple[Agent, ...], time: float) -> tuple[Agent, ...]:
        """Filter this step's messages; the agents in the same order, estimated now."""
        seen = set()
        out = []
        for agent in agents:
            seen.add(agent.id)
            track = self._tracks.get(agent.id)
            message = _message(agent)
            if track is None:
                track = self._tracks[agent.id] = self._start(message, time)
            else:
                self._advance(track, agent.kind, time)
                if not np.array_equal(message, track.last_message):
                    self._correct(track, message, time)
                track.missed = 0
            track.accel = float(agent.accel)
            out.append(self._estimate(agent, track))
        for agent_id in list(self._tracks):
            if agent_id not in seen:
                self._tracks[agent_id].missed += 1
                if self._tracks[agent_id].missed > self.config.max_missed_steps:
                    del self._tracks[agent_id]
        return tuple(out)

    # -- the filter ---------------------------------------------------------------------------
    def _start(self, message: np.ndarray, time: float) -> _Track:
        x, y, yaw, vx, vy = message
        r_vel = self._velocity_cov(yaw)
        cov = np.zeros((4, 4))
        cov[:2, :2] = self._pos_var * np.eye(2)
        cov[2:, 2:] = r_vel
        state = np.array([x, y, vx, vy])
        row = np.array([x, y, yaw, vx, vy])
        return _Track(state=state, cov=cov, heading=np.array([yaw, 0.0]),
                      heading_cov=np.diag([YAW_SD_FLOOR**2, INITIAL_YAW_RATE_SD**2]),
                      time=time, rows=deque([row], maxlen=HISTORY_LEN),
                      last_message=message.copy())

    def _advance(self, track: _Track, kind: AgentKind, time: float) -> None:
        """Predict ``track`` to ``time`` (several steps if messages were missed)."""
        steps = round((time - track.time) / self.dt)
        accel_sd = (self.config.person_accel_sd if kind is AgentKind.PERSON
                    else self.config.vehicle_accel_sd)
        tau = self.dt
        f_h = np.array([[1.0, tau], [0.0, 1.0]])
        g_h = np.array([0.5 * tau**2, tau])
        for _ in range(max(steps, 0)):
            yaw, rate = track.heading
            track.heading = np.array([wrap_angle(yaw + rate * tau), rate])
            track.heading_cov = (f_h @ track.heading_cov @ f_h.T
                                 + self.config.yaw_accel_sd**2 * np.outer(g_h, g_h))
            f = _turn_transition(rate, tau)
            track.state = _step_state(track.state, yaw, rate, track.accel, tau)
            track.cov = f @ track.cov @ f.T + _accel_noise(yaw, accel_sd, tau)
            track.time += tau
            track.rows.append(self._row(track))
        track.time = time

    def _correct(self, track: _Track, message: np.ndarray, time: float) -> None:
        """Update ``track`` with this step's message (its last row is replaced)."""
        # Heading: scalar measurement of the yaw.
        innov_h = wrap_angle(float(message[2]) - float(track.heading[0]))
        s_h = track.heading_cov[0, 0] + YAW_SD_FLOOR**2
        k_h = track.heading_cov[:, 0] / s_h
        track.heading = track.heading + k_h * innov_h
        track.heading[0] = wrap_angle(float(track.heading[0]))
        track.heading_cov = track.heading_cov - np.outer(k_h, track.heading_cov[0])
        # Position and velocity: the whole state is measured (H = I).
        z = np.array([message[0], message[1], message[3], message[4]])
        r = np.zeros((4, 4))
        r[:2, :2] = self._pos_var * np.eye(2)
        r[2:, 2:] = self._velocity_cov(float(message[2]))
        innov = z - track.state
        s = track.cov + r
        gate = self.config.gate_sigma
        if self._pos_var > 0 and innov[:2] @ np.linalg.solve(s[:2, :2], innov[:2]) > gate**2:
            restarted = self._start(message, time)
            track.state, track.cov = restarted.state, restarted.cov
            track.heading, track.heading_cov = restarted.heading, restarted.heading_cov
            track.rows.clear()
        else:
            gain = np.linalg.solve(s.T, track.cov.T).T
            track.state = track.state + gain @ innov
            i_k = np.eye(4) - gain
            # Joseph form: the covariance stays symmetric and positive with a gain near 1.
            track.cov = i_k @ track.cov @ i_k.T + gain @ r @ gain.T
            if track.rows:
                track.rows.pop()
        track.rows.append(self._row(track))
        track.last_message = message.copy()

    def _velocity_cov(self, yaw: float) -> np.ndarray:
        r = _rotation(yaw)
        return r @ np.diag(self._vel_var) @ r.T

    @staticmethod
    def _row(track: _Track) -> np.ndarray:
        x, y, vx, vy = track.state
        return np.array([x, y, track.heading[0], vx, vy])

    # -- what the Driver is given -------------------------------------------------------------
    def _estimate(self, agent: Agent, track: _Track) -> Agent:
        """``agent`` with the track's state, extrapolated by the latency, and its history."""
        rows = list(track.rows)
        state, (yaw, rate), cov = track.state, track.heading, track.cov
        accel_sd = (self.config.person_accel_sd if agent.kind is AgentKind.PERSON
                    else self.config.vehicle_accel_sd)
        for _ in range(self.config.latency_steps):
            f = _turn_transition(rate, self.dt)
            cov = f @ cov @ f.T + _accel_noise(yaw, accel_sd, self.dt)
            state = _step_state(state, yaw, rate, track.accel, self.dt)
            yaw = wrap_angle(yaw + rate * self.dt)
            rows.append(np.array([state[0], state[1], yaw, state[2], state[3]]))
        # The larger axis of the position's covariance ellipse.
        track.margin = self.config.margin_sigma * math.sqrt(
            max(float(np.linalg.eigvalsh(cov[:2, :2])[-1]), 0.0))
        rows = rows[-HISTORY_LEN:]
        history = np.stack([rows[0]] * (HISTORY_LEN - len(rows)) + rows)
        x, y, yaw_now, vx, vy = history[-1]
        speed = vx * math.cos(yaw_now) + vy * math.sin(yaw_now)
        return replace(agent, pose=np.array([x, y, yaw_now]), velocity=np.array([vx, vy]),
                       speed=float(speed), history=history)


def _step_state(state: np.ndarray, yaw: float, rate: float, accel: float, tau: float
                ) -> np.ndarray:
    """``[x, y, vx, vy]`` after ``tau`` [s] turning at ``rate`` with the reported ``accel``
    along ``yaw``; braking ends at a standstill (SUMO's vehicles do not reverse)."""
    out = _turn_transition(rate, tau) @ state
    heading = np.array([math.cos(yaw), math.sin(yaw)])
    along = float(state[2:] @ heading)
    if accel < 0 and along + accel * tau <= 0 <= along:
        stop = along / -accel
        out[:2] = state[:2] + heading * (0.5 * along * stop)
        out[2:] = state[2:] - heading * along
        return out
    out[:2] += heading * (0.5 * accel * tau**2)
    out[2:] += heading * (accel * tau)
    return out


def _message(agent: Agent) -> np.ndarray:
    """What one message says: ``[x, y, yaw, vx, vy]`` of the agent's current state."""
    return np.array([agent.pose[0], agent.pose[1], agent.pose[2],
                     agent.velocity[0], agent.velocity[1]], dtype=float)
