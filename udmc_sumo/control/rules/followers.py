"""Ignore followers: vehicles behind the ego in its own lane get no field.

The paper puts every surrounding vehicle into F_V (eqs. 17/19). A follower's field pushes the
ego forward, into a red light or onto its leader, and keeping the distance is the follower's
job; vehicles behind in other lanes stay, because they matter for lane changes.
"""

from __future__ import annotations

import math

import numpy as np

from udmc_sumo.observation import Agent

SAME_WAY_COS = math.cos(math.radians(45))
"""A vehicle heading within 45 deg of a direction goes that way (cosine of that angle): a
follower the ego's, a car in a target lane the lane's; farther off it crosses."""


def is_follower(agent: Agent, ego: np.ndarray, half_width: float) -> bool:
    """``agent`` is behind the ego (state ``ego``), within ``half_width`` [m] of its centre
    line across, and going the same way."""
    dx, dy = agent.pose[0] - ego[0], agent.pose[1] - ego[1]
    c, s = math.cos(ego[2]), math.sin(ego[2])
    behind, lateral = dx * c + dy * s, -dx * s + dy * c
    same_way = math.cos(agent.pose[2] - ego[2]) > SAME_WAY_COS
    return behind < 0.0 and abs(lateral) < half_width and same_way
