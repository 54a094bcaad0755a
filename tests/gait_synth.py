"""Synthetic sagittal walking trial with known joint moments (for ``test_gait_roundtrip.py``).

Everything here is analytic: smooth periodic kinematics (Fourier series), a closed-form forward
kinematics of the three-segment right leg with exact first and second time derivatives, a smooth
ground reaction under the foot, and writers for the OpenSim files (``.trc`` markers in mm, GRF
``.mot``). The test builds the ground-truth ``fccf`` model from the same numbers, computes the true
moments twice (``fccf.engine.inverse.inverse_dynamics`` with analytic drivers, and an independent
Newton–Euler recursion on :class:`LegKinematics`) and feeds the files to the user-file pipeline.

The leg, seen from the subject's right (x forward, y up; angles CCW positive)::

            H  hip (root point; thigh reference origin)
            |\\
            | \\  thigh, length L1, u1 = H -> K, phi1 = -pi/2 + thigh_angle
            |  \\
            |   K  knee (thigh at d = L1; leg reference origin)
            |   |
            |   |  leg, length L2, u2 = K -> A, phi2 = phi1 - knee_flexion
            |   |
            |   A  ankle (leg at d = L2; foot reference origin)
            |  / \\___________
            | o   c     m     \\    foot: u3 = heel -> toe direction,
            |h_______________ t     phi3 = phi2 + pi/2 + ankle_dorsiflexion
            .         CoP ->            h heel, m met5, t toe, c CoM = A + (m - A)/2 (Winter)

Segment coordinates ``(d, n)`` as in ``docs/conventions.md``: ``d`` along ``u`` from the reference
origin, ``n`` along ``u⊥`` (thigh/leg: anterior; foot: up). A point ``P = O + d u + n u⊥`` has

    dP/dt   = dO/dt + phi' (d u⊥ - n u)
    d²P/dt² = d²O/dt² + phi'' (d u⊥ - n u) - phi'² (d u + n u⊥)

since ``du/dt = phi' u⊥`` and ``du⊥/dt = -phi' u``; the knee and ankle are such points of the thigh
and leg, which chains the three segments from the hip trajectory.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from scipy.interpolate import CubicSpline

# ----------------------------------------------------------------------------------- constants
BODY_MASS_KG = 70.0
GRAVITY = 9.81
BW_N = BODY_MASS_KG * GRAVITY

RATE_HZ = 100.0  # markers
GRF_RATE_HZ = 1000.0  # force plate
DURATION_S = 1.40  # 141 marker frames
STRIDE_S = 1.20  # stride period
HS_S = 0.10  # first heel strike; the second at HS_S + STRIDE_S = 1.30 s
STANCE_FRACTION = 0.60  # toe-off at 60 % of the stride (t = 0.82 s)
STANCE_S = STANCE_FRACTION * STRIDE_S

THIGH_L = 0.42  # hip -> knee, m
LEG_L = 0.43  # knee -> ankle, m
#: foot landmarks (d forward, n up from the ankle joint centre), m. Heel and toe share n, so the
#: foot axis u (heel -> toe) is the model's foot axis and the pipeline's (docs/gait.md item 3).
FOOT_DN: dict[str, tuple[float, float]] = {
    "heel": (-0.055, -0.055),
    "toe": (0.165, -0.055),
    "met5": (0.105, -0.065),
}
FOOT_L = float(np.hypot(*FOOT_DN["met5"]))  # Winter's foot: lateral malleolus -> met5
#: Winter's foot CoM: midway along ankle -> met5 (Table 4.1 CoM fraction 0.50)
FOOT_COM_DN = (0.5 * FOOT_DN["met5"][0], 0.5 * FOOT_DN["met5"][1])

#: Winter (2009) Table 4.1 (Dempster): mass fraction, CoM fraction from proximal, radius of
#: gyration about the CoM / segment length. Typed in here so that the Newton–Euler check does not
#: depend on the package's table (the test asserts the table agrees).
WINTER_41 = {
    "thigh": (0.100, 0.433, 0.323),
    "leg": (0.0465, 0.433, 0.302),
    "foot": (0.0145, 0.50, 0.475),
}

#: marker file labels of the pipeline's roles (deliberately not the role names) and their constant
#: lateral (Z, to the right) offsets in mm; ``Sternum`` is an extra marker the pipeline ignores.
MARKER_LABELS: dict[str, str] = {
    "hip": "R.GTR",
    "knee": "R.Knee",
    "ankle": "R.Ankle",
    "heel": "R.Heel",
    "toe": "R.Toe",
    "met5": "R.MT5",
}
MARKER_Z_MM: dict[str, float] = {
    "R.GTR": 95.0,
    "R.Knee": 85.0,
    "R.Ankle": 70.0,
    "R.Heel": 60.0,
    "R.Toe": 45.0,
    "R.MT5": 80.0,
    "Sternum": 0.0,
}


def marker_times() -> np.ndarray:
    """``(141,)`` s, ``i / 100``."""
    return np.arange(int(round(DURATION_S * RATE_HZ)) + 1) / RATE_HZ


def grf_times() -> np.ndarray:
    """``(1401,)`` s, ``i / 1000`` (every 10th sample coincides with a marker frame)."""
    return np.arange(int(round(DURATION_S * GRF_RATE_HZ)) + 1) / GRF_RATE_HZ


# ----------------------------------------------------------------------------------- Fourier
@dataclass(frozen=True)
class Fourier:
    """``f(t) = mean + sum_k a_k cos(k w tau) + b_k sin(k w tau)``, ``tau = t - t0``,
    ``w = 2 pi / period``, with exact derivatives ``order`` 0, 1, 2."""

    mean: float
    a: tuple[float, ...]
    b: tuple[float, ...]
    period: float
    t0: float = 0.0

    def __call__(self, t: np.ndarray, order: int = 0) -> np.ndarray:
        t = np.atleast_1d(np.asarray(t, float))
        w = 2.0 * np.pi / self.period
        k = np.arange(1, len(self.a) + 1)
        ph = np.outer(t - self.t0, k * w)
        c, s = np.cos(ph), np.sin(ph)
        a, b, kw = np.asarray(self.a), np.asarray(self.b), k * w
        if order == 0:
            return self.mean + c @ a + s @ b
        if order == 1:
            return (-s * kw) @ a + (c * kw) @ b
        if order == 2:
            return (-c * kw**2) @ a + (-s * kw**2) @ b
        raise ValueError(order)


def fit_fourier(
    keypoints: list[tuple[float, float]], *, n_harmonics: int, period: float, t0: float,
    scale: float = 1.0,
) -> Fourier:
    """Fourier series (``n_harmonics``) of the periodic cubic spline through ``keypoints``
    ``(fraction of the period in [0, 1), value)``, values multiplied by ``scale``.

    The keypoints are just a readable way to give realistic curves; the series (not the spline)
    is the ground truth, so its derivatives are exact. Coefficients by the DFT of 2048 samples of
    the spline over one period (exact for a band-limited series, deterministic)."""
    p = np.array([k[0] for k in keypoints] + [1.0])
    v = np.array([k[1] for k in keypoints] + [keypoints[0][1]]) * scale
    spline = CubicSpline(p, v, bc_type="periodic")
    m = 2048
    x = spline(np.arange(m) / m)
    c = np.fft.rfft(x) / m
    a = tuple(float(2.0 * c[k].real) for k in range(1, n_harmonics + 1))
    b = tuple(float(-2.0 * c[k].imag) for k in range(1, n_harmonics + 1))
    return Fourier(float(c[0].real), a, b, period, t0)


DEG = np.pi / 180.0
N_HARMONICS = 6  # highest harmonic 6 / 1.2 s = 5 Hz

#: Keypoints (fraction of the stride from heel strike, degrees), shaped after typical sagittal
#: walking curves (Winter 2009, ch. 4 / Perry): thigh angle from the downward vertical (+ knee
#: forward), knee flexion, ankle dorsiflexion.
THIGH_KEYS = [(0.0, 22.0), (0.10, 20.0), (0.30, 6.0), (0.50, -10.0), (0.60, -6.0),
              (0.75, 14.0), (0.87, 25.0)]
KNEE_KEYS = [(0.0, 4.0), (0.14, 17.0), (0.38, 5.0), (0.50, 10.0), (0.60, 38.0), (0.72, 62.0),
             (0.85, 35.0), (0.95, 6.0)]
ANKLE_KEYS = [(0.0, 0.0), (0.07, -6.0), (0.40, 9.0), (0.50, 9.0), (0.62, -17.0), (0.72, -6.0),
              (0.85, 1.0), (0.95, 0.0)]


@dataclass(frozen=True)
class LegKinematics:
    """The ground-truth motion: hip path and three angles, all with exact derivatives.

    Hip: ``x = x0 + v (t - t_HS) + 0.012 sin(4 pi p)``, ``y = y0 - 0.02 cos(4 pi p)``, ``p`` the
    stride phase (1.3 m/s forward, two vertical oscillations of ±2 cm per stride, lowest at the
    heel strikes). Angles: the Fourier fits of the keypoints above."""

    thigh: Fourier
    knee: Fourier
    ankle: Fourier
    speed: float = 1.3
    x0: float = 0.30
    y0: float = 0.885

    def hip(self, t: np.ndarray, order: int = 0) -> np.ndarray:
        """``(n, 2)`` m, m/s or m/s²."""
        t = np.atleast_1d(np.asarray(t, float))
        w = 4.0 * np.pi / STRIDE_S
        ph = w * (t - HS_S)
        if order == 0:
            x = self.x0 + self.speed * (t - HS_S) + 0.012 * np.sin(ph)
            y = self.y0 - 0.02 * np.cos(ph)
        elif order == 1:
            x = self.speed + 0.012 * w * np.cos(ph)
            y = 0.02 * w * np.sin(ph)
        else:
            x = -0.012 * w**2 * np.sin(ph)
            y = 0.02 * w**2 * np.cos(ph)
        return np.stack([x, y], axis=1)

    def segment_angles(self, t: np.ndarray, order: int = 0) -> dict[str, np.ndarray]:
        """Absolute angles (CCW from +x) of the segments' u axes, or their derivatives."""
        off = (1.0 if order == 0 else 0.0) * np.pi / 2
        phi1 = -off + self.thigh(t, order)
        phi2 = phi1 - self.knee(t, order)
        phi3 = phi2 + off + self.ankle(t, order)
        return {"thigh": phi1, "leg": phi2, "foot": phi3}

    def frames(self, t: np.ndarray) -> dict[str, dict[str, np.ndarray]]:
        """Per segment: origin ``O, dO, ddO`` (n, 2), angle ``phi, dphi, ddphi`` (n,)."""
        ang = [self.segment_angles(t, k) for k in range(3)]
        out: dict[str, dict[str, np.ndarray]] = {}
        origin = [self.hip(t, k) for k in range(3)]
        for seg, length in (("thigh", THIGH_L), ("leg", LEG_L), ("foot", None)):
            fr = {"O": origin[0], "dO": origin[1], "ddO": origin[2],
                  "phi": ang[0][seg], "dphi": ang[1][seg], "ddphi": ang[2][seg]}
            out[seg] = fr
            if length is not None:  # the next origin: the distal joint, (d, n) = (L, 0)
                origin = list(point_kinematics(fr, (length, 0.0)))
        return out


