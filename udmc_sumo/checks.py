"""Validation shared by the typed configs.

Every config validates itself in ``__post_init__`` with these helpers, so a bad value fails
with a ``ValueError`` naming ``Class.field`` before anything runs.
"""

from __future__ import annotations

import math
from collections.abc import Collection, Sequence
from dataclasses import fields
from typing import Any


def _fail(obj: Any, name: str, what: str, value: Any) -> ValueError:
    return ValueError(f"{type(obj).__name__}.{name} must be {what}, got {value!r}")


def _is_number(value: Any) -> bool:
    return isinstance(value, int | float) and not isinstance(value, bool) and math.isfinite(value)


def check_positive(obj: Any, names: Sequence[str], allow_zero: Sequence[str] = ()) -> None:
    """ValueError naming the first field of ``obj`` that is not a finite positive number."""
    for f in fields(obj):
        if f.name not in names and f.name not in allow_zero:
            continue
        value = getattr(obj, f.name)
        ok = _is_number(value) and (value >= 0 if f.name in allow_zero else value > 0)
        if not ok:
            bound = ">= 0" if f.name in allow_zero else "> 0"
            raise _fail(obj, f.name, f"a finite number {bound}", value)


def check_range(obj: Any, name: str, low: float | None = None, high: float | None = None,
                *, integer: bool = False) -> None:
    """ValueError unless ``obj.name`` is a finite number (an int if ``integer``) in
    ``[low, high]`` (an open side where the bound is None)."""
    value = getattr(obj, name)
    ok = _is_number(value) and (not integer or isinstance(value, int))
    ok = ok and (low is None or value >= low) and (high is None or value <= high)
    if not ok:
        kind = "an integer" if integer else "a finite number"
        bounds = " and ".join(b for b in (None if low is None else f">= {low}",
                                          None if high is None else f"<= {high}") if b)
        raise _fail(obj, name, f"{kind}{' ' + bounds if bounds else ''}", value)


def check_choice(obj: Any, name: str, choices: Collection[Any]) -> None:
    """ValueError unless ``obj.name`` is one of ``choices``."""
    value = getattr(obj, name)
    if value not in choices:
        raise _fail(obj, name, f"one of {', '.join(map(str, choices))}", value)
