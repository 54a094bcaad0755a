"""OpenSim planar models in FCCF: ``.osim`` reader, FCCF model, inverse dynamics from IK.

No dependency on the ``opensim`` package: the ``.osim`` XML is read with the standard library.

What is read (:func:`read_osim`, :func:`parse_osim`; OpenSim 4 file format):

* bodies: mass (kg), mass centre (m, body frame), inertia ``Izz`` about the mass centre (kg·m²);
* PhysicalOffsetFrames owned by joints (translation m, orientation: x-y-z body-fixed, rad);
* joints: ``PinJoint``, ``WeldJoint`` (the child is merged into the parent body), ``CustomJoint``
  and ``PlanarJoint`` through their SpatialTransform (rotations about z; translations along x/y of
  the parent frame as functions of coordinates). Functions: ``Constant``, ``LinearFunction``,
  ``SimmSpline``, ``NaturalCubicSpline``, ``PolynomialFunction``, ``MultiplierFunction``;
* coordinates: default value, range, ``locked``, ``clamped``, motion type.

Anything out of the sagittal (x-y) plane — a frame rotated about x or y, a rotation about x or y
driven by a coordinate or a non-zero constant, a coordinate-driven translation along z — raises
:class:`~fccf.exceptions.ModelFileError` naming the file, joint (or frame) and axis. Constant
translations along z (the model's out-of-plane offsets) do not enter planar dynamics and are kept
in the frames for 3-D path lengths.

``planar="project"`` (:func:`read_osim`) reads a 3-D model (e.g. gait2392) as a planar one
instead: coordinates that move a body out of the plane are **held** at their default values
(removed from the model; listed in :attr:`OsimModel.projection`), a coordinate-driven rotation
axis within ``max_axis_tilt_deg`` of z is **folded** onto z (same angle, about z), and the
constant z offsets are kept. What cannot be projected (a frame rotated about x or y, a held
coordinate whose value rotates about x or y, a coordinate moving in and out of the plane) raises
:class:`~fccf.exceptions.ModelFileError` naming the joint; see ``docs/osim.md``, *Projection*.

FCCF representation (:func:`build_fccf_model`): one FCCF body per group of OpenSim bodies welded
together, its ``u`` axis along the group root's OpenSim x axis (so FCCF body angles are OpenSim
body angles about z) and its point at the group's mass centre. Pins become revolutes; a
CustomJoint whose translations are functions of its own rotation coordinate (the knee) becomes a
:class:`~fccf.engine.constraints.CoupledJoint`; a joint to ground with translation coordinates (the
pelvis) is driven by a point driver on the child frame's origin. Every OpenSim coordinate is
prescribed by a driver (angle driver for rotations, the point driver for translations), so the
driver multipliers give the coordinates' generalized forces
(:meth:`OsimFccfModel.generalized_forces`).

Inverse dynamics from an IK ``.mot`` (:func:`inverse_dynamics_from_ik`) with OpenSim's
ExternalLoads and either OpenSim's coordinate processing (``filter="opensim"``; see
:func:`opensim_coordinate_splines`) or the package's (``filter="fccf"``). Arrays are frames first:
``(n_frames,)`` per coordinate, ``q: (n_frames, n_q)``; SI units (rad, m, N, N·m).

Examples:
    A pendulum as an OpenSim model: one body (m = 2 kg, its mass centre l = 0.5 m below the pin,
    no inertia of its own) on a PinJoint to the ground with coordinate ``theta``. Held still at
    θ = 30° (an IK file in degrees), the pin's generalized force balances the weight's moment
    about the pin, m g l sin θ = 2 · 9.81 · 0.5 · 0.5 = 4.905 N·m.

    >>> import numpy as np
    >>> from fccf.bodies.osim import build_fccf_model, inverse_dynamics_from_ik, parse_osim
    >>> from fccf.motion.io import write_sto
    >>> osim = parse_osim('''<OpenSimDocument Version="40000"><Model name="pendulum">
    ...   <gravity>0 -9.81 0</gravity>
    ...   <BodySet><objects><Body name="rod"><mass>2</mass><mass_center>0 -0.5 0</mass_center>
    ...     <inertia>0 0 0 0 0 0</inertia></Body></objects></BodySet>
    ...   <JointSet><objects><PinJoint name="pin">
    ...     <socket_parent_frame>ground_offset</socket_parent_frame>
    ...     <socket_child_frame>rod_offset</socket_child_frame>
    ...     <coordinates><Coordinate name="theta"/></coordinates>
    ...     <frames>
    ...       <PhysicalOffsetFrame name="ground_offset"><socket_parent>/ground</socket_parent>
    ...       </PhysicalOffsetFrame>
    ...       <PhysicalOffsetFrame name="rod_offset"><socket_parent>/bodyset/rod</socket_parent>
    ...       </PhysicalOffsetFrame>
    ...     </frames></PinJoint></objects></JointSet>
    ... </Model></OpenSimDocument>''', source="pendulum.osim")
    >>> osim.coordinate_names(), osim.bodies["rod"].mass
    (['theta'], 2.0)
    >>> fm = build_fccf_model(osim)
    >>> t = np.linspace(0.0, 0.1, 11)                  # s
    >>> ik = write_sto("pendulum_ik.mot", {"time": t, "theta": np.full(11, 30.0)},
    ...                in_degrees=True)
    >>> res = inverse_dynamics_from_ik(fm, ik, lowpass_hz=None, filter="fccf")
    >>> list(res.generalized_forces.columns)
    ['time', 'theta_moment']
    >>> res.generalized_forces["theta_moment"].to_numpy()[:3]   # N·m, one per frame
    array([4.905, 4.905, 4.905])
"""

from __future__ import annotations

import copy
import math
import os
import re
import time as _time
import warnings
import xml.etree.ElementTree as ET
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from itertools import pairwise
from pathlib import Path

import numpy as np
import pandas as pd
from scipy.interpolate import BSpline, make_interp_spline
from scipy.linalg.lapack import dgtsv

from fccf.engine.functions import Analytic, BatchColumn, TimeFunction
from fccf.engine.inverse import InverseDynamicsResult, inverse_dynamics
from fccf.engine.kinematics import analyse_kinematics, solve_accelerations
from fccf.engine.loads import GlobalPointForce, PureMoment
from fccf.engine.model import Model
from fccf.exceptions import DataError, ModelFileError

__all__ = [
    "xml_safe",
    "xml_restored",
    "body_fixed_xyz",
    "merge_defaults",
    "check_ik_columns",
    "check_ik_coordinates",
    "check_lowpass",
    "check_time_range",
    "OsimFunction",
    "ConstantFunction",
    "LinearFunction",
    "SimmSpline",
    "NaturalCubicSpline",
    "PolynomialFunction",
    "MultiplierFunction",
    "OsimBody",
    "OsimFrame",
    "OsimCoordinate",
    "TransformAxis",
    "OsimJoint",
    "OsimModel",
    "OsimProjection",
    "PROJECT_MAX_AXIS_TILT_DEG",
    "PROJECT_MAX_DROPPED_ROTATION_DEG",
    "ComposedFunction",
    "compose",
    "read_osim",
    "parse_osim",
    "parse_function",
    "OsimFccfModel",
    "build_fccf_model",
    "ExternalForceSpec",
    "read_external_loads",
    "opensim_coordinate_splines",
    "OsimInverseDynamics",
    "inverse_dynamics_from_ik",
    "write_inverse_dynamics_sto",
]

_Z_TOL = 1e-12
#: an XML comment (the unrolled form of ``<!--.*?-->``: 4x faster on an .osim)
_COMMENT = re.compile(r"<!--[^-]*(?:-(?!->)[^-]*)*-->")
#: a tag scoped by ``::`` (OpenSim 3's ``<HuntCrossleyForce::ContactParametersSet>``), which
#: OpenSim reads and XML does not: written ``__`` before parsing
_SCOPED_TAG = re.compile(r"<(/?)([A-Za-z_][\w.-]*)::([A-Za-z_][\w.-]*)")


def xml_safe(text: str) -> str:
    """An OpenSim document as XML: ``::`` in tag names (OpenSim 3's
    ``<HuntCrossleyForce::ContactParametersSet>``) written ``__``; :func:`xml_restored` undoes
    it.

    Args:
        text: the document.
    """
    return _SCOPED_TAG.sub(r"<\1\2__\3", text) if "::" in text else text


def xml_restored(text: str, original: str) -> str:
    """``text`` (an :func:`xml_safe` document, edited and written) with the ``::`` of
    ``original``'s scoped tags back.

    Args:
        text: the document to restore.
        original: the document :func:`xml_safe` was given.
    """
    for a, b in {(m.group(2), m.group(3)) for m in _SCOPED_TAG.finditer(original)}:
        text = re.sub(rf"<(/?){re.escape(a)}__{re.escape(b)}\b", rf"<\1{a}::{b}", text)
    return text


def _fromstring(text: str) -> ET.Element:
    """``ET.fromstring`` of an OpenSim document (:func:`xml_safe`)."""
    return ET.fromstring(xml_safe(text))


# ============================================================================ functions
class OsimFunction:
    """A function of one coordinate ``x: (n,)``: ``evaluate(x, order)`` gives the value (order 0)
    or the first / second derivative (orders 1, 2) as ``(n,)``."""

    def evaluate(self, x: np.ndarray, order: int = 0) -> np.ndarray:
        """Value or derivative at ``x``."""
        raise NotImplementedError

    @property
    def is_constant(self) -> bool:
        """Whether the function does not depend on its argument."""
        return False


@dataclass(frozen=True)
class ConstantFunction(OsimFunction):
    """OpenSim ``Constant``."""

    value: float

    def evaluate(self, x: np.ndarray, order: int = 0) -> np.ndarray:
        """The constant (order 0) or zero."""
        x = np.asarray(x, float)
        return np.full(x.shape, self.value if order == 0 else 0.0)

    @property
    def is_constant(self) -> bool:
        """True."""
        return True


@dataclass(frozen=True)
class LinearFunction(OsimFunction):
    """OpenSim ``LinearFunction``: ``slope · x + intercept`` (coefficients ``slope intercept``)."""

    slope: float
    intercept: float

    def evaluate(self, x: np.ndarray, order: int = 0) -> np.ndarray:
        """Value or derivative."""
        x = np.asarray(x, float)
        if order == 0:
            return self.slope * x + self.intercept
        return np.full(x.shape, self.slope if order == 1 else 0.0)


@dataclass(frozen=True)
class PolynomialFunction(OsimFunction):
    """OpenSim ``PolynomialFunction``; coefficients highest power first (as SimTK's)."""

    coefficients: tuple[float, ...]

    def evaluate(self, x: np.ndarray, order: int = 0) -> np.ndarray:
        """Value or derivative."""
        p = np.poly1d(self.coefficients)
        x = np.asarray(x, float)
        return np.polyval(p.deriv(order) if order else p, x) * np.ones_like(x)


@dataclass(frozen=True)
class MultiplierFunction(OsimFunction):
    """OpenSim ``MultiplierFunction``: ``scale · f(x)``."""

    function: OsimFunction
    scale: float

    def evaluate(self, x: np.ndarray, order: int = 0) -> np.ndarray:
        """Value or derivative."""
        return self.scale * self.function.evaluate(x, order)

    @property
    def is_constant(self) -> bool:
        """Whether the inner function is constant."""
        return self.function.is_constant


@dataclass(frozen=True)
class ComposedFunction(OsimFunction):
    """``outer(inner(x))``: a joint's function of a coordinate that a CoordinateCouplerConstraint
    makes a function of another (``inner``: the constraint's, times its ``scale_factor``);
    derivatives by the chain rule."""

    outer: OsimFunction
    inner: OsimFunction

    def evaluate(self, x: np.ndarray, order: int = 0) -> np.ndarray:
        """Value or derivative (chain rule)."""
        x = np.asarray(x, float)
        y = self.inner.evaluate(x, 0)
        if order == 0:
            return self.outer.evaluate(y, 0)
        d1 = self.inner.evaluate(x, 1)
        if order == 1:
            return self.outer.evaluate(y, 1) * d1
        return (self.outer.evaluate(y, 2) * d1 * d1
                + self.outer.evaluate(y, 1) * self.inner.evaluate(x, 2))

    @property
    def is_constant(self) -> bool:
        """Whether either function is constant."""
        return self.outer.is_constant or self.inner.is_constant


def compose(outer: OsimFunction, inner: OsimFunction) -> OsimFunction:
    """``outer ∘ inner``, a :class:`LinearFunction` when both are (the knee's rotation stays
    linear for :class:`~fccf.engine.constraints.CoupledJoint`), else :class:`ComposedFunction`."""
    if type(outer) is LinearFunction and type(inner) is LinearFunction:
        return LinearFunction(outer.slope * inner.slope,
                              outer.slope * inner.intercept + outer.intercept)
    if type(outer) is LinearFunction and outer.slope == 1.0 and outer.intercept == 0.0:
        return inner
    if type(inner) is LinearFunction and inner.slope == 1.0 and inner.intercept == 0.0:
        return outer
    return ComposedFunction(outer, inner)


class _CubicKnots(OsimFunction):
    """A piecewise cubic through knots ``(x, y)``: coefficients ``c (4, n − 1)`` of
    ``c0 d³ + c1 d² + c2 d + c3`` with ``d = x − x_k`` on ``[x_k, x_k+1]`` (the last piece closed),
    evaluated by Horner's rule; extrapolated linearly with the end slopes (value, slope, zero
    curvature beyond the end knots)."""

    def __init__(self, x: Sequence[float], y: Sequence[float], c: np.ndarray) -> None:
        self.x = np.asarray(x, float)
        self.y = np.asarray(y, float)
        self.c = np.asarray(c, float)
        h = self.x[-1] - self.x[-2]
        c0, c1, c2 = self.c[0, -1], self.c[1, -1], self.c[2, -1]
        s_end = float(3.0 * c0 * h * h + 2.0 * c1 * h + c2)
        self._ends = ((self.x[0], self.y[0], float(self.c[2, 0])),
                      (self.x[-1], self.y[-1], s_end))
        #: the last argument's pieces: (x, d, c0, c1, c2, c3, beyond the ends); the value and
        #: derivatives are asked at the same points one after the other
        self._last: tuple | None = None

    def _pieces(self, x: np.ndarray) -> tuple:
        last = self._last
        if last is not None and last[0].shape == x.shape and np.array_equal(last[0], x):
            return last
        k = np.minimum(np.maximum(np.searchsorted(self.x, x, side="right") - 1, 0),
                       self.x.size - 2)
        xa, xb = self._ends[0][0], self._ends[1][0]
        beyond = bool(x.size) and bool(x.min() < xa or x.max() > xb)
        last = self._last = (x.copy(), x - self.x[k], *self.c[:, k], beyond)
        return last

    def evaluate(self, x: np.ndarray, order: int = 0) -> np.ndarray:
        """Value or derivative (linear beyond the end knots)."""
        x = np.asarray(x, float)
        _, d, c0, c1, c2, c3, beyond = self._pieces(x)
        if order == 0:
            out = ((c0 * d + c1) * d + c2) * d + c3
        elif order == 1:
            out = (3.0 * c0 * d + 2.0 * c1) * d + c2
        elif order == 2:
            out = 6.0 * c0 * d + 2.0 * c1
        else:
            out = 6.0 * c0 if order == 3 else np.zeros_like(d)
        (xa, ya, sa), (xb, yb, sb) = self._ends
        if beyond:  # beyond the end knots: linear
            for x0, y0, s0, m in ((xa, ya, sa, x < xa), (xb, yb, sb, x > xb)):
                if m.any():
                    out = np.where(m, (y0 + s0 * (x - x0), s0, 0.0, 0.0)[min(order, 3)], out)
        return out

    def __repr__(self) -> str:
        return f"{type(self).__name__}(x={self.x.tolist()}, y={self.y.tolist()})"


class SimmSpline(_CubicKnots):
    """OpenSim ``SimmSpline``: the cubic interpolating spline of Forsythe, Malcolm & Moler (its
    third derivative at each end equals that of the cubic through the four end knots), linear
    beyond the end knots. Two knots: a straight line; three: third derivatives zero at the ends."""

    def __init__(self, x: Sequence[float], y: Sequence[float]) -> None:
        x = np.asarray(x, float)
        y = np.asarray(y, float)
        n = x.size
        if n == 2:
            s = (y[1] - y[0]) / (x[1] - x[0])
            super().__init__(x, y, np.array([[0.0], [0.0], [s], [y[0]]]))
            return
        if n > 32:
            self._coefficients_arrays(x, y)
            return
        # the few knots of a joint or path function: the same IEEE operations on floats
        xs, ys = x.tolist(), y.tolist()
        h = [b - a for a, b in pairwise(xs)]
        delta = [(b - a) / hk for (a, b), hk in zip(pairwise(ys), h, strict=True)]
        # tridiagonal system for the second derivatives M (as _coefficients_arrays)
        diag = [-1.0] + [2.0 * (a + b) for a, b in pairwise(h)] + [1.0]
        upper = [1.0] + h[1:]
        lower = h[:-1] + [-1.0]
        rhs = [0.0] + [6.0 * (b - a) for a, b in pairwise(delta)] + [0.0]
        if n > 3:
            rhs[0] = h[0] * 6.0 * _divided_difference(xs[:4], ys[:4])
            rhs[-1] = h[-1] * 6.0 * _divided_difference(xs[-4:], ys[-4:])
        m, info = dgtsv(np.array(lower), np.array(diag), np.array(upper), np.array(rhs))[3:]
        if info != 0:
            raise ModelFileError(f"SimmSpline through x={xs}: singular system")
        ms = m.tolist()
        c3 = [(b - a) / (6.0 * hk) for (a, b), hk in zip(pairwise(ms), h, strict=True)]
        c2 = [a / 2.0 for a in ms[:-1]]
        c1 = [d - hk * (2.0 * a + b) / 6.0
              for d, hk, (a, b) in zip(delta, h, pairwise(ms), strict=True)]
        super().__init__(x, y, np.array([c3, c2, c1, ys[:-1]]))

    def _coefficients_arrays(self, x: np.ndarray, y: np.ndarray) -> None:
        n = x.size
        h = np.diff(x)
        delta = np.diff(y) / h
        # tridiagonal system for the second derivatives M: sub-, main and super-diagonal
        lower, diag, upper = np.zeros(n - 1), np.zeros(n), np.zeros(n - 1)
        rhs = np.zeros(n)
        diag[1:-1] = 2.0 * (h[:-1] + h[1:])
        upper[1:] = h[1:]
        lower[:-1] = h[:-1]
        rhs[1:-1] = 6.0 * (delta[1:] - delta[:-1])
        # ends: M1 − M0 = h0 · (third derivative at x0, that of the cubic through the 4 end
        # knots); likewise at the other end
        diag[0], upper[0] = -1.0, 1.0
        diag[-1], lower[-1] = 1.0, -1.0
        if n > 3:
            rhs[0] = h[0] * 6.0 * _divided_difference(x[:4], y[:4])
            rhs[-1] = h[-1] * 6.0 * _divided_difference(x[-4:], y[-4:])
        m, info = dgtsv(lower, diag, upper, rhs)[3:]
        if info != 0:
            raise ModelFileError(f"SimmSpline through x={x.tolist()}: singular system")
        c3 = (m[1:] - m[:-1]) / (6.0 * h)
        c2 = m[:-1] / 2.0
        c1 = delta - h * (2.0 * m[:-1] + m[1:]) / 6.0
        _CubicKnots.__init__(self, x, y, np.vstack([c3, c2, c1, y[:-1]]))


