"""Motion prediction of surrounding vehicles and pedestrians (the paper's IGPR and yardsticks).

Use ``make_predictor(name, kind)`` and call ``predict`` once per control step with the histories
of all agents of that kind::

    vehicles = make_predictor("igpr", "vehicle")
    pred = vehicles.predict(histories_of(obs.vehicles()))   # pred.mean, pred.std: (n, 10, 3)

Names: ``igpr`` (the shipped Gaussian-process models, see ``igpr.py``), ``lstm`` (the paper's
LSTM ablation, ``lstm.py``; needs the optional PyTorch), ``cv`` (constant velocity), ``ctrv``
(constant turn rate and velocity), ``ctra`` (constant turn rate and acceleration), ``none``
(agents stay where they are).
"""

from __future__ import annotations

from udmc_sumo.prediction.base import (
    DEFAULT_DT,
    DEFAULT_HORIZON,
    Prediction,
    PredictionKind,
    Predictor,
    histories_of,
    wrap_angle,
)
from udmc_sumo.prediction.kinematic import CTRA, CTRV, ConstantVelocity, Stationary

PREDICTOR_NAMES = ("igpr", "lstm", "cv", "ctrv", "ctra", "none")


def make_predictor(name: str, kind: PredictionKind | str = PredictionKind.VEHICLE) -> Predictor:
    """A predictor by name for ``kind`` ``"vehicle"`` or ``"pedestrian"`` (or ``"person"``).

    ``igpr`` and ``lstm`` load the models shipped in ``udmc_sumo/prediction/models/`` (once per
    process); ``lstm`` raises ``lstm.TorchMissingError`` (an ``ImportError``) without PyTorch.
    """
    k = PredictionKind.parse(kind)
    key = str(name).lower()
    if key == "cv":
        return ConstantVelocity(k)
    if key == "ctrv":
        return CTRV(k)
    if key == "ctra":
        return CTRA(k)
    if key == "none":
        return Stationary(k)
    if key == "igpr":
        from udmc_sumo.prediction.igpr import IGPRPredictor

        return IGPRPredictor.shipped(k)
    if key == "lstm":
        from udmc_sumo.prediction.lstm import LSTMPredictor

        return LSTMPredictor.shipped(k)
    raise ValueError(f"unknown predictor {name!r} (known: {', '.join(PREDICTOR_NAMES)})")


__all__ = [
    "CTRA",
    "CTRV",
    "DEFAULT_DT",
    "DEFAULT_HORIZON",
    "PREDICTOR_NAMES",
    "ConstantVelocity",
    "Prediction",
    "PredictionKind",
    "Predictor",
    "Stationary",
    "histories_of",
    "make_predictor",
    "wrap_angle",
]
