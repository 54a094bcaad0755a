"""Results of a muscle force allocation.

Arrays are frames first: ``activations: (n_frames, n_m)`` (dimensionless), ``forces: (n_frames,
n_m)`` (N), ``lambdas: (n_frames, n_c)`` (N or N·m, the multipliers of ``Φ_qᵀ λ − χᵀ a = b``),
``reserves: (n_frames, n_balanced)`` (N·m for a driver: the generalized force the reserve actuator
supplies, in the same sense as the muscles' ``χᵀ a``; with reserves a balanced multiplier carries
the reserve, ``λ*_j ≈ −reserve_j``), ``eom_residual: (n_frames,)`` = ``‖Φ_qᵀ λ − χᵀ a − b‖∞``
(N, N·m) on the full equation, ``bound_violation: (n_frames,)`` = largest violation of the
activation bounds ``a_min <= a <= a_max`` (0 and 1 unless the problem gives others) and of
``|λ*_j + reserve_j| <= ε``, ``solve_time: (n_frames,)`` (s; with one
block-diagonal solve over all frames it is that solve's time shared equally between its frames).

A frame that failed keeps its status (``infeasible``, ``unbounded``, ``solver_error``) and NaNs in
every array; it never raises.
"""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np

from musclealloc.allocation.native import Certificate
from musclealloc.allocation.solvers import STATUSES
from musclealloc.exceptions import AllocationError

if TYPE_CHECKING:  # (pandas is imported when a table is asked for)
    import pandas as pd

__all__ = ["AllocationResult", "AllocationSummary", "FrameResult"]

_SOLVED = ("optimal", "optimal_inaccurate")


@dataclass(frozen=True)
class FrameResult:
    """The result of one frame (see the module docstring for units)."""

    index: int
    time: float | None
    status: str
    objective: float
    activations: np.ndarray
    forces: np.ndarray
    lambdas: np.ndarray
    reserves: np.ndarray
    eom_residual: float
    bound_violation: float
    solve_time: float
    formulation: str

    @property
    def ok(self) -> bool:
        """True if the frame was solved (``optimal`` or ``optimal_inaccurate``)."""
        return self.status in _SOLVED


@dataclass(frozen=True)
class AllocationSummary:
    """Counts and extremes of an :class:`AllocationResult`; ``str()`` gives a short report.

    ``time_per_frame`` is ``total_time / n_frames`` (s); ``max_frame_time`` the largest per-frame
    ``solve_time`` (s).
    """

    criterion: str
    solver: str
    method: str
    n_frames: int
    status_counts: dict[str, int]
    max_eom_residual: float
    max_bound_violation: float
    max_reserve: float
    total_time: float
    time_per_frame: float
    max_frame_time: float

    def __str__(self) -> str:
        counts = ", ".join(f"{k}: {v}" for k, v in self.status_counts.items() if v)
        lines = [
            f"allocation: criterion={self.criterion}, solver={self.solver}, method={self.method}",
            f"  frames: {self.n_frames} ({counts})",
            f"  max EOM residual: {self.max_eom_residual:.3g}",
            f"  max bound violation: {self.max_bound_violation:.3g}",
        ]
        if np.isfinite(self.max_reserve):
            lines.append(f"  max |reserve|: {self.max_reserve:.6g}")
        lines.append(
            f"  time: {self.total_time * 1e3:.3f} ms total, "
            f"{self.time_per_frame * 1e3:.4f} ms/frame (slowest frame "
            f"{self.max_frame_time * 1e3:.4f} ms)"
        )
        return "\n".join(lines)


