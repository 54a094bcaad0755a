"""Muscle sets: muscle parameters plus planar path points in the model's segment frames.

A path point is stored in the frame of a segment of the human model, as defined in
``docs/conventions.md``: ``d`` (m) along the segment from its reference origin (the proximal joint
centre), distal positive, and ``n`` (m) anterior of the segment axis; for the foot, ``d`` is forward
and ``n`` up from the ankle joint centre. A body-fixed point then has local coordinates
``ξ = ξ_origin + d``, ``η = η_origin + n`` (see :mod:`fccf.engine.body`).

A point may also carry ``w`` (m), its **out-of-plane** offset (to the right of the sagittal plane,
OpenSim's z, measured from the plane of the segments' reference origins): under planar motion it is
constant, so a straight segment between two points has the 3-D length ``sqrt(|Δp|² + Δw²)`` (equal
to OpenSim's 3-D path length, :mod:`musclealloc.muscles.paths`); ``w = 0`` (the default) is the
sagittal projection.

A point may carry a :class:`PathCondition`: it is part of the path only while the named joint's
*anatomical* angle (rad; hip flexion, knee flexion, ankle dorsiflexion, positive as in
``docs/conventions.md``) lies in ``[lower, upper]`` (inclusive, as OpenSim's ConditionalPathPoint).
Joint names refer to the muscle's own side.

Built-in sets (see :func:`available_muscle_sets`):

* ``"gait2392_ankle"`` — the 12 muscles spanning the ankle of OpenSim's gait2392 model (Delp et al.
  1990 lineage), derived through :func:`muscle_set_from_osim` (the sagittal projection of
  :mod:`fccf.bodies.osim`) with their out-of-plane offsets ``w``; data file and derivation in
  ``musclealloc/data/muscles/`` (``SOURCES.md``). Right side by default; the left side
  (``side="l"``) has the same planar coordinates (the model is sagittal) and names ending ``_l``.

Files (:func:`read_muscle_set`, :func:`write_muscle_set`) are TOML or CSV with one schema:

TOML::

    name = "my_set"                      # optional (default: file stem)
    side = "r"                           # optional
    source = "where the numbers come from"   # optional
    [segment_lengths_m]                  # lengths of the segments the coordinates refer to
    thigh = 0.396                        # (needed only for scaling)
    [[muscles]]
    name = "soleus_r"
    group = "plantarflexor"              # optional
    max_isometric_force_N = 3549.0
    optimal_fiber_length_m = 0.05
    tendon_slack_length_m = 0.25
    pennation_at_optimal_rad = 0.436332
    max_contraction_velocity_lo_per_s = 10.0     # optional, default 10
    path = [
      { segment = "leg", d_m = 0.1533, n_m = -0.0024 },
      { segment = "foot", d_m = -0.0488, n_m = -0.0110 },
    ]
    # optional out-of-plane offset per point: w_m = 0.0071 (default 0)
    # a conditional point: condition = { joint = "knee", lower_rad = -0.17, upper_rad = 0.79 }

CSV: one row per path point, in path order, columns ``muscle, group, max_isometric_force_N,
optimal_fiber_length_m, tendon_slack_length_m, pennation_at_optimal_rad,
max_contraction_velocity_lo_per_s, segment, d_m, n_m, condition_joint, condition_lower_rad,
condition_upper_rad`` and an optional ``w_m`` (written only when a point has ``w ≠ 0``). The
parameter columns are given on a muscle's first row and may be left
blank (or repeated identically) on its other rows. Lines before the header of the form
``# key: value`` carry ``name``, ``side``, ``source`` and ``segment_length_m.<segment>``; other
``#`` lines are comments.

Errors in files raise :class:`~musclealloc.exceptions.MuscleSetError` naming the file, the muscle
and the field.
"""

from __future__ import annotations

import csv
import difflib
import io
import json
import math
import tomllib
from collections.abc import Callable, Iterable, Iterator, Mapping, Sequence
from dataclasses import dataclass, field, replace
from importlib import resources
from pathlib import Path
from typing import Any, NamedTuple

import numpy as np
from numpy.typing import ArrayLike

from fccf.bodies.anthropometry import SEGMENTS as _ANTHRO_SEGMENTS
from musclealloc.exceptions import MuscleError, MuscleSetError
from musclealloc.muscles.mtu import MuscleParameters

__all__ = [
    "SEGMENTS",
    "JOINTS",
    "MUSCLE_GROUPS",
    "PathCondition",
    "PathPointDef",
    "MuscleDefinition",
    "MuscleSet",
    "load_muscle_set",
    "read_muscle_set",
    "write_muscle_set",
    "scale_muscle_set",
    "generic_segment_lengths",
    "segment_scale_factors",
    "register_muscle_set",
    "available_muscle_sets",
    "muscle_set_from_osim",
    "GAIT2392_OSIM",
]

SEGMENTS: tuple[str, ...] = _ANTHRO_SEGMENTS
"""Segment names of the human model (``docs/conventions.md``), as in
:mod:`fccf.bodies.anthropometry`."""

JOINTS: tuple[str, ...] = ("hip", "knee", "ankle", "shoulder", "elbow", "wrist", "neck", "lumbar")
"""Joint names a :class:`PathCondition` may refer to."""

MUSCLE_GROUPS: tuple[str, ...] = ("plantarflexor", "dorsiflexor")
"""Functional groups used by the built-in ankle set (method paper, Results); files may use
other labels."""


def _finite(value: Any) -> float:
    if isinstance(value, bool):
        raise TypeError
    v = float(value)
    if not math.isfinite(v):
        raise ValueError
    return v


class PathCondition(NamedTuple):
    """The point is in the path while ``lower <= angle(joint) <= upper`` (anatomical angle, rad)."""

    joint: str
    lower: float
    upper: float

    def is_active(self, angle: ArrayLike) -> np.ndarray:
        """Boolean array, True where ``angle`` (rad, any shape) is within [lower, upper]."""
        a = np.asarray(angle, dtype=float)
        return (a >= self.lower) & (a <= self.upper)


