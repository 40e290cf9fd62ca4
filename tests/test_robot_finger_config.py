"""Fig. 15 sweep: same contacts, palm closer, fingers bend more."""

import mujoco
import numpy as np
import pytest

from graspsim.robot.finger_config import box_targets, finger_configuration_sweep
from graspsim.robot.model import compile_spec, load_spec


@pytest.fixture(scope="module")
def sweep():
    return finger_configuration_sweep([0.10, 0.08, 0.06])


def test_sweep_runs_and_forces_are_finite_positive(sweep):
    assert [p.distance for p in sweep] == [0.10, 0.08, 0.06]
    for p in sweep:
        assert p.converged
        assert np.all(np.isfinite(p.forces)) and np.all(p.forces > 0)
        assert p.measure is not None and np.isfinite(p.measure)


def test_fingers_bend_more_as_the_palm_approaches(sweep):
    bends = np.array([p.bend for p in sweep])
    assert np.all(np.diff(bends, axis=0) > 0)


def test_forces_follow_the_proximal_lever_arm(sweep):
    """For this hand the proximal joint limits F_1: its moment arm about n is the
    contact's depth beyond the proximal axis, so F_1 = beta / (distance + depth - knuckle)."""
    m = compile_spec(load_spec())
    d = mujoco.MjData(m)
    mujoco.mj_kinematics(m, d)
    palm = m.site("palm").id
    knuckle = (d.xpos[m.body("f1_proximal").id] - d.site_xpos[palm]) @ d.site_xmat[palm].reshape(3, 3)[:, 2]
    (x, _, _), _ = box_targets()[0]
    contact_depth = x + 0.03  # box near face at -0.03 in the object frame
    for p in sweep:
        assert p.forces[0] == pytest.approx(1.0 / (p.distance + contact_depth - knuckle), rel=2e-3)
    forces = np.array([p.forces for p in sweep])
    assert np.all(np.diff(forces, axis=0) > 0)
    assert np.all(np.diff([p.measure for p in sweep]) > 0)
