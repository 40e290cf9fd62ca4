"""The resistibility map of consecutive sweep steps, warm-started from the step before (exact).

A recording computes one map per step, on the same object, for grasps that change a little
from step to step. :func:`graspsim.resistibility` starts each map afresh: one gauge LP per
cone of directions sharing an optimal basis (a few hundred LPs on a 10k-face object). Here
the optimal bases (active row sets) of the previous step are tried first on the new grasp:

- a basis whose duals stay >= 0 on the new grasp gives, for every direction ``d``, the lower
  bound ``gamma(d) >= T[m] . d`` (weak duality); the largest bound over all bases is taken;
- it is exact where that basis is also primal feasible at ``d`` (all row residuals
  ``H d <= slack``: the same certificate, and the same tolerance, as
  :func:`graspsim.measure.resistibility.corner_gauges`);
- the directions no old basis certifies go through the plain loop (LPs), whose new bases
  join the set for the next step.

So every value is certified by an optimal basis, as in the plain map; only the number of LPs
drops. Grasps that are not force closure go to :func:`graspsim.resistibility` (Farkas
certificates; cheap). A test compares both on seeded sweeps. The measure core is used, not
changed: :class:`~graspsim.measure.gauge.GaugeSolver` and the map's own post-processing.
"""

from __future__ import annotations

import time

import numpy as np

from graspsim.measure.gauge import GaugeSolver, Solved
from graspsim.measure.quality import disturbances_t, prepare
from graspsim.measure.resistibility import Resistibility, resistibility
from graspsim.measure.tolerances import tol


#: lower bounds (bases x directions) evaluated at a time in the second pass
BLOCK = 2_000_000


class WarmMap:
    """Maps of successive grasps on one object, each warm-started from the previous one's bases."""

    def __init__(self) -> None:
        self._bases: list[np.ndarray] = []     # active row sets (each (m + 1,) int) of optimal bases
        self._key: tuple | None = None         # (id(ows), rows of A, m): bases only carry over within one layout
        self._owner: np.ndarray | None = None  # (K,) the basis that certified each direction at the last step
        self.n_lps = 0
        self.n_warm = 0                        # directions certified by a carried-over basis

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
            self._bases, self._key, self._owner = [], key, None
        DT = disturbances_t(ows)
        gamma, used = self._gauges(solver, DT)
        self._bases = used   # the bases that certified something at this step, indexed by self._owner
        with np.errstate(divide="ignore"):
            rho = 1.0 / gamma
        rho[rho < tol.zero * model.scale] = 0.0
        n_lps = solver.n_lps + 1
        self.n_lps += n_lps
        return _assemble(ows, rho, fc, time.perf_counter() - t0, n_lps)

    def _gauges(self, solver: GaugeSolver, DT: np.ndarray) -> tuple[np.ndarray, list[np.ndarray]]:
        K = DT.shape[1]
        gamma = np.full(K, np.nan)
        owner = np.full(K, -1)                  # which basis (index into ``used``) certified each direction
        m = solver.m
        slack = tol.certify * max(1.0, solver.model.scale)
        M = np.hstack([solver.C, -solver.b[:, None]])
        used: list[np.ndarray] = []
        todo = np.arange(K)
        if self._bases and self._owner is not None and len(self._owner) == K:
            acts = np.array(self._bases)
            Binv, ok = _inverses(M[acts])
            ok &= (-Binv[:, m, :]).min(axis=1) >= -1e-9       # duals of the active rows >= 0: optimal if feasible
            T = -Binv @ solver.AGp[acts]                       # basic solution z(d) = T d, (nb, m+1, dw)
            H = M[None] @ T + solver.AGp[None]                 # row residuals H d, feasible where <= slack
            new_index = np.full(len(acts), -1)
            # 1. each direction tries the basis that certified it at the previous step
            for b, ks, Dg in _groups(self._owner, np.arange(K), DT):
                if b < 0 or not ok[b]:
                    continue
                good = (H[b] @ Dg).max(axis=0) <= slack
                if good.any():
                    if new_index[b] < 0:
                        new_index[b] = len(used)
                        used.append(acts[b])
                    gamma[ks[good]] = T[b, m] @ Dg[:, good]
                    owner[ks[good]] = new_index[b]
            todo = np.flatnonzero(owner < 0)
            # 2. the rest: the old basis with the largest lower bound gamma >= T[m] . d (weak duality)
            valid = np.flatnonzero(ok)
            if todo.size and valid.size:
                Dt = DT[:, todo]
                F = T[valid, m, :]
                step = max(1, BLOCK // len(valid))   # bounded memory: nb x step bounds at a time
                j = np.concatenate([valid[np.argmax(F @ Dt[:, a:a + step], axis=0)]
                                    for a in range(0, todo.size, step)])
                for b, ks, Dg in _groups(j, todo, Dt):
                    good = (H[b] @ Dg).max(axis=0) <= slack
                    if good.any():
                        if new_index[b] < 0:
                            new_index[b] = len(used)
                            used.append(acts[b])
                        gamma[ks[good]] = T[b, m] @ Dg[:, good]
                        owner[ks[good]] = new_index[b]
                todo = np.flatnonzero(owner < 0)
            self.n_warm += K - todo.size
        # 3. the plain loop of graspsim.measure.resistibility.corner_gauges on what is left
        todo = todo[np.random.default_rng(0).permutation(todo.size)]
        while todo.size:
            k = int(todo[0])
            sol = solver.solve(DT[:, k], strict=True)
            todo = todo[1:]
            gamma[k] = sol.gamma
            idx = -1
            if isinstance(sol, Solved) and not sol.cols.any():
                idx = len(used)
                used.append(np.flatnonzero(sol.rows))
            owner[k] = idx
            cert = solver.certifier(sol)
            if cert is None or todo.size == 0:
                continue
            H1, T1 = cert
            Dt = DT[:, todo]
            good = (H1 @ Dt).max(axis=0) <= slack
            gamma[todo[good]] = T1[m] @ Dt[:, good]
            owner[todo[good]] = idx
            todo = todo[~good]
        self._owner = owner
        return gamma, used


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


def _assemble(ows, rho: np.ndarray, fc: bool, seconds: float, n_lps: int) -> Resistibility:
    """Per face and per vertex minima, as :func:`graspsim.measure.resistibility.resistibility` does."""
    nf, nv = len(ows.face_vertices), len(ows.vertices)
    face = np.full(nf, np.inf)
    np.minimum.at(face, ows.faces, rho)
    vertex = np.full(nv, np.inf)
    if ows.mode == "exact":
        np.minimum.at(vertex, ows.corner_vertex, rho)
    else:
        fv = ows.face_vertices[ows.faces]
        for c in range(fv.shape[1]):
            np.minimum.at(vertex, fv[:, c], rho)
    face[~np.isfinite(face)] = np.nan
    vertex[~np.isfinite(vertex)] = np.nan
    k = int(np.argmin(rho))
    return Resistibility(rho, face, vertex, float(rho[k]), k, fc, seconds, n_lps)
