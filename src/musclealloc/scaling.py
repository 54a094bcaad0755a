"""Scaling a generic OpenSim model to a subject, as OpenSim's ScaleTool does (its scale step).

:func:`scale_model` takes a generic ``.osim`` and a :class:`ScaleSetup` (built here, or read
from an OpenSim ``Setup_Scale.xml`` by :func:`read_scale_setup`) and returns the scaled model
(:class:`ScaledModel`: the ``.osim`` text, the scale factors per body, each measurement's marker
distances). The rules are OpenSim's ``ModelScaler`` and ``Model::scale`` (read in opensim-core
4.6, written anew):

**Scale factors.** Every body (and the ground) starts at ``(1, 1, 1)``; the steps of
``scaling_order`` then set them in turn:

* ``measurements``: a measurement's factor is the mean over its marker pairs of
  ``d_exp / d_model`` — ``d_exp`` the pair's distance averaged over the static trial's frames in
  ``time_range`` (from the last frame at or before its start to the first at or after its end),
  ``d_model`` the distance of the model's markers in its default pose; it sets the named axes
  (``X``, ``Y``, ``Z``) of each of its bodies. A measurement with a marker missing (from the
  model or the trial) or a missing value in a frame is not used (``MeasurementResult.used``).
* ``manualScale``: the setup's factors replace a body's three.

**What a body's factors ``s = (sx, sy, sz)`` scale** (elementwise, in the body's frame): its
mass centre; the translation of every offset frame attached to it (joint frames included) and of
its wrap objects; every marker and path point on it; the functions of a moving path point (as a
``MultiplierFunction``); a CustomJoint's translation functions by ``|axis|·s`` of the joint's
parent body (not a degree of freedom's ``LinearFunction(1, 0)``); a CoordinateCouplerConstraint
whose dependent coordinate translates (uniform factors only); a wrap cylinder's radius by the mean
of ``|R e_x ∘ s|`` and ``|R e_y ∘ s|`` and its length by ``|R e_z ∘ s|`` (R its orientation; a
sphere's radius by the mean of ``s``, an ellipsoid's dimensions, a torus's radii alike); attached
geometry's ``scale_factors``.

**Mass and inertia.** ``preserve_mass_distribution`` (:class:`ScaleSetup`'s default; a setup
file without it: false, as OpenSim reads it): a body's mass is not scaled by its volume; else it
is by ``|sx sy sz|``. A body's inertia: times ``s²`` (and the mass
factor) when the three factors are equal; else the body is taken as a cylinder about its
smallest principal moment (``I_axis = m r²/2``, ``I_⊥ = m (L²/12 + r²/4)``) whose length and
radius are scaled (OpenSim's rule), products of inertia by ``s_i s_j``. Then, with a subject
mass, every body's mass and inertia are multiplied by ``mass / Σ m`` so the model weighs the
subject.

**Muscles.** The optimal fibre and tendon slack lengths of each muscle (Thelen2003, Millard2012,
DeGrooteFregly2016 and the other fibre-length muscles), and the resting length of a PathSpring
or Ligament, are multiplied by its path's length ratio, scaled / generic, both in the default
pose (:class:`~musclealloc.muscles.osim.OsimMusclePaths`, over wrap cylinders too). OpenSim leaves
a ``RigidTendonMuscle``'s lengths as they are; so does this. A path this package cannot read (a
wrap ellipsoid, a model whose joints the reader refuses) keeps its lengths and is named in
:attr:`ScaledModel.not_scaled` and a warning; a projected model whose default pose the
projection changes (a coordinate held at 0, a rotation out of the plane dropped) is scaled in
that pose, said in :attr:`ScaledModel.notes`.

**Marker placement** (OpenSim's MarkerPlacer, when the setup applies it; planar models): the
model markers the static trial lacks are deleted; the static pose — the trial's frames within
the placement's time range, averaged — is solved by the package's inverse kinematics
(:func:`fccf.bodies.modelik.inverse_kinematics`: OpenSim's marker objective with the setup's
marker weights and coordinate tasks); each marker not ``fixed`` is then moved onto its measured
place (OpenSim's frames of the range, averaged), expressed in its body's frame.

Units: SI (m, kg, kg·m²); the static trial is converted from its file's unit to m. The model
must be an OpenSim 4 file in metres; the default pose is read by
:mod:`fccf.bodies.osim` (planar, or projected on the sagittal plane).

Examples:
    A one-body model: a 1 m pendulum of 2 kg, markers at its pivot and tip; the static trial
    puts them 1.1 m apart, so the body is scaled by 1.1 along its three axes and its tip marker
    moves from y = -1 to -1.1:

    >>> from musclealloc.scaling import Measurement, ScaleSetup, scale_model, pendulum_text
    >>> setup = ScaleSetup(measurements=(
    ...     Measurement("rod", pairs=(("pivot", "tip"),), bodies=(("rod", "XYZ"),)),),
    ...     experimental={("pivot", "tip"): 1.1})
    >>> scaled = scale_model(pendulum_text(), setup)
    >>> [round(v, 12) for v in scaled.factors["rod"]]
    [1.1, 1.1, 1.1]
    >>> scaled.measurements[0].factor
    1.1
    >>> round(scaled.marker_location("tip")[1], 12)
    -1.1
"""

from __future__ import annotations

import copy
import functools
import math
import os
import warnings
import xml.etree.ElementTree as ET
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from fccf.bodies.osim import body_fixed_xyz, merge_defaults, parse_osim, xml_restored, xml_safe
from fccf.exceptions import FccfError, ModelFileError
from musclealloc.exceptions import MuscleallocError

if TYPE_CHECKING:
    from fccf.motion.io import MarkerData

__all__ = [
    "Measurement",
    "ScaleSetup",
    "MeasurementResult",
    "MarkerPlacement",
    "PlacementResult",
    "ScaledModel",
    "ScaleError",
    "ScaleWarning",
    "read_scale_setup",
    "scale_model",
]


class ScaleError(MuscleallocError, ValueError):
    """A scale setup, model or static trial that cannot be scaled (the message names the file,
    measurement, marker, body or component)."""


class ScaleWarning(UserWarning):
    """Part of a scaling not done (a measurement not used, a path not read, marker placement)."""


_AXES = {"X": 0, "Y": 1, "Z": 2}
#: the forces whose lengths OpenSim scales by their path's length ratio, and which lengths
_POST_SCALED = {
    **{tag: ("optimal_fiber_length", "tendon_slack_length") for tag in (
        "Thelen2003Muscle", "Millard2012EquilibriumMuscle", "Millard2012AccelerationMuscle",
        "DeGrooteFregly2016Muscle", "MeyerFregly2016Muscle", "Schutte1993Muscle_Deprecated",
        "Delp1990Muscle_Deprecated", "Thelen2003Muscle_Deprecated")},
    "PathSpring": ("resting_length",),
    "Ligament": ("resting_length",),
    "ExpressionBasedPathForce": ("resting_length",),
    "Blankevoort1991Ligament": ("slack_length",),
}
#: SimTK's "numerically equal" for the inertia rule's test of equal factors (SignificantReal)
_EQUAL_RTOL = 2.0 ** (-52 * 7 / 8)


@dataclass(frozen=True)
class Measurement:
    """A measurement: its marker ``pairs`` and the ``bodies`` it scales, as ``(body, axes)``
    with ``axes`` any of ``"XYZ"``; ``apply=False`` leaves it out."""

    name: str
    pairs: tuple[tuple[str, str], ...]
    bodies: tuple[tuple[str, str], ...]
    apply: bool = True

    def __post_init__(self) -> None:
        for pair in self.pairs:
            if len(pair) != 2 or not all(isinstance(m, str) and m for m in pair):
                raise ScaleError(f"measurement {self.name!r}: marker pair {pair!r} is not two "
                                 "marker names")
        for body, axes in self.bodies:
            bad = set(axes.upper()) - set(_AXES)
            if bad or not axes:
                raise ScaleError(f"measurement {self.name!r}: body {body!r}: axes {axes!r} "
                                 "are not a choice of X, Y, Z")


