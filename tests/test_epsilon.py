"""The epsilon baselines: L1 (Ferrari-Canny, GraspIt!/Dex-Net) and the L-infinity ball without enumeration."""

import numpy as np
import pytest
import trimesh
from scipy.spatial import ConvexHull

import graspsim as g
from graspsim import errors
from graspsim.measure.baselines import enumerated_ball
from graspsim.measure.epsilon import _wolfe, epsilon_l1, epsilon_linf
from graspsim.measure.forces import force_model
from grasps import SQUARE, meshes, random_contacts


def unit_wrenches(ows, cs, s, lam):
    """The GraspIt! / Dex-Net L1 point set, written out plainly: unit normal force, torques / lam."""
    model = force_model(cs, ows.origin, s)
    V = np.vstack([P / F for P, F in zip(model.primitives, model.max_forces)])
    V[:, model.dim :] /= lam
    return V


def fc_grasps(mesh, ows, rng, count, n=(3, 5), s=(3, 7), limit=700):
    out = []
    while len(out) < count:
        k, e = int(rng.integers(*n)), int(rng.integers(*s))
        if (e + 1) ** k > limit:
            continue
        cs = random_contacts(mesh, rng, k, mu=(0.5, 0.9))
        if g.grasp_quality(ows, cs, e).force_closure:
            out.append((cs, e))
    return out


def test_linf_equals_the_minkowski_enumeration_to_1e9():
    rng = np.random.default_rng(4)
    checked = 0
    for name, mesh in meshes().items():
        ows = g.ObjectWrenchSpace.from_mesh(mesh)
        for cs, s in fc_grasps(mesh, ows, rng, 2):
            for lam in (None, 0.04):
                ref = enumerated_ball(ows, cs, s, torque_scale=lam)
                assert abs(g.inscribed_ball(ows, cs, s, torque_scale=lam) - ref) <= 1e-9 * ref
                e = epsilon_linf(ows, cs, s, torque_scale=lam)
                assert e.force_closure and not e.degenerate
                assert abs(e.value - ref) <= 1e-9 * ref, (name, len(cs), s, e.value, ref)
                assert e.hull_points < (s + 1) ** len(cs)
                checked += 1
        # not force closure: 0 is on the boundary of H<=, the ball is 0 (as inscribed_ball)
        cs = random_contacts(mesh, rng, 2, mu=(0.05, 0.1))
        if not g.grasp_quality(ows, cs, 4).force_closure:
            assert epsilon_linf(ows, cs, 4).value == 0.0 == g.inscribed_ball(ows, cs, 4) == enumerated_ball(ows, cs, 4)
    assert checked >= 16


def test_linf_in_2d_equals_enumeration():
    ows = g.ObjectWrenchSpace.from_polygon(SQUARE)
    cs = [g.Contact([0.02, 0.0], [0, -1], 0.4, 1.0), g.Contact([0.01, 0.04], [0, 1], 0.4, 2.0),
          g.Contact([0.0, 0.03], [-1, 0], 0.3, 1.0)]
    ref = g.inscribed_ball(ows, cs)
    assert ref > 0 and abs(epsilon_linf(ows, cs).value - ref) <= 1e-9 * ref
    # kilonewtons: both scale the forces by a power of two inside and back (M-like homogeneity)
    big = [c.replace(max_force=c.max_force * 3e3) for c in cs]
    ref = g.inscribed_ball(ows, big)
    assert abs(ref - 3e3 * g.inscribed_ball(ows, cs)) <= 1e-9 * ref
    assert abs(epsilon_linf(ows, big).value - ref) <= 1e-9 * ref
    assert abs(epsilon_l1(ows, big, forces="max").value - 3e3 * epsilon_l1(ows, cs, forces="max").value) <= 1e-9 * ref
    e_big, e = epsilon_l1(ows, big).value, epsilon_l1(ows, cs).value
    assert abs(e_big - e) <= 1e-12 * e  # unit normal forces: max_force plays no part


def test_l1_force_closure_equals_the_qhull_facets_graspit_uses():
    rng = np.random.default_rng(6)
    checked = 0
    for name, mesh in meshes().items():
        ows = g.ObjectWrenchSpace.from_mesh(mesh)
        radius = float(np.linalg.norm(ows.vertices - ows.origin, axis=1).max())
        for cs, s in fc_grasps(mesh, ows, rng, 3, n=(3, 6), s=(3, 9), limit=10**9):
            e = epsilon_l1(ows, cs, s)
            assert e.torque_scale == radius and e.force_closure and not e.degenerate
            hull = ConvexHull(unit_wrenches(ows, cs, s, radius))
            ref = float(np.min(-hull.equations[:, -1]))
            assert abs(e.value - ref) <= 1e-9 * ref
            # explicit length, and no scaling (Dex-Net's torque_scaling = 1)
            for lam, arg in ((0.03, 0.03), (1.0, None)):
                ref = float(np.min(-ConvexHull(unit_wrenches(ows, cs, s, lam)).equations[:, -1]))
                assert abs(epsilon_l1(ows, cs, s, torque_scale=arg).value - ref) <= 1e-9 * ref
            checked += 1
    assert checked >= 10


