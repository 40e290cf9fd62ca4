"""The numpy dual simplex (graspsim.measure.lp): optima against HiGHS, Farkas rays, refusals."""

import numpy as np
import pytest
from scipy.optimize import linprog

from graspsim.errors import SolverError
from graspsim.measure.lp import LinearProgram, dual_simplex, dual_simplex_many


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


# One LP of the literal route (``reference.rho_lps`` with a gravity load, a 2-finger 8-edge grasp on a
# box, one OWS point) on which HiGHS's dual simplex ends with model status "unknown" (highspy 1.16,
# cold start): the grasp cannot hold the load at any push, so the LP is infeasible. Columns: 16
# primitive wrenches, then -d; rows: equilibrium (= -w), then each finger's sum of weights <= 1.
_NO_VERDICT_W = np.array([
    [-0.4297852969824349, -0.7263783016125758, -0.8492311466353664, -0.7263783016125758,
     -0.429785296982435, -0.13319229235229413, -0.010339447329503513, -0.13319229235229402,
     0.05778019334717507, -0.04841280782291089, -0.09239938913666244, -0.04841280782291089,
     0.057780193347175046, 0.16397319451726103, 0.20795977583101258, 0.16397319451726106,
     0.7601903525625526],
    [-1.252577914068525, -1.0952742003146765, -0.9041819104349436, -0.7912403161759427,
     -0.8226090716985571, -0.9799127854524057, -1.1710050753321386, -1.2839466695911395,
     -0.7106028329847783, -0.7256576539975249, -0.7456971147886509, -0.7589823710093584,
     -0.7577310997451588, -0.7426762787324124, -0.7226368179412864, -0.7093515617205787,
     0.465845247186704],
    [0.17945689789662858, 0.24211691305791436, 0.49712487660930293, 0.7951005820155347,
     0.9614939023073292, 0.8988338871460436, 0.643825923594655, 0.3458502181884231, -0.2650587068936593,
     -0.22277393097685128, -0.11810682017742193, -0.012369948467269399, 0.032497458748702926,
     -0.009787317168105037, -0.1144544279675344, -0.2201912996776869, -0.45287838714646167],
    [-0.016716775172552555, -0.01796628142732215, -0.026515819458339966, -0.03735718583906032,
     -0.04413965517831296, -0.04289014892354337, -0.034340610892525554, -0.02349924451180519,
     0.013617266785237208, 0.011974657797407529, 0.00783766341471096, 0.0036296788390698387,
     0.001815684364637944, 0.0034582933524676227, 0.007595287735164192, 0.011803272310805312,
     0.018155966556211454],
    [0.005808638112222206, 0.008967168398105975, 0.013457632755827372, 0.016649578065986187,
     0.01667320605624459, 0.01351467577036082, 0.009024211412639423, 0.005832266102480606,
     0.001377725147573557, 0.0007578904475289037, 0.00012651850801892404, -0.0001465415516932415,
     9.86651480293866e-05, 0.00071849984807404, 0.0013498717875840196, 0.0016229318472961852,
     -0.02425402571947776],
    [0.0005079081892668962, -0.01333574244099559, -0.02081954083263605, -0.017559579385897455,
     -0.00546549930346587, 0.008378151326796618, 0.01586194971843708, 0.012601988271698488,
     -0.0007251491093487577, -0.005071041328212495, -0.006930504072038462, -0.005214289284220895,
     -0.0009277323115180635, 0.003418159907345674, 0.00527762265117164, 0.003561407863354076,
     0.00552768266706425],
])
_NO_VERDICT_LOAD = np.array([0.0, 0.0, -1.2931337911092122, 0.009279284558002716, 0.0034978696863912544, 0.0])


def _no_verdict_lp():
    W = _NO_VERDICT_W
    n = W.shape[1]
    A = np.vstack([W, np.r_[np.ones(8), np.zeros(9)], np.r_[np.zeros(8), np.ones(8), 0.0]])
    lo = np.r_[-_NO_VERDICT_LOAD, -np.inf, -np.inf]
    hi = np.r_[-_NO_VERDICT_LOAD, 1.0, 1.0]
    c = np.zeros(n)
    c[-1] = 1.0
    return LinearProgram(c, A, lo, hi, np.zeros(n), np.full(n, np.inf), maximize=True)


