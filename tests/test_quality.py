"""The measure: the 7 properties of measure.md, the fast route against the literal LP route."""

import numpy as np
import pytest
import trimesh

import graspsim as g
from graspsim import errors
from grasps import SQUARE, U_SHAPE, grasp_cases, meshes, random_contacts, random_polygon_contacts

REL = 1e-9


def close(a, b, rel=REL):
    return abs(a - b) <= rel * max(abs(a), abs(b), 1e-12)


def cube_one_against_two(shift: float = 0.0, mu: float = 0.5, pair=(-0.02, 0.02)):
    """measure.md's cube: one finger on x = -5 cm against two on x = +5 cm (1 N each)."""
    box = trimesh.creation.box((0.1, 0.1, 0.1))
    ows = g.ObjectWrenchSpace.from_mesh(box)
    cs = [
        g.Contact([-0.05, shift, 0.0], [-1, 0, 0], mu, 1.0),
        g.Contact([0.05, pair[0], 0.0], [1, 0, 0], mu, 1.0),
        g.Contact([0.05, pair[1], 0.0], [1, 0, 0], mu, 1.0),
    ]
    return ows, cs


# the single finger slides past the pair (at y = -4 and -2 cm): force closure ends at y = +1 cm
LEAVING = dict(mu=0.3, pair=(-0.04, -0.02))


# ------------------------------------------------------------ property 6 (and the base of the rest)
def test_fast_equals_literal_lp_route_on_200_seeded_3d_grasps():
    n_fc = n_not = 0
    for name, mesh, cs, s in grasp_cases(200, seed=11):
        ows = g.ObjectWrenchSpace.from_mesh(mesh)
        fast = g.grasp_quality(ows, cs, s)
        ref = g.reference_quality(ows, cs, s)
        assert fast.force_closure == ref.force_closure, (name, s)
        assert close(fast.value, ref.value), (name, len(cs), s, fast.value, ref.value)
        if fast.force_closure:
            n_fc += 1
            # the fatal spot is a minimiser of the literal per-point values
            rho = ref.extra["rho"]
            assert close(rho[fast.extra["fatal_index"]], ref.value)
        else:
            n_not += 1
            assert close(fast.helping_total, ref.helping_total)
    assert n_fc >= 20 and n_not >= 20, (n_fc, n_not)


def test_fast_equals_literal_route_in_2d_both_branches():
    rng = np.random.default_rng(5)
    seen = set()
    for i in range(60):
        xy = U_SHAPE if i % 2 else SQUARE
        ows = g.ObjectWrenchSpace.from_polygon(xy)
        cs = random_polygon_contacts(xy, rng, int(rng.integers(2, 5)))
        fast = g.grasp_quality(ows, cs)
        ref = g.reference_quality(ows, cs)
        assert fast.force_closure == ref.force_closure
        assert close(fast.value, ref.value), (fast.value, ref.value)
        seen.add(fast.force_closure)
    assert seen == {True, False}


def test_literal_minkowski_points_agree_with_primitive_generators():
    rng = np.random.default_rng(2)
    mesh = meshes()["ellipsoid"]
    ows = g.ObjectWrenchSpace.from_mesh(mesh)
    for _ in range(6):
        cs = random_contacts(mesh, rng, 3)
        a = g.reference_quality(ows, cs, 4, generators="minkowski")
        b = g.reference_quality(ows, cs, 4)
        assert close(a.value, b.value)


def test_full_negative_set_matches_its_literal_lp():
    for name, mesh, cs, s in grasp_cases(30, seed=4):
        ows = g.ObjectWrenchSpace.from_mesh(mesh)
        fast = g.grasp_quality(ows, cs, s, negative="full")
        ref = g.reference_quality(ows, cs, s, negative="full")
        assert close(fast.value, ref.value), (fast.value, ref.value)


# ------------------------------------------------------------ property 1
def test_property1_origin_invariance_both_branches():
    rng = np.random.default_rng(1)
    seen = set()
    for name, mesh, cs, s in grasp_cases(24, seed=21):
        ows = g.ObjectWrenchSpace.from_mesh(mesh)
        moved = ows.with_origin(rng.normal(size=3) * 0.2)
        a, b = g.grasp_quality(ows, cs, s), g.grasp_quality(moved, cs, s)
        assert a.force_closure == b.force_closure
        assert close(a.value, b.value, 1e-8), (a.value, b.value)
        seen.add(a.force_closure)
    assert seen == {True, False}


