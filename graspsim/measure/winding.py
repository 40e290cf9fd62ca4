"""Consistent, outward winding of a closed triangle mesh (pure numpy / scipy).

A closed surface is oriented when every edge is traversed in opposite directions by
its two faces. :func:`orient_outward` flips the fewest faces of each connected body
that make it so, then turns each body outward: a body's signed volume must be
positive, or negative for a body nested inside an odd number of others (a cavity),
decided by the winding number of the other bodies at one of its vertices.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class Orientation:
    """faces : (F, 3) the reoriented faces. flipped : (F,) bool, faces whose order was reversed.
    inconsistent : faces flipped to agree with their neighbours. bodies : connected bodies;
    inverted_bodies : bodies turned outward as a whole (after the neighbour repair)."""

    faces: np.ndarray
    flipped: np.ndarray
    inconsistent: int
    bodies: int
    inverted_bodies: int


def _shared_edges(faces: np.ndarray):
    """Pairs of faces sharing an edge (manifold edges only) and whether they agree on its direction."""
    F = len(faces)
    a = faces.reshape(-1)
    b = faces[:, [1, 2, 0]].reshape(-1)
    owner = np.repeat(np.arange(F), 3)
    lo, hi = np.minimum(a, b), np.maximum(a, b)
    forward = a < b
    order = np.lexsort((hi, lo))
    lo, hi, forward, owner = lo[order], hi[order], forward[order], owner[order]
    same = (lo[1:] == lo[:-1]) & (hi[1:] == hi[:-1])
    start = np.flatnonzero(same)
    # keep edges used by exactly two faces
    ok = np.ones(len(start), dtype=bool)
    ok &= ~np.r_[False, same][start]  # not the second of a run of three or more
    nxt = start + 2
    ok &= ~((nxt < len(lo)) & (lo[np.minimum(nxt, len(lo) - 1)] == lo[start])
            & (hi[np.minimum(nxt, len(lo) - 1)] == hi[start]))
    start = start[ok]
    f, g = owner[start], owner[start + 1]
    disagree = forward[start] == forward[start + 1]  # same direction: one of the two is flipped
    keep = f != g
    return f[keep], g[keep], disagree[keep]


def signed_volumes(vertices: np.ndarray, faces: np.ndarray, labels: np.ndarray, count: int) -> np.ndarray:
    """Signed volume of each labelled body (divergence theorem), (count,)."""
    tri = vertices[faces]
    vol6 = np.einsum("ij,ij->i", tri[:, 0], np.cross(tri[:, 1], tri[:, 2]))
    return np.bincount(labels, weights=vol6, minlength=count) / 6.0


def winding_number(point: np.ndarray, tri: np.ndarray) -> float:
    """Generalised winding number of the closed triangle set ``tri`` (n, 3, 3) at ``point``."""
    a, b, c = tri[:, 0] - point, tri[:, 1] - point, tri[:, 2] - point
    la, lb, lc = (np.linalg.norm(x, axis=1) for x in (a, b, c))
    num = np.einsum("ij,ij->i", a, np.cross(b, c))
    den = (la * lb * lc + np.einsum("ij,ij->i", a, b) * lc + np.einsum("ij,ij->i", a, c) * lb
           + np.einsum("ij,ij->i", b, c) * la)
    return float(np.sum(2.0 * np.arctan2(num, den)) / (4.0 * np.pi))


def orient_outward(vertices: np.ndarray, faces: np.ndarray, max_nesting_bodies: int = 64) -> Orientation:
    """Reorient the faces of a closed mesh: consistent within each body, each body outward."""
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import breadth_first_order, connected_components

    faces = np.asarray(faces, dtype=np.int64)
    F = len(faces)
    f, g, disagree = _shared_edges(faces)
    flip = np.zeros(F, dtype=bool)
    adj = coo_matrix((np.ones(len(f)), (f, g)), shape=(F, F)).tocsr()
    count, labels = connected_components(adj, directed=False)
    inconsistent = 0
    if disagree.any():
        parity = {}
        for x, y, d in zip(f.tolist(), g.tolist(), disagree.tolist()):
            parity[(x, y)] = parity[(y, x)] = d
        state = np.zeros(F, dtype=bool)
        seen = np.zeros(F, dtype=bool)
        for body in range(count):
            members = np.flatnonzero(labels == body)
            if seen[members[0]]:
                continue
            order, pred = breadth_first_order(adj, int(members[0]), directed=False, return_predecessors=True)
            for node in order.tolist()[1:]:
                p = int(pred[node])
                state[node] = state[p] ^ parity[(p, node)]
            seen[order] = True
            # keep the majority's winding: flip the smaller side
            ones = int(state[order].sum())
            if 2 * ones > len(order):
                state[order] = ~state[order]
        flip = state.copy()
        inconsistent = int(flip.sum())
    out = faces.copy()
    out[flip] = out[flip][:, ::-1]
    inverted = 0
    if count > 1:  # a single body's overall orientation is the caller's (one sign for the whole mesh)
        vol = signed_volumes(np.asarray(vertices, float), out, labels, count)
        expect = np.ones(count)
        if count <= max_nesting_bodies:
            tri = np.asarray(vertices, float)[out]
            for body in range(count):
                p = np.asarray(vertices, float)[out[np.flatnonzero(labels == body)[0], 0]]
                depth = 0
                for other in range(count):
                    if other != body and abs(winding_number(p, tri[labels == other])) > 0.5:
                        depth += 1
                expect[body] = 1.0 if depth % 2 == 0 else -1.0
        wrong = np.flatnonzero(vol * expect < 0)
        if wrong.size:
            for body in wrong.tolist():
                m = labels == body
                out[m] = out[m][:, ::-1]
                flip[m] = ~flip[m]
            inverted = int(wrong.size)
    return Orientation(out, flip, inconsistent, int(count), inverted)
