"""The same work through OpenSim 4.6 and through ``fccf.bodies.osim``: gait10dof18musc, subject01
walk.

Inputs: the shipped package data ``src/fccf/data/opensim_gait10dof18musc/`` (model
``subject01_scaled.osim``, IK ``subject01_walk_IK.mot``, ExternalLoads ``subject01_walk_grf.xml``
with ``subject01_walk_grf.mot``), as in ``walk_Setup_ID.xml``: time range 0-2.5 s, coordinates
low-passed at 6 Hz, muscles excluded.

1. OpenSim's ``InverseDynamicsTool.run()`` and ``fccf.bodies.osim.inverse_dynamics_from_ik`` (filter
   ``"opensim"`` and ``"fccf"``) on all frames; per coordinate RMS difference, RMS in % of the
   coordinate's peak |OpenSim| and the largest difference; wall time of several runs (ms/frame:
   min / median / max) and the ratio OpenSim / fccf. The runs are interleaved (each OpenSim run
   followed by one of each fccf variant) and every timed run starts after ``gc.collect()``
   (:func:`_fresh`), so that neither side pays for the other's or earlier runs' garbage.
2. Writes the CI fixtures ``tests/data/opensim/`` (unless ``--no-fixture``):
   ``osim_id_opensim.csv`` (OpenSim's generalized forces, all frames, columns as OpenSim names
   them), ``osim_body_poses.csv`` (every body's origin x, y and angle about z in ground from
   OpenSim's kinematics at 24 frames of the IK trial, both models), ``osim_knee_spline.csv``
   (OpenSim's SimmSpline value / first / second derivative of the knee_r translations on a grid),
   ``osim_filtered_coordinates.csv`` (the coordinates as OpenSim's tool uses them: its GCV
   splines' values and first and second derivatives at 30 frames), ``osim_muscle_paths.csv``
   (every muscle's length and moment arm about every coordinate at the same 24 frames and 8
   poses beyond the trial, ``osim_extra_poses.csv``, both models), ``osim_synthetic_poses.csv``
   and ``osim_synthetic_id.csv`` (OpenSim on the hand-written ``osim_synthetic.osim`` with rotated
   frames, a PlanarJoint and polynomial / spline couplings, and its motion
   ``osim_synthetic_ik.mot``).

3. OpenSim's StaticOptimization (AnalyzeTool ``run()``, p = 2 and p = 3, with the reserve
   actuators) against the package's ID + static optimisation from the same files
   (``musclealloc.studies.osim_so``, ``mode="opensim"``, NATIVE): ms/frame, ratios, failed frames
   (``--so-only`` runs just this part; ``--so-runs 0`` skips it); each OpenSim run is followed by
   ``--runs`` package runs.

Run (needs ``pip install -e ".[opensim]"``)::

    python benchmarks/opensim_same_work.py [--runs 7] [--no-fixture] [--so-only] [--so-runs 3]
"""

from __future__ import annotations

import argparse
import gc
import json
import tempfile
import time
from pathlib import Path

import numpy as np
import pandas as pd

from fccf.bodies.osim import build_fccf_model, inverse_dynamics_from_ik, read_osim
from fccf.motion.io import read_mot

ROOT = Path(__file__).resolve().parents[1]
DATA = ROOT / "src" / "fccf" / "data" / "opensim_gait10dof18musc"
FIXTURES = ROOT / "tests" / "data" / "opensim"
OUT = ROOT / "benchmarks" / "out"
MODEL, IK, GRF_XML = "subject01_scaled.osim", "subject01_walk_IK.mot", "subject01_walk_grf.xml"
CUTOFF_HZ = 6.0
T_RANGE = (0.0, 2.5)


def _opensim():
    import opensim

    opensim.Logger.setLevelString("warn")
    opensim.Logger.removeFileSink()  # (no opensim.log in the user's working directory)
    return opensim


def run_opensim_id(osim, out_dir: Path, name: str = "osim_id") -> tuple[pd.DataFrame, float]:
    """OpenSim's InverseDynamicsTool as in walk_Setup_ID.xml; returns the table and run() time
    (the tool set up once, in ``opensim_reference.run_inverse_dynamics``)."""
    from opensim_reference import run_inverse_dynamics

    return run_inverse_dynamics(osim, DATA / MODEL, DATA, out_dir, name)