@dataclass(frozen=True)
class MarkerPlacement:
    """OpenSim's marker placement step (its MarkerPlacer): an inverse kinematics of the static
    pose, then every model marker not ``fixed`` moved onto its measured place.

    Attributes:
        marker_file: the static trial (None: the scale step's).
        time_range: s, the frames averaged into the static pose (None: every frame).
        marker_weights: marker -> weight of the IK (OpenSim's applied IKMarkerTasks: only these
            markers are tracked); empty: every marker of the trial, weight 1.
        coordinate_tasks: coordinate -> ``(value, weight)`` of the IK (IKCoordinateTask; value
            None: the coordinate's default value).
        output_model_file, output_motion_file: where OpenSim's tool writes the placed model and
            the static pose's coordinates.
        max_marker_movement: a marker moving more than this over the averaged frames (the
            trial's unit, OpenSim's ``max_marker_movement``) is named in a warning and the
            result's notes (None or <= 0: not checked).
    """

    marker_file: Path | None = None
    time_range: tuple[float, float] | None = None
    marker_weights: Mapping[str, float] = field(default_factory=dict)
    coordinate_tasks: Mapping[str, tuple[float | None, float]] = field(default_factory=dict)
    output_model_file: Path | None = None
    output_motion_file: Path | None = None
    #: a marker moving more than this over the averaged frames (the trial file's length unit,
    #: as OpenSim's ``max_marker_movement``; None or <= 0: not checked) is named in a warning
    max_marker_movement: float | None = None


@dataclass(frozen=True)
class ScaleSetup:
    """What to scale and how (OpenSim's ScaleTool settings; see the module docstring).

    Attributes:
        name: the scaled model's name (OpenSim names it after the setup).
        mass_kg: the subject's mass; None keeps the model's total mass.
        model_file, marker_set_file, marker_file: the generic model, a MarkerSet file that
            replaces or adds model markers, the static trial (``.trc``); relative paths are
            taken from the setup file's folder.
        scaling_order: ``"measurements"`` and ``"manualScale"``, in the order applied.
        measurements: the measurements.
        manual: body -> ``(sx, sy, sz)`` (``manualScale``).
        time_range: s, the static trial's frames averaged (None: all of them; a setup file
            without it: ``(-1, -1)``, OpenSim's default, which takes the first frame alone).
        preserve_mass_distribution: True: masses are not scaled by volume before the subject
            mass is applied.
        experimental: marker pair -> distance (m), used instead of a static trial (tests, or
            distances measured by hand).
        marker_placement: OpenSim's marker placement after the scaling (None: not done).
        output_model_file, output_scale_file: where OpenSim's tool writes (the CLI's defaults).
        source: the setup file (messages).
    """

    name: str = "scaled"
    mass_kg: float | None = None
    model_file: Path | None = None
    marker_set_file: Path | None = None
    marker_file: Path | None = None
    scaling_order: tuple[str, ...] = ("measurements",)
    measurements: tuple[Measurement, ...] = ()
    manual: Mapping[str, tuple[float, float, float]] = field(default_factory=dict)
    time_range: tuple[float, float] | None = None
    preserve_mass_distribution: bool = True
    experimental: Mapping[tuple[str, str], float] | None = None
    marker_placement: MarkerPlacement | None = None
    output_model_file: Path | None = None
    output_scale_file: Path | None = None
    source: str = "<setup>"

    def __post_init__(self) -> None:
        where = self.source
        for step in self.scaling_order:
            if step not in ("measurements", "manualScale"):
                raise ScaleError(f"{where}: scaling_order {step!r} is not 'measurements' or "
                                 "'manualScale'")
        if self.mass_kg is not None and not (0.0 < self.mass_kg < math.inf):
            raise ScaleError(f"{where}: mass {self.mass_kg!r} kg is not a positive number")
        for body, s in self.manual.items():
            if len(s) != 3 or not all(math.isfinite(v) and v != 0.0 for v in s):
                raise ScaleError(f"{where}: manual scale of {body!r} {tuple(s)!r} is not 3 "
                                 "finite non-zero factors")
        if self.time_range is not None:
            t0, t1 = self.time_range
            if not (t0 <= t1):
                raise ScaleError(f"{where}: time_range {self.time_range!r} starts after it ends")


@dataclass(frozen=True)
class MeasurementResult:
    """A measurement taken: per pair ``(marker 1, marker 2, model m, experimental m)``, its
    factor (NaN when not used) and why it was not used (``""`` when it was)."""

    name: str
    pairs: tuple[tuple[str, str, float, float], ...]
    factor: float
    why_not: str = ""

    @property
    def used(self) -> bool:
        return not self.why_not


@dataclass(frozen=True)
class PlacementResult:
    """The marker placement: the static pose's coordinates (rad, m), the IK's marker errors
    (m, 3-D: model − measured before the markers moved), the markers moved and those deleted
    (not in the trial, as OpenSim deletes them); ``why_not`` when it was not done."""

    coordinates: dict[str, float]
    rms_error_m: float
    max_error_m: float
    worst_marker: str
    moved: tuple[str, ...]
    deleted: tuple[str, ...]
    why_not: str = ""
    #: the markers that moved more than ``max_marker_movement`` (``""``: none, or not checked)
    moving: str = ""


@dataclass
class ScaledModel:
    """The scaled model (:func:`scale_model`).

    Attributes:
        text: the scaled ``.osim`` (UTF-8 XML).
        factors: body (and ``ground``) -> ``(sx, sy, sz)`` applied.
        measurements: each measurement of the setup applied, in order.
        length_ratios: force -> its path's length ratio (scaled / generic, default pose).
        not_scaled: what keeps its unscaled numbers and why (one text each).
        mass_kg: the scaled model's total mass.
        placement: what the marker placement did (None when the setup does not apply it).
        notes: where the result is not OpenSim's though complete (a projected model's default
            pose).
    """

    text: str
    factors: dict[str, tuple[float, float, float]]
    measurements: list[MeasurementResult]
    length_ratios: dict[str, float]
    not_scaled: list[str]
    mass_kg: float
    placement: PlacementResult | None = None
    notes: list[str] = field(default_factory=list)
    #: the model after the scale step, before the marker placement (None without placement):
    #: what OpenSim writes as the ModelScaler's ``output_model_file``
    scaled_only_text: str | None = None
    _root: ET.Element = field(repr=False, default=None)  # type: ignore[assignment]

    @property
    def complete(self) -> bool:
        """Every measurement used and every path's lengths scaled."""
        return all(m.used for m in self.measurements) and not self.not_scaled

    def marker_location(self, name: str) -> tuple[float, float, float]:
        """A marker's location (m) in its body's frame, in the scaled model."""
        for el in self._root.iter("Marker"):
            if el.get("name") == name:
                return _vec(el, "location", f"marker {name!r}")
        raise ScaleError(f"no marker {name!r} in the scaled model")

    def write(self, path: str | os.PathLike[str]) -> Path:
        """Write the scaled ``.osim``; returns the path."""
        path = Path(path)
        path.write_text(self.text, encoding="utf-8")
        return path

    def summary(self) -> list[str]:
        """What was scaled, as lines of text: each measurement (its pairs' distances, factor or
        why not used), the factors that are not 1, the mass, the paths scaled and not."""
        out = []
        for m in self.measurements:
            pairs = "; ".join(f"{a}-{b} model {dm:.4f} m, trial {de:.4f} m"
                              for a, b, dm, de in m.pairs)
            out.append(f"measurement {m.name}: " + (f"factor {m.factor:.6f} ({pairs})" if m.used
                                                    else f"NOT USED: {m.why_not}"))
        for b, f in self.factors.items():
            if f != (1.0, 1.0, 1.0):
                out.append(f"body {b}: scale {f[0]:.6f} {f[1]:.6f} {f[2]:.6f}")
        out.append(f"mass {self.mass_kg:.4f} kg; {len(self.length_ratios)} paths' lengths "
                   f"scaled, {len(self.not_scaled)} not")
        p = self.placement
        if p is not None and not p.why_not:
            out.append(f"markers placed: {len(p.moved)} moved, {len(p.deleted)} deleted; the "
                       f"static pose's marker errors RMS {p.rms_error_m * 1000:.1f} mm, max "
                       f"{p.max_error_m * 1000:.1f} mm ({p.worst_marker})")
        out += [f"not scaled: {t}" for t in self.not_scaled]
        out += [f"note: {t}" for t in self.notes]
        return out

    def summary_entry(self, setup: object) -> dict:
        """A run's ``summary.json`` ``scaling`` entry (JSON types): the setup, the factors that
        are not 1, the measurements (each pair's distances), the mass, the paths scaled, the
        marker placement, and ``issues`` (a measurement not used, a path or the placement not
        done: what the run-health check ``max_scaling_issues`` counts).

        Args:
            setup: the setup file (named in the entry).
        """
        p = self.placement
        issues = [f"measurement {m.name} not used: {m.why_not}" for m in self.measurements
                  if not m.used] + [f"not scaled: {t}" for t in self.not_scaled]
        return {
            "setup": str(setup),
            "factors": {b: list(f) for b, f in self.factors.items() if f != (1.0, 1.0, 1.0)},
            "measurements": [{"name": m.name, "factor": m.factor if m.used else None,
                              "pairs": [{"markers": [a, b], "model_m": dm, "trial_m": de}
                                        for a, b, dm, de in m.pairs], "why_not": m.why_not}
                             for m in self.measurements],
            "mass_kg": self.mass_kg,
            "paths_scaled": len(self.length_ratios),
            "placement": None if p is None or p.why_not else {
                "rms_error_m": p.rms_error_m, "max_error_m": p.max_error_m,
                "worst_marker": p.worst_marker, "moved": len(p.moved),
                "deleted": list(p.deleted)},
            "model_file": "scaled_model.osim",
            "notes": list(self.notes),
            "issues": issues,
        }

    def scale_set_text(self) -> str:
        """The factors as OpenSim's ScaleSet file (``output_scale_file``)."""
        rows = "".join(
            f"\t\t\t<Scale>\n\t\t\t\t<scales> {_fmt(s)}</scales>\n\t\t\t\t<segment>{b}</segment>"
            "\n\t\t\t\t<apply>true</apply>\n\t\t\t</Scale>\n" for b, s in self.factors.items())
        return ('<?xml version="1.0" encoding="UTF-8" ?>\n<OpenSimDocument Version="40000">\n'
                '\t<ScaleSet>\n\t\t<objects>\n' + rows + "\t\t</objects>\n\t</ScaleSet>\n"
                "</OpenSimDocument>\n")