# ------------------------------------------------------------ property 2
@pytest.mark.parametrize("k", [0.25, 3.0])
def test_property2_scale_invariance(k):
    seen = set()
    for name, mesh, cs, s in grasp_cases(16, seed=8):
        big = mesh.copy()
        big.apply_scale(k)
        scs = [c.replace(point=c.point * k) for c in cs]
        a = g.grasp_quality(g.ObjectWrenchSpace.from_mesh(mesh), cs, s)
        b = g.grasp_quality(g.ObjectWrenchSpace.from_mesh(big), scs, s)
        assert close(a.value, b.value, 1e-8), (a.value, b.value)
        seen.add(a.force_closure)
    assert seen == {True, False}


# ------------------------------------------------------------ property 3
def test_property3_linear_in_the_forces():
    for name, mesh, cs, s in grasp_cases(16, seed=9):
        ows = g.ObjectWrenchSpace.from_mesh(mesh)
        a = g.grasp_quality(ows, cs, s)
        b = g.grasp_quality(ows, [c.replace(max_force=2.5 * c.max_force) for c in cs], s)
        assert close(b.value, 2.5 * a.value, 1e-8)


# ------------------------------------------------------------ property 4
def test_property4_positive_exactly_when_force_closure_by_an_independent_test():
    seen = set()
    for name, mesh, cs, s in grasp_cases(80, seed=13):
        ows = g.ObjectWrenchSpace.from_mesh(mesh)
        q = g.grasp_quality(ows, cs, s)
        fc = g.is_force_closure(ows, cs, s)
        assert (q.value > 0) == fc == q.force_closure
        seen.add(fc)
    assert seen == {True, False}


# ------------------------------------------------------------ property 5
def test_property5_measure_is_the_minimum_of_the_map():
    count = 0
    for name, mesh, cs, s in grasp_cases(120, seed=17):
        ows = g.ObjectWrenchSpace.from_mesh(mesh)
        q = g.grasp_quality(ows, cs, s)
        if not q.force_closure:
            continue
        r = g.resistibility(ows, cs, s)
        assert close(r.minimum, q.value)
        assert close(np.nanmin(r.vertex), q.value) and close(np.nanmin(r.face), q.value)
        count += 1
    assert count >= 8


# ------------------------------------------------------------ property 7
def _path_values(steps: int, negative="w1"):
    shifts = np.linspace(-0.03, 0.03, steps)
    out = []
    for sh in shifts:
        ows, cs = cube_one_against_two(sh, **LEAVING)
        out.append(g.grasp_quality(ows, cs, negative=negative).value)
    return np.array(out)


def test_property7_continuous_across_the_force_closure_boundary():
    coarse, fine = _path_values(16), _path_values(61)
    assert coarse[0] > 0 and coarse[-1] < 0  # the path crosses the boundary
    jump_c = np.abs(np.diff(coarse)).max()
    jump_f = np.abs(np.diff(fine)).max()
    # a continuous (Lipschitz) curve: four times finer steps, about four times smaller jumps
    assert jump_f < 0.4 * jump_c
    assert jump_f < 0.02


def test_literal_full_set_is_discontinuous_there_as_documented():
    fine = _path_values(61, negative="full")
    assert np.abs(np.diff(fine)).max() > 0.5  # the jump measure.md describes (to about -1 N)


def test_measure_md_cube_example_values():
    ows, cs = cube_one_against_two(0.0)
    q = g.grasp_quality(ows, cs)
    assert q.force_closure and 0.17 < q.value < 0.18  # physics-check.md: 0.175 N with 8 edges
    # the fatal spot is a corner of the far face, pushed along y
    assert np.allclose(np.abs(q.fatal.point), 0.05)
    assert abs(abs(q.fatal.force[1]) - q.value) < 1e-12


# ------------------------------------------------------------ the planar Fig. 8 reading
@pytest.mark.parametrize("mu, h", [(0.3, 0.04), (0.5, 0.02), (0.2, 0.1)])
def test_planar_antipodal_pair_crosses_zero_at_mu_h(mu, h):
    rect = np.array([(-0.1, 0), (0.1, 0), (0.1, h), (-0.1, h)])
    ows = g.ObjectWrenchSpace.from_polygon(rect)

    def M(offset):
        cs = [g.Contact([offset, h], [0, 1], mu, 1.0), g.Contact([0.0, 0.0], [0, -1], mu, 1.0)]
        return g.grasp_quality(ows, cs).value

    x0 = mu * h
    assert abs(M(x0)) < 1e-9
    assert M(x0 * 0.999) > 0 > M(x0 * 1.001)
    assert M(0.0) > M(0.5 * x0) > 0


