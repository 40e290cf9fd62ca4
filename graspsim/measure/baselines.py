"""Classical baselines (paper eq. 5, Figs. 8-9): inscribed ball and volume of the bounded a-GWS.

The volume needs the hull of ``H<=`` (qhull over the ``(s+1)^n`` Minkowski points), so it
is for comparison, not for speed. The inscribed ball takes the faster of two exact routes:
that hull where it is small (a planar object, at most :data:`ENUMERATE_AT_MOST` points in
its 3-D wrench space) and otherwise the support-point search of
:func:`graspsim.epsilon_linf`, which never forms the ``(s+1)^n`` points (the two agree to
1e-9: tests/test_epsilon.py; :func:`enumerated_ball` keeps the enumeration as the
reference). Unlike M, both depend on the torque origin and on scale; ``torque_scale`` (a
length ``lambda``, metres) divides the torques.
"""

from __future__ import annotations

import numpy as np
from scipy.spatial import ConvexHull, QhullError

from graspsim.errors import InvalidInputError, InvalidTypeError
from graspsim.measure.closure import force_closure_of
from graspsim.measure.quality import contact_list, drop_negligible, force_scale, prepare, scaled_contacts
from graspsim.measure.reference import minkowski_points



def torque_length(torque_scale, accepted: str = "") -> float:
    """``torque_scale`` as a positive, finite length [m] (torques are divided by it), or a clear error."""
    why = f"torque_scale must be a positive length in metres, got {torque_scale!r}" + (f"; {accepted}" if accepted else "")
    if isinstance(torque_scale, (bool, np.bool_)):
        raise InvalidTypeError(f"torque_scale must not be a boolean: {why}")
    if isinstance(torque_scale, (str, bytes)):
        raise InvalidTypeError(why)
    try:
        lam = float(torque_scale)
    except (TypeError, ValueError) as exc:
        raise InvalidTypeError(why) from exc
    if not np.isfinite(lam) or lam <= 0:
        raise InvalidInputError(why)
    return lam

def _scaled_points(ows, contacts, edges, torque_scale, surface_tol):
    """The Minkowski points of H<= with forces divided by ``s`` (a power of two), the model and ``s``."""
    contacts = contact_list(contacts)
    s = force_scale(contacts)
    contacts = scaled_contacts(contacts, s)
    model = prepare(ows, contacts, edges, surface_tol, scaled=True)  # every contact is checked
    rest = drop_negligible(contacts, s)
    if rest is not contacts:
        model = prepare(ows, rest, edges, surface_tol, scaled=True, check=False)
    V = minkowski_points(model)
    if torque_scale is not None:
        lam = torque_length(torque_scale)
        V = V.copy()
        V[:, model.dim :] /= lam
    return V, model, s


#: the inscribed ball enumerates the Minkowski points of a planar grasp up to this many (3-D
#: qhull of them is faster than the search there); 3-D grasps always take the search
ENUMERATE_AT_MOST = 6561


def inscribed_ball(ows, contacts, edges: int = 8, torque_scale: float | None = None, *,
                   surface_tol: float | None = None) -> float:
    """Radius of the largest ball about 0 inside the bounded a-GWS (eq. 5); 0 when not force closure.

    surface_tol : as in :func:`~graspsim.grasp_quality` (the contacts are checked against the surface).
    Exact by either route (module docstring): the enumeration for small planar grasps, else
    :func:`graspsim.epsilon_linf`'s search (any number of fingers and edges).
    """
    from graspsim.measure.ows import ObjectWrenchSpace

    if not isinstance(ows, ObjectWrenchSpace):
        raise InvalidTypeError(f"ows must be an ObjectWrenchSpace, got {type(ows).__name__}")
    contacts = contact_list(contacts)
    if torque_scale is not None:
        torque_length(torque_scale)  # the same error as the enumeration gives
    if ows.dim == 2 and 3 ** len(contacts) <= ENUMERATE_AT_MOST:
        return enumerated_ball(ows, contacts, edges, torque_scale, surface_tol=surface_tol)
    from graspsim.measure.epsilon import epsilon_linf

    return float(epsilon_linf(ows, contacts, edges, torque_scale, surface_tol=surface_tol).value)


def enumerated_ball(ows, contacts, edges: int = 8, torque_scale: float | None = None, *,
                    surface_tol: float | None = None) -> float:
    """:func:`inscribed_ball` by the hull of all ``(s+1)^n`` Minkowski points (the reference route)."""
    V, model, s = _scaled_points(ows, contacts, edges, torque_scale, surface_tol)
    if not force_closure_of(model):
        return 0.0
    hull = ConvexHull(V)
    return float(max(0.0, np.min(-hull.equations[:, -1]))) * s


def gws_volume(ows, contacts, edges: int = 8, torque_scale: float | None = None, *,
               surface_tol: float | None = None) -> float:
    """Volume of the bounded a-GWS (units N^3 m^(dw-3) before torque scaling); 0 when flat."""
    V, model, s = _scaled_points(ows, contacts, edges, torque_scale, surface_tol)
    try:
        vol = float(ConvexHull(V).volume)
    except QhullError:
        return 0.0
    return vol * s ** V.shape[1]
