"""A scaled planar OpenSim model's markers and joint centres, and its inverse kinematics.

Lets a lab gait analysis take its joint centres from a subject's scaled OpenSim model
(``docs/labgait.md``), either

* from OpenSim's own IK result (an IK ``.mot``: :func:`coordinates_from_ik_mot`), or
* from an inverse kinematics solved here on the walking markers (:func:`inverse_kinematics`):
  the "global optimisation" of Lu T.-W. & O'Connor J. J. (1999), *Bone position estimation from
  skin marker co-ordinates using global optimisation with joint constraints*, J. Biomech.
  32(2):129-134 — the model's coordinates ``q`` minimise, frame by frame, the weighted sum of
  squared distances between the model's markers and the measured ones,
  ``min_q Σ_i w_i |p_i(q) − m_i|²``, which is the marker term of OpenSim's InverseKinematicsTool
  (Delp S. L. et al. 2007, IEEE Trans. Biomed. Eng. 54:1940-1950; weights as its IK task set,
  :func:`read_ik_task_weights`).

Forward kinematics (:class:`ModelKinematics`) uses the planar reader and FCCF model of
:mod:`fccf.bodies.osim` (:meth:`fccf.bodies.osim.OsimFccfModel.body_transforms`: every body's
origin and angle in the sagittal x-y plane, with the knee's coordinate-driven translations); the
out-of-plane coordinate ``z`` of a body's origin is the sum of the constant z offsets of the joint
frames on its path from the ground (a planar model rotates about z only). Markers are read from the
model's ``MarkerSet`` (body and location). The **joint centre** of a joint is the origin of its
child frame (for a pin joint the parent and child frame origins coincide; for the knee's
CustomJoint it is the tibia's origin, which moves relative to the femur with the knee angle).

**Marker errors.** :class:`IKResult` ``marker_error_m`` is OpenSim's: the 3-D distance model marker
– measured marker. A planar model (rotations about z, translations in x-y) cannot move a marker
out of its plane: each model marker's ``z`` is a constant, so the lateral part of its error does
not depend on ``q`` and leaves the IK's solution as it is (the residual's z rows have a zero
Jacobian). It only adds to the 3-D error: a lab whose origin sits 0.5 m to the side of the walkway
(at a plate's corner) puts 0.5 m into every marker's 3-D error. ``marker_error_sagittal_m`` (the
distance in the x-y plane) is what the IK fits and can get wrong; ``lateral_offset_m`` is the
constant lateral offset of the trial from the model, the weighted mean of measured − model ``z``.

Arrays are frames first, SI: coordinate values ``(n,)`` rad or m, points ``(n, 3)`` m in the
model's ground axes (OpenSim: x forward, y up, z right), marker errors ``(n,)`` m.
Errors are :class:`~fccf.exceptions.DataError` naming the file, body, marker, coordinate or frame.
"""

from __future__ import annotations

import math
import os
import xml.etree.ElementTree as ET
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pandas as pd

from fccf.exceptions import DataError

__all__ = [
    "ModelMarker",
    "ModelKinematics",
    "IKResult",
    "read_ik_task_weights",
    "coordinates_from_ik_mot",
    "inverse_kinematics",
]


@dataclass(frozen=True)
class ModelMarker:
    """A marker of an OpenSim model: its ``body`` and ``location (3,)`` m in that body's frame."""

    name: str
    body: str
    location: tuple[float, float, float]


def _rot(angle: np.ndarray, xy: np.ndarray) -> np.ndarray:
    """Rotate ``xy (2,)`` by ``angle (n,)``: ``(n, 2)``."""
    c, s = np.cos(angle), np.sin(angle)
    return np.stack([c * xy[0] - s * xy[1], s * xy[0] + c * xy[1]], axis=1)


