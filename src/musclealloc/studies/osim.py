"""Kind ``osim``: an OpenSim model's inverse dynamics and a static optimisation over all its
coordinates (:mod:`musclealloc.studies.osim_so`), per criterion × solver.

Outputs: ``inverse_dynamics.sto`` (OpenSim's columns) and ``inverse_dynamics.csv``;
``allocation/<criterion>__<solver>/`` ``activations.csv``, ``forces.csv`` (time_s, then the
muscles and actuators; forces N or N·m), ``frames.csv`` (time_s, status, objective,
eom_residual, frame) and OpenSim's ``<name>_StaticOptimization_activation.sto`` /
``_force.sto``. Arrays frames first.
"""

from __future__ import annotations

import contextlib
import time
import warnings
import xml.etree.ElementTree as ET
from collections.abc import Iterator, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, ClassVar

import numpy as np
import pandas as pd

from musclealloc.studies.allocation import AllocationSpec, allocate_all, allocation_key
from musclealloc.studies.base import (
    CheckedSpec,
    FilePath,
    OrFalse,
    Step,
    StudyError,
    StudyErrors,
    StudyResult,
    frame_ranges,
    heel_strike_entry,
    largest_column,
    muscle_table,
    nanmax,
    register_study,
    section,
    stage,
    toml_key,
    total_or_none,
)
from musclealloc.studies.keys import FileSettings

__all__ = ["OsimStudy", "OsimResult", "run_osim"]


