"""Scenario kind ``lab_gait``: a lab's static + walking markers and force plates, through the CLI.

The shipped ``scenarios/subject01_walk_markers.toml`` (OpenSim's subject01, both legs, every
clean stride, segments from the scaled model) is run by ``musclealloc run``; the checks are
against references computed here from the raw files:

* heel strikes = the first sample of each plate contact, where the plate's vertical force in the
  ``.mot`` first reaches the 20 N threshold (``docs/labgait.md``: right 0.6183 → 1.8533 s, left
  1.2467 → 2.46 s);
* the segment table the run states = the masses of the scaled ``.osim`` bodies, read from its XML
  here with ElementTree (femur, tibia, talus + calcn + toes);
* a child's run uses ``segment_table(sex, "child", height, mass)``'s masses.

Bad input (a cluster with < 3 visible markers, a plate touched by both feet, NaN in a force
channel) fails the run with one line naming the key and the cause; nothing is left in the output.
"""

from __future__ import annotations

import json
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from fccf.bodies.anthropometry import segment_table
from fccf.motion.io import read_mot, read_trc, write_sto
from musclealloc.app.cli import main
from musclealloc.app.scenario import load_scenario, scenario_from_dict
from musclealloc.exceptions import ScenarioError

ROOT = Path(__file__).resolve().parents[1]
SCN = ROOT / "scenarios" / "subject01_walk_markers.toml"
DATA = ROOT / "src" / "fccf" / "data" / "opensim_gait10dof18musc"
STATIC, WALK, GRF = (DATA / f for f in ("subject01_static.trc", "subject01_walk.trc",
                                        "subject01_walk_grf.mot"))
OSIM = DATA / "subject01_scaled.osim"
HEAD = ["time_s", "stride_pct", "hip_Nm", "knee_Nm", "ankle_Nm", "support_Nm"]


