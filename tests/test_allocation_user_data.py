"""The allocation API on a researcher's own small problems (QA round 4): each case is one
joint (or two) whose answer is derived by hand in its docstring.

The one-joint problems: muscles ``i`` with moment arms ``r_i`` (m) and ``F0_i = f_ce_i`` (N),
no passive force, ``Φ_q = [1]``, so the balanced multiplier is ``λ = −M + Σ χ_i a_i`` with
``χ_i = r_i F0_i`` (N·m per unit activation) and the muscles must make ``M − ε`` (the band's
near edge, ``ε`` = ``DEFAULT_EPSILON``)::

        M (N·m)
    ────●──────── elbow          Σ χ_i a_i = M − ε,   0 <= a_i <= a_max_i
        │ r_1, r_2, ...
"""

from __future__ import annotations

import warnings

import numpy as np
import pytest

from musclealloc.allocation.core import DEFAULT_EPSILON, allocate
from musclealloc.allocation.native import SeparableProblem, solve_separable
from musclealloc.allocation.problem import AllocationProblem
from musclealloc.allocation.solvers import InaccurateSolutionWarning
from musclealloc.exceptions import AllocationError, SolverError

EPS = DEFAULT_EPSILON


def one_joint(moments, r=(0.05, 0.03), f0=(1000.0, 1000.0), **kw) -> AllocationProblem:
    r, f0 = np.asarray(r, float), np.asarray(f0, float)
    m = np.atleast_1d(np.asarray(moments, float))
    n_f = len(m)
    return AllocationProblem(phi_q=np.ones((n_f, 1, 1)),
                             chi=np.tile((r * f0)[None, :, None], (n_f, 1, 1)),
                             b=-m[:, None], f_ce=np.tile(f0, (n_f, 1)),
                             f_pe=np.zeros((n_f, len(r))), f0=f0, balanced=[0], **kw)


# ---------------------------------------------------------------------------- exponents
def test_an_answer_that_misses_its_band_is_not_optimal():
    """Σ a^160 for 0.5 N·m with χ = (50, 30) N·m: the optimum has a ≈ 0.0063 each, whose
    a^159 ≈ 1e-350 underflows; the closed form's dual y = p a^{p−1}/χ is then 0, every
    activation 0 and the band missed by the whole 0.5 − ε N·m. That frame is not optimal
    (``solver_error`` from the closed form; the conic fallback's answer then balances the
    joint); the same problem at p = 100 is solved exactly (a^99 ~ 1e-218 is still a double)."""
    prob = one_joint([0.5])
    sep = SeparableProblem(B=np.array([[[50.0, 30.0]]]), lo=np.array([[0.5 - EPS]]),
                           hi=np.array([[0.5 + EPS]]), p=160.0, w=np.ones((1, 2)),
                           lb=np.zeros((1, 2)), ub=np.ones((1, 2)))
    out = solve_separable(sep)
    assert out.status.tolist() == ["solver_error"]
    assert out.certificate.band_residual[0] == pytest.approx(0.5 - EPS)
    # (the conic fallback's answer, which the exact solve cannot confirm here: uncertified)
    with pytest.warns(InaccurateSolutionWarning):
        res = allocate(prob, criterion="polynomial", p=160.0)
    assert res.status.tolist() == ["optimal_inaccurate"] and "fallback" in res.raw_status[0]
    assert "uncertified" in res.raw_status[0]
    assert 0.5 - EPS - 1e-9 <= res.activations[0] @ [50.0, 30.0] <= 0.5 + EPS + 1e-9
    assert np.isnan(res.certificate.band_residual[0])  # (not the failed attempt's)
    exact = allocate(prob, criterion="polynomial", p=100.0)
    # Lagrange: 100 a_i^99 = μ χ_i  =>  a_i ∝ χ_i^(1/99), Σ χ_i a_i = 0.5 − ε
    a = np.array([50.0, 30.0]) ** (1 / 99)
    a *= (0.5 - EPS) / (a @ [50.0, 30.0])
    np.testing.assert_allclose(exact.activations[0], a, rtol=1e-12)
    assert exact.raw_status[0] == "native min sum(a^100): optimal (closed form)"


