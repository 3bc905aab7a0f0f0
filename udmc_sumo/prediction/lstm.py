"""The paper's LSTM ablation: a small recurrent sequence predictor behind the ``Predictor``
interface (``make_predictor("lstm", kind)``, ``udmc --predictor lstm``).

It learns what the IGPR learns, from the same windows and in the same agent frame
(``features.py``): the deviation of the next 10 agent-frame ``[lon, lat, dyaw]`` from constant
velocity, given the 15 history rows. Each history row becomes six inputs in the frame of the path
heading (the quadratic fit's direction of travel, which one noisy yaw does not turn): the
position relative to the current one, the yaw relative to the frame, the velocity and the speed.
One LSTM layer reads the sequence, and a linear head maps its last hidden state to the mean and
the log standard deviation of every predicted number (a Gaussian per number, as the IGPR's).

PyTorch is an optional extra (``pip install 'udmc-sumo[lstm]'``) and is imported only here, when
an LSTM model is loaded. Inference runs on the CPU in one thread: a batch of 30 agents is one
forward pass of a few hundred microseconds, where more threads only add their start-up.

Model files (per kind, in ``models/``, written by ``scripts/train_lstm.py``):
``lstm_<kind>.pt``, the network's ``state_dict`` (read with ``weights_only=True``: no pickled
code), and ``lstm_<kind>.json``, the sizes, the feature frame, the input and target scales and
what the model was trained on.
"""

from __future__ import annotations

import json
import logging
from collections.abc import Mapping
from dataclasses import asdict, dataclass
from functools import cache
from pathlib import Path
from typing import Any

import numpy as np

from udmc_sumo.observation import HISTORY_LEN
from udmc_sumo.prediction.base import (
    DEFAULT_DT,
    DEFAULT_HORIZON,
    Prediction,
    PredictionKind,
    wrap_angle,
)
from udmc_sumo.prediction.features import (
    FeatureConfig,
    frame_yaw,
    residual_prediction,
    rotate_to_frame,
)
from udmc_sumo.prediction.igpr import MODELS_DIR, ModelFileError

log = logging.getLogger(__name__)

LSTM_FORMAT_VERSION = 1
INPUTS_PER_ROW = 6
"""Inputs of one history row: agent-frame x, y, yaw, vx, vy and the speed."""
LSTM_FRAME = FeatureConfig(heading="path", fit_rows=HISTORY_LEN, base="cv")
"""The agent frame and extrapolation base of the LSTM (the shipped IGPR's)."""
TORCH_HINT = ("the lstm predictor needs PyTorch, an optional extra: pip install torch==2.13.0 "
              "(the CPU wheel) or pip install 'udmc-sumo[lstm]'")


class TorchMissingError(ImportError):
    """``--predictor lstm`` without PyTorch installed."""


def torch_available() -> bool:
    """Whether PyTorch imports (an import, not a look-up: a broken install counts as absent)."""
    try:
        import_torch()
    except TorchMissingError:
        return False
    return True


def import_torch():
    try:
        import torch
    except ImportError:
        raise TorchMissingError(TORCH_HINT) from None
    return torch


@dataclass(frozen=True)
class LSTMSizes:
    """Shape of the network."""

    hidden: int = 64
    """Units of the LSTM's hidden state."""
    layers: int = 1
    """Stacked LSTM layers."""
    horizon: int = DEFAULT_HORIZON
    """Predicted steps."""

    def __post_init__(self) -> None:
        for name in ("hidden", "layers", "horizon"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, int) or v < 1:
                raise ValueError(f"LSTMSizes.{name} must be a positive integer, got {v!r}")


def sequence_inputs(h: np.ndarray, frame: FeatureConfig = LSTM_FRAME, dt: float = DEFAULT_DT
                    ) -> np.ndarray:
    """``(n, 15, 6)`` raw (unscaled) inputs of histories ``h`` ``(n, 15, 5)``: per row the
    agent-frame position relative to the current one, yaw relative to the frame heading,
    agent-frame velocity and speed."""
    yaw = frame_yaw(h, frame, dt)
    c, s = np.cos(yaw)[:, None], np.sin(yaw)[:, None]
    pos = rotate_to_frame(h[..., :2] - h[:, -1:, :2], c, s)
    dyaw = wrap_angle(h[..., 2] - yaw[:, None])
    vel = rotate_to_frame(h[..., 3:5], c, s)
    speed = np.hypot(h[..., 3], h[..., 4])
    return np.concatenate([pos, dyaw[..., None], vel, speed[..., None]], axis=-1)


