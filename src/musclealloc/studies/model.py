"""Kind ``model``: a driven FCCF model (a TOML model file, a human sub-model built from the
subject, or a :class:`fccf.engine.model.Model` built in Python), static postures or a sampled
motion, applied loads, inverse dynamics, the muscles' geometry and their allocation.

Outputs (:meth:`ModelResult.tables`): ``kinematics.csv`` (time_s, <body>_x_m, <body>_y_m,
<body>_angle_deg), ``joint_moments.csv`` (time_s, stride_pct (empty), <driver>_Nm: the moment
each angle driver applies to its body, CCW, without muscles), ``muscle_geometry.csv`` (time_s,
per muscle <m>_lmt_m, <m>_vmt_m_per_s, <m>_fce_N, <m>_fpe_N and <m>_r_<driver>_m, the moment
arm about each balanced driver), ``allocation/<criterion>__<solver>/*.csv``. Arrays frames
first: ``q, qd, qdd: (n_frames, n_q)``.
"""

from __future__ import annotations

import copy
import dataclasses
import itertools
import math
import time
import warnings
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, ClassVar

import numpy as np
import pandas as pd

from musclealloc.exceptions import MuscleallocError
from musclealloc.studies.allocation import AllocationOutputs, AllocationSpec, allocate_problem
from musclealloc.studies.base import (
    CheckedSpec,
    FilePath,
    MuscleSource,
    Step,
    StudyError,
    StudyResult,
    Subject,
    field_type,
    first_line,
    muscle_table,
    nanmax,
    register_study,
    section,
    setting,
    stage,
    toml_key,
)
from musclealloc.studies.keys import FileSettings, check_value, numbers, unknown

__all__ = ["ModelStudy", "Load", "ModelResult", "run_model"]

_M = ("model",)
#: a force [fx, fy] (N), or one per frame
_Forces = tuple[float, float] | tuple[tuple[float, float], ...]
_MOMENT_ARM_ERRORS = (MuscleallocError, ValueError)


@dataclass(frozen=True, kw_only=True)
class Load(CheckedSpec):
    """One applied load (``[[loads]]``): a point force (N, global axes) at a body point or a
    pure moment (N·m, CCW); a value, or one per frame. ``type`` and ``body`` are required."""

    _section: ClassVar[str | None] = "loads"

    type: str = field(metadata=toml_key(
        "type", "load type", allowed=("point_force", "moment")))
    name: str | None = field(default=None, metadata=toml_key(
        "name", "label (default: load<k>)"))
    body: str = field(metadata=toml_key("body", "body the load acts on"))
    point: str | tuple[float, float] | None = field(default=None, metadata=toml_key(
        "point", "point_force: body point name or local [ξ, η] (m)"))
    force_N: _Forces | None = field(default=None, metadata=toml_key(
        "force_N", "point_force: [fx, fy] (N, global) or one per frame"))
    moment_Nm: tuple[float, ...] | None = field(default=None, metadata=toml_key(
        "moment_Nm", "moment: N·m CCW, a number or one per frame"))


