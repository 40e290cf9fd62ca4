"""graspsim: grasp simulation and the exact, real-time OWS / a-GWS grasp measure.

The measure of Kim et al. (Robotica 2011) with the conventions of docs/measure.md.
"""

from graspsim.errors import GraspsimError, GraspsimWarning
from graspsim.measure import (
    Contact,
    Epsilon,
    FatalSpot,
    HelpingForce,
    ObjectWrenchSpace,
    Quality,
    Resistibility,
    epsilon_l1,
    epsilon_linf,
    grasp_quality,
    grasp_quality_many,
    gravity_wrench,
    gws_volume,
    OwsEpsilon,
    RobustQuality,
    epsilon_ows_normalised,
    epsilon_simox,
    ows_epsilon,
    robust_quality,
    torque_force_set,
    inscribed_ball,
    is_force_closure,
    reference_quality,
    resistibility,
)

__version__ = "0.1.0"

__all__ = [
    "Contact", "Epsilon", "FatalSpot", "GraspsimError", "GraspsimWarning", "HelpingForce", "ObjectWrenchSpace",
    "Quality", "Resistibility", "__version__", "epsilon_l1", "epsilon_linf", "grasp_quality", "grasp_quality_many",
    "gravity_wrench", "gws_volume", "OwsEpsilon", "RobustQuality", "epsilon_ows_normalised", "epsilon_simox",
    "ows_epsilon", "robust_quality", "torque_force_set", "inscribed_ball", "is_force_closure", "reference_quality", "resistibility",
]
