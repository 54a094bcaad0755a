"""Force curves of OpenSim's Thelen2003Muscle and DeGrooteFregly2016Muscle (vectorised).

Both as opensim-core 4.6 defines them (``Thelen2003Muscle.cpp`` ``calcfal``, ``calcfpe``,
``calcdlceN``, ``calcfvInv``; ``DeGrooteFregly2016Muscle.h`` ``calcActiveForceLengthMultiplier``,
``calcPassiveForceMultiplier``, ``calcForceVelocityMultiplier``; read there, implemented
independently), with the same default parameters, and the same interface as
:class:`musclealloc.muscles.millard.Millard2012Curves` (``active_force_length(l̃)``,
``passive_force_length(l̃)``, ``force_velocity(ṽ)``; ``l̃`` fibre length over optimal, ``ṽ``
fibre velocity in optimal lengths per second over ``max_contraction_velocity``, negative when
shortening). Arrays of any shape, dimensionless.

**Thelen 2003** (Thelen DG (2003) J Biomech Eng 125:70-77, as modified in OpenSim):

* active force-length ``f_L = exp(−(l̃ − 1)² / γ)``, ``γ = KshapeActive`` (0.45);
* passive ``f_PE = (exp(k_PE (l̃ − 1)/ε₀) − 1) / (exp(k_PE) − 1)`` for ``l̃ > 1``, else 0
  (``k_PE = KshapePassive`` 5, ``ε₀ = FmaxMuscleStrain`` 0.6);
* force-velocity: OpenSim defines the fibre velocity as a function of the active force
  ``F_m = a f_L f_V`` (Thelen's Eqs. 6-7): ``ṽ = (0.25 + 0.75 a)(F_m − a f_L) / b`` with
  ``b = a f_L + F_m / A_f`` when shortening and ``b = (2 + 2/A_f)(a f_L F_len − F_m)/(F_len − 1)``
  when lengthening, linearly extrapolated below ``F_m = 0`` and above
  ``fv_linear_extrap_threshold · F_len · a f_L`` (``A_f`` 0.25, ``F_len`` 1.4, threshold 0.95),
  and ``f_V = max(0, F_m / (a f_L))`` inverts it (opensim-core by Newton's method to 1e-6 in
  ``ṽ``; here in closed form, each branch being a ratio of linear functions). ``f_V`` does not
  depend on ``f_L`` but does on the activation ``a`` (``activation``, default 1: what
  StaticOptimization uses, ``calcInextensibleTendonActiveFiberForce(s, 1)``).

**De Groote, Kinney, Rao & Fregly 2016** (Ann Biomed Eng 44:2922-2936):

* active force-length: the sum of three Gaussian-like curves
  ``b₁ exp(−½ (x − b₂)² / (b₃ + b₄ x)²)``, ``x = (l̃ − 1)/active_force_width_scale + 1``;
* passive ``f_PE = (exp(k_PE (l̃ − 1)/ε₀) − e_min) / (exp(k_PE) − e_min)``,
  ``e_min = exp(k_PE (0.2 − 1)/ε₀)``, ``k_PE = 4``, ``ε₀ = passive_fiber_strain_at_one_norm_force``
  (0.6); zero with ``ignore_passive_fiber_force``;
* force-velocity ``f_V = d₁ ln(d₂ ṽ + d₃ + sqrt((d₂ ṽ + d₃)² + 1)) + d₄`` (OpenSim's constants,
  through (−1, 0) and (0, 1)).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

# the same constants and passive curve as the package's own Thelen / De Groote curve sets
from musclealloc.muscles.curves import _DG_B, _passive_exponential

__all__ = ["Thelen2003Curves", "DeGrooteFregly2016Curves"]


@dataclass(frozen=True)
class Thelen2003Curves:
    """Thelen2003Muscle's curves (module docstring); parameters named as the ``.osim``'s."""

    KshapeActive: float = 0.45
    KshapePassive: float = 5.0
    FmaxMuscleStrain: float = 0.6
    Af: float = 0.25
    Flen: float = 1.4
    fv_linear_extrap_threshold: float = 0.95
    name: str = "thelen2003"
    citation: str = ("Thelen DG (2003) Adjustment of muscle mechanics model parameters to "
                     "simulate dynamic contractions in older adults. J Biomech Eng 125:70-77")

    def active_force_length(self, lm_norm: ArrayLike) -> np.ndarray:
        """f_L(l̃) = exp(−(l̃ − 1)² / KshapeActive)."""
        x = np.asarray(lm_norm, float) - 1.0
        return np.exp(-x * x / self.KshapeActive)

    def passive_force_length(self, lm_norm: ArrayLike) -> np.ndarray:
        """f_PE(l̃): the exponential for l̃ > 1, zero below."""
        return _passive_exponential(lm_norm, self.KshapePassive, self.FmaxMuscleStrain)

    def force_velocity(self, vm_norm: ArrayLike, activation: ArrayLike = 1.0) -> np.ndarray:
        """f_V(ṽ; a): the inverse of OpenSim's ``calcdlceN`` at ``F_m = a f_L f_V`` (any
        ``f_L``: the result does not depend on it), clipped at 0 as ``calcfvInv``."""
        v = np.asarray(vm_norm, float)
        a = np.asarray(activation, float)
        k = 0.25 + 0.75 * a
        af, flen, thr = self.Af, self.Flen, self.fv_linear_extrap_threshold
        c = (2.0 + 2.0 / af) / (flen - 1.0)  # lengthening: b = c (a f_L F_len − F_m)
        # with a f_L = 1 (F_m in units of a f_L): the curve's ends and the extrapolations
        v_top = k * (thr * flen - 1.0) / (c * flen * (1.0 - thr))
        slope_low = k * (1.0 + 1.0 / af)  # dṽ/dF_m at F_m = 0 (b = 1, db = 1/A_f)
        b0 = c * flen * (1.0 - thr)
        slope_top = k / b0 + k * (thr * flen - 1.0) * c / (b0 * b0)  # at F_m = thr F_len
        with np.errstate(divide="ignore", invalid="ignore"):
            shortening = (k + v) / (k - v / af)  # -k < ṽ <= 0
            lengthening = (k + v * c * flen) / (k + v * c)  # 0 < ṽ < v_top
        fm = np.where(v <= -k, (v + k) / slope_low,
                      np.where(v <= 0.0, shortening,
                               np.where(v < v_top, lengthening,
                                        thr * flen + (v - v_top) / slope_top)))
        return np.maximum(fm, 0.0)


_KPE = 4.0
_D1, _D2, _D3, _D4 = -0.3211346127989808, -8.149, -0.374, 0.8825327733249912
_MIN_NORM_FIBER_LENGTH = 0.2


@dataclass(frozen=True)
class DeGrooteFregly2016Curves:
    """DeGrooteFregly2016Muscle's curves (module docstring); parameters named as the
    ``.osim``'s."""

    active_force_width_scale: float = 1.0
    passive_fiber_strain_at_one_norm_force: float = 0.6
    ignore_passive_fiber_force: bool = False
    name: str = "degroote2016"
    citation: str = ("De Groote F, Kinney AL, Rao AV, Fregly BJ (2016) Evaluation of direct "
                     "collocation optimal control problem formulations for solving the muscle "
                     "redundancy problem. Ann Biomed Eng 44:2922-2936")

    def active_force_length(self, lm_norm: ArrayLike) -> np.ndarray:
        """f_L(l̃): three Gaussian-like curves, widened by ``active_force_width_scale``."""
        x = (np.asarray(lm_norm, float) - 1.0) / self.active_force_width_scale + 1.0
        return sum(b1 * np.exp(-0.5 * (x - b2) ** 2 / (b3 + b4 * x) ** 2)
                   for b1, b2, b3, b4 in _DG_B)

    def passive_force_length(self, lm_norm: ArrayLike) -> np.ndarray:
        """f_PE(l̃) (not clipped: slightly negative below l̃ = 0.2, as OpenSim's)."""
        lm = np.asarray(lm_norm, float)
        if self.ignore_passive_fiber_force:
            return np.zeros_like(lm)
        e0 = self.passive_fiber_strain_at_one_norm_force
        offset = np.exp(_KPE * (_MIN_NORM_FIBER_LENGTH - 1.0) / e0)
        return (np.exp(_KPE * (lm - 1.0) / e0) - offset) / (np.exp(_KPE) - offset)

    def force_velocity(self, vm_norm: ArrayLike, activation: ArrayLike = 1.0) -> np.ndarray:
        """f_V(ṽ) (``activation`` is not used: the curve does not depend on it)."""
        t = _D2 * np.asarray(vm_norm, float) + _D3
        return _D1 * np.log(t + np.sqrt(t * t + 1.0)) + _D4
