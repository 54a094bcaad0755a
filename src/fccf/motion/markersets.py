"""Marker sets for :mod:`fccf.motion.jointcentres`: presets and user mappings in TOML.

A marker set maps anatomical **roles** (:data:`ROLES`: ``asis_r``, ``epicondyle_med_l``, ...) to
the labels of a lab's markers, lists the tracking **clusters** of the segments (:data:`SEGMENTS`)
and holds the subject measurements some methods need. File format (all tables optional in a user
file that names a ``base``)::

    name = "my_lab"
    base = "plugin_gait_lower"          # start from a preset (or another file's path)
    hip_method = "harrington"           # harrington | bell | davis
    knee_method = "epicondyles"         # epicondyles | chord (fccf.motion.jointcentres.chord_point)
    ankle_method = "malleoli"           # malleoli | chord
    [markers]                           # role -> marker label
    epicondyle_med_r = "RKNM"
    [clusters]                          # segment -> >= 3 marker labels or computed centres
    thigh_r = ["RTHI", "RKNE", "hip_r"] [subject]                           # m
    leg_length_m = 0.92
    [model_markers]                     # role -> the OpenSim model's marker at that landmark
    heel_r = "R.Heel"                   # (where the model's name is not the lab's label)

``[model_markers]`` names the scaled OpenSim model's marker at a role's landmark when the model's
``MarkerSet`` calls it otherwise than the lab's label: the ``.osim`` segment parameters' foot
frame (:func:`fccf.gait.lab.segment_parameters_from_osim`, the model's heel → toe line) and the
posed model's heel and toe (``foot_markers``) take it (:meth:`MarkerSet.model_marker`), and the
model's IK and model calibration pair the role's marker with the model's under it. A role not
listed is looked up in the model by the lab's label.

Presets (``src/fccf/data/markersets/``, :data:`PRESETS`): ``opensim_gait10dof18musc`` (the
markers of OpenSim's ``subject01_static.trc`` / ``subject01_walk.trc``) and ``plugin_gait_lower``
(Vicon Plug-in Gait lower body labels; Davis hip; chord-function knee and ankle, not checked
against Vicon output — see ``docs/jointcentres.md``). A set that cannot give a landmark a
requested joint centre needs is a :class:`~fccf.exceptions.DataError` naming the landmark and
the markers it needs (:meth:`MarkerSet.require`).
"""

from __future__ import annotations

import math
import os
import tomllib
from collections.abc import Collection, Mapping, Sequence
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path
from typing import TypeVar

from fccf.exceptions import DataError

T = TypeVar("T")

__all__ = ["ROLES", "SEGMENTS", "SUBJECT_MEASUREMENTS", "PRESETS", "KNEE_METHODS",
           "ANKLE_METHODS", "MarkerSet", "load_marker_set", "segment_of"]

#: Segments that may carry a cluster.
SEGMENTS: tuple[str, ...] = (
    "pelvis", "thigh_r", "shank_r", "foot_r", "thigh_l", "shank_l", "foot_l",
)

#: Anatomical roles -> (segment, description).
ROLES: dict[str, tuple[str, str]] = {
    "asis_r": ("pelvis", "right anterior superior iliac spine"),
    "asis_l": ("pelvis", "left anterior superior iliac spine"),
    "psis_r": ("pelvis", "right posterior superior iliac spine"),
    "psis_l": ("pelvis", "left posterior superior iliac spine"),
    "sacrum": ("pelvis", "sacral marker (mid-PSIS)"),
}
for _s, _side in (("r", "right"), ("l", "left")):
    ROLES.update({
        f"epicondyle_lat_{_s}": (f"thigh_{_s}", f"{_side} lateral femoral epicondyle"),
        f"epicondyle_med_{_s}": (f"thigh_{_s}", f"{_side} medial femoral epicondyle"),
        f"malleolus_lat_{_s}": (f"shank_{_s}", f"{_side} lateral malleolus"),
        f"malleolus_med_{_s}": (f"shank_{_s}", f"{_side} medial malleolus"),
        f"heel_{_s}": (f"foot_{_s}", f"{_side} heel (calcaneus)"),
        f"toe_{_s}": (f"foot_{_s}", f"{_side} toe"),
        f"thigh_wand_{_s}": (f"thigh_{_s}", f"{_side} thigh wand marker (Plug-in Gait THI)"),
        f"tibia_wand_{_s}": (f"shank_{_s}", f"{_side} tibia wand marker (Plug-in Gait TIB)"),
    })

