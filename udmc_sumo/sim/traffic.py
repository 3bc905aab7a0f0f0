"""Everything that is not the ego: scripted and random vehicles, pedestrians (the random ones
in ``sim.pedestrians``), light programs.

All randomness comes from one ``numpy.random.Generator`` seeded by the episode, and SUMO itself is
seeded with the same number, so a scenario plus a seed fully determines an episode. Where the
scripted vehicles and pedestrians go is planned on the network alone (``plan_agents``), so a bad
point is a scenario error before SUMO starts.
"""

from __future__ import annotations

import itertools
import logging
import math
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from udmc_sumo.scenario import LightProgram, Scenario
from udmc_sumo.sim.ego import EGO_ID, EGO_TYPE
from udmc_sumo.sim.footprint import SPAWN_GAP, Footprint
from udmc_sumo.sim.pedestrians import PlacedPedestrian, spawn_pedestrians

if TYPE_CHECKING:
    from udmc_sumo.maps.lane import Lane
    from udmc_sumo.maps.network import RoadNetwork
    from udmc_sumo.maps.routing import Route
    from udmc_sumo.sim.session import SumoSession

log = logging.getLogger(__name__)

_SPAWN_SPACING = 12.0  # [m] between random vehicles on one lane, so insertion is never blocked
_MIN_TRIP = 60.0  # [m] random vehicles drive at least this far
_TYPE = "DEFAULT_VEHTYPE"  # random vehicles; scripted ones copy it


@dataclass(frozen=True)
class LightPlan:
    """A traffic-light program as applied: what the ego's signal shows when."""

    tls_id: str
    ego_links: tuple[int, ...]
    phases: tuple[tuple[str, float], ...]
    """(SUMO state string, duration [s])"""


@dataclass(frozen=True)
class AgentPlans:
    """Where each scripted agent goes, in the scenario's order."""

    vehicle_routes: tuple[Route, ...]
    pedestrian_ends: tuple[tuple[tuple[Lane, float], tuple[Lane, float]], ...]
    """((start lane, position), (goal lane, position)) on sidewalks"""


def plan_agents(scenario: Scenario, network: RoadNetwork) -> AgentPlans:
    """Routes of the scripted vehicles and sidewalk ends of the pedestrians, or a ScenarioError
    (also for a light program naming a signal the network does not have)."""
    routes = []
    for i, spec in enumerate(scenario.vehicles):
        try:
            routes.append(network.route((spec.start.x, spec.start.y), (spec.goal.x, spec.goal.y),
                                        start_heading=spec.start_heading))
        except ValueError as exc:
            raise scenario.error(f"vehicles[{i}]", str(exc)) from None
    ends = []
    for i, ped in enumerate(scenario.pedestrians):
        field = f"pedestrians[{i}]"
        ends.append((_walk_lane(scenario, network, ped.start.x, ped.start.y, f"{field}.start"),
                     _walk_lane(scenario, network, ped.goal.x, ped.goal.y, f"{field}.goal")))
    _check_light_junctions(scenario, network)
    return AgentPlans(vehicle_routes=tuple(routes), pedestrian_ends=tuple(ends))


def _check_light_junctions(scenario: Scenario, network: RoadNetwork) -> None:
    """Every signal a light program names exists; the rest is checked on SUMO's own program."""
    known = sorted(t.getID() for t in network.sumolib_net.getTrafficLights())
    for i, program in enumerate(scenario.lights):
        if program.junction not in ("ego", "route", "all", *known):
            raise scenario.error(f"lights[{i}].junction", f"no traffic light "
                                 f"'{program.junction}' (known: {', '.join(known) or 'none'})")


def _walk_lane(scenario: Scenario, network: RoadNetwork, x: float, y: float,
               field: str) -> tuple[Lane, float]:
    matches = [m for m in network.locate((x, y), vclass="pedestrian", max_dist=3.0)
               if not m.lane.is_internal]
    if not matches:
        raise scenario.error(field, f"({x:.1f}, {y:.1f}) is not on a sidewalk")
    return matches[0].lane, float(min(max(matches[0].s, 0.1), matches[0].lane.length - 0.1))


