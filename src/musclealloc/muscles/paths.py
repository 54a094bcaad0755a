"""Muscle paths on a fully Cartesian (FCCF) model and their generalized forces.

A :class:`~musclealloc.muscles.sets.MuscleSet` stores each path point in a *segment* frame
(``docs/conventions.md``): ``d`` along the segment axis from the segment's reference origin
(its proximal joint centre; for the foot the ankle), ``n`` along ``u⊥``. :func:`attach_muscles`
maps every segment to a body of a :class:`fccf.engine.model.Model` and the point to body-local
coordinates::

    ξ = ξ_origin + d,      η = η_origin + n,

with ``(ξ_origin, η_origin)`` the local coordinates of the body point that is the segment's
reference origin (``origins``, default :data:`DEFAULT_ORIGINS`). The global position of a path
point is then ``r_p = C_p q_b`` (:mod:`fccf.engine.body`).

Geometry (method paper, Eqs. 6–10)
----------------------------------
For the active points ``p_0 … p_k`` of a muscle (a conditional via point is active only while its
joint's anatomical angle lies in the condition's range, :class:`JointAngle`), with unit segment
directions ``d_{j,j+1} = (p_{j+1} − p_j)/|p_{j+1} − p_j|``::

    l_mt = Σ_j |p_{j+1} − p_j|                           (m)

(a point's out-of-plane offset ``w``, :class:`~musclealloc.muscles.sets.PathPointDef`, is constant
under planar motion: with it ``|p_{j+1} − p_j|`` is the 3-D length ``sqrt(|Δp|² + Δw²)`` and
``d_{j,j+1} = Δp / sqrt(|Δp|² + Δw²)`` the in-plane part of the 3-D unit direction; every
    formula below holds unchanged) v_mt = Σ_j d_{j,j+1} · (ṙ_{j+1} − ṙ_j)                (m/s, > 0
    lengthening) F_p_j = F (d_{j,j+1} − d_{j−1,j})                     (force on p_j; one term at
    the ends) g_m = Σ_j C_{p_j}ᵀ F_p_j        (mapped on the body of p_j, summed per body)

With ``F = 1`` this is the *unit-tension generalized force* ``G_m``. Since
``∂|p_{j+1} − p_j|/∂p_j = −d_{j,j+1}`` and ``∂p_j/∂q = C_{p_j}``, ``G_m = −∂l_mt/∂q`` and
``v_mt = −G_m · q̇`` (both checked in the tests). The muscle's generalized force with the Hill
model of :mod:`musclealloc.muscles.mtu` is ``g_m = (a_m f_ce,m + f_pe,m) G_m`` (paper Eq. 10), so
the equations of motion of a frame read::

    Φ_qᵀ λ − χᵀ a = g_ext + g_pe − M q̈,     χ_m = f_ce,m G_m,  g_pe = Σ_m f_pe,m G_m.

A conditional point switches the path discontinuously: when it is dropped the two segments
through it are replaced by the straight segment between its neighbours, so ``l_mt`` *jumps* by
``|p_b − p_a| + |p_c − p_b| − |p_c − p_a| ≥ 0`` at the bound (as OpenSim's ConditionalPathPoint;
bounds inclusive). Between switches everything is smooth.

Shapes and units (frames first)
-------------------------------
``q, qd: (n_frames, n_q)`` (or ``(n_q,)`` for one frame); lengths m, velocities m/s, forces N,
angles rad. Per muscle ``m`` with ``n_p`` candidate points: positions ``(n_frames, n_p, 2)``,
activity ``(n_frames, n_p)``. Over the set: ``l_mt, v_mt, f_ce, f_pe: (n_frames, n_muscles)``,
``G`` and ``χ``: ``(n_frames, n_muscles, n_q)``, ``g_pe: (n_frames, n_q)``. Muscles are in the
set's order. Everything is vectorised over frames (loops run over muscles and points only).

Examples:
    A vertical shank with the ankle at the origin and a horizontal foot; a muscle from the shank
    0.08 m above the ankle to the heel 0.06 m behind it. Its length is the hypotenuse,
    √(0.06² + 0.08²) = 0.1 m, and a tension of 1000 N pulls the two points toward each other
    along the unit direction (0.6, 0.8): (∓600, ∓800) N. About the ankle the heel's force makes
    (−0.06)(800) − 0 · 600 = −48 N·m (a moment arm of 0.06 · 0.08 / 0.1 = 0.048 m; clockwise:
    it lifts the heel).

    >>> import numpy as np
    >>> from fccf.engine.model import Model
    >>> from musclealloc.muscles.mtu import MuscleParameters
    >>> from musclealloc.muscles.paths import attach_muscles, muscle_point_forces, path_geometry
    >>> from musclealloc.muscles.sets import MuscleDefinition, MuscleSet, PathPointDef
    >>> model = Model("ankle")
    >>> shank = model.add_body("shank", mass=3.0, inertia=0.05,
    ...                        points={"knee": (-0.25, 0.0), "ankle": (0.25, 0.0)})
    >>> foot = model.add_body("foot", mass=1.0, inertia=0.01, points={"ankle": (-0.05, 0.0)})
    >>> q = model.q_from_poses({"shank": (0.0, 0.25, -np.pi / 2), "foot": (0.05, 0.0, 0.0)})
    >>> soleus = MuscleDefinition(
    ...     params=MuscleParameters("soleus", max_isometric_force=1000.0,
    ...                             optimal_fiber_length=0.05, tendon_slack_length=0.03,
    ...                             pennation_at_optimal=0.0),
    ...     path=[PathPointDef("leg", d=0.42, n=0.0),       # 0.42 m below the knee
    ...           PathPointDef("foot", d=-0.06, n=0.0)])    # 0.06 m behind the ankle
    >>> paths = attach_muscles(MuscleSet("example", [soleus]), model,
    ...                        bodies={"leg": "shank", "foot": "foot"})
    >>> geo = path_geometry(paths, q)
    >>> geo.l_mt                                    # m, (n_frames, n_muscles)
    array([[0.1]])
    >>> pf = muscle_point_forces(paths, q, [1000.0])["soleus"]
    >>> pf.forces                                   # N, (n_frames, n_points, 2)
    array([[[-600., -800.],
            [ 600.,  800.]]])
    >>> heel, force = pf.positions[0, 1], pf.forces[0, 1]
    >>> round(float(heel[0] * force[1] - heel[1] * force[0]), 6)   # N·m about the ankle
    -48.0
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Literal

import numpy as np
from numpy.typing import ArrayLike

from fccf.engine.body import wrap_angle as _wrap
from fccf.engine.model import Model
from musclealloc.exceptions import MuscleError
from musclealloc.muscles.curves import THELEN2003, CurveSet
from musclealloc.muscles.mtu import MTUState, MuscleParameters, mtu_forces
from musclealloc.muscles.sets import MuscleSet, PathCondition

__all__ = [
    "DEFAULT_ORIGINS",
    "DEFAULT_JOINTS",
    "JointAngle",
    "PathPoint",
    "MusclePath",
    "MusclePaths",
    "PathGeometry",
    "MuscleForces",
    "MusclePointForces",
    "MuscleLoad",
    "attach_muscles",
    "path_geometry",
    "muscle_generalized_forces",
    "generalized_muscle_force",
    "muscle_point_forces",
]

#: Segment -> name of the body point that is the segment's reference origin
#: (``docs/conventions.md``: the proximal joint centre; pelvis: lumbar; head: neck).
DEFAULT_ORIGINS: dict[str, str] = {
    "head": "neck",
    "thorax_abdomen": "neck",
    "pelvis": "lumbar",
    "upper_arm": "shoulder",
    "forearm": "elbow",
    "hand": "wrist",
    "thigh": "hip",
    "leg": "knee",
    "foot": "ankle",
}

#: Joint -> (proximal segment, distal segment, sign, offset rad) of its anatomical angle
#: ``sign · (θ(u_proximal → u_distal) − offset)`` (``docs/conventions.md``; the same definitions as
#: :data:`fccf.bodies.human.JOINT_DEFINITIONS`). Used for path conditions when ``joints`` does not
# name
#: the joint.
DEFAULT_JOINTS: dict[str, tuple[str, str, float, float]] = {
    "hip": ("pelvis", "thigh", 1.0, 0.0),
    "knee": ("thigh", "leg", -1.0, 0.0),
    "ankle": ("leg", "foot", 1.0, math.pi / 2),
    "shoulder": ("thorax_abdomen", "upper_arm", 1.0, 0.0),
    "elbow": ("upper_arm", "forearm", 1.0, 0.0),
    "wrist": ("forearm", "hand", 1.0, 0.0),
    "neck": ("thorax_abdomen", "head", -1.0, 0.0),
    "lumbar": ("pelvis", "thorax_abdomen", -1.0, 0.0),
}

_UNSIDED = ("head", "thorax_abdomen", "pelvis")




def _as_frames(model: Model, q: ArrayLike, label: str = "q") -> np.ndarray:
    arr = np.atleast_2d(np.asarray(q, dtype=float))
    if arr.ndim != 2 or arr.shape[1] != model.n_q:
        raise MuscleError(
            f"{label} must have shape (n_frames, {model.n_q}) for model {model.name!r}, "
            f"got {np.shape(q)}"
        )
    if not np.all(np.isfinite(arr)):
        bad = np.unique(np.nonzero(~np.isfinite(arr))[0])[:10]
        raise MuscleError(f"{label} must be finite (non-finite at frames {bad.tolist()})")
    return arr


# ---------------------------------------------------------------------------------- joint angles
@dataclass(frozen=True)
class JointAngle:
    """The anatomical angle of a joint between two bodies of a model (rad)::

        angle = sign · wrap(θ(u_proximal → u_distal) − offset),

    ``θ`` being the CCW angle from the proximal body's axis ``u`` to the distal body's ``u`` and
    ``wrap`` to [−π, π). The default (``sign = −1``, ``offset = 0``) is knee flexion; ankle
    dorsiflexion is ``JointAngle(leg, foot, sign=1.0, offset=π/2)``, hip flexion
    ``JointAngle(pelvis, thigh, sign=1.0)`` (``docs/conventions.md``).
    """

    proximal_body: str
    distal_body: str
    sign: float = -1.0
    offset: float = 0.0

    def __post_init__(self) -> None:
        if self.sign not in (1.0, -1.0):
            raise MuscleError(f"JointAngle: sign must be +1 or -1, got {self.sign!r}")
        if not math.isfinite(float(self.offset)):
            raise MuscleError(f"JointAngle: offset must be finite (rad), got {self.offset!r}")
        object.__setattr__(self, "sign", float(self.sign))
        object.__setattr__(self, "offset", float(self.offset))

    def check(self, model: Model, *, where: str = "") -> None:
        """Raise :class:`MuscleError` if a body is not in ``model``."""
        for label, b in (("proximal_body", self.proximal_body), ("distal_body", self.distal_body)):
            if b not in {x.name for x in model.bodies}:
                pre = f"{where}: " if where else ""
                raise MuscleError(
                    f"{pre}joint angle {label} {b!r} is not a body of model {model.name!r} "
                    f"(bodies: {', '.join(x.name for x in model.bodies)})"
                )

    def relative(self, model: Model, q: ArrayLike) -> np.ndarray:
        """θ(u_proximal → u_distal) (rad, in (−π, π]), ``(n_frames,)``."""
        qq = _as_frames(model, q)
        up = qq[:, model.q_slice(self.proximal_body)][:, 2:4]
        ud = qq[:, model.q_slice(self.distal_body)][:, 2:4]
        cross = up[:, 0] * ud[:, 1] - up[:, 1] * ud[:, 0]
        dot = np.sum(up * ud, axis=1)
        return np.arctan2(cross, dot)

    def angle(self, model: Model, q: ArrayLike) -> np.ndarray:
        """Anatomical angle (rad), ``(n_frames,)``."""
        return self.sign * _wrap(self.relative(model, q) - self.offset)

    def relative_from_anatomical(self, angle: ArrayLike) -> np.ndarray:
        """θ_rel (rad) of an anatomical angle (rad): ``offset + sign · angle``."""
        return self.offset + self.sign * np.asarray(angle, float)


# ---------------------------------------------------------------------------------- attached paths
@dataclass(frozen=True)
class PathPoint:
    """One path point attached to a body: local coordinates ``(ξ, η)`` (m) on ``body``.

    ``condition`` and ``joint`` (both or neither) make it a conditional via point, active while
    ``condition.lower <= joint.angle(q) <= condition.upper``.
    """

    segment: str
    body: str
    body_index: int
    local: tuple[float, float]
    condition: PathCondition | None = None
    joint: JointAngle | None = None
    w: float = 0.0

    def matrix(self) -> np.ndarray:
        """``C_p`` (2×4)."""
        xi, eta = self.local
        return np.array([[1.0, 0.0, xi, -eta], [0.0, 1.0, eta, xi]])


@dataclass(frozen=True)
class MusclePath:
    """A muscle's parameters and its attached path (origin first, insertion last)."""

    params: MuscleParameters
    points: tuple[PathPoint, ...]
    muscle_group: str | None = None

    @property
    def name(self) -> str:
        """Muscle name."""
        return self.params.name

    @property
    def n_points(self) -> int:
        """Number of candidate path points (conditional ones included)."""
        return len(self.points)

    @property
    def bodies(self) -> tuple[str, ...]:
        """Body of each candidate point."""
        return tuple(p.body for p in self.points)