class NaturalCubicSpline(SimmSpline):
    """OpenSim's ``NaturalCubicSpline`` as OpenSim 4 reads it: a :class:`SimmSpline`.

    opensim-core registers ``NaturalCubicSpline`` (and the older ``natCubicSpline``) as a renamed
    type of ``SimmSpline`` (``RegisterTypes_osimCommon``: the old class "wasn't a natural cubic
    spline"), so a ``<NaturalCubicSpline>`` in a ``.osim`` is evaluated with SimmSpline's end
    conditions (third derivatives from the cubics through the four end knots), not with zero
    end curvature. Checked against OpenSim 4.6's own evaluation of such an element (values and
    first and second derivatives, inside and beyond the knots) in ``tests/test_osim.py``."""


def _at_zero(f: OsimFunction) -> float:
    """``f(0)`` as a float (a constant axis of a joint), without arrays for the common types
    (the same IEEE operations as their ``evaluate``)."""
    if type(f) is ConstantFunction:
        return float(f.value)
    if type(f) is LinearFunction:
        return f.slope * 0.0 + f.intercept
    return float(f.evaluate(np.zeros(1), 0)[0])


def _divided_difference(x: Sequence[float], y: Sequence[float]) -> float:
    """The highest divided difference of the points (in floats: the same IEEE operations as
    the table's vectorised columns, each column from the previous one)."""
    xs = [float(v) for v in x]
    d = [float(v) for v in y]
    for k in range(1, len(xs)):
        for i in range(len(xs) - 1, k - 1, -1):  # downwards: d[i - 1] still of column k - 1
            d[i] = (d[i] - d[i - 1]) / (xs[i] - xs[i - k])
    return d[-1]


# ============================================================================ model spec
@dataclass(frozen=True)
class OsimBody:
    """An OpenSim body: ``mass`` kg, ``mass_center (3,)`` m in the body frame, ``inertia (6,)``
    ``[Ixx Iyy Izz Ixy Ixz Iyz]`` kg·m² about the mass centre."""

    name: str
    mass: float
    mass_center: tuple[float, float, float]
    inertia: tuple[float, ...]

    @property
    def izz(self) -> float:
        """Moment of inertia about the z axis through the mass centre (kg·m²)."""
        return float(self.inertia[2])


@dataclass(frozen=True)
class OsimFrame:
    """A PhysicalOffsetFrame on body ``body`` (``"ground"`` for the ground): ``translation (3,)``
    m and ``orientation (3,)`` rad (x-y-z body-fixed; planar models use z only)."""

    name: str
    body: str
    translation: tuple[float, float, float]
    orientation: tuple[float, float, float]


@dataclass(frozen=True)
class OsimCoordinate:
    """An OpenSim coordinate of joint ``joint``; ``motion`` is ``"rotational"`` (rad),
    ``"translational"`` (m) or ``"coupled"`` (OpenSim's motion type: a CustomJoint coordinate
    that no axis uses with a slope-1 LinearFunction; its unit follows from its functions);
    ``range = (min, max)``."""

    name: str
    joint: str
    default_value: float
    range: tuple[float, float]
    locked: bool
    clamped: bool
    motion: str


@dataclass(frozen=True)
class TransformAxis:
    """One axis of a SpatialTransform: ``kind`` ``"rotation"`` or ``"translation"``, the
    coordinate it depends on (None for none), ``axis (3,)`` in the joint's parent frame and the
    function of the coordinate (rad or m)."""

    name: str
    kind: str
    coordinate: str | None
    axis: tuple[float, float, float]
    function: OsimFunction


@dataclass(frozen=True)
class OsimJoint:
    """A joint between ``parent`` and ``child`` frames; ``type`` is the XML tag; ``axes`` the
    planar SpatialTransform (PinJoint: one rotation about z by its coordinate)."""

    name: str
    type: str
    parent: OsimFrame
    child: OsimFrame
    coordinates: tuple[str, ...]
    axes: tuple[TransformAxis, ...]


@dataclass
class OsimModel:
    """A planar OpenSim model as read from its ``.osim`` file."""

    name: str
    source: str
    gravity: tuple[float, float, float]
    bodies: dict[str, OsimBody]
    joints: list[OsimJoint]
    coordinates: dict[str, OsimCoordinate]
    _root: ET.Element | None = field(default=None, repr=False)
    projection: OsimProjection | None = None
    #: dependent coordinate -> ``(independent coordinate, constraint name)`` of the model's
    #: CoordinateCouplerConstraints: the dependent is removed, its joint's functions made
    #: functions of the independent (:func:`compose`)
    coupled: dict[str, tuple[str, str]] = field(default_factory=dict)
    #: dependent coordinate -> ``(s f, its motion type)``: its value as a function of the
    #: independent one, and how an IK file writes it (rotational: in the file's angle unit)
    coupler_functions: dict[str, tuple[OsimFunction, str]] = field(default_factory=dict,
                                                                   repr=False)
    #: the sets read lazily (see :func:`parse_osim`): ``(text, {placeholder tag: fragment})``
    #: the ForceSet element whose objects took the file's ``<defaults>`` (once)
    _defaults_merged: ET.Element | None = field(default=None, repr=False, compare=False)
    _deferred: tuple[str, dict[str, str]] | None = field(default=None, repr=False,
                                                          compare=False)

    @property
    def root(self) -> ET.Element | None:
        """The parsed document (``OpenSimDocument`` or ``Model`` element). The ForceSet and
        MarkerSet (most of an .osim, not needed for kinematics and inverse dynamics) are parsed
        on the first access."""
        if self._deferred is not None:
            self._root = _complete_root(self._root, *self._deferred, self.source)
            self._deferred = None
        return self._root

    def model_set(self, tag: str) -> ET.Element | None:
        """The first ``<tag>`` child of ``<Model>`` (e.g. ``ForceSet``), None if there is none
        or the XML is not available. A deferred set is parsed alone; the others stay deferred
        until :attr:`root` is asked for."""
        if self._deferred is not None:
            text, frags = self._deferred
            mine = {k: v for k, v in frags.items()
                    if v.startswith(f"<{tag}") and v[len(tag) + 1 : len(tag) + 2] in " \t\r\n>"}
            if mine:
                root = _complete_root(self._root, text, mine, self.source)
                rest = {k: v for k, v in frags.items() if k not in mine}
                # the whole document parsed (a set that is not one element), or nothing left
                self._deferred = None if root is not self._root or not rest else (text, rest)
                self._root = root
        root = self._root
        if root is None:
            return None
        model_el = root.find("Model") if root.tag == "OpenSimDocument" else root
        found = None if model_el is None else model_el.find(tag)
        if tag == "ForceSet" and found is not None and found is not self._defaults_merged:
            merge_defaults(found, model_el.find("defaults"))
            self._defaults_merged = found
        return found

    def coordinate_names(self) -> list[str]:
        """Coordinates in file order."""
        return list(self.coordinates)

    def coupling(self, coordinate: str) -> str:
        """What couples a dependent coordinate, for messages: ``coordinate 'tx' is coupled to
        'knee' by constraint 'c_tx'``.

        Args:
            coordinate: a key of :attr:`coupled`.
        """
        ind, con = self.coupled[coordinate]
        return f"coordinate {coordinate!r} is coupled to {ind!r} by constraint {con!r}"


def _floats(text: str | None, n: int | None, where: str) -> tuple[float, ...]:
    try:
        vals = tuple(map(float, (text or "").split()))
    except ValueError:
        raise ModelFileError(f"{where}: not numbers: {text!r}") from None
    if n is not None and len(vals) != n:
        raise ModelFileError(f"{where}: expected {n} numbers, got {len(vals)} ({text!r})")
    return vals


def _child_text(el: ET.Element, tag: str, where: str, default: str | None = None) -> str:
    c = el.find(tag)
    if c is None or c.text is None:
        if default is not None:
            return default
        raise ModelFileError(f"{where}: missing <{tag}>")
    return c.text.strip()


def _bool(text: str) -> bool:
    return text.strip().lower() in ("true", "1", "yes")


def _enforced(el: ET.Element) -> bool:
    """A model constraint is on: not ``isEnforced = false`` (4.x) nor ``isDisabled`` (3.x)."""
    on = el.findtext("isEnforced")
    dis = el.findtext("isDisabled")
    return not (on is not None and not _bool(on)) and not (dis is not None and _bool(dis))


def enabled(el: ET.Element) -> bool:
    """An OpenSim component is on: not ``isDisabled`` (3.x) and not ``appliesForce = false``
    (4.x)."""
    dis = el.findtext("isDisabled")
    applies = el.findtext("appliesForce")
    return not (dis is not None and _bool(dis)) and not (applies is not None
                                                          and not _bool(applies))


def force_set_components(fm: OsimFccfModel) -> list[tuple[str, str]]:
    """``(tag, name)`` of the enabled components of the model's ForceSet that are not muscles
    (a tag ending in ``Muscle``): springs, bushings, the model's own actuators. The package
    models none of them (the inverse dynamics applies no spring; the static optimisation's
    actuators are those of its actuators file): the callers say so. Read once per model (kept
    in ``fm.cache``: the ForceSet's text is parsed on demand)."""
    kept = fm.cache.get("force_set_components")
    if kept is None:
        fs = fm.osim.model_set("ForceSet")
        objects = fs.find("objects") if fs is not None else None
        kept = fm.cache["force_set_components"] = tuple(
            (el.tag, el.get("name", "")) for el in (objects if objects is not None else [])
            if isinstance(el.tag, str) and not el.tag.endswith("Muscle") and enabled(el))
    return list(kept)


_FUNCTION_TAGS = (
    "Constant",
    "LinearFunction",
    "SimmSpline",
    "NaturalCubicSpline",
    "natCubicSpline",
    "PolynomialFunction",
    "MultiplierFunction",
)


def _parse_function(el: ET.Element, where: str) -> OsimFunction:
    tag = el.tag
    if tag == "Constant":
        return ConstantFunction(_floats(_child_text(el, "value", where), 1, where)[0])
    if tag == "LinearFunction":
        c = _floats(_child_text(el, "coefficients", where), 2, where + " coefficients")
        return LinearFunction(c[0], c[1])
    if tag in ("SimmSpline", "NaturalCubicSpline", "natCubicSpline"):
        xs = _floats(_child_text(el, "x", where), None, where + " x")
        ys = _floats(_child_text(el, "y", where), None, where + " y")
        if len(xs) != len(ys) or len(xs) < 2:
            raise ModelFileError(f"{where}: {tag} needs >= 2 knots and as many x as y")
        if any(b - a <= 0 for a, b in pairwise(xs)):  # (np.diff(x) <= 0).any()
            raise ModelFileError(f"{where}: {tag} knots x are not increasing")
        x, y = np.array(xs), np.array(ys)
        return SimmSpline(x, y) if tag == "SimmSpline" else NaturalCubicSpline(x, y)  # = Simm
    if tag == "PolynomialFunction":
        return PolynomialFunction(_floats(_child_text(el, "coefficients", where), None, where))
    if tag == "MultiplierFunction":
        holder = el.find("function")
        inner = [c for c in (holder if holder is not None else el) if c.tag in _FUNCTION_TAGS
                 or c.tag.endswith("Function") or c.tag.endswith("Spline")]
        if not inner:
            raise ModelFileError(f"{where}: MultiplierFunction without a function")
        scale = _floats(_child_text(el, "scale", where, "1"), 1, where + " scale")[0]
        return MultiplierFunction(_parse_function(inner[0], where), scale)
    raise ModelFileError(
        f"{where}: unknown function type {tag!r} (known: {', '.join(_FUNCTION_TAGS)})"
    )


def parse_function(el: ET.Element, where: str) -> OsimFunction:
    """An OpenSim function from its XML element (``Constant``, ``LinearFunction``, ...); an
    unknown type raises :class:`~fccf.exceptions.ModelFileError` prefixed with ``where``.

    Args:
        el: the function's element (its tag is the function type).
        where: prefix of error messages (file and owner of the function).
    """
    return _parse_function(el, where)


def _function_of(el: ET.Element, where: str) -> OsimFunction:
    cands = [c for c in el if c.tag not in ("coordinates", "axis") and not callable(c.tag)]
    if not cands:
        raise ModelFileError(f"{where}: no function")
    return _parse_function(cands[0], where)


def _body_of_path(path: str) -> str:
    p = path.strip().rstrip("/")
    if p in ("ground", "/ground", "../ground", "../../ground"):
        return "ground"
    return p.split("/")[-1]


def _is_z(axis: Sequence[float] | np.ndarray) -> float:
    """+1 / −1 when ``axis`` is along ±z, else 0."""
    x, y, z = (float(v) for v in axis)
    nrm = math.sqrt(x * x + y * y + z * z)
    if nrm == 0:
        return 0.0
    if abs(x / nrm) < 1e-9 and abs(y / nrm) < 1e-9:
        return 1.0 if z > 0 else -1.0
    return 0.0


def read_osim(
    path: str | os.PathLike[str],
    *,
    planar: str = "strict",
    hold: Mapping[str, float] | Sequence[str] | None = None,
    max_axis_tilt_deg: float | None = None,
) -> OsimModel:
    """Read an OpenSim 4 ``.osim`` model; errors name the file, joint, frame and axis.

    ``planar="strict"`` (default): the model must be planar (anything out of the x-y plane is an
    error). ``planar="project"``: a 3-D model is projected on the sagittal plane (see
    :class:`OsimProjection`): ``hold`` names coordinates to hold (at their default values, or at
    the values of a mapping) besides those held by the rule, ``max_axis_tilt_deg`` (default
    :data:`PROJECT_MAX_AXIS_TILT_DEG`) bounds the tilt from z of a rotation axis that is folded
    onto z.

    Args:
        path: the ``.osim`` file (UTF-8).
        planar: ``"strict"`` or ``"project"`` (above).
        hold: coordinates to hold (``planar="project"`` only): names (held at their default
            values) or name -> value (rad or m).
        max_axis_tilt_deg: largest tilt (deg) of a rotation axis from z folded onto z
            (``planar="project"`` only).

    Returns:
        The parsed model.

    Raises:
        ModelFileError: unreadable file, invalid XML, not OpenSim 4, not planar (with
            ``"strict"``), an invalid option.
    """
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except OSError as exc:
        raise ModelFileError(f"{path}: cannot read ({exc.strerror})") from None
    return parse_osim(text, source=str(path), planar=planar, hold=hold,
                      max_axis_tilt_deg=max_axis_tilt_deg)


#: top-level sets of <Model> parsed only when the document is asked for (OsimModel.root)
def merge_defaults(force_set: ET.Element, defaults: ET.Element | None) -> None:
    """Each object of ``force_set`` takes the properties it leaves out from the file's
    ``<defaults>`` entry of its type, as OpenSim reads a file (its default objects: Rajagopal2016's
    Millard muscles take ``min_control`` and ``max_contraction_velocity`` there). Properties the
    object gives are kept; a default's property is copied whole.

    Args:
        force_set: a ``<ForceSet>`` element (its ``objects`` changed in place).
        defaults: the file's ``<defaults>`` element, or None (nothing to do).
    """
    if defaults is None:
        return
    by_tag = {d.tag: d for d in defaults if isinstance(d.tag, str)}
    objects = force_set.find("objects")
    for el in objects if objects is not None else ():
        d = by_tag.get(el.tag) if isinstance(el.tag, str) else None
        if d is None:
            continue
        have = {c.tag for c in el if isinstance(c.tag, str)}
        for c in d:
            if isinstance(c.tag, str) and c.tag not in have:
                el.append(copy.deepcopy(c))


_DEFERRED_SETS = ("ForceSet", "MarkerSet")
_DEFERRED_TAG = "_fccf_deferred_"


def _split_deferred(text: str) -> tuple[str, dict[str, str]] | None:
    """``text`` with each of :data:`_DEFERRED_SETS` (from its first ``<Set`` to the first
    ``</Set>`` after it) replaced by an empty placeholder element, and the spans by placeholder
    tag; None when the document is not plain enough to cut as text (CDATA; a DOCTYPE or a
    namespace before the sets). A cut that is not one element of ``<Model>`` (a set named twice
    or inside a comment) shows when the rest is parsed (:func:`parse_osim` then parses the whole
    text)."""
    if "<![CDATA[" in text:
        return None
    cuts: list[tuple[int, int, str]] = []
    for tag in _DEFERRED_SETS:
        i = text.find(f"<{tag}")
        if i < 0:
            continue
        close = f"</{tag}>"
        j = text.find(close, i)
        if j < 0 or text[i + len(tag) + 1] not in " \t\r\n>":
            return None
        cuts.append((i, j + len(close), tag))
    if not cuts:
        return None
    cuts.sort()
    head = cuts[0][0]  # the text before it holds the start tags of every ancestor of the sets
    if text.find("<!DOCTYPE", 0, head) >= 0 or text.find("xmlns", 0, head) >= 0:
        return None
    parts, frags, at = [], {}, 0
    for k, (i, j, _tag) in enumerate(cuts):
        if i < at:
            return None
        ph = f"{_DEFERRED_TAG}{k}"
        parts += [text[at:i], f"<{ph}/>"]
        frags[ph] = text[i:j]
        at = j
    parts.append(text[at:])
    return "".join(parts), frags


def _complete_root(root: ET.Element, text: str, frags: dict[str, str],
                   source: str) -> ET.Element:
    """Put the deferred sets (``frags``, by placeholder tag) in place of their placeholders;
    a fragment that does not parse: the whole ``text`` parsed for the error's line and column."""
    model_el = root.find("Model") if root.tag == "OpenSimDocument" else root
    try:
        for k, child in enumerate(list(model_el)):  # type: ignore[arg-type]
            if isinstance(child.tag, str) and child.tag in frags:
                el = _fromstring(_COMMENT.sub("", frags[child.tag]))
                el.tail = child.tail
                model_el[k] = el  # type: ignore[index]
    except ET.ParseError:
        try:
            return _fromstring(text)
        except ET.ParseError as exc:
            raise ModelFileError(f"{source}: not valid XML ({exc})") from None
    return root


