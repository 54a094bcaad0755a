"""Kind ``lab_gait``: both legs (or one), every clean stride, of a lab's static + walking marker
trials and force plates (:func:`fccf.gait.lab.lab_gait_inverse_dynamics`).

Outputs (:meth:`LabGaitResult.tables`, :meth:`LabGaitResult.write_files`): per leg
``joint_moments_<side>.csv`` (one leg: ``joint_moments.csv``) over the whole trial with
``stride_pct``, ``stride`` and ``status`` per frame, the per-stride table ``<stem>_strides.csv``
(0-100 %, column ``stride``), ``<stem>_mean_sd.csv`` and the figure ``<stem>.png`` (every
stride, mean, mean ± SD band). Errors of the data (``fccf.exceptions.DataError``: < 3 visible
markers of a cluster, a plate touched by both feet, NaN force channels, no clean stride, ...)
are one line naming the key. Lengths m, moments N·m, forces N.
"""

from __future__ import annotations

import time
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, ClassVar

import numpy as np
import pandas as pd

from musclealloc.studies.base import (
    CheckedSpec,
    FilePath,
    OrFalse,
    Step,
    StudyError,
    StudyResult,
    Subject,
    c3d_rates,
    check_marker_cutoff,
    check_nyquist,
    first_line,
    heel_strike_entry,
    nanmax,
    register_study,
    section,
    stage,
    toml_key,
)
from musclealloc.studies.keys import FileSettings, file_path, unknown

__all__ = ["LabGaitStudy", "LabGaitResult", "run_lab_gait", "check_inputs"]

_AXES = ("X", "Y", "Z", "-X", "-Y", "-Z")
#: a model_ik trial whose markers lie further than this (m) to the side of the planar model
#: (:attr:`fccf.bodies.modelik.IKResult.lateral_offset_m`; a lab origin at a plate's corner) has
#: an ``ik_lateral_offset`` notice (subject01's: 0.6 mm)
LATERAL_OFFSET_NOTICE_M = 0.05


