"""Gait inverse dynamics from motion capture, in fully Cartesian coordinates (FCCF).

:func:`gait_inverse_dynamics` turns a sagittal :class:`~fccf.motion.trials.GaitTrial` (markers +
one force plate under one foot) into the net joint moments of the hip, knee and ankle of that leg,
the support moment and the joint reaction forces; with no trial it analyses Winter's (2009)
Appendix A walking trial (:func:`fccf.motion.trials.load_winter_trial`, raw markers of Table A.1,
force plate of Table A.5).

Pipeline (details and choices in ``docs/gait.md``):

1. markers filtered with a zero-lag Butterworth low-pass (:func:`fccf.motion.signal.lowpass`;
   2nd order, 6 Hz by default, as Winter and the method paper), each end padded by point
   reflection over half the record as OpenSim's ``InverseDynamicsTool`` does; the first and last
   :func:`fccf.motion.signal.filter_edge_frames` frames, which the padding still affects, are
   flagged (:attr:`GaitResult.filter_edge`, column ``filter_edge`` of the CSV);
2. a three-body leg model (thigh, leg, foot; :func:`fccf.bodies.human.build_human_model`)
   with the thigh and leg lengths equal to the mean hip→knee and knee→ankle marker distances and
   the foot's heel, toe and met5 landmarks at the markers' mean positions in the foot frame;
3. the model is *driven* (:func:`fccf.bodies.human.set_motion`) by the hip marker trajectory
   (root point), the absolute thigh angle and the knee and ankle anatomical angles of the
   marker-defined segment axes: positions satisfy the rigid-body and joint constraints by
   construction, and velocities and accelerations follow from the quintic-splined drivers
   (:func:`fccf.engine.kinematics.analyse_kinematics`);
4. the ground reaction acts on the foot at the centre of pressure
   (:class:`fccf.engine.loads.GlobalPointForce`; zero in swing), and
   :func:`fccf.engine.inverse.inverse_dynamics` gives the driver multipliers: the moments.

Sign convention of the output (Winter 2009; ``docs/conventions.md``): **extensor moments positive at
the hip and knee, plantarflexor positive at the ankle**, support moment = hip + knee + ankle. All
moments are *net moments of the proximal segment on the distal one* (pelvis on thigh, thigh on leg,
leg on foot); the reaction forces are the forces of the proximal segment on the distal one (N).

Units: SI (s, m, N, N·m); arrays frames first, ``(n_frames,)`` or ``(n_frames, 2)``.

Examples:
    Winter's (2009) Appendix A trial: 106 frames at 69.9 Hz of a 56.7 kg subject, right heel
    strikes at his frames 28 and 97 (0-based 27 and 96, 0.386 s and 1.373 s: a 0.987 s stride),
    right toe-off at frame 70. Winter's thigh is 0.100 of the body mass: 5.67 kg.

    >>> import numpy as np
    >>> from fccf.gait.pipeline import gait_inverse_dynamics
    >>> res = gait_inverse_dynamics()                  # Winter's trial, Winter's anthropometry
    >>> res.time_s.shape, res.hip_Nm.shape, res.grf.shape
    ((106,), (106,), (106, 2))
    >>> res.body_mass_kg, round(float(res.table.at["thigh", "mass_kg"]), 4)
    (56.7, 5.67)
    >>> events = res.trial.events
    >>> events.heel_strike_frames, int(events.toe_off_frames[1]) + 1
    (array([27, 96]), 70)
    >>> round(float(events.heel_strike_times[1] - events.heel_strike_times[0]), 3)
    0.987
    >>> bool(np.allclose(res.support_Nm, res.hip_Nm + res.knee_Nm + res.ankle_Nm))
    True
"""

from __future__ import annotations

import difflib
import logging
import math
import os
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pandas as pd

from fccf.atomic import atomic_write
from fccf.bodies.anthropometry import (
    DEFAULT_CHILD_AGE,
    DEFAULT_ELDERLY_SOURCE,
    mass_table_text,
    segment_table,
    winter_table,
)
from fccf.bodies.human import HumanModel, build_human_model, set_motion
from fccf.engine.body import wrap_angle as _wrap
from fccf.engine.inverse import InverseDynamicsResult, inverse_dynamics
from fccf.engine.kinematics import KinematicsResult, analyse_kinematics
from fccf.engine.loads import GlobalPointForce, PureMoment
from fccf.exceptions import DataError
from fccf.motion.signal import (
    filter_edge_frames,
    filter_edge_mask,
    lowpass,
    residual_analysis,
    stride_percent,
)
from fccf.motion.trials import GaitTrial, load_winter_trial

__all__ = [
    "MARKER_ROLES",
    "LEADING_COLUMNS",
    "ANTHROPOMETRY_CHOICES",
    "role_marker_names",
    "JointForce",
    "GaitResult",
    "gait_inverse_dynamics",
    "run_default_gait",
]

logger = logging.getLogger(__name__)

#: Markers the pipeline needs (trial names by default; ``marker_names`` maps role -> trial name):
#: hip = greater trochanter (hip joint centre), knee = lateral femoral epicondyle (knee joint
#: centre), ankle = lateral malleolus (ankle joint centre), heel, toe, met5 (5th metatarsal head).
MARKER_ROLES: tuple[str, ...] = ("hip", "knee", "ankle", "heel", "toe", "met5")


def role_marker_names(marker_names: Mapping[str, str] | None) -> dict[str, str]:
    """Every role of :data:`MARKER_ROLES` -> its marker name: a role named in ``marker_names``
    takes the name given, every other role keeps its default name (the role's own: ``hip``, ...).

    Args:
        marker_names: role -> marker name, for some or all roles; None: the defaults.

    Returns:
        ``{role: name}`` for all of :data:`MARKER_ROLES`, in their order.

    Raises:
        DataError: a role that is not one of :data:`MARKER_ROLES` (naming it, with the roles).
    """
    given = dict(marker_names or {})
    unknown = [role for role in given if role not in MARKER_ROLES]
    if unknown:
        close = [m for r in unknown for m in difflib.get_close_matches(str(r), MARKER_ROLES, n=1)]
        hint = f"; did you mean {', '.join(repr(m) for m in close)}?" if close else ""
        raise DataError(
            f"marker_names: unknown role{'s' if len(unknown) > 1 else ''} "
            f"{', '.join(repr(r) for r in unknown)} (the roles: {', '.join(MARKER_ROLES)}; a "
            f"role not named keeps its default label, the role's name){hint}"
        )
    return {role: str(given.get(role, role)) for role in MARKER_ROLES}