def _make_condition(value: Any) -> PathCondition | None:
    if value is None:
        return None
    if isinstance(value, Mapping):
        try:
            joint, lower, upper = value["joint"], value["lower"], value["upper"]
        except KeyError as exc:
            raise MuscleError(
                f"path condition needs joint, lower and upper, missing {exc}"
            ) from None
    else:
        try:
            joint, lower, upper = value
        except (TypeError, ValueError):
            raise MuscleError(
                f"path condition must be (joint, lower, upper), got {value!r}"
            ) from None
    if joint not in JOINTS:
        raise MuscleError(
            f"path condition: unknown joint {joint!r} (known: {', '.join(JOINTS)})"
        )
    try:
        lo, hi = _finite(lower), _finite(upper)
    except (TypeError, ValueError):
        raise MuscleError(
            f"path condition on {joint!r}: bounds must be finite numbers (rad), "
            f"got {lower!r}, {upper!r}"
        ) from None
    if lo > hi:
        raise MuscleError(f"path condition on {joint!r}: lower {lo} > upper {hi}")
    return PathCondition(str(joint), lo, hi)


@dataclass(frozen=True)
class PathPointDef:
    """A path point fixed in ``segment``: ``d`` along, ``n`` normal to its axis (m).

    ``condition`` (optional) is a :class:`PathCondition` or ``(joint, lower, upper)``; ``w``
    (m, default 0) the point's out-of-plane offset (module docs).
    """

    segment: str
    d: float
    n: float
    condition: PathCondition | None = None
    w: float = 0.0

    def __post_init__(self) -> None:
        if self.segment not in SEGMENTS:
            raise MuscleError(
                f"unknown segment {self.segment!r} (known: {', '.join(SEGMENTS)})"
            )
        for label in ("d", "n", "w"):
            raw = getattr(self, label)
            try:
                object.__setattr__(self, label, _finite(raw))
            except (TypeError, ValueError):
                raise MuscleError(
                    f"path point on {self.segment!r}: {label} must be a finite number (m), "
                    f"got {raw!r}"
                ) from None
        object.__setattr__(self, "condition", _make_condition(self.condition))


@dataclass
class MuscleDefinition:
    """One muscle: parameters, path (origin first, insertion last, ≥ 2 points) and group."""

    params: MuscleParameters
    path: list[PathPointDef]
    muscle_group: str | None = None

    def __post_init__(self) -> None:
        if not isinstance(self.params, MuscleParameters):
            raise MuscleError(f"params must be MuscleParameters, got {type(self.params).__name__}")
        name = self.params.name
        self.path = list(self.path)
        if len(self.path) < 2:
            raise MuscleError(
                f"muscle {name!r}: field 'path' needs at least 2 points, got {len(self.path)}"
            )
        for i, p in enumerate(self.path):
            if not isinstance(p, PathPointDef):
                raise MuscleError(f"muscle {name!r}: field 'path[{i}]' is not a PathPointDef")
        for i in (0, len(self.path) - 1):
            if self.path[i].condition is not None:
                raise MuscleError(
                    f"muscle {name!r}: field 'path[{i}].condition': the origin and insertion "
                    "cannot be conditional"
                )
        if self.muscle_group is not None and (
            not isinstance(self.muscle_group, str) or not self.muscle_group.strip()
        ):
            raise MuscleError(
                f"muscle {name!r}: field 'muscle_group' must be a non-empty string or None"
            )

    @property
    def name(self) -> str:
        """The muscle's name (``params.name``)."""
        return self.params.name

    @property
    def segments(self) -> list[str]:
        """Segments the path visits, in order, without repeats."""
        out: list[str] = []
        for p in self.path:
            if not out or out[-1] != p.segment:
                out.append(p.segment)
        return out


@dataclass
class MuscleSet:
    """An ordered set of muscles.

    Attributes:
        name: set name.
        muscles: the muscles, in a fixed order (the column order of activation arrays).
        side: ``"r"``, ``"l"`` or ``None``.
        generic_lengths: lengths (m) of the segments the stored coordinates were defined on,
            before any :func:`scale_muscle_set` (needed only for scaling).
        segment_scales: scale factors applied by :func:`scale_muscle_set` (cumulative; empty
            when unscaled).
        length_scale: factor applied to l_o and l_ts (1.0 unless ``scale_lengths=True``).
        source: provenance text.
    """

    name: str
    muscles: list[MuscleDefinition]
    side: str | None = None
    generic_lengths: dict[str, float] = field(default_factory=dict)
    segment_scales: dict[str, float] = field(default_factory=dict)
    length_scale: float = 1.0
    source: str = ""

    def __post_init__(self) -> None:
        self.muscles = list(self.muscles)
        seen: set[str] = set()
        for m in self.muscles:
            if not isinstance(m, MuscleDefinition):
                raise MuscleError(f"muscle set {self.name!r}: {m!r} is not a MuscleDefinition")
            if m.name in seen:
                raise MuscleError(f"muscle set {self.name!r}: duplicate muscle {m.name!r}")
            seen.add(m.name)
        self.generic_lengths = {str(k): float(v) for k, v in self.generic_lengths.items()}
        self.segment_scales = {str(k): float(v) for k, v in self.segment_scales.items()}

    def __len__(self) -> int:
        return len(self.muscles)

    def __iter__(self) -> Iterator[MuscleDefinition]:
        return iter(self.muscles)

    def __getitem__(self, key: int | str) -> MuscleDefinition:
        if isinstance(key, str):
            for m in self.muscles:
                if m.name == key:
                    return m
            raise KeyError(f"muscle set {self.name!r} has no muscle {key!r} "
                           f"(muscles: {', '.join(self.names)})")
        return self.muscles[key]

    @property
    def names(self) -> list[str]:
        """Muscle names in set order."""
        return [m.name for m in self.muscles]

    @property
    def parameters(self) -> list[MuscleParameters]:
        """Muscle parameters in set order (for :func:`musclealloc.muscles.mtu.mtu_forces`)."""
        return [m.params for m in self.muscles]

    @property
    def groups(self) -> list[str | None]:
        """Muscle groups in set order."""
        return [m.muscle_group for m in self.muscles]

    @property
    def segments(self) -> list[str]:
        """Segments used by any path point, in order of first use."""
        out: list[str] = []
        for m in self.muscles:
            for p in m.path:
                if p.segment not in out:
                    out.append(p.segment)
        return out

    @property
    def segment_lengths(self) -> dict[str, float]:
        """Lengths (m) of the segments the current coordinates refer to (generic × scale)."""
        return {k: v * self.segment_scales.get(k, 1.0) for k, v in self.generic_lengths.items()}

    def index(self, name: str) -> int:
        """Position of muscle ``name`` in the set."""
        return self.names.index(self[name].name)

    def by_group(self, group: str) -> list[MuscleDefinition]:
        """Muscles whose ``muscle_group`` is ``group``."""
        return [m for m in self.muscles if m.muscle_group == group]


