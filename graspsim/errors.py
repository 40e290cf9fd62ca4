"""Exceptions and warnings of graspsim.

Every error graspsim raises on bad input derives from :class:`GraspsimError`;
the subclasses name what was wrong. Catch ``GraspsimError`` to catch them all.
"""

from __future__ import annotations


class GraspsimError(Exception):
    """Root of every graspsim error."""


class InvalidInputError(GraspsimError, ValueError):
    """An argument has a value graspsim does not accept."""


class InvalidTypeError(InvalidInputError, TypeError):
    """An argument has a type graspsim does not accept (a string or a boolean where a number is expected)."""


class NonFiniteError(InvalidInputError):
    """A number is NaN or infinite."""


class InvalidNormalError(InvalidInputError):
    """A normal vector is zero or of the wrong size."""


class InwardNormalError(InvalidNormalError):
    """A contact normal points into the object, or along its surface (docs/errors.md, "Normals")."""


class InvalidFrictionError(InvalidInputError):
    """A friction coefficient is negative."""


class InvalidForceError(InvalidInputError):
    """A maximum contact force is not positive."""


class InvalidEdgesError(InvalidInputError):
    """A friction pyramid edge count is outside what is supported."""


class InvalidMeshError(InvalidInputError):
    """A mesh is empty, unreadable or has no usable face."""


class InvalidPolygonError(InvalidInputError):
    """A polygon has fewer than 3 points or no area."""


class SelfIntersectingPolygonError(InvalidPolygonError):
    """Two edges of a polygon cross or touch: it is not a simple polygon."""


class ContactOffSurfaceError(InvalidInputError):
    """A contact point is not on the object's surface."""


class DimensionMismatchError(InvalidInputError):
    """Planar (2D) and spatial (3D) data were mixed."""


class ScenarioError(GraspsimError):
    """A scenario or grasp file is malformed."""


class SolverError(GraspsimError):
    """A linear program failed in a way that should not happen."""


class RobotError(GraspsimError):
    """A robot model or kinematic query is invalid."""


class UnreachableError(RobotError):
    """Inverse kinematics could not reach a target."""


class RayMissError(GraspsimError):
    """A finger's approach ray does not hit the object."""


class OutputError(GraspsimError):
    """An output file or folder (--out, a recording, the results store) cannot be written."""


class SweepLockedError(GraspsimError):
    """Another live ``graspsim sweep`` holds the results folder (its lock file names the process)."""


class GraspsimWarning(UserWarning):
    """Root of graspsim's warnings."""


class OpenMeshWarning(GraspsimWarning):
    """The mesh is not a closed surface: the OWS may not contain 0."""


class DegenerateFacesWarning(GraspsimWarning):
    """Zero-area faces were skipped."""


class CacheWarning(GraspsimWarning):
    """The OWS disk cache could not be used as asked (a folder that cannot be written, a damaged, tampered
    or foreign entry): the OWS is built afresh and the sweep goes on (docs/sweeps.md, "The OWS disk cache")."""


class NormalMismatchWarning(GraspsimWarning):
    """A contact normal departs from the surface normal at its foot by more than the tolerance
    (docs/errors.md, "Normals"); the given normal is used."""


class NegligibleForceWarning(GraspsimWarning):
    """A finger's max force is below ``tol.negligible_force`` of the largest: it is left out of the measure
    (docs/errors.md, "Forces")."""


class WindingRepairedWarning(GraspsimWarning):
    """A closed mesh had inconsistently wound faces; they were flipped before the OWS was built."""


class GraspsimDeprecationWarning(GraspsimWarning, DeprecationWarning):
    """A call form that still works but will be removed (the message names the replacement)."""
