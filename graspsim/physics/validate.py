"""Validate a robot scenario's sweep in MuJoCo: per step M, the breaking push and their ratio.

:func:`validate_scenario` drives the scenario's robot step (graspsim.sweep.robot_step)
point by point, runs :func:`graspsim.physics.check.check_grasp` on every converged
step and writes ``DIR/validate.csv``, ``DIR/validate.png`` (M and the breaking push
against the first sweep parameter) and ``DIR/validate.json`` (summary: the share of
force-closure steps where 0.9 M holds and 1.1 M slips, the median ratio).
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

COLUMNS = (
    "converged", "force_closure", "measure", "breaking_push", "ratio", "k_hold", "k_slip", "held_0.9",
    "slipped_1.1", "monotone", "rho_torque", "fatal_corner", "link_contact", "penetration_mm",
    "settle_f1", "settle_f2", "settle_f3", "F_1", "F_2", "F_3", "mass", "collision", "time_s",
)


def check_row(check: GraspCheck, forces) -> dict:
    """CSV columns of one check (see COLUMNS)."""
    row = {"converged": True, "force_closure": check.force_closure, "measure": check.measure,
           **{f"F_{i}": float(f) for i, f in enumerate(forces, start=1)}}
    s = check.search
    if s is None:
        return row
    pen = max(o.penetration for _, o in s.probes)
    link = check.settled.link_contact or any(o.link_contact for k, o in s.probes if o.held)
    row.update({
        "breaking_push": s.force, "ratio": s.ratio, "k_hold": s.k_hold, "k_slip": s.k_slip,
        "held_0.9": s.held_09, "slipped_1.1": s.slipped_11, "monotone": s.monotone,
        "rho_torque": check.rho_torque, "fatal_corner": check.corner, "link_contact": link,
        "penetration_mm": 1e3 * max(pen, check.settled.penetration), "mass": check.mass,
        "collision": check.collision,
        **{f"settle_f{i}": float(f) for i, f in enumerate(check.settled.contact_forces, start=1)},
    })
    return row


def summarise(rows: list[dict]) -> dict:
    """Share of force-closure steps with 0.9 M held and 1.1 M slipped, median ratio."""
    fc = [r for r in rows if r.get("force_closure") and r.get("ratio") is not None]
    both = [r for r in fc if r["held_0.9"] and r["slipped_1.1"]]
    ratios = np.array([r["ratio"] for r in fc], float)
    return {
        "steps": len(rows), "force_closure_steps": len(fc), "agree_0.9_1.1": len(both),
        "share_agree": len(both) / len(fc) if fc else None,
        "median_ratio": float(np.median(ratios)) if fc else None,
        "min_ratio": float(ratios.min()) if fc else None, "max_ratio": float(ratios.max()) if fc else None,
    }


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


def validate_scenario(scenario, out, settings: SimSettings | None = None, *, edges: int = 32,
                      every: int = 1, recorder=None, progress: bool = False) -> dict:
    """Run the check on every ``every``-th step of ``scenario`` (a loaded robot scenario) into
    folder ``out``; returns the summary (also in validate.json)."""
    from graspsim.sweep.step import make_step
    from graspsim.sweep.runner import format_value

    kind, step = make_step(scenario)
    if kind != "robot":
        raise ScenarioError(f"{scenario.source or scenario.name}: validate needs a robot scenario ([robot], "
                            f"[palm] or [grasp] section); this one is a {kind!r} scenario")
    if recorder is not None and hasattr(recorder, "begin"):
        recorder.begin(scenario, step)
    s = settings or SimSettings()
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    names = scenario.sweep.names
    rows: list[dict] = []
    q_prev = None
    with (out / "validate.csv").open("w", newline="", encoding="utf-8") as fh:
        w = csv.writer(fh)
        w.writerow(("step", *names, *COLUMNS))
        for i, params in enumerate(scenario.sweep.points()):
            if i % every:
                continue
            t0 = time.perf_counter()
            palm = step.palm_pose(params)
            row: dict = {"converged": False}
            try:
                points, normals, fr = step.targets(params, palm)
                hold = (palm[1], palm[0]) if (palm is not None and step.palm.hold) else None
                res = step.scene.step(list(zip(points, normals)), hold, q_prev, friction=fr[0], measure=False)
                if res.converged and res.contacts:
                    q_prev = res.q
                    check = check_grasp(step.scene, res, fr[0], s, edges=edges)
                    row = check_row(check, res.forces)
                    if recorder is not None:
                        _record(recorder, step, i, params, row, res, edges)
            except ScenarioError:
                raise
            except Exception as exc:  # a step the hand cannot take is a flagged row, as in the sweep
                row = {"converged": False, "collision": f"error: {exc}"}
            row["time_s"] = time.perf_counter() - t0
            rows.append({"step": i, **params, **row})
            w.writerow([format_value(v) for v in (i, *(params[n] for n in names), *(row.get(c) for c in COLUMNS))])
            fh.flush()
            if progress:
                print(f"step {i}: M = {row.get('measure')}, ratio = {row.get('ratio')}", flush=True)
    summary = summarise(rows)
    summary["scenario"] = scenario.name
    if recorder is not None and hasattr(recorder, "end"):
        summary["recorded"] = [str(f) for f in recorder.end()]
    (out / "validate.json").write_text(json.dumps(summary, indent=2) + "\n", encoding="utf-8")
    if names:
        plot_validation(rows, names[0], out / "validate.png", scenario.title or scenario.name)
    return summary


def plot_validation(rows: list[dict], x: str, path: Path, title: str) -> Path:
    """M and the breaking push [N] against sweep parameter ``x``."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    xs = np.array([r[x] for r in rows], float)
    m = np.array([r.get("measure", np.nan) if r.get("measure") is not None else np.nan for r in rows], float)
    b = np.array([r.get("breaking_push", np.nan) if r.get("breaking_push") is not None else np.nan for r in rows])
    fig, ax = plt.subplots(figsize=(5, 3.2))
    ax.plot(xs, m, "o-", label="M (32-edge pyramid)")
    ax.plot(xs, b, "s--", label="breaking push (MuJoCo)")
    ax.axhline(0, color="0.7", lw=0.8)
    ax.set_xlabel(x)
    ax.set_ylabel("force [N]")
    ax.set_title(title, fontsize=9)
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path
