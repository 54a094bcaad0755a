"""Kind ``gait``: one leg of a walking trial from markers and a force plate (Winter's trial or a
user ``.trc`` + ``.mot``), inverse dynamics, then the muscles by each criterion × solver.

The one gait pipeline: :func:`fccf.gait.pipeline.gait_inverse_dynamics` (markers -> joint
moments) -> :func:`musclealloc.studies.analysis.gait_muscle_problem` (muscles scaled to the leg,
the allocation problem of the stride's frames) ->
:func:`musclealloc.studies.allocation.allocate_problem`.

Outputs (:meth:`GaitResult.tables`): ``joint_moments.csv``
(``fccf.gait.pipeline.GaitResult.to_dataframe``: time_s, stride_pct, hip_Nm, knee_Nm, ankle_Nm,
support_Nm, ..., filter_edge), ``joint_moments_stride.csv`` (0..100 % stride, with a complete
stride), ``kinematics.csv`` (time_s, stride_pct, <angle>_deg),
``allocation/<criterion>__<solver>/*.csv``. Frames first; moments N·m, angles deg in the tables.
"""

from __future__ import annotations

import dataclasses
import time
import warnings
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any, ClassVar

import numpy as np
import pandas as pd

from musclealloc.studies.allocation import AllocationOutputs, AllocationSpec, allocate_problem
from musclealloc.studies.base import (
    CheckedSpec,
    FilePath,
    MuscleSource,
    OrFalse,
    Step,
    StudyError,
    StudyResult,
    Subject,
    check_marker_cutoff,
    first_line,
    frame_ranges,
    heel_strike_entry,
    muscle_table,
    nanmax,
    register_study,
    section,
    stage,
    toml_key,
)
from musclealloc.studies.keys import FileSettings, unknown

__all__ = ["GaitStudy", "GaitResult", "run_gait", "analyse_gait", "DEFAULT_MUSCLE_SET",
           "DEFAULT_BALANCED"]

#: The muscles of a gait study when none are named: the 12 ankle muscles of gait2392.
DEFAULT_MUSCLE_SET = "gait2392_ankle"
#: The joints the muscles balance when none are named.
DEFAULT_BALANCED: tuple[str, ...] = ("ankle",)
_AXES = ("X", "Y", "Z", "-X", "-Y", "-Z")


