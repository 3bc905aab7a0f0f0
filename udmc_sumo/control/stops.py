"""Where the ego must stop this step: the TL field's parameters and the reference's stop.

The paper's part is the light: a red one, or a yellow one the ego can still stop for, switches
on F_TL (eq. 23) at its stop line. The rules add a stop of the reference at that line
(``rules.red_light_stop``) and virtual stop lines, with the same field, before pedestrians
(``rules.pedestrian_stop``) and at junctions where the ego must give way
(``rules.right_of_way``); the nearest stop counts.
"""

from __future__ import annotations

from collections.abc import Iterable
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
STOP_LINE_SAMPLES = 16
"""Points of the path from the ego to a stop line checked against the line's lateral walls."""


@dataclass(frozen=True)
class Stop:
    """The TL field's parameter block ``[c_TL, px, py, phi, left, right]`` and the path
    position where the reference stops the ego's centre (``None``: the field alone)."""

    tl: np.ndarray
    s: float | None
    behind_vehicle: bool = False
    """The stop is before a standing vehicle (``rules.standing_vehicle_stop``)."""


@dataclass(frozen=True)
class LightStop:
    """A light the ego must stop for."""

    tl: np.ndarray
    line_s: float
    """Path position of its stop line [m]."""
    tls_id: str = ""
    yellow: bool = False
    """It shows yellow: the ego stops because it still can."""


def light_to_stop_for(lights: Iterable[TrafficLight], path: ReferencePath, s0: float,
                      v0: float, half_width: float, yellow_decel: float,
                      ego_xy: np.ndarray | None = None, committed: str | None = None,
                      commit_decel: float | None = None) -> LightStop | None:
    """The first light ahead that is red, or yellow while the ego (speed ``v0`` [m/s]) can
    stop for it with ``yellow_decel`` [m/s^2]; its field's walls stand ``half_width`` [m] each
    side of the path to it and of the ego at ``ego_xy`` (``light_walls``).

    A yellow light the ego already stops for (``committed``, its ``tls_id``) is kept while it
    can stop with ``commit_decel``: braking along the curve of ``yellow_decel``, the ego's
    speed lags the reference's, and a test at ``yellow_decel`` let the stop go 3.9 m before the
    line at 5.1 m/s; it drove on, the light turned red 0.25 s later, and braking at 6 m/s^2
    then it crossed at 3.8 m/s (Town01 seed-5000 route 10)."""
    for light in lights:
        if light.distance <= 0.0 or not np.all(np.isfinite(light.stop_line)):
            continue
        if light.state is LightState.GREEN or light.state is LightState.OFF:
            break
        decel = (commit_decel if commit_decel is not None and committed == light.tls_id
                 else yellow_decel)
        if light.state is LightState.YELLOW and v0**2 > 2 * decel * light.distance:
            break  # too close to stop comfortably: yellow lets us pass
        line_s, _ = path.local_coordinates(light.stop_line[:2], s_hint=s0,
                                 window=light.distance + STOP_LINE_WINDOW_M)
        left, right = light_walls(path, s0, line_s, light.stop_line, half_width, ego_xy)
        tl = np.array([1.0, *light.stop_line, left, right])
        return LightStop(tl=tl, line_s=line_s, tls_id=light.tls_id,
                         yellow=light.state is LightState.YELLOW)
    return None


def queue_light_line(lights: Iterable[TrafficLight], path: ReferencePath, s0: float
                     ) -> float | None:
    """Path position of the first working light's stop line ahead, whatever its colour
    (``None``: none): the cars standing in the ego's lane before it are its queue, waiting for
    it or, just after green, starting up one after another; not cars to pass."""
    for light in lights:
        if light.distance <= 0.0 or not np.all(np.isfinite(light.stop_line)):
            continue
        if light.state is LightState.OFF:
            return None
        line_s, _ = path.local_coordinates(light.stop_line[:2], s_hint=s0,
                                           window=light.distance + STOP_LINE_WINDOW_M)
        return line_s
    return None


def light_walls(path: ReferencePath, s0: float, line_s: float, stop_line: np.ndarray,
                half_width: float, ego_xy: np.ndarray | None = None) -> tuple[float, float]:
    """F_TL's lateral walls (eq. 23's d_yl, d_yr), as the offsets ``(left, right)`` [m] from the
    centre of a stop line at path position ``line_s`` [m], seen from ``s0`` [m]: the lane's
    ``half_width`` [m] each side of the path from the ego to the line.

    The walls are straight lines along the line's approach direction, through the whole plane.
    On a straight approach the path runs along the line's centre and they span the lane, as in
    the paper. When the light stands after a turn, or across a lane change, the path crosses
    them: spanning only the line's lane, they put the ego metres outside, in their
    tangent-continued region, where F_TL is worth millions and pushes it on at full throttle,
    blind to the car it follows through the turn. So they are moved out to enclose the whole
    way to the line, and close in as the ego comes onto its approach (continuously: a wall
    that jumped in would yank the ego across its lane). They enclose the ego itself too
    (``ego_xy``): a lane beside the path's, where it passed a car, is as far outside (Town03:
    on the next lane before a red light, F_TL pushed the ego back across and over the line).
    """
    s = np.linspace(s0, max(line_s, s0), STOP_LINE_SAMPLES)
    xy = np.atleast_2d(path.position(s))
    if ego_xy is not None:
        xy = np.vstack([xy, np.asarray(ego_xy, dtype=float)[:2]])
    px, py, phi = (float(v) for v in stop_line)
    lateral = -(xy[:, 0] - px) * np.sin(phi) + (xy[:, 1] - py) * np.cos(phi)
    return (max(float(np.max(lateral)), 0.0) + half_width,
            min(float(np.min(lateral)), 0.0) - half_width)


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
