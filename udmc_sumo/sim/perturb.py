"""V2X uncertainties on what a Driver observes: noisy, late and lost messages about other agents.

The paper tests robustness to "V2X uncertainties"; here they act on the agents of an
``Observation`` only (the ego knows its own state), between the observer and ``Driver.step``,
while the metrics keep judging the true Observation:

- Gaussian noise on each agent's position (``position_sd_m``, on x and y) and speed
  (``speed_sd_mps``, along its heading), on the current pose and the last history row, which is
  the same state;
- a latency of ``latency_steps`` control steps: the Driver sees the agents as they were then;
- each agent's message is lost with ``drop_probability`` per step; the Driver then keeps the
  last message it received from that agent (a V2X receiver's last known state), or does not see
  the agent at all if none came yet.

Every draw comes from one generator seeded with the trial seed, so a perturbed run repeats.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass, replace

import numpy as np

from udmc_sumo.checks import check_positive, check_range
from udmc_sumo.observation import Agent, Observation


@dataclass(frozen=True)
class Perturbation:
    position_sd_m: float = 0.0
    speed_sd_mps: float = 0.0
    latency_steps: int = 0
    drop_probability: float = 0.0

    def __post_init__(self) -> None:
        check_positive(self, (), allow_zero=("position_sd_m", "speed_sd_mps"))
        check_range(self, "latency_steps", 0, 1000, integer=True)
        check_range(self, "drop_probability", 0.0, 1.0)

    @property
    def active(self) -> bool:
        return self != Perturbation()


class ObservationPerturber:
    """``perturber(obs)`` is the Observation the Driver is given (module docstring)."""

    def __init__(self, perturbation: Perturbation, seed: int) -> None:
        self.p = perturbation
        self.rng = np.random.default_rng(seed)
        self._delayed: deque[tuple[tuple[Agent, ...], tuple[Agent, ...]]] = deque(
            maxlen=perturbation.latency_steps + 1)
        self._last_received: dict[str, Agent] = {}

    def __call__(self, obs: Observation) -> Observation:
        self._delayed.append((obs.agents, obs.far_vehicles))
        # Until latency_steps observations have passed, the oldest one is what has arrived.
        arrived, arrived_far = self._delayed[0]
        return replace(obs, agents=self._receive(arrived), far_vehicles=self._receive(arrived_far))

    def _receive(self, arrived: tuple[Agent, ...]) -> tuple[Agent, ...]:
        seen = []
        for agent in arrived:
            if self.p.drop_probability > 0 and self.rng.random() < self.p.drop_probability:
                held = self._last_received.get(agent.id)
                if held is not None:
                    seen.append(held)
                continue
            noisy = self._noisy(agent)
            self._last_received[agent.id] = noisy
            seen.append(noisy)
        return tuple(seen)

    def _noisy(self, agent: Agent) -> Agent:
        if self.p.position_sd_m == 0 and self.p.speed_sd_mps == 0:
            return agent
        dx, dy = self.rng.normal(0.0, self.p.position_sd_m, 2) if self.p.position_sd_m else (0, 0)
        dv = float(self.rng.normal(0.0, self.p.speed_sd_mps)) if self.p.speed_sd_mps else 0.0
        yaw = float(agent.pose[2])
        dvel = np.array([dv * math.cos(yaw), dv * math.sin(yaw)])
        pose = agent.pose.copy()
        pose[:2] += (dx, dy)
        history = agent.history.copy()
        history[-1, :2] += (dx, dy)
        history[-1, 3:5] += dvel
        return replace(agent, pose=pose, velocity=agent.velocity + dvel, speed=agent.speed + dv,
                       history=history)
