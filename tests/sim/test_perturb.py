"""V2X perturbations of what the Driver observes (``sim.perturb``) and their place in the loop:
the Driver sees the perturbed Observation, the step log and the metrics the true one."""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from udmc_sumo.driver import Command, DriverContext, EgoMode
from udmc_sumo.experiments.episode import run_episode
from udmc_sumo.observation import HISTORY_LEN, Agent, AgentKind, Observation
from udmc_sumo.scenario import load_scenario
from udmc_sumo.sim.perturb import ObservationPerturber, Perturbation


def agent(name: str, x: float) -> Agent:
    history = np.tile([x, 0.0, 0.0, 5.0, 0.0], (HISTORY_LEN, 1))
    return Agent(id=name, kind=AgentKind.VEHICLE, pose=np.array([x, 0.0, 0.0]),
                 velocity=np.array([5.0, 0.0]), speed=5.0, accel=0.0, length=4.5, width=1.8,
                 history=history)


def obs_at(step: int) -> Observation:
    return Observation(step=step, time=0.05 * step, ego=np.zeros(6),
                       agents=(agent("a", 10.0 + step), agent("b", 50.0 + step)))


def test_no_perturbation_is_the_identity() -> None:
    p = ObservationPerturber(Perturbation(), seed=0)
    o = obs_at(3)
    assert p(o).agents == o.agents
    assert not Perturbation().active


def test_latency_shows_the_agents_of_k_steps_ago() -> None:
    p = ObservationPerturber(Perturbation(latency_steps=2), seed=0)
    seen = [p(obs_at(k)) for k in range(5)]
    xs = [s.agents[0].pose[0] for s in seen]
    assert xs == [10.0, 10.0, 10.0, 11.0, 12.0]
    assert seen[4].time == pytest.approx(0.2)  # the ego's own clock and state are current


def test_the_far_vehicles_are_as_late_and_noisy_as_the_others() -> None:
    p = ObservationPerturber(Perturbation(latency_steps=2, position_sd_m=0.5), seed=0)
    seen = [p(replace(obs_at(k), far_vehicles=(agent("far", 90.0 + k),))) for k in range(5)]
    xs = [s.far_vehicles[0].pose[0] for s in seen]
    assert xs[4] == pytest.approx(92.0, abs=2.0) and xs[4] != 92.0  # 2 steps late, noisy
    assert [s.far_vehicles[0].id for s in seen] == ["far"] * 5


def test_dropped_messages_keep_the_last_received_state() -> None:
    p = ObservationPerturber(Perturbation(drop_probability=1.0), seed=0)
    assert p(obs_at(0)).agents == ()  # nothing received yet: the agents are not seen
    p = ObservationPerturber(Perturbation(drop_probability=0.5), seed=3)
    seen = [p(obs_at(k)) for k in range(40)]
    lag = [10.0 + k - a.pose[0] for k, s in enumerate(seen) for a in s.agents if a.id == "a"]
    assert min(lag) == 0.0 and max(lag) >= 1.0  # fresh messages, and older states held
    assert all(d >= 0 and d == int(d) for d in lag)  # never a state that was not sent


def test_noise_is_seeded_and_has_the_asked_spread() -> None:
    pert = Perturbation(position_sd_m=0.5, speed_sd_mps=0.3)
    a = [ObservationPerturber(pert, seed=7)(obs_at(0)) for _ in range(2)]
    assert np.array_equal(a[0].agents[0].pose, a[1].agents[0].pose)
    p = ObservationPerturber(pert, seed=1)
    dx = np.array([p(obs_at(0)).agents[0].pose[0] - 10.0 for _ in range(2000)])
    assert dx.std() == pytest.approx(0.5, rel=0.1)
    one = p(obs_at(0)).agents[0]
    assert one.history[-1, 0] == one.pose[0]  # the last history row is the same state
    assert one.history[-1, 3] == pytest.approx(one.velocity[0])


@pytest.mark.parametrize("bad", [dict(latency_steps=-1), dict(drop_probability=1.5),
                                 dict(position_sd_m=float("nan")), dict(latency_steps=0.5)])
def test_bad_perturbations_are_named(bad: dict) -> None:
    with pytest.raises(ValueError, match=next(iter(bad))):
        Perturbation(**bad)


class Recording:
    """A moved-mode Driver that drives straight and records how many agents it was shown."""

    name = "recording"
    ego_mode = EgoMode.MOVED

    def __init__(self) -> None:
        self.agents_seen: list[int] = []

    def reset(self, context: DriverContext) -> None:
        pass

    def step(self, observation: Observation) -> Command:
        self.agents_seen.append(len(observation.agents))
        return Command(control=np.array([0.5, 0.0]))


def test_the_driver_sees_the_filtered_observation_and_the_log_the_true_one(
        tmp_path: Path) -> None:
    driver = Recording()
    run_episode(load_scenario("ml_acc"), driver, out_dir=tmp_path, max_time=2.0,
                observation_filter=lambda o: replace(o, agents=()))
    steps = pd.read_parquet(tmp_path / "steps.parquet")
    assert set(driver.agents_seen) == {0}
    assert steps["n_vehicles"].max() > 0
