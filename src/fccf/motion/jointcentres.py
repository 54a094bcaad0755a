"""Joint centres from skin markers: rigid cluster fits, static calibration, hip regressions.

How gait labs place joint centres when no marker sits on them (``docs/jointcentres.md``):

1. **Cluster fit** (:func:`fit_rigid_cluster`). Each segment carries a cluster of >= 3 tracking
   markers. Its pose per frame is the least-squares rigid-body transformation from the cluster's
   reference configuration ``a_i`` (technical frame) to the measured positions ``b_i``:
   ``min_{R, d} sum_i w_i |R a_i + d - b_i|^2`` with ``R`` a rotation, solved in closed form by the
   singular value decomposition (Söderkvist I. & Wedin P.-Å., 1993, *Determining the movements of
   the skeleton using well-configured markers*, J. Biomech. 26(12):1473-1477):
   ``ā, b̄`` the (visible-marker) centroids, ``C = sum_i w_i (b_i - b̄)(a_i - ā)^T = U S V^T``,
   ``R = U diag(1, 1, det(U V^T)) V^T`` (the determinant factor excludes reflections),
   ``d = b̄ - R ā``. The fit residual per frame is the RMS distance ``|R a_i + d - b_i|`` over the
   visible markers.
2. **Static calibration** (:func:`calibrate_segment`). In a static trial the anatomical landmarks
   (epicondyles, malleoli, heel, toe, the hip centre from a regression) are expressed in the
   segment's technical frame, built from the cluster's mean static positions: origin at the
   cluster centroid, ``e1`` along marker 0 → marker 1, ``e3 = e1 × (marker 2 - marker 0)``
   normalised, ``e2 = e3 × e1``.
3. **Reconstruction** (:func:`reconstruct_landmarks`). In the walking trial each landmark is
   ``R l + d`` with the per-frame cluster fit.
4. **Centres**: knee = midpoint of the lateral and medial femoral epicondyles, ankle = midpoint of
   the lateral and medial malleoli; hip by a pelvic regression (:func:`hip_centre_in_pelvis`:
   Harrington et al. 2007 by default, Bell et al. 1990, Davis et al. 1991).

:func:`joint_centres_from_trials` runs the whole chain on a static and a walking
:class:`~fccf.motion.io.MarkerData` with a :class:`~fccf.motion.markersets.MarkerSet`.

Array conventions
-----------------
Frames first, SI: marker arrays ``(n_frames, n_markers, 3)`` or, per marker, ``(n_frames, 3)`` in
**m**, in the file's (global) axes; NaN = not visible. Rotations ``(n_frames, 3, 3)`` map technical
(local) to global coordinates, ``x_global = R @ x_local + d``; translations ``(n_frames, 3)`` m;
residuals ``(n_frames,)`` m. The pelvis frame of the hip regressions is ISB's (Wu et al. 2002):
origin at the mid-point of the ASIS, ``z`` from the left to the right ASIS, ``x`` anterior (in the
plane of the ASIS and the mid-PSIS point, perpendicular to ``z``), ``y = z × x`` superior.

Errors are :class:`~fccf.exceptions.DataError` naming the segment, marker, landmark and frames.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field

import numpy as np
import pandas as pd

from fccf.exceptions import DataError

__all__ = [
    "HIP_METHODS",
    "GAP_POLICIES",
    "RigidFit",
    "SegmentCalibration",
    "JointCentres",
    "fit_rigid_cluster",
    "technical_frame",
    "calibrate_segment",
    "reconstruct_landmarks",
    "pelvis_frame",
    "pelvis_dimensions",
    "hip_centre_in_pelvis",
    "hip_joint_centres",
    "midpoint",
    "chord_point",
    "joint_centres_from_trials",
    "MODEL_CARRIERS",
    "MODEL_BODIES",
    "ModelCentre",
    "model_static_centres",
    "DEFAULT_MAX_CENTRE_GAP_M",
    "centre_gaps",
    "check_centre_gaps",
]

#: Hip joint centre regressions (:func:`hip_centre_in_pelvis`).
HIP_METHODS: tuple[str, ...] = ("harrington", "bell", "davis")

#: What to do with frames where a cluster has fewer than 3 visible markers.
GAP_POLICIES: tuple[str, ...] = ("error", "nan")

#: Default largest median cluster-fit residual before the walking trial's cluster is declared
#: inconsistent with the static trial's (m). Skin-marker clusters fit to a few mm in gait.
DEFAULT_MAX_RESIDUAL_M = 0.010

_MIN_SPREAD_M = 1e-4  # clusters whose markers are collinear to within 0.1 mm are degenerate


def _frames_text(frames: np.ndarray, limit: int = 8) -> str:
    frames = np.asarray(frames, dtype=int)
    shown = ", ".join(str(int(f)) for f in frames[:limit])
    more = f", ... ({len(frames)} frames)" if len(frames) > limit else ""
    return f"{shown}{more}"


# ------------------------------------------------------------------------------ cluster fit
@dataclass(frozen=True, eq=False)
class RigidFit:
    """Per-frame pose of one segment from its marker cluster (:func:`fit_rigid_cluster`).

    Attributes:
        segment: segment name (for messages).
        rotation: ``(n, 3, 3)`` technical → global (NaN in invalid frames).
        translation: ``(n, 3)`` m, global position of the technical frame's origin.
        residual_m: ``(n,)`` m, RMS over the visible markers of ``|R a_i + d - b_i|``.
        n_visible: ``(n,)`` visible (non-NaN) cluster markers per frame.
        valid: ``(n,)`` bool, >= 3 non-collinear markers were visible.
        markers: names of the cluster markers, in column order.
    """

    segment: str
    rotation: np.ndarray
    translation: np.ndarray
    residual_m: np.ndarray
    n_visible: np.ndarray
    valid: np.ndarray
    markers: tuple[str, ...] = ()

    def transform(self, points: np.ndarray) -> np.ndarray:
        """Technical-frame points ``(k, 3)`` / ``(3,)`` → global ``(n, k, 3)`` / ``(n, 3)``."""
        p = np.asarray(points, dtype=float)
        single = p.ndim == 1
        p = p.reshape(-1, 3)
        out = np.einsum("nij,kj->nki", self.rotation, p) + self.translation[:, None, :]
        return out[:, 0, :] if single else out


def fit_rigid_cluster(
    reference: np.ndarray,
    markers: np.ndarray,
    *,
    segment: str = "cluster",
    marker_names: Sequence[str] | None = None,
    gaps: str = "error",
) -> RigidFit:
    """Least-squares rigid-body pose of a marker cluster in every frame (Söderkvist & Wedin 1993).

    Solves ``min_{R in SO(3), d} sum_i w_i |R a_i + d - b_i|^2`` per frame by the SVD (module
    docstring), vectorised over frames; ``w_i = 1`` for visible markers and 0 for NaN ones.

    Args:
        reference: ``(m, 3)`` marker positions in the technical frame, m.
        markers: ``(n, m, 3)`` measured global positions, m; NaN = not visible.
        segment: name used in messages.
        marker_names: the ``m`` marker names, for messages.
        gaps: ``"error"`` (default): a frame with fewer than 3 visible markers raises;
            ``"nan"``: such frames get NaN rotation/translation/residual and ``valid = False``.

    Raises:
        DataError: shapes; a collinear reference; frames with < 3 visible or collinear visible
            markers (with ``gaps="error"``; the message names the segment, frames and markers).

    Examples:
        A cluster of four markers turned 30° about z and moved by d = (1, 2, 0) m: the fit
        recovers R and d exactly (residual 0); with one marker hidden (NaN) the three others
        still give the pose.

        >>> import numpy as np
        >>> from fccf.motion.jointcentres import fit_rigid_cluster
        >>> a = np.array([[0.0, 0.0, 0.0], [0.1, 0.0, 0.0], [0.0, 0.1, 0.0], [0.0, 0.0, 0.1]])
        >>> c, s = np.cos(np.pi / 6), np.sin(np.pi / 6)
        >>> R = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
        >>> b = (a @ R.T + [1.0, 2.0, 0.0])[None]           # (n_frames, m, 3), m
        >>> b = np.concatenate([b, b])
        >>> b[1, 3] = np.nan                                 # marker 3 hidden in frame 1
        >>> fit = fit_rigid_cluster(a, b)
        >>> bool(np.allclose(fit.rotation, R)), bool(np.allclose(fit.translation, [1, 2, 0]))
        (True, True)
        >>> fit.n_visible, fit.valid, bool(np.all(fit.residual_m < 1e-12))
        (array([4, 3]), array([ True,  True]), True)
        >>> round(float(np.degrees(np.arctan2(fit.rotation[0, 1, 0], fit.rotation[0, 0, 0]))), 9)
        30.0
    """
    if gaps not in GAP_POLICIES:
        raise DataError(f"segment {segment!r}: gaps must be one of {GAP_POLICIES}, not {gaps!r}")
    a = np.asarray(reference, dtype=float)
    b = np.asarray(markers, dtype=float)
    names = tuple(marker_names) if marker_names is not None else tuple(
        f"marker {i}" for i in range(a.shape[0] if a.ndim == 2 else 0)
    )
    if a.ndim != 2 or a.shape[1] != 3 or a.shape[0] < 3:
        raise DataError(
            f"segment {segment!r}: the reference cluster must be (m >= 3, 3), got {a.shape}"
        )
    if b.ndim != 3 or b.shape[1:] != a.shape:
        raise DataError(
            f"segment {segment!r}: markers must be (n_frames, {a.shape[0]}, 3), got {b.shape}"
        )
    if not np.isfinite(a).all():
        raise DataError(f"segment {segment!r}: the reference cluster has NaN coordinates")
    spread = np.linalg.svd(a - a.mean(axis=0), compute_uv=False)
    if spread[1] < _MIN_SPREAD_M:
        raise DataError(
            f"segment {segment!r}: the cluster markers {', '.join(names)} are collinear "
            "(a rigid-body fit needs 3 non-collinear markers)"
        )
    visible = np.isfinite(b).all(axis=2)  # (n, m)
    n_vis = visible.sum(axis=1)
    w = visible.astype(float)
    b0 = np.where(visible[:, :, None], b, 0.0)
    safe = np.maximum(n_vis, 1)[:, None]
    a_bar = (w @ a) / safe  # (n, 3)
    b_bar = np.einsum("nm,nmi->ni", w, b0) / safe
    ac = a[None, :, :] - a_bar[:, None, :]
    bc = (b0 - b_bar[:, None, :]) * w[:, :, None]
    c = np.einsum("nmi,nmj->nij", bc, ac)
    u, s, vt = np.linalg.svd(c)
    det = np.linalg.det(u @ vt)
    fix = np.ones((len(b), 3))
    fix[:, 2] = np.sign(det)
    fix[:, 2][fix[:, 2] == 0] = 1.0
    rot = np.einsum("nij,nj,njk->nik", u, fix, vt)
    trans = b_bar - np.einsum("nij,nj->ni", rot, a_bar)
    # Collinear visible markers: the second singular value of the visible reference vanishes.
    ac_vis = ac * w[:, :, None]
    s_ref = np.linalg.svd(ac_vis, compute_uv=False)  # (n, 3)
    valid = (n_vis >= 3) & (s_ref[:, 1] >= _MIN_SPREAD_M)
    bad = np.flatnonzero(~valid)
    if bad.size and gaps == "error":
        hidden = [
            names[j] for j in range(a.shape[0]) if not visible[bad, j].all()
        ]
        raise DataError(
            f"segment {segment!r}: fewer than 3 visible (non-collinear) cluster markers in "
            f"{bad.size} frame(s) (0-based): {_frames_text(bad)}; markers missing there: "
            f"{', '.join(hidden) or 'none (collinear)'} — fill the gaps in the trial (through "
            "the API, gaps='nan' leaves those frames NaN)"
        )
    fitted = np.einsum("nij,mj->nmi", rot, a) + trans[:, None, :]
    sq = np.where(visible, ((fitted - b0) ** 2).sum(axis=2), 0.0)
    residual = np.sqrt(sq.sum(axis=1) / safe[:, 0])
    rot[~valid] = np.nan
    trans[~valid] = np.nan
    residual[~valid] = np.nan
    return RigidFit(
        segment=segment,
        rotation=rot,
        translation=trans,
        residual_m=residual,
        n_visible=n_vis,
        valid=valid,
        markers=names,
    )


# -------------------------------------------------------------------------- calibration
def technical_frame(points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Technical frame of a cluster: ``(origin (3,), axes (3, 3))``, axes as **columns**.

    Origin at the centroid of ``points (m >= 3, 3)``; ``e1`` along point 0 → point 1,
    ``e3 = e1 × (point 2 - point 0)`` normalised, ``e2 = e3 × e1``. Global = ``axes @ local +
    origin``.

    Raises:
        DataError: the first three points are (nearly) collinear.
    """
    p = np.asarray(points, dtype=float)
    e1 = p[1] - p[0]
    n1 = np.linalg.norm(e1)
    e3 = np.cross(e1, p[2] - p[0])
    n3 = np.linalg.norm(e3)
    if n1 < _MIN_SPREAD_M or n3 < _MIN_SPREAD_M * n1:
        raise DataError("technical frame: the first three cluster markers are collinear")
    e1 = e1 / n1
    e3 = e3 / n3
    e2 = np.cross(e3, e1)
    return p.mean(axis=0), np.stack([e1, e2, e3], axis=1)


