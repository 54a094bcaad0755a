"""Run health: the checks of a finished study and the warnings of its run.

:func:`checks` compares a study's ``summary.json`` entries (:attr:`musclealloc.studies.
StudyResult.summary`) with the thresholds of :class:`Checks` (``[checks]`` of a scenario):
non-optimal allocation frames, the largest F/F0, the residual of the equations of motion, reserve
use against the joint moment and the residual actuators' peaks (OpenSim's guidelines), passive
forces, segment lengths against the
anthropometric ratios, the peak vertical GRF in body weights, the clean strides per leg and the
cluster-fit residual. It reads each quantity by its name (a :class:`Checks` key's ``needs``, a
name a result class ``provides``) wherever the summary holds it, in no kind's entry by the kind's
name: :func:`checks`. :func:`problems` turns a summary into one line per problem.
"""

from __future__ import annotations

import contextlib
import logging
import math
import warnings
from collections.abc import Iterator, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from musclealloc.studies.base import first_line as _first_line
from musclealloc.studies.base import toml_key

__all__ = ["Checks", "checks", "problems", "warning_lines", "logged_warnings",
           "warning_notices"]


#: OpenSim's guideline for reserve use: peak reserve below 10 % of the peak joint moment
_OPENSIM_RESERVE_FRACTION = 0.10


@dataclass(frozen=True)
class Checks:
    """Thresholds of the run-health checks (``[checks]``).

    Each key ``needs`` the quantities its check reads from a run's summary (their names in
    ``summary.json``); it applies to the kinds whose results provide one of them
    (:func:`musclealloc.studies.base.provided`: the ``provides`` of the kind's result class
    and of its nested specs, e.g. every allocation's ``non_optimal_frames``), so a new kind of
    study gets the checks of what it reports with no change here.
    """

    max_non_optimal_frames: int = field(default=0, metadata=toml_key(
        "max_non_optimal_frames", "allocated frames allowed to be not optimal",
        minimum=0, needs=("non_optimal_frames",)))
    max_force_f0: float = field(default=1.5, metadata=toml_key(
        "max_force_f0", "largest muscle force allowed, in F0", positive=True,
        needs=("max_force_over_f0",)))
    grf_bw_range: tuple[float, float] = field(default=(0.5, 3.0), metadata=toml_key(
        "grf_bw_range", "[low, high] peak vertical GRF in body weights",
        positive=True, needs=("peak_vertical_grf_bw",)))
    max_residual: float = field(default=10.0, metadata=toml_key(
        "max_residual", "largest unbalanced generalized force, N or N·m (OpenSim)",
        positive=True, needs=("max_eom_residual", "inverse_dynamics_residual")))
    max_bound_violation: float = field(default=1e-3, metadata=toml_key(
        "max_bound_violation", "largest step of an allocation's answer outside its bounds: a "
        "balanced joint's |λ| beyond ε (N·m), an activation beyond its bounds",
        positive=True, needs=("max_bound_violation",)))
    max_epsilon_fraction: float = field(default=0.01, metadata=toml_key(
        "max_epsilon_fraction", "the band ε a balanced joint may leave unbalanced / its peak "
        "moment", positive=True, needs=("epsilon_use",)))
    max_reserve_fraction: float = field(default=_OPENSIM_RESERVE_FRACTION, metadata=toml_key(
        "max_reserve_fraction", "peak reserve / peak joint moment (OpenSim: 10 %)",
        positive=True, needs=("reserve_use",)))
    max_residual_force_N: float = field(default=20.0, metadata=toml_key(
        "max_residual_force_N", "peak force of a residual actuator, N (OpenSim: below 10-20 N)",
        positive=True, needs=("residual_use",)))
    max_residual_moment_Nm: float = field(default=75.0, metadata=toml_key(
        "max_residual_moment_Nm",
        "peak moment of a residual actuator, N·m (OpenSim: below 75 N·m)", positive=True,
        needs=("residual_use",)))
    max_passive_f0: float = field(default=0.5, metadata=toml_key(
        "max_passive_f0", "largest passive muscle force, in F0", positive=True,
        needs=("max_passive_over_f0",)))
    segment_length_tolerance: float = field(default=0.35, metadata=toml_key(
        "segment_length_tolerance", "allowed |measured/anthropometric - 1|",
        positive=True, needs=("segment_lengths",)))
    max_fit_residual_m: float = field(default=0.003, metadata=toml_key(
        "max_fit_residual_m", "largest per-segment median cluster-fit residual (m)",
        positive=True, needs=("fit_residual_median_m",)))
    max_fit_residual_peak_m: float = field(default=0.01, metadata=toml_key(
        "max_fit_residual_peak_m", "largest cluster-fit residual of any frame and segment (m)",
        positive=True, needs=("fit_residual_max_m",)))
    max_ik_marker_error_m: float = field(default=0.2, metadata=toml_key(
        "max_ik_marker_error_m", "largest distance model marker - trial marker of model_ik in "
        "the sagittal plane (m)", positive=True, needs=("ik_marker_error_sagittal_max_m",)))
    max_joint_moment_Nm_per_kg: float = field(default=6.0, metadata=toml_key(
        "max_joint_moment_Nm_per_kg",
        "largest peak hip/knee/ankle moment per body mass in the strides, N·m/kg",
        positive=True, needs=("peak_joint_moment_Nm_per_kg",)))
    max_heel_strike_offset_s: float = field(default=0.08, metadata=toml_key(
        "max_heel_strike_offset_s", "largest |median plate heel strike - kinematic heel strike| "
        "per foot (s): the GRF's clock against the markers' or the IK's", positive=True,
        needs=("heel_strike_offset_s",)))
    max_foot_height_m: float = field(default=0.08, metadata=toml_key(
        "max_foot_height_m", "largest height of a loaded foot's body origin above its force's "
        "point (the floor), 10th percentile over the frames it carries (m): a model too small "
        "for the kinematics", positive=True, needs=("foot_height_m",)))
    max_scaling_issues: int = field(default=0, metadata=toml_key(
        "max_scaling_issues", "parts of the model's scaling not done (motion.scale_setup: a "
        "measurement not used, a path's lengths or the marker placement not done)", minimum=0,
        needs=("scaling_issues",)))
    min_strides: int = field(default=1, metadata=toml_key(
        "min_strides", "clean strides required per analysed leg", minimum=1,
        needs=("strides",)))

    @classmethod
    def from_settings(cls, table: Mapping[str, Any] | None) -> Checks:
        """From a scenario's resolved ``[checks]`` table (missing keys: the defaults)."""
        names = {f.name for f in cls.__dataclass_fields__.values()}
        return cls(**{k: (tuple(v) if isinstance(v, list) else v)
                      for k, v in (table or {}).items() if k in names})


