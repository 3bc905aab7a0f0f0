"""The lights ahead survive SUMO's route cut inside a junction (``sim.observe``)."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np

from udmc_sumo.observation import LightState
from udmc_sumo.sim.observe import Observer


class FakeVehicles:
    """SUMO's vehicle domain as ``Observer._lights`` reads it."""

    def __init__(self) -> None:
        self.lane = "37_4"
        self.next_tls: list[tuple[str, int, float, str]] = []

    def getNextTLS(self, _vid: str) -> list[tuple[str, int, float, str]]:  # SUMO's names
        return self.next_tls

    def getLaneID(self, _vid: str) -> str:
        return self.lane


class FakeLights:
    def __init__(self) -> None:
        self.states = {"524": "rrrGrr", "831": "GGGGr", "422": "rrrr"}

    def getRedYellowGreenState(self, tls_id: str) -> str:
        return self.states[tls_id]


def _observer() -> tuple[Observer, FakeVehicles, FakeLights]:
    vehicles, lights = FakeVehicles(), FakeLights()
    api = SimpleNamespace(vehicle=vehicles, trafficlight=lights)
    session = SimpleNamespace(api=api, step_count=0)
    network = SimpleNamespace(stop_lines=[])
    observer = Observer(session, network, SimpleNamespace(), None)  # type: ignore[arg-type]
    return observer, vehicles, lights


def test_inside_a_junction_the_lights_last_seen_go_on_until_passed() -> None:
    """Town03 seed-3000 route 24: moved through junction 524 onto other links' junction lanes,
    the ego had its SUMO route cut to them; the red light 4 m after the junction, seen 36 m
    ahead before it, was seen again 1.9 m before its line, at 7.5 m/s, and run."""
    observer, vehicles, lights = _observer()
    vehicles.next_tls = [("524", 3, 1.0, "G"), ("831", 4, 35.6, "r")]
    first = observer._lights(np.array([30.0, 4.3]))
    assert [(tl.tls_id, tl.distance) for tl in first] == [("524", 1.0), ("831", 35.6)]
    vehicles.lane, vehicles.next_tls = "", [("524", 5, -13.4, "r")]  # the seam: no lane
    observer._lights(np.array([29.0, 4.3]))
    vehicles.lane, vehicles.next_tls = ":524_2_0", []  # another link's lane: route cut
    carried = observer._lights(np.array([19.0, 4.3]))
    assert [(tl.tls_id, round(tl.distance, 1)) for tl in carried] == [("831", 24.6)]
    assert carried[0].state is LightState.RED
    lights.states["831"] = "GGGGG"  # the carried light's state is this step's
    assert observer._lights(np.array([18.0, 4.3]))[0].state is LightState.GREEN
    assert observer._lights(np.array([-10.0, 4.3])) == ()  # driven past it: gone
    # Back on a road, SUMO's list is the truth again.
    vehicles.lane, vehicles.next_tls = "-40_3", [("422", 3, 66.0, "r")]
    assert [tl.tls_id for tl in observer._lights(np.array([-11.0, 4.3]))] == ["422"]
