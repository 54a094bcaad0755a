"""Kinematic analysis of a fully driven model: positions, velocities, accelerations.

For a model whose constraints (joints + drivers) fix every coordinate (``n_c == n_q``):

- positions: Newton–Raphson on Φ(q, t) = 0, frame by frame, each frame starting from the previous
  solution extrapolated with its velocity (or from user guesses ``q_guess: (n_frames, n_q)``);
- velocities: Φ_q q̇ = −Φ_t;
- accelerations: Φ_q q̈ = γ.

Velocity and acceleration solves are done for all frames at once with one sparse LU of the
block-diagonal Jacobian (shared by both). The driver functions of time are evaluated once per set
of frames and shared by Φ, Φ_q, Φ_t and γ.
Arrays: ``t: (n_frames,)`` s, ``q, qd, qdd: (n_frames, n_q)``.

Examples:
    A rod (L = 1 m) pinned at one end and driven at a constant ω = 2 rad/s (angle ``2 t``):
    its centre of mass, at L/2 from the pin, moves at (L/2) ω = 1 m/s with the centripetal
    acceleration (L/2) ω² = 2 m/s², and its angle at t = 0, 0.5, 1 s is 0, 1, 2 rad.

    >>> import numpy as np
    >>> from fccf.engine.functions import Polynomial
    >>> from fccf.engine.kinematics import analyse_kinematics
    >>> from fccf.engine.model import Model
    >>> model = Model("spinning rod")
    >>> rod = model.add_body("rod", mass=2.0, inertia=2.0 / 12, points={"pivot": (-0.5, 0.0)},
    ...                      pose=(0.5, 0.0, 0.0))
    >>> pin = model.add_revolute("pin", body_i="rod", point_i="pivot", ground=(0.0, 0.0))
    >>> spin = model.add_absolute_angle_driver("spin", body="rod", angle=Polynomial((0.0, 2.0)))
    >>> t = np.array([0.0, 0.5, 1.0])                 # s
    >>> kin = analyse_kinematics(model, t)
    >>> kin.q.shape                                   # (n_frames, n_q): x, y, u_x, u_y
    (3, 4)
    >>> model.body_angle(kin.q, "rod")                # rad
    array([0., 1., 2.])
    >>> np.linalg.norm(kin.qd[:, 0:2], axis=1)        # centre-of-mass speed, m/s
    array([1., 1., 1.])
    >>> np.linalg.norm(kin.qdd[:, 0:2], axis=1)       # its acceleration, m/s²
    array([2., 2., 2.])
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass, field

import numpy as np
import scipy.sparse as sp

from fccf.engine.body import holds_complex
from fccf.engine.constraints import GROUND, AngleDriver, Revolute
from fccf.engine.graphs import maximum_matching, strong_components
from fccf.engine.model import Jacobian, Model
from fccf.exceptions import ConvergenceError, ModelError

__all__ = [
    "KinematicsResult",
    "solve_positions",
    "solve_velocities",
    "solve_accelerations",
    "analyse_kinematics",
    "solve_frames",
    "FrameFactor",
    "factor_frames",
]


@dataclass
class KinematicsResult:
    """Positions, velocities and accelerations over frames, with the largest residuals."""

    t: np.ndarray
    q: np.ndarray
    qd: np.ndarray
    qdd: np.ndarray
    max_position_residual: float
    max_velocity_residual: float
    max_acceleration_residual: float
    iterations: np.ndarray
    #: Φ_q at ``q`` and its LU (:class:`FrameFactor`), kept so that inverse dynamics on these
    #: positions solves Φ_qᵀ λ = g − M q̈ with the same factorisation.
    jacobian: Jacobian | None = field(default=None, repr=False, compare=False)
    factor: FrameFactor | None = field(default=None, repr=False, compare=False)
    #: per frame, an estimate of the 1-norm condition number of Φ_q (``(n_frames,)``; see
    #: :data:`SINGULAR_CONDITION`)
    condition: np.ndarray | None = field(default=None, repr=False, compare=False)
    #: the model's constraints when these were solved (:meth:`fccf.engine.model.Model.
    #: _constraint_state`): inverse dynamics reuses ``factor`` and skips its constraint check
    #: only for the same model in the same state (not another model's, nor after a driver
    #: changed)
    model_state: tuple | None = field(default=None, repr=False, compare=False)


#: the estimated 1-norm condition number of Φ_q above which a frame is near a singular
#: configuration (a four-bar's dead point, a chain at full reach): its velocities, accelerations
#: and multipliers there are unreliable (a parallelogram through its collinear position gave a
#: torque of −4.6e5 N·m between neighbours of 8.8, and the rocker turning backwards, with tiny
#: residuals). Well-posed models in metres are at 5–150 (Winter's leg 5.7, gait10dof18musc 10,
#: the 15-body model 14 standing, 110–134 walking); that frame was at 4e7, its neighbours at
#: 1.6e3. The number grows with the ratio of the model's lengths to 1 m.
SINGULAR_CONDITION = 1e6


class SingularConfigurationWarning(UserWarning):
    """Frames whose Φ_q is nearly singular (:data:`SINGULAR_CONDITION`)."""


def _condition(jac: Jacobian, lu: FrameFactor) -> np.ndarray:
    """``‖Φ_q‖₁ · est(‖Φ_q⁻¹‖₁)`` per frame, Hager's estimate of the inverse's norm (a lower
    bound, as a rule within a small factor): three solves vectorised over the frames."""
    n_f, n = jac.n_frames, jac.shape[1]
    if n == 0:
        return np.ones(n_f)
    y = lu.solve(np.full((n_f, n), 1.0 / n))
    est = np.abs(y).sum(axis=1)
    xi = np.where(y >= 0.0, 1.0, -1.0)
    z = lu.solve(xi, transpose=True)
    e = np.zeros((n_f, n))
    e[np.arange(n_f), np.argmax(np.abs(z), axis=1)] = 1.0
    est = np.maximum(est, np.abs(lu.solve(e)).sum(axis=1))
    col = (lu._scatter(True) @ np.abs(jac.values).T).T  # (n_f, n): column sums of |Φ_q|
    return col.max(axis=1) * est


def _require_square(model: Model) -> None:
    if model.n_c > model.n_q:
        raise ModelError(
            f"model {model.name!r} is over-constrained: {model.n_c} constraint equations for "
            f"{model.n_q} coordinates ({model.dof} DOF, {len(model.drivers)} driver(s) given)"
        )
    if model.n_c != model.n_q:
        raise ModelError(
            f"model {model.name!r} is not fully driven: {model.n_c} constraint equations for "
            f"{model.n_q} coordinates ({model.dof} DOF need {model.dof} driver equations, "
            f"{len(model.drivers)} driver(s) given)"
        )


#: the four coordinates of every body, in the order of ``q``
_COORDINATES = ("x", "y", "u_x", "u_y")


def _frame_list(idx: np.ndarray, limit: int = 5) -> str:
    """``frame 5`` / ``frames 5, 7`` / ``frames 5, 7, 9, 11, 13 and 20 more`` (0-based)."""
    shown = ", ".join(str(int(k)) for k in idx[:limit])
    more = f" and {idx.size - limit} more" if idx.size > limit else ""
    return f"frame{'s' if idx.size > 1 else ''} {shown}{more}"


def _as_float(value: object, name: str, who: str, expected: str) -> np.ndarray:
    """``value`` as a float array, or a :class:`ModelError` naming ``name`` (not numpy's)."""
    if holds_complex(value):  # (float() would drop the imaginary part, with a warning only)
        raise ModelError(f"{who}: {name} must be real numbers {expected}, got complex ones")
    try:
        return np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise ModelError(f"{who}: {name} must be an array of numbers {expected}, got "
                         f"{type(value).__name__}") from None


def _check_times(t: object, who: str, n_frames: int | None = None, name: str = "t"
                 ) -> np.ndarray:
    """The times ``t`` as a float ``(n_frames,)`` array (a scalar is one frame). Without
    ``n_frames`` (``t`` gives the frames) at least one time is needed; with ``n_frames`` (the
    frames of ``q``), a single time also stands for every frame, as :meth:`Model.jacobian`
    takes it. Repeated and decreasing times are allowed (every frame is analysed at its own
    time).

    Raises:
        ModelError: ``t`` not 1-D, empty, of another length than ``n_frames`` or not finite,
            naming the frames.
    """
    arr = _as_float(t, name, who, "(n_frames,), s")
    if arr.ndim == 0:
        arr = arr.reshape(1)
    if arr.ndim != 1:
        raise ModelError(f"{who}: {name} must have shape (n_frames,) (times, s), got shape "
                         f"{arr.shape}")
    if n_frames is None and arr.shape[0] == 0:
        raise ModelError(f"{who}: {name} is empty; at least 1 frame is needed (shape "
                         "(n_frames,), s)")
    if n_frames is not None and arr.shape[0] != n_frames and not (arr.shape[0] == 1
                                                                   and n_frames > 0):
        raise ModelError(f"{who}: {name} must have shape ({n_frames},) (one time per frame of "
                         f"q) or (1,) (one time for all), got shape {arr.shape}")
    if not np.isfinite(arr).all():
        bad = np.flatnonzero(~np.isfinite(arr))
        raise ModelError(f"{who}: {name} is not finite at {_frame_list(bad)} ({name}[{bad[0]}] "
                         f"= {float(arr[bad[0]])!r}); times must be finite, s")
    return arr


def _check_frames(x: object, name: str, model: Model, who: str, n_frames: int | None = None
                  ) -> np.ndarray:
    """``x`` (q, qd, qdd, q_guess) as a float ``(n_frames, n_q)`` array (one configuration
    ``(n_q,)`` is one frame), shape only (:func:`_check_finite` after the times).

    Raises:
        ModelError: another shape (``n_frames``: the frames required), naming ``name``.
    """
    n_q = model.n_q
    arr = _as_float(x, name, who, f"(n_frames, {n_q})")
    if arr.ndim == 1 and arr.shape[0] == n_q:
        arr = arr[None, :]
    if arr.ndim != 2 or arr.shape[1] != n_q or (n_frames is not None
                                                and arr.shape[0] != n_frames):
        shape = (f"(n_frames, {n_q}) (frames first, n_q = {n_q} coordinates of model "
                 f"{model.name!r})" if n_frames is None else
                 f"({n_frames}, {n_q}) (the {n_frames} frames of q, n_q = {n_q} coordinates "
                 f"of model {model.name!r})")
        raise ModelError(f"{who}: {name} must have shape {shape}, got shape {arr.shape}")
    return arr


def _check_newton(model: Model, t: object, q0: object, q_guess: object, tol: object,
                  max_iter: object, who: str
                  ) -> tuple[np.ndarray, np.ndarray | None, np.ndarray | None, float, int]:
    """The arguments of :func:`solve_positions`, checked: ``(t, q0, q_guess, tol, max_iter)``.

    Raises:
        ModelError: naming the argument (and the frame, time and coordinate of a non-finite
            entry).
    """
    t = _check_times(t, who)
    if q0 is not None and q_guess is not None:  # (q0 had been ignored without a word)
        raise ModelError(f"{who}: give q0 (the earliest frame's guess) or q_guess (one per "
                         "frame), not both")
    if q_guess is not None:
        q_guess = _check_frames(q_guess, "q_guess", model, who, t.shape[0])
        _check_finite(q_guess, "q_guess", model, who, t)
    if q0 is not None:
        q0 = _as_float(q0, "q0", who, f"({model.n_q},)")
        if q0.shape != (model.n_q,):
            raise ModelError(f"{who}: q0 must have shape (n_q = {model.n_q},) for model "
                             f"{model.name!r}, got shape {q0.shape}")
        _check_finite_state(q0, "q0", model, who)
    _check_positive(tol, "tol", who)
    integer = isinstance(max_iter, (int, np.integer))
    if isinstance(max_iter, (bool, np.bool_)) or not integer or max_iter < 0:
        raise ModelError(f"{who}: max_iter must be an integer >= 0, got {max_iter!r}")
    return t, q0, q_guess, tol, max_iter


def _check_finite_state(x: np.ndarray, name: str, model: Model, who: str) -> None:
    """Every entry of one configuration or velocity ``x: (n_q,)`` finite.

    Raises:
        ModelError: naming ``name`` and its first non-finite coordinate (body, component).
    """
    if not np.isfinite(x).all():
        j = int(np.flatnonzero(~np.isfinite(x))[0])
        raise ModelError(f"{who}: {name} is not finite at {_coordinate(model, j)} = "
                         f"{float(x[j])!r}")


def _coordinate(model: Model, j: int) -> str:
    """``coordinate 6 (body 'leg' u_x)``."""
    return f"coordinate {j} (body {model.bodies[j // 4].name!r} {_COORDINATES[j % 4]})"


def _check_positive(value: object, name: str, who: str, *, or_none: bool = False) -> None:
    """``value`` a finite number > 0 (a bool is not one).

    Raises:
        ModelError: naming ``who`` and ``name`` (``or_none``: the message says None is taken).
    """
    number = isinstance(value, (int, float, np.integer, np.floating))
    if isinstance(value, (bool, np.bool_)) or not number or not np.isfinite(value) or value <= 0:
        raise ModelError(f"{who}: {name} must be a finite number > 0{' or None' * or_none}, got "
                         f"{value!r}")


def _check_finite(x: np.ndarray, name: str, model: Model, who: str, t: np.ndarray) -> None:
    """Every entry of ``x: (n_frames, n_q)`` finite (one vectorised test; the details only on
    failure).

    Raises:
        ModelError: naming ``name``, the first frame not finite (index and time ``t``), its
            first such coordinate and how many frames are not finite.
    """
    if np.isfinite(x).all():
        return
    bad = ~np.isfinite(x)
    rows = np.flatnonzero(bad.any(axis=1))
    k = int(rows[0])
    j = int(np.flatnonzero(bad[k])[0])
    tk = float(t[k] if t.shape[0] > 1 else t[0])
    more = f"; {rows.size} frames not finite: {_frame_list(rows)}" if rows.size > 1 else ""
    raise ModelError(f"{who}: {name} is not finite at frame {k} (t = {tk:g} s), "
                     f"{_coordinate(model, j)} = {float(x[k, j])!r}{more}")


def solve_frames(jac: Jacobian, rhs: np.ndarray, *, transpose: bool = False) -> np.ndarray:
    """Solve Φ_q x = rhs (or Φ_qᵀ x = rhs) for every frame with one sparse LU.

    ``rhs: (n_frames, n)`` -> ``(n_frames, n)``. Raises :class:`ModelError` if Φ_q is singular
    in some frame (redundant or conflicting constraints), naming the first such frame.

    Args:
        jac: Φ_q over frames (square, ``n × n`` per frame).
        rhs: right-hand sides ``(n_frames, n)``.
        transpose: solve with Φ_qᵀ instead of Φ_q.
    """
    return factor_frames(jac).solve(rhs, transpose=transpose)


#: Largest diagonal block (equations) of the block-triangular solve; models with larger
#: strongly coupled blocks (closed loops of many bodies) use the sparse LU.
_MAX_BLOCK = 12
_BLOCK_PLANS: dict[tuple, _BlockPlan | None] = {}


class _BlockPlan:
    """The block-triangular form of a square sparsity pattern (built once per pattern).

    A perfect matching of equations to coordinates and the strongly connected components of
    the matched pattern (Dulmage–Mendelsohn, coarse) order Φ_q as block lower triangular: in a
    tree of bodies every body's four equations (its unit vector, the joint to its parent, its
    driver) involve only its own four coordinates and its parent's, so the diagonal blocks are
    4 × 4 and a solve is a sweep from the root (Φ_q x = b) or from the leaves (Φ_qᵀ y = b).

    Per block ``b`` (in dependency order): its equations ``rows``, coordinates ``cols``, the
    pattern positions of its diagonal block ``diag (k, k)`` and of its coupling to earlier
    coordinates ``coupling (k, m)`` (``others (m,)`` those coordinates; −1: no entry)."""

    def __init__(self, rows: np.ndarray, cols: np.ndarray, n: int) -> None:
        match = maximum_matching(rows, cols, n)  # the coordinate matched to each equation
        if np.any(match < 0):
            raise ValueError("structurally singular")
        eq_of = np.empty(n, dtype=int)
        eq_of[match] = np.arange(n)  # the equation matched to each coordinate
        n_blocks, label = strong_components(rows, eq_of[cols], n)
        if np.bincount(label).max() > _MAX_BLOCK:
            raise ValueError("blocks too large")
        # dependency order: block A before B when an equation of B uses a coordinate of A
        bi, bj = label[rows], label[eq_of[cols]]
        off = bi != bj
        dep = sp.csr_matrix((np.ones(int(off.sum())), (bi[off], bj[off])),
                            shape=(n_blocks, n_blocks))
        order, indeg = [], np.asarray((dep != 0).sum(axis=1)).ravel()
        users = dep.tocsc()
        ready = [b for b in range(n_blocks) if indeg[b] == 0]
        while ready:
            b = ready.pop()
            order.append(b)
            for u in users.indices[users.indptr[b]:users.indptr[b + 1]]:
                indeg[u] -= 1
                if indeg[u] == 0:
                    ready.append(u)
        if len(order) != n_blocks:  # pragma: no cover (components are acyclic by definition)
            raise ValueError("cyclic blocks")
        #: what solvers derived from the plan once (keyed by the solver)
        self.cache: dict[object, object] = {}
        pos = {(int(r), int(c)): k for k, (r, c) in enumerate(zip(rows, cols, strict=True))}
        self.blocks: list[tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]] = []
        col_block = label[eq_of]  # block of each coordinate
        for b in order:
            r_b = np.sort(np.flatnonzero(label == b))
            c_b = match[r_b]
            diag = np.array([[pos.get((int(r), int(c)), -1) for c in c_b] for r in r_b])
            others = np.unique([c for r in r_b for c in cols[rows == r] if col_block[c] != b])
            coup = np.array([[pos.get((int(r), int(c)), -1) for c in others] for r in r_b],
                            dtype=int).reshape(len(r_b), len(others))
            self.blocks.append((r_b, c_b, diag, others.astype(int), coup))


