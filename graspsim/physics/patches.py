"""Convex pieces of a non-convex object's surface for MuJoCo's collision.

MuJoCo collides a mesh geom as its convex hull. For a non-convex object a
fingertip resting in a concavity would then touch the hull, not the surface.
:func:`surface_patches` cuts, around each contact, the mesh faces within
``radius`` of the contact point that are connected to the contact's face, and
returns their vertices plus one point ``radius / 2`` inside the surface (so the
patch hull is a solid lens, not a flat sheet). For a locally convex surface the
patch's hull is the surface; in a concavity it bridges it over at most
``radius`` (docs/physics.md).
"""

from __future__ import annotations

import numpy as np


def surface_patches(mesh, points, radius: float) -> list[np.ndarray]:
    """(m_k, 3) float vertex arrays [m], one per contact point.

    mesh : trimesh.Trimesh, object frame. points : (n, 3) float [m] contact points on
    the surface. radius : [m].
    """
    points = np.atleast_2d(np.asarray(points, float))
    centroids = np.asarray(mesh.triangles_center)
    tri = np.asarray(mesh.triangles)
    adjacency = np.asarray(mesh.face_adjacency)
    neighbours: list[list[int]] = [[] for _ in range(len(mesh.faces))]
    for a, b in adjacency:
        neighbours[a].append(int(b))
        neighbours[b].append(int(a))
    out = []
    for p in points:
        near = np.linalg.norm(tri - p, axis=2).min(axis=1) <= radius
        start = int(np.argmin(np.linalg.norm(centroids - p, axis=1)))
        seen = {start}
        stack = [start]
        while stack:
            f = stack.pop()
            for g in neighbours[f]:
                if g not in seen and near[g]:
                    seen.add(g)
                    stack.append(g)
        faces = np.fromiter(seen, int)
        verts = np.unique(np.asarray(mesh.faces)[faces].ravel())
        normal = np.asarray(mesh.face_normals[start], float)
        inner = p - 0.5 * radius * normal
        out.append(np.vstack([np.asarray(mesh.vertices)[verts], inner]))
    return out