#: Knee and ankle centre methods: mid-point of the medial and lateral landmarks, or the chord
#: function (:func:`fccf.motion.jointcentres.chord_point`).
KNEE_METHODS: tuple[str, ...] = ("epicondyles", "chord")
ANKLE_METHODS: tuple[str, ...] = ("malleoli", "chord")

#: Subject measurements a marker set may hold (m).
SUBJECT_MEASUREMENTS: tuple[str, ...] = (
    "leg_length_m",
    "asis_trochanter_distance_m",
    "marker_diameter_m",
    "knee_width_m",
    "ankle_width_m",
)

#: Marker-set presets shipped in ``fccf/data/markersets``.
PRESETS: tuple[str, ...] = ("opensim_gait10dof18musc", "plugin_gait_lower")

_CENTRE_NAMES = ("hip_r", "hip_l", "knee_r", "knee_l", "ankle_r", "ankle_l")


def segment_of(role: str) -> str:
    """Segment carrying a landmark role (``"epicondyle_med_r"`` -> ``"thigh_r"``)."""
    try:
        return ROLES[role][0]
    except KeyError:
        raise DataError(f"unknown landmark role {role!r}; valid: {', '.join(ROLES)}") from None


@dataclass(frozen=True, eq=False)
class MarkerSet:
    """A marker set (module docstring).

    Attributes:
        name: its name.
        markers: role -> marker label.
        clusters: segment -> tracking marker labels (or computed centres such as ``"hip_r"``).
        hip_method: default hip regression (:data:`fccf.motion.jointcentres.HIP_METHODS`).
        knee_method, ankle_method: :data:`KNEE_METHODS`, :data:`ANKLE_METHODS`.
        subject: subject measurements, m (:data:`SUBJECT_MEASUREMENTS`).
        description, source: free text; where the definition came from.
        notes: what the set cannot do (e.g. Plug-in Gait's chord function), quoted in errors.
        model_markers: role -> the OpenSim model's marker name at that landmark, where it is not
            the lab's label (``[model_markers]``, module docstring).
    """

    name: str
    markers: dict[str, str]
    clusters: dict[str, tuple[str, ...]]
    hip_method: str = "harrington"
    knee_method: str = "epicondyles"
    ankle_method: str = "malleoli"
    subject: dict[str, float] = field(default_factory=dict)
    description: str = ""
    source: str = ""
    notes: str = ""
    model_markers: dict[str, str] = field(default_factory=dict)

    def model_marker(self, role: str) -> str | None:
        """The model's marker name of a role: ``[model_markers]``, else the lab's label (None:
        the set maps neither)."""
        return self.model_markers.get(role, self.markers.get(role))

    def under_model_names(self, trial: Mapping[str, T], model: Collection[str]) -> dict[str, T]:
        """``trial`` (label -> positions) with each role's label renamed to its
        ``[model_markers]`` name where the label is no marker of the ``model`` and the model's
        name is no trial label (an OpenSim model's markers pair with the trial's by name: its IK,
        its calibration); the trial's order kept."""
        rename = {self.markers[r]: m for r, m in self.model_markers.items()
                  if r in self.markers and self.markers[r] not in model and m not in trial}
        return {rename.get(k, k): v for k, v in trial.items()} if rename else dict(trial)

    def _needs(self, centre: str, roles: Sequence[str], why: str) -> None:
        absent = [r for r in roles if r not in self.markers]
        if absent:
            have = ", ".join(f"{r}={self.markers[r]!r}" for r in roles if r in self.markers)
            note = f" ({self.notes})" if self.notes else ""
            raise DataError(
                f"marker set {self.name!r} cannot give landmark {absent[0]!r} "
                f"({ROLES[absent[0]][1]}) for the {centre} centre ({why}): it needs markers for "
                f"{' and '.join(roles)}; the set maps {have or 'none of them'}{note}"
            )

    def require(self, centres: Sequence[str], *, hip_method: str | None = None) -> None:
        """Check that the set can give every landmark the ``centres`` need.

        Raises:
            DataError: naming the landmark, the centre and the markers it needs.
        """
        method = hip_method or self.hip_method
        for c in centres:
            if c not in _CENTRE_NAMES:
                raise DataError(f"unknown joint centre {c!r}; valid: {', '.join(_CENTRE_NAMES)}")
            side = c[-1]
            if c.startswith("hip"):
                back = ["sacrum"] if "sacrum" in self.markers else ["psis_r", "psis_l"]
                self._needs(c, ["asis_r", "asis_l", *back], f"{method} regression on the pelvis")
                if method == "davis" and "leg_length_m" not in self.subject:
                    raise DataError(
                        f"marker set {self.name!r}: the davis hip regression for {c} needs the "
                        "subject measurement leg_length_m ([subject] table)"
                    )
                if "pelvis" not in self.clusters:
                    raise DataError(
                        f"marker set {self.name!r}: the {c} centre needs a 'pelvis' cluster"
                    )
            else:
                knee = c.startswith("knee")
                if (self.knee_method if knee else self.ankle_method) == "chord":
                    wand = f"{'thigh' if knee else 'tibia'}_wand_{side}"
                    lat = f"{'epicondyle' if knee else 'malleolus'}_lat_{side}"
                    self._needs(c, [lat, wand], "chord function")
                    width = f"{'knee' if knee else 'ankle'}_width_m"
                    if width not in self.subject:
                        raise DataError(
                            f"marker set {self.name!r}: the chord-function {c} centre needs the "
                            f"subject measurement {width} ([subject] table)"
                        )
                elif knee:
                    self._needs(
                        c, [f"epicondyle_lat_{side}", f"epicondyle_med_{side}"],
                        "midpoint of the femoral epicondyles",
                    )
                else:
                    self._needs(
                        c, [f"malleolus_lat_{side}", f"malleolus_med_{side}"],
                        "midpoint of the malleoli",
                    )


