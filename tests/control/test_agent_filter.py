"""The agents' Kalman filter (``control.agent_filter``) on tracks whose truth is known: it
averages the noise out, predicts the latency away, holds lost messages and follows jumps."""

from __future__ import annotations

import math

import numpy as np
import pytest

from udmc_sumo.control.agent_filter import AgentFilterConfig, AgentTracker
from udmc_sumo.control.ocp import OcpConfig
from udmc_sumo.control.udmc import UdmcConfig, UDMCDriver
from udmc_sumo.driver import DriverContext
from udmc_sumo.experiments.episode import load_network, plan_route
from udmc_sumo.observation import HISTORY_LEN, Agent, AgentKind, Observation
from udmc_sumo.scenario import load_scenario
from udmc_sumo.sim.perturb import ObservationPerturber, Perturbation
from udmc_sumo.vehicle import VehicleParams

DT = 0.05


def _agent(row: list[float], history: np.ndarray, accel: float = 0.0,
           agent_id: str = "a") -> Agent:
    x, y, yaw, vx, vy = row
    return Agent(id=agent_id, kind=AgentKind.VEHICLE, pose=np.array([x, y, yaw]),
                 velocity=np.array([vx, vy]), speed=math.hypot(vx, vy), accel=accel,
                 length=4.5, width=1.8, history=history)


def _circle(k: int, radius: float = 30.0, speed: float = 8.0) -> list[float]:
    """State at step ``k`` of a car going round a circle at constant speed."""
    th = speed / radius * k * DT
    return [radius * math.sin(th), radius * (1.0 - math.cos(th)), th,
            speed * math.cos(th), speed * math.sin(th)]


def _run(truth, steps: int, perturbation: Perturbation, config: AgentFilterConfig,
         accel=lambda k: 0.0) -> tuple[np.ndarray, np.ndarray, AgentTracker]:
    """Position errors (steps 40 on) of the filtered and of the raw perturbed agent."""
    perturber = ObservationPerturber(perturbation, seed=3)
    tracker = AgentTracker(config, DT)
    rows: list[list[float]] = []
    filtered, raw = [], []
    for k in range(steps):
        rows.append(truth(k))
        recent = rows[-HISTORY_LEN:]
        history = np.array([recent[0]] * (HISTORY_LEN - len(recent)) + recent)
        obs = Observation(step=k, time=k * DT, ego=np.zeros(6),
                          agents=(_agent(rows[-1], history, accel(k)),))
        seen = perturber(obs).agents
        est = tracker.update(seen, k * DT)
        if k >= 40:
            now = np.array(rows[-1][:2])
            filtered.append(np.hypot(*(est[0].pose[:2] - now)))
            raw.append(np.hypot(*(seen[0].pose[:2] - now)))
    return np.array(filtered), np.array(raw), tracker


def test_noise_is_averaged_out_on_a_constant_turn() -> None:
    filtered, raw, _ = _run(_circle, 300, Perturbation(position_sd_m=0.5, speed_sd_mps=0.5),
                            AgentFilterConfig())
    assert np.sqrt(np.mean(raw**2)) > 0.6
    assert np.sqrt(np.mean(filtered**2)) < 0.25


def test_a_known_latency_is_predicted_away() -> None:
    late = Perturbation(latency_steps=4)
    filtered, raw, _ = _run(_circle, 200, late, AgentFilterConfig(position_sd=0.0, speed_sd=0.0,
                                                                  latency_steps=4))
    assert raw.mean() == pytest.approx(8.0 * 4 * DT, rel=0.05)
    assert filtered.max() < 0.05


def test_reported_braking_is_followed_to_a_standstill() -> None:
    """A leader braking at 4 m/s^2 from 10 m/s, seen 2 steps late: the estimate stays within
    a few decimetres and stops where the car stops."""
    def braking(k: int) -> list[float]:
        t = k * DT
        t_b = min(max(t - 2.0, 0.0), 2.5)  # brakes from t = 2 s to its stop at 4.5 s
        v = 10.0 - 4.0 * t_b
        x = 10.0 * min(t, 2.0) + 10.0 * t_b - 2.0 * t_b**2
        return [x, 0.0, 0.0, v, 0.0]

    def accel(k: int) -> float:
        return -4.0 if 2.0 <= k * DT < 4.5 else 0.0

    filtered, _, _ = _run(braking, 160, Perturbation(position_sd_m=0.5, speed_sd_mps=0.5,
                                                     latency_steps=2),
                          AgentFilterConfig(latency_steps=2), accel)
    assert np.percentile(filtered, 95) < 0.45
    assert filtered[-20:].max() < 0.3


def test_zero_noise_passes_messages_through() -> None:
    tracker = AgentTracker(AgentFilterConfig(position_sd=0.0, speed_sd=0.0), DT)
    history = np.tile(_circle(0), (HISTORY_LEN, 1))
    for k in range(30):
        est = tracker.update((_agent(_circle(k), history),), k * DT)[0]
        np.testing.assert_allclose(est.pose[:2], _circle(k)[:2], atol=1e-6)
        # The velocity keeps VELOCITY_SD_FLOOR of measurement noise: close, not exact.
        np.testing.assert_allclose(est.velocity, _circle(k)[3:], atol=0.06)
    np.testing.assert_allclose(est.history[:, 0], [_circle(k)[0] for k in range(15, 30)],
                               atol=1e-6)


