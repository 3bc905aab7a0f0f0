"""The ``ml_acc`` network: a multi-lane road ending at a T-section."""

from __future__ import annotations

import math

from netgen.geometry import PlanView, Pose
from netgen.roads import Link, Network, two_way_road


def build() -> Network:
    """Two lanes each way, 400 m long, ending at a T-section with a north-south road.

    Main road 1 runs along +x from (0, 0) to (400, 0): lanes -1/-2 eastbound
    (y = -1.75 / -5.25), 1/2 westbound.  The crossing road has one lane each way,
    centred on x = 412; its arms end 12 m from the main road axis so that the
    turning paths get radii of 8.5-12 m.
    """
    net = Network("ml_acc")
    jid = "100"
    main = net.add(
        two_way_road("1", "main", PlanView(Pose(0.0, 0.0, 0.0)).line(400.0), 2, "solid solid", 60.0)
    )
    main.succ = Link("junction", jid)
    south = net.add(
        two_way_road(
            "2",
            "south_arm",
            PlanView(Pose(412.0, -112.0, math.pi / 2)).line(100.0),
            1,
            "broken",
            50.0,
        )
    )
    south.succ = Link("junction", jid)
    north = net.add(
        two_way_road(
            "3",
            "north_arm",
            PlanView(Pose(412.0, 12.0, math.pi / 2)).line(100.0),
            1,
            "broken",
            50.0,
        )
    )
    north.pred = Link("junction", jid)

    junction = net.junction(jid, "t_section")
    net.connect(junction, main, -1, north, -1)  # left turn from the left lane
    net.connect(junction, main, -2, south, 1)  # right turn from the right lane
    net.connect(junction, south, -1, north, -1)  # straight on
    net.connect(junction, south, -1, main, 1)  # left into the main road
    net.connect(junction, north, 1, south, 1)  # straight on
    net.connect(junction, north, 1, main, 2)  # right into the main road's outer lane
    return net