#: The first columns of :meth:`GaitResult.to_dataframe` and of the CSV, in this order.
LEADING_COLUMNS: tuple[str, ...] = (
    "time_s",
    "stride_pct",
    "hip_Nm",
    "knee_Nm",
    "ankle_Nm",
    "support_Nm",
)

#: Valid ``anthropometry`` choices.
ANTHROPOMETRY_CHOICES: tuple[str, ...] = ("winter", "deleva", "default")

_JOINTS = ("hip", "knee", "ankle")
_MOMENT_LABELS = {
    "hip": "hip (+ extensor)",
    "knee": "knee (+ extensor)",
    "ankle": "ankle (+ plantarflexor)",
    "support": "support (hip + knee + ankle)",
}


# ---------------------------------------------------------------------------------- results
@dataclass(frozen=True, eq=False)
class JointForce:
    """Reaction force at one joint: the force of the proximal segment on the distal one.

    Attributes:
        joint: ``"hip"``, ``"knee"`` or ``"ankle"``.
        proximal: the segment exerting the force (``"pelvis"`` for the hip: not in the leg model,
            represented by the root drivers).
        distal: the model body it acts on (``"thigh_r"``, ``"leg_r"``, ``"foot_r"``).
        force: ``(n_frames, 2)`` N, global axes (x forward, y up).
        force_local: ``(n_frames, 2)`` N in the distal segment's frame: component along its axis
            ``u`` (thigh and leg: proximal → distal, i.e. down in standing, so + = pushing the
            segment distally, compressive; foot: forward) and along ``u⊥`` (thigh and leg:
            anterior; foot: up).
    """

    joint: str
    proximal: str
    distal: str
    force: np.ndarray
    force_local: np.ndarray


