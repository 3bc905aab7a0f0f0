"""The ``sig_inter`` network: a signalised four-way crossing with left-turn lanes."""

from __future__ import annotations

from netgen.geometry import inbound_plan
from netgen.roads import Link, Network, Road, driving

SIG_HALF = 12.0  # arms end 12 m from the crossing centre (stop lines)
SIG_ARM = 120.0
SIG_SOLID = 30.0  # last 30 m before the stop line: no lane changes between -1 and -2


def build() -> Network:
    """Signalised four-way crossing centred at the origin.

    Arm k (east/north/west/south) points at the centre.  Incoming lanes: -1 is the
    dedicated left-turn lane (left turn only), -2 goes straight or right; outgoing
    lanes 1/2.  The line between -1 and -2 is broken upstream and solid over the
    last 30 m, which is a lane section of its own (so its own SUMO edge).  Eight
    incoming lanes at 50 km/h exceed netconvert's ``--tls.guess.threshold``
    (250 km/h), so the node becomes a traffic light.
    """
    net = Network("sig_inter")
    jid = "100"
    arms: list[Road] = []
    for k in range(4):
        road = Road(
            f"{k + 1}",
            ("east_arm", "north_arm", "west_arm", "south_arm")[k],
            inbound_plan(90.0 * k, SIG_HALF, SIG_ARM),
            left=[driving(1, "broken", 50.0), driving(2, "solid", 50.0)],
            right=[
                driving(-1, [(0.0, "broken"), (SIG_ARM - SIG_SOLID, "solid")], 50.0),
                driving(-2, "solid", 50.0),
            ],
            center_marks=[(0.0, "solid solid")],
            succ=Link("junction", jid),
            sections=[0.0, SIG_ARM - SIG_SOLID],
        )
        arms.append(net.add(road))
    junction = net.junction(jid, "crossing")
    for k, arm in enumerate(arms):
        left, opposite, right = arms[(k - 1) % 4], arms[(k + 2) % 4], arms[(k + 1) % 4]
        net.connect(junction, arm, -1, left, 1)
        net.connect(junction, arm, -2, opposite, 2)
        net.connect(junction, arm, -2, right, 2)
    return net