# ---------------------------------------------------------------------------------------------
# scaling


def generic_segment_lengths(muscle_set: MuscleSet) -> dict[str, float]:
    """Generic (unscaled) segment lengths (m) of the set, e.g. ``{"thigh": …, "leg": …, …}``.

    Args:
        muscle_set: the set.
    """
    return dict(muscle_set.generic_lengths)


def segment_scale_factors(
    muscle_set: MuscleSet, subject_lengths: Mapping[str, float]
) -> dict[str, float]:
    """``subject_length / generic_length`` for every segment the set's paths use.

    ``subject_lengths`` must be measured like the generic ones (thigh: hip–knee centres; leg:
    knee–ankle centres; foot: heel–toe tip; see the set's ``SOURCES.md``).

    Args:
        muscle_set: the set (its generic lengths, m, and the segments its paths use).
        subject_lengths: segment -> the subject's length, m (> 0).

    Raises:
        MuscleSetError: a segment without a generic or subject length, a length not > 0.
    """
    out: dict[str, float] = {}
    for seg in muscle_set.segments:
        if seg not in muscle_set.generic_lengths:
            raise MuscleSetError(
                f"muscle set {muscle_set.name!r}: no generic length for segment {seg!r}"
            )
        if seg not in subject_lengths:
            raise MuscleSetError(f"segment_scale_factors: subject length of {seg!r} missing")
        try:
            value = _finite(subject_lengths[seg])
        except (TypeError, ValueError):
            value = float("nan")
        if not value > 0:
            raise MuscleSetError(
                f"segment_scale_factors: subject length of {seg!r} must be > 0, "
                f"got {subject_lengths[seg]!r}"
            )
        out[seg] = value / muscle_set.generic_lengths[seg]
    return out


def scale_muscle_set(
    muscle_set: MuscleSet,
    *,
    segment_scales: Mapping[str, float],
    scale_lengths: bool = False,
) -> MuscleSet:
    """A copy of the set with path coordinates scaled per segment.

    Every point's ``d``, ``n`` and ``w`` are multiplied by ``segment_scales[point.segment]``
    (= subject segment length / generic length, see :func:`segment_scale_factors`), as the method
    paper did. F0, l_o, l_ts and α_o are **not** changed (the paper's choice, whose inconsistency it
    lists as a limitation: scaled paths with generic tendon lengths can make an MTU shorter than its
    tendon). With ``scale_lengths=True`` l_o and l_ts are also multiplied by the **leg** factor
    (a first-order length scaling that keeps l̃ roughly invariant for the leg muscles; F0 and α_o
    stay). Every segment used by a path must have a factor; factors must be finite and > 0.

    Args:
        muscle_set: the set to scale (not changed).
        segment_scales: segment -> factor (dimensionless), e.g. :func:`segment_scale_factors`.
        scale_lengths: also scale l_o and l_ts by the leg factor (above).
    """
    factors: dict[str, float] = {}
    for seg, value in segment_scales.items():
        if seg not in SEGMENTS:
            raise MuscleSetError(
                f"scale_muscle_set: unknown segment {seg!r} (known: {', '.join(SEGMENTS)})"
            )
        try:
            v = _finite(value)
        except (TypeError, ValueError):
            v = float("nan")
        if not v > 0:
            raise MuscleSetError(
                f"scale_muscle_set: scale of segment {seg!r} must be finite and > 0, got {value!r}"
            )
        factors[seg] = v
    missing = [s for s in muscle_set.segments if s not in factors]
    if missing:
        raise MuscleSetError(
            f"scale_muscle_set: muscle set {muscle_set.name!r} needs a scale for segment(s) "
            f"{', '.join(missing)} (pass 1.0 to keep a segment unscaled)"
        )
    if scale_lengths and "leg" not in factors:
        raise MuscleSetError("scale_muscle_set: scale_lengths=True needs a 'leg' scale")
    k_len = factors["leg"] if scale_lengths else 1.0

    muscles = []
    for m in muscle_set.muscles:
        path = [
            replace(p, d=p.d * factors[p.segment], n=p.n * factors[p.segment],
                    w=p.w * factors[p.segment]) for p in m.path
        ]
        params = m.params
        if scale_lengths:
            params = replace(
                params,
                optimal_fiber_length=params.optimal_fiber_length * k_len,
                tendon_slack_length=params.tendon_slack_length * k_len,
            )
        muscles.append(MuscleDefinition(params=params, path=path, muscle_group=m.muscle_group))
    scales = dict(muscle_set.segment_scales)
    for seg in muscle_set.segments:
        scales[seg] = scales.get(seg, 1.0) * factors[seg]
    return MuscleSet(
        name=muscle_set.name,
        muscles=muscles,
        side=muscle_set.side,
        generic_lengths=dict(muscle_set.generic_lengths),
        segment_scales=scales,
        length_scale=muscle_set.length_scale * k_len,
        source=muscle_set.source,
    )


# ---------------------------------------------------------------------------------------------
# files

_PARAM_KEYS: tuple[tuple[str, str, bool], ...] = (
    # (file key, MuscleParameters field, required)
    ("max_isometric_force_N", "max_isometric_force", True),
    ("optimal_fiber_length_m", "optimal_fiber_length", True),
    ("tendon_slack_length_m", "tendon_slack_length", True),
    ("pennation_at_optimal_rad", "pennation_at_optimal", True),
    ("max_contraction_velocity_lo_per_s", "max_contraction_velocity", False),
)
_PARAM_RULES: dict[str, tuple[Callable[[float], bool], str]] = {
    "max_isometric_force_N": (lambda v: v > 0, "> 0 (N)"),
    "optimal_fiber_length_m": (lambda v: v > 0, "> 0 (m)"),
    "tendon_slack_length_m": (lambda v: v >= 0, ">= 0 (m)"),
    "pennation_at_optimal_rad": (lambda v: 0 <= v < math.pi / 2, "in [0, pi/2) (rad)"),
    "max_contraction_velocity_lo_per_s": (lambda v: v > 0, "> 0 (optimal lengths/s)"),
}
_CSV_COLUMNS: tuple[str, ...] = (
    "muscle",
    "group",
    *(k for k, _, _ in _PARAM_KEYS),
    "segment",
    "d_m",
    "n_m",
    "condition_joint",
    "condition_lower_rad",
    "condition_upper_rad",
)


