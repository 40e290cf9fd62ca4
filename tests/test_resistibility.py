import numpy as np
import pytest
import trimesh

import graspsim as g
from graspsim.measure.forces import force_model
from graspsim.measure.reference import rho_lps
from graspsim.measure.resistibility import blue_red
from grasps import U_SHAPE, grasp_cases, random_contacts, random_polygon_contacts


def _fc_cases(count, seed):
    for name, mesh, cs, s in grasp_cases(count, seed):
        ows = g.ObjectWrenchSpace.from_mesh(mesh)
        if g.is_force_closure(ows, cs, s):
            yield mesh, ows, cs, s


def test_every_corner_equals_its_literal_lp():
    n = 0
    for mesh, ows, cs, s in _fc_cases(80, seed=31):
        r = g.resistibility(ows, cs, s)
        ref = rho_lps(force_model(cs, ows.origin, s), -ows.wrenches)
        assert np.allclose(r.corner, ref, rtol=1e-9, atol=0)
        n += 1
    assert n >= 5


def test_map_on_a_large_mesh_matches_literal_lps_on_a_sample():
    mesh = trimesh.creation.icosphere(3, 0.05)
    mesh.apply_scale([1.0, 0.7, 0.5])
    ows = g.ObjectWrenchSpace.from_mesh(mesh)
    rng = np.random.default_rng(4)
    while True:
        cs = random_contacts(mesh, rng, 3, mu=(0.5, 0.9))
        if g.is_force_closure(ows, cs):
            break
    r = g.resistibility(ows, cs)
    sample = rng.choice(len(ows), 300, replace=False)
    ref = rho_lps(force_model(cs, ows.origin, 8), -ows.wrenches[sample])
    assert np.allclose(r.corner[sample], ref, rtol=1e-9)
    assert r.n_lps < len(ows) / 5  # bases certify many corners at once
    assert np.isclose(r.minimum, g.grasp_quality(ows, cs).value, rtol=1e-9)


def test_face_and_vertex_maps_are_minima_over_corners():
    mesh, ows, cs, s = next(_fc_cases(40, seed=2))
    r = g.resistibility(ows, cs, s)
    for f in range(len(mesh.faces)):
        assert r.face[f] == r.corner[ows.faces == f].min()
    for v in range(len(mesh.vertices)):
        assert r.vertex[v] == r.corner[ows.corner_vertex == v].min()
    # 1/R is convex along a face: the face minimum is below every interior point
    f = int(np.argmin(r.face))
    tri = mesh.triangles[f]
    model = force_model(cs, ows.origin, s)
    w = np.random.default_rng(0).dirichlet([1, 1, 1], size=20)
    pts = w @ tri
    u = -mesh.face_normals[f]
    z = np.hstack([np.tile(u, (20, 1)), np.cross(pts - ows.origin, u)])
    inner = rho_lps(model, -z)
    assert np.all(inner >= r.face[f] * (1 - 1e-9))


def test_planar_map_and_centroid_mode():
    rng = np.random.default_rng(8)
    ows = g.ObjectWrenchSpace.from_polygon(U_SHAPE)
    while True:
        cs = random_polygon_contacts(U_SHAPE, rng, 3)
        if g.is_force_closure(ows, cs):
            break
    r = g.resistibility(ows, cs)
    assert r.vertex.shape == (len(U_SHAPE),) and np.isclose(r.minimum, g.grasp_quality(ows, cs).value)
    cen = g.ObjectWrenchSpace.from_polygon(U_SHAPE, points="centroid")
    rc = g.resistibility(cen, cs)
    assert rc.corner.shape == (len(U_SHAPE),) and np.all(rc.face == rc.corner)


def test_not_force_closure_map_is_the_literal_one():
    box = trimesh.creation.box((0.1, 0.1, 0.1))
    ows = g.ObjectWrenchSpace.from_mesh(box)
    cs = [g.Contact([-0.05, 0, 0], [-1, 0, 0], 0.5, 1.0), g.Contact([0.05, 0, 0], [1, 0, 0], 0.5, 1.0)]
    r = g.resistibility(ows, cs)
    assert not r.force_closure and r.minimum == 0.0 and r.corner.max() > 0


