"""A planar multibody model in fully Cartesian coordinates.

A :class:`Model` holds bodies (4 coordinates each: ``[x, y, u_x, u_y]``, see
:mod:`fccf.engine.body`)
and constraints (see :mod:`fccf.engine.constraints`). It assembles, vectorised over frames:

- ``q: (n_frames, n_q)`` with ``n_q = 4 · n_bodies``; body ``i`` occupies columns ``4i … 4i+3``;
- Φ: ``(n_frames, n_c)``; Φ_q as a :class:`Jacobian` whose sparsity pattern (rows, cols) is fixed
  when the model is built and whose values are ``(n_frames, nnz)``;
- ∂Φ/∂t and γ: ``(n_frames, n_c)``;
- the constant diagonal mass matrix ``diag(m, m, J, J, …)``: ``(n_q,)``.

Multipliers are ordered like the constraint equations; :meth:`Model.multiplier_slices` maps each
constraint name to its slice. The unit-vector (rigid-body) constraint of each body is added
automatically, first, named ``"<body>.unit"``.

The constraints of each class (unit vectors, revolutes, angle drivers, point drivers, coupled
joints) are evaluated together, one set of numpy operations over frames and constraints, by an
internal ``_Assembly`` built with the Jacobian pattern (rebuilt whenever a body or constraint is
added or removed or a driver function replaced); it returns exactly what concatenating each
constraint's own methods returns. Other constraint classes go through their own methods.

Examples:
    A rod (m = 2 kg, L = 1 m, J = m L²/12 about its centre of mass) pinned at one end to the
    ground has 4 coordinates and 3 constraint equations (its unit vector, the pin's two), so
    1 degree of freedom; its mass matrix is ``diag(m, m, J, J)`` = (2, 2, 1/6, 1/6). Hanging
    30° from the vertical, its free end is at (L sin 30°, −L cos 30°) = (0.5, −0.866025) m.

    >>> import numpy as np
    >>> from fccf.engine.model import Model
    >>> L, phi = 1.0, np.radians(30.0) - np.pi / 2   # the rod's axis u, from +x, CCW
    >>> model = Model("pendulum")
    >>> rod = model.add_body("rod", mass=2.0, inertia=2.0 * L**2 / 12,
    ...                      points={"pivot": (-L / 2, 0.0), "tip": (L / 2, 0.0)})
    >>> pin = model.add_revolute("pin", body_i="rod", point_i="pivot", ground=(0.0, 0.0))
    >>> model.n_q, model.n_c, model.dof
    (4, 3, 1)
    >>> model.mass_diagonal().round(6)               # kg, kg, kg·m², kg·m²
    array([2.      , 2.      , 0.166667, 0.166667])
    >>> q = model.q_from_poses({"rod": (L / 2 * np.cos(phi), L / 2 * np.sin(phi), phi)})
    >>> model.point_position(q, "rod", "tip").round(6)  # m, (n_frames, 2)
    array([[ 0.5     , -0.866025]])
"""

from __future__ import annotations

import warnings
from collections.abc import Callable, Iterable, Mapping
from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp

from fccf.engine.body import Body, as_numbers, perp
from fccf.engine.constraints import (
    GROUND,
    AngleDriver,
    Constraint,
    CoupledJoint,
    PointDriver,
    PointOnLine,
    Revolute,
    UnitVector,
    _dot,
    angle_gamma,
    angle_jacobian,
    angle_phi,
    angle_phi_t,
    coupled_coordinate,
    coupled_gamma,
    coupled_jacobian,
    coupled_phi,
)
from fccf.engine.functions import (
    BatchColumn,
    Constant,
    FrameValues,
    SampledTrajectory,
    Sinusoid,
    TimeFunction,
    as_time_function,
)
from fccf.engine.splines import Spline
from fccf.exceptions import ModelError

__all__ = ["Model", "Jacobian", "GROUND_NAME"]

GROUND_NAME = "ground"


@dataclass
class Jacobian:
    """Sparse Φ_q over frames: fixed pattern ``rows, cols: (nnz,)``, ``values: (n_frames, nnz)``."""

    rows: np.ndarray
    cols: np.ndarray
    values: np.ndarray
    shape: tuple[int, int]

    @property
    def n_frames(self) -> int:
        """Number of frames."""
        return self.values.shape[0]

    def frame(self, k: int) -> sp.csc_matrix:
        """Φ_q of frame ``k`` as a scipy sparse matrix ``(n_c, n_q)``."""
        return sp.csc_matrix((self.values[k], (self.rows, self.cols)), shape=self.shape)

    def dense(self) -> np.ndarray:
        """Dense ``(n_frames, n_c, n_q)`` array (duplicates summed)."""
        out = np.zeros((self.n_frames,) + self.shape)
        np.add.at(out, (slice(None), self.rows, self.cols), self.values)
        return out

    def block_diagonal(self, *, transpose: bool = False) -> sp.csc_matrix:
        """All frames as one block-diagonal sparse matrix (frame k in block k); optionally Φ_qᵀ."""
        n, (nr, nc) = self.n_frames, self.shape
        r, c = (self.cols, self.rows) if transpose else (self.rows, self.cols)
        nr, nc = (nc, nr) if transpose else (nr, nc)
        # the CSC arrays directly: one frame's entries column by column (rows increasing), the
        # frames one after the other; what the COO -> CSC conversion gives, without its sort
        key = np.asarray(c, dtype=np.int64) * nr + r
        order = np.argsort(key, kind="stable")
        if np.any(np.diff(key[order]) == 0):  # repeated entries: let scipy sum them
            k = np.repeat(np.arange(n), len(r))
            rr, cc = np.tile(r, n) + k * nr, np.tile(c, n) + k * nc
            return sp.csc_matrix((self.values.ravel(), (rr, cc)), shape=(n * nr, n * nc))
        nnz = len(r)
        start = np.zeros(nc + 1, dtype=np.int64)
        np.cumsum(np.bincount(c, minlength=nc), out=start[1:])
        frames = np.arange(n, dtype=np.int64)[:, None]
        indptr = np.append((start[:-1] + nnz * frames).ravel(), n * nnz)
        indices = (np.asarray(r, dtype=np.int64)[order] + nr * frames).ravel()
        data = self.values[:, order].ravel()
        return sp.csc_matrix((data, indices, indptr), shape=(n * nr, n * nc))

    def matvec(self, x: np.ndarray) -> np.ndarray:
        """Φ_q x per frame: ``x: (n_frames, n_q) -> (n_frames, n_c)``."""
        out = np.zeros((self.n_frames, self.shape[0]))
        np.add.at(out, (slice(None), self.rows), self.values * x[:, self.cols])
        return out

    def rmatvec(self, y: np.ndarray) -> np.ndarray:
        """Φ_qᵀ y per frame: ``y: (n_frames, n_c) -> (n_frames, n_q)``."""
        out = np.zeros((self.n_frames, self.shape[1]))
        np.add.at(out, (slice(None), self.cols), self.values * y[:, self.rows])
        return out


