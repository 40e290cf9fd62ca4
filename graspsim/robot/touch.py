"""Where a spherical fingertip really touches a mesh.

A contact target (point ``p`` on the surface, outward normal ``n``) puts the tip
sphere's centre at ``p + r n``. On a convex region the sphere then touches the
surface exactly at ``p``. In a concavity narrower than the tip (a groove, the
inside of a bend) the sphere at ``p + r n`` overlaps the mesh elsewhere: the
tip cannot touch ``p``. This module finds where it can.

* :func:`closest` -- exact closest point of the mesh to a point (vectorised over
  the faces near it; the faces are pruned with their bounding balls, so a query
  costs well under a millisecond on 10,000 faces).
* :func:`fit_touch` -- the resting pose: the tip comes in along the target's
  normal and stops at first touch, i.e. its centre ``c = p + s n`` backs off from
  ``s = r`` along ``n`` until the sphere no longer overlaps the mesh
  (``distance(c, mesh) = r``). The touch point is then the closest point ``q``
  and its normal ``(c - q) / |c - q|`` (the face normal inside a face, the
  sphere's own normal on an edge or vertex); on a convex region ``s = r`` and
  ``q = p``.
* :func:`touch_at` -- the touch of a sphere at a given centre (the tip where the
  IK put it): point, normal, gap (distance - r; < 0 overlap) and how far point
  and normal are from the requested target.

A target is *touchable* when the touch point lies within :data:`TOUCH_DISTANCE`
of it and the normal within :data:`TOUCH_ANGLE` (docs/collision.md).
"""

from __future__ import annotations

import weakref
from dataclasses import dataclass

import numpy as np
from trimesh.triangles import closest_point as _closest_on_triangles

#: a target is touchable when the real touch point lies within this distance of it [m]
TOUCH_DISTANCE = 0.5e-3
#: ... and the real touch normal within this angle of the target normal [rad] (3 deg)
TOUCH_ANGLE = float(np.radians(3.0))
#: touch points of one sphere closer than this are one point [m]
SAME_POINT = 1e-4
#: faces within this distance of the smallest one count as touching too [m]
TOUCH_BAND = 1e-5


@dataclass(frozen=True)
class Touch:
    """One fingertip's touch (object frame, metres).

    centre : (3,) the sphere centre used. radius : [m]. point : (3,) the touch point
    (closest point of the mesh to the centre). normal : (3,) unit, outward, at the
    touch. gap : [m] distance(centre, mesh) - radius (negative: overlap).
    points : (k, 3) every distinct touch point within TOUCH_BAND of the closest (k >= 1;
    > 1 when the sphere rests on several spots, e.g. both rims of a groove).
    target, target_normal : what was asked. error : [m] |point - target|. angle : [rad]
    between normal and target_normal. ok : error <= TOUCH_DISTANCE and angle <= TOUCH_ANGLE.
    iterations : fit steps (0 for :func:`touch_at`). converged : the fit reached the offset
    surface (always True for :func:`touch_at`).
    """

    centre: np.ndarray
    radius: float
    point: np.ndarray
    normal: np.ndarray
    gap: float
    points: np.ndarray
    target: np.ndarray
    target_normal: np.ndarray
    error: float
    angle: float
    ok: bool
    iterations: int = 0
    converged: bool = True

    def describe(self) -> str:
        """One line: how far the touch is from the target."""
        return (f"touches {1e3 * self.error:.2f} mm / {np.degrees(self.angle):.1f} deg from its target"
                + (f" at {len(self.points)} spots" if len(self.points) > 1 else ""))


