"""Scenario kind ``osim`` (``scenarios/gait10dof18musc_walk.toml``) against OpenSim 4.6's fixtures.

References: OpenSim's InverseDynamicsTool output (``tests/data/opensim/osim_id_opensim.csv``) for
``inverse_dynamics.sto`` and its StaticOptimization p = 2 (``so_opensim_p2_activation.csv``) for
the quadratic run with ``mode = "opensim"``.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from fccf.motion.io import read_sto
from musclealloc.app.runner import run_scenario
from musclealloc.app.scenario import load_scenario
from musclealloc.exceptions import ScenarioError

ROOT = Path(__file__).resolve().parents[1]
SCN = ROOT / "scenarios" / "gait10dof18musc_walk.toml"
FIX = Path(__file__).parent / "data" / "opensim"


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory):
    out = tmp_path_factory.mktemp("osim_runs")
    scn = load_scenario(SCN, overrides={"osim.mode": "opensim"})
    res = run_scenario(scn, out)
    assert res.status == "complete", res.message
    return out / scn.name


def test_writes_opensim_named_outputs(run_dir):
    summary = json.loads((run_dir / "summary.json").read_text())
    assert summary["status"] == "complete" and summary["kind"] == "osim"
    assert summary["n_frames"] == 151
    for key in ("quadratic__NATIVE", "cubic__NATIVE", "minmax__NATIVE"):
        a = summary["allocations"][key]
        assert a["frames_by_status"] == {"optimal": 151}, key
        folder = run_dir / "allocation" / key
        act = pd.read_csv(folder / "activations.csv")
        assert list(act.columns[:3]) == ["time_s", "hamstrings_r", "bifemsh_r"]
        assert act.columns[-1] == "lumbar_extension_reserve" and act.shape == (151, 29)
        for suffix in ("activation", "force"):
            assert (folder / f"subject01_StaticOptimization_{suffix}.sto").is_file()
    assert all(c["pass"] for c in summary["checks"])


def test_inverse_dynamics_sto_equals_opensim(run_dir):
    ours = read_sto(run_dir / "inverse_dynamics.sto")
    ref = pd.read_csv(FIX / "osim_id_opensim.csv")
    assert list(ours.columns) == list(ref.columns)
    cols = [c for c in ref.columns if c != "time"]
    assert np.abs(ours[cols].to_numpy() - ref[cols].to_numpy()).max() < 1e-6


def test_quadratic_equals_opensim_static_optimization(run_dir):
    ours = pd.read_csv(run_dir / "allocation" / "quadratic__NATIVE" / "activations.csv")
    ref = pd.read_csv(FIX / "so_opensim_p2_activation.csv")
    cols = [c for c in ref.columns if c != "time"]
    assert np.abs(ours[cols].to_numpy() - ref[cols].to_numpy()).max() < 0.01


def test_minmax_reserves_mapped_to_their_columns(run_dir):
    """min/max: the joint reserves are the allocation's L1 reserves (weight 1e3), so where the
    muscles can balance a joint its reserve control is 0, and the generalized forces balance."""
    act = pd.read_csv(run_dir / "allocation" / "minmax__NATIVE" / "activations.csv")
    frames = pd.read_csv(run_dir / "allocation" / "minmax__NATIVE" / "frames.csv")
    assert frames["eom_residual"].max() <= 1.01e-4
    res = act[[c for c in act.columns if c.endswith("_reserve") and "lumbar" not in c]]
    assert np.abs(res.to_numpy()).max() < 1e-6
    muscles = act.iloc[:, 1:19].to_numpy()
    assert muscles.min() >= -1e-9 and muscles.max() <= 1 + 1e-9


def test_bad_osim_scenarios(tmp_path):
    text = SCN.read_text().replace("../src", str(ROOT / "src"))
    bad = tmp_path / "bad.toml"
    bad.write_text(text.replace('model = "', 'model_x = "', 1))
    with pytest.raises(ScenarioError, match=r"bad.toml: \[osim\] model_x: unknown key"):
        load_scenario(bad)
    bad.write_text(text.replace('sto_name = "subject01"', 'sto_name = "subject01"\n[muscles]\n'
                                                          'set = "gait2392_ankle"'))
    with pytest.raises(ScenarioError, match=r"\[muscles\] set: does not apply to 'osim'"):
        load_scenario(bad)
    bad.write_text(text.replace('epsilon = 1e-4', 'epsilon = 1e-4\nreserves = true'))
    with pytest.raises(ScenarioError, match=r"\[allocation\] reserves: does not apply"):
        load_scenario(bad)
    bad.write_text(text.replace('time_range_s = [0.0, 2.5]', 'time_range_s = [2.5, 0.0]'))
    with pytest.raises(ScenarioError, match=r"\[osim\] time_range_s: must be \[start, end\]"):
        load_scenario(bad)


def test_shipped_scenario_runs_from_the_cli(tmp_path):
    """`musclealloc run scenarios/gait10dof18musc_walk.toml --out DIR` (mode "package")."""
    from musclealloc.app.cli import main

    assert main(["run", str(SCN), "--out", str(tmp_path)]) == 0
    d = tmp_path / "gait10dof18musc_walk"
    assert (d / "inverse_dynamics.sto").is_file()
    for key in ("quadratic", "cubic", "minmax"):
        assert (d / "allocation" / f"{key}__NATIVE" / "activations.csv").is_file()
    summary = json.loads((d / "summary.json").read_text())
    assert summary["settings"]["osim"]["mode"] == "package"


def test_report_of_an_osim_run(run_dir, tmp_path):
    """``write_report`` on an osim run renders it with ``write_osim_report``: one panel per
    coordinate (OpenSim's 10 ID columns, in the CSV's order), one per muscle (18) and one per
    actuator of the force set (10: the residuals FX, FY, MZ and 7 coordinate reserves), the
    three criteria overlaid (one line each)."""
    import base64
    import re

    from musclealloc.app.report import write_osim_report, write_report

    out = write_report(run_dir, out=tmp_path / "report.html")
    html = out.read_text()
    assert html == write_osim_report(run_dir, out=tmp_path / "r2.html").read_text()
    heads = re.findall(r"<h2>([^<]*)</h2>", html)
    assert heads == ["Run", "Run health", "Inverse dynamics", "Muscle activations",
                     "Actuator controls", "Criteria × solvers", "Frames not solved optimally",
                     "Scenario settings"]
    svgs = [base64.b64decode(d).decode() for d in
            re.findall(r"data:image/svg\+xml;base64,([A-Za-z0-9+/=]+)", html)]
    assert len(svgs) == 3
    titles = [re.findall(r'font-size="12" text-anchor="middle">([^<]*)<', s) for s in svgs]
    gf = pd.read_csv(run_dir / "inverse_dynamics.csv")
    act = pd.read_csv(run_dir / "allocation" / "quadratic__NATIVE" / "activations.csv")
    summary = json.loads((run_dir / "summary.json").read_text())
    muscles = [m["name"] for m in summary["muscles"]]
    assert titles[0] == list(gf.columns[1:])  # pelvis_tilt_moment, ..., ankle_angle_l_moment
    assert titles[1] == muscles and len(muscles) == 18
    assert titles[2] == [c for c in act.columns[1:] if c not in muscles]
    assert len(titles[2]) == 10 and titles[2][:3] == ["FX", "FY", "MZ"]
    assert svgs[0].count("<path") == 10 and svgs[1].count("<path") == 18 * 3
    assert svgs[2].count("<path") == 10 * 3
    for label in ("quadratic / NATIVE", "cubic / NATIVE", "minmax / NATIVE"):
        assert label in html


def test_minmax_objective_is_the_largest_load(run_dir):
    """min/max's objective (frames.csv, summary's objective_total) is its own cost, the largest
    muscle force over F0 per frame, re-derived from forces.csv and the muscles' F0 of
    summary.json (it had been Σ|x|³ over every column, 9.5e6 where the cost sums to ~45)."""
    key = "minmax__NATIVE"
    summary = json.loads((run_dir / "summary.json").read_text())
    f0 = {m["name"]: m["f0"] for m in summary["muscles"]}
    forces = pd.read_csv(run_dir / "allocation" / key / "forces.csv")
    frames = pd.read_csv(run_dir / "allocation" / key / "frames.csv")
    load = (forces[list(f0)] / pd.Series(f0)).max(axis=1).to_numpy()
    np.testing.assert_allclose(frames["objective"], load, rtol=1e-9)
    assert summary["allocations"][key]["objective_total"] == pytest.approx(load.sum(), rel=1e-9)
    # (and the run says what min/max takes differently: no Millard floor, L1 reserves)
    assert any(n.startswith("minmax: the muscles' activations lie in [0, 1]")
               for n in summary["notes"])
    assert forces[list(f0)].to_numpy().min() >= -1e-9


def test_p_1_with_signed_reserves_fails_before_any_allocation():
    """Σa (p = 1) with the shipped reserves (min_control = -Inf: signed) is refused by
    ``allocate``; the run had solved cubic first and failed at polynomial (after the others
    ran). It now fails before the first allocation, with ``allocate``'s message."""
    import musclealloc
    from musclealloc.studies import OsimStudy
    from musclealloc.studies.allocation import AllocationSpec
    from musclealloc.studies.base import StudyError

    if "HIGHS" not in musclealloc.available_solvers():
        pytest.skip("needs HIGHS")
    data = ROOT / "src" / "fccf" / "data" / "opensim_gait10dof18musc"
    spec = OsimStudy(model_file=str(data / "subject01_scaled.osim"),
                     ik_file=str(data / "subject01_walk_IK.mot"),
                     external_loads_file=str(data / "subject01_walk_grf.xml"),
                     actuators_file=str(data / "gait10dof_Reserve_Actuators.xml"),
                     allocation=AllocationSpec(criteria=("cubic", "polynomial"), p=1.0,
                                               solvers={"cubic": "NATIVE",
                                                        "polynomial": "HIGHS"}))
    steps: list[str] = []
    with pytest.raises(StudyError) as info:
        musclealloc.run(spec, progress=steps.append)
    assert str(info.value) == (
        "[allocation]: polynomial/HIGHS: AllocationError: criterion min sum(a^1) needs "
        "activation_min >= 0 (columns hip_flexion_r_reserve, knee_angle_r_reserve, "
        "ankle_angle_r_reserve, hip_flexion_l_reserve, knee_angle_l_reserve, "
        "ankle_angle_l_reserve may be negative)")
    assert not [s for s in steps if s.startswith("allocation ")], steps