# ---------------------------------------------------------------------------- infeasible
def test_an_infeasible_frame_is_infeasible_whatever_the_solver_returned():
    """Five muscles, χ = r F0 = (50, 60, 10, 60, −24) N·m with a_max = (1, 1, 0.3, 0.5, 1) and
    a_min = 0.1 on the second: at most 50 + 60 + 3 + 30 = 143 N·m of flexion (the last muscle
    only extends) against 170 − ε required. SCS stops at its iteration cap with an answer 51
    N·m off the band (it had been kept as optimal_inaccurate); the exact solve says
    infeasible, and so does the frame, with the shortfall of every solver: the elbow (row 0),
    upwards (+1), 170 − ε required, 143 available."""
    r, f0 = np.array([0.05, 0.03, 0.02, 0.04, -0.03]), np.array([1000, 2000, 500, 1500, 800.0])
    prob = one_joint([170.0], r=r, f0=f0, a_min=[0, 0.1, 0, 0, 0], a_max=[1, 1, 0.3, 0.5, 1])
    for solver in ("SCS", "CLARABEL", "ECOS", None):
        res = allocate(prob, criterion="polynomial", p=4.0, solver=solver)
        c = res.certificate
        assert res.status.tolist() == ["infeasible"], (solver, res.raw_status)
        assert np.isnan(res.activations).all()
        assert (c.shortfall_joint[0], c.shortfall_direction[0]) == (0, 1), solver
        assert c.required[0] == pytest.approx(170.0 - EPS, rel=1e-12)
        assert c.capacity[0] == pytest.approx(143.0, rel=1e-12)


@pytest.mark.parametrize("solver", ["CLARABEL", "SCS", "ECOS", "OSQP", None])
def test_every_solver_names_the_shortfall(solver):
    """χ = (50, 30) N·m: 80 N·m at most; 10 N·m is met, 90 N·m is short by 10 (required
    90 − ε, capacity 80, flexion): the shortfall fields of NATIVE for every solver (the conic
    solvers had left them empty)."""
    res = allocate(one_joint([10.0, 90.0]), criterion="quadratic", solver=solver)
    c = res.certificate
    assert res.status.tolist() == ["optimal", "infeasible"]
    assert c.shortfall_joint.tolist() == [-1, 0] and c.shortfall_direction.tolist() == [0, 1]
    assert c.required[1] == pytest.approx(90.0 - EPS, rel=1e-12) and c.capacity[1] == 80.0


# ---------------------------------------------------------------------------- min/max
@pytest.mark.parametrize("solver", [None, "HIGHS", "CLARABEL"])
def test_minmax_with_a_row_no_muscle_spans(solver):
    """Two balanced rows, Φ_q = I: the muscles (χ = 50 and 30 N·m) span row 0 only, which
    needs 10 N·m; row 1 needs nothing and no muscle spans it. min/max: equal activations
    β = (10 − ε)/80 (a numpy reduction over an empty set of free muscles had raised). The
    native min/max does not certify a row no muscle spans: the frame is solved by the LP and
    QP fallback (HiGHS + CLARABEL; with CLARABEL's own LP, its accuracy)."""
    chi = np.zeros((1, 2, 2))
    chi[0, :, 0] = [50.0, 30.0]
    prob = AllocationProblem(phi_q=np.eye(2)[None], chi=chi, b=[[-10.0, 0.0]],
                             f_ce=np.full((1, 2), 1e3), f_pe=np.zeros((1, 2)),
                             f0=np.full(2, 1e3), balanced=[0, 1])
    res = allocate(prob, criterion="minmax", solver=solver)
    assert res.status.tolist() == ["optimal"]
    np.testing.assert_allclose(res.activations[0], (10.0 - EPS) / 80.0,
                               rtol=1e-6 if solver == "CLARABEL" else 1e-9)


