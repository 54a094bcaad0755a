"""Tests of the muscle force allocation (problem, criteria, allocate, results).

Sign convention used throughout (method paper Eq. 12, docs in ``musclealloc.allocation.problem``)::

    M q̈ + Φ_qᵀ λ = g_ext + Σ_m (g_PE,m + ĝ_CE,m a_m)
    ⇔ Φ_qᵀ λ − χᵀ a = b,   χ[m] = ĝ_CE,m,   b = g_ext + Σ g_PE − M q̈

For a 1-DOF "joint" with coordinate θ and driver Φ = θ − θ(t): Φ_q = [1] and λ is the driver
moment (N·m). A muscle with moment arm r (m) and available force f_ce (N) has ĝ_CE = r·f_ce
(a generalized force about θ is a moment), so ``λ = b + Σ r f_ce a``; with the driver balanced
(λ ≈ 0) the muscles must produce the moment ``Σ r F = −b = −g_ext − g_PE + M q̈``.
"""

from __future__ import annotations

import warnings

import numpy as np
import pytest
import scipy.sparse as sp
from hypothesis import given, settings
from hypothesis import strategies as st

from musclealloc.allocation.core import DEFAULT_EPSILON, allocate, reduce_multipliers
from musclealloc.allocation.criteria import CRITERIA, make_criterion
from musclealloc.allocation.problem import AllocationProblem
from musclealloc.allocation.solution import AllocationResult
from musclealloc.allocation.solvers import STATUSES, InaccurateSolutionWarning
from musclealloc.exceptions import AllocationError, MuscleallocError

# Rasmussen et al. (2001): three muscles about one joint
RAS_N = np.array([1450.0, 1200.0, 1000.0])  # N (= F0 = f_ce, f_pe = 0)
RAS_R = np.array([0.10, 0.05, 0.02])  # m
RAS_RN = RAS_R * RAS_N  # [145, 60, 20] N·m per unit activation, Σ = 225


def one_dof(moments: np.ndarray, r: np.ndarray, f_ce: np.ndarray, *, f_pe: np.ndarray | None = None,
            f0: np.ndarray | None = None, phi: float = 1.0) -> AllocationProblem:
    """1-DOF problem: muscles must produce ``moments[k]`` (N·m) about θ (see module docstring).

    ``b = −moments + Σ r f_pe`` (the passive moment helps), ``χ = r f_ce``, ``Φ_q = [phi]``.
    """
    moments = np.atleast_1d(np.asarray(moments, float))
    n_f, n_m = len(moments), len(r)
    f_ce = np.broadcast_to(np.asarray(f_ce, float), (n_f, n_m)).copy()
    f_pe = np.zeros((n_f, n_m)) if f_pe is None else np.broadcast_to(f_pe, (n_f, n_m)).copy()
    return AllocationProblem(
        phi_q=np.full((n_f, 1, 1), phi),
        chi=(r[None, :] * f_ce)[:, :, None],
        b=(-moments + (r[None, :] * f_pe).sum(axis=1))[:, None],
        f_ce=f_ce,
        f_pe=f_pe,
        f0=f_ce[0] if f0 is None else f0,
        balanced=[0],
        muscle_names=[f"m{i}" for i in range(n_m)],
        multiplier_names=["joint"],
    )


def rasmussen(moments: np.ndarray) -> AllocationProblem:
    return one_dof(np.asarray(moments, float), RAS_R, RAS_N)


def cubic_rasmussen(m: float) -> np.ndarray:
    """Σa³ with Σ rN a = M: Lagrange 3aᵢ² = μ rᵢNᵢ ⇒ aᵢ = c √(rᵢNᵢ), c = M / Σ (rN)^{3/2}."""
    return m * np.sqrt(RAS_RN) / np.sum(RAS_RN**1.5)


def polynomial_rasmussen(m: float, p: float) -> np.ndarray:
    """Σaᵖ: p aᵢ^{p−1} = μ rᵢNᵢ ⇒ aᵢ = c (rᵢNᵢ)^{1/(p−1)}, c = M / Σ (rN)^{p/(p−1)}."""
    return m * RAS_RN ** (1 / (p - 1)) / np.sum(RAS_RN ** (p / (p - 1)))


def random_problem(seed: int, *, n_frames: int = 5, n_q: int = 7, n_m: int = 8, n_bal: int = 2,
                   dense: bool = True) -> AllocationProblem:
    """A random problem feasible by construction (an activation set ``a_true`` balances it).

    Φ_q = 2I + sparse noise (well conditioned), balanced = the last ``n_bal`` multipliers;
    choose ``B`` (balanced rows = −moment arms × f_ce) and ``λ0`` with ``λ0* = −B* a_true``;
    then ``χᵀ = Φ_qᵀ B``, ``b = Φ_qᵀ λ0`` so that ``λ = Φ_q⁻ᵀ (b + χᵀ a) = λ0 + B a``.
    """
    rng = np.random.default_rng(seed)
    bal = list(range(n_q - n_bal, n_q))
    f0 = rng.uniform(500.0, 3000.0, n_m)
    f_ce = f0 * rng.uniform(0.5, 1.0, (n_frames, n_m))
    f_pe = f0 * rng.uniform(0.0, 0.05, (n_frames, n_m))
    arms = rng.normal(0.0, 0.04, (n_bal, n_m))
    phis, chi, b = [], np.zeros((n_frames, n_m, n_q)), np.zeros((n_frames, n_q))
    for k in range(n_frames):
        phi = 2.0 * np.eye(n_q) + 0.3 * sp.random(n_q, n_q, density=0.3, random_state=rng).toarray()
        B = rng.normal(0.0, 0.2, (n_q, n_m)) * f_ce[k]
        B[bal] = -arms * f_ce[k]
        lam0 = rng.normal(0.0, 100.0, n_q)
        a_true = rng.uniform(0.05, 0.6, n_m)
        lam0[bal] = -B[bal] @ a_true
        chi[k] = (phi.T @ B).T
        b[k] = phi.T @ lam0
        phis.append(phi)
    phi_q = np.stack(phis) if dense else [sp.csr_matrix(p) for p in phis]
    return AllocationProblem(phi_q=phi_q, chi=chi, b=b, f_ce=f_ce, f_pe=f_pe, f0=f0, balanced=bal)