def _warn_if_degrees(angle: float, what: str, *, in_degrees: bool = False,
                     stacklevel: int = 3) -> None:
    """A warning when a constant angle (rad) lies beyond ±2π: angles are radians, and 45 (or an
    offset of 90) is almost surely degrees. ``what``: the angle, e.g. ``driver 'd': its constant
    angle``; ``in_degrees``: also give the angle in degrees."""
    if abs(angle) > 2.0 * np.pi:
        deg = f" ({np.degrees(angle):g}°)" if in_degrees else ""
        warnings.warn(f"{what} is {angle:g} rad, beyond ±2π: angles are in radians{deg}; was "
                      f"{angle:g}° meant?", UserWarning, stacklevel=stacklevel)


def _warn_if_angle_in_degrees(driver: AngleDriver, where: str, stacklevel: int = 4) -> None:
    """:func:`_warn_if_degrees` of an angle driver's angle, with its offset: a constant; a
    sine's amplitude and its offset (each on its own: 30 is degrees whatever the offset);
    samples beyond ±2π unless they turn one way through more than π (a crank turning may pass
    2π; a joint held at 60, or swinging to 60 and back, is in degrees)."""
    f, off = driver.angle, float(driver.offset)
    if isinstance(f, Constant):
        _warn_if_degrees(float(np.asarray(f.c, float)) + off,
                         f"{where}: its constant angle", in_degrees=True, stacklevel=stacklevel)
    elif isinstance(f, Sinusoid):
        _warn_if_degrees(float(f.amplitude), f"{where}: its sine's amplitude",
                         stacklevel=stacklevel)
        _warn_if_degrees(float(f.offset) + off, f"{where}: its sine's offset",
                         stacklevel=stacklevel)
    elif isinstance(f, SampledTrajectory | FrameValues):
        times = f.time if isinstance(f, SampledTrajectory) else f.times
        v = np.asarray(f.value(times), float).ravel() + off
        if v.size and np.isfinite(v).all():
            step, tol = np.diff(v), 1e-9 * float(np.abs(v).max())
            turning = (bool((step >= -tol).all() or (step <= tol).all())
                       and float(v.max() - v.min()) > np.pi)
            if not turning:
                peak = float(v[np.argmax(np.abs(v))])
                _warn_if_degrees(peak, f"{where}: its sampled angle at its largest",
                                 in_degrees=True, stacklevel=stacklevel)


