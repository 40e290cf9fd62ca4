"""What a recording draws, as plain arrays (no rerun here): friction cones, force arrows, the colour bar.

Everything is 3D: planar (2D) data is drawn in the z = 0 plane. Lengths are
metres; forces are drawn as arrows of ``scale`` metres per newton.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from graspsim.measure.resistibility import blue_red

#: colours (RGBA uint8) of the things drawn over the coloured object
FATAL_COLOR = (255, 0, 255, 255)      # magenta: stands out from the blue-red map
HELPING_COLOR = (255, 170, 0, 255)    # orange
CONTACT_COLOR = (20, 200, 60, 255)    # green
CONE_COLOR = (20, 200, 60, 160)
FORCE_COLOR = (0, 190, 190, 255)      # cyan: each finger's max-force arrow


def to3(v: np.ndarray) -> np.ndarray:
    """(n, 2) or (n, 3) float -> (n, 3) float (z = 0 for planar data); (2,) or (3,) -> (3,)."""
    a = np.asarray(v, dtype=float)
    if a.shape[-1] == 3:
        return a
    pad = np.zeros(a.shape[:-1] + (3 - a.shape[-1],))
    return np.concatenate([a, pad], axis=-1)


def perpendicular_basis(n: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Two unit vectors (3,) orthogonal to the unit vector ``n`` (3,) and to each other."""
    n = np.asarray(n, float) / np.linalg.norm(n)
    a = np.array([1.0, 0.0, 0.0]) if abs(n[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    e1 = np.cross(n, a)
    e1 /= np.linalg.norm(e1)
    return e1, np.cross(n, e1)


def friction_cone_strips(point, normal, friction: float, height: float, edges: int = 8,
                         dim: int = 3) -> list[np.ndarray]:
    """Line strips (each (m, 3) float, metres) drawing a contact's friction pyramid.

    Drawn OUTSIDE the object: apex at the contact ``point``, axis along the outward
    ``normal``, each edge ``n + mu t_j`` (``t_j`` unit, in the tangent plane) scaled so the
    pyramid is ``height`` metres tall. The finger pushes along ``-n`` from inside this
    pyramid. 3D: ``edges`` edges plus the rim; 2D (``dim=2``): the two edges in the plane.
    """
    p, n = to3(point), to3(normal)
    n = n / np.linalg.norm(n)
    if dim == 2:
        t = np.array([-n[1], n[0], 0.0])
        tips = [p + height * (n + s * friction * t) for s in (1.0, -1.0)]
        return [np.stack([tips[0], p, tips[1]])]
    e1, e2 = perpendicular_basis(n)
    ang = 2 * np.pi * np.arange(edges) / edges
    tang = np.cos(ang)[:, None] * e1 + np.sin(ang)[:, None] * e2
    tips = p + height * (n + friction * tang)
    strips = [np.stack([p, tip]) for tip in tips]
    strips.append(np.vstack([tips, tips[:1]]))
    return strips


def push_arrows(points, forces, scale: float) -> tuple[np.ndarray, np.ndarray]:
    """Arrows ending at ``points`` (n, dim) [m] along ``forces`` (n, dim) [N]: (origins, vectors), (n, 3) [m].

    A push acts AT the point, so the arrow's head is the point: origin ``p - scale f``.
    """
    p = to3(np.atleast_2d(np.asarray(points, float)))
    f = to3(np.atleast_2d(np.asarray(forces, float))) * scale
    return p - f, f


def arrow_scale(extent: float, force: float) -> float:
    """Metres per newton drawing ``force`` [N] as 40 % of the object's ``extent`` [m] (1 when degenerate)."""
    if not (np.isfinite(extent) and extent > 0 and np.isfinite(force) and force > 0):
        return 1.0
    return 0.4 * extent / force


def colour_bar(lo: float, hi: float, bounds_min, bounds_max, n: int = 16):
    """A vertical colour bar beside the object, blue (``hi`` [N]) at the top to red (``lo``) at the bottom.

    bounds_min, bounds_max : (3,) the object's bounding box [m]. Returns
    ``(centers (n, 3) [m], half_sizes (n, 3) [m], colors (n, 4) uint8, labels (n,) str)``;
    the bottom, middle and top boxes are labelled with their value in newtons.
    """
    bmin, bmax = to3(bounds_min), to3(bounds_max)
    ext = float(np.linalg.norm(bmax - bmin)) or 1.0
    values = np.linspace(lo, hi, n)
    colors = blue_red(values) if hi > lo else blue_red(np.linspace(0.0, 1.0, n))
    h = 0.8 * (bmax[2] - bmin[2] if bmax[2] > bmin[2] else ext) / n
    x = bmax[0] + 0.15 * ext
    y = 0.5 * (bmin[1] + bmax[1])
    z0 = bmin[2] if bmax[2] > bmin[2] else -0.4 * ext
    centers = np.column_stack([np.full(n, x), np.full(n, y), z0 + h * (np.arange(n) + 0.5)])
    half = np.tile([0.04 * ext, 0.04 * ext, 0.5 * h], (n, 1))
    labels = [""] * n
    for k in (0, n // 2, n - 1):
        labels[k] = f"{values[k]:.4g} N"
    return centers, half, colors, labels


def legend_markdown(step: int, lo: float, hi: float, measure: float, force_closure: bool,
                    scale: float, params: dict | None = None) -> str:
    """The legend text of one step (markdown): the colour scale in newtons and the arrow scale."""
    where = ", ".join(f"{k} = {v:.6g}" for k, v in (params or {}).items())
    kind = "fatal force M u* (magenta arrow)" if force_closure else "least helping forces (orange arrows)"
    return (
        f"### Resistibility map, step {step}{' (' + where + ')' if where else ''}\n\n"
        f"Largest inward push each surface point resists, normalised on this step:\n\n"
        f"- **red** = {lo:.6g} N (weakest)\n- **blue** = {hi:.6g} N (strongest)\n\n"
        f"M = {measure:+.6g} N, force closure: {'yes' if force_closure else 'no'}; {kind}.\n\n"
        f"Arrows: 1 N = {1e3 * scale:.4g} mm. Cyan: each finger's max force F_i; green: contacts and "
        f"friction pyramids."
    )


def segment_colors(values: np.ndarray) -> np.ndarray:
    """RGBA (n, 4) uint8 of per-face values (n,) [N], blue (max) to red (min), NaN grey."""
    return blue_red(np.asarray(values, float))


def as_points(items: Sequence, attr: str) -> np.ndarray:
    """Stack ``getattr(item, attr)`` of each item into (n, 3) float (empty (0, 3) when none)."""
    if not items:
        return np.zeros((0, 3))
    return to3(np.array([np.asarray(getattr(c, attr), float) for c in items]))