def max_ratio(result: AllocationResult, norm: np.ndarray) -> np.ndarray:
    return (result.forces / norm).max(axis=1)


# ---------------------------------------------------------------------------------------------
# determinate and analytic cases
# ---------------------------------------------------------------------------------------------
@pytest.mark.parametrize(
    "criterion, extra",
    [("cubic", {}), ("quadratic", {}), ("polynomial", {"p": 1.5}), ("polynomial", {"p": 1.0}),
     ("minmax", {}), ("minmax", {"normalization": "strength"})],
)
def test_one_muscle_one_dof_is_determinate(criterion: str, extra: dict) -> None:
    """One muscle, one DOF: F = M/r whatever the criterion.

    ::

          load            joint θ (driver Φ = θ − θ(t), λ = driver moment)
        ↓ g_ext = −15 N·m   ●───────────── segment, I θ̈ = 5 N·m
                            │ r = 0.04 m
                            └── muscle: f_ce = 1000 N, f_pe = 100 N

    Moment the muscle must produce: −g_ext + I θ̈ = 15 + 5 = 20 N·m ⇒ F = 20 / 0.04 = 500 N,
    i.e. a = (500 − 100) / 1000 = 0.4. In EOM form: b = g_ext + r f_pe − I θ̈ = −15 + 4 − 5 = −16,
    χ = r f_ce = 40, λ − 40 a = −16 with λ ≈ 0 ⇒ a = 0.4.
    """
    r, f_ce, f_pe = 0.04, 1000.0, 100.0
    g_ext, i_acc = -15.0, 5.0
    prob = AllocationProblem(
        phi_q=[sp.csr_matrix([[1.0]])],
        chi=np.array([[[r * f_ce]]]),
        b=np.array([[g_ext + r * f_pe - i_acc]]),
        f_ce=np.array([[f_ce]]),
        f_pe=np.array([[f_pe]]),
        f0=np.array([1200.0]),
        balanced=[0],
    )
    res = allocate(prob, criterion=criterion, **extra)
    assert res.status.tolist() == ["optimal"]
    np.testing.assert_allclose(res.forces[0], [500.0], atol=DEFAULT_EPSILON / r + 1e-6)
    np.testing.assert_allclose(res.activations[0], [0.4], atol=1e-5)
    assert abs(res.lambdas[0, 0]) <= DEFAULT_EPSILON + 1e-9
    assert res.eom_residual[0] < 1e-9


def test_rasmussen_minmax_and_cubic() -> None:
    """Rasmussen et al. (2001): N = [1450, 1200, 1000] N, r = [0.10, 0.05, 0.02] m, M = 100 N·m.

    ::

        joint ●──┬──────┬─────┬──────
                 r1     r2    r3        rN = [145, 60, 20] N·m, Σ rN = 225 N·m
                 m1     m2    m3

    min/max (N = F0 = f_ce, f_pe = 0): F/N = a; the least β with Σ rN a = M is all equal,
    a = M / Σ rN = 100/225 = 0.4444. Σa³: Lagrange 3aᵢ² = μ rᵢNᵢ ⇒ aᵢ ∝ √(rᵢNᵢ) = [12.0416, 7.7460,
    4.4721]; Σ rN √(rN) = 145·12.0416 + 60·7.7460 + 20·4.4721 = 1746.03 + 464.76 + 89.44 = 2300.23;
    a = 100 · [12.0416, 7.7460, 4.4721] / 2300.23 = [0.5235, 0.3367, 0.1944].
    """
    prob = rasmussen([100.0])
    mm = allocate(prob, criterion="minmax")
    np.testing.assert_allclose(mm.activations[0], [100 / 225] * 3, atol=1e-6)
    np.testing.assert_allclose(mm.objective[0], 100 / 225, atol=1e-6)
    cu = allocate(prob, criterion="cubic")
    np.testing.assert_allclose(cu.activations[0], [0.5235, 0.3367, 0.1944], atol=1e-4)
    np.testing.assert_allclose(cu.activations[0], cubic_rasmussen(100.0), atol=1e-5)
    np.testing.assert_allclose(cu.objective[0], np.sum(cubic_rasmussen(100.0) ** 3), rtol=1e-5)
    # both balance the joint: Σ rN a = M within ε
    for res in (mm, cu):
        assert abs(RAS_RN @ res.activations[0] - 100.0) <= DEFAULT_EPSILON + 1e-8
        assert res.bound_violation[0] < 1e-8


@pytest.mark.parametrize("criterion", ["cubic", "quadratic", "minmax", "polynomial"])
def test_overloaded_frame_is_infeasible_and_run_continues(criterion: str) -> None:
    """Beyond M = Σ rN = 225 N·m no activations in [0, 1] balance the joint: that frame (300 N·m)
    is reported ``infeasible`` with NaNs; the frames before and after are solved."""
    prob = rasmussen([100.0, 300.0, 150.0])
    res = allocate(prob, criterion=criterion)
    assert res.status.tolist() == ["optimal", "infeasible", "optimal"]
    assert np.all(np.isnan(res.activations[1])) and np.all(np.isnan(res.lambdas[1]))
    assert np.isnan(res.objective[1]) and np.isnan(res.forces[1]).all()
    assert np.all(np.isfinite(res.activations[[0, 2]]))
    counts = res.summary().status_counts
    assert counts["infeasible"] == 1 and counts["optimal"] == 2