def point_kinematics(
    fr: Mapping[str, np.ndarray], dn: tuple[float, float]
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Position, velocity, acceleration ``(n, 2)`` of the point ``dn`` of a segment frame."""
    d, n = dn
    phi, w, al = fr["phi"], fr["dphi"], fr["ddphi"]
    u = np.stack([np.cos(phi), np.sin(phi)], axis=1)
    up = np.stack([-u[:, 1], u[:, 0]], axis=1)
    r = d * u + n * up  # O -> P
    rp = d * up - n * u  # rotated +90°
    pos = fr["O"] + r
    vel = fr["dO"] + w[:, None] * rp
    acc = fr["ddO"] + al[:, None] * rp - (w**2)[:, None] * r
    return pos, vel, acc


def default_kinematics() -> LegKinematics:
    """The ground-truth motion used by the test."""
    kw = {"n_harmonics": N_HARMONICS, "period": STRIDE_S, "t0": HS_S, "scale": DEG}
    return LegKinematics(
        thigh=fit_fourier(THIGH_KEYS, **kw),
        knee=fit_fourier(KNEE_KEYS, **kw),
        ankle=fit_fourier(ANKLE_KEYS, **kw),
    )


# ----------------------------------------------------------------------------------- GRF
def stance_phase(t: np.ndarray) -> np.ndarray:
    """``s`` in (0, 1) during stance (0 at heel strike, 1 at toe-off), NaN in swing. The event
    instants themselves (a frame at t = 0.10, 0.82, 1.30 s) are swing: the force is 0 there,
    and a 1e-9 margin keeps rounding of ``t - HS_S`` from making them a stance frame with a
    force of 1e-12 N."""
    t = np.atleast_1d(np.asarray(t, float))
    s = np.mod(t - HS_S, STRIDE_S) / STANCE_S
    return np.where((s > 1e-9) & (s < 1.0 - 1e-9), s, np.nan)


@dataclass(frozen=True)
class GroundReaction:
    """The ground force on the right foot at times ``t`` (global x, y; N) and its point (m).

    ``force``/``cop`` are 0 / NaN in swing; ``fz`` (mediolateral) and ``torque_y`` (free moment
    about the vertical) are out-of-plane values written to the file only (they must be ignored)."""

    force: np.ndarray
    cop: np.ndarray
    fz: np.ndarray
    torque_y: np.ndarray
    stance: np.ndarray


def ground_reaction(kin: LegKinematics, t: np.ndarray) -> GroundReaction:
    """Smooth synthetic GRF during stance (``s`` = stance phase in [0, 1]):

    * vertical ``Fy = BW (1.15 sin(pi s) + 0.40 sin(3 pi s))``: a double hump, peaks ≈ 1.09 BW
      near s = 0.26 and 0.74, trough 0.75 BW at mid-stance, zero at heel strike and toe-off with a
      slope steep enough (7.4 BW per stance) that every 100 Hz frame inside stance carries more
      than the 20 N contact threshold;
    * anterior–posterior ``Fx = BW (-0.17 sin(2 pi s) + 0.03 sin(pi s))``: braking (≈ -0.15 BW)
      then propulsion (≈ +0.19 BW);
    * CoP on the foot's plantar heel -> toe line at the fraction
      ``0.02 + 0.83 (s - sin(2 pi s) / (2 pi))`` from the heel: heel to just behind the toe,
      monotonic; a point fixed to the moving foot, so the true moment arms are well defined
      whatever the (not floor-constrained) foot does.
    """
    s = stance_phase(t)
    stance = np.isfinite(s)
    sz = np.where(stance, s, 0.0)
    fy = BW_N * (1.15 * np.sin(np.pi * sz) + 0.40 * np.sin(3 * np.pi * sz))
    fx = BW_N * (-0.17 * np.sin(2 * np.pi * sz) + 0.03 * np.sin(np.pi * sz))
    frac = 0.02 + 0.83 * (sz - np.sin(2 * np.pi * sz) / (2 * np.pi))
    fr = kin.frames(t)["foot"]
    heel = point_kinematics(fr, FOOT_DN["heel"])[0]
    toe = point_kinematics(fr, FOOT_DN["toe"])[0]
    cop = heel + frac[:, None] * (toe - heel)
    force = np.where(stance[:, None], np.stack([fx, fy], axis=1), 0.0)
    cop = np.where(stance[:, None], cop, np.nan)
    fz = np.where(stance, 0.05 * BW_N * np.sin(np.pi * sz), 0.0)
    torque_y = np.where(stance, 4.0 * np.sin(2 * np.pi * sz), 0.0)
    return GroundReaction(force, cop, fz, torque_y, stance)


# ----------------------------------------------------------------------------------- files
def write_trc(
    path: Path, time: np.ndarray, markers_m: Mapping[str, np.ndarray], *, rate_hz: float,
    z_mm: Mapping[str, float],
) -> Path:
    """OpenSim ``.trc`` as ``tests/data/subject01_walk_30frames.trc``: tab separated, 5 header
    lines, a blank line, rows ``Frame# Time X1 Y1 Z1 ...``; X forward, Y up (the sagittal x, y in
    mm), Z = the marker's constant lateral offset (mm)."""
    names = list(markers_m)
    n = len(time)
    lines = [
        f"PathFileType\t4\t(X/Y/Z)\t{path.name}",
        "DataRate\tCameraRate\tNumFrames\tNumMarkers\tUnits\tOrigDataRate\t"
        "OrigDataStartFrame\tOrigNumFrames",
        f"{rate_hz:.2f}\t{rate_hz:.2f}\t{n}\t{len(names)}\tmm\t{rate_hz:.2f}\t1\t{n}",
        "Frame#\tTime\t" + "".join(f"{m}\t\t\t" for m in names),
        "\t\t" + "".join(f"X{k}\tY{k}\tZ{k}\t" for k in range(1, len(names) + 1)),
        "",
    ]
    for i in range(n):
        cells = [str(i + 1), f"{time[i]:.6f}"]
        for m in names:
            x, y = 1000.0 * markers_m[m][i]
            cells += [f"{x:.6f}", f"{y:.6f}", f"{z_mm[m]:.6f}"]
        lines.append("\t".join(cells))
    path.write_text("\n".join(lines) + "\n", encoding="utf-8")
    return path


