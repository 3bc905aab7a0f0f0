"""Footprints in the map frame: oriented rectangles, their overlap and distance, wheel points.

A footprint is a ``(4, 2)`` array of corners, counter-clockwise, in the map frame [m]. Overlap is
decided by the separating-axis theorem: two convex polygons are disjoint exactly when their
projections onto one of their edge normals do not overlap; a rectangle has two distinct normals,
so two rectangles need four projections.
"""

from __future__ import annotations

import math

import numpy as np


def rectangle(x: float, y: float, yaw: float, length: float, width: float) -> np.ndarray:
    """Corners of a ``length`` x ``width`` rectangle centred at ``(x, y)`` heading ``yaw``.

    Order: front-left, rear-left, rear-right, front-right (counter-clockwise) [m].
    """
    c, s = math.cos(yaw), math.sin(yaw)
    hl, hw = 0.5 * length, 0.5 * width
    local = np.array([[hl, hw], [-hl, hw], [-hl, -hw], [hl, -hw]])
    rot = np.array([[c, -s], [s, c]])
    return local @ rot.T + np.array([x, y])


def rectangles(poses: np.ndarray, lengths: np.ndarray, widths: np.ndarray) -> np.ndarray:
    """Vectorised ``rectangle``: ``poses`` (n, 3) ``[x, y, yaw]`` -> corners (n, 4, 2)."""
    poses = np.asarray(poses, dtype=float).reshape(-1, 3)
    c, s = np.cos(poses[:, 2]), np.sin(poses[:, 2])
    hl = 0.5 * np.asarray(lengths, dtype=float).reshape(-1)
    hw = 0.5 * np.asarray(widths, dtype=float).reshape(-1)
    sign_l = np.array([1.0, -1.0, -1.0, 1.0])
    sign_w = np.array([1.0, 1.0, -1.0, -1.0])
    lx = sign_l[None, :] * hl[:, None]  # (n, 4) along the heading
    ly = sign_w[None, :] * hw[:, None]  # (n, 4) to the left
    x = poses[:, 0:1] + lx * c[:, None] - ly * s[:, None]
    y = poses[:, 1:2] + lx * s[:, None] + ly * c[:, None]
    return np.stack([x, y], axis=-1)


def wheel_points(x: float, y: float, yaw: float, lf: float, lr: float, width: float
                 ) -> np.ndarray:
    """Front-left, front-right, rear-left, rear-right wheel contact points (4, 2) [m].

    The wheels sit on the axles (``lf`` ahead of and ``lr`` behind the centre) at the body's
    sides: the widest track the vehicle can have, so a wheel "on the line" is never missed.
    """
    c, s = math.cos(yaw), math.sin(yaw)
    hw = 0.5 * width
    local = np.array([[lf, hw], [lf, -hw], [-lr, hw], [-lr, -hw]])
    return local @ np.array([[c, s], [-s, c]]) + np.array([x, y])


def _axes(corners: np.ndarray) -> np.ndarray:
    """The two edge normals of rectangles (..., 4, 2) -> (..., 2, 2), unit length."""
    e = np.stack([corners[..., 1, :] - corners[..., 0, :],
                  corners[..., 2, :] - corners[..., 1, :]], axis=-2)
    n = np.stack([-e[..., 1], e[..., 0]], axis=-1)
    norm = np.linalg.norm(n, axis=-1, keepdims=True)
    # Degenerate (zero-size) footprints keep a finite axis; their projection is then a point.
    return n / np.where(norm > 0.0, norm, 1.0)


def overlaps(a: np.ndarray, others: np.ndarray) -> np.ndarray:
    """Which of ``others`` (n, 4, 2) overlap rectangle ``a`` (4, 2): bool (n,).

    Touching (zero-depth contact) is not overlap: a contact must have positive depth.
    """
    others = np.asarray(others, dtype=float).reshape(-1, 4, 2)
    if len(others) == 0:
        return np.zeros(0, dtype=bool)
    a = np.asarray(a, dtype=float)
    axes = np.concatenate([np.broadcast_to(_axes(a), (len(others), 2, 2)), _axes(others)],
                          axis=1)  # (n, 4, 2)
    pa = np.einsum("kj,nij->nik", a, axes)  # (n, 4 axes, 4 corners)
    pb = np.einsum("nkj,nij->nik", others, axes)
    separated = (pa.max(axis=2) <= pb.min(axis=2)) | (pb.max(axis=2) <= pa.min(axis=2))
    return ~separated.any(axis=1)


def overlap(a: np.ndarray, b: np.ndarray) -> bool:
    """Do rectangles ``a`` and ``b`` (4, 2) overlap with positive depth?"""
    return bool(overlaps(a, np.asarray(b)[None])[0])


def _point_segment_distance(p: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Distance of points p (..., 2) to segments a-b (..., 2), broadcasting."""
    d = b - a
    dd = np.einsum("...j,...j->...", d, d)
    t = np.einsum("...j,...j->...", p - a, d) / np.where(dd > 0.0, dd, 1.0)
    t = np.clip(t, 0.0, 1.0)
    q = a + t[..., None] * d
    return np.linalg.norm(p - q, axis=-1)


def distances(a: np.ndarray, others: np.ndarray, hit: np.ndarray | None = None) -> np.ndarray:
    """Clearance between rectangle ``a`` (4, 2) and each of ``others`` (n, 4, 2) [m]; 0 where
    they overlap (``hit``: ``overlaps(a, others)`` when the caller has it already).

    Two disjoint convex polygons are closest at a vertex of one and an edge of the other, so the
    minimum over vertex-edge pairs both ways is exact.
    """
    others = np.asarray(others, dtype=float).reshape(-1, 4, 2)
    if len(others) == 0:
        return np.zeros(0)
    a = np.asarray(a, dtype=float)
    a_next = np.roll(a, -1, axis=0)
    o_next = np.roll(others, -1, axis=1)
    # a's vertices (4) against the others' edges (n, 4): (n, 4, 4)
    d1 = _point_segment_distance(a[None, :, None, :], others[:, None, :, :], o_next[:, None, :, :])
    # the others' vertices against a's edges
    d2 = _point_segment_distance(others[:, :, None, :], a[None, None, :, :],
                                 a_next[None, None, :, :])
    d = np.minimum(d1.min(axis=(1, 2)), d2.min(axis=(1, 2)))
    return np.where(overlaps(a, others) if hit is None else hit, 0.0, d)
