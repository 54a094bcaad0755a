"""Millard2012EquilibriumMuscle's default curves: quintic Bézier "smooth segmented functions".

Millard M, Uchida T, Seth A, Delp SL (2013) Flexing computational muscle: modeling and simulation
of musculotendon dynamics. J Biomech Eng 135:021005. The curves are built as opensim-core builds
them (``SmoothSegmentedFunctionFactory``, ``SegmentedQuinticBezierToolkit``; read there,
implemented independently): each curve is a chain of quintic Bézier "corner" segments, each from
a point ``(x0, y0)`` with slope ``dydx0`` to ``(x1, y1)`` with slope ``dydx1``; the two slope
lines meet at ``(xC, yC)`` and the six control points are ``P0 = (x0, y0)``,
``P1 = P2 = P0 + c (C − P0)``, ``P3 = P4 = P5 + c (C − P5)``, ``P5 = (x1, y1)`` with
``c = 0.1 + 0.8 curviness``. Outside the first and last knots the curve continues linearly with
the end slopes. A value at ``x`` solves ``x(u) = x`` for the segment's Bézier parameter ``u``
(monotone in ``u``; Newton from a tabulated guess on the power-basis polynomials, bisection
where it does not reach 1e-13) and returns ``y(u)``.

Defaults (opensim-core's constructors, the properties a ``.osim`` may override):

* active force–length (``ActiveForceLengthCurve``): ``min_norm_active_fiber_length`` 0.4441,
  ``transition_norm_fiber_length`` 0.73, ``max_norm_active_fiber_length`` 1.8123,
  ``shallow_ascending_slope`` 0.8616, ``minimum_value`` 0.1 (gait10dof18musc sets 0); plateau at
  l̃ = 1, curviness 1; five segments.
* force–velocity (``ForceVelocityCurve``): ``concentric_slope_at_vmax`` 0,
  ``concentric_slope_near_vmax`` 0.25, ``isometric_slope`` 5, ``eccentric_slope_at_vmax`` 0,
  ``eccentric_slope_near_vmax`` 0.15, ``max_eccentric_velocity_force_multiplier`` 1.4,
  ``concentric_curviness`` 0.6, ``eccentric_curviness`` 0.9; ṽ = v/(v_max l_o), negative
  shortening, knots at ṽ = −1, −0.9, 0, 0.9, 1.
* passive fibre force–length (``FiberForceLengthCurve``): ``strain_at_zero_force`` 0,
  ``strain_at_one_norm_force`` 0.7, and (when none of the three is given) stiffness at one norm
  force ``2/(e1 − e0)``, stiffness at low force 0.2, curviness 0.75.

All functions are vectorised (any array shape in, the same shape out). :class:`Millard2012Curves`
is a :class:`~musclealloc.muscles.curves.CurveSet`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import ArrayLike

from musclealloc.exceptions import MuscleError

__all__ = ["SmoothSegmentedFunction", "Millard2012Curves", "MILLARD2012",
           "active_force_length_curve", "force_velocity_curve", "fiber_force_length_curve"]

_BINOM = np.array([1.0, 5.0, 10.0, 10.0, 5.0, 1.0])
_ROOT_EPS = math.sqrt(np.finfo(float).eps)


def _bezier(u: np.ndarray, pts: np.ndarray) -> np.ndarray:
    """Quintic Bézier ``Σ C(5,k) (1−u)^(5−k) u^k P_k``; ``u: (n,)``, ``pts: (n, 6)``."""
    k = np.arange(6)
    basis = _BINOM * (1.0 - u[:, None]) ** (5 - k) * u[:, None] ** k
    return np.sum(basis * pts, axis=1)


def _power_basis() -> np.ndarray:
    """``M (6, 6)`` with ``B(u) = Σ_j (M @ P)_j u^j`` for the quintic Bézier of points ``P``."""
    m = np.zeros((6, 6))
    for k in range(6):
        for j in range(k, 6):
            m[j, k] = math.comb(5, k) * math.comb(5 - k, j - k) * (-1) ** (j - k)
    return m


_M = _power_basis()


def _horner(coef: np.ndarray, u: np.ndarray) -> np.ndarray:
    """``Σ_j coef[:, j] u^j`` for ``coef: (n, d)``, ``u: (n,)``."""
    out = coef[:, -1].copy()
    for j in range(coef.shape[1] - 2, -1, -1):
        out = out * u + coef[:, j]
    return out


def corner_control_points(x0: float, y0: float, dydx0: float, x1: float, y1: float,
                          dydx1: float, c: float) -> tuple[np.ndarray, np.ndarray]:
    """The six x and y control points of one corner segment (module docstring); ``c`` is the
    scaled curviness in [0, 1]."""
    if abs(dydx0 - dydx1) > _ROOT_EPS:
        xc = (y1 - y0 - x1 * dydx1 + x0 * dydx0) / (dydx0 - dydx1)
    else:
        xc = 0.5 * (x1 + x0)
    yc = (xc - x1) * dydx1 + y1
    a = (xc - x0) ** 2 + (yc - y0) ** 2
    b = (xc - x1) ** 2 + (yc - y1) ** 2
    d = (x1 - x0) ** 2 + (y1 - y0) ** 2
    if not (d > a and d > b):
        raise MuscleError(f"Bezier corner ({x0:g}, {y0:g}) -> ({x1:g}, {y1:g}): the slope lines "
                          "do not meet in a C-shaped corner")
    x0m, y0m = x0 + c * (xc - x0), y0 + c * (yc - y0)
    x1m, y1m = x1 + c * (xc - x1), y1 + c * (yc - y1)
    return (np.array([x0, x0m, x0m, x1m, x1m, x1]), np.array([y0, y0m, y0m, y1m, y1m, y1]))


def _scale_curviness(curviness: float) -> float:
    if not 0.0 <= curviness <= 1.0:
        raise MuscleError(f"curviness must be in [0, 1], got {curviness:g}")
    return 0.1 + 0.8 * curviness


@dataclass(frozen=True)
class SmoothSegmentedFunction:
    """A chain of quintic Bézier segments ``ctrl_x, ctrl_y: (n_segments, 6)``, linear beyond
    ``x0``/``x1`` with values ``y0``/``y1`` and slopes ``dydx0``/``dydx1``."""

    ctrl_x: np.ndarray
    ctrl_y: np.ndarray
    x0: float
    x1: float
    y0: float
    y1: float
    dydx0: float
    dydx1: float
    name: str = field(default="curve")

    def __call__(self, x: ArrayLike) -> np.ndarray:
        """The curve's value at ``x`` (any shape)."""
        xa = np.asarray(x, dtype=float)
        flat = xa.ravel()
        out = np.empty_like(flat)
        lo, hi = flat < self.x0, flat > self.x1
        out[lo] = self.y0 + self.dydx0 * (flat[lo] - self.x0)
        out[hi] = self.y1 + self.dydx1 * (flat[hi] - self.x1)
        inside = ~(lo | hi) & np.isfinite(flat)
        out[~np.isfinite(flat)] = np.nan
        if np.any(inside):
            xi = flat[inside]
            starts = self.ctrl_x[:, 0]
            idx = np.clip(np.searchsorted(starts, xi, side="right") - 1, 0, len(starts) - 1)
            u = self._solve_u(xi, idx)
            out[inside] = _horner(self._cy[idx], u)
        return out.reshape(xa.shape)

    def __post_init__(self) -> None:
        object.__setattr__(self, "_cx", self.ctrl_x @ _M.T)  # power-basis coefficients
        object.__setattr__(self, "_cy", self.ctrl_y @ _M.T)
        object.__setattr__(self, "_cdx", self._cx[:, 1:] * np.arange(1, 6))
        ut = np.linspace(0.0, 1.0, 65)
        object.__setattr__(self, "_utab", ut)
        object.__setattr__(self, "_xtab", np.stack([_bezier(ut, np.broadcast_to(px, (65, 6)))
                                                    for px in self.ctrl_x]))

    def _solve_u(self, x: np.ndarray, idx: np.ndarray) -> np.ndarray:
        """``u ∈ [0, 1]`` with ``x(u) = x`` on segment ``idx`` (x(u) increasing): a table
        guess, Newton, and bisection for any point Newton leaves above 1e-13."""
        u = np.empty_like(x)
        for seg in np.unique(idx):
            m = idx == seg
            u[m] = np.interp(x[m], self._xtab[seg], self._utab)
        cx, cdx = self._cx[idx], self._cdx[idx]
        for _ in range(4):
            d = _horner(cdx, u)
            f = _horner(cx, u) - x
            u = np.clip(u - np.where(d > 0, f / np.where(d > 0, d, 1.0), 0.0), 0.0, 1.0)
        bad = np.abs(_horner(cx, u) - x) > 1e-13
        if np.any(bad):
            px = self.ctrl_x[idx[bad]]
            xb = x[bad]
            lo, hi = np.zeros_like(xb), np.ones_like(xb)
            for _ in range(52):
                mid = 0.5 * (lo + hi)
                below = _bezier(mid, px) < xb
                lo = np.where(below, mid, lo)
                hi = np.where(below, hi, mid)
            u[bad] = 0.5 * (lo + hi)
        return u


