"""The planar (sagittal) 15-body, 17-DOF human model and its sub-models.

The model of the method paper ("Biomechanical Model": 15 rigid bodies, 17 degrees of freedom, ideal
revolute joints), built in fully Cartesian coordinates from an anthropometric segment table such as
:func:`fccf.bodies.anthropometry.segment_table`. Left and right limbs lie in the same (sagittal)
plane.

Bodies (model names; the table row in brackets)::

    head [head], thorax_abdomen [thorax_abdomen], pelvis [pelvis],
    upper_arm_r/l [upper_arm], forearm_r/l [forearm], hand_r/l [hand],
    thigh_r/l [thigh], leg_r/l [leg], foot_r/l [foot]

Joints (revolute; parent → child, the point name they share)::

    lumbar      pelvis → thorax_abdomen   "lumbar"
    neck        thorax_abdomen → head     "neck"
    shoulder_s  thorax_abdomen → upper_arm_s "shoulder"     (s = r, l)
    elbow_s     upper_arm_s → forearm_s   "elbow"
    wrist_s     forearm_s → hand_s        "wrist"
    hip_s       pelvis → thigh_s          "hip"
    knee_s      thigh_s → leg_s           "knee"
    ankle_s     leg_s → foot_s            "ankle"

Segment frames follow ``docs/conventions.md``: every body has its centre of mass at the origin of
its local frame and a *reference origin*, its proximal joint centre (the pelvis: the lumbar joint;
the head: the neck joint); ``u`` points proximal → distal, i.e. down in standing, ``(0, -1)``, with
``u⊥`` anterior, for every segment but the foot, whose ``u`` points forward (horizontal in
standing) with ``u⊥`` up. Points are specified in *segment coordinates* ``(d, n)``: ``d`` along
``u`` from the reference origin, ``n`` along ``u⊥``; the local (CoM-centred) coordinates are
``(ξ, η) = (d − d_com, n − n_com)``.

Where the table's ``com_from_proximal_m`` = ``c`` is measured from (as in
:mod:`fccf.bodies.anthropometry`, the paper's Table 1):

* head: from the neck end (mid-gonion/C7) **up** toward the vertex; since ``u`` points down the
  head extends to ``d < 0``: CoM at ``d = −c``, ``vertex`` at ``d = −L``;
* thorax_abdomen, pelvis and the limbs: from the upper/proximal end down: CoM at ``d = c``, the
  distal joint at ``d = L``;
* foot: from the **heel** along the heel → toe line (de Leva's foot, heel to toe tip).

Foot geometry (fractions of the foot length ``L``, module constants, each overridable through
``landmarks``): the ankle joint centre lies ``FOOT_ANKLE_HEIGHT_FRACTION·L`` above the heel–toe
line, the heel ``FOOT_HEEL_BEHIND_FRACTION·L`` behind the ankle, the toe tip ``L`` ahead of the
heel, the 5th metatarsal head ``FOOT_MET5_FRACTION·L`` ahead of the heel on the same line, and the
CoM on the heel → toe line at ``c`` from the heel. See ``docs/human_model.md`` for the sources.

Anatomical angles (rad) are ``sign · (θ_rel − offset)`` with ``θ_rel`` the angle from the parent's
``u`` to the child's ``u`` (CCW positive, seen from the right, facing +x); all are zero in the
standing reference posture. See :data:`JOINT_DEFINITIONS`.

Arrays are frames first: ``q: (n_frames, n_q)``; positions ``(n_frames, 2)`` in m.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np
import pandas as pd

from fccf.engine.body import as_numbers
from fccf.engine.body import wrap_angle as _wrap
from fccf.engine.functions import Constant, SampledTrajectory
from fccf.engine.model import Model
from fccf.exceptions import ModelError

__all__ = [
    "SEGMENT_NAMES",
    "JOINT_DEFINITIONS",
    "LOWER_BODY",
    "RIGHT_LEG",
    "LEFT_LEG",
    "REQUIRED_COLUMNS",
    "FOOT_ANKLE_HEIGHT_FRACTION",
    "FOOT_HEEL_BEHIND_FRACTION",
    "FOOT_MET5_FRACTION",
    "JointInfo",
    "HumanModel",
    "build_human_model",
    "set_motion",
    "posture",
    "standing_posture",
]

#: Ankle joint centre height above the heel–toe line, fraction of foot length: Drillis & Contini's
#: ankle height 0.039 H over foot length 0.152 H (Winter 2009, Fig. 4.1) = 0.257, rounded.
FOOT_ANKLE_HEIGHT_FRACTION = 0.25
#: Heel behind the ankle joint centre, fraction of foot length (Winter 2009 App. A, foot-flat
#: frames 36–48: heel marker 0.26 L behind the lateral malleolus), rounded.
FOOT_HEEL_BEHIND_FRACTION = 0.25
#: 5th metatarsal head ahead of the heel, fraction of foot length (same frames: 0.69 L).
FOOT_MET5_FRACTION = 0.70

#: Columns the segment table must have (SI units).
REQUIRED_COLUMNS: tuple[str, ...] = ("length_m", "mass_kg", "com_from_proximal_m", "inertia_kgm2")

#: All 15 bodies in model order.
SEGMENT_NAMES: tuple[str, ...] = (
    "head",
    "thorax_abdomen",
    "pelvis",
    "upper_arm_r",
    "forearm_r",
    "hand_r",
    "upper_arm_l",
    "forearm_l",
    "hand_l",
    "thigh_r",
    "leg_r",
    "foot_r",
    "thigh_l",
    "leg_l",
    "foot_l",
)
RIGHT_LEG: tuple[str, ...] = ("thigh_r", "leg_r", "foot_r")
LEFT_LEG: tuple[str, ...] = ("thigh_l", "leg_l", "foot_l")
LOWER_BODY: tuple[str, ...] = ("pelvis", *RIGHT_LEG, *LEFT_LEG)


@dataclass(frozen=True)
class _SegmentDef:
    """One body of the definition: table row, reference-origin point, default points."""

    table: str
    origin: str
    #: ``+1``: the segment extends along ``+u`` from its origin; ``−1``: along ``−u`` (head)
    extends: int
    #: default points as ``(d, n)`` in units of the segment length (the origin is (0, 0))
    points: tuple[tuple[str, float, float], ...]


_A, _H, _M5 = FOOT_ANKLE_HEIGHT_FRACTION, FOOT_HEEL_BEHIND_FRACTION, FOOT_MET5_FRACTION


def _limb(table: str, origin: str, distal: str) -> _SegmentDef:
    return _SegmentDef(table, origin, +1, ((distal, 1.0, 0.0),))


_SEGMENT_DEFS: dict[str, _SegmentDef] = {
    "head": _SegmentDef("head", "neck", -1, (("vertex", -1.0, 0.0),)),
    "thorax_abdomen": _SegmentDef(
        "thorax_abdomen", "neck", +1, (("lumbar", 1.0, 0.0), ("shoulder", 0.0, 0.0))
    ),
    "pelvis": _limb("pelvis", "lumbar", "hip"),
}
for _s in ("r", "l"):
    _SEGMENT_DEFS[f"upper_arm_{_s}"] = _limb("upper_arm", "shoulder", "elbow")
    _SEGMENT_DEFS[f"forearm_{_s}"] = _limb("forearm", "elbow", "wrist")
    _SEGMENT_DEFS[f"hand_{_s}"] = _SegmentDef("hand", "wrist", +1, ())
    _SEGMENT_DEFS[f"thigh_{_s}"] = _limb("thigh", "hip", "knee")
    _SEGMENT_DEFS[f"leg_{_s}"] = _limb("leg", "knee", "ankle")
    _SEGMENT_DEFS[f"foot_{_s}"] = _SegmentDef(
        "foot",
        "ankle",
        +1,
        (("heel", -_H, -_A), ("toe", 1.0 - _H, -_A), ("met5", _M5 - _H, -_A)),
    )


@dataclass(frozen=True)
class _JointDef:
    name: str
    parent: str
    child: str
    point: str
    sign: float
    offset: float
    motion: str


#: The joints: (name, parent, child, shared point, anatomical sign, anatomical offset (rad),
#: positive anatomical motion). Anatomical angle = sign · (θ_rel − offset), θ_rel from the
#: parent's u to the child's u.
JOINT_DEFINITIONS: tuple[_JointDef, ...] = (
    _JointDef("neck", "thorax_abdomen", "head", "neck", -1.0, 0.0,
              "neck flexion (head tilts forward)"),
    _JointDef("lumbar", "pelvis", "thorax_abdomen", "lumbar", -1.0, 0.0,
              "trunk flexion relative to the pelvis (bending forward)"),
    *(
        jd
        for s in ("r", "l")
        for jd in (
            _JointDef(f"shoulder_{s}", "thorax_abdomen", f"upper_arm_{s}", "shoulder", 1.0, 0.0,
                      "shoulder flexion (arm raised forward)"),
            _JointDef(f"elbow_{s}", f"upper_arm_{s}", f"forearm_{s}", "elbow", 1.0, 0.0,
                      "elbow flexion"),
            _JointDef(f"wrist_{s}", f"forearm_{s}", f"hand_{s}", "wrist", 1.0, 0.0,
                      "wrist flexion (palm side forward, from the anatomical position)"),
        )
    ),
    *(
        jd
        for s in ("r", "l")
        for jd in (
            _JointDef(f"hip_{s}", "pelvis", f"thigh_{s}", "hip", 1.0, 0.0, "hip flexion"),
            _JointDef(f"knee_{s}", f"thigh_{s}", f"leg_{s}", "knee", -1.0, 0.0, "knee flexion"),
            _JointDef(f"ankle_{s}", f"leg_{s}", f"foot_{s}", "ankle", 1.0, np.pi / 2,
                      "ankle dorsiflexion"),
        )
    ),
)
_JOINT_BY_CHILD = {j.child: j for j in JOINT_DEFINITIONS}
_JOINT_BY_NAME = {j.name: j for j in JOINT_DEFINITIONS}


def _standing_angle(segment: str) -> float:
    """Absolute angle (rad) of u in the standing reference posture."""
    return 0.0 if _SEGMENT_DEFS[segment].table == "foot" else -np.pi / 2


def _depth(segment: str) -> int:
    d = 0
    while segment in _JOINT_BY_CHILD:
        segment = _JOINT_BY_CHILD[segment].parent
        d += 1
    return d


def _side_suffix(segment: str) -> str:
    return segment[-2:] if segment.endswith(("_r", "_l")) else ""


def _rot(angle: float, v: tuple[float, float]) -> np.ndarray:
    c, s = np.cos(angle), np.sin(angle)
    return np.array([c * v[0] - s * v[1], s * v[0] + c * v[1]])




# ---------------------------------------------------------------------------------- public types
@dataclass
class JointInfo:
    """A revolute joint of the human model and its anatomical angle.

    ``anatomical angle = anatomical_sign · (θ_rel − anatomical_offset)`` (rad), with ``θ_rel`` the
    angle from ``proximal``'s u to ``distal``'s u (CCW positive). ``driver`` is the name of its
    relative-angle driver (the joint's name) or ``None`` for an undriven model. ``motion`` names
    the positive anatomical motion (e.g. "knee flexion"); ``point`` the shared point name;
    ``revolute`` the name of the revolute constraint (``"<joint>_joint"``: constraint names must be
    unique, and the driver has the joint's own name).
    """

    name: str
    proximal: str
    distal: str
    driver: str | None
    anatomical_sign: float
    anatomical_offset: float
    motion: str = ""
    point: str = ""
    revolute: str = ""

    def relative_from_anatomical(self, angle: np.ndarray | float) -> np.ndarray:
        """Relative angle θ_rel (rad) from an anatomical angle (rad); same shape."""
        return self.anatomical_offset + self.anatomical_sign * np.asarray(angle, float)

    def anatomical_from_relative(self, theta: np.ndarray | float) -> np.ndarray:
        """Anatomical angle (rad, wrapped to [−π, π)) from a relative angle θ_rel (rad)."""
        return self.anatomical_sign * _wrap(np.asarray(theta, float) - self.anatomical_offset)


@dataclass
class HumanModel:
    """A built human model (or sub-model) with its anthropometry and naming.

    Attributes:
        model:
            The :class:`fccf.engine.model.Model` (bodies in :data:`SEGMENT_NAMES` order, joints in
            :data:`JOINT_DEFINITIONS` order, then drivers ``root_position``, ``root_angle`` and one
            relative-angle driver per joint).
        table:
            The segment table used (indexed by table segment name).
        segments:
            Body names in model order.
        joints:
            Joint name -> :class:`JointInfo` for the joints whose two bodies are both in the model.
        root:
            The body carrying the root drivers.
        landmarks:
            Landmark name -> ``(body, point)``: joint centres named after their joint (``hip_r``,
            ``knee_r``, ``lumbar``, ...; on the child body when it is in the model), and the other
            points with the side suffix of their body (``heel_r``, ``toe_l``, ``met5_r``,
            ``vertex``).
        root_point:
            The root point driven by ``root_position`` (a point name of the root body, or
            ``"com"``).
        standing_root_position, standing_root_angle:
            Root point position (m) and root u angle (rad) of the standing reference posture.
    """

    model: Model
    table: pd.DataFrame
    segments: list[str]
    joints: dict[str, JointInfo]
    root: str
    landmarks: dict[str, tuple[str, str]]
    root_point: str = ""
    standing_root_position: tuple[float, float] = (0.0, 0.0)
    standing_root_angle: float = -np.pi / 2

    @property
    def root_local(self) -> tuple[float, float]:
        """Local coordinates ``(ξ, η)`` (m) of the root point on the root body."""
        if self.root_point == "com":
            return (0.0, 0.0)
        return self.model.body(self.root).point(self.root_point)

    def _q(self, q: np.ndarray) -> np.ndarray:
        q = np.atleast_2d(np.asarray(q, float))
        if q.shape[1] != self.model.n_q:
            raise ModelError(
                f"model {self.model.name!r} has {self.model.n_q} coordinates, got q with "
                f"{q.shape[1]} columns"
            )
        return q

    @property
    def total_mass(self) -> float:
        """Sum of the body masses (kg)."""
        return float(sum(b.mass for b in self.model.bodies))

    def landmark_positions(self, q: np.ndarray) -> dict[str, np.ndarray]:
        """Global positions (m) of every landmark: name -> ``(n_frames, 2)``; ``q: (n_frames, n_q)``
        or ``(n_q,)``."""
        q = self._q(q)
        return {k: self.model.point_position(q, b, p) for k, (b, p) in self.landmarks.items()}

    def joint_angles(self, q: np.ndarray) -> pd.DataFrame:
        """Anatomical joint angles (rad), one column per joint, one row per frame."""
        q = self._q(q)
        out = {}
        for name, j in self.joints.items():
            th = self.model.body_angle(q, j.distal) - self.model.body_angle(q, j.proximal)
            out[name] = j.anatomical_from_relative(th)
        return pd.DataFrame(out, index=pd.RangeIndex(q.shape[0], name="frame"))

    def whole_body_com(self, q: np.ndarray) -> np.ndarray:
        """Whole-body (whole-model) centre of mass (m), ``(n_frames, 2)``."""
        q = self._q(q)
        acc = np.zeros((q.shape[0], 2))
        for i, b in enumerate(self.model.bodies):
            acc += b.mass * q[:, 4 * i : 4 * i + 2]
        return acc / self.total_mass


# ---------------------------------------------------------------------------------- geometry
@dataclass
class _Geometry:
    mass: float
    inertia: float
    length: float
    com: tuple[float, float]  # (d, n) of the CoM
    points: dict[str, tuple[float, float]]  # (d, n), including the origin

    def local(self, point: str) -> tuple[float, float]:
        d, n = self.points[point]
        return (d - self.com[0], n - self.com[1])

    def local_points(self) -> dict[str, tuple[float, float]]:
        return {p: self.local(p) for p in self.points}


def _prepare_table(table: pd.DataFrame) -> pd.DataFrame:
    if not isinstance(table, pd.DataFrame):
        raise ModelError(
            f"the segment table must be a pandas DataFrame, got {type(table).__name__}"
        )
    rows = {d.table for d in _SEGMENT_DEFS.values()}
    if "segment" in table.columns and not set(table.index) & rows:
        table = table.set_index("segment")
    missing = [c for c in REQUIRED_COLUMNS if c not in table.columns]
    if missing:
        raise ModelError(
            f"the segment table lacks column(s) {missing} (needs {list(REQUIRED_COLUMNS)}; "
            f"has {list(table.columns)})"
        )
    return table


#: the longest segment length a table may give, m (the trunk of a 2.5 m person is ~0.8 m)
_MAX_SEGMENT_M = 1.5
#: the heaviest segment a table may give, kg (the trunk of a 300 kg person is ~150 kg)
_MAX_SEGMENT_KG = 200.0


def _row_values(table: pd.DataFrame, segment: str) -> tuple[float, float, float, float]:
    """(length, mass, com_from_proximal, inertia) of the table row of ``segment``, validated."""
    key = _SEGMENT_DEFS[segment].table
    if key not in table.index:
        raise ModelError(
            f"segment {segment!r}: the table has no row {key!r} (rows: {list(table.index)})"
        )
    row = table.loc[key]
    if isinstance(row, pd.DataFrame):
        raise ModelError(f"segment {segment!r}: the table has several rows {key!r}")
    vals = []
    for col in REQUIRED_COLUMNS:
        try:
            v = float(row[col])
        except (TypeError, ValueError):
            raise ModelError(f"segment {segment!r}: {col} = {row[col]!r} is not a number") from None
        if not np.isfinite(v) or v < 0:
            raise ModelError(f"segment {segment!r}: {col} = {v!r} must be finite and >= 0")
        vals.append(v)
    length, mass, com, inertia = vals
    if length <= 0:
        raise ModelError(f"segment {segment!r}: length_m must be > 0, got {length}")
    if length > _MAX_SEGMENT_M:  # (no segment of a body is that long: another unit)
        raise ModelError(f"segment {segment!r}: length_m = {length:g} m is longer than any "
                         f"body segment ({_MAX_SEGMENT_M:g} m): cm or mm? (give metres)")
    if com > length * (1.0 + 1e-12):
        raise ModelError(
            f"segment {segment!r}: com_from_proximal_m = {com} exceeds length_m = {length}"
        )
    if mass > _MAX_SEGMENT_KG:  # (a thigh of 8000 had made a body of 16 t)
        raise ModelError(f"segment {segment!r}: mass_kg = {mass:g} kg is heavier than any body "
                         f"segment ({_MAX_SEGMENT_KG:g} kg): grams? (give kg)")
    if mass > 0 and inertia > mass * length**2:  # radius of gyration beyond the segment's length
        raise ModelError(
            f"segment {segment!r}: inertia_kgm2 = {inertia:g} gives a radius of gyration of "
            f"{np.sqrt(inertia / mass):.3g} m, longer than the segment ({length:g} m): kg·cm² or "
            "g·m²? (give kg·m² about the centre of mass)")
    return length, mass, com, inertia


def _overrides_for(
    segment: str, landmarks: Mapping[str, Mapping[str, tuple[float, float]]] | None
) -> dict[str, tuple[float, float]]:
    if not landmarks:
        return {}
    out: dict[str, tuple[float, float]] = {}
    for key in (_SEGMENT_DEFS[segment].table, segment):  # generic first, then the sided name
        for p, dn in dict(landmarks.get(key, {})).items():
            d, n = as_numbers(dn, 2, f"segment {segment!r}: landmark {p!r} (d, n in m)")
            if p == _SEGMENT_DEFS[segment].origin:
                raise ModelError(
                    f"segment {segment!r}: {p!r} is the segment's reference origin (d = n = 0) "
                    "and cannot be moved; move the points of the adjoining segment instead"
                )
            out[str(p)] = (d, n)
    return out


#: the foot rows' landmarks the model's heel → toe-tip foot takes (a table's codes and names)
_HEEL_TOE = {("HEEL", "TTIP"), ("heel", "toe tip"), ("heel", "tip of the longest toe")}


def _check_foot_landmarks(table: pd.DataFrame, segment: str) -> None:
    """A foot row that states other landmarks than heel → toe tip (Winter's lateral malleolus →
    2nd metatarsal head, 0.152 H) would be read as one: a foot 0.57 times too short, its CoM
    placed from the heel. Refused; a table without landmark columns is taken as heel → toe, and
    a foot whose ``heel``, ``toe`` and ``com`` are all given in ``landmarks`` is taken as given."""
    if "proximal_landmark" not in table.columns or "distal_landmark" not in table.columns:
        return
    row = table.loc[_SEGMENT_DEFS[segment].table]
    prox, dist = str(row["proximal_landmark"]).strip(), str(row["distal_landmark"]).strip()
    if (prox, dist) in _HEEL_TOE or (prox.lower(), dist.lower()) in _HEEL_TOE:
        return
    raise ModelError(
        f"segment {segment!r}: the table's foot row runs {prox!r} -> {dist!r}, but the model's "
        "foot runs heel -> toe tip (its length and CoM from the heel): use a table whose foot "
        "is heel -> toe (source 'default' or 'deleva'), give the row in heel -> toe terms "
        "with proximal_landmark 'HEEL' and distal_landmark 'TTIP', or give the foot's heel, toe "
        "and com in landmarks")


def _geometry(
    table: pd.DataFrame,
    segment: str,
    landmarks: Mapping[str, Mapping[str, tuple[float, float]]] | None,
) -> _Geometry:
    length, mass, c, inertia = _row_values(table, segment)
    sd = _SEGMENT_DEFS[segment]
    points: dict[str, tuple[float, float]] = {sd.origin: (0.0, 0.0)}
    for p, fd, fn in sd.points:
        points[p] = (fd * length, fn * length)
    given = _overrides_for(segment, landmarks)
    if sd.table == "foot" and not {"heel", "toe", "com"} <= set(given):
        _check_foot_landmarks(table, segment)  # (unless its heel, toe and CoM are all given)
    points.update(given)
    if "com" in points:  # an explicit centre of mass (d, n) overrides the table's placement
        com_dn = points.pop("com")
    elif sd.table == "foot":
        heel, toe = np.array(points["heel"]), np.array(points["toe"])
        axis = toe - heel
        norm = float(np.hypot(*axis))
        if norm <= 0:
            raise ModelError(f"segment {segment!r}: heel and toe coincide")
        com = heel + c * axis / norm
        com_dn = (float(com[0]), float(com[1]))
    else:
        com_dn = (sd.extends * c, 0.0)
    return _Geometry(mass, inertia, length, com_dn, points)


def _check_landmark_keys(landmarks: Mapping[str, object] | None) -> None:
    if not landmarks:
        return
    if not isinstance(landmarks, Mapping):
        raise ModelError(f"landmarks must be a mapping segment -> {{point: (d, n)}}, got "
                         f"{type(landmarks).__name__}")
    for key, points in landmarks.items():
        if not isinstance(points, Mapping):
            raise ModelError(f"landmarks[{key!r}] must be a mapping point -> (d, n) in m, got "
                             f"{points!r}")
    known = set(_SEGMENT_DEFS) | {d.table for d in _SEGMENT_DEFS.values()}
    for key in landmarks:
        if key not in known:
            raise ModelError(
                f"landmarks: unknown segment {key!r} (use a body name such as 'foot_r' or a table "
                f"segment such as 'foot'; bodies: {', '.join(SEGMENT_NAMES)})"
            )


def _select(segments: Sequence[str] | None) -> list[str]:
    if segments is None:
        return list(SEGMENT_NAMES)
    if isinstance(segments, str):
        segments = [segments]
    chosen = list(segments)
    if not chosen:
        raise ModelError("segments: select at least one segment")
    for s in chosen:
        if s not in _SEGMENT_DEFS:
            raise ModelError(
                f"segments: unknown segment {s!r}; known segments: {', '.join(SEGMENT_NAMES)}"
            )
    dup = sorted({s for s in chosen if chosen.count(s) > 1})
    if dup:
        raise ModelError(f"segments: {dup} selected more than once")
    sel = set(chosen)
    ordered = [s for s in SEGMENT_NAMES if s in sel]
    tops = [s for s in ordered if s not in _JOINT_BY_CHILD or _JOINT_BY_CHILD[s].parent not in sel]
    if len(tops) > 1:
        # name the segments that hang off the most proximal one
        tops.sort(key=_depth)
        details = []
        for s in tops[1:]:
            j = _JOINT_BY_CHILD[s]
            details.append(f"{s!r} attaches through joint {j.name!r} to {j.parent!r}, not selected")
        raise ModelError(
            f"segments {ordered} are not connected: "
            + "; ".join(details)
        )
    return ordered


def _tree_poses(
    start: str,
    start_pose: tuple[np.ndarray, float],
    bodies: Sequence[str],
    local: Mapping[str, _Geometry],
    relative: Mapping[str, float],
) -> dict[str, tuple[float, float, float]]:
    """Poses (x, y, angle) of the connected ``bodies`` from ``start``'s CoM position and angle,
    walking the joint tree in both directions with relative angles ``relative[joint]`` (rad)."""
    present = set(bodies)
    joints = [j for j in JOINT_DEFINITIONS if j.parent in present and j.child in present]
    poses: dict[str, tuple[float, float, float]] = {
        start: (float(start_pose[0][0]), float(start_pose[0][1]), float(start_pose[1]))
    }
    todo = [start]
    while todo:
        b = todo.pop()
        x, y, a = poses[b]
        for j in joints:
            if b not in (j.parent, j.child):
                continue
            other = j.child if b == j.parent else j.parent
            if other in poses:
                continue
            th = relative[j.name]
            a_o = a + th if b == j.parent else a - th
            p = np.array([x, y]) + _rot(a, local[b].local(j.point))
            r = p - _rot(a_o, local[other].local(j.point))
            poses[other] = (float(r[0]), float(r[1]), float(a_o))
            todo.append(other)
    return poses


def _standing_layout(
    table: pd.DataFrame,
    selected: Sequence[str],
    root: str,
    landmarks: Mapping[str, Mapping[str, tuple[float, float]]] | None,
    geoms: Mapping[str, _Geometry],
) -> dict[str, tuple[float, float, float]]:
    """Standing poses of the selected bodies, placed as in the full standing body when the table
    allows (soles on y = 0, the reference origin of the walk's first body at x = 0)."""
    avail: dict[str, _Geometry] = dict(geoms)
    for s in SEGMENT_NAMES:
        if s not in avail:
            try:
                avail[s] = _geometry(table, s, landmarks)
            except ModelError:
                pass
    # bodies connected to the selection through available segments
    comp = {root}
    grew = True
    while grew:
        grew = False
        for j in JOINT_DEFINITIONS:
            if j.parent in avail and j.child in avail and (j.parent in comp) != (j.child in comp):
                comp.add(j.child)
                comp.add(j.parent)
                grew = True
    start = min(comp, key=lambda s: (_depth(s), SEGMENT_NAMES.index(s)))
    rel = {j.name: j.offset for j in JOINT_DEFINITIONS}
    a0 = _standing_angle(start)
    origin_local = avail[start].local(_SEGMENT_DEFS[start].origin)
    r0 = -_rot(a0, origin_local)  # reference origin of the first body at (0, 0)
    poses = _tree_poses(start, (r0, a0), sorted(comp), avail, rel)

    def glob(body: str, point: str) -> np.ndarray:
        x, y, a = poses[body]
        return np.array([x, y]) + _rot(a, avail[body].local(point))

    feet = [s for s in comp if _SEGMENT_DEFS[s].table == "foot"]
    if feet:
        low = min(glob(f, p)[1] for f in feet for p in ("heel", "toe"))
    else:
        low = min(min(glob(b, p)[1] for p in avail[b].points) for b in comp)
    return {b: (poses[b][0], poses[b][1] - low, poses[b][2]) for b in selected}


# ---------------------------------------------------------------------------------- builder
def build_human_model(
    table: pd.DataFrame,
    *,
    segments: Sequence[str] | None = None,
    name: str = "human15",
    landmarks: Mapping[str, Mapping[str, tuple[float, float]]] | None = None,
    drive: bool = True,
    root: str | None = None,
    root_point: str | None = None,
) -> HumanModel:
    """Build the planar human model, or the sub-model of the selected ``segments``.

    Args:
        table:
            Segment table indexed by segment type (``head, thorax_abdomen, pelvis, upper_arm,
            forearm, hand, thigh, leg, foot``) with columns ``length_m`` (m), ``mass_kg`` (kg, one
            segment), ``com_from_proximal_m`` (m, see the module docs for where it is measured from)
            and ``inertia_kgm2`` (kg·m², about the CoM), e.g.
            :func:`fccf.bodies.anthropometry.segment_table`. Only the rows of the selected segments
            are required.
        segments:
            Body names to include (default: all 15, :data:`SEGMENT_NAMES`); e.g. :data:`RIGHT_LEG`
            or :data:`LOWER_BODY`. They must form a connected part of the joint tree.
        name:
            Model name.
        landmarks:
            Point overrides/additions: ``{segment: {point: (d, n)}}`` in m, in segment coordinates
            (``d`` along u from the segment's reference origin, ``n`` along u⊥; for the foot ``d``
            forward and ``n`` up from the ankle). ``segment`` is a body name (``"foot_r"``) or a
            table segment (``"foot"``: both sides; the sided entry wins). The reference origin
            itself cannot be moved. The key ``"com"`` places the centre of mass itself (e.g.
            Winter's foot CoM, midway between the malleolus and the 5th metatarsal head, off the
            heel → toe line). Otherwise moving the foot's ``heel``/``toe`` moves its CoM too (it
            stays on the heel → toe line at ``com_from_proximal_m`` from the heel).
        drive:
            If True, add the drivers: ``root_position`` (point driver, 2 equations) on
            ``root_point`` of the root, ``root_angle`` (absolute angle of the root's u) and one
            relative-angle driver per joint named after the joint; all constant at the standing
            reference posture (change them with :func:`set_motion`). The model is then fully driven.
        root:
            Body carrying the root drivers (default: the most proximal selected segment, the pelvis
            for the full model, ``thigh_r`` for the right leg).
        root_point:
            Point of the root driven by ``root_position`` (default: the root's reference origin,
            i.e. its proximal joint centre: ``lumbar`` for the pelvis, ``hip`` for a thigh);
            ``"com"`` drives the root's centre of mass.

    Returns:
        HumanModel:
            With the standing reference posture stored as the model's reference pose.

    Raises:
        ModelError:
            Unknown or repeated segment, a selection that is not connected, a table missing a row or
            a column or with invalid values, an unknown root or root point, a bad landmark.

    Examples:
        The right leg of de Leva's reference male: three bodies of 4 coordinates each, two
        joints. Standing, the hip is one thigh length (0.2425 × 1.741 m = 0.4222 m) above the
        knee; with the knee flexed 90° the shank points backwards (−x), horizontal, one shank
        length long.

        >>> import numpy as np
        >>> from fccf.bodies.anthropometry import segment_table
        >>> from fccf.bodies.human import RIGHT_LEG, build_human_model, posture, standing_posture
        >>> table = segment_table(sex="male", age_group="adult", height=1.741, mass=73.0,
        ...                       source="deleva")
        >>> leg = build_human_model(table, segments=RIGHT_LEG)
        >>> leg.model.n_q, leg.root, list(leg.joints)
        (12, 'thigh_r', ['knee_r', 'ankle_r'])
        >>> p = leg.landmark_positions(standing_posture(leg))   # name -> (n_frames, 2), m
        >>> round(float(np.linalg.norm(p["hip_r"] - p["knee_r"])), 4)
        0.4222
        >>> p = leg.landmark_positions(posture(leg, joint_angles={"knee_r": np.pi / 2}))
        >>> shank = p["ankle_r"] - p["knee_r"]
        >>> bool(np.allclose(shank, [[-table.at["leg", "length_m"], 0.0]]))
        True

        The whole model has 15 bodies whose masses add up to the body mass:

        >>> body = build_human_model(table)
        >>> len(body.model.bodies), body.model.n_q, round(body.total_mass, 9)
        (15, 60, 73.0)
    """
    selected = _select(segments)
    table = _prepare_table(table)
    _check_landmark_keys(landmarks)
    geoms = {s: _geometry(table, s, landmarks) for s in selected}

    default_root = min(selected, key=lambda s: (_depth(s), SEGMENT_NAMES.index(s)))
    root = default_root if root is None else root
    if root not in selected:
        raise ModelError(f"root {root!r} is not one of the selected segments {selected}")
    if root_point is None:
        root_point = _SEGMENT_DEFS[root].origin
    if root_point == "com":
        root_local = (0.0, 0.0)
    elif root_point in geoms[root].points:
        root_local = geoms[root].local(root_point)
    else:
        raise ModelError(
            f"root_point {root_point!r} is not a point of the root {root!r} "
            f"(points: {', '.join(sorted(geoms[root].points))}, or 'com')"
        )

    poses = _standing_layout(table, selected, root, landmarks, geoms)
    model = Model(name)
    for s in selected:
        g = geoms[s]
        model.add_body(s, mass=g.mass, inertia=g.inertia, points=g.local_points(), pose=poses[s])

    sel = set(selected)
    joints: dict[str, JointInfo] = {}
    for j in JOINT_DEFINITIONS:
        if j.parent in sel and j.child in sel:
            model.add_revolute(f"{j.name}_joint", body_i=j.parent, point_i=j.point,
                               body_j=j.child, point_j=j.point)
            joints[j.name] = JointInfo(j.name, j.parent, j.child, j.name if drive else None,
                                       j.sign, j.offset, j.motion, j.point, f"{j.name}_joint")

    x, y, a = poses[root]
    rp = np.array([x, y]) + _rot(a, root_local)
    standing_pos = (float(rp[0]), float(rp[1]))
    if drive:
        model.add_point_driver("root_position", body=root, point=root_local,
                               trajectory=Constant(standing_pos))
        model.add_absolute_angle_driver("root_angle", body=root, angle=Constant(float(a)))
        for jn, info in joints.items():
            model.add_relative_angle_driver(jn, body_i=info.proximal, body_j=info.distal,
                                            angle=Constant(float(info.anatomical_offset)))

    return HumanModel(
        model=model,
        table=table,
        segments=selected,
        joints=joints,
        root=root,
        landmarks=_landmark_names(selected, geoms),
        root_point=root_point,
        standing_root_position=standing_pos,
        standing_root_angle=float(a),
    )


def _landmark_names(
    selected: Sequence[str], geoms: Mapping[str, _Geometry]
) -> dict[str, tuple[str, str]]:
    sel = set(selected)
    out: dict[str, tuple[str, str]] = {}
    joint_points: dict[str, set[str]] = {s: set() for s in selected}
    for j in JOINT_DEFINITIONS:
        for body in (j.child, j.parent):
            if body in sel and j.point in geoms[body].points:
                out[j.name] = (body, j.point)
                break
        for body in (j.child, j.parent):
            if body in sel:
                joint_points[body].add(j.point)
    for s in selected:
        for p in geoms[s].points:
            if p in joint_points[s]:
                continue
            key = f"{p}{_side_suffix(s)}"
            out[key if key not in out else f"{s}.{p}"] = (s, p)
    return out


# ---------------------------------------------------------------------------------- postures
def _pose_dict(
    hm: HumanModel,
    root_position: Sequence[float],
    root_angle: float,
    relative: Mapping[str, float],
) -> dict[str, tuple[float, float, float]]:
    geoms = {
        b.name: _Geometry(b.mass, b.inertia, 0.0, (0.0, 0.0), dict(b.points))
        for b in hm.model.bodies
    }
    r_root = np.asarray(root_position, float) - _rot(root_angle, hm.root_local)
    rel = {**{j.name: j.offset for j in JOINT_DEFINITIONS}, **relative}
    return _tree_poses(hm.root, (r_root, float(root_angle)), hm.segments, geoms, rel)


def posture(
    hm: HumanModel,
    *,
    root_position: Sequence[float] | None = None,
    root_angle: float | None = None,
    joint_angles: Mapping[str, float] | None = None,
) -> np.ndarray:
    """Coordinates ``q: (n_q,)`` of one posture, by forward kinematics (exactly on the joints).

    Args:
        hm:
            The model, from :func:`build_human_model`.
        root_position:
            ``(2,)`` position (m) of the root point (default: standing).
        root_angle:
            Absolute angle (rad) of the root's u (default: standing).
        joint_angles:
            Joint name -> anatomical angle (rad); missing joints: 0, standing.

    Returns:
        ``q``, ``(n_q,)``: per body ``[x, y, u_x, u_y]`` (point in m, unit vector).

    Raises:
        ModelError: a joint name that is not in the model.
    """
    pos = (hm.standing_root_position if root_position is None
           else as_numbers(root_position, 2, "posture: root_position (x, y in m)"))
    ang = (hm.standing_root_angle if root_angle is None
           else as_numbers(root_angle, 1, "posture: root_angle (rad)")[0])
    rel = {}
    for jn, val in dict(joint_angles or {}).items():
        if jn not in hm.joints:
            raise ModelError(
                f"joint_angles: unknown joint {jn!r} in model {hm.model.name!r} "
                f"(joints: {', '.join(hm.joints) or 'none'})"
            )
        rel[jn] = float(hm.joints[jn].relative_from_anatomical(float(val)))
    return hm.model.q_from_poses(_pose_dict(hm, pos, ang, rel))


def standing_posture(hm: HumanModel) -> np.ndarray:
    """Coordinates ``q: (n_q,)`` of the standing reference posture (all anatomical angles 0,
    segments vertical, feet flat with the soles on y = 0 when the table allows).

    Args:
        hm:
            The model, from :func:`build_human_model`.
    """
    return posture(hm)


def set_motion(
    hm: HumanModel,
    *,
    time: np.ndarray,
    root_position: np.ndarray | None = None,
    root_angle: np.ndarray | None = None,
    joint_angles: Mapping[str, np.ndarray] | None = None,
) -> None:
    """Replace driver functions with sampled trajectories (quintic splines,
    :class:`fccf.engine.functions.SampledTrajectory`).

    The model's reference pose is reset to the posture at ``time[0]`` (forward kinematics of the
    drivers' values there) so that position analysis starts on the solution.

    Args:
        hm:
            The model, from :func:`build_human_model` (built with drivers); changed in place.
        time:
            Sample times ``(n,)`` in s, strictly increasing.
        root_position:
            ``(n, 2)`` positions (m) of the root point, or None to keep the current driver.
        root_angle:
            ``(n,)`` absolute angles (rad) of the root's u (standing: −π/2; foot root: 0), or None.
        joint_angles:
            Joint name -> ``(n,)`` **anatomical** angles (rad); converted to relative angles
            ``θ_rel = offset + sign · angle``. Joints not given keep their current driver.
    """
    model = hm.model
    names = {c.name for c in model.drivers}
    if "root_angle" not in names:
        raise ModelError(f"model {model.name!r} has no drivers (built with drive=False)")
    t = np.asarray(time, float)
    if t.ndim != 1 or t.shape[0] < 2:
        raise ModelError(f"set_motion: time must be 1-D with >= 2 samples, got shape {t.shape}")
    n = t.shape[0]

    def arr(value: object, shape: tuple[int, ...], what: str) -> np.ndarray:
        a = np.asarray(value, float)
        if a.shape != shape:
            raise ModelError(f"set_motion: {what} must have shape {shape}, got {a.shape}")
        return a

    new: dict[str, object] = {}
    if root_position is not None:
        new["root_position"] = SampledTrajectory(t, arr(root_position, (n, 2), "root_position"),
                                                 where="set_motion: root_position")
    if root_angle is not None:
        new["root_angle"] = SampledTrajectory(t, arr(root_angle, (n,), "root_angle"),
                                              where="set_motion: root_angle")
    for jn, vals in dict(joint_angles or {}).items():
        if jn not in hm.joints:
            raise ModelError(
                f"set_motion: unknown joint {jn!r} in model {model.name!r} "
                f"(joints: {', '.join(hm.joints) or 'none'})"
            )
        j = hm.joints[jn]
        rel = j.relative_from_anatomical(arr(vals, (n,), f"joint_angles[{jn!r}]"))
        new[j.driver] = SampledTrajectory(t, rel, where=f"set_motion: joint_angles[{jn!r}] "
                                                        f"(driver {j.driver!r})")
    for name, function in new.items():
        model.set_driver_function(name, function)
    # reference pose at the first sample
    t0 = t[:1]
    pos0 = model.constraint("root_position").trajectory.value(t0).reshape(2)
    ang0 = float(model.constraint("root_angle").target(t0)[0])
    rel0 = {jn: float(model.constraint(j.driver).target(t0)[0]) for jn, j in hm.joints.items()}
    model.reference_pose.update(_pose_dict(hm, pos0, ang0, rel0))
