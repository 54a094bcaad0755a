"""The native min/max allocation: exact, batched over frames, with a per-frame certificate.

After the multipliers are eliminated, each frame's min/max problem is, in the activations
``a: (n,)`` and the bound β on the muscles' relative loads::

    min β  s.t.  α_i a_i + π_i <= β  (α|a_i| for a column with lb < 0),
                 lo_j <= (B a)_j <= hi_j,  lb_i <= a_i <= ub_i

(``α = f_ce/N``, ``π = f_pe/N``), then the least ``Σ a²`` among the solutions with ``β <= β*``
(the tie-break that makes the answer unique). Arrays are frames first: ``B: (n_f, m, n)``,
``lo, hi: (n_f, m)``, ``alpha, pi, lb, ub: (n_f, n)``.

**Method.** With one balanced row (``m = 1``) the largest moment the box ``{a : α a + π <= β}``
can make is piecewise linear in β, so β* follows exactly by sort + prefix sums
(:func:`minmax_beta`), and the tie-break is the separable solver's one-row closed form
(:mod:`musclealloc.allocation.native`, p = 2, w = 1) on the box of β*. For ``m > 1`` an
interior-point method on the LP with its bands finds the optimal partition, from which the dual
direction, β* and the tie-break on the optimal face follow exactly (:func:`solve_minmax`); an
exact dual active-set method (Goldfarb–Idnani) settles the faces the dual Newton cannot. A frame
is certified (status ``optimal``) when its relative gap and band residual are below
:data:`MINMAX_CERT_RTOL`; otherwise it is ``solver_error`` and the caller falls back to an LP
solver. The certificate is :class:`~musclealloc.allocation.native.Certificate`.

Iteration caps: :data:`MINMAX_IPM_ITER` interior-point iterations; no frame can hang.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from musclealloc.allocation.native import (
    CAPACITY_RTOL,
    Certificate,
    NativeOutcome,
    SeparableProblem,
    _act_only,
    _ba,
    _bty,
    _ell,
    _gather,
    _pick,
    _row_extremes,
    _rows,
    _shaped,
    _single_row_root,
    certify_separable,
    certify_shortfall,
    moment_scale,
    relative_gap,
    solve_separable,
)
from musclealloc.exceptions import AllocationError

__all__ = [
    "MINMAX_CERT_RTOL",
    "MINMAX_IPM_ITER",
    "MINMAX_IPM_TOL",
    "TIE_BREAK_ATOL",
    "TIE_BREAK_RTOL",
    "MinMaxProblem",
    "minmax_beta",
    "minmax_dual_value",
    "minmax_row_beta",
    "solve_minmax",
]

#: With m > 1 balanced rows the min/max tie-break admits β <= β* (1 + rtol) + atol (with one
#: row it takes β* itself).
TIE_BREAK_RTOL: float = 1e-9
TIE_BREAK_ATOL: float = 1e-9


# ---------------------------------------------------------------------------------------------
# min/max
# ---------------------------------------------------------------------------------------------
def minmax_beta(B: np.ndarray, lo: np.ndarray, hi: np.ndarray, alpha: np.ndarray,
                pi: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """β* of the min/max LP with one balanced row, exactly (sort + prefix sums).

    ``min β s.t. α_i a_i + π_i <= β, 0 <= a <= 1, lo <= Σ B_i a_i <= hi`` for ``B: (n_f, n)``,
    ``lo, hi: (n_f,)``, ``α = f_ce/N >= 0``, ``π = f_pe/N >= 0`` (``(n_f, n)``). Muscles with
    ``α = 0`` cannot be activated. With ``u_i(β) = clip((β − π_i)/α_i, 0, 1)`` the largest moment
    in the needed direction, ``Σ σB_i u_i(β)``, is piecewise linear and non-decreasing in β.

    Args:
        B: ``(n_f, n)`` the balanced row, N·m per unit activation.
        lo: ``(n_f,)`` lower side of the band, N·m.
        hi: ``(n_f,)`` upper side, N·m.
        alpha: ``(n_f, n)`` ``α = f_ce/N`` (dimensionless, >= 0).
        pi: ``(n_f, n)`` ``π = f_pe/N`` (dimensionless, >= 0).

    Returns:
        ``beta: (n_f,)`` (NaN where infeasible), ``y: (n_f,)`` the band multiplier and
        ``mu_sum_check: (n_f,)`` the LP dual objective (equal to β* at the optimum).
    """
    n_f, n = B.shape
    sigma = np.where(lo > 0, 1.0, np.where(hi < 0, -1.0, 0.0))
    need = np.where(sigma > 0, lo, np.where(sigma < 0, -hi, 0.0))
    sb = sigma[:, None] * B
    can = (sb > 0) & (alpha > 0)
    beta0 = pi.max(axis=1) if n else np.zeros(n_f)
    # events in β: muscle starts at β = π_i (slope sb/α), stops at β = π_i + α_i
    slope = np.where(can, sb / np.where(can, alpha, 1.0), 0.0)
    ev_b = np.concatenate([np.where(can, pi, np.inf), np.where(can, pi + alpha, np.inf)], axis=1)
    ev_ds = np.concatenate([slope, -slope], axis=1)
    order = np.argsort(ev_b, axis=1, kind="stable")
    bs = _gather(ev_b, order)
    k_after = np.cumsum(_gather(ev_ds, order), axis=1)
    # value at each event, the integral of the slope: v_k = v_{k-1} + k_{k-1} (b_k - b_{k-1})
    bs_f = np.where(np.isfinite(bs), bs, np.nan)
    db = np.diff(bs_f, axis=1, prepend=bs_f[:, :1])
    k_before = np.concatenate([np.zeros((n_f, 1)), k_after[:, :-1]], axis=1)
    inc = np.where(np.isfinite(db), k_before * np.nan_to_num(db), 0.0)
    val = np.cumsum(inc, axis=1)
    val = np.where(np.isfinite(bs), val, np.inf)
    below = val < need[:, None]
    j = below.sum(axis=1) - 1
    jj = np.clip(j, 0, 2 * n - 1) if n else j
    cap = np.where(can, sb, 0.0).sum(axis=1)
    feasible = (need <= cap * (1.0 + CAPACITY_RTOL)) | (sigma == 0)
    if n:
        b_j = _pick(bs, jj)
        v_j = _pick(val, jj)
        k_j = _pick(k_after, jj)
        with np.errstate(divide="ignore", invalid="ignore"):
            beta_row = np.where(k_j > 0, b_j + (need - v_j) / np.where(k_j > 0, k_j, 1.0), b_j)
        beta_row = np.where(j >= 0, beta_row, -np.inf)
    else:
        beta_row = np.full(n_f, -np.inf)
        k_j = np.zeros(n_f)
    beta_row = np.where(sigma == 0, -np.inf, beta_row)
    beta = np.maximum(beta_row, beta0)
    # LP dual: y = σ / Σ_cap(σB/α) when the row binds, μ on the cap muscles; else μ on argmax π
    binds = beta_row >= beta0
    with np.errstate(divide="ignore", invalid="ignore"):
        ymag = np.where(binds & (k_j > 0), 1.0 / np.where(k_j > 0, k_j, 1.0), 0.0)
    y = sigma * ymag
    beta = np.where(feasible, beta, np.nan)
    y = np.where(feasible, y, np.nan)
    # dual objective D = Σ μ π + ℓ(y) + Σ min(0, μ α − c): evaluated from the numbers
    u = np.clip((beta[:, None] - pi) / np.where(alpha > 0, alpha, 1.0), 0.0, 1.0)
    cap_set = can & (u > 0) & (u < 1)
    c = y[:, None] * B
    mu = np.where(cap_set & binds[:, None], c / np.where(alpha > 0, alpha, 1.0), 0.0)
    arg = np.argmax(pi, axis=1) if n else np.zeros(n_f, dtype=int)
    mu_pass = np.zeros((n_f, n))
    if n:
        mu_pass[np.arange(n_f), arg] = 1.0
    mu = np.where(binds[:, None], mu, mu_pass)
    dual = ((mu * pi).sum(axis=1) + _ell(y, lo, hi)
            + np.minimum(0.0, mu * alpha - c).sum(axis=1))
    return beta, y, dual


# ---------------------------------------------------------------------------------------------
# min/max with any number of balanced rows and per-column bounds
# ---------------------------------------------------------------------------------------------
#: Interior-point iterations of the min/max LP before a frame is left to the fallback.
MINMAX_IPM_ITER: int = 80
#: Relative accuracy at which the interior-point iteration stops (then the exact stage runs).
MINMAX_IPM_TOL: float = 1e-13
#: A min/max frame is certified when its relative gap and relative band residual are below this.
MINMAX_CERT_RTOL: float = 1e-11


@dataclass
class MinMaxProblem:
    """The reduced min/max problem of a group of frames::

        min β   s.t.  α_i |a_i| + π_i <= β,   lo <= B a <= hi,   lb <= a <= ub

    then, among its solutions, the least Σ a² (the tie-break). ``B: (n_f, m, n)`` (N·m per unit
    activation), ``lo, hi: (n_f, m)`` (N·m), ``alpha, pi: (n_f, n)`` (``f_ce/N``, ``f_pe/N``,
    dimensionless, >= 0), ``lb, ub: (n_f, n)`` finite activation bounds (``lb < 0`` for an
    actuator that pushes both ways: its load is ``α|a|``).
    """

    B: np.ndarray
    lo: np.ndarray
    hi: np.ndarray
    alpha: np.ndarray
    pi: np.ndarray
    lb: np.ndarray
    ub: np.ndarray

    def __post_init__(self) -> None:
        self.B = np.asarray(self.B, dtype=float)
        n_f, m, n = self.B.shape
        self.lo = _shaped(self.lo, (n_f, m))
        self.hi = _shaped(self.hi, (n_f, m))
        for name in ("alpha", "pi", "lb", "ub"):
            setattr(self, name, _shaped(getattr(self, name), (n_f, n)))
        names = ("B", "lo", "hi", "alpha", "pi", "lb", "ub")
        # one pass over each array (the first row only of one broadcast over the frames); the
        # sum of the sums is finite iff every entry is (an overflow only sends it to the test
        # array by array)
        rows = [_rows(getattr(self, name)) for name in names]
        with np.errstate(over="ignore", invalid="ignore"):
            total = sum(float(np.add.reduce(x, axis=None)) for x in rows)
        if not np.isfinite(total):
            for name, x in zip(names, rows, strict=True):
                bad = ~np.isfinite(x)
                if bad.any():
                    k = int(np.argwhere(bad)[0][0])
                    raise AllocationError(f"native min/max: {name} is not finite in frame {k}")
        B, lo, hi, alpha, pi, lb, ub = rows
        if (alpha.size and alpha.min() < 0.0) or (pi.size and pi.min() < 0.0):
            raise AllocationError("native min/max: α = f_ce/N and π = f_pe/N must be >= 0")
        if np.any(ub < lb):
            raise AllocationError("native min/max: activation bounds need lb <= ub")
        if np.any(hi < lo):
            raise AllocationError("native min/max: band needs lo <= hi")

    @property
    def shape(self) -> tuple[int, int, int]:
        """``(n_f, m, n)``."""
        return self.B.shape  # type: ignore[return-value]

    @classmethod
    def trusted(cls, **arrays: np.ndarray) -> MinMaxProblem:
        """Built inside the solver from arrays already checked and of the right shapes: no
        validation."""
        obj = cls.__new__(cls)
        obj.__dict__.update(arrays)
        return obj

    def take(self, idx: np.ndarray) -> MinMaxProblem:
        """The frames ``idx``."""
        return MinMaxProblem.trusted(B=self.B[idx], lo=self.lo[idx], hi=self.hi[idx],
                                     alpha=self.alpha[idx], pi=self.pi[idx], lb=self.lb[idx],
                                     ub=self.ub[idx])

    def beta0(self) -> np.ndarray:
        """``(n_f,)`` the least β of any point of the box: ``max_i π_i + α_i dist(0, [lb, ub])``."""
        d = np.maximum(np.maximum(self.lb, -self.ub), 0.0)
        return (self.pi + self.alpha * d).max(axis=1) if self.shape[2] else np.zeros(self.shape[0])

    def box(self, beta: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``l(β), u(β)``: the bounds of the activations whose load is <= β, ``(n_f, n)``."""
        with np.errstate(divide="ignore", invalid="ignore"):
            r = np.where(self.alpha > 0.0,
                         (beta[:, None] - self.pi) / np.where(self.alpha > 0, self.alpha, 1.0),
                         np.inf)
        return np.maximum(self.lb, -r), np.minimum(self.ub, r)

    def load(self, a: np.ndarray) -> np.ndarray:
        """``(n_f,)`` ``max_i α_i |a_i| + π_i``."""
        if not self.shape[2]:
            return np.zeros(self.shape[0])
        return (self.alpha * np.abs(a) + self.pi).max(axis=1)


