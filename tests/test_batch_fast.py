"""The vectorised and numpy routes of the measure core against the routes they replace.

- force models built for many grasps at once (all contacts vectorised) against the per-contact loop;
- the interior-force LP (force closure) by the numpy dual simplex, alone and vectorised over many
  grasps, against HiGHS;
- the W1 helping-force LP through its dual (numpy dual simplex with cutting planes), alone and with
  its first round vectorised over many grasps, against the primal column generation in HiGHS;
- ``grasp_quality_many`` on mixes of 2-8 fingers, degenerate grasps, 2D and 3D, against single
  calls, and a few against the literal route.
"""

import numpy as np
import pytest
import trimesh

import graspsim as g
from graspsim.measure import negative as neg
from graspsim.measure.forces import force_model, force_models
from graspsim.measure.gauge import GaugeSolver, center_bases, gauge_solvers
from graspsim.measure.lp import dual_simplex, dual_simplex_many
from graspsim.measure.quality import disturbances_t, prepare, wrench_tree
from grasps import SQUARE, U_SHAPE, meshes, random_contacts, random_polygon_contacts

REL = 1e-9


def close(a, b, scale=1.0):
    return abs(a - b) <= REL * max(abs(a), abs(b), scale)


def _cases(seed=0, count=90):
    """Seeded (ows, contacts, edges) over the small meshes: 2-8 fingers, both branches, some
    degenerate (two antipodal fingers, frictionless fingers, one finger)."""
    rng = np.random.default_rng(seed)
    out = []
    for name, mesh in meshes().items():
        ows = g.ObjectWrenchSpace.from_mesh(mesh)
        for i in range(count // 4):
            n = int(rng.integers(2, 9))
            cs = random_contacts(mesh, rng, n, mu=(0.2, 0.9))
            if i % 9 == 0:  # frictionless fingers
                cs = [c.replace(friction=0.0) for c in cs]
            elif i % 9 == 1:  # one finger
                cs = cs[:1]
            out.append((ows, cs, int(rng.choice([3, 4, 8, 16]))))
    # an antipodal pair on the box: rank deficient (no torque about the axis)
    box = meshes()["box"]
    ows = g.ObjectWrenchSpace.from_mesh(box)
    out.append((ows, [g.Contact([0.05, 0, 0], [1, 0, 0], 0.5), g.Contact([-0.05, 0, 0], [-1, 0, 0], 0.5)], 8))
    return out


def test_vectorised_force_models_equal_the_per_contact_loop():
    rng = np.random.default_rng(2)
    for ows, cs, s in _cases(1, 40):
        a = force_model(cs, ows.origin, s)
        b = force_model(cs, ows.origin, s, vectorised=False)
        for f in ("G", "A", "b", "side", "effort", "max_forces"):
            x, y = getattr(a, f), getattr(b, f)
            assert x.shape == y.shape
            assert np.allclose(x, y, rtol=0, atol=1e-15), f
        assert a.blocks == b.blocks and all(np.array_equal(p, q) for p, q in zip(a.bases, b.bases))
        assert all(np.allclose(p, q, rtol=0, atol=1e-15) for p, q in zip(a.primitives, b.primitives))
    # many grasps at once (same origin): each equal to its own model
    ows = g.ObjectWrenchSpace.from_mesh(meshes()["ellipsoid"])
    many = [random_contacts(meshes()["ellipsoid"], rng, int(rng.integers(1, 7))) for _ in range(20)]
    many[3] = [c.replace(torsion=0.01) for c in many[3]]  # not plain: the loop
    models = force_models(many, ows.origin, 8)
    for cs, m in zip(many, models):
        ref = force_model(cs, ows.origin, 8, vectorised=False)
        assert np.allclose(m.A, ref.A, atol=1e-15) and np.allclose(m.G, ref.G, atol=1e-15)
    # the grasp matrices of one shape through one stacked SVD: the solvers of single calls
    for m, sv in zip(models, gauge_solvers(models)):
        one = GaugeSolver(m)
        assert sv.rank == one.rank and sv.full_rank == one.full_rank
        assert np.allclose(sv.AGp, one.AGp, rtol=0, atol=1e-12) and np.allclose(sv.C, one.C, rtol=0, atol=1e-12)
        assert np.array_equal(sv.weights, one.weights)  # the stacked row weights are the single call's


def test_stacked_row_weights_equal_single_ones_bit_for_bit():
    # row_weights_many sums as row_weights does: equal bits, on grasp matrices of every scale, and
    # with a zero force or torque block (weights 1 there, as the single call leaves them)
    from graspsim.measure.gauge import row_weights, row_weights_many

    rng = np.random.default_rng(8)
    for dim, dw in ((2, 3), (3, 6)):
        Gs = rng.normal(size=(40, dw, 12)) * 10.0 ** rng.uniform(-9, 3, size=(40, 1, 1))
        Gs[:20, dim:] *= 10.0 ** rng.uniform(-6, 6, size=(20, 1, 1))
        Gs[3, dim:] = 0.0
        Gs[4, :dim] = 0.0
        Gs[5, :dim] = 1e-310  # t / f overflows: weights 1
        many = row_weights_many(Gs, dim)
        for G, w in zip(Gs, many):
            one = row_weights(type("M", (), {"G": G, "dim": dim, "dw": dw})())
            assert np.array_equal(w, one)
        assert (many[[3, 4, 5]] == 1.0).all() and (many[:20, dim:] != 1.0).any()
    # 2D
    for xy in (U_SHAPE, SQUARE):
        o2 = g.ObjectWrenchSpace.from_polygon(xy)
        for _ in range(10):
            cs = random_polygon_contacts(xy, rng, int(rng.integers(1, 5)))
            a, b = force_model(cs, o2.origin, 8), force_model(cs, o2.origin, 8, vectorised=False)
            assert np.allclose(a.A, b.A, atol=1e-15) and np.allclose(a.G, b.G, atol=1e-15)
            assert all(np.allclose(p, q, atol=1e-15) for p, q in zip(a.primitives, b.primitives))


def _highs_center(sv: GaugeSolver):
    sv2 = GaugeSolver(sv.model)
    sv2._center_dual = lambda start=None: None
    return sv2.center()


def test_numpy_interior_force_lp_decides_force_closure_as_highs():
    solvers, kinds = [], set()
    for ows, cs, s in _cases(3):
        sv = GaugeSolver(prepare(ows, cs, s, None, scaled=True, check=False))
        if not sv.full_rank or sv.m == 0:
            continue
        zero = 1e-9 * sv.model.scale
        margin, y0 = sv.center()
        ref, _ = _highs_center(sv)
        assert (margin > zero) == (ref > zero)
        assert abs(margin - ref) <= 1e-8 * sv.model.scale, (margin, ref)
        assert (sv.b - sv.C @ y0).min() >= margin - 1e-12 * sv.model.scale  # y0 has that slack
        kinds.add(margin > zero)
        solvers.append(sv)
    assert kinds == {True, False}
    # vectorised over the solvers of one shape: each basis confirmed alone gives the same margin
    fresh = [GaugeSolver(sv.model) for sv in solvers]
    starts = center_bases(fresh)
    assert sum(st is not None for st in starts) >= len(solvers) // 2
    for sv, f, st in zip(solvers, fresh, starts):
        assert abs(f.center(st)[0] - sv.center()[0]) <= 1e-12 * sv.model.scale


def test_interior_force_lp_from_its_crash_basis_is_the_far_box_lp():
    # the first basis near the optimum (the bound on s and independent rows of C, tightest first) is
    # dual feasible and ends where the far box's first basis ends: the same margin, in fewer pivots
    from graspsim.measure.lp import dual_simplex

    used, fewer, total = 0, 0, 0
    for ows, cs, s in _cases(5, 60):
        sv = GaugeSolver(prepare(ows, cs, s, None, scaled=True, check=False))
        if not sv.full_rank or sv.m == 0:
            continue
        total += 1
        M, h, far, eps = sv._center_rows()
        crash = sv._crash()
        if crash is None:
            continue
        assert crash[0] == len(sv.b) and len(set(crash.tolist())) == sv.m + 1
        a, b = dual_simplex(M, h, sv.m, -1.0, crash, eps, 300), dual_simplex(M, h, sv.m, -1.0, far, eps, 300)
        assert a is not None and a[0] == "optimal" and b is not None
        assert abs(a[2][-1] - b[2][-1]) <= 1e-12 * sv.model.scale
        assert abs(sv.center()[0] - b[2][-1]) <= 1e-12 * sv.model.scale
        used += 1
        pivots = [next(k for k in range(301) if dual_simplex(M, h, sv.m, -1.0, st, eps, k) is not None)
                  for st in (crash, far)]
        fewer += pivots[0] < pivots[1]
    assert total >= 20 and used >= 0.9 * total and fewer >= 0.6 * used


def test_vectorised_dual_simplex_equals_single_lps():
    rng = np.random.default_rng(4)
    B, R, n = 30, 40, 5
    M = rng.normal(size=(B, R, n))
    M[:, :, -1] = -np.abs(M[:, :, -1]) - 0.1
    h = np.abs(rng.normal(size=(B, R))) + 0.1
    # min t over rows with a box making the first basis dual feasible
    box = np.zeros((B, 2 * (n - 1) + 1, n))
    box[:, np.arange(n - 1), np.arange(n - 1)] = 1.0
    box[:, n - 1 + np.arange(n - 1), np.arange(n - 1)] = -1.0
    box[:, -1, -1] = -1.0  # t >= -1e3
    M = np.concatenate([M, box], axis=1)
    h = np.concatenate([h, np.full((B, 2 * (n - 1)), 1e3), np.full((B, 1), 1e3)], axis=1)
    start = np.tile(np.concatenate([R + np.arange(n - 1), [M.shape[1] - 1]]), (B, 1))
    eps = np.full(B, 1e-12)
    found = dual_simplex_many(M, h, n - 1, 1.0, start, eps, 200)
    act, conv = found.active, found.converged
    assert conv.sum() >= B - 2
    for b in range(B):
        one = dual_simplex(M[b], h[b], n - 1, 1.0, start[b], 1e-12, 200)
        if not conv[b] or one is None:
            continue
        again = dual_simplex(M[b], h[b], n - 1, 1.0, act[b], 1e-12, 200)
        assert one[0] == again[0] == "optimal"
        assert abs(one[2][-1] - again[2][-1]) <= 1e-10 * max(1.0, abs(one[2][-1]))


def _primal(model, DT, tree):
    keep = neg._conv_w1
    neg._conv_w1 = lambda m: False
    try:
        return neg.helping_force(model, DT, "w1", tree)
    finally:
        neg._conv_w1 = keep


@pytest.mark.parametrize("big", [False, True])
def test_dual_helping_force_equals_the_primal_column_generation(big):
    if big:  # leaf-box pricing
        mesh = trimesh.creation.torus(0.06, 0.025, major_sections=40, minor_sections=24)
        ows = g.ObjectWrenchSpace.from_mesh(mesh)
        rng = np.random.default_rng(8)
        cases = [(ows, random_contacts(mesh, rng, int(rng.integers(2, 7)), mu=(0.2, 0.9)), 8) for _ in range(30)]
    else:
        cases = _cases(5)
    models, n_nfc = [], 0
    for ows, cs, s in cases:
        model = prepare(ows, cs, s, None, scaled=True, check=False)
        sv = GaugeSolver(model)
        if sv.full_rank and sv.m > 0 and sv.center()[0] > 1e-9 * model.scale:
            continue
        DT, tree = disturbances_t(ows), wrench_tree(ows)
        if not neg._conv_w1(model):
            continue
        dual = neg._helping_dual(model, DT, tree)
        assert dual is not None
        ref = _primal(model, DT, tree)
        assert close(dual[0], ref[0], 1e-9 * model.scale), (dual[0], ref[0])
        # the distribution balances the grasp: sum rho_k d_k lies in W1 (its total is the optimum)
        assert abs(dual[2].sum() - dual[0]) <= 1e-9 * max(1.0, dual[0])
        n_nfc += 1
        models.append((ows, model))
    assert n_nfc >= 8
    # the first round vectorised over the models of one object: the same totals
    by_ows: dict = {}
    for ows, model in models:
        by_ows.setdefault(id(ows), (ows, []))[1].append(model)
    for ows, ms in by_ows.values():
        DT, tree = disturbances_t(ows), wrench_tree(ows)
        for model, st in zip(ms, neg.helping_bases(ms, DT, tree)):
            a = neg.helping_force(model, DT, "w1", tree, start=st)
            b = neg._helping_dual(model, DT, tree)
            assert close(a[0], b[0], 1e-9 * model.scale)
            if st is not None:  # the rows it hands on are the ones the dual route would build
                for x, y in zip(st.rows, neg._dual_rows(model, DT, tree)):
                    assert np.array_equal(x, y)


def test_many_builds_each_grasps_lp_rows_once(monkeypatch):
    # the interior-force rows of each grasp, and the dual route's rows of each grasp that is not
    # force closure, are built once: the vectorised first round and the confirming single LP share them
    from graspsim.measure import gauge

    built = {"center": 0, "dual": 0}
    center_rows, dual_rows = gauge.center_rows_many, neg._dual_rows_many

    def count_center(C, b):
        built["center"] += len(C)  # (stacked: one set of rows a grasp)
        return center_rows(C, b)

    def count_dual(W, DT, tree):
        built["dual"] += len(W)
        return dual_rows(W, DT, tree)

    monkeypatch.setattr(gauge, "center_rows_many", count_center)
    monkeypatch.setattr(neg, "_dual_rows_many", count_dual)
    mesh = trimesh.creation.icosphere(subdivisions=2, radius=0.05)
    ows = g.ObjectWrenchSpace.from_mesh(mesh)
    rng = np.random.default_rng(3)
    grasps = [random_contacts(mesh, rng, 3) for _ in range(30)]
    many = g.grasp_quality_many(ows, grasps)
    n_fc = sum(q.force_closure for q in many)
    assert 0 < n_fc < len(grasps)
    assert built["center"] == len(grasps)
    assert built["dual"] == len(grasps) - n_fc
    for cs, q in zip(grasps, many):
        same(q, g.grasp_quality(ows, cs))


def same(a: g.Quality, b: g.Quality) -> None:
    assert a.force_closure == b.force_closure
    assert close(a.value, b.value, 1e-12), (a.value, b.value)
    assert close(a.helping_total, b.helping_total, 1e-12)
    if a.force_closure:
        assert np.allclose(a.fatal.force, b.fatal.force, rtol=REL, atol=1e-12 * abs(a.value))


def test_many_equals_single_calls_and_the_literal_route_on_mixed_grasps():
    by_ows: dict = {}
    for ows, cs, s in _cases(7):
        by_ows.setdefault((id(ows), s), (ows, s, []))[2].append(cs)
    kinds, checked = set(), 0
    for ows, s, grasps in by_ows.values():
        many = g.grasp_quality_many(ows, grasps, s)
        for i, (cs, q) in enumerate(zip(grasps, many)):
            same(q, g.grasp_quality(ows, cs, s))
            kinds.add(q.force_closure)
            if checked < 12 and i % 3 == 0 and len(cs) <= 5:  # the literal route, a few
                ref = g.reference_quality(ows, cs, s)
                assert close(q.value, ref.value, 1e-9 * sum(c.max_force for c in cs)), (q.value, ref.value)
                checked += 1
    assert kinds == {True, False}
    # 2D: many grasps of one shape (the vectorised interior-force and helping-force rounds)
    rng = np.random.default_rng(11)
    for xy in (U_SHAPE, SQUARE):
        ows = g.ObjectWrenchSpace.from_polygon(xy)
        grasps = [random_polygon_contacts(xy, rng, 3) for _ in range(20)]
        many = g.grasp_quality_many(ows, grasps)
        assert {q.force_closure for q in many} == {True, False}
        for cs, q in zip(grasps, many):
            same(q, g.grasp_quality(ows, cs))
