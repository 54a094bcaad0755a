"""OpenSim as an independent reference for the FCCF inverse dynamics: right hip, knee, ankle.

OpenSim 4.6's InverseDynamicsTool is run on the Gait10dof18musc walking trial (model
``subject01_scaled.osim``, IK coordinates ``subject01_walk_IK.mot`` low-passed at 6 Hz as in
``walk_Setup_ID.xml``, both feet's GRF from ``subject01_walk_grf.xml``, muscles excluded). The
same right-leg moments are then computed with ``fccf``: a planar 3-body leg (thigh = femur_r,
leg = tibia_r, foot = talus_r + calcn_r + toes_r welded) built with
:func:`fccf.bodies.human.build_human_model` from the OpenSim bodies' masses, centres of mass and
Izz, driven by the hip joint centre path and the femur's absolute angle (from the pelvis
coordinates and hip_flexion_r) and by knee_angle_r and ankle_angle_r, loaded by the right plate's
force at its centre of pressure and its free moment about z.

OpenSim's knee is a CustomJoint whose tibia origin moves on the femur with the knee angle
(spline functions); the FCCF revolute has a fixed point, placed where OpenSim's knee centre is at
knee angle ``Q_REF_KNEE`` = 0. To separate that approximation from the engine, OpenSim is also run
on a copy of the model whose knee translations are frozen at the same angle ("OpenSim fixed knee"),
and the FCCF knee moment is also reported with the moving-knee generalized-force term
``F · ∂p/∂q`` added from the FCCF knee reaction (``"fccf + F·dp/dq"``).

Comparisons (RMS difference, RMS in % of the peak and largest difference, over the full right
stance and over the whole trial):

* ``fccf vs OpenSim fixed knee``: FCCF fed OpenSim's own kinematics (its filtered storage and GCV
  quintic splines: q, q̇, q̈ at the frame times) vs OpenSim with the same mechanics — the engine;
* ``fccf splines`` / ``fccf filter`` vs OpenSim fixed knee: FCCF driven by OpenSim's filtered
  samples through its own quintic splines (``fccf.bodies.human.set_motion``) / by the raw IK
  coordinates filtered with ``fccf.motion.signal.lowpass`` (3rd order, 6 Hz, no dual-pass
  correction: OpenSim's ``Signal::LowpassIIR`` design) and splined by FCCF — the processing;
* ``fccf vs OpenSim`` (the comparison asked for), ``fccf + F·dp/dq vs OpenSim`` and ``OpenSim
  fixed knee vs OpenSim`` — the moving knee.

Writes ``benchmarks/out/opensim_id.json``, ``benchmarks/out/opensim_id_comparison.png`` and the
CI fixture ``tests/data/opensim/`` (``leg_segments.csv``, ``knee_r_translation.csv``,
``right_stance_frames.csv``: 20 frames of the right stance with every input fed to FCCF and
OpenSim's moments; see its SOURCES.md), unless ``--no-fixture``. ``--q-ref Q`` puts the FCCF knee
point (and the frozen OpenSim knee) at the knee centre of knee angle ``Q`` rad instead (outputs
suffixed ``_qref<Q>``, no fixture). Numbers and discussion: ``docs/opensim.md``.

The FCCF leg and its drive (:func:`fccf_leg`, :func:`drive_with_derivatives`,
:func:`fccf_moments`, :func:`moving_knee_term`) are built here only: ``tests/
test_opensim_crosscheck.py`` imports them and feeds them the fixture (importing this module
reads no data).

Run::

    pip install -e ".[opensim]"
    python benchmarks/opensim_reference.py [--data DIR] [--no-fixture] [--no-plot] [--q-ref Q]

``--data`` (or the environment variable ``GAIT10DOF18MUSC_DIR``) is the folder with the OpenSim
files (default the package's own copy, ``src/fccf/data/opensim_gait10dof18musc``).
"""

from __future__ import annotations

import argparse
import json
import os
import tempfile
import time
from pathlib import Path

import numpy as np
import pandas as pd

from fccf.bodies.human import HumanModel, build_human_model, posture, set_motion
from fccf.engine.functions import Analytic
from fccf.engine.inverse import inverse_dynamics
from fccf.engine.kinematics import analyse_kinematics
from fccf.engine.loads import GlobalPointForce, PureMoment
from fccf.motion.io import read_grf_mot, read_mot
from fccf.motion.signal import lowpass, resample

REPO = Path(__file__).resolve().parents[1]
DEFAULT_DATA = Path(
    os.environ.get(
        "GAIT10DOF18MUSC_DIR",
        str(Path(__file__).resolve().parents[1] / "src" / "fccf" / "data"
            / "opensim_gait10dof18musc"),  # (the package's own copy, as a fresh clone has it)
    )
)
OUT = REPO / "benchmarks" / "out"
FIXTURE_DIR = REPO / "tests" / "data" / "opensim"

