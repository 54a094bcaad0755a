"""Kinematic constraints in fully Cartesian coordinates, vectorised over frames.

Every constraint provides, for configurations ``q: (n_frames, n_q)``, velocities ``qd`` and times
``t: (n_frames,)``:

- ``phi(q, t) -> (n_frames, n_eq)``: the constraint equations Φ(q, t) = 0;
- ``jacobian_blocks(q, t) -> list[(body_index, (n_frames, n_eq, 4))]``: the non-zero 4-column blocks
  of Φ_q, one per body involved (the model assembles them into a sparse matrix whose pattern is
  fixed once);
- ``phi_t(q, t) -> (n_frames, n_eq)``: ∂Φ/∂t (zero for scleronomic constraints);
- ``gamma(q, qd, t) -> (n_frames, n_eq)``: the acceleration right-hand side of Φ_q q̈ = γ,
  γ = −(Φ_q q̇)_q q̇ − 2 Φ_qt q̇ − Φ_tt.

Sign conventions of the multipliers (the model's equations are M q̈ + Φ_qᵀ λ = g, so the
constraint's generalized force is −Φ_qᵀ λ):

- revolute joint i–j, Φ = r_Pi − r_Pj: the force on body i from body j is −λ, on body j +λ;
  to ground (j = ground) the force on body i from the ground is −λ;
- point driver / fixed point, Φ = r_P − r(t): the force on the body is −λ;
- coupled joint i–j (a joint centre that moves on body i with the joint angle, e.g. OpenSim's
  knee), Φ = r_Pi + w(c) − r_Pj: like a revolute, the force on body i from body j is −λ;
- moving revolute i–j (a joint point that moves on body i with time, e.g. OpenSim's patella on
  the knee angle), Φ = r_Pi + A_i w(t) − r_Pj: the same;
- angle drivers, Φ = sin(θ_ij − θ(t)) with ∂Φ/∂θ_ij = 1 when satisfied: the driver applies the
  moment −λ (N·m, CCW positive) to body j and +λ to body i (to the ground for an absolute driver).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from fccf.engine.body import perp
from fccf.engine.functions import TimeFunction

__all__ = [
    "Constraint",
    "UnitVector",
    "Revolute",
    "PointOnLine",
    "AngleDriver",
    "PointDriver",
    "CoupledJoint",
    "MovingRevolute",
]

GROUND = -1


def _u(q: np.ndarray, b: int) -> np.ndarray:
    return q[:, 4 * b + 2 : 4 * b + 4]


def _r(q: np.ndarray, b: int) -> np.ndarray:
    return q[:, 4 * b : 4 * b + 2]


def _cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    return a[..., 0] * b[..., 1] - a[..., 1] * b[..., 0]


def _dot(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    return np.sum(a * b, axis=-1)


def _point(q: np.ndarray, b: int, local: tuple[float, float]) -> np.ndarray:
    u = _u(q, b)
    return _r(q, b) + local[0] * u + local[1] * perp(u)


def _points(f: TimeFunction, t: np.ndarray, order: int) -> np.ndarray:
    """A point function of time (or its ``order``-th derivative) at ``t``, ``(n_frames, 2)``."""
    g = (f.value, f.first, f.second)[order]
    return np.asarray(g(t), float).reshape(len(t), 2)


def _cp_block(n: int, local: tuple[float, float], sign: float = 1.0) -> np.ndarray:
    xi, eta = local
    c = sign * np.array([[1.0, 0.0, xi, -eta], [0.0, 1.0, eta, xi]])
    return np.broadcast_to(c, (n, 2, 4))


def angle_phi(ui: np.ndarray, uj: np.ndarray, cos: np.ndarray, sin: np.ndarray) -> np.ndarray:
    """Angle-driver equation (u_i × u_j) cos θ − (u_i · u_j) sin θ; vectors ``(..., 2)``, angles
    ``(...)`` (frames, and drivers when evaluated together)."""
    return _cross(ui, uj) * cos - _dot(ui, uj) * sin


def angle_jacobian(
    ui: np.ndarray, uj: np.ndarray, cos: np.ndarray, sin: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """∂Φ/∂u_i and ∂Φ/∂u_j of the angle driver, each ``(..., 2)`` (leading axes: frames, and
    drivers when evaluated together).

    ∂(u_i×u_j)/∂u_j = u_i⊥, ∂(u_i·u_j)/∂u_j = u_i; ∂(u_i×u_j)/∂u_i = −u_j⊥, ∂(u_i·u_j)/∂u_i = u_j.
    """
    c, s = cos[..., None], sin[..., None]
    return -c * perp(uj) - s * uj, c * perp(ui) - s * ui


def angle_phi_t(
    ui: np.ndarray, uj: np.ndarray, cos: np.ndarray, sin: np.ndarray, thd: np.ndarray
) -> np.ndarray:
    """∂Φ/∂t = −(c sin θ + d cos θ) θ̇ of the angle driver, ``(n_frames,)``."""
    return -(_cross(ui, uj) * sin + _dot(ui, uj) * cos) * thd


def angle_gamma(
    ui: np.ndarray,
    uj: np.ndarray,
    udi: np.ndarray,
    udj: np.ndarray,
    cos: np.ndarray,
    sin: np.ndarray,
    thd: np.ndarray,
    thdd: np.ndarray,
) -> np.ndarray:
    """γ = −(Φ̈ − Φ_q q̈) of the angle driver, from differentiating Φ = c cos θ − d sin θ twice
    (c = u_i × u_j, d = u_i · u_j), ``(n_frames,)``."""
    c, d = _cross(ui, uj), _dot(ui, uj)
    cd = _cross(udi, uj) + _cross(ui, udj)
    dd = _dot(udi, uj) + _dot(ui, udj)
    rest = (
        2.0 * _cross(udi, udj) * cos
        - 2.0 * cd * sin * thd
        - c * (cos * thd**2 + sin * thdd)
        - 2.0 * _dot(udi, udj) * sin
        - 2.0 * dd * cos * thd
        + d * (sin * thd**2 - cos * thdd)
    )
    return -rest


@dataclass
class Constraint:
    """Base class. ``name`` identifies the constraint in results and error messages."""

    name: str
    kind: str = field(init=False, default="constraint")
    n_eq: int = field(init=False, default=1)
    rheonomic: bool = field(init=False, default=False)

    @property
    def bodies(self) -> tuple[int, ...]:
        """Indices of the bodies involved (ground excluded)."""
        raise NotImplementedError

    def phi(self, q: np.ndarray, t: np.ndarray) -> np.ndarray:
        """Constraint equations, ``(n_frames, n_eq)``."""
        raise NotImplementedError

    def jacobian_blocks(self, q: np.ndarray, t: np.ndarray) -> list[tuple[int, np.ndarray]]:
        """Non-zero blocks of Φ_q: ``[(body_index, (n_frames, n_eq, 4)), ...]``."""
        raise NotImplementedError

    def phi_t(self, q: np.ndarray, t: np.ndarray) -> np.ndarray:
        """∂Φ/∂t, ``(n_frames, n_eq)``."""
        return np.zeros((q.shape[0], self.n_eq))

    def gamma(self, q: np.ndarray, qd: np.ndarray, t: np.ndarray) -> np.ndarray:
        """Acceleration right-hand side γ, ``(n_frames, n_eq)``."""
        return np.zeros((q.shape[0], self.n_eq))


@dataclass
class UnitVector(Constraint):
    """Rigid-body constraint of body ``body``: u·u − 1 = 0; γ = −2 u̇·u̇."""

    body: int = 0

    def __post_init__(self) -> None:
        self.kind = "unit_vector"
        self.n_eq = 1

    @property
    def bodies(self) -> tuple[int, ...]:
        """The body."""
        return (self.body,)

    def phi(self, q: np.ndarray, t: np.ndarray) -> np.ndarray:
        """u·u − 1."""
        u = _u(q, self.body)
        return (_dot(u, u) - 1.0)[:, None]

    def jacobian_blocks(self, q: np.ndarray, t: np.ndarray) -> list[tuple[int, np.ndarray]]:
        """[0, 0, 2u_x, 2u_y]."""
        u = _u(q, self.body)
        blk = np.zeros((q.shape[0], 1, 4))
        blk[:, 0, 2:4] = 2.0 * u
        return [(self.body, blk)]

    def gamma(self, q: np.ndarray, qd: np.ndarray, t: np.ndarray) -> np.ndarray:
        """−2 u̇·u̇."""
        ud = _u(qd, self.body)
        return (-2.0 * _dot(ud, ud))[:, None]


@dataclass
class Revolute(Constraint):
    """Revolute joint: point ``local_i`` of body ``body_i`` coincides with point ``local_j`` of body
    ``body_j`` (or with the fixed ground point ``ground`` when ``body_j`` is ``-1``). Linear: γ = 0.
    """

    body_i: int = 0
    local_i: tuple[float, float] = (0.0, 0.0)
    body_j: int = GROUND
    local_j: tuple[float, float] = (0.0, 0.0)
    ground: tuple[float, float] = (0.0, 0.0)

    def __post_init__(self) -> None:
        self.kind = "revolute"
        self.n_eq = 2

    @property
    def bodies(self) -> tuple[int, ...]:
        """Bodies involved."""
        return (self.body_i,) if self.body_j == GROUND else (self.body_i, self.body_j)

    def phi(self, q: np.ndarray, t: np.ndarray) -> np.ndarray:
        """r_Pi − r_Pj (or − r_ground)."""
        ri = _point(q, self.body_i, self.local_i)
        if self.body_j == GROUND:
            return ri - np.asarray(self.ground, float)
        return ri - _point(q, self.body_j, self.local_j)

    def jacobian_blocks(self, q: np.ndarray, t: np.ndarray) -> list[tuple[int, np.ndarray]]:
        """C_Pi and −C_Pj."""
        n = q.shape[0]
        blocks = [(self.body_i, _cp_block(n, self.local_i))]
        if self.body_j != GROUND:
            blocks.append((self.body_j, _cp_block(n, self.local_j, -1.0)))
        return blocks


@dataclass
class PointOnLine(Constraint):
    """Point ``local`` of body ``body`` stays on the fixed line through ``origin`` along
    ``direction`` (a prismatic guide): n·(r_P − r_0) = 0 with n ⟂ direction. Linear: γ = 0.
    The multiplier is the guide's normal force on the body, −λ along n.
    """

    body: int = 0
    local: tuple[float, float] = (0.0, 0.0)
    origin: tuple[float, float] = (0.0, 0.0)
    direction: tuple[float, float] = (1.0, 0.0)

    def __post_init__(self) -> None:
        self.kind = "point_on_line"
        self.n_eq = 1
        d = np.asarray(self.direction, float)
        self._n = perp(d / np.linalg.norm(d))

    @property
    def bodies(self) -> tuple[int, ...]:
        """The body."""
        return (self.body,)

    def phi(self, q: np.ndarray, t: np.ndarray) -> np.ndarray:
        """n·(r_P − r_0)."""
        rp = _point(q, self.body, self.local)
        return _dot(rp - np.asarray(self.origin, float), self._n)[:, None]

    def jacobian_blocks(self, q: np.ndarray, t: np.ndarray) -> list[tuple[int, np.ndarray]]:
        """nᵀ C_P."""
        n = q.shape[0]
        blk = self._n @ _cp_block(1, self.local)[0]
        return [(self.body, np.broadcast_to(blk, (n, 1, 4)))]


@dataclass
class AngleDriver(Constraint):
    """Angle driver: θ_ij(q) = θ(t) + offset, written Φ = (u_i × u_j) cos θ − (u_i·u_j) sin θ
    = sin(θ_ij − θ). ``body_i = -1`` makes it absolute (u_i = ground x axis). θ_ij is the angle
    from u_i to u_j, CCW positive (rad). The multiplier is a moment (N·m): see the module docs.
    """

    body_i: int = GROUND
    body_j: int = 0
    angle: TimeFunction | None = None
    offset: float = 0.0

    def __post_init__(self) -> None:
        self.kind = "absolute_angle" if self.body_i == GROUND else "relative_angle"
        self.n_eq = 1
        self.rheonomic = True

    @property
    def bodies(self) -> tuple[int, ...]:
        """Bodies involved."""
        return (self.body_j,) if self.body_i == GROUND else (self.body_i, self.body_j)

    def _ui(self, q: np.ndarray) -> np.ndarray:
        if self.body_i == GROUND:
            return np.broadcast_to(np.array([1.0, 0.0]), (q.shape[0], 2))
        return _u(q, self.body_i)

    def _udi(self, qd: np.ndarray) -> np.ndarray:
        if self.body_i == GROUND:
            return np.zeros((qd.shape[0], 2))
        return _u(qd, self.body_i)

    def target(self, t: np.ndarray) -> np.ndarray:
        """Prescribed angle θ(t) + offset, ``(n_frames,)``."""
        return np.asarray(self.angle.value(t), float).reshape(-1) + self.offset

    def phi(self, q: np.ndarray, t: np.ndarray) -> np.ndarray:
        """sin(θ_ij − θ)."""
        ui, uj = self._ui(q), _u(q, self.body_j)
        th = self.target(t)
        return angle_phi(ui, uj, np.cos(th), np.sin(th))[:, None]

    def jacobian_blocks(self, q: np.ndarray, t: np.ndarray) -> list[tuple[int, np.ndarray]]:
        """∂Φ/∂u_i and ∂Φ/∂u_j in the u-columns of each body, at times ``t``."""
        n = q.shape[0]
        ui, uj = self._ui(q), _u(q, self.body_j)
        th = self.target(t)
        di, dj = angle_jacobian(ui, uj, np.cos(th), np.sin(th))
        blk_j = np.zeros((n, 1, 4))
        blk_j[:, 0, 2:4] = dj
        blocks = []
        if self.body_i != GROUND:
            blk_i = np.zeros((n, 1, 4))
            blk_i[:, 0, 2:4] = di
            blocks.append((self.body_i, blk_i))
        blocks.append((self.body_j, blk_j))
        return blocks

    def phi_t(self, q: np.ndarray, t: np.ndarray) -> np.ndarray:
        """∂Φ/∂t = −(c sin θ + d cos θ) θ̇ (= −θ̇ where the driver is satisfied)."""
        ui, uj = self._ui(q), _u(q, self.body_j)
        th = self.target(t)
        thd = np.asarray(self.angle.first(t), float).reshape(-1)
        return angle_phi_t(ui, uj, np.cos(th), np.sin(th), thd)[:, None]

    def gamma(self, q: np.ndarray, qd: np.ndarray, t: np.ndarray) -> np.ndarray:
        """γ = −(Φ̈ − Φ_q q̈), from differentiating Φ = c cos θ − d sin θ twice."""
        ui, uj = self._ui(q), _u(q, self.body_j)
        udi, udj = self._udi(qd), _u(qd, self.body_j)
        th = self.target(t)
        thd = np.asarray(self.angle.first(t), float).reshape(-1)
        thdd = np.asarray(self.angle.second(t), float).reshape(-1)
        return angle_gamma(ui, uj, udi, udj, np.cos(th), np.sin(th), thd, thdd)[:, None]

    def measured(self, q: np.ndarray) -> np.ndarray:
        """The actual angle θ_ij(q) − offset (rad), ``(n_frames,)``."""
        ui, uj = self._ui(q), _u(q, self.body_j)
        return np.arctan2(_cross(ui, uj), _dot(ui, uj)) - self.offset


@dataclass
class PointDriver(Constraint):
    """Point-trajectory driver: point ``local`` of body ``body`` follows ``trajectory`` (m):
    Φ = r_P − r(t); Φ_t = −ṙ(t); γ = r̈(t). A constant trajectory fixes the point.
    """

    body: int = 0
    local: tuple[float, float] = (0.0, 0.0)
    trajectory: TimeFunction | None = None

    def __post_init__(self) -> None:
        self.kind = "point_driver"
        self.n_eq = 2
        self.rheonomic = True

    @property
    def bodies(self) -> tuple[int, ...]:
        """The body."""
        return (self.body,)

    def _traj(self, t: np.ndarray, order: int) -> np.ndarray:
        return _points(self.trajectory, t, order)

    def phi(self, q: np.ndarray, t: np.ndarray) -> np.ndarray:
        """r_P − r(t)."""
        return _point(q, self.body, self.local) - self._traj(t, 0)

    def jacobian_blocks(self, q: np.ndarray, t: np.ndarray) -> list[tuple[int, np.ndarray]]:
        """C_P."""
        return [(self.body, _cp_block(q.shape[0], self.local))]

    def phi_t(self, q: np.ndarray, t: np.ndarray) -> np.ndarray:
        """−ṙ(t)."""
        return -self._traj(t, 1)

    def gamma(self, q: np.ndarray, qd: np.ndarray, t: np.ndarray) -> np.ndarray:
        """r̈(t)."""
        return self._traj(t, 2)


def coupled_coordinate(
    ui: np.ndarray, uj: np.ndarray, offset: np.ndarray | float, scale: np.ndarray | float
) -> np.ndarray:
    """Joint coordinate of coupled joints, c = wrap(θ_ij − offset) / scale, θ_ij = atan2(u_i ×
    u_j, u_i · u_j); vectors ``(..., 2)`` (frames, and constraints when evaluated together)."""
    th = np.arctan2(_cross(ui, uj), _dot(ui, uj)) - offset
    return ((th + np.pi) % (2.0 * np.pi) - np.pi) / scale


def coupled_phi(
    ri: np.ndarray, ui: np.ndarray, rj: np.ndarray, uj: np.ndarray,
    li: np.ndarray, lj: np.ndarray, w: np.ndarray,
) -> np.ndarray:
    """Φ of coupled joints: r_i + (l_i + w) in body i's axes − r_Pj, ``(..., 2)``; ``li, lj``
    local points ``(..., 2)`` (broadcast), ``w`` the translation ``(..., 2)``."""
    a = li[..., 0:1] + w[..., 0:1]
    b = li[..., 1:2] + w[..., 1:2]
    pj = rj + lj[..., 0:1] * uj + lj[..., 1:2] * perp(uj)
    return ri + a * ui + b * perp(ui) - pj


def coupled_jacobian(
    ui: np.ndarray, uj: np.ndarray, li: np.ndarray, lj: np.ndarray,
    w: np.ndarray, w1: np.ndarray, scale: np.ndarray | float,
) -> tuple[np.ndarray, np.ndarray]:
    """Blocks ``(..., 2, 4)`` of Φ_q of coupled joints on body i and body j (``w1`` = dw/dc)."""
    cr, dt = _cross(ui, uj), _dot(ui, uj)
    nn = (cr * cr + dt * dt)[..., None]
    dth_i = (-dt[..., None] * perp(uj) - cr[..., None] * uj) / nn
    dth_j = (dt[..., None] * perp(ui) - cr[..., None] * ui) / nn
    s = np.asarray(scale, float)[..., None]
    v1 = (w1[..., 0:1] * ui + w1[..., 1:2] * perp(ui)) / s  # ∂(w in global)/∂θ
    a = li[..., 0] + w[..., 0]
    b = li[..., 1] + w[..., 1]
    shape = ui.shape[:-1] + (2, 4)
    bi = np.zeros(shape)
    bi[..., 0, 0] = bi[..., 1, 1] = 1.0
    bi[..., 0, 2], bi[..., 0, 3] = a, -b
    bi[..., 1, 2], bi[..., 1, 3] = b, a
    bi[..., :, 2:4] += v1[..., :, None] * dth_i[..., None, :]
    bj = np.zeros(shape)
    bj[..., 0, 0] = bj[..., 1, 1] = -1.0
    bj[..., 0, 2], bj[..., 0, 3] = -lj[..., 0], lj[..., 1]
    bj[..., 1, 2], bj[..., 1, 3] = -lj[..., 1], -lj[..., 0]
    bj[..., :, 2:4] += v1[..., :, None] * dth_j[..., None, :]
    return bi, bj


def coupled_gamma(
    ui: np.ndarray, uj: np.ndarray, udi: np.ndarray, udj: np.ndarray,
    w1: np.ndarray, w2: np.ndarray, scale: np.ndarray | float,
) -> np.ndarray:
    """γ ``(..., 2)`` of coupled joints (see :class:`CoupledJoint`)."""
    cr, dt = _cross(ui, uj), _dot(ui, uj)
    nn = cr * cr + dt * dt
    crd = _cross(udi, uj) + _cross(ui, udj)
    dtd = _dot(udi, uj) + _dot(ui, udj)
    nnd = 2.0 * (cr * crd + dt * dtd)
    num = dt * crd - cr * dtd
    th_quad = (2.0 * (dt * _cross(udi, udj) - cr * _dot(udi, udj))) / nn - num * nnd / nn**2
    s = np.asarray(scale, float)
    cd = num / nn / s
    wl = w2 * (cd**2)[..., None] + w1 * (th_quad / s)[..., None]
    rest = 2.0 * cd[..., None] * (w1[..., 0:1] * udi + w1[..., 1:2] * perp(udi))
    rest = rest + wl[..., 0:1] * ui + wl[..., 1:2] * perp(ui)
    return -rest


@dataclass
class CoupledJoint(Constraint):
    """A planar joint whose centre moves on body ``body_i`` as a function of the joint angle:
    point ``local_j`` of body ``body_j`` coincides with the moving point
    ``local_i + w(c)`` of body ``body_i`` (local axes of body i), where the joint coordinate is
    ``c = (θ_ij − angle_offset) / angle_scale`` and θ_ij the angle from u_i to u_j (rad).

    This is OpenSim's CustomJoint with a rotation about z and translations that are functions of
    the same coordinate (the knee of gait10dof18musc / gait2392: the tibia origin slides on the
    femur along splines of the knee angle). Scleronomic and holonomic, 2 equations::

        Φ = r_i + (ξ_i + w_ξ(c)) u_i + (η_i + w_η(c)) u_i⊥ − r_j − ξ_j u_j − η_j u_j⊥

    ``translation(c, order) -> (n_frames, 2)`` gives w (m) and its first and second derivatives
    with respect to c (order 0, 1, 2). With c(q) from θ_ij = atan2(u_i × u_j, u_i · u_j):
    Φ_q has the revolute's blocks plus ``w'(c) ⊗ ∂c/∂u`` on the u-columns of both bodies (exact,
    also off the unit circle), and γ = −[2 L(u̇_i) w' ċ + L(u_i) (w'' ċ² + w' θ̈_quad / s)] with
    ``L(u) w = w_ξ u + w_η u⊥``, s = ``angle_scale`` and θ̈_quad the part of θ̈_ij not linear in
    q̈. The multiplier is the joint force: the force on body i from body j is −λ (N, global axes).
    The formulas are the module functions ``coupled_*``, which the model's grouped assembly
    applies to all coupled joints at once.
    """

    body_i: int = 0
    local_i: tuple[float, float] = (0.0, 0.0)
    body_j: int = 1
    local_j: tuple[float, float] = (0.0, 0.0)
    translation: object = None
    angle_offset: float = 0.0
    angle_scale: float = 1.0

    def __post_init__(self) -> None:
        self.kind = "coupled_joint"
        self.n_eq = 2
        if self.angle_scale == 0:
            raise ValueError(f"coupled joint {self.name!r}: angle_scale must not be 0")

    @property
    def bodies(self) -> tuple[int, ...]:
        """Bodies involved."""
        return (self.body_i, self.body_j)

    def coordinate(self, q: np.ndarray) -> np.ndarray:
        """The joint coordinate c(q), ``(n_frames,)`` (rad for OpenSim's knee angle)."""
        ui, uj = _u(q, self.body_i), _u(q, self.body_j)
        return coupled_coordinate(ui, uj, self.angle_offset, self.angle_scale)

    def translations(self, c: np.ndarray, order: int) -> np.ndarray:
        """w (order 0) or its derivatives with respect to c, ``(n_frames, 2)`` m."""
        return np.asarray(self.translation(c, order), float).reshape(c.shape[0], 2)

    def phi(self, q: np.ndarray, t: np.ndarray) -> np.ndarray:
        """r_i + (ξ_i + w_ξ) u_i + (η_i + w_η) u_i⊥ − r_Pj."""
        w = self.translations(self.coordinate(q), 0)
        return coupled_phi(_r(q, self.body_i), _u(q, self.body_i), _r(q, self.body_j),
                           _u(q, self.body_j), np.asarray(self.local_i, float),
                           np.asarray(self.local_j, float), w)

    def jacobian_blocks(self, q: np.ndarray, t: np.ndarray) -> list[tuple[int, np.ndarray]]:
        """[I, ∂/∂u_i] on body i and [−I, ∂/∂u_j] on body j, ``(n_frames, 2, 4)`` each."""
        c = self.coordinate(q)
        bi, bj = coupled_jacobian(
            _u(q, self.body_i), _u(q, self.body_j), np.asarray(self.local_i, float),
            np.asarray(self.local_j, float), self.translations(c, 0), self.translations(c, 1),
            self.angle_scale,
        )
        return [(self.body_i, bi), (self.body_j, bj)]

    def gamma(self, q: np.ndarray, qd: np.ndarray, t: np.ndarray) -> np.ndarray:
        """γ = −(Φ̈ − Φ_q q̈): the terms of Φ̈ quadratic in q̇ (see the class docs)."""
        c = self.coordinate(q)
        return coupled_gamma(
            _u(q, self.body_i), _u(q, self.body_j), _u(qd, self.body_i), _u(qd, self.body_j),
            self.translations(c, 1), self.translations(c, 2), self.angle_scale,
        )


def _c_times(w: np.ndarray, u: np.ndarray) -> np.ndarray:
    """``w_ξ u + w_η u⊥`` for ``w, u: (n, 2)``: a body-local vector in global axes."""
    return w[:, 0:1] * u + w[:, 1:2] * perp(u)


@dataclass
class MovingRevolute(Constraint):
    """A revolute joint whose point on body ``body_i`` moves with time: point
    ``local_i + w(t)`` of body i (its local axes) coincides with point ``local_j`` of body
    ``body_j``. Rheonomic and linear in q, 2 equations::

        Φ = r_i + (ξ_i + w_ξ(t)) u_i + (η_i + w_η(t)) u_i⊥ − r_j − ξ_j u_j − η_j u_j⊥

    Φ_q: ``[I, C(s_i + w)]`` on body i and ``−C_Pj`` on body j (``C(a)`` the matrix of
    ``a_ξ u + a_η u⊥``); Φ_t = ẇ_ξ u_i + ẇ_η u_i⊥; γ = −2 (ẇ_ξ u̇_i + ẇ_η u̇_i⊥) −
    (ẅ_ξ u_i + ẅ_η u_i⊥). A body carried along a prescribed path on its parent (an OpenSim
    patella turning and sliding on splines of the knee angle, its angle an angle driver):
    ``translation`` is w(t) (m, ``(n_frames, 2)``; None: 0). The multiplier is the joint force:
    the force on body i from body j is −λ (N, global axes), as for :class:`Revolute`.
    """

    body_i: int = 0
    local_i: tuple[float, float] = (0.0, 0.0)
    body_j: int = 1
    local_j: tuple[float, float] = (0.0, 0.0)
    translation: TimeFunction | None = None

    def __post_init__(self) -> None:
        self.kind = "moving_revolute"
        self.n_eq = 2
        self.rheonomic = True

    @property
    def bodies(self) -> tuple[int, ...]:
        """Bodies involved."""
        return (self.body_i, self.body_j)

    def _w(self, t: np.ndarray, order: int) -> np.ndarray:
        if self.translation is None:
            return np.zeros((t.shape[0], 2))
        return _points(self.translation, t, order)

    def phi(self, q: np.ndarray, t: np.ndarray) -> np.ndarray:
        """r_i + A_i (s_i + w(t)) − r_Pj."""
        t = np.broadcast_to(np.asarray(t, float), (q.shape[0],))
        return (_point(q, self.body_i, self.local_i) + _c_times(self._w(t, 0), _u(q, self.body_i))
                - _point(q, self.body_j, self.local_j))

    def jacobian_blocks(self, q: np.ndarray, t: np.ndarray) -> list[tuple[int, np.ndarray]]:
        """``[I, C(s_i + w(t))]`` on body i, ``−C_Pj`` on body j."""
        n = q.shape[0]
        t = np.broadcast_to(np.asarray(t, float), (n,))
        a = self._w(t, 0) + np.asarray(self.local_i, float)
        bi = np.zeros((n, 2, 4))
        bi[:, 0, 0] = bi[:, 1, 1] = 1.0
        bi[:, 0, 2], bi[:, 0, 3] = a[:, 0], -a[:, 1]
        bi[:, 1, 2], bi[:, 1, 3] = a[:, 1], a[:, 0]
        return [(self.body_i, bi), (self.body_j, _cp_block(n, self.local_j, -1.0))]

    def phi_t(self, q: np.ndarray, t: np.ndarray) -> np.ndarray:
        """ẇ_ξ u_i + ẇ_η u_i⊥."""
        t = np.broadcast_to(np.asarray(t, float), (q.shape[0],))
        return _c_times(self._w(t, 1), _u(q, self.body_i))

    def gamma(self, q: np.ndarray, qd: np.ndarray, t: np.ndarray) -> np.ndarray:
        """−2 C(ẇ) u̇_i − C(ẅ) u_i."""
        t = np.broadcast_to(np.asarray(t, float), (q.shape[0],))
        return (-2.0 * _c_times(self._w(t, 1), _u(qd, self.body_i))
                - _c_times(self._w(t, 2), _u(q, self.body_i)))
