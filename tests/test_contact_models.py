"""Contact and disturbance models beyond the paper: soft fingers and loads (docs/measure.md).

Each model is checked against the literal LP route extended the same way (one HiGHS LP per
OWS point over the primitive wrenches), on seeded grasps of both branches, at 1e-9.
"""

import numpy as np
import pytest
import trimesh

import graspsim as g
from graspsim import errors
from graspsim.measure.forces import force_model
from grasps import SQUARE, U_SHAPE, meshes, random_contacts, random_polygon_contacts

REL = 1e-9


def close(a, b, rel=REL):
    return abs(a - b) <= rel * max(abs(a), abs(b), 1e-12)


def box_ows():
    return g.ObjectWrenchSpace.from_mesh(trimesh.creation.box((0.1, 0.06, 0.04)))


def antipodal(torsion, mu=0.5):
    return [g.Contact([0.05, 0.0, 0.0], [1, 0, 0], mu, 1.0, torsion=torsion),
            g.Contact([-0.05, 0.0, 0.0], [-1, 0, 0], mu, 1.0, torsion=torsion)]


# ------------------------------------------------------------ soft fingers
@pytest.mark.parametrize("mu", [0.5, 0.0])
def test_antipodal_soft_fingers_are_force_closure_point_contacts_are_not(mu):
    ows = box_ows()
    hard, soft = antipodal(0.0, mu), antipodal(0.004, mu)
    assert not g.is_force_closure(ows, hard)
    assert g.grasp_quality(ows, hard).value <= 0
    q, r = g.grasp_quality(ows, soft), g.reference_quality(ows, soft)
    if mu > 0:
        assert g.is_force_closure(ows, soft)
        assert q.force_closure and q.value > 0
    else:  # no friction: torsion alone cannot resist a sideways push
        assert not g.is_force_closure(ows, soft) and q.value <= 0
    assert close(q.value, r.value)


def test_soft_finger_force_set_is_the_hull_of_edges_and_torsion_generators():
    # every primitive (edge or torsion generator, at full force) satisfies the facet rows, and
    # each row is tight at some primitive: the rows are that hull's cone, capped
    rng = np.random.default_rng(4)
    for _ in range(20):
        n = rng.normal(size=3)
        c = g.Contact(rng.normal(size=3) * 0.05, n, float(rng.choice([0.0, rng.uniform(0.1, 1.0)])),
                      float(rng.uniform(0.5, 2.0)), torsion=float(rng.uniform(1e-3, 0.02)))
        s = int(rng.integers(3, 10))
        m = force_model([c], np.zeros(3), s)
        X = np.linalg.lstsq(m.G, m.primitives[0].T, rcond=None)[0]  # G is square and invertible here
        lhs = m.A @ X - m.b[:, None]
        assert lhs.max() <= 1e-12
        assert np.all(np.abs(lhs).min(axis=1) <= 1e-12)
        assert len(m.primitives[0]) == (s if c.friction > 0 else 1) + 2


def soft_cases(count, seed):
    rng = np.random.default_rng(seed)
    ms = list(meshes().items())
    for i in range(count):
        name, mesh = ms[i % len(ms)]
        cs = random_contacts(mesh, rng, int(rng.integers(2, 6)))
        cs = [c.replace(torsion=float(rng.uniform(0.0, 0.01)) if rng.random() < 0.7 else 0.0,
                        friction=c.friction if rng.random() < 0.85 else 0.0) for c in cs]
        yield name, mesh, cs, int(rng.integers(3, 10))


def test_soft_fingers_fast_equals_literal_route_both_branches():
    seen = set()
    for name, mesh, cs, s in soft_cases(60, seed=3):
        ows = g.ObjectWrenchSpace.from_mesh(mesh)
        q, r = g.grasp_quality(ows, cs, s), g.reference_quality(ows, cs, s)
        assert q.force_closure == r.force_closure == g.is_force_closure(ows, cs, s), name
        assert close(q.value, r.value), (name, q.value, r.value)
        seen.add(q.force_closure)
    assert seen == {True, False}


def test_torsion_zero_is_exactly_the_point_contact():
    for name, mesh, cs, s in soft_cases(12, seed=8):
        ows = g.ObjectWrenchSpace.from_mesh(mesh)
        hard = [c.replace(torsion=0.0) for c in cs]
        plain = [g.Contact(c.point, c.normal, c.friction, c.max_force) for c in cs]
        a, b = g.grasp_quality(ows, hard, s), g.grasp_quality(ows, plain, s)
        assert a.value == b.value and a.force_closure == b.force_closure