@pytest.mark.parametrize("criterion", ["cubic", "quadratic", "minmax"])
@pytest.mark.parametrize("batch", [True, False])
def test_reserves_give_the_missing_moment(criterion: str, batch: bool) -> None:
    """With reserves the 300 N·m frame is solved: every muscle at a = 1 (225 N·m) and the reserve
    supplies M − 225 = 75 N·m (within ε); the balanced multiplier carries it, λ* ≈ −75.
    Frames the muscles can balance need no reserve and keep their reserve-free answer."""
    prob = rasmussen([100.0, 300.0, 150.0])
    res = allocate(prob, criterion=criterion, reserves=True, batch=batch)
    assert res.status.tolist() == ["optimal"] * 3
    np.testing.assert_allclose(res.reserves[:, 0], [0.0, 75.0, 0.0], atol=2 * DEFAULT_EPSILON)
    np.testing.assert_allclose(res.activations[1], [1.0, 1.0, 1.0], atol=1e-6)
    np.testing.assert_allclose(res.lambdas[1, 0], -75.0, atol=2 * DEFAULT_EPSILON)
    plain = allocate(prob.subset([0, 2]), criterion=criterion)
    np.testing.assert_allclose(res.activations[[0, 2]], plain.activations, atol=1e-4)
    assert res.reserve_by_name()["joint"].shape == (3,)
    assert res.summary().max_reserve == pytest.approx(75.0, abs=2 * DEFAULT_EPSILON)


def test_reserve_weight_sets_when_the_reserve_takes_over() -> None:
    """A weight below the marginal cost of muscle moment lets the reserve carry load early.

    minmax with one muscle (rN = 145 N·m): the cost of moment by the muscle is dβ/dM = 1/145
    per N·m; a reserve weight w = 1e-3 < 1/145 makes the reserve cheaper, so it carries all
    of M = 100 N·m and a = 0; w = 1 > 1/145 leaves it at 0 and a = 100/145."""
    prob = one_dof([100.0], RAS_R[:1], RAS_N[:1])
    cheap = allocate(prob, criterion="minmax", reserves=1e-3)
    np.testing.assert_allclose(cheap.reserves[0], [100.0], atol=2e-4)
    np.testing.assert_allclose(cheap.activations[0], [0.0], atol=1e-6)
    dear = allocate(prob, criterion="minmax", reserves=1.0)
    np.testing.assert_allclose(dear.reserves[0], [0.0], atol=1e-6)
    np.testing.assert_allclose(dear.activations[0], [100 / 145], atol=1e-6)


def test_strength_normalisation_uses_current_strength() -> None:
    """minmax with N = f_ce + f_pe: with f_pe = 0 and f_ce = [725, 1200, 1000] N (muscle 1 at
    half strength) F/N = a again, so all a equal M / Σ r f_ce = 100 / (72.5 + 60 + 20) = 0.6557;
    with N = F0 instead, muscle 1's ratio is a/2, and the optimum loads it more:
    β = a1/2 = a2 = a3 ⇒ 100 = 72.5·2β + 60β + 20β ⇒ β = 100/225 = 0.4444, a1 = 0.8889."""
    f_ce = RAS_N * np.array([0.5, 1.0, 1.0])
    prob = one_dof([100.0], RAS_R, f_ce, f0=RAS_N)
    strength = allocate(prob, criterion="minmax", normalization="strength")
    np.testing.assert_allclose(strength.activations[0], [100 / 152.5] * 3, atol=1e-6)
    f0 = allocate(prob, criterion="minmax", normalization="F0")
    np.testing.assert_allclose(f0.activations[0], [200 / 225, 100 / 225, 100 / 225], atol=1e-6)
    np.testing.assert_allclose(f0.objective[0], 100 / 225, atol=1e-6)


# ---------------------------------------------------------------------------------------------
# stacking, formulations, methods
# ---------------------------------------------------------------------------------------------
def two_joint_model(moments: np.ndarray) -> AllocationProblem:
    """Two joints θ1, θ2 (drivers, Φ_q = I), four muscles; m3 is biarticular::

        θ1 ●────────● θ2 ──────
           m1 (+0.05)  m2 (+0.04 about θ2)
           m3 (+0.03 about θ1, −0.02 about θ2)   m4 (−0.03 about θ2)
    """
    moments = np.asarray(moments, float)
    arms = np.array([[0.05, 0.0], [0.0, 0.04], [0.03, -0.02], [0.0, -0.03]])
    f = np.array([1000.0, 1500.0, 800.0, 1200.0])
    n_f = len(moments)
    return AllocationProblem(
        phi_q=np.tile(np.eye(2), (n_f, 1, 1)),
        chi=np.tile((arms * f[:, None])[None], (n_f, 1, 1)),
        b=-moments,
        f_ce=np.tile(f, (n_f, 1)),
        f_pe=np.zeros((n_f, 4)),
        f0=f,
        balanced=[0, 1],
    )


def stack(p1: AllocationProblem, p2: AllocationProblem) -> AllocationProblem:
    """Block-diagonal stacking of two unconnected sub-models (Φ_q as sparse matrices)."""
    n_f = p1.n_frames
    phi = [sp.block_diag([p1.phi_q_frame(k), p2.phi_q_frame(k)], format="csr") for k in range(n_f)]
    chi = np.zeros((n_f, p1.n_m + p2.n_m, p1.n_q + p2.n_q))
    chi[:, :p1.n_m, :p1.n_q] = p1.chi
    chi[:, p1.n_m:, p1.n_q:] = p2.chi
    return AllocationProblem(
        phi_q=phi, chi=chi, b=np.concatenate([p1.b, p2.b], axis=1),
        f_ce=np.concatenate([p1.f_ce, p2.f_ce], axis=1),
        f_pe=np.concatenate([p1.f_pe, p2.f_pe], axis=1),
        f0=np.concatenate([p1.f0, p2.f0]),
        balanced=list(p1.balanced) + [p1.n_c + j for j in p2.balanced],
    )