class _Ctx:
    """Builds error messages naming the file and the muscle."""

    def __init__(self, path: Path) -> None:
        self.path = path

    def error(self, muscle: str | None, fld: str | None, problem: str) -> MuscleSetError:
        parts = [str(self.path)]
        if muscle is not None:
            parts.append(f"muscle {muscle!r}")
        if fld is not None:
            parts.append(f"field {fld!r}")
        return MuscleSetError(": ".join(parts) + ": " + problem)


def _blank(value: Any) -> bool:
    return value is None or (isinstance(value, str) and value.strip() == "")


def _number(ctx: _Ctx, muscle: str | None, fld: str, value: Any) -> float:
    try:
        return _finite(value)
    except (TypeError, ValueError):
        raise ctx.error(muscle, fld, f"must be a finite number, got {value!r}") from None


def _parse_params(ctx: _Ctx, name: str, rec: Mapping[str, Any]) -> MuscleParameters:
    kwargs: dict[str, float] = {}
    for key, attr, required in _PARAM_KEYS:
        raw = rec.get(key)
        if _blank(raw):
            if required:
                raise ctx.error(name, key, "is missing")
            continue
        value = _number(ctx, name, key, raw)
        ok, rule = _PARAM_RULES[key]
        if not ok(value):
            raise ctx.error(name, key, f"must be {rule}, got {value!r}")
        if key in _PLAUSIBLE and not _PLAUSIBLE[key][0](value):  # (another unit: cm, kN)
            raise ctx.error(name, key, f"{value!r} is implausible: {_PLAUSIBLE[key][1]}")
        kwargs[attr] = value
    try:
        return MuscleParameters(name=name, **kwargs)
    except MuscleError as exc:  # pragma: no cover - the checks above mirror the dataclass
        raise ctx.error(name, None, str(exc)) from None


#: bounds beyond which a muscle's number is in another unit (fibres 5 m long, tendons 25 m,
#: 3.5 N for 3.5 kN had loaded): (test, what to say)
_PLAUSIBLE: dict[str, tuple[Callable[[float], bool], str]] = {
    "max_isometric_force_N": (lambda v: v >= 10.0, "below 10 N: kN? (give N)"),
    "optimal_fiber_length_m": (lambda v: v <= 1.0, "longer than any muscle fibre (1 m): cm? "
                                                    "(give m)"),
    "tendon_slack_length_m": (lambda v: v <= 2.0, "longer than any tendon (2 m): cm? (give m)"),
}
#: path point coordinates (m) beyond which they are in another unit; condition bounds (rad)
_MAX_POINT_M = 1.5
_MAX_CONDITION_RAD = 2.0 * math.pi


#: the keys a muscle-set file's muscle, path point and condition take (an unknown one had been
#: dropped: ``condtion`` made an always-active via point, ``w`` an offset of 0)
_MUSCLE_KEYS = ("name", "group", "path", *(k for k, _, _ in _PARAM_KEYS))
_POINT_KEYS = ("segment", "d_m", "n_m", "w_m", "condition")
_CONDITION_KEYS = ("joint", "lower_rad", "upper_rad")


def _no_unknown(ctx: _Ctx, name: str | None, where: str, keys: Iterable[str],
                allowed: Sequence[str]) -> None:
    for key in keys:
        if key not in allowed:
            hint = difflib.get_close_matches(str(key), list(allowed), n=1)
            more = f"; did you mean {hint[0]!r}?" if hint else ""
            raise ctx.error(name, f"{where}{key}",
                            f"unknown key (allowed: {', '.join(allowed)}){more}")


def _parse_point(ctx: _Ctx, name: str, i: int, rec: Mapping[str, Any]) -> PathPointDef:
    where = f"path[{i}]"
    _no_unknown(ctx, name, f"{where}.", rec, _POINT_KEYS)
    if isinstance(rec.get("condition"), Mapping):
        _no_unknown(ctx, name, f"{where}.condition.", rec["condition"], _CONDITION_KEYS)
    seg = rec.get("segment")
    if _blank(seg):
        raise ctx.error(name, f"{where}.segment", "is missing")
    seg = str(seg).strip()
    if seg not in SEGMENTS:
        raise ctx.error(
            name, f"{where}.segment", f"unknown segment {seg!r} (known: {', '.join(SEGMENTS)})"
        )
    coords = {}
    for key in ("d_m", "n_m"):
        if _blank(rec.get(key)):
            raise ctx.error(name, f"{where}.{key}", "is missing")
        coords[key] = _number(ctx, name, f"{where}.{key}", rec.get(key))
        if abs(coords[key]) > _MAX_POINT_M:
            raise ctx.error(name, f"{where}.{key}", f"{coords[key]!r} m is farther from its "
                            f"segment's origin than any body point ({_MAX_POINT_M:g} m): cm? "
                            "(give m)")
    cond = rec.get("condition")
    condition = None
    if cond is not None:
        if not isinstance(cond, Mapping):
            raise ctx.error(name, f"{where}.condition", "must be a table {joint, lower_rad, "
                                                         "upper_rad}")
        for key in ("joint", "lower_rad", "upper_rad"):
            if _blank(cond.get(key)):
                raise ctx.error(name, f"{where}.condition.{key}", "is missing")
        joint = str(cond["joint"]).strip()
        if joint not in JOINTS:
            raise ctx.error(name, f"{where}.condition.joint",
                            f"unknown joint {joint!r} (known: {', '.join(JOINTS)})")
        lo = _number(ctx, name, f"{where}.condition.lower_rad", cond["lower_rad"])
        hi = _number(ctx, name, f"{where}.condition.upper_rad", cond["upper_rad"])
        for key, v in (("lower_rad", lo), ("upper_rad", hi)):
            if abs(v) > _MAX_CONDITION_RAD:
                raise ctx.error(name, f"{where}.condition.{key}", f"{v!r} rad is more than a "
                                "turn: degrees? (give rad)")
        if lo > hi:
            raise ctx.error(name, f"{where}.condition", f"lower_rad {lo} > upper_rad {hi}")
        condition = PathCondition(joint, lo, hi)
    w = 0.0 if _blank(rec.get("w_m")) else _number(ctx, name, f"{where}.w_m", rec.get("w_m"))
    return PathPointDef(seg, coords["d_m"], coords["n_m"], condition, w)