@pytest.fixture(scope="module")
def shipped_run(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("lab")
    assert main(["run", str(SCN), "--out", str(out), "--quiet"]) == 0
    return out / "subject01_walk_markers"


def _plate_onsets(threshold: float = 20.0) -> dict[str, list[float]]:
    """Plate prefix -> times where its vertical force first reaches ``threshold`` after being
    below it (the file's own samples, no filtering)."""
    mot = read_mot(GRF)
    t = mot["time"].to_numpy()
    out = {}
    for prefix in ("", "1_"):
        on = mot[f"{prefix}ground_force_vy"].to_numpy() >= threshold
        rise = np.flatnonzero(on[1:] & ~on[:-1]) + 1
        out[prefix] = [float(t[i]) for i in rise]
    return out


def test_shipped_scenario_writes_both_legs_every_stride(shipped_run):
    files = {p.name for p in shipped_run.iterdir()}
    for side in ("right", "left"):
        assert {f"joint_moments_{side}.csv", f"joint_moments_{side}_strides.csv",
                f"joint_moments_{side}_mean_sd.csv", f"joint_moments_{side}.png"} <= files
    assert "joint_moments.csv" not in files
    summary = json.loads((shipped_run / "summary.json").read_text())
    assert summary["status"] == "complete" and summary["kind"] == "lab_gait"
    lab = summary["lab_gait"]
    onsets = _plate_onsets()
    # right foot: plate '' (rises at 0.6183 and 1.8533 s), left: plate '1_' (1.2467, 2.46 s)
    expected = {"right": (0.6183, 1.8533, ""), "left": (1.2467, 2.46, "1_")}
    for side, (t0, t1, plate) in expected.items():
        (stride,) = lab["legs"][side]["strides"]
        assert (stride["start_s"], stride["end_s"]) == pytest.approx((t0, t1), abs=1e-9)
        assert stride["plate"] == plate
        assert onsets[plate][:2] == pytest.approx([t0, t1], abs=1e-9)
        df = pd.read_csv(shipped_run / f"joint_moments_{side}.csv")
        assert list(df.columns[:6]) == HEAD
        t = df["time_s"].to_numpy()
        inside = (t >= t0 - 1e-9) & (t <= t1 + 1e-9)
        pct = df["stride_pct"].to_numpy()
        assert np.isnan(pct[~inside]).all() and np.isfinite(pct[inside]).all()
        np.testing.assert_allclose(pct[inside], 100 * (t[inside] - t0) / (t1 - t0), atol=1e-6)
        assert set(df.loc[inside, "status"]) == {"stride"}
        assert set(df.loc[~inside, "status"]) == {"outside"}
        assert len(df) == 151 and np.isfinite(df[HEAD[2:]].to_numpy()).all()
        # support = hip + knee + ankle (column by column, as written)
        np.testing.assert_allclose(df["support_Nm"], df[HEAD[2:5]].sum(axis=1), atol=1e-6)
        ms = pd.read_csv(shipped_run / f"joint_moments_{side}_mean_sd.csv")
        st = pd.read_csv(shipped_run / f"joint_moments_{side}_strides.csv")
        # one stride: the mean is that stride, its SD undefined
        np.testing.assert_allclose(ms["ankle_Nm_mean"], st["ankle_Nm"], atol=1e-9)
        assert ms["ankle_Nm_sd"].isna().all()
        # the stride table interpolates the whole-trial moments at t0 + p T
        np.testing.assert_allclose(st["hip_Nm"], np.interp(st["time_s"], t, df["hip_Nm"]),
                                   atol=1e-6)
    checks = {c["name"]: c for c in summary["checks"]}
    assert checks["right leg: clean strides"]["value"] == 1
    assert checks["cluster-fit residual (median, worst segment)"]["pass"]
    assert all(c["pass"] for c in summary["checks"])
    report = (shipped_run / "report.html").read_text()
    assert "Joint moments, right leg" in report and "subject01_scaled.osim" in report


def _osim_masses() -> dict[str, float]:
    root = ET.parse(OSIM).getroot()
    return {b.get("name"): float(b.findtext("mass")) for b in root.iter("Body")}


def test_segment_table_stated_is_the_scaled_models(shipped_run):
    m = _osim_masses()
    lab = json.loads((shipped_run / "summary.json").read_text())["lab_gait"]
    for side, s in (("right", "r"), ("left", "l")):
        rows = {r["segment"]: r for r in lab["legs"][side]["segment_table"]}
        assert rows["thigh"]["mass_kg"] == pytest.approx(m[f"femur_{s}"], rel=1e-12)
        assert rows["leg"]["mass_kg"] == pytest.approx(m[f"tibia_{s}"], rel=1e-12)
        foot = m[f"talus_{s}"] + m[f"calcn_{s}"] + m[f"toes_{s}"]
        assert rows["foot"]["mass_kg"] == pytest.approx(foot, rel=1e-12)
        assert lab["legs"][side]["segment_source"] == "segment_parameters"


@pytest.mark.parametrize(("age_group", "extra", "kw", "table"), [
    ("child", "", {}, "child, 12 years (Jensen 1986)"),
    ("child", "child_age = 6", {"child_age": 6}, "child, 6 years (Jensen 1989)"),
    ("elderly", "", {}, "elderly (Pavol et al. 2002)"),
    ("elderly", 'elderly_source = "jensen1994"', {"elderly_source": "jensen1994"},
     "elderly (Jensen & Fletcher 1994)"),
])
def test_age_group_reaches_the_segment_table(tmp_path, age_group, extra, kw, table):
    """Without the .osim segments, the subject's age group picks the segment_table rows, and
    ``[subject] child_age`` / ``elderly_source`` pick the child's / elderly table (a scenario
    could not set them: every child got the 12-year table); the summary states the table."""
    text = SCN.read_text().replace("segment_parameters =", "# segment_parameters =")
    text = text.replace('sex = "male"', f'sex = "male"\nage_group = "{age_group}"\n{extra}')
    scn = tmp_path / "aged.toml"
    scn.write_text(text.replace("../src", str(ROOT / "src")).replace(
        'name = "subject01_walk_markers"', 'name = "aged"'))
    out = tmp_path / "out"
    assert main(["run", str(scn), "--out", str(out), "--quiet"]) == 0
    run = out / "aged"
    ref = segment_table(sex="male", age_group=age_group, height=1.80, mass=72.6, **kw)
    lab = json.loads((run / "summary.json").read_text())["lab_gait"]
    for side in ("right", "left"):
        rows = {r["segment"]: r for r in lab["legs"][side]["segment_table"]}
        for seg in ("thigh", "leg", "foot"):
            assert rows[seg]["mass_kg"] == pytest.approx(ref.loc[seg, "mass_kg"], rel=1e-12)
        assert lab["legs"][side]["age_group"] == age_group
        assert lab["legs"][side]["mass_table"] == table
    assert f"age group {age_group}" in (run / "report.html").read_text()


# ------------------------------------------------------------------------------ bad input
def _scenario(tmp_path: Path, *, walk: Path = WALK, grf: Path = GRF, name: str = "bad") -> Path:
    text = SCN.read_text().replace("../src", str(ROOT / "src"))
    text = text.replace(str(WALK), str(walk)).replace(str(GRF), str(grf))
    text = text.replace('name = "subject01_walk_markers"', f'name = "{name}"')
    path = tmp_path / f"{name}.toml"
    path.write_text(text)
    return path


def _run_fails(tmp_path: Path, scn: Path, capsys, *patterns: str) -> str:
    out = tmp_path / "out"
    assert main(["run", str(scn), "--out", str(out)]) == 1
    err = capsys.readouterr().err
    line = next(ln for ln in err.splitlines() if ln.startswith("FAILED") or "failed" in ln)
    for p in patterns:
        assert p in err, err
    assert not (out / scn.stem / "summary.json").exists()
    return line


def _edit_trc(src: Path, dst: Path, edit) -> Path:
    """Copy a .trc with ``edit(frame, cells)`` applied to the cells of every data row (frame
    0-based; ``cells[1]`` the time, ``cells[2 + 3 j : 5 + 3 j]`` marker j's x, y, z)."""
    lines = src.read_text().splitlines()
    for f, i in enumerate(i for i in range(5, len(lines)) if lines[i].strip()):
        cells = lines[i].split("\t")
        edit(f, cells)
        lines[i] = "\t".join(cells)
    dst.write_text("\n".join(lines) + "\n")
    return dst


def _marker_column(src: Path, marker: str) -> int:
    """The cell of ``marker``'s x in a data row of ``src``."""
    names = [c for c in src.read_text().splitlines()[3].split("\t")[2:] if c]
    return 2 + 3 * names.index(marker)


def _blank_markers(src: Path, dst: Path, markers: tuple[str, ...], frames: range) -> None:
    """Copy a .trc with the cells of ``markers`` blank (not visible) in ``frames`` (0-based)."""
    cols = [_marker_column(src, m) + k for m in markers for k in range(3)]

    def blank(f: int, cells: list[str]) -> None:
        if f in frames:
            for c in cols:
                cells[c] = ""

    _edit_trc(src, dst, blank)


def _shift_marker(dst: Path, marker: str, frames: range, dx_mm: float) -> Path:
    """The walking trial with ``marker``'s x moved by ``dx_mm`` in ``frames`` (0-based)."""
    col = _marker_column(WALK, marker)

    def shift(f: int, cells: list[str]) -> None:
        if f in frames:
            cells[col] = f"{float(cells[col]) + dx_mm:.5f}"

    return _edit_trc(WALK, dst, shift)


def _failed_checks(tmp_path: Path, walk: Path) -> tuple[dict, list[dict]]:
    """Run the scenario on the walking trial ``walk``: flagged (exit 3); its summary and its
    failed checks."""
    return _failed_checks_with(tmp_path, _scenario(tmp_path, walk=walk))


def test_cluster_with_two_visible_markers_fails_the_run(tmp_path, capsys):
    """The message names the trial's file too (it had named only the segment)."""
    walk = tmp_path / "walk.trc"
    _blank_markers(WALK, walk, ("R.Thigh.Front", "R.Thigh.Rear"), range(50, 53))
    assert np.isnan(read_trc(walk).marker("R.Thigh.Front")[50:53]).all()
    _run_fails(tmp_path, _scenario(tmp_path, walk=walk), capsys,
               "[motion] markers", f"{walk}: segment 'thigh_r'", "fewer than 3 visible",
               "50, 51, 52")


def _grf_copy(dst: Path, edit) -> Path:
    table = read_mot(GRF)
    out = edit(table)  # (in place, or the edited table returned)
    write_sto(dst, table if out is None else out, name="grf")
    return dst


@pytest.mark.parametrize(("plates", "foot"), [(("",), "right"), (("1_",), "left")])
def test_a_reversed_fore_aft_force_is_refused(tmp_path, capsys, plates, foot):
    """A plate's fore-aft force reversed (``ground_force_vx`` negated, as a plate whose x axis
    is against the lab's gives): the foot is pushed forward at heel strike and backward at
    push-off in its stance, the opposite of walking (it had been a complete run with the hip
    moment ~260 N·m off); one plate reversed names its foot only."""
    def flip(t):
        for prefix in plates:
            t[f"{prefix}ground_force_vx"] = -t[f"{prefix}ground_force_vx"]

    grf = _grf_copy(tmp_path / "grf_fx.mot", flip)
    _run_fails(tmp_path, _scenario(tmp_path, grf=grf), capsys,
               f"grf_fx.mot: the fore-aft GRF under the {foot} foot pushes it forward in the "
               "first half", "walking brakes first, then propels")


def test_a_grf_recorded_from_before_the_markers_is_taken(tmp_path):
    """The walking markers cut to start at 0.5 s (frame 30), the GRF left whole (0-2.5 s, the
    same clock): a right-foot contact of 0-0.163 s lies before the first marker frame. It had
    been refused ("no foot within 100 mm of the centre of pressure", the feet judged where
    they stand at 0.5 s); it is no contact of the markers' now, and the run gives the strides
    of the whole trial (the frames both cover, away from the filter's edges) to 0.5 N·m."""
    lines = WALK.read_text().splitlines()
    head, rows = lines[:5], [ln for ln in lines[5:] if ln.strip()]
    kept = [ln for ln in rows if float(ln.split("\t")[1]) >= 0.5 - 1e-9]
    cells = head[2].split("\t")
    cells[2] = cells[7] = str(len(kept))
    head[2] = "\t".join(cells)
    walk = tmp_path / "walk_from_0.5s.trc"
    walk.write_text("\n".join(head + kept) + "\n")
    out = {}
    for name, w in (("cut", walk), ("whole", WALK)):
        scn = _scenario(tmp_path, walk=w, name=name)
        assert main(["run", str(scn), "--out", str(tmp_path / "o"), "--quiet", "--set",
                     "output.report=false"]) in (0, 3)
        out[name] = pd.read_csv(tmp_path / "o" / name / "joint_moments_right.csv")
    cut, whole = out["cut"], out["whole"]
    both = whole[whole.time_s.between(0.8, 2.2)]
    both = both.set_index(both.time_s.round(4))
    mine = cut[cut.time_s.between(0.8, 2.2)]
    mine = mine.set_index(mine.time_s.round(4))
    assert len(mine) == len(both) > 80
    for j in ("hip_Nm", "knee_Nm", "ankle_Nm"):
        np.testing.assert_allclose(mine[j], both.loc[mine.index, j], atol=0.5)


def test_up_of_the_wrong_sign_is_named(tmp_path, capsys):
    """``up = "-Y"`` on subject01's Y-up files: the pelvis 0.98 m below the heel along up, so up's
    sign is wrong, said before anything else (the plates' vertical force then points down, and
    the error had told the user to flip the force's sign, which would corrupt a right file)."""
    scn = _scenario(tmp_path)
    text = scn.read_text()
    assert text.count('up = "Y"') == 1
    scn.write_text(text.replace('up = "Y"', 'up = "-Y"')  # (markers: the model's IK would
                   .replace('kinematics_from = "model_ik"', 'kinematics_from = "markers"')
                   .replace('knee_moment = "generalized"', ""))  # need the model turned too)
    _run_fails(tmp_path, scn, capsys, "the pelvis is 0.975 m below the heel along up = '-Y'",
               "up's sign is wrong (up = \"Y\")")


def test_a_foot_on_two_plates_at_once_is_named_as_the_cause(tmp_path, capsys):
    """The right foot's first stance (0.6–1.5 s) split 50/50 between plate '' and a third
    plate '2_' (the same centre of pressure, half the force and torque each): no clean right
    stride. The error had said only "strides found: 1"; it now gives each stride's reason,
    the foot on plates '' and '2_' at once."""
    def edit(t):
        m = (t["time"] > 0.6) & (t["time"] < 1.5)
        for a in "xyz":
            for stem in ("ground_force_v", "ground_torque_"):
                t.loc[m, f"{stem}{a}"] *= 0.5
                t[f"2_{stem}{a}"] = np.where(m, t[f"{stem}{a}"], 0.0)
            t[f"2_ground_force_p{a}"] = np.where(m, t[f"ground_force_p{a}"], 0.0)

    grf = _grf_copy(tmp_path / "grf.mot", edit)
    line = _run_fails(tmp_path, _scenario(tmp_path, grf=grf), capsys,
                      "no clean stride of the right foot")
    assert "s: the foot on plates '' and '2_' at once" in line, line


def test_nan_in_a_force_channel_fails_the_run(tmp_path, capsys):
    def edit(t):
        t.loc[700:704, "1_ground_force_vy"] = np.nan

    grf = _grf_copy(tmp_path / "grf.mot", edit)
    _run_fails(tmp_path, _scenario(tmp_path, grf=grf), capsys,
               "[motion] grf", "plate '1_'", "NaN force in 5 sample")


def test_plate_touched_by_both_feet_fails_the_run(tmp_path, capsys):
    """Plate '' carries the right foot from 0.62 s; from 1.0 s its CoP is moved under the left
    foot (the mid-point of its heel and toe markers)."""
    walk = read_trc(WALK).to_metres()
    mid = 0.5 * (walk.marker("L.Heel") + walk.marker("L.Toe.Tip"))

    def edit(t):
        time = t["time"].to_numpy()
        sel = (time > 1.0) & (time < 1.4)
        for k, a in ((0, "x"), (2, "z")):
            t.loc[sel, f"ground_force_p{a}"] = np.interp(time[sel], walk.time, mid[:, k])

    grf = _grf_copy(tmp_path / "grf.mot", edit)
    _run_fails(tmp_path, _scenario(tmp_path, grf=grf), capsys, "[motion] grf",
               "touched by both feet")


def test_too_few_strides_is_a_failed_check(tmp_path, capsys):
    """Each leg has one clean stride: min_strides = 2 fails the check (exit 3 with --strict)."""
    out = tmp_path / "out"
    code = main(["run", str(SCN), "--out", str(out), "--strict", "--set",
                 "checks.min_strides=2", "--set", "output.report=false"])
    assert code == 3
    err = capsys.readouterr().err
    assert "right leg: 1 clean stride(s) (at least 2 required" in err
    summary = json.loads((out / "subject01_walk_markers" / "summary.json").read_text())
    failed = [c["name"] for c in summary["checks"] if not c["pass"]]
    assert failed == ["right leg: clean strides", "left leg: clean strides"]


# ------------------------------------------------------------------------------ validation
def _doc(**motion):
    return {"scenario": {"kind": "lab_gait"}, "subject": {"mass_kg": 72.6},
            "motion": {"static_markers": str(STATIC), "markers": str(WALK), "grf": str(GRF),
                       **motion}}


def test_kind_is_inferred_and_defaults_filled():
    doc = _doc()
    del doc["scenario"]
    sc = scenario_from_dict(doc)
    assert sc.kind == "lab_gait"
    assert sc.get("motion.side") == "both"
    assert sc.get("analysis.anthropometry") == "default"
    assert sc.get("analysis.grf_cutoff_hz") is None
    assert sc.get("analysis.antialias_hz") == "auto"
    assert "motion.static_markers" in sc.files
    assert load_scenario(SCN).kind == "lab_gait"


@pytest.mark.parametrize("change, message", [
    (lambda d: d["motion"].pop("static_markers"), r"\[motion\] static_markers: is missing"),
    (lambda d: d["subject"].pop("mass_kg"), r"\[subject\] mass_kg: is missing"),
    (lambda d: d["motion"].update(marker_set="opensim_gait10dof"),
     r"\[motion\] marker_set: unknown marker-set preset.*did you mean "
     r"'opensim_gait10dof18musc'"),
    (lambda d: d["motion"].update(side="bth"), r"\[motion\] side: .*did you mean 'both'"),
    (lambda d: d.setdefault("analysis", {}).update(grf_cutoff_hz="marker"),
     r'\[analysis\] grf_cutoff_hz: must be a frequency \(Hz\), "markers" or false'),
    (lambda d: d.setdefault("analysis", {}).update(frames="all"),
     r"\[analysis\] frames: does not apply to 'lab_gait'"),
    (lambda d: d.setdefault("muscles", {}).update(set="gait2392_ankle"),
     r"\[muscles\] set: does not apply to 'lab_gait'"),
    (lambda d: d.setdefault("analysis", {}).update(segment_parameters=str(WALK)),
     r"\[analysis\] segment_parameters: must be an OpenSim .osim model"),
    (lambda d: d.setdefault("checks", {}).update(max_fit_residual_m=-1.0),
     r"\[checks\] max_fit_residual_m: must be > 0"),
])
def test_bad_keys_are_one_line(change, message):
    doc = _doc()
    change(doc)
    with pytest.raises(ScenarioError, match=message) as exc:
        scenario_from_dict(doc)
    assert "\n" not in str(exc.value)


def test_gait_kind_refuses_both_sides():
    doc = {"motion": {"markers": str(WALK), "grf": str(GRF), "side": "both"}}
    with pytest.raises(ScenarioError, match=r"\[motion\] side: 'both' needs kind"):
        scenario_from_dict(doc)


def test_marker_set_file_is_hashed(tmp_path):
    ms = tmp_path / "lab.toml"
    ms.write_text('name = "lab"\nbase = "opensim_gait10dof18musc"\n')
    sc = scenario_from_dict(_doc(marker_set="lab.toml"), base_dir=tmp_path)
    assert sc.files["motion.marker_set"] == ms
    h = sc.settings_hash
    ms.write_text('name = "lab2"\nbase = "opensim_gait10dof18musc"\n')
    assert scenario_from_dict(_doc(marker_set="lab.toml"), base_dir=tmp_path).settings_hash != h


def test_shipped_scenario_meets_the_targets_against_opensim_id(shipped_run):
    """The shipped scenario (scaled model posed by IK on the walking markers with OpenSim's IK
    weights, knee moment as the moving knee's generalized force) against OpenSim's
    InverseDynamicsTool on the same trial (``tests/data/opensim/labgait_id_subject01.csv``,
    written by ``tools/make_labgait_fixtures.py``): in the stance that opens each leg's stride
    (heel strike to the plate's last contact sample, 47 frames), RMS ≤ 5 % of OpenSim's peak at
    hip and knee, ≤ 2 % at the ankle, r ≥ 0.98 — the issue's targets — with the written CSVs.
    Signs: ours = -hip_flexion, +knee_angle, -ankle_angle generalized force."""
    ref = pd.read_csv(ROOT / "tests" / "data" / "opensim" / "labgait_id_subject01.csv")
    summary = json.loads((shipped_run / "summary.json").read_text())
    sign = {"hip": ("hip_flexion", -1.0), "knee": ("knee_angle", 1.0),
            "ankle": ("ankle_angle", -1.0)}
    limits = {"hip": 5.0, "knee": 5.0, "ankle": 2.0}
    for side, s in (("right", "r"), ("left", "l")):
        df = pd.read_csv(shipped_run / f"joint_moments_{side}.csv")
        np.testing.assert_allclose(df["time_s"], ref["time_s"], atol=1e-5)
        (stride,) = summary["lab_gait"]["legs"][side]["strides"]
        contact = next(c for c in summary["lab_gait"]["contacts"]
                       if c["foot"] == side and c["start_s"] == stride["start_s"])
        t = df["time_s"].to_numpy()
        stance = (t >= contact["start_s"]) & (t <= contact["end_s"])
        assert stance.sum() == 47
        for joint, (name, sg) in sign.items():
            theirs = sg * ref[f"{name}_{s}_moment"].to_numpy()[stance]
            ours = df[f"{joint}_Nm"].to_numpy()[stance]
            pct = 100 * np.sqrt(np.mean((ours - theirs) ** 2)) / np.max(np.abs(theirs))
            r = np.corrcoef(ours, theirs)[0, 1]
            assert pct <= limits[joint] and r >= 0.98, (side, joint, pct, r)


def test_peak_joint_moment_per_kg_is_checked(shipped_run, tmp_path, capsys):
    """The peak hip/knee/ankle moment over body mass in the strides, per leg (the value that of
    joint_moments_<side>.csv's rows with a stride over [subject] mass_kg): 1.5-1.8 N·m/kg
    here, within 6. The free torque written in N·mm (×1000, a unit slip of a lab export) had
    given a complete run with a 2802 N·m hip; it is flagged (exit 3) at this check."""
    summary = json.loads((shipped_run / "summary.json").read_text())
    mass = summary["settings"]["subject"]["mass_kg"]
    for side in ("right", "left"):
        t = pd.read_csv(shipped_run / f"joint_moments_{side}.csv")
        rows = t[t["stride"] >= 0]
        peak = max(np.abs(rows[f"{j}_Nm"]).max() for j in ("hip", "knee", "ankle")) / mass
        (c,) = [c for c in summary["checks"]
                if c["name"] == f"{side} leg: peak joint moment / body mass"]
        assert c["value"] == pytest.approx(peak, rel=1e-9) and c["pass"]
        assert 1.0 < peak < 2.0

    def edit(t):
        for col in t.columns:
            if "torque" in col:
                t[col] = t[col] * 1000.0

    grf = _grf_copy(tmp_path / "grf.mot", edit)
    out = tmp_path / "out"
    assert main(["run", str(_scenario(tmp_path, grf=grf)), "--out", str(out), "--quiet",
                 "--set", "output.report=false"]) == 3
    bad = json.loads((out / "bad" / "summary.json").read_text())
    failed = [c for c in bad["checks"] if not c["pass"]]
    assert {c["name"] for c in failed} >= {"right leg: peak joint moment / body mass",
                                            "left leg: peak joint moment / body mass"}
    assert all("N·mm" in c["message"] for c in failed if "per" in c["name"] or "mass" in
               c["name"])


def test_errors_name_their_key(tmp_path, capsys):
    """A GRF that ends before the markers is an error at ``[motion] grf`` (it had been blamed
    on ``[motion]``); a trial with a row left out is refused naming the line after the gap (its
    rows are taken as evenly spaced: the filters and derivatives had turned the gap into hip
    moments 28 N·m off across the trial, in a complete run)."""

    table = read_mot(GRF)
    grf = tmp_path / "grf.mot"
    write_sto(grf, table[table["time"] <= 1.2], name="grf")
    _run_fails(tmp_path, _scenario(tmp_path, grf=grf), capsys,
               f"[motion] grf: DataError: {grf}: the GRF covers 0-1.2 s, the markers 0-2.5 s")
    lines = WALK.read_text().splitlines()
    walk = tmp_path / "walk.trc"
    walk.write_text("\n".join(lines[:6] + [ln for ln in lines[6:] if not ln.startswith("3\t")])
                    + "\n")
    _run_fails(tmp_path, _scenario(tmp_path, walk=walk), capsys,
               f"[motion] markers: cannot read {walk}: DataError: {walk}, line 9: the time steps "
               "from 0.017 s to 0.05 s, 1.98 samples at the DataRate 60 Hz")


def _turned(tmp_path: Path) -> tuple[Path, Path]:
    """The walking trial and its GRF turned 180° about the vertical (x, z -> -x, -z)."""
    lines = WALK.read_text().splitlines()
    out = lines[:6]
    for ln in lines[6:]:
        cells = ln.split("\t")
        for k in range(2, len(cells)):
            if (k - 2) % 3 in (0, 2) and cells[k].strip():
                cells[k] = repr(-float(cells[k]))
        out.append("\t".join(cells))
    walk = tmp_path / "walk_turned.trc"
    walk.write_text("\n".join(out) + "\n")
    table = read_mot(GRF)
    for col in table.columns:
        if col.endswith(("vx", "vz", "px", "pz", "torque_x", "torque_z")):
            table[col] = -table[col]
    grf = tmp_path / "grf_turned.mot"
    write_sto(grf, table, name="grf")
    return walk, grf


def _rotated(tmp_path: Path, deg: float) -> tuple[Path, Path]:
    """The walking trial and its GRF turned by ``deg`` about the vertical (Y): a walkway that
    is not along a lab axis."""
    c, s_ = np.cos(np.radians(deg)), np.sin(np.radians(deg))
    lines = WALK.read_text().splitlines()
    out = lines[:6]
    for ln in lines[6:]:
        cells = ln.split("\t")
        for k in range(2, len(cells) - 2, 3):
            if cells[k].strip() and cells[k + 2].strip():
                x, z = float(cells[k]), float(cells[k + 2])
                cells[k], cells[k + 2] = repr(float(c * x + s_ * z)), repr(float(-s_ * x + c * z))
        out.append("\t".join(cells))
    walk = tmp_path / f"walk_rot{deg:g}.trc"
    walk.write_text("\n".join(out) + "\n")
    table = read_mot(GRF)
    for col in table.columns:
        for a, b in (("vx", "vz"), ("px", "pz"), ("torque_x", "torque_z")):
            if col.endswith(a):
                other = col[: -len(a)] + b
                x, z = table[col].to_numpy(), table[other].to_numpy()
                table[col], table[other] = c * x + s_ * z, -s_ * x + c * z
    grf = tmp_path / f"grf_rot{deg:g}.mot"
    write_sto(grf, table, name="grf")
    return walk, grf


def test_a_walk_not_along_the_forward_axis_is_refused(tmp_path, capsys):
    """Subject01's trial and plates turned 10° about the vertical: the sagittal plane cuts the
    walk at an angle (the hip moment had moved by 8-13 N·m in a complete run). The pelvis's
    median heading, from its ASIS line, is subject01's own -2° plus 10° (7.9°): refused, naming the
    angle (a treadmill walk like subject01's, whose pelvis hardly travels, is judged the same
    way); turned by 3° (1.0°) it runs."""
    walk, grf = _rotated(tmp_path, 10.0)
    scn = _scenario(tmp_path, walk=walk, grf=grf)
    _run_fails(tmp_path, scn, capsys, "walk_rot10.trc: the pelvis heads 7.9° away from "
               "forward = 'X'", "walk along a lab axis")
    walk, grf = _rotated(tmp_path, 3.0)
    scn = _scenario(tmp_path, walk=walk, grf=grf, name="ok3")
    assert main(["run", str(scn), "--out", str(tmp_path / "ok"), "--quiet", "--set",
                 "output.report=false"]) in (0, 3)


def test_a_grf_in_body_weights_is_named_as_the_cause(tmp_path, capsys):
    """The GRF divided by the body weight (72.6 kg × 9.81): no plate's vertical force reaches
    the 20 N contact threshold, so there is no stride; the error had said only "no clean
    stride" (naming the markers file), now also that the force never reaches the threshold."""
    def in_bw(t):
        for col in t.columns:
            if "_force_v" in col:
                t[col] = t[col] / (72.6 * 9.81)

    grf = _grf_copy(tmp_path / "grf.mot", in_bw)
    _run_fails(tmp_path, _scenario(tmp_path, grf=grf), capsys,
               "no clean stride of the right foot",
               "no plate's vertical force reaches the contact threshold 20 N",
               "the GRF in body weights or another unit")


def test_no_clean_stride_says_the_likely_cause(tmp_path, capsys):
    """The GRF given as the force of the foot on the plate (sign flipped): no clean stride, and
    the error says why (it had named only the symptom); a trial walking along −X read with
    forward = "X": its pelvis faces the other way, said before the strides are looked for,
    with the sign to give; the turned trial with forward = "-X" runs."""
    def flip(t):
        for col in t.columns:
            if "_force_v" in col:
                t[col] = -t[col]

    grf = _grf_copy(tmp_path / "grf.mot", flip)
    _run_fails(tmp_path, _scenario(tmp_path, grf=grf), capsys,
               "no clean stride of the right foot", "the plates' vertical force points down",
               "flip the force's sign), or up's sign is wrong")
    walk, grf = _turned(tmp_path)
    scn = _scenario(tmp_path, walk=walk, grf=grf)  # (kinematics from the markers: the model
    text = scn.read_text()  # IK would need the model turned too)
    assert 'kinematics_from = "model_ik"' in text and 'forward = "X"' in text
    scn.write_text(text.replace('kinematics_from = "model_ik"', 'kinematics_from = "markers"')
                   .replace('knee_moment = "generalized"', ""))
    _run_fails(tmp_path, scn, capsys,
               "walk_turned.trc: the pelvis faces away from forward = 'X'",
               "the subject walks the other way; give forward its sign (forward = \"-X\")")
    scn.write_text(scn.read_text().replace('forward = "X"', 'forward = "-X"'))
    assert main(["run", str(scn), "--out", str(tmp_path / "ok"), "--quiet", "--set",
                 "output.report=false"]) == 0


def test_a_z_up_trc_is_unit_checked_on_z(tmp_path):
    """A Y-forward, Z-up .trc (subject01's 30 frames turned, in mm) with a walkway marker 7 m
    along Y: its unit check had looked at Y, taken the walkway's 7.5 m for a height and refused
    the file; with ``up = "Z"`` it is checked on Z, as a C3D was."""
    import types

    from musclealloc.studies.base import StudyError
    from musclealloc.studies.lab_gait import _read_markers

    src = ROOT / "tests" / "data" / "subject01_walk_30frames.trc"
    lines = src.read_text().splitlines()
    lines[3] += "\tWALKWAY"
    n = len(lines[4].split("\t"))
    lines[4] += f"\tX{n // 3 + 1}\tY{n // 3 + 1}\tZ{n // 3 + 1}"
    lines[2] = lines[2].replace("\t41\t", "\t42\t", 1)
    for i in range(5, len(lines)):
        if not lines[i].strip():
            continue
        cells = lines[i].split("\t")
        for c in range(2, len(cells) - 2, 3):  # (x, y, z) -> (z, x, y): Y forward, Z up
            x, y, z = cells[c : c + 3]
            cells[c : c + 3] = [z, x, y]
        lines[i] = "\t".join(cells + ["0", "7000", "0"])
    path = tmp_path / "zup.trc"
    path.write_text("\n".join(lines) + "\n")
    data = _read_markers(types.SimpleNamespace(up_axis="Z"), "markers", str(path))
    assert data.units == "mm" and "WALKWAY" in data.names
    with pytest.raises(StudyError, match="vertical extent of the markers is 6.9"):
        _read_markers(types.SimpleNamespace(up_axis="Y"), "markers", str(path))


def test_files_that_share_no_time_are_named_as_such(tmp_path, capsys):
    """The walking trial's times shifted by 3.2 s (3.2–5.7 s) against the GRF's 0–2.5 s: the
    error had blamed the feet's distance from the centre of pressure (the markers clamped at
    their ends); it now says the files do not overlap in time, naming both."""
    def later(f: int, cells: list[str]) -> None:
        cells[1] = f"{float(cells[1]) + 3.2:.6f}"

    walk = _edit_trc(WALK, tmp_path / "walk.trc", later)
    _run_fails(tmp_path, _scenario(tmp_path, walk=walk), capsys,
               f"{GRF}: its times 0-2.5 s do not overlap the markers' 3.2-5.7 s of {walk}")


@pytest.mark.parametrize("kinematics", ["model_ik", "markers"])
def test_a_grf_that_ends_before_the_markers_names_the_seconds_missing(tmp_path, capsys,
                                                                      kinematics):
    """The GRF cut at 2.3 s (the markers run to 2.5 s), or from 0.4 s: the error had been
    resample's "new times 0–2.5 s are outside the recorded range 0–2.3 s" for the right foot's
    GRF, after the IK; it now gives both spans, the seconds and marker frames without a GRF and
    what to do, before the IK."""
    def cut(keep):
        def edit(t):
            return t.loc[keep(t["time"])].reset_index(drop=True)
        return edit

    for name, keep, said in (
            ("short", lambda s: s <= 2.3, "the GRF covers 0-2.3 s, the markers 0-2.5 s of "
             f"{WALK}: it ends 0.2 s before the last marker frame (the last 12 frames without "
             "it); every marker frame needs its GRF: export the force plates over the whole "
             "marker trial, or cut the marker trial to the GRF's 0-2.3 s"),
            ("late", lambda s: s >= 0.4, "the GRF covers 0.4-2.5 s, the markers 0-2.5 s of "
             f"{WALK}: it starts 0.4 s after the first marker frame (the first 24 frames "
             "without it); every marker frame needs its GRF: export the force plates over the "
             "whole marker trial, or cut the marker trial to the GRF's 0.4-2.5 s")):
        grf = _grf_copy(tmp_path / f"grf_{name}.mot", cut(keep))
        scn = _scenario(tmp_path, grf=grf)
        if kinematics == "markers":
            scn.write_text(scn.read_text().replace('kinematics_from = "model_ik"',
                                                   'kinematics_from = "markers"')
                           .replace('knee_moment = "generalized"', ""))
        line = _run_fails(tmp_path, scn, capsys)
        assert line.endswith(f"[motion] grf: DataError: {grf}: {said}"), line


def test_a_marker_moved_in_a_few_frames_flags_the_run(tmp_path):
    """R.Thigh.Front 50 mm off in frames 40–45 (a mislabelled or jumping marker): the cluster's
    median fit residual stays ~1 mm, so the median check passed and the run was complete with
    hip moments off; the worst frame's residual (tens of mm; subject01's own worst is 2.9 mm)
    is now checked against ``max_fit_residual_peak_m`` (10 mm): flagged, exit 3."""
    walk = _shift_marker(tmp_path / "walk.trc", "R.Thigh.Front", range(40, 46), 50.0)
    _, bad = _failed_checks(tmp_path, walk)
    assert [c["name"] for c in bad] == ["cluster-fit residual (worst frame and segment)"]
    assert bad[0]["message"].startswith("cluster thigh_r: fit residual up to ")


def test_a_y_forward_z_up_lab_runs_model_ik_as_opensims_frame(tmp_path):
    """subject01's files turned into a lab frame with Y forward and Z up (a proper rotation:
    file (x, y, z) = OpenSim (z, x, y); markers, plates' forces, points and torques) and
    ``forward = "Y"``, ``up = "Z"``: with ``kinematics_from = "model_ik"`` the model is posed
    in its own frame (OpenSim's) and its points turned back, so the moments equal those of the
    files as shipped (the IK had not converged in any frame: the markers were given to the
    model in the lab's axes)."""
    def turn(f: int, cells: list[str]) -> None:
        for c in range(2, len(cells) - 2, 3):
            cells[c : c + 3] = [cells[c + 2], cells[c], cells[c + 1]]

    def turn_grf(t):
        for col in [c for c in t.columns if c.endswith("x")]:
            stem = col[:-1]
            if stem + "y" in t.columns and stem + "z" in t.columns:
                x, y, z = (t[stem + a].to_numpy().copy() for a in "xyz")
                t[stem + "x"], t[stem + "y"], t[stem + "z"] = z, x, y

    walk = _edit_trc(WALK, tmp_path / "walk.trc", turn)
    static = _edit_trc(STATIC, tmp_path / "static.trc", turn)
    grf = _grf_copy(tmp_path / "grf.mot", turn_grf)
    scn = _scenario(tmp_path, walk=walk, grf=grf, name="turned")
    text = scn.read_text().replace(str(STATIC), str(static))
    assert 'kinematics_from = "model_ik"' in text and 'forward = "X"\nup = "Y"' in text
    scn.write_text(text.replace('forward = "X"\nup = "Y"', 'forward = "Y"\nup = "Z"'))
    out = tmp_path / "out"
    assert main(["run", str(scn), str(SCN), "--out", str(out), "--quiet",
                 "--set", "output.report=false"]) == 0
    for side in ("right", "left"):
        a = pd.read_csv(out / "turned" / f"joint_moments_{side}.csv")
        b = pd.read_csv(out / SCN.stem / f"joint_moments_{side}.csv")
        for j in ("hip", "knee", "ankle"):
            np.testing.assert_allclose(a[f"{j}_Nm"], b[f"{j}_Nm"], atol=1e-6, err_msg=j)


def test_a_marker_far_from_the_posed_model_flags_the_run(tmp_path):
    """Sternum 0.4 m off in frames 40–45: no cluster carries it, so the cluster checks pass,
    but the model IK's marker error there is ~0.4 m (subject01's own worst, at the acromia that
    the lower-body model does not follow, is 113 mm); ``max_ik_marker_error_m`` (0.2 m) now
    flags it, exit 3 (the IK's errors had not been checked)."""
    walk = _shift_marker(tmp_path / "walk.trc", "Sternum", range(40, 46), 400.0)
    s, bad = _failed_checks(tmp_path, walk)
    assert [c["name"] for c in bad] == ["IK marker error (worst frame and marker)"]
    assert bad[0]["message"].startswith("marker Sternum: the posed model's marker up to ")
    assert 0.3 < s["lab_gait"]["ik_marker_error_max_m"]["Sternum"] < 0.5
    assert 0.3 < s["lab_gait"]["ik_marker_error_sagittal_max_m"]["Sternum"] < 0.5


def _lateral(tmp_path: Path, dz_mm: float, edit=None) -> Path:
    """subject01's scenario with every marker (static and walking) and both plates' centre of
    pressure moved ``dz_mm`` along the lateral Z (a lab origin to the side of the walkway, at a
    plate's corner); ``edit(frame, cells)`` then applied to the walking trial's rows."""
    def shift(f: int, cells: list[str]) -> None:
        for c in range(4, len(cells), 3):
            if cells[c].strip():
                cells[c] = f"{float(cells[c]) + dz_mm:.6f}"

    def walk_edit(f: int, cells: list[str]) -> None:
        shift(f, cells)
        if edit is not None:
            edit(f, cells)

    def shift_cop(t):
        for prefix in ("", "1_"):
            t[f"{prefix}ground_force_pz"] = t[f"{prefix}ground_force_pz"] + dz_mm / 1000.0

    walk = _edit_trc(WALK, tmp_path / "walk.trc", walk_edit)
    static = _edit_trc(STATIC, tmp_path / "static.trc", shift)
    grf = _grf_copy(tmp_path / "grf.mot", shift_cop)
    scn = _scenario(tmp_path, walk=walk, grf=grf, name="lateral")
    scn.write_text(scn.read_text().replace(str(STATIC), str(static)))
    return scn


def test_a_lab_origin_to_the_side_gives_the_shipped_moments(tmp_path, shipped_run):
    """Every marker and CoP 0.5 m along the lateral axis: the planar model has no lateral
    translation, so each of its markers is 0.5 m from the trial's in 3-D (the run had been
    flagged: 'marker R.Acromium ... up to 576.9 mm'), but its IK's coordinates and the moments
    are the shipped ones (measured within 1e-5 N·m: the constant in the IK's cost moves its
    convergence by 4e-8 rad). The check reads the sagittal errors (the shipped run's), the 3-D
    ones stay OpenSim's (OpenSim 4.6's IK of this trial: RMS median 0.502 m, max 0.577 m),
    and a notice states the offset."""
    out = tmp_path / "out"
    assert main(["run", str(_lateral(tmp_path, 500.0)), "--out", str(out), "--quiet",
                 "--set", "output.report=false"]) == 0
    s = json.loads((out / "lateral" / "summary.json").read_text())
    ship = json.loads((shipped_run / "summary.json").read_text())
    lab, ref = s["lab_gait"], ship["lab_gait"]
    assert lab["ik_lateral_offset_m"] == pytest.approx(0.5 + ref["ik_lateral_offset_m"],
                                                       abs=1e-9)
    assert abs(ref["ik_lateral_offset_m"]) < 0.001  # subject01 walks along the model's plane
    for m, v in ref["ik_marker_error_sagittal_max_m"].items():
        assert lab["ik_marker_error_sagittal_max_m"][m] == pytest.approx(v, abs=1e-6), m
        assert lab["ik_marker_error_max_m"][m] > 0.45, m
    assert max(lab["ik_marker_error_max_m"].values()) == pytest.approx(0.5769, abs=1e-4)
    check = next(c for c in s["checks"] if c["name"].startswith("IK marker error"))
    assert check["pass"] and check["message"].startswith(
        "marker L.Acromium: the posed model's marker up to 75.89 mm from the trial's in the "
        "sagittal plane")
    (notice,) = [n for n in s["notices"] if n["kind"] == "ik_lateral_offset"]
    assert "lie 0.501 m along the lateral axis from the planar model" in notice["message"]
    assert not [n for n in ship.get("notices", []) if n["kind"] == "ik_lateral_offset"]
    for side in ("right", "left"):
        a = pd.read_csv(out / "lateral" / f"joint_moments_{side}.csv")
        b = pd.read_csv(shipped_run / f"joint_moments_{side}.csv")
        for j in ("hip", "knee", "ankle", "support"):
            np.testing.assert_allclose(a[f"{j}_Nm"], b[f"{j}_Nm"], rtol=0, atol=1e-4,
                                       err_msg=j)


def test_a_lab_origin_to_the_side_still_flags_a_swapped_marker(tmp_path):
    """The same lateral offset with Sternum and Top.Head swapped in frames 40-45: Sternum's
    error in the sagittal plane, 471.2 mm, fails the check, as it does without the offset."""
    a, b = (_marker_column(WALK, m) for m in ("Sternum", "Top.Head"))

    def swap(f: int, cells: list[str]) -> None:
        if f in range(40, 46):
            cells[a : a + 3], cells[b : b + 3] = cells[b : b + 3], cells[a : a + 3]

    out = tmp_path / "out"
    assert main(["run", str(_lateral(tmp_path, 500.0, swap)), "--out", str(out), "--quiet",
                 "--set", "output.report=false"]) == 3
    s = json.loads((out / "lateral" / "summary.json").read_text())
    bad = [c for c in s["checks"] if not c["pass"]]
    assert [c["name"] for c in bad] == ["IK marker error (worst frame and marker)"]
    assert bad[0]["message"].startswith("marker Sternum: the posed model's marker up to 471.2 mm")
    assert bad[0]["value"] == pytest.approx(0.4712, abs=1e-4)  # 0.4712 m without the offset


def test_lab_heel_toe_labels_reach_the_model_through_model_markers(tmp_path, capsys,
                                                                  shipped_run):
    """The shipped scenario (model_ik, .osim segments) on trials whose heel and toe are
    labelled RHEE, RTOE, LHEE, LTOE, with the marker set so relabelled: without
    ``[model_markers]`` one line under ``[motion] marker_set`` names the label, the model and
    the entry to give (it had been "[analysis] segment_parameters: ... no marker 'RHEE'", and
    the IK had left the four markers out); with it the IK pairs them with the model's markers,
    the foot frame and the posed heel and toe are the model's: the shipped moments, to the bit."""
    ren = {"R.Heel": "RHEE", "R.Toe.Tip": "RTOE", "L.Heel": "LHEE", "L.Toe.Tip": "LTOE"}

    def relabel(src: Path) -> Path:
        lines = src.read_text().splitlines()
        lines[3] = "\t".join(ren.get(c, c) for c in lines[3].split("\t"))
        (tmp_path / src.name).write_text("\n".join(lines) + "\n")
        return tmp_path / src.name

    walk, static = relabel(WALK), relabel(STATIC)
    text = (ROOT / "src" / "fccf" / "data" / "markersets" / "opensim_gait10dof18musc.toml"
            ).read_text().replace('name = "opensim_gait10dof18musc"', 'name = "lab"')
    for a, b in ren.items():
        text = text.replace(f'"{a}"', f'"{b}"')
    ms = tmp_path / "lab.toml"
    ms.write_text(text)
    scn = _scenario(tmp_path, walk=walk, name="labels")
    scn.write_text(scn.read_text().replace(str(STATIC), str(static)).replace(
        'marker_set = "opensim_gait10dof18musc"', f'marker_set = "{ms}"'))
    line = _run_fails(tmp_path, scn, capsys, "[motion] marker_set: DataError: marker set "
                      f"'lab': the heel_r label 'RHEE' is no marker of {OSIM}",
                      '[model_markers] heel_r = "R.Heel"')
    assert line.startswith("FAILED labels")
    ms.write_text(text + '\n[model_markers]\nheel_r = "R.Heel"\ntoe_r = "R.Toe.Tip"\n'
                  'heel_l = "L.Heel"\ntoe_l = "L.Toe.Tip"\n')
    out = tmp_path / "out"
    assert main(["run", str(scn), "--out", str(out), "--quiet", "--force",
                 "--set", "output.report=false"]) == 0
    lab = json.loads((out / "labels" / "summary.json").read_text())["lab_gait"]
    assert lab["settings"]["foot_markers"] == "model"
    assert {"R.Heel", "R.Toe.Tip", "L.Heel", "L.Toe.Tip"} <= set(lab["ik_marker_error_max_m"])
    for side in ("right", "left"):
        a = pd.read_csv(out / "labels" / f"joint_moments_{side}.csv")
        b = pd.read_csv(shipped_run / f"joint_moments_{side}.csv")
        pd.testing.assert_frame_equal(a, b)


def test_model_calibration_names_static_markers_it_cannot_pair(tmp_path):
    """``kinematics_from = "model_calibration"`` pairs the scaled model's markers with the static
    trial's by name, as the IK does. subject01 as shipped pairs all 13 of the pelvis and tibias:
    no warning. Its static trial with ``R.Ankle.Lat`` written ``R.AnkleLat`` had been calibrated
    from the other 12 without a word: one line in ``summary.json`` warnings names the file, the
    count, the marker and the label (and the right leg's moments move). A lab marker set that
    gives the role's label and ``[model_markers] malleolus_lat_r = "R.Ankle.Lat"`` pairs it: no
    warning, the shipped trial's moments to the bit."""
    sets = ["--quiet", "--set", "output.report=false",
            "--set", 'analysis.kinematics_from="model_calibration"',
            "--set", 'analysis.knee_moment="centre"']

    def run(scn: Path) -> tuple[list[str], dict[str, pd.DataFrame]]:
        out = tmp_path / "out"
        assert main(["run", str(scn), "--out", str(out), *sets]) == 0
        summary = json.loads((out / scn.stem / "summary.json").read_text())
        assert summary["status"] == "complete", summary["checks"]
        return ([w for w in summary["warnings"] if "pairs markers by name" in w],
                {s: pd.read_csv(out / scn.stem / f"joint_moments_{s}.csv")
                 for s in ("right", "left")})

    said, shipped = run(_scenario(tmp_path, name="calib"))
    assert said == []
    lines = STATIC.read_text().splitlines()
    assert "R.Ankle.Lat" in lines[3].split("\t")
    lines[3] = "\t".join("R.AnkleLat" if c == "R.Ankle.Lat" else c for c in lines[3].split("\t"))
    static = tmp_path / "static.trc"
    static.write_text("\n".join(lines) + "\n")
    scn = _scenario(tmp_path, name="relabelled")
    scn.write_text(scn.read_text().replace(str(STATIC), str(static)))
    said, moments = run(scn)
    assert said == [f"{static}: the model calibration pairs markers by name and found 12 of the "
                    f"13 markers of {OSIM} on the bodies it places (pelvis, tibia_r, tibia_l) "
                    "(not found: 'R.Ankle.Lat'); trial labels close to them: 'R.AnkleLat' (model "
                    "'R.Ankle.Lat'): give the trial's markers the model's names (a lab marker "
                    "set: [model_markers])"]
    assert not moments["right"].equals(shipped["right"])  # (calibrated without the marker)
    ms = tmp_path / "lab.toml"
    ms.write_text('name = "lab"\nbase = "opensim_gait10dof18musc"\n[markers]\n'
                  'malleolus_lat_r = "R.AnkleLat"\n[model_markers]\n'
                  'malleolus_lat_r = "R.Ankle.Lat"\n')
    scn = _scenario(tmp_path, name="mapped")
    scn.write_text(scn.read_text().replace(str(STATIC), str(static)).replace(
        'marker_set = "opensim_gait10dof18musc"', f'marker_set = "{ms}"'))
    said, moments = run(scn)
    assert said == []
    for side in ("right", "left"):
        pd.testing.assert_frame_equal(moments[side], shipped[side])


def _prefixed(src: Path, dst: Path, prefix: str) -> Path:
    """Copy a .trc with every marker label written ``<prefix>:<label>`` (Vicon Nexus's form)."""
    lines = src.read_text().splitlines()
    lines[3] = "\t".join(c if i < 2 or not c else f"{prefix}:{c}"
                         for i, c in enumerate(lines[3].split("\t")))
    dst.write_text("\n".join(lines) + "\n")
    return dst


def test_subject_prefixed_labels_give_the_shipped_moments(tmp_path, shipped_run):
    """subject01's static and walking .trc with every label written ``subject01:R.Heel`` (as
    Vicon Nexus exports them): the marker set's and the model's labels are found without the
    prefix, with a warning, and the moments equal the shipped run's (the run had failed: no
    marker 'R.ASIS')."""
    walk = _prefixed(WALK, tmp_path / "walk.trc", "subject01")
    static = _prefixed(STATIC, tmp_path / "static.trc", "subject01")
    scn = _scenario(tmp_path, walk=walk, name="prefixed")
    scn.write_text(scn.read_text().replace(str(STATIC), str(static)))
    out = tmp_path / "out"
    assert main(["run", str(scn), "--out", str(out), "--quiet",
                 "--set", "output.report=false"]) == 0
    summary = json.loads((out / "prefixed" / "summary.json").read_text())
    assert any("marker labels read without their prefix 'subject01:'" in w
               for w in summary["warnings"]), summary["warnings"]
    for side in ("right", "left"):
        a = pd.read_csv(out / "prefixed" / f"joint_moments_{side}.csv")
        b = pd.read_csv(shipped_run / f"joint_moments_{side}.csv")
        pd.testing.assert_frame_equal(a, b)


def _swapped_feet(tmp_path: Path) -> Path:
    """The shipped marker set with each foot's heel and toe roles swapped."""
    text = (ROOT / "src" / "fccf" / "data" / "markersets" / "opensim_gait10dof18musc.toml"
            ).read_text().replace('name = "opensim_gait10dof18musc"', 'name = "swapped"')
    for s in "RL":
        text = (text.replace(f'heel_{s.lower()} = "{s}.Heel"', "HEEL")
                .replace(f'toe_{s.lower()} = "{s}.Toe.Tip"', f'toe_{s.lower()} = "{s}.Heel"')
                .replace("HEEL", f'heel_{s.lower()} = "{s}.Toe.Tip"'))
    path = tmp_path / "swapped.toml"
    path.write_text(text)
    return path


_AXES_CASES = {  # case -> (edit of the scenario text, walk file, message after "<walk>: ")
    "up -Y": (('up = "Y"', 'up = "-Y"'), WALK,
              "the pelvis is 0.975 m below the heel along up = '-Y' (median over the frames): "
              "up's sign is wrong (up = \"Y\")"),
    "up Z": (('up = "Y"', 'up = "Z"'), WALK,
             "the pelvis stands 0.976 m from the heels along the file's Y and 0.000725 m along "
             "up = 'Z' (medians over the frames): up is not the vertical; check the up axis "
             "(up = \"Y\")"),
    "forward Z": (('forward = "X"', 'forward = "Z"'), WALK,
                  "the pelvis heads along the file's X, 88.0° away from forward = 'Z' (the "
                  "median over the frames of the ASIS line): check the forward axis (forward = "
                  "\"X\")"),
    "walks along -X": (None, "turned",
                       "the pelvis faces away from forward = 'X' (its heading 2° from the "
                       "opposite way): the subject walks the other way; give forward its sign "
                       "(forward = \"-X\")"),
    "heel and toe swapped": ("swapped", WALK,
                             "the toe markers are behind the heels along forward = 'X' (medians "
                             "over the frames: 'R.Heel' 0.277 m behind 'R.Toe.Tip', 'L.Heel' "
                             "0.273 m behind 'L.Toe.Tip'): the pelvis faces forward: marker set "
                             "'swapped' has the heel and toe markers swapped"),
}


@pytest.mark.parametrize("kinematics", ["model_ik", "markers"])
@pytest.mark.parametrize("case", list(_AXES_CASES))
def test_wrong_axes_are_named_before_the_model_ik(tmp_path, capsys, case, kinematics):
    """A wrong ``up`` (sign or axis), ``forward`` (axis or sign) or heel/toe roles, judged from
    the walking markers before anything uses the axes: with ``kinematics_from = "model_ik"``
    (the shipped scenario's) the same line as from the markers. The model's IK had run first
    and failed ("did not converge in 100 iterations in 103 frame(s)") for every case but the
    swapped markers, whose error had named the roles 'toe' and 'heel' of a 2-D trial, not the
    file's markers; a wrong up axis from the markers had been a stride hint (no clean stride)."""
    edit, walk, message = _AXES_CASES[case]
    grf = GRF
    if walk == "turned":
        walk, grf = _turned(tmp_path)
    scn = _scenario(tmp_path, walk=walk, grf=grf)
    text = scn.read_text()
    if edit == "swapped":
        edit = ('marker_set = "opensim_gait10dof18musc"',
                f'marker_set = "{_swapped_feet(tmp_path)}"')
    if edit is not None:
        assert text.count(edit[0]) == 1
        text = text.replace(*edit)
    if kinematics == "markers":
        text = (text.replace('kinematics_from = "model_ik"', 'kinematics_from = "markers"')
                .replace('knee_moment = "generalized"', ""))
    scn.write_text(text)
    line = _run_fails(tmp_path, scn, capsys)
    assert line.endswith(f"[motion] markers: DataError: {walk}: {message}"), line


def test_a_grf_in_millimetres_fails_in_one_line_before_the_kinematics(tmp_path, capsys):
    """subject01's GRF with its points in mm (and torques in N·mm) and no ``units=`` header:
    ``validate`` refuses it at ``[motion] grf`` saying the unit it looks like and the header
    line to add, and the run the same before it starts (exit 2; it had failed after the IK:
    "no foot within 100 mm of the centre of pressure", median distances of 339883 mm)."""
    def in_mm(t):
        for col in t.columns:
            if "_force_p" in col or "_torque_" in col:
                t[col] = t[col] * 1000.0

    grf = _grf_copy(tmp_path / "grf_mm.mot", in_mm)
    scn = _scenario(tmp_path, grf=grf)
    # validate says it (exit 2, a configuration error), and so does the run before it starts
    assert main(["validate", str(scn)]) == 2
    err = capsys.readouterr().err
    assert "[motion] grf: " in err and "grf_mm.mot: plate '': centre of pressure" in err
    assert "looks to be in 'mm'" in err and "header line 'units=mm'" in err
    out = tmp_path / "out"
    assert main(["run", str(scn), "--out", str(out)]) == 2
    assert "no foot within" not in capsys.readouterr().err
    assert not (out / scn.stem).exists()


def test_a_grf_out_of_sync_with_the_markers_is_a_failed_check(tmp_path):
    """subject01's GRF with every force column delayed by 48 samples (80 ms at its 600 Hz),
    its times kept: the plates' heel strikes all move 80 ms later against the markers' (Zeni
    et al. 2008) — the shipped file's offsets (+19.8 and +25.1 ms right, +29.9 and +25.4 ms
    left) plus 80 ms, to the file's time rounding (1e-4 s). It had been a complete run with
    the ankle moment up to 96 N·m off (of a 131 N·m peak); now the check fails for both feet
    (median +102 ms right, +110 ms left, against ±80 ms), while the shipped file passes it."""
    def delayed(t):
        cols = [c for c in t.columns if c != "time"]
        t[cols] = np.roll(t[cols].to_numpy(), 48, axis=0)

    out = tmp_path / "ok"
    assert main(["run", str(_scenario(tmp_path, name="ok")), "--out", str(out), "--quiet",
                 "--set", "output.report=false"]) == 0
    ok = json.loads((out / "ok" / "summary.json").read_text())["lab_gait"]["legs"]
    grf = _grf_copy(tmp_path / "grf_late.mot", delayed)
    s, failed = _failed_checks_with(tmp_path, _scenario(tmp_path, grf=grf))
    late = s["lab_gait"]["legs"]
    for side in ("right", "left"):
        a, b = ok[side]["heel_strike_offsets_s"], late[side]["heel_strike_offsets_s"]
        assert 0.015 < min(a) and max(a) < 0.035  # (+20 to +30 ms)
        n = len(b)  # (the left foot's last heel strike, 2.46 s, moves past the markers' end)
        np.testing.assert_allclose(np.array(b) - np.array(a[:n]), 0.080, atol=2e-4)
        assert late[side]["heel_strike_offset_s"] == pytest.approx(np.median(b), abs=1e-12)
    assert [c["name"] for c in failed] == ["right leg: plate vs kinematic heel strikes",
                                           "left leg: plate vs kinematic heel strikes"]
    assert failed[0]["message"].startswith(
        "right foot: the plates' heel strikes come +102 ms after the kinematic ones (median of 2; "
        "threshold ±80 ms;")
    assert "a GRF out of sync with the markers" in failed[1]["message"]
    passed = [c for c in json.loads((out / "ok" / "summary.json").read_text())["checks"]
              if "heel strikes" in c["name"]]
    assert [c["pass"] for c in passed] == [True, True]


def _failed_checks_with(tmp_path: Path, scn: Path) -> tuple[dict, list[dict]]:
    """Run ``scn``: flagged (exit 3); its summary and its failed checks."""
    out = tmp_path / "out"
    assert main(["run", str(scn), "--out", str(out), "--quiet",
                 "--set", "output.report=false"]) == 3
    s = json.loads((out / scn.stem / "summary.json").read_text())
    return s, [c for c in s["checks"] if not c["pass"]]
