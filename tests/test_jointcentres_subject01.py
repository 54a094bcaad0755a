"""subject01: joint centres from the static + walking markers vs OpenSim's scaled model and IK.

Ours: :func:`fccf.motion.jointcentres.joint_centres_from_trials` on ``subject01_static.trc`` and
``subject01_walk.trc`` (preset ``opensim_gait10dof18musc``, Harrington hip). Reference: the
joint centres of ``subject01_scaled.osim`` set to each frame of OpenSim's own IK
(``subject01_walk_IK.mot``), written by ``tools/make_jointcentre_fixtures.py`` into
``tests/data/opensim/`` (with the IK's marker tracking errors and the model's landmarks).

Measured on this commit, RMS over the 151 frames, mm, 3-D / sagittal (X-Y):

=========  ===========  ==========
centre     3-D          sagittal
=========  ===========  ==========
hip_r      42.1         35.0
hip_l      41.7         34.2
knee_r     30.1         27.2
knee_l     29.3         24.3
ankle_r    17.0         14.5
ankle_l    25.1         19.2
=========  ===========  ==========

The issue's target (10 mm RMS per frame) is **not met** by these marker-based centres; it is met
(≤ 0.10 mm per frame) by the scaled model posed by our inverse kinematics on the same markers
(``test_our_inverse_kinematics_reproduces_opensims_and_its_centres``). Model-based static
calibration with cluster tracking gives 25-27 mm (``test_model_calibrated_centres_vs_opensim_ik``).
The reasons are measured in ``test_the_differences_come_from_the_planar_model_and_its_ik``:

* the model is planar (10 dof: no pelvis list/rotation, no hip ab/adduction or rotation), so its
  IK cannot follow the subject: the model's thigh and shank markers are 15-36 mm RMS (3-D) from
  the measured ones (OpenSim's own IK tracking error), larger than the target itself;
* the model's hip centres are not where Harrington's regression puts them: applied to the
  model's own ASIS and sacral markers, the regression is 39 mm (right) and 41 mm (left) from the
  scaled model's hips (mostly anterior: 35 / 40 mm) — the generic model is scaled, not fitted to a
  regression;
* the model's knee centre (the tibia origin, which moves with the knee angle along the
  translation splines of the ``knee_*`` CustomJoint) lies 21.6 mm (right) / 10.8 mm (left) below
  the mid-point of the model's own epicondyle markers, RMS over the trial; the ankle centre is
  1.8 mm (right) / 10.1 mm (left) from the model's malleoli mid-point in the sagittal plane.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from fccf.motion.io import read_trc
from fccf.motion.jointcentres import hip_joint_centres, joint_centres_from_trials

DATA = Path(__file__).resolve().parents[1] / "src" / "fccf" / "data" / "opensim_gait10dof18musc"
FIX = Path(__file__).parent / "data" / "opensim"
CENTRES = ("hip_r", "hip_l", "knee_r", "knee_l", "ankle_r", "ankle_l")

#: measured (module docstring) + about 15 %: 3-D RMS bounds, m
BOUND_3D = {"hip": 0.050, "knee": 0.035, "ankle": 0.030}


@pytest.fixture(scope="module")
def ours():
    return joint_centres_from_trials(
        read_trc(DATA / "subject01_static.trc"), read_trc(DATA / "subject01_walk.trc")
    )


@pytest.fixture(scope="module")
def ik():
    return pd.read_csv(FIX / "subject01_ik_joint_centres.csv")


def _xyz(table: pd.DataFrame, name: str) -> np.ndarray:
    return table[[f"{name}_{a}_m" for a in "xyz"]].to_numpy()


def _rms(d: np.ndarray) -> float:
    return float(np.sqrt(np.mean((d**2).sum(axis=1))))


def test_subject01_static_calibration_and_walking_fit_residuals(ours):
    """The clusters are rigid to ~1 mm: static residual < 0.5 mm (measured 0.12-0.25 mm),
    walking median < 2 mm (0.50-1.38 mm) and max < 4 mm (1.7-2.9 mm) for every segment."""
    assert set(ours.calibrations) == {"pelvis", "thigh_r", "shank_r", "thigh_l", "shank_l"}
    for cal in ours.calibrations.values():
        assert cal.static_residual_m < 0.5e-3
    assert (ours.residual_m.median() < 2e-3).all()
    assert (ours.residual_m.max() < 4e-3).all()
    assert ours.valid.to_numpy().all() and len(ours.time) == 151
    assert 0.20 < ours.pelvis["pelvic_width_m"] < 0.32  # 262 mm
    assert 0.15 < ours.pelvis["pelvic_depth_m"] < 0.25  # 199 mm


def test_subject01_centres_vs_opensim_ik(ours, ik):
    np.testing.assert_allclose(ours.time, ik["time_s"].to_numpy(), atol=6e-4)  # trc: ms
    for c in CENTRES:
        d = ours.centres[c] - _xyz(ik, c)
        assert _rms(d) < BOUND_3D[c.split("_")[0]], (c, _rms(d))
        assert _rms(d[:, :2]) <= _rms(d)


@pytest.mark.xfail(strict=True, reason="marker-based centres (Harrington hip, epicondyle and "
                   "malleolus mid-points) are 17-42 mm from the planar model's centres placed by "
                   "its IK; with the scaled model (our IK) they are within 0.1 mm, see "
                   "test_our_inverse_kinematics_reproduces_opensims_and_its_centres")
def test_subject01_centres_within_10mm_of_opensim_ik(ours, ik):
    for c in CENTRES:
        assert _rms(ours.centres[c] - _xyz(ik, c)) <= 0.010, c


def test_the_differences_come_from_the_planar_model_and_its_ik(ik):
    err = pd.read_csv(FIX / "subject01_ik_marker_errors.csv")
    for side in "RL":
        for seg in ("Thigh", "Shank"):
            for part in ("Upper", "Front", "Rear"):
                e = err[f"{side}.{seg}.{part}_m"].to_numpy()
                assert np.sqrt(np.mean(e**2)) > 0.014, (side, seg, part)
    land = pd.read_csv(FIX / "subject01_model_landmarks.csv").set_index("name")

    def p(name: str) -> np.ndarray:
        return land.loc[name, ["x_m", "y_m", "z_m"]].to_numpy(dtype=float)

    hips = hip_joint_centres(p("R.ASIS"), p("L.ASIS"), p("V.Sacral"))  # in the pelvis frame
    for s, dist in (("r", 0.0393), ("l", 0.0414)):
        d = hips[f"hip_{s}"][0] - p(f"hip_{s}")
        assert np.linalg.norm(d) == pytest.approx(dist, abs=0.001)
        assert d[0] > 0.030  # the regression is anterior of the model's hip
    for s, below in (("r", 0.0216), ("l", 0.0108)):
        d = _xyz(ik, f"knee_{s}") - _xyz(ik, f"kneeepi_{s}")
        assert np.mean(d[:, 1]) == pytest.approx(-below, abs=0.001)
    d = _xyz(ik, "ankle_r") - _xyz(ik, "anklemall_r")
    assert _rms(d[:, :2]) < 0.003


@pytest.mark.opensim
def test_fixtures_are_what_opensim_computes_now():
    """Live: rerun the fixture tool's computation with the installed opensim package."""
    pytest.importorskip("opensim")
    from tool_scripts import load_script

    module = load_script("tools/make_jointcentre_fixtures.py")
    centres, errors, _ = module.compute()
    for table, name in ((centres, "subject01_ik_joint_centres.csv"),
                        (errors, "subject01_ik_marker_errors.csv")):
        committed = pd.read_csv(FIX / name)
        np.testing.assert_allclose(table.to_numpy(), committed.to_numpy(), rtol=0, atol=1e-5)


