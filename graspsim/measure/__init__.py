"""The pure measure core: arrays in, results out (no mujoco, no rerun)."""

from graspsim.measure.baselines import gws_volume, inscribed_ball
from graspsim.measure.batch import grasp_quality_many
from graspsim.measure.closure import is_force_closure
from graspsim.measure.contact import Contact
from graspsim.measure.epsilon import (
    Epsilon, OwsEpsilon, epsilon_l1, epsilon_linf, epsilon_ows_normalised, epsilon_simox, ows_epsilon,
)
from graspsim.measure.robust import RobustQuality, robust_quality
from graspsim.measure.force_sets import torque_force_set
from graspsim.measure.loads import gravity_wrench
from graspsim.measure.ows import ObjectWrenchSpace
from graspsim.measure.quality import FatalSpot, HelpingForce, Quality, grasp_quality
from graspsim.measure.reference import reference_quality
from graspsim.measure.resistibility import Resistibility, resistibility

__all__ = [
    "Contact", "Epsilon", "FatalSpot", "HelpingForce", "ObjectWrenchSpace", "Quality", "Resistibility",
    "epsilon_l1", "epsilon_linf", "grasp_quality", "grasp_quality_many", "gws_volume", "inscribed_ball",
    "gravity_wrench", "is_force_closure", "reference_quality", "resistibility",
    "OwsEpsilon", "epsilon_ows_normalised", "epsilon_simox", "ows_epsilon", "RobustQuality", "robust_quality",
    "torque_force_set",
]