def _block_plan(jac: Jacobian) -> _BlockPlan | None:
    """The cached :class:`_BlockPlan` of ``jac``'s pattern, or None (use the sparse LU)."""
    nr, nc = jac.shape
    if nr != nc or nr == 0:
        return None
    key = (nr, jac.rows.tobytes(), jac.cols.tobytes())
    if key not in _BLOCK_PLANS:
        keys = np.asarray(jac.rows, np.int64) * nc + jac.cols
        try:
            plan = None if np.unique(keys).size != keys.size else _BlockPlan(
                np.asarray(jac.rows, int), np.asarray(jac.cols, int), nr)
        except ValueError:
            plan = None
        if len(_BLOCK_PLANS) > 32:
            _BLOCK_PLANS.clear()
        _BLOCK_PLANS[key] = plan
    return _BLOCK_PLANS[key]


def _gather(values: np.ndarray, idx: np.ndarray) -> np.ndarray:
    """``values[:, idx]`` with −1 (no entry) as 0: ``(n_frames,) + idx.shape``."""
    out = values[:, np.maximum(idx, 0)]
    if np.any(idx < 0):
        out[:, idx < 0] = 0.0
    return out


def _body_block_inverse(plan: _BlockPlan, idx: list[int], values: np.ndarray
                        ) -> np.ndarray | None:
    """Inverses ``(n_frames, len(idx), 4, 4)`` of the 4 × 4 diagonal blocks ``idx`` of ``plan``
    (each the four coordinates x, y, u_x, u_y of one body) from the Jacobian values, when every
    such block has two equations in u alone (zero in the x, y columns in every frame: the unit
    vector and an angle driver) and two others (a joint or a point driver, ``E r + B u``): by
    its 2 × 2 blocks, ``u = U⁻¹ b_u``, ``r = E⁻¹ (b_r − B U⁻¹ b_u)``, a few array operations
    for all frames and blocks instead of one LAPACK call per matrix. None when a block is not
    of this form (then :func:`numpy.linalg.inv`); a singular block gives non-finite entries."""
    key = ("body_blocks", tuple(idx))
    cached = plan.cache.get(key)
    if cached is None:
        cached = plan.cache[key] = _body_block_layout(plan, idx)
    if cached is False:
        return None
    layout, choice = cached
    # the rows taken as the u-only ones (those of the last call): zero in x, y in every frame?
    if choice is None or np.any(values[:, choice[0]] != 0.0):
        rz = layout[0]
        has = rz >= 0
        nz = np.zeros(rz.shape, dtype=bool)
        if has.any():
            nz[has] = np.any(values[:, rz[has]] != 0.0, axis=0)
        zero = ~nz.any(axis=2)
        if not np.all(zero.sum(axis=1) == 2):
            return None
        choice = cached[1] = _body_block_choice(layout, zero)
    _, src, neg, dst = choice
    n, nb = values.shape[0], src.shape[-1]
    m = values[:, src]  # (n, 3, 2, 2, B): E, B, U
    if neg is not None:
        m[:, neg] = 0.0
    e, bm, u = m[:, 0], m[:, 1], m[:, 2]
    det_e = e[:, 0, 0] * e[:, 1, 1] - e[:, 0, 1] * e[:, 1, 0]
    det_u = u[:, 0, 0] * u[:, 1, 1] - u[:, 0, 1] * u[:, 1, 0]
    out = np.empty((n, 3, 2, 2, nb))
    ei, x, ui = out[:, 0], out[:, 1], out[:, 2]
    with np.errstate(divide="ignore", invalid="ignore"):  # singular: non-finite, checked
        ei[:, 0, 0], ei[:, 0, 1] = e[:, 1, 1] / det_e, -e[:, 0, 1] / det_e
        ei[:, 1, 0], ei[:, 1, 1] = -e[:, 1, 0] / det_e, e[:, 0, 0] / det_e
        ui[:, 0, 0], ui[:, 0, 1] = u[:, 1, 1] / det_u, -u[:, 0, 1] / det_u
        ui[:, 1, 0], ui[:, 1, 1] = -u[:, 1, 0] / det_u, u[:, 0, 0] / det_u
        bu = bm[:, :, 0:1] * ui[:, 0:1] + bm[:, :, 1:2] * ui[:, 1:2]  # B U⁻¹
        x[:] = -(ei[:, :, 0:1] * bu[:, 0:1] + ei[:, :, 1:2] * bu[:, 1:2])  # −E⁻¹ B U⁻¹
    inv = np.zeros((n, nb * 16))
    inv[:, dst] = out.reshape(n, 12 * nb)  # (not -1: zero frames)
    return inv.reshape(n, nb, 4, 4)


