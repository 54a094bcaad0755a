"""subject01: marker-based joint moments of both legs vs OpenSim's InverseDynamicsTool.

Ours: :func:`fccf.gait.lab.lab_gait_inverse_dynamics` on ``subject01_static.trc``,
``subject01_walk.trc`` and ``subject01_walk_grf.mot`` (preset ``opensim_gait10dof18musc``,
Harrington hip, 6 Hz markers). Reference: OpenSim 4.6's InverseDynamicsTool on the scaled model
with its own IK (``subject01_walk_IK.mot``, 6 Hz) and the same GRF, written by
``tools/make_labgait_fixtures.py`` to ``tests/data/opensim/labgait_id_subject01.csv``.

Sign mapping (OpenSim's generalized forces -> ours, extensor / plantarflexor positive):
hip = −``hip_flexion_<s>_moment`` (OpenSim + = flexion), knee = +``knee_angle_<s>_moment``
(+ = extension: ``knee_angle`` increases towards extension, range −120°…10°), ankle =
−``ankle_angle_<s>_moment`` (+ = dorsiflexion). Window: the stance that starts each leg's clean
stride (its plate contact, vertical force ≥ 20 N; 47 frames per leg).

Measured on this commit, RMS difference in % of the peak |OpenSim moment| (r):

========================  ===========  ===========  ===========  ===========  ==========  ==========
centres / segments        hip R        hip L        knee R       knee L       ankle R     ankle L
========================  ===========  ===========  ===========  ===========  ==========  ==========
markers / segment_table   26.8 (.942)  38.3 (.912)  16.6 (.984)  25.6 (.959)  4.8 (.999)  6.1 (.998)
markers / .osim           26.7 (.949)  38.5 (.923)  16.9 (.983)  26.1 (.958)  5.1 (.999)  6.5 (.998)
IK hips / .osim            6.9         11.8         16.5         25.8         4.8         6.5
IK knees / .osim          25.3         36.3          6.4          7.6         5.0         6.7
IK ankles / .osim         26.7         38.0         16.3         25.4         1.0         1.0
IK, all / .osim            2.0 (.999)   3.3 (.999)   4.9 (.999)   5.4 (.998)  0.3 (1.00)  0.3 (1.00)
========================  ===========  ===========  ===========  ===========  ==========  ==========

"IK": the joint centres of OpenSim's model placed by its IK
(``tests/data/opensim/subject01_ik_joint_centres.csv``) given instead of the marker-based ones.
(peaks: hip 58.6 / 47.5, knee 64.8 / 53.6, ankle 130.3 / 108.9 N·m, right / left.) The issue's
targets (hip, knee ≤ 5 %, ankle ≤ 2 %, r ≥ 0.98) are **missed with marker-based centres** and met
(but for the knee, 4.9 / 5.4 %) when the same pipeline is given the joint centres of OpenSim's model
placed by its IK: each joint's moment error goes with its own centre (the table's middle rows), and
the marker-based centres are 17–42 mm (RMS, 3-D) from the model's (``docs/jointcentres.md``: the
regression hip is 35–40 mm anterior of the scaled model's). The knee's remaining 5 % is OpenSim's
moving-knee CustomJoint (``docs/opensim.md``: its generalized force is not the moment about a fixed
point). The segment parameters (table vs the scaled model's) change the results by < 1 point.

With the scaled model (``kinematics="model_ik"``: our IK on the markers, or ``"ik_mot"``: OpenSim's
IK) and ``knee_moment="generalized"`` (the moving knee's generalized force): hip 1.9 / 3.0 %, knee
0.7 / 1.1 %, ankle 0.3 / 0.3 %, r ≥ 0.999 — **the targets are met**
(``test_issue_targets_met_with_the_scaled_model``). ``kinematics="model_calibration"``: hip
12.7 / 11.7, knee 10.2 / 17.9, ankle 5.1 / 3.3 %.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from fccf.gait.lab import lab_gait_inverse_dynamics

DATA = Path(__file__).resolve().parents[1] / "src" / "fccf" / "data" / "opensim_gait10dof18musc"
FIX = Path(__file__).parent / "data" / "opensim"
TRIAL = tuple(DATA / f for f in ("subject01_static.trc", "subject01_walk.trc",
                                 "subject01_walk_grf.mot"))
OSIM = DATA / "subject01_scaled.osim"
SUBJECT = {"sex": "male", "height_m": 1.80, "mass_kg": 72.6}
#: ours = sign * OpenSim's generalized force
SIGN = {"hip": ("hip_flexion", -1.0), "knee": ("knee_angle", 1.0), "ankle": ("ankle_angle", -1.0)}


@pytest.fixture(scope="module")
def opensim_id() -> pd.DataFrame:
    return pd.read_csv(FIX / "labgait_id_subject01.csv")


@pytest.fixture(scope="module")
def ik_centres() -> dict[str, np.ndarray]:
    ik = pd.read_csv(FIX / "subject01_ik_joint_centres.csv")
    return {
        f"{j}_{s}": ik[[f"{j}_{s}_{a}_m" for a in "xyz"]].to_numpy()
        for j in ("hip", "knee", "ankle") for s in "rl"
    }


def stance_errors(result, ref: pd.DataFrame) -> dict[tuple[str, str], tuple[float, float]]:
    """(side, joint) -> (RMS difference in % of the peak |OpenSim|, Pearson r) in the stance
    that starts each leg's clean stride."""
    out = {}
    for side, leg in result.legs.items():
        stride = leg.strides[0]
        contact = next(c for c in result.contacts
                       if c.foot == side and c.start_s == stride.start_s)
        t = leg.gait.time_s
        np.testing.assert_allclose(ref["time_s"], t, atol=1e-5)
        frames = (t >= contact.start_s) & (t <= contact.end_s)
        assert frames.sum() == 47
        for joint, (name, sign) in SIGN.items():
            theirs = sign * ref[f"{name}_{side[0]}_moment"].to_numpy()[frames]
            ours = getattr(leg.gait, f"{joint}_Nm")[frames]
            rms = float(np.sqrt(np.mean((ours - theirs) ** 2)))
            out[(side, joint)] = (
                100.0 * rms / float(np.max(np.abs(theirs))),
                float(np.corrcoef(ours, theirs)[0, 1]),
            )
    return out


