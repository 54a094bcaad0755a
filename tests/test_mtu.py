"""Rigid-tendon Hill-type MTU: hand-worked geometry, isometric force, shapes, errors."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from musclealloc.exceptions import MuscleError
from musclealloc.muscles.curves import DEGROOTE2016, THELEN2003, Thelen2003Curves
from musclealloc.muscles.mtu import MTUState, MuscleParameters, mtu_forces, rigid_tendon_kinematics

DEG = math.pi / 180.0


def muscle(**kw) -> MuscleParameters:
    base = dict(
        name="test_m",
        max_isometric_force=1000.0,
        optimal_fiber_length=0.05,
        tendon_slack_length=0.2,
        pennation_at_optimal=25 * DEG,
    )
    base.update(kw)
    return MuscleParameters(**base)


def test_pennation_at_optimal_length():
    """l_mt − l_ts = l_o cos α_o = 0.05·cos25° ⇒ l_m = sqrt((l_o cos α_o)² + (l_o sin α_o)²) = l_o,
    cos α = cos α_o = 0.906308."""
    p = muscle()
    lm, cos_a, vm, slack = rigid_tendon_kinematics(p, 0.2 + 0.05 * math.cos(25 * DEG), 0.0)
    assert float(lm) == pytest.approx(0.05, rel=1e-12)
    assert float(cos_a) == pytest.approx(0.906308, rel=1e-6)
    assert float(vm) == 0.0 and not bool(slack)


def test_pennation_pythagorean_case():
    """α_o = 30°, l_o = 0.05 ⇒ h = 0.025; x = l_mt − l_ts = 0.06 ⇒ l_m = sqrt(0.06² + 0.025²)
    = 0.065 (5-12-13 triangle), cos α = 12/13, v_m = v_mt·12/13 = 0.13·12/13 = 0.12 m/s."""
    p = muscle(pennation_at_optimal=30 * DEG)
    s = mtu_forces(p, np.array([0.26]), np.array([0.13]))
    assert s.fiber_length[0] == pytest.approx(0.065, rel=1e-12)
    assert s.cos_alpha[0] == pytest.approx(12 / 13, rel=1e-12)
    assert s.fiber_velocity[0] == pytest.approx(0.12, rel=1e-12)
    assert s.lm_norm[0] == pytest.approx(1.3, rel=1e-12)
    # ṽ = 0.12/(10·0.05) = 0.24
    assert s.vm_norm[0] == pytest.approx(0.24, rel=1e-12)


def test_fibre_velocity_is_time_derivative_of_fibre_length():
    """v_m = v_mt cos α against a central difference of l_m(l_mt(t)), l_mt = 0.25 + 0.02 sin t."""
    p = muscle()
    t = np.linspace(0.0, 3.0, 31)
    dt = 1e-6
    l_mt = lambda tt: 0.25 + 0.02 * np.sin(tt)  # noqa: E731
    v_mt = 0.02 * np.cos(t)
    lm_p = rigid_tendon_kinematics(p, l_mt(t + dt), 0.0)[0]
    lm_m = rigid_tendon_kinematics(p, l_mt(t - dt), 0.0)[0]
    vm = rigid_tendon_kinematics(p, l_mt(t), v_mt)[2]
    np.testing.assert_allclose(vm, (lm_p - lm_m) / (2 * dt), rtol=1e-6, atol=1e-12)


def test_no_pennation():
    """α_o = 0: l_m = l_mt − l_ts, cos α = 1, v_m = v_mt."""
    p = muscle(pennation_at_optimal=0.0)
    lm, cos_a, vm, _ = rigid_tendon_kinematics(p, [0.24, 0.26], [0.1, -0.2])
    np.testing.assert_allclose(lm, [0.04, 0.06], rtol=1e-12)
    np.testing.assert_allclose(cos_a, [1.0, 1.0])
    np.testing.assert_allclose(vm, [0.1, -0.2])


@pytest.mark.parametrize(
    "curves, factor, tol",
    [
        (THELEN2003, 1.0, 1e-12),  # f_L(1) = 1, f_V(0) = 1 exactly
        (DEGROOTE2016, 1.0021192, 1e-6),  # f_L(1) = 1, f_V(0) = d1 asinh(d3) + d4 = 1.0021192
    ],
)
def test_isometric_force_at_optimal_length(curves, factor, tol):
    """l_m = l_o, v = 0, a = 1: F = F0 cos α_o · f_L(1) f_V(0) = 1558·cos17°·factor (N);
    f_PE(1) = 0. med_gas values: F0 = 1558 N, l_o = 0.06 m, α_o = 17°, cos17° = 0.956305.
    De Groote's isometric force is F0 cos α_o within 0.25 % (its f_V(0) is a fit)."""
    p = MuscleParameters("med_gas_r", 1558.0, 0.06, 0.39, 0.29670597)
    l_mt = 0.39 + 0.06 * math.cos(0.29670597)
    s = mtu_forces(p, np.full(3, l_mt), np.zeros(3), curves=curves)
    expected = 1558.0 * 0.956305 * factor
    np.testing.assert_allclose(s.force(1.0), expected, rtol=max(tol, 1e-6))
    np.testing.assert_allclose(s.f_passive, 0.0, atol=1e-12)
    assert abs(s.force(1.0)[0] / (1558.0 * math.cos(0.29670597)) - 1.0) < 2.5e-3