@dataclass(frozen=True)
class ModelStudy(CheckedSpec):
    """A model study (kind ``model``). Give one of ``model_file``, ``segments`` (with the
    subject's ``mass_kg``) or ``model`` (an :class:`fccf.engine.model.Model`; it travels inside the
    spec to worker processes, so it must be picklable).

    ``drivers``: driver (or human joint) name -> a value, one value per frame, or
    ``{"function": {...}}`` (a model-file function table); angles in ``angle_unit``.
    ``time_s``: frame times (default ``0, 1, ..., n-1`` with ``static``).
    """

    model_file: FilePath | None = field(default=None, metadata=toml_key(
        "model.file", "fccf TOML model file"))
    segments: tuple[str, ...] | None = field(default=None, metadata=toml_key(
        "model.segments",
        "human sub-model bodies built from [subject] (e.g. forearm_r)"))
    gravity: bool = field(default=True, metadata=toml_key(
        "model.gravity", "apply the model's gravity"))
    subject: Subject = field(default_factory=Subject, metadata=section("subject"))
    time_s: tuple[float, ...] | None = field(default=None, metadata=toml_key(
        "motion.time_s", "frame times (s)"))
    static: bool | None = field(default=None, metadata=toml_key(
        "motion.static", "static postures, q' = q'' = 0 (default: true without time_s)"))
    angle_unit: str = field(default="rad", metadata=toml_key(
        "motion.angle_unit", "unit of driver angles", allowed=("rad", "deg")))
    drivers: Mapping[str, Any] | None = field(default=None, metadata=toml_key(
        "motion.drivers",
        "driver (or human joint) -> value(s) per frame or a function"))
    loads: tuple[Load, ...] = field(default=(), metadata=setting(
        "loads", lambda loads: tuple(Load(**dict(ld)) for ld in loads)))
    write_kinematics: bool = field(default=True, metadata=toml_key(
        "analysis.kinematics", "write kinematics.csv"))
    write_joint_moments: bool = field(default=True, metadata=toml_key(
        "analysis.inverse_dynamics", "write joint_moments.csv"))
    allocate: bool = field(default=True, metadata=toml_key(
        "analysis.allocation", "allocate the muscle forces"))
    on_slack: str = field(default="zero", metadata=toml_key(
        "analysis.on_slack", "slack MTU: zero force | error", allowed=("zero", "raise")))
    write_muscle_geometry: bool = field(default=True, metadata=toml_key(
        "analysis.moment_arms", "write muscle_geometry.csv"))
    muscles: MuscleSource = field(default_factory=MuscleSource, metadata=section(
        "muscles", opt_in=("bodies", "origins")))
    allocation: AllocationSpec = field(default_factory=AllocationSpec,
                                       metadata=section("allocation", opt_in=("balanced",)))
    model: Any = None
    name: str = field(default="model", metadata=setting("scenario.name"))

    def frame_times(self) -> np.ndarray:
        """The frame times (s), ``(n_frames,)``: ``time_s``, else 0, 1, ... over the longest
        per-frame series of the drivers and loads (1 frame if none)."""
        if self.time_s is not None:
            return np.asarray(self.time_s, float)
        n = 1
        for v in (self.drivers or {}).values():
            if isinstance(v, list | tuple) and len(v) > 1:
                n = max(n, len(v))
        for ld in self.loads:
            v = ld.force_N if ld.type == "point_force" else ld.moment_Nm
            if ld.type == "point_force" and v is not None and np.ndim(v) == 2 and len(v) > 1:
                n = max(n, len(v))
            if ld.type == "moment" and np.ndim(v) == 1 and len(v) > 1:
                n = max(n, len(v))
        return np.arange(n, dtype=float)

    def check_names(self) -> None:
        """The names a model scenario refers to, checked against its model before anything runs
        (as :func:`run_model` checks them, with the same messages): the drivers of
        ``motion.drivers`` (angle drivers) and ``allocation.balanced``, the bodies and points of
        ``[[loads]]``, and the muscles (``muscles.select``, ``muscles.bodies``) attached to the
        model. The model is built (read or made from the subject) for it; a model or muscle
        file that cannot be read is left to the run, which reports it as that file's error.

        Raises:
            StudyError: naming the key at fault.
        """
        try:
            model, hm = _build_model(self)
        except StudyError:  # a model file that cannot be read: the run reports it (its data)
            return
        _driver_specs(self, model, hm)
        for j in self.allocation.balanced or []:
            _driver_name(model, hm, j, "allocation.balanced")
        _loads(self, model, len(self.frame_times()))
        if self.allocate or self.write_muscle_geometry:
            from musclealloc.muscles.paths import attach_muscles

            try:
                mset = self.muscles.load()
            except StudyError as exc:  # a muscle file that cannot be read: as the model's
                if exc.key == "muscles.select":
                    raise
                return
            with stage("muscles.bodies", "cannot attach the muscles"):
                attach_muscles(mset, model, bodies=self.muscles.bodies,
                               origins=self.muscles.origins)

    @classmethod
    def check_file(cls, f: FileSettings) -> None:
        """Cross-key rules of a ``model`` scenario file: one of model.file and model.segments
        (with the subject's mass), the drivers' values and functions, the ``[[loads]]``, one
        frame count for every per-frame series, the muscles and balanced drivers an allocation
        needs. Fills in ``motion.time_s``, ``static``, ``n_frames`` and ``loads``.

        Args:
            f: the file's settings (every key checked on its own), completed in place.

        Raises:
            StudyError: naming the key at fault.
        """
        s = f.settings
        md = s["model"]
        if (md["file"] is None) == (md["segments"] is None):
            raise StudyError("model.file", "give exactly one of file (fccf model file) or "
                                           "segments (human sub-model built from [subject])")
        if md["file"] is not None:
            for key in f.given_in("subject"):
                raise StudyError(f"subject.{key}", "applies only with model.segments (a human "
                                                   "model built from the subject)")
        else:
            from fccf.bodies.human import SEGMENT_NAMES

            for seg in md["segments"]:
                if seg not in SEGMENT_NAMES:
                    raise unknown("model.segments", seg, list(SEGMENT_NAMES), "segment")
            if s["subject"]["mass_kg"] is None:
                raise StudyError("subject.mass_kg", "is required to build a model from the "
                                                    "subject")
            if "height_m" not in f.given_in("subject"):  # (its 1.70 m default had built every
                # segment, silently)
                raise StudyError("subject.height_m", "is required to build a model from the "
                                                     "subject (every segment length scales "
                                                     "with it)")
        mo = s["motion"]
        resolved: dict[str, Any] = {}
        lengths = set()
        for dname, value in (mo["drivers"] or {}).items():
            v = _driver_value(f"motion.drivers.{dname}", value)
            resolved[dname] = v
            if isinstance(v, list) and len(v) > 1:
                lengths.add(len(v))
        times = mo["time_s"]
        if times is not None:
            if any(b <= a for a, b in itertools.pairwise(times)):
                raise StudyError("motion.time_s", "must be strictly increasing")
            lengths.add(len(times))
        loads = [_file_load(k, item) for k, item in enumerate(f.doc.get("loads", []))]
        for ld in loads:
            v = ld.get("force_N") if ld["type"] == "point_force" else ld.get("moment_Nm")
            if ld["type"] == "point_force" and v and isinstance(v[0], list) and len(v) > 1:
                lengths.add(len(v))
            if ld["type"] == "moment" and isinstance(v, list) and len(v) > 1:
                lengths.add(len(v))
        if len(lengths) > 1:
            raise StudyError("motion.drivers", "per-frame arrays have different lengths "
                                               f"({', '.join(str(n) for n in sorted(lengths))}); "
                                               "give one value or one per frame")
        n = lengths.pop() if lengths else (len(times) if times else 1)
        if times is None:
            times = [float(k) for k in range(n)]
        if mo["static"] is None:
            mo["static"] = mo["time_s"] is None
        if not mo["static"]:
            if mo["time_s"] is None:
                raise StudyError("motion.time_s", "is required when static = false (sampled "
                                                  "motion)")
            if n < 2:
                raise StudyError("motion.time_s", "a sampled motion needs >= 2 frames")
        mo["drivers"] = resolved
        mo["time_s"] = times
        mo["n_frames"] = n
        s["loads"] = loads
        mus = s["muscles"]
        MuscleSource.check_source(f)
        if s["analysis"]["allocation"] or s["analysis"]["moment_arms"]:
            if mus["set"] is None and mus["file"] is None:
                why = ("the allocation" if s["analysis"]["allocation"] else
                       "analysis.moment_arms (true by default; false for the inverse dynamics "
                       "alone)")
                raise StudyError("muscles.file", "is missing: give a muscle-set file or a set "
                                                 f"name (needed by {why})")
        for key in ("bodies", "origins"):
            for seg, val in (mus[key] or {}).items():
                if not isinstance(val, str):
                    raise StudyError(f"muscles.{key}.{seg}", f"must be a string, got {val!r}")
        if s["analysis"]["allocation"] and not s["allocation"]["balanced"]:
            raise StudyError("allocation.balanced", "is required: the drivers the muscles "
                                                    "balance")