# ------------------------------------------------------------ exact vs centroid OWS
def test_centroid_converges_to_exact_under_subdivision():
    mesh = trimesh.creation.box((0.1, 0.06, 0.04))
    rng = np.random.default_rng(0)
    cs = None
    while True:
        cs = random_contacts(mesh, rng, 3, mu=(0.5, 0.8))
        if g.is_force_closure(g.ObjectWrenchSpace.from_mesh(mesh), cs):
            break
    exact = g.grasp_quality(g.ObjectWrenchSpace.from_mesh(mesh), cs).value
    gaps = []
    m = mesh
    for level in range(4):
        e = g.grasp_quality(g.ObjectWrenchSpace.from_mesh(m), cs).value
        c = g.grasp_quality(g.ObjectWrenchSpace.from_mesh(m, points="centroid"), cs).value
        assert close(e, exact, 1e-8)  # the exact OWS does not depend on the triangulation
        assert c >= e - 1e-12  # fewer, inner points: never a smaller measure
        gaps.append(c - e)
        m = m.subdivide()
    assert gaps[0] > 0 and gaps[-1] < 0.35 * gaps[0] and all(np.diff(gaps) <= 1e-12)


# ------------------------------------------------------------ rank-deficient and results
def test_rank_deficient_grasps_are_valid_and_get_a_helping_force():
    box = trimesh.creation.box((0.1, 0.1, 0.1))
    ows = g.ObjectWrenchSpace.from_mesh(box)
    two = [g.Contact([-0.05, 0, 0], [-1, 0, 0], 0.5, 1.0), g.Contact([0.05, 0, 0], [1, 0, 0], 0.5, 1.0)]
    q = g.grasp_quality(ows, two)
    # antipodal: nothing resists a turn about the axis, yet 0 is on the a-GWS boundary: marginal
    assert not q.force_closure and q.value == 0.0 and not q.helping
    skew = [c.replace(friction=0.2) for c in (two[0], two[1].replace(point=[0.05, 0.03, 0.0]))]
    q2 = g.grasp_quality(ows, skew)
    assert not q2.force_closure and q2.value < 0 and q2.helping
    assert close(sum(h.magnitude for h in q2.helping), q2.helping_total)
    collinear = [g.Contact([x, 0.01, 0.05], [0, 0, 1], 0.5, 1.0) for x in (-0.03, 0.0, 0.03)]
    q3 = g.grasp_quality(ows, collinear)
    assert not q3.force_closure and q3.value < 0
    one = g.grasp_quality(ows, two[:1])
    assert one.value < q2.value < 0  # one finger needs more help than two


def test_helping_forces_are_inward_pushes_on_named_faces():
    ows, cs = cube_one_against_two(0.03, **LEAVING)
    q = g.grasp_quality(ows, cs)
    assert not q.force_closure
    for h in q.helping:
        n = ows.face_normals[h.face]
        assert np.allclose(h.force / h.magnitude, -n)
        assert abs(ows.closest(h.point)[3]) < 1e-12


def test_quality_as_dict_and_timing():
    ows, cs = cube_one_against_two(0.0)
    d = g.grasp_quality(ows, cs).as_dict()
    assert d["force_closure"] is True and d["time_ms"] > 0 and len(d["fatal"]["point"]) == 3


# ------------------------------------------------------------ bad input
def test_bad_input_errors():
    ows, cs = cube_one_against_two(0.0)
    with pytest.raises(errors.InvalidEdgesError, match=">= 3"):
        g.grasp_quality(ows, cs, edges=2)
    with pytest.raises(errors.InvalidEdgesError):
        g.grasp_quality(ows, cs, edges=4.5)
    with pytest.raises(errors.ContactOffSurfaceError, match=r"0\.02 m from the surface"):
        g.grasp_quality(ows, [cs[0].replace(point=[-0.07, 0, 0])] + cs[1:])
    with pytest.raises(errors.DimensionMismatchError):
        g.grasp_quality(ows, [g.Contact([0, 0], [0, 1])])
    with pytest.raises(errors.InvalidInputError, match="at least one"):
        g.grasp_quality(ows, [])
    with pytest.raises(errors.InvalidInputError, match="w1"):
        g.grasp_quality(ows, cs, negative="sum")
    assert g.grasp_quality(ows, [cs[0].replace(point=[-0.07, 0, 0])] + cs[1:], surface_tol=np.inf)