@dataclass(eq=False)
class GaitResult:
    """Result of :func:`gait_inverse_dynamics`.

    Attributes:
        time_s: ``(n,)`` s, the trial's times (Winter's printed times for his trial).
        stride_pct: ``(n,)`` % of the stride from the first heel strike of the trial's events
            (:func:`fccf.motion.signal.stride_percent`, extrapolated): 0 at the first and 100 at
            the second heel strike; frames before the stride are < 0 and after it > 100. All NaN
            when the trial has fewer than two heel strikes.
        hip_Nm, knee_Nm, ankle_Nm: ``(n,)`` N·m net joint moments, extensor (hip, knee) and
            plantarflexor (ankle) positive.
        support_Nm: ``(n,)`` N·m, hip + knee + ankle.
        body_mass_kg: body mass used for the anthropometry and the normalisation.
        reactions: ``"hip"``, ``"knee"``, ``"ankle"`` -> :class:`JointForce`.
        joint_angles: DataFrame (rad) ``thigh_angle`` (thigh axis from the downward vertical,
            + = knee forward), ``knee_flexion``, ``ankle_dorsiflexion`` (the model's anatomical
            angles, ``docs/human_model.md``), from the analysed positions.
        grf: ``(n, 2)`` N, ground force on the foot as applied (0 in swing).
        cop: ``(n, 2)`` m, point of application used (the CoP in contact; in swing a dummy point,
            the filtered ankle marker, where the force is zero).
        contact: ``(n,)`` bool, the foot is on the plate.
        kinematics: the :class:`~fccf.engine.kinematics.KinematicsResult` of the driven leg model.
        inverse: the :class:`~fccf.engine.inverse.InverseDynamicsResult` (all multipliers).
        model: the :class:`~fccf.bodies.human.HumanModel` (right or left leg).
        table: the segment table the model was built from (rows thigh, leg, foot; see
            ``docs/gait.md`` for the foot row).
        trial: the analysed trial (raw markers).
        markers_filtered: role -> ``(n, 2)`` m, the filtered markers used.
        settings: the choices made (anthropometry, filter, lengths, foot axis, ...).
        filter_edge: ``(n,)`` bool, frames whose accelerations the low-pass filter's ends still
            affect (:func:`fccf.motion.signal.filter_edge_frames` at
            ``settings["filter_edge_tolerance"]``;
            ``settings["filter_edge_frames"]`` at each end; all False without filtering): their
            moments are extrapolations, not measurements. Winter's trial: frames 0-11 and 94-105.
    """

    time_s: np.ndarray
    stride_pct: np.ndarray
    hip_Nm: np.ndarray
    knee_Nm: np.ndarray
    ankle_Nm: np.ndarray
    support_Nm: np.ndarray
    body_mass_kg: float
    reactions: dict[str, JointForce]
    joint_angles: pd.DataFrame
    grf: np.ndarray
    cop: np.ndarray
    contact: np.ndarray
    kinematics: KinematicsResult
    inverse: InverseDynamicsResult
    model: HumanModel
    table: pd.DataFrame
    trial: GaitTrial
    markers_filtered: dict[str, np.ndarray] = field(default_factory=dict)
    settings: dict[str, object] = field(default_factory=dict)
    filter_edge: np.ndarray | None = None

    def __post_init__(self) -> None:
        if self.filter_edge is None:
            self.filter_edge = np.zeros(np.asarray(self.time_s).shape[0], dtype=bool)

    # -------------------------------------------------------------- normalised moments
    @property
    def hip_Nm_per_kg(self) -> np.ndarray:
        """Hip moment / body mass, N·m/kg."""
        return self.hip_Nm / self.body_mass_kg

    @property
    def knee_Nm_per_kg(self) -> np.ndarray:
        """Knee moment / body mass, N·m/kg."""
        return self.knee_Nm / self.body_mass_kg

    @property
    def ankle_Nm_per_kg(self) -> np.ndarray:
        """Ankle moment / body mass, N·m/kg."""
        return self.ankle_Nm / self.body_mass_kg

    @property
    def support_Nm_per_kg(self) -> np.ndarray:
        """Support moment / body mass, N·m/kg."""
        return self.support_Nm / self.body_mass_kg

    @property
    def in_stride(self) -> np.ndarray:
        """``(n,)`` bool: frames with 0 <= stride_pct <= 100."""
        with np.errstate(invalid="ignore"):
            return (self.stride_pct >= 0.0) & (self.stride_pct <= 100.0)

    @property
    def toe_off_pct(self) -> float:
        """% stride of the first toe-off inside the stride (NaN if none)."""
        ev = self.trial.events
        if len(ev.toe_off_times) == 0:
            return math.nan
        pcts = np.interp(ev.toe_off_times, self.time_s, self.stride_pct)
        inside = [p for p in pcts if 0.0 < p < 100.0]
        return float(inside[0]) if inside else math.nan

    # -------------------------------------------------------------- tables and files
    def to_dataframe(self) -> pd.DataFrame:
        """One row per frame. Columns, in order:

        ``time_s, stride_pct, hip_Nm, knee_Nm, ankle_Nm, support_Nm`` (exactly these first), then
        ``hip_Nm_per_kg, knee_Nm_per_kg, ankle_Nm_per_kg, support_Nm_per_kg``; for each joint
        ``<j>_Fx_N, <j>_Fy_N`` (reaction on the distal segment, global) and ``<j>_Flong_N,
        <j>_Ftrans_N`` (the same in the distal segment's frame, along ``u`` and ``u⊥``, see
        :class:`JointForce`); ``thigh_angle_deg, knee_flexion_deg, ankle_dorsiflexion_deg``;
        ``grf_x_N, grf_y_N`` (as applied, 0 in swing); ``contact`` (1 on the plate, else 0);
        ``filter_edge`` (1 where the filter's ends still affect the frame, :attr:`filter_edge`).
        """
        cols: dict[str, np.ndarray] = {
            "time_s": self.time_s,
            "stride_pct": self.stride_pct,
            "hip_Nm": self.hip_Nm,
            "knee_Nm": self.knee_Nm,
            "ankle_Nm": self.ankle_Nm,
            "support_Nm": self.support_Nm,
            "hip_Nm_per_kg": self.hip_Nm_per_kg,
            "knee_Nm_per_kg": self.knee_Nm_per_kg,
            "ankle_Nm_per_kg": self.ankle_Nm_per_kg,
            "support_Nm_per_kg": self.support_Nm_per_kg,
        }
        for j in _JOINTS:
            r = self.reactions[j]
            cols[f"{j}_Fx_N"] = r.force[:, 0]
            cols[f"{j}_Fy_N"] = r.force[:, 1]
            cols[f"{j}_Flong_N"] = r.force_local[:, 0]
            cols[f"{j}_Ftrans_N"] = r.force_local[:, 1]
        for name in ("thigh_angle", "knee_flexion", "ankle_dorsiflexion"):
            cols[f"{name}_deg"] = np.rad2deg(self.joint_angles[name].to_numpy())
        cols["grf_x_N"] = self.grf[:, 0]
        cols["grf_y_N"] = self.grf[:, 1]
        cols["contact"] = self.contact.astype(int)
        cols["filter_edge"] = np.asarray(self.filter_edge, bool).astype(int)
        return pd.DataFrame(cols)

    def per_stride(self, *, step_pct: float = 1.0) -> pd.DataFrame:
        """Moments time-normalised to the stride: one row per ``step_pct`` from 0 to 100 %
        (101 rows by default), linearly interpolated between frames. Columns ``stride_pct,
        hip_Nm, knee_Nm, ankle_Nm, support_Nm`` and the same per kg. Raises
        :class:`~fccf.exceptions.DataError` when the trial has no complete stride."""
        pct = np.asarray(self.stride_pct, float)
        if not np.all(np.isfinite(pct)) or pct.min() > 0.0 or pct.max() < 100.0:
            raise DataError(
                f"trial {self.trial.name!r}: no complete stride (two heel strikes) to normalise to"
            )
        if not step_pct > 0.0:
            raise DataError(f"per_stride: step_pct must be > 0, got {step_pct!r}")
        grid = np.linspace(0.0, 100.0, int(round(100.0 / step_pct)) + 1)
        cols: dict[str, np.ndarray] = {"stride_pct": grid}
        for name in ("hip", "knee", "ankle", "support"):
            cols[f"{name}_Nm"] = np.interp(grid, pct, getattr(self, f"{name}_Nm"))
        for name in ("hip", "knee", "ankle", "support"):
            cols[f"{name}_Nm_per_kg"] = cols[f"{name}_Nm"] / self.body_mass_kg
        return pd.DataFrame(cols)

    def write_csv(self, path: str | os.PathLike[str]) -> Path:
        """Write :meth:`to_dataframe` to ``path`` (CSV, header row, no index) atomically: a
        temporary file in the same directory is written, then moved over ``path``
        (:func:`os.replace`). Returns the path."""
        path = Path(path)
        frame = self.to_dataframe()

        def write(tmp: str) -> None:
            with open(tmp, "w", encoding="utf-8", newline="") as handle:
                frame.to_csv(handle, index=False, float_format="%.10g")
                handle.flush()
                os.fsync(handle.fileno())

        atomic_write(path, write)
        return path

    def plot(self, path: str | os.PathLike[str] | None = None, *, per_kg: bool = True):
        """The four moment curves over % stride (0–100), like the method paper's Fig. 4.

        Hip, knee, ankle and support moments, N·m/kg (``per_kg=True``) or N·m, with the toe-off
        marked. Uses Matplotlib's Agg canvas (no window is opened). If ``path`` is given the figure
        is saved there (format from the suffix, atomically). Returns the
        :class:`matplotlib.figure.Figure`.
        """
        from matplotlib.backends.backend_agg import FigureCanvasAgg
        from matplotlib.figure import Figure

        fig = Figure(figsize=(9.0, 6.5), layout="constrained")
        FigureCanvasAgg(fig)
        axes = fig.subplots(2, 2, sharex=True)
        inside = self.in_stride
        x = self.stride_pct[inside]
        unit = "N·m/kg" if per_kg else "N·m"
        to_off = self.toe_off_pct
        for ax, name in zip(axes.ravel(), ("hip", "knee", "ankle", "support"), strict=True):
            y = getattr(self, f"{name}_Nm_per_kg" if per_kg else f"{name}_Nm")[inside]
            ax.plot(x, y, color="C0", lw=1.8)
            ax.axhline(0.0, color="0.5", lw=0.8)
            if math.isfinite(to_off):
                ax.axvline(to_off, color="0.6", lw=0.8, ls="--")
            ax.set_title(_MOMENT_LABELS[name])
            ax.set_ylabel(f"moment ({unit})")
            ax.set_xlim(0.0, 100.0)
            ax.grid(True, lw=0.3)
        for ax in axes[1]:
            ax.set_xlabel("stride (%)")
        mass = f", {self.body_mass_kg:g} kg" if per_kg else ""
        fig.suptitle(
            f"Joint moments of force, {self.trial.name} ({self.trial.side} leg{mass}; "
            f"anthropometry {self.settings.get('anthropometry', '?')})"
        )
        if path is not None:
            path = Path(path)
            fmt = path.suffix.lstrip(".").lower() or "png"
            atomic_write(path, lambda tmp: fig.savefig(tmp, format=fmt, dpi=150))
        return fig