MODEL_FILE = "subject01_scaled.osim"
IK_FILE = "subject01_walk_IK.mot"
GRF_FILE = "subject01_walk_grf.mot"
GRF_XML = "subject01_walk_grf.xml"
CUTOFF_HZ = 6.0  # walk_Setup_ID.xml
RIGHT_PLATE = 0  # no column prefix: applied to calcn_r (subject01_walk_grf.xml)
Q_REF_KNEE = 0.0  # knee angle (rad) at which the fixed FCCF knee point is taken
CONTACT_N = 20.0  # vertical GRF threshold of the stance (N)
N_FIXTURE_FRAMES = 20
JOINTS = ("hip_flexion_r", "knee_angle_r", "ankle_angle_r")
COORDS = ("pelvis_tilt", "pelvis_tx", "pelvis_ty", "hip_flexion_r", "knee_angle_r",
          "ankle_angle_r")


def import_opensim():
    """The ``opensim`` module, with a clear message when it is missing."""
    try:
        import opensim
    except ImportError as exc:  # pragma: no cover - depends on the environment
        raise SystemExit(
            f"this benchmark needs OpenSim: pip install -e '.[opensim]' ({exc})"
        ) from None
    opensim.Logger.setLevelString("warn")
    opensim.Logger.removeFileSink()  # (no opensim.log in the user's working directory)
    return opensim


# ------------------------------------------------------------------------------ OpenSim model
def _vec3(v) -> np.ndarray:
    return np.array([v.get(0), v.get(1), v.get(2)], dtype=float)


def _offset(osim, frame) -> np.ndarray:
    """Translation of a PhysicalOffsetFrame in its parent (the model's frames are not rotated)."""
    off = osim.PhysicalOffsetFrame.safeDownCast(frame)
    if off is None:
        return np.zeros(3)
    if np.any(np.abs(_vec3(off.get_orientation())) > 1e-12):
        raise ValueError(f"frame {frame.getName()} is rotated: the planar mapping assumes not")
    return _vec3(off.get_translation())


