"""Fields of the lane markings (paper Sec. IV-A-1/2 and IV-A-6): F_NR (eq. 15), F_CR (eq. 16)
and the VPF (eqs. 24-25).

The VPF needs no function of its own: its virtual non-crossable lines at ``r_g = w_R/2 +
r_offset`` (eq. 24), in junctions and turning lanes, are placed by the per-step lane lines
(``lane_lines``, the maps side) and felt through ``f_nr`` like painted ones, so the OCP only sees
lines with a kind. Both fields are C1 and finite everywhere (see each deviation).
"""

from __future__ import annotations

import casadi as ca

from udmc_sumo.control.potentials.config import PotentialConfig
from udmc_sumo.control.potentials.geometry import Expr, power


def f_nr(s: Expr, cfg: PotentialConfig) -> Expr:
    """Non-crossable lane marking field F_NR, eq. 15 (``eq:NR_Def``), made C1.

    ``s`` is the ego's distance to the line on its free side (``line_gap``; negative once the
    line is crossed). With ``g(s) = a_NR / s^b_NR``, ``e_s = g(nr_range)`` as in the paper and
    ``k = -g'(nr_range) = a_NR b_NR / nr_range^(b_NR + 1)``:

    * ``s >= nr_range``: 0;
    * ``nr_floor < s < nr_range``: ``g(s) - e_s + k (s - nr_range)``;
    * ``s <= nr_floor``: the tangent of the middle piece at ``nr_floor``.

    Deviations: the term ``k (s - nr_range)`` (not in the paper) makes the slope, not only the
    value, vanish at ``nr_range``; it lowers the middle piece by at most ``k (nr_range -
    nr_floor)`` (83 with the defaults, against ``m_s`` = 9956). Below ``nr_floor`` the paper
    (and the authors' code) hold the constant ``m_s``: no force at all once the line is crossed.
    Here the field keeps rising linearly with the slope it has at ``nr_floor``, so a crossed line
    still pushes the ego back, and the value stays finite for any ``s``.
    """
    a, b, lo, hi = cfg.a_nr, cfg.b_nr, cfg.nr_floor, cfg.nr_range
    e_s = a / hi**b
    k = a * b / hi ** (b + 1)
    slope_lo = -a * b / lo ** (b + 1) + k  # derivative of the middle piece at nr_floor (< 0)
    s_mid = ca.fmin(ca.fmax(s, lo), hi)
    middle = a / power(s_mid, b) - e_s + k * (s_mid - hi)
    return middle + slope_lo * ca.fmin(s - lo, 0.0)


def f_cr(d: Expr, cfg: PotentialConfig) -> Expr:
    """Crossable (broken) lane marking field F_CR, eq. 16 (``CR-PF``): ``a_CR (|d| - b_CR)^2``
    inside ``|d| < b_CR``, else 0.

    ``d`` is the signed lateral distance from the ego to the line (either sign). Deviations:
    the field is symmetric in ``d`` (the paper's ``s_R`` is measured on one side and flips once
    the line is crossed; a symmetric bump does not push a finished lane change back), and
    ``|d|`` is smoothed to ``sqrt(d^2 + cr_eps^2) - cr_eps`` so the crest at ``d = 0`` is C1
    with zero slope (the plain ``|d|`` gives a kink there). The value at ``d = 0`` stays
    ``a_CR b_CR^2``; the support widens from ``b_CR`` to ``sqrt((b_CR + cr_eps)^2 - cr_eps^2)``
    (0.548 m with the defaults). At the support's edge the square of ``fmin(., 0)`` is C1.
    """
    eps = cfg.cr_eps
    abs_d = ca.sqrt(d * d + eps * eps) - eps
    inside = ca.fmin(abs_d - cfg.b_cr, 0.0)
    return cfg.a_cr * inside * inside
