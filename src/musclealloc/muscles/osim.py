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

A path may wrap over cylinders (``WrapCylinder``; :mod:`musclealloc.muscles.wrapping`: the
geodesic over each, OpenSim's rules for when and which way it wraps, the ``range`` of path points
of each wrap; several on one path in turn, until the path settles); other wrap objects
(ellipsoids, spheres, tori) raise :class:`~musclealloc.exceptions.MuscleError` naming the muscle
and the object.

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

Shapes: coordinate values ``{name: (n_frames,)}`` (rad, m; a coordinate left out takes its
default value, and ``{}`` is one frame at the defaults); lengths ``(n_frames, n_muscles)`` m;
moment arms ``(n_frames, n_muscles, n_coordinates)`` m, coordinates in the model's file order.
"""

from __future__ import annotations

import warnings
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
    """The wraps of a GeometryPath: its active cylinders with their ranges, in file order."""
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


#: passes over a path's wraps, at most (one wrap is applied once; OpenSim's
#: ``GeometryPath::applyWrapObjects`` makes up to 8)
WRAP_PASSES = 50
#: a path with several wraps stops its passes when its length changes by less than this (m):
#: converged, so that the path is the shortest over all its tangent points and the moment arms
#: (the tangent points held on their bodies) are its length's derivatives (OpenSim stops at a
#: change of 0.0005 m)
WRAP_PASS_TOL = 1e-12


def _frames_text(f: np.ndarray, most: int = 8) -> str:
    """Frame indices as text: the first ``most``, then how many more."""
    head = ", ".join(str(int(v)) for v in f[:most])
    return head + (f" and {f.size - most} more" if f.size > most else "")


def _active_nodes(pos: np.ndarray, active: np.ndarray, s0: int, n_pts: int
                  ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """A muscle's active points as the first nodes of its path per frame, in order: their
    positions ``(n, n_pts, 3)`` (slots past a frame's count hold inactive points), their index
    in the muscle ``(n, n_pts)`` (−1 past the count) and the count ``(n,)``."""
    act = active[:, s0:s0 + n_pts]
    order = np.argsort(~act, axis=1, kind="stable")  # the active points first, in order
    count = act.sum(axis=1)
    nodes = pos[np.arange(pos.shape[0])[:, None], s0 + order]
    return nodes, np.where(np.arange(n_pts) < count[:, None], order, -1), count


def _node_length(nodes: np.ndarray, wrap: np.ndarray, arc: np.ndarray, count: np.ndarray
                 ) -> np.ndarray:
    """The length ``(n,)`` of paths of nodes ``(n, size, 3)``: straight between nodes, the
    helix ``arc`` from a wrap's first tangent point to its second."""
    n, size = wrap.shape
    total = np.zeros(n)
    for j in range(size - 1):
        on = j + 1 < count
        helix = (wrap[:, j] >= 0) & (wrap[:, j] == wrap[:, j + 1])
        seg = np.linalg.norm(nodes[:, j + 1] - nodes[:, j], axis=1)
        total += np.where(on, np.where(helix, arc[:, j + 1], seg), 0.0)
    return total


@dataclass(frozen=True)
class _WrappedPath:
    """A wrapped muscle's path per frame (arrays frames first): its ``length (n,)`` m, the
    weights ``w (n, n_points, 3)`` of its own points (the sum of the unit vectors of the
    straight segments arriving at each, less those leaving it: ``∂L = Σ w · ∂p``) and, per
    tangent point, ``(body, r (n, 2), w (n, 3))``: its cylinder's body, its place relative to the
    body's origin in ground and its weight (zeros where the path does not touch it)."""

    muscle: int
    length: np.ndarray
    w: np.ndarray
    tangents: tuple[tuple[str, np.ndarray, np.ndarray], ...]
    #: the final path's nodes: positions ``(n, size, 3)`` in ground, each node's path point
    #: (the muscle's own numbering; −1 for a tangent point), wrap (index; −1 for a path point),
    #: and the count of nodes per frame ``(n,)``
    nodes: tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray] | None = None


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
        #: muscle -> the frames of the last evaluation where its wraps did not settle
        self.unsettled: dict[str, np.ndarray] = {}

    @property
    def names(self) -> list[str]:
        """Muscle names."""
        return [m.name for m in self.muscles]

    def _values(self, values: Mapping[str, np.ndarray]) -> dict[str, np.ndarray]:
        """Every coordinate's values ``(n,)``: those given, the others at their defaults; no
        values at all is one frame at the defaults (as ``OsimFccfModel.body_transforms``)."""
        n = len(np.atleast_1d(next(iter(values.values())))) if values else 1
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
        # the wrapped muscles: (muscle, its wraps as (first and last point of the range, in
        # the muscle's own numbering, cylinder))
        self._wraps = []
        for k, m in enumerate(self.muscles):
            last = len(m.points) - 1
            ws = [(0 if pw.start < 1 else min(pw.start - 1, last),
                   last if pw.end < 1 else min(pw.end - 1, last), pw.cylinder) for pw in m.wraps]
            if ws:
                self._wraps.append((k, ws))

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
        self.unsettled = {}
        wrapped = self._wrapped_paths(tf, pos, active) if self._wraps else []
        self._last = (pos, active, wrapped)  # (for path_points)
        for name, f in self.unsettled.items():
            warnings.warn(
                f"muscle {name!r}: its wraps do not settle at {f.size} of {n} frames (frames "
                f"{_frames_text(f)}): its path lies at the edge of one of its cylinders there; "
                "the last pass's path is used (its length and moment arms may jump there)",
                UserWarning, stacklevel=3)
        for wp in wrapped:  # (its wrapped length instead of the straight one)
            lengths[:, wp.muscle] = wp.length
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
        for wp in wrapped:  # (its points' weights along the wrapped path)
            s0 = int(self._starts[wp.muscle])
            w[:, s0:s0 + wp.w.shape[1]] = wp.w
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
        for wp in wrapped:  # the tangent points, held on their cylinders' bodies
            for body, rt, wt in wp.tangents:
                cf = np.stack([wt[:, 0], wt[:, 1], rt[:, 0] * wt[:, 1] - rt[:, 1] * wt[:, 0]], -1)
                arms[:, wp.muscle] -= np.einsum("kj,kjc->kc", cf, jb[:, bodies.index(body)])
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

    def _wrapped_paths(self, tf: dict, pos: np.ndarray, active: np.ndarray
                       ) -> list[_WrappedPath]:
        """Every wrapped muscle's path over its cylinders, per frame, as OpenSim builds it
        (``GeometryPath::applyWrapObjects``): each wrap in turn takes out its tangent points and
        wraps one segment of its range of the path as it stands (the first the cylinder cuts,
        else the one lengthened least; never the arc of another wrap), inserting its tangent
        points there; with several wraps this repeats (at most :data:`WRAP_PASSES` times) until
        the length changes by less than :data:`WRAP_PASS_TOL` m. The path is kept as nodes per
        frame: the muscle's active points and the tangent points, in order. The frames of a
        muscle whose wraps do not settle within the passes (its path at the edge of a cylinder,
        touching it in one pass and not the next) are kept in :attr:`unsettled` (muscle ->
        frames), with the last pass's path, and named in a warning."""
        n = pos.shape[0]
        rows = np.arange(n)
        frames = {}
        for body in {cyl.body for _, ws in self._wraps for *_, cyl in ws}:
            o, th = tf[body]
            zb = self._z.get(body, 0.0) if self.keep_out_of_plane else 0.0
            frames[body] = (np.concatenate([o, np.full((n, 1), zb)], axis=1), np.cos(th),
                            np.sin(th))
        out = []
        for m, ws in self._wraps:
            s0 = int(self._starts[m])
            n_pts = len(self.muscles[m].points)
            k = len(ws)
            size = n_pts + 2 * k
            first, first_orig, count = _active_nodes(pos, active, s0, n_pts)
            nodes = np.zeros((n, size, 3))
            nodes[:, :n_pts] = first
            orig = np.full((n, size), -1)
            orig[:, :n_pts] = first_orig
            wrap = np.full((n, size), -1)  # a tangent point's wrap (its index in ws)
            arc = np.zeros((n, size))  # at a wrap's second tangent point: the helix's length
            done = np.zeros(n, dtype=bool)
            last = np.full(n, np.inf)
            for _ in range(1 if k == 1 else WRAP_PASSES):
                for i, (lo, hi, cyl) in enumerate(ws):
                    # take out this wrap's tangent points (where still iterating)
                    keep = (np.arange(size) < count[:, None]) & ~((wrap == i) & ~done[:, None])
                    idx = np.argsort(~keep, axis=1, kind="stable")
                    nodes, orig, wrap, arc = (a[rows[:, None], idx] for a in (nodes, orig, wrap,
                                                                               arc))
                    count = keep.sum(axis=1)
                    best, res_j = self._best_segment(nodes, orig, wrap, count, done, lo, hi, cyl,
                                                     frames[cyl.body], ws)
                    ins = best >= 0
                    if not ins.any():
                        continue
                    # insert the tangent points after the chosen segment's first node
                    b = np.where(ins, best, size)[:, None]
                    slot = np.arange(size)[None, :]
                    src = np.where(slot <= b, slot, np.maximum(slot - 2, 0))
                    nodes, orig, wrap, arc = (a[rows[:, None], src] for a in (nodes, orig, wrap,
                                                                               arc))
                    f = np.flatnonzero(ins)
                    t1, t2, helix = self._pick(res_j, best, f)
                    bf = best[f]
                    for off, tp in ((1, t1), (2, t2)):
                        nodes[f, bf + off] = tp
                        orig[f, bf + off] = -1
                        wrap[f, bf + off] = i
                        arc[f, bf + off] = helix if off == 2 else 0.0
                    count = count + 2 * ins
                length = _node_length(nodes, wrap, arc, count)
                if k > 1:  # (a frame without a finite length, NaN coordinates: as it is)
                    done |= (np.abs(length - last) < WRAP_PASS_TOL) | ~np.isfinite(length)
                    last = length
                    if done.all():
                        break
            if not done.all() and k > 1:  # (the wraps take turns without settling: a path
                # at the edge of a cylinder, touching it in one pass and not in the next)
                self.unsettled[self.muscles[m].name] = np.flatnonzero(~done)
            out.append(self._node_weights(m, n_pts, nodes, orig, wrap, count, length, ws,
                                          frames))
        return out

    @staticmethod
    def _pick(res_j: list, best: np.ndarray, f: np.ndarray
              ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The chosen segments' tangent points (ground, ``(k, 3)``) and helix lengths at the
        frames ``f``: from the candidate results ``res_j`` (per segment ``(t1, t2, helix)`` in
        ground, or None)."""
        t1 = np.zeros((f.size, 3))
        t2 = np.zeros((f.size, 3))
        helix = np.zeros(f.size)
        for j, r in enumerate(res_j):
            if r is None:
                continue
            sel = best[f] == j
            if sel.any():
                t1[sel], t2[sel], helix[sel] = r[0][f[sel]], r[1][f[sel]], r[2][f[sel]]
        return t1, t2, helix

    @staticmethod
    def _best_segment(nodes: np.ndarray, orig: np.ndarray, wrap: np.ndarray, count: np.ndarray,
                      done: np.ndarray, lo: int, hi: int, cyl: WrapCylinder, frame: tuple,
                      ws: list) -> tuple[np.ndarray, list]:
        """The segment of the path (its first node's slot; −1: none) that ``cyl`` wraps per
        frame, among those between the active points of the range ``lo``–``hi`` (the first
        the cylinder cuts, else the one lengthened least; not an arc of another wrap, and not
        where ``done``), and per candidate slot its tangent points and helix length in ground
        (None where no frame wraps it)."""
        n, size = orig.shape
        org, c, s = frame
        rw = np.asarray(cyl.rotation)
        tw = np.asarray(cyl.translation)
        slot = np.arange(size)[None, :]
        valid = slot < count[:, None]
        in_range = valid & (orig >= lo) & (orig <= hi)
        has = in_range.any(axis=1)
        start = np.argmax(in_range, axis=1)
        end = size - 1 - np.argmax(in_range[:, ::-1], axis=1)
        names = np.array([w[2].name for w in ws] + [""])  # (−1: an active point, no object)
        obj = names[wrap]
        best = np.full(n, -1)
        best_change = np.full(n, np.inf)
        locked = np.zeros(n, dtype=bool)
        res_j: list = []
        for j in range(size - 1):
            ok = has & (j >= start) & (j < end) & (j + 1 < count) & ~done
            ok &= ~((wrap[:, j] >= 0) & (wrap[:, j + 1] >= 0) & (obj[:, j] == obj[:, j + 1]))
            if not ok.any():
                res_j.append(None)
                continue
            p, q = nodes[:, j], nodes[:, j + 1]
            # the ends in the cylinder's frame: Rwᵀ (R(θ)ᵀ (p − o) − t), per row
            res = wrap_cylinder(*((_rotate_z(v - org, c, -s) - tw) @ rw for v in (p, q)), cyl)
            ok &= res.wraps
            change = res.length - np.linalg.norm(q - p, axis=1)
            take = ok & ~locked & (res.mandatory | (change < best_change))
            best[take] = j
            best_change[take] = change[take]
            locked |= take & res.mandatory
            t1 = org + _rotate_z(tw + res.t1 @ rw.T, c, s)
            t2 = org + _rotate_z(tw + res.t2 @ rw.T, c, s)
            helix = res.length - np.linalg.norm(t1 - p, axis=1) - np.linalg.norm(q - t2, axis=1)
            res_j.append((t1, t2, helix))
        return best, res_j

    def _node_weights(self, m: int, n_pts: int, nodes: np.ndarray, orig: np.ndarray,
                      wrap: np.ndarray, count: np.ndarray, length: np.ndarray, ws: list,
                      frames: dict) -> _WrappedPath:
        """The :class:`_WrappedPath` of a muscle's final nodes: each straight segment's unit
        vector subtracted at its start and added at its end (an arc between a wrap's tangent
        points, held on its body, adds nothing)."""
        n, size = orig.shape
        rows = np.arange(n)
        w_node = np.zeros((n, size, 3))
        for j in range(size - 1):
            straight = (j + 1 < count) & ~((wrap[:, j] >= 0) & (wrap[:, j] == wrap[:, j + 1]))
            d = nodes[:, j + 1] - nodes[:, j]
            nd = np.linalg.norm(d, axis=1)
            e = np.where((straight & (nd > 0))[:, None], d / np.where(nd > 0, nd, 1.0)[:, None],
                         0.0)
            w_node[:, j] -= e
            w_node[:, j + 1] += e
        w = np.zeros((n, n_pts, 3))
        tangents = []
        for j in range(size):
            on = (orig[:, j] >= 0) & (j < count)  # (slots past the count hold stale nodes)
            w[rows[on], orig[on, j]] += w_node[on, j]
        for i, (*_, cyl) in enumerate(ws):
            org = frames[cyl.body][0]
            for first in (True, False):
                r = np.zeros((n, 2))
                wt = np.zeros((n, 3))
                for j in range(size):
                    # (a wrap's first tangent point is followed by its second)
                    nxt = wrap[:, j + 1] if j + 1 < size else np.full(n, -1)
                    prv = wrap[:, j - 1] if j > 0 else np.full(n, -1)
                    sel = ((wrap[:, j] == i) & ((nxt == i) if first else (prv == i))
                           & (j < count))
                    r[sel] = nodes[sel, j, :2] - org[sel, :2]
                    wt[sel] = w_node[sel, j]
                tangents.append((cyl.body, r, wt))
        return _WrappedPath(m, length, w, tuple(tangents), (nodes, orig, wrap, count))

    def evaluate(self, values: Mapping[str, np.ndarray], *, kinematics: tuple | None = None
                 ) -> tuple[np.ndarray, np.ndarray]:
        """Path lengths ``(n_frames, n_muscles)`` m and moment arms ``−∂L/∂q``
        ``(n_frames, n_muscles, n_coordinates)`` m, in one pass; ``kinematics``: the model's
        ``body_jacobians(values)`` when already computed."""
        return self._evaluate(values, True, kinematics)

    def path_points(self, values: Mapping[str, np.ndarray]
                    ) -> dict[str, tuple[np.ndarray, list[list[str]]]]:
        """Every muscle's path as it is at the coordinate values, to look at or draw: per muscle
        ``(points, labels)``, ``points (n_frames, k, 3)`` m in ground (the active path points
        and, over a wrap, its two tangent points, in order; NaN past a frame's last), and per
        frame the labels (the path point's name, or ``"<wrap object>.T1"`` / ``".T2"``).

        Args:
            values: coordinate values ``{name: (n_frames,)}`` (rad, m; missing ones take their
                defaults).
        """
        self._evaluate(values, False)
        if not self.muscles:
            return {}
        pos, active, wrapped = self._last
        n = pos.shape[0]
        by_muscle = {wp.muscle: wp for wp in wrapped}
        out = {}
        for m, mus in enumerate(self.muscles):
            s0, n_pts = int(self._starts[m]), len(mus.points)
            wp = by_muscle.get(m)
            if wp is None:  # the active points in order
                nodes, orig, count = _active_nodes(pos, active, s0, n_pts)
                wrap = np.full(orig.shape, -1)
            else:
                nodes, orig, wrap, count = wp.nodes
            names = [mus.points[i].name for i in range(n_pts)]
            objects = [w.cylinder.name for w in mus.wraps]
            pts = np.full(nodes.shape, np.nan)
            labels = []
            for f in range(n):
                k = int(count[f])
                pts[f, :k] = nodes[f, :k]
                lab = []
                for j in range(k):
                    if wrap[f, j] < 0:
                        lab.append(names[orig[f, j]])
                    else:
                        first = j + 1 < k and wrap[f, j + 1] == wrap[f, j]
                        lab.append(f"{objects[wrap[f, j]]}.{'T1' if first else 'T2'}")
                labels.append(lab)
            out[mus.name] = (pts, labels)
        return out

    def lengths(self, values: Mapping[str, np.ndarray]) -> np.ndarray:
        """Path lengths ``(n_frames, n_muscles)`` m at the coordinate values."""
        return self._evaluate(values, False)[0]

    def moment_arms(self, values: Mapping[str, np.ndarray]) -> np.ndarray:
        """Moment arms ``−∂L/∂q``, ``(n_frames, n_muscles, n_coordinates)`` m."""
        return self._evaluate(values, True)[1]