# --------------------------------------------------------------------- from the scaled model
#: Marker weights of OpenSim's own IK of this trial (opensim-models, Pipelines/Gait10dof18musc/
#: IK/Setup_IK.xml, Apache-2.0): pelvis markers and Top.Head 3, heels and toe tips 2, the knee
#: and ankle markers not used, every other marker 1.
IK_WEIGHTS_HIGH = {"Top.Head": 3.0, "R.ASIS": 3.0, "L.ASIS": 3.0, "V.Sacral": 3.0,
                   "R.Heel": 2.0, "L.Heel": 2.0, "R.Toe.Tip": 2.0, "L.Toe.Tip": 2.0}
IK_WEIGHTS_OFF = [f"{s}.{m}" for s in "RL" for m in ("Knee.Lat", "Knee.Med", "Ankle.Lat",
                                                     "Ankle.Med")]


def opensim_example_ik_weights(mk) -> dict[str, float]:
    w = {m: IK_WEIGHTS_HIGH.get(m, 1.0) for m in mk.markers}
    w.update({m: 0.0 for m in IK_WEIGHTS_OFF})
    return w


@pytest.fixture(scope="module")
def mk():
    from fccf.bodies.modelik import ModelKinematics

    return ModelKinematics.from_osim(DATA / "subject01_scaled.osim")