def test_colours_blue_strong_red_weak():
    vals = np.array([1.0, 3.0, 2.0, np.nan])
    c = blue_red(vals)
    assert tuple(c[0, :3]) == (255, 0, 0) and tuple(c[1, :3]) == (0, 0, 255)
    assert tuple(c[3, :3]) == (128, 128, 128)
    mesh, ows, cs, s = next(_fc_cases(40, seed=2))
    r = g.resistibility(ows, cs, s)
    q = g.grasp_quality(ows, cs, s)
    faces_rgba = r.colors("face")
    assert tuple(faces_rgba[q.fatal.face, :3]) == (255, 0, 0)  # the fatal face is at the red end


def test_not_force_closure_maps_equal_the_literal_lps():
    n = 0
    for name, mesh, cs, s in grasp_cases(40, seed=41):
        ows = g.ObjectWrenchSpace.from_mesh(mesh)
        if g.is_force_closure(ows, cs, s):
            continue
        r = g.resistibility(ows, cs, s)
        ref = rho_lps(force_model(cs, ows.origin, s), -ows.wrenches)
        ref[ref < 1e-9 * sum(c.max_force for c in cs)] = 0.0
        assert np.allclose(r.corner, ref, rtol=1e-9, atol=1e-12), name
        assert r.n_lps <= len(ows)
        n += 1
    assert n >= 10


def _tree_route_case(seed, edges):
    """A force-closure grasp on a mesh big enough (>= 2000 OWS points) for the box-hierarchy route."""
    mesh = trimesh.creation.icosphere(3, 0.05)
    mesh.apply_scale([1.0, 0.7, 0.5])
    ows = g.ObjectWrenchSpace.from_mesh(mesh)
    rng = np.random.default_rng(seed)
    while True:
        cs = random_contacts(mesh, rng, 3, mu=(0.3, 0.9))
        if g.is_force_closure(ows, cs, edges):
            return ows, cs


@pytest.mark.parametrize("seed,edges", [(4, 8), (5, 32)])
def test_batched_tail_equals_the_plain_lp_loop(monkeypatch, seed, edges):
    """The vectorised dual simplex for the LP loop's tail gives the plain loop's map (1e-9), and the
    literal LPs on a sample, whether it takes over early (after the first LP) or never."""
    import sys

    mod = sys.modules["graspsim.measure.resistibility"]
    ows, cs = _tree_route_case(seed, edges)
    maps = {}
    for after in (0, mod.BATCH_BELOW, 10**9):  # never, the default, at once
        monkeypatch.setattr(mod, "BATCH_BELOW", after)
        maps[after] = g.resistibility(ows, cs, edges)
    monkeypatch.setattr(mod, "BATCH_BLOCK", 97)   # the batch in blocks: the same map
    maps["blocks"] = g.resistibility(ows, cs, edges)
    plain = maps[0]
    for after, r in maps.items():
        np.testing.assert_allclose(r.corner, plain.corner, rtol=1e-9, atol=0)
        np.testing.assert_allclose(r.vertex, plain.vertex, rtol=1e-9, atol=0)
        np.testing.assert_allclose(r.face, plain.face, rtol=1e-9, atol=0)
    assert maps[10**9].n_lps < plain.n_lps  # the batch did solve LPs
    sample = np.random.default_rng(seed).choice(len(ows), 150, replace=False)
    ref = rho_lps(force_model(cs, ows.origin, edges), -ows.wrenches[sample])
    np.testing.assert_allclose(maps[10**9].corner[sample], ref, rtol=1e-9)


def test_vectorised_dual_simplex_over_right_hand_sides_equals_single_lps():
    """Many right-hand sides at once (shared rows), from one dual-feasible start: the optimum of
    each LP, and the same as the stacked form (the rows repeated per LP) gives."""
    from graspsim.measure.gauge import GaugeSolver
    from graspsim.measure.lp import dual_simplex_many
    from graspsim.measure.quality import disturbances_t, prepare

    ows, cs = _tree_route_case(6, 8)
    solver = GaugeSolver(prepare(ows, cs, 8, None))
    solver.center()
    M = np.hstack([solver.C, -solver.b[:, None]])
    DT = disturbances_t(ows)[:, ::7]
    start = np.tile(solver._active, (DT.shape[1], 1))
    h = -(DT.T @ solver.AGp.T)
    found = dual_simplex_many(M, h, solver.m, 1.0, start)
    act, z, conv, piv = found.active, found.z, found.converged, found.pivots
    assert conv.all() and piv.max() > 0 and not found.infeasible.any()
    stacked = dual_simplex_many(np.broadcast_to(M, (len(h),) + M.shape), h, solver.m, 1.0, start)
    np.testing.assert_array_equal(stacked.converged, conv)  # (the pivots may differ by a degenerate one:
    np.testing.assert_allclose(stacked.z[:, -1], z[:, -1], rtol=1e-12)  # their residuals round apart)
    one = np.array([solver.solve(DT[:, k]).gamma for k in range(DT.shape[1])])
    np.testing.assert_allclose(z[:, -1], one, rtol=1e-9)
    # each basis it ends on is optimal: primal feasible at its direction (the duals were kept >= 0)
    Z = np.linalg.solve(M[act], (-(DT.T @ solver.AGp.T))[np.arange(len(act))[:, None], act][..., None])[..., 0]
    assert np.all(Z @ M.T + DT.T @ solver.AGp.T <= 1e-9)


