"""Score one planner candidate with the scenario's own robot step (graspsim.sweep.robot_step).

A candidate's palm pose and grasp parameters become a ``[palm]`` and a ``[grasp]``
section, read by the same readers as a scenario file (so a candidate written out as a
scenario is evaluated bit for bit the same by ``graspsim run``); the robot step starts
its IK cold from the home pose for every candidate, so a score never depends on which
candidates were evaluated before it. Feasible: IK converged (which keeps every joint
inside its range; checked again here), no finger ray missing, no singular finger and the
robot's worst penetration of the object at most ``penetration_tol``. The contacts of M are
always where the fingertip spheres really touch the mesh (the robot step's touch fit; the
IK aims each tip there), so with ``touch="real"`` (the default) a tip that lands a few
millimetres from its taxonomy target (a noisy scan's jittered face normals, a concavity)
is feasible, measured at its real touch; ``touch="target"`` also requires every tip to
touch its target within tolerance (``touch_ok``). Infeasible candidates score
``INFEASIBLE - 1000 x violation`` (violation in metres: IK residuals, penetration
beyond the tolerance, touch errors with ``touch="target"``, 1 plus how far the rays pass
from the object for a miss), below every feasible M. With ``robust`` = r [m] a feasible candidate scores its
worst M over contact-position errors of radius r (graspsim.plan.robust) instead of M;
with ``torque="cap"`` a force-closure candidate's score is also capped by the joint-torque
bound at its fatal spot (column ``torque_bound``); with ``torque="require"`` a candidate
whose bound there is below ``TORQUE_REQUIRE`` x M is infeasible (scored just below
``INFEASIBLE``).
"""

from __future__ import annotations

import dataclasses
import time

import numpy as np

from graspsim.errors import GraspsimError, InvalidInputError
from graspsim.scenario.schema import SweepSpec

#: score of an infeasible candidate before its violation is subtracted [N]; every feasible M is above it
INFEASIBLE = -1.0e6
#: default largest penetration [m] of hand or arm into the object
PENETRATION_TOL = 5e-4
#: with ``torque="require"``: the joint-torque bound at the fatal spot must be at least this x M
TORQUE_REQUIRE = 0.95


def _floats(x) -> list[float]:
    return [float(v) + 0.0 for v in np.asarray(x, float).ravel()]


def palm_table(R, p, hold: bool = True) -> dict:
    """The ``[palm]`` table of pose ``(R, p)`` in the object frame (approach = palm z, up = palm x)."""
    R = np.asarray(R, float)
    return {"frame": "object", "position": _floats(p), "approach": _floats(R[:, 2]), "up": _floats(R[:, 0]),
            "hold": bool(hold)}


def grasp_table(grasp_type: str, params: dict) -> dict:
    """The ``[grasp]`` table of a grasp type and its keyword parameters."""
    return {"type": grasp_type,
            "params": {k: (_floats(v) if np.ndim(v) else float(v)) for k, v in params.items()}}


#: the planner's touch rules (Evaluator ``touch``)
TOUCH_RULES = ("real", "target")


