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

#: up to this many sites the collocation system is solved dense (numpy), above it banded
#: (``scipy.linalg.solve_banded``, imported then): the same solution to round-off
_DENSE_MAX = 160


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

    def _basis(self, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Interval index ``i: (m,)`` and the ``k + 1`` non-zero basis values
        ``B_{i-k..i}(x): (m, k + 1)`` at ``x`` (Cox–de Boor, vectorised over the points)."""
        return _basis(self.t, self.k, x)

    def __call__(self, x: np.ndarray) -> np.ndarray:
        """The spline at ``x: (m,)`` → ``(m,) + c.shape[1:]``."""
        x = np.atleast_1d(np.asarray(x, dtype=float))
        i, b = self._basis(x)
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


def _basis(t: np.ndarray, k: int, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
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
        ``Σ_j c_j B_j(x_i) = y_i``; dense up to 160 sites, banded above).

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
    rows = np.repeat(np.arange(n), k + 1)
    cols = (i[:, None] + np.arange(-k, 1)).ravel()
    rhs = y.reshape(n, -1)
    if n <= _DENSE_MAX:  # a dense LU is as fast here and spares importing scipy.linalg
        a = np.zeros((n, n))
        a[rows, cols] = b.ravel()
        c = np.linalg.solve(a, rhs)
    else:  # banded storage of A[row, col] at ab[k + row - col, col]
        from scipy.linalg import solve_banded

        ab = np.zeros((2 * k + 1, n))
        ab[k + rows - cols, cols] = b.ravel()
        c = solve_banded((k, k), ab, rhs, check_finite=False)
    return Spline(t, c.reshape(y.shape), k)