# ---------------------------------------------------------------------------------- helpers


def _direction_angle(v: np.ndarray) -> np.ndarray:
    """Unwrapped absolute angle (rad, CCW from +x) of vectors ``v: (n, 2)``."""
    return np.unwrap(np.arctan2(v[:, 1], v[:, 0]))


def _dynamics_time(trial: GaitTrial) -> tuple[np.ndarray, str]:
    """Time base for the splined drivers: ``t0 + i / rate`` when the trial's times are uniform to
    within half a sample (Winter's printed times are rounded to 1 ms, and that jitter would be
    amplified by the second derivative), else the trial's own times."""
    t = np.asarray(trial.time, float)
    uniform = t[0] + np.arange(t.size) / float(trial.rate_hz)
    if np.max(np.abs(uniform - t)) < 0.5 / float(trial.rate_hz):
        return uniform, "uniform (t0 + i / rate_hz)"
    return t, "trial times"


def _check_trial(trial: GaitTrial) -> None:
    """The trial's arrays and units, before anything is computed: times increasing and in step
    with ``rate_hz`` (times in ms or a wrong rate had scaled every moment silently), GRF, CoP and
    free moment of the trial's frames, heel strikes inside the trial, a vertical GRF that pushes
    up while the foot is on the plate. One-line :class:`DataError` naming the trial."""
    name = f"trial {trial.name!r}"
    t = np.asarray(trial.time, float)
    rate = float(trial.rate_hz)
    if t.ndim != 1 or t.size < 2 or not np.isfinite(t).all():
        raise DataError(f"{name}: time must be (n_frames,) finite values in s, n >= 2; got "
                        f"shape {t.shape}")
    if not (math.isfinite(rate) and rate > 0.0):
        raise DataError(f"{name}: rate_hz must be a positive number (Hz), got {trial.rate_hz!r}")
    step = np.diff(t)
    if (step <= 0.0).any():
        k = int(np.flatnonzero(step <= 0.0)[0]) + 1
        raise DataError(f"{name}: time must increase; frame {k} is at {t[k]:g} s after "
                        f"{t[k - 1]:g} s")
    mean_step = (t[-1] - t[0]) / (t.size - 1)
    if abs(mean_step * rate - 1.0) > 0.05:
        raise DataError(f"{name}: the times step by {mean_step:.6g} s on average but rate_hz "
                        f"{rate:g} Hz means {1.0 / rate:.6g} s: check that time is in s and "
                        "rate_hz is the marker rate")
    n = t.size
    for what, arr, shape in (("grf", trial.grf, (n, 2)), ("cop", trial.cop, (n, 2)),
                             ("free_moment", trial.free_moment, (n,))):
        got = np.shape(arr)
        if got != shape:
            raise DataError(f"{name}: {what} has shape {got}, expected {shape} (frames first: "
                            f"{n} frames{', x and y' if len(shape) == 2 else ''})")
    hs = np.asarray(trial.events.heel_strike_times, float)
    half = 0.5 / rate
    outside = hs[(hs < t[0] - half) | (hs > t[-1] + half)]
    if outside.size:
        raise DataError(f"{name}: heel strike at {outside[0]:g} s is outside the trial "
                        f"({t[0]:g}-{t[-1]:g} s)")
    contact = np.asarray(trial.contact, bool)
    if contact.any():
        fy = float(np.median(np.asarray(trial.grf, float)[contact, 1]))
        if fy < 0.0:
            raise DataError(f"{name}: the vertical GRF is negative while the foot is on the "
                            f"plate (median {fy:.4g} N): it must be the force of the ground on "
                            "the foot, pushing up (y up)")


#: the least median height (m) of the hip marker above the ankle's: a leg, a child's too
#: (~0.45 m at 6 years); below it y is not up (a lab file read with the wrong up axis)
MIN_HIP_ABOVE_ANKLE_M = 0.2


def _check_facing(trial: GaitTrial, toe: np.ndarray, heel: np.ndarray,
                  names: Mapping[str, str], hip: np.ndarray, ankle: np.ndarray) -> None:
    """The subject stands on y and faces +x: the hip marker above the ankle (by
    :data:`MIN_HIP_ABOVE_ANKLE_M`, median over the frames: a Y-up file read as Z-up had run
    with no contact frame and no word) and the toe ahead of the heel (a trial walking toward
    -x had given every moment with its sign flipped)."""
    above = float(np.median(hip[:, 1] - ankle[:, 1]))
    if not above >= MIN_HIP_ABOVE_ANKLE_M:
        raise DataError(
            f"trial {trial.name!r}: the hip marker {names['hip']!r} is {above:.3g} m above the "
            f"ankle {names['ankle']!r} (median along y; a leg is {MIN_HIP_ABOVE_ANKLE_M:g} m or "
            "more): y must point up (a lab trial: check the file's up axis, \"Y\" or \"Z\")")
    ahead = float(np.median(toe[:, 0] - heel[:, 0]))
    if ahead < 0.0:
        raise DataError(
            f"trial {trial.name!r}: the toe marker {names['toe']!r} is behind the heel "
            f"{names['heel']!r} (median {ahead:.3g} m along x): the two are swapped, or the "
            "subject faces -x and the moments would come out with their signs flipped; x must "
            "point in the walking "
            "direction (a lab trial: check the file's forward axis and its sign, \"X\" or \"-X\")")


