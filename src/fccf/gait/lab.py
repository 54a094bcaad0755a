"""A lab's own walking trial: joint centres from markers, both legs, every stride.

:func:`lab_gait_inverse_dynamics` chains the package's building blocks on a static calibration
trial, a walking trial (``.trc``) and its force plates (OpenSim GRF ``.mot``):

1. joint centres from the marker clusters
(:func:`fccf.motion.jointcentres.joint_centres_from_trials`,
   a :mod:`fccf.motion.markersets` preset or a user TOML);
2. each force-plate contact assigned to the foot under its centre of pressure
   (:func:`fccf.motion.strides.assign_plates`), strides per heel strike of each foot
   (:func:`fccf.motion.strides.find_strides`, plate heel strikes and Zeni et al. 2008 from the
   markers);
3. per foot, the ground load of the plates assigned to it, as the sagittal force and the moment
   about the global origin (exact for any point of application); optionally low-pass filtered with
   the markers' cut-off (``grf_cutoff_hz``; Kristianslund E., Krosshaug T., van den Bogert A. J.,
   2012, *Effect of low pass filtering on joint moments from inverse dynamics: implications for
   injury prevention*, J. Biomech. 45(4):666-671: filtering markers and forces at different
   cut-offs produces artefacts at impact), then anti-aliased (``antialias_hz``) and resampled to
   the marker times (:func:`fccf.motion.signal.resample`);
4. for each leg the planar FCCF inverse dynamics of
:func:`fccf.gait.pipeline.gait_inverse_dynamics`,
   driven by the hip, knee and ankle centres (sagittal projection) and the heel and toe markers,
   with the segment parameters of :func:`fccf.bodies.anthropometry.segment_table` for the subject's
   sex and age group, or those of an OpenSim model (:func:`segment_parameters_from_osim`);
5. per leg, the moments of every clean stride (:attr:`fccf.motion.strides.Stride.clean`) on 0–100 %
   and their mean ± SD over strides.

Sign convention (as :mod:`fccf.gait.pipeline`): hip and knee **extensor** moments positive, ankle
**plantarflexor** positive; support = hip + knee + ankle. Net moments of the proximal segment on
the distal one, N·m.

Arrays are frames first and SI: times ``(n,)`` s, points ``(n, 2)`` m in the sagittal plane
(x forward, y up: the file axes ``forward``, ``up``), forces ``(n, 2)`` N, moments ``(n,)`` N·m.
Errors are :class:`~fccf.exceptions.DataError` naming the file, segment, plate, marker or frames.
"""

from __future__ import annotations

import dataclasses
import difflib
import json
import math
import os
import warnings
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
import pandas as pd

from fccf.atomic import atomic_write
from fccf.bodies.anthropometry import (
    DEFAULT_CHILD_AGE,
    DEFAULT_ELDERLY_SOURCE,
    mass_table_text,
)
from fccf.bodies.modelik import (
    IKResult,
    ModelKinematics,
    coordinates_from_ik_mot,
    inverse_kinematics,
    read_ik_task_weights,
)
from fccf.exceptions import DataError
from fccf.gait.pipeline import GaitResult, gait_inverse_dynamics

if TYPE_CHECKING:
    from fccf.bodies.osim import OsimModel
from fccf.motion.io import (
    ForcePlateData,
    MarkerData,
    read_grf_plates,
    read_trc,
)
from fccf.motion.jointcentres import (
    DEFAULT_MAX_CENTRE_GAP_M,
    JointCentres,
    centre_gaps,
    check_centre_gaps,
    joint_centres_from_trials,
)
from fccf.motion.markersets import MarkerSet, load_marker_set
from fccf.motion.signal import GaitEvents, _runs, resample
from fccf.motion.strides import (
    Contact,
    Stride,
    assign_plates,
    find_strides,
    heel_strike_offsets,
    heel_strikes_from_markers,
)
from fccf.motion.trials import GaitTrial

__all__ = [
    "SIDES",
    "KINEMATICS",
    "LegResult",
    "LabGaitResult",
    "FootLoad",
    "segment_parameters_from_osim",
    "foot_loads",
    "lab_gait_inverse_dynamics",
    "model_axes",
    "uniform_time",
]

SIDES: tuple[str, ...] = ("right", "left")

#: Where the joint centres come from (:func:`lab_gait_inverse_dynamics` ``kinematics``).
KINEMATICS: tuple[str, ...] = ("markers", "model_calibration", "model_ik", "ik_mot")
_MOMENTS = ("hip_Nm", "knee_Nm", "ankle_Nm", "support_Nm")


# ------------------------------------------------------------------------------- OpenSim model
def segment_parameters_from_osim(
    path: str | os.PathLike[str] | object,
    *,
    side: str = "right",
    heel_marker: str | None = None,
    toe_marker: str | None = None,
) -> pd.DataFrame:
    """Thigh, leg and foot parameters of an OpenSim gait model (via
    :func:`fccf.bodies.osim.read_osim`).

    For OpenSim's gait models (gait2392, gait10dof18musc): ``femur_<s>`` = thigh, ``tibia_<s>`` =
    leg, ``talus_<s>`` + ``calcn_<s>`` + ``toes_<s>`` (welded by ``subtalar_<s>``, ``mtp_<s>``) =
    foot; the foot's joint offset frames unrotated (checked). Returns a table (rows
    ``thigh, leg, foot``) for ``gait_inverse_dynamics(segment_parameters=...)``:

    * ``mass_kg``; ``inertia_kgm2``: ``Izz`` about the CoM (the foot's by the parallel-axis theorem
      over its three bodies, in the sagittal x-y plane);
    * thigh and leg ``com_from_proximal_m`` = ``-y`` of the body's CoM (femur / tibia origin = hip
      centre / knee centre; the segment axis is taken along the body's ``-y``);
    * foot ``com_d_m, com_n_m``: the combined CoM relative to the ankle joint centre, along and
      normal (up) to the model's heel → toe marker line (markers ``heel_marker``, ``toe_marker``;
      default ``R.Heel``/``R.Toe.Tip`` or ``L.…``), i.e. the FCCF foot frame.

    Args:
        path: the ``.osim`` model file, or the model as read (:class:`fccf.bodies.osim.OsimModel`:
            one parse for both sides).
        side: ``"right"`` (bodies ``*_r``) or ``"left"`` (``*_l``).
        heel_marker: the model's heel marker (default above).
        toe_marker: the model's toe marker (default above).

    Raises:
        DataError: body, joint or marker missing, rotated foot frames (and
        :class:`~fccf.exceptions.ModelFileError` from the reader for an unreadable file).
    """
    from fccf.bodies.osim import OsimModel, read_osim

    if side not in SIDES:
        raise DataError(f"side must be 'right' or 'left', not {side!r}")
    s = side[0]
    heel_marker = heel_marker or f"{s.upper()}.Heel"
    toe_marker = toe_marker or f"{s.upper()}.Toe.Tip"
    om = path if isinstance(path, OsimModel) else read_osim(path)
    source = om.source
    joints = {j.name: j for j in om.joints}

    def body(name: str) -> tuple[float, np.ndarray, float]:
        if name not in om.bodies:
            raise DataError(f"{source}: no body {name!r}")
        b = om.bodies[name]
        return float(b.mass), np.asarray(b.mass_center, float), b.izz

    def offset(joint: str) -> np.ndarray:
        """Child body origin in the parent body frame across a weld or at a pin's zero."""
        if joint not in joints:
            raise DataError(f"{source}: no joint {joint!r}")
        j = joints[joint]
        for f in (j.parent, j.child):
            if any(abs(v) > 1e-12 for v in f.orientation):
                raise DataError(
                    f"{source}: joint {joint!r}: rotated offset frame {f.name!r} "
                    "(only unrotated foot frames are supported)"
                )
        return np.asarray(j.parent.translation, float) - np.asarray(j.child.translation, float)

    # foot: positions of the calcn and toes origins in the talus frame (welds)
    origin = {f"talus_{s}": np.zeros(3), f"calcn_{s}": offset(f"subtalar_{s}")}
    origin[f"toes_{s}"] = origin[f"calcn_{s}"] + offset(f"mtp_{s}")
    parts = [(body(b), origin[b]) for b in (f"talus_{s}", f"calcn_{s}", f"toes_{s}")]
    m_foot = sum(p[0][0] for p in parts)
    c_foot = sum(p[0][0] * (p[0][1] + p[1]) for p in parts) / m_foot
    i_foot = sum(
        p[0][2] + p[0][0] * float(np.sum((p[0][1] + p[1] - c_foot)[:2] ** 2)) for p in parts
    )
    if f"ankle_{s}" not in joints:
        raise DataError(f"{source}: no joint 'ankle_{s}'")
    ankle = np.asarray(joints[f"ankle_{s}"].child.translation, float)  # in the talus frame

    markers = {m.get("name"): m for m in om.root.iter("Marker")} if om.root is not None else {}

    def marker_in_talus(name: str) -> np.ndarray:
        if name not in markers:
            on_foot = ", ".join(_osim_foot_markers(om, side)) or "none"
            raise DataError(f"{source}: no marker {name!r} (heel/toe of the {side} foot frame; "
                            f"the model's markers on the {side} foot: {on_foot})")
        m = markers[name]
        frame = (m.findtext("socket_parent_frame") or "").strip().split("/")[-1]
        if frame not in origin:
            raise DataError(f"{source}: marker {name!r} is on {frame!r}, not on the {side} foot")
        try:
            loc = np.array([float(v) for v in (m.findtext("location") or "").split()])
        except ValueError:
            loc = np.empty(0)
        if loc.shape != (3,):
            raise DataError(f"{source}: marker {name!r}: bad location")
        return loc + origin[frame]

    heel, toe = marker_in_talus(heel_marker), marker_in_talus(toe_marker)
    axis = (toe - heel)[:2]
    u = axis / np.linalg.norm(axis)
    rel = (c_foot - ankle)[:2]
    m_thigh, c_thigh, i_thigh = body(f"femur_{s}")
    m_leg, c_leg, i_leg = body(f"tibia_{s}")
    table = pd.DataFrame(
        {
            "mass_kg": [m_thigh, m_leg, m_foot],
            "com_from_proximal_m": [-c_thigh[1], -c_leg[1], math.nan],
            "inertia_kgm2": [i_thigh, i_leg, i_foot],
            "com_d_m": [math.nan, math.nan, float(rel @ u)],
            "com_n_m": [math.nan, math.nan, float(u[0] * rel[1] - u[1] * rel[0])],
        },
        index=pd.Index(["thigh", "leg", "foot"], name="segment"),
    )
    table.attrs["source"] = f"{source} ({side} leg)"
    return table


