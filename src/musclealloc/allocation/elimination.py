"""Elimination of the multipliers: ``Φ_qᵀ [λ0, B] = [b, χᵀ]`` per frame (square Φ_q).

With ``λ = λ0 + B a`` the allocation is a problem in the activations alone
(:mod:`musclealloc.allocation.core`, formulation ``reduced``). Arrays are frames first:

- ``lam0: (n_frames, n_c)`` (N, N·m): the multipliers without muscles;
- ``B: (n_frames, n_c, n_m)``: the multipliers per unit activation of each muscle;
- ``ok: (n_frames,)`` bool: False where Φ_q is singular (those frames hold NaNs).

How each frame is solved: nothing to solve where Φ_q is the identity in every frame (a static
optimisation over coordinates); else a batched dense LU (LAPACK, partial pivoting) below
:data:`_DENSE_LU_MAX_NQ` coordinates, or when Φ_q is held dense; one sparse LU per frame
(SuperLU) above, when Φ_q is held as sparse matrices. (A block-triangular sweep over the
bodies, vectorised over frames, was measured and is not used: at 12–60 coordinates and 70–700
frames its numpy calls cost as much as LAPACK's arithmetic.)

Every frame's answer is checked, with ``rtol =`` :data:`_LU_RTOL` (a backward-stable solve
passes by orders of magnitude; a frame that fails, or whose answer is not finite, is singular
to working precision): the dense solve on the sum of its ``r`` columns,
``max|Φ_qᵀ(X 1) − R 1| <= rtol r (‖Φ_qᵀ‖∞ max|X| + max|R|)`` (one matrix–vector product instead
of ``r``; see :func:`_check`; first against ``rtol`` times the frame's mean ``|R 1|``, a bound
that implies it and that every frame of a well-posed problem meets: :func:`_verdict`); the
sparse one on every column,
``max|Φ_qᵀX − R| <= rtol (‖Φ_qᵀ‖∞ max|X| + max|R|)``.
"""

from __future__ import annotations

import numpy as np

from musclealloc.allocation.native import _filled
from musclealloc.allocation.problem import AllocationProblem
from musclealloc.exceptions import AllocationError

__all__ = ["reduce_multipliers"]

#: Dense batched LU below this many coordinates, one sparse LU per frame above.
_DENSE_LU_MAX_NQ = 400
#: Relative residual accepted for Φ_qᵀ X = R before a frame is declared singular.
_LU_RTOL = 1e-9
#: frames per chunk of the dense elimination: about this many bytes of right-hand sides
_REDUCE_CHUNK_BYTES = 4_000_000


def reduce_multipliers(problem: AllocationProblem) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Solve ``Φ_qᵀ [λ0, B] = [b, χᵀ]`` per frame (square Φ_q), once per problem (the result
    is kept on the problem and reused by every later allocation of it).

    Args:
        problem: the per-frame data (its ``phi_q`` square).

    Returns:
        ``lam0: (n_frames, n_c)`` (N, N·m), ``B: (n_frames, n_c, n_m)`` and ``ok: (n_frames,)``
        bool, False where Φ_q is singular (those frames have NaNs).

    Raises:
        AllocationError: Φ_q is not square.
    """
    if not problem.is_square:
        raise AllocationError(
            f"phi_q has shape (n_c={problem.n_c}, n_q={problem.n_q}); the reduced formulation "
            "needs a square phi_q (use method='full' or 'auto')"
        )
    if problem.reduced_cache is not None:
        return problem.reduced_cache
    problem.reduced_cache = _reduce(problem)
    return problem.reduced_cache


def _rhs(b: np.ndarray, chi: np.ndarray) -> np.ndarray:
    """``[b, χᵀ]: (k, n_q, 1 + n_m)``, each frame's columns contiguous (a transposed view of
    ``[bᵀ; χ]``: the inputs' own layout, copied in two blocks)."""
    return np.concatenate([b[:, None, :], chi], axis=1).transpose(0, 2, 1)


def _check(phi_t: np.ndarray, sol: np.ndarray, rhs: np.ndarray, r1: np.ndarray | None = None
           ) -> tuple[np.ndarray, np.ndarray]:
    """The residual of the columns' sum and its scale per frame (see the module docstring):
    ``max|Φ_qᵀ(X 1) − R 1|`` against ``r (‖Φ_qᵀ‖∞ max|X| + max|R|)``, ``r`` the number of
    right-hand sides (NaN where ``X`` is not finite: the sum carries every NaN and inf, and so
    does the product).

    One column instead of ``r``: a backward-stable solve, ``(Φ_qᵀ + δ_j) x_j = r_j``, leaves
    ``Σ_j δ_j x_j <= r max‖δ‖ max|X|`` in the sum, so the bound scales by ``r``; a solve gone
    wrong (a column off by more than rounding) shows in the sum unless the columns' errors
    cancel to rounding. The scale is computed only for the frames that ``‖R 1‖∞ <= r max|R|``
    alone does not clear. ``r1``: ``R 1`` when already known."""
    k, n, r = sol.shape
    ones = np.ones(r)
    x1 = sol.reshape(k * n, r) @ ones
    if r1 is None:
        r1 = (rhs.reshape(k * n, r) @ ones).reshape(k, n)
    res = np.matmul(phi_t, x1.reshape(k, n, 1)).reshape(k, n)
    res -= r1
    np.abs(res, out=res)
    if not n:
        return np.zeros(k), np.zeros(k)
    res = res.max(axis=1)
    scale = np.abs(r1).max(axis=1)  # <= the full scale
    unclear = ~(res <= _LU_RTOL * np.maximum(scale, 1e-300))  # (NaN: unclear)
    if unclear.any():
        sol_max = np.abs(np.nan_to_num(sol[unclear])).reshape(int(unclear.sum()), -1).max(axis=1)
        rhs_max = np.abs(rhs[unclear]).reshape(len(sol_max), -1).max(axis=1)
        scale = scale.copy()
        scale[unclear] = r * (np.abs(phi_t[unclear]).sum(axis=2).max(axis=1) * sol_max + rhs_max)
    return res, scale


