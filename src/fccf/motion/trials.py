"""Gait trials: the shipped Winter (2009) walking trial and user ``.trc`` + GRF ``.mot`` trials.

A :class:`GaitTrial` is sagittal and SI, frames first (``docs/conventions.md``):

* ``time: (n,)`` s; ``markers[name]: (n, 2)`` m (x forward, y up);
* ``grf: (n, 2)`` N, force of the ground on the foot; ``cop: (n, 2)`` m, centre of pressure;
  ``free_moment: (n,)`` N·m, counter-clockwise positive seen from the right;
* in swing (no contact) ``grf`` and ``free_moment`` are 0 and ``cop`` is **NaN** (there is no
  centre of pressure; use :attr:`GaitTrial.contact` to mask);
* ``events``: :class:`fccf.motion.signal.GaitEvents` with **0-based** frame indices.

Winter's trial (:func:`load_winter_trial`) comes from D. A. Winter, *Biomechanics and Motor
Control of Human Movement*, 4th ed., Wiley, 2009, Appendix A, Tables A.1 (raw markers, converted
cm -> m) and A.5 (force plate); the files and conversions are described in
``fccf/data/winter2009/SOURCES.md``. Its tabulated kinematics (Tables A.2–A.4) are available as an
independent reference through :func:`winter_reference_kinematics`.
"""

from __future__ import annotations

import dataclasses
import json
import logging
import os
import warnings
from collections.abc import Mapping
from dataclasses import dataclass
from importlib import resources

import numpy as np
import pandas as pd

from fccf.exceptions import DataError
from fccf.motion.io import ForcePlateData, MarkerData, _axis_vector, read_grf_mot, read_trc
from fccf.motion.signal import (
    GAP_FILL_METHODS,
    GaitEvents,
    detect_gait_events,
    fill_gaps,
    lowpass,
    resample,
)

__all__ = [
    "GaitTrial",
    "WinterReference",
    "WINTER_MARKERS",
    "load_winter_trial",
    "winter_rate_hz",
    "winter_reference_kinematics",
    "load_trial",
]

logger = logging.getLogger(__name__)

#: Markers of Winter's trial, in table order.
WINTER_MARKERS: tuple[str, ...] = (
    "rib",
    "hip",
    "knee",
    "fibula",
    "ankle",
    "heel",
    "met5",
    "toe",
)

_WINTER_DIR = ("data", "winter2009")


@dataclass(frozen=True, eq=False)
class GaitTrial:
    """One sagittal gait trial in SI units (module docstring for shapes and swing values).

    Attributes:
        name: trial name.
        rate_hz: marker sampling rate, Hz.
        time: ``(n,)`` s.
        markers: marker name -> ``(n, 2)`` m.
        grf: ``(n, 2)`` N, force of the ground on the foot (0 in swing).
        cop: ``(n, 2)`` m, centre of pressure (NaN in swing).
        free_moment: ``(n,)`` N·m (0 in swing).
        body_mass_kg: body mass, kg (``None`` if unknown).
        events: heel strikes / toe-offs of the foot on the plate, 0-based frames.
        side: ``"right"`` or ``"left"``: the foot the GRF acts on.
        source: where the data came from (citation or file names).
        notices: what loading decided about the data, ``{"kind", "message"}`` each (kind
            ``"gap_fill"``: a marker gap filled, naming the marker, the coordinates, the frames
            and the method); the gait pipeline passes them on (``settings["trial_notices"]``).
    """

    name: str
    rate_hz: float
    time: np.ndarray
    markers: dict[str, np.ndarray]
    grf: np.ndarray
    cop: np.ndarray
    free_moment: np.ndarray
    body_mass_kg: float | None
    events: GaitEvents
    side: str = "right"
    source: str = ""
    notices: tuple[dict[str, str], ...] = ()

    @property
    def n_frames(self) -> int:
        """Number of frames."""
        return int(self.time.shape[0])

    @property
    def contact(self) -> np.ndarray:
        """``(n,)`` bool: the foot is on the plate (the CoP is defined)."""
        return np.isfinite(self.cop).all(axis=1)

    def marker(self, name: str) -> np.ndarray:
        """``(n, 2)`` m trajectory of one marker; DataError naming it if absent."""
        try:
            return self.markers[name]
        except KeyError:
            raise DataError(
                f"trial {self.name!r}: no marker {name!r}; available: {', '.join(self.markers)}"
            ) from None