def parse_osim(
    text: str,
    *,
    source: str = "<string>",
    planar: str = "strict",
    hold: Mapping[str, float] | Sequence[str] | None = None,
    max_axis_tilt_deg: float | None = None,
) -> OsimModel:
    """Parse ``.osim`` XML text (see :func:`read_osim`).

    Args:
        text: the XML document.
        source: name of the document in error messages (and the model name when ``<Model>`` has
            none).
        planar, hold, max_axis_tilt_deg: as :func:`read_osim`.
    """
    proj = _projection_options(source, planar, hold, max_axis_tilt_deg)
    try:
        # comments dropped before parsing (a third of the time of ElementTree's parse of an
        # .osim goes to its Python-level comment factory); "<!--" can only open a comment
        # outside CDATA sections, and "--" cannot occur inside one. A file that does not
        # parse is parsed as it is, for the error's line and column.
        # the ForceSet and MarkerSet are cut out as text and parsed on demand (OsimModel.root):
        # they are 60 % of an .osim and neither the kinematics nor the dynamics read them
        split = _split_deferred(text)
        root = None
        if split is not None:
            try:
                root = _fromstring(_COMMENT.sub("", split[0]))
            except ET.ParseError:
                root = None
            if root is not None:
                m = root.find("Model") if root.tag == "OpenSimDocument" else root
                found = {c.tag for c in (m if m is not None else ()) if isinstance(c.tag, str)}
                # every placeholder a child of <Model>, and no second set left in it
                if (m is None or not set(split[1]) <= found
                        or any(tag in found for tag in _DEFERRED_SETS)):
                    root = None
            deferred = (text, split[1]) if root is not None else None
        if root is None:
            deferred = None
            root = _fromstring(_COMMENT.sub("", text) if "<![CDATA[" not in text else text)
    except ET.ParseError:
        try:
            root = _fromstring(text)
        except ET.ParseError as exc:
            raise ModelFileError(f"{source}: not valid XML ({exc})") from None
    model_el = root.find("Model") if root.tag == "OpenSimDocument" else root
    if model_el is None or model_el.tag != "Model":
        raise ModelFileError(f"{source}: no <Model> element")
    version = root.get("Version")
    if version is not None and version.isdigit() and int(version) < 40000:
        raise ModelFileError(
            f"{source}: OpenSim document version {version}: only the OpenSim 4 format is read "
            "(open and save the model in OpenSim 4)"
        )
    name = model_el.get("name", Path(source).stem)
    g = _floats(_child_text(model_el, "gravity", source, "0 -9.80665 0"), 3, f"{source}: gravity")
    if abs(g[2]) > _Z_TOL:
        raise ModelFileError(f"{source}: gravity {g} has a z component: not planar")
    bodies: dict[str, OsimBody] = {}
    for b in model_el.iterfind("BodySet/objects/Body"):
        bname = b.get("name", "")
        where = f"{source}: body {bname!r}"
        mass = _floats(_child_text(b, "mass", where), 1, where + " mass")[0]
        com = _floats(_child_text(b, "mass_center", where, "0 0 0"), 3, where + " mass_center")
        inertia = _floats(_child_text(b, "inertia", where, "0 0 0 0 0 0"), 6, where + " inertia")
        if mass < 0 or inertia[2] < 0:
            raise ModelFileError(f"{where}: negative mass or inertia")
        bodies[bname] = OsimBody(bname, mass, com, inertia)  # type: ignore[arg-type]
    joints: list[OsimJoint] = []
    coords: dict[str, OsimCoordinate] = {}
    joint_set = model_el.find("JointSet/objects")
    for j in joint_set if joint_set is not None else []:
        if not isinstance(j.tag, str):
            continue
        joints.append(_parse_joint(j, source, bodies, coords, proj))
    constraints = model_el.find("ConstraintSet/objects")
    # (a constraint that is not enforced, isEnforced false in 4.x or isDisabled in 3.x, does
    # nothing in OpenSim either: it is no reason to refuse the model)
    enforced = [c for c in (constraints if constraints is not None else [])
                if isinstance(c.tag, str) and _enforced(c)]
    other = [c for c in enforced if c.tag != "CoordinateCouplerConstraint"]
    if other:
        first = other[0]
        raise ModelFileError(
            f"{source}: constraint {first.get('name')!r} ({first.tag}): model constraints are "
            "not supported (but CoordinateCouplerConstraint)"
        )
    coupled: dict[str, tuple[str, str]] = {}
    functions: dict[str, tuple[OsimFunction, str]] = {}
    for c in enforced:
        joints = _apply_coupler(source, c, joints, coords, coupled, proj, functions)
    if proj is not None:
        _check_projection(source, proj, coords)
    return OsimModel(name, source, g, bodies, joints, coords, root,  # type: ignore[arg-type]
                     projection=proj, coupled=coupled, coupler_functions=functions,
                     _deferred=deferred)


def _apply_coupler(source: str, el: ET.Element, joints: list[OsimJoint],
                   coords: dict[str, OsimCoordinate], coupled: dict[str, tuple[str, str]],
                   proj: OsimProjection | None,
                   functions: dict[str, tuple[OsimFunction, str]]) -> list[OsimJoint]:
    """A CoordinateCouplerConstraint ``q_dep = scale_factor · f(q_indep)`` applied: the joint
    axes driven by the dependent coordinate become functions of the independent one
    (``g(q_dep)`` → ``g(scale · f(q_indep))``, :func:`compose`) and the dependent coordinate is
    removed (``coupled`` records it). One independent coordinate only, neither held by the
    projection nor itself coupled."""
    cname = el.get("name", "")
    where = f"{source}: constraint {cname!r} (CoordinateCouplerConstraint)"
    indep = (el.findtext("independent_coordinate_names") or "").split()
    dep = (el.findtext("dependent_coordinate_name") or "").strip()
    if len(indep) != 1:
        raise ModelFileError(f"{where}: {len(indep)} independent coordinates {indep}: one is "
                             "supported")
    ind = indep[0]
    held = proj.held if proj is not None else {}
    for role, c in (("independent", ind), ("dependent", dep)):
        if c in held:
            raise ModelFileError(f"{where}: its {role} coordinate {c!r} is held by the "
                                 "projection: hold both or neither")
        if c in coupled:
            raise ModelFileError(f"{where}: its {role} coordinate {c!r} is already coupled by "
                                 f"constraint {coupled[c][1]!r}")
        if c not in coords:
            raise ModelFileError(f"{where}: {role} coordinate {c!r} is not a coordinate of the "
                                 "model")
    holder = el.find("coupled_coordinates_function")
    if holder is None:
        raise ModelFileError(f"{where}: no coupled_coordinates_function")
    f = _function_of(holder, where + " coupled_coordinates_function")
    scale = _floats(el.findtext("scale_factor") or "1", 1, where + " scale_factor")[0]
    inner = f if scale == 1.0 else MultiplierFunction(f, scale)
    out = []
    for j in joints:
        if dep not in j.coordinates:
            out.append(j)
            continue
        axes = tuple(TransformAxis(a.name, a.kind, ind, a.axis, compose(a.function, inner))
                     if a.coordinate == dep else a for a in j.axes)
        out.append(OsimJoint(j.name, j.type, j.parent, j.child,
                             tuple(c for c in j.coordinates if c != dep), axes))
    functions[dep] = (inner, coords[dep].motion)
    del coords[dep]
    coupled[dep] = (ind, cname)
    return out


# ============================================================================ projection
PROJECT_MAX_AXIS_TILT_DEG = 20.0
"""Default largest tilt from z (deg) of a coordinate-driven rotation axis that
``planar="project"`` folds onto z (gait2392: the ankle's 11.8° is folded; the mtp's 35.5° and the
subtalar's 97° are held)."""

PROJECT_MAX_DROPPED_ROTATION_DEG = 1.0
#: a rotating coordinate's translation along an axis further out of the plane than the tilt
#: bound keeps its in-plane part if it moves its body out of the plane by at most this (m) over
#: the coordinate's range (RajagopalLaiUhlrich2023's walker knee: its tibia's mediolateral shift)
PROJECT_MAX_DROPPED_TRANSLATION_M = 0.01
"""Largest rotation (deg) about an axis not along z that a held coordinate may make and
``planar="project"`` still drop (set to 0): a default that is nearly 0 (DynamicJumperModel's
pelvis list, −0.03°). A held value that rotates more was chosen: not projectable (hold it at 0).
A constant rotation written in the joint itself is dropped up to ``max_axis_tilt_deg``, the bound
of a folded axis: it tilts the axes below it by as much (leg6dof9musc's pelvis −0.80° about y, its
hip −0.89° about x and −4.27° about y)."""


@dataclass
class OsimProjection:
    """What ``planar="project"`` did to a 3-D model (see ``docs/osim.md``, *Projection*).

    Attributes:
        max_axis_tilt_deg: the folding bound used (deg).
        held: coordinate -> the value it is held at (rad or m; its default unless given in
            ``hold``); these coordinates are removed from the model.
        folded: joint -> ``(coordinate, axis, tilt_deg)``: the rotation axis (in the joint's
            parent frame) that was replaced by ±z and its angle from z (deg).
        requested: the coordinates named in ``hold`` (value or None for the default).
    """

    max_axis_tilt_deg: float
    held: dict[str, float] = field(default_factory=dict)
    folded: dict[str, tuple[str, tuple[float, float, float], float]] = field(default_factory=dict)
    requested: dict[str, float | None] = field(default_factory=dict)
    #: held coordinate -> ``"rotational"`` (it drives a rotation) or ``"translational"``
    held_motion: dict[str, str] = field(default_factory=dict)
    #: held coordinate -> its default value, for those held at 0 instead: their default rotates
    #: the child out of the plane by more than :data:`PROJECT_MAX_DROPPED_ROTATION_DEG`
    #: (DynamicJumperModel's hip adduction, −6°), and 0 leaves it in the plane
    zeroed: dict[str, float] = field(default_factory=dict)
    #: ``"joint.axis"`` -> the constant rotation (deg) about an axis not along z that was dropped
    #: (one written in the joint, at most ``max_axis_tilt_deg``; a held coordinate's, at most
    #: :data:`PROJECT_MAX_DROPPED_ROTATION_DEG`)
    dropped: dict[str, float] = field(default_factory=dict)
    #: the ``"joint.axis"`` of :attr:`dropped` that were functions of a coordinate (their entry:
    #: the largest rotation over its range, deg): rotations out of the plane coupled to a
    #: rotation about z (a walker knee's ab/adduction and tibial rotation with its flexion)
    coupled_dropped: set[str] = field(default_factory=set)
    #: ``"joint.axis"`` -> the tilt (deg) out of the plane of a translation axis of a rotating
    #: coordinate whose in-plane part was kept (at most ``max_axis_tilt_deg``)
    flattened: dict[str, float] = field(default_factory=dict)
    #: ``"joint.axis"`` of :attr:`flattened` -> the largest displacement out of the plane (m)
    #: that keeping the in-plane part drops, over the coordinate's range
    dropped_z_m: dict[str, float] = field(default_factory=dict)


def _largest_over_range(fn: OsimFunction, rng: tuple[float, float], n: int = 401) -> float:
    """The value of largest magnitude of ``fn`` over ``rng`` (sampled at ``n`` points; the
    range clipped to ±2π for an unbounded coordinate), signed."""
    lo, hi = (max(rng[0], -2 * math.pi), min(rng[1], 2 * math.pi))
    v = fn.evaluate(np.linspace(lo, hi, n) if hi > lo else np.array([lo]))
    return float(v[int(np.argmax(np.abs(v)))])


def _projection_options(
    source: str, planar: str, hold: Mapping[str, float] | Sequence[str] | None,
    max_axis_tilt_deg: float | None,
) -> OsimProjection | None:
    if planar not in ("strict", "project"):
        raise ModelFileError(f"{source}: planar must be 'strict' or 'project', got {planar!r}")
    if planar == "strict":
        if hold or max_axis_tilt_deg is not None:
            raise ModelFileError(f"{source}: hold and max_axis_tilt_deg need planar='project'")
        return None
    tilt = PROJECT_MAX_AXIS_TILT_DEG if max_axis_tilt_deg is None else float(max_axis_tilt_deg)
    if not (math.isfinite(tilt) and 0.0 <= tilt < 90.0):
        raise ModelFileError(f"{source}: max_axis_tilt_deg must be in [0, 90), got {tilt!r}")
    if isinstance(hold, Mapping):
        req: dict[str, float | None] = {str(k): float(v) for k, v in hold.items()}
    else:
        req = {str(k): None for k in (hold or ())}
    return OsimProjection(tilt, requested=req)


def _check_projection(source: str, proj: OsimProjection,
                      coords: Mapping[str, OsimCoordinate]) -> None:
    unknown = sorted(set(proj.requested) - set(proj.held) - set(coords))
    if unknown:
        raise ModelFileError(f"{source}: hold names unknown coordinates {unknown}")


def body_fixed_xyz(angles: Sequence[float]) -> np.ndarray:
    """The rotation matrix ``(3, 3)`` of body-fixed X-Y-Z Euler angles: ``Rx Ry Rz``.

    Args:
        angles: (rad) an OpenSim frame's ``orientation``, a wrap object's
            ``xyz_body_rotation``.
    """
    a, b, c = (float(v) for v in angles)
    ca, sa, cb, sb, cc, sc = math.cos(a), math.sin(a), math.cos(b), math.sin(b), math.cos(c), \
        math.sin(c)
    rx = np.array([[1.0, 0.0, 0.0], [0.0, ca, -sa], [0.0, sa, ca]])
    ry = np.array([[cb, 0.0, sb], [0.0, 1.0, 0.0], [-sb, 0.0, cb]])
    rz = np.array([[cc, -sc, 0.0], [sc, cc, 0.0], [0.0, 0.0, 1.0]])
    return rx @ ry @ rz


def _tilt_deg(axis: Sequence[float]) -> float:
    a = np.asarray(axis, float)
    return float(np.degrees(np.arccos(min(1.0, abs(a[2]) / np.linalg.norm(a)))))


def _project_joint(
    where: str, jname: str, axes: list[TransformAxis], cnames: list[str],
    coords: dict[str, OsimCoordinate], proj: OsimProjection,
) -> tuple[list[TransformAxis], list[str]]:
    """Hold or fold the out-of-plane coordinates of one joint (rule in :class:`OsimProjection`).

    Per coordinate: held if named in ``hold``; else, if it rotates about an axis not along z,
    folded when every such axis is within the tilt bound and it rotates about nothing else, held
    when none is within the bound (an error when it also rotates about z: it would move in and
    out of the plane); a coordinate that translates along an axis with a z component is held
    when that is all it does, else an error."""
    held: dict[str, float] = {}
    fold: set[str] = set()
    flatten: set[int] = set()
    for c in cnames:
        its = [a for a in axes if a.coordinate == c]
        if c in proj.requested:
            v = proj.requested[c]
            held[c] = coords[c].default_value if v is None else v
            continue
        rot = [a for a in its if a.kind == "rotation"]
        tr = [a for a in its if a.kind == "translation"]
        off = [a for a in rot if _is_z(a.axis) == 0.0]
        near = [a for a in rot if _tilt_deg(a.axis) <= proj.max_axis_tilt_deg]
        if off and len(rot) > 1 and len(near) == 1:
            # one rotation about (nearly) z, the others functions of the same coordinate about
            # axes out of the plane (a walker knee's ab/adduction and tibial rotation coupled to
            # its flexion): those dropped up to the tilt bound over the coordinate's range
            for a in rot:
                if a is near[0]:
                    continue
                top = _largest_over_range(a.function, coords[c].range)
                _dropped_rotation(proj, jname, a, top, proj.max_axis_tilt_deg,
                                  lambda a=a, t=top, c=c: (
                    f"{where}, axis {a.name!r}: coordinate {c!r} rotates up to {t:g} rad "
                    f"({math.degrees(t):.3g}°) over its range about an axis "
                    f"{_tilt_deg(a.axis):.1f}° from z: not projectable"))
                proj.coupled_dropped.add(f"{jname}.{a.name}")
            if _is_z(near[0].axis) == 0.0:
                fold.add(c)
            off = []
        if off:
            tilts = [_tilt_deg(a.axis) for a in off]
            if all(t <= proj.max_axis_tilt_deg for t in tilts) and len(rot) == 1:
                fold.add(c)
            elif len(off) == len(rot) and not tr:
                held[c] = coords[c].default_value
            else:
                raise ModelFileError(
                    f"{where}: coordinate {c!r} rotates about z and about an axis "
                    f"{tilts[0]:.1f}° from z (or translates too): not projectable (hold it "
                    "explicitly or raise max_axis_tilt_deg)"
                )
        zt = [a for a in tr if abs(a.axis[2]) > _Z_TOL]
        # the largest displacement out of the plane of each (over the coordinate's range)
        out_z = {id(a): abs(a.axis[2] * _largest_over_range(a.function, coords[c].range))
                 for a in zt} if rot and c not in held else {}
        if zt and out_z and all(90.0 - _tilt_deg(a.axis) <= proj.max_axis_tilt_deg
                                or out_z[id(a)] <= PROJECT_MAX_DROPPED_TRANSLATION_M
                                for a in zt):
            # a rotating coordinate's translations along axes tilted out of the plane by at most
            # the bound, or moving it out of the plane by at most PROJECT_MAX_DROPPED_
            # TRANSLATION_M (a walker knee's, in its turned frames): their in-plane part kept
            flatten.update(out_z)
            for a in zt:
                proj.dropped_z_m[f"{jname}.{a.name}"] = out_z[id(a)]
            zt = []
        if zt and c not in held:
            if c in fold or len(zt) != len(its) or any(
                abs(a.axis[0]) > _Z_TOL or abs(a.axis[1]) > _Z_TOL for a in zt
            ):
                raise ModelFileError(
                    f"{where}: coordinate {c!r} translates along an axis with a z component and "
                    "moves in the plane too: not projectable"
                )
            held[c] = coords[c].default_value
    for c in held:  # a default that tilts the child out of the plane: held at 0 instead
        if c in proj.requested and proj.requested[c] is not None:
            continue  # (a value given: kept, and refused below if it tilts)
        off_axes = [a for a in axes if a.coordinate == c and a.kind == "rotation"
                    and _is_z(a.axis) == 0.0]
        tilt = max((abs(float(a.function.evaluate(np.array([held[c]]))[0])) for a in off_axes),
                   default=0.0)
        if math.degrees(tilt) > PROJECT_MAX_DROPPED_ROTATION_DEG and all(
                abs(float(a.function.evaluate(np.zeros(1))[0])) <= _Z_TOL for a in off_axes):
            proj.zeroed[c] = held[c]
            held[c] = 0.0
    out: list[TransformAxis] = []
    for a in axes:
        if a.coordinate in held:
            v = float(a.function.evaluate(np.array([held[a.coordinate]]))[0])
            if a.kind == "rotation" and _is_z(a.axis) == 0.0:
                v = _dropped_rotation(
                    proj, jname, a, v, PROJECT_MAX_DROPPED_ROTATION_DEG, lambda a=a, v=v: (
                        f"{where}, axis {a.name!r}: coordinate {a.coordinate!r} held at "
                        f"{held[a.coordinate]:g} rotates {v:g} rad ({math.degrees(v):.3g}°) "
                        "about an axis not along z: not projectable (hold it at a value "
                        "without rotation)"))
            out.append(TransformAxis(a.name, a.kind, None, a.axis, ConstantFunction(v)))
        elif (a.coordinate is None and a.kind == "rotation" and _is_z(a.axis) == 0.0
              and abs(_at_zero(a.function)) > _Z_TOL):
            const = _at_zero(a.function)
            _dropped_rotation(proj, jname, a, const, proj.max_axis_tilt_deg,
                              lambda a=a, const=const: (
                f"{where}, axis {a.name!r}: constant rotation {const:g} rad "
                f"({math.degrees(const):.3g}°) about an axis not along z: not projectable"))
            out.append(TransformAxis(a.name, a.kind, None, a.axis, ConstantFunction(0.0)))
        elif f"{jname}.{a.name}" in proj.coupled_dropped:
            out.append(TransformAxis(a.name, a.kind, None, a.axis, ConstantFunction(0.0)))
        elif a.coordinate in fold and a.kind == "rotation":
            sign = 1.0 if a.axis[2] > 0 else -1.0
            proj.folded[jname] = (a.coordinate, tuple(a.axis), _tilt_deg(a.axis))
            out.append(TransformAxis(a.name, a.kind, a.coordinate, (0.0, 0.0, sign), a.function))
        elif id(a) in flatten:  # (the in-plane part: the axis's x and y, not renormalised)
            proj.flattened[f"{jname}.{a.name}"] = 90.0 - _tilt_deg(a.axis)
            out.append(TransformAxis(a.name, a.kind, a.coordinate, (a.axis[0], a.axis[1], 0.0),
                                     a.function))
        else:
            out.append(a)
    for c in held:
        del coords[c]
        proj.held_motion[c] = ("rotational" if any(a.kind == "rotation" and a.coordinate == c
                                                   for a in axes) else "translational")
    proj.held.update(held)
    return out, [c for c in cnames if c not in held]