@dataclass(frozen=True)
class OsimStudy(CheckedSpec):
    """An OpenSim-model study (kind ``osim``): the model, IK coordinates, external loads and
    reserve actuators; the coordinate filter; the static optimisation's mode and criteria."""

    model_file: FilePath | None = field(default=None, metadata=toml_key(
        "osim.model", "OpenSim .osim model (planar, or 3-D with planar = \"project\")"))
    planar: str = field(default="strict", metadata=toml_key(
        "osim.planar", "\"strict\": a planar model; \"project\": a 3-D model read on the "
        "sagittal plane (fccf.bodies.osim.read_osim; docs/osim.md, Projection)",
        allowed=("strict", "project")))
    hold: tuple[str, ...] = field(default=(), metadata=toml_key(
        "osim.hold", "coordinates the projection holds at their defaults, besides those out "
        "of the plane (planar = \"project\")"))
    max_axis_tilt_deg: float = field(default=20.0, metadata=toml_key(
        "osim.max_axis_tilt_deg", "the projection folds a rotation axis within this of z, "
        "holds one farther (degrees; planar = \"project\")", positive=True))
    exclude_muscles: tuple[str, ...] = field(default=(), metadata=toml_key(
        "osim.exclude_muscles", "muscles of the model left out, as if each were "
        "<appliesForce>false</appliesForce> in the file (named in the summary)"))
    ik_file: FilePath | None = field(default=None, metadata=toml_key(
        "osim.ik", "IK coordinates .mot (or osim.markers)"))
    markers_file: FilePath | None = field(default=None, metadata=toml_key(
        "osim.markers", "walking markers (.trc, OpenSim's axes) posed by the package's IK "
        "(fccf.bodies.modelik.inverse_kinematics) instead of an IK .mot (written as ik.mot)"))
    ik_setup_file: FilePath | None = field(default=None, metadata=toml_key(
        "osim.ik_setup", "OpenSim IK setup (.xml) whose IKMarkerTask weights osim.markers' IK "
        "uses (default: 1 for every model marker)"))
    scale_setup_file: FilePath | None = field(default=None, metadata=toml_key(
        "osim.scale_setup", "OpenSim ScaleTool setup (.xml): osim.model (else the setup's "
        "model_file) scaled to the setup's static trial, its markers placed, as musclealloc "
        "scale does; the run uses the scaled model (written as scaled_model.osim)"))
    external_loads_file: FilePath | None = field(default=None, metadata=toml_key(
        "osim.external_loads", "ExternalLoads .xml"))
    actuators_file: FilePath | None = field(default=None, metadata=toml_key(
        "osim.actuators",
        "force-set .xml of reserve/residual actuators (allocation columns)"))
    lowpass_hz: OrFalse[float] = field(default=6.0, metadata=toml_key(
        "osim.lowpass_hz", "coordinate low-pass cut-off (Hz); false: none",
        positive=True))
    filter: str = field(default="opensim", metadata=toml_key(
        "osim.filter", "coordinate filter", allowed=("opensim", "fccf")))
    time_range_s: tuple[float, float] | None = field(default=None, metadata=toml_key(
        "osim.time_range_s", "[start, end] (s)"))
    mode: str = field(default="package", metadata=toml_key(
        "osim.mode", "static optimisation as the package (passive force) or as OpenSim",
        allowed=("package", "opensim")))
    sto_name: str | None = field(default=None, metadata=toml_key(
        "osim.sto_name", "base name of the .sto files (default: the model file's stem)"))
    allocation: AllocationSpec = field(default_factory=AllocationSpec,
                                       metadata=section("allocation"))

    def check_names(self) -> None:
        """``lowpass_hz`` and ``time_range_s`` against the IK file's times (read once), before
        anything runs (the rules the inverse dynamics applies:
        :func:`fccf.bodies.osim.check_lowpass`, below the data's Nyquist frequency, and
        :func:`fccf.bodies.osim.check_time_range`). An IK file that cannot be read is left to
        the run, which reports it as that file's error.

        Raises:
            StudyError: at ``osim.lowpass_hz`` naming the cut-off and the Nyquist frequency, or
                at ``osim.time_range_s`` naming the data's times.
        """
        if self.model_file is not None and (self.planar == "project" or self.exclude_muscles
                                            or self.actuators_file is not None):
            om = self._checked_model()
            if om is not None and self.actuators_file is not None:
                self._check_actuators(om)
            if om is not None and self.exclude_muscles:
                exclude_muscles(om, self.exclude_muscles)
        if self.ik_file is None or (self.time_range_s is None and self.lowpass_hz is None):
            return
        from fccf.bodies.osim import check_lowpass, check_time_range
        from fccf.exceptions import FccfError
        from fccf.motion.io import read_storage

        try:
            with warnings.catch_warnings():  # (the run reads the file again and reports them)
                warnings.simplefilter("ignore")
                st = read_storage(self.ik_file)
            times = st.data[:, st.index()["time"]]
        except (FccfError, KeyError, OSError):
            return
        errors = []
        for key, check in (
                ("osim.lowpass_hz", lambda: check_lowpass(times, self.lowpass_hz, self.filter,
                                                          self.ik_file)),
                ("osim.time_range_s", lambda: None if self.time_range_s is None else
                 check_time_range(times, tuple(self.time_range_s), self.ik_file))):
            try:
                with warnings.catch_warnings():  # (a range one sample past: the run says it)
                    warnings.simplefilter("ignore")
                    check()
            except FccfError as exc:
                errors.append(StudyError(key, str(exc)))
        StudyErrors.of(errors)

    def _read_options(self) -> dict[str, Any]:
        """The keywords of :func:`fccf.bodies.osim.read_osim` this spec reads its model with
        (``planar`` and, projected, ``hold`` and ``max_axis_tilt_deg``)."""
        if self.planar != "project":
            return {"planar": self.planar}
        return {"planar": "project", "hold": list(self.hold) or None,
                "max_axis_tilt_deg": float(self.max_axis_tilt_deg)}

    def _checked_model(self) -> Any:
        """The model read as the run reads it (once, a few ms), or None where the run is left
        to report it (a file that cannot be read; a planar reading that fails: the run says how
        to project it). A projected model that cannot be projected, or a ``hold`` naming no
        coordinate, is said here (the run had said it after loading).

        Raises:
            StudyError: at ``osim.hold`` or ``osim.model``.
        """
        from fccf.bodies.osim import read_osim
        from fccf.exceptions import ModelFileError

        try:
            with warnings.catch_warnings():  # (the run reads the model again and says them)
                warnings.simplefilter("ignore")
                return read_osim(self.model_file, **self._read_options())
        except ModelFileError as exc:
            text = str(exc)
            if self.planar != "project" or not Path(self.model_file).is_file():
                return None
            raise StudyError("osim.hold" if "hold names" in text else "osim.model",
                             text) from None

    def _check_actuators(self, om: Any) -> None:
        """The actuators file's CoordinateActuators against the model ``om``'s coordinates (the
        file read, a few ms): one naming no coordinate of the model, or a coordinate coupled to
        another by a CoordinateCouplerConstraint, is refused at validation (the run had failed
        after the inverse dynamics). A file that cannot be read is left to the run.

        Raises:
            StudyError: at ``osim.actuators``, naming the actuator and its coordinate.
        """
        from fccf.bodies.osim import _closest
        from fccf.exceptions import FccfError
        from musclealloc.studies.osim_so import coupled_actuator_error, read_actuators

        try:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                acts = read_actuators(self.actuators_file)
        except FccfError:
            return
        held = om.projection.held if om.projection is not None else {}
        for a in acts:
            if a.kind != "CoordinateActuator":
                continue
            where = f"{self.actuators_file}: CoordinateActuator {a.name!r}"
            if a.coordinate in om.coupled:
                raise StudyError("osim.actuators", coupled_actuator_error(where, a, om))
            if a.coordinate not in om.coordinates and a.coordinate not in held:
                near = _closest(a.coordinate, list(om.coordinates))
                raise StudyError("osim.actuators", (
                    f"{where}: coordinate {a.coordinate!r} is not in the model {om.source}"
                    + (f" (closest: {near!r})" if near else "")))

    @classmethod
    def check_file(cls, f: FileSettings) -> None:
        """Cross-key rules of an ``osim`` scenario file: the model and IK files, the time range,
        the reserves (the actuators file's, not ``allocation.reserves``).

        Args:
            f: the file's settings (every key checked on its own), completed in place.

        Raises:
            StudyError: naming the key at fault.
        """
        o = f["osim"]
        if o["model"] is None and o.get("scale_setup") is None:
            raise StudyError("osim.model", "is missing (or give osim.scale_setup, whose "
                                           "model_file is scaled)")
        if (o["ik"] is None) == (o.get("markers") is None):
            raise StudyError("osim.ik", "is missing: give osim.ik (an IK .mot) or osim.markers "
                                        "(a .trc the package's IK poses)" if o["ik"] is None
                             else "and osim.markers are both given: one or the other")
        if o.get("ik_setup") is not None and o.get("markers") is None:
            raise StudyError("osim.ik_setup", "applies with osim.markers only (the weights of "
                                              "the package's IK)")
        tr = o["time_range_s"]
        if tr is not None and (len(tr) != 2 or tr[0] > tr[1]):
            raise StudyError("osim.time_range_s",
                             f"must be [start, end] with start <= end, got {tr}")
        f.off("osim.lowpass_hz", "must be a cut-off in Hz or false", false_is_none=False)
        if o["planar"] == "strict":
            for key, default in (("hold", ((), [])), ("max_axis_tilt_deg", (20.0,))):
                if o.get(key) not in (None, *default):
                    raise StudyError(f"osim.{key}", 'applies to a projected model only: give '
                                                    'osim.planar = "project"')
        if o.get("external_loads"):  # its GRF data file counts in the settings hash too
            from fccf.bodies.osim import read_external_loads
            from fccf.exceptions import FccfError

            try:
                f.files["osim.external_loads.datafile"] = read_external_loads(
                    o["external_loads"])[1]
            except FccfError:
                pass  # (an unreadable file: the run reports it, as that file's error)
        if f["allocation"]["reserves"] not in (False, None):
            raise StudyError("allocation.reserves", "does not apply to 'osim' scenarios: the "
                                                    "reserve actuators come from [osim] actuators")