@dataclass(frozen=True)
class LabGaitStudy(CheckedSpec):
    """A lab gait study (kind ``lab_gait``): static and walking trials (``.trc`` or C3D), the
    plates (GRF ``.mot`` or the C3D's analog channels), the marker set, the filters."""

    static_markers_file: FilePath | None = field(default=None, metadata=toml_key(
        "motion.static_markers", "static calibration trial (.trc or .c3d)"))
    markers_file: FilePath | None = field(default=None, metadata=toml_key(
        "motion.markers", "user .trc marker file"))
    grf_file: FilePath | None = field(default=None, metadata=toml_key(
        "motion.grf", "user GRF .mot file"))
    marker_set: str = field(default="opensim_gait10dof18musc", metadata=toml_key(
        "motion.marker_set", "fccf.motion.markersets preset name or a marker-set TOML file",
        file_suffix=".toml"))
    side: str = field(default="both", metadata=toml_key(
        "motion.side", "leg of the plate", allowed=("right", "left", "both")))
    forward_axis: str = field(default="X", metadata=toml_key(
        "motion.forward", "file axis of progression", allowed=_AXES))
    up_axis: str = field(default="Y", metadata=toml_key(
        "motion.up", "file vertical axis", allowed=_AXES))
    subject: Subject = field(default_factory=Subject, metadata=section("subject"))
    anthropometry: str = field(default="default", metadata=toml_key(
        "analysis.anthropometry", "segment parameters of the leg",
        allowed=("winter", "deleva", "default")))
    cutoff_hz: OrFalse[float] = field(default=6.0, metadata=toml_key(
        "analysis.cutoff_hz", "marker low-pass cut-off (Hz); false: no "
        "filtering", positive=True))
    segment_parameters_file: FilePath | None = field(default=None, metadata=toml_key(
        "analysis.segment_parameters",
        "OpenSim .osim model whose thigh, leg, foot are used"))
    segments_from_model: bool = field(default=False, metadata=toml_key(
        "analysis.segments_from_model", "thigh, leg and foot masses, centres and inertias from "
        "motion.model (the scaled model with motion.scale_setup) instead of the anthropometric "
        "tables"))
    hip_method: str | None = field(default=None, metadata=toml_key(
        "analysis.hip_method", "hip regression (default: the marker set's)",
        allowed=("harrington", "bell", "davis")))
    grf_cutoff_hz: OrFalse[float | str] = field(default=None, metadata=toml_key(
        "analysis.grf_cutoff_hz",
        'GRF low-pass (Hz), "markers" (= cutoff_hz) or false', positive=True,
        file_default=False))
    antialias_hz: OrFalse[float | str] = field(default="auto", metadata=toml_key(
        "analysis.antialias_hz",
        'anti-alias before resampling the plates (Hz), "auto" or false', positive=True))
    filter_order: int = field(default=2, metadata=toml_key(
        "analysis.filter_order", "Butterworth order of the marker and GRF low-pass",
        minimum=1))
    contact_threshold_n: float = field(default=20.0, metadata=toml_key(
        "analysis.contact_threshold_n", "vertical force of a plate contact (N)",
        positive=True))
    max_plate_distance_m: float = field(default=0.10, metadata=toml_key(
        "analysis.max_plate_distance_m",
        "a contact's CoP this close to its foot's heel-toe line", positive=True))
    max_length_change_m: OrFalse[float] = field(default=0.015, metadata=toml_key(
        "analysis.max_length_change_m",
        "thigh/leg length, walking vs static (m); false: off", positive=True))
    max_centre_gap_m: OrFalse[float] = field(default=0.040, metadata=toml_key(
        "analysis.max_centre_gap_m",
        "joint centre from both adjacent clusters (m); false: off", positive=True))
    kinematics: str = field(default="markers", metadata=toml_key(
        "analysis.kinematics_from", "joint centres and segment poses: from the markers, the "
        "scaled model calibrated on the static trial, the model posed by an IK on the walking "
        "markers, or by an OpenSim IK .mot (fccf.gait.lab)",
        allowed=("markers", "model_calibration", "model_ik", "ik_mot")))
    model_file: FilePath | None = field(default=None, metadata=toml_key(
        "motion.model", "the subject's scaled OpenSim model (.osim) for kinematics "
        "model_calibration, model_ik, ik_mot"))
    scale_setup_file: FilePath | None = field(default=None, metadata=toml_key(
        "motion.scale_setup", "OpenSim ScaleTool setup (.xml): the generic model (motion.model, "
        "else the setup's model_file) scaled to the static trial and its markers placed, as "
        "musclealloc scale does; kinematics model_calibration and model_ik then use the scaled "
        "model (written as scaled_model.osim)"))
    ik_mot_file: FilePath | None = field(default=None, metadata=toml_key(
        "motion.ik_mot", "OpenSim IK result (.mot) for kinematics = \"ik_mot\""))
    ik_setup_file: FilePath | None = field(default=None, metadata=toml_key(
        "motion.ik_setup", "OpenSim IK setup (.xml) whose IKMarkerTask weights "
        "model_ik uses (default: 1 for every model marker)"))
    foot_markers: str = field(default="auto", metadata=toml_key(
        "analysis.foot_markers", "heel/toe markers for the contacts: the marker set's or "
        "the model's (fccf.gait.lab)", allowed=("auto", "measured", "model")))
    knee_moment: str = field(default="centre", metadata=toml_key(
        "analysis.knee_moment", "knee moment about the joint centre, or the generalized "
        "force of the model's moving knee (OpenSim's knee_angle moment)",
        allowed=("centre", "generalized")))

    #: a scenario file with ``[motion] static_markers`` (or ``ik_mot``) is of this kind
    file_marks: ClassVar[tuple[str, ...]] = ("motion.static_markers", "motion.ik_mot")

    @classmethod
    def check_file(cls, f: FileSettings) -> None:
        """Cross-key rules of a ``lab_gait`` scenario file: the required files and body mass and
        the choices that need a posed model (:func:`check_inputs`, as :func:`run_lab_gait`
        checks a spec built in Python), the marker set (a preset or a ``.toml`` file), the
        segment parameters' model, the filter choices (``false`` -> None).

        Args:
            f: the file's settings (every key checked on its own), completed in place.

        Raises:
            StudyError: naming the key at fault.
        """
        mo, an, sub = f["motion"], f["analysis"], f["subject"]
        check_inputs({**{k: mo.get(k) for k in ("static_markers", "markers", "grf", "model",
                                                "ik_mot", "scale_setup")},
                      **{k: an.get(k) for k in ("kinematics_from", "knee_moment",
                                                "foot_markers")},
                      "mass_kg": sub.get("mass_kg")})
        name = mo["marker_set"]
        from fccf.motion.markersets import PRESETS

        if name not in PRESETS:
            if Path(name).expanduser().suffix.lower() != ".toml":
                raise unknown("motion.marker_set", name, list(PRESETS),
                              "marker-set preset (or give a .toml file)")
            mo["marker_set"] = file_path("motion.marker_set", name, f.base_dir)
            f.files["motion.marker_set"] = Path(mo["marker_set"])
        if an.get("segments_from_model"):
            if an.get("segment_parameters") is not None:
                raise StudyError("analysis.segments_from_model", "and analysis.segment_parameters "
                                                                 "are both given: one or the other")
            if mo.get("model") is None and mo.get("scale_setup") is None:
                raise StudyError("analysis.segments_from_model", "needs motion.model (or "
                                                                 "motion.scale_setup)")
        if an.get("segment_parameters") is not None or an.get("segments_from_model"):
            if an.get("segment_parameters") is not None and Path(
                    an["segment_parameters"]).suffix.lower() != ".osim":
                raise StudyError("analysis.segment_parameters",
                                 f"must be an OpenSim .osim model: {an['segment_parameters']}")
            if "anthropometry" in f.given_in("analysis") or "age_group" in f.given_in("subject"):
                key = ("analysis.anthropometry" if "anthropometry" in f.given_in("analysis")
                       else "subject.age_group")
                raise StudyError(key, "does not apply with analysis.segment_parameters or "
                                      "segments_from_model (the segments are the model's)")
        f.off("analysis.cutoff_hz", "must be a frequency (Hz) or false")
        check_marker_cutoff(mo, an["cutoff_hz"], c3d=True)
        for key, word in (("grf_cutoff_hz", "markers"), ("antialias_hz", "auto")):
            v = an[key]
            if v is True or (isinstance(v, str) and v != word):
                raise StudyError(f"analysis.{key}", f'must be a frequency (Hz), "{word}" or '
                                                    f"false, got {v!r}")
            if v is False:
                an[key] = None
        if an["grf_cutoff_hz"] == "markers" and an["cutoff_hz"] is None:
            raise StudyError("analysis.grf_cutoff_hz", '"markers" needs analysis.cutoff_hz (the '
                                                       "markers are not filtered)")
        _check_grf(an, mo)
        for key in ("max_length_change_m", "max_centre_gap_m"):
            f.off(f"analysis.{key}", "must be a length (m) or false")
        f.low_high("checks.grf_bw_range")


