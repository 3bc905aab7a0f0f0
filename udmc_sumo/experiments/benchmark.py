"""A route benchmark: routes on one town x driver variants, run as trials, scored and tabled.

The routes come from a leaderboard route file (snapped here, so that a waypoint with no lane
near is refused before anything runs) or are drawn at random (``maps.random_routes``). Route
``k`` gets traffic seed ``seed + k`` for every driver, so all drivers meet the same traffic.
The trials run on the sweep's engine (``sweep.run_sweep``: one process per trial, resumable);
``write_results`` turns the store into:

``routes.csv``
    one row per route and driver: id, town, length, snapping distances, RC, IP, DS, each
    infraction with its time and place, end reason, wall time, error;
``summary.json``
    per driver ``driving_score``, ``route_completion``, ``infraction_score``, ``n_routes``,
    ``n_errors`` (routes that ended in an exception or whose worker failed: DS 0), and the
    goal and collision counts; with one driver its keys are also at the top level;
``benchmark.md``
    the layout of the paper's Town05 table (Method, DS, RC, IS), one row per driver;
``routes.xml``
    the routes as a leaderboard route file (a random draw can be run again from it).
"""

from __future__ import annotations

import json
import logging
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import pandas as pd

from udmc_sumo.experiments.route_trials import RouteTraffic, RouteTrial
from udmc_sumo.experiments.run_folder import write_text_atomic
from udmc_sumo.experiments.sweep_spec import Variant
from udmc_sumo.experiments.table import to_markdown
from udmc_sumo.experiments.trial_store import TrialStore
from udmc_sumo.maps.network import RoadNetwork
from udmc_sumo.maps.route_file import (
    PlannedRoute,
    RouteSpec,
    plan_route,
    read_route_file,
    write_route_file,
)
from udmc_sumo.metrics.leaderboard import (
    COLLISION_KINDS,
    EndReason,
    Infraction,
    RouteScore,
    error_route,
    summarize,
)

log = logging.getLogger(__name__)

ROUTES_CSV = "routes.csv"
SUMMARY_JSON = "summary.json"
TABLE_MD = "benchmark.md"
ROUTES_XML = "routes.xml"


@dataclass(frozen=True)
class Benchmark:
    town: Path
    """The map file (absolute)."""
    specs: tuple[RouteSpec, ...]
    """The routes as given (a file's own waypoints, or a random draw's)."""
    routes: tuple[PlannedRoute, ...]
    """Each spec snapped and planned, in the same order."""
    variants: tuple[Variant, ...]
    seed: int = 0
    """Route k's traffic seed is ``seed + k``."""
    traffic: RouteTraffic = field(default_factory=RouteTraffic)
    source: str = ""
    """Where the routes came from (a file, or 'random N seed S')."""

    def __post_init__(self) -> None:
        if len(self.specs) != len(self.routes) or not self.routes:
            raise ValueError(f"Benchmark needs as many specs as planned routes (at least one), "
                             f"got {len(self.specs)} and {len(self.routes)}")

    def trials(self) -> list[RouteTrial]:
        """Every route x variant, route first: a benchmark stopped part-way has run every
        driver on the same routes."""
        return [RouteTrial(town=str(self.town), route=spec, driver=v.driver,
                           options=v.options, variant=v.label, seed=self.seed + k,
                           traffic=self.traffic)
                for k, spec in enumerate(self.specs) for v in self.variants]


def file_routes(network: RoadNetwork, path: Path, town_name: str
                ) -> tuple[list[RouteSpec], list[PlannedRoute]]:
    """The routes of a leaderboard file for this town (those naming another town are left out,
    with a warning), each snapped and planned; ValueError (one line) for a route that cannot
    be, or when no route is for this town."""
    specs = read_route_file(path)
    mine = [s for s in specs if not s.town or s.town == town_name]
    if len(mine) < len(specs):
        log.warning("%s: %d of %d route(s) are for other towns than %s; left out", path.name,
                    len(specs) - len(mine), len(specs), town_name)
    if not mine:
        raise ValueError(f"{path}: no route is for town {town_name} (its routes name "
                         f"{', '.join(sorted({s.town for s in specs}))})")
    return mine, [plan_route(network, s) for s in mine]


