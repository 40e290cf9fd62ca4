"""A box hierarchy over the OWS wrenches: bounds for whole groups of points at once.

Grasp independent, so it is built once per OWS (cached) like the OWS itself.
For a group in the box ``c +- h``, ``max_{d in box} d . q = c . q + h . |q|``.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np


@dataclass(frozen=True)
class WrenchTree:
    """Leaves of at most ``leaf`` points. order : (K,) points sorted leaf by leaf;
    leaf_of : (K,) leaf of each point (original indexing); starts : (L+1,) slices of ``order``;
    centers, halves : (L, dw) leaf boxes."""

    order: np.ndarray
    leaf_of: np.ndarray
    starts: np.ndarray
    centers: np.ndarray
    halves: np.ndarray
    centers_t: np.ndarray
    halves_t: np.ndarray
    memo: dict = field(default_factory=dict, compare=False, repr=False)  # grasp-independent results

    @classmethod
    def build(cls, D: np.ndarray, leaf: int | None = None) -> "WrenchTree":
        """Median splits along the widest axis (of the std-scaled wrenches), level by level.

        Vectorised over all the nodes of a level: the points are kept as a (nodes, size, dw)
        block, padded with empty slots (+inf: they sort last), and each level is one
        ``argpartition`` along its rows and a row-local reordering. The widest axis of a big
        node is judged on an even sample of at most 64 of its points. The grouping only
        decides how tight the boxes are, never what they bound: each leaf box is the exact
        min/max of its points (float64). ``leaf``: most points per leaf (default 16, more
        for very large objects so that there are at most about 2**16 leaves).
        """
        D = np.asarray(D, dtype=float)
        K, dw = D.shape
        # component-major data (free when D is the transpose of a C-contiguous (dw, K) array)
        DT = D.T if D.T.flags.c_contiguous else np.ascontiguousarray(D.T)
        if leaf is None:
            leaf = max(16, int(2 ** np.ceil(np.log2(max(K, 1) / 2**16))))
        scale = DT[:, :: max(1, K // 65536)].std(axis=1)  # axis weights only: a sample is enough
        scale[scale == 0] = 1.0
        levels = max(0, int(np.ceil(np.log2(max(K, 1) / leaf))))
        size = -(-K // 2**levels) * 2**levels  # every level halves evenly
        # component-major, with one +inf column for the empty slots (index K): only orders
        # points; the boxes come from D
        X = np.full((dw, K + 1), np.inf, dtype=np.float32)
        np.divide(DT, scale[:, None], out=X[:, :K])
        perm = np.full(size, K, dtype=np.int64)  # K = empty slot
        perm[:K] = np.arange(K)
        nodes = 1
        for _ in range(levels):
            size_n = size // nodes
            pn = perm.reshape(nodes, size_n)
            xs = X[:, pn[:, :: max(1, size_n // 16)]]  # (dw, nodes, m) a sample of each node
            ok = np.isfinite(xs[:1])
            lo = np.where(ok, xs, np.inf).min(axis=2)
            hi = np.where(ok, xs, -np.inf).max(axis=2)
            width = hi - lo
            axis = np.argmax(np.where(np.isfinite(width), width, 0.0), axis=0)  # (nodes,)
            vals = X[axis[:, None], pn]  # (nodes, size_n): each node's points along its axis
            part = np.argpartition(vals, size_n // 2, axis=1)
            part += (np.arange(nodes, dtype=np.int64) * size_n)[:, None]
            perm = perm[part.reshape(-1)]
            nodes *= 2
        del X
        perm = np.where(perm == K, -1, perm)
        perm = perm.reshape(nodes, size // nodes)
        counts = (perm >= 0).sum(axis=1)
        counts = counts[counts > 0]
        order = perm[perm >= 0]
        starts = np.concatenate([[0], np.cumsum(counts)]).astype(np.int64)
        leaf_of = np.empty(K, dtype=np.int64)
        leaf_of[order] = np.repeat(np.arange(len(counts)), counts)
        lo = np.empty((len(counts), dw))
        hi = np.empty_like(lo)
        chunk = 1 << 18  # leaf boxes a slab of points at a time (no full reordered copy of D)
        first = 0
        while first < len(counts):
            last = int(np.searchsorted(starts, starts[first] + chunk, side="right")) - 1
            last = min(max(last, first + 1), len(counts))
            Ds = DT[:, order[starts[first] : starts[last]]]
            rel = starts[first:last] - starts[first]
            lo[first:last] = np.minimum.reduceat(Ds, rel, axis=1).T
            hi[first:last] = np.maximum.reduceat(Ds, rel, axis=1).T
            first = last
        c, h = (lo + hi) / 2, (hi - lo) / 2
        return cls(order, leaf_of, starts, c, h, np.ascontiguousarray(c.T), np.ascontiguousarray(h.T))

    def max_dot(self, Q: np.ndarray) -> np.ndarray:
        """``max_{d in leaf box} max_r d . Q[r]`` for every leaf: (L,)."""
        return (Q @ self.centers_t + np.abs(Q) @ self.halves_t).max(axis=0)

    def points(self, leaves: np.ndarray) -> np.ndarray:
        """Indices of the points in the given leaves (leaf by leaf, in leaf order)."""
        leaves = np.sort(np.asarray(leaves, dtype=np.int64))
        lens = self.starts[leaves + 1] - self.starts[leaves]
        total = int(lens.sum())
        if total == 0:
            return self.order[:0]
        first = np.repeat(self.starts[leaves] - (np.cumsum(lens) - lens), lens)
        return self.order[first + np.arange(total)]
