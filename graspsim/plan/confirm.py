"""Confirm planned grasps in physics: does the grasp hold 0.9 M in ``graspsim validate``?

:func:`confirm` runs the physical check of graspsim.physics on one candidate exactly as
``graspsim validate`` runs it on that candidate's single-step scenario (the same IK from the
home pose, :func:`graspsim.physics.validate.check_point` with validate's defaults: the
force-optimal hand, a 32-edge M, the strict hold test), but only answers the question
"is the breaking push at least ``share`` x M?" (``decide``: the probes stop where the answer
is settled, graspsim.physics.search.breaking_push), which is exactly validate's answer.
The simulation is deterministic, so a candidate's confirmation is a function of the
candidate alone.
"""

from __future__ import annotations

import time

#: a confirmed grasp's breaking push in physics is at least this x M (the issue's "holds 0.9 M")
HOLD_SHARE = 0.9
#: pyramid edges of the physical check's M (``graspsim validate``'s default)
CHECK_EDGES = 32


def confirm(evaluator, cand: dict, share: float = HOLD_SHARE, settings=None) -> dict:
    """The physical check of candidate ``cand`` (a planner candidate: ``palm`` and ``grasp``
    tables) with ``evaluator``'s robot step. Returns a dict: ``holds`` (bool), ``measure_32``
    [N] (validate's M), ``bound`` and ``reference`` [N] (M, or the joint-torque bound where it
    binds), ``probes`` ([k, held] in units of the reference, in the search's order),
    ``k_hold`` / ``k_slip`` (the bracket where the search stopped), ``settle``,
    ``rotation_0.9_rad`` and ``motion_0.9_mm`` (up to the stop), ``error``, ``cpu_s``, ``wall_s``.
    settings : the simulation's (graspsim.physics.settings.SimSettings), default validate's."""
    from graspsim.physics.check import holds
    from graspsim.physics.settings import SimSettings
    from graspsim.physics.validate import check_point

    t0, c0 = time.perf_counter(), time.process_time()
    step = evaluator.step
    step.palm, step.grasp = evaluator.specs(cand["palm"], cand["grasp"])
    step.start_chain()
    row, _, check = check_point(step, {}, settings or SimSettings(), edges=CHECK_EDGES, decide=share)
    out = {"eval": cand["eval"], "measure": cand["measure"], "holds": False,
           "measure_32": row.get("measure"), "bound": row.get("bound"), "reference": row.get("reference"),
           "probes": [], "k_hold": None, "k_slip": None, "settle": row.get("settle"),
           "rotation_0.9_rad": row.get("rotation_0.9_rad"), "motion_0.9_mm": row.get("motion_0.9_mm"),
           "error": row.get("error") or ("" if check is not None and check.force_closure else
                                         "not force closure with a 32-edge M" if check is not None else
                                         "the IK did not converge")}
    if check is not None and check.search is not None:
        s = check.search
        out.update(holds=holds(check, share), probes=[[float(k), bool(o.held)] for k, o in s.probes],
                   k_hold=float(s.k_hold), k_slip=None if s.k_slip == float("inf") else float(s.k_slip))
    out["cpu_s"] = time.process_time() - c0
    out["wall_s"] = time.perf_counter() - t0
    return out