@dataclass
class MusclePaths:
    """A muscle set attached to a model (built by :func:`attach_muscles`).

    Attributes:
        model: the :class:`fccf.engine.model.Model`.
        muscle_set: the source :class:`~musclealloc.muscles.sets.MuscleSet`.
        muscles: the attached paths, in the set's order.
        bodies: segment -> body name used.
        origins: segment -> reference-origin point name used.
        joints: joint name -> :class:`JointAngle` used by path conditions.
    """

    model: Model
    muscle_set: MuscleSet
    muscles: list[MusclePath]
    bodies: dict[str, str] = field(default_factory=dict)
    origins: dict[str, str] = field(default_factory=dict)
    joints: dict[str, JointAngle] = field(default_factory=dict)

    def __len__(self) -> int:
        return len(self.muscles)

    @property
    def names(self) -> list[str]:
        """Muscle names in order."""
        return [m.name for m in self.muscles]

    @property
    def n_muscles(self) -> int:
        """Number of muscles."""
        return len(self.muscles)

    @property
    def parameters(self) -> list[MuscleParameters]:
        """Muscle parameters in order (for :func:`musclealloc.muscles.mtu.mtu_forces`)."""
        return [m.params for m in self.muscles]

    def index(self, name: str) -> int:
        """Position of muscle ``name``."""
        try:
            return self.names.index(name)
        except ValueError:
            raise MuscleError(
                f"no muscle {name!r} attached (muscles: {', '.join(self.names)})"
            ) from None

    def active(self, q: ArrayLike) -> list[np.ndarray]:
        """Per muscle, which candidate points are in the path: ``(n_frames, n_p)`` booleans."""
        qq = _as_frames(self.model, q)
        cache: dict[JointAngle, np.ndarray] = {}
        out = []
        for m in self.muscles:
            a = np.ones((qq.shape[0], m.n_points), dtype=bool)
            for j, p in enumerate(m.points):
                if p.condition is None or p.joint is None:
                    continue
                if p.joint not in cache:
                    cache[p.joint] = p.joint.angle(self.model, qq)
                a[:, j] = p.condition.is_active(cache[p.joint])
            out.append(a)
        return out

    def geometry(
        self,
        q: ArrayLike,
        qd: ArrayLike | None = None,
        *,
        active: Sequence[np.ndarray] | None = None,
    ) -> PathGeometry:
        """Path geometry over frames; see :func:`path_geometry`."""
        return path_geometry(self, q, qd, active=active)