def test_forward_kinematics_of_opensims_ik_is_opensims(mk, ik):
    """The scaled model posed by OpenSim's IK .mot (fccf.bodies.modelik forward kinematics) puts its
    joint centres and markers where OpenSim 4.6 puts them (fixtures rounded to 0.01 mm)."""
    from fccf.bodies.modelik import coordinates_from_ik_mot

    t, q = coordinates_from_ik_mot(DATA / "subject01_walk_IK.mot", mk)
    got = mk.joint_centres(q, list(CENTRES))
    for c in CENTRES:
        np.testing.assert_allclose(got[c], _xyz(ik, c), rtol=0, atol=1.5e-5, err_msg=c)
    walk = read_trc(DATA / "subject01_walk.trc").to_metres()
    err = pd.read_csv(FIX / "subject01_ik_marker_errors.csv")
    names = [c[:-2] for c in err.columns if c.endswith("_m") and not c.endswith("_sag_m")]
    pos = mk.marker_positions(q, names)
    for m in names:
        d = np.linalg.norm(pos[m] - walk.positions[m], axis=1)
        np.testing.assert_allclose(d, err[f"{m}_m"], rtol=0, atol=1.5e-5, err_msg=m)


def test_our_inverse_kinematics_reproduces_opensims_and_its_centres(mk, ik):
    """fccf.bodies.modelik.inverse_kinematics on the walking markers with the weights of OpenSim's
    IK of
    this trial: coordinates within 0.002 rad (measured 0.0010) and 0.1 mm (0.05 mm) of OpenSim's
    .mot, joint centres within 0.3 mm per frame (measured ≤ 0.10 mm, RMS 0.012–0.029 mm) of the
    model's centres placed by OpenSim — the issue's 10 mm target, met with the scaled model."""
    from fccf.bodies.modelik import coordinates_from_ik_mot, inverse_kinematics

    walk = read_trc(DATA / "subject01_walk.trc").to_metres()
    res = inverse_kinematics(mk, walk.positions, opensim_example_ik_weights(mk))
    _, ref = coordinates_from_ik_mot(DATA / "subject01_walk_IK.mot", mk)
    for c in mk.free_coordinates:
        tol = 1e-4 if c.endswith(("_tx", "_ty")) else 2e-3
        np.testing.assert_allclose(res.coordinates[c], ref[c], rtol=0, atol=tol, err_msg=c)
    got = mk.joint_centres(res.coordinates, list(CENTRES))
    for c in CENTRES:
        d = np.linalg.norm(got[c] - _xyz(ik, c), axis=1)
        assert d.max() < 3e-4, (c, d.max())
        assert _rms(got[c] - _xyz(ik, c)) <= 0.010
    # the marker tracking errors are OpenSim's (the planar model cannot follow the thigh)
    err = pd.read_csv(FIX / "subject01_ik_marker_errors.csv")
    np.testing.assert_allclose(res.marker_error_m["R.Thigh.Front"], err["R.Thigh.Front_m"],
                               atol=3e-4)
    # and in the sagittal plane, OpenSim's X-Y distance (what the planar IK can change)
    for m in [c[: -len("_sag_m")] for c in err.columns if c.endswith("_sag_m")]:
        if m in res.marker_error_sagittal_m:  # (measured within 0.07 mm)
            np.testing.assert_allclose(res.marker_error_sagittal_m[m], err[f"{m}_sag_m"],
                                       atol=3e-4, err_msg=m)
    assert abs(res.lateral_offset_m) < 1e-3  # the walk is along the model's plane


def test_model_calibrated_centres_vs_opensim_ik(ik):
    """Model-based calibration (the scaled model's centres placed in the static trial, carried by
    the pelvis and shank clusters): 3-D RMS hip 26.9 / 25.0, knee 21.4 / 25.0, ankle 23.2 / 27.3
    mm (right / left; sagittal 11.8–16.7 mm) from the model's centres placed by its IK — the
    systematic hip offset of the regression is gone (42 → 25–27 mm), what remains is the 3-D
    cluster poses against the planar model's (no pelvic list or rotation, no hip ab/adduction)."""
    jc = joint_centres_from_trials(read_trc(DATA / "subject01_static.trc"),
                                   read_trc(DATA / "subject01_walk.trc"),
                                   model=DATA / "subject01_scaled.osim")
    measured = {"hip_r": 26.9, "hip_l": 25.0, "knee_r": 21.4, "knee_l": 25.0, "ankle_r": 23.2,
                "ankle_l": 27.3}
    for c, mm in measured.items():
        assert 1e3 * _rms(jc.centres[c] - _xyz(ik, c)) == pytest.approx(mm, abs=1.5), c
        assert 1e3 * _rms((jc.centres[c] - _xyz(ik, c))[:, :2]) < 18.0, c