def test_minmax_counts_the_muscles_at_their_upper_bound():
    """χ = (50, 30, 20) N·m, the third capped at a_max = 0.5 (10 N·m). 10 N·m: β = 10/100 =
    0.1 each, none at its bound. 85 N·m: the capped muscle gives 10, the other two 75/80 =
    0.9375 each; one muscle at its upper bound (the tie-break's common load is not a bound:
    all three had been counted)."""
    prob = one_joint([10.0, 85.0], r=(0.05, 0.03, 0.02), f0=(1e3,) * 3, a_max=[1, 1, 0.5])
    for solver in (None, "HIGHS"):
        res = allocate(prob, criterion="minmax", epsilon=0.0, solver=solver)
        np.testing.assert_allclose(res.activations, [[0.1] * 3, [0.9375, 0.9375, 0.5]],
                                   rtol=1e-12)
        assert res.certificate.n_saturated.tolist() == [0, 1], solver


def test_minmax_with_reserves_says_who_solved_it():
    """min/max with reserves under NATIVE: the LP is HiGHS's (raw status), with no native
    certificate. 10 N·m: β = (10 − ε)/80; 100 N·m: every muscle at 1 and the reserve makes
    100 − ε − 80 N·m."""
    res = allocate(one_joint([10.0, 100.0]), criterion="minmax", reserves=True)
    np.testing.assert_allclose(res.activations, [[(10 - EPS) / 80] * 2, [1.0, 1.0]], rtol=1e-9)
    assert res.reserves[1, 0] == pytest.approx(20.0 - EPS, rel=1e-9)
    assert all(r.startswith("native min/max with reserves: the LP solved by HIGHS (")
               for r in res.raw_status)


# ---------------------------------------------------------------------------- bad input
def test_bad_problems_and_settings_are_one_line_errors():
    prob = one_joint([10.0])
    cases = [
        (AllocationError, lambda: one_joint([10.0], weights=[1, 2, 3]),
         "weights must be one number or have shape (n_m,) = (2,) (one per muscle, from chi), "
         "got shape (3,)"),
        (AllocationError, lambda: one_joint([10.0], a_max=[[1, 1]]),
         "a_max must be one number or have shape (n_m,) = (2,) (one per muscle, from chi), "
         "got shape (1, 2)"),
        (AllocationError, lambda: AllocationProblem(
            phi_q=np.ones((3, 1, 1)), chi=np.zeros((3, 0, 1)), b=np.zeros((3, 1)),
            f_ce=np.zeros((3, 0)), f_pe=np.zeros((3, 0)), f0=np.zeros(0), balanced=[0]),
         "chi has no muscles (shape[1] == 0): at least one muscle (or actuator column) is "
         "needed"),
        (SolverError, lambda: allocate(prob, solver_settings=[1, 2]),
         "solver_settings must be a mapping {setting: value}, got list [1, 2]"),
        (SolverError, lambda: allocate(prob, solver_settings={"max_iterr": 10}),
         "solver NATIVE takes no settings (got 'max_iterr'): its tolerances are fixed"),
        (SolverError, lambda: allocate(prob, solver="CLARABEL",
                                       solver_settings={"max_iter": "abc"}),
         "invalid CLARABEL setting 'max_iter' = 'abc': "),
    ]
    for exc, call, text in cases:
        with pytest.raises(exc) as err:
            call()
        msg = str(err.value)
        assert text in msg and "\n" not in msg, msg
    with pytest.raises(SolverError) as err:
        allocate(prob, criterion="quadratic", solver="OSQP", solver_settings={"max_iter": "x"})
    assert str(err.value).startswith("invalid OSQP settings {'max_iter': 'x'}: ")
    assert "\n" not in str(err.value)
    # p is ignored by min/max (it had divided by p = 0)
    res = allocate(prob, criterion="minmax", p=0, solver="HIGHS")
    np.testing.assert_allclose(res.activations[0], (10.0 - EPS) / 80.0, rtol=1e-9)


