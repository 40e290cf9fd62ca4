"""Drawing of planar scenarios: the shapes, their dimensions, contacts (finger pushes), paths and torque origins.

Used for the paper's Fig. 7 (docs/img/fig7_shapes.png): drawn from the
scenario files themselves, so the picture cannot drift from the numbers.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np

from graspsim.scenario.schema import Scenario

MM = 1e3


def draw_shapes(scenarios: Sequence[Scenario], moved_origin: Sequence[float] | None, path: str | Path) -> Path:
    """One panel per planar scenario, in millimetres; ``moved_origin`` [m] (Fig. 9) marked on the first.

    Contacts are drawn at their start point with an arrow along the finger's push ``-n``;
    a moving contact's path is a dotted arrow over its sweep range. Returns the PNG path.
    """
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure
    from matplotlib.patches import Polygon

    from graspsim.sweep.measure_step import build_ows

    fig = Figure(figsize=(5.2 * len(scenarios), 5.0), dpi=110, layout="constrained")
    FigureCanvasAgg(fig)
    axes = fig.subplots(1, len(scenarios), squeeze=False)[0]
    for k, (ax, sc) in enumerate(zip(axes, scenarios)):
        xy = np.asarray(sc.object.polygon) * MM
        ax.add_patch(Polygon(xy, closed=True, fc="#c9d6e8", ec="#1f3b63", lw=1.5))
        ows = build_ows(sc)
        size = float(np.ptp(xy, axis=0).max())
        for i, c in enumerate(sc.contacts, start=1):
            p = np.asarray(c.point)
            _, foot, n, _ = ows.closest(p)
            n = np.asarray(c.normal) if c.normal is not None else n
            tip = foot * MM
            tail = tip + n * 0.18 * size
            ax.annotate("", xy=tip, xytext=tail, arrowprops=dict(arrowstyle="-|>", color="#b22", lw=1.8))
            ax.text(*((tip + tail) / 2 + np.array([0.03 * size, 0.0])), f"contact {i}", color="#b22",
                    ha="left", va="center", fontsize=9)
            if c.path is not None:
                values = sc.sweep.parameters[sc.sweep.names.index(c.path.parameter)].values
                end = (p + max(values, key=abs) * np.asarray(c.path.direction)) * MM
                ax.annotate("", xy=end, xytext=tip, arrowprops=dict(arrowstyle="->", color="#b22", ls=":", lw=1.2))
                ax.text(*(end - np.array([0.02 * size, 0.0])), c.path.parameter, color="#b22",
                        ha="right", va="center", fontsize=8)
        o = np.asarray(ows.origin) * MM
        ax.plot(*o, "k+", ms=12, mew=2)
        ax.text(o[0] + 0.02 * size, o[1] - 0.05 * size, f"O ({o[0]:g}, {o[1]:g})", fontsize=8)
        if k == 0 and moved_origin is not None:
            mo = np.asarray(moved_origin) * MM
            ax.plot(*mo, "x", color="#375", ms=10, mew=2)
            ax.text(mo[0] + 0.02 * size, mo[1] + 0.02 * size, f"O' Fig. 9 ({mo[0]:g}, {mo[1]:g})",
                    fontsize=8, color="#375")
        params = ", ".join(f"{k} {v * MM:g}" for k, v in sc.object.params.items())
        ax.set_title(f"{sc.object.shape}: {params} mm", fontsize=10)
        ax.set_xlabel("x [mm]")
        ax.set_ylabel("y [mm]")
        ax.set_aspect("equal")
        pad = 0.35 * size
        lo, hi = xy.min(0), xy.max(0)
        pts = [lo - pad, hi + pad] + ([np.asarray(moved_origin) * MM - 0.1 * size] if k == 0 and moved_origin else [])
        ax.set_xlim(min(p[0] for p in pts), max(p[0] for p in pts))
        ax.set_ylim(min(p[1] for p in pts), max(p[1] for p in pts) + 0.1 * size)
        ax.grid(True, alpha=0.3)
    fig.suptitle("Planar experiments (paper section 4.1): shapes, contacts (finger pushes), torque origins",
                 fontsize=11)
    path = Path(path)
    fig.savefig(path)
    return path