@pytest.mark.parametrize("p", [2.5, 3.0, 1.5])
def test_stacked_submodels_polynomial_equal_apart(p: float) -> None:
    """Σaᵖ is separable: the stacked problem's optimum is the two optima side by side.

    ::

        [Φ_A  0 ]ᵀ[λ_A]   [χ_A  0 ]ᵀ[a_A]   [b_A]
        [ 0  Φ_B] [λ_B] − [ 0  χ_B] [a_B] = [b_B]
    """
    pa = rasmussen([100.0, 60.0, 150.0])
    pb = two_joint_model(np.array([[30.0, 20.0], [10.0, 40.0], [25.0, -15.0]]))
    sa = allocate(pa, criterion="polynomial", p=p)
    sb = allocate(pb, criterion="polynomial", p=p)
    both = allocate(stack(pa, pb), criterion="polynomial", p=p)
    assert np.all(both.status == "optimal")
    np.testing.assert_allclose(both.activations[:, :3], sa.activations, atol=2e-5)
    np.testing.assert_allclose(both.activations[:, 3:], sb.activations, atol=2e-5)
    np.testing.assert_allclose(both.objective, sa.objective + sb.objective, rtol=1e-5)
    np.testing.assert_allclose(both.lambdas[:, 1:], sb.lambdas, atol=1e-3)


@pytest.mark.parametrize("normalization", ["F0", "strength"])
def test_stacked_submodels_minmax_equal_apart(normalization: str) -> None:
    """min max is not separable: the stacked β is max(β_A, β_B). The sub-model that attains it
    keeps its own (here unique: Rasmussen's all-equal) activations; the other sub-model is
    balanced with every ratio <= β. With A at M = 150 N·m, β_A = 150/225 = 0.667 > β_B."""
    pa = rasmussen([150.0, 150.0])
    pb = two_joint_model(np.array([[30.0, 20.0], [10.0, 25.0]]))
    sa = allocate(pa, criterion="minmax", normalization=normalization)
    sb = allocate(pb, criterion="minmax", normalization=normalization)
    both = allocate(stack(pa, pb), criterion="minmax", normalization=normalization)
    assert np.all(sb.objective < sa.objective)
    np.testing.assert_allclose(both.objective, np.maximum(sa.objective, sb.objective), atol=1e-7)
    np.testing.assert_allclose(both.activations[:, :3], sa.activations, atol=1e-6)
    ratios_b = both.forces[:, 3:] / pb.f0
    assert np.all(ratios_b.max(axis=1) <= both.objective + 1e-7)
    assert np.all(both.eom_residual < 1e-8)
    assert np.all(np.abs(both.lambdas[:, [0, 1, 2]]) <= DEFAULT_EPSILON + 1e-8)


def test_underdriven_full_formulation_matches_reduced() -> None:
    """Non-square Φ_q: q = [θ, x], only x is driven (Φ = x − x(t), Φ_q = [0, 1], n_c = 1 < 2).

    ::

          x-equation:  λ_x − Σ χ_x a = b_x      (λ_x = the driving force)
          θ-equation:      − Σ χ_θ a = b_θ      (no multiplier: muscles balance θ exactly)

    The reduced counterpart adds the driver θ − θ(t) (Φ_q = I, square) with |λ_θ| <= ε: same
    activations up to ε / Σ rN ≈ 4e-7 plus the interior-point accuracy (~1e-5 on the small
    activations, where Σa³ is flat), same λ_x."""
    base = rasmussen([100.0, 40.0, 180.0])
    n_f = base.n_frames
    chi = np.zeros((n_f, 3, 2))
    chi[:, :, 0] = base.chi[:, :, 0]
    chi[:, :, 1] = np.array([30.0, -50.0, 20.0])  # the muscles also push along x
    b = np.stack([base.b[:, 0], np.array([12.0, -7.0, 3.0])], axis=1)
    common = dict(chi=chi, b=b, f_ce=base.f_ce, f_pe=base.f_pe, f0=base.f0)
    square = AllocationProblem(phi_q=np.tile(np.eye(2), (n_f, 1, 1)), balanced=[0], **common)
    under = AllocationProblem(phi_q=np.tile([[[0.0, 1.0]]], (n_f, 1, 1)), balanced=[], **common)
    redundant = AllocationProblem(phi_q=np.tile([[[0.0, 1.0], [0.0, 1.0]]], (n_f, 1, 1)),
                                  balanced=[], **common)
    for crit in ("cubic", "minmax", "quadratic"):
        red = allocate(square, criterion=crit)
        assert set(red.formulation) == {"reduced"}
        full = allocate(under, criterion=crit)
        assert set(full.formulation) == {"full"}
        assert np.all(full.status == "optimal")
        np.testing.assert_allclose(full.activations, red.activations, atol=5e-5)
        np.testing.assert_allclose(full.lambdas[:, 0], red.lambdas[:, 1], atol=1e-2)
        assert np.all(full.eom_residual < 1e-6)
        # n_c > n_q: λ of the duplicated driver is not unique, only its sum is
        dup = allocate(redundant, criterion=crit)
        np.testing.assert_allclose(dup.activations, red.activations, atol=5e-5)
        np.testing.assert_allclose(dup.lambdas.sum(axis=1), red.lambdas[:, 1], atol=1e-2)


@pytest.mark.parametrize("criterion", ["cubic", "quadratic", "minmax"])
def test_full_method_on_square_problem_matches_reduced(criterion: str) -> None:
    prob = random_problem(3, dense=False)
    red = allocate(prob, criterion=criterion, method="reduced")
    full = allocate(prob, criterion=criterion, method="full")
    assert set(full.formulation) == {"full"}
    np.testing.assert_allclose(full.objective, red.objective, rtol=1e-5, atol=1e-8)
    if criterion != "minmax":  # minmax activations are not unique
        np.testing.assert_allclose(full.activations, red.activations, atol=2e-3)
    assert np.all(full.eom_residual < 1e-6) and np.all(red.eom_residual < 1e-6)


