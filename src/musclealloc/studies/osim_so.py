"""Static optimisation of an imported OpenSim model over all its coordinates, as OpenSim does it.

:func:`build_static_optimization` turns a planar ``.osim`` model (:mod:`fccf.bodies.osim`), its IK
``.mot``, ExternalLoads ``.xml`` and an actuator force-set file (e.g. the reserve and residual
actuators ``gait10dof_Reserve_Actuators.xml``) into one :class:`~musclealloc.allocation.problem.
AllocationProblem` over all frames: every coordinate is a balanced row (its driver multiplier
must vanish) but the locked ones, held at their default values as OpenSim's StaticOptimization
holds them, with no equation (the lock's constraint takes their load); the columns are the
model's muscles then the force set's actuators (OpenSim's order: the model's ForceSet, then the
appended file). :func:`solve_static_optimization` solves
it (``Σ |x|^p`` over all columns, any solver of :func:`musclealloc.allocation.core.allocate`) and
:func:`write_static_optimization` writes activations and forces as CSV (``time_s`` then OpenSim's
names) and as the ``.sto`` files OpenSim's StaticOptimization writes
(``<name>_StaticOptimization_activation.sto``, ``<name>_StaticOptimization_force.sto``).

What OpenSim 4.6's StaticOptimization does (opensim-core ``StaticOptimization.cpp``,
``StaticOptimizationTarget.cpp``, ``Millard2012EquilibriumMuscle.cpp``,
``MuscleFixedWidthPennationModel.cpp``, ``AnalyzeTool.cpp``, ``SimbodyEngine.cpp``; read there,
implemented independently) and ``mode="opensim"`` reproduces:

* **unknowns**: one control ``x_j`` per ScalarActuator (muscles and actuators), bounded by its
  ``min_control``/``max_control`` (a Millard muscle's default ``min_control`` is its
  ``minimum_activation``, 0.01; the reserves' ±Inf);
* **forces**: every actuator's actuation is *overridden* to ``x_j f_j``, so a muscle produces no
  passive force; ``f_j`` is an actuator's ``optimal_force`` and, with
  ``use_muscle_physiology``, a muscle's ``calcInextensibleTendonActiveFiberForce(s, 1)``: rigid
  tendon whatever the model's ``ignore_tendon_compliance``, fibre length
  ``l = sqrt((L − l_ts)² + h²)`` (``h = l_o sin α_o``), fibre velocity ``v = L̇ cos α``,
  ``f = F0 f_L(l/l_o) f_V(v/(v_max l_o)) cos φ`` — where Millard's
  ``calcActiveFiberForceAlongTendon`` takes ``φ`` from ``calcPennationAngle`` called with the
  *normalised* fibre length, ``sin φ = h / (l/l_o)`` (h in metres over a number near 1), so
  ``cos φ`` is nearly 1 instead of ``cos α = (L − l_ts)/l``; zero force when
  ``l <= max(0.4441 l_o, h / sin(acos 0.1))`` (Millard's minimum fibre length);
* **dynamics**: accelerations of the unconstrained coordinates must equal the targets, which the
  AnalyzeTool builds as the derivative of a quintic spline through the speeds, themselves the
  derivative of the quintic spline of the (filtered) coordinates
  (``accelerations="speeds_spline"`` of :func:`fccf.bodies.osim.inverse_dynamics_from_ik`). The
  constraints are linear in ``x``; matching accelerations is matching generalized forces, so the
  rows here are ``Σ_j τ_j x_j = τ_ID`` (τ_ID the inverse dynamics with those accelerations);
* **cost**: ``Σ_j |x_j|^p`` over all actuators, muscles and reserves alike, weight 1
  (``activation_exponent`` p); IPOPT from ``x = 0`` every frame.

``mode="package"`` is the package's own default: the muscle force is ``F = a f_ce + f_pe`` with
the passive fibre force ``f_pe = F0 f_PE(l/l_o) cos α`` kept (the muscle really carries it, and it
changes the net moments the active forces must supply, at the knee and hip in late swing),
``cos α = (L − l_ts)/l`` in both (the physical projection on the tendon), and q̈ the
coordinate spline's second derivative (the InverseDynamicsTool's).

Infinite control bounds (OpenSim's ±Inf) are replaced by ``±B`` with ``B`` a bound that cannot
bind: ``B = 2 max_k ‖x̂_k‖_1 + 1`` for a feasible ``x̂`` of every frame that has one (the
bounded columns at their bound nearest 0, the unbounded ones solving the rest by least squares;
where they cannot, a linear program over all the columns: :func:`_feasible_points`) in the
1-norm: for every p >= 1 an optimum has ``max_j |x_j| <= ‖x‖_p <= ‖x̂‖_p <= ‖x̂‖_1``, so the
stand-in never binds. The solve checks that no column ends at ``±B``.

Shapes: frames first; activations/controls ``(n_frames, n_columns)``; generalized forces per
unit control ``(n_frames, n_columns, n_coordinates)`` N·m or N, coordinates in OpenSim's
multibody-tree order (the ID output's).
"""

from __future__ import annotations

import os
import warnings
import xml.etree.ElementTree as ET
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pandas as pd

from fccf.bodies.osim import (
    OsimFccfModel,
    OsimInverseDynamics,
    OsimModel,
    build_fccf_model,
    enabled,
    force_set_components,
    inverse_dynamics_from_ik,
    merge_defaults,
    read_osim,
)
from musclealloc.allocation.core import allocate
from musclealloc.allocation.problem import AllocationProblem
from musclealloc.allocation.solution import AllocationResult
from musclealloc.exceptions import AllocationError, MuscleError
from musclealloc.muscles.millard import (
    Millard2012Curves,
    active_force_length_curve,
    fiber_force_length_curve,
    force_velocity_curve,
)
from musclealloc.muscles.osim import OsimMusclePaths, read_osim_muscles
from musclealloc.muscles.osim_curves import DeGrooteFregly2016Curves, Thelen2003Curves

__all__ = [
    "OsimActuator",
    "read_actuators",
    "actuator_generalized_forces",
    "MillardMuscleSettings",
    "MuscleSettings",
    "MUSCLE_TYPES",
    "muscle_settings",
    "millard_settings",
    "StaticOptimizationStudy",
    "build_static_optimization",
    "check_static_optimization",
    "planar_actuators",
    "coupled_actuator_error",
    "solve_static_optimization",
    "StaticOptimizationResult",
    "StaticOptimizationOutput",
    "write_static_optimization",
    "MODES",
]

#: Accepted ``mode`` values of :func:`build_static_optimization`.
MODES: tuple[str, ...] = ("opensim", "package")
#: Moment arms below this (m) are rounding of the chain rule (<= 3e-16 m; e.g. about the pelvis
#: coordinates, where every muscle's is exactly zero; the smallest real one of gait10dof18musc is
#: 4e-4 m) and are set to zero, so that the rows and columns split into independent blocks.
ARM_ZERO = 1e-12


# ============================================================================ actuators
@dataclass(frozen=True)
class OsimActuator:
    """A CoordinateActuator, PointActuator or TorqueActuator of a force-set file (SI units).

    ``kind`` is the XML tag; ``coordinate`` (CoordinateActuator); ``body``, ``point (3,)``,
    ``point_is_global``, ``direction (3,)``, ``force_is_global`` (PointActuator); ``body``,
    ``body_b``, ``axis (3,)``, ``torque_is_global`` (TorqueActuator)."""

    name: str
    kind: str
    optimal_force: float
    min_control: float
    max_control: float
    coordinate: str | None = None
    body: str | None = None
    body_b: str | None = None
    point: tuple[float, float, float] = (0.0, 0.0, 0.0)
    point_is_global: bool = False
    direction: tuple[float, float, float] = (0.0, 0.0, 0.0)
    force_is_global: bool = False
    axis: tuple[float, float, float] = (0.0, 0.0, 1.0)
    torque_is_global: bool = True


def _text(el: ET.Element, tag: str) -> str | None:
    c = el.find(tag)
    return None if c is None or c.text is None else c.text.strip()


def _float(el: ET.Element, tag: str, where: str, default: float) -> float:
    t = _text(el, tag)
    if t is None:
        return default
    try:
        return float(t.replace("Inf", "inf"))
    except ValueError:
        raise MuscleError(f"{where}: <{tag}> is not a number: {t!r}") from None


def _vec(el: ET.Element, tag: str, where: str, default: tuple) -> tuple[float, float, float]:
    t = _text(el, tag)
    if t is None:
        return default
    try:
        v = tuple(float(x) for x in t.split())
    except ValueError:
        v = ()
    if len(v) != 3:
        raise MuscleError(f"{where}: <{tag}> must be 3 numbers, got {t!r}")
    return v  # type: ignore[return-value]


def _bool(el: ET.Element, tag: str, default: bool) -> bool:
    t = _text(el, tag)
    return default if t is None else t.lower() in ("true", "1", "yes")


_ACTUATOR_TAGS = ("CoordinateActuator", "PointActuator", "TorqueActuator")


