"""Any solver cvxpy has installed: the standard form rebuilt as a cvxpy problem."""

from __future__ import annotations

import time
import warnings
from collections.abc import Mapping
from typing import Any

import numpy as np
import scipy.sparse as sp

from musclealloc.allocation.solvers._forms import (
    SolveOutcome,
    StandardForm,
    first_line,
)
from musclealloc.exceptions import SolverError

_CVXPY_STATUS = {
    "optimal": "optimal",
    "optimal_inaccurate": "optimal_inaccurate",
    "infeasible": "infeasible",
    "infeasible_inaccurate": "infeasible",
    "unbounded": "unbounded",
    "unbounded_inaccurate": "unbounded",
    "infeasible_or_unbounded": "infeasible",
    "user_limit": "solver_error",
    "solver_error": "solver_error",
}


def solve_with_cvxpy(
    form: StandardForm, *, solver: str, settings: Mapping[str, Any] | None = None
) -> SolveOutcome:
    """Solve a :class:`StandardForm` through cvxpy with the cvxpy solver named ``solver``.

    Used for solvers without a direct backend (ECOS) and to cross-check the direct backends.
    Power cones are written ``power(x, 1/alpha) <= t`` (cvxpy picks the cone representation).

    Args:
        form: the problem.
        solver: a cvxpy solver name (``"ECOS"``, ``"CLARABEL"``, ...).
        settings: keyword arguments of cvxpy's ``Problem.solve``.

    Raises:
        SolverError: invalid settings.
    """
    import cvxpy as cp

    t0 = time.perf_counter()
    z = cp.Variable(form.n)
    objective = cp.Constant(0.0) + np.asarray(form.c, float) @ z
    if form.P is not None and form.P.nnz:
        objective = objective + 0.5 * cp.quad_form(z, cp.psd_wrap(form.full_hessian()))
    A = sp.csr_matrix(form.A)
    eq = np.isfinite(form.l) & np.isfinite(form.u) & (form.l == form.u)
    up = np.isfinite(form.u) & ~eq
    lo = np.isfinite(form.l) & ~eq
    cons = []
    if eq.any():
        cons.append(A[eq] @ z == form.u[eq])
    if up.any():
        cons.append(A[up] @ z <= form.u[up])
    if lo.any():
        cons.append(A[lo] @ z >= form.l[lo])
    ubi = np.flatnonzero(np.isfinite(form.ub))
    lbi = np.flatnonzero(np.isfinite(form.lb))
    if len(ubi):
        cons.append(z[ubi] <= form.ub[ubi])
    if len(lbi):
        cons.append(z[lbi] >= form.lb[lbi])
    if len(form.pow_t):
        p = 1.0 / float(form.pow_alpha)
        cons.append(cp.power(z[form.pow_x], p) <= z[form.pow_t])
        cons.append(z[form.pow_x] >= 0)
    prob = cp.Problem(cp.Minimize(objective), cons)
    try:
        with warnings.catch_warnings():  # the status says it
            warnings.filterwarnings("ignore", message="Solution may be inaccurate")
            prob.solve(solver=solver, **dict(settings or {}))
        raw = str(prob.status)
    except cp.error.SolverError as exc:
        raw = f"solver_error ({exc})"
    except TypeError as exc:
        raise SolverError(f"invalid {solver} settings {dict(settings or {})!r}: "
                          f"{first_line(exc)}") from exc
    status = _CVXPY_STATUS.get(raw, "solver_error")
    x = None
    if status in ("optimal", "optimal_inaccurate"):
        if z.value is None:
            status = "solver_error"
        else:
            x = np.array(z.value, dtype=float)
    return SolveOutcome(
        status=status,
        x=x,
        objective=float(prob.value) if x is not None else float("nan"),
        raw_status=raw,
        solve_time=time.perf_counter() - t0,
        iterations=None,
    )
