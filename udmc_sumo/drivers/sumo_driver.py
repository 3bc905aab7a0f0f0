"""The ``sumo`` Driver: SUMO's own car-following (Krauss) and lane-change (LC2013) models drive
the ego along the scenario's route at the scenario's target speed. It is the reference autopilot
every other Driver is compared against."""

from __future__ import annotations

from udmc_sumo.driver import Command, DriverContext, EgoMode
from udmc_sumo.observation import Observation


class SumoDriver:
    name = "sumo"
    ego_mode = EgoMode.SUMO

    def reset(self, context: DriverContext) -> None:
        self.context = context

    def step(self, observation: Observation) -> Command:
        return Command()