# ------------------------------------------------------------------------------ the setup file
def _text(el: ET.Element | None, tag: str) -> str | None:
    t = None if el is None else el.findtext(tag)
    return None if t is None else t.strip()


def _flag(text: str | None, default: bool) -> bool:
    return default if text is None or not text else text.strip().lower() == "true"


def _file(text: str | None, folder: Path) -> Path | None:
    if text is None or not text or text == "Unassigned":
        return None
    p = Path(text)
    return p if p.is_absolute() else folder / p


def read_scale_setup(path: str | os.PathLike[str]) -> ScaleSetup:
    """Read an OpenSim ScaleTool setup (``Setup_Scale.xml``, OpenSim 3 or 4): the subject's mass,
    the GenericModelMaker's model and marker set files, the ModelScaler's order, measurements,
    manual scales, static trial, time range and mass rule, whether marker placement is applied.

    Args:
        path: the setup file; its relative file names are taken from its folder.

    Raises:
        ScaleError: unreadable file, no ScaleTool, a number that is not one (named).
    """
    path = Path(path)
    where = str(path)
    try:
        root = ET.parse(path).getroot()
    except OSError as exc:
        raise ScaleError(f"{where}: cannot read ({exc.strerror})") from None
    except ET.ParseError as exc:
        raise ScaleError(f"{where}: not XML ({exc})") from None
    tool = root if root.tag == "ScaleTool" else root.find("ScaleTool")
    if tool is None:
        raise ScaleError(f"{where}: no <ScaleTool> (an OpenSim scale setup has one)")
    folder = path.parent

    def number(el: ET.Element | None, tag: str, n: int) -> tuple[float, ...] | None:
        t = _text(el, tag)
        if t is None or not t:
            return None
        try:
            vals = tuple(float(v) for v in t.split())
        except ValueError:
            vals = ()
        if len(vals) != n:
            raise ScaleError(f"{where}: <{tag}> {t!r} is not {n} number(s)")
        return vals

    mass = number(tool, "mass", 1)
    gmm = tool.find("GenericModelMaker")
    ms = tool.find("ModelScaler")
    mp = tool.find("MarkerPlacer")
    measurements: list[Measurement] = []
    manual: dict[str, tuple[float, float, float]] = {}
    order: tuple[str, ...] = ()
    time_range = None
    preserve = True
    marker_file = out_model = out_scale = None
    if ms is not None and _flag(_text(ms, "apply"), True):
        order = tuple((_text(ms, "scaling_order") or "").split())
        mset = ms.find("MeasurementSet")
        if mset is not None and mset.get("file"):
            mset = _included(folder / mset.get("file", ""), "MeasurementSet", where)
        for m in mset.iter("Measurement") if mset is not None else ():
            name = m.get("name", "")
            pairs = tuple(tuple(p.text.split()) for p in m.iter("markers") if p.text)
            for p in pairs:
                if len(p) != 2:
                    raise ScaleError(f"{where}: measurement {name!r}: marker pair {' '.join(p)!r}"
                                     " is not two marker names")
            bodies = tuple((b.get("name", ""), "".join((b.findtext("axes") or "").split()))
                           for b in m.iter("BodyScale"))
            measurements.append(Measurement(name, pairs, bodies,  # type: ignore[arg-type]
                                            apply=_flag(_text(m, "apply"), True)))
        sset = ms.find("ScaleSet")
        if sset is not None and sset.get("file"):
            sset = _included(folder / sset.get("file", ""), "ScaleSet", where)
        for s in sset.iter("Scale") if sset is not None else ():
            if _flag(_text(s, "apply"), True):
                seg = _text(s, "segment") or ""
                manual[seg] = number(s, "scales", 3)  # type: ignore[assignment]
        marker_file = _file(_text(ms, "marker_file"), folder)
        tr = number(ms, "time_range", 2)  # (OpenSim's default -1 -1: the first frame alone)
        time_range = (-1.0, -1.0) if tr is None else (tr[0], tr[1])
        preserve = _flag(_text(ms, "preserve_mass_distribution"), False)
        out_model = _file(_text(ms, "output_model_file"), folder)
        out_scale = _file(_text(ms, "output_scale_file"), folder)
    return ScaleSetup(
        name=tool.get("name") or "scaled",
        mass_kg=None if mass is None or mass[0] <= 0.0 else mass[0],
        model_file=_file(_text(gmm, "model_file"), folder),
        marker_set_file=_file(_text(gmm, "marker_set_file"), folder),
        marker_file=marker_file, scaling_order=order, measurements=tuple(measurements),
        manual=manual, time_range=time_range, preserve_mass_distribution=preserve,
        marker_placement=_placement(mp, folder, where, number),
        output_model_file=out_model, output_scale_file=out_scale, source=where)


def _placement(mp: ET.Element | None, folder: Path, where: str, number) -> MarkerPlacement | None:
    """The MarkerPlacer of a setup (None when it is absent or not applied)."""
    if mp is None or not _flag(_text(mp, "apply"), True):
        return None
    weights: dict[str, float] = {}
    tasks: dict[str, tuple[float | None, float]] = {}
    for t in mp.iter():
        if t.tag not in ("IKMarkerTask", "IKCoordinateTask") or not _flag(_text(t, "apply"),
                                                                         True):
            continue
        name = t.get("name", "")
        w = number(t, "weight", 1)
        weight = 1.0 if w is None else w[0]
        if t.tag == "IKMarkerTask":
            weights[name] = weight
            continue
        kind = _text(t, "value_type") or "default_value"
        if kind == "from_file":
            raise ScaleError(f"{where}: coordinate task {name!r} takes its value from a file "
                             "(from_file), which is not supported: give a manual_value")
        v = number(t, "value", 1)
        tasks[name] = (None if kind == "default_value" else (0.0 if v is None else v[0]), weight)
    tr = number(mp, "time_range", 2)
    return MarkerPlacement(
        marker_file=_file(_text(mp, "marker_file"), folder),
        time_range=None if tr is None else (tr[0], tr[1]), marker_weights=weights,
        coordinate_tasks=tasks, output_model_file=_file(_text(mp, "output_model_file"), folder),
        output_motion_file=_file(_text(mp, "output_motion_file"), folder),
        max_marker_movement=None if (mm := number(mp, "max_marker_movement", 1)) is None
        or mm[0] <= 0 else mm[0])


