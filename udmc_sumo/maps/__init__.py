"""Maps: road geometry from SUMO networks, no running simulation; sumolib stays in here.

* ``lane``: ``Lane`` (the lane frame), ``Marking``, ``LaneMatch``;
* ``markings``: lanes and their markings read from a ``.net.xml``;
* ``connections``: ``Connection``, ``StopLine`` and which connection yields to which;
* ``network``: ``RoadNetwork``, the loaded network (lookup, connections, stop lines, junctions);
* ``routing``: ``Route``, routes over the SUMO edge graph;
* ``lane_graph``: ``LaneGraph``, the waypoint graph and its A* (paper Sec. III-A-1);
* ``reference_path``: ``ReferencePath``, the smoothed global path (paper Sec. III-A-2);
* ``lane_lines``: lane lines per horizon step and the virtual fields (paper Sec. IV-A-6);
* ``opendrive/``: OpenDRIVE -> SUMO conversion (``convert``, ``repair``, ``road_marks``,
  ``postprocess``);
* ``carla_frame``: CARLA's world frame <-> the map frame.

Import the submodules directly (``from udmc_sumo.maps.network import RoadNetwork``); this package
imports nothing itself, so ``import udmc_sumo.maps`` stays cheap (no numpy, scipy or sumolib).
"""
