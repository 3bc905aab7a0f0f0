"""The pieces ``scripts/make_networks.py`` builds the networks from, and one module per design.

* ``geometry``: ``PlanView``, a reference line of lines and arcs with an exact end pose, and
  ``fillet``, the line/arc/line reference line joining two poses (junction paths);
* ``roads``: ``Lane`` / ``Road`` (lanes with width, roadMarks and lane links) and
  ``Network.connect``, a one-lane connecting road inside a junction that joins one incoming lane
  to one outgoing lane, plus the matching ``<connection>``;
* ``odr``: the network as OpenDRIVE XML, deterministic to the byte;
* ``ml_acc``, ``roundabout``, ``sig_inter``, ``mix_t_u``: one network design each, ``build()``.
"""
