"""Kind ``mtu``: the curves of single musculotendon units, without a skeleton.

For each normalised fibre length l̃ and velocity ṽ = v_m/(v_max l_o), the MTU length is
``l_mt = l_ts + sqrt((l̃ l_o)² − h²)`` (``h = l_o sin α_o``, the constant fibre thickness) and
its velocity ``v_mt = ṽ v_max l_o / cos α``; ``curves.csv`` holds the state and the forces
(N) at each activation: the swept variable first (``lm_norm``, or ``vm_norm`` for
``force_velocity``), activation, the fixed one, l_mt_m, v_mt_m_per_s, fiber_length_m,
fiber_velocity_m_per_s, cos_alpha, f_L, f_V, f_PE, f_active_N, f_passive_N, force_N, muscle; one
row per muscle × activation × value.

Examples:
    gait2392's soleus (F0 = 3549 N, l_o = 0.05 m, l_ts = 0.25 m, α_o = 25°) at its optimal
    fibre length, isometric: l_mt = l_ts + l_o cos α_o = 0.295315 m, f_L = f_V = 1, no passive
    force, and the MTU force is a F0 cos α_o: 0 at a = 0 and 3549 cos 25° = 3216.49 N at a = 1.

    >>> import musclealloc
    >>> from musclealloc import MtuStudy, MuscleSource
    >>> spec = MtuStudy(sweep="force_length", activations=(0.0, 1.0), lm_norm=(1.0,),
    ...                 muscles=MuscleSource(set="gait2392_ankle", select=("soleus_r",)))
    >>> curves = musclealloc.run(spec).curves
    >>> curves[["l_mt_m", "f_L", "f_V", "f_PE"]].round(6).to_numpy()
    array([[0.295315, 1.      , 1.      , 0.      ],
           [0.295315, 1.      , 1.      , 0.      ]])
    >>> curves["force_N"].round(2).tolist()
    [0.0, 3216.49]
"""

from __future__ import annotations

import time
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any, ClassVar

import numpy as np
import pandas as pd

from musclealloc.studies.base import (
    CheckedSpec,
    MuscleSource,
    Step,
    StudyError,
    StudyResult,
    muscle_table,
    register_study,
    section,
    stage,
    toml_key,
)
from musclealloc.studies.keys import FileSettings, finite_number, numbers, unknown

__all__ = ["MtuStudy", "MtuResult", "run_mtu", "SWEEP_DEFAULTS", "PARAMETER_FIELDS",
           "muscle_parameters", "check_sweep", "check_muscles", "muscle_list", "sweep_lengths"]

#: The activations and normalised lengths/velocities of each sweep when not given.
SWEEP_DEFAULTS: dict[str, dict[str, Any]] = {
    "force_length": {"activations": [0.0, 0.5, 1.0],
                     "lm_norm": {"start": 0.4, "stop": 1.6, "num": 25}, "vm_norm": 0.0},
    "force_velocity": {"activations": [0.0, 0.5, 1.0], "lm_norm": 1.0,
                       "vm_norm": {"start": -1.0, "stop": 1.0, "num": 21}},
    "passive": {"activations": [0.0], "lm_norm": {"start": 1.0, "stop": 1.6, "num": 13},
                "vm_norm": 0.0},
}

#: Keys of one inline ``[muscles] parameters`` table -> :class:`musclealloc.muscles.mtu.
#: MuscleParameters` field (the first five are required).
PARAMETER_FIELDS: dict[str, str] = {
    "name": "name",
    "max_isometric_force_N": "max_isometric_force",
    "optimal_fiber_length_m": "optimal_fiber_length",
    "tendon_slack_length_m": "tendon_slack_length",
    "pennation_at_optimal_rad": "pennation_at_optimal",
    "max_contraction_velocity_lo_per_s": "max_contraction_velocity",
}


def muscle_parameters(table: Mapping[str, Any]) -> Any:
    """A :class:`musclealloc.muscles.mtu.MuscleParameters` from one inline parameters table (a key
    left out takes the dataclass' default)."""
    from musclealloc.muscles.mtu import MuscleParameters

    return MuscleParameters(**{PARAMETER_FIELDS[k]: v for k, v in table.items()})