def _support_terms(prob: MinMaxProblem, c: np.ndarray, b0: np.ndarray
                   ) -> tuple[np.ndarray, ...]:
    """For ``c: (n_f, n)``: ``max_{a ∈ box(β)} cᵀa = Σ_i |c_i| min(U_i, (β − π_i)/α_i)`` with
    ``U_i = ub_i`` (c_i >= 0) or ``−lb_i`` (c_i < 0); the i-th term ramps with slope
    ``|c_i|/α_i`` until ``β_i = π_i + α_i U_i`` and is flat after (flat throughout for α_i = 0).
    Terms already saturated at ``b0: (n_f,)`` are flat. Returns ``|c|, U, slope, saturation
    β`` (−inf where flat from ``b0`` on)."""
    ac = np.abs(c)
    U = np.where(c >= 0.0, prob.ub, -prob.lb)
    sat = prob.pi + prob.alpha * U
    ramp = (prob.alpha > 0.0) & (ac > 0.0) & (sat > b0[:, None])  # saturated at β0: flat
    with np.errstate(divide="ignore", invalid="ignore"):
        slope = np.where(ramp, ac / np.where(ramp, prob.alpha, 1.0), 0.0)
    return ac, U, slope, np.where(ramp, sat, -np.inf)


def minmax_row_beta(prob: MinMaxProblem, c: np.ndarray, ell: np.ndarray,
                    b0: np.ndarray | None = None,
                    box0: tuple[np.ndarray, np.ndarray] | None = None
                    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The least β >= β0 with ``max_{a ∈ box(β)} cᵀa >= ell``, exactly (sort + prefix sums).

    ``f(β) = max_{box(β)} cᵀa`` is concave, piecewise linear and non-decreasing: on the segment
    between consecutive saturation points the ramping terms R give
    ``f(β) = Σ_{sat} |c|U + Σ_R |c_i| (β − π_i)/α_i``, so the root on its segment is
    ``β = (ell − Σ_sat |c|U + Σ_R |c|π/α) / Σ_R |c|/α``, evaluated from the sums themselves.

    Args:
        prob: the frames (their ``alpha``, ``pi``, ``lb``, ``ub``; of ``B`` only the shape).
        c: ``(n_f, n)`` the row's coefficients, N·m per unit activation.
        ell: ``(n_f,)`` the moment to reach, N·m.
        b0, box0: ``prob.beta0()`` and ``prob.box(b0)`` when already known.

    Returns:
        ``beta: (n_f,)`` (NaN where even ``f(∞) < ell``: infeasible), ``t: (n_f,)`` the LP
        multiplier of the constraint ``cᵀa >= ell`` (``1/Σ_R |c|/α``; 0 where β0 already
        reaches ``ell``) and ``feasible: (n_f,)``.
    """
    n_f, _, n = prob.shape
    b0 = prob.beta0() if b0 is None else b0
    ac, U, slope, sat = _support_terms(prob, c, b0)
    lo_b, hi_b = prob.box(b0) if box0 is None else box0
    f0 = np.where(c >= 0.0, c * hi_b, c * lo_b).sum(axis=1)
    b = np.maximum(sat, b0[:, None])
    # sorted by saturation, gathered through one flat index (row k's entries start at k·n)
    flat = np.argsort(b, axis=1, kind="stable") + (np.arange(n_f) * n)[:, None]
    bs = b.take(flat)
    fixed = (ac * U).take(flat)
    sl = slope.take(flat)
    off = np.where(slope > 0, slope * prob.pi, 0.0).take(flat)
    # with the first k sorted terms saturated: F_k (flat part), R_k (slope), O_k (offset)
    F = np.concatenate([np.zeros((n_f, 1)), np.cumsum(fixed, axis=1)], axis=1)
    R = np.concatenate([np.cumsum(sl[:, ::-1], axis=1)[:, ::-1], np.zeros((n_f, 1))], axis=1)
    O = np.concatenate([np.cumsum(off[:, ::-1], axis=1)[:, ::-1], np.zeros((n_f, 1))], axis=1)
    # value at breakpoint k (terms 0..k saturated): F_{k+1} + R_{k+1} b_k − O_{k+1}
    val = F[:, 1:] + R[:, 1:] * bs - O[:, 1:]
    reach = val >= ell[:, None]
    k = np.where(reach.any(axis=1), np.argmax(reach, axis=1), n)
    cap = F[:, n] if n else np.zeros(n_f)
    feasible = (f0 >= ell) | (cap >= ell - CAPACITY_RTOL * np.maximum(np.abs(ell), 1e-300))
    kk = np.minimum(k, n)
    Fk = _pick(F, kk)
    Rk = _pick(R, kk)
    Ok = _pick(O, kk)
    with np.errstate(divide="ignore", invalid="ignore"):
        beta = np.where(Rk > 0.0, (ell - Fk + Ok) / np.where(Rk > 0, Rk, 1.0), np.nan)
        t = np.where(Rk > 0.0, 1.0 / np.where(Rk > 0, Rk, 1.0), 0.0)
    # capacity met exactly (within rounding): the last breakpoint
    at_cap = (k == n) & feasible
    if n:
        beta = np.where(at_cap, bs[:, -1], beta)
    beta = np.where(f0 >= ell, b0, np.maximum(beta, b0))
    t = np.where(f0 >= ell, 0.0, t)
    beta = np.where(feasible, beta, np.nan)
    return beta, np.where(feasible, t, np.nan), feasible


def minmax_dual_value(prob: MinMaxProblem, y: np.ndarray) -> np.ndarray:
    """The LP dual function at ``y: (n_f, m)``, exactly: ``g(y) = ℓ(y) + min_{β >= β0} (β −
    max_{a ∈ box(β)} cᵀa)``, ``c = Bᵀy``. A lower bound on β* for every ``y`` (weak duality),
    equal to it at a dual optimum. The inner function is convex piecewise linear with slope
    ``1 − Σ_R |c_i|/α_i``; its minimum is at the first breakpoint where that slope turns >= 0.

    Args:
        prob: the frames.
        y: ``(n_f, m)`` row multipliers (per N·m).

    Returns:
        ``(n_f,)`` the dual value (dimensionless, as β).
    """
    n_f, _, n = prob.shape
    c = _bty(prob.B, y)
    b0 = prob.beta0()
    ac, U, slope, sat = _support_terms(prob, c, b0)
    b = np.maximum(sat, b0[:, None])
    order = np.argsort(b, axis=1, kind="stable")
    bs = _gather(b, order)
    sl = _gather(slope, order)
    R = np.concatenate([np.cumsum(sl[:, ::-1], axis=1)[:, ::-1], np.zeros((n_f, 1))], axis=1)
    # the minimiser: β0 if the slope there is >= 0, else the first breakpoint after which it is
    k = np.argmax(R[:, 1:] <= 1.0, axis=1) if n else np.zeros(n_f, dtype=int)
    bstar = np.where(R[:, 0] <= 1.0, b0, bs[np.arange(n_f), k] if n else b0)
    lo_b, hi_b = prob.box(bstar)
    f = np.where(c >= 0.0, c * hi_b, c * lo_b).sum(axis=1)
    return _ell(y, prob.lo, prob.hi).sum(axis=1) + bstar - f


def _minmax_ipm(prob: MinMaxProblem, max_iter: int = MINMAX_IPM_ITER,
                tol: float = MINMAX_IPM_TOL) -> dict[str, np.ndarray]:
    """See :func:`_minmax_ipm_run`; a frame whose iterate breaks down (overflow) is returned
    unconverged with a zero dual, which the exact stage then rejects."""
    with np.errstate(all="ignore"):
        out = _minmax_ipm_run(prob, max_iter, tol)
    bad = ~(np.isfinite(out["beta"]) & np.all(np.isfinite(out["y_s"]), axis=1))
    if bad.any():
        out["y_s"][bad] = 0.0
        out["converged"][bad] = False
    return out


def _minmax_ipm_run(prob: MinMaxProblem, max_iter: int, tol: float) -> dict[str, np.ndarray]:
    """The min/max LP by a Mehrotra predictor–corrector interior-point method vectorised over
    frames, in ``x = (β, a, r)`` with the band as a box on the row values: ``B a − r = 0``
    (multiplier ``y``), ``lo <= r <= hi`` (an equality row, ``lo = hi``, has no ``r``). The
    muscle constraints (box, load rows) and the two sides of each band get slacks ``s`` and
    multipliers ``λ``; with ``D = λ/s`` the Newton system is ``M Δx − AᵀΔy = f``, ``A Δx = e``,
    ``M = Gᵀ D G`` an arrowhead in ``(β, a)`` (β against each ``a_i``) plus a diagonal in ``r``,
    so one batched ``m × m`` solve of ``A M⁻¹ Aᵀ = B S⁻¹ Bᵀ + diag(1/D_r)`` gives ``Δy``; two
    steps of iterative refinement follow. Rows are scaled to unit moment scale.

    The band is thin (2ε, ~1e-6 of the moment scale): on the usual central path a row inside
    its band keeps a multiplier ``μ/ε``, far from its limit 0 at any reachable μ, and the
    partition could not be read from it. The path is therefore weighted
    (``s_k λ_k = σ μ w_k``, ``w = min(half band, 1)`` for the band sides, 1 for the muscles),
    which leads to the same optimum with such a row's multiplier ~ μ. Used only to find the
    partition; the answer is made exact afterwards. Returns the final iterate (``y_s`` in the
    scaled rows, ``y = y_s/rs``), the scaled rows ``Bs`` and ``rs``, convergence and
    iterations per frame."""
    n_f, m, n = prob.shape
    amax = np.maximum(np.maximum(np.abs(prob.lb), np.abs(prob.ub)), 1e-300).max(axis=1)
    rs = np.maximum(np.abs(prob.B).max(axis=2) * amax[:, None], 1e-300)
    Bs_all = prob.B / rs[:, :, None]
    Bs = Bs_all
    los, his = prob.lo / rs, prob.hi / rs
    lb, ub, al, pi = prob.lb, prob.ub, prob.alpha, prob.pi
    sg = (lb < 0.0).astype(float)  # the load row −α a − β <= −π exists for these columns
    bw = (his > los).astype(float)  # the band rows (an equality row has no r)
    hw = np.where(bw > 0, np.minimum(0.5 * (his - los), 1.0), 1.0)
    a = np.where(ub > lb, 0.5 * (lb + ub), lb)
    beta = (al * np.abs(a) + pi).max(axis=1) + 1.0 if n else np.ones(n_f)
    r = 0.5 * (los + his)
    y = np.zeros((n_f, m))
    # the constraints G x − h >= 0 stacked per frame: a − lb, ub − a, β − π − α a, β − π + α a
    # (n each), r − lo, hi − r (m each); W says which exist (the others are inert: s = λ = 1,
    # masked), cw is the central path's weight of each
    n2, n3, n4, nr = 2 * n, 3 * n, 4 * n, 4 * n + m
    ones = np.ones((n_f, n))
    W = np.concatenate([ones, ones, ones, sg, bw, bw], axis=1)
    cw = np.concatenate([ones, ones, ones, sg, hw * bw, hw * bw], axis=1)
    n_w = cw.sum(axis=1)
    on = W > 0

    def gx(beta: np.ndarray, a: np.ndarray, r: np.ndarray) -> np.ndarray:
        bp = beta[:, None] - pi
        return np.concatenate([a - lb, ub - a, bp - al * a, bp + al * a, r - los, his - r],
                              axis=1)

    def gdx(db: np.ndarray, da: np.ndarray, dr: np.ndarray) -> np.ndarray:
        ada = al * da
        return np.concatenate([da, -da, db[:, None] - ada, db[:, None] + ada, dr, -dr], axis=1)

    def gt(v: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``Gᵀv`` (β, a and r parts) of ``v`` stacked as the constraints (and masked)."""
        v2, v3 = v[:, n2:n3], v[:, n3:n4]
        return ((v2 + v3).sum(axis=1), v[:, :n] - v[:, n:n2] + al * (v3 - v2),
                v[:, n4:nr] - v[:, nr:])

    s = np.where(on, np.maximum(gx(beta, a, r), 1.0), 1.0)
    lam = np.ones_like(s)
    done = np.zeros(n_f, dtype=bool)

    def step_len(v: np.ndarray, dv: np.ndarray) -> np.ndarray:
        neg = (dv < 0.0) & on
        with np.errstate(divide="ignore", invalid="ignore"):
            rr = np.where(neg, v / np.where(neg, -dv, 1.0), np.inf)
        return np.minimum(rr.min(axis=1, initial=np.inf), 1.0)

    # the frames already converged are set aside (their iterate is final) once they are at
    # least half of those still iterated: the remaining iterations cost only the others
    n_all = n_f
    out = {"beta": beta.copy(), "a": a.copy(), "y_s": y.copy(), "r": r.copy(),
           "converged": np.zeros(n_all, dtype=bool),
           "iterations": np.full(n_all, max_iter, dtype=np.int64)}
    live = np.arange(n_all)
    iters = np.zeros(n_f, dtype=np.int64)
    n_stall = np.zeros(n_f, dtype=np.int64)
    recenter = np.zeros(n_f, dtype=bool)
    res_prev = np.full(n_f, np.inf)
    mu_prev = np.full(n_f, np.inf)
    prev = (beta, a, r, y, s, lam)

    def keep(sel: np.ndarray) -> None:
        """Store the frames not in ``sel`` (local) and go on with ``sel`` only."""
        nonlocal n_f, Bs, los, his, lb, ub, al, pi, bw, W, cw, on, n_w, done, beta, a, r, y
        nonlocal s, lam, live, iters, n_stall, recenter, res_prev, mu_prev, prev
        gone = np.setdiff1d(np.arange(n_f), sel)
        g_idx = live[gone]
        out["beta"][g_idx], out["a"][g_idx], out["y_s"][g_idx] = beta[gone], a[gone], y[gone]
        out["r"][g_idx] = r[gone]
        out["converged"][g_idx] = done[gone]
        out["iterations"][g_idx] = iters[gone]
        live = live[sel]
        n_f = len(sel)
        Bs, los, his, lb, ub, al, pi, bw, W, cw, on = (
            Bs[sel], los[sel], his[sel], lb[sel], ub[sel], al[sel], pi[sel], bw[sel], W[sel],
            cw[sel], on[sel])
        n_w, done, iters, n_stall, recenter = (n_w[sel], done[sel], iters[sel], n_stall[sel],
                                                recenter[sel])
        res_prev, mu_prev = res_prev[sel], mu_prev[sel]
        prev = tuple(pk[sel] for pk in prev)
        beta, a, r, y, s, lam = beta[sel], a[sel], r[sel], y[sel], s[sel], lam[sel]

    eye = np.eye(m)[None]

    def factor(D: np.ndarray) -> tuple[np.ndarray, ...]:
        """The Newton matrix of ``D = λ/s``: ``M``'s arrowhead (β's Schur complement ``s_b``,
        ``u = v/δ``, ``v``, the diagonal ``δ``), ``1/D_r`` and ``(A M⁻¹ Aᵀ)⁻¹``."""
        D0, D1, D2, D3 = D[:, :n], D[:, n:n2], D[:, n2:n3], D[:, n3:n4]
        Db = D0 + D1
        Dc = D2 + D3
        delta = np.maximum(Db + al * al * Dc, 1e-300)
        v = al * (D3 - D2)
        # β's Schur complement per muscle without cancellation: (Dc Db + 4α² D2 D3)/δ
        s_b = np.maximum(((Dc * Db + 4.0 * al * al * D2 * D3) / delta).sum(axis=1), 1e-300)
        u = v / delta
        Dr = D[:, n4:nr] + D[:, nr:]
        inv_dr = np.where(bw > 0, 1.0 / np.where(bw > 0, Dr, 1.0), 0.0)
        Bu = _ba(Bs, u)
        # (B diag(1/δ) Bᵀ by a batched matrix product: several times the 3-operand einsum)
        K = (np.matmul(Bs * (1.0 / delta)[:, None, :], Bs.transpose(0, 2, 1))
             + Bu[:, :, None] * Bu[:, None, :] / s_b[:, None, None] + eye * inv_dr[:, :, None])
        K = K + eye * (1e-14 * np.trace(K, axis1=1, axis2=2)[:, None, None] + 1e-300)
        return s_b, u, v, delta, inv_dr, np.linalg.inv(K)

    def m_inv(fac: tuple[np.ndarray, ...], fb: np.ndarray, fa: np.ndarray, fr: np.ndarray
              ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        s_b, u, v, delta, inv_dr, _ = fac
        db = (fb - (u * fa).sum(axis=1)) / s_b
        return db, (fa - v * db[:, None]) / delta, fr * inv_dr

    def solve(fac: tuple[np.ndarray, ...], fb: np.ndarray, fa: np.ndarray, fr: np.ndarray,
              e: np.ndarray) -> tuple[np.ndarray, ...]:
        # M Δx − AᵀΔy = f, A Δx = e (A x = B a − r)  ⇒  (A M⁻¹ Aᵀ) Δy = e − A M⁻¹ f
        _, xa, xr = m_inv(fac, fb, fa, fr)
        rhs = e - (np.matmul(Bs, xa[:, :, None])[:, :, 0] - xr)
        dy = np.matmul(fac[5], rhs[:, :, None])[:, :, 0]
        db, da, dr = m_inv(fac, fb, fa + np.matmul(dy[:, None, :], Bs)[:, 0, :], fr - dy)
        return db, da, dr, dy

    def newton(fac: tuple[np.ndarray, ...], D: np.ndarray, s: np.ndarray, lam: np.ndarray,
               rp: np.ndarray, rd: tuple[np.ndarray, ...], re: np.ndarray, rc: np.ndarray
               ) -> tuple[np.ndarray, ...]:
        """The step for the complementarity residual ``rc`` (``s∘λ`` minus its target)."""
        rc_s = rc / s
        qb, qa, qr = gt(D * rp + rc_s)
        fb, fa, fr = -rd[0] - qb, -rd[1] - qa, -rd[2] - qr
        db, da, dr, dy = solve(fac, fb, fa, fr, -re)
        for _ref in range(2):  # iterative refinement of the whole system
            mb, ma, mr = gt(D * gdx(db, da, dr))
            cb, ca, cr, cy = solve(fac, fb - mb, fa - (ma - _bty(Bs, dy)), fr - (mr + dy) * bw,
                                   -re - (_ba(Bs, da) - dr))
            db, da, dr, dy = db + cb, da + ca, dr + cr, dy + cy
        dl = -D * (rp + gdx(db, da, dr)) - rc_s
        ds = np.where(on, -(rc + s * dl) / lam, 0.0)
        return db, da, dr, dy, ds, np.where(on, dl, 0.0)

    for _ in range(max_iter):
        if done.any() and 2 * int(done.sum()) >= n_f and not done.all():
            keep(np.flatnonzero(~done))
        rp = np.where(on, gx(beta, a, r) - s, 0.0)  # G x − h − s
        lb_, la_, lr_ = gt(np.where(on, lam, 0.0))
        rd_b = 1.0 - lb_
        rd_a = -_bty(Bs, y) - la_
        rd_r = (y - lr_) * bw
        re = _ba(Bs, a) - r
        prod = np.where(on, s * lam, 0.0)
        comp = prod.sum(axis=1)
        mu = comp / n_w
        res_p = np.maximum(np.abs(rp).max(axis=1), np.abs(re).max(axis=1) if m else 0.0)
        res_d = np.maximum(np.abs(rd_b), np.abs(rd_a).max(axis=1) if n else 0.0)
        if m:
            res_d = np.maximum(res_d, np.abs(rd_r).max(axis=1))
        # (the residuals' floor is the normal equations' accuracy, ~1e-12, or ~1e-9 where the
        # binding rows are dependent, where μ goes on to 1e-3 tol; μ identifies the partition)
        mu_r = mu / (1.0 + np.abs(beta))
        done |= (((res_p <= 100.0 * tol) & (res_d <= 100.0 * tol) & (mu_r <= tol))
                 | ((res_p <= 1e-8) & (res_d <= 1e-8) & (mu_r <= 1e-3 * tol)))
        # a step that spoiled the residuals (a thousandfold, beyond 1e-6) once μ was small (the
        # normal equations' rounding): the frame stops at the iterate before it
        res = np.maximum(res_p, res_d)
        blow = ~done & (mu_prev <= 1e-9) & (res > np.maximum(1e3 * res_prev, 1e-6))
        if blow.any():
            done |= blow
            bb = blow[:, None]
            beta = np.where(blow, prev[0], beta)
            a, r, y, s, lam = (np.where(bb, pk, xk) for pk, xk in
                               zip(prev[1:], (a, r, y, s, lam), strict=True))
        res_prev, mu_prev = res, mu_r
        if done.all():
            break
        iters += ~done
        D = np.where(on, lam / s, 0.0)
        fac = factor(D)
        rd = (rd_b, rd_a, rd_r)
        # predictor (affine scaling), then Mehrotra's corrector towards σμ on the weighted path
        _, _, _, _, ds, dl = newton(fac, D, s, lam, rp, rd, re, prod)
        ap, ad = step_len(s, ds), step_len(lam, dl)
        comp_aff = np.where(on, (s + ap[:, None] * ds) * (lam + ad[:, None] * dl), 0.0).sum(axis=1)
        sigma = np.clip((comp_aff / np.maximum(comp, 1e-300)) ** 3, 0.0, 1.0)
        sigma = np.where(recenter, 1.0, sigma)
        rc = np.where(on, s * lam + ds * dl - (sigma * mu)[:, None] * cw, 0.0)
        db, da, dr, dy, ds, dl = newton(fac, D, s, lam, rp, rd, re, rc)
        eta = np.maximum(0.9, 1.0 - 10.0 * mu)
        ap = np.minimum(1.0, eta * step_len(s, ds))
        ad = np.minimum(1.0, eta * step_len(lam, dl))
        ap = np.where(done, 0.0, ap)
        ad = np.where(done, 0.0, ad)
        # stalled (the iterate too close to the boundary for the step to go on): a centring
        # step (σ = 1) next, and the partition is read here after the third stall (the limits
        # of the normal equations' accuracy)
        stall = (ap < 1e-3) & (ad < 1e-3) & (mu <= 1e-6 * (1.0 + np.abs(beta)))
        n_stall = n_stall + stall
        done |= stall & (n_stall >= 3)
        recenter = stall & ~done
        # a step that breaks down (the normal equations singular beyond their regularisation)
        # is not taken: the frame stops at its last iterate
        bad = ~(np.isfinite(db) & np.isfinite(dy).all(axis=1) & np.isfinite(da).all(axis=1))
        if bad.any():
            done |= bad
            ap = np.where(bad, 0.0, ap)
            ad = np.where(bad, 0.0, ad)
            db, da, dr, dy, ds, dl = (np.nan_to_num(x) for x in (db, da, dr, dy, ds, dl))
        prev = (beta, a, r, y, s, lam)
        beta = beta + ap * db
        a = a + ap[:, None] * da
        r = r + ap[:, None] * dr * bw
        y = y + ad[:, None] * dy
        s = np.where(on, s + ap[:, None] * ds, 1.0)
        lam = np.where(on, lam + ad[:, None] * dl, 1.0)
    keep(np.zeros(0, dtype=np.int64))  # store the rest
    out.update(Bs=Bs_all, rs=rs, y=out["y_s"] / rs)
    return out


def _minmax_dual_direction(prob: MinMaxProblem, ipm: dict[str, np.ndarray],
                           thresh: float = 1e-6, ratio: bool = False) -> np.ndarray:
    """An exact dual direction from the interior-point iterate ``y``: the LP dual function is
    piecewise linear, with kinks where a muscle's reduced cost ``c_i = (Bᵀy)_i`` or a band row's
    multiplier ``y_j`` changes sign; an optimal ``y`` of a non-degenerate dual is a vertex, on
    ``m − 1`` independent kinks (the scale follows from the 1-D maximisation in
    :func:`minmax_row_beta`). The kinks are taken greedily in order of their closeness at the
    iterate (in the scaled rows: ``|c_i|/(‖B_i‖‖y‖)`` for a muscle, ``|y_j|/‖y‖`` for a row),
    every one below ``thresh`` and independent of those taken (Gram–Schmidt on the kinks'
    normals ``B_i`` and ``e_j``), until ``m − 1`` of them are taken; a dependent kink is implied
    by them. ``y`` is then the iterate projected onto the null space of the kinks taken (a
    degenerate dual, fewer kinks below ``thresh``: its optimal face), rows among the kinks
    exactly 0, so the muscles of the kinks have ``c_i = 0`` to rounding.

    ``ratio``: the closeness divided by the primal distance from the kink's other side (a
    muscle's from the nearer end of ``box(β)``, a row's from the nearer side of its band, each
    relative to the width), which is what separates a free muscle close to a bound (both
    small) from one at its bound whose reduced cost is small (the distance ~0)."""
    n_f, m, n = prob.shape
    Bs, ys = ipm["Bs"], ipm["y_s"]
    # ‖y‖ scaled by its largest entry: the dual of an infeasible frame diverges (1e200 and more
    # had overflowed its square, a RuntimeWarning per call)
    top = np.maximum(np.abs(ys).max(axis=1, initial=0.0), 1e-300)
    with np.errstate(invalid="ignore"):
        ny = np.maximum(top * np.sqrt(((ys / top[:, None]) ** 2).sum(axis=1)), 1e-300)
    bn = np.sqrt((Bs * Bs).sum(axis=1))  # (n_f, n) the columns' norms
    with np.errstate(invalid="ignore", divide="ignore"):
        cm = np.where(bn > 0, np.abs(_bty(Bs, ys)) / (np.where(bn > 0, bn, 1.0)
                                                       * ny[:, None]), np.inf)
    cr = np.where(prob.hi > prob.lo, np.abs(ys) / ny[:, None], np.inf)  # (no kink: equality)
    if ratio:
        l_b, u_b = prob.box(ipm["beta"])
        a = ipm["a"]
        with np.errstate(invalid="ignore", divide="ignore"):
            pm = np.minimum(a - l_b, u_b - a) / np.maximum(u_b - l_b, 1e-300)
            r = ipm["r"] * ipm["rs"]
            pr = np.minimum(r - prob.lo, prob.hi - r) / np.maximum(prob.hi - prob.lo, 1e-300)
            cm = cm / np.maximum(pm, 1e-300)
            cr = cr / np.maximum(pr, 1e-300)
    close = np.concatenate([cm, cr], axis=1)
    order = np.argsort(close, axis=1, kind="stable")
    Q = np.zeros((n_f, m, m))
    rank = np.zeros(n_f, dtype=np.int64)
    zero = np.zeros((n_f, m), dtype=bool)
    fr = np.arange(n_f)
    bnz = np.maximum(bn, 1e-300)
    for k in range(n + m):
        idx = order[:, k]
        live = (rank < m - 1) & (close[fr, idx] <= thresh)
        if not live.any():
            break
        isrow = idx >= n
        col = np.minimum(idx, n - 1)
        v = np.where(isrow[:, None], np.eye(m)[np.minimum(idx - n, m - 1) * isrow],
                     Bs[fr, :, col] / bnz[fr, col][:, None])
        for _ in range(2):  # Gram–Schmidt, twice
            v = v - np.einsum("fjk,fk->fj", Q, np.einsum("fjk,fj->fk", Q, v))
        nv = np.sqrt((v * v).sum(axis=1))
        add = live & (nv > 1e-9)
        if add.any():
            Q[fr[add], :, rank[add]] = v[add] / nv[add, None]
            rank[add] += 1
        r_live = live & isrow
        if r_live.any():
            zero[fr[r_live], idx[r_live] - n] = True
    yd = ys
    for _ in range(2):
        yd = yd - np.einsum("fjk,fk->fj", Q, np.einsum("fjk,fj->fk", Q, yd))
    # rows implied zero by the kinks taken (in their span) come out at rounding level
    zero |= np.abs(yd) <= 1e-13 * np.abs(yd).max(axis=1, keepdims=True)
    return np.where(zero, 0.0, yd) / ipm["rs"]


def solve_minmax(prob: MinMaxProblem) -> NativeOutcome:
    """min/max and its least-Σa² tie-break for every frame, exactly, with a certificate.

    1. **β*.** One row: the closed form (:func:`minmax_row_beta` on each side of the band). More
       rows: an interior-point solve of the LP with its bands (:func:`_minmax_ipm`, on a
       weighted central path that keeps thin bands' rows identifiable) gives an iterate close to
       the optimum, from whose closest kinks an exact dual direction ``y`` follows
       (:func:`_minmax_dual_direction`); aggregating the rows with ``y`` gives a one-row
       relaxation whose β is exact (:func:`minmax_row_beta`) and a lower bound on β* for any
       ``y`` — equal to β* when ``y`` is an optimal direction. Several closeness thresholds are
       tried in turn on the frames the first does not certify.
    2. **The tie-break on the optimal face.** By complementary slackness every LP solution has
       the muscles with reduced cost ``c_i = (Bᵀy)_i ≠ 0`` at the extreme of their box at β*
       (``u_i(β*)`` if ``c_i > 0``, ``l_i(β*)`` if ``c_i < 0``) and the rows with ``y_j ≠ 0`` on
       their side. What remains — the free muscles in ``[l(β*), u(β*)]``, those rows as
       equalities (an independent set of them on the free muscles, the others being implied on
       the face: one through ``y`` in the usual case, more with dependent rows), the other rows
       in their band — is a p = 2 problem solved by :func:`solve_separable`.
    3. **Certificate.** The answer is kept only if it is feasible (band residual and load
       within :data:`MINMAX_CERT_RTOL` relative) and the LP dual function at ``t·y``
       (:func:`minmax_dual_value`, computed anew) equals its β* to the same tolerance: then β*
       is optimal by weak duality, and the tie-break's own KKT certificate makes it the least
       Σa². Otherwise the frame is ``solver_error`` (the caller falls back to an LP solver).

    Args:
        prob: the frames.

    Returns:
        A :class:`NativeOutcome` with ``beta``; ``certificate.primal`` is β*, ``dual`` the LP dual
        value, ``y`` the LP multipliers (dβ*/d(required moment), per N·m), the KKT residuals
        those of the tie-break.
    """
    n_f, m, n = prob.shape
    if m > 1:
        spanned = (prob.B != 0.0).any(axis=(0, 2))
        if not spanned.all():
            return _without_unspanned_rows(prob, spanned)
    if m == 1:
        return _solve_minmax_one_row(prob)
    status = np.array(["solver_error"] * n_f, dtype=object)
    iters = np.zeros(n_f, dtype=np.int64)
    beta = np.full(n_f, np.nan)
    y = np.zeros((n_f, m))
    b0 = prob.beta0()
    if m == 0:
        beta = b0.copy()
        feasible = np.ones(n_f, dtype=bool)
    else:
        smin, smax = _row_extremes(prob.B, prob.lb, prob.ub)
        tol = 1e-15 * np.maximum(np.abs(prob.B).sum(axis=2), 1.0)
        feasible = np.all((smax >= prob.lo - tol) & (smin <= prob.hi + tol), axis=1)
        ipm = _minmax_ipm(prob)
        iters[:] = ipm["iterations"]
    status[~feasible] = "infeasible"
    a = np.full((n_f, n), np.nan)
    cert = Certificate.empty(n_f, m)
    # the closeness below which kinks are taken, and whether relative to the primal distance
    # (the first almost always decides; the others for a degenerate dual whose optimal face
    # the iterate has not quite identified, or a free muscle close to a bound)
    rules = (((1e-6, False), (1e-4, True), (1.0, True), (1e-3, False), (1e-2, True),
              (1e-9, False), (1e-2, False)) if m else ((0.0, False),))
    best_beta = np.full(n_f, np.nan)
    for rule in rules:
        todo = feasible & (status != "optimal")
        if not todo.any():
            break
        if m > 1:
            yd = _minmax_dual_direction(prob, ipm, *rule)
            c = _bty(prob.B, yd)
            bt, t, ok_t = minmax_row_beta(prob, c, _ell(yd, prob.lo, prob.hi).sum(axis=1))
            beta = np.where(ok_t, bt, np.nan)
            y = np.where(ok_t[:, None], t[:, None] * yd, 0.0)
            # no binding row found: β* = β0 if the band can be met inside box(β0)
            near = np.abs(ipm["beta"] - b0) <= 1e-7 * (1.0 + np.abs(b0))
            beta = np.where(near & ~np.isfinite(beta), b0, beta)
        todo &= np.isfinite(beta)
        if not todo.any():
            continue
        idx = np.flatnonzero(todo)
        whole = idx.size == n_f
        sub = prob if whole else prob.take(idx)
        a_i, cert_i, ok = _minmax_face(sub, beta if whole else beta[idx],
                                       y if whole else y[idx])
        if whole and rule == rules[0] and ok.all():  # the usual case: every frame at once
            a, cert = a_i, cert_i
            status[:] = "optimal"
            best_beta = beta.copy()
            continue
        if rule == rules[0]:
            a[idx] = a_i
            cert.put(idx, cert_i)
        a[idx[ok]] = a_i[ok]
        cert.put(idx[ok], cert_i.take(np.flatnonzero(ok)))
        status[idx[ok]] = "optimal"
        best_beta[idx[ok]] = beta[idx[ok]]
    beta = best_beta
    bad = status != "optimal"
    if bad.any():
        a[bad] = np.nan
    infeasible = status == "infeasible"
    if infeasible.any():
        certify_shortfall(SeparableProblem(B=prob.B, lo=prob.lo, hi=prob.hi, p=2.0,
                                           w=np.ones((n_f, n)), lb=prob.lb, ub=prob.ub),
                          infeasible, cert)
    return NativeOutcome(a=a, rho=np.zeros((n_f, m)), status=status, iterations=iters,
                         certificate=cert, beta=beta)


def _solve_minmax_one_row(prob: MinMaxProblem) -> NativeOutcome:
    """:func:`solve_minmax` with one balanced row, in closed form.

    The side the row must be pushed to is the one ``box(β0)`` cannot reach (``σ = +1``: even
    its largest moment is below ``lo``; ``−1``: its least above ``hi``; 0: neither, β* = β0),
    and β* its root by :func:`minmax_row_beta` (``c = σB``, one sorted pass). Where the row
    binds the face is a point: every muscle with ``B_i ≠ 0`` at the end of ``box(β*)`` its
    moment pushes to, the others at the point of their box nearest 0 (the least Σa²); where
    it does not (``σ = 0``) the tie-break is the one-row p = 2 problem in ``box(β0)``
    (:func:`solve_separable`). Certificate as :func:`_minmax_face`, the LP dual function
    evaluated at β* (:func:`_minmax_dual_at`)."""
    n_f, m, n = prob.shape
    B1 = prob.B[:, 0, :]
    lo, hi = prob.lo[:, 0], prob.hi[:, 0]
    b0 = prob.beta0()
    l0, u0 = prob.box(b0)
    pos = B1 > 0.0
    smax0 = np.where(pos, B1 * u0, B1 * l0).sum(axis=1)
    smin0 = np.where(pos, B1 * l0, B1 * u0).sum(axis=1)
    sigma = np.where(smax0 < lo, 1.0, np.where(smin0 > hi, -1.0, 0.0))
    beta, t, feasible = minmax_row_beta(prob, sigma[:, None] * B1,
                                        np.where(sigma > 0, lo, np.where(sigma < 0, -hi, 0.0)),
                                        b0=b0, box0=(l0, u0))
    y = (sigma * t)[:, None]
    status = np.where(feasible, "optimal", "infeasible").astype(object)
    beta_f = np.where(feasible, beta, b0)
    box_b = prob.box(beta_f)
    lb_b, ub_b = box_b[0], np.maximum(box_b[1], box_b[0])
    c = B1 * y
    # where the row binds: the muscles it spans at the extreme of box(β*) (c_i > 0: u, c_i < 0:
    # l), the others nearest 0; the LP's multiplier y and the tie-break's s·y (s >= 0 just
    # large enough that each spanning muscle's bound multiplier has the right sign)
    a = np.where(c > 0.0, ub_b, np.where(c < 0.0, lb_b, np.minimum(np.maximum(0.0, lb_b),
                                                                   ub_b)))
    with np.errstate(divide="ignore", invalid="ignore"):
        s_i = np.where(c != 0.0, 2.0 * a / np.where(c != 0.0, c, 1.0), 0.0)
    y_tb = np.maximum(s_i.max(axis=1, initial=0.0), 0.0)[:, None] * y
    face_ok = np.ones(n_f, dtype=bool)
    rest = np.flatnonzero((sigma == 0.0) & feasible)
    if rest.size:  # the row inside its band at β0: the one-row p = 2 problem in box(β0)
        ls = SeparableProblem.trusted(
            B=B1[rest][:, None, :], lo=lo[rest][:, None], hi=hi[rest][:, None], p=2.0,
            w=np.ones((rest.size, n)), lb=lb_b[rest], ub=ub_b[rest])
        y_r = _single_row_root(ls)[0]
        a[rest] = _act_only(_bty(ls.B, y_r), ls.w, ls.lb, ls.ub, 2.0)
        y_tb[rest, 0] = y_r[:, 0]
    a0 = np.where(np.isfinite(a), a, 0.0)
    # the tie-break's KKT on the whole problem (box(β*), the row in its band): the separable
    # certificate of the p = 2, w = 1 problem in box(β*) at (a, y_tb) gives the band residual,
    # the stationarity relative to the muscle's cost scale, the row's complementarity and the
    # saturated muscles; the LP's own numbers (β*, its dual, y) replace the rest. a = a(y_tb)
    # (the face point: y_tb is just large enough that each spanning muscle sits at the bound
    # clip(c/2) reaches; elsewhere the one-row root's own a), so its minimiser is not recomputed
    tie = SeparableProblem.trusted(B=prob.B, lo=prob.lo, hi=prob.hi, p=2.0,
                                   w=np.broadcast_to(1.0, (n_f, n)), lb=lb_b, ub=ub_b)
    cert = certify_separable(tie, a0, y_tb, np.zeros((n_f, m)), a_is_a_of_y=True)
    cert.n_saturated = _at_upper_bound(prob, a0)
    band, stat = cert.band_residual, cert.stationarity
    mscale = moment_scale(prob.B, a0, prob.lo, prob.hi)
    load = prob.load(a0)
    dual = _minmax_dual_at(prob, y, beta_f, b0, box_b)
    cert.__dict__.update(primal=beta, dual=dual, gap=beta - dual,
                         rel_gap=relative_gap(beta, dual), y=y)
    tol = MINMAX_CERT_RTOL
    ok = (face_ok & np.isfinite(a).all(axis=1) & (band <= tol * mscale) & (stat <= 1e-9)
          & (load <= beta + tol * (1.0 + np.abs(beta)))
          & (np.abs(beta - dual) <= tol * (1.0 + np.abs(beta))))
    status[feasible & ~ok] = "solver_error"
    bad = status != "optimal"
    if bad.any():  # (a frame not certified keeps its certificate, for the record)
        a[bad] = np.nan
        beta = np.where(bad, np.nan, beta)
        infeasible = status == "infeasible"
        if infeasible.any():
            cert.put(np.flatnonzero(infeasible), Certificate.empty(int(infeasible.sum()), m))
            certify_shortfall(SeparableProblem(B=prob.B, lo=prob.lo, hi=prob.hi, p=2.0,
                                               w=np.ones((n_f, n)), lb=prob.lb, ub=prob.ub),
                              infeasible, cert)
    return NativeOutcome(a=a, rho=np.zeros((n_f, m)), status=status,
                         iterations=np.zeros(n_f, dtype=np.int64), certificate=cert, beta=beta)


def _without_unspanned_rows(prob: MinMaxProblem, spanned: np.ndarray) -> NativeOutcome:
    """:func:`solve_minmax` when some rows are spanned by no muscle in any frame (a balanced
    joint none of the muscles crosses): such a row makes 0 N·m, so it holds where its band
    contains 0 (its multiplier 0, its band residual 0) and makes the frame infeasible where it
    does not (the shortfall: that row, its required moment against a capacity of 0); the
    other rows are solved as the problem (the interior point cannot tell a row without
    muscles from a degenerate one, and had left such frames uncertified)."""
    n_f, m, n = prob.shape
    keep = np.flatnonzero(spanned)
    zero = np.flatnonzero(~spanned)
    lo0, hi0 = prob.lo[:, zero], prob.hi[:, zero]
    holds = ((lo0 <= 0.0) & (hi0 >= 0.0)).all(axis=1)
    sub = MinMaxProblem.trusted(B=prob.B[:, keep], lo=prob.lo[:, keep], hi=prob.hi[:, keep],
                                alpha=prob.alpha, pi=prob.pi, lb=prob.lb, ub=prob.ub)
    o = solve_minmax(sub)
    a, beta, status = o.a.copy(), o.beta.copy(), o.status.copy()
    cert = Certificate.empty(n_f, m)
    part = o.certificate
    for name in cert.__dataclass_fields__:  # (per frame; the rows' y, weights, joint below)
        if name not in ("y", "shortfall_joint", "shortfall_weights"):
            getattr(cert, name)[:] = getattr(part, name)
    cert.y[:, keep] = part.y
    cert.y[:, zero] = 0.0
    cert.shortfall_weights[:, keep] = part.shortfall_weights
    cert.shortfall_weights[:, zero] = np.where(
        np.isfinite(part.shortfall_weights).any(axis=1), 0.0, np.nan)[:, None]
    cert.shortfall_joint[:] = np.where(part.shortfall_joint >= 0,
                                       keep[np.maximum(part.shortfall_joint, 0)],
                                       part.shortfall_joint)
    bad = np.flatnonzero(~holds)
    if bad.size:
        a[bad] = np.nan
        beta[bad] = np.nan
        status[bad] = "infeasible"
        j = np.argmax(np.maximum(lo0[bad], -hi0[bad]), axis=1)  # the row farthest from 0
        up = lo0[bad, j] > 0.0
        cert.put(bad, Certificate.empty(bad.size, m))
        cert.shortfall_joint[bad] = zero[j]
        cert.shortfall_direction[bad] = np.where(up, 1, -1)
        cert.required[bad] = np.where(up, lo0[bad, j], hi0[bad, j])
        cert.capacity[bad] = 0.0
        cert.shortfall_weights[bad] = 0.0
        cert.shortfall_weights[bad, zero[j]] = np.where(up, 1.0, -1.0)
    return NativeOutcome(a=a, rho=np.zeros((n_f, m)), status=status, iterations=o.iterations,
                         certificate=cert, beta=beta)


def _at_upper_bound(prob: MinMaxProblem, a: np.ndarray) -> np.ndarray:
    """``(n_f,)`` muscles at their upper activation bound (``a_max``: the certificate's
    ``n_saturated``; the tie-break's box(β*) caps every muscle at the common load, which is
    not saturation)."""
    return np.count_nonzero((a >= prob.ub) & (prob.ub > prob.lb), axis=1).astype(np.int64)


def _least_norm_qp(E: np.ndarray, e: np.ndarray, R: np.ndarray, r_lo: np.ndarray,
                   r_hi: np.ndarray, lb: np.ndarray, ub: np.ndarray
                   ) -> tuple[np.ndarray, np.ndarray, np.ndarray] | None:
    """``min ‖x‖²  s.t.  E x = e,  r_lo <= R x <= r_hi,  lb <= x <= ub`` for one frame (``E:
    (k, n)``, ``R: (q, n)``), exactly, by :func:`_dual_active_set`. Returns ``x``, the
    equalities' multipliers ``(k,)`` and the band rows' ``(q,)`` (> 0 at ``r_lo``, < 0 at
    ``r_hi``): ``2x = Eᵀu_e + Rᵀu_r`` plus the bounds' multipliers; None if it fails."""
    k, n = E.shape
    q = R.shape[0]
    eye = np.eye(n)
    got = _dual_active_set(E, e, np.concatenate([R, -R, eye, -eye], axis=0),
                           np.concatenate([r_lo, -r_hi, lb, -ub]))
    if got is None:
        return None
    x, ue, ui = got
    # the active bounds exactly (the point is their least-norm solution: rounding off them)
    x = np.where(ui[2 * q:2 * q + n] > 0.0, lb, np.where(ui[2 * q + n:] > 0.0, ub, x))
    return x, ue, ui[:q] - ui[q:2 * q]


def _dual_active_set(E: np.ndarray, e: np.ndarray, G: np.ndarray, h: np.ndarray
                     ) -> tuple[np.ndarray, np.ndarray, np.ndarray] | None:
    """``min ‖x‖²  s.t.  E x = e,  G x >= h`` (``E: (k, n)``, ``G: (l, n)``; an infinite
    ``h_i`` is no constraint), exactly, by the dual active-set method of Goldfarb & Idnani
    (1983) with the Hessian 2I: from the unconstrained minimum x = 0 the most violated
    constraint is added in turn by a step in the null space of the active normals and in their
    multipliers, an active inequality whose multiplier would turn negative being dropped on
    the way. Every step keeps the active set's optimality and raises the objective, so it ends
    at the optimum in finitely many steps (None: the constraints are inconsistent, or the step
    cap is reached). The point is then recomputed as the least-norm solution of its active set.
    Returns ``x`` and the multipliers ``u_e: (k,)``, ``u_g: (l,) >= 0`` (0 off the active
    set) with ``2x = Eᵀu_e + Gᵀu_g``."""
    k, n = E.shape
    Nc = np.concatenate([E, G], axis=0)
    bc = np.concatenate([e, h])
    nc = Nc.shape[0]
    is_eq = np.arange(nc) < k
    live = np.isfinite(bc) | is_eq
    bcf = np.where(live, bc, 0.0)
    xs = max(float(np.abs(bcf).max(initial=0.0)), 1e-300)
    scale = np.abs(Nc).sum(axis=1) * xs + np.abs(bcf) + 1e-300
    sign = np.ones(nc)
    x = np.zeros(n)
    act: list[int] = []
    u = np.zeros(0)
    for _ in range(4 * nc + 10):
        sl = Nc @ x - bcf
        viol = np.where(is_eq, -np.abs(sl), np.where(live, sl, np.inf)) / scale
        viol[act] = np.inf
        p = int(np.argmin(viol))
        if viol[p] >= -1e-14:
            break
        if is_eq[p] and sl[p] > 0.0:
            sign[p] = -1.0
        n_p, b_p = sign[p] * Nc[p], sign[p] * bcf[p]
        u_p = 0.0
        while True:
            if act:
                N = (sign[act, None] * Nc[act]).T
                r = np.linalg.lstsq(N, n_p, rcond=None)[0]
                z = 0.5 * (n_p - N @ r)
            else:
                r = np.zeros(0)
                z = 0.5 * n_p
            t2 = ((b_p - float(n_p @ x)) / float(z @ n_p)
                  if np.abs(z).max(initial=0.0) > 1e-12 * np.abs(n_p).max(initial=0.0)
                  else np.inf)  # (no free variable: z is empty)
            t1, blk = np.inf, -1
            for i, c in enumerate(act):
                if not is_eq[c] and r[i] > 0.0 and u[i] / r[i] < t1:
                    t1, blk = u[i] / r[i], i
            t = min(t1, t2)
            if not np.isfinite(t):
                return None  # the constraints cannot all hold
            if np.isfinite(t2):
                x = x + t * z
            u = u - t * r
            u_p += t
            if t == t2:
                act.append(p)
                u = np.append(u, u_p)
                break
            act.pop(blk)
            u = np.delete(u, blk)
    else:
        return None
    if act:  # the exact point of the final active set and its multipliers
        N = (sign[act, None] * Nc[act]).T
        x = np.linalg.lstsq(N.T, sign[act] * bcf[act], rcond=None)[0]
        u = np.linalg.lstsq(N, 2.0 * x, rcond=None)[0]
    else:
        x = np.zeros(n)
    ua = np.zeros(nc)
    for i, c in enumerate(act):
        ua[c] = sign[c] * u[i]
    return x, ua[:k], ua[k:]


def _minmax_dual_at(prob: MinMaxProblem, y: np.ndarray, beta: np.ndarray, b0: np.ndarray,
                    box: tuple[np.ndarray, np.ndarray]) -> np.ndarray:
    """The LP dual function :func:`minmax_dual_value` at ``y``, its inner minimum taken at
    ``beta`` where ``beta`` is that minimiser (the subgradient of ``β − max_{box(β)} cᵀa``
    there contains 0, to rounding: the slopes of the ramping terms on each side against 1),
    without the sort; elsewhere by :func:`minmax_dual_value` itself."""
    c = _bty(prob.B, y)
    ac, U, slope, sat = _support_terms(prob, c, b0)
    bb = beta[:, None]
    right = np.where(sat > bb, slope, 0.0).sum(axis=1)
    left = np.where(sat >= bb, slope, 0.0).sum(axis=1)
    at = (right <= 1.0 + 1e-12) & ((beta <= b0) | (left >= 1.0 - 1e-12))
    lo_b, hi_b = box  # (prob.box(beta))
    f = np.where(c >= 0.0, c * hi_b, c * lo_b).sum(axis=1)
    dual = _ell(y, prob.lo, prob.hi).sum(axis=1) + beta - f
    if not at.all():
        idx = np.flatnonzero(~at)
        dual[idx] = minmax_dual_value(prob.take(idx), y[idx])
    return dual


def _minmax_face(prob: MinMaxProblem, beta: np.ndarray, y: np.ndarray
                 ) -> tuple[np.ndarray, Certificate, np.ndarray]:
    """The least-Σa² point of the LP's optimal face at ``beta`` with dual ``y`` (step 2 of
    :func:`solve_minmax`), its certificate and whether it verifies (step 3)."""
    n_f, m, n = prob.shape
    B = prob.B
    lb_b, ub_b = prob.box(beta)
    c = _bty(B, y)
    scale_c = _bty(np.abs(B), np.abs(y))
    fixed = np.abs(c) > 1e-8 * scale_c
    a_fix = np.where(c > 0.0, ub_b, lb_b)
    lo_f = np.where(fixed, a_fix, lb_b)
    hi_f = np.where(fixed, a_fix, np.maximum(ub_b, lb_b))
    side = np.sign(y)
    t = np.where(side > 0, prob.lo, prob.hi)
    lo_r = np.where(side != 0, t, prob.lo)
    hi_r = np.where(side != 0, t, prob.hi)
    ones = np.ones((n_f, n))
    if m == 1:
        # where the one row binds it is dropped (implied through y): no row is left, and the
        # face's least Σa² is the point of its box nearest 0 (a muscle with c_i = 0 does not
        # span the row); elsewhere (y = 0) the face is the p = 2 problem in box(β*) with the
        # row in its band
        drop = side[:, 0] != 0
        a = np.clip(0.0, lo_f, hi_f)
        face_ok = np.ones(n_f, dtype=bool)
        z = np.zeros((n_f, m))
        rest = np.flatnonzero(~drop)
        if rest.size:
            face = SeparableProblem.trusted(B=B[rest], lo=lo_r[rest], hi=hi_r[rest], p=2.0,
                                            w=ones[rest], lb=lo_f[rest], ub=hi_f[rest])
            o = solve_separable(face)
            a[rest] = o.a
            face_ok[rest] = o.status == "optimal"
            z[rest] = np.nan_to_num(o.certificate.y)
    else:
        # the binding rows kept as equalities: an independent set on the free muscles (the
        # others are implied on the optimal face; with a non-degenerate dual one, Σ y_j B_j = 0
        # on the free muscles), by Gram–Schmidt in increasing |y_j| ‖B_j‖, so that in the usual
        # case the row of the largest weight is the one dropped
        on = side != 0
        weight = np.where(on, np.abs(y) * np.abs(B).max(axis=2), np.inf)
        order = np.argsort(weight, axis=1, kind="stable")
        Bfree = B * (~fixed)[:, None, :]
        Q = np.zeros((n_f, m, n))
        keep = np.zeros((n_f, m), dtype=bool)
        fr = np.arange(n_f)
        for k in range(m):
            j = order[:, k]
            live = on[fr, j]
            if not live.any():
                break
            v = Bfree[fr, j, :]
            v0 = np.sqrt((v * v).sum(axis=1))
            for _ in range(2):
                v = v - np.einsum("fkn,fk->fn", Q, np.einsum("fkn,fn->fk", Q, v))
            nv = np.sqrt((v * v).sum(axis=1))
            add = live & (nv > 1e-10 * v0)
            Q[fr[add], k, :] = v[add] / nv[add, None]
            keep[fr[add], j[add]] = True
        drop = on & ~keep
        # the fixed muscles' moments moved into the rows' targets and their columns out (the
        # p = 2 start then sees the free muscles only: where they are all inside their box at
        # the answer it is the answer)
        shift = _ba(B, np.where(fixed, a_fix, 0.0))
        keep = ~drop
        face = SeparableProblem.trusted(
            B=B * keep[:, :, None] * (~fixed)[:, None, :],
            lo=np.where(keep, lo_r - shift, 0.0), hi=np.where(keep, hi_r - shift, 0.0), p=2.0,
            w=ones, lb=np.where(fixed, 0.0, lo_f), ub=np.where(fixed, 0.0, hi_f))
        o = solve_separable(face)
        a = np.where(fixed, a_fix, o.a)
        face_ok = o.status == "optimal"
        z = np.nan_to_num(o.certificate.y)
        # a face the dual Newton could not settle (it can creep through the pieces of a
        # degenerate face): the exact dual active-set method, frame by frame, on the free
        # muscles alone (a face has about m of them)
        for k in np.flatnonzero(~face_ok):
            F = ~fixed[k] & (hi_f[k] > lo_f[k])
            a_k = np.where(F, 0.0, lo_f[k])
            sh = B[k] @ a_k
            eq, off = keep[k] & on[k], ~on[k]
            got = _least_norm_qp(B[k][eq][:, F], t[k][eq] - sh[eq], B[k][off][:, F],
                                 prob.lo[k][off] - sh[off], prob.hi[k][off] - sh[off],
                                 lo_f[k][F], hi_f[k][F])
            if got is None:
                continue
            a_k[F] = got[0]
            a[k] = a_k
            z[k] = 0.0
            z[k, eq], z[k, off] = got[1], got[2]
            face_ok[k] = True
    # the tie-break's KKT on the whole problem (box(β*), every row in its band): the face's
    # multipliers z plus s·y, with s >= 0 just large enough that every fixed muscle's bound
    # multiplier has the right sign (the free muscles have (Bᵀy)_i = 0, so s leaves them be)
    a0 = np.nan_to_num(a)
    gz = 2.0 * a0 - _bty(B, z)
    with np.errstate(divide="ignore", invalid="ignore"):
        s_i = np.where(fixed, gz / np.where(fixed, c, 1.0), 0.0)
    s_mul = np.maximum(s_i.max(axis=1, initial=0.0), 0.0)
    ub_f = np.maximum(ub_b, lb_b)
    full = SeparableProblem.trusted(B=B, lo=prob.lo, hi=prob.hi, p=2.0, w=ones, lb=lb_b,
                                    ub=ub_f)
    y_tb = z + s_mul[:, None] * y
    cert = certify_separable(full, a0, y_tb, np.zeros((n_f, m)))
    cert.n_saturated = _at_upper_bound(prob, a0)
    if m > 1:
        # the stationarity relative to the terms summed: where a fixed muscle's reduced cost is
        # small, s is large, and the free muscles' (Bᵀy)_i = 0 cancels at the scale s|B|ᵀ|y|
        grad = 2.0 * a0 - _bty(B, y_tb)
        at_lb, at_ub = a0 <= lb_b, a0 >= ub_f
        viol = np.where(at_lb & at_ub, 0.0,
                        np.where(at_lb, np.maximum(-grad, 0.0),
                                 np.where(at_ub, np.maximum(grad, 0.0), np.abs(grad))))
        amax_i = np.maximum(np.maximum(np.abs(prob.ub), np.abs(prob.lb)), 1e-300)
        terms = np.maximum(2.0 * amax_i, _bty(np.abs(B), np.abs(y_tb)))
        cert.stationarity[:] = (viol / terms).max(axis=1) if n else 0.0
    # the LP certificate on the whole problem
    s = _ba(B, a)
    band = np.maximum(np.maximum(prob.lo - s, s - prob.hi), 0.0).max(axis=1) if m else \
        np.zeros(n_f)
    mscale = moment_scale(B, a, prob.lo, prob.hi) if m else np.ones(n_f)
    load = prob.load(np.nan_to_num(a))
    dual = minmax_dual_value(prob, y)
    cert.primal[:] = beta
    cert.dual[:] = dual
    cert.gap[:] = beta - dual
    cert.rel_gap[:] = relative_gap(beta, dual)
    cert.y[:] = y
    cert.band_residual[:] = band
    tol = MINMAX_CERT_RTOL
    ok = (face_ok & (band <= tol * mscale) & (cert.stationarity <= 1e-9)
          & (load <= beta + tol * (1.0 + np.abs(beta)))
          & (np.abs(beta - dual) <= tol * (1.0 + np.abs(beta))))
    return a, cert, ok
