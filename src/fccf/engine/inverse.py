"""Inverse dynamics in fully Cartesian coordinates.

With q, q̇, q̈ known (``(n_frames, n_q)``) the equations of motion M q̈ + Φ_qᵀ λ = g give the
Lagrange multipliers λ ``(n_frames, n_c)``; for a fully driven model Φ_q is square and
λ = Φ_q⁻ᵀ (g − M q̈), solved for all frames with one sparse LU.

The multipliers are reported in physical terms (see :mod:`fccf.engine.constraints` for the signs):

- revolute joint ``i``–``j``: :class:`JointReaction` with the force of body j on body i
  (``force_on_i = −λ``, global axes, N), its components in body i's frame (along u_i and u_i⊥),
  and the force on body j (``+λ``) in body j's frame;
- angle drivers: the moment (N·m, CCW positive) that the driver applies to its body j
  (``−λ``), i.e. for a relative driver the net joint moment of the proximal body on the distal one;
- point drivers: the force on the body (``−λ``, N).

Examples:
    A uniform rod (m = 2 kg, L = 1 m) pinned at one end, horizontal and at rest at t = 0 and
    driven with the angular acceleration α = 3 rad/s² (angle ``1.5 t²``). About the pin the
    driver moment is τ = J_O α + m g (L/2) sin θ with J_O = m L²/3 and θ = 90° from the vertical:
    τ = 2 + 9.81 = 11.81 N·m (2 N·m without gravity). The pin pushes the rod up with
    m g + m (L/2) α = 19.62 + 3 = 22.62 N.

    >>> import numpy as np
    >>> from fccf.engine.functions import Polynomial
    >>> from fccf.engine.inverse import inverse_dynamics
    >>> from fccf.engine.kinematics import analyse_kinematics
    >>> from fccf.engine.model import Model
    >>> model = Model("rod")                          # gravity (0, −9.81) m/s²
    >>> rod = model.add_body("rod", mass=2.0, inertia=2.0 / 12, points={"pivot": (-0.5, 0.0)},
    ...                      pose=(0.5, 0.0, 0.0))
    >>> pin = model.add_revolute("pin", body_i="rod", point_i="pivot", ground=(0.0, 0.0))
    >>> drive = model.add_absolute_angle_driver("drive", body="rod",
    ...                                         angle=Polynomial((0.0, 0.0, 1.5)))
    >>> t = np.zeros(1)
    >>> kin = analyse_kinematics(model, t)
    >>> res = inverse_dynamics(model, kin.q, kin.qd, kin.qdd, t, kinematics=kin)
    >>> res.driver_moments["drive"]                   # N·m, (n_frames,)
    array([11.81])
    >>> res.reactions["pin"].force_on_i[:, 1]         # N, vertical force on the rod
    array([22.62])
    >>> inverse_dynamics(model, kin.q, kin.qd, kin.qdd, t, gravity=False).driver_moments["drive"]
    array([2.])
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np
import pandas as pd

from fccf.engine.body import perp
from fccf.engine.constraints import (
    GROUND,
    AngleDriver,
    CoupledJoint,
    MovingRevolute,
    PointDriver,
    PointOnLine,
    Revolute,
)
from fccf.engine.kinematics import (
    KinematicsResult,
    _check_finite,
    _check_frames,
    _check_positive,
    _check_times,
    _frame_list,
    _length_scale,
    _require_square,
    factor_frames,
)
from fccf.engine.loads import generalized_forces
from fccf.engine.model import Model, same_constraint_state
from fccf.exceptions import ModelError

__all__ = ["JointReaction", "InverseDynamicsResult", "inverse_dynamics", "CONSTRAINT_TOL"]

#: how far from Φ(q, t) = 0 the positions given to :func:`inverse_dynamics` may be, relative:
#: the unit vectors' ``|u|² − 1`` and the angle drivers' ``sin(θ − θ(t))`` by this much, the
#: equations in metres (joints, point drivers, guides) by this much times the model's length
#: (twice the largest distance of a body point from its centre of mass, 1 m without points:
#: 0.45 m for the 15-body model, 0.47 m for Winter's leg, so 45-47 µm). Positions solved by
#: :func:`~fccf.engine.kinematics.analyse_kinematics` are within its ``tol`` (1e-12) and those
#: of forward kinematics within rounding; q written with 6 significant digits within ~1e-5 (at
#: 10 m from the origin). Positions in mm, of another model (a subject 10 % taller: cm) or for
#: other times than ``t`` (the drivers' targets) are far outside, and their multipliers mean
#: nothing: the reactions and driver moments stand for the constraint forces only where
#: Φ(q, t) = 0 (an angle driver's moment is divided by cos(θ − θ(t)) elsewhere).
CONSTRAINT_TOL = 1e-4

#: the constraint kinds whose equations are dimensionless (the others are in m)
_DIMENSIONLESS = ("unit_vector", "absolute_angle", "relative_angle")

#: the two-body joints (and joints to ground) whose multipliers are joint reactions
_JOINTS = (Revolute, CoupledJoint, MovingRevolute)

#: what a constraint kind is called in the messages
_KIND_WORDS = {"revolute": "revolute joint", "coupled_joint": "coupled joint",
               "moving_revolute": "moving joint",
               "point_on_line": "point-on-line guide", "point_driver": "point driver",
               "absolute_angle": "absolute angle driver",
               "relative_angle": "relative angle driver"}


def _equation_scales(model: Model) -> np.ndarray:
    """Per constraint equation ``(n_c,)``: 1 for the dimensionless ones (unit vectors, angle
    drivers), the model's length (m, :func:`~fccf.engine.kinematics._length_scale`) for the
    others; kept with the model's assembly (rebuilt when a body or constraint changes)."""
    asm = model._assembly()
    scales = getattr(asm, "_equation_scales", None)
    if scales is None:
        length = _length_scale(model)
        cons = model.constraints
        scales = asm._equation_scales = np.repeat(
            [1.0 if c.kind in _DIMENSIONLESS else length for c in cons], [c.n_eq for c in cons])
    return scales