def _check_choice(value: str, choices: tuple[str, ...], what: str) -> str:
    key = str(value).strip().lower()
    if key not in choices:
        raise DataError(
            f"unknown {what} {value!r}; valid choices: " + ", ".join(repr(c) for c in choices)
        )
    return key


#: cut-offs tried by ``cutoff_hz="residual"`` (Hz)
RESIDUAL_CUTOFFS_HZ = np.arange(1.0, 15.01, 0.25)


def _residual_cutoff(
    raw: np.ndarray, *, rate_hz: float, order: int, label: str
) -> float:
    """Winter's residual analysis on each coordinate of one marker; the larger suggestion."""
    picks = [
        residual_analysis(raw[:, j], rate_hz=rate_hz, cutoffs=RESIDUAL_CUTOFFS_HZ, order=order,
                          label=f"{label}[{j}]").suggested_cutoff_hz
        for j in range(raw.shape[1])
    ]
    return float(np.nanmax(picks))


def _marker_set(
    trial: GaitTrial,
    marker_names: Mapping[str, str] | None,
    cutoff_hz: float | str | None,
    filter_order: int,
    correct_dual_pass: bool,
    chosen: dict[str, float] | None = None,
) -> tuple[dict[str, np.ndarray], dict[str, str]]:
    names = role_marker_names(marker_names)
    out: dict[str, np.ndarray] = {}
    pending: dict[float, list[tuple[str, str, np.ndarray]]] = {}  # cut-off -> markers to filter
    for role, name in names.items():
        raw = np.asarray(trial.marker(name), float)
        if raw.shape != (trial.n_frames, 2):
            raise DataError(
                f"trial {trial.name!r}: marker {name!r} has shape {raw.shape}, "
                f"expected ({trial.n_frames}, 2)"
            )
        bad = np.flatnonzero(~np.isfinite(raw).all(axis=1))
        if bad.size:
            raise DataError(
                f"trial {trial.name!r}: marker {name!r} ({role}) has NaN at frames "
                f"{bad[:8].tolist()}; fill gaps first (fccf.signal.fill_gaps)"
            )
        if cutoff_hz is None:
            out[role] = raw.copy()
        else:
            fc = cutoff_hz
            if isinstance(cutoff_hz, str):
                if cutoff_hz != "residual":
                    raise DataError(
                        f"cutoff_hz must be a number (Hz), 'residual' or None, got {cutoff_hz!r}"
                    )
                fc = _residual_cutoff(raw, rate_hz=trial.rate_hz, order=filter_order, label=name)
            if chosen is not None:
                chosen[role] = float(fc)
            pending.setdefault(float(fc), []).append((role, name, raw))
    # the markers sharing a cut-off are filtered together, (n, k, 2): one pass over the frames
    for fc, group in pending.items():
        filtered = lowpass(
            np.stack([raw for _, _, raw in group], axis=1),
            rate_hz=trial.rate_hz,
            cutoff_hz=fc,
            order=filter_order,
            correct_dual_pass=correct_dual_pass,
            label="marker(s) " + ", ".join(name for _, name, _ in group),
            padlen="half",
        )
        for k, (role, _, _) in enumerate(group):
            out[role] = filtered[:, k].copy()
    return {role: out[role] for role in names}, names


def _segment_rows(
    anthropometry: str,
    *,
    mass: float,
    sex: str,
    height: float,
    lengths: Mapping[str, float],
    heel: np.ndarray,
    toe: np.ndarray,
    met5: np.ndarray,
    age_group: str = "adult",
    child_age: int = DEFAULT_CHILD_AGE,
    elderly_source: str = DEFAULT_ELDERLY_SOURCE,
    parameters: pd.DataFrame | None = None,
) -> tuple[pd.DataFrame, dict[str, object]]:
    """Segment table (rows thigh, leg, foot) for :func:`build_human_model` and notes.

    ``heel``, ``toe``, ``met5``: mean foot-frame positions ``(d, n)`` (m) of the markers relative to
    the ankle. The model puts the foot's CoM on its heel → toe line at ``com_from_proximal_m``
    from the heel, so the foot row's length is the heel → toe marker distance and its CoM distance
    the one of the source's CoM (or its projection on that line, for Winter's foot)."""
    axis = toe - heel
    l_ht = float(np.hypot(*axis))
    if l_ht <= 0.0:
        raise DataError("foot: the heel and toe markers coincide")
    e = axis / l_ht
    notes: dict[str, object] = {}
    rows: dict[str, dict[str, float]] = {}
    if parameters is not None:
        need = {"thigh": ("mass_kg", "inertia_kgm2", "com_from_proximal_m"),
                "leg": ("mass_kg", "inertia_kgm2", "com_from_proximal_m"),
                "foot": ("mass_kg", "inertia_kgm2", "com_d_m", "com_n_m")}
        for seg, cols in need.items():
            if seg not in parameters.index:
                raise DataError(f"segment_parameters: no row {seg!r} (rows thigh, leg, foot)")
            for col in cols:
                if col not in parameters.columns:
                    raise DataError(f"segment_parameters: no column {col!r} (needed for {seg})")
                value = float(parameters.loc[seg, col])
                positive = col in ("mass_kg", "inertia_kgm2")
                if not (math.isfinite(value) and (value > 0.0 or not positive)):
                    raise DataError(
                        f"segment_parameters: {seg} {col} = {value!r} must be finite"
                        + (" and > 0" if positive else "")
                    )
        for seg in ("thigh", "leg"):
            rows[seg] = {
                "length_m": float(lengths[seg]),
                "mass_kg": float(parameters.loc[seg, "mass_kg"]),
                "com_from_proximal_m": float(parameters.loc[seg, "com_from_proximal_m"]),
                "inertia_kgm2": float(parameters.loc[seg, "inertia_kgm2"]),
            }
        # the foot's CoM given in the foot frame from the ankle, (d forward, n up)
        target = np.array(
            [float(parameters.loc["foot", "com_d_m"]), float(parameters.loc["foot", "com_n_m"])]
        )
        rel = target - heel
        rows["foot"] = {
            "length_m": l_ht,
            "mass_kg": float(parameters.loc["foot", "mass_kg"]),
            "com_from_proximal_m": float(rel @ e),
            "inertia_kgm2": float(parameters.loc["foot", "inertia_kgm2"]),
        }
        notes["foot_com_source_dn_m"] = (float(target[0]), float(target[1]))
        notes["foot_com_offset_from_heel_toe_line_m"] = float(e[0] * rel[1] - e[1] * rel[0])
        notes["source_table"] = parameters
    elif anthropometry == "winter":
        w = winter_table(
            mass=mass,
            lengths={"thigh": lengths["thigh"], "leg": lengths["leg"], "foot": lengths["foot"]},
        )
        for seg in ("thigh", "leg"):
            rows[seg] = {
                "length_m": float(w.loc[seg, "length_m"]),
                "mass_kg": float(w.loc[seg, "mass_kg"]),
                "com_from_proximal_m": float(w.loc[seg, "com_from_proximal_m"]),
                "inertia_kgm2": float(w.loc[seg, "inertia_kgm2"]),
            }
        # Winter's foot: lateral malleolus -> metatarsal head, CoM at 0.50 of that line.
        target = float(w.loc["foot", "com_fraction"]) * met5
        rel = target - heel
        c = float(rel @ e)
        offset = float(e[0] * rel[1] - e[1] * rel[0])
        rows["foot"] = {
            "length_m": l_ht,
            "mass_kg": float(w.loc["foot", "mass_kg"]),
            "com_from_proximal_m": c,
            "inertia_kgm2": float(w.loc["foot", "inertia_kgm2"]),
        }
        notes["foot_com_source_dn_m"] = (float(target[0]), float(target[1]))
        notes["foot_com_offset_from_heel_toe_line_m"] = offset
        notes["source_table"] = w
    else:
        t = segment_table(
            sex=sex, age_group=age_group, height=height, mass=mass, source=anthropometry,
            child_age=child_age, elderly_source=elderly_source,
        )
        for seg in ("thigh", "leg", "foot"):
            length = l_ht if seg == "foot" else float(lengths[seg])
            m = float(t.loc[seg, "mass_kg"])
            rows[seg] = {
                "length_m": length,
                "mass_kg": m,
                "com_from_proximal_m": float(t.loc[seg, "com_fraction"]) * length,
                "inertia_kgm2": m * (float(t.loc[seg, "rg_fraction"]) * length) ** 2,
            }
        notes["foot_com_offset_from_heel_toe_line_m"] = 0.0
        notes["source_table"] = t
    c_foot = rows["foot"]["com_from_proximal_m"]
    if not 0.0 <= c_foot <= l_ht:
        raise DataError(
            f"foot: the centre of mass ({c_foot:.4g} m from the heel along heel -> toe) is not "
            f"between the heel and toe markers ({l_ht:.4g} m apart); check the foot markers"
        )
    table = pd.DataFrame.from_dict(rows, orient="index")
    table.index.name = "segment"
    return table, notes


