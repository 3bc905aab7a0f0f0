"""Write the project's own leaderboard-format route files.

``python scripts/make_route_files.py`` (from the repository root, with CARLA's Town03.xodr in
``$UDMC_SUMO_DATA/carla`` or ``../shared/data/carla``) rewrites

* ``scenarios/routes/town03_paper.xml``: the paper's four Town03 runs (ML-ACC, roundabout,
  Sig-Inter, Mix-T-U) as leaderboard 1.0 routes, one start and one goal waypoint each.

Start and goal are the authors' points from ``scenarios/town03_*.toml``, as they give them (CARLA
frame, not moved onto a lane); the start's yaw is theirs, the goal's, which they do not give, is
the heading of the lane the route to it ends on (so snapping picks that lane's direction).
"""

from __future__ import annotations

import argparse
import logging
import tomllib
from pathlib import Path

from udmc_sumo.maps.carla_frame import carla_to_map, map_to_carla
from udmc_sumo.maps.network import RoadNetwork
from udmc_sumo.maps.opendrive.convert import convert
from udmc_sumo.maps.route_file import RouteSpec, RouteWaypoint, write_route_file
from udmc_sumo.resources import data_dirs

ROOT = Path(__file__).resolve().parents[1]
SCENARIOS = ("town03_ml_acc", "town03_roundabout", "town03_sig_inter", "town03_mix_t_u")

log = logging.getLogger("make_route_files")


def town03_paper_routes(network: RoadNetwork) -> list[RouteSpec]:
    """The four scenarios' start and goal as route-file entries."""
    routes = []
    for name in SCENARIOS:
        data = tomllib.loads((ROOT / "scenarios" / f"{name}.toml").read_text())
        if data.get("frame") != "carla":
            raise ValueError(f"{name}.toml: expected frame = 'carla'")
        ego = data["ego"]
        (sx, sy), yaw = ego["start"], float(ego["start_heading_deg"])
        gx, gy = ego["goal"]
        start = carla_to_map(sx, sy, yaw, network.net_offset)
        goal = carla_to_map(gx, gy, 0.0, network.net_offset)
        route = network.route(start[:2], goal[:2], start_heading=start[2])
        goal_yaw = map_to_carla(gx, gy, float(route.goal_lane.heading_at(route.goal_s)),
                                network.net_offset)[2]
        routes.append(RouteSpec(name, "Town03", (
            RouteWaypoint(float(sx), float(sy), yaw=yaw),
            RouteWaypoint(float(gx), float(gy), yaw=round(goal_yaw, 3)))))
        log.info("%s: %.1f m, %d edges", name, route.length_m, len(route.edges))
    return routes


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out-dir", type=Path, default=ROOT / "scenarios" / "routes")
    args = parser.parse_args()
    logging.basicConfig(level=logging.INFO, format="%(message)s")
    xodr = next((d / "carla" / "Town03.xodr" for d in data_dirs()
                 if (d / "carla" / "Town03.xodr").is_file()), None)
    if xodr is None:
        raise SystemExit("Town03.xodr not found in $UDMC_SUMO_DATA/carla or ../shared/data/carla")
    network = RoadNetwork.load(convert(xodr))
    args.out_dir.mkdir(parents=True, exist_ok=True)
    out = args.out_dir / "town03_paper.xml"
    write_route_file(out, town03_paper_routes(network),
                     comment="The paper's four Town03 runs (start and goal of "
                             "scenarios/town03_*.toml, CARLA frame); written by "
                             "scripts/make_route_files.py")
    log.info("wrote %s", out)


if __name__ == "__main__":
    main()