def test_a_solve_without_a_verdict_is_tried_again_and_gives_one():
    # the literal route's LP above: with the retries (presolve, then the primal simplex, from a
    # cleared solver) it is proved infeasible, as the three other HiGHS routes find it
    assert _no_verdict_lp().solve()[0] == "infeasible"
    for option, value in (("presolve", "on"), ("solver", "ipm"), ("simplex_strategy", 4)):
        lp = _no_verdict_lp()
        _, before = lp.h.getOptionValue(option)
        lp.h.setOptionValue(option, value)
        assert lp.solve()[0] == "infeasible", option
        lp.h.setOptionValue(option, before)  # the instance goes back to the pool of HiGHS instances


def test_the_retry_restores_the_options_and_its_absence_fails(monkeypatch):
    # a first run that ends without a verdict (faked: the status "unknown" once) is solved again and
    # the options the retries change are set back (the LP keeps warm-starting as configured)
    import highspy

    rng = np.random.default_rng(3)
    A = rng.normal(size=(6, 4))
    lp = LinearProgram(np.ones(4), A, np.full(6, -np.inf), np.abs(A).sum(1), np.zeros(4), np.full(4, 5.0),
                       maximize=True)
    real = lp.h
    strategy = real.getOptionValue("simplex_strategy")[1]

    class OnceUnknown:
        first = True

        def __getattr__(self, name):
            return getattr(real, name)

        def getModelStatus(self):
            if self.first:
                self.first = False
                return highspy.HighsModelStatus.kUnknown
            return real.getModelStatus()

    lp.h = OnceUnknown()
    status, x, obj, *_ = lp.solve()
    ref = linprog(-np.ones(4), A_ub=A, b_ub=np.abs(A).sum(1), bounds=[(0, 5)] * 4, method="highs")
    assert status == "optimal" and obj == pytest.approx(-ref.fun, rel=1e-9)
    assert real.getOptionValue("presolve")[1] == "off"
    assert real.getOptionValue("simplex_strategy")[1] == strategy
    # without the retries the same run is an error: the test above can fail
    monkeypatch.setattr(LinearProgram, "_RETRIES", ())
    lp.h = OnceUnknown()
    with pytest.raises(SolverError, match="Unknown"):
        lp.solve()
    lp.h = real  # what goes back to the pool of HiGHS instances is the real one



# One LP of the literal route (``reference.rho_lps``, the re-solve with ``d`` scaled by a first
# solve's ``rho``: its optimum is 1 to 1e-11) for a nearly marginal 4-finger 4-edge grasp on an
# icosphere (interior-force margin 1e-6 of the forces): HiGHS (1.16) reports 0.99947 from the
# optimal basis, whose own solution is 1. Columns: 16 primitive wrenches, then -d; rows:
# equilibrium (= 0), then each finger's sum of weights <= 1.
_OFF_ITERATE_W = np.array([
    [1.9420632809051792, 1.0624580553932812, 0.3410895751319002, 1.2206948006437979, -1.2128186705957624,
     -0.8327206130164795, -0.6221886268790777, -1.0022866844583607, -0.5715690142084362,
     -0.26494883474317776, 0.08564859691166533, -0.22097158255359306, -0.2416603143539207,
     -0.46739938610009346, -0.9611355740927148, -0.735396502346542, 6.809052993546752e-07],
    [-0.2175227813633772, -1.2464900604057616, -0.2175227813633773, 0.8114444976790072,
     -0.02296408572428415, 0.46212466989422957, 1.041315413100734, 0.5562266574822204,
     0.42603275757448106, 0.6181772166756339, 0.7077141841003212, 0.5155697249991684,
     -0.3266207859641637, -0.8072108673553847, -0.3266207859641638, 0.15396929542705734,
     1.5286776152367842e-05],
    [0.7294973435039528, 1.291718905749676, 2.0463220819205983, 1.4841005196748753, -0.16934586444824104,
     -0.7701634040365426, -0.1693458644482411, 0.4314716751400606, 0.09748424927344052,
     -0.2556506818639942, 0.09748424927344047, 0.45061918041087523, 0.9550084481070543,
     0.4550498992527648, 0.21600752695901046, 0.7159660758133001, 6.259851529914256e-06],
    [-0.004061145930753684, -0.040027969056322776, 0.0035774567389357504, 0.039544279864504844,
     0.004260174097302604, 0.015346483344818267, -0.0033068281290381876, -0.014393137376553854,
     -0.0012254026989913566, 0.01625681502085878, 0.0008916578286022425, -0.016590559891247896,
     0.006836104114027088, -0.017581942602996076, -0.006537222455519223, 0.017880824261503947,
     -3.932324370922878e-08],
    [-0.050871879696314945, 0.0005167207618564013, 0.051982278810159856, 0.0005936783519885397,
     -0.0013204489495129237, 0.027290957775392016, 0.0028789167816527096, -0.025732489943252234,
     0.0024045027445427076, 0.006951186498237465, -0.0025350116554743196, -0.007081695409169078,
     -0.02459458894620815, -0.00045309215516754287, 0.023428610989176278, -0.0007128858018643363,
     1.551327154027323e-09],
    [-0.004357507813452512, 0.03342222929959098, 0.004929378790551299, -0.032850358322492196,
     -0.030331391906507476, -0.0002174969163893445, 0.02985210939264371, -0.00026178559747441733,
     -0.017693105915867216, -3.9738107734229555e-05, 0.01762022558819369, -3.31422199392889e-05,
     -0.006681709377097381, -0.018862832636040862, 0.006338271155874804, 0.01851939441481829,
     4.889275843201445e-10],
])


