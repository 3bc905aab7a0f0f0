"""The artificial potential fields of the paper (Sec. IV-A, eq. ``eq:sum_PFs``) as CasADi builders.

Every function here returns an expression in its inputs, which may be ``ca.SX`` or ``ca.MX``
symbols or plain floats (then the result is a float). The OCP sums them into its objective, so
all of them are written to suit a Newton-type NLP solver:

* **C1 everywhere.** Value and first derivative are continuous. Piecewise definitions are built
  from clamps (``fmin``/``fmax``) whose pieces match in value and slope at every breakpoint, never
  from ``if_else`` between branches that disagree (the authors' code jumps at several of them,
  see ``upstream_code_notes.md`` §2).
* **Finite everywhere.** Each singularity of the paper's formulas (``1/q`` at the centre of an
  ellipse, ``1/d`` at a stop line, ``d/v`` at zero closing speed) is guarded, so the solver never
  sees ``inf`` or ``nan`` even at an infeasible iterate.
* **Cheap.** No branches, at most one transcendental call per term besides ``cos``/``sin`` of
  given angles.

Frames: right-handed map frame, yaw counter-clockwise from +x, lateral coordinates positive to
the left of their reference direction. The ego state is indexable as ``[x, y, yaw, vx, ...]``
(a 6x1 ``SX``/``MX`` column of the bicycle model, a tuple or an array), ``vx`` being body-frame.

Deviations from the paper (all for smoothness or finiteness; each is detailed where it is made):
the HAP-frame projection's sign (``lateral_coordinate``), the NR field's tangent corrections
(``f_nr``), a smoothed ``|d|`` in the CR field (``f_cr``), the heading rotation and ``eps_q``
in the ellipse (``f_ve``), distance guards (``f_vc``, ``f_pd``), a smoothed positive closing speed
in the TTC field (``f_ttc``), and tangent-continued barriers in the traffic-light field
(``f_tl``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields
from typing import Any

import casadi as ca

Expr = float | ca.SX | ca.MX
"""A scalar expression: a float, or a 1x1 CasADi symbol/expression."""

TERMS = ("F_NR", "F_CR", "F_VE", "F_VC", "F_TTC", "F_PD", "F_TL")
"""Names of the potential terms, in the order used for logging them."""

_MAX_EXPONENT = 700.0
# exp() overflows a double just above 709.78; the TTC exponent is bounded by b_t * t_alarm^2.

_TINY = 1e-12
# Added to the ellipse field's denominator so that a zero-size ellipse (an OCP slot left at
# r_a = r_b = 0) gives 0 instead of 0/0; against the eps_q guard (>= 1e-2 (r_a r_b)^2 for real
# sizes) it changes nothing measurable.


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

    # --- lane geometry and the virtual potential field (Sec. IV-A-6) ---
    w_r: float = 3.5
    """Lane width w_R [m]."""
    r_offset: float = 0.25
    """VPF relaxation r_offset [m]: virtual lines sit at w_R/2 + r_offset."""

    def __post_init__(self) -> None:
        for f in fields(self):
            value = getattr(self, f.name)
            if not isinstance(value, int | float) or not math.isfinite(value):
                raise ValueError(f"{f.name} must be a finite number, got {value!r}")
            if f.name == "r_offset":
                if value < 0:
                    raise ValueError("r_offset must be >= 0")
            elif value <= 0:
                raise ValueError(f"{f.name} must be positive")
        if self.nr_floor >= self.nr_range:
            raise ValueError("nr_floor must be smaller than nr_range")
        if self.b_t * self.t_alarm**2 > _MAX_EXPONENT:
            # The TTC exponent never exceeds b_t * t_alarm^2 (TTC^2 >= 0): bounding it here is
            # what keeps exp() from overflowing, without a clip that would add a kink.
            raise ValueError(f"b_t * t_alarm^2 must be <= {_MAX_EXPONENT} (exp overflow)")


# ----------------------------------------------------------------------------------------------
# helpers


def _pow(x: Any, p: float) -> Any:
    """``x**p`` without a ``pow`` call for the common integer exponents."""
    if p == 1:
        return x
    if p == 2:
        return x * x
    return x**p


def _pose(state: Any) -> tuple[Any, Any, Any]:
    return state[0], state[1], state[2]


def _check_non_negative_if_numeric(name: str, value: Any) -> None:
    # Sizes may be NLP parameters (symbols); only numbers can be checked at build time.
    if isinstance(value, int | float) and not value >= 0:
        raise ValueError(f"{name} must be >= 0, got {value!r}")


def _barrier(d: Expr, a: float, floor: float) -> Expr:
    """``a / d`` for ``d >= floor``, continued below ``floor`` by its tangent (C1, finite).

    The tangent keeps the force of the barrier at ``floor`` (``a / floor^2``) on the far side,
    so an iterate past the wall is pushed back instead of meeting the pole or the attractive
    ``-inf`` branch of ``a / d``.
    """
    d_clamped = ca.fmax(d, floor)
    return a / d_clamped - (a / floor**2) * ca.fmin(d - floor, 0.0)


# ----------------------------------------------------------------------------------------------
# geometry


def lateral_coordinate(x: Expr, y: Expr, px: Expr, py: Expr, phi: Expr) -> Expr:
    """Signed lateral position of ``(x, y)`` relative to the point ``(px, py)`` with tangent
    angle ``phi``, positive to the left [m].

    This is the paper's ``y^ev(x, p) - p_y^ev(p)`` (eq. ``cordinate transform of rd``): the
    difference of the two points' lateral coordinates in the heading-angle-paralleled frame.
    Deviation: the paper writes that coordinate as ``p_x sin(phi) + p_y cos(phi)``, a rotation
    by ``+phi``; bringing a road of heading ``phi`` onto the x-axis is a rotation by ``-phi``,
    ``-p_x sin(phi) + p_y cos(phi)`` (the two agree only for ``phi = 0``; the authors' code uses
    the correct one).
    """
    return -(x - px) * ca.sin(phi) + (y - py) * ca.cos(phi)


def line_gap(ego_lat: Expr, line_lat: Expr, side: int) -> Expr:
    """Distance ``s_R`` from the ego to a lane line on its free side (positive = not crossed).

    ``ego_lat`` and ``line_lat`` are lateral coordinates in the same frame (see
    ``lateral_coordinate``); ``side`` is +1 for a line on the ego's left, -1 on its right
    (eq. ``cordinate transform of rd`` with the line at ``p_y^ev +- w_R/2``).
    """
    if side not in (1, -1):
        raise ValueError(f"side must be +1 (left) or -1 (right), got {side!r}")
    return side * (line_lat - ego_lat)


def ego_circles(
    x: Expr, y: Expr, yaw: Expr, cfg: PotentialConfig
) -> tuple[tuple[Expr, Expr], tuple[Expr, Expr]]:
    """Front and rear circle centres of a vehicle, eq. ``CalcCircleCenters``:
    ``(x, y) +- r_V (cos yaw, sin yaw)``."""
    dx, dy = cfg.r_v * ca.cos(yaw), cfg.r_v * ca.sin(yaw)
    return (x + dx, y + dy), (x - dx, y - dy)


def vpf_offsets(lane_width: float, cfg: PotentialConfig) -> float:
    """Lateral offset ``r_g = w_R/2 + r_offset`` of the VPF's two virtual non-crossable lines
    from the lane centre [m] (Sec. IV-A-6); the lines themselves are ordinary ``f_nr`` lines."""
    if not lane_width > 0:
        raise ValueError(f"lane_width must be positive, got {lane_width!r}")
    return lane_width / 2.0 + cfg.r_offset


# ----------------------------------------------------------------------------------------------
# lane markings


def f_nr(s: Expr, cfg: PotentialConfig) -> Expr:
    """Non-crossable lane marking field, eq. ``eq:NR_Def``, made C1.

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
    middle = a / _pow(s_mid, b) - e_s + k * (s_mid - hi)
    return middle + slope_lo * ca.fmin(s - lo, 0.0)


