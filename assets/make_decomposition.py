"""Precompute the convex decompositions (CoACD) of graspsim's built-in objects.

    python assets/make_decomposition.py              # all objects, fine and coarse
    python assets/make_decomposition.py lion_fine    # one mesh

Writes ``assets/objects/decomposition/<name>.npz`` for each ``assets/objects/<name>.stl``,
keyed by the mesh's content hash as the simulator loads it (metres; see
graspsim/physics/decomposition.py). Needs ``pip install coacd``. Takes from about 10 s
to five minutes per mesh (the fine rook); never run in tests. CoACD's seed is fixed (0).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parent))

from graspsim.meshio import as_trimesh  # noqa: E402
from graspsim.physics.decomposition import SHIPPED, compute, save  # noqa: E402

#: CoACD concavity threshold of the shipped data: finer than the 0.05 used for a new mesh at run
#: time (pieces bulge out of the surface by at most ~1.5 mm instead of ~3.5 mm, docs/collision.md)
SHIP_THRESHOLD = 0.02

NAMES = tuple(f"{o}_{r}" for o in ("lion", "dolphin", "boomerang", "rook") for r in ("fine", "coarse"))


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("names", nargs="*", default=list(NAMES))
    ap.add_argument("--threshold", type=float, default=SHIP_THRESHOLD)
    ap.add_argument("--out", type=Path, default=SHIPPED)
    args = ap.parse_args(argv)
    for name in args.names:
        mesh = as_trimesh(HERE / "objects" / f"{name}.stl")
        dec = compute(mesh, args.threshold)
        path = save(dec, args.out / f"{name}.npz")
        print(f"{name}: {len(dec.pieces)} pieces in {dec.seconds:.1f} s -> {path}", flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