def read_actuators(path: str | os.PathLike[str]) -> list[OsimActuator]:
    """The enabled actuators of an OpenSim force-set file (``<ForceSet><objects>``, or an
    OpenSim 1.x ``<ActuatorSet>`` as OpenSim 4 converts it), in file order. Other force types
    (muscles, springs, ...) raise :class:`MuscleError` naming the file and the element; so does
    a missing coordinate or body.

    Args:
        path: the force-set XML file (e.g. a reserve-actuators file).
    """
    path = Path(path)
    try:
        root = ET.parse(path).getroot()
    except (OSError, ET.ParseError) as exc:
        raise MuscleError(f"{path}: cannot read the force-set file: {exc}") from None
    old = root if root.tag == "ActuatorSet" else root.find("ActuatorSet")
    if old is not None and root.find("ForceSet") is None:
        return _old_actuators(old, str(path))
    fs = root.find("ForceSet") if root.tag != "ForceSet" else root
    objects = fs.find("objects") if fs is not None else None
    if objects is None:
        raise MuscleError(f"{path}: no <ForceSet><objects>")
    merge_defaults(fs, fs.find("defaults"))  # (OpenSim 4's reading of the file's <defaults>)
    return _actuators_of(objects, str(path))


def _old_actuators(el: ET.Element, source: str) -> list[OsimActuator]:
    """The actuators of an OpenSim 1.x ``<ActuatorSet>`` (Hamner's ``Actuators_RRA.xml``), as
    OpenSim 4 converts them when it reads the file: a ``GeneralizedForce`` is a
    CoordinateActuator; a ``Force`` from ``body_A`` (the ground) on ``body_B`` a PointActuator
    on ``body_B`` at ``point_B`` (its frame) along ``−direction_A`` (ground axes); a ``Torque``
    a TorqueActuator on ``body_B`` (bodyA) against ``body_A`` (bodyB) about ``−direction_A``
    (ground axes). Controls unbounded; an ``optimal_force`` left out is 1, as OpenSim 4 takes it
    (not the ``<defaults>`` entry's: a warning says so where they differ). A Force or Torque
    whose ``body_A`` is not the ground is refused."""
    defaults = {d.tag: _float(d, "optimal_force", f"{source}: defaults {d.tag}", 1.0)
                for d in (el.find("defaults") if el.find("defaults") is not None else ())
                if isinstance(d.tag, str)}
    objects = el.find("objects")
    out: list[OsimActuator] = []
    unset: list[str] = []
    for a in objects if objects is not None else ():
        if not isinstance(a.tag, str):
            continue
        name = a.get("name", "")
        where = f"{source}: {a.tag} {name!r}"
        if _text(a, "optimal_force") is None and defaults.get(a.tag, 1.0) != 1.0:
            unset.append(f"{name} ({a.tag} default {defaults[a.tag]:g})")
        common = dict(name=name, optimal_force=_float(a, "optimal_force", where, 1.0),
                      min_control=-np.inf, max_control=np.inf)
        if a.tag == "GeneralizedForce":
            coord = _text(a, "coordinate")
            if not coord:
                raise MuscleError(f"{where}: no <coordinate>")
            out.append(OsimActuator(kind="CoordinateActuator", coordinate=coord, **common))
            continue
        if a.tag not in ("Force", "Torque"):
            raise MuscleError(f"{where}: unsupported actuator type of an OpenSim 1.x ActuatorSet "
                              "(supported: GeneralizedForce, Force, Torque)")
        body_a, body_b = _text(a, "body_A") or "", _text(a, "body_B") or ""
        if body_a != "ground" or not body_b:
            raise MuscleError(f"{where}: body_A {body_a!r} and body_B {body_b!r}: only a force "
                              "or torque from the ground on a body is read")
        d = tuple(-v for v in _vec(a, "direction_A", where, (1.0, 0.0, 0.0)))
        if a.tag == "Force":
            out.append(OsimActuator(kind="PointActuator", body=body_b,
                                    point=_vec(a, "point_B", where, (0.0, 0.0, 0.0)),
                                    point_is_global=False, direction=d, force_is_global=True,
                                    **common))
        else:
            out.append(OsimActuator(kind="TorqueActuator", body=body_b, body_b="ground", axis=d,
                                    torque_is_global=True, **common))
    if unset:
        warnings.warn(f"{source}: an OpenSim 1.x ActuatorSet: {', '.join(unset)} without an "
                      "optimal_force take 1 N or N·m, as OpenSim 4 reads them, not the "
                      "<defaults> entry's", UserWarning, stacklevel=3)
    return out


def model_actuators(fm: OsimFccfModel) -> list[OsimActuator]:
    """The enabled actuators (:data:`_ACTUATOR_TAGS`) of the model's own ForceSet, in file
    order: OpenSim's StaticOptimization uses them beside its actuators file
    (``replace_force_set = false``, its default), and so does
    :func:`build_static_optimization`. Muscles and other forces are not taken here.

    Args:
        fm: the model (:func:`fccf.bodies.osim.build_fccf_model`).
    """
    fs = fm.osim.model_set("ForceSet")
    objects = fs.find("objects") if fs is not None else None
    if objects is None:
        return []
    return _actuators_of(objects, f"{fm.osim.source} ForceSet", only_actuators=True)


def _actuators_of(objects: ET.Element, source: str, *,
                  only_actuators: bool = False) -> list[OsimActuator]:
    """The enabled actuators of a ``<objects>`` element (a force-set file's, or with
    ``only_actuators`` a model's ForceSet, whose muscles and springs are skipped)."""
    out: list[OsimActuator] = []
    for el in objects:
        if not isinstance(el.tag, str):
            continue
        name = el.get("name", "")
        where = f"{source}: {el.tag} {name!r}"
        if el.tag not in _ACTUATOR_TAGS:
            if only_actuators:
                continue
            raise MuscleError(f"{where}: unsupported force type (supported: "
                              f"{', '.join(_ACTUATOR_TAGS)})")
        if not enabled(el):
            continue
        common = dict(name=name, kind=el.tag,
                      optimal_force=_float(el, "optimal_force", where, 1.0),
                      min_control=_float(el, "min_control", where, -np.inf),
                      max_control=_float(el, "max_control", where, np.inf))
        if not (0 < common["optimal_force"] < np.inf):  # (NaN too)
            raise MuscleError(f"{where}: optimal_force must be a number > 0, got "
                              f"{common['optimal_force']!r}")
        lo, hi = common["min_control"], common["max_control"]
        if np.isnan(lo) or np.isnan(hi) or lo > hi or lo == np.inf or hi == -np.inf:
            raise MuscleError(f"{where}: min_control {lo!r} and max_control {hi!r} must be "
                              "min_control <= max_control (-Inf and Inf allowed)")
        if el.tag == "CoordinateActuator":
            coord = _text(el, "coordinate")
            if not coord:
                raise MuscleError(f"{where}: no <coordinate>")
            out.append(OsimActuator(**common, coordinate=coord.split("/")[-1]))
        elif el.tag == "PointActuator":
            body = _text(el, "body")
            if not body:
                raise MuscleError(f"{where}: no <body>")
            out.append(OsimActuator(
                **common, body=body.split("/")[-1],
                point=_vec(el, "point", where, (0.0, 0.0, 0.0)),
                point_is_global=_bool(el, "point_is_global", False),
                direction=_vec(el, "direction", where, (1.0, 0.0, 0.0)),
                force_is_global=_bool(el, "force_is_global", False)))
        else:
            body_a, body_b = _text(el, "bodyA"), _text(el, "bodyB")
            if not body_a:
                raise MuscleError(f"{where}: no <bodyA>")
            axis = _vec(el, "axis", where, (0.0, 0.0, 1.0))
            out.append(OsimActuator(
                **common, body=body_a.split("/")[-1],
                body_b=None if not body_b else body_b.split("/")[-1], axis=axis,
                torque_is_global=_bool(el, "torque_is_global", True)))
    return out


def coupled_actuator_error(where: str, a: OsimActuator, osim: object) -> str:
    """The message refusing a CoordinateActuator on a coordinate coupled to another by a
    CoordinateCouplerConstraint (removed from the model: its force would need the coupler's
    slope at every frame; an actuator on the independent coordinate acts instead).

    Args:
        where: the message's prefix (file and actuator).
        a: the actuator.
        osim: the model (its ``coupled``).
    """
    return (f"{where}: {osim.coupling(a.coordinate)}: an actuator on it is not taken (put it "
            f"on {osim.coupled[a.coordinate][0]!r})")


def planar_actuators(fm: OsimFccfModel, actuators: list[OsimActuator], source: str
                     ) -> tuple[list[OsimActuator], list[tuple[str, str]]]:
    """The actuators that act in the sagittal plane of the model, and ``(name, reason)`` of
    those left out. A model read planar (``planar="strict"``) takes only planar actuators: a
    TorqueActuator about an axis not along z is an error. A model projected on the plane
    (``planar="project"``) leaves out, as it leaves out the coordinates it holds, what acts
    only out of the plane: a CoordinateActuator of a held coordinate, a TorqueActuator whose axis
    has no z component (a residual MX, MY), a PointActuator along z (FZ); a TorqueActuator about
    an axis with a z component acts by that component (the projection's part of it).

    Args:
        fm: the model (its ``osim.projection``: None when read planar).
        actuators: the actuators (:func:`read_actuators`, :func:`model_actuators`).
        source: name of the force set in error messages.

    Returns:
        The actuators kept, in order, and ``(name, reason)`` of each left out.

    Raises:
        MuscleError: naming the actuator (strict reading: its axis).
    """
    proj = fm.osim.projection
    kept: list[OsimActuator] = []
    dropped: list[tuple[str, str]] = []
    for a in actuators:
        where = f"{source}: {a.kind} {a.name!r}"
        if a.kind == "TorqueActuator" and (abs(a.axis[0]) > 1e-12 or abs(a.axis[1]) > 1e-12):
            if proj is None:
                raise MuscleError(f"{where}: axis {a.axis} is not along z: out of the sagittal "
                                  "plane")
            if abs(a.axis[2]) <= 1e-12:
                dropped.append((a.name, f"a torque about {a.axis}, out of the plane"))
                continue
        if a.kind == "CoordinateActuator" and a.coordinate in fm.osim.coupled:
            raise MuscleError(coupled_actuator_error(where, a, fm.osim))
        if proj is not None and a.kind == "CoordinateActuator" and a.coordinate in proj.held:
            dropped.append((a.name, f"on {a.coordinate}, held by the projection"))
            continue
        if (proj is not None and a.kind == "PointActuator"
                and abs(a.direction[0]) <= 1e-12 and abs(a.direction[1]) <= 1e-12):
            dropped.append((a.name, f"a force along {a.direction}, out of the plane"))
            continue
        kept.append(a)
    return kept, dropped