@dataclass(eq=False)
class ModelKinematics:
    """Forward kinematics of a planar OpenSim model (module docstring).

    Build with :meth:`from_osim`. Attributes: ``markers`` (name -> :class:`ModelMarker`),
    ``coordinates`` (the model's coordinate names, file order), ``source``.
    """

    fccf: object  # fccf.bodies.osim.OsimFccfModel
    markers: dict[str, ModelMarker]
    z_origin: dict[str, float]
    source: str
    _joints: dict[str, object] = field(default_factory=dict, repr=False)

    @classmethod
    def from_osim(cls, model) -> ModelKinematics:
        """From an ``.osim`` path, an :class:`fccf.bodies.osim.OsimModel` or an
        :class:`fccf.bodies.osim.OsimFccfModel`.

        Raises:
            DataError: a marker on a body the model does not have, a marker without location;
                :class:`~fccf.exceptions.ModelFileError` from the reader.
        """
        from fccf.bodies.osim import OsimFccfModel, OsimModel, build_fccf_model, read_osim

        if isinstance(model, OsimFccfModel):
            fm = model
        elif isinstance(model, OsimModel):
            fm = build_fccf_model(model)
        else:
            fm = build_fccf_model(read_osim(model))
        om = fm.osim
        source = om.source
        bodies = set(om.bodies) | {"ground"}
        markers: dict[str, ModelMarker] = {}
        root = om.root if om.root is not None else ET.Element("none")
        model_el = root.find("Model") if root.tag == "OpenSimDocument" else root
        mset = None if model_el is None else model_el.find("MarkerSet/objects")
        # (the model's MarkerSet only: a <defaults> block's default Marker is no marker)
        for el in mset.findall("Marker") if mset is not None else ():
            name = el.get("name", "")
            frame = (el.findtext("socket_parent_frame") or el.findtext("body") or "").strip()
            body = frame.split("/")[-1]
            if body not in bodies:
                raise DataError(f"{source}: marker {name!r} is on {frame!r}, not a body of the "
                                "model")
            try:
                loc = tuple(float(v) for v in (el.findtext("location") or "").split())
            except ValueError:
                loc = ()
            if len(loc) != 3:
                raise DataError(f"{source}: marker {name!r} has no valid <location>")
            markers[name] = ModelMarker(name, body, loc)  # type: ignore[arg-type]
        # z of every body origin: constant out-of-plane offsets along the joint chain.
        z = {"ground": 0.0}
        todo = list(om.joints)
        while todo:
            left = []
            for j in todo:
                if j.parent.body not in z:
                    left.append(j)
                    continue
                dz = float(j.parent.translation[2]) - float(j.child.translation[2])
                for ax in j.axes:
                    if ax.kind == "translation" and ax.axis[2] != 0.0:
                        dz += float(ax.function.evaluate(np.zeros(1), 0)[0]) * float(ax.axis[2])
                z[j.child.body] = z[j.parent.body] + dz
            if len(left) == len(todo):
                raise DataError(f"{source}: joints {[j.name for j in left]} are not connected "
                                "to the ground")
            todo = left
        return cls(fccf=fm, markers=markers, z_origin=z, source=source,
                   _joints={j.name: j for j in om.joints})

    @property
    def coordinates(self) -> list[str]:
        return list(self.fccf.osim.coordinates)

    @property
    def free_coordinates(self) -> list[str]:
        """Coordinates that are not locked (file order)."""
        return [c for c, v in self.fccf.osim.coordinates.items() if not v.locked]

    def points(self, values: Mapping[str, np.ndarray],
               points: Mapping[str, tuple[str, Sequence[float]]]) -> dict[str, np.ndarray]:
        """Ground positions ``(n, 3)`` m of body-fixed points ``{name: (body, (x, y, z))}`` at the
        coordinate values ``{coordinate: (n,)}`` (rad, m; missing: default values)."""
        tf = self.fccf.body_transforms(values)
        out = {}
        for name, (body, loc) in points.items():
            if body not in tf:
                raise DataError(f"{self.source}: no body {body!r} (point {name!r})")
            o, a = tf[body]
            xy = o + _rot(a, np.asarray(loc[:2], float))
            zz = np.full(len(a), self.z_origin[body] + float(loc[2]))
            out[name] = np.column_stack([xy, zz])
        return out

    def marker_positions(self, values: Mapping[str, np.ndarray],
                         names: Sequence[str] | None = None) -> dict[str, np.ndarray]:
        """The model's markers ``(n, 3)`` m in ground (all, or ``names``)."""
        names = list(self.markers) if names is None else list(names)
        missing = [m for m in names if m not in self.markers]
        if missing:
            raise DataError(f"{self.source}: no marker(s) {missing} in the model's MarkerSet")
        return self.points(values, {m: (self.markers[m].body, self.markers[m].location)
                                    for m in names})

    def joint_centre_point(self, joint: str) -> tuple[str, tuple[float, float, float]]:
        """``(body, location)`` of a joint's centre: its child frame's origin (module
        docstring)."""
        if joint not in self._joints:
            raise DataError(f"{self.source}: no joint {joint!r}; joints: {', '.join(self._joints)}")
        child = self._joints[joint].child
        return child.body, tuple(float(v) for v in child.translation)

    def joint_centres(self, values: Mapping[str, np.ndarray],
                      joints: Sequence[str]) -> dict[str, np.ndarray]:
        """Joint centres ``(n, 3)`` m in ground (the child frames' origins)."""
        return self.points(values, {j: self.joint_centre_point(j) for j in joints})


