"""A PNG of the coloured object (matplotlib, Agg canvas): for the README and for people without the viewer.

3D: the faces shaded by the resistibility at their vertices (blue strong, red weak),
the fatal / helping pushes as arrows, the contacts as green dots, a colour bar in
newtons. 2D: the polygon's edges coloured the same way.
"""

from __future__ import annotations

import textwrap
from pathlib import Path

import numpy as np

from graspsim.measure.resistibility import blue_red

#: faces drawn at most (a 10k-face mesh is drawn whole; bigger ones are subsampled evenly)
MAX_FACES = 20000


def draw_map(path: str | Path, ows, values: np.ndarray, title: str, measure: float = float("nan"),
             force_closure: bool = False, contacts: np.ndarray | None = None, pushes=()) -> Path:
    """Write ``path`` (PNG): ``ows``'s object coloured by ``values`` [N] (per vertex in 3D, per edge in 2D).

    contacts : (n, dim) [m] drawn as dots. pushes : sequence of (point (dim,) [m], force (dim,) [N]).
    Returns ``path``.
    """
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.cm import ScalarMappable
    from matplotlib.colors import ListedColormap, Normalize
    from matplotlib.figure import Figure

    path = Path(path)
    v = np.asarray(values, float)
    ok = np.isfinite(v)
    lo, hi = (float(v[ok].min()), float(v[ok].max())) if ok.any() else (0.0, 1.0)
    fig = Figure(figsize=(6.4, 5.2), dpi=110)
    FigureCanvasAgg(fig)
    verts, faces = np.asarray(ows.vertices, float), np.asarray(ows.face_vertices)
    size = float(ows.size)
    scale = 0.4 * size / max([np.linalg.norm(f) for _, f in pushes] or [1.0])
    push_label = "fatal push (M at the fatal spot)" if force_closure else "helping pushes (where to push)"
    if ows.dim == 3:
        from mpl_toolkits.mplot3d.art3d import Poly3DCollection

        ax = fig.add_subplot(projection="3d", computed_zorder=False)  # arrows and contacts drawn over the mesh
        per_face = np.nanmean(np.where(ok, v, np.nan)[faces], axis=1) if ok.any() else np.full(len(faces), np.nan)
        keep = np.linspace(0, len(faces) - 1, min(len(faces), MAX_FACES)).astype(int)
        # lo and hi appended so the faces share the vertex map's normalisation
        rgba = blue_red(np.concatenate([per_face[keep], [lo, hi]]))[:-2].astype(float)
        ax.add_collection3d(Poly3DCollection(verts[faces[keep]], facecolors=rgba / 255.0, linewidths=0,
                                             shade=True))
        c, r = 0.5 * (verts.min(0) + verts.max(0)), 0.55 * size
        ax.set(xlim=(c[0] - r, c[0] + r), ylim=(c[1] - r, c[1] + r), zlim=(c[2] - r, c[2] + r),
               xlabel="x [m]", ylabel="y [m]", zlabel="z [m]")
        ax.set_box_aspect((1, 1, 1))
        for k, (p, f) in enumerate(pushes):
            o = np.asarray(p) - scale * np.asarray(f)
            ax.quiver(*o, *(scale * np.asarray(f)), color="magenta", linewidth=2, label=None if k else push_label)
        if contacts is not None and len(contacts):
            ax.scatter(*np.asarray(contacts)[:, :3].T, color="limegreen", s=30, depthshade=False, label="contacts")
    else:
        from matplotlib.collections import LineCollection

        ax = fig.add_subplot()
        ax.add_collection(LineCollection(verts[faces], colors=blue_red(v) / 255.0, linewidths=3))
        ax.set_aspect("equal")
        ax.autoscale()
        ax.set(xlabel="x [m]", ylabel="y [m]")
        for p, f in pushes:
            o = np.asarray(p) - scale * np.asarray(f)
            ax.annotate("", xy=p, xytext=o, arrowprops=dict(color="magenta", width=1.5))
            ax.update_datalim([o[:2]])
        if len(pushes):  # a legend entry for the arrows (annotations have none)
            ax.plot([], [], color="magenta", lw=2, label=push_label)
        ax.autoscale_view()
        if contacts is not None and len(contacts):
            ax.scatter(*np.asarray(contacts)[:, :2].T, color="limegreen", s=30, zorder=3, label="contacts")
    ramp = blue_red(np.linspace(0.0, 1.0, 256)) / 255.0
    sm = ScalarMappable(Normalize(lo, hi if hi > lo else lo + 1e-12), ListedColormap(ramp))
    fig.colorbar(sm, ax=ax, shrink=0.7, label="resistible push [N] (red weak, blue strong)")
    kind = "force closure" if force_closure else "not force closure"
    if ax.get_legend_handles_labels()[1]:  # below the axes, where it hides nothing
        fig.legend(*ax.get_legend_handles_labels(), loc="lower center", ncols=2, fontsize=8, frameon=False)
    fig.suptitle(f"{textwrap.fill(title, 72)}\nM = {measure:+.4g} N ({kind})", fontsize=10)  # wrapped: never cut
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path)
    return path