@dataclass(frozen=True)
class GaitStudy(CheckedSpec):
    """A gait study (kind ``gait``): the trial, the inverse dynamics options, the muscles and
    the allocation. ``GaitStudy()`` is Winter's (2009) trial, the 12 ankle muscles, min Σa³ and
    min/max by NATIVE.

    ``trial_data`` may hold a :class:`fccf.motion.trials.GaitTrial` built in Python (it wins over
    ``trial`` and the files).

    Examples:
        A spec is frozen; a variant is a :func:`dataclasses.replace`. Defaults are written once,
        on the fields (6 Hz cut-off: Winter's; ε = 1e-4 N·m).

        >>> import dataclasses
        >>> from musclealloc.studies.gait import GaitStudy
        >>> spec = GaitStudy()
        >>> spec.trial, spec.side, spec.allocation.criteria
        ('winter2009', 'right', ('cubic', 'minmax'))
        >>> left = dataclasses.replace(spec, side="left")
        >>> left.side, spec.side
        ('left', 'right')
        >>> spec.side = "left"
        Traceback (most recent call last):
        ...
        dataclasses.FrozenInstanceError: cannot assign to field 'side'
    """

    subject: Subject = field(default_factory=Subject, metadata=section("subject"))
    trial: str | None = field(default="winter2009", metadata=toml_key(
        "motion.trial", "shipped trial", allowed=("winter2009",)))
    markers_file: FilePath | None = field(default=None, metadata=toml_key(
        "motion.markers", "user .trc marker file"))
    grf_file: FilePath | None = field(default=None, metadata=toml_key(
        "motion.grf", "user GRF .mot file"))
    plate: int | str = field(default=0, metadata=toml_key(
        "motion.plate", "force plate index or prefix"))
    side: str = field(default="right", metadata=toml_key(
        "motion.side", "leg of the plate", allowed=("right", "left")))
    marker_names: Mapping[str, str] | None = field(default=None, metadata=toml_key(
        "motion.marker_names", "role -> file marker label"))
    marker_units: str | None = field(default=None, metadata=toml_key(
        "motion.units", "marker unit override", allowed=("m", "cm", "mm", "auto")))
    forward_axis: str = field(default="X", metadata=toml_key(
        "motion.forward", "file axis of progression", allowed=_AXES))
    up_axis: str = field(default="Y", metadata=toml_key(
        "motion.up", "file vertical axis", allowed=_AXES))
    write_kinematics: bool = field(default=True, metadata=toml_key(
        "analysis.kinematics", "write kinematics.csv"))
    write_joint_moments: bool = field(default=True, metadata=toml_key(
        "analysis.inverse_dynamics", "write joint_moments.csv"))
    allocate: bool = field(default=True, metadata=toml_key(
        "analysis.allocation", "allocate the muscle forces"))
    anthropometry: str = field(default="winter", metadata=toml_key(
        "analysis.anthropometry", "segment parameters of the leg",
        allowed=("winter", "deleva", "default")))
    cutoff_hz: OrFalse[float] = field(default=6.0, metadata=toml_key(
        "analysis.cutoff_hz", "marker low-pass cut-off (Hz); false: no "
        "filtering", positive=True))
    frames: str = field(default="stride", metadata=toml_key(
        "analysis.frames", "frames to allocate", allowed=("stride", "all")))
    on_slack: str = field(default="zero", metadata=toml_key(
        "analysis.on_slack", "slack MTU: zero force | error", allowed=("zero", "raise")))
    muscles: MuscleSource = field(default_factory=MuscleSource, metadata=section("muscles"))
    allocation: AllocationSpec = field(default_factory=AllocationSpec,
                                       metadata=section("allocation", opt_in=("balanced",)))
    trial_data: Any = None

    @property
    def leg(self) -> str:
        """``"r"`` or ``"l"``."""
        return "r" if self.side == "right" else "l"

    @classmethod
    def check_file(cls, f: FileSettings) -> None:
        """Cross-key rules of a ``gait`` scenario file: a user trial needs markers and grf (and
        only it takes plate, side, marker_names, units, forward, up); one leg; the muscles' side
        is the trial's. Fills in the default muscle set and balanced joints, ``cutoff_hz =
        false`` -> None.

        Args:
            f: the file's settings (every key checked on its own), completed in place.

        Raises:
            StudyError: naming the key at fault.
        """
        mo, given = f["motion"], f.given_in("motion")
        user = [k for k in ("markers", "grf") if mo.get(k) is not None]
        if user:
            if len(user) == 1:
                missing = "grf" if user == ["markers"] else "markers"
                raise StudyError(f"motion.{missing}", "is missing: a user trial needs markers "
                                                      "(.trc) and grf (.mot)")
            if "trial" in given:
                raise StudyError("motion.trial", "give either a shipped trial or markers + grf")
            mo["trial"] = None
        else:
            for key in ("plate", "side", "marker_names", "units", "forward", "up"):
                if key in given:
                    raise StudyError(f"motion.{key}", "applies to a user trial (markers + grf) "
                                                      "only")
        if mo["side"] == "both":
            raise StudyError("motion.side", "'both' needs kind = \"lab_gait\" (a gait scenario "
                                            "analyses one leg: right, left)")
        for role, label in (mo.get("marker_names") or {}).items():
            if not isinstance(label, str):
                raise StudyError(f"motion.marker_names.{role}", f"must be a string, got {label!r}")
        mus = f["muscles"]
        MuscleSource.check_source(f)
        if mus["set"] is None and mus["file"] is None:
            mus["set"] = DEFAULT_MUSCLE_SET
        side = "r" if mo["side"] == "right" else "l"
        if mus["side"] is None:
            mus["side"] = side
        elif mus["side"] != side:
            raise StudyError("muscles.side", f"{mus['side']!r} does not match the trial's side "
                                             f"{mo['side']!r}")
        al = f["allocation"]
        if al["balanced"] is None:
            al["balanced"] = list(DEFAULT_BALANCED)
        for j in al["balanced"]:
            if j == "hip":  # (validate had said ok and the run had failed)
                raise StudyError("allocation.balanced", "'hip' cannot be balanced: the leg "
                                 "model's hip is the thigh's root (the pelvis is not a body "
                                 "muscles could pull on); balance 'knee' and/or 'ankle'")
            if j not in ("knee", "ankle"):
                raise unknown("allocation.balanced", j, ["knee", "ankle"], "joint")
        f.low_high("checks.grf_bw_range")
        f.off("analysis.cutoff_hz", "must be a frequency (Hz) or false")
        check_marker_cutoff(mo, f["analysis"]["cutoff_hz"])
        if user and str(mo["grf"]).lower().endswith(".mot"):
            _check_grf_unit(mo["grf"], mo["plate"])
        sub = f["subject"]
        if sub["age_group"] != "adult" and f["analysis"]["anthropometry"] == "winter":
            raise StudyError("subject.age_group", f"{sub['age_group']!r} needs an anthropometry "
                             "with age groups (analysis.anthropometry = \"deleva\" or "
                             "\"default\"): Winter's table is an adult one")