class Traffic:
    def __init__(self, session: SumoSession, network: RoadNetwork, scenario: Scenario,
                 ego_route: Route, seed: int, agents: AgentPlans | None = None) -> None:
        self.session, self.network, self.scenario = session, network, scenario
        self.ego_route = ego_route
        self.agents = plan_agents(scenario, network) if agents is None else agents
        self.seed = scenario.traffic.seed if scenario.traffic.seed is not None else seed
        self.rng = np.random.default_rng(self.seed)
        self.light_plans: list[LightPlan] = []
        self.placed: list[tuple[str, str, Footprint]] = []
        """(vehicle id, lane id, footprint) of every vehicle present at the start: no vehicle
        is spawned overlapping one of them."""
        self.random_pedestrians: list[PlacedPedestrian] = []

    def _overlapping(self, lane_id: str, footprint: Footprint) -> str | None:
        """The vehicle that ``footprint`` would overlap. On one lane SUMO's own insertion check
        holds a SUMO-driven vehicle back until its place is free; it does not look across
        lanes (roads that overlap near junctions, a rear end beyond the lane's start), nor
        trust the moved ego's place, so those are checked here."""
        return next((vid for vid, lane, f in self.placed
                     if (vid == EGO_ID or lane != lane_id) and f.overlaps(footprint)), None)

    def populate(self) -> None:
        """Add vehicles and pedestrians; they enter with the next simulation step."""
        self._ego_footprint()
        self._scripted_vehicles()
        self._random_vehicles()
        self._pedestrians()
        start = self.scenario.ego.start
        self.random_pedestrians = spawn_pedestrians(
            self.session, self.network, self.scenario.traffic, (start.x, start.y), self.seed,
            [f for _, _, f in self.placed])

    def start_lights(self) -> None:
        """Switch to the scenario's light programs; call at episode time 0."""
        for program in self.scenario.lights:
            for tls_id, links in self._targets(program):
                if program.off:
                    self.session.api.trafficlight.setProgram(tls_id, "off")
                    log.info("light %s switched off", tls_id)
                else:
                    self.light_plans.append(self._apply_light_program(program, tls_id, links))

    # -- vehicles ---------------------------------------------------------------------------
    def _ego_footprint(self) -> None:
        """The ego, when it was added before the traffic (as an episode does)."""
        api = self.session.api
        if EGO_TYPE not in api.vehicletype.getIDList():
            return
        length, route = api.vehicletype.getLength(EGO_TYPE), self.ego_route
        front = min(route.start_s + 0.5 * length, route.start_lane.length)  # as sim.ego inserts
        self.placed.append((EGO_ID, route.start_lane.id, Footprint.behind_front(
            route.start_lane, front, length, api.vehicletype.getWidth(EGO_TYPE))))

    def _scripted_vehicles(self) -> None:
        api = self.session.api
        for i, (spec, route) in enumerate(zip(self.scenario.vehicles, self.agents.vehicle_routes,
                                              strict=True)):
            type_id = f"type_{spec.id}"
            api.vehicletype.copy(_TYPE, type_id)
            if spec.depart <= self.session.config.step_length:
                # Enters together with the ego: a scenario that puts it on another vehicle is
                # wrong, and would start with a collision. Later ones wait for SUMO's own
                # insertion check, which holds them back while their place is taken.
                footprint = Footprint.behind_front(route.start_lane, route.start_s,
                                                   api.vehicletype.getLength(type_id),
                                                   api.vehicletype.getWidth(type_id))
                other = self._overlapping(route.start_lane.id, footprint)
                if other is not None:
                    raise self.scenario.error(
                        f"vehicles[{i}]", f"starts overlapping vehicle '{other}' "
                                          f"(keep {SPAWN_GAP:g} m between them)")
                self.placed.append((spec.id, route.start_lane.id, footprint))
            api.vehicletype.setSpeedFactor(type_id, 1.0)
            api.vehicletype.setSpeedDeviation(type_id, 0.0)
            api.vehicletype.setMaxSpeed(type_id, spec.speed)
            api.route.add(f"route_{spec.id}", list(route.edges))
            api.vehicle.add(
                spec.id, f"route_{spec.id}", typeID=type_id, depart=f"{spec.depart:.2f}",
                departLane=str(route.start_lane.index), departPos=f"{route.start_s:.2f}",
                departSpeed=f"{min(spec.speed, route.start_lane.speed_limit):.2f}",
                arrivalPos=f"{route.goal_s:.2f}",
            )
            if not spec.lane_change:
                api.vehicle.setLaneChangeMode(spec.id, 0)

    def _spawn_candidates(self) -> list[tuple[str, float, float]]:
        """(lane id, position, distance to the ego start) on normal passenger lanes."""
        sx, sy = self.scenario.ego.start.x, self.scenario.ego.start.y
        lo, hi = self.scenario.traffic.spawn_min, self.scenario.traffic.spawn_max
        out = []
        for lane in self.network.lanes.values():
            if lane.is_internal or not lane.allows("passenger") or lane.length < 2 * _SPAWN_SPACING:
                continue
            for s in np.arange(_SPAWN_SPACING / 2, lane.length - 5.0, _SPAWN_SPACING):
                x, y = lane.position(float(s), 0.0)
                d = math.hypot(x - sx, y - sy)
                if lo <= d <= hi:
                    out.append((lane.id, float(s), d))
        return out

    def _random_vehicles(self) -> None:
        count = self.scenario.traffic.count
        if count == 0:
            return
        api = self.session.api
        candidates = self._spawn_candidates()
        net = self.network.sumolib_net
        reachable: dict[str, list[str]] = {}
        size = api.vehicletype.getLength(_TYPE), api.vehicletype.getWidth(_TYPE)
        order = self.rng.permutation(len(candidates))
        placed = 0
        for idx in order:
            if placed == count:
                break
            lane_id, pos, _ = candidates[idx]
            lane = self.network.lanes[lane_id]
            footprint = Footprint.behind_front(lane, pos, *size)
            if self._overlapping(lane_id, footprint) is not None:
                continue  # taken by the ego or another vehicle, also on a lane that crosses
            if lane.edge_id not in reachable:
                # Destinations known to be reachable, so SUMO's router is never asked in vain.
                reached = net.getReachable(net.getEdge(lane.edge_id), vclass="passenger")
                reachable[lane.edge_id] = sorted(e.getID() for e in reached
                                                 if not e.isSpecial() and e.allows("passenger"))
            dests = reachable[lane.edge_id]
            # The route must leave the edge by a link of this very lane: a car spawned in a
            # turning lane with a route straight on waits at the line for a lane change that
            # a solid line forbids, and blocks everyone behind it for good.
            exits = {c.getTo().getID() for c in net.getLane(lane_id).getOutgoing()}
            found = None
            for _attempt in range(8 if dests else 0):
                dest = dests[int(self.rng.integers(len(dests)))]
                found = api.simulation.findRoute(lane.edge_id, dest, vType="DEFAULT_VEHTYPE")
                if (found.edges and found.length >= _MIN_TRIP
                        and (len(found.edges) == 1 or found.edges[1] in exits)):
                    break
                found = None
            if found is None:
                continue
            vid = f"traffic_{placed}"
            api.route.add(f"route_{vid}", list(found.edges))
            api.vehicle.add(vid, f"route_{vid}", depart="now", departLane=str(lane.index),
                            departPos=f"{pos:.2f}", departSpeed="max")
            self.placed.append((vid, lane_id, footprint))
            placed += 1
        if placed < count:
            log.warning("placed %d of %d random vehicles (not enough room %g-%g m from the ego)",
                        placed, count, self.scenario.traffic.spawn_min,
                        self.scenario.traffic.spawn_max)

    # -- pedestrians ------------------------------------------------------------------------
    def _pedestrians(self) -> None:
        api = self.session.api
        for i, (spec, (start, goal)) in enumerate(zip(self.scenario.pedestrians,
                                                      self.agents.pedestrian_ends, strict=True)):
            field = f"pedestrians[{i}]"
            stages = api.simulation.findIntermodalRoute(
                start[0].edge_id, goal[0].edge_id, departPos=start[1], arrivalPos=goal[1])
            walk = [e for st in stages for e in st.edges]
            if not walk:
                raise self.scenario.error(field, "no walking route from start to goal")
            api.person.add(spec.id, start[0].edge_id, start[1], depart=spec.depart)
            api.person.appendWalkingStage(spec.id, walk, goal[1], speed=spec.speed)

    # -- lights -----------------------------------------------------------------------------
    def _apply_light_program(self, program: LightProgram, tls_id: str,
                             ego_links: tuple[int, ...]) -> LightPlan:
        api = self.session.api
        logic = api.trafficlight.getAllProgramLogics(tls_id)[0]
        states = [p.state for p in logic.phases]

        def pick(allowed: str) -> str:
            # Among the program's own (conflict-free) phases, the one where the ego's signal shows
            # `allowed` and the most other streams flow, so crossing traffic stays busy.
            best = [s for s in states if all(s[i] in allowed for i in ego_links)]
            if not best:
                raise self.scenario.error("lights", f"signal {tls_id} has no phase in which the "
                                                    f"ego's links show '{allowed}'")
            return max(best, key=lambda s: sum(c in "Gg" for c in s))

        colours = {"red": pick("rR"), "green": pick("G") if any(
            all(s[i] == "G" for i in ego_links) for s in states) else pick("Gg"),
                   "yellow": pick("yY")}
        phases: list[tuple[str, float]] = []
        for k, (colour, duration) in enumerate(program.phases):
            state = colours[colour]
            nxt = program.phases[k + 1][0] if k + 1 < len(program.phases) else None
            if nxt is not None and nxt != colour and duration > 3.0:
                # Let the streams that lose their green see yellow first (3 s), within this phase,
                # so the ego's own signal changes exactly when the scenario says.
                following = colours[nxt]
                amber = "".join("y" if c in "Gg" and following[j] in "rR" else c
                                for j, c in enumerate(state))
                phases += [(state, duration - 3.0), (amber, 3.0)]
            else:
                phases.append((state, duration))
        last_state, _ = phases[-1]
        phases[-1] = (last_state, 1e6)  # hold the last phase for the rest of the episode
        if last_state != phases[0][0]:
            # Never reached, but SUMO checks that the cycle's wrap-around has its yellow.
            phases.append(("".join("y" if c in "Gg" and phases[0][0][j] in "rR" else c
                                   for j, c in enumerate(last_state)), 3.0))
        tl = api.trafficlight
        tl.setProgramLogic(tls_id, tl.Logic("udmc", 0, 0, [tl.Phase(d, s) for s, d in phases]))
        tl.setProgram(tls_id, "udmc")
        log.info("light %s: ego links %s follow %s", tls_id, ego_links, program.phases)
        return LightPlan(tls_id=tls_id, ego_links=ego_links, phases=tuple(phases))

    def _targets(self, program: LightProgram) -> list[tuple[str, tuple[int, ...]]]:
        """(tls id, link indices the ego's route uses there) for each signal the program sets."""
        api = self.session.api
        tls_ids = api.trafficlight.getIDList()
        if program.junction == "all":
            return [(t, ()) for t in tls_ids]
        edges = self.ego_route.edges
        order = {e: i for i, e in enumerate(edges)}
        next_edge = dict(itertools.pairwise(edges))
        candidates = [program.junction] if program.junction in tls_ids else tls_ids
        found: list[tuple[int, str, tuple[int, ...]]] = []
        for tls in candidates:
            links: set[int] = set()
            position = 0
            for i, group in enumerate(api.trafficlight.getControlledLinks(tls)):
                for in_lane, out_lane, _via in group:
                    a, b = in_lane.rsplit("_", 1)[0], out_lane.rsplit("_", 1)[0]
                    if next_edge.get(a) == b:
                        links.add(i)
                        position = order[a]
            if links:
                found.append((position, tls, tuple(sorted(links))))
        if not found:
            raise self.scenario.error("lights.junction", "the ego's route passes no signal"
                                      + ("" if program.junction in ("ego", "route")
                                         else f" of '{program.junction}'"))
        found.sort()
        chosen = found[:1] if program.junction == "ego" else found
        return [(tls, links) for _, tls, links in chosen]