def _build_muscle(
    ctx: _Ctx, name: str, rec: Mapping[str, Any], points: Sequence[Mapping[str, Any]]
) -> MuscleDefinition:
    params = _parse_params(ctx, name, rec)
    if len(points) < 2:
        raise ctx.error(name, "path", f"needs at least 2 points, got {len(points)}")
    path = [_parse_point(ctx, name, i, p) for i, p in enumerate(points)]
    group = rec.get("group")
    group = None if _blank(group) else str(group).strip()
    try:
        return MuscleDefinition(params=params, path=path, muscle_group=group)
    except MuscleError as exc:
        raise ctx.error(name, None, str(exc)) from None


def _lengths(ctx: _Ctx, table: Any) -> dict[str, float]:
    if table is None:
        return {}
    if not isinstance(table, Mapping):
        raise ctx.error(None, "segment_lengths_m", "must be a table segment = length")
    out = {}
    for seg, value in table.items():
        fld = f"segment_lengths_m.{seg}"
        if seg not in SEGMENTS:
            raise ctx.error(None, fld, f"unknown segment {seg!r} (known: {', '.join(SEGMENTS)})")
        v = _number(ctx, None, fld, value)
        if not v > 0:
            raise ctx.error(None, fld, f"must be > 0 (m), got {v!r}")
        out[seg] = v
    return out


def _from_toml(ctx: _Ctx, text: str) -> tuple[dict[str, Any], list[MuscleDefinition]]:
    try:
        doc = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ctx.error(None, None, f"invalid TOML: {exc}") from None
    muscles_raw = doc.get("muscles")
    if not isinstance(muscles_raw, list) or not muscles_raw:
        raise ctx.error(None, "muscles", "no [[muscles]] tables found")
    muscles = []
    for i, rec in enumerate(muscles_raw):
        if not isinstance(rec, Mapping):
            raise ctx.error(None, f"muscles[{i}]", "must be a table")
        name = rec.get("name")
        if _blank(name) or not isinstance(name, str):
            raise ctx.error(f"#{i + 1}", "name", "is missing")
        path = rec.get("path")
        if path is None:
            raise ctx.error(name, "path", "is missing")
        if not isinstance(path, list) or not all(isinstance(p, Mapping) for p in path):
            raise ctx.error(name, "path", "must be an array of tables {segment, d_m, n_m}")
        _no_unknown(ctx, name.strip(), "", rec, _MUSCLE_KEYS)
        muscles.append(_build_muscle(ctx, name.strip(), rec, path))
    meta = {
        "name": doc.get("name"),
        "side": doc.get("side"),
        "source": doc.get("source", ""),
        "segment_lengths": _lengths(ctx, doc.get("segment_lengths_m")),
    }
    return meta, muscles


def _from_csv(ctx: _Ctx, text: str) -> tuple[dict[str, Any], list[MuscleDefinition]]:
    lines = text.splitlines()
    meta: dict[str, Any] = {"name": None, "side": None, "source": ""}
    lengths: dict[str, Any] = {}
    body_start = len(lines)
    for i, line in enumerate(lines):
        stripped = line.strip()
        if not stripped:
            continue
        if not stripped.startswith("#"):
            body_start = i
            break
        content = stripped.lstrip("#").strip()
        if ":" in content:
            key, value = (s.strip() for s in content.split(":", 1))
            if key in ("name", "side", "source"):
                meta[key] = value
            elif key.startswith("segment_length_m."):
                lengths[key.split(".", 1)[1]] = value
    rows = [ln for ln in lines[body_start:] if not ln.strip().startswith("#")]
    reader = csv.DictReader(io.StringIO("\n".join(rows)))
    if reader.fieldnames is None:
        raise ctx.error(None, None, "no CSV header found")
    header = [h.strip() for h in reader.fieldnames]
    if len(header) == 1 and ";" in header[0]:
        raise ctx.error(None, None, "the header is one column holding ';': give a "
                                    "comma-separated file")
    for required in ("muscle", "segment", "d_m", "n_m"):
        if required not in header:
            raise ctx.error(None, required, "column is missing")
    _no_unknown(ctx, None, "column ", [h for h in header if h], (*_CSV_COLUMNS, "w_m"))
    order: list[str] = []
    recs: dict[str, dict[str, Any]] = {}
    points: dict[str, list[dict[str, Any]]] = {}
    for line_no, raw in enumerate(reader, start=2):
        row = {(k or "").strip(): (v.strip() if isinstance(v, str) else v) for k, v in raw.items()}
        name = row.get("muscle")
        if _blank(name):
            raise ctx.error(None, "muscle", f"is empty on data row {line_no - 1}")
        if name not in recs:
            order.append(name)
            recs[name] = {}
            points[name] = []
        elif order[-1] != name:  # (rows of another muscle between: they had been merged)
            raise ctx.error(name, "muscle", f"its rows are not together (data row {line_no - 1} "
                                            f"follows rows of {order[-1]!r}): one block of rows "
                                            "per muscle, or another name")
        rec = recs[name]
        for key in ("group", *(k for k, _, _ in _PARAM_KEYS)):
            value = row.get(key)
            if _blank(value):
                continue
            if key in rec and rec[key] != value:
                same = False
                if key != "group":
                    try:
                        same = float(rec[key]) == float(value)
                    except ValueError:
                        same = False
                if not same:
                    raise ctx.error(name, key, f"differs between rows ({rec[key]!r} vs {value!r})")
            rec[key] = value
        point: dict[str, Any] = {k: row.get(k) for k in ("segment", "d_m", "n_m", "w_m")}
        cj = row.get("condition_joint")
        lo, hi = row.get("condition_lower_rad"), row.get("condition_upper_rad")
        if not (_blank(cj) and _blank(lo) and _blank(hi)):
            point["condition"] = {"joint": cj, "lower_rad": lo, "upper_rad": hi}
        points[name].append(point)
    if not order:
        raise ctx.error(None, "muscles", "no data rows")
    muscles = [_build_muscle(ctx, n, recs[n], points[n]) for n in order]
    meta["segment_lengths"] = _lengths(ctx, lengths)
    return meta, muscles