def _included(path: Path, tag: str, where: str) -> ET.Element:
    try:
        root = ET.parse(path).getroot()
    except (OSError, ET.ParseError) as exc:
        raise ScaleError(f"{where}: the {tag} file {str(path)!r} cannot be read ({exc})") from None
    el = root if root.tag == tag else root.find(f".//{tag}")
    if el is None:
        raise ScaleError(f"{path}: no <{tag}>")
    return el


# ----------------------------------------------------------------------------- the model's XML
def _fmt(v: Sequence[float]) -> str:
    return " ".join(repr(float(x)) for x in v)


def _vec(el: ET.Element, tag: str, where: str, n: int = 3) -> tuple[float, ...]:
    t = el.findtext(tag)
    try:
        vals = tuple(float(x) for x in (t or "").split())
    except ValueError:
        vals = ()
    if len(vals) != n:
        raise ScaleError(f"{where}: <{tag}> {t!r} is not {n} numbers")
    return vals


def _set(el: ET.Element, tag: str, values: Sequence[float]) -> None:
    child = el.find(tag)
    if child is None:
        child = ET.SubElement(el, tag)
    child.text = _fmt(values)


class _Frames:
    """The model's frames by path (bodies, the ground, offset frames) and their base bodies."""

    def __init__(self, model: ET.Element, source: str) -> None:
        self.source = source
        self.path_of: dict[int, str] = {}
        self.frames: dict[str, ET.Element] = {}
        self._walk(model, "")
        # (a model file may leave its <Ground> out, as OpenSim's reader and this one allow:
        # the ground is a frame all the same, of no attached geometry)
        self.frames.setdefault("/ground", ET.Element("Ground", name="ground"))
        self.by_name: dict[str, list[str]] = {}
        for p in self.frames:
            self.by_name.setdefault(p.rsplit("/", 1)[-1], []).append(p)

    def _walk(self, el: ET.Element, path: str) -> None:
        for c in el:
            if not isinstance(c.tag, str) or (not path and c.tag == "defaults"):
                continue
            name = c.get("name")
            p = path
            if name is not None and c.tag not in ("objects", "groups"):
                p = f"{path}/{name or c.tag.lower()}"
                self.path_of[id(c)] = p
                if c.tag in ("Body", "Ground", "PhysicalOffsetFrame"):
                    self.frames[p] = c
            self._walk(c, p)

    def resolve(self, ref: str, owner: ET.Element, where: str) -> str:
        """The frame path a socket ``ref`` of ``owner`` names (absolute, or relative to the
        owner's path; else the only frame of that name)."""
        ref = ref.strip()
        if ref.startswith("/"):
            full = ref
        else:
            full = self.path_of.get(id(owner), "") + "/" + ref
        parts: list[str] = []
        for s in full.split("/"):
            if s in ("", "."):
                continue
            if s == "..":
                if parts:
                    parts.pop()
            else:
                parts.append(s)
        full = "/" + "/".join(parts)
        if full in self.frames:
            return full
        hits = self.by_name.get(ref.rstrip("/").rsplit("/", 1)[-1], [])
        if len(hits) == 1:
            return hits[0]
        raise ScaleError(f"{self.source}: {where}: frame {ref!r} is not a frame of the model")

    def base(self, path: str, where: str) -> str:
        """The name of the body (or ``ground``) a frame is fixed to."""
        seen = set()
        el = self.frames[path]
        while el.tag == "PhysicalOffsetFrame":
            if path in seen:
                raise ScaleError(f"{self.source}: {where}: offset frames {sorted(seen)} form a "
                                 "loop")
            seen.add(path)
            parent = el.findtext("socket_parent")
            if parent is None:
                raise ScaleError(f"{self.source}: offset frame {path!r} has no socket_parent")
            path = self.resolve(parent, el, f"offset frame {path!r}")
            el = self.frames[path]
        return el.get("name") or el.tag.lower()

    def base_of_socket(self, el: ET.Element, tag: str, where: str) -> str:
        ref = el.findtext(tag)
        if ref is None:
            ref = el.findtext("body")  # (an OpenSim 3 marker)
        if ref is None or not ref.strip():
            raise ScaleError(f"{self.source}: {where}: no <{tag}>")
        return self.base(self.resolve(ref, el, where), where)


def _parts(model: ET.Element, *tags: str) -> list[ET.Element]:
    """The model's elements of ``tags`` (any, without tags), outside its ``<defaults>`` block
    (default objects, not parts of the model)."""
    out = []
    for c in model:
        if isinstance(c.tag, str) and c.tag != "defaults":
            out += [e for e in c.iter() if isinstance(e.tag, str) and (not tags or e.tag in tags)]
    return out


def _parse(text: str, source: str) -> ET.Element:
    parser = ET.XMLParser(target=ET.TreeBuilder(insert_comments=True))
    try:
        return ET.fromstring(xml_safe(text), parser=parser)
    except ET.ParseError as exc:
        raise ScaleError(f"{source}: not XML ({exc})") from None


def _model_of(root: ET.Element, source: str) -> ET.Element:
    model = root.find("Model") if root.tag == "OpenSimDocument" else root
    if model is None or model.tag != "Model":
        raise ScaleError(f"{source}: no <Model>")
    if model.find("JointSet") is None and any(True for _ in model.iter("Joint")):
        raise ScaleError(f"{source}: an OpenSim 3 model (joints inside bodies): open and save it "
                         "in OpenSim 4 first")
    units = (model.findtext("length_units") or "meters").strip()
    if units not in ("meters", "m"):
        raise ScaleError(f"{source}: length_units {units!r}: only models in meters are scaled")
    return model


def _update_markers(model: ET.Element, marker_set: Path, source: str) -> None:
    """OpenSim's ``updateMarkerSet``: each marker of the file replaces the model's of its name
    (or is added), at the end of the model's MarkerSet; an OpenSim 3 ``<body>`` becomes the
    socket ``/bodyset/<body>`` (``/ground``)."""
    try:
        root = ET.parse(marker_set).getroot()
    except (OSError, ET.ParseError) as exc:
        raise ScaleError(f"{source}: marker set {str(marker_set)!r} cannot be read ({exc})"
                         ) from None
    new = list(root.iter("Marker"))
    if not new:
        raise ScaleError(f"{marker_set}: no <Marker> in the marker set")
    mset = model.find("MarkerSet")
    if mset is None:
        mset = ET.SubElement(model, "MarkerSet", name="markerset")
    objects = mset.find("objects")
    if objects is None:
        objects = ET.SubElement(mset, "objects")
    by_name = {m.get("name"): m for m in objects.findall("Marker")}
    for m in new:
        m = copy.deepcopy(m)
        body = m.find("body")
        if body is not None and m.find("socket_parent_frame") is None:
            b = (body.text or "").strip()
            m.remove(body)
            sock = ET.Element("socket_parent_frame")
            sock.text = "/ground" if b == "ground" else f"/bodyset/{b}"
            m.insert(0, sock)
        old = by_name.get(m.get("name"))
        if old is not None:
            objects.remove(old)
        objects.append(m)


# ------------------------------------------------------------------------------- measurements
def _frame_range(t: np.ndarray, time_range: tuple[float, float] | None) -> tuple[int, int]:
    """OpenSim's frames of a time range (``MarkerData::findFrameRange``): from the last frame at
    or before its start to the first at or after its end (inclusive; every frame without a
    range)."""
    lo, hi = 0, len(t) - 1
    if time_range is not None and len(t):
        t0, t1 = time_range
        before = np.flatnonzero(t <= t0)
        lo = int(before[-1]) if before.size else 0
        after = np.flatnonzero(t[lo:] >= t1)
        hi = lo + int(after[0]) if after.size else len(t) - 1
    return lo, hi


def _static_trial(static: str | os.PathLike[str] | MarkerData | None, fallback: Path | None,
                  where: str) -> MarkerData:
    """The static trial as read, in its file's unit (``static``, else the setup's file)."""
    from fccf.motion.io import MarkerData

    if static is None:
        static = fallback
    if static is None:
        raise ScaleError(f"{where}: measurements and marker placement need a static trial "
                         "(marker_file)")
    if not isinstance(static, MarkerData):
        try:
            st = os.stat(static)
            static = _read_trial(str(static), (st.st_mtime_ns, st.st_size))
        except (OSError, FccfError) as exc:
            raise ScaleError(str(exc) if isinstance(exc, FccfError)
                             else f"{static}: cannot read ({exc.strerror})") from None
    return static