def _driver_value(key: str, value: Any) -> Any:
    """A driver value of a scenario file: a number, an array, a range table, or a function
    table (model-file syntax, kept as ``{"function": table}``)."""
    if isinstance(value, Mapping) and set(value) <= {"start", "stop", "num"}:
        return numbers(key, value)
    if isinstance(value, Mapping):
        fkeys = ({"constant"}, {"polynomial"}, {"sine"}, {"time", "values"},
                 {"time", "values", "degree"})
        if set(value) not in fkeys:
            raise StudyError(key, "a function table needs one of: constant, polynomial, sine, "
                                  f"time + values (got keys {', '.join(sorted(value))})")
        from fccf.engine.functions import as_time_function
        from fccf.exceptions import FccfError

        try:
            as_time_function(dict(value), where=key)
        except (FccfError, TypeError, ValueError) as exc:
            raise StudyError(key, f"invalid function: {exc}") from None
        return {"function": copy.deepcopy(dict(value))}
    return numbers(key, value)


def _file_load(k: int, item: Mapping[str, Any]) -> dict[str, Any]:
    """Entry ``k`` of a scenario file's ``[[loads]]``, checked against :class:`Load`'s fields."""
    pre = f"loads[{k}]"
    fields = {f.metadata["toml"]: f for f in dataclasses.fields(Load)}
    for key in item:
        if key not in fields:
            raise unknown(f"{pre}.{key}", key, list(fields))
    out: dict[str, Any] = {}
    for key, fd in fields.items():
        if key in item:
            md = fd.metadata
            out[key] = check_value(f"{pre}.{key}", item[key], field_type(Load, fd),
                                   base_dir=Path.cwd(), allowed=md["allowed"],
                                   minimum=md["minimum"], positive=md["positive"])
    for key in ("type", "body"):
        if key not in out:
            raise StudyError(f"{pre}.{key}", "is missing")
    need = ("point", "force_N") if out["type"] == "point_force" else ("moment_Nm",)
    other = ("moment_Nm",) if out["type"] == "point_force" else ("point", "force_N")
    for key in need:
        if key not in out:
            raise StudyError(f"{pre}.{key}", f"is missing (type {out['type']!r})")
    for key in other:
        if key in out:
            raise StudyError(f"{pre}.{key}", f"does not apply to type {out['type']!r}")
    out.setdefault("name", f"load{k}")
    return out


