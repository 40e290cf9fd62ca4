"""Test helper: the robot step, slowed down so a test can kill a sweep in the middle of a chain.

Imported by a `graspsim sweep` subprocess (and by its workers, through the job's modules);
registers the step kind "slow_robot" for robot scenarios. Each step sleeps SLEEP_S first and
then is exactly the robot step, warm-start chains included.
"""

import time

from graspsim.sweep.robot_step import RobotStep
from graspsim.sweep.step import register_step

SLEEP_S = 0.04


class SlowRobotStep(RobotStep):
    def __call__(self, params):
        time.sleep(SLEEP_S)
        return super().__call__(params)


def factory(scenario):
    return SlowRobotStep(scenario) if scenario.robot is not None else None


register_step("slow_robot", factory)
