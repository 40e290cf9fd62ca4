"""A contact: where a finger touches, the outward normal there, friction and force limit."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from graspsim.errors import (
    InvalidForceError,
    InvalidFrictionError,
    InvalidNormalError,
    NonFiniteError,
)
from graspsim.measure.tolerances import tol


def as_vector(value, name: str, dims: tuple[int, ...] = (2, 3)) -> np.ndarray:
    """A finite float vector of one of the sizes ``dims``, or a clear error."""
    try:
        v = np.asarray(value, dtype=float)
    except (TypeError, ValueError) as exc:
        raise NonFiniteError(f"{name} must be a vector of numbers, got {value!r}") from exc
    if v.ndim != 1 or v.shape[0] not in dims:
        sizes = " or ".join(str(d) for d in dims)
        raise InvalidNormalError(f"{name} must have {sizes} components, got shape {v.shape}")
    if not np.all(np.isfinite(v)):
        raise NonFiniteError(f"{name} has a non-finite component: {v.tolist()}")
    return v


@dataclass(frozen=True, eq=False)
class Contact:
    """One fingertip contact.

    point : (dim,) float, metres, on the object's surface (dim 2 or 3).
    normal : (dim,) float, the object's OUTWARD normal there; normalised on construction.
    friction : float >= 0, Coulomb coefficient ``mu``.
    max_force : float > 0, newtons: the largest normal force the finger can push with (``F_i``).
    """

    point: np.ndarray
    normal: np.ndarray
    friction: float = 0.3
    max_force: float = 1.0

    def __post_init__(self) -> None:
        p = as_vector(self.point, "contact point")
        n = as_vector(self.normal, "contact normal")
        if n.shape != p.shape:
            raise InvalidNormalError(
                f"contact normal has {n.shape[0]} components but the point has {p.shape[0]}"
            )
        length = float(np.linalg.norm(n))
        if length < tol.normal:
            raise InvalidNormalError(f"contact normal {n.tolist()} is zero and cannot be made unit")
        mu = _number(self.friction, "friction")
        if mu < 0:
            raise InvalidFrictionError(f"friction must be >= 0, got {mu}")
        force = _number(self.max_force, "max_force")
        if force <= 0:
            raise InvalidForceError(f"max_force must be > 0 newtons, got {force}")
        p = p.copy()
        n = n / length
        p.setflags(write=False)
        n.setflags(write=False)
        object.__setattr__(self, "point", p)
        object.__setattr__(self, "normal", n)
        object.__setattr__(self, "friction", mu)
        object.__setattr__(self, "max_force", force)

    @property
    def dim(self) -> int:
        return int(self.point.shape[0])

    def replace(self, **changes) -> "Contact":
        """A copy with some fields changed."""
        fields = dict(point=self.point, normal=self.normal, friction=self.friction, max_force=self.max_force)
        fields.update(changes)
        return Contact(**fields)

    def __eq__(self, other) -> bool:
        if not isinstance(other, Contact):
            return NotImplemented
        return (
            np.array_equal(self.point, other.point)
            and np.array_equal(self.normal, other.normal)
            and self.friction == other.friction
            and self.max_force == other.max_force
        )

    def __hash__(self) -> int:
        return hash((self.point.tobytes(), self.normal.tobytes(), self.friction, self.max_force))

    def __repr__(self) -> str:
        return (
            f"Contact(point={self.point.tolist()}, normal={np.round(self.normal, 6).tolist()}, "
            f"friction={self.friction}, max_force={self.max_force})"
        )


def _number(value, name: str) -> float:
    try:
        x = float(value)
    except (TypeError, ValueError) as exc:
        raise NonFiniteError(f"{name} must be a number, got {value!r}") from exc
    if not math.isfinite(x):
        raise NonFiniteError(f"{name} must be finite, got {x}")
    return x