@dataclass
class ModelResult(StudyResult):
    """A model study's result: the motion (``q, qd, qdd: (n, n_q)``, ``time_s: (n,)``), the
    inverse dynamics (:class:`fccf.engine.inverse.InverseDynamicsResult` or None), the muscle paths
    and forces data, the allocation problem and results."""

    #: summary quantities and optional outputs (:attr:`StudyResult.provides`)
    provides: ClassVar[tuple[str, ...]] = (
        "inverse_dynamics_residual", "reserve_use", "epsilon_use", "max_passive_over_f0",
        "lambdas")
    #: the sections of its report.html after the run table and the checks, in order
    #: (names of :data:`musclealloc.app.report.SECTIONS`)
    report_sections: ClassVar[tuple[str, ...]] = (
        "joint_moments", "curves", "muscle_forces", "group_forces", "activations",
        "solvers", "frames", "settings")

    model: Any = None
    time_s: np.ndarray | None = None
    q: np.ndarray | None = None
    qd: np.ndarray | None = None
    qdd: np.ndarray | None = None
    inverse_dynamics: Any = None
    paths: Any = None
    muscle_forces: Any = None
    moment_arms_m: dict[str, np.ndarray] = field(default_factory=dict)
    problem: Any = None
    outputs: AllocationOutputs | None = None
    write_kinematics: bool = True
    write_muscle_geometry: bool = True

    def tables(self, *, lambdas: bool = False) -> dict[str, pd.DataFrame]:
        """kinematics.csv, joint_moments.csv, muscle_geometry.csv and the allocations."""
        out: dict[str, pd.DataFrame] = {}
        t, q, model = self.time_s, self.q, self.model
        if self.write_kinematics:
            kin: dict[str, Any] = {"time_s": t}
            for b in model.bodies:
                s = model.q_slice(b.name)
                kin[f"{b.name}_x_m"] = q[:, s.start]
                kin[f"{b.name}_y_m"] = q[:, s.start + 1]
                kin[f"{b.name}_angle_deg"] = np.rad2deg(np.arctan2(q[:, s.start + 3],
                                                                   q[:, s.start + 2]))
            out["kinematics.csv"] = pd.DataFrame(kin)
        if self.inverse_dynamics is not None:
            jm = {"time_s": t, "stride_pct": np.full(t.shape[0], np.nan)}
            for dname, m in self.inverse_dynamics.driver_moments.items():
                jm[f"{dname}_Nm"] = m
            out["joint_moments.csv"] = pd.DataFrame(jm)
        if self.outputs is not None:
            out.update(self.outputs.tables(lambdas=lambdas))
        if self.write_muscle_geometry and self.muscle_forces is not None:
            mf = self.muscle_forces
            geo: dict[str, Any] = {"time_s": t}
            for j, name in enumerate(self.paths.names):
                geo[f"{name}_lmt_m"] = mf.l_mt[:, j]
                geo[f"{name}_vmt_m_per_s"] = mf.v_mt[:, j]
                geo[f"{name}_fce_N"] = mf.f_ce[:, j]
                geo[f"{name}_fpe_N"] = mf.f_pe[:, j]
                for d, r in self.moment_arms_m.items():
                    geo[f"{name}_r_{d}_m"] = r[:, j]
            out["muscle_geometry.csv"] = pd.DataFrame(geo)
        return out


