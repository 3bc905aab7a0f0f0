"""The project's own leaderboard route file of the paper's Town03 runs (scenarios/routes)."""

from __future__ import annotations

from pathlib import Path

import pytest

from udmc_sumo.maps.network import RoadNetwork
from udmc_sumo.maps.opendrive.convert import convert
from udmc_sumo.maps.route_file import plan_route, read_route_file
from udmc_sumo.resources import data_dirs

ROUTES = Path(__file__).resolve().parents[2] / "scenarios" / "routes" / "town03_paper.xml"
TOWN03 = next((d / "carla" / "Town03.xodr" for d in data_dirs()
               if (d / "carla" / "Town03.xodr").is_file()), None)
pytestmark = pytest.mark.skipif(TOWN03 is None, reason="CARLA Town03.xodr not found in "
                                "../shared/data/carla or $UDMC_SUMO_DATA/carla")


@pytest.fixture(scope="module")
def town03() -> RoadNetwork:
    assert TOWN03 is not None
    return RoadNetwork.load(convert(TOWN03))


def test_paper_routes_snap_within_2_m_and_plan_the_scenarios_routes(town03: RoadNetwork
                                                                    ) -> None:
    specs = read_route_file(ROUTES)
    assert [s.id for s in specs] == ["town03_ml_acc", "town03_roundabout", "town03_sig_inter",
                                     "town03_mix_t_u"]
    for spec in specs:
        assert spec.town == "Town03" and len(spec.waypoints) == 2
        planned = plan_route(town03, spec)
        assert max(planned.snap_distances) < 2.0, (spec.id, planned.snap_distances)
        # The route the scenario file's ego drives, from the same start to the same goal.
        (sx, sy, sh), (gx, gy, _) = (w.map_pose(town03.net_offset) for w in spec.waypoints)
        direct = town03.route((sx, sy), (gx, gy), start_heading=sh)
        assert planned.route.edges == direct.edges, spec.id
        assert planned.length_m == pytest.approx(direct.length_m, abs=2.0), spec.id