def _check_grf(an: Mapping[str, Any], mo: Mapping[str, Any]) -> None:
    """A GRF ``.mot``'s length unit (:class:`fccf.motion.io.GrfUnitError`: an unknown declared
    unit, a file in mm read as m), and ``analysis.grf_cutoff_hz`` and ``antialias_hz`` (numbers;
    "markers" is the markers' cut-off, also applied at the plates' rate) below the Nyquist
    frequency of the GRF they filter: a ``.mot``'s rate from its time column (the file read
    once), a C3D's plates' from
    its ``ANALOG:RATE`` (:func:`~musclealloc.studies.base.c3d_rates`, the rate of the times
    :func:`fccf.motion.io.read_c3d_force_plates` gives). A file that cannot be read, or a C3D
    without ezc3d, is left to the run, which names it: the run had refused them only after the
    joint centres.

    Raises:
        StudyError: at the key, naming the cut-off, the Nyquist frequency and the file.
    """
    cut = {k: (an["cutoff_hz"] if an[k] == "markers" else an[k])
           for k in ("grf_cutoff_hz", "antialias_hz")}
    cut = {k: v for k, v in cut.items()
           if isinstance(v, int | float) and not isinstance(v, bool)}
    grf = mo.get("grf")
    suffix = str(grf).lower() if isinstance(grf, str | Path) else ""
    if not suffix.endswith((".mot", ".c3d")) or (not cut and suffix.endswith(".c3d")):
        return
    if suffix.endswith(".c3d"):
        rate, how = c3d_rates(grf)[1], "its ANALOG:RATE"
        if rate is None:
            return
    else:
        from fccf.exceptions import FccfError
        from fccf.motion.io import GrfUnitError, read_grf_plates, read_mot

        try:
            table = read_mot(grf)
            t = np.asarray(table["time"], float)
        except (FccfError, KeyError):
            return
        try:  # its length unit (a file in mm without units=): said now, not after the IK
            read_grf_plates(grf, table=table)
        except GrfUnitError as exc:
            raise StudyError("motion.grf", first_line(str(exc))) from None
        except FccfError:
            pass  # (the run names the file's other faults)
        if not cut or t.size < 2 or not t[-1] > t[0]:
            return
        rate, how = (t.size - 1) / (t[-1] - t[0]), "its times"
    for key, v in cut.items():
        check_nyquist(f"analysis.{key}", v, rate, f"the GRF of {grf}", how)


