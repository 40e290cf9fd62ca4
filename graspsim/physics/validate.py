"""Validate a robot scenario's sweep in MuJoCo: per step M, the breaking push and their ratio.

:func:`validate_scenario` drives the scenario's robot step (graspsim.sweep.robot_step)
point by point, runs :func:`graspsim.physics.check.check_grasp` on every converged
step and writes ``DIR/validate.csv``, ``DIR/validate.png`` (M and the breaking push
against the first sweep parameter) and ``DIR/validate.json`` (summary: the share of
force-closure steps where 0.9 x reference holds and 1.1 x reference slips under the
strict hold test, the median ratio, the controllers' sensing assumptions). The
reference is M, or the joint-torque bound where it binds (column ``bound``).
Recording: pass ``recorder`` (a ``graspsim.record.Recorder``: each checked grasp is logged
with the posed hand, its map and fatal spot; or any object with ``log_check(index, params, row)``);
none is called by default (see docs/physics.md).
"""

from __future__ import annotations

import csv
import json
import time
from pathlib import Path

import numpy as np

from graspsim.errors import ScenarioError
from graspsim.physics.check import GraspCheck, check_grasp
from graspsim.physics.settings import SimSettings

#: columns of every row
COMMON_COLUMNS = (
    "converged", "force_closure", "measure", "bound", "reference", "rho_torque", "rho_gravity", "measure_gravity", "fatal_corner",
    "F_1", "F_2", "F_3", "mass", "collision", "controller", "error", "time_s", "cpu_s",
)
#: columns of one controller's run (prefixed ``<controller>_`` when several run side by side)
RUN_COLUMNS = (
    "breaking_push", "ratio", "ratio_M", "k_hold", "k_slip", "held_0.9", "slipped_1.1", "monotone", "hold_s",
    "motion_0.9_mm", "rotation_0.9_rad", "motion_1.1_mm", "rotation_1.1_rad",
    "held_0.9_lenient", "slipped_1.1_lenient", "rho_settled", "settle", "link_contact", "penetration_mm",
    "settle_f1", "settle_f2", "settle_f3",
)
#: the single-controller columns (kept for readers of validate.csv)
COLUMNS = COMMON_COLUMNS + RUN_COLUMNS

#: what each controller assumes it senses or knows (written to validate.json, docs/physics.md)
ASSUMPTIONS = {
    "force": ("force-optimal fingers (torque motors): every {period:g} ms a QP gives the contact forces that "
              "balance the known disturbance within the friction pyramids, normal bounds F_i and joint-torque "
              "limits with the largest friction margin; the push is known to the controller (magnitude, point, "
              "direction), as are the object's pose, the contact points and normals; {when} the fingers also "
              "resist a damper on the object from its measured velocity ({cv} N s/m, {cw} N m s/rad)"),
    "servo": ("position-servo fingers (kp {kp} N m/rad, kv {kv} N m s/rad, set points asking for squeeze {squeeze} "
              "x the eq. 10 torques at the IK pose): nothing sensed, the push is not known to the hand"),
}


def assumptions(controllers, settings: SimSettings) -> dict:
    """Controller name -> the sentence of :data:`ASSUMPTIONS` with the settings filled in."""
    cv, cw = settings.object_damping
    period = 1e3 * settings.timestep * settings.control_every
    pv, pw = settings.during_push()
    when = ("during the settle and the pushes" if settings.damp_push else
            f"during the settle (during the pushes: {pv:g} N s/m, {pw:g} N m s/rad)")
    return {c: ASSUMPTIONS[c].format(cv=cv, cw=cw, kp=settings.kp, kv=settings.kv, squeeze=settings.squeeze,
                                     period=period, when=when)
            for c in controllers}


def columns(controllers=("force",)) -> tuple[str, ...]:
    """validate.csv's columns for ``controllers`` (RUN_COLUMNS prefixed when more than one)."""
    if len(controllers) == 1:
        return COLUMNS
    return COMMON_COLUMNS + tuple(f"{c}_{x}" for c in controllers for x in RUN_COLUMNS)


def _run_row(run, check: GraspCheck) -> dict:
    s, st = run.search, run.settled
    probes = dict(s.probes)
    pen = max([o.penetration for _, o in s.probes] + [st.penetration])
    link = st.link_contact or any(o.link_contact for k, o in s.probes if o.held)
    row = {"breaking_push": s.force, "ratio": s.ratio, "ratio_M": s.force / check.measure, "k_hold": s.k_hold,
           "k_slip": s.k_slip, "held_0.9": s.held_09, "slipped_1.1": s.slipped_11, "monotone": s.monotone,
           "hold_s": s.hold_s,
           "rho_settled": run.rho_settled, "settle": st.status, "link_contact": link, "penetration_mm": 1e3 * pen,
           **{f"settle_f{i}": float(f) for i, f in enumerate(st.contact_forces, start=1)}}
    for k in (0.9, 1.1):
        o = probes.get(k)
        if o is not None:
            row[f"motion_{k}_mm"] = 1e3 * o.max_displacement
            row[f"rotation_{k}_rad"] = o.max_rotation
    if 0.9 in probes:
        row["held_0.9_lenient"] = probes[0.9].held_lenient
    if 1.1 in probes:
        row["slipped_1.1_lenient"] = not probes[1.1].held_lenient
    return row