def _dropped_rotation(proj: OsimProjection, jname: str, a: TransformAxis, v: float,
                      bound_deg: float, message: Callable[[], str]) -> float:
    """0.0 for a constant rotation ``v`` (rad) about ``a``'s axis (not along z) that the
    projection drops (at most ``bound_deg``, recorded in ``proj.dropped``; a rounding-size one
    silently); else the :class:`ModelFileError` of ``message()``, with the bound."""
    if abs(v) <= _Z_TOL:
        return 0.0
    if abs(math.degrees(v)) > bound_deg:
        raise ModelFileError(f"{message()} (rotations up to {bound_deg:g}° are dropped)")
    proj.dropped[f"{jname}.{a.name}"] = math.degrees(v)
    return 0.0


_SUPPORTED_JOINTS = ("PinJoint", "SliderJoint", "WeldJoint", "CustomJoint", "PlanarJoint",
                     "UniversalJoint", "FreeJoint")


def _parse_joint(
    j: ET.Element, source: str, bodies: Mapping[str, OsimBody], coords: dict[str, OsimCoordinate],
    proj: OsimProjection | None = None,
) -> OsimJoint:
    jname = j.get("name", "")
    where = f"{source}: joint {jname!r}"
    if j.tag not in _SUPPORTED_JOINTS:
        raise ModelFileError(
            f"{where}: joint type {j.tag!r} is not supported (supported: "
            f"{', '.join(_SUPPORTED_JOINTS)})"
        )
    frames: dict[str, OsimFrame] = {}
    for f in j.iterfind("frames/PhysicalOffsetFrame"):
        fname = f.get("name", "")
        fw = f"{where}, frame {fname!r}"
        body = _body_of_path(_child_text(f, "socket_parent", fw))
        tr = _floats(_child_text(f, "translation", fw, "0 0 0"), 3, fw + " translation")
        ori = _floats(_child_text(f, "orientation", fw, "0 0 0"), 3, fw + " orientation")
        frames[fname] = OsimFrame(fname, body, tr, ori)  # type: ignore[arg-type]

    def frame(tag: str) -> OsimFrame:
        ref = _child_text(j, tag, where)
        if ref in frames:
            return frames[ref]
        body = _body_of_path(ref)
        if body != "ground" and body not in bodies:
            raise ModelFileError(
                f"{where}: {tag} {ref!r} is neither a frame of the joint nor a body"
            )
        return OsimFrame(body, body, (0.0, 0.0, 0.0), (0.0, 0.0, 0.0))

    parent, child = frame("socket_parent_frame"), frame("socket_child_frame")
    # frames turned out of the plane: both alike is the joint re-expressed below, else refused
    tilted = [fr for fr in (parent, child)
              if abs(fr.orientation[0]) > _Z_TOL or abs(fr.orientation[1]) > _Z_TOL]
    alike = tuple(parent.orientation) == tuple(child.orientation)
    turned = tuple(parent.orientation) if tilted and alike else None
    if tilted and not alike:
        fr = tilted[0]
        raise ModelFileError(
            f"{where}, frame {fr.name!r}: orientation {fr.orientation} rotates about x or y: out "
            "of the sagittal plane" + ("; not projectable (a fixed frame rotation)"
                                       if proj is not None else ""))
    for fr in (parent, child):
        if fr.body != "ground" and fr.body not in bodies:
            raise ModelFileError(f"{where}: frame {fr.name!r} is attached to {fr.body!r}, which "
                                 "is not a body of the model (a frame on another frame is not "
                                 "read: attach it to the body)")
    cnames: list[str] = []
    for c in j.iterfind("coordinates/Coordinate"):
        cname = c.get("name", "")
        cw = f"{where}, coordinate {cname!r}"
        fn = c.find("prescribed_function")
        if _bool(_child_text(c, "prescribed", cw, "false")) and fn is not None and len(fn):
            # (OpenSim ignores the flag without a function)
            raise ModelFileError(
                f"{cw}: prescribed by a function of time, which is not supported (set "
                "<prescribed>false</prescribed> for the IK file to move it)")
        rng = _floats(_child_text(c, "range", cw, "-1e30 1e30"), 2, cw + " range")
        coords[cname] = OsimCoordinate(
            cname,
            jname,
            _floats(_child_text(c, "default_value", cw, "0"), 1, cw)[0],
            (rng[0], rng[1]),
            _bool(_child_text(c, "locked", cw, "false")),
            _bool(_child_text(c, "clamped", cw, "false")),
            "rotational",
        )
        cnames.append(cname)
    axes: list[TransformAxis] = []
    if j.tag == "PinJoint":
        if len(cnames) != 1:
            raise ModelFileError(f"{where}: a PinJoint needs 1 coordinate, got {len(cnames)}")
        axes.append(TransformAxis("rotation", "rotation", cnames[0], (0.0, 0.0, 1.0),
                                  LinearFunction(1.0, 0.0)))
    elif j.tag == "SliderJoint":  # (OpenSim: along the joint frames' x axis)
        if len(cnames) != 1:
            raise ModelFileError(f"{where}: a SliderJoint needs 1 coordinate, got {len(cnames)}")
        axes.append(TransformAxis("translation", "translation", cnames[0], (1.0, 0.0, 0.0),
                                  LinearFunction(1.0, 0.0)))
    elif j.tag == "UniversalJoint":  # (OpenSim: about the frames' x, then the turned y)
        if len(cnames) != 2:
            raise ModelFileError(f"{where}: a UniversalJoint needs 2 coordinates, got "
                                 f"{len(cnames)}")
        for k, (nm, ax) in enumerate((("rotation1", (1.0, 0.0, 0.0)),
                                      ("rotation2", (0.0, 1.0, 0.0)))):
            axes.append(TransformAxis(nm, "rotation", cnames[k], ax, LinearFunction(1.0, 0.0)))
    elif j.tag == "FreeJoint":  # (OpenSim: body-fixed X-Y-Z rotations, then translations
        # along the parent frame's axes; its speeds are the angular velocity, which about z
        # alone, the only rotation left in the plane, is the z angle's rate)
        if len(cnames) != 6:
            raise ModelFileError(f"{where}: a FreeJoint needs 6 coordinates, got {len(cnames)}")
        for k, (nm, kind, ax) in enumerate((
                ("rotation1", "rotation", (1.0, 0.0, 0.0)),
                ("rotation2", "rotation", (0.0, 1.0, 0.0)),
                ("rotation3", "rotation", (0.0, 0.0, 1.0)),
                ("translation1", "translation", (1.0, 0.0, 0.0)),
                ("translation2", "translation", (0.0, 1.0, 0.0)),
                ("translation3", "translation", (0.0, 0.0, 1.0)))):
            axes.append(TransformAxis(nm, kind, cnames[k], ax, LinearFunction(1.0, 0.0)))
    elif j.tag == "PlanarJoint":
        if len(cnames) != 3:
            raise ModelFileError(f"{where}: a PlanarJoint needs 3 coordinates, got {len(cnames)}")
        axes.append(TransformAxis("rz", "rotation", cnames[0], (0.0, 0.0, 1.0),
                                  LinearFunction(1.0, 0.0)))
        for k, (nm, ax) in enumerate((("tx", (1.0, 0.0, 0.0)), ("ty", (0.0, 1.0, 0.0)))):
            axes.append(TransformAxis(nm, "translation", cnames[1 + k], ax,
                                      LinearFunction(1.0, 0.0)))
    elif j.tag == "CustomJoint":
        st = j.find("SpatialTransform")
        if st is None:
            raise ModelFileError(f"{where}: CustomJoint without a SpatialTransform")
        for ta in st.iterfind("TransformAxis"):
            aname = ta.get("name", "")
            aw = f"{where}, axis {aname!r}"
            kind = "rotation" if aname.startswith("rotation") else "translation"
            cl = _child_text(ta, "coordinates", aw, "").split()
            if len(cl) > 1:
                raise ModelFileError(f"{aw}: functions of several coordinates {cl} not supported")
            cname = cl[0] if cl else None
            if cname is not None and cname not in cnames:
                raise ModelFileError(f"{aw}: coordinate {cname!r} is not one of the joint's")
            axis = _floats(_child_text(ta, "axis", aw), 3, aw + " axis")
            norm = float(np.linalg.norm(axis))
            if not norm > 0.0:  # (NaN too)
                raise ModelFileError(f"{aw}: axis {' '.join(f'{v:g}' for v in axis)} has no "
                                     "direction")
            axis = tuple(float(v) / norm for v in axis)  # (OpenSim normalises every axis)
            fun = _function_of(ta, aw)
            axes.append(TransformAxis(aname, kind, cname, axis, fun))  # type: ignore[arg-type]
        for kind in ("rotation", "translation"):  # OpenSim refuses such a joint
            same = [a for a in axes if a.kind == kind]
            for i, a in enumerate(same):
                for b in same[i + 1:]:
                    if np.linalg.norm(np.cross(a.axis, b.axis)) < 1e-8:
                        raise ModelFileError(
                            f"{where}: {kind} axes {a.name!r} and {b.name!r} are collinear "
                            "(OpenSim refuses such a CustomJoint)")
    if turned is not None:  # both frames turned alike: the joint's axes in the bodies' frames
        rot = body_fixed_xyz(turned)
        axes = [TransformAxis(a.name, a.kind, a.coordinate, tuple(float(v) for v in rot @ a.axis),
                              a.function) for a in axes]
        parent = OsimFrame(parent.name, parent.body, parent.translation, (0.0, 0.0, 0.0))
        child = OsimFrame(child.name, child.body, child.translation, (0.0, 0.0, 0.0))
    if proj is not None:
        axes, cnames = _project_joint(where, jname, axes, cnames, coords, proj)
    for ax in axes:

        def aw(ax: TransformAxis = ax) -> str:
            return f"{where}, axis {ax.name!r} ({' '.join(f'{v:g}' for v in ax.axis)})"

        driven = ax.coordinate is not None
        if ax.kind == "rotation":
            if _is_z(ax.axis) == 0.0:
                const = _at_zero(ax.function) if not driven else None
                if driven:
                    raise ModelFileError(
                        f"{aw()}: rotation driven by coordinate {ax.coordinate!r} about an axis "
                        "not along z: out of the sagittal plane"
                    )
                if abs(const) > _Z_TOL:
                    small = abs(math.degrees(const)) <= PROJECT_MAX_AXIS_TILT_DEG
                    raise ModelFileError(
                        f"{aw()}: constant rotation {const:g} rad ({math.degrees(const):.3g}°) "
                        "about an axis not along z: out of the sagittal plane"
                        + ("; planar = \"project\" drops it" if small else "")
                    )
        else:
            if driven and abs(ax.axis[2]) > _Z_TOL:
                raise ModelFileError(
                    f"{aw()}: translation driven by coordinate {ax.coordinate!r} has a z "
                    "component: out of the sagittal plane"
                )
    # motion types as OpenSim sets them (they name the ID columns and decide which .mot columns
    # are converted from degrees): PinJoint rotational, PlanarJoint rotational + translational;
    # CustomJoint (and FreeJoint, read as one): the kind of the first axis whose LinearFunction
    # of the coordinate has slope
    # ±1 (OpenSim 4.6 calls slope -1 Rotational too: a knee written about -z with slope -1, the
    # same joint, had been "coupled", its degrees left unconverted), else "coupled"
    # (opensim-core CustomJoint::constructCoordinates)
    for i, cname in enumerate(cnames):
        if j.tag == "PinJoint" or (j.tag == "PlanarJoint" and i == 0):
            motion = "rotational"
        elif j.tag in ("PlanarJoint", "SliderJoint"):
            motion = "translational"
        else:
            motion = "coupled"
            for ax in axes:
                if (ax.coordinate == cname and isinstance(ax.function, LinearFunction)
                        and abs(ax.function.slope) == 1.0):
                    motion = {"rotation": "rotational", "translation": "translational"}[ax.kind]
                    break
        c = coords[cname]
        coords[cname] = OsimCoordinate(c.name, c.joint, c.default_value, c.range, c.locked,
                                       c.clamped, motion)
    return OsimJoint(jname, j.tag, parent, child, tuple(cnames), tuple(axes))


# ============================================================================ FCCF model
def _rot_matrix(a: np.ndarray) -> np.ndarray:
    """Rotation matrices ``(n, 2, 2)`` of angles ``a: (n,)``."""
    c, s = np.cos(a), np.sin(a)
    return np.stack([np.stack([c, -s], -1), np.stack([s, c], -1)], -2)


def _apply(a: np.ndarray | float, v: np.ndarray) -> np.ndarray:
    """Rotate planar vectors ``v: (..., 2)`` by angles ``a`` (broadcast)."""
    v = np.asarray(v, float)
    if v.shape == (2,) and (isinstance(a, (float, int)) or np.ndim(a) == 0):
        # one vector, one angle (building a model): on floats, the same operations
        c, s = math.cos(a), math.sin(a)
        x, y = v.tolist()
        return np.array([c * x - s * y, s * x + c * y])
    c, s = np.cos(a), np.sin(a)
    return np.stack([c * v[..., 0] - s * v[..., 1], s * v[..., 0] + c * v[..., 1]], -1)


@dataclass(frozen=True)
class _Term:
    """A contribution of a coordinate to a driver: ``sign · f(q)`` (rotation, rad) or
    ``direction · f(q)`` (translation, m, ``direction (2,)`` in ground or in the parent body)."""

    coordinate: str
    function: OsimFunction
    direction: tuple[float, float] | float


@dataclass
class _DriverSpec:
    name: str
    kind: str  # "angle" or "point"
    joint: str
    constant: np.ndarray  # angle (rad) or point (2,) without the coordinate terms
    terms: list[_Term]