GAIT2392 = (ROOT / "src" / "musclealloc" / "data" / "muscles"
            / "gait2392_right_leg_ankle_muscles.osim")


def _right_leg_files(tmp_path: Path) -> tuple[Path, Path]:
    """subject01's ExternalLoads with its right plate only (the trimmed gait2392 has no left
    foot) next to its GRF data, and its reserve actuators of the coordinates that model has
    (pelvis and right leg)."""
    import shutil
    import xml.etree.ElementTree as ET

    data = ROOT / "src" / "fccf" / "data" / "opensim_gait10dof18musc"
    shutil.copy(data / "subject01_walk_grf.mot", tmp_path)
    tree = ET.parse(data / "subject01_walk_grf.xml")
    for parent in tree.iter():
        for ef in [c for c in parent if c.tag == "ExternalForce" and c.get("name") == "left"]:
            parent.remove(ef)
    xml = tmp_path / "grf_right.xml"
    tree.write(xml)
    acts = ET.parse(data / "gait10dof_Reserve_Actuators.xml")
    keep = ("pelvis_tilt", "pelvis_tx", "pelvis_ty", "hip_flexion_r", "knee_angle_r",
            "ankle_angle_r")
    for parent in acts.iter():
        for a in [c for c in parent if c.find("coordinate") is not None
                  and c.find("coordinate").text.strip() not in keep]:
            parent.remove(a)
    act = tmp_path / "reserves_right.xml"
    acts.write(act)
    return xml, act


