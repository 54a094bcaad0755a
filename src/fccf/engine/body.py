"""Planar rigid body in fully Cartesian coordinates.

Each body ``i`` has four coordinates ``q_i = [x, y, u_x, u_y]``: the centre of mass ``r = (x, y)``
and a unit vector ``u`` fixed in the body (the body's local ξ axis). With ``u⊥ = (-u_y, u_x)`` a
body-fixed point of local coordinates ``(ξ, η)`` (m, in the body frame centred at the centre of
mass) is

    r_P = r + ξ u + η u⊥ = C_P q_i,        C_P = [[1, 0, ξ, -η],
                                                  [0, 1, η,  ξ]].

``C_P`` is constant, so point velocities and accelerations are ``C_P q̇_i`` and ``C_P q̈_i``.

Because ``u`` is a unit vector, ``u̇ = ω u⊥`` and ``|u̇|² = ω²``; the kinetic energy
``½ m |ṙ|² + ½ J ω²`` is therefore ``½ q̇_iᵀ diag(m, m, J, J) q̇_i`` with ``J`` the moment of
inertia about the centre of mass: the mass matrix is constant and diagonal.

Array conventions: a single configuration is ``q: (4,)``; over frames ``q: (n_frames, 4)``.
Units: m, kg, kg·m², rad.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from fccf.exceptions import ModelError

__all__ = [
    "as_numbers",
    "Body",
    "point_matrix",
    "perp",
    "body_mass_matrix",
    "angle_of",
    "local_coordinates",
    "wrap_angle",
]


def holds_complex(value: object) -> bool:
    """Whether ``value`` holds complex numbers (False for what numpy cannot type: a ragged list
    is refused by the float conversion with its own message)."""
    try:
        return bool(np.iscomplexobj(value))
    except (TypeError, ValueError):
        return False


def as_numbers(value: object, n: int, what: str) -> tuple[float, ...]:
    """``value`` as ``n`` finite floats (a sequence of ``n`` numbers; ``n = 1`` also takes one
    number), for the inputs of a model: a position, a direction, gravity, a pose.

    Raises:
        ModelError: ``what`` must be ``n`` numbers, naming what was given (a string, a bool,
            another length, a NaN or inf: numpy would have broadcast, cut or coerced it).
    """
    items = [value] if n == 1 and not isinstance(value, (list, tuple, np.ndarray)) else value
    want = "a number" if n == 1 else f"{n} numbers"
    try:
        seq = list(items)  # type: ignore[arg-type]
    except TypeError:
        raise ModelError(f"{what} must be {want}, got {value!r}") from None
    if len(seq) != n or any(isinstance(v, (bool, np.bool_, str, bytes)) for v in seq):
        raise ModelError(f"{what} must be {want}, got {value!r}")
    try:
        out = tuple(float(v) for v in seq)
    except (TypeError, ValueError):
        raise ModelError(f"{what} must be {want}, got {value!r}") from None
    if not all(np.isfinite(out)):
        raise ModelError(f"{what} must be finite, got {value!r}")
    return out


def point_matrix(xi: float, eta: float) -> np.ndarray:
    """Return the constant 2×4 matrix ``C_P`` of a point with local coordinates ``(xi, eta)``."""
    return np.array([[1.0, 0.0, xi, -eta], [0.0, 1.0, eta, xi]])


_PERP = np.array([-1.0, 1.0])


def perp(u: np.ndarray) -> np.ndarray:
    """Rotate planar vectors by +90°: ``(u_x, u_y) -> (-u_y, u_x)``; ``u: (..., 2)``."""
    return np.asarray(u, dtype=float)[..., ::-1] * _PERP


def body_mass_matrix(mass: float, inertia: float) -> np.ndarray:
    """Return the constant 4×4 mass matrix ``diag(m, m, J, J)`` of one body.

    Args:
        mass: ``m``, kg.
        inertia: ``J``, kg·m², the moment of inertia about the centre of mass (it multiplies
            the unit-vector coordinates ``u_x, u_y``).
    """
    return np.diag([mass, mass, inertia, inertia]).astype(float)


def angle_of(u: np.ndarray) -> np.ndarray:
    """Absolute angle (rad, CCW from +x) of unit vectors ``u: (..., 2)``."""
    u = np.asarray(u, dtype=float)
    return np.arctan2(u[..., 1], u[..., 0])


def wrap_angle(a: np.ndarray) -> np.ndarray:
    """Angles (rad) wrapped to [−π, π).

    Args:
        a: angles, rad, any shape (the result has the same shape).
    """
    return (np.asarray(a, dtype=float) + np.pi) % (2.0 * np.pi) - np.pi


def local_coordinates(q_body: np.ndarray, r_global: np.ndarray) -> np.ndarray:
    """Local ``(ξ, η)`` of global points ``r_global: (..., 2)`` on a body ``q_body: (..., 4)``."""
    q_body = np.asarray(q_body, dtype=float)
    d = np.asarray(r_global, dtype=float) - q_body[..., 0:2]
    u = q_body[..., 2:4]
    up = perp(u)
    return np.stack([np.sum(d * u, axis=-1), np.sum(d * up, axis=-1)], axis=-1)


@dataclass
class Body:
    """A rigid body: name, mass (kg), moment of inertia about the centre of mass (kg·m²).

    ``points`` maps landmark names to local coordinates ``(ξ, η)`` in metres, relative to the
    centre of mass along the body axis ``u`` and its normal ``u⊥``.
    """

    name: str
    mass: float
    inertia: float
    points: dict[str, tuple[float, float]] = field(default_factory=dict)

    def __post_init__(self) -> None:
        if not isinstance(self.name, str) or not self.name:
            raise ModelError(f"body name must be a non-empty string, got {self.name!r}")
        checked = []
        for label, value in (("mass", self.mass), ("inertia", self.inertia)):
            v = as_numbers(value, 1, f"body {self.name!r}: {label}")[0]
            if v < 0:
                raise ModelError(f"body {self.name!r}: {label} must be finite and >= 0, got {v}")
            checked.append(float(v))  # (the checked number: an array([2.0]) had raised
            # numpy's TypeError here)
        self.mass, self.inertia = checked
        if not isinstance(self.points, dict):
            raise ModelError(f"body {self.name!r}: points must be a mapping name -> (xi, eta), "
                             f"got {type(self.points).__name__}")
        self.points = {k: as_numbers(v, 2, f"body {self.name!r}: point {k!r} (xi, eta in m)")
                       for k, v in self.points.items()}

    def add_point(self, name: str, xi: float, eta: float = 0.0) -> None:
        """Add (or replace) a named body-fixed point at local coordinates ``(xi, eta)`` (m)."""
        self.points[name] = as_numbers((xi, eta), 2, f"body {self.name!r}: point {name!r}")

    def point(self, name: str) -> tuple[float, float]:
        """Local coordinates of a named point; a clear error lists the known points."""
        try:
            return self.points[name]
        except KeyError:
            known = ", ".join(sorted(self.points)) or "none"
            raise ModelError(
                f"body {self.name!r} has no point {name!r} (known points: {known})"
            ) from None

    def point_matrix(self, name: str) -> np.ndarray:
        """``C_P`` of a named point."""
        return point_matrix(*self.point(name))

    def mass_matrix(self) -> np.ndarray:
        """``diag(m, m, J, J)``."""
        return body_mass_matrix(self.mass, self.inertia)
