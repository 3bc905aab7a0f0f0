"""Surrounding agents into the OCP's fixed slots: the nearest ones, their predicted poses, the
shapes of their fields, and the leader for F_TTC."""

from __future__ import annotations

import math
from collections.abc import Callable, Iterable
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from udmc_sumo.control.potentials.config import PotentialConfig
from udmc_sumo.control.rules.bumper_ttc import leader_rear
from udmc_sumo.maps.reference_path import ReferencePath
from udmc_sumo.observation import Agent

if TYPE_CHECKING:
    from udmc_sumo.prediction import Prediction, Predictor

REF_VEHICLE_LENGTH, REF_VEHICLE_WIDTH = 4.69, 1.85
"""The car Table II's ellipse axes r_a, r_b were tuned for [m]; other sizes scale them."""
LEADER_LANE_MARGIN = 0.3
"""A leader's centre lies within the lane's half width plus this of the path [m]."""
LEADER_SAME_WAY_COS = math.cos(math.radians(60))
"""A leader heads within 60 deg of the path (cosine); crossing or oncoming vehicles are left to
the vehicle fields, not to F_TTC."""


@dataclass(frozen=True)
class PredictedAgents:
    """The agents that get a slot, nearest first, with their predictions."""

    vehicles: tuple[Agent, ...]
    vehicle_prediction: Prediction | None
    persons: tuple[Agent, ...]
    person_prediction: Prediction | None

    def means(self) -> dict[str, np.ndarray]:
        """Agent id -> predicted ``[x, y, yaw]`` rows (``Command.predictions``)."""
        out: dict[str, np.ndarray] = {}
        for agents, pred in ((self.vehicles, self.vehicle_prediction),
                             (self.persons, self.person_prediction)):
            for i, a in enumerate(agents):
                out[a.id] = pred.mean[i]  # type: ignore[union-attr]
        return out


def nearest(agents: Iterable[Agent], ego: np.ndarray, radius: float, slots: int
            ) -> tuple[Agent, ...]:
    """Up to ``slots`` agents within ``radius`` [m] of the ego, nearest first."""
    agents = tuple(agents)
    if not agents:
        return ()
    xy = np.array([a.pose[:2] for a in agents]) - np.asarray(ego[:2])
    dist = np.hypot(xy[:, 0], xy[:, 1])
    order = np.argsort(dist, kind="stable")  # ties keep the observation's order
    return tuple(agents[i] for i in order[:slots] if dist[i] <= radius)


def predict_agents(vehicles: tuple[Agent, ...], persons: tuple[Agent, ...],
                   predictors: dict[str, Predictor], dt: float, horizon: int,
                   with_std: bool) -> PredictedAgents:
    """Predict ``horizon`` steps of ``dt`` [s] for the chosen vehicles and persons."""
    def run(agents: tuple[Agent, ...], kind: str) -> Prediction | None:
        if not agents:
            return None
        return predictors[kind].predict(np.stack([a.history for a in agents]), dt=dt,
                                        horizon=horizon, with_std=with_std)

    return PredictedAgents(vehicles, run(vehicles, "vehicle"), persons, run(persons, "pedestrian"))


def leader_index(path: ReferencePath, vehicles: tuple[Agent, ...], s0: float,
                 leader_range: float) -> int | None:
    """Index of the nearest vehicle ahead on the path within ``leader_range`` [m], in the ego's
    lane and moving the same way."""
    if not vehicles:
        return None
    s_all, d_all = path.local_coordinates_many(np.array([a.pose[:2] for a in vehicles]),
                                               s_hint=s0, window=leader_range)
    best: tuple[float, int] | None = None
    for i in np.flatnonzero((s_all - s0 > 0.0) & (s_all - s0 <= leader_range)):
        s, d, a = float(s_all[i]), float(d_all[i]), vehicles[i]
        if abs(d) > 0.5 * path.lane_at(s).width + LEADER_LANE_MARGIN:
            continue
        if math.cos(a.pose[2] - float(path.heading_at(s))) < LEADER_SAME_WAY_COS:
            continue
        if best is None or s < best[0]:
            best = (s, int(i))
    return None if best is None else best[1]


def fill_agent_slots(values: dict[str, np.ndarray], agents: PredictedAgents,
                     leader: Callable[[tuple[Agent, ...]], int | None],
                     potentials: PotentialConfig, uncertainty_aware: bool,
                     bumper_ttc: bool) -> None:
    """Write the vehicle, leader and pedestrian blocks of the OCP's parameter ``values``.

    ``leader`` picks the leader among the vehicles; with ``bumper_ttc`` its rear bumper, else
    its centre, is the TTC field's point.
    """
    pred = agents.vehicle_prediction
    if pred is not None:
        m = len(agents.vehicles)
        values["veh"][:m] = pred.mean.reshape(m, -1)
        shape = values["veh_shape"][:m]
        shape[:, 0] = 1.0
        shape[:, 1] = potentials.r_a * np.array([a.length for a in agents.vehicles]) \
            / REF_VEHICLE_LENGTH
        shape[:, 2] = potentials.r_b * np.array([a.width for a in agents.vehicles]) \
            / REF_VEHICLE_WIDTH
        shape[:, 3] = pred.std[:, :, :2].max(axis=(1, 2)) if uncertainty_aware else 0.0
        lead = leader(agents.vehicles)
        if lead is not None:
            m, car = pred.mean[lead], agents.vehicles[lead]
            values["lead"] = leader_rear(m, car.length) if bumper_ttc else m[:, :2]
            values["lead_info"] = np.array([1.0, *car.velocity])
    pred = agents.person_prediction
    if pred is not None:
        m = len(agents.persons)
        values["ped"][:m] = pred.mean[:, :, :2].reshape(m, -1)
        values["ped_shape"][:m, 0] = 1.0
        values["ped_shape"][:m, 1] = pred.std[:, :, :2].max(axis=(1, 2)) if uncertainty_aware \
            else 0.0
