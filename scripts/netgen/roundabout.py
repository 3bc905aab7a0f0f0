"""The ``roundabout`` network: a two-lane roundabout with four arms."""

from __future__ import annotations

import math

from netgen.geometry import PlanView, Pose, inbound_plan, polar, wrap
from netgen.roads import Link, Network, Road, driving, two_way_road

RING_INNER = 21.5  # ring reference line = inner ring edge; lane centres 23.25 / 26.75 m
RING_HALF_GAP = 30.0  # each arm junction spans +-30 deg of the ring
ARM_END = 40.0  # arms stop 40 m from the centre (room for the entry/exit curves)
ARM_LEN = 130.0


def build() -> Network:
    """Two-lane roundabout (counter-clockwise) centred at the origin with four arms.

    Ring road k (k = 0..3) runs counter-clockwise from arm k to arm k+1 (arms at
    0/90/180/270 deg = east/north/west/south).  Its reference line is the inner ring
    edge, so its right lanes -1 (inner) and -2 (outer) lie outside it, centreline of
    the ring carriageway at r = 25 m.  Each arm k is a straight two-way road pointing
    at the centre: lanes -1/-2 inbound, 1/2 outbound.  Junction 10k joins ring k-1,
    ring k and arm k: ring through, entry (arm -> ring) and exit (ring -> arm) for
    both lanes.
    """
    net = Network("roundabout")
    arms: list[Road] = []
    rings: list[Road] = []
    for k in range(4):
        phi = 90.0 * k
        arm = two_way_road(
            f"{k + 1}", f"arm_{k}", inbound_plan(phi, ARM_END, ARM_LEN), 2, "solid solid", 50.0
        )
        arm.succ = Link("junction", f"{10 * (k + 1)}")
        arms.append(net.add(arm))
    for k in range(4):
        start = 90.0 * k + RING_HALF_GAP
        x, y = polar(RING_INNER, start)
        plan = PlanView(Pose(x, y, wrap(math.radians(start + 90.0)))).arc(
            RING_INNER, 90.0 - 2 * RING_HALF_GAP
        )
        ring = Road(
            f"{k + 5}",
            f"ring_{k}",
            plan,
            right=[driving(-1, "broken", 30.0), driving(-2, "solid", 30.0)],
            center_marks=[(0.0, "solid")],
            pred=Link("junction", f"{10 * (k + 1)}"),
            succ=Link("junction", f"{10 * ((k + 1) % 4 + 1)}"),
        )
        rings.append(net.add(ring))
    for k in range(4):
        junction = net.junction(f"{10 * (k + 1)}", f"ring_arm_{k}")
        ring_in, ring_out, arm = rings[k - 1], rings[k], arms[k]
        for lane in (-1, -2):
            net.connect(junction, ring_in, lane, ring_out, lane)  # stay on the ring
        for lane in (-1, -2):
            net.connect(junction, ring_in, lane, arm, -lane)  # leave the ring
        for lane in (-1, -2):
            net.connect(junction, arm, lane, ring_out, lane)  # enter the ring
    return net
