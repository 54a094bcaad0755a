"""Tests of the native solver (musclealloc.allocation.native) against closed forms and an
independent solver.

The reduced problem per frame (see the module docstring of ``musclealloc.allocation.native``)::

    min Σ w_i |a_i|^p   s.t.  lo <= B a <= hi,  lb <= a <= ub

Hand-worked cases use one joint ("1-DOF") and the Lagrange condition ``p w_i a_i^{p−1} = μ B_i``
of the free muscles; the random cases compare with CLARABEL solved through cvxpy at tight
tolerances (an interior-point method, a different formulation: power cones).
"""

from __future__ import annotations

import time
import warnings

import cvxpy as cp
import numpy as np
import pytest
from hypothesis import example, given, settings
from hypothesis import strategies as st

from musclealloc.allocation.core import DEFAULT_EPSILON, allocate
from musclealloc.allocation.minmax import minmax_beta
from musclealloc.allocation.native import SeparableProblem, solve_separable
from musclealloc.allocation.problem import AllocationProblem
from musclealloc.exceptions import AllocationError

RN = np.array([145.0, 60.0, 20.0])  # Rasmussen et al. (2001): r N per muscle, N·m, Σ = 225


def one_joint(moments, rn, *, a_min=None, a_max=None, weights=None, names=None):
    """Φ_q = [1]: λ = b + Σ χ a with χ = rn, b = −M: the muscles must make M (N·m)."""
    moments = np.atleast_1d(np.asarray(moments, float))
    n_f, n = len(moments), len(rn)
    return AllocationProblem(
        phi_q=np.ones((n_f, 1, 1)), chi=np.tile(np.asarray(rn, float)[None, :, None], (n_f, 1, 1)),
        b=-moments[:, None], f_ce=np.ones((n_f, n)), f_pe=np.zeros((n_f, n)), f0=np.ones(n),
        balanced=[0], multiplier_names=["joint"], a_min=a_min, a_max=a_max, weights=weights,
        muscle_names=names)


def test_weighted_closed_form():
    """Σ w a³ with Σ RN a = M: 3 w_i a_i² = μ RN_i ⇒ a_i = c √(RN_i / w_i), c from the moment:
    c = M / Σ RN_i √(RN_i/w_i). Weights (2, 1, 0.5) at M = 100 − ε: no muscle saturates."""
    w = np.array([2.0, 1.0, 0.5])
    m = 100.0 - DEFAULT_EPSILON
    shape = np.sqrt(RN / w)
    want = m / np.sum(RN * shape) * shape
    res = allocate(one_joint([100.0], RN, weights=w), criterion="cubic", solver="NATIVE")
    np.testing.assert_allclose(res.activations[0], want, rtol=1e-12)
    assert res.objective[0] == pytest.approx(np.sum(w * want**3), rel=1e-12)
    # the marginal cost of the moment is the multiplier: d(Σ w a³)/dM = μ = 3 w_i a_i² / RN_i
    assert res.certificate.y[0, 0] == pytest.approx(3 * w[0] * want[0] ** 2 / RN[0], rel=1e-12)


def test_actuator_that_pushes_both_ways():
    """A muscle (r F = 50 N·m per unit) and a reserve actuator (optimal torque 10 N·m, control in
    [−1, 1]), Σ a² with 50 a_m + 10 a_r = M. Lagrange: a = μ (50, 10)/2, so a = M (50, 10) /
    (50² + 10²). For M = −30 (a moment the muscle cannot make: it only pulls) a_m = 0 and the
    actuator alone gives a_r = −30/10 = −3 → clipped to −1 means infeasible; M = −8: a_r = −0.8."""
    rn = np.array([50.0, 10.0])
    res = allocate(one_joint([26.0, -8.0, -30.0], rn, a_min=[0.0, -1.0]), criterion="quadratic",
                   solver="NATIVE")
    m0 = 26.0 - DEFAULT_EPSILON
    np.testing.assert_allclose(res.activations[0], m0 * rn / np.sum(rn**2), rtol=1e-12)
    np.testing.assert_allclose(res.activations[1], [0.0, -(8.0 - DEFAULT_EPSILON) / 10.0],
                               rtol=1e-12, atol=1e-15)
    assert res.status.tolist() == ["optimal", "optimal", "infeasible"]
    c = res.certificate
    assert c.shortfall_direction[2] == -1
    assert c.required[2] == pytest.approx(-30.0 + DEFAULT_EPSILON, rel=1e-12)
    assert c.capacity[2] == pytest.approx(-10.0, rel=1e-12)
    # CLARABEL (QP, signed bounds) polished to the same answer
    ref = allocate(one_joint([26.0, -8.0], rn, a_min=[0.0, -1.0]), criterion="quadratic",
                   solver="CLARABEL")
    np.testing.assert_allclose(ref.activations, res.activations[:2], rtol=1e-12, atol=1e-15)


def test_minmax_closed_form_with_passive_forces():
    """min β s.t. α_i a_i + π_i <= β, Σ B_i a_i = t. With B = (2, 1), α = (1, 1), π = (0.1, 0):
    both active at the optimum, a_i = β − π_i: 2(β − 0.1) + (β − 0) = t ⇒ β = (t + 0.2)/3; and
    β >= max π always. For t = 1: β = 0.4; for t = 0.05: the row alone gives 0.0833, below
    π_1 = 0.1, so β* = 0.1 (the passive force sets it)."""
    B = np.array([[2.0, 1.0], [2.0, 1.0]])
    t = np.array([1.0, 0.05])
    beta, y, dual = minmax_beta(B, t, t, np.ones((2, 2)), np.array([[0.1, 0.0], [0.1, 0.0]]))
    np.testing.assert_allclose(beta, [0.4, 0.1], rtol=1e-15)
    np.testing.assert_allclose(dual, beta, rtol=1e-15)  # LP duality: zero gap
    assert y[0] == pytest.approx(1 / 3, rel=1e-15)  # dβ*/dt


