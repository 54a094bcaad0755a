"""Muscle force allocation: per frame, the activations that balance the joints at least cost.

Per frame ``k`` (method paper Eqs. 11–17) the unknowns ``x = {λ; a}`` satisfy::

    Φ_qᵀ λ − χᵀ a = b                     (n_q equations of motion, see
    musclealloc.allocation.problem)
    0 <= a <= 1                           (activations)
    |λ*_j| <= ε                           (driver multipliers of the balanced joints; ε is small,
                                           so the joint contribution is negligible; 1e-4 N·m)
    λ_R free                              (every other multiplier)

and minimise a criterion (:mod:`musclealloc.allocation.criteria`). Muscle forces are ``F = a f_ce +
f_pe`` (N).

Optional reserve actuators ``ρ_j`` (one per balanced multiplier, same sense as the muscles' ``χᵀa``)
relax the balance to ``|λ*_j + ρ_j| <= ε`` with the exact L1 penalty ``w Σ|ρ_j|`` (``w`` large):
a frame the muscles cannot balance yields the reserve moment it needs instead of ``infeasible``,
and a frame they can balance has ``ρ = 0`` as long as ``w`` exceeds the marginal cost of muscle
moment. ``result.reserves`` holds ``ρ`` (e.g. +75 N·m when the muscles fall 75 N·m short); λ keeps
satisfying ``Φ_qᵀλ − χᵀa = b``, so the balanced multiplier carries the reserve, ``λ*_j ≈ −ρ_j``
(in the notation ``|λ*_j − r_j| <= ε``, ``r_j = −ρ_j``). With ``batch``, frames that needed a
reserve are re-solved apart from the others so their large penalty does not loosen the others'
accuracy.

Accuracy: the interior-point solvers stop at a relative duality gap ~1e-8, which pins the
objective to ~1e-9 but leaves activations the criterion is flat in (Σa³ near a = 0) to ~1e-4;
activations above 0.01 come out to ~1e-5 relative. HiGHS (simplex) returns a vertex.

Formulations (``method``):

``reduced``
    Φ_q square and non-singular (fully driven kinematics): ``λ = Φ_q⁻ᵀ(b + χᵀa) = λ0 + B a`` with
    one LU per frame, so the problem is in ``a`` only with ``2 n_balanced`` rows
    ``|λ0* + B* a| <= ε``. λ is recovered for every multiplier afterwards. A frame whose Φ_q
    is singular is solved with the full formulation instead (its ``formulation`` says so).
``full``
    The problem in ``x = {λ; a}`` with the ``n_q`` equality rows (any Φ_q shape).
``auto``
    ``reduced`` where Φ_q is square and non-singular, ``full`` for the other frames.
``cvxpy``
    The cvxpy baseline: one parametrised (DPP) problem of the reduced formulation, compiled once
    and re-solved per frame (:mod:`musclealloc.allocation.cvxpy_dpp`); frames that cannot be
    reduced get the full problem built anew. Any cvxpy solver can be named, e.g.
    ``solver="cvxpy:ECOS"`` (which implies this method) or ``solver="CLARABEL", method="cvxpy"``.
    No polish: it is the baseline.

With ``batch=True`` all frames of a formulation are stacked into one block-diagonal problem and
solved in one call (fastest); if that joint solve is not ``optimal`` the frames are bisected and
re-solved (down to single frames), so only the bad frames are marked. The EOM residual
``‖Φ_qᵀλ − χᵀa − b‖∞`` is always computed on the full equation.

Arrays are frames first; see :mod:`musclealloc.allocation.solution` for the result.
"""

from __future__ import annotations

import hashlib
import time as _time
import warnings
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import scipy.sparse as sp

from musclealloc.allocation.criteria import Criterion, make_criterion, normalization_forces
from musclealloc.allocation.elimination import reduce_multipliers
from musclealloc.allocation.minmax import (
    TIE_BREAK_ATOL,
    TIE_BREAK_RTOL,
    MinMaxProblem,
    solve_minmax,
)
from musclealloc.allocation.native import (
    Certificate,
    SeparableProblem,
    certify_shortfall,
    solve_active_set_p2,
    solve_separable,
    stationary_multipliers,
)
from musclealloc.allocation.problem import AllocationProblem
from musclealloc.allocation.solution import AllocationResult
from musclealloc.allocation.solvers import (
    InaccurateSolutionWarning,
    StandardForm,
    available_solvers,
    check_criterion,
    default_solver,
    get_solver,
    normalize_status,
    solve_standard_form,
)
from musclealloc.allocation.solvers._forms import csc_structure
from musclealloc.exceptions import AllocationError, SolverError

__all__ = ["DEFAULT_EPSILON", "DEFAULT_RESERVE_WEIGHT", "METHODS", "allocate", "reduce_multipliers"]

#: Default bound on the balanced multipliers (N·m): small, so the joint contribution is negligible.
DEFAULT_EPSILON: float = 1e-4
#: Default L1 weight of the reserve actuators (per N·m; ``reserves=True``).
DEFAULT_RESERVE_WEIGHT: float = 1e3
#: Accepted ``method`` values.
METHODS: tuple[str, ...] = ("auto", "reduced", "full", "cvxpy")

# A failed joint solve is bisected down to this many frames, then solved frame by frame.
_BISECT_MIN = 4
# For measurements only (benchmarks): a fixed number of frames per joint solve.
_CHUNK_OVERRIDE: int | None = None