@dataclass
class OsimFccfModel:
    """An OpenSim model as an FCCF :class:`~fccf.engine.model.Model` with the mapping back to
    OpenSim.

    ``body_of[osim_body]`` is the FCCF body it belongs to; ``frame_of[osim_body] = (φ, o)`` places
    the OpenSim body frame in the group root's frame (angle rad, offset ``(2,)`` m); ``com[group]``
    is the group's mass centre in the group root frame. Drivers carry the coordinates.
    """

    osim: OsimModel
    model: Model
    body_of: dict[str, str]
    frame_of: dict[str, tuple[float, np.ndarray]]
    com: dict[str, np.ndarray]
    drivers: list[_DriverSpec]
    joint_kind: dict[str, str]
    _tree: list[tuple[OsimJoint, str]] = field(default_factory=list, repr=False)
    _motion: dict[str, tuple] = field(default_factory=dict, repr=False)
    #: what readers derived from this model once (its muscles, their curves), reused when the
    #: model is reused for several trials; keyed by the reader
    cache: dict[str, object] = field(default_factory=dict, repr=False, compare=False)
    #: the motion as one table, when :func:`inverse_dynamics_from_ik` set it: ``(cache, column
    #: of each coordinate)`` with ``cache(t, order) -> (n, n_columns)`` (the motion's functions
    #: are its columns); None after :meth:`set_motion`
    _motion_table: tuple | None = field(default=None, repr=False, compare=False)
    #: incremented by every :meth:`set_motion` (what was evaluated of an earlier motion is stale)
    _motion_version: int = field(default=0, repr=False, compare=False)

    @property
    def coordinate_names(self) -> list[str]:
        """OpenSim coordinates in file order."""
        return self.osim.coordinate_names()

    @property
    def tree_coordinates(self) -> list[str]:
        """Coordinates in multibody-tree order (joints breadth-first from the ground, each
        joint's coordinates in file order): the column order of OpenSim's ID output."""
        return [c for j, _ in self._tree for c in j.coordinates]

    def local_point(self, body: str, point: Sequence[float]) -> tuple[float, float]:
        """FCCF local coordinates (ξ, η) of a point ``(x, y[, z])`` given in OpenSim body
        ``body``'s frame (m)."""
        phi, off = self.frame_of[body]
        c, s = math.cos(phi), math.sin(phi)  # _apply(phi, point) + off − com, on floats
        x, y = float(point[0]), float(point[1])
        ox, oy = off.tolist()
        mx, my = self.com[self.body_of[body]].tolist()
        return ((c * x - s * y) + ox - mx, (s * x + c * y) + oy - my)

    def body_transforms(
        self, values: Mapping[str, np.ndarray]
    ) -> dict[str, tuple[np.ndarray, np.ndarray]]:
        """Forward kinematics: every OpenSim body's frame origin ``(n, 2)`` m and angle ``(n,)``
        rad in ground, from coordinate values ``{name: (n,)}`` (rad, m; missing ones take their
        default values)."""
        return self._forward(values, False)[0]

    def body_jacobians(
        self, values: Mapping[str, np.ndarray]
    ) -> tuple[dict[str, tuple[np.ndarray, np.ndarray]],
               dict[str, tuple[np.ndarray, np.ndarray]]]:
        """Forward kinematics and its derivatives about every coordinate (file order,
        :attr:`coordinate_names`), analytic (the chain rule along the tree, the joints'
        functions differentiated): ``(tf, dtf)`` with ``tf`` as :meth:`body_transforms` and
        ``dtf[body] = (∂o/∂q (n, 2, n_coords) m per coordinate unit, ∂θ/∂q (n, n_coords))``."""
        return self._forward(values, True)

    def _forward_plan(self) -> list[tuple]:
        """Per joint (tree order), built once: parent and child body, the frames' offsets as
        complex numbers (x + iy), the constant rotation and translation, and the coordinate
        terms (column, function, z sign or complex direction)."""
        plan = self.cache.get("forward_plan")
        if plan is None:
            col = {c: k for k, c in enumerate(self.osim.coordinates)}
            plan = []
            for j, _ in self._tree:
                rot_c, tr_c, rot_t, tr_t = 0.0, 0j, [], []
                for ax in j.axes:
                    if ax.kind == "rotation":
                        z = _is_z(ax.axis)
                        if ax.coordinate:
                            rot_t.append((col[ax.coordinate], ax.coordinate, ax.function, z))
                        else:
                            rot_c += z * _at_zero(ax.function)
                    else:
                        d = complex(ax.axis[0], ax.axis[1])
                        if ax.coordinate:
                            tr_t.append((col[ax.coordinate], ax.coordinate, ax.function, d))
                        else:
                            tr_c += d * _at_zero(ax.function)
                plan.append((j.parent.body, j.child.body,
                             complex(j.parent.translation[0], j.parent.translation[1]),
                             float(j.parent.orientation[2]),
                             complex(j.child.translation[0], j.child.translation[1]),
                             float(j.child.orientation[2]), rot_c, tr_c, rot_t, tr_t))
            self.cache["forward_plan"] = plan
        return plan

    def _forward(self, values: Mapping[str, np.ndarray], derivative: bool):
        """Positions as complex numbers ``x + iy`` (a rotation by θ is a product with
        ``exp(iθ)``, its derivative a product with ``i``), along the tree."""
        n = len(next(iter(values.values()))) if values else 1
        coords = self.osim.coordinates
        nc = len(coords)
        org: dict[str, np.ndarray] = {"ground": np.zeros(n, complex)}
        ang: dict[str, np.ndarray] = {"ground": np.zeros(n)}
        dorg: dict[str, np.ndarray] = {"ground": np.zeros((n, nc), complex)}
        dang: dict[str, np.ndarray] = {"ground": np.zeros((n, nc))}

        def value(c: str) -> np.ndarray:
            v = values.get(c)
            return np.full(n, coords[c].default_value) if v is None else np.asarray(v, float)

        # exp(iθ) of each body's angle, computed once: a child's parent term and its parent's
        # own frame term use the same one
        rot: dict[str, np.ndarray] = {"ground": np.exp(1j * ang["ground"])}
        for parent, child, tp, phi_p, tc, phi_c, rot_c, tr_c, rot_t, tr_t in self._forward_plan():
            po, pa = org[parent], ang[parent]
            a_p = pa + phi_p
            angle = np.full(n, rot_c)
            for _, c, f, z in rot_t:
                angle = angle + z * f.evaluate(value(c), 0)
            a_b = a_p + angle - phi_c
            e_pa = rot[parent]
            e_ap = e_pa if phi_p == 0.0 else np.exp(1j * a_p)
            e_b = rot[child] = np.exp(1j * a_b)
            # the origin po + R(θ_p) t_p + R(θ_p + φ_p) tr − R(θ_b) t_c, zero terms left out
            o = po + e_pa * tp if tp != 0 else po
            if tr_t or tr_c != 0:
                tr = np.full(n, tr_c, dtype=complex)
                for _, c, f, d in tr_t:
                    tr = tr + d * f.evaluate(value(c), 0)
                rt = e_ap * tr
                o = o + rt
            else:
                rt = np.zeros(n, complex) if derivative else None
            rc = e_b * tc
            org[child] = o - rc if tc != 0 else (o if o is not po else po.copy())
            ang[child] = a_b
            if derivative:
                do = dorg[parent] + (1j * (e_pa * tp + rt - rc))[:, None] * dang[parent]
                da = dang[parent].copy()
                for k, c, f, z in rot_t:
                    dv = z * f.evaluate(value(c), 1)
                    da[:, k] += dv
                    do[:, k] -= 1j * rc * dv
                for k, c, f, d in tr_t:
                    do[:, k] += e_ap * d * f.evaluate(value(c), 1)
                dorg[child], dang[child] = do, da
        # (n, 2) x, y: the complex arrays' own memory (real and imaginary parts interleaved)
        out = {b: (o.view(np.float64).reshape(n, 2), ang[b]) for b, o in org.items()}
        if not derivative:
            return out, {}
        dout = {b: (np.stack([d.real, d.imag], 1), dang[b]) for b, d in dorg.items()}
        return out, dout

    def q_from_coordinates(self, values: Mapping[str, np.ndarray]) -> np.ndarray:
        """FCCF coordinates ``(n, n_q)`` from OpenSim coordinate values (forward kinematics)."""
        return self._q_from_transforms(self.body_transforms(values))

    def _q_from_transforms(self, tf: Mapping[str, tuple[np.ndarray, np.ndarray]]) -> np.ndarray:
        """FCCF coordinates from the bodies' transforms (:meth:`body_transforms`)."""
        n = next(iter(tf.values()))[0].shape[0]
        q = np.empty((n, self.model.n_q))
        for i, b in enumerate(self.model.bodies):
            o, a = tf[b.name]  # the group root is the OpenSim body of the same name
            c, s = np.cos(a), np.sin(a)
            mx, my = self.com[b.name]  # the mass centre: o + R(a) com (as _apply)
            q[:, 4 * i] = o[:, 0] + (c * mx - s * my)
            q[:, 4 * i + 1] = o[:, 1] + (s * mx + c * my)
            q[:, 4 * i + 2] = c
            q[:, 4 * i + 3] = s
        return q

    def set_motion(self, motion: Mapping[str, tuple[BSpline, BSpline, BSpline]], *,
                   move_locked: bool = False) -> None:
        """Prescribe the coordinates: ``{name: (value, first, second)}`` callables of time
        ``t: (n,) -> (n,)`` (rad or m and their derivatives, e.g. splines). The drivers read them
        when evaluated; missing coordinates stay at their default values, and so do locked ones
        unless ``move_locked`` (OpenSim's InverseDynamicsTool moves them as the IK file says;
        its StaticOptimization holds them at their defaults)."""
        self._motion.clear()
        self._motion.update({c: f for c, f in motion.items()
                             if move_locked or not self.osim.coordinates[c].locked})
        self._motion_table = None
        self._motion_version += 1

    def generalized_forces(self, res: InverseDynamicsResult, q_coord: Mapping[str, np.ndarray]
                           ) -> dict[str, np.ndarray]:
        """Generalized force of every coordinate ``(n,)`` (N·m or N) from the driver multipliers:
        ``τ_k = Σ f'(q_k) · sign · M`` over the angle drivers and ``Σ f'(q_k) (d · F)`` over the
        point drivers (M the driver moment, F the driver force on the body)."""
        n = res.t.shape[0]
        out = {c: np.zeros(n) for c in self.osim.coordinates}
        for d in self.drivers:
            for term in d.terms:
                x = np.asarray(q_coord[term.coordinate], float)
                df = term.function.evaluate(x, 1)
                if d.kind == "angle":
                    out[term.coordinate] += df * float(term.direction) * res.driver_moments[d.name]
                elif d.kind == "moving":  # (power λ·Φ_t of the joint point's motion w(q(t)))
                    local = res.reactions[d.name].force_on_i_local  # = −λ in the parent's axes
                    out[term.coordinate] -= df * (local @ np.asarray(term.direction, float))
                else:
                    force = res.driver_forces[d.name]
                    out[term.coordinate] += df * (force @ np.asarray(term.direction, float))
        return out


def _driver_function(
    d: _DriverSpec, motion: Mapping[str, tuple], osim: OsimModel
) -> TimeFunction:
    """The driver's function of time; the coordinates' functions are looked up in ``motion``
    when evaluated (those not in ``motion`` stay at their defaults)."""

    def coordinate(term: _Term, t: np.ndarray, order: int) -> np.ndarray:
        c = osim.coordinates[term.coordinate]
        if term.coordinate not in motion:  # (a locked coordinate is in it only when moved)
            return np.full(t.shape, float(c.default_value) if order == 0 else 0.0)
        return np.asarray(motion[term.coordinate][order](t), float)

    def evaluate(t: np.ndarray, order: int) -> np.ndarray:
        t = np.atleast_1d(np.asarray(t, float))
        point = d.kind != "angle"  # (a point driver's, or a moving joint's point, (n, 2))
        acc = np.zeros((t.shape[0],) + ((2,) if point else ()))
        if order == 0:
            acc = acc + d.constant
        for term in d.terms:
            x = coordinate(term, t, 0)
            if order == 0:
                v = term.function.evaluate(x, 0)
            elif order == 1:
                v = term.function.evaluate(x, 1) * coordinate(term, t, 1)
            else:
                xd = coordinate(term, t, 1)
                v = term.function.evaluate(x, 2) * xd**2 + term.function.evaluate(
                    x, 1
                ) * coordinate(term, t, 2)
            if point:
                acc = acc + v[:, None] * np.asarray(term.direction, float)[None, :]
            else:
                acc = acc + float(term.direction) * v
        return acc

    return Analytic(lambda t: evaluate(t, 0), lambda t: evaluate(t, 1), lambda t: evaluate(t, 2))


class _DriverBatch:
    """Drivers' functions of time evaluated together by the subclass's ``_evaluate(t, order)``
    (``(n, n_drivers) + sample_shape``), kept per order for the last set of times and the
    model's motion."""

    sample_shape: tuple[int, ...] = ()

    def __init__(self, fm: OsimFccfModel, drivers: list[_DriverSpec]) -> None:
        self.fm = fm
        self.drivers = drivers
        self.own = [_driver_function(d, fm._motion, fm.osim) for d in drivers]
        self.last: list[tuple[np.ndarray, np.ndarray, int] | None] = [None, None, None]

    def function(self, k: int) -> TimeFunction:
        """Driver ``k``'s function of time (a column of the batch)."""
        return BatchColumn(self, k, sample_shape=self.sample_shape)

    def __call__(self, t: np.ndarray, order: int) -> np.ndarray:
        t = np.atleast_1d(np.asarray(t, float))
        hit = self.last[order]
        version = self.fm._motion_version
        if (hit is not None and hit[2] == version and hit[0].shape == t.shape
                and np.array_equal(hit[0], t)):
            return hit[1]
        out = self._evaluate(t, order)
        self.last[order] = (t.copy(), out, version)
        return out


class _AngleDriverBatch(_DriverBatch):
    """The angle drivers' functions of time evaluated together, once per set of times and
    order: ``(n, n_drivers)``. A driver with one :class:`LinearFunction` term of a coordinate
    in the motion is evaluated with the others of its kind in one set of array operations
    (element by element the operations of :func:`_driver_function`, so the same numbers);
    any other driver by its own :func:`_driver_function`."""

    def __init__(self, fm: OsimFccfModel, drivers: list[_DriverSpec]) -> None:
        super().__init__(fm, drivers)
        coords = fm.osim.coordinates
        self.linear = [
            k for k, d in enumerate(drivers)
            if len(d.terms) == 1 and type(d.terms[0].function) is LinearFunction
            and not coords[d.terms[0].coordinate].locked and d.constant.shape == ()
        ]
        terms = [drivers[k].terms[0] for k in self.linear]
        self.names = [term.coordinate for term in terms]
        self.slope = np.array([term.function.slope for term in terms], float)
        self.intercept = np.array([term.function.intercept for term in terms], float)
        self.sign = np.array([float(term.direction) for term in terms], float)
        self.constant = np.array([float(drivers[k].constant) for k in self.linear], float)

    def _columns(self, t: np.ndarray, order: int) -> np.ndarray:
        """The linear drivers' coordinates (or derivatives) at ``t``, ``(n, n_linear)``."""
        table = self.fm._motion_table
        if table is not None:
            cache, col = table
            return cache(t, order)[:, [col[c] for c in self.names]]
        motion = self.fm._motion
        return np.stack([np.asarray(motion[c][order](t), float) for c in self.names], axis=1)

    def _evaluate(self, t: np.ndarray, order: int) -> np.ndarray:
        n = t.shape[0]
        out = np.empty((n, len(self.drivers)))
        motion = self.fm._motion
        lin = self.linear if all(c in motion for c in self.names) else []
        if lin:
            if order == 0:
                acc = np.zeros((n, len(lin))) + self.constant
                v = self.slope * self._columns(t, 0) + self.intercept
            elif order == 1:
                acc = np.zeros((n, len(lin)))
                v = self.slope * self._columns(t, 1)
            else:
                acc = np.zeros((n, len(lin)))
                xd = self._columns(t, 1)
                v = 0.0 * xd**2 + self.slope * self._columns(t, 2)
            out[:, lin] = acc + self.sign * v
        done = set(lin)
        for k, f in enumerate(self.own):
            if k not in done:
                out[:, k] = (f.value, f.first, f.second)[order](t)
        return out


class _PointDriverBatch(_DriverBatch):
    """The point drivers' functions of time evaluated together, once per set of times and
    order: ``(n, n_drivers, 2)``. A driver whose terms are :class:`LinearFunction` s of the
    coordinates of :func:`inverse_dynamics_from_ik`'s motion table is evaluated from the
    table's columns (term by term the operations of :func:`_driver_function`, so the same
    numbers); any other driver, or any driver after :meth:`OsimFccfModel.set_motion`, by its
    own :func:`_driver_function`."""

    sample_shape = (2,)

    def __init__(self, fm: OsimFccfModel, drivers: list[_DriverSpec]) -> None:
        super().__init__(fm, drivers)
        coords = fm.osim.coordinates
        self.fast = [
            k for k, d in enumerate(drivers)
            if d.terms and all(type(term.function) is LinearFunction
                               and not coords[term.coordinate].locked for term in d.terms)
        ]
        self.directions = {k: [np.asarray(term.direction, float)[None, :]
                               for term in drivers[k].terms] for k in self.fast}

    def _evaluate(self, t: np.ndarray, order: int) -> np.ndarray:
        n = t.shape[0]
        out = np.empty((n, len(self.drivers), 2))
        table = self.fm._motion_table
        fast = self.fast if table is not None and all(
            term.coordinate in table[1] for k in self.fast for term in self.drivers[k].terms
        ) else []
        if fast:
            cache, col = table
            x = [cache(t, 0), cache(t, 1) if order else None, cache(t, 2) if order == 2 else None]
        for k in fast:
            d = self.drivers[k]
            acc = np.zeros((n, 2))
            if order == 0:
                acc = acc + d.constant
            for term, direction in zip(d.terms, self.directions[k], strict=True):
                j, f = col[term.coordinate], term.function
                if order == 0:
                    v = f.slope * x[0][:, j] + f.intercept
                elif order == 1:  # f' = slope: np.full(slope) · ẋ
                    v = f.slope * x[1][:, j]
                else:  # f'' ẋ² + f' ẍ with f'' = 0
                    v = 0.0 * x[1][:, j] ** 2 + f.slope * x[2][:, j]
                acc = acc + v[:, None] * direction
            out[:, k] = acc
        done = set(fast)
        for k, f in enumerate(self.own):
            if k not in done:
                out[:, k] = (f.value, f.first, f.second)[order](t)
        return out


def _translation_function(parts: list[tuple[OsimFunction, np.ndarray]]):
    """w(c, order) -> (n, 2): Σ f(c) d over the translation axes (function, direction in the
    parent body's local axes)."""

    def w(c: np.ndarray, order: int) -> np.ndarray:
        c = np.asarray(c, float)
        out = np.zeros((c.shape[0], 2))
        for f, dvec in parts:
            out += f.evaluate(c, order)[:, None] * dvec[None, :]
        return out

    return w


def build_fccf_model(osim: OsimModel) -> OsimFccfModel:
    """The FCCF model of a planar OpenSim model (see the module docs). Raises
    :class:`~fccf.exceptions.ModelFileError` naming the joint for structures not representable.

    Args:
        osim: the model read by :func:`read_osim` or :func:`parse_osim`.
    """
    src = osim.source
    # tree order: parents before children
    children: dict[str, list[OsimJoint]] = {}
    for j in osim.joints:
        children.setdefault(j.parent.body, []).append(j)
    seen_child = {}
    for j in osim.joints:
        if j.child.body in seen_child:
            raise ModelFileError(
                f"{src}: joint {j.name!r}: body {j.child.body!r} is already the child of joint "
                f"{seen_child[j.child.body]!r} (closed loops are not supported)"
            )
        if j.child.body == "ground":
            raise ModelFileError(f"{src}: joint {j.name!r}: the ground cannot be a child")
        seen_child[j.child.body] = j.name
    order: list[OsimJoint] = []
    stack = ["ground"]
    while stack:
        b = stack.pop(0)
        for j in children.get(b, []):
            order.append(j)
            stack.append(j.child.body)
    missing = set(osim.bodies) - {j.child.body for j in order}
    if missing:
        raise ModelFileError(f"{src}: bodies {sorted(missing)} are not connected to the ground")
    # groups of welded bodies
    body_of: dict[str, str] = {}
    frame_of: dict[str, tuple[float, np.ndarray]] = {}
    kind: dict[str, str] = {}
    for j in order:
        rot_axes = [a for a in j.axes if a.kind == "rotation" and a.coordinate]
        tr_axes = [a for a in j.axes if a.kind == "translation" and a.coordinate]
        is_weld = j.type == "WeldJoint" or (not rot_axes and not tr_axes)
        if is_weld:  # (welded to the ground, directly or through welded bodies: part of it)
            rot_c = sum(
                _is_z(a.axis) * _at_zero(a.function)
                for a in j.axes if a.kind == "rotation"
            )
            tr_c = sum(
                (_at_zero(a.function) * np.asarray(a.axis[:2])
                 for a in j.axes if a.kind == "translation"),
                np.zeros(2),
            )
            root = body_of[j.parent.body] if j.parent.body in body_of else j.parent.body
            phi_p, off_p = frame_of.get(j.parent.body, (0.0, np.zeros(2)))
            a_p = phi_p + j.parent.orientation[2]
            o_p = off_p + _apply(phi_p, np.asarray(j.parent.translation[:2]))
            a_c = a_p + rot_c
            o_c = o_p + _apply(a_p, tr_c)
            a_b = a_c - j.child.orientation[2]
            o_b = o_c - _apply(a_b, np.asarray(j.child.translation[:2]))
            body_of[j.child.body] = root
            frame_of[j.child.body] = (float(a_b), o_b)
            kind[j.name] = "weld"
        else:
            body_of[j.child.body] = j.child.body
            frame_of[j.child.body] = (0.0, np.zeros(2))
    # group inertia
    groups: dict[str, list[str]] = {}
    for b, g in body_of.items():
        groups.setdefault(g, []).append(b)
    com: dict[str, np.ndarray] = {}
    model = Model(osim.name, gravity=(osim.gravity[0], osim.gravity[1]))
    for g in [j.child.body for j in order if body_of[j.child.body] == j.child.body]:
        mass = 0.0
        mc = np.zeros(2)
        pts = []
        for b in groups[g]:
            ob = osim.bodies[b]
            phi, off = frame_of[b]
            c = _apply(phi, np.asarray(ob.mass_center[:2])) + off
            pts.append((ob, c))
            mass += ob.mass
            mc += ob.mass * c
        mc = mc / mass if mass > 0 else mc
        inertia = sum(ob.izz + ob.mass * float(np.sum((c - mc) ** 2)) for ob, c in pts)
        com[g] = mc
        model.add_body(g, mass=mass, inertia=inertia)
    com["ground"] = np.zeros(2)  # (the bodies welded to it: their points in ground)
    out = OsimFccfModel(osim, model, body_of, frame_of, com, [], kind, [])
    out._tree = [(j, kind.get(j.name, "")) for j in order]
    # joints and drivers
    for j in order:
        if kind.get(j.name) == "weld":
            continue
        _add_joint(out, j)
    # the drivers' functions read the coordinates' motion (OsimFccfModel.set_motion)
    angles = [d for d in out.drivers if d.kind == "angle"]
    batch = _AngleDriverBatch(out, angles)
    for k, d in enumerate(angles):
        model.set_driver_function(d.name, batch.function(k))
    points = [d for d in out.drivers if d.kind == "point"]
    point_batch = _PointDriverBatch(out, points)
    for k, d in enumerate(points):
        model.set_driver_function(d.name, point_batch.function(k))
    # reference pose = default coordinates (the forward kinematics at them), computed when
    # first asked for: the inverse dynamics from IK starts from its own guesses
    model.set_reference_pose_provider(lambda poses: _reference_pose(out, poses))
    return out


