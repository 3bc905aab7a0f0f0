"""Repairs of the OpenDRIVE file before netconvert reads it: one-sided road links made mutual."""

from __future__ import annotations

import xml.etree.ElementTree as ET
from collections import defaultdict


def repair_road_links(root: ET.Element) -> list[str]:
    """Make one-sided road-to-road links mutual, in place; return what was changed.

    OpenDRIVE links a road to a road from both sides. When road A names road B as its successor
    (or predecessor) but B's link on that end names a junction that never leads into B, or
    nothing, netconvert wires B's end to that junction and A becomes a dead end. CARLA's Town03
    has exactly this: road 13 (15 um long) leads to road 14, whose predecessor is junction 678,
    so the roundabout exit towards the south is cut off (edge -14 gets no incoming edge). We point
    B's end back at A (and add the matching lane links B lacks); links that name another road are
    left alone.
    """
    roads = {r.get("id", ""): r for r in root.iter("road")}
    into_junction: dict[str, set[tuple[str, str]]] = defaultdict(set)
    """junction id -> {(road id, 'start'|'end')} reached through that junction."""
    for road in roads.values():
        jid = road.get("junction", "-1")
        if jid == "-1":
            continue
        for tag in ("predecessor", "successor"):
            link = road.find(f"link/{tag}")
            if link is not None and link.get("elementType") == "road":
                into_junction[jid].add((link.get("elementId", ""),
                                        link.get("contactPoint", "start")))
    for junction in root.iter("junction"):
        for conn in junction.findall("connection"):
            into_junction[junction.get("id", "")].add((conn.get("incomingRoad", ""), "*"))

    changes: list[str] = []
    for a_id, a in roads.items():
        for tag in ("predecessor", "successor"):
            link = a.find(f"link/{tag}")
            if link is None or link.get("elementType") != "road":
                continue
            b = roads.get(link.get("elementId", ""))
            contact = link.get("contactPoint", "")
            if b is None or contact not in ("start", "end"):
                continue
            a_end = "end" if tag == "successor" else "start"
            b_tag = "predecessor" if contact == "start" else "successor"
            b_link = b.find(f"link/{b_tag}")
            if b_link is not None and b_link.get("elementType") == "road":
                continue  # mutual, or pointing at yet another road: not ours to judge
            if b_link is not None and b_link.get("elementType") == "junction":
                jid = b_link.get("elementId", "")
                served = into_junction.get(jid, set())
                if (b.get("id"), contact) in served or (b.get("id"), "*") in served:
                    continue  # the junction does lead into B there: a genuine fork
            if b_link is None:
                link_parent = b.find("link")
                if link_parent is None:
                    link_parent = ET.SubElement(b, "link")
                b_link = ET.SubElement(link_parent, b_tag)
            old = (f"{b_link.get('elementType')} {b_link.get('elementId')}"
                   if b_link.get("elementType") else "nothing")
            b_link.attrib.clear()
            b_link.set("elementType", "road")
            b_link.set("elementId", a_id)
            b_link.set("contactPoint", a_end)
            _mirror_lane_links(a, tag, b, b_tag, a_end, contact)
            changes.append(f"road {b.get('id')} {b_tag} {old} -> road {a_id}")
    return changes


def _mirror_lane_links(a: ET.Element, a_tag: str, b: ET.Element, b_tag: str, a_end: str,
                       b_end: str) -> None:
    """Give B's lanes at ``b_end`` the links back to A's lanes that A's lanes declare."""
    a_secs, b_secs = a.findall("lanes/laneSection"), b.findall("lanes/laneSection")
    if not a_secs or not b_secs:
        return
    a_sec = a_secs[-1] if a_end == "end" else a_secs[0]
    b_sec = b_secs[0] if b_end == "start" else b_secs[-1]
    b_lanes = {ln.get("id"): ln for ln in b_sec.iter("lane")}
    for lane in a_sec.iter("lane"):
        target = lane.find(f"link/{a_tag}")
        if target is None or target.get("id") not in b_lanes:
            continue
        b_lane = b_lanes[target.get("id")]
        link = b_lane.find("link")
        if link is None:
            # <link> comes right after the lane's attributes in the schema's element order.
            link = ET.Element("link")
            b_lane.insert(0, link)
        if link.find(b_tag) is None:
            ET.SubElement(link, b_tag).set("id", lane.get("id", ""))