def _preset_text(name: str) -> str:
    resource = resources.files("fccf").joinpath("data", "markersets", f"{name}.toml")
    try:
        return resource.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise DataError(f"package data file fccf/data/markersets/{name}.toml missing") from None


def _parse(text: str, source: str) -> dict:
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise DataError(f"{source}: invalid TOML ({exc})") from None


def _merge(base: dict, over: dict) -> dict:
    out = dict(base)
    for key, value in over.items():
        if key in ("markers", "clusters", "subject", "model_markers") and isinstance(value,
                                                                                   dict):
            out[key] = {**base.get(key, {}), **value}
        else:
            out[key] = value
    return out


def _document(spec: str | os.PathLike[str], depth: int = 0) -> tuple[dict, str]:
    if depth > 5:
        raise DataError(f"{spec}: marker-set 'base' chain deeper than 5 files")
    text_spec = str(spec)
    if text_spec in PRESETS:
        doc, source = _parse(_preset_text(text_spec), f"preset {text_spec!r}"), text_spec
    else:
        path = Path(spec)
        if not path.is_file():
            raise DataError(
                f"marker set {text_spec!r}: neither a preset ({', '.join(PRESETS)}) nor a file"
            )
        doc = _parse(path.read_text(encoding="utf-8"), str(path))
        source = str(path)
        base = doc.pop("base", None)
        if base is not None:
            base_spec = base if base in PRESETS else str(path.parent / base)
            base_doc, _ = _document(base_spec, depth + 1)
            doc = _merge(base_doc, doc)
    return doc, source