@dataclass
class GaitResult(StudyResult):
    """A gait study's result.

    Attributes:
        gait: the inverse dynamics (:class:`fccf.gait.pipeline.GaitResult`; all frames of the
        trial). analysis: the muscles and the allocation problem
            (:class:`musclealloc.studies.analysis.GaitMuscleAnalysis`, ``allocations`` filled in),
            or None without allocation.
        outputs: the allocations' time axis and warnings (None without allocation).
    """

    #: summary quantities and optional outputs (:attr:`StudyResult.provides`)
    provides: ClassVar[tuple[str, ...]] = (
        "inverse_dynamics_residual", "segment_lengths", "peak_vertical_grf_bw", "reserve_use",
        "epsilon_use", "peak_joint_moment_Nm_per_kg",
        "max_passive_over_f0", "lambdas", "heel_strike_offset_s")
    #: the sections of its report.html after the run table and the checks, in order
    #: (names of :data:`musclealloc.app.report.SECTIONS`)
    report_sections: ClassVar[tuple[str, ...]] = (
        "joint_moments", "curves", "muscle_forces", "group_forces", "activations",
        "solvers", "frames", "settings")

    gait: Any = None
    analysis: Any = None
    outputs: AllocationOutputs | None = None
    write_kinematics: bool = True
    write_joint_moments: bool = True

    def tables(self, *, lambdas: bool = False) -> dict[str, pd.DataFrame]:
        """joint_moments.csv, joint_moments_stride.csv, kinematics.csv and the allocations."""
        gait = self.gait
        out: dict[str, pd.DataFrame] = {}
        if self.write_joint_moments:
            out["joint_moments.csv"] = gait.to_dataframe()
            pct = gait.stride_pct
            if np.all(np.isfinite(pct)) and pct.min() <= 0.0 <= 100.0 <= pct.max():
                out["joint_moments_stride.csv"] = gait.per_stride()
        if self.write_kinematics:
            ang = gait.joint_angles
            kin = {"time_s": gait.time_s, "stride_pct": gait.stride_pct}
            for col in ang.columns:
                kin[f"{col}_deg"] = np.rad2deg(ang[col].to_numpy())
            out["kinematics.csv"] = pd.DataFrame(kin)
        if self.outputs is not None:
            out.update(self.outputs.tables(lambdas=lambdas))
        return out


