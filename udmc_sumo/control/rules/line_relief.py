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
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from udmc_sumo.checks import check_positive

NON_CROSSABLE, CROSSABLE = 2, 1


@dataclass(frozen=True)
class LineReliefConfig:
    clearance: float = 0.3
    """A relieved virtual line sits this far beyond the ego's side [m]."""

    def __post_init__(self) -> None:
        check_positive(self, (), ("clearance",))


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