@cache
def network_class() -> type:
    """The ``torch.nn.Module`` class (built on first use, so that importing this module does
    not import torch)."""
    torch = import_torch()

    class SequenceNet(torch.nn.Module):
        """LSTM over the history rows, linear head to mean and log std of 10 x 3 numbers."""

        def __init__(self, sizes: LSTMSizes) -> None:
            super().__init__()
            self.horizon = sizes.horizon
            self.lstm = torch.nn.LSTM(INPUTS_PER_ROW, sizes.hidden, sizes.layers,
                                      batch_first=True)
            self.head = torch.nn.Linear(sizes.hidden, sizes.horizon * 3 * 2)

        def forward(self, x):  # x: (n, 15, 6) scaled inputs
            _out, (hn, _cn) = self.lstm(x)
            z = self.head(hn[-1]).view(-1, self.horizon, 3, 2)
            return z[..., 0], z[..., 1]  # mean, log std (scaled target units)

    return SequenceNet


def model_paths(kind: PredictionKind | str, folder: Path = MODELS_DIR) -> tuple[Path, Path]:
    """(state_dict file, JSON file) of the LSTM model for ``kind`` in ``folder``."""
    stem = f"lstm_{PredictionKind.parse(kind).value}"
    return Path(folder) / f"{stem}.pt", Path(folder) / f"{stem}.json"


class LSTMModel:
    """A loaded network with its scales, ready for batched queries."""

    def __init__(self, net: Any, meta: Mapping[str, Any], source: str = "<memory>") -> None:
        self.net = net.eval()
        self.meta = dict(meta)
        self.source = source
        self.kind = PredictionKind.parse(meta["kind"])
        self.dt = float(meta["dt"])
        self.sizes = LSTMSizes(**meta["sizes"])
        self.frame = FeatureConfig(**{k: tuple(v) if isinstance(v, list) else v
                                      for k, v in meta["frame"].items()})
        self.x_mean = np.asarray(meta["x_mean"], dtype=np.float32)
        self.x_scale = np.asarray(meta["x_scale"], dtype=np.float32)
        self.y_scale = np.asarray(meta["y_scale"], dtype=float)
        if self.x_mean.shape != (INPUTS_PER_ROW,) or self.x_scale.shape != (INPUTS_PER_ROW,) \
                or self.y_scale.shape != (self.sizes.horizon, 3):
            raise ModelFileError(f"{source}: scale shapes {self.x_mean.shape}, "
                                 f"{self.x_scale.shape}, {self.y_scale.shape} do not match the "
                                 f"sizes {self.sizes}")

    def scaled_inputs(self, h: np.ndarray) -> np.ndarray:
        x = sequence_inputs(h, self.frame, self.dt).astype(np.float32)
        return (x - self.x_mean) / self.x_scale

    def predict_local(self, h: np.ndarray, horizon: int) -> tuple[np.ndarray, np.ndarray]:
        """Agent-frame deviation from the base: mean and std ``(n, horizon, 3)``."""
        torch = import_torch()
        with torch.inference_mode():
            mean, log_std = self.net(torch.from_numpy(self.scaled_inputs(h)))
        scale = self.y_scale[:horizon]
        return (mean.numpy()[:, :horizon].astype(float) * scale,
                np.exp(log_std.numpy()[:, :horizon].astype(float)) * scale)


