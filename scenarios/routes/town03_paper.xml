<?xml version="1.0" encoding="UTF-8"?>
<!-- The paper's four Town03 runs (start and goal of scenarios/town03_*.toml, CARLA frame); written by scripts/make_route_files.py -->
<routes>
   <route id="town03_ml_acc" town="Town03">
      <waypoint x="48.46" y="7.32" z="0" pitch="0" roll="0" yaw="0.025" />
      <waypoint x="225.2" y="9.39" z="0" pitch="0" roll="0" yaw="2.862" />
   </route>
   <route id="town03_roundabout" town="Town03">
      <waypoint x="1.69" y="70" z="0" pitch="0" roll="0" yaw="-87.98" />
      <waypoint x="-6.85" y="37.58" z="0" pitch="0" roll="0" yaw="84.769" />
   </route>
   <route id="town03_sig_inter" town="Town03">
      <waypoint x="8.914989" y="-96.977425" z="0" pitch="0" roll="0" yaw="-88.5864" />
      <waypoint x="-46.57" y="-139.27" z="0" pitch="0" roll="0" yaw="-178.774" />
   </route>
   <route id="town03_mix_t_u" town="Town03">
      <waypoint x="170.7" y="94.3" z="0" pitch="0" roll="0" yaw="-85" />
      <waypoint x="126.4" y="62.5" z="0" pitch="0" roll="0" yaw="-0.151" />
   </route>
</routes>