def _osim_foot_markers(om: object, side: str) -> list[str]:
    """The markers of an OpenSim model (:class:`fccf.bodies.osim.OsimModel`) on the bodies of a
    gait model's foot (``talus_<s>``, ``calcn_<s>``, ``toes_<s>``), file order."""
    root = getattr(om, "root", None)
    if root is None:
        return []
    bodies = {f"{b}_{side[0]}" for b in ("talus", "calcn", "toes")}
    return [m.get("name", "") for m in root.iter("Marker")
            if (m.findtext("socket_parent_frame") or m.findtext("body") or ""
                ).strip().split("/")[-1] in bodies]


def _model_foot_marker(ms: MarkerSet, role: str, model: Sequence[str], source: object,
                       foot: Sequence[str], what: str) -> str | None:
    """The model's marker of a heel/toe ``role`` (:meth:`MarkerSet.model_marker`), checked to be
    one of the ``model``'s marker names (``foot``: those on that foot, for the message); None
    when the marker set maps no marker to the role.

    Raises:
        DataError: one line naming the marker set, the role, the label, the model file, its
            markers on that foot and the ``[model_markers]`` entry to give.
    """
    name = ms.model_marker(role)
    if name is None or name in model:
        return name
    on_foot = ", ".join(foot) or "none"
    if role in ms.model_markers:
        raise DataError(f"marker set {ms.name!r}: [model_markers] {role} = {name!r} is no "
                        f"marker of {source} ({what}; its markers on that foot: {on_foot})")
    usual = f"{role[-1].upper()}.{'Heel' if role.startswith('heel') else 'Toe.Tip'}"
    close = difflib.get_close_matches(name, list(foot), n=1, cutoff=0.0)
    hint = usual if usual in foot else close[0] if close else "<the model's marker>"
    raise DataError(f"marker set {ms.name!r}: the {role} label {name!r} is no marker of {source} "
                    f"({what}; its markers on that foot: {on_foot}): give the model's name in "
                    f'the marker set, [model_markers] {role} = "{hint}"')


# ------------------------------------------------------------------------------- foot loads
@dataclass(frozen=True, eq=False)
class FootLoad:
    """The ground load on one foot at the marker times (sum of the plates assigned to it).

    Attributes:
        foot: ``"right"`` / ``"left"``.
        time: ``(n,)`` s (marker times).
        force: ``(n, 2)`` N, force of the ground on the foot (0 where no plate carries it).
        moment_origin: ``(n,)`` N·m, its moment about the global origin (CoP × force + free
            torque), counter-clockwise seen from the right.
        cop: ``(n, 2)`` m, centre of pressure of the (most loaded) plate, NaN where none.
        contact: ``(n,)`` bool, the force is not zero.
        notes: what was done (filters, resampling).
    """

    foot: str
    time: np.ndarray
    force: np.ndarray
    moment_origin: np.ndarray
    cop: np.ndarray
    contact: np.ndarray
    notes: tuple[str, ...] = ()


def foot_loads(
    plates: Sequence[ForcePlateData],
    contacts: Sequence[Contact],
    marker_time: np.ndarray,
    *,
    forward: str = "X",
    up: str = "Y",
    grf_cutoff_hz: float | None = None,
    antialias_hz: float | None = None,
    filter_order: int = 2,
    correct_dual_pass: bool = False,
) -> dict[str, FootLoad]:
    """Per foot, the sagittal load of its assigned plate contacts at the marker times.

    On each plate's samples: force ``F (k, 2)``, moment about the origin
    ``M = p_x F_y − p_y F_x + T`` (``p`` the CoP, ``T`` the free torque about the medio-lateral
    axis); the samples of the contacts assigned to a foot are summed over plates (samples outside
    them: 0). ``F`` and ``M`` are continuous through contact changes, so they — not the CoP — are
    low-pass filtered at ``grf_cutoff_hz`` (zero-lag Butterworth,
    :func:`fccf.motion.signal.lowpass`) if
    given, then interpolated to ``marker_time`` after an anti-alias low-pass at ``antialias_hz``
    (if given; :func:`fccf.motion.signal.resample`). The CoP is interpolated without filtering (it
    is only a point on the line of action; the moment is exact with the free moment
    ``M − p × F``).

    Args:
        plates: the force plates (same sample times), e.g. :func:`fccf.motion.io.read_grf_mot`.
        contacts: the plate contacts with their foot assigned (``foot`` ``"right"``/``"left"``).
        marker_time: times ``(n_frames,)`` s of the result.
        forward: the plates' file axis of progression, optionally signed (``"X"``, ``"-Z"``).
        up: the plates' file axis pointing up (``"Y"``; most C3D labs ``"Z"``).
        grf_cutoff_hz: low-pass cut-off of ``F`` and ``M``, Hz, or None (no filter).
        antialias_hz: anti-alias cut-off before resampling, Hz, or None.
        filter_order: order of each pass of the GRF low-pass.
        correct_dual_pass: raise the GRF filter's design cut-off so that the overall -3 dB point
            is ``grf_cutoff_hz`` (:func:`fccf.motion.signal.lowpass`).

    Returns:
        ``{"right": FootLoad, "left": FootLoad}``: force ``(n_frames, 2)`` N, moment about the
        origin ``(n_frames,)`` N·m and CoP ``(n_frames, 2)`` m at ``marker_time``.

    Raises:
        DataError: plates with different times; NaN channels (via the contacts).
    """
    if not plates:
        raise DataError("no force plates")
    t_p = np.asarray(plates[0].time, float)
    for p in plates[1:]:
        if p.time.shape != t_p.shape or not np.allclose(p.time, t_p, rtol=0, atol=1e-9):
            raise DataError(
                f"plates {plates[0].plate!r} and {p.plate!r} have different sample times"
            )
    by_prefix = {p.plate: p for p in plates}
    t_m = np.asarray(marker_time, float)
    rate = float((len(t_p) - 1) / (t_p[-1] - t_p[0]))
    out: dict[str, FootLoad] = {}
    for foot in SIDES:
        f_sum = np.zeros((len(t_p), 2))
        m_sum = np.zeros(len(t_p))
        cop = np.full((len(t_p), 2), np.nan)
        best = np.zeros(len(t_p))
        for c in contacts:
            if c.foot != foot:
                continue
            f, p, tq = by_prefix[c.plate].sagittal(forward=forward, up=up)
            sl = slice(c.start, c.end + 1)
            f_sum[sl] += f[sl]
            m_sum[sl] += p[sl, 0] * f[sl, 1] - p[sl, 1] * f[sl, 0] + tq[sl]
            take = np.abs(f[sl, 1]) > best[sl]
            cop[sl][take] = p[sl][take]
            best[sl] = np.maximum(best[sl], np.abs(f[sl, 1]))
        notes = []
        values = np.column_stack([f_sum, m_sum])
        if grf_cutoff_hz is not None:
            from fccf.motion.signal import lowpass

            values = lowpass(values, rate_hz=rate, cutoff_hz=grf_cutoff_hz, order=filter_order,
                             correct_dual_pass=correct_dual_pass, label=f"{foot} foot GRF")
            notes.append(f"GRF and moment low-pass {grf_cutoff_hz:g} Hz (order {filter_order}, "
                         "zero lag)")
        try:
            res = resample(values, time=t_p, new_time=t_m, antialias_cutoff_hz=antialias_hz,
                           label=f"{foot} foot GRF")
        except DataError as exc:  # (the GRF's times against the markers': name the file)
            where = plates[0].source if plates and plates[0].source else ""
            if not where:
                raise
            raise DataError(f"{where}: {exc}") from None
        notes.append(res.message)
        cop_m = np.column_stack([np.interp(t_m, t_p, cop[:, k]) for k in range(2)])
        force = res.data[:, 0:2]
        # on the plate where a contact of this foot holds it (the nearest plate sample): the
        # filtered force is never exactly 0, so "force != 0" had called every frame contact
        loaded = np.zeros(len(t_p))
        for c in contacts:
            if c.foot == foot:
                loaded[c.start:c.end + 1] = 1.0
        contact = np.interp(t_m, t_p, loaded) >= 0.5
        out[foot] = FootLoad(foot=foot, time=t_m, force=force, moment_origin=res.data[:, 2],
                             cop=cop_m, contact=contact, notes=tuple(notes))
    return out