def _build_model(spec: ModelStudy) -> tuple[Any, Any]:
    if spec.model is not None:
        import copy

        return copy.deepcopy(spec.model), None
    if spec.model_file:
        from fccf.engine.modelfile import load_model

        with stage("model.file", f"cannot read {spec.model_file}"):
            return load_model(spec.model_file), None
    if not spec.segments:
        raise StudyError("model.file", "give exactly one of file (fccf model file) or segments "
                                       "(human sub-model built from [subject])")
    from fccf.bodies.anthropometry import segment_table
    from fccf.bodies.human import build_human_model

    sub = spec.subject
    with stage("model.segments", "cannot build the human model"):
        table = segment_table(sex=sub.sex, age_group=sub.age_group, height=sub.height_m,
                              mass=sub.mass_kg, child_age=sub.child_age,
                              elderly_source=sub.elderly_source)
        hm = build_human_model(table, segments=list(spec.segments), name=spec.name)
    return hm.model, hm


def _driver_name(model: Any, hm: Any, name: str, key: str) -> tuple[str, Any]:
    """Driver name and the JointInfo (human joint) or None."""
    drivers = {c.name: c for c in model.drivers}
    if name in drivers:
        return name, None
    if hm is not None and name in hm.joints and hm.joints[name].driver:
        return hm.joints[name].driver, hm.joints[name]
    known = list(dict.fromkeys(list(drivers) + (list(hm.joints) if hm is not None else [])))
    raise StudyError(key, f"unknown driver {name!r} of model {model.name!r} "
                          f"(drivers: {', '.join(known)})")


def _driver_specs(spec: ModelStudy, model: Any, hm: Any) -> dict[str, tuple[Any, Any, str]]:
    """Driver name -> ``(value, JointInfo or None, key)`` of ``motion.drivers``: each an angle
    driver of the model (or a human joint's).

    Raises:
        StudyError: at ``motion.drivers.<name>``, an unknown driver or one not of an angle.
    """
    from fccf.engine.constraints import AngleDriver

    specs: dict[str, tuple[Any, Any, str]] = {}
    for name, value in (spec.drivers or {}).items():
        key = f"motion.drivers.{name}"
        dname, joint = _driver_name(model, hm, name, key)
        if not isinstance(model.constraint(dname), AngleDriver):
            raise StudyError(key, f"driver {dname!r} is not an angle driver")
        _check_static_radians(spec, value, key)
        specs[dname] = (value, joint, key)
    return specs


