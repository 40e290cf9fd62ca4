"""Exceptions and warnings of graspsim.

Every error graspsim raises on bad input derives from :class:`GraspsimError`;
the subclasses name what was wrong. Catch ``GraspsimError`` to catch them all.
"""

from __future__ import annotations


class GraspsimError(Exception):
    """Root of every graspsim error."""


class InvalidInputError(GraspsimError, ValueError):
    """An argument has a value graspsim does not accept."""


class NonFiniteError(InvalidInputError):
    """A number is NaN or infinite."""


class InvalidNormalError(InvalidInputError):
    """A normal vector is zero or of the wrong size."""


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


class GraspsimWarning(UserWarning):
    """Root of graspsim's warnings."""


class OpenMeshWarning(GraspsimWarning):
    """The mesh is not a closed surface: the OWS may not contain 0."""


class DegenerateFacesWarning(GraspsimWarning):
    """Zero-area faces were skipped."""