# ------------------------------------------------------------------------------- results
@dataclass(eq=False)
class LegResult:
    """One leg of :func:`lab_gait_inverse_dynamics`.

    Attributes:
        side: ``"right"`` / ``"left"``.
        gait: the :class:`~fccf.gait.pipeline.GaitResult` over the whole trial (its ``stride_pct``
            runs 0–100, 100–200, ... over the analysed strides; see :attr:`stride_pct` instead).
        strides: the clean strides analysed (time order).
        excluded: strides of this foot not analysed, with the reason.
        stride: ``(n,)`` int, index into :attr:`strides` of each frame (-1: none).
        stride_pct: ``(n,)`` % of that stride (0 at its heel strike, 100 at the next); NaN
            outside.
        load: the :class:`FootLoad` applied.
    """

    side: str
    gait: GaitResult
    strides: list[Stride]
    excluded: list[tuple[Stride, str]]
    stride: np.ndarray
    stride_pct: np.ndarray
    load: FootLoad

    @property
    def status(self) -> np.ndarray:
        """``(n,)`` str per frame: ``"stride"`` (in an analysed stride) or ``"outside"`` (no
        clean stride: the foot may be on the floor off the plates, its load unknown)."""
        return np.where(self.stride >= 0, "stride", "outside")

    def to_dataframe(self) -> pd.DataFrame:
        """:meth:`fccf.gait.pipeline.GaitResult.to_dataframe` with ``stride_pct`` per stride, then
        the
        columns ``stride`` (index, -1 outside) and ``status``."""
        df = self.gait.to_dataframe()
        df["stride_pct"] = self.stride_pct
        df["stride"] = self.stride
        df["status"] = self.status
        return df

    def per_stride(self, *, n_points: int = 101) -> list[pd.DataFrame]:
        """Each stride time-normalised: ``n_points`` rows from 0 to 100 %, columns
        ``stride_pct, time_s, hip_Nm, knee_Nm, ankle_Nm, support_Nm`` (linear interpolation in
        time between frames)."""
        out = []
        t = self.gait.time_s
        for s in self.strides:
            pct = np.linspace(0.0, 100.0, n_points)
            ts = s.start_s + pct / 100.0 * s.duration_s
            cols = {"stride_pct": pct, "time_s": ts}
            for name in _MOMENTS:
                cols[name] = np.interp(ts, t, getattr(self.gait, name))
            out.append(pd.DataFrame(cols))
        return out

    def mean_sd(self, *, n_points: int = 101) -> pd.DataFrame:
        """Mean and SD (ddof 1; NaN for one stride) over strides on 0–100 %: columns
        ``stride_pct``, ``<m>_mean``, ``<m>_sd`` for each moment, ``n_strides``."""
        tables = self.per_stride(n_points=n_points)
        if not tables:
            raise DataError(f"{self.side} leg: no clean stride to average")
        cols: dict[str, np.ndarray] = {"stride_pct": tables[0]["stride_pct"].to_numpy()}
        for name in _MOMENTS:
            stack = np.stack([t[name].to_numpy() for t in tables])
            cols[f"{name}_mean"] = stack.mean(axis=0)
            cols[f"{name}_sd"] = (
                stack.std(axis=0, ddof=1) if len(tables) > 1 else np.full(n_points, np.nan)
            )
        cols["n_strides"] = np.full(n_points, len(tables))
        return pd.DataFrame(cols)

    def plot(self, path: str | os.PathLike[str] | None = None, *, per_kg: bool = True):
        """Hip, knee, ankle and support moments over 0–100 % stride: every stride (thin), the
        mean (thick) and the mean ± SD band (two or more strides). N·m/kg (``per_kg``) or N·m.
        Matplotlib's Agg canvas; saved to ``path`` if given (format from the suffix,
        atomically). Returns the :class:`matplotlib.figure.Figure`."""
        from matplotlib.backends.backend_agg import FigureCanvasAgg
        from matplotlib.figure import Figure

        scale = 1.0 / self.gait.body_mass_kg if per_kg else 1.0
        unit = "N·m/kg" if per_kg else "N·m"
        ms = self.mean_sd()
        # fixed margins, not the constrained layout: its text-extent passes had been 2/3 of the
        # figure's time (~0.6 of 0.9 s a leg)
        fig = Figure(figsize=(9.0, 6.5))
        FigureCanvasAgg(fig)
        axes = fig.subplots(2, 2, sharex=True,
                            gridspec_kw={"left": 0.08, "right": 0.97, "bottom": 0.08,
                                         "top": 0.9, "wspace": 0.22, "hspace": 0.2})
        titles = ("hip (+ extensor)", "knee (+ extensor)", "ankle (+ plantarflexor)",
                  "support (hip + knee + ankle)")
        for ax, name, title in zip(axes.ravel(), _MOMENTS, titles, strict=True):
            for table in self.per_stride():
                ax.plot(table["stride_pct"], scale * table[name], color="0.6", lw=0.7)
            mean = scale * ms[f"{name}_mean"].to_numpy()
            sd = scale * ms[f"{name}_sd"].to_numpy()
            if len(self.strides) > 1:
                ax.fill_between(ms["stride_pct"], mean - sd, mean + sd, color="C0", alpha=0.25,
                                lw=0, label="mean ± SD")
            ax.plot(ms["stride_pct"], mean, color="C0", lw=1.8, label="mean")
            ax.axhline(0.0, color="0.5", lw=0.8)
            ax.set_title(title)
            ax.set_ylabel(f"moment ({unit})")
            ax.set_xlim(0.0, 100.0)
            ax.grid(True, lw=0.3)
        for ax in axes[1]:
            ax.set_xlabel("stride (%)")
        seg = self.gait.settings.get("anthropometry", "?")
        age = self.gait.settings.get("age_group")
        fig.suptitle(
            f"Joint moments, {self.side} leg: {len(self.strides)} stride(s); segments {seg}"
            + (f" ({age})" if age else "")
        )
        if path is not None:
            path = Path(path)
            fmt = path.suffix.lstrip(".").lower() or "png"
            atomic_write(path, lambda tmp: fig.savefig(tmp, format=fmt, dpi=150))
        return fig


@dataclass(eq=False)
class LabGaitResult:
    """Result of :func:`lab_gait_inverse_dynamics`.

    Attributes:
        legs: side -> :class:`LegResult` (the requested sides).
        joint_centres: the :class:`~fccf.motion.jointcentres.JointCentres` (3-D, file axes).
        contacts: every plate contact with its foot.
        strides: foot -> all strides found (clean or not).
        segment_table: side -> the segment rows the leg model used (thigh, leg, foot).
        settings: the choices made.
        centre_gaps_m: ``(n, centres)`` m, :func:`fccf.motion.jointcentres.centre_gaps` (empty when
            ``max_centre_gap_m`` is None).
        model_ik: with ``kinematics="model_ik"``, the :class:`fccf.bodies.modelik.IKResult` (the
            model's coordinates and marker errors per frame); else None.
        heel_strike_offsets_s: foot -> each plate heel strike minus the nearest kinematic one
            (s; :func:`fccf.motion.strides.heel_strike_offsets`): the plates' clock against the
            markers'.
    """

    legs: dict[str, LegResult]
    joint_centres: JointCentres
    contacts: list[Contact]
    strides: dict[str, list[Stride]]
    segment_table: dict[str, pd.DataFrame] = field(default_factory=dict)
    settings: dict[str, object] = field(default_factory=dict)
    centre_gaps_m: pd.DataFrame = field(default_factory=pd.DataFrame)
    model_ik: IKResult | None = None
    heel_strike_offsets_s: dict[str, np.ndarray] = field(default_factory=dict)

    def write(self, out_dir: str | os.PathLike[str]) -> list[Path]:
        """Write per side ``joint_moments_<side>.csv`` (one leg only: ``joint_moments.csv``),
        ``joint_moments_<side>_strides.csv`` (every stride on 0–100 %, column ``stride``) and
        ``joint_moments_<side>_mean_sd.csv``, the figure ``joint_moments_<side>.png``
        (:meth:`LegResult.plot`) and ``labgait.json`` (settings, segment tables used, strides
        analysed and excluded) to ``out_dir`` (created), atomically. Returns the paths."""
        out = Path(out_dir)
        out.mkdir(parents=True, exist_ok=True)
        paths = []
        single = len(self.legs) == 1
        for side, leg in self.legs.items():
            stem = "joint_moments" if single else f"joint_moments_{side}"
            tables = {stem: leg.to_dataframe()}
            strides = leg.per_stride()
            if strides:
                tables[f"{stem}_strides"] = pd.concat(
                    [t.assign(stride=k) for k, t in enumerate(strides)], ignore_index=True
                )
                tables[f"{stem}_mean_sd"] = leg.mean_sd()
            for name, frame in tables.items():
                path = out / f"{name}.csv"
                atomic_write(path, lambda tmp, f=frame: f.to_csv(tmp, index=False,
                                                                 float_format="%.10g"))
                paths.append(path)
            if strides:
                paths.append(out / f"{stem}.png")
                leg.plot(paths[-1])
        summary = {
            "settings": self.settings,
            "segment_table": {
                s: t.reset_index().to_dict(orient="records") for s, t in self.segment_table.items()
            },
            "strides": {
                s: [dataclasses.asdict(st) for st in leg.strides] for s, leg in self.legs.items()
            },
            "excluded_strides": {
                s: [{**dataclasses.asdict(st), "reason": why} for st, why in leg.excluded]
                for s, leg in self.legs.items()
            },
        }
        text = json.dumps(summary, indent=2, default=_jsonable)
        paths.append(out / "labgait.json")
        atomic_write(paths[-1], lambda tmp: Path(tmp).write_text(text, encoding="utf-8"))
        return paths