def _reference_pose(fm: OsimFccfModel, poses: dict) -> None:
    """Add every FCCF body's pose ``(x, y, angle)`` at the default coordinates to ``poses``."""
    q0 = fm.q_from_coordinates({})[0]
    model = fm.model
    for b in model.bodies:
        s = model.q_slice(b.name)
        poses[b.name] = (q0[s.start], q0[s.start + 1],
                         math.atan2(q0[s.start + 3], q0[s.start + 2]))


def _add_joint(out: OsimFccfModel, j: OsimJoint) -> None:
    src = out.osim.source
    model = out.model
    where = f"{src}: joint {j.name!r}"
    # (a parent welded to the ground is part of it: its frame placed in ground)
    parent_ground = j.parent.body == "ground" or out.body_of.get(j.parent.body) == "ground"
    child = out.body_of[j.child.body]
    if parent_ground:
        gp = None
        phi_p, off_p = out.frame_of.get(j.parent.body, (0.0, np.zeros(2)))
        a_frame = phi_p + j.parent.orientation[2]
        p_local = off_p + _apply(phi_p, np.asarray(j.parent.translation[:2], float))  # ground
    else:
        gp = out.body_of[j.parent.body]
        phi_p = out.frame_of[j.parent.body][0]
        a_frame = phi_p + j.parent.orientation[2]  # parent frame axes in the FCCF parent body
        p_local = np.array(out.local_point(j.parent.body, j.parent.translation))
    c_local = out.local_point(j.child.body, j.child.translation)
    # offset of the relative angle θ_ij = (child u) − (parent u) = rot + offset
    angle_offset = a_frame - j.child.orientation[2] - out.frame_of[j.child.body][0]
    rot_axes = [a for a in j.axes if a.kind == "rotation"]
    tr_axes = [a for a in j.axes if a.kind == "translation"]
    rot_const = sum(
        _is_z(a.axis) * _at_zero(a.function)
        for a in rot_axes if a.coordinate is None
    )
    rot_driven = [a for a in rot_axes if a.coordinate is not None]
    if len({a.coordinate for a in rot_driven}) > 1:
        raise ModelFileError(f"{where}: rotations about z by several coordinates")
    tr_const = sum(
        (_at_zero(a.function) * np.asarray(a.axis[:2], float)
         for a in tr_axes if a.coordinate is None),
        np.zeros(2),
    )
    tr_driven = [a for a in tr_axes if a.coordinate is not None]
    rot_coord = rot_driven[0].coordinate if rot_driven else None
    own = [a for a in tr_driven if a.coordinate == rot_coord]
    free = [a for a in tr_driven if a.coordinate != rot_coord]
    # rotation driver
    if rot_driven:
        terms = [_Term(a.coordinate, a.function, _is_z(a.axis)) for a in rot_driven]
        dname = f"{j.name}.{rot_coord}"
        if parent_ground:
            model.add_absolute_angle_driver(dname, body=child, angle=0.0,
                                            offset=rot_const + angle_offset)
        else:
            model.add_relative_angle_driver(dname, body_i=gp, body_j=child, angle=0.0,
                                            offset=rot_const + angle_offset)
        out.drivers.append(_DriverSpec(dname, "angle", j.name, np.zeros(()), terms))
    elif not free:
        raise ModelFileError(f"{where}: no rotation coordinate: not representable")
    if free:
        if own or not parent_ground:
            raise ModelFileError(
                f"{where}: translation coordinates {sorted({a.coordinate for a in free})} are "
                "supported only on a joint to ground"
            )
        # point driver on the child frame origin: r = P + R_P (t_const + Σ axis f(q))
        const = p_local + _apply(a_frame, tr_const)
        terms = [
            _Term(a.coordinate, a.function,
                  tuple(_apply(a_frame, np.asarray(a.axis[:2], float)).tolist()))
            for a in free
        ]
        dname = f"{j.name}.origin"
        model.add_point_driver(dname, body=child, point=c_local, trajectory=(0.0, 0.0))
        out.drivers.append(_DriverSpec(dname, "point", j.name, const, terms))
        if not rot_driven:
            model.add_fixed_direction(f"{j.name}.direction", body=child,
                                      angle=rot_const + angle_offset)
        out.joint_kind[j.name] = "free"
        return
    if parent_ground:
        p_ground = tuple((p_local + _apply(a_frame, tr_const)).tolist())
        if own:
            raise ModelFileError(f"{where}: coupled translations on a joint to ground")
        model.add_revolute(j.name, body_i=child, point_i=c_local, ground=p_ground)
        out.joint_kind[j.name] = "revolute"
        return
    const_local = p_local + _apply(a_frame, tr_const)
    if not own:
        model.add_revolute(j.name, body_i=gp, point_i=tuple(const_local.tolist()),
                           body_j=child, point_j=c_local)
        out.joint_kind[j.name] = "revolute"
        return
    ra = rot_driven[0]
    if len(rot_driven) != 1:
        raise ModelFileError(
            f"{where}: coupled translations need one rotation function of {rot_coord!r}")
    if not isinstance(ra.function, LinearFunction):
        # the rotation is no parameter of the translations (a patella's angle, flat over part
        # of the knee's range): the child's joint point moves on the parent with time, w(q(t))
        # (MovingRevolute), its angle by the relative angle driver above
        from fccf.engine.constraints import MovingRevolute

        terms = [_Term(a.coordinate, a.function,
                       tuple(_apply(a_frame, np.asarray(a.axis[:2], float)).tolist()))
                 for a in own]
        spec = _DriverSpec(j.name, "moving", j.name, np.zeros(2), terms)
        model._check_name(j.name)
        model._joints.append(MovingRevolute(
            j.name, body_i=model.index(gp), local_i=(float(const_local[0]),
                                                    float(const_local[1])),
            body_j=model.index(child), local_j=c_local,
            translation=_driver_function(spec, out._motion, out.osim)))
        model._pattern = None
        out.drivers.append(spec)
        out.joint_kind[j.name] = "moving"
        return
    sign = _is_z(ra.axis)
    scale = sign * ra.function.slope
    offset = sign * ra.function.intercept + rot_const + angle_offset
    parts = [(a.function, _apply(a_frame, np.asarray(a.axis[:2], float))) for a in own]
    from fccf.engine.constraints import CoupledJoint

    w = _translation_function(parts)
    model._check_name(j.name)
    con = CoupledJoint(
        j.name,
        body_i=model.index(gp),
        local_i=(float(const_local[0]), float(const_local[1])),
        body_j=model.index(child),
        local_j=c_local,
        translation=w,
        angle_offset=float(offset),
        angle_scale=float(scale),
    )
    model._joints.append(con)
    model._pattern = None
    out.joint_kind[j.name] = "coupled"


# ============================================================================ external loads
@dataclass(frozen=True)
class ExternalForceSpec:
    """One ExternalForce: the body it is applied to, the GRF-file column prefixes (None: not
    given) and the frames the force (and torque) and the point are expressed in (``ground`` or
    a body of the model)."""

    name: str
    body: str
    force_identifier: str | None
    point_identifier: str | None
    torque_identifier: str | None
    force_expressed_in: str
    point_expressed_in: str


def _identifier(text: str) -> str | None:
    """An ExternalForce identifier, None when empty or ``Unassigned`` (OpenSim's test)."""
    text = text.strip()
    return None if not text or text == "Unassigned" else text


def read_external_loads(path: str | os.PathLike[str]) -> tuple[list[ExternalForceSpec], Path]:
    """Read an ExternalLoads ``.xml``: its forces and the path of its data file (``datafile``,
    relative to the xml). Forces, torques and points may be expressed in ground or in a body
    (``force_expressed_in_body``, ``point_expressed_in_body``; default ``ground``)."""
    path = Path(path)
    try:
        root = ET.fromstring(path.read_bytes())  # as ET.parse(path), without its file loop
    except (OSError, ET.ParseError) as exc:
        raise DataError(f"{path}: cannot read ExternalLoads ({exc})") from None
    el = root.find("ExternalLoads") if root.tag == "OpenSimDocument" else root
    if el is None or el.tag != "ExternalLoads":
        raise DataError(f"{path}: no <ExternalLoads> element")
    specs = []
    for f in el.iterfind("objects/ExternalForce"):
        name = f.get("name", "")
        where = f"{path}: ExternalForce {name!r}"
        if not enabled(f):
            continue

        def txt(tag: str, default: str | None = None, where: str = where, f: ET.Element = f):
            return _child_text(f, tag, where, default)

        spec = ExternalForceSpec(
            name,
            _body_of_path(txt("applied_to_body")),
            _identifier(txt("force_identifier", "")),
            _identifier(txt("point_identifier", "")),
            _identifier(txt("torque_identifier", "")),
            _body_of_path(txt("force_expressed_in_body", "ground") or "ground"),
            _body_of_path(txt("point_expressed_in_body", "ground") or "ground"),
        )
        if spec.force_identifier is None and spec.torque_identifier is None:
            raise DataError(f"{where}: neither a force_identifier nor a torque_identifier")
        if spec.force_identifier is None and spec.point_identifier is not None:
            raise DataError(f"{where}: a point_identifier without a force_identifier")
        specs.append(spec)
    datafile = _child_text(el, "datafile", str(path))
    data_path = Path(datafile)
    if not data_path.is_absolute():
        data_path = path.parent / data_path
    return specs, data_path


def _natural_cubic_at(x: np.ndarray, y: np.ndarray, t: np.ndarray) -> np.ndarray:
    """Values at ``t (p,)`` of the interpolating natural cubic splines (second derivatives zero
    at the ends) through ``(x (n,), y (n, m))``, each column its own spline; outside the knots
    the end pieces continue (as ``make_interp_spline(x, y, k=3, bc_type="natural")``, to
    round-off). The second derivatives ``M`` at the knots solve the tridiagonal system
    ``h_{i-1} M_{i-1} + 2 (h_{i-1} + h_i) M_i + h_i M_{i+1} = 6 (δ_i − δ_{i-1})``, ``M_0 =
    M_{n-1} = 0`` (``h`` the knot spacing, ``δ`` the slopes of the chords); the knots' other
    cases (fewer than 4, not increasing, values not finite) go to scipy, which reports them."""
    n = x.shape[0]
    if n < 4 or not (np.all(np.diff(x) > 0) and np.isfinite(y).all() and np.isfinite(x).all()):
        return make_interp_spline(x, y, k=3, bc_type="natural")(t)
    h = np.diff(x)
    delta = np.diff(y, axis=0) / h[:, None]
    m = np.zeros_like(y)
    rhs = 6.0 * (delta[1:] - delta[:-1])
    m[1:-1], info = dgtsv(h[1:-1], 2.0 * (h[:-1] + h[1:]), h[1:-1], rhs)[3:]
    if info != 0:  # cannot happen for increasing knots (diagonally dominant): scipy decides
        return make_interp_spline(x, y, k=3, bc_type="natural")(t)
    k = np.clip(np.searchsorted(x, t, side="right") - 1, 0, n - 2)
    hk = h[k][:, None]
    a = (x[k + 1] - t)[:, None]
    b = (t - x[k])[:, None]
    mk, mk1 = m[k], m[k + 1]
    return ((mk * a**3 + mk1 * b**3) / (6.0 * hk)
            + (y[k] / hk - mk * hk / 6.0) * a + (y[k + 1] / hk - mk1 * hk / 6.0) * b)


def _check_finite(table: object, columns: Sequence[str], data: np.ndarray, time: np.ndarray,
                  suffix: str = "") -> None:
    """Every value of ``data (n_rows, len(columns))`` (those columns of the storage file
    ``table``, a :class:`fccf.motion.io.StorageData`) must be finite: a NaN or inf would reach
    the splines (scipy's "Array must not contain infs or nans").

    Raises:
        DataError: naming the file, the first such column, its line and time (``suffix``
            appended).
    """
    bad = ~np.isfinite(data)
    if not bad.any():
        return
    j = int(np.flatnonzero(bad.any(axis=0))[0])
    rows = np.flatnonzero(bad[:, j])
    k = int(rows[0])
    more = f" and {rows.size - 1} more rows" if rows.size > 1 else ""
    raise DataError(f"{table.source}: column {columns[j]} is not finite ({float(data[k, j])!r}) "
                    f"at {table.where(k)} (t = {float(time[k]):.6g} s){more}{suffix}")


#: columns of an IK file that are not coordinates and are expected there (not warned of)
IK_NON_COORDINATE_COLUMNS: frozenset[str] = frozenset({"time"})

#: difflib ratio from which a name is offered as the one meant: a one-letter slip in a name of
#: 10 characters or more (``knee_angle_rr`` 0.96 to ``knee_angle_r``), not another model's
#: coordinate (``pelvis_tz`` 0.89 to ``pelvis_ty``, ``pelvis_list`` 0.82 to ``pelvis_tilt``)
_CLOSE_NAME_RATIO = 0.9


def _closest(name: str, candidates: Sequence[str], cutoff: float = _CLOSE_NAME_RATIO
             ) -> str | None:
    """The candidate closest to ``name`` (difflib, case ignored) when its ratio reaches
    ``cutoff``, else None."""
    import difflib

    lower = {c.lower(): c for c in reversed(candidates)}  # (the first of equal lower cases)
    hit = difflib.get_close_matches(name.lower(), list(lower), n=1, cutoff=cutoff)
    return lower[hit[0]] if hit else None


def check_ik_columns(table: object, osim: OsimModel, needed: Sequence[str]) -> None:
    """An IK file's columns (``table``, a :class:`fccf.motion.io.StorageData`) against the
    model's coordinates: each of ``needed`` must be a column; a column that is neither a
    coordinate of the model (nor one its planar projection holds) nor in
    :data:`IK_NON_COORDINATE_COLUMNS` is not used, said by one warning naming the file, the
    columns and, where one is close (:data:`_CLOSE_NAME_RATIO`), the model coordinate meant.

    Args:
        table: the IK file as read (:func:`fccf.motion.io.read_storage`).
        osim: the model (:func:`read_osim`); its coordinates and those its projection holds.
        needed: the coordinates that must be columns (its unlocked ones, as the caller uses).

    Raises:
        DataError: naming the file, the first coordinate missing (and the column closest to it,
            where one is close) and every one missing.
    """
    labels = list(table.labels)
    known = [*osim.coordinates, *(osim.projection.held if osim.projection is not None else {}),
             *osim.coupled]  # (a coupled coordinate's column: its value follows from another)
    unknown = [c for c in labels if c not in known and c not in IK_NON_COORDINATE_COLUMNS]
    missing = [c for c in needed if c not in labels]
    if missing:
        near = _closest(missing[0], unknown, cutoff=0.8)
        near = f"; the file has {near!r}" if near is not None else ""
        more = f" (missing: {', '.join(missing)})" if len(missing) > 1 else ""
        raise DataError(f"{table.source}: coordinate {missing[0]!r} of model {osim.source} is "
                        f"missing{near}{more}: every unlocked coordinate of the model needs its "
                        "column")
    if not unknown:
        return
    named = []
    for c in unknown:
        near = _closest(c, known)
        named.append(f"{c!r} (closest model coordinate {near!r})" if near is not None
                     else repr(c))
    one = len(unknown) == 1
    warnings.warn(
        f"{table.source}: column{'' if one else 's'} {', '.join(named)} "
        f"{'is not a coordinate' if one else 'are not coordinates'} of model {osim.source}: "
        "not used", UserWarning, stacklevel=3)


#: a coupled coordinate's IK column this far from its coupler's value (rad or m) is warned about
COUPLED_COLUMN_TOL = 1e-3


def _check_coupled_columns(table: object, osim: OsimModel, ik_path: Path) -> None:
    """Warn where an IK file's column of a coupled (dependent) coordinate is off the value its
    CoordinateCouplerConstraint gives from the independent column by more than
    :data:`COUPLED_COLUMN_TOL` (an IK of another model, or of the model without its coupler):
    the package uses the coupler's value, OpenSim's tools the column. Angles as OpenSim writes
    them: in the file's unit for rotational coordinates, radians for the others (a coordinate
    driving splines is "coupled")."""
    cols = table.index()
    deg = table.in_degrees
    for dep, (ind, cname) in osim.coupled.items():
        if dep not in cols or ind not in cols or ind not in osim.coordinates:
            continue
        f, motion = osim.coupler_functions[dep]
        x = table.data[:, cols[ind]]
        x = np.deg2rad(x) if deg and osim.coordinates[ind].motion == "rotational" else x
        col = table.data[:, cols[dep]]
        col = np.deg2rad(col) if deg and motion == "rotational" else col
        off = np.abs(col - f.evaluate(x, 0))
        if not (np.isfinite(off).all() and off.max() > COUPLED_COLUMN_TOL):
            continue
        k = int(np.argmax(off > COUPLED_COLUMN_TOL))
        unit = "rad" if motion != "translational" else "m"
        warnings.warn(
            f"{ik_path}: column {dep!r} is up to {off.max():.3g} {unit} off the value its "
            f"CoordinateCouplerConstraint {cname!r} gives from {ind!r} (from data row "
            f"{k + 1}): the package uses the constraint's value, OpenSim's tools the column (an "
            "IK of another model?)", UserWarning, stacklevel=3)


