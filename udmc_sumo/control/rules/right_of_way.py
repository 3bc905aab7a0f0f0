"""Right of way at junctions: when the ego, on a link that must yield, lets a foe go first.

Not in the paper. There the vehicle fields and the predictor alone keep the ego off crossing
traffic, but a 0.5 s horizon sees a car coming at 11 m/s only 6 m before it arrives: turning
left across oncoming traffic after a long red, the ego drove into it. A planner needs the rule
of the road, and the map has it: SUMO's junction logic names, for every link, the links it must
yield to (the ``response`` bits of the junction's ``request``, ``sumolib``'s ``Node.forbids``):
at a permissive left turn the oncoming straight traffic, at a roundabout entry the ring.

Before such a junction the ego estimates when each foe reaches it (distance along the foe's
lanes over its speed) and when the ego itself would have crossed it (accelerating to the
junction's curve speed). A foe that arrives before the ego has cleared the junction plus
``gap_s`` makes the ego stop at the junction entry; the Driver turns that into the TL field and
a reference stop, as for a red light. Once the ego cannot stop before the entry with
``max_decel`` it is committed and goes on; once it waits, only when it cannot stop with
``hold_decel`` (the wait is not let go because the ego rolled on towards it).

Which foes are coming: none whose signal is red (every link's light state is in the
Observation), nor one braking to a stop before the junction. A moving foe arrives at its speed.
A standing one is about to start (its light just turned green, the car ahead of it just left)
and arrives as if accelerating at ``foe_accel``, unless the ego's link has priority over it too
(SUMO lets two links yield to each other, and decides by who came first), or it has stood for
``standing_patience_s``: then it waits for the ego or for something else, and waiting for it in
turn would be a deadlock.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterable, Mapping
from dataclasses import dataclass

import numpy as np

from udmc_sumo.checks import check_positive
from udmc_sumo.maps.network import RoadNetwork
from udmc_sumo.maps.reference_path import ReferencePath
from udmc_sumo.observation import Agent, LightState, TrafficLight

_IN_JUNCTION = -1.0
"""``FoeLane.offset`` of a foe's junction lane: its vehicles are crossing."""


@dataclass(frozen=True)
class RightOfWayConfig:
    """When the ego waits at a junction for a foe with priority (``UdmcConfig.rules``)."""

    gap_s: float = 2.0
    """A foe must arrive this long after the ego has cleared the junction [s]."""
    accel: float = 1.5
    """The ego's acceleration when estimating its crossing time [m/s^2]."""
    a_lat_max: float = 2.0
    """Lateral acceleration that sets the ego's speed through the junction [m/s^2]."""
    upstream_m: float = 120.0
    """Foes are watched this far back along their lanes from the junction [m]."""
    min_speed: float = 1.0
    """Slower foes count as standing [m/s]."""
    foe_accel: float = 2.6
    """A standing foe's acceleration when it starts (SUMO's default car) [m/s^2]."""
    max_decel: float = 4.0
    """The ego starts to yield only while it can stop before the entry with this [m/s^2]."""
    hold_decel: float = 7.0
    """Once it waits at an entry, it lets the wait go as committed only when it cannot stop
    before the entry even with this [m/s^2]: the TL field brakes softly, and an ego that
    rolled on towards the entry was let go by ``max_decel``'s test in front of the very foe it
    waited for (Town01 seed-3500 route 7: at 5.2 m/s, 3 m before the entry, into a car at
    11.5 m/s)."""
    decide_margin_m: float = 15.0
    """The ego starts deciding this far before its stopping distance at ``max_decel`` / 2."""
    standing_patience_s: float = 4.0
    """A foe with priority that has stood this long on green is not about to start: it waits
    for something, perhaps for the ego, and waiting for it in turn would never end [s]."""

    def __post_init__(self) -> None:
        check_positive(self, ("gap_s", "accel", "a_lat_max", "upstream_m", "max_decel",
                              "hold_decel", "foe_accel", "standing_patience_s"),
                       ("min_speed", "decide_margin_m"))