def test_passive_force_at_sixty_percent_strain():
    """α_o = 0, l_m = 1.6 l_o: f_PE = 1 (Thelen), so f_passive = F0 = 1000 N;
    f_L(1.6) = exp(−0.36/0.45) = exp(−0.8) = 0.449329 ⇒ f_ce_available = 449.329 N."""
    p = muscle(pennation_at_optimal=0.0)
    s = mtu_forces(p, [0.2 + 0.08], [0.0])
    assert s.f_passive[0] == pytest.approx(1000.0, rel=1e-12)
    assert s.f_ce_available[0] == pytest.approx(449.329, rel=1e-6)
    assert s.strength[0] == pytest.approx(1449.329, rel=1e-6)


def test_shortening_at_max_velocity_gives_no_active_force():
    """α_o = 0, l_o = 0.05, v_max = 10 l_o/s ⇒ v_max l_o = 0.5 m/s;
    v_mt = −0.5 m/s ⇒ ṽ = −1 ⇒ f_V = 0."""
    p = muscle(pennation_at_optimal=0.0)
    s = mtu_forces(p, [0.25], [-0.5])
    assert s.vm_norm[0] == pytest.approx(-1.0)
    assert s.f_ce_available[0] == pytest.approx(0.0, abs=1e-12)


def test_force_is_affine_in_activation():
    p = muscle()
    s = mtu_forces(p, np.linspace(0.22, 0.28, 7), np.linspace(-0.2, 0.2, 7))
    a = np.linspace(0, 1, 7)
    np.testing.assert_allclose(s.force(a), a * s.f_ce_available + s.f_passive)
    np.testing.assert_allclose(s.force(1.0), s.strength)
    np.testing.assert_allclose(s.force(0.0), s.f_passive)
    assert isinstance(s, MTUState) and s.muscles == ("test_m",)


def test_many_muscles_match_single_muscle_results():
    """(n_frames, n_muscles) input equals column-by-column single-muscle calls."""
    ps = [muscle(name="a"), muscle(name="b", optimal_fiber_length=0.08, tendon_slack_length=0.1,
                                   pennation_at_optimal=5 * DEG, max_contraction_velocity=8.0)]
    rng = np.random.default_rng(0)
    l_mt = np.column_stack([rng.uniform(0.22, 0.27, 5), rng.uniform(0.15, 0.2, 5)])
    v_mt = rng.uniform(-0.3, 0.3, (5, 2))
    both = mtu_forces(ps, l_mt, v_mt, curves=DEGROOTE2016)
    assert both.f_ce_available.shape == (5, 2) and both.muscles == ("a", "b")
    for j, p in enumerate(ps):
        one = mtu_forces(p, l_mt[:, j], v_mt[:, j], curves=DEGROOTE2016)
        np.testing.assert_allclose(both.f_ce_available[:, j], one.f_ce_available)
        np.testing.assert_allclose(both.f_passive[:, j], one.f_passive)
    with pytest.raises(MuscleError, match="last axis"):
        mtu_forces(ps, l_mt[:, :1], v_mt[:, :1])


def test_custom_curve_set_is_used():
    class Flat:
        name = "flat"
        citation = "none"

        def active_force_length(self, l):
            return np.ones_like(np.asarray(l, dtype=float))

        def passive_force_length(self, l):
            return np.zeros_like(np.asarray(l, dtype=float))

        def force_velocity(self, v):
            return np.full_like(np.asarray(v, dtype=float), 0.5)

    p = muscle(pennation_at_optimal=0.0)
    s = mtu_forces(p, [0.23, 0.29], [0.0, 0.4], curves=Flat())
    np.testing.assert_allclose(s.f_ce_available, 500.0)
    with pytest.raises(MuscleError, match="curves"):
        mtu_forces(p, [0.23], [0.0], curves=object())


def test_slack_mtu_raises_naming_muscle_and_frames():
    p = muscle(name="soleus_r")
    with pytest.raises(MuscleError) as err:
        mtu_forces(p, [0.25, 0.19, 0.2, 0.26], np.zeros(4))
    msg = str(err.value)
    assert "soleus_r" in msg and "tendon_slack_length" in msg and "[1, 2]" in msg