def _resolve_joint(
    name: str,
    joints: Mapping[str, JointAngle],
    bodies: Mapping[str, str],
    model: Model,
    muscle: str,
) -> JointAngle:
    if name in joints:
        ja = joints[name]
        if not isinstance(ja, JointAngle):
            raise MuscleError(
                f"muscle {muscle!r}: joints[{name!r}] must be a JointAngle, got {type(ja).__name__}"
            )
    elif name in DEFAULT_JOINTS:
        prox, dist, sign, offset = DEFAULT_JOINTS[name]
        missing = [s for s in (prox, dist) if s not in bodies]
        if missing:
            raise MuscleError(
                f"muscle {muscle!r}: its path condition needs joint {name!r}, which is not in "
                f"`joints` and whose segment(s) {missing} have no body in `bodies`; pass "
                f"joints={{{name!r}: JointAngle(...)}}"
            )
        ja = JointAngle(bodies[prox], bodies[dist], sign=sign, offset=offset)
    else:
        raise MuscleError(
            f"muscle {muscle!r}: its path condition refers to joint {name!r}, which is not in "
            f"`joints` (given: {', '.join(joints) or 'none'})"
        )
    ja.check(model, where=f"muscle {muscle!r}, joint {name!r}")
    return ja


def attach_muscles(
    muscle_set: MuscleSet,
    model: Model,
    *,
    bodies: Mapping[str, str] | None = None,
    origins: Mapping[str, str] | None = None,
    joints: Mapping[str, JointAngle] | None = None,
) -> MusclePaths:
    """Attach the paths of ``muscle_set`` to the bodies of ``model``.

    Args:
        muscle_set: the muscles (path points in segment frames).
        model: a model whose bodies carry the segments' reference-origin points.
        bodies: segment -> body name, e.g. ``{"thigh": "thigh_r", "leg": "leg_r", "foot":
            "foot_r"}``. Default, per segment: ``"<segment>_<side>"`` with the set's side for
            limb segments (head, thorax_abdomen, pelvis unsided), or ``"<segment>"`` when the
            model has no body of the sided name but one of the segment's own (a one-leg model
            with bodies ``thigh``, ``leg``, ``foot``).
        origins: segment -> name of the body point that is the segment's reference origin;
            merged over :data:`DEFAULT_ORIGINS` (thigh: hip, leg: knee, foot: ankle, ...).
        joints: joint name (as in the path conditions, e.g. ``"knee"``) -> :class:`JointAngle`.
            Joints not given are built from :data:`DEFAULT_JOINTS` and ``bodies``.

    Returns:
        :class:`MusclePaths`.

    Raises:
        MuscleError: naming the muscle and the segment, body, point or joint that is missing.
    """
    if not isinstance(muscle_set, MuscleSet):
        raise MuscleError(f"attach_muscles: expected a MuscleSet, got {type(muscle_set).__name__}")
    if not isinstance(model, Model):
        raise MuscleError(f"attach_muscles: expected a fccf Model, got {type(model).__name__}")
    body_names = [b.name for b in model.bodies]
    if bodies is None:
        side = muscle_set.side
        bodies = {}
        for s in muscle_set.segments:
            sided = s if (s in _UNSIDED or not side) else f"{s}_{side}"
            # (a model without the sided body but with the segment's own name: that one; else
            # the sided name, which the error below names)
            bodies[s] = s if (sided not in body_names and s in body_names) else sided
    bodies = {str(k): str(v) for k, v in dict(bodies).items()}
    origins = {**DEFAULT_ORIGINS, **{str(k): str(v) for k, v in dict(origins or {}).items()}}
    joints = dict(joints or {})

    used_joints: dict[str, JointAngle] = {}
    muscles: list[MusclePath] = []
    for m in muscle_set.muscles:
        pts: list[PathPoint] = []
        for i, p in enumerate(m.path):
            if p.segment not in bodies:
                raise MuscleError(
                    f"muscle {m.name!r}: path point {i} is on segment {p.segment!r}, which has no "
                    f"body in `bodies` (given: {', '.join(f'{k}->{v}' for k, v in bodies.items())})"
                )
            body = bodies[p.segment]
            if body not in body_names:
                raise MuscleError(
                    f"muscle {m.name!r}: segment {p.segment!r} maps to body {body!r}, which is "
                    f"not in model {model.name!r} (bodies: {', '.join(body_names)})"
                )
            if p.segment not in origins:
                raise MuscleError(
                    f"muscle {m.name!r}: no reference-origin point for segment {p.segment!r} "
                    "(pass origins={segment: point name})"
                )
            bobj = model.body(body)
            origin = origins[p.segment]
            if origin not in bobj.points:
                raise MuscleError(
                    f"muscle {m.name!r}: body {body!r} (segment {p.segment!r}) has no point "
                    f"{origin!r}, the segment's reference origin (points: "
                    f"{', '.join(sorted(bobj.points)) or 'none'})"
                )
            xi0, eta0 = bobj.points[origin]
            ja = None
            if p.condition is not None:
                jn = p.condition.joint
                ja = used_joints.get(jn) or _resolve_joint(jn, joints, bodies, model, m.name)
                used_joints[jn] = ja
            pts.append(
                PathPoint(
                    segment=p.segment,
                    body=body,
                    body_index=model.index(body),
                    local=(xi0 + p.d, eta0 + p.n),
                    condition=p.condition,
                    joint=ja,
                    w=p.w,
                )
            )
        muscles.append(MusclePath(params=m.params, points=tuple(pts), muscle_group=m.muscle_group))
    used_bodies = {s: bodies[s] for s in muscle_set.segments if s in bodies}
    used_origins = {s: origins[s] for s in muscle_set.segments if s in origins}
    return MusclePaths(
        model=model,
        muscle_set=muscle_set,
        muscles=muscles,
        bodies=used_bodies,
        origins=used_origins,
        joints=used_joints,
    )


