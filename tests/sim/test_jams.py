"""SUMO's jam handling removes background vehicles that stand for good, and never the ego."""

from __future__ import annotations

import tomllib
from pathlib import Path

import numpy as np
import pytest

from udmc_sumo.driver import EgoMode
from udmc_sumo.experiments.episode import load_network, plan_route
from udmc_sumo.resources import builtin_dir
from udmc_sumo.scenario import load_scenario
from udmc_sumo.sim.ego import EGO_ID, EGO_TYPE, Ego
from udmc_sumo.sim.session import SessionConfig, SumoSession
from udmc_sumo.vehicle import VehicleParams

NET = Path("n.net.xml")
JAM_S = 5.0  # [s] jam removal time of these tests; each holds the lights red for much longer


def test_jam_handling_removes_instead_of_teleporting_and_declares_the_ego_exempt() -> None:
    cfg = SessionConfig(net_file=NET)
    args = cfg.sumo_args(Path("types.add.xml"))
    assert args[args.index("--time-to-teleport") + 1] == f"{cfg.jam_removal_time:g}"
    assert args[args.index("--time-to-teleport.remove") + 1] == "true"
    assert args[args.index("--additional-files") + 1] == "types.add.xml"
    assert cfg.jam_exempt_types == (EGO_TYPE,)
    assert f'<vType id="{EGO_TYPE}" timeToTeleport="-1"/>' in (cfg.exempt_types_xml() or "")


def test_jam_handling_off_is_sumos_no_teleport() -> None:
    cfg = SessionConfig(net_file=NET, jam_removal_time=0.0)
    args = cfg.sumo_args()
    assert args[args.index("--time-to-teleport") + 1] == "-1"
    assert "--time-to-teleport.remove" not in args and cfg.exempt_types_xml() is None


@pytest.mark.parametrize(("field", "value"), [
    ("jam_removal_time", -1.0), ("jam_removal_time", float("nan")), ("jam_removal_time", "120"),
    ("jam_exempt_types", ["ego_type"]), ("jam_exempt_types", ("ego_type", 3)),
])
def test_bad_jam_fields_are_named(field: str, value: object) -> None:
    with pytest.raises(ValueError, match=f"SessionConfig.{field} "):
        SessionConfig(net_file=NET, **{field: value})  # type: ignore[arg-type]


def test_no_builtin_scenario_lasts_as_long_as_the_jam_removal_time() -> None:
    # A scenario's scripted cars may wait at a red held for the whole episode (sig_inter's
    # crossing streams do): none can stand still for as long as the default removal time.
    # Read the files themselves: the Town03 ones load only where CARLA's map is.
    longest = max(tomllib.loads(p.read_text(encoding="utf-8"))["duration_s"]
                  for p in builtin_dir("scenarios").glob("*.toml"))
    assert SessionConfig(net_file=NET).jam_removal_time > longest


def _hold_at_red(mode: EgoMode, exempt: tuple[str, ...], hold_s: float = 4 * JAM_S
                 ) -> tuple[bool, bool]:
    """(ego still there, background car still there) after both stood at an all-red crossing
    for ``hold_s``; the ego is driven by SUMO, or moved by the harness and held still."""
    scenario = load_scenario("sig_inter")
    network = load_network(scenario)
    scenario = scenario.in_map_frame(network.net_offset)
    route = plan_route(scenario, network)
    crossing = network.route((-50.0, -5.25), (60.0, -5.25))
    config = SessionConfig(net_file=network.path, jam_removal_time=JAM_S, jam_exempt_types=exempt)
    with SumoSession(config) as session:
        api = session.api
        ego = Ego(session, VehicleParams(), mode)
        ego.insert(route, 0.0, 7.0)
        api.route.add("crossing", list(crossing.edges))
        api.vehicle.add("background", "crossing", departLane=str(crossing.start_lane.index),
                        departPos=f"{crossing.start_s + 30.0:.1f}")
        session.step()
        ego.on_inserted()
        for tls in api.trafficlight.getIDList():
            n = len(api.trafficlight.getRedYellowGreenState(tls))
            api.trafficlight.setRedYellowGreenState(tls, "r" * n)
        waited = 0.0
        for _ in range(int(60.0 / session.config.step_length)):
            ego.apply(np.array([-3.0, 0.0]))  # moved: stand still where inserted
            session.step()
            if not ego.present():
                break
            ego.sync_from_sumo()
            waited = api.vehicle.getWaitingTime(EGO_ID)
            if waited >= hold_s:
                break
        assert not ego.present() or waited >= hold_s  # the ego did stand that long
        return ego.present(), "background" in api.vehicle.getIDList()


@pytest.mark.parametrize("mode", [EgoMode.SUMO, EgoMode.MOVED])
def test_an_ego_standing_at_a_long_red_is_never_removed(mode: EgoMode) -> None:
    ego_there, background_there = _hold_at_red(mode, SessionConfig(net_file=NET).jam_exempt_types)
    assert ego_there
    assert not background_there  # jam handling was on, and took the waiting background car


@pytest.mark.parametrize("mode", [EgoMode.SUMO, EgoMode.MOVED])
def test_without_the_exemption_sumo_would_remove_the_ego(mode: EgoMode) -> None:
    # Why the ego's type is declared exempt: SUMO counts the moved ego's waiting time too.
    ego_there, _ = _hold_at_red(mode, ())
    assert not ego_there