# --------------------------------------------------------------------------------- IK inputs
def read_ik_task_weights(path: str | os.PathLike[str]) -> dict[str, float]:
    """Marker weights of an OpenSim IK setup file: ``{marker: weight}`` from its
    ``IKMarkerTask`` elements (``<apply>false</apply>`` gives weight 0).

    Args:
        path: the IK setup XML file.

    Raises:
        DataError: unreadable XML, a task without a numeric weight.
    """
    path = Path(path)
    try:
        root = ET.parse(path).getroot()
    except (OSError, ET.ParseError) as exc:
        raise DataError(f"{path}: cannot read the IK setup file ({exc})") from None
    out: dict[str, float] = {}
    for task in root.iter("IKMarkerTask"):
        name = task.get("name", "")
        apply = (task.findtext("apply") or "true").strip().lower() == "true"
        try:
            w = float((task.findtext("weight") or "1").strip())
        except ValueError:
            raise DataError(f"{path}: IKMarkerTask {name!r}: weight is not a number") from None
        out[name] = w if apply else 0.0
    if not out:
        raise DataError(f"{path}: no IKMarkerTask elements (not an OpenSim IK setup file?)")
    return out


def coordinates_from_ik_mot(path: str | os.PathLike[str], kinematics: ModelKinematics
                            ) -> tuple[np.ndarray, dict[str, np.ndarray]]:
    """``(time (n,), {coordinate: (n,)})`` from an OpenSim IK ``.mot`` (angles in rad: a file
    with ``inDegrees=yes`` is converted for the model's rotational coordinates only).

    Args:
        path: the ``.mot`` file (time in s; coordinates in rad or deg, m).
        kinematics: the model (:meth:`ModelKinematics.from_osim`); its free coordinates are read.

    Returns:
        Time ``(n,)`` s, and free coordinate -> ``(n,)`` values (rad or m).

    Raises:
        DataError: no ``time`` column, a free coordinate of the model missing from the file; the
            checks of :func:`fccf.bodies.osim.inverse_dynamics_from_ik` on its IK file: a time
            that does not increase, a NaN/inf in a free coordinate's column (naming the file,
            the column and the line), a file in rad (``inDegrees`` not ``yes``) with a
            rotational coordinate beyond ±2π (degrees mislabelled).
    """
    from fccf.bodies.osim import check_ik_columns, check_ik_coordinates
    from fccf.motion.io import read_storage

    table = read_storage(path)
    cols = table.index()
    if "time" not in cols:
        raise DataError(f"{path}: no 'time' column")
    coords = kinematics.fccf.osim.coordinates
    free = kinematics.free_coordinates
    check_ik_columns(table, kinematics.fccf.osim, free)
    time = table.data[:, cols["time"]]
    vals = table.data[:, [cols[c] for c in free]]
    rot = np.array([coords[c].motion == "rotational" for c in free], dtype=bool)
    deg = table.in_degrees
    check_ik_coordinates(table, free, vals, rot, time)
    out = {}
    for j, c in enumerate(free):
        v = vals[:, j].copy()
        out[c] = np.deg2rad(v) if deg and rot[j] else v
    return time.copy(), out