@dataclass
class OsimResult(StudyResult):
    """An OpenSim-model study's result: the static optimisation study
    (:class:`musclealloc.studies.osim_so.StaticOptimizationStudy`), the inverse dynamics written,
    and
    per allocation key the activations and forces tables."""
    #: summary quantities (:attr:`StudyResult.provides`): per allocation, of its actuators
    #: (:meth:`musclealloc.studies.osim_so.StaticOptimizationStudy.actuator_use`)
    provides: ClassVar[tuple[str, ...]] = ("reserve_use", "residual_use", "heel_strike_offset_s",
                                           "foot_height_m", "scaling_issues",
                                           "ik_marker_error_sagittal_max_m")
    #: the sections of its report.html after the run table and the checks, in order
    #: (names of :data:`musclealloc.app.report.SECTIONS`)
    report_sections: ClassVar[tuple[str, ...]] = (
        "model_scaling", "generalized_forces", "activation_panels", "actuator_controls", "solvers",
        "frames", "settings")

    study: Any = None
    inverse_dynamics: Any = None
    sto_name: str = "model"
    activations: dict[str, pd.DataFrame] = field(default_factory=dict)
    forces: dict[str, pd.DataFrame] = field(default_factory=dict)
    frames: dict[str, pd.DataFrame] = field(default_factory=dict)
    #: the scaled model (``osim.scale_setup``): :class:`musclealloc.scaling.ScaledModel`
    scaled: Any = None
    #: the package's IK of ``osim.markers``: time and coordinates (rad, m)
    ik_table: pd.DataFrame | None = None

    def tables(self, *, lambdas: bool = False) -> dict[str, pd.DataFrame]:
        """inverse_dynamics.csv and per allocation activations.csv, forces.csv, frames.csv."""
        out = {"inverse_dynamics.csv":
               self.inverse_dynamics.generalized_forces.rename(columns={"time": "time_s"})}
        for key in self.activations:
            out[f"allocation/{key}/activations.csv"] = self.activations[key]
            out[f"allocation/{key}/forces.csv"] = self.forces[key]
            out[f"allocation/{key}/frames.csv"] = self.frames[key]
        return out

    def write_files(self, folder: Path) -> list[str]:
        """inverse_dynamics.sto and OpenSim's static optimisation ``.sto`` files."""
        from fccf.motion.io import write_sto

        folder = Path(folder)
        with stage("output", "cannot write inverse_dynamics.sto"):
            self.inverse_dynamics.to_sto(folder / "inverse_dynamics.sto")
        names = ["inverse_dynamics.sto"]
        if self.scaled is not None:
            with stage("output", "cannot write scaled_model.osim"):
                self.scaled.write(folder / "scaled_model.osim")
            names.append("scaled_model.osim")
        if self.ik_table is not None:
            with stage("output", "cannot write ik.mot"):
                write_sto(folder / "ik.mot", self.ik_table, in_degrees=False, name="Coordinates")
            names.append("ik.mot")
        for key in self.activations:
            sub = folder / "allocation" / key
            sub.mkdir(parents=True, exist_ok=True)
            with stage("output", f"cannot write allocation/{key}"):
                for what, table, title in (("activation", self.activations[key],
                                            "Static Optimization"),
                                           ("force", self.forces[key], "Forces")):
                    name = f"{self.sto_name}_StaticOptimization_{what}.sto"
                    write_sto(sub / name, table.rename(columns={"time_s": "time"}), name=title)
                    names.append(f"allocation/{key}/{name}")
        return names