def _pose_derivatives(fm: OsimFccfModel, val: dict[str, np.ndarray], coords: list[str],
                      kinematics: tuple | None = None):
    """Body origins/angles and their derivatives about ``coords`` (analytic:
    :meth:`fccf.bodies.osim.OsimFccfModel.body_jacobians`, or ``kinematics`` if already computed;
    columns reordered to ``coords``)."""
    tf, dtf = fm.body_jacobians(val) if kinematics is None else kinematics
    order = [fm.coordinate_names.index(c) for c in coords]
    return tf, {b: (do[:, :, order], da[:, order]) for b, (do, da) in dtf.items()}


def actuator_generalized_forces(fm: OsimFccfModel, actuators: list[OsimActuator],
                                values: dict[str, np.ndarray], coords: list[str],
                                source: str = "force set", *,
                                kinematics: tuple | None = None) -> np.ndarray:
    """Generalized force of each actuator at unit control, ``(n, n_act, len(coords))``
    (``optimal_force`` times: a CoordinateActuator's unit on its coordinate; a PointActuator's
    ``(∂p/∂q)ᵀ d`` with ``p`` the application point and ``d`` the unit direction in ground; a
    TorqueActuator's ``a_z (∂θ_A/∂q − ∂θ_B/∂q)``). ``kinematics``: ``fm.body_jacobians(values)``
    when already computed.

    Args:
        fm: the model.
        actuators: the actuators (:func:`read_actuators`).
        values: coordinate -> ``(n,)`` values (rad or m), every coordinate of the model.
        coords: the coordinates of the last axis, in that order.
        source: name of the force set in error messages.
        kinematics: the body Jacobians (above), or None.

    Returns:
        ``(n, n_act, len(coords))``: N·m on rotational, N on translational coordinates, per
        unit control.
    """
    n = len(next(iter(values.values())))
    out = np.zeros((n, len(actuators), len(coords)))
    bodies = sorted({b for a in actuators if a.kind != "CoordinateActuator"
                     for b in (a.body, a.body_b) if b and b != "ground"})
    tf = dtf = None
    if bodies:
        tf, dtf = _pose_derivatives(fm, values, coords, kinematics)
    for j, a in enumerate(actuators):
        where = f"{source}: {a.kind} {a.name!r}"
        if a.kind == "CoordinateActuator":
            if a.coordinate not in coords:
                raise MuscleError(f"{where}: coordinate {a.coordinate!r} is not in the model")
            out[:, j, coords.index(a.coordinate)] = a.optimal_force
            continue
        bodies = [a.body] + ([a.body_b] if a.body_b else [])
        for b in bodies:
            if b not in tf:
                raise MuscleError(f"{where}: body {b!r} is not in the model")
        o, ang = tf[a.body]
        do, da = dtf[a.body]
        c, s = np.cos(ang), np.sin(ang)
        if a.kind == "PointActuator":
            if a.point_is_global:
                rel = np.asarray(a.point[:2]) - o  # the body point at the global point now
            else:
                px, py = a.point[0], a.point[1]
                rel = np.stack([c * px - s * py, s * px + c * py], axis=1)
            jac = do.copy()  # (n, 2, nc)
            jac[:, 0] -= rel[:, 1:2] * da
            jac[:, 1] += rel[:, 0:1] * da
            dx, dy = a.direction[0], a.direction[1]
            if a.force_is_global:
                dg = np.broadcast_to(np.array([dx, dy]), (n, 2))
            else:
                dg = np.stack([c * dx - s * dy, s * dx + c * dy], axis=1)
            norm = float(np.linalg.norm(a.direction))
            if norm == 0:
                raise MuscleError(f"{where}: zero direction")
            out[:, j] = a.optimal_force * np.einsum("ni,nik->nk", dg, jac) / norm
        else:
            norm = float(np.linalg.norm(a.axis))
            if norm == 0:
                raise MuscleError(f"{where}: zero axis")
            az = a.axis[2] / norm
            rel = da - (dtf[a.body_b][1] if a.body_b and a.body_b != "ground" else 0.0)
            out[:, j] = a.optimal_force * az * rel
    return out


# ============================================================================ muscles
@dataclass(frozen=True)
class MillardMuscleSettings:
    """A muscle's curves and control bounds as its ``.osim`` sets them (Millard2012, Thelen2003
    or DeGrooteFregly2016: ``type``; the name is historical). ``curves`` has
    ``active_force_length``, ``force_velocity`` and ``passive_force_length``
    (:class:`~musclealloc.muscles.millard.Millard2012Curves`,
    :class:`~musclealloc.muscles.osim_curves.Thelen2003Curves`,
    :class:`~musclealloc.muscles.osim_curves.DeGrooteFregly2016Curves`)."""

    name: str
    curves: object
    min_control: float
    max_control: float
    minimum_fiber_length: float  # m, no active force at or below it (DeGroote: −inf)
    maximum_pennation_angle: float  # rad
    pennation_minimum_fiber_length: float  # m, h / sin(maximum_pennation_angle)
    type: str = "Millard2012EquilibriumMuscle"
    fiber_damping: float = 0.0  # DeGrooteFregly2016's (passive F0 · d · ṽ)


#: Muscle types whose force curves are built (:func:`muscle_settings`).
MUSCLE_TYPES: tuple[str, ...] = ("Millard2012EquilibriumMuscle", "Thelen2003Muscle",
                                 "DeGrooteFregly2016Muscle")
MuscleSettings = MillardMuscleSettings
#: curve objects (immutable) by muscle type and properties, built once per process
_CURVES: dict[tuple, object] = {}

_AFL = ("min_norm_active_fiber_length", "transition_norm_fiber_length",
        "max_norm_active_fiber_length", "shallow_ascending_slope", "minimum_value")
_FV = ("concentric_slope_at_vmax", "concentric_slope_near_vmax", "isometric_slope",
       "eccentric_slope_at_vmax", "eccentric_slope_near_vmax",
       "max_eccentric_velocity_force_multiplier", "concentric_curviness", "eccentric_curviness")
_FPE = ("strain_at_zero_force", "strain_at_one_norm_force", "stiffness_at_low_force",
        "stiffness_at_one_norm_force", "curviness")
_THELEN = ("KshapeActive", "KshapePassive", "FmaxMuscleStrain", "Af", "Flen",
           "fv_linear_extrap_threshold")
_DEGROOTE = ("active_force_width_scale", "passive_fiber_strain_at_one_norm_force")


def _props(el: ET.Element | None, names: tuple[str, ...], where: str) -> dict[str, float]:
    if el is None:
        return {}
    out = {}
    for n in names:
        t = _text(el, n)
        if t is not None:
            try:
                out[n] = float(t)
            except ValueError:
                raise MuscleError(f"{where}: <{n}> is not a number: {t!r}") from None
    return out


def muscle_settings(fm: OsimFccfModel) -> list[MillardMuscleSettings]:
    """Curves (opensim-core's defaults overridden by the ``.osim``'s properties), control bounds
    and minimum fibre length of every muscle of the model's ForceSet (file order):
    Millard2012EquilibriumMuscle (its three curve objects' properties; min_control default
    ``minimum_activation`` 0.01), Thelen2003Muscle (KshapeActive, KshapePassive,
    FmaxMuscleStrain, Af, Flen, fv_linear_extrap_threshold; min_control default
    ``minimum_activation`` 0.01), DeGrooteFregly2016Muscle (active_force_width_scale,
    passive_fiber_strain_at_one_norm_force, ignore_passive_fiber_force, fiber_damping;
    min_control default 0); max_control default 1. Another muscle type raises
    :class:`MuscleError` naming it. Built once per model (kept in ``fm.cache``)."""
    hit = fm.cache.get("millard_settings")
    if hit is None:
        hit = fm.cache["millard_settings"] = tuple(_millard_settings(fm))
    return list(hit)


#: The former name of :func:`muscle_settings` (Millard muscles only, then).
millard_settings = muscle_settings


