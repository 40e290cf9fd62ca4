"""The MJCF model: loads with plain mujoco, follows the hand conventions, limits in the model."""

from pathlib import Path

import mujoco
import numpy as np
import pytest
import trimesh

from graspsim.errors import RobotError
from graspsim.robot.model import (
    add_object, compile_spec, default_model_path, load_spec, read_fingers,
)
from graspsim.robot.pose import quat_to_matrix

REPO_MODEL = Path(__file__).resolve().parents[1] / "models" / "arm_hand.xml"


def home(model):
    data = mujoco.MjData(model)
    mujoco.mj_resetDataKeyframe(model, data, model.key("home").id)
    mujoco.mj_forward(model, data)
    return data


def test_loads_with_plain_mujoco_and_names():
    m = mujoco.MjModel.from_xml_path(str(REPO_MODEL))
    assert m.nq == 16 and m.nv == 16
    names = [m.joint(j).name for j in range(m.njnt)]
    expected = [f"a{k}" for k in range(1, 8)] + [f"f{i}_{j}" for i in (1, 2, 3) for j in ("spread", "prox", "dist")]
    assert names == expected
    assert all(m.jnt_type[j] == mujoco.mjtJoint.mjJNT_HINGE and m.jnt_limited[j] for j in range(m.njnt))
    for s in ("palm", "tip1", "tip2", "tip3"):
        assert m.site(s).id >= 0
    assert np.all(m.body_mass[1:] > 0) and np.all(m.body_inertia[1:] > 0)


def test_default_path_is_the_repository_model():
    # one copy: models/ ships in the wheel as graspsim/data/models (tests/test_install.py)
    assert default_model_path() == REPO_MODEL.resolve()
    assert not (REPO_MODEL.parents[1] / "graspsim" / "robot" / "data").exists()


def test_hand_conventions_at_home():
    m = compile_spec(load_spec())
    d = home(m)
    palm = m.site("palm").id
    R, p = d.site_xmat[palm].reshape(3, 3), d.site_xpos[palm]
    local = {i: R.T @ (d.site_xpos[m.site(f"tip{i}").id] - p) for i in (1, 2, 3)}
    bases = {i: R.T @ (d.xpos[m.body(f"f{i}_base").id] - p) for i in (1, 2, 3)}
    assert bases[1][0] > 0.03 and bases[2][0] < -0.03 and bases[3][0] < -0.03  # thumb at palm +x
    assert bases[2][1] > 0 > bases[3][1]
    assert all(v[2] > 0.05 for v in local.values())  # fingers reach out along palm +z
    # tip sites at the centres of the tip spheres
    for i in (1, 2, 3):
        assert np.allclose(d.site_xpos[m.site(f"tip{i}").id], d.geom_xpos[m.geom(f"tip{i}_geom").id])


def test_torque_limits_are_read_from_the_model():
    fingers = read_fingers(compile_spec(load_spec()))
    for f in fingers:
        assert np.array_equal(f.torque_low, -np.ones(3)) and np.array_equal(f.torque_high, np.ones(3))
        assert 0.008 <= f.tip_radius <= 0.010
    spec = load_spec()
    spec.actuator("f2_prox").forcerange = [-2.5, 3.0]
    f2 = read_fingers(compile_spec(spec))[1]
    assert f2.torque_low[1] == -2.5 and f2.torque_high[1] == 3.0 and f2.torque_high[0] == 1.0


def test_missing_actuator_is_an_error():
    spec = load_spec()
    spec.delete(spec.actuator("f3_dist"))
    with pytest.raises(RobotError, match="f3_dist"):
        read_fingers(compile_spec(spec))


def test_missing_file_is_an_error(tmp_path):
    with pytest.raises(RobotError, match="not found"):
        load_spec(tmp_path / "nope.xml")


def test_object_is_placed_at_its_pose():
    box = trimesh.creation.box((0.08, 0.06, 0.1))
    box.apply_translation([0.01, 0.02, 0.03])
    quat = np.array([np.cos(0.4), 0.3 * np.sin(0.4), 0.0, np.sqrt(0.91) * np.sin(0.4)])
    pos = np.array([0.7, 0.05, 0.5])
    spec = load_spec()
    add_object(spec, box, (pos, quat))
    m = compile_spec(spec)
    d = mujoco.MjData(m)
    mujoco.mj_kinematics(m, d)
    g = m.geom("object").id
    mesh = m.geom_dataid[g]
    v = m.mesh_vert[m.mesh_vertadr[mesh] : m.mesh_vertadr[mesh] + m.mesh_vertnum[mesh]]
    world = d.geom_xpos[g] + v @ d.geom_xmat[g].reshape(3, 3).T
    expected = box.vertices @ quat_to_matrix(quat).T + pos
    assert np.abs(np.sort(world, 0) - np.sort(expected, 0)).max() < 1e-6
    assert m.geom_conaffinity[g] & m.geom_contype[m.geom("tip1_geom").id]