def test_result_tables_hold_the_results_arrays():
    """``AllocationResult.tables()`` / ``to_dataframe``: one row per frame, the result's own
    arrays column by column (activations, forces in N, the frames' status, objective, residual,
    certificate), ``time_s`` first from the problem's times; another table name is one line."""
    from musclealloc.studies.analysis import analyse_gait

    prob = analyse_gait(criteria=()).problem
    res = allocate(prob, criterion="cubic")
    t = res.tables(lambdas=True)
    assert list(t) == ["activations", "forces", "frames", "lambdas"]
    names = list(res.muscle_names)
    np.testing.assert_array_equal(t["activations"]["time_s"], prob.time)
    np.testing.assert_array_equal(t["activations"][names].to_numpy(), res.activations)
    np.testing.assert_array_equal(res.to_dataframe("forces")[names].to_numpy(), res.forces)
    fr = res.to_dataframe()
    assert fr["status"].tolist() == res.status.tolist()
    np.testing.assert_array_equal(fr["objective"], res.objective)
    np.testing.assert_array_equal(fr["rel_duality_gap"], res.certificate.rel_gap)
    np.testing.assert_array_equal(t["lambdas"][list(res.multiplier_names)].to_numpy(),
                                  res.lambdas)
    with pytest.raises(AllocationError) as err:
        res.to_dataframe("activation")
    assert str(err.value) == ("to_dataframe: unknown table 'activation' (use 'activations', "
                              "'forces', 'frames', 'lambdas')")


def test_rounding_of_a_muscle_that_spans_no_joint_is_zero():
    """min/max with 2 balanced rows (shoulder, elbow) and brachialis, biceps, triceps, as a
    user's arm gives them after the elimination: the triceps, which does not cross the
    shoulder, has B = 4.2e-15 there (rounding). Worked by hand (B_ZERO_RTOL takes it as 0):
    the shoulder row holds only the biceps, so β* = α₂ a₂ with a₂ = (M₀ − ε)/B₀₁; the elbow row
    is then met by the brachialis and the triceps (loads within β*), the least a₁² + a₃² at
    a₁ = 0 and the triceps at the band's edge nearest 0, a₃ = (B₁₁ a₂ − M₁ − ε)/|B₁₃|. The
    rounding had fixed the triceps at the end of its box, β*/α₃ = 0.562 (brachialis 0.026),
    Σa² 0.321 for 0.243, in a frame certified optimal."""
    eps = DEFAULT_EPSILON
    B = np.array([[0.0, 81.515642097991815, 4.2176498018008395e-15],
                  [19.389007991278604, 86.745951187871043, -6.7973548126956898]])
    M = np.array([5.570317928831812, 2.6082963557766668])
    alpha = np.array([0.7531225188875436, 1.1859139414514985, 0.1442132539801643])
    prob = AllocationProblem(phi_q=np.eye(2)[None], chi=B.T[None], b=-M[None],
                             f_ce=1000.0 * alpha[None], f_pe=np.zeros((1, 3)),
                             f0=np.full(3, 1000.0), balanced=[0, 1])
    a2 = (M[0] - eps) / B[0, 1]
    a3 = (B[1, 1] * a2 - M[1] - eps) / -B[1, 2]
    for solver in ("NATIVE", "HIGHS", "CLARABEL"):
        res = allocate(prob, criterion="minmax", solver=solver)
        assert res.status.tolist() == ["optimal"], solver
        np.testing.assert_allclose(res.activations[0], [0.0, a2, a3], rtol=0, atol=1e-9)
        assert res.objective[0] == pytest.approx(alpha[1] * a2, rel=1e-12)


def test_a_huge_arm_does_not_zero_the_other_muscles_arms():
    """One joint, M = 2.3 N·m; muscle 0 pushes the wrong way with an arm of χ = −1e15 N·m,
    muscles 1 and 2 help with χ = 27.5 and 18.8. Worked by hand: muscle 0 stays at 0, and
    min Σa³ with χ₁a₁ + χ₂a₂ = M − ε gives 3a_i² = yχ_i, so a_i = √χ_i (M − ε)/Σ_j χ_j^{3/2};
    min/max (loads a_i, F0 = f_ce) gives a₁ = a₂ = β* = (M − ε)/(χ₁ + χ₂). The rounding rule
    had zeroed every entry ≤ 1e-12 of the row's largest (1e15): both helpers, so the frame was
    "infeasible" with a capacity of 0."""
    chi = np.array([-1e15, 27.5, 18.8])
    prob = one_joint([2.3], r=chi / 1000.0, f0=(1000.0,) * 3)
    need = 2.3 - EPS
    a_cubic = np.sqrt(chi[1:]) * need / (chi[1:] ** 1.5).sum()
    res = allocate(prob, criterion="cubic")
    assert res.status.tolist() == ["optimal"]
    np.testing.assert_allclose(res.activations[0], [0.0, *a_cubic], rtol=1e-12, atol=1e-15)
    beta = need / chi[1:].sum()
    res = allocate(prob, criterion="minmax")
    assert res.status.tolist() == ["optimal"]
    np.testing.assert_allclose(res.activations[0], [0.0, beta, beta], rtol=1e-12, atol=1e-15)
    assert res.objective[0] == pytest.approx(beta, rel=1e-12)


