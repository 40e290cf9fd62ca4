"""The numpy dual simplex (graspsim.measure.lp): optima against HiGHS, Farkas rays, refusals."""

import numpy as np
import pytest
from scipy.optimize import linprog

from graspsim.measure.lp import dual_simplex, dual_simplex_many


def _boxed_lp(rng, R=30, n=5, box=1e3):
    """``min t  s.t.  M z <= h`` with random rows whose last column (the ``t`` coefficient) is
    negative, plus a box on the other variables and ``t >= -box``: the box rows with
    ``t >= -box`` make a dual-feasible first basis (duals 0 and 1)."""
    M = rng.normal(size=(R, n))
    M[:, -1] = -np.abs(M[:, -1]) - 0.1
    h = rng.normal(size=R)
    box_rows = np.zeros((2 * (n - 1) + 1, n))
    box_rows[np.arange(n - 1), np.arange(n - 1)] = 1.0
    box_rows[n - 1 + np.arange(n - 1), np.arange(n - 1)] = -1.0
    box_rows[-1, -1] = -1.0
    M = np.vstack([M, box_rows])
    h = np.concatenate([h, np.full(2 * (n - 1) + 1, box)])
    start = np.concatenate([R + np.arange(n - 1), [M.shape[0] - 1]])
    return M, h, start


@pytest.mark.parametrize("seed", range(25))
def test_optimum_equals_highs(seed):
    rng = np.random.default_rng(seed)
    M, h, start = _boxed_lp(rng, R=int(rng.integers(8, 60)), n=int(rng.integers(2, 8)))
    n = M.shape[1]
    out = dual_simplex(M, h, n - 1, 1.0, start, 1e-12, 500)
    c = np.zeros(n)
    c[-1] = 1.0
    ref = linprog(c, A_ub=M, b_ub=h, bounds=[(None, None)] * n, method="highs")
    assert ref.status == 0 and out is not None and out[0] == "optimal"
    _, active, z, mu, inv = out
    assert abs(z[-1] - ref.fun) <= 1e-9 * max(1.0, abs(ref.fun))
    assert (M @ z - h).max() <= 1e-9  # primal feasible
    assert mu.min() >= -1e-9  # dual feasible: the duals of the active rows
    np.testing.assert_allclose(inv @ M[active], np.eye(n), atol=1e-9)  # the inverse it returns
    # the basis it ends on is optimal for its right-hand side: a warm start ends there at once
    again = dual_simplex(M, h, n - 1, 1.0, active, 1e-12, 500, inv)
    assert again[0] == "optimal" and np.array_equal(again[1], active)


def test_an_infeasible_lp_gets_a_farkas_ray():
    rng = np.random.default_rng(3)
    M, h, start = _boxed_lp(rng, R=10, n=3)
    # two opposite rows that cannot both hold: x <= -1 and -x <= -1
    M = np.vstack([M, [1.0, 0.0, 0.0], [-1.0, 0.0, 0.0]])
    h = np.concatenate([h, [-1.0, -1.0]])
    out = dual_simplex(M, h, 2, 1.0, start, 1e-12, 200)
    assert out is not None and out[0] == "infeasible"
    ray = out[1]
    assert ray.min() >= 0 and ray.max() > 0
    scale = np.abs(ray).max()
    assert np.abs(M.T @ ray).max() <= 1e-9 * scale
    assert h @ ray < 0


def test_singular_or_not_dual_feasible_start_is_refused():
    rng = np.random.default_rng(5)
    M, h, start = _boxed_lp(rng, R=12, n=4)
    singular = start.copy()
    singular[1] = singular[0]  # the same row twice
    assert dual_simplex(M, h, 3, 1.0, singular, 1e-12, 100) is None
    # maximising t from the box basis: the dual of the t row is -1 < 0
    assert dual_simplex(M, h, 3, -1.0, start, 1e-12, 100) is None
    # too few pivots allowed: None, never a basis that is not optimal
    out = dual_simplex(M, h, 3, 1.0, start, 1e-12, 1)
    full = dual_simplex(M, h, 3, 1.0, start, 1e-12, 200)
    assert full[0] == "optimal"
    assert out is None or (out[0] == "optimal" and abs(out[2][-1] - full[2][-1]) <= 1e-12)


def test_many_leaves_only_the_bad_lps_unconverged_and_flags_infeasible_ones():
    rng = np.random.default_rng(7)
    lps = [_boxed_lp(rng, R=15, n=4) for _ in range(6)]
    M = np.stack([m for m, _, _ in lps])
    h = np.stack([hh for _, hh, _ in lps])
    start = np.stack([s for _, _, s in lps])
    start[2, 1] = start[2, 0]  # LP 2: a singular start
    M[4, 0] = [1.0, 0.0, 0.0, 0.0]  # LP 4: x <= -1 and -x <= -1 cannot both hold
    M[4, 1] = [-1.0, 0.0, 0.0, 0.0]
    h[4, :2] = -1.0
    found = dual_simplex_many(M, h, 3, 1.0, start, None, 200)
    assert not found.converged[2] and not found.converged[4]
    assert found.infeasible[4] and not found.infeasible[[0, 1, 3, 5]].any()
    for b in (0, 1, 3, 5):
        assert found.converged[b]
        one = dual_simplex(M[b], h[b], 3, 1.0, start[b], 1e-12, 200)
        assert abs(found.z[b, -1] - one[2][-1]) <= 1e-9 * max(1.0, abs(one[2][-1]))
    single = dual_simplex(M[4], h[4], 3, 1.0, start[4], 1e-12, 200)
    assert single[0] == "infeasible"
