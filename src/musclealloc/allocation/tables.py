"""The tables of an allocation result (frames first, one row per frame): ``activations``
(dimensionless), ``forces`` (N), ``frames`` (status, objective, the equations' residual
``eom_residual`` N or N·m, the solve time in ms, the reserves N·m, the certificate's columns) and
``lambdas`` (the multipliers, N or N·m): what a study writes as ``activations.csv``, ... and what
:meth:`musclealloc.allocation.solution.AllocationResult.to_dataframe` returns.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np
import pandas as pd

__all__ = ["allocation_tables", "certificate_columns"]


def allocation_tables(
    res: Any, time_s: np.ndarray | None, stride_pct: np.ndarray | None, *,
    lambdas: bool = False
) -> dict[str, pd.DataFrame]:
    """The tables of one criterion × solver: ``activations.csv``, ``forces.csv``,
    ``frames.csv`` (and ``lambdas.csv``).

    ``frames.csv`` has one row per frame; its time column is ``solve_ms`` when each frame was
    solved on its own, and ``solve_ms_share`` when frames were solved together (one vectorised
    or block-diagonal solve, :attr:`AllocationResult.solve_time_shared`): then each row holds its
    share of that joint solve (its time / its frames), not a time of its own. The certificate
    columns follow (:func:`certificate_columns`).

    Args:
        res: the :class:`~musclealloc.allocation.solution.AllocationResult`.
        time_s: ``(n_frames,)`` time of each frame, s (None: no ``time_s`` column).
        stride_pct: ``(n_frames,)`` % of stride of each frame (NaN where none; None: no
            ``stride_pct`` column).
        lambdas: also the multipliers table ``lambdas.csv``.

    Returns:
        File name -> table (one row per frame; activations dimensionless, forces N).
    """
    names = list(res.muscle_names or [f"muscle{j}" for j in range(res.activations.shape[1])])
    lead = {k: v for k, v in (("time_s", time_s), ("stride_pct", stride_pct)) if v is not None}
    out = {
        "activations.csv": pd.DataFrame(
            {**lead, **{n: res.activations[:, j] for j, n in enumerate(names)}}),
        "forces.csv": pd.DataFrame({**lead, **{n: res.forces[:, j] for j, n in enumerate(names)}}),
    }
    time_col = "solve_ms_share" if getattr(res, "solve_time_shared", True) else "solve_ms"
    cols: dict[str, Any] = {
        **lead,
        "status": res.status,
        "objective": res.objective,
        "eom_residual": res.eom_residual,
        time_col: np.asarray(res.solve_time) * 1e3,
    }
    bal = list(res.balanced_names or [f"balanced{j}" for j in range(res.reserves.shape[1])])
    for j, b in enumerate(bal):
        cols[f"reserve_{b}_Nm"] = res.reserves[:, j]
    cols["bound_violation"] = res.bound_violation
    cols.update(certificate_columns(res.certificate, bal))
    cols["frame"] = np.arange(res.n_frames)
    cols["formulation"] = res.formulation
    cols["raw_status"] = res.raw_status
    out["frames.csv"] = pd.DataFrame(cols)
    if lambdas:
        mult = list(res.multiplier_names or [f"lambda{j}" for j in range(res.lambdas.shape[1])])
        out["lambdas.csv"] = pd.DataFrame({**{k: v for k, v in lead.items() if k == "time_s"},
                                           **{m: res.lambdas[:, j] for j, m in enumerate(mult)}})
    return out


def certificate_columns(cert: Any, balanced: Sequence[str]) -> dict[str, Any]:
    """frames.csv columns of the per-frame certificate
    (:class:`musclealloc.allocation.native.Certificate`).

    Args:
        cert: the certificate (None: no columns).
        balanced: the balanced multipliers' names, in the certificate's order.

    Returns:
        Column name -> ``(n_frames,)`` values.
    """
    if cert is None:
        return {}
    cols: dict[str, Any] = {
        "duality_gap": cert.gap,
        "rel_duality_gap": cert.rel_gap,
    }
    for j, b in enumerate(balanced):
        cols[f"marginal_cost_{b}_per_Nm"] = cert.y[:, j]
    def named(k: int, j: int) -> str:  # (−2: the rows of the combination, "shoulder+elbow")
        if j >= 0:
            return balanced[j]
        if j == -2:
            w = cert.shortfall_weights[k]
            return "+".join(b for b, v in zip(balanced, w, strict=True) if v != 0.0)
        return ""

    joint = np.array([named(k, j) for k, j in enumerate(cert.shortfall_joint)], dtype=object)
    cols.update({
        "kkt_band_residual_Nm": cert.band_residual,
        "kkt_stationarity": cert.stationarity,
        "kkt_complementarity": cert.complementarity,
        "n_saturated": cert.n_saturated,
        "shortfall_joint": joint,
        "shortfall_direction": cert.shortfall_direction,
        "shortfall_required_Nm": cert.required,
        "shortfall_capacity_Nm": cert.capacity,
    })
    return cols