def _jsonable(x: object) -> object:
    if isinstance(x, np.generic):
        return x.item()
    if isinstance(x, np.ndarray):
        return x.tolist()
    return str(x)


# ------------------------------------------------------------------------------- pipeline


def _as_markers(data: MarkerData | str | os.PathLike[str]) -> MarkerData:
    return data if isinstance(data, MarkerData) else read_trc(data)


def _unprefixed(data: MarkerData, wanted: set[str]) -> MarkerData:
    """``data`` with its labels' subject prefix removed (``"subject01:R.Heel"`` is ``R.Heel``,
    as Vicon Nexus writes them) when the labels ``wanted`` (the marker set's and the model's)
    are missing as written and found without the prefix: every prefixed label carries the same
    ``<prefix>:`` and the names stay distinct (unlabelled markers such as ``*12``, without it,
    are kept as they are). Said in a warning; else ``data`` unchanged."""
    names = data.names
    if not wanted or wanted <= set(names):
        return data
    heads = {n.split(":", 1)[0] for n in names if ":" in n}
    if len(heads) != 1:
        return data
    head = heads.pop()
    new = [n[len(head) + 1:] if n.startswith(head + ":") else n for n in names]
    if len(set(new)) != len(new) or len(wanted & set(new)) <= len(wanted & set(names)):
        return data
    import warnings

    example = sorted(wanted & set(new))[0]
    warnings.warn(f"{data.source or 'marker data'}: marker labels read without their prefix "
                  f"{head + ':'!r} (e.g. {head + ':' + example!r} as {example!r})",
                  stacklevel=3)
    return dataclasses.replace(data, positions=dict(zip(new, data.positions.values(),
                                                        strict=True)))


def uniform_time(t: np.ndarray, rate: float) -> np.ndarray:
    """A marker file's times: ``t0 + i / rate`` when the file's times are that to within half a
    sample (times rounded in the file: subject01's 0.017 s for 1/60), else the file's times.

    Args:
        t: ``(n,)`` s, the file's time column.
        rate: its sampling rate (Hz).
    """
    u = t[0] + np.arange(t.size) / rate
    return u if np.max(np.abs(u - t)) < 0.5 / rate else t