@dataclass(frozen=True)
class FoeLane:
    """A lane whose vehicles are on their way to a link that has priority over the ego's."""

    offset: float
    """Distance from the lane's end to the junction along the foe's way [m] (0 for the lane
    into the junction), ``_IN_JUNCTION`` for the foe's junction lane."""
    links: tuple[tuple[str, int], ...]
    """(traffic light id, link index) of its links there; ``("", -1)`` for an unsignalled one."""
    strict: bool
    """The ego's link does not have priority over any of them in turn."""


@dataclass(frozen=True)
class YieldPoint:
    """A junction on the path where the ego's link must yield to others."""

    entry_s: float
    """Path position of the junction entry (where the ego waits) [m]."""
    exit_s: float
    v_cross: float
    """Speed the ego can take through the junction (curve limit) [m/s]."""
    foe_lanes: Mapping[str, FoeLane]
    node_id: str


def yield_points(path: ReferencePath, network: RoadNetwork,
                 config: RightOfWayConfig = RightOfWayConfig()) -> tuple[YieldPoint, ...]:
    """Every junction on ``path`` where SUMO's logic makes the ego's link yield to another."""
    own_lanes = {w.lane.id for w in path.waypoints}
    out = []
    for k, (entry, exit_s, _) in enumerate(path.junction_spans):
        approach, inside = path.junction_lanes(k)
        if approach is None or not inside:
            continue
        conn = network.connection_via(approach.id, inside[0].id)
        if conn is None or not conn.junction_id:
            continue
        foes: dict[str, FoeLane] = {}
        for foe in network.yields_to(conn):
            link = (foe.tls_id, foe.link_index)
            strict = conn not in network.yields_to(foe)
            lanes = _upstream(network, foe.from_lane, config.upstream_m)
            if foe.via_lane:
                lanes[foe.via_lane] = _IN_JUNCTION
            for lane_id, offset in lanes.items():
                old = foes.get(lane_id)
                foes[lane_id] = FoeLane(
                    offset=offset if old is None else min(old.offset, offset),
                    links=(link,) if old is None else tuple(sorted({*old.links, link})),
                    strict=strict and (old is None or old.strict))
        for own in own_lanes:
            foes.pop(own, None)  # merging into the ego's way: those are leaders, not foes
        if not foes:
            continue
        s = np.linspace(entry, exit_s, 12)
        kappa = float(np.max(np.abs(np.asarray(path.curvature(s)))))
        v_cross = math.sqrt(config.a_lat_max / kappa) if kappa > 1e-6 else math.inf
        out.append(YieldPoint(entry_s=entry, exit_s=exit_s, v_cross=v_cross, foe_lanes=foes,
                              node_id=conn.junction_id))
    return tuple(out)


def _upstream(network: RoadNetwork, lane_id: str, budget: float) -> dict[str, float]:
    """The lane and the lanes leading into it, back to ``budget`` metres from the junction,
    each with the distance from its end to the junction [m]."""
    out: dict[str, float] = {}
    stack = [(lane_id, 0.0)]
    while stack:
        lid, off = stack.pop()
        if lid in out and out[lid] <= off:
            continue
        out[lid] = off
        further = off + network.lane(lid).length
        if further < budget:
            stack.extend((inc, further) for inc in network.incoming_lanes(lid))
    return out


def crossing_time(distance: float, v0: float, v_max: float, accel: float) -> float:
    """Time to drive ``distance`` from speed ``v0``, accelerating at ``accel`` up to ``v_max``
    (going on at ``v0`` if already faster) [s]."""
    if distance <= 0:
        return 0.0
    if v0 >= v_max:
        return distance / max(v0, 1e-6)
    t1 = (v_max - v0) / accel
    d1 = 0.5 * (v0 + v_max) * t1
    if distance <= d1:
        return (-v0 + math.sqrt(v0 * v0 + 2.0 * accel * distance)) / accel
    return t1 + (distance - d1) / v_max