def _largest(values: Mapping[str, Any] | None) -> tuple[str, float] | None:
    """The key and value of the largest finite entry of ``values`` (None: none finite)."""
    finite = {k: v for k, v in (values or {}).items() if v is not None and math.isfinite(v)}
    if not finite:
        return None
    key = max(finite, key=lambda k: finite[k])
    return key, finite[key]


def warning_lines(caught: Sequence[warnings.WarningMessage]) -> list[str]:
    """Distinct warnings, one line each, in the order first seen (RuntimeWarnings name where).

    Args:
        caught: the warnings recorded (``warnings.catch_warnings(record=True)``).
    """
    out: dict[str, None] = {}
    for w in caught:
        text = _first_line(str(w.message))
        if not issubclass(w.category, UserWarning):
            where = Path(w.filename)
            text = f"{w.category.__name__} ({where.parent.name}/{where.name}:{w.lineno}): {text}"
        out.setdefault(text, None)
    return list(out)


class _ListHandler(logging.Handler):
    def __init__(self) -> None:
        super().__init__(logging.WARNING)
        self.lines: list[str] = []

    def emit(self, record: logging.LogRecord) -> None:
        self.lines.append(_first_line(record.getMessage()))


@contextlib.contextmanager
def logged_warnings() -> Iterator[list[str]]:
    """Warnings logged by :mod:`fccf` and :mod:`musclealloc` during a run, as lines."""
    handler = _ListHandler()
    loggers = [logging.getLogger("fccf"), logging.getLogger("musclealloc")]
    for lg in loggers:
        lg.addHandler(handler)
    try:
        yield handler.lines
    finally:
        for lg in loggers:
            lg.removeHandler(handler)


