"""Lights on the ego's own route while SUMO's route is cut inside a junction (``sim.route_lights``
and ``Observer._lights``), on the built-in ``sig_inter`` network: the ego comes north on -4#1
and turns left at junction 100 onto 3#1 (its link 8, stop line at (1.75, -12))."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest
from udmc_testing import EGO

from udmc_sumo.maps.routing import plan_route
from udmc_sumo.observation import LightState
from udmc_sumo.sim.observe import Observer
from udmc_sumo.sim.route_lights import RouteLights

ROUTE = ("-4#0", "-4#1", "3#1", "3#0")


@pytest.fixture(scope="module")
def net(nets):
    route = plan_route(nets["sig_inter"], EGO["sig_inter"][0], EGO["sig_inter"][2],
                       EGO["sig_inter"][1])
    assert route.edges == ROUTE
    return nets["sig_inter"]


def test_the_route_s_own_link_is_the_light_ahead_until_its_line_is_passed(net) -> None:
    lights = RouteLights(net, ROUTE)
    lights.update("-4#0")
    ahead = lights.ahead(np.array([1.75, -40.0]), reach=150.0)
    assert [(sl.tls_id, sl.link_index) for sl, _ in ahead] == [("100", 8)]
    assert ahead[0][1] == pytest.approx(28.0, abs=0.01)
    assert lights.ahead(np.array([1.75, -40.0]), reach=20.0) == []
    assert lights.ahead(np.array([1.6, -11.0]), reach=150.0) == []  # front past the line
    lights.update("3#1")  # after the junction: no light left on the route
    assert lights.ahead(np.array([1.75, -40.0]), reach=150.0) == []


class FakeApi:
    """The parts of SUMO's API ``Observer._lights`` reads."""

    def __init__(self) -> None:
        self.lane, self.route, self.next_tls = "-4#1_1", list(ROUTE), []
        self.vehicle = SimpleNamespace(getNextTLS=lambda _v: self.next_tls,
                                       getLaneID=lambda _v: self.lane,
                                       getRoute=lambda _v: self.route)
        self.state = "GGGGGGGGrGGG"
        self.trafficlight = SimpleNamespace(getRedYellowGreenState=lambda _t: self.state)


def _observer(net) -> tuple[Observer, FakeApi]:
    api = FakeApi()
    session = SimpleNamespace(api=api, step_count=0)
    route = SimpleNamespace(edges=ROUTE)
    ego = SimpleNamespace(params=SimpleNamespace(length=4.0))
    return Observer(session, net, route, ego), api  # type: ignore[arg-type]


def test_in_a_junction_with_the_route_cut_the_route_s_red_light_is_reported(net) -> None:
    """Town03 seed-3000 routes 24 and 9: moved through a junction onto another link's lanes,
    SUMO cut the ego's route and reported no light until 1.9 m before a red one."""
    observer, api = _observer(net)
    ego = np.array([1.75, -30.0, np.pi / 2])  # front at y = -28, 16 m before the line
    api.next_tls = [("100", 8, 16.0, "r")]
    assert [(tl.tls_id, tl.distance) for tl in observer._lights(ego)] == [("100", 16.0)]
    # In a junction lane of another link, SUMO's route cut to it: SUMO reports nothing.
    api.lane, api.route, api.next_tls = ":99_0_0", ["-4#1", "1#1"], []
    got = observer._lights(ego)
    assert [(tl.tls_id, tl.link_index, tl.state) for tl in got] == [("100", 8, LightState.RED)]
    assert got[0].distance == pytest.approx(16.0, abs=0.01)
    np.testing.assert_allclose(got[0].stop_line[:2], [1.75, -12.0])
    # SUMO's route intact (it is SUMO's own junction lane): SUMO's list is the truth.
    api.route = list(ROUTE)
    assert observer._lights(ego) == ()
    # Off the junction SUMO's list is the truth too, cut route or not.
    api.lane, api.route = "-4#1_1", ["-4#1", "1#1"]
    assert observer._lights(ego) == ()
