"""Links between lanes as the project's own types: ``Connection`` (SUMO's ``<connection>``),
``StopLine``, and ``Links``, the index that answers which lanes follow or precede a lane and
which connections of a junction a connection must yield to.

The yield relation is SUMO's junction logic: the ``response`` bits of each junction's
``request`` (sumolib's ``Node.forbids``), which netconvert derives from priorities, signals and
geometry: a permissive left turn yields to the oncoming straight traffic, a roundabout entry to
the ring. sumolib's objects stay in here; everything outside maps/ sees ``Connection``.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

_PEDESTRIAN_FUNCTIONS = ("walkingarea", "crossing")
_LEFT_DIRECTIONS = ("l", "L", "t")
_RIGHT_DIRECTIONS = ("r", "R")


@dataclass(frozen=True)
class Connection:
    """A link from the end of one lane to the start of another, through a junction lane."""

    from_lane: str
    to_lane: str
    via_lane: str
    """The junction lane the link runs on ('' if the link has none)."""
    from_edge: str
    to_edge: str
    junction_id: str
    """The junction (SUMO node) the link crosses ('' if the network does not name one)."""
    direction: str
    """SUMO's direction: ``s`` straight, ``l``/``L`` (partially) left, ``r``/``R`` right,
    ``t`` turn around; netconvert derives it from the whole junction, so going round a
    roundabout's ring is straight on."""
    tls_id: str
    """Traffic light controlling the link ('' if unsignalled)."""
    link_index: int
    """Index of the link in the light's state string (-1 if unsignalled)."""

    @property
    def turn(self) -> int:
        """+1 for a left turn (or turning around), -1 for a right turn, 0 otherwise."""
        if self.direction in _LEFT_DIRECTIONS:
            return 1
        return -1 if self.direction in _RIGHT_DIRECTIONS else 0


@dataclass(frozen=True)
class StopLine:
    """Where a traffic-light controlled link leaves its incoming lane."""

    tls_id: str
    link_index: int
    lane_id: str
    """Incoming lane."""
    via_lane: str
    """Internal lane of the link ('' if the network has none)."""
    to_lane: str
    xy: tuple[float, float]
    """End of the incoming lane (centre of the stop line) [m]."""
    heading: float
    """Driving direction at the stop line [rad]."""
    width: float
    """Width of the incoming lane, i.e. of the stop line [m]."""


class Links:
    """Every connection of a sumolib network, indexed by lane and junction.

    Orders are sumolib's (a lane's outgoing connections as in the file), so whatever walks them
    takes the same first choice as code that walked sumolib's objects.
    """

    def __init__(self, sumolib_net: Any) -> None:
        self._net = sumolib_net
        self._sumo: dict[Connection, Any] = {}
        self._by_object: dict[int, Connection] = {}
        self._from: dict[str, tuple[Connection, ...]] = {}
        for edge in sumolib_net.getEdges(withInternal=True):
            for sl in edge.getLanes():
                self._from[sl.getID()] = tuple(self._wrap(c) for c in sl.getOutgoing())
        self._incoming: dict[str, tuple[str, ...]] = {}
        self._at_junction: dict[str, tuple[Connection, ...]] = {}
        self._yields: dict[Connection, tuple[Connection, ...]] = {}
        self._approach: dict[str, str] | None = None

    def _wrap(self, c: Any) -> Connection:
        node = c.getFrom().getToNode()
        tls = c.getTLSID() or ""
        conn = Connection(
            from_lane=c.getFromLane().getID(), to_lane=c.getToLane().getID(),
            via_lane=c.getViaLaneID() or "", from_edge=c.getFrom().getID(),
            to_edge=c.getTo().getID(), junction_id=node.getID() if node is not None else "",
            direction=c.getDirection() or "", tls_id=tls,
            link_index=int(c.getTLLinkIndex()) if tls else -1)
        self._sumo[conn] = c
        self._by_object[id(c)] = conn  # sumolib keeps its objects as long as the network
        return conn

    def outgoing(self, lane_id: str) -> tuple[Connection, ...]:
        """Connections leaving the lane (to junction lanes, walking areas and crossings too)."""
        return self._from.get(lane_id, ())

    def incoming_lanes(self, lane_id: str) -> tuple[str, ...]:
        """Lanes with a connection onto the lane (sumolib's ``Lane.getIncoming``)."""
        found = self._incoming.get(lane_id)
        if found is None:
            found = tuple(ln.getID() for ln in self._net.getLane(lane_id).getIncoming())
            self._incoming[lane_id] = found
        return found

    def approach_lane(self, lane_id: str) -> str:
        """The normal lane whose connection runs through junction lane ``lane_id`` ('' if
        none), following chains of junction lanes."""
        if self._approach is None:
            up: dict[str, str] = {}
            for edge in self._net.getEdges(withInternal=False):
                for sl in edge.getLanes():
                    for c in self._from[sl.getID()]:
                        via, hops = c.via_lane, 0
                        while via and via not in up and hops < 8:  # chained junction lanes
                            up[via] = sl.getID()
                            nxt = self._from.get(via, ())
                            via, hops = (nxt[0].via_lane if nxt else ""), hops + 1
            self._approach = up
        return self._approach.get(lane_id, "")

    def vehicle_connections(self, junction_id: str) -> tuple[Connection, ...]:
        """Connections into and across the junction between vehicle lanes (not from or onto
        walking areas and crossings), lane by lane of its incoming edges."""
        found = self._at_junction.get(junction_id)
        if found is None:
            node = self._net.getNode(junction_id)
            found = tuple(
                self._by_object[id(c)]
                for edge in node.getIncoming() if edge.getFunction() not in _PEDESTRIAN_FUNCTIONS
                for lane in edge.getLanes() for c in lane.getOutgoing()
                if c.getToLane().getEdge().getFunction() not in _PEDESTRIAN_FUNCTIONS)
            self._at_junction[junction_id] = found
        return found

    def yields_to(self, conn: Connection) -> tuple[Connection, ...]:
        """The vehicle connections of ``conn``'s junction that ``conn`` must yield to."""
        found = self._yields.get(conn)
        if found is None:
            if conn not in self._sumo or not conn.junction_id:
                raise KeyError(f"no connection {conn.from_lane} -> {conn.to_lane} in the network")
            node = self._net.getNode(conn.junction_id)
            mine = self._sumo[conn]
            found = tuple(f for f in self.vehicle_connections(conn.junction_id)
                          if f != conn and node.forbids(self._sumo[f], mine))
            self._yields[conn] = found
        return found
