"""Finger force polytopes: the friction pyramid intersected with the joint-torque box.

A finger with translational fingertip Jacobian ``J`` (3 x q, world frame) and joint torque
limits ``lower <= tau <= upper`` presses the contact force ``f`` (object frame, on the object)
with ``tau = J^T R f`` (``R`` object -> world). Its exact force set is

    P = { f : f in the friction pyramid,  lower <= J^T R f <= upper  [,  -n . f <= F] }

(the optional cap ``F`` is eq. 10's normal bound, which the physics check's torque-bounded LP
keeps too). :func:`torque_force_set` returns the vertices of ``P`` (a small 3D polytope, by
scipy's HalfspaceIntersection from its Chebyshev centre) for ``Contact(..., force_set=V)``,
which the measure then uses exactly (docs/measure.md, "Torque-exact finger force sets").
"""

from __future__ import annotations

import numpy as np

from graspsim.errors import InvalidInputError, SolverError
from graspsim.measure.forces import check_edges, tangent_basis


def pyramid_halfspaces(normal: np.ndarray, friction: float, edges: int) -> np.ndarray:
    """The friction pyramid's side rows ``a . f <= 0`` (s, 3), the facets of the measure's pyramid."""
    n = np.asarray(normal, float)
    n = n / np.linalg.norm(n)
    t1, t2 = tangent_basis(n)
    s = check_edges(edges)
    phi = 2.0 * np.pi * (np.arange(s) + 0.5) / s
    m = np.cos(phi)[:, None] * t1 + np.sin(phi)[:, None] * t2
    sides = m + friction * np.cos(np.pi / s) * n
    return sides / np.linalg.norm(sides, axis=1, keepdims=True)


def torque_force_set(normal, friction: float, jacobian, lower, upper, *, edges: int = 8, rotation=None,
                     max_force: float | None = None) -> np.ndarray:
    """Vertices (k, 3) [N, object frame] of the finger's exact force set (module docstring).

    normal : the object's outward normal at the contact (object frame). friction : mu >= 0.
    jacobian : (3, q) world-frame translational Jacobian of the fingertip. lower, upper : (q,)
    joint torque limits [N m] with ``lower < 0 < upper``. edges : pyramid edges (as the measure's).
    rotation : (3, 3) object -> world (default identity). max_force : optional cap on the normal
    force [N] (eq. 10's F_i: what the physics check's LP keeps); needed when the torque box alone
    leaves the set unbounded (a Jacobian of rank < 3).
    """
    from scipy.optimize import linprog
    from scipy.spatial import HalfspaceIntersection

    n = np.asarray(normal, float)
    n = n / np.linalg.norm(n)
    R = np.eye(3) if rotation is None else np.asarray(rotation, float)
    J = np.asarray(jacobian, float)
    lo, hi = np.asarray(lower, float).ravel(), np.asarray(upper, float).ravel()
    if J.ndim != 2 or J.shape[0] != 3 or lo.shape != (J.shape[1],) or hi.shape != lo.shape:
        raise InvalidInputError(
            f"jacobian must be (3, q) with lower and upper (q,), got {J.shape}, {lo.shape}, {hi.shape}"
        )
    if not (np.all(lo < 0) and np.all(hi > 0)):
        raise InvalidInputError("joint torque limits must satisfy lower < 0 < upper (a finger can press with 0)")
    T = J.T @ R  # (q, 3): torques per unit force in the object frame
    rows = [np.vstack([T, -T])]
    offs = [np.concatenate([hi, -lo])]
    if friction > 0:
        rows.append(pyramid_halfspaces(n, friction, edges))
        offs.append(np.zeros(len(rows[-1])))
    if max_force is not None:
        rows.append(-n[None, :])
        offs.append(np.array([float(max_force)]))
    A, b = np.vstack(rows), np.concatenate(offs)
    if friction == 0:  # the segment f = -a n, 0 <= a <= amax
        t = A @ -n
        with np.errstate(divide="ignore"):
            amax = np.min(np.where(t > 0, b / np.where(t > 0, t, 1.0), np.inf))
        if not np.isfinite(amax):
            raise InvalidInputError("the finger's normal force is unbounded: give max_force")
        return np.array([-amax * n])
    # bounded? the largest normal force over the set
    top = linprog(n, A_ub=A, b_ub=b, bounds=[(None, None)] * 3, method="highs")
    if top.status == 3:
        raise InvalidInputError("the finger's force set is unbounded (Jacobian of rank < 3): give max_force")
    if top.status != 0:
        raise SolverError(f"force-set LP failed: {top.message}")
    # the Chebyshev centre: a strictly interior point for the halfspace intersection
    norms = np.linalg.norm(A, axis=1)
    c = np.zeros(4)
    c[3] = -1.0
    cheb = linprog(c, A_ub=np.hstack([A, norms[:, None]]), b_ub=b, bounds=[(None, None)] * 3 + [(0, None)],
                   method="highs")
    if cheb.status != 0 or cheb.x[3] <= 1e-12 * max(1.0, float(-top.fun)):
        raise SolverError("the finger's force set has no interior (check the friction and torque limits)")
    hs = HalfspaceIntersection(np.hstack([A, -b[:, None]]), cheb.x[:3])
    V = hs.intersections
    scale = float(np.abs(V).max())
    V = V[np.unique(np.round(V / scale, 10), axis=0, return_index=True)[1]]
    return V[np.lexsort(V.T[::-1])]  # a deterministic order


#: the values of the scenario option ``[robot] finger_force_set``
FINGER_FORCE_SETS = ("eq10", "torque_exact")


def torque_exact_contacts(contacts, jacobians, torque_low, torque_high, *, rotation=None, edges: int = 8) -> list:
    """The contacts with each finger's exact force set (``[robot] finger_force_set = "torque_exact"``).

    contacts : the eq. 10 contacts (their ``max_force`` is F_i, kept as the normal cap, as the
    physics check's torque-bounded LP keeps it). jacobians, torque_low, torque_high : per contact
    the (3, q) world-frame fingertip Jacobian and its (q,) joint torque limits [N m]. rotation :
    object -> world. Returns new contacts with ``force_set`` = pyramid ∩ torque box ∩ cap.
    """
    return [c.replace(force_set=torque_force_set(c.normal, c.friction, J, lo, hi, edges=edges, rotation=rotation,
                                                 max_force=c.max_force))
            for c, J, lo, hi in zip(contacts, jacobians, torque_low, torque_high)]
