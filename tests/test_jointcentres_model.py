"""Joint centres from a scaled OpenSim model (fccf.bodies.modelik,
fccf.motion.jointcentres.model_static_centres)
on a known skeleton.

The skeleton is a small planar OpenSim model written below (``SYNTH``): a pelvis on a PlanarJoint
(rz, tx, ty), a femur on a PinJoint ``hip_r`` at (−0.07, −0.07, 0.08) in the pelvis, a tibia on a
CustomJoint ``knee_r`` whose origin moves with the knee angle k (translations 0.01 k along x and
−0.40 + 0.005 k along y of the femur, 0.01 along z), a talus on a PinJoint ``ankle_r`` at
(0, −0.42, 0) in the tibia, with 3-D marker clusters on every body. Its forward kinematics is
worked by hand in :func:`hand_fk` (planar rotations about z):

    pelvis origin o_p = (tx, ty), angle rz;      hip  = o_p + R(rz)(−0.07, −0.07), z 0.08
    femur angle θ_f = rz + h, origin = hip;      knee = hip + R(θ_f)(0.01 k, −0.40 + 0.005 k)
    tibia angle θ_t = θ_f + k, origin = knee, z 0.09;  ankle = knee + R(θ_t)(0, −0.42)
    talus angle θ_f + k + a, origin = ankle;     marker = origin + R(angle) (x, y), z = z_body + z

Markers generated from it (no noise) give the coordinates back by the inverse kinematics and the
joint centres back by the model-based calibration to 1e-9.
"""

from __future__ import annotations

import numpy as np
import pytest

from fccf.bodies.modelik import (
    ModelKinematics,
    coordinates_from_ik_mot,
    inverse_kinematics,
    read_ik_task_weights,
)
from fccf.bodies.osim import parse_osim
from fccf.exceptions import DataError
from fccf.gait.lab import _knee_dpdq
from fccf.motion.jointcentres import joint_centres_from_trials, model_static_centres
from fccf.motion.markersets import MarkerSet

MARKERS = {
    "pelvis": {"RA": (0.02, 0.03, 0.13), "LA": (0.03, 0.03, -0.13), "SA": (-0.17, 0.04, 0.0)},
    "femur_r": {"T1": (0.05, -0.20, 0.09), "T2": (0.10, -0.28, 0.0), "T3": (0.04, -0.34, 0.08),
                "E1": (0.0, -0.42, 0.06), "E2": (0.0, -0.43, -0.06)},
    "tibia_r": {"S1": (-0.02, -0.06, 0.07), "S2": (0.05, -0.10, 0.02), "S3": (-0.01, -0.15, 0.08),
                "M1": (0.0, -0.43, 0.05), "M2": (0.0, -0.41, -0.03)},
    "talus_r": {"HE": (-0.07, -0.03, 0.0), "MF": (0.08, 0.0, 0.03), "TO": (0.20, -0.04, 0.0)},
}
Z_BODY = {"pelvis": 0.0, "femur_r": 0.08, "tibia_r": 0.09, "talus_r": 0.09}
COORDS = ("rz", "tx", "ty", "hip", "knee", "ankle")


def _coord(name: str) -> str:
    return (f"<Coordinate name=\"{name}\"><default_value>0</default_value><range>-3 3</range>"
            "<clamped>false</clamped><locked>false</locked></Coordinate>")


def _frame(name: str, body: str, t: str) -> str:
    return (f"<PhysicalOffsetFrame name=\"{name}\"><socket_parent>{body}</socket_parent>"
            f"<translation>{t}</translation><orientation>0 0 0</orientation>"
            "</PhysicalOffsetFrame>")


def _axis(name: str, coord: str, axis: str, fun: str) -> str:
    return (f"<TransformAxis name=\"{name}\"><coordinates>{coord}</coordinates><axis>{axis}</axis>"
            f"{fun}</TransformAxis>")


def _lin(a: float, b: float) -> str:
    return (f"<LinearFunction name=\"function\"><coefficients>{a} {b}</coefficients>"
            "</LinearFunction>")


