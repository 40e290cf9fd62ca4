"""Recording must not dominate a sweep: logging one step of a 10,000-face object vs computing it.

compute = grasp_quality + resistibility map (what a recorded step needs); log = what
``Recorder.log_step`` adds when handed both (colours, colour bar, legend, arrows,
contacts, series). Both on the fine rook (10k faces), a force-closure pinch at the
shaft sliding along a few positions; also the end of the recording (flush + PNG).

    python benchmarks/bench_record.py [--steps 10]
"""

from __future__ import annotations

import argparse
import statistics
import tempfile
import time
from pathlib import Path

import numpy as np

from graspsim import Contact, ObjectWrenchSpace, grasp_quality, resistibility
from graspsim.objects import builtin_object
from graspsim.record import Recorder

#: the pinch of scenarios/grasp_rook.toml [m]
POINTS = np.array([[0.013871594, 0.000492909, 0.043439919],
                   [-0.013209239, 0.004457994, 0.043364663],
                   [-0.012874013, -0.005030481, 0.043240027]])


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--steps", type=int, default=10)
    args = ap.parse_args()
    mesh = builtin_object("rook", "fine")
    ows = ObjectWrenchSpace.from_mesh(mesh)
    print(f"object: rook fine, {len(mesh.faces)} faces, {len(ows.vertices)} vertices, {len(ows)} OWS points")
    compute, log = [], []
    with tempfile.TemporaryDirectory() as tmp:
        rec = Recorder(Path(tmp) / "bench.rrd")
        rec.begin(None)
        for k in range(args.steps):
            dz = 0.002 * k
            contacts = []
            for p in POINTS + [0.0, 0.0, dz]:
                _, foot, n, _ = ows.closest(p)
                contacts.append(Contact(foot, n, 0.3, 1.0))
            t0 = time.perf_counter()
            q = grasp_quality(ows, contacts, edges=8, surface_tol=float("inf"))
            r = resistibility(ows, contacts, edges=8, surface_tol=float("inf"))
            t1 = time.perf_counter()
            rec.log_step(k, {"dz": dz}, {"measure": q.value},
                         {"ows": ows, "contacts": contacts, "quality": q, "resistibility": r})
            t2 = time.perf_counter()
            compute.append(t1 - t0)
            log.append(t2 - t1)
            print(f"step {k}: M = {q.value:+.4g} N ({'fc' if q.force_closure else 'not fc'}), "
                  f"compute {1e3 * (t1 - t0):.1f} ms (measure {1e3 * q.time_s:.1f}, map {1e3 * r.time_s:.1f}), "
                  f"log {1e3 * (t2 - t1):.2f} ms")
        t3 = time.perf_counter()
        rec.end()
        t_end = time.perf_counter() - t3
        size = (Path(tmp) / "bench.rrd").stat().st_size
    # the first step also logs the static mesh: report it apart
    c, lg = statistics.median(compute), statistics.median(log[1:] or log)
    print(f"median compute per step: {1e3 * c:.1f} ms")
    print(f"median log per step:     {1e3 * lg:.2f} ms  (first step, with the static mesh: {1e3 * log[0]:.2f} ms)")
    print(f"log / compute:           {lg / c:.3f}  (target <= 1)")
    print(f"end (flush + PNG):       {1e3 * t_end:.0f} ms once per run; file {size / 1e6:.2f} MB for {args.steps} steps")


if __name__ == "__main__":
    main()