@functools.lru_cache(maxsize=4)
def _read_trial(path: str, stamp: tuple[int, int]) -> MarkerData:
    """A ``.trc`` read once per file version (``stamp``: its mtime and size): the scale step
    and the marker placement read the same static trial."""
    from fccf.motion.io import read_trc

    return read_trc(path)


def _experimental(setup: ScaleSetup, static: str | os.PathLike[str] | MarkerData | None
                  ) -> tuple[dict[str, np.ndarray], str]:
    """The static trial's marker positions ``{name: (k, 3)}`` m over its frames in the time
    range, and its name."""
    data = _static_trial(static, setup.marker_file, setup.source).to_metres()
    lo, hi = _frame_range(np.asarray(data.time, float), setup.time_range)
    return ({k: np.asarray(v, float)[lo:hi + 1] for k, v in data.positions.items()},
            data.source or "the static trial")


def _measure(setup: ScaleSetup, model_pos: Mapping[str, np.ndarray], source: str,
             static: str | os.PathLike[str] | MarkerData | None) -> list[MeasurementResult]:
    used = [m for m in setup.measurements if m.apply]
    exp: dict[str, np.ndarray] = {}
    trial = "the setup's distances"
    if used and setup.experimental is None:
        exp, trial = _experimental(setup, static)
    out = []
    for m in used:
        pairs = []
        why = "" if m.pairs else "it has no marker pairs"
        total = 0.0
        for a, b in m.pairs:
            miss = [x for x in (a, b) if x not in model_pos]
            if miss:
                why = f"marker {miss[0]!r} is not in the model {source}"
                break
            d_model = float(np.linalg.norm(model_pos[a] - model_pos[b]))
            if setup.experimental is not None:
                d = setup.experimental.get((a, b), setup.experimental.get((b, a)))
                if d is None:
                    why = f"no distance for the pair ({a}, {b}) in the setup"
                    break
                d_exp = float(d)
            else:
                miss = [x for x in (a, b) if x not in exp]
                if miss:
                    why = f"marker {miss[0]!r} is not in {trial}"
                    break
                dist = np.linalg.norm(exp[b] - exp[a], axis=1)
                bad = np.flatnonzero(~np.isfinite(dist))
                if bad.size or not dist.size:
                    why = (f"markers {a!r}, {b!r} have missing values in {trial} ({bad.size} of "
                           f"the {dist.size} frames of the time range)")
                    break
                d_exp = float(dist.mean())
            if not d_model > 0.0:
                why = f"markers {a!r} and {b!r} coincide in the model"
                break
            pairs.append((a, b, d_model, d_exp))
            total += d_exp / d_model
        factor = math.nan if why else total / len(pairs)
        out.append(MeasurementResult(m.name, tuple(pairs), factor, why))
    return out


# --------------------------------------------------------------------------------- scaling
def _mul(v: Sequence[float], s: Sequence[float]) -> tuple[float, ...]:
    return tuple(float(a) * float(b) for a, b in zip(v, s, strict=True))


def _wrap_function(holder: ET.Element, f: ET.Element, factor: float) -> None:
    """The function element ``f`` (a child of ``holder``) times ``factor``: a
    MultiplierFunction's scale multiplied, any other function wrapped in one (as OpenSim
    does)."""
    if f.tag == "MultiplierFunction":
        sc = f.find("scale")
        old = 1.0 if sc is None or not (sc.text or "").strip() else float(sc.text)
        _set(f, "scale", [old * factor])
        return
    i = list(holder).index(f)
    holder.remove(f)
    mf = ET.Element("MultiplierFunction", {} if f.get("name") is None else {"name": f.get("name")})
    inner = ET.SubElement(mf, "function")
    inner.append(f)
    sc = ET.SubElement(mf, "scale")
    sc.text = repr(float(factor))
    mf.tail = f.tail
    holder.insert(i, mf)


def _is_dof(f: ET.Element) -> bool:
    """A translation function that is a degree of freedom: ``LinearFunction`` with coefficients
    exactly ``1 0`` (OpenSim leaves it unscaled)."""
    if f.tag != "LinearFunction":
        return False
    try:
        c = [float(v) for v in (f.findtext("coefficients") or "").split()]
    except ValueError:
        return False
    return len(c) == 2 and c[0] == 1.0 and c[1] == 0.0


def _rot(el: ET.Element, where: str) -> np.ndarray:
    t = el.findtext("xyz_body_rotation")
    return body_fixed_xyz(_vec(el, "xyz_body_rotation", where) if t is not None else (0, 0, 0))


def _scale_wrap(w: ET.Element, s: Sequence[float], where: str) -> None:
    if w.find("translation") is not None:
        _set(w, "translation", _mul(_vec(w, "translation", where), s))
    if w.tag == "WrapSphere":
        _set(w, "radius", [_vec(w, "radius", where, 1)[0] * sum(s) / 3.0])
        return
    if w.tag not in ("WrapCylinder", "WrapEllipsoid", "WrapTorus"):
        return
    r = _rot(w, where)
    n = [float(np.linalg.norm(r[:, k] * np.asarray(s, float))) for k in range(3)]
    if w.tag == "WrapCylinder":
        _set(w, "radius", [_vec(w, "radius", where, 1)[0] * (n[0] + n[1]) * 0.5])
        _set(w, "length", [_vec(w, "length", where, 1)[0] * n[2]])
    elif w.tag == "WrapEllipsoid":
        _set(w, "dimensions", _mul(_vec(w, "dimensions", where), n))
    else:
        xy = (n[0] + n[1]) * 0.5
        for tag in ("inner_radius", "outer_radius"):
            _set(w, tag, [_vec(w, tag, where, 1)[0] * xy])


def _scale_geometry(frame: ET.Element, s: Sequence[float], where: str) -> None:
    ag = frame.find("attached_geometry")
    for g in ag if ag is not None else ():
        if isinstance(g.tag, str):
            old = _vec(g, "scale_factors", where) if g.find("scale_factors") is not None \
                else (1.0, 1.0, 1.0)
            _set(g, "scale_factors", _mul(old, s))


def _coordinate_joint(model: ET.Element, name: str) -> ET.Element | None:
    """The joint element whose coordinates include ``name`` (None when none does)."""
    for joint in _parts(model):
        coords = joint.find("coordinates") if joint.tag.endswith("Joint") else None
        if coords is not None and any(c.get("name") == name for c in coords):
            return joint
    return None


def _motion(om: object, coordinate: str) -> str | None:
    """A coordinate's motion type as the reader set it (OpenSim's rule,
    :func:`fccf.bodies.osim.parse_osim`; a coupler's dependent coordinate kept in
    ``coupler_functions``), None when the model did not read or has no such coordinate."""
    if om is None:
        return None
    coupled = getattr(om, "coupler_functions", {})
    if coordinate in coupled:
        return coupled[coordinate][1]
    c = om.coordinates.get(coordinate)
    return None if c is None else c.motion


def _inertia(el: ET.Element, s: Sequence[float], scale_mass: bool, where: str) -> None:
    """OpenSim's ``Body::scaleInertialProperties`` on a body element (module docstring)."""
    m0 = _vec(el, "mass", where, 1)[0]
    i6 = _vec(el, "inertia", where, 6)
    f = abs(s[0] * s[1] * s[2])
    m = m0 * f if scale_mass else m0
    if scale_mass:
        _set(el, "mass", [m])
    I = np.array([[i6[0], i6[3], i6[4]], [i6[3], i6[1], i6[5]], [i6[4], i6[5], i6[2]]])
    if m <= np.finfo(float).eps:
        I = I * 0.0
    elif _equal(s[0], s[1]) and _equal(s[1], s[2]):
        if scale_mass:
            I = I * f
        I = I * (s[0] * s[0])
    else:
        d = np.diag(I)
        axis = (0 if d[0] <= d[2] else 2) if d[0] <= d[1] else (1 if d[1] <= d[2] else 2)
        term = 2.0 * d[axis] / m0
        radius = math.sqrt(term) if term >= 0.0 else 0.0
        oa = 1 if axis == 0 else 0
        term = 12.0 * (d[oa] - 0.25 * m0 * radius * radius) / m0
        length = (math.sqrt(term) if term >= 0.0 else 0.0) * s[axis]
        others = [k for k in range(3) if k != axis]
        rad_sqr = radius * s[others[0]] * radius * s[others[1]]
        new = np.empty(3)
        new[others] = m * (length * length / 12.0 + 0.25 * rad_sqr)
        new[axis] = 0.5 * m * rad_sqr
        off = I.copy()
        for i in range(3):
            for j in range(3):
                if i != j:
                    off[i, j] *= s[i] * s[j] * (f if scale_mass else 1.0)
        I = off
        I[np.diag_indices(3)] = new
    _set(el, "inertia", [I[0, 0], I[1, 1], I[2, 2], I[0, 1], I[0, 2], I[1, 2]])


