"""Applied loads and their generalized forces.

A force ``F`` at a body point ``P`` (``r_P = C_P q_i``) contributes ``C_Pᵀ F`` to body i's
generalized force (virtual work δr_P·F = δq_iᵀ C_Pᵀ F). A pure moment τ on body i contributes
``[0, 0, −τ u_y, τ u_x]`` (δθ = u⊥·δu for a unit vector u). Gravity contributes
``[m g_x, m g_y, 0, 0]`` per body since the body's point is its centre of mass.

Shapes: ``q: (n_frames, n_q)``, ``t: (n_frames,)``; forces ``(n_frames, 2)`` N (or ``(2,)`` for a
constant); moments ``(n_frames,)`` N·m; the result of :func:`generalized_forces` is
``(n_frames, n_q)``.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np

from fccf.engine.body import local_coordinates, perp
from fccf.engine.model import Model
from fccf.exceptions import ModelError

__all__ = [
    "PointForce",
    "GlobalPointForce",
    "PureMoment",
    "generalized_forces",
    "gravity_forces",
]


def _series(value: object, n: int, width: int | None, where: str, t: np.ndarray) -> np.ndarray:
    if callable(value):
        value = value(t)
    arr = np.asarray(value, dtype=float)
    shape = (n,) if width is None else (n, width)
    if arr.shape == shape[1:] or arr.ndim == 0:
        arr = np.broadcast_to(arr, shape)
    if arr.shape != shape:
        raise ModelError(f"{where}: expected shape {shape} or {shape[1:]}, got {arr.shape}")
    if not np.all(np.isfinite(arr)):
        bad = np.unique(np.nonzero(~np.isfinite(arr))[0])[:10]
        raise ModelError(f"{where}: non-finite values at frames {bad.tolist()}")
    return arr


@dataclass
class PointForce:
    """A force (N, global axes) at a body-fixed point (name or local ``(ξ, η)``)."""

    body: str
    point: str | tuple[float, float]
    force: np.ndarray | Sequence[float] | Callable[[np.ndarray], np.ndarray]
    name: str = "force"

    def generalized(self, model: Model, q: np.ndarray, t: np.ndarray) -> np.ndarray:
        """Generalized force ``(n_frames, n_q)``."""
        n = q.shape[0]
        f = _series(self.force, n, 2, f"load {self.name!r} on body {self.body!r}", t)
        c = model.point_matrix(self.body, self.point)
        out = np.zeros((n, model.n_q))
        out[:, model.q_slice(self.body)] = f @ c
        return out


@dataclass
class GlobalPointForce:
    """A force (N) applied on a body at a *global* point ``position: (n_frames, 2)`` (m) that may
    move over the body, e.g. a ground reaction at the centre of pressure. In each frame the
    point's local coordinates follow from q, and the generalized force is ``C_Pᵀ F``."""

    body: str
    position: np.ndarray
    force: np.ndarray
    name: str = "force"

    def generalized(self, model: Model, q: np.ndarray, t: np.ndarray) -> np.ndarray:
        """Generalized force ``(n_frames, n_q)``."""
        n = q.shape[0]
        where = f"load {self.name!r} on body {self.body!r}"
        f = _series(self.force, n, 2, where, t)
        p = _series(self.position, n, 2, where + " (position)", t)
        s = model.q_slice(self.body)
        loc = local_coordinates(q[:, s], p)
        xi, eta = loc[:, 0], loc[:, 1]
        out = np.zeros((n, model.n_q))
        out[:, s.start] = f[:, 0]
        out[:, s.start + 1] = f[:, 1]
        out[:, s.start + 2] = xi * f[:, 0] + eta * f[:, 1]
        out[:, s.start + 3] = -eta * f[:, 0] + xi * f[:, 1]
        return out


@dataclass
class PureMoment:
    """A pure moment (N·m, CCW positive) on a body."""

    body: str
    moment: np.ndarray | float | Callable[[np.ndarray], np.ndarray]
    name: str = "moment"

    def generalized(self, model: Model, q: np.ndarray, t: np.ndarray) -> np.ndarray:
        """Generalized force ``(n_frames, n_q)``: τ u⊥ on the u entries."""
        n = q.shape[0]
        tau = _series(self.moment, n, None, f"load {self.name!r} on body {self.body!r}", t)
        s = model.q_slice(self.body)
        out = np.zeros((n, model.n_q))
        out[:, s.start + 2 : s.start + 4] = tau[:, None] * perp(q[:, s.start + 2 : s.start + 4])
        return out


def gravity_forces(
    model: Model, n_frames: int, *, gravity: tuple[float, float] | None = None
) -> np.ndarray:
    """Generalized gravity forces ``(n_frames, n_q)``: ``m g`` on each body's CoM.

    Args:
        model: the model (body masses, kg).
        n_frames: rows of the result.
        gravity: gravitational acceleration ``(g_x, g_y)``, m/s² (default: the model's).

    Returns:
        ``(n_frames, n_q)``: ``m g`` (N) in each body's ``x, y`` columns, 0 elsewhere.
    """
    g = model.gravity if gravity is None else gravity
    row = np.zeros(model.n_q)
    for i, b in enumerate(model.bodies):
        row[4 * i] = b.mass * g[0]
        row[4 * i + 1] = b.mass * g[1]
    return np.broadcast_to(row, (n_frames, model.n_q)).copy()


def generalized_forces(
    model: Model,
    q: np.ndarray,
    t: np.ndarray,
    loads: Sequence[object] = (),
    *,
    gravity: bool = True,
) -> np.ndarray:
    """Gravity (if ``gravity``) plus the ``loads``' generalized forces, ``(n_frames, n_q)``.

    Args:
        model: the model.
        q: positions ``(n_frames, n_q)`` (m; unit vectors).
        t: times ``(n_frames,)``, s (time-dependent loads are evaluated there).
        loads: load objects of this module (each with ``generalized(model, q, t)``).
        gravity: include the model's gravity.

    Returns:
        ``(n_frames, n_q)`` generalized forces (N on the point coordinates, N·m on the unit
        vectors).
    """
    q = np.atleast_2d(np.asarray(q, float))
    t = np.atleast_1d(np.asarray(t, float))
    g = gravity_forces(model, q.shape[0]) if gravity else np.zeros((q.shape[0], model.n_q))
    if hasattr(loads, "generalized") or not isinstance(loads, Sequence) or isinstance(loads,
                                                                                       str):
        raise ModelError(f"loads must be a list of load objects (fccf.engine.loads: PointForce, "
                         f"...), got {type(loads).__name__}"
                         + (" (one load: give [load])" if hasattr(loads, "generalized") else ""))
    for k, load in enumerate(loads):
        if not hasattr(load, "generalized"):
            raise ModelError(f"loads[{k}] is not a load object (fccf.engine.loads: PointForce, "
                             f"...): got {load!r}")
        g += load.generalized(model, q, t)
    return g