def _trial(spec: GaitStudy) -> Any:
    """The trial: ``trial_data``, None for the shipped Winter (2009) trial, or the files."""
    if spec.trial_data is not None:
        return spec.trial_data
    if spec.markers_file is None:
        return None
    from fccf.exceptions import DataError
    from fccf.gait.pipeline import role_marker_names
    from fccf.motion.io import read_grf_mot, read_trc
    from fccf.motion.trials import load_trial

    labels = None
    if spec.marker_names is not None:
        # role -> file label for every role: the roles named, the others under their own name
        try:
            labels = role_marker_names(spec.marker_names)
        except DataError as exc:
            raise StudyError("motion.marker_names",
                             str(exc).removeprefix("marker_names: ")) from None
    with stage("motion.markers", f"cannot read {spec.markers_file}"):
        read_trc(spec.markers_file, units=spec.marker_units)
    with stage("motion.grf", f"cannot read {spec.grf_file}"):
        read_grf_mot(spec.grf_file, plate=spec.plate)
    try:
        trial = load_trial(
            markers_path=spec.markers_file, grf_path=spec.grf_file, plate=spec.plate,
            marker_names=labels,
            body_mass_kg=spec.subject.mass_kg, side=spec.side, forward=spec.forward_axis,
            up=spec.up_axis, units=spec.marker_units,
        )
    except Exception as exc:  # noqa: BLE001 - one line naming the key of the real cause
        text = first_line(str(exc))
        if "not in the file" in text and spec.marker_names:
            key = "motion.marker_names"
        elif text.startswith(str(spec.grf_file)):
            key = "motion.grf"
        elif text.startswith(str(spec.markers_file)):
            key = "motion.markers"
        else:
            key = "motion"
        raise StudyError(key, f"cannot load the trial: {type(exc).__name__}: {text}") from exc
    if spec.frames == "stride":
        _check_stride_events(spec, trial)
    return trial


def _check_stride_events(spec: GaitStudy, trial: Any) -> None:
    """A stride needs two heel strikes on the plate: say which are missing and why."""
    from fccf.motion.io import read_grf_mot

    hs = np.asarray(trial.events.heel_strike_times, float)
    if hs.size >= 2:
        return
    threshold = trial.events.threshold_n
    grf, plate, up = spec.grf_file, spec.plate, spec.up_axis
    if hs.size == 0:
        force, _, _ = read_grf_mot(grf, plate=plate).sagittal(forward=spec.forward_axis, up=up)
        peak = float(np.nanmax(force[:, 1])) if force.size else float("nan")
        raise StudyError("motion.up", f"no heel strike found in {grf} (plate {plate!r}): the "
                                      f"vertical force (file axis up = {up!r}) never reaches "
                                      f"the {threshold:g} N contact threshold (its peak is "
                                      f"{peak:.4g} N); check [motion] up and plate")
    raise StudyError("analysis.frames", f"only one heel strike found in {grf} (plate "
                                        f"{plate!r}, t = {hs[0]:.4g} s): a stride needs two; "
                                        "set [analysis] frames = \"all\" or give a trial with "
                                        "two strikes on the plate")


def _gait_options(spec: GaitStudy) -> dict[str, Any]:
    sub = spec.subject
    opts: dict[str, Any] = {"sex": sub.sex, "height": sub.height_m, "age_group": sub.age_group,
                            "child_age": sub.child_age, "elderly_source": sub.elderly_source}
    if sub.mass_kg is not None:
        opts["body_mass_kg"] = sub.mass_kg
    return opts


#: the marker distances ``GaitResult.settings["segment_lengths_m"]`` measures, and the landmarks
#: of the anthropometric tables they are compared with (``fccf.bodies.anthropometry``)
_MEASURED_SEGMENTS = {"thigh": "hip -> knee markers", "leg": "knee -> ankle markers",
                      "foot": "ankle -> met5 markers"}


