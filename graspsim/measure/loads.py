"""Loads on the object besides the push: a wrench ``w`` (gravity, a task), and the gravity helper.

``grasp_quality(ows, contacts, load=w)`` (docs/measure.md, "Loads"): ``w`` is the wrench
[N, N m about ``ows.origin``] that acts on the object besides the push, a 6-vector in 3D
(3 in 2D: ``[fx, fy, tau_z]``). The grasp must produce ``rho (-z_k) - w``.
"""

from __future__ import annotations

import numpy as np

from graspsim.errors import InvalidInputError
from graspsim.measure.contact import _number, as_vector
from graspsim.measure.wrench import wrench_dim, wrench_map


def check_load(load, dim: int) -> np.ndarray | None:
    """``load`` as a float wrench of the object's size, or None for no load (None or all zeros)."""
    if load is None:
        return None
    dw = wrench_dim(dim)
    w = as_vector(load, "load", dims=(dw,))
    if not np.any(w):
        return None
    return w + 0.0


def load_about(w: np.ndarray, origin, new_origin) -> np.ndarray:
    """The same load about another torque origin: torque ``+ (o - o') x f``."""
    d = np.asarray(origin, float) - np.asarray(new_origin, float)
    if not np.any(d):
        return w
    return wrench_map(d, np.zeros_like(d)) @ w[: d.shape[0]] + np.concatenate(
        [np.zeros(d.shape[0]), w[d.shape[0]:]])


def gravity_wrench(mass, com, origin, g=None, rotation=None) -> np.ndarray:
    """The wrench of gravity on an object: force ``m g`` at its centre of mass, about ``origin``.

    mass : kg (>= 0; 0 is no load). com, origin : (3,) or (2,) metres, in the object's frame. g : the
    gravitational acceleration in the world [m/s^2], default ``(0, 0, -9.81)`` (2D:
    ``(0, -9.81)``). rotation : (3, 3) (2D: (2, 2)) world-from-object rotation of the object,
    default the identity; the force in the object's frame is ``m R^T g``.
    Returns the load ``[m R^T g ; (com - origin) x m R^T g]`` for ``grasp_quality(..., load=)``.
    """
    m = _number(mass, "mass")
    if m < 0:
        raise InvalidInputError(f"mass must be >= 0 kg, got {m}")
    c = as_vector(com, "centre of mass")
    o = as_vector(origin, "origin", dims=(c.shape[0],))
    dim = c.shape[0]
    gv = np.array([0.0, 0.0, -9.81])[-dim:] if g is None else as_vector(g, "g", dims=(dim,))
    if dim == 2 and g is None:
        gv = np.array([0.0, -9.81])
    R = np.eye(dim) if rotation is None else np.asarray(rotation, float)
    if R.shape != (dim, dim) or not np.all(np.isfinite(R)):
        raise InvalidInputError(f"rotation must be a finite {dim} x {dim} matrix, got shape {R.shape}")
    if not np.allclose(R.T @ R, np.eye(dim), atol=1e-6):
        raise InvalidInputError("rotation must be orthonormal (a rotation matrix)")
    f = m * (R.T @ gv)
    return wrench_map(c, o) @ f