def _body_block_layout(plan: _BlockPlan, idx: list[int]) -> list | bool:
    """For :func:`_body_block_inverse`: each block's rows' entries in its x, y columns as
    pattern positions ``(B, 4 rows, 2)`` (−1: none) and the diagonal blocks' pattern, or False
    when a block does not have two x, y and two u columns."""
    diag = np.stack([plan.blocks[i][2] for i in idx])  # (B, 4, 4) pattern positions
    r_cols = np.stack([plan.blocks[i][1] for i in idx]) % 4 < 2
    if not np.all(r_cols.sum(axis=1) == 2):
        return False
    pc = np.argsort(~r_cols, axis=1, kind="stable")  # x, y columns first, then u
    nb = len(idx)
    rz = diag[np.arange(nb)[:, None, None], np.arange(4)[None, :, None], pc[:, None, :2]]
    return [(rz, diag, pc), None]


def _body_block_choice(layout: tuple, zero: np.ndarray) -> tuple:
    """The gather and scatter positions of :func:`_body_block_inverse` for the u-only rows
    ``zero: (B, 4)``: the u-only rows' x, y entries (to check), E, B and U ``(3, 2, 2, B)``
    (pattern positions; the entries without one: ``neg``) and where E⁻¹, −E⁻¹ B U⁻¹ and U⁻¹
    go in the inverses ``(B, 4, 4)`` flattened (its rows are the block's columns)."""
    rz, diag, pc = layout
    nb = diag.shape[0]
    pe = np.argsort(zero, axis=1, kind="stable")  # the rows with x, y entries first
    b = np.arange(nb)[:, None, None]
    rr, ru = pe[:, :2], pe[:, 2:]
    cr, cu = pc[:, :2], pc[:, 2:]
    check = rz[np.arange(nb)[:, None], ru]  # (B, 2, 2)
    check = check[check >= 0]

    def at(rows, cols):  # (2, 2, B) pattern positions of a 2 × 2 block
        return np.moveaxis(diag[b, rows[:, :, None], cols[:, None, :]], 0, -1)

    def to(rows, cols):
        return np.moveaxis(b * 16 + cols[:, :, None] * 4 + rows[:, None, :], 0, -1)

    src = np.stack([at(rr, cr), at(rr, cu), at(ru, cu)])
    dst = np.stack([to(rr, cr), to(ru, cr), to(ru, cu)]).ravel()
    neg = src < 0
    return check, np.maximum(src, 0), (neg if neg.any() else None), dst