def _peak_moments_per_kg(gait: Any) -> dict[str, float]:
    """The peak |hip|, |knee|, |ankle| moment over the stride's frames (all frames without a
    stride), per kg of body mass (N·m/kg)."""
    sel = np.asarray(gait.in_stride, bool)
    if not sel.any():
        sel = np.ones(sel.shape, bool)
    mass = float(gait.body_mass_kg)
    return {m: nanmax(np.abs(np.asarray(getattr(gait, f"{m}_Nm"), float))[sel]) / mass
            for m in ("hip", "knee", "ankle")}


def _segment_length_ratios(spec: GaitStudy, gait: Any) -> dict[str, dict[str, Any]]:
    """Each leg segment's marker length against ``length_fraction × height`` of the study's
    anthropometry (Winter: Drillis & Contini, greater trochanter -> femoral condyles ->
    malleolus, malleolus -> 2nd metatarsal head; de Leva / default: joint centres, the foot heel
    -> toe tip, compared with the heel -> toe marker distance)."""
    from fccf.bodies.anthropometry import length_fractions

    source = spec.anthropometry
    height = float(spec.subject.height_m)
    try:
        table = length_fractions(source=source, sex=spec.subject.sex or "male")
    except Exception:  # noqa: BLE001 - no table, no check (the analysis itself used another)
        return {}
    measured = dict(gait.settings.get("segment_lengths_m") or {})
    what = dict(_MEASURED_SEGMENTS)
    if source != "winter" and "foot" in gait.table.index:
        measured["foot"] = float(gait.table.loc["foot", "length_m"])
        what["foot"] = "heel -> toe markers"
    out: dict[str, dict[str, Any]] = {}
    for seg, length in measured.items():
        if seg not in table:
            continue
        frac, prox, dist = table[seg]
        expected = frac * height
        out[seg] = {"measured_m": float(length), "expected_m": expected,
                    "ratio": float(length) / expected, "measured": what.get(seg, seg),
                    "table": f"{source} {prox} -> {dist} length_fraction {frac:g} x height "
                             f"{height:g} m"}
    return out


def _gait_notices(gait: Any, ga: Any) -> list[dict[str, str]]:
    """What the gait pipeline decided about the data: the clock of the derivatives, the
    frames the filter's ends affect (and how many allocated frames are among them), and what
    loading the trial decided (its marker gap fills, ``settings["trial_notices"]``)."""
    out: list[dict[str, str]] = []
    basis = str(gait.settings.get("dynamics_time", ""))
    if basis.startswith("uniform"):
        t = np.asarray(gait.time_s, float)
        rate = float(gait.trial.rate_hz)
        dev = float(np.max(np.abs(t - (t[0] + np.arange(t.size) / rate)))) if t.size else 0.0
        out.append({"kind": "resampling", "message": (
            f"derivatives on the uniform clock t0 + i/{rate:g} Hz: the trial's times differ from "
            f"it by up to {dev * 1e3:.3g} ms (outputs keep the trial's times)")})
    n_edge = int(gait.settings.get("filter_edge_frames", 0))
    edge = np.asarray(getattr(gait, "filter_edge", np.zeros(0, bool)), bool)
    if n_edge and edge.any():
        text = (f"frames {frame_ranges(np.flatnonzero(edge))} ({n_edge} at each end) are "
                "filter-edge frames: their accelerations depend on the padding "
                "(joint_moments.csv filter_edge)")
        sel = None if ga is None else ga.settings.get("frames")
        if sel is not None:
            idx = np.arange(edge.size)[sel]
            hit = idx[edge[idx]]
            text += (f"; {hit.size} of the {idx.size} allocated frames are among them"
                     + (f" ({frame_ranges(hit)})" if hit.size else ""))
        out.append({"kind": "filter_edge", "message": text})
    out += [dict(n) for n in gait.settings.get("trial_notices") or ()]  # gap fills
    return out


