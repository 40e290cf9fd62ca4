"""The negative branch (eqs. 13-14): the least total helping push, by column generation.

``min sum_k rho_k  s.t.  sum_k rho_k d_k = G x,  x`` in the effort set (W1: the
fingers share one full finger's effort; or ``H=``: every finger at exactly
``F_i``), ``rho >= 0``. The LP has one column per OWS point; only a few are
ever nonzero. We solve it over a small set of columns and add the columns
whose reduced cost ``1 - pi . d_k`` is negative (one matrix product over all
points) until none is: the optimum of the full LP, exactly.
"""

from __future__ import annotations

import numpy as np

from graspsim.errors import InvalidMeshError, InvalidInputError
from graspsim.measure.forces import ForceModel
from graspsim.measure.lp import INF, LinearProgram
from graspsim.measure.tree import WrenchTree

NEGATIVE_SETS = ("w1", "full")
_ADD_PER_ROUND = 64


def effort_rows(model: ForceModel, negative: str) -> tuple[np.ndarray, np.ndarray]:
    """Equality rows ``E x = e`` of the effort set (measure.md: W1, or the literal H=)."""
    if negative == "w1":
        E = (model.effort / model.max_forces[:, None]).sum(axis=0, keepdims=True)
        return E, np.ones(1)
    if negative == "full":
        return model.effort.copy(), model.max_forces.copy()
    raise InvalidInputError(f"negative must be one of {list(NEGATIVE_SETS)}, got {negative!r}")


def initial_columns(DT: np.ndarray) -> np.ndarray:
    """The grasp-independent first columns: the extreme OWS points along +-axes and fixed directions."""
    dw = DT.shape[0]
    rng = np.random.default_rng(0)
    dirs = np.vstack([np.eye(dw), -np.eye(dw), rng.normal(size=(4 * dw, dw))])
    scale = np.abs(DT).max(axis=1)
    scale[scale == 0] = 1.0
    return np.unique(np.argmax((dirs / scale) @ DT, axis=1))


def helping_force(model: ForceModel, DT: np.ndarray, negative: str = "w1",
                  tree: WrenchTree | None = None, load: np.ndarray | None = None) -> tuple[float, np.ndarray, np.ndarray, int]:
    """Least total helping force.

    DT : (dw, K) disturbance wrenches ``-z_k`` as columns. Returns ``(total, ks, rho, n_lps)``:
    the optimum, the OWS points with nonzero ``rho`` and those ``rho`` [N].
    load : a wrench ``w`` on the object besides the pushes: then ``sum_k rho_k d_k - w = G x``,
    with ``x`` in ``H<=`` for ``negative="w1"`` (``H=`` for ``"full"``).
    tree : the OWS's box hierarchy (over the columns of ``DT``), if any: its leaf boxes
    price whole leaves at once (a leaf whose box has no reduced cost below the threshold
    holds no point that has), and it keeps the first columns, which do not depend on the grasp.
    """
    dw, p = model.G.shape
    K = DT.shape[1]
    E, e = effort_rows(model, negative)
    As, bs = model.A[model.side], np.zeros(int(model.side.sum()))
    if load is not None and negative == "w1":
        # under a load: sum rho_k d_k - w = G x with x in H<= (each finger 0..F_i), docs/measure.md "Loads"
        As, bs, E, e = model.A, model.b, E[:0], e[:0]
    ns, ne = As.shape[0], E.shape[0]
    if tree is None:
        S = initial_columns(DT)
    else:
        if "initial" not in tree.memo:
            tree.memo["initial"] = initial_columns(DT)
        S = tree.memo["initial"]
    big = 1e3
    nrow = dw + ns + ne
    # columns: x (free) | artificials (+,-) for the equilibrium rows | rho_S
    Ax = np.vstack([-model.G, As, E])
    Aart = np.vstack([np.hstack([np.eye(dw), -np.eye(dw)]), np.zeros((ns + ne, 2 * dw))])
    A = np.hstack([Ax, Aart])
    c = np.concatenate([np.zeros(p), np.full(2 * dw, big)])
    lo = np.concatenate([np.full(p, -INF), np.zeros(2 * dw)])
    hi = np.full(p + 2 * dw, INF)
    w = np.zeros(dw) if load is None else load
    rlo = np.concatenate([w, np.full(ns, -INF), e])
    rhi = np.concatenate([w, bs, e])
    lp = LinearProgram(c, A, rlo, rhi, lo, hi)
    cols = list(S)
    lp.add_cols(np.ones(len(S)), np.zeros(len(S)), np.full(len(S), INF), _rho_cols(DT[:, S], nrow))
    n_lps = 0
    in_set = np.zeros(K, dtype=bool)
    in_set[S] = True
    while True:
        status, z, obj, rdual, _ = lp.solve()
        n_lps += 1
        if status != "optimal":
            raise InvalidInputError(f"helping-force LP ended {status}")
        pi = rdual[:dw]
        new = _priced(pi, DT, in_set, tree)
        if new.size:
            lp.add_cols(np.ones(len(new)), np.zeros(len(new)), np.full(len(new), INF), _rho_cols(DT[:, new], nrow))
            cols.extend(new.tolist())
            in_set[new] = True
            continue
        art = z[p : p + 2 * dw]
        if art.max() > 1e-12:
            if big > 1e14:
                raise InvalidMeshError(
                    "no helping force can balance the grasp: the object's pushes do not span all "
                    "wrenches (is the mesh open?)"
                )
            big *= 1e3
            lp.h.changeColsCost(2 * dw, np.arange(p, p + 2 * dw, dtype=np.int32), np.full(2 * dw, big))
            continue
        break
    rho = z[p + 2 * dw :]
    ks = np.asarray(cols)
    nz = rho > 0
    return float(rho.sum()), ks[nz], rho[nz], n_lps


def _priced(pi: np.ndarray, DT: np.ndarray, in_set: np.ndarray, tree: WrenchTree | None) -> np.ndarray:
    """OWS points outside the set whose reduced cost ``1 - pi . d`` is below ``-1e-12``, most negative first
    (at most ``_ADD_PER_ROUND``)."""
    if tree is None:
        idx = None
        rc = 1.0 - pi @ DT
    else:
        # a leaf's box bounds pi . d from above; a margin covers the rounding of both sides
        if "reach_t" not in tree.memo:
            tree.memo["reach_t"] = np.abs(tree.centers_t) + tree.halves_t
        a = np.abs(pi)
        ub = pi @ tree.centers_t + a @ tree.halves_t
        slack = 1e-10 * (a @ tree.memo["reach_t"])
        live = np.flatnonzero(ub + slack > 1.0 + 1e-12)
        if live.size == 0:
            return live
        if 4 * live.size > ub.size:  # most leaves are candidates: one product over all points is cheaper
            idx = None
            rc = 1.0 - pi @ DT
        else:
            idx = tree.points(live)
            rc = 1.0 - pi @ DT[:, idx]
    rc[in_set if idx is None else in_set[idx]] = np.inf
    new = np.flatnonzero(rc < -1e-12)
    if new.size:
        new = new[np.argsort(rc[new], kind="stable")[:_ADD_PER_ROUND]]
    return new if idx is None else idx[new]


def _rho_cols(DTk: np.ndarray, nrow: int) -> np.ndarray:
    out = np.zeros((nrow, DTk.shape[1]))
    out[: DTk.shape[0]] = DTk
    return out