def _const(v: float) -> str:
    return f"<Constant name=\"function\"><value>{v}</value></Constant>"


def _joint(tag: str, name: str, parent: str, child: str, coords: str, pt: str, ct: str,
           extra: str = "") -> str:
    return (f"<{tag} name=\"{name}\"><socket_parent_frame>{parent}_offset</socket_parent_frame>"
            f"<socket_child_frame>{child}_offset</socket_child_frame><coordinates>{coords}"
            f"</coordinates><frames>{_frame(parent + '_offset', _path(parent), pt)}"
            f"{_frame(child + '_offset', _path(child), ct)}</frames>{extra}</{tag}>")


def _path(body: str) -> str:
    return "/ground" if body == "ground" else f"/bodyset/{body}"


def _synth() -> str:
    bodies = "".join(
        f"<Body name=\"{b}\"><mass>{m}</mass><mass_center>0 -0.1 0</mass_center>"
        "<inertia>0.1 0.1 0.1 0 0 0</inertia></Body>"
        for b, m in (("pelvis", 10), ("femur_r", 8), ("tibia_r", 3), ("talus_r", 1)))
    knee_st = "<SpatialTransform>" + "".join((
        _axis("rotation1", "knee", "0 0 1", _lin(1, 0)),
        _axis("rotation2", "", "1 0 0", _const(0)),
        _axis("rotation3", "", "0 1 0", _const(0)),
        _axis("translation1", "knee", "1 0 0", _lin(0.01, 0)),
        _axis("translation2", "knee", "0 1 0", _lin(0.005, -0.40)),
        _axis("translation3", "", "0 0 1", _const(0.01)),
    )) + "</SpatialTransform>"
    joints = "".join((
        _joint("PlanarJoint", "ground_pelvis", "ground", "pelvis",
               _coord("rz") + _coord("tx") + _coord("ty"), "0 0 0", "0 0 0"),
        _joint("PinJoint", "hip_r", "pelvis", "femur_r", _coord("hip"), "-0.07 -0.07 0.08",
               "0 0 0"),
        _joint("CustomJoint", "knee_r", "femur_r", "tibia_r", _coord("knee"), "0 0 0", "0 0 0",
               knee_st),
        _joint("PinJoint", "ankle_r", "tibia_r", "talus_r", _coord("ankle"), "0 -0.42 0",
               "0 0 0"),
    ))
    markers = "".join(
        f"<Marker name=\"{n}\"><socket_parent_frame>/bodyset/{b}</socket_parent_frame>"
        f"<location>{' '.join(map(str, p))}</location><fixed>false</fixed></Marker>"
        for b, ms in MARKERS.items() for n, p in ms.items())
    return (f"<?xml version=\"1.0\"?><OpenSimDocument Version=\"40000\"><Model name=\"synth\">"
            f"<gravity>0 -9.80665 0</gravity><BodySet name=\"bodyset\"><objects>{bodies}</objects>"
            f"</BodySet><JointSet name=\"jointset\"><objects>{joints}</objects></JointSet>"
            f"<MarkerSet name=\"markerset\"><objects>{markers}</objects></MarkerSet>"
            "</Model></OpenSimDocument>")


SYNTH = _synth()


def _rot(a: np.ndarray, v) -> np.ndarray:
    c, s = np.cos(a), np.sin(a)
    return np.stack([c * v[0] - s * v[1], s * v[0] + c * v[1]], axis=-1)


