"""Quadric error metric decimation (Garland and Heckbert 1997) of closed triangle meshes.

A small, dependency-free edge-collapse decimator: it keeps a closed,
consistently oriented 2-manifold closed and consistently oriented (the link
condition of Dey et al. is checked before each collapse, and collapses that
would fold a face over are refused). It is deterministic: ties in the priority
queue are broken by vertex indices, so the same input gives the same output bit
for bit.
"""

from __future__ import annotations

import heapq

import numpy as np

#: a collapse is refused when a moved face's normal turns by more than this (cosine)
MIN_NORMAL_COS = 0.2
#: a collapse may not create a face of lower quality than this (1 = equilateral), unless it was already worse
MIN_QUALITY = 0.05
#: weight of the squared edge length added to each cost [1], to prefer short edges on flat parts
LENGTH_WEIGHT = 1e-3


def _cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Row-wise cross product of (n, 3) arrays (cheaper than np.cross on small arrays)."""
    out = np.empty_like(a)
    out[:, 0] = a[:, 1] * b[:, 2] - a[:, 2] * b[:, 1]
    out[:, 1] = a[:, 2] * b[:, 0] - a[:, 0] * b[:, 2]
    out[:, 2] = a[:, 0] * b[:, 1] - a[:, 1] * b[:, 0]
    return out


def _quality(p: np.ndarray, twice_area: np.ndarray) -> np.ndarray:
    """Shape quality 4 sqrt(3) area / (sum of squared edges) of triangles ``p`` (k, 3, 3): 1 when equilateral."""
    l2 = np.sum((p[:, [1, 2, 0]] - p) ** 2, axis=(1, 2))
    return 2.0 * np.sqrt(3.0) * twice_area / np.maximum(l2, 1e-300)


def _plane_quadrics(v: np.ndarray, f: np.ndarray) -> np.ndarray:
    """(n, 4, 4) sum of the fundamental quadrics of the faces around each vertex."""
    n = np.cross(v[f[:, 1]] - v[f[:, 0]], v[f[:, 2]] - v[f[:, 0]])
    length = np.linalg.norm(n, axis=1)
    ok = length > 0
    n[ok] /= length[ok, None]
    n[~ok] = 0.0
    plane = np.hstack([n, -np.sum(n * v[f[:, 0]], axis=1, keepdims=True)])
    kp = plane[:, :, None] * plane[:, None, :]
    q = np.zeros((len(v), 4, 4))
    for c in range(3):
        np.add.at(q, f[:, c], kp)
    return q


class _Decimator:
    def __init__(self, vertices: np.ndarray, faces: np.ndarray) -> None:
        self.v = np.array(vertices, dtype=np.float64)
        self.f = np.array(faces, dtype=np.int64)
        self.q = _plane_quadrics(self.v, self.f)
        self.face_alive = np.ones(len(self.f), bool)
        self.vert_alive = np.ones(len(self.v), bool)
        self.vf: list[set[int]] = [set() for _ in range(len(self.v))]
        for fi, tri in enumerate(self.f.tolist()):
            for vi in tri:
                self.vf[vi].add(fi)
        self.n_faces = len(self.f)
        self.n_verts = len(self.v)
        self.cost: dict[tuple[int, int], float] = {}
        self.target: dict[tuple[int, int], np.ndarray] = {}
        self.heap: list[tuple[float, int, int]] = []
        edges = np.sort(self.f[:, [0, 1, 1, 2, 2, 0]].reshape(-1, 2), axis=1)
        edges = np.unique(edges, axis=0)
        self._push(edges[:, 0], edges[:, 1])

    def _neighbours(self, vi: int) -> set[int]:
        out: set[int] = set()
        for fi in self.vf[vi]:
            out.update(self.f[fi].tolist())
        out.discard(vi)
        return out

    def _push(self, i: np.ndarray, j: np.ndarray) -> None:
        """Compute the collapse cost and target of the edges ``(i[k], j[k])``, i < j, and queue them."""
        qe = self.q[i] + self.q[j]
        a, b, c = qe[:, :3, :3], qe[:, :3, 3], qe[:, 3, 3]
        vi, vj = self.v[i], self.v[j]
        mid = 0.5 * (vi + vj)
        length2 = np.sum((vi - vj) ** 2, axis=1)
        det = np.linalg.det(a)
        solvable = np.abs(det) > 1e-10
        opt = np.linalg.solve(a + np.where(solvable, 0.0, 1.0)[:, None, None] * np.eye(3), -b[:, :, None])[:, :, 0]
        near = np.sum((opt - mid) ** 2, axis=1) <= length2
        opt = np.where((solvable & near)[:, None], opt, mid)
        x = np.stack([vi, vj, mid, opt], axis=1)  # (k, 4, 3) candidate positions
        err = np.einsum("kmi,kij,kmj->km", x, a, x) + 2.0 * np.einsum("kmi,ki->km", x, b) + c[:, None]
        best = np.argmin(err, axis=1)
        rows = np.arange(len(i))
        cost = np.maximum(err[rows, best], 0.0) + LENGTH_WEIGHT * length2
        target = x[rows, best]
        for k, (ik, jk, ck) in enumerate(zip(i.tolist(), j.tolist(), cost.tolist())):
            self.cost[(ik, jk)] = ck
            self.target[(ik, jk)] = target[k]
            heapq.heappush(self.heap, (ck, ik, jk))

    def _can_collapse(self, i: int, j: int, x: np.ndarray) -> bool:
        shared = self.vf[i] & self.vf[j]
        if len(shared) != 2 or self.n_verts <= 4:
            return False
        opposite = {int(vk) for fi in shared for vk in self.f[fi] if vk != i and vk != j}
        if self._neighbours(i) & self._neighbours(j) != opposite:
            return False
        moved = [fi for fi in (self.vf[i] | self.vf[j]) if fi not in shared]
        tri = self.f[moved]
        p = self.v[tri]
        n_old = _cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0])
        p[(tri == i) | (tri == j)] = x
        n_new = _cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0])
        len_old = np.sqrt(np.sum(n_old * n_old, axis=1))
        len_new = np.sqrt(np.sum(n_new * n_new, axis=1))
        if np.any(len_new <= 1e-12 * max(float(len_old.max()), 1e-300)):
            return False
        cos = np.sum(n_old * n_new, axis=1) / (np.maximum(len_old, 1e-300) * len_new)
        if not np.all(cos[len_old > 0] >= MIN_NORMAL_COS):
            return False
        q_new = _quality(p, len_new)
        if q_new.min() >= MIN_QUALITY:
            return True
        return bool(q_new.min() >= _quality(self.v[tri], len_old).min())

    def _collapse(self, i: int, j: int, x: np.ndarray) -> None:
        shared = self.vf[i] & self.vf[j]
        for fi in shared:
            self.face_alive[fi] = False
            for vk in self.f[fi].tolist():
                self.vf[vk].discard(fi)
        self.n_faces -= len(shared)
        for fi in self.vf[j]:
            row = self.f[fi]
            row[row == j] = i
            self.vf[i].add(fi)
        self.vf[j] = set()
        self.vert_alive[j] = False
        self.n_verts -= 1
        self.v[i] = x
        self.q[i] += self.q[j]
        ks = np.array(sorted(self._neighbours(i)), dtype=np.int64)
        self._push(np.minimum(ks, i), np.maximum(ks, i))

    def run(self, target_faces: int) -> None:
        while self.n_faces > target_faces and self.heap:
            cost, i, j = heapq.heappop(self.heap)
            if not (self.vert_alive[i] and self.vert_alive[j]) or self.cost.get((i, j)) != cost:
                continue
            del self.cost[(i, j)]
            x = self.target.pop((i, j))
            if self._can_collapse(i, j, x):
                self._collapse(i, j, x)

    def result(self) -> tuple[np.ndarray, np.ndarray]:
        faces = self.f[self.face_alive]
        used = np.flatnonzero(self.vert_alive)
        remap = np.full(len(self.v), -1, np.int64)
        remap[used] = np.arange(len(used))
        return self.v[used].copy(), remap[faces]


def decimate(vertices: np.ndarray, faces: np.ndarray, target_faces: int) -> tuple[np.ndarray, np.ndarray]:
    """Collapse edges of a closed manifold mesh until it has at most ``target_faces`` faces.

    Parameters
    ----------
    vertices : (n, 3) float, metres
    faces : (m, 3) int, indices into ``vertices``, consistently oriented
    target_faces : the face budget; a closed mesh loses 2 faces per collapse

    Returns
    -------
    vertices : (n', 3) float, metres, and faces : (m', 3) int, with m' <= target
    (or more if no admissible collapse is left).
    """
    dec = _Decimator(vertices, faces)
    dec.run(int(target_faces))
    return dec.result()
