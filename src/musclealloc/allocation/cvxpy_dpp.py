"""The cvxpy baseline: one parametrised (DPP) allocation problem, compiled once, solved per frame.

This is what a user would write with cvxpy for the reduced problem of
:mod:`musclealloc.allocation.native` (multipliers eliminated, ``m`` balanced rows ``lo <= B a + ρ
<= hi``): the per-frame data ``B: (m, n)``, ``lo, hi: (m,)`` and, for min/max, ``α, π: (n,)`` are
cvxpy ``Parameter`` objects, so cvxpy canonicalises the problem once and each frame only updates
the parameter values before ``solve`` (disciplined parametrized programming). Any solver cvxpy has
installed can be named (``cvxpy:CLARABEL``, ``cvxpy:ECOS``, ``cvxpy:SCS``, ...).

It is the honest baseline of ``benchmarks/bench_allocation.py``: the package's own paths are
compared with it, not with a problem rebuilt every frame.
"""

from __future__ import annotations

import warnings
from collections.abc import Mapping
from typing import Any

import numpy as np

__all__ = ["DppAllocation"]


class DppAllocation:
    """A compiled parametrised allocation problem for ``n`` muscles and ``m`` balanced rows.

    Args:
        n, m: muscles and balanced rows.
        p: exponent of ``Σ a^p`` (ignored for min/max).
        minmax: the min/max criterion (``min β s.t. α |a| + π <= β``).
        reserve_weight: L1 weight of the reserves, or None.
        a_min, a_max, weights: ``(n,)`` activation bounds and criterion weights (0, 1, 1).
    """

    def __init__(self, n: int, m: int, *, p: float, minmax: bool,
                 reserve_weight: float | None, a_min: np.ndarray | None = None,
                 a_max: np.ndarray | None = None, weights: np.ndarray | None = None,
                 reserve_quadratic: bool = False) -> None:
        import cvxpy as cp

        lb = np.zeros(n) if a_min is None else np.asarray(a_min, float)
        ub = np.ones(n) if a_max is None else np.asarray(a_max, float)
        w = np.ones(n) if weights is None else np.asarray(weights, float)

        self.n, self.m, self.minmax = n, m, minmax
        self.a = cp.Variable(n)
        self.B = cp.Parameter((m, n))
        self.lo = cp.Parameter(m)
        self.hi = cp.Parameter(m)
        moment = self.B @ self.a
        self.rho = None
        penalty: Any = 0.0
        if reserve_weight is not None and m:
            self.rho = cp.Variable(m)
            moment = moment + self.rho
            penalty = reserve_weight * (cp.sum_squares(self.rho) if reserve_quadratic
                                        else cp.norm1(self.rho))
        cons = [self.a >= lb, self.a <= ub]
        if m:
            cons += [moment >= self.lo, moment <= self.hi]
        self.tie = None
        if minmax:
            self.alpha = cp.Parameter(n, nonneg=True)
            self.pi = cp.Parameter(n)
            beta = cp.Variable()
            load = cp.abs(self.a) if np.any(lb < 0) else self.a  # α|a| + π for signed columns
            loads = cp.multiply(self.alpha, load) + self.pi
            if reserve_weight is None:
                # the tie-break (allocate's tie_break): the least Σa² among the answers whose
                # largest load is within the optimum β*, a second DPP problem on the same data
                self.beta_max = cp.Parameter()
                self.tie = cp.Problem(cp.Minimize(cp.sum_squares(self.a)),
                                      [*cons, loads <= self.beta_max])
            cons.append(loads <= beta)
            obj = beta
        elif p == 2.0:
            obj = cp.sum(cp.multiply(w, cp.square(self.a)))
        elif p == 1.0:
            obj = w @ cp.abs(self.a)
        else:
            obj = w @ cp.power(cp.abs(self.a) if np.any(lb < 0) else self.a, p)
        self.problem = cp.Problem(cp.Minimize(obj + penalty), cons)

    def solve(self, B: np.ndarray, lo: np.ndarray, hi: np.ndarray, *, solver: str,
              settings: Mapping[str, Any] | None = None, alpha: np.ndarray | None = None,
              pi: np.ndarray | None = None, tie_break: bool = False
              ) -> tuple[str, np.ndarray | None, np.ndarray | None]:
        """Solve one frame; returns cvxpy's status and ``a: (n,)``, ``ρ: (m,)`` (None if none).
        ``tie_break`` (min/max without reserves): then the least Σa² with every load within
        ``β* (1 + 1e-9) + 1e-9``, whose status is returned (:attr:`tie_broken` says whether the
        second stage ran)."""
        self.tie_broken = False
        raw, a, rho = self._solve(self.problem, B, lo, hi, solver, settings, alpha, pi)
        if not tie_break or self.tie is None or a is None:
            return raw, a, rho
        beta = float(self.problem.value)
        self.beta_max.value = beta * (1.0 + 1e-9) + 1e-9
        self.tie_broken = True
        return self._solve(self.tie, B, lo, hi, solver, settings, alpha, pi)

    def _solve(self, problem: Any, B: np.ndarray, lo: np.ndarray, hi: np.ndarray, solver: str,
               settings: Mapping[str, Any] | None, alpha: np.ndarray | None,
               pi: np.ndarray | None) -> tuple[str, np.ndarray | None, np.ndarray | None]:
        import cvxpy as cp

        self.B.value = np.asarray(B, float)
        self.lo.value = np.asarray(lo, float)
        self.hi.value = np.asarray(hi, float)
        if self.minmax:
            self.alpha.value = np.asarray(alpha, float)
            self.pi.value = np.asarray(pi, float)
        try:
            with warnings.catch_warnings():  # the status says it
                warnings.filterwarnings("ignore", message="Solution may be inaccurate")
                warnings.filterwarnings("ignore", category=RuntimeWarning, module="cvxpy")
                problem.solve(solver=solver, **dict(settings or {}))
            raw = str(problem.status)
        except cp.error.SolverError as exc:
            return f"solver_error ({exc})", None, None
        if self.a.value is None:
            return raw, None, None
        rho = None if self.rho is None else np.asarray(self.rho.value, float)
        return raw, np.asarray(self.a.value, float), rho