def active_force_length_curve(min_norm_active_fiber_length: float = 0.4441,
                              transition_norm_fiber_length: float = 0.73,
                              max_norm_active_fiber_length: float = 1.8123,
                              shallow_ascending_slope: float = 0.8616,
                              minimum_value: float = 0.1) -> SmoothSegmentedFunction:
    """OpenSim's ``ActiveForceLengthCurve`` (plateau at l̃ = 1, curviness 1).

    Lengths are fibre lengths normalised by the optimal fibre length (l̃), forces by the
    maximum isometric force.

    Args:
        min_norm_active_fiber_length: l̃ where the curve reaches ``minimum_value`` on the
            ascending limb.
        transition_norm_fiber_length: l̃ where the steep ascending limb meets the shallow one.
        max_norm_active_fiber_length: l̃ where the descending limb reaches ``minimum_value``.
        shallow_ascending_slope: slope of the shallow ascending limb (per unit l̃).
        minimum_value: the curve's value below ``min_…`` and above ``max_…`` (normalised force).

    Raises:
        MuscleError: lengths not ``0 <= min < transition < 1 < max``, or ``minimum_value`` /
            ``shallow_ascending_slope`` out of range.
    """
    x0, x1, x2, x3 = (min_norm_active_fiber_length, transition_norm_fiber_length, 1.0,
                      max_norm_active_fiber_length)
    ylow, dydx = minimum_value, shallow_ascending_slope
    if not (x0 >= 0 and x1 > x0 + _ROOT_EPS and x2 > x1 + _ROOT_EPS and x3 > x2 + _ROOT_EPS):
        raise MuscleError("active force-length: need 0 <= min < transition < 1 < max lengths")
    if ylow < 0 or not 0 <= dydx < (1 - ylow) / (x2 - x1):
        raise MuscleError("active force-length: minimum_value or shallow_ascending_slope out of "
                          "range")
    c = _scale_curviness(1.0)
    x_delta = 0.05 * x2
    xs = x2 - x_delta
    y0, dydx0 = 0.0, 0.0
    y1 = 1.0 - dydx * (xs - x1)
    dydx01 = 1.25 * (y1 - y0) / (x1 - x0)
    x01, y01 = x0 + 0.5 * (x1 - x0), y0 + 0.5 * (y1 - y0)
    x1s, y1s = x1 + 0.5 * (xs - x1), y1 + 0.5 * (1.0 - y1)
    y2, dydx2 = 1.0, 0.0
    y3, dydx3 = 0.0, 0.0
    x23 = (x2 + x_delta) + 0.5 * (x3 - (x2 + x_delta))
    y23 = y2 + 0.5 * (y3 - y2)
    dydx23 = (y3 - y2) / ((x3 - x_delta) - (x2 + x_delta))
    segs = [
        corner_control_points(x0, ylow, dydx0, x01, y01, dydx01, c),
        corner_control_points(x01, y01, dydx01, x1s, y1s, dydx, c),
        corner_control_points(x1s, y1s, dydx, x2, y2, dydx2, c),
        corner_control_points(x2, y2, dydx2, x23, y23, dydx23, c),
        corner_control_points(x23, y23, dydx23, x3, ylow, dydx3, c),
    ]
    return SmoothSegmentedFunction(np.array([s[0] for s in segs]), np.array([s[1] for s in segs]),
                                   x0, x3, ylow, ylow, 0.0, 0.0, "active_force_length")