@register_study("gait", GaitStudy)
def run_gait(spec: GaitStudy, *, progress: Step | None = None) -> GaitResult:
    """Run a gait study (see the module docstring); errors name the scenario key.

    Args:
        spec: the study.
        progress: ``progress(text)`` called at each stage, or None.
    """
    return _run_gait(spec, progress)


def _check_grf_unit(grf: Any, plate: Any) -> None:
    """The user trial's GRF ``.mot`` read in its declared length unit (else m): one in mm
    without a ``units=`` line (:class:`fccf.motion.io.GrfUnitError`) is said at validation; a
    file that cannot be read is left to the run, which names it.

    Raises:
        StudyError: at ``motion.grf``.
    """
    from fccf.exceptions import FccfError
    from fccf.motion.io import GrfUnitError, read_grf_mot

    try:
        with warnings.catch_warnings():  # (the run reads it again and reports them)
            warnings.simplefilter("ignore")
            read_grf_mot(grf, plate=plate)
    except GrfUnitError as exc:
        raise StudyError("motion.grf", first_line(str(exc))) from None
    except (FccfError, OSError):
        pass


def _heel_strike_offsets(gait: Any, side: str) -> np.ndarray | None:
    """The trial's heel strikes (its plate's, Winter's tabulated) minus the nearest kinematic
    ones (the heel marker farthest forward of the hip marker, Zeni et al. 2008;
    :func:`fccf.motion.strides.heel_strike_offsets`), s; None without heel and hip markers.
    Winter's trial: +39 and +42 ms."""
    from fccf.motion.strides import Contact, heel_strike_offsets, heel_strikes_from_markers

    trial = getattr(gait, "trial", None)
    markers = getattr(trial, "markers", None) or {}
    if "heel" not in markers or "hip" not in markers or trial.events is None:
        return None
    ev = trial.events
    contacts = [Contact(plate="", foot=side, start=int(f), end=int(f), start_s=float(t),
                        end_s=float(t), starts_inside=bool(f > 0), ends_inside=True,
                        distance_m={})
                for f, t in zip(ev.heel_strike_frames, ev.heel_strike_times, strict=True)]
    kin = heel_strikes_from_markers(np.asarray(markers["heel"], float),
                                    np.asarray(markers["hip"], float),
                                    np.asarray(trial.time, float), forward="X")
    return heel_strike_offsets(contacts, {side: kin})[side]


