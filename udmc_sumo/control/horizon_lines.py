"""The lane lines of every horizon step (real markings and the VPF's virtual lines), computed at
a few steps and interpolated between them."""

from __future__ import annotations

import numpy as np

from udmc_sumo.maps.lane_lines import LaneLineConfig, LaneLines, lane_lines
from udmc_sumo.maps.network import RoadNetwork
from udmc_sumo.maps.reference_path import ReferencePath


def horizon_lane_lines(path: ReferencePath, network: RoadNetwork, s_steps: np.ndarray,
                       slots: int, config: LaneLineConfig | None = None) -> LaneLines:
    """Lane lines at the path positions ``s_steps`` [m], computed at the horizon's first,
    middle and last point and where the path moves onto another lane.

    Lines change slowly along one lane, so in between offsets are interpolated (a third of
    the cost of all ten points); across a change of lane they may jump, so a point takes the
    lines of the nearest sample on its own lane.
    """
    n = len(s_steps)
    idx = {0, n // 2, n - 1}
    if not path.on_one_lane(float(s_steps[0]), float(s_steps[-1])):
        lanes = [path.road_lane_at(float(s)) for s in s_steps]
        for k in range(1, n):
            if lanes[k] is not lanes[k - 1]:
                idx |= {k - 1, k}
    idx_arr = np.array(sorted(idx))
    few = lane_lines(path, network, s_steps[idx_arr], slots=slots, config=config)
    if len(idx_arr) == n:
        return few
    k = np.arange(n)
    j = np.searchsorted(idx_arr, k)  # the first and last point are samples: j is in range
    exact = idx_arr[j] == k
    # Elsewhere: samples on both sides, on this lane (a lane's run begins and ends with one).
    a = np.where(exact, j, j - 1)
    w = np.where(exact, 0.0, (k - idx_arr[a]) / np.where(exact, 1, idx_arr[j] - idx_arr[a]))
    pick = np.where(exact, j, np.where(w < 0.5, a, j))
    same = np.all(few.kind[a] == few.kind[j], axis=1) & (few.virtual[a] == few.virtual[j])
    blend = (1 - w)[:, None] * few.offset[a] + w[:, None] * few.offset[j]
    offset = np.where((same & ~exact)[:, None], blend, few.offset[pick])
    return LaneLines(offset=offset, kind=few.kind[pick], lane_width=few.lane_width[pick],
                     own_left=few.own_left[pick], own_right=few.own_right[pick],
                     virtual=few.virtual[pick], turn=few.turn[pick])
