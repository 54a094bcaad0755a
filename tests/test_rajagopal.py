"""OpenSim's Rajagopal2016 full-body model read projected on the sagittal plane
(``tests/data/opensim/Rajagopal2016_trimmed.osim``): its frames turned alike, its walker knees'
coupled rotations out of the plane dropped, its 80 muscles over 40 wrap cylinders.

References: central differences of the package's own path lengths (its moment arms), and
OpenSim 4.6 itself at poses where the projection changes nothing (hips, pelvis tilt and lumbar
extension moving; the folded knees and ankles at 0, where their turned axes and dropped
rotations leave the geometry as OpenSim's): with OpenSim's tangency correction running (an
inactive second wrap on every wrapped path) the 76 muscles with at most one wrap agree within
8e-6 m in length and 4.4e-5 m in hip moment arm; as the file is, OpenSim's single-wrap lengths
are the geodesic's or longer by up to 1.4e-4 m (its tangent heights uncorrected). The
gastrocnemii (two wraps each) are not compared: OpenSim's reported length for them is not its
own path's (6.2 mm off for gasmed) and it gives them a hip moment arm (−4.7e-4 m) though hip
flexion moves their whole path rigidly (the package: 1e-16).
"""

from __future__ import annotations

import sys
import warnings
from pathlib import Path

import numpy as np
import pytest

from fccf.bodies.osim import build_fccf_model, read_osim
from musclealloc.muscles.osim import OsimMusclePaths

MODEL = Path(__file__).parent / "data" / "opensim" / "Rajagopal2016_trimmed.osim"
#: poses where the projected model's geometry is OpenSim's (every other coordinate at 0)
POSES = {"hip_flexion_r": np.linspace(-0.4, 1.6, 9) + 0.003,
         "hip_flexion_l": np.linspace(1.2, -0.3, 9), "pelvis_tilt": np.linspace(-0.2, 0.2, 9),
         "lumbar_extension": np.linspace(-0.3, 0.2, 9)}


@pytest.fixture(scope="module")
def model():
    om = read_osim(MODEL, planar="project")
    return om, build_fccf_model(om)


def test_reads_projected_with_its_muscles(model):
    om, fm = model
    proj = om.projection
    assert len(fm.coordinate_names) == 16 and len(proj.held) == 21
    assert {"walker_knee_r", "walker_knee_l", "ankle_r", "ankle_l"} <= set(proj.folded)
    assert proj.coupled_dropped == {"walker_knee_r.rotation2", "walker_knee_r.rotation3",
                                    "walker_knee_l.rotation2", "walker_knee_l.rotation3"}
    assert abs(proj.dropped["walker_knee_r.rotation3"]) == pytest.approx(15.06, abs=0.01)
    paths = OsimMusclePaths(fm)
    assert len(paths.names) == 80
    assert sum(len(m.wraps) for m in paths.muscles) == 46


def test_moment_arms_are_the_lengths_derivatives(model):
    """80 muscles at 60 random poses of hips, knees and ankles: the analytic moment arms equal
    central differences (h = 1e-6) to 1e-6 m, the gastrocnemii's two wraps included."""
    _, fm = model
    paths = OsimMusclePaths(fm)
    rng = np.random.default_rng(0)
    n = 60
    vals = {f"{c}_{s}": rng.uniform(lo, hi, n) for s in "rl"
            for c, lo, hi in (("hip_flexion", -0.5, 1.5), ("knee_angle", 0.0, 2.0),
                              ("ankle_angle", -0.6, 0.5))}
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)
        arms = paths.moment_arms(vals)
        unsettled = {m: f for m, f in paths.unsettled.items()}
        for c in ("hip_flexion_r", "knee_angle_r", "ankle_angle_r"):
            up, down = dict(vals), dict(vals)
            up[c] = vals[c] + 1e-6
            down[c] = vals[c] - 1e-6
            fd = -(paths.lengths(up) - paths.lengths(down)) / 2e-6
            k = fm.coordinate_names.index(c)
            for j, name in enumerate(paths.names):
                ok = np.setdiff1d(np.arange(n), unsettled.get(name, []))
                np.testing.assert_allclose(arms[ok, j, k], fd[ok, j], rtol=0, atol=1e-6,
                                           err_msg=f"{name} about {c}")
    gas = paths.names.index("gasmed_r")
    assert np.ptp(arms[:, gas, fm.coordinate_names.index("knee_angle_r")]) > 0.01


