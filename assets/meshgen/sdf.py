"""Signed distance primitives and operators for the built-in objects.

Every primitive takes query points ``p : (n, 3) float, metres`` and returns
``(n,) float, metres``: negative inside, positive outside. Several are bounds
rather than exact distances (ellipsoids, tapered capsules, smooth unions); only
the zero level set matters, since the surface is extracted by marching cubes.
All operations are plain numpy, so the result is the same bit for bit on every
run.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np


def sphere(p: np.ndarray, centre: Sequence[float], radius: float) -> np.ndarray:
    """Ball of ``radius`` [m] around ``centre`` (3,) [m]."""
    return np.linalg.norm(p - np.asarray(centre, float), axis=1) - radius


def ellipsoid(
    p: np.ndarray,
    centre: Sequence[float],
    radii: Sequence[float],
    rotation: np.ndarray | None = None,
) -> np.ndarray:
    """Ellipsoid with semi-axes ``radii`` (3,) [m]; ``rotation`` (3, 3) maps local to world axes."""
    q = p - np.asarray(centre, float)
    if rotation is not None:
        q = q @ np.asarray(rotation, float)
    r = np.asarray(radii, float)
    k0 = np.linalg.norm(q / r, axis=1)
    k1 = np.linalg.norm(q / (r * r), axis=1)
    return k0 * (k0 - 1.0) / np.maximum(k1, 1e-12)


def capsule(
    p: np.ndarray, a: Sequence[float], b: Sequence[float], ra: float, rb: float | None = None
) -> np.ndarray:
    """Segment ``a``-``b`` (3,) [m] swept by a radius going linearly from ``ra`` to ``rb`` [m]."""
    a = np.asarray(a, float)
    ab = np.asarray(b, float) - a
    t = np.clip(((p - a) @ ab) / (ab @ ab), 0.0, 1.0)
    r = ra if rb is None else ra + (rb - ra) * t
    return np.linalg.norm(p - a - t[:, None] * ab, axis=1) - r


def tube(p: np.ndarray, points: np.ndarray, radii: np.ndarray, k: float = 0.0) -> np.ndarray:
    """A tapered tube along the polyline ``points`` (m, 3) [m] with ``radii`` (m,) [m] at its nodes;
    the segments are joined by a smooth union of blend radius ``k`` [m]."""
    parts = [capsule(p, points[i], points[i + 1], radii[i], radii[i + 1]) for i in range(len(points) - 1)]
    return union(parts, k)


def polygon2d(q: np.ndarray, poly: np.ndarray) -> np.ndarray:
    """Signed distance of planar points ``q`` (n, 2) to the closed polygon ``poly`` (m, 2) [m]."""
    d2 = np.full(len(q), np.inf)
    inside = np.zeros(len(q), bool)
    for i in range(len(poly)):
        a, b = poly[i], poly[(i + 1) % len(poly)]
        e = b - a
        w = q - a
        t = np.clip((w @ e) / (e @ e), 0.0, 1.0)
        d2 = np.minimum(d2, np.sum((w - t[:, None] * e) ** 2, axis=1))
        crosses = (a[1] > q[:, 1]) != (b[1] > q[:, 1])
        with np.errstate(divide="ignore", invalid="ignore"):
            x_at = a[0] + (q[:, 1] - a[1]) * e[0] / e[1]
        inside ^= crosses & (q[:, 0] < x_at)
    return np.where(inside, -1.0, 1.0) * np.sqrt(d2)


def extrude(d2: np.ndarray, h: np.ndarray, half: float, rounding: float) -> np.ndarray:
    """Extrude a planar distance ``d2`` (n,) to half-thickness ``half`` [m] along the
    out-of-plane coordinate ``h`` (n,) [m], with edges rounded by ``rounding`` [m] (< half)."""
    wx = d2 + rounding
    wy = np.abs(h) - half + rounding
    outside = np.hypot(np.maximum(wx, 0.0), np.maximum(wy, 0.0))
    return np.minimum(np.maximum(wx, wy), 0.0) + outside - rounding


def box(p: np.ndarray, centre: Sequence[float], half: Sequence[float], rotation: np.ndarray | None = None) -> np.ndarray:
    """Box of half-extents ``half`` (3,) [m]; ``rotation`` (3, 3) maps local to world axes."""
    q = p - np.asarray(centre, float)
    if rotation is not None:
        q = q @ np.asarray(rotation, float)
    w = np.abs(q) - np.asarray(half, float)
    return np.linalg.norm(np.maximum(w, 0.0), axis=1) + np.minimum(w.max(axis=1), 0.0)


def smooth_union(a: np.ndarray, b: np.ndarray, k: float) -> np.ndarray:
    """Polynomial smooth minimum of two distances with blend radius ``k`` [m] (0: plain union)."""
    if k <= 0:
        return np.minimum(a, b)
    h = np.clip(0.5 + 0.5 * (b - a) / k, 0.0, 1.0)
    return b + (a - b) * h - k * h * (1.0 - h)


def union(parts: Sequence[np.ndarray], k: float = 0.0) -> np.ndarray:
    """Smooth union of several distances, folded left to right."""
    d = parts[0]
    for part in parts[1:]:
        d = smooth_union(d, part, k)
    return d


def subtract(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """The solid of ``a`` minus the solid of ``b``."""
    return np.maximum(a, -b)


def rot_z(angle: float) -> np.ndarray:
    """(3, 3) rotation by ``angle`` [rad] about z."""
    c, s = np.cos(angle), np.sin(angle)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def rot_y(angle: float) -> np.ndarray:
    """(3, 3) rotation by ``angle`` [rad] about y."""
    c, s = np.cos(angle), np.sin(angle)
    return np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])


def rot_x(angle: float) -> np.ndarray:
    """(3, 3) rotation by ``angle`` [rad] about x."""
    c, s = np.cos(angle), np.sin(angle)
    return np.array([[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]])