def test_torsion_raises_m_and_is_checked():
    ows = box_ows()
    three = [g.Contact([0.05, 0.0, 0.0], [1, 0, 0], 0.3, 1.0), g.Contact([-0.05, 0.01, 0.0], [-1, 0, 0], 0.3, 1.0),
             g.Contact([-0.05, -0.01, 0.0], [-1, 0, 0], 0.3, 1.0)]
    base = g.grasp_quality(ows, three).value
    more = g.grasp_quality(ows, [c.replace(torsion=0.01) for c in three]).value
    assert more >= base - 1e-12
    with pytest.raises(errors.InvalidFrictionError, match="torsion"):
        g.Contact([0.0, 0.0, 0.0], [1, 0, 0], torsion=-0.01)
    with pytest.raises(errors.InvalidFrictionError, match="2D"):
        g.Contact([0.0, 0.0], [1, 0], torsion=0.01)
    with pytest.raises(errors.InvalidTypeError):
        g.Contact([0.0, 0.0, 0.0], [1, 0, 0], torsion="big")


# ------------------------------------------------------------ loads
def random_load(rng, dim, force=3.0, torque=0.03):
    k = 2 if dim == 2 else 3
    t = 1 if dim == 2 else 3
    return np.concatenate([rng.normal(size=k) * rng.uniform(0, force), rng.normal(size=t) * rng.uniform(0, torque)])


def test_loaded_fast_equals_literal_route_3d_both_branches_and_sets():
    rng = np.random.default_rng(7)
    ms = list(meshes().items())
    seen = set()
    for i in range(48):
        name, mesh = ms[i % 4]
        ows = g.ObjectWrenchSpace.from_mesh(mesh)
        cs = random_contacts(mesh, rng, int(rng.integers(3, 6)), force=(2.0, 10.0))
        if i % 3 == 0:
            cs = [c.replace(torsion=0.005) for c in cs]
        s = int(rng.integers(3, 9))
        w = random_load(rng, 3)
        neg = "full" if i % 6 == 5 else "w1"
        q = g.grasp_quality(ows, cs, s, load=w, negative=neg)
        r = g.reference_quality(ows, cs, s, load=w, negative=neg)
        assert close(q.value, r.value), (i, name, q.value, r.value)
        assert q.force_closure == g.is_force_closure(ows, cs, s)
        seen.add((q.value > 0, q.force_closure))
    assert {(True, True), (False, True), (False, False)} <= seen


def test_loaded_fast_equals_literal_route_2d():
    rng = np.random.default_rng(9)
    signs = set()
    for i in range(30):
        xy = U_SHAPE if i % 2 else SQUARE
        ows = g.ObjectWrenchSpace.from_polygon(xy)
        cs = random_polygon_contacts(xy, rng, int(rng.integers(2, 5)))
        w = random_load(rng, 2, force=1.0, torque=0.01)
        q, r = g.grasp_quality(ows, cs, load=w), g.reference_quality(ows, cs, load=w)
        assert close(q.value, r.value), (q.value, r.value)
        signs.add(q.value > 0)
    assert signs == {True, False}


def test_zero_load_is_exactly_todays_measure():
    rng = np.random.default_rng(2)
    ms = list(meshes().items())
    for i in range(12):
        name, mesh = ms[i % 4]
        ows = g.ObjectWrenchSpace.from_mesh(mesh)
        cs = random_contacts(mesh, rng, int(rng.integers(2, 5)))
        a = g.grasp_quality(ows, cs)
        for load in (None, np.zeros(6), [0.0] * 6):
            b = g.grasp_quality(ows, cs, load=load)
            assert a.value == b.value and a.force_closure == b.force_closure


def test_load_m_does_not_depend_on_the_torque_origin_and_scales_with_the_forces():
    rng = np.random.default_rng(5)
    ms = list(meshes().items())
    signs = set()
    for i in range(16):
        name, mesh = ms[i % 4]
        ows = g.ObjectWrenchSpace.from_mesh(mesh)
        # through replace() both times: the same (re-normalised) normals, so the same pyramids
        raw = random_contacts(mesh, rng, int(rng.integers(3, 6)), force=(2.0, 10.0))
        cs = [c.replace() for c in raw]
        w = random_load(rng, 3)
        o2 = rng.normal(size=3) * 0.2
        moved = ows.with_origin(o2)
        # the same load about the new origin: torque + (o - o') x f
        w2 = np.concatenate([w[:3], w[3:] + np.cross(ows.origin - o2, w[:3])])
        a, b = g.grasp_quality(ows, cs, load=w), g.grasp_quality(moved, cs, load=w2)
        assert close(a.value, b.value, 1e-8), (a.value, b.value)
        k = 3.0
        c = g.grasp_quality(ows, [x.replace(max_force=k * x.max_force) for x in raw], load=k * w)
        assert close(c.value, k * a.value, 1e-8)
        signs.add(a.value > 0)
    assert signs == {True, False}