def force_velocity_curve(concentric_slope_at_vmax: float = 0.0,
                         concentric_slope_near_vmax: float = 0.25,
                         isometric_slope: float = 5.0,
                         eccentric_slope_at_vmax: float = 0.0,
                         eccentric_slope_near_vmax: float = 0.15,
                         max_eccentric_velocity_force_multiplier: float = 1.4,
                         concentric_curviness: float = 0.6,
                         eccentric_curviness: float = 0.9) -> SmoothSegmentedFunction:
    """OpenSim's ``ForceVelocityCurve`` (ṽ negative = shortening).

    ṽ is the fibre velocity normalised by the maximum contraction velocity (knots at ṽ = −1,
    −0.9, 0, 0.9, 1); the value is the force multiplier (1 at ṽ = 0).

    Args:
        concentric_slope_at_vmax: slope at ṽ = −1.
        concentric_slope_near_vmax: slope at ṽ = −0.9.
        isometric_slope: slope at ṽ = 0.
        eccentric_slope_at_vmax: slope at ṽ = 1.
        eccentric_slope_near_vmax: slope at ṽ = 0.9.
        max_eccentric_velocity_force_multiplier: the value at ṽ = 1 (> 1).
        concentric_curviness: curviness in [0, 1] of the segments with ṽ < 0.
        eccentric_curviness: curviness in [0, 1] of the segments with ṽ > 0.

    Raises:
        MuscleError: ``max_eccentric_velocity_force_multiplier <= 1``, a curviness outside [0, 1].
    """
    fmax_e = max_eccentric_velocity_force_multiplier
    if fmax_e <= 1.0:
        raise MuscleError("force-velocity: max_eccentric_velocity_force_multiplier must be > 1")
    c_c, c_e = _scale_curviness(concentric_curviness), _scale_curviness(eccentric_curviness)
    d_c, d_nc, d_iso = concentric_slope_at_vmax, concentric_slope_near_vmax, isometric_slope
    d_e, d_ne = eccentric_slope_at_vmax, eccentric_slope_near_vmax
    x_c, y_c = -1.0, 0.0
    x_nc = -0.9
    y_nc = y_c + 0.5 * d_nc * (x_nc - x_c) + 0.5 * d_c * (x_nc - x_c)
    x_e, y_e = 1.0, fmax_e
    x_ne = 0.9
    y_ne = y_e + 0.5 * d_ne * (x_ne - x_e) + 0.5 * d_e * (x_ne - x_e)
    segs = [
        corner_control_points(x_c, y_c, d_c, x_nc, y_nc, d_nc, c_c),
        corner_control_points(x_nc, y_nc, d_nc, 0.0, 1.0, d_iso, c_c),
        corner_control_points(0.0, 1.0, d_iso, x_ne, y_ne, d_ne, c_e),
        corner_control_points(x_ne, y_ne, d_ne, x_e, y_e, d_e, c_e),
    ]
    return SmoothSegmentedFunction(np.array([s[0] for s in segs]), np.array([s[1] for s in segs]),
                                   x_c, x_e, y_c, y_e, d_c, d_e, "force_velocity")