def _check(name: str, value: Any, threshold: Any, passed: bool, message: str) -> dict[str, Any]:
    return {"name": name, "value": value, "threshold": threshold, "pass": bool(passed),
            "message": message}


def checks(th: Checks, result: Mapping[str, Any]) -> list[dict[str, Any]]:
    """The run-health checks of a finished analysis (``summary.json`` ``checks``).

    ``result`` holds the study's summary entries (:attr:`musclealloc.studies.base.StudyResult.
    summary`): each allocation's (``allocations``) ``non_optimal_frames``,
    ``max_force_over_f0``, ``max_eom_residual``, ``reserve_use``, ``max_passive_over_f0``; the
    study's ``inverse_dynamics_residual``, ``segment_lengths``, ``peak_vertical_grf_bw`` and
    ``fit_residual_median_m`` in one of its own entries (any object-valued entry but
    ``allocations``: the ``gait`` entry of a gait study) or at the top level; per leg
    ``strides`` and ``peak_vertical_grf_bw`` in the ``legs`` (side -> leg) of one of its
    entries (lab gait's) or of the top level, checked as ``"<side> leg: ..."``. A check runs on
    what the summary holds; the names are the :class:`Checks` keys' ``needs``, so a new kind's
    summary gets the checks of the quantities it provides with no change here.

    Args:
        th: the thresholds (the scenario's ``[checks]``).
        result: the summary entries (above).

    Returns:
        One dict per check: ``name``, ``value``, ``threshold``, ``pass``, ``message``.
    """
    out: list[dict[str, Any]] = []
    for key, a in (result.get("allocations") or {}).items():
        bad = a.get("non_optimal_frames") or {}
        n, limit = int(bad.get("count", 0)), int(th.max_non_optimal_frames)
        by = ", ".join(f"{st} {c}" for st, c in (bad.get("by_status") or {}).items())
        out.append(_check(
            f"{key}: non-optimal frames", n, limit, n <= limit,
            f"{key}: {n} of {a.get('frames')} frames not optimal ({by}) at frames "
            f"{bad.get('frames')} (frames.csv 'frame')" if n else f"{key}: every frame optimal"))
        ratio = a.get("max_force_over_f0")
        limit_f = float(th.max_force_f0)
        if ratio is not None and not math.isnan(ratio):  # (NaN: no frame solved, above)
            out.append(_check(
                f"{key}: max F/F0", ratio, limit_f, ratio <= limit_f,
                f"{key}: muscle {a.get('max_force_muscle')} reaches {ratio:.3g} F0 (threshold "
                f"{limit_f:g} F0; check the marker mapping, the muscle set and its scaling)"))
        eom = a.get("max_eom_residual")
        limit_r = float(th.max_residual)
        if eom is not None and math.isnan(eom):  # (no frame solved: nothing is balanced)
            out.append(_check(
                f"{key}: residual", None, limit_r, False,
                f"{key}: no frame solved: the residual of the equations of motion is not "
                f"computed (threshold {limit_r:g})"))
        elif eom is not None:
            out.append(_check(
                f"{key}: residual", eom, limit_r, eom <= limit_r,
                f"{key}: the allocation leaves up to {eom:.3g} N or N·m of the equations of "
                f"motion unbalanced (threshold {limit_r:g}; OpenSim: peak residual forces below "
                "10-20 N)"))
        viol = a.get("max_bound_violation")
        limit_b = float(th.max_bound_violation)
        if viol is not None and not math.isnan(viol):  # (NaN: no frame solved, above)
            out.append(_check(
                f"{key}: bound violation", viol, limit_b, viol <= limit_b,
                f"{key}: the answer steps up to {viol:.3g} outside its bounds (a balanced "
                f"joint's moment left beyond ε to a torque the muscles do not make, N·m, or an "
                f"activation beyond its bounds; threshold {limit_b:g})"))
        limit_e = float(th.max_epsilon_fraction)
        for joint, eu in (a.get("epsilon_use") or {}).items():
            fr = eu["fraction"]
            out.append(_check(
                f"{key}: epsilon {joint}", fr, limit_e, fr <= limit_e,
                f"{key}: ε = {eu['epsilon_Nm']:.3g} N·m lets the muscles leave {100 * fr:.4g} % "
                f"of the {joint}'s peak moment {eu['peak_joint_moment_Nm']:.3g} N·m unbalanced "
                f"(threshold {100 * limit_e:g} %"
                + ("; a smaller allocation.epsilon)" if fr > limit_e else ")")))
        limit_q = float(th.max_reserve_fraction)
        for joint, ru in (a.get("reserve_use") or {}).items():
            fr = ru["fraction"]
            out.append(_check(
                f"{key}: reserve {joint}", fr, limit_q, fr <= limit_q,
                f"{key}: the {joint} reserve reaches {ru['peak_reserve_Nm']:.3g} N·m, "
                f"{100 * fr:.4g} % of the peak joint moment {ru['peak_joint_moment_Nm']:.3g} N·m "
                + (f"(OpenSim: below {100 * limit_q:g} %" if limit_q == _OPENSIM_RESERVE_FRACTION
                   else f"(threshold {100 * limit_q:g} %; OpenSim: below "
                        f"{100 * _OPENSIM_RESERVE_FRACTION:g} %")
                + ("; the muscles cannot carry the joint)" if fr > limit_q else ")")))
        for name, ru in (a.get("residual_use") or {}).items():
            force = ru["unit"] == "N"
            lim = float(th.max_residual_force_N if force else th.max_residual_moment_Nm)
            out.append(_check(
                f"{key}: residual {name}", ru["peak"], lim, ru["peak"] <= lim,
                f"{key}: the residual actuator {name} reaches {ru['peak']:.3g} {ru['unit']} "
                f"(threshold {lim:g} {ru['unit']}; OpenSim: peak residual forces below 10-20 N, "
                "moments below 75 N·m"
                + ("; the kinematics, the mass distribution and the GRF disagree: a residual "
                   "reduction (RRA) or the model's masses)" if ru["peak"] > lim else ")")))
        pas = a.get("max_passive_over_f0")
        limit_p = float(th.max_passive_f0)
        if pas is not None and not math.isnan(pas):
            share = a.get("max_passive_share_of_force")
            out.append(_check(
                f"{key}: max passive F/F0", pas, limit_p, pas <= limit_p,
                f"{key}: muscle {a.get('max_passive_muscle')} carries {pas:.3g} F0 passively "
                + (f"({100 * share:.3g} % of its force) " if share is not None else "")
                + f"at frame {a.get('max_passive_frame')} (threshold {limit_p:g} F0: fibres "
                "stretched far beyond optimal length; check the scaling and the marker mapping)"))
    max_res = float(th.max_residual)
    id_res = _whole(result, "inverse_dynamics_residual")
    if id_res is not None and math.isnan(id_res):
        out.append(_check(
            "inverse dynamics residual", None, max_res, False,
            f"inverse dynamics: no frame has a residual (every frame NaN; threshold {max_res:g})"))
    elif id_res is not None:
        out.append(_check(
            "inverse dynamics residual", id_res, max_res, id_res <= max_res,
            f"inverse dynamics leaves {id_res:.3g} N or N·m unbalanced (threshold {max_res:g}; "
            "OpenSim: peak residual forces below 10-20 N)"))
    tol = float(th.segment_length_tolerance)
    for seg, sl in (_whole(result, "segment_lengths") or {}).items():
        r = sl["ratio"]
        out.append(_check(
            f"{seg} length / anthropometric", r, [1.0 - tol, 1.0 + tol], abs(r - 1.0) <= tol,
            f"{seg}: {sl['measured']} {sl['measured_m']:.3g} m is {r:.2f} x {sl['expected_m']:.3g}"
            f" m ({sl['table']}; allowed {1 - tol:g}-{1 + tol:g}: check [subject] height_m, "
            "the marker mapping and the units)"))
    grf = _whole(result, "peak_vertical_grf_bw")
    lo, hi = th.grf_bw_range
    if grf is not None and math.isfinite(grf):
        out.append(_check(
            "peak vertical GRF / body weight", grf, [lo, hi], lo <= grf <= hi,
            f"peak vertical GRF is {grf:.3g} body weights (expected {lo:g}-{hi:g}; check "
            "[subject] mass_kg, the plate and the force units)"))
    issues = _whole(result, "scaling_issues")
    if issues is not None:
        limit_s = int(th.max_scaling_issues)
        out.append(_check(
            "model scaling", len(issues), limit_s, len(issues) <= limit_s,
            "the model's scaling: " + ("; ".join(issues) if issues else "complete")
            + (f" (threshold {limit_s})" if issues else "")))
    need = int(th.min_strides)
    for side, leg in _per_leg(result, "strides"):
        n = len(leg["strides"])
        out.append(_check(
            f"{side} leg: clean strides", n, need, n >= need,
            f"{side} leg: {n} clean stride(s) (at least {need} required; "
            f"{len(leg.get('excluded_strides') or [])} excluded)"))
    limit = float(th.max_fit_residual_m)
    med = _whole(result, "fit_residual_median_m") or {}
    if med:
        seg = max(med, key=lambda k: med[k])
        out.append(_check(
            "cluster-fit residual (median, worst segment)", med[seg], limit, med[seg] <= limit,
            f"cluster {seg}: median fit residual {1e3 * med[seg]:.2f} mm (threshold "
            f"{1e3 * limit:.2g} mm; skin movement, a moved marker or swapped labels)"))
    peak_limit = float(th.max_fit_residual_peak_m)
    worst = _largest(_whole(result, "fit_residual_max_m"))
    if worst:  # (a marker moved or mislabelled in a few frames: the median does not see it)
        seg, v = worst
        out.append(_check(
            "cluster-fit residual (worst frame and segment)", v, peak_limit, v <= peak_limit,
            f"cluster {seg}: fit residual up to {1e3 * v:.3g} mm in a frame (threshold "
            f"{1e3 * peak_limit:.2g} mm; a marker moved, swapped or written as a position in "
            "some frames)"))
    ik_limit = float(th.max_ik_marker_error_m)
    # in the sagittal plane: a planar model's markers cannot leave it, so their lateral error
    # (a lab origin 0.5 m to the side puts 0.5 m in each) does not move the IK's solution
    worst = _largest(_whole(result, "ik_marker_error_sagittal_max_m"))
    if worst:  # (subject01's arm markers, which the lower-body model does not follow: 76 mm)
        mk, v = worst
        out.append(_check(
            "IK marker error (worst frame and marker)", v, ik_limit, v <= ik_limit,
            f"marker {mk}: the posed model's marker up to {1e3 * v:.4g} mm from the trial's in "
            f"the sagittal plane (threshold {1e3 * ik_limit:.4g} mm; a marker moved, swapped or "
            "written as a position in some frames, or placed elsewhere on the model)"))
    limit_m = float(th.max_joint_moment_Nm_per_kg)
    whole_kg = _whole(result, "peak_joint_moment_Nm_per_kg")
    for side, per_kg in ([("", whole_kg)] if whole_kg else []) + [
            (side, leg["peak_joint_moment_Nm_per_kg"])
            for side, leg in _per_leg(result, "peak_joint_moment_Nm_per_kg")]:
        worst = _largest(per_kg)
        if not worst:
            continue
        joint, v = worst
        leg = f"{side} leg: " if side else ""
        out.append(_check(
            f"{leg}peak joint moment / body mass", v, limit_m, v <= limit_m,
            f"{leg}the {joint} moment peaks at {v:.3g} N·m/kg in the strides (threshold "
            f"{limit_m:g} N·m/kg; walking peaks 1-2 N·m/kg: check the force and moment units "
            "of the GRF file, e.g. a free torque in N·mm, and [subject] mass_kg)"))
    hs_limit = float(th.max_heel_strike_offset_s)
    for side, leg in _per_leg(result, "heel_strike_offset_s"):
        off = leg["heel_strike_offset_s"]
        if off is None:  # (no plate heel strike with a marker one near it)
            continue
        n = len(leg.get("heel_strike_offsets_s") or ())
        out.append(_check(
            f"{side} leg: plate vs kinematic heel strikes", off, hs_limit, abs(off) <= hs_limit,
            f"{side} foot: the plates' heel strikes come {1e3 * off:+.0f} ms after the "
            f"kinematic ones (median of {n}; threshold ±{1e3 * hs_limit:.0f} ms; the heel "
            "farthest forward of the pelvis, Zeni et al. 2008, comes 17-42 ms early in OpenSim's "
            "subject01 and Winter's trial): a GRF out of sync with the markers or the IK (an "
            "analog delay, a trigger offset, a time column shifted), or heel strikes the "
            "kinematics misplace (a shuffling gait)"))
    fh_limit = float(th.max_foot_height_m)
    for side, leg in _per_leg(result, "foot_height_m"):
        h = leg["foot_height_m"]
        out.append(_check(
            f"{side} leg: foot height above the floor", h, fh_limit, h <= fh_limit,
            f"{side} foot: its body's origin stays {h:.3g} m or more above the point of its "
            f"ground reaction (the floor) while it carries the body (10th percentile; threshold "
            f"{fh_limit:g} m; subject01_scaled 0.051 m): the model's legs too short for these "
            "kinematics (an unscaled model, or the IK of another model?); a foot body whose "
            "origin lies higher above the sole: raise [checks] max_foot_height_m"))
    for side, leg in _per_leg(result, "peak_vertical_grf_bw"):
        grf = leg["peak_vertical_grf_bw"]
        out.append(_check(
            f"{side} leg: peak vertical GRF / body weight", grf, [lo, hi], lo <= grf <= hi,
            f"{side} foot: peak vertical GRF is {grf:.3g} body weights (expected {lo:g}-{hi:g}; "
            "check [subject] mass_kg, the plates and the force units)"))
    return out