@pytest.mark.filterwarnings("ignore:.*are not coordinates of model")
def test_a_projected_model_leaves_out_the_actuators_that_act_out_of_the_plane(tmp_path):
    """A 3-D model's actuators file is 3-D (OpenSim's gait2392 static optimisation: residuals FX,
    FY, FZ, MX, MY, MZ; reserves on hip adduction): projected, the trimmed gait2392 leaves out
    FZ (a force along z), MX and MY (torques about x and y) and the reserve of the held
    hip_adduction_r, naming each and why; the static optimisation problem equals the one built
    from a file without them (a different input: the same rows, columns and right-hand side,
    exactly). Read planar, a torque about x had been refused at reading; a planar model's is
    still refused, naming the axis."""
    import xml.etree.ElementTree as ET

    from fccf.bodies.osim import build_fccf_model, read_osim
    from musclealloc.exceptions import MuscleError
    from musclealloc.studies.osim_so import build_static_optimization

    xml, act = _right_leg_files(tmp_path)
    data = ROOT / "src" / "fccf" / "data" / "opensim_gait10dof18musc"
    mx = ('<TorqueActuator name="MX"><bodyA>pelvis</bodyA><bodyB>ground</bodyB>'
          "<axis>-1 0 0</axis><optimal_force>1</optimal_force></TorqueActuator>")
    extra = (
        '<PointActuator name="FZ"><body>pelvis</body><point>-0.07 0 0</point>'
        "<direction>0 0 -1</direction><force_is_global>true</force_is_global>"
        "<optimal_force>1</optimal_force></PointActuator>" + mx +
        '<TorqueActuator name="MY"><bodyA>pelvis</bodyA><bodyB>ground</bodyB>'
        "<axis>0 -1 0</axis><optimal_force>1</optimal_force></TorqueActuator>"
        '<CoordinateActuator name="hip_adduction_r_reserve"><coordinate>hip_adduction_r'
        "</coordinate><optimal_force>1</optimal_force></CoordinateActuator>")
    tree = ET.parse(act)
    objects = tree.getroot().find("ForceSet/objects")
    for el in ET.fromstring(f"<x>{extra}</x>"):
        objects.append(el)
    full = tmp_path / "reserves_3d.xml"
    tree.write(full)
    fm = build_fccf_model(read_osim(GAIT2392, planar="project"))
    kw = dict(time_range=(0.5, 0.7))
    with_3d = build_static_optimization(fm, data / "subject01_walk_IK.mot", xml, full, **kw)
    planar = build_static_optimization(fm, data / "subject01_walk_IK.mot", xml, act, **kw)
    assert dict(with_3d.dropped_actuators) == {
        "FZ": "a force along (0.0, 0.0, -1.0), out of the plane",
        "MX": "a torque about (-1.0, 0.0, 0.0), out of the plane",
        "MY": "a torque about (0.0, -1.0, 0.0), out of the plane",
        "hip_adduction_r_reserve": "on hip_adduction_r, held by the projection"}
    assert not planar.dropped_actuators and with_3d.names == planar.names
    for key in ("chi", "b", "f_ce", "f_pe", "a_min", "a_max"):
        np.testing.assert_array_equal(getattr(with_3d.problem, key),
                                      getattr(planar.problem, key))
    strict = tmp_path / "reserves_mx.xml"
    strict.write_text(data.joinpath("gait10dof_Reserve_Actuators.xml").read_text().replace(
        "<objects>", "<objects>" + mx, 1))
    with pytest.raises(MuscleError, match=r"TorqueActuator 'MX': axis \(-1.0, 0.0, 0.0\) is "
                                          r"not along z: out of the sagittal plane"):
        build_static_optimization(data / "subject01_scaled.osim",
                                  data / "subject01_walk_IK.mot", data / "subject01_walk_grf.xml",
                                  strict, **kw)