def test_load_value_is_continuous_through_zero_as_the_load_grows():
    # three fingers holding a box from below and the sides; gravity grows until they cannot hold it
    ows = box_ows()
    cs = [g.Contact([0.0, 0.0, -0.02], [0, 0, -1], 0.5, 2.0), g.Contact([0.05, 0.0, 0.0], [1, 0, 0], 0.5, 2.0),
          g.Contact([-0.05, 0.0, 0.0], [-1, 0, 0], 0.5, 2.0)]
    ms = np.linspace(0.0, 0.6, 61)
    vals = np.array([g.grasp_quality(ows, cs, load=g.gravity_wrench(m, ows.origin, ows.origin)).value for m in ms])
    assert vals[0] == g.grasp_quality(ows, cs).value
    assert (vals > 0).any() and (vals < 0).any()
    # beyond what the fingers can lift (bottom 2 N, each side 0.5 x 2 N along its pyramid edge
    # t1 = +z), the least help is the missing upward force, exactly
    heavy = ms * 9.81 > 4.0 + 1e-9
    assert np.allclose(vals[heavy], -(ms[heavy] * 9.81 - 4.0), rtol=1e-9, atol=1e-12)
    assert np.abs(np.diff(vals)).max() < 0.2 * np.abs(vals).max()  # no jump at the sign change
    i = int(np.flatnonzero(vals < 0)[0])
    assert abs(vals[i]) < 0.1 and abs(vals[i - 1]) < 0.1
    # the helping push is upward: pushes act along -n, so it presses on the bottom face (n = -z)
    q = g.grasp_quality(ows, cs, load=g.gravity_wrench(0.6, ows.origin, ows.origin))
    assert sum(h.force[2] for h in q.helping) > 0


def test_gravity_wrench():
    w = g.gravity_wrench(2.0, [0.1, 0.0, 0.0], [0.0, 0.0, 0.0])
    assert np.allclose(w, [0, 0, -19.62, 0.0, 0.1 * 19.62, 0.0])
    R = np.array([[1.0, 0, 0], [0, 0, -1], [0, 1, 0]])  # object x world: rotated about x
    w = g.gravity_wrench(1.0, [0.0, 0.0, 0.0], [0.0, 0.0, 0.0], rotation=R)
    assert np.allclose(w[:3], R.T @ [0, 0, -9.81])
    assert np.allclose(g.gravity_wrench(1.0, [0.0, 1.0], [0.0, 0.0]), [0, -9.81, 0])
    assert np.allclose(g.gravity_wrench(1.0, [1.0, 0.0], [0.0, 0.0]), [0, -9.81, -9.81])
    with pytest.raises(errors.InvalidInputError):
        g.gravity_wrench(-1.0, [0, 0, 0], [0, 0, 0])
    with pytest.raises(errors.InvalidInputError):
        g.grasp_quality(box_ows(), antipodal(0.0), load=[1.0, 2.0, 3.0])


def test_batch_with_a_load_equals_single_calls():
    rng = np.random.default_rng(12)
    mesh = meshes()["ellipsoid"]
    ows = g.ObjectWrenchSpace.from_mesh(mesh)
    grasps = [random_contacts(mesh, rng, int(rng.integers(3, 5)), force=(2.0, 6.0)) for _ in range(8)]
    w = random_load(rng, 3)
    many = g.grasp_quality_many(ows, grasps, load=w)
    for cs, q in zip(grasps, many):
        assert close(q.value, g.grasp_quality(ows, cs, load=w).value)


