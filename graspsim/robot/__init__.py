"""The robot side: MJCF arm + hand (any number of fingers), mink IK, eq. 10 contact forces.

Layout: ``hand`` (the hand as data: model, palm site, fingertips, finger joints;
docs/hands.md), ``model`` (load the MJCF, add an object with MjSpec, read finger indices and
torque limits), ``pose`` / ``targets`` (input parsing), ``ik`` (mink), ``forces``
(fingertip Jacobian, eq. 10 closed form), ``collision`` (penetration check),
``pipeline`` (:class:`Robot`, one grasp step), ``finger_config`` (the Fig. 15 sweep).
mujoco is imported only inside this package, mink only in ``ik``.
"""

from graspsim.robot.collision import Penetration, penetration
from graspsim.robot.forces import SINGULAR_TOL, FingerForce, finger_jacobian, max_contact_force
from graspsim.robot.hand import FingerSpec, HandSpec, read_hand_file
from graspsim.robot.ik import HandIK, IKResult
from graspsim.robot.model import Finger, default_model_path, read_fingers
from graspsim.robot.pipeline import Robot, StepResult

__all__ = [
    "SINGULAR_TOL", "Finger", "FingerForce", "FingerSpec", "HandIK", "HandSpec", "IKResult", "Penetration", "Robot",
    "StepResult", "default_model_path", "finger_jacobian", "max_contact_force", "penetration", "read_fingers",
    "read_hand_file",
]
