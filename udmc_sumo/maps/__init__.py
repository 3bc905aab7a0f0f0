"""Maps: OpenDRIVE conversion (``opendrive``), the road network (``network``), CARLA's frame
(``carla_frame``).

Import the submodules directly (``from udmc_sumo.maps.network import RoadNetwork``); this package
imports nothing itself, so ``import udmc_sumo.maps`` stays cheap (no numpy, scipy or sumolib).
"""