def check_row(check: GraspCheck, forces) -> dict:
    """CSV columns of one check (see :func:`columns`: unprefixed for one controller)."""
    row = {"converged": True, "force_closure": check.force_closure, "measure": check.measure,
           **{f"F_{i}": float(f) for i, f in enumerate(forces, start=1)}}
    if not check.runs:
        return row
    row.update({"bound": check.bound, "reference": check.reference, "rho_torque": check.rho_torque,
                "rho_gravity": check.rho_gravity, "measure_gravity": check.measure_gravity,
                "fatal_corner": check.corner, "mass": check.mass, "collision": check.collision,
                "controller": "+".join(r.controller for r in check.runs)})
    if len(check.runs) == 1:
        row.update(_run_row(check.runs[0], check))
    else:
        for run in check.runs:
            row.update({f"{run.controller}_{k}": v for k, v in _run_row(run, check).items()})
    return row


def summarise(rows: list[dict], controller: str | None = None) -> dict:
    """Share of force-closure steps with 0.9 x reference held and 1.1 x reference slipped
    (strict hold test), median ratio, ... of one controller's columns (``controller``
    None: the unprefixed ones)."""
    pre = "" if controller is None else f"{controller}_"
    fc = [r for r in rows if r.get("force_closure") and r.get(pre + "ratio") is not None]
    both = [r for r in fc if r[pre + "held_0.9"] and r[pre + "slipped_1.1"]]
    ratios = np.array([r[pre + "ratio"] for r in fc], float)
    ok = ratios[np.isfinite(ratios)]
    lenient = [r for r in fc if r.get(pre + "held_0.9_lenient") and r.get(pre + "slipped_1.1_lenient")]
    out = {
        "steps": len(rows), "force_closure_steps": len(fc), "agree_0.9_1.1": len(both),
        "share_agree": len(both) / len(fc) if fc else None,
        "agree_0.9_1.1_lenient_test": len(lenient),
        "median_ratio": float(np.median(ok)) if ok.size else None,
        "min_ratio": float(ok.min()) if ok.size else None, "max_ratio": float(ok.max()) if ok.size else None,
        "settled_steps": sum(1 for r in fc if r.get(pre + "settle", "ok") == "ok"),
        "torque_bound_steps": sum(1 for r in fc if str(r.get("bound", "")).startswith("torque")),
    }
    rm = np.array([r.get(pre + "ratio_M", np.nan) for r in fc], float)
    rm = rm[np.isfinite(rm)]
    out["median_ratio_M"] = float(np.median(rm)) if rm.size else None
    for key in ("time_s", "cpu_s"):
        t = np.array([r[key] for r in rows if r.get("force_closure") and r.get(key) is not None], float)
        out[f"median_{key}"] = float(np.median(t)) if t.size else None
        out[f"max_{key}"] = float(t.max()) if t.size else None
    return out


def _record(recorder, step, index, params, row, res, edges) -> None:
    """Hand one checked grasp to a recorder: a ``graspsim.record.Recorder`` (``log_step``, the
    posed arm and hand, the map, the fatal spot) or any object with ``log_check``."""
    if hasattr(recorder, "log_step"):
        state = {"ows": step.ows, "contacts": list(res.contacts), "edges": edges, "model": step.scene.model,
                 "data": step.scene.data, "object_pose": step.object_pose,
                 "forces": np.array([c.max_force for c in res.contacts]),
                 "residuals": np.asarray(res.residuals, dtype=float)}
        recorder.log_step(index, params, row, state)
    else:
        recorder.log_check(index, params, row)


def check_point(step, params, settings: SimSettings, *, edges: int = 32, controllers=None, q_prev=None,
                decide: float | None = None) -> tuple[dict, object, GraspCheck | None]:
    """One step of a robot sweep checked as :func:`validate_scenario` checks it: the IK (from
    ``q_prev``, or cold), then :func:`graspsim.physics.check.check_grasp` (``decide``: see
    there). Returns (its validate.csv row with ``time_s`` and ``cpu_s``, the IK's StepResult
    when it converged with contacts else None, the check or None)."""
    t0, c0 = time.perf_counter(), time.process_time()
    palm = step.palm_pose(params)
    row: dict = {"converged": False}
    res = check = None
    try:
        points, normals, fr = step.targets(params, palm)
        hold = (palm[1], palm[0]) if (palm is not None and step.palm.hold) else None
        out = step.scene.step(list(zip(points, normals)), hold, q_prev, friction=fr[0], measure=False)
        if out.converged and out.contacts:
            res = out
            check = check_grasp(step.scene, res, fr[0], settings, edges=edges, controllers=controllers,
                                decide=decide)
            row = check_row(check, res.forces)
    except ScenarioError:
        raise
    except Exception as exc:  # a step the hand cannot take is a flagged row, as in the sweep
        row = {"converged": False, "error": f"{type(exc).__name__}: {exc}"}
    row["time_s"] = time.perf_counter() - t0
    row["cpu_s"] = time.process_time() - c0
    return row, res, check


