"""Physical check of the grasp measure in MuJoCo (docs/physics.md).

``settings`` (SimSettings), ``scene`` (hand_scene / point_finger_scene via MjSpec),
``controller`` (the force-optimal finger controller: per control step the QP contact
forces, as joint torques), ``patches`` (convex surface patches for non-convex objects),
``harness`` (settle, push, the strict hold test), ``search`` (breaking push by
bisection), ``torque_bound`` (the fatal push's LP with joint-torque bounds), ``check``
(one robot grasp, per controller), ``validate`` (a sweep).
"""

from graspsim.physics.check import ControllerRun, GraspCheck, check_grasp
from graspsim.physics.controller import ForceController, solve_forces
from graspsim.physics.harness import PushOutcome, Settled, push, settle
from graspsim.physics.scene import SimScene, hand_scene, point_finger_scene
from graspsim.physics.search import BreakingPush, breaking_push
from graspsim.physics.settings import SimSettings

__all__ = [
    "BreakingPush", "ControllerRun", "ForceController", "GraspCheck", "PushOutcome", "Settled", "SimScene",
    "SimSettings", "breaking_push", "check_grasp", "hand_scene", "point_finger_scene", "push", "settle",
    "solve_forces",
]