@pytest.mark.opensim
def test_live_opensim_rajagopal_paths(model, tmp_path):
    osim = pytest.importorskip("opensim")
    sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "benchmarks"))
    import opensim_wrap_reference as ref_script

    _, fm = model
    paths = OsimMusclePaths(fm)
    lengths, arms = paths.evaluate(POSES)
    twin = tmp_path / "rajagopal_corrected.osim"
    twin.write_text(ref_script.corrected_model(MODEL.read_text(), body="pelvis"))
    k = fm.coordinate_names.index("hip_flexion_r")
    for path, tol_l, tol_r in ((twin, 1e-5, 1e-4), (MODEL, 3e-4, 1e-3)):
        m = osim.Model(str(path))
        state = m.initSystem()
        cs = m.getCoordinateSet()
        for i in range(9):
            for c, v in POSES.items():
                cs.get(c).setValue(state, float(v[i]), False)
            m.realizePosition(state)
            for j, name in enumerate(paths.names):
                if name.startswith("gas"):
                    continue
                mus = m.getMuscles().get(name)
                excess = mus.getLength(state) - lengths[i, j]
                assert -1e-12 <= excess <= tol_l, (name, i, excess)
                assert arms[i, j, k] == pytest.approx(
                    mus.computeMomentArm(state, cs.get("hip_flexion_r")), abs=tol_r), (name, i)


@pytest.mark.opensim
def test_live_opensim_rajagopal_inverse_dynamics(tmp_path):
    """OpenSim's InverseDynamicsTool on the whole Rajagopal2016 (no loads, no muscles) over a
    motion the projection leaves exact: pelvis tilt, translations, hips and lumbar extension
    moving, every other coordinate at 0 (the folded knees and ankles unmoved, their turned frames
    and dropped rotations at their neutral values). The package reads the model projected; the
    moving coordinates' generalized forces equal OpenSim's within 1e-6 N·m or N (measured 5e-9 to
    1e-8 on peaks of 26–1000: the whole body's masses and inertias through its turned-frame
    joints)."""
    osim = pytest.importorskip("opensim")
    sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "benchmarks"))
    import xml.etree.ElementTree as ET

    import opensim_reference

    from fccf.bodies.osim import inverse_dynamics_from_ik
    from fccf.motion.io import write_sto

    t = np.round(np.arange(0.0, 1.0 + 1e-9, 0.005), 6)
    w = 2 * np.pi
    # every coordinate of the file at 0 (the patellas' coupled ones left to their couplers)
    names = [c.get("name") for c in ET.parse(MODEL).getroot().iter("Coordinate")]
    motion = {"time": t, **{c: np.zeros(t.size) for c in names if not c.endswith("_beta")}}
    motion |= {"pelvis_tilt": np.degrees(0.1 * np.sin(w * t)),
              "pelvis_tx": 1.2 * t, "pelvis_ty": 0.95 + 0.02 * np.sin(2 * w * t),
              "hip_flexion_r": np.degrees(0.5 * np.sin(w * t)),
              "hip_flexion_l": np.degrees(-0.5 * np.sin(w * t)),
              "lumbar_extension": np.degrees(0.1 * np.cos(w * t))}
    mot = tmp_path / "raj_ik.mot"
    write_sto(mot, motion, name="Coordinates", in_degrees=True)
    os_id, _ = opensim_reference.inverse_dynamics_tool(
        osim, MODEL, mot, tmp_path, "raj_id", time_range=(0.2, 0.8), exclude_muscles=True)
    fm = build_fccf_model(read_osim(MODEL, planar="project"))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)  # (the held coordinates' columns)
        ours = inverse_dynamics_from_ik(fm, mot, None, lowpass_hz=None,
                                        time_range=(0.2, 0.8)).generalized_forces
    np.testing.assert_allclose(ours["time"], os_id["time"], atol=1e-9)
    for c in ("pelvis_tilt_moment", "pelvis_tx_force", "pelvis_ty_force", "hip_flexion_r_moment",
              "hip_flexion_l_moment", "lumbar_extension_moment"):
        np.testing.assert_allclose(ours[c], os_id[c], rtol=0, atol=1e-6, err_msg=c)