# ------------------------------------------------------------ robust M
def test_robust_m_is_at_most_m_equal_at_zero_and_names_the_worst_grasp():
    rng = np.random.default_rng(6)
    ms = list(meshes().items())
    for i in range(6):
        name, mesh = ms[i % 4]
        ows = g.ObjectWrenchSpace.from_mesh(mesh)
        cs = random_contacts(mesh, rng, int(rng.integers(3, 5)))
        m = g.grasp_quality(ows, cs).value
        r0 = g.robust_quality(ows, cs, radius=0.0)
        assert r0.value == m
        r = g.robust_quality(ows, cs, radius=0.004, directions=4)
        assert r.value <= m and r.nominal.value == m
        assert len(r.values) == 1 + 2 * 4 * len(cs) + 4 * 4
        # the reported worst grasp scores the reported value by a single call
        assert close(g.grasp_quality(ows, list(r.worst_contacts), surface_tol=np.inf).value, r.value)
        assert r.value == r.values.min()
        # the moved contacts lie on the surface, with its normal
        for c in r.worst_contacts:
            face, foot, normal, dist = ows.closest(c.point)
            assert dist <= 1e-9
        # a larger radius includes points farther away: deterministic, same set on a second call
        again = g.robust_quality(ows, cs, radius=0.004, directions=4)
        assert np.array_equal(again.values, r.values)


def test_robust_m_in_2d_and_bad_radius():
    ows = g.ObjectWrenchSpace.from_polygon(SQUARE)
    cs = [g.Contact([0.04, 0.02], [1, 0], 0.5, 1.0), g.Contact([0.0, 0.025], [-1, 0], 0.5, 1.0),
          g.Contact([0.02, 0.0], [0, -1], 0.5, 1.0)]
    r = g.robust_quality(ows, cs, radius=0.005)
    assert r.value <= g.grasp_quality(ows, cs).value
    assert len(r.values) == 1 + 2 * 2 * 3 + 4 * 2
    with pytest.raises(errors.InvalidInputError):
        g.robust_quality(ows, cs, radius=-1.0)
    with pytest.raises(errors.InvalidInputError, match="force_set"):
        g.robust_quality(ows, [cs[0].replace(force_set=[[-1.0, 0.0]])] + cs[1:], radius=0.001)


# ------------------------------------------------------------ Simox's OWS-normalised epsilon
def test_ows_epsilon_equals_the_hull_of_every_pyramid_wrench():
    from scipy.spatial import ConvexHull

    ows = box_ows()
    for mu in (0.0, 0.4):
        lam = float(np.linalg.norm(ows.vertices - ows.origin, axis=1).max())
        W = []
        for p, d in zip(ows.points, ows.directions):
            c = g.Contact(p, -d, mu, 1.0)
            W.append(force_model([c], ows.origin, 8).primitives[0])
        W = np.vstack(W)
        W[:, 3:] /= lam
        hull = ConvexHull(W)
        expect = float(np.min(-hull.equations[:, -1]))
        assert close(g.ows_epsilon(ows, mu), expect, 1e-9), (g.ows_epsilon(ows, mu), expect)
    cs = [g.Contact([0.05, 0.0, 0.0], [1, 0, 0], 0.4, 3.0), g.Contact([-0.05, 0.01, 0.0], [-1, 0, 0], 0.4, 1.0),
          g.Contact([-0.05, -0.01, 0.01], [-1, 0, 0], 0.4, 1.0)]
    e = g.epsilon_ows_normalised(ows, cs)
    assert close(e.value, g.epsilon_l1(ows, cs).value / g.ows_epsilon(ows, 0.4))
    assert e.value > 0 and g.epsilon_simox is g.epsilon_ows_normalised
    with pytest.raises(errors.InvalidInputError, match="friction"):
        g.epsilon_ows_normalised(ows, [cs[0], cs[1].replace(friction=0.2)])