def write_grf_mot(path: Path, time: np.ndarray, columns: Mapping[str, np.ndarray]) -> Path:
    """OpenSim GRF ``.mot`` as ``tests/data/subject01_walk_grf_300rows.mot``: name, version,
    nRows, nColumns, inDegrees, endheader, the labels, tab-separated rows (``%.10g``)."""
    labels = ["time", *columns]
    data = np.column_stack([time, *[np.asarray(columns[c], float) for c in columns]])
    lines = [path.stem, "version=1", f"nRows={len(time)}", f"nColumns={len(labels)}",
             "inDegrees=yes", "endheader", "\t".join(labels)]
    lines += ["\t".join(f"{v:.10g}" for v in row) for row in data]
    path.write_text("\n".join(lines) + "\n", encoding="utf-8")
    return path



def write_winter_grf(path: Path, w) -> Path:
    """Winter's plate (``w``: :func:`fccf.motion.trials.load_winter_trial`) as a GRF ``.mot``:
    his sagittal force, CoP (0 in swing) and free moment; the other columns 0."""
    z = np.zeros(len(w.time))
    return write_grf_mot(path, w.time, {
        "ground_force_vx": w.grf[:, 0], "ground_force_vy": w.grf[:, 1], "ground_force_vz": z,
        "ground_force_px": np.nan_to_num(w.cop[:, 0]), "ground_force_py": z,
        "ground_force_pz": z, "ground_torque_x": z, "ground_torque_y": z,
        "ground_torque_z": w.free_moment})