@dataclass(frozen=True, eq=False)
class WinterReference:
    """Winter's tabulated kinematics of the Appendix A trial, SI, index = 0-based frame.

    Attributes:
        markers: Table A.2(a–c), filtered markers rib, hip, knee, fibula, ankle, heel:
            ``<m>_x_m, <m>_vx_m_s, <m>_ax_m_s2, <m>_y_m, <m>_vy_m_s, <m>_ay_m_s2``.
        segments: Table A.3 for foot, leg, thigh, halfHAT: ``<s>_theta_rad`` (absolute angle, CCW
            from +x, of the segment line drawn from its distal to its proximal end — e.g. ankle ->
            knee for the leg; *not* the package's ``u`` axis, which points proximal -> distal),
            ``<s>_omega_rad_s``, ``<s>_alpha_rad_s2``, ``<s>_com_{x,vx,ax,y,vy,ay}`` (m, m/s, m/s²).
        joints: Table A.4 for ankle, knee, hip: ``<j>_theta_rad`` (+ = dorsiflexion / flexion /
            flexion, Winter's definitions), ``<j>_omega_rad_s``, ``<j>_alpha_rad_s2``.

    Every table has a ``time`` column (s, Winter's printed times).
    """

    markers: pd.DataFrame
    segments: pd.DataFrame
    joints: pd.DataFrame


def _read_package_csv(name: str) -> pd.DataFrame:
    resource = resources.files("fccf").joinpath(*_WINTER_DIR, name)
    try:
        with resource.open("r", encoding="utf-8") as handle:
            return pd.read_csv(handle)
    except FileNotFoundError:
        raise DataError(f"package data file fccf/{'/'.join(_WINTER_DIR)}/{name} missing") from None


