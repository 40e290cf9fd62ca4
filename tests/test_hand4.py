"""The hand as data (docs/hands.md): the four-fingered hand of models/arm_hand4.xml loads, its eq. 10
forces match the HiGHS LP, its IK reaches sampled targets, sweeps and the physics check run with it."""

from pathlib import Path

import highspy
import mujoco
import numpy as np
import pytest
import tomllib
import trimesh

from graspsim.errors import InvalidInputError, RobotError, ScenarioError
from graspsim.robot import Robot
from graspsim.robot.forces import finger_jacobian, max_contact_force
from graspsim.robot.hand import FingerSpec, HandSpec, read_hand_file
from graspsim.robot.model import FINGER_JOINTS, FINGERS, compile_spec, load_spec, read_fingers
from graspsim.scenario import load_scenario, parse_scenario
from graspsim.sweep import make_step
from graspsim.taxonomy import grasp_defaults, pinch_offsets, sample_contacts, spherical_angles

REPO = Path(__file__).resolve().parents[1]
MODEL = REPO / "models" / "arm_hand4.xml"
HAND = REPO / "models" / "arm_hand4.toml"
SCENARIO = REPO / "scenarios" / "hand4_rook.toml"


@pytest.fixture(scope="module")
def hand4():
    return Robot.load(hand=HAND)


def set_q(m, d, q):
    d.qpos[:] = q
    mujoco.mj_kinematics(m, d)
    mujoco.mj_comPos(m, d)


def random_q(m, rng, lo=0.05, hi=0.95):
    a, b = m.jnt_range[:, 0], m.jnt_range[:, 1]
    return a + (b - a) * rng.uniform(lo, hi, m.nq)


def test_the_hand_loads_with_its_limits_from_the_actuators(hand4):
    m = hand4.model
    assert m.nq == 7 + 4 * 3 and len(hand4.fingers) == 4
    for i, f in enumerate(hand4.fingers, start=1):
        assert f.number == i and f.site_name == f"tip{i}" and m.geom(f.tip_geom).name == f"tip{i}_geom"
        assert f.joint_names == tuple(f"f{i}_{j}" for j in FINGER_JOINTS)
        # torque limits are the model's actuator forceranges (spread 0.8, prox 1.2, dist 0.8 N m)
        np.testing.assert_array_equal(f.torque_high, [0.8, 1.2, 0.8])
        np.testing.assert_array_equal(f.torque_low, [-0.8, -1.2, -0.8])
        assert f.tip_radius == 0.008
    # the tip sites are the sphere centres, at home
    d = mujoco.MjData(m)
    mujoco.mj_resetDataKeyframe(m, d, m.key("home").id)
    mujoco.mj_forward(m, d)
    for f in hand4.fingers:
        np.testing.assert_allclose(d.site_xpos[f.site], d.geom_xpos[f.tip_geom], atol=1e-12)
    # an actuator's forcerange change shows up in the fingers (nothing is hard-coded)
    spec = load_spec(MODEL)
    spec.actuator("f4_prox").forcerange = [-2.0, 3.0]
    f4 = read_fingers(compile_spec(spec))[3]
    assert f4.torque_low[1] == -2.0 and f4.torque_high[1] == 3.0


def test_fingers_are_found_from_the_kinematic_tree():
    """Without a hand file the model alone gives the same fingers (sites tip1.., joints below the palm)."""
    explicit = Robot.load(hand=HAND).fingers
    found = Robot.load(MODEL).fingers
    assert [(f.site, f.joints, f.tip_geom) for f in found] == [(f.site, f.joints, f.tip_geom) for f in explicit]
    # the default hand is read the same way and keeps its historical joint order
    default = read_fingers(compile_spec(load_spec()))
    assert len(default) == len(FINGERS)
    assert [f.joint_names for f in default] == [tuple(f"f{i}_{j}" for j in FINGER_JOINTS) for i in FINGERS]
    # a hand naming other sites / joints: e.g. only two of the four fingers, one with two joints
    m = compile_spec(load_spec(MODEL))
    two = read_fingers(m, HandSpec(fingers=(FingerSpec("tip4"), FingerSpec("tip2", joints=("f2_prox", "f2_dist")))))
    assert [f.site_name for f in two] == ["tip4", "tip2"] and [len(f.joints) for f in two] == [3, 2]