def _check_constraints(model: Model, phi: np.ndarray, t: np.ndarray, eq_tol: np.ndarray,
                       who: str) -> None:
    """Φ(q, t) ``(n_frames, n_c)`` within ``eq_tol (n_c,)`` of 0 in every frame
    (:data:`CONSTRAINT_TOL`): one vectorised comparison, the details only on failure.

    Raises:
        ModelError: naming the first frame off the constraints (index and time), its constraint
            furthest off (relative to its tolerance; by body for a unit vector), the residual,
            how many frames are off and the likely causes.
    """
    ok = np.abs(phi) <= eq_tol  # (NaN: off)
    if ok.all():
        return
    rows = np.flatnonzero(~ok.all(axis=1))
    k = int(rows[0])
    e = int(np.argmax(np.where(ok[k], -np.inf, np.nan_to_num(np.abs(phi[k]) / eq_tol[k],
                                                              nan=np.inf))))
    c, r = model.equation_owner(e)
    tk = float(t[k] if t.shape[0] > 1 else t[0])
    if c.kind == "unit_vector":
        what = (f"the unit vector of body {model.bodies[c.body].name!r} has |u|² − 1 = "
                f"{phi[k, e]:.3g} (tolerance {eq_tol[e]:.2g})")
        cause = "u must be the body's (cos θ, sin θ), not scaled (or q of another model?)"
    else:
        unit = "" if c.kind in _DIMENSIONLESS else " m"
        axis = f" in {'xy'[r]}" if c.n_eq == 2 else ""
        what = (f"{_KIND_WORDS.get(c.kind, c.kind)} {c.name!r} is off by {phi[k, e]:.3g}{unit}"
                f"{axis} (tolerance {eq_tol[e]:.2g}{unit})")
        driver = any(c is d for d in model.drivers)
        if driver and not unit:
            cause = ("q not the positions at these times t (the drivers' targets), or of another "
                     "model?")
        elif driver:
            cause = ("positions in other units than m (mm?), of another model, or not at these "
                     "times t (the drivers' targets)?")
        else:
            cause = "positions in other units than m (mm?), or of another model?"
    n = phi.shape[0]
    frames = f"; {rows.size} of {n} frames off ({_frame_list(rows)})" if n > 1 else ""
    raise ModelError(
        f"{who}: q does not satisfy the constraints of model {model.name!r} at frame {k} "
        f"(t = {tk:g} s): {what}{frames}: {cause} Take q from analyse_kinematics of this model "
        "at t"
    )


@dataclass
class JointReaction:
    """Reaction of a two-body joint (or body-to-ground joint), ``(n_frames, 2)`` arrays in N."""

    name: str
    body_i: str
    body_j: str
    force_on_i: np.ndarray
    force_on_i_local: np.ndarray
    force_on_j: np.ndarray
    force_on_j_local: np.ndarray | None


