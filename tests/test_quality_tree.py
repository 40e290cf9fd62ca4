"""The box hierarchy (vectorised build) and the map's box-level certification, against plain routes."""

import numpy as np
import trimesh

import graspsim as g
from graspsim.measure.gauge import GaugeSolver
from graspsim.measure.quality import disturbances_t, prepare, wrench_tree
from graspsim.measure.resistibility import corner_gauges
from graspsim.measure.tree import WrenchTree
from grasps import random_contacts


def test_tree_partitions_the_points_and_boxes_hold_them():
    rng = np.random.default_rng(0)
    for K, leaf in ((1, 16), (17, 16), (5000, 16), (4099, 8), (3000, 64)):
        D = rng.normal(size=(K, 6)) * [1, 2, 3, 0.01, 0.02, 0.0]  # one flat axis
        t = WrenchTree.build(D, leaf)
        assert np.array_equal(np.sort(t.order), np.arange(K))
        sizes = np.diff(t.starts)
        assert sizes.min() >= 1 and sizes.max() <= leaf
        assert np.array_equal(t.leaf_of[t.order], np.repeat(np.arange(len(sizes)), sizes))
        lo, hi = t.centers - t.halves, t.centers + t.halves
        d = D[t.order]
        own = np.repeat(np.arange(len(sizes)), sizes)
        span = np.abs(D).max() * 1e-15
        assert np.all(d >= lo[own] - span) and np.all(d <= hi[own] + span)
        # the leaf boxes are tight: each bound is attained by a point of the leaf
        assert np.allclose(np.minimum.reduceat(d, t.starts[:-1]), lo, atol=span)
        pick = rng.choice(len(sizes), size=min(5, len(sizes)), replace=False)
        got = t.points(pick)
        want = np.concatenate([t.order[t.starts[i] : t.starts[i + 1]] for i in np.sort(pick)])
        assert np.array_equal(got, want)
        mixed = rng.permutation(pick)  # in the order given
        want = np.concatenate([t.order[t.starts[i] : t.starts[i + 1]] for i in mixed])
        assert np.array_equal(t.points_ordered(mixed), want)


def test_map_with_box_certification_equals_the_plain_map_both_branches():
    rng = np.random.default_rng(21)
    mesh = trimesh.creation.torus(0.06, 0.025, major_sections=40, minor_sections=24)
    ows = g.ObjectWrenchSpace.from_mesh(mesh)
    tree = wrench_tree(ows)
    assert tree is not None
    DT = disturbances_t(ows)
    done = {True: 0, False: 0}
    for i in range(40):
        if min(done.values()) >= 2:
            break
        cs = random_contacts(mesh, rng, 3 + i % 2, mu=(0.5, 0.9))
        model = prepare(ows, cs, 4, None)
        s = GaugeSolver(model)
        fc = bool(s.full_rank and s.center()[0] > 1e-9 * model.scale)
        if done[fc] >= 2:
            continue
        plain = corner_gauges(GaugeSolver(model), DT, fc)
        boxed = corner_gauges(GaugeSolver(model), DT, fc, tree)
        assert np.array_equal(np.isinf(plain), np.isinf(boxed))
        fin = np.isfinite(plain)
        assert np.all(np.abs(plain[fin] - boxed[fin]) <= 1e-9 * np.abs(plain[fin]))
        if fc:
            q = g.grasp_quality(ows, cs, 4)
            assert abs(np.min(1.0 / boxed) - q.value) <= 1e-9 * q.value
        done[fc] += 1
    assert min(done.values()) >= 2, done


