"""The package's own interpolating splines (:mod:`fccf.engine.splines`) against two independent
references: :func:`scipy.interpolate.make_interp_spline` (the same not-a-knot interpolant,
computed by scipy's own collocation solve) and closed forms (a spline of degree k reproduces
every polynomial of degree ≤ k exactly, with its derivatives)."""

import numpy as np
import pytest
from scipy.interpolate import make_interp_spline

from fccf.engine.splines import interpolating_spline, not_a_knot_knots


@pytest.mark.parametrize("k", [1, 2, 3, 4, 5])
@pytest.mark.parametrize("n", [6, 7, 13, 70, 400, 450])
@pytest.mark.parametrize("columns", [3, 5])
def test_same_spline_as_scipy(k, n, columns):
    """Knots equal; values and every derivative equal to 1e-12 of the derivative's own scale,
    inside the samples and one interval beyond them (extrapolation by the end pieces). Both
    solvers of the collocation system: the band sweep (≤ 400 sites, ≤ 4 columns) and LAPACK's
    banded solver (450 sites, or 5 columns)."""
    rng = np.random.default_rng(100 * k + n)
    x = np.cumsum(rng.uniform(0.005, 0.02, n))
    y = rng.normal(size=(n, columns))
    ours = interpolating_spline(x, y, k=k)
    ref = make_interp_spline(x, y, k=k)
    np.testing.assert_array_equal(ours.t, ref.t)
    h = x[1] - x[0]
    t = np.linspace(x[0] - h, x[-1] + h, 997)
    for d in range(k + 1):
        want = ref.derivative(d)(t) if d else ref(t)
        got = ours.derivative(d)(t) if d else ours(t)
        assert got.shape == want.shape == (len(t), columns)
        np.testing.assert_allclose(got, want, rtol=0, atol=1e-12 * np.abs(want).max())


def test_interpolates_and_reproduces_a_quintic():
    """y = 1 - 2x + x³ - 0.5x⁵ on 9 uneven sites: the quintic spline is the polynomial itself, so
    y'(t) = -2 + 3t² - 2.5t⁴ and y''(t) = 6t - 10t³ hold to round-off anywhere in the span."""
    x = np.array([0.0, 0.1, 0.35, 0.4, 0.7, 0.8, 1.1, 1.5, 1.6])
    s = interpolating_spline(x, 1 - 2 * x + x**3 - 0.5 * x**5, k=5)
    t = np.linspace(0.0, 1.6, 41)
    np.testing.assert_allclose(s(t), 1 - 2 * t + t**3 - 0.5 * t**5, atol=1e-12)
    np.testing.assert_allclose(s.derivative(1)(t), -2 + 3 * t**2 - 2.5 * t**4, atol=1e-10)
    np.testing.assert_allclose(s.derivative(2)(t), 6 * t - 10 * t**3, atol=1e-9)
    np.testing.assert_allclose(s.derivative(5)(t), -60.0, rtol=1e-7)   # d⁵/dx⁵ of -x⁵/2
    assert np.all(s.derivative(6)(t) == 0.0)


def test_knots_hand_worked():
    """Sites 0..7: degree 5 keeps sites 3 and 4 as interior knots (drops (k+1)/2 = 3 from each
    end of 0..7), degree 4 the midpoints 2.5 and 3.5, 4.5 (drops k/2 = 2 of the 7 midpoints each
    side); both ends repeated k + 1 times."""
    x = np.arange(8.0)
    np.testing.assert_array_equal(not_a_knot_knots(x, 5), [0] * 6 + [3, 4] + [7] * 6)
    np.testing.assert_array_equal(not_a_knot_knots(x, 4), [0] * 5 + [2.5, 3.5, 4.5] + [7] * 5)


def test_bad_sites():
    with pytest.raises(ValueError, match="needs >= 6 sites"):
        interpolating_spline(np.arange(5.0), np.zeros(5), k=5)
    with pytest.raises(ValueError, match="strictly increasing"):
        interpolating_spline(np.array([0, 1, 1, 2, 3, 4.0]), np.zeros(6), k=5)


def test_splines_on_the_same_knots_share_their_basis(monkeypatch):
    """Two sampled trajectories at the same times (a driver's angle and a point's x, y) have the
    same knots: evaluated at the same frames, the second takes the first's B-spline basis (one
    Cox–de Boor evaluation for both) and gives, to the bit, what its own basis gives; other
    frames or another degree evaluate theirs. y = x² and y = (x, 3x) are in the quintic space:
    at x = 0.5 the values are 0.25 and (0.5, 1.5)."""
    from fccf.engine import splines

    x = np.linspace(0.0, 1.0, 11)
    a = interpolating_spline(x, x**2, k=5)
    b = interpolating_spline(x, np.stack([x, 3 * x], axis=1), k=5)
    c = interpolating_spline(x, x**2, k=3)
    calls = []
    plain = splines._basis
    monkeypatch.setattr(splines, "_basis", lambda *args: calls.append(args) or plain(*args))
    splines._BASES.clear()
    t = np.array([0.5, 0.25, 0.75])
    np.testing.assert_allclose(a(t), [0.25, 0.0625, 0.5625], atol=1e-14)
    got = b(t)
    assert len(calls) == 1  # b took a's basis
    np.testing.assert_allclose(got[0], [0.5, 1.5], atol=1e-14)
    i, w = plain(b.t, b.k, t)
    cb = b.c.reshape(b.c.shape[0], -1)
    want = sum(w[:, r:r + 1] * cb[i - b.k + r] for r in range(b.k + 1))
    assert np.array_equal(got, want)
    c(t)
    b(t[:2])
    assert len(calls) == 3  # another degree, other frames
    i, w = splines._BASES[(5, a.t.tobytes(), t.tobytes())]
    assert not w.flags.writeable and not i.flags.writeable