class Evaluator:
    """Scores candidates for one scenario: ``Evaluator(scenario)(palm_table, grasp_table) -> dict``."""

    def __init__(self, scenario, penetration_tol: float = PENETRATION_TOL, robust: float | None = None,
                 torque: bool | str = False, touch: str = "real") -> None:
        from graspsim.sweep.robot_step import RobotStep

        base = dataclasses.replace(
            scenario, sweep=SweepSpec(), plot=None,
            palm=None if scenario.palm is None else dataclasses.replace(scenario.palm, path=None),
            grasp=None if scenario.grasp is None else dataclasses.replace(scenario.grasp, drive=()))
        self.original = scenario
        self.scenario = base
        self.step = RobotStep(base)
        self.penetration_tol = float(penetration_tol)
        #: robust objective: contact-position error radius [m] (graspsim.plan.robust), None = off
        self.robust = None if not robust else float(robust)
        #: torque-aware objective: None, "cap" (M capped by the joint-torque bound at the fatal spot) or
        #: "require" (feasible only where that bound is at least TORQUE_REQUIRE x M)
        self.torque = {False: None, None: None, True: "cap", "cap": "cap", "require": "require"}.get(torque, "?")
        if self.torque == "?":
            raise InvalidInputError(f"torque_bound must be False, True / 'cap' or 'require', got {torque!r}")
        if touch not in TOUCH_RULES:
            raise InvalidInputError(f"touch must be one of {TOUCH_RULES}, got {touch!r}")
        #: "real": measured at the real touch, feasible wherever the tip touches; "target": the tip
        #: must also touch its taxonomy target within tolerance
        self.touch = touch
        model = self.step.scene.model
        self._limited = [(model.joint(j).name, float(model.jnt_range[j][0]), float(model.jnt_range[j][1]))
                         for j in range(model.njnt) if model.jnt_limited[j]]

    def specs(self, palm: dict, grasp: dict):
        """The PalmSpec and GraspSpec of tables ``palm`` and ``grasp`` (the scenario readers')."""
        from graspsim.scenario.robot_sections import read_grasp, read_palm

        src = str(self.original.source or self.original.name)
        return (read_palm(palm, src, self.original.base_dir), read_grasp(grasp, src, self.original.base_dir))

    def __call__(self, palm: dict, grasp: dict) -> dict:
        """The robot step's row for the candidate plus ``feasible``, ``why`` and ``score``."""
        t0 = time.perf_counter()
        step = self.step
        try:
            step.palm, step.grasp = self.specs(palm, grasp)
            step.start_chain()  # cold IK from the home pose: a score never depends on evaluation order
            row = dict(step({}))
        except GraspsimError as exc:
            row = {"converged": False, "error": f"{type(exc).__name__}: {exc}"}
        why, violation = self._check(row)
        if "ray misses" in str(row.get("error") or ""):
            violation += self._miss_distance(step)
        row["feasible"] = not why
        row["why"] = "; ".join(why)
        row["score"] = float(row["measure"]) if not why else INFEASIBLE - 1e3 * violation
        if self.robust is not None and not why:
            from graspsim.plan.robust import robust_measure

            state, m = step.last_state(), self.scenario.measure
            row["robust_measure"] = robust_measure(step.ows, state["contacts"], self.robust, edges=m.edges,
                                                   negative=m.negative, nominal=row["measure"])
            row["score"] = row["robust_measure"]
        if self.torque and not why and row.get("force_closure"):
            row["torque_bound"] = tb = self._torque_bound()
            if self.torque == "cap":
                row["score"] = min(row["score"], tb)
            elif tb < TORQUE_REQUIRE * float(row["measure"]):
                row["feasible"] = False
                row["why"] = (f"torque bound binds: the joint torques resist {tb:.4g} N of M = "
                              f"{float(row['measure']):.4g} N at the fatal spot (< {TORQUE_REQUIRE:g} M)")
                row["score"] = INFEASIBLE - (float(row["measure"]) - tb)
        row["time_ms"] = 1e3 * (time.perf_counter() - t0)
        return row

    def torque_bound_at(self, palm: dict, grasp: dict) -> float | None:
        """The joint-torque bound at the fatal spot [N] (:meth:`_torque_bound`) of candidate
        ``(palm, grasp)`` (evaluated again: cold IK, the same numbers), None when it is not a feasible
        force-closure grasp."""
        row = self(palm, grasp)
        if not (row["feasible"] and row.get("force_closure")):
            return None
        return float(row["torque_bound"]) if "torque_bound" in row else self._torque_bound()

    def _torque_bound(self) -> float:
        """The largest push at M's fatal spot, along its direction, that the fingers balance within
        their normal bounds F_i AND their joint-torque limits (graspsim.physics.torque_bound, the
        reference ``graspsim validate`` compares with where it binds), at the IK pose, with the
        measure's pyramid."""
        from graspsim.physics.torque_bound import resist
        from graspsim.robot import finger_jacobian

        step = self.step
        state, scene = step.last_state(), step.scene
        q, contacts = state["quality"], state["contacts"]
        if q.fatal is None or len(contacts) != len(scene.fingers):
            return float(q.value)
        u = np.asarray(q.fatal.force, float) / float(q.value)
        jac = [finger_jacobian(scene.model, scene.data, f) for f in scene.fingers]  # the data is at the IK pose
        return float(resist(contacts, np.asarray(q.fatal.point, float), u, edges=self.scenario.measure.edges,
                            jacobians=jac, torque_low=[f.torque_low for f in scene.fingers],
                            torque_high=[f.torque_high for f in scene.fingers], rotation=step.object_pose[0]))

    def _miss_distance(self, step) -> float:
        """Sum over the fingers of how far [m] each ray passes from the object's nearest vertex
        (0 for a ray that hits, up to the vertex spacing): leads the search back onto the object."""
        from graspsim.taxonomy import _REGISTRY

        mesh = step.ows.mesh
        R, p = (np.array(step.palm.rotation, float), np.array(step.palm.position, float))
        verts = np.asarray(mesh.vertices, float)
        local = verts - p
        radius = float(np.sqrt(np.max(np.einsum("ij,ij->i", local, local))))
        total = 0.0
        n = len(getattr(step, "fingers", (1, 2, 3)))
        extra = {"fingers": n} if n != 3 else {}  # a hand of n fingers (docs/hands.md)
        for ray in _REGISTRY[step.grasp.type](radius, **step.grasp.params_at({}, n), **extra):
            o = p + R @ np.asarray(ray.origin, float)
            d = R @ np.asarray(ray.direction, float)
            d = d / np.linalg.norm(d)
            w = verts - o
            along = w @ d
            perp = np.sqrt(np.maximum(np.einsum("ij,ij->i", w, w) - along * along, 0.0))
            total += float(np.min(np.where(along > 0, perp, np.inf), initial=1.0))
        return total

    def _check(self, row: dict) -> tuple[list[str], float]:
        why: list[str] = []
        violation = 0.0
        error = str(row.get("error") or "")
        if not row.get("converged"):
            if error.startswith("unreachable"):
                res = [float(row.get(f"residual_{i}") or 0.0) for i in getattr(self.step, "fingers", (1, 2, 3))]
                violation += sum(res) + float(row.get("palm_error") or 0.0) + 0.1 * float(
                    row.get("palm_angle_error") or 0.0)
                why.append("unreachable (IK did not converge)")
            else:
                violation += 1.0
                why.append(error or "not converged")
        elif row.get("measure") is None:
            violation += 1.0
            why.append(error or "no measure")
        if row.get("singular"):
            violation += 0.1
            why.append(f"singular finger(s) {row['singular']}")
        pen = row.get("penetration")
        if pen is not None and float(pen) > self.penetration_tol:
            violation += float(pen) - self.penetration_tol
            why.append(f"penetration {1e3 * float(pen):.2f} mm > {1e3 * self.penetration_tol:g} mm "
                       f"({row.get('penetration_geom', '')})")
        if self.touch == "target" and row.get("touch_ok") is not None and not row.get("touch_ok"):
            violation += float(row.get("touch_error") or 0.0) + 0.01 * float(row.get("touch_angle") or 0.0)
            why.append(f"untouchable finger(s) {row.get('touch_fingers', '')}")
        if row.get("converged"):
            for name, low, high in self._limited:
                v = row.get(f"q_{name}")
                if v is not None and not (low - 1e-9 <= float(v) <= high + 1e-9):
                    violation += abs(float(v) - min(max(float(v), low), high))
                    why.append(f"joint {name} out of its range")
        return why, violation
