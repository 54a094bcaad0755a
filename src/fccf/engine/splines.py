"""Interpolating B-splines (the sampled driver trajectories' splines), without
``scipy.interpolate``.

:func:`interpolating_spline` returns the unique spline of degree ``k`` through the samples
``(x_j, y_j)`` on the knots of de Boor's not-a-knot condition (for odd ``k``: the interior data
sites without the first and last ``(k - 1) / 2``; for even ``k``: the midpoints between sites,
likewise trimmed; both ends repeated ``k + 1`` times). These are the knots
:func:`scipy.interpolate.make_interp_spline` chooses by default, so, the interpolant being
unique, the two agree to round-off (``tests/test_splines.py``). The package carries its own
because ``scipy.interpolate`` costs about 0.4 s to import (it loads ``scipy.optimize`` and
``scipy.special``), more than the whole gait job's solve, and the job needs only this.

Array conventions: samples first. ``x: (n,)`` strictly increasing; ``y: (n,)`` or ``(n, ...)``;
a spline evaluated at ``t: (m,)`` returns ``(m,)`` or ``(m, ...)``. Outside ``[x_0, x_{n-1}]``
the end polynomial pieces are extended (scipy's ``extrapolate=True``).

Examples:
    A quintic spline reproduces any polynomial of degree ≤ 5 exactly (it is in the spline space
    and the interpolant is unique): samples of y = x³ give y'(2) = 3·2² = 12 and y''(2) = 6·2 =
    12.

    >>> import numpy as np
    >>> x = np.linspace(0.0, 3.0, 10)
    >>> s = interpolating_spline(x, x**3, k=5)
    >>> t = np.array([2.0])
    >>> np.round(s(t), 12), np.round(s.derivative(1)(t), 10), np.round(s.derivative(2)(t), 9)
    (array([8.]), array([12.]), array([12.]))
"""

from __future__ import annotations

import numpy as np

__all__ = ["Spline", "interpolating_spline", "not_a_knot_knots"]

#: up to this many sites (and 4 right-hand sides) the collocation system is solved by
#: :func:`_solve_collocation`, above by ``scipy.linalg.solve_banded`` (imported then): the same
#: solution to round-off. (Not ``numpy.linalg.solve`` on the dense matrix: multithreaded BLAS
#: made the first 106 × 106 solves of a process take 65 ms each instead of 0.3 on a busy 2-core
#: machine.)
_OWN_MAX = 400


class Spline:
    """A B-spline ``s(t) = Σ_j c_j B_{j,k}(t)`` on the knots ``t``.

    Attributes:
        t: knots ``(n + k + 1,)``, non-decreasing.
        c: coefficients ``(n, ...)`` (trailing dimensions are independent splines on the same
            knots).
        k: degree.
    """

    __slots__ = ("t", "c", "k")

    def __init__(self, t: np.ndarray, c: np.ndarray, k: int) -> None:
        self.t = np.asarray(t, dtype=float)
        self.c = np.asarray(c, dtype=float)
        self.k = int(k)
        if self.c.shape[0] != len(self.t) - self.k - 1:
            raise ValueError(f"spline: {self.c.shape[0]} coefficients for {len(self.t)} knots of "
                             f"degree {self.k} (needs {len(self.t) - self.k - 1})")

    def __call__(self, x: np.ndarray) -> np.ndarray:
        """The spline at ``x: (m,)`` → ``(m,) + c.shape[1:]``."""
        x = np.atleast_1d(np.asarray(x, dtype=float))
        i, b = _shared_basis(self.t, self.k, x)
        c = self.c.reshape(self.c.shape[0], -1)
        # Σ_r b_r c_{i-k+r} summed in a fixed order, so that each column is bitwise the same
        # whether evaluated alone or stacked with others (the engine's grouped driver splines)
        out = b[:, :1] * c[i - self.k]
        for r in range(1, self.k + 1):
            out += b[:, r:r + 1] * c[i - self.k + r]
        return out.reshape(x.shape + self.c.shape[1:])

    def derivative(self, order: int = 1) -> Spline:
        """The spline of the ``order``-th derivative (degree ``k - order``); the zero spline of
        degree 0 once ``order`` exceeds ``k``."""
        t, c, k = self.t, self.c, self.k
        for _ in range(int(order)):
            if k == 0:
                return Spline(t, np.zeros_like(c), 0)
            dt = (t[k + 1:-1] - t[1:-k - 1]).reshape((-1,) + (1,) * (c.ndim - 1))
            with np.errstate(divide="ignore", invalid="ignore"):
                c = np.where(dt > 0, k * (c[1:] - c[:-1]) / np.where(dt > 0, dt, 1.0), 0.0)
            t, k = t[1:-1], k - 1
        return Spline(t, c, k)


#: the last basis evaluations, ``(k, knots, points) -> (i, b)`` (read-only arrays): a model's
#: driver splines sampled at the same times share their knots, and one analysis evaluates them
#: all at the same frames (the angle targets, then the point trajectories of inverse dynamics'
#: check of Φ; their derivatives for the kinematics' velocities and accelerations)
_BASES: dict[tuple[int, bytes, bytes], tuple[np.ndarray, np.ndarray]] = {}
#: points beyond this many are evaluated without :data:`_BASES` (at most 16 sets kept)
_SHARED_MAX = 20_000


