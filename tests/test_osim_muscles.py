"""Muscle paths read from the ``.osim`` (:mod:`musclealloc.muscles.osim`) against OpenSim 4.6.

Reference: OpenSim's ``Muscle.getLength`` and ``computeMomentArm`` for all 18 muscles about all 10
coordinates at 24 frames of the subject01 walk and 8 poses beyond it (deep knee flexion switches
the conditional path points on), both models (fixture ``tests/data/opensim/osim_muscle_paths.csv``
by ``benchmarks/opensim_same_work.py``). Measured: lengths within 5e-12 m (the fixture's 11
digits), moment arms within 5.9e-13 m (analytic derivatives; targets 0.01 mm and 0.05 mm).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import osim_synth as syn
import pandas as pd
import pytest

from fccf.bodies.osim import build_fccf_model, parse_osim, read_osim
from musclealloc.exceptions import MuscleError
from musclealloc.muscles.osim import OsimMusclePaths, read_osim_muscles

DATA = Path(__file__).resolve().parents[1] / "src" / "fccf" / "data" / "opensim_gait10dof18musc"
FIX = Path(__file__).parent / "data" / "opensim"


def _poses(model_file: str) -> pd.DataFrame:
    trial = pd.read_csv(FIX / "osim_body_poses.csv")
    trial = trial[trial["model"] == model_file]
    extra = pd.read_csv(FIX / "osim_extra_poses.csv")
    return pd.concat([trial, extra], ignore_index=True)


@pytest.mark.parametrize("model_file", ["subject01_scaled.osim", "gait10dof18musc.osim"])
def test_lengths_and_moment_arms_equal_opensim(model_file):
    fm = build_fccf_model(read_osim(DATA / model_file))
    paths = OsimMusclePaths(fm)
    assert len(paths.names) == 18
    poses = _poses(model_file)
    ref = pd.read_csv(FIX / "osim_muscle_paths.csv")
    ref = ref[ref["model"] == model_file]
    vals = {c: poses[c].to_numpy() for c in fm.coordinate_names}
    lengths = paths.lengths(vals)
    arms = paths.moment_arms(vals)
    assert len(poses) == 32
    for j, name in enumerate(paths.names):
        r = ref[ref["muscle"] == name].set_index("frame").loc[poses["frame"]]
        np.testing.assert_allclose(lengths[:, j], r["length"], rtol=0, atol=1e-9, err_msg=name)
        for k, c in enumerate(fm.coordinate_names):
            np.testing.assert_allclose(arms[:, j, k], r[f"r_{c}"], rtol=0, atol=1e-9,
                                       err_msg=f"{name} about {c}")
    # the poses exercise the conditional points: rect_fem_r-P2 is active below -1.46 rad
    knee = vals["knee_angle_r"]
    assert np.any(knee < -1.46) and np.any(knee > -1.46)


def test_out_of_plane_offsets_matter():
    """The sagittal projection of the paths (z dropped) is not OpenSim's length: over the poses
    it is off by up to several mm for muscles whose points lie at different z."""
    fm = build_fccf_model(read_osim(DATA / "subject01_scaled.osim"))
    poses = _poses("subject01_scaled.osim")
    vals = {c: poses[c].to_numpy() for c in fm.coordinate_names}
    full = OsimMusclePaths(fm).lengths(vals)
    flat = OsimMusclePaths(fm, keep_out_of_plane=False).lengths(vals)
    assert np.all(flat <= full + 1e-15)
    assert np.max(full - flat) > 2e-3


def test_muscle_parameters_are_read():
    fm = build_fccf_model(read_osim(DATA / "subject01_scaled.osim"))
    mus = {m.name: m for m in read_osim_muscles(fm)}
    rf = mus["rect_fem_r"]
    assert rf.type == "Millard2012EquilibriumMuscle"
    assert rf.max_isometric_force == 1169.0
    assert rf.optimal_fiber_length == 0.130462375970093
    assert rf.tendon_slack_length == 0.35476611009411202
    assert rf.pennation_angle_at_optimal == 0.087266460000000004
    assert [p.kind for p in rf.points] == ["fixed", "conditional", "moving"]
    assert rf.points[1].coordinate == "knee_angle_r"
    assert rf.points[1].range == (-2.6179899999999998, -1.45997)


def _muscle_doc(path_xml: str) -> str:
    doc = syn.document([syn.body("rod")], [syn.pin("p", "ground", "rod", "q")])
    force = (
        '<ForceSet name="forceset"><objects><Thelen2003Muscle name="m1"><GeometryPath>'
        f"{path_xml}</GeometryPath><max_isometric_force>100</max_isometric_force>"
        "<optimal_fiber_length>0.1</optimal_fiber_length>"
        "<tendon_slack_length>0.2</tendon_slack_length></Thelen2003Muscle></objects></ForceSet>"
    )
    return doc.replace("</Model>", force + "</Model>")


def _points(extra: str = "") -> str:
    pp = "".join(
        f'<PathPoint name="m1-P{k}"><socket_parent_frame>/bodyset/rod</socket_parent_frame>'
        f"<location>0 {-0.1 * k} 0</location></PathPoint>"
        for k in (1, 2)
    )
    return f"<PathPointSet><objects>{pp}{extra}</objects></PathPointSet>"


def test_a_wrap_over_no_object_is_rejected():
    """(Wrapping itself: tests/test_wrapping.py.)"""
    wrap = '<PathWrapSet><objects><PathWrap name="w"/></objects></PathWrapSet>'
    fm = build_fccf_model(parse_osim(_muscle_doc(_points() + wrap), source="w.osim"))
    with pytest.raises(MuscleError, match="w.osim: muscle 'm1', wrap 'w': wrap object '' is on "
                                          "no body of the model"):
        read_osim_muscles(fm)


def test_unknown_path_point_type_is_rejected():
    bad = ('<SlidingPathPoint name="m1-P3"><socket_parent_frame>/bodyset/rod'
           "</socket_parent_frame></SlidingPathPoint>")
    fm = build_fccf_model(parse_osim(_muscle_doc(_points(bad)), source="w.osim"))
    with pytest.raises(MuscleError, match="muscle 'm1', path point 'm1-P3': path point type "
                                          "'SlidingPathPoint' is not supported"):
        read_osim_muscles(fm)


def test_two_point_path_by_hand():
    """Both points on the one body: the length is their distance (0.1 m) whatever q."""
    fm = build_fccf_model(parse_osim(_muscle_doc(_points())))
    paths = OsimMusclePaths(fm)
    q = np.linspace(-1, 1, 5)
    np.testing.assert_allclose(paths.lengths({"q": q})[:, 0], 0.1, atol=1e-15)
    np.testing.assert_allclose(paths.moment_arms({"q": q})[:, 0, 0], 0.0, atol=1e-9)


@pytest.mark.opensim
def test_live_opensim_paths():
    """OpenSim itself at 5 poses (deep knee flexion included), the scaled model."""
    osim = pytest.importorskip("opensim")
    model = osim.Model(str(DATA / "subject01_scaled.osim"))
    state = model.initSystem()
    fm = build_fccf_model(read_osim(DATA / "subject01_scaled.osim"))
    paths = OsimMusclePaths(fm)
    poses = pd.read_csv(FIX / "osim_extra_poses.csv").iloc[::2]
    vals = {c: poses[c].to_numpy() for c in fm.coordinate_names}
    lengths, arms = paths.lengths(vals), paths.moment_arms(vals)
    cs = model.getCoordinateSet()
    for i in range(len(poses)):
        for c in fm.coordinate_names:
            cs.get(c).setValue(state, float(vals[c][i]), False)
        model.realizePosition(state)
        for j, name in enumerate(paths.names):
            mus = model.getMuscles().get(name)
            assert lengths[i, j] == pytest.approx(mus.getLength(state), abs=1e-9)
            for k, c in enumerate(fm.coordinate_names):
                assert arms[i, j, k] == pytest.approx(
                    mus.computeMomentArm(state, cs.get(c)), abs=1e-9), (name, c)


_DEFAULTS = ('<defaults><Thelen2003Muscle name="default"><max_contraction_velocity>15'
             "</max_contraction_velocity><pennation_angle_at_optimal>0.1"
             "</pennation_angle_at_optimal><max_isometric_force>999</max_isometric_force>"
             "</Thelen2003Muscle></defaults>")


def test_the_files_defaults_fill_what_a_muscle_leaves_out():
    """A model's ``<defaults>`` entry of a muscle type gives the properties its muscles leave
    out (max_contraction_velocity 15, pennation 0.1), not those they give (its max isometric
    force 100 kept), as OpenSim reads the file."""
    text = _muscle_doc(_points()).replace('<Model name="synth">', '<Model name="synth">'
                                          + _DEFAULTS)
    fm = build_fccf_model(parse_osim(text, source="d.osim"))
    m = read_osim_muscles(fm)[0]
    assert (m.max_contraction_velocity, m.pennation_angle_at_optimal, m.max_isometric_force) == (
        15.0, 0.1, 100.0)


@pytest.mark.opensim
def test_live_opensim_takes_the_files_defaults(tmp_path):
    """OpenSim 4.6 reads the same: in a process of its own (OpenSim keeps a file's default
    objects for the rest of the process: every later Thelen muscle without the property would
    take them)."""
    pytest.importorskip("opensim")
    text = _muscle_doc(_points()).replace('<Model name="synth">', '<Model name="synth">'
                                          + _DEFAULTS)
    path = tmp_path / "d.osim"
    path.write_text(text)
    code = (f"m = o.Model({str(path)!r}); u = m.getMuscles().get('m1'); "
            "print(u.getMaxContractionVelocity(), u.getPennationAngleAtOptimalFiberLength(), "
            "u.getMaxIsometricForce())")
    assert syn.opensim_numbers(code, tmp_path, 3) == (15.0, 0.1, 100.0)


def test_no_coordinate_values_is_one_frame_at_the_defaults():
    """``lengths({})`` is the default pose (every coordinate at its ``default_value``), one frame:
    the same numbers as those defaults given one by one, and as a coordinate left out."""
    fm = build_fccf_model(read_osim(DATA / "subject01_scaled.osim"))
    paths = OsimMusclePaths(fm)
    defaults = {c: np.array([fm.osim.coordinates[c].default_value]) for c in fm.coordinate_names}
    want = paths.lengths(defaults)
    assert want.shape == (1, 18)
    np.testing.assert_array_equal(paths.lengths({}), want)
    first = fm.coordinate_names[0]
    np.testing.assert_array_equal(paths.lengths({first: defaults[first]}), want)