@dataclass(frozen=True, eq=False)
class SegmentCalibration:
    """A segment calibrated in a static trial (:func:`calibrate_segment`).

    Attributes:
        segment: name.
        cluster: tracking marker names.
        cluster_local: ``(m, 3)`` m, their mean static positions in the technical frame.
        landmarks: landmark name -> ``(3,)`` m in the technical frame.
        origin, axes: the technical frame in the static trial's global axes (axes as columns).
        static_residual_m: median over the static frames of the cluster-fit residual (skin and
            marker jitter while standing), m.
    """

    segment: str
    cluster: tuple[str, ...]
    cluster_local: np.ndarray
    landmarks: dict[str, np.ndarray]
    origin: np.ndarray
    axes: np.ndarray
    static_residual_m: float


def _static_mean(
    static: Mapping[str, np.ndarray], name: str, *, segment: str, source: str
) -> np.ndarray:
    if name not in static:
        raise DataError(
            f"{source}: segment {segment!r}: no marker {name!r} in the static trial; "
            f"available: {', '.join(static)}"
        )
    x = np.asarray(static[name], dtype=float).reshape(-1, 3)
    ok = np.isfinite(x).all(axis=1)
    if not ok.any():
        raise DataError(f"{source}: segment {segment!r}: marker {name!r} is never visible")
    return x[ok].mean(axis=0)