@pytest.mark.parametrize("n, s", [(2, 3), (3, 32), (5, 16), (4, 5)])
def test_two_to_five_contacts_three_to_32_edges(n, s):
    mesh = meshes()["ellipsoid"]
    rng = np.random.default_rng(n * 100 + s)
    ows = g.ObjectWrenchSpace.from_mesh(mesh)
    cs = random_contacts(mesh, rng, n, mu=(0.6, 0.9))
    q = g.grasp_quality(ows, cs, s)
    ref = g.reference_quality(ows, cs, s)
    assert close(q.value, ref.value)


def test_frictionless_contacts():
    # a square held by four frictionless fingers, two on each axis, offset: 2D force closure needs 4
    ows = g.ObjectWrenchSpace.from_polygon(SQUARE)
    cs = [g.Contact([0.01, 0.0], [0, -1], 0.0, 1), g.Contact([0.03, 0.04], [0, 1], 0.0, 1),
          g.Contact([0.0, 0.03], [-1, 0], 0.0, 1), g.Contact([0.04, 0.01], [1, 0], 0.0, 1)]
    q = g.grasp_quality(ows, cs)
    ref = g.reference_quality(ows, cs)
    assert q.force_closure == ref.force_closure == g.is_force_closure(ows, cs)
    assert close(q.value, ref.value)


def test_large_meshes_take_the_tree_path_and_stay_exact():
    from graspsim.measure.quality import wrench_tree

    rng = np.random.default_rng(12)
    mesh = trimesh.creation.torus(0.06, 0.025, major_sections=40, minor_sections=24)
    ows = g.ObjectWrenchSpace.from_mesh(mesh)
    assert wrench_tree(ows) is not None  # big enough for the box hierarchy
    checked = 0
    while checked < 6:
        cs = random_contacts(mesh, rng, int(rng.integers(3, 6)), mu=(0.4, 0.9))
        s = int(rng.integers(4, 17))
        q = g.grasp_quality(ows, cs, s)
        if not q.force_closure:
            continue
        ref = g.reference_quality(ows, cs, s) if checked < 2 else None
        r = g.resistibility(ows, cs, s)
        assert close(q.value, r.minimum)
        if ref is not None:
            assert close(q.value, ref.value)
        checked += 1


def test_m_is_the_same_at_every_object_scale():
    # object and contacts scaled together by k leave M and its spot unchanged (measure.md,
    # property 2); the gauge solver balances the grasp matrix's torque rows by the grasp's lever
    # arm, so a nanometre or a kilometre object keeps M to rounding (unbalanced: 1e-9 relative
    # lost at k = 1e-6 and 1e-6 at 1e-9, the SVD's small singular values)
    box = trimesh.creation.box((0.1, 0.06, 0.04))
    torus = trimesh.creation.torus(0.06, 0.025, major_sections=40, minor_sections=20)
    rng = np.random.default_rng(21)
    cases = [(box, [g.Contact([-0.05, 0, 0], [-1, 0, 0], 0.5, 1.0), g.Contact([0.05, -0.02, 0], [1, 0, 0], 0.5, 1.0),
                    g.Contact([0.05, 0.02, 0], [1, 0, 0], 0.5, 1.0)])]
    tows = g.ObjectWrenchSpace.from_mesh(torus)
    while len(cases) < 4:
        f = rng.choice(len(torus.faces), size=3, replace=False)
        cs = [g.Contact(torus.triangles[i].mean(0), torus.face_normals[i], 0.6, 1.0) for i in f]
        if g.is_force_closure(tows, cs) or len(cases) == 3:
            cases.append((torus, cs))  # the last one whatever it is (not force closure: the helping force)
    for mesh, cs in cases:
        base = g.grasp_quality(g.ObjectWrenchSpace.from_mesh(mesh), cs)
        for k in (1e-9, 1e-6, 1e-3, 1e3, 1e6, 1e9):
            ows = g.ObjectWrenchSpace.from_mesh(mesh.copy().apply_scale(k))
            q = g.grasp_quality(ows, [c.replace(point=c.point * k) for c in cs])
            assert q.force_closure == base.force_closure
            assert q.value == pytest.approx(base.value, rel=1e-12, abs=1e-12 * sum(c.max_force for c in cs)), k