def test_slack_mtu_zero_option():
    """on_slack='zero': frames with l_mt ≤ l_ts have zero forces and are flagged."""
    p = muscle()
    s = mtu_forces(p, [0.25, 0.19, 0.2], np.ones(3), on_slack="zero")
    np.testing.assert_array_equal(s.slack, [False, True, True])
    np.testing.assert_allclose(s.f_ce_available[1:], 0.0)
    np.testing.assert_allclose(s.f_passive[1:], 0.0)
    np.testing.assert_allclose(s.fiber_velocity[1:], 0.0)
    assert s.f_ce_available[0] > 0
    with pytest.raises(MuscleError, match="on_slack"):
        mtu_forces(p, [0.25], [0.0], on_slack="clamp")


def test_non_finite_input_rejected():
    with pytest.raises(MuscleError, match="test_m.*l_mt"):
        mtu_forces(muscle(), [0.25, np.nan], [0.0, 0.0])


@pytest.mark.parametrize(
    "field, value",
    [
        ("max_isometric_force", -1.0),
        ("max_isometric_force", "strong"),
        ("optimal_fiber_length", 0.0),
        ("tendon_slack_length", -0.1),
        ("pennation_at_optimal", math.pi / 2),
        ("max_contraction_velocity", 0.0),
        ("optimal_fiber_length", float("nan")),
    ],
)
def test_parameter_validation_names_muscle_and_field(field, value):
    with pytest.raises(MuscleError) as err:
        muscle(name="tib_ant_r", **{field: value})
    assert "tib_ant_r" in str(err.value) and field in str(err.value)


def test_parameter_defaults_and_derived():
    p = MuscleParameters("x", 100, 0.1, 0.2, 30 * DEG)
    assert p.max_contraction_velocity == 10.0 and isinstance(p.max_isometric_force, float)
    assert p.fiber_thickness == pytest.approx(0.05)
    assert p.max_velocity == pytest.approx(1.0)
    with pytest.raises(MuscleError, match="name"):
        MuscleParameters("", 100, 0.1, 0.2, 0.0)


@given(
    x=st.floats(min_value=1e-4, max_value=0.2),
    alpha=st.floats(min_value=0.0, max_value=1.2),
)
def test_constant_thickness_invariant(x, alpha):
    """l_m sin α = l_o sin α_o and l_m cos α = l_mt − l_ts for any admissible length."""
    p = muscle(pennation_at_optimal=alpha)
    lm, cos_a, _, _ = rigid_tendon_kinematics(p, 0.2 + x, 0.0)
    lm, cos_a = float(lm), float(cos_a)
    assert lm * cos_a == pytest.approx(x, rel=1e-9)
    # (l_m sin α)² = l_m² − (l_m cos α)²: sin α itself, from cos α, keeps only half the digits
    # when α is tiny (√eps ≈ 1.5e-8 rad), so the squares are compared, to rounding of l_m²
    h = 0.05 * math.sin(alpha)
    assert abs(lm * lm - (lm * cos_a) ** 2 - h * h) <= 1e-12 * lm * lm


def test_thelen_default_is_the_default_curve_set():
    p = muscle()
    a = mtu_forces(p, [0.25], [0.1])
    b = mtu_forces(p, [0.25], [0.1], curves=Thelen2003Curves())
    np.testing.assert_allclose(a.f_ce_available, b.f_ce_available)


def test_a_fibre_stretched_beyond_its_range_is_a_warning():
    """l_o = 0.1 m, l_ts = 0.2 m, α_o = 0, so l̃ = (l_mt − 0.2)/0.1: l_mt = 0.44 m is 2.4
    optimal lengths (no warning), 0.46 m is 2.6 (beyond 2.5: Thelen's passive force there,
    (e^{5·1.6/0.6} − 1)/(e^5 − 1) = 4188 F0, is what no posture gives). A model in mm puts
    l_mt ~1000 times l_o + l_ts: the warning names the muscle, the stretch, the MTU length and
    l_o + l_ts, and the likely causes."""
    import warnings

    p = MuscleParameters("flexor", max_isometric_force=1000.0, optimal_fiber_length=0.1,
                         tendon_slack_length=0.2, pennation_at_optimal=0.0)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        mtu_forces(p, np.array([0.30, 0.44]), np.zeros(2))
    with pytest.warns(UserWarning) as got:
        state = mtu_forces(p, np.array([0.30, 0.44, 0.46]), np.zeros(3))
    msg = str(got[0].message)
    assert msg.startswith("muscle 'flexor': fibre up to 2.6 optimal lengths in 1 frame(s) (MTU "
                          "length 0.46 m against l_o + l_ts = 0.3 m) (beyond 2.5")
    assert "other units (a model in mm?)" in msg
    np.testing.assert_allclose(state.f_passive[2] / 1000.0,
                               (math.exp(5 * 1.6 / 0.6) - 1) / (math.exp(5) - 1), rtol=1e-9)
