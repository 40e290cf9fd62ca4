"""The resistibility map of a grasp (paper Fig. 14; measure.md "Resistibility map").

``R(p, n) = rho(-z(p))``: the largest inward normal push at ``p`` the grasp resists [N].
Exact at every face corner: each exact LP's optimal basis stays optimal over a cone
of directions, so one matrix product certifies every OWS point in that cone
(see :mod:`graspsim.measure.gauge`); LPs are solved only where no known basis covers.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from graspsim.measure.gauge import GaugeSolver
from graspsim.measure.ows import ObjectWrenchSpace
from graspsim.measure.quality import prepare
from graspsim.measure.reference import rho_lps
from graspsim.measure.tolerances import tol


@dataclass(frozen=True)
class Resistibility:
    """The map. corner : (K,) per OWS point [N]; face : (F,) min over a face's corners
    (NaN for skipped faces); vertex : (V,) min over the corners at a vertex (NaN if none).
    minimum : its minimum [N] (= M for a force-closure grasp), at OWS point ``argmin``."""

    corner: np.ndarray
    face: np.ndarray
    vertex: np.ndarray
    minimum: float
    argmin: int
    force_closure: bool
    time_s: float
    n_lps: int

    def colors(self, per: str = "vertex") -> np.ndarray:
        """RGBA uint8 colours, blue (strong) to red (weak), normalised to this map's range."""
        return blue_red(getattr(self, per))


def blue_red(values: np.ndarray) -> np.ndarray:
    """Map values to RGBA: the minimum red (255, 0, 0), the maximum blue (0, 0, 255); NaN grey."""
    v = np.asarray(values, float)
    ok = np.isfinite(v)
    out = np.full((v.shape[0], 4), 128, dtype=np.uint8)
    out[:, 3] = 255
    if ok.any():
        lo, hi = float(v[ok].min()), float(v[ok].max())
        t = np.zeros(v.shape) if hi <= lo else (v - lo) / (hi - lo)
        t = np.clip(np.nan_to_num(t), 0.0, 1.0)
        out[ok, 0] = np.round(255 * (1 - t[ok]))
        out[ok, 1] = np.round(255 * (1 - np.abs(2 * t[ok] - 1)) * 0.6)
        out[ok, 2] = np.round(255 * t[ok])
    return out


def corner_gauges(solver: GaugeSolver, D: np.ndarray) -> np.ndarray:
    """Exact ``gamma`` for every row of ``D`` (force-closure grasp)."""
    K = len(D)
    gamma = np.full(K, np.nan)
    m = solver.m
    slack = tol.certify * max(1.0, solver.model.scale)
    # visit points in a fixed pseudo-random order: a large cone of directions sharing
    # one basis is then likely to be met early, and certifies many points at once
    todo = np.random.default_rng(0).permutation(K)
    while todo.size:
        k = int(todo[0])
        sol = solver.solve(D[k])
        gamma[k] = sol.gamma
        todo = todo[1:]
        cert = solver.certifier(sol)
        if cert is None or todo.size == 0:
            continue
        H, T = cert
        Dt = D[todo]
        ok = (Dt @ H.T).max(axis=1) <= slack
        gamma[todo[ok]] = Dt[ok] @ T[m]
        todo = todo[~ok]
    return gamma


def resistibility(ows: ObjectWrenchSpace, contacts, edges: int = 8, *, surface_tol=None) -> Resistibility:
    """The exact resistibility map of a grasp, per face corner, per face and per vertex."""
    t0 = time.perf_counter()
    model = prepare(ows, list(contacts), edges, surface_tol)
    D = -ows.wrenches
    solver = GaugeSolver(model)
    fc = False
    if solver.full_rank:
        margin, _ = solver.center()
        fc = margin > tol.zero * model.scale
    if fc:
        rho = 1.0 / corner_gauges(solver, D)
        n_lps = solver.n_lps + 1
    else:
        rho = rho_lps(model, D)
        rho[rho < tol.zero * model.scale] = 0.0
        n_lps = len(D)
    nf, nv = len(ows.face_vertices), len(ows.vertices)
    face = np.full(nf, np.inf)
    np.minimum.at(face, ows.faces, rho)
    vertex = np.full(nv, np.inf)
    if ows.mode == "exact":
        np.minimum.at(vertex, ows.corner_vertex, rho)
    else:
        fv = ows.face_vertices[ows.faces]
        for c in range(fv.shape[1]):
            np.minimum.at(vertex, fv[:, c], rho)
    face[~np.isfinite(face)] = np.nan
    vertex[~np.isfinite(vertex)] = np.nan
    k = int(np.argmin(rho))
    return Resistibility(rho, face, vertex, float(rho[k]), k, fc, time.perf_counter() - t0, n_lps)
