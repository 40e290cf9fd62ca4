"""PNG plots of sweeps (matplotlib, Agg canvas, no pyplot state): titled, units on the axes.

:func:`plot_sweep` draws a scenario's ``[plot]`` (one panel per ``y``
column against ``x``) from its results.csv. :func:`curves_figure` is the
general multi-panel, multi-curve figure the paper replay combines runs with.
"""

from __future__ import annotations

import csv
import re
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from graspsim.scenario.loader import LENGTH_UNITS
from graspsim.scenario.schema import PlotSpec, Scenario

LABELS = {
    "measure": "measure M",
    "inscribed_ball": "inscribed-ball radius",
    "helping_total": "least helping force",
    "rho_min": "rho_min",
    "time_ms": "step time",
    "measure_ms": "measure time",
    "ik_ms": "IK time",
    "offset": "offset",
    "penetration": "deepest penetration",
}
#: column-name patterns -> label (``F_3`` -> "maximum contact force F_3", subscripts as mathtext)
PATTERNS = (
    (re.compile(r"F_(\d+)"), r"maximum contact force $F_{\1}$"),
    (re.compile(r"residual_(\d+)"), r"IK residual, fingertip \1"),
    (re.compile(r"c(\d+)_([xyz])"), r"contact \1, \2"),
    (re.compile(r"fatal_f([xyz])"), r"fatal push, \1 component"),
    (re.compile(r"fatal_([xyz])"), r"fatal spot, \1"),
    (re.compile(r"q_(.+)"), r"joint \1"),
)


def column_label(column: str) -> str:
    """Readable name of a results column (``"measure"`` -> ``"measure M"``); unknown names as they are."""
    if column in LABELS:
        return LABELS[column]
    for pattern, label in PATTERNS:
        if pattern.fullmatch(column):
            return pattern.sub(label, column)
    return column


def read_csv(path: str | Path) -> dict[str, np.ndarray]:
    """Columns of a results.csv as float arrays (empty cells, and text such as an ``error`` message, are NaN)."""
    with Path(path).open(newline="", encoding="utf-8") as fh:
        rows = list(csv.reader(fh))
    header, body = rows[0], rows[1:]
    cols: dict[str, np.ndarray] = {}
    for j, name in enumerate(header):
        cols[name] = np.array([_number(r[j]) for r in body], dtype=float)
    return cols


def _number(cell: str) -> float:
    try:
        return float(cell) if cell != "" else np.nan
    except ValueError:  # a text column (error message, geom name)
        return np.nan


def axis_label(column: str, unit: str | None, display_unit: str | None = None) -> str:
    """``"offset [mm]"``-style label for a column with its unit."""
    unit = display_unit or unit
    name = column_label(column)
    return f"{name} [{unit}]" if unit else name


@dataclass(frozen=True)
class Curve:
    """One line: x and y (n,) float arrays already in display units, and its legend label."""

    x: np.ndarray
    y: np.ndarray
    label: str | None = None
    style: str = "-"


@dataclass(frozen=True)
class Panel:
    """One axes: its curves, axis labels and title."""

    curves: Sequence[Curve]
    xlabel: str
    ylabel: str
    title: str = ""


def curves_figure(panels: Sequence[Panel], path: str | Path, title: str, *, width: float = 5.0) -> Path:
    """Save panels side by side as a PNG at ``path``, with a zero line on each; returns the path."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(width * len(panels), 4.0), dpi=110, layout="constrained")
    FigureCanvasAgg(fig)
    axes = fig.subplots(1, len(panels), squeeze=False)[0]
    for ax, panel in zip(axes, panels):
        for c in panel.curves:
            ax.plot(c.x, c.y, c.style, label=c.label, lw=1.6, ms=3)
        ax.axhline(0.0, color="0.6", lw=0.8, zorder=0)
        ax.set_xlabel(panel.xlabel)
        ax.set_ylabel(panel.ylabel)
        ax.set_title(panel.title, fontsize=10)
        ax.grid(True, alpha=0.3)
        if any(c.label for c in panel.curves):
            ax.legend(fontsize=8)
    fig.suptitle(title, fontsize=11)
    path = Path(path)
    fig.savefig(path)
    return path


def plot_sweep(csv_path: str | Path, scenario: Scenario, plot: PlotSpec, units: Mapping[str, str],
               out: str | Path) -> Path:
    """Draw ``plot`` (the scenario's, defaults filled in) from ``csv_path`` into ``out/<plot.file>``; returns the PNG path."""
    cols = read_csv(csv_path)
    x_unit = scenario.sweep.unit(plot.x) or units.get(plot.x, "")
    factor = 1.0 / LENGTH_UNITS[plot.x_unit] if plot.x_unit else 1.0
    x = cols[plot.x] * factor
    panels = [
        Panel(curves=[Curve(x, cols[y], style="o-")],
              xlabel=axis_label(plot.x, x_unit, plot.x_unit),
              ylabel=axis_label(y, units.get(y, scenario.sweep.unit(y))),
              title=f"{column_label(y)} against {column_label(plot.x)}")
        for y in plot.y
    ]
    return curves_figure(panels, Path(out) / plot.file, plot.title or scenario.title)