def test_a_3d_model_is_read_projected_on_the_sagittal_plane(tmp_path):
    """The package's trimmed gait2392 (OpenSim's 3-D model: pelvis and right leg, 12 ankle
    muscles) with subject01's IK, right plate and reserves: ``planar = "strict"`` (the
    default) fails in one line naming the first out-of-plane axis and the key to give;
    ``planar = "project"`` runs, and summary.json says what the projection did — held at 0 the
    seven coordinates out of the plane (pelvis list, rotation and tz, hip adduction and
    rotation, subtalar, mtp), the ankle's rotation folded onto z from its axis (−0.105,
    −0.174, 0.979): arccos(0.97913) = 11.727° (docs/osim.md). ``hold`` with ``strict`` is
    refused at load."""
    from musclealloc.app.cli import main

    xml, act = _right_leg_files(tmp_path)
    text = SCN.read_text().replace("../src", str(ROOT / "src"))
    data = ROOT / "src" / "fccf" / "data" / "opensim_gait10dof18musc"
    text = (text.replace(str(data / "subject01_scaled.osim"), str(GAIT2392))
            .replace(str(data / "subject01_walk_grf.xml"), str(xml))
            .replace(str(data / "gait10dof_Reserve_Actuators.xml"), str(act))
            .replace('name = "gait10dof18musc_walk"', 'name = "g2392"'))
    scn = tmp_path / "g2392.toml"
    scn.write_text(text)
    out = tmp_path / "out"
    assert main(["run", str(scn), "--out", str(out), "--quiet"]) == 1
    assert not (out / "g2392").exists()
    proj = tmp_path / "g2392p.toml"
    proj.write_text(text.replace('\nmode = "package"', '\nmode = "package"\nplanar = "project"')
                    .replace('name = "g2392"', 'name = "g2392p"'))
    assert main(["run", str(proj), "--out", str(out), "--quiet", "--allow-failed-checks",
                 "--set", "output.report=false"]) == 0
    s = json.loads((out / "g2392p" / "summary.json").read_text())
    assert s["status"] in ("complete", "flagged")
    assert s["projection"]["held"] == {c: 0.0 for c in (
        "pelvis_list", "pelvis_rotation", "pelvis_tz", "hip_adduction_r", "hip_rotation_r",
        "subtalar_angle_r", "mtp_angle_r")}
    fold = s["projection"]["folded"]["ankle_r"]
    assert fold["coordinate"] == "ankle_angle_r"
    assert fold["tilt_deg"] == pytest.approx(np.degrees(np.arccos(fold["axis"][2])), abs=1e-9)
    assert fold["tilt_deg"] == pytest.approx(11.727, abs=1e-3)
    assert s["projection"]["held_at_zero_not_default"] == {}  # (gait2392's defaults are 0)
    assert s["projection"]["dropped_rotations_deg"] == {}  # (no constant tilt in its joints)
    assert any("read on the sagittal plane" in n for n in s["notes"])
    for key in ("quadratic", "cubic", "minmax"):
        assert s["allocations"][f"{key}__NATIVE"]["frames"] == 151
    held = tmp_path / "held.toml"
    held.write_text(text.replace('\nmode = "package"',
                                 '\nmode = "package"\nhold = ["pelvis_list"]'))
    with pytest.raises(ScenarioError, match=r'\[osim\] hold: applies to a projected model only: '
                                            r'give osim.planar = "project"'):
        load_scenario(held)
    typo = tmp_path / "typo.toml"  # (at load, as validate: the projection read in a few ms)
    typo.write_text(text.replace('\nmode = "package"', '\nmode = "package"\nplanar = "project"'
                                 '\nhold = ["knee_angle_rr"]'))
    with pytest.raises(ScenarioError, match=r"\[osim\] hold: .*hold names unknown coordinates "
                                            r"\['knee_angle_rr'\]"):
        load_scenario(typo)


