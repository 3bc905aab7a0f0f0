"""``PotentialConfig``: the intensities, shapes and guards of every potential field.

Defaults are the paper's Table II (``tab:param``); where the paper gives no value the field says
where the default comes from.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields

from udmc_sumo.checks import check_positive

MAX_EXPONENT = 700.0
"""exp() overflows a double just above 709.78; the TTC exponent is bounded by b_t * t_alarm^2."""


@dataclass(frozen=True)
class PotentialConfig:
    """Parameters of the potential fields; defaults are the paper's Table II (``tab:param``).

    Where the paper gives no value the default is documented at the field. "cost" is the
    dimensionless unit of the OCP objective.
    """

    # --- non-crossable lane markings, eq. eq:NR_Def ---
    a_nr: float = 100.0
    """NR intensity a_NR [cost m^b_NR]."""
    b_nr: float = 2.0
    """NR shape exponent b_NR [-]."""
    nr_floor: float = 0.1
    """Inner breakpoint of eq:NR_Def [m]: below it the field continues linearly."""
    nr_range: float = 1.5
    """Outer breakpoint of eq:NR_Def [m]: the field is exactly 0 beyond it."""

    # --- crossable lane markings, eq. CR-PF ---
    a_cr: float = 10.0
    """CR intensity a_CR [cost/m^2]."""
    b_cr: float = 0.5
    """CR half-width b_CR [m]."""
    cr_eps: float = 0.05
    """Smoothing length of |d| in the CR field [m] (sqrt(d^2 + eps^2) - eps); not in the paper."""

    # --- surrounding vehicles, eqs. Vehicle_PF, CalcCircleCenters, Vehicle_PF_ellip ---
    a_v: float = 500.0
    """Vehicle intensity a_V [cost m^(2 b_V - 4) for the ellipse, cost m^(2 b_V) for circles]."""
    b_v: float = 1.0
    """Vehicle shape exponent b_V [-]."""
    r_a: float = 2.4
    """Semi-major axis of the vehicle ellipse, along the agent's heading [m]."""
    r_b: float = 1.0
    """Semi-minor axis of the vehicle ellipse, across the agent's heading [m]."""
    r_v: float = 1.4
    """Offset of the two circle centres from a vehicle's centre along its heading [m]; the
    paper's r_V (CalcCircleCenters), used for the ego and for agents alike."""
    eps_q: float = 0.01
    """Guard added to the ellipse's normalised squared distance q [-]: caps a term at a_V/eps_q
    and changes it by 1 % at the ellipse's boundary q = 1."""
    eps_d2: float = 0.01
    """Guard added to squared centre distances in the circle fields [m^2]."""

    # --- time to collision (TTC) ---
    a_t: float = 100.0
    """TTC intensity a_T [cost]."""
    b_t: float = 1.0
    """TTC shape b_T [1/s^2]."""
    t_alarm: float = math.sqrt(6.0)
    """TTC alarm threshold t_alarm [s]. The paper gives no value; the authors' code uses
    t_alarm^2 = 6 s^2."""
    v_eps: float = 0.1
    """Closing-speed guard [m/s]: the positive part of the closing speed is smoothed over this
    scale and the squared speed in the TTC denominator never falls below v_eps^2."""

    # --- pedestrians, eq. Pedestrian_PF ---
    a_pd: float = 500.0
    """Pedestrian intensity a_PD [cost m^(2 b_PD)], with r_pd = 1 m. The paper gives no value;
    it says F_PD "closely resembles one-half of F_VC", which a_PD = a_V, b_PD = b_V gives exactly
    (one pedestrian circle against a vehicle's two, i.e. 2 of the 4 circle-pair terms)."""
    b_pd: float = 1.0
    """Pedestrian shape exponent b_PD [-] (= b_V, see a_pd)."""
    r_pd: float = 1.0
    """Reference radius of the pedestrian field [m]: F_PD = a_PD (r_pd^2 / d^2)^b_PD, equal to the
    paper's a_PD / d^(2 b_PD) at 1 m; ``inflate`` widens it like the ellipse's semi-axes."""

    # --- traffic lights, eq. TL_equation ---
    a_tl1: float = 200.0
    """Longitudinal (stop line) intensity a_TL1 [cost m]."""
    a_tl2: float = 1000.0
    """Lateral (lane edge) intensity a_TL2 [cost m]."""
    tl_floor: float = 0.1
    """Distance below which each a/d barrier of the TL field continues by its tangent [m]."""

    def __post_init__(self) -> None:
        check_positive(self, tuple(f.name for f in fields(self)))
        if self.nr_floor >= self.nr_range:
            raise ValueError("PotentialConfig.nr_floor must be smaller than nr_range")
        if self.b_t * self.t_alarm**2 > MAX_EXPONENT:
            # The TTC exponent never exceeds b_t * t_alarm^2 (TTC^2 >= 0): bounding it here is
            # what keeps exp() from overflowing, without a clip that would add a kink.
            raise ValueError(f"PotentialConfig.b_t * t_alarm^2 must be <= {MAX_EXPONENT} "
                             f"(exp overflow)")
