"""Wrenches of forces at points, in the plane (R^3) and in space (R^6).

A force ``f`` at ``p`` about origin ``o`` gives ``w = [f ; (p - o) x f]``; in 2D
the torque is the scalar ``px*fy - py*fx`` (measure.md, "Wrenches").
"""

from __future__ import annotations

import numpy as np


def wrench_dim(dim: int) -> int:
    """Size of a wrench for points of dimension ``dim`` (2 -> 3, 3 -> 6)."""
    return 3 if dim == 2 else 6


def wrenches(points: np.ndarray, forces: np.ndarray, origin: np.ndarray) -> np.ndarray:
    """Wrenches of forces at points.

    points, forces : (k, dim) float, metres and newtons; origin : (dim,) float.
    Returns (k, 3) for dim 2 or (k, 6) for dim 3.
    """
    r = np.asarray(points, float) - np.asarray(origin, float)
    f = np.asarray(forces, float)
    if r.shape[-1] == 2:
        tau = r[..., 0] * f[..., 1] - r[..., 1] * f[..., 0]
        return np.concatenate([f, tau[..., None]], axis=-1)
    out = np.empty(r.shape[:-1] + (6,))
    out[..., :3] = f
    # r x f by components (np.cross's own formula, without its temporaries)
    np.multiply(r[..., 1], f[..., 2], out=out[..., 3])
    out[..., 3] -= r[..., 2] * f[..., 1]
    np.multiply(r[..., 2], f[..., 0], out=out[..., 4])
    out[..., 4] -= r[..., 0] * f[..., 2]
    np.multiply(r[..., 0], f[..., 1], out=out[..., 5])
    out[..., 5] -= r[..., 1] * f[..., 0]
    return out


def wrench_map(point: np.ndarray, origin: np.ndarray) -> np.ndarray:
    """Matrix ``W`` with ``W @ f`` the wrench of force ``f`` at ``point``.

    Returns (3, 2) in 2D or (6, 3) in 3D.
    """
    r = np.asarray(point, float) - np.asarray(origin, float)
    if r.shape[0] == 2:
        return np.array([[1.0, 0.0], [0.0, 1.0], [-r[1], r[0]]])
    return np.array([[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0],
                     [0.0, -r[2], r[1]], [r[2], 0.0, -r[0]], [-r[1], r[0], 0.0]])