def test_a_3d_model_without_projection_says_the_key(tmp_path, capsys):
    """The same 3-D model with the default ``planar = "strict"``: the one-line error names
    the joint, the axis and the coordinate out of the plane, then the key that reads it
    projected."""
    from musclealloc.app.cli import main

    text = SCN.read_text().replace("../src", str(ROOT / "src")).replace(
        str(ROOT / "src" / "fccf" / "data" / "opensim_gait10dof18musc" / "subject01_scaled.osim"),
        str(GAIT2392))
    scn = tmp_path / "strict.toml"
    scn.write_text(text)
    assert main(["run", str(scn), "--out", str(tmp_path / "out")]) == 1
    err = capsys.readouterr().err
    line = next(ln for ln in err.splitlines() if ln.startswith("FAILED"))
    assert "out of the sagittal plane; a 3-D model is read on the sagittal plane with " \
           'osim.planar = "project" (docs/osim.md, Projection)' in line
    assert "coordinate 'pelvis_list'" in line


def test_a_grf_out_of_sync_with_the_ik_is_a_failed_check(run_dir, tmp_path):
    """subject01's GRF with every force column delayed by 48 samples (80 ms at 600 Hz), its
    times kept: each foot's GRF heel strikes move 80 ms later against the IK's (calcn's origin
    farthest forward of the pelvis): the shipped offsets (+17 to +27 ms) plus 80 ms, to the
    file's time rounding (1e-4 s); the check fails for both feet, naming the cause (the run
    had been flagged by its residuals only)."""
    import shutil

    from fccf.motion.io import read_mot, write_sto
    from musclealloc.app.cli import main

    data = ROOT / "src" / "fccf" / "data" / "opensim_gait10dof18musc"
    shutil.copy(data / "subject01_walk_grf.xml", tmp_path)
    t = read_mot(data / "subject01_walk_grf.mot")
    cols = [c for c in t.columns if c != "time"]
    t[cols] = np.roll(t[cols].to_numpy(), 48, axis=0)
    write_sto(tmp_path / "subject01_walk_grf.mot", t, name="grf")
    ok = json.loads((run_dir / "summary.json").read_text())
    assert [c["pass"] for c in ok["checks"] if "heel strikes" in c["name"]] == [True, True]
    out = tmp_path / "out"
    assert main(["run", str(SCN), "--out", str(out), "--quiet", "--set",
                 f'osim.external_loads="{tmp_path / "subject01_walk_grf.xml"}"', "--set",
                 "output.report=false"]) == 3
    s = json.loads((out / "gait10dof18musc_walk" / "summary.json").read_text())
    for side in ("right", "left"):
        a = ok["legs"][side]["heel_strike_offsets_s"]
        b = s["legs"][side]["heel_strike_offsets_s"]
        assert 0.012 < min(a) and max(a) < 0.032
        np.testing.assert_allclose(np.array(b) - np.array(a[:len(b)]), 0.080, atol=2e-4)
    failed = [c for c in s["checks"] if "heel strikes" in c["name"] and not c["pass"]]
    assert [c["name"] for c in failed] == ["right leg: plate vs kinematic heel strikes",
                                           "left leg: plate vs kinematic heel strikes"]
    assert "a GRF out of sync with the markers or the IK" in failed[0]["message"]


