"""The native allocation solver: exact, batched over frames, with a per-frame certificate.

After the multipliers are eliminated (:func:`musclealloc.allocation.core.reduce_multipliers`) every
frame's allocation is a problem in the activations ``a: (n,)`` alone, with the ``m`` balanced rows
``B a`` (``B = B*``, rows of the balanced driver multipliers) kept inside a band::

    separable   min  Σ_i w_i |a_i|^p  (+ w_r Σ_j |ρ_j|)    p > 1, w_i > 0
                s.t. lo_j <= (B a + ρ)_j <= hi_j           (lo = −ε − λ0*, hi = ε − λ0*)
                     lb_i <= a_i <= ub_i                    (muscles 0 <= lb <= ub <= 1;
                                                             actuators may have lb < 0)

    min/max     min β  s.t.  α_i a_i + π_i <= β,  the same band and bounds
                (α = f_ce/N, π = f_pe/N; α|a_i| for a column with lb < 0), then the least
                Σ a² among the solutions with β <= β* (the tie-break that makes the answer
                unique), exactly, for any m: :mod:`musclealloc.allocation.minmax`, on this
                module's building blocks and certificate.

Arrays are frames first: ``B: (n_f, m, n)``, ``lo, hi: (n_f, m)``, ``w, lb, ub: (n_f, n)``.

**Method.** The separable problem is solved through its dual, a concave function of the ``m``
balance multipliers ``y`` only::

    h(y) = Σ_j ℓ_j(y_j) − Σ_i ψ_i((Bᵀy)_i),   ℓ_j(y) = lo_j y (y >= 0), hi_j y (y < 0),
    ψ_i(c) = max_{lb<=a<=ub} (c a − w_i |a|^p) = c a_i(c) − w_i |a_i(c)|^p,
    a_i(c) = clip(sign(c) (|c| / (p w_i))^{1/(p−1)}, lb_i, ub_i),

with ``|y_j| <= w_r`` when there are reserves. Given ``y`` the activations ``a(y)`` are the exact
minimisers of the Lagrangian, so stationarity and the bounds hold by construction; what remains is
``∇h(y) = 0`` (the band), solved by a projected Newton method vectorised over all frames (batched
``m × m`` solves of ``B diag(a') Bᵀ``, orthant/box projection for the band's two sides and the
reserve bound, Armijo backtracking on ``h``). Near the solution the active sets stop changing and
Newton converges quadratically (in one step for p = 2), so the final iterate satisfies the KKT
conditions to rounding. With one balanced row (``m = 1``) the dual root is found exactly instead:
``s(y) = Σ B_i a_i(y)`` is monotone and, between the sorted breakpoints where muscles saturate,
``s(y) = S + K y^{1/(p−1)}``, so sorting and prefix sums give the root in closed form. Frames
the dual Newton leaves unconverged are rescued (:func:`_rescue`): an exact active-set method
for p = 2, Newton with the rows' sides fixed, and for p > 2 Newton in ``(a, y)`` where the dual
is not smooth (a column that pushes both ways near ``a = 0``).

**Certificate** (per frame, :class:`Certificate`): the primal and dual objectives and their gap
(absolute and relative), the balance multipliers ``y`` (the marginal cost of each balanced joint's
moment, per N·m), the KKT residuals (band violation, stationarity, complementarity) and the number
of saturated muscles. An infeasible frame gets the joint that cannot be balanced, the direction,
the required moment and the largest the muscles can make.

Iteration and time caps: :data:`MAX_ITER` Newton iterations and :data:`MAX_BACKTRACK` halvings
per iteration; a frame not converged by then gets ``solver_error``. No frame can hang.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from musclealloc.exceptions import AllocationError

__all__ = [
    "MAX_BACKTRACK",
    "MAX_ITER",
    "Certificate",
    "certify_separable",
    "certify_shortfall",
    "moment_scale",
    "NativeOutcome",
    "SeparableProblem",
    "relative_gap",
    "solve_active_set_p2",
    "solve_separable",
    "stationary_multipliers",
]

#: Newton iterations per frame before a frame is declared ``solver_error``.
MAX_ITER: int = 60
#: Step halvings per Newton iteration.
MAX_BACKTRACK: int = 60
#: Frames per vectorised Newton solve (m > 1): larger groups are split so that the working
#: arrays (``B`` is ``8 m n`` bytes per frame) stay near :data:`CHUNK_BYTES` and the cost per
#: frame does not grow with the number of frames; between 128 and ``CHUNK_FRAMES`` frames.
CHUNK_FRAMES: int = 1024
CHUNK_BYTES: int = 4_000_000
#: Largest size of the row products ``B_j B_k`` (``8 m² n`` bytes per frame) kept for the
#: Newton matrices; above it ``B diag(a') Bᵀ`` is formed anew each iteration.
OUTER_BYTES: int = 32_000_000
#: Relative KKT tolerance of the p = 2 solve that starts the Newton iteration for p != 2.
START_RTOL: float = 1e-4
#: Relative KKT tolerance at which the Newton iteration stops (then one more step is taken).
KKT_RTOL: float = 1e-13
#: Relative slack within which a required moment equal to the muscles' capacity is met (rounding).
CAPACITY_RTOL: float = 1e-12
#: Relative band residual above which a frame the solve calls optimal is not (``solver_error``):
#: an exact answer meets its band to ~1e-15 of the row's moment scale; one made of numbers that
#: under- or overflowed does not (Σ a^p at p ≳ 140, where a^{p−1} of a small activation
#: underflows to 0: every activation 0, the band unmet by the whole moment).
BAND_RTOL: float = 1e-9


@dataclass
class SeparableProblem:
    """The reduced separable problem of a group of frames (see the module docstring).

    Attributes:
        B: ``(n_f, m, n)`` balanced rows (N·m per unit activation).
        lo, hi: ``(n_f, m)`` band (N·m), ``lo <= hi``.
        p: exponent (> 1).
        w: ``(n_f, n)`` weights (> 0).
        lb, ub: ``(n_f, n)`` activation bounds, ``lb <= ub`` (``lb < 0`` for actuators that
            push both ways; the min/max criterion needs ``lb >= 0``).
        reserve_weight: weight of the reserves, or None for none: the L1 penalty ``w Σ|ρ|``
            (per N·m) or, with ``reserve_quadratic``, ``w Σρ²`` (per (N·m)²).
        reserve_quadratic: quadratic instead of L1 reserve penalty.
    """

    B: np.ndarray
    lo: np.ndarray
    hi: np.ndarray
    p: float
    w: np.ndarray
    lb: np.ndarray
    ub: np.ndarray
    reserve_weight: float | None = None
    reserve_quadratic: bool = False

    def __post_init__(self) -> None:
        self.B = np.asarray(self.B, dtype=float)
        n_f, m, n = self.B.shape
        self.lo = _shaped(self.lo, (n_f, m))
        self.hi = _shaped(self.hi, (n_f, m))
        self.w = _shaped(self.w, (n_f, n))
        self.lb = _shaped(self.lb, (n_f, n))
        self.ub = _shaped(self.ub, (n_f, n))
        self.p = float(self.p)
        if not self.p > 1.0:
            raise AllocationError(f"the native separable solver needs p > 1, got p = {self.p:g}")
        _check_finite(self)
        w, lb, ub = _rows(self.w), _rows(self.lb), _rows(self.ub)
        if np.any(w <= 0.0):
            raise AllocationError("native solver: weights must be > 0")
        if np.any(ub < lb):
            raise AllocationError("native solver: activation bounds need lb <= ub")
        if np.any(self.hi < self.lo):
            raise AllocationError("native solver: band needs lo <= hi")
        if self.reserve_quadratic and self.reserve_weight is None:
            raise AllocationError("native solver: a quadratic reserve penalty needs a weight")

    @classmethod
    def trusted(cls, *, B: np.ndarray, lo: np.ndarray, hi: np.ndarray, p: float,
                w: np.ndarray, lb: np.ndarray, ub: np.ndarray,
                reserve_weight: float | None = None,
                reserve_quadratic: bool = False) -> SeparableProblem:
        """Built inside the solver from arrays already checked and of the right shapes
        (``(n_f, m, n)``, ``(n_f, m)``, ``(n_f, n)``, finite, ``lb <= ub``, ``lo <= hi``): no
        validation, no reserves."""
        # (also from the package's own checked float arrays, ``w > 0``, ``p > 1``; reserves
        # then as given)
        obj = cls.__new__(cls)
        obj.__dict__.update(B=B, lo=lo, hi=hi, p=float(p), w=w, lb=lb, ub=ub,
                            reserve_weight=reserve_weight,
                            reserve_quadratic=bool(reserve_quadratic))
        return obj

    @property
    def box(self) -> float | None:
        """The dual box ``|y| <= w`` of L1 reserves (None without them or when quadratic)."""
        return None if self.reserve_quadratic else self.reserve_weight

    @property
    def rq(self) -> float:
        """``ρ = rq·y`` for quadratic reserves (``1/(2w)``), else 0."""
        return 0.5 / self.reserve_weight if self.reserve_quadratic else 0.0

    @property
    def shape(self) -> tuple[int, int, int]:
        """``(n_f, m, n)``."""
        return self.B.shape  # type: ignore[return-value]


#: ``all``/``any`` over every axis as the ufuncs' own reductions (``ndarray.all`` adds a Python
#: layer: a fifth of the call on the small arrays of a frame's checks)
_ALL, _ANY = np.logical_and.reduce, np.logical_or.reduce


def _filled(shape: int | tuple[int, ...], value: float) -> np.ndarray:
    """``np.full(shape, value)`` (float) without its Python layer (a third of the time on the
    small arrays of a frame's checks)."""
    v = np.empty(shape)
    v.fill(value)
    return v


def _shaped(x: object, shape: tuple[int, int]) -> np.ndarray:
    """``x`` as a float array of ``shape`` (broadcast, not copied; as is when it already is)."""
    if isinstance(x, np.ndarray) and x.shape == shape and x.dtype == np.float64:
        return x
    return np.broadcast_to(np.asarray(x, float), shape)


def _rows(x: np.ndarray) -> np.ndarray:
    """The distinct rows of ``x: (n_f, ...)``: its first row alone when it is broadcast over the
    frames (stride 0, e.g. per-column bounds), else ``x`` (for checks: no pass over copies)."""
    if x.ndim >= 2 and x.shape[0] > 1 and x.strides[0] == 0:
        return x[:1]
    return x


def _all_finite(x: np.ndarray) -> bool:
    """Whether every entry is finite: the sum first (one pass; an overflow to inf only sends
    the check to the exact test)."""
    with np.errstate(over="ignore", invalid="ignore"):
        if np.isfinite(np.add.reduce(x, axis=None)):
            return True
    return bool(np.isfinite(x).all())


def _check_finite(prob: SeparableProblem) -> None:
    for name in ("B", "lo", "hi", "w", "lb", "ub"):
        arr = getattr(prob, name)
        if _all_finite(_rows(arr)):
            continue
        bad = ~np.isfinite(arr)
        if bad.any():
            k = int(np.argwhere(bad)[0][0])
            raise AllocationError(f"native solver: {name} is not finite in frame {k}")


@dataclass
class Certificate:
    """Per-frame optimality (or infeasibility) certificate; every array is ``(n_f,)`` unless noted.

    Attributes:
        primal: primal objective (criterion value, plus the reserve penalty).
        dual: dual objective at ``y``.
        gap: ``primal − dual`` (>= 0 up to rounding).
        rel_gap: ``|gap| / max(|primal|, |dual|)`` (0 when both are 0).
        y: ``(n_f, m)`` balance multipliers: d(optimal cost)/d(required moment), per N·m.
        band_residual: largest violation of the band by ``B a + ρ`` (N·m).
        stationarity: largest violation of the muscles' stationarity/bound conditions, relative to
            the muscle's cost scale.
        complementarity: largest ``|y_j|·(distance of row j from its active side)`` (cost units).
        n_saturated: muscles at their upper bound.
        shortfall_joint: for infeasible frames the index of the row that cannot be met, −2 where
            no row alone fails but some together do (``shortfall_weights`` says which), −1 else.
        shortfall_direction: +1 (more positive moment needed), −1, or 0 (rows together).
        required, capacity: the row's required moment and the largest the muscles can make in that
            direction (N·m); for rows together, those of their combination ``w`` (``Σ w_j t_j``,
            ``t_j`` the side of row j that ``w_j`` pushes, against ``max Σ w_j (B a)_j`` over the
            bounds: required > capacity proves the frame infeasible, Farkas); NaN for feasible
            frames.
        shortfall_weights: ``(n_f, m)`` that combination (largest |w_j| = 1; the unit vector
            ``±e_j`` for one row), NaN for feasible frames.
    """

    primal: np.ndarray
    dual: np.ndarray
    gap: np.ndarray
    rel_gap: np.ndarray
    y: np.ndarray
    band_residual: np.ndarray
    stationarity: np.ndarray
    complementarity: np.ndarray
    n_saturated: np.ndarray
    shortfall_joint: np.ndarray
    shortfall_direction: np.ndarray
    required: np.ndarray
    capacity: np.ndarray
    shortfall_weights: np.ndarray

    @classmethod
    def empty(cls, n_f: int, m: int) -> Certificate:
        """All-NaN certificate of ``n_f`` frames with ``m`` rows (its ``(n_f,)`` arrays are rows
        of two blocks: three allocations, not thirteen)."""
        nan = np.full((9, n_f), np.nan)
        ints = np.zeros((3, n_f), dtype=np.int64)
        ints[1] = -1
        obj = cls.__new__(cls)
        obj.__dict__.update(
            primal=nan[0], dual=nan[1], gap=nan[2], rel_gap=nan[3], y=np.full((n_f, m), np.nan),
            band_residual=nan[4], stationarity=nan[5], complementarity=nan[6],
            n_saturated=ints[0], shortfall_joint=ints[1], shortfall_direction=ints[2],
            required=nan[7], capacity=nan[8], shortfall_weights=np.full((n_f, m), np.nan))
        return obj

    def take(self, rows: np.ndarray) -> Certificate:
        """The certificate of the frames ``rows`` only."""
        return Certificate(**{k: getattr(self, k)[rows] for k in self.__dataclass_fields__})

    def put(self, idx: np.ndarray, other: Certificate) -> None:
        """Copy ``other`` (of ``len(idx)`` frames) into the frames ``idx``."""
        for name in self.__dataclass_fields__:
            getattr(self, name)[idx] = getattr(other, name)


@dataclass
class NativeOutcome:
    """Solution of a group of frames.

    Attributes:
        a: ``(n_f, n)`` activations (NaN where not solved).
        rho: ``(n_f, m)`` reserves (0 without reserves; NaN where not solved).
        status: ``(n_f,)`` one of ``optimal``, ``infeasible``, ``solver_error``.
        iterations: ``(n_f,)`` Newton iterations (0 for the closed form).
        certificate: the per-frame :class:`Certificate`.
        beta: ``(n_f,)`` min/max optimum β* (NaN for the separable criteria).
    """

    a: np.ndarray
    rho: np.ndarray
    status: np.ndarray
    iterations: np.ndarray
    certificate: Certificate
    beta: np.ndarray | None = None


# ---------------------------------------------------------------------------------------------
# Building blocks: a(c), its derivative, the conjugate ψ(c), the dual h(y)
# ---------------------------------------------------------------------------------------------
def _bty(B: np.ndarray, y: np.ndarray) -> np.ndarray:
    """``(Bᵀy)`` per frame: ``B: (n_f, m, n)``, ``y: (n_f, m)`` -> ``(n_f, n)``."""
    if B.shape[1] == 1:
        return B[:, 0, :] * y
    return np.einsum("fjn,fj->fn", B, y)


#: muscles from which ``B diag(d) Bᵀ`` is a batched matrix product rather than an ``einsum``
_BLAS_MIN_N: int = 64


def _bdbt(B: np.ndarray, d: np.ndarray) -> np.ndarray:
    """``B diag(d) Bᵀ`` per frame: ``B: (n_f, m, n)``, ``d: (n_f, n)`` (or broadcastable) ->
    ``(n_f, m, m)``. From :data:`_BLAS_MIN_N` muscles on a batched matrix product (several times
    faster than the 3-operand ``einsum``, which is kept below: the same rounding as before on
    small problems, where the product gains little)."""
    if B.shape[2] < _BLAS_MIN_N:
        return np.einsum("fjn,fn,fkn->fjk", B, np.broadcast_to(d, B[:, 0, :].shape), B)
    H = np.matmul(B * np.asarray(d)[..., None, :], B.transpose(0, 2, 1))
    return 0.5 * (H + H.transpose(0, 2, 1))


def _ba(B: np.ndarray, a: np.ndarray) -> np.ndarray:
    """``(B a)`` per frame: ``B: (n_f, m, n)``, ``a: (n_f, n)`` -> ``(n_f, m)``."""
    if B.shape[1] == 1:
        return (B[:, 0, :] * a).dot(np.ones(B.shape[2]))[:, None]
    return np.einsum("fjn,fn->fj", B, a)


def _pow(x: np.ndarray, e: float) -> np.ndarray:
    """``x ** e`` by multiplication or a square root for the common exponents (numpy's float
    power is ~10x slower; the results differ only in the last bit)."""
    if e == 1.0:
        return x
    if e == 2.0:
        return x * x
    if e == 3.0:
        return x * x * x
    if e == 0.5:
        return np.sqrt(x)
    if e == 1.5:
        return x * np.sqrt(x)
    return x**e


def _pick(x: np.ndarray, j: np.ndarray) -> np.ndarray:
    """``x[k, j[k]]`` for every row ``k``."""
    return x[np.arange(x.shape[0]), j]


def _gather(x: np.ndarray, order: np.ndarray) -> np.ndarray:
    """``x[k, order[k]]`` row by row (``take_along_axis`` along axis 1)."""
    return x[np.arange(x.shape[0])[:, None], order]


def _act(c: np.ndarray, w: np.ndarray, lb: np.ndarray, ub: np.ndarray, p: float
         ) -> tuple[np.ndarray, np.ndarray]:
    """``a(c)`` and ``da/dc`` (zero where a bound is active, and at c = 0 for p > 2)."""
    q = 1.0 / (p - 1.0)
    if p == 2.0:
        raw = c / (2.0 * w)
        d_raw = np.broadcast_to(1.0 / (2.0 * w), c.shape)
    else:
        raw = np.sign(c) * _pow(np.abs(c) / (p * w), q)
        nz = c != 0.0
        with np.errstate(divide="ignore", invalid="ignore"):
            d_raw = np.where(nz, q * raw / np.where(nz, c, 1.0), 0.0)
    a = np.minimum(np.maximum(raw, lb), ub)  # (np.clip's numbers, without its wrapper)
    free = (raw > lb) & (raw < ub)
    return a, np.where(free, d_raw, 0.0)


def _act_only(c: np.ndarray, w: np.ndarray, lb: np.ndarray, ub: np.ndarray, p: float
              ) -> np.ndarray:
    """``a(c)`` alone (as :func:`_act`, without the derivative)."""
    if bool(_ALL(_rows(lb) == 0.0, axis=None)):  # muscles: min((max(c, 0)/(p w))^q, ub), the
        # same values
        return np.minimum(_pow(np.maximum(c, 0.0) / (p * _rows(w)), 1.0 / (p - 1.0)), ub)
    if p == 2.0:
        raw = c / (2.0 * w)
    else:
        raw = np.sign(c) * _pow(np.abs(c) / (p * w), 1.0 / (p - 1.0))
    return np.minimum(np.maximum(raw, lb), ub)


def _ell(y: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    return np.where(y >= 0.0, lo * y, hi * y)


def _dual_value(y: np.ndarray, prob: SeparableProblem, c: np.ndarray, a: np.ndarray
                ) -> np.ndarray:
    """``h(y)`` per frame given ``c = Bᵀy`` and ``a = a(c)``."""
    psi = c * a - prob.w * _pow(np.abs(a), prob.p)
    h = _ell(y, prob.lo, prob.hi).sum(axis=-1) - psi.sum(axis=-1)
    if prob.rq:  # min over ρ of w ρ² − y ρ = −y²/(4w)
        h = h - 0.5 * prob.rq * (y * y).sum(axis=-1)
    return h


def _row_gradient(y: np.ndarray, s: np.ndarray, lo: np.ndarray, hi: np.ndarray
                  ) -> np.ndarray:
    """The (one-sided) gradient of ``h`` along each row: ``lo − s`` above 0, ``hi − s`` below,
    and at 0 the side the ascent leaves by (0 if the row sits inside the band)."""
    gp = lo - s
    gm = hi - s
    at0 = np.where(gp > 0.0, gp, np.where(gm < 0.0, gm, 0.0))
    return np.where(y > 0.0, gp, np.where(y < 0.0, gm, at0))


def _project(y: np.ndarray, y_ref: np.ndarray, step: np.ndarray, wr: float | None) -> np.ndarray:
    """Keep each row in the orthant of ``y_ref`` (or of the step's sign where ``y_ref`` is 0) and
    in ``[−w_r, w_r]``."""
    sign = np.where(y_ref != 0.0, np.sign(y_ref), np.sign(step))
    y = np.where(sign > 0.0, np.maximum(y, 0.0), np.where(sign < 0.0, np.minimum(y, 0.0), 0.0))
    if wr is not None:
        y = np.clip(y, -wr, wr)
    return y


def _row_extremes(B: np.ndarray, lb: np.ndarray, ub: np.ndarray
                  ) -> tuple[np.ndarray, np.ndarray]:
    """The least and the largest ``(B a)_j`` over ``lb <= a <= ub``, each ``(n_f, m)`` (N·m)."""
    lb3, ub3 = lb[:, None, :], ub[:, None, :]
    return (np.where(B > 0, B * lb3, B * ub3).sum(axis=2),
            np.where(B > 0, B * ub3, B * lb3).sum(axis=2))


def _row_scale(prob: SeparableProblem) -> np.ndarray:
    """``(n_f, m)`` moment scale of each row (N·m) for the relative KKT tolerance: the larger of
    its largest single-muscle moment and its band."""
    amax = np.maximum(np.maximum(np.abs(prob.ub), np.abs(prob.lb)), 1e-300).max(axis=1)
    scale = np.maximum(np.abs(prob.B).max(axis=2) * amax[:, None],
                       np.maximum(np.abs(prob.lo), np.abs(prob.hi)))
    return np.maximum(scale, 1e-300)


def moment_scale(B: np.ndarray, a: np.ndarray, lo: np.ndarray, hi: np.ndarray,
                 rho: np.ndarray | None = None) -> np.ndarray:
    """``(n_f,)`` the rounding scale of the rows' moments at ``a`` (N·m), for a band residual's
    relative test: over the rows, the largest ``Σ_i |B_ji a_i| (+ |ρ_j|) + max(|lo_j|, |hi_j|)``
    — the terms the row's moment sums, so a muscle at ``a = 0`` adds nothing however large its
    arm (against ``max|B| max|a|``, one arm of 1e12 N·m had cleared a band missed by 3.8 N·m).

    Args:
        B: ``(n_f, m, n)`` balanced rows (N·m per unit activation).
        a: ``(n_f, n)`` activations (a frame with NaN gets NaN: it is not certified).
        lo, hi: ``(n_f, m)`` the band (N·m).
        rho: ``(n_f, m)`` reserves (N·m), or None for none.
    """
    scale = np.einsum("fjn,fn->fj", np.abs(B), np.abs(a)) + np.maximum(np.abs(lo), np.abs(hi))
    if rho is not None:
        scale = scale + np.abs(rho)
    return scale[:, 0] if scale.shape[1] == 1 else scale.max(axis=1, initial=0.0)


def relative_gap(primal: np.ndarray, dual: np.ndarray) -> np.ndarray:
    """``|primal − dual| / max(|primal|, |dual|)``; 0 where both are 0, NaN where either is."""
    denom = np.maximum(np.abs(primal), np.abs(dual))
    with np.errstate(invalid="ignore"):
        return np.where(denom > 0.0, np.abs(primal - dual) / np.where(denom > 0, denom, 1.0),
                        np.where(np.isfinite(denom), 0.0, np.nan))


# ---------------------------------------------------------------------------------------------
# Separable problem, m = 1: exact root by sort + prefix sums
# ---------------------------------------------------------------------------------------------
def _single_row_root(prob: SeparableProblem) -> tuple[np.ndarray, np.ndarray]:
    """``y: (n_f, 1)`` and ``feasible: (n_f,)`` for one balanced row (closed form).

    For a target ``t`` on the side the row must reach (``lo`` if the moment at ``a = clip(0, lb,
    ub)`` is below it, ``hi`` if above, else ``y = 0``), each muscle is mirrored onto that
    direction σ: ``b_i = sign(σB_i) a_i`` adds ``|B_i| b_i`` and follows
    ``b_i(y) = clip((y|B_i|/(p w_i))^{1/(p−1)}, lb'_i, ub'_i)`` (``[lb', ub'] = [lb, ub]`` if
    ``σB_i > 0``, else ``[−ub, −lb]``). Between the breakpoints ``y_i^lo = p w_i
    max(lb'_i, 0)^{p−1}/|B_i|`` and ``y_i^hi = p w_i ub'_i^{p−1}/|B_i|`` the sum is
    ``S + K y^{1/(p−1)}``.
    """
    lb_r = _rows(prob.lb)
    if (not prob.rq and prob.B.shape[2] and bool(_ALL(lb_r == 0.0, axis=None))
            and bool(_ALL(_rows(prob.ub) >= 0.0, axis=None))):
        return _single_row_root_from_zero(prob)
    return _single_row_root_general(prob)


def _single_row_root_general(prob: SeparableProblem) -> tuple[np.ndarray, np.ndarray]:
    """:func:`_single_row_root` for any bounds and reserves (``2n`` events)."""
    B = prob.B[:, 0, :]
    lo, hi = prob.lo[:, 0], prob.hi[:, 0]
    p, w, lb, ub = prob.p, prob.w, prob.lb, prob.ub
    q = 1.0 / (p - 1.0)
    n_f, n = B.shape
    ne = 2 * n
    # (np.minimum/np.maximum rather than np.clip: the same values, a fraction of the overhead
    # on these small arrays)
    # at y = 0 every activation sits at clip(0, lb, ub)
    s0 = (B * np.minimum(np.maximum(lb, 0.0), ub)).sum(axis=1)
    sigma = np.where(s0 < lo, 1.0, np.where(s0 > hi, -1.0, 0.0))
    target = np.where(sigma > 0, lo, np.where(sigma < 0, hi, s0))
    # mirror every muscle onto the direction σ: b = sign(σB) a >= 0 helps by |B| b, bounds
    # [lb', ub'] = [lb, ub] if σB > 0 else [−ub, −lb]; b(y) = clip((y|B|/(p w))^q, lb', ub')
    sb = sigma[:, None] * B
    pos = sb > 0.0
    nz = sb != 0.0
    absb = np.where(nz, np.abs(sb), 1.0)
    lbm = np.where(pos, lb, -ub)
    ubm = np.where(pos, ub, -lb)
    b0 = np.minimum(np.maximum(lbm, 0.0), ubm)
    start = np.maximum(lbm, 0.0)
    helps = nz & (ubm > start)
    need = sigma * (target - s0)  # >= 0: extra moment to make in the direction σ
    # breakpoints in y >= 0 (the dual magnitude)
    pw = p * w
    y_lo = np.where(helps, pw * _pow(start, p - 1.0) / absb, np.inf)
    y_hi = np.where(helps, pw * _pow(np.where(helps, ubm, 1.0), p - 1.0) / absb, np.inf)
    kk = np.where(helps, absb * _pow(absb / pw, q), 0.0)  # |B| (|B|/(p w))^q
    cap = np.where(helps, absb * (ubm - b0), 0.0).sum(axis=1)  # largest extra moment
    feasible = (need <= cap * (1.0 + CAPACITY_RTOL)) | (sigma == 0)
    need_full = need
    need = np.minimum(need, cap)  # met at capacity: every helping muscle at its bound
    # events: a muscle becomes free at y_lo (adds K y^q, minus its start) and saturates at y_hi;
    # the moment already made by b0 - start is added at the first (a muscle with lb' < 0 < ub'
    # starts at b0 = 0)
    ev_y = np.concatenate([y_lo, y_hi], axis=1)  # (n_f, 2n)
    ev_dk = np.concatenate([kk, -kk], axis=1)
    ev_ds = np.concatenate([np.where(helps, -absb * start + absb * (start - b0), 0.0),
                            np.where(helps, absb * ubm, 0.0)], axis=1)
    # sorted by event, gathered through one flat index (row k's entries start at k·2n)
    row0 = (np.arange(n_f) * ne)[:, None]
    flat = np.argsort(ev_y, axis=1, kind="stable") + row0
    ys = ev_y.take(flat)
    k_after = np.cumsum(ev_dk.take(flat), axis=1)
    s_after = np.cumsum(ev_ds.take(flat), axis=1)
    # extra moment at each event point (after the event): s_after + k_after y^q (finite ys only)
    fin = np.isfinite(ys)
    with np.errstate(invalid="ignore"):
        val = np.where(fin, s_after + k_after * _pow(np.where(fin, ys, 0.0), q), np.inf)
    # the root lies after the last event whose value is < need
    j = np.count_nonzero(val < need[:, None], axis=1) - 1  # last event below (−1: before all)
    started = j >= 0
    at_j = np.maximum(j, 0) + row0[:, 0]
    s_j = np.where(started, s_after.take(at_j), 0.0)
    k_j = np.where(started, k_after.take(at_j), 0.0)
    with np.errstate(divide="ignore", invalid="ignore"):
        ymag = np.where(k_j > 0.0, _pow((need - s_j) / np.where(k_j > 0, k_j, 1.0), p - 1.0),
                        np.nan)
    # no free muscle on the segment: the value jumps there, so the root is the next event itself
    y_next = ys.take(np.minimum(j + 1, ne - 1) + row0[:, 0])
    ymag = np.where(np.isfinite(ymag), ymag, y_next)
    # the root lies in [ys_j, ys_{j+1}]; past the last event every helping muscle is at ub
    y_j = np.where(started, ys.take(at_j), 0.0)
    ymag = np.minimum(np.maximum(ymag, y_j),
                      np.where(np.isfinite(y_next) & (j + 1 < ne), y_next, y_j))
    ymag = np.where(feasible, ymag, np.inf)
    ymag = np.where(sigma == 0, 0.0, ymag)
    if prob.rq:  # the root of extra(y) + rq·y = need: bracketed by the events, then bisected
        ymag = _root_with_quadratic_reserve(ys, val, s_after, k_after, need_full, q, prob.rq)
        ymag = np.where(sigma == 0, 0.0, ymag)
        feasible = np.ones(n_f, dtype=bool)
    elif prob.reserve_weight is not None:
        ymag = np.minimum(ymag, prob.reserve_weight)
        feasible = np.ones(n_f, dtype=bool)
    ymag = np.where(feasible, ymag, np.nan)
    return (sigma * ymag)[:, None], feasible


#: Muscles up to which the one-row root takes its prefix sums as a product by a triangle of
#: ones (``n²`` per frame) rather than by ``np.cumsum`` (slow on short rows)
_PREFIX_MATMUL_MAX_N: int = 64


def _single_row_root_from_zero(prob: SeparableProblem) -> tuple[np.ndarray, np.ndarray]:
    """:func:`_single_row_root` when every ``lb`` is 0 (muscles), without quadratic reserves:
    every helping muscle is free from ``y = 0`` on, so only the ``n`` saturation events are
    sorted (the general method sorts ``2n``: each muscle's start, here all at 0, and its
    saturation). The same root as the general method, to rounding (the sums are taken in
    another order); written with few numpy calls, since at the sizes of a joint (tens of
    muscles, tens to hundreds of frames) their count, not the arithmetic, sets the time."""
    B = prob.B[:, 0, :]
    lo, hi = prob.lo[:, 0], prob.hi[:, 0]
    p = prob.p
    q = 1.0 / (p - 1.0)
    n_f, n = B.shape
    w_r, ub_r = _rows(prob.w), _rows(prob.ub)  # (1, n) for per-column values
    # the side the row must reach from its moment 0 at a = 0: up (lo > 0), down (hi < 0) or
    # neither (lo <= 0 <= hi: y = 0); lo <= hi, so at most one of the two terms is != 0
    t = np.maximum(lo, 0.0) + np.minimum(hi, 0.0)
    sigma = np.sign(t) + 0.0  # (+ 0.0: no −0.0 where t = −0.0)
    need = np.abs(t)  # extra moment to make along σ
    # |B| of the muscles that help (σB > 0; a muscle with σB < 0 stays at 0), else 0
    absb = np.maximum(B * sigma[:, None], 0.0)
    pw = p * w_r
    c_hi = pw * _pow(ub_r, p - 1.0)  # |B| y at which a helping muscle saturates
    if not bool(_ALL(ub_r > 0.0, axis=None)):  # a muscle held at 0 never helps
        absb = absb * (ub_r > 0.0)
        c_hi = np.where(ub_r > 0.0, c_hi, 1.0)
    # (one block for both: sorted and summed together below)
    full_kk = np.empty((2, n_f, n))
    full = np.multiply(absb, ub_r, out=full_kk[0])  # its moment at the bound
    # |B| (|B|/(p w))^q: its moment is kk y^q while free
    kk = np.multiply(absb, _pow(absb / pw, q), out=full_kk[1])
    ones = _filled(n, 1.0)  # (row sums as matrix–vector products: several times faster)
    cap = full.dot(ones)  # the largest extra moment
    k_tot = kk.dot(ones)
    feasible = need <= cap * (1.0 + CAPACITY_RTOL)
    need = np.minimum(need, cap)  # met at capacity: every helping muscle at its bound
    with np.errstate(divide="ignore", invalid="ignore"):
        y_hi = c_hi / absb  # the saturations (inf: a muscle that does not help)
        row0 = np.arange(0, n_f * n, n)[:, None]
        flat = np.argsort(y_hi, axis=1, kind="stable") + row0
        ys = y_hi.take(flat)
        # the prefix sums of the sorted moments at the bound and of the K, together: up to
        # _PREFIX_MATMUL_MAX_N muscles one product by the upper triangle of ones (the sums of
        # np.cumsum, in its order, at a fraction of its time on rows this short)
        srt = full_kk.reshape(2, n_f * n).take(flat, axis=1).reshape(2 * n_f, n)
        if n <= _PREFIX_MATMUL_MAX_N:
            ar = np.arange(n)
            prefix = srt @ np.less_equal.outer(ar, ar).astype(np.float64)
        else:
            prefix = np.cumsum(srt, axis=1)
        s_after = prefix[:n_f]
        k_after = np.maximum(k_tot[:, None] - prefix[n_f:], 0.0)
        # the moment made at each saturation (NaN after the helping muscles: never below)
        val = s_after + k_after * _pow(ys, q)
        # the root lies after the last saturation whose moment is below the need (−1: before
        # every one, where every helping muscle is free: S = 0, K = ΣK)
        j = (val < need[:, None]).dot(ones).astype(np.int64) - 1
        started = j >= 0
        at_j = np.maximum(j, 0) + row0[:, 0]
        s_j = s_after.take(at_j) * started
        k_j = np.where(started, k_after.take(at_j), k_tot)
        y_j = np.where(started, ys.take(at_j), 0.0)
        # on the segment S + K y^q = need; no free muscle there (K = 0, NaN): the segment start
        ymag = _pow((need - s_j) / k_j, p - 1.0)
        # the next saturation (after the last, j = n − 1: that one, y_j itself) bounds the
        # segment; past the helping muscles' (inf) the segment start does
        y_nx = ys.take(np.minimum(j + 1, n - 1) + row0[:, 0])
        upper = np.where(y_nx < np.inf, y_nx, y_j)
        ymag = np.fmin(np.fmax(ymag, y_j), upper)
    if prob.reserve_weight is not None:  # L1 reserves: the reserve makes what is beyond reach
        if not bool(_ALL(feasible)):
            ymag = np.where(feasible, ymag, np.inf)
        ymag = np.minimum(ymag, prob.reserve_weight)
        feasible = np.ones(n_f, dtype=bool)
    elif not bool(_ALL(feasible)):
        ymag = np.where(feasible, ymag, np.nan)
    return (sigma * ymag)[:, None], feasible


def _root_with_quadratic_reserve(ys: np.ndarray, val: np.ndarray, s_after: np.ndarray,
                                 k_after: np.ndarray, need: np.ndarray, q: float, rq: float
                                 ) -> np.ndarray:
    """``y >= 0`` with ``extra(y) + rq y = need``: the segment from the events (where the
    increasing left side passes ``need``), then bisection to rounding on ``S + K y^q + rq y``."""
    n_f, ne = ys.shape
    fin = np.isfinite(ys)
    tot = np.where(fin, val + rq * np.where(fin, ys, 0.0), np.inf)
    j = (tot < need[:, None]).sum(axis=1) - 1
    jj = np.clip(j, 0, ne - 1)
    s_j = np.where(j >= 0, _pick(s_after, jj), 0.0)
    k_j = np.where(j >= 0, _pick(k_after, jj), 0.0)
    y_lo = np.where(j >= 0, _pick(ys, jj), 0.0)
    nxt = np.take_along_axis(ys, np.clip(j + 1, 0, ne - 1)[:, None], axis=1)[:, 0]
    # past the last event the left side grows at least as rq y: a finite upper bracket
    y_hi = np.where((j + 1 < ne) & np.isfinite(nxt), nxt, y_lo + np.maximum(need, 0.0) / rq)
    y_lo = np.where(np.isfinite(y_lo), y_lo, 0.0)
    for _ in range(200):
        mid = 0.5 * (y_lo + y_hi)
        f = s_j + k_j * mid**q + rq * mid - need
        y_lo = np.where(f < 0.0, mid, y_lo)
        y_hi = np.where(f < 0.0, y_hi, mid)
        if np.all(y_hi - y_lo <= 4e-16 * np.maximum(y_hi, 1e-300)):
            break
    return 0.5 * (y_lo + y_hi)


# ---------------------------------------------------------------------------------------------
# Separable problem, any m: projected Newton on the dual
# ---------------------------------------------------------------------------------------------
def _initial_y(prob: SeparableProblem) -> np.ndarray:
    """A start from the p = 2 dual with every muscle free: ``(B W⁻¹ Bᵀ/2) y = t``."""
    n_f, m, n = prob.shape
    s0 = _ba(prob.B, np.clip(0.0, prob.lb, prob.ub))
    t = np.where(s0 < prob.lo, prob.lo, np.where(s0 > prob.hi, prob.hi, s0)) - s0
    H = _bdbt(prob.B, 0.5 / prob.w)
    H = H + np.eye(m)[None] * (1e-12 * np.trace(H, axis1=1, axis2=2)[:, None, None] + 1e-300
                               + prob.rq)
    y = np.linalg.solve(H, t[:, :, None])[:, :, 0]
    # dependent rows (rank-deficient B, more rows than muscles): the regularised solve blows up
    # along the null space (|y| ~ 1/1e-12 where the targets are not consistent), from where the
    # Newton iteration would walk back in constant steps; the least-norm solution instead
    big = (np.abs(y).max(axis=1) * np.trace(H, axis1=1, axis2=2)
           > 1e6 * (np.abs(t).max(axis=1) + 1e-300))
    if m > 1 and big.any():
        ev, V = np.linalg.eigh(H[big])
        inv = np.where(ev > 1e-10 * ev[:, -1:], 1.0 / np.where(ev > 0, ev, 1.0), 0.0)
        y[big] = np.einsum("fjk,fk->fj", V, inv * np.einsum("fjk,fj->fk", V, t[big]))
    if prob.box is not None:
        y = np.clip(y, -prob.box, prob.box)
    return y


def _newton(prob: SeparableProblem, y: np.ndarray, *, rtol: float = KKT_RTOL, polish: int = 1
            ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Projected Newton ascent on ``h`` from ``y``; returns ``y``, converged flag, iterations.

    A frame stops once its relative KKT residual is ``<= rtol`` and ``polish`` more steps have
    been taken (the default: :data:`KKT_RTOL` and one exact step with the active sets settled;
    a start for another problem, :func:`_start_from_p2`, takes a looser ``rtol`` and none)."""
    n_f, m, n = prob.shape
    wr = prob.box
    rq = prob.rq
    scale = _row_scale(prob)
    active = np.arange(n_f)
    conv = np.zeros(n_f, dtype=bool)
    iters = np.zeros(n_f, dtype=np.int64)
    extra = np.zeros(n_f, dtype=np.int64)  # polishing steps taken after the tolerance is met
    eye = np.eye(m)[None]
    sub = _Sub(prob, active)
    BB = None
    if n_f * m * m * n * 8 <= OUTER_BYTES:
        # the row products B_j B_k once: each iteration's B diag(a') Bᵀ is then one batched
        # matrix-vector product (several times faster than the 3-operand einsum); rows of
        # finished frames stay (a' = 0 there) until they are half of them
        BB = (sub.B[:, :, None, :] * sub.B[:, None, :, :]).reshape(n_f, m * m, n)
        bb_of = np.arange(n_f)  # the row of BB of each active frame
    sc = scale
    ys = _dual_scale(prob)
    ya = y.copy()
    # h, c = Bᵀy, a(c) and da/dc at the current iterate: from the accepted line-search trial
    # after the first iteration (the same numbers, not computed again)
    c = _bty(sub.B, ya)
    a, d = _act(c, sub.w, sub.lb, sub.ub, prob.p)
    h0 = _dual_value(ya, sub, c, a)
    force = np.zeros(n_f, dtype=bool)
    floor = np.zeros(n_f, dtype=bool)
    kinked = prob.p == 2.0 and m > 1
    band = (sub.lo < sub.hi) if m > 1 else None
    for n_iter in range(MAX_ITER):
        s = _ba(sub.B, a) + rq * ya  # the band sees B a + ρ
        g = _row_gradient(ya, s, sub.lo, sub.hi)
        fixed = (ya == 0.0) & (g == 0.0)
        if wr is not None:
            fixed |= ((ya >= wr) & (g > 0.0)) | ((ya <= -wr) & (g < 0.0))
        gf = np.where(fixed, 0.0, g)
        kkt = np.abs(gf / sc).max(axis=1) if m else np.zeros(active.size)
        done = kkt <= rtol
        extra[active[done]] += 1
        iters[active] += 1
        # after the tolerance is met take one more exact step (active sets settled), then stop;
        # a frame whose whole Newton step no longer moves y at all (below its rounding) has
        # reached the floor of its conditioning (a few 1e-13 on a thin min/max face) and stops
        finished = (done & (extra[active] > polish)) | floor
        if finished.any():
            y[active[finished]] = ya[finished]
            conv[active[finished]] = True
            keep = ~finished
            active, ya, c, a, gf, fixed, d, sc, h0, kkt, done, force = (
                active[keep], ya[keep], c[keep], a[keep], gf[keep], fixed[keep], d[keep],
                sc[keep], h0[keep], kkt[keep], done[keep], force[keep])
            floor = floor[keep]
            if band is not None:
                band = band[keep]
            sub = sub.take(keep)
            if BB is not None:
                bb_of = bb_of[keep]
        if active.size == 0:
            break
        dh = d
        if kinked and n_iter > 4:  # (converging frames are done by then)
            # p = 2: a muscle on the kink where it meets a bound (c_i = 2 w b to rounding; the
            # optimum of a degenerate face, a bound with a zero multiplier) counts as free in
            # the Newton matrix, the element of the generalised Jacobian that keeps it regular
            bk = 2.0 * sub.w * np.maximum(np.abs(sub.lb), np.abs(sub.ub))
            on_kink = ((d == 0.0) & (sub.ub > sub.lb)
                       & ((np.abs(c - 2.0 * sub.w * sub.lb) <= 1e-12 * bk)
                          | (np.abs(c - 2.0 * sub.w * sub.ub) <= 1e-12 * bk)))
            if on_kink.any():
                dh = np.where(on_kink, 0.5 / sub.w, d)
        if BB is not None:
            if 2 * active.size < BB.shape[0]:
                BB, bb_of = BB[bb_of], np.arange(active.size)
            if bb_of.size == BB.shape[0]:
                H = np.matmul(BB, dh[:, :, None]).reshape(active.size, m, m)
            else:
                dd = np.zeros((BB.shape[0], n, 1))
                dd[bb_of, :, 0] = dh
                H = np.matmul(BB, dd)[bb_of].reshape(active.size, m, m)
        else:
            H = _bdbt(sub.B, dh)
        tr = np.trace(H, axis1=1, axis2=2)
        # Levenberg–Marquardt damping proportional to the relative residual: vanishes at the
        # solution (quadratic convergence) and keeps steps finite where rows are dependent
        # (Yamashita & Fukushima 2001)
        mu = (1e-14 + np.minimum(kkt, 1.0) ** 2) * tr / max(m, 1) + 1e-300
        if rq:
            H = H + eye * rq
        # band rows on their way to y = 0 (the ascent pushes y_j towards 0 and a diagonal
        # Newton step would cross it; not equalities, whose dual is smooth there) are taken out
        # of the Newton system and sent to 0 (Bertsekas' ε-active set, 1982): with more rows
        # than the free muscles can serve (dependent rows) the rest is then a regular system,
        # not a singular one whose null direction stalls the line search
        rhs = gf
        if m > 1:
            hd = np.diagonal(H, axis1=1, axis2=2)
            near = (ya * gf < 0.0) & (np.abs(ya) * hd <= np.abs(gf)) & band
            if near.any():
                fixed = fixed | near
                rhs = np.where(near, -2.0 * ya, gf)
        if fixed.any():
            # (the damping only on the rows kept: a row sent to 0 takes its whole step)
            H = np.where(fixed[:, :, None] | fixed[:, None, :], 0.0, H)
            H = H + eye * np.where(fixed, 1.0, mu[:, None])[:, :, None]
        else:
            H = H + eye * mu[:, None, None]
        # no curvature in some direction (every muscle of a row at a bound): the dual is linear
        # there, so the step is long and the line search brings it back to the next breakpoint
        flat = tr <= 0.0
        if flat.any():
            H[flat] += eye[0] * 1e-14 * np.maximum(
                (sub.B[flat] ** 2 / sub.w[flat][:, None, :]).sum(axis=2).max(axis=1),
                1e-300)[:, None, None]
        step = np.linalg.solve(H, rhs[:, :, None])[:, :, 0]
        # a step no longer than 10x the current multipliers (or their natural scale)
        radius = 10.0 * np.maximum(np.abs(ya).max(axis=1), ys[active])
        big = np.abs(step).max(axis=1)
        t = np.where(big > radius, radius / np.where(big > radius, big, 1.0), 1.0)
        # a step the damping has set (H singular along it: the dual is linear there until the
        # next kink, e.g. a muscle at a bound with a zero multiplier on a degenerate face) goes
        # on to that kink, instead of creeping at the damping's pace
        # (the damping is ~kkt² of H's scale: where kkt is small and it still sets the step,
        # the step follows a null direction of H)
        damped = (kkt <= 1e-2) & (mu * big > 0.1 * np.abs(rhs).max(axis=1))
        if damped.any():
            di = np.flatnonzero(damped)
            t_k = _next_kink(sub.take(di), ya[di], step[di], c[di])
            t[di] = np.where(t_k > 1.0, np.minimum(t_k, radius[di] / np.maximum(big[di],
                                                                                 1e-300)),
                             t[di])
        y_before = ya
        ya, c, a, d, h0, stuck = _line_search(sub, ya, step, t, gf, h0, c, a, d, wr,
                                              done | force)
        # an accepted (or forced) step that leaves y as it was: the floor (see above)
        low = kkt <= 1e-9
        if low.any():
            floor = low & np.all(ya == y_before, axis=1)
            if stuck is not None:
                floor &= force | ~stuck
        else:
            floor = low
        # no trial accepted close to the solution: the step's gain is below the rounding of h
        # (its terms, ~|y||lo|, can be 100x h), which the Armijo test reads as a failure; the
        # next step is then taken whole, as the polishing step is
        force = stuck & (kkt <= 1e-6) if stuck is not None else np.zeros(active.size, bool)
    y[active] = ya
    return y, conv, iters


def _next_kink(sub: _Sub, y: np.ndarray, step: np.ndarray, c: np.ndarray) -> np.ndarray:
    """``(n_f,)`` the least ``t > 0`` at which the dual along ``y + t·step`` reaches a kink: a
    muscle's ``c_i`` the value where ``a_i(c)`` meets a bound (``p w sign(b)|b|^{p−1}``), or
    a band row's ``y_j`` 0 (inf if none)."""
    dc = _bty(sub.B, step)
    p, w = sub.p, sub.w
    t = np.full(y.shape[0], np.inf)
    moves = sub.ub > sub.lb
    with np.errstate(divide="ignore", invalid="ignore"):
        for b in (sub.lb, sub.ub):
            bp = p * w * np.sign(b) * _pow(np.abs(b), p - 1.0)
            ahead = moves & ((bp - c) * dc > 0.0)
            t = np.minimum(t, np.where(ahead, (bp - c) / np.where(ahead, dc, 1.0),
                                       np.inf).min(axis=1, initial=np.inf))
        band = (sub.lo < sub.hi) & (y * step < 0.0)
        t = np.minimum(t, np.where(band, -y / np.where(band, step, 1.0),
                                   np.inf).min(axis=1, initial=np.inf))
    return t


#: Step halvings of the backtracking line search evaluated together (one batched pass over
#: the frames whose full step failed, instead of one pass per halving)
BACKTRACK_BATCH: int = 16
#: ... the first of them (most frames need one to three halvings)
BACKTRACK_FIRST: int = 4


def _line_search(sub: _Sub, ya: np.ndarray, step: np.ndarray, t: np.ndarray, gf: np.ndarray,
                 h0: np.ndarray, c: np.ndarray, a: np.ndarray, d: np.ndarray, wr: float | None,
                 exact: np.ndarray) -> tuple[np.ndarray, ...]:
    """Armijo backtracking on ``h`` along the projected ``step`` from ``ya`` (step lengths
    ``t, t/2, t/4, ...``, at most :data:`MAX_BACKTRACK` trials): per frame the first length
    that satisfies the Armijo condition — the full step for every frame first, then the
    halvings of the frames it fails in batches of :data:`BACKTRACK_BATCH` (the same accepted
    step as trying them one by one; a frame none is accepted for stays). The frames ``exact``
    (KKT tolerance met: the polishing step) take the first trial whatever ``h`` does: there its
    change is below the rounding of ``h`` (a few 1e-17 on the gait problem), which the Armijo
    test would read as a failure and halve the one exact step. Returns the new ``y`` and its
    ``h``, ``c = Bᵀy``, ``a(c)``, ``da/dc``, and the frames no trial was accepted for, or only
    one after 20 halvings or more (None if there are none)."""
    p = sub.p
    tol_h = 1e-15 * (np.abs(h0) + 1e-300)
    cand = _project(ya + t[:, None] * step, ya, step, wr)
    c_t = _bty(sub.B, cand)
    a_t, d_t = _act(c_t, sub.w, sub.lb, sub.ub, p)
    h_t = _dual_value(cand, sub, c_t, a_t)
    slope = (gf * (cand - ya)).sum(axis=1)
    ok = (h_t >= h0 + 1e-4 * slope - tol_h) | exact
    if ok.all():
        return cand, c_t, a_t, d_t, h_t, None
    y_new, c_new, a_new, d_new, h_new = ya.copy(), c.copy(), a.copy(), d.copy(), h0.copy()
    y_new[ok], c_new[ok], a_new[ok], d_new[ok], h_new[ok] = (cand[ok], c_t[ok], a_t[ok],
                                                             d_t[ok], h_t[ok])
    todo = np.flatnonzero(~ok)
    tiny: list[np.ndarray] = []
    k0 = 1
    m, n = ya.shape[1], a.shape[1]
    while todo.size and k0 < MAX_BACKTRACK:
        nk = min(BACKTRACK_FIRST if k0 == 1 else BACKTRACK_BATCH, MAX_BACKTRACK - k0)
        nb = todo.size
        # (nb, nk, ·): the nk trials of each frame, the frames' data broadcast along them
        tt = t[todo][:, None] * 0.5 ** np.arange(k0, k0 + nk)
        yt, st = ya[todo][:, None, :], step[todo][:, None, :]
        cand = _project(yt + tt[:, :, None] * st, yt, st, wr)
        c_t = np.einsum("fjn,fkj->fkn", sub.B[todo], cand)
        rep = _Sub.__new__(_Sub)
        for name in ("w", "lb", "ub", "lo", "hi"):
            setattr(rep, name, getattr(sub, name)[todo][:, None, :])
        rep.p, rep.rq = p, sub.rq
        a_t, d_t = _act(c_t, rep.w, rep.lb, rep.ub, p)
        h_t = _dual_value(cand, rep, c_t, a_t)
        slope = (gf[todo][:, None, :] * (cand - yt)).sum(axis=2)
        okm = h_t >= h0[todo][:, None] + 1e-4 * slope - tol_h[todo][:, None]
        cand, c_t, a_t, d_t, h_t = (cand.reshape(nb * nk, m), c_t.reshape(nb * nk, n),
                                    a_t.reshape(nb * nk, n), d_t.reshape(nb * nk, n),
                                    h_t.reshape(nb * nk))
        hit = okm.any(axis=1)
        first = okm[hit].argmax(axis=1)
        pick = np.arange(nb)[hit] * nk + first
        fr = todo[hit]
        if k0 + nk > 20:  # accepted only after 20 halvings or more: a stall
            tiny.append(fr[k0 + first >= 20])
        y_new[fr], c_new[fr], a_new[fr], d_new[fr], h_new[fr] = (cand[pick], c_t[pick],
                                                                 a_t[pick], d_t[pick],
                                                                 h_t[pick])
        todo = todo[~hit]
        k0 += nk
    stuck = None
    if todo.size or tiny:  # no trial accepted, or only a negligible one
        stuck = np.zeros(ya.shape[0], dtype=bool)
        stuck[todo] = True
        for fr in tiny:
            stuck[fr] = True
    return y_new, c_new, a_new, d_new, h_new, stuck


class _Sub:
    """The frames ``idx`` of a :class:`SeparableProblem` (views for the Newton loop)."""

    __slots__ = ("B", "lo", "hi", "w", "lb", "ub", "p", "rq")

    def __init__(self, prob: SeparableProblem | _Sub, idx: np.ndarray) -> None:
        self.B = prob.B[idx]
        self.lo = prob.lo[idx]
        self.hi = prob.hi[idx]
        self.w = prob.w[idx]
        self.lb = prob.lb[idx]
        self.ub = prob.ub[idx]
        self.p = prob.p
        self.rq = prob.rq

    def take(self, keep: np.ndarray) -> _Sub:
        """The frames ``keep`` (bool mask or indices) of this subset."""
        return _Sub(self, keep)


def certify_shortfall(prob: SeparableProblem, bad: np.ndarray, cert: Certificate) -> None:
    """Name the row each infeasible frame cannot meet, by how much (single rows first).

    Args:
        prob: the frames.
        bad: ``(n_f,)`` bool, the infeasible frames.
        cert: their certificate, filled in place (``shortfall_joint``, ``shortfall_direction``,
            ``required``, ``capacity`` N·m) for the frames where one row alone cannot be met.
    """
    if not bad.any():
        return
    lo, hi = prob.lo[bad], prob.hi[bad]
    smin, smax = _row_extremes(prob.B[bad], prob.lb[bad], prob.ub[bad])
    short_up = lo - smax  # > 0: cannot reach lo
    short_dn = smin - hi  # > 0: cannot go below hi
    worst = np.maximum(short_up, short_dn)
    j = np.argmax(worst, axis=1)
    r = np.arange(len(j))
    up = short_up[r, j] >= short_dn[r, j]
    single = worst[r, j] > 0.0
    idx = np.flatnonzero(bad)
    cert.shortfall_joint[idx] = np.where(single, j, -1)
    cert.shortfall_direction[idx] = np.where(single, np.where(up, 1, -1), 0)
    cert.required[idx] = np.where(single, np.where(up, lo[r, j], hi[r, j]), np.nan)
    cert.capacity[idx] = np.where(single, np.where(up, smax[r, j], smin[r, j]), np.nan)
    w = np.zeros((len(idx), lo.shape[1]))
    w[r, j] = np.where(up, 1.0, -1.0)
    w[~single] = np.nan
    cert.shortfall_weights[idx] = w
    for k in np.flatnonzero(~single):  # no row alone: the rows together (a linear program)
        f = idx[k]
        found = _joint_shortfall(prob.B[f], prob.lo[f], prob.hi[f], prob.lb[f], prob.ub[f])
        if found is not None:
            cert.shortfall_weights[f], cert.required[f], cert.capacity[f] = found
            cert.shortfall_joint[f] = -2


def _joint_shortfall(B: np.ndarray, lo: np.ndarray, hi: np.ndarray, lb: np.ndarray,
                     ub: np.ndarray) -> tuple[np.ndarray, float, float] | None:
    """The rows of one frame that cannot be met together: ``(w, required, capacity)`` with
    ``w: (m,)`` the combination (largest |w_j| = 1) from the duals of the least total violation
    ``min Σ (s⁺ + s⁻)`` over ``lo − s⁻ <= B a <= hi + s⁺``, ``lb <= a <= ub`` (HiGHS),
    ``required = Σ_j ℓ_j(w_j)`` (``lo_j w_j`` for ``w_j >= 0``, ``hi_j w_j`` below: the side
    each row is pushed against, :func:`_ell`) and ``capacity = max_a wᵀB a`` over the bounds;
    None when the program finds no violation (the frame is feasible to rounding) or HiGHS
    fails."""
    from scipy.optimize import linprog

    m, n = B.shape
    # x = (a, s_lo, s_hi): −B a − s_lo <= −lo, B a − s_hi <= hi
    a_ub = np.block([[-B, -np.eye(m), np.zeros((m, m))], [B, np.zeros((m, m)), -np.eye(m)]])
    b_ub = np.concatenate([-lo, hi])
    c = np.concatenate([np.zeros(n), np.ones(2 * m)])
    bounds = [(lb[i], ub[i]) for i in range(n)] + [(0.0, None)] * (2 * m)
    res = linprog(c, A_ub=a_ub, b_ub=b_ub, bounds=bounds, method="highs")
    if res.status != 0 or not res.fun > 0.0:
        return None
    mu = np.asarray(res.ineqlin.marginals, float)  # <= 0 for these <= rows
    w = mu[m:] - mu[:m]  # the multiplier of "B a >= lo" less that of "B a <= hi"
    top = np.abs(w).max()
    if not top > 0.0:
        return None
    w = w / top
    required = float(_ell(w, lo, hi).sum())
    cw = w @ B
    capacity = float(np.maximum(cw * lb, cw * ub).sum())
    return w, required, capacity


def certify_separable(prob: SeparableProblem, a: np.ndarray, y: np.ndarray, rho: np.ndarray,
                      *, a_is_a_of_y: bool = False, c: np.ndarray | None = None
                      ) -> Certificate:
    """The certificate of ``(a, ρ)`` with dual ``y`` (all frames of ``prob``).

    Args:
        prob: the frames.
        a: ``(n_f, n)`` activations.
        y: ``(n_f, m)`` balance multipliers (per N·m).
        rho: ``(n_f, m)`` reserves, N·m (zeros without reserves).
        a_is_a_of_y: ``a`` is exactly ``a(y)`` (:func:`_recover`), so the dual's minimiser is
            not computed anew (the same numbers).
        c: ``Bᵀy``, when already computed (:func:`_recover_c`; the same numbers).
    """
    n_f, m, n = prob.shape
    p = prob.p
    lb_r, ub_r, w_r = _rows(prob.lb), _rows(prob.ub), _rows(prob.w)  # (one row when broadcast
    # over the frames, as per-column values are: the same numbers, fewer passes)
    c = _bty(prob.B, y) if c is None else c
    nonneg = (bool(_ALL(lb_r >= 0.0, axis=None)) if a_is_a_of_y
              else bool(_ALL(a >= 0.0, axis=None)))
    x = a if nonneg else np.abs(a)
    xp1 = _pow(x, p - 1.0)
    # |a|^p as |a|^{p−1}|a| where that is the same number (p = 2, 3: products), else a power
    wap = w_r * (xp1 * x if p in (2.0, 3.0) else _pow(x, p))
    ones = _filled(n, 1.0)  # (row sums as matrix–vector products: several times faster)
    primal = muscles = wap.dot(ones)
    if prob.reserve_quadratic:
        primal = primal + prob.reserve_weight * (rho * rho).sum(axis=1)
    elif prob.reserve_weight is not None:
        primal = primal + prob.reserve_weight * np.abs(rho).sum(axis=1)
    one = m == 1  # (one row: its (n_f,) columns, no reductions over rows)
    lo, hi, yy = (prob.lo[:, 0], prob.hi[:, 0], y[:, 0]) if one else (prob.lo, prob.hi, y)
    # ℓ(y) = lo y for y >= 0, hi y below: the smaller of the two (lo <= hi)
    ell = np.minimum(lo * yy, hi * yy)
    if not one:
        ell = np.add.reduce(ell, axis=1)
    s = (prob.B[:, 0, :] * a).dot(ones) if one else _ba(prob.B, a)
    if a_is_a_of_y:  # h(y) with ψ = c a − w|a|^p at a = a(y) (as _dual_value); Σ c a = yᵀ(B a)
        h = ell - ((yy * s if one else (y * s).sum(axis=1)) - muscles)
        dual = h - 0.5 * prob.rq * (y * y).sum(axis=1) if prob.rq else h
    else:
        a_y = _act_only(c, prob.w, prob.lb, prob.ub, p)
        dual = _dual_value(y, prob, c, a_y)
    gap = primal - dual
    with np.errstate(divide="ignore", invalid="ignore"):
        rel = np.abs(gap) / np.maximum(np.abs(primal), np.abs(dual))
        if not math.isfinite(np.add.reduce(rel)):  # 0/0 or NaN somewhere: relative_gap's rules
            rel = relative_gap(primal, dual)  # (elsewhere the same numbers)
    if prob.reserve_weight is not None:  # (without reserves ρ = 0)
        s = s + (rho[:, 0] if one else rho)
    band = np.maximum(np.maximum(lo - s, s - hi), 0.0)
    if not one:
        band = band.max(axis=1) if m else np.zeros(n_f)
    # stationarity: grad = p w sign(a)|a|^{p-1} − c; = 0 where lb < a < ub, >= 0 at lb, <= 0 at ub
    pw = p * w_r
    grad = pw * xp1 - c if nonneg else pw * np.sign(a) * xp1 - c  # (sign 1, or a = 0)
    at_ub = a >= ub_r
    # violated: grad < 0 unless at ub, grad > 0 unless at lb (a column at both: none)
    viol = np.maximum(np.maximum(grad * (a > lb_r), -grad * ~at_ub), 0.0)
    amax = np.maximum(np.maximum(np.abs(ub_r), np.abs(lb_r)), 1e-300)
    cost_scale = np.maximum(pw * _pow(amax, p - 1.0), np.abs(c))
    stat = np.maximum.reduce(viol / cost_scale, axis=1) if n else np.zeros(n_f)
    # |y| times the distance from the side y pushes against (lo for y > 0, hi for y < 0)
    comp = np.abs(yy * (s - np.where(yy > 0, lo, hi)))
    if not one:
        comp = comp.max(axis=1) if m else np.zeros(n_f)
    sat = at_ub if bool(_ALL(ub_r > lb_r, axis=None)) else at_ub & (ub_r > lb_r)
    # (the infeasibility fields: none here)
    nan = _filled((2, n_f), np.nan)
    nan_w = _filled((n_f, m), np.nan)
    ints = np.zeros((2, n_f), dtype=np.int64)
    ints[0] = -1
    cert = Certificate.__new__(Certificate)
    cert.__dict__.update(
        primal=primal, dual=np.asarray(dual, dtype=float), gap=gap,
        rel_gap=np.asarray(rel, dtype=float), y=np.array(y, dtype=float), band_residual=band,
        stationarity=stat, complementarity=comp, n_saturated=sat.dot(ones).astype(np.int64),
        shortfall_joint=ints[0], shortfall_direction=ints[1], required=nan[0],
        capacity=nan[1], shortfall_weights=nan_w)
    return cert


def _recover(prob: SeparableProblem, y: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Activations ``a(y)`` and reserves ``ρ`` (what the band still lacks where |y| = w_r)."""
    return _recover_c(prob, y)[:2]


def _recover_c(prob: SeparableProblem, y: np.ndarray
               ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """:func:`_recover`, and ``c = Bᵀy`` (for the certificate)."""
    c = _bty(prob.B, y)
    a = _act_only(c, prob.w, prob.lb, prob.ub, prob.p)
    rho = np.zeros(y.shape)
    if prob.reserve_quadratic:
        rho = prob.rq * y
    elif prob.reserve_weight is not None:
        s = _ba(prob.B, a)
        wr = prob.reserve_weight
        rho = np.where(y >= wr, np.maximum(prob.lo - s, 0.0),
                       np.where(y <= -wr, np.minimum(prob.hi - s, 0.0), 0.0))
    return a, rho, c


def solve_separable(prob: SeparableProblem, *, y0: np.ndarray | None = None) -> NativeOutcome:
    """Solve every frame of ``prob`` exactly (see the module docstring).

    Args:
        prob: the frames.
        y0: ``(n_f, m)`` optional start for the Newton iteration (e.g. another solver's dual).

    Returns:
        A :class:`NativeOutcome`; ``status`` is ``optimal`` (KKT satisfied to rounding),
        ``infeasible`` (the band cannot be met: the certificate names the row) or ``solver_error``
        (not converged within :data:`MAX_ITER`).
    """
    n_f, m, n = prob.shape
    chunk = min(max(CHUNK_BYTES // max(8 * m * n, 1), 128), CHUNK_FRAMES)
    if m > 1 and n_f > chunk:  # chunks that stay in cache: the cost per frame stays flat
        parts = [solve_separable(_subset(prob, np.arange(k, min(k + chunk, n_f))),
                                 y0=None if y0 is None else y0[k:k + chunk])
                 for k in range(0, n_f, chunk)]
        return _concat(parts)
    status = np.empty(n_f, dtype=object)
    status[:] = "optimal"  # (np.full of a string to object is four times slower)
    iters = np.zeros(n_f, dtype=np.int64)
    newton = False
    if m == 0:
        y = np.zeros((n_f, 0))
        feasible = np.ones(n_f, dtype=bool)
    elif m == 1 and y0 is None:
        y, feasible = _single_row_root(prob)
        if bool(_ALL(feasible)):  # (the usual case: the closed form's answer, certified)
            a, rho, c = _recover_c(prob, y)
            cert = certify_separable(prob, a, y, rho, a_is_a_of_y=True, c=c)
            _band_check(prob, cert, status, a, rho)
            return NativeOutcome(a=a, rho=rho, status=status, iterations=iters,
                                 certificate=cert)
    else:
        newton = True
        feasible = _feasible_rows(prob)
        if y0 is None and prob.p != 2.0:
            y = _start_from_p2(prob, feasible)
        else:
            y = _initial_y(prob) if y0 is None else np.array(y0, dtype=float)
        y = np.where(np.isfinite(y), y, 0.0)
        y[~feasible] = 0.0
        ok_idx = np.flatnonzero(feasible)
        y_ok, conv, it = _newton(_subset(prob, ok_idx), y[ok_idx])
        y[ok_idx] = y_ok
        iters[ok_idx] = it
        notconv = ok_idx[~conv]
        if prob.reserve_weight is None and notconv.size:
            # a diverging dual is the certificate of a jointly infeasible band
            big = np.abs(y[notconv]).max(axis=1) > 1e10 * _dual_scale(prob)[notconv]
            status[notconv[big]] = "infeasible"
            status[notconv[~big]] = "solver_error"
            feasible[notconv[big]] = False
        else:
            status[notconv] = "solver_error"
    all_feasible = bool(feasible.all())
    if not all_feasible:
        status[~feasible] = "infeasible"
    rescued: dict[int, tuple[np.ndarray, np.ndarray, np.ndarray]] = {}
    # (only the Newton iteration leaves frames unconverged)
    rescue = (np.flatnonzero((status == "solver_error") & (not prob.reserve_quadratic))
              if newton else np.zeros(0, dtype=np.int64))
    if rescue.size:
        rescued = _rescue(prob, rescue, y[rescue])
        for k in rescued:
            status[k] = "optimal"
            iters[k] += MAX_ITER
    if newton or not all_feasible:
        good = status == "optimal"
        all_good = bool(good.all())
    else:  # (the closed form: every feasible frame is solved)
        good, all_good = None, True
    a = np.full((n_f, n), np.nan) if not all_good else None
    rho = np.full((n_f, m), np.nan) if not all_good else None
    cert = Certificate.empty(n_f, m) if not all_good else None
    if all_good or good.any():
        sub = prob if all_good else _subset(prob, np.flatnonzero(good))
        a_g, rho_g = _recover(sub, y if all_good else y[good])
        gidx = np.flatnonzero(good) if rescued or not all_good else None
        if rescued:
            for i, k in enumerate(gidx):  # the rescued frames: the active-set answer
                if k in rescued:
                    a_g[i], rho_g[i], y[k] = rescued[k]
        if sub is prob:
            a, rho = a_g, rho_g
            cert = certify_separable(sub, a_g, y, rho_g, a_is_a_of_y=not rescued)
        else:
            a[good], rho[good] = a_g, rho_g
            cert.put(gidx, certify_separable(sub, a_g, y[good], rho_g))
    if all_good or good.any():
        _band_check(prob, cert, status, a, rho)
    if not all_feasible:
        certify_shortfall(prob, ~feasible, cert)  # (the frames marked infeasible above)
        if newton:  # a diverging dual that no row, alone or with others, shows short is no
            # proof (one arm of 1e100 N·m beside others' 30 had diverged a feasible frame)
            unproven = ~feasible & (cert.shortfall_joint == -1)
            status[unproven] = "solver_error"
    return NativeOutcome(a=a, rho=rho, status=status, iterations=iters, certificate=cert)


def _band_check(prob: SeparableProblem, cert: Certificate, status: np.ndarray, a: np.ndarray,
                rho: np.ndarray) -> None:
    """``solver_error`` for the optimal frames whose answer ``a`` (reserves ``rho``) misses its
    band by more than :data:`BAND_RTOL` of the rounding scale of the rows' moments
    (:func:`moment_scale`; first against the band's own size, which clears every exact answer
    at the cost of a few array operations). Their activations are kept, with their certificate,
    for the record; the caller sees the status."""
    band = cert.band_residual
    m = prob.shape[1]
    edge = (np.maximum(np.abs(prob.lo[:, 0]), np.abs(prob.hi[:, 0])) if m == 1 else
            np.maximum(np.abs(prob.lo), np.abs(prob.hi)).max(axis=1, initial=0.0))
    unclear = ~(band <= BAND_RTOL * edge)  # (NaN: unclear)
    if not _ANY(unclear, axis=None):
        return
    idx = np.flatnonzero(unclear & (status == "optimal"))
    if idx.size:
        scale = moment_scale(prob.B[idx], a[idx], prob.lo[idx], prob.hi[idx],
                             rho[idx] if prob.reserve_weight is not None else None)
        status[idx[~(band[idx] <= BAND_RTOL * scale)]] = "solver_error"


def solve_active_set_p2(prob: SeparableProblem, a0: np.ndarray, *, max_iter: int = 50
                        ) -> NativeOutcome:
    """The p = 2 problem by a primal–dual active-set method started from ``a0: (n_f, n)``.

    With the muscles split into free / at ``lb`` / at ``ub`` and the rows into lower-active /
    upper-active / inactive, the KKT conditions are linear: ``a_F = (Bᵀy)_F / (2 w_F)`` and
    ``B_W a = t_W`` give ``(B_W D_F B_Wᵀ) y_W = t_W − B_W a_fixed`` (``D_F = 1/(2w)`` on the free
    muscles). Each iteration solves that system for every frame at once and moves every muscle
    and row whose bound or sign condition fails (Hintermüller, Ito & Kunisch 2002); it stops when
    no set changes, which is an exact KKT point. Used where the dual Newton's start is poor (the
    min/max tie-break with several balanced rows, whose feasible set is thin). Frames whose sets
    still change after ``max_iter`` iterations get ``solver_error``.

    Args:
        prob: the frames; ``prob.p`` must be 2 (else :class:`AllocationError`).
        a0: ``(n_f, n)`` start activations (NaN entries start at ``lb``).
        max_iter: active-set iterations.
    """
    if prob.p != 2.0:
        raise AllocationError("solve_active_set_p2 takes p = 2 only")
    B, lo, hi, w, lb, ub = prob.B, prob.lo, prob.hi, prob.w, prob.lb, prob.ub
    n_f, m, n = B.shape
    wr = prob.reserve_weight
    a0 = np.where(np.isfinite(a0), a0, lb)
    span = np.maximum(ub - lb, 1e-300)
    U = (a0 >= ub - 1e-9 * span) & (ub > lb)
    L = (a0 <= lb + 1e-9 * span) & ~U
    L |= ub <= lb
    s0 = _ba(B, np.clip(0.0, lb, ub))
    side = np.where(s0 < lo, 1, np.where(s0 > hi, -1, 0))  # +1 lower-active, −1 upper, 0 off
    eye = np.eye(m)[None]
    conv = np.zeros(n_f, dtype=bool)
    y = np.zeros((n_f, m))
    a = a0.copy()
    for _ in range(max_iter):
        F = ~(U | L)
        d = np.where(F, 0.5 / w, 0.0)
        a_fix = np.where(U, ub, np.where(L, lb, 0.0))
        on = side != 0
        t = np.where(side > 0, lo, hi)
        G = _bdbt(B, d)
        G = np.where(on[:, :, None] & on[:, None, :], G, 0.0) + eye * (~on)[:, :, None]
        G = G + eye * (1e-14 * np.trace(G, axis1=1, axis2=2)[:, None, None] + 1e-300)
        rhs = np.where(on, t - _ba(B, a_fix), 0.0)
        y = np.linalg.solve(G, rhs[:, :, None])[:, :, 0]
        if wr is not None:
            y = np.clip(y, -wr, wr)
        c = _bty(B, y)
        a = np.where(F, c * d, a_fix)
        s = _ba(B, a)
        tol_a = 1e-12 * span
        newU = (F & (a > ub + tol_a)) | (U & ~(c < 2.0 * w * ub - 1e-12 * np.abs(c)))
        newL = (F & (a < lb - tol_a)) | (L & ~(c > 2.0 * w * lb + 1e-12 * np.abs(c)))
        newL |= ub <= lb
        newU &= ~newL
        tol_s = 1e-12 * np.maximum(np.abs(lo), np.abs(hi)) + 1e-300
        new_side = np.where((side > 0) & (y < 0), 0, np.where((side < 0) & (y > 0), 0, side))
        new_side = np.where((side == 0) & (s < lo - tol_s), 1,
                            np.where((side == 0) & (s > hi + tol_s), -1, new_side))
        same = (np.all(newU == U, axis=1) & np.all(newL == L, axis=1)
                & np.all(new_side == side, axis=1))
        conv |= same
        if conv.all():
            break
        U = np.where(conv[:, None], U, newU)
        L = np.where(conv[:, None], L, newL)
        side = np.where(conv[:, None], side, new_side)
    a = np.clip(a, lb, ub)
    rho = np.zeros((n_f, m))
    if wr is not None:
        s = _ba(B, a)
        rho = np.where(y >= wr, np.maximum(lo - s, 0.0), np.where(y <= -wr, np.minimum(hi - s, 0.0),
                                                                   0.0))
    cert = certify_separable(prob, a, y, rho)
    ok = conv & (cert.stationarity <= 1e-9) & (cert.band_residual <= 1e-9 * np.maximum(
        np.abs(lo), np.abs(hi)).max(axis=1) + 1e-12)
    status = np.where(ok, "optimal", "solver_error").astype(object)
    a[~ok] = np.nan
    return NativeOutcome(a=a, rho=rho, status=status, iterations=np.zeros(n_f, dtype=np.int64),
                         certificate=cert)


def _rescue(prob: SeparableProblem, idx: np.ndarray, y: np.ndarray
            ) -> dict[int, tuple[np.ndarray, np.ndarray, np.ndarray]]:
    """Frames the dual Newton left unconverged (it can stall on a band edge of a degenerate
    dual): for p = 2, the exact active-set method from the Newton iterate's activations; for
    p != 2, Newton again from the balance multipliers estimated at that p = 2 answer. Returns
    ``{frame: (a, ρ, y)}`` for the frames whose certificate then verifies."""
    sub = _subset(prob, idx)
    a0, _ = _recover(sub, y)
    p2 = SeparableProblem(B=sub.B, lo=sub.lo, hi=sub.hi, p=2.0, w=sub.w, lb=sub.lb, ub=sub.ub,
                          reserve_weight=sub.reserve_weight)
    o2 = solve_active_set_p2(p2, a0)
    out: dict[int, tuple[np.ndarray, np.ndarray, np.ndarray]] = {}
    if prob.p == 2.0:
        for i in np.flatnonzero(o2.status == "optimal"):
            out[int(idx[i])] = (o2.a[i], o2.rho[i], o2.certificate.y[i])
        return out
    ok = o2.status == "optimal"
    if ok.any():
        sub2 = _subset(sub, np.flatnonzero(ok))
        y0 = stationary_multipliers(sub2, o2.a[ok])
        y2, conv = _newton_fixed_sides(sub2, y0, np.sign(o2.certificate.y[ok]).astype(int))
        a3, rho3 = _recover(sub2, y2)
        for i, k in enumerate(idx[np.flatnonzero(ok)]):
            if conv[i]:
                out[int(k)] = (a3[i], rho3[i], y2[i])
    left = np.array([i for i, k in enumerate(idx) if int(k) not in out], dtype=np.int64)
    if prob.p > 2.0 and prob.reserve_weight is None and left.size:
        # the dual's curvature is unbounded where a column that pushes both ways has c ≈ 0
        # (a = sign(c)|c/(p w)|^{1/(p−1)}): Newton in (a, y) instead, where it is smooth
        sub3 = _subset(sub, left)
        a4, y4, conv4 = _primal_dual_fixed_sets(sub3, y[left])
        for i, k in enumerate(idx[left]):
            if conv4[i]:
                out[int(k)] = (a4[i], np.zeros(prob.shape[1]), y4[i])
    return out


#: Relative KKT residual at which :func:`_primal_dual_fixed_sets` stops (quadratic convergence
#: takes it there in a few steps from a stalled dual iterate).
PRIMAL_DUAL_RTOL: float = 1e-14


def _primal_dual_fixed_sets(prob: SeparableProblem, y: np.ndarray, iters: int = 30
                            ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """p > 2, no reserves: Newton on the KKT equations in ``(a, y)`` with the active sets of
    the dual iterate ``y`` kept (rows: the side ``sign(y)`` pushes against, ``B a = lo`` for
    ``y > 0``, ``= hi`` for ``y < 0``, ``y = 0`` else; muscles: at a bound where ``a(Bᵀy)`` is)::

        free i:  p w sign(a_i)|a_i|^{p−1} − (Bᵀy)_i = 0     Jacobian  p(p−1) w |a_i|^{p−2}, −B_iᵀ
        row j:   (B a)_j − t_j = 0                                  B_j (free columns)

    — smooth in ``a`` for p >= 2, where the dual is not (its curvature ``da/dc`` is unbounded
    at ``c = 0`` for a column with ``lb < 0 < ub``), so it converges quadratically. A frame
    counts only if the residual reaches :data:`PRIMAL_DUAL_RTOL`, the signs of ``y`` still
    match the sides, the free activations stay within their bounds and the certificate's
    stationarity (the bounded muscles' signs included) and band residuals are at rounding.

    Returns:
        ``a: (n_f, n)``, ``y: (n_f, m)`` and ``ok: (n_f,)``.
    """
    n_f, m, n = prob.shape
    p, w, B = prob.p, prob.w, prob.B
    a = _act_only(_bty(B, y), w, prob.lb, prob.ub, p)
    side = np.sign(y)
    on = side != 0.0
    t = np.where(side > 0, prob.lo, prob.hi)
    free = (a > prob.lb) & (a < prob.ub)
    ii, jj = np.arange(n), np.arange(m)
    scale = _row_scale(prob)
    cost = p * w * np.maximum(np.maximum(np.abs(prob.lb), np.abs(prob.ub)), 1e-300) ** (p - 1.0)
    couple = free[:, :, None] & on[:, None, :]
    M0 = np.zeros((n_f, n + m, n + m))
    M0[:, :n, n:] = -np.where(couple, B.transpose(0, 2, 1), 0.0)
    M0[:, n:, :n] = np.where(couple.transpose(0, 2, 1), B, 0.0)
    M0[:, n + jj, n + jj] = np.where(on, 0.0, 1.0)  # an inactive row: y_j = 0
    ok = np.ones(n_f, dtype=bool)
    done = np.zeros(n_f, dtype=bool)
    for _ in range(iters):
        r_a = np.where(free, p * w * np.sign(a) * np.abs(a) ** (p - 1.0) - _bty(B, y), 0.0)
        r_y = np.where(on, _ba(B, a) - t, y)
        err = np.maximum(np.abs(r_a / cost).max(axis=1) if n else 0.0,
                         np.abs(np.where(on, r_y / scale, 0.0)).max(axis=1) if m else 0.0)
        done = err <= PRIMAL_DUAL_RTOL
        if (done | ~ok).all():
            break
        M = M0.copy()
        M[:, ii, ii] = np.where(free, p * (p - 1.0) * w * np.abs(a) ** (p - 2.0), 1.0)
        rhs = -np.concatenate([r_a, r_y], axis=1)[:, :, None]
        step = np.zeros((n_f, n + m))
        try:
            step = np.linalg.solve(M, rhs)[:, :, 0]
        except np.linalg.LinAlgError:  # a singular frame: the others go on
            for k in range(n_f):
                try:
                    step[k] = np.linalg.solve(M[k], rhs[k])[:, 0]
                except np.linalg.LinAlgError:
                    ok[k] = False
        step[done | ~ok] = 0.0
        a = np.where(free, a + step[:, :n], a)
        y = y + step[:, n:]
    ok &= done & np.all(~on | (side * y > 0.0), axis=1)
    ok &= np.all(~free | ((a >= prob.lb) & (a <= prob.ub)), axis=1)
    if ok.any():
        cert = certify_separable(prob, a, y, np.zeros((n_f, m)))
        ok &= (cert.stationarity <= 1e3 * PRIMAL_DUAL_RTOL) & \
            (cert.band_residual <= 1e3 * PRIMAL_DUAL_RTOL * scale.max(axis=1))
    return a, y, ok


def _newton_fixed_sides(prob: SeparableProblem, y: np.ndarray, side: np.ndarray,
                        iters: int = 80) -> tuple[np.ndarray, np.ndarray]:
    """Newton on the dual with the rows' sides fixed (+1: ``B a = lo``, −1: ``B a = hi``, 0:
    ``y = 0``): smooth, so it converges quadratically; the answer counts only if the signs of
    ``y`` match the sides and the free rows stay inside the band (then it is the optimum)."""
    n_f, m, n = prob.shape
    on = side != 0
    t = np.where(side > 0, prob.lo, prob.hi)
    y = np.where(on, y, 0.0)
    scale = _row_scale(prob)
    eye = np.eye(m)[None]
    done = np.zeros(n_f, dtype=bool)

    def value(yy: np.ndarray) -> np.ndarray:
        c = _bty(prob.B, yy)
        a, _ = _act(c, prob.w, prob.lb, prob.ub, prob.p)
        return (np.where(on, yy * t, 0.0).sum(axis=1)
                - (c * a - prob.w * _pow(np.abs(a), prob.p)).sum(axis=1))

    for _ in range(iters):
        c = _bty(prob.B, y)
        a, d = _act(c, prob.w, prob.lb, prob.ub, prob.p)
        g = np.where(on, t - _ba(prob.B, a), 0.0)
        done |= np.abs(g / scale).max(axis=1) <= 10.0 * KKT_RTOL
        if done.all():
            break
        H = _bdbt(prob.B, d)
        H = np.where(on[:, :, None] & on[:, None, :], H, 0.0) + eye * (~on)[:, :, None]
        H = H + eye * (1e-14 * np.trace(H, axis1=1, axis2=2)[:, None, None] + 1e-300)
        step = np.linalg.solve(H, g[:, :, None])[:, :, 0]
        h0 = value(y)
        tt = np.ones(n_f)
        for _bt in range(MAX_BACKTRACK):
            cand = y + tt[:, None] * step
            ok = value(cand) >= h0 + 1e-4 * (g * (cand - y)).sum(axis=1) - 1e-15 * np.abs(h0)
            if ok.all():
                break
            tt = np.where(ok, tt, 0.5 * tt)
        y = np.where(done[:, None], y, y + tt[:, None] * step)
    c = _bty(prob.B, y)
    a, _ = _act(c, prob.w, prob.lb, prob.ub, prob.p)
    s = _ba(prob.B, a)
    tol = 1e-12 * scale
    signs_ok = np.all(~on | (side * y >= 0.0), axis=1)
    band_ok = np.all(on | ((s >= prob.lo - tol) & (s <= prob.hi + tol)), axis=1)
    return y, done & signs_ok & band_ok

def stationary_multipliers(prob: SeparableProblem, a: np.ndarray) -> np.ndarray:
    """Least-squares balance multipliers from the stationarity of the free muscles of ``a``:
    ``p w sign(a)|a|^{p−1} = (Bᵀy)_i`` for ``lb < a_i < ub``.

    Args:
        prob: the frames.
        a: ``(n_f, n)`` activations.

    Returns:
        ``y: (n_f, m)``, per N·m.
    """
    free = (a > prob.lb + 1e-6) & (a < prob.ub - 1e-6)
    g = prob.p * prob.w * np.sign(a) * np.abs(a) ** (prob.p - 1.0)
    Bm = prob.B * free[:, None, :]
    H = np.einsum("fjn,fkn->fjk", Bm, prob.B)
    H = H + np.eye(H.shape[1])[None] * (1e-10 * np.trace(H, axis1=1, axis2=2)[:, None, None]
                                        + 1e-300)
    return np.linalg.solve(H, _ba(Bm, g)[:, :, None])[:, :, 0]


def _start_from_p2(prob: SeparableProblem, feasible: np.ndarray | None = None) -> np.ndarray:
    """The start for p != 2: the same problem with p = 2 solved first (its dual is piecewise
    quadratic: a few Newton steps), to :data:`START_RTOL` only, then the multipliers estimated
    at its activations. On OpenSim's gait10dof18musc with its reserve and residual actuators
    (controls up to ~100 beside muscle activations ~0.1) the plain start leaves 49 of 151 frames
    unconverged at p = 3 after 60 iterations; from the p = 2 answer every frame converges within
    12 (4 passes of the p = 2 Newton iteration for the start). ``feasible``:
    :func:`_feasible_rows` of ``prob`` when already known (it does not depend on p)."""
    p2 = SeparableProblem.trusted(B=prob.B, lo=prob.lo, hi=prob.hi, p=2.0, w=prob.w,
                                  lb=prob.lb, ub=prob.ub, reserve_weight=prob.reserve_weight,
                                  reserve_quadratic=prob.reserve_quadratic)
    y = _initial_y(prob)  # (the same as p2's: it takes w, not p)
    # only a start: the p = 2 dual to START_RTOL, no polishing step, no certificate
    ok = np.flatnonzero(_feasible_rows(p2) if feasible is None else feasible)
    if ok.size:
        y2, conv, _ = _newton(_subset(p2, ok), y[ok], rtol=START_RTOL, polish=0)
        ok = ok[conv]
        if ok.size:
            sub = prob if ok.size == prob.B.shape[0] else _subset(prob, ok)
            a2 = _act_only(_bty(sub.B, y2[conv]), sub.w, sub.lb, sub.ub, 2.0)
            y[ok] = stationary_multipliers(sub, a2)
    if prob.box is not None:
        y = np.clip(y, -prob.box, prob.box)
    return y


def _concat(parts: list[NativeOutcome]) -> NativeOutcome:
    cert = Certificate(**{k: np.concatenate([getattr(p.certificate, k) for p in parts])
                          for k in Certificate.__dataclass_fields__})
    return NativeOutcome(a=np.concatenate([p.a for p in parts]),
                         rho=np.concatenate([p.rho for p in parts]),
                         status=np.concatenate([p.status for p in parts]),
                         iterations=np.concatenate([p.iterations for p in parts]),
                         certificate=cert)


def _dual_scale(prob: SeparableProblem) -> np.ndarray:
    """A per-frame scale of y (cost per N·m) for the divergence test."""
    amax = np.maximum(np.maximum(np.abs(prob.ub), np.abs(prob.lb)), 1e-300)
    cost = (prob.p * prob.w * amax ** (prob.p - 1.0)).max(axis=1)
    bn = np.maximum(np.abs(prob.B).max(axis=(1, 2)), 1e-300)
    return cost / bn


def _feasible_rows(prob: SeparableProblem) -> np.ndarray:
    """False where some row alone cannot be met within the bounds (no reserves)."""
    if prob.reserve_weight is not None or prob.B.shape[1] == 0:
        return np.ones(prob.B.shape[0], dtype=bool)
    B = prob.B
    smin, smax = _row_extremes(B, prob.lb, prob.ub)
    tol = 1e-15 * np.maximum(np.abs(B).sum(axis=2), 1.0)
    return np.all((smax >= prob.lo - tol) & (smin <= prob.hi + tol), axis=1)


def _subset(prob: SeparableProblem, idx: np.ndarray) -> SeparableProblem:
    return SeparableProblem(B=prob.B[idx], lo=prob.lo[idx], hi=prob.hi[idx], p=prob.p,
                            w=prob.w[idx], lb=prob.lb[idx], ub=prob.ub[idx],
                            reserve_weight=prob.reserve_weight,
                            reserve_quadratic=prob.reserve_quadratic)