@dataclass(frozen=True)
class MtuStudy(CheckedSpec):
    """An MTU curve study (kind ``mtu``): the sweep, the activations, the fixed and swept
    normalised fibre length / velocity, and the muscles (a set, a file or inline parameters)."""

    sweep: str | None = field(default=None, metadata=toml_key(
        "mtu.sweep", "which curve to sweep",
        allowed=("force_length", "force_velocity", "passive")))
    activations: tuple[float, ...] | None = field(default=None, metadata=toml_key(
        "mtu.activations", "activations in [0, 1]"))
    lm_norm: tuple[float, ...] | None = field(default=None, metadata=toml_key(
        "mtu.lm_norm", "normalised fibre lengths l/l_o"))
    vm_norm: tuple[float, ...] | None = field(default=None, metadata=toml_key(
        "mtu.vm_norm", "normalised fibre velocities v/(v_max l_o), < 0 shortening"))
    muscles: MuscleSource = field(default_factory=MuscleSource, metadata=section(
        "muscles", opt_in=("parameters",)))

    @classmethod
    def check_file(cls, f: FileSettings) -> None:
        """Cross-key rules of an ``mtu`` scenario file (:func:`check_sweep`,
        :func:`check_muscles`; :func:`run_mtu` applies the same to a spec built in Python).

        Args:
            f: the file's settings (every key checked on its own), completed in place.

        Raises:
            StudyError: naming the key at fault.
        """
        check_sweep(f["mtu"])
        MuscleSource.check_source(f)
        check_muscles(f["muscles"])

    def check_names(self) -> None:
        """The muscles a scenario file names and its ``lm_norm`` against them, before anything
        runs (:func:`muscle_list`, :func:`sweep_lengths`, as the run does): ``muscles.select``,
        a given ``l/l_o`` not longer than a muscle's fibre thickness. A muscle file that cannot
        be read is left to the run, which reports it as that file's error.

        Raises:
            StudyError: naming the key at fault.
        """
        try:
            params, _ = muscle_list(self.muscles)
        except StudyError as exc:
            if exc.key == "muscles.file":
                return
            raise
        given = None if self.lm_norm is None else _series(self.lm_norm)
        for p in params:
            sweep_lengths(self.sweep, given, p)


#: The default force_length sweep's lengths l/l_o (0.4...1.6, step 0.05): each muscle keeps
#: those longer than its fibre thickness h/l_o (:func:`sweep_lengths`).
_FL_DEFAULT = SWEEP_DEFAULTS["force_length"]["lm_norm"]
#: that grid in words: ``0.4...1.6`` and ``step 0.05``
_FL_RANGE = f"{_FL_DEFAULT['start']:g}...{_FL_DEFAULT['stop']:g}"
_FL_STEP = f"step {(_FL_DEFAULT['stop'] - _FL_DEFAULT['start']) / (_FL_DEFAULT['num'] - 1):g}"


def _listed(value: Any) -> Any:
    """A tuple or array (a spec's series) as the list a file holds; anything else as it is."""
    return list(value) if isinstance(value, tuple | np.ndarray) else value


def check_sweep(m: dict[str, Any]) -> None:
    """The rules of ``[mtu]``, on a file's settings or a spec's values (:func:`run_mtu`): the
    sweep, its defaults (:data:`SWEEP_DEFAULTS`; the force_length default of ``lm_norm`` is
    left None, as it depends on the muscle: :func:`sweep_lengths`), every value a finite number,
    activations in [0, 1], one fixed value of the variable not swept, lengths > 0.

    Args:
        m: ``sweep``, ``activations``, ``lm_norm``, ``vm_norm``; completed in place (lists of
            floats).

    Raises:
        StudyError: naming the key at fault.
    """
    if m["sweep"] is None:
        raise StudyError("mtu.sweep", "is missing (allowed: force_length, force_velocity, "
                                      "passive)")
    if m["sweep"] not in SWEEP_DEFAULTS:
        raise unknown("mtu.sweep", m["sweep"], list(SWEEP_DEFAULTS), "value")
    defaults = SWEEP_DEFAULTS[m["sweep"]]
    for key in ("activations", "lm_norm", "vm_norm"):
        if m[key] is not None:
            m[key] = numbers(f"mtu.{key}", _listed(m[key]))
        elif not (key == "lm_norm" and m["sweep"] == "force_length"):
            m[key] = numbers(f"mtu.{key}", defaults[key])
    for a in m["activations"]:
        if not 0.0 <= a <= 1.0:
            raise StudyError("mtu.activations", f"must lie in [0, 1], got {a!r}")
    swept = "vm_norm" if m["sweep"] == "force_velocity" else "lm_norm"
    fixed = "lm_norm" if swept == "vm_norm" else "vm_norm"
    if len(m[fixed]) != 1:
        raise StudyError(f"mtu.{fixed}", f"must be one number for a {m['sweep']} sweep "
                                         f"(the swept variable is {swept})")
    if any(v <= 0 for v in m["lm_norm"] or ()):
        raise StudyError("mtu.lm_norm", "values must be > 0")