def test_loaded_m_equals_the_physics_checks_lp_that_holds_the_weight():
    # graspsim.physics.torque_bound.resist (an independent LP: sum a w + rho z + offset = 0) at
    # the fatal spot of M under the weight gives M; elsewhere it is not smaller
    from graspsim.physics.check import gravity_wrench as physics_gravity
    from graspsim.measure.loads import load_about
    from graspsim.physics.torque_bound import resist

    mesh = trimesh.creation.box((0.1, 0.06, 0.04))
    ows = g.ObjectWrenchSpace.from_mesh(mesh)
    cs = [g.Contact([0.0, 0.0, -0.02], [0, 0, -1], 0.5, 3.0), g.Contact([0.05, 0.01, 0.0], [1, 0, 0], 0.5, 3.0),
          g.Contact([-0.05, -0.01, 0.005], [-1, 0, 0], 0.5, 3.0)]
    R = np.array([[1.0, 0, 0], [0, 0, -1], [0, 1, 0]]).T
    for rot in (np.eye(3), R):
        w_frame = physics_gravity(mesh, 200.0, rot)  # about the mesh frame's origin
        assert np.allclose(w_frame, g.gravity_wrench(200.0 * mesh.volume, mesh.center_mass, np.zeros(3), rotation=rot))
        q = g.grasp_quality(ows, cs, 8, load=load_about(w_frame, np.zeros(3), ows.origin))
        assert q.value > 0
        u = q.fatal.force / q.value
        assert close(resist(cs, q.fatal.point, u, edges=8, offset=w_frame), q.value, 1e-7)
        rng = np.random.default_rng(0)
        for k in rng.integers(0, len(ows), 10):
            assert resist(cs, ows.points[k], ows.directions[k], edges=8, offset=w_frame) >= q.value * (1 - 1e-7)


# ------------------------------------------------------------ torque-exact finger force sets
def _torque_case(rng, base):
    J = [rng.normal(size=(3, 3)) * 0.05 for _ in base]
    lo = [-rng.uniform(0.05, 0.2, 3) for _ in base]
    hi = [rng.uniform(0.05, 0.2, 3) for _ in base]
    # eq. 10: F_i = min_j beta_ij / |(J_i^T n_i)_j| (the binding side of each joint)
    F = []
    for j, c, l, h in zip(J, base, lo, hi):
        t = j.T @ (-c.normal)
        F.append(min((h[k] / t[k]) if t[k] > 0 else (l[k] / t[k]) for k in range(3) if t[k] != 0))
    return J, lo, hi, [c.replace(max_force=f) for c, f in zip(base, F)]


def test_torque_exact_force_set_equals_the_physics_checks_torque_bounded_lp():
    from graspsim.physics.torque_bound import resist

    ows = box_ows()
    base = [g.Contact([0.0, 0.0, -0.02], [0, 0, -1], 0.5, 1.0), g.Contact([0.05, 0.01, 0.0], [1, 0, 0], 0.5, 1.0),
            g.Contact([-0.05, -0.01, 0.005], [-1, 0, 0], 0.5, 1.0)]
    rng = np.random.default_rng(1)
    binds = 0
    for trial in range(6):
        J, lo, hi, cs = _torque_case(rng, base)
        exact = [c.replace(force_set=g.torque_force_set(c.normal, c.friction, j, l, h, edges=8, max_force=c.max_force))
                 for c, j, l, h in zip(cs, J, lo, hi)]
        q, r, m = g.grasp_quality(ows, exact), g.reference_quality(ows, exact), g.grasp_quality(ows, cs)
        assert close(q.value, r.value)
        rt = [resist(cs, p, d, edges=8, jacobians=J, torque_low=lo, torque_high=hi)
              for p, d in zip(ows.points, ows.directions)]
        assert close(q.value, min(rt), 1e-8), (q.value, min(rt))
        assert q.value <= m.value * (1 + 1e-9)
        binds += q.value < m.value * (1 - 1e-6)
    assert binds >= 2


def test_force_sets_fast_equals_literal_route_both_branches():
    rng = np.random.default_rng(13)
    ms = list(meshes().items())
    seen = set()
    for i in range(24):
        name, mesh = ms[i % 4]
        ows = g.ObjectWrenchSpace.from_mesh(mesh)
        base = random_contacts(mesh, rng, int(rng.integers(2, 5)))
        J, lo, hi, cs = _torque_case(rng, base)
        mixed = [c.replace(force_set=g.torque_force_set(c.normal, c.friction, j, l, h, max_force=c.max_force))
                 if k % 2 == 0 else c for k, (c, j, l, h) in enumerate(zip(cs, J, lo, hi))]
        q, r = g.grasp_quality(ows, mixed), g.reference_quality(ows, mixed)
        assert q.force_closure == r.force_closure
        assert close(q.value, r.value), (name, q.value, r.value)
        seen.add(q.force_closure)
    assert seen == {True, False}


