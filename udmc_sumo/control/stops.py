"""Where the ego must stop this step: the TL field's parameters and the reference's stop.

The paper's part is the light: a red one, or a yellow one the ego can still stop for, switches
on F_TL (eq. 23) at its stop line. The rules add a stop of the reference at that line
(``rules.red_light_stop``) and virtual stop lines, with the same field, before pedestrians
(``rules.pedestrian_stop``) and at junctions where the ego must give way
(``rules.right_of_way``); the nearest stop counts.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Sequence
from dataclasses import dataclass

import numpy as np

from udmc_sumo.maps.reference_path import ReferencePath
from udmc_sumo.observation import LightState, TrafficLight

VIRTUAL_LINE_HALF_WIDTH = 50.0
"""Lateral walls of a virtual stop line's TL field [m]: the field's walls are straight lines
in the stop line's frame, and a line placed ahead on a curve (a junction entry, a crosswalk
round the corner) would put the ego outside them; the lane lines keep it in lane anyway."""
STOP_LINE_WINDOW_M = 20.0
"""A light's stop line is looked for this far beyond its reported distance along the path [m]."""


@dataclass(frozen=True)
class Stop:
    """The TL field's parameter block ``[c_TL, px, py, phi, left, right]`` and the path
    position where the reference stops the ego's centre (``None``: the field alone)."""

    tl: np.ndarray
    s: float | None


@dataclass(frozen=True)
class LightStop:
    """A light the ego must stop for."""

    tl: np.ndarray
    line_s: float
    """Path position of its stop line [m]."""


def light_to_stop_for(lights: Iterable[TrafficLight], path: ReferencePath, s0: float,
                      v0: float, half_width: float, yellow_decel: float,
                      ego_xy: Sequence[float] | None = None) -> LightStop | None:
    """The first light ahead that is red, or yellow while the ego (speed ``v0`` [m/s]) can
    stop for it with ``yellow_decel`` [m/s^2]; its field spans the ego's lane (``half_width``
    [m] each side).

    eq. 23's lateral walls are straight lines in the stop line's frame: right for an ego on a
    straight approach, wrong for one still round a bend or in the junction before (its centre
    is outside them although it is in its lane, and their tangent-continued barrier costs
    millions: Town10HD, an ego turning in a junction towards a red light 60 m on braked at
    -5 m/s^2 and swerved into a car). With the ego's ``ego_xy``, the walls are moved out to hold
    it: its distance from the stop line's axis plus a lane's half width, never narrower than
    the lane."""
    for light in lights:
        if light.distance <= 0.0 or not np.all(np.isfinite(light.stop_line)):
            continue
        if light.state is LightState.GREEN or light.state is LightState.OFF:
            break
        if light.state is LightState.YELLOW and v0**2 > 2 * yellow_decel * light.distance:
            break  # too close to stop comfortably: yellow lets us pass
        walls = half_width
        if ego_xy is not None:
            walls = max(half_width, abs(_across(light.stop_line, ego_xy)) + half_width)
        tl = np.array([1.0, *light.stop_line, walls, -walls])
        line_s, _ = path.local_coordinates(light.stop_line[:2], s_hint=s0,
                                 window=light.distance + STOP_LINE_WINDOW_M)
        return LightStop(tl=tl, line_s=line_s)
    return None


def _across(line: np.ndarray, xy: Sequence[float]) -> float:
    """Lateral coordinate of ``xy`` in the frame of a stop line ``(x, y, heading)`` [m]."""
    dx, dy = float(xy[0]) - float(line[0]), float(xy[1]) - float(line[1])
    return -dx * math.sin(float(line[2])) + dy * math.cos(float(line[2]))


def virtual_stop_line(path: ReferencePath, line_s: float) -> np.ndarray:
    """TL field parameters of a virtual stop line across the path at ``line_s`` [m]."""
    x, y = path.position(line_s)
    w = VIRTUAL_LINE_HALF_WIDTH
    return np.array([1.0, x, y, float(path.heading_at(line_s)), w, -w])


def nearest_stop(stops: Iterable[Stop | None]) -> Stop | None:
    """The stop nearest along the path (the first of equals)."""
    best: Stop | None = None
    for stop in stops:
        if stop is not None and stop.s is not None and (best is None or stop.s < best.s):
            best = stop
    return best