def body_poses(osim, model_file: str, frames: np.ndarray) -> pd.DataFrame:
    """Every body's origin (x, y) and angle about z in ground (OpenSim kinematics) at IK frames."""
    model = osim.Model(str(DATA / model_file))
    state = model.initSystem()
    ik = read_mot(DATA / IK, to_radians=True)
    cs = model.getCoordinateSet()
    rows = []
    for k in frames:
        row = {"model": model_file, "frame": int(k)}
        for i in range(cs.getSize()):
            c = cs.get(i)
            v = float(ik[c.getName()].iloc[k])
            c.setValue(state, v, False)
            row[c.getName()] = v
        model.realizePosition(state)
        for i in range(model.getBodySet().getSize()):
            b = model.getBodySet().get(i)
            p = b.getPositionInGround(state)
            r = b.getTransformInGround(state).R()
            row[f"{b.getName()}_x"] = p.get(0)
            row[f"{b.getName()}_y"] = p.get(1)
            row[f"{b.getName()}_angle"] = float(np.arctan2(r.get(1, 0), r.get(0, 0)))
        rows.append(row)
    return pd.DataFrame(rows)


def knee_splines(osim) -> pd.DataFrame:
    """knee_r translation1/2 (MultiplierFunction of SimmSpline) through OpenSim on a grid."""
    model = osim.Model(str(DATA / MODEL))
    st = osim.CustomJoint.safeDownCast(model.getJointSet().get("knee_r")).getSpatialTransform()
    x = np.linspace(-2.3, 2.3, 93)
    d1, d2 = [0], [0, 0]  # derivative orders (lists: cvxpy's SWIG std::vector<int> clashes)
    out = {"x": x}
    for idx, name in ((3, "tx"), (4, "ty")):
        f = st.getTransformAxis(idx).get_function()
        for order, lab in ((None, ""), (d1, "_d1"), (d2, "_d2")):
            vals = []
            for v in x:
                xv = osim.Vector(1, float(v))
                vals.append(f.calcValue(xv) if order is None else f.calcDerivative(order, xv))
            out[name + lab] = vals
    return pd.DataFrame(out)