def _couplings(plan: _BlockPlan, values: np.ndarray) -> list[np.ndarray]:
    """Every block's coupling to earlier coordinates, ``_gather(values, coupling)`` per block
    (``(n_frames, k, m)``), from one gather of all of them."""
    layout = plan.cache.get("couplings")
    if layout is None:
        coup = [blk[4] for blk in plan.blocks]
        flat = np.concatenate([c.ravel() for c in coup]) if coup else np.zeros(0, int)
        ends = np.cumsum([c.size for c in coup]).tolist()
        neg = flat < 0
        layout = plan.cache["couplings"] = (np.maximum(flat, 0), neg if neg.any() else None,
                                            ends, [c.shape for c in coup])
    flat, neg, ends, shapes = layout
    allv = values.T[flat]  # (entries, n_frames)
    if neg is not None:
        allv[neg] = 0.0
    n, start, out = values.shape[0], 0, []
    for end, shape in zip(ends, shapes, strict=True):
        # (n, k, m) with the frames innermost in memory, the layout of values[:, idx (k, m)]
        out.append(allv[start:end].reshape(shape + (n,)).transpose(2, 0, 1))
        start = end
    return out


class FrameFactor:
    """One factorisation of Φ_q for all frames, solving Φ_q x = b and Φ_qᵀ x = b with the same
    factors, so that velocities, accelerations and the inverse dynamics' multipliers need one.

    When the pattern is block triangular with small blocks (a tree of bodies: 4 × 4 per body,
    :class:`_BlockPlan`), the diagonal blocks of all frames are inverted at once (batched dense
    LU with partial pivoting) and a solve is a block sweep vectorised over frames; otherwise
    one sparse LU (SuperLU) of the block-diagonal matrix of all frames (its transposed solve
    for Φ_qᵀ). ``matvec``/``rmatvec`` multiply by Φ_q and Φ_qᵀ."""

    def __init__(self, jac: Jacobian) -> None:
        self.shape = jac.shape
        self.n_frames = jac.n_frames
        self._jac = jac
        self._matrix: sp.csc_matrix | None = None
        self._lu = None
        self._plan = _block_plan(jac)
        if self._plan is not None:
            try:
                self._inv = self._invert(jac.values)
                self._coup = _couplings(self._plan, jac.values)
                ok = all(np.all(np.isfinite(m)) for m in self._inv)
            except np.linalg.LinAlgError:
                ok = False
            if not ok:
                self._plan = None  # a singular frame: the sparse LU names it
        if self._plan is None:
            try:
                import scipy.sparse.linalg as spla  # only here: ~0.2 s to import

                self._lu = spla.splu(self.matrix)
            except RuntimeError as exc:
                finite = np.isfinite(jac.values).all(axis=1)
                if not finite.all():  # (SVD of a NaN matrix: LAPACK's messages on stderr)
                    bad = np.flatnonzero(~finite)
                    raise ModelError(
                        f"the constraint Jacobian is not finite at {_frame_list(bad)}: "
                        "non-finite positions, times or driver functions there"
                    ) from None
                bad = _first_singular_frame(jac)
                raise ModelError(
                    f"the constraint Jacobian is singular (frame {bad}): redundant or "
                    f"conflicting constraints, or a singular configuration ({exc})"
                ) from None

    def _invert(self, values: np.ndarray) -> list[np.ndarray]:
        """Inverses ``(n_frames, k, k)`` of the diagonal blocks, those of one size at once."""
        blocks = self._plan.blocks
        out: list[np.ndarray | None] = [None] * len(blocks)
        sizes: dict[int, list[int]] = {}
        for i, blk in enumerate(blocks):
            sizes.setdefault(len(blk[0]), []).append(i)
        for idx in sizes.values():
            inv = None
            if len(blocks[idx[0]][0]) == 4:
                inv = _body_block_inverse(self._plan, idx, values)
            if inv is None:
                inv = np.linalg.inv(_gather(values, np.stack([blocks[i][2] for i in idx])))
            for m, i in enumerate(idx):
                out[i] = inv[:, m]
        return out

    @property
    def matrix(self) -> sp.csc_matrix:
        """The block-diagonal ``(n_frames n_c, n_frames n_q)`` CSC matrix of all frames."""
        if self._matrix is None:
            self._matrix = self._jac.block_diagonal()
        return self._matrix

    def solve(self, rhs: np.ndarray, *, transpose: bool = False) -> np.ndarray:
        """Φ_q x = rhs (``transpose``: Φ_qᵀ x = rhs) per frame, ``rhs: (n_frames, n)``."""
        rhs = np.asarray(rhs, float)
        if self._plan is None:
            x = self._lu.solve(np.ascontiguousarray(rhs).ravel(),
                               trans="T" if transpose else "N")
            return x.reshape(rhs.shape[0], -1)
        blocks = self._plan.blocks
        if not transpose:  # from the root: x_b = D_b⁻¹ (r_b − E_b x_others)
            x = np.zeros((rhs.shape[0], self.shape[1]))
            for (r_b, c_b, _, others, _), inv, coup in zip(blocks, self._inv, self._coup,
                                                          strict=True):
                r = rhs[:, r_b]
                if others.size:
                    r = r - np.einsum("nkm,nm->nk", coup, x[:, others])
                x[:, c_b] = np.einsum("nkj,nj->nk", inv, r)
            return x
        # from the leaves: y_b = D_b⁻ᵀ (r_cols(b) − Σ over later blocks E_cᵀ y_c)
        y = np.zeros((rhs.shape[0], self.shape[0]))
        acc = rhs.copy()  # r minus the contributions of the blocks already solved
        for (r_b, c_b, _, others, _), inv, coup in zip(blocks[::-1], self._inv[::-1],
                                                      self._coup[::-1], strict=True):
            yb = np.einsum("njk,nj->nk", inv, acc[:, c_b])
            y[:, r_b] = yb
            if others.size:
                acc[:, others] -= np.einsum("nkm,nk->nm", coup, yb)
        return y

    def _scatter(self, transpose: bool) -> sp.csr_matrix:
        """``(n_out, nnz)`` 0/1 matrix summing the pattern's entries into their rows (columns
        when ``transpose``), built once per pattern."""
        jac = self._jac
        key = ("scatter", transpose, jac.shape, jac.rows.tobytes(), jac.cols.tobytes())
        hit = _BLOCK_PLANS.get(key)
        if hit is None:
            idx = jac.cols if transpose else jac.rows
            n_out = jac.shape[1] if transpose else jac.shape[0]
            hit = sp.csr_matrix((np.ones(idx.size), (idx, np.arange(idx.size))),
                                shape=(n_out, idx.size))
            _BLOCK_PLANS[key] = hit
        return hit

    def matvec(self, x: np.ndarray) -> np.ndarray:
        """Φ_q x per frame, ``x: (n_frames, n_q) -> (n_frames, n_c)``."""
        jac = self._jac
        return (self._scatter(False) @ (jac.values * x[:, jac.cols]).T).T

    def rmatvec(self, y: np.ndarray) -> np.ndarray:
        """Φ_qᵀ y per frame, ``y: (n_frames, n_c) -> (n_frames, n_q)``."""
        jac = self._jac
        return (self._scatter(True) @ (jac.values * y[:, jac.rows]).T).T


