"""Driving rules the paper does not have, one module and one switch each (``RulesConfig``).

Reference stops: ``red_light_stop``, ``pedestrian_stop``, ``right_of_way`` (junctions),
``standing_vehicle_stop`` (a standing vehicle in the ego's way); which agents count:
``followers``; which lines may be crossed: ``junction_approach``; when the path's lane changes
may begin: ``lane_change_gap``; when the path follows the ego into the lane it moved to:
``lane_adoption``; how the OCP's fields are shaped: ``overtake_bias`` (TTC field),
``wheel_nr`` (F_NR on the wheels), ``bumper_ttc`` (TTC between bumpers); the reference speed:
``curve_speed_cap``. Each module's docstring says what the paper does instead and why the rule
exists. Switching every rule off leaves the paper's controller.
"""
