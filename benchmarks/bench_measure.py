"""Speed of the measure core (issue: "The measure core: exact, fast, with evidence").

Run:  python benchmarks/bench_measure.py [--grasps 15] [--literal-points 1500]

One core (BLAS threads pinned to 1), 10,000-face closed non-convex mesh (a torus),
exact OWS (30,000 points). Prints medians in milliseconds and the ratio against the
literal route (one HiGHS LP per OWS point), timed on a subset of points and scaled
to all of them (said in the output).
"""

from __future__ import annotations

import os

for var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(var, "1")

import argparse  # noqa: E402
import statistics  # noqa: E402
import time  # noqa: E402

import numpy as np  # noqa: E402
import trimesh  # noqa: E402

import graspsim as g  # noqa: E402
from graspsim.measure.forces import force_model  # noqa: E402
from graspsim.measure.reference import rho_lps  # noqa: E402


def torus_10k() -> trimesh.Trimesh:
    return trimesh.creation.torus(0.06, 0.025, major_sections=100, minor_sections=50)


def contacts_on(mesh, rng, n, mu=0.5, want_fc=True, edges=8, tries=5000):
    origin = g.ObjectWrenchSpace.from_mesh(mesh).origin if not hasattr(mesh, "_o") else mesh._o
    for _ in range(tries):
        cs = []
        for _ in range(n):
            f = int(rng.integers(len(mesh.faces)))
            cs.append(g.Contact(mesh.triangles[f].mean(0), mesh.face_normals[f], mu, rng.uniform(0.5, 2.0)))
        if g.is_force_closure(cs, origin, edges) == want_fc:
            return cs
    raise RuntimeError("no grasp of the wanted kind found")


def median_ms(fn, reps):
    times = []
    out = None
    for _ in range(reps):
        t = time.perf_counter()
        out = fn()
        times.append(time.perf_counter() - t)
    return 1e3 * statistics.median(times), out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--grasps", type=int, default=15, help="seeded grasps per case")
    ap.add_argument("--literal-points", type=int, default=1500, help="OWS points timed on the literal route")
    args = ap.parse_args()
    rng = np.random.default_rng(0)
    mesh = torus_10k()
    mesh._o = g.ObjectWrenchSpace.from_mesh(mesh).origin
    print(f"mesh: torus, {len(mesh.faces)} faces, exact OWS")

    t_ows, ows = median_ms(lambda: g.ObjectWrenchSpace.from_mesh(mesh), 7)
    print(f"build OWS ({len(ows)} points):                 median {t_ows:7.2f} ms   (limit 50)")

    fc = [contacts_on(mesh, rng, 3) for _ in range(args.grasps)]
    nfc = [contacts_on(mesh, rng, 3, want_fc=False) for _ in range(args.grasps)]
    for cs in fc[:2] + nfc[:2]:  # warm the caches (k-d tree, HiGHS) outside the timings
        g.grasp_quality(ows, cs)

    t_m = [median_ms(lambda cs=cs: g.grasp_quality(ows, cs), 3)[0] for cs in fc]
    lps = [g.grasp_quality(ows, cs).n_lps for cs in fc]
    print(f"M + fatal spot, 3 fingers, 8 edges:          median {statistics.median(t_m):7.2f} ms   (limit 5)"
          f"   LPs per grasp: median {statistics.median(lps):.0f}, max {max(lps)}")

    # literal route on a subset, scaled to all points
    sub = rng.choice(len(ows), size=min(args.literal_points, len(ows)), replace=False)
    lit = []
    for cs in fc[:3]:
        model = force_model(cs, ows.origin, 8)
        t = time.perf_counter()
        rho_lps(model, -ows.wrenches[sub])
        lit.append((time.perf_counter() - t) / len(sub) * len(ows) * 1e3)
    t_lit = statistics.median(lit)
    ratio = t_lit / statistics.median(t_m)
    print(f"literal route (one LP per point):            median {t_lit:9.0f} ms   (timed on {len(sub)} of "
          f"{len(ows)} points, scaled)")
    print(f"speed-up fast / literal:                     {ratio:9.0f} x   (limit >= 1000)")

    t_map = [median_ms(lambda cs=cs: g.resistibility(ows, cs), 1)[0] for cs in fc[: max(3, args.grasps // 3)]]
    print(f"full resistibility map (30,000 corners):     median {statistics.median(t_map):7.2f} ms   (limit 100)")

    t_h = [median_ms(lambda cs=cs: g.grasp_quality(ows, cs), 3)[0] for cs in nfc]
    print(f"helping force (not force closure):           median {statistics.median(t_h):7.2f} ms   (limit 20)")

    fc5 = [contacts_on(mesh, rng, 5, edges=16) for _ in range(args.grasps)]
    t5 = [median_ms(lambda cs=cs: g.grasp_quality(ows, cs, 16), 3)[0] for cs in fc5]
    print(f"M, 5 fingers, 16 edges:                      median {statistics.median(t5):7.2f} ms   (limit 20)")


if __name__ == "__main__":
    main()
