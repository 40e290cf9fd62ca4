"""Convex pieces of a non-convex object's surface for MuJoCo's collision.

MuJoCo collides a mesh geom as its convex hull. For a non-convex object a
fingertip resting in a concavity would then touch the hull, not the surface.

:func:`exact_pieces` (collision mode "surface", the default for non-convex meshes)
groups the faces near each contact into pieces in convex position, so each piece's
outer faces are the mesh's own faces: the fingertip sees the true surface (depth
and normal errors measured in docs/collision.md).

:func:`surface_patches` (collision mode "patches", the older scheme) cuts, around each contact, the mesh faces within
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


#: faces more out of convex position than this still join one piece [m] (the piece's hull
#: then deviates from the mesh by at most this: the depth error it can add)
CONVEX_TOL = 1e-5
#: the faces of one exact piece differ by at most this angle from its first face [rad]
PIECE_SPREAD = np.radians(60.0)
#: depth of the piece's inner point below the surface [m] (less on thin parts, see below)
PIECE_DEPTH = 0.002
#: faces within this distance of a contact get exact pieces [m] (collision mode "surface"):
#: 8 x the strict hold test's 0.5 mm slip threshold
EXACT_REACH = 0.004


def _ray_hits(tri: np.ndarray, origin: np.ndarray, direction: np.ndarray) -> np.ndarray:
    """Distances t > 0 at which ``origin + t direction`` crosses triangles ``tri`` (k, 3, 3)."""
    e1, e2 = tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]
    pvec = np.cross(direction, e2)
    det = np.einsum("ij,ij->i", e1, pvec)
    ok = np.abs(det) > 1e-18
    inv = np.where(ok, 1.0 / np.where(ok, det, 1.0), 0.0)
    sv = origin - tri[:, 0]
    u = np.einsum("ij,ij->i", sv, pvec) * inv
    q = np.cross(sv, e1)
    v = (q @ direction) * inv
    t = np.einsum("ij,ij->i", e2, q) * inv
    hit = ok & (u >= 0) & (v >= 0) & (u + v <= 1) & (t > 0)
    return t[hit]


def exact_pieces(mesh, points, reach: float = EXACT_REACH) -> list[np.ndarray]:
    """Convex pieces whose outer faces ARE the mesh's faces near ``points``.

    mesh : trimesh.Trimesh, object frame [m]. points : (n, 3) contact points [m].
    reach : [m]; every face within this distance of a point is covered.

    The faces are grouped greedily (nearest to a contact first, growing over shared
    edges) into groups in convex position: every vertex of the group lies below
    every face plane of the group within :data:`CONVEX_TOL`, and no face turns more
    than :data:`PIECE_SPREAD` from the group's first face. Each group plus one inner
    point (:data:`PIECE_DEPTH` below its centre, at most 40 % of the part's thickness
    there so it never pokes out on the other side) is one convex piece. Its hull's
    outer faces are the mesh's faces, so a sphere touching them sees the true surface
    (depth and normal exact up to CONVEX_TOL); in a concavity the pieces meet at the
    crease instead of bridging it. Returns (m_k, 3) vertex arrays.
    """
    from trimesh.triangles import closest_point

    points = np.atleast_2d(np.asarray(points, float))
    tri = np.asarray(mesh.triangles, float)
    cent = tri.mean(axis=1)
    rad = np.linalg.norm(tri - cent[:, None], axis=2).max(axis=1)
    fn = np.asarray(mesh.face_normals, float)
    faces = np.asarray(mesh.faces)
    verts = np.asarray(mesh.vertices, float)
    dist = np.full(len(tri), np.inf)
    local = np.zeros(len(tri), bool)  # faces a ray from a piece can meet within PIECE_DEPTH
    for p in points:
        gap = np.linalg.norm(cent - p, axis=1) - rad
        local |= gap <= reach + 2 * PIECE_DEPTH
        cand = np.flatnonzero(gap <= reach)
        if len(cand):
            q = closest_point(tri[cand], np.broadcast_to(p, (len(cand), 3)))
            dist[cand] = np.minimum(dist[cand], np.linalg.norm(q - p, axis=1))
    local_tri, local_cent, local_rad = tri[local], cent[local], rad[local]
    chosen = np.flatnonzero(dist <= reach)
    order = chosen[np.lexsort((chosen, dist[chosen]))]
    todo = set(order.tolist())
    neighbours: dict[int, list[int]] = {}
    adj = np.asarray(mesh.face_adjacency)
    mask = np.zeros(len(tri), bool)
    mask[chosen] = True
    for a, b in adj[mask[adj[:, 0]] & mask[adj[:, 1]]].tolist():
        neighbours.setdefault(a, []).append(b)
        neighbours.setdefault(b, []).append(a)
    offsets = np.einsum("ij,ij->i", fn, tri[:, 0])
    out = []
    for seed in order.tolist():
        if seed not in todo:
            continue
        group, gverts = [seed], list(faces[seed])
        todo.discard(seed)
        frontier = list(neighbours.get(seed, []))
        while frontier:
            g = frontier.pop(0)
            if g not in todo or fn[g] @ fn[seed] < np.cos(PIECE_SPREAD):
                continue
            gf = np.array(group)
            ok = np.all(verts[faces[g]] @ fn[gf].T - offsets[gf] <= CONVEX_TOL)
            ok = ok and np.all(verts[gverts] @ fn[g] - offsets[g] <= CONVEX_TOL)
            if not ok:
                continue
            group.append(g)
            gverts.extend(v for v in faces[g] if v not in gverts)
            todo.discard(g)
            frontier.extend(neighbours.get(g, []))
        gf = np.array(group)
        pv = verts[np.array(gverts)]
        area = np.asarray(mesh.area_faces)[gf]
        normal = (fn[gf] * area[:, None]).sum(axis=0)
        normal /= np.linalg.norm(normal)
        centre = pv.mean(axis=0)
        span = float(np.linalg.norm(pv - centre, axis=1).max())
        near = np.linalg.norm(local_cent - centre, axis=1) - local_rad <= span + PIECE_DEPTH
        hits = _ray_hits(local_tri[near], centre - 1e-7 * normal, -normal)
        depth = min(PIECE_DEPTH, 0.4 * float(hits.min())) if len(hits) else PIECE_DEPTH
        out.append(np.vstack([pv, centre - depth * normal]))
    return out
