"""FCCF inverse dynamics against OpenSim 4.6 on the Gait10dof18musc walking trial (right leg).

The fixture ``tests/data/opensim/`` (made by ``benchmarks/opensim_reference.py``, see its
SOURCES.md) holds, for 20 frames of the right stance, every input fed to the FCCF leg — the hip
joint centre path, the femur's absolute angle, knee_angle_r and ankle_angle_r with their first and
second time derivatives as OpenSim's InverseDynamicsTool used them (GCV quintic splines of the
6 Hz-filtered IK coordinates), the right plate's force, centre of pressure and free moment — the
OpenSim segment parameters, and OpenSim's hip_flexion_r, knee_angle_r and ankle_angle_r moments
of the original model and of a copy whose knee translations are frozen at knee angle 0.

Measured over these 20 frames (``benchmarks/opensim_reference.py`` prints the whole stance and
trial; docs/opensim.md):

* against OpenSim with the frozen knee (the same mechanics as the FCCF leg: pin joints at fixed
  points, planar) the FCCF moments agree to 6e-9 N·m — the engine, the segment mapping and the
  sign conventions are exact;
* against the original OpenSim model the RMS difference is 1.41 (hip), 2.30 (knee), 1.73
  (ankle) N·m, largest 4.2 / 4.0 / 3.9 N·m; the peaks are 59 / 63 / 130 N·m, so 2.4 / 3.7 /
  1.3 % RMS of the peak (the whole stance, 47 frames: 1.44 / 2.27 / 1.73 N·m). All of it comes from
  OpenSim's knee: the tibia origin moves on the femur with the knee angle (spline translations,
  up to 10 mm in stance from its knee-angle-0 place where the FCCF knee point sits), which shifts
  the tibia and foot (ankle moment: GRF moment arm; hip: segment dynamics) and adds the term
  ``F · ∂p/∂q`` to OpenSim's knee generalized force. Adding that term to the FCCF knee moment
  (from the FCCF knee reaction) brings the knee to 1.68 N·m RMS (max 3.4). The model is planar
  (all joint axes along z, no rotated frames), so 3-D vs planar contributes nothing.

The second test (marker ``opensim``, skipped without the ``opensim`` package) rebuilds the leg in
the OpenSim API from the same fixture files — femur on a PlanarJoint at the hip, the knee as the
original CustomJoint (translation splines from ``knee_r_translation.csv``) or frozen, the ankle a
PinJoint, the GRF an ExternalForce — and recomputes the moments with OpenSim's
InverseDynamicsSolver.

The FCCF leg is the benchmark's (``opensim_reference.fccf_leg`` and its drive, one builder);
this file reads only ``tests/data/opensim/``.
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "benchmarks"))
import opensim_reference as ref  # noqa: E402 - the benchmark builds the leg (one builder)

DATA = Path(__file__).parent / "data" / "opensim"
JOINTS = ("hip_flexion_r", "knee_angle_r", "ankle_angle_r")
GRAVITY = 9.80665  # OpenSim's

#: Agreement with the original OpenSim model over the fixture frames (N·m): measured RMS
#: 1.41 / 2.30 / 1.73 and max 4.20 / 4.04 / 3.86 (hip / knee / ankle); bounds ~25 % above.
RMS_TOL = {"hip_flexion_r": 1.8, "knee_angle_r": 2.9, "ankle_angle_r": 2.2}
MAX_TOL = {"hip_flexion_r": 5.2, "knee_angle_r": 5.0, "ankle_angle_r": 4.8}
#: Knee with the moving-centre term F·dp/dq added: measured RMS 1.68, max 3.43 N·m.
KNEE_CORRECTED_RMS_TOL = 2.1
#: Against OpenSim with the knee frozen at the FCCF knee point: measured max 6e-9 N·m.
EXACT_TOL = 1e-6


@pytest.fixture(scope="module")
def segments() -> pd.DataFrame:
    return pd.read_csv(DATA / "leg_segments.csv", index_col="segment")


@pytest.fixture(scope="module")
def frames() -> pd.DataFrame:
    return pd.read_csv(DATA / "right_stance_frames.csv")


# ------------------------------------------------------------------------------ FCCF side
def _series(frames: pd.DataFrame, stem: str, unit: str) -> np.ndarray:
    """``(n, 3)``: value, first and second time derivative of a fixture column."""
    return np.stack([frames[c].to_numpy() for c in (
        f"{stem}_{unit}", f"{stem}_dot_{unit}_per_s", f"{stem}_ddot_{unit}_per_s2")], axis=1)


def fccf_moments(segments: pd.DataFrame, frames: pd.DataFrame) -> dict[str, np.ndarray]:
    """FCCF moments in OpenSim's coordinate senses (hip flexion +, knee extension +, ankle
    dorsiflexion +), N·m, and the knee moment with the moving-centre term added: the leg, its
    drivers and the moving-knee term of ``benchmarks/opensim_reference.py`` (one builder)."""
    hm = ref.fccf_leg(segments, gravity=GRAVITY)
    t = frames["time_s"].to_numpy()
    drv = {"hip_x": _series(frames, "hip_x", "m"), "hip_y": _series(frames, "hip_y", "m"),
           "thigh": _series(frames, "thigh_angle", "rad"),
           "knee": _series(frames, "knee_angle_r", "rad"),
           "ankle": _series(frames, "ankle_angle_r", "rad")}
    q0 = ref.drive_with_derivatives(hm, t, drv)
    res = ref.fccf_moments(hm, t, frames[["grf_x_N", "grf_y_N"]].to_numpy(),
                           frames[["cop_x_m", "cop_y_m"]].to_numpy(),
                           frames["free_moment_z_Nm"].to_numpy(), q0=q0)
    out = {j: res[j] for j in JOINTS}
    dp_dq = frames[["knee_dtx_dq_m_per_rad", "knee_dty_dq_m_per_rad"]].to_numpy()
    out["knee_angle_r_corrected"] = out["knee_angle_r"] + ref.moving_knee_term(
        res["knee_force"], res["thigh_u"], dp_dq)
    return out


def _opensim(frames: pd.DataFrame, j: str, *, fixed: bool = False) -> np.ndarray:
    return frames[f"opensim_{'fixed_knee_' if fixed else ''}{j}_moment_Nm"].to_numpy()


def _rms(d: np.ndarray) -> float:
    return float(np.sqrt(np.mean(np.square(d))))


# ------------------------------------------------------------------------------ tests
def test_fixture_is_the_right_stance(frames):
    assert len(frames) == 20
    assert np.all(frames["grf_y_N"] > 20.0)
    assert np.all(np.diff(frames["time_s"]) > 0)
    # OpenSim's moments are of gait size (N·m): ankle plantarflexor peak, hip and knee both signs
    assert _opensim(frames, "ankle_angle_r").min() < -100.0
    assert _opensim(frames, "knee_angle_r").max() > 20.0
    assert _opensim(frames, "knee_angle_r").min() < -40.0
    assert _opensim(frames, "hip_flexion_r").min() < -40.0
    assert _opensim(frames, "hip_flexion_r").max() > 25.0


def test_fccf_reproduces_opensim_with_a_fixed_knee(segments, frames):
    ours = fccf_moments(segments, frames)
    for j in JOINTS:
        np.testing.assert_allclose(ours[j], _opensim(frames, j, fixed=True), rtol=0,
                                   atol=EXACT_TOL, err_msg=j)


def test_fccf_agrees_with_opensim_within_the_moving_knee_effect(segments, frames):
    ours = fccf_moments(segments, frames)
    for j in JOINTS:
        d = ours[j] - _opensim(frames, j)
        assert _rms(d) < RMS_TOL[j], (j, _rms(d))
        assert np.max(np.abs(d)) < MAX_TOL[j], (j, np.max(np.abs(d)))
        # and the whole difference is the knee model: same as OpenSim fixed vs moving knee
        np.testing.assert_allclose(
            d, _opensim(frames, j, fixed=True) - _opensim(frames, j), atol=EXACT_TOL
        )
    knee = _opensim(frames, "knee_angle_r")
    corrected = _rms(ours["knee_angle_r_corrected"] - knee)
    assert corrected < KNEE_CORRECTED_RMS_TOL
    assert corrected < _rms(ours["knee_angle_r"] - knee)


# ------------------------------------------------------------------------------ OpenSim live
def _opensim_leg(osim, segments: pd.DataFrame, knots: pd.DataFrame | None):
    """The leg in the OpenSim API: femur on a PlanarJoint (rz, tx, ty) at the hip, the knee a
    CustomJoint with the translation splines (``knots``) or, with ``knots=None``, a PinJoint at
    the fixed knee point, the ankle a PinJoint; Izz as in the fixture (Ixx = Iyy = Izz)."""
    model = osim.Model()
    model.setName("fixture_leg")
    model.setGravity(osim.Vec3(0.0, -GRAVITY, 0.0))
    bodies = {}
    for seg, name in (("thigh", "femur_r"), ("leg", "tibia_r"), ("foot", "foot_r")):
        r = segments.loc[seg]
        izz = float(r["izz_kgm2"])
        body = osim.Body(name, float(r["mass_kg"]),
                         osim.Vec3(float(r["com_x_m"]), float(r["com_y_m"]), 0.0),
                         osim.Inertia(izz, izz, izz))
        model.addBody(body)
        bodies[seg] = body
    zero = osim.Vec3(0.0)
    hip = osim.PlanarJoint("hip", model.getGround(), zero, zero, bodies["thigh"], zero, zero)
    model.addJoint(hip)
    if knots is None:
        k = segments.loc["thigh"]
        knee = osim.PinJoint("knee_r", bodies["thigh"],
                             osim.Vec3(float(k["distal_x_m"]), float(k["distal_y_m"]), 0.0),
                             zero, bodies["leg"], zero, zero)
    else:
        st = osim.SpatialTransform()
        names = osim.ArrayStr()
        names.append("knee_angle_r")
        axes = [(0, 0, 1), (0, 1, 0), (1, 0, 0), (1, 0, 0), (0, 1, 0), (0, 0, 1)]
        for i, ax in enumerate(axes):
            ta = st.updTransformAxis(i)
            ta.setAxis(osim.Vec3(*map(float, ax)))
            if i == 0:
                ta.setCoordinateNames(names)
                ta.set_function(osim.LinearFunction(1.0, 0.0))
            elif i in (3, 4):
                spline = osim.SimmSpline()
                for _, kn in knots[knots["axis"] == ("tx" if i == 3 else "ty")].iterrows():
                    spline.addPoint(float(kn["knee_angle_rad"]), float(kn["value_m"]))
                ta.setCoordinateNames(names)
                ta.set_function(spline)
            else:
                ta.set_function(osim.Constant(0.0))
        knee = osim.CustomJoint("knee_r", bodies["thigh"], zero, zero, bodies["leg"], zero, zero,
                                st)
    model.addJoint(knee)
    a = segments.loc["leg"]
    ankle = osim.PinJoint("ankle_r", bodies["leg"],
                          osim.Vec3(float(a["distal_x_m"]), float(a["distal_y_m"]), 0.0), zero,
                          bodies["foot"], zero, zero)
    model.addJoint(ankle)
    return model


def _opensim_moments(osim, segments, frames, knots, tmp_path: Path) -> dict[str, np.ndarray]:
    from fccf.motion.io import write_sto

    model = _opensim_leg(osim, segments, knots)
    grf_file = write_sto(tmp_path / "grf.mot", {
        "time": frames["time_s"].to_numpy(),
        "ground_force_vx": frames["grf_x_N"].to_numpy(),
        "ground_force_vy": frames["grf_y_N"].to_numpy(),
        "ground_force_vz": np.zeros(len(frames)),
        "ground_force_px": frames["cop_x_m"].to_numpy(),
        "ground_force_py": frames["cop_y_m"].to_numpy(),
        "ground_force_pz": np.zeros(len(frames)),
        "ground_torque_x": np.zeros(len(frames)),
        "ground_torque_y": np.zeros(len(frames)),
        "ground_torque_z": frames["free_moment_z_Nm"].to_numpy(),
    })
    storage = osim.Storage(str(grf_file))
    force = osim.ExternalForce(storage, "ground_force_v", "ground_force_p", "ground_torque_",
                               "foot_r", "ground", "ground")
    force.setName("grf_r")
    model.addForce(force)
    state = model.initSystem()
    cs = model.getCoordinateSet()
    names = [cs.get(i).getName() for i in range(cs.getSize())]
    # u index of each coordinate
    u_index = {}
    for name in names:
        for other in names:
            cs.get(other).setSpeedValue(state, 0.0)
        cs.get(name).setSpeedValue(state, 1.0)
        u_index[name] = int(np.argmax([state.getU().get(i) for i in range(state.getNU())]))
    # coordinates in joint order: hip (rz, tx, ty), knee, ankle; the femur frame's angle rz is
    # the thigh u angle + π/2 (u = femur −y)
    rz, tx, ty, knee_name, ankle_name = names
    series = {  # (n, 3): value, first and second derivative
        rz: _series(frames, "thigh_angle", "rad") + np.array([np.pi / 2, 0.0, 0.0]),
        tx: _series(frames, "hip_x", "m"),
        ty: _series(frames, "hip_y", "m"),
        knee_name: _series(frames, "knee_angle_r", "rad"),
        ankle_name: _series(frames, "ankle_angle_r", "rad"),
    }
    solver = osim.InverseDynamicsSolver(model)
    out = {j: np.zeros(len(frames)) for j in JOINTS}
    for k in range(len(frames)):
        state.setTime(float(frames["time_s"].iloc[k]))
        udot = osim.Vector(state.getNU(), 0.0)
        for name in names:
            q, qd, qdd = (float(v) for v in series[name][k])
            cs.get(name).setValue(state, q, False)
            cs.get(name).setSpeedValue(state, qd)
            udot.set(u_index[name], qdd)
        model.realizeVelocity(state)
        tau = solver.solve(state, udot)
        out["hip_flexion_r"][k] = tau.get(u_index[rz])
        out["knee_angle_r"][k] = tau.get(u_index[knee_name])
        out["ankle_angle_r"][k] = tau.get(u_index[ankle_name])
    return out


@pytest.mark.opensim
def test_opensim_live_on_the_fixture(segments, frames, tmp_path):
    """OpenSim, rebuilt from the fixture alone, reproduces the full model's moments (moving knee)
    and the frozen-knee ones, and so agrees with FCCF exactly for the frozen knee."""
    osim = pytest.importorskip("opensim")
    knots = pd.read_csv(DATA / "knee_r_translation.csv")
    moving = _opensim_moments(osim, segments, frames, knots, tmp_path)
    fixed = _opensim_moments(osim, segments, frames, None, tmp_path)
    ours = fccf_moments(segments, frames)
    for j in JOINTS:
        np.testing.assert_allclose(moving[j], _opensim(frames, j), atol=1e-4, err_msg=j)
        np.testing.assert_allclose(fixed[j], _opensim(frames, j, fixed=True), atol=1e-4,
                                   err_msg=j)
        np.testing.assert_allclose(ours[j], fixed[j], atol=1e-4, err_msg=j)