def _equal(a: float, b: float) -> bool:
    scale = max(abs(a), abs(b), 1.0)
    return abs(a - b) <= _EQUAL_RTOL * scale


def _read_model(text: str, source: str) -> object:
    """The model as the reader takes it (planar, else projected)."""
    try:
        return parse_osim(text, source=source)
    except ModelFileError:
        try:
            return parse_osim(text, source=source, planar="project")
        except FccfError as exc:
            raise ScaleError(str(exc)) from None


def _default_markers(text: str, source: str) -> dict[str, np.ndarray]:
    from fccf.bodies.modelik import ModelKinematics

    try:
        kin = ModelKinematics.from_osim(_read_model(text, source))
        return {k: v[0] for k, v in kin.marker_positions({}).items()}
    except FccfError as exc:
        raise ScaleError(str(exc)) from None


def _path_texts(model_root: ET.Element) -> tuple[str, list[str]]:
    """The model's document with its ForceSet swapped for one ``RigidTendonMuscle`` per
    post-scaled force (its GeometryPath, unit numbers): the document the muscle path reader
    takes to measure every path's length; and those forces' names. (The paths are the model's
    own elements, not copies: the swap is undone before returning.)"""
    model = model_root.find("Model") if model_root.tag == "OpenSimDocument" else model_root
    fs = model.find("ForceSet") if model is not None else None
    objects = fs.find("objects") if fs is not None else None
    if objects is None:
        return ET.tostring(model_root, encoding="unicode"), []
    swap = ET.Element("ForceSet", dict(fs.attrib))
    holder = ET.SubElement(swap, "objects")
    names = []
    for el in objects:
        gp = el.find("GeometryPath") if isinstance(el.tag, str) else None
        if gp is None or el.tag not in _POST_SCALED:
            continue
        mus = ET.SubElement(holder, "RigidTendonMuscle", name=el.get("name", ""))
        for tag, v in (("max_isometric_force", "1"), ("optimal_fiber_length", "1"),
                       ("tendon_slack_length", "0")):
            ET.SubElement(mus, tag).text = v
        mus.append(gp)
        names.append(el.get("name", ""))
    i = list(model).index(fs)
    model.remove(fs)
    model.insert(i, swap)
    try:
        return ET.tostring(model_root, encoding="unicode"), names
    finally:
        model.remove(swap)
        model.insert(i, fs)


def _pose_note(om: object) -> str:
    """What makes the default pose read here not OpenSim's: a projected model's coordinates
    held at 0 instead of their defaults, its rotations out of the plane dropped (constant, or
    coupled to a coordinate), its translations kept in the plane (``""`` when none)."""
    proj = getattr(om, "projection", None)
    if proj is None:
        return ""
    parts = []
    if proj.zeroed:
        parts.append("holds " + ", ".join(f"{c} (default {v:g})" for c, v in proj.zeroed.items())
                     + " at 0")
    if proj.dropped:
        parts.append("drops the rotations out of the plane "
                     + ", ".join(f"{c} ({v:.3g}°)" for c, v in proj.dropped.items()))
    if proj.flattened:
        parts.append("keeps in the plane the translations " + ", ".join(proj.flattened))
    if not parts:
        return ""
    return (f"the projection {'; '.join(parts)}: the default pose's marker distances and path "
            "lengths are taken in that pose, not in OpenSim's default pose (their factors and "
            "ratios differ from OpenSim's)")


def _path_lengths(root: ET.Element, source: str
                  ) -> tuple[dict[str, float], dict[str, str], object | None]:
    """Every post-scaled force's path length (m) in the default pose, why a path was not
    read (force -> message), and the model as read (None when it does not read)."""
    from fccf.bodies.osim import build_fccf_model
    from musclealloc.muscles.osim import OsimMusclePaths, read_osim_muscles

    text, names = _path_texts(root)
    try:  # (read without muscles too: the model as read says its default pose and motions)
        fm = build_fccf_model(_read_model(text, source))
    except FccfError as exc:  # (the geometry is scaled all the same: these lengths are not)
        why = f"its path is not read here: the model does not read ({str(exc).splitlines()[0]})"
        return {}, {n: why for n in names}, None
    if not names:
        return {}, {}, fm.osim
    failed: dict[str, str] = {}
    try:
        muscles = read_osim_muscles(fm)
    except FccfError:
        muscles = []
        for n in names:
            try:
                muscles += read_osim_muscles(fm, [n])
            except FccfError as exc:
                failed[n] = str(exc)
    if not muscles:
        return {}, failed, fm.osim
    paths = OsimMusclePaths(fm, muscles)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        lengths = paths.lengths({})[0]  # (one frame at the defaults)
    return ({m.name: float(v) for m, v in zip(muscles, lengths, strict=True)}, failed,
            fm.osim)


def _moving_markers(raw: MarkerData, lo: int, hi: int, threshold: float | None,
                    trial: str) -> str:
    """OpenSim's check of the averaged frames ``lo..hi`` of the trial as read (its file's
    unit): the markers whose extent along an axis exceeds ``threshold``, as a note (``""``)."""
    if threshold is None or threshold <= 0:
        return ""
    out = []
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)  # (a marker missing in every frame)
        for k, v in raw.positions.items():
            part = np.asarray(v, float)[lo:hi + 1]
            span = np.nanmax(part, axis=0) - np.nanmin(part, axis=0)
            worst = float(np.nanmax(span)) if np.isfinite(span).any() else 0.0
            if worst > threshold:
                out.append(f"{k} {worst:.4g}")
    if not out:
        return ""
    return (f"markers moving more than max_marker_movement {threshold:g} {raw.units} over the "
            f"static pose's frames of {trial}: " + ", ".join(out))