def _run_gait(spec: GaitStudy, progress: Step | None, allocations: bool = True) -> GaitResult:
    """:func:`run_gait`; ``allocations=False``: the muscles' allocation problem without an
    allocation (:func:`analyse_gait` with no criteria)."""
    from fccf.gait.pipeline import gait_inverse_dynamics
    from musclealloc.studies.analysis import gait_muscle_problem

    step = progress or (lambda text: None)
    timings: dict[str, float] = {}
    t0 = time.perf_counter()
    step("loading the trial")
    trial = _trial(spec)
    mset = None
    if spec.allocate:
        src = spec.muscles
        if src.muscle_set is None and src.set is None and src.file is None:
            src = dataclasses.replace(src, set=DEFAULT_MUSCLE_SET)
        mset = src.load()
    timings["load"] = time.perf_counter() - t0
    t0 = time.perf_counter()
    step("inverse dynamics")
    al = spec.allocation
    balanced = tuple(al.balanced or DEFAULT_BALANCED)
    with stage("analysis", "gait analysis" if spec.allocate else "gait inverse dynamics"):
        gait = gait_inverse_dynamics(trial, anthropometry=spec.anthropometry,
                                     cutoff_hz=spec.cutoff_hz, **_gait_options(spec))
        ga = None
        if spec.allocate:
            ga = gait_muscle_problem(gait, mset, side=spec.muscles.side or spec.leg,
                                     balanced=balanced, curves=spec.muscles.curves,
                                     frames=spec.frames, on_slack=spec.on_slack)
    timings["inverse_dynamics"] = time.perf_counter() - t0
    result = GaitResult(kind="gait", n_frames=int(len(gait.time_s)), gait=gait, analysis=ga,
                        write_kinematics=spec.write_kinematics,
                        write_joint_moments=spec.write_joint_moments)
    result.summary["muscles"] = []
    result.summary["allocations"] = {}
    result.summary["gait"] = {
        "frames": int(len(gait.time_s)), "body_mass_kg": float(gait.body_mass_kg),
        "toe_off_pct": float(gait.toe_off_pct),
        "peak_vertical_grf_bw": nanmax(np.asarray(gait.grf, float)[:, 1])
        / (float(gait.body_mass_kg) * 9.81),
        "inverse_dynamics_residual": float(gait.settings.get("inverse_dynamics_residual", 0.0)),
        "filter_edge_frames": int(gait.settings.get("filter_edge_frames", 0)),
        "segment_lengths": _segment_length_ratios(spec, gait),
        "anthropometry": gait.settings.get("anthropometry"),
        "mass_table": gait.settings.get("mass_table"),
        "peak_joint_moment_Nm_per_kg": _peak_moments_per_kg(gait)}
    offsets = _heel_strike_offsets(gait, spec.side)
    if offsets is not None:  # the plate's heel strikes against the markers' ([checks])
        result.summary["gait"]["legs"] = {spec.side: heel_strike_entry(offsets)}
    result.summary["notices"] = _gait_notices(gait, ga)
    if ga is not None:
        f0 = np.asarray(ga.muscle_forces.f0, float)
        result.summary["muscles"] = muscle_table(ga.muscle_names, ga.muscle_groups, f0)
        result.summary["scales"] = dict(ga.scales)
        t0 = time.perf_counter()
        results, notes = allocate_problem(ga.problem, al, step) if allocations else ({}, {})
        ga.allocations.update(results)
        timings["allocation"] = time.perf_counter() - t0
        t0 = time.perf_counter()
        # the trial's times of the allocated frames (as in joint_moments.csv; for Winter's trial
        # his printed times, which differ from the uniform analysis clock by < 2 ms)
        sel = ga.settings.get("frames")
        t_frames = np.asarray(gait.time_s, float)[sel] if sel is not None else \
            np.asarray(ga.time_s, float)
        if t_frames.shape != (ga.problem.n_frames,):
            t_frames = np.asarray(ga.time_s, float)
        sel_frames = sel if sel is not None else slice(None)
        peaks = {}
        for joint, name in zip(balanced, ga.problem.balanced_names or [], strict=False):
            peaks[name] = nanmax(np.abs(np.asarray(getattr(gait, f"{joint}_Nm"),
                                                   float)[sel_frames]))
        result.outputs = AllocationOutputs(results, notes, t_frames,
                                           np.asarray(ga.stride_pct, float))
        result.allocations = results
        result.summary["allocations"] = result.outputs.summaries(al, f0, ga.problem.f_pe, peaks)
        result.n_frames = int(ga.problem.n_frames)
        timings["allocation_outputs"] = time.perf_counter() - t0
    result.timings_s = timings
    return result