def test_singular_frame_falls_back_to_full_formulation() -> None:
    """Frame 1 has Φ_q = [0] (singular): no multiplier can act, so the muscles balance the
    joint exactly; ``auto`` solves that frame with the full formulation and gets the same
    answer as the regular frames (ε ≈ 0 difference)."""
    prob = rasmussen([100.0, 100.0, 100.0])
    phi = prob.phi_q.copy()
    phi[1] = 0.0
    sing = AllocationProblem(phi_q=phi, chi=prob.chi, b=prob.b, f_ce=prob.f_ce, f_pe=prob.f_pe,
                             f0=prob.f0, balanced=[0])
    lam0, B, ok = reduce_multipliers(sing)
    assert ok.tolist() == [True, False, True] and np.isnan(B[1]).all()
    res = allocate(sing, criterion="cubic")
    assert res.formulation.tolist() == ["reduced", "full", "reduced"]
    np.testing.assert_allclose(res.activations[1], cubic_rasmussen(100.0), atol=1e-5)
    # CLARABEL: the reduced frames are polished to the exact answer, the full one says it is not
    cl = allocate(sing, criterion="cubic", solver="CLARABEL")
    assert [r.endswith("(full formulation: not polished)") for r in cl.raw_status] == [
        False, True, False]
    assert all("polished" in r for r in cl.raw_status)
    np.testing.assert_allclose(cl.activations[[0, 2]], res.activations[[0, 2]], rtol=1e-12)
    with pytest.raises(AllocationError, match="square"):
        allocate(AllocationProblem(phi_q=np.zeros((1, 1, 2)), chi=np.ones((1, 1, 2)),
                                   b=np.zeros((1, 2)), f_ce=np.ones((1, 1)),
                                   f_pe=np.zeros((1, 1)), f0=np.ones(1), balanced=[0]),
                 method="reduced")


def test_minmax_with_reserves_says_it_is_not_polished() -> None:
    """min/max with reserves has no exact β* or tie-break stage: another solver's answer is
    its own (CLARABEL's β = 1.000000001 for 1 at the overloaded frame) and its raw status says
    so. Frame 1: 300 N·m for 225 N·m of capacity (rN = 145, 60 and 20 N·m at a = 1): every
    a = 1 and the reserve carries the rest less the band ε = 1e-4 N·m, 300 - 225 - ε =
    74.9999 N·m."""
    prob = rasmussen([100.0, 300.0, 100.0])
    res = allocate(prob, criterion="minmax", solver="CLARABEL", reserves=1.0)
    assert all(r.endswith("(min/max with reserves: not polished)") for r in res.raw_status)
    np.testing.assert_allclose(np.abs(res.reserves[1]).max(), 74.9999, rtol=1e-6)


@pytest.mark.parametrize("criterion, solver", [("cubic", "CLARABEL"), ("minmax", "HIGHS")])
def test_bad_frames_among_many_are_isolated(criterion: str, solver: str) -> None:
    """12 frames, frames 3 and 9 overloaded (300 N·m > 225 N·m): the joint solve fails, the
    bisection re-solves halves jointly, and only frames 3 and 9 end ``infeasible``."""
    moments = np.full(12, 100.0)
    moments[[3, 9]] = 300.0
    res = allocate(rasmussen(moments), criterion=criterion, solver=solver)
    bad = np.flatnonzero(res.status != "optimal")
    assert bad.tolist() == [3, 9] and set(res.status[bad]) == {"infeasible"}
    good = np.setdiff1d(np.arange(12), bad)
    assert sum(r.startswith("joint:") for r in res.raw_status[good]) >= 6
    want = cubic_rasmussen(100.0) if criterion == "cubic" else np.full(3, 100 / 225)
    np.testing.assert_allclose(res.activations[good], np.tile(want, (10, 1)), atol=5e-5)


@pytest.mark.parametrize("criterion", ["cubic", "quadratic", "minmax"])
def test_native_infeasibility_certificate(criterion: str) -> None:
    """The native solver marks the overloaded frames 3 and 9 (300 N·m against a capacity of
    Σ rN = 225 N·m, hand sum 145 + 60 + 20) ``infeasible`` and says which joint, in which
    direction, and by how much: required M − ε, capacity 225 N·m; the other frames are exact
    (closed forms at M − ε)."""
    moments = np.full(12, 100.0)
    moments[[3, 9]] = 300.0
    res = allocate(rasmussen(moments), criterion=criterion, solver="NATIVE")
    bad = np.flatnonzero(res.status != "optimal")
    assert bad.tolist() == [3, 9] and set(res.status[bad]) == {"infeasible"}
    c = res.certificate
    assert c.shortfall_joint[bad].tolist() == [0, 0]
    assert c.shortfall_direction[bad].tolist() == [1, 1]
    np.testing.assert_allclose(c.required[bad], 300.0 - DEFAULT_EPSILON, rtol=1e-12)
    np.testing.assert_allclose(c.capacity[bad], 225.0, rtol=1e-12)
    good = np.setdiff1d(np.arange(12), bad)
    m = 100.0 - DEFAULT_EPSILON
    want = {"cubic": cubic_rasmussen(m), "quadratic": polynomial_rasmussen(m, 2.0),
            "minmax": np.full(3, m / 225)}[criterion]
    np.testing.assert_allclose(res.activations[good], np.tile(want, (10, 1)), rtol=1e-12)
    assert np.all(np.isnan(c.required[good]))