def factor_frames(jac: Jacobian) -> FrameFactor:
    """The :class:`FrameFactor` of ``jac`` (raises :class:`ModelError` naming the first singular
    frame)."""
    return FrameFactor(jac)


def _factor_frames(jac: Jacobian, *, transpose: bool = False):
    """The sparse LU of :func:`solve_frames`, as a function ``rhs -> x`` (to solve several
    right-hand sides with one factorisation)."""
    f = factor_frames(jac)
    return lambda rhs: f.solve(rhs, transpose=transpose)


def _first_singular_frame(jac: Jacobian) -> int:
    for k in range(jac.n_frames):
        m = jac.frame(k).toarray()
        if np.linalg.matrix_rank(m) < min(m.shape):
            return k
    return -1


def _not_finite(model: Model, rows: np.ndarray, k: int, t: float, what: str) -> None:
    """Raise the :class:`ConvergenceError` of a frame whose ``what`` is not finite, naming the
    constraint of the first non-finite row of ``rows (n_c,)``."""
    c, r = model.equation_owner(int(np.flatnonzero(~np.isfinite(rows))[0]))
    raise ConvergenceError(
        f"model {model.name!r}: position analysis at frame {k} (t = {t:g} s): the {what} "
        f"are not finite in {c.kind} constraint {c.name!r} (equation {r}); check its driver "
        "function at this time and the starting guess"
    )


def _reach_error(model: Model, t: np.ndarray, k: int) -> ConvergenceError | None:
    """The error of frame ``k`` (``t: (1,)``) when a point driver's target at ``t`` is out of
    the reach of the chain of revolute joints from its body to an anchor (a ground joint, or
    another point driver's target), or None. A chain of links of lengths l_i (a body's
    length: between the points where the chain enters and leaves it) reaches distances from
    max(0, 2 max l_i − Σ l_i) to Σ l_i, whatever else constrains it: a target outside is
    unreachable (Newton's largest residual is then in a joint or a unit vector, 1e11 after
    diverging, not in the driver, whose equations are linear)."""
    asm = model._assembly()
    if not asm.n_pt:
        return None
    try:
        targets = asm.times(t).point(0)[0]  # the frame's own targets (not a step's)
    except Exception:  # (a driver function failing at t: its own error elsewhere)
        return None
    links: dict[int, list[tuple[np.ndarray, int, np.ndarray, str]]] = {}
    for c in model.joints:  # (only revolutes: a joint that slides has no fixed length)
        if type(c) is Revolute:
            gj = np.asarray(c.ground if c.body_j == GROUND else c.local_j, float)
            links.setdefault(c.body_i, []).append((np.asarray(c.local_i, float), c.body_j, gj,
                                                   c.name))
            if c.body_j != GROUND:
                links.setdefault(c.body_j, []).append((gj, c.body_i,
                                                       np.asarray(c.local_i, float), c.name))
    drivers = list(zip(asm.pt_cons, targets, strict=True))
    for d, target in drivers:
        if not np.isfinite(target).all():
            continue
        # breadth first from the driven point: (body, the point where the chain enters it,
        # the lengths so far, the bodies so far)
        queue = [(d.body, np.asarray(d.local, float), [], [d.body])]
        seen = {d.body}
        while queue:
            b, entry, lengths, bodies = queue.pop(0)
            anchors = [(np.asarray(d2.local, float), t2, f"point driver {d2.name!r}'s target")
                       for d2, t2 in drivers if d2.body == b and d2 is not d]
            for local, other, far, name in links.get(b, []):
                if other == GROUND:
                    anchors.append((local, far, f"joint {name!r}"))
                elif other not in seen:
                    seen.add(other)
                    queue.append((other, far, lengths + [float(np.hypot(*(local - entry)))],
                                  bodies + [other]))
            for local, at, what in anchors:
                chain = lengths + [float(np.hypot(*(local - entry)))]
                reach, inner = sum(chain), max(0.0, 2.0 * max(chain) - sum(chain))
                dist = float(np.hypot(*(target - at)))
                slack = 1e-9 * max(reach, 1.0)
                if not (dist > reach + slack or dist < inner - slack):
                    continue
                names = ", ".join(repr(model.bodies[i].name) for i in bodies)
                how = (f"beyond the {reach:.4g} m that bodies {names} reach" if dist > reach
                       else f"nearer than the {inner:.4g} m that bodies {names} can fold to")
                return ConvergenceError(
                    f"model {model.name!r}: position analysis at frame {k} (t = {t[0]:g} s): "
                    f"the target ({target[0]:.4g}, {target[1]:.4g}) m of point driver "
                    f"{d.name!r} is out of reach: {dist:.4g} m from {what} at ({at[0]:.4g}, "
                    f"{at[1]:.4g}) m, {how}; check the trajectory (in m?) and the model's "
                    "lengths"
                )
    return None


#: the condition number of Φ_q at a starting guess beyond which a position analysis that
#: failed is said to have started at a singular configuration (bodies in line: an arm straight
#: at full reach, a chain folded flat); the straight two-link arm is at ~1e17, a bent one ~3
START_SINGULAR_CONDITION = 1e12


def _singular_start(jac0: np.ndarray | None) -> str:
    """For the error of a frame that did not converge: ``""``, or the text saying its starting
    guess was a singular configuration, where Newton's step is undefined along the direction
    the motion needs (the straight arm cannot shorten) and it diverges or stalls, whatever the
    target (2-norm condition number of Φ_q there beyond :data:`START_SINGULAR_CONDITION`)."""
    if jac0 is None or not jac0.size:
        return ""
    with np.errstate(all="ignore"):
        cond = float(np.linalg.cond(jac0)) if np.isfinite(jac0).all() else np.inf
    if cond <= START_SINGULAR_CONDITION:
        return ""
    return (f"; it started from a singular configuration (the constraint Jacobian's condition "
            f"number there {cond:.1e}: bodies in line, as an arm straight at full reach or a "
            "chain folded flat), from which Newton cannot choose how to bend: give the bodies "
            "poses bent the way the motion goes")


def _drivers_at_fault(model: Model, f: np.ndarray, worst) -> str:
    """When the largest residual is not a driver's (an unreachable target shows in a joint or a
    unit vector), the drivers with the largest residuals, as text for the error."""
    if worst in model.drivers:
        return ""
    res: dict[str, float] = {}
    k = 0
    for c in model.constraints:
        if c in model.drivers:
            res[c.name] = float(np.max(np.abs(f[k : k + c.n_eq])))
        k += c.n_eq
    top = sorted(res.items(), key=lambda kv: -kv[1])[:3]
    if not top:
        return ""
    return ("; the drivers' residuals: " + ", ".join(f"{n!r} {v:.3g}" for n, v in top)
            + " (a target the model cannot reach at this time, or a guess too far from it?)")