def analyse_gait(
    *,
    trial: Any = None,
    anthropometry: str = GaitStudy.anthropometry,
    cutoff_hz: float | None = GaitStudy.cutoff_hz,
    muscle_set: Any = DEFAULT_MUSCLE_SET,
    side: str = "r",
    balanced: tuple[str, ...] = DEFAULT_BALANCED,
    criteria: tuple[str, ...] = AllocationSpec.criteria,
    solvers: Mapping[str, Any] | None = None,
    epsilon: float = AllocationSpec.epsilon_Nm,
    normalization: str = AllocationSpec.normalization,
    p: float = AllocationSpec.p,
    reserves: float | bool | None = None,
    curves: str = MuscleSource.curves,
    solver_settings: Mapping[str, Mapping[str, Any]] | None = None,
    frames: str = GaitStudy.frames,
    on_slack: str = GaitStudy.on_slack,
    gait_options: Mapping[str, Any] | None = None,
) -> Any:
    """The paper's gait analysis as one call (the keywords of the earlier API): runs a
    :class:`GaitStudy` and returns its :class:`musclealloc.studies.analysis.GaitMuscleAnalysis`
    (``.allocations`` by ``(criterion, solver)``). ``solvers``: criterion -> solver name(s),
    ``None``: the default solver; ``gait_options``: ``sex``, ``height``, ``body_mass_kg``.

    Args:
        trial: a :class:`fccf.motion.trials.GaitTrial`, or None for Winter's (2009) trial.
        anthropometry: ``"winter"``, ``"deleva"`` or ``"default"`` (segment parameters).
        cutoff_hz: marker low-pass cut-off, Hz, or None (no filtering).
        muscle_set: a registered muscle-set name or a :class:`~musclealloc.muscles.sets.MuscleSet`.
        side: ``"r"`` (the right leg) or ``"l"``.
        balanced: the joints the muscles balance (``"ankle"``).
        criteria: the criteria to run (``"cubic"``, ``"minmax"``, ...).
        solvers: criterion -> solver name(s) (above).
        epsilon: bound on the balanced multipliers, N·m.
        normalization: ``"F0"`` or ``"strength"`` (min/max).
        p: exponent of the ``polynomial`` criterion.
        reserves: None/False: no reserves; True: the default reserve weight; a number: the weight.
        curves: the curve set of the muscles (``"thelen2003"``, ...).
        solver_settings: solver name -> backend settings.
        frames: ``"stride"`` or ``"all"`` (the frames allocated).
        on_slack: ``"zero"`` or ``"raise"`` for slack MTUs.
        gait_options: the subject (above).
    """
    from musclealloc.allocation.core import DEFAULT_RESERVE_WEIGHT

    go = dict(gait_options or {})
    subject = Subject(sex=go.get("sex", Subject.sex), height_m=go.get("height", Subject.height_m),
                      mass_kg=go.get("body_mass_kg"))
    plan = []
    for crit in criteria:
        names = (solvers or {}).get(crit, [None])
        names = [names] if names is None or isinstance(names, str) else list(names)
        plan += [(crit, n) for n in names]
    if reserves is True:
        reserves = DEFAULT_RESERVE_WEIGHT
    # no criteria: the problem without an allocation (a spec names at least one criterion)
    chosen = tuple(criteria) or AllocationSpec.criteria
    al = AllocationSpec(criteria=chosen, balanced=tuple(balanced),
                        epsilon_Nm=epsilon, normalization=normalization, p=p,
                        reserve_weight=reserves or None,
                        solver_settings=dict(solver_settings or {}))
    if any(n is not None for _, n in plan):
        defaults = dict(AllocationSpec(criteria=chosen, p=p,
                                       normalization=normalization).planned().runs)
        al = dataclasses.replace(al, runs=tuple(
            (c, n if n is not None else defaults[c]) for c, n in plan))
    mset = muscle_set if not isinstance(muscle_set, str) else None
    spec = GaitStudy(
        subject=subject, trial="winter2009", trial_data=trial, anthropometry=anthropometry,
        cutoff_hz=cutoff_hz, frames=frames, on_slack=on_slack, allocate=True,
        side="right" if side == "r" else "left",
        muscles=MuscleSource(set=muscle_set if isinstance(muscle_set, str) else None,
                             muscle_set=mset, side=side, curves=curves),
        allocation=al,
    )
    res = _run_gait(spec, None, allocations=bool(criteria))
    ga = res.analysis
    ga.settings.update(criteria=list(criteria), epsilon=epsilon, normalization=normalization,
                       p=p, reserves=reserves, anthropometry=anthropometry, cutoff_hz=cutoff_hz)
    return ga