def _check_static_radians(spec: ModelStudy, value: Any, key: str) -> None:
    """A static posture's angle beyond a full turn (2π) in radians: refused as degrees given as
    radians (the forearm scenario's elbow at 60–120 "rad" had run, two frames infeasible, one
    warning); a sampled motion may turn several times (a crank), and is only warned about
    (:func:`_drive`).

    Raises:
        StudyError: at ``key``.
    """
    static = spec.static if spec.static is not None else spec.time_s is None
    if not static or spec.angle_unit != "rad" or isinstance(value, Mapping):
        return
    big = float(np.abs(np.asarray(value, float)).max(initial=0.0))
    if big > 2.0 * math.pi:
        raise StudyError(key, f"a static posture at {big:g} rad, beyond a full turn (2π), was "
                              'probably meant in degrees: set [motion] angle_unit = "deg" (or '
                              "give the angle within ±2π)")


def _drive(spec: ModelStudy, model: Any, hm: Any, t: np.ndarray
           ) -> tuple[np.ndarray, np.ndarray, np.ndarray, Any]:
    """Positions, velocities, accelerations ``(n, n_q)`` at the frame times ``t``, and the
    kinematic analysis they come from (None for static postures): inverse dynamics reuses its
    factorisation and its check of Φ(q, t) = 0."""
    from fccf.engine.functions import (
        Constant,
        FrameValues,
        SampledTrajectory,
        Scaled,
        as_time_function,
    )
    from fccf.engine.kinematics import analyse_kinematics

    n = int(t.shape[0])
    k = math.pi / 180.0 if spec.angle_unit == "deg" else 1.0
    specs = _driver_specs(spec, model, hm)
    if k == 1.0:  # radians: a value beyond 2π was probably meant in degrees
        for value, _, key in specs.values():
            if not isinstance(value, Mapping):
                big = np.abs(np.asarray(value, float)).max(initial=0.0)
                if big > 2.0 * math.pi:
                    warnings.warn(f"{key}: angles up to {big:g} rad (beyond 2π) were probably "
                                  'meant in degrees: set [motion] angle_unit = "deg"',
                                  UserWarning, stacklevel=2)

    def to_rel(values: np.ndarray, joint: Any) -> np.ndarray:
        rad = k * np.asarray(values, float)
        return joint.relative_from_anatomical(rad) if joint is not None else rad

    def function(value: Any, joint: Any, key: str) -> Any:
        if isinstance(value, Mapping):
            with stage(key, "invalid function"):
                f = as_time_function(dict(value["function"]), where=key)
            sign = joint.anatomical_sign if joint is not None else 1.0
            off = joint.anatomical_offset if joint is not None else 0.0
            return Scaled(f, k * sign, off)
        vals = np.asarray(value, float)
        if vals.size == 1:
            return Constant(float(to_rel(vals.reshape(-1)[0], joint)))
        return SampledTrajectory(t, to_rel(vals, joint))

    static = spec.static if spec.static is not None else spec.time_s is None
    if static:
        # each frame's value at its own time, zero derivatives: Φ, Φ_q of frame k are those of
        # posture k, and the analysis is static (q̇ = q̈ = 0)
        for dname, (value, joint, key) in specs.items():
            if isinstance(value, Mapping):
                vals = np.asarray(function(value, joint, key).value(t), float).reshape(n)
            else:
                raw = np.asarray(value, float)
                vals = to_rel(np.broadcast_to(raw if raw.size > 1 else raw.reshape(()), (n,)),
                              joint)
            model.set_driver_function(dname, FrameValues(t, vals))
        q = np.zeros((n, model.n_q))
        x = model.q_from_poses()
        for f in range(n):
            with stage("motion", f"position analysis of frame {f} (t = {t[f]:g} s)"):
                x = _static_posture(model, t[f:f + 1], x)
            q[f] = x
        zeros = np.zeros_like(q)
        return q, zeros, zeros.copy(), None
    for dname, (value, joint, key) in specs.items():
        model.set_driver_function(dname, function(value, joint, key))
    with stage("motion", "kinematic analysis"):
        kin = analyse_kinematics(model, t)
    return kin.q, kin.qd, kin.qdd, kin


#: largest change of an angle driver (rad) between two postures solved in sequence: a static
#: posture further from the previous one is reached through intermediate ones
_POSTURE_STEP = 0.25


