"""The planar experiments of the paper's section 4.1 (Figs. 7-10), replayed from scenarios/planar_*.toml.

Each experiment runs its scenario files (each also runnable alone with
``graspsim run``), combines their results.csv into one figure, and returns the
numbers behind the paper's claim. The geometry and what the figures show are
documented in docs/planar.md.
"""

from __future__ import annotations

import numpy as np

from graspsim.paper.experiments import ExperimentContext, ExperimentResult, register_experiment
from graspsim.scenario import load_scenario
from graspsim.sweep.plots import Curve, Panel, curves_figure, read_csv

MM = 1e3  # metres -> millimetres for axes
#: (scale, scenario with forces kept at 1 N, scenario with forces scaled too), Fig. 10.
SCALES = (
    (0.5, "planar_c_scale_0p5.toml", "planar_c_scale_0p5_force.toml"),
    (1.0, "planar_c.toml", "planar_c.toml"),
    (1.5, "planar_c_scale_1p5.toml", "planar_c_scale_1p5_force.toml"),
    (2.0, "planar_c_scale_2.toml", "planar_c_scale_2_force.toml"),
)


def zero_crossing(x: np.ndarray, y: np.ndarray, tol: float = 1e-9) -> float:
    """First ``x`` where ``y`` drops to <= tol, interpolated linearly from the last sample above it.

    x, y : (n,) float, y starting positive. Returns NaN when y never reaches tol.
    """
    below = np.flatnonzero(y <= tol)
    if below.size == 0:
        return float("nan")
    k = int(below[0])
    if k == 0 or abs(y[k]) <= tol:
        return float(x[k])
    x0, x1, y0, y1 = x[k - 1], x[k], y[k - 1], y[k]
    return float(x0 + (x1 - x0) * y0 / (y0 - y1))


def branch_slopes(x: np.ndarray, m: np.ndarray) -> tuple[float, float]:
    """Least-squares slopes dM/dx on the force-closure (M > 0) and the other (M < 0) side [N per x unit]."""
    pos, neg = m > 1e-12, m < -1e-12
    fit = lambda s: float(np.polyfit(x[s], m[s], 1)[0]) if np.count_nonzero(s) >= 2 else float("nan")
    return fit(pos), fit(neg)


def _ball_label(file: str, ctx: ExperimentContext) -> str:
    lam = load_scenario(ctx.scenarios_dir / file).measure.torque_scale
    return "inscribed-ball radius [N | N m]" if lam is None else f"inscribed-ball radius [N], torques / {lam * MM:g} mm"


def _thickness(file: str, ctx: ExperimentContext) -> float:
    return float(load_scenario(ctx.scenarios_dir / file).object.params["thickness"])


@register_experiment("fig7", "Planar shapes, contacts and torque origins (paper Fig. 7, Fig. 9(a))")
def fig7(ctx: ExperimentContext) -> ExperimentResult:
    from graspsim.paper.planar_figure import draw_shapes

    files = ("planar_c.toml", "planar_half_c.toml")
    path = draw_shapes([load_scenario(ctx.scenarios_dir / f) for f in files],
                       load_scenario(ctx.scenarios_dir / "planar_c_origin.toml").measure.origin,
                       ctx.out / "fig7_shapes.png")
    return ExperimentResult((path,))


@register_experiment("fig8", "Letter C and half C: M and the inscribed ball against contact-1 offset (Fig. 8)")
def fig8(ctx: ExperimentContext) -> ExperimentResult:
    c = read_csv(ctx.run_scenario("planar_c.toml").csv)
    h = read_csv(ctx.run_scenario("planar_half_c.toml").csv)
    x = c["offset"] * MM
    panels = [
        Panel([Curve(x, c["measure"], "letter C", "o-"), Curve(h["offset"] * MM, h["measure"], "half C", "s-")],
              "contact-1 offset [mm]", "measure M [N]", "(a) measure M"),
        Panel([Curve(x, c["inscribed_ball"], "letter C", "o-"),
               Curve(h["offset"] * MM, h["inscribed_ball"], "half C", "s--")],
              "contact-1 offset [mm]", _ball_label("planar_c.toml", ctx), "(b) inscribed ball (eq. 5)"),
    ]
    path = curves_figure(panels, ctx.out / "fig8_c_vs_half_c.png", "Fig. 8: letter C and half C, 1 N, mu = 0.3")
    pos = (c["measure"] > 0) & (h["measure"] > 0)
    neg = (c["measure"] < 0) & (h["measure"] < 0)
    sc, sh = branch_slopes(x, c["measure"]), branch_slopes(x, h["measure"])
    findings = {
        "zero_crossing_mm": {
            "measure_c": zero_crossing(x, c["measure"]), "measure_half_c": zero_crossing(x, h["measure"]),
            "ball_c": zero_crossing(x, c["inscribed_ball"]), "ball_half_c": zero_crossing(x, h["inscribed_ball"]),
        },
        "ball_max_abs_difference": float(np.max(np.abs(c["inscribed_ball"] - h["inscribed_ball"]))),
        "measure_at_0_N": {"c": float(c["measure"][0]), "half_c": float(h["measure"][0])},
        "c_below_half_c_force_closure": bool(np.all(c["measure"][pos] < h["measure"][pos])),
        "c_below_half_c_not_force_closure": bool(np.all(c["measure"][neg] < h["measure"][neg])),
        "slope_N_per_mm": {"c": {"force_closure": sc[0], "not": sc[1]},
                           "half_c": {"force_closure": sh[0], "not": sh[1]}},
    }
    return ExperimentResult((path,), findings)


