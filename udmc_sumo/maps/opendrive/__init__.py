"""OpenDRIVE (.xodr) -> SUMO network (.net.xml), converted once and cached by content.

``convert.convert`` runs ``netconvert`` with a fixed set of options and corrects four things for us:

* **One-sided road links repaired** (before netconvert): where road A names road B as its
  neighbour but B's end names a junction that never leads into B, B is pointed back at A
  (``repair_road_links``; CARLA's Town03 cuts off its roundabout's southern exit otherwise).
* **Lane-change permissions from road marks.** netconvert ignores OpenDRIVE ``roadMark`` elements,
  so every lane border would be crossable in SUMO. We read the marks ourselves and write SUMO's
  ``changeLeft`` / ``changeRight`` lane attributes, so that SUMO's own traffic honours solid lines
  too (``network.RoadNetwork`` reads them back to classify lane markings).
* **Sidewalks for pedestrians only.** With ``--opendrive.import-all-lanes`` netconvert imports
  ``sidewalk`` lanes without any permission, i.e. open to every vehicle class; SUMO cars would then
  use sidewalks as extra lanes. We restrict them (and the junction-internal lanes that only
  continue them) to pedestrians.
* **Overshooting lane ends trimmed.** netconvert sometimes runs a lane's last segment on past
  the start of the lane it connects to and joins the two by a junction lane that goes back
  (Town03's road 66 ends where road 53 begins, but every lane of SUMO's ``-66`` runs 13 m on, to
  x = 104, and ``:66.53_0_*`` comes back). A car following the road then crosses a sliver that
  is on no lane and in no junction. Where a lane's only link goes back like that, the lane is cut
  at the vertex before the overshoot and ends 0.1 m before the next lane's start, joined by a
  straight 0.1 m link (``trim_overshoots``).

One module per job: ``convert`` (the cache and the netconvert call), ``repair`` (road links
before netconvert), ``road_marks`` (reading OpenDRIVE road marks) and ``postprocess`` (the
``.net.xml`` corrections after it). Import the submodules directly; this package imports
nothing itself.
"""