def test_facet_scan_raises_to_the_best_value_of_the_leaves_of_highest_box_bound():
    # positive._raise_by_facet looks at the `first` given leaves of highest box bound: it must raise
    # to a value attained at one of their points (a valid lower bound), their best one, and the
    # box bounds must hold every point's value
    from graspsim.measure.positive import _Policy, _raise_by_facet

    rng = np.random.default_rng(8)
    for K in (300, 5000, 20000):
        D = rng.normal(size=(K, 6)) * [1, 1, 1, 0.05, 0.05, 0.05]
        DT = np.ascontiguousarray(D.T)
        tree = WrenchTree.build(D)
        L = len(tree.starts) - 1
        for trial in range(20):
            t = rng.normal(size=6)
            tb_all = _Policy(t, np.zeros((1, 6))).leaf_bounds(tree)[0]
            vals_all = t @ DT
            for leaf in range(L):
                pts = tree.points(np.array([leaf]))
                assert vals_all[pts].max() <= tb_all[leaf] + 1e-12 * abs(tb_all[leaf])
            n = int(rng.integers(1, L + 1)) if trial % 2 else L
            leaves = np.sort(rng.choice(L, size=n, replace=False))
            got = {}

            def raise_low(v, k):
                got["v"], got["k"] = v, k

            _raise_by_facet(t, tb_all[leaves], leaves, tree, DT, raise_low, first=8)
            top = leaves[np.argsort(-tb_all[leaves], kind="stable")[:8]]
            pts = tree.points(top)
            assert got["k"] in set(pts.tolist())
            assert got["v"] == (t @ np.take(DT, pts, axis=1)).max()  # (the same product, C-ordered)
            assert abs(got["v"] - t @ DT[:, got["k"]]) <= 1e-14 * abs(got["v"])
            best = vals_all[tree.points(leaves)].max()
            assert got["v"] <= best + 1e-14 * abs(best)  # (rounding of another product apart)


def _force_closure(mesh, ows, rng, fingers, mu, edges=8, tries=400):
    """Seeded force-closure grasps on ``mesh`` (``fingers(i)`` contacts at try i): (model, y0)."""
    for i in range(tries):
        model = prepare(ows, random_contacts(mesh, rng, fingers(i), mu=mu), edges, None)
        s = GaugeSolver(model)
        margin, y0 = s.center() if s.full_rank else (0.0, None)
        if margin > 1e-9 * model.scale:
            yield model, y0


def test_per_point_phase_in_blocks_gives_the_same_gauge_and_spot(monkeypatch):
    # the per-point phase bounds its points a block of positive._BLOCK at a time (big objects);
    # small blocks (many of them per product) must give exactly what one product gives, and the
    # brute-force largest gauge
    import graspsim.measure.positive as pos

    rng = np.random.default_rng(12)
    # the blocked products themselves: one product's numbers, column for column (to the last bits a
    # BLAS kernel rounds differently at a block's end)
    W, X = rng.normal(size=(28, 12)), rng.normal(size=(12, 1000))
    whole = (pos._first_and_rest(W, X), pos._rows_max(W, X))
    monkeypatch.setattr(pos, "_BLOCK", 37)
    for got, want in zip((*pos._first_and_rest(W, X), pos._rows_max(W, X)), (*whole[0], whole[1])):
        np.testing.assert_allclose(got, want, rtol=0, atol=1e-13)
    monkeypatch.undo()
    mesh = trimesh.creation.torus(0.06, 0.025, major_sections=60, minor_sections=30)
    ows = g.ObjectWrenchSpace.from_mesh(mesh)
    DT, tree = disturbances_t(ows), wrench_tree(ows)
    seen = 0
    for model, y0 in _force_closure(mesh, ows, rng, lambda i: 3, mu=(0.5, 0.9)):
        one = pos.max_gauge(GaugeSolver(model), DT, y0, tree)
        monkeypatch.setattr(pos, "_BLOCK", 37)
        blocks = pos.max_gauge(GaugeSolver(model), DT, y0, tree)
        monkeypatch.undo()
        assert blocks == one
        brute = corner_gauges(GaugeSolver(model), DT, True)
        assert abs(one[0] - brute.max()) <= 1e-9 * brute.max()
        seen += 1
        if seen == 4:
            break
    assert seen == 4