def metadata(kind: PredictionKind | str, sizes: LSTMSizes, x_mean: np.ndarray,
             x_scale: np.ndarray, y_scale: np.ndarray, info: Mapping[str, Any],
             frame: FeatureConfig = LSTM_FRAME, dt: float = DEFAULT_DT) -> dict[str, Any]:
    """The JSON half of a model file."""
    return {"format_version": LSTM_FORMAT_VERSION, "kind": PredictionKind.parse(kind).value,
            "dt": dt, "history_len": HISTORY_LEN, "sizes": asdict(sizes),
            "frame": {k: list(v) if isinstance(v, tuple) else v
                      for k, v in asdict(frame).items()},
            "x_mean": np.asarray(x_mean).tolist(), "x_scale": np.asarray(x_scale).tolist(),
            "y_scale": np.asarray(y_scale).tolist(), "info": dict(info)}


def save_lstm(folder: Path, net: Any, meta: Mapping[str, Any]) -> tuple[Path, Path]:
    """Write ``net``'s state_dict and ``meta`` for ``meta["kind"]``; checks by loading back."""
    torch = import_torch()
    pt, js = model_paths(meta["kind"], folder)
    pt.parent.mkdir(parents=True, exist_ok=True)
    # float32 weights as trained; the file is tens of kB.
    torch.save({k: v.detach().cpu().contiguous() for k, v in net.state_dict().items()}, pt)
    js.write_text(json.dumps(meta, indent=1) + "\n")
    load_lstm(pt, js)
    return pt, js


def load_lstm(pt: Path, js: Path) -> LSTMModel:
    """Read and check a model (cached per path and modification time)."""
    stamp = tuple(p.stat().st_mtime_ns if p.is_file() else -1 for p in (pt, js))
    return _load(Path(pt).resolve(), Path(js).resolve(), stamp)


@cache
def _load(pt: Path, js: Path, _stamp: tuple[int, ...]) -> LSTMModel:
    torch = import_torch()
    # One thread: the batches are small, and the machine's cores are the simulator's too.
    torch.set_num_threads(1)
    for p in (pt, js):
        if not p.is_file():
            raise ModelFileError(f"{p}: LSTM model file not found (train one with "
                                 "scripts/train_lstm.py)")
    try:
        meta = json.loads(js.read_text())
    except (OSError, json.JSONDecodeError) as exc:
        raise ModelFileError(f"{js}: not a readable LSTM model description ({exc})") from None
    if meta.get("format_version") != LSTM_FORMAT_VERSION:
        raise ModelFileError(f"{js}: format version {meta.get('format_version')!r}, this code "
                             f"reads version {LSTM_FORMAT_VERSION} (retrain with "
                             "scripts/train_lstm.py)")
    try:
        state = torch.load(pt, map_location="cpu", weights_only=True)
        net = network_class()(LSTMSizes(**meta["sizes"]))
        net.load_state_dict(state)
    except (RuntimeError, KeyError, TypeError, ValueError, OSError) as exc:
        raise ModelFileError(f"{pt}: does not match {js.name} ({type(exc).__name__}: "
                             f"{str(exc).splitlines()[0]})") from None
    log.debug("%s: %s LSTM, hidden %d", pt, meta["kind"], meta["sizes"]["hidden"])
    return LSTMModel(net, meta, str(pt))


class LSTMPredictor:
    """The ``lstm`` predictor: batched, mean and std of every predicted state."""

    name = "lstm"

    def __init__(self, model: LSTMModel) -> None:
        self.model = model
        self.kind = model.kind

    @classmethod
    def shipped(cls, kind: PredictionKind | str) -> LSTMPredictor:
        """The model shipped in the package for ``kind``."""
        return cls(load_lstm(*model_paths(kind)))

    @classmethod
    def from_folder(cls, folder: Path | str, kind: PredictionKind | str) -> LSTMPredictor:
        return cls(load_lstm(*model_paths(kind, Path(folder))))

    def predict(self, histories: np.ndarray, dt: float = DEFAULT_DT,
                horizon: int = DEFAULT_HORIZON, *, with_std: bool = True) -> Prediction:
        m = self.model
        # The std costs nothing extra here: it comes out of the same forward pass.
        return residual_prediction("LSTM", histories, dt, horizon, m.dt, m.sizes.horizon,
                                   m.frame, lambda h: m.predict_local(h, horizon))
