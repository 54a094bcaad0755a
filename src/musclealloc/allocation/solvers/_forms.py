"""The standard form every backend takes, the outcome it returns, the fixed status set and
the conversions shared by the conic backends (``A z + s = b, s ∈ K``; sparse patterns cached by
digest, values refilled)."""

from __future__ import annotations

import hashlib
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import scipy.sparse as sp

from musclealloc.exceptions import SolverError

#: The fixed set of statuses every backend is mapped onto.
STATUSES: tuple[str, ...] = (
    "optimal",
    "optimal_inaccurate",
    "infeasible",
    "unbounded",
    "solver_error",
)

_CLASS_RANK = {"LP": 0, "QP": 1, "POW": 2}


class InaccurateSolutionWarning(UserWarning):
    """A solver returned a solution flagged inaccurate (status ``optimal_inaccurate``)."""


# ---------------------------------------------------------------------------------------------
# Standard form
# ---------------------------------------------------------------------------------------------
@dataclass
class StandardForm:
    """One optimisation problem in the solver-neutral form of the module docstring.

    Attributes:
        c: ``(n,)`` linear cost.
        A: ``(m, n)`` sparse constraint matrix.
        l, u: ``(m,)`` row bounds (``-inf``/``inf`` for one-sided rows; ``l == u`` equality).
        lb, ub: ``(n,)`` variable bounds. P: ``(n, n)`` sparse upper triangle of the (PSD) Hessian,
        or None (linear objective). pow_t, pow_x: ``(n_pow,)`` int indices: ``z[pow_t] >= z[pow_x]
        ** (1/pow_alpha)``. pow_alpha: power-cone exponent in (0, 1) (``1/p`` for ``t >= a**p``).
    """

    c: np.ndarray
    A: sp.csc_matrix
    l: np.ndarray
    u: np.ndarray
    lb: np.ndarray
    ub: np.ndarray
    P: sp.csc_matrix | None = None
    pow_t: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=np.int64))
    pow_x: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=np.int64))
    pow_alpha: float = 1.0 / 3.0

    @property
    def n(self) -> int:
        """Number of variables."""
        return int(self.c.shape[0])

    @property
    def m(self) -> int:
        """Number of constraint rows."""
        return int(self.A.shape[0])

    @property
    def problem_class(self) -> str:
        """``"POW"`` if it has power cones, else ``"QP"`` if it has a Hessian, else ``"LP"``."""
        if len(self.pow_t):
            return "POW"
        if self.P is not None and self.P.nnz:
            return "QP"
        return "LP"

    def full_hessian(self) -> sp.csc_matrix:
        """The symmetric Hessian ``(n, n)`` (zeros if none)."""
        if self.P is None:
            return sp.csc_matrix((self.n, self.n))
        upper = sp.triu(self.P)
        return (upper + sp.triu(upper, k=1).T).tocsc()

    def objective(self, z: np.ndarray) -> float:
        """Objective ``½ zᵀPz + cᵀz`` at ``z``."""
        val = float(self.c @ z)
        if self.P is not None and self.P.nnz:
            val += 0.5 * float(z @ (self.full_hessian() @ z))
        return val


@dataclass
class SolveOutcome:
    """What a backend returns.

    Attributes:
        status: one of :data:`STATUSES`.
        x: ``(n,)`` solution, or None when the backend has none.
        objective: objective value (NaN if none).
        raw_status: the backend's own status text.
        solve_time: wall time of the backend call including the conversion to its format (s).
        iterations: iteration count reported by the backend (None if unknown).
    """

    status: str
    x: np.ndarray | None
    objective: float
    raw_status: str
    solve_time: float
    iterations: int | None = None


# ---------------------------------------------------------------------------------------------
# Conversions shared by the conic backends (CLARABEL, SCS): A z + s = b, s in K
# ---------------------------------------------------------------------------------------------
@dataclass
class _ConicData:
    A: sp.csc_matrix
    b: np.ndarray
    n_zero: int
    n_nonneg: int
    n_pow: int