def check_muscles(mus: dict[str, Any]) -> None:
    """The rules of an ``mtu`` study's ``[muscles]``, on a file's settings or a spec's values
    (:func:`run_mtu`): a source (a set, a file, inline parameters or a loaded ``muscle_set``),
    inline parameters checked (:func:`_file_parameters`), a set's side (default ``r``).

    Args:
        mus: the ``[muscles]`` values; completed in place.

    Raises:
        StudyError: naming the key at fault.
    """
    if mus.get("parameters") is not None:
        params = mus["parameters"]
        items = list(params) if isinstance(params, list | tuple) else [params]
        mus["parameters"] = [_file_parameters(i, p) for i, p in enumerate(items)]
    elif mus.get("set") is None and mus.get("file") is None and mus.get("muscle_set") is None:
        raise StudyError("muscles.set", "is missing: give set, file or parameters")
    if mus.get("set") is not None and mus.get("side") is None:
        mus["side"] = "r"


def _file_parameters(i: int, p: Any) -> dict[str, Any]:
    """Inline MTU parameters ``i`` of a scenario file (:data:`PARAMETER_FIELDS`), checked."""
    from musclealloc.exceptions import MuscleError

    fields = list(PARAMETER_FIELDS)
    key = f"muscles.parameters[{i}]"
    if not isinstance(p, Mapping):
        raise StudyError(key, "must be a table of muscle parameters")
    for k in p:
        if k not in PARAMETER_FIELDS:
            raise unknown(f"{key}.{k}", k, fields)
    for k in fields[:5]:
        if k not in p:
            raise StudyError(f"{key}.{k}", "is missing")
    out = {"name": p["name"]}
    if not isinstance(p["name"], str):
        raise StudyError(f"{key}.name", "must be a string")
    for k in fields[1:]:
        if k in p:
            out[k] = finite_number(f"{key}.{k}", p[k])
    try:
        muscle_parameters(out)
    except MuscleError as exc:  # (named by the file's key, not the dataclass field)
        msg = str(exc)
        for file_key, attr in PARAMETER_FIELDS.items():
            if f"field {attr!r}" in msg:
                raise StudyError(f"{key}.{file_key}", msg.replace(f"field {attr!r}",
                                                                  f"{file_key!r}")) from None
        raise StudyError(key, msg) from None
    return out


@dataclass
class MtuResult(StudyResult):
    """An MTU study's result: ``curves`` is ``curves.csv``."""

    #: the sections of its report.html after the run table and the checks, in order
    #: (names of :data:`musclealloc.app.report.SECTIONS`)
    report_sections: ClassVar[tuple[str, ...]] = (
        "joint_moments", "curves", "muscle_forces", "group_forces", "activations",
        "solvers", "frames", "settings")

    curves: pd.DataFrame | None = None

    def tables(self, *, lambdas: bool = False) -> dict[str, pd.DataFrame]:
        """``curves.csv``."""
        return {"curves.csv": self.curves}


def _series(value: Any) -> np.ndarray:
    if isinstance(value, Mapping):
        return np.linspace(value["start"], value["stop"], int(value["num"]))
    return np.atleast_1d(np.asarray(value, float))