def _place_markers(root: ET.Element, mdl: ET.Element, setup: ScaleSetup,
                   static: str | os.PathLike[str] | MarkerData | None, source: str
                   ) -> PlacementResult:
    """OpenSim's MarkerPlacer on the scaled model (in place): the markers the trial lacks
    deleted; the static pose (the trial's rows within the time range, averaged) solved by the
    package's IK (:func:`fccf.bodies.modelik.inverse_kinematics`, with the setup's marker
    weights and coordinate tasks); each marker not ``fixed`` moved onto its measured place
    (OpenSim's frames of the range, averaged without missing values), in its body's frame."""
    from fccf.bodies.modelik import ModelKinematics, inverse_kinematics

    mp = setup.marker_placement
    assert mp is not None
    raw = _static_trial(static, mp.marker_file or setup.marker_file, setup.source)
    data = raw.to_metres()
    trial = data.source or "the static trial"
    t = np.asarray(data.time, float)
    rng = mp.time_range
    if rng is not None and len(t):  # (OpenSim clamps the range to the trial's times)
        rng = (max(rng[0], float(t[0])), min(rng[1], float(t[-1])))
    lo, hi = _frame_range(t, rng)
    rows = np.ones(len(t), bool) if rng is None else (t >= rng[0]) & (t <= rng[1])
    if not rows.any():
        raise ScaleError(f"{setup.source}: the marker placement's time range {mp.time_range} "
                         f"holds no frame of {trial}")
    moving = _moving_markers(raw, lo, hi, mp.max_marker_movement, trial)
    target, place = {}, {}
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)  # (a marker missing in every frame)
        for k, v in data.positions.items():
            v = np.asarray(v, float)
            target[k] = v[rows].mean(axis=0)
            place[k] = np.nanmean(v[lo:hi + 1], axis=0)
    mset = mdl.find("MarkerSet/objects")
    deleted = []
    for mk in list(mset) if mset is not None else ():
        if isinstance(mk.tag, str) and mk.get("name") not in data.positions:
            mset.remove(mk)
            deleted.append(mk.get("name", ""))
    text = ET.tostring(root, encoding="unicode")
    try:
        om = parse_osim(text, source=source)
    except ModelFileError as exc:
        return PlacementResult({}, math.nan, math.nan, "", (), tuple(deleted),
                               why_not=f"it needs a planar model (the package's IK is planar; "
                                       f"{exc})")
    try:
        kin = ModelKinematics.from_osim(om)
    except FccfError as exc:
        raise ScaleError(str(exc)) from None
    coords = om.coordinates
    tasks = {}
    for c, (v, w) in mp.coordinate_tasks.items():
        if c not in coords:
            raise ScaleError(f"{setup.source}: the marker placement's coordinate task {c!r} is "
                             f"no coordinate of {source} (OpenSim stops there too): set its "
                             "apply to false")
        tasks[c] = (coords[c].default_value if v is None else float(v), w)
    try:
        ik = inverse_kinematics(kin, {k: v[None] for k, v in target.items()},
                                dict(mp.marker_weights) or None, coordinate_tasks=tasks,
                                source=trial)
    except FccfError as exc:
        raise ScaleError(str(exc)) from None
    values = {c: v[:1] for c, v in ik.coordinates.items()}
    tf = kin.fccf.body_transforms(values)
    moved = []
    for mk in list(mset) if mset is not None else ():
        name = mk.get("name", "")
        if not isinstance(mk.tag, str) or _flag(_text(mk, "fixed"), False):
            continue
        x = place.get(name)
        if x is None or not np.all(np.isfinite(x)):
            continue
        body = kin.markers[name].body
        if body == "ground":
            loc = x
        else:
            o, a = tf[body]
            d = x[:2] - o[0]
            c, sn = math.cos(a[0]), math.sin(a[0])
            loc = np.array([c * d[0] + sn * d[1], -sn * d[0] + c * d[1],
                            x[2] - kin.z_origin[body]])
        _set(mk, "location", loc)
        moved.append(name)
    err = ik.marker_error_m.iloc[0]
    worst = str(err.idxmax()) if err.notna().any() else ""
    return PlacementResult({c: float(v[0]) for c, v in ik.coordinates.items()},
                           float(np.sqrt(np.nanmean(err.to_numpy() ** 2))),
                           float(np.nanmax(err.to_numpy())), worst, tuple(moved), tuple(deleted),
                           moving=moving)


def _scale_factors(setup: ScaleSetup, root: ET.Element, names: list[str], source: str,
                   static: str | os.PathLike[str] | MarkerData | None
                   ) -> tuple[dict[str, tuple[float, float, float]], list[MeasurementResult]]:
    """Every body's (and the ground's) factors after the setup's ``scaling_order`` steps, and
    the measurements taken (the module docstring)."""
    factors: dict[str, tuple[float, float, float]] = {"ground": (1.0, 1.0, 1.0)}
    factors.update({n: (1.0, 1.0, 1.0) for n in names})

    # (OpenSim skips a body the model does not have; so does this, and says so)
    unknown = sorted({f"{b!r} (measurement {m.name!r})" for m in setup.measurements
                      for b, _ in m.bodies if b not in factors}
                     | {f"{b!r} (manual scale)" for b in setup.manual if b not in factors})
    if unknown:
        warnings.warn(f"{setup.source}: bodies not in {source}, skipped: {', '.join(unknown)}",
                      ScaleWarning, stacklevel=3)
    results: list[MeasurementResult] = []
    for step in setup.scaling_order:
        if step == "manualScale":
            for b, s in setup.manual.items():
                if b in factors:
                    factors[b] = tuple(float(v) for v in s)  # type: ignore[assignment]
            continue
        pos = _default_markers(ET.tostring(root, encoding="unicode"), source)
        taken = _measure(setup, pos, source, static)
        results += taken
        by_name = {m.name: m for m in setup.measurements}
        for r in taken:
            if not r.used:
                warnings.warn(f"{setup.source}: measurement {r.name!r} not used: {r.why_not}",
                              ScaleWarning, stacklevel=3)
                continue
            for b, axes in by_name[r.name].bodies:
                if b not in factors:
                    continue
                f = list(factors[b])
                for a in axes.upper():
                    f[_AXES[a]] = r.factor
                factors[b] = tuple(f)  # type: ignore[assignment]
    return factors, results


def _scale_lengths(mdl: ET.Element, frames: _Frames,
                   factors: Mapping[str, tuple[float, float, float]], source: str,
                   om: object) -> list[str]:
    """Every length on each body times its factors (the module docstring's list), in place;
    ``om`` the model as read (the coupler constraints' motion types). Returns what was not
    scaled (a coupler constraint of a model that does not read here)."""
    kept = []

    def s_of(el: ET.Element, tag: str, where: str) -> tuple[float, float, float]:
        return factors[frames.base_of_socket(el, tag, where)]

    # every frame's attached geometry, the bodies' mass centres, the offset frames, the wraps
    for path, fr in frames.frames.items():
        base = frames.base(path, f"frame {path!r}")
        _scale_geometry(fr, factors[base], f"frame {path!r}")
        if fr.tag == "Body":
            _set(fr, "mass_center", _mul(_vec(fr, "mass_center", f"body {base!r}"),
                                          factors[base]))
        if fr.tag == "PhysicalOffsetFrame":
            s = s_of(fr, "socket_parent", f"offset frame {path!r}")
            _set(fr, "translation", _mul(_vec(fr, "translation", f"offset frame {path!r}"), s))
        for wset in fr.findall("WrapObjectSet"):
            for w in wset.iter():
                if isinstance(w.tag, str) and w.tag.startswith("Wrap") and w.tag != "WrapObjectSet":
                    _scale_wrap(w, factors[base], f"wrap object {w.get('name', '')!r}")
    for mk in _parts(mdl, "Marker"):
        where = f"marker {mk.get('name', '')!r}"
        _set(mk, "location", _mul(_vec(mk, "location", where),
                                  s_of(mk, "socket_parent_frame", where)))
    for pp in _parts(mdl, "PathPoint", "ConditionalPathPoint", "MovingPathPoint"):
        where = f"path point {pp.get('name', '')!r}"
        s = s_of(pp, "socket_parent_frame", where)
        if pp.tag != "MovingPathPoint":
            _set(pp, "location", _mul(_vec(pp, "location", where), s))
            continue
        for k, ax in enumerate("xyz"):
            holder = pp.find(f"{ax}_location")
            funcs = [] if holder is None else [c for c in holder if isinstance(c.tag, str)]
            if (pp.findtext(f"socket_{ax}_coordinate") or "").strip() and funcs:
                _wrap_function(holder, funcs[0], s[k])
    for joint in _parts(mdl, "CustomJoint"):
        where = f"joint {joint.get('name', '')!r}"
        s = np.asarray(s_of(joint, "socket_parent_frame", where))
        for ax in joint.iter("TransformAxis"):
            funcs = [c for c in ax if isinstance(c.tag, str) and c.tag not in ("coordinates",
                                                                                "axis")]
            if (ax.get("name", "").startswith("translation") and funcs
                    and not _is_dof(funcs[0])):
                axis = np.abs(np.asarray(_vec(ax, "axis", where), float))
                _wrap_function(ax, funcs[0], float(axis @ s))
    for cc in _parts(mdl, "CoordinateCouplerConstraint"):
        where = f"constraint {cc.get('name', '')!r}"
        dep = (cc.findtext("dependent_coordinate_name") or "").strip()
        joint = _coordinate_joint(mdl, dep)
        motion = _motion(om, dep)
        if joint is not None and motion is None:
            kept.append(f"{cc.get('name', '')}: its dependent coordinate's motion is not known "
                        "here (the model does not read): its scale_factor kept")
        if joint is None or motion != "translational":
            continue
        s = s_of(joint, "socket_parent_frame", where)
        if s[0] != s[1] or s[0] != s[2]:
            raise ScaleError(f"{source}: {where}: its dependent coordinate {dep!r} translates "
                             "and its joint's parent is scaled non-uniformly (OpenSim refuses "
                             "it too)")
        old = cc.findtext("scale_factor")
        _set(cc, "scale_factor", [(1.0 if old is None else float(old)) * s[0]])
    return kept


