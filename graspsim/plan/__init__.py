"""Grasp planning: search the palm pose and the grasp type's parameters for the largest M.

``plan_grasp(scenario, out, evaluations=..., seed=...)`` (graspsim.plan.search) runs
CMA-ES with restarts over the space of graspsim.plan.space, scoring each candidate
with the scenario's robot step (graspsim.plan.evaluate); ``graspsim plan`` is its
command line. See docs/plan.md.
"""

from graspsim.plan.evaluate import INFEASIBLE, PENETRATION_TOL, Evaluator
from graspsim.plan.search import PlanResult, plan_grasp
from graspsim.plan.space import Dimension, SearchSpace, default_space, read_space_file

__all__ = ["INFEASIBLE", "PENETRATION_TOL", "Dimension", "Evaluator", "PlanResult", "SearchSpace",
           "default_space", "plan_grasp", "read_space_file"]