def _winter_metadata() -> dict:
    resource = resources.files("fccf").joinpath(*_WINTER_DIR, "metadata.json")
    try:
        return json.loads(resource.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise DataError(
            f"package data file fccf/{'/'.join(_WINTER_DIR)}/metadata.json missing"
        ) from None


def winter_rate_hz() -> float:
    """The sampling rate of Winter's (2009) trial, Hz (69.9), from its metadata alone (no table
    is read): what a cut-off is checked against before the trial is loaded."""
    return float(_winter_metadata()["rate_hz"])


def load_winter_trial() -> GaitTrial:
    """Winter's (2009) Appendix A walking trial, right side: 106 frames at 69.9 Hz.

    * ``markers``: the raw (unfiltered) coordinates of Table A.1 in m (rib, hip, knee, fibula,
      ankle, heel, met5, toe), e.g. rib x at the first frame 0.4698 m.
    * ``grf``: Table A.5 force of the ground on the foot (N); ``cop``: ``(x_plate, 0)`` m with
      ``x_plate`` Table A.5's absolute centre of pressure and y = 0 (floor level); frames with no
      force (the printed zeros, foot off the plate) have ``grf = 0`` and ``cop = NaN``.
    * ``free_moment``: zeros (not given by Winter).
    * ``time``: Winter's printed times, 0 to 1.501 s (rounded to 1 ms; use ``rate_hz`` for
      derivatives).
    * ``events``: toe-off right at Winter's frames 1 and 70 and heel contact right at frames 28
      and 97 (1-based, as printed), stored 0-based: ``toe_off_frames = [0, 69]``,
      ``heel_strike_frames = [27, 96]``. Only the first heel contact is on the force plate.
    * ``body_mass_kg`` 56.7.
    """
    meta = _winter_metadata()
    raw = _read_package_csv("markers_raw_m.csv")
    plate = _read_package_csv("force_plate.csv")
    if len(raw) != meta["n_frames"] or len(plate) != meta["n_frames"]:
        raise DataError("Winter trial package data: tables do not have the stated 106 frames")
    time = raw["time_s"].to_numpy(dtype=float)
    markers = {m: raw[[f"{m}_x_m", f"{m}_y_m"]].to_numpy(dtype=float) for m in WINTER_MARKERS}
    grf = plate[["foot_ground_rx_N", "foot_ground_ry_N"]].to_numpy(dtype=float)
    contact = np.any(grf != 0.0, axis=1)
    cop = np.full((len(plate), 2), np.nan)
    cop[contact, 0] = plate["foot_ground_cop_x_m"].to_numpy(dtype=float)[contact]
    cop[contact, 1] = 0.0
    ev = meta["events_winter_frames_1_based"]
    toe_off = np.asarray(ev["toe_off_right"], dtype=int) - 1
    heel = np.asarray(ev["heel_contact_right"], dtype=int) - 1
    # The event column of the tables must agree with the metadata.
    flagged = raw["event"].fillna("")
    if sorted(np.flatnonzero(flagged == "TOR")) != sorted(toe_off) or sorted(
        np.flatnonzero(flagged == "HCR")
    ) != sorted(heel):
        raise DataError("Winter trial package data: event column and metadata.json disagree")
    events = GaitEvents(
        heel_strike_frames=heel,
        toe_off_frames=toe_off,
        heel_strike_times=time[heel],
        toe_off_times=time[toe_off],
        threshold_n=None,
    )
    return GaitTrial(
        name=meta["name"],
        rate_hz=float(meta["rate_hz"]),
        time=time,
        markers=markers,
        grf=grf,
        cop=cop,
        free_moment=np.zeros(len(plate)),
        body_mass_kg=float(meta["body_mass_kg"]),
        events=events,
        side=meta["side"],
        source=meta["citation"] + " (raw markers Table A.1, cm converted to m; force plate A.5)",
    )


def _si_table(table: pd.DataFrame) -> pd.DataFrame:
    """Drop event/frame, rename time, convert ``*_theta_deg`` to ``*_theta_rad``."""
    out = table.drop(columns=[c for c in ("event", "frame") if c in table.columns])
    out = out.rename(columns={"time_s": "time"})
    for column in [c for c in out.columns if c.endswith("_theta_deg")]:
        out[column] = np.deg2rad(out[column].to_numpy(dtype=float))
        out = out.rename(columns={column: column[: -len("_deg")] + "_rad"})
    out.index = pd.RangeIndex(len(out), name="frame")
    return out


def winter_reference_kinematics() -> WinterReference:
    """Winter's tabulated kinematics (Tables A.2–A.4) in SI, for use as an independent reference.

    See :class:`WinterReference` for the columns. Angles are converted from Winter's degrees to rad;
    the rest is SI as printed. Index: 0-based frame (Winter's frame ``k`` is row ``k - 1``).
    """
    return WinterReference(
        markers=_si_table(_read_package_csv("markers_filtered.csv")),
        segments=_si_table(_read_package_csv("segment_kinematics.csv")),
        joints=_si_table(_read_package_csv("joint_kinematics.csv")),
    )


def _frame_ranges(frames: np.ndarray) -> str:
    """0-based frame indices as ranges: ``[3, 4, 5, 9]`` -> ``"3-5, 9"``."""
    idx = np.asarray(frames, int)
    if idx.size == 0:
        return ""
    breaks = np.flatnonzero(np.diff(idx) != 1)
    starts = np.concatenate([[idx[0]], idx[breaks + 1]])
    ends = np.concatenate([idx[breaks], [idx[-1]]])
    return ", ".join(f"{a}" if a == b else f"{a}-{b}" for a, b in zip(starts, ends, strict=True))


def _gap_notices(record: list[dict[str, object]], data: MarkerData, labels: Mapping[str, str], *,
                 max_gap_frames: int, forward: str = "X", up: str = "Y"
                 ) -> tuple[dict[str, str], ...]:
    """One ``gap_fill`` notice per marker and fill method of :func:`fill_gaps`' ``record``:
    the marker (and its file label), the file coordinates missing that the sagittal
    coordinates filled are made of (``forward``, ``up``: :meth:`MarkerData.sagittal`'s axes),
    the 0-based frames with their times, the sagittal coordinates filled and how."""
    made_of = [np.flatnonzero(_axis_vector(a, data.axes, source=data.source or "marker data"))
               for a in (forward, up)]  # the file axes of sagittal forward, up
    grouped: dict[tuple[str, str], tuple[set[int], set[int]]] = {}
    for entry in record:
        cols, frames = grouped.setdefault((str(entry["label"]), str(entry["method"])),
                                          (set(), set()))
        cols.add(int(entry["column"]))
        for a, b in entry["frames"]:
            frames.update(range(int(a), int(b) + 1))
    out = []
    for (name, method), (cols, frames) in grouped.items():
        idx = np.array(sorted(frames), dtype=int)
        label = labels.get(name, name)
        raw = np.asarray(data.positions[label], dtype=float)[idx].reshape(idx.size, -1)
        used = {int(j) for c in cols if c < 2 for j in made_of[c]}
        missing = [ax for j, ax in enumerate(data.axes)
                   if j in used and not np.isfinite(raw[:, j]).all()]
        t = np.asarray(data.time, dtype=float)[idx]
        when = f"t = {t[0]:.4g} s" if idx.size == 1 else f"t = {t[0]:.4g}–{t[-1]:.4g} s"
        plural = "s" if idx.size > 1 else ""
        sag = " and ".join(("forward", "up")[c] if c < 2 else str(c) for c in sorted(cols))
        out.append({"kind": "gap_fill", "message": (
            f"marker {name!r}" + (f" (file label {label!r})" if label != name else "")
            + f": file coordinate{'s' if len(missing) > 1 else ''} "
            f"{', '.join(missing) or '?'} missing at frame{plural} "
            f"{_frame_ranges(idx)} (0-based, {when}) of {data.source or 'the marker file'}; "
            f"its sagittal {sag} coordinate{'s' if len(cols) > 1 else ''} filled there by "
            f"{GAP_FILL_METHODS[method]} "
            f"(fccf.motion.signal.fill_gaps; gaps up to max_gap_frames={max_gap_frames} frames "
            "are filled, longer ones refused)")})
    return tuple(out)


def _finite_plate(plate: ForcePlateData, path: object, *, up: str,
                  threshold_n: float) -> ForcePlateData:
    """The gap policy of force-plate channels (before any resampling or event detection).

    * a non-finite (NaN, inf) **force** value anywhere is an error: a missing force cannot be told
      from swing, and reading it as swing would invent toe-offs and heel strikes;
    * a non-finite **centre of pressure or free torque** is an error in contact frames (vertical
      force >= ``threshold_n``) and is set to 0 in swing frames, where neither is used.

    Raises:
        DataError: naming the file, the plate's column and the frames (0-based data rows) with
            their times.
    """
    def where(col: str, bad: np.ndarray) -> str:
        frames = np.flatnonzero(bad)
        t = plate.time[frames]
        return (f"{path}: column {plate.plate}{col} is not finite (NaN or inf) at frames "
                f"{_frame_ranges(frames)} (0-based data rows, t = {t[0]:.4g}–{t[-1]:.4g} s)")

    axes = [a.lower() for a in plate.axes]
    bad_f = ~np.isfinite(plate.force)
    for j in np.flatnonzero(bad_f.any(axis=0)):
        raise DataError(f"{where(f'ground_force_v{axes[j]}', bad_f[:, j])}: a force plate gap "
                        "is not filled (it would read as swing and give false gait events); "
                        "fill or trim it in the file")
    e_up = _axis_vector(up, plate.axes, source=str(path))
    contact = plate.force @ e_up >= threshold_n
    cop, torque = plate.cop, plate.torque
    for name, values in (("ground_force_p", cop), ("ground_torque_", torque)):
        bad = ~np.isfinite(values)
        for j in np.flatnonzero((bad & contact[:, None]).any(axis=0)):
            raise DataError(f"{where(f'{name}{axes[j]}', bad[:, j] & contact)}, while the foot "
                            f"is on the plate (vertical force >= {threshold_n:g} N); fill or "
                            "trim the gap in the file")
    if not (np.isfinite(cop).all() and np.isfinite(torque).all()):
        plate = dataclasses.replace(plate, cop=np.where(np.isfinite(cop), cop, 0.0),
                                    torque=np.where(np.isfinite(torque), torque, 0.0))
    return plate


def load_trial(
    *,
    markers_path: str | os.PathLike[str],
    grf_path: str | os.PathLike[str],
    plate: int | str = 0,
    marker_names: Mapping[str, str] | None = None,
    body_mass_kg: float | None = None,
    side: str = "right",
    forward: str = "X",
    up: str = "Y",
    units: str | None = None,
    max_gap_frames: int = 10,
    cutoff_hz: float | None = None,
    contact_threshold_n: float = 20.0,
    name: str | None = None,
) -> GaitTrial:
    """Load a user trial from an OpenSim ``.trc`` marker file and a GRF ``.mot`` file.

    Steps: :func:`fccf.motion.io.read_trc` (unit check; ``units`` overrides the header); sagittal
    projection ``(forward, up)`` in m; short gaps filled (:func:`fccf.motion.signal.fill_gaps`,
    longer ones raise; each fill is a ``gap_fill`` notice in :attr:`GaitTrial.notices` naming the
    marker, the file coordinates, the 0-based frames and the method, also logged); optional
    zero-lag low-pass of the markers at ``cutoff_hz``; one plate read with
    :func:`fccf.motion.io.read_grf_mot`; if its times differ from the marker times it is
    resampled to them (linear interpolation, :func:`fccf.motion.signal.resample`) and a
    ``UserWarning`` with the message is issued (also logged); frames whose vertical force is below
    ``contact_threshold_n`` are swing: force and free moment set to 0, CoP to NaN; events detected
    from the vertical force (:func:`fccf.motion.signal.detect_gait_events` with the same
    threshold).

    Args:
        markers_path: ``.trc`` file.
        grf_path: OpenSim GRF ``.mot`` file.
        plate: plate index or column prefix (:func:`fccf.motion.io.read_grf_mot`); in the OpenSim
            Gait10dof18musc trial plate 0 is under the right foot.
        marker_names: optional mapping trial name -> file marker label (``{"heel": "R.Heel"}``);
            selects and renames (only the markers named are kept). Default: all markers under
            their file labels. For the gait pipeline's roles with defaults for the roles not
            named, pass :func:`fccf.gait.pipeline.role_marker_names` of a partial mapping.
        body_mass_kg: body mass, kg, if known.
        side: foot the plate's load acts on.
        forward, up: file axes of progression and vertical (OpenSim: ``"X"``, ``"Y"``).
        units: marker unit override (``"mm"``, ``"m"``, ``"auto"``).
        max_gap_frames: longest marker gap filled.
        cutoff_hz: low-pass cut-off for markers (``None``: no filtering). Padded as
            :func:`fccf.gait.pipeline.gait_inverse_dynamics` pads (point reflection over half the
            record, as OpenSim); the first and last :func:`fccf.motion.signal.filter_edge_frames`
            frames still depend on the padding, and a trial filtered here is not flagged by the
            gait pipeline (let ``gait_inverse_dynamics(cutoff_hz=...)`` filter to get the flags).
        contact_threshold_n: vertical force below which the foot is in swing, N.
        name: trial name (default: the marker file's stem).

    Force-plate gaps: a non-finite force value is an error (naming the column and frames); a
    non-finite centre of pressure or free torque is an error in contact frames and taken as 0 in
    swing frames (where neither is used).

    Raises:
        DataError: missing marker (named, with the file), long gaps, bad files, fewer than 2
            frames, GRF not covering the marker times, non-finite force-plate values (column and
            frames).
    """
    data = read_trc(markers_path, units=units)
    if data.time.shape[0] < 2:  # (a static trial of one frame is read_trc's, not a walk)
        raise DataError(f"{markers_path}: {data.time.shape[0]} data row(s); a gait trial needs "
                        "at least 2 frames")
    sagittal = data.sagittal(forward=forward, up=up)
    if marker_names is not None:
        missing = [label for label in marker_names.values() if label not in sagittal]
        if missing:
            raise DataError(
                f"{markers_path}: marker(s) {', '.join(repr(m) for m in missing)} not in the file; "
                f"available: {', '.join(sagittal)}"
            )
        sagittal = {trial: sagittal[label] for trial, label in marker_names.items()}
    filled: list[dict[str, object]] = []
    markers = fill_gaps(sagittal, max_gap_frames=max_gap_frames, record=filled)
    notices = _gap_notices(filled, data, marker_names or {}, max_gap_frames=max_gap_frames,
                           forward=forward, up=up)
    for notice in notices:
        logger.info(notice["message"])
    if cutoff_hz is not None:
        markers = {
            k: lowpass(v, rate_hz=data.rate_hz, cutoff_hz=cutoff_hz, label=k, padlen="half")
            for k, v in markers.items()
        }
    plate_data = _finite_plate(read_grf_mot(grf_path, plate=plate), grf_path, up=up,
                               threshold_n=contact_threshold_n)
    same_times = plate_data.time.shape == data.time.shape and np.allclose(
        plate_data.time, data.time, rtol=0, atol=1e-9
    )
    if not same_times:
        result = resample(plate_data, new_time=data.time, label=f"{grf_path} plate {plate!r}")
        message = f"GRF resampled to the marker times: {result.message}"
        logger.info(message)
        warnings.warn(message, UserWarning, stacklevel=2)
        plate_data = result.data
    force, cop, free = plate_data.sagittal(forward=forward, up=up)
    swing = ~(force[:, 1] >= contact_threshold_n)
    force = force.copy()
    cop = cop.copy()
    free = free.copy()
    force[swing] = 0.0
    free[swing] = 0.0
    cop[swing] = np.nan
    events = detect_gait_events(force[:, 1], time=data.time, threshold_n=contact_threshold_n)
    return GaitTrial(
        name=name if name is not None else os.path.splitext(os.path.basename(markers_path))[0],
        rate_hz=float(data.rate_hz),
        time=np.asarray(data.time, dtype=float),
        markers=markers,
        grf=force,
        cop=cop,
        free_moment=free,
        body_mass_kg=None if body_mass_kg is None else float(body_mass_kg),
        events=events,
        side=side,
        source=f"markers: {markers_path}; GRF: {grf_path} (plate {plate_data.plate!r})",
        notices=notices,
    )
