"""Contact forces as a polytope: friction pyramids with force caps, and the grasp matrix.

Each contact ``i`` has a force variable ``x_i``: the contact force itself (dim 2 or
3 numbers) when ``mu_i > 0``, or the normal magnitude (one number, ``f = -x n``)
when ``mu_i = 0``. The set of forces finger ``i`` can press with (measure.md,
``H<=``) is the pyramid of edges ``F_i(-n + mu (cos t1 + sin t2))`` capped at normal
force ``F_i``; written as rows ``A x <= b`` (side rows through 0, one cap row).
``G x`` is the net wrench about the origin.

A soft finger (``Contact.torsion = gamma > 0``, 3D) has a fourth variable, the moment
``tau`` about its normal (wrench ``[0 ; tau n]``), and its rows are the facets of the
cone over ``conv{pyramid edges, (-n, +-gamma n)}``; its primitives add the two torsion
generators. ``torsion = 0`` builds exactly the point contact's rows.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from graspsim.errors import DimensionMismatchError, InvalidEdgesError, InvalidInputError
from graspsim.measure.contact import Contact
from graspsim.measure.wrench import wrench_dim, wrench_map


def tangent_basis(n: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Canonical tangents of measure.md: ``t1 = normalize(n x e_a)``, a = argmin |n_a|, ``t2 = n x t1``."""
    a = int(np.argmin(np.abs(n)))  # first index on ties
    e = np.zeros(3)
    e[a] = 1.0
    t1 = _cross(n, e)
    t1 = t1 / np.sqrt(t1 @ t1)
    return t1, _cross(n, t1)


def _cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    return np.array([a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]])


def pyramid_edges(contact: Contact, edges: int) -> np.ndarray:
    """Edge forces ``f_ij`` of the inscribed friction pyramid, (s, dim), newtons.

    2D always has 2 edges ``F(-n +- mu t)``, ``t = (-n_y, n_x)``; frictionless contacts one, ``-F n``.
    """
    n, mu, F = contact.normal, contact.friction, contact.max_force
    if mu == 0:
        return (-F * n)[None, :]
    if contact.dim == 2:
        t = np.array([-n[1], n[0]])
        return F * np.stack([-n + mu * t, -n - mu * t])
    t1, t2 = tangent_basis(n)
    th = 2.0 * np.pi * np.arange(edges) / edges
    return F * (-n[None, :] + mu * (np.cos(th)[:, None] * t1 + np.sin(th)[:, None] * t2))


def torsion_wrenches(contact: Contact, origin: np.ndarray) -> np.ndarray:
    """A soft finger's two pure-torsion generators: normal force ``F`` with moment ``+-F gamma n`` (2, 6)."""
    n, F, gamma = contact.normal, contact.max_force, contact.torsion
    W = wrench_map(contact.point, origin)
    f = W @ (-F * n)
    out = np.stack([f, f])
    out[0, 3:] += F * gamma * n
    out[1, 3:] -= F * gamma * n
    return out


def _soft_rows(n: np.ndarray, mu: float, gamma: float, s: int) -> tuple[np.ndarray, np.ndarray]:
    """Side rows (through 0) of a soft finger's cone over ``x = (f, tau)``, moment ``tau n``, and its cap.

    The unit-normal-force section is the bipyramid ``conv{edges, (-n, +-gamma)}``: over each side
    of the s-gon (outward tangent ``m``, offset ``h = mu cos(pi/s)``) two facets
    ``m . f + h n . f +- (h / gamma) tau <= 0``; frictionless: ``+-tau + gamma n . f <= 0``."""
    if mu == 0:  # x = (a, tau) with f = -a n
        sides = np.array([[-gamma, 1.0], [-gamma, -1.0]])
        return sides / np.linalg.norm(sides, axis=1, keepdims=True), np.array([1.0, 0.0])
    t1, t2 = tangent_basis(n)
    phi = 2.0 * np.pi * (np.arange(s) + 0.5) / s
    m = np.cos(phi)[:, None] * t1 + np.sin(phi)[:, None] * t2
    h = mu * np.cos(np.pi / s)
    f = m + h * n
    sides = np.vstack([np.hstack([f, np.full((s, 1), h / gamma)]), np.hstack([f, np.full((s, 1), -h / gamma)])])
    sides = sides / np.linalg.norm(sides, axis=1, keepdims=True)
    return sides, np.concatenate([-n, [0.0]])


