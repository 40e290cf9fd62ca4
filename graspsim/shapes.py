"""Built-in planar shapes: polygons named in scenario files (``[object] shape = "letter_c"``).

Every shape is a function of keyword parameters in metres returning its
vertices as a counter-clockwise ``(n, 2) float`` array, metres. The registry
:data:`SHAPES` maps the scenario name to the function; :func:`make_shape`
checks the parameters by name against the function's signature.

The two shapes of the paper's section 4.1 (its Fig. 7 is not in the text; the
dimensions here are this project's choice, see docs/planar.md):

- ``letter_c``: a block letter C opening toward +x. Outer box ``[0, width] x
  [0, height]``; a back wall ``[0, thickness]`` wide and two arms
  ``thickness`` thick along the bottom and the top.
- ``half_c``: the upper half of that C, cut along its horizontal symmetry
  axis ``y = height / 2``: the upper arm and the upper half of the back wall,
  in the same frame, so the two shapes share the upper arm exactly.
"""

from __future__ import annotations

import inspect
import math
from collections.abc import Callable, Mapping

import numpy as np

from graspsim.errors import InvalidInputError, InvalidPolygonError


def _positive(name: str, value: float) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise InvalidInputError(f"shape parameter {name!r} must be a number, got {value!r}")
    v = float(value)
    if not math.isfinite(v) or v <= 0:
        raise InvalidPolygonError(f"shape parameter {name!r} must be a finite number > 0, got {value!r}")
    return v


def _c_dims(width: float, height: float, thickness: float) -> tuple[float, float, float]:
    w, h, t = _positive("width", width), _positive("height", height), _positive("thickness", thickness)
    if not t < w:
        raise InvalidPolygonError(f"thickness ({t} m) must be less than width ({w} m): the arms need a free length")
    if not 2 * t < h:
        raise InvalidPolygonError(f"2 * thickness ({2 * t} m) must be less than height ({h} m): the C needs an opening")
    return w, h, t


def letter_c(width: float = 0.06, height: float = 0.08, thickness: float = 0.02) -> np.ndarray:
    """Block letter C opening toward +x, lower-left outer corner at (0, 0).

    width, height : outer size [m]; thickness : of the back wall and both arms [m].
    Returns (8, 2) float, metres, counter-clockwise.
    """
    w, h, t = _c_dims(width, height, thickness)
    return np.array(
        [[0, 0], [w, 0], [w, t], [t, t], [t, h - t], [w, h - t], [w, h], [0, h]], dtype=float
    )


def half_c(width: float = 0.06, height: float = 0.08, thickness: float = 0.02) -> np.ndarray:
    """Upper half of :func:`letter_c` with the same parameters, in the same frame.

    The cut is the C's horizontal symmetry axis ``y = height / 2``: the result
    is the upper arm plus the upper half of the back wall (an inverted L).
    Returns (6, 2) float, metres, counter-clockwise.
    """
    w, h, t = _c_dims(width, height, thickness)
    return np.array([[0, h / 2], [t, h / 2], [t, h - t], [w, h - t], [w, h], [0, h]], dtype=float)


#: the most sides of a regular polygon (a finer one is a circle for any purpose here)
MAX_SIDES = 100_000


def rectangle(width: float = 0.1, height: float = 0.05) -> np.ndarray:
    """Axis-aligned rectangle centred on (0, 0). Returns (4, 2) float, metres, counter-clockwise."""
    w, h = _positive("width", width) / 2, _positive("height", height) / 2
    return np.array([[-w, -h], [w, -h], [w, h], [-w, h]], dtype=float)


def regular_polygon(sides: int = 6, radius: float = 0.05) -> np.ndarray:
    """Regular polygon centred on (0, 0), first vertex on +x.

    sides : int >= 3; radius : circumradius [m]. Returns (sides, 2) float, metres, counter-clockwise.
    """
    if isinstance(sides, bool) or not isinstance(sides, int) or not 3 <= sides <= MAX_SIDES:
        raise InvalidPolygonError(f"shape parameter 'sides' must be an integer from 3 to {MAX_SIDES}, got {sides!r}")
    r = _positive("radius", radius)
    a = 2 * np.pi * np.arange(sides) / sides
    return np.stack([r * np.cos(a), r * np.sin(a)], axis=1)


SHAPES: dict[str, Callable[..., np.ndarray]] = {
    "letter_c": letter_c,
    "half_c": half_c,
    "rectangle": rectangle,
    "regular_polygon": regular_polygon,
}


def shape_parameters(name: str) -> dict[str, object]:
    """The accepted parameters of shape ``name`` with their defaults."""
    func = _lookup(name)
    return {p.name: p.default for p in inspect.signature(func).parameters.values()}


def make_shape(name: str, params: Mapping[str, object] | None = None) -> np.ndarray:
    """Vertices of built-in shape ``name`` with ``params`` (others at their defaults).

    Returns (n, 2) float, metres, counter-clockwise. Raises
    :class:`~graspsim.errors.InvalidInputError` for an unknown shape or
    parameter (listing the accepted ones) or a bad value.
    """
    func = _lookup(name)
    if params is not None and not isinstance(params, Mapping):
        raise InvalidInputError(f"shape parameters must be a mapping of names to numbers, got {type(params).__name__}")
    params = dict(params or {})
    accepted = shape_parameters(name)
    unknown = sorted(set(params) - set(accepted))
    if unknown:
        raise InvalidInputError(
            f"shape {name!r} has no parameter {', '.join(map(repr, unknown))}; "
            f"accepted: {', '.join(accepted)}"
        )
    return func(**params)


def _lookup(name: str) -> Callable[..., np.ndarray]:
    try:
        return SHAPES[name]
    except (KeyError, TypeError):
        raise InvalidInputError(f"unknown shape {name!r}; built-in shapes: {', '.join(sorted(SHAPES))}") from None