# ------------------------------------------------------------------------------------- IK
@dataclass(eq=False)
class IKResult:
    """Inverse kinematics of a model on a marker trial (:func:`inverse_kinematics`).

    Attributes:
        coordinates: coordinate -> ``(n,)`` rad or m (free coordinates solved; locked ones at
            their default values).
        marker_error_m: DataFrame ``(n, markers)``: 3-D distance model marker – measured marker
            per frame (NaN where the marker was not visible), as OpenSim's IK reports it.
        weights: the marker weights used.
        rms_error_m: ``(n,)`` weighted RMS of ``marker_error_m`` per frame (OpenSim's "marker
            error RMS").
        iterations: Levenberg–Marquardt iterations taken; ``converged``: ``(n,)`` bool.
        marker_error_sagittal_m: DataFrame ``(n, markers)``: the distance in the model's x-y
            plane, the part of the error the IK can change (module docstring).
        lateral_offset_m: the trial's constant lateral (``z``) offset from the model, m: the
            weighted mean over the visible markers and frames of measured − model ``z`` (in
            every 3-D error; not in the solution).
    """

    coordinates: dict[str, np.ndarray]
    marker_error_m: pd.DataFrame
    weights: dict[str, float]
    rms_error_m: np.ndarray
    iterations: int
    converged: np.ndarray
    marker_error_sagittal_m: pd.DataFrame = field(default_factory=pd.DataFrame)
    lateral_offset_m: float = 0.0