def _millard_settings(fm: OsimFccfModel) -> list[MillardMuscleSettings]:
    osim = fm.osim
    muscles = read_osim_muscles(fm)
    fs = osim.model_set("ForceSet")  # (a model may have none: no muscles, reserves only)
    objects = fs.find("objects") if fs is not None else None
    by_name = {el.get("name"): el for el in (objects if objects is not None else ())
               if isinstance(el.tag, str)}
    out = []
    cache = _CURVES  # one curve object per distinct set of properties, shared by models
    for m in muscles:
        el = by_name[m.name]
        where = f"{osim.source}: muscle {m.name!r}"
        if el.tag not in MUSCLE_TYPES:
            raise MuscleError(f"{where}: {el.tag} force curves are not implemented (only "
                              f"{', '.join(MUSCLE_TYPES)})")
        h = m.optimal_fiber_length * np.sin(m.pennation_angle_at_optimal)
        max_pen = _float(el, "maximum_pennation_angle", where, float(np.arccos(0.1)))
        # MuscleFixedWidthPennationModel's minimum fibre length (Millard's and Thelen's)
        pen_min = h / np.sin(max_pen) if max_pen > 1e-12 else 0.01 * m.optimal_fiber_length
        damping = 0.0
        if el.tag == "Millard2012EquilibriumMuscle":
            afl = _props(el.find("ActiveForceLengthCurve"), _AFL, where)
            if _float(el, "fiber_damping", where, 0.1) > 0.0:
                # OpenSim 4.6 sets the active curve's floor to 0 for a damped fibre, whatever
                # the file says (read back after loading: 0 for a file's 0.1); it had been 0.1
                # here, f_L 19 % high at l̃ = 0.5 where a file left the floor out
                afl["minimum_value"] = 0.0
            fv = _props(el.find("ForceVelocityCurve"), _FV, where)
            fpe = _props(el.find("FiberForceLengthCurve"), _FPE, where)
            key = ("millard", tuple(sorted(afl.items())), tuple(sorted(fv.items())),
                   tuple(sorted(fpe.items())))
            if key not in cache:
                cache[key] = Millard2012Curves(active=active_force_length_curve(**afl),
                                               velocity=force_velocity_curve(**fv),
                                               passive=fiber_force_length_curve(**fpe))
            min_act = _float(el, "minimum_activation", where, 0.01)
            x0 = afl.get("min_norm_active_fiber_length", 0.4441)
            lmin = max(1e-8, x0 * m.optimal_fiber_length, pen_min)
        elif el.tag == "Thelen2003Muscle":
            pars = _props(el, _THELEN, where)
            key = ("thelen", tuple(sorted(pars.items())))
            if key not in cache:
                cache[key] = Thelen2003Curves(**pars)
            min_act = _float(el, "minimum_activation", where, 0.01)
            lmin = pen_min
        else:  # DeGrooteFregly2016Muscle: no minimum fibre length, no pennation clamp
            if el.find("optimal_force") is not None:  # (OpenSim 4.6 refuses the model, even at 1)
                raise MuscleError(f"{where}: a DeGrooteFregly2016Muscle takes no <optimal_force> "
                                  "(OpenSim refuses such a muscle: \"The optimal_force property "
                                  "is ignored for this Force; use max_isometric_force instead\")")
            pars = _props(el, _DEGROOTE, where)
            ignore = _bool(el, "ignore_passive_fiber_force", False)
            key = ("degroote", tuple(sorted(pars.items())), ignore)
            if key not in cache:
                cache[key] = DeGrooteFregly2016Curves(**pars, ignore_passive_fiber_force=ignore)
            min_act = 0.0  # the Muscle default min_control
            damping = _float(el, "fiber_damping", where, 0.0)
            lmin = -np.inf
            pen_min = 0.0
        lo_c = _float(el, "min_control", where, min_act)
        hi_c = _float(el, "max_control", where, 1.0)
        if not (lo_c <= hi_c):  # (NaN too)
            raise MuscleError(f"{where}: min_control {lo_c!r} and max_control {hi_c!r} must be "
                              "min_control <= max_control")
        if el.tag == "Millard2012EquilibriumMuscle" and lo_c < min_act:
            raise MuscleError(f"{where}: min_control {lo_c:g} is below its minimum_activation "
                              f"{min_act:g} (OpenSim refuses such a muscle: \"Minimum control "
                              "cannot be less than minimum activation\")")
        out.append(MillardMuscleSettings(m.name, cache[key], max(lo_c, 0.0), hi_c, lmin,
                                         max_pen, pen_min, el.tag, damping))
    return out


# ============================================================================ the study
@dataclass
class StaticOptimizationStudy:
    """Everything :func:`build_static_optimization` computed (module docstring for shapes).

    ``problem``: the allocation problem (columns ``names`` = muscles then actuators, rows the
    coordinates ``coordinates`` in tree order). ``f_active``/``f_passive``/``fiber_length``/
    ``fiber_velocity``/``cos_alpha``: ``(n_frames, n_muscles)`` N, N, m, m/s, −; ``lengths``
    ``(n_frames, n_muscles)`` m (the musculotendon lengths); ``moment_arms`` ``(n_frames,
    n_muscles, n_coordinates)`` m; ``inverse_dynamics`` the ID
    result (``generalized_forces`` the rows' right-hand side); ``bounds_replaced``: the columns
    whose infinite control bound was replaced by ``±bound`` (module docstring)."""

    problem: AllocationProblem
    names: list[str]
    muscle_names: list[str]
    actuators: list[OsimActuator]
    coordinates: list[str]
    time: np.ndarray
    mode: str
    f_active: np.ndarray
    f_passive: np.ndarray
    fiber_length: np.ndarray
    fiber_velocity: np.ndarray
    cos_alpha: np.ndarray
    lengths: np.ndarray
    moment_arms: np.ndarray
    tau: np.ndarray
    inverse_dynamics: OsimInverseDynamics
    bound: float
    bounds_replaced: list[str] = field(default_factory=list)
    #: ``(name, reason)`` of the actuators a projected model leaves out (:func:`planar_actuators`)
    dropped_actuators: list[tuple[str, str]] = field(default_factory=list)

    @property
    def n_muscles(self) -> int:
        """Number of muscle columns (the first ones)."""
        return len(self.muscle_names)

    @property
    def ground_coordinates(self) -> list[str]:
        """The coordinates of the model's joints to the ground (the pelvis' of a gait model)."""
        osim = self.inverse_dynamics.fccf.osim
        return [c for j in osim.joints if j.parent.body == "ground" for c in j.coordinates]

    @property
    def translational(self) -> list[str]:
        """The translational coordinates (m; their generalized forces in N)."""
        osim = self.inverse_dynamics.fccf.osim
        return [c for c in self.coordinates if osim.coordinates[c].motion == "translational"]

    @property
    def locked(self) -> list[str]:
        """The coordinates with no equation (locked: held at their default values)."""
        bal = set(np.arange(len(self.coordinates))[self.problem.balanced_index()].tolist())
        return [c for k, c in enumerate(self.coordinates) if k not in bal]

    def actuator_use(self, x: np.ndarray) -> dict[str, dict[str, dict[str, float | str]]]:
        """What the actuators carry in the answer ``x: (n_frames, n_columns)`` (NaN frames
        skipped), against OpenSim's guidelines (peak reserve below 10 % of the peak joint
        moment; peak residual forces below 10-20 N, moments below 75 N·m):

        - ``reserve_use``: per coordinate that a muscle spans (not one of the joints to the
          ground, not a locked one: :attr:`locked`), ``peak_reserve_Nm`` (the actuators'
          generalized force there), ``peak_joint_moment_Nm`` (the inverse dynamics') and their
          ``fraction``;
        - ``actuated_only``: the same for the coordinates no muscle spans (e.g. the lumbar
          joint of gait10dof18musc): the actuators carry all of it by the model's design;
        - ``residual_use``: per actuator acting only on the coordinates of the joints to the
          ground (the residuals FX, FY, MZ on the pelvis), ``peak`` (its force or moment) and
          ``unit`` (``N`` or ``N·m``).
        """
        nm = self.n_muscles
        g = self.problem.chi[:, nm:, :]  # (n, n_actuators, n_q)
        xa = np.asarray(x, float)[:, nm:]
        gen = np.einsum("nj,njk->nk", xa, g)  # (NaN frames: NaN)
        spanned = np.any(self.moment_arms != 0.0, axis=(0, 1))
        acts_at = np.any(g != 0.0, axis=0)  # (n_actuators, n_q)
        ground = set(self.ground_coordinates)
        held = set(self.locked)
        out: dict[str, dict[str, dict[str, float | str]]] = {
            "reserve_use": {}, "actuated_only": {}, "residual_use": {}}
        for r, c in enumerate(self.coordinates):
            if c in ground or c in held or not acts_at[:, r].any():
                continue
            peak = _peak(gen[:, r])
            joint = _peak(self.tau[:, r])
            if not (np.isfinite(peak) and np.isfinite(joint)):
                continue
            out["reserve_use" if spanned[r] else "actuated_only"][c] = {
                "peak_reserve_Nm": peak, "peak_joint_moment_Nm": joint,
                "fraction": peak / joint if joint > 0 else (0.0 if peak == 0 else np.inf)}
        for j, a in enumerate(self.actuators):
            reach = [self.coordinates[r] for r in np.flatnonzero(acts_at[j])]
            if not reach or not set(reach) <= ground:
                continue
            peak = _peak(xa[:, j] * a.optimal_force)
            if not np.isfinite(peak):
                continue
            force = a.kind == "PointActuator" or (a.kind == "CoordinateActuator"
                                                  and a.coordinate in self.translational)
            out["residual_use"][a.name] = {"peak": peak, "unit": "N" if force else "N·m",
                                           "kind": a.kind}
        return out


def _peak(v: np.ndarray) -> float:
    """``max |v|`` over the finite entries (NaN when there are none)."""
    v = np.abs(v[np.isfinite(v)])
    return float(v.max()) if v.size else float("nan")