def read_muscle_set(
    path: str | Path,
    *,
    name: str | None = None,
    side: str | None = None,
    segment_lengths: Mapping[str, float] | None = None,
) -> MuscleSet:
    """Read a muscle set from a ``.toml`` or ``.csv`` file (schema in the module docstring).

    Keyword arguments override the file's ``name``, ``side`` and segment lengths. Errors raise
    :class:`~musclealloc.exceptions.MuscleSetError` naming the file, the muscle and the field.

    Args:
        path: the ``.toml`` or ``.csv`` file.
        name: set name (default: the file's).
        side: ``"r"`` or ``"l"`` (default: the file's).
        segment_lengths: segment -> generic length, m, updating the file's.
    """
    p = Path(path)
    ctx = _Ctx(p)
    suffix = p.suffix.lower()
    if suffix not in (".toml", ".csv"):
        raise ctx.error(None, None, f"unknown muscle-set file type {p.suffix!r} (.toml or .csv)")
    try:
        text = p.read_text(encoding="utf-8-sig")  # (a byte-order mark, Excel's "CSV UTF-8")
    except OSError as exc:
        raise ctx.error(None, None, f"cannot read file: {exc}") from None
    if suffix == ".toml":
        meta, muscles = _from_toml(ctx, text)
    else:
        meta, muscles = _from_csv(ctx, text)
    lengths = dict(meta["segment_lengths"])
    if segment_lengths is not None:
        lengths.update(_lengths(ctx, dict(segment_lengths)))
    set_side = side if side is not None else meta.get("side")
    set_side = None if _blank(set_side) else str(set_side)
    try:
        return MuscleSet(
            name=name or (meta.get("name") or p.stem),
            muscles=muscles,
            side=set_side,
            generic_lengths=lengths,
            source=str(meta.get("source") or ""),
        )
    except MuscleError as exc:
        raise ctx.error(None, None, str(exc)) from None


def _toml_str(s: str) -> str:
    return json.dumps(s, ensure_ascii=False)


def _toml_num(x: float) -> str:
    r = repr(float(x))
    return r if ("." in r or "e" in r or "inf" in r or "nan" in r) else r + ".0"


def _toml_text(ms: MuscleSet, header: str) -> str:
    out: list[str] = []
    for line in header.splitlines():
        out.append(f"# {line}".rstrip())
    out.append(f"name = {_toml_str(ms.name)}")
    if ms.side is not None:
        out.append(f"side = {_toml_str(ms.side)}")
    if ms.source:
        out.append(f"source = {_toml_str(ms.source)}")
    lengths = ms.segment_lengths
    if lengths:
        out.append("")
        out.append("[segment_lengths_m]")
        for seg, v in lengths.items():
            out.append(f"{seg} = {_toml_num(v)}")
    for m in ms.muscles:
        p = m.params
        out.append("")
        out.append("[[muscles]]")
        out.append(f"name = {_toml_str(p.name)}")
        if m.muscle_group is not None:
            out.append(f"group = {_toml_str(m.muscle_group)}")
        for key, attr, _ in _PARAM_KEYS:
            out.append(f"{key} = {_toml_num(getattr(p, attr))}")
        out.append("path = [")
        for pt in m.path:
            item = (f"{{ segment = {_toml_str(pt.segment)}, d_m = {_toml_num(pt.d)}, "
                    f"n_m = {_toml_num(pt.n)}")
            if pt.condition is not None:
                c = pt.condition
                item += (f", condition = {{ joint = {_toml_str(c.joint)}, "
                         f"lower_rad = {_toml_num(c.lower)}, upper_rad = {_toml_num(c.upper)} }}")
            if pt.w != 0.0:
                item += f", w_m = {_toml_num(pt.w)}"
            out.append("  " + item + " },")
        out.append("]")
    return "\n".join(out) + "\n"


def _csv_text(ms: MuscleSet, header: str) -> str:
    buf = io.StringIO()
    for line in header.splitlines():
        buf.write(f"# {line}".rstrip() + "\n")
    buf.write(f"# name: {ms.name}\n")
    if ms.side is not None:
        buf.write(f"# side: {ms.side}\n")
    if ms.source:
        buf.write(f"# source: {' '.join(ms.source.split())}\n")
    for seg, v in ms.segment_lengths.items():
        buf.write(f"# segment_length_m.{seg}: {v!r}\n")
    writer = csv.writer(buf, lineterminator="\n")
    with_w = any(pt.w != 0.0 for m in ms.muscles for pt in m.path)
    writer.writerow(_CSV_COLUMNS + (("w_m",) if with_w else ()))
    for m in ms.muscles:
        p = m.params
        for i, pt in enumerate(m.path):
            params = [repr(getattr(p, attr)) for _, attr, _ in _PARAM_KEYS] if i == 0 else [
                "" for _ in _PARAM_KEYS
            ]
            c = pt.condition
            writer.writerow(
                [p.name, (m.muscle_group or "") if i == 0 else "", *params, pt.segment,
                 repr(pt.d), repr(pt.n), c.joint if c else "", repr(c.lower) if c else "",
                 repr(c.upper) if c else "", *((repr(pt.w),) if with_w else ())]
            )
    return buf.getvalue()


def write_muscle_set(muscle_set: MuscleSet, path: str | Path, *, header: str = "") -> Path:
    """Write ``muscle_set`` to a ``.toml`` or ``.csv`` file readable by :func:`read_muscle_set`.

    Coordinates are written as stored (scaled if the set was scaled); the segment lengths written
    are those the coordinates refer to (:attr:`MuscleSet.segment_lengths`). ``header`` is written
    as leading ``#`` comment lines. Returns the path.
    """
    p = Path(path)
    suffix = p.suffix.lower()
    if suffix == ".toml":
        text = _toml_text(muscle_set, header)
    elif suffix == ".csv":
        text = _csv_text(muscle_set, header)
    else:
        raise MuscleSetError(f"{p}: unknown muscle-set file type {p.suffix!r} (.toml or .csv)")
    p.write_text(text, encoding="utf-8")
    return p