def hand_fk(q: dict[str, np.ndarray]) -> tuple[dict[str, np.ndarray], dict[str, np.ndarray]]:
    """Markers and joint centres ``(n, 3)`` of SYNTH at ``q`` (module docstring)."""
    rz, k = q["rz"], q["knee"]
    o_p = np.stack([q["tx"], q["ty"]], axis=1)
    hip = o_p + _rot(rz, (-0.07, -0.07))
    th_f = rz + q["hip"]
    knee = hip + _rot(th_f, (0.01 * k, -0.40 + 0.005 * k))
    th_t = th_f + k
    ankle = knee + _rot(th_t, (0.0, -0.42))
    pose = {"pelvis": (o_p, rz), "femur_r": (hip, th_f), "tibia_r": (knee, th_t),
            "talus_r": (ankle, th_t + q["ankle"])}
    n = len(rz)

    def with_z(xy: np.ndarray, z: float) -> np.ndarray:
        return np.column_stack([xy, np.full(n, z)])

    marks = {m: with_z(pose[b][0] + _rot(pose[b][1], p[:2]), Z_BODY[b] + p[2])
             for b, ms in MARKERS.items() for m, p in ms.items()}
    centres = {"hip_r": with_z(hip, 0.08), "knee_r": with_z(knee, 0.09),
               "ankle_r": with_z(ankle, 0.09)}
    return marks, centres


def motion(n: int, phase: float = 0.0) -> dict[str, np.ndarray]:
    t = np.linspace(0.0, 1.0, n) + phase
    return {"rz": 0.1 * np.sin(2 * np.pi * t), "tx": 0.2 + 1.2 * t, "ty": 0.95 + 0.02 * t,
            "hip": 0.5 * np.sin(2 * np.pi * t + 0.3), "knee": -0.6 + 0.55 * np.cos(2 * np.pi * t),
            "ankle": 0.25 * np.sin(4 * np.pi * t)}


@pytest.fixture(scope="module")
def mk() -> ModelKinematics:
    return ModelKinematics.from_osim(parse_osim(SYNTH, source="synth.osim"))


def test_forward_kinematics_matches_the_hand_worked_skeleton(mk):
    q = motion(25)
    marks, centres = hand_fk(q)
    ours = mk.marker_positions(q)
    for m, xyz in marks.items():
        np.testing.assert_allclose(ours[m], xyz, rtol=0, atol=1e-12, err_msg=m)
    got = mk.joint_centres(q, ["hip_r", "knee_r", "ankle_r"])
    for c, xyz in centres.items():
        np.testing.assert_allclose(got[c], xyz, rtol=0, atol=1e-12, err_msg=c)
    assert mk.z_origin["tibia_r"] == pytest.approx(0.09)


def test_inverse_kinematics_recovers_the_coordinates(mk):
    q = motion(30)
    marks, _ = hand_fk(q)
    res = inverse_kinematics(mk, marks)
    for c in COORDS:
        np.testing.assert_allclose(res.coordinates[c], q[c], rtol=0, atol=1e-8, err_msg=c)
    assert res.converged.all() and np.max(res.rms_error_m) < 1e-9
    assert np.nanmax(res.marker_error_m.to_numpy()) < 1e-9


def test_inverse_kinematics_weights_and_gaps(mk):
    """A marker hidden in some frames drops out there; a marker with weight 0 is ignored, even
    when it is far off (the model's own 16 markers, 2 equations each, over-determine 6)."""
    q = motion(12)
    marks, _ = hand_fk(q)
    marks = {k: v.copy() for k, v in marks.items()}
    marks["T2"][3:6] = np.nan
    marks["E1"] = marks["E1"] + 0.05  # a wrong marker, weighted 0
    w = {m: 1.0 for m in marks}
    w["E1"] = 0.0
    w["RA"] = 3.0
    res = inverse_kinematics(mk, marks, w)
    for c in COORDS:
        np.testing.assert_allclose(res.coordinates[c], q[c], rtol=0, atol=1e-8, err_msg=c)
    assert np.isnan(res.marker_error_m["T2"].to_numpy()[3:6]).all()
    assert "E1" not in res.marker_error_m


