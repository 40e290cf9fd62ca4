"""Every numerical tolerance of the measure core, in one place."""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class Tolerances:
    #: rho below ``zero * sum(F_i)`` is zero (measure.md: "Treat rho below 1e-9 * sum_i F_i as zero").
    zero: float = 1e-9
    #: singular values below ``rank * s_max`` count as zero when ranking the grasp matrix.
    rank: float = 1e-10
    #: relative slack under which a basis certifies an OWS point exactly (resistibility map).
    certify: float = 1e-11
    #: relative margin used when pruning OWS points by bounds.
    prune: float = 1e-12
    #: a face whose area is below ``degenerate * bbox_diagonal**2`` is skipped.
    degenerate: float = 1e-14
    #: default distance (fraction of the bounding-box diagonal) a contact may lie off the surface.
    surface: float = 1e-4
    #: a normal shorter than this cannot be made unit.
    normal: float = 1e-12
    #: a contact normal farther than this [deg] from the surface's normal cone at its foot warns
    #: (docs/errors.md, "Normals"); one whose cosine with it is below ``normal_tangent`` is an error.
    normal_warn_deg: float = 30.0
    normal_tangent: float = 1e-9
    #: faces within ``incident * bbox_diagonal`` of a contact's foot meet there (edges, vertices).
    incident: float = 1e-9
    #: a finger whose max force is below ``negligible_force`` of the largest is left out of the
    #: measure, with a warning (docs/errors.md, "Forces").
    negligible_force: float = 1e-7


tol = Tolerances()
