"""Muscle paths of planar OpenSim models, read from the ``.osim`` (no ``opensim`` package).

:func:`read_osim_muscles` reads every muscle of the model's ForceSet with its parameters
(max isometric force N, optimal fibre length m, tendon slack length m, pennation angle at optimal
rad, max contraction velocity in optimal lengths per s) and its ``GeometryPath``:

* ``PathPoint``: a fixed point of a body (location ``(3,)`` m in the body frame);
* ``ConditionalPathPoint``: a fixed point that is part of the path only while its coordinate lies
  in ``range`` (inclusive);
* ``MovingPathPoint``: a point whose body-frame x, y, z are functions of coordinates
  (``x_location`` of ``socket_x_coordinate``, ...). As opensim-core's
  ``MovingPathPoint::getLocation``, the coordinate is clamped to its range before the function is
  evaluated (the knee's patellar-tendon point beyond -2.0944 rad); the derivative used for moment
  arms is the function's at the unclamped value, which is what OpenSim's ``computeMomentArm``
  returns there (checked at knee -2.1 rad).

A path may wrap over one ``WrapCylinder`` (:mod:`musclealloc.muscles.wrapping`: the geodesic
over the cylinder, OpenSim's rules for when and which way it wraps, its ``range`` of path points);
other wrap objects (ellipsoids, spheres, tori) and several on one path raise
:class:`~musclealloc.exceptions.MuscleError` naming the muscle and the object.

:class:`OsimMusclePaths` evaluates, vectorised over frames, the **3-D** path lengths (the
out-of-plane z offsets of the frames and points are kept, so they equal OpenSim's lengths under
the model's planar motion: rotations about z never mix z with x and y, so a point's z in ground
is its body's constant z offset plus its own z) and the moment arms ``r = −∂L/∂q`` about every
coordinate (OpenSim's ``computeMomentArm`` convention). ``∂L/∂q = Σ_segments e · (∂p_b/∂q −
∂p_a/∂q)`` with the segments' unit vectors ``e`` over the points active at the pose; ``∂p/∂q``
combines the bodies' pose derivatives (analytic, the chain rule of the forward kinematics along
the tree, :meth:`fccf.bodies.osim.OsimFccfModel.body_jacobians`) with the moving points' function
derivatives (analytic). All muscles' points are evaluated at once (one array of every path
point over frames); each point's predecessor on its path at a frame is the last earlier point of
its muscle that is active there.

Shapes: coordinate values ``{name: (n_frames,)}`` (rad, m); lengths ``(n_frames, n_muscles)`` m;
moment arms ``(n_frames, n_muscles, n_coordinates)`` m, coordinates in the model's file order.
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np

from fccf.bodies.osim import OsimFccfModel, OsimFunction, enabled, parse_function
from fccf.exceptions import ModelFileError
from musclealloc.exceptions import MuscleError
from musclealloc.muscles.wrapping import WrapCylinder, body_fixed_xyz, quadrant, wrap_cylinder

__all__ = ["OsimPathPoint", "OsimPathWrap", "OsimMuscle", "read_osim_muscles", "OsimMusclePaths"]

_MUSCLE_TAGS = (
    "Millard2012EquilibriumMuscle",
    "Thelen2003Muscle",
    "DeGrooteFregly2016Muscle",
    "Millard2012AccelerationMuscle",
    "RigidTendonMuscle",
)


#: a muscle's numbers, in OsimMuscle's order: tag, default (None: required), the range's test
#: and its text
_MUSCLE_NUMBERS = (
    ("max_isometric_force", None, lambda v: 0 < v < np.inf, "> 0"),
    ("optimal_fiber_length", None, lambda v: 0 < v < np.inf, "> 0"),
    ("tendon_slack_length", None, lambda v: 0 <= v < np.inf, ">= 0 m"),
    ("pennation_angle_at_optimal", 0.0, lambda v: 0 <= v < np.pi / 2, "0 <= value < pi/2 rad"),
    ("max_contraction_velocity", 10.0, lambda v: 0 < v < np.inf, "> 0"),
)


@dataclass(frozen=True)
class OsimPathPoint:
    """One path point: ``kind`` ``"fixed"``, ``"conditional"`` or ``"moving"``; ``location (3,)``
    m in the body frame (fixed and conditional points); ``coordinate`` and ``range`` of a
    conditional point; ``functions`` / ``coordinates`` (x, y, z) of a moving point."""

    name: str
    body: str
    kind: str
    location: tuple[float, float, float]
    coordinate: str | None = None
    range: tuple[float, float] | None = None
    functions: tuple[OsimFunction, OsimFunction, OsimFunction] | None = None
    coordinates: tuple[str, str, str] | None = None


@dataclass(frozen=True)
class OsimPathWrap:
    """A path's wrap over a cylinder: OpenSim's ``range`` of path points (1-based, inclusive;
    ``-1``: the path's first / last point)."""

    cylinder: WrapCylinder
    start: int = -1
    end: int = -1


@dataclass(frozen=True)
class OsimMuscle:
    """A muscle of the ForceSet: type (XML tag), parameters (SI), path points and wraps."""

    name: str
    type: str
    max_isometric_force: float
    optimal_fiber_length: float
    tendon_slack_length: float
    pennation_angle_at_optimal: float
    max_contraction_velocity: float
    points: tuple[OsimPathPoint, ...]
    wraps: tuple[OsimPathWrap, ...] = ()


def _coord_of(path: str) -> str:
    return path.strip().rstrip("/").split("/")[-1]


def _num(el: ET.Element, tag: str, where: str, default: float | None = None) -> float:
    c = el.find(tag)
    if c is None or c.text is None:
        if default is None:
            raise MuscleError(f"{where}: missing <{tag}>")
        return default
    try:
        return float(c.text)
    except ValueError:
        raise MuscleError(f"{where}: <{tag}> is not a number: {c.text!r}") from None


def _vec3(text: str | None, where: str) -> tuple[float, float, float]:
    try:
        v = tuple(float(x) for x in (text or "").split())
    except ValueError:
        v = ()
    if len(v) != 3:
        raise MuscleError(f"{where}: expected 3 numbers, got {text!r}")
    return v  # type: ignore[return-value]


def read_osim_muscles(
    fccf: OsimFccfModel, names: Sequence[str] | None = None
) -> list[OsimMuscle]:
    """The muscles of the model's ForceSet (in file order; only ``names`` when given, so that
    muscles not wanted, e.g. with wrap objects, are not read); errors name the file and muscle.
    Read once per model and selection (kept in ``fccf.cache``)."""
    key = ("osim_muscles", None if names is None else tuple(names))
    hit = fccf.cache.get(key)
    if hit is None:
        hit = fccf.cache[key] = tuple(_read_muscles(fccf, names))
    return list(hit)


def _read_muscles(fccf: OsimFccfModel, names: Sequence[str] | None) -> list[OsimMuscle]:
    osim = fccf.osim
    if osim._root is None:
        raise MuscleError(f"{osim.source}: the model's XML is not available")
    force_set = osim.model_set("ForceSet")  # parsed alone (not the MarkerSet)
    forces = force_set.find("objects") if force_set is not None else None
    out: list[OsimMuscle] = []
    for el in forces if forces is not None else []:
        if (isinstance(el.tag, str) and "Muscle" in el.tag and el.tag not in _MUSCLE_TAGS
                and enabled(el)):  # (it would have been left out of the allocation)
            raise MuscleError(f"{osim.source}: muscle {el.get('name', '')!r}: type {el.tag} is "
                              f"not supported (supported: {', '.join(_MUSCLE_TAGS)})")
        if not isinstance(el.tag, str) or el.tag not in _MUSCLE_TAGS or not enabled(el):
            continue  # (a muscle with appliesForce = false is off, as OpenSim takes it)
        name = el.get("name", "")
        if names is not None and name not in names:
            continue
        where = f"{osim.source}: muscle {name!r}"
        gp = el.find("GeometryPath")
        if gp is None:
            raise MuscleError(f"{where}: no GeometryPath")
        wraps = _path_wraps(fccf, gp, where)
        points: list[OsimPathPoint] = []
        pps = gp.find("PathPointSet/objects")
        for p in pps if pps is not None else []:
            if not isinstance(p.tag, str):
                continue
            pname = p.get("name", "")
            pw = f"{where}, path point {pname!r}"
            parent = p.find("socket_parent_frame")
            if parent is None or parent.text is None:
                raise MuscleError(f"{pw}: no socket_parent_frame")
            body = _coord_of(parent.text)
            if body != "ground" and body not in fccf.body_of:
                raise MuscleError(f"{pw}: attached to {body!r}, which is not a body of the model "
                                  "(a path point on a frame is not read: attach it to the body)")
            if p.tag == "PathPoint":
                loc = _vec3(p.findtext("location"), pw + " location")
                points.append(OsimPathPoint(pname, body, "fixed", loc))
            elif p.tag == "ConditionalPathPoint":
                loc = _vec3(p.findtext("location"), pw + " location")
                coord = _coord_of(p.findtext("socket_coordinate") or "")
                if coord not in osim.coordinates:
                    raise MuscleError(f"{pw}: {_not_a_coordinate(osim, coord)}")
                rng = p.findtext("range") or ""
                try:
                    lo, hi = (float(v) for v in rng.split())
                except ValueError:
                    raise MuscleError(f"{pw}: range {rng!r} is not 2 numbers") from None
                points.append(OsimPathPoint(pname, body, "conditional", loc, coord, (lo, hi)))
            elif p.tag == "MovingPathPoint":
                fns, cds = [], []
                for ax in "xyz":
                    holder = p.find(f"{ax}_location")
                    coord = _coord_of(p.findtext(f"socket_{ax}_coordinate") or "")
                    if holder is None or not len(holder):
                        raise MuscleError(f"{pw}: no {ax}_location function")
                    if coord not in osim.coordinates:
                        raise MuscleError(f"{pw}: {ax}: {_not_a_coordinate(osim, coord)}")
                    try:
                        fns.append(parse_function(holder[0], pw + f" {ax}_location"))
                    except ModelFileError as exc:
                        raise MuscleError(str(exc)) from None
                    cds.append(coord)
                points.append(OsimPathPoint(pname, body, "moving", (0.0, 0.0, 0.0),
                                            functions=tuple(fns), coordinates=tuple(cds)))
            else:
                raise MuscleError(f"{pw}: path point type {p.tag!r} is not supported")
        if len(points) < 2:
            raise MuscleError(f"{where}: a path needs >= 2 points, got {len(points)}")
        pars = []
        for tag, default, ok, rule in _MUSCLE_NUMBERS:
            v = _num(el, tag, where, default)
            if not ok(v):  # (NaN too)
                raise MuscleError(f"{where}: <{tag}> {v!r} is out of range ({rule})")
            pars.append(v)
        out.append(OsimMuscle(name, el.tag, *pars, tuple(points), wraps))
    return out


def _wrap_objects(fccf: OsimFccfModel) -> dict[str, WrapCylinder | tuple[str, str]]:
    """The model's wrap objects by name (read once): a :class:`WrapCylinder`, or ``(tag,
    body)`` for the kinds not supported and for inactive ones (tag ``"inactive"``)."""
    hit = fccf.cache.get("osim_wrap_objects")
    if hit is not None:
        return hit
    osim = fccf.osim
    out: dict[str, WrapCylinder | tuple[str, str]] = {}
    holders = []
    body_set = osim.model_set("BodySet")
    for b in body_set.find("objects") if body_set is not None else []:
        if isinstance(b.tag, str):
            holders.append((b.get("name", ""), b))
    ground = osim.model_set("Ground")
    if ground is not None:
        holders.append(("ground", ground))
    for body, el in holders:
        objs = el.find("WrapObjectSet/objects")
        for w in objs if objs is not None else []:
            if not isinstance(w.tag, str):
                continue
            name = w.get("name", "")
            where = f"{osim.source}: wrap object {name!r} on body {body!r}"
            active = (w.findtext("active") or "true").strip().lower() != "false"
            if not active:
                out[name] = ("inactive", body)
            elif w.tag != "WrapCylinder":
                out[name] = (w.tag, body)
            else:
                try:
                    axis, sign = quadrant(w.findtext("quadrant"))
                except ValueError as exc:
                    raise MuscleError(f"{where}: {exc}") from None
                rot = body_fixed_xyz(_vec3(w.findtext("xyz_body_rotation") or "0 0 0",
                                           where + " xyz_body_rotation"))
                radius = _num(w, "radius", where, 1.0)  # (OpenSim's defaults)
                length = _num(w, "length", where, 1.0)
                if not (radius > 0 and length >= 0):
                    raise MuscleError(f"{where}: radius {radius!r} m must be > 0 and length "
                                      f"{length!r} m >= 0")
                out[name] = WrapCylinder(
                    name, body, _vec3(w.findtext("translation") or "0 0 0",
                                      where + " translation"),
                    tuple(tuple(float(x) for x in row) for row in rot), radius, length,
                    axis, sign)
    fccf.cache["osim_wrap_objects"] = out
    return out


def _path_wraps(fccf: OsimFccfModel, gp: ET.Element, where: str) -> tuple[OsimPathWrap, ...]:
    """The wraps of a GeometryPath: its active cylinders with their ranges (one at most)."""
    items = gp.find("PathWrapSet/objects")
    items = [w for w in (items if items is not None else []) if isinstance(w.tag, str)]
    if not items:
        return ()
    objects = _wrap_objects(fccf)
    out = []
    for w in items:
        obj = (w.findtext("wrap_object") or "").strip()
        ww = f"{where}, wrap {w.get('name', '')!r}"
        if obj not in objects:
            raise MuscleError(f"{ww}: wrap object {obj!r} is on no body of the model")
        cyl = objects[obj]
        if isinstance(cyl, tuple):
            if cyl[0] == "inactive":  # (OpenSim skips it)
                continue
            raise MuscleError(f"{ww}: wrap object {obj!r} on {cyl[1]!r} is a {cyl[0]}: only "
                              "WrapCylinder is supported")
        if cyl.body != "ground" and cyl.body not in fccf.body_of:
            raise MuscleError(f"{ww}: wrap object {obj!r} is on {cyl.body!r}, which is not a "
                              "body of the model")
        rng = (w.findtext("range") or "-1 -1").split()
        try:
            start, end = (int(float(v)) for v in rng)
        except ValueError:
            raise MuscleError(f"{ww}: range {' '.join(rng)!r} is not 2 numbers") from None
        out.append(OsimPathWrap(cyl, start, end))
    if len(out) > 1:
        raise MuscleError(f"{where}: {len(out)} wrap objects on one path "
                          f"({', '.join(o.cylinder.name for o in out)}): one is supported")
    return tuple(out)


def _not_a_coordinate(osim: object, coord: str) -> str:
    """Why ``coord`` is no coordinate of the model, for a path point's error: coupled to
    another by a CoordinateCouplerConstraint (its value then follows from that one: a point
    moving with it is not read), or unknown."""
    if coord in osim.coupled:
        return (f"{osim.coupling(coord)}: a path point moving with a coupled coordinate is not "
                "supported")
    return f"unknown coordinate {coord!r}"


def _body_z(fccf: OsimFccfModel) -> dict[str, float]:
    """Each body's constant z offset from the ground (m): joints' frame offsets and constant z
    translations along the tree (planar models never rotate z into x or y)."""
    z = {"ground": 0.0}
    for j, _ in fccf._tree:
        tz = sum(
            float(a.function.evaluate(np.zeros(1))[0]) * a.axis[2]
            for a in j.axes if a.kind == "translation" and a.coordinate is None
        )
        z[j.child.body] = z[j.parent.body] + j.parent.translation[2] + tz - j.child.translation[2]
    return z


def _rotate_z(v: np.ndarray, c: np.ndarray, s: np.ndarray) -> np.ndarray:
    """Vectors ``v: (n, 3)`` turned about z by the angles of cosines ``c`` and sines ``s``
    ``(n,)`` (``−s``: the inverse turn)."""
    return np.stack([c * v[:, 0] - s * v[:, 1], s * v[:, 0] + c * v[:, 1], v[:, 2]], -1)


@dataclass(frozen=True)
class _WrapHit:
    """A wrapped segment of ``muscle`` at the frames ``frames (k,)``: from point ``start (k,)``
    to point ``end`` (global indices), its length less the straight one ``change (k,)`` m, the
    unit directions ``e1``, ``e2 (k, 3)`` in ground and the tangent points relative to the
    cylinder body's origin ``r1``, ``r2 (k, 2)`` in ground."""

    muscle: int
    frames: np.ndarray
    start: np.ndarray
    end: int
    change: np.ndarray
    e1: np.ndarray
    e2: np.ndarray
    r1: np.ndarray
    r2: np.ndarray
    body: str


class OsimMusclePaths:
    """Lengths and moment arms of the muscles of an imported OpenSim model (see module docs)."""

    def __init__(
        self,
        fccf: OsimFccfModel,
        muscles: list[OsimMuscle] | None = None,
        *,
        keep_out_of_plane: bool = True,
    ) -> None:
        """``keep_out_of_plane=False`` drops every z (the sagittal projection of the paths), for
        comparison only: OpenSim's lengths are the 3-D ones."""
        self.fccf = fccf
        self.keep_out_of_plane = keep_out_of_plane
        self.muscles = read_osim_muscles(fccf) if muscles is None else list(muscles)
        self.coordinates = fccf.coordinate_names
        self._z = _body_z(fccf)

    @property
    def names(self) -> list[str]:
        """Muscle names."""
        return [m.name for m in self.muscles]

    def _values(self, values: Mapping[str, np.ndarray]) -> dict[str, np.ndarray]:
        n = len(np.atleast_1d(next(iter(values.values()))))
        osim = self.fccf.osim
        return {
            c: np.atleast_1d(np.asarray(values[c], float)) if c in values
            else np.full(n, osim.coordinates[c].default_value)
            for c in self.coordinates
        }

    def _build(self) -> None:
        """The path points of all muscles as flat arrays (built once): body of each point,
        fixed locations, conditional ranges, moving points' functions, muscle boundaries."""
        bodies = sorted({p.body for m in self.muscles for p in m.points}
                        | {w.cylinder.body for m in self.muscles for w in m.wraps})
        self._bodies = bodies
        pts = [p for m in self.muscles for p in m.points]
        self._pts = pts
        self._pbody = np.array([bodies.index(p.body) for p in pts], dtype=int)
        self._ploc = np.array([p.location for p in pts], dtype=float).reshape(-1, 3)
        self._pz = np.array([self._z[p.body] for p in pts], dtype=float)
        sizes = [len(m.points) for m in self.muscles]
        self._starts = np.concatenate([[0], np.cumsum(sizes)[:-1]]).astype(int)
        self._start_of = np.repeat(self._starts, sizes)
        self._end_of = np.repeat(self._starts + np.asarray(sizes, int), sizes)
        self._muscle_of = np.repeat(np.arange(len(sizes)), sizes)
        self._cond = [(i, p.coordinate, p.range) for i, p in enumerate(pts)
                      if p.kind == "conditional"]
        self._moving = [(i, p) for i, p in enumerate(pts) if p.kind == "moving"]
        self._col = {c: k for k, c in enumerate(self.coordinates)}
        # a muscle's point weights summed per body: the points ordered by (muscle, body), in
        # file order within each pair, and each pair's first point (np.add.reduceat segments)
        nb = len(bodies)
        pair = self._muscle_of * nb + self._pbody
        self._pair_order = np.argsort(pair, kind="stable")
        pairs, first = np.unique(pair[self._pair_order], return_index=True)
        self._pairs, self._pair_first = pairs, first
        # the wraps: (muscle, first and last point of its range (global indices), cylinder)
        self._wraps = []
        for k, m in enumerate(self.muscles):
            for pw in m.wraps:
                last = len(m.points) - 1
                lo = 0 if pw.start < 1 else min(pw.start - 1, last)
                hi = last if pw.end < 1 else min(pw.end - 1, last)
                self._wraps.append((k, int(self._starts[k]) + lo, int(self._starts[k]) + hi,
                                    pw.cylinder))

    def _evaluate(self, values: Mapping[str, np.ndarray], derivative: bool,
                  kinematics: tuple | None = None):
        """Lengths and (``derivative``) moment arms. ``kinematics``: ``(tf, dtf)`` of
        :meth:`~fccf.bodies.osim.OsimFccfModel.body_jacobians` at these values, if already computed.

        The length's derivative is ``Σ_p w_p · ∂p/∂q`` over the active points, with the weight
        ``w_p = e_in − e_out`` (unit vectors of the segments arriving at and leaving point p); a
        point on body B at ``r = R(θ_B) loc`` from its origin moves by ``∂o_B/∂q + perp(r)
        ∂θ_B/∂q``, so the weights are summed per muscle and body, as ``(w_x, w_y, r × w)``
        against the bodies' ``(∂o_x, ∂o_y, ∂θ)``; moving points add ``w · R ∂loc/∂q``."""
        val = self._values(values)
        if not self.muscles:  # (a model without muscles: reserves only)
            n, nc = len(next(iter(val.values()))), len(self.coordinates)
            return np.zeros((n, 0)), (np.zeros((n, 0, nc)) if derivative else None)
        if not hasattr(self, "_pts"):
            self._build()
        if kinematics is not None:
            tf, dtf = kinematics
        elif derivative:
            tf, dtf = self.fccf.body_jacobians(val)
        else:
            tf, dtf = self.fccf.body_transforms(val), None
        n = tf["ground"][0].shape[0]
        nc = len(self.coordinates)
        n_p = len(self._pts)
        bodies = self._bodies
        o = np.stack([tf[b][0] for b in bodies], axis=1)[:, self._pbody]  # (n, P, 2)
        ang = np.stack([tf[b][1] for b in bodies], axis=1)[:, self._pbody]  # (n, P)
        loc = np.broadcast_to(self._ploc, (n, n_p, 3)).copy()
        lims = self.fccf.osim.coordinates
        for i, p in self._moving:
            for ax, (f, cn) in enumerate(zip(p.functions, p.coordinates, strict=True)):
                lo, hi = lims[cn].range
                loc[:, i, ax] = f.evaluate(np.clip(val[cn], lo, hi), 0)
        c, s = np.cos(ang), np.sin(ang)
        rl = np.stack([c * loc[..., 0] - s * loc[..., 1], s * loc[..., 0] + c * loc[..., 1]], -1)
        pos = np.empty((n, n_p, 3))
        pos[..., :2] = o + rl
        pos[..., 2] = (self._pz + loc[..., 2]) if self.keep_out_of_plane else 0.0
        active = np.ones((n, n_p), dtype=bool)
        for i, cn, (lo, hi) in self._cond:
            q = val[cn]
            active[:, i] = (q >= lo) & (q <= hi)
        # the previous active point of the same muscle (−1 / before the muscle's first: none)
        ar = np.arange(n_p)[None, :]
        prev = np.full((n, n_p), -1)
        prev[:, 1:] = np.maximum.accumulate(np.where(active, ar, -1), axis=1)[:, :-1]
        use = active & (prev >= self._start_of[None, :])
        rows = np.arange(n)[:, None]
        seg = pos - pos[rows, np.maximum(prev, 0)]
        dist = np.sqrt(np.einsum("npi,npi->np", seg, seg))
        lengths = np.add.reduceat(np.where(use, dist, 0.0), self._starts, axis=1)
        hits = self._wrap_hits(tf, pos, use, prev, dist) if self._wraps else []
        for h in hits:  # a wrapped segment: its wrapped length instead of the straight one
            lengths[h.frames, h.muscle] += h.change
        if not derivative:
            return lengths, None
        # unit vectors of the segments arriving at each point, and leaving it (the next active
        # point's arriving one)
        e_in = np.where(use[..., None], seg / np.where(dist > 0, dist, 1.0)[..., None], 0.0)
        nxt = np.full((n, n_p), n_p)
        nxt[:, :-1] = np.minimum.accumulate(np.where(active, ar, n_p)[:, ::-1],
                                            axis=1)[:, ::-1][:, 1:]
        has_next = active & (nxt < self._end_of[None, :])
        e_out = np.where(has_next[..., None], e_in[rows, np.minimum(nxt, n_p - 1)], 0.0)
        w = e_in - e_out  # (n, P, 3)
        for h in hits:  # the wrapped segment leaves P along e1 and arrives at S along e2
            e_old = e_in[h.frames, h.end]
            w[h.frames, h.start] += e_old - h.e1
            w[h.frames, h.end] += h.e2 - e_old
        coef = np.stack([w[..., 0], w[..., 1], rl[..., 0] * w[..., 1] - rl[..., 1] * w[..., 0]],
                        -1)  # against (∂o_x, ∂o_y, ∂θ) of the point's body
        nm, nb = len(self.muscles), len(bodies)
        # the weights summed per muscle and body (the pairs of the muscle's points' bodies)
        wb = np.zeros((n, nm * nb, 3))
        wb[:, self._pairs] = np.add.reduceat(coef[:, self._pair_order], self._pair_first,
                                             axis=1)
        wb = wb.reshape(n, nm, nb * 3)
        jb = np.empty((n, nb, 3, nc))
        for k, b in enumerate(bodies):
            jb[:, k, :2] = dtf[b][0]
            jb[:, k, 2] = dtf[b][1]
        arms = -np.matmul(wb, jb.reshape(n, nb * 3, nc))
        for h in hits:  # the tangent points, held on the cylinder's body: e1 at T1, −e2 at T2
            jw = jb[h.frames, bodies.index(h.body)]  # (k, 3, nc)
            for wt, rt in ((h.e1, h.r1), (-h.e2, h.r2)):
                cf = np.stack([wt[:, 0], wt[:, 1], rt[:, 0] * wt[:, 1] - rt[:, 1] * wt[:, 0]], -1)
                arms[h.frames, h.muscle] -= np.einsum("kj,kjc->kc", cf, jw)
        for i, p in self._moving:
            m = self._muscle_of[i]
            for ax, (f, cn) in enumerate(zip(p.functions, p.coordinates, strict=True)):
                k = self._col[cn]
                # OpenSim: the location at the clamped coordinate, its derivative at the
                # coordinate itself (MovingPathPoint::getLocation clamps, the path's dp/dq
                # does not); reproduced so that moment arms equal computeMomentArm's
                dl = f.evaluate(val[cn], 1)
                if ax == 0:
                    arms[:, m, k] -= (w[:, i, 0] * c[:, i] + w[:, i, 1] * s[:, i]) * dl
                elif ax == 1:
                    arms[:, m, k] -= (-w[:, i, 0] * s[:, i] + w[:, i, 1] * c[:, i]) * dl
                elif self.keep_out_of_plane:
                    arms[:, m, k] -= w[:, i, 2] * dl
        return lengths, arms

    def _wrap_hits(self, tf: dict, pos: np.ndarray, use: np.ndarray, prev: np.ndarray,
                   dist: np.ndarray) -> list[_WrapHit]:
        """The wrapped segments of every wrapped muscle, per frame (OpenSim's choice among the
        segments of a wrap's range: the first the cylinder cuts, else the one the wrap lengthens
        least)."""
        n = pos.shape[0]
        rows = np.arange(n)
        out: list[_WrapHit] = []
        for m, lo, hi, cyl in self._wraps:
            o, th = tf[cyl.body]
            zb = self._z.get(cyl.body, 0.0) if self.keep_out_of_plane else 0.0
            c, s = np.cos(th), np.sin(th)
            rw = np.asarray(cyl.rotation)
            tw = np.asarray(cyl.translation)
            org = np.concatenate([o, np.full((n, 1), zb)], axis=1)  # the body's origin
            best = np.full(n, -1)
            best_change = np.full(n, np.inf)
            locked = np.zeros(n, dtype=bool)
            segs = []
            for j, i in enumerate(range(lo + 1, hi + 1)):
                a = np.maximum(prev[:, i], 0)
                # the ends in the cylinder's frame: Rwᵀ (R(θ)ᵀ (p − o) − t), per row
                ends = [(_rotate_z(pt - org, c, -s) - tw) @ rw for pt in (pos[rows, a], pos[:, i])]
                res = wrap_cylinder(*ends, cyl)
                ok = use[:, i] & (prev[:, i] >= lo) & res.wraps
                change = res.length - dist[:, i]
                take = ok & ~locked & (res.mandatory | (change < best_change))
                best[take] = j
                best_change[take] = change[take]
                locked |= take & res.mandatory
                segs.append((i, a, res, change))
            for j, (i, a, res, change) in enumerate(segs):
                f = np.flatnonzero(best == j)
                if not f.size:
                    continue
                cf, sf = c[f], s[f]
                # (a point of the body relative to its origin, in ground: rotated, planar part)
                r1 = _rotate_z(tw + res.t1[f] @ rw.T, cf, sf)[:, :2]
                r2 = _rotate_z(tw + res.t2[f] @ rw.T, cf, sf)[:, :2]
                out.append(_WrapHit(m, f, a[f], i, change[f], _rotate_z(res.e1[f] @ rw.T, cf, sf),
                                    _rotate_z(res.e2[f] @ rw.T, cf, sf), r1, r2, cyl.body))
        return out

    def evaluate(self, values: Mapping[str, np.ndarray], *, kinematics: tuple | None = None
                 ) -> tuple[np.ndarray, np.ndarray]:
        """Path lengths ``(n_frames, n_muscles)`` m and moment arms ``−∂L/∂q``
        ``(n_frames, n_muscles, n_coordinates)`` m, in one pass; ``kinematics``: the model's
        ``body_jacobians(values)`` when already computed."""
        return self._evaluate(values, True, kinematics)

    def lengths(self, values: Mapping[str, np.ndarray]) -> np.ndarray:
        """Path lengths ``(n_frames, n_muscles)`` m at the coordinate values."""
        return self._evaluate(values, False)[0]

    def moment_arms(self, values: Mapping[str, np.ndarray]) -> np.ndarray:
        """Moment arms ``−∂L/∂q``, ``(n_frames, n_muscles, n_coordinates)`` m."""
        return self._evaluate(values, True)[1]