def _shared_basis(t: np.ndarray, k: int, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """:func:`_basis`, the same arrays again for the same knots, degree and points."""
    if x.size > _SHARED_MAX:  # (a long record: its keys and bases are not kept)
        return _basis(t, k, x)
    key = (k, t.tobytes(), x.tobytes())
    hit = _BASES.get(key)
    if hit is None:
        if len(_BASES) >= 16:
            _BASES.clear()
        i, b = _basis(t, k, x)
        i.flags.writeable = b.flags.writeable = False
        hit = _BASES[key] = (i, b)
    return hit


def _basis(t: np.ndarray, k: int, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Interval index ``i: (m,)`` and the ``k + 1`` non-zero basis values
    ``B_{i-k..i}(x): (m, k + 1)`` at ``x`` on the knots ``t`` (Cox–de Boor, vectorised over the
    points)."""
    n = len(t) - k - 1
    i = np.clip(np.searchsorted(t, x, side="right") - 1, k, n - 1)
    m = len(x)
    b = np.zeros((m, k + 1))
    b[:, 0] = 1.0
    left = np.empty((m, k + 1))
    right = np.empty((m, k + 1))
    for j in range(1, k + 1):
        left[:, j] = x - t[i + 1 - j]
        right[:, j] = t[i + j] - x
        saved = np.zeros(m)
        for r in range(j):
            temp = b[:, r] / (right[:, r + 1] + left[:, j - r])
            b[:, r] = saved + right[:, r + 1] * temp
            saved = left[:, j - r] * temp
        b[:, j] = saved
    return i, b


def _solve_collocation(b: np.ndarray, cols: np.ndarray, rhs: np.ndarray, k: int) -> np.ndarray:
    """Solve the collocation system ``A c = rhs`` (row ``j``: the values ``b[j]`` in the columns
    ``cols[j]``, within ``j ± k``) by Gaussian elimination in the band, without pivoting: a
    collocation matrix of B-splines at sites satisfying the Schoenberg–Whitney conditions is
    totally positive, so elimination without pivoting is stable and makes no fill-in outside
    the band (de Boor, *A Practical Guide to Splines*, XIII). ``rhs: (n, r)`` → ``(n, r)``.

    Plain Python floats: for the few right-hand sides of a driver trajectory this is faster than
    any numpy formulation of the O(n k²) sweep (each step is too small to vectorise)."""
    n = len(b)
    rows = [dict(zip(c, v, strict=True)) for c, v in zip(cols.tolist(), b.tolist(), strict=True)]
    x = np.asarray(rhs, dtype=float).tolist()
    nr = len(x[0]) if x else 0
    for j in range(n - 1):
        pivot_row, xj = rows[j], x[j]
        pivot = pivot_row[j]
        right = [(c, v) for c, v in pivot_row.items() if c > j]
        for r in range(j + 1, min(j + k + 1, n)):
            row = rows[r]
            v = row.pop(j, 0.0)
            if v == 0.0:
                continue
            f = v / pivot
            for c, val in right:
                row[c] = row.get(c, 0.0) - f * val
            xr = x[r]
            for q in range(nr):
                xr[q] -= f * xj[q]
    out: list[list[float]] = [[]] * n
    for j in range(n - 1, -1, -1):
        row = rows[j]
        acc = list(x[j])
        for c, val in row.items():
            if c > j:
                oc = out[c]
                for q in range(nr):
                    acc[q] -= val * oc[q]
        d = row[j]
        out[j] = [a / d for a in acc]
    return np.array(out, dtype=float).reshape(np.shape(rhs))


def not_a_knot_knots(x: np.ndarray, k: int) -> np.ndarray:
    """The knots ``(n + k + 1,)`` of the not-a-knot interpolating spline of degree ``k`` through
    the sites ``x: (n,)`` (see the module docstring)."""
    x = np.asarray(x, dtype=float)
    if k % 2 == 1:
        half, inner = (k + 1) // 2, x
    else:
        half, inner = k // 2, 0.5 * (x[1:] + x[:-1])
    inner = inner[half:len(inner) - half]
    return np.concatenate([np.full(k + 1, x[0]), inner, np.full(k + 1, x[-1])])


def interpolating_spline(x: np.ndarray, y: np.ndarray, *, k: int = 5) -> Spline:
    """The not-a-knot spline of degree ``k`` through ``(x_j, y_j)``.

    Args:
        x: sites ``(n,)``, strictly increasing, ``n >= k + 1``.
        y: values ``(n,)`` or ``(n, ...)`` (any units; the spline carries them).
        k: degree, ``1 <= k``.

    Returns:
        The interpolating :class:`Spline` (its coefficients solve the banded collocation system
        ``Σ_j c_j B_j(x_i) = y_i``).

    Raises:
        ValueError: too few sites for the degree, or sites not strictly increasing.
    """
    x = np.asarray(x, dtype=float)
    y = np.asarray(y, dtype=float)
    n, k = len(x), int(k)
    if k < 1 or n < k + 1:
        raise ValueError(f"interpolating spline of degree {k} needs >= {k + 1} sites, got {n}")
    if np.any(np.diff(x) <= 0):
        raise ValueError("interpolating spline: sites must be strictly increasing")
    t = not_a_knot_knots(x, k)
    i, b = _basis(t, k, x)
    rhs = y.reshape(n, -1)
    cols = i[:, None] + np.arange(-k, 1)  # the columns of row j's k + 1 entries
    near = np.all(np.abs(cols - np.arange(n)[:, None]) <= k)  # row j within columns j ± k
    if n <= _OWN_MAX and rhs.shape[1] <= 4 and near:
        c = _solve_collocation(b, cols, rhs, k)
    else:  # LAPACK's banded solver (importing scipy.linalg pays off on long records)
        from scipy.linalg import solve_banded

        ab = np.zeros((2 * k + 1, n))
        rows = np.repeat(np.arange(n), k + 1)
        ab[k + rows - cols.ravel(), cols.ravel()] = b.ravel()
        c = solve_banded((k, k), ab, rhs, check_finite=False)
    return Spline(t, c.reshape(y.shape), k)
