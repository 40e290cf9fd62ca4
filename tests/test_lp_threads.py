"""The measure's HiGHS instances keep working after other code has run a default HiGHS.

HiGHS sizes one global thread scheduler per process by the first instance that runs; an
instance that then asks for one thread fails with status "Not Set". This runs in a fresh
interpreter so the order of the test session does not matter.
"""

import subprocess
import sys

SCRIPT = r"""
import highspy, numpy as np, trimesh
import graspsim as g
h = highspy.Highs()
h.setOptionValue("output_flag", False)
h.addVar(0.0, 1.0)
h.changeColsCost(1, np.array([0], dtype=np.int32), np.array([-1.0]))
h.run()
assert h.getModelStatus() == highspy.HighsModelStatus.kOptimal
box = trimesh.creation.box((0.1, 0.1, 0.1))
ows = g.ObjectWrenchSpace.from_mesh(box)
grasp = [g.Contact([-0.05, 0.0, 0.0], [-1, 0, 0], friction=0.5, max_force=1.0),
         g.Contact([0.05, -0.02, 0.0], [1, 0, 0], friction=0.5, max_force=1.0),
         g.Contact([0.05, 0.02, 0.0], [1, 0, 0], friction=0.5, max_force=1.0)]
fast = g.grasp_quality(ows, grasp, edges=8).value
ref = g.reference_quality(ows, grasp, edges=8).value
print(repr(fast), repr(ref))
"""


def test_measure_works_after_a_default_highs_instance_ran():
    out = subprocess.run([sys.executable, "-c", SCRIPT], capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr[-2000:]
    fast, ref = map(float, out.stdout.split()[-2:])
    assert fast > 0.1
    assert abs(fast - ref) <= 1e-9 * max(1.0, abs(ref))
