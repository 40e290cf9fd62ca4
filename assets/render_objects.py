"""Render the built-in objects to PNG (matplotlib, Agg, Lambert shading).

    python assets/render_objects.py            # writes docs/img/objects_<name>.png and docs/img/objects.png

Reads the committed meshes through :func:`graspsim.objects.builtin_object`.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from mpl_toolkits.mplot3d.art3d import Poly3DCollection  # noqa: E402

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from graspsim.objects import BUILTIN_OBJECTS, builtin_object  # noqa: E402

#: camera (elevation, azimuth) [deg] per object, chosen to show its characteristic parts
VIEWS = {"dolphin": (18, -62), "rook": (22, -60), "boomerang": (38, -70), "lion": (14, -58)}
LIGHT = np.array([0.4, -0.6, 0.7])


def draw(ax, mesh, elev: float, azim: float, colour=(0.55, 0.62, 0.75)) -> None:
    """Draw ``mesh`` (trimesh.Trimesh, metres) on a 3D axes, shaded by a fixed light."""
    tri = mesh.triangles * 100.0  # centimetres on the axes
    light = LIGHT / np.linalg.norm(LIGHT)
    shade = 0.25 + 0.75 * np.clip(mesh.face_normals @ light, 0.0, 1.0)
    colours = np.clip(np.outer(shade, colour), 0, 1)
    coll = Poly3DCollection(tri, facecolors=colours, edgecolors="none", linewidths=0)
    ax.add_collection3d(coll)
    lo, hi = tri.reshape(-1, 3).min(0), tri.reshape(-1, 3).max(0)
    span = np.maximum(hi - lo, 0.08 * (hi - lo).max())  # equal scale on all axes, thin axes widened
    centre = (lo + hi) / 2
    for setter, c, h in zip((ax.set_xlim, ax.set_ylim, ax.set_zlim), centre, span / 2):
        setter(c - h, c + h)
    ax.set_box_aspect(tuple(span), zoom=0.95)
    ax.view_init(elev=elev, azim=azim)
    ax.set_xlabel("x [cm]")
    ax.set_ylabel("y [cm]")
    ax.set_zlabel("z [cm]")
    ax.tick_params(labelsize=6)
    ax.locator_params(axis="z", nbins=3)


def render_one(name: str, out: Path) -> Path:
    """Fine and coarse meshes of ``name`` side by side; returns the PNG path."""
    fig = plt.figure(figsize=(10, 5), dpi=110)
    for k, res in enumerate(("fine", "coarse")):
        mesh = builtin_object(name, res)
        ax = fig.add_subplot(1, 2, k + 1, projection="3d")
        draw(ax, mesh, *VIEWS[name])
        ax.set_title(f"{name}, {res}: {len(mesh.faces)} faces, {mesh.extents.max() * 100:.1f} cm")
    fig.tight_layout()
    path = out / f"objects_{name}.png"
    fig.savefig(path)
    plt.close(fig)
    return path


def render_overview(out: Path) -> Path:
    """The four fine meshes in one figure; returns the PNG path."""
    fig = plt.figure(figsize=(12, 3.6), dpi=110)
    for k, name in enumerate(BUILTIN_OBJECTS):
        ax = fig.add_subplot(1, 4, k + 1, projection="3d")
        draw(ax, builtin_object(name, "fine"), *VIEWS[name])
        ax.set_title(name)
        ax.set_axis_off()
    fig.tight_layout()
    path = out / "objects.png"
    fig.savefig(path)
    plt.close(fig)
    return path


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=ROOT / "docs" / "img", help="output folder")
    parser.add_argument("names", nargs="*", default=list(BUILTIN_OBJECTS), help="objects to render")
    args = parser.parse_args(argv)
    args.out.mkdir(parents=True, exist_ok=True)
    for name in args.names:
        print(render_one(name, args.out))
    if set(args.names) == set(BUILTIN_OBJECTS):
        print(render_overview(args.out))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
