"""SCS backend (``scs``): ADMM conic solver."""

from __future__ import annotations

import time
from collections.abc import Mapping
from typing import Any

import numpy as np

from musclealloc.allocation.solvers._forms import (
    DEFAULT_SETTINGS,
    SolveOutcome,
    StandardForm,
    _to_conic,
    _upper_hessian,
    first_line,
    status_from,
)
from musclealloc.exceptions import SolverError

_SCS_STATUS = {
    1: "optimal",
    2: "optimal_inaccurate",
    -2: "infeasible",
    -7: "infeasible",
    -1: "unbounded",
    -6: "unbounded",
    -3: "solver_error",
    -4: "solver_error",
    -5: "solver_error",
    0: "solver_error",
}


def _scs_setting_names() -> frozenset[str]:
    """The settings SCS takes: its setup and solve settings (``scs.SETUP_SETTINGS``,
    ``scs.SOLVE_SETTINGS``)."""
    import scs

    return frozenset(scs.SETUP_SETTINGS) | frozenset(scs.SOLVE_SETTINGS)


def _solve_scs(form: StandardForm, settings: Mapping[str, Any]) -> SolveOutcome:
    import scs

    t0 = time.perf_counter()
    data = _to_conic(form)
    cone: dict[str, Any] = {"z": data.n_zero, "l": data.n_nonneg}
    if data.n_pow:
        cone["p"] = [float(form.pow_alpha)] * data.n_pow
    opts = {**DEFAULT_SETTINGS["SCS"], **settings}
    P = _upper_hessian(form)
    problem = {"A": data.A, "b": data.b, "c": np.asarray(form.c, float)}
    if P.nnz:
        problem["P"] = P
    try:
        solver = scs.SCS(problem, cone, **opts)
    except (TypeError, ValueError) as exc:
        raise SolverError(f"invalid SCS settings {dict(settings)!r}: {first_line(exc)}") from exc
    sol = solver.solve()
    info = sol["info"]
    raw_val = int(info["status_val"])
    status = status_from(_SCS_STATUS, raw_val)
    x = np.array(sol["x"], dtype=float) if status in ("optimal", "optimal_inaccurate") else None
    return SolveOutcome(
        status=status,
        x=x,
        objective=float(info["pobj"]) if x is not None else float("nan"),
        raw_status=str(info["status"]),
        solve_time=time.perf_counter() - t0,
        iterations=int(info["iter"]),
    )