def lab_gait_inverse_dynamics(
    static_trc: MarkerData | str | os.PathLike[str] | None,
    walk_trc: MarkerData | str | os.PathLike[str],
    grf_mot: str | os.PathLike[str] | Sequence[ForcePlateData],
    *,
    marker_set: MarkerSet | str | os.PathLike[str] = "opensim_gait10dof18musc",
    side: str = "both",
    sex: str,
    age_group: str = "adult",
    child_age: int = DEFAULT_CHILD_AGE,
    elderly_source: str = DEFAULT_ELDERLY_SOURCE,
    height_m: float,
    mass_kg: float,
    anthropometry: str = "default",
    segment_parameters: str | os.PathLike[str] | OsimModel | dict[str, pd.DataFrame] | None = None,
    hip_method: str | None = None,
    joint_centres: dict[str, np.ndarray] | None = None,
    cutoff_hz: float | None = 6.0,
    filter_order: int = 2,
    grf_cutoff_hz: float | str | None = None,
    antialias_hz: float | str | None = "auto",
    forward: str = "X",
    up: str = "Y",
    contact_threshold_n: float = 20.0,
    max_plate_distance_m: float = 0.10,
    max_length_change_m: float | None = 0.015,
    max_centre_gap_m: float | None = DEFAULT_MAX_CENTRE_GAP_M,
    kinematics: str = "markers",
    model: str | os.PathLike[str] | ModelKinematics | None = None,
    ik_mot: str | os.PathLike[str] | None = None,
    ik_weights: dict[str, float] | str | os.PathLike[str] | None = None,
    foot_markers: str = "auto",
    knee_moment: str = "centre",
) -> LabGaitResult:
    """Hip, knee, ankle and support moments of both legs over every clean stride of a lab trial.

    Args:
        static_trc, walk_trc: static calibration and walking marker trials (``.trc`` paths or
            :class:`~fccf.motion.io.MarkerData`), same global axes.
        grf_mot: OpenSim GRF ``.mot`` with every plate (prefixes ``""``, ``"1_"``, ...) or the
            plates (:class:`~fccf.motion.io.ForcePlateData`). Plates are assigned to feet by the
            centre of pressure, not by their number.
        marker_set: :mod:`fccf.motion.markersets` preset name, TOML path or set; it must map the
            heel and toe of each analysed foot (and, with an OpenSim model whose marker names
            are not the lab's labels, give the model's in ``[model_markers]``: the ``.osim``
            foot frame, the posed heel and toe, the IK's and the model calibration's
            pairing).
        side: ``"both"``, ``"right"`` or ``"left"``.
        sex, age_group, height_m, mass_kg: the subject, for
            :func:`fccf.bodies.anthropometry.segment_table` (``age_group``: child / adult /
            elderly).
        child_age, elderly_source: the child (6, 12, 15 years) and elderly (``pavol2002``,
            ``jensen1994``) mass tables of ``segment_table``.
        anthropometry: ``segment_table`` source, ``"default"`` or ``"deleva"``.
        segment_parameters: instead, an OpenSim model path or model as read
            (:func:`segment_parameters_from_osim`
            per leg) or side -> table.
        hip_method: hip regression override (``harrington``, ``bell``, ``davis``).
        joint_centres: centre name (``"hip_r"``, ``"knee_l"``, ...) -> ``(n, 3)`` m in the
            walking file's axes, replacing the marker-based centre (e.g. an OpenSim model's joint
            centres placed by its IK, for comparisons); the marker-based ones stay in
            ``result.joint_centres``.
        cutoff_hz, filter_order: the joint-centre and foot-marker low-pass (``None``: none).
        grf_cutoff_hz: low-pass of the ground load before resampling: a cut-off in Hz,
            ``"markers"`` (= ``cutoff_hz``, Kristianslund et al. 2012) or ``None`` (default).
        antialias_hz: anti-alias low-pass of the ground load before it is resampled to the marker
            times: Hz, ``"auto"`` (0.4 × the marker rate, 80 % of its Nyquist frequency, when the
            plates are sampled faster than the markers) or ``None``.
        forward, up: file axes of progression and vertical.
        contact_threshold_n: vertical force of a plate contact, N.
        max_plate_distance_m: a contact's CoP must lie this close to its foot's heel–toe line.
        max_length_change_m: the mean thigh (hip → knee centre) and leg (knee → ankle centre)
            lengths of the walking trial must be within this of the static trial's (``None``:
            no check). Catches static and walking markers that differ, e.g. swapped labels in a
            3-marker cluster, which the cluster-fit residual cannot always see (subject01:
            normal 1–5 mm; swaps 10–209 mm, ``docs/labgait.md``).
        max_centre_gap_m: each joint centre is also carried by the cluster of the segment on
            its other side (:func:`fccf.motion.jointcentres.centre_gaps`); their median distance
            must not exceed this (``None``: no check). subject01: 9–15 mm; every swap of two labels
            of a thigh or shank cluster that passes the residual check: ≥ 62 mm.
        kinematics: where the hip, knee and ankle centres come from (``docs/labgait.md``):

            * ``"markers"`` (default): the marker set's methods (pelvic regression, epicondyle and
              malleolus mid-points calibrated in the static trial);
            * ``"model_calibration"``: the scaled ``model``'s joint centres placed in the static
              trial and carried by the pelvis and shank clusters
              (:func:`fccf.motion.jointcentres.model_static_centres`);
            * ``"model_ik"``: the ``model`` posed in every frame by an inverse kinematics on the
              walking markers (:func:`fccf.bodies.modelik.inverse_kinematics`, weights
              ``ik_weights``),
              its joint centres (child frame origins) by forward kinematics;
            * ``"ik_mot"``: the ``model`` posed by an OpenSim IK result ``ik_mot`` (same frames as
              the walking trial); ``static_trc`` may then be None.

            With ``model_ik`` / ``ik_mot`` the marker-based centres are still computed (when a
            static trial is given) for the static-vs-walking checks and the cluster-fit
            residuals.
        model: the subject's scaled OpenSim model (``.osim`` or
            :class:`fccf.bodies.modelik.ModelKinematics`), model axes = the file axes.
        ik_mot: OpenSim IK ``.mot`` (``kinematics="ik_mot"``).
        ik_weights: marker weights of ``model_ik``: mapping or an OpenSim IK setup ``.xml``
            (:func:`fccf.bodies.modelik.read_ik_task_weights`); default 1 for every model marker.
        foot_markers: heel and toe of the foot segment: ``"measured"``, ``"model"`` (the model's
            markers as posed, ``model_ik`` / ``ik_mot`` only) or ``"auto"`` (model when posed by
            the model, else measured). Plates are always assigned with the measured markers.
        knee_moment: ``"centre"`` (default): the net moment about the knee centre;
            ``"generalized"`` (``model_ik`` / ``ik_mot`` only): the generalized force of the
            model's knee coordinate, as OpenSim's InverseDynamicsTool reports it for a knee whose
            centre moves with the knee angle (OpenSim's gait models: a CustomJoint with
            translation splines): ``τ = M + F · ∂p/∂q``, with ``M`` the moment about the moving
            centre ``p`` (the tibia origin), ``F`` the force of the thigh on the leg there and
            ``∂p/∂q`` the centre's displacement per unit knee angle with the femur held
            (central differences of the model's forward kinematics, sagittal). The power
            conjugate of the coordinate: ``τ q̇ = M q̇ + F · ṗ`` (``docs/opensim.md``).

    Returns:
        :class:`LabGaitResult`.

    Raises:
        DataError: files, markers, clusters with < 3 visible markers (segment and frames named),
            a plate touched by both feet, NaN force-plate channels, no clean stride of a requested
            leg, bad choices.
    """
    sides = SIDES if side == "both" else (side,)
    if any(s not in SIDES for s in sides):
        raise DataError(f"side must be 'both', 'right' or 'left', not {side!r}")
    ms = marker_set if isinstance(marker_set, MarkerSet) else load_marker_set(marker_set)
    if kinematics not in KINEMATICS:
        raise DataError(f"kinematics must be one of {', '.join(KINEMATICS)}, not {kinematics!r}")
    if kinematics != "markers" and model is None:
        raise DataError(f"kinematics={kinematics!r} needs model= (the subject's scaled .osim)")
    if kinematics == "ik_mot" and ik_mot is None:
        raise DataError("kinematics='ik_mot' needs ik_mot= (an OpenSim IK .mot)")
    if knee_moment not in ("centre", "generalized"):
        raise DataError(f"knee_moment must be 'centre' or 'generalized', not {knee_moment!r}")
    if knee_moment == "generalized" and kinematics not in ("model_ik", "ik_mot"):
        raise DataError("knee_moment='generalized' needs kinematics='model_ik' or 'ik_mot' (the "
                        "model's knee coordinate)")
    if foot_markers not in ("auto", "measured", "model"):
        raise DataError(f"foot_markers must be 'auto', 'measured' or 'model', not "
                        f"{foot_markers!r}")
    posed = kinematics in ("model_ik", "ik_mot")
    if foot_markers == "model" and not posed:
        raise DataError("foot_markers='model' needs kinematics='model_ik' or 'ik_mot'")
    if static_trc is None and kinematics != "ik_mot":
        raise DataError(f"kinematics={kinematics!r} needs the static trial")
    mk = None
    if model is not None:
        mk = model if isinstance(model, ModelKinematics) else ModelKinematics.from_osim(model)
    labels = {*ms.markers.values(), *(m for c in ms.clusters.values() for m in c),
              *(mk.markers if mk is not None else ())}
    static = (_unprefixed(_as_markers(static_trc), labels) if static_trc is not None
              else None)
    walk = _unprefixed(_as_markers(walk_trc), labels).to_metres()
    plates = list(grf_mot) if not isinstance(grf_mot, (str, os.PathLike)) else read_grf_plates(
        grf_mot
    )
    rate = float(walk.rate_hz)
    t_m = uniform_time(np.asarray(walk.time, float), rate)
    for pl in plates[:1]:  # (the times first: plates out of the markers' time had been blamed
        _check_plate_times(np.asarray(pl.time, float), t_m, pl.source or "the GRF",
                           walk.source)  # on the feet's distance from the CoP)
    wanted = [f"{j}_{s[0]}" for s in sides for j in ("hip", "knee", "ankle")]
    calib = mk if kinematics == "model_calibration" else None
    gaps = pd.DataFrame()
    if static is not None:
        jc = joint_centres_from_trials(static, walk, ms, centres=wanted, hip_method=hip_method,
                                       model=calib)
        jc_static = None
        if max_length_change_m is not None or max_centre_gap_m is not None:
            jc_static = joint_centres_from_trials(static, static, ms, centres=wanted,
                                                  hip_method=hip_method, model=calib)
        if max_length_change_m is not None:
            _check_lengths(jc, jc_static, sides, max_length_change_m, walk.source,
                           static.source)
        if max_centre_gap_m is not None:
            gaps = centre_gaps(static, walk, ms, joint_centres=jc, static_centres={
                k: np.nanmean(v, axis=0) for k, v in jc_static.centres.items()})
            check_centre_gaps(gaps, max_centre_gap_m, source=str(walk.source))
    # the axes, from the markers alone, before anything uses them: a wrong up or forward had
    # ended in the model's IK as "did not converge" (kinematics model_ik)
    asis_r, asis_l = (np.asarray(walk.marker(ms.markers[k]), float) if k in ms.markers
                      else None for k in ("asis_r", "asis_l"))
    if "sacrum" in ms.markers:
        pelvis = np.asarray(walk.marker(ms.markers["sacrum"]), float)
    elif asis_r is None or asis_l is None:
        raise DataError(f"marker set {ms.name!r}: no sacrum, nor asis_r and asis_l (the pelvis "
                        "needs them)")
    else:
        pelvis = 0.5 * (asis_r + asis_l)
    heel_toe = {s: tuple(np.asarray(walk.marker(ms.markers[r]), float)
                         if r in ms.markers else None for r in (f"heel_{s[0]}", f"toe_{s[0]}"))
                for s in SIDES}
    _check_up_axis(pelvis, [h for h, _ in heel_toe.values() if h is not None], up, walk.source)
    faces = _check_heading(asis_r, asis_l, forward, up, walk.source, heel=heel_toe[SIDES[0]][0])
    _check_toes(heel_toe, ms, forward, up, walk.source, faces_forward=faces)
    ik_result = None
    model_feet: dict[str, np.ndarray] = {}
    # the model's own frame is OpenSim's (x forward, y up, z = x × y): a lab's files in other
    # axes are turned into it for the model and the model's points turned back (the IK had
    # failed to converge in every frame of a Z-up or Y-forward trial)
    to_model = model_axes(forward, up)
    turned = not np.allclose(to_model, np.eye(3))
    if posed:
        if kinematics == "model_ik":
            weights = (read_ik_task_weights(ik_weights)
                       if isinstance(ik_weights, (str, os.PathLike)) else ik_weights)
            pos = ({k: np.asarray(v, float) @ to_model.T for k, v in walk.positions.items()}
                   if turned else walk.positions)
            # a role's marker under the model's name ([model_markers]) where its label is not
            # one (the IK pairs markers by name, as OpenSim's)
            pos = ms.under_model_names(pos, mk.markers)
            ik_result = inverse_kinematics(mk, pos, weights, source=str(walk.source))
            values = ik_result.coordinates
            how = f"IK of {mk.source} on {walk.source}"
        else:
            t_ik, values = coordinates_from_ik_mot(ik_mot, mk)
            if t_ik.shape != t_m.shape or np.max(np.abs(t_ik - t_m)) > 0.5 / rate:
                raise DataError(
                    f"{ik_mot}: its {t_ik.size} rows ({t_ik[0]:.4g}-{t_ik[-1]:.4g} s) are not the "
                    f"{t_m.size} frames of {walk.source} ({t_m[0]:.4g}-{t_m[-1]:.4g} s)")
            how = f"{mk.source} posed by {ik_mot}"
        centres3 = mk.joint_centres(values, wanted)
        knee_dpdq = {}
        if knee_moment == "generalized":  # (the model's own sagittal axes: x forward, y up)
            knee_dpdq = _knee_dpdq(mk, values, sides, _basis("X", "Y"))
        # the model's heel and toe by role (the marker set's [model_markers], else the label)
        feet_names = {r: ms.model_marker(r) for s in sides
                      for r in (f"heel_{s[0]}", f"toe_{s[0]}")}
        posed_feet = mk.marker_positions(values, sorted({m for m in feet_names.values()
                                                         if m in mk.markers}))
        model_feet = {r: posed_feet[m] for r, m in feet_names.items() if m in mk.markers}
        if turned:  # (back into the file's axes, those of the markers and plates)
            centres3 = {k: np.asarray(v, float) @ to_model for k, v in centres3.items()}
            model_feet = {k: np.asarray(v, float) @ to_model for k, v in model_feet.items()}
        if static is None:
            jc = JointCentres(time=t_m, centres=centres3, landmarks={},
                              residual_m=pd.DataFrame(), valid=pd.DataFrame(
                                  {c: np.isfinite(v).all(axis=1) for c, v in centres3.items()}),
                              calibrations={}, hip_method=kinematics, marker_set=ms.name,
                              source=how)
        else:
            jc = dataclasses.replace(
                jc, centres=centres3, hip_method=kinematics, source=f"{how}; {jc.source}",
                valid=pd.DataFrame({c: np.isfinite(v).all(axis=1) for c, v in centres3.items()}))
    sag = jc.sagittal(forward=forward, up=up)
    for name, xyz in (joint_centres or {}).items():
        arr = np.asarray(xyz, float)
        if name not in sag or arr.shape != (len(t_m), 3):
            raise DataError(
                f"joint_centres[{name!r}]: expected one of {sorted(sag)} with shape "
                f"({len(t_m)}, 3), got shape {arr.shape}"
            )
        if not np.isfinite(arr).all():
            raise DataError(f"joint_centres[{name!r}]: NaN coordinates")
        sag[name] = arr @ _basis(forward, up)

    def marker3(role: str) -> np.ndarray:
        if role not in ms.markers:
            raise DataError(f"marker set {ms.name!r}: no marker for {role!r} (the foot needs it)")
        label = ms.markers[role]
        x = np.asarray(walk.marker(label), float)
        bad = np.flatnonzero(~np.isfinite(x).all(axis=1))
        if bad.size:
            raise DataError(
                f"{walk.source}: marker {label!r} ({role}) missing in {bad.size} frame(s) from "
                f"frame {bad[0]} (0-based); fill the gaps first"
            )
        return x

    feet = {s: (marker3(f"heel_{s[0]}"), marker3(f"toe_{s[0]}")) for s in SIDES}
    contacts = assign_plates(plates, feet, t_m, threshold_n=contact_threshold_n, up=up,
                             max_distance_m=max_plate_distance_m)
    kin_hs = {s: heel_strikes_from_markers(feet[s][0], pelvis, t_m, forward=forward)
              for s in SIDES}
    strides = find_strides(contacts, kinematic_heel_strikes=kin_hs)
    hs_offsets = heel_strike_offsets(contacts, kin_hs)

    p_rate = plates[0].rate_hz
    if antialias_hz == "auto":
        antialias_hz = 0.4 * rate if p_rate > rate * (1 + 1e-6) else None
    if grf_cutoff_hz == "markers":
        grf_cutoff_hz = cutoff_hz
    loads = foot_loads(plates, contacts, t_m, forward=forward, up=up,
                       grf_cutoff_hz=grf_cutoff_hz, antialias_hz=antialias_hz,
                       filter_order=filter_order)
    for s in sides:
        _check_braking(loads[s], s, plates[0].source if plates else "the GRF", forward)

    from fccf.bodies.osim import OsimModel, read_osim

    if isinstance(segment_parameters, (str, os.PathLike, OsimModel)):
        om = (segment_parameters if isinstance(segment_parameters, OsimModel)
              else read_osim(segment_parameters))
        _check_model_mass(om, mass_kg)
        in_model = ([m.get("name", "") for m in om.root.iter("Marker")]
                    if om.root is not None else [])
        params = {}
        for s in sides:
            heel, toe = (_model_foot_marker(
                ms, f"{r}_{s[0]}", in_model, om.source, _osim_foot_markers(om, s),
                f"the {s} foot frame of the .osim segment parameters") for r in ("heel", "toe"))
            params[s] = segment_parameters_from_osim(om, side=s, heel_marker=heel,
                                                     toe_marker=toe)
    else:
        params = dict(segment_parameters or {})

    legs: dict[str, LegResult] = {}
    tables: dict[str, pd.DataFrame] = {}
    used_feet: dict[str, str] = {}  # side -> "model" / "measured" heel and toe
    for s in sides:
        clean = [st for st in strides.get(s, []) if st.clean]
        excluded = [(st, st.reason) for st in strides.get(s, []) if not st.clean]
        if not clean:
            why = "".join(f"; {st.start_s:.4g}–{st.end_s:.4g} s: {r}" for st, r in excluded)
            raise DataError(
                f"{walk.source}: no clean stride of the {s} foot (a heel strike on a force plate "
                f"and the next heel strike of that foot inside the trial; strides found: "
                f"{len(strides.get(s, []))}{why})"
                + _stride_hints(plates, [c for c in contacts if c.foot == s and c.starts_inside],
                                feet[s][0], pelvis, t_m, forward, up, contact_threshold_n)
            )
        load = loads[s]
        ankle = sag[f"ankle_{s[0]}"]
        point = np.where(np.isfinite(load.cop), load.cop, ankle)
        free = load.moment_origin - (point[:, 0] * load.force[:, 1]
                                     - point[:, 1] * load.force[:, 0])
        cop = np.where(load.contact[:, None], point, np.nan)
        heel_xyz, toe_xyz = feet[s]
        used_feet[s] = "measured"
        if foot_markers == "model" or (foot_markers == "auto" and posed):
            roles = (f"heel_{s[0]}", f"toe_{s[0]}")
            if not all(r in model_feet for r in roles):
                if foot_markers == "model":
                    for r in roles:  # (raises, naming the [model_markers] entry to give)
                        _model_foot_marker(ms, r, list(mk.markers), mk.source,
                                           _osim_foot_markers(mk.fccf.osim, s),
                                           f"the {s} foot of foot_markers='model'")
                    raise DataError(f"marker set {ms.name!r}: no heel_{s[0]} or toe_{s[0]} "
                                    f"for the {s} foot (foot_markers='model')")
            else:
                heel_xyz, toe_xyz = model_feet[roles[0]], model_feet[roles[1]]
                used_feet[s] = "model"
        heel_s = heel_xyz @ _basis(forward, up)
        toe_s = toe_xyz @ _basis(forward, up)
        hs_t = sorted({st.start_s for st in clean} | {st.end_s for st in clean})
        to_t = [c.end_s for c in contacts if c.foot == s and c.ends_inside]
        events = GaitEvents(
            heel_strike_frames=np.searchsorted(t_m, hs_t),
            toe_off_frames=np.searchsorted(t_m, to_t),
            heel_strike_times=np.asarray(hs_t, float),
            toe_off_times=np.asarray(to_t, float),
            threshold_n=float(contact_threshold_n),
        )
        trial = GaitTrial(
            name=f"{Path(str(walk.source)).stem or 'walk'} ({s})",
            rate_hz=rate,
            time=t_m,
            markers={"hip": sag[f"hip_{s[0]}"], "knee": sag[f"knee_{s[0]}"], "ankle": ankle,
                     "heel": heel_s, "toe": toe_s, "met5": toe_s},
            grf=np.where(load.contact[:, None], load.force, 0.0),
            cop=cop,
            free_moment=np.where(load.contact, free, 0.0),
            body_mass_kg=float(mass_kg),
            events=events,
            side=s,
            source=jc.source,
        )
        g = gait_inverse_dynamics(
            trial, anthropometry=anthropometry, cutoff_hz=cutoff_hz, filter_order=filter_order,
            sex=sex, height=height_m, body_mass_kg=mass_kg, age_group=age_group,
            child_age=child_age, elderly_source=elderly_source,
            segment_parameters=params.get(s),
        )
        if knee_moment == "generalized":
            term = np.sum(g.reactions["knee"].force * knee_dpdq[s], axis=1)
            g = dataclasses.replace(g, knee_Nm=g.knee_Nm + term,
                                    support_Nm=g.support_Nm + term)
        idx = np.full(len(t_m), -1)
        pct = np.full(len(t_m), np.nan)
        for k, st in enumerate(clean):
            last = k == len(clean) - 1
            inside = (t_m >= st.start_s) & ((t_m < st.end_s) | (last & (t_m <= st.end_s)))
            inside &= idx < 0
            idx[inside] = k
            pct[inside] = 100.0 * (t_m[inside] - st.start_s) / st.duration_s
        legs[s] = LegResult(side=s, gait=g, strides=clean, excluded=excluded, stride=idx,
                            stride_pct=pct, load=load)
        tables[s] = g.table
    settings = {
        "marker_set": ms.name,
        "hip_method": jc.hip_method,
        "joint_centres_given": sorted(joint_centres or {}),
        "sex": sex,
        "age_group": age_group if not params else None,
        "mass_table": (mass_table_text(age_group, child_age, elderly_source)
                       if not params else None),
        "anthropometry": anthropometry if not params else "segment_parameters",
        "segment_parameters_source": (None if not params else segment_parameters.source
                                      if isinstance(segment_parameters, OsimModel)
                                      else str(segment_parameters)),
        "height_m": float(height_m),
        "mass_kg": float(mass_kg),
        "cutoff_hz": cutoff_hz,
        "grf_cutoff_hz": grf_cutoff_hz,
        "antialias_hz": antialias_hz,
        "plate_rate_hz": p_rate,
        "marker_rate_hz": rate,
        "grf_notes": {s: loads[s].notes for s in sides},
        "max_centre_gap_m": max_centre_gap_m,
        "kinematics": kinematics,
        "model": mk.source if mk is not None else None,
        "ik_mot": str(ik_mot) if kinematics == "ik_mot" else None,
        "knee_moment": knee_moment,
        "foot_markers": (next(iter(set(used_feet.values()))) if len(set(used_feet.values()))
                         == 1 else dict(used_feet)),
    }
    if ik_result is not None:
        settings["ik_marker_rms_median_m"] = float(np.median(ik_result.rms_error_m))
    return LabGaitResult(legs=legs, joint_centres=jc, contacts=contacts, strides=strides,
                         segment_table=tables, settings=settings, centre_gaps_m=gaps,
                         model_ik=ik_result, heel_strike_offsets_s=hs_offsets)


