"""The resistibility map of consecutive sweep steps, warm-started from the step before (exact).

A recording computes one map per step, on the same object, for grasps that change a little
from step to step. :func:`graspsim.resistibility` starts each map afresh (exact LPs, each
certifying the cone of directions its optimal basis covers, then the vectorised dual
simplex for the small cones left). Here each direction keeps the optimal basis (active
row set) it had at the previous step:

1. every basis of the previous step is inverted once (a stack of small matrices); the
   directions it certified then are tested on the new grasp by one product per basis:
   where the basis is still dual feasible (duals >= 0) and primal feasible at ``d`` (all
   row residuals ``H d <= slack``: the certificate, and the tolerance, of
   :func:`graspsim.measure.resistibility.corner_gauges`), ``gamma(d) = T[m] . d`` exactly.
   A direction whose basis lost dual feasibility starts from the valid old basis with the
   largest lower bound ``T[m] . d`` (weak duality; judged at its leaf box's centre);
2. a cone whose basis changed mostly moves as a whole to one neighbouring basis: one
   direction per old basis solves its LP (step 3's solver), and the other failed
   directions of that old basis are tested on the basis it found, one product per basis;
3. the directions left solve their gauge LPs together:
   :func:`graspsim.measure.lp.dual_simplex_many`, each from its start basis,
   with the pivots of :meth:`graspsim.measure.gauge.GaugeSolver.solve`'s dual simplex
   (most violated row in, least dual ratio out), ending on an optimal basis. A direction
   it leaves (a singular basis, :data:`graspsim.measure.resistibility.MAX_PIVOTS` pivots)
   gets the single-LP solver.

The first map of an object (no bases yet) is the plain map's own computation, keeping each
direction's basis. So every value is certified by an optimal basis, as in the plain map;
only the work per value drops. Grasps that are not force closure get the plain map's
Farkas route (:func:`graspsim.measure.resistibility.corner_gauges`). Tests compare both on seeded sweeps.
The measure core is used, not changed: :class:`~graspsim.measure.gauge.GaugeSolver` and the
map's own post-processing (the per-face and per-vertex minima of measure.md).
"""

from __future__ import annotations

import time

import numpy as np

from graspsim.measure.gauge import GaugeSolver, Solved
from graspsim.measure.lp import dual_simplex_many, inverses
from graspsim.measure.quality import disturbances_t, prepare, wrench_tree
from graspsim.measure.resistibility import MAX_PIVOTS, Resistibility, corner_gauges
from graspsim.measure.tolerances import tol

#: lower bounds (bases x directions) evaluated at a time when choosing a start basis
BLOCK = 2_000_000
#: more directions than this left after step 1: first one representative per old basis (step 2)
REPS_ABOVE = 512


