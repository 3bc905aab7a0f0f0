"""The LSTM predictor (the paper's ablation): model files, accuracy, training, the command line.

``data/sumo_heldout_vehicles.npz``: 300 moving vehicle windows drawn (seed 0) from the SUMO test
split of ``scripts/collect_prediction_data.py`` (CARLA Town03/Town10HD, unseen maps, and seed 100
of the training networks, an unseen seed), stored as float32; no model trained on them.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from udmc_sumo.observation import HISTORY_LEN
from udmc_sumo.prediction import make_predictor
from udmc_sumo.prediction.data import ade_fde, split_windows

ROOT = Path(__file__).resolve().parents[2]
HELD_OUT = Path(__file__).resolve().parent / "data" / "sumo_heldout_vehicles.npz"
NEEDS = "the lstm predictor needs PyTorch (pip install torch==2.13.0)"


@pytest.fixture(scope="module")
def torch():
    return pytest.importorskip("torch", reason=NEEDS)


def held_out() -> np.ndarray:
    with np.load(HELD_OUT) as z:
        return z["windows"].astype(float)


def cli(*args: str, env: dict[str, str] | None = None) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "udmc_sumo", *args], capture_output=True,
                          text=True, cwd=ROOT, env={**os.environ, **(env or {})}, timeout=600)


@pytest.mark.parametrize("kind", ["vehicle", "pedestrian"])
def test_shipped_lstm_loads_is_small_and_predicts_every_state(torch, kind: str) -> None:
    from udmc_sumo.prediction.lstm import LSTMPredictor, model_paths

    pt, js = model_paths(kind)
    assert pt.stat().st_size < 300_000, "the shipped state_dict must stay small enough to commit"
    meta = json.loads(js.read_text())
    assert meta["kind"] == kind and meta["history_len"] == HISTORY_LEN
    assert "validation_seeds" in meta["info"] and meta["info"]["n_train"] > 1000
    pred = make_predictor("lstm", kind)
    assert isinstance(pred, LSTMPredictor) and pred.name == "lstm"
    h = split_windows(held_out()[:30])[0]
    p = pred.predict(h)
    assert p.mean.shape == p.std.shape == (30, 10, 3)
    assert np.isfinite(p.mean).all() and (p.std > 0).all()
    assert pred.predict(h, horizon=3).mean.shape == (30, 3, 3)
    with pytest.raises(ValueError, match="at most 10 steps"):
        pred.predict(h, horizon=11)
    with pytest.raises(ValueError, match="trained for dt"):
        pred.predict(h, dt=0.1)


def test_lstm_beats_the_yardsticks_on_held_out_sumo_windows(torch) -> None:
    """Validation FDE when shipped: LSTM 0.084 m, CV 0.195, CTRV 0.182 (bench: 0.113, 0.229,
    0.211 on the whole test split); 20 % under the better yardstick is a wide margin."""
    h, f = split_windows(held_out())
    fde = {name: ade_fde(make_predictor(name, "vehicle").predict(h).mean, f)[1]
           for name in ("lstm", "cv", "ctrv")}
    assert fde["lstm"] <= 0.8 * min(fde["cv"], fde["ctrv"]), fde


def test_a_model_file_that_does_not_match_its_sizes_is_refused(torch, tmp_path: Path) -> None:
    from udmc_sumo.prediction.igpr import ModelFileError
    from udmc_sumo.prediction.lstm import load_lstm, model_paths

    pt, js = model_paths("vehicle")
    meta = json.loads(js.read_text())
    meta["sizes"]["hidden"] += 1
    bad_pt, bad_js = model_paths("vehicle", tmp_path)
    bad_pt.write_bytes(pt.read_bytes())
    bad_js.write_text(json.dumps(meta))
    with pytest.raises(ModelFileError, match="does not match"):
        load_lstm(bad_pt, bad_js)
    bad_js.write_text(json.dumps({**meta, "format_version": 99}))
    with pytest.raises(ModelFileError, match="format version 99"):
        load_lstm(bad_pt, bad_js)
    with pytest.raises(ModelFileError, match="not found"):
        load_lstm(tmp_path / "none.pt", bad_js)


def test_training_learns_keeps_its_best_epoch_and_round_trips(torch, tmp_path: Path) -> None:
    from udmc_sumo.prediction.lstm import LSTMPredictor, LSTMSizes, save_lstm
    from udmc_sumo.prediction.lstm_training import LSTMTrainConfig, fit_lstm

    w = held_out()
    cfg = LSTMTrainConfig(sizes=LSTMSizes(hidden=16), epochs=6, batch=32, lr=1e-2)
    model, history = fit_lstm(w[:240], w[240:], "vehicle", cfg, {"what": "test"})
    assert len(history) == 6 and history[-1]["loss"] < history[0]["loss"]
    best = model.meta["info"]["best_epoch"]
    assert history[best]["val_fde"] == min(history, key=lambda r: r["val_fde"] + r[
        "val_fde_noisy"])["val_fde"]
    save_lstm(tmp_path, model.net, model.meta)
    h = split_windows(w[240:])[0]
    again = LSTMPredictor.from_folder(tmp_path, "vehicle").predict(h)
    np.testing.assert_allclose(again.mean, LSTMPredictor(model).predict(h).mean, atol=1e-9)


def test_predictor_lstm_without_torch_is_one_line_and_exit_2(tmp_path: Path) -> None:
    """A ``torch`` that fails to import (first on the path) stands in for no PyTorch."""
    fake = tmp_path / "torch"
    fake.mkdir()
    (fake / "__init__.py").write_text("raise ImportError('no torch here')\n")
    out = cli("run", "ml_acc", "--driver", "udmc", "--predictor", "lstm", "--max-time", "1",
              "--out", str(tmp_path / "run"),
              env={"PYTHONPATH": os.pathsep.join([str(tmp_path), str(ROOT)])})
    assert out.returncode == 2, out.stderr
    assert "pip install torch==2.13.0" in out.stderr
    assert len(out.stderr.strip().splitlines()) == 1 and "Traceback" not in out.stderr


@pytest.mark.slow
def test_udmc_with_the_lstm_predictor_reaches_the_goal(torch, tmp_path: Path) -> None:
    out = cli("run", "sig_inter", "--driver", "udmc", "--predictor", "lstm", "--out",
              str(tmp_path), "-q")
    assert out.returncode == 0, out.stdout + out.stderr
    assert "goal reached" in out.stdout
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert "predictor=lstm" in json.dumps(summary)