def test_float32_leaf_bounds_never_fall_below_float64_and_stay_tight():
    # the positive branch's leaf bounds run in float32 with a rounding bound: every upper bound is at
    # least the float64 one (exact products would be no higher), and within 1e-5 of the rows' scale;
    # rows or boxes too large for float32 keep float64
    from graspsim.measure import positive

    rng = np.random.default_rng(31)
    for mesh in (trimesh.creation.torus(0.06, 0.025, major_sections=40, minor_sections=24),
                 trimesh.creation.icosphere(3, 0.05)):
        ows = g.ObjectWrenchSpace.from_mesh(mesh)
        tree = wrench_tree(ows)
        X = positive._boxes(tree)
        assert positive._boxes32(tree) is not None
        for trial in range(40):
            Q = rng.normal(size=(int(rng.integers(2, 120)), 6)) * 10.0 ** rng.uniform(-8, 8)
            W = np.hstack([Q, np.abs(Q)])
            leaves = None if trial % 2 else np.sort(rng.choice(X.shape[1], size=50, replace=False))
            Xl = X if leaves is None else X[:, leaves]
            P = W @ Xl
            head, rest = positive._box_bounds(W, tree, leaves, first=True)
            scale = np.abs(Q).sum(axis=1).max() * (np.abs(Xl[:6]) + Xl[6:]).max(axis=0)
            assert np.all(head >= P[0]) and np.all(rest >= P[1:].max(axis=0))
            assert np.all(head - P[0] <= 1e-5 * scale) and np.all(rest - P[1:].max(axis=0) <= 1e-5 * scale)
            _, top = positive._box_bounds(W, tree, leaves, first=False)
            assert np.all(top >= P.max(axis=0)) and np.all(top - P.max(axis=0) <= 1e-5 * scale)
        big = np.hstack([Q, np.abs(Q)]) * 1e20  # beyond float32's safe range: the float64 route, bit for bit
        _, top = positive._box_bounds(big, tree, None, first=False)
        assert np.array_equal(top, (big @ X).max(axis=0))


def test_owners_are_the_policies_of_the_least_leaf_bounds():
    # each leaf's owner: the policy whose bound on it is the least, the earlier on ties (y0: -1),
    # over rounds that bound all leaves or some of them
    import graspsim.measure.positive as pos

    rng = np.random.default_rng(3)
    L = 200
    rounds = [(-1, None, rng.uniform(1, 2, L))]
    for P in range(12):
        leaves = None if P % 3 == 0 else np.sort(rng.choice(L, size=int(rng.integers(1, L)), replace=False))
        n = L if leaves is None else leaves.size
        new = np.round(rng.uniform(0.5, 2.5, n), 1)  # ties
        rounds.append((P, leaves, new))
    owner = pos._owners(rounds)
    best = rounds[0][2].copy()
    want = np.full(L, -1)
    for P, leaves, new in rounds[1:]:
        for j, leaf in enumerate(range(L) if leaves is None else leaves):
            if new[j] < best[leaf]:
                best[leaf], want[leaf] = new[j], P
    assert np.array_equal(owner, want)
    assert (want >= 0).any() and (want == -1).any()


def test_lazy_per_point_phase_bounds_each_point_by_its_leaf_owner_and_gives_the_largest_gauge(monkeypatch):
    # a leaf phase that stops early with many points left: each point starts from the bracket of
    # the policy that bounds its leaf best (one product per policy, float32 with its rounding bound),
    # the other leaf policies reach only the highest open points; the result must be the brute-force
    # largest gauge, with or without the lazy route, and each point's first bound at least its
    # owner's float64 bracket and within a few float32 units of it
    import graspsim.measure.positive as pos

    rng = np.random.default_rng(8)
    mesh = trimesh.creation.torus(0.06, 0.025, major_sections=60, minor_sections=30)
    ows = g.ObjectWrenchSpace.from_mesh(mesh)
    DT, tree = disturbances_t(ows), wrench_tree(ows)
    seen = {"lazy": 0, "refined": 0}
    real_owner_bounds, real_refine = pos._owner_bounds, pos._refine

    def owner_bounds(live, owner, tree_, policies, Q0, Da, alive, raise_low):
        upper = real_owner_bounds(live, owner, tree_, policies, Q0, Da, alive, raise_low)
        n = int(np.diff(tree_.starts)[live].sum())
        own = owner[tree_.leaf_of[alive[:n]]]
        assert np.array_equal(np.sort(alive[:n]), np.sort(tree_.points(live)))
        scale = np.abs(Da).max(axis=0)
        for o in np.unique(own):
            cols = np.flatnonzero(own == o)
            W = Q0 if o < 0 else policies[o].tQ
            want = (Q0 @ Da[:, cols]).max(axis=0) if o < 0 else policies[o].bracket(Da[:, cols])[1]
            # float32 products raised by their rounding bound: never below the float64 bracket,
            # and within a few float32 units of it
            slack = np.abs(W).sum(axis=1).max() * scale[cols]
            assert np.all(upper[cols] >= want)
            assert np.all(upper[cols] - want <= 2e-5 * slack)
        seen["lazy"] += 1
        return upper

    def refine(X, R0, P):
        seen["refined"] += 1
        return real_refine(X, R0, P)

    checked = 0
    for model, y0 in _force_closure(mesh, ows, rng, lambda i: 5 + i % 2, mu=(0.4, 0.9)):
        plain = pos.max_gauge(GaugeSolver(model), DT, y0, tree)
        monkeypatch.setattr(pos, "_owner_bounds", owner_bounds)
        monkeypatch.setattr(pos, "_refine", refine)
        monkeypatch.setattr(pos, "_POINT_PHASE", 300)  # the leaf phase ends early, with more points left
        monkeypatch.setattr(pos, "_LEAF_PATIENCE", 1)
        lazy = pos.max_gauge(GaugeSolver(model), DT, y0, tree)
        monkeypatch.setattr(pos, "_F32_MAX", 0.0)  # every product in float64 (rows or points too large)
        lazy64 = pos.max_gauge(GaugeSolver(model), DT, y0, tree)
        monkeypatch.undo()
        brute = corner_gauges(GaugeSolver(model), DT, True).max()
        for got in (plain, lazy, lazy64):
            assert abs(got[0] - brute) <= 1e-9 * brute
        checked += 1
        if checked == 5:
            break
    assert checked == 5 and seen["lazy"] >= 3 and seen["refined"] >= 3