def fiber_force_length_curve(strain_at_zero_force: float = 0.0,
                             strain_at_one_norm_force: float = 0.7,
                             stiffness_at_low_force: float | None = None,
                             stiffness_at_one_norm_force: float | None = None,
                             curviness: float | None = None) -> SmoothSegmentedFunction:
    """OpenSim's ``FiberForceLengthCurve`` (passive fibre force over normalised length).

    The curve is 0 up to l̃ = 1 + ``strain_at_zero_force`` and 1 (normalised force) at
    l̃ = 1 + ``strain_at_one_norm_force``.

    Args:
        strain_at_zero_force: fibre strain ``e0`` where the passive force starts.
        strain_at_one_norm_force: fibre strain ``e1`` of one normalised force.
        stiffness_at_low_force: slope at the toe (per unit l̃); with the next two, or None.
        stiffness_at_one_norm_force: slope at ``e1``; None: ``2/(e1 − e0)``.
        curviness: in [0, 1]; None: 0.75 (and the low-force stiffness 0.2).

    Raises:
        MuscleError: only some of the three optional values given, strains or stiffnesses out
            of range.
    """
    e0, e1 = strain_at_zero_force, strain_at_one_norm_force
    given = [v is not None for v in (stiffness_at_low_force, stiffness_at_one_norm_force,
                                     curviness)]
    if any(given) and not all(given):
        raise MuscleError("fiber force-length: stiffness_at_low_force, "
                          "stiffness_at_one_norm_force and curviness must all be set or none")
    if all(given):
        k_low, k_iso, curv = stiffness_at_low_force, stiffness_at_one_norm_force, curviness
    else:
        k_iso, k_low, curv = 2.0 / (e1 - e0), 0.2, 0.75
    if not (e1 > e0 and k_iso > 1.0 / (e1 - e0) and 0.0 < k_low < 1.0 / (e1 - e0)):
        raise MuscleError("fiber force-length: strains or stiffnesses out of range")
    c = _scale_curviness(curv)
    x_zero, y_zero = 1.0 + e0, 0.0
    x_iso, y_iso = 1.0 + e1, 1.0
    delta = min(0.1 / k_iso, 0.1 * (x_iso - x_zero))
    x_low = x_zero + delta
    x_foot = x_zero + 0.5 * (x_low - x_zero)
    y_low = k_low * (x_low - x_foot)
    segs = [
        corner_control_points(x_zero, y_zero, 0.0, x_low, y_low, k_low, c),
        corner_control_points(x_low, y_low, k_low, x_iso, y_iso, k_iso, c),
    ]
    return SmoothSegmentedFunction(np.array([s[0] for s in segs]), np.array([s[1] for s in segs]),
                                   x_zero, x_iso, y_zero, y_iso, 0.0, k_iso,
                                   "passive_force_length")