def validate_scenario(scenario, out, settings: SimSettings | None = None, *, edges: int = 32,
                      every: int = 1, recorder=None, progress: bool = False, controllers=None) -> dict:
    """Run the check on every ``every``-th step of ``scenario`` (a loaded robot scenario) into
    folder ``out``; returns the summary (also in validate.json). controllers : names, default
    ``(settings.controller,)``; several run side by side (prefixed columns)."""
    from graspsim.sweep.step import make_step
    from graspsim.sweep.runner import format_value

    kind, step = make_step(scenario)
    if kind != "robot":
        raise ScenarioError(f"{scenario.source or scenario.name}: validate needs a robot scenario ([robot], "
                            f"[palm] or [grasp] section); this one is a {kind!r} scenario")
    if recorder is not None and hasattr(recorder, "begin"):
        recorder.begin(scenario, step)
    s = settings or SimSettings()
    ctrls = tuple(controllers) if controllers is not None else (s.controller,)
    cols = columns(ctrls)
    n_fingers = len(getattr(step, "fingers", ()))
    if n_fingers > 3:  # a larger hand (docs/hands.md): its further fingers' columns go last
        extra = range(4, n_fingers + 1)
        pres = [""] if len(ctrls) == 1 else [f"{c}_" for c in ctrls]
        cols += (*(f"F_{i}" for i in extra), *(f"{p}settle_f{i}" for p in pres for i in extra))
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    names = scenario.sweep.names
    rows: list[dict] = []
    q_prev = None
    with (out / "validate.csv").open("w", newline="", encoding="utf-8") as fh:
        w = csv.writer(fh)
        w.writerow(("step", *names, *cols))
        for i, params in enumerate(scenario.sweep.points()):
            if i % every:
                continue
            row, res, check = check_point(step, params, s, edges=edges, controllers=ctrls, q_prev=q_prev)
            if res is not None:
                q_prev = res.q
                if recorder is not None and check is not None:
                    _record(recorder, step, i, params, row, res, edges)
            rows.append({"step": i, **params, **row})
            w.writerow([format_value(v) for v in (i, *(params[n] for n in names), *(row.get(c) for c in cols))])
            fh.flush()
            if progress:
                pre = "" if len(ctrls) == 1 else f"{ctrls[0]}_"
                print(f"step {i}: M = {row.get('measure')}, {ctrls[0]} ratio = {row.get(pre + 'ratio')}", flush=True)
    if len(ctrls) == 1:
        summary = summarise(rows)
        summary["controller"] = ctrls[0]
    else:
        per = {c: summarise(rows, c) for c in ctrls}
        summary = {**per[ctrls[0]], "controller": "+".join(ctrls), "controllers": per}
    summary["scenario"] = scenario.name
    summary["hold_test"] = (f"{s.hold_test}: held when the object's motion relative to the palm from the settled "
                            f"state stays within {1e3 * s.slip_distance:g} mm and {s.slip_angle:g} rad at every "
                            f"sampled step of the ramp and hold" if s.hold_test == "strict" else
                            "hold: motion during the hold only (lenient)")
    summary["assumptions"] = assumptions(ctrls, s)
    if recorder is not None and hasattr(recorder, "end"):
        summary["recorded"] = [str(f) for f in recorder.end()]
    (out / "validate.json").write_text(json.dumps(summary, indent=2) + "\n", encoding="utf-8")
    if names:
        plot_validation(rows, names[0], out / "validate.png", scenario.title or scenario.name, ctrls)
    return summary


def plot_validation(rows: list[dict], x: str, path: Path, title: str, controllers=("force",)) -> Path:
    """M, the torque bound where it binds and each controller's breaking push [N] against sweep
    parameter ``x``."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    xs = np.array([r[x] for r in rows], float)
    def col(key):
        return np.array([np.nan if r.get(key) is None else r[key] for r in rows], float)

    fig, ax = plt.subplots(figsize=(5, 3.2))
    ax.plot(xs, col("measure"), "o-", label="M (32-edge pyramid)")
    ref = col("reference")
    tb = np.array([r.get("bound") == "torque" for r in rows])
    if tb.any():
        ax.plot(xs[tb], ref[tb], "k^", label="torque bound (where it binds)")
    for c, mk in zip(controllers, ("s--", "d:", "x-.")):
        key = "breaking_push" if len(controllers) == 1 else f"{c}_breaking_push"
        ax.plot(xs, col(key), mk, label=f"breaking push, {c} hand (MuJoCo)")
    ax.axhline(0, color="0.7", lw=0.8)
    ax.set_xlabel(x)
    ax.set_ylabel("force [N]")
    ax.set_title(title, fontsize=9)
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path