def test_bad_hands_are_errors(tmp_path):
    m = compile_spec(load_spec(MODEL))
    with pytest.raises(RobotError, match="no site named 'tip9'"):
        read_fingers(m, HandSpec(fingers=(FingerSpec("tip9"),)))
    with pytest.raises(RobotError, match="belongs to fingers 1 and 2"):
        read_fingers(m, HandSpec(fingers=(FingerSpec("tip1"), FingerSpec("tip1", geom="tip1_geom",
                                                                          joints=("f1_dist",)))))
    with pytest.raises(RobotError, match="no site named 'paw'"):
        Robot.load(MODEL, hand=HandSpec(palm_site="paw"))
    bad = tmp_path / "h.toml"
    bad.write_text('model = "x.xml"\n')
    with pytest.raises(RobotError, match="model file not found"):
        read_hand_file(bad)
    bad.write_text('fingers = [{ site = "tip1", knuckle = 2 }]\n')
    with pytest.raises(RobotError, match="unknown key.*'knuckle'"):
        read_hand_file(bad)


def lp_max_force(J, n, low, high):
    """Eq. 10 solved as written by HiGHS: f (3,) free, maximise -n.f s.t. f - n (n.f) = 0, low <= J^T f <= high."""
    h = highspy.Highs()
    h.setOptionValue("output_flag", False)
    h.setOptionValue("threads", 1)  # as graspsim.measure.lp: HiGHS's shared scheduler must not change size
    inf = highspy.kHighsInf
    idx = np.arange(3, dtype=np.int32)
    for _ in range(3):
        h.addVar(-inf, inf)
    h.changeColsCost(3, idx, n.astype(float))
    rows = np.vstack([np.eye(3) - np.outer(n, n), J.T])
    for r, lo, up in zip(rows, np.concatenate([np.zeros(3), low]), np.concatenate([np.zeros(3), high])):
        h.addRow(lo, up, 3, idx, r.astype(float))
    h.run()
    assert h.getModelStatus() == highspy.HighsModelStatus.kOptimal
    return float(-n @ np.array(h.getSolution().col_value))


def test_eq10_forces_match_the_lp_on_every_finger(hand4):
    m, d = hand4.model, hand4.data
    rng = np.random.default_rng(4)
    checked = 0
    for _ in range(6):
        set_q(m, d, random_q(m, rng))
        for f in hand4.fingers:
            J = finger_jacobian(m, d, f)
            n = rng.normal(size=3)
            n /= np.linalg.norm(n)
            ff = max_contact_force(J, n, f.torque_low, f.torque_high)
            assert not ff.singular
            ref = lp_max_force(J, n, f.torque_low, f.torque_high)
            assert ff.force == pytest.approx(ref, rel=1e-7, abs=1e-9)
            # at F one joint sits at its limit, none beyond
            tau = J.T @ (-ff.force * n)
            assert np.all(tau <= f.torque_high + 1e-9) and np.all(tau >= f.torque_low - 1e-9)
            assert np.isclose(np.abs(tau / np.where(tau > 0, f.torque_high, -f.torque_low)).max(), 1.0)
            checked += 1
    assert checked == 24


def test_ik_reaches_sampled_targets(hand4):
    """Targets made by forward kinematics of random joint angles (so reachable): the IK from home
    puts all four tips on them, with the palm held at its sampled pose."""
    m, d = hand4.model, hand4.data
    rng = np.random.default_rng(7)
    q_home = hand4.q_home
    for _ in range(5):
        q = q_home + rng.uniform(-0.25, 0.25, m.nq)
        q = np.clip(q, m.jnt_range[:, 0] + 0.05, m.jnt_range[:, 1] - 0.05)
        set_q(m, d, q)
        tips = np.array([d.site_xpos[f.site] for f in hand4.fingers])
        palm = (d.site_xmat[hand4.palm_site].reshape(3, 3).copy(), d.site_xpos[hand4.palm_site].copy())
        res = hand4.ik.solve(tips, palm)
        assert res.converged, res.describe()
        assert res.residuals.shape == (4,) and np.all(res.residuals <= hand4.ik.tol)
        assert res.unreachable == ()
    # an unreachable target names its finger
    far = tips.copy()
    far[2] += [0.0, 0.0, 0.5]
    res = hand4.ik.solve(far)
    assert not res.converged and 3 in res.unreachable