_STRUCTURE_CACHE: dict[tuple, tuple] = {}
_STRUCTURE_CACHE_SIZE = 32


def csc_structure(key: tuple, shape: tuple[int, int],
                  entries: Callable[[], tuple[np.ndarray, np.ndarray]]
                  ) -> tuple[np.ndarray | None, np.ndarray, np.ndarray]:
    """The CSC structure of a sparse pattern: the permutation of its entries (in the order of
    ``entries()``: rows, cols) into CSC order, ``indices`` and ``indptr``. Depends on the pattern
    only, so it is computed once per ``key`` and kept (a few patterns: one per problem layout and
    chunk size); ``entries`` is called only then. The permutation is None when the pattern has
    duplicate entries (the caller then sums them with the general constructor)."""
    hit = _STRUCTURE_CACHE.get(key)
    if hit is None:
        r, c = entries()
        order = np.lexsort((r, c))
        rs, cs = r[order], c[order]
        dup = len(rs) > 1 and bool(np.any((rs[1:] == rs[:-1]) & (cs[1:] == cs[:-1])))
        itype = np.int32 if max(shape[0], shape[1], len(rs)) < 2**31 - 1 else np.int64
        indptr = np.concatenate([[0], np.cumsum(np.bincount(cs, minlength=shape[1]))])
        hit = (None if dup else order, rs.astype(itype), indptr.astype(itype))
        if len(_STRUCTURE_CACHE) >= _STRUCTURE_CACHE_SIZE:
            _STRUCTURE_CACHE.pop(next(iter(_STRUCTURE_CACHE)))
        _STRUCTURE_CACHE[key] = hit
    return hit


def _pattern_bytes(A: sp.spmatrix) -> bytes:
    """The sparsity pattern of ``A`` as bytes (a cache key)."""
    if sp.issparse(A) and A.format in ("csc", "csr"):
        return A.format.encode() + A.indptr.tobytes() + A.indices.tobytes()
    coo = sp.coo_matrix(A)
    return b"coo" + coo.row.tobytes() + coo.col.tobytes()


def _csc_cached(vals: np.ndarray, rows: list[np.ndarray], cols: list[np.ndarray],
                shape: tuple[int, int], key: tuple) -> sp.csc_matrix:
    """``csc_matrix((vals, (rows, cols)))`` with the structure (the permutation of the entries
    into CSC order, ``indices``, ``indptr``) computed once per pattern ``key`` and cached: a joint
    solve of the same problem layout (every chunk, every bisection, every call) only refills
    the values. Falls back to the general constructor when the pattern has duplicates."""
    h = hashlib.blake2b(digest_size=20)
    for part in key:
        h.update(part if isinstance(part, bytes) else repr(part).encode())
    order, indices, indptr = csc_structure(
        ("csc", h.digest()), shape, lambda: (np.concatenate(rows), np.concatenate(cols)))
    if order is None:
        return sp.csc_matrix((vals, (np.concatenate(rows), np.concatenate(cols))), shape=shape)
    return sp.csc_matrix((vals[order], indices, indptr), shape=shape)


