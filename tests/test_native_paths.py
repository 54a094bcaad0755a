"""The fast paths of the allocation against the general code they shortcut (issue 10).

- The one-row closed form with every ``lb = 0`` (muscles) sorts only the ``n`` saturation
  events; the general method sorts ``2n`` (each muscle's start and saturation). Both are run on
  the same random problems and must agree to the bit.
- The elimination's residual check ``res <= rtol (‖Φ_qᵀ‖∞ max|x| + max|rhs|)`` computes the
  norm only for frames the bound ``max|rhs|`` alone does not clear (and nothing more where a
  bound that implies it, the mean of ``|rhs|``, clears every frame): its verdict is compared
  with the full formula evaluated here, on random frames some of which are made
  ill-conditioned.
- The HiGHS backend reuses one ``Highs`` per thread: its options are reset between calls, and a
  model solved after another gives the answer of a fresh instance.
"""

from __future__ import annotations

import numpy as np
import pytest
import scipy.sparse as sp

from musclealloc.allocation import elimination, native
from musclealloc.allocation.native import SeparableProblem


def _random_one_row(rng: np.random.Generator, n_f: int, n: int, *, p: float,
                    reserve: float | None) -> SeparableProblem:
    B = rng.normal(0.0, 1.0, (n_f, 1, n)) * (rng.uniform(size=(n_f, 1, n)) < 0.7)
    ub = rng.uniform(0.0, 1.0, (n_f, n)) * (rng.uniform(size=(n_f, n)) < 0.9)  # some ub = 0
    c = rng.normal(0.0, 2.0, (n_f, 1))
    c[::7] = 0.0  # frames whose band holds 0: y = 0
    c[3::11] = 50.0  # beyond the muscles' capacity: infeasible (or reserves)
    half = rng.uniform(0.0, 0.1, (n_f, 1))
    return SeparableProblem(B=B, lo=c - half, hi=c + half, p=p,
                            w=rng.uniform(0.5, 2.0, (n_f, n)), lb=np.zeros((n_f, n)), ub=ub,
                            reserve_weight=reserve)


@pytest.mark.parametrize("p", [2.0, 3.0, 2.5, 1.5])
@pytest.mark.parametrize("reserve", [None, 5.0])
def test_zero_lb_root_is_the_general_root(p: float, reserve: float | None) -> None:
    """The lean path for lb = 0 (``n`` saturation events, sums taken in another order) against
    the general method (``2n`` events: every start and saturation): the same frames feasible,
    the same NaNs and zeros, the same roots to rounding (1e-12 relative; measured 3e-14)."""
    rng = np.random.default_rng(int(10 * p) + (reserve is not None))
    for n in (1, 2, 5, 12, 30):
        prob = _random_one_row(rng, 60, n, p=p, reserve=reserve)
        y_fast, ok_fast = native._single_row_root_from_zero(prob)
        y_gen, ok_gen = native._single_row_root_general(prob)
        assert np.array_equal(ok_fast, ok_gen)
        assert np.array_equal(np.isnan(y_fast), np.isnan(y_gen))
        assert np.array_equal(y_fast == 0.0, y_gen == 0.0)
        np.testing.assert_allclose(y_fast, y_gen, rtol=1e-12, atol=0.0)
        if reserve is None:
            assert not ok_fast.all() and ok_fast.any()  # both kinds of frame were exercised
        assert np.array_equal(native._single_row_root(prob)[0], y_fast, equal_nan=True)
    # fewer frames than muscles (the prefix sums' triangle is the muscles' own), and more
    # muscles than the triangle is used for (np.cumsum)
    for n_f, n in ((3, 12), (1, 40), (20, native._PREFIX_MATMUL_MAX_N + 6)):
        prob = _random_one_row(rng, n_f, n, p=p, reserve=reserve)
        y_fast, ok_fast = native._single_row_root_from_zero(prob)
        y_gen, ok_gen = native._single_row_root_general(prob)
        assert np.array_equal(ok_fast, ok_gen)
        assert np.array_equal(np.isnan(y_fast), np.isnan(y_gen))
        np.testing.assert_allclose(y_fast, y_gen, rtol=1e-12, atol=0.0)