def test_l1_forces_max_scales_with_equal_finger_limits():
    ows = g.ObjectWrenchSpace.from_mesh(meshes()["box"])
    rng = np.random.default_rng(2)
    (cs, s), = fc_grasps(meshes()["box"], ows, rng, 1)
    cs3 = [c.replace(max_force=3.0) for c in cs]
    a = epsilon_l1(ows, cs3, s).value
    b = epsilon_l1(ows, cs3, s, forces="max").value
    assert abs(b - 3.0 * a) <= 1e-9 * b


def test_l1_negative_is_minus_the_distance_to_the_hull():
    rng = np.random.default_rng(8)
    seen = 0
    for name, mesh in meshes().items():
        ows = g.ObjectWrenchSpace.from_mesh(mesh)
        for _ in range(12):
            cs = random_contacts(mesh, rng, int(rng.integers(2, 4)), mu=(0.1, 0.5))
            e = epsilon_l1(ows, cs, 5)
            if e.value >= 0:
                continue
            assert not e.force_closure and not g.grasp_quality(ows, cs, 5).force_closure
            V = unit_wrenches(ows, cs, 5, e.torque_scale)
            # the support function along -x*/|x*| equals the value, and no direction is lower
            x = _wolfe(V)
            u = -x / np.linalg.norm(x)
            assert abs((V @ u).max() - e.value) <= 1e-9 * abs(e.value)
            assert abs(np.linalg.norm(x) + e.value) <= 1e-12
            U = rng.normal(size=(3000, 6))
            U /= np.linalg.norm(U, axis=1, keepdims=True)
            assert (U @ V.T).max(axis=1).min() >= e.value - 1e-12
            # the distance is reached: x* is a convex combination of the points (a QP optimum)
            assert np.all(V @ x >= x @ x - 1e-12)
            seen += 1
    assert seen >= 10


def test_degenerate_grasps_give_a_flagged_result_not_a_qhull_error():
    box = trimesh.creation.box((0.1, 0.1, 0.1))
    ows = g.ObjectWrenchSpace.from_mesh(box)
    two = [g.Contact([-0.05, 0, 0], [-1, 0, 0], 0.5, 1.0), g.Contact([0.05, 0, 0], [1, 0, 0], 0.5, 1.0)]
    e = epsilon_l1(ows, two)
    assert e.degenerate and e.value == 0.0 and not e.force_closure and e.rank == 5
    assert epsilon_linf(ows, two).value == 0.0 and epsilon_linf(ows, two).degenerate
    one = epsilon_l1(ows, two[:1])
    assert one.degenerate and one.value < 0
    frictionless = [c.replace(friction=0.0) for c in two]
    f = epsilon_l1(ows, frictionless)
    assert f.degenerate and f.rank == 1 and f.value == 0.0


def test_bad_arguments():
    ows = g.ObjectWrenchSpace.from_mesh(meshes()["box"])
    cs = [g.Contact([-0.05, 0, 0], [-1, 0, 0], 0.5, 1.0), g.Contact([0.05, 0, 0], [1, 0, 0], 0.5, 1.0)]
    with pytest.raises(errors.InvalidInputError, match="bare origin"):
        epsilon_l1(ows.origin, cs)
    assert epsilon_l1(ows.origin, cs, torque_scale=0.05).torque_scale == 0.05
    with pytest.raises(errors.InvalidInputError, match="positive length"):
        epsilon_l1(ows, cs, torque_scale=-1.0)
    with pytest.raises(errors.InvalidInputError, match="max_radius"):
        epsilon_linf(ows, cs, torque_scale="radius")
    with pytest.raises(errors.InvalidTypeError, match="boolean"):
        epsilon_l1(ows, cs, torque_scale=True)
    with pytest.raises(errors.InvalidInputError, match="forces"):
        epsilon_l1(ows, cs, forces="sum")
    with pytest.raises(errors.InvalidInputError, match="at least one contact"):
        epsilon_l1(ows, [])
    with pytest.raises(errors.InvalidEdgesError):
        epsilon_linf(ows, cs, edges=2)