@dataclass
class LabGaitResult(StudyResult):
    """A lab gait study's result: ``lab`` is :class:`fccf.gait.lab.LabGaitResult` (legs,
    strides, joint centres, contacts)."""

    #: summary quantities (:attr:`StudyResult.provides`): per leg, in ``lab_gait``
    provides: ClassVar[tuple[str, ...]] = ("strides", "peak_vertical_grf_bw",
                                           "fit_residual_median_m", "fit_residual_max_m",
                                           "ik_marker_error_max_m",
                                           "ik_marker_error_sagittal_max_m",
                                           "peak_joint_moment_Nm_per_kg",
                                           "heel_strike_offset_s", "scaling_issues")
    #: the sections of its report.html after the run table and the checks, in order
    #: (names of :data:`musclealloc.app.report.SECTIONS`)
    report_sections: ClassVar[tuple[str, ...]] = (
        "model_scaling", "legs", "curves", "muscle_forces", "group_forces", "activations",
        "solvers", "frames", "settings")

    lab: Any = None
    #: the model the run scaled (``motion.scale_setup``): :class:`musclealloc.scaling.ScaledModel`
    scaled: Any = None

    def _stems(self) -> dict[str, str]:
        single = len(self.lab.legs) == 1
        return {side: "joint_moments" if single else f"joint_moments_{side}"
                for side in self.lab.legs}

    def tables(self, *, lambdas: bool = False) -> dict[str, pd.DataFrame]:
        """Per leg: the frames, the strides and their mean ± SD."""
        out: dict[str, pd.DataFrame] = {}
        for side, stem in self._stems().items():
            leg = self.lab.legs[side]
            out[f"{stem}.csv"] = leg.to_dataframe()
            strides = leg.per_stride()
            out[f"{stem}_strides.csv"] = pd.concat(
                [t.assign(stride=k) for k, t in enumerate(strides)], ignore_index=True)
            out[f"{stem}_mean_sd.csv"] = leg.mean_sd()
        return out

    def write_files(self, folder: Path) -> list[str]:
        """Per leg the figure ``<stem>.png``; the scaled model ``scaled_model.osim`` when the run
        scaled one."""
        names = []
        for side, stem in self._stems().items():
            self.lab.legs[side].plot(Path(folder) / f"{stem}.png")
            names.append(f"{stem}.png")
        if self.scaled is not None:
            with stage("output", "cannot write scaled_model.osim"):
                self.scaled.write(Path(folder) / "scaled_model.osim")
            names.append("scaled_model.osim")
        return names


_POSED = ("model_ik", "ik_mot")


