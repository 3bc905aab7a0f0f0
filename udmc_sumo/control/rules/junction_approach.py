"""Junction approach lane lock: no lane change in the last metres before a junction that bends.

Not in the paper, whose lane lines are the map's markings (F_CR for broken ones, eq. 16). The
lock before a turn (``maps.lane_lines``, as the paper locks the turning lane) goes by SUMO's
direction of the connection, and netconvert calls a bend of 50 degrees on CARLA's maps straight
on (``s``). Before such a bend on Town10HD the ego, starting behind a slow car, swerved into
the next lane to pass it 8 m before the junction and, following the bend, came back across the
car's nose inside it. Within ``distance`` before the entry of a junction where the path's
heading turns by ``min_bend`` or more, while the path changes no lane up to it (a lane change
the route needs is never locked) and the ego is still in the path's lane, crossable lines
become non-crossable (F_NR instead of F_CR). Straight through a junction the ego may still pass
a car standing in it (Town03's Multi-lane ACC).

Behind a leader that moves, every junction is locked, bend or not: passing a car that is
about to enter the junction itself means cutting back in front of it there. On Town03 the ego
swerved out past a leader braking for the roundabout and, back in, rear-ended it at the entry;
on Town10HD it did the same to a car creeping in a queue before a short straight link.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from udmc_sumo.angles import wrap_angle
from udmc_sumo.checks import check_positive
from udmc_sumo.maps.lane_lines import LineKind
from udmc_sumo.maps.reference_path import ReferencePath


@dataclass(frozen=True)
class JunctionApproachConfig:
    distance: float = 30.0
    """Lines are locked this far before a junction entry along the path [m] (as far as
    ``LaneLineConfig.turn_lookahead``)."""
    min_bend: float = math.radians(30.0)
    """Junctions where the path's heading turns by less are not locked [rad] ..."""
    moving_leader_speed: float = 0.5
    """... unless the ego follows a leader faster than this [m/s]."""

    def __post_init__(self) -> None:
        check_positive(self, ("distance",), ("min_bend", "moving_leader_speed"))


def lock_approach(path: ReferencePath, s_steps: np.ndarray, kind: np.ndarray, r0: float,
                  half_width: float, config: JunctionApproachConfig,
                  leader_speed: float | None = None) -> np.ndarray:
    """``kind`` ((n, slots) ``LineKind`` values at the path positions ``s_steps``) with the
    crossable lines non-crossable at the steps on a normal lane within ``config.distance``
    before the entry of a junction where the path bends, with no lane change of the path in
    between (short straight junctions on the way do not count); unchanged when the ego (offset
    ``r0`` [m] from the path) is out of the path's lane already, ``|r0| >= half_width`` (the
    Driver passes the lane's half width less the ego's: a wheel over the line is out), so that
    it may come back. Behind a leader moving at ``leader_speed`` [m/s] above
    ``config.moving_leader_speed`` every junction counts as bending."""
    if abs(r0) >= half_width:
        return kind
    moving = leader_speed is not None and leader_speed > config.moving_leader_speed
    min_bend = 0.0 if moving else config.min_bend
    s_first, s_last = float(s_steps[0]), float(s_steps[-1])
    bend = next((a for a, b, _ in path.junction_spans
                 if s_first < a <= s_last + config.distance
                 and abs(wrap_angle(float(path.heading_at(b)) - float(path.heading_at(a))))
                 >= min_bend), None)
    if bend is None or path.changes_lanes_in(s_first, bend):
        return kind
    locked = np.array([bend - config.distance <= s < bend
                       and not path.lane_at(float(s)).is_internal for s in s_steps])
    if not locked.any():
        return kind
    out = kind.copy()
    rows = out[locked]
    rows[rows == int(LineKind.CROSSABLE)] = int(LineKind.NON_CROSSABLE)
    out[locked] = rows
    return out