@dataclass
class InverseDynamicsResult:
    """Multipliers and their physical meaning over frames."""

    t: np.ndarray
    multipliers: np.ndarray
    multiplier_names: list[str]
    reactions: dict[str, JointReaction] = field(default_factory=dict)
    driver_moments: dict[str, np.ndarray] = field(default_factory=dict)
    driver_forces: dict[str, np.ndarray] = field(default_factory=dict)
    residual: float = 0.0

    def to_dataframe(self) -> pd.DataFrame:
        """One row per frame: driver moments (N·m), reactions (N, global), point-driver forces."""
        cols: dict[str, np.ndarray] = {"time_s": self.t}
        for k, v in self.driver_moments.items():
            cols[f"{k}_moment_Nm"] = v
        for k, r in self.reactions.items():
            cols[f"{k}_Fx_on_{r.body_i}_N"] = r.force_on_i[:, 0]
            cols[f"{k}_Fy_on_{r.body_i}_N"] = r.force_on_i[:, 1]
        for k, v in self.driver_forces.items():
            cols[f"{k}_Fx_N"] = v[:, 0]
            cols[f"{k}_Fy_N"] = v[:, 1]
        return pd.DataFrame(cols)


def _to_local_all(q: np.ndarray, pairs: list[tuple[np.ndarray, int]]) -> np.ndarray:
    """Forces ``(n, 2)`` (global axes) in the frames of bodies (along u and u⊥), of several
    (force, body) pairs at once: ``(m, n, 2)``."""
    if not pairs:
        return np.zeros((0, q.shape[0], 2))
    f = np.stack([p[0] for p in pairs])  # (m, n, 2)
    cols = 4 * np.array([p[1] for p in pairs])[:, None] + np.array([2, 3])
    u = np.moveaxis(q[:, cols], 1, 0)  # (m, n, 2)
    out = np.empty(f.shape)
    out[..., 0] = np.sum(f * u, axis=-1)
    out[..., 1] = np.sum(f * perp(u), axis=-1)
    return out