#: the percentile of a foot's height above its force's point over its loaded frames that
#: :func:`_contact_measures` reports (a low one: the foot flat on the floor, not its heel rising)
FOOT_HEIGHT_PERCENTILE = 10.0


def exclude_muscles(om: Any, names: Sequence[str]) -> None:
    """Turn off the muscles ``names`` of the OpenSim model ``om`` (an ``OsimModel``, before its
    muscles are read): each as if it were ``<appliesForce>false</appliesForce>`` in the file,
    which OpenSim honours too (a muscle with a wrap object the package does not read, left out
    of the analysis).

    Args:
        om: the model (its ForceSet's elements are changed in place).
        names: muscle names of its ForceSet.

    Raises:
        StudyError: at ``osim.exclude_muscles``, naming a name that is no muscle of the model
            (and the closest muscle's name).
    """
    from fccf.bodies.osim import _closest

    fs = om.model_set("ForceSet")
    objects = fs.find("objects") if fs is not None else None
    muscles = {el.get("name", ""): el for el in (objects if objects is not None else ())
               if isinstance(el.tag, str) and el.tag.endswith("Muscle")}
    unknown = [n for n in names if n not in muscles]
    if unknown:
        hints = "".join(f" ({n!r}: did you mean {c!r}?)" for n in unknown
                        if (c := _closest(n, list(muscles))) is not None)
        raise StudyError("osim.exclude_muscles",
                         f"{', '.join(map(repr, unknown))}: no muscle of {om.source} so named"
                         f"{hints}")
    for n in names:
        el = muscles[n]
        for tag in ("appliesForce", "isDisabled"):  # (OpenSim 4 and 3 spell it)
            old = el.find(tag)
            if old is not None:
                el.remove(old)
        flag = ET.SubElement(el, "appliesForce")
        flag.text = "false"