def f_cr(d: Expr, cfg: PotentialConfig) -> Expr:
    """Crossable (broken) lane marking field, eq. ``CR-PF``: ``a_CR (|d| - b_CR)^2`` inside
    ``|d| < b_CR``, else 0.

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


# ----------------------------------------------------------------------------------------------
# traffic participants


def f_ve(
    ego_xy_yaw: Any,
    agent_x: Expr,
    agent_y: Expr,
    agent_yaw: Expr,
    cfg: PotentialConfig,
    r_a: Expr | None = None,
    r_b: Expr | None = None,
    inflate: Expr = 0.0,
) -> Expr:
    """Ellipse-wrapped vehicle field, eq. ``Vehicle_PF_ellip``, summed over the ego's circles.

    For each ego circle centre the offset to the agent's centre is rotated into the agent's
    heading frame (longitudinal ``l``, lateral ``t``) and
    ``F = a_V (r_a r_b)^2 / ((r_a r_b)^2 (q + eps_q))^b_V`` with ``q = l^2/r_a^2 + t^2/r_b^2``,
    which is the paper's ``a_V (r_a r_b)^2 / (r_b^2 l^2 + r_a^2 t^2)^b_V`` when ``eps_q = 0``.
    It is evaluated in that division-free form, so a zero-size ellipse (``r_a = r_b = 0``, e.g.
    an unused OCP slot) gives exactly 0 rather than ``nan``.

    ``r_a``/``r_b`` default to the config's (per-agent sizes may be passed, also as symbols);
    ``inflate`` [m] widens both semi-axes, e.g. by the prediction's position uncertainty.

    Deviations: the rotation into the agent's frame (the paper's formula uses map-frame
    offsets, which only describes an agent heading along +x; the authors' code rotates), and
    ``eps_q`` (the paper's field is singular at ``q = 0``).
    """
    _check_non_negative_if_numeric("r_a", r_a)
    _check_non_negative_if_numeric("r_b", r_b)
    _check_non_negative_if_numeric("inflate", inflate)
    ra = (cfg.r_a if r_a is None else r_a) + inflate
    rb = (cfg.r_b if r_b is None else r_b) + inflate
    ra2, rb2 = ra * ra, rb * rb
    num = ra2 * rb2
    c, s = ca.cos(agent_yaw), ca.sin(agent_yaw)
    total: Expr = 0.0
    for cx, cy in ego_circles(*_pose(ego_xy_yaw), cfg):
        dx, dy = cx - agent_x, cy - agent_y
        lon = c * dx + s * dy
        lat = -s * dx + c * dy
        # (r_a r_b)^2 (q + eps_q), with q = lon^2/r_a^2 + lat^2/r_b^2, without dividing by sizes
        den = rb2 * lon * lon + ra2 * lat * lat + cfg.eps_q * num
        total = total + cfg.a_v * num / (_pow(den, cfg.b_v) + _TINY)
    return total


def f_vc(
    ego_xy_yaw: Any, agent_x: Expr, agent_y: Expr, agent_yaw: Expr, cfg: PotentialConfig
) -> Expr:
    """Double-circle vehicle field, eq. ``Vehicle_PF``: ``a_V / (d^2 + eps_d2)^b_V`` summed over
    the 2x2 pairs of ego and agent circle centres (eq. ``CalcCircleCenters``).

    Deviation: ``eps_d2`` guards the pole of the paper's ``a_V / d^(2 b_V)`` at coincident
    centres.
    """
    agent = ego_circles(agent_x, agent_y, agent_yaw, cfg)
    total: Expr = 0.0
    for ex, ey in ego_circles(*_pose(ego_xy_yaw), cfg):
        for ax, ay in agent:
            d2 = (ex - ax) ** 2 + (ey - ay) ** 2
            total = total + cfg.a_v / _pow(d2 + cfg.eps_d2, cfg.b_v)
    return total


def f_ttc(
    ego_state: Any,
    lead_x: Expr,
    lead_y: Expr,
    lead_vx: Expr,
    lead_vy: Expr,
    cfg: PotentialConfig,
) -> Expr:
    """Time-to-collision field of the leading vehicle (Sec. IV-A-3), without its ``F_Vl``.

    ``F_TTC = a_T (exp(b_T (t_alarm^2 - TTC^2)) - 1)`` with ``TTC^2 = d^2 / v_c^2``, ``d`` the
    ego-leader centre distance and ``v_c`` the closing speed: the ego's ``vx`` (body frame,
    ``ego_state[3]``) minus the leader's world-frame velocity ``(lead_vx, lead_vy)`` projected on
    the ego's heading ``ego_state[2]``.

    The paper's ``F_TTC`` also contains ``F_Vl``, the leader's ellipse field; the OCP adds that
    through ``f_ve`` with the other vehicles, so it is left out here to avoid counting it twice.

    Deviations: ``v_c`` is replaced by its smooth positive part
    ``v_+ = (v_c + sqrt(v_c^2 + v_eps^2)) / 2`` and the denominator by ``v_+^2 + v_eps^2``.
    The paper's ratio is singular at ``v_c = 0`` and, for a receding leader (``v_c < 0``),
    treats it like an approaching one; the authors' code switches to 0 there, a jump from about
    ``-a_T``. Here a receding or equally fast leader has a large TTC and the field tends
    smoothly to the constant ``-a_T``, which does not move the optimum (it only offsets the
    logged value; the paper keeps the ``-1`` so that large TTCs give a small negative field).
    The exponent is at most ``b_T t_alarm^2`` (``TTC^2 >= 0``), which the config bounds, so
    ``exp`` cannot overflow and needs no clip.
    """
    x, y, yaw = _pose(ego_state)
    vx = ego_state[3]
    v_lead = lead_vx * ca.cos(yaw) + lead_vy * ca.sin(yaw)
    v_c = vx - v_lead
    v_eps2 = cfg.v_eps * cfg.v_eps
    v_pos = 0.5 * (v_c + ca.sqrt(v_c * v_c + v_eps2))
    ttc2 = ((x - lead_x) ** 2 + (y - lead_y) ** 2) / (v_pos * v_pos + v_eps2)
    return cfg.a_t * (ca.exp(cfg.b_t * (cfg.t_alarm**2 - ttc2)) - 1.0)


def f_pd(
    ego_xy_yaw: Any, ped_x: Expr, ped_y: Expr, cfg: PotentialConfig, inflate: Expr = 0.0
) -> Expr:
    """Pedestrian field, eq. ``Pedestrian_PF``, summed over the ego's two circles:
    ``a_PD ((r_pd + inflate)^2 / (d^2 + eps_d2))^b_PD``.

    With ``r_pd = 1`` m and ``inflate = 0`` this is the paper's ``a_PD / d^(2 b_PD)`` up to the
    guard ``eps_d2`` (deviation: the paper's field is singular at the pedestrian). ``inflate``
    [m] widens the field's radius as in ``f_ve``. Which ego points the paper uses is not stated
    ("similar to F_VC"); both circles are used, as for vehicles.
    """
    _check_non_negative_if_numeric("inflate", inflate)
    r = cfg.r_pd + inflate
    total: Expr = 0.0
    for ex, ey in ego_circles(*_pose(ego_xy_yaw), cfg):
        d2 = (ex - ped_x) ** 2 + (ey - ped_y) ** 2
        total = total + cfg.a_pd * _pow(r * r / (d2 + cfg.eps_d2), cfg.b_pd)
    return total


# ----------------------------------------------------------------------------------------------
# traffic lights


def f_tl(
    ego_xy_yaw: Any,
    stop_px: Expr,
    stop_py: Expr,
    stop_phi: Expr,
    left_edge: Expr,
    right_edge: Expr,
    cfg: PotentialConfig,
    front_offset: Expr = 0.0,
) -> Expr:
    """Traffic-light field, eq. ``TL_equation``, without the light-state factor ``c_TL``
    (the OCP multiplies by its 0/1 parameter).

    ``a_TL1 / d_x + a_TL2 / d_yl + a_TL2 / d_yr`` where, in the frame of the stop line's centre
    ``(stop_px, stop_py)`` and the approach direction ``stop_phi``:

    * ``d_x``: distance along ``stop_phi`` from the ego's front point (the centre moved
      ``front_offset`` [m] along the ego's heading) to the stop line, positive before it;
    * ``d_yl = left_edge - e`` and ``d_yr = e - right_edge``: distances of the ego's centre
      (lateral coordinate ``e``) to the lane's edges, given as lateral offsets
      ``left_edge > 0 > right_edge`` [m] in that frame.

    Deviation: each ``a / d`` is continued below ``tl_floor`` by its tangent (``_barrier``).
    The paper's walls are poles, and past the stop line ``a_TL1 / d_x`` turns into an attractive
    ``-inf``; here the field stays finite, C1, and keeps rising past the line and the edges.
    """
    numeric_edges = isinstance(left_edge, int | float) and isinstance(right_edge, int | float)
    if numeric_edges and not left_edge > right_edge:
        raise ValueError("left_edge must be greater than right_edge")
    x, y, yaw = _pose(ego_xy_yaw)
    fx = x + front_offset * ca.cos(yaw)
    fy = y + front_offset * ca.sin(yaw)
    d_x = (stop_px - fx) * ca.cos(stop_phi) + (stop_py - fy) * ca.sin(stop_phi)
    e = lateral_coordinate(x, y, stop_px, stop_py, stop_phi)
    return (
        _barrier(d_x, cfg.a_tl1, cfg.tl_floor)
        + _barrier(left_edge - e, cfg.a_tl2, cfg.tl_floor)
        + _barrier(e - right_edge, cfg.a_tl2, cfg.tl_floor)
    )