def inverse_dynamics(
    model: Model,
    q: np.ndarray,
    qd: np.ndarray,
    qdd: np.ndarray,
    t: np.ndarray,
    *,
    loads: Sequence[object] = (),
    gravity: bool = True,
    kinematics: KinematicsResult | None = None,
    constraint_tol: float | None = CONSTRAINT_TOL,
) -> InverseDynamicsResult:
    """Solve M q̈ + Φ_qᵀ λ = g for λ and interpret the multipliers.

    ``loads`` are :mod:`fccf.engine.loads` objects (point forces, moments); gravity is added unless
    ``gravity=False``. ``qd`` is accepted for symmetry (loads in this engine do not depend on it).
    ``kinematics``: the :func:`~fccf.engine.kinematics.analyse_kinematics` result these
    positions come from; its Φ_q and LU are reused for the transposed solve when its ``q`` and
    ``t`` are these and it was solved for this model in its present state (the same constraint
    objects, drivers' functions and offsets: not another model's, nor after
    ``set_driver_function``); otherwise Φ_q is built and factored here.
    ``q`` must satisfy the constraints Φ(q, t) = 0 (joints, drivers at ``t`` and unit vectors)
    within ``constraint_tol`` (:data:`CONSTRAINT_TOL`): the multipliers are the constraint
    forces only there. The check is one evaluation of Φ for all frames, skipped when
    ``kinematics`` is that of these ``q`` and ``t`` (its largest residual stands for it).

    Args:
        model: a fully driven model (``n_c == n_q``).
        q: positions ``(n_frames, n_q)`` (m; unit vectors).
        qd: velocities ``(n_frames, n_q)`` (not used, above).
        qdd: accelerations ``(n_frames, n_q)`` (m/s²; 1/s²).
        t: times ``(n_frames,)``, s.
        loads: external loads (above).
        gravity: add the model's gravity.
        kinematics: the kinematics of ``q`` (above), or None.
        constraint_tol: the largest |Φ(q, t)| accepted, relative (:data:`CONSTRAINT_TOL`:
            dimensionless equations by it, those in m by it times the model's length); None:
            no check (positions known to be off, at the user's risk).

    Returns:
        The multipliers ``(n_frames, n_c)`` with the driver moments (N·m), driver forces and
        joint reactions (N) they stand for.

    Raises:
        ModelError: the model is not fully driven; ``q``, ``qd`` or ``qdd`` not
            ``(n_frames, n_q)`` (one configuration ``(n_q,)``: one frame), ``t`` not
            ``(n_frames,)`` (or one time for every frame), or a non-finite entry in any of them.
            A non-finite frame fails the whole call (as everywhere in the engine), naming the
            array, the first such frame (index and time) and coordinate (body and component);
            callers that keep per-frame statuses (the studies) select their frames first.
            Singular Φ_q in some frame: the first such frame. ``q`` off the constraints
            (above): the first such frame (index and time), its constraint furthest off (name and
            kind; the body of a unit vector), the residual and the likely causes (units, another
            model, other times); ``constraint_tol`` not a finite number > 0 or None.
    """
    who = "inverse_dynamics"
    _require_square(model)
    q = _check_frames(q, "q", model, who)
    n = q.shape[0]
    qd = _check_frames(qd, "qd", model, who, n)
    qdd = _check_frames(qdd, "qdd", model, who, n)
    t = _check_times(t, who, n)
    for name, x in (("q", q), ("qd", qd), ("qdd", qdd)):
        _check_finite(x, name, model, who, t)
    if constraint_tol is not None:
        _check_positive(constraint_tol, "constraint_tol", who, or_none=True)
    asm = model._assembly()
    tt = asm.times(t if t.shape[0] == n else np.full(n, t[0]))  # (shared by Φ and Φ_q)
    lu = None
    if (kinematics is not None and kinematics.factor is not None
            and same_constraint_state(kinematics.model_state, model._constraint_state())
            and kinematics.q.shape == q.shape and kinematics.t.shape == t.shape
            and (kinematics.q is q or np.array_equal(kinematics.q, q))
            and np.array_equal(kinematics.t, t)):
        lu = kinematics.factor
    if constraint_tol is not None and q.size:
        eq_tol = float(constraint_tol) * _equation_scales(model)
        # the kinematics of these q and t: its largest |Φ| (within its tol, 1e-12) stands
        if lu is None or not kinematics.max_position_residual <= eq_tol.min(initial=np.inf):
            _check_constraints(model, asm.phi(q, tt), t, eq_tol, who)
    g = generalized_forces(model, q, t, loads, gravity=gravity)
    if lu is None:
        lu = factor_frames(asm.jacobian(q, tt))
    rhs = g - qdd * model.mass_diagonal()[None, :]
    lam = lu.solve(rhs, transpose=True)
    residual = float(np.max(np.abs(lu.rmatvec(lam) - rhs))) if lam.size else 0.0
    res = InverseDynamicsResult(  # (one time given for every frame: the time of each frame)
        t=t if t.shape[0] == n else np.full(n, t[0]), multipliers=lam,
        multiplier_names=model.multiplier_names(), residual=residual
    )
    sl = model.multiplier_slices()
    constraints = model.constraints
    joints = [c for c in constraints if isinstance(c, _JOINTS)]
    forces = {c.name: (-lam[:, sl[c.name]]) for c in joints}
    # every joint's force in its bodies' frames at once: (force on i, body i), then (force on
    # j, body j) of the two-body joints
    pairs = [(forces[c.name], c.body_i) for c in joints]
    pairs += [(-forces[c.name], c.body_j) for c in joints if c.body_j != GROUND]
    local = _to_local_all(q, pairs)
    m = len(joints)
    for k, c in enumerate(joints):
        fi = forces[c.name]
        bi = model.bodies[c.body_i].name
        if c.body_j == GROUND:
            res.reactions[c.name] = JointReaction(c.name, bi, "ground", fi, local[k], -fi, None)
        else:
            res.reactions[c.name] = JointReaction(
                c.name, bi, model.bodies[c.body_j].name, fi, local[k], pairs[m][0], local[m]
            )
            m += 1
    for c in constraints:
        lc = lam[:, sl[c.name]]
        if isinstance(c, _JOINTS):
            continue
        elif isinstance(c, AngleDriver):
            res.driver_moments[c.name] = -lc[:, 0]
        elif isinstance(c, PointDriver):
            res.driver_forces[c.name] = -lc
        elif isinstance(c, PointOnLine):
            res.driver_forces[c.name] = -lc[:, 0:1] * c._n[None, :]
    return res
