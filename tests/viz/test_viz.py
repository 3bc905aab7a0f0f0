"""Figures of a short run: the overview, the replay's frames, the HTML index, the commands."""

from __future__ import annotations

import math
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

from udmc_sumo.cli import main
from udmc_sumo.drivers import make_driver
from udmc_sumo.experiments.episode import run_episode
from udmc_sumo.scenario import load_scenario
from udmc_sumo.viz import overview
from udmc_sumo.viz.index import write_index
from udmc_sumo.viz.overview import write_overview
from udmc_sumo.viz.replay import ReplayConfig, write_replay
from udmc_sumo.viz.run_data import RunDataError

RUN_S = 2.0


@pytest.fixture(scope="module")
def run(tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("viz") / "mix_t_u-udmc"
    run_episode(load_scenario("mix_t_u"), make_driver("udmc"), out_dir=out, max_time=RUN_S)
    return out


def _varied_image(path: Path, size: tuple[int, int]) -> None:
    assert path.stat().st_size > 10_000
    with Image.open(path) as im:
        assert im.size == size
        pixels = np.asarray(im.convert("RGB"), dtype=float)
    assert pixels.std() > 10.0, "an almost uniform image draws nothing"


@pytest.mark.slow
def test_overview_is_a_drawn_png_of_the_stated_size(run: Path) -> None:
    path = write_overview(run)
    assert path == run / "overview.png"
    w, h = overview.SIZE_IN
    _varied_image(path, (round(w * overview.DPI), round(h * overview.DPI)))


@pytest.mark.slow
@pytest.mark.parametrize(("config", "frames"), [
    (ReplayConfig(stride=4), math.ceil(RUN_S / 0.05 / 4)),
    (ReplayConfig(t_from=0.5, t_to=1.0, follow=True, stride=1, size_px=300), 11),
])
def test_replay_has_one_frame_per_chosen_step(run: Path, config: ReplayConfig,
                                              frames: int) -> None:
    (path,) = write_replay(run, config)  # no ffmpeg on the test machine: the GIF only
    with Image.open(path) as im:
        assert im.n_frames == frames
        assert im.size == (config.size_px, config.size_px)
        im.seek(frames - 1)
        last = np.asarray(im.convert("RGB"), dtype=float)
    assert last.std() > 10.0


@pytest.mark.slow
def test_replay_draws_the_plan_and_the_predictions(run: Path, tmp_path: Path) -> None:
    """A frame with the plan and predictions hidden differs from the same frame with them."""
    from udmc_sumo.viz import replay

    (path,) = write_replay(run, ReplayConfig(t_from=1.0, t_to=1.0, follow=True))
    with Image.open(path) as im:
        shown = np.asarray(im.convert("RGB"), dtype=int)
    copy = tmp_path / "run"
    shutil.copytree(run, copy)
    with np.load(copy / "plans.npz") as z:
        arrays = {k: z[k] for k in z.files}
    arrays["planned"][:] = np.nan
    arrays["pred"][:] = np.nan
    np.savez(copy / "plans.npz", **arrays)
    (path,) = replay.write_replay(copy, ReplayConfig(t_from=1.0, t_to=1.0, follow=True))
    with Image.open(path) as im:
        hidden = np.asarray(im.convert("RGB"), dtype=int)
    changed = np.abs(shown - hidden).sum(axis=2) > 30
    assert changed.sum() > 20


@pytest.mark.slow
def test_index_shows_tables_and_links_every_runs_figures(run: Path, tmp_path: Path) -> None:
    write_overview(run)
    write_replay(run, ReplayConfig(stride=10))
    shutil.copytree(run, tmp_path / "runs" / "a")
    shutil.copytree(run, tmp_path / "runs" / "b")
    (tmp_path / "runs" / "b" / "overview.png").unlink()
    (tmp_path / "table.md").write_text("| driver | DS |\n|---|---|\n| udmc | 97.5 |\n")
    (tmp_path / "results.csv").write_text("driver,collisions\nudmc,0\n")
    page = write_index(tmp_path).read_text()
    for link in ('href="runs/a/overview.png"', 'src="runs/a/overview.png"',
                 'href="runs/a/replay.gif"', 'href="runs/b/replay.gif"',
                 'href="table.md"', 'href="results.csv"'):
        assert link in page
    assert 'runs/b/overview.png' not in page
    assert "97.5" in page and "<td>udmc</td>" in page
    assert "mix_t_u / udmc / seed 0" in page


def test_bad_run_folders_are_one_line_errors(tmp_path: Path,
                                             capsys: pytest.CaptureFixture[str]) -> None:
    (tmp_path / "summary.json").write_text("{}")
    with pytest.raises(RunDataError, match=r"missing steps\.parquet"):
        write_overview(tmp_path)
    for argv in (["plot", str(tmp_path / "nothing")], ["plot", str(tmp_path)],
                 ["animate", str(tmp_path), "--stride", "2"],
                 ["animate", str(tmp_path), "--from", "-1"],
                 ["run", "ml_acc", "--sumo-args", "--seed 3"],
                 ["run", "ml_acc", "--sumo-args", "--fcd-output 'unclosed"]):
        assert _exit_code(argv) == 2, argv
        err = capsys.readouterr().err
        assert err.count("\n") == 1 and err.startswith("udmc-sumo: error:"), (argv, err)


def _exit_code(argv: list[str]) -> int:
    try:
        return main(argv)
    except SystemExit as exc:  # argparse's own errors
        return int(exc.code)


@pytest.mark.slow
def test_a_run_without_steps_has_no_overview(run: Path, tmp_path: Path) -> None:
    """E.g. interrupted while the driver was set up."""
    import pandas as pd

    shutil.copytree(run, tmp_path / "run")
    steps = tmp_path / "run" / "steps.parquet"
    pd.read_parquet(steps).iloc[:0].to_parquet(steps)
    with pytest.raises(RunDataError, match="no steps to draw"):
        write_overview(tmp_path / "run")


@pytest.mark.slow
def test_animate_outside_the_run_is_a_one_line_error(run: Path,
                                                     capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["animate", str(run), "--from", "30"]) == 2
    assert "no step between 30 s" in capsys.readouterr().err


def test_no_matplotlib_until_a_figure_is_made() -> None:
    code = ("import sys, udmc_sumo.viz, udmc_sumo.viz.index, udmc_sumo.viz.run_data, "
            "udmc_sumo.cli; assert 'matplotlib' not in sys.modules, 'imported'")
    subprocess.run([sys.executable, "-c", code], check=True, cwd=Path(__file__).parents[2])