def check_ik_coordinates(table: object, names: Sequence[str], vals: np.ndarray,
                         rotational: np.ndarray, time: np.ndarray) -> None:
    """The checks of an IK file's coordinate columns ``names`` (``vals (n_rows, len(names))``
    of the storage file ``table``, a :class:`fccf.motion.io.StorageData`; ``rotational`` which
    of them are angles): every value finite, and in a file in rad (``inDegrees`` not ``yes``)
    no rotational coordinate beyond ±2π (degrees mislabelled).

    Raises:
        DataError: naming the file, the column, its line and time.
    """
    if not len(names):
        return
    _check_finite(table, names, vals, time)
    if not table.in_degrees:
        _check_radians(table, names, vals, rotational, time)
    else:
        _warn_if_radians(table, names, vals, rotational)


#: largest magnitude, rad, of a rotational coordinate of an IK file in rad (a larger one is
#: almost surely in degrees with the wrong ``inDegrees`` header)
_MAX_ANGLE_RAD = 2.0 * math.pi


def _warn_if_radians(table: object, names: Sequence[str], vals: np.ndarray,
                     rot: np.ndarray) -> None:
    """A file that says ``inDegrees=yes`` whose every rotational coordinate stays within ±π as
    written (a whole trial within ±3.1° in every joint): radians mislabelled, most likely (a
    walk so read is a near-rigid posture); a warning naming the file and the largest value."""
    mag = np.where(rot, np.abs(vals), 0.0)
    if not rot.any() or not mag.size or mag.max() > math.pi:
        return
    k, j = np.unravel_index(int(np.argmax(mag)), mag.shape)
    warnings.warn(
        f"{table.source}: the header says inDegrees=yes but every rotational coordinate stays "
        f"within ±π as written (the largest, {names[j]!r}, {float(vals[k, j]):.4g}): if the "
        "values are radians, write inDegrees=no", UserWarning, stacklevel=3)


def _check_radians(table: object, needed: Sequence[str], vals: np.ndarray, rot: np.ndarray,
                   time: np.ndarray) -> None:
    """A file in rad (``inDegrees`` not ``yes``) whose rotational coordinate exceeds 2π in
    magnitude: degrees mislabelled (a joint angle of gait stays well inside ±π).

    Raises:
        DataError: naming the file, the coordinate, its largest value, line and time.
    """
    mag = np.where(rot, np.abs(vals), 0.0)
    if not mag.size or mag.max() <= _MAX_ANGLE_RAD:
        return
    k, j = np.unravel_index(int(np.argmax(mag)), mag.shape)  # the largest: the clearest
    where = table.where(int(k))
    said = table.header.get("inDegrees")
    said = f"inDegrees={said}" if said is not None else "no inDegrees (rad assumed)"
    raise DataError(
        f"{table.source}: rotational coordinate {needed[j]!r} is {float(vals[k, j]):.6g} at "
        f"{where} (t = {float(time[k]):.6g} s), beyond ±2π rad: the values look like degrees "
        f"but the header says {said}; if they are degrees, write inDegrees=yes in the header")


def _external_loads(
    fccf: OsimFccfModel, xml_path: Path, t: np.ndarray,
    coordinates: Mapping[str, np.ndarray] | None = None,
    poses: Mapping[str, tuple[np.ndarray, np.ndarray]] | None = None,
) -> list[object]:
    """FCCF loads (GlobalPointForce at the point, PureMoment of the torque's z) of every external
    force, interpolated at ``t`` by natural cubic splines (OpenSim's GCVSpline of degree 3 with
    zero error variance).

    As OpenSim's ``ExternalForce::computeForce``: a force or torque expressed in body B is
    rotated into ground with B's orientation at the frame (``R(θ_B) f``; the torque's z is
    unchanged by a rotation about z); a point expressed in body B is the material point of B
    at ``p`` in B's frame (in ground ``o_B + R(θ_B) p``); without a point the force acts at the
    applied body's origin. Body poses from the forward kinematics at ``coordinates`` (the
    frames' coordinate values), needed only when something is expressed in a body; ``poses``:
    ``fccf.body_transforms(coordinates)`` when already computed."""
    from fccf.motion.io import read_storage

    specs, data_path = read_external_loads(xml_path)
    table = read_storage(data_path)
    cols = table.index()
    tt = table.data[:, cols["time"]] if "time" in cols else None
    if tt is None:
        raise DataError(f"{data_path}: no 'time' column")
    half = 0.5 * float(np.median(np.diff(tt))) if tt.shape[0] > 1 else 0.0
    if specs and tt.shape[0] and (t[0] < tt[0] - half or t[-1] > tt[-1] + half):
        # (beyond its samples the splines extrapolate: moments of 1e9 N·m at t = 0)
        raise DataError(f"{xml_path}: its data file {data_path} covers {tt[0]:g} to {tt[-1]:g} s, "
                        f"the inverse dynamics' frames {t[0]:g} to {t[-1]:g} s: give a "
                        "time_range within both, or loads over every frame"
                        + (" (OpenSim's filtering starts at the IK sample at or before the "
                           "range's start: start it at an IK sample)" if t[0] < tt[0] else ""))
    # every column the forces use, splined at once (natural cubic, as OpenSim's GCVSpline(3))
    used: list[str] = []
    for s in specs:
        where = f"{xml_path}: ExternalForce {s.name!r}"
        for label, b in (("applied_to_body", s.body), ("force_expressed_in_body",
                                                       s.force_expressed_in),
                         ("point_expressed_in_body", s.point_expressed_in)):
            if b != "ground" and b not in fccf.body_of or (label == "applied_to_body"
                                                           and b == "ground"):
                raise DataError(f"{where}: {label} {b!r} is not a body of model "
                                f"{fccf.osim.source}")
        if fccf.body_of[s.body] == "ground":
            raise DataError(f"{where}: applied_to_body {s.body!r} is welded to the ground in "
                            f"model {fccf.osim.source}: a force on it moves nothing")
        for prefix, axes in ((s.force_identifier, "xyz"), (s.point_identifier, "xy"),
                             (s.torque_identifier, "z")):
            for axis in axes if prefix else ():
                name = f"{prefix}{axis}"
                if name not in cols:
                    raise DataError(f"{where}: column {name!r} not in {data_path}")
                if name not in used:
                    used.append(name)
    index = {c: k for k, c in enumerate(used)}
    values = np.zeros((t.shape[0], 0))
    if used:
        data = table.data[:, [cols[c] for c in used]]
        _check_finite(table, used, data, tt, f", a column of the ExternalLoads {xml_path}")
        values = _natural_cubic_at(tt, data, t)
    if poses is None and any(s.force_expressed_in != "ground"
                             or s.point_expressed_in != "ground"
                             or s.point_identifier is None for s in specs):
        if coordinates is None:
            raise DataError(f"{xml_path}: loads expressed in a body need the coordinates")
        poses = fccf.body_transforms(coordinates)
    loads: list[object] = []
    for s in specs:

        def column(prefix: str, axis: str) -> np.ndarray:
            return values[:, index[f"{prefix}{axis}"]]

        def to_ground(v: np.ndarray, frame: str) -> np.ndarray:
            return v if frame == "ground" else _apply(poses[frame][1], v)

        body = fccf.body_of[s.body]
        if s.force_identifier:
            force = np.stack([column(s.force_identifier, "x"), column(s.force_identifier, "y")],
                             1)
            force = to_ground(force, s.force_expressed_in)
            if s.point_identifier:
                point = np.stack([column(s.point_identifier, "x"),
                                  column(s.point_identifier, "y")], 1)
                if s.point_expressed_in != "ground":
                    o, a = poses[s.point_expressed_in]
                    point = o + _apply(a, point)
            else:  # OpenSim: the applied body's origin
                point = poses[s.body][0]
            if s.point_identifier and poses is not None:
                _check_applied_side(xml_path, s, force, point, poses)
            loads.append(GlobalPointForce(body, point, force, name=s.name))
        if s.torque_identifier:
            torque = column(s.torque_identifier, "z")
            loads.append(PureMoment(body, torque, name=s.name + ".torque"))
    return loads


#: :func:`_check_applied_side` refuses a force whose point lies this much nearer (as a fraction)
#: the applied body's mirror than the body itself, and at least :data:`_SIDE_MIN_DISTANCE_M` away
_SIDE_RATIO = 0.5
_SIDE_MIN_DISTANCE_M = 0.25


def _check_applied_side(xml_path: Path, s: ExternalForceSpec, force: np.ndarray,
                        point: np.ndarray, poses: Mapping[str, tuple[np.ndarray, np.ndarray]]
                        ) -> None:
    """Refuse an external force applied to a sided body (``calcn_r``) whose point lies, over
    its loaded frames, much nearer the other side's body (``calcn_l``) than its own: the
    ExternalLoads' ``applied_to_body`` swapped between the feet (each plate's force then acts
    on the foot in the air; subject01's swapped: 0.46 m from its body, 0.19 m from the other,
    against 0.19 m and 0.46 m as shipped, and reserves of 70 % of the ankle moment).

    Raises:
        DataError: naming the force, both bodies and their median distances.
    """
    from fccf.motion.io import LOADED_FORCE_N

    b = s.body
    mirror = (b[:-2] + ("_l" if b.endswith("_r") else "_r")) if b[-2:] in ("_r", "_l") else None
    if mirror is None or mirror not in poses or b not in poses:
        return
    on = np.linalg.norm(force, axis=1) > LOADED_FORCE_N  # (the splined loads: finite)
    if not on.any():
        return
    d_own = float(np.median(np.linalg.norm(point[on] - poses[b][0][on], axis=1)))
    d_other = float(np.median(np.linalg.norm(point[on] - poses[mirror][0][on], axis=1)))
    if d_own > _SIDE_MIN_DISTANCE_M and d_other < _SIDE_RATIO * d_own:
        raise DataError(
            f"{xml_path}: ExternalForce {s.name!r} is applied to {b!r}, but its point "
            f"({s.point_identifier}x, y) lies {d_own:.3g} m from {b!r} and {d_other:.3g} m "
            f"from {mirror!r} (medians over its {int(on.sum())} frames with a force above "
            f"{LOADED_FORCE_N:g} N): applied_to_body swapped between the sides? (a plate's "
            "force goes to the foot standing on it)")


# ============================================================================ coordinates
def _opensim_pad(x: np.ndarray, pad: int) -> np.ndarray:
    """OpenSim's ``Signal::Pad``: reflect and negate about both end samples; ``(n + 2 pad, ...)``
    from ``(n, ...)``."""
    if pad <= 0:
        return x
    head = 2.0 * x[0] - x[pad:0:-1]
    tail = 2.0 * x[-1] - x[-2 : -2 - pad : -1]
    return np.concatenate([head, x, tail], axis=0)


def _opensim_lowpass_iir(x: np.ndarray, dt: float, fc: float) -> np.ndarray:
    """OpenSim's ``Signal::LowpassIIR``: 3rd-order Butterworth (bilinear, prewarped), forward
    then backward, the first three samples of each pass copied from its input; ``x: (n, m)``."""
    from scipy.signal import lfilter

    fs = 1.0 / dt
    if fc >= 0.5 * fs:
        fc = 0.49 * fs
    wa = math.tan(2.0 * math.pi * fc * dt / 2.0)
    wa2, wa3 = wa * wa, wa**3
    den = (wa + 1.0) * (wa2 + wa + 1.0)
    a = np.array([wa3, 3 * wa3, 3 * wa3, wa3]) / den
    b = np.array([1.0, (3 * wa3 + 2 * wa2 - 2 * wa - 3) / den,
                  (3 * wa3 - 2 * wa2 - 2 * wa + 3) / den, (wa - 1) * (wa2 - wa + 1) / den])

    def one_pass(s: np.ndarray) -> np.ndarray:
        out = np.empty_like(s)
        out[:3] = s[:3]
        # direct-form-II-transposed state holding the 3 copied samples as past inputs and
        # outputs (what scipy.signal.lfiltic computes), for all columns at once
        zi = np.zeros((3,) + s.shape[1:])
        for k in range(3):
            for m in range(k + 1, 4):
                zi[k] += a[m] * s[2 - (m - k - 1)] - b[m] * s[2 - (m - k - 1)]
        out[3:] = lfilter(a, b, s[3:], axis=0, zi=zi)[0]
        return out

    return one_pass(one_pass(x)[::-1])[::-1]


def _natural_quintic(t: np.ndarray, y: np.ndarray) -> BSpline:
    """Interpolating natural quintic spline (3rd and 4th derivatives zero at the ends): OpenSim's
    ``GCVSpline`` of degree 5 with zero error variance."""
    bc = [(3, np.zeros(y.shape[1:])), (4, np.zeros(y.shape[1:]))]
    return make_interp_spline(t, y, k=5, bc_type=(bc, bc))


def opensim_coordinate_splines(
    time: np.ndarray, values: np.ndarray, *, cutoff_hz: float | None, in_degrees_columns=None
) -> tuple[np.ndarray, BSpline]:
    """Coordinates processed as OpenSim's InverseDynamicsTool does (opensim-core
    ``InverseDynamicsTool::run``, ``Storage::pad``/``lowpassIIR``, ``Signal::LowpassIIR``,
    ``GCVSplineSet``), for ``values: (n, m)`` at ``time: (n,)`` (in the file's units):

    1. pad by ``n // 2`` samples at each end, reflected and negated about the end samples (time
       too);
    2. if the padded times are not uniform to 2.2e-16 s (min step vs mean step), resample at the
       smallest step from the first padded time (t += dt, as OpenSim accumulates) with the
       interpolating natural quintic spline;
    3. 3rd-order Butterworth IIR at ``cutoff_hz``, forward and backward, first 3 samples of each
       pass unfiltered;
    4. interpolating natural quintic splines (GCVSpline degree 5, error variance 0) through the
       result; the tool evaluates them and their derivatives at the processed storage times.

    Without ``cutoff_hz`` (None or < 0) steps 1-3 are skipped. Returns the processed times
    ``(n',)`` and one spline of all columns (``(n', m)`` values).

    Args:
        time: sample times ``(n,)``, s.
        values: samples ``(n, m)`` (the file's units).
        cutoff_hz: cut-off of the IIR filter, Hz; None or < 0: no padding nor filtering.
        in_degrees_columns: not used (the values are processed in the units given; converting
            degrees is the caller's).
    """
    t = np.asarray(time, float)
    y = np.asarray(values, float)
    if cutoff_hz is not None and cutoff_hz >= 0:
        pad = t.shape[0] // 2
        t = _opensim_pad(t, pad)
        y = _opensim_pad(y, pad)
        steps = np.diff(t)
        dtmin = float(steps.min())
        avg = (t[-1] - t[0]) / (t.shape[0] - 1)
        if avg - dtmin > 2.220446049250313e-16:
            sp = _natural_quintic(t, y)
            # t0, t0 + dt, (t0 + dt) + dt, ... up to the last padded time, summed one step
            # after the other as OpenSim does (numpy's accumulate adds in sequence)
            steps = np.full(int((t[-1] - t[0]) / dtmin) + 4, dtmin)
            steps[0] = t[0]
            acc = np.add.accumulate(steps)
            if not acc[-1] > t[-1]:  # pragma: no cover (4 steps beyond the estimate)
                raise DataError(f"cannot resample the padded times at {dtmin} s")
            t = acc[: int(np.searchsorted(acc, t[-1], side="right"))]
            y = sp(t)
        y = _opensim_lowpass_iir(y, dtmin, float(cutoff_hz))
    return t, _natural_quintic(t, y)


# ============================================================================ inverse dynamics
@dataclass
class OsimInverseDynamics:
    """Result of :func:`inverse_dynamics_from_ik`.

    ``generalized_forces`` has a ``time`` column then one column per coordinate named as
    OpenSim's InverseDynamicsTool names them (``<coordinate>_moment`` N·m for rotational,
    ``<coordinate>_force`` N for translational coordinates); ``coordinates`` / ``speeds`` /
    ``accelerations`` are the processed coordinate values (rad, m) and derivatives at the frames.
    """

    t: np.ndarray
    generalized_forces: pd.DataFrame
    coordinates: pd.DataFrame
    speeds: pd.DataFrame
    accelerations: pd.DataFrame
    fccf: OsimFccfModel
    result: InverseDynamicsResult
    filter: str
    lowpass_hz: float | None
    timings_s: dict[str, float]
    #: the bodies' forward kinematics at the frames: ``(tf, dtf)`` as
    #: :meth:`OsimFccfModel.body_jacobians` (``dtf`` empty unless ``jacobians=True``)
    body_kinematics: tuple[dict, dict] | None = field(default=None, repr=False)
    #: how q̈ was taken (``accelerations`` of :func:`inverse_dynamics_from_ik`)
    accelerations_from: str = "spline"
    _reuse: tuple | None = field(default=None, repr=False, compare=False)

    def with_accelerations(self, accelerations: str) -> OsimInverseDynamics:
        """The same frames' inverse dynamics with q̈ taken the other way (``"spline"`` or
        ``"speeds_spline"``, see :func:`inverse_dynamics_from_ik`): the positions, velocities,
        the factorisation of Φ_q and the external loads reused, only q̈ and the multipliers
        computed again — the numbers a new call with these ``accelerations`` gives. Leaves the
        model's motion prescribed with the new q̈."""
        if accelerations not in ("spline", "speeds_spline"):
            raise DataError(f"unknown accelerations {accelerations!r} (use 'spline' or "
                            "'speeds_spline')")
        if accelerations == self.accelerations_from or self._reuse is None:
            if accelerations == self.accelerations_from:
                return self
            raise DataError("this inverse dynamics result keeps nothing to reuse")
        needed, coord, spline, d1, ts, kin, loads = self._reuse
        fm, t = self.fccf, self.t
        tm: dict[str, float] = {}
        t0 = _time.perf_counter()
        d2 = _second_derivative(spline, d1, ts, accelerations)
        _set_motion(fm, needed, spline, d1, d2)
        qdd_fccf = solve_accelerations(fm.model, kin.q, kin.qd, t)
        tm["kinematics"] = _time.perf_counter() - t0
        t1 = _time.perf_counter()
        res = inverse_dynamics(fm.model, kin.q, kin.qd, qdd_fccf, t, loads=loads,
                               kinematics=kin)
        tm["inverse_dynamics"] = _time.perf_counter() - t1
        qv, qd = spline(t), d1(t)
        return _id_result(fm, t, needed, coord, qv, qd, d2(t), res, self.filter,
                          self.lowpass_hz, tm, self.body_kinematics, accelerations,
                          (spline, d1, ts, kin, loads))

    def to_sto(self, path: str | os.PathLike[str]) -> Path:
        """Write the generalized forces as OpenSim's ``.sto`` (see write_inverse_dynamics_sto)."""
        return write_inverse_dynamics_sto(path, self.generalized_forces)