def muscle_forces(settings: list[MillardMuscleSettings], muscles: list, lengths: np.ndarray,
                  lengthening_speeds: np.ndarray, mode: str = "package"):
    """Force per unit activation and passive force of every muscle, rigid tendon, from path
    lengths ``L`` and lengthening speeds ``L̇`` ``(n_frames, n_muscles)`` (m, m/s); ``settings``
    of :func:`muscle_settings`, ``muscles`` the :class:`~musclealloc.muscles.osim.OsimMuscle`
    list in the same order. Returns ``(f_active, f_passive, fiber_length, fiber_velocity,
    cos_alpha)``, each ``(n_frames, n_muscles)`` (N, N, m, m/s, −). ``mode="opensim"``: what
    OpenSim's ``calcInextensibleTendonActiveFiberForce(s, 1)`` returns (module docstring; no
    passive force); ``"package"``: ``F0 f_L f_V cos α`` and the passive fibre force along the
    tendon."""
    L = np.asarray(lengths, float)
    ldot = np.asarray(lengthening_speeds, float)
    n = L.shape[0]
    mus = muscles
    F0 = np.array([m.max_isometric_force for m in mus])
    lo = np.array([m.optimal_fiber_length for m in mus])
    lts = np.array([m.tendon_slack_length for m in mus])
    vmax = np.array([m.max_contraction_velocity for m in mus])
    h = lo * np.sin(np.array([m.pennation_angle_at_optimal for m in mus]))
    lmin = np.array([s.minimum_fiber_length for s in settings])
    along = L - lts
    # DeGrooteFregly2016: l = sqrt((L − l_ts)² + h²) and cos α = (L − l_ts) / l, unclamped;
    # the others: MuscleFixedWidthPennationModel (the minimum below its shortest length)
    dg = np.array([s.type == "DeGrooteFregly2016Muscle" for s in settings], dtype=bool)
    lmin_f = np.where(dg, 0.0, lmin)
    lmin_along = np.sqrt(np.maximum(lmin_f**2 - h**2, 0.0))
    lm = np.where(dg | (along >= lmin_along), np.sqrt(h**2 + along**2), lmin_f)
    with np.errstate(divide="ignore", invalid="ignore"):
        cos_a = np.where(dg, along / lm, np.sqrt(np.maximum(1.0 - (h / lm) ** 2, 0.0)))
    vm = ldot * cos_a
    f_act = np.zeros((n, len(mus)))
    f_pas = np.zeros((n, len(mus)))
    lmn_all = lm / lo
    from musclealloc.muscles.mtu import _warn_overstretched

    _warn_overstretched(tuple(m.name for m in mus), lmn_all, L, lo, lts)
    fl_all, fv_all, fpe_all = (np.empty_like(lm) for _ in range(3))
    groups: dict[int, list[int]] = {}
    for j, s in enumerate(settings):
        groups.setdefault(id(s.curves), []).append(j)
    for cols in groups.values():  # one evaluation per distinct curve set, all its muscles
        cv = settings[cols[0]].curves
        fl_all[:, cols] = cv.active_force_length(lmn_all[:, cols])
        fv_all[:, cols] = cv.force_velocity(vm[:, cols] / (lo[cols] * vmax[cols]))
        if mode != "opensim":  # OpenSim's static optimisation has no passive force
            fpe_all[:, cols] = cv.passive_force_length(lmn_all[:, cols])
    for j, s in enumerate(settings):
        lmn = lmn_all[:, j]
        fl = fl_all[:, j]
        fvv = fv_all[:, j]
        if s.type == "DeGrooteFregly2016Muscle":
            # calcInextensibleTendonActiveFiberForce returns the *fibre's* active force
            # F0 a f_L f_V, not projected on the tendon
            act = F0[j] * fl * fvv
            f_act[:, j] = act if mode == "opensim" else act * cos_a[:, j]
            if mode != "opensim":
                vn = vm[:, j] / (lo[j] * vmax[j])
                f_pas[:, j] = F0[j] * (fpe_all[:, j] + s.fiber_damping * vn) * cos_a[:, j]
            continue
        if s.type == "Thelen2003Muscle":
            # Thelen's calcActiveFiberForceAlongTendon: the physical pennation angle, active
            # force above the pennation model's minimum fibre length
            f_act[:, j] = np.where(lm[:, j] <= lmin[j], 0.0, F0[j] * fl * fvv * cos_a[:, j])
            if mode != "opensim":
                f_pas[:, j] = F0[j] * fpe_all[:, j] * cos_a[:, j]
            continue
        if mode == "opensim":
            # Millard's calcActiveFiberForceAlongTendon: the pennation angle of the
            # *normalised* fibre length (opensim-core passes lceN to calcPennationAngle)
            if h[j] > 0:
                sin_phi = h[j] / lmn
                ok = (lmn > s.pennation_minimum_fiber_length) & (
                    sin_phi < np.sin(s.maximum_pennation_angle))
                cphi = np.where(ok, np.sqrt(np.maximum(1.0 - sin_phi**2, 0.0)),
                                np.cos(s.maximum_pennation_angle))
            else:
                cphi = np.ones(n)
            f_act[:, j] = np.where(lm[:, j] <= lmin[j], 0.0, F0[j] * fl * fvv * cphi)
        else:
            f_act[:, j] = np.where(lm[:, j] <= lmin[j], 0.0, F0[j] * fl * fvv * cos_a[:, j])
            f_pas[:, j] = F0[j] * np.maximum(fpe_all[:, j], 0.0) * cos_a[:, j]
    # a muscle does not push; but OpenSim's DeGrooteFregly2016 force-velocity curve goes below
    # zero beyond ṽ = −1 and its StaticOptimization uses that value as it is
    keep = dg if mode == "opensim" else np.zeros(len(settings), dtype=bool)
    f_act = np.where(keep, f_act, np.maximum(f_act, 0.0))
    return f_act, f_pas, lm, vm, cos_a


def _feasible_points(chi: np.ndarray, b: np.ndarray, a_min: np.ndarray, a_max: np.ndarray
                     ) -> np.ndarray:
    """``(n, n_cols)``: a point of every frame with ``Σ_j x_j χ_j = −b`` and ``a_min <= x <=
    a_max`` (infinite bounds allowed), NaN where the frame has none.

    First the columns with a finite bound at it (at 0 if it is within them) and the unbounded
    ones by least squares (one solve per frame when they are as many as the rows); the frames
    where that misses the rows — unbounded columns that cannot balance every coordinate on
    their own, e.g. a reserve removed or given finite bounds — by two linear programs over all
    those frames at once (HiGHS, one block per frame): the least total row violation, then, on
    the frames it leaves at 0, the least 1-norm of the unbounded columns."""
    n, n_c, n_q = chi.shape
    free = ~(np.isfinite(a_min) & np.isfinite(a_max))
    base = np.where(free, 0.0, np.clip(0.0, a_min, a_max))
    base = np.where(np.isfinite(base), base, 0.0)
    rhs = -(b + np.einsum("nmk,m->nk", chi, base))  # what the free columns must supply
    g = chi[:, free, :]  # (n, n_free, n_q)
    xs = np.broadcast_to(base, (n, n_c)).copy()
    x_free = None
    if g.shape[1] == g.shape[2]:  # as many free columns as rows: one solve per frame
        try:
            x_free = np.linalg.solve(g.transpose(0, 2, 1), rhs[:, :, None])[:, :, 0]
        except np.linalg.LinAlgError:
            x_free = None
    if x_free is None or not np.all(np.isfinite(x_free)):
        x_free = np.einsum("nji,ni->nj", np.linalg.pinv(g.transpose(0, 2, 1)), rhs)
    xs[:, free] = x_free
    resid = np.abs(np.einsum("njk,nj->nk", g, x_free) - rhs).max(axis=1, initial=0.0)
    miss = np.flatnonzero(~(resid <= 1e-6 * np.maximum(1.0, np.abs(rhs).max(axis=1,
                                                                            initial=0.0))))
    if miss.size:
        xs[miss] = _feasible_points_lp(chi[miss], -b[miss], a_min, a_max)
    return xs