def test_pipeline_with_opensims_joint_centres_reproduces_opensim(opensim_id, ik_centres):
    """Given the model's joint centres placed by OpenSim's IK and the scaled model's segments, the
    marker pipeline (foot from the heel and toe markers, GRF by CoP assignment, 6 Hz filter,
    planar FCCF leg) reproduces OpenSim's moments in stance: hip 2.0 / 3.3 %, knee 4.9 / 5.4 %
    (OpenSim's moving knee), ankle 0.3 / 0.3 % — this also fixes the sign mapping (r > 0.99)."""
    r = lab_gait_inverse_dynamics(*TRIAL, **SUBJECT, segment_parameters=OSIM,
                                  joint_centres=ik_centres)
    err = stance_errors(r, opensim_id)
    limits = {"hip": 4.0, "knee": 6.5, "ankle": 0.6}
    for (side, joint), (pct, corr) in err.items():
        assert pct <= limits[joint], (side, joint, pct)
        assert corr >= 0.997, (side, joint, corr)


def test_marker_based_moments_vs_opensim_measured(opensim_id):
    """The measured marker-based differences (module table, segment_table segments), recorded to
    ±1.5 points so a change in them is seen; the correlation stays ≥ 0.9."""
    r = lab_gait_inverse_dynamics(*TRIAL, **SUBJECT)
    err = stance_errors(r, opensim_id)
    measured = {
        ("right", "hip"): 26.8, ("left", "hip"): 38.3, ("right", "knee"): 16.6,
        ("left", "knee"): 25.6, ("right", "ankle"): 4.8, ("left", "ankle"): 6.1,
    }
    for key, pct in measured.items():
        assert err[key][0] == pytest.approx(pct, abs=1.5), (key, err[key])
        assert err[key][1] >= 0.9, (key, err[key])