# ---------------------------------------------------------------------------------- geometry
@dataclass
class PathGeometry:
    """Path geometry of every muscle over frames.

    Per muscle ``m`` (lists in the set's order; ``n_p`` candidate points of that muscle):

    Attributes:
        names: muscle names.
        points: global positions of all candidate points (m), ``(n_frames, n_p, 2)``; inactive
            conditional points are included (their position is where they would be).
        active: which points are in the path, ``(n_frames, n_p)`` booleans.
        next_point: index of the next active point after each point, ``(n_frames, n_p)``
            (meaningful where a segment starts: ``starts``).
        starts: a straight segment starts at this point (active and not the insertion).
        directions: unit direction of the segment starting at each point, toward the next active
            point, ``(n_frames, n_p, 2)`` (its in-plane part when the points have out-of-plane
            offsets); zero where no segment starts.
        segment_lengths: length of that segment (m), ``(n_frames, n_p)``; zero where none.
        unit_point_forces: force on each point per newton of tension,
            ``d_{j,j+1} − d_{j−1,j}``, ``(n_frames, n_p, 2)``; zero on inactive points.
        l_mt: musculotendon length (m), ``(n_frames, n_muscles)``.
        v_mt: lengthening velocity (m/s), ``(n_frames, n_muscles)``, or ``None`` without ``qd``.
        unit_forces: ``G``, generalized force per newton of tension = −∂l_mt/∂q,
            ``(n_frames, n_muscles, n_q)``.
    """

    names: list[str]
    points: list[np.ndarray]
    active: list[np.ndarray]
    next_point: list[np.ndarray]
    starts: list[np.ndarray]
    directions: list[np.ndarray]
    segment_lengths: list[np.ndarray]
    unit_point_forces: list[np.ndarray]
    l_mt: np.ndarray
    v_mt: np.ndarray | None
    unit_forces: np.ndarray

    @property
    def n_frames(self) -> int:
        """Number of frames."""
        return self.l_mt.shape[0]

    def active_points(self, muscle: int | str, frame: int) -> np.ndarray:
        """Global positions (m) of the active points of one muscle in one frame, ``(k, 2)``
        (for drawing)."""
        m = self.names.index(muscle) if isinstance(muscle, str) else int(muscle)
        return self.points[m][frame][self.active[m][frame]]


