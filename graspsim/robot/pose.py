"""Rigid poses as accepted by the robot API: one parser, one representation.

A pose is returned as ``(R, t)``: ``R`` (3, 3) float rotation matrix and ``t`` (3,)
float translation [m], mapping local coordinates ``x`` to world ``R @ x + t``.
"""

from __future__ import annotations

import numpy as np

from graspsim.errors import InvalidInputError, NonFiniteError

_ORTHO_TOL = 1e-6


def as_pose(pose, name: str = "pose") -> tuple[np.ndarray, np.ndarray]:
    """Parse a pose given in one of the accepted forms.

    Accepted: ``None`` (identity); a (4, 4) homogeneous matrix; a (3,) position
    (identity rotation); a pair ``(position (3,), rotation)`` where rotation is a
    (3, 3) matrix or a (4,) unit quaternion ``wxyz``.
    Returns ``(R (3, 3) float, t (3,) float [m])``.
    """
    if pose is None:
        return np.eye(3), np.zeros(3)
    if isinstance(pose, (tuple, list)) and len(pose) == 2:
        t = _finite(pose[0], name + " position", (3,))
        rot = np.asarray(pose[1], dtype=float)
        if rot.shape == (4,):
            R = quat_to_matrix(_finite(rot, name + " quaternion", (4,)))
        else:
            R = _rotation(_finite(rot, name + " rotation", (3, 3)), name)
        return R, t
    arr = _finite(pose, name, None)
    if arr.shape == (4, 4):
        if not np.allclose(arr[3], [0, 0, 0, 1]):
            raise InvalidInputError(f"{name}: last row of a 4x4 pose must be [0, 0, 0, 1], got {arr[3]}")
        return _rotation(arr[:3, :3], name), arr[:3, 3].copy()
    if arr.shape == (3,):
        return np.eye(3), arr.copy()
    raise InvalidInputError(
        f"{name} must be None, a (4, 4) matrix, a (3,) position or (position, rotation 3x3 "
        f"or quaternion wxyz); got an array of shape {arr.shape}"
    )


def quat_to_matrix(q: np.ndarray) -> np.ndarray:
    """(3, 3) rotation matrix of a quaternion ``wxyz`` (normalised first)."""
    norm = float(np.linalg.norm(q))
    if norm < 1e-9:
        raise InvalidInputError(f"quaternion {q.tolist()} is zero")
    w, x, y, z = q / norm
    return np.array([
        [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
        [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
        [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
    ])


def matrix_to_quat(R: np.ndarray) -> np.ndarray:
    """(4,) unit quaternion ``wxyz`` of a (3, 3) rotation matrix."""
    import scipy.spatial.transform as sst

    x, y, z, w = sst.Rotation.from_matrix(R).as_quat()
    return np.array([w, x, y, z])


def _rotation(R: np.ndarray, name: str) -> np.ndarray:
    if not np.allclose(R.T @ R, np.eye(3), atol=_ORTHO_TOL) or np.linalg.det(R) < 0:
        raise InvalidInputError(f"{name}: rotation is not a proper orthonormal matrix: {R.tolist()}")
    return R.copy()


def _finite(value, name: str, shape) -> np.ndarray:
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError) as exc:
        raise InvalidInputError(f"{name} must be numbers, got {value!r}") from exc
    if shape is not None and arr.shape != shape:
        raise InvalidInputError(f"{name} must have shape {shape}, got {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise NonFiniteError(f"{name} has a non-finite entry: {arr.tolist()}")
    return arr