def test_each_joint_moment_error_follows_its_own_centre(opensim_id, ik_centres):
    """Replacing only one joint's marker-based centres (both legs) by the model's IK-placed ones
    cuts that joint's stance RMS difference by ≥ 2.3× (measured 2.6–5.1×), while the other
    joints' errors stay within 3 points: the misses are the joint centres."""
    base = stance_errors(lab_gait_inverse_dynamics(*TRIAL, **SUBJECT, segment_parameters=OSIM),
                         opensim_id)
    for joint in ("hip", "knee", "ankle"):
        given = {k: v for k, v in ik_centres.items() if k.startswith(joint)}
        err = stance_errors(
            lab_gait_inverse_dynamics(*TRIAL, **SUBJECT, segment_parameters=OSIM,
                                      joint_centres=given), opensim_id)
        for side in ("right", "left"):
            assert base[(side, joint)][0] / err[(side, joint)][0] >= 2.3, (joint, side)
            for other in {"hip", "knee", "ankle"} - {joint}:
                assert abs(err[(side, other)][0] - base[(side, other)][0]) <= 3.0


@pytest.mark.xfail(strict=True, reason="marker-based joint centres (regression hip, mid-points) "
                   "are 17-42 mm from the model's (module docstring): hip 27-38 %, knee 17-26 %; "
                   "the targets are met with the scaled model (test_issue_targets_met_with_the_"
                   "scaled_model)")
def test_issue_targets_with_marker_based_centres(opensim_id):
    err = stance_errors(lab_gait_inverse_dynamics(*TRIAL, **SUBJECT, segment_parameters=OSIM),
                        opensim_id)
    limits = {"hip": 5.0, "knee": 5.0, "ankle": 2.0}
    assert all(pct <= limits[j] and corr >= 0.98 for (_, j), (pct, corr) in err.items())


@pytest.mark.opensim
def test_fixture_is_what_opensim_computes_now(opensim_id):
    """Live: rerun the fixture tool's InverseDynamicsTool with the installed opensim."""
    pytest.importorskip("opensim")
    from tool_scripts import load_script

    module = load_script("tools/make_labgait_fixtures.py")
    now = module.compute()
    cols = module.COLUMNS
    np.testing.assert_allclose(now[cols].to_numpy(), opensim_id[cols].to_numpy(), atol=1.01e-4)


def test_fixture_agrees_with_the_osim_importers_opensim_run(opensim_id):
    """Two scripts ran OpenSim's InverseDynamicsTool on this trial independently
    (``tools/make_labgait_fixtures.py`` and ``benchmarks/opensim_same_work.py`` for
    ``osim_id_opensim.csv``): the same moments to the fixtures' rounding."""
    other = pd.read_csv(FIX / "osim_id_opensim.csv")
    for col in (c for c in opensim_id.columns if c != "time_s"):
        np.testing.assert_allclose(opensim_id[col], other[col], atol=1e-4)


# ------------------------------------------------------------- joint centres from the model
def _ik_weights() -> dict[str, float]:
    """Marker weights of OpenSim's own IK of this trial (opensim-models, Pipelines/
    Gait10dof18musc/IK/Setup_IK.xml, Apache-2.0): pelvis markers and Top.Head 3, heels and toe
    tips 2, knee and ankle markers not used, every other marker 1."""
    from fccf.bodies.modelik import ModelKinematics

    high = {"Top.Head": 3.0, "R.ASIS": 3.0, "L.ASIS": 3.0, "V.Sacral": 3.0, "R.Heel": 2.0,
            "L.Heel": 2.0, "R.Toe.Tip": 2.0, "L.Toe.Tip": 2.0}
    off = {f"{s}.{m}" for s in "RL" for m in ("Knee.Lat", "Knee.Med", "Ankle.Lat", "Ankle.Med")}
    return {m: 0.0 if m in off else high.get(m, 1.0)
            for m in ModelKinematics.from_osim(OSIM).markers}