def test_taxonomy_places_n_contacts():
    assert pinch_offsets(3) == (0.0, 0.012, -0.012)  # the 3-finger defaults are unchanged
    assert spherical_angles(3) == (0.0, 2 * np.pi / 3, 4 * np.pi / 3)
    np.testing.assert_allclose(pinch_offsets(4), [0.0, 0.024, 0.0, -0.024])
    np.testing.assert_allclose(spherical_angles(4), [0.0, np.pi / 2, np.pi, 1.5 * np.pi])
    assert grasp_defaults("pinch", 4)["offsets"] == pinch_offsets(4)
    box = trimesh.creation.box(extents=(0.06, 0.08, 0.06))
    rot = np.column_stack([[0, 0, 1.0], [0, 1.0, 0], [-1.0, 0, 0]])  # palm x = +z, y = +y, approach -x
    s = sample_contacts(box, [0.1, 0, 0], rot, "pinch", fingers=4, depth=0.1)
    assert [c.finger for c in s] == [1, 2, 3, 4]
    # the thumb on the top face, the three others on the bottom face, along y at +0.024, 0, -0.024
    np.testing.assert_allclose(s[0].normal, [0, 0, 1], atol=1e-12)
    for c, y in zip(s[1:], (0.024, 0.0, -0.024)):
        np.testing.assert_allclose(c.normal, [0, 0, -1], atol=1e-12)
        assert c.point[1] == pytest.approx(y)
    sph = trimesh.creation.icosphere(subdivisions=3, radius=0.03)
    s = sample_contacts(sph, [0, 0, 0.1], np.diag([1.0, -1.0, -1.0]), "spherical", fingers=4, depth=0.1)
    pts = np.array([c.point for c in s])
    assert len(s) == 4 and np.allclose(pts[:, 2], 0, atol=2e-3)
    ang = np.degrees(np.arctan2(-pts[:, 1], pts[:, 0])) % 360  # palm y = -world y
    np.testing.assert_allclose(ang, [0, 90, 180, 270], atol=1.0)
    with pytest.raises(InvalidInputError, match="offsets must be one finite number or 4"):
        sample_contacts(box, [0.1, 0, 0], rot, "pinch", fingers=4, depth=0.1, offsets=(0.0, 0.01, -0.01))


def test_the_hand4_scenario_sweeps_to_force_closure(tmp_path):
    """scenarios/hand4_rook.toml, cut to 5 steps: 4 force columns, force-closure rows, F_i as eq. 10 gives them."""
    data = tomllib.loads(SCENARIO.read_text())
    data["sweep"]["parameters"][0].update(stop=80.0, steps=5)  # beyond ~95 deg finger 4's link touches the rook
    data["object"]["mesh"] = str(REPO / "assets" / "objects" / "rook_fine.stl")
    data["robot"]["hand"] = str(HAND)
    sc = parse_scenario(data, source=tmp_path / "s.toml")
    kind, step = make_step(sc)
    assert kind == "robot" and step.fingers == (1, 2, 3, 4)
    for name in ("residual_4", "F_4", "c4_x", "c4_z", "q_f4_dist"):
        assert name in step.columns
    assert step.columns.index("F_4") == step.columns.index("F_1") + 3
    rows = [step(p) for p in sc.sweep.points()]
    assert all(r["converged"] and r["force_closure"] for r in rows), [r.get("error") for r in rows]
    for r in rows:
        assert all(r[f"F_{i}"] > 1.0 for i in (1, 2, 3, 4)) and r["measure"] > 0.5
        assert r["penetration"] < 5e-4
    # the step's F_4 is eq. 10 at the pose it reached
    last = step.last_state()
    assert len(last["contacts"]) == 4
    f4 = step.scene.fingers[3]
    J = finger_jacobian(step.scene.model, step.scene.data, f4)
    R = step.object_pose[0]
    n = R @ last["contacts"][3].normal
    assert rows[-1]["F_4"] == pytest.approx(max_contact_force(J, n, f4.torque_low, f4.torque_high).force, rel=1e-12)
    # the same grasp type with fingers 1, 2, 3 stays where it was: finger 4 moves the measure
    assert len({round(r["measure"], 6) for r in rows}) == len(rows)