# ---------------------------------------------------------------------------------- pipeline
def gait_inverse_dynamics(
    trial: GaitTrial | None = None,
    *,
    anthropometry: str = "winter",
    cutoff_hz: float | str | None = 6.0,
    filter_order: int = 2,
    correct_dual_pass: bool = False,
    sex: str = "male",
    height: float = 1.70,
    body_mass_kg: float | None = None,
    marker_names: Mapping[str, str] | None = None,
    age_group: str = "adult",
    child_age: int = DEFAULT_CHILD_AGE,
    elderly_source: str = DEFAULT_ELDERLY_SOURCE,
    segment_parameters: pd.DataFrame | None = None,
    filter_edge_tolerance: float = 0.01,
) -> GaitResult:
    """Net joint moments and reaction forces of one leg over a gait trial (FCCF inverse dynamics).

    Args:
        trial: a sagittal :class:`~fccf.motion.trials.GaitTrial` with the markers of
            :data:`MARKER_ROLES` and the force plate under the leg of ``trial.side``; ``None``:
            Winter's (2009) Appendix A trial (:func:`fccf.motion.trials.load_winter_trial`), raw
            markers.
        anthropometry: ``"winter"`` (default): Winter (2009) Table 4.1 (Dempster) through
            :func:`fccf.bodies.anthropometry.winter_table`, with the thigh, leg and foot lengths
            measured from the markers (hip→knee, knee→ankle, ankle→met5, the segments Winter uses
            for this trial); ``"deleva"`` / ``"default"``:
            :func:`fccf.bodies.anthropometry.segment_table` of an adult of ``sex`` (de Leva 1996 /
            the method paper's Table 1) — its mass fractions, CoM and radius-of-gyration fractions,
            applied to the marker lengths (the foot: heel→toe).
        cutoff_hz: marker low-pass cut-off (Hz; Winter's 6 Hz); ``"residual"``: chosen per marker by
            Winter's residual analysis (:func:`fccf.motion.signal.residual_analysis` on each
            coordinate over :data:`RESIDUAL_CUTOFFS_HZ`, the larger suggestion; reported in
            ``settings["cutoff_hz_by_marker"]``); ``None``: markers used as given
            (already filtered).
        filter_order: order of each pass of the zero-lag Butterworth (2: the paper's).
        correct_dual_pass: raise the markers' filter design cut-off so that the overall -3 dB
            point is ``cutoff_hz`` (:func:`fccf.motion.signal.lowpass`); default False: the
            cut-off is the design cut-off of each pass.
        sex: ``"male"`` (default) or ``"female"``, for ``"deleva"``/``"default"`` only. Winter does
            not give his subject's sex in the Appendix A data; male is an assumption.
        height: body height (m) passed to ``segment_table`` for ``"deleva"``/``"default"``
            (default 1.70 m, an assumption for Winter's subject). The segment lengths are measured
            from the markers, so the height does not change the result.
        body_mass_kg: body mass (kg); default ``trial.body_mass_kg`` (56.7 kg for Winter's).
        marker_names: role -> trial marker name, for trials whose markers are named otherwise
            (e.g. ``{"hip": "R.ASIS", ...}``); the roles are :data:`MARKER_ROLES`; a role not
            named keeps its default name (:func:`role_marker_names`).
        age_group: ``"adult"`` (default), ``"child"`` or ``"elderly"``: the age group of
            ``segment_table`` for ``"deleva"``/``"default"`` (Winter's table is adult only).
        child_age: age (years: 6, 12 or 15) of the child mass table (``age_group="child"``;
            default 12); elderly_source: ``"pavol2002"`` (default) or ``"jensen1994"``, the
            elderly mass table (``age_group="elderly"``); both passed to ``segment_table``.
        segment_parameters: instead of a table, the segments' own parameters (e.g. from an OpenSim
            model, :func:`fccf.gait.lab.segment_parameters_from_osim`): rows ``thigh, leg, foot``
            with ``mass_kg`` (kg), ``inertia_kgm2`` (kg·m², about the CoM); thigh and leg
            ``com_from_proximal_m`` (m from the hip / knee along the segment axis); foot
            ``com_d_m, com_n_m`` (m, the CoM in the foot frame from the ankle: forward along the
            heel → toe line, up). Lengths still come from the markers; ``anthropometry`` is
            then ignored.
        filter_edge_tolerance: share of the filter's acceleration kernel that may reach into the
            padding before a frame is flagged as ``filter_edge``
            (:func:`fccf.motion.signal.filter_edge_frames`; default 1 %).

    Returns:
        :class:`GaitResult`; moments extensor (hip, knee) / plantarflexor (ankle) positive.

    Raises:
        DataError: unknown choice, missing body mass, missing/NaN markers, bad foot markers, too
            few frames for the filter; times not increasing or not in step with ``rate_hz``
            (a unit slip), GRF/CoP/free moment not of the trial's frames, a heel strike outside
            the trial, a vertical GRF pushing down, a subject facing -x (toe behind heel).
    """
    if trial is None:
        trial = load_winter_trial()
    _check_trial(trial)
    anthropometry = _check_choice(anthropometry, ANTHROPOMETRY_CHOICES, "anthropometry")
    sex = _check_choice(sex, ("female", "male"), "sex")
    age_group = _check_choice(age_group, ("child", "adult", "elderly"), "age group")
    if age_group != "adult" and anthropometry == "winter" and segment_parameters is None:
        raise DataError(
            f"anthropometry 'winter' is an adult table; age group {age_group!r} needs "
            "anthropometry 'default' or 'deleva'"
        )
    mass = trial.body_mass_kg if body_mass_kg is None else body_mass_kg
    if mass is None or not (math.isfinite(float(mass)) and float(mass) > 0.0):
        raise DataError(
            f"trial {trial.name!r}: body mass unknown or invalid ({mass!r}); give body_mass_kg (kg)"
        )
    mass = float(mass)
    side = _check_choice(trial.side, ("right", "left"), "trial side")
    s = "_r" if side == "right" else "_l"
    thigh, leg, foot = f"thigh{s}", f"leg{s}", f"foot{s}"

    chosen_cutoffs: dict[str, float] = {}
    mk, names = _marker_set(
        trial, marker_names, cutoff_hz, filter_order, bool(correct_dual_pass), chosen_cutoffs
    )
    _check_facing(trial, mk["toe"], mk["heel"], names, mk["hip"], mk["ankle"])
    hip, knee, ankle = mk["hip"], mk["knee"], mk["ankle"]
    contact = np.asarray(trial.contact, bool)
    n_edge = 0
    if cutoff_hz is not None:
        # the lowest cut-off has the longest kernel (per-marker cut-offs of "residual")
        fc_min = min(chosen_cutoffs.values()) if chosen_cutoffs else float(cutoff_hz)
        n_edge = filter_edge_frames(rate_hz=trial.rate_hz, cutoff_hz=fc_min, order=filter_order,
                                    correct_dual_pass=bool(correct_dual_pass), derivative=2,
                                    tolerance=filter_edge_tolerance)

    # ---- segment axes from the markers
    a_thigh = _direction_angle(knee - hip)  # thigh u: hip -> knee
    a_leg = _direction_angle(ankle - knee)  # leg u: knee -> ankle
    a_am = _direction_angle(mk["met5"] - ankle)  # Winter's foot line: malleolus -> met5
    a_ht = _direction_angle(mk["toe"] - mk["heel"])
    frames = contact if contact.any() else np.ones(trial.n_frames, bool)
    beta = float(np.median(_wrap(a_ht - a_am)[frames]))
    a_foot = a_am + beta  # foot u: the heel -> toe direction of the flat foot, fixed to ankle-met5
    uf = np.stack([np.cos(a_foot), np.sin(a_foot)], axis=1)
    nf = np.stack([-uf[:, 1], uf[:, 0]], axis=1)

    def foot_local(p: np.ndarray) -> np.ndarray:
        d = p - ankle
        return np.array([np.mean(np.sum(d * uf, axis=1)), np.mean(np.sum(d * nf, axis=1))])

    heel_dn, toe_dn, met5_dn = foot_local(mk["heel"]), foot_local(mk["toe"]), foot_local(mk["met5"])
    lengths = {
        "thigh": float(np.mean(np.linalg.norm(knee - hip, axis=1))),
        "leg": float(np.mean(np.linalg.norm(ankle - knee, axis=1))),
        "foot": float(np.mean(np.linalg.norm(mk["met5"] - ankle, axis=1))),
    }

    table, notes = _segment_rows(
        anthropometry, mass=mass, sex=sex, height=height, lengths=lengths,
        heel=heel_dn, toe=toe_dn, met5=met5_dn, age_group=age_group, child_age=child_age,
        elderly_source=elderly_source, parameters=segment_parameters,
    )
    foot_points = {"heel": tuple(heel_dn), "toe": tuple(toe_dn), "met5": tuple(met5_dn)}
    if "foot_com_source_dn_m" in notes:
        # Winter's foot CoM: on the malleolus -> met5 line, 1.8 cm off the heel -> toe line
        foot_points["com"] = tuple(notes["foot_com_source_dn_m"])
    hm = build_human_model(
        table, segments=[thigh, leg, foot], name=f"gait_{side}_leg", landmarks={foot: foot_points}
    )

    # ---- drive the model: hip point, thigh absolute angle, knee and ankle anatomical angles
    t_dyn, time_basis = _dynamics_time(trial)
    knee_flexion = -_wrap(a_leg - a_thigh)  # knee: sign -1, offset 0
    ankle_dorsi = _wrap(a_foot - a_leg - np.pi / 2)  # ankle: sign +1, offset pi/2
    set_motion(
        hm,
        time=t_dyn,
        root_position=hip,
        root_angle=a_thigh,
        joint_angles={f"knee{s}": knee_flexion, f"ankle{s}": ankle_dorsi},
    )
    kin = analyse_kinematics(hm.model, t_dyn)

    # ---- ground reaction at the CoP (zero force at a finite dummy point in swing)
    grf = np.where(contact[:, None], np.asarray(trial.grf, float), 0.0)
    cop = np.where(contact[:, None], np.nan_to_num(np.asarray(trial.cop, float)), ankle)
    free = np.where(contact, np.asarray(trial.free_moment, float), 0.0)
    loads = [
        GlobalPointForce(foot, position=cop, force=grf, name="ground_reaction"),
        PureMoment(foot, moment=free, name="free_moment"),
    ]
    idr = inverse_dynamics(hm.model, kin.q, kin.qd, kin.qdd, t_dyn, loads=loads, kinematics=kin)

    # ---- clinical moments. driver_moments[...] is the CCW moment the driver applies to its
    # distal body (seen from the right, facing +x):
    #  * root_angle on the thigh = moment of the pelvis on the thigh about the hip (the root point
    #    driver at the hip carries the hip force and no moment about it); CCW swings the thigh
    #    forward = flexor, so the extensor moment is its negative;
    #  * knee driver on the leg: CCW swings the leg forward relative to the thigh = knee extension;
    #  * ankle driver on the foot: CCW lifts the toes = dorsiflexor, plantarflexor is its negative.
    hip_m = -idr.driver_moments["root_angle"]
    knee_m = idr.driver_moments[f"knee{s}"].copy()
    ankle_m = -idr.driver_moments[f"ankle{s}"]

    q = kin.q
    uq = q[:, hm.model.q_slice(thigh)][:, 2:4]
    hip_f = idr.driver_forces["root_position"]
    hip_local = np.stack(
        [np.sum(hip_f * uq, axis=1), -hip_f[:, 0] * uq[:, 1] + hip_f[:, 1] * uq[:, 0]], axis=1
    )
    rk, ra = idr.reactions[f"knee{s}_joint"], idr.reactions[f"ankle{s}_joint"]
    reactions = {
        "hip": JointForce("hip", "pelvis", thigh, hip_f, hip_local),
        "knee": JointForce("knee", thigh, leg, rk.force_on_j, rk.force_on_j_local),
        "ankle": JointForce("ankle", leg, foot, ra.force_on_j, ra.force_on_j_local),
    }

    anat = hm.joint_angles(q)
    angles = pd.DataFrame(
        {
            "thigh_angle": _wrap(hm.model.body_angle(q, thigh) + np.pi / 2),
            "knee_flexion": anat[f"knee{s}"].to_numpy(),
            "ankle_dorsiflexion": anat[f"ankle{s}"].to_numpy(),
        },
        index=pd.RangeIndex(trial.n_frames, name="frame"),
    )

    hs = np.asarray(trial.events.heel_strike_times, float)
    if hs.size >= 2:
        pct = stride_percent(trial.time, heel_strike_times=hs, extrapolate=True)
    else:
        logger.warning("trial %r: fewer than 2 heel strikes; stride_pct is NaN", trial.name)
        pct = np.full(trial.n_frames, np.nan)

    settings: dict[str, object] = {
        "anthropometry": anthropometry if segment_parameters is None else "segment_parameters",
        "age_group": age_group if segment_parameters is None else None,
        "mass_table": (mass_table_text(age_group, child_age, elderly_source)
                       if segment_parameters is None and anthropometry != "winter" else None),
        "cutoff_hz": cutoff_hz,
        "cutoff_hz_by_marker": chosen_cutoffs,
        "filter_order": int(filter_order),
        "correct_dual_pass": bool(correct_dual_pass),
        "filter_padding": (None if cutoff_hz is None else
                           "point reflection over half the record (OpenSim InverseDynamicsTool)"),
        "filter_edge_frames": int(n_edge),
        "filter_edge_tolerance": float(filter_edge_tolerance),
        "sex": sex if anthropometry != "winter" else None,
        "height_m": float(height) if anthropometry != "winter" else None,
        "marker_names": names,
        "segment_lengths_m": lengths,
        "foot_axis_offset_rad": beta,
        "foot_landmarks_dn_m": {
            "heel": tuple(map(float, heel_dn)),
            "toe": tuple(map(float, toe_dn)),
            "met5": tuple(map(float, met5_dn)),
        },
        "dynamics_time": time_basis,
        # what loading decided about the trial's data (GaitTrial.notices: gap fills)
        "trial_notices": [dict(n) for n in getattr(trial, "notices", ())],
        "max_position_residual": kin.max_position_residual,
        "inverse_dynamics_residual": idr.residual,
        **notes,
    }
    return GaitResult(
        time_s=np.asarray(trial.time, float).copy(),
        stride_pct=pct,
        hip_Nm=hip_m,
        knee_Nm=knee_m,
        ankle_Nm=ankle_m,
        support_Nm=hip_m + knee_m + ankle_m,
        body_mass_kg=mass,
        reactions=reactions,
        joint_angles=angles,
        grf=grf,
        cop=cop,
        contact=contact,
        kinematics=kin,
        inverse=idr,
        model=hm,
        table=table,
        trial=trial,
        markers_filtered=mk,
        settings=settings,
        filter_edge=filter_edge_mask(trial.n_frames, n_edge),
    )


def run_default_gait(out_dir: str | os.PathLike[str], **kwargs) -> GaitResult:
    """Analyse Winter's (2009) trial and write ``joint_moments.csv`` (per frame),
    ``joint_moments_stride.csv`` (0–100 % stride) and ``joint_moments.png`` to ``out_dir``
    (created if needed). ``kwargs`` go to :func:`gait_inverse_dynamics`. Returns the
    :class:`GaitResult`."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    result = gait_inverse_dynamics(None, **kwargs)
    result.write_csv(out / "joint_moments.csv")
    per_stride = result.per_stride()
    atomic_write(out / "joint_moments_stride.csv",
                 lambda tmp: per_stride.to_csv(tmp, index=False, float_format="%.10g"))
    result.plot(out / "joint_moments.png")
    logger.info("wrote %s and %s", out / "joint_moments.csv", out / "joint_moments.png")
    return result