MODEL_RUNS = {
    "model_ik": {"kinematics": "model_ik", "model": OSIM},
    "ik_mot": {"kinematics": "ik_mot", "model": OSIM, "ik_mot": DATA / "subject01_walk_IK.mot"},
}


@pytest.mark.parametrize("how", sorted(MODEL_RUNS))
def test_issue_targets_met_with_the_scaled_model(opensim_id, how):
    """Joint centres from the scaled model posed in every frame — by our IK on the walking
    markers (``model_ik``, OpenSim's IK weights) or by OpenSim's IK ``.mot`` — its segments, and
    the knee moment as the generalized force of the model's moving knee (``knee_moment=
    "generalized"``): hip 1.9 / 3.0 %, knee 0.7 / 1.1 %, ankle 0.3 / 0.3 % of the peak (r ≥ 0.999)
    in both stances — the issue's targets (hip, knee ≤ 5 %, ankle ≤ 2 %, r ≥ 0.98) are met."""
    kw = dict(MODEL_RUNS[how])
    if how == "model_ik":
        kw["ik_weights"] = _ik_weights()
    r = lab_gait_inverse_dynamics(*TRIAL, **SUBJECT, segment_parameters=OSIM,
                                  knee_moment="generalized", **kw)
    err = stance_errors(r, opensim_id)
    limits = {"hip": 5.0, "knee": 5.0, "ankle": 2.0}
    for (side, joint), (pct, corr) in err.items():
        assert pct <= limits[joint] and corr >= 0.98, (side, joint, pct, corr)
    measured = {"hip": (1.9, 3.0), "knee": (0.7, 1.1), "ankle": (0.3, 0.3)}
    for joint, (right, left) in measured.items():
        assert err[("right", joint)][0] == pytest.approx(right, abs=0.5)
        assert err[("left", joint)][0] == pytest.approx(left, abs=0.5)
    assert r.settings["kinematics"] == how and r.settings["knee_moment"] == "generalized"
    assert (r.model_ik is not None) == (how == "model_ik")


def test_model_kinematics_with_the_moment_about_the_knee_centre(opensim_id):
    """The same with the knee moment about the moving knee centre (the default): the knee stays
    at 4.9 / 5.3 % — the ``F · ∂p/∂q`` term of OpenSim's moving knee (``docs/opensim.md``)."""
    r = lab_gait_inverse_dynamics(*TRIAL, **SUBJECT, segment_parameters=OSIM,
                                  **MODEL_RUNS["ik_mot"])
    err = stance_errors(r, opensim_id)
    assert err[("right", "knee")][0] == pytest.approx(4.9, abs=0.5)
    assert err[("left", "knee")][0] == pytest.approx(5.3, abs=0.5)
    assert err[("right", "hip")][0] < 2.5 and err[("left", "ankle")][0] < 0.6


