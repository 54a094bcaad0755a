"""CLARABEL backend (``clarabel``): interior point with native power cones."""

from __future__ import annotations

import time
from collections.abc import Mapping
from typing import Any

import numpy as np

from musclealloc.allocation.solvers._forms import (
    DEFAULT_SETTINGS,
    SolveOutcome,
    StandardForm,
    _apply_settings,
    _to_conic,
    _upper_hessian,
    status_from,
)

_CLARABEL_STATUS = {
    "Solved": "optimal",
    "AlmostSolved": "optimal_inaccurate",
    "PrimalInfeasible": "infeasible",
    "AlmostPrimalInfeasible": "infeasible",
    "DualInfeasible": "unbounded",
    "AlmostDualInfeasible": "unbounded",
    "MaxIterations": "solver_error",
    "MaxTime": "solver_error",
    "NumericalError": "solver_error",
    "InsufficientProgress": "solver_error",
    "Unsolved": "solver_error",
    "CallbackTerminated": "solver_error",
}


def _clarabel_setting_names() -> frozenset[str]:
    """The settings CLARABEL takes: the fields of ``clarabel.DefaultSettings``."""
    import clarabel

    opts = clarabel.DefaultSettings()
    return frozenset(a for a in dir(opts)
                     if not a.startswith("_") and not callable(getattr(opts, a)))


def _solve_clarabel(form: StandardForm, settings: Mapping[str, Any]) -> SolveOutcome:
    import clarabel

    t0 = time.perf_counter()
    data = _to_conic(form)
    cones: list[Any] = []
    if data.n_zero:
        cones.append(clarabel.ZeroConeT(data.n_zero))
    if data.n_nonneg:
        cones.append(clarabel.NonnegativeConeT(data.n_nonneg))
    if data.n_pow:
        cone = clarabel.PowerConeT(float(form.pow_alpha))
        cones.extend([cone] * data.n_pow)
    opts = clarabel.DefaultSettings()
    _apply_settings(opts, {**DEFAULT_SETTINGS["CLARABEL"], **settings}, "CLARABEL")
    solver = clarabel.DefaultSolver(
        _upper_hessian(form), np.asarray(form.c, float), data.A, data.b, cones, opts
    )
    sol = solver.solve()
    raw = str(sol.status).split(".")[-1]
    status = status_from(_CLARABEL_STATUS, raw)
    x = np.array(sol.x, dtype=float) if status in ("optimal", "optimal_inaccurate") else None
    return SolveOutcome(
        status=status,
        x=x,
        objective=float(sol.obj_val) if x is not None else float("nan"),
        raw_status=raw,
        solve_time=time.perf_counter() - t0,
        iterations=int(sol.iterations),
    )
