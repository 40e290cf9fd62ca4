"""An independent force-closure test (not used by the measure itself).

A grasp is force closure exactly when its primitive wrenches positively span
the wrench space: rank ``dw`` and a strictly positive combination summing to 0
(the classical test, e.g. Murray, Li & Sastry, ch. 5). One LP:
``max t  s.t.  W a = 0,  a_j >= t,  sum a <= 1``; force closure iff ``t > 0``.

Called like the other measure functions, ``is_force_closure(ows, contacts, edges)``:
the contacts are checked against the object's surface (distance and normals,
graspsim/measure/surface.py) and the torque origin is the OWS's. The older form
``is_force_closure(contacts, origin, edges)`` (no surface check) still works with a
:class:`~graspsim.errors.GraspsimDeprecationWarning`.
"""

from __future__ import annotations

import warnings

import numpy as np

from graspsim.errors import GraspsimDeprecationWarning, InvalidTypeError
from graspsim.measure.contact import as_vector
from graspsim.measure.forces import ForceModel, force_model
from graspsim.measure.lp import INF, solve_lp
from graspsim.measure.tolerances import tol


def is_force_closure(ows, contacts=None, edges: int = 8, *, surface_tol: float | None = None) -> bool:
    """Whether the grasp is force closure, decided from the primitive wrenches alone.

    ows : the object's :class:`~graspsim.ObjectWrenchSpace` (its origin is the torque origin);
    contacts : sequence of :class:`~graspsim.Contact`; edges : friction pyramid edges (3D, >= 3);
    surface_tol : as in :func:`~graspsim.grasp_quality`. Deprecated form:
    ``is_force_closure(contacts, origin, edges)``.
    """
    from graspsim.measure.ows import ObjectWrenchSpace

    if isinstance(ows, ObjectWrenchSpace):
        from graspsim.measure.quality import drop_negligible, force_scale, prepare, scaled_contacts

        cs = _list(contacts)
        s = force_scale(cs)
        cs = scaled_contacts(cs, s)
        model = prepare(ows, cs, edges, surface_tol, scaled=True)  # every contact is checked
        rest = drop_negligible(cs, s)  # as grasp_quality does (docs/errors.md, "Forces")
        if rest is not cs:
            model = prepare(ows, rest, edges, surface_tol, scaled=True, check=False)
        return force_closure_of(model)
    # the old form: (contacts, origin, edges)
    warnings.warn(
        "is_force_closure(contacts, origin, edges) is deprecated: call is_force_closure(ows, contacts, edges) "
        "like the other measure functions (it checks the contacts against the surface)",
        GraspsimDeprecationWarning,
        stacklevel=2,
    )
    if contacts is None:
        raise InvalidTypeError(
            f"is_force_closure takes (ows, contacts, edges); got {type(ows).__name__} and no contacts"
        )
    cs = _list(ows)
    origin = as_vector(contacts, "origin")
    from graspsim.measure.quality import check_grasp_size, force_scale, scaled_contacts

    check_grasp_size(cs, edges)

    return force_closure_of(force_model(scaled_contacts(cs, force_scale(cs)), origin, edges))


def _list(contacts) -> list:
    from graspsim.measure.quality import contact_list

    return contact_list(contacts)


def force_closure_of(model: ForceModel) -> bool:
    """The test on a built :class:`~graspsim.measure.forces.ForceModel` (no argument checks)."""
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