def _contact_measures(idr: Any, external_loads: Any
                      ) -> tuple[dict[str, np.ndarray], dict[str, float]]:
    """Per foot: each heel strike of its ground reaction (the force of an ExternalForce applied
    to a sided body, ``calcn_r``, rising above 20 N inside the frames) minus the nearest
    kinematic one (that body's origin farthest forward of the root body's, Zeni et al. 2008:
    :func:`fccf.motion.strides.heel_strike_offsets`), s; and the height of that body's origin
    above the force's point (the plate's centre of pressure: the floor) over the frames it
    carries more than ``LOADED_FORCE_N``, its :data:`FOOT_HEIGHT_PERCENTILE` th percentile, m,
    along the model's gravity. ``({}, {})`` without loads or poses. The IK's clock against the
    GRF's: subject01 +17 to +27 ms; its GRF delayed 80 ms, +97 to +107 ms. The foot's height:
    subject01_scaled 0.051 m (right) and 0.053 (left); the unscaled gait10dof18musc on
    subject01's IK 0.109 and 0.111 m (its legs too short for the subject: the feet above the
    floor)."""
    import dataclasses as _dc

    from fccf.bodies.osim import read_external_loads
    from fccf.motion.io import LOADED_FORCE_N, ForcePlateData, read_storage
    from fccf.motion.strides import heel_strike_offsets, heel_strikes_from_markers, plate_contacts

    poses = (idr.body_kinematics or (None,))[0]
    root = next((j.child.body for j in idr.fccf.osim.joints if j.parent.body == "ground"), None)
    if external_loads is None or not poses or root not in poses:
        return {}, {}
    specs, data_path = read_external_loads(external_loads)
    table = read_storage(data_path)
    ix = table.index()
    t = np.asarray(idr.t, float)
    pelvis = np.column_stack([poses[root][0], np.zeros(t.size)])
    moved = pelvis[-1, 0] - pelvis[0, 0]
    forward = "-X" if moved < -0.5 else "X"  # (walking along −X: the heel's maxima lie there)
    g = np.asarray(idr.fccf.osim.gravity[:2], float)
    up = -g / np.linalg.norm(g) if np.linalg.norm(g) > 0 else None
    contacts, kin, heights = [], {}, {}
    time = table.data[:, ix["time"]]
    for sp in specs:
        side = {"_r": "right", "_l": "left"}.get(sp.body[-2:])
        cols = [f"{sp.force_identifier}{a}" for a in "xyz"] if sp.force_identifier else []
        if (side is None or sp.body not in poses or not cols or any(c not in ix for c in cols)
                or sp.force_expressed_in != "ground"):  # (its y the ground's vertical)
            continue
        force = np.column_stack([table.data[:, ix[c]] for c in cols])
        plate = ForcePlateData(time=time, force=force,
                               cop=np.zeros_like(force), torque=np.zeros_like(force),
                               plate=sp.name)
        for c in plate_contacts(plate, threshold_n=20.0, up="Y"):
            contacts.append(_dc.replace(c, foot=side, starts_inside=bool(
                c.starts_inside and t[0] < c.start_s <= t[-1])))
        kin[side] = heel_strikes_from_markers(np.column_stack([poses[sp.body][0],
                                                               np.zeros(t.size)]),
                                              pelvis, t, forward=forward)
        pcols = [f"{sp.point_identifier}{a}" for a in "xy"] if sp.point_identifier else []
        if up is not None and pcols and all(c in ix for c in pcols) and (
                sp.point_expressed_in == "ground"):
            at = [np.interp(t, time, v) for v in (force[:, 0], force[:, 1],
                                                   *(table.data[:, ix[c]] for c in pcols))]
            loaded = np.hypot(at[0], at[1]) > LOADED_FORCE_N
            if loaded.any():
                rel = poses[sp.body][0][loaded] - np.column_stack(at[2:])[loaded]
                heights[side] = float(np.percentile(rel @ up, FOOT_HEIGHT_PERCENTILE))
    return heel_strike_offsets(contacts, kin), heights


@contextlib.contextmanager
def _three_d_hint(spec: OsimStudy) -> Iterator[None]:
    """A 3-D model refused by the planar reader (``planar = "strict"``): its error says how to
    read it projected."""
    from fccf.exceptions import ModelFileError

    try:
        yield
    except ModelFileError as exc:
        if spec.planar != "strict" or "out of the sagittal plane" not in str(exc):
            raise
        raise ModelFileError(f"{exc}; a 3-D model is read on the sagittal plane with "
                             'osim.planar = "project" (docs/osim.md, Projection)') from exc


@register_study("osim", OsimStudy)
def run_osim(spec: OsimStudy, *, progress: Step | None = None) -> OsimResult:
    """Run an OpenSim-model study (see the module docstring): the model scaled first
    (``osim.scale_setup``), the coordinates by the package's IK (``osim.markers``) when asked.

    Args:
        spec: the study.
        progress: ``progress(text)`` called at each stage, or None.
    """
    if spec.scale_setup_file is None and spec.markers_file is None:
        return _run_osim(spec, progress)
    import dataclasses
    import tempfile

    step = progress or (lambda text: None)
    with tempfile.TemporaryDirectory() as tmp:
        work, scaled, ik_table, ik = spec, None, None, None
        if spec.scale_setup_file is not None:
            from musclealloc.scaling import read_scale_setup, scale_model

            step("scaling the model")
            with stage("osim.scale_setup", f"cannot scale with {spec.scale_setup_file}"):
                setup = read_scale_setup(spec.scale_setup_file)
                scaled = scale_model(spec.model_file, setup)
            path = scaled.write(Path(tmp) / "scaled_model.osim")
            generic = spec.model_file or setup.model_file
            work = dataclasses.replace(work, model_file=path, sto_name=spec.sto_name or (
                Path(generic).stem if generic is not None else None))
        if spec.markers_file is not None:
            step("inverse kinematics of the markers")
            ik, ik_table = _marker_ik(work)
            from fccf.motion.io import write_sto

            work = dataclasses.replace(work, ik_file=write_sto(
                Path(tmp) / "ik.mot", ik_table, in_degrees=False, name="Coordinates"))
        result = _run_osim(work, progress)
        here = str(Path(tmp)) + "/"
        result.summary["notes"] = [n.replace(here, "") for n in result.summary["notes"]]
    result.scaled, result.ik_table = scaled, ik_table
    if scaled is not None:
        result.summary["scaling"] = scaled.summary_entry(spec.scale_setup_file)
        result.summary["scaling_issues"] = result.summary["scaling"]["issues"]
    if ik is not None:
        err = ik.marker_error_sagittal_m
        result.summary["ik"] = {
            "markers_file": str(spec.markers_file), "file": "ik.mot",
            "frames": int(len(ik_table)), "iterations": int(ik.iterations),
            "rms_error_m_median": float(np.nanmedian(ik.rms_error_m)),
            "lateral_offset_m": float(ik.lateral_offset_m)}
        result.summary["ik_marker_error_sagittal_max_m"] = {
            str(c): nanmax(err[c].to_numpy()) for c in err.columns}
    return result