def _neighbours(active: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Next and previous active point of every point, ``(n_frames, n_p)`` each.

    ``next[f, j] = min{k > j : active[f, k]}`` (``n_p`` if none), ``prev[f, j] =
    max{k < j : active[f, k]}`` (``−1`` if none), by running minima/maxima (no frame loop).
    """
    n_f, n_p = active.shape
    ar = np.arange(n_p)
    fwd = np.where(active, ar, n_p)
    min_from = np.minimum.accumulate(fwd[:, ::-1], axis=1)[:, ::-1]  # min over k >= j
    nxt = np.full((n_f, n_p), n_p)
    nxt[:, :-1] = min_from[:, 1:]
    bwd = np.where(active, ar, -1)
    max_to = np.maximum.accumulate(bwd, axis=1)  # max over k <= j
    prv = np.full((n_f, n_p), -1)
    prv[:, 1:] = max_to[:, :-1]
    return nxt, prv


def path_geometry(
    paths: MusclePaths,
    q: ArrayLike,
    qd: ArrayLike | None = None,
    *,
    active: Sequence[np.ndarray] | None = None,
) -> PathGeometry:
    """Active path points, lengths, velocities, directions and unit generalized forces.

    Args:
        paths: from :func:`attach_muscles`.
        q: coordinates ``(n_frames, n_q)``.
        qd: velocities ``(n_frames, n_q)``; without them ``v_mt`` is ``None``.
        active: optional per-muscle ``(n_frames, n_p)`` activity overriding the path
            conditions (e.g. to keep the path fixed while differentiating); the origin and
            insertion must stay active.

    Raises:
        MuscleError: two consecutive active points coincide (direction undefined), naming the
            muscle, the points and the frames; bad shapes.
    """
    model = paths.model
    qq = _as_frames(model, q)
    n_f = qq.shape[0]
    vv = None if qd is None else _as_frames(model, qd, "qd")
    if vv is not None and vv.shape != qq.shape:
        raise MuscleError(f"qd must have the shape of q {qq.shape}, got {vv.shape}")
    if active is None:
        act_list = paths.active(qq)
    else:
        act_list = [np.asarray(a, dtype=bool) for a in active]
        if len(act_list) != paths.n_muscles:
            raise MuscleError(f"active: expected {paths.n_muscles} arrays, got {len(act_list)}")
        for m, a in zip(paths.muscles, act_list, strict=True):
            if a.shape != (n_f, m.n_points):
                raise MuscleError(
                    f"muscle {m.name!r}: active must have shape {(n_f, m.n_points)}, got {a.shape}"
                )
            if not (np.all(a[:, 0]) and np.all(a[:, -1])):
                raise MuscleError(f"muscle {m.name!r}: the origin and insertion must be active")

    n_m, n_q = paths.n_muscles, model.n_q
    l_mt = np.zeros((n_f, n_m))
    v_mt = None if vv is None else np.zeros((n_f, n_m))
    G = np.zeros((n_f, n_m, n_q))
    out_pts, out_nxt, out_starts, out_dir, out_len, out_fp = [], [], [], [], [], []
    for k, (m, act) in enumerate(zip(paths.muscles, act_list, strict=True)):
        n_p = m.n_points
        mats = [p.matrix() for p in m.points]
        P = np.empty((n_f, n_p, 2))
        for j, (p, c) in enumerate(zip(m.points, mats, strict=True)):
            b = p.body_index
            P[:, j, :] = qq[:, 4 * b : 4 * b + 4] @ c.T
        nxt, prv = _neighbours(act)
        starts = act.copy()
        starts[:, -1] = False
        nxt_c = np.minimum(nxt, n_p - 1)
        P_next = np.take_along_axis(P, nxt_c[:, :, None], axis=1)
        seg = np.where(starts[:, :, None], P_next - P, 0.0)
        W = np.array([p.w for p in m.points])
        dw = np.where(starts, W[nxt_c] - W[None, :], 0.0)  # constant out-of-plane offsets
        length = np.sqrt(seg[..., 0] ** 2 + seg[..., 1] ** 2 + dw**2)
        degenerate = starts & (length <= 1e-12)
        if np.any(degenerate):
            f_bad, j_bad = np.nonzero(degenerate)
            raise MuscleError(
                f"muscle {m.name!r}: path points {int(j_bad[0])} and "
                f"{int(nxt[f_bad[0], j_bad[0]])} coincide at frames "
                f"{np.unique(f_bad)[:10].tolist()}: the direction of the segment is undefined"
            )
        safe = np.where(starts, length, 1.0)
        e = seg / safe[..., None]  # zero where no segment starts
        e_in = np.take_along_axis(e, np.maximum(prv, 0)[:, :, None], axis=1)
        e_in = np.where((act & (prv >= 0))[:, :, None], e_in, 0.0)
        fp = np.where(act[:, :, None], e - e_in, 0.0)
        l_mt[:, k] = length.sum(axis=1)
        if vv is not None:
            V = np.empty((n_f, n_p, 2))
            for j, (p, c) in enumerate(zip(m.points, mats, strict=True)):
                b = p.body_index
                V[:, j, :] = vv[:, 4 * b : 4 * b + 4] @ c.T
            V_next = np.take_along_axis(V, nxt_c[:, :, None], axis=1)
            v_mt[:, k] = np.sum(e * (V_next - V), axis=(1, 2))
        for j, (p, c) in enumerate(zip(m.points, mats, strict=True)):
            b = p.body_index
            G[:, k, 4 * b : 4 * b + 4] += fp[:, j, :] @ c
        out_pts.append(P)
        out_nxt.append(nxt)
        out_starts.append(starts)
        out_dir.append(e)
        out_len.append(length)
        out_fp.append(fp)
    return PathGeometry(
        names=paths.names,
        points=out_pts,
        active=act_list,
        next_point=out_nxt,
        starts=out_starts,
        directions=out_dir,
        segment_lengths=out_len,
        unit_point_forces=out_fp,
        l_mt=l_mt,
        v_mt=v_mt,
        unit_forces=G,
    )


# ---------------------------------------------------------------------------------- forces
def _forces_array(paths: MusclePaths, forces: ArrayLike, n_f: int, label: str) -> np.ndarray:
    arr = np.asarray(forces, dtype=float)
    n_m = paths.n_muscles
    if arr.shape == (n_m,) or arr.ndim == 0:
        arr = np.broadcast_to(arr, (n_f, n_m))
    if arr.shape != (n_f, n_m):
        raise MuscleError(f"{label} must have shape ({n_f}, {n_m}) or ({n_m},), got {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise MuscleError(f"{label} must be finite")
    return arr


@dataclass
class MuscleForces:
    """Force capacity of the muscles and its generalized forces over frames.

    Attributes:
        names: muscle names (column order).
        l_mt, v_mt: musculotendon length (m) and lengthening velocity (m/s),
            ``(n_frames, n_muscles)``.
        unit_forces: ``G`` = −∂l_mt/∂q per newton, ``(n_frames, n_muscles, n_q)``.
        f_ce: available contractile force at a = 1 (N), ``(n_frames, n_muscles)``.
        f_pe: passive force (N), ``(n_frames, n_muscles)``.
        chi: ``χ = f_ce[..., None] · G`` (rows ĝ_CE,m of paper Eq. 10),
            ``(n_frames, n_muscles, n_q)``.
        g_pe: ``Σ_m f_pe,m G_m`` (N or N·m per coordinate), ``(n_frames, n_q)``.
        state: the :class:`~musclealloc.muscles.mtu.MTUState` (fibre lengths, slack flags, ...).
        geometry: the :class:`PathGeometry` used.
        f0: maximum isometric forces (N), ``(n_muscles,)``.

    The EOM of a frame read ``Φ_qᵀ λ − χᵀ a = g_ext + g_pe − M q̈``.
    """

    names: list[str]
    l_mt: np.ndarray
    v_mt: np.ndarray
    unit_forces: np.ndarray
    f_ce: np.ndarray
    f_pe: np.ndarray
    chi: np.ndarray
    g_pe: np.ndarray
    state: MTUState
    geometry: PathGeometry
    f0: np.ndarray

    def _activations(self, a: ArrayLike) -> np.ndarray:
        arr = np.asarray(a, dtype=float)
        n_f, n_m = self.f_ce.shape
        if arr.shape == (n_m,) or arr.ndim == 0:
            arr = np.broadcast_to(arr, (n_f, n_m))
        if arr.shape != (n_f, n_m):
            raise MuscleError(
                f"activations must have shape ({n_f}, {n_m}) or ({n_m},), got {arr.shape}"
            )
        return arr

    def forces(self, a: ArrayLike) -> np.ndarray:
        """MTU forces (N) at activations ``a`` (``(n_frames, n_m)`` or ``(n_m,)``):
        ``a f_ce + f_pe``."""
        return self._activations(a) * self.f_ce + self.f_pe

    def generalized_force(self, a: ArrayLike) -> np.ndarray:
        """``g_pe + Σ_m a_m χ_m``, ``(n_frames, n_q)``."""
        return self.g_pe + np.einsum("fm,fmq->fq", self._activations(a), self.chi)


def muscle_generalized_forces(
    paths: MusclePaths,
    q: ArrayLike,
    qd: ArrayLike | None = None,
    *,
    curves: CurveSet = THELEN2003,
    on_slack: Literal["raise", "zero"] = "raise",
) -> MuscleForces:
    """Muscle force capacity (rigid-tendon Hill model) and its generalized forces.

    Args:
        paths: from :func:`attach_muscles`.
        q: coordinates ``(n_frames, n_q)``.
        qd: velocities ``(n_frames, n_q)`` (default zero: static, v_mt = 0).
        curves: normalised curves (default :data:`~musclealloc.muscles.curves.THELEN2003`).
        on_slack: passed to :func:`~musclealloc.muscles.mtu.mtu_forces` (``"raise"`` names the
            muscle and frames where l_mt ≤ l_ts; ``"zero"`` gives them zero force).
    """
    qq = _as_frames(paths.model, q)
    vv = np.zeros_like(qq) if qd is None else qd
    geo = path_geometry(paths, qq, vv)
    assert geo.v_mt is not None
    state = mtu_forces(paths.parameters, geo.l_mt, geo.v_mt, curves=curves, on_slack=on_slack)
    f_ce = np.asarray(state.f_ce_available, float)
    f_pe = np.asarray(state.f_passive, float)
    G = geo.unit_forces
    return MuscleForces(
        names=paths.names,
        l_mt=geo.l_mt,
        v_mt=geo.v_mt,
        unit_forces=G,
        f_ce=f_ce,
        f_pe=f_pe,
        chi=f_ce[..., None] * G,
        g_pe=np.einsum("fm,fmq->fq", f_pe, G),
        state=state,
        geometry=geo,
        f0=np.array([p.max_isometric_force for p in paths.parameters]),
    )


def generalized_muscle_force(paths: MusclePaths, q: ArrayLike, forces: ArrayLike) -> np.ndarray:
    """``Σ_m F_m G_m``, ``(n_frames, n_q)``, for given muscle tensions ``forces`` (N,
    ``(n_frames, n_m)`` or ``(n_m,)``).

    Args:
        paths: from :func:`attach_muscles`.
        q: coordinates ``(n_frames, n_q)`` (m; unit vectors).
        forces: tensions, N, ``(n_frames, n_m)`` or ``(n_m,)`` (the same every frame).
    """
    geo = path_geometry(paths, q)
    f = _forces_array(paths, forces, geo.n_frames, "forces")
    return np.einsum("fm,fmq->fq", f, geo.unit_forces)


@dataclass
class MusclePointForces:
    """The forces one muscle applies to its path points.

    Attributes:
        muscle: muscle name.
        bodies: body of each candidate point.
        positions: global positions (m), ``(n_frames, n_p, 2)``.
        active: ``(n_frames, n_p)`` booleans.
        forces: force on each point (N, global axes), ``(n_frames, n_p, 2)``; zero on inactive
            points. At every frame they sum to zero (an internal force of the system).
    """

    muscle: str
    bodies: tuple[str, ...]
    positions: np.ndarray
    active: np.ndarray
    forces: np.ndarray


def muscle_point_forces(
    paths: MusclePaths, q: ArrayLike, forces: ArrayLike
) -> dict[str, MusclePointForces]:
    """Point forces ``F_m (d_{j,j+1} − d_{j−1,j})`` of every muscle for tensions ``forces``
    (N, ``(n_frames, n_m)`` or ``(n_m,)``); muscle name -> :class:`MusclePointForces`.

    Args:
        paths: from :func:`attach_muscles`.
        q: coordinates ``(n_frames, n_q)`` (m; unit vectors).
        forces: tensions, N, ``(n_frames, n_m)`` or ``(n_m,)``.
    """
    geo = path_geometry(paths, q)
    f = _forces_array(paths, forces, geo.n_frames, "forces")
    out: dict[str, MusclePointForces] = {}
    for k, m in enumerate(paths.muscles):
        out[m.name] = MusclePointForces(
            muscle=m.name,
            bodies=m.bodies,
            positions=geo.points[k],
            active=geo.active[k],
            forces=f[:, k, None, None] * geo.unit_point_forces[k],
        )
    return out


@dataclass
class MuscleLoad:
    """Muscle tensions as a load of :func:`fccf.engine.inverse.inverse_dynamics` (``loads=[...]``).

    ``forces``: tensions (N), ``(n_frames, n_m)`` or ``(n_m,)``; the generalized force is
    ``Σ_m F_m G_m``.
    """

    paths: MusclePaths
    forces: np.ndarray | Sequence[float]
    name: str = "muscles"

    def generalized(self, model: Model, q: np.ndarray, t: np.ndarray) -> np.ndarray:
        """Generalized force ``(n_frames, n_q)``."""
        if model is not self.paths.model:
            raise MuscleError(
                f"load {self.name!r}: the muscles are attached to model "
                f"{self.paths.model.name!r}, not to {model.name!r}"
            )
        return generalized_muscle_force(self.paths, q, self.forces)
