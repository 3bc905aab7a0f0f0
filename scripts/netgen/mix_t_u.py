"""The ``mix_t_u`` network: a T-junction with sidewalks and crosswalks, then a U-turn."""

from __future__ import annotations

import math

from netgen.geometry import PlanView, Pose
from netgen.roads import Link, Network, Road, driving, sidewalk

MIX_SPEED = 30.0  # km/h; below --crossings.guess.speed-threshold (50 km/h) and tls guessing
UTURN_HALF = 6.25  # carriageway reference lines at y = +-6.25 -> U-turn lane radius 8 m
SCURVE_R = 30.0  # radius of the two arcs that open the median on the east arm


def street(rid: str, name: str, plan: PlanView, two_way: bool = True) -> Road:
    """Town street: one lane each way (broken centre, solid kerb lines) with 2 m
    sidewalks, or (``two_way=False``) a one-way carriageway: lane -1 plus its
    sidewalk, the reference line being the median kerb (solid)."""
    right = [driving(-1, "solid", MIX_SPEED), sidewalk(-2)]
    if not two_way:
        return Road(rid, name, plan, right=right, center_marks=[(0.0, "solid")])
    left = [driving(1, "solid", MIX_SPEED), sidewalk(2)]
    return Road(rid, name, plan, left=left, right=right, center_marks=[(0.0, "broken")])


def chain(first: Road, second: Road) -> None:
    """Link the end of ``first`` directly to the start of ``second`` (no junction);
    both must be one-way roads with the same right lanes."""
    first.succ = Link("road", second.id, "start")
    second.pred = Link("road", first.id, "end")
    for lane_a, lane_b in zip(first.right, second.right, strict=True):
        lane_a.succ, lane_b.pred = lane_b.id, lane_a.id


def build() -> Network:
    """T-junction with sidewalks and three crosswalks, followed by a U-turn.

    West road 1 (x = 0..100 on y = 0) and the east arm (x = 120..170) form the top
    bar of the T; the stem road 3 leaves northwards from x = 110.  The east arm is a
    divided road: one-way roads 2 (eastbound, south) and 4 (westbound, north) leave
    the T side by side, an S-curve opens a 12.5 m median, and the U-turn road 5 (a
    half circle, lane centre radius 8 m) joins their ends.

    Why this shape: the U-turn is an ordinary road, chained to roads 2 and 4
    without a junction, so SUMO keeps its geometry (netconvert re-shapes junction
    paths itself and would make a 1.75 m turn on an undivided road).  And
    netconvert's --crossings.guess builds crosswalks at a node whenever, walking
    round it, the vehicle lanes form two or more separate runs between sidewalks
    (a loop hung on the end of a two-way road with sidewalks gets crosswalks at its
    neck).  Round a chain node of two one-way roads all vehicle lanes form a single
    run, as at a dead end, so the only crosswalks are the three at the T-junction.
    """
    net = Network("mix_t_u")
    west = net.add(street("1", "west", PlanView(Pose(0.0, 0.0, 0.0)).line(100.0)))
    stem = net.add(street("3", "stem", PlanView(Pose(110.0, 10.0, math.pi / 2)).line(100.0)))
    west.succ = Link("junction", "100")
    stem.pred = Link("junction", "100")

    # S-curve: right arc then left arc of equal angle shifts the carriageway by
    # 2 R (1 - cos a) = UTURN_HALF; a 10 m straight first keeps the crosswalk square.
    bend = math.degrees(math.acos(1.0 - UTURN_HALF / (2.0 * SCURVE_R)))
    straight_end = 50.0 - 10.0 - 2.0 * SCURVE_R * math.sin(math.radians(bend))
    east_plan = PlanView(Pose(120.0, 0.0, 0.0)).line(10.0)
    east_plan.arc(SCURVE_R, -bend).arc(SCURVE_R, bend).line(straight_end)
    uturn_plan = PlanView(east_plan.end).arc(UTURN_HALF, 180.0)
    back_plan = PlanView(uturn_plan.end).line(straight_end)
    back_plan.arc(SCURVE_R, bend).arc(SCURVE_R, -bend).line(10.0)
    eastbound = net.add(street("2", "east_eastbound", east_plan, two_way=False))
    uturn = net.add(street("5", "uturn", uturn_plan, two_way=False))
    westbound = net.add(street("4", "east_westbound", back_plan, two_way=False))
    chain(eastbound, uturn)
    chain(uturn, westbound)
    eastbound.pred, westbound.succ = Link("junction", "100"), Link("junction", "100")
    end = westbound.plan.end
    if math.hypot(end.x - 120.0, end.y) > 1e-6:
        raise AssertionError("westbound carriageway must end at the T-junction")

    t_junction = net.junction("100", "t_junction")
    for inc, in_lane, out, out_lane in (
        (west, -1, eastbound, -1),  # straight east
        (west, -1, stem, -1),  # left into the stem
        (westbound, -1, west, 1),  # straight west
        (westbound, -1, stem, -1),  # right into the stem
        (stem, 1, west, 1),  # right out of the stem
        (stem, 1, eastbound, -1),  # left out of the stem
    ):
        net.connect(t_junction, inc, in_lane, out, out_lane, speed_kmh=MIX_SPEED)
    return net