def _two_rows(big: float | None) -> AllocationProblem:
    """Two balanced rows (Φ_q = I), four muscles with arms of ~30 N·m (seeded), muscle 0's on
    row 0 replaced by ``big`` (None: muscle 0 left out)."""
    rng = np.random.default_rng(0)
    chi = rng.uniform(-30, 30, (3, 4, 2))[:1]  # (the first of three frames drawn)
    b = rng.uniform(-10, 10, (3, 2))[:1]
    if big is None:
        chi = chi[:, 1:]
    else:
        chi[0, 0, 0] = big
    n = chi.shape[1]
    return AllocationProblem(phi_q=np.eye(2)[None], chi=chi, b=b, f_ce=np.full((1, n), 1000.0),
                             f_pe=np.zeros((1, n)), f0=np.full(n, 1000.0), balanced=[0, 1])


def test_a_huge_arm_at_zero_activation_does_not_clear_a_missed_band():
    """Two rows; muscle 0's arm on row 0 is 1e12 N·m and, with this seed, pushes against the
    row's moment, so the min/max answer leaves it at 0: the answer is that of the same problem
    without muscle 0 (a different problem, well scaled, solved exactly). The native min/max
    had returned β = 0.060 for 0.425 as optimal with the band missed by 3.8 N·m: the band test
    was relative to max|B| max|a| = 1e12, though muscle 0, at a = 0, adds nothing to the
    moment. Judged against the terms the moment sums (`moment_scale`) the frame is not
    certified and goes to the LP fallback, which finds the answer."""
    ref = allocate(_two_rows(None), criterion="minmax")
    assert ref.status.tolist() == ["optimal"]
    res = allocate(_two_rows(1e12), criterion="minmax")
    assert res.status.tolist() == ["optimal"]
    np.testing.assert_allclose(res.activations[0], [0.0, *ref.activations[0]], atol=1e-8)
    assert res.objective[0] == pytest.approx(ref.objective[0], rel=1e-8)
    assert res.bound_violation[0] <= 1e-9


def test_moment_scale_counts_the_terms_of_the_moment():
    """Σ|B_i a_i| + the band's edge, per row, the largest row: row 0 |1e12·0| + |30·0.5| +
    |−20·0.1| + 3 = 20, row 1 |1·0| + |2·0.5| + |4·0.1| + 7 = 8.4, so 20."""
    from musclealloc.allocation.native import moment_scale

    B = np.array([[[1e12, 30.0, -20.0], [1.0, 2.0, 4.0]]])
    a = np.array([[0.0, 0.5, 0.1]])
    got = moment_scale(B, a, np.array([[-3.0, 7.0]]), np.array([[1.0, 7.5]]))
    np.testing.assert_allclose(got, [20.0], rtol=1e-15)


def test_a_model_highs_refuses_is_a_solver_error_not_a_crash():
    """An arm of 1e16 N·m is beyond HiGHS's largest matrix value (1e15): it refuses the model
    and would then report its empty model solved (kModelEmpty, no solution), which had crashed
    the allocation. The frame is now a solver_error that names the refusal."""
    res = allocate(_two_rows(1e16), criterion="minmax", solver="HIGHS", polish=False)
    assert res.status.tolist() == ["solver_error"]
    assert "refused" in res.raw_status[0]
    assert np.isnan(res.activations).all()