def test_sparse_lu_path_matches_dense(monkeypatch: pytest.MonkeyPatch) -> None:
    """Large models use one sparse LU per frame instead of the batched dense solve: same answer,
    and a singular frame is detected the same way."""
    import musclealloc.allocation.elimination as elim

    prob = random_problem(21, n_frames=4, dense=False)
    phi = list(prob.phi_q)
    phi[2] = sp.csr_matrix(np.zeros((prob.n_c, prob.n_q)))
    sing = AllocationProblem(phi_q=phi, chi=prob.chi, b=prob.b, f_ce=prob.f_ce, f_pe=prob.f_pe,
                             f0=prob.f0, balanced=prob.balanced)
    dense = reduce_multipliers(sing)
    assert reduce_multipliers(sing) is dense  # kept on the problem
    monkeypatch.setattr(elim, "_DENSE_LU_MAX_NQ", 0)
    sing.reduced_cache = None
    lam0, B, ok = reduce_multipliers(sing)
    assert ok.tolist() == dense[2].tolist() == [True, True, False, True]
    np.testing.assert_allclose(lam0[ok], dense[0][ok], rtol=1e-10, atol=1e-9)
    np.testing.assert_allclose(B[ok], dense[1][ok], rtol=1e-10, atol=1e-9)
    res = allocate(prob, criterion="cubic")
    ref = allocate(prob, criterion="cubic", method="full")
    np.testing.assert_allclose(res.objective, ref.objective, rtol=1e-5)


@pytest.mark.parametrize("criterion", ["cubic", "quadratic", "minmax", "polynomial"])
def test_naive_cvxpy_baseline_matches_fast_path(criterion: str) -> None:
    """The naive per-frame cvxpy problem (built from Φ_q, χ, b directly, no elimination) gives
    the same objective as the eliminated block-diagonal fast path."""
    prob = random_problem(11, n_frames=4)
    fast = allocate(prob, criterion=criterion, p=2.5)
    # (cvxpy's CLARABEL on the power cones of p = 2.5 may stop short of its tolerances on some
    # frames: they are 'optimal_inaccurate', and the call warns exactly then)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", InaccurateSolutionWarning)
        naive = allocate(prob, criterion=criterion, p=2.5, method="cvxpy")
    n_inacc = int(np.count_nonzero(naive.status == "optimal_inaccurate"))
    said = [w for w in caught if issubclass(w.category, InaccurateSolutionWarning)]
    assert len(said) == (1 if n_inacc else 0)
    if n_inacc:
        assert f"{n_inacc} of 4 frames solved inaccurately" in str(said[0].message)
    assert set(naive.formulation) == {"cvxpy"}
    assert np.all(fast.ok) and np.all(naive.ok)
    np.testing.assert_allclose(fast.objective, naive.objective, rtol=1e-5, atol=1e-8)
    if criterion != "minmax":  # min/max activations (hence λ) are not unique
        np.testing.assert_allclose(fast.lambdas, naive.lambdas, atol=0.5)  # N, from a's accuracy


@pytest.mark.parametrize("criterion, solver", [("cubic", "CLARABEL"), ("minmax", "HIGHS")])
def test_batch_and_frame_by_frame_agree(criterion: str, solver: str) -> None:
    prob = random_problem(5, n_frames=6)
    joint = allocate(prob, criterion=criterion, solver=solver)
    single = allocate(prob, criterion=criterion, solver=solver, batch=False)
    assert all(r.startswith("joint:") for r in joint.raw_status)
    np.testing.assert_allclose(joint.objective, single.objective, rtol=1e-6, atol=1e-9)


@settings(max_examples=15, deadline=None)
@given(seed=st.integers(min_value=0, max_value=2**31 - 1),
       normalization=st.sampled_from(["F0", "strength"]))
def test_minmax_never_worse_than_cubic_on_max_ratio(seed: int, normalization: str) -> None:
    """Optimality cross-check on random feasible problems: the min/max solution's max(F/N) is <=
    the cubic solution's on every frame, and the cubic solution's Σa³ is <= the min/max one's."""
    prob = random_problem(seed, n_frames=4)
    mm = allocate(prob, criterion="minmax", normalization=normalization)
    cu = allocate(prob, criterion="cubic")
    assert np.all(mm.ok) and np.all(cu.ok)
    crit = make_criterion("minmax", normalization=normalization)
    from musclealloc.allocation.criteria import normalization_forces

    norm = normalization_forces(crit, f0=prob.f0, f_ce=prob.f_ce, f_pe=prob.f_pe)
    assert np.all(max_ratio(mm, norm) <= max_ratio(cu, norm) + 1e-7)
    assert np.all((cu.activations**3).sum(axis=1) <= (mm.activations**3).sum(axis=1) + 1e-7)
    np.testing.assert_allclose(mm.objective, max_ratio(mm, norm), atol=1e-7)


# ---------------------------------------------------------------------------------------------
# results and validation
# ---------------------------------------------------------------------------------------------
def test_result_arrays_and_summary() -> None:
    prob = rasmussen([100.0, 300.0, 150.0, 50.0])
    prob.time = np.array([0.0, 0.01, 0.02, 0.03])
    res = allocate(prob, criterion="cubic")
    n = prob.n_frames
    assert res.activations.shape == (n, 3) and res.forces.shape == (n, 3)
    assert res.lambdas.shape == (n, 1) and res.reserves.shape == (n, 1)
    assert res.eom_residual.shape == res.bound_violation.shape == res.solve_time.shape == (n,)
    assert set(res.status) <= set(STATUSES)
    np.testing.assert_allclose(res.forces[0], res.activations[0] * RAS_N)
    fr = res.frame(1)
    assert fr.status == "infeasible" and not fr.ok and np.isnan(fr.activations).all()
    assert res.frame(-1).index == n - 1 and res.frame(2).time == pytest.approx(0.02)
    assert len(res.frames) == n == len(res)
    summ = res.summary()
    assert summ.status_counts == {"optimal": 3, "optimal_inaccurate": 0, "infeasible": 1,
                                  "unbounded": 0, "solver_error": 0}
    assert summ.max_eom_residual < 1e-8
    assert summ.total_time > 0 and summ.time_per_frame == pytest.approx(summ.total_time / n)
    text = str(summ)
    assert "infeasible: 1" in text and "ms/frame" in text
    assert np.all(res.solve_time > 0)