def test_a_lateral_offset_is_in_the_3d_errors_only(mk):
    """Every marker 0.5 m along z (a lab origin to the side of the walkway) and one marker 4 cm
    along z alone: a planar model cannot follow either, so the coordinates are those of the
    markers as made (the z residuals are constants); the 3-D errors carry the offsets, the
    sagittal ones do not, and ``lateral_offset_m`` is the weighted mean offset."""
    q = motion(20)
    marks, _ = hand_fk(q)
    shifted = {k: v + np.array([0.0, 0.0, 0.5]) for k, v in marks.items()}
    shifted["T2"] = shifted["T2"] + np.array([0.0, 0.0, 0.04])
    w = {m: 1.0 for m in marks}
    w["RA"] = 3.0
    res = inverse_kinematics(mk, shifted, w)
    for c in COORDS:
        np.testing.assert_allclose(res.coordinates[c], q[c], rtol=0, atol=1e-8, err_msg=c)
    err, sag = res.marker_error_m, res.marker_error_sagittal_m
    assert list(sag.columns) == list(err.columns) and sag.shape == err.shape
    assert np.nanmax(sag.to_numpy()) < 1e-9
    np.testing.assert_allclose(err.drop(columns="T2").to_numpy(), 0.5, rtol=0, atol=1e-9)
    np.testing.assert_allclose(err["T2"], 0.54, rtol=0, atol=1e-9)
    total = sum(w.values())  # (RA weighted 3)
    assert res.lateral_offset_m == pytest.approx(0.5 + 0.04 / total, abs=1e-12)
    np.testing.assert_allclose(res.rms_error_m, np.sqrt((0.25 * total + 0.54**2 - 0.25)
                                                        / total), rtol=1e-9)


def test_inverse_kinematics_errors(mk):
    q = motion(5)
    marks, _ = hand_fk(q)
    with pytest.raises(DataError, match="none of its markers"):
        inverse_kinematics(mk, {"X": marks["RA"]})
    few = {m: marks[m].copy() for m in ("RA", "LA")}
    with pytest.raises(DataError, match="fewer visible model markers than coordinates"), \
            pytest.warns(UserWarning, match="found 2 of the 16 markers"):
        inverse_kinematics(mk, few)


def test_model_calibration_places_the_model_centres_exactly(mk):
    """Static trial at one pose, walking at others: the model's joint centres placed in the
    static trial by each body's markers and carried by the pelvis / shank clusters are the
    skeleton's centres in every walking frame."""
    q_static = {k: v[:1].repeat(40) for k, v in motion(1, phase=0.13).items()}
    static, centres_static = hand_fk(q_static)
    walk, centres = hand_fk(motion(20))
    walk = {m: v for m, v in walk.items() if m not in ("E1", "E2", "M1", "M2")}
    placed = model_static_centres(static, mk, ["hip_r", "knee_r", "ankle_r"])
    for c in placed:
        np.testing.assert_allclose(placed[c].point, centres_static[c][0], atol=1e-12)
        assert placed[c].residual_m < 1e-12
    assert placed["knee_r"].body == "tibia_r" and placed["hip_r"].body == "pelvis"
    ms = MarkerSet(name="synth", markers={"heel_r": "HE", "toe_r": "TO"},
                   clusters={"pelvis": ("RA", "LA", "SA"), "thigh_r": ("T1", "T2", "T3"),
                             "shank_r": ("S1", "S2", "S3")})
    jc = joint_centres_from_trials(static, walk, ms, centres=("hip_r", "knee_r", "ankle_r"),
                                   model=mk)
    assert jc.hip_method == "model"
    for c, xyz in centres.items():
        np.testing.assert_allclose(jc.centres[c], xyz, rtol=0, atol=1e-9, err_msg=c)


def test_model_calibration_errors(mk):
    static, _ = hand_fk({k: v[:1] for k, v in motion(1).items()})
    del static["S3"], static["M1"], static["M2"]
    with pytest.raises(DataError, match="body 'tibia_r'.*needs >= 3 of its model markers"), \
            pytest.warns(UserWarning, match=r"found 2 of the 5 markers of synth.osim on the "
                                            r"bodies it places \(tibia_r\)"):
        model_static_centres(static, mk, ["knee_r"])
    with pytest.raises(DataError, match="no joint 'knee_l'"):
        model_static_centres(static, mk, ["knee_l"])


