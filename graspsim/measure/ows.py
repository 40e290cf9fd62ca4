"""The object wrench space (OWS): unit inward pushes on every face of a mesh or polygon.

measure.md, "Object wrench space": a disturbance is a unit force ``u = -n`` at a
surface point ``p``, with wrench ``z = [u ; (p - o) x u]`` (paper eq. 7).
``points="exact"`` puts one wrench at every face corner (the hull over the whole
continuous surface, exactly); ``points="centroid"`` one at each face centroid.
"""

from __future__ import annotations

import time
import warnings
from dataclasses import dataclass, field

import numpy as np

from graspsim.errors import (
    DegenerateFacesWarning,
    InvalidInputError,
    InvalidMeshError,
    InvalidPolygonError,
    NonFiniteError,
    OpenMeshWarning,
)
from graspsim.measure.contact import as_vector
from graspsim.measure.geometry import closest_on_segments, closest_on_triangles
from graspsim.measure.tolerances import tol
from graspsim.measure.wrench import wrenches

POINT_MODES = ("exact", "centroid")


@dataclass(frozen=True, eq=False)
class ObjectWrenchSpace:
    """The OWS of one object about one torque origin.

    Attributes (K OWS points, F faces, V vertices; dim 2 or 3):
      origin : (dim,) torque origin, metres.
      points : (K, dim) where each unit push acts; directions : (K, dim) the push ``u = -n``.
      wrenches : (K, 3 | 6) the elementary wrenches ``z``.
      faces : (K,) int, the face (2D: polygon edge) each point belongs to.
      corner_vertex : (K,) int vertex of each point for ``points="exact"``, else -1.
      vertices : (V, dim); face_vertices : (F, 3) triangles or (F, 2) polygon edges.
      face_normals : (F, dim) outward unit normals (zero rows for skipped faces).
      skipped_faces : indices of degenerate faces that got no point.
      closed : whether the surface is closed (watertight mesh, or any polygon).
    """

    origin: np.ndarray
    points: np.ndarray
    directions: np.ndarray
    wrenches: np.ndarray
    faces: np.ndarray
    corner_vertex: np.ndarray
    vertices: np.ndarray
    face_vertices: np.ndarray
    face_normals: np.ndarray
    mode: str
    skipped_faces: np.ndarray
    closed: bool
    mesh: object = None
    build_time_s: float = 0.0
    _cache: dict = field(default_factory=dict, repr=False)

    # ---------------------------------------------------------------- builders
    @classmethod
    def from_mesh(cls, mesh, origin=None, points: str = "exact") -> "ObjectWrenchSpace":
        """OWS of a triangle mesh.

        mesh : ``trimesh.Trimesh`` or a path to any file trimesh reads (metres).
        origin : (3,) torque origin; default the centre of mass of the enclosed
            volume, or, where the mesh is not a closed volume, the area-weighted
            centroid of the surface (documented fallback).
        points : ``"exact"`` (face corners, default) or ``"centroid"`` (eq. 7).
        """
        t0 = time.perf_counter()
        _check_mode(points)
        from graspsim.meshio import as_trimesh  # trimesh lives behind one module

        tm = as_trimesh(mesh)
        v = np.asarray(tm.vertices, dtype=float)
        f = np.asarray(tm.faces, dtype=np.int64)
        if v.size == 0 or f.size == 0:
            raise InvalidMeshError("mesh is empty: it needs at least one triangle face")
        if not np.all(np.isfinite(v)):
            raise NonFiniteError("mesh has non-finite vertex coordinates")
        tri = v[f]
        cross = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
        dblarea = np.linalg.norm(cross, axis=1)
        diag = float(np.linalg.norm(v.max(0) - v.min(0))) or 1.0
        good = dblarea > tol.degenerate * diag * diag
        if not np.any(good):
            raise InvalidMeshError(f"all {len(f)} faces of the mesh have zero area")
        skipped = np.flatnonzero(~good)
        if skipped.size:
            warnings.warn(
                f"skipped {skipped.size} degenerate (zero-area) face(s) of {len(f)}",
                DegenerateFacesWarning,
                stacklevel=2,
            )
        normals = np.zeros_like(cross)
        normals[good] = cross[good] / dblarea[good, None]
        closed = bool(tm.is_watertight)
        # signed volume from the divergence theorem: negative means inward winding
        volume = float(np.einsum("ij,ij->", tri[:, 0], cross)) / 6.0
        if closed and volume < 0:
            normals = -normals
            volume = -volume
        if not closed:
            warnings.warn(
                "mesh is not a closed surface: the OWS may not contain 0 in its interior, "
                "so the measure of a grasp on it may be undefined",
                OpenMeshWarning,
                stacklevel=2,
            )
        if origin is None:
            if closed and volume > 0:
                # centre of mass of the solid: tetrahedra from the origin
                centroids = tri.sum(axis=1) / 4.0
                vol6 = np.einsum("ij,ij->i", tri[:, 0], np.cross(tri[:, 1], tri[:, 2]))
                if np.sum(vol6) < 0:
                    vol6 = -vol6
                o = (centroids * vol6[:, None]).sum(0) / vol6.sum()
            else:
                w = dblarea[good]
                o = (tri[good].mean(axis=1) * w[:, None]).sum(0) / w.sum()
        else:
            o = as_vector(origin, "origin", (3,))
        idx = np.flatnonzero(good)
        return cls._build(o, v, f, tri, normals, idx, points, skipped, closed, tm, t0)

    @classmethod
    def from_polygon(cls, xy, origin=None, points: str = "exact") -> "ObjectWrenchSpace":
        """OWS of a simple planar polygon.

        xy : (n, 2) float vertices in metres, either winding; edge ``i`` joins
            vertex ``i`` and ``i+1`` (cyclically) and is face ``i``.
        origin : (2,) torque origin; default the area centroid.
        """
        t0 = time.perf_counter()
        _check_mode(points)
        try:
            v = np.asarray(xy, dtype=float)
        except (TypeError, ValueError) as exc:
            raise InvalidPolygonError(f"polygon must be an (n, 2) array of numbers: {exc}") from exc
        if v.ndim != 2 or v.shape[1] != 2:
            raise InvalidPolygonError(f"polygon must have shape (n, 2), got {v.shape}")
        if v.shape[0] < 3:
            raise InvalidPolygonError(f"polygon needs at least 3 points, got {v.shape[0]}")
        if not np.all(np.isfinite(v)):
            raise NonFiniteError("polygon has non-finite coordinates")
        nxt = np.roll(v, -1, axis=0)
        area2 = float(np.sum(v[:, 0] * nxt[:, 1] - nxt[:, 0] * v[:, 1]))
        diag = float(np.linalg.norm(v.max(0) - v.min(0))) or 1.0
        if abs(area2) <= tol.degenerate * diag * diag:
            raise InvalidPolygonError("polygon has zero area")
        f = np.stack([np.arange(len(v)), (np.arange(len(v)) + 1) % len(v)], axis=1)
        d = nxt - v
        length = np.linalg.norm(d, axis=1)
        good = length > 1e-12 * diag
        sign = 1.0 if area2 > 0 else -1.0  # CCW: outward normal is (dy, -dx)
        normals = np.zeros_like(d)
        normals[good] = sign * np.stack([d[good, 1], -d[good, 0]], axis=1) / length[good, None]
        skipped = np.flatnonzero(~good)
        if skipped.size:
            warnings.warn(
                f"skipped {skipped.size} zero-length polygon edge(s) of {len(v)}",
                DegenerateFacesWarning,
                stacklevel=2,
            )
        if origin is None:
            cross = v[:, 0] * nxt[:, 1] - nxt[:, 0] * v[:, 1]
            o = np.array([np.sum((v[:, 0] + nxt[:, 0]) * cross), np.sum((v[:, 1] + nxt[:, 1]) * cross)])
            o = o / (3.0 * area2)
        else:
            o = as_vector(origin, "origin", (2,))
        tri = v[f]
        idx = np.flatnonzero(good)
        return cls._build(o, v, f, tri, normals, idx, points, skipped, True, None, t0)

    @classmethod
    def _build(cls, o, v, f, tri, normals, idx, mode, skipped, closed, mesh, t0):
        nc = f.shape[1]
        if mode == "exact":
            pts = tri[idx].reshape(-1, v.shape[1])
            faces = np.repeat(idx, nc)
            corner_vertex = f[idx].reshape(-1)
        else:
            pts = tri[idx].mean(axis=1)
            faces = idx
            corner_vertex = np.full(len(idx), -1, dtype=np.int64)
        u = -normals[faces]
        z = wrenches(pts, u, o)
        arrays = [o, pts, u, z, faces, corner_vertex, v, f, normals, skipped]
        for a in arrays:
            a.setflags(write=False)
        return cls(
            origin=o, points=pts, directions=u, wrenches=z, faces=faces, corner_vertex=corner_vertex,
            vertices=v, face_vertices=f, face_normals=normals, mode=mode, skipped_faces=skipped,
            closed=closed, mesh=mesh, build_time_s=time.perf_counter() - t0,
        )

    # ---------------------------------------------------------------- queries
    @property
    def dim(self) -> int:
        return int(self.vertices.shape[1])

    @property
    def size(self) -> float:
        """Bounding-box diagonal of the object, metres."""
        if "size" not in self._cache:
            self._cache["size"] = float(np.linalg.norm(self.vertices.max(0) - self.vertices.min(0)))
        return self._cache["size"]

    @property
    def polygon(self) -> np.ndarray | None:
        return self.vertices if self.dim == 2 else None

    def __len__(self) -> int:
        return int(self.points.shape[0])

    def with_origin(self, origin) -> "ObjectWrenchSpace":
        """The same object's OWS about another torque origin."""
        o = as_vector(origin, "origin", (self.dim,))
        z = wrenches(self.points, self.directions, o)
        z.setflags(write=False)
        o.setflags(write=False)
        return ObjectWrenchSpace(
            origin=o, points=self.points, directions=self.directions, wrenches=z, faces=self.faces,
            corner_vertex=self.corner_vertex, vertices=self.vertices, face_vertices=self.face_vertices,
            face_normals=self.face_normals, mode=self.mode, skipped_faces=self.skipped_faces,
            closed=self.closed, mesh=self.mesh,
        )

    def closest(self, point) -> tuple[int, np.ndarray, np.ndarray, float]:
        """Nearest surface point to ``point``: (face, foot point, outward normal, distance [m])."""
        p = as_vector(point, "point", (self.dim,))
        face, foot, dist = self.closest_many(p[None, :])
        return int(face[0]), foot[0], self.face_normals[face[0]].copy(), float(dist[0])

    def closest_many(self, points: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Nearest surface points to each row of ``points`` (n, dim): (faces, feet, distances).

        Exact: a k-d tree over face centroids narrows the faces to those whose
        centroid is within (nearest centroid distance + largest face radius).
        """
        if "tree" not in self._cache:
            from scipy.spatial import cKDTree

            ids = np.flatnonzero(self.face_normals.any(axis=1))
            corners = self.vertices[self.face_vertices[ids]]
            cent = corners.mean(axis=1)
            radius = float(np.linalg.norm(corners - cent[:, None], axis=2).max())
            self._cache["tree"] = (cKDTree(cent), ids, corners, radius)
        tree, ids, corners, radius = self._cache["tree"]
        P = np.asarray(points, dtype=float)
        d0, _ = tree.query(P)
        cands = tree.query_ball_point(P, d0 + radius + 1e-12)
        owner = np.concatenate([np.full(len(c), i) for i, c in enumerate(cands)])
        cand = np.concatenate([np.asarray(c, dtype=np.int64) for c in cands])
        tri = corners[cand]
        if self.dim == 3:
            feet = closest_on_triangles(P[owner], tri)
        else:
            feet = closest_on_segments(P[owner], tri[:, 0], tri[:, 1])
        dist = np.linalg.norm(feet - P[owner], axis=1)
        faces = np.empty(len(P), dtype=np.int64)
        best_feet = np.empty_like(P)
        best = np.empty(len(P))
        order = np.lexsort((dist, owner))  # by owner, nearest first
        first = order[np.r_[True, owner[order][1:] != owner[order][:-1]]]
        faces[owner[first]] = ids[cand[first]]
        best_feet[owner[first]] = feet[first]
        best[owner[first]] = dist[first]
        return faces, best_feet, best


def _check_mode(points: str) -> None:
    if points not in POINT_MODES:
        raise InvalidInputError(f"points must be one of {list(POINT_MODES)}, got {points!r}")