def calibrate_segment(
    segment: str,
    cluster: Sequence[str],
    static: Mapping[str, np.ndarray],
    *,
    landmarks: Iterable[str] = (),
    points: Mapping[str, np.ndarray] | None = None,
    source: str = "static trial",
) -> SegmentCalibration:
    """Express a segment's landmarks in its technical frame from a static trial.

    Args:
        segment: name (messages).
        cluster: >= 3 tracking marker names (present in the static and the walking trials).
        static: marker name -> ``(n_static, 3)`` m (or ``(3,)``); each marker's static position is
            its mean over the frames where it is visible.
        landmarks: marker names of the static trial to carry (e.g. the medial epicondyle).
        points: further landmarks given as global points ``(3,)`` m in the static trial's axes
            (e.g. the hip centre from a regression on the static pelvis markers).
        source: trial name for messages.

    Raises:
        DataError: fewer than 3 cluster markers, a marker missing or never visible (named).
    """
    cluster = tuple(cluster)
    if len(cluster) < 3:
        raise DataError(
            f"{source}: segment {segment!r}: a cluster needs >= 3 markers, got {list(cluster)}"
        )
    mean = np.stack([_static_mean(static, m, segment=segment, source=source) for m in cluster])
    origin, axes = technical_frame(mean)
    local = (mean - origin) @ axes
    marks: dict[str, np.ndarray] = {}
    for name in landmarks:
        marks[name] = (_static_mean(static, name, segment=segment, source=source) - origin) @ axes
    for name, p in (points or {}).items():
        marks[name] = (np.asarray(p, dtype=float).reshape(3) - origin) @ axes
    frames = np.stack(
        [np.asarray(static[m], dtype=float).reshape(-1, 3) for m in cluster], axis=1
    )
    fit = fit_rigid_cluster(local, frames, segment=segment, marker_names=cluster, gaps="nan")
    res = fit.residual_m[fit.valid]
    return SegmentCalibration(
        segment=segment,
        cluster=cluster,
        cluster_local=local,
        landmarks=marks,
        origin=origin,
        axes=axes,
        static_residual_m=float(np.median(res)) if res.size else math.nan,
    )


def reconstruct_landmarks(
    calibration: SegmentCalibration,
    markers: Mapping[str, np.ndarray],
    *,
    gaps: str = "error",
    max_residual_m: float | None = DEFAULT_MAX_RESIDUAL_M,
    source: str = "walking trial",
) -> tuple[dict[str, np.ndarray], RigidFit]:
    """Landmarks of a calibrated segment in every frame of a trial: ``R l + d`` per frame.

    Args:
        calibration: from :func:`calibrate_segment`.
        markers: marker name -> ``(n, 3)`` m (the walking trial, same axes as the static one).
        gaps: :func:`fit_rigid_cluster`'s gap policy.
        max_residual_m: the median fit residual over valid frames above which the walking
            cluster is declared not to be the static one (different placement, subject or
            labels); ``None`` disables the check.
        source: trial name for messages.

    Returns:
        ``(landmark name -> (n, 3) m, RigidFit)``.

    Raises:
        DataError: a cluster marker absent from the trial (the static and walking marker sets
            differ), gaps (policy ``"error"``), or a residual above ``max_residual_m``.
    """
    seg = calibration.segment
    missing = [m for m in calibration.cluster if m not in markers]
    if missing:
        raise DataError(
            f"{source}: segment {seg!r}: cluster marker(s) {', '.join(map(repr, missing))} of "
            f"the static trial are not in this trial (the static and walking trials' markers "
            f"differ); markers here: {', '.join(markers)}"
        )
    b = np.stack([np.asarray(markers[m], dtype=float) for m in calibration.cluster], axis=1)
    try:
        fit = fit_rigid_cluster(
            calibration.cluster_local, b, segment=seg, marker_names=calibration.cluster, gaps=gaps
        )
    except DataError as exc:  # (the frames without a cluster: name the trial's file)
        raise DataError(f"{source}: {exc}") from None
    if max_residual_m is not None and fit.valid.any():
        med = float(np.median(fit.residual_m[fit.valid]))
        if med > max_residual_m:
            raise DataError(
                f"{source}: segment {seg!r}: the cluster {', '.join(calibration.cluster)} does "
                f"not match the static trial's (median fit residual {med * 1e3:.1f} mm > "
                f"{max_residual_m * 1e3:.1f} mm): different marker placement, subject or labels"
            )
    out = {name: fit.transform(p) for name, p in calibration.landmarks.items()}
    return out, fit