def check_inputs(v: dict[str, Any]) -> None:
    """The inputs a lab gait study needs, on a file's settings (``check_file``) or a spec's
    values (:func:`run_lab_gait`): the walking markers, the plates and the static trial (not
    with ``kinematics_from = "ik_mot"``, whose joint centres are the model's), the body mass,
    the model (and IK ``.mot``) of the model kinematics, and the choices that need the model
    posed in every frame (``knee_moment = "generalized"``, ``foot_markers = "model"``).

    Args:
        v: ``static_markers``, ``markers``, ``grf``, ``model``, ``ik_mot``, ``scale_setup``
            (paths or None), ``kinematics_from``, ``knee_moment``, ``foot_markers``,
            ``mass_kg``.

    Raises:
        StudyError: naming the key at fault.
    """
    kin = v["kinematics_from"]
    needed = ("markers", "grf") if kin == "ik_mot" else ("static_markers", "markers", "grf")
    for key in needed:
        if v[key] is None:
            raise StudyError(f"motion.{key}", "is missing: a lab_gait study needs "
                                              "static_markers, markers and grf (static_markers "
                                              'may be left out with kinematics_from = "ik_mot")')
    if v["mass_kg"] is None:
        raise StudyError("subject.mass_kg", "is missing: a lab_gait study needs the body mass "
                                            "(kg)")
    if v.get("scale_setup") is not None and kin not in ("model_calibration", "model_ik"):
        raise StudyError("motion.scale_setup", f'does not apply with kinematics_from = "{kin}": '
                                               "the scaled model is for model_calibration and "
                                               "model_ik (an IK .mot is its own model's)")
    if kin != "markers" and v["model"] is None and v.get("scale_setup") is None:
        raise StudyError("motion.model", f'is missing: kinematics_from = "{kin}" needs the '
                                         "subject's scaled OpenSim model (.osim), or a generic "
                                         "one and motion.scale_setup")
    if kin == "ik_mot" and v["ik_mot"] is None:
        raise StudyError("motion.ik_mot", 'is missing: kinematics_from = "ik_mot" needs the IK '
                                          ".mot")
    for key, value in (("knee_moment", "generalized"), ("foot_markers", "model")):
        if v[key] == value and kin not in _POSED:
            raise StudyError(f"analysis.{key}", f"'{value}' needs kinematics_from = "
                                                '"model_ik" or "ik_mot"')


def _error_key(spec: LabGaitStudy, text: str) -> str:
    """The scenario key of a :func:`fccf.gait.lab.lab_gait_inverse_dynamics` error: the file or
    choice its message starts with (``motion`` when none)."""
    for key, value in (("motion.static_markers", spec.static_markers_file),
                       ("motion.markers", spec.markers_file), ("motion.grf", spec.grf_file),
                       ("analysis.segment_parameters", spec.segment_parameters_file),
                       ("motion.marker_set", spec.marker_set), ("motion.model", spec.model_file),
                       ("motion.ik_mot", spec.ik_mot_file),
                       ("motion.ik_setup", spec.ik_setup_file)):
        if value and text.startswith(str(value)):
            return key
    if text.startswith(("marker set", "preset")):
        return "motion.marker_set"
    if text.startswith("segment '"):  # a cluster of the walking trial (gaps, fit residual)
        return "motion.markers"
    if text.startswith("height "):
        return "subject.height_m"
    if text.startswith("mass "):
        return "subject.mass_kg"
    return "motion"


def _read_markers(spec: LabGaitStudy, key: str, path: str) -> Any:
    """A ``.trc`` or C3D marker trial (the unit check on the ``up`` axis: a Z-up ``.trc`` had been
    checked on Y, its walkway's length taken for a height of 7.5 m)."""
    from fccf.motion.io import read_c3d, read_trc

    up = "XYZ".index(spec.up_axis.lstrip("+-").upper())
    with stage(f"motion.{key}", f"cannot read {path}"):
        if Path(path).suffix.lower() == ".c3d":
            return read_c3d(path, vertical_axis=up)
        return read_trc(path, vertical_axis=up)


def _scaled_model(spec: LabGaitStudy, static: Any) -> tuple[Any, Any]:
    """``motion.scale_setup``: the generic model scaled to the static trial (turned into the
    model's axes: x forward, y up) and its markers placed
    (:func:`musclealloc.scaling.scale_model`), and its kinematics for the run."""
    import dataclasses

    from fccf.bodies.modelik import ModelKinematics
    from fccf.bodies.osim import parse_osim
    from fccf.gait.lab import model_axes
    from musclealloc.scaling import read_scale_setup, scale_model

    with stage("motion.scale_setup", f"cannot scale with {spec.scale_setup_file}"):
        setup = read_scale_setup(spec.scale_setup_file)
        r = model_axes(spec.forward_axis, spec.up_axis)
        trial = static.to_metres()
        trial = dataclasses.replace(trial, positions={
            k: np.asarray(v, float) @ r.T for k, v in trial.positions.items()})
        scaled = scale_model(spec.model_file, setup, static=trial)
        kinematics = ModelKinematics.from_osim(parse_osim(scaled.text,
                                                          source="scaled_model.osim"))
    return scaled, kinematics