#: the subject's mass may differ from its .osim model's total by this fraction before a warning
MODEL_MASS_RTOL = 0.05


def _check_model_mass(om: object, mass_kg: float | None) -> None:
    """Warn when ``mass_kg`` (the subject's) is not the total mass of the ``.osim`` model whose
    segments the legs use (beyond :data:`MODEL_MASS_RTOL`): the moments come from the model's
    masses, while the GRF per body weight and the moments per kg are divided by ``mass_kg`` (a
    mass half the model's had left them twice their value in a complete run)."""
    if mass_kg is None:
        return
    total = float(sum(b.mass for b in om.bodies.values()))
    if total > 0.0 and abs(float(mass_kg) - total) > MODEL_MASS_RTOL * total:
        warnings.warn(
            f"[subject] mass_kg {float(mass_kg):g} kg is not the total mass of {om.source}, "
            f"{total:.4g} kg, whose segments the legs use: the GRF per body weight and the "
            f"moments per kg are divided by {float(mass_kg):g} kg (give the model's mass, or "
            "the model of this subject)", UserWarning, stacklevel=3)


def _knee_dpdq(mk: ModelKinematics, values: dict[str, np.ndarray], sides: Sequence[str],
               basis: np.ndarray, h: float = 1e-6) -> dict[str, np.ndarray]:
    """Per side, ``∂p/∂q (n, 2)`` m/rad of the knee centre (child frame origin of ``knee_<s>``)
    per unit of the knee joint's coordinate, the other coordinates held (sagittal)."""
    out = {}
    for s in sides:
        joint = f"knee_{s[0]}"
        coords = [c for j in mk.fccf.osim.joints if j.name == joint for c in j.coordinates]
        if len(coords) != 1:
            raise DataError(f"{mk.source}: joint {joint!r} has coordinates {coords}; "
                            "knee_moment='generalized' needs exactly one")
        c = coords[0]
        up = {**values, c: values[c] + h}
        dn = {**values, c: values[c] - h}
        d = (mk.joint_centres(up, [joint])[joint] - mk.joint_centres(dn, [joint])[joint]) / (2 * h)
        out[s] = d @ basis
    return out