@settings(max_examples=25, deadline=None)
@given(seed=st.integers(0, 2**31 - 1), m=st.integers(1, 4), extra=st.integers(0, 8),
       p=st.sampled_from([1.5, 2.0, 2.5, 3.0]), signed=st.booleans())
def test_native_equals_clarabel_on_random_problems(seed, m, extra, p, signed):
    """Random feasible problems (the moments of random activations, weights 0.5–2, some
    actuator columns in [−1, 1]; at least twice as many muscles as balanced rows): the native
    optimum's objective equals CLARABEL's (cvxpy, gaps 1e-12) to 1e-8 relative and its
    activations to 1e-5 (CLARABEL's own accuracy); the certificate of the native answer is
    tight (relative gap and KKT residuals <= 1e-10). CLARABEL solves for ``x = a / σ`` with
    ``σ^p`` the size of the native optimum, so that its objective is of order 1 and its gap
    tolerances act as relative ones on every frame: on a frame whose required moment is tiny
    (optimum ~1e-8) its absolute tolerances left the activations 2e-5 off the optimum (seed
    6109, m = 1, extra = 8, p = 3)."""
    n = 2 * m + extra
    rng = np.random.default_rng(seed)
    nf = 3
    B = rng.normal(size=(nf, m, n)) * rng.uniform(5, 50, size=(nf, 1, n))
    lb = np.zeros((nf, n))
    if signed:
        lb[:, : max(1, n // 4)] = -1.0
    ub = np.ones((nf, n))
    w = rng.uniform(0.5, 2.0, (nf, n))
    a_true = rng.uniform(lb, 0.7 * ub)
    t = np.einsum("fjn,fn->fj", B, a_true)
    prob = SeparableProblem(B=B, lo=t - 1e-4, hi=t + 1e-4, p=p, w=w, lb=lb, ub=ub)
    out = solve_separable(prob)
    assert set(out.status) == {"optimal"}
    c = out.certificate
    assert np.all(c.rel_gap <= 1e-10) and np.all(c.stationarity <= 1e-10)
    assert np.all(c.band_residual <= 1e-10 * np.abs(t).max())
    for k in range(nf):
        size = c.primal[k] if c.primal[k] > 0.0 else 1.0
        sigma = min(size ** (1.0 / p), 1.0)
        x = cp.Variable(n)  # a = σ x
        cons = [x >= lb[k] / sigma, x <= ub[k] / sigma, (B[k] * sigma) @ x >= prob.lo[k],
                (B[k] * sigma) @ x <= prob.hi[k]]
        obj = (w[k] * sigma**p / size) @ (cp.square(x) if p == 2.0 else cp.power(cp.abs(x), p))
        pr = cp.Problem(cp.Minimize(obj), cons)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            pr.solve(solver="CLARABEL", tol_gap_abs=1e-12, tol_gap_rel=1e-12, tol_feas=1e-12)
        assert c.primal[k] == pytest.approx(pr.value * size, rel=1e-8, abs=1e-10)
        np.testing.assert_allclose(out.a[k], sigma * x.value, atol=1e-5)


def test_native_equals_clarabel_on_a_frame_of_tiny_moment() -> None:
    """The case hypothesis found (seed 6109, m = 1, extra = 8, p = 3): frame 0 needs a tiny
    moment (optimum 1.26e-8), where CLARABEL with its gap tolerances in absolute terms stopped
    with activations 2e-5 off; on the objective divided by its size it agrees to 1e-5."""
    test_native_equals_clarabel_on_random_problems.hypothesis.inner_test(
        seed=6109, m=1, extra=8, p=3.0, signed=False)


def _signed_cubic_case(seed: int, m: int) -> SeparableProblem:
    """The generator of the random test above at p = 3, n = 2m, a quarter of the columns in
    [−1, 1] (3 frames)."""
    n, nf = 2 * m, 3
    rng = np.random.default_rng(seed)
    B = rng.normal(size=(nf, m, n)) * rng.uniform(5, 50, size=(nf, 1, n))
    lb = np.zeros((nf, n))
    lb[:, : max(1, n // 4)] = -1.0
    ub = np.ones((nf, n))
    w = rng.uniform(0.5, 2.0, (nf, n))
    t = np.einsum("fjn,fn->fj", B, rng.uniform(lb, 0.7 * ub))
    return SeparableProblem(B=B, lo=t - 1e-4, hi=t + 1e-4, p=3.0, w=w, lb=lb, ub=ub)


@pytest.mark.parametrize("seed, m, frame", [(4, 4, 2), (15, 3, 2), (51, 3, 0), (59, 4, 0)])
def test_signed_cubic_frames_where_the_dual_newton_stalls(seed: int, m: int, frame: int) -> None:
    """Frames where the optimum has a column that pushes both ways near a = 0, so c = (Bᵀy)_i
    ≈ 0, where the dual's curvature da/dc = ½ (3 w |c|)^{−1/2} is unbounded: the dual Newton
    stalls there (60 iterations, not converged: asserted, so the case stays the hard one), and
    the rescue's Newton in (a, y) settles them. The answer equals CLARABEL's (cvxpy, gaps
    1e-12) to 1e-8 in objective and its certificate is tight (gap, stationarity, band <= 1e-12
    relative), as on every other frame."""
    from musclealloc.allocation import native as nv

    prob = _signed_cubic_case(seed, m)
    sub = nv._subset(prob, np.array([frame]))
    y0 = nv._start_from_p2(sub, nv._feasible_rows(sub))
    _, conv, _ = nv._newton(sub, y0)
    assert not conv[0]
    out = solve_separable(prob)
    assert set(out.status) == {"optimal"}
    c = out.certificate
    assert np.all(c.rel_gap <= 1e-12) and np.all(c.stationarity <= 1e-12)
    assert np.all(c.band_residual <= 1e-12 * np.abs(prob.lo).max())
    a = cp.Variable(prob.shape[2])
    k = frame
    cons = [a >= prob.lb[k], a <= prob.ub[k], prob.B[k] @ a >= prob.lo[k],
            prob.B[k] @ a <= prob.hi[k]]
    pr = cp.Problem(cp.Minimize(prob.w[k] @ cp.power(cp.abs(a), 3)), cons)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        pr.solve(solver="CLARABEL", tol_gap_abs=1e-12, tol_gap_rel=1e-12, tol_feas=1e-12)
    assert c.primal[k] == pytest.approx(pr.value, rel=1e-8)
    np.testing.assert_allclose(out.a[k], a.value, atol=1e-5)


def test_newton_and_closed_form_agree_on_one_row():
    """m = 1 is solved by the closed form; started elsewhere, the Newton path reaches the same
    point (to rounding)."""
    rng = np.random.default_rng(4)
    B = rng.normal(size=(20, 1, 9)) * 30
    t = np.einsum("fjn,fn->fj", B, rng.uniform(0, 0.6, (20, 9)))
    for p in (2.0, 3.0):
        prob = SeparableProblem(B=B, lo=t - 1e-4, hi=t + 1e-4, p=p, w=np.ones((20, 9)),
                                lb=np.zeros((20, 9)), ub=np.ones((20, 9)))
        closed = solve_separable(prob)
        newton = solve_separable(prob, y0=np.ones((20, 1)))
        assert set(newton.status) == {"optimal"}
        np.testing.assert_allclose(newton.a, closed.a, atol=1e-13)


def test_jointly_infeasible_rows_end_with_a_status_not_a_hang():
    """Two rows that each could be met alone but not together: 10 a_1 = 5 and 10 a_1 = 2 (the
    same muscle, within ±1e-4): infeasible. The dual Newton's iterate diverges and the frame is
    reported ``infeasible`` within the iteration cap, in well under a second."""
    B = np.array([[[10.0, 0.0], [10.0, 0.0]]])
    prob = SeparableProblem(B=B, lo=np.array([[5.0, 2.0]]), hi=np.array([[5.0001, 2.0001]]),
                            p=2.0, w=np.ones((1, 2)), lb=np.zeros((1, 2)), ub=np.ones((1, 2)))
    t0 = time.perf_counter()
    out = solve_separable(prob)
    assert time.perf_counter() - t0 < 1.0
    assert out.status[0] in ("infeasible", "solver_error")
    assert np.all(np.isnan(out.a))


def test_non_finite_input_names_frame_and_muscle():
    prob = one_joint([10.0, 20.0, 30.0], RN, names=["ta", "sol", "gas"])
    chi = prob.chi.copy()
    chi[2, 1, 0] = np.nan
    with pytest.raises(AllocationError, match=r"chi has NaN at frame 2, muscle 'sol'"):
        AllocationProblem(phi_q=prob.phi_q, chi=chi, b=prob.b, f_ce=prob.f_ce, f_pe=prob.f_pe,
                          f0=prob.f0, balanced=[0], muscle_names=["ta", "sol", "gas"])
    f_ce = prob.f_ce.copy()
    f_ce[1, 0] = np.inf
    with pytest.raises(AllocationError, match=r"f_ce has inf at frame 1, muscle 'ta'"):
        AllocationProblem(phi_q=prob.phi_q, chi=prob.chi, b=prob.b, f_ce=f_ce, f_pe=prob.f_pe,
                          f0=prob.f0, balanced=[0], muscle_names=["ta", "sol", "gas"])
    with pytest.raises(AllocationError, match="a_min > a_max for muscle 'sol'"):
        one_joint([1.0], RN, a_min=[0, 0.5, 0], a_max=[1, 0.4, 1], names=["ta", "sol", "gas"])


@pytest.mark.parametrize("solver", ["NATIVE", "HIGHS", "CLARABEL"])
def test_minmax_with_column_bounds_closed_form(solver):
    """min max(a) (N = F0 = f_ce = 1, so F/N = a) with 145 a1 + 60 a2 + 20 a3 = M' (M' = M − ε)
    and a1 <= 0.5. Without the bound every a is M'/225 (0.667 at M = 150); with it a1 = 0.5 and
    the others share the rest at the maximum: 72.5 + 80 β = M' ⇒ β = (M' − 72.5)/80, and every
    muscle spans the joint, so the LP solution is unique (no tie-break left):
    a = (0.5, β, β). At M = 45, a = 0.2 everywhere (below the bound)."""
    res = allocate(one_joint([150.0, 45.0], RN, a_max=[0.5, 1, 1]), criterion="minmax",
                   solver=solver)
    m0 = 150.0 - DEFAULT_EPSILON
    b = (m0 - 72.5) / 80.0
    np.testing.assert_allclose(res.activations[0], [0.5, b, b], rtol=1e-12)
    np.testing.assert_allclose(res.activations[1], np.full(3, (45.0 - DEFAULT_EPSILON) / 225),
                               rtol=1e-12)
    assert res.objective[0] == pytest.approx(b, rel=1e-12)


@pytest.mark.parametrize("solver", ["NATIVE", "HIGHS", "CLARABEL"])
def test_minmax_where_a_passive_force_sets_the_maximum(solver):
    """One joint, arms r = (145, 60, 20) N·m, F0 = f_ce = 1 and muscle 1's passive force
    f_pe = 0.5 (so its load a1 + 0.5 >= 0.5 whatever it does): β* = 0.5, where the others can
    still make up to 0.5·80 = 40 N·m, so at M = 10 the row does not bind the LP (dβ*/dM = 0) and
    the tie-break alone sets the activations: min Σa² with a1 <= 0 (its box at β*) and
    60 a2 + 20 a3 = M' (M' = M − ε) gives a = M'(0, 60, 20)/4000. At M = 60 (> 40) the row
    binds: every muscle at its load limit, a_i = β − π_i, 145 (β − 0.5) + 80 β = M' ⇒
    β = (M' + 72.5)/225, dβ*/dM = 1/225."""
    n = 3
    f_pe = np.array([[0.5, 0.0, 0.0], [0.5, 0.0, 0.0]])
    prob = AllocationProblem(
        phi_q=np.ones((2, 1, 1)), chi=np.tile(RN[None, :, None], (2, 1, 1)),
        b=-np.array([[10.0], [60.0]]), f_ce=np.ones((2, n)), f_pe=f_pe, f0=np.ones(n),
        balanced=[0])
    res = allocate(prob, criterion="minmax", solver=solver)
    assert set(res.status) == {"optimal"}
    m0, m1 = 10.0 - DEFAULT_EPSILON, 60.0 - DEFAULT_EPSILON
    np.testing.assert_allclose(res.activations[0], m0 * np.array([0.0, 60.0, 20.0]) / 4000.0,
                               rtol=1e-12, atol=1e-15)
    assert res.objective[0] == pytest.approx(0.5, rel=1e-15)
    b = (m1 + 72.5) / 225.0
    np.testing.assert_allclose(res.activations[1], [b - 0.5, b, b], rtol=1e-12)
    assert res.objective[1] == pytest.approx(b, rel=1e-12)
    if solver == "NATIVE":
        assert res.certificate.y[0, 0] == 0.0
        assert res.certificate.y[1, 0] == pytest.approx(1.0 / 225.0, rel=1e-12)
        assert np.all(res.certificate.stationarity <= 1e-15)


@pytest.mark.parametrize("solver", ["NATIVE", "HIGHS"])
def test_minmax_with_an_actuator_that_pushes_both_ways(solver):
    """A muscle (50 N·m per unit, a in [0, 1]) and an actuator (10 N·m per unit, a in [−1, 1]),
    both with F/N = |a|: min max |a| with 50 a_m + 10 a_r = M'. M = 30: both at β,
    60 β = M' ⇒ β = M'/60. M = −8: the muscle cannot pull that way, the actuator alone,
    a_r = −M'/10 in magnitude (M' = 8 − ε), and the tie-break leaves the muscle at 0."""
    rn = np.array([50.0, 10.0])
    res = allocate(one_joint([30.0, -8.0], rn, a_min=[0.0, -1.0]), criterion="minmax",
                   solver=solver)
    b = (30.0 - DEFAULT_EPSILON) / 60.0
    np.testing.assert_allclose(res.activations[0], [b, b], rtol=1e-12)
    np.testing.assert_allclose(res.activations[1], [0.0, -(8.0 - DEFAULT_EPSILON) / 10.0],
                               rtol=1e-12, atol=1e-15)
    np.testing.assert_allclose(res.objective, [b, (8.0 - DEFAULT_EPSILON) / 10.0], rtol=1e-12)


def test_whole_opensim_problem_at_p3_every_frame():
    """OpenSim's gait10dof18musc static optimisation as one problem: 10 balanced coordinates,
    18 muscles (activations 0.01–1) and 10 reserve/residual actuators whose controls reach ~100
    (|FX|³ ~ 1e6 beside muscle a³ ~ 1e-3: the scaling on which OpenSim's IPOPT fails 96 of 151
    frames). NATIVE solves every frame at p = 3 with a certificate; the objective is never above
    the p = 3 objective of the p = 2 answer (an independent feasible point) and the exact-KKT
    multipliers make the relative gap vanish."""
    from pathlib import Path

    from musclealloc.studies.osim_so import build_static_optimization

    d = Path(__file__).resolve().parents[1] / "src" / "fccf" / "data" / "opensim_gait10dof18musc"
    st = build_static_optimization(d / "subject01_scaled.osim", d / "subject01_walk_IK.mot",
                                   d / "subject01_walk_grf.xml",
                                   d / "gait10dof_Reserve_Actuators.xml", mode="opensim")
    r3 = allocate(st.problem, criterion="polynomial", p=3.0, solver="NATIVE")
    assert set(r3.status) == {"optimal"}
    assert np.all(r3.certificate.rel_gap <= 1e-9)
    r2 = allocate(st.problem, criterion="quadratic", solver="NATIVE")
    assert set(r2.status) == {"optimal"}
    obj_of_p2 = (np.abs(r2.activations) ** 3).sum(axis=1)
    assert np.all(r3.objective <= obj_of_p2 * (1 + 1e-12))
    assert np.nanmax(r3.eom_residual) < 1e-6


@pytest.mark.parametrize("solver", ["NATIVE", "CLARABEL", "OSQP", "cvxpy:CLARABEL"])
def test_quadratic_reserve_penalty_closed_form(solver):
    """One muscle (R = r F = 50 N·m per unit) and a quadratic reserve, Σa² + w ρ² with
    R a + ρ = M' (M' = M − ε, the band's near edge). Lagrange: 2a = μR, 2wρ = μ, so
    μ = M' / (R²/2 + 1/(2w)), a = μR/2, ρ = μ/(2w). With w = 0.01 per (N·m)² the reserve takes
    a share on every frame (unlike L1, which uses it only past the capacity of 50 N·m):
    M = 20 → a = 0.3333, ρ = 3.333 N·m; M = 60 is past the capacity, but a = 1 is cheaper than
    the closed form's a > 1 would allow, so there a = 1, ρ = M' − 50."""
    R, w = 50.0, 0.01
    res = allocate(one_joint([20.0, 60.0], [R]), criterion="quadratic", solver=solver,
                   reserves=w, reserve_penalty="quadratic")
    assert set(res.status) == {"optimal"}
    m0 = 20.0 - DEFAULT_EPSILON
    mu = m0 / (R**2 / 2 + 1 / (2 * w))
    tol = 1e-12 if solver in ("NATIVE", "CLARABEL", "OSQP") else 1e-6  # polished / the baseline
    assert res.activations[0, 0] == pytest.approx(mu * R / 2, rel=tol)
    assert res.reserves[0, 0] == pytest.approx(mu / (2 * w), rel=tol)
    # M = 60: a = μR/2 would be 60/(50 + 1/(0.01·50))·... > 1, so a = 1 and the reserve the rest
    m1 = 60.0 - DEFAULT_EPSILON
    assert m1 / (R**2 / 2 + 1 / (2 * w)) * R / 2 > 1.0
    assert res.activations[1, 0] == pytest.approx(1.0, rel=tol)
    assert res.reserves[1, 0] == pytest.approx(m1 - R, rel=tol)
    if solver == "NATIVE":
        assert np.all(res.certificate.rel_gap <= 1e-12)
        assert res.extra["reserve_penalty"] == "quadratic"


def test_quadratic_reserves_several_rows_match_clarabel():
    """m = 3 rows, p = 3, quadratic reserves on random problems some of whose moments exceed the
    muscles' capacity: the native answer equals CLARABEL's polished one and, independently, the
    objective of the raw CLARABEL solve (cvxpy, tight tolerances) to 1e-8."""
    rng = np.random.default_rng(11)
    nf, m, n = 5, 3, 9
    B = rng.normal(size=(nf, m, n)) * 20
    t = np.einsum("fjn,fn->fj", B, rng.uniform(0, 1.4, (nf, n)))
    w = 0.05
    prob = SeparableProblem(B=B, lo=t - 1e-4, hi=t + 1e-4, p=3.0, w=np.ones((nf, n)),
                            lb=np.zeros((nf, n)), ub=np.ones((nf, n)), reserve_weight=w,
                            reserve_quadratic=True)
    out = solve_separable(prob)
    assert set(out.status) == {"optimal"} and np.all(out.certificate.rel_gap <= 1e-12)
    for k in range(nf):
        a, r = cp.Variable(n), cp.Variable(m)
        cons = [a >= 0, a <= 1, B[k] @ a + r >= prob.lo[k], B[k] @ a + r <= prob.hi[k]]
        pr = cp.Problem(cp.Minimize(cp.sum(cp.power(a, 3)) + w * cp.sum_squares(r)), cons)
        pr.solve(solver="CLARABEL", tol_gap_abs=1e-12, tol_gap_rel=1e-12)
        assert out.certificate.primal[k] == pytest.approx(pr.value, rel=1e-8)
    with pytest.raises(AllocationError, match="quadratic"):
        allocate(one_joint([10.0], RN), criterion="minmax", reserves=1.0,
                 reserve_penalty="quadratic")


def test_public_api_names_resolve():
    """Every name ``musclealloc.__all__`` lists resolves to the object of its module (the API is
    imported on first use, so ``import musclealloc`` stays cheap)."""
    import musclealloc
    import musclealloc.allocation.native as native_mod

    for name in musclealloc.__all__:
        assert getattr(musclealloc, name) is not None, name
    assert musclealloc.solve_separable is native_mod.solve_separable
    with pytest.raises(AttributeError, match="no attribute 'nope'"):
        musclealloc.nope  # noqa: B018


def test_minmax_two_joints_hand_worked():
    """Two joints, four muscles with F/N = a (α = 1, π = 0), bands t ± δ (δ = 1e-4)::

            joint 1 (t1 = 0.6)        joint 2 (t2 = 1.0)
          a1 ──┐                   ┌── a3
          a4 ──┤── a2 (spans both) ┤
               └───────────────────┘

        joint 1: a1 + a2 + a4 ∈ [0.6 − δ, 0.6 + δ]      joint 2: a2 + a3 ∈ [1 − δ, 1 + δ]

    Joint 2 alone needs a2 + a3 >= 1 − δ with both <= β, so β* = (1 − δ)/2 with a2 = a3 = β*;
    joint 1 is then met with room to spare (its multiplier is 0), a1 + a4 ∈ [0.1 − δ/2 ± δ]: the
    least Σa² takes the smallest, split evenly, a1 = a4 = (0.6 − δ − β*)/2. LP duality:
    dβ*/dt2 = 1/2, dβ*/dt1 = 0."""
    from musclealloc.allocation.minmax import MinMaxProblem, solve_minmax

    d = 1e-4
    B = np.array([[[1.0, 1.0, 0.0, 1.0], [0.0, 1.0, 1.0, 0.0]]])
    t = np.array([[0.6, 1.0]])
    prob = MinMaxProblem(B=B, lo=t - d, hi=t + d, alpha=np.ones((1, 4)), pi=np.zeros((1, 4)),
                         lb=np.zeros((1, 4)), ub=np.ones((1, 4)))
    out = solve_minmax(prob)
    b = (1.0 - d) / 2.0
    assert out.status[0] == "optimal"
    assert out.beta[0] == pytest.approx(b, rel=1e-15)
    r = (0.6 - d - b) / 2.0
    np.testing.assert_allclose(out.a[0], [r, b, b, r], rtol=1e-14)
    np.testing.assert_allclose(out.certificate.y[0], [0.0, 0.5], rtol=1e-14, atol=1e-15)
    assert out.certificate.rel_gap[0] <= 1e-15


def _reference_minmax_at(B, lo, hi, alpha, pi, lb, ub, tol):
    """β* by HiGHS (LP), then the least Σa² at β* through cvxpy by HiGHS's QP solver (an active
    set method) and by CLARABEL (interior point, gaps 1e-14): the feasible answer with the lower
    Σa² is the reference (either can miss on a face this thin: HiGHS by ~1e-9 in Σa², CLARABEL
    by ~1e-7 in activations). An independent formulation (the load as cp.abs)."""
    n = B.shape[1]
    a, b = cp.Variable(n), cp.Variable()
    cons = [a >= lb, a <= ub, B @ a >= lo, B @ a <= hi,
            cp.multiply(alpha, cp.abs(a)) + pi <= b]
    cp.Problem(cp.Minimize(b), cons).solve(solver="HIGHS")
    beta = float(b.value)
    best = None
    for solver, opts in (("HIGHS", {"primal_feasibility_tolerance": 1e-10,
                                    "dual_feasibility_tolerance": 1e-10}), ("HIGHS", {}),
                         ("CLARABEL", {"tol_gap_abs": 1e-14, "tol_gap_rel": 1e-14,
                                       "tol_feas": 1e-14})):
        a2 = cp.Variable(n)
        load = cp.abs(a2) if np.any(lb < 0) else a2
        cons = [a2 >= lb, a2 <= ub, B @ a2 >= lo, B @ a2 <= hi,
                cp.multiply(alpha, load) + pi <= beta]
        try:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                cp.Problem(cp.Minimize(cp.sum_squares(a2)), cons).solve(solver=solver, **opts)
        except cp.error.SolverError:
            continue
        v = a2.value
        if v is None:
            continue
        s = B @ v
        feas = max(np.max(lo - s), np.max(s - hi), np.max(alpha * np.abs(v) + pi) - beta,
                   np.max(lb - v), np.max(v - ub))
        if feas <= tol and (best is None or v @ v < best @ best):
            best, best_feas = v, max(feas, 0.0)
    return (beta, best, best_feas) if best is not None else (beta, None, None)


def _reference_minmax(B, lo, hi, alpha, pi, lb, ub):
    """:func:`_reference_minmax_at` to 1e-9 of the bounds at β*; on a face so thin that no
    reference solver gets there (seed 14047, m 5, extra 5: every one off by 1e-9 to 1e-8), to
    1e-7, said by the third value (the tolerance it met); the fourth is the reference's own
    largest constraint violation (0 for a feasible point)."""
    for tol in (1e-9, 1e-7):
        beta, best, feas = _reference_minmax_at(B, lo, hi, alpha, pi, lb, ub, tol)
        if best is not None:
            return beta, best, tol, feas
    return beta, None, None, None


def _sum_sq_slack(a: np.ndarray, feas: float) -> float:
    """How far below the least Σa² a reference answer that violates its constraints by
    ``feas`` may lie, to first order: each violated constraint moves the optimum by its
    multiplier times the violation, and the multipliers of the bounds on a (lb, ub, the β* load
    α|a| + π <= β* over α >= 0.5) are at most the gradient 2|a| <= 2 (a <= 1) over α, so at most
    4 per column; the balanced rows' are smaller here (|B| ~ 30 per unit activation). Twice
    that: ``8 n feas``. (Seed 3233, m 3: a reference 3.0e-10 infeasible undercut NATIVE's
    exact, feasible answer by 4.0e-10, 8.7e-10 relative.)"""
    return 8.0 * a.size * feas


def _random_minmax(seed, m, extra, signed, passive):
    """A random feasible min/max problem of 3 frames (see the test below)."""
    from musclealloc.allocation.minmax import MinMaxProblem

    rng = np.random.default_rng(seed)
    n = 2 * m + extra
    nf = 3
    B = rng.normal(size=(nf, m, n)) * 30 * (rng.uniform(size=(nf, m, n)) < 0.6)
    # independent rows (dependent ones, a degenerate dual, are tested in test_allocation)
    B[:, :, :m] += 30 * np.eye(m)[None]
    lb = np.zeros((nf, n))
    if signed:
        lb[:, :2] = -1.0
    ub = np.ones((nf, n))
    t = np.einsum("fjn,fn->fj", B, rng.uniform(0.5 * lb, 0.6, (nf, n)))
    alpha = rng.uniform(0.5, 1.2, (nf, n))
    pi = rng.uniform(0, 0.05, (nf, n)) if passive else np.zeros((nf, n))
    return MinMaxProblem(B=B, lo=t - 1e-4, hi=t + 1e-4, alpha=alpha, pi=pi, lb=lb, ub=ub)


def test_native_minmax_certifies_every_random_frame():
    """Over 200 seeded random problems (600 frames, m = 2..5 rows, 4..20 columns, signed and
    passive variants drawn per problem) NATIVE certifies every frame itself (measured: all 3000
    frames of 1000 problems; a frame it could not certify would say ``solver_error`` and go to
    the LP fallback in ``allocate``)."""
    from musclealloc.allocation.minmax import solve_minmax

    bad = total = 0
    for seed in range(200):
        r = np.random.default_rng(10_000 + seed)
        prob = _random_minmax(seed, int(r.integers(2, 6)), int(r.integers(0, 11)),
                              bool(r.integers(2)), bool(r.integers(2)))
        out = solve_minmax(prob)
        assert set(out.status) <= {"optimal", "solver_error"}
        bad += int(np.sum(out.status != "optimal"))
        total += len(out.status)
    assert bad == 0, (bad, total)


@settings(max_examples=20, deadline=None)
@given(seed=st.integers(0, 2**31 - 1), m=st.integers(2, 5), extra=st.integers(0, 10),
       signed=st.booleans(), passive=st.booleans())
@example(seed=14047, m=5, extra=5, signed=False, passive=False)  # (the reference's thin face)
@example(seed=3233, m=3, extra=0, signed=False, passive=True)  # (the reference 3e-10 infeasible)
def test_native_minmax_equals_highs_on_random_problems(seed, m, extra, signed, passive):
    """Random feasible min/max problems with several balanced rows (moments of random
    activations, 40 % of the muscle–row pairs spanned, some actuator columns in [−1, 1], passive
    loads π up to 0.05): the native β* equals HiGHS's LP optimum to 1e-8; its tie-break Σa² is
    never above the reference least-Σa² answer at that β* (:func:`_reference_minmax`) and the
    activations equal it to 1e-7 (the reference's accuracy on this thin face: ~2e-8 seen); the
    certificate is tight (the exact LP dual function equals β*). A frame NATIVE cannot certify
    says so (status ``solver_error``; :func:`~musclealloc.allocation.core.allocate` then solves it
    by the LP fallback): such frames are rare (see the test before this one) and every frame it
    calls optimal is checked here."""
    prob = _random_minmax(seed, m, extra, signed, passive)
    B, alpha, pi, lb, ub = prob.B, prob.alpha, prob.pi, prob.lb, prob.ub
    nf = B.shape[0]
    from musclealloc.allocation.minmax import solve_minmax

    out = solve_minmax(prob)
    assert set(out.status) <= {"optimal", "solver_error"}
    ok = out.status == "optimal"
    assert ok.sum() >= nf - 1
    assert np.all(out.certificate.rel_gap[ok] <= 1e-11)
    for k in np.flatnonzero(ok):
        beta, a, tol, feas = _reference_minmax(B[k], prob.lo[k], prob.hi[k], alpha[k], pi[k],
                                               lb[k], ub[k])
        assert out.beta[k] == pytest.approx(beta, rel=1e-8)
        # never a worse tie-break than the reference (both feasible at β*), and the same point
        # to the reference's own accuracy on this thin face; where the reference met its
        # bounds to 1e-7 only (it may then undercut the least Σa² by ~1e-6), NATIVE's answer
        # is feasible at β* to 1e-9 and within 1e-5 of it
        a_n = out.a[k]
        if tol == 1e-9:
            assert a_n @ a_n <= (a @ a) * (1.0 + 1e-10) + _sum_sq_slack(a, feas)
            np.testing.assert_allclose(a_n, a, atol=1e-7)
        else:
            s_n = B[k] @ a_n
            assert max(np.max(prob.lo[k] - s_n), np.max(s_n - prob.hi[k]),
                       np.max(alpha[k] * np.abs(a_n) + pi[k]) - out.beta[k],
                       np.max(lb[k] - a_n), np.max(a_n - ub[k])) <= 1e-9
            assert a_n @ a_n <= (a @ a) * (1.0 + 1e-5)
            np.testing.assert_allclose(a_n, a, atol=1e-4)


def _bench_synthetic():
    """The synthetic problem generator of ``benchmarks/bench_allocation.py`` (section 4)."""
    from tool_scripts import load_script

    return load_script("benchmarks/bench_allocation.py").synthetic


@pytest.mark.parametrize(("n_m", "m", "frames"), [(18, 10, [7]), (50, 10, [33]),
                                                  (200, 14, [23, 40, 42])])
def test_minmax_frames_that_fell_back_are_certified_natively(n_m, m, frames):
    """Frames of the benchmark's min/max section (``synthetic(70, n_m, m)``, seed 0 except 18 ×
    10, seed 7) that NATIVE used to leave to its LP fallback: the old interior point replaced
    each band by its middle and read the partition from slack > multiplier, which is not scale
    free (a muscle whose few arms are small has a small reduced cost and was called free), and
    a row inside its thin band (2ε) keeps a multiplier μ/ε on the usual central path. Now every
    one is certified by NATIVE itself, and it agrees with an independent formulation
    (:func:`_reference_minmax`: HiGHS's LP through cvxpy for β*, then the least Σa² at β* by a
    QP, on the balanced multipliers λ_j = b_j + Σ χ_ij a_i directly): β* to 1e-9, the
    tie-break's Σa² never above the reference's and the activations to the reference's own
    accuracy on this thin face (1e-7); the KKT residuals are at rounding."""
    seed = 7 if n_m == 18 else 0
    prob = _bench_synthetic()(70, n_m, m, seed=seed).subset(frames)
    res = allocate(prob, criterion="minmax", solver="NATIVE")
    assert set(res.status) == {"optimal"}
    assert not any("fallback" in r for r in res.raw_status), res.raw_status
    cert = res.certificate
    assert np.all(cert.rel_gap <= 1e-12)
    assert np.all(cert.stationarity <= 1e-12)
    assert np.all(cert.band_residual <= 1e-12 * np.abs(prob.b).max())
    for k in range(len(frames)):
        # Φ = I: λ = b + χᵀa, the first m multipliers balanced (|λ_j| <= ε); α = f_ce/F0
        B = prob.chi[k, :, :m].T
        lo, hi = -DEFAULT_EPSILON - prob.b[k, :m], DEFAULT_EPSILON - prob.b[k, :m]
        beta, a, tol, feas = _reference_minmax(B, lo, hi, prob.f_ce[k] / prob.f0,
                                               prob.f_pe[k] / prob.f0, np.zeros(n_m),
                                               np.ones(n_m))
        assert tol == 1e-9
        assert res.objective[k] == pytest.approx(beta, rel=1e-9)
        a_n = res.activations[k]
        assert a_n @ a_n <= (a @ a) * (1.0 + 1e-10) + _sum_sq_slack(a, feas)
        np.testing.assert_allclose(a_n, a, atol=1e-7)


def test_osim_minmax_with_actuators_as_columns():
    """OpenSim's gait10dof18musc static optimisation as one min/max problem: 10 balanced
    coordinates, 18 muscles (activations 0.01–1) and the reserve/residual actuators as signed
    columns (their load |control|). NATIVE certifies every one of the 151 frames itself (no LP
    fallback), and its β* equals the HiGHS path's (LP + exact polish) to 1e-8."""
    from pathlib import Path

    from musclealloc.studies.osim_so import build_static_optimization

    d = Path(__file__).resolve().parents[1] / "src" / "fccf" / "data" / "opensim_gait10dof18musc"
    stu = build_static_optimization(d / "subject01_scaled.osim", d / "subject01_walk_IK.mot",
                                    d / "subject01_walk_grf.xml",
                                    d / "gait10dof_Reserve_Actuators.xml", mode="opensim")
    res = allocate(stu.problem, criterion="minmax", solver="NATIVE")
    assert set(res.status) == {"optimal"}
    assert not any("fallback" in r for r in res.raw_status)
    assert np.all(res.certificate.rel_gap <= 1e-11)
    ref = allocate(stu.problem.subset(slice(0, 151, 15)), criterion="minmax", solver="HIGHS")
    np.testing.assert_allclose(res.objective[::15], ref.objective, rtol=1e-8)


@pytest.mark.parametrize("solver", ["NATIVE", "HIGHS", "cvxpy:CLARABEL", "cvxpy:HIGHS"])
def test_minmax_tie_break_is_the_same_for_every_solver(solver):
    """One joint, M = 10 N·m, three muscles of 50, 30 and 10 N·m per unit activation (F0 =
    f_ce = 1000 N), the third with a passive force of 500 N: its load is at least 0.5, so
    β* = 0.5, and muscles 1 and 2 may take any a ≤ 0.5 with 50 a₁ + 30 a₂ = M' (M' = M − ε): the
    LP is degenerate. The tie-break's least Σa² is, by hand, a₃ = 0 and a_i = χ_i M'/(χ₁² + χ₂²)
    = (0.14706, 0.08824). The cvxpy path (cvxpy:NAME) had ignored tie_break and returned the
    LP's vertex."""
    chi = np.array([50.0, 30.0, 10.0])
    prob = AllocationProblem(phi_q=np.ones((1, 1, 1)), chi=chi[None, :, None],
                             b=np.array([[-10.0]]), f_ce=np.full((1, 3), 1000.0),
                             f_pe=np.array([[0.0, 0.0, 500.0]]), f0=np.full(3, 1000.0),
                             balanced=[0])
    m = 10.0 - DEFAULT_EPSILON
    want = np.array([chi[0] * m, chi[1] * m, 0.0]) / (chi[0] ** 2 + chi[1] ** 2)
    res = allocate(prob, criterion="minmax", solver=solver)
    assert res.status.tolist() == ["optimal"]
    tol = 1e-12 if not solver.startswith("cvxpy:") else 2e-6  # exact / the interior-point baseline
    np.testing.assert_allclose(res.activations[0], want, atol=tol)
    assert res.objective[0] == pytest.approx(0.5, rel=1e-6)