def test_a_diverging_dual_without_a_shortfall_is_no_proof_of_infeasibility():
    """An arm of 1e100 N·m: the dual Newton diverges, which had been taken as the proof of an
    infeasible frame. The frame is feasible (the answer without muscle 0, with a₀ = 0, meets
    both bands: checked here), and no row, alone or with the other, is short: so the frame is
    not called infeasible."""
    ref = allocate(_two_rows(None), criterion="cubic")
    prob = _two_rows(1e100)
    a = np.concatenate([[0.0], ref.activations[0]])
    lam = prob.b[0] + prob.chi[0].T @ a
    assert np.all(np.abs(lam) <= EPS * (1 + 1e-9))  # feasible
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", InaccurateSolutionWarning)
        res = allocate(prob, criterion="cubic")
    assert res.status[0] != "infeasible"
    if res.status[0] == "optimal":
        np.testing.assert_allclose(res.activations[0], a, atol=1e-8)


@pytest.mark.parametrize("criterion", ["cubic", "minmax"])
def test_rows_infeasible_only_together_are_named_with_their_combination(criterion):
    """Two rows each muscle set can meet alone but not together: shoulder a₁ + a₂ = 1.5 and elbow
    a₁ − a₂ = 0.8 (± ε), 0 <= a <= 1, need a₁ = 1.15. Worked by hand (Farkas): the rows' sum
    2 a₁ = 2.3 − 2ε cannot be met, as 2 a₁ <= 2; that combination, w = (1, 1), is the one of
    least violation (0.3: any other w ∈ [−1, 1]² gives less). The shortfall names both rows,
    with that sum's required moment and capacity (the fields had been empty)."""
    eps = DEFAULT_EPSILON
    B = np.array([[1.0, 1.0], [1.0, -1.0]])
    prob = AllocationProblem(phi_q=np.eye(2)[None], chi=B.T[None], b=-np.array([[1.5, 0.8]]),
                             f_ce=np.ones((1, 2)), f_pe=np.zeros((1, 2)), f0=np.ones(2),
                             balanced=[0, 1], multiplier_names=["shoulder", "elbow"])
    res = allocate(prob, criterion=criterion)
    assert res.status.tolist() == ["infeasible"]
    c = res.certificate
    assert c.shortfall_joint[0] == -2 and c.shortfall_direction[0] == 0
    np.testing.assert_allclose(c.shortfall_weights[0], [1.0, 1.0], atol=1e-9)
    assert c.required[0] == pytest.approx(2.3 - 2 * eps, abs=1e-9)
    assert c.capacity[0] == pytest.approx(2.0, abs=1e-9)
    frames = res.to_dataframe("frames")
    assert frames["shortfall_joint"].tolist() == ["shoulder+elbow"]


def _random_rows(seed: int, n_f: int = 10, n_m: int = 15, m: int = 3, n_q: int = 5,
                 b_scale: float = 1.0) -> AllocationProblem:
    """A feasible random problem: Φ_q = I + 0.3 N(0, 1), moment arms U(±5 cm), F0 200–2000 N,
    per-column upper bounds 0.5–1 and weights 0.5–3; b from activations drawn in [0, 0.6 a_max]
    (so every frame is feasible), the m balanced multipliers 0 there."""
    rng = np.random.default_rng(seed)
    phi = np.eye(n_q)[None] + 0.3 * rng.standard_normal((n_f, n_q, n_q))
    f0 = rng.uniform(200, 2000, n_m)
    f_ce = f0 * rng.uniform(0.3, 1.0, (n_f, n_m))
    chi = rng.uniform(-0.05, 0.05, (n_f, n_m, n_q)) * f_ce[:, :, None]
    a_max = rng.uniform(0.5, 1.0, n_m)
    w = rng.uniform(0.5, 3.0, n_m)
    a_t = rng.uniform(0, 0.6 * a_max, (n_f, n_m))
    lam = rng.standard_normal((n_f, n_q)) * 10
    lam[:, :m] = 0.0
    b = (np.einsum("kcq,kc->kq", phi, lam) - np.einsum("kmq,km->kq", chi, a_t)) * b_scale
    return AllocationProblem(phi_q=phi, chi=chi, b=b, f_ce=f_ce, f_pe=np.zeros((n_f, n_m)),
                             f0=f0, balanced=list(range(m)), a_max=a_max, weights=w)


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_a_frame_native_hands_to_its_fallback_is_certified_or_says_it_is_not(seed):
    """Σ w a^10 with 3 balanced rows: NATIVE's dual Newton leaves some frames unconverged and
    hands them to CLARABEL. That answer had been kept unpolished as ``optimal`` (0.9 % above
    the optimum in a user's frame; 5× here, seed 1 frame 5), with no certificate. Now it is
    polished: an optimal frame has its certificate (relative gap <= 1e-9) and an objective no
    higher than CLARABEL's own polished one where that is optimal; a frame the exact solve
    cannot confirm is ``optimal_inaccurate`` and says "uncertified"."""
    prob = _random_rows(seed)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", InaccurateSolutionWarning)
        nat = allocate(prob, criterion="polynomial", p=10.0)
        cla = allocate(prob, criterion="polynomial", p=10.0, solver="CLARABEL")
    assert any("fallback" in r for r in nat.raw_status)
    for k in range(prob.n_frames):
        if nat.status[k] == "optimal":
            assert nat.certificate.rel_gap[k] <= 1e-9, k
            if cla.status[k] == "optimal":
                assert nat.objective[k] <= cla.objective[k] * (1 + 1e-9), k
        else:
            assert nat.status[k] == "optimal_inaccurate" and "uncertified" in nat.raw_status[k]


