"""Validation shared by the typed configs."""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import fields
from typing import Any


def check_positive(obj: Any, names: Sequence[str], allow_zero: Sequence[str] = ()) -> None:
    """ValueError naming the first field of ``obj`` that is not a finite positive number."""
    for f in fields(obj):
        if f.name not in names and f.name not in allow_zero:
            continue
        value = getattr(obj, f.name)
        ok = isinstance(value, int | float) and math.isfinite(value)
        ok = ok and (value >= 0 if f.name in allow_zero else value > 0)
        if not ok:
            bound = ">= 0" if f.name in allow_zero else "> 0"
            raise ValueError(f"{type(obj).__name__}.{f.name} must be a finite number {bound}, "
                             f"got {value!r}")
