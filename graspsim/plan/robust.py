"""The robust objective: the worst M when the contacts land up to a radius off their planned points.

:func:`robust_measure` moves each contact in turn by ``radius`` along ``directions``
evenly spaced tangent directions at its point (the first along ``normal x e``, ``e``
the coordinate axis least aligned with the normal), puts the moved point on the
nearest surface point with that face's outward normal, keeps the finger's force
bound F_i and friction, and returns the smallest M over these ``3 x directions``
grasps and the planned one. The moved grasps are scored in one batch
(``graspsim.grasp_quality_many``). An approximation, stated in docs/plan.md: F_i is not
recomputed for the moved contact (the IK pose would change a little), and only one
contact moves at a time.
"""

from __future__ import annotations

import math

import numpy as np

from graspsim.measure.batch import grasp_quality_many
from graspsim.measure.contact import Contact
from graspsim.measure.robust import tangent_offsets


def moved_grasps(ows, contacts, radius: float, directions: int = 4) -> list[list]:
    """The grasps with one contact moved by ``radius`` [m] (see module docstring): the tangent
    offsets of :func:`graspsim.robust_quality` (the canonical tangents of measure.md), projected
    to the nearest surface point."""
    pts, who = [], []
    for i, c in enumerate(contacts):
        for u in tangent_offsets(c, directions):
            pts.append(np.asarray(c.point, float) + radius * u)
            who.append(i)
    if not pts:
        return []
    faces, feet, _ = ows.closest_many(np.array(pts))
    grasps = []
    for i, face, foot in zip(who, faces, feet):
        g = list(contacts)
        c = contacts[i]
        g[i] = Contact(foot, ows.face_normals[int(face)], c.friction, c.max_force)
        grasps.append(g)
    return grasps


def robust_measure(ows, contacts, radius: float, *, edges: int = 8, negative: str = "w1",
                   directions: int = 4, nominal: float | None = None) -> float:
    """The worst M [N] over the planned grasp and its contacts moved by ``radius`` [m]."""
    grasps = moved_grasps(ows, contacts, radius, directions)
    values = [q.value for q in grasp_quality_many(ows, grasps, edges, negative=negative, surface_tol=float("inf"))]
    worst = min((float(v) for v in values), default=math.inf)
    return min(worst, math.inf if nominal is None else float(nominal))