def _newton_frame(
    model: Model, x: np.ndarray, t: np.ndarray, k: int, tol: float, max_iter: int, tt=None
) -> tuple[np.ndarray, int]:
    """Damped Newton–Raphson on one frame (``t: (1,)``); raises ConvergenceError naming frame k.

    The driver functions are evaluated once for the frame (``tt``: given, e.g. with the angle
    targets of a continuation step), the residual of the accepted step is that of the next
    iteration, and the small square Φ_q is solved densely."""
    asm = model._assembly()
    tt = asm.times(t) if tt is None else tt
    x = x.copy()
    f = asm.phi(x[None, :], tt)[0]
    jac0 = None  # Φ_q at the starting guess (what a failure says of it)
    for it in range(max_iter + 1):
        err = np.max(np.abs(f))
        if err < tol:
            return x, it
        if not np.isfinite(err) or it == max_iter:
            unreachable = _reach_error(model, t, k)
            if unreachable is not None:
                raise unreachable
        if not np.isfinite(err):  # (a NaN Φ_q would reach LAPACK's least squares)
            _not_finite(model, f, k, t[0], "position equations")
        if it == max_iter:
            row = int(np.argmax(np.abs(f)))
            c, r = model.equation_owner(row)
            raise ConvergenceError(
                f"model {model.name!r}: position analysis did not converge at frame {k} "
                f"(t = {t[0]:g} s) after {max_iter} iterations; largest residual "
                f"{err:.3g} in {c.kind} constraint {c.name!r} (equation {r})"
                + (_singular_start(jac0) or _drivers_at_fault(model, f, c))
            )
        jac = asm.dense(asm.jacobian_values(x[None, :], tt)[0])
        if jac0 is None:
            jac0 = jac
        if not np.isfinite(jac).all():
            _not_finite(model, jac.sum(axis=1), k, t[0], "Jacobian entries")
        try:
            dx = np.linalg.solve(jac, -f)
        except np.linalg.LinAlgError:
            dx = np.full_like(x, np.nan)
        if not np.all(np.isfinite(dx)):
            dx = np.linalg.lstsq(jac, -f, rcond=None)[0]
        # backtracking: accept the full Newton step unless it increases the residual norm
        norm0, step = np.linalg.norm(f), 1.0
        for _ in range(10):
            trial = x + step * dx
            f_trial = asm.phi(trial[None, :], tt)[0]
            if np.linalg.norm(f_trial) < norm0:
                break
            step *= 0.5
        x, f = trial, f_trial
    return x, max_iter  # pragma: no cover (loop always returns or raises)


#: the largest change of an angle driver's target (rad) taken in one Newton solve from a solved
#: configuration: Newton started within it stays on the branch (θ, not θ + π; the assembly's
#: branch of a closed loop); larger changes are taken in steps (continuation)
MAX_ANGLE_STEP = 0.5


def _measured_angles(asm, x: np.ndarray) -> np.ndarray:
    """The angle drivers' angles θ_ij of configurations ``x: (n, n_q)``, ``(n, n_angle)``."""
    ui, uj = asm._angle_vectors(x)
    return np.arctan2(ui[..., 0] * uj[..., 1] - ui[..., 1] * uj[..., 0],
                      np.sum(ui * uj, axis=-1))


def _wrap(a: np.ndarray) -> np.ndarray:
    return np.angle(np.exp(1j * a))


def _flipped(model: Model, x: np.ndarray, tt) -> np.ndarray:
    """Indices of the angle drivers that ``x: (n_q,)`` meets at θ(t) + π (their equation
    ``sin(θ − θ(t)) = 0`` holds on both branches)."""
    asm = model._assembly()
    if not asm.n_ang:
        return np.zeros(0, dtype=int)
    off = _wrap(_measured_angles(asm, x[None, :])[0] - tt.angle(0)[0])
    return np.flatnonzero(np.abs(off) > 0.5 * np.pi)


def _turns(asm, delta: np.ndarray) -> np.ndarray:
    """Per angle driver ``(..., n_angle)``, the larger of its own change ``|Δθ|`` and its driven
    body's turn, the changes summed along the body's chain of relative drivers to the ground
    (a chain's last link turns by all its joints' changes; each joint's alone had been taken,
    and a 25-link chain did not converge)."""
    paths = getattr(asm, "_angle_paths", None)
    if paths is None:
        cons = asm.ang_cons
        by_child = {c.body_j: k for k, c in enumerate(cons)}
        paths = np.zeros((len(cons), len(cons)))
        for k in range(len(cons)):
            j, seen = k, set()
            while j is not None and j not in seen:
                seen.add(j)
                paths[k, j] = 1.0
                j = by_child.get(cons[j].body_i) if cons[j].body_i != GROUND else None
        asm._angle_paths = paths
    return np.maximum(np.abs(delta), np.abs(delta @ paths.T))


def _length_scale(model: Model) -> float:
    """A length of the model (m): twice the largest distance of a body point from its body's
    centre of mass (1 m without points); a point driver's target moving by more than
    :data:`MAX_POINT_STEP` of it is reached in steps."""
    d = [float(np.hypot(*p)) for b in model.bodies for p in b.points.values()]
    return 2.0 * max(d) if d and max(d) > 0.0 else 1.0


#: the largest move of a point driver's target, as a fraction of the model's length
#: (:func:`_length_scale`), taken in one Newton solve (a two-link arm whose tip moved 0.36 m a
#: frame, 0.4 rad of its 0.9 m reach, had flipped its elbow)
MAX_POINT_STEP = 0.25


def _solves_apart(asm, d_angle: np.ndarray, d_point: np.ndarray, reach: float) -> np.ndarray:
    """How many Newton solves' reach target changes span, per frame ``(k,)``: the angle
    changes ``(k, n_angle)`` (wrapped: the equation is periodic) by their turns
    (:func:`_turns`) over :data:`MAX_ANGLE_STEP`, the point moves ``(k, n_point, 2)`` over
    ``reach`` (m; :data:`MAX_POINT_STEP` of :func:`_length_scale`); above 1 is beyond one
    solve. A NaN change is left out where the other kind is finite."""
    out = np.zeros(d_angle.shape[0])
    if d_angle.shape[1]:
        out = _turns(asm, _wrap(d_angle)).max(axis=1) / MAX_ANGLE_STEP
    if d_point.shape[1]:
        out = np.fmax(out, np.hypot(d_point[..., 0], d_point[..., 1]).max(axis=1) / reach)
    return out


def _assemble(model: Model, x: np.ndarray, t: np.ndarray, k: int, tol: float, max_iter: int,
              reach: float, tt=None) -> tuple[np.ndarray, int]:
    """Frame ``k`` (``t: (1,)``) from the configuration ``x`` (the pose or ``q0``, or the
    solution of a neighbouring frame): where an angle driver's target is more than
    :data:`MAX_ANGLE_STEP` from ``x``'s angle (wrapped: the equation is periodic), or a point
    driver's target more than :data:`MAX_POINT_STEP` of the model's length from ``x``'s point,
    the targets move from ``x``'s to the frame's in steps, Newton at each (continuation: from a
    guess 2 rad away Newton had met the driver at θ(t) + π, and a four-bar 5 rad on had jumped
    to its crossed assembly); raises ConvergenceError naming the driver when the frame still
    ends on the opposite branch."""
    asm = model._assembly()
    tt = asm.times(t) if tt is None else tt
    its = 0
    a_start = _measured_angles(asm, x[None, :])[0] if asm.n_ang else np.zeros(0)
    a_delta = _wrap(tt.angle(0)[0] - a_start) if asm.n_ang else np.zeros(0)
    p_start = p_delta = np.zeros((0, 2))
    if asm.n_pt:
        target = tt.point(0)[0]
        p_start = asm.phi(x[None, :], tt)[0, asm.p_rows] + target  # x's driven points
        p_delta = target - p_start
    apart = float(_solves_apart(asm, a_delta[None], p_delta[None], reach)[0])
    n_steps = int(np.ceil(apart)) if np.isfinite(apart) and apart > 1.0 else 1
    for i in range(1, n_steps):
        step = asm.times(t)
        if asm.n_ang:
            step._angle[0] = (a_start + a_delta * (i / n_steps))[None, :]
        if asm.n_pt:
            step._point[0] = (p_start + p_delta * (i / n_steps))[None, :]
        x, it = _newton_frame(model, x, t, k, tol, max_iter, step)
        its += it
    x, it = _newton_frame(model, x, t, k, tol, max_iter, tt)
    _check_branch(model, x, tt, k, t)
    return x, its + it


def _check_branch(model: Model, x: np.ndarray, tt, k: int, t: np.ndarray) -> None:
    bad = _flipped(model, x, tt)
    if bad.size:
        c = model._assembly().ang_cons[int(bad[0])]
        raise ConvergenceError(
            f"model {model.name!r}: position analysis at frame {k} (t = {t[0]:g} s): angle "
            f"driver {c.name!r} is met at its angle + pi (the opposite branch); give a pose or "
            "q0 nearer the driven angles"
        )


