"""How much of M survives when the joint torques, not only F_i, bound each finger's force.

The paper's a-GWS bounds finger i's NORMAL force by F_i (eq. 10) and lets the
tangential part be anything in the friction cone. A revolute finger exerting the
contact force ``f`` (world frame, on the object) needs joint torques ``J_i^T f``;
with ``low <= J_i^T f <= high`` the tangential force is bounded too. This module
solves, for one disturbance (a unit push ``u`` at ``p``), the LP

    max rho  s.t.  sum_ij a_ij w_ij + rho z = 0,  a >= 0,
                   [normal]  sum_j a_ij <= F_i,
                   [torque]  low_i <= J_i^T R sum_j a_ij g_ij <= high_i

(``g_ij`` the pyramid edges with unit normal component, ``w_ij`` their wrenches,
``z = [u ; p x u]``, ``R`` object -> world) with either or both bound sets, by
HiGHS through scipy. With ``normal`` only, it is the measure's ``rho(-z)``.
"""

from __future__ import annotations

import numpy as np
from scipy.optimize import linprog

from graspsim.errors import InvalidInputError, SolverError


def _basis(n: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    a = int(np.argmin(np.abs(n)))
    e = np.zeros(3)
    e[a] = 1.0
    t1 = np.cross(n, e)
    t1 /= np.linalg.norm(t1)
    return t1, np.cross(n, t1)


def resist(contacts, point, direction, *, edges: int = 32, normal: bool = True,
           jacobians=None, torque_low=None, torque_high=None, rotation=None,
           normal_at_least=None, offset=None) -> float:
    """Largest push [N] at ``point`` (3,) [m] along unit ``direction`` (3,) (object frame)
    that the fingers can balance.

    contacts : sequence of graspsim.Contact (object frame). normal : apply the F_i
    bounds. jacobians : sequence of (3, k) finger Jacobians (world frame) with
    ``torque_low``/``torque_high`` sequences of (k,) [N m]: apply the torque bounds.
    rotation : (3, 3) object -> world (default identity). normal_at_least : None or
    (n,) float [N], lower bounds on each finger's normal force (the squeeze a
    position-controlled hand holds while pushed). offset : None or (6,) [N, N m], a
    constant wrench on the object (object frame, about its origin) the fingers must cancel
    as well, e.g. its weight: ``sum a w + rho z + offset = 0``. Returns ``inf`` if
    unbounded, 0 when even ``rho = 0`` cannot be balanced.
    """
    if not normal and jacobians is None:
        raise InvalidInputError("resist needs the normal bounds, the torque bounds, or both")
    R = np.eye(3) if rotation is None else np.asarray(rotation, float)
    u = np.asarray(direction, float)
    u = u / np.linalg.norm(u)
    p = np.asarray(point, float)
    z = np.concatenate([u, np.cross(p, u)])
    cols, owner = [], []
    angles = 2 * np.pi * np.arange(edges) / edges
    for i, c in enumerate(contacts):
        n = np.asarray(c.normal, float)
        t1, t2 = _basis(n)
        for th in angles:
            g = -n + c.friction * (np.cos(th) * t1 + np.sin(th) * t2)
            cols.append(np.concatenate([g, np.cross(np.asarray(c.point, float), g)]))
            owner.append(i)
    W = np.array(cols).T
    owner = np.array(owner)
    nv = W.shape[1] + 1
    A_eq = np.hstack([W, z[:, None]])
    b_eq = np.zeros(6) if offset is None else -np.asarray(offset, float).reshape(6)
    A_ub, b_ub = [], []
    for i, c in enumerate(contacts):
        sel = owner == i
        if normal_at_least is not None and normal_at_least[i] > 0:
            row = np.zeros(nv)
            row[:-1][sel] = -1.0
            A_ub.append(row)
            b_ub.append(-float(normal_at_least[i]))
        if normal:
            row = np.zeros(nv)
            row[:-1][sel] = 1.0
            A_ub.append(row)
            b_ub.append(float(c.max_force))
        if jacobians is not None:
            J = np.asarray(jacobians[i], float)
            T = J.T @ (R @ W[:3, sel])  # (k, edges): torque per unit coefficient
            lo, hi = np.asarray(torque_low[i], float), np.asarray(torque_high[i], float)
            for r in range(T.shape[0]):
                row = np.zeros(nv)
                row[:-1][sel] = T[r]
                A_ub.append(row.copy())
                b_ub.append(float(hi[r]))
                A_ub.append(-row)
                b_ub.append(float(-lo[r]))
    cost = np.zeros(nv)
    cost[-1] = -1.0
    res = linprog(cost, A_ub=np.array(A_ub), b_ub=np.array(b_ub), A_eq=A_eq, b_eq=b_eq,
                  bounds=[(0, None)] * nv, method="highs")
    if res.status == 3:
        return float("inf")
    if res.status == 2:
        return 0.0
    if res.status != 0:
        raise SolverError(f"torque-bound LP failed: {res.message}")
    return float(res.x[-1])