def test_model_calibration_vs_opensim_measured(opensim_id):
    """``kinematics="model_calibration"`` (the scaled model's centres placed in the static trial,
    carried by the clusters): hip 12.7 / 11.7 %, knee 10.2 / 17.9 %, ankle 5.1 / 3.3 % (right /
    left) — better than the regression hip (26.7 / 38.5 %) but short of the targets: the 3-D
    clusters move unlike the planar model's bodies (``docs/jointcentres.md``). Every model
    marker of the pelvis and tibias pairs with the static trial's: no warning of markers it
    cannot pair by name."""
    import warnings

    with warnings.catch_warnings():
        warnings.filterwarnings("error", message=".*pairs markers by name")
        r = lab_gait_inverse_dynamics(*TRIAL, **SUBJECT, segment_parameters=OSIM,
                                      kinematics="model_calibration", model=OSIM)
    err = stance_errors(r, opensim_id)
    measured = {("right", "hip"): 12.7, ("left", "hip"): 11.7, ("right", "knee"): 10.2,
                ("left", "knee"): 17.9, ("right", "ankle"): 5.1, ("left", "ankle"): 3.3}
    for key, pct in measured.items():
        assert err[key][0] == pytest.approx(pct, abs=1.5), (key, err[key])
    assert r.joint_centres.hip_method == "model"


def test_model_kinematics_bad_input(tmp_path):
    from fccf.exceptions import DataError

    with pytest.raises(DataError, match="kinematics must be one of"):
        lab_gait_inverse_dynamics(*TRIAL, **SUBJECT, kinematics="magic")
    with pytest.raises(DataError, match="needs model="):
        lab_gait_inverse_dynamics(*TRIAL, **SUBJECT, kinematics="model_ik")
    with pytest.raises(DataError, match="needs ik_mot="):
        lab_gait_inverse_dynamics(*TRIAL, **SUBJECT, kinematics="ik_mot", model=OSIM)
    with pytest.raises(DataError, match="knee_moment='generalized' needs"):
        lab_gait_inverse_dynamics(*TRIAL, **SUBJECT, knee_moment="generalized")
    with pytest.raises(DataError, match="foot_markers='model' needs"):
        lab_gait_inverse_dynamics(*TRIAL, **SUBJECT, foot_markers="model")
    with pytest.raises(DataError, match="needs the static trial"):
        lab_gait_inverse_dynamics(None, *TRIAL[1:], **SUBJECT)
    short = tmp_path / "ik_short.mot"
    lines = (DATA / "subject01_walk_IK.mot").read_text().splitlines()
    end = next(i for i, ln in enumerate(lines) if ln.strip().lower() == "endheader")
    short.write_text("\n".join(ln for ln in lines[: end + 2] + lines[end + 2 : end + 52]
                               if not ln.startswith("nRows")) + "\n")
    with pytest.raises(DataError, match="are not the 151 frames"):
        lab_gait_inverse_dynamics(*TRIAL, **SUBJECT, kinematics="ik_mot", model=OSIM,
                                  ik_mot=short)


def test_ik_mot_needs_no_static_trial(opensim_id):
    r = lab_gait_inverse_dynamics(None, *TRIAL[1:], **SUBJECT, segment_parameters=OSIM,
                                  kinematics="ik_mot", model=OSIM,
                                  ik_mot=DATA / "subject01_walk_IK.mot")
    err = stance_errors(r, opensim_id)
    assert err[("right", "hip")][0] < 2.5
    assert r.joint_centres.residual_m.empty and r.centre_gaps_m.empty


def test_contact_is_the_plates_contact_not_every_frame():
    """Each leg's ``contact`` is 1 where one of its plate contacts holds the foot and 0 in
    swing (it had been 1 in all 151 frames: the filtered force is never exactly 0), so the
    GRF is 0 in swing; every frame with at least 20 N of vertical force, the contact threshold
    on the raw plates, is a contact frame and the frames in contact span the stance's share of
    walking (~50-70 % of the trial with subject01's two plates)."""
    r = lab_gait_inverse_dynamics(*TRIAL, **SUBJECT)
    for side, leg in r.legs.items():
        t = leg.gait.to_dataframe()
        c = t["contact"].to_numpy().astype(bool)
        assert 0.2 < c.mean() < 0.8, (side, c.mean())
        assert (t["grf_y_N"].to_numpy()[~c] == 0.0).all()
        assert (c[t["grf_y_N"].to_numpy() >= 20.0]).all()