def _entries(result: Mapping[str, Any]) -> list[Mapping[str, Any]]:
    """The study's own entries of a summary: its object-valued entries but ``allocations``
    (``gait``, ``lab_gait``, a new kind's own)."""
    return [v for k, v in result.items() if k != "allocations" and isinstance(v, Mapping)]


def _whole(result: Mapping[str, Any], name: str) -> Any:
    """The value of the study-level quantity ``name`` (a name a result class ``provides``):
    in one of the study's own entries (:func:`_entries`), else at the summary's top level; None
    when the summary holds neither."""
    for entry in _entries(result):
        if name in entry:
            return entry[name]
    return result.get(name)


def _per_leg(result: Mapping[str, Any], name: str) -> list[tuple[str, Mapping[str, Any]]]:
    """``(side, leg)`` of every leg holding the quantity ``name``: the ``legs`` (side -> leg
    object) of the study's own entries (:func:`_entries`) and of the top level."""
    out = []
    for holder in [*_entries(result), result]:
        legs = holder.get("legs")
        if isinstance(legs, Mapping):
            out += [(str(side), leg) for side, leg in legs.items()
                    if isinstance(leg, Mapping) and name in leg]
    return out


def problems(summary: Mapping[str, Any]) -> tuple[list[str], int]:
    """One line per failed check and per warning of a summary; the number of failed checks."""
    failed = [c for c in summary.get("checks") or [] if not c.get("pass", True)]
    lines = [str(c.get("message") or c.get("name")) for c in failed]
    lines += [f"warning: {w}" for w in summary.get("warnings") or []]
    for key, a in (summary.get("allocations") or {}).items():
        lines += [f"{key}: {w}" for w in a.get("warnings") or []]
    return lines, len(failed)


def warning_notices(lines: Sequence[str]) -> list[dict[str, str]]:
    """The resamplings and unit guesses among the warnings of a run.

    Args:
        lines: the run's warning lines (:func:`warning_lines`, :func:`logged_warnings`).

    Returns:
        ``{"kind": "resampling" | "units", "message": line}`` for each such line.
    """
    out = []
    for w in lines:
        low = w.lower()
        if "resampled" in low:
            out.append({"kind": "resampling", "message": w})
        elif "look like" in low or "units" in low:
            out.append({"kind": "units", "message": w})
    return out