# ------------------------------------------------------------------------------- hip centre
def pelvis_frame(
    rasis: np.ndarray, lasis: np.ndarray, mid_psis: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """ISB pelvis frame per frame: ``(origin (n, 3), axes (n, 3, 3))``, axes as columns x, y, z.

    Origin = mid-ASIS; ``z`` = left → right ASIS; ``x`` = the component of mid-PSIS → mid-ASIS
    perpendicular to ``z`` (anterior); ``y = z × x`` (superior). ``(3,)`` inputs give ``(1, ...)``.

    Args:
        rasis: right ASIS marker ``(n, 3)`` or ``(3,)``, m.
        lasis: left ASIS marker, the same shape, m.
        mid_psis: sacral marker or mid-point of the PSIS markers, the same shape, m.

    Raises:
        DataError: coincident ASIS, or a mid-PSIS point on the ASIS line.
    """
    r = np.atleast_2d(np.asarray(rasis, dtype=float))
    left = np.atleast_2d(np.asarray(lasis, dtype=float))
    p = np.atleast_2d(np.asarray(mid_psis, dtype=float))
    origin = 0.5 * (r + left)
    z = r - left
    nz = np.linalg.norm(z, axis=1, keepdims=True)
    back = origin - p
    x = back - np.sum(back * z, axis=1, keepdims=True) * z / np.where(nz > 0, nz, 1.0) ** 2
    nx = np.linalg.norm(x, axis=1, keepdims=True)
    bad = np.flatnonzero(~((nz[:, 0] > _MIN_SPREAD_M) & (nx[:, 0] > _MIN_SPREAD_M)))
    bad = bad[np.isfinite(origin[bad]).all(axis=1) & np.isfinite(p[bad]).all(axis=1)]
    if bad.size:
        raise DataError(
            f"pelvis frame: ASIS coincide or the sacral/PSIS point lies on the ASIS line in "
            f"frame(s) {_frames_text(bad)}"
        )
    with np.errstate(invalid="ignore", divide="ignore"):
        z = z / nz
        x = x / nx
    y = np.cross(z, x)
    return origin, np.stack([x, y, z], axis=2)


def pelvis_dimensions(
    rasis: np.ndarray, lasis: np.ndarray, mid_psis: np.ndarray
) -> tuple[float, float]:
    """``(pelvic width, pelvic depth)`` m: mean |RASIS − LASIS| and mean |mid-ASIS − mid-PSIS|.

    Args:
        rasis: right ASIS marker ``(n, 3)`` or ``(3,)``, m.
        lasis: left ASIS marker, the same shape, m.
        mid_psis: sacral marker or mid-point of the PSIS markers, the same shape, m.

    Returns:
        The means over the frames (NaN frames ignored), m.
    """
    r = np.atleast_2d(np.asarray(rasis, dtype=float))
    left = np.atleast_2d(np.asarray(lasis, dtype=float))
    p = np.atleast_2d(np.asarray(mid_psis, dtype=float))
    width = float(np.nanmean(np.linalg.norm(r - left, axis=1)))
    depth = float(np.nanmean(np.linalg.norm(0.5 * (r + left) - p, axis=1)))
    return width, depth


def hip_centre_in_pelvis(
    method: str = "harrington",
    *,
    pelvic_width: float,
    pelvic_depth: float | None = None,
    leg_length: float | None = None,
    asis_trochanter_distance: float | None = None,
    marker_radius: float = 0.0,
) -> tuple[np.ndarray, np.ndarray]:
    """Right and left hip joint centres ``(3,)`` m in the ISB pelvis frame (:func:`pelvis_frame`).

    All regressions are published in mm; inputs and outputs here are m (converted inside).
    PW = pelvic width (inter-ASIS distance), PD = pelvic depth (mid-ASIS to mid-PSIS distance),
    LL = leg length; x anterior, y superior, z lateral (+ right hip, − left hip).

    * ``"harrington"`` — Harrington M. E., Zavatsky A. B., Lawson S. E. M., Yuan Z.,
      Theologis T. N. (2007), *Prediction of the hip joint centre in adults, children, and patients
      with cerebral palsy based on magnetic resonance imaging*, J. Biomech. 40(3):595-602. Without
      leg length (the regression on PW and PD)::

          x = -0.24 PD - 9.9      y = -0.30 PW - 10.9      z = 0.33 PW + 7.3

      with ``leg_length`` (their full regression)::

          x = -0.24 PD - 9.9      y = -0.16 PW - 0.04 LL - 7.1      z = 0.28 PD + 0.16 PW + 7.9

    * ``"bell"`` — Bell A. L., Pedersen D. R., Brand R. A. (1990), *A comparison of the accuracy of
      several hip center location prediction methods*, J. Biomech. 23(6):617-621 (from Bell,
      Pedersen & Brand 1989, Hum. Mov. Sci. 8:3-16): 19 % of PW posterior, 30 % inferior and 14 %
      medial to the ASIS, i.e. from mid-ASIS::

          x = -0.19 PW      y = -0.30 PW      z = 0.36 PW

    * ``"davis"`` — Davis R. B., Õunpuu S., Tyburski D., Gage J. R. (1991), *A gait analysis data
      collection and reduction technique*, Hum. Mov. Sci. 10:575-587 (the Helen Hayes / Plug-in
      Gait hip), with θ = 28.4°, β = 18°, r = marker radius, x_dis = ASIS–trochanter distance::

          C = 0.115 LL - 15.3
          x = C cos θ sin β - (x_dis + r) cos β
          y = -C cos θ cos β - (x_dis + r) sin β
          z = PW / 2 - C sin θ

      ``asis_trochanter_distance=None`` takes Vicon Plug-in Gait's default
      ``x_dis = 0.1288 LL - 48.56`` (Plug-in Gait reference guide; not from Davis et al.).

    Args:
        method: ``"harrington"``, ``"bell"`` or ``"davis"`` (above).
        pelvic_width: PW, m (every method).
        pelvic_depth: PD, m (``"harrington"``).
        leg_length: LL, m (``"davis"``; optional for ``"harrington"``).
        asis_trochanter_distance: x_dis, m (``"davis"``; default above).
        marker_radius: r, m (``"davis"``).

    Returns:
        ``(right, left)``, ``(3,)`` each, m.

    Raises:
        DataError: unknown method, a required measure missing, or a non-positive one.
    """
    if method not in HIP_METHODS:
        raise DataError(f"unknown hip method {method!r}; valid: {', '.join(HIP_METHODS)}")

    def need(name: str, value: float | None) -> float:
        if value is None:
            raise DataError(f"hip method {method!r} needs {name}")
        v = float(value)
        if not (math.isfinite(v) and v > 0):
            raise DataError(f"hip method {method!r}: {name} must be > 0 m, got {value!r}")
        return v * 1000.0

    pw = need("pelvic_width", pelvic_width)
    if method == "harrington":
        pd_ = need("pelvic_depth", pelvic_depth)
        x = -0.24 * pd_ - 9.9
        if leg_length is None:
            y = -0.30 * pw - 10.9
            z = 0.33 * pw + 7.3
        else:
            ll = need("leg_length", leg_length)
            y = -0.16 * pw - 0.04 * ll - 7.1
            z = 0.28 * pd_ + 0.16 * pw + 7.9
    elif method == "bell":
        x, y, z = -0.19 * pw, -0.30 * pw, 0.36 * pw
    else:
        ll = need("leg_length", leg_length)
        xdis = (
            0.1288 * ll - 48.56
            if asis_trochanter_distance is None
            else need("asis_trochanter_distance", asis_trochanter_distance)
        )
        r = float(marker_radius) * 1000.0
        theta, beta = math.radians(28.4), math.radians(18.0)
        c = 0.115 * ll - 15.3
        x = c * math.cos(theta) * math.sin(beta) - (xdis + r) * math.cos(beta)
        y = -c * math.cos(theta) * math.cos(beta) - (xdis + r) * math.sin(beta)
        z = pw / 2.0 - c * math.sin(theta)
    right = np.array([x, y, z]) / 1000.0
    left = np.array([x, y, -z]) / 1000.0
    return right, left


def hip_joint_centres(
    rasis: np.ndarray,
    lasis: np.ndarray,
    mid_psis: np.ndarray,
    *,
    method: str = "harrington",
    leg_length: float | None = None,
    asis_trochanter_distance: float | None = None,
    marker_radius: float = 0.0,
) -> dict[str, np.ndarray]:
    """Hip joint centres per frame from the pelvic markers: ``{"hip_r": (n, 3), "hip_l": (n, 3)}``.

    ``mid_psis``: the sacral marker or the mid-point of the PSIS markers. Pelvic width and depth
    are the means over the frames (:func:`pelvis_dimensions`); the centres are placed by
    :func:`hip_centre_in_pelvis` in each frame's :func:`pelvis_frame`. All m.

    Args:
        rasis: right ASIS marker ``(n, 3)``, m.
        lasis: left ASIS marker ``(n, 3)``, m.
        mid_psis: ``(n, 3)``, m (above).
        method: the regression of :func:`hip_centre_in_pelvis`.
        leg_length, asis_trochanter_distance, marker_radius: m, as
            :func:`hip_centre_in_pelvis`.
    """
    pw, pd_ = pelvis_dimensions(rasis, lasis, mid_psis)
    right, left = hip_centre_in_pelvis(
        method,
        pelvic_width=pw,
        pelvic_depth=pd_,
        leg_length=leg_length,
        asis_trochanter_distance=asis_trochanter_distance,
        marker_radius=marker_radius,
    )
    origin, axes = pelvis_frame(rasis, lasis, mid_psis)
    return {
        "hip_r": origin + np.einsum("nij,j->ni", axes, right),
        "hip_l": origin + np.einsum("nij,j->ni", axes, left),
    }


def midpoint(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Mid-point of two point trajectories (knee: epicondyles; ankle: malleoli).

    Args:
        a: one trajectory, ``(n, 3)`` m (any shape that broadcasts with ``b``).
        b: the other, the same shape.
    """
    return 0.5 * (np.asarray(a, dtype=float) + np.asarray(b, dtype=float))


def chord_point(
    offset: float, joint_marker: np.ndarray, proximal_centre: np.ndarray, wand_marker: np.ndarray
) -> np.ndarray:
    """The "chord function" of Vicon Clinical Manager / Plug-in Gait: ``(n, 3)`` m.

    The point ``P`` at distance ``offset`` from the joint marker ``I``, in the plane of ``I``,
    the proximal joint centre ``J`` and the wand marker ``K``, such that the angle ``I-P-J`` is a
    right angle, on the side of the line ``IJ`` opposite to ``K``. Definition as documented for
    the NIMUE platform's ``chord()`` (http://www.nimue-platform.de/motion-analysis-functions/
    chord.html, "a re-implementation of the equal named function used in Vicon Clinical Manager"):
    knee centre = ``chord(KneeOS, KNE, HJC, THI)``, ankle centre = ``chord(AnkleOS, ANK, KJC,
    TIB)`` with ``KneeOS = (knee width + marker diameter) / 2`` (ankle likewise).

    Closed form: with ``d = |J − I|``, ``u = (J − I) / d`` and ``w`` the unit component of
    ``K − I`` perpendicular to ``u``, the right angle puts ``P`` on the circle of diameter ``IJ``
    (Thales), so ``(P − I)·u = offset² / d`` and ``P = I + (offset²/d) u − offset √(1 −
    offset²/d²) w``.

    Not checked against Vicon Nexus output; Plug-in Gait's knee alignment device, thigh/shank
    rotation offsets and tibial torsion are not implemented.

    Args:
        offset: distance |P − I|, m.
        joint_marker: ``I``, ``(n, 3)`` or ``(3,)`` m.
        proximal_centre: ``J``, the same shape, m.
        wand_marker: ``K``, the same shape, m.

    Raises:
        DataError: ``offset`` not in (0, |J − I|), or ``K`` on the line ``IJ`` in some frame.
    """
    i = np.atleast_2d(np.asarray(joint_marker, dtype=float))
    j = np.atleast_2d(np.asarray(proximal_centre, dtype=float))
    k = np.atleast_2d(np.asarray(wand_marker, dtype=float))
    ij = j - i
    d = np.linalg.norm(ij, axis=1, keepdims=True)
    if not (offset > 0 and np.all(d[np.isfinite(d)] > offset)):
        raise DataError(
            f"chord function: the offset {offset:.4g} m must be > 0 and shorter than the "
            "joint marker – proximal centre distance"
        )
    u = ij / d
    ik = k - i
    w = ik - np.sum(ik * u, axis=1, keepdims=True) * u
    nw = np.linalg.norm(w, axis=1, keepdims=True)
    bad = np.flatnonzero((nw[:, 0] < _MIN_SPREAD_M) & np.isfinite(nw[:, 0]))
    if bad.size:
        raise DataError(
            f"chord function: the wand marker is on the joint marker – proximal centre line in "
            f"frame(s) {_frames_text(bad)}"
        )
    w = w / nw
    along = offset**2 / d
    return i + along * u - offset * np.sqrt(1.0 - (along / offset) ** 2) * w


# ------------------------------------------------------------------------------ from trials
#: Joint centres :func:`joint_centres_from_trials` can compute, in computing order.
CENTRES: tuple[str, ...] = ("hip_r", "hip_l", "knee_r", "knee_l", "ankle_r", "ankle_l")


@dataclass(eq=False)
class JointCentres:
    """Joint centres of a walking trial (:func:`joint_centres_from_trials`).

    Attributes:
        time: ``(n,)`` s.
        centres: ``"hip_r"``, ``"knee_r"``, ... -> ``(n, 3)`` m, the walking file's axes.
        landmarks: landmark role -> ``(n, 3)`` m (measured or reconstructed from a cluster).
        residual_m: DataFrame ``(n, segments)``: cluster-fit RMS residual per frame and segment
            (m; NaN where a cluster had < 3 visible markers with ``gaps="nan"``).
        valid: DataFrame ``(n, centres)`` bool: every input of the centre was available.
        calibrations: segment -> :class:`SegmentCalibration`.
        hip_method: the regression used; ``pelvis``: pelvic width and depth (m) of the static
            trial.
        marker_set: the marker set's name; ``source``: the trials.
    """

    time: np.ndarray
    centres: dict[str, np.ndarray]
    landmarks: dict[str, np.ndarray]
    residual_m: pd.DataFrame
    valid: pd.DataFrame
    calibrations: dict[str, SegmentCalibration]
    hip_method: str
    pelvis: dict[str, float] = field(default_factory=dict)
    marker_set: str = ""
    source: str = ""

    def sagittal(self, *, forward: str = "X", up: str = "Y") -> dict[str, np.ndarray]:
        """Centres projected on the sagittal plane: name -> ``(n, 2)`` m (x forward, y up)."""
        axes = ("X", "Y", "Z")

        def vec(spec: str) -> np.ndarray:
            sign = -1.0 if spec.startswith("-") else 1.0
            key = spec.lstrip("+-").upper()
            if key not in axes:
                raise DataError(f"unknown axis {spec!r}; axes are X, Y, Z")
            v = np.zeros(3)
            v[axes.index(key)] = sign
            return v

        basis = np.stack([vec(forward), vec(up)], axis=1)
        return {k: v @ basis for k, v in self.centres.items()}

    def to_dataframe(self) -> pd.DataFrame:
        """``time_s`` then ``<centre>_<x|y|z>_m`` columns."""
        cols: dict[str, np.ndarray] = {"time_s": self.time}
        for name, xyz in self.centres.items():
            for a, axis in enumerate("xyz"):
                cols[f"{name}_{axis}_m"] = xyz[:, a]
        return pd.DataFrame(cols)


def joint_centres_from_trials(
    static,
    walking,
    marker_set=None,
    *,
    centres: Sequence[str] = CENTRES,
    hip_method: str | None = None,
    gaps: str = "error",
    max_residual_m: float | None = DEFAULT_MAX_RESIDUAL_M,
    model=None,
) -> JointCentres:
    """Hip, knee and ankle centres of both legs from a static and a walking marker trial.

    Args:
        static, walking: :class:`~fccf.motion.io.MarkerData` (any length unit; converted to m) or
            mappings marker name -> ``(n, 3)`` m. Same global axes.
        marker_set: a :class:`~fccf.motion.markersets.MarkerSet`, a preset name or a TOML path
            (:func:`fccf.motion.markersets.load_marker_set`); default the OpenSim example set.
        centres: which centres (subset of :data:`CENTRES`); centres that the clusters of these
            use (e.g. the hip in Plug-in Gait's thigh cluster) are computed too.
        hip_method: overrides the marker set's hip regression.
        gaps, max_residual_m: see :func:`reconstruct_landmarks`.
        model: a subject's scaled OpenSim model (``.osim`` path or
            :class:`fccf.bodies.modelik.ModelKinematics`): every centre is then calibrated from the
            model instead (:func:`model_static_centres`: the model's joint centre placed in the
            static trial by fitting each body's model markers, carried by the cluster of
            :data:`MODEL_CARRIERS`); ``hip_method`` and the marker set's knee/ankle methods are not
            used (``JointCentres.hip_method`` is ``"model"``). A role's marker whose label is not
            the model's name is paired under the marker set's ``[model_markers]`` name.

    Steps: the marker set is checked for every landmark the centres need (error naming the
    landmark and the markers it needs); the hip centres are computed in the static trial from the
    mean pelvic markers and carried as landmarks of the pelvis cluster; every landmark missing
    from the walking trial is calibrated in its segment's cluster in the static trial and
    reconstructed per frame; landmarks present in the walking trial are used as measured.

    Raises:
        DataError: as above, plus those of :func:`reconstruct_landmarks`.
    """
    from fccf.motion.markersets import MarkerSet, load_marker_set, segment_of

    ms = marker_set if isinstance(marker_set, MarkerSet) else load_marker_set(marker_set)
    unknown = [c for c in centres if c not in CENTRES]
    if unknown:
        raise DataError(f"unknown joint centre(s) {unknown}; valid: {', '.join(CENTRES)}")
    method = hip_method or ms.hip_method
    if method not in HIP_METHODS:
        raise DataError(f"unknown hip method {method!r}; valid: {', '.join(HIP_METHODS)}")
    # Centres that clusters of the requested ones use (Plug-in Gait: thigh = THI, KNE, hip).
    needed = set(centres)
    grown = True
    while grown:
        grown = False
        for c in sorted(needed):
            if c.startswith("hip"):
                continue
            seg = ("thigh_" if c.startswith("knee") else "shank_") + c[-1]
            uses = [n for n in ms.clusters.get(seg, ()) if n in CENTRES]
            if c.startswith("knee") and ms.knee_method == "chord":
                uses.append(f"hip_{c[-1]}")
            if c.startswith("ankle") and ms.ankle_method == "chord":
                uses.append(f"knee_{c[-1]}")
            for name in uses:
                if name not in needed:
                    needed.add(name)
                    grown = True
    work = [c for c in CENTRES if c in needed]
    if model is None:
        ms.require(work, hip_method=method)
    else:
        work = [c for c in CENTRES if c in centres]

    def as_metres(data, what: str) -> tuple[dict[str, np.ndarray], np.ndarray | None, str]:
        if hasattr(data, "to_metres"):
            d = data.to_metres()
            return (
                {k: np.asarray(v, dtype=float) for k, v in d.positions.items()},
                np.asarray(d.time, dtype=float),
                d.source or what,
            )
        return {k: np.asarray(v, dtype=float) for k, v in data.items()}, None, what

    st, _, st_src = as_metres(static, "static trial")
    wk, time, wk_src = as_metres(walking, "walking trial")
    n = next(iter(wk.values())).shape[0] if wk else 0
    if time is None:
        time = np.arange(n, dtype=float)

    def label(role: str) -> str:
        return ms.markers[role]

    # Walking-frame and static positions of virtual points (centres) usable in clusters.
    virtual_static: dict[str, np.ndarray] = {}
    virtual_walk: dict[str, np.ndarray] = {}
    landmarks: dict[str, np.ndarray] = {}
    residuals: dict[str, np.ndarray] = {}
    calibrations: dict[str, SegmentCalibration] = {}
    out: dict[str, np.ndarray] = {}
    valid: dict[str, np.ndarray] = {}
    pelvis_info: dict[str, float] = {}

    def fit_segment(segment: str, wanted: Mapping[str, str | np.ndarray]) -> dict[str, np.ndarray]:
        """Calibrate ``segment`` on the static trial with ``wanted`` (role -> marker label or
        static global point) and reconstruct them in the walking trial."""
        cluster = ms.clusters[segment]
        names = [v for v in wanted.values() if isinstance(v, str)]
        pts = {k: v for k, v in wanted.items() if not isinstance(v, str)}
        cal = calibrate_segment(
            segment, cluster, {**st, **virtual_static}, landmarks=names, points=pts, source=st_src
        )
        calibrations[segment] = cal
        rec, fit = reconstruct_landmarks(
            cal, {**wk, **virtual_walk}, gaps=gaps, max_residual_m=max_residual_m, source=wk_src
        )
        residuals[segment] = fit.residual_m
        return {
            role: rec[v] if isinstance(v, str) else rec[role] for role, v in wanted.items()
        }

    def landmarks_of(roles: Sequence[str]) -> list[np.ndarray]:
        """Walking trajectories of landmark roles of one segment: measured when the walking
        trial has the marker, else reconstructed from the segment's cluster."""
        todo = {r: label(r) for r in roles if r not in landmarks and label(r) not in wk}
        for r in roles:
            if r not in landmarks and label(r) in wk:
                landmarks[r] = wk[label(r)]
        if todo:
            landmarks.update(fit_segment(segment_of(next(iter(todo))), todo))
        return [landmarks[r] for r in roles]

    hips = [c for c in work if c.startswith("hip")]
    if model is not None:
        from fccf.bodies.modelik import ModelKinematics

        mk = model if isinstance(model, ModelKinematics) else ModelKinematics.from_osim(model)
        # a role's marker under the model's name ([model_markers]) where its label is not one
        # (the model's markers pair by name, as in the IK)
        placed = model_static_centres(ms.under_model_names(st, mk.markers), mk, work,
                                      source=st_src)
        for name in work:
            seg = MODEL_CARRIERS[name.split("_")[0]] + ("" if name.startswith("hip") else
                                                        f"_{name[-1]}")
            if seg not in ms.clusters:
                raise DataError(f"marker set {ms.name!r} has no cluster {seg!r} to carry the "
                                f"{name} centre calibrated from the model")
            out[name] = fit_segment(seg, {name: placed[name].point})[name]
            valid[name] = np.isfinite(out[name]).all(axis=1)
        return JointCentres(
            time=time, centres={c: out[c] for c in centres}, landmarks=landmarks,
            residual_m=pd.DataFrame(residuals), valid=pd.DataFrame({c: valid[c] for c in centres}),
            calibrations=calibrations, hip_method="model", pelvis={}, marker_set=ms.name,
            source=f"static: {st_src}; walking: {wk_src}; centres from {placed[work[0]].source}",
        )
    if hips:
        rasis_s = _static_mean(st, label("asis_r"), segment="pelvis", source=st_src)
        lasis_s = _static_mean(st, label("asis_l"), segment="pelvis", source=st_src)
        if "sacrum" in ms.markers:
            psis_s = _static_mean(st, label("sacrum"), segment="pelvis", source=st_src)
        else:
            psis_s = midpoint(
                _static_mean(st, label("psis_r"), segment="pelvis", source=st_src),
                _static_mean(st, label("psis_l"), segment="pelvis", source=st_src),
            )
        pw, pdp = pelvis_dimensions(rasis_s, lasis_s, psis_s)
        pelvis_info = {"pelvic_width_m": pw, "pelvic_depth_m": pdp}
        hjc = hip_joint_centres(
            rasis_s,
            lasis_s,
            psis_s,
            method=method,
            leg_length=ms.subject.get("leg_length_m"),
            asis_trochanter_distance=ms.subject.get("asis_trochanter_distance_m"),
            marker_radius=0.5 * ms.subject.get("marker_diameter_m", 0.0),
        )
        rec = fit_segment("pelvis", {k: v[0] for k, v in hjc.items()})
        for k in ("hip_r", "hip_l"):
            virtual_static[k] = hjc[k][0]
            virtual_walk[k] = rec[k]
        for h in hips:
            out[h] = rec[h]
    for side in ("r", "l"):
        for joint, pair in (("knee", "epicondyle"), ("ankle", "malleolus")):
            name = f"{joint}_{side}"
            if name not in work:
                continue
            chord = (ms.knee_method if joint == "knee" else ms.ankle_method) == "chord"
            if chord:
                wand = f"{'thigh' if joint == 'knee' else 'tibia'}_wand_{side}"
                roles = (f"{pair}_lat_{side}", wand)
                prox = f"{'hip' if joint == 'knee' else 'knee'}_{side}"
                offset = 0.5 * (
                    ms.subject[f"{joint}_width_m"] + ms.subject.get("marker_diameter_m", 0.0)
                )
                (lat,) = landmarks_of(roles[:1])
                (wand_xyz,) = landmarks_of(roles[1:])
                out[name] = chord_point(offset, lat, virtual_walk[prox], wand_xyz)
                if all(label(r) in st for r in roles) and prox in virtual_static:
                    lat_s, wand_s = (
                        _static_mean(st, label(r), segment=name, source=st_src) for r in roles
                    )
                    virtual_static[name] = chord_point(
                        offset, lat_s, virtual_static[prox], wand_s
                    )[0]
            else:
                roles = (f"{pair}_lat_{side}", f"{pair}_med_{side}")
                lat, med = landmarks_of(roles)
                out[name] = midpoint(lat, med)
                if all(label(r) in st for r in roles):
                    virtual_static[name] = midpoint(
                        *(_static_mean(st, label(r), segment=name, source=st_src) for r in roles)
                    )
            virtual_walk[name] = out[name]
    for name, xyz in out.items():
        valid[name] = np.isfinite(xyz).all(axis=1)
    return JointCentres(
        time=time,
        centres={c: out[c] for c in centres},
        landmarks=landmarks,
        residual_m=pd.DataFrame(residuals),
        valid=pd.DataFrame({c: valid[c] for c in centres}),
        calibrations=calibrations,
        hip_method=method,
        pelvis=pelvis_info,
        marker_set=ms.name,
        source=f"static: {st_src}; walking: {wk_src}",
    )


# ------------------------------------------------------------------------- model calibration
#: Cluster (marker-set segment, ``_r``/``_l`` added for the legs) that carries each joint centre
#: calibrated from a scaled model: the hip in the pelvis, the knee and the ankle in the shank —
#: the bodies in which OpenSim's gait models fix them (the knee's CustomJoint moves the tibia
#: origin relative to the femur, so only the tibia carries it rigidly).
MODEL_CARRIERS: dict[str, str] = {"hip": "pelvis", "knee": "shank", "ankle": "shank"}

#: Model body of each marker-set segment (OpenSim's gait2392 / gait10dof18musc names).
MODEL_BODIES: dict[str, str] = {"pelvis": "pelvis", "thigh": "femur", "shank": "tibia",
                                "foot": "calcn"}


@dataclass(frozen=True)
class ModelCentre:
    """A joint centre placed in the static trial from a scaled model (:func:`model_static_centres`).

    ``point (3,)`` m in the static trial's axes; ``body`` the model body it was placed with;
    ``markers`` that body's model markers fitted; ``residual_m`` the RMS fit residual; ``source``
    the model file."""

    name: str
    point: np.ndarray
    body: str
    markers: tuple[str, ...]
    residual_m: float
    source: str


def model_static_centres(
    static: Mapping[str, np.ndarray],
    model,
    centres: Sequence[str] = CENTRES,
    *,
    source: str = "static trial",
) -> dict[str, ModelCentre]:
    """Joint centres of a scaled OpenSim model placed in a static trial (model-based calibration).

    For each centre (``hip_r`` … ``ankle_l``), the body that will carry it (:data:`MODEL_CARRIERS`
    mapped by :data:`MODEL_BODIES`: pelvis, tibia) is posed in the static trial by the
    least-squares rigid fit (:func:`fit_rigid_cluster`, Söderkvist & Wedin 1993) of its model
    markers (the ``MarkerSet`` locations in the body frame, e.g. ``R.ASIS, L.ASIS, V.Sacral`` on
    the pelvis; the shank cluster and the malleoli on the tibia) to their mean static positions;
    the joint's centre in that body (the parent or child frame origin of the joint of the same
    name, :meth:`fccf.bodies.modelik.ModelKinematics.joint_centre_point`) is then mapped to the
    static trial. This is the anatomical calibration of Cappozzo A., Catani F., Della Croce U.,
    Leardini A. (1995), *Position and orientation in space of bones during movement: anatomical
    frame definition and determination*, Clin. Biomech. 10(4):171-178 (CAST), with the landmark
    positions taken from the subject's scaled model instead of palpation or a regression: the
    walking trial then reconstructs each centre with its cluster (:func:`reconstruct_landmarks`).

    The model's markers pair with the static trial's by name (as OpenSim's): a marker of a body
    placed missing from the trial next to a label of nearly its name (``R.AnkleLat`` for
    ``R.Ankle.Lat``, case aside), or fewer than half of those bodies' markers found, is a
    warning naming them (as the model's IK, :func:`fccf.bodies.modelik.inverse_kinematics`).

    Args:
        static: marker name -> ``(n, 3)`` or ``(3,)`` m (same axes as the model's ground: OpenSim's
            X forward, Y up, Z right).
        model: ``.osim`` path or :class:`fccf.bodies.modelik.ModelKinematics`.
        centres: which centres.
        source: name of the static trial in error messages.

    Raises:
        DataError: a body with fewer than 3 of its model markers in the static trial, a joint the
            model does not have (named).
    """
    from fccf.bodies.modelik import ModelKinematics, _warn_unpaired

    mk = model if isinstance(model, ModelKinematics) else ModelKinematics.from_osim(model)
    out: dict[str, ModelCentre] = {}
    poses: dict[str, tuple[RigidFit, tuple[str, ...]]] = {}
    carriers = {name: MODEL_BODIES[MODEL_CARRIERS[name.split("_")[0]]]
                + ("" if name.startswith("hip") else f"_{name.split('_')[-1]}")
                for name in centres}
    bodies = list(dict.fromkeys(carriers.values()))
    # (paired by name: a trial in another labelling convention had been calibrated from the
    # markers that happen to match, or failed on a body with < 3, without naming the labels)
    _warn_unpaired(list(mk.markers), [m for m, mm in mk.markers.items() if mm.body in bodies],
                   list(static), model=mk.source, source=source, by="the model calibration",
                   which=f" on the bodies it places ({', '.join(bodies)})")
    for name in centres:
        joint, side = name.split("_")
        body = carriers[name]
        if name not in mk._joints:
            raise DataError(f"{mk.source}: no joint {name!r} to place the {name} centre")
        j = mk._joints[name]
        if j.parent.body == body:
            loc = np.asarray(j.parent.translation, float)
        elif j.child.body == body:
            loc = np.asarray(j.child.translation, float)
        else:
            raise DataError(f"{mk.source}: joint {name!r} does not connect body {body!r}")
        if body not in poses:
            names = tuple(m for m, mm in mk.markers.items() if mm.body == body and m in static)
            if len(names) < 3:
                raise DataError(
                    f"{source}: body {body!r} of {mk.source} needs >= 3 of its model markers in "
                    f"the static trial to be placed; found {list(names)} of "
                    f"{[m for m, mm in mk.markers.items() if mm.body == body]}")
            ref = np.stack([np.asarray(mk.markers[m].location, float) for m in names])
            meas = np.stack([_static_mean(static, m, segment=body, source=source)
                             for m in names])[None]
            poses[body] = (fit_rigid_cluster(ref, meas, segment=body, marker_names=names), names)
        fit, names = poses[body]
        out[name] = ModelCentre(name=name, point=fit.transform(loc)[0], body=body, markers=names,
                                residual_m=float(fit.residual_m[0]), source=mk.source)
    return out


# ------------------------------------------------------------------------------- consistency
#: Segment on the distal side of each joint, whose cluster carries the centre a second time.
_DISTAL_SEGMENT = {"hip": "thigh", "knee": "shank", "ankle": "foot"}

#: Default largest median distance between a joint centre and the same centre carried by the
#: distal segment's cluster (m). subject01: 9-15 mm median (max 30 mm); each swap of two labels
#: of a 3-marker thigh or shank cluster in its static trial that the residual check lets
#: through moves a centre of that cluster by 62 mm or more (``docs/jointcentres.md``).
DEFAULT_MAX_CENTRE_GAP_M = 0.040


def centre_gaps(
    static,
    walking,
    marker_set=None,
    *,
    joint_centres: JointCentres,
    static_centres: Mapping[str, np.ndarray],
) -> pd.DataFrame:
    """Distance per frame between each joint centre and the same centre carried by the cluster of
    the segment on its other side: a check of the static calibration that the fit residual
    cannot make.

    A joint centre is placed from one segment: the hip from the pelvis (regression), the knee from
    the thigh cluster (epicondyles), the ankle from the shank cluster (malleoli). Its static
    position (``static_centres``, e.g. the mean of :func:`joint_centres_from_trials` run on the
    static trial alone) is also calibrated in the technical frame of the distal segment (thigh,
    shank, foot) and reconstructed with that cluster's fit in the walking trial
    (:func:`calibrate_segment`, :func:`reconstruct_landmarks`). Both are the same anatomical point,
    so they differ by skin movement and the joint's departure from a fixed centre (subject01:
    9-15 mm median). Two swapped labels in a static cluster put one of them far away, even when
    the cluster still fits well: three markers are planar, and the relabelled triangle is a
    rotation of the true one.

    Args:
        static, walking: :class:`~fccf.motion.io.MarkerData` or mappings name -> ``(n, 3)`` m.
        marker_set: as :func:`joint_centres_from_trials`.
        joint_centres: the walking trial's centres (:func:`joint_centres_from_trials`).
        static_centres: centre name -> ``(3,)`` m, its position in the static trial.

    Returns:
        DataFrame ``(n_frames, centres)`` in m, one column per centre of ``joint_centres`` whose
        distal segment has a cluster of markers present in both trials (others are left out);
        NaN where that cluster has < 3 visible markers.
    """
    from fccf.motion.markersets import MarkerSet, load_marker_set

    ms = marker_set if isinstance(marker_set, MarkerSet) else load_marker_set(marker_set)

    def metres(data) -> dict[str, np.ndarray]:
        d = data.to_metres().positions if hasattr(data, "to_metres") else data
        return {k: np.asarray(v, dtype=float) for k, v in d.items()}

    st, wk = metres(static), metres(walking)
    out: dict[str, np.ndarray] = {}
    for name, xyz in joint_centres.centres.items():
        joint, side = name.split("_")
        segment = f"{_DISTAL_SEGMENT[joint]}_{side}"
        cluster = ms.clusters.get(segment, ())
        if (len(cluster) < 3 or name not in static_centres
                or not all(m in st and m in wk for m in cluster)):
            continue
        cal = calibrate_segment(segment, cluster, st,
                                points={name: np.asarray(static_centres[name], dtype=float)})
        rec, _ = reconstruct_landmarks(cal, wk, gaps="nan", max_residual_m=None)
        out[name] = np.linalg.norm(rec[name] - xyz, axis=1)
    return pd.DataFrame(out)


def check_centre_gaps(
    gaps: pd.DataFrame,
    max_gap_m: float = DEFAULT_MAX_CENTRE_GAP_M,
    *,
    source: str = "walking trial",
) -> None:
    """Raise when a centre's median :func:`centre_gaps` exceeds ``max_gap_m``.

    Args:
        gaps: :func:`centre_gaps`: one column per centre, ``(n_frames,)`` distances, m.
        max_gap_m: the largest median gap accepted, m.
        source: name of the walking trial in error messages.

    Raises:
        DataError: naming the centre, its median and the two clusters (labels swapped or a marker
            moved between the static and walking trials in one of them).
    """
    for name in gaps.columns:
        med = float(np.nanmedian(gaps[name].to_numpy())) if gaps[name].notna().any() else math.nan
        if med > max_gap_m:
            joint, side = name.split("_")
            proximal = {"hip": "pelvis", "knee": f"thigh_{side}", "ankle": f"shank_{side}"}[joint]
            raise DataError(
                f"{source}: the {name} centre placed from {proximal} and from "
                f"{_DISTAL_SEGMENT[joint]}_{side} are {med * 1e3:.0f} mm apart (median; limit "
                f"{max_gap_m * 1e3:.0f} mm): labels swapped or a marker moved in the static "
                f"trial of one of these clusters"
            )
