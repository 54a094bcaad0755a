"""HIGHS backend (``highspy``): dual simplex for LP (its QP solver is not used)."""

from __future__ import annotations

import os
import sys
import threading
import time
from collections.abc import Mapping
from typing import Any

import numpy as np
import scipy.sparse as sp

from musclealloc.allocation.solvers._forms import (
    DEFAULT_SETTINGS,
    SolveOutcome,
    StandardForm,
    status_from,
)
from musclealloc.exceptions import SolverError

_HIGHS_STATUS = {
    "kOptimal": "optimal",
    "kInfeasible": "infeasible",
    "kUnbounded": "unbounded",
    "kUnboundedOrInfeasible": "infeasible",
    "kObjectiveBound": "solver_error",
    "kObjectiveTarget": "solver_error",
    "kTimeLimit": "solver_error",
    "kIterationLimit": "solver_error",
    "kSolutionLimit": "solver_error",
    "kInterrupt": "solver_error",
    "kHighsInterrupt": "solver_error",
    "kMemoryLimit": "solver_error",
    "kNotset": "solver_error",
    "kLoadError": "solver_error",
    "kModelError": "solver_error",
    "kPresolveError": "solver_error",
    "kSolveError": "solver_error",
    "kPostsolveError": "solver_error",
    "kModelEmpty": "optimal",
    "kUnknown": "solver_error",
}

_HIGHS_BANNER_DONE = False
# one reusable instance per thread: constructing a Highs object costs ~0.1 ms, clearing one ~3 µs
_LOCAL = threading.local()


def _new_highs() -> Any:
    """A silent ``highspy.Highs`` (the first instance of a process prints a banner: swallow it)."""
    global _HIGHS_BANNER_DONE
    import highspy

    if _HIGHS_BANNER_DONE:
        return highspy.Highs()
    _HIGHS_BANNER_DONE = True
    try:
        sys.stdout.flush()
        fd = sys.stdout.fileno()
    except (AttributeError, OSError, ValueError):
        return highspy.Highs()
    saved = os.dup(fd)
    try:
        with open(os.devnull, "w") as devnull:
            os.dup2(devnull.fileno(), fd)
            h = highspy.Highs()
    finally:
        os.dup2(saved, fd)
        os.close(saved)
    return h


def _highs() -> Any:
    """This thread's reusable ``Highs``, its model cleared and its options reset to HiGHS's
    defaults (the caller sets its own)."""
    h = getattr(_LOCAL, "highs", None)
    if h is None:
        h = _LOCAL.highs = _new_highs()
    else:
        h.clearModel()
        h.clearSolver()
        h.resetOptions()
    return h


def _highs_setting_names() -> frozenset[str]:
    """HiGHS option names (``Highs.getOptions()``'s; a few advanced ones are not listed there:
    :func:`_highs_takes`)."""
    opts = _highs().getOptions()
    return frozenset(a for a in dir(opts)
                     if not a.startswith("_") and not callable(getattr(opts, a)))


def _highs_takes(name: str, value: Any) -> bool:
    """Whether HiGHS has an option ``name`` (``Highs.getOptionType``)."""
    import highspy

    h = _highs()
    h.setOptionValue("output_flag", False)  # (else an unknown name is printed)
    status = h.getOptionType(name)
    status = status[0] if isinstance(status, tuple) else status
    return status == highspy.HighsStatus.kOk


def _bounds(x: np.ndarray, inf: float) -> np.ndarray:
    """``x`` as a float array, its non-finite entries replaced by ``inf`` (HiGHS's infinity,
    signed as the caller asks: −inf for lower bounds); no copy when every entry is finite."""
    x = np.asarray(x, dtype=float)
    fin = np.isfinite(x)
    return x if fin.all() else np.where(fin, x, inf)


def _solve_highs(form: StandardForm, settings: Mapping[str, Any]) -> SolveOutcome:
    import highspy

    if form.P is not None and form.P.nnz:
        raise SolverError("the HIGHS backend takes linear programs only")
    t0 = time.perf_counter()
    h = _highs()
    for key, value in {**DEFAULT_SETTINGS["HIGHS"], **settings}.items():
        if h.setOptionValue(key, value) != highspy.HighsStatus.kOk:
            raise SolverError(f"unknown or invalid HIGHS setting {key!r} = {value!r}")
    inf = highspy.kHighsInf
    A = form.A if isinstance(form.A, sp.csc_matrix) else sp.csc_matrix(form.A)
    # the whole model in one call from numpy arrays (column-wise matrix, minimise, continuous):
    # ~7x cheaper than filling a HighsLp attribute by attribute
    passed = h.passModel(
        form.n, form.m, int(A.nnz), int(highspy.MatrixFormat.kColwise),
        int(highspy.ObjSense.kMinimize), 0.0, np.asarray(form.c, dtype=float),
        _bounds(form.lb, -inf), _bounds(form.ub, inf), _bounds(form.l, -inf),
        _bounds(form.u, inf), A.indptr.astype(np.int32, copy=False),
        A.indices.astype(np.int32, copy=False), A.data.astype(float, copy=False),
        np.zeros(form.n, dtype=np.int32),
    )
    if passed == highspy.HighsStatus.kError:
        # HiGHS refuses the model (e.g. a coefficient beyond its large_matrix_value, 1e15): it
        # would then "solve" an empty model, kModelEmpty, with no solution
        return SolveOutcome(status="solver_error", x=None, objective=float("nan"),
                            raw_status="model refused by HiGHS (a coefficient or bound out of "
                                       "its range)", solve_time=time.perf_counter() - t0,
                            iterations=0)
    h.run()
    model_status = h.getModelStatus()
    raw = str(model_status).split(".")[-1]
    if raw == "kUnboundedOrInfeasible":
        # presolve cannot tell: rerun without it to find out which
        h.setOptionValue("presolve", "off")
        h.run()
        model_status = h.getModelStatus()
        raw = str(model_status).split(".")[-1]
    status = status_from(_HIGHS_STATUS, raw)
    x = None
    if status == "optimal":
        x = np.array(h.getSolution().col_value, dtype=float)
    info = h.getInfo()
    iters = sum(
        max(int(getattr(info, key, 0)), 0)
        for key in ("simplex_iteration_count", "ipm_iteration_count", "crossover_iteration_count")
    )
    return SolveOutcome(
        status=status,
        x=x,
        objective=float(info.objective_function_value) if x is not None else float("nan"),
        raw_status=raw,
        solve_time=time.perf_counter() - t0,
        iterations=iters,
    )