class WarmMap:
    """Maps of successive grasps on one object, each warm-started from the previous one's bases."""

    def __init__(self) -> None:
        self._bases: np.ndarray | None = None  # (nb, m + 1) sorted active row sets of optimal bases
        self._key: tuple | None = None         # (id(ows), rows of A, m): bases only carry over within one layout
        self._owner: np.ndarray | None = None  # (K,) the basis (row of _bases) of each direction at the last step
        self._vertex_order: tuple | None = None  # (id(ows), order, starts, vertices) for the per-vertex minima
        self.n_lps = 0        # LPs of the single-LP solver (HiGHS or its dual simplex), all maps
        self.n_warm = 0       # directions certified without a pivot (steps 1 and 2, and step 3's first test)
        self.n_batched = 0    # directions that the vectorised dual simplex pivoted to their optimum

    def __call__(self, ows, contacts, edges: int = 8) -> Resistibility:
        """The exact map of ``contacts`` on ``ows`` (as :func:`graspsim.resistibility` with ``surface_tol=inf``)."""
        t0 = time.perf_counter()
        model = prepare(ows, list(contacts), edges, float("inf"))
        solver = GaugeSolver(model)
        fc = False
        if solver.full_rank:
            margin, _ = solver.center()
            fc = margin > tol.zero * model.scale
        if not fc:   # the plain map's Farkas route, on this solver (no second set-up)
            with np.errstate(divide="ignore"):
                rho = 1.0 / corner_gauges(solver, disturbances_t(ows), False, wrench_tree(ows))
            rho[rho < tol.zero * model.scale] = 0.0
            n_lps = solver.n_lps + 1
            self.n_lps += n_lps
            return self._assemble(ows, rho, False, time.perf_counter() - t0, n_lps)
        key = (id(ows), solver.C.shape[0], solver.m)
        if key != self._key:
            self._bases, self._key, self._owner = None, key, None
        DT = disturbances_t(ows)
        gamma, act = self._gauges(solver, DT, wrench_tree(ows))
        self._bases, self._owner = _basis_ids(act, solver.C.shape[0])
        with np.errstate(divide="ignore"):
            rho = 1.0 / gamma
        rho[rho < tol.zero * model.scale] = 0.0
        n_lps = solver.n_lps + 1   # single LPs, as the plain map counts them
        self.n_lps += n_lps
        return self._assemble(ows, rho, fc, time.perf_counter() - t0, n_lps)

    # ------------------------------------------------------------------ gauges
    def _gauges(self, solver: GaugeSolver, DT: np.ndarray, tree) -> tuple[np.ndarray, np.ndarray]:
        """``gamma`` (K,) and the optimal basis of each direction (K, m + 1) (-1 rows: none kept)."""
        K = DT.shape[1]
        m = solver.m
        M = np.hstack([solver.C, -solver.b[:, None]])
        if self._bases is None or self._owner is None or len(self._owner) != K or len(self._bases) == 0:
            return self._cold(solver, DT, M, tree)
        slack = tol.certify * max(1.0, solver.model.scale)
        gamma = np.full(K, np.nan)
        act = np.full((K, m + 1), -1, dtype=np.int64)
        bases = self._bases
        Binv, ok = inverses(M[bases])
        ok &= (-Binv[:, m, :]).min(axis=1) >= -1e-9            # duals >= 0: optimal wherever primal feasible
        valid = np.flatnonzero(ok)
        if valid.size == 0:
            return self._cold(solver, DT, M, tree)
        T = -Binv @ solver.AGp[bases]                           # basic solution z(d) = T d, (nb, m + 1, dw)
        start = self._owner.copy()
        lost = start < 0
        lost[~lost] = ~ok[start[~lost]]
        if lost.any():
            # no (dual-feasible) basis kept: the valid old basis with the largest lower bound
            # T[m] . d (weak duality), judged at the centre of the direction's leaf box
            if tree is not None:
                leaves = np.unique(tree.leaf_of[lost])
                best = valid[np.argmax(T[valid, m, :] @ tree.centers_t[:, leaves], axis=0)]
                pick = np.empty(len(tree.starts) - 1, dtype=np.int64)
                pick[leaves] = best
                start[lost] = pick[tree.leaf_of[lost]]
            else:
                ks = np.flatnonzero(lost)
                F = T[valid, m, :]
                step = max(1, BLOCK // len(valid))
                start[ks] = np.concatenate([valid[np.argmax(F @ DT[:, ks[a:a + step]], axis=0)]
                                            for a in range(0, ks.size, step)])
        # 1. each direction on its (start) basis: one product per basis over its directions
        done = np.zeros(K, dtype=bool)
        H = M[None] @ T + solver.AGp[None]                      # (nb, R, dw) row residuals, feasible where <= slack
        kg, b, g = _certified(H, T[:, m], start, np.arange(K), DT, slack)
        gamma[kg] = g
        act[kg] = bases[b]
        done[kg] = True
        todo = np.flatnonzero(~done)
        if todo.size > REPS_ABOVE:
            # 2. a cone whose basis changed moves as a whole, mostly to one neighbouring basis:
            #    one representative per old basis finds it (vectorised dual simplex below), then
            #    the other directions of that basis are tested on it at once
            st = start[todo]
            order = np.argsort(st, kind="stable")
            first = order[np.flatnonzero(np.r_[True, st[order][1:] != st[order][:-1]])]
            reps = todo[first]
            h = -(DT[:, reps].T @ solver.AGp.T)
            found = dual_simplex_many(M, h, m, 1.0, bases[start[reps]], None, MAX_PIVOTS, Binv[start[reps]])
            a, conv = np.sort(found.active, axis=1), found.converged
            if conv.any():
                nb_new, which = _basis_ids(a[conv], M.shape[0])
                Bn, okn = inverses(M[nb_new])
                Tn = -Bn @ solver.AGp[nb_new]
                Hn = M[None] @ Tn + solver.AGp[None]
                cand = np.full(len(bases), -1, dtype=np.int64)
                cand[start[reps[conv]]] = np.where(okn[which], which, -1)
                c = cand[st]
                has = c >= 0
                kg, b, g = _certified(Hn, Tn[:, m], c[has], todo[has], DT[:, todo[has]], slack)
                gamma[kg] = g
                act[kg] = nb_new[b]
                done[kg] = True
                todo = np.flatnonzero(~done)
        if todo.size:
            # 3. the rest by the vectorised dual simplex from that basis (its first test is the
            #    per-direction certificate; then pivots)
            h = -(DT[:, todo].T @ solver.AGp.T)                 # (n, R) right-hand sides of the gauge LPs
            st = start[todo]
            found = dual_simplex_many(M, h, m, 1.0, bases[st], None, MAX_PIVOTS, Binv[st])
            a, z, conv, piv = np.sort(found.active, axis=1), found.z, found.converged, found.pivots
            self.n_warm += int((conv & (piv == 0)).sum())
            self.n_batched += int((conv & (piv > 0)).sum())
            gamma[todo[conv]] = z[conv, m]
            act[todo[conv]] = a[conv]
            for k in todo[~conv]:                               # rare: the single-LP solver
                sol = solver.solve(DT[:, k], strict=True)
                gamma[k] = sol.gamma
                if isinstance(sol, Solved) and not sol.cols.any():
                    act[k] = np.flatnonzero(sol.rows)
        self.n_warm += int(done.sum())
        return gamma, act

    def _cold(self, solver: GaugeSolver, DT: np.ndarray, M: np.ndarray, tree) -> tuple[np.ndarray, np.ndarray]:
        """The plain map's :func:`graspsim.measure.resistibility.corner_gauges`, keeping each direction's basis."""
        act = np.full((DT.shape[1], solver.m + 1), -1, dtype=np.int64)
        return corner_gauges(solver, DT, True, tree, bases=act), act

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


def _certified(H: np.ndarray, Tm: np.ndarray, label: np.ndarray, index: np.ndarray, D: np.ndarray,
               slack: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The directions ``D[:, j]`` (``index[j]``) that basis ``label[j]`` certifies: all its row residuals
    ``H[label[j]] @ d <= slack``. Returns (their indices, their bases, their ``gamma = Tm[label[j]] . d``);
    one product per basis (residuals and gamma together), the tests vectorised over all directions."""
    if label.size == 0:
        return index[:0], label[:0], np.empty(0)
    HT = np.concatenate([H, Tm[:, None, :]], axis=1)          # (nb, R + 1, dw): residual rows, then gamma
    R = H.shape[1]
    order = np.argsort(label, kind="stable")
    lab, Ds = label[order], D[:, order]
    cuts = np.concatenate([[0], np.flatnonzero(np.diff(lab)) + 1, [len(lab)]])
    worst = np.empty(len(lab))
    gam = np.empty(len(lab))
    for a, b in zip(cuts[:-1].tolist(), cuts[1:].tolist()):
        V = HT[lab[a]] @ Ds[:, a:b]
        worst[a:b] = V[:R].max(axis=0)
        gam[a:b] = V[R]
    good = worst <= slack
    return index[order[good]], lab[good], gam[good]