def _feasible_points_lp(chi: np.ndarray, target: np.ndarray, a_min: np.ndarray,
                        a_max: np.ndarray) -> np.ndarray:
    """:func:`_feasible_points` by linear programs, for frames ``chi: (k, n_c, n_q)``,
    ``target: (k, n_q)``: phase 1 ``min Σ (s⁺ + s⁻)`` with ``χᵀx + s⁺ − s⁻ = target``, then on
    the frames it balances (``s <= 1e-9`` of the row scale) ``min Σ_free |x_j|`` with
    ``χᵀx = target``; NaN rows for the others."""
    import scipy.sparse as sp
    from scipy.optimize import linprog

    k, n_c, n_q = chi.shape
    out = np.full((k, n_c), np.nan)
    lo, hi = a_min, a_max  # (±inf where unbounded, as linprog takes them)
    eye = sp.identity(k * n_q, format="csr")
    a_eq = sp.hstack([sp.block_diag(list(chi.transpose(0, 2, 1)), format="csr"), eye, -eye],
                     format="csr")  # (χᵀ of each frame on the diagonal)
    c = np.concatenate([np.zeros(k * n_c), np.ones(2 * k * n_q)])
    bounds = np.concatenate([np.column_stack([np.tile(lo, k), np.tile(hi, k)]),
                             np.column_stack([np.zeros(2 * k * n_q),
                                              np.full(2 * k * n_q, np.inf)])])
    r1 = linprog(c, A_eq=a_eq, b_eq=target.ravel(), bounds=bounds, method="highs")
    if r1.status != 0:  # (phase 1 always has a point; a HiGHS failure leaves every frame NaN)
        return out
    slack = (r1.x[k * n_c:k * n_c + k * n_q] + r1.x[k * n_c + k * n_q:]).reshape(k, n_q)
    scale = np.maximum(1.0, np.abs(target).max(axis=1))
    ok = np.flatnonzero(slack.max(axis=1) <= 1e-9 * scale)
    if not ok.size:
        return out
    free = ~(np.isfinite(a_min) & np.isfinite(a_max))
    m = ok.size
    # x = x_b (bounded columns as they are) and x_free = u − v, u, v >= 0: min Σ (u + v)
    nb, nf = int((~free).sum()), int(free.sum())
    gb, gf = chi[ok][:, ~free, :], chi[ok][:, free, :]
    g_free = sp.block_diag(list(gf.transpose(0, 2, 1)), format="csr")
    a_eq = sp.hstack([sp.block_diag(list(gb.transpose(0, 2, 1)), format="csr")
                      if nb else sp.csr_matrix((m * n_q, 0)), g_free, -g_free], format="csr")
    c = np.concatenate([np.zeros(m * nb), np.ones(2 * m * nf)])
    bounds = np.concatenate([np.column_stack([np.tile(lo[~free], m), np.tile(hi[~free], m)]),
                             np.column_stack([np.zeros(2 * m * nf), np.full(2 * m * nf, np.inf)])])
    r2 = linprog(c, A_eq=a_eq, b_eq=target[ok].ravel(), bounds=bounds, method="highs")
    if r2.status != 0:
        return out
    xb = r2.x[:m * nb].reshape(m, nb)
    uv = r2.x[m * nb:].reshape(2, m, nf)
    sol = np.empty((m, n_c))
    sol[:, ~free] = xb
    sol[:, free] = uv[0] - uv[1]
    out[ok] = sol
    return out


def build_static_optimization(
    model: str | os.PathLike[str] | OsimFccfModel,
    ik: str | os.PathLike[str],
    external_loads: str | os.PathLike[str] | None = None,
    actuators: str | os.PathLike[str] | list[OsimActuator] | None = None,
    *,
    mode: str = "package",
    lowpass_hz: float | None = 6.0,
    filter: str = "opensim",
    time_range: tuple[float, float] | None = None,
) -> StaticOptimizationStudy:
    """The allocation problem of a static optimisation over every coordinate and frame.

    ``mode="opensim"`` reproduces OpenSim's StaticOptimization with ``use_muscle_physiology``
    (module docstring); ``mode="package"`` keeps the passive fibre force, uses the physical
    pennation cosine and the InverseDynamicsTool's accelerations.

    Args:
        model: the ``.osim`` file or a model built by :func:`fccf.bodies.osim.build_fccf_model`.
        ik: the IK coordinates ``.mot``.
        external_loads: the ExternalLoads ``.xml``, or None.
        actuators: a force-set file of actuators, the actuators (:func:`read_actuators`), or
            None; the model's own ForceSet actuators are taken first, as OpenSim does
            (:func:`model_actuators`).
        mode: ``"opensim"`` or ``"package"`` (above).
        lowpass_hz: coordinate low-pass cut-off, Hz, or None
            (:func:`fccf.bodies.osim.inverse_dynamics_from_ik`).
        filter: ``"opensim"`` or ``"fccf"`` (the same).
        time_range: ``(start, end)`` s, or None for the whole ``.mot``.

    Raises:
        MuscleError: a non-Millard muscle, an unsupported actuator, a coordinate or body of the
            force set absent from the model; DataError / ModelFileError from the readers.
    """
    if mode not in MODES:
        raise AllocationError(f"unknown mode {mode!r} (use {' or '.join(MODES)})")
    if isinstance(model, OsimModel):
        raise AllocationError("build_static_optimization takes the .osim path or "
                              "build_fccf_model(...)'s result, not read_osim(...)'s "
                              f"({model.source}): pass build_fccf_model(model)")
    fm = model if isinstance(model, OsimFccfModel) else build_fccf_model(read_osim(model))
    acc = "speeds_spline" if mode == "opensim" else "spline"
    idr = inverse_dynamics_from_ik(fm, ik, external_loads, lowpass_hz=lowpass_hz, filter=filter,
                                   time_range=time_range, accelerations=acc, jacobians=True,
                                   locked="default")
    t = idr.t
    n = t.shape[0]
    coords = list(fm.tree_coordinates)
    gf = idr.generalized_forces
    tau = gf.to_numpy(float)[:, 1:]  # tree order, as the ID output (after "time")
    names_all = fm.coordinate_names
    qv, qd = idr.coordinates.to_numpy(float), idr.speeds.to_numpy(float)
    pos = {c: k for k, c in enumerate(idr.coordinates.columns)}
    val = {c: qv[:, pos[c]] if c in pos else
           np.full(n, fm.osim.coordinates[c].default_value) for c in names_all}
    spd = {c: qd[:, pos[c]] if c in pos else np.zeros(n) for c in names_all}

    # muscles
    paths = fm.cache.get("osim_muscle_paths")
    if paths is None:
        paths = fm.cache["osim_muscle_paths"] = OsimMusclePaths(fm)
    settings = muscle_settings(fm)
    kin = idr.body_kinematics  # at ``val``: shared by the muscle paths and the actuators
    L, arms_file = paths.evaluate(val, kinematics=kin)  # file order
    order = [paths.coordinates.index(c) for c in coords]
    arms_file = np.where(np.abs(arms_file) < ARM_ZERO, 0.0, arms_file)
    arms = arms_file[:, :, order]
    qd = np.stack([spd[c] for c in paths.coordinates], axis=1)
    ldot = -np.einsum("nmk,nk->nm", arms_file, qd)
    mus = paths.muscles
    f_act, f_pas, lm, vm, cos_a = muscle_forces(settings, mus, L, ldot, mode)
    F0 = np.array([m.max_isometric_force for m in mus])

    # actuators
    if actuators is None:
        given: list[OsimActuator] = []
        src = "actuators"
    elif isinstance(actuators, list):
        given, src = actuators, "actuators"
    else:
        given, src = read_actuators(actuators), str(actuators)
    # the model's own actuators first, then the file's, as OpenSim's StaticOptimization takes
    # them (replace_force_set = false); they had been left out with a warning, every frame
    # of a model carrying its reserves in its ForceSet infeasible
    own = model_actuators(fm)
    other = [f"{tag} {name!r}" for tag, name in force_set_components(fm)
             if tag.endswith("Actuator") and tag not in _ACTUATOR_TAGS]
    if other:  # (OpenSim's StaticOptimization uses them: its activations would differ)
        warnings.warn(f"{fm.osim.source}: the ForceSet's {', '.join(other)} "
                      f"{'is' if len(other) == 1 else 'are'} not used (supported actuators: "
                      f"{', '.join(_ACTUATOR_TAGS)})", UserWarning, stacklevel=2)
    acts = own + list(given)
    seen: dict[str, str] = {m.name: f"a muscle of the model {fm.osim.source}" for m in mus}
    seen.update({a.name: f"an actuator of the model's ForceSet ({fm.osim.source})"
                 for a in own})
    for a in given:  # (a repeated name would write two columns of one name, the last kept)
        if a.name in seen:
            raise MuscleError(f"{src}: actuator {a.name!r} has the name of {seen[a.name]}: "
                              "give it another name")
        seen[a.name] = f"an earlier actuator of {src}"
    if own:
        src = f"{fm.osim.source} ForceSet and {src}" if given else f"{fm.osim.source} ForceSet"
    acts, dropped = planar_actuators(fm, acts, src)
    g_act = actuator_generalized_forces(fm, acts, val, coords, src, kinematics=kin)

    chi = np.concatenate([arms * f_act[:, :, None], g_act], axis=1)
    f_ce = np.concatenate([f_act, np.broadcast_to([a.optimal_force for a in acts],
                                                  (n, len(acts)))], axis=1)
    f_pe = np.concatenate([f_pas, np.zeros((n, len(acts)))], axis=1)
    f0 = np.concatenate([F0, [a.optimal_force for a in acts]])
    a_min = np.concatenate([[s.min_control for s in settings], [a.min_control for a in acts]])
    a_max = np.concatenate([[s.max_control for s in settings], [a.max_control for a in acts]])
    tau_pe = np.einsum("nmk,nm->nk", arms, f_pas)
    b = tau_pe - tau

    has_eq = np.array([not fm.osim.coordinates[c].locked for c in coords], dtype=bool)
    # finite stand-ins for infinite bounds: twice the largest feasible-point norm
    inf_cols = [j for j in range(len(a_min)) if not (np.isfinite(a_min[j])
                                                      and np.isfinite(a_max[j]))]
    bound = np.nan
    replaced: list[str] = []
    names = [m.name for m in mus] + [a.name for a in acts]
    if inf_cols:
        # (over the rows some column acts on and that have an equation: a row no column
        # reaches leaves its frames infeasible whatever the columns do, and a locked one has
        # none)
        rows = np.flatnonzero(np.any(chi != 0.0, axis=(0, 1)) & has_eq)
        xs = _feasible_points(chi[:, :, rows], b[:, rows], a_min, a_max)
        norm1 = np.abs(xs).sum(axis=1)  # NaN: a frame with no feasible point (infeasible)
        bound = float(2.0 * np.nanmax(norm1) + 1.0) if np.isfinite(norm1).any() else 1.0
        for j in inf_cols:
            if not np.isfinite(a_min[j]):
                a_min[j] = -bound
            if not np.isfinite(a_max[j]):
                a_max[j] = bound
            replaced.append(names[j])

    problem = AllocationProblem(
        phi_q=np.broadcast_to(np.eye(len(coords)), (n, len(coords), len(coords))).copy(),
        chi=chi, b=b, f_ce=f_ce, f_pe=f_pe, f0=f0,
        balanced=np.flatnonzero(has_eq).tolist(),
        muscle_names=names, multiplier_names=coords, time=t,
        a_min=a_min, a_max=a_max,
    )
    return StaticOptimizationStudy(
        problem=problem, names=names, muscle_names=[m.name for m in mus], actuators=acts,
        coordinates=coords, time=t, mode=mode, f_active=f_act, f_passive=f_pas,
        fiber_length=lm, fiber_velocity=vm, cos_alpha=cos_a, lengths=L, moment_arms=arms,
        tau=tau, inverse_dynamics=idr, bound=bound, bounds_replaced=replaced,
        dropped_actuators=dropped,
    )


