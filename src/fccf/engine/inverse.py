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
    PointDriver,
    PointOnLine,
    Revolute,
)
from fccf.engine.kinematics import (
    KinematicsResult,
    _check_finite,
    _check_frames,
    _check_times,
    _require_square,
    factor_frames,
)
from fccf.engine.loads import generalized_forces
from fccf.engine.model import Model

__all__ = ["JointReaction", "InverseDynamicsResult", "inverse_dynamics"]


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
) -> InverseDynamicsResult:
    """Solve M q̈ + Φ_qᵀ λ = g for λ and interpret the multipliers.

    ``loads`` are :mod:`fccf.engine.loads` objects (point forces, moments); gravity is added unless
    ``gravity=False``. ``qd`` is accepted for symmetry (loads in this engine do not depend on it).
    ``kinematics``: the :func:`~fccf.engine.kinematics.analyse_kinematics` result these
    positions come from; its Φ_q and LU are reused for the transposed solve when its ``q`` and
    ``t`` are these (otherwise Φ_q is built and factored here).

    Args:
        model: a fully driven model (``n_c == n_q``).
        q: positions ``(n_frames, n_q)`` (m; unit vectors).
        qd: velocities ``(n_frames, n_q)`` (not used, above).
        qdd: accelerations ``(n_frames, n_q)`` (m/s²; 1/s²).
        t: times ``(n_frames,)``, s.
        loads: external loads (above).
        gravity: add the model's gravity.
        kinematics: the kinematics of ``q`` (above), or None.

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
            Singular Φ_q in some frame: the first such frame.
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
    g = generalized_forces(model, q, t, loads, gravity=gravity)
    lu = None
    if (kinematics is not None and kinematics.factor is not None
            and kinematics.q.shape == q.shape and kinematics.t.shape == t.shape
            and (kinematics.q is q or np.array_equal(kinematics.q, q))
            and np.array_equal(kinematics.t, t)):
        lu = kinematics.factor
    if lu is None:
        lu = factor_frames(model.jacobian(q, t))
    rhs = g - qdd * model.mass_diagonal()[None, :]
    lam = lu.solve(rhs, transpose=True)
    residual = float(np.max(np.abs(lu.rmatvec(lam) - rhs))) if lam.size else 0.0
    res = InverseDynamicsResult(  # (one time given for every frame: the time of each frame)
        t=t if t.shape[0] == n else np.full(n, t[0]), multipliers=lam,
        multiplier_names=model.multiplier_names(), residual=residual
    )
    sl = model.multiplier_slices()
    constraints = model.constraints
    joints = [c for c in constraints if isinstance(c, (Revolute, CoupledJoint))]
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
        if isinstance(c, (Revolute, CoupledJoint)):
            continue
        elif isinstance(c, AngleDriver):
            res.driver_moments[c.name] = -lc[:, 0]
        elif isinstance(c, PointDriver):
            res.driver_forces[c.name] = -lc
        elif isinstance(c, PointOnLine):
            res.driver_forces[c.name] = -lc[:, 0:1] * c._n[None, :]
    return res
