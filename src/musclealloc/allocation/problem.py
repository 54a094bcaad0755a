"""The per-frame data of the muscle force allocation problem.

At frame ``k`` the equations of motion (method paper Eq. 12) are linear in ``x = {λ; a}``::

    Φ_qᵀ λ − χᵀ a = b,        b = g_ext + Σ_m g_PE,m − M q̈            (n_q equations)

from ``M q̈ + Φ_qᵀ λ = g_ext + Σ_m (g_PE,m + ĝ_CE,m a_m)``. Arrays are frames first:

- ``phi_q``: list of ``(n_c, n_q)`` sparse matrices, one per frame, or a ``(n_f, n_c, n_q)``
  array: the constraint Jacobian.
- ``chi: (n_f, n_m, n_q)``: row ``m`` = ĝ_CE,m, the generalized force of muscle ``m``'s available
  contractile force (at a_m = 1) (N for translational, N·m for rotational coordinates).
- ``b: (n_f, n_q)``: g_ext + Σ g_PE − M q̈ (N, N·m).
- ``f_ce: (n_f, n_m)``: available contractile force magnitude at a = 1 (N, >= 0).
- ``f_pe: (n_f, n_m)``: passive force (N, >= 0).
- ``f0: (n_m,)``: maximum isometric force (N, > 0).
- ``balanced: (n_balanced,)``: indices into λ of the driver multipliers the muscles must balance
  (|λ*| <= ε); names from ``multiplier_names`` are accepted too.
- ``time: (n_f,)`` or None (s).

``muscle_names`` (n_m), ``multiplier_names`` (n_c) and ``balanced_names`` (n_balanced) are optional
labels. The muscle force is ``F_m = a_m f_ce_m + f_pe_m`` (N).

Optional per-column settings, each ``(n_m,)``: ``a_min``, ``a_max`` (activation bounds, default 0
and 1; an actuator column — a reserve or residual with its optimal force as ``f_ce`` — may have
``a_min < 0``) and ``weights`` (``w`` of ``Σ w |a|^p``, default 1).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field, fields
from typing import Any

import numpy as np
import scipy.sparse as sp

from fccf.engine.body import holds_complex
from musclealloc.exceptions import AllocationError

__all__ = ["AllocationProblem"]


def _as_array(name: str, value: object, ndim: int,
              muscles: Sequence[str] | None = None) -> np.ndarray:
    if holds_complex(value):  # (float() would drop the imaginary part with a warning only)
        raise AllocationError(f"{name} must be real, got a complex array")
    try:
        arr = np.array(value, dtype=float)
    except (TypeError, ValueError) as exc:
        raise AllocationError(f"{name} must be a numeric array: {exc}") from exc
    if arr.ndim != ndim:
        raise AllocationError(f"{name} must be {ndim}-D, got shape {arr.shape}")
    bad = ~np.isfinite(arr)
    if bad.any():
        where = np.argwhere(bad)
        first = where[0]
        what = "NaN" if np.isnan(arr[tuple(first)]) else "inf"
        frames = np.unique(where[:, 0]) if arr.ndim >= 2 else None
        if frames is not None and name in ("chi", "f_ce", "f_pe"):
            j = int(first[1])
            mus = muscles[j] if muscles is not None and j < len(muscles) else f"#{j}"
            raise AllocationError(
                f"{name} has {what} at frame {int(first[0])}, muscle {mus!r} "
                f"({len(frames)} frame(s) affected, first {int(frames[0])}, last "
                f"{int(frames[-1])})")
        if frames is not None:
            raise AllocationError(f"{name} has {what} at frame {int(first[0])} "
                                  f"({len(frames)} frame(s) affected)")
        raise AllocationError(f"{name} has {what} at index {int(first[0])}")
    return arr


def _check_shape(name: str, arr: np.ndarray, expected: tuple[int, ...], meaning: str) -> None:
    if arr.shape != expected:
        raise AllocationError(
            f"{name} has shape {arr.shape}, expected {expected} {meaning}"
        )


@dataclass
class AllocationProblem:
    """Per-frame data of a muscle force allocation (see the module docstring for shapes/units).

    Validated on construction; every error is an :class:`~musclealloc.exceptions.AllocationError`
    naming the array and the mismatched shape. After construction ``phi_q`` is either a
    ``(n_frames, n_c, n_q)`` float array or a list of CSR matrices, ``balanced`` a tuple of ints and
    ``balanced_names`` is filled from ``multiplier_names`` when not given.

    The problem holds its own copies of the data, read-only (an in-place edit such as
    ``problem.b[0] = 0`` raises numpy's ``assignment destination is read-only``). Assigning a
    field (``problem.b = new_b``) validates the whole problem again and drops what was derived
    from the old data (the elimination of the multipliers, the dense Φ_q): the next allocation
    solves the new problem. (The elimination kept from a first allocation had answered later
    ones after such an edit.) An assignment that fails validation leaves the problem as it was.
    """

    phi_q: list[sp.spmatrix] | np.ndarray
    chi: np.ndarray
    b: np.ndarray
    f_ce: np.ndarray
    f_pe: np.ndarray
    f0: np.ndarray
    balanced: Sequence[int | str]
    muscle_names: Sequence[str] | None = None
    multiplier_names: Sequence[str] | None = None
    balanced_names: Sequence[str] | None = None
    time: np.ndarray | None = None
    a_min: np.ndarray | None = None
    a_max: np.ndarray | None = None
    weights: np.ndarray | None = None
    _dense: bool = field(default=False, init=False, repr=False)
    _stacked: sp.csr_matrix | None = field(default=None, init=False, repr=False)
    _dense_cache: np.ndarray | None = field(default=None, init=False, repr=False)
    #: the elimination of the multipliers (musclealloc.allocation.core.reduce_multipliers), kept so
    # that
    #: every criterion and solver run on this problem reuses it
    reduced_cache: tuple[np.ndarray, np.ndarray, np.ndarray] | None = field(
        default=None, init=False, repr=False)
    #: ``(balanced, index)``: the balanced rows as an index (a slice when consecutive), kept
    #: for the tuple ``balanced`` it was made from
    _balanced_index: tuple[tuple[int, ...], np.ndarray | slice] | None = field(
        default=None, init=False, repr=False)
    #: ``(key, columns)``: the per-column bounds and weights the allocation derived
    #: (``musclealloc.allocation.core._Columns``), kept while ``a_min``, ``a_max`` and
    #: ``weights`` stay the same objects
    _columns: tuple[tuple, Any] | None = field(default=None, init=False, repr=False)
    #: validated: from here on an assignment to a data field validates the problem again
    _ready: bool = field(default=False, init=False, repr=False, compare=False)

    def __setattr__(self, name: str, value: Any) -> None:
        if not self.__dict__.get("_ready", False) or name not in _DATA_FIELDS:
            object.__setattr__(self, name, value)
            return
        old = self.__dict__[name]
        object.__setattr__(self, name, value)
        try:
            self._validate_again()
        except AllocationError:
            object.__setattr__(self, name, old)
            self._validate_again()
            raise

    def _validate_again(self) -> None:
        """:meth:`__post_init__` on the current fields, everything derived from them (the
        fields that are not the constructor's) back at its default."""
        for f in fields(self):
            if not f.init:
                object.__setattr__(self, f.name, f.default)
        self.__post_init__()

    def __post_init__(self) -> None:
        names = None if self.muscle_names is None else [str(n) for n in self.muscle_names]
        self.chi = _as_array("chi", self.chi, 3, names)
        n_frames, n_m, n_q = self.chi.shape
        if n_frames == 0:
            raise AllocationError("chi has no frames (shape[0] == 0)")
        if n_m == 0:
            raise AllocationError("chi has no muscles (shape[1] == 0): at least one muscle (or "
                                  "actuator column) is needed")
        self.b = _as_array("b", self.b, 2)
        _check_shape("b", self.b, (n_frames, n_q), "(n_frames, n_q) from chi")
        self.f_ce = _as_array("f_ce", self.f_ce, 2, names)
        _check_shape("f_ce", self.f_ce, (n_frames, n_m), "(n_frames, n_m) from chi")
        self.f_pe = _as_array("f_pe", self.f_pe, 2, names)
        _check_shape("f_pe", self.f_pe, (n_frames, n_m), "(n_frames, n_m) from chi")
        self.f0 = _as_array("f0", self.f0, 1)
        _check_shape("f0", self.f0, (n_m,), "(n_m,) from chi")
        def muscle(j: int) -> str:
            return repr(names[j]) if names is not None and j < len(names) else f"#{j}"

        for name, what in (("f_ce", "available"), ("f_pe", "passive")):
            arr = getattr(self, name)
            if np.any(arr < 0.0):
                k, j = (int(i) for i in np.argwhere(arr < 0.0)[0])
                raise AllocationError(
                    f"{name} has negative entries ({what} force must be >= 0 N): frame {k}, "
                    f"muscle {muscle(j)} has {arr[k, j]:g} N")
        if np.any(self.f0 <= 0.0):
            j = int(np.argmax(self.f0 <= 0.0))
            raise AllocationError(f"f0 must be > 0 N for every muscle: muscle {muscle(j)} has "
                                  f"{self.f0[j]:g}")

        self._set_phi_q(n_frames, n_q)
        n_c = self.n_c

        if self.muscle_names is not None:
            self.muscle_names = tuple(str(s) for s in self.muscle_names)
            if len(self.muscle_names) != n_m:
                raise AllocationError(
                    f"muscle_names has {len(self.muscle_names)} names, expected n_m = {n_m}"
                )
            twice = sorted({m for m in self.muscle_names if self.muscle_names.count(m) > 1})
            if twice:  # (the result's tables, keyed by name, had dropped one of them)
                raise AllocationError(f"muscle_names repeats {', '.join(map(repr, twice))}: "
                                      "every column needs its own name")
        if self.multiplier_names is not None:
            self.multiplier_names = tuple(str(s) for s in self.multiplier_names)
            if len(self.multiplier_names) != n_c:
                raise AllocationError(
                    f"multiplier_names has {len(self.multiplier_names)} names, "
                    f"expected n_c = {n_c}"
                )
        self.balanced = self._resolve_balanced(self.balanced, n_c)
        if self.balanced_names is not None:
            self.balanced_names = tuple(str(s) for s in self.balanced_names)
            if len(self.balanced_names) != len(self.balanced):
                raise AllocationError(
                    f"balanced_names has {len(self.balanced_names)} names, expected "
                    f"n_balanced = {len(self.balanced)}"
                )
        elif self.multiplier_names is not None:
            self.balanced_names = tuple(self.multiplier_names[j] for j in self.balanced)
        if self.time is not None:
            self.time = _as_array("time", self.time, 1)
            _check_shape("time", self.time, (n_frames,), "(n_frames,) from chi")
        for name in ("a_min", "a_max", "weights"):
            value = getattr(self, name)
            if value is not None:
                try:
                    given = np.asarray(value, float)
                except (TypeError, ValueError) as exc:
                    raise AllocationError(f"{name} must be numeric: {exc}") from exc
                if given.ndim > 1 or (given.ndim == 1 and given.shape[0] != n_m):
                    raise AllocationError(
                        f"{name} must be one number or have shape (n_m,) = ({n_m},) (one per "
                        f"muscle, from chi), got shape {given.shape}")
                arr = _as_array(name, np.broadcast_to(given, (n_m,)), 1)
                setattr(self, name, arr.copy())
        lo_, hi_ = self.activation_min, self.activation_max
        if np.any(lo_ > hi_):
            j = int(np.argmax(lo_ > hi_))
            raise AllocationError(
                f"a_min > a_max for {self._column_name(j)} ({lo_[j]:g} > {hi_[j]:g})")
        if self.weights is not None and np.any(self.weights <= 0.0):
            j = int(np.argmax(self.weights <= 0.0))
            raise AllocationError(f"weights must be > 0; {self._column_name(j)} has "
                                  f"{self.weights[j]:g}")
        for name in ("chi", "b", "f_ce", "f_pe", "f0", "time", "a_min", "a_max", "weights"):
            arr = getattr(self, name)
            if arr is not None:  # (the problem's own copies: _as_array copies)
                arr.flags.writeable = False
        if self._dense:
            self.phi_q.flags.writeable = False
        object.__setattr__(self, "_ready", True)

    # -- construction helpers ---------------------------------------------------------------
    def _set_phi_q(self, n_frames: int, n_q: int) -> None:
        phi = self.phi_q
        if isinstance(phi, np.ndarray) and not sp.issparse(phi):
            arr = _as_array("phi_q", phi, 3)
            if arr.shape[0] != n_frames or arr.shape[2] != n_q:
                raise AllocationError(
                    f"phi_q has shape {arr.shape}, expected (n_frames={n_frames}, n_c, n_q={n_q})"
                )
            self.phi_q = arr
            self._dense = True
            return
        if sp.issparse(phi):
            raise AllocationError(
                "phi_q must be a list of per-frame sparse matrices or a 3-D array, "
                f"got one sparse matrix of shape {phi.shape}"
            )
        try:
            mats = list(phi)
        except TypeError as exc:
            raise AllocationError("phi_q must be a list of matrices or a 3-D array") from exc
        if len(mats) != n_frames:
            raise AllocationError(
                f"phi_q has {len(mats)} frames, expected n_frames = {n_frames} from chi"
            )
        out: list[sp.csr_matrix] = []
        shape0: tuple[int, int] | None = None
        for k, m in enumerate(mats):
            # (a copy: an in-place edit of the caller's matrix must not change the problem)
            mk = sp.csr_matrix(m, dtype=float, copy=True) if sp.issparse(m) else sp.csr_matrix(
                _as_array(f"phi_q[{k}]", m, 2)
            )
            if shape0 is None:
                shape0 = mk.shape
            if mk.shape != shape0 or mk.shape[1] != n_q:
                raise AllocationError(
                    f"phi_q[{k}] has shape {mk.shape}, expected ({shape0[0]}, n_q={n_q}) "
                    "(the same n_c in every frame)"
                )
            if not np.all(np.isfinite(mk.data)):
                raise AllocationError(f"phi_q[{k}] has non-finite entries")
            out.append(mk)
        self.phi_q = out
        self._dense = False

    def _resolve_balanced(self, balanced: Sequence[int | str], n_c: int) -> tuple[int, ...]:
        if isinstance(balanced, str | int | np.integer):
            balanced = [balanced]
        idx: list[int] = []
        for item in balanced:
            if isinstance(item, str):
                if self.multiplier_names is None or item not in self.multiplier_names:
                    raise AllocationError(
                        f"unknown balanced multiplier {item!r}"
                        + (
                            ""
                            if self.multiplier_names is None
                            else f"; multipliers: {', '.join(self.multiplier_names)}"
                        )
                    )
                idx.append(self.multiplier_names.index(item))
            else:
                if isinstance(item, bool | np.bool_):  # (True is 1: not an index)
                    raise AllocationError(f"balanced index {item!r} is not an integer")
                try:
                    j = int(item)
                except (TypeError, ValueError) as exc:
                    raise AllocationError(f"balanced index {item!r} is not an integer") from exc
                if j != item or not 0 <= j < n_c:
                    raise AllocationError(
                        f"balanced index {item!r} out of range for n_c = {n_c} multipliers"
                    )
                idx.append(j)
        if len(set(idx)) != len(idx):
            raise AllocationError(f"balanced has repeated multipliers: {idx}")
        return tuple(idx)

    def _column_name(self, j: int) -> str:
        return f"muscle {self.muscle_names[j]!r}" if self.muscle_names else f"column {j}"

    @property
    def activation_min(self) -> np.ndarray:
        """``(n_m,)`` lower activation bounds (0 unless ``a_min`` is given; an actuator that
        pushes both ways may have a negative one)."""
        return np.zeros(self.n_m) if self.a_min is None else self.a_min

    @property
    def activation_max(self) -> np.ndarray:
        """``(n_m,)`` upper activation bounds (1 unless ``a_max`` is given)."""
        return np.ones(self.n_m) if self.a_max is None else self.a_max

    @property
    def criterion_weights(self) -> np.ndarray:
        """``(n_m,)`` weights ``w`` of ``Σ w |a|^p`` (1 unless ``weights`` is given; e.g. the
        muscle volume ``F0 l_o``)."""
        return np.ones(self.n_m) if self.weights is None else self.weights

    def balanced_index(self) -> np.ndarray | slice:
        """The balanced rows as an index into λ's columns: a slice when they are consecutive
        (so ``lam[:, idx]`` is a view), else an int array. Kept until ``balanced`` changes."""
        kept = self._balanced_index
        if kept is not None and kept[0] is self.balanced:
            return kept[1]
        bal = np.asarray(self.balanced, dtype=np.int64)
        idx: np.ndarray | slice = bal
        if bal.size and bal[-1] - bal[0] == bal.size - 1 and (np.diff(bal) == 1).all():
            idx = slice(int(bal[0]), int(bal[-1]) + 1)
        self._balanced_index = (self.balanced, idx)
        return idx

    # -- sizes ------------------------------------------------------------------------------
    @property
    def n_frames(self) -> int:
        """Number of frames."""
        return int(self.chi.shape[0])

    @property
    def n_m(self) -> int:
        """Number of muscles."""
        return int(self.chi.shape[1])

    @property
    def n_q(self) -> int:
        """Number of coordinates (equations of motion per frame)."""
        return int(self.chi.shape[2])

    @property
    def n_c(self) -> int:
        """Number of constraints (multipliers per frame)."""
        if self._dense:
            return int(self.phi_q.shape[1])
        return int(self.phi_q[0].shape[0])

    @property
    def n_balanced(self) -> int:
        """Number of balanced multipliers."""
        return len(self.balanced)

    @property
    def is_square(self) -> bool:
        """True if ``n_c == n_q`` (multipliers can be eliminated when Φ_q is non-singular)."""
        return self.n_c == self.n_q

    # -- access -----------------------------------------------------------------------------
    def phi_q_frame(self, k: int) -> sp.csr_matrix:
        """Φ_q of frame ``k`` as a CSR matrix ``(n_c, n_q)``."""
        if self._dense:
            return sp.csr_matrix(self.phi_q[k])
        return self.phi_q[k]

    def phi_q_dense(self) -> np.ndarray:
        """Φ_q of every frame as a dense ``(n_frames, n_c, n_q)`` array (built once)."""
        if self._dense:
            return self.phi_q
        if self._dense_cache is None:
            self._dense_cache = self._build_dense()
        return self._dense_cache

    def _build_dense(self) -> np.ndarray:
        st = self.phi_q_stacked()
        st.sum_duplicates()
        n_c, n_q = self.n_c, self.n_q
        rows = np.repeat(np.arange(st.shape[0]), np.diff(st.indptr))
        out = np.zeros((self.n_frames, n_c, n_q))
        out[rows // n_c, rows % n_c, st.indices % n_q] = st.data
        return out

    def phi_q_stacked(self) -> sp.csr_matrix:
        """Block-diagonal ``(n_frames·n_c, n_frames·n_q)`` CSR matrix of every frame's Φ_q
        (built once per problem; the problem's arrays are not to be changed in place)."""
        if self._stacked is None:
            self._stacked = self._build_stacked()
        return self._stacked

    def _build_stacked(self) -> sp.csr_matrix:
        n_f, n_c, n_q = self.n_frames, self.n_c, self.n_q
        if self._dense:
            mats = [sp.csr_matrix(self.phi_q[k]) for k in range(n_f)]
        else:
            mats = self.phi_q
        nnz = np.array([m.nnz for m in mats])
        offsets = np.concatenate([[0], np.cumsum(nnz)])
        indptr = np.concatenate(
            [mats[0].indptr[:1]] + [m.indptr[1:] + offsets[k] for k, m in enumerate(mats)]
        )
        indices = np.concatenate([m.indices + k * n_q for k, m in enumerate(mats)])
        data = np.concatenate([m.data for m in mats])
        return sp.csr_matrix((data, indices, indptr), shape=(n_f * n_c, n_f * n_q))

    def eom_residual(self, lambdas: np.ndarray, activations: np.ndarray) -> np.ndarray:
        """``‖Φ_qᵀ λ − χᵀ a − b‖∞`` per frame, ``(n_frames,)`` (N, N·m); NaN for NaN frames."""
        lam = np.asarray(lambdas, dtype=float)
        a = np.asarray(activations, dtype=float)
        if self._dense or self._dense_cache is not None:  # (the elimination built it)
            r = np.matmul(lam[:, None, :], self.phi_q_dense())[:, 0, :]
        else:
            r = (self.phi_q_stacked().T @ lam.ravel()).reshape(self.n_frames, self.n_q)
        r -= np.matmul(a[:, None, :], self.chi)[:, 0, :]  # (in place: r is the product's own)
        r -= self.b
        return np.abs(r, out=r).max(axis=1) if r.shape[1] else np.zeros(self.n_frames)

    def subset(self, frames: Sequence[int] | slice) -> AllocationProblem:
        """A new problem holding only the given frames (same muscles and multipliers)."""
        idx = np.arange(self.n_frames)[frames]
        phi = self.phi_q[idx] if self._dense else [self.phi_q[k] for k in idx]
        return AllocationProblem(
            phi_q=phi,
            chi=self.chi[idx],
            b=self.b[idx],
            f_ce=self.f_ce[idx],
            f_pe=self.f_pe[idx],
            f0=self.f0,
            balanced=self.balanced,
            muscle_names=self.muscle_names,
            multiplier_names=self.multiplier_names,
            balanced_names=self.balanced_names,
            time=None if self.time is None else self.time[idx],
            a_min=self.a_min,
            a_max=self.a_max,
            weights=self.weights,
        )


#: the fields of the data (the constructor's): assigning one after construction validates the
#: problem again
_DATA_FIELDS = frozenset(f.name for f in fields(AllocationProblem) if f.init)