def filtered_coordinates(osim, times: np.ndarray) -> pd.DataFrame:
    """The coordinates as OpenSim's InverseDynamicsTool processes them (pad, lowpassIIR,
    degrees -> rad, GCVSplineSet(5)): value, first and second derivative at ``times``."""
    model = osim.Model(str(DATA / MODEL))
    model.initSystem()
    sto = osim.Storage(str(DATA / IK))
    sto.pad(sto.getSize() // 2)
    sto.lowpassIIR(CUTOFF_HZ)
    model.getSimbodyEngine().convertDegreesToRadians(sto)
    splines = osim.GCVSplineSet(5, sto)
    d1, d2 = [0], [0, 0]  # derivative orders (lists: cvxpy's SWIG std::vector<int> clashes)
    out: dict[str, list[float]] = {"time": list(times)}
    labels = sto.getColumnLabels()
    for i in range(1, labels.getSize()):
        name = labels.get(i)
        f = osim.GCVSpline.safeDownCast(splines.get(name))
        for lab, order in (("", None), ("_d1", d1), ("_d2", d2)):
            out[name + lab] = [
                f.calcValue(osim.Vector(1, float(t))) if order is None
                else f.calcDerivative(order, osim.Vector(1, float(t)))
                for t in times
            ]
    return pd.DataFrame(out)


def extra_poses(n: int = 8) -> pd.DataFrame:
    """Poses beyond the trial's range (frame -1, -2, ...): deep knee flexion (the conditional
    path points of rect_fem, vas_int and med_gas switch on below -1.46 / -1.92 rad), hip flexion
    to 1.6 rad, ankle +-0.5 rad, trunk +-0.4 rad."""
    s = np.linspace(0.0, 1.0, n)
    return pd.DataFrame({
        "frame": -(np.arange(n) + 1), "pelvis_tilt": 0.3 * np.sin(5 * s), "pelvis_tx": s,
        "pelvis_ty": 0.9 + 0.1 * s, "hip_flexion_r": -0.4 + 2.0 * s,
        "knee_angle_r": -0.1 - 2.0 * s, "ankle_angle_r": 0.5 * np.cos(4 * s),
        "hip_flexion_l": 1.6 - 2.0 * s, "knee_angle_l": -2.05 + 1.9 * s,
        "ankle_angle_l": -0.5 * np.cos(3 * s), "lumbar_extension": -0.4 + 0.8 * s,
    })


def muscle_paths(osim, model_file: str, frames: np.ndarray) -> pd.DataFrame:
    """Every muscle's path length (m) and moment arm about every coordinate (m, OpenSim's
    ``computeMomentArm``) at IK frames and at :func:`extra_poses`."""
    model = osim.Model(str(DATA / model_file))
    state = model.initSystem()
    ik = read_mot(DATA / IK, to_radians=True)
    poses = pd.concat([ik.iloc[frames].assign(frame=frames), extra_poses()], ignore_index=True)
    cs = model.getCoordinateSet()
    names = [cs.get(i).getName() for i in range(cs.getSize())]
    rows = []
    for _, pose in poses.iterrows():
        k = int(pose["frame"])
        for i, name in enumerate(names):
            cs.get(i).setValue(state, float(pose[name]), False)
        model.realizePosition(state)
        muscles = model.getMuscles()
        for j in range(muscles.getSize()):
            mus = muscles.get(j)
            row = {"model": model_file, "frame": k, "muscle": mus.getName(),
                   "length": mus.getLength(state)}
            for i, name in enumerate(names):
                row[f"r_{name}"] = mus.computeMomentArm(state, cs.get(i))
            rows.append(row)
    return pd.DataFrame(rows)


SYNTH = FIXTURES / "osim_synthetic.osim"
SYNTH_IK = FIXTURES / "osim_synthetic_ik.mot"


def synthetic_motion() -> pd.DataFrame:
    """Coordinates of the synthetic model (rad, m) at 100 Hz over 1 s: sinusoids."""
    t = np.round(np.linspace(0.0, 1.0, 101), 10)
    w = 2 * np.pi
    return pd.DataFrame({
        "time": t, "rz": 0.3 * np.sin(w * t), "tx": 0.2 * t + 0.05 * np.sin(2 * w * t),
        "ty": 0.9 + 0.03 * np.cos(w * t), "bend": -0.6 + 0.7 * np.sin(w * t + 0.4),
        "flex": 0.4 * np.cos(1.5 * w * t),
    })


def synthetic_checks(osim, out_dir: Path) -> tuple[pd.DataFrame, pd.DataFrame]:
    """OpenSim on ``osim_synthetic.osim`` (a PlanarJoint to ground, a CustomJoint with a
    polynomial and a SimmSpline translation of its rotation coordinate about −z, a PinJoint and a
    WeldJoint, every frame rotated about z): body poses at 8 coordinate sets, and the
    InverseDynamicsTool on ``osim_synthetic_ik.mot`` without filtering or external loads."""
    from fccf.motion.io import write_sto

    model = osim.Model(str(SYNTH))
    state = model.initSystem()
    cs = model.getCoordinateSet()
    names = [cs.get(i).getName() for i in range(cs.getSize())]
    rows = []
    for k, x in enumerate(np.linspace(-1.0, 1.0, 8)):
        vals = {"rz": 0.5 * x, "tx": 0.3 * x, "ty": 0.9 - 0.1 * x, "bend": -1.4 * x ** 2 + 0.3,
                "flex": 0.8 * x}
        for n in names:
            cs.get(n).setValue(state, vals[n], False)
        model.realizePosition(state)
        row = {"pose": k, **vals}
        for i in range(model.getBodySet().getSize()):
            b = model.getBodySet().get(i)
            p = b.getPositionInGround(state)
            r = b.getTransformInGround(state).R()
            row[f"{b.getName()}_x"], row[f"{b.getName()}_y"] = p.get(0), p.get(1)
            row[f"{b.getName()}_angle"] = float(np.arctan2(r.get(1, 0), r.get(0, 0)))
        rows.append(row)
    write_sto(SYNTH_IK, synthetic_motion(), in_degrees=False, name="Coordinates")
    from opensim_reference import inverse_dynamics_tool

    ref, _ = inverse_dynamics_tool(osim, SYNTH, SYNTH_IK, out_dir, "synthetic_id")
    return pd.DataFrame(rows), ref


#: knot sets of the NaturalCubicSpline check: 2, 3, 4 and 6 uneven knots
SPLINE_KNOTS = (
    ([-0.5, 1.5], [0.3, -0.2]),
    ([0.0, 1.0, 2.0], [0.0, 1.0, 0.0]),
    ([-1.2, -0.1, 0.4, 1.9], [0.05, 0.6, -0.3, 0.2]),
    ([-1.0, -0.3, 0.2, 0.9, 1.7, 2.0], [0.1, -0.4, 0.35, 0.2, -0.6, 0.05]),
)


def natural_cubic_splines(osim, tmp: Path) -> pd.DataFrame:
    """OpenSim's evaluation of ``<NaturalCubicSpline>`` elements (read from XML, as a model file
    holds them; OpenSim 4 maps the type to SimmSpline): value, first and second derivative on a
    grid from 1 beyond the first knot to 1 beyond the last, and at the knots."""
    d1, d2 = [0], [0, 0]  # derivative orders (lists: cvxpy's SWIG std::vector<int> clashes)
    rows = []
    for k, (xk, yk) in enumerate(SPLINE_KNOTS):
        path = tmp / f"ncs{k}.xml"
        path.write_text(
            '<?xml version="1.0" encoding="UTF-8" ?>\n<OpenSimDocument Version="40000">'
            f'<NaturalCubicSpline name="f{k}"><x>{" ".join(map(repr, xk))}</x>'
            f'<y>{" ".join(map(repr, yk))}</y></NaturalCubicSpline></OpenSimDocument>')
        f = osim.Function.safeDownCast(osim.OpenSimObject.makeObjectFromFile(str(path)))
        xs = np.unique(np.concatenate([np.linspace(xk[0] - 1, xk[-1] + 1, 61), xk]))
        for x in xs:
            v = osim.Vector(1, float(x))
            rows.append({"set": k, "class": f.getConcreteClassName(),
                         "knots_x": " ".join(map(repr, xk)), "knots_y": " ".join(map(repr, yk)),
                         "x": float(x),
                         "value": f.calcValue(v), "d1": f.calcDerivative(d1, v),
                         "d2": f.calcDerivative(d2, v)})
    return pd.DataFrame(rows)


SYNTH_LOADS = FIXTURES / "osim_synthetic_loads.xml"
SYNTH_LOADS_MOT = FIXTURES / "osim_synthetic_loads.mot"


def synthetic_loads() -> tuple[str, pd.DataFrame]:
    """ExternalLoads for ``osim_synthetic.osim`` expressed in bodies, and their data (smooth
    functions of time at 200 Hz over 1 s): ``on_link`` applied to ``link``, force and torque
    expressed in ``base``, point expressed in ``tip``; ``on_cap`` applied to the welded ``cap``,
    force in ground, point in ``cap``; ``on_tip`` applied to ``tip``, force expressed in ``tip``,
    no point (OpenSim: the body's origin), no torque."""
    t = np.round(np.linspace(0.0, 1.0, 201), 10)
    w = 2 * np.pi
    data = pd.DataFrame({
        "time": t,
        "a_vx": 20 + 15 * np.sin(w * t), "a_vy": -30 + 10 * np.cos(w * t), "a_vz": 5 + 0 * t,
        "a_px": 0.05 + 0.02 * np.sin(2 * w * t), "a_py": -0.04 + 0.01 * t, "a_pz": 0.01 + 0 * t,
        "a_tx": 0.3 + 0 * t, "a_ty": -0.2 + 0 * t, "a_tz": 2.0 * np.sin(w * t + 0.3),
        "b_vx": -12 * np.cos(w * t), "b_vy": 40 + 8 * np.sin(3 * w * t), "b_vz": 0 * t,
        "b_px": 0.03 - 0.02 * t, "b_py": 0.02 * np.cos(w * t), "b_pz": -0.02 + 0 * t,
        "c_vx": 7 + 3 * t, "c_vy": 9 * np.sin(w * t), "c_vz": 1 + 0 * t,
    })

    def force(name, body, fin, pin, fid, pid, tid):
        return (f'<ExternalForce name="{name}"><applied_to_body>{body}</applied_to_body>'
                f"<force_expressed_in_body>{fin}</force_expressed_in_body>"
                f"<point_expressed_in_body>{pin}</point_expressed_in_body>"
                f"<force_identifier>{fid}</force_identifier><point_identifier>{pid}"
                f"</point_identifier><torque_identifier>{tid}</torque_identifier>"
                "</ExternalForce>")

    xml = ('<?xml version="1.0" encoding="UTF-8" ?>\n<OpenSimDocument Version="40000">'
           '<ExternalLoads name="synthetic_loads"><objects>'
           + force("on_link", "link", "base", "tip", "a_v", "a_p", "a_t")
           + force("on_cap", "cap", "ground", "cap", "b_v", "b_p", "")
           + force("on_tip", "tip", "tip", "ground", "c_v", "", "")
           + f"</objects><datafile>{SYNTH_LOADS_MOT.name}</datafile></ExternalLoads>"
           "</OpenSimDocument>\n")
    return xml, data


def synthetic_loads_id(osim, out_dir: Path) -> pd.DataFrame:
    """OpenSim's InverseDynamicsTool on ``osim_synthetic.osim`` / ``osim_synthetic_ik.mot`` with
    :func:`synthetic_loads` (written to the fixtures), no filtering."""
    from fccf.motion.io import write_sto

    xml, data = synthetic_loads()
    SYNTH_LOADS.write_text(xml)
    write_sto(SYNTH_LOADS_MOT, data, in_degrees=False, name="synthetic_loads")
    from opensim_reference import inverse_dynamics_tool

    return inverse_dynamics_tool(osim, SYNTH, SYNTH_IK, out_dir, "synthetic_loads_id",
                                 loads_xml=SYNTH_LOADS)[0]


ONE_MUSCLE = FIXTURES / "osim_one_muscle.osim"
#: the one-muscle model's muscles: (name, type, optimal fibre length, tendon slack length,
#: pennation at optimal, max contraction velocity, curve properties)
ONE_MUSCLES = (
    ("thelen_default", "Thelen2003Muscle", 0.10, 0.20, 0.20, 10.0, {}),
    ("thelen_custom", "Thelen2003Muscle", 0.08, 0.22, 0.0, 8.0,
     {"KshapeActive": 0.5, "KshapePassive": 4.0, "FmaxMuscleStrain": 0.5, "Af": 0.3,
      "Flen": 1.6, "fv_linear_extrap_threshold": 0.9}),
    ("degroote_default", "DeGrooteFregly2016Muscle", 0.10, 0.20, 0.20, 10.0, {}),
    ("degroote_custom", "DeGrooteFregly2016Muscle", 0.12, 0.18, 0.1, 12.0,
     {"active_force_width_scale": 1.3, "passive_fiber_strain_at_one_norm_force": 0.5}),
)


def one_muscle_model(osim):
    """A planar model (a PlanarJoint body) with the :data:`ONE_MUSCLES`, each from the ground
    origin to the body origin: path length = the body's distance from the ground origin."""
    m = osim.Model()
    m.setName("one_muscle")
    b = osim.Body("b", 1.0, osim.Vec3(0), osim.Inertia(0.1))
    m.addBody(b)
    m.addJoint(osim.PlanarJoint("free", m.getGround(), osim.Vec3(0), osim.Vec3(0), b,
                                osim.Vec3(0), osim.Vec3(0)))
    for name, kind, lo, lts, pen, vmax, props in ONE_MUSCLES:
        mus = getattr(osim, kind)()
        mus.setName(name)
        mus.setMaxIsometricForce(1000.0)
        mus.setOptimalFiberLength(lo)
        mus.setTendonSlackLength(lts)
        mus.setPennationAngleAtOptimalFiberLength(pen)
        mus.setMaxContractionVelocity(vmax)
        for k, v in props.items():
            getattr(mus, "set_" + k)(v)
        mus.addNewPathPoint(name + "-P1", m.getGround(), osim.Vec3(0, 0, 0))
        mus.addNewPathPoint(name + "-P2", b, osim.Vec3(0, 0, 0))
        m.addForce(mus)
    m.finalizeConnections()
    return m


def one_muscle_checks(osim) -> tuple[pd.DataFrame, pd.DataFrame]:
    """Writes :data:`ONE_MUSCLE` and returns OpenSim's evaluations: (1) per muscle its
    ``calcInextensibleTendonActiveFiberForce(s, 1)`` (StaticOptimization's force per unit
    activation) at path lengths 0.2-0.42 m and lengthening speeds -1.2-1.2 m/s; (2) the
    curves: DeGroote's ``calcActiveForceLengthMultiplier``, ``calcPassiveForceMultiplier``,
    ``calcForceVelocityMultiplier``; Thelen's active force-length and force-velocity through
    ``calcActiveFiberForceAlongTendon(1, l, v)`` of a unit muscle (F0 = 1, l_o = 1, v_max = 1,
    no pennation: ``f_L(l) f_V(v)``) and its passive curve as ``getPassiveForceMultiplier``
    of the model's muscle with its fibre-length state set."""
    model = one_muscle_model(osim)
    model.printToXML(str(ONE_MUSCLE))
    state = model.initSystem()
    tx = model.getCoordinateSet().get("free_coord_1")
    rows = []
    for L in np.linspace(0.2, 0.42, 23):
        for v in np.linspace(-1.2, 1.2, 13):
            tx.setValue(state, float(L))
            tx.setSpeedValue(state, float(v))
            model.realizeVelocity(state)
            for name, *_ in ONE_MUSCLES:
                mus = model.getMuscles().get(name)
                rows.append({"muscle": name, "length": mus.getLength(state),
                             "speed": mus.getLengtheningSpeed(state),
                             "force": mus.calcInextensibleTendonActiveFiberForce(state, 1.0)})
    forces = pd.DataFrame(rows)
    curves = []
    lgrid, vgrid = np.linspace(0.3, 1.9, 81), np.linspace(-1.2, 1.2, 97)
    for name, kind, lo, _lts, _pen, _vmax, props in ONE_MUSCLES:
        mus = getattr(osim, kind).safeDownCast(model.getMuscles().get(name))
        if kind == "DeGrooteFregly2016Muscle":
            for x in lgrid:
                curves.append({"muscle": name, "curve": "active", "x": x,
                               "value": mus.calcActiveForceLengthMultiplier(float(x))})
                curves.append({"muscle": name, "curve": "passive", "x": x,
                               "value": mus.calcPassiveForceMultiplier(float(x))})
            for x in vgrid:
                curves.append({"muscle": name, "curve": "velocity", "x": x,
                               "value": osim.DeGrooteFregly2016Muscle
                               .calcForceVelocityMultiplier(float(x))})
            continue
        unit = osim.Model()
        u = osim.Thelen2003Muscle(name, 1.0, 1.0, 0.5, 0.0)
        u.setMaxContractionVelocity(1.0)
        for k, v in props.items():
            getattr(u, "set_" + k)(v)
        u.addNewPathPoint("a", unit.getGround(), osim.Vec3(0))
        u.addNewPathPoint("b", unit.getGround(), osim.Vec3(1, 0, 0))
        unit.addForce(u)
        unit.initSystem()
        for x in lgrid:
            curves.append({"muscle": name, "curve": "active", "x": x,
                           "value": u.calcActiveFiberForceAlongTendon(1.0, float(x), 0.0)})
        for x in vgrid:
            curves.append({"muscle": name, "curve": "velocity", "x": x,
                           "value": u.calcActiveFiberForceAlongTendon(1.0, 1.0, float(x))})
        # the passive curve: the muscle's fibre-length state set to x l_o
        st = model.initSystem()
        mm = osim.Thelen2003Muscle.safeDownCast(model.getMuscles().get(name))
        for x in lgrid:
            mm.setFiberLength(st, float(x * lo))
            model.realizeDynamics(st)
            curves.append({"muscle": name, "curve": "passive",
                           "x": mm.getNormalizedFiberLength(st),
                           "value": mm.getPassiveForceMultiplier(st)})
    return forces, pd.DataFrame(curves)


def compare(ours: pd.DataFrame, ref: pd.DataFrame) -> dict[str, dict[str, float]]:
    """Per column: RMS difference, peak |ref|, RMS in % of the peak, largest difference."""
    out = {}
    for c in ref.columns:
        if c == "time":
            continue
        d = ours[c].to_numpy() - ref[c].to_numpy()
        peak = float(np.max(np.abs(ref[c])))
        rms = float(np.sqrt(np.mean(d**2)))
        out[c] = {"rms": rms, "peak": peak, "rms_pct_peak": 100 * rms / peak,
                  "max": float(np.max(np.abs(d)))}
    return out


def _fresh() -> None:
    """Before every timed run, of either tool: the garbage of the runs before collected, so that
    a run does not pay for a full (generation-2) collection of what the earlier ones left. Such a
    collection walks every object of the process (OpenSim's SWIG wrappers, scipy, pandas: ~150k
    here) and took 60-130 ms when the count of survivors happened to trigger it inside a timed
    run: the occasional stall of the from-files runs. OpenSim's run() is C++ and allocates no
    Python objects, so this changes nothing for it."""
    gc.collect()


def _stats(walls: list[float], n: int) -> dict[str, float]:
    ms = np.array(walls) * 1e3 / n
    return {"min": float(ms.min()), "median": float(np.median(ms)), "max": float(ms.max())}


def so_timing(runs: int, so_runs: int) -> dict:
    """OpenSim's StaticOptimization (AnalyzeTool ``run()``, p = 2 and 3, worker processes of
    ``benchmarks/opensim_static_optimization.py``, model loading outside ``run()``) against the
    package's ID + allocation from the files (``build_static_optimization(mode="opensim")``:
    model, IK, GRF and actuator files read, filtering, FCCF kinematics, ID, paths, curves; then
    ``solve_static_optimization`` with NATIVE). ms/frame min / median / max, ratios, failed
    frames."""
    import sys

    sys.path.insert(0, str(ROOT / "benchmarks"))
    from opensim_static_optimization import parse_log, run_worker

    from musclealloc.studies.osim_so import build_static_optimization, solve_static_optimization

    out: dict = {}
    for p in (2.0, 3.0):
        walls_os, text = [], ""
        files = (DATA / IK, DATA / GRF_XML, DATA / "gait10dof_Reserve_Actuators.xml")
        walls, walls_read, solves, bad = [], [], [], 0
        fm = build_fccf_model(read_osim(DATA / MODEL))
        # one untimed run first: the imports done on first use (cvxpy, the solver) stay out of
        # the timing, as OpenSim's worker imports and loads before its timed run()
        solve_static_optimization(build_static_optimization(
            DATA / MODEL, *files, mode="opensim", lowpass_hz=CUTOFF_HZ, time_range=T_RANGE), p=p)
        # interleaved: each OpenSim run followed by ``runs`` fccf runs (both sample the same
        # load of the shared machine)
        for _ in range(so_runs * runs):
            if len(walls) % runs == 0:
                wall, text = run_worker(p, T_RANGE[1], DATA, None)
                walls_os.append(wall)
            _fresh()
            t0 = time.perf_counter()
            st = build_static_optimization(DATA / MODEL, *files, mode="opensim",
                                           lowpass_hz=CUTOFF_HZ, time_range=T_RANGE)
            res = solve_static_optimization(st, p=p)
            walls.append(time.perf_counter() - t0)
            solves.append(res.solve_s)
            bad = int(np.count_nonzero(res.status != "optimal"))
            _fresh()
            t0 = time.perf_counter()  # the model read once, reused (several trials of a subject)
            st = build_static_optimization(fm, *files, mode="opensim", lowpass_hz=CUTOFF_HZ,
                                           time_range=T_RANGE)
            res = solve_static_optimization(st, p=p)
            walls_read.append(time.perf_counter() - t0)
        stats = parse_log(text)
        n = stats["frames"]
        nf = int(st.problem.n_frames)
        r = {"frames_opensim": n, "frames_fccf": nf,
             "opensim_failed": stats["failed"], "opensim_failure_reasons":
             stats["failure_reasons"], "fccf_not_optimal": bad,
             "opensim_ms_per_frame": _stats(walls_os, n),
             "fccf_ms_per_frame": _stats(walls, nf),
             "fccf_ms_per_frame_model_already_read": _stats(walls_read, nf),
             "fccf_allocation_ms_per_frame": _stats(solves, nf)}
        for key, lab in (("fccf_ms_per_frame", ""), ("fccf_ms_per_frame_model_already_read",
                                                      "_model_already_read")):
            r["ratio_median" + lab] = r["opensim_ms_per_frame"]["median"] / r[key]["median"]
            r["ratio_min" + lab] = r["opensim_ms_per_frame"]["min"] / r[key]["min"]
        out[f"p={p:g}"] = r
        print(f"SO p={p:g}: OpenSim run() {r['opensim_ms_per_frame']} ms/frame, "
              f"{stats['failed']} of {n} frames failed {stats['failure_reasons']}; fccf ID + "
              f"allocation from the files {r['fccf_ms_per_frame']} ms/frame "
              f"(of which the allocation {r['fccf_allocation_ms_per_frame']}), {bad} not "
              f"optimal; ratio of medians {r['ratio_median']:.0f}x, of minima "
              f"{r['ratio_min']:.0f}x; the model already read "
              f"{r['fccf_ms_per_frame_model_already_read']} ms/frame: ratio of medians "
              f"{r['ratio_median_model_already_read']:.0f}x, of minima "
              f"{r['ratio_min_model_already_read']:.0f}x")
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=7,
                    help="ID: runs of each tool (interleaved); SO: fccf runs after each OpenSim "
                         "run")
    ap.add_argument("--no-fixture", action="store_true")
    ap.add_argument("--so-runs", type=int, default=3,
                    help="OpenSim StaticOptimization runs per exponent (0: skip the SO part)")
    ap.add_argument("--so-only", action="store_true", help="only the static optimisation part")
    args = ap.parse_args()
    if args.so_only:
        OUT.mkdir(parents=True, exist_ok=True)
        so = so_timing(args.runs, max(args.so_runs, 1))
        (OUT / "opensim_same_work_so.json").write_text(json.dumps(so, indent=2))
        return
    osim = _opensim()
    OUT.mkdir(parents=True, exist_ok=True)
    fm = build_fccf_model(read_osim(DATA / MODEL))
    results = {}
    labels = {"opensim": ("opensim", True), "fccf": ("fccf", True),
              "opensim, model already read": ("opensim", False)}
    walls_fccf: dict[str, list[float]] = {m: [] for m in labels}
    walls_os: list[float] = []
    for mode in ("opensim", "fccf"):  # untimed: the first use's imports; the comparisons
        res = inverse_dynamics_from_ik(fm, DATA / IK, DATA / GRF_XML, lowpass_hz=CUTOFF_HZ,
                                       filter=mode, time_range=T_RANGE)
        results[mode] = res.generalized_forces
    with tempfile.TemporaryDirectory() as tmp:
        ref, _ = run_opensim_id(osim, Path(tmp))
        # interleaved: each OpenSim run followed by one run of each fccf variant, so that both
        # sample the same load of the (shared) machine
        for k in range(args.runs):
            _fresh()
            walls_os.append(run_opensim_id(osim, Path(tmp), f"r{k}")[1])
            for label, (mode, from_files) in labels.items():
                _fresh()
                t0 = time.perf_counter()
                inverse_dynamics_from_ik(DATA / MODEL if from_files else fm, DATA / IK,
                                         DATA / GRF_XML, lowpass_hz=CUTOFF_HZ, filter=mode,
                                         time_range=T_RANGE)
                walls_fccf[label].append(time.perf_counter() - t0)
    n = len(ref)
    gf = results["opensim"]
    dt = float(np.max(np.abs(gf["time"].to_numpy() - ref["time"].to_numpy())))
    print(f"frames: fccf {len(gf)}, OpenSim {n}; largest time difference {dt:.2e} s")
    results["opensim"] = compare(gf, ref)
    # filter fccf: frames at the IK samples, compared at OpenSim's nearest frames
    results["fccf"] = compare(results["fccf"].reset_index(drop=True), ref)
    phases = pd.DataFrame([
        inverse_dynamics_from_ik(DATA / MODEL, DATA / IK, DATA / GRF_XML, lowpass_hz=CUTOFF_HZ,
                                 filter="opensim", time_range=T_RANGE).timings_s
        for _ in range(args.runs)
    ]).median() * 1e3
    print("fccf phases, median ms over the 151 frames: "
          + ", ".join(f"{k} {v:.1f}" for k, v in phases.items()))
    summary = {
        "frames": n,
        "opensim_ms_per_frame": _stats(walls_os, n),
        "fccf_ms_per_frame": {m: _stats(w, n) for m, w in walls_fccf.items()},
        "comparison": results,
        "fccf_phases_ms": phases.to_dict(),
    }
    summary["ratio_median"] = {
        m: summary["opensim_ms_per_frame"]["median"] / summary["fccf_ms_per_frame"][m]["median"]
        for m in walls_fccf
    }
    print(f"{'coordinate':28s} {'peak':>9s} | opensim filter: RMS  %peak    max | fccf filter: "
          "RMS  %peak    max")
    for c in results["opensim"]:
        a, b = results["opensim"][c], results["fccf"][c]
        print(f"{c:28s} {a['peak']:9.3f} | {a['rms']:10.2e} {a['rms_pct_peak']:7.4f} "
              f"{a['max']:8.2e} | {b['rms']:8.3f} {b['rms_pct_peak']:7.3f} {b['max']:7.3f}")
    summary["ratio_min"] = {
        m: summary["opensim_ms_per_frame"]["min"] / summary["fccf_ms_per_frame"][m]["min"]
        for m in walls_fccf
    }
    s = summary
    print(f"ms/frame OpenSim InverseDynamicsTool.run(): {s['opensim_ms_per_frame']}")
    for m in walls_fccf:
        print(f"ms/frame fccf.osim.inverse_dynamics_from_ik [filter {m}]: "
              f"{s['fccf_ms_per_frame'][m]}; ratio of medians {s['ratio_median'][m]:.1f}x, "
              f"of minima {s['ratio_min'][m]:.1f}x")
    if args.so_runs > 0:
        summary["static_optimization"] = so_timing(args.runs, args.so_runs)
    (OUT / "opensim_same_work.json").write_text(json.dumps(summary, indent=2))
    if not args.no_fixture:
        FIXTURES.mkdir(parents=True, exist_ok=True)
        ref.to_csv(FIXTURES / "osim_id_opensim.csv", index=False, float_format="%.10g")
        frames = np.linspace(0, 150, 24).round().astype(int)
        poses = pd.concat([body_poses(osim, MODEL, frames),
                           body_poses(osim, "gait10dof18musc.osim", frames)])
        poses.to_csv(FIXTURES / "osim_body_poses.csv", index=False, float_format="%.12g")
        knee_splines(osim).to_csv(FIXTURES / "osim_knee_spline.csv", index=False,
                                  float_format="%.12g")
        times = ref["time"].to_numpy()[np.linspace(0, n - 1, 30).round().astype(int)]
        filtered_coordinates(osim, times).to_csv(
            FIXTURES / "osim_filtered_coordinates.csv", index=False, float_format="%.12g"
        )
        paths = pd.concat([muscle_paths(osim, MODEL, frames),
                           muscle_paths(osim, "gait10dof18musc.osim", frames)])
        paths.to_csv(FIXTURES / "osim_muscle_paths.csv", index=False, float_format="%.11g")
        extra_poses().to_csv(FIXTURES / "osim_extra_poses.csv", index=False, float_format="%.17g")
        with tempfile.TemporaryDirectory() as tmp:
            sp, sid = synthetic_checks(osim, Path(tmp))
        sp.to_csv(FIXTURES / "osim_synthetic_poses.csv", index=False, float_format="%.12g")
        sid.to_csv(FIXTURES / "osim_synthetic_id.csv", index=False, float_format="%.10g")
        with tempfile.TemporaryDirectory() as tmp:
            synthetic_loads_id(osim, Path(tmp)).to_csv(
                FIXTURES / "osim_synthetic_loads_id.csv", index=False, float_format="%.12g")
        forces, curves = one_muscle_checks(osim)
        forces.to_csv(FIXTURES / "osim_one_muscle_forces.csv", index=False,
                      float_format="%.15g")
        curves.to_csv(FIXTURES / "osim_muscle_curves.csv", index=False, float_format="%.15g")
        with tempfile.TemporaryDirectory() as tmp:
            natural_cubic_splines(osim, Path(tmp)).to_csv(
                FIXTURES / "osim_natural_cubic_spline.csv", index=False, float_format="%.17g")
        print(f"fixtures written to {FIXTURES}")


if __name__ == "__main__":
    main()