# ---------------------------------------------------------------------------------------------
# registry of named sets

_REGISTRY: dict[str, Callable[[str], MuscleSet]] = {}


def _normalise_side(side: str) -> str:
    s = str(side).strip().lower()
    if s in ("r", "right"):
        return "r"
    if s in ("l", "left"):
        return "l"
    raise MuscleSetError(f"side must be 'r' or 'l', got {side!r}")


def register_muscle_set(
    name: str, loader: Callable[[str], MuscleSet], *, overwrite: bool = False
) -> None:
    """Make ``load_muscle_set(name, side=...)`` call ``loader(side)`` (side ``"r"`` or ``"l"``).

    Args:
        name: the set's name (non-empty).
        loader: ``loader(side) -> MuscleSet``.
        overwrite: replace a set already registered under ``name`` (else
            :class:`MuscleSetError`).
    """
    if not isinstance(name, str) or not name.strip():
        raise MuscleSetError(f"muscle set name must be a non-empty string, got {name!r}")
    if not callable(loader):
        raise MuscleSetError(f"muscle set {name!r}: loader must be callable")
    if name in _REGISTRY and not overwrite:
        raise MuscleSetError(
            f"muscle set {name!r} is already registered (pass overwrite=True to replace it)"
        )
    _REGISTRY[name] = loader


def available_muscle_sets() -> list[str]:
    """Names accepted by :func:`load_muscle_set`."""
    return sorted(_REGISTRY)


def load_muscle_set(name: str = "gait2392_ankle", *, side: str = "r") -> MuscleSet:
    """Load a registered muscle set for one side (``"r"`` or ``"l"``); a fresh copy each call.

    Args:
        name: a name of :func:`available_muscle_sets` (default: the 12 ankle muscles of
            gait2392).
        side: ``"r"`` or ``"l"`` (``"right"``/``"left"`` accepted): the suffix of the names.

    Raises:
        MuscleSetError: unknown set (the message lists the registered ones), bad side.

    Examples:
        gait2392's ankle muscles: the triceps surae, the deep plantarflexors, the peronei and
        the dorsiflexors, 12 in all; its soleus has F0 = 3549 N, l_o = 0.05 m, l_ts = 0.25 m
        and a pennation of 25°.

        >>> import math
        >>> from musclealloc.muscles.sets import load_muscle_set
        >>> ankle = load_muscle_set("gait2392_ankle", side="r")
        >>> len(ankle.names), ankle.names[:3]
        (12, ['med_gas_r', 'lat_gas_r', 'soleus_r'])
        >>> soleus = ankle.muscles[ankle.names.index("soleus_r")].params
        >>> soleus.max_isometric_force, soleus.optimal_fiber_length, soleus.tendon_slack_length
        (3549.0, 0.05, 0.25)
        >>> round(math.degrees(soleus.pennation_at_optimal), 6)
        25.0
        >>> load_muscle_set(side="l").names[2]
        'soleus_l'
    """
    try:
        loader = _REGISTRY[name]
    except KeyError:
        raise MuscleSetError(
            f"unknown muscle set {name!r} (available: {', '.join(available_muscle_sets())})"
        ) from None
    s = _normalise_side(side)
    result = loader(s)
    if not isinstance(result, MuscleSet):
        raise MuscleSetError(f"muscle set {name!r}: loader returned {type(result).__name__}, "
                             "not a MuscleSet")
    return result


def _packaged_loader(filename: str, set_name: str) -> Callable[[str], MuscleSet]:
    """Loader for a packaged file whose muscle names carry no side suffix."""

    def load(side: str) -> MuscleSet:
        ref = resources.files("musclealloc").joinpath("data", "muscles", filename)
        with resources.as_file(ref) as file_path:
            base = read_muscle_set(file_path)
        muscles = [
            MuscleDefinition(
                params=replace(m.params, name=f"{m.params.name}_{side}"),
                path=list(m.path),
                muscle_group=m.muscle_group,
            )
            for m in base.muscles
        ]
        return MuscleSet(
            name=set_name,
            muscles=muscles,
            side=side,
            generic_lengths=base.generic_lengths,
            source=base.source,
        )

    return load


register_muscle_set("gait2392_ankle", _packaged_loader("gait2392_ankle.toml", "gait2392_ankle"))


# ------------------------------------------------------------------------- from an OpenSim model
GAIT2392_OSIM = "gait2392_right_leg_ankle_muscles.osim"
"""Packaged trimmed gait2392 (``musclealloc/data/muscles/``, SOURCES.md): pelvis, right leg and the
12 right ankle muscles, unchanged from OpenSim's gait2392."""

GAIT2392_SEGMENTS: dict[str, tuple[str, ...]] = {
    "thigh": ("femur_r",),
    "leg": ("tibia_r",),
    "foot": ("talus_r", "calcn_r", "toes_r"),
}
"""Planar segment -> gait2392 bodies (the first is the segment's proximal body)."""

GAIT2392_CONDITIONS: dict[str, tuple[str, float]] = {"knee_angle_r": ("knee", -1.0)}
"""OpenSim coordinate -> (planar joint, sign of the anatomical angle): knee flexion =
−knee_angle_r."""