def test_an_actuator_on_no_coordinate_of_the_model_is_refused_at_validation(tmp_path):
    """The shipped scenario with its actuators file's hip_flexion_r reserve on ``hip_flex_r``:
    refused when the scenario is loaded (as by ``validate``) at ``[osim] actuators``, naming the
    file, the actuator, the coordinate and the model; it had passed validation and failed the run
    after the inverse dynamics."""
    text = SCN.read_text().replace("../src", str(ROOT / "src"))
    data = ROOT / "src" / "fccf" / "data" / "opensim_gait10dof18musc"
    acts = tmp_path / "reserves.xml"
    acts.write_text((data / "gait10dof_Reserve_Actuators.xml").read_text().replace(
        "<coordinate>hip_flexion_r</coordinate>", "<coordinate>hip_flex_r</coordinate>", 1))
    scn = tmp_path / "s.toml"
    scn.write_text(text.replace(str(data / "gait10dof_Reserve_Actuators.xml"), str(acts)))
    with pytest.raises(ScenarioError, match=r"\[osim\] actuators: .*reserves.xml: "
                       r"CoordinateActuator 'hip_flexion_r_reserve': coordinate 'hip_flex_r' "
                       r"is not in the model .*subject01_scaled.osim"):
        load_scenario(scn)