@dataclass
class AllocationResult:
    """Per-frame results of :func:`musclealloc.allocation.core.allocate` (shapes in the module
    docstring).

    Attributes:
        criterion: criterion description (e.g. ``"cubic"``).
        solver: solver used.
        method: requested method (``auto``, ``reduced``, ``full``, ``cvxpy``).
        status: ``(n_frames,)`` one of :data:`musclealloc.allocation.solvers.STATUSES` per frame.
        raw_status: ``(n_frames,)`` the backend's own status text.
        formulation: ``(n_frames,)`` formulation each frame was solved with (``reduced``,
            ``full``, ``cvxpy``).
        objective: ``(n_frames,)`` criterion value (without the reserve penalty).
        total_time: wall time of the whole allocation (s).
        solve_time_shared: True when ``solve_time`` is each frame's share of vectorised or
            block-diagonal solves over many frames (their time divided equally), False when it
            is the frame's own solve (plus its share of the one-off set-up).
        epsilon: bound on the balanced multipliers (N·m).
        reserve_weight: penalty weight of the reserves, or None without reserves.
        certificate: per-frame :class:`~musclealloc.allocation.native.Certificate` (duality gap,
            balance multipliers, KKT residuals, saturated muscles; for an infeasible frame the
            joint, direction, required moment and capacity). NaN where a frame was not certified
            (failed, or solved by a solver whose answer could not be polished).
    """

    criterion: str
    solver: str
    method: str
    status: np.ndarray
    raw_status: np.ndarray
    formulation: np.ndarray
    objective: np.ndarray
    activations: np.ndarray
    forces: np.ndarray
    lambdas: np.ndarray
    reserves: np.ndarray
    eom_residual: np.ndarray
    bound_violation: np.ndarray
    solve_time: np.ndarray
    total_time: float
    epsilon: float
    solve_time_shared: bool = True
    reserve_weight: float | None = None
    muscle_names: tuple[str, ...] | None = None
    multiplier_names: tuple[str, ...] | None = None
    balanced_names: tuple[str, ...] | None = None
    time: np.ndarray | None = None
    certificate: Certificate | None = None
    extra: dict[str, object] = field(default_factory=dict)

    @property
    def n_frames(self) -> int:
        """Number of frames."""
        return int(self.status.shape[0])

    @property
    def ok(self) -> np.ndarray:
        """``(n_frames,)`` bool: frame solved (``optimal`` or ``optimal_inaccurate``)."""
        return np.isin(self.status, _SOLVED)

    def __len__(self) -> int:
        return self.n_frames

    def frame(self, k: int) -> FrameResult:
        """The result of frame ``k`` (negative: from the end).

        Raises:
            AllocationError: ``k`` is not a frame of the result.
        """
        if not -self.n_frames <= int(k) < self.n_frames:
            raise AllocationError(f"frame {k} is out of range: the result has {self.n_frames} "
                                  f"frames (0 to {self.n_frames - 1})")
        k = int(np.arange(self.n_frames)[k])
        return FrameResult(
            index=k,
            time=None if self.time is None else float(self.time[k]),
            status=str(self.status[k]),
            objective=float(self.objective[k]),
            activations=self.activations[k].copy(),
            forces=self.forces[k].copy(),
            lambdas=self.lambdas[k].copy(),
            reserves=self.reserves[k].copy(),
            eom_residual=float(self.eom_residual[k]),
            bound_violation=float(self.bound_violation[k]),
            solve_time=float(self.solve_time[k]),
            formulation=str(self.formulation[k]),
        )

    @property
    def frames(self) -> list[FrameResult]:
        """Every frame as a :class:`FrameResult`."""
        return [self.frame(k) for k in range(self.n_frames)]

    def __iter__(self) -> Iterator[FrameResult]:
        return iter(self.frames)

    def tables(self, *, lambdas: bool = False) -> dict[str, pd.DataFrame]:
        """The result as tables, one row per frame (those a study writes as CSV files:
        :func:`musclealloc.allocation.tables.allocation_tables`): ``activations``, ``forces``
        (N), ``frames`` (status, objective, ``eom_residual``, the solve time in ms — column
        ``solve_ms_share`` when frames were solved together —, reserves, the certificate) and,
        with ``lambdas``, the multipliers; a ``time_s`` column first when the problem had
        times."""
        from musclealloc.allocation.tables import allocation_tables

        out = allocation_tables(self, self.time, None, lambdas=lambdas)
        return {name.removesuffix(".csv"): table for name, table in out.items()}

    def to_dataframe(self, table: str = "frames") -> pd.DataFrame:
        """One of :meth:`tables`: ``"activations"``, ``"forces"``, ``"frames"`` or
        ``"lambdas"``.

        Raises:
            AllocationError: another name.
        """
        names = ("activations", "forces", "frames", "lambdas")
        if table not in names:
            raise AllocationError(f"to_dataframe: unknown table {table!r} (use "
                                  f"{', '.join(map(repr, names))})")
        return self.tables(lambdas=table == "lambdas")[table]

    def status_counts(self) -> dict[str, int]:
        """Number of frames per status (every status of :data:`STATUSES`, zeros included)."""
        return {s: int(np.count_nonzero(self.status == s)) for s in STATUSES}

    def reserve_by_name(self) -> dict[str, np.ndarray]:
        """Reserves per balanced multiplier name, each ``(n_frames,)``."""
        names = self.balanced_names or tuple(f"balanced[{j}]" for j in
                                             range(self.reserves.shape[1]))
        return {n: self.reserves[:, j] for j, n in enumerate(names)}

    def summary(self) -> AllocationSummary:
        """Frames per status, max residual and violation, total and per-frame time."""

        def _nanmax(x: np.ndarray) -> float:
            x = np.asarray(x, dtype=float)
            return float(np.nanmax(x)) if x.size and np.any(np.isfinite(x)) else float("nan")

        return AllocationSummary(
            criterion=self.criterion,
            solver=self.solver,
            method=self.method,
            n_frames=self.n_frames,
            status_counts=self.status_counts(),
            max_eom_residual=_nanmax(self.eom_residual),
            max_bound_violation=_nanmax(self.bound_violation),
            max_reserve=_nanmax(np.abs(self.reserves)) if self.reserve_weight is not None
            else float("nan"),
            total_time=float(self.total_time),
            time_per_frame=float(self.total_time) / max(self.n_frames, 1),
            max_frame_time=_nanmax(self.solve_time),
        )