class Model:
    """A planar multibody model. Build it with the ``add_*`` methods (all settings keyword-only).

    Parameters
    ----------
    name:
        Model name, used in messages.
    gravity:
        Gravitational acceleration vector (m/s²), default ``(0, -9.81)``.
    """

    def __init__(self, name: str = "model", *, gravity: tuple[float, float] = (0.0, -9.81)):
        self.name = name
        self.gravity = as_numbers(gravity, 2, f"model {name!r}: gravity (gx, gy in m/s²)")
        self.bodies: list[Body] = []
        self._body_index: dict[str, int] = {}
        self._joints: list[Constraint] = []
        self._drivers: list[Constraint] = []
        # fixed Jacobian pattern and the grouped assembly (_Assembly); both are rebuilt whenever
        # _pattern is None: set so by every method that adds or removes a body or a constraint
        # or replaces a driver function
        self._pattern: tuple[np.ndarray, np.ndarray] | None = None
        self._asm: _Assembly | None = None
        self._reference_pose: dict[str, tuple[float, float, float]] = {}
        #: fills the reference pose when it is first asked for (a model reader whose pose
        #: takes a computation: see :meth:`set_reference_pose_provider`)
        self._pose_provider: Callable[[dict], None] | None = None

    @property
    def reference_pose(self) -> dict[str, tuple[float, float, float]]:
        """Reference pose for assembly: body name -> (x, y, angle of u in rad)."""
        if self._pose_provider is not None:
            provider, self._pose_provider = self._pose_provider, None
            provider(self._reference_pose)
        return self._reference_pose

    @reference_pose.setter
    def reference_pose(self, poses: dict[str, tuple[float, float, float]]) -> None:
        self._pose_provider = None
        self._reference_pose = poses

    def set_reference_pose_provider(self, provider: Callable[[dict], None]) -> None:
        """Have ``provider(poses)`` add the reference poses (``poses``: the reference-pose dict)
        when :attr:`reference_pose` is first read, instead of computing them now."""
        self._pose_provider = provider

    # ------------------------------------------------------------------ building
    def add_body(
        self,
        name: str,
        *,
        mass: float,
        inertia: float,
        points: Mapping[str, tuple[float, float]] | None = None,
        pose: tuple[float, float, float] | None = None,
    ) -> Body:
        """Add a body (mass kg, inertia about the CoM kg·m², named local points in m).

        ``pose = (x, y, angle)`` is an optional reference configuration (m, m, rad) used as the
        starting guess of position analysis.
        """
        if name in self._body_index or name == GROUND_NAME:
            raise ModelError(f"model {self.name!r}: body name {name!r} is already used")
        if points is not None and not isinstance(points, Mapping):
            raise ModelError(f"body {name!r}: points must be a mapping name -> (xi, eta), got "
                             f"{type(points).__name__}")
        # (everything checked before the body is added: a failed call leaves the model as it
        # was)
        body = Body(name=name, mass=mass, inertia=inertia, points=dict(points or {}))
        xya = None if pose is None else as_numbers(pose, 3, f"body {name!r}: pose (x, y, angle)")
        if xya is not None:
            _warn_if_degrees(xya[2], f"body {name!r}: its pose angle")
        self._body_index[name] = len(self.bodies)
        self.bodies.append(body)
        if xya is not None:
            self.reference_pose[name] = xya
        self._pattern = None
        return body

    def _check_name(self, name: str) -> None:
        if any(c.name == name for c in self.constraints):
            raise ModelError(f"model {self.name!r}: constraint name {name!r} is already used")

    def _local(
        self, body: str, point: str | tuple[float, float], where: str
    ) -> tuple[float, float]:
        b = self.body(body, where=where)
        if isinstance(point, str):
            try:
                return b.point(point)
            except ModelError as exc:
                raise ModelError(f"{where}: {exc}") from None
        return as_numbers(point, 2, f"{where}: point (xi, eta in m)")

    def add_revolute(
        self,
        name: str,
        *,
        body_i: str,
        point_i: str | tuple[float, float],
        body_j: str | None = None,
        point_j: str | tuple[float, float] | None = None,
        ground: tuple[float, float] | None = None,
    ) -> Revolute:
        """Revolute joint between ``body_i`` and ``body_j`` (or the ground at ``ground``)."""
        self._check_name(name)
        where = f"joint {name!r}"
        li = self._local(body_i, point_i, where)
        if body_j is None or body_j == GROUND_NAME:
            if ground is None:
                raise ModelError(f"{where}: give body_j or a ground point")
            c = Revolute(
                name,
                body_i=self.index(body_i, where=where),
                local_i=li,
                ground=as_numbers(ground, 2, f"{where}: ground (x, y in m)"),
            )
        else:
            if ground is not None:
                raise ModelError(f"{where}: give body_j (and point_j) or a ground point, not "
                                 f"both (body_j = {body_j!r}, ground = {ground!r})")
            if point_j is None:
                raise ModelError(f"{where}: point_j is missing")
            if body_j == body_i:
                raise ModelError(
                    f"{where}: a joint needs two different bodies, got {body_i!r} twice"
                )
            c = Revolute(
                name,
                body_i=self.index(body_i, where=where),
                local_i=li,
                body_j=self.index(body_j, where=where),
                local_j=self._local(body_j, point_j, where),
            )
        self._joints.append(c)
        self._pattern = None
        return c

    def add_point_on_line(
        self,
        name: str,
        *,
        body: str,
        point: str | tuple[float, float],
        origin: tuple[float, float] = (0.0, 0.0),
        direction: tuple[float, float] = (1.0, 0.0),
    ) -> PointOnLine:
        """A body point sliding on a fixed line (prismatic guide to ground)."""
        self._check_name(name)
        where = f"joint {name!r}"
        direction = as_numbers(direction, 2, f"{where}: direction")
        if not np.hypot(*direction) > 1e-12:
            raise ModelError(f"{where}: direction must not be zero (got {direction})")
        c = PointOnLine(
            name,
            body=self.index(body, where=where),
            local=self._local(body, point, where),
            origin=as_numbers(origin, 2, f"{where}: origin (x, y in m)"),
            direction=direction,
        )
        self._joints.append(c)
        self._pattern = None
        return c

    def add_absolute_angle_driver(
        self, name: str, *, body: str, angle: object, offset: float = 0.0
    ) -> AngleDriver:
        """Drive the absolute angle of ``body``'s axis u (rad, CCW from +x) to ``angle(t)``
        + ``offset``.

        ``angle`` is a number, a :class:`~fccf.engine.functions.TimeFunction`, ``(time, values)``
        samples or a model-file mapping (see :func:`~fccf.engine.functions.as_time_function`). The
        multiplier is the moment (N·m) the driver applies to the body, with sign −λ.
        """
        self._check_name(name)
        where = f"driver {name!r}"
        c = AngleDriver(
            name,
            body_i=GROUND,
            body_j=self.index(body, where=where),
            angle=as_time_function(angle, where=where, shape=()),
            offset=as_numbers(offset, 1, f"{where}: offset (rad)")[0],
        )
        _warn_if_angle_in_degrees(c, where)
        self._drivers.append(c)
        self._pattern = None
        return c

    def add_relative_angle_driver(
        self, name: str, *, body_i: str, body_j: str, angle: object, offset: float = 0.0
    ) -> AngleDriver:
        """Drive the angle from ``body_i``'s u to ``body_j``'s u (rad) to ``angle(t) + offset``.

        The driver moment on ``body_j`` is −λ (N·m, CCW positive) and +λ on ``body_i``.
        """
        self._check_name(name)
        where = f"driver {name!r}"
        if body_i == body_j:
            raise ModelError(f"{where}: needs two different bodies, got {body_i!r} twice")
        c = AngleDriver(
            name,
            body_i=self.index(body_i, where=where),
            body_j=self.index(body_j, where=where),
            angle=as_time_function(angle, where=where, shape=()),
            offset=as_numbers(offset, 1, f"{where}: offset (rad)")[0],
        )
        _warn_if_angle_in_degrees(c, where)
        self._drivers.append(c)
        self._pattern = None
        return c

    def add_point_driver(
        self, name: str, *, body: str, point: str | tuple[float, float], trajectory: object
    ) -> PointDriver:
        """Drive a body point along ``trajectory`` (m): a constant pair fixes the point."""
        self._check_name(name)
        where = f"driver {name!r}"
        traj = as_time_function(trajectory, where=where, shape=(2,))
        c = PointDriver(
            name,
            body=self.index(body, where=where),
            local=self._local(body, point, where),
            trajectory=traj,
        )
        self._drivers.append(c)
        self._pattern = None
        return c

    def add_fixed_point(
        self,
        name: str,
        *,
        body: str,
        point: str | tuple[float, float],
        position: tuple[float, float],
    ) -> PointDriver:
        """Fix a body point at a global position (m): a scleronomic joint (counts against DOF)."""
        c = self.add_point_driver(
            name,
            body=body,
            point=point,
            trajectory=Constant(as_numbers(position, 2,
                                           f"driver {name!r}: position (x, y in m)")),
        )
        self._drivers.remove(c)
        c.rheonomic = False
        self._joints.append(c)
        self._pattern = None
        return c

    def add_fixed_direction(self, name: str, *, body: str, angle: float) -> AngleDriver:
        """Fix the absolute direction of a body's axis at ``angle`` (rad): a scleronomic joint."""
        c = self.add_absolute_angle_driver(name, body=body, angle=Constant(float(angle)))
        self._drivers.remove(c)
        c.rheonomic = False
        self._joints.append(c)
        self._pattern = None
        return c

    def set_driver_function(self, name: str, function: object) -> None:
        """Replace the prescribed function of time of driver ``name`` (angle in rad for angle
        drivers, a 2-vector trajectory in m for point drivers); accepts what the ``add_*``
        methods accept (number, TimeFunction, ``(time, values)``, model-file mapping)."""
        for c in self._drivers:
            if c.name == name:  # (the checks of the add_* methods: the shape, degrees)
                where = f"driver {name!r}"
                point = isinstance(c, PointDriver)
                f = as_time_function(function, where=where, shape=(2,) if point else ())
                if point:
                    c.trajectory = f
                else:
                    c.angle = f
                    _warn_if_angle_in_degrees(c, where, stacklevel=3)
                self._pattern = None
                return
        known = ", ".join(c.name for c in self._drivers) or "none"
        raise ModelError(f"model {self.name!r}: no driver named {name!r} (drivers: {known})")

    def remove_constraint(self, name: str) -> Constraint:
        """Remove a joint or driver by name (e.g. to turn a driven model into a free one)."""
        for lst in (self._joints, self._drivers):
            for k, c in enumerate(lst):
                if c.name == name:
                    self._pattern = None
                    return lst.pop(k)
        raise ModelError(f"model {self.name!r}: no joint or driver named {name!r}")

    # ------------------------------------------------------------------ queries
    def index(self, name: str, *, where: str = "") -> int:
        """Index of the body called ``name``; a clear error lists the known bodies."""
        try:
            return self._body_index[name]
        except (KeyError, TypeError):  # (TypeError: not a name, e.g. a list)
            known = ", ".join(self._body_index) or "none"
            pre = f"{where}: " if where else ""
            raise ModelError(
                f"{pre}unknown body {name!r} in model {self.name!r} (bodies: {known})"
            ) from None

    def body(self, name: str, *, where: str = "") -> Body:
        """The :class:`~fccf.engine.body.Body` called ``name``."""
        return self.bodies[self.index(name, where=where)]

    def q_slice(self, name: str) -> slice:
        """Columns of body ``name`` in ``q``."""
        i = self.index(name)
        return slice(4 * i, 4 * i + 4)

    @property
    def n_bodies(self) -> int:
        """Number of bodies."""
        return len(self.bodies)

    @property
    def n_q(self) -> int:
        """Number of coordinates, 4 per body."""
        return 4 * len(self.bodies)

    def _constraint_state(self) -> tuple:
        """What Φ(q, t) and Φ_q are made of, by identity: each constraint object with its
        driver's function of time and angle offset (None for the others). A kinematics result
        keeps it; inverse dynamics reuses that result's factor and residual only when the
        model's state is the same (:func:`same_constraint_state`)."""
        return tuple((c, getattr(c, "angle", None), getattr(c, "trajectory", None),
                      getattr(c, "offset", None)) for c in self.constraints)

    @property
    def constraints(self) -> list[Constraint]:
        """All constraints in equation order: unit vectors, joints, drivers."""
        units = getattr(self, "_units", None)
        if units is None or len(units) != len(self.bodies):  # built when bodies are added
            units = self._units = [UnitVector(f"{b.name}.unit", body=i)
                                   for i, b in enumerate(self.bodies)]
        return [*units, *self._joints, *self._drivers]

    @property
    def joints(self) -> list[Constraint]:
        """Scleronomic joint constraints (revolute, point-on-line), in order."""
        return list(self._joints)

    @property
    def drivers(self) -> list[Constraint]:
        """Driver constraints, in order."""
        return list(self._drivers)

    def constraint(self, name: str) -> Constraint:
        """The constraint called ``name``."""
        for c in self.constraints:
            if c.name == name:
                return c
        raise ModelError(f"model {self.name!r}: no constraint named {name!r}")

    @property
    def n_c(self) -> int:
        """Number of constraint equations."""
        return sum(c.n_eq for c in self.constraints)

    @property
    def dof(self) -> int:
        """Degrees of freedom without drivers: n_q − (unit vectors + joint equations)."""
        return self.n_q - self.n_bodies - sum(c.n_eq for c in self._joints)

    def multiplier_slices(self) -> dict[str, slice]:
        """Constraint name -> slice of its equations (and multipliers)."""
        out, k = {}, 0
        for c in self.constraints:
            out[c.name] = slice(k, k + c.n_eq)
            k += c.n_eq
        return out

    def multiplier_names(self) -> list[str]:
        """One name per constraint equation (and multiplier): the constraint's name, with
        ``[k]`` appended for the rows of a multi-equation constraint."""
        names: list[str] = []
        for c in self.constraints:
            names.extend([c.name] if c.n_eq == 1 else [f"{c.name}[{k}]" for k in range(c.n_eq)])
        return names

    def equation_owner(self, row: int) -> tuple[Constraint, int]:
        """The constraint that owns equation ``row`` and the row within it."""
        k = 0
        for c in self.constraints:
            if row < k + c.n_eq:
                return c, row - k
            k += c.n_eq
        raise IndexError(row)

    def mass_diagonal(self) -> np.ndarray:
        """Diagonal of the constant mass matrix, ``(n_q,)``."""
        return np.concatenate([[b.mass, b.mass, b.inertia, b.inertia] for b in self.bodies])

    def mass_matrix(self) -> sp.dia_matrix:
        """The constant mass matrix ``diag(m, m, J, J, …)`` as a sparse matrix ``(n_q, n_q)``."""
        return sp.diags(self.mass_diagonal())

    def point_matrix(self, body: str, point: str | tuple[float, float]) -> np.ndarray:
        """``C_P`` (2×4) of a body point."""
        xi, eta = self._local(body, point, f"body {body!r}")
        return np.array([[1.0, 0.0, xi, -eta], [0.0, 1.0, eta, xi]])

    def point_position(
        self, q: np.ndarray, body: str, point: str | tuple[float, float]
    ) -> np.ndarray:
        """Global position (m) of a body point, ``(n_frames, 2)``."""
        q = np.atleast_2d(q)
        xi, eta = self._local(body, point, f"body {body!r}")
        s = self.q_slice(body)
        qb = q[:, s]
        u = qb[:, 2:4]
        return qb[:, 0:2] + xi * u + eta * perp(u)

    def point_velocity(
        self, qd: np.ndarray, body: str, point: str | tuple[float, float]
    ) -> np.ndarray:
        """Global velocity (m/s) of a body point, ``(n_frames, 2)`` (C_P q̇)."""
        return self.point_position(qd, body, point)

    def body_angle(self, q: np.ndarray, body: str) -> np.ndarray:
        """Absolute angle (rad) of the body axis u, ``(n_frames,)``."""
        q = np.atleast_2d(q)
        s = self.q_slice(body)
        return np.arctan2(q[:, s.start + 3], q[:, s.start + 2])

    def q_from_poses(
        self, poses: Mapping[str, tuple[float, float, float]] | None = None
    ) -> np.ndarray:
        """Coordinates ``(n_q,)`` from body poses ``name -> (x, y, angle)``; missing bodies take
        the reference pose (or the origin with angle 0)."""
        poses = {**self.reference_pose, **(poses or {})}
        q = np.zeros(self.n_q)
        for i, b in enumerate(self.bodies):
            x, y, a = poses.get(b.name, (0.0, 0.0, 0.0))
            q[4 * i : 4 * i + 4] = [x, y, np.cos(a), np.sin(a)]
        unknown = set(poses) - set(self._body_index)
        if unknown:
            raise ModelError(f"model {self.name!r}: poses for unknown bodies {sorted(unknown)}")
        return q

    # ------------------------------------------------------------------ assembly
    def _assembly(self) -> _Assembly:
        """The grouped evaluator of Φ, Φ_q, Φ_t and γ (built with the Jacobian pattern)."""
        sig = (len(self.bodies), len(self._joints), len(self._drivers))
        asm = getattr(self, "_asm", None)
        if self._pattern is None or asm is None or asm.signature != sig:
            asm = _Assembly(self.constraints, self.n_q, sig)
            self._asm = asm
            self._pattern = (asm.rows, asm.cols)
        return asm

    def _ensure_pattern(self) -> tuple[np.ndarray, np.ndarray]:
        self._assembly()
        return self._pattern

    @staticmethod
    def _frames(q: np.ndarray, t: np.ndarray | float | None) -> tuple[np.ndarray, np.ndarray]:
        q = np.atleast_2d(np.asarray(q, dtype=float))
        if t is None:
            t = np.zeros(q.shape[0])
        t = np.atleast_1d(np.asarray(t, dtype=float))
        if t.shape[0] == 1 and q.shape[0] > 1:
            t = np.repeat(t, q.shape[0])
        if t.shape[0] != q.shape[0]:
            raise ModelError(f"{q.shape[0]} configurations but {t.shape[0]} times")
        return q, t

    def _check_q(self, q: np.ndarray, label: str = "q") -> None:
        if q.ndim != 2 or q.shape[1] != self.n_q:
            raise ModelError(
                f"model {self.name!r} has {self.n_q} coordinates, got {label} with "
                f"{q.shape[-1]} columns"
            )

    def phi(self, q: np.ndarray, t: np.ndarray | float | None = None) -> np.ndarray:
        """Constraint equations Φ(q, t), ``(n_frames, n_c)``."""
        q, t = self._frames(q, t)
        self._check_q(q)
        asm = self._assembly()
        return asm.phi(q, asm.times(t))

    def jacobian(self, q: np.ndarray, t: np.ndarray | float | None = None) -> Jacobian:
        """Φ_q with its fixed sparsity pattern, values for every frame."""
        q, t = self._frames(q, t)
        self._check_q(q)
        asm = self._assembly()
        return asm.jacobian(q, asm.times(t))

    def phi_t(self, q: np.ndarray, t: np.ndarray | float | None = None) -> np.ndarray:
        """∂Φ/∂t, ``(n_frames, n_c)``."""
        q, t = self._frames(q, t)
        self._check_q(q)
        asm = self._assembly()
        return asm.phi_t(q, asm.times(t))

    def gamma(
        self, q: np.ndarray, qd: np.ndarray, t: np.ndarray | float | None = None
    ) -> np.ndarray:
        """Acceleration right-hand side γ(q, q̇, t), ``(n_frames, n_c)``."""
        q, t = self._frames(q, t)
        qd = np.atleast_2d(np.asarray(qd, dtype=float))
        self._check_q(q)
        self._check_q(qd, "qd")
        asm = self._assembly()
        return asm.gamma(q, qd, asm.times(t))

    def describe(self) -> str:
        """A short multi-line description: bodies, constraints, counts."""
        lines = [
            f"model {self.name!r}: {self.n_bodies} bodies, n_q = {self.n_q}, "
            f"{self.n_c} constraint equations, {self.dof} DOF, {len(self._drivers)} drivers"
        ]
        for b in self.bodies:
            lines.append(f"  body {b.name}: m = {b.mass:g} kg, J = {b.inertia:g} kg m^2")
        for c in self._joints + self._drivers:
            lines.append(f"  {c.kind} {c.name}")
        return "\n".join(lines)

    def bodies_of(self, names: Iterable[str]) -> list[int]:
        """Indices of several bodies."""
        return [self.index(n) for n in names]