def test_static_markers_the_model_calibration_cannot_pair_by_name_are_warned_about(mk):
    """The model calibration pairs the static trial's markers with the model's by name, as the
    IK does, and had calibrated from those that matched without a word. The trial as made warns
    nothing; a model marker of a body placed (pelvis, tibia_r: 3 + 5 markers) missing next to a
    label of nearly its name (``s1`` for ``S1``) is named with it, the centres still exact from
    the other markers; fewer than half found is said with the count, before the error on the
    body left with < 3."""
    import warnings

    centres = ["hip_r", "knee_r", "ankle_r"]
    q_static = {k: v[:1].repeat(5) for k, v in motion(1, phase=0.13).items()}
    static, at = hand_fk(q_static)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        model_static_centres(static, mk, centres)
    renamed = {("s1" if k == "S1" else k): v for k, v in static.items()}
    with pytest.warns(UserWarning) as said:
        placed = model_static_centres(renamed, mk, centres, source="static.trc")
    assert [str(w.message) for w in said] == [
        "static.trc: the model calibration pairs markers by name and found 7 of the 8 markers of "
        "synth.osim on the bodies it places (pelvis, tibia_r) (not found: 'S1'); trial labels "
        "close to them: 's1' (model 'S1'): give the trial's markers the model's names (a lab "
        "marker set: [model_markers])"]
    assert placed["knee_r"].markers == ("S2", "S3", "M1", "M2")
    for c in centres:
        np.testing.assert_allclose(placed[c].point, at[c][0], atol=1e-12)
    other = {(f"lab_{k}_x" if k in MARKERS["tibia_r"] else k): v  # (all 5: 3 of 8 found)
             for k, v in static.items()}
    with pytest.raises(DataError, match="body 'tibia_r'.*needs >= 3"), \
            pytest.warns(UserWarning, match=r"found 3 of the 8 markers of synth.osim on the bodies "
                                            r"it places \(pelvis, tibia_r\) \(not found: 'S1', "
                                            r"'S2', 'S3', 'M1', 'M2'\): give"):
        model_static_centres(other, mk, centres, source="static.trc")


def test_model_calibration_pairs_a_role_under_its_model_markers_name(mk):
    """A lab whose malleoli are labelled ``LM`` and ``MM`` (the model's ``M1``, ``M2``) and whose
    static trial lacks two of the shank's model markers: ``[model_markers]`` pairs them with the
    model's, and the centres are the skeleton's, without a warning; without it the tibia has one
    of its model markers (an error naming the body)."""
    import dataclasses
    import warnings

    ren = {"M1": "LM", "M2": "MM"}
    q_static = {k: v[:1].repeat(5) for k, v in motion(1, phase=0.13).items()}
    static, _ = hand_fk(q_static)
    walk, centres = hand_fk(motion(12))
    static, walk = ({ren.get(k, k): v for k, v in d.items() if k not in ("S2", "S3")}
                    for d in (static, walk))
    ms = MarkerSet(name="lab", markers={"malleolus_lat_r": "LM", "malleolus_med_r": "MM"},
                   clusters={"pelvis": ("RA", "LA", "SA"), "shank_r": ("S1", "LM", "MM")},
                   model_markers={"malleolus_lat_r": "M1", "malleolus_med_r": "M2"})
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        jc = joint_centres_from_trials(static, walk, ms, centres=("hip_r", "knee_r", "ankle_r"),
                                       model=mk)
    for c, xyz in centres.items():
        np.testing.assert_allclose(jc.centres[c], xyz, rtol=0, atol=1e-9, err_msg=c)
    with pytest.raises(DataError, match=r"body 'tibia_r'.*found \['S1'\]"), \
            pytest.warns(UserWarning, match=r"found 1 of the 5 markers of synth.osim on the bodies "
                                            r"it places \(tibia_r\) \(not found: 'S2', 'S3', "
                                            r"'M1', 'M2'\)"):
        joint_centres_from_trials(static, walk, dataclasses.replace(ms, model_markers={}),
                                  centres=("knee_r",), model=mk)


