"""Implicit solid -> closed, outward-oriented triangle mesh (marching cubes + cleaning)."""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
from skimage.measure import marching_cubes

Sdf = Callable[[np.ndarray], np.ndarray]


def mesh_sdf(sdf: Sdf, lower: np.ndarray, upper: np.ndarray, step: float) -> tuple[np.ndarray, np.ndarray]:
    """Mesh the zero level set of ``sdf`` inside the box ``lower``..``upper`` (3,) [m].

    The grid has spacing ``step`` [m] and one empty cell of padding on every side,
    so the surface is closed whenever the solid lies inside the box.

    Returns ``vertices (n, 3) float [m]`` and ``faces (m, 3) int`` with outward
    normals (positive enclosed volume) and no duplicate vertex or zero-area face.
    """
    lower = np.asarray(lower, float) - 2 * step
    upper = np.asarray(upper, float) + 2 * step
    counts = np.ceil((upper - lower) / step).astype(int) + 1
    axes = [lower[k] + step * np.arange(counts[k]) for k in range(3)]
    grid = np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, 3)
    values = sdf(grid).reshape(counts)
    if values[0].min() <= 0 or values[-1].min() <= 0 or values[:, 0].min() <= 0 or values[:, -1].min() <= 0 \
            or values[:, :, 0].min() <= 0 or values[:, :, -1].min() <= 0:
        raise ValueError("the solid touches the meshing box: enlarge the bounds")
    verts, faces, _, _ = marching_cubes(values, level=0.0, spacing=(step, step, step), allow_degenerate=False)
    verts = verts.astype(np.float64) + lower
    faces = faces.astype(np.int64)
    verts, faces = _weld(verts, faces)
    if _volume(verts, faces) < 0:
        faces = faces[:, ::-1].copy()
    return verts, faces


def _weld(verts: np.ndarray, faces: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Merge bit-identical vertices, drop faces that became degenerate, drop unused vertices."""
    uniq, inverse = np.unique(verts, axis=0, return_inverse=True)
    faces = inverse.reshape(-1)[faces]
    ok = (faces[:, 0] != faces[:, 1]) & (faces[:, 1] != faces[:, 2]) & (faces[:, 2] != faces[:, 0])
    faces = faces[ok]
    used = np.unique(faces)
    remap = np.full(len(uniq), -1, np.int64)
    remap[used] = np.arange(len(used))
    return uniq[used], remap[faces]


def _volume(verts: np.ndarray, faces: np.ndarray) -> float:
    """Signed enclosed volume [m^3] (positive for outward normals)."""
    a, b, c = verts[faces[:, 0]], verts[faces[:, 1]], verts[faces[:, 2]]
    return float(np.sum(a * np.cross(b, c)) / 6.0)