# ---------------------------------------------------------------------- grouped assembly
# Φ, Φ_q, Φ_t and γ of all constraints of one class are evaluated together, in one set of numpy
# operations over (frames, constraints), and scattered into preallocated arrays at offsets fixed
# when the pattern is built. The equation order, the Jacobian pattern and its value order are
# those of the per-constraint methods (which stay the reference: tests/test_assembly.py checks
# that both agree); the formulas below are theirs, applied to arrays with a constraint axis.
# Constraints of other classes (including subclasses) go through their own methods.

_TWO = np.arange(2)
_FOUR = np.arange(4)


def _gather_points(
    q: np.ndarray, cols: np.ndarray, xi: np.ndarray, eta: np.ndarray
) -> np.ndarray:
    """Global positions ``(n_frames, m, 2)`` of m body points: ``cols: (m, 4)`` the columns of
    each point's body, ``xi, eta: (m, 1)`` its local coordinates (as ``constraints._point``)."""
    qb = q[:, cols]
    u = qb[..., 2:4]
    return qb[..., 0:2] + xi * u + eta * perp(u)


def same_constraint_state(a: tuple | None, b: tuple) -> bool:
    """Two :meth:`Model._constraint_state` values are of the same constraints (the same
    objects, functions of time and offsets)."""
    return a is not None and len(a) == len(b) and all(
        x[0] is y[0] and x[1] is y[1] and x[2] is y[2] and x[3] == y[3]
        for x, y in zip(a, b, strict=True))


