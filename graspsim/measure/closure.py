"""An independent force-closure test (not used by the measure itself).

A grasp is force closure exactly when its primitive wrenches positively span
the wrench space: rank ``dw`` and a strictly positive combination summing to 0
(the classical test, e.g. Murray, Li & Sastry, ch. 5). One LP:
``max t  s.t.  W a = 0,  a_j >= t,  sum a <= 1``; force closure iff ``t > 0``.
"""

from __future__ import annotations

import numpy as np

from graspsim.measure.forces import force_model
from graspsim.measure.lp import INF, solve_lp
from graspsim.measure.tolerances import tol


def is_force_closure(contacts, origin, edges: int = 8) -> bool:
    """Whether the grasp is force closure, decided from the primitive wrenches alone."""
    model = force_model(contacts, np.asarray(origin, float), edges)
    W = np.vstack(model.primitives).T  # (dw, N)
    W = W / np.linalg.norm(W, axis=0, keepdims=True)
    dw, N = W.shape
    sv = np.linalg.svd(W, compute_uv=False)
    if sv.size < dw or sv[dw - 1] <= tol.rank * sv[0]:
        return False
    # variables a (N) and t; rows: W a = 0 ; a_j - t >= 0 ; sum a <= 1
    A = np.zeros((dw + N + 1, N + 1))
    A[:dw, :N] = W
    A[dw : dw + N, :N] = np.eye(N)
    A[dw : dw + N, N] = -1.0
    A[dw + N, :N] = 1.0
    rlo = np.concatenate([np.zeros(dw), np.zeros(N), [-INF]])
    rhi = np.concatenate([np.zeros(dw), np.full(N, INF), [1.0]])
    c = np.zeros(N + 1)
    c[N] = 1.0
    status, z, obj, *_ = solve_lp(c, A, rlo, rhi, np.zeros(N + 1), np.full(N + 1, INF), maximize=True)
    return status == "optimal" and obj > 1e-9 / N