def _check_lengths(walk: JointCentres, static: JointCentres, sides: Sequence[str], tol: float,
                   walk_src: str, static_src: str) -> None:
    """Mean lengths between centres, walking vs static trial (``max_length_change_m``)."""
    for s in sides:
        for seg, a, b in (("thigh", "hip", "knee"), ("leg", "knee", "ankle")):
            pa, pb = f"{a}_{s[0]}", f"{b}_{s[0]}"
            lw = float(np.nanmean(np.linalg.norm(walk.centres[pb] - walk.centres[pa], axis=1)))
            ls = float(np.nanmean(np.linalg.norm(static.centres[pb] - static.centres[pa],
                                                 axis=1)))
            if not abs(lw - ls) <= tol:
                raise DataError(
                    f"{walk_src}: the {s} {seg} ({a} -> {b} centre) is {1e3 * lw:.0f} mm long on "
                    f"average but {1e3 * ls:.0f} mm in the static trial {static_src} (limit "
                    f"{1e3 * tol:.0f} mm): the static and walking markers differ (cluster labels "
                    "swapped or markers moved?)"
                )


def _stride_hints(plates: Sequence[ForcePlateData], starts: Sequence[Contact],
                  heel_xyz: np.ndarray, pelvis_xyz: np.ndarray, t_m: np.ndarray, forward: str,
                  up: str, threshold_n: float = 20.0) -> str:
    """Likely causes of a foot with no clean stride, as text for its error ("" when none is
    seen): no plate's vertical force reaching the contact threshold (a GRF in body weights),
    the plates' vertical force pointing down (the force of the foot on the plate, not of the
    plate on the foot), or the heel behind the pelvis along ``forward`` at every heel strike on
    a plate (the trial walks the other way)."""
    hints = []
    fy = np.concatenate([p.sagittal(forward=forward, up=up)[0][:, 1] for p in plates])
    fy = fy[np.isfinite(fy)]
    f3 = np.concatenate([np.asarray(p.force, float) for p in plates])
    f3 = f3[np.isfinite(f3).all(axis=1)]
    peak_axis = int(np.argmax(np.abs(f3).max(axis=0))) if len(f3) else None
    up_axis = int(np.argmax(np.abs(_basis(forward, up)[:, 1])))
    if peak_axis is not None and peak_axis != up_axis and fy.size:
        # (the largest force is the body weight's axis: a wrong up had been told to flip the
        # force's sign, which would corrupt a right file)
        hints.append(f"the plates' largest force is along the file's {'XYZ'[peak_axis]} "
                     f"(up to {np.abs(f3[:, peak_axis]).max():.4g} N), not along up = {up!r} "
                     f"({np.abs(fy).max():.4g} N at most): check the up axis")
    elif fy.size and np.abs(fy).max() < threshold_n:
        hints.append(f"no plate's vertical force reaches the contact threshold {threshold_n:g} N "
                     f"(largest {np.abs(fy).max():.4g}): the GRF in body weights or another unit "
                     "(give newtons)")
    elif fy.size and -fy.min() > max(fy.max(), 0.0) and -fy.min() > 50.0:
        hints.append(f"the plates' vertical force points down (to {fy.min():.4g} N, up to "
                     f"{fy.max():.4g} N): the file gives the force of the foot on the plate "
                     "(the force on the foot is its opposite: flip the force's sign), or up's "
                     "sign is wrong (up = \"" + _flipped(up) + "\")")
    e = _basis(forward, up)[:, 0]
    ahead = [float(np.interp(c.start_s, t_m, (heel_xyz - pelvis_xyz) @ e)) for c in starts]
    if ahead and max(ahead) < 0.0:
        hints.append(f"at each of the {len(ahead)} plate heel strike(s) the heel is behind the "
                     f"pelvis along forward = {forward!r}: the trial walks the other way (give "
                     "forward the opposite sign)")
    return "; " + "; ".join(hints) if hints else ""


#: the largest angle (deg) between the pelvis's median heading (perpendicular to the line
#: between its ASIS markers, in the horizontal plane) and the ``forward`` axis: beyond it the
#: sagittal plane cuts the walk at an angle (a walk turned by 10° had moved the hip moment by
#: 8-13 N·m, 45° by 34-68 N·m, in complete runs); subject01's pelvis is at -2.0°
MAX_HEADING_DEG = 6.0


def _check_heading(asis_r: np.ndarray | None, asis_l: np.ndarray | None, forward: str,
                   up: str, source: object, heel: np.ndarray | None = None) -> bool:
    """The subject faces ``forward``: the median over the frames of the right ASIS's direction
    from the left one lies along the lateral axis (forward × up) within
    :data:`MAX_HEADING_DEG` (overground or on a treadmill alike: the pelvis's orientation, not
    its travel); a pelvis facing the other way names the sign to give, a pelvis heading along
    another lab axis names that axis.

    Returns:
        Whether the heading was judged (False: no ASIS markers, or none seen, or their line
        along up).

    Raises:
        DataError: naming the markers' file and the angle.
    """
    if asis_r is None or asis_l is None:
        return False
    v = np.asarray(asis_r, float) - np.asarray(asis_l, float)
    v = v[np.isfinite(v).all(axis=1)]
    if not len(v):
        return False
    b = model_axes(forward, up)
    ahead, side = np.median(v @ b[0]), np.median(v @ b[2])
    if not math.hypot(ahead, side) > abs(np.median(v @ b[1])):
        return False  # (the ASIS line along up: up is wrong, which _check_up_axis names)
    if heel is not None:  # (up's sign first: a pelvis below the heels faces the other way too)
        mid = 0.5 * (np.asarray(asis_r, float) + np.asarray(asis_l, float))
        rise = (mid - np.asarray(heel, float)) @ b[1]
        rise = rise[np.isfinite(rise)]
        if rise.size and np.median(rise) < 0.0:
            raise DataError(
                f"{source}: the pelvis is {-np.median(rise):.3g} m below the heel along up = "
                f"{up!r} (median over the frames): up's sign is wrong (up = \"{_flipped(up)}\")")
    angle = math.degrees(math.atan2(ahead, side))
    if abs(angle) > 90.0:
        raise DataError(
            f"{source}: the pelvis faces away from forward = {forward!r} (its heading "
            f"{180 - abs(angle):.0f}° from the opposite way): the subject walks the other way; "
            f"give forward its sign (forward = \"{_flipped(forward)}\")")
    heading = math.cos(math.radians(angle)) * b[0] - math.sin(math.radians(angle)) * b[2]
    if abs(angle) > MAX_HEADING_DEG and np.abs(heading).max() >= math.cos(
            math.radians(MAX_HEADING_DEG)):  # (along another lab axis: forward is wrong)
        raise DataError(
            f"{source}: the pelvis heads along the file's {_axis_name(heading)}, {angle:.1f}° "
            f"away from forward = {forward!r} (the median over the frames of the ASIS line): "
            f"check the forward axis (forward = \"{_axis_name(heading)}\")")
    if abs(angle) > MAX_HEADING_DEG:
        raise DataError(
            f"{source}: the pelvis heads {angle:.1f}° away from forward = {forward!r} (the "
            f"median over the frames of the ASIS line; at most {MAX_HEADING_DEG:g}°): the "
            "sagittal plane would cut the walk at an angle and the moments would be off; walk "
            "along a lab axis, or turn the markers and plates so that the walk runs along one")
    return True