def write_inverse_dynamics_sto(path: str | os.PathLike[str], table: pd.DataFrame) -> Path:
    """Write generalized forces as an OpenSim storage file (``inDegrees=no``), table name
    ``Inverse Dynamics Generalized Forces`` as OpenSim's tool writes it.

    Args:
        path: the ``.sto`` file to write.
        table: ``time`` column (s) then the generalized forces (N·m or N), as
            :attr:`OsimInverseDynamics.generalized_forces`.

    Returns:
        The path written.
    """
    from fccf.motion.io import write_sto

    return write_sto(path, table, in_degrees=False, name="Inverse Dynamics Generalized Forces")


class _SplineCache:
    """All coordinates' splines (value, first, second derivative) evaluated once per set of
    times and order: the drivers of one evaluation ask for the same times column by column."""

    def __init__(self, splines: tuple[BSpline, BSpline, BSpline]) -> None:
        self.splines = splines
        self.last: list[tuple[np.ndarray, np.ndarray] | None] = [None, None, None]

    def __call__(self, t: np.ndarray, order: int) -> np.ndarray:
        t = np.atleast_1d(np.asarray(t, float))
        hit = self.last[order]
        if hit is not None and hit[0].shape == t.shape and np.array_equal(hit[0], t):
            return hit[1]
        v = np.asarray(self.splines[order](t), float).reshape(t.shape[0], -1)
        self.last[order] = (t.copy(), v)
        return v


def _id_label(c: OsimCoordinate) -> str:
    return c.name + ("_moment" if c.motion == "rotational" else "_force")


def inverse_dynamics_from_ik(
    model_path: str | os.PathLike[str] | OsimFccfModel,
    ik_path: str | os.PathLike[str],
    external_loads_path: str | os.PathLike[str] | None = None,
    *,
    lowpass_hz: float | None = 6.0,
    filter: str = "opensim",
    time_range: tuple[float, float] | None = None,
    accelerations: str = "spline",
    jacobians: bool = False,
    locked: str = "ik",
) -> OsimInverseDynamics:
    """Inverse dynamics of an OpenSim model on its IK coordinates and external loads.

    ``locked="ik"`` (default): a locked coordinate follows its IK column, as OpenSim's
    InverseDynamicsTool does (it ignores the lock; the default value only where the file has no
    column). ``"default"``: locked coordinates are held at their default values (q̇ = q̈ = 0), as
    OpenSim's StaticOptimization does (its AnalyzeTool assembles the model, which the lock's
    constraint pins at the default); a warning says when the IK file moves one.

    ``filter="opensim"``: the coordinates are processed as OpenSim's InverseDynamicsTool does
    (:func:`opensim_coordinate_splines`: padding, 3rd-order IIR Butterworth forward and backward at
    ``lowpass_hz``, natural quintic splines) and the frames are the processed storage's times in
    ``time_range`` (the tool's choice: from the last sample at or before the start time to the last
    at or before the end time). ``filter="fccf"``: :func:`fccf.motion.signal.lowpass` (2nd-order
    Butterworth, zero lag, dual-pass corrected cut-off) and the package's quintic interpolating
    splines, frames at the IK samples in ``time_range``. ``lowpass_hz=None`` disables filtering.
    Angles of a ``.mot`` with ``inDegrees=yes`` are converted to rad (rotational coordinates only).

    ``accelerations="spline"`` (default): q̈ is the coordinate spline's second derivative, as
    OpenSim's InverseDynamicsTool. ``"speeds_spline"``: q̈ is the derivative of a second
    interpolating natural quintic spline through the speeds q̇ sampled at the spline's knots, as
    OpenSim's AnalyzeTool prepares the states for StaticOptimization (``formCompleteStorages``
    builds q̇ from ``GCVSplineSet(5, q)``, ``StaticOptimization::begin`` differentiates
    ``GCVSplineSet(5, states)``).

    ``jacobians=True`` also keeps the bodies' forward-kinematics derivatives about every
    coordinate in ``body_kinematics`` (:meth:`OsimFccfModel.body_jacobians` at the frames; the
    static optimisation's muscle paths and actuators reuse them).

    Args:
        model_path: the ``.osim`` file (read with :func:`read_osim`, strict), or a model already
            built by :func:`build_fccf_model` (its motion is replaced).
        ik_path: the IK coordinates ``.mot`` (time s; angles rad, or deg with ``inDegrees=yes``;
            translations m); every unlocked coordinate of the model must be a column.
        external_loads_path: OpenSim ExternalLoads ``.xml`` (its GRF data file is read from
            it), or None for no external loads.
        lowpass_hz: cut-off, Hz, or None (above).
        filter: ``"opensim"`` or ``"fccf"`` (above).
        time_range: ``(start, end)`` s of the frames, or None for the whole ``.mot``; within
            the ``.mot``'s times (to one sample, beyond half a sample with a warning), else a
            :class:`DataError`.
        accelerations: ``"spline"`` or ``"speeds_spline"`` (above).
        jacobians: also keep the bodies' forward-kinematics derivatives (above).
        locked: ``"ik"`` or ``"default"`` (above).

    Returns:
        The generalized forces per frame, the processed coordinates and the FCCF result.

    Raises:
        DataError: a model coordinate missing from the ``.mot``, a GRF column missing, a body of the
            ExternalLoads absent from the model, an unknown filter; ModelFileError: see
            :func:`read_osim`.
    """
    from fccf.motion.io import read_storage
    from fccf.motion.signal import lowpass

    tm: dict[str, float] = {}
    t0 = _time.perf_counter()
    if isinstance(model_path, OsimModel):
        raise DataError("inverse_dynamics_from_ik takes the .osim path or build_fccf_model(...)'s "
                        f"result, not read_osim(...)'s ({model_path.source}): pass "
                        "build_fccf_model(model)")
    fm = model_path if isinstance(model_path, OsimFccfModel) else build_fccf_model(
        read_osim(model_path)
    )
    tm["model"] = _time.perf_counter() - t0
    passive = [f"{tag} {name!r}" for tag, name in force_set_components(fm)
               if not tag.endswith("Actuator")]
    if passive:  # (OpenSim's InverseDynamicsTool applies them: its moments would differ)
        warnings.warn(f"{fm.osim.source}: the ForceSet's {', '.join(passive)} "
                      f"{'is' if len(passive) == 1 else 'are'} not modelled: the inverse "
                      "dynamics applies no such force (OpenSim's tool does)", UserWarning,
                      stacklevel=2)
    if filter not in ("opensim", "fccf"):
        raise DataError(f"unknown filter {filter!r} (use 'opensim' or 'fccf')")
    if accelerations not in ("spline", "speeds_spline"):
        raise DataError(f"unknown accelerations {accelerations!r} (use 'spline' or "
                        "'speeds_spline')")
    t1 = _time.perf_counter()
    table = read_storage(ik_path)
    ik_path = Path(ik_path)
    cols = table.index()
    if "time" not in cols:
        raise DataError(f"{ik_path}: no 'time' column")
    osim = fm.osim
    if locked not in ("ik", "default"):
        raise DataError(f"unknown locked {locked!r} (use 'ik' or 'default')")
    needed = [c for c in osim.coordinates if not osim.coordinates[c].locked
              or (locked == "ik" and c in cols)]
    check_ik_columns(table, osim, needed)
    raw_t = table.data[:, cols["time"]]
    if raw_t.shape[0] < 2:  # (numpy's "zero-size array" or an IndexError had said it)
        raise DataError(f"{ik_path}: {raw_t.shape[0]} data row{'s' * (raw_t.shape[0] != 1)}: "
                        "inverse dynamics needs a motion of at least 2 rows (its velocities "
                        "and accelerations)")
    vals = (table.data[:, [cols[c] for c in needed]] if needed
            else (0.0 * raw_t)[:, None])
    deg = table.in_degrees
    rot = np.array([osim.coordinates[c].motion == "rotational" for c in needed] or [False])
    check_ik_coordinates(table, needed, vals, rot, raw_t)
    _check_coupled_columns(table, osim, ik_path)
    lo, hi = (raw_t[0], raw_t[-1]) if time_range is None else map(float, time_range)
    if lo > hi:
        raise DataError(f"time_range {time_range} is empty")
    check_lowpass(raw_t, lowpass_hz, filter, ik_path)
    def moved(c: str, value: float, rotational: bool, rows: np.ndarray | slice
              ) -> np.ndarray | None:
        """The IK file's column of ``c`` (rad where rotational) over ``rows`` when it moves
        away from ``value``, the value the package holds it at; else None."""
        col = table.data[rows, cols[c]]
        col = np.deg2rad(col) if deg and rotational else col
        if col.size and np.isfinite(col).all() and \
                np.abs(col - value).max() > 1e-6 * max(1.0, abs(value)):
            return col
        return None

    for c in osim.coordinates:  # a locked coordinate held at its default: say when the IK
        if osim.coordinates[c].locked and c in cols and c not in needed:  # moves it
            dv = osim.coordinates[c].default_value
            col = moved(c, dv, osim.coordinates[c].motion == "rotational", slice(None))
            if col is not None:
                warnings.warn(
                    f"{ik_path}: coordinate {c!r} is locked in model {osim.source}: held at its "
                    f"default {dv:g}, as OpenSim's StaticOptimization holds it, while the IK "
                    f"file's column spans {col.min():g} to {col.max():g} (OpenSim's "
                    "InverseDynamicsTool follows the IK values)", UserWarning, stacklevel=2)
    held = osim.projection.held if osim.projection is not None else {}
    inside = (raw_t >= lo - 1e-12) & (raw_t <= hi + 1e-12)  # (the frames analysed)
    for c, hv in held.items():  # a coordinate the projection holds, moved by the IK file
        if c in cols:
            col = moved(c, hv, osim.projection.held_motion.get(c) == "rotational", inside)
            if col is not None:
                warnings.warn(
                    f"{ik_path}: coordinate {c!r} is held at {hv:g} by the planar projection of "
                    f"{osim.source}, while the IK file's column spans {col.min():g} to "
                    f"{col.max():g} (OpenSim's tools follow it: where it moves, their inverse "
                    "dynamics differ)", UserWarning, stacklevel=2)
    check_time_range(raw_t, (lo, hi), ik_path)
    if filter == "opensim":
        ts, spline = opensim_coordinate_splines(raw_t, vals, cutoff_hz=lowpass_hz)
        if deg:
            spline = BSpline(spline.t, np.where(rot, np.deg2rad(spline.c), spline.c), spline.k)
        first = max(raw_t[0], lo)  # (the data's span, not the padded storage's)
        last = min(raw_t[-1], hi)
        i0 = max(int(np.searchsorted(ts, first, side="right")) - 1, 0)
        i1 = max(int(np.searchsorted(ts, last, side="right")) - 1, 0)
        t = ts[i0 : i1 + 1]
    else:
        v = np.where(rot, np.deg2rad(vals), vals) if deg else vals
        if lowpass_hz is not None and lowpass_hz > 0:
            rate = (raw_t.shape[0] - 1) / (raw_t[-1] - raw_t[0])
            v = lowpass(v, rate_hz=rate, cutoff_hz=float(lowpass_hz), label=str(ik_path))
        spline = make_interp_spline(raw_t, v, k=5)
        ts = raw_t
        t = raw_t[(raw_t >= lo - 1e-12) & (raw_t <= hi + 1e-12)]
    if t.size == 0:
        raise DataError(f"{ik_path}: no frames in time_range {time_range}")
    d1 = spline.derivative(1)
    d2 = _second_derivative(spline, d1, ts, accelerations)
    _set_motion(fm, needed, spline, d1, d2)
    tm["coordinates"] = _time.perf_counter() - t1
    t2 = _time.perf_counter()
    # the coordinates at the frames by the motion's own cache (the drivers ask for the same)
    qv, qd, qdd = (fm._motion_table[0](t, order) for order in range(3))
    coord = {c: qv[:, k] for k, c in enumerate(needed)}
    for c in osim.coordinates:
        coord.setdefault(c, np.full(t.shape[0], osim.coordinates[c].default_value))
    # one forward pass: the FCCF guess and the poses of loads expressed in bodies
    body_kin = fm.body_jacobians(coord) if jacobians else (fm.body_transforms(coord), {})
    guess = fm._q_from_transforms(body_kin[0])
    kin = analyse_kinematics(fm.model, t, q_guess=guess)
    tm["kinematics"] = _time.perf_counter() - t2
    t3 = _time.perf_counter()
    loads = [] if external_loads_path is None else _external_loads(
        fm, Path(external_loads_path), t, coord, body_kin[0]
    )
    tm["loads"] = _time.perf_counter() - t3
    t4 = _time.perf_counter()
    res = inverse_dynamics(fm.model, kin.q, kin.qd, kin.qdd, t, loads=loads, kinematics=kin)
    tm["inverse_dynamics"] = _time.perf_counter() - t4
    return _id_result(fm, t, needed, coord, qv, qd, qdd, res, filter, lowpass_hz, tm, body_kin,
                      accelerations, (spline, d1, ts, kin, loads))


def check_lowpass(times: np.ndarray, lowpass_hz: float | None, filter: str,
                  path: str | os.PathLike[str]) -> None:
    """``lowpass_hz`` between 0 and the Nyquist frequency of the IK file ``path`` (``times``: its
    time column, over the whole file): None, or for OpenSim's filter a negative cut-off, is no
    filtering (0 or beyond the Nyquist frequency had run with OpenSim's filter, and given forces
    of 5e3-7e4 N).

    Raises:
        DataError: naming the file, the cut-off and the Nyquist frequency.
    """
    if lowpass_hz is None or (filter != "fccf" and lowpass_hz < 0):
        return
    times = np.asarray(times, float)
    nyquist = 0.5 * (times.shape[0] - 1) / (times[-1] - times[0]) if times.shape[0] > 1 \
        else np.inf
    if not 0.0 < float(lowpass_hz) < nyquist:
        raise DataError(f"{path}: lowpass_hz = {lowpass_hz!r} Hz must be between 0 and the IK "
                        f"data's Nyquist frequency {nyquist:.4g} Hz (None"
                        + (", or a negative value as OpenSim's," if filter == "opensim"
                           else "") + " for no filtering)")


def check_time_range(times: np.ndarray, time_range: tuple[float, float],
                     path: str | os.PathLike[str]) -> None:
    """``time_range = (start, end)`` s within the times of the IK file ``path`` (``times``: its
    time column), to one sample: frames only where there are data (beyond them the
    coordinates would be the filter's padding, OpenSim's, extrapolated: moments of 1e9 N·m that
    no check had caught). An end (or start) more than half a sample and at most one sample
    beyond the data is a warning, the frames ending (starting) at the data's: OpenSim's own
    setups give such ranges (gait2392's static optimisation, 0.5–2 s on RRA kinematics of
    0.5–1.999 s), and its tools take the data's span.

    Raises:
        DataError: naming the file, the range and the data's times.
    """
    lo, hi = float(time_range[0]), float(time_range[1])
    dt = float(np.median(np.diff(times))) if times.shape[0] > 1 else 0.0
    one = dt * (1.0 + 1e-9)
    if not (times[0] - one <= lo and hi <= times[-1] + one):
        raise DataError(f"{path}: time_range ({lo:g}, {hi:g}) s reaches outside the IK data's "
                        f"times ({times[0]:g} to {times[-1]:g} s); give a range within them")
    past = [f"{what} {v:g} s is {abs(v - edge) / dt:.2g} sample(s) {side} the data's "
            f"{edge:g} s" for what, v, edge, side in (
                ("start", lo, float(times[0]), "before"), ("end", hi, float(times[-1]), "after"))
            if abs(v - edge) > 0.5 * dt and (v < edge if what == "start" else v > edge)]
    if past:
        warnings.warn(f"{path}: time_range ({lo:g}, {hi:g}) s: {'; '.join(past)}: the frames "
                      "keep to the data's span, as OpenSim's tools do", UserWarning,
                      stacklevel=3)


def _second_derivative(spline: BSpline, d1: BSpline, ts: np.ndarray, accelerations: str
                       ) -> BSpline:
    """q̈ as :func:`inverse_dynamics_from_ik` takes it (``accelerations``)."""
    if accelerations == "spline":
        return spline.derivative(2)
    return _natural_quintic(ts, d1(ts)).derivative(1)


def _set_motion(fm: OsimFccfModel, needed: list[str], spline: BSpline, d1: BSpline,
                d2: BSpline) -> None:
    cache = _SplineCache((spline, d1, d2))
    fm.set_motion({
        c: tuple((lambda tt, k=k, o=o: cache(tt, o)[:, k]) for o in range(3))
        for k, c in enumerate(needed)
    }, move_locked=True)  # (needed holds a locked coordinate only when it is to move)
    fm._motion_table = (cache, {c: k for k, c in enumerate(needed)})


def _id_result(fm: OsimFccfModel, t: np.ndarray, needed: list[str],
               coord: dict[str, np.ndarray], qv: np.ndarray, qd: np.ndarray, qdd: np.ndarray,
               res: InverseDynamicsResult, filter: str, lowpass_hz: float | None,
               tm: dict[str, float], body_kin: tuple, accelerations: str, reuse: tuple
               ) -> OsimInverseDynamics:
    osim = fm.osim
    gf = fm.generalized_forces(res, coord)
    labels = ["time"] + [_id_label(osim.coordinates[c]) for c in fm.tree_coordinates]
    gf_table = np.column_stack([t] + [gf[c] for c in fm.tree_coordinates])

    columns = pd.Index(["time", *needed])  # one Index for the three tables

    def frame(a: np.ndarray) -> pd.DataFrame:  # one block: cheaper than a dict of columns
        return pd.DataFrame(np.column_stack([t, a[:, : len(needed)]]), columns=columns,
                            copy=False)

    return OsimInverseDynamics(
        t=t,
        generalized_forces=pd.DataFrame(gf_table, columns=pd.Index(labels), copy=False),
        coordinates=frame(qv),
        speeds=frame(qd),
        accelerations=frame(qdd),
        fccf=fm,
        result=res,
        filter=filter,
        lowpass_hz=lowpass_hz,
        timings_s=tm,
        body_kinematics=body_kin,
        accelerations_from=accelerations,
        _reuse=(needed, coord, *reuse),
    )