def inverse_kinematics(
    kinematics: ModelKinematics,
    markers: Mapping[str, np.ndarray],
    weights: Mapping[str, float] | None = None,
    *,
    initial: Mapping[str, np.ndarray] | None = None,
    coordinate_tasks: Mapping[str, tuple[float, float]] | None = None,
    max_iterations: int = 100,
    tolerance: float = 1e-8,
    source: str = "marker trial",
) -> IKResult:
    """Weighted least-squares inverse kinematics of a planar model, every frame (module
    docstring: Lu & O'Connor 1999; OpenSim's IK marker objective).

    ``min_q Σ_i w_i |p_i(q) − m_i|²`` over the free coordinates, each frame independently,
    solved for all frames at once by Levenberg–Marquardt (Jacobian by forward differences of the
    vectorised forward kinematics, damping per frame, coordinates of a ``clamped`` coordinate kept
    in its range). Markers absent in a frame (NaN) drop out of that frame.

    Args:
        kinematics: :meth:`ModelKinematics.from_osim` of the scaled model.
        markers: measured marker name -> ``(n, 3)`` m in the model's ground axes; the markers used
            are those the model has (and with weight > 0).
        weights: marker -> weight (default 1 for every model marker in ``markers``; markers not
            listed get 0 when ``weights`` is given). E.g. :func:`read_ik_task_weights`.
        initial: start values ``{coordinate: (n,)}``; default: the coordinates' defaults, with the
            ground joint's translations moved so that the root body's markers' centroid matches.
        coordinate_tasks: ``{coordinate: (value, weight)}``: the term ``weight (q − value)²``
            added to the objective (OpenSim's IKCoordinateTask; rad or m); a locked coordinate's
            task is left out (it does not move).
        max_iterations, tolerance: stop when every frame's step is below ``tolerance`` (rad / m).
        source: trial name for messages.

    Raises:
        DataError: no usable marker, fewer visible markers than coordinates in some frame (frames
            named), a frame that does not converge.
    """
    names = [m for m in markers if m in kinematics.markers]
    if weights is None:
        w = {m: 1.0 for m in names}
    else:
        w = {m: float(weights.get(m, 0.0)) for m in names}
    names = [m for m in names if w[m] > 0]
    if not names:
        raise DataError(f"{source}: none of its markers is a marker of {kinematics.source} with a "
                        "weight > 0")
    _warn_unpaired(list(kinematics.markers),
                   [m for m in kinematics.markers
                    if weights is None or float(weights.get(m, 0.0)) > 0.0],
                   list(markers), model=kinematics.source, source=source,
                   which="" if weights is None else " weighted > 0")
    meas = np.stack([np.asarray(markers[m], float) for m in names], axis=1)  # (n, M, 3)
    n = meas.shape[0]
    vis = np.isfinite(meas).all(axis=2)
    sw = np.sqrt(np.array([w[m] for m in names]))[None, :] * vis  # (n, M)
    meas0 = np.where(vis[:, :, None], meas, 0.0)
    free = kinematics.free_coordinates
    k = len(free)
    # A planar model's marker gives 2 useful equations (its z is fixed).
    few = np.flatnonzero(2 * vis.sum(axis=1) < k)
    if few.size:
        raise DataError(f"{source}: fewer visible model markers than coordinates to solve in "
                        f"{few.size} frame(s) from frame {few[0]} (0-based)")
    coords = kinematics.fccf.osim.coordinates
    q = np.zeros((n, k))
    for i, c in enumerate(free):
        q[:, i] = coords[c].default_value
    if initial is not None:
        for i, c in enumerate(free):
            if c in initial:
                q[:, i] = np.asarray(initial[c], float)
    else:
        _initial_translation(kinematics, q, free, names, meas, vis)
    lo = np.array([coords[c].range[0] if coords[c].clamped else -np.inf for c in free])
    hi = np.array([coords[c].range[1] if coords[c].clamped else np.inf for c in free])
    q = np.clip(q, lo, hi)

    tasks = {c: t for c, t in (coordinate_tasks or {}).items() if c in free}
    unknown = sorted(set(coordinate_tasks or {}) - set(coords))
    if unknown:
        raise DataError(f"{source}: coordinate task(s) on {unknown}, not coordinates of "
                        f"{kinematics.source}")
    t_col = np.array([free.index(c) for c in tasks], dtype=int)
    t_val = np.array([float(v) for v, _ in tasks.values()])
    t_sw = np.sqrt(np.array([float(w) for _, w in tasks.values()]))

    def residual(qq: np.ndarray, rows: np.ndarray) -> np.ndarray:
        vals = {c: qq[:, i] for i, c in enumerate(free)}
        pos = kinematics.marker_positions(vals, names)
        p = np.stack([pos[m] for m in names], axis=1)
        out = ((p - meas0[rows]) * sw[rows, :, None]).reshape(len(rows), -1)
        if not t_col.size:
            return out
        return np.concatenate([out, (qq[:, t_col] - t_val) * t_sw], axis=1)

    every = np.arange(n)
    r = residual(q, every)
    cost = (r**2).sum(axis=1)
    lam = np.full(n, 1e-6)
    done = np.zeros(n, bool)
    it = 0
    h = 1e-7
    while it < max_iterations:
        it += 1
        act = np.flatnonzero(~done)  # frames still iterating
        qa, ra = q[act], r[act]
        jac = np.empty((act.size, ra.shape[1], k))
        for i in range(k):
            qh = qa.copy()
            qh[:, i] += h
            jac[:, :, i] = (residual(qh, act) - ra) / h
        jtj = np.einsum("nri,nrj->nij", jac, jac)
        jtr = np.einsum("nri,nr->ni", jac, ra)
        diag = np.einsum("nii->ni", jtj)
        la = lam[act]
        a = jtj + la[:, None, None] * (np.eye(k)[None] * np.maximum(diag, 1e-12)[:, :, None])
        step = -np.linalg.solve(a, jtr[:, :, None])[:, :, 0]
        q_new = np.clip(qa + step, lo, hi)
        r_new = residual(q_new, act)
        cost_new = (r_new**2).sum(axis=1)
        better = cost_new <= cost[act]
        q[act[better]] = q_new[better]
        r[act[better]] = r_new[better]
        cost[act[better]] = cost_new[better]
        done[act[better & (np.max(np.abs(step), axis=1) < tolerance)]] = True
        lam[act] = np.where(better, np.maximum(la / 10.0, 1e-12), la * 10.0)
        if done.all():
            break
    if not done.all():
        bad = np.flatnonzero(~done)
        raise DataError(f"{source}: inverse kinematics of {kinematics.source} did not converge in "
                        f"{max_iterations} iterations in {bad.size} frame(s) from frame {bad[0]}")
    vals = {c: q[:, i].copy() for i, c in enumerate(free)}
    pos = kinematics.marker_positions(vals, names)
    gap = np.stack([pos[m] for m in names], axis=1) - meas0  # (n, M, 3) model − measured
    err = {m: np.where(vis[:, j], np.linalg.norm(gap[:, j], axis=1), np.nan)
           for j, m in enumerate(names)}
    sag = {m: np.where(vis[:, j], np.hypot(gap[:, j, 0], gap[:, j, 1]), np.nan)
           for j, m in enumerate(names)}
    wsum = (sw**2).sum(axis=1)
    cost_markers = ((gap * sw[:, :, None]) ** 2).sum(axis=(1, 2))  # (without the tasks)
    rms = np.sqrt(cost_markers / np.where(wsum > 0, wsum, 1.0))
    lateral = float(np.sum(-gap[:, :, 2] * sw**2) / np.sum(sw**2))
    out = {c: np.full(n, coords[c].default_value) for c in coords}
    out.update(vals)
    return IKResult(coordinates=out, marker_error_m=pd.DataFrame(err), weights=w,
                    rms_error_m=rms, iterations=it, converged=done,
                    marker_error_sagittal_m=pd.DataFrame(sag), lateral_offset_m=lateral)