def _spline_group_key(f: SampledTrajectory) -> tuple | None:
    """Key under which sampled trajectories can be evaluated as one spline (same samples times,
    knots, degree and extrapolation; the coefficients are stacked), or None."""
    sp1, d1, d2 = getattr(f, "_spline", None), getattr(f, "_d1", None), getattr(f, "_d2", None)
    if not all(isinstance(s, Spline) for s in (sp1, d1, d2)):
        return None
    return (
        f.time.tobytes(),
        tuple(f.sample_shape),
        tuple((s.k, s.t.tobytes(), s.c.shape) for s in (sp1, d1, d2)),
    )


class _FunctionPlan:
    """Evaluates the driver functions ``fns`` (each of sample shape ``shape``) of one group of
    constraints together: ``evaluate(t, order) -> (n_frames, len(fns)) + shape``. Sampled
    trajectories sharing their sample times are splined as one (the coefficients stacked:
    each column is evaluated exactly as the trajectory's own spline); others one by one."""

    def __init__(self, fns: tuple[TimeFunction, ...], shape: tuple[int, ...]) -> None:
        self.fns = fns
        self.shape = shape
        by_key: dict[tuple, list[int]] = {}
        singles: list[int] = []
        for k, f in enumerate(fns):
            key = _spline_group_key(f) if type(f) is SampledTrajectory else None
            if key is None or tuple(f.sample_shape) != shape:
                singles.append(k)
            else:
                by_key.setdefault(key, []).append(k)
        self.groups: list[tuple[np.ndarray, SampledTrajectory, tuple[Spline, ...]]] = []
        for pos in by_key.values():
            if len(pos) == 1:
                singles.append(pos[0])
                continue
            members = [fns[k] for k in pos]
            splines = tuple(
                Spline(s0.t, np.stack([getattr(f, attr).c for f in members], axis=1), s0.k)
                for attr in ("_spline", "_d1", "_d2")
                for s0 in (getattr(members[0], attr),)
            )
            self.groups.append((np.array(pos), members[0], splines))
        # columns of one batch of functions (BatchColumn): one call for all of them
        batches: dict[int, tuple[object, list[int], list[int]]] = {}
        for k in singles:
            f = fns[k]
            if type(f) is BatchColumn and f.sample_shape == shape:
                entry = batches.setdefault(id(f.batch), (f.batch, [], []))
                entry[1].append(k)
                entry[2].append(f.k)
        self.batches = [(b, np.array(pos), np.array(cols)) for b, pos, cols in batches.values()]
        done = {k for _, pos, _ in self.batches for k in pos.tolist()}
        self.singles = sorted(k for k in singles if k not in done)

    def matches(self, fns: tuple[TimeFunction, ...]) -> bool:
        """Whether the plan was made for these very function objects."""
        return len(fns) == len(self.fns) and all(a is b for a, b in zip(fns, self.fns, strict=True))

    def evaluate(self, t: np.ndarray, order: int) -> np.ndarray:
        """Values (order 0) or derivatives (1, 2) of every function at ``t``."""
        n = t.shape[0]
        out = np.empty((n, len(self.fns)) + self.shape)
        if self.groups and n:
            lo, hi = (t[0], t[0]) if n == 1 else (t.min(), t.max())
            for pos, first, splines in self.groups:
                span = first._span
                if lo < span[0] or hi > span[1]:
                    first._check(t)  # raises the trajectory's own error
                out[:, pos] = splines[order](t)
        for batch, pos, cols in self.batches:
            out[:, pos] = batch(t, order)[:, cols]
        for k in self.singles:
            f = self.fns[k]
            val = (f.value, f.first, f.second)[order](t)
            out[:, k] = np.asarray(val, float).reshape((n, *self.shape) if self.shape else -1)
        return out