def polytope_rows(V: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """The force polytope ``conv{0, rows of V}`` as ``f = B x``, ``rows x <= b`` (unit rows), and its
    nonzero vertices (forces, (v, dim)).

    ``B`` (dim, r) is an orthonormal basis of the span of ``V`` (r = 1..dim: a flat set, e.g. a
    frictionless finger's segment, is kept exact in its own coordinates); facets through 0 get
    ``b = 0`` exactly (the side rows), the others their offset."""
    from scipy.spatial import ConvexHull

    V = np.asarray(V, float)
    scale = float(np.abs(V).max())
    U, S, Vt = np.linalg.svd(V, full_matrices=False)
    r = int(np.sum(S > 1e-12 * S[0]))
    B = Vt[:r].T
    Y = np.vstack([np.zeros((1, r)), V @ B])
    if r == 1:
        lo, hi = float(Y.min()), float(Y.max())
        rows, off, keep = [], [], []
        if hi > 0:
            rows.append([1.0]); off.append(hi); keep.append(int(np.argmax(Y[:, 0])))
        if lo < 0:
            rows.append([-1.0]); off.append(-lo); keep.append(int(np.argmin(Y[:, 0])))
        if hi <= 0 or lo >= 0:  # 0 is an end of the segment: the other side is a row through 0
            rows.append([-1.0] if hi > 0 else [1.0]); off.append(0.0)
        verts = np.array(sorted(set(keep)))
        return B, np.array(rows), np.array(off), Y[verts] @ B.T
    hull = ConvexHull(Y)
    eq = hull.equations  # a . y + c <= 0, |a| = 1
    off = -eq[:, -1]
    off[np.abs(off) <= 1e-12 * scale] = 0.0
    key = np.round(np.hstack([eq[:, :-1], off[:, None] / scale]), 12)
    _, first = np.unique(key, axis=0, return_index=True)
    first = np.sort(first)
    verts = np.array([v for v in hull.vertices if np.abs(Y[v]).max() > 1e-12 * scale])
    return B, eq[first, :-1], off[first], Y[verts] @ B.T


def check_edges(edges) -> int:
    if isinstance(edges, bool) or not isinstance(edges, (int, np.integer)):
        raise InvalidEdgesError(f"edges must be an integer >= 3, got {edges!r}")
    if edges < 3:
        raise InvalidEdgesError(f"edges must be >= 3 (pyramid sides), got {edges}")
    return int(edges)


@dataclass(frozen=True)
class ForceModel:
    """Linear description of the contact forces of a grasp.

    dim : 2 or 3; dw : wrench size (3 or 6); p : number of force variables.
    G : (dw, p) grasp matrix; A : (R, p) unit rows, b : (R,) with ``A x <= b``
    the bounded pyramids (``side`` marks rows through 0, ``cap`` rows are the force
    limits); effort : (n, p) the rows ``c_i`` with ``c_i . x = normal force of finger i``;
    blocks : per contact the slice of ``x``; bases : per contact (dim, k_i) with ``f_i = B_i x_i``.
    primitives : per contact (s_i, dw) primitive wrenches ``w_ij``.
    """

    dim: int
    dw: int
    G: np.ndarray
    A: np.ndarray
    b: np.ndarray
    side: np.ndarray
    effort: np.ndarray
    blocks: tuple
    bases: tuple
    primitives: tuple
    max_forces: np.ndarray
    #: per contact: True where it is given by its force polytope (``Contact.force_set``)
    polytopes: tuple = ()

    @property
    def p(self) -> int:
        return int(self.G.shape[1])

    @property
    def n(self) -> int:
        return len(self.blocks)

    @property
    def scale(self) -> float:
        """Sum of the max forces, newtons: the scale of 'zero' (measure.md)."""
        return float(self.max_forces.sum())

    def forces(self, x: np.ndarray) -> np.ndarray:
        """Contact force vectors (n, dim) from a force variable vector ``x`` (p,)."""
        return np.stack([B @ x[s] for B, s in zip(self.bases, self.blocks)])


def _checked(contacts, origin: np.ndarray) -> list:
    contacts = list(contacts)
    if not contacts:
        raise InvalidInputError("a grasp needs at least one contact")
    for c in contacts:
        if not isinstance(c, Contact):
            raise InvalidInputError(f"contacts must be graspsim.Contact values, got {type(c).__name__}")
    dim = contacts[0].dim
    if any(c.dim != dim for c in contacts) or origin.shape[0] != dim:
        raise DimensionMismatchError(
            f"all contacts and the object must be {dim}D; got contacts of dims "
            f"{[c.dim for c in contacts]} and an object of dim {origin.shape[0]}"
        )
    return contacts


def plain(contacts) -> bool:
    """Whether every contact is a point contact with friction (no torsion, no force set): the
    grasps :func:`force_models` builds for many at once."""
    return all(c.friction > 0 and c.force_set is None and not c.torsion for c in contacts)


def force_models(grasps, origin: np.ndarray, edges: int = 8) -> list[ForceModel]:
    """The :class:`ForceModel` of every grasp (each a sequence of contacts), equal to
    :func:`force_model` of each; the plain ones (:func:`plain`) are built together, vectorised
    over all their contacts (grasps with the same number of contacts in one block)."""
    grasps = [_checked(cs, origin) for cs in grasps]
    out: list = [None] * len(grasps)
    groups: dict = {}
    for g, cs in enumerate(grasps):
        if plain(cs):
            groups.setdefault(len(cs), []).append(g)
        else:
            out[g] = force_model(cs, origin, edges)
    for n, idx in groups.items():
        for g, model in zip(idx, _plain_models([grasps[g] for g in idx], n, origin, edges)):
            out[g] = model
    return out


_ANGLES: dict = {}


def _angles(s: int) -> tuple:
    """For ``s`` pyramid sides, as :func:`_plain_models` broadcasts them: ``cos, sin`` of the side
    normals' angles ``2 pi (j + 1/2) / s`` and of the edges' ``2 pi j / s`` (each (1, s, 1)), and
    ``cos(pi / s)`` (computed once per ``s``, the same values)."""
    out = _ANGLES.get(s)
    if out is None:
        phi = 2.0 * np.pi * (np.arange(s) + 0.5) / s
        th = 2.0 * np.pi * np.arange(s) / s
        out = (np.cos(phi)[None, :, None], np.sin(phi)[None, :, None], np.cos(np.pi / s),
               np.cos(th)[None, :, None], np.sin(th)[None, :, None])
        for a in out[:2] + out[3:]:
            a.setflags(write=False)
        _ANGLES[s] = out
    return out


def _plain_models(grasps, n: int, origin: np.ndarray, edges: int) -> list[ForceModel]:
    """:func:`force_model` of ``grasps`` of ``n`` plain contacts each (same rows and arithmetic)."""
    dim = len(origin)
    s = check_edges(edges) if dim == 3 else 2
    B = len(grasps)
    cs = [c for g in grasps for c in g]
    N = np.array([c.normal for c in cs])  # (B n, dim)
    P = np.array([c.point for c in cs], dtype=float) - origin
    mu = np.array([c.friction for c in cs])
    F = np.array([c.max_force for c in cs])
    k = len(cs)
    if dim == 3:
        a = np.argmin(np.abs(N), axis=1)  # first index on ties
        E = np.zeros((k, 3))
        E[np.arange(k), a] = 1.0
        t1 = _cross_rows(N, E)
        t1 = t1 / np.sqrt((t1 * t1).sum(axis=1))[:, None]
        t2 = _cross_rows(N, t1)
        cphi, sphi, chalf, cth, sth = _angles(s)
        m = cphi * t1[:, None, :] + sphi * t2[:, None, :]
        sides = m + (mu * chalf)[:, None, None] * N[:, None, :]  # (k, s, 3)
        tang = cth * t1[:, None, :] + sth * t2[:, None, :]
        edge = F[:, None, None] * (-N[:, None, :] + mu[:, None, None] * tang)  # (k, s, 3)
        W = np.zeros((k, 6, 3))
        W[:, 0, 0] = W[:, 1, 1] = W[:, 2, 2] = 1.0
        W[:, 3, 1], W[:, 3, 2] = -P[:, 2], P[:, 1]
        W[:, 4, 0], W[:, 4, 2] = P[:, 2], -P[:, 0]
        W[:, 5, 0], W[:, 5, 1] = -P[:, 1], P[:, 0]
    else:
        t = np.stack([-N[:, 1], N[:, 0]], axis=1)
        sides = np.stack([t + mu[:, None] * N, -t + mu[:, None] * N], axis=1)
        edge = F[:, None, None] * np.stack([-N + mu[:, None] * t, -N - mu[:, None] * t], axis=1)
        W = np.zeros((k, 3, 2))
        W[:, 0, 0] = W[:, 1, 1] = 1.0
        W[:, 2, 0], W[:, 2, 1] = -P[:, 1], P[:, 0]
    sides = sides / np.linalg.norm(sides, axis=2, keepdims=True)
    rows = np.concatenate([sides, -N[:, None, :]], axis=1)  # (k, s + 1, dim): sides, then the cap
    prims = edge @ np.swapaxes(W, 1, 2)  # (k, s, dw)
    dw = W.shape[1]
    r1 = s + 1
    Ab = np.zeros((B, n, r1, n, dim))
    rb = rows.reshape(B, n, r1, dim)
    for i in range(n):
        Ab[:, i, :, i, :] = rb[:, i]
    Ab = Ab.reshape(B, n * r1, n * dim)
    bb = np.zeros((B, n, r1))
    bb[:, :, -1] = F.reshape(B, n)
    bb = bb.reshape(B, n * r1)
    side = np.ones(n * r1, dtype=bool)
    side[r1 - 1 :: r1] = False
    Eb = np.zeros((B, n, n, dim))
    for i in range(n):
        Eb[:, i, i, :] = -N.reshape(B, n, dim)[:, i]
    Eb = Eb.reshape(B, n, n * dim)
    Gb = np.swapaxes(W.reshape(B, n, dw, dim), 1, 2).reshape(B, dw, n * dim)
    blocks = tuple(slice(dim * i, dim * (i + 1)) for i in range(n))
    eye = np.eye(dim)
    bases = (eye,) * n
    Wp = prims.reshape(B, n, s, dw)
    Fb = F.reshape(B, n)
    return [ForceModel(dim=dim, dw=dw, G=Gb[g], A=Ab[g], b=bb[g], side=side.copy(), effort=Eb[g],
                       blocks=blocks, bases=bases, primitives=tuple(Wp[g]), max_forces=Fb[g].copy(),
                       polytopes=(False,) * n)
            for g in range(B)]


def _cross_rows(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    return np.stack([a[:, 1] * b[:, 2] - a[:, 2] * b[:, 1], a[:, 2] * b[:, 0] - a[:, 0] * b[:, 2],
                     a[:, 0] * b[:, 1] - a[:, 1] * b[:, 0]], axis=1)


def force_model(contacts, origin: np.ndarray, edges: int = 8, *, vectorised: bool = True) -> ForceModel:
    """Build the :class:`ForceModel` of ``contacts`` about ``origin``.

    vectorised : plain grasps (:func:`plain`) are built with all contacts at once (the same rows;
    False runs the per-contact loop every grasp can take, which the tests compare it with)."""
    contacts = _checked(contacts, origin)
    dim = contacts[0].dim
    if vectorised and plain(contacts):
        return _plain_models([contacts], len(contacts), origin, edges)[0]
    s = check_edges(edges) if dim == 3 else 2
    dw = wrench_dim(dim)
    G_cols, row_blocks, blocks, bases, prims = [], [], [], [], []
    col = 0
    for c in contacts:
        n, mu, F = c.normal, c.friction, c.max_force
        W = wrench_map(c.point, origin)
        if c.force_set is not None:
            # a finger given by its force polytope conv{0, V} (measure.md, "force sets")
            B, rows, bvec, V = polytope_rows(c.force_set)
            k = B.shape[1]
            G_cols.append(W @ B)
            row_blocks.append((col, k, rows, bvec, (-n) @ B))
            blocks.append(slice(col, col + k))
            bases.append(B)
            prims.append(V @ W.T)
            col += k
            continue
        if dim == 3 and c.torsion > 0:
            # soft finger: x = (f, tau), the moment tau n about the normal (measure.md, soft fingers)
            B = np.hstack([np.eye(3) if mu > 0 else -n[:, None], np.zeros((3, 1))])
            sides, cap = _soft_rows(n, mu, c.torsion, s)
            G_cols.append(np.hstack([W @ B[:, :-1], np.concatenate([np.zeros(3), n])[:, None]]))
            k = B.shape[1]
            row_blocks.append((col, k, np.vstack([sides, cap]), F))
            blocks.append(slice(col, col + k))
            bases.append(B)
            prims.append(np.vstack([pyramid_edges(c, s) @ W.T, torsion_wrenches(c, origin)]))
            col += k
            continue
        if mu == 0:
            B = -n[:, None]
            sides = np.array([[-1.0]])
            cap = np.array([1.0])
        else:
            B = np.eye(dim)
            if dim == 2:
                t = np.array([-n[1], n[0]])
                sides = np.stack([t + mu * n, -t + mu * n])
            else:
                t1, t2 = tangent_basis(n)
                phi = 2.0 * np.pi * (np.arange(s) + 0.5) / s
                m = np.cos(phi)[:, None] * t1 + np.sin(phi)[:, None] * t2
                sides = m + mu * np.cos(np.pi / s) * n
            sides = sides / np.linalg.norm(sides, axis=1, keepdims=True)
            cap = -n
        k = B.shape[1]
        G_cols.append(W @ B)
        row_blocks.append((col, k, np.vstack([sides, cap]), F))
        blocks.append(slice(col, col + k))
        bases.append(B)
        prims.append(pyramid_edges(c, s) @ W.T)
        col += k
    p = col
    R = sum(len(blk[2]) for blk in row_blocks)
    A = np.zeros((R, p))
    b = np.zeros(R)
    side = np.ones(R, dtype=bool)
    E = np.zeros((len(contacts), p))
    i = 0
    for j, blk in enumerate(row_blocks):
        if len(blk) == 5:  # a force polytope: its own offsets and normal-force row
            c0, k, rows, bvec, erow = blk
            A[i : i + len(rows), c0 : c0 + k] = rows
            b[i : i + len(rows)] = bvec
            side[i : i + len(rows)] = bvec == 0
            E[j, c0 : c0 + k] = erow
            i += len(rows)
            continue
        c0, k, rows, F = blk
        A[i : i + len(rows), c0 : c0 + k] = rows
        b[i + len(rows) - 1] = F  # the cap is each contact's last row
        side[i + len(rows) - 1] = False
        E[j, c0 : c0 + k] = rows[-1]
        i += len(rows)
    return ForceModel(
        dim=dim, dw=dw, G=np.hstack(G_cols), A=A, b=b, side=side,
        effort=E, blocks=tuple(blocks), bases=tuple(bases), primitives=tuple(prims),
        max_forces=np.array([c.max_force for c in contacts]),
        polytopes=tuple(c.force_set is not None for c in contacts),
    )
