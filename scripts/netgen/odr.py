"""A generated ``Network`` as OpenDRIVE 1.6 XML, byte for byte the same on every run.

Numbers are written with ``fmt`` (fixed precision, no platform dependence), elements in the
order the network lists them, and nothing carries a timestamp.
"""

from __future__ import annotations

import itertools
import xml.etree.ElementTree as ET
from pathlib import Path

from netgen.geometry import EPS
from netgen.roads import Junction, Lane, Link, Network, Road

VENDOR = "udmc-sumo scripts/make_networks.py"
"""The header's ``vendor``: the command that regenerates the file."""


def fmt(value: float) -> str:
    """Fixed, platform independent number formatting (deterministic output)."""
    text = f"{value:.9f}".rstrip("0").rstrip(".")
    return "0" if text in ("-0", "") else text


def to_xml(network: Network) -> ET.Element:
    root = ET.Element("OpenDRIVE")
    ET.SubElement(
        root,
        "header",
        revMajor="1",
        revMinor="6",
        name=network.name,
        version="1",
        vendor=VENDOR,
    )
    for road in network.roads:
        root.append(road_xml(road))
    for junction in network.junctions:
        root.append(junction_xml(junction))
    ET.indent(root)
    return root

def write(network: Network, path: Path) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    text = ET.tostring(to_xml(network), encoding="unicode")
    path.write_text('<?xml version="1.0" encoding="UTF-8"?>\n' + text + "\n", encoding="utf-8")


def link_xml(parent: ET.Element, tag: str, link: Link | None) -> None:
    if link is None:
        return
    attrs = {"elementType": link.element_type, "elementId": link.element_id}
    if link.contact:
        attrs["contactPoint"] = link.contact
    ET.SubElement(parent, tag, attrs)


def road_mark_xml(parent: ET.Element, marks: list[tuple[float, str]]) -> None:
    for s_offset, mark in marks:
        ET.SubElement(
            parent,
            "roadMark",
            sOffset=fmt(s_offset),
            type=mark,
            weight="standard",
            color="standard",
            width="0.15" if mark != "none" else "0",
            laneChange=lane_change_for(mark),
        )


def lane_change_for(mark: str) -> str:
    """OpenDRIVE ``laneChange`` attribute implied by a mark type (both/none)."""
    return "both" if mark in ("broken", "none") else "none"


def marks_between(marks: list[tuple[float, str]], s0: float, s1: float) -> list[tuple[float, str]]:
    """The roadMarks of [s0, s1) with sOffsets relative to s0 (a section's marks)."""
    active = [mark for offset, mark in marks if offset <= s0 + EPS][-1]
    later = [(offset - s0, mark) for offset, mark in marks if s0 + EPS < offset < s1 - EPS]
    return [(0.0, active), *later]


def lane_xml(lane: Lane, s0: float, s1: float, first: bool, last: bool) -> ET.Element:
    """``lane`` within the lane section [s0, s1); inside a road, lanes continue by id."""
    elem = ET.Element("lane", id=str(lane.id), type=lane.type, level="false")
    link = ET.SubElement(elem, "link")
    pred = lane.pred if first else lane.id
    succ = lane.succ if last else lane.id
    if pred is not None:
        ET.SubElement(link, "predecessor", id=str(pred))
    if succ is not None:
        ET.SubElement(link, "successor", id=str(succ))
    ET.SubElement(elem, "width", sOffset="0", a=fmt(lane.width), b="0", c="0", d="0")
    road_mark_xml(elem, marks_between(lane.marks, s0, s1))
    if lane.speed_kmh is not None:
        ET.SubElement(elem, "speed", sOffset="0", max=fmt(lane.speed_kmh), unit="km/h")
    if lane.allow_only is not None:
        ET.SubElement(elem, "access", sOffset="0", rule="allow", restriction=lane.allow_only)
    return elem


def road_xml(road: Road) -> ET.Element:
    elem = ET.Element(
        "road", name=road.name, length=fmt(road.length), id=road.id, junction=road.junction
    )
    link = ET.SubElement(elem, "link")
    link_xml(link, "predecessor", road.pred)
    link_xml(link, "successor", road.succ)
    ET.SubElement(elem, "type", s="0", type="town")
    plan = ET.SubElement(elem, "planView")
    for s, pose, seg in road.plan.geometries():
        geom = ET.SubElement(
            plan,
            "geometry",
            s=fmt(s),
            x=fmt(pose.x),
            y=fmt(pose.y),
            hdg=fmt(pose.hdg),
            length=fmt(seg.length),
        )
        if abs(seg.curvature) < EPS:
            ET.SubElement(geom, "line")
        else:
            ET.SubElement(geom, "arc", curvature=fmt(seg.curvature))
    ET.SubElement(elem, "elevationProfile")
    ET.SubElement(elem, "lateralProfile")
    lanes = ET.SubElement(elem, "lanes")
    bounds = [*road.sections, road.length]
    for k, (s0, s1) in enumerate(itertools.pairwise(bounds)):
        first, last = k == 0, k == len(road.sections) - 1
        section = ET.SubElement(lanes, "laneSection", s=fmt(s0))
        if road.left:
            left = ET.SubElement(section, "left")
            for lane in reversed(road.left):  # outermost first, as usual in OpenDRIVE
                left.append(lane_xml(lane, s0, s1, first, last))
        center = ET.SubElement(section, "center")
        centre_lane = ET.SubElement(center, "lane", id="0", type="none", level="false")
        ET.SubElement(centre_lane, "link")
        road_mark_xml(centre_lane, marks_between(road.center_marks, s0, s1))
        if road.right:
            right = ET.SubElement(section, "right")
            for lane in road.right:
                right.append(lane_xml(lane, s0, s1, first, last))
    return elem


def junction_xml(junction: Junction) -> ET.Element:
    elem = ET.Element("junction", id=junction.id, name=junction.name)
    for idx, conn in enumerate(junction.connections):
        c = ET.SubElement(
            elem,
            "connection",
            id=str(idx),
            incomingRoad=conn.incoming,
            connectingRoad=conn.connecting,
            contactPoint="start",
        )
        for frm, to in conn.lane_links:
            ET.SubElement(c, "laneLink", {"from": str(frm), "to": str(to)})
    return elem