@register_experiment("fig9", "Letter C with the torque origin moved: M unchanged, the ball changes (Fig. 9)")
def fig9(ctx: ExperimentContext) -> ExperimentResult:
    a = read_csv(ctx.run_scenario("planar_c.toml").csv)
    b = read_csv(ctx.run_scenario("planar_c_origin.toml").csv)
    oa = load_scenario(ctx.scenarios_dir / "planar_c.toml").measure.origin
    ob = load_scenario(ctx.scenarios_dir / "planar_c_origin.toml").measure.origin
    la = f"origin ({oa[0] * MM:g}, {oa[1] * MM:g}) mm"
    lb = f"origin ({ob[0] * MM:g}, {ob[1] * MM:g}) mm"
    x = a["offset"] * MM
    panels = [
        Panel([Curve(x, a["measure"], la, "o-"), Curve(b["offset"] * MM, b["measure"], lb, "x--")],
              "contact-1 offset [mm]", "measure M [N]", "(a) measure M: the same for both origins"),
        Panel([Curve(x, a["inscribed_ball"], la, "o-"), Curve(b["offset"] * MM, b["inscribed_ball"], lb, "x--")],
              "contact-1 offset [mm]", _ball_label("planar_c.toml", ctx), "(b) inscribed ball: depends on the origin"),
    ]
    path = curves_figure(panels, ctx.out / "fig9_origin.png", "Fig. 9: letter C, torque origin moved")
    findings = {
        "measure_max_abs_difference_N": float(np.max(np.abs(a["measure"] - b["measure"]))),
        "ball_at_0": {"origin_fig8": float(a["inscribed_ball"][0]), "origin_moved": float(b["inscribed_ball"][0])},
    }
    return ExperimentResult((path,), findings)


@register_experiment("fig10", "Letter C scaled by 0.5, 1, 1.5, 2: raw and normalised offsets, forces scaled (Fig. 10)")
def fig10(ctx: ExperimentContext) -> ExperimentResult:
    t1 = _thickness("planar_c.toml", ctx)
    raw, norm, forced = [], [], []
    base = read_csv(ctx.run_scenario("planar_c.toml").csv)
    findings: dict = {"max_abs_difference_normalised_N": 0.0, "max_abs_difference_forces_scaled_N": 0.0,
                      "measure_at_normalised_0p25_N": {}}
    for s, file, file_f in SCALES:
        d = read_csv(ctx.run_scenario(file).csv)
        f = read_csv(ctx.run_scenario(file_f).csv)
        xn = d["offset"] / _thickness(file, ctx)
        raw.append(Curve(d["offset"] * MM, d["measure"], f"scale {s:g}", "o-"))
        norm.append(Curve(xn, d["measure"], f"scale {s:g}", "o-"))
        forced.append(Curve(f["offset"] / _thickness(file_f, ctx), f["measure"], f"scale {s:g}, forces x{s:g}", "o-"))
        forced.append(Curve(base["offset"] / t1, s * base["measure"], None, "k:"))
        findings["max_abs_difference_normalised_N"] = max(
            findings["max_abs_difference_normalised_N"], float(np.max(np.abs(d["measure"] - base["measure"]))))
        findings["max_abs_difference_forces_scaled_N"] = max(
            findings["max_abs_difference_forces_scaled_N"], float(np.max(np.abs(f["measure"] - s * base["measure"]))))
        findings["measure_at_normalised_0p25_N"][f"{s:g}"] = float(np.interp(0.25, xn, d["measure"]))
    panels = [
        Panel(raw, "contact-1 offset [mm]", "measure M [N]", "(a) against the raw offset"),
        Panel(norm, "offset / arm thickness [-]", "measure M [N]", "(b) against the normalised offset"),
        Panel(forced, "offset / arm thickness [-]", "measure M [N]",
              "(c) forces scaled too (dotted: scale x M at scale 1)"),
    ]
    path = curves_figure(panels, ctx.out / "fig10_scale.png", "Fig. 10: letter C at 4 scales, 1 N, mu = 0.3")
    return ExperimentResult((path,), findings)
