"""What a Driver was made with, for the record: its variant label and its resolved options.

``variant_label("udmc", {"use_ttc": False, "predictor": "cv"})`` is ``udmc[no_ttc,predictor=cv]``:
the Driver's name and the options given to ``make_driver``, each as the command line says it
(``--no-ttc`` is ``use_ttc=False``), the preset first, the rest sorted; no options (or the
default preset alone), just the name. ``resolved_options`` is the
Driver's whole configuration after defaults and presets, as plain JSON values.
"""

from __future__ import annotations

import dataclasses
import enum
import math
from collections.abc import Mapping
from typing import Any

_SPECIAL_LABELS: dict[tuple[str, Any], str] = {
    ("predictor", "none"): "no_prediction",
    ("right_of_way", None): "no_yield",
    ("preset", "tuned"): "",
}
"""Options whose label is what the command line calls them ("" leaves the default out)."""


def _option_label(key: str, value: Any) -> str:
    try:
        special = _SPECIAL_LABELS.get((key, value))
    except TypeError:  # an unhashable value
        special = None
    if special is not None:
        return special
    if key == "preset":
        return str(value)
    if value is None or value is False:
        return "no_" + key.removeprefix("use_")
    if value is True:
        return key
    return f"{key}={value}"


def variant_label(name: str, options: Mapping[str, Any]) -> str:
    """Short label of a Driver made by ``make_driver(name, **options)``."""
    preset = _option_label("preset", options["preset"]) if "preset" in options else ""
    labels = sorted(label for k, v in options.items()
                    if k != "preset" and (label := _option_label(k, v)))
    labels = [preset, *labels] if preset else labels
    return f"{name}[{','.join(labels)}]" if labels else name


def plain(value: Any) -> Any:
    """``value`` as JSON types: dataclasses and mappings as dicts, tuples as lists, enums by
    value, non-finite floats as strings."""
    if dataclasses.is_dataclass(value) and not isinstance(value, type):
        return {f.name: plain(getattr(value, f.name)) for f in dataclasses.fields(value)}
    if isinstance(value, Mapping):
        return {str(k): plain(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [plain(v) for v in value]
    if isinstance(value, enum.Enum):
        return value.value
    if isinstance(value, float) and not math.isfinite(value):
        return str(value)
    if value is None or isinstance(value, bool | int | float | str):
        return value
    return str(value)


def resolved_options(driver: object) -> dict[str, Any]:
    """The Driver's configuration (its ``config`` dataclass) as plain values, with the options it
    was made with that are not in it (``preset``); ``{}`` for a Driver without either."""
    config = getattr(driver, "config", None)
    out: dict[str, Any] = {}
    if dataclasses.is_dataclass(config) and not isinstance(config, type):
        out.update(plain(config))
    given = getattr(driver, "options", {}) or {}
    if "preset" in given:
        out["preset"] = given["preset"]
    return out
