"""Seeded objects and grasps shared by the measure tests."""

from __future__ import annotations

import numpy as np
import trimesh

import graspsim as g


def meshes() -> dict[str, trimesh.Trimesh]:
    """Small closed meshes: convex and non-convex."""
    box = trimesh.creation.box((0.1, 0.06, 0.04))
    ell = trimesh.creation.icosphere(1, 0.05)
    ell.apply_scale([1.0, 0.7, 0.5])
    torus = trimesh.creation.torus(0.05, 0.02, major_sections=12, minor_sections=8)
    L = _l_prism()  # non-convex
    return {"box": box, "ellipsoid": ell, "torus": torus, "L": L}


def _l_prism() -> trimesh.Trimesh:
    """An L-shaped prism built without shapely: an L polygon extruded by hand."""
    xy = np.array([(0, 0), (0.08, 0), (0.08, 0.03), (0.03, 0.03), (0.03, 0.08), (0, 0.08)], float)
    n = len(xy)
    v = np.vstack([np.c_[xy, np.zeros(n)], np.c_[xy, np.full(n, 0.03)]])
    # cap triangulation of the L (fan from vertex 3, the reflex corner, is valid)
    cap = [(3, 4, 5), (3, 5, 0), (3, 0, 1), (3, 1, 2)]
    faces = [(a, c, b) for a, b, c in cap] + [(a + n, b + n, c + n) for a, b, c in cap]
    for i in range(n):
        j = (i + 1) % n
        faces += [(i, j, j + n), (i, j + n, i + n)]
    m = trimesh.Trimesh(v, faces, process=True)
    trimesh.repair.fix_normals(m)
    return m


def random_contacts(mesh: trimesh.Trimesh, rng, n: int, mu=(0.1, 0.8), force=(0.5, 2.0)) -> list:
    """``n`` contacts at random points of random faces, with that face's outward normal."""
    out = []
    for _ in range(n):
        f = int(rng.integers(len(mesh.faces)))
        w = rng.dirichlet([1.0, 1.0, 1.0])
        p = w @ mesh.triangles[f]
        out.append(g.Contact(p, mesh.face_normals[f], rng.uniform(*mu), rng.uniform(*force)))
    return out


def random_polygon_contacts(xy: np.ndarray, rng, n: int, mu=(0.1, 0.8)) -> list:
    ows = g.ObjectWrenchSpace.from_polygon(xy)
    out = []
    for _ in range(n):
        e = int(rng.integers(len(xy)))
        a, b = xy[e], xy[(e + 1) % len(xy)]
        p = a + rng.uniform(0.05, 0.95) * (b - a)
        out.append(g.Contact(p, ows.face_normals[e], rng.uniform(*mu), rng.uniform(0.5, 2.0)))
    return out


def grasp_cases(count: int, seed: int = 0):
    """Yield ``(name, mesh, contacts, edges)`` for ``count`` seeded 3D grasps (2-5 contacts, 3-12 edges)."""
    rng = np.random.default_rng(seed)
    ms = list(meshes().items())
    for i in range(count):
        name, mesh = ms[i % len(ms)]
        n = int(rng.integers(2, 6))
        s = int(rng.integers(3, 13))
        yield name, mesh, random_contacts(mesh, rng, n), s


# a non-convex planar polygon (a U) and a convex one
U_SHAPE = np.array([(0, 0), (0.06, 0), (0.06, 0.05), (0.045, 0.05), (0.045, 0.015), (0.015, 0.015),
                    (0.015, 0.05), (0, 0.05)], float)
SQUARE = np.array([(0, 0), (0.04, 0), (0.04, 0.04), (0, 0.04)], float)


def physics_box():
    """The hand-checkable physics case's object: a 10 cm cube with a corner at the origin [m]."""
    box = trimesh.creation.box(extents=(0.1, 0.1, 0.1))
    box.apply_translation([0.05, 0.05, 0.05])
    return box


def physics_contacts(mu: float = 0.5):
    """One fingertip against two on the opposite face of :func:`physics_box` (two alone would
    leave the turn about the line through them free): force closure, 1 N each."""
    return [g.Contact([0.0, 0.05, 0.05], [-1, 0, 0], mu, 1.0), g.Contact([0.1, 0.03, 0.05], [1, 0, 0], mu, 1.0),
            g.Contact([0.1, 0.07, 0.05], [1, 0, 0], mu, 1.0)]
