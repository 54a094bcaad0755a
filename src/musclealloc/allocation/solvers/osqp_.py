"""OSQP backend (``osqp``): ADMM for LP and QP, with solution polishing."""

from __future__ import annotations

import time
import warnings
from collections.abc import Mapping
from typing import Any

import numpy as np
import scipy.sparse as sp

from musclealloc.allocation.solvers._forms import (
    DEFAULT_SETTINGS,
    SolveOutcome,
    StandardForm,
    _upper_hessian,
    first_line,
    status_from,
)
from musclealloc.exceptions import SolverError

_OSQP_STATUS = {
    1: "optimal",
    2: "optimal_inaccurate",
    3: "infeasible",
    4: "infeasible",
    5: "unbounded",
    6: "unbounded",
    7: "solver_error",
    8: "solver_error",
    9: "solver_error",
    10: "solver_error",
    11: "solver_error",
}


def _osqp_setting_names() -> frozenset[str]:
    """The settings OSQP takes: the fields of its ``OSQPSettings`` (the wrapper also takes a few
    other names, e.g. the deprecated ``polish``: :func:`_osqp_takes`)."""
    import osqp

    ext = getattr(osqp.OSQP(), "ext", None)  # (osqp >= 1.0)
    fields = getattr(ext, "OSQPSettings", None)
    return frozenset(k for k in vars(fields) if not k.startswith("_")) if fields else frozenset()


def _osqp_takes(name: str, value: Any) -> bool:
    """Whether OSQP's ``setup`` takes the setting ``name`` (set up on a 1-variable problem, not
    solved): False only for the name it reports as unrecognised."""
    import osqp

    one = sp.csc_matrix(np.ones((1, 1)))
    try:
        with warnings.catch_warnings():  # (a deprecated name: the run warns)
            warnings.simplefilter("ignore")
            osqp.OSQP().setup(one, np.zeros(1), one, np.zeros(1), np.ones(1),
                              **{"verbose": False, name: value})
    except ValueError as exc:
        return "unrecognized" not in str(exc).lower()
    except Exception:  # noqa: BLE001 - a bad value, not an unknown name: the solve says so
        return True
    return True


def _solve_osqp(form: StandardForm, settings: Mapping[str, Any]) -> SolveOutcome:
    import osqp

    t0 = time.perf_counter()
    n = form.n
    bounded = np.flatnonzero(np.isfinite(form.lb) | np.isfinite(form.ub))
    eye = sp.identity(n, format="csr")[bounded]
    A = sp.vstack([sp.csr_matrix(form.A), eye], format="csc")
    inf = 1e30
    lo = np.clip(np.concatenate([form.l, form.lb[bounded]]), -inf, inf)
    hi = np.clip(np.concatenate([form.u, form.ub[bounded]]), -inf, inf)
    opts = {**DEFAULT_SETTINGS["OSQP"], **settings}
    solver = osqp.OSQP()
    try:
        solver.setup(_upper_hessian(form), np.asarray(form.c, float), A, lo, hi, **opts)
    except (TypeError, ValueError) as exc:
        raise SolverError(f"invalid OSQP settings {dict(settings)!r}: {first_line(exc)}") from exc
    res = solver.solve(raise_error=False) if _osqp_has_raise_error(solver) else solver.solve()
    raw_val = int(res.info.status_val)
    status = status_from(_OSQP_STATUS, raw_val)
    x = None
    if status in ("optimal", "optimal_inaccurate") and res.x is not None:
        x = np.array(res.x, dtype=float)
        if not np.all(np.isfinite(x)):
            x, status = None, "solver_error"
    return SolveOutcome(
        status=status,
        x=x,
        objective=float(res.info.obj_val) if x is not None else float("nan"),
        raw_status=str(res.info.status),
        solve_time=time.perf_counter() - t0,
        iterations=int(res.info.iter),
    )


def _osqp_has_raise_error(solver: Any) -> bool:
    import inspect

    try:
        return "raise_error" in inspect.signature(solver.solve).parameters
    except (TypeError, ValueError):
        return False
