"""A box hierarchy over the OWS wrenches: bounds for whole groups of points at once.

Grasp independent, so it is built once per OWS (cached) like the OWS itself.
For a group in the box ``c +- h``, ``max_{d in box} d . q = c . q + h . |q|``.
"""

from __future__ import annotations

from dataclasses import dataclass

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

    @classmethod
    def build(cls, D: np.ndarray, leaf: int = 16) -> "WrenchTree":
        K = len(D)
        scale = D.std(axis=0)
        scale[scale == 0] = 1.0
        X = D / scale
        leaves = []
        stack = [np.arange(K)]
        while stack:
            idx = stack.pop()
            if len(idx) <= leaf:
                leaves.append(idx)
                continue
            pts = X[idx]
            axis = int(np.argmax(pts.max(0) - pts.min(0)))
            half = len(idx) // 2
            part = np.argpartition(pts[:, axis], half)
            stack.append(idx[part[half:]])
            stack.append(idx[part[:half]])
        order = np.concatenate(leaves)
        starts = np.concatenate([[0], np.cumsum([len(l) for l in leaves])])
        leaf_of = np.empty(K, dtype=np.int64)
        lo = np.empty((len(leaves), D.shape[1]))
        hi = np.empty_like(lo)
        for i, l in enumerate(leaves):
            leaf_of[l] = i
            lo[i] = D[l].min(0)
            hi[i] = D[l].max(0)
        c, h = (lo + hi) / 2, (hi - lo) / 2
        return cls(order, leaf_of, starts, c, h, np.ascontiguousarray(c.T), np.ascontiguousarray(h.T))

    def max_dot(self, Q: np.ndarray) -> np.ndarray:
        """``max_{d in leaf box} max_r d . Q[r]`` for every leaf: (L,)."""
        return (Q @ self.centers_t + np.abs(Q) @ self.halves_t).max(axis=0)

    def points(self, leaves: np.ndarray) -> np.ndarray:
        """Indices of the points in the given leaves."""
        mask = np.zeros(len(self.starts) - 1, dtype=bool)
        mask[leaves] = True
        return self.order[np.repeat(mask, np.diff(self.starts))]