@dataclass
class StaticOptimizationResult:
    """Result of :func:`solve_static_optimization`.

    ``activations``: ``(n_frames, n_columns)`` controls (muscle activations, actuator controls);
    ``status``: ``(n_frames,)`` ``optimal`` or the optimised block's status; ``objective``:
    ``(n_frames,)`` ``Σ |x|^p`` over all columns (OpenSim's cost), for ``minmax`` the block's
    min/max cost (its muscles' largest normalised load, as ``allocate``'s; ``p`` is then
    NaN); ``determined``: names of the columns fixed by their own rows (solved directly);
    ``block``: the :class:`AllocationResult` of the optimised block (its columns
    ``block_columns``, rows ``block_rows``); ``eom_residual``: ``(n_frames,)``
    ``max_k |Σ_j τ_jk x_j − (τ_ID − τ_PE)_k|`` (N·m, N) over the balanced rows (every
    coordinate but the locked ones); ``solve_s``: wall time.
    Frames not ``optimal`` are NaN in ``activations``, ``objective`` and ``eom_residual``.
    ``unactuated``: the coordinates no column acts on (a frame is infeasible where the inverse
    dynamics' force there exceeds ε); ``unbalanced``: their peak |τ_ID − τ_PE| (N·m or N)."""

    activations: np.ndarray
    status: np.ndarray
    objective: np.ndarray
    determined: list[str]
    block: AllocationResult | None
    block_columns: list[int]
    block_rows: list[int]
    eom_residual: np.ndarray
    solve_s: float
    p: float
    criterion: str
    unbalanced: dict[str, float] = field(default_factory=dict)

    @property
    def unactuated(self) -> list[str]:
        """The coordinates no column acts on (those of :attr:`unbalanced`)."""
        return list(self.unbalanced)


def _components(mask: np.ndarray) -> list[tuple[list[int], list[int]]]:
    """Connected components (rows, columns) of the bipartite graph ``mask: (n_cols, n_rows)``."""
    n_c, n_r = mask.shape
    seen_r, seen_c = np.zeros(n_r, bool), np.zeros(n_c, bool)
    out = []
    for r0 in range(n_r):
        if seen_r[r0]:
            continue
        rows, cols, todo = {r0}, set(), [("r", r0)]
        seen_r[r0] = True
        while todo:
            kind, i = todo.pop()
            if kind == "r":
                for c in np.flatnonzero(mask[:, i] & ~seen_c):
                    seen_c[c] = True
                    cols.add(int(c))
                    todo.append(("c", int(c)))
            else:
                for r in np.flatnonzero(mask[i] & ~seen_r):
                    seen_r[r] = True
                    rows.add(int(r))
                    todo.append(("r", int(r)))
        out.append((sorted(rows), sorted(cols)))
    return out


def _minmax_reserve_rows(study: StaticOptimizationStudy, rows: list[int], cols: list[int]
                         ) -> dict[int, int]:
    """The row of each actuator column of the optimised block, for min/max (which takes the
    actuators as one L1-penalised reserve per coordinate).

    Raises:
        AllocationError: an actuator that is not such a reserve (a PointActuator on a spanned
            coordinate, two reserves of one coordinate) or that has control bounds.
    """
    g = study.problem.chi
    row_of: dict[int, int] = {}
    for j in cols:
        if j < study.n_muscles:
            continue
        nz = [r for r in rows if np.any(g[:, j, r] != 0.0)]
        act = study.actuators[j - study.n_muscles]
        if act.kind != "CoordinateActuator" or len(nz) != 1 or nz[0] in row_of.values():
            raise AllocationError(f"minmax takes actuators only as one reserve per coordinate; "
                                  f"{act.kind} {act.name!r} does not fit")
        if np.isfinite(act.min_control) or np.isfinite(act.max_control):
            raise AllocationError(
                f"minmax takes the actuators as unbounded reserves (an L1 penalty), so it would "
                f"not honour the control bounds [{act.min_control:g}, {act.max_control:g}] of "
                f"{act.kind} {act.name!r}: use quadratic, cubic or polynomial for this force "
                "set, or give it -Inf/Inf")
        row_of[j] = nz[0]
    return row_of


def _minmax_block(study: StaticOptimizationStudy, rows: list[int], cols: list[int],
                  x: np.ndarray, status: np.ndarray, kwargs: dict, solver: str
                  ) -> AllocationResult:
    """min/max on one block: the muscles as columns (activations in [0, 1], the min/max
    criterion takes no other bounds) and each CoordinateActuator of the block as the
    allocation's L1-penalised reserve of its row (``reserves`` weight, default
    :data:`~musclealloc.allocation.core.DEFAULT_RESERVE_WEIGHT`); its control is the reserve over
    its
    optimal force. Fills ``x`` and ``status`` in place."""
    from musclealloc.allocation.core import DEFAULT_RESERVE_WEIGHT

    pr = study.problem
    g = pr.chi
    n = pr.n_frames
    muscles = [j for j in cols if j < study.n_muscles]
    row_of = _minmax_reserve_rows(study, rows, cols)
    k = len(rows)
    weight = kwargs.pop("reserves", None) or DEFAULT_RESERVE_WEIGHT
    sub = AllocationProblem(
        phi_q=np.broadcast_to(np.eye(k), (n, k, k)).copy(),
        chi=g[:, muscles][:, :, rows], b=pr.b[:, rows], f_ce=pr.f_ce[:, muscles],
        f_pe=pr.f_pe[:, muscles], f0=pr.f0[muscles], balanced=list(range(k)),
        muscle_names=[study.names[j] for j in muscles],
        multiplier_names=[study.coordinates[r] for r in rows], time=pr.time)
    res = allocate(sub, criterion="minmax", solver=solver, reserves=weight, **kwargs)
    x[:, muscles] = res.activations
    covered = set(row_of.values())
    for j, r in row_of.items():
        x[:, j] = res.reserves[:, rows.index(r)] / g[:, j, r]
    uncovered = [rows.index(r) for r in rows if r not in covered]
    if uncovered:
        short = np.abs(res.reserves[:, uncovered]).max(axis=1) > 10 * _eps(kwargs)
        status[short] = "infeasible"
    bad = res.status != "optimal"
    status[bad] = res.status[bad]
    return res


def _eps(kwargs: dict) -> float:
    """The balance tolerance ε of the allocation (N·m)."""
    from musclealloc.allocation.core import DEFAULT_EPSILON

    return float(kwargs.get("epsilon", DEFAULT_EPSILON))


def _split_blocks(study: StaticOptimizationStudy, eps: float) -> tuple[
        np.ndarray, np.ndarray, list[str], list[int], list[int], dict[str, float]]:
    """The study's rows and columns split into independent blocks (see
    :func:`solve_static_optimization`): ``x`` ``(n_frames, n_columns)`` with the idle and the
    determined columns solved (NaN elsewhere), the per-frame ``status`` (``infeasible`` where a
    row no column acts on has a force beyond ``eps``), the determined columns' names, the
    optimised block's rows and columns (sorted) and the unbalanced coordinates' peaks."""
    pr = study.problem
    n, n_m, n_q = pr.chi.shape
    g = pr.chi  # (n, cols, rows)
    rhs = -pr.b  # Σ_j g_j x_j = τ_ID − τ_PE
    # the balanced rows: every coordinate but the locked ones (a locked coordinate has no
    # equation in OpenSim's StaticOptimization: its lock's constraint force takes any load)
    bal = np.arange(n_q)[pr.balanced_index()]
    mask = np.any(g != 0.0, axis=0)
    x = np.full((n, n_m), np.nan)
    status = np.full(n, "optimal", dtype=object)
    determined: list[str] = []
    free_rows: list[int] = []
    free_cols: list[int] = []
    unbalanced: dict[str, float] = {}
    comps = [([int(bal[r]) for r in rows], cols) for rows, cols in _components(mask[:, bal])]
    idle = np.setdiff1d(np.arange(n_m), [j for _, cols in comps for j in cols])
    # a column acting on no balanced row costs least at its bound nearest 0
    x[:, idle] = np.clip(0.0, pr.activation_min[idle], pr.activation_max[idle])
    for rows, cols in comps:
        if not cols:  # no column acts there: balanced only where the ID's force is within ε
            status[np.abs(rhs[:, rows]).max(axis=1) > eps] = "infeasible"
            unbalanced.update({study.coordinates[r]: _peak(rhs[:, r]) for r in rows})
            continue
        if len(cols) == len(rows):
            blk = g[:, cols][:, :, rows]  # (n, c, r); blkᵀ x = rhs
            try:
                sol = np.linalg.solve(blk.transpose(0, 2, 1), rhs[:, rows][:, :, None])[:, :, 0]
            except np.linalg.LinAlgError:
                sol = None
            if sol is not None:
                x[:, cols] = sol
                lo, hi = pr.activation_min[cols], pr.activation_max[cols]
                out = np.any((sol < lo - 1e-12) | (sol > hi + 1e-12), axis=1)
                status[out] = "infeasible"
                determined += [study.names[j] for j in cols]
                continue
        free_rows += rows
        free_cols += cols
    free_rows.sort()
    free_cols.sort()
    return x, status, determined, free_rows, free_cols, unbalanced