@pytest.mark.parametrize("seed,fingers", [(11, 4), (12, 3), (13, 3)])
def test_batched_tail_not_force_closure_equals_the_plain_lp_loop(monkeypatch, seed, fingers):
    """Grasps that are not force closure: the vectorised dual simplex settles the tail too (a point
    whose LP it proves infeasible by a Farkas ray gets rho = 0); the map equals the plain LP loop's
    (1e-9, the zeros at the same corners) and the literal LPs on a sample, zeros and non-zeros."""
    import sys

    mod = sys.modules["graspsim.measure.resistibility"]
    mesh = trimesh.creation.icosphere(3, 0.05)
    mesh.apply_scale([1.0, 0.7, 0.5])
    ows = g.ObjectWrenchSpace.from_mesh(mesh)
    rng = np.random.default_rng(seed)
    while True:
        cs = random_contacts(mesh, rng, fingers, mu=(0.2, 0.6))
        if not g.is_force_closure(ows, cs, 8):
            r0 = g.resistibility(ows, cs, 8)
            if 50 <= np.count_nonzero(r0.corner) < len(ows) and r0.n_lps >= 5:   # some pushes resisted
                break
    maps = {}
    for after in (0, mod.BATCH_BELOW, 10**9):
        monkeypatch.setattr(mod, "BATCH_BELOW", after)
        maps[after] = g.resistibility(ows, cs, 8)
    plain = maps[0]
    assert not plain.force_closure
    for r in maps.values():
        np.testing.assert_array_equal(r.corner == 0, plain.corner == 0)
        np.testing.assert_allclose(r.corner, plain.corner, rtol=1e-9, atol=0)
    assert maps[10**9].n_lps <= plain.n_lps
    nz, z = np.flatnonzero(plain.corner > 0), np.flatnonzero(plain.corner == 0)
    sample = np.concatenate([rng.choice(nz, min(60, nz.size), replace=False), rng.choice(z, 60, replace=False)])
    ref = rho_lps(force_model(cs, ows.origin, 8), -ows.wrenches[sample])
    ref[ref < 1e-9 * sum(c.max_force for c in cs)] = 0.0
    np.testing.assert_allclose(maps[mod.BATCH_BELOW].corner[sample], ref, rtol=1e-9, atol=0)


def test_map_and_literal_route_agree_on_a_nearly_marginal_grasp():
    # four fingers, four edges on an icosphere, interior-force margin 1e-6 of the forces (M 1.4e-5
    # N): HiGHS's reported iterate is off there by up to 1e-3 relative on some points' LPs, the
    # literal route takes its final basis's own solution instead (LinearProgram.basic_solution);
    # these are points where it was off, checked against the exact map and each other
    mesh = trimesh.creation.icosphere(4, 0.05)
    ows = g.ObjectWrenchSpace.from_mesh(mesh)
    cs = [g.Contact(p, n, mu, f) for p, n, mu, f in (
        ([-0.03175741996843426, 0.005800773973060466, -0.03812380056190458],
         [-0.6306372351225831, 0.12016538012551403, -0.766718304917937], 0.5725779046915795, 1.8101950922651124),
        ([0.04312277315585726, -0.024192500955377387, 0.007109976500247245],
         [0.8632100076350008, -0.4790449925127838, 0.15932475597724563], 0.5725779046915795, 1.0628973721599586),
        ([0.019401022926941208, -0.045416347926326345, -0.007515797380411901],
         [0.3891083753978546, -0.9078655987363882, -0.15612407510138182], 0.5725779046915795, 0.624402413337837),
        ([0.033846327464838205, 0.018096495128545626, -0.03198266020953205],
         [0.6677336469840828, 0.3626478784764067, -0.6500909881869595], 0.5725779046915795, 0.9006554438878736),
    )]
    r = g.resistibility(ows, cs, 4)
    assert r.force_closure and r.minimum == pytest.approx(1.4191910937e-05, rel=1e-8)
    pts = np.array([9974, 5777, 11356, 9141, 9903, 6621, 9925])
    ref = rho_lps(force_model(cs, ows.origin, 4), -ows.wrenches[pts])
    np.testing.assert_allclose(r.corner[pts], ref, rtol=1e-9, atol=0)