def test_scenario_checks_against_the_hands_finger_count(tmp_path):
    trimesh.creation.box(extents=(0.06, 0.08, 0.06)).export(tmp_path / "box.stl")
    base = {"version": 1, "object": {"mesh": "box.stl"}, "robot": {"hand": str(HAND)}}
    three = base | {"contacts": [{"point": [0, 0, 0.03]}, {"point": [0, 0.01, -0.03]}, {"point": [0, -0.01, -0.03]}]}
    with pytest.raises(ScenarioError, match=r"the hand has 4 fingers: need exactly 4 \[\[contacts\]\] blocks"):
        make_step(parse_scenario(three, source=tmp_path / "s.toml"))
    drive5 = base | {"palm": {"position": [0.7, 0, 0.55], "approach": [1, 0, 0], "up": [0, 0, 1]},
                     "grasp": {"type": "pinch", "params": {"offsets": [0, 0, 0, 0, 0]},
                               "drive": [{"parameter": "s", "param": "offsets", "finger": 5}]},
                     "sweep": {"parameters": [{"name": "s", "values": [0.0]}]}}
    with pytest.raises(ScenarioError, match=r"finger: must be 1 \.\. 4 \(the hand has 4 fingers\), got 5"):
        make_step(parse_scenario(drive5, source=tmp_path / "s.toml"))
    with pytest.raises(ScenarioError, match=r"\[robot\] fingers\[1\]: missing required key 'site'"):
        parse_scenario(base | {"robot": {"model": str(MODEL), "fingers": [{"geom": "tip1_geom"}]},
                               "contacts": three["contacts"]}, source=tmp_path / "s.toml")


def test_the_physics_check_drives_four_fingers(tmp_path):
    """graspsim validate on the symmetric step of hand4_rook: the force controller gets the 4 fingers
    (3 joints each); the breaking push lands within 10 % of M (as it comes out: 1.02 M)."""
    from graspsim.physics.validate import validate_scenario

    data = tomllib.loads(SCENARIO.read_text())
    data["sweep"]["parameters"] = [{"name": "turn", "values": [70.0]}]
    data["object"]["mesh"] = str(REPO / "assets" / "objects" / "rook_fine.stl")
    data["robot"]["hand"] = str(HAND)
    sc = parse_scenario(data, source=tmp_path / "s.toml")
    validate_scenario(sc, tmp_path / "v")
    import csv

    (row,) = csv.DictReader((tmp_path / "v" / "validate.csv").open())
    assert row["force_closure"] == "1" and float(row["F_4"]) > 1.0 and float(row["settle_f4"]) > 0.1
    assert 0.9 <= float(row["ratio"]) <= 1.1
    from graspsim.physics.scene import hand_scene

    _, step = make_step(sc)
    p = next(iter(sc.sweep.points()))
    palm = step.palm_pose(p)
    pts, nrm, fr = step.targets(p, palm)
    res = step.scene.step(list(zip(pts, nrm)), (palm[1], palm[0]), measure=False)
    sim = hand_scene(step.scene, res.q, res.finger_forces, list(res.contacts), fr[0])
    assert len(sim.fingers) == 4 and all(len(f.dofs) == 3 for f in sim.fingers)
    assert sorted(set(sim.finger_geoms.values()) - {0}) == [1, 2, 3, 4] and len(sim.tip_geoms) == 4


def test_a_plan_with_the_four_fingered_hand(tmp_path):
    """graspsim plan searches 4 fingers' parameters; its best grasp file names the hand, and
    `graspsim run` on it gives the planner's M bit for bit."""
    from graspsim.cli import main
    from graspsim.plan import plan_grasp
    from graspsim.sweep import read_csv

    text = SCENARIO.read_text().replace('stop = 140.0, steps = 29', 'stop = 80.0, steps = 3')
    text = text.replace('"../assets/objects/rook_fine.stl"', repr(str(REPO / "assets" / "objects" / "rook_fine.stl")))
    text = text.replace('"../models/arm_hand4.toml"', repr(str(HAND)))
    (tmp_path / "s.toml").write_text(text)
    res = plan_grasp(tmp_path / "s.toml", tmp_path / "plan", evaluations=8, seed=2, top=1)
    header = (tmp_path / "plan" / "plan.csv").read_text().splitlines()[0].split(",")
    for name in ("angles_4", "level_4", "F_4", "residual_4"):
        assert name in header
    assert res.best_measure is not None and res.best_measure > 0
    best = tmp_path / "plan" / "grasp_1.toml"
    robot = tomllib.loads(best.read_text())["robot"]
    assert len(robot["fingers"]) == 4 and robot["model"].endswith("arm_hand4.xml")
    assert main(["run", str(best), "--out", str(tmp_path / "run"), "--no-progress", "--no-rrd", "--no-plots"]) == 0
    assert read_csv(tmp_path / "run" / "results.csv")["measure"][0] == res.best_measure