def file_lines(path: Path) -> list[str]:
    """The lines of a text file (split on ``\\n``: a last empty item when it ends with one)."""
    return path.read_text().split("\n")


def with_cell(lines: list[str], line_no: int, column: int, text: str) -> list[str]:
    """``lines`` with the tab-separated cell ``column`` (0-based) of line ``line_no`` (1-based)
    replaced by ``text``."""
    out = list(lines)
    cells = out[line_no - 1].split("\t")
    cells[column] = text
    out[line_no - 1] = "\t".join(cells)
    return out


def write_lines(path: Path, lines: list[str]) -> Path:
    """``lines`` joined by ``\\n`` into ``path``."""
    path.write_text("\n".join(lines))
    return path

def grf_columns(kin: LegKinematics, t: np.ndarray) -> dict[str, np.ndarray]:
    """Columns of the GRF file at times ``t``: plate 0 = the right foot (the synthetic GRF; in
    swing force, point and torque written as 0, as OpenSim files do), plate ``1_`` = a left foot
    half a stride later (a distractor: only plate 0 is read). Global axes X forward, Y up, Z
    right; the CoP's Z is a constant 0.08 m."""
    right = ground_reaction(kin, t)
    left = ground_reaction(kin, t - STRIDE_S / 2)
    cols: dict[str, np.ndarray] = {}
    for prefix, g, z in (("", right, 0.08), ("1_", left, -0.08)):
        cop = np.nan_to_num(g.cop)
        if prefix == "1_":
            cop = cop + np.array([0.5 * 1.3 * STRIDE_S, 0.0])  # half a stride ahead
            cop[~g.stance] = 0.0
        cols[f"{prefix}ground_force_vx"] = g.force[:, 0]
        cols[f"{prefix}ground_force_vy"] = g.force[:, 1]
        cols[f"{prefix}ground_force_vz"] = g.fz
        cols[f"{prefix}ground_force_px"] = cop[:, 0]
        cols[f"{prefix}ground_force_py"] = cop[:, 1]
        cols[f"{prefix}ground_force_pz"] = np.where(g.stance, z, 0.0)
    for prefix, g in (("", right), ("1_", left)):
        cols[f"{prefix}ground_torque_x"] = np.zeros(len(t))
        cols[f"{prefix}ground_torque_y"] = g.torque_y
        cols[f"{prefix}ground_torque_z"] = np.zeros(len(t))
    return cols