def test_elimination_check_verdict_equals_the_full_formula() -> None:
    """The dense check tests the sum of the solution's columns (one matrix–vector product)
    against the full per-column formula ``max|Φᵀ X − R| <= rtol (‖Φᵀ‖∞ max|X| + max|R|)``:
    the same verdict on nearly singular frames (LU succeeds and is backward stable: both pass),
    and both fail a frame whose solution is off by more than rounding in one entry, or NaN."""
    rng = np.random.default_rng(3)
    n_f, n_q, n_m = 40, 6, 5
    phi = rng.normal(size=(n_f, n_q, n_q))
    # nearly singular frames: a column almost a multiple of another (LU succeeds)
    for k, eps in zip(range(0, n_f, 4), np.logspace(-6, -17, 10), strict=True):
        phi[k, :, 1] = phi[k, :, 0] * 3.0 + eps * rng.normal(size=n_q)
    chi = rng.normal(size=(n_f, n_m, n_q))
    b = rng.normal(size=(n_f, n_q))
    phi_t = phi.transpose(0, 2, 1)
    rhs = np.concatenate([b[:, :, None], chi.transpose(0, 2, 1)], axis=2)

    def full_verdict(sol: np.ndarray) -> np.ndarray:
        res = np.abs(np.matmul(phi_t, sol) - rhs).reshape(n_f, -1).max(axis=1)
        scale = (np.abs(phi_t).sum(axis=2).max(axis=1) * np.abs(sol).reshape(n_f, -1).max(axis=1)
                 + np.abs(rhs).reshape(n_f, -1).max(axis=1))
        return res <= elimination._LU_RTOL * np.maximum(scale, 1e-300)

    sol, ok = elimination._reduce_dense(phi_t, b, chi)
    res, scale = elimination._check(phi_t, sol, rhs)
    verdict = res <= elimination._LU_RTOL * np.maximum(scale, 1e-300)
    assert verdict.all() and np.array_equal(verdict, full_verdict(sol))
    assert np.array_equal(ok, verdict)
    well = np.arange(n_f) % 4 != 0  # (the well-conditioned frames: the quick bound clears them)
    assert elimination._verdict(phi_t[well], sol[well], rhs[well]).all()
    # the ill-conditioned frames are those the bound max|rhs| alone does not clear: there the
    # norm is computed
    unclear = res > elimination._LU_RTOL * (1 + n_m) * np.abs(rhs).reshape(n_f, -1).max(axis=1)
    assert 2 <= unclear.sum() < n_f // 2
    # a solution wrong in one entry (frame 5, by 1e-3 of its largest entry), or NaN (frame 7)
    bad = sol.copy()
    bad[5, 2, 3] += 1e-3 * np.abs(sol[5]).max()
    bad[7, 0, 0] = np.nan
    res_b, scale_b = elimination._check(phi_t, bad, rhs)
    verdict_b = res_b <= elimination._LU_RTOL * np.maximum(scale_b, 1e-300)
    assert np.flatnonzero(~verdict_b).tolist() == [5, 7]
    # the verdict the elimination uses (its quick bound first) is the same
    assert np.array_equal(elimination._verdict(phi_t, bad, rhs), verdict_b)
    assert np.array_equal(verdict_b[[5, 7]], full_verdict(np.nan_to_num(bad))[[5, 7]])
    # frame 5's residual is the error's image by hand: Φᵀ e (e the error in column 3, row 2)
    err = 1e-3 * np.abs(sol[5]).max()
    np.testing.assert_allclose(res_b[5], err * np.abs(phi_t[5][:, 2]).max(), rtol=1e-6)
    assert np.isnan(res_b[7])


def _lp(n: int, shift: float):
    from musclealloc.allocation.solvers import StandardForm

    # min Σ x  s.t.  x_i + x_{i+1} >= 1 + shift, 0 <= x <= 2
    rows = np.repeat(np.arange(n - 1), 2)
    cols = np.column_stack([np.arange(n - 1), np.arange(1, n)]).ravel()
    A = sp.csc_matrix((np.ones(rows.size), (rows, cols)), shape=(n - 1, n))
    return StandardForm(c=np.ones(n), A=A, l=np.full(n - 1, 1.0 + shift),
                        u=np.full(n - 1, np.inf), lb=np.zeros(n), ub=np.full(n, 2.0))


def test_highs_instance_reuse_resets_options_and_gives_fresh_answers() -> None:
    pytest.importorskip("highspy")
    from musclealloc.allocation.solvers import highs_

    first = highs_._solve_highs(_lp(7, 0.0), {"presolve": "off"})
    other = highs_._solve_highs(_lp(4, 0.5), {"simplex_strategy": 4})
    h = highs_._highs()
    assert h.getOptionValue("presolve")[1] == "choose"  # the previous options are reset
    assert h.getOptionValue("simplex_strategy")[1] == 1
    assert h is highs_._highs()  # one instance per thread
    again = highs_._solve_highs(_lp(7, 0.0), {"presolve": "off"})
    highs_._LOCAL.highs = None  # the next call builds a fresh instance
    fresh = highs_._solve_highs(_lp(7, 0.0), {"presolve": "off"})
    assert first.status == other.status == again.status == fresh.status == "optimal"
    np.testing.assert_array_equal(first.x, again.x)
    np.testing.assert_array_equal(first.x, fresh.x)
    # hand-worked optima: x = (0, 1, 0, 1, 0, 1, 0) covers the 6 pairs with 3; with 1.5 per pair
    # x = (0, 1.5, 0, 1.5) covers the 3 pairs with 3
    assert first.objective == pytest.approx(3.0, abs=1e-9)
    assert other.objective == pytest.approx(3.0, abs=1e-9)