def _marker_ik(spec: OsimStudy) -> tuple[Any, pd.DataFrame]:
    """``osim.markers`` posed by the package's IK on the (scaled) model: the IK result and the
    coordinates table (``time`` and every coordinate, rad or m) the run reads as its IK
    file."""
    from fccf.bodies.modelik import ModelKinematics, inverse_kinematics, read_ik_task_weights
    from fccf.bodies.osim import read_osim
    from fccf.gait.lab import uniform_time
    from fccf.motion.io import read_trc

    with stage("osim.markers", f"cannot read {spec.markers_file}"):
        trial = read_trc(spec.markers_file).to_metres()
    with stage("osim.model", f"cannot read {spec.model_file}"):
        om = read_osim(spec.model_file, **spec._read_options())
        kin = ModelKinematics.from_osim(om)
    weights = None
    if spec.ik_setup_file is not None:
        with stage("osim.ik_setup", f"cannot read {spec.ik_setup_file}"):
            weights = read_ik_task_weights(spec.ik_setup_file)
    with stage("osim.markers", f"the IK of {spec.markers_file}"):
        ik = inverse_kinematics(kin, trial.positions, weights, source=str(spec.markers_file))
    # (the file's times rounded to 1 ms at 60 Hz: OpenSim's IK writes t0 + i / rate)
    table = pd.DataFrame({"time": uniform_time(np.asarray(trial.time, float), trial.rate_hz),
                          **{c: np.asarray(v, float) for c, v in ik.coordinates.items()}})
    return ik, table


