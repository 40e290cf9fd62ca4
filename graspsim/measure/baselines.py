"""Classical baselines (paper eq. 5, Figs. 8-9): inscribed ball and volume of the bounded a-GWS.

Both need the hull of ``H<=`` (qhull over the ``(s+1)^n`` Minkowski points), so they
are for comparison, not for speed. Unlike M, both depend on the torque origin and
on scale; ``torque_scale`` (a length ``lambda``, metres) divides the torques.
"""

from __future__ import annotations

import numpy as np
from scipy.spatial import ConvexHull, QhullError

from graspsim.errors import InvalidInputError
from graspsim.measure.closure import is_force_closure
from graspsim.measure.quality import prepare
from graspsim.measure.reference import minkowski_points


def _scaled_points(ows, contacts, edges, torque_scale):
    model = prepare(ows, contacts, edges, float("inf"))
    V = minkowski_points(model)
    if torque_scale is not None:
        lam = float(torque_scale)
        if not np.isfinite(lam) or lam <= 0:
            raise InvalidInputError(f"torque_scale must be a positive length in metres, got {torque_scale!r}")
        V = V.copy()
        V[:, model.dim :] /= lam
    return V


def inscribed_ball(ows, contacts, edges: int = 8, torque_scale: float | None = None) -> float:
    """Radius of the largest ball about 0 inside the bounded a-GWS (eq. 5); 0 when not force closure."""
    contacts = list(contacts)
    V = _scaled_points(ows, contacts, edges, torque_scale)
    if not is_force_closure(contacts, ows.origin, edges):
        return 0.0
    hull = ConvexHull(V)
    return float(max(0.0, np.min(-hull.equations[:, -1])))


def gws_volume(ows, contacts, edges: int = 8, torque_scale: float | None = None) -> float:
    """Volume of the bounded a-GWS (units N^3 m^(dw-3) before torque scaling); 0 when flat."""
    V = _scaled_points(ows, list(contacts), edges, torque_scale)
    try:
        return float(ConvexHull(V).volume)
    except QhullError:
        return 0.0