def muscle_set_from_osim(
    path: str | Path | None = None,
    *,
    muscles: Sequence[str] | None = None,
    segments: Mapping[str, Sequence[str]] = GAIT2392_SEGMENTS,
    conditions: Mapping[str, tuple[str, float]] = GAIT2392_CONDITIONS,
    groups: Mapping[str, str] | None = None,
    segment_lengths: Mapping[str, float] | None = None,
    suffix: str = "_r",
    name: str = "gait2392_ankle",
    source: str = "",
    decimals: int | None = None,
) -> MuscleSet:
    """Muscles of an OpenSim model in the planar segment frames, through :mod:`fccf.bodies.osim`.

    The model is read with ``planar="project"`` (:func:`fccf.bodies.osim.read_osim`: out-of-plane
    coordinates held at their defaults, near-z axes folded) and posed at its default coordinates.
    Each segment's frame: origin = the centre of the joint whose child is the segment's first body
    (its proximal joint centre); ``u`` = toward the next segment's origin (thigh: hip → knee
    centre, leg: knee → ankle centre), or the first body's x axis for the last segment (the foot:
    forward); ``u⊥ = (−u_y, u_x)``. A point's ``d = (p − o)·u``, ``n = (p − o)·u⊥`` in the
    sagittal plane and ``w`` = its z (OpenSim, to the right) minus the segment origin's z — the
    out-of-plane offset, kept (:class:`PathPointDef`). A ConditionalPathPoint on a coordinate of
    ``conditions`` (``coordinate -> (joint, sign)``) becomes a condition on the planar joint's
    anatomical angle ``sign × coordinate`` (bounds swapped for sign −1). Names lose ``suffix``.

    Args:
        path: the ``.osim`` (default: the packaged trimmed gait2392, :data:`GAIT2392_OSIM`).
        muscles: muscle names to take (default: every muscle of the ForceSet), in that order.
        segments: planar segment -> OpenSim bodies, proximal segment first.
        conditions: OpenSim coordinate -> (planar joint, sign), for the ConditionalPathPoints
            (above).
        groups: muscle name (without suffix) -> group label.
        segment_lengths: generic lengths (m) to store; default: origin-to-origin distances
            (the last segment has none unless given).
        suffix: removed from the muscle names (``"_r"``: gait2392's right leg).
        name: name of the set.
        source: provenance text stored on the set.
        decimals: round d, n, w to this many decimals (the packaged file: 6, µm).

    Raises:
        MuscleError: a muscle not in the model, a point on a body of no segment, a moving path
            point, a condition on a coordinate not in ``conditions``.
    """
    from fccf.bodies.osim import build_fccf_model, read_osim
    from musclealloc.muscles.osim import _body_z, read_osim_muscles

    if path is None:
        path = resources.files("musclealloc") / "data" / "muscles" / GAIT2392_OSIM
    with resources.as_file(Path(path) if isinstance(path, str) else path) as p:
        fm = build_fccf_model(read_osim(p, planar="project"))
    where = str(path)
    tf = fm.body_transforms({})
    zb = _body_z(fm)
    seg_of = {b: s for s, bodies in segments.items() for b in bodies}
    joint_of = {j.child.body: j for j, _ in fm._tree}
    origins: dict[str, np.ndarray] = {}
    for s, bodies in segments.items():
        b0 = bodies[0]
        if b0 not in tf or b0 not in joint_of:
            raise MuscleError(f"{where}: segment {s!r}: body {b0!r} is not in the model")
        o, a = tf[b0]
        t = np.asarray(joint_of[b0].child.translation, float)
        c, sn = math.cos(a[0]), math.sin(a[0])
        origins[s] = np.array([o[0, 0] + c * t[0] - sn * t[1], o[0, 1] + sn * t[0] + c * t[1],
                               zb[b0] + t[2]])
    names = list(segments)
    axes: dict[str, np.ndarray] = {}
    for i, s in enumerate(names):
        if i + 1 < len(names):
            u = origins[names[i + 1]][:2] - origins[s][:2]
            u = u / np.linalg.norm(u)
        else:
            a = float(tf[segments[s][0]][1][0])
            u = np.array([math.cos(a), math.sin(a)])
        axes[s] = u
    lengths = dict(segment_lengths or {})
    for i, s in enumerate(names[:-1]):
        lengths.setdefault(s, float(np.linalg.norm(origins[names[i + 1]][:2] - origins[s][:2])))

    def rnd(x: float) -> float:
        return round(x, decimals) if decimals is not None else x

    available = {m.name: m for m in read_osim_muscles(fm, names=muscles)}
    wanted = list(muscles) if muscles is not None else list(available)
    defs: list[MuscleDefinition] = []
    for mname in wanted:
        if mname not in available:
            raise MuscleError(f"{where}: no muscle {mname!r} (muscles: {', '.join(available)})")
        om = available[mname]
        base = mname.removesuffix(suffix) if suffix else mname
        pts: list[PathPointDef] = []
        for pt in om.points:
            pw = f"{where}: muscle {mname!r}, path point {pt.name!r}"
            if pt.kind == "moving":
                raise MuscleError(f"{pw}: a moving path point has no fixed segment coordinates")
            if pt.body not in seg_of:
                raise MuscleError(f"{pw}: body {pt.body!r} belongs to no segment "
                                  f"({', '.join(f'{k}: {v}' for k, v in segments.items())})")
            s = seg_of[pt.body]
            o, a = tf[pt.body]
            c, sn = math.cos(a[0]), math.sin(a[0])
            x, y, z = pt.location
            g = np.array([o[0, 0] + c * x - sn * y, o[0, 1] + sn * x + c * y])
            r = g - origins[s][:2]
            u = axes[s]
            d, n = float(r @ u), float(r @ np.array([-u[1], u[0]]))
            w = float(zb[pt.body] + z - origins[s][2])
            cond = None
            if pt.kind == "conditional":
                if pt.coordinate not in conditions:
                    raise MuscleError(f"{pw}: condition on coordinate {pt.coordinate!r}, not one "
                                      f"of {sorted(conditions)}")
                joint, sign = conditions[pt.coordinate]
                lo, hi = (sign * pt.range[0], sign * pt.range[1])
                cond = PathCondition(joint, min(lo, hi), max(lo, hi))
            pts.append(PathPointDef(s, rnd(d), rnd(n), cond, rnd(w)))
        params = MuscleParameters(
            name=base, max_isometric_force=om.max_isometric_force,
            optimal_fiber_length=om.optimal_fiber_length,
            tendon_slack_length=om.tendon_slack_length,
            pennation_at_optimal=om.pennation_angle_at_optimal,
            max_contraction_velocity=om.max_contraction_velocity,
        )
        defs.append(MuscleDefinition(params=params, path=pts,
                                     muscle_group=(groups or {}).get(base)))
    order = [s for s in names if s in lengths] + [s for s in lengths if s not in names]
    return MuscleSet(name=name, muscles=defs, side=None,
                     generic_lengths={k: rnd(lengths[k]) for k in order}, source=source)

