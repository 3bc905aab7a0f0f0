"""Per-step conditions -> distinct events.

A condition (the ego overlaps car X, a wheel is over a solid line, car Y brakes hard because of
the ego) usually holds for many consecutive steps; it is *one* event. ``EventTracker`` opens an
event when a condition keyed by, e.g., the other agent's id becomes true, extends it while it stays
true, and lets up to ``merge_s`` seconds without the condition pass inside one event, so a contact
that flickers for a step (footprints sliding along each other) is not counted twice.
"""

from __future__ import annotations

from collections.abc import Callable, Hashable, Mapping
from dataclasses import dataclass, field
from typing import Any

Detail = dict[str, Any]
Reducer = Callable[[Detail, Detail], Detail]


def keep_first(old: Detail, new: Detail) -> Detail:
    """Default reducer: an event keeps the details of its first step."""
    return old


@dataclass
class Event:
    """One typed event: what, when, with whom."""

    kind: str
    """``collision``, ``marking``, ``off_road``, ``wrong_way``, ``red_light``, ``impolite``."""
    t: float
    """Time of the first step the condition held [s]."""
    step: int
    other: str = ""
    """Id of the other party (agent, traffic light), '' if none."""
    t_end: float = 0.0
    """Time of the last step the condition held [s]."""
    detail: Detail = field(default_factory=dict)

    def as_dict(self) -> dict[str, Any]:
        return {"kind": self.kind, "t": round(self.t, 4), "t_end": round(self.t_end, 4),
                "step": self.step, "other": self.other, **self.detail}


class EventTracker:
    """Events of one kind from per-step sets of active keys."""

    def __init__(self, kind: str, dt: float, merge_s: float,
                 reducer: Reducer = keep_first) -> None:
        self.kind = kind
        # Consecutive steps are dt apart; merge_s is the time *without* the condition that may
        # pass inside one event.
        self._window = dt + max(merge_s, 0.0) + 1e-9
        self.reducer = reducer
        self.events: list[Event] = []
        self._last: dict[Hashable, Event] = {}

    def update(self, t: float, step: int, active: Mapping[Hashable, Detail],
               other: Callable[[Hashable], str] = str) -> list[Event]:
        """Record the keys active at time ``t``; returns the events that start now."""
        started = []
        for key, detail in active.items():
            ev = self._last.get(key)
            if ev is not None and t - ev.t_end <= self._window:
                ev.t_end = max(ev.t_end, t)
                ev.detail = self.reducer(ev.detail, detail)
                continue
            ev = Event(kind=self.kind, t=t, step=step, other=other(key), t_end=t,
                       detail=dict(detail))
            self.events.append(ev)
            self._last[key] = ev
            started.append(ev)
        return started

    def open_event(self, key: Hashable, t: float) -> Event | None:
        """The event of ``key`` that a condition at time ``t`` would continue, if any."""
        ev = self._last.get(key)
        if ev is not None and t - ev.t_end <= self._window:
            return ev
        return None

    def __len__(self) -> int:
        return len(self.events)