def must_yield(points: Iterable[YieldPoint], vehicles: Iterable[Agent],
               lights: Iterable[TrafficLight], network: RoadNetwork, s0: float, v0: float,
               half_length: float, target_speed: float,
               config: RightOfWayConfig = RightOfWayConfig(), *, stop_margin: float = 0.0,
               standing_for: Callable[[str], float] = lambda agent_id: 0.0,
               holding: float | None = None) -> YieldPoint | None:
    """The junction the ego must wait at now, if any (only the next one ahead is judged).

    ``stop_margin``: the ego would stop its front this far before the entry [m];
    ``standing_for(agent_id)``: how long that vehicle has stood [s]; ``holding``: the entry
    [m] the ego was told to wait at in the step before, whose commitment test uses
    ``hold_decel``.
    """
    front = s0 + half_length
    nxt = next((p for p in points if p.entry_s > front), None)
    if nxt is None:
        return None
    dist = nxt.entry_s - front
    if dist > v0 * v0 / config.max_decel + config.decide_margin_m:
        return None  # too far to decide yet
    decel = config.hold_decel if holding == nxt.entry_s else config.max_decel
    if v0 * v0 > 2.0 * decel * max(dist - stop_margin, 0.0):
        # Committed: it cannot stop where it would wait (the light turned green just before
        # the line, say). Braking anyway left it across the entry, steered off its lane.
        return None
    clear = crossing_time(nxt.exit_s - s0 + half_length, v0, min(target_speed, nxt.v_cross),
                          config.accel)
    signals = {light.tls_id: light.link_states for light in lights}
    for a in vehicles:
        foe = nxt.foe_lanes.get(a.lane_id)
        if foe is None or not _live(foe, signals):
            continue
        moving = a.speed >= config.min_speed
        if foe.offset == _IN_JUNCTION:
            if moving:
                return nxt
            continue
        if not moving and (not foe.strict
                           or standing_for(a.id) >= config.standing_patience_s):
            continue  # waiting for the ego (mutual yield), or for something else
        lane = network.lanes.get(a.lane_id)
        if lane is None:
            continue
        s_a, _ = lane.local_coordinates(a.pose[:2])
        d = max(lane.length - s_a + foe.offset - 0.5 * a.length, 0.0)
        if moving:
            if a.accel < -0.5 and a.speed * a.speed / (-2.0 * a.accel) < d:
                continue  # braking to a stop before the junction
            arrival = d / a.speed
        else:
            arrival = math.sqrt(2.0 * d / config.foe_accel)
        if arrival < clear + config.gap_s:
            return nxt
    return None


def _live(foe: FoeLane, signals: Mapping[str, tuple[LightState, ...]]) -> bool:
    """May a vehicle on this lane enter the junction now (not every one of its links red)?"""
    for tls, index in foe.links:
        states = signals.get(tls, ()) if tls else ()
        if not tls or not 0 <= index < len(states) or states[index] is not LightState.RED:
            return True
    return False


class JunctionYield:
    """The Driver's side of the rule: the yield points of its path, and how long each vehicle
    has been standing (``standing_patience_s`` reads it)."""

    def __init__(self, path: ReferencePath, network: RoadNetwork,
                 config: RightOfWayConfig) -> None:
        self.config, self.network = config, network
        self.points = yield_points(path, network, config)
        self._standing_since: dict[str, float] = {}
        self._waiting_at: float | None = None

    def wait_at(self, time_s: float, vehicles: tuple[Agent, ...], lights: Iterable[TrafficLight],
                s0: float, v0: float, half_length: float, target_speed: float,
                stop_margin: float) -> float | None:
        """Path position of the junction entry the ego must wait at now (``must_yield``), or
        ``None``; ``time_s`` is the Observation's time [s]."""
        if not self.points:
            return None
        cfg, standing = self.config, self._standing_since
        for gone in set(standing) - {a.id for a in vehicles if a.speed < cfg.min_speed}:
            del standing[gone]
        for a in vehicles:
            if a.speed < cfg.min_speed:
                standing.setdefault(a.id, time_s)
        point = must_yield(self.points, vehicles, lights, self.network, s0, v0, half_length,
                           target_speed, cfg, stop_margin=stop_margin,
                           standing_for=lambda i: time_s - standing.get(i, time_s),
                           holding=self._waiting_at)
        self._waiting_at = None if point is None else point.entry_s
        return self._waiting_at