def _check_plate_times(pt: np.ndarray, t_m: np.ndarray, source: object, walk: object
                       ) -> None:
    """The plates' times ``pt`` cover the marker frames ``t_m`` (to half a plate sample; a
    GRF from earlier or later on the same clock is cut to them): the moments need the GRF at
    every marker frame.

    Raises:
        DataError: naming the GRF file ``source``, both spans, the seconds missing at either
            end and what to do; or that the spans do not overlap at all (one clock).
    """
    if not pt.size:
        return
    if pt[-1] < t_m[0] or pt[0] > t_m[-1]:
        raise DataError(
            f"{source}: its times {pt[0]:.4g}-{pt[-1]:.4g} s do not overlap the markers' "
            f"{t_m[0]:.4g}-{t_m[-1]:.4g} s of {walk} (a trial's files must share one clock)")
    tol = 0.5 * float(np.median(np.diff(pt))) if pt.size > 1 else 0.0
    gaps = []
    if pt[0] - t_m[0] > tol:
        n = int(np.count_nonzero(t_m < pt[0] - tol))
        gaps.append(f"starts {pt[0] - t_m[0]:.4g} s after the first marker frame (the first "
                    f"{n} frame{'s' * (n != 1)} without it)")
    if t_m[-1] - pt[-1] > tol:
        n = int(np.count_nonzero(t_m > pt[-1] + tol))
        gaps.append(f"ends {t_m[-1] - pt[-1]:.4g} s before the last marker frame (the last "
                    f"{n} frame{'s' * (n != 1)} without it)")
    if gaps:
        lo, hi = max(pt[0], t_m[0]), min(pt[-1], t_m[-1])
        raise DataError(
            f"{source}: the GRF covers {pt[0]:.4g}-{pt[-1]:.4g} s, the markers "
            f"{t_m[0]:.4g}-{t_m[-1]:.4g} s of {walk}: it {' and '.join(gaps)}; every marker "
            "frame needs its GRF: export the force plates over the whole marker trial, or cut "
            f"the marker trial to the GRF's {lo:.4g}-{hi:.4g} s")


def _axis_name(v: np.ndarray) -> str:
    """The file axis, signed, that ``v (3,)`` lies nearest: ``"Y"``, ``"-X"``."""
    k = int(np.argmax(np.abs(v)))
    return ("-" if v[k] < 0 else "") + "XYZ"[k]


def _check_up_axis(pelvis: np.ndarray, heels: Sequence[np.ndarray], up: str,
                   source: object) -> None:
    """``up`` is the file's vertical: the median over the frames of the pelvis's offset from
    the heels lies along up's axis more than along any other (a walk's pelvis stands ~0.9 m
    above the heels, within ~0.4 m of them fore-aft and ~0.1 m laterally). Up's sign is
    :func:`_check_heading`'s.

    Raises:
        DataError: naming the markers' file, the axis the pelvis stands along and both offsets.
    """
    if not heels:
        return
    d = np.concatenate([np.asarray(pelvis, float) - np.asarray(h, float) for h in heels])
    d = d[np.isfinite(d).all(axis=1)]
    if not len(d):
        return
    med = np.median(d, axis=0)
    u = _basis(up, up)[:, 0]
    k = int(np.argmax(np.abs(med)))
    if abs(u[k]) > 0.5:
        return
    raise DataError(
        f"{source}: the pelvis stands {abs(med[k]):.3g} m from the heels along the file's "
        f"{'XYZ'[k]} and {float(med @ u):.3g} m along up = {up!r} (medians over the frames): "
        f"up is not the vertical; check the up axis (up = \"{_axis_name(med)}\")")


def _check_toes(heel_toe: Mapping[str, tuple[np.ndarray | None, np.ndarray | None]],
                ms: MarkerSet, forward: str, up: str, source: object, *,
                faces_forward: bool = False) -> None:
    """The subject faces ``forward``: each foot's toe marker ahead of its heel along it (the
    median over the frames; the feet that have both markers). All behind: the walk goes the
    other way, or (``faces_forward``: the pelvis was seen facing forward) the markers are
    swapped.

    Raises:
        DataError: naming the markers' file, the markers and the medians.
    """
    e = _basis(forward, up)[:, 0]
    ahead = {}
    for s, (heel, toe) in heel_toe.items():
        if heel is None or toe is None:
            continue
        d = (toe - heel) @ e
        d = d[np.isfinite(d)]
        if d.size:
            ahead[s] = float(np.median(d))
    if not ahead or max(ahead.values()) >= 0.0:
        return
    said = ", ".join(f"{ms.markers[f'toe_{s[0]}']!r} {-v:.3g} m behind "
                     f"{ms.markers[f'heel_{s[0]}']!r}" for s, v in ahead.items())
    swapped = f"marker set {ms.name!r} has the heel and toe markers swapped"
    why = (f"the pelvis faces forward: {swapped}" if faces_forward
           else f"the subject walks the other way (forward = \"{_flipped(forward)}\"), or "
                f"{swapped}")
    raise DataError(f"{source}: the toe markers are behind the heels along forward = "
                    f"{forward!r} (medians over the frames: {said}): {why}")


def _check_braking(load: FootLoad, side: str, source: object, forward: str) -> None:
    """Walking brakes, then propels: in each stance on a plate (a run of contact frames that
    neither starts nor ends the trial, 10 frames or more) the ground pushes the foot backward
    in its first half and forward in its second. A foot whose every such stance does the
    opposite has its plate's fore-aft force reversed (a plate's x axis against the lab's: the
    hip moment had been 256 N·m off in a complete run).

    Raises:
        DataError: naming the GRF file, the foot, the stances and their mean forces.
    """
    fx = np.asarray(load.force, float)[:, 0]
    c = np.asarray(load.contact, bool)
    halves = []
    for a, b in _runs(c):
        if a == 0 or b == len(c) - 1 or b - a + 1 < 10:
            continue
        mid = (a + b + 1) // 2
        halves.append((float(np.mean(fx[a:mid])), float(np.mean(fx[mid:b + 1]))))
    if halves and all(first > 0.0 > second for first, second in halves):
        first = np.mean([h[0] for h in halves])
        second = np.mean([h[1] for h in halves])
        raise DataError(
            f"{source}: the fore-aft GRF under the {side} foot pushes it forward in the first "
            f"half of each of its {len(halves)} stance(s) (mean {first:.3g} N) and backward in "
            f"the second ({second:.3g} N): walking brakes first, then propels; the force "
            f"along forward = {forward!r} is reversed (a plate's x axis against the lab's, or "
            "the force of the foot on the plate)")


def _flipped(axis: str) -> str:
    """The axis of the other sign: ``"X"`` -> ``"-X"``, ``"-Z"`` -> ``"Z"``."""
    key = axis.strip()
    return key.lstrip("+-") if key.startswith("-") else "-" + key.lstrip("+")


def model_axes(forward: str, up: str) -> np.ndarray:
    """``(3, 3)``: a lab file's xyz -> OpenSim's model frame (x forward, y up, z = x × y), its
    rows the file's ``forward``, ``up`` and their cross product (``p_model = R @ p_file``).

    Args:
        forward, up: the file's axes of progression and vertical (``"X"``, ``"-Y"``, ...).

    Raises:
        DataError: the two name the same axis.
    """
    b = _basis(forward, up)
    f, u = b[:, 0], b[:, 1]
    if abs(float(f @ u)) > 0.5:
        raise DataError(f"forward {forward!r} and up {up!r} are the same axis")
    return np.stack([f, u, np.cross(f, u)])


def _basis(forward: str, up: str) -> np.ndarray:
    """``(3, 2)``: file xyz -> sagittal (forward, up)."""
    axes = ("X", "Y", "Z")
    cols = []
    for spec in (forward, up):
        sign = -1.0 if spec.strip().startswith("-") else 1.0
        key = spec.strip().lstrip("+-").upper()
        if key not in axes:
            raise DataError(f"unknown axis {spec!r}; axes are X, Y, Z")
        v = np.zeros(3)
        v[axes.index(key)] = sign
        cols.append(v)
    return np.stack(cols, axis=1)
