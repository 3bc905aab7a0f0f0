"""Red-light reference stop: the reference speed profile ends at a red light's stop line.

The paper: a red light only switches on F_TL (eq. 23, ``c_TL = 1``), a wall at the stop line
that the OCP feels through its horizon, while the reference runs on at the target speed. With a
0.5 s horizon the wall is felt only metres before the line and forces hard braking, so here the
reference also stops the ego's front ``stop_margin`` before the line (at the speed profile's
deceleration), and the field only keeps it from creeping over.
"""

from __future__ import annotations


def red_light_stop_s(line_s: float, s0: float, half_length: float, stop_margin: float) -> float:
    """Path position where the ego's centre stops for a stop line at ``line_s`` [m] (never
    behind the ego at ``s0``)."""
    margin = half_length + stop_margin
    return max(line_s - margin, s0)
