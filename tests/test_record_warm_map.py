"""The recorder's warm-started map equals the plain exact map, step by step, on seeded sweeps."""

from __future__ import annotations

import numpy as np
import pytest

from graspsim import Contact, ObjectWrenchSpace, resistibility
from graspsim.objects import builtin_object
from graspsim.record import warm_map
from graspsim.record.warm_map import WarmMap

#: a pinch at the rook's shaft [m] (scenarios/grasp_rook.toml), moved up step by step
POINTS = np.array([[0.013871594, 0.000492909, 0.043439919],
                   [-0.013209239, 0.004457994, 0.043364663],
                   [-0.012874013, -0.005030481, 0.043240027]])


@pytest.fixture(scope="module")
def rook():
    return ObjectWrenchSpace.from_mesh(builtin_object("rook", "coarse"))


def grasp(ows, points, friction=0.3):
    out = []
    for p in points:
        _, foot, n, _ = ows.closest(p)
        out.append(Contact(foot, n, friction, 1.0))
    return out


def same(a, b):
    assert np.array_equal(np.isnan(a), np.isnan(b))
    ok = ~np.isnan(a)
    np.testing.assert_allclose(a[ok], b[ok], rtol=1e-9, atol=1e-12)


@pytest.mark.parametrize("seed,edges,reps_above", [(0, 8, 512), (1, 8, 0), (2, 32, 0)])
def test_warm_map_equals_the_plain_map_along_a_sweep(rook, monkeypatch, seed, edges, reps_above):
    """Every step's map (per corner, face, vertex) equals graspsim.resistibility's to 1e-9; with
    ``reps_above=0`` the representatives' step (2) runs whenever a direction lost its basis."""
    monkeypatch.setattr(warm_map, "REPS_ABOVE", reps_above)
    rng = np.random.default_rng(seed)
    warm = WarmMap()
    fc_steps = 0
    third = POINTS[2].copy()
    for k in range(6):
        third = third + rng.normal(0.0, 0.0015, 3)          # finger 3 wanders; 1 and 2 stay
        pts = np.vstack([POINTS[:2], third])
        contacts = grasp(rook, pts, friction=0.3 + 0.05 * (k % 2))
        w = warm(rook, contacts, edges=edges)
        r = resistibility(rook, contacts, edges=edges, surface_tol=float("inf"))
        assert w.force_closure == r.force_closure
        same(w.corner, r.corner)
        same(w.face, r.face)
        same(w.vertex, r.vertex)
        assert w.minimum == pytest.approx(r.minimum, rel=1e-9, abs=1e-12)
        fc_steps += r.force_closure
    assert fc_steps >= 2
    assert warm.n_warm > 0        # the carried-over bases did certify directions
    assert warm.n_batched > 0     # and some directions pivoted to a new basis


def test_warm_map_on_a_new_object_starts_afresh(rook):
    other = ObjectWrenchSpace.from_mesh(builtin_object("lion", "coarse"))
    warm = WarmMap()
    c = grasp(rook, POINTS)
    same(warm(rook, c).corner, resistibility(rook, c, surface_tol=float("inf")).corner)
    lo, hi = other.vertices.min(0), other.vertices.max(0)
    mid = 0.5 * (lo + hi)
    c2 = grasp(other, [mid + [hi[0] - mid[0], 0, 0], mid - [hi[0] - mid[0], 0, 0], mid + [0, hi[1] - mid[1], 0]])
    same(warm(other, c2).corner, resistibility(other, c2, surface_tol=float("inf")).corner)


def test_certified_matches_a_per_direction_test():
    """warm_map._certified (grouped products, vectorised tests) keeps exactly the directions whose
    basis passes the residual test, with gamma = Tm[basis] . d, on a seeded random case."""
    rng = np.random.default_rng(7)
    nb, R, dw, n = 9, 12, 6, 400
    H = rng.normal(size=(nb, R, dw))
    Tm = rng.normal(size=(nb, dw))
    label = rng.choice([0, 2, 3, 7, 8], size=n)          # bases 1, 4, 5, 6 unused
    index = rng.permutation(1000)[:n]
    D = rng.normal(size=(dw, n))
    slack = 1.5
    kg, b, g = warm_map._certified(H, Tm, label, index, D, slack)
    want = {int(index[j]): (int(label[j]), float(Tm[label[j]] @ D[:, j]))
            for j in range(n) if (H[label[j]] @ D[:, j]).max() <= slack}
    assert 0 < len(want) < n
    got = {int(k): (int(bb), float(gg)) for k, bb, gg in zip(kg, b, g)}
    assert got.keys() == want.keys()
    for k, (bb, gg) in got.items():
        assert bb == want[k][0]
        assert gg == pytest.approx(want[k][1], rel=1e-12, abs=1e-12)
    empty = warm_map._certified(H, Tm, label[:0], index[:0], D[:, :0], slack)
    assert all(len(x) == 0 for x in empty)