def _run_osim(spec: OsimStudy, progress: Step | None) -> OsimResult:
    """:func:`run_osim` on a model and an IK file."""
    from musclealloc.studies.osim_so import (
        build_static_optimization,
        check_static_optimization,
        solve_static_optimization,
    )

    step = progress or (lambda text: None)
    for key, value in (("model", spec.model_file), ("ik", spec.ik_file)):
        if value is None:  # (a spec built in Python: a file's check_file says the same)
            raise StudyError(f"osim.{key}", "is missing")
    al = spec.allocation
    timings: dict[str, float] = {}
    t0 = time.perf_counter()
    step("inverse dynamics and the allocation problem")
    lp = spec.lowpass_hz
    tr = None if spec.time_range_s is None else tuple(spec.time_range_s)
    model: Any = spec.model_file
    if spec.planar == "project" or spec.exclude_muscles:  # (read here: the projection's
        # options and the muscles left out are the scenario's)
        from fccf.bodies.osim import build_fccf_model, read_osim

        with stage("osim.model", f"cannot read {spec.model_file}"):
            om = read_osim(spec.model_file, **spec._read_options())
        if spec.exclude_muscles:
            exclude_muscles(om, spec.exclude_muscles)
        with stage("osim.model", f"cannot read {spec.model_file}"):
            model = build_fccf_model(om)
    with stage("osim", "cannot build the static optimisation"), _three_d_hint(spec):
        study = build_static_optimization(
            model, spec.ik_file, spec.external_loads_file, spec.actuators_file,
            mode=spec.mode, lowpass_hz=None if lp is None else float(lp), filter=spec.filter,
            time_range=tr)
    timings["problem"] = time.perf_counter() - t0
    idr = study.inverse_dynamics
    if study.locked:
        # the static optimisation holds a locked coordinate at its default (as OpenSim's);
        # inverse_dynamics.sto follows the IK file there, as OpenSim's InverseDynamicsTool
        from fccf.bodies.osim import inverse_dynamics_from_ik

        with stage("osim", "inverse dynamics"):
            idr = inverse_dynamics_from_ik(
                idr.fccf, spec.ik_file, spec.external_loads_file,
                lowpass_hz=None if lp is None else float(lp), filter=spec.filter, time_range=tr)
    elif spec.mode == "opensim":
        # the SO's accelerations are AnalyzeTool's (speeds spline); inverse_dynamics.sto is the
        # InverseDynamicsTool's (the coordinates' spline), as OpenSim writes it: the same
        # positions, velocities and loads, only q̈ and the multipliers again
        with stage("osim", "inverse dynamics"):
            idr = idr.with_accelerations("spline")
    t = study.time
    n = int(t.shape[0])
    n_m = study.n_muscles
    pr = study.problem
    f0 = pr.f0
    result = OsimResult(
        kind="osim", n_frames=n, study=study, inverse_dynamics=idr,
        sto_name=spec.sto_name or Path(spec.model_file).stem,
        summary={"allocations": {},
                 "muscles": muscle_table(study.muscle_names, {}, f0[:n_m]),
                 "notes": [f"osim mode {spec.mode!r}; columns {', '.join(study.names)}; solved "
                           f"directly (determined by their own rows): see each allocation's "
                           f"'determined'"]})
    t0 = time.perf_counter()

    def solve(crit: str, solver: str, settings: Any) -> Any:
        return solve_static_optimization(
            study, p=al.p, criterion=crit, solver=solver, epsilon=al.epsilon_Nm,
            normalization=al.normalization, solver_settings=settings, method=al.method,
            batch=al.batch, polish=al.polish, tie_break=al.tie_break)

    for crit, solver in al.planned().runs:  # before anything is solved: one criterion that
        # cannot take the force set fails the run at once, not after the others ran
        with stage("allocation", f"{crit}/{solver}"):
            check_static_optimization(study, crit, p=al.p)
    for crit, solver, res, caught in allocate_all(solve, al, n, step):
        key = allocation_key(crit, solver)
        a = np.asarray(res.activations, float)
        forces = a * pr.f_ce + pr.f_pe
        result.activations[key] = pd.DataFrame(
            {"time_s": t, **{c: a[:, j] for j, c in enumerate(study.names)}})
        result.forces[key] = pd.DataFrame(
            {"time_s": t, **{c: forces[:, j] for j, c in enumerate(study.names)}})
        result.frames[key] = pd.DataFrame({"time_s": t, "status": res.status,
                                           "objective": res.objective,
                                           "eom_residual": res.eom_residual,
                                           "frame": np.arange(n)})
        status = np.asarray(res.status, dtype=object)
        bad = np.flatnonzero(status != "optimal")
        ratio = result.forces[key][study.muscle_names].to_numpy(float) / f0[None, :n_m]
        jmax = largest_column(ratio) if ratio.size else 0
        by = {str(v): int(c) for v, c in zip(*np.unique(status, return_counts=True),
                                             strict=True)}
        result.allocations[(crit, solver)] = res
        result.summary["allocations"][key] = {
            "criterion": crit, "solver": solver, "frames": n, "frames_by_status": by,
            "frames_solved": int(n - bad.size),
            "max_eom_residual": nanmax(res.eom_residual),
            "epsilon": al.epsilon_Nm, "objective_total": total_or_none(res.objective),
            "total_solve_s": res.solve_s, "solve_ms_per_frame": res.solve_s / max(n, 1) * 1e3,
            "determined": list(res.determined),
            "warnings": caught,
            "non_optimal_frames": {"count": int(bad.size), "frames": frame_ranges(bad),
                                   "by_status": {k2: v for k2, v in by.items()
                                                 if k2 != "optimal"}},
            "max_force_over_f0": nanmax(ratio),
            "max_force_muscle": study.muscle_names[jmax] if study.muscle_names else None,
            **study.actuator_use(a),
        }
    if any(crit == "minmax" for crit, _ in result.allocations):
        from musclealloc.allocation.core import DEFAULT_RESERVE_WEIGHT

        result.summary["notes"].append(
            "minmax: the muscles' activations lie in [0, 1] (min/max takes no other bounds: "
            "Millard's minimum_activation is not applied) and the coordinate reserves are the "
            f"allocation's L1-penalised reserves (weight {DEFAULT_RESERVE_WEIGHT:g} per N·m), "
            "mapped to their columns (docs/osim.md)")
    with stage("osim.external_loads", "cannot time its heel strikes"):
        offsets, heights = _contact_measures(idr, spec.external_loads_file)
    if offsets or heights:  # per foot, the GRF's heel strikes against the IK's and the foot's
        # height above the floor ([checks])
        result.summary["legs"] = {side: heel_strike_entry(off) for side, off in offsets.items()}
        for side, h in heights.items():
            result.summary["legs"].setdefault(side, {})["foot_height_m"] = h
    om = getattr(idr.fccf, "osim", None)
    if spec.exclude_muscles:
        result.summary["excluded_muscles"] = list(spec.exclude_muscles)
        result.summary["notes"].append(
            f"muscles left out (osim.exclude_muscles, as if <appliesForce>false</appliesForce> "
            f"in {spec.model_file}): {', '.join(spec.exclude_muscles)}")
    coupled = getattr(om, "coupled", {})
    if coupled:  # (OpenSim's ID reports these coordinates apart: say where their forces are)
        result.summary["coupled_coordinates"] = {d: {"independent": i, "constraint": c}
                                                 for d, (i, c) in coupled.items()}
        result.summary["notes"].append(
            "coordinates coupled by CoordinateCouplerConstraints, made functions of their "
            "independent coordinates (their generalized forces are in those; OpenSim's "
            "InverseDynamicsTool reports them apart, the constraints not applied): "
            + ", ".join(f"{d} = f({i}) ({c})" for d, (i, c) in coupled.items()))
    proj = getattr(om, "projection", None)
    if proj is not None:  # what the projection of the 3-D model did (docs/osim.md)
        result.summary["projection"] = {
            "held": {k: float(v) for k, v in proj.held.items()},
            "folded": {j: {"coordinate": c, "axis": [float(x) for x in ax],
                           "tilt_deg": float(tilt)} for j, (c, ax, tilt) in proj.folded.items()},
            "held_at_zero_not_default": {k: float(v) for k, v in proj.zeroed.items()},
            "dropped_rotations_deg": {k: float(v) for k, v in proj.dropped.items()},
            "coupled_rotations_dropped": sorted(proj.coupled_dropped),
            "flattened_translations_tilt_deg": {k: float(v) for k, v in proj.flattened.items()},
            "flattened_translations_dropped_z_m": {k: float(v)
                                                   for k, v in proj.dropped_z_m.items()}}
        folded = ", ".join(f"{c} ({tilt:.3g}° from z)" for c, _, tilt in proj.folded.values())
        zeroed = "".join(f" ({k}: its default {v:g} tilts out of the plane)"
                         for k, v in proj.zeroed.items())
        dropped = ", ".join(f"{k} ({v:.3g}°)" for k, v in proj.dropped.items()
                            if k not in proj.coupled_dropped)
        coupled_dropped = ", ".join(f"{k} (up to {proj.dropped[k]:.3g}°)"
                                    for k in sorted(proj.coupled_dropped))
        flattened = ", ".join(f"{k} ({v:.3g}° out of the plane, up to "
                              f"{1e3 * proj.dropped_z_m.get(k, 0.0):.3g} mm along z dropped)"
                              for k, v in proj.flattened.items())
        result.summary["notes"].append(
            f"{spec.model_file}: read on the sagittal plane (osim.planar = \"project\"): held "
            f"{', '.join(f'{k} = {v:g}' for k, v in proj.held.items()) or 'none'}{zeroed}; "
            f"rotations folded onto z: {folded or 'none'}; constant rotations out of the plane "
            f"dropped: {dropped or 'none'}"
            + (f"; rotations out of the plane coupled to a coordinate dropped: {coupled_dropped}"
               if coupled_dropped else "")
            + (f"; translations kept in the plane: {flattened}" if flattened else "")
            + " (docs/osim.md, Projection)")
    if study.dropped_actuators:  # (what acts only out of the projected plane)
        result.summary["projection"]["dropped_actuators"] = dict(study.dropped_actuators)
        result.summary["notes"].append(
            "actuators left out by the projection (they act only out of the plane): "
            + ", ".join(f"{n} ({why})" for n, why in study.dropped_actuators))
    for c in study.locked:
        result.summary["notes"].append(
            f"{c}: locked, held at its default with no equation (its lock takes the joint's "
            "load, as in OpenSim's StaticOptimization); not checked against the reserve "
            "guideline")
    res0 = next(iter(result.allocations.values()), None)
    for c, peak in (res0.unbalanced if res0 is not None else {}).items():
        # (a warning, not a note: it is why frames fail, and the console and the report's
        # run health say it beside the count of infeasible frames)
        warnings.warn(
            f"{c}: no muscle or actuator acts on it, so every frame whose inverse-dynamics force "
            f"there exceeds epsilon is infeasible (peak {peak:.3g} N or N·m): give it an "
            "actuator in [osim] actuators (e.g. OpenSim's residual or reserve actuators)",
            UserWarning, stacklevel=2)
    only = next(iter(result.summary["allocations"].values()), {}).get("actuated_only") or {}
    for c, use in only.items():  # (the same in every allocation: no muscle there)
        result.summary["notes"].append(
            f"{c}: no muscle spans it; its actuators carry the whole joint moment (peak "
            f"{use['peak_reserve_Nm']:.3g} N·m), not checked against the reserve guideline")
    timings["allocation"] = time.perf_counter() - t0
    result.timings_s = timings
    return result