@dataclass(frozen=True)
class Millard2012Curves:
    """The three Millard2012 curves as a :class:`~musclealloc.muscles.curves.CurveSet` (defaults as
    opensim-core's; pass the ``.osim``'s values to override)."""

    active: SmoothSegmentedFunction = field(default_factory=active_force_length_curve)
    velocity: SmoothSegmentedFunction = field(default_factory=force_velocity_curve)
    passive: SmoothSegmentedFunction = field(default_factory=fiber_force_length_curve)
    name: str = "millard2012"
    citation: str = ("Millard M, Uchida T, Seth A, Delp SL (2013) Flexing computational muscle: "
                     "modeling and simulation of musculotendon dynamics. J Biomech Eng "
                     "135:021005")

    def active_force_length(self, lm_norm: ArrayLike) -> np.ndarray:
        """f_L(l̃)."""
        return self.active(lm_norm)

    def passive_force_length(self, lm_norm: ArrayLike) -> np.ndarray:
        """f_PE(l̃)."""
        return self.passive(lm_norm)

    def force_velocity(self, vm_norm: ArrayLike) -> np.ndarray:
        """f_V(ṽ), ṽ negative = shortening."""
        return self.velocity(vm_norm)


#: The default Millard2012 curves (opensim-core's defaults).
MILLARD2012 = Millard2012Curves()
