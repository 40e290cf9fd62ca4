"""The 3D experiments of the paper's section 4.2 (Figs. 12, 13 and 15), replayed from scenarios/paper3d_*.toml
and scenarios/fig15_finger_config.toml.

Every step of these scenarios is the robot step (:mod:`graspsim.sweep.robot_step`):
IK -> fingertip Jacobians -> F_i (eq. 10) -> a-GWS -> M. What the figures show
and how the poses were chosen: docs/paper3d.md.
"""

from __future__ import annotations

import numpy as np

from graspsim.paper.experiments import ExperimentContext, ExperimentResult, register_experiment
from graspsim.scenario import load_scenario
from graspsim.sweep.plots import Curve, Panel, curves_figure, read_csv

MM = 1e3
#: (label, scenario file, sweep parameter, display factor, display unit), in the paper's Fig. 12 order.
FIG13 = (
    ("dolphin (pinch)", "paper3d_dolphin.toml", "slide", -MM, "finger-3 travel [mm]"),
    ("rook (spherical)", "paper3d_rook.toml", "turn", 1.0, "finger-3 turn [deg]"),
    ("boomerang (pinch)", "paper3d_boomerang.toml", "spread", MM, "finger 2 / 3 travel each [mm]"),
    ("lion (pinch)", "paper3d_lion.toml", "slide", -MM, "finger-3 travel [mm]"),
)
FIG15 = "fig15_finger_config.toml"


def sweep_findings(x: np.ndarray, cols: dict[str, np.ndarray]) -> dict:
    """Numbers behind a Fig. 13 curve: reach, force closure, M's range, zero crossing, smoothness.

    x : (n,) float sweep values in display units. ``roughness`` = total variation of M over
    |M_last - M_first| (1 for a monotone curve, larger for a rugged one); ``max_jump_N`` the
    largest step-to-step change of M among converged neighbours.
    """
    m, ok = cols["measure"], cols["converged"] == 1
    mm = m[ok]
    jumps = np.abs(np.diff(m))[ok[1:] & ok[:-1]]
    fc = cols["force_closure"] == 1
    crossing = float("nan")
    sign = np.flatnonzero((mm[:-1] <= 0) & (mm[1:] > 0))
    if sign.size:
        k = int(sign[0])
        xs = x[ok]
        crossing = float(xs[k] + (xs[k + 1] - xs[k]) * (-mm[k]) / (mm[k + 1] - mm[k]))
    tv = float(np.sum(np.abs(np.diff(mm)))) if mm.size > 1 else 0.0
    span = abs(float(mm[-1] - mm[0])) if mm.size > 1 else 0.0
    return {
        "steps": int(m.size), "converged": int(np.count_nonzero(ok)),
        "force_closure": int(np.count_nonzero(fc)),
        "measure_first_N": float(mm[0]) if mm.size else float("nan"),
        "measure_last_N": float(mm[-1]) if mm.size else float("nan"),
        "measure_max_N": float(np.max(mm)) if mm.size else float("nan"),
        "zero_crossing": crossing,
        "max_jump_N": float(np.max(jumps)) if jumps.size else float("nan"),
        "roughness": tv / span if span > 0 else float("nan"),
        "forces_N": {f"F_{i}": [float(np.nanmin(cols[f"F_{i}"])), float(np.nanmax(cols[f"F_{i}"]))]
                     for i in (1, 2, 3)},
        "penetration_max_m": float(np.nanmax(cols["penetration"])),
        "measure_ms_median": float(np.nanmedian(cols["measure_ms"])),
    }