def _static_posture(model: Any, tf: np.ndarray, x: np.ndarray) -> np.ndarray:
    """The posture of frame time ``tf: (1,)`` from the previous posture ``x: (n_q,)``, its
    angle drivers moved there in steps of at most :data:`_POSTURE_STEP`: Newton from a posture
    far away can end on the other root of an angle driver's equation, θ + π (a forearm had been
    solved at −150° for +30°, in a run called complete)."""
    from fccf.engine.constraints import AngleDriver
    from fccf.engine.kinematics import solve_positions

    angles = [c for c in model.drivers if isinstance(c, AngleDriver)]
    goal = np.array([float(c.angle.value(tf)[0]) for c in angles])
    cur = np.array([float(c.measured(x[None, :])[0]) for c in angles])
    diff = np.angle(np.exp(1j * (goal - cur))) if angles else np.zeros(0)
    steps = int(np.ceil(np.abs(diff).max(initial=0.0) / _POSTURE_STEP))
    if steps > 1:
        saved = [c.angle for c in angles]
        try:
            for k in range(1, steps):
                for c, v in zip(angles, cur + k / steps * diff, strict=True):
                    model.set_driver_function(c.name, float(v))
                x = solve_positions(model, tf, q0=x)[0][0]
        finally:
            for c, f in zip(angles, saved, strict=True):
                model.set_driver_function(c.name, f)
    return solve_positions(model, tf, q0=x)[0][0]


def _loads(spec: ModelStudy, model: Any, n: int) -> list[Any]:
    from fccf.engine.loads import PointForce, PureMoment

    bodies = [b.name for b in model.bodies]
    out = []
    for k, ld in enumerate(spec.loads):
        pre = f"loads[{k}]"
        if ld.body not in bodies:
            raise StudyError(f"{pre}.body", f"unknown body {ld.body!r} of model "
                                            f"{model.name!r} (bodies: {', '.join(bodies)})")
        name = ld.name or f"load{k}"
        if ld.type == "point_force":
            pt = ld.point
            points = model.body(ld.body).points
            if isinstance(pt, str) and pt not in points:
                raise StudyError(f"{pre}.point", f"body {ld.body!r} has no point {pt!r} "
                                                 f"(points: {', '.join(points)})")
            f = np.asarray(ld.force_N, float)
            f = np.broadcast_to(f.reshape(-1, 2) if f.ndim == 2 else f, (n, 2)).copy()
            point = pt if isinstance(pt, str) else (float(pt[0]), float(pt[1]))
            out.append(PointForce(ld.body, point, f, name=name))
        else:
            m = np.asarray(ld.moment_Nm, float)
            m = np.broadcast_to(m if m.size > 1 else m.reshape(()), (n,)).copy()
            out.append(PureMoment(ld.body, m, name=name))
    return out