def _scale_masses(bodies: list[ET.Element], factors: Mapping[str, tuple[float, float, float]],
                  setup: ScaleSetup) -> float:
    """Each body's inertia (and its mass by volume, without ``preserve_mass_distribution``),
    then every mass and inertia to the subject's mass; the model's total mass (kg)."""
    def mass(b: ET.Element) -> float:
        return _vec(b, "mass", f"body {b.get('name', '')!r}", 1)[0]

    for b in bodies:
        _inertia(b, factors[b.get("name", "")], not setup.preserve_mass_distribution,
                 f"body {b.get('name', '')!r}")
    total = sum(mass(b) for b in bodies)
    if setup.mass_kg is not None and total > 0.0:
        k = setup.mass_kg / total
        for b in bodies:
            _set(b, "mass", [mass(b) * k])
            _set(b, "inertia", [v * k for v in _vec(b, "inertia", f"body {b.get('name', '')!r}",
                                                    6)])
        total = sum(mass(b) for b in bodies)
    return float(total)


def scale_model(
    model: str | os.PathLike[str] | None,
    setup: ScaleSetup,
    *,
    static: str | os.PathLike[str] | MarkerData | None = None,
) -> ScaledModel:
    """Scale a generic OpenSim model to a subject (see the module docstring for the rules).

    Args:
        model: the generic ``.osim`` (a path, or the XML text itself); None takes the setup's
            ``model_file``.
        setup: what to scale and how.
        static: the static trial (a ``.trc`` path or :class:`fccf.motion.io.MarkerData`); None
            takes the setup's ``marker_file``.

    Returns:
        The scaled model; :attr:`ScaledModel.complete` says whether every measurement was used
        and every path scaled (warnings name what was not).

    Raises:
        ScaleError: a model or marker set that cannot be read, a body the setup names that the
            model does not have, a static trial that cannot be read, nothing left to measure.
    """
    if model is None:
        model = setup.model_file
    if model is None:
        raise ScaleError(f"{setup.source}: no model (model_file) to scale")
    if isinstance(model, str) and model.lstrip().startswith("<"):
        text, source = model, "<model text>"
    else:
        source = str(model)
        try:
            text = Path(model).read_text(encoding="utf-8")
        except OSError as exc:
            raise ScaleError(f"{source}: cannot read ({exc.strerror})") from None
    root = _parse(text, source)
    mdl = _model_of(root, source)
    if setup.marker_set_file is not None:
        _update_markers(mdl, setup.marker_set_file, source)
    fs = mdl.find("ForceSet")
    if fs is not None:  # the file's default objects, as OpenSim reads them
        merge_defaults(fs, mdl.find("defaults"))
    bodies = _parts(mdl, "Body")
    factors, results = _scale_factors(setup, root, [b.get("name", "") for b in bodies], source,
                                      static)
    before, failed, om = _path_lengths(root, source)
    kept = _scale_lengths(mdl, _Frames(mdl, source), factors, source, om)
    total = _scale_masses(bodies, factors, setup)
    # the path lengths' ratios
    after, failed_after, _ = _path_lengths(root, source)
    failed.update(failed_after)
    ratios: dict[str, float] = {}
    not_scaled = [f"{n}: {why}" for n, why in failed.items()] + kept
    for el in fs.find("objects") if fs is not None and fs.find("objects") is not None else ():
        name = el.get("name", "") if isinstance(el.tag, str) else ""
        tags = _POST_SCALED.get(el.tag) if isinstance(el.tag, str) else None
        if tags is None or name in failed or name not in before:
            continue
        if not before[name] > 0.0:
            continue
        r = after[name] / before[name]
        ratios[name] = r
        for tag in tags:
            if el.find(tag) is None:
                not_scaled.append(f"{name}: no <{tag}> to scale (its default kept)")
                continue
            _set(el, tag, [_vec(el, tag, f"force {name!r}", 1)[0] * r])
    if not_scaled:  # (one warning: a model whose paths do not read has one line per force)
        more = f" (and {len(not_scaled) - 5} more)" if len(not_scaled) > 5 else ""
        warnings.warn(f"{source}: lengths not scaled ({len(not_scaled)}): "
                      + "; ".join(not_scaled[:5]) + more, ScaleWarning, stacklevel=2)
    mdl.set("name", setup.name)
    notes = [n for n in (_pose_note(om),) if n]
    for n in notes:
        warnings.warn(f"{source}: {n}", ScaleWarning, stacklevel=2)
    placed = None
    scaled_only = None
    if setup.marker_placement is not None:
        scaled_only = xml_restored('<?xml version="1.0" encoding="UTF-8" ?>\n'
                                   + ET.tostring(root, encoding="unicode"), text)
        placed = _place_markers(root, mdl, setup, static, source)
        if placed.moving:
            notes.append(placed.moving)
            warnings.warn(f"{source}: {placed.moving}", ScaleWarning, stacklevel=2)
        if placed.why_not:
            not_scaled.append(f"marker placement: {placed.why_not}")
            warnings.warn(f"{source}: marker placement not done: {placed.why_not}",
                          ScaleWarning, stacklevel=2)
    out = xml_restored('<?xml version="1.0" encoding="UTF-8" ?>\n'
                       + ET.tostring(root, encoding="unicode"), text)
    return ScaledModel(text=out, factors=factors, measurements=results, length_ratios=ratios,
                       not_scaled=not_scaled, mass_kg=total, placement=placed, notes=notes,
                       scaled_only_text=scaled_only,
                       _root=root)


def pendulum_text(length_m: float = 1.0, mass_kg: float = 2.0) -> str:
    """A one-body OpenSim model for examples and tests: a rod of ``length_m`` hanging from a pin
    at the ground's origin (its mass centre at mid-length, a thin-rod inertia), markers
    ``pivot`` at the pin and ``tip`` at its end, and a Thelen muscle from the ground 0.2 m
    beside the pin to the rod's tip.

    Args:
        length_m: the rod's length (m).
        mass_kg: its mass (kg).
    """
    L, m = float(length_m), float(mass_kg)
    i = m * L * L / 12.0
    return f"""<?xml version="1.0" encoding="UTF-8" ?>
<OpenSimDocument Version="40000">
<Model name="pendulum">
<gravity>0 -9.8066 0</gravity>
<Ground name="ground"/>
<BodySet name="bodyset"><objects>
<Body name="rod"><mass>{m!r}</mass><mass_center>0 {-L / 2!r} 0</mass_center>
<inertia>{i!r} {1e-6 * m!r} {i!r} 0 0 0</inertia></Body>
</objects></BodySet>
<JointSet name="jointset"><objects>
<PinJoint name="pin"><socket_parent_frame>ground_offset</socket_parent_frame>
<socket_child_frame>rod_offset</socket_child_frame>
<coordinates><Coordinate name="angle"><default_value>0</default_value>
<range>-3.14 3.14</range></Coordinate></coordinates>
<frames>
<PhysicalOffsetFrame name="ground_offset"><socket_parent>/ground</socket_parent>
<translation>0 0 0</translation><orientation>0 0 0</orientation></PhysicalOffsetFrame>
<PhysicalOffsetFrame name="rod_offset"><socket_parent>/bodyset/rod</socket_parent>
<translation>0 0 0</translation><orientation>0 0 0</orientation></PhysicalOffsetFrame>
</frames></PinJoint>
</objects></JointSet>
<ForceSet name="forceset"><objects>
<Thelen2003Muscle name="flexor"><max_isometric_force>1000</max_isometric_force>
<optimal_fiber_length>0.3</optimal_fiber_length><tendon_slack_length>0.5</tendon_slack_length>
<GeometryPath name="path"><PathPointSet><objects>
<PathPoint name="origin"><socket_parent_frame>/ground</socket_parent_frame>
<location>0.2 0 0</location></PathPoint>
<PathPoint name="insertion"><socket_parent_frame>/bodyset/rod</socket_parent_frame>
<location>0 {-L!r} 0</location></PathPoint>
</objects></PathPointSet></GeometryPath></Thelen2003Muscle>
</objects></ForceSet>
<MarkerSet name="markerset"><objects>
<Marker name="pivot"><socket_parent_frame>/bodyset/rod</socket_parent_frame>
<location>0 0 0</location></Marker>
<Marker name="tip"><socket_parent_frame>/bodyset/rod</socket_parent_frame>
<location>0 {-L!r} 0</location></Marker>
</objects></MarkerSet>
</Model>
</OpenSimDocument>
"""