def test_leaf_phase_solves_no_lp_at_a_leaf_whose_points_cannot_beat_the_best(monkeypatch):
    # the leaf phase bounds the points of the leaf of highest box bound (by y0 and every policy) and
    # solves an LP at the best of them only where that bound beats the best lower bound; a leaf whose
    # points cannot is done without one. So each leaf-phase LP's point had a bound above every gamma
    # solved before it; the result is still the brute-force largest gauge
    import graspsim.measure.positive as pos
    from graspsim.measure.tolerances import tol

    rng = np.random.default_rng(3)
    mesh = trimesh.creation.icosphere(subdivisions=3, radius=0.05)  # round: every direction nearly as weak
    ows = g.ObjectWrenchSpace.from_mesh(mesh)
    DT, tree = disturbances_t(ows), wrench_tree(ows)
    assert tree is not None
    log = []
    real_upper = pos._point_upper

    def point_upper(D, Q0, t, Q):
        ub = real_upper(D, Q0, t, Q)
        log.append(("bounds", D, ub.copy()))
        return ub

    monkeypatch.setattr(pos, "_point_upper", point_upper)
    monkeypatch.setattr(pos, "_POINT_PHASE", 200)  # a longer leaf phase on this small object
    checked = leaf_lps = 0
    for model, y0 in _force_closure(mesh, ows, rng, lambda i: 4, mu=(0.4, 0.9)):
        solver = GaugeSolver(model)
        real_solve = solver.solve

        def solve(d, strict=True, start=None, real_solve=real_solve):
            out = real_solve(d, strict, start)
            log.append(("lp", d.copy(), out.gamma))
            return out

        solver.solve = solve
        log.clear()
        gamma, k = pos.max_gauge(solver, DT, y0, tree)
        best = -np.inf
        for prev, (kind, *entry) in zip([None] + log[:-1], log):
            if kind != "lp":
                continue
            d, gam = entry
            # a leaf-phase LP: right after the bounds of a leaf's points, at one of them (the first LP
            # of the per-point phase may follow a leaf that was done without one)
            j = np.flatnonzero((prev[1] == d[:, None]).all(axis=0)) if prev and prev[0] == "bounds" else []
            if len(j):
                assert prev[2][j].max() > best * (1.0 + tol.prune)
                leaf_lps += 1
            best = max(best, gam)
        brute = corner_gauges(GaugeSolver(model), DT, True).max()
        assert abs(gamma - brute) <= 1e-9 * brute
        checked += 1
        if checked == 6:
            break
    assert checked == 6 and leaf_lps >= 6