def _to_conic(form: StandardForm) -> _ConicData:
    """Rows ``[A_eq; A_up; −A_lo; I_ub; −I_lb; power cones]`` assembled in one COO pass (no
    sparse row slicing and stacking: the conversion is on the hot path of every joint solve)."""
    A = sp.coo_matrix(form.A)
    l, u = np.asarray(form.l, float), np.asarray(form.u, float)
    eq = np.isfinite(l) & np.isfinite(u) & (l == u)
    up = np.isfinite(u) & ~eq
    lo = np.isfinite(l) & ~eq
    n = form.n
    ubi = np.flatnonzero(np.isfinite(form.ub))
    lbi = np.flatnonzero(np.isfinite(form.lb))
    n_eq, n_up, n_lo = int(eq.sum()), int(up.sum()), int(lo.sum())
    # new row of each original row in its block (−1: not in that block)
    pos_eq = np.where(eq, np.cumsum(eq) - 1, -1)
    pos_up = np.where(up, n_eq + np.cumsum(up) - 1, -1)
    pos_lo = np.where(lo, n_eq + n_up + np.cumsum(lo) - 1, -1)
    r, c, v = A.row, A.col, A.data
    rows, cols, vals = [], [], []
    for pos, sign in ((pos_eq, 1.0), (pos_up, 1.0), (pos_lo, -1.0)):
        keep = pos[r] >= 0
        rows.append(pos[r[keep]])
        cols.append(c[keep])
        vals.append(sign * v[keep])
    base = n_eq + n_up + n_lo
    rows += [base + np.arange(len(ubi)), base + len(ubi) + np.arange(len(lbi))]
    cols += [ubi, lbi]
    vals += [np.ones(len(ubi)), -np.ones(len(lbi))]
    rhs = [u[eq], u[up], -l[lo], form.ub[ubi], -form.lb[lbi]]
    n_rows = base + len(ubi) + len(lbi)
    n_pow = len(form.pow_t)
    if n_pow:
        # s = (t, 1, x) = b - A z  ->  rows (-e_t, 0, -e_x), b = (0, 1, 0)
        rows += [n_rows + 3 * np.arange(n_pow), n_rows + 3 * np.arange(n_pow) + 2]
        cols += [np.asarray(form.pow_t), np.asarray(form.pow_x)]
        vals += [-np.ones(n_pow), -np.ones(n_pow)]
        rhs.append(np.tile([0.0, 1.0, 0.0], n_pow))
        n_rows += 3 * n_pow
    M = _csc_cached(np.concatenate(vals), rows, cols, (n_rows, n),
                    key=(n_rows, n, form.A.shape, _pattern_bytes(form.A), eq.tobytes(),
                         up.tobytes(), lo.tobytes(), ubi.tobytes(), lbi.tobytes(),
                         np.asarray(form.pow_t).tobytes(), np.asarray(form.pow_x).tobytes()))
    return _ConicData(
        A=M,
        b=np.concatenate(rhs),
        n_zero=n_eq,
        n_nonneg=n_up + n_lo + len(ubi) + len(lbi),
        n_pow=n_pow,
    )


def _upper_hessian(form: StandardForm) -> sp.csc_matrix:
    if form.P is None:
        return sp.csc_matrix((form.n, form.n))
    return sp.triu(form.P, format="csc")


def _apply_settings(target: Any, settings: Mapping[str, Any], solver: str) -> None:
    for key, value in settings.items():
        if not hasattr(target, key):
            raise SolverError(f"unknown {solver} setting {key!r}")
        try:
            setattr(target, key, value)
        except (TypeError, ValueError) as exc:  # (a value of the wrong type: not a failed solve)
            raise SolverError(f"invalid {solver} setting {key!r} = {value!r}: "
                              f"{first_line(exc)}") from exc


def first_line(exc: BaseException) -> str:
    """The first non-empty line of an exception's message (backends' messages may list
    overloads over many lines)."""
    lines = [ln.strip() for ln in str(exc).splitlines() if ln.strip()]
    return lines[0] if lines else type(exc).__name__


#: Defaults of each backend, overridden by the ``solver_settings`` dict. Tolerances are tight
#: because the balanced multipliers are bounded by ε ~ 1e-4 N·m.
DEFAULT_SETTINGS: dict[str, dict[str, Any]] = {
    "CLARABEL": {"verbose": False},
    "OSQP": {
        "verbose": False,
        "eps_abs": 1e-8,
        "eps_rel": 1e-8,
        "polishing": True,
        "max_iter": 20000,
    },
    "HIGHS": {"output_flag": False},
    "SCS": {"verbose": False, "eps_abs": 1e-8, "eps_rel": 1e-8, "max_iters": 100000},
    "ECOS": {},
}


def status_from(table: Mapping[Any, str], raw: object) -> str:
    """A backend's own status (a name, possibly dotted, or an int code) in :data:`STATUSES`
    by its table; unknown statuses are ``"solver_error"``."""
    if isinstance(raw, str):
        raw = raw.split(".")[-1]
    return table.get(raw, "solver_error")