@register_study("mtu", MtuStudy)
def run_mtu(spec: MtuStudy, *, progress: Step | None = None) -> MtuResult:
    """Run an MTU curve study (see the module docstring).

    Args:
        spec: the study.
        progress: accepted for the common signature of the studies; not called (the study has
            no stages to report).
    """
    import dataclasses

    from musclealloc.muscles.curves import get_curve_set
    from musclealloc.muscles.mtu import mtu_forces

    m = {k: getattr(spec, k) for k in ("sweep", "activations", "lm_norm", "vm_norm")}
    check_sweep(m)  # the file's rules (check_file), for a spec built in Python
    mus = {f.name: getattr(spec.muscles, f.name) for f in dataclasses.fields(spec.muscles)}
    check_muscles(mus)
    source = dataclasses.replace(spec.muscles, side=mus["side"], parameters=(
        None if mus["parameters"] is None else tuple(mus["parameters"])))
    acts = m["activations"]
    given = None if m["lm_norm"] is None else np.asarray(m["lm_norm"], float)
    vm = np.asarray(m["vm_norm"], float)
    curves = get_curve_set(spec.muscles.curves)
    t0 = time.perf_counter()
    params, groups = muscle_list(source)
    rows: list[pd.DataFrame] = []
    trimmed: dict[str, float] = {}
    for p in params:
        lm = sweep_lengths(spec.sweep, given, p)
        if given is None and spec.sweep == "force_length" and lm[0] > _FL_DEFAULT["start"]:
            trimmed[p.name] = float(lm[0])
        lm_g, vm_g = np.broadcast_arrays(lm, vm)
        h = p.fiber_thickness
        l_m = lm_g * p.optimal_fiber_length
        x = np.sqrt(l_m**2 - h**2)
        cos_a = x / l_m
        l_mt = p.tendon_slack_length + x
        v_mt = vm_g * p.max_velocity / cos_a
        with stage("mtu", f"muscle {p.name!r}"):
            state = mtu_forces(p, l_mt, v_mt, curves=curves, on_slack="raise")
        for a in acts:
            swept = ("vm_norm", state.vm_norm) if spec.sweep == "force_velocity" else \
                ("lm_norm", state.lm_norm)
            fixed = ("lm_norm", state.lm_norm) if swept[0] == "vm_norm" else \
                ("vm_norm", state.vm_norm)
            rows.append(pd.DataFrame({
                swept[0]: swept[1],
                "activation": a,
                fixed[0]: fixed[1],
                "l_mt_m": l_mt,
                "v_mt_m_per_s": v_mt,
                "fiber_length_m": state.fiber_length,
                "fiber_velocity_m_per_s": state.fiber_velocity,
                "cos_alpha": state.cos_alpha,
                "f_L": curves.active_force_length(state.lm_norm),
                "f_V": curves.force_velocity(state.vm_norm),
                "f_PE": curves.passive_force_length(state.lm_norm),
                "f_active_N": a * state.f_ce_available,
                "f_passive_N": state.f_passive,
                "force_N": state.force(a),
                "muscle": p.name,
            }))
    frame = pd.concat(rows, ignore_index=True)
    info: dict[str, Any] = {"sweep": spec.sweep, "rows": int(len(frame)),
                            "curve_set": curves.name, "activations": list(acts)}
    notices: list[dict[str, str]] = []
    if given is None and spec.sweep == "force_length":
        info["lm_norm"] = {"default": f"{_FL_RANGE} {_FL_STEP}, above each muscle's fibre "
                                      "thickness",
                           "start": {p.name: trimmed.get(p.name, _FL_DEFAULT["start"])
                                     for p in params}}
        if trimmed:
            notices.append({"kind": "default_range", "message": (
                f"lm_norm not given: the default {_FL_RANGE} ({_FL_STEP}) starts above the fibre "
                "thickness h/l_o of " + ", ".join(
                    f"{n} at {v:g} (h/l_o = {_thickness(params, n):.4g})"
                    for n, v in trimmed.items()))})
    return MtuResult(
        kind="mtu", n_frames=0, curves=frame, timings_s={"curves": time.perf_counter() - t0},
        summary={
            "muscles": muscle_table([p.name for p in params], groups,
                                    [p.max_isometric_force for p in params]),
            "allocations": {},
            "curves": info,
            **({"notices": notices} if notices else {}),
        })


def _thickness(params: list[Any], name: str) -> float:
    p = next(q for q in params if q.name == name)
    return p.fiber_thickness / p.optimal_fiber_length


def muscle_list(source: MuscleSource) -> tuple[list[Any], dict[str, str]]:
    """The :class:`~musclealloc.muscles.mtu.MuscleParameters` of an ``mtu`` study's muscles
    (inline parameters, or the set / file restricted to ``select``) and muscle -> group.

    Args:
        source: the study's ``[muscles]`` (checked: :func:`check_muscles`).
    """
    if source.parameters:
        return [muscle_parameters(p) for p in source.parameters], {}
    mset = source.load()
    return ([m.params for m in mset.muscles],
            {m.name: (m.muscle_group or "") for m in mset.muscles})


def sweep_lengths(sweep: str, given: Any, p: Any) -> np.ndarray:
    """The normalised fibre lengths l/l_o of muscle ``p``: the ``lm_norm`` given (each must be
    longer than the fibre thickness h/l_o), else the sweep's default; the force_length default,
    0.4...1.6 (step 0.05), keeps the values longer than h/l_o (soleus: 0.45...1.6).

    Args:
        sweep: the sweep.
        given: ``lm_norm`` as given (an array), or None for the default.
        p: the muscle's :class:`~musclealloc.muscles.mtu.MuscleParameters`.

    Raises:
        StudyError: ``mtu.lm_norm``, a given value not longer than the fibre thickness.
    """
    ratio = p.fiber_thickness / p.optimal_fiber_length
    if given is None:
        lm = _series(SWEEP_DEFAULTS[sweep]["lm_norm"])
        return lm[lm * p.optimal_fiber_length > p.fiber_thickness]
    lm = np.atleast_1d(np.asarray(given, float))
    bad = lm * p.optimal_fiber_length <= p.fiber_thickness
    if np.any(bad):
        raise StudyError("mtu.lm_norm", f"the given l/l_o = {float(lm[bad][0]):g} is not longer "
                                        f"than the fibre thickness of muscle {p.name!r} (h/l_o "
                                        f"= {ratio:.4g}); leave lm_norm out for the default "
                                        "range, which starts above it")
    return lm
