"""OpenDRIVE conversion: caching, errors, road marks -> SUMO lane-change permissions."""

from __future__ import annotations

import shutil
import subprocess
import xml.etree.ElementTree as ET
from pathlib import Path

import pytest
from udmc_testing import NETWORKS

from udmc_sumo.maps.opendrive import convert as convert_module
from udmc_sumo.maps.opendrive.convert import NetconvertError, convert, default_cache_dir
from udmc_sumo.maps.opendrive.postprocess import CHANGE_FORBIDDEN, trim_overshoots
from udmc_sumo.maps.opendrive.repair import repair_road_links
from udmc_sumo.maps.opendrive.road_marks import MarkSpan, crossing_allowed
from udmc_sumo.sumo_install import sumo_binary, sumo_home

DATA = Path(__file__).resolve().parents[1] / "data"
MARKS = DATA / "marks.xodr"


@pytest.fixture(scope="module")
def marks_net(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return convert(MARKS, tmp_path_factory.mktemp("cache"))


def _lanes(net_file: Path) -> dict[str, ET.Element]:
    return {ln.get("id", ""): ln for ln in ET.parse(net_file).getroot().iter("lane")}


class _NetconvertSpy:
    """Counts netconvert conversions (not ``--version`` queries) while passing them through."""

    def __init__(self) -> None:
        self.conversions = 0
        self._run = subprocess.run

    def __call__(self, cmd, *args, **kwargs):  # type: ignore[no-untyped-def]
        if "--opendrive-files" in cmd:
            self.conversions += 1
        return self._run(cmd, *args, **kwargs)


# -- cache -------------------------------------------------------------------------------------
def test_convert_is_cached_by_content(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    spy = _NetconvertSpy()
    monkeypatch.setattr(convert_module.subprocess, "run", spy)
    src = tmp_path / "road.xodr"
    shutil.copyfile(MARKS, src)
    cache = tmp_path / "cache"

    first = convert(src, cache)
    assert first.is_file() and first.parent == cache and spy.conversions == 1
    stamp = first.stat().st_mtime_ns

    again = convert(src, cache)
    assert again == first and spy.conversions == 1
    assert first.stat().st_mtime_ns == stamp

    # Same content elsewhere under the same name: still the cached file.
    other = tmp_path / "elsewhere"
    other.mkdir()
    shutil.copyfile(src, other / "road.xodr")
    assert convert(other / "road.xodr", cache) == first and spy.conversions == 1

    src.write_text(src.read_text().replace('a="2"', 'a="2.5"', 1))
    changed = convert(src, cache)
    assert changed != first and changed.is_file() and spy.conversions == 2
    assert first.is_file()
    # Atomic writes leave no temporary files behind.
    assert sorted(p.name for p in cache.iterdir()) == sorted([first.name, changed.name])


def test_default_cache_dir_follows_environment(tmp_path: Path,
                                               monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("UDMC_SUMO_CACHE", str(tmp_path / "root"))
    assert default_cache_dir() == tmp_path / "root" / "networks"
    monkeypatch.delenv("UDMC_SUMO_CACHE")
    assert default_cache_dir() == Path.home() / ".cache" / "udmc-sumo" / "networks"


def test_netconvert_failure_is_one_clear_line(tmp_path: Path) -> None:
    bad = tmp_path / "empty.xodr"
    bad.write_text('<OpenDRIVE><header revMajor="1" revMinor="4"/></OpenDRIVE>')
    with pytest.raises(NetconvertError) as info:
        convert(bad, tmp_path / "cache")
    msg = str(info.value)
    assert "\n" not in msg and str(bad) in msg and "No nodes loaded" in msg
    assert list((tmp_path / "cache").iterdir()) == []


def test_missing_and_malformed_inputs(tmp_path: Path) -> None:
    with pytest.raises(FileNotFoundError):
        convert(tmp_path / "nope.xodr", tmp_path)
    broken = tmp_path / "broken.xodr"
    broken.write_text("<OpenDRIVE><road")
    with pytest.raises(NetconvertError, match=r"broken\.xodr"):
        convert(broken, tmp_path)


# -- road marks -> lane-change permissions -------------------------------------------------------
def _forbids(lane: ET.Element, attr: str) -> bool:
    return lane.get(attr) == CHANGE_FORBIDDEN


def test_solid_line_forbids_both_directions(marks_net: Path) -> None:
    lanes = _lanes(marks_net)
    # Road 10, right side: index 0 sidewalk (-4), 1 = lane -3, 2 = lane -2, 3 = lane -1.
    # -1/-2 broken: free both ways.
    assert not _forbids(lanes["-10_3"], "changeRight") and not _forbids(lanes["-10_2"],
                                                                         "changeLeft")
    # -2/-3 solid: forbidden from either side.
    assert _forbids(lanes["-10_2"], "changeRight") and _forbids(lanes["-10_1"], "changeLeft")
    # -3/sidewalk curb.
    assert _forbids(lanes["-10_1"], "changeRight")
    # Lane 1 and the left sidewalk: curb.
    assert _forbids(lanes["10_1"], "changeRight") and _forbids(lanes["10_0"], "changeLeft")


def test_combined_marks_and_lane_change_attribute(marks_net: Path) -> None:
    lanes = _lanes(marks_net)
    # Section 0 (edge #0), right: lane -1 "solid broken" -> solid on lane -1's side (+t, inner),
    # broken on lane -2's side: -2 may move in (left), -1 may not move out (right).
    assert not _forbids(lanes["-20#0_0"], "changeLeft")
    assert _forbids(lanes["-20#0_1"], "changeRight")
    # Section 0, left: lane 1 "solid broken" -> solid on lane 2's side (+t, outer), broken on
    # lane 1's: lane 1 may move out (its right), lane 2 may not move in (its left).
    assert _forbids(lanes["20#0_0"], "changeLeft")
    assert not _forbids(lanes["20#0_1"], "changeRight")
    # Section 1, right: 10 m solid then 90 m broken with laneChange="decrease" (outward only):
    # the majority permission holds for the whole edge.
    assert _forbids(lanes["-20#1_0"], "changeLeft")
    assert not _forbids(lanes["-20#1_1"], "changeRight")
    # Section 1, left: broken but laneChange="none".
    assert _forbids(lanes["20#1_0"], "changeLeft") and _forbids(lanes["20#1_1"], "changeRight")


def test_sidewalks_are_pedestrian_only(marks_net: Path) -> None:
    lanes = _lanes(marks_net)
    for lid in ("-10_0", "10_0"):
        assert lanes[lid].get("type") == "sidewalk"
        assert lanes[lid].get("allow") == "pedestrian"
    driving = lanes["-10_3"]
    assert driving.get("allow") is None and "passenger" not in (driving.get("disallow") or "")


@pytest.mark.parametrize(("mark", "side", "outward", "expected"), [
    ("solid", -1, True, False), ("solid", -1, False, False),
    ("broken", -1, True, True), ("broken", 1, False, True),
    ("curb", 1, True, False), ("grass", -1, False, False), ("botts dots", -1, True, True),
    ("none", 1, True, True), ("solid solid", -1, True, False), ("broken broken", 1, True, True),
    # Right side: first word = +t = inner lane's side.
    ("solid broken", -1, True, False), ("solid broken", -1, False, True),
    ("broken solid", -1, True, True), ("broken solid", -1, False, False),
    # Left side: first word = +t = outer lane's side.
    ("solid broken", 1, True, True), ("solid broken", 1, False, False),
    ("broken solid", 1, True, False), ("broken solid", 1, False, True),
])
def test_crossing_semantics(mark: str, side: int, outward: bool, expected: bool) -> None:
    assert crossing_allowed(MarkSpan(0.0, 1.0, mark, "both"), side, outward) is expected


@pytest.mark.parametrize(("lane_change", "side", "outward", "expected"), [
    ("increase", -1, False, True), ("increase", -1, True, False),
    ("decrease", -1, True, True), ("decrease", 1, False, True), ("decrease", 1, True, False),
    ("none", 1, True, False), ("both", 1, False, True),
])
def test_lane_change_attribute_restricts(lane_change: str, side: int, outward: bool,
                                         expected: bool) -> None:
    assert crossing_allowed(MarkSpan(0.0, 1.0, "broken", lane_change), side,
                            outward) is expected


# -- link repair ----------------------------------------------------------------------------------
_LINKS = """<OpenDRIVE>
  <road id="1" length="1e-5" junction="-1"><link><predecessor elementType="junction" elementId="9"/>
    <successor elementType="road" elementId="2" contactPoint="start"/></link>
    <lanes><laneSection s="0"><right><lane id="-1"><link><successor id="-1"/></link></lane></right>
    </laneSection></lanes></road>
  <road id="2" length="10" junction="-1"><link><predecessor elementType="junction" elementId="9"/>
    </link><lanes><laneSection s="0"><right><lane id="-1" type="driving"/></right></laneSection>
    </lanes></road>
  <road id="3" length="10" junction="-1"><link><predecessor elementType="junction" elementId="8"/>
    </link></road>
  <road id="4" length="1" junction="-1"><link>
    <successor elementType="road" elementId="3" contactPoint="start"/></link></road>
  <road id="5" length="5" junction="8"><link><successor elementType="road" elementId="3"
    contactPoint="start"/></link></road>
  <junction id="9"><connection incomingRoad="7" connectingRoad="6" contactPoint="start"/></junction>
  <junction id="8"><connection incomingRoad="7" connectingRoad="5" contactPoint="start"/></junction>
</OpenDRIVE>"""


def test_one_sided_road_link_is_made_mutual() -> None:
    root = ET.fromstring(_LINKS)
    changes = repair_road_links(root)
    roads = {r.get("id"): r for r in root.iter("road")}
    pred = roads["2"].find("link/predecessor")
    assert pred is not None and pred.attrib == {"elementType": "road", "elementId": "1",
                                                "contactPoint": "end"}
    lane_pred = roads["2"].find("lanes/laneSection/right/lane/link/predecessor")
    assert lane_pred is not None and lane_pred.get("id") == "-1"
    # Road 3's junction does lead into it (connecting road 5): a genuine fork, left alone.
    pred3 = roads["3"].find("link/predecessor")
    assert pred3 is not None and pred3.get("elementType") == "junction"
    assert len(changes) == 1


# -- overshooting lane ends --------------------------------------------------------------------
# Edge A's lanes run straight on to x = 30, 10 m past the start of B (x = 20, 1 m to the left),
# and the junction lanes come back: the netconvert artefact of Town03's road 66. Edge C ends
# where D begins (a normal link): left alone.
_OVERSHOOT = """<net>
  <edge id="A" from="n0" to="n1">
    <lane id="A_0" index="0" length="30.00" width="3.2" shape="0.00,0.00 10.00,0.00 30.00,0.00"/>
    <lane id="A_1" index="1" length="30.00" width="3.2" shape="0.00,3.20 10.00,3.20 30.00,3.20"/>
  </edge>
  <edge id=":n1_0" function="internal">
    <lane id=":n1_0_0" index="0" length="10.00" shape="30.00,0.00 20.00,1.00"/>
    <lane id=":n1_0_1" index="1" length="10.00" shape="30.00,3.20 20.00,4.20"/>
  </edge>
  <edge id="B" from="n1" to="n2">
    <lane id="B_0" index="0" length="20.00" shape="20.00,1.00 40.00,3.00"/>
    <lane id="B_1" index="1" length="20.00" shape="20.00,4.20 40.00,6.20"/>
  </edge>
  <edge id="C" from="n3" to="n4">
    <lane id="C_0" index="0" length="10.00" shape="0.00,50.00 10.00,50.00"/>
  </edge>
  <edge id=":n4_0" function="internal">
    <lane id=":n4_0_0" index="0" length="1.00" shape="10.00,50.00 11.00,50.00"/>
  </edge>
  <edge id="D" from="n4" to="n5">
    <lane id="D_0" index="0" length="10.00" shape="11.00,50.00 21.00,50.00"/>
  </edge>
  <connection from="A" to="B" fromLane="0" toLane="0" via=":n1_0_0"/>
  <connection from="A" to="B" fromLane="1" toLane="1" via=":n1_0_1"/>
  <connection from="C" to="D" fromLane="0" toLane="0" via=":n4_0_0"/>
</net>"""


def _shape(lane: ET.Element) -> list[tuple[float, float]]:
    return [tuple(float(v) for v in p.split(",")) for p in lane.get("shape", "").split()]


def test_overshooting_lane_ends_are_trimmed() -> None:
    net = ET.fromstring(_OVERSHOOT)
    lanes = {ln.get("id", ""): ln for ln in net.iter("lane")}
    assert trim_overshoots(net, lanes) == 2
    a0, via0 = _shape(lanes["A_0"]), _shape(lanes[":n1_0_0"])
    # Cut at the vertex before the overshoot, then straight to 0.1 m short of B's start ...
    assert a0[:2] == [(0.0, 0.0), (10.0, 0.0)]
    assert a0[-1] == pytest.approx((19.9, 0.99), abs=0.01)
    # ... and the link goes forwards, from there to B's start.
    assert via0 == [pytest.approx(a0[-1]), (20.0, 1.0)]
    assert float(lanes[":n1_0_0"].get("length", "")) == pytest.approx(0.1)
    # Both lanes of A keep one length, the mean of their new shapes (about 19.9 m).
    assert lanes["A_0"].get("length") == lanes["A_1"].get("length")
    assert float(lanes["A_0"].get("length", "")) == pytest.approx(19.95, abs=0.05)
    # A link that goes on forwards is no overshoot.
    assert _shape(lanes["C_0"]) == [(0.0, 50.0), (10.0, 50.0)]
    assert lanes["C_0"].get("length") == "10.00"


# -- SUMO itself honours the permissions -----------------------------------------------------------
def _lane_changes(net_file: Path, tmp: Path, lane_index: int) -> list[tuple[str, str]]:
    """Lane changes of a fast car stuck behind a slow one on lane ``lane_index`` of edge -10."""
    routes = tmp / f"r{lane_index}.rou.xml"
    routes.write_text(f"""<routes>
  <vType id="slow" maxSpeed="3"/><vType id="fast" maxSpeed="13"/>
  <vehicle id="slow" type="slow" depart="0" departLane="{lane_index}" departPos="40">
    <route edges="-10"/></vehicle>
  <vehicle id="fast" type="fast" depart="0" departLane="{lane_index}" departPos="5">
    <route edges="-10"/></vehicle>
</routes>""")
    out = tmp / f"lc{lane_index}.xml"
    env = {"SUMO_HOME": str(sumo_home()), "PATH": "/usr/bin:/bin"}
    subprocess.run([str(sumo_binary("sumo")), "-n", str(net_file), "-r", str(routes),
                    "--lanechange-output", str(out), "--end", "60", "--no-step-log", "true",
                    "--no-warnings", "true"], check=True, capture_output=True, env=env)
    return [(c.get("from", ""), c.get("to", ""))
            for c in ET.parse(out).getroot().iter("change") if c.get("id") == "fast"]


def test_sumo_traffic_keeps_to_solid_lines(marks_net: Path, tmp_path: Path) -> None:
    # Behind a slow car on lane -2 (index 2) the fast one overtakes over the broken line...
    changes = _lane_changes(marks_net, tmp_path, 2)
    assert ("-10_2", "-10_3") in changes
    # ...but on lane -3 (index 1) the only way out is the solid line: it stays behind.
    assert _lane_changes(marks_net, tmp_path, 1) == []


def test_a_network_whose_opendrive_has_no_signals_gets_guessed_lights(nets) -> None:
    """sig_inter.xodr has no <signal>: its crossing's light is netconvert's guess
    (``--tls.guess``), as a town without signals in its OpenDRIVE gets them (issue 11)."""
    xodr = (NETWORKS / "sig_inter.xodr").read_text(encoding="utf-8")
    assert "<signal " not in xodr
    signalled = {c.tls_id for ln in nets["sig_inter"].lanes.values()
                 for c in nets["sig_inter"].connections_from(ln.id) if c.tls_id}
    assert len(signalled) == 1
    assert not any(c.tls_id for ln in nets["ml_acc"].lanes.values()
                   for c in nets["ml_acc"].connections_from(ln.id))  # no crossing, no light