def collect(bench: Benchmark, trials: Sequence[RouteTrial], out: Path) -> pd.DataFrame:
    """One row per trial (route x driver) from the store; a trial without a record is left
    out (the benchmark was stopped before it ran)."""
    records = TrialStore(out).records()
    planned = {p.id: p for p in bench.routes}
    rows = []
    for trial in trials:
        rec = records.get(trial.key)
        if rec is None:
            continue
        route = planned[trial.route.id]
        score = _score(rec, route)
        episode = rec.get("episode") or {}
        rows.append({
            "route_id": route.id, "driver": trial.label, "town": bench.town.stem,
            "length_m": round(route.length_m, 1),
            "snap_distances_m": ";".join(f"{d:.2f}" for d in route.snap_distances),
            "RC": round(score.route_completion, 2), "IP": round(score.infraction_penalty, 4),
            "DS": round(score.driving_score, 2), "end_reason": score.end_reason.value,
            "collisions": sum(i.kind in COLLISION_KINDS for i in score.infractions),
            "infractions": "; ".join(_describe(i) for i in score.infractions),
            "sim_time_s": episode.get("sim_time_s"), "wall_s": rec.get("wall_s"),
            "traffic_seed": trial.seed, "error": rec.get("error") or score.error,
            "run_dir": rec.get("run_dir", ""),
        })
    return pd.DataFrame(rows)


def _score(record: dict[str, Any], route: PlannedRoute) -> RouteScore:
    if record.get("status") != "ok" or "score" not in record:
        what = record.get("failure") or "error"
        return error_route(route.id, route.length_m, f"{what}: {record.get('error', '')}")
    s = record["score"]
    return RouteScore(s["route_id"], s["length_m"], s["route_completion"],
                      s["infraction_penalty"], s["driving_score"], EndReason(s["end_reason"]),
                      tuple(Infraction(**i) for i in s["infractions"]),
                      s.get("error", ""))


def _describe(inf: Infraction) -> str:
    extra = f" {inf.distance_m:.1f} m" if inf.distance_m else ""
    other = f" {inf.other}" if inf.other else ""
    return f"{inf.kind.value}{other}{extra} at {inf.t:.2f} s ({inf.x:.1f}, {inf.y:.1f})"


def driver_summaries(frame: pd.DataFrame) -> dict[str, dict[str, Any]]:
    """Per driver: the leaderboard's averages and the goal / collision / error counts."""
    out: dict[str, dict[str, Any]] = {}
    for label, rows in frame.groupby("driver", sort=False):
        scores = [RouteScore(r.route_id, r.length_m, r.RC, r.IP, r.DS, EndReason(r.end_reason))
                  for r in rows.itertuples()]
        s = summarize(scores).as_dict()
        s.update(n_goal=int((rows["end_reason"] == "goal").sum()),
                 n_collision_routes=int((rows["collisions"] > 0).sum()),
                 n_collisions=int(rows["collisions"].sum()))
        out[str(label)] = {k: round(v, 3) if isinstance(v, float) else v for k, v in s.items()}
    return out


def benchmark_table(summaries: dict[str, dict[str, Any]]) -> pd.DataFrame:
    """The layout of the paper's Town05 table: Method, DS, RC, IS; then goals, collisions and
    errors (x/N routes)."""
    return pd.DataFrame([{
        "Method": label, "DS": f"{s['driving_score']:.2f}", "RC": f"{s['route_completion']:.2f}",
        "IS": f"{s['infraction_score']:.3f}", "Goal": f"{s['n_goal']}/{s['n_routes']}",
        "Col. routes": f"{s['n_collision_routes']}/{s['n_routes']}",
        "Errors": f"{s['n_errors']}/{s['n_routes']}"} for label, s in summaries.items()])


def write_results(bench: Benchmark, trials: Sequence[RouteTrial], out: Path
                  ) -> tuple[str, list[Path], int]:
    """routes.csv, summary.json and benchmark.md from the store; the table as text, the files
    written and the number of routes (of all drivers) that ended in an error."""
    frame = collect(bench, trials, out)
    if frame.empty:
        raise ValueError(f"{out}: no route has finished yet")
    csv_path, summary_path, table_path = out / ROUTES_CSV, out / SUMMARY_JSON, out / TABLE_MD
    write_text_atomic(csv_path, frame.to_csv(index=False))
    summaries = driver_summaries(frame)
    summary: dict[str, Any] = {
        "town": str(bench.town), "routes": bench.source, "n_routes": len(bench.routes),
        "seed": bench.seed, "traffic": bench.traffic.__dict__, "drivers": summaries}
    if len(summaries) == 1:
        summary.update(next(iter(summaries.values())))
    write_text_atomic(summary_path, json.dumps(summary, indent=2, default=str) + "\n")
    table = to_markdown(benchmark_table(summaries))
    title = f"# Benchmark on {bench.town.stem}: {bench.source}, traffic seeds from {bench.seed}"
    write_text_atomic(table_path, f"{title}\n\n{table}\n")
    n_errors = sum(s["n_errors"] for s in summaries.values())
    return table, [csv_path, summary_path, table_path], n_errors


def write_routes_xml(bench: Benchmark, out: Path) -> Path:
    path = out / ROUTES_XML
    write_route_file(path, bench.specs, comment=f"udmc-sumo benchmark routes: {bench.source}")
    return path
