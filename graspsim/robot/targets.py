"""Contact targets for the hand: one (point, outward normal) per finger."""

from __future__ import annotations

import numpy as np

from graspsim.errors import InvalidInputError, InvalidNormalError, NonFiniteError


def as_targets(targets, count: int = 3) -> tuple[np.ndarray, np.ndarray]:
    """Parse ``count`` contact targets.

    targets : sequence of ``count`` items, each a pair ``(point (3,), normal (3,))`` or an
        object with ``.point`` and ``.normal`` (e.g. ``graspsim.Contact``); or a
        ``(count, 2, 3)`` array. Metres; normals are the object's OUTWARD normals.
    Returns ``points (count, 3) float [m]`` and unit ``normals (count, 3) float``.
    """
    items = list(targets) if not isinstance(targets, np.ndarray) else list(targets)
    if len(items) != count:
        raise InvalidInputError(f"need exactly {count} contact targets (one per finger), got {len(items)}")
    points = np.zeros((count, 3))
    normals = np.zeros((count, 3))
    for k, item in enumerate(items):
        if hasattr(item, "point") and hasattr(item, "normal"):
            p, n = item.point, item.normal
        else:
            try:
                p, n = item
            except (TypeError, ValueError) as exc:
                raise InvalidInputError(
                    f"target {k + 1} must be (point, normal) or have .point/.normal, got {item!r}"
                ) from exc
        p = np.asarray(p, dtype=float)
        n = np.asarray(n, dtype=float)
        if p.shape != (3,) or n.shape != (3,):
            raise InvalidInputError(f"target {k + 1}: point and normal must be (3,), got {p.shape}, {n.shape}")
        if not (np.all(np.isfinite(p)) and np.all(np.isfinite(n))):
            raise NonFiniteError(f"target {k + 1} has a non-finite coordinate: {p.tolist()}, {n.tolist()}")
        length = float(np.linalg.norm(n))
        if length < 1e-12:
            raise InvalidNormalError(f"target {k + 1}: normal {n.tolist()} is zero")
        points[k], normals[k] = p, n / length
    return points, normals