def test_names_flags_and_complex_arrays_are_checked():
    """Inputs that had been taken silently: a muscle name twice (the tables, keyed by name,
    dropped one of the two columns), ``balanced=[True]`` (taken as index 1), ``batch="no"``
    (true), and a complex ``chi`` (its imaginary part dropped with a numpy warning only)."""
    base = dict(phi_q=np.eye(1)[None], chi=np.ones((1, 2, 1)), b=np.array([[-1.0]]),
                f_ce=np.ones((1, 2)), f_pe=np.zeros((1, 2)), f0=np.ones(2), balanced=[0])
    with pytest.raises(AllocationError, match="muscle_names repeats 'sol'"):
        AllocationProblem(**base, muscle_names=["sol", "sol"])
    with pytest.raises(AllocationError, match="balanced index True is not an integer"):
        AllocationProblem(**{**base, "balanced": [True]})
    with pytest.raises(AllocationError, match="chi must be real"):
        AllocationProblem(**{**base, "chi": np.ones((1, 2, 1)) * (1 + 1j)})
    with pytest.raises(AllocationError, match="batch must be True or False, got 'no'"):
        allocate(AllocationProblem(**base), batch="no")


@pytest.mark.parametrize("solver", ["ECOS", "CLARABEL"])
def test_with_reserves_no_frame_is_infeasible_whatever_the_solver_said(solver):
    """Moments 50 times what the muscles can make, quadratic reserves (w = 50): every frame is
    feasible, the reserves making up the rest. ECOS had called every frame infeasible, with a
    shortfall "proof" that ignored the reserves, and CLARABEL one a solver error; those frames
    are now solved natively, to NATIVE's own answer."""
    pytest.importorskip(solver.lower())
    prob = _random_rows(3, n_f=4, n_m=6, m=3, b_scale=50.0)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", InaccurateSolutionWarning)
        nat = allocate(prob, criterion="cubic", reserves=50.0, reserve_penalty="quadratic")
        other = allocate(prob, criterion="cubic", reserves=50.0, reserve_penalty="quadratic",
                         solver=solver)
    assert nat.status.tolist() == ["optimal"] * 4
    assert other.status.tolist() == ["optimal"] * 4, other.raw_status
    assert np.abs(nat.reserves).max() > 100.0  # (the reserves do carry the frames)
    np.testing.assert_allclose(other.activations, nat.activations, atol=1e-9)
    np.testing.assert_allclose(other.reserves, nat.reserves, rtol=1e-9, atol=1e-9)
    assert (other.certificate.shortfall_joint == -1).all()


