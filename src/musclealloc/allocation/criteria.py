"""Optimisation criteria of the muscle force allocation problem.

Per frame the allocation minimises a criterion ``G`` of the activations ``a: (n_m,)``
(dimensionless, ``0 <= a <= 1``) or of the muscle forces ``F = a * f_ce + f_pe`` (N):

======================  ==============================================  =============
name                    criterion                                       problem class
======================  ==============================================  =============
``cubic``               ``min sum(a**3)``  (method paper Eq. 16)        ``POW``
``quadratic``           ``min sum(a**2)``                               ``QP``
``polynomial``          ``min sum(a**p)``, ``p >= 1``                   ``POW`` (``QP`` if p = 2,
                                                                        ``LP`` if p = 1)
``minmax``              ``min beta  s.t.  F_m / N_m <= beta``           ``LP``
                        (method paper Eq. 17, Rasmussen et al. 2001)
======================  ==============================================  =============

The problem class says what a solver must support: ``LP`` linear program, ``QP`` convex quadratic
objective with linear constraints, ``POW`` power cones (``t >= a**p`` written as
``(t, 1, a)`` in the 3-D power cone with ``alpha = 1/p``).

For ``minmax`` the normalisation ``N: (n_frames, n_m)`` (N) is either ``"F0"`` (the given maximum
isometric forces, the same in every frame) or ``"strength"`` (the muscle's current strength
``f_ce + f_pe``, as AnyBody does).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from musclealloc.exceptions import AllocationError

__all__ = [
    "CRITERIA",
    "NORMALIZATIONS",
    "PROBLEM_CLASSES",
    "Criterion",
    "make_criterion",
    "normalization_forces",
]

#: Criterion names accepted by :func:`make_criterion`.
CRITERIA: tuple[str, ...] = ("cubic", "quadratic", "polynomial", "minmax")
#: Normalisations of the ``minmax`` criterion.
NORMALIZATIONS: tuple[str, ...] = ("F0", "strength")
#: Problem classes, from the least to the most demanding.
PROBLEM_CLASSES: tuple[str, ...] = ("LP", "QP", "POW")


@dataclass(frozen=True)
class Criterion:
    """A validated criterion.

    Attributes:
        name: one of :data:`CRITERIA`.
        p: exponent of the activation sum (3 for ``cubic``, 2 for ``quadratic``; unused by
            ``minmax``).
        normalization: ``"F0"`` or ``"strength"`` (only used by ``minmax``).
    """

    name: str
    p: float = 3.0
    normalization: str = "F0"

    @property
    def is_minmax(self) -> bool:
        """True for the min/max criterion."""
        return self.name == "minmax"

    @property
    def problem_class(self) -> str:
        """``"LP"``, ``"QP"`` or ``"POW"``: what a solver must support to take this criterion."""
        if self.is_minmax or self.p == 1.0:
            return "LP"
        if self.p == 2.0:
            return "QP"
        return "POW"

    def describe(self) -> str:
        """A short human-readable description, e.g. ``"min sum(a^3)"``."""
        if self.is_minmax:
            return f"min max(F/N), N = {self.normalization}"
        return f"min sum(a^{self.p:g})"

    def value(self, activations: np.ndarray, forces: np.ndarray, norm: np.ndarray, *,
              weights: np.ndarray | None = None) -> np.ndarray:
        """Criterion value per frame: ``Σ w |a|^p`` or ``max F/N``.

        Args:
            activations: ``(n_frames, n_m)``.
            forces: ``(n_frames, n_m)`` muscle forces (N).
            norm: ``(n_frames, n_m)`` normalisation forces (N), used by ``minmax``.
            weights: ``(n_m,)`` criterion weights (default 1).

        Returns:
            ``(n_frames,)``; NaN where a frame has NaNs.
        """
        a = np.asarray(activations, dtype=float)
        if self.is_minmax:
            with np.errstate(divide="ignore", invalid="ignore"):
                ratio = np.where(norm > 0.0, forces / np.where(norm > 0.0, norm, 1.0), 0.0)
            ratio = np.where(np.isnan(forces), np.nan, ratio)
            return ratio.max(axis=-1) if ratio.shape[-1] else np.zeros(ratio.shape[:-1])
        w = 1.0 if weights is None else np.asarray(weights, dtype=float)
        x = np.abs(a)
        # x·x(·x) for the usual exponents: numpy's float power is several times slower
        xp = x * x if self.p == 2.0 else x * x * x if self.p == 3.0 else x**self.p
        if a.ndim == 2 and a.shape[1]:  # (the row sums as a matrix–vector product: faster)
            return (xp * w).dot(np.ones(a.shape[1])) if weights is not None else \
                xp.dot(np.ones(a.shape[1]))
        return np.add.reduce(w * xp, axis=-1)


_NORMALIZATION_KEYS = {n.lower(): n for n in NORMALIZATIONS}


def make_criterion(name: str, *, p: float = 3.0, normalization: str = "F0") -> Criterion:
    """Validate a criterion name and its settings.

    Args:
        name: one of :data:`CRITERIA` (case-insensitive).
        p: exponent for ``polynomial`` (``p >= 1``); ignored by the other criteria, which fix it
            (``cubic`` 3, ``quadratic`` 2).
        normalization: ``"F0"`` or ``"strength"``, for ``minmax``.

    Raises:
        AllocationError: unknown name (the message lists the valid ones), ``p < 1`` or unknown
            normalisation.
    """
    key = str(name).strip().lower()
    if key not in CRITERIA:
        raise AllocationError(
            f"unknown criterion {name!r}; valid criteria: {', '.join(CRITERIA)}"
        )
    norm_key = _NORMALIZATION_KEYS.get(str(normalization).strip().lower())
    if norm_key is None:
        raise AllocationError(
            f"unknown normalization {normalization!r}; valid normalizations: "
            f"{', '.join(NORMALIZATIONS)}"
        )
    if key == "cubic":
        return Criterion("cubic", 3.0, norm_key)
    if key == "quadratic":
        return Criterion("quadratic", 2.0, norm_key)
    if key == "minmax":  # (p is ignored, as the other fixed criteria ignore it: an LP)
        return Criterion("minmax", 1.0, norm_key)
    try:
        p = float(p)
    except (TypeError, ValueError):
        raise AllocationError(f"p must be a number, got {p!r}") from None
    if not np.isfinite(p) or p < 1.0:
        raise AllocationError(f"polynomial criterion needs a finite exponent p >= 1, got p={p!r}")
    return Criterion("polynomial", p, norm_key)


def normalization_forces(
    criterion: Criterion, *, f0: np.ndarray, f_ce: np.ndarray, f_pe: np.ndarray
) -> np.ndarray:
    """Normalisation forces ``N: (n_frames, n_m)`` (N) of the ``minmax`` criterion.

    ``"F0"``: ``f0`` broadcast over the frames; ``"strength"``: ``f_ce + f_pe`` per frame.
    """
    f_ce = np.asarray(f_ce, dtype=float)
    if criterion.normalization == "strength":
        return f_ce + np.asarray(f_pe, dtype=float)
    return np.broadcast_to(np.asarray(f0, dtype=float), f_ce.shape).copy()