def solve_static_optimization(study: StaticOptimizationStudy, *, p: float = 2.0,
                              criterion: str | None = None, solver: str = "NATIVE",
                              **kwargs) -> StaticOptimizationResult:
    """Solve the study: ``Σ|x|^p`` over all columns (``criterion`` None → ``polynomial`` with
    ``p``; ``"quadratic"``, ``"cubic"``, ``"minmax"`` are passed to
    :func:`~musclealloc.allocation.core.allocate` for the optimised block).

    The rows and columns split into independent blocks (a column's generalized forces reach
    only some rows; a separable cost then decouples): a block with as many columns as rows and
    a non-singular matrix in every frame — the residual actuators FX, FY, MZ on the pelvis
    coordinates, no muscle acting there; the lumbar reserve on ``lumbar_extension``, which no
    muscle spans — has one feasible point, solved directly (the optimum whatever the cost); the
    others are solved together by ``allocate``. The answer is the same optimum, but the
    optimised problem no longer mixes rows whose multipliers differ by 10^5 (a cubic cost of a
    35 N·m lumbar reserve beside 0.1 activations), on which the native dual Newton stalls.
    Checks that no column with a replaced infinite bound ends at the stand-in bound.

    ``criterion="minmax"``: min max(F/N) over the muscles of the optimised block, activations in
    [0, 1] (the min/max criterion takes no other bounds, so Millard's 0.01 minimum is not
    applied), the block's coordinate reserves as the allocation's L1-penalised reserves
    (``reserves=`` weight, default 1e3 per N·m) — not as min/max columns.

    Args:
        study: from :func:`build_static_optimization`.
        p: the exponent when ``criterion`` is None.
        criterion: None or a criterion of ``allocate`` (above).
        solver: the solver of the optimised block.
        kwargs: passed to :func:`~musclealloc.allocation.core.allocate` (``epsilon``,
            ``solver_settings``, ...; ``reserves`` with ``"minmax"``, above).
    """
    import time as _time

    t0 = _time.perf_counter()
    pr = study.problem
    n = pr.n_frames
    crit = "polynomial" if criterion is None else criterion
    pw = {"quadratic": 2.0, "cubic": 3.0}.get(crit, p)
    g = pr.chi  # (n, cols, rows)
    rhs = -pr.b  # Σ_j g_j x_j = τ_ID − τ_PE
    bal = np.arange(pr.n_q)[pr.balanced_index()]
    x, status, determined, free_rows, free_cols, unbalanced = _split_blocks(study, _eps(kwargs))
    block = None
    if free_cols and crit == "minmax":
        block = _minmax_block(study, free_rows, free_cols, x, status, kwargs, solver)
    elif free_cols:
        k = len(free_rows)
        sub = AllocationProblem(
            phi_q=np.broadcast_to(np.eye(k), (n, k, k)).copy(),
            chi=g[:, free_cols][:, :, free_rows], b=pr.b[:, free_rows],
            f_ce=pr.f_ce[:, free_cols], f_pe=pr.f_pe[:, free_cols], f0=pr.f0[free_cols],
            balanced=list(range(k)), muscle_names=[study.names[j] for j in free_cols],
            multiplier_names=[study.coordinates[r] for r in free_rows], time=pr.time,
            a_min=pr.activation_min[free_cols], a_max=pr.activation_max[free_cols],
            weights=None if pr.weights is None else pr.weights[free_cols])
        # Φ_q = I: the elimination of the multipliers is λ0 = b, B = χᵀ (what the LU solve of
        # the identity returns, to the bit), not solved for
        sub.reduced_cache = (sub.b.copy(), np.ascontiguousarray(sub.chi.transpose(0, 2, 1)),
                             np.ones(n, dtype=bool))
        block = allocate(sub, criterion=crit, p=pw, solver=solver, **kwargs)
        x[:, free_cols] = block.activations
        bad = block.status != "optimal"
        status[bad] = block.status[bad]
    res_eom = np.abs(np.einsum("njk,nj->nk", g[:, :, bal], x) - rhs[:, bal]).max(axis=1,
                                                                                 initial=0.0)
    failed = status != "optimal"
    if failed.any():  # (as allocate: a frame not solved is NaN everywhere)
        x[failed] = np.nan
        res_eom[failed] = np.nan
    if study.bounds_replaced:
        for name in study.bounds_replaced:
            j = study.names.index(name)
            col = x[:, j]
            if np.any(np.abs(col[np.isfinite(col)]) >= 0.999 * study.bound):
                raise AllocationError(f"column {name!r} reached the stand-in bound "
                                      f"{study.bound:g} of its infinite control bound")
    if crit == "minmax":  # min/max's own cost (its largest load), not a power sum
        obj = (np.array(block.objective, dtype=float) if block is not None
               else np.zeros(n))
        pw = float("nan")
    else:
        obj = (np.abs(x) ** pw).sum(axis=1)
    obj[failed] = np.nan
    return StaticOptimizationResult(
        activations=x, status=np.asarray(status, dtype=str), objective=obj,
        determined=determined, block=block, block_columns=free_cols, block_rows=free_rows,
        eom_residual=res_eom, solve_s=_time.perf_counter() - t0, p=pw, criterion=crit,
        unbalanced=unbalanced)


def check_static_optimization(study: StaticOptimizationStudy, criterion: str,
                              p: float = 2.0) -> None:
    """Whether ``criterion`` (``p``: the exponent of ``polynomial``) can take the study's force
    set, before anything is solved (so a run of several criteria fails at once, not after the
    others ran).

    Raises:
        AllocationError: min/max with an actuator it cannot take (:func:`_minmax_reserve_rows`);
            Σa (p = 1) with an actuator of the optimised block that may be negative (a signed
            reserve: what :func:`~musclealloc.allocation.core.allocate` refuses, the same
            message).
    """
    from musclealloc.allocation.core import check_signed_columns
    from musclealloc.allocation.criteria import make_criterion

    if criterion != "minmax":
        crit = make_criterion(criterion, p={"quadratic": 2.0, "cubic": 3.0}.get(criterion, p))
        if crit.p != 1.0:  # (only Σa refuses signed columns: no block split to find them)
            return
    _, _, _, rows, cols, _ = _split_blocks(study, 0.0)
    if criterion == "minmax":
        _minmax_reserve_rows(study, rows, cols)
        return
    lo = study.problem.activation_min
    check_signed_columns(crit, ", ".join(study.names[j] for j in cols if lo[j] < 0.0))


# ============================================================================ outputs
@dataclass
class StaticOptimizationOutput:
    """Tables written by :func:`write_static_optimization`: ``activations`` (controls; −) and
    ``forces`` (N, N·m: ``a f_ce + f_pe`` for muscles, control × optimal force for actuators),
    columns ``time_s`` then the OpenSim names; and the paths written."""

    activations: pd.DataFrame
    forces: pd.DataFrame
    paths: dict[str, Path]


def write_static_optimization(study: StaticOptimizationStudy,
                              result: StaticOptimizationResult,
                              out_dir: str | os.PathLike[str], *, name: str = "model",
                              sto: bool = True) -> StaticOptimizationOutput:
    """Write ``activations.csv`` and ``forces.csv`` (``time_s`` then the muscle and actuator
    names) in ``out_dir`` and, with ``sto``, ``<name>_StaticOptimization_activation.sto`` and
    ``<name>_StaticOptimization_force.sto`` (OpenSim's names; ``time`` column, table names
    ``Static Optimization`` and ``Forces`` as OpenSim writes them) that OpenSim can load.

    Args:
        study: from :func:`build_static_optimization`.
        result: from :func:`solve_static_optimization`.
        out_dir: the folder (created if needed).
        name: the model name in the ``.sto`` file names.
        sto: also write the ``.sto`` files.
    """
    from fccf.motion.io import write_sto

    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    a = np.asarray(result.activations, float)
    pr = study.problem
    forces = a * pr.f_ce + pr.f_pe
    t = study.time
    act = pd.DataFrame({"time_s": t, **{c: a[:, j] for j, c in enumerate(study.names)}})
    frc = pd.DataFrame({"time_s": t, **{c: forces[:, j] for j, c in enumerate(study.names)}})
    paths = {"activations_csv": out / "activations.csv", "forces_csv": out / "forces.csv"}
    act.to_csv(paths["activations_csv"], index=False, float_format="%.10g")
    frc.to_csv(paths["forces_csv"], index=False, float_format="%.10g")
    if sto:
        paths["activation_sto"] = write_sto(
            out / f"{name}_StaticOptimization_activation.sto",
            act.rename(columns={"time_s": "time"}), name="Static Optimization")
        paths["force_sto"] = write_sto(
            out / f"{name}_StaticOptimization_force.sto",
            frc.rename(columns={"time_s": "time"}), name="Forces")
    return StaticOptimizationOutput(act, frc, paths)
