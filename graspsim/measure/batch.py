"""Many grasps on one object: :func:`grasp_quality_many`, equal to single calls, cheaper per grasp.

What a single call spends outside the measure itself is shared here: the object is
checked once, every contact of every grasp is located on the surface by one nearest-face
query, the grasp-independent caches (disturbance columns, box hierarchy, the first
columns of the helping-force LP) are built once, and the rest of the per-grasp work
is the same arithmetic as :func:`graspsim.measure.quality.grasp_quality`, so the
values agree with single calls (the tests compare them at 1e-9; in practice they are
bit for bit the same).
"""

from __future__ import annotations

import math
import time

import numpy as np

from graspsim.errors import ContactOffSurfaceError, GraspsimError, InvalidInputError, InvalidTypeError
from graspsim.measure import quality as _q
from graspsim.measure.negative import NEGATIVE_SETS
from graspsim.measure.ows import ObjectWrenchSpace
from graspsim.measure.surface import check_normals, surface_limit


def grasp_quality_many(
    ows: ObjectWrenchSpace,
    grasps,
    edges: int = 8,
    *,
    negative: str = "w1",
    surface_tol: float | None = None,
    load=None,
) -> list[_q.Quality]:
    """The measure of every grasp in ``grasps`` on one object: a list of :class:`Quality`.

    ows : the object's :class:`ObjectWrenchSpace`. grasps : a sequence of grasps, each a
    sequence of :class:`Contact` (grasps may have different numbers of contacts).
    edges, negative, surface_tol, load : as in :func:`graspsim.grasp_quality`, the same for
    every grasp. Each result equals ``grasp_quality(ows, grasp, edges, ...)``; its
    ``time_s`` is that grasp's own computation plus an equal share of the shared work.
    A bad grasp raises the error a single call would, its message prefixed by
    ``grasp <index>:`` (0-based; contacts are checked for every grasp before any is scored).
    """
    t0 = time.perf_counter()
    if not isinstance(ows, ObjectWrenchSpace):
        raise InvalidTypeError(f"ows must be an ObjectWrenchSpace, got {type(ows).__name__}")
    if not isinstance(negative, str) or negative not in NEGATIVE_SETS:
        raise InvalidInputError(f"negative must be one of {list(NEGATIVE_SETS)}, got {negative!r}")
    if isinstance(grasps, (str, bytes, dict)) or not hasattr(grasps, "__iter__"):
        raise InvalidTypeError(
            f"grasps must be a sequence of grasps (sequences of Contact), got {type(grasps).__name__}"
        )
    from graspsim.measure.loads import check_load, load_about

    w = check_load(load, ows.dim)
    near = _q.well_placed(ows)
    if w is not None and near is not ows:
        w = load_about(w, ows.origin, near.origin)
    grasps = [_prefixed(g, _q.contact_list, cs) for g, cs in enumerate(grasps)]
    if not grasps:
        return []
    _check_surface(ows, grasps, surface_tol)
    _q.disturbances_t(ows)
    _q.wrench_tree(ows)
    shared = (time.perf_counter() - t0) / len(grasps)
    if w is not None:  # the loaded route (the same steps as grasp_quality's)
        return [_prefixed(g, _one_loaded, near, cs, edges, negative, surface_tol, shared, w)
                for g, cs in enumerate(grasps)]
    return [_prefixed(g, _one, ows, cs, edges, negative, surface_tol, shared) for g, cs in enumerate(grasps)]


def _prefixed(g: int, fn, *args):
    """``fn(*args)``, with a library error's message prefixed by ``grasp <g>:``."""
    try:
        return fn(*args)
    except GraspsimError as exc:
        try:
            new = type(exc)(f"grasp {g}: {exc}")
        except Exception:  # an error type with another constructor: keep it as it is
            raise exc from None
        raise new from exc


def _check_surface(ows: ObjectWrenchSpace, grasps: list, surface_tol) -> None:
    """The contact checks of every grasp, with one nearest-face query for all their contacts."""
    limit = surface_limit(ows, surface_tol)
    for g, cs in enumerate(grasps):
        dims = {c.dim for c in cs}
        if dims != {ows.dim}:
            _prefixed(g, _q.prepare, ows, cs, 8, surface_tol)  # raises the single call's error
    pts = np.array([c.point for cs in grasps for c in cs], dtype=float)
    faces, feet, dists = ows.closest_many(pts)
    ends = np.cumsum([len(cs) for cs in grasps])
    starts = ends - np.array([len(cs) for cs in grasps])
    if math.isfinite(limit):
        bad = np.flatnonzero(dists > limit)
        if bad.size:
            k = int(bad[0])
            g = int(np.searchsorted(ends, k, side="right"))
            i = k - int(starts[g])
            c = grasps[g][i]
            raise ContactOffSurfaceError(
                f"grasp {g}: contact {i + 1} at {c.point.tolist()} is {float(dists[k]):.3g} m from the surface "
                f"(nearest: face {int(faces[k])} at {np.round(feet[k], 6).tolist()}); accepted: within "
                f"{limit:.3g} m (surface_tol)"
            )
    for g, cs in enumerate(grasps):
        a, b = int(starts[g]), int(ends[g])
        _prefixed(g, check_normals, ows, cs, faces[a:b], feet[a:b])


def _one(ows, contacts, edges, negative, surface_tol, shared) -> _q.Quality:
    """``grasp_quality`` of one grasp whose contacts are already checked: the same steps and arithmetic."""
    t0 = time.perf_counter() - shared
    s = _q.force_scale(contacts)
    if s != 1.0:
        contacts = _q.scaled_contacts(contacts, s)
    if not _q.negligible(contacts):
        return _q._unscale(_q._quality(ows, contacts, edges, negative, surface_tol, t0, check=False), s)
    q = _q._quality(ows, _q.drop_negligible(contacts, s), edges, negative, surface_tol, t0, check=False)
    if not q.force_closure and negative == "w1":
        q = _q.Quality(value=0.0, force_closure=False, fatal=None, helping=(), helping_total=0.0, rho_min=0.0,
                       time_s=time.perf_counter() - t0, n_lps=q.n_lps, negative=negative,
                       extra={"helping_index": np.zeros(0, dtype=np.int64), "helping_rho": np.zeros(0)})
    return _q._unscale(q, s)


def _one_loaded(ows, contacts, edges, negative, surface_tol, shared, w) -> _q.Quality:
    """``grasp_quality(..., load=w)`` of one grasp whose contacts are already checked."""
    t0 = time.perf_counter() - shared
    s = _q.force_scale(contacts)
    if s != 1.0:
        contacts = _q.scaled_contacts(contacts, s)
    rest = _q.drop_negligible(contacts, s) if _q.negligible(contacts) else contacts
    return _q._unscale(_q._quality(ows, rest, edges, negative, surface_tol, t0, check=False, load=w / s), s)
