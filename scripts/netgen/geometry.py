"""Plan-view geometry of the generated networks: poses, lines and arcs, junction fillets.

Headings are radians counter-clockwise from +x (the OpenDRIVE frame); a ``PlanView`` is a
reference line of consecutive lines and arcs whose end pose is exact.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

EPS = 1e-9
"""Curvatures below this are a straight line; marks this close to a section start belong to it."""


def wrap(angle: float) -> float:
    """Wrap an angle to (-pi, pi]."""
    angle = math.fmod(angle + math.pi, 2.0 * math.pi)
    if angle <= 0.0:
        angle += 2.0 * math.pi
    return angle - math.pi


@dataclass(frozen=True)
class Pose:
    """A point with heading (radians, CCW from +x)."""

    x: float
    y: float
    hdg: float

    def ahead(self, dist: float) -> Pose:
        return Pose(
            self.x + dist * math.cos(self.hdg), self.y + dist * math.sin(self.hdg), self.hdg
        )

    def right(self, dist: float) -> Pose:
        """Shift ``dist`` metres to the right of the heading (negative: left)."""
        return Pose(
            self.x + dist * math.sin(self.hdg), self.y - dist * math.cos(self.hdg), self.hdg
        )

    def reversed(self) -> Pose:
        return Pose(self.x, self.y, wrap(self.hdg + math.pi))


@dataclass(frozen=True)
class Segment:
    """One planView geometry: a line (curvature 0) or an arc."""

    length: float
    curvature: float = 0.0


@dataclass
class PlanView:
    """Reference line built from consecutive lines and arcs."""

    start: Pose
    segments: list[Segment] = field(default_factory=list)

    def line(self, length: float) -> PlanView:
        if length > 1e-6:
            self.segments.append(Segment(length))
        return self

    def arc(self, radius: float, angle_deg: float) -> PlanView:
        """Arc of ``radius``; positive angle turns left (CCW), negative turns right."""
        angle = math.radians(angle_deg)
        self.segments.append(Segment(radius * abs(angle), math.copysign(1.0 / radius, angle)))
        return self

    @property
    def length(self) -> float:
        return sum(seg.length for seg in self.segments)

    def geometries(self) -> list[tuple[float, Pose, Segment]]:
        """(s, start pose, segment) of every geometry record."""
        out = []
        s, pose = 0.0, self.start
        for seg in self.segments:
            out.append((s, pose, seg))
            pose = advance(pose, seg)
            s += seg.length
        return out

    def pose_at(self, s: float) -> Pose:
        for s0, pose, seg in self.geometries():
            if s <= s0 + seg.length + 1e-9:
                return advance(pose, Segment(max(0.0, s - s0), seg.curvature))
        raise ValueError(f"s={s} beyond reference line length {self.length}")

    @property
    def end(self) -> Pose:
        return self.pose_at(self.length)


def advance(pose: Pose, seg: Segment) -> Pose:
    """Pose after driving along ``seg`` from ``pose`` (exact for lines and arcs)."""
    if abs(seg.curvature) < EPS:
        return pose.ahead(seg.length)
    k, h0 = seg.curvature, pose.hdg
    h1 = h0 + k * seg.length
    return Pose(
        pose.x + (math.sin(h1) - math.sin(h0)) / k,
        pose.y + (math.cos(h0) - math.cos(h1)) / k,
        wrap(h1),
    )


def fillet(a: Pose, b: Pose, max_radius: float = math.inf) -> PlanView:
    """Reference line from pose ``a`` to pose ``b`` using line + arc + line.

    The arc is tangent to both heading rays (largest radius up to ``max_radius``);
    parallel opposite headings give a half circle (U-turn), equal headings a line.
    """
    pv = PlanView(a)
    delta = wrap(b.hdg - a.hdg)
    wx, wy = b.x - a.x, b.y - a.y
    ca, sa = math.cos(a.hdg), math.sin(a.hdg)
    along, left = wx * ca + wy * sa, -wx * sa + wy * ca
    if abs(delta) < 1e-6:
        if abs(left) > 1e-6 or along <= 0.0:
            raise ValueError("collinear poses required for a straight connection")
        pv.line(along)
    elif abs(abs(delta) - math.pi) < 1e-6:
        # U-turn: half circle whose diameter is the lateral gap; lines take the rest.
        radius = abs(left) / 2.0
        pv.line(along).arc(radius, math.copysign(180.0, left)).line(-along)
    else:
        cb, sb = math.cos(b.hdg), math.sin(b.hdg)
        det = math.sin(delta)  # cross(dir_a, dir_b)
        t = (wx * sb - wy * cb) / det  # distance a -> tangent intersection
        u = (ca * wy - sa * wx) / det  # distance tangent intersection -> b
        if t <= 0.0 or u <= 0.0:
            raise ValueError(f"no fillet between {a} and {b} (t={t:.2f}, u={u:.2f})")
        tan_half = math.tan(abs(delta) / 2.0)
        tangent = min(t, u, max_radius * tan_half)
        pv.line(t - tangent).arc(tangent / tan_half, math.degrees(delta)).line(u - tangent)
    end = pv.end
    if math.hypot(end.x - b.x, end.y - b.y) > 1e-6 or abs(wrap(end.hdg - b.hdg)) > 1e-6:
        raise AssertionError(f"fillet missed its target: {end} != {b}")
    return pv


def polar(radius: float, angle_deg: float) -> tuple[float, float]:
    a = math.radians(angle_deg)
    return radius * math.cos(a), radius * math.sin(a)


def inbound_plan(angle_deg: float, inner: float, length: float) -> PlanView:
    """Straight arm along the ray at ``angle_deg``, driven towards the centre:
    starts ``inner + length`` from the origin and ends ``inner`` from it."""
    x, y = polar(inner + length, angle_deg)
    return PlanView(Pose(x, y, wrap(math.radians(angle_deg + 180.0)))).line(length)