def test_basic_solution_is_the_bases_own_solution():
    W = _OFF_ITERATE_W
    n = W.shape[1]
    groups = np.zeros((4, n))
    for i in range(4):
        groups[i, 4 * i : 4 * i + 4] = 1.0
    A = np.vstack([W, groups])
    lo, hi = np.r_[np.zeros(6), np.full(4, -np.inf)], np.r_[np.zeros(6), np.ones(4)]
    clo, chi = np.zeros(n), np.full(n, np.inf)
    c = np.zeros(n)
    c[-1] = 1.0
    lp = LinearProgram(c, A, lo, hi, clo, chi, maximize=True)
    status, x, obj, *_ = lp.solve()
    exact = lp.basic_solution(A, lo, hi, clo, chi)
    assert status == "optimal" and exact is not None
    assert abs(exact[-1] - 1.0) <= 1e-9  # (HiGHS's own figure here: 0.99947)
    assert np.abs(W @ exact).max() <= 1e-15 and exact.min() >= 0.0 and (groups @ exact).max() <= 1.0 + 1e-15
    # on well-conditioned LPs it is HiGHS's solution, to HiGHS's tolerances; bounds at either side
    rng = np.random.default_rng(5)
    for _ in range(20):
        m, k = 5, 9
        A = rng.normal(size=(m, k))
        lo, hi = -np.abs(rng.normal(size=m)) - 0.1, np.abs(rng.normal(size=m)) + 0.1
        clo, chi = -rng.uniform(0.5, 2, k), rng.uniform(0.5, 2, k)
        c = rng.normal(size=k)
        lp = LinearProgram(c, A, lo, hi, clo, chi)
        status, x, obj, *_ = lp.solve()
        exact = lp.basic_solution(A, lo, hi, clo, chi)
        assert status == "optimal" and exact is not None
        np.testing.assert_allclose(exact, x, atol=1e-9)
        assert c @ exact == pytest.approx(obj, abs=1e-9)
    # data that is not the LP's (a bound moved): its solution leaves the bounds, so None
    lp = LinearProgram(c, A, lo, hi, clo, chi)
    lp.solve()
    assert lp.basic_solution(A, lo, hi, clo + 10.0, chi + 10.0) is None


def test_many_returns_each_end_bases_own_solution():
    # the vectorised dual simplex's z is what a fresh inverse of the basis it ended on gives (not
    # its updated inverse's iterate), for shared rows and for stacked rows
    from graspsim.measure.lp import inverses

    rng = np.random.default_rng(9)
    for shared in (True, False):
        B = 40
        lps = [_boxed_lp(rng, R=30, n=6) for _ in range(B)]
        M = lps[0][0] if shared else np.stack([lp[0] for lp in lps])
        h = np.stack([lp[1] for lp in lps])
        if shared:  # one LP's rows, many right-hand sides
            h = h[0] + rng.normal(scale=0.5, size=h.shape) * (np.arange(h.shape[1]) < 30)
        start = np.stack([lp[2] for lp in lps])
        out = dual_simplex_many(M, h, 5, 1.0, start, None, 200)
        assert out.converged.sum() >= B // 2 and (out.pivots[out.converged] > 0).any()
        c = np.flatnonzero(out.converged)
        A = out.active[c]
        Bf, good = inverses(M[A] if shared else np.take_along_axis(M[c], A[:, :, None], axis=1))
        fresh = np.einsum("bij,bj->bi", Bf, np.take_along_axis(h[c], A, axis=1))
        np.testing.assert_allclose(out.z[c], fresh, rtol=0, atol=1e-14 * np.abs(fresh).max())