def _read_plates(spec: LabGaitStudy) -> Any:
    """The GRF ``.mot`` path, or the plates of a C3D file (its analog channels)."""
    path = spec.grf_file
    with stage("motion.grf", f"cannot read {path}"):
        if Path(path).suffix.lower() == ".c3d":
            from fccf.motion.io import read_c3d_force_plates

            return read_c3d_force_plates(path)
        return path


def _segment_rows(table: pd.DataFrame) -> list[dict[str, Any]]:
    return [{"segment": str(seg), **{str(k): float(v) for k, v in row.items()}}
            for seg, row in table.iterrows()]


@register_study("lab_gait", LabGaitStudy)
def run_lab_gait(spec: LabGaitStudy, *, progress: Step | None = None) -> LabGaitResult:
    """Run a lab gait study (see the module docstring).

    Args:
        spec: the study.
        progress: ``progress(text)`` called at each stage, or None.
    """
    from fccf.gait.lab import lab_gait_inverse_dynamics

    step = progress or (lambda text: None)
    check_inputs({"static_markers": spec.static_markers_file, "markers": spec.markers_file,
                  "grf": spec.grf_file, "model": spec.model_file, "ik_mot": spec.ik_mot_file,
                  "scale_setup": spec.scale_setup_file, "kinematics_from": spec.kinematics,
                  "knee_moment": spec.knee_moment, "foot_markers": spec.foot_markers,
                  "mass_kg": spec.subject.mass_kg})
    sub = spec.subject
    timings: dict[str, float] = {}
    t0 = time.perf_counter()
    step("loading the trials")
    static = (None if spec.static_markers_file is None
              else _read_markers(spec, "static_markers", spec.static_markers_file))
    walk = _read_markers(spec, "markers", spec.markers_file)
    plates = _read_plates(spec)
    timings["load"] = time.perf_counter() - t0
    model: Any = spec.model_file
    scaled = None
    if spec.scale_setup_file is not None:
        t0 = time.perf_counter()
        step("scaling the model")
        scaled, model = _scaled_model(spec, static)
        timings["scaling"] = time.perf_counter() - t0
    segments: Any = spec.segment_parameters_file
    if spec.segments_from_model:  # (the scaled model as read, or the model's file)
        segments = model.fccf.osim if scaled is not None else spec.model_file
    t0 = time.perf_counter()
    step("joint centres and inverse dynamics")
    try:
        res = lab_gait_inverse_dynamics(
            static, walk, plates, marker_set=spec.marker_set, side=spec.side,
            sex=sub.sex, age_group=sub.age_group, child_age=sub.child_age,
            elderly_source=sub.elderly_source, height_m=sub.height_m,
            mass_kg=sub.mass_kg, anthropometry=spec.anthropometry,
            segment_parameters=segments, hip_method=spec.hip_method,
            cutoff_hz=spec.cutoff_hz, filter_order=spec.filter_order,
            grf_cutoff_hz=spec.grf_cutoff_hz, antialias_hz=spec.antialias_hz,
            forward=spec.forward_axis, up=spec.up_axis,
            contact_threshold_n=spec.contact_threshold_n,
            max_plate_distance_m=spec.max_plate_distance_m,
            max_length_change_m=spec.max_length_change_m,
            max_centre_gap_m=spec.max_centre_gap_m,
            kinematics=spec.kinematics, model=model, ik_mot=spec.ik_mot_file,
            ik_weights=spec.ik_setup_file, foot_markers=spec.foot_markers,
            knee_moment=spec.knee_moment,
        )
    except Exception as exc:  # noqa: BLE001 - one line naming the key of the real cause
        text = first_line(str(exc)) or type(exc).__name__
        raise StudyError(_error_key(spec, text), f"{type(exc).__name__}: {text}") from exc
    timings["inverse_dynamics"] = time.perf_counter() - t0
    t0 = time.perf_counter()
    single = len(res.legs) == 1
    legs: dict[str, Any] = {}
    for side, leg in res.legs.items():
        stem = "joint_moments" if single else f"joint_moments_{side}"
        g = leg.gait
        force = np.asarray(leg.load.force, float)
        legs[side] = {
            "file": f"{stem}.csv",
            "strides": [{"start_s": st.start_s, "end_s": st.end_s, "duration_s": st.duration_s,
                         "plate": st.plate, "start_source": st.start_source}
                        for st in leg.strides],
            "excluded_strides": [{"start_s": st.start_s, "end_s": st.end_s, "plate": st.plate,
                                  "reason": why} for st, why in leg.excluded],
            "frames_in_strides": int(np.count_nonzero(leg.stride >= 0)),
            "frames_outside": int(np.count_nonzero(leg.stride < 0)),
            "segment_table": _segment_rows(res.segment_table[side]),
            "segment_source": g.settings.get("anthropometry"),
            "age_group": g.settings.get("age_group"),
            "mass_table": g.settings.get("mass_table"),
            "peak_vertical_grf_bw": nanmax(force[:, 1]) / (float(sub.mass_kg) * 9.81),
            "peak_abs_Nm": {m: nanmax(np.abs(getattr(g, f"{m}_Nm"))[leg.stride >= 0])
                            for m in ("hip", "knee", "ankle")},
        }
        legs[side]["peak_joint_moment_Nm_per_kg"] = {
            m: v / float(sub.mass_kg) for m, v in legs[side]["peak_abs_Nm"].items()}
        # the plates' heel strikes against the markers' ([checks])
        legs[side].update(heel_strike_entry(res.heel_strike_offsets_s.get(side, ())))
    residual = res.joint_centres.residual_m
    timings["outputs"] = time.perf_counter() - t0
    settings = dict(res.settings)
    summary = {
        "sides": list(res.legs),
        "legs": legs,
        "segment_parameters_source": settings.get("segment_parameters_source"),
        "hip_method": settings.get("hip_method"),
        "marker_set": settings.get("marker_set"),
        "fit_residual_median_m": {c: float(np.nanmedian(residual[c])) for c in residual.columns},
        "fit_residual_max_m": {c: nanmax(residual[c].to_numpy()) for c in residual.columns},
        "centre_gap_median_m": {c: float(np.nanmedian(res.centre_gaps_m[c]))
                                for c in res.centre_gaps_m.columns},
        "contacts": [{"plate": c.plate, "foot": c.foot, "start_s": c.start_s,
                      "end_s": c.end_s} for c in res.contacts],
        "settings": settings,
    }
    notices = []
    if res.model_ik is not None:  # the IK's worst distance model marker - trial marker
        ik = res.model_ik
        err, sag = ik.marker_error_m, ik.marker_error_sagittal_m
        summary["ik_marker_error_max_m"] = {str(c): nanmax(err[c].to_numpy())
                                            for c in err.columns}  # 3-D, OpenSim's
        summary["ik_marker_error_sagittal_max_m"] = {str(c): nanmax(sag[c].to_numpy())
                                                     for c in sag.columns}  # what is checked
        summary["ik_lateral_offset_m"] = float(ik.lateral_offset_m)
        if abs(ik.lateral_offset_m) > LATERAL_OFFSET_NOTICE_M:
            notices.append({"kind": "ik_lateral_offset", "message": (
                f"the markers of {spec.markers_file} lie {ik.lateral_offset_m:.3g} m along the "
                "lateral axis from the planar model (weighted mean over the markers and frames; "
                "a lab origin off the walkway): the model has no lateral translation, so this "
                "offset is in every 3-D IK marker error (ik_marker_error_max_m, as OpenSim "
                "reports them) but not in the IK's coordinates or the moments; the IK check "
                "reads the sagittal errors (ik_marker_error_sagittal_max_m)")})
    if scaled is not None:
        summary["scaling"] = scaled.summary_entry(spec.scale_setup_file)
        summary["scaling_issues"] = summary["scaling"]["issues"]
    if spec.static_markers_file is None:
        notices.append({"kind": "no_static_trial", "message": (
            'no static trial (kinematics_from = "ik_mot"): the joint centres are the posed '
            "model's, and the marker-based checks that need the static calibration (thigh/leg "
            "lengths, max_length_change_m; centre gaps, max_centre_gap_m; the cluster-fit "
            "residuals, fit_residual_*) are not computed")})
    return LabGaitResult(kind="lab_gait", n_frames=int(len(res.joint_centres.time)),
                         summary={"muscles": [], "allocations": {}, "lab_gait": summary,
                                  **({"notices": notices} if notices else {})},
                         timings_s=timings, lab=res, scaled=scaled)
