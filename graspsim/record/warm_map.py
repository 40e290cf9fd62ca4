"""The resistibility map of consecutive sweep steps, warm-started from the step before (exact).

A recording computes one map per step, on the same object, for grasps that change a little
from step to step. :func:`graspsim.resistibility` starts each map afresh: one gauge LP per
cone of directions sharing an optimal basis (a few hundred LPs on a 10k-face object, each a
few dual simplex pivots in Python). Here each direction keeps the optimal basis (active row
set) it had at the previous step:

1. every basis of the previous step is inverted once (a stack of small matrices); the
   directions it certified then are tested on the new grasp by one product per basis: where
   the basis is still dual feasible (duals >= 0) and primal feasible at ``d`` (all row
   residuals ``H d <= slack``: the certificate, and the tolerance, of
   :func:`graspsim.measure.resistibility.corner_gauges`), ``gamma(d) = T[m] . d`` exactly;
2. the other directions solve their gauge LP *together*: a dual simplex vectorised over
   directions (numpy), each started from its previous basis (or, where that basis is no
   longer dual feasible, from the valid old basis with the largest lower bound
   ``T[m] . d``, weak duality). The pivots are those of
   :meth:`graspsim.measure.gauge.GaugeSolver.solve`'s dual simplex (most violated row in,
   minimum dual ratio out) and end where the basis is primal feasible: an optimal basis per
   direction, as in the plain map. A direction that does not converge in
   :data:`MAX_PIVOTS` pivots, or meets a singular basis, goes to the single-LP solver.

The first map of an object (no bases yet) runs the plain loop (one LP per uncovered cone).
So every value is certified by an optimal basis, as in the plain map; only the work per
value drops. Grasps that are not force closure go to :func:`graspsim.resistibility`
(Farkas certificates; cheap). A test compares both on seeded sweeps. The measure core is
used, not changed: :class:`~graspsim.measure.gauge.GaugeSolver` and the map's own
post-processing (the per-face and per-vertex minima of measure.md).
"""

from __future__ import annotations

import time

import numpy as np

from graspsim.measure.gauge import GaugeSolver, Solved
from graspsim.measure.quality import disturbances_t, prepare
from graspsim.measure.resistibility import Resistibility, resistibility
from graspsim.measure.tolerances import tol

#: lower bounds (bases x directions) evaluated at a time when choosing a start basis
BLOCK = 2_000_000
#: most pivots of the vectorised dual simplex per direction (then the single-LP solver)
MAX_PIVOTS = 60
LB_ALL = False


