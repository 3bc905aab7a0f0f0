"""Line relief: a non-crossable line the ego's centre is already beyond no longer throws it back.

Not in the paper. F_NR (eq. 15) keeps the ego inside its lines, and here (``potentials.lanes``)
it keeps rising past a crossed line, so that a car that drifted out is pushed back. But the ego
can be beyond a line of its path without having crossed it: a lane change held back by the
lane-change gate left it a lane off its path where the path enters a junction, and the
junction's virtual lines (VPF, eqs. 24-25) lie around the path, not around the ego; or it had
passed a car over a broken line that then turned solid. The push back was then 1e7 to 5e7,
against 1e3 for the vehicle fields: full lock and full throttle, across the lane it was in,
into the car beside it or the one standing at the turn (Town04 seed-1500 route 10, Town10HD
routes 20 and 24).

So at each step, a non-crossable line that lies between the path and the ego's centre (the ego
is on its far side) is relieved for the whole horizon: a virtual line moves out to
``clearance`` beyond the ego's side, a painted line between two lanes becomes crossable (F_CR,
eq. 16). The tracking term still brings the ego back to its path, at a cost the other fields can
outweigh; the outermost line on each side (the road's edge or the opposing boundary) is never
relieved: beyond it the ego is off the road or against the traffic, and must come back.

Below ``body_speed`` the body counts too (``relieve_for_body``). Stopped mid-change at 37 to
38 deg to its lane (for a red light, a queue), the ego had a wheel at a line; driving on
moves that wheel further out whatever the steering, so F_NR and the wheel field held it there,
standing, for the rest of the run (Town10HD seed-2500 route 20, Town03 seed-1500 route 17:
the front wheel 8 cm inside the line, where the wheel field is 1.6e4 a step). So every
non-crossable line the centre or a wheel is over or within ``body_clearance`` of, the road's
edge included, stands that far beyond the outermost of them for the horizon: the ego can
straighten up, and the wall follows it in step by step as it does.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from udmc_sumo.checks import check_positive
from udmc_sumo.vehicle import VehicleParams

NON_CROSSABLE, CROSSABLE = 2, 1


@dataclass(frozen=True)
class LineReliefConfig:
    clearance: float = 0.3
    """A relieved virtual line sits this far beyond the ego's side [m]."""
    body_speed: float = 2.0
    """Below this speed, lines under the ego's wheels are relieved too [m/s] (0: never)."""
    body_clearance: float = 0.5
    """... to this far beyond the wheels [m]: the wheel field's range (``WheelNrConfig``), so
    the wall does not push where it stands (at 0.3 m the ego moved 0.5 m and stood again)."""

    def __post_init__(self) -> None:
        check_positive(self, (), ("clearance", "body_speed", "body_clearance"))


def relieve_lines(offset: np.ndarray, kind: np.ndarray, virtual: np.ndarray, r0: float,
                  half_width: float, config: LineReliefConfig
                  ) -> tuple[np.ndarray, np.ndarray, int]:
    """``(offset, kind)`` of the horizon's lines (``(n, slots)``, in the reference points'
    frames, left positive) with the lines the ego's centre, ``r0`` [m] left of the path, is
    beyond relieved; ``virtual`` (n,) marks the steps whose lines are the VPF's; ``half_width``
    is the ego's [m]. The third value counts the relieved lines."""
    offset, kind = offset.copy(), kind.copy()
    relieved = 0
    for i in range(len(offset)):
        present = kind[i] > 0
        if not present.any():
            continue
        outer_left, outer_right = offset[i][present].max(), offset[i][present].min()
        for j in range(offset.shape[1]):
            o = offset[i, j]
            if kind[i, j] != NON_CROSSABLE:
                continue
            beyond_left = 0.0 < o < r0
            beyond_right = r0 < o < 0.0
            if not (beyond_left or beyond_right):
                continue
            if virtual[i]:
                side = 1.0 if beyond_left else -1.0
                offset[i, j] = r0 + side * (half_width + config.clearance)
            elif o not in (outer_left, outer_right):
                kind[i, j] = CROSSABLE
            else:
                continue
            relieved += 1
    return offset, kind, relieved


def relieve_for_body(offset: np.ndarray, kind: np.ndarray, r0: float, dpsi: float,
                     vehicle: VehicleParams, config: LineReliefConfig) -> np.ndarray:
    """``offset`` (``(n, slots)``, left positive, in the reference points' frames) with each
    non-crossable line that the ego's centre (``r0`` [m] left of the path) or one of its four
    wheels is over, or nearer than ``body_clearance``, moved out to ``body_clearance`` beyond
    the outermost of them on its side;
    ``dpsi`` is the ego's heading less the path's [rad] (the module's last paragraph)."""
    lon = np.array([vehicle.lf, vehicle.lf, -vehicle.lr, -vehicle.lr])
    lat = 0.5 * vehicle.width * np.array([1.0, -1.0, 1.0, -1.0])
    points = np.append(r0 + lon * math.sin(dpsi) + lat * math.cos(dpsi), r0)
    left, right = float(points.max()), float(points.min())
    out = offset.copy()
    nr = kind == NON_CROSSABLE
    gap = config.body_clearance
    over_left = nr & (out > 0.0) & (out < left + gap)
    over_right = nr & (out < 0.0) & (out > right - gap)
    out[over_left] = left + gap
    out[over_right] = right - gap
    return out