def _chunk_frames(blocks: _Blocks, solver: str) -> int:
    """Frames per joint block-diagonal solve. Joint solves amortise the per-call overhead but
    slow down as they grow (the worst frame sets the iterations; the simplex and the
    factorisations grow faster than linearly), so a chunk holds at most about
    :data:`_CHUNK_CONES` power cones or :data:`_CHUNK_VARIABLES` variables. Crossovers measured
    with ``python benchmarks/bench_allocation.py --chunks`` (70 frames; 12 × 1 DOF, 50 × 10 and
    200 × 14 muscles × balanced DOF): CLARABEL Σa³ best at 50–200 cones per solve (12 × 1: 16
    frames 0.44 ms/frame against 0.70 all joint and 1.6 one by one; 200 × 14: one by one 18
    against 47 all joint); HiGHS min/max best at about 400–900 variables (200 × 14: one by
    one 4.9 against 28 all joint)."""
    n_pow = len(blocks.pow_t)
    if n_pow:
        return max(1, _CHUNK_CONES // n_pow)
    return max(1, _CHUNK_VARIABLES // max(blocks.layout.nv, 1))


# Power cones and variables per joint solve (see _chunk_frames).
_CHUNK_CONES = 120
_CHUNK_VARIABLES = 600

# cvxpy passes these to the backends of the naive path (tight tolerances, as the direct path).
_CVXPY_DEFAULTS: dict[str, dict[str, Any]] = {
    "OSQP": {"eps_abs": 1e-8, "eps_rel": 1e-8, "max_iter": 20000},
    "SCS": {"eps_abs": 1e-8, "eps_rel": 1e-8, "max_iters": 100000},
}


# ---------------------------------------------------------------------------------------------
# Per-frame blocks with a common layout, stacked block-diagonally on demand
# ---------------------------------------------------------------------------------------------
@dataclass
class _Layout:
    n_lam: int
    n_m: int
    n_t: int
    n_beta: int
    n_res: int

    @property
    def a0(self) -> int:
        return self.n_lam

    @property
    def t0(self) -> int:
        return self.n_lam + self.n_m

    @property
    def beta0(self) -> int:
        return self.t0 + self.n_t

    @property
    def rp0(self) -> int:
        return self.beta0 + self.n_beta

    @property
    def rm0(self) -> int:
        return self.rp0 + self.n_res

    @property
    def nv(self) -> int:
        return self.rm0 + self.n_res


def _stacked_pattern(rows: np.ndarray, cols: np.ndarray, nr: int, nv: int, k: int
                     ) -> tuple[np.ndarray | None, np.ndarray, np.ndarray]:
    """The CSC structure of ``k`` block-diagonal copies of the pattern ``(rows, cols)`` (blocks
    ``nr × nv``): the permutation of the stacked values into CSC order, ``indices`` and
    ``indptr``. Depends on the pattern only, so it is cached (a few patterns: one per problem
    layout and chunk size). ``order`` None if the pattern has duplicate entries."""
    h = hashlib.blake2b(digest_size=20)
    h.update(rows.tobytes())
    h.update(b"|")
    h.update(cols.tobytes())
    key = ("stacked", nr, nv, k, len(rows), h.digest())

    def entries() -> tuple[np.ndarray, np.ndarray]:
        return ((rows[None, :] + nr * np.arange(k)[:, None]).ravel(),
                (cols[None, :] + nv * np.arange(k)[:, None]).ravel())

    return csc_structure(key, (k * nr, k * nv), entries)


@dataclass
class _Blocks:
    """The frames of one formulation: identical variable layout, per-frame values."""

    layout: _Layout
    nr: int
    c: np.ndarray  # (nv,)
    lb: np.ndarray  # (nv,)
    ub: np.ndarray  # (nv,)
    p_diag: np.ndarray | None  # (nv,)
    l: np.ndarray  # (n_frames, nr)
    u: np.ndarray  # (n_frames, nr)
    rows: np.ndarray | list[np.ndarray]  # fixed pattern (nnz,) or one array per frame
    cols: np.ndarray | list[np.ndarray]
    vals: np.ndarray | list[np.ndarray]  # (n_frames, nnz) or one array per frame
    pow_t: np.ndarray
    pow_x: np.ndarray
    alpha: float

    def form(self, idx: np.ndarray) -> StandardForm:
        idx = np.asarray(idx)
        k = len(idx)
        nv, nr = self.layout.nv, self.nr
        if isinstance(self.vals, np.ndarray):
            # one pattern for every frame: the CSC structure of k stacked copies is built once
            # (cached by pattern) and only the values are refilled
            order, indices, indptr = _stacked_pattern(self.rows, self.cols, nr, nv, k)
            vals = self.vals[idx].ravel()
            if order is not None:
                A = sp.csc_matrix((vals[order], indices, indptr), shape=(k * nr, k * nv))
            else:  # duplicates in the pattern: the general constructor sums them
                rows = (self.rows[None, :] + nr * np.arange(k)[:, None]).ravel()
                cols = (self.cols[None, :] + nv * np.arange(k)[:, None]).ravel()
                A = sp.csc_matrix((vals, (rows, cols)), shape=(k * nr, k * nv))
        else:
            rows = np.concatenate([self.rows[j] + nr * i for i, j in enumerate(idx)])
            cols = np.concatenate([self.cols[j] + nv * i for i, j in enumerate(idx)])
            vals = np.concatenate([self.vals[j] for j in idx])
            A = sp.csc_matrix((vals, (rows, cols)), shape=(k * nr, k * nv))
        P = None
        if self.p_diag is not None:
            P = sp.diags(np.tile(self.p_diag, k), format="csc")
        off = nv * np.arange(k)[:, None]
        return StandardForm(
            c=np.tile(self.c, k),
            A=A,
            l=self.l[idx].ravel(),
            u=self.u[idx].ravel(),
            lb=np.tile(self.lb, k),
            ub=np.tile(self.ub, k),
            P=P,
            pow_t=(self.pow_t[None, :] + off).ravel(),
            pow_x=(self.pow_x[None, :] + off).ravel(),
            pow_alpha=self.alpha,
        )


def _over_frames(x: np.ndarray, k: int) -> np.ndarray:
    """The ``(n,)`` vector ``x`` as a read-only ``(k, n)`` array over the frames (stride 0, not
    copied): ``np.broadcast_to``'s result, built directly (a third of its time)."""
    if not (isinstance(x, np.ndarray) and x.ndim == 1 and x.dtype == np.float64
            and x.flags.c_contiguous):
        return np.broadcast_to(np.asarray(x, float), (k, np.shape(x)[-1]))
    out = np.ndarray((k, x.shape[0]), np.float64, x, 0, (0, x.itemsize))
    out.flags.writeable = False
    return out


@dataclass
class _Columns:
    """Per-column activation bounds and criterion weights, ``(n_m,)`` each, and whether the
    reserve columns have a quadratic (not L1) penalty."""

    a_min: np.ndarray
    a_max: np.ndarray
    weights: np.ndarray
    reserve_quadratic: bool = False
    #: the vectors are float64, finite, ``a_min <= a_max`` and ``weights > 0`` (checked by
    #: :class:`AllocationProblem`, or built so)
    valid: bool = False
    #: some ``a_min < 0`` (a column that pushes both ways)
    signed: bool = field(init=False)

    def __post_init__(self) -> None:
        self.signed = bool((self.a_min < 0.0).any())

    @classmethod
    def default(cls, n_m: int) -> _Columns:
        return cls(np.zeros(n_m), np.ones(n_m), np.ones(n_m), valid=True)

    @classmethod
    def of(cls, problem: AllocationProblem, reserve_quadratic: bool = False) -> _Columns:
        """The problem's columns (kept on the problem while its ``a_min``, ``a_max`` and
        ``weights`` stay the same objects)."""
        key = (id(problem.a_min), id(problem.a_max), id(problem.weights), problem.n_m,
               reserve_quadratic)  # (the kept arrays stay alive: their ids are not reused)
        kept = problem._columns
        if kept is not None and kept[0] == key:
            return kept[1]
        cols = cls(problem.activation_min, problem.activation_max, problem.criterion_weights,
                   reserve_quadratic, valid=True)
        problem._columns = (key, cols)
        return cols


def _objective_parts(
    lay: _Layout, crit: Criterion, weight: float | None,
    columns: _Columns | None = None,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray | None, np.ndarray, np.ndarray]:
    nv = lay.nv
    cols = columns or _Columns.default(lay.n_m)
    c = np.zeros(nv)
    lb = np.full(nv, -np.inf)
    ub = np.full(nv, np.inf)
    lb[lay.a0:lay.a0 + lay.n_m] = cols.a_min
    ub[lay.a0:lay.a0 + lay.n_m] = cols.a_max
    p_diag = None
    pow_t = np.zeros(0, dtype=np.int64)
    pow_x = np.zeros(0, dtype=np.int64)
    if crit.is_minmax:
        c[lay.beta0] = 1.0
    elif crit.problem_class == "LP":  # p = 1
        c[lay.a0:lay.a0 + lay.n_m] = cols.weights
    elif crit.problem_class == "QP":  # p = 2: ½ aᵀ(2W)a
        p_diag = np.zeros(nv)
        p_diag[lay.a0:lay.a0 + lay.n_m] = 2.0 * cols.weights
    else:  # t_m >= a_m^p
        c[lay.t0:lay.t0 + lay.n_t] = cols.weights
        pow_t = np.arange(lay.t0, lay.t0 + lay.n_t)
        pow_x = np.arange(lay.a0, lay.a0 + lay.n_m)
    if lay.n_res:
        lb[lay.rp0:lay.rp0 + 2 * lay.n_res] = 0.0
        if cols.reserve_quadratic:  # w (ρ⁺² + ρ⁻²) = ½ zᵀ(2w)z; one of the two is 0 at the optimum
            p_diag = np.zeros(nv) if p_diag is None else p_diag
            p_diag[lay.rp0:lay.rp0 + 2 * lay.n_res] = 2.0 * float(weight)
        else:
            c[lay.rp0:lay.rp0 + 2 * lay.n_res] = float(weight)
    return c, lb, ub, p_diag, pow_t, pow_x


def _minmax_coefficients(f_ce: np.ndarray, f_pe: np.ndarray, norm: np.ndarray
                         ) -> tuple[np.ndarray, np.ndarray]:
    """``α = f_ce/N`` and ``π = f_pe/N`` of the min/max rows ``α a + π <= β`` (0 where ``N <=
    0``: such a muscle takes no part in the maximum)."""
    pos = norm > 0.0
    safe = np.where(pos, norm, 1.0)
    return np.where(pos, f_ce / safe, 0.0), np.where(pos, f_pe / safe, 0.0)


def _minmax_rows(
    lay: _Layout, f_ce: np.ndarray, f_pe: np.ndarray, norm: np.ndarray, row0: int,
    signed: np.ndarray | None = None,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Rows ``(f_ce/N) a − β <= −f_pe/N`` (one per muscle), values ``(n_frames, 2 n_m)``; for
    the ``signed`` columns (``a_min < 0``: the load is ``α|a| + π``) also
    ``−(f_ce/N) a − β <= −f_pe/N``."""
    n_f, n_m = f_ce.shape
    alpha, pi = _minmax_coefficients(f_ce, f_pe, norm)
    m = np.arange(n_m)
    rows = [row0 + m, row0 + m]
    cols = [lay.a0 + m, np.full(n_m, lay.beta0)]
    vals = [alpha, -np.ones((n_f, n_m))]
    hi = [np.where(norm > 0.0, -pi, np.inf)]
    sg = np.flatnonzero(signed) if signed is not None else np.zeros(0, dtype=np.int64)
    if sg.size:
        r2 = row0 + n_m + np.arange(sg.size)
        rows += [r2, r2]
        cols += [lay.a0 + sg, np.full(sg.size, lay.beta0)]
        vals += [-alpha[:, sg], -np.ones((n_f, sg.size))]
        hi.append(hi[0][:, sg])
    hi_all = np.concatenate(hi, axis=1)
    return (np.concatenate(rows), np.concatenate(cols), np.concatenate(vals, axis=1),
            np.full(hi_all.shape, -np.inf), hi_all)


def _reduced_blocks(
    lam0: np.ndarray,
    B: np.ndarray,
    balanced: Sequence[int],
    f_ce: np.ndarray,
    f_pe: np.ndarray,
    crit: Criterion,
    norm: np.ndarray,
    eps: float,
    weight: float | None,
    columns: _Columns | None = None,
) -> _Blocks:
    n_f, n_m = f_ce.shape
    bal = np.asarray(balanced, dtype=np.int64)
    n_b = len(bal)
    n_res = n_b if weight is not None else 0
    lay = _Layout(0, n_m, n_m if crit.problem_class == "POW" else 0, int(crit.is_minmax), n_res)
    c, lb, ub, p_diag, pow_t, pow_x = _objective_parts(lay, crit, weight, columns)
    # balanced rows: -ε - λ0* <= B* a (+ ρ⁺ - ρ⁻) <= ε - λ0*
    i = np.arange(n_b)
    rows = [np.repeat(i, n_m)]
    cols = [np.tile(lay.a0 + np.arange(n_m), n_b)]
    vals = [B[:, bal, :].reshape(n_f, n_b * n_m)]
    if n_res:
        rows += [i, i]
        cols += [lay.rp0 + i, lay.rm0 + i]
        vals += [np.ones((n_f, n_b)), -np.ones((n_f, n_b))]
    lo = [-eps - lam0[:, bal]]
    hi = [eps - lam0[:, bal]]
    nr = n_b
    if crit.is_minmax:
        r, cc, v, lo_m, hi_m = _minmax_rows(
            lay, f_ce, f_pe, norm, nr, None if columns is None else columns.a_min < 0.0)
        rows.append(r)
        cols.append(cc)
        vals.append(v)
        lo.append(lo_m)
        hi.append(hi_m)
        nr += lo_m.shape[1]
    return _Blocks(
        layout=lay, nr=nr, c=c, lb=lb, ub=ub, p_diag=p_diag,
        l=np.concatenate(lo, axis=1), u=np.concatenate(hi, axis=1),
        rows=np.concatenate(rows).astype(np.int64), cols=np.concatenate(cols).astype(np.int64),
        vals=np.concatenate(vals, axis=1), pow_t=pow_t, pow_x=pow_x, alpha=1.0 / crit.p,
    )


def _full_blocks(
    problem: AllocationProblem,
    frames: np.ndarray,
    crit: Criterion,
    norm: np.ndarray,
    eps: float,
    weight: float | None,
    columns: _Columns | None = None,
) -> _Blocks:
    n_m, n_q, n_c = problem.n_m, problem.n_q, problem.n_c
    bal = np.asarray(problem.balanced, dtype=np.int64)
    n_b = len(bal)
    n_res = n_b if weight is not None else 0
    lay = _Layout(n_c, n_m, n_m if crit.problem_class == "POW" else 0, int(crit.is_minmax), n_res)
    c, lb, ub, p_diag, pow_t, pow_x = _objective_parts(lay, crit, weight, columns)
    nf = len(frames)
    # fixed part of each frame: -χᵀ block of the EOM rows, reserve/balance rows, minmax rows
    q_idx, m_idx = np.meshgrid(np.arange(n_q), np.arange(n_m), indexing="ij")
    fix_rows = [q_idx.ravel()]
    fix_cols = [lay.a0 + m_idx.ravel()]
    fix_vals = [-problem.chi[frames].transpose(0, 2, 1).reshape(nf, n_q * n_m)]
    lo = [problem.b[frames]]
    hi = [problem.b[frames]]
    nr = n_q
    if n_res:
        i = np.arange(n_b)
        fix_rows += [nr + i, nr + i, nr + i]
        fix_cols += [bal, lay.rp0 + i, lay.rm0 + i]
        fix_vals += [np.ones((nf, n_b)), np.ones((nf, n_b)), -np.ones((nf, n_b))]
        lo.append(np.full((nf, n_b), -eps))
        hi.append(np.full((nf, n_b), eps))
        nr += n_b
    else:
        lb[bal] = -eps
        ub[bal] = eps
    if crit.is_minmax:
        r, cc, v, lo_m, hi_m = _minmax_rows(
            lay, problem.f_ce[frames], problem.f_pe[frames], norm[frames], nr,
            None if columns is None else columns.a_min < 0.0)
        fix_rows.append(r)
        fix_cols.append(cc)
        fix_vals.append(v)
        lo.append(lo_m)
        hi.append(hi_m)
        nr += lo_m.shape[1]
    fr = np.concatenate(fix_rows)
    fc = np.concatenate(fix_cols)
    fv = np.concatenate(fix_vals, axis=1)
    keep = np.any(fv != 0.0, axis=0)
    fr, fc, fv = fr[keep], fc[keep], fv[:, keep]
    rows, cols, vals = [], [], []
    for i, k in enumerate(frames):
        coo = problem.phi_q_frame(int(k)).tocoo()  # (n_c, n_q): Φ_qᵀ puts q on the rows
        rows.append(np.concatenate([coo.col.astype(np.int64), fr]))
        cols.append(np.concatenate([coo.row.astype(np.int64), fc]))
        vals.append(np.concatenate([coo.data, fv[i]]))
    return _Blocks(
        layout=lay, nr=nr, c=c, lb=lb, ub=ub, p_diag=p_diag,
        l=np.concatenate(lo, axis=1), u=np.concatenate(hi, axis=1),
        rows=rows, cols=cols, vals=vals, pow_t=pow_t, pow_x=pow_x, alpha=1.0 / crit.p,
    )


# ---------------------------------------------------------------------------------------------
# Solving a group of frames
# ---------------------------------------------------------------------------------------------
@dataclass
class _GroupOutcome:
    z: np.ndarray  # (n_frames_in_group, nv), NaN rows where failed
    status: np.ndarray  # (n_frames_in_group,) object
    raw: np.ndarray  # (n_frames_in_group,) object
    seconds: np.ndarray  # (n_frames_in_group,)


def _solve_frames(
    blocks: _Blocks,
    idx: np.ndarray,
    out: _GroupOutcome,
    solver: str,
    settings: Mapping[str, Any],
    batch: bool,
) -> None:
    """Solve the group's local frames ``idx`` into ``out``.

    With ``batch``: one joint block-diagonal solve; if it is not ``optimal`` (a frame is
    infeasible, or the solver struggled) the frames are halved and each half retried jointly,
    down to :data:`_BISECT_MIN` frames, which are solved one by one. So k bad frames among n cost
    about 2 k log2(n) joint solves instead of n single ones.
    """
    n = len(idx)
    nv = blocks.layout.nv
    chunk = _CHUNK_OVERRIDE or _chunk_frames(blocks, solver)
    if batch and n > chunk:  # chunks solved jointly; a failed chunk is bisected on its own
        for start in range(0, n, chunk):
            _solve_frames(blocks, idx[start:start + chunk], out, solver, settings, batch)
        return
    if batch and n > 1:
        t0 = _time.perf_counter()
        res = solve_standard_form(solver, blocks.form(idx), settings=settings, warn=False)
        out.seconds[idx] += (_time.perf_counter() - t0) / n  # failed attempts are charged too
        if res.status == "optimal" and res.x is not None:
            out.z[idx] = res.x.reshape(n, nv)
            out.status[idx] = "optimal"
            out.raw[idx] = f"joint: {res.raw_status}"
            return
        if n > _BISECT_MIN:
            half = n // 2
            _solve_frames(blocks, idx[:half], out, solver, settings, batch)
            _solve_frames(blocks, idx[half:], out, solver, settings, batch)
            return
    for i in idx:
        t0 = _time.perf_counter()
        res = solve_standard_form(solver, blocks.form(np.array([i])), settings=settings,
                                  warn=False)
        out.seconds[i] += _time.perf_counter() - t0
        out.status[i] = res.status
        out.raw[i] = res.raw_status
        out.z[i] = res.x if res.x is not None else np.nan


def _tie_break_blocks(blocks: _Blocks, beta: np.ndarray, *, rtol: float = 1e-9,
                      atol: float = 1e-9) -> _Blocks:
    """Second stage of min/max: the same feasible set plus ``β <= β*_k (1 + rtol) + atol`` and the
    objective ``Σ a²``, so that among the activations reaching the min/max optimum the one with
    the least squared activation is returned (the LP alone is degenerate: muscles below the
    maximum may take any value)."""
    lay = blocks.layout
    nr = blocks.nr
    c = np.zeros_like(blocks.c)
    p_diag = np.zeros(lay.nv)
    p_diag[lay.a0:lay.a0 + lay.n_m] = 2.0
    n_f = beta.shape[0]
    extra_l = np.full((n_f, 1), -np.inf)
    extra_u = (beta * (1.0 + rtol) + atol)[:, None]
    if isinstance(blocks.vals, np.ndarray):
        rows = np.append(blocks.rows, nr)
        cols = np.append(blocks.cols, lay.beta0)
        vals = np.concatenate([blocks.vals, np.ones((n_f, 1))], axis=1)
    else:
        rows = [np.append(r, nr) for r in blocks.rows]
        cols = [np.append(cc, lay.beta0) for cc in blocks.cols]
        vals = [np.append(v, 1.0) for v in blocks.vals]
    return _Blocks(
        layout=lay, nr=nr + 1, c=c, lb=blocks.lb, ub=blocks.ub, p_diag=p_diag,
        l=np.concatenate([blocks.l, extra_l], axis=1),
        u=np.concatenate([blocks.u, extra_u], axis=1),
        rows=rows, cols=cols, vals=vals, pow_t=blocks.pow_t, pow_x=blocks.pow_x,
        alpha=blocks.alpha,
    )



def _solve_group(
    blocks: _Blocks,
    n: int,
    solver: str,
    settings: Mapping[str, Any],
    batch: bool,
    t_build: float,
    reserve_tol: float | None,
) -> _GroupOutcome:
    """Solve the ``n`` frames of one formulation.

    With reserves and ``batch``, frames that needed a reserve are re-solved apart from the others:
    their penalty ``w Σ|ρ|`` dominates the joint objective, and the solver's relative gap tolerance
    would otherwise loosen the other frames' accuracy.
    """
    out = _GroupOutcome(
        z=np.full((n, blocks.layout.nv), np.nan),
        status=np.array(["solver_error"] * n, dtype=object),
        raw=np.array([""] * n, dtype=object),
        seconds=np.full(n, t_build / max(n, 1)),
    )
    everything = np.arange(n)
    _solve_frames(blocks, everything, out, solver, settings, batch)
    if reserve_tol is not None and batch and n > 1 and blocks.layout.n_res:
        lay = blocks.layout
        rho = np.abs(out.z[:, lay.rp0:lay.rp0 + 2 * lay.n_res]).max(axis=1)
        joint = np.array([str(r).startswith("joint:") for r in out.raw])
        loaded = joint & (rho > reserve_tol)
        if loaded.any() and not loaded.all():
            for part in (np.flatnonzero(joint & ~loaded), np.flatnonzero(loaded)):
                if len(part):
                    out.raw[part] = ""
                    _solve_frames(blocks, part, out, solver, settings, batch)
    return out


def _tie_break(
    blocks: _Blocks, out: _GroupOutcome, solver: str, settings: Mapping[str, Any], batch: bool
) -> None:
    """Re-solve the optimal min/max frames with :func:`_tie_break_blocks` (in place); a frame
    whose second stage fails keeps its first-stage solution."""
    ok = np.flatnonzero(out.status == "optimal")
    if ok.size == 0:
        return
    qp_solver = (solver if get_solver(solver).can_take("QP")
                 else default_solver("QP", structured=False))
    stage2 = _tie_break_blocks(_subset_blocks(blocks, ok), out.z[ok, blocks.layout.beta0])
    second = _GroupOutcome(
        z=np.full((ok.size, blocks.layout.nv), np.nan),
        status=np.array(["solver_error"] * ok.size, dtype=object),
        raw=np.array([""] * ok.size, dtype=object),
        seconds=np.zeros(ok.size),
    )
    _solve_frames(stage2, np.arange(ok.size), second, qp_solver,
                  settings if qp_solver == solver else {}, batch)
    good = second.status == "optimal"
    out.z[ok[good]] = second.z[good]
    out.seconds[ok] += second.seconds
    out.raw[ok[good]] = [f"{r}; tie-break {qp_solver}: {r2}" for r, r2 in
                         zip(out.raw[ok[good]], second.raw[good], strict=True)]


def _subset_blocks(blocks: _Blocks, idx: np.ndarray) -> _Blocks:
    """The blocks of the frames ``idx`` only."""
    if isinstance(blocks.vals, np.ndarray):
        rows, cols, vals = blocks.rows, blocks.cols, blocks.vals[idx]
    else:
        rows = [blocks.rows[j] for j in idx]
        cols = [blocks.cols[j] for j in idx]
        vals = [blocks.vals[j] for j in idx]
    return _Blocks(
        layout=blocks.layout, nr=blocks.nr, c=blocks.c, lb=blocks.lb, ub=blocks.ub,
        p_diag=blocks.p_diag, l=blocks.l[idx], u=blocks.u[idx], rows=rows, cols=cols, vals=vals,
        pow_t=blocks.pow_t, pow_x=blocks.pow_x, alpha=blocks.alpha,
    )



# ---------------------------------------------------------------------------------------------
# The native solver and the polish of other solvers' answers (reduced formulation)
# ---------------------------------------------------------------------------------------------
_SOLVED_STATUSES = ("optimal", "optimal_inaccurate")
# A solver's answer is polished when the exact optimum's objective agrees with it this closely
# (relative, plus an absolute floor): a sanity check that both solved the same problem.
_POLISH_RTOL = 1e-4
_POLISH_ATOL = 1e-8


@dataclass
class _Reduced:
    """Balanced rows of the reduced problem: ``lo <= B a + ρ <= hi`` (frames first)."""

    B: np.ndarray  # (n_f, m, n_m)
    lo: np.ndarray  # (n_f, m)
    hi: np.ndarray
    cols: _Columns
    #: ``B``, ``lo`` and ``hi`` are finite (from frames the elimination passed), ``lo <= hi``
    finite: bool = False

    def separable(self, idx: np.ndarray | slice, *, p: float, ub: np.ndarray | None = None,
                  weight: float | None = None, weights: bool = True) -> SeparableProblem:
        """The frames ``idx``; ``ub`` tightens the upper bounds (min/max tie-break), and
        ``weights=False`` drops the criterion weights (the tie-break's Σa²)."""
        n = self.B.shape[2]
        B = self.B[idx]
        k = B.shape[0]
        upper = _over_frames(self.cols.a_max, k)
        if ub is not None:
            upper = np.minimum(upper, ub)
        w = self.cols.weights if weights else np.ones(n)
        kw = dict(B=B, lo=self.lo[idx], hi=self.hi[idx], p=p, w=_over_frames(w, k),
                  lb=_over_frames(self.cols.a_min, k), ub=upper, reserve_weight=weight,
                  reserve_quadratic=self.cols.reserve_quadratic and weight is not None)
        if ub is None and p > 1.0 and self._checked(B, kw["lo"], kw["hi"], w):
            return SeparableProblem.trusted(**kw)
        return SeparableProblem(**kw)  # validates (and names what is wrong)

    def _checked(self, B: np.ndarray, lo: np.ndarray, hi: np.ndarray, w: np.ndarray) -> bool:
        """The checks of :class:`SeparableProblem` on the per-column vectors (``(n,)``) and in
        one pass over the frames' arrays: finite, ``w > 0``, ``a_min <= a_max``, ``lo <= hi``;
        float64 arrays of the shapes the solver takes."""
        c = self.cols
        if B.dtype != np.float64 or lo.dtype != np.float64 or hi.dtype != np.float64:
            return False
        if c.valid and w is c.weights:  # the columns were checked with the problem
            if self.finite:  # and the rows by the elimination (lo = −ε − λ0 <= hi = ε − λ0)
                return True
            with np.errstate(over="ignore", invalid="ignore"):
                finite = np.isfinite(np.add.reduce(B, axis=None) + np.add.reduce(lo, axis=None)
                                     + np.add.reduce(hi, axis=None))
            return bool(finite and not (lo > hi).any())
        if not all(isinstance(x, np.ndarray) and x.dtype == np.float64 and x.ndim == 1
                   for x in (c.a_min, c.a_max, w)):
            return False
        with np.errstate(over="ignore", invalid="ignore"):
            finite = np.isfinite(B.sum() + lo.sum() + hi.sum()
                                 + np.concatenate((c.a_min, c.a_max, w)).sum())
        return bool(finite and not ((w <= 0.0) | (c.a_min > c.a_max)).any()
                    and not (lo > hi).any())


#: entries of a balanced row of the reduced ``B`` at or below this fraction of both the row's
#: largest entry and the 2-norm of the muscle's own column (over every multiplier) are the
#: elimination's rounding (a muscle that does not span the joint) and are taken as 0
B_ZERO_RTOL: float = 1e-12


def _separable(lam0: np.ndarray, B: np.ndarray, bal: np.ndarray | slice, eps: float,
               cols: _Columns, *, finite: bool = False) -> _Reduced:
    """The balanced rows ``bal`` (the problem's :meth:`~AllocationProblem.balanced_index`) of
    the frames; ``finite``: ``lam0`` and ``B`` are known finite (the elimination's verdict), so
    the solver's checks reduce to those of the columns."""
    lam_b = lam0[:, bal]
    Bb = B[:, bal, :]
    if Bb.shape[1] == 1:  # one row, contiguous (a copy of n_m floats a frame): the one-row
        # solver's passes over it cost less than half of those over a view strided by the
        # other multipliers (more rows stay a view: no copy of the rows the Newton solve takes)
        Bb = np.ascontiguousarray(Bb)
    # a muscle that does not span a balanced joint has B = 0 there; the elimination leaves its
    # rounding, ~1e-15 of the row and of the muscle's own column (each column is its own
    # right-hand side), so entries <= B_ZERO_RTOL of both the row's largest and the column's
    # size (its 2-norm over every multiplier) are set to 0: a reduced cost of rounding size had
    # fixed a muscle at the end of its min/max box, 0.56 for a least-Σa² answer of 0.49, in a
    # frame certified optimal. (Against the row alone, one muscle's huge arm, 1e15 beside
    # others' 30 N·m, had zeroed every other muscle's real arm: a feasible frame called
    # infeasible with a capacity of 0.) A column whose square overflows is left as it is.
    if not Bb.size:
        return _Reduced(B=Bb, lo=-eps - lam_b, hi=eps - lam_b, cols=cols, finite=finite)
    abs_b = np.abs(Bb)
    # none is when the least |B| is above B_ZERO_RTOL of the largest, a bound on every row's
    # largest (two passes, not the rows' reductions: every muscle of Winter's spans the ankle)
    if abs_b.min() > B_ZERO_RTOL * abs_b.max():
        return _Reduced(B=Bb, lo=-eps - lam_b, hi=eps - lam_b, cols=cols, finite=finite)
    tiny = abs_b <= B_ZERO_RTOL * abs_b.max(axis=2, keepdims=True)
    if bool(tiny.any()):  # (the columns only then)
        with np.errstate(over="ignore", invalid="ignore"):
            col = np.einsum("fcn,fcn->fn", B, B)[:, None, :]
            tiny &= (Bb * Bb <= B_ZERO_RTOL**2 * col) & (col < np.inf)
        if bool(tiny.any()):
            Bb = np.where(tiny, 0.0, Bb)
    return _Reduced(B=Bb, lo=-eps - lam_b, hi=eps - lam_b, cols=cols, finite=finite)


def _polished_lp_settings(solver: str, settings: Mapping[str, Any], n_cols: int = 0
                          ) -> Mapping[str, Any]:
    """Settings of an LP stage whose answer is then polished natively (min/max: exact β* and
    tie-break): HiGHS without presolve, which on these small block-diagonal LPs costs more
    than it saves (Winter, 70 frames in one call: 0.06 against 0.14 ms/frame; the other sizes
    of ``benchmarks/bench_allocation.py`` gain too), and for frames of at most
    :data:`_SMALL_LP_COLS` columns (``n_cols``) unscaled with Dantzig's pricing, cheaper there
    per iteration for as many iterations (Winter 12 muscles: 0.042 against 0.050 ms/frame in
    HiGHS; 18 × 10 and gait10dof18musc with its actuators −15 %; from 50 muscles on it takes
    up to twice the iterations). The user's settings win."""
    if solver.upper() == "HIGHS":
        small = ({"simplex_scale_strategy": 0, "simplex_dual_edge_weight_strategy": 0}
                 if 0 < n_cols <= _SMALL_LP_COLS else {})
        return {"presolve": "off", **small, **settings}
    return settings


#: Columns per frame up to which the polished LP stage takes HiGHS's cheapest iterations.
_SMALL_LP_COLS = 40


def _native_raw(out_status: np.ndarray, iters: np.ndarray, m: int, what: str) -> list[str]:
    how = "closed form" if m == 1 else None
    if how is not None:  # the text depends on the status only
        sts = out_status.tolist()
        if sts and sts.count(sts[0]) == len(sts):  # (the usual case: one text for every frame)
            return [f"native {what}: {sts[0]} ({how})"] * len(sts)
        msgs1 = {st: f"native {what}: {st} ({how})" for st in set(sts)}
        return [msgs1[st] for st in sts]
    msgs: dict[tuple[str, int], str] = {}  # a few distinct texts: formatted once each
    out = []
    for st, it in zip(out_status, iters.tolist(), strict=True):
        key = (st, it)
        if key not in msgs:
            msgs[key] = f"native {what}: {st} ({how or f'{it} Newton iterations'})"
        out.append(msgs[key])
    return out


def _native_separable(red: _Reduced, crit: Criterion, weight: float | None, out: _GroupOutcome,
                      cert: Certificate, frames: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    t0 = _time.perf_counter()
    o = solve_separable(red.separable(slice(None), p=crit.p, weight=weight))
    out.seconds += (_time.perf_counter() - t0) / len(frames)
    out.status[:] = o.status
    out.raw[:] = _native_raw(o.status, o.iterations, red.B.shape[1], crit.describe())
    _put_certificate(cert, frames, o.certificate)
    rho = o.rho
    if weight is None and np.isnan(rho).any():
        rho = np.nan_to_num(rho)
    return o.a, rho


def _polish_separable(red: _Reduced, crit: Criterion, weight: float | None, a_s: np.ndarray,
                      rho_s: np.ndarray, out: _GroupOutcome, cert: Certificate,
                      frames: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Re-solve the frames another solver solved, natively from its answer (its dual estimate);
    keep the exact optimum where its objective agrees with the solver's, else keep the solver's
    answer and say so in the raw status."""
    ok = np.isin(out.status, _SOLVED_STATUSES) & np.all(np.isfinite(a_s), axis=1)
    if not ok.any():
        return a_s, rho_s
    idx = np.flatnonzero(ok)
    prob = red.separable(idx, p=crit.p, weight=weight)
    y0 = None if prob.B.shape[1] == 1 else stationary_multipliers(prob, a_s[idx])
    o = solve_separable(prob, y0=y0)
    obj_s = (red.cols.weights * np.abs(a_s[idx]) ** crit.p).sum(axis=1)
    if weight is not None:
        pen = rho_s[idx] ** 2 if red.cols.reserve_quadratic else np.abs(rho_s[idx])
        obj_s = obj_s + weight * pen.sum(axis=1)
    obj_n = o.certificate.primal
    agree = (o.status == "optimal") & (
        np.abs(obj_s - obj_n) <= _POLISH_RTOL * np.abs(obj_n) + _POLISH_ATOL)
    a_s, rho_s = a_s.copy(), rho_s.copy()
    good = idx[agree]
    a_s[good] = o.a[agree]
    if weight is not None:
        rho_s[good] = o.rho[agree]
    sub = Certificate.empty(len(idx), prob.B.shape[1])
    sub.put(np.flatnonzero(agree), o.certificate.take(np.flatnonzero(agree)))
    cert.put(frames[idx], sub)
    out.status[good] = "optimal"
    out.raw[good] = [f"{r}; polished (exact KKT)" for r in out.raw[good]]
    # the exact solve finds the frame infeasible (the muscles' capacity short of the band):
    # the solver's answer cannot meet it either, whatever its status said; infeasible, with the
    # native certificate's shortfall
    inf = np.flatnonzero(o.status == "infeasible")
    if inf.size:
        out.status[idx[inf]] = "infeasible"
        out.raw[idx[inf]] = [f"{r}; native (exact): infeasible, the solver's answer is not kept"
                             for r in out.raw[idx[inf]]]
        a_s[idx[inf]] = np.nan
        cert.put(frames[idx[inf]], o.certificate.take(inf))
        agree[inf] = True  # (dealt with)
    bad = idx[~agree]
    out.raw[bad] = [f"{r}; polish failed (native {st}, objective {on:.6g} vs {os_:.6g}): the "
                    "solver's answer is kept, uncertified" for r, st, on, os_ in
                    zip(out.raw[bad], o.status[~agree], obj_n[~agree], obj_s[~agree],
                        strict=True)]
    # an answer the exact solve could not confirm is not certified optimal (at p = 100 one with
    # max a 0.72 for the optimum's 0.43 had been "optimal"): optimal_inaccurate, with its warning
    out.status[bad] = np.where(out.status[bad] == "optimal", "optimal_inaccurate",
                               out.status[bad])
    return a_s, rho_s


def _solve_with_reserves(red: _Reduced, crit: Criterion, weight: float, a_s: np.ndarray,
                         rho_s: np.ndarray, out: _GroupOutcome, cert: Certificate,
                         frames: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """With reserves every frame is feasible (a reserve can make any moment): the frames another
    solver left ``infeasible`` or ``solver_error`` (ECOS had called every frame of a
    quadratic-reserve problem infeasible, with a shortfall "proof" that ignored the reserves)
    are solved natively from scratch; one the native solver cannot solve either is
    ``solver_error``, never ``infeasible``."""
    idx = np.flatnonzero(np.isin(out.status, ("infeasible", "solver_error")))
    if not idx.size:
        return a_s, rho_s
    o = solve_separable(red.separable(idx, p=crit.p, weight=weight))
    good = o.status == "optimal"
    a_s, rho_s = a_s.copy(), rho_s.copy()
    a_s[idx[good]], rho_s[idx[good]] = o.a[good], o.rho[good]
    cert.put(frames[idx[good]], o.certificate.take(np.flatnonzero(good)))
    out.raw[idx] = [f"{r}; the solver said {st}, but reserves make every frame feasible: "
                    + ("solved natively (exact KKT)" if g else f"native: {ns}")
                    for r, st, g, ns in zip(out.raw[idx], out.status[idx], good, o.status,
                                            strict=True)]
    out.status[idx] = np.where(good, "optimal", "solver_error")
    a_s[idx[~good]] = np.nan
    return a_s, rho_s


def _name_shortfalls(red: _Reduced, out: _GroupOutcome, cert: Certificate,
                     frames: np.ndarray) -> None:
    """The shortfall (the joint, the direction, the required moment against the muscles'
    capacity) of the frames another solver found infeasible and the polish did not already
    name (:func:`musclealloc.allocation.native.certify_shortfall`, as NATIVE gives it)."""
    idx = np.flatnonzero((out.status == "infeasible") & (cert.shortfall_joint[frames] < 0))
    if not idx.size:
        return
    sub = Certificate.empty(len(idx), red.B.shape[1])
    certify_shortfall(red.separable(idx, p=2.0, weights=False), np.ones(len(idx), bool), sub)
    cert.put(frames[idx], sub)


def _polish_tie_break(red: _Reduced, idx: np.ndarray, f_ce: np.ndarray, f_pe: np.ndarray,
                      norm: np.ndarray, fb: _GroupOutcome) -> np.ndarray:
    """The LP-fallback frames ``idx`` (local) of min/max: the QP tie-break's answer polished by
    the exact active-set method at ``β*(1 + rtol) + atol`` where it verifies (else kept)."""
    n = red.B.shape[2]
    a_qp = fb.z[:, :n]  # reduced layout without reserves: (a, β)
    beta = fb.z[:, n]
    alpha, pi = _minmax_coefficients(f_ce, f_pe, norm)
    ok = np.flatnonzero((fb.status == "optimal") & np.isfinite(beta)
                        & np.all(np.isfinite(a_qp), axis=1))
    a = a_qp.copy()
    if not ok.size:
        return a
    cols = red.cols
    mm = MinMaxProblem(B=red.B[idx[ok]], lo=red.lo[idx[ok]], hi=red.hi[idx[ok]],
                       alpha=alpha[ok], pi=pi[ok],
                       lb=np.broadcast_to(cols.a_min, (ok.size, n)),
                       ub=np.broadcast_to(cols.a_max, (ok.size, n)))
    lo_b, hi_b = mm.box(beta[ok] * (1.0 + TIE_BREAK_RTOL) + TIE_BREAK_ATOL)
    tb = SeparableProblem(B=mm.B, lo=mm.lo, hi=mm.hi, p=2.0, w=np.ones((ok.size, n)), lb=lo_b,
                          ub=np.maximum(hi_b, lo_b))
    o = solve_active_set_p2(tb, a_qp[ok])
    done = o.status == "optimal"
    a[ok[done]] = o.a[done]
    return a


def _native_minmax(red: _Reduced, f_ce: np.ndarray, f_pe: np.ndarray, norm: np.ndarray,
                   beta_lp: np.ndarray | None, a_lp: np.ndarray | None, out: _GroupOutcome,
                   cert: Certificate, frames: np.ndarray
                   ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """min/max and its least-Σa² tie-break solved natively and certified
    (:func:`musclealloc.allocation.minmax.solve_minmax`). ``beta_lp`` None: NATIVE is the
    solver; the frames it cannot certify are returned (local indices) for the LP fallback. Else
    the polish of another solver's LP answer (``beta_lp``, ``a_lp``): the native answer is kept
    where its β* agrees with the solver's; the other frames are returned for the solver's own
    LP + QP tie-break."""
    n_f, m, n = red.B.shape
    alpha, pi = _minmax_coefficients(f_ce, f_pe, norm)
    cols = red.cols
    arrays = dict(B=red.B, lo=red.lo, hi=red.hi, alpha=alpha, pi=pi,
                  lb=_over_frames(cols.a_min, n_f), ub=_over_frames(cols.a_max, n_f))
    # rows the elimination passed and checked columns: finite, lb <= ub, lo <= hi; α, π >= 0
    # from the problem's checked forces
    mm = (MinMaxProblem.trusted(**arrays) if red.finite and cols.valid
          else MinMaxProblem(**arrays))
    how = "closed form" if m == 1 else "interior point + exact partition"
    if beta_lp is None:
        o = solve_minmax(mm)
        out.status[:] = o.status
        st_list = o.status.tolist()
        msgs = {st: f"native min/max: {st} ({how})" for st in set(st_list)}
        out.raw[:] = [msgs[st] for st in st_list]
        _put_certificate(cert, frames, o.certificate)
        fail = (np.flatnonzero(o.status == "solver_error") if "solver_error" in msgs
                else np.zeros(0, dtype=np.int64))
        return o.a, np.zeros((n_f, m)), fail
    st_lp = out.status.tolist()
    solved = np.flatnonzero(np.fromiter((st in _SOLVED_STATUSES for st in st_lp), dtype=bool,
                                        count=n_f)
                            & np.isfinite(beta_lp) & np.isfinite(a_lp).all(axis=1))
    if solved.size:
        o = solve_minmax(mm if solved.size == n_f else mm.take(solved))
        b_s = beta_lp[solved]
        agree = (o.status == "optimal") & (np.abs(o.beta - b_s) <= 1e-6 * (1.0 + np.abs(b_s)))
        if solved.size == n_f and agree.all():  # the usual case: the native answer everywhere
            out.status[:] = "optimal"
            msgs: dict[str, str] = {}
            for r in set(out.raw.tolist()):
                msgs[r] = f"{r}; polished (exact β* and tie-break)"
            out.raw[:] = [msgs[r] for r in out.raw.tolist()]
            _put_certificate(cert, frames, o.certificate)
            return o.a, np.zeros((n_f, m)), np.zeros(0, dtype=np.int64)
    a = a_lp.copy()
    sub = Certificate.empty(n_f, m)
    if solved.size:
        good = solved[agree]
        a[good] = o.a[agree]
        sub.put(good, o.certificate.take(np.flatnonzero(agree)))
        out.status[good] = "optimal"
        out.raw[good] = [f"{r}; polished (exact β* and tie-break)" for r in out.raw[good]]
        bad = solved[~agree]
        out.raw[bad] = [f"{r}; polish failed (native {st}, β* {bn:.9g} vs {bs:.9g}): the "
                        "solver's answer is kept, uncertified" for r, st, bn, bs in
                        zip(out.raw[bad], o.status[~agree], o.beta[~agree], b_s[~agree],
                            strict=True)]
        # (as the separable criteria's: an answer the exact solve could not confirm is not
        # certified optimal; OSQP and SCS at loose tolerances had left 4.8e-6 "optimal")
        out.status[bad] = np.where(out.status[bad] == "optimal", "optimal_inaccurate",
                                   out.status[bad])
        sub.primal[bad] = beta_lp[bad]
        bad_frames = bad
    else:
        bad_frames = np.zeros(0, dtype=np.int64)
    infeasible = out.status == "infeasible"
    if infeasible.any():
        certify_shortfall(red.separable(slice(None), p=2.0, weights=False), infeasible, sub)
    _put_certificate(cert, frames, sub)
    return a, np.zeros((n_f, m)), bad_frames


def _put_certificate(cert: Certificate, frames: np.ndarray, part: Certificate) -> None:
    """``part`` (of the frames ``frames``) into ``cert``: its arrays themselves when the frames
    are all of them, in order (no copies)."""
    if len(frames) == len(cert.primal) and (len(frames) == 0 or (
            frames[0] == 0 and frames[-1] == len(frames) - 1)):
        cert.__dict__.update(part.__dict__)
    else:
        cert.put(frames, part)


# ---------------------------------------------------------------------------------------------
# Naive baseline: one cvxpy problem per frame in x = {λ; a}
# ---------------------------------------------------------------------------------------------
def _solve_cvxpy_frame(
    problem: AllocationProblem,
    k: int,
    crit: Criterion,
    norm: np.ndarray,
    eps: float,
    weight: float | None,
    solver: str,
    settings: Mapping[str, Any],
    quad: bool = False,
) -> tuple[str, str, np.ndarray | None, np.ndarray | None, np.ndarray | None]:
    import cvxpy as cp

    phi = problem.phi_q_frame(k)
    lam = cp.Variable(problem.n_c)
    a = cp.Variable(problem.n_m)
    bal = list(problem.balanced)
    cons = [phi.T @ lam - problem.chi[k].T @ a == problem.b[k], a >= 0, a <= 1]
    penalty: Any = 0.0
    rho = None
    if bal:
        if weight is not None:
            rho = cp.Variable(len(bal))
            cons.append(cp.abs(lam[bal] + rho) <= eps)
            penalty = weight * (cp.sum_squares(rho) if quad else cp.norm1(rho))
        else:
            cons.append(cp.abs(lam[bal]) <= eps)
    if crit.is_minmax:
        beta = cp.Variable()
        pos = norm[k] > 0
        if np.any(pos):
            f = cp.multiply(problem.f_ce[k][pos] / norm[k][pos], a[np.flatnonzero(pos)])
            cons.append(f + problem.f_pe[k][pos] / norm[k][pos] <= beta)
        obj = beta
    elif crit.p == 1.0:
        obj = cp.sum(a)
    elif crit.p == 2.0:
        obj = cp.sum_squares(a)
    else:
        obj = cp.sum(cp.power(a, crit.p))
    prob = cp.Problem(cp.Minimize(obj + penalty), cons)
    opts = {**_CVXPY_DEFAULTS.get(solver, {}), **settings}
    try:
        with warnings.catch_warnings():  # the status says it; no extra cvxpy warning per frame
            warnings.filterwarnings("ignore", message="Solution may be inaccurate")
            warnings.filterwarnings("ignore", category=RuntimeWarning, module="cvxpy")
            prob.solve(solver=solver, **opts)
        raw = str(prob.status)
    except cp.error.SolverError as exc:
        raw = f"solver_error ({exc})"
    except TypeError as exc:
        raise SolverError(f"invalid {solver} settings {dict(settings)!r}: {exc}") from exc
    status = normalize_status("cvxpy", raw)
    if status not in ("optimal", "optimal_inaccurate") or a.value is None:
        return ("solver_error" if status in ("optimal", "optimal_inaccurate") else status,
                raw, None, None, None)
    r = None if rho is None else np.asarray(rho.value, dtype=float)
    return status, raw, np.asarray(a.value, float), np.asarray(lam.value, float), r


def _solve_dpp(problem: AllocationProblem, frames: np.ndarray, lam0: np.ndarray, B: np.ndarray,
               crit: Criterion, norm: np.ndarray, eps: float, weight: float | None,
               solver: str, settings: Mapping[str, Any], act: np.ndarray, lam: np.ndarray,
               res: np.ndarray, status: np.ndarray, raw: np.ndarray, seconds: np.ndarray,
               quad: bool = False, tie_break: bool = True) -> None:
    """The cvxpy baseline on the reduced frames: one DPP problem compiled once, re-solved per
    frame (:mod:`musclealloc.allocation.cvxpy_dpp`; min/max without reserves with its
    ``tie_break`` stage, a second DPP problem); results written in place."""
    from musclealloc.allocation.cvxpy_dpp import DppAllocation

    red = _separable(lam0, B, problem.balanced_index(), eps, _Columns.of(problem, quad))
    alpha, pi = _minmax_coefficients(problem.f_ce, problem.f_pe, norm)
    t0 = _time.perf_counter()
    dpp = DppAllocation(problem.n_m, problem.n_balanced, p=crit.p, minmax=crit.is_minmax,
                        reserve_weight=weight, a_min=problem.a_min, a_max=problem.a_max,
                        weights=problem.weights, reserve_quadratic=quad)
    build = (_time.perf_counter() - t0) / len(frames)
    opts = {**_CVXPY_DEFAULTS.get(solver, {}), **settings}
    for k in frames:
        t0 = _time.perf_counter()
        try:
            rs, a_k, r_k = dpp.solve(red.B[k], red.lo[k], red.hi[k], solver=solver,
                                     settings=opts, alpha=alpha[k], pi=pi[k],
                                     tie_break=tie_break)
        except TypeError as exc:
            raise SolverError(f"invalid {solver} settings {dict(settings)!r}: {exc}") from exc
        seconds[k] = _time.perf_counter() - t0 + build
        st = normalize_status("cvxpy", rs)
        raw[k] = f"cvxpy DPP: {rs}" + (" (tie-break stage)" if dpp.tie_broken else "")
        if st in _SOLVED_STATUSES and a_k is None:
            st = "solver_error"
        status[k] = st
        if a_k is not None and st in _SOLVED_STATUSES:
            act[k] = a_k
            lam[k] = lam0[k] + B[k] @ a_k
            if r_k is not None:
                res[k] = r_k


# ---------------------------------------------------------------------------------------------
# Public entry point
# ---------------------------------------------------------------------------------------------
def _check_epsilon(epsilon: float) -> float:
    try:
        eps = float(epsilon)
    except (TypeError, ValueError) as exc:
        raise AllocationError(f"epsilon must be a number, got {epsilon!r}") from exc
    if not np.isfinite(eps) or eps < 0.0:
        raise AllocationError(f"epsilon must be finite and >= 0 (N·m), got {epsilon!r}")
    return eps


def _reserve_weight(reserves: float | bool | None) -> float | None:
    if reserves is None or reserves is False:
        return None
    if reserves is True:
        return DEFAULT_RESERVE_WEIGHT
    try:
        w = float(reserves)
    except (TypeError, ValueError) as exc:
        raise AllocationError(f"reserves must be None, True or a weight, got {reserves!r}") from exc
    if not np.isfinite(w) or w <= 0.0:
        raise AllocationError(f"reserve weight must be finite and > 0, got {reserves!r}")
    return w


def allocate(
    problem: AllocationProblem,
    *,
    criterion: str = "cubic",
    solver: str | None = None,
    epsilon: float = DEFAULT_EPSILON,
    normalization: str = "F0",
    p: float = 3.0,
    reserves: float | bool | None = None,
    solver_settings: Mapping[str, Any] | None = None,
    method: str = "auto",
    batch: bool = True,
    tie_break: bool = True,
    polish: bool = True,
    reserve_penalty: str = "L1",
) -> AllocationResult:
    """Solve the muscle force allocation of every frame of ``problem``.

    Args:
        problem: the per-frame data.
        criterion: ``cubic``, ``quadratic``, ``polynomial`` or ``minmax``.
        solver: a registered solver name; None picks the default: NATIVE for p > 1 and
            min/max, the first installed LP solver (HIGHS) for p = 1.
        epsilon: bound on the balanced multipliers ``|λ*| <= ε`` (N·m); small, so the joint
            contribution is negligible.
        normalization: ``F0`` or ``strength`` (``minmax`` only).
        p: exponent of ``polynomial`` (``p >= 1``).
        reserves: None/False for none; True for reserves with :data:`DEFAULT_RESERVE_WEIGHT`;
            or the penalty weight (per N·m of reserve, L1; per (N·m)², quadratic).
        reserve_penalty: ``"L1"`` (``w Σ|ρ|``: the reserve is used only where the muscles
            cannot balance a joint) or ``"quadratic"`` (``w Σρ²``: as OpenSim's reserve
            actuators, a share everywhere; not with ``minmax``).
        solver_settings: backend settings passed through (see
        :mod:`musclealloc.allocation.solvers`).
        method: ``auto``, ``reduced``, ``full`` or ``cvxpy`` (see the module docstring).
        batch: stack the frames into one block-diagonal problem (True) or solve them one by one.
        tie_break: ``minmax`` only (without reserves): the min/max LP is degenerate (muscles
            below the maximum relative load may take any value, so solvers return different
            vertices); with ``True`` a second stage returns, among the solutions that reach the
            min/max optimum β* (the exact β* natively and after ``polish``; without polish,
            the solver's β* to 1e-9 relative), the one with the least Σ a² — unique, and the
            same for every solver. The reported objective stays β*. The native solver always
            does it.
        polish: re-solve the frames another solver solved (reduced formulation, no
            ``optimal_inaccurate`` left) natively from its answer and keep the exact optimum
            when its objective agrees with the solver's (``raw_status`` says ``polished``), so
            every solver returns the same activations; for min/max β* is polished (one balanced
            row) and the tie-break is solved natively. A frame whose polish fails keeps the
            solver's answer and says so.

    Returns:
        The per-frame results; failed frames have NaNs and their status.

    Raises:
        AllocationError: invalid criterion/settings, or ``method='reduced'`` with non-square Φ_q.
        SolverError: unknown or missing solver, or a solver that cannot take the criterion.
    """
    t_start = _time.perf_counter()
    if not isinstance(problem, AllocationProblem):
        raise AllocationError(
            f"problem must be an AllocationProblem, got {type(problem).__name__}"
        )
    for flag, value in (("batch", batch), ("tie_break", tie_break), ("polish", polish)):
        if not isinstance(value, bool | np.bool_):  # ("no" had counted as true)
            raise AllocationError(f"{flag} must be True or False, got {value!r}")
    crit = make_criterion(criterion, p=p, normalization=normalization)
    eps = _check_epsilon(epsilon)
    weight = _reserve_weight(reserves)
    meth = str(method).strip().lower()
    if meth not in METHODS:
        raise AllocationError(f"unknown method {method!r}; valid methods: {', '.join(METHODS)}")
    pclass = crit.problem_class
    if solver is None:  # NATIVE, except for p = 1 (a plain LP)
        solver_name = default_solver(pclass, structured=crit.is_minmax or crit.p > 1.0)
        info = get_solver(solver_name)
    else:
        info = check_criterion(solver, crit)  # (NATIVE: p > 1 or min/max)
        solver_name = info.name
    if solver_settings is not None and not isinstance(solver_settings, Mapping):
        raise SolverError(f"solver_settings must be a mapping {{setting: value}}, got "
                          f"{type(solver_settings).__name__} {solver_settings!r}")
    settings = dict(solver_settings or {})
    native = info.structured
    if native and settings:
        raise SolverError(
            f"solver {solver_name} takes no settings (got {', '.join(map(repr, settings))}): "
            "its tolerances are fixed (docs/allocation.md); settings are for "
            + ", ".join(n for n in available_solvers() if n != solver_name))
    if solver_name.startswith("cvxpy:"):
        meth = "cvxpy"
    if native and meth == "cvxpy":
        if solver is not None:
            raise SolverError(f"method 'cvxpy' needs a cvxpy solver, not {solver_name}")
        solver_name, native = default_solver(pclass, structured=False), False
    polish = polish and not native and (crit.is_minmax or crit.p > 1.0)
    # the normalisation forces (min/max); unused by the other criteria: F0 broadcast over the
    # frames, not copied
    norm = (normalization_forces(crit, f0=problem.f0, f_ce=problem.f_ce, f_pe=problem.f_pe)
            if crit.is_minmax else _over_frames(problem.f0, problem.n_frames))
    penalty = str(reserve_penalty).strip().lower()
    if penalty not in ("l1", "quadratic"):
        raise AllocationError(f"unknown reserve_penalty {reserve_penalty!r}; valid: L1, quadratic")
    quad = penalty == "quadratic" and weight is not None
    if quad and crit.is_minmax:
        raise AllocationError("reserve_penalty 'quadratic' is not available with the min/max "
                              "criterion (use L1)")
    cols = _Columns.of(problem, quad)
    signed = cols.signed
    if signed:
        check_signed_columns(crit, _names_of(problem, cols.a_min < 0.0))
    if signed and crit.problem_class == "POW" and not native and meth != "cvxpy":
        raise SolverError(
            f"{solver_name} takes Σ|a|^p with p != 2 only for activations >= 0 (columns "
            f"{_names_of(problem, cols.a_min < 0.0)} may be negative); use NATIVE")

    if native and weight is None and meth in ("auto", "reduced") and problem.is_square:
        done = _allocate_native(problem, crit, solver_name, meth, t_start, cols=cols, norm=norm,
                                eps=eps, signed=signed)
        if done is not None:
            return done

    n_f, n_m, n_c, n_b = problem.n_frames, problem.n_m, problem.n_c, problem.n_balanced
    act = np.full((n_f, n_m), np.nan)
    lam = np.full((n_f, n_c), np.nan)
    res = np.full((n_f, n_b), np.nan) if weight is not None else np.zeros((n_f, n_b))
    status = np.array(["solver_error"] * n_f, dtype=object)
    raw = np.array([""] * n_f, dtype=object)
    form_used = np.array([meth] * n_f, dtype=object)
    seconds = np.zeros(n_f)
    cert = Certificate.empty(n_f, n_b)

    if meth == "cvxpy":
        cv_solver = solver_name.split(":", 1)[1] if ":" in solver_name else solver_name
        ok_red = np.zeros(n_f, dtype=bool)
        if problem.is_square:
            t0 = _time.perf_counter()
            lam0, B, ok_red = reduce_multipliers(problem)
            t_red = (_time.perf_counter() - t0) / n_f
        if ok_red.any():
            _solve_dpp(problem, np.flatnonzero(ok_red), lam0, B, crit, norm, eps, weight,
                       cv_solver, settings, act, lam, res, status, raw, seconds, quad,
                       tie_break=tie_break)
            seconds[ok_red] += t_red
        for k in np.flatnonzero(~ok_red):  # no elimination: the full problem, built per frame
            t0 = _time.perf_counter()
            st, rs, a_k, l_k, r_k = _solve_cvxpy_frame(
                problem, k, crit, norm, eps, weight, cv_solver, settings, quad
            )
            seconds[k] = _time.perf_counter() - t0
            status[k], raw[k] = st, rs
            if a_k is not None:
                act[k], lam[k] = a_k, l_k
                if r_k is not None:
                    res[k] = r_k
    else:
        reduced = np.zeros(n_f, dtype=bool)
        lam0 = B = None
        t_red = 0.0
        if meth in ("auto", "reduced"):
            if problem.is_square:
                t0 = _time.perf_counter()
                lam0, B, reduced = reduce_multipliers(problem)
                t_red = _time.perf_counter() - t0
            elif meth == "reduced":
                reduce_multipliers(problem)  # raises the shape error
        groups: list[tuple[str, np.ndarray]] = []
        if reduced.any():
            groups.append(("reduced", np.flatnonzero(reduced)))
        if (~reduced).any():
            groups.append(("full", np.flatnonzero(~reduced)))
        for name, frames in groups:
            t0 = _time.perf_counter()
            # the group's rows: a view when the group is every frame (no copies)
            sel = slice(None) if len(frames) == n_f else frames
            use_native = native and name == "reduced"
            blocks = None
            if name == "reduced":
                sep = _separable(lam0[sel], B[sel], problem.balanced_index(), eps, cols,
                                 finite=True)
                if not use_native or (crit.is_minmax and weight is not None):
                    blocks = _reduced_blocks(
                        lam0[sel], B[sel], problem.balanced, problem.f_ce[sel],
                        problem.f_pe[sel], crit, norm[sel], eps, weight, cols,
                    )
            else:
                blocks = _full_blocks(problem, frames, crit, norm, eps, weight, cols)
            t_build = _time.perf_counter() - t0
            if name == "reduced":
                t_build += t_red * len(frames) / n_f
            group_solver = solver_name
            if native and name == "full":
                group_solver = default_solver(pclass, structured=False)
            if use_native and not crit.is_minmax:
                out = _GroupOutcome(
                    z=np.zeros((len(frames), 0)), status=np.zeros(len(frames), dtype=object),
                    raw=np.zeros(len(frames), dtype=object),
                    seconds=np.full(len(frames), t_build / len(frames)))
                a_g, rho_g = _native_separable(sep, crit, weight, out, cert, frames)
                fail = np.flatnonzero(out.status == "solver_error")
                if fail.size:  # e.g. a degenerate dual (dependent balanced rows): a conic solver
                    t1 = _time.perf_counter()
                    sub = frames[fail]
                    fb_solver = default_solver(pclass, structured=False)
                    fb_blocks = _reduced_blocks(
                        lam0[sub], B[sub], problem.balanced, problem.f_ce[sub],
                        problem.f_pe[sub], crit, norm[sub], eps, weight, cols)
                    fb = _solve_group(fb_blocks, len(sub), fb_solver, {}, batch, 0.0,
                                      max(eps, 1e-6) if weight is not None else None)
                    lay = fb_blocks.layout
                    a_g[fail] = fb.z[:, lay.a0:lay.a0 + n_m]
                    if weight is not None:
                        rho_g[fail] = (fb.z[:, lay.rp0:lay.rp0 + n_b]
                                       - fb.z[:, lay.rm0:lay.rm0 + n_b])
                    out.status[fail] = fb.status
                    out.raw[fail] = [f"native not converged or not certified (a degenerate "
                                     f"dual, or a band missed); fallback {fb_solver}: {r}"
                                     for r in fb.raw]
                    # (the native attempt's certificate is not the fallback answer's)
                    cert.put(sub, Certificate.empty(len(sub), n_b))
                    # the fallback's answer polished, as that solver's own is: unpolished, an
                    # interior-point answer 0.9 % above the optimum had passed as optimal (p = 10)
                    fb_out = _GroupOutcome(z=np.zeros((len(sub), 0)), status=out.status[fail],
                                           raw=out.raw[fail], seconds=np.zeros(len(sub)))
                    a_g[fail], rho_g[fail] = _polish_separable(
                        _Reduced(B=sep.B[fail], lo=sep.lo[fail], hi=sep.hi[fail],
                                 cols=sep.cols, finite=sep.finite),
                        crit, weight, a_g[fail], rho_g[fail], fb_out, cert, sub)
                    out.status[fail], out.raw[fail] = fb_out.status, fb_out.raw
                    _name_shortfalls(sep, out, cert, frames)  # (the fallback's infeasible ones)
                    out.seconds[fail] += (_time.perf_counter() - t1) / len(sub)
            else:
                lp_solver = group_solver
                native_only = use_native and crit.is_minmax and blocks is None
                if use_native and not native_only:  # min/max LP stage with reserves
                    lp_solver = default_solver("LP", structured=False)
                if native_only:
                    out = _GroupOutcome(
                        z=np.zeros((len(frames), 0)),
                        status=np.zeros(len(frames), dtype=object),
                        raw=np.zeros(len(frames), dtype=object),
                        seconds=np.full(len(frames), t_build / len(frames)))
                    beta = a_lp = None
                else:
                    lp_settings = settings if lp_solver == solver_name else {}
                    if (name == "reduced" and crit.is_minmax and weight is None
                            and (use_native or (tie_break and polish))):
                        lp_settings = _polished_lp_settings(lp_solver, lp_settings,
                                                            blocks.layout.nv)
                    out = _solve_group(blocks, len(frames), lp_solver, lp_settings, batch,
                                       t_build, max(eps, 1e-6) if weight is not None else None)
                    if use_native:  # (NATIVE asked for: say who solved it)
                        out.raw[:] = [f"native min/max with reserves: the LP solved by "
                                      f"{lp_solver} ({r}); no native certificate"
                                      for r in out.raw]
                    elif crit.is_minmax and weight is not None and polish:  # (said: no exact
                        # β* or tie-break with reserves; the solver's answer to its accuracy)
                        out.raw[:] = [f"{r} (min/max with reserves: not polished)"
                                      for r in out.raw]
                    lay = blocks.layout
                    beta = out.z[:, lay.beta0] if crit.is_minmax else None
                    a_lp = out.z[:, lay.a0:lay.a0 + n_m]
                if (name == "reduced" and crit.is_minmax and weight is None
                        and (use_native or (tie_break and polish))):
                    t1 = _time.perf_counter()
                    # another solver's LP answer is polished natively (exact β*, tie-break);
                    # the frames the polish cannot certify get the solver's own LP + QP
                    # tie-break below (``fail``)
                    a_g, rho_g, fail = _native_minmax(
                        sep, problem.f_ce[sel], problem.f_pe[sel], norm[sel], beta,
                        a_lp, out, cert, frames)
                    out.seconds += (_time.perf_counter() - t1) / len(frames)
                    if fail.size and native_only:
                        try:  # the LP fallback needs an installed LP solver (HiGHS, ...)
                            lp_solver = default_solver("LP", structured=False)
                        except SolverError as exc:
                            a_g[fail] = np.nan
                            out.status[fail] = "solver_error"
                            out.raw[fail] = [f"native min/max not certified; no fallback: "
                                             f"{exc}"] * fail.size
                            fail = fail[:0]
                    if fail.size:  # not certified natively: HiGHS LP + QP tie-break
                        t1 = _time.perf_counter()
                        sub = frames[fail]
                        fb_blocks = _reduced_blocks(
                            lam0[sub], B[sub], problem.balanced, problem.f_ce[sub],
                            problem.f_pe[sub], crit, norm[sub], eps, None, cols)
                        fb = _solve_group(fb_blocks, len(sub), lp_solver, {}, batch, 0.0, None)
                        _tie_break(fb_blocks, fb, lp_solver, {}, batch)
                        lay = fb_blocks.layout
                        a_fb = _polish_tie_break(sep, fail, problem.f_ce[sub], problem.f_pe[sub],
                                                 norm[sub], fb)
                        a_g[fail] = a_fb
                        out.status[fail] = fb.status
                        if not native_only:  # the solver's own answer, which the exact solve
                            # could not confirm: not certified optimal (as for the separable)
                            out.status[fail] = np.where(out.status[fail] == "optimal",
                                                        "optimal_inaccurate", out.status[fail])
                        why = ("native min/max not certified; fallback" if native_only else
                               "polish failed; the solver's own LP + tie-break,")
                        out.raw[fail] = [f"{why} {lp_solver}: {r}" for r in fb.raw]
                        sub_cert = Certificate.empty(len(sub), n_b)
                        sub_cert.primal[:] = fb.z[:, lay.beta0]
                        cert.put(sub, sub_cert)
                        _name_shortfalls(sep, out, cert, frames)
                        out.seconds[fail] += (_time.perf_counter() - t1) / len(sub)
                else:
                    if crit.is_minmax and tie_break and weight is None:
                        _tie_break(blocks, out, group_solver, settings, batch)
                    lay = blocks.layout
                    a_g = out.z[:, lay.a0:lay.a0 + n_m]
                    rho_g = (out.z[:, lay.rp0:lay.rp0 + n_b] - out.z[:, lay.rm0:lay.rm0 + n_b]
                             if weight is not None else np.zeros((len(frames), n_b)))
                    if name == "reduced" and not crit.is_minmax and polish:
                        t1 = _time.perf_counter()
                        a_g, rho_g = _polish_separable(sep, crit, weight, a_g, rho_g, out,
                                                       cert, frames)
                        if weight is not None:
                            a_g, rho_g = _solve_with_reserves(sep, crit, weight, a_g, rho_g, out,
                                                              cert, frames)
                        out.seconds += (_time.perf_counter() - t1) / len(frames)
                    if name == "reduced" and not crit.is_minmax and weight is None:
                        _name_shortfalls(sep, out, cert, frames)
                if native and name == "full":
                    out.raw[:] = [f"{r} (full formulation: solved by {group_solver}; NATIVE "
                                  "takes the reduced formulation)" for r in out.raw]
                elif polish and name == "full":  # (said: its answer is the solver's, to the
                    # solver's accuracy, not the exact one of the polished frames)
                    out.raw[:] = [f"{r} (full formulation: not polished)" for r in out.raw]
            t0 = _time.perf_counter()
            act[sel] = a_g
            if name == "reduced":
                lam[sel] = lam0[sel] + np.matmul(B[sel], a_g[:, :, None])[:, :, 0]
            else:
                lam[sel] = out.z[:, :n_c]
            if weight is not None:
                res[sel] = rho_g
            status[sel] = out.status
            raw[sel] = out.raw
            form_used[sel] = name
            seconds[sel] = out.seconds + (_time.perf_counter() - t0) / len(frames)

    return _finish(problem, crit, solver_name, meth, t_start, act=act, lam=lam, res=res,
                   status=status, raw=raw, form_used=form_used, seconds=seconds, cert=cert,
                   cols=cols, norm=norm, eps=eps, weight=weight, quad=quad, signed=signed,
                   shared=not (meth == "cvxpy" or (not batch and not native and not polish)))


def _allocate_native(problem: AllocationProblem, crit: Criterion, solver_name: str, meth: str,
                     t_start: float, *, cols: _Columns, norm: np.ndarray, eps: float,
                     signed: bool) -> AllocationResult | None:
    """:func:`allocate` for NATIVE without reserves when every frame's multipliers are
    eliminated: the group's solve (:func:`_native_separable`, :func:`_native_minmax`) without
    the general path's group bookkeeping (the same numbers). None when a frame needs the
    general path: a singular Φ_q (the full formulation) or a frame the native solver leaves
    unconverged or uncertified (the conic or LP fallback)."""
    t0 = _time.perf_counter()
    lam0, B, ok = reduce_multipliers(problem)
    if not ok.all():
        return None
    n_f = problem.n_frames
    sep = _separable(lam0, B, problem.balanced_index(), eps, cols, finite=True)
    if crit.is_minmax:
        out = _GroupOutcome(z=np.zeros((n_f, 0)), status=np.empty(n_f, dtype=object),
                            raw=np.empty(n_f, dtype=object), seconds=np.zeros(n_f))
        cert = Certificate.empty(n_f, problem.n_balanced)
        a, _, fail = _native_minmax(sep, problem.f_ce, problem.f_pe, norm, None, None, out,
                                    cert, np.arange(n_f))
        if fail.size:
            return None
        status, raw = out.status, out.raw
    else:  # (the group's solve of _native_separable, its outcome taken as it is)
        o = solve_separable(sep.separable(slice(None), p=crit.p))
        status = o.status
        if "solver_error" in status.tolist():
            return None
        a, cert = o.a, o.certificate
        raw = _native_raw(status, o.iterations, sep.B.shape[1], crit.describe())
    lam = lam0 + np.matmul(B, a[:, :, None])[:, :, 0]
    seconds = np.full(n_f, (_time.perf_counter() - t0) / n_f)  # (a share: one solve for all)
    # the separable criterion's value is the certificate's primal (Σ w|a|^p without reserves:
    # the same numbers as Criterion.value)
    objective = None if crit.is_minmax else cert.primal.copy()
    return _finish(problem, crit, solver_name, meth, t_start, act=a, lam=lam,
                   res=np.zeros((n_f, problem.n_balanced)), status=status, raw=raw,
                   form_used=["reduced"] * n_f, seconds=seconds, cert=cert, cols=cols,
                   norm=norm, eps=eps, weight=None, quad=False, signed=signed, shared=True,
                   objective=objective)


def _finish(problem: AllocationProblem, crit: Criterion, solver_name: str, meth: str,
            t_start: float, *, act: np.ndarray, lam: np.ndarray, res: np.ndarray,
            status: np.ndarray, raw: np.ndarray | list[str], form_used: np.ndarray | list[str],
            seconds: np.ndarray, cert: Certificate, cols: _Columns, norm: np.ndarray,
            eps: float, weight: float | None, quad: bool, signed: bool, shared: bool,
            objective: np.ndarray | None = None) -> AllocationResult:
    """The result of :func:`allocate` from the per-frame answers (frames first; ``status``,
    ``raw`` and ``form_used`` as texts per frame): failed frames NaN everywhere, the forces,
    the objective (``objective``: the criterion's value per frame when already known), the
    residuals of the equations of motion and of the bounds."""
    n_f, n_m, n_b = problem.n_frames, problem.n_m, problem.n_balanced
    bal = problem.balanced_index()
    # failed frames: NaN everywhere
    texts = status if isinstance(status, list) else status.tolist()
    status = _texts(texts)
    if texts and texts.count("optimal") == n_f:  # (the usual case: no arrays to compare)
        inaccurate = None
        any_failed = False
    else:
        inaccurate = status == "optimal_inaccurate"
        failed = ~((status == "optimal") | inaccurate)
        any_failed = bool(failed.any())
    if any_failed:
        act[failed] = np.nan
        lam[failed] = np.nan
        res[failed] = np.nan
    forces = act * problem.f_ce + problem.f_pe
    if any_failed:
        forces[failed] = np.nan
    if objective is None:
        objective = crit.value(act, forces, norm, weights=cols.weights)
    if crit.is_minmax and signed:  # the load of a column that pushes both ways is α|a| + π
        alpha_all, pi_all = _minmax_coefficients(problem.f_ce, problem.f_pe, norm)
        load = np.where(norm > 0.0, alpha_all * np.abs(act) + pi_all, 0.0)
        objective = load.max(axis=1) if n_m else objective
    eom = problem.eom_residual(lam, act)
    # (the largest violation first, then clipped at 0: one pass less over the muscles)
    viol_a = (np.maximum(cols.a_min - act, act - cols.a_max).max(axis=1)
              if n_m else np.zeros(n_f))
    if n_b:
        lam_b = lam[:, bal]
        if weight is not None:  # (without reserves res = 0)
            lam_b = lam_b + res
        viol_l = (np.abs(lam_b[:, 0]) - eps if n_b == 1 else  # (one row: no reduction)
                  (np.abs(lam_b) - eps).max(axis=1))
    else:
        viol_l = np.zeros(n_f)
    violation = np.maximum(np.maximum(viol_a, viol_l), 0.0)
    if any_failed:
        objective[failed] = np.nan
        violation[failed] = np.nan
        eom[failed] = np.nan

    n_inacc = 0 if inaccurate is None else int(np.count_nonzero(inaccurate))
    if n_inacc:
        warnings.warn(
            f"{solver_name}: {n_inacc} of {n_f} frames solved inaccurately "
            "(status 'optimal_inaccurate')",
            InaccurateSolutionWarning,
            stacklevel=3,  # (the caller of allocate)
        )
    total = _time.perf_counter() - t_start
    return AllocationResult(
        criterion=crit.name if crit.name != "polynomial" else f"polynomial(p={crit.p:g})",
        solver=solver_name,
        method=meth,
        status=status,
        raw_status=_texts(raw),
        formulation=_texts(form_used),
        objective=objective,
        activations=act,
        forces=forces,
        lambdas=lam,
        reserves=res,
        eom_residual=eom,
        bound_violation=violation,
        solve_time=seconds,
        solve_time_shared=shared,
        total_time=total,
        epsilon=eps,
        reserve_weight=weight,
        muscle_names=_names(problem.muscle_names),
        multiplier_names=_names(problem.multiplier_names),
        balanced_names=_names(problem.balanced_names),
        time=None if problem.time is None else problem.time.copy(),
        certificate=cert,
        extra={"reserve_penalty": ("quadratic" if quad else "L1") if weight is not None
               else None,
               "normalization": crit.normalization if crit.is_minmax else None,
               "p": crit.p if not crit.is_minmax else None},
    )


def _texts(values: np.ndarray | list[str]) -> np.ndarray:
    """An object array (or a list) of texts as a numpy ``str`` array (``astype(str)``'s values
    and width); one text filled in when every entry is the same (the usual case: twice as
    fast)."""
    vals = values if isinstance(values, list) else values.tolist()
    if vals and vals.count(vals[0]) == len(vals) and isinstance(vals[0], str):
        out = np.empty(len(vals), dtype=f"<U{max(len(vals[0]), 1)}")
        out[:] = vals[0]
        return out
    return np.array(vals, dtype=object).astype(str)


def check_signed_columns(crit: Criterion, negative: str) -> None:
    """Σa (p = 1) takes no column that may be negative (``negative``: their names, "" for
    none): it is Σ|a| only for a >= 0. What :func:`allocate` refuses, for a caller to refuse
    before it allocates anything (an OpenSim static optimisation's signed reserves).

    Raises:
        AllocationError: naming the criterion and the columns.
    """
    if negative and crit.p == 1.0 and not crit.is_minmax:
        raise AllocationError(f"criterion {crit.describe()} needs activation_min >= 0 (columns "
                              f"{negative} may be negative)")


def _names_of(problem: AllocationProblem, mask: np.ndarray) -> str:
    names = problem.muscle_names or [f"#{j}" for j in range(problem.n_m)]
    return ", ".join(n for n, m in zip(names, mask, strict=True) if m)


def _names(names: Sequence[str] | None) -> tuple[str, ...] | None:
    return None if names is None else tuple(names)