@register_study("model", ModelStudy)
def run_model(spec: ModelStudy, *, progress: Step | None = None) -> ModelResult:
    """Run a model study (see the module docstring).

    Args:
        spec: the study.
        progress: ``progress(text)`` called at each stage, or None.
    """
    from fccf.engine.inverse import inverse_dynamics
    from musclealloc.muscles.paths import attach_muscles, muscle_generalized_forces
    from musclealloc.studies.analysis import build_allocation_problem

    step = progress or (lambda text: None)
    timings: dict[str, float] = {}
    t0 = time.perf_counter()
    step("building the model")
    model, hm = _build_model(spec)
    t = spec.frame_times()
    n = int(t.shape[0])
    loads = _loads(spec, model, n)
    need_muscles = spec.allocate or spec.write_muscle_geometry
    mset = spec.muscles.load() if need_muscles else None
    timings["load"] = time.perf_counter() - t0
    t0 = time.perf_counter()
    step(f"kinematics ({n} frames)")
    q, qd, qdd, kin = _drive(spec, model, hm, t)
    timings["kinematics"] = time.perf_counter() - t0
    result = ModelResult(kind="model", n_frames=n, model=model, time_s=t, q=q, qd=qd, qdd=qdd,
                         write_kinematics=spec.write_kinematics,
                         write_muscle_geometry=spec.write_muscle_geometry,
                         summary={"muscles": [], "allocations": {}})
    if hm is not None:  # the human sub-model: the segment table it was built from
        from fccf.bodies.anthropometry import mass_table_text

        sub = spec.subject
        result.summary["anthropometry"] = {
            "source": "default", "sex": sub.sex, "height_m": sub.height_m,
            "mass_kg": sub.mass_kg,
            "mass_table": mass_table_text(sub.age_group, sub.child_age, sub.elderly_source)}
    t0 = time.perf_counter()
    idr = None
    if spec.write_joint_moments:
        step("inverse dynamics")
        with stage("loads", "inverse dynamics"):
            idr = inverse_dynamics(model, q, qd, qdd, t, loads=loads, gravity=spec.gravity,
                                   kinematics=kin)
        result.inverse_dynamics = idr
        result.summary["inverse_dynamics_residual"] = float(idr.residual)
    timings["inverse_dynamics"] = time.perf_counter() - t0
    result.timings_s = timings
    if not need_muscles:
        return result
    with stage("muscles.bodies", "cannot attach the muscles"):
        paths = attach_muscles(mset, model, bodies=spec.muscles.bodies,
                               origins=spec.muscles.origins)
    result.paths = paths
    groups = {m.name: (m.muscle_group or "") for m in mset.muscles}
    f0 = np.array([p.max_isometric_force for p in paths.parameters], float)
    result.summary["muscles"] = muscle_table(paths.names, groups, f0)
    balanced = [_driver_name(model, hm, j, "allocation.balanced")[0]
                for j in spec.allocation.balanced or []]
    if spec.allocate:
        if not balanced:
            raise StudyError("allocation.balanced", "is required: the drivers the muscles "
                                                    "balance")
        t0 = time.perf_counter()
        with stage("allocation", "cannot build the allocation problem"):
            problem, mf = build_allocation_problem(
                model, paths, q, qd, qdd, t, balanced=balanced, loads=loads,
                gravity=spec.gravity, curves=spec.muscles.curves, on_slack=spec.on_slack,
            )
        timings["problem"] = time.perf_counter() - t0
        result.problem = problem
        t0 = time.perf_counter()
        results, notes = allocate_problem(problem, spec.allocation, step)
        timings["allocation"] = time.perf_counter() - t0
        peaks = ({d: nanmax(np.abs(np.asarray(idr.driver_moments[d], float)))
                  for d in balanced if d in idr.driver_moments} if idr is not None else None)
        result.outputs = AllocationOutputs(results, notes, t, np.full(n, np.nan))
        result.allocations = results
        result.summary["allocations"] = result.outputs.summaries(spec.allocation, f0,
                                                                 problem.f_pe, peaks)
    else:
        from musclealloc.muscles.curves import get_curve_set

        with stage("muscles", "muscle forces"):
            mf = muscle_generalized_forces(paths, q, qd, curves=get_curve_set(
                spec.muscles.curves), on_slack=spec.on_slack)
    result.muscle_forces = mf
    slack = np.asarray(mf.state.slack, bool)
    if slack.size and slack.any():  # zero force there (on_slack = "zero"): say where
        for j in np.flatnonzero(slack.any(axis=0)):
            k = int(slack[:, j].sum())
            where = "every frame" if k == n else f"{k} of {n} frames"
            lts = paths.parameters[j].tendon_slack_length
            result.summary.setdefault("notes", []).append(
                f"muscle {mf.names[j]!r} is slack (its path shorter than its tendon slack length "
                f"{lts:.4g} m) in {where}: no force there")
    if spec.write_muscle_geometry:
        from musclealloc.muscles.moment_arms import moment_arms

        skipped = []
        for d in balanced:
            try:
                result.moment_arms_m[d] = moment_arms(paths, model, q, joint=d,
                                                      method="geometric").values
            except _MOMENT_ARM_ERRORS as exc:
                skipped.append(f"{d}: {first_line(str(exc))}")
        if skipped:
            result.summary.setdefault("notes", []).extend(
                f"no moment arm about {s}" for s in skipped)
    return result