def test_a_held_message_is_predicted_not_repeated() -> None:
    """A lost message, held by the receiver, is no measurement: the agent moves on."""
    tracker = AgentTracker(AgentFilterConfig(position_sd=0.1, speed_sd=0.1), DT)
    history = np.zeros((HISTORY_LEN, 5))
    row = [0.0, 0.0, 0.0, 10.0, 0.0]
    for k in range(20):
        row = [10.0 * k * DT, 0.0, 0.0, 10.0, 0.0]
        tracker.update((_agent(row, history),), k * DT)
    for k in range(20, 25):  # the same message five more times
        est = tracker.update((_agent(row, history),), k * DT)[0]
    assert est.pose[0] == pytest.approx(10.0 * 24 * DT, abs=0.05)


def test_a_jump_restarts_the_track_and_a_lost_agent_is_forgotten() -> None:
    config = AgentFilterConfig(max_missed_steps=3)
    tracker = AgentTracker(config, DT)
    history = np.zeros((HISTORY_LEN, 5))
    for k in range(20):
        tracker.update((_agent([10.0 * k * DT, 0.0, 0.0, 10.0, 0.0], history),), k * DT)
    # SUMO's instantaneous lane change: 3.5 m across in one step.
    jumped = [10.0 * 20 * DT, 3.5, 0.0, 10.0, 0.0]
    est = tracker.update((_agent(jumped, history),), 20 * DT)[0]
    np.testing.assert_allclose(est.pose[:2], jumped[:2])
    assert (est.history[:, 1] == 3.5).all()
    assert tracker.margin("a") > 0.0
    for k in range(21, 25):
        tracker.update((), k * DT)
    assert tracker.margin("a") == 0.0


def test_margin_grows_with_the_latency_and_the_noise() -> None:
    def settled(config: AgentFilterConfig) -> float:
        _, _, tracker = _run(_circle, 60, Perturbation(position_sd_m=config.position_sd),
                             config)
        return tracker.margin("a")

    quiet = settled(AgentFilterConfig(position_sd=0.1))
    noisy = settled(AgentFilterConfig(position_sd=0.5))
    late = settled(AgentFilterConfig(position_sd=0.5, latency_steps=4))
    assert 0.0 < quiet < noisy < late


@pytest.mark.parametrize("bad", [{"position_sd": -0.1}, {"vehicle_accel_sd": (1.0,)},
                                 {"vehicle_accel_sd": (1.0, 0.0)}, {"latency_steps": 1.5},
                                 {"gate_sigma": 0.0}])
def test_bad_filter_config_is_refused(bad: dict) -> None:
    with pytest.raises(ValueError, match=next(iter(bad))):
        AgentFilterConfig(**bad)


@pytest.mark.parametrize("bad", [{"track_agents": 1}, {"agent_position_sd": -1.0},
                                 {"agent_latency_steps": -1}])
def test_bad_tracking_options_are_refused(bad: dict) -> None:
    with pytest.raises(ValueError, match=next(iter(bad))):
        UdmcConfig(**bad)


def test_the_udmc_driver_predicts_tracked_agents_from_now() -> None:
    """With ``track_agents`` and a latency of 2 steps, an agent ahead seen late is predicted
    from where it is now (3 steps on at the first predicted step), and its field is wider."""
    sc = load_scenario("sig_inter")
    net = load_network(sc)
    sc = sc.in_map_frame(net.net_offset)
    context = DriverContext(network=net, route=plan_route(sc, net), dt=DT,
                            vehicle=VehicleParams(), target_speed=sc.target_speed, seed=sc.seed)
    small = OcpConfig(horizon=4, max_vehicles=2, max_pedestrians=2)
    first: dict[bool, np.ndarray] = {}
    inflate: dict[bool, float] = {}
    for track in (False, True):
        d = UDMCDriver(UdmcConfig(ocp=small, predictor="cv", track_agents=track,
                                  agent_latency_steps=2))
        d.reset(context)
        xy, yaw = d.path.position(40.0), float(d.path.heading_at(40.0))
        ego = np.array([*d.path.position(20.0), float(d.path.heading_at(20.0)), 8.0, 0.0, 0.0])
        row = [xy[0], xy[1], yaw, 8.0 * math.cos(yaw), 8.0 * math.sin(yaw)]
        command = d.step(Observation(step=0, time=0.0, ego=ego, agents=(
            _agent(row, np.tile(row, (HISTORY_LEN, 1))),)))
        first[track] = command.predictions["a"][0, :2]
        block, shape = d.ocp.layout.blocks["veh_shape"]
        inflate[track] = float(d.last_params[block].reshape(shape)[0, 3])
    assert np.hypot(*(first[True] - first[False])) == pytest.approx(8.0 * 2 * DT, abs=0.02)
    assert inflate[False] == 0.0 < inflate[True]