def test_inaccurate_frames_warn(monkeypatch: pytest.MonkeyPatch) -> None:
    """An ``optimal_inaccurate`` status is kept per frame and raises one warning per run
    (without polish; with it the frames are re-solved exactly and say so)."""
    import musclealloc.allocation.core as alloc_mod
    from musclealloc.allocation.solvers import solve_standard_form as real

    def fake(name, form, *, settings=None, warn=True):  # noqa: ANN001, ANN202
        out = real(name, form, settings=settings, warn=warn)
        out.status = "optimal_inaccurate"
        return out

    monkeypatch.setattr(alloc_mod, "solve_standard_form", fake)
    with pytest.warns(InaccurateSolutionWarning, match="3 of 3 frames"):
        res = allocate(rasmussen([100.0, 50.0, 20.0]), criterion="cubic", solver="CLARABEL",
                       polish=False)
    assert res.status.tolist() == ["optimal_inaccurate"] * 3
    assert np.all(np.isfinite(res.activations))
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        res = allocate(rasmussen([100.0, 50.0, 20.0]), criterion="cubic", solver="CLARABEL")
    assert res.status.tolist() == ["optimal"] * 3
    assert all("polished" in r for r in res.raw_status)
    np.testing.assert_allclose(res.activations[0], cubic_rasmussen(100.0 - DEFAULT_EPSILON),
                               rtol=1e-12)


def test_problem_validation_names_array_and_shape() -> None:
    good = rasmussen([100.0, 50.0])
    kw = dict(phi_q=good.phi_q, chi=good.chi, b=good.b, f_ce=good.f_ce, f_pe=good.f_pe,
              f0=good.f0, balanced=[0])
    with pytest.raises(AllocationError, match=r"b has shape \(2, 2\)"):
        AllocationProblem(**{**kw, "b": np.zeros((2, 2))})
    with pytest.raises(AllocationError, match=r"f_ce has shape \(3, 3\)"):
        AllocationProblem(**{**kw, "f_ce": np.ones((3, 3))})
    with pytest.raises(AllocationError, match=r"f0 has shape"):
        AllocationProblem(**{**kw, "f0": np.ones(2)})
    with pytest.raises(AllocationError, match="phi_q has 1 frames"):
        AllocationProblem(**{**kw, "phi_q": [sp.identity(1)]})
    with pytest.raises(AllocationError, match=r"phi_q\[1\] has shape"):
        AllocationProblem(**{**kw, "phi_q": [sp.identity(1), sp.identity(2)]})
    with pytest.raises(AllocationError, match="balanced index 3 out of range"):
        AllocationProblem(**{**kw, "balanced": [3]})
    with pytest.raises(AllocationError, match="unknown balanced multiplier 'knee'"):
        AllocationProblem(**{**kw, "balanced": ["knee"], "multiplier_names": ["hip"]})
    with pytest.raises(AllocationError, match="f_pe has negative"):
        AllocationProblem(**{**kw, "f_pe": -np.ones((2, 3))})
    with pytest.raises(AllocationError, match="muscle_names has 2 names"):
        AllocationProblem(**{**kw, "muscle_names": ["a", "b"]})
    named = AllocationProblem(**{**kw, "balanced": ["hip"], "multiplier_names": ["hip"]})
    assert named.balanced == (0,) and named.balanced_names == ("hip",)
    assert issubclass(AllocationError, MuscleallocError)


def test_a_changed_problem_is_solved_anew() -> None:
    """Rasmussen's 3 muscles at 100 N·m, solved (the elimination is kept on the problem), then
    ``b`` assigned for 50 N·m: the next allocation solves 50 N·m (the closed form; the kept
    elimination had answered 100 N·m again, with an EOM residual of 50 and status optimal). An
    in-place edit is refused (read-only copies; the caller's arrays stay writable), an
    assignment that fails validation leaves the problem as it was, and a sparse Φ_q is copied
    (an in-place edit of the caller's matrix does not change the problem)."""
    prob = rasmussen([100.0])
    first = allocate(prob, criterion="cubic", epsilon=0.0)
    np.testing.assert_allclose(first.activations[0], cubic_rasmussen(100.0), rtol=1e-12)
    prob.b = -np.array([[50.0]])
    again = allocate(prob, criterion="cubic", epsilon=0.0)
    np.testing.assert_allclose(again.activations[0], cubic_rasmussen(50.0), rtol=1e-12)
    assert again.eom_residual[0] < 1e-12
    with pytest.raises(ValueError, match="read-only"):
        prob.b[0, 0] = 0.0
    mine = np.array([[0.0]])
    prob.b = mine
    mine[0, 0] = -20.0  # (the caller's own array: writable, and not the problem's)
    assert prob.b[0, 0] == 0.0
    with pytest.raises(AllocationError, match=r"a_min > a_max for muscle 'm1' \(0 > -1\)"):
        prob.a_max = [1.0, -1.0, 1.0]
    assert prob.a_max is None
    np.testing.assert_allclose(allocate(prob, criterion="cubic").activations, 0.0, atol=0)
    phi = [sp.csr_matrix(np.ones((1, 1)))]
    sparse = AllocationProblem(phi_q=phi, chi=prob.chi, b=-np.array([[50.0]]), f_ce=prob.f_ce,
                               f_pe=prob.f_pe, f0=prob.f0, balanced=[0])
    phi[0].data[:] = 2.0
    np.testing.assert_allclose(allocate(sparse, criterion="cubic", epsilon=0.0).activations[0],
                               cubic_rasmussen(50.0), rtol=1e-12)