def test_minmax_with_infeasible_frames_together_warns_nothing():
    """Two joints, six muscles (a researcher's arm with biarticular muscles), frames 1, 2 and 5
    solved together at ε = 0, of which 1 and 5 cannot be balanced: the diverging dual of the
    infeasible frames had overflowed its squared norm (a numpy RuntimeWarning, 14 per call).
    Each frame's status is the one it gets solved alone, and nothing is warned."""
    R = np.array([[0.04, 0.02], [0.02, 0.04], [-0.03, 0.0], [0.0, -0.025], [0.03, 0.0],
                  [-0.02, -0.03]])
    F0 = np.array([1000.0, 1000.0, 1000.0, 1200.0, 600.0, 900.0])
    rng = np.random.default_rng(1)
    fce = F0 * rng.uniform(0.6, 1.0, (6, 6))
    fpe = F0 * rng.uniform(0.0, 0.03, (6, 6))
    M = np.array([[10, 20], [-15, 30], [40, -10], [0, 0], [-25, 55], [60, 55]], float)
    b = -(M - np.einsum("fm,mq->fq", fpe, R))
    prob = AllocationProblem(phi_q=np.tile(np.eye(2), (6, 1, 1)), chi=fce[:, :, None] * R[None],
                             b=b, f_ce=fce, f_pe=fpe, f0=F0, balanced=[0, 1])
    alone = [allocate(prob.subset([k]), criterion="minmax", epsilon=0.0).status[0]
             for k in (1, 2, 5)]
    assert alone == ["infeasible", "optimal", "infeasible"]
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        res = allocate(prob.subset([1, 2, 5]), criterion="minmax", epsilon=0.0)
    assert res.status.tolist() == alone


@pytest.mark.parametrize("solver", ["OSQP", "SCS"])
def test_minmax_answer_the_polish_cannot_confirm_is_not_optimal(solver):
    """Winter's first ten frames, min/max by OSQP or SCS at loose tolerances (0.5): β* does
    not agree with the exact one to 1e-6, so the polish fails and the solver's own LP and
    tie-break answer is kept, off the exact answer by ~1e-6. It had stayed "optimal" (the run
    "complete"); as for the separable criteria it is now optimal_inaccurate, with the warning."""
    from musclealloc.studies.analysis import analyse_gait

    prob = analyse_gait(criteria=()).problem.subset(list(range(10)))
    exact = allocate(prob, criterion="minmax")
    with pytest.warns(InaccurateSolutionWarning, match=f"{solver}: .* solved inaccurately"):
        res = allocate(prob, criterion="minmax", solver=solver,
                       solver_settings={"eps_abs": 0.5, "eps_rel": 0.5})
    off = np.abs(res.activations - exact.activations).max(axis=1) > 1e-9
    assert off.any()
    assert set(res.status[off]) == {"optimal_inaccurate"}
    assert all("polish failed" in r for r in res.raw_status[off])


def test_bad_forces_and_frames_are_named():
    """A negative passive force, a zero F0 and a frame out of range name the frame and the
    muscle (they had said only "f_pe has negative entries", "f0 must be > 0 N for every
    muscle" and raised numpy's bare IndexError)."""
    prob = one_joint([10.0, 20.0], muscle_names=["biceps", "brachialis"])
    with pytest.raises(AllocationError) as err:
        AllocationProblem(phi_q=prob.phi_q, chi=prob.chi, b=prob.b, f_ce=prob.f_ce,
                          f_pe=np.array([[0.0, 0.0], [0.0, -3.0]]), f0=prob.f0, balanced=[0],
                          muscle_names=["biceps", "brachialis"])
    assert str(err.value) == ("f_pe has negative entries (passive force must be >= 0 N): frame "
                              "1, muscle 'brachialis' has -3 N")
    with pytest.raises(AllocationError) as err:
        AllocationProblem(phi_q=prob.phi_q, chi=prob.chi, b=prob.b, f_ce=prob.f_ce,
                          f_pe=prob.f_pe, f0=np.array([1000.0, 0.0]), balanced=[0],
                          muscle_names=["biceps", "brachialis"])
    assert str(err.value) == "f0 must be > 0 N for every muscle: muscle 'brachialis' has 0"
    res = allocate(prob)
    assert res.frame(-1).index == 1
    with pytest.raises(AllocationError, match=r"frame 5 is out of range: the result has 2 "
                                              r"frames \(0 to 1\)"):
        res.frame(5)