class WarmMap:
    """Maps of successive grasps on one object, each warm-started from the previous one's bases."""

    def __init__(self) -> None:
        self._bases: np.ndarray | None = None  # (nb, m + 1) sorted active row sets of optimal bases
        self._key: tuple | None = None         # (id(ows), rows of A, m): bases only carry over within one layout
        self._owner: np.ndarray | None = None  # (K,) the basis (row of _bases) of each direction at the last step
        self._vertex_order: tuple | None = None  # (id(ows), order, starts, vertices) for the per-vertex minima
        self.n_lps = 0        # LPs of the single-LP solver (HiGHS or its dual simplex)
        self.n_warm = 0       # directions certified by their previous basis (step 1)
        self.n_batched = 0    # directions solved by the vectorised dual simplex (step 2)

    def __call__(self, ows, contacts, edges: int = 8) -> Resistibility:
        """The exact map of ``contacts`` on ``ows`` (as :func:`graspsim.resistibility` with ``surface_tol=inf``)."""
        t0 = time.perf_counter()
        model = prepare(ows, list(contacts), edges, float("inf"))
        solver = GaugeSolver(model)
        fc = False
        if solver.full_rank:
            margin, _ = solver.center()
            fc = margin > tol.zero * model.scale
        if not fc:
            r = resistibility(ows, contacts, edges=edges, surface_tol=float("inf"))
            self.n_lps += r.n_lps
            return r
        key = (id(ows), solver.C.shape[0], solver.m)
        if key != self._key:
            self._bases, self._key, self._owner = None, key, None
        DT = disturbances_t(ows)
        n_batched = self.n_batched
        gamma, act = self._gauges(solver, DT)
        self._bases, self._owner = _basis_ids(act, solver.C.shape[0])
        with np.errstate(divide="ignore"):
            rho = 1.0 / gamma
        rho[rho < tol.zero * model.scale] = 0.0
        n_lps = solver.n_lps + 1 + (self.n_batched - n_batched)
        self.n_lps += solver.n_lps + 1
        return self._assemble(ows, rho, fc, time.perf_counter() - t0, n_lps)

    # ------------------------------------------------------------------ gauges
    def _gauges(self, solver: GaugeSolver, DT: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``gamma`` (K,) and the optimal basis of each direction (K, m + 1) (-1 rows: none kept)."""
        K = DT.shape[1]
        m = solver.m
        M = np.hstack([solver.C, -solver.b[:, None]])
        if self._bases is None or self._owner is None or len(self._owner) != K:
            return self._cold(solver, DT, M)
        slack = tol.certify * max(1.0, solver.model.scale)
        gamma = np.full(K, np.nan)
        act = np.full((K, m + 1), -1, dtype=np.int64)
        bases = self._bases
        Binv, ok = _inverses(M[bases])
        ok &= (-Binv[:, m, :]).min(axis=1) >= -1e-9            # duals >= 0: optimal wherever primal feasible
        T = -Binv @ solver.AGp[bases]                           # basic solution z(d) = T d, (nb, m + 1, dw)
        H = M[None] @ T + solver.AGp[None]                      # row residuals H d, feasible where <= slack
        start = np.where(self._owner >= 0, self._owner, -1)
        start[start >= 0] = np.where(ok[start[start >= 0]], start[start >= 0], -1)
        # 1. each direction on the basis it had at the previous step
        done = np.zeros(K, dtype=bool)
        for b, ks, Dg in _groups(start, np.arange(K), DT):
            if b < 0:
                continue
            good = (H[b] @ Dg).max(axis=0) <= slack
            if good.any():
                kg = ks[good]
                gamma[kg] = T[b, m] @ Dg[:, good]
                act[kg] = bases[b]
                done[kg] = True
        todo = np.flatnonzero(~done)
        self.n_warm += K - todo.size
        if todo.size == 0:
            return gamma, act
        # 2. the rest by the vectorised dual simplex, from the old basis or the best lower bound
        st = start[todo]
        need = np.flatnonzero(st < 0) if not LB_ALL else np.arange(todo.size)
        valid = np.flatnonzero(ok)
        if need.size and valid.size:
            Dn = DT[:, todo[need]]
            F = T[valid, m, :]
            step = max(1, BLOCK // len(valid))
            st[need] = np.concatenate([valid[np.argmax(F @ Dn[:, a:a + step], axis=0)]
                                       for a in range(0, need.size, step)])
        if (st < 0).any():   # no valid old basis at all: start afresh
            return self._cold(solver, DT, M)
        h = -(DT[:, todo].T @ solver.AGp.T)                     # (n, R) right-hand sides of the gauge LPs
        a, z, conv = batch_dual_simplex(M, h, bases[st])
        self.n_batched += int(conv.sum())
        gamma[todo[conv]] = z[conv, m]
        act[todo[conv]] = a[conv]
        for k in todo[~conv]:                                   # rare: the single-LP solver
            sol = solver.solve(DT[:, k], strict=True)
            gamma[k] = sol.gamma
            if isinstance(sol, Solved) and not sol.cols.any():
                act[k] = np.flatnonzero(sol.rows)
        return gamma, act

    def _cold(self, solver: GaugeSolver, DT: np.ndarray, M: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The plain loop of :func:`graspsim.measure.resistibility.corner_gauges`, keeping each direction's basis."""
        K = DT.shape[1]
        m = solver.m
        slack = tol.certify * max(1.0, solver.model.scale)
        gamma = np.full(K, np.nan)
        act = np.full((K, m + 1), -1, dtype=np.int64)
        todo = np.random.default_rng(0).permutation(K)
        while todo.size:
            k = int(todo[0])
            sol = solver.solve(DT[:, k], strict=True)
            todo = todo[1:]
            gamma[k] = sol.gamma
            rows = None
            if isinstance(sol, Solved) and not sol.cols.any():
                rows = np.flatnonzero(sol.rows)
                act[k] = rows
            cert = solver.certifier(sol)
            if cert is None or todo.size == 0:
                continue
            H1, T1 = cert
            Dt = DT[:, todo]
            good = (H1 @ Dt).max(axis=0) <= slack
            gamma[todo[good]] = T1[m] @ Dt[:, good]
            if rows is not None:
                act[todo[good]] = rows
            todo = todo[~good]
        return gamma, act

    # ------------------------------------------------------------------ minima
    def _assemble(self, ows, rho: np.ndarray, fc: bool, seconds: float, n_lps: int) -> Resistibility:
        """Per face and per vertex minima, as :func:`graspsim.measure.resistibility.resistibility` does
        (sorted segment minima: the same values as ``np.minimum.at``)."""
        nf, nv = len(ows.face_vertices), len(ows.vertices)
        face = np.full(nf, np.inf)
        np.minimum.at(face, ows.faces, rho)
        if ows.mode == "exact":
            if self._vertex_order is None or self._vertex_order[0] is not ows:
                order = np.argsort(ows.corner_vertex, kind="stable")
                cv = ows.corner_vertex[order]
                starts = np.flatnonzero(np.r_[True, cv[1:] != cv[:-1]])
                self._vertex_order = (ows, order, starts, cv[starts])
            _, order, starts, which = self._vertex_order
            vertex = np.full(nv, np.inf)
            vertex[which] = np.minimum.reduceat(rho[order], starts)
        else:
            vertex = np.full(nv, np.inf)
            fv = ows.face_vertices[ows.faces]
            for c in range(fv.shape[1]):
                np.minimum.at(vertex, fv[:, c], rho)
        face[~np.isfinite(face)] = np.nan
        vertex[~np.isfinite(vertex)] = np.nan
        k = int(np.argmin(rho))
        return Resistibility(rho, face, vertex, float(rho[k]), k, fc, seconds, n_lps)


def batch_dual_simplex(M: np.ndarray, h: np.ndarray, start: np.ndarray, max_pivots: int = MAX_PIVOTS):
    """``min t  s.t.  M z <= h_k`` for many right-hand sides at once, by the dual simplex.

    M : (R, m + 1) rows in ``z = (y', t)``; h : (n, R) one right-hand side per row;
    start : (n, m + 1) active rows of a dual-feasible basis per right-hand side. The costs
    do not depend on ``h``, so a basis whose duals are >= 0 stays dual feasible; each
    pivot brings in the most violated row and takes out the active row of least dual
    ratio, as :meth:`GaugeSolver._dual_simplex` does for one ``h``. Returns (active rows
    (n, m + 1) sorted, z (n, m + 1), converged (n,) bool): converged where the basis ended
    primal feasible (an optimal basis, ``gamma = z[:, m]``); not where a basis was singular
    or not dual feasible, the LP had no solution, or ``max_pivots`` ran out.
    """
    n, m1 = start.shape
    m = m1 - 1
    act = np.sort(np.asarray(start, dtype=np.int64), axis=1)
    z = np.zeros((n, m1))
    conv = np.zeros(n, dtype=bool)
    eps = 1e-12 * np.maximum(1.0, np.abs(h).max(axis=1)) if n else np.zeros(0)
    live = np.arange(n)
    for it in range(max_pivots + 1):
        if live.size == 0:
            break
        a = act[live]
        ub, inv = _basis_ids(a, M.shape[0])
        Bi, good = _inverses(M[ub])
        good &= (-Bi[:, m, :]).min(axis=1) >= -1e-9
        Binv = Bi[inv]                                           # (n, m1, m1)
        hl = h[live]
        zl = np.einsum("nij,nj->ni", Binv, np.take_along_axis(hl, a, axis=1))
        r = zl @ M.T - hl                                        # row residuals, feasible where <= eps
        q = np.argmax(r, axis=1)
        ok = good[inv]
        fin = ok & (r[np.arange(live.size), q] <= eps[live])
        z[live[fin]] = zl[fin]
        conv[live[fin]] = True
        go = np.flatnonzero(ok & ~fin)
        if it == max_pivots or go.size == 0:
            break
        Bg = Binv[go]
        w = np.einsum("nj,nji->ni", M[q[go]], Bg)               # the entering row in the basis
        pos = w > 1e-12 * np.abs(w).max(axis=1, keepdims=True)
        has = pos.any(axis=1)                                    # none: no solution (Farkas), leave it
        with np.errstate(divide="ignore", invalid="ignore"):
            ratio = np.where(pos, -Bg[:, m, :] / w, np.inf)
        out = np.argmin(ratio, axis=1)
        go, out = go[has], out[has]
        a2 = a[go]
        a2[np.arange(go.size), out] = q[go]
        act[live[go]] = np.sort(a2, axis=1)
        live = live[go]
    return act, z, conv


def _basis_ids(act: np.ndarray, n_rows: int) -> tuple[np.ndarray, np.ndarray]:
    """(distinct bases (u, m + 1), index of each row's basis (n,)); rows with -1 get index -1."""
    n, m1 = act.shape
    have = act[:, 0] >= 0
    rows = act[have]
    if float(n_rows) ** m1 < 2.0**62:
        key = np.zeros(len(rows), dtype=np.int64)
        for j in range(m1):
            key = key * n_rows + rows[:, j]
        _, first, inv = np.unique(key, return_index=True, return_inverse=True)
        uniq = rows[first]
    else:
        uniq, inv = np.unique(rows, axis=0, return_inverse=True)
    index = np.full(n, -1, dtype=np.int64)
    index[have] = inv.reshape(-1)
    return uniq, index


def _groups(label: np.ndarray, index: np.ndarray, D: np.ndarray):
    """``(label, index[sel], D[:, sel])`` per distinct label (D's columns copied once, sorted by label)."""
    order = np.argsort(label, kind="stable")
    lab, idx, Ds = label[order], index[order], D[:, order]
    cuts = np.concatenate([[0], np.flatnonzero(np.diff(lab)) + 1, [len(lab)]])
    for a, b in zip(cuts[:-1], cuts[1:]):
        if b > a:
            yield int(lab[a]), idx[a:b], Ds[:, a:b]


def _inverses(Ms: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Inverses of a stack of square matrices; singular ones flagged False (and left as zeros)."""
    try:
        return np.linalg.inv(Ms), np.ones(len(Ms), dtype=bool)
    except np.linalg.LinAlgError:
        out = np.zeros_like(Ms)
        ok = np.zeros(len(Ms), dtype=bool)
        for i, A in enumerate(Ms):
            try:
                out[i] = np.linalg.inv(A)
                ok[i] = True
            except np.linalg.LinAlgError:
                pass
        return out, ok