def knee_translation(osim, model, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Tibia origin in the femur frame ``(n, 2)`` (m) and its derivative ``dp/dq`` (m/rad) of the
    knee_r CustomJoint at knee angles ``q`` (rad)."""
    knee = osim.CustomJoint.safeDownCast(model.getJointSet().get("knee_r"))
    st = knee.getSpatialTransform()
    p = np.zeros((len(q), 2))
    dp = np.zeros((len(q), 2))
    d1 = [0]  # derivative order (a list: cvxpy's SWIG std::vector<int> clashes)
    for col, index in ((0, 3), (1, 4)):
        axis = st.getTransformAxis(index)
        expected = np.eye(3)[col]
        if not np.allclose(_vec3(axis.getAxis()), expected):
            raise ValueError(f"knee_r translation axis {index} is not {expected}")
        f = axis.get_function()
        for k, qk in enumerate(np.asarray(q, float)):
            x = osim.Vector(1, float(qk))
            p[k, col] = f.calcValue(x)
            dp[k, col] = f.calcDerivative(d1, x)
    return p, dp


def knee_translation_knots(osim, model) -> pd.DataFrame:
    """The knots of the knee_r translation splines (SimmSpline × scale of the scaled model):
    columns ``axis`` (``tx``: femur x, ``ty``: femur y), ``knee_angle_rad``, ``value_m`` (the
    scale applied; a SimmSpline is linear in its y values)."""
    knee = osim.CustomJoint.safeDownCast(model.getJointSet().get("knee_r"))
    st = knee.getSpatialTransform()
    rows = []
    for name, index in (("tx", 3), ("ty", 4)):
        mult = osim.MultiplierFunction.safeDownCast(st.getTransformAxis(index).get_function())
        spline = osim.SimmSpline.safeDownCast(mult.getFunction())
        scale = float(mult.getScale())
        for i in range(spline.getNumberOfPoints()):
            rows.append((name, float(spline.getX(i)), scale * float(spline.getY(i))))
    return pd.DataFrame(rows, columns=["axis", "knee_angle_rad", "value_m"])


def leg_parameters(osim, model, q_ref: float = Q_REF_KNEE) -> tuple[pd.DataFrame, np.ndarray]:
    """The right leg of the OpenSim model as a table and the hip centre in the pelvis frame (m).

    Rows ``thigh`` (femur_r, frame origin = hip centre), ``leg`` (tibia_r, origin = knee centre)
    and ``foot`` (talus_r + calcn_r + toes_r, talus frame, origin = ankle centre); columns
    ``mass_kg``, ``izz_kgm2`` (about the CoM), ``com_x_m, com_y_m`` (CoM in the body frame) and
    ``distal_x_m, distal_y_m`` (knee centre in the femur frame at knee angle ``q_ref``, ankle
    centre in the tibia frame; NaN for the foot). The model's frames are not rotated and every
    joint turns about z, so x is anterior and y up in standing.
    """
    bodies = model.getBodySet()
    joints = model.getJointSet()

    def body(name: str) -> tuple[float, np.ndarray, float]:
        b = bodies.get(name)
        izz = float(_vec3(b.getInertia().getMoments())[2])
        return float(b.getMass()), _vec3(b.getMassCenter()), izz

    rows = {}
    m, c, izz = body("femur_r")
    knee0 = knee_translation(osim, model, np.array([q_ref]))[0][0]
    rows["thigh"] = (m, izz, c[0], c[1], knee0[0], knee0[1])
    m, c, izz = body("tibia_r")
    ankle = _offset(osim, joints.get("ankle_r").getParentFrame())
    rows["leg"] = (m, izz, c[0], c[1], ankle[0], ankle[1])
    # foot: talus + calcn + toes welded; positions in the talus frame
    calcn_origin = _offset(osim, joints.get("subtalar_r").getParentFrame())
    toes_origin = calcn_origin + _offset(osim, joints.get("mtp_r").getParentFrame())
    parts = [("talus_r", np.zeros(3)), ("calcn_r", calcn_origin), ("toes_r", toes_origin)]
    masses, coms, izzs = [], [], []
    for name, origin in parts:
        m, c, izz = body(name)
        masses.append(m)
        coms.append(origin + c)
        izzs.append(izz)
    masses_a, coms_a = np.array(masses), np.array(coms)
    mf = float(masses_a.sum())
    cf = (masses_a[:, None] * coms_a).sum(axis=0) / mf
    d = coms_a[:, :2] - cf[:2]
    izz_f = float(np.sum(izzs) + np.sum(masses_a * (d**2).sum(axis=1)))
    rows["foot"] = (mf, izz_f, cf[0], cf[1], np.nan, np.nan)
    table = pd.DataFrame.from_dict(
        rows, orient="index",
        columns=["mass_kg", "izz_kgm2", "com_x_m", "com_y_m", "distal_x_m", "distal_y_m"],
    )
    table.index.name = "segment"
    hip = _offset(osim, joints.get("hip_r").getParentFrame())[:2]
    return table, hip


def frozen_knee_model(osim, model_path: Path, out_path: Path, q_ref: float = Q_REF_KNEE) -> Path:
    """A copy of the model whose knee_r translations are constants (their value at ``q_ref``):
    the knee becomes a pin at a fixed femur point, as in the FCCF leg."""
    model = osim.Model(str(model_path))
    knee = osim.CustomJoint.safeDownCast(model.updJointSet().get("knee_r"))
    st = knee.updSpatialTransform()
    for index in (3, 4):
        axis = st.updTransformAxis(index)
        value = axis.get_function().calcValue(osim.Vector(1, float(q_ref)))
        axis.set_function(osim.Constant(value))
    model.finalizeConnections()
    model.printToXML(str(out_path))
    return out_path


def inverse_dynamics_tool(osim, model_path: Path, ik_path: Path, out_dir: Path, name: str, *,
                          loads_xml: Path | None = None, cutoff_hz: float = -1.0,
                          time_range: tuple[float, float] = (0.0, 1.0),
                          exclude_muscles: bool = False) -> tuple[pd.DataFrame, float]:
    """OpenSim's InverseDynamicsTool on ``model_path`` and the coordinates ``ik_path``: the
    ExternalLoads ``loads_xml`` (or none), the coordinates' low-pass cut-off ``cutoff_hz`` (Hz;
    negative: no filtering), ``time_range`` (s), the muscles excluded or not. Writes
    ``out_dir/<name>.sto``; returns the generalized forces (N·m, N) and the tool's wall time
    (s)."""
    tool = osim.InverseDynamicsTool()
    tool.setName(name)
    tool.setModelFileName(str(model_path))
    tool.setCoordinatesFileName(str(ik_path))
    if loads_xml is not None:
        tool.setExternalLoadsFileName(str(loads_xml))
    tool.setLowpassCutoffFrequency(cutoff_hz)
    tool.setStartTime(time_range[0])
    tool.setEndTime(time_range[1])
    if exclude_muscles:
        excluded = osim.ArrayStr()
        excluded.append("Muscles")
        tool.setExcludedForces(excluded)
    tool.setResultsDir(str(out_dir))
    tool.setOutputGenForceFileName(f"{name}.sto")
    t0 = time.perf_counter()
    tool.run()
    wall = time.perf_counter() - t0
    return read_mot(out_dir / f"{name}.sto"), wall


def run_inverse_dynamics(osim, model_path: Path, data: Path, out_dir: Path, name: str
                         ) -> tuple[pd.DataFrame, float]:
    """OpenSim's InverseDynamicsTool as set up in walk_Setup_ID.xml; returns the generalized
    forces (N·m, N) and the tool's wall time (s)."""
    return inverse_dynamics_tool(osim, model_path, data / IK_FILE, out_dir, name,
                                 loads_xml=data / GRF_XML, cutoff_hz=CUTOFF_HZ,
                                 time_range=(0.0, 2.5), exclude_muscles=True)