class _Times:
    """Driver functions of one set of times ``t: (n_frames,)``, evaluated once when first needed
    and shared by Φ, Φ_q, Φ_t and γ: angle targets θ(t) + offset (``angle(0)``), their
    derivatives, cos / sin of the targets, and point trajectories r(t) and their derivatives."""

    __slots__ = ("asm", "t", "_angle", "_trig", "_point")

    def __init__(self, asm: _Assembly, t: np.ndarray) -> None:
        self.asm = asm
        self.t = t
        self._angle: list[np.ndarray | None] = [None, None, None]
        self._trig: tuple[np.ndarray, np.ndarray] | None = None
        self._point: list[np.ndarray | None] = [None, None, None]

    def angle(self, order: int) -> np.ndarray:
        """θ(t) + offset (order 0), θ̇, θ̈ of the angle drivers, ``(n_frames, n_angle)``."""
        v = self._angle[order]
        if v is None:
            v = self._angle[order] = self.asm._angle_values(self.t, order)
        return v

    def trig(self) -> tuple[np.ndarray, np.ndarray]:
        """cos and sin of the angle targets."""
        if self._trig is None:
            th = self.angle(0)
            self._trig = (np.cos(th), np.sin(th))
        return self._trig

    def point(self, order: int) -> np.ndarray:
        """r(t), ṙ, r̈ of the point drivers, ``(n_frames, n_point, 2)``."""
        v = self._point[order]
        if v is None:
            v = self._point[order] = self.asm._point_values(self.t, order)
        return v

    def take(self, idx: np.ndarray) -> _Times:
        """The same for the frames ``idx`` only (what is already evaluated is reused)."""
        out = _Times(self.asm, self.t[idx])
        out._angle = [None if v is None else v[idx] for v in self._angle]
        out._point = [None if v is None else v[idx] for v in self._point]
        if self._trig is not None:
            out._trig = (self._trig[0][idx], self._trig[1][idx])
        return out


def _cp_values(local: tuple[float, float], sign: float) -> list[float]:
    """The values of ``sign · C_P`` row by row (``constraints._cp_block``), as floats."""
    xi, eta = float(local[0]), float(local[1])
    return [sign * v for v in (1.0, 0.0, xi, -eta, 0.0, 1.0, eta, xi)]