def load_marker_set(
    spec: str | os.PathLike[str] | None = None,
    *,
    overrides: Mapping[str, object] | None = None,
) -> MarkerSet:
    """A preset by name, or a user TOML file (optionally ``base = "<preset or file>"``).

    Args:
        spec: preset name (:data:`PRESETS`) or path; ``None`` = ``"opensim_gait10dof18musc"``.
        overrides: a document merged last (same keys as the file: ``markers``, ``clusters``,
            ``subject``, ``model_markers``, ``hip_method``, ``name``), e.g.
            ``{"subject": {"leg_length_m": 0.9}}``.

    Raises:
        DataError: unknown preset/file, invalid TOML, unknown role/segment/measurement key (named
            with the file), a cluster that is not a list of >= 3 names, a non-positive measure.
    """
    doc, source = _document("opensim_gait10dof18musc" if spec is None else spec)
    if overrides:
        doc = _merge(doc, dict(overrides))
    known = {"name", "description", "source", "hip_method", "knee_method", "ankle_method",
             "markers", "clusters", "subject", "notes", "model_markers"}
    extra = sorted(set(doc) - known)
    if extra:
        raise DataError(f"{source}: unknown key(s) {extra}; valid: {', '.join(sorted(known))}")
    markers = doc.get("markers", {})
    bad = sorted(set(markers) - set(ROLES))
    if bad:
        raise DataError(f"{source}: [markers]: unknown role(s) {bad}; valid: {', '.join(ROLES)}")
    for role, labels in markers.items():
        if not isinstance(labels, str) or not labels.strip():
            raise DataError(f"{source}: [markers] {role}: a marker label (string) is required")
    model_markers = doc.get("model_markers", {})
    if not isinstance(model_markers, dict):
        raise DataError(f"{source}: model_markers must be a table ([model_markers] role = "
                        '"model marker name")')
    bad = sorted(set(model_markers) - set(ROLES))
    if bad:
        raise DataError(f"{source}: [model_markers]: unknown role(s) {bad}; valid: "
                        f"{', '.join(ROLES)}")
    for role, name in model_markers.items():
        if not isinstance(name, str) or not name.strip():
            raise DataError(f"{source}: [model_markers] {role}: the model's marker name (a "
                            "string) is required")
    clusters: dict[str, tuple[str, ...]] = {}
    for seg, names in doc.get("clusters", {}).items():
        if seg not in SEGMENTS:
            raise DataError(
                f"{source}: [clusters]: unknown segment {seg!r}; valid: {', '.join(SEGMENTS)}"
            )
        if (
            not isinstance(names, list)
            or len(names) < 3
            or not all(isinstance(n, str) for n in names)
        ):
            raise DataError(
                f"{source}: [clusters] {seg}: a list of >= 3 marker labels is required"
            )
        clusters[seg] = tuple(names)
    subject: dict[str, float] = {}
    for key, value in doc.get("subject", {}).items():
        if key not in SUBJECT_MEASUREMENTS:
            raise DataError(
                f"{source}: [subject]: unknown measurement {key!r}; valid: "
                f"{', '.join(SUBJECT_MEASUREMENTS)}"
            )
        if isinstance(value, bool) or not isinstance(value, int | float) or not (
            math.isfinite(float(value)) and float(value) >= 0
        ):
            raise DataError(f"{source}: [subject] {key}: a length >= 0 in m is required")
        subject[key] = float(value)
    from fccf.motion.jointcentres import HIP_METHODS

    method = doc.get("hip_method", "harrington")
    if method not in HIP_METHODS:
        raise DataError(
            f"{source}: hip_method {method!r} unknown; valid: {', '.join(HIP_METHODS)}"
        )
    methods = {}
    for key, valid in (("knee_method", KNEE_METHODS), ("ankle_method", ANKLE_METHODS)):
        methods[key] = doc.get(key, valid[0])
        if methods[key] not in valid:
            raise DataError(
                f"{source}: {key} {methods[key]!r} unknown; valid: {', '.join(valid)}"
            )
    return MarkerSet(
        **methods,
        name=str(doc.get("name", Path(str(spec)).stem if spec else "opensim_gait10dof18musc")),
        markers=dict(markers),
        clusters=clusters,
        hip_method=method,
        subject=subject,
        description=str(doc.get("description", "")),
        source=str(doc.get("source", source)),
        notes=str(doc.get("notes", "")),
        model_markers=dict(model_markers),
    )