def opensim_kinematics(osim, model, data: Path, times: np.ndarray) -> dict[str, np.ndarray]:
    """Coordinates as the InverseDynamicsTool uses them: the IK storage padded by half its length,
    ``Storage.lowpassIIR(6)``, converted to rad, GCV quintic splines; q, q̇, q̈ at ``times``.

    Returns ``{name: (n, 3)}`` (value, first, second derivative) and ``{name + "_filtered":
    (n,)}``, the filtered storage rows at the frames.
    """
    sto = osim.Storage(str(data / IK_FILE))
    sto.pad(sto.getSize() // 2)
    sto.lowpassIIR(CUTOFF_HZ)
    model.getSimbodyEngine().convertDegreesToRadians(sto)
    splines = osim.GCVSplineSet(5, sto)
    d1, d2 = [0], [0, 0]  # derivative orders (lists: cvxpy's SWIG std::vector<int> clashes)
    tcol = osim.ArrayDouble()
    sto.getTimeColumn(tcol)
    t_sto = np.array([tcol.get(i) for i in range(tcol.getSize())])
    rows = np.array([int(np.argmin(np.abs(t_sto - t))) for t in times])
    labels = sto.getColumnLabels()
    column = {labels.get(i): i - 1 for i in range(1, labels.getSize())}  # data excludes time
    table = np.array([[sto.getStateVector(int(r)).getData().get(j) for j in range(len(column))]
                      for r in rows])
    out: dict[str, np.ndarray] = {}
    for name in COORDS:
        f = osim.GCVSpline.safeDownCast(splines.get(name))
        vals = np.zeros((len(times), 3))
        for k, t in enumerate(times):
            x = osim.Vector(1, float(t))
            vals[k] = (f.calcValue(x), f.calcDerivative(d1, x), f.calcDerivative(d2, x))
        out[name] = vals
        out[name + "_filtered"] = table[:, column[name]]
    return out


def opensim_positions(osim, model, coords: dict[str, np.ndarray], frames: np.ndarray
                      ) -> dict[str, np.ndarray]:
    """Hip, knee and ankle centres (femur_r, tibia_r, talus_r origins) in ground, ``(n, 2)``."""
    state = model.initSystem()
    cs = model.getCoordinateSet()
    out = {k: np.zeros((len(frames), 2)) for k in ("hip", "knee", "ankle")}
    for i, k in enumerate(frames):
        for name in COORDS:
            cs.get(name).setValue(state, float(coords[name][k, 0]), False)
        model.realizePosition(state)
        for key, b in (("hip", "femur_r"), ("knee", "tibia_r"), ("ankle", "talus_r")):
            out[key][i] = _vec3(model.getBodySet().get(b).getPositionInGround(state))[:2]
    return out


# ------------------------------------------------------------------------------ FCCF leg
def fccf_leg(segments: pd.DataFrame, *, gravity: float = 9.80665) -> HumanModel:
    """The planar right leg (thigh_r, leg_r, foot_r) of ``fccf.bodies.human`` from ``leg_segments``.

    OpenSim body frame -> segment coordinates ``(d, n)``: thigh and leg have ``u`` along the
    body's −y (proximal → distal) and ``u⊥`` along +x, so ``(d, n) = (−y, x)``; the foot has ``u``
    along the talus +x (forward) and ``u⊥`` along +y, so ``(d, n) = (x, y)``. The foot's heel and
    toe landmarks are construction points on the horizontal line through its CoM (the model puts
    the foot CoM on its heel → toe line).
    """
    s = segments
    for seg in ("thigh", "leg"):
        if abs(float(s.loc[seg, "com_x_m"])) > 1e-9:
            raise ValueError(f"{seg}: the CoM is off the body's y axis; the limb model needs n = 0")
    foot_d, foot_n = float(s.loc["foot", "com_x_m"]), float(s.loc["foot", "com_y_m"])
    heel_back, foot_len = 0.10, 0.25
    table = pd.DataFrame(
        {
            "length_m": [-s.loc["thigh", "distal_y_m"], -s.loc["leg", "distal_y_m"], foot_len],
            "mass_kg": [s.loc[k, "mass_kg"] for k in ("thigh", "leg", "foot")],
            "com_from_proximal_m": [-s.loc["thigh", "com_y_m"], -s.loc["leg", "com_y_m"],
                                    heel_back],
            "inertia_kgm2": [s.loc[k, "izz_kgm2"] for k in ("thigh", "leg", "foot")],
        },
        index=["thigh", "leg", "foot"],
    ).astype(float)
    landmarks = {
        "thigh_r": {"knee": (-float(s.loc["thigh", "distal_y_m"]),
                             float(s.loc["thigh", "distal_x_m"]))},
        "leg_r": {"ankle": (-float(s.loc["leg", "distal_y_m"]), float(s.loc["leg", "distal_x_m"]))},
        "foot_r": {"heel": (foot_d - heel_back, foot_n),
                   "toe": (foot_d - heel_back + foot_len, foot_n),
                   "met5": (foot_d, foot_n)},
    }
    hm = build_human_model(table, segments=["thigh_r", "leg_r", "foot_r"], landmarks=landmarks,
                           name="opensim_right_leg")
    hm.model.gravity = (0.0, -float(gravity))
    return hm


def leg_drivers(coords: dict[str, np.ndarray], hip_in_pelvis: np.ndarray
                ) -> dict[str, np.ndarray]:
    """Driver samples ``(n, 3)`` (value, first, second derivative) from the OpenSim coordinates
    ``coords[name]: (n, 3)``: hip centre x and y (m), thigh u angle (rad, CCW from +x; femur −y
    axis = pelvis_tilt + hip_flexion_r − π/2), knee_angle_r and ankle_angle_r (rad)."""
    tilt, tx, ty = coords["pelvis_tilt"], coords["pelvis_tx"], coords["pelvis_ty"]
    a, ad, add = tilt[:, 0], tilt[:, 1], tilt[:, 2]
    c, s = np.cos(a), np.sin(a)
    hx, hy = float(hip_in_pelvis[0]), float(hip_in_pelvis[1])
    rx, ry = c * hx - s * hy, s * hx + c * hy  # R(tilt) h
    px, py = -ry, rx  # R(tilt) perp(h) = d(R h)/d tilt
    hip_x = np.stack([tx[:, 0] + rx, tx[:, 1] + ad * px, tx[:, 2] + add * px - ad**2 * rx], axis=1)
    hip_y = np.stack([ty[:, 0] + ry, ty[:, 1] + ad * py, ty[:, 2] + add * py - ad**2 * ry], axis=1)
    thigh = tilt + coords["hip_flexion_r"]
    thigh = thigh - np.array([np.pi / 2, 0.0, 0.0])
    return {"hip_x": hip_x, "hip_y": hip_y, "thigh": thigh,
            "knee": coords["knee_angle_r"].copy(), "ankle": coords["ankle_angle_r"].copy()}


def _lookup(times: np.ndarray, values: np.ndarray):
    """A function of t returning ``values`` of the nearest sample time (no interpolation: the
    drivers are meant to be evaluated at the sample ``times`` only; the engine also asks for
    t = 0 once to set up the Jacobian's sparsity pattern)."""
    times = np.asarray(times, float)
    mid = 0.5 * (times[1:] + times[:-1])

    def f(t: np.ndarray) -> np.ndarray:
        return values[np.searchsorted(mid, np.atleast_1d(np.asarray(t, float)))]

    return f


def drive_with_derivatives(hm: HumanModel, t: np.ndarray, drv: dict[str, np.ndarray]
                           ) -> np.ndarray:
    """Drive ``hm`` by the given values and derivatives at the times ``t`` (no spline: the
    engine's kinematics then uses exactly these q, q̇, q̈); returns the first frame's posture."""
    hip = np.stack([drv["hip_x"], drv["hip_y"]], axis=1)  # (n, 2, 3)
    m = hm.model
    m.set_driver_function(
        "root_position",
        Analytic(_lookup(t, hip[:, :, 0]), _lookup(t, hip[:, :, 1]), _lookup(t, hip[:, :, 2])),
    )
    for name, key, offset in (("root_angle", "thigh", 0.0), ("knee_r", "knee", 0.0),
                              ("ankle_r", "ankle", np.pi / 2)):
        v = drv[key]
        m.set_driver_function(
            name, Analytic(_lookup(t, v[:, 0] + offset), _lookup(t, v[:, 1]), _lookup(t, v[:, 2]))
        )
    return posture(hm, root_position=hip[0, :, 0], root_angle=float(drv["thigh"][0, 0]),
                   joint_angles={"knee_r": -float(drv["knee"][0, 0]),
                                 "ankle_r": float(drv["ankle"][0, 0])})


def fccf_moments(hm: HumanModel, t: np.ndarray, grf: np.ndarray, cop: np.ndarray,
                 free_moment: np.ndarray, q0: np.ndarray | None = None) -> dict[str, np.ndarray]:
    """Kinematics + inverse dynamics of the driven leg; moments in OpenSim's coordinate senses
    (N·m): ``hip_flexion_r`` (flexion +), ``knee_angle_r`` (extension +), ``ankle_angle_r``
    (dorsiflexion +), the knee reaction (thigh on leg, global, N) and the leg's knee point
    (m) and thigh axes."""
    m = hm.model
    kin = analyse_kinematics(m, t, q0=q0)
    loads = [GlobalPointForce("foot_r", position=cop, force=grf, name="grf_r"),
             PureMoment("foot_r", moment=free_moment, name="free_moment_r")]
    res = inverse_dynamics(m, kin.q, kin.qd, kin.qdd, t, loads=loads)
    th = m.q_slice("thigh_r")
    lm = hm.landmark_positions(kin.q)
    return {
        "hip_flexion_r": res.driver_moments["root_angle"],
        "knee_angle_r": res.driver_moments["knee_r"],
        "ankle_angle_r": res.driver_moments["ankle_r"],
        "knee_force": res.reactions["knee_r_joint"].force_on_j,
        "thigh_u": kin.q[:, th.start + 2 : th.start + 4],
        "hip": lm["hip_r"], "knee": lm["knee_r"], "ankle": lm["ankle_r"],
        "residual": np.array([kin.max_acceleration_residual, res.residual]),
    }


def moving_knee_term(knee_force: np.ndarray, thigh_u: np.ndarray, dp_dq: np.ndarray
                     ) -> np.ndarray:
    """``F · R_femur dp/dq`` (N·m): the part of OpenSim's knee generalized force that comes from
    the tibia origin moving on the femur (F = force of the thigh on the leg, global; femur x =
    thigh u⊥, femur y = −u)."""
    u = thigh_u
    u_perp = np.stack([-u[:, 1], u[:, 0]], axis=1)
    dp = dp_dq[:, :1] * u_perp - dp_dq[:, 1:2] * u
    return np.sum(knee_force * dp, axis=1)


def right_grf(data: Path, t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Right plate (calcn_r) force ``(n, 2)`` N, CoP ``(n, 2)`` m and free moment about z ``(n,)``
    N·m, interpolated (cubic, as OpenSim's ExternalForce GCV cubic splines) at ``t``."""
    plate = read_grf_mot(data / GRF_FILE, plate=RIGHT_PLATE)
    res = resample(plate, new_time=t, method="cubic", label="right plate")
    return res.data.sagittal()


# ------------------------------------------------------------------------------ comparison
def stance_mask(t: np.ndarray, fy: np.ndarray) -> np.ndarray:
    """The longest run of frames with the vertical GRF above ``CONTACT_N``: the full stance."""
    on = fy > CONTACT_N
    best, start = (0, 0), None
    for k, v in enumerate(np.append(on, False)):
        if v and start is None:
            start = k
        elif not v and start is not None:
            if k - start > best[1] - best[0]:
                best = (start, k)
            start = None
    mask = np.zeros(len(t), dtype=bool)
    mask[best[0] : best[1]] = True
    return mask


def compare(ours: dict[str, np.ndarray], ref: pd.DataFrame, masks: dict[str, np.ndarray]
            ) -> dict[str, dict[str, dict[str, float]]]:
    """RMS and max |difference| and peak |reference| (N·m) per joint and window."""
    out: dict[str, dict[str, dict[str, float]]] = {}
    for j in JOINTS:
        r = ref[f"{j}_moment"].to_numpy()
        d = np.asarray(ours[j]) - r
        out[j] = {}
        for w, m in masks.items():
            rms = float(np.sqrt(np.mean(d[m] ** 2)))
            peak = float(np.max(np.abs(r[m])))
            out[j][w] = {"rms_Nm": rms, "max_abs_Nm": float(np.max(np.abs(d[m]))),
                         "peak_Nm": peak, "rms_pct_of_peak": 100.0 * rms / peak}
    return out


def print_table(rows: dict[str, dict], windows: tuple[str, ...]) -> None:
    """One line per comparison and window: RMS difference / peak |reference| (RMS in % of the
    peak) and the largest |difference|, N·m, per joint."""
    print(f"{'comparison':36s} {'window':7s}" + "".join(f" {j:>31s}" for j in JOINTS))
    sub = "RMS / peak (%), max |Δ|"
    print(f"{'':44s}" + "".join(f" {sub:>31s}" for _ in JOINTS))
    for label, res in rows.items():
        for w in windows:
            cells = []
            for j in JOINTS:
                c = res[j][w]
                cells.append(f"{c['rms_Nm']:8.3g} / {c['peak_Nm']:5.1f} "
                             f"({c['rms_pct_of_peak']:5.2g} %), {c['max_abs_Nm']:7.3g}")
            print(f"{label:36s} {w:7s}" + "".join(f" {c:>31s}" for c in cells))


def plot(t, mask, curves: dict[str, dict[str, np.ndarray]], path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(3, 1, figsize=(8, 9), sharex=True)
    titles = {"hip_flexion_r": "hip_flexion_r moment (flexion +)",
              "knee_angle_r": "knee_angle_r moment (extension +)",
              "ankle_angle_r": "ankle_angle_r moment (dorsiflexion +)"}
    styles = {"OpenSim": dict(color="k", lw=2.2), "fccf": dict(color="C0", lw=1.4),
              "OpenSim fixed knee": dict(color="C1", lw=1.0, ls="--"),
              "fccf + F·dp/dq": dict(color="C3", lw=1.0, ls=":")}
    for ax, j in zip(axes, JOINTS, strict=True):
        ax.axvspan(t[mask][0], t[mask][-1], color="0.92", lw=0)
        for label, c in curves.items():
            if j in c:
                ax.plot(t, c[j], label=label, **styles.get(label, {}))
        ax.set_ylabel("N·m")
        ax.set_title(titles[j], fontsize=10)
        ax.grid(alpha=0.3)
    handles, labels = axes[1].get_legend_handles_labels()
    fig.legend(handles, labels, loc="lower center", ncol=4, fontsize=8)
    axes[-1].set_xlabel("time (s)  —  shaded: right stance")
    fig.suptitle("Gait10dof18musc subject01 walk: OpenSim 4.6 ID vs FCCF planar leg", fontsize=11)
    fig.tight_layout(rect=(0, 0.03, 1, 1))
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=120)
    plt.close(fig)


# ------------------------------------------------------------------------------ fixture
def write_fixture(directory: Path, segments: pd.DataFrame, knots: pd.DataFrame, t, drv, grf,
                  cop, free_moment, knee_p, knee_dp, ref: pd.DataFrame, ref_fixed: pd.DataFrame,
                  frames: np.ndarray) -> None:
    """``leg_segments.csv``, ``knee_r_translation.csv`` and ``right_stance_frames.csv`` (see
    tests/data/opensim/SOURCES.md)."""
    directory.mkdir(parents=True, exist_ok=True)
    segments.to_csv(directory / "leg_segments.csv", float_format="%.12g")
    knots.to_csv(directory / "knee_r_translation.csv", index=False, float_format="%.12g")
    cols: dict[str, np.ndarray] = {"frame": frames, "time_s": t[frames]}
    names = {"hip_x": "hip_x_m", "hip_y": "hip_y_m", "thigh": "thigh_angle_rad",
             "knee": "knee_angle_r_rad", "ankle": "ankle_angle_r_rad"}
    for key, base in names.items():
        unit = base.rsplit("_", 1)[1]
        stem = base[: -len(unit) - 1]
        cols[base] = drv[key][frames, 0]
        cols[f"{stem}_dot_{unit}_per_s"] = drv[key][frames, 1]
        cols[f"{stem}_ddot_{unit}_per_s2"] = drv[key][frames, 2]
    cols.update({
        "grf_x_N": grf[frames, 0], "grf_y_N": grf[frames, 1],
        "cop_x_m": cop[frames, 0], "cop_y_m": cop[frames, 1],
        "free_moment_z_Nm": free_moment[frames],
        "knee_tx_m": knee_p[frames, 0], "knee_ty_m": knee_p[frames, 1],
        "knee_dtx_dq_m_per_rad": knee_dp[frames, 0], "knee_dty_dq_m_per_rad": knee_dp[frames, 1],
    })
    for j in JOINTS:
        cols[f"opensim_{j}_moment_Nm"] = ref[f"{j}_moment"].to_numpy()[frames]
    for j in JOINTS:
        cols[f"opensim_fixed_knee_{j}_moment_Nm"] = ref_fixed[f"{j}_moment"].to_numpy()[frames]
    pd.DataFrame(cols).to_csv(directory / "right_stance_frames.csv", index=False,
                              float_format="%.12g")


# ------------------------------------------------------------------------------ main
def main(argv: list[str] | None = None) -> dict:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--data", type=Path, default=DEFAULT_DATA, help="Gait10dof18musc folder")
    ap.add_argument("--out", type=Path, default=OUT, help="output folder")
    ap.add_argument("--no-fixture", action="store_true", help="do not rewrite the CI fixture")
    ap.add_argument("--no-plot", action="store_true", help="skip the figure")
    ap.add_argument("--q-ref", type=float, default=Q_REF_KNEE,
                    help="knee angle (rad) of the fixed FCCF knee point (the fixture uses 0)")
    args = ap.parse_args(argv)
    osim = import_opensim()
    data, out = args.data, args.out
    out.mkdir(parents=True, exist_ok=True)
    model_path = data / MODEL_FILE
    model = osim.Model(str(model_path))
    model.initSystem()
    q_ref = float(args.q_ref)
    segments, hip_in_pelvis = leg_parameters(osim, model, q_ref)
    print("OpenSim right leg (body frames; foot = talus + calcn + toes, talus frame):")
    print(segments.to_string(float_format=lambda v: f"{v:.6g}"))
    print(f"hip centre in the pelvis frame: {hip_in_pelvis.round(6).tolist()} m")

    # ---- OpenSim inverse dynamics, original and frozen-knee model
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        ref, wall = run_inverse_dynamics(osim, model_path, data, tmp, "id_opensim")
        fixed_path = frozen_knee_model(osim, model_path, tmp / "subject01_scaled_fixed_knee.osim",
                                       q_ref)
        ref_fixed, _ = run_inverse_dynamics(osim, fixed_path, data, tmp, "id_fixed_knee")
    t = ref["time"].to_numpy()
    n = len(t)
    print(f"\nOpenSim InverseDynamicsTool: {n} frames in {wall * 1e3:.0f} ms "
          f"({wall * 1e3 / n:.2f} ms/frame, including loading)")

    # ---- inputs
    coords = opensim_kinematics(osim, model, data, t)
    drv = leg_drivers(coords, hip_in_pelvis)
    grf, cop, free_moment = right_grf(data, t)
    knee_p, knee_dp = knee_translation(osim, model, coords["knee_angle_r"][:, 0])
    mask = stance_mask(t, grf[:, 1])
    masks = {"stance": mask, "trial": np.ones(n, dtype=bool)}
    print(f"right stance: frames {np.flatnonzero(mask)[0]}–{np.flatnonzero(mask)[-1]}, "
          f"t = {t[mask][0]:.3f}–{t[mask][-1]:.3f} s (vertical GRF > {CONTACT_N:g} N)")

    # ---- FCCF, exact OpenSim kinematics
    hm = fccf_leg(segments)
    q0 = drive_with_derivatives(hm, t, drv)
    t0 = time.perf_counter()
    ours = fccf_moments(hm, t, grf, cop, free_moment, q0=q0)
    fccf_wall = time.perf_counter() - t0
    ours_icr = dict(ours)
    ours_icr["knee_angle_r"] = ours["knee_angle_r"] + moving_knee_term(
        ours["knee_force"], ours["thigh_u"], knee_dp)

    # positions: FCCF vs OpenSim body origins
    pos = opensim_positions(osim, model, coords, np.arange(n))
    pos_err = {k: float(np.max(np.linalg.norm(ours[k] - pos[k], axis=1))) for k in pos}
    knee0 = segments.loc["thigh", ["distal_x_m", "distal_y_m"]].to_numpy(float)
    shift = np.linalg.norm(knee_p - knee0, axis=1)
    print(f"FCCF vs OpenSim joint centres, max |Δ| over the trial: hip {pos_err['hip'] * 1e3:.4f} "
          f"mm, knee {pos_err['knee'] * 1e3:.2f} mm, ankle {pos_err['ankle'] * 1e3:.2f} mm "
          f"(OpenSim's knee centre moves {shift[mask].max() * 1e3:.2f} mm in stance, "
          f"{shift.max() * 1e3:.2f} mm over the trial from the fixed FCCF knee point)")

    # ---- FCCF, own splines of OpenSim's filtered samples
    hm2 = fccf_leg(segments)

    def spline_run(h: HumanModel, hip_xy, thigh, knee, ankle) -> dict[str, np.ndarray]:
        set_motion(h, time=t, root_position=hip_xy, root_angle=thigh,
                   joint_angles={"knee_r": -knee, "ankle_r": ankle})
        return fccf_moments(h, t, grf, cop, free_moment)

    filt = {c: coords[c + "_filtered"] for c in COORDS}
    fcoords = {c: np.stack([filt[c], np.zeros(n), np.zeros(n)], axis=1) for c in COORDS}
    fdrv = leg_drivers(fcoords, hip_in_pelvis)  # values only are used
    hipf = np.stack([fdrv["hip_x"][:, 0], fdrv["hip_y"][:, 0]], axis=1)
    ours_spl = spline_run(hm2, hipf, fdrv["thigh"][:, 0], fdrv["knee"][:, 0], fdrv["ankle"][:, 0])

    # ---- FCCF filter: raw IK (deg -> rad), fccf.motion.signal.lowpass 3rd order 6 Hz, fccf splines
    ik = read_mot(data / IK_FILE, to_radians=True)
    rate = (len(ik) - 1) / (ik["time"].iloc[-1] - ik["time"].iloc[0])
    raw = {c: ik[c].to_numpy() for c in COORDS}
    flt = {c: lowpass(raw[c], rate_hz=rate, cutoff_hz=CUTOFF_HZ, order=3, correct_dual_pass=False,
                      label=c) for c in COORDS}
    lcoords = {c: np.stack([flt[c], np.zeros(n), np.zeros(n)], axis=1) for c in COORDS}
    ldrv = leg_drivers(lcoords, hip_in_pelvis)
    hm3 = fccf_leg(segments)
    hipl = np.stack([ldrv["hip_x"][:, 0], ldrv["hip_y"][:, 0]], axis=1)
    ours_flt = spline_run(hm3, hipl, ldrv["thigh"][:, 0], ldrv["knee"][:, 0], ldrv["ankle"][:, 0])

    rows = {
        "fccf vs OpenSim fixed knee": compare(ours, ref_fixed, masks),
        "fccf splines vs OpenSim fixed knee": compare(ours_spl, ref_fixed, masks),
        "fccf filter vs OpenSim fixed knee": compare(ours_flt, ref_fixed, masks),
        "fccf vs OpenSim": compare(ours, ref, masks),
        "fccf + F·dp/dq vs OpenSim": compare(ours_icr, ref, masks),
        "OpenSim fixed knee vs OpenSim": compare(
            {j: ref_fixed[f"{j}_moment"].to_numpy() for j in JOINTS}, ref, masks),
    }
    print()
    print_table(rows, ("stance", "trial"))
    print(f"\nFCCF kinematics + inverse dynamics: {fccf_wall * 1e3:.1f} ms for {n} frames "
          f"(residuals: acceleration {ours['residual'][0]:.1e}, ID {ours['residual'][1]:.1e})")

    figures = {
        "opensim_version": osim.__version__,
        "frames": n,
        "stance_time_s": [float(t[mask][0]), float(t[mask][-1])],
        "opensim_id_ms_per_frame": 1e3 * wall / n,
        "fccf_ms_per_frame": 1e3 * fccf_wall / n,
        "joint_centre_max_error_mm": {k: 1e3 * v for k, v in pos_err.items()},
        "knee_centre_travel_mm": {"stance": 1e3 * float(shift[mask].max()),
                                  "trial": 1e3 * float(shift.max())},
        "q_ref_knee_rad": q_ref,
        "comparisons": rows,
        "segments": segments.reset_index().to_dict(orient="records"),
    }
    suffix = "" if q_ref == Q_REF_KNEE else f"_qref{q_ref:+.3f}"
    (out / f"opensim_id{suffix}.json").write_text(json.dumps(figures, indent=2, default=float))
    print(f"wrote {out / f'opensim_id{suffix}.json'}")

    if not args.no_plot:
        curves = {
            "OpenSim": {j: ref[f"{j}_moment"].to_numpy() for j in JOINTS},
            "fccf": ours,
            "OpenSim fixed knee": {j: ref_fixed[f"{j}_moment"].to_numpy() for j in JOINTS},
            "fccf + F·dp/dq": {"knee_angle_r": ours_icr["knee_angle_r"]},
        }
        plot(t, mask, curves, out / f"opensim_id_comparison{suffix}.png")
        print(f"wrote {out / f'opensim_id_comparison{suffix}.png'}")

    if not args.no_fixture and q_ref == Q_REF_KNEE:
        idx = np.flatnonzero(mask)
        pick = np.round(np.linspace(1, len(idx) - 2, N_FIXTURE_FRAMES)).astype(int)
        frames = idx[np.unique(pick)]
        write_fixture(FIXTURE_DIR, segments, knee_translation_knots(osim, model), t, drv, grf,
                      cop, free_moment, knee_p, knee_dp, ref, ref_fixed, frames)
        print(f"wrote {FIXTURE_DIR}: leg_segments.csv, knee_r_translation.csv, "
              f"right_stance_frames.csv ({len(frames)} frames)")
    return figures


if __name__ == "__main__":
    main()