def test_a_basis_singular_to_rounding_is_refused():
    # two of the start basis's rows equal to 1e-14: its inverse is rounding (condition ~1e14), so
    # the dual simplex refuses it (None: its caller solves with HiGHS), and the vectorised one
    # leaves that LP unconverged; a well-conditioned start still solves
    from graspsim.measure.lp import MAX_CONDITION, _inverse, inverses

    rng = np.random.default_rng(4)
    M, h, start = _boxed_lp(rng, R=20, n=4)
    bad = M.copy()
    bad[start[1]] = bad[start[0]] + 1e-14 * rng.normal(size=4)
    assert _inverse(bad[start]) is None and not inverses(bad[start][None])[1][0]
    assert np.linalg.cond(bad[start]) > MAX_CONDITION
    assert dual_simplex(bad, h, 3, 1.0, start, 1e-12, 200) is None
    many = dual_simplex_many(np.stack([bad, M]), np.stack([h, h]), 3, 1.0, np.stack([start, start]), None, 200)
    assert not many.converged[0] and many.converged[1]
    assert dual_simplex(M, h, 3, 1.0, start, 1e-12, 200)[0] == "optimal"


@pytest.mark.parametrize("seed", range(12))
def test_many_equals_single_lps_when_they_finish_fail_and_run_out_at_different_steps(seed):
    # LPs of one batch end after different numbers of pivots, some start singular, some are
    # infeasible, some run out of pivots: each converged one has the single LP's optimum, each
    # infeasible one is infeasible alone, and an LP the limit stops is never called converged
    # (shared rows and stacked rows; the batch compacts its live LPs only where some end)
    rng = np.random.default_rng(100 + seed)
    n = int(rng.integers(3, 7))
    B, R = 24, int(rng.integers(10, 40))
    for shared in (True, False):
        lps = [_boxed_lp(rng, R=R, n=n) for _ in range(B)]
        M = lps[0][0].copy() if shared else np.stack([lp[0] for lp in lps])
        h = np.stack([lp[1] for lp in lps])
        if shared:
            h = h[0] + rng.normal(scale=0.7, size=h.shape) * (np.arange(h.shape[1]) < R)
        start = np.stack([lp[2] for lp in lps])
        bad = rng.choice(B, size=4, replace=False)
        start[bad[0], 1] = start[bad[0], 0]  # a singular start
        if not shared:
            for b in bad[1:3]:  # x0 <= -1 and -x0 <= -1: infeasible
                M[b, 0], M[b, 1] = np.eye(n)[0], -np.eye(n)[0]
                h[b, :2] = -1.0
            M[bad[3], -1, -1] = 1.0  # t <= box in the start basis: its dual is -1 (not dual feasible),
            h[bad[3], :R] = 1e6  # though its basic solution is feasible
        full = dual_simplex_many(M, h, n - 1, 1.0, start, None, 500)
        limit = int(np.median(full.pivots[full.converged]))  # about half the LPs need more
        out = dual_simplex_many(M, h, n - 1, 1.0, start, None, limit)
        assert not out.converged[bad[0]] and (shared or not out.converged[bad[3]])
        for b in range(B):
            Mb = M if shared else M[b]
            one = dual_simplex(Mb, h[b], n - 1, 1.0, start[b], 1e-12 * max(1.0, np.abs(h[b]).max()), 500)
            if out.converged[b]:
                assert out.pivots[b] <= limit and (shared or b != bad[3])
                assert one is not None and one[0] == "optimal"
                assert abs(out.z[b, -1] - one[2][-1]) <= 1e-9 * max(1.0, abs(one[2][-1]))
                assert (Mb @ out.z[b] - h[b]).max() <= 1e-9
            if out.infeasible[b]:
                assert one is not None and one[0] == "infeasible"
        if not shared:
            assert full.infeasible[bad[1:3]].all()
        assert 0 < out.converged.sum() < B  # the batch mixed LPs that ended and ones that did not
