"""Eq. 10: fingertip Jacobian and the closed-form maximum contact force."""

import highspy
import mujoco
import numpy as np
import pytest

from graspsim.errors import InvalidInputError
from graspsim.robot.forces import finger_jacobian, max_contact_force
from graspsim.robot.model import compile_spec, load_spec, read_fingers


@pytest.fixture(scope="module")
def robot():
    m = compile_spec(load_spec())
    return m, mujoco.MjData(m), read_fingers(m)


def random_q(m, rng):
    lo, hi = m.jnt_range[:, 0], m.jnt_range[:, 1]
    return lo + (hi - lo) * rng.uniform(0.05, 0.95, m.nq)


def set_q(m, d, q):
    d.qpos[:] = q
    mujoco.mj_kinematics(m, d)
    mujoco.mj_comPos(m, d)


def lp_max_force(J, n, low, high):
    """Eq. 10 as written, solved by HiGHS: variables f (3,) free;
    maximise -n.f  s.t.  f - n (n.f) = 0,  low <= J^T f <= high."""
    h = highspy.Highs()
    h.setOptionValue("output_flag", False)
    inf = highspy.kHighsInf
    for _ in range(3):
        h.addVar(-inf, inf)
    # HiGHS minimises: cost n.f  <=>  maximise -n.f
    h.changeColsCost(3, np.arange(3, dtype=np.int32), n.astype(float))
    P = np.eye(3) - np.outer(n, n)
    rows = np.vstack([P, J.T])
    lower = np.concatenate([np.zeros(3), low])
    upper = np.concatenate([np.zeros(3), high])
    for r, lo_, up_ in zip(rows, lower, upper):
        idx = np.arange(3, dtype=np.int32)
        h.addRow(lo_, up_, 3, idx, r.astype(float))
    h.run()
    assert h.getModelStatus() == highspy.HighsModelStatus.kOptimal
    f = np.array(h.getSolution().col_value)
    return float(-n @ f)


def test_jacobian_matches_finite_differences(robot):
    m, d, fingers = robot
    rng = np.random.default_rng(1)
    eps = 1e-6
    for _ in range(5):
        q = random_q(m, rng)
        for f in fingers:
            set_q(m, d, q)
            J = finger_jacobian(m, d, f)
            fd = np.zeros((3, 3))
            for k, adr in enumerate(f.qpos):
                qp, qm = q.copy(), q.copy()
                qp[adr] += eps
                qm[adr] -= eps
                set_q(m, d, qp)
                xp = d.site_xpos[f.site].copy()
                set_q(m, d, qm)
                fd[:, k] = (xp - d.site_xpos[f.site]) / (2 * eps)
            assert np.abs(J - fd).max() < 1e-7


def test_closed_form_equals_lp(robot):
    m, d, fingers = robot
    rng = np.random.default_rng(2)
    for trial in range(30):
        set_q(m, d, random_q(m, rng))
        f = fingers[trial % 3]
        J = finger_jacobian(m, d, f)
        n = rng.normal(size=3)
        n /= np.linalg.norm(n)
        low, high = f.torque_low, f.torque_high
        if trial % 2:  # asymmetric limits too
            low, high = -rng.uniform(0.2, 2, 3), rng.uniform(0.2, 2, 3)
        got = max_contact_force(J, n, low, high)
        ref = lp_max_force(J, n, low, high)
        assert got.force == pytest.approx(ref, rel=1e-7)
        assert not got.singular


def test_paper_formula_symmetric_limits(robot):
    m, d, fingers = robot
    rng = np.random.default_rng(3)
    set_q(m, d, random_q(m, rng))
    J = finger_jacobian(m, d, fingers[0])
    n = np.array([0.3, -0.5, 0.8]) / np.linalg.norm([0.3, -0.5, 0.8])
    beta = np.array([1.0, 0.7, 0.4])
    got = max_contact_force(J, n, -beta, beta).force
    assert got == pytest.approx(np.min(beta / np.abs(J.T @ n)), rel=1e-12)


def test_one_joint_exactly_at_limit_none_beyond(robot):
    m, d, fingers = robot
    rng = np.random.default_rng(4)
    for trial in range(20):
        set_q(m, d, random_q(m, rng))
        f = fingers[trial % 3]
        n = rng.normal(size=3)
        n /= np.linalg.norm(n)
        J = finger_jacobian(m, d, f)
        r = max_contact_force(J, n, f.torque_low, f.torque_high)
        torques = J.T @ (-r.force * n)  # the finger pushes along -n
        assert np.allclose(torques, r.torques)
        usage = np.where(torques < 0, torques / f.torque_low, torques / f.torque_high)
        assert usage.max() == pytest.approx(1.0, abs=1e-12)
        assert np.all(usage <= 1.0 + 1e-12)
        assert usage[r.limiting_joint] == pytest.approx(1.0, abs=1e-12)


def test_force_scales_with_torque_limits(robot):
    m, d, fingers = robot
    set_q(m, d, random_q(m, np.random.default_rng(5)))
    J = finger_jacobian(m, d, fingers[1])
    n = np.array([0.0, 0.6, 0.8])
    one = max_contact_force(J, n, -np.ones(3), np.ones(3)).force
    two = max_contact_force(J, n, -2 * np.ones(3), 2 * np.ones(3)).force
    assert two == pytest.approx(2 * one, rel=1e-12)


def test_singular_finger_gives_zero_with_reason(robot):
    m, d, fingers = robot
    q = np.zeros(m.nq)  # finger straight along the palm normal
    set_q(m, d, q)
    f = fingers[0]
    J = finger_jacobian(m, d, f)
    palm = m.site("palm").id
    along_finger = d.site_xmat[palm].reshape(3, 3)[:, 2]
    r = max_contact_force(J, -along_finger, f.torque_low, f.torque_high)
    assert r.singular and r.force == 0.0 and r.limiting_joint == -1
    assert "singular" in r.reason
    # a sideways push on the same straight finger is fine
    side = d.site_xmat[palm].reshape(3, 3)[:, 0]
    assert max_contact_force(J, side, f.torque_low, f.torque_high).force > 0


def test_bad_inputs_raise():
    J = np.eye(3)
    with pytest.raises(InvalidInputError):
        max_contact_force(J, np.zeros(3), -np.ones(3), np.ones(3))
    with pytest.raises(InvalidInputError):
        max_contact_force(J, np.ones(3), np.ones(3), np.ones(3))
    with pytest.raises(InvalidInputError):
        max_contact_force(np.eye(2), np.ones(3), -np.ones(2), np.ones(2))