def test_force_set_of_a_pyramid_is_the_point_contact():
    # the friction pyramid capped at F, given as its vertices, is today's contact
    rng = np.random.default_rng(3)
    for name, mesh, cs, s in soft_cases(8, seed=5):
        ows = g.ObjectWrenchSpace.from_mesh(mesh)
        cs = [c.replace(torsion=0.0) for c in cs]
        from graspsim.measure.forces import pyramid_edges

        sets = [c.replace(force_set=pyramid_edges(c, s)) for c in cs]
        assert close(g.grasp_quality(ows, sets, s).value, g.grasp_quality(ows, cs, s).value)
    with pytest.raises(errors.InvalidForceError):
        g.Contact([0.0, 0.0, 0.0], [1, 0, 0], force_set=[[1.0, 0.0, 0.0]])  # pulls: no normal force
    with pytest.raises(errors.InvalidForceError):
        g.Contact([0.0, 0.0, 0.0], [1, 0, 0], force_set=[[1.0, 0.0]])


def test_robot_option_torque_exact_on_the_symmetric_rook_step():
    import dataclasses
    from pathlib import Path

    from graspsim.scenario.loader import load_scenario
    from graspsim.scenario.robot_sections import read_robot
    from graspsim.sweep.robot_step import RobotStep

    assert read_robot({}, "t.toml", Path(".")).finger_force_set == "eq10"
    assert read_robot({"finger_force_set": "torque_exact"}, "t.toml", Path(".")).finger_force_set == "torque_exact"
    with pytest.raises(errors.ScenarioError, match="finger_force_set"):
        read_robot({"finger_force_set": "exact"}, "t.toml", Path("."))
    root = Path(__file__).resolve().parents[1]
    sc = load_scenario(root / "scenarios" / "paper3d_rook.toml")
    a = RobotStep(sc)
    b = RobotStep(dataclasses.replace(sc, robot=dataclasses.replace(a.robot_spec, finger_force_set="torque_exact")))
    ra, rb = a({"turn": 120.0}), b({"turn": 120.0})
    # the joint torques bind there (issue 16: about 0.91 M); elsewhere on the sweep they need not
    assert 0.85 * ra["measure"] < rb["measure"] < 0.97 * ra["measure"]
    cs = b.last_state()["contacts"]
    assert all(c.force_set is not None for c in cs)
    assert close(g.reference_quality(b.ows, cs, 8, surface_tol=np.inf).value, rb["measure"])
    r0, r1 = a({"turn": 36.0}), b({"turn": 36.0})
    assert close(r0["measure"], r1["measure"], 1e-6)


def test_soft_fingers_loads_and_force_sets_on_the_box_hierarchy_path():
    from graspsim.measure.quality import wrench_tree

    rng = np.random.default_rng(21)
    mesh = trimesh.creation.torus(0.06, 0.025, major_sections=40, minor_sections=24)
    ows = g.ObjectWrenchSpace.from_mesh(mesh)
    assert wrench_tree(ows) is not None
    kinds = set()
    for i in range(6):
        cs = random_contacts(mesh, rng, int(rng.integers(3, 5)), mu=(0.4, 0.9), force=(2.0, 6.0))
        load = None
        if i % 3 == 0:
            cs = [c.replace(torsion=0.004) for c in cs]
        elif i % 3 == 1:
            load = random_load(rng, 3, force=2.0, torque=0.02)
        else:
            J, lo, hi, cs = _torque_case(rng, cs)
            cs = [c.replace(force_set=g.torque_force_set(c.normal, c.friction, j, l, h, max_force=c.max_force))
                  for c, j, l, h in zip(cs, J, lo, hi)]
        q, r = g.grasp_quality(ows, cs, 6, load=load), g.reference_quality(ows, cs, 6, load=load)
        assert close(q.value, r.value), (i, q.value, r.value)
        kinds.add(q.value > 0)
    assert kinds == {True, False}


def test_force_sets_in_2d_fast_equals_literal_route():
    from graspsim.measure.forces import pyramid_edges

    rng = np.random.default_rng(17)
    seen = set()
    for i in range(30):
        xy = U_SHAPE if i % 2 else SQUARE
        ows = g.ObjectWrenchSpace.from_polygon(xy)
        cs = random_polygon_contacts(xy, rng, int(rng.integers(2, 5)))
        # a cut pyramid: its two edges at different lengths and the normal push between them
        cs = [c.replace(force_set=np.vstack([pyramid_edges(c, 2) * rng.uniform(0.3, 1.0, (2, 1)),
                                             -c.normal * c.max_force])) if k % 2 == 0 else c
              for k, c in enumerate(cs)]
        q, r = g.grasp_quality(ows, cs), g.reference_quality(ows, cs)
        assert close(q.value, r.value), (q.value, r.value)
        seen.add(q.force_closure)
    assert seen == {True, False}
