"""`udmc-sumo benchmark` and the route runs under it, with real SUMO: a red light run is
counted, a route whose run raises scores 0 while the others run, the paper's Town03 route
file snaps and runs end to end."""

from __future__ import annotations

import json
import math
from pathlib import Path

import pandas as pd
import pytest
from udmc_testing import ROOT, TOWN03, TOWN03_MISSING, ScriptedControl

from udmc_sumo.cli import main
from udmc_sumo.experiments.route_trials import RouteTraffic, run_route
from udmc_sumo.maps.random_routes import SnappedWaypoint
from udmc_sumo.maps.route_file import plan_through, snap_waypoint
from udmc_sumo.metrics.leaderboard import EndReason, InfractionKind
from udmc_sumo.scenario.model import LightProgram

pytestmark = pytest.mark.slow

PAPER_ROUTES = ROOT / "scenarios" / "routes" / "town03_paper.xml"


def _straight_route(net, x: float, y0: float, y1: float):
    """A route north along the lane at ``x`` through the sig_inter crossing."""
    ends = []
    for k, y in enumerate((y0, y1)):
        m = snap_waypoint(net, (x, y), math.pi / 2, f"waypoint {k}")
        ends.append(SnappedWaypoint(k, (x, y), math.pi / 2, m))
    return plan_through(net, "north", "sig_inter", ends)


def test_a_driver_that_ignores_a_red_light_has_its_run_counted(nets, tmp_path: Path) -> None:
    net = nets["sig_inter"]
    planned = _straight_route(net, 5.25, -60.0, 40.0)
    assert len(planned.route.edges) >= 2
    # Full throttle to 8 m/s, wheel straight: through the crossing whatever the light shows.
    driver = ScriptedControl(lambda t: (1.5 if t < 5.3 else 0.0, 0.0))
    red = (LightProgram(junction="ego", phases=(("red", 300.0),)),)
    run = run_route(net.path, net, planned, driver, seed=0,
                    traffic=RouteTraffic(vehicles=0), out_dir=tmp_path / "run", lights=red)
    reds = [i for i in run.score.infractions if i.kind is InfractionKind.RED_LIGHT]
    assert len(reds) == 1, run.score
    assert run.score.end_reason is EndReason.GOAL
    assert run.score.infraction_penalty == pytest.approx(0.70)
    assert run.score.driving_score == pytest.approx(70.0)


def _benchmark(out: Path, *extra: str) -> int:
    return main(["benchmark", "--town", "sig_inter", "--routes", "3", "--lengths", "60,200",
                 "--driver", "sumo", "--vehicles", "5", "--pedestrians", "4", "--workers", "1",
                 "-q",
                 "--out", str(out), *extra])


def test_a_route_whose_run_raises_scores_zero_and_the_others_run(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture) -> None:
    out = tmp_path / "bench"
    monkeypatch.setenv("UDMC_SUMO_TRIAL_FAULT", "raise:1")  # route 1's traffic seed is 1
    assert _benchmark(out) == 1
    err = capsys.readouterr().err
    assert "1 route run(s) ended in an error" in err and "Traceback" not in err
    rows = pd.read_csv(out / "routes.csv")
    assert len(rows) == 3
    bad = rows[rows["traffic_seed"] == 1].iloc[0]
    assert bad["DS"] == 0 and bad["end_reason"] == "error" and "on purpose" in bad["error"]
    good = rows[rows["traffic_seed"] != 1]
    assert (good["end_reason"] == "goal").all() and (good["DS"] == 100).all()
    summary = json.loads((out / "summary.json").read_text())
    assert summary["n_errors"] == 1 and summary["n_routes"] == 3
    assert summary["driving_score"] == pytest.approx(200 / 3, abs=0.01)
    assert (out / "index.html").is_file() and (out / "routes.xml").is_file()
    # Run again without the fault: only the failed route runs.
    monkeypatch.delenv("UDMC_SUMO_TRIAL_FAULT")
    assert _benchmark(out, "--retry-failed") == 0
    summary = json.loads((out / "summary.json").read_text())
    assert summary["n_errors"] == 0 and summary["driving_score"] == pytest.approx(100.0)


def test_a_random_draw_runs_again_from_its_route_file(tmp_path: Path) -> None:
    """routes.xml of a random draw gives the same routes (and so the same trials)."""
    assert _benchmark(tmp_path / "a") == 0
    again = main(["benchmark", "--town", "sig_inter", "--route-file",
                  str(tmp_path / "a" / "routes.xml"), "--driver", "sumo", "--vehicles", "5",
                  "--workers", "1", "-q", "--out", str(tmp_path / "b")])
    assert again == 0
    a, b = (pd.read_csv(tmp_path / d / "routes.csv") for d in "ab")
    assert list(a["length_m"]) == list(b["length_m"])
    assert list(a["end_reason"]) == list(b["end_reason"])


@pytest.mark.skipif(TOWN03 is None, reason=TOWN03_MISSING)
def test_the_paper_routes_on_town03_snap_and_run_end_to_end(tmp_path: Path) -> None:
    out = tmp_path / "town03"
    code = main(["benchmark", "--town", str(TOWN03), "--route-file", str(PAPER_ROUTES),
                 "--driver", "sumo", "--vehicles", "0", "--workers", "2", "-q",
                 "--out", str(out)])
    assert code == 0
    rows = pd.read_csv(out / "routes.csv")
    assert len(rows) == 4
    snaps = [float(d) for cell in rows["snap_distances_m"] for d in str(cell).split(";")]
    assert max(snaps) < 2.0
    assert (rows["end_reason"] == "goal").all()
    assert (rows["RC"] == 100).all()


@pytest.mark.parametrize("args, message", [
    (["--town", "nowhere"], "neither a map file nor a built-in network"),
    (["--town", "sig_inter", "--lengths", "5000,6000"], "found 0 of 2 routes"),
    (["--town", "sig_inter", "--driver", "nobody"], "unknown driver"),
    (["--town", "sig_inter", "--spawn-range", "50,10"], "needs 0 <= MIN < MAX"),
    (["--town", "sig_inter", "--pedestrians", "-1"], "--pedestrians"),
])
def test_bad_input_is_one_line_and_exit_2(args: list[str], message: str, tmp_path: Path,
                                          capsys: pytest.CaptureFixture) -> None:
    try:
        code = main(["benchmark", "--routes", "2", "--out", str(tmp_path / "o"), *args])
    except SystemExit as exc:  # argparse's own check of an option
        code = exc.code
    err = capsys.readouterr().err
    assert code == 2
    assert message in err and len(err.strip().splitlines()) == 1, err