#: the IK and the model calibration warn when fewer than this fraction of the model's markers
#: they pair (those weighted > 0, those of the bodies placed) are in the trial
PAIRED_FRACTION_MIN = 0.5


def _warn_unpaired(model_markers: Sequence[str], wanted: Sequence[str], trial: Sequence[str], *,
                   model: object, source: str, by: str = "the IK", which: str = "",
                   stacklevel: int = 3) -> None:
    """Warn when ``by`` (the IK, the model calibration) pairs few of the model's markers with
    the trial's (markers pair by name, as in OpenSim): a model marker of ``wanted`` missing from
    the trial next to a trial label of nearly its name (case aside, difflib ratio >= 0.8:
    ``R.HEEL`` for ``R.Heel``), or fewer than :data:`PAIRED_FRACTION_MIN` of ``wanted`` found —
    another labelling convention, whose markers had been left out silently.

    Args:
        model_markers: every marker of the model (trial labels that are none of them are the
            candidates for a missing one).
        wanted: the model's markers the pairing uses (weighted > 0, on the bodies placed).
        trial: the trial's labels.
        model: the model file, for the message; ``which`` follows "markers of <model>"
            (" weighted > 0").
        source: the trial's name; ``stacklevel`` that of :func:`warnings.warn` (3: the caller
            of the function that calls this one).
    """
    import warnings

    from fccf.bodies.osim import _closest

    labels, known = set(trial), set(model_markers)
    absent = [m for m in wanted if m not in labels]
    if not absent:
        return
    found = len(wanted) - len(absent)
    unused = [m for m in trial if m not in known]
    close = {m: t for m in absent if (t := _closest(m, unused, cutoff=0.8)) is not None}
    few = found < PAIRED_FRACTION_MIN * len(wanted)
    if not (close or few):
        return
    what = f"{found} of the {len(wanted)} markers of {model}{which}"
    pairs = ", ".join(f"{t!r} (model {m!r})" for m, t in close.items())
    missing = ", ".join(repr(m) for m in absent[:8]) + (", ..." if len(absent) > 8 else "")
    warnings.warn(f"{source}: {by} pairs markers by name and found {what} (not found: "
                  f"{missing}){'; trial labels close to them: ' + pairs if pairs else ''}: give "
                  "the trial's markers the model's names (a lab marker set: [model_markers])",
                  UserWarning, stacklevel=stacklevel)


def _initial_translation(kinematics: ModelKinematics, q: np.ndarray, free: list[str],
                         names: list[str], meas: np.ndarray, vis: np.ndarray) -> None:
    """Move the ground joint's translation coordinates so that the markers of the root body
    (or all markers) have their measured centroid (in place)."""
    fm = kinematics.fccf
    root = next((j for j in fm.osim.joints if j.parent.body == "ground"), None)
    if root is None:
        return
    on_root = [i for i, m in enumerate(names) if kinematics.markers[m].body == root.child.body]
    use = on_root if on_root else list(range(len(names)))
    vals = {c: q[:, i] for i, c in enumerate(free)}
    pos = kinematics.marker_positions(vals, [names[i] for i in use])
    p = np.stack([pos[names[i]] for i in use], axis=1)
    v = vis[:, use]
    cnt = np.maximum(v.sum(axis=1), 1)[:, None]
    gap = (np.where(v[:, :, None], meas[:, use] - p, 0.0).sum(axis=1)) / cnt  # (n, 3)
    for ax in root.axes:
        if ax.kind == "translation" and ax.coordinate in free and not math.isclose(
                float(np.linalg.norm(ax.axis[:2])), 0.0):
            i = free.index(ax.coordinate)
            a = np.asarray(ax.axis[:2], float)
            q[:, i] += gap[:, :2] @ a / float(a @ a)