def _foot_heights_from_opensim(model_file: str) -> dict[str, float]:
    """The 10th percentile of each calcaneus origin's height above its plate's centre of
    pressure over the loaded frames (|F| > 50 N) among the 24 frames of OpenSim's body poses
    (``osim_body_poses.csv``, OpenSim's own kinematics of the model on subject01's IK)."""
    from fccf.motion.io import read_sto

    data = ROOT / "src" / "fccf" / "data" / "opensim_gait10dof18musc"
    poses = pd.read_csv(FIX / "osim_body_poses.csv")
    poses = poses[poses["model"] == model_file]
    grf = read_sto(data / "subject01_walk_grf.mot")
    t = read_sto(data / "subject01_walk_IK.mot")["time"].to_numpy()[poses["frame"].to_numpy()]
    out = {}
    for side, pre, body in (("right", "", "calcn_r"), ("left", "1_", "calcn_l")):
        f = np.hypot(*(np.interp(t, grf["time"], grf[f"{pre}ground_force_v{a}"]) for a in "xy"))
        cop_y = np.interp(t, grf["time"], grf[f"{pre}ground_force_py"])
        on = f > 50.0
        out[side] = float(np.percentile(poses[f"{body}_y"].to_numpy()[on] - cop_y[on], 10))
    return out


def test_foot_height_above_the_floor_equals_opensims_kinematics(run_dir):
    """summary.json legs.<side>.foot_height_m: the calcaneus origin 0.051 / 0.053 m above the
    floor while loaded, as OpenSim's own body kinematics give it (within 3 mm: 24 frames against
    151, and the run's 6 Hz filter); the check passes."""
    summary = json.loads((run_dir / "summary.json").read_text())
    ref = _foot_heights_from_opensim("subject01_scaled.osim")
    for side in ("right", "left"):
        assert summary["legs"][side]["foot_height_m"] == pytest.approx(ref[side], abs=3e-3)
    check = [c for c in summary["checks"] if "foot height" in c["name"]]
    assert len(check) == 2 and all(c["pass"] for c in check)


def test_an_unscaled_model_on_the_subjects_ik_is_flagged(tmp_path):
    """The generic gait10dof18musc (legs shorter than subject01's) with subject01's IK: its feet
    stay 0.109 / 0.111 m above the floor (OpenSim's kinematics of that model: within 3 mm), over
    the 0.08 m threshold; the run had been complete (its knee moment 15 % off)."""
    generic = ROOT / "src" / "fccf" / "data" / "opensim_gait10dof18musc" / "gait10dof18musc.osim"
    scn = load_scenario(SCN, overrides={"osim.model": str(generic), "output.report": False,
                                        "allocation.criteria": ["quadratic"]})
    res = run_scenario(scn, tmp_path)
    assert res.status == "flagged"
    summary = json.loads((tmp_path / scn.name / "summary.json").read_text())
    ref = _foot_heights_from_opensim("gait10dof18musc.osim")
    failed = [c for c in summary["checks"] if not c["pass"]]
    assert {c["name"] for c in failed} == {"right leg: foot height above the floor",
                                           "left leg: foot height above the floor"}
    for side in ("right", "left"):
        h = summary["legs"][side]["foot_height_m"]
        assert h == pytest.approx(ref[side], abs=3e-3) and h > 0.1
    assert "unscaled model" in failed[0]["message"]
