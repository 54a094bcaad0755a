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
           "muscle_parameters"]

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
class MtuStudy:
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
        """Cross-key rules of an ``mtu`` scenario file: the sweep and its defaults
        (:data:`SWEEP_DEFAULTS`), activations in [0, 1], one fixed value of the variable not
        swept, one muscle source (inline parameters checked).

        Args:
            f: the file's settings (every key checked on its own), completed in place.

        Raises:
            StudyError: naming the key at fault.
        """
        m = f["mtu"]
        if m["sweep"] is None:
            raise StudyError("mtu.sweep", "is missing (allowed: force_length, force_velocity, "
                                          "passive)")
        defaults = SWEEP_DEFAULTS[m["sweep"]]
        for key in ("activations", "lm_norm", "vm_norm"):
            if m[key] is None:
                m[key] = numbers(f"mtu.{key}", defaults[key])
        for a in m["activations"]:
            if not 0.0 <= a <= 1.0:
                raise StudyError("mtu.activations", f"must lie in [0, 1], got {a!r}")
        swept = "vm_norm" if m["sweep"] == "force_velocity" else "lm_norm"
        fixed = "lm_norm" if swept == "vm_norm" else "vm_norm"
        if len(m[fixed]) != 1:
            raise StudyError(f"mtu.{fixed}", f"must be one number for a {m['sweep']} sweep "
                                             f"(the swept variable is {swept})")
        if any(v <= 0 for v in m["lm_norm"]):
            raise StudyError("mtu.lm_norm", "values must be > 0")
        mus = f["muscles"]
        MuscleSource.check_source(f)
        if mus["parameters"] is not None:
            params = mus["parameters"]
            items = params if isinstance(params, list) else [params]
            mus["parameters"] = [_file_parameters(i, p) for i, p in enumerate(items)]
        elif mus["set"] is None and mus["file"] is None:
            raise StudyError("muscles.set", "is missing: give set, file or parameters")
        if mus["set"] is not None and mus["side"] is None:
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
    except MuscleError as exc:
        raise StudyError(key, str(exc)) from None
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
    from musclealloc.muscles.curves import get_curve_set
    from musclealloc.muscles.mtu import mtu_forces

    if spec.sweep not in SWEEP_DEFAULTS:
        raise StudyError("mtu.sweep", f"must be one of {', '.join(SWEEP_DEFAULTS)}, got "
                                      f"{spec.sweep!r}")
    defaults = SWEEP_DEFAULTS[spec.sweep]
    acts = spec.activations if spec.activations is not None else defaults["activations"]
    lm = _series(spec.lm_norm if spec.lm_norm is not None else defaults["lm_norm"])
    vm = _series(spec.vm_norm if spec.vm_norm is not None else defaults["vm_norm"])
    curves = get_curve_set(spec.muscles.curves)
    t0 = time.perf_counter()
    if spec.muscles.parameters:
        params = [muscle_parameters(p) for p in spec.muscles.parameters]
        groups: dict[str, str] = {}
    else:
        mset = spec.muscles.load()
        params = [m.params for m in mset.muscles]
        groups = {m.name: (m.muscle_group or "") for m in mset.muscles}
    rows: list[pd.DataFrame] = []
    lm_g, vm_g = np.broadcast_arrays(lm, vm)
    for p in params:
        h = p.fiber_thickness
        l_m = lm_g * p.optimal_fiber_length
        if np.any(l_m <= h):
            bad = float(lm_g[l_m <= h][0])
            raise StudyError("mtu.lm_norm", f"l/l_o = {bad:g} is not longer than the fibre "
                                            f"thickness of muscle {p.name!r} (h/l_o = "
                                            f"{h / p.optimal_fiber_length:.4g})")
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
    return MtuResult(
        kind="mtu", n_frames=0, curves=frame, timings_s={"curves": time.perf_counter() - t0},
        summary={
            "muscles": muscle_table([p.name for p in params], groups,
                                    [p.max_isometric_force for p in params]),
            "allocations": {},
            "curves": {"sweep": spec.sweep, "rows": int(len(frame)), "curve_set": curves.name,
                       "activations": list(acts)},
        })
