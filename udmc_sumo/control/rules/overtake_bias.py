"""Overtaking bias of the TTC field: the leader's TTC field is centred beside it, to its right.

The paper centres F_TTC (eq. 21) on the leader. Behind a slow or stopped leader that symmetric
field has a saddle straight behind it, where a blocked ego balances instead of choosing a side;
moving the field's centre ``offset`` to the leader's right (right-hand traffic) makes passing on
the left the cheaper way round.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import casadi as ca

from udmc_sumo.checks import check_positive


@dataclass(frozen=True)
class OvertakeBiasConfig:
    offset: float = 0.3
    """How far to the right of the leader, across the reference heading, the field sits [m]."""

    def __post_init__(self) -> None:
        check_positive(self, ("offset",))


def biased_leader_point(lead_x: Any, lead_y: Any, ref_yaw: Any,
                        config: OvertakeBiasConfig) -> tuple[Any, Any]:
    """The leader's point moved ``config.offset`` to the right of the reference heading."""
    return (lead_x + config.offset * ca.sin(ref_yaw),
            lead_y - config.offset * ca.cos(ref_yaw))