class _Assembly:
    """Grouped evaluation of a model's constraints; built once per pattern (see ``Model``)."""

    def __init__(self, constraints: list[Constraint], n_q: int, signature: tuple) -> None:
        self.signature = signature
        self.n_q = n_q
        q0 = np.zeros((1, n_q))
        q0[:, 2::4] = 1.0
        t0 = np.zeros(1)
        blk_row: list[int] = []  # each Jacobian block's first row, row count, body
        blk_ne: list[int] = []
        blk_body: list[int] = []
        template: list[float] = []  # constant Jacobian values (zero where they vary)
        unit: list[tuple] = []  # body, row, value offset
        rev: list[tuple] = []  # body_i, local_i, body_j, local_j, row
        rev_ground: list[tuple] = []  # body_i, local_i, ground point, row
        ang: list[tuple] = []  # constraint, body_i, body_j, row, value offsets of blocks i, j
        pts: list[tuple] = []  # constraint, body, local, row
        cpl: list[tuple] = []  # coupled joint, row, value offsets of blocks i, j
        self.other: list[tuple[Constraint, int, int, int, int, bool]] = []
        k = v = 0
        for c in constraints:
            typ = type(c)
            grouped = typ in (
                UnitVector, Revolute, PointOnLine, AngleDriver, PointDriver, CoupledJoint
            )
            if grouped:
                # their blocks: one (n_eq, 4) block per body, in the order of ``bodies``
                blocks = [(b, c.n_eq) for b in c.bodies]
            else:
                blocks = [(b, blk.shape[1]) for b, blk in c.jacobian_blocks(q0, t0)]
            starts = []
            for b, ne in blocks:
                blk_row.append(k)
                blk_ne.append(ne)
                blk_body.append(b)
                starts.append(v)
                v += 4 * ne
            nv = v - (starts[0] if starts else v)
            if typ is Revolute:  # constant Φ_q: C_Pi (and −C_Pj)
                template += _cp_values(c.local_i, 1.0)
                if c.body_j != GROUND:
                    template += _cp_values(c.local_j, -1.0)
            elif typ is PointDriver:
                template += _cp_values(c.local, 1.0)
            elif typ is PointOnLine:
                blk = c.jacobian_blocks(q0, t0)
                template += np.concatenate([b[0].ravel() for _, b in blk]).tolist()
            else:
                template += [0.0] * nv
            if typ is UnitVector:
                unit.append((c.body, k, starts[0]))
            elif typ is Revolute and c.body_j == GROUND:
                rev_ground.append((c.body_i, c.local_i, c.ground, k))
            elif typ is Revolute:
                rev.append((c.body_i, c.local_i, c.body_j, c.local_j, k))
            elif typ is AngleDriver:
                vi = starts[0] if c.body_i != GROUND else -1
                ang.append((c, c.body_i, c.body_j, k, vi, starts[-1]))
            elif typ is PointDriver:
                pts.append((c, c.body, c.local, k))
            elif typ is CoupledJoint:
                cpl.append((c, k, starts[0], starts[1]))
            else:  # PointOnLine (constant Φ_q, Φ_t = γ = 0) or another class
                self.other.append((c, k, k + c.n_eq, v - nv, v, not grouped))
            k += c.n_eq
        self.n_c = k
        self.nnz = v
        # the blocks' (row, column) entries, row-major within each block (rows k..k+ne-1 by the
        # body's 4 columns), all blocks at once
        ne_b = np.array(blk_ne, dtype=int)
        first = np.repeat(np.cumsum(ne_b) - ne_b, ne_b)  # each block row's block start
        row_of = np.repeat(np.array(blk_row, dtype=int), ne_b) + np.arange(first.size) - first
        self.rows = np.repeat(row_of, 4)
        self.cols = (4 * np.repeat(np.array(blk_body, dtype=int), ne_b)[:, None]
                     + _FOUR).ravel()
        self.template = np.array(template, dtype=float)
        self.unique = np.unique(self.rows * max(n_q, 1) + self.cols).size == self.rows.size

        # unit vectors
        self.n_unit = len(unit)
        if unit:
            b, r, vo = map(np.array, zip(*unit, strict=True))
            self.u_cols = 4 * b[:, None] + 2 + _TWO
            self.u_rows = r
            self.u_vals = vo[:, None] + 2 + _TWO
        # body points of Φ, gathered at once: revolutes' points i, their points j, ground
        # revolutes' points, point drivers' points (in this order: slices below)
        self.n_rev, self.n_rev_ground, self.n_pt = len(rev), len(rev_ground), len(pts)
        pt_body = [e[0] for e in rev] + [e[2] for e in rev] + [e[0] for e in rev_ground]
        pt_local = [e[1] for e in rev] + [e[3] for e in rev] + [e[1] for e in rev_ground]
        pt_body += [e[1] for e in pts]
        pt_local += [e[2] for e in pts]
        self.n_points = len(pt_body)
        if pt_body:
            loc = np.array(pt_local, dtype=float).reshape(-1, 2)
            self.pt_cols = 4 * np.array(pt_body, dtype=int)[:, None] + _FOUR
            self.pt_xi, self.pt_eta = loc[:, 0:1], loc[:, 1:2]
        a, b = self.n_rev, 2 * self.n_rev + self.n_rev_ground
        self.sl_ri, self.sl_rj = slice(0, a), slice(a, 2 * a)
        self.sl_g, self.sl_p = slice(2 * a, b), slice(b, None)
        self.r_rows = np.array([e[4] for e in rev], dtype=int)[:, None] + _TWO
        self.g_rows = np.array([e[3] for e in rev_ground], dtype=int)[:, None] + _TWO
        self.g_pt = np.array([e[2] for e in rev_ground], dtype=float).reshape(-1, 2)
        self.p_rows = np.array([e[3] for e in pts], dtype=int)[:, None] + _TWO
        self.pt_cons = [e[0] for e in pts]
        self._pplan: _FunctionPlan | None = None
        # angle drivers
        self.ang_cons = [e[0] for e in ang]
        self.n_ang = len(ang)
        self._aplan: _FunctionPlan | None = None
        if ang:
            bi, bj, r, vi, vj = (np.array([e[m] for e in ang], dtype=int) for m in range(1, 6))
            self.a_abs = np.nonzero(bi == GROUND)[0]
            self.a_rel = np.nonzero(bi != GROUND)[0]
            self.a_ci = 4 * np.maximum(bi, 0)[:, None] + 2 + _TWO  # ground: any body, replaced
            self.a_cj = 4 * bj[:, None] + 2 + _TWO
            self.a_rows = r
            self.a_vj = vj[:, None] + 2 + _TWO
            self.a_vi = vi[self.a_rel][:, None] + 2 + _TWO
        # coupled joints: Φ, Φ_q and γ of all at once; each one's translation functions of its
        # coordinate are evaluated by that joint (they differ from joint to joint)
        self.cpl_cons = [e[0] for e in cpl]
        self.n_cpl = len(cpl)
        self._cpl_last: tuple | None = None  # (q, _coupled(q)) of the last q
        self._w_last: tuple | None = None  # (c, translation functions, {order: w}) of the last c
        if cpl:
            cons = self.cpl_cons
            bi = np.array([c.body_i for c in cons], dtype=int)
            bj = np.array([c.body_j for c in cons], dtype=int)
            self.c_ci, self.c_cj = 4 * bi[:, None] + _FOUR, 4 * bj[:, None] + _FOUR
            self.c_rows = np.array([e[1] for e in cpl], dtype=int)[:, None] + _TWO
            self.c_vi = np.array([e[2] for e in cpl], dtype=int)[:, None] + np.arange(8)
            self.c_vj = np.array([e[3] for e in cpl], dtype=int)[:, None] + np.arange(8)
            self.c_li = np.array([c.local_i for c in cons], dtype=float)
            self.c_lj = np.array([c.local_j for c in cons], dtype=float)
            self.c_off = np.array([c.angle_offset for c in cons], dtype=float)
            self.c_scale = np.array([c.angle_scale for c in cons], dtype=float)
        # constraints whose functions of time are evaluated, in equation order (error reports)
        self.timed = sorted(
            [(a[3], a[0], "angle") for a in ang] + [(p[3], p[0], "point") for p in pts],
            key=lambda e: e[0],
        )

    # ---------------------------------------------------------------- functions of time
    def times(self, t: np.ndarray) -> _Times:
        """Lazily evaluated driver functions at times ``t: (n_frames,)``."""
        return _Times(self, t)

    def _first_failure(self, t: np.ndarray, order: int) -> None:
        """Evaluate the driver functions one by one in equation order, as the per-constraint
        methods do, so that a failure raises the same error as theirs."""
        for _, c, kind in self.timed:
            if kind == "point":
                c._traj(t, order)
            elif order == 0:
                c.target(t)
            else:
                (c.angle.first, c.angle.second)[order - 1](t)

    def _angle_values(self, t: np.ndarray, order: int) -> np.ndarray:
        fns = tuple(c.angle for c in self.ang_cons)
        if self._aplan is None or not self._aplan.matches(fns):
            self._aplan = _FunctionPlan(fns, ())
        try:
            out = self._aplan.evaluate(t, order)
        except Exception:
            self._first_failure(t, order)
            raise
        if order == 0:
            out += np.array([c.offset for c in self.ang_cons], dtype=float)
        return out

    def _point_values(self, t: np.ndarray, order: int) -> np.ndarray:
        fns = tuple(c.trajectory for c in self.pt_cons)
        if self._pplan is None or not self._pplan.matches(fns):
            self._pplan = _FunctionPlan(fns, (2,))
        try:
            return self._pplan.evaluate(t, order)
        except Exception:
            self._first_failure(t, order)
            raise

    # ---------------------------------------------------------------- assembly
    def _angle_vectors(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """u_i (the ground x axis for absolute drivers) and u_j, ``(n_frames, n_angle, 2)``."""
        ui = q[:, self.a_ci]
        if self.a_abs.size:
            ui[:, self.a_abs, 0] = 1.0
            ui[:, self.a_abs, 1] = 0.0
        return ui, q[:, self.a_cj]

    def phi(self, q: np.ndarray, tt: _Times) -> np.ndarray:
        """Φ, ``(n_frames, n_c)``."""
        out = np.empty((q.shape[0], self.n_c))
        if self.n_unit:
            u = q[:, self.u_cols]
            out[:, self.u_rows] = _dot(u, u) - 1.0
        if self.n_points:
            p = _gather_points(q, self.pt_cols, self.pt_xi, self.pt_eta)
            if self.n_rev:
                out[:, self.r_rows] = p[:, self.sl_ri] - p[:, self.sl_rj]
            if self.n_rev_ground:
                out[:, self.g_rows] = p[:, self.sl_g] - self.g_pt
            if self.n_pt:
                out[:, self.p_rows] = p[:, self.sl_p] - tt.point(0)
        if self.n_ang:
            ui, uj = self._angle_vectors(q)
            cos, sin = tt.trig()
            out[:, self.a_rows] = angle_phi(ui, uj, cos, sin)
        if self.n_cpl:
            qi, qj, c = self._coupled(q)
            w = self._translations(c, 0)
            out[:, self.c_rows] = coupled_phi(qi[..., 0:2], qi[..., 2:4], qj[..., 0:2],
                                              qj[..., 2:4], self.c_li, self.c_lj, w)
        for c, r0, r1, _, _, _ in self.other:
            out[:, r0:r1] = c.phi(q, tt.t)
        return out

    def _coupled(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Coordinates of bodies i and j ``(n_frames, n_cpl, 4)`` and the joint coordinates
        ``(n_frames, n_cpl)`` of the coupled joints. Kept for the last ``q`` (Φ, Φ_q and γ of
        one configuration ask for them in turn)."""
        hit = self._cpl_last
        if hit is not None and hit[0].shape == q.shape and np.array_equal(hit[0], q):
            return hit[1]
        qi, qj = q[:, self.c_ci], q[:, self.c_cj]
        out = (qi, qj, coupled_coordinate(qi[..., 2:4], qj[..., 2:4], self.c_off,
                                          self.c_scale))
        self._cpl_last = (q.copy(), out)
        return out

    def _translations(self, c: np.ndarray, order: int) -> np.ndarray:
        """Each coupled joint's translation (or derivative) at its coordinate, ``(n, n_cpl, 2)``;
        kept per order for the last joint coordinates."""
        fns = tuple(con.translation for con in self.cpl_cons)
        hit = self._w_last
        if (hit is None or hit[0].shape != c.shape or any(a is not b for a, b in
                                                            zip(hit[1], fns, strict=True))
                or not np.array_equal(hit[0], c)):
            hit = self._w_last = (c.copy(), fns, {})
        w = hit[2].get(order)
        if w is None:
            w = hit[2][order] = np.stack(
                [con.translations(c[:, k], order) for k, con in enumerate(self.cpl_cons)],
                axis=1)
        return w

    def jacobian_values(self, q: np.ndarray, tt: _Times) -> np.ndarray:
        """Values of Φ_q in pattern order, ``(n_frames, nnz)``."""
        n = q.shape[0]
        vals = np.empty((n, self.nnz))
        vals[:] = self.template
        if self.n_unit:
            vals[:, self.u_vals] = 2.0 * q[:, self.u_cols]
        if self.n_ang:
            ui, uj = self._angle_vectors(q)
            cos, sin = tt.trig()
            di, dj = angle_jacobian(ui, uj, cos, sin)
            vals[:, self.a_vj] = dj
            if self.a_rel.size:
                vals[:, self.a_vi] = di[:, self.a_rel]
        if self.n_cpl:
            qi, qj, c = self._coupled(q)
            bi, bj = coupled_jacobian(qi[..., 2:4], qj[..., 2:4], self.c_li, self.c_lj,
                                      self._translations(c, 0), self._translations(c, 1),
                                      self.c_scale)
            vals[:, self.c_vi] = bi.reshape(n, self.n_cpl, 8)
            vals[:, self.c_vj] = bj.reshape(n, self.n_cpl, 8)
        for c, _, _, v0, v1, own in self.other:
            if own:
                blocks = c.jacobian_blocks(q, tt.t)
                vals[:, v0:v1] = np.concatenate([b.reshape(n, -1) for _, b in blocks], axis=1)
        return vals

    def jacobian(self, q: np.ndarray, tt: _Times) -> Jacobian:
        """Φ_q as a :class:`Jacobian`."""
        return Jacobian(self.rows, self.cols, self.jacobian_values(q, tt), (self.n_c, self.n_q))

    def dense(self, values: np.ndarray) -> np.ndarray:
        """Dense Φ_q ``(n_c, n_q)`` of one frame from its values ``(nnz,)``."""
        a = np.zeros((self.n_c, self.n_q))
        if self.unique:
            a[self.rows, self.cols] = values
        else:
            np.add.at(a, (self.rows, self.cols), values)
        return a

    def phi_t(self, q: np.ndarray, tt: _Times) -> np.ndarray:
        """∂Φ/∂t, ``(n_frames, n_c)`` (zero for the scleronomic classes)."""
        out = np.zeros((q.shape[0], self.n_c))
        if self.n_ang:
            ui, uj = self._angle_vectors(q)
            cos, sin = tt.trig()
            out[:, self.a_rows] = angle_phi_t(ui, uj, cos, sin, tt.angle(1))
        if self.n_pt:
            out[:, self.p_rows] = -tt.point(1)
        for c, r0, r1, _, _, own in self.other:
            if own:
                out[:, r0:r1] = c.phi_t(q, tt.t)
        return out

    def gamma(self, q: np.ndarray, qd: np.ndarray, tt: _Times) -> np.ndarray:
        """γ, ``(n_frames, n_c)`` (zero for the linear, scleronomic classes)."""
        out = np.zeros((q.shape[0], self.n_c))
        if self.n_unit:
            ud = qd[:, self.u_cols]
            out[:, self.u_rows] = -2.0 * _dot(ud, ud)
        if self.n_ang:
            ui, uj = self._angle_vectors(q)
            udi, udj = qd[:, self.a_ci], qd[:, self.a_cj]
            if self.a_abs.size:
                udi[:, self.a_abs] = 0.0
            thd, thdd = tt.angle(1), tt.angle(2)
            cos, sin = tt.trig()
            out[:, self.a_rows] = angle_gamma(ui, uj, udi, udj, cos, sin, thd, thdd)
        if self.n_pt:
            out[:, self.p_rows] = tt.point(2)
        if self.n_cpl:
            qi, qj, c = self._coupled(q)
            qdi, qdj = qd[:, self.c_ci], qd[:, self.c_cj]
            out[:, self.c_rows] = coupled_gamma(
                qi[..., 2:4], qj[..., 2:4], qdi[..., 2:4], qdj[..., 2:4],
                self._translations(c, 1), self._translations(c, 2), self.c_scale,
            )
        for c, r0, r1, _, _, own in self.other:
            if own:
                out[:, r0:r1] = c.gamma(q, qd, tt.t)
        return out
