"""The grasp measure M (paper eqs. 11-14, measure.md "The measure"), computed exactly and fast."""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import numpy as np

from graspsim.errors import ContactOffSurfaceError, DimensionMismatchError, InvalidInputError
from graspsim.measure.forces import ForceModel, force_model
from graspsim.measure.gauge import GaugeSolver
from graspsim.measure.negative import NEGATIVE_SETS, helping_force
from graspsim.measure.ows import ObjectWrenchSpace
from graspsim.measure.positive import max_gauge
from graspsim.measure.tolerances import tol
from graspsim.measure.tree import WrenchTree


@dataclass(frozen=True)
class FatalSpot:
    """Where a single push breaks the grasp first: face, point [m], fatal force ``M u*`` [N]."""

    face: int
    point: np.ndarray
    force: np.ndarray


@dataclass(frozen=True)
class HelpingForce:
    """One term of the least helping-force distribution (eq. 15): face, point [m], force [N]."""

    face: int
    point: np.ndarray
    force: np.ndarray

    @property
    def magnitude(self) -> float:
        return float(np.linalg.norm(self.force))


@dataclass(frozen=True)
class Quality:
    """The measure of one grasp.

    value : signed M [N]: > 0 the largest push anywhere the grasp always resists,
        < 0 minus the least total helping push that restores force closure.
    force_closure : bool.  fatal : FatalSpot or None.  helping : tuple of HelpingForce.
    helping_total : [N], 0 for force closure.  rho_min : min_k rho(-z_k) over the
        bounded a-GWS (the raw positive part; 0 when not force closure).
    time_s : wall time of the computation.  n_lps : LPs solved.  method : route used.
    """

    value: float
    force_closure: bool
    fatal: FatalSpot | None
    helping: tuple
    helping_total: float
    rho_min: float
    time_s: float
    n_lps: int
    method: str = "fast"
    negative: str = "w1"
    extra: dict = field(default_factory=dict, repr=False)

    def as_dict(self) -> dict:
        """A JSON-ready summary."""
        out = {
            "measure": self.value,
            "force_closure": self.force_closure,
            "rho_min": self.rho_min,
            "helping_total": self.helping_total,
            "time_ms": 1e3 * self.time_s,
            "n_lps": self.n_lps,
            "method": self.method,
        }
        if self.fatal is not None:
            out["fatal"] = {
                "face": self.fatal.face,
                "point": self.fatal.point.tolist(),
                "force": self.fatal.force.tolist(),
            }
        out["helping"] = [
            {"face": h.face, "point": h.point.tolist(), "force": h.force.tolist()} for h in self.helping
        ]
        return out


def disturbances_t(ows: ObjectWrenchSpace) -> np.ndarray:
    """The disturbance wrenches ``-z_k`` as columns, (dw, K) C-contiguous (cached)."""
    if "DT" not in ows._cache:
        ows._cache["DT"] = np.ascontiguousarray(-ows.wrenches.T)
    return ows._cache["DT"]


def wrench_tree(ows: ObjectWrenchSpace) -> WrenchTree | None:
    """The OWS's box hierarchy (built once, cached); None for small objects."""
    if len(ows) < 2000:
        return None
    if "wrench_tree" not in ows._cache:
        ows._cache["wrench_tree"] = WrenchTree.build(-ows.wrenches)
    return ows._cache["wrench_tree"]


def prepare(ows: ObjectWrenchSpace, contacts, edges: int, surface_tol: float | None) -> ForceModel:
    """Validate a grasp against its object and build the force model."""
    if not isinstance(ows, ObjectWrenchSpace):
        raise InvalidInputError(f"ows must be an ObjectWrenchSpace, got {type(ows).__name__}")
    contacts = list(contacts)
    model = force_model(contacts, ows.origin, edges)
    if model.dim != ows.dim:
        raise DimensionMismatchError(f"contacts are {model.dim}D but the object is {ows.dim}D")
    limit = tol.surface * ows.size if surface_tol is None else float(surface_tol)
    if math.isfinite(limit):
        faces, feet, dists = ows.closest_many(np.array([c.point for c in contacts]))
        for i, c in enumerate(contacts):
            face, foot, dist = int(faces[i]), feet[i], float(dists[i])
            if dist > limit:
                raise ContactOffSurfaceError(
                    f"contact {i + 1} at {c.point.tolist()} is {dist:.3g} m from the surface "
                    f"(nearest: face {face} at {np.round(foot, 6).tolist()}); accepted: within "
                    f"{limit:.3g} m (surface_tol)"
                )
    return model


def grasp_quality(
    ows: ObjectWrenchSpace,
    contacts,
    edges: int = 8,
    *,
    negative: str = "w1",
    surface_tol: float | None = None,
) -> Quality:
    """The signed measure M of a grasp, exactly (measure.md), with its fatal spot or helping forces.

    ows : the object's :class:`ObjectWrenchSpace`. contacts : sequence of :class:`Contact`
    (1 or more; 2D or 3D like the object). edges : friction pyramid edges in 3D (>= 3;
    2D always uses 2). negative : ``"w1"`` (default, continuous) or ``"full"`` (eq. 4
    read literally, discontinuous at the force-closure boundary). surface_tol : how far
    [m] a contact may be from the surface (default 1e-4 of the object's size; ``inf`` skips).
    """
    if negative not in NEGATIVE_SETS:
        raise InvalidInputError(f"negative must be one of {list(NEGATIVE_SETS)}, got {negative!r}")
    t0 = time.perf_counter()
    model = prepare(ows, contacts, edges, surface_tol)
    solver = GaugeSolver(model)
    zero = tol.zero * model.scale
    fc = False
    if solver.full_rank:
        margin, y0 = solver.center()
        fc = margin > zero
    if fc:
        gamma, k = max_gauge(solver, disturbances_t(ows), y0, wrench_tree(ows))
        M = 1.0 / gamma
        fatal = FatalSpot(face=int(ows.faces[k]), point=ows.points[k].copy(), force=M * ows.directions[k])
        return Quality(
            value=M, force_closure=True, fatal=fatal, helping=(), helping_total=0.0, rho_min=M,
            time_s=time.perf_counter() - t0, n_lps=solver.n_lps + 1, negative=negative,
            extra={"fatal_index": k},
        )
    total, ks, rho, n_lps = helping_force(model, disturbances_t(ows), negative)
    if total <= zero:
        total, ks, rho = 0.0, ks[:0], rho[:0]
    helping = tuple(
        HelpingForce(face=int(ows.faces[k]), point=ows.points[k].copy(), force=r * ows.directions[k])
        for k, r in sorted(zip(ks.tolist(), rho.tolist()), key=lambda kr: -kr[1])
    )
    return Quality(
        value=-total, force_closure=False, fatal=None, helping=helping, helping_total=total, rho_min=0.0,
        time_s=time.perf_counter() - t0, n_lps=n_lps + (1 if solver.full_rank else 0), negative=negative,
        extra={"helping_index": ks, "helping_rho": rho},
    )