@register_experiment("fig13", "3D objects grasped by the hand: M along four finger sweeps (Figs. 12-13)")
def fig13(ctx: ExperimentContext) -> ExperimentResult:
    together, panels, findings = [], [], {}
    for label, file, param, factor, xlabel in FIG13:
        cols = read_csv(ctx.run_scenario(file).csv)
        x = cols[param] * factor
        n = len(x)
        m = np.where(cols["converged"] == 1, cols["measure"], np.nan)
        together.append(Curve(np.arange(n) / max(n - 1, 1), m, label, "o-"))
        fc = cols["force_closure"] == 1
        panels.append(Panel([Curve(x, m, "M", "o-"), Curve(x[fc], m[fc], "force closure", "s")],
                            xlabel, "measure M [N]", label))
        findings[file.removesuffix(".toml")] = sweep_findings(x, cols)
    first = curves_figure([Panel(together, "sweep progress (step / last step) [-]", "measure M [N]",
                                 "M for the four objects (robot forces, mu = 0.3)")],
                          ctx.out / "fig13_measures.png", "Fig. 13: grasp measure M for four 3D objects", width=7.0)
    second = curves_figure(panels, ctx.out / "fig13_objects.png",
                           "Fig. 13, per object: M against the swept finger position", width=4.2)
    return ExperimentResult((first, second), findings)


@register_experiment("fig15", "Finger configuration: same contacts, palm moved toward the object (Fig. 15)")
def fig15(ctx: ExperimentContext) -> ExperimentResult:
    from graspsim.robot.finger_config import finger_configuration_sweep

    cols = read_csv(ctx.run_scenario(FIG15).csv)
    ok = cols["converged"] == 1
    gap = cols["gap"]
    x = gap * MM
    force_panel = Panel([Curve(x[ok], cols[f"F_{i}"][ok], f"F_{i}", s) for i, s in ((1, "o-"), (2, "s-"), (3, "x--"))],
                        "palm gap to the box [mm]", "maximum contact force F_i [N]",
                        "(a) F_i (eq. 10) grows as the palm approaches")
    m_panel = Panel([Curve(x[ok], cols["measure"][ok], "M", "o-")], "palm gap to the box [mm]", "measure M [N]",
                    "(b) M grows with the forces")
    path = curves_figure([force_panel, m_panel], ctx.out / "fig15_finger_config.png",
                         "Fig. 15: finger configuration (box 6 x 8 x 6 cm, torque limits 1 N m, mu = 0.3)")
    # The same sweep through graspsim.robot.finger_config: the scenario must reproduce it.
    sc = load_scenario(ctx.scenarios_dir / FIG15)
    ref = finger_configuration_sweep(gap[ok], friction=sc.measure.friction, edges=sc.measure.edges)
    ref_f = np.array([p.forces for p in ref])
    ref_m = np.array([p.measure for p in ref])
    ours_f = np.column_stack([cols[f"F_{i}"][ok] for i in (1, 2, 3)])
    law = 1.0 / (gap[ok] + 0.01)  # F_1 = 1 N m / (gap + 0.03 m - 0.02 m), docs/robot.md
    findings = {
        "reachable_gap_mm": [float(np.min(x[ok])), float(np.max(x[ok]))] if ok.any() else [],
        "unreachable_steps": int(np.count_nonzero(~ok)),
        "forces_at_largest_gap_N": ours_f[np.argmax(gap[ok])].tolist(),
        "forces_at_smallest_gap_N": ours_f[np.argmin(gap[ok])].tolist(),
        "measure_range_N": [float(np.min(cols["measure"][ok])), float(np.max(cols["measure"][ok]))],
        "forces_increase_as_palm_approaches": bool(np.all(np.diff(ours_f[np.argsort(-gap[ok])], axis=0) > 0)),
        "measure_increases_as_palm_approaches": bool(np.all(np.diff(cols["measure"][ok][np.argsort(-gap[ok])]) > 0)),
        "max_abs_difference_vs_finger_config_N": {
            "forces": float(np.max(np.abs(ours_f - ref_f))), "measure": float(np.max(np.abs(cols["measure"][ok] - ref_m)))},
        "F1_max_relative_error_vs_lever_law": float(np.max(np.abs(ours_f[:, 0] / law - 1.0))),
    }
    return ExperimentResult((path,), findings)