def test_knee_centre_derivative_for_the_generalized_knee_moment(mk):
    """∂p/∂k of the moving knee centre with the femur held = R(θ_f) (0.01, 0.005)."""
    q = motion(9)
    d = _knee_dpdq(mk, q, ["right"], np.eye(3)[:, :2])["right"]
    np.testing.assert_allclose(d, _rot(q["rz"] + q["hip"], (0.01, 0.005)), atol=1e-8)


def test_read_ik_task_weights(tmp_path):
    p = tmp_path / "Setup_IK.xml"
    p.write_text(
        "<OpenSimDocument><InverseKinematicsTool><IKTaskSet><objects>"
        "<IKMarkerTask name=\"A\"><apply>true</apply><weight>3</weight></IKMarkerTask>"
        "<IKMarkerTask name=\"B\"><apply>false</apply><weight>1</weight></IKMarkerTask>"
        "</objects></IKTaskSet></InverseKinematicsTool></OpenSimDocument>")
    assert read_ik_task_weights(p) == {"A": 3.0, "B": 0.0}
    bad = tmp_path / "bad.xml"
    bad.write_text("<OpenSimDocument/>")
    with pytest.raises(DataError, match="no IKMarkerTask"):
        read_ik_task_weights(bad)


def test_coordinates_from_an_ik_mot_in_degrees(mk, tmp_path):
    q = motion(4)
    p = tmp_path / "ik.mot"
    rows = "\n".join(
        "\t".join(f"{v:.10f}" for v in [0.01 * i] + [
            np.rad2deg(q[c][i]) if c in ("rz", "hip", "knee", "ankle") else q[c][i]
            for c in COORDS]) for i in range(4))
    p.write_text("Coordinates\nversion=1\nnRows=4\nnColumns=7\ninDegrees=yes\nendheader\n"
                 "time\t" + "\t".join(COORDS) + "\n" + rows + "\n")
    t, vals = coordinates_from_ik_mot(p, mk)
    np.testing.assert_allclose(t, [0, 0.01, 0.02, 0.03])
    for c in COORDS:
        np.testing.assert_allclose(vals[c], q[c], atol=1e-9)
    p.write_text("Coordinates\ninDegrees=no\nendheader\ntime\trz\n0\t0\n")
    with pytest.raises(DataError, match="missing"):
        coordinates_from_ik_mot(p, mk)


def test_markers_the_ik_cannot_pair_by_name_are_warned_about(mk):
    """The IK pairs the trial's markers with the model's by name: a label in other case
    (``ra`` for the model's ``RA``) or another convention had been left out without a word.
    A model marker missing next to a trial label of nearly its name is named with it; fewer
    than half of the model's markers found is said with their count; the trial as made (every
    model marker present) warns nothing, and the coordinates are those of the markers paired."""
    import warnings

    q = motion(8)
    marks, _ = hand_fk(q)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        inverse_kinematics(mk, marks)
    renamed = {("ra" if k == "RA" else k): v for k, v in marks.items()}
    with pytest.warns(UserWarning) as said:
        res = inverse_kinematics(mk, renamed, source="walk.trc")
    msg = str(said[0].message)
    n = len(mk.markers)
    assert msg == (f"walk.trc: the IK pairs markers by name and found {n - 1} of the {n} markers "
                   "of synth.osim (not found: 'RA'); trial labels close to them: 'ra' (model "
                   "'RA'): give the trial's markers the model's names (a lab marker set: "
                   "[model_markers])")
    for c in COORDS:  # (the other markers still determine the pose)
        np.testing.assert_allclose(res.coordinates[c], q[c], rtol=0, atol=1e-8, err_msg=c)
    keep = sorted(marks)[: n // 2 - 1]
    other = {(k if k in keep else f"lab_{k}_x"): v for k, v in marks.items()}
    with pytest.warns(UserWarning, match=rf"found {len(keep)} of the {n} markers of synth.osim "
                                         r"\(not found: "):
        inverse_kinematics(mk, other, source="walk.trc")