class SurfaceIndex:
    """Face data of one mesh for closest-point queries (built once per mesh, see :func:`index`):
    the triangles, a k-d tree of their centroids and each face's bounding radius."""

    def __init__(self, mesh) -> None:
        from scipy.spatial import cKDTree

        self.triangles = np.asarray(mesh.triangles, dtype=float)
        self.centres = self.triangles.mean(axis=1)
        self.radii = np.linalg.norm(self.triangles - self.centres[:, None], axis=2).max(axis=1)
        self.max_radius = float(self.radii.max())
        self.face_normals = np.asarray(mesh.face_normals, dtype=float)
        self.faces = len(self.triangles)
        self.tree = cKDTree(self.centres)

    def closest_faces(self, c: np.ndarray, reach: float | None = None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Faces that may hold the closest point to ``c`` (or every face within ``reach`` of it).

        Returns (face ids, their closest points (k, 3), distances (k,)). A face can hold a
        point within ``bound`` of ``c`` only if its centroid lies within ``bound + radius``;
        ``bound`` starts as an upper bound on the distance (nearest centroid + its radius).
        """
        d0, k0 = self.tree.query(c)
        upper = float(d0 + self.radii[k0])
        bound = upper if reach is None else max(upper, reach)
        ball = np.asarray(self.tree.query_ball_point(c, bound + self.max_radius), dtype=np.int64)
        dc = np.linalg.norm(self.centres[ball] - c, axis=1)
        cand = ball[dc - self.radii[ball] <= bound * (1 + 1e-9) + 1e-12]
        q = _closest_on_triangles(self.triangles[cand], np.broadcast_to(c, (len(cand), 3)))
        d = np.linalg.norm(q - c, axis=1)
        return cand, q, d


_INDEX: weakref.WeakKeyDictionary = weakref.WeakKeyDictionary()


def index(mesh) -> SurfaceIndex:
    """The :class:`SurfaceIndex` of ``mesh``, cached while the mesh is alive and unchanged."""
    key = hash(mesh)
    entry = _INDEX.get(mesh)
    if entry is None or entry[0] != key:
        entry = (key, SurfaceIndex(mesh))
        _INDEX[mesh] = entry
    return entry[1]


def closest(mesh_or_index, c) -> tuple[float, np.ndarray, int, np.ndarray]:
    """Closest point of the mesh to ``c`` (3,): (distance, point (3,), face, all distinct
    points within TOUCH_BAND of the closest, (k, 3))."""
    ix = mesh_or_index if isinstance(mesh_or_index, SurfaceIndex) else index(mesh_or_index)
    c = np.asarray(c, dtype=float)
    faces, q, d = ix.closest_faces(c)
    k = int(np.argmin(d))
    dmin = float(d[k])
    near = np.flatnonzero(d <= dmin + TOUCH_BAND)
    pts = _distinct(q[near[np.argsort(d[near])]])
    return dmin, q[k], int(faces[k]), pts


def _distinct(points: np.ndarray) -> np.ndarray:
    keep: list[np.ndarray] = []
    for p in points:
        if all(np.linalg.norm(p - k) > SAME_POINT for k in keep):
            keep.append(p)
    return np.array(keep)


def _normal(ix: SurfaceIndex, c, q, face: int, fallback) -> np.ndarray:
    v = c - q
    length = float(np.linalg.norm(v))
    if length > 1e-12:
        return v / length
    n = ix.face_normals[face]
    return n if np.linalg.norm(n) > 0 else np.asarray(fallback, float)


def _angle(a, b) -> float:
    return float(np.arccos(np.clip(np.dot(a, b) / (np.linalg.norm(a) * np.linalg.norm(b)), -1.0, 1.0)))


def touch_at(mesh_or_index, centre, radius: float, target, target_normal) -> Touch:
    """The touch of a sphere (``centre`` (3,), ``radius`` [m]) with the mesh, compared with
    the requested ``target`` point and ``target_normal``. Among several equally close
    touch spots the one nearest the target is the touch point."""
    ix = mesh_or_index if isinstance(mesh_or_index, SurfaceIndex) else index(mesh_or_index)
    c = np.asarray(centre, float)
    t, tn = np.asarray(target, float), np.asarray(target_normal, float)
    d, q, face, pts = closest(ix, c)
    if len(pts) > 1:
        q = pts[int(np.argmin(np.linalg.norm(pts - t, axis=1)))]
    n = _normal(ix, c, q, face, tn)
    err, ang = float(np.linalg.norm(q - t)), _angle(n, tn)
    return Touch(c.copy(), float(radius), q, n, d - float(radius), pts, t.copy(), tn / np.linalg.norm(tn),
                 err, ang, err <= TOUCH_DISTANCE and ang <= TOUCH_ANGLE)


def fit_touch(mesh_or_index, target, normal, radius: float, *, tol: float = 1e-8, max_lift: float | None = None,
              max_iter: int = 100) -> Touch:
    """Rest a sphere of ``radius`` [m] on the mesh at ``target`` (3,) with outward ``normal``
    (3,): the centre starts at ``c(s) = target + s * normal`` with ``s = radius`` and, while
    the sphere overlaps the mesh there, moves out along ``normal`` to the first ``s`` where
    it does not (``distance(c(s), mesh) = radius``, to ``tol`` [m]): the tip coming in along
    the normal stops there. Newton steps on ``s`` kept inside the bracket of overlapping /
    free positions. ``max_lift`` [m] (default ``3 * radius``): a tip that must back off
    farther than this cannot touch near the target (``converged = False``, e.g. a hole
    narrower than the tip)."""
    ix = mesh_or_index if isinstance(mesh_or_index, SurfaceIndex) else index(mesh_or_index)
    t = np.asarray(target, float)
    n = np.asarray(normal, float) / np.linalg.norm(normal)
    r = float(radius)
    lift = 3.0 * r if max_lift is None else float(max_lift)
    lo, hi = r, None  # lo: overlapping (or the start), hi: free
    s = r
    converged = False
    it = 0
    for it in range(1, max_iter + 1):
        c = t + s * n
        d, q, face, _ = closest(ix, c)
        f = d - r
        if abs(f) <= tol:
            converged = True
            break
        if f < 0:
            lo = s
        else:
            hi = s
        slope = float(_normal(ix, c, q, face, n) @ n)  # d distance / d s
        step = -f / slope if slope > 0.2 else -f
        s_new = s + step
        if f < 0 and step < -f:  # never less than the safe step (distance is 1-Lipschitz)
            s_new = s - f
        if hi is not None and not lo < s_new < hi:
            s_new = 0.5 * (lo + hi)
        if s_new > r + lift:
            break
        s = s_new
    res = touch_at(ix, t + s * n, r, t, n)
    return Touch(res.centre, r, res.point, res.normal, res.gap, res.points, res.target, res.target_normal,
                 res.error, res.angle, res.ok and converged, it, converged)