def _newton_batch(
    model: Model, x: np.ndarray, t: np.ndarray, tol: float, max_iter: int, tt=None
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Newton–Raphson on all frames at once (one factorisation per iteration of Φ_q of the
    frames still iterating). Returns ``(q, converged, iterations, Φ(q))``. ``tt``: the
    assembly's driver functions at ``t`` when already evaluated."""
    asm = model._assembly()
    tt = asm.times(t) if tt is None else tt
    x = x.copy()
    n = x.shape[0]
    iters = np.zeros(n, dtype=int)
    converged = np.zeros(n, dtype=bool)
    f = None  # Φ at the current x (None once x has moved)
    for _ in range(max_iter):
        f = asm.phi(x, tt)
        err = np.max(np.abs(f), axis=1)
        converged = err < tol
        active = np.nonzero(~converged & np.isfinite(err))[0]
        if active.size == 0:
            break
        try:
            dx = solve_frames(asm.jacobian(x[active], tt.take(active)), -f[active])
        except ModelError:
            break
        x[active] += dx
        iters[active] += 1
        f = None
    if f is None:
        f = asm.phi(x, tt)
    converged = np.max(np.abs(f), axis=1) < tol
    return x, converged, iters, f


def _same_branch(
    model: Model,
    q: np.ndarray,
    q_guess: np.ndarray,
    t: np.ndarray,
    coarse: tuple[np.ndarray, np.ndarray] | None,
    tt=None,
) -> np.ndarray:
    """Frames whose batched solution is on the same branch as the guess: every angle driver
    satisfied with θ_ij = θ(t) (not θ(t) + π), and the solution no further from its interpolated
    guess than the change between the neighbouring sequentially solved frames."""
    good = np.ones(q.shape[0], dtype=bool)
    asm = model._assembly()
    grouped = set(map(id, asm.ang_cons))
    if asm.n_ang:  # the assembly's angle drivers at once: θ_ij(q) against θ(t) + offset
        tt = asm.times(t) if tt is None else tt
        good &= np.all(np.abs(_wrap(_measured_angles(asm, q) - tt.angle(0))) < 0.5, axis=1)
    for c in model.drivers + model.joints:
        if isinstance(c, AngleDriver) and id(c) not in grouped:
            good &= np.abs(_wrap(c.measured(q) + c.offset - c.target(t))) < 0.5
    if coarse is not None:
        idx, qc = coarse
        step = np.max(np.abs(np.diff(qc, axis=0)), axis=1) if len(idx) > 1 else np.zeros(1)
        seg = np.searchsorted(idx, np.arange(q.shape[0]), side="right") - 1
        seg = np.clip(seg, 0, len(step) - 1)
        allowed = 2.0 * step[seg] + 1e-9
        good &= np.max(np.abs(q - q_guess), axis=1) <= allowed
    return good


def solve_positions(
    model: Model,
    t: np.ndarray,
    *,
    q0: np.ndarray | None = None,
    q_guess: np.ndarray | None = None,
    tol: float = 1e-12,
    max_iter: int = 30,
    _times=None,
) -> tuple[np.ndarray, np.ndarray]:
    """Positions ``(n_frames, n_q)`` by Newton–Raphson; returns ``(q, iterations)``.

    ``q0: (n_q,)`` is the starting guess of the earliest frame (default: the model's reference
    pose); ``q_guess: (n_frames, n_q)`` gives a guess per frame instead.

    Strategy: the frames in time order (whatever order ``t`` has; the answer in ``t``'s order).
    Without ``q_guess``, a coarse subset of frames is solved in sequence (each from the previous
    solution; an angle target more than :data:`MAX_ANGLE_STEP` away reached in steps, from the
    pose in the targets and between frames in time), the coarse solutions are interpolated as
    guesses for every frame, and all frames are then solved together with one sparse LU per
    iteration. Frames that the batched pass does not converge, or leaves on another branch, are
    re-solved one by one from their predecessor with a damped Newton method; a frame that meets
    an angle driver at θ(t) + π raises.
    Raises :class:`~fccf.exceptions.ConvergenceError` naming the frame, time and the constraint
    with the largest residual when a frame does not converge.

    Args:
        model: a fully driven model (``n_c == n_q``).
        t: times ``(n_frames,)``, s.
        q0: starting guess ``(n_q,)`` of the earliest frame (above).
        q_guess: guesses ``(n_frames, n_q)``, one per frame (above).
        tol: Newton stops when max |Φ| < ``tol`` (m for the position equations).
        max_iter: Newton iterations per frame before a frame is declared not converged.

    Returns:
        ``q: (n_frames, n_q)`` and the Newton iterations per frame ``(n_frames,)``.

    Raises:
        ModelError: the model is not fully driven; ``t`` not ``(n_frames,)``, empty or not
            finite; ``q0`` not ``(n_q,)`` or ``q_guess`` not ``(n_frames, n_q)`` or either not
            finite (naming the frame, time and coordinate); ``tol`` not a finite number > 0 or
            ``max_iter`` not an integer >= 0. ConvergenceError: above.
    """
    _require_square(model)
    t, q0, q_guess, tol, max_iter = _check_newton(model, t, q0, q_guess, tol, max_iter,
                                                  "solve_positions")
    q, iters, _ = _solve_positions(model, t, q0=q0, q_guess=q_guess, tol=tol,
                                   max_iter=max_iter, _times=_times)
    return q, iters


def _solve_positions(
    model: Model,
    t: np.ndarray,
    *,
    q0: np.ndarray | None,
    q_guess: np.ndarray | None,
    tol: float,
    max_iter: int,
    _times=None,
) -> tuple[np.ndarray, np.ndarray, np.ndarray | None]:
    """:func:`solve_positions` on arguments checked by :func:`_check_newton`, also returning
    Φ at the solution when the batched pass gave every frame (None when some frame was solved
    again alone). The frames are solved in the order of their times (any given order is
    allowed): ``q0`` is the guess of the earliest one."""
    n = t.shape[0]
    order = None
    if n > 1 and bool((np.diff(t) < 0).any()):  # in time order, then back
        order = np.argsort(t, kind="stable")
        t = t[order]
        q_guess = None if q_guess is None else q_guess[order]
        _times = None if _times is None else _times.take(order)
    asm = model._assembly()
    tt = asm.times(t) if _times is None else _times
    reach = MAX_POINT_STEP * _length_scale(model)  # (a point driver's target within one solve)
    # the start of the coarse pass (the reference pose not needed with guesses for every frame)
    if q0 is not None:
        guess = q0.copy()
    else:
        guess = model.q_from_poses() if q_guess is None else None
    coarse_q = None
    if q_guess is None:
        coarse = _coarse_frames(asm, t, tt, reach)
        qc = np.zeros((coarse.size, model.n_q))
        its_c = np.zeros(coarse.size, dtype=int)  # (the sequential solves' iterations)
        for m, k in enumerate(coarse):
            tk = t[k : k + 1]
            if m == 0:  # from the pose or q0: continuation in the angle targets
                qc[m], its_c[m] = _assemble(model, guess, tk, int(k), tol, max_iter, reach,
                                            tt.take(coarse[:1]))
                continue
            prev = int(coarse[m - 1])
            d_point = tt.point(0)[[k]] - tt.point(0)[[prev]] if asm.n_pt else np.zeros((1, 0, 2))
            d_angle = tt.angle(0)[[k]] - tt.angle(0)[[prev]] if asm.n_ang else np.zeros((1, 0))
            if not _solves_apart(asm, d_angle, d_point, reach)[0] > 1.0:
                x = qc[m - 1]
                if m >= 2 and t[prev] != t[coarse[m - 2]]:
                    # linear extrapolation in time from the two previous coarse solutions (not
                    # from two at the same time: repeated times are allowed), at most one
                    # step ahead (uneven coarse frames had extrapolated 4-7 steps: a guess off
                    # its assembly)
                    w = min((t[k] - t[prev]) / (t[prev] - t[coarse[m - 2]]), 1.0)
                    x = qc[m - 1] + w * (qc[m - 1] - qc[m - 2])
                qc[m], its_c[m] = _newton_frame(model, x, tk, int(k), tol, max_iter)
                if _flipped(model, qc[m], tt.take(coarse[m : m + 1])).size:
                    qc[m], it = _assemble(model, qc[m - 1], tk, int(k), tol, max_iter, reach)
                    its_c[m] += it
            else:  # a large change from the previous frame: continuation from it
                qc[m], its_c[m] = _assemble(model, qc[m - 1], tk, int(k), tol, max_iter, reach)
        q_guess = np.stack([np.interp(t, t[coarse], qc[:, j]) for j in range(model.n_q)], axis=1)
        q_guess[coarse] = qc
        coarse_q = (coarse, qc, its_c)
    # ``tt``: the assembly's driver functions at ``t`` (analyse_kinematics shares them)
    q, ok, iters, phi = _newton_batch(model, q_guess, t, tol, max_iter, tt)
    if coarse_q is not None:
        iters[coarse_q[0]] += coarse_q[2]
        coarse_q = coarse_q[:2]
    ok &= _same_branch(model, q, q_guess, t, coarse_q, tt)
    again = np.nonzero(~ok)[0]
    for k in again:
        start = q[k - 1] if k > 0 and ok[k - 1] else q_guess[k]
        q[k], iters[k] = _assemble(model, start, t[k : k + 1], int(k), tol, max_iter, reach)
        ok[k] = True
    phi = phi if again.size == 0 else None
    if order is not None:
        back = np.empty_like(order)
        back[order] = np.arange(n)
        q, iters = q[back], iters[back]
        phi = None if phi is None else phi[back]
    return q, iters, phi


def _coarse_frames(asm, t: np.ndarray, tt, reach: float) -> np.ndarray:
    """The frames solved in sequence (the others from their interpolation, in one batched
    pass): every 8th frame and the last, nearer where a driver's target moves by more than one
    Newton solve's reach (:func:`_solves_apart`) from a coarse frame within the next 8 frames
    (every frame, where it does from frame to frame): no frame between two coarse ones is
    further from either's targets (the ends alone had skipped an oscillating crank's turning
    points)."""
    n = t.shape[0]
    regular = np.unique(np.append(np.arange(0, n, 8), n - 1))
    if not (asm.n_ang or asm.n_pt) or n < 3:
        return regular
    th = tt.angle(0) if asm.n_ang else np.zeros((n, 0))
    pt = tt.point(0) if asm.n_pt else np.zeros((n, 0, 2))
    if not (np.isfinite(th).all() and np.isfinite(pt).all()):
        return regular

    def far_from(k: int, j: int) -> np.ndarray:  # frames k+1..j: beyond one solve from k
        return _solves_apart(asm, th[k + 1 : j + 1] - th[k], pt[k + 1 : j + 1] - pt[k],
                             reach) > 1.0

    if not far_from(0, n - 1).any():
        return regular
    out, k = [0], 0
    while k < n - 1:
        j = min(k + 8, n - 1)
        far = np.flatnonzero(far_from(k, j))
        j = k + max(int(far[0]), 1) if far.size else j  # (the last frame before the first far)
        out.append(j)
        k = j
    return np.array(out)


def solve_velocities(model: Model, q: np.ndarray, t: np.ndarray) -> np.ndarray:
    """Velocities from Φ_q q̇ = −Φ_t, ``(n_frames, n_q)``.

    Args:
        model: a fully driven model (``n_c == n_q``).
        q: positions ``(n_frames, n_q)`` satisfying Φ(q, t) = 0 (m; unit vectors).
        t: times ``(n_frames,)``, s.

    Returns:
        ``qd: (n_frames, n_q)`` (m/s; 1/s).
    """
    _require_square(model)
    who = "solve_velocities"
    q = _check_frames(q, "q", model, who)
    t = _check_times(t, who, q.shape[0])
    _check_finite(q, "q", model, who, t)
    q, t = model._frames(q, t)
    asm = model._assembly()
    tt = asm.times(t)
    return solve_frames(asm.jacobian(q, tt), -asm.phi_t(q, tt))


def solve_accelerations(model: Model, q: np.ndarray, qd: np.ndarray, t: np.ndarray) -> np.ndarray:
    """Accelerations from Φ_q q̈ = γ, ``(n_frames, n_q)``.

    Args:
        model: a fully driven model (``n_c == n_q``).
        q: positions ``(n_frames, n_q)`` (m; unit vectors).
        qd: velocities ``(n_frames, n_q)`` (m/s; 1/s).
        t: times ``(n_frames,)``, s.

    Returns:
        ``qdd: (n_frames, n_q)`` (m/s²; 1/s²).
    """
    _require_square(model)
    who = "solve_accelerations"
    q = _check_frames(q, "q", model, who)
    qd = _check_frames(qd, "qd", model, who, q.shape[0])
    t = _check_times(t, who, q.shape[0])
    _check_finite(q, "q", model, who, t)
    _check_finite(qd, "qd", model, who, t)
    q, t = model._frames(q, t)
    asm = model._assembly()
    tt = asm.times(t)
    return solve_frames(asm.jacobian(q, tt), asm.gamma(q, qd, tt))


def analyse_kinematics(
    model: Model,
    t: np.ndarray,
    *,
    q0: np.ndarray | None = None,
    q_guess: np.ndarray | None = None,
    tol: float = 1e-12,
    max_iter: int = 30,
) -> KinematicsResult:
    """Positions, velocities and accelerations of a fully driven model at times ``t``.

    Args:
        model: a fully driven model (``n_c == n_q``).
        t: times ``(n_frames,)``, s: finite, at least one (a scalar is one frame); repeated
            and decreasing times are allowed (each frame is solved at its own time).
        q0, q_guess, tol, max_iter: as :func:`solve_positions`.

    Returns:
        ``q, qd, qdd: (n_frames, n_q)``, the largest residuals and the Φ_q LU (reused by
        :func:`~fccf.engine.inverse.inverse_dynamics`).

    Raises:
        ModelError: the model is not fully driven, or an argument is invalid (``t`` not
            ``(n_frames,)``, empty or not finite, naming the frames; ``q0``, ``q_guess``,
            ``tol``, ``max_iter`` as :func:`solve_positions`); ConvergenceError: a frame whose
            positions do not converge.
    """
    _require_square(model)
    t, q0, q_guess, tol, max_iter = _check_newton(model, t, q0, q_guess, tol, max_iter,
                                                  "analyse_kinematics")
    asm = model._assembly()
    tt = asm.times(t)  # the driver functions, evaluated once for Φ, Φ_q, Φ_t and γ
    q, iters, phi = _solve_positions(model, t, q0=q0, q_guess=q_guess, tol=tol,
                                     max_iter=max_iter, _times=tt)
    jac = asm.jacobian(q, tt)
    lu = factor_frames(jac)  # one LU for velocities, accelerations (and inverse dynamics)
    phit = asm.phi_t(q, tt)
    qd = lu.solve(-phit)
    gam = asm.gamma(q, qd, tt)
    qdd = lu.solve(gam)
    res_p = float(np.max(np.abs(asm.phi(q, tt) if phi is None else phi)))  # Φ(q) kept
    res_v = float(np.max(np.abs(lu.matvec(qd) + phit)))
    res_a = float(np.max(np.abs(lu.matvec(qdd) - gam)))
    cond = _condition(jac, lu)
    near = np.flatnonzero(~(cond <= SINGULAR_CONDITION))
    if near.size:
        k = int(near[np.argmax(np.nan_to_num(cond[near], nan=np.inf))])
        warnings.warn(
            f"model {model.name!r}: {near.size} frame(s) near a singular configuration "
            f"(Φ_q's condition number up to {cond[k]:.2g} at frame {k}, t = {t[k]:g} s; "
            f"{_frame_list(near)}): velocities, accelerations and multipliers there are "
            "unreliable", SingularConfigurationWarning, stacklevel=2)
    return KinematicsResult(t, q, qd, qdd, res_p, res_v, res_a, iters, jac, lu, cond,
                            model_state=model._constraint_state())