def _verdict(phi_t: np.ndarray, sol: np.ndarray, rhs: np.ndarray, r1: np.ndarray | None = None
             ) -> np.ndarray:
    """``(k,)`` bool: the frames that pass :func:`_check`'s test. First a bound that implies it
    in a few array operations: every entry of the residual ``|Φ_qᵀ(X 1) − R 1|`` within
    ``rtol`` of the frame's mean ``|R 1|`` (at most its largest, the first scale of
    :func:`_check`); :func:`_check` itself only when some entry is not (NaN included)."""
    k, n, r = sol.shape
    if r1 is None:
        r1 = (rhs.reshape(k * n, r) @ np.ones(r)).reshape(k, n)
    if n:
        x1 = sol.reshape(k * n, r) @ _filled(r, 1.0)
        res = np.matmul(phi_t, x1.reshape(k, n, 1)).reshape(k, n)
        res -= r1
        bound = np.abs(r1).dot(_filled(n, _LU_RTOL / n))  # rtol × the mean of |R 1|
        if bool(np.logical_and.reduce(np.abs(res, out=res) <= bound[:, None], axis=None)):
            return np.ones(k, dtype=bool)
    res, scale = _check(phi_t, sol, rhs, r1)
    return res <= _LU_RTOL * np.maximum(scale, 1e-300)


def _reduce_dense(phi_t: np.ndarray, b: np.ndarray, chi: np.ndarray
                  ) -> tuple[np.ndarray, np.ndarray]:
    """``Φ_qᵀ [λ0, B] = [b, χᵀ]`` for a chunk of frames by batched LU: the solution and
    whether each frame's LU succeeded and its answer passes the residual test
    (:func:`_verdict`)."""
    k = phi_t.shape[0]
    rhs = _rhs(b, chi)
    ok = np.zeros(k, dtype=bool)
    try:
        sol = np.linalg.solve(phi_t, rhs)
        ok[:] = True
    except np.linalg.LinAlgError:
        sol = np.full(rhs.shape, np.nan)
        for i in range(k):
            try:
                sol[i] = np.linalg.solve(phi_t[i], rhs[i])
                ok[i] = True
            except np.linalg.LinAlgError:
                pass
    # R 1 = b + χᵀ1 from the inputs' own (contiguous) layout
    ok &= _verdict(phi_t, sol, rhs, b + np.matmul(_filled(chi.shape[1], 1.0), chi))
    return sol, ok


def _reduce(problem: AllocationProblem) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    n_f, n_m, n_q = problem.chi.shape
    ok = np.zeros(n_f, dtype=bool)
    if problem._dense or n_q <= _DENSE_LU_MAX_NQ:
        phi_all = problem.phi_q_dense()
        # Φ_q = I (e.g. a static optimisation over coordinates): λ = b + χᵀa exactly, nothing
        # to solve (its first frame first: one 12 × 12 look settles most problems)
        if (np.count_nonzero(phi_all[0]) == n_q and np.count_nonzero(phi_all) == n_f * n_q
                and (phi_all.diagonal(axis1=1, axis2=2) == 1.0).all()):
            return problem.b.copy(), problem.chi.transpose(0, 2, 1).copy(), np.ones(n_f, bool)
        # frames in chunks of a few MB: the solve and its residual check stay in cache, so the
        # cost per frame does not grow with the number of frames
        chunk = max(16, _REDUCE_CHUNK_BYTES // max(8 * n_q * (1 + n_m), 1))
        if n_f <= chunk:  # one chunk: its arrays are the answer (no copy)
            sol, ok = _reduce_dense(phi_all.transpose(0, 2, 1), problem.b, problem.chi)
        else:
            sol = np.empty((n_f, n_q, 1 + n_m))
            for k0 in range(0, n_f, chunk):
                sl = slice(k0, min(k0 + chunk, n_f))
                sol[sl], ok[sl] = _reduce_dense(
                    phi_all[sl].transpose(0, 2, 1), problem.b[sl], problem.chi[sl])
    else:
        rhs = _rhs(problem.b, problem.chi)
        sol = np.full((n_f, n_q, 1 + n_m), np.nan)
        res = np.zeros(n_f)
        scale = np.ones(n_f)
        import scipy.sparse.linalg as spla  # only here: ~0.2 s to import

        for k in range(n_f):
            phi_t = problem.phi_q[k].T.tocsc()
            try:
                sol[k] = spla.splu(phi_t).solve(rhs[k])
            except RuntimeError:
                continue
            ok[k] = True
            res[k] = np.abs(phi_t @ sol[k] - rhs[k]).max()
            scale[k] = abs(phi_t).sum(axis=1).max() * np.abs(sol[k]).max() + np.abs(rhs[k]).max()
        ok &= np.all(np.isfinite(sol), axis=(1, 2))
        ok &= res <= _LU_RTOL * np.maximum(scale, 1e-300)
    # (the dense check's residual is NaN where a frame's solution is not finite: not ok)
    if not ok.all():
        sol[~ok] = np.nan
    return sol[:, :, 0], sol[:, :, 1:], ok