def test_map_points_settled_in_a_batch_are_their_bases_own_solutions():
    # five fingers on a cylinder's flat ends: the map hands its last points to the vectorised dual
    # simplex, one of which pivoted 19 times; its updated inverse had drifted to 3e-5 relative in
    # that point's gamma (the basis itself optimal), so the batch's results are confirmed from a
    # fresh inverse (lp._confirm); these two points were off
    mesh = trimesh.creation.cylinder(0.03, 0.12, sections=128).subdivide()
    ows = g.ObjectWrenchSpace.from_mesh(mesh)
    cs = [g.Contact(p, n, mu, f) for p, n, mu, f in (
        ([0.012854380751129635, -0.022190073093668668, -0.06000000000000001],
         [0.0, 0.0, -1.0], 0.5397678596728245, 1.3335283847963715),
        ([0.00636840788766007, 0.012068366096213447, 0.05999999999999999],
         [0.0, 0.0, 1.0], 0.5397678596728245, 1.2756839338167996),
        ([-0.004137966902060192, 0.024317399731495742, -0.06],
         [-0.0, 0.0, -1.0], 0.5397678596728245, 1.5544937859130878),
        ([0.001713038424688066, 0.008319906107738811, -0.059999999999999984],
         [-0.0, 0.0, -1.0], 0.5397678596728245, 0.9757667527455777),
        ([0.013893938238289872, 0.023477614254843984, 0.05999999999999999],
         [0.0, 0.0, 1.0], 0.5397678596728245, 0.8241215307252306),
    )]
    r = g.resistibility(ows, cs, 8)
    assert r.force_closure
    pts = np.array([4498, 4489])
    ref = rho_lps(force_model(cs, ows.origin, 8), -ows.wrenches[pts])
    np.testing.assert_allclose(r.corner[pts], ref, rtol=1e-9, atol=0)


def test_map_of_a_marginal_grasp_takes_no_ray_from_a_poor_basis():
    # three fingers on a box's bottom and x faces: the interior-force margin is 0 (to 5e-17), not
    # force closure. The interior-force LP ends on a basis that, as a gauge-LP basis, is singular
    # to rounding (duals of 8e15); the dual simplex took a "Farkas ray" from it that was 0.17 away
    # from one and zeroed the map at points whose literal LP gives rho 0.57-0.83. Such a basis
    # now counts as singular (lp.MAX_CONDITION) and a ray is checked before it is used
    mesh = trimesh.creation.box((0.1, 0.06, 0.02)).subdivide().subdivide().subdivide()
    ows = g.ObjectWrenchSpace.from_mesh(mesh)
    cs = [g.Contact(p, n, mu, f) for p, n, mu, f in (
        ([0.019662714668880657, 0.028600550250368936, -0.010000000000000002],
         [-0.0, -0.0, -1.0], 0.47945177247692805, 0.7019881620164703),
        ([-0.049999999999999996, 0.008514676383094109, 0.009619187788881252],
         [-1.0, 0.0, -0.0], 0.47945177247692805, 1.017984623383255),
        ([0.05, 0.008529640018520343, -0.008271828630847985],
         [1.0, 0.0, 0.0], 0.47945177247692805, 1.5007376616784565),
    )]
    r = g.resistibility(ows, cs, 8)
    assert not r.force_closure and r.minimum == 0.0
    pts = np.array([1504, 1525, 1912])
    ref = rho_lps(force_model(cs, ows.origin, 8), -ows.wrenches[pts])
    assert ref.min() > 0.5
    np.testing.assert_allclose(r.corner[pts], ref, rtol=1e-9, atol=0)