def test_criterion_and_setting_validation() -> None:
    prob = rasmussen([100.0])
    with pytest.raises(AllocationError) as err:
        allocate(prob, criterion="cubicc")
    for name in CRITERIA:
        assert name in str(err.value)
    with pytest.raises(AllocationError, match="p >= 1"):
        allocate(prob, criterion="polynomial", p=0.5)
    with pytest.raises(AllocationError, match="normalization"):
        allocate(prob, criterion="minmax", normalization="max")
    with pytest.raises(AllocationError, match="method"):
        allocate(prob, method="fast")
    with pytest.raises(AllocationError, match="epsilon"):
        allocate(prob, epsilon=-1.0)
    with pytest.raises(AllocationError, match="reserve weight"):
        allocate(prob, reserves=-5.0)
    assert make_criterion("polynomial", p=2.0).problem_class == "QP"
    assert make_criterion("polynomial", p=1.0).problem_class == "LP"
    assert make_criterion("Cubic").problem_class == "POW"
    assert make_criterion("minmax").problem_class == "LP"


def test_epsilon_bounds_the_balanced_multiplier() -> None:
    """A looser ε lets the driver take up to ε of the moment: min/max with ε = 5 N·m and
    M = 100 N·m lowers the muscle moment to 95 N·m, so a = 95/225."""
    res = allocate(rasmussen([100.0]), criterion="minmax", epsilon=5.0)
    np.testing.assert_allclose(res.activations[0], [95 / 225] * 3, atol=1e-7)
    np.testing.assert_allclose(res.lambdas[0], [-5.0], atol=1e-7)


def test_no_warnings_on_normal_runs() -> None:
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        allocate(random_problem(1), criterion="cubic")
        allocate(random_problem(1), criterion="minmax")


def _joints(chi_rows: np.ndarray, moments: list) -> AllocationProblem:
    """Φ_q = I: every coordinate a balanced joint; the muscles must make ``moments`` (N·m)."""
    n, n_q = chi_rows.shape
    nf = len(moments)
    return AllocationProblem(phi_q=np.broadcast_to(np.eye(n_q), (nf, n_q, n_q)).copy(),
                             chi=np.tile(chi_rows[None], (nf, 1, 1)),
                             b=-np.asarray(moments, float), f_ce=np.ones((nf, n)),
                             f_pe=np.zeros((nf, n)), f0=np.ones(n), balanced=list(range(n_q)))


def test_degenerate_dual_dependent_rows_have_an_answer() -> None:
    """A degenerate dual, solved exactly by NATIVE itself (no fallback; KKT to rounding):

    (1) two balanced joints with the same moment arms r = (50, 20, 10) N·m and the same moment
    M: rank-deficient B, effectively one row r·a = M' (M' = M − ε, the band's near side), so
    Σa² gives a = M' r/Σr² (Σr² = 3000), Σa³ (3a_i² = y r_i) a = M' √r/Σ r^{3/2}, and min/max
    (α = 1, π = 0: every muscle at β) a = M'/Σr.

    (2) three joints, two muscles (more rows than muscles): arms (50, 10), (20, 30), (10, 5),
    moments made by a* = (0.3, 0.5) (and by 1.1 a*). The band set is a hexagon of size ~ε
    around a*; each criterion's answer is its vertex v = a* + ε B₁₂⁻¹(1, −1) with joint 1 at
    its upper side, joint 2 at its lower side (joint 3 then 0.04ε inside its band), since there
    the gradient ∇f = −μ₁ r₁ + μ₂ r₂ with μ >= 0 (computed below for 2a, 3a² and, the load
    of muscle 2 being the larger, ∇a₂ = (0, 1)): the KKT conditions of a convex problem, with
    μ > 0 (so the vertex is the only optimum of min/max, and its tie-break has nothing left)."""
    def native(res: AllocationResult, crit: str) -> None:
        assert set(res.status) == {"optimal"}, (crit, res.raw_status)
        assert all(r.startswith("native") and "fallback" not in r for r in res.raw_status), \
            res.raw_status
        cert = res.certificate
        assert np.all(cert.stationarity <= 1e-12) and np.all(cert.band_residual <= 1e-12)
        assert np.all(cert.rel_gap <= 1e-12)

    r = np.array([50.0, 20.0, 10.0])
    par = _joints(np.stack([r, r], axis=1), [[30.0, 30.0], [40.0, 40.0]])
    for crit in ("quadratic", "cubic", "minmax"):
        res = allocate(par, criterion=crit)
        native(res, crit)
        for k, m in enumerate((30.0, 40.0)):
            mp = m - DEFAULT_EPSILON
            ref = {"quadratic": mp * r / 3000.0, "cubic": mp * np.sqrt(r) / (r ** 1.5).sum(),
                   "minmax": np.full(3, mp / r.sum())}[crit]
            np.testing.assert_allclose(res.activations[k], ref, rtol=1e-12)
    chi = np.array([[50.0, 20.0, 10.0], [10.0, 30.0, 5.0]])
    a_star = np.array([0.3, 0.5])
    moments = [chi.T @ a_star, 1.1 * chi.T @ a_star]
    B = chi.T
    d = np.linalg.solve(B[:2], [DEFAULT_EPSILON, -DEFAULT_EPSILON])
    assert abs(B[2] @ d) < DEFAULT_EPSILON  # joint 3 inside its band at the vertex
    grads = {"quadratic": lambda a: 2.0 * a, "cubic": lambda a: 3.0 * a * a,
             "minmax": lambda a: np.array([0.0, 1.0])}
    for crit in ("quadratic", "cubic", "minmax"):
        res = allocate(_joints(chi, moments), criterion=crit)
        native(res, crit)
        for k, sc in enumerate((1.0, 1.1)):
            v = sc * a_star + d
            mu = np.linalg.solve(np.stack([-B[0], B[1]], axis=1), grads[crit](v))
            assert np.all(mu > 0.0), (crit, mu)
            np.testing.assert_allclose(res.activations[k], v, rtol=0, atol=1e-14)
        assert np.nanmax(res.bound_violation) <= 1e-9
