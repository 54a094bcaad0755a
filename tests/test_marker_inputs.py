"""User marker files in a gait study: ``[motion] marker_names`` (roles, partial mappings) and
short marker gaps (filled, and said so in ``summary.json`` ``notices``).

The trial is Winter's (2009) Appendix A walk (``fccf.motion.trials.load_winter_trial``) written
out in ``tmp_path`` as an OpenSim ``.trc`` (mm) and GRF ``.mot`` (``tests/gait_synth.py``
writers); his plate records one stance, so the studies allocate all frames.
"""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path

import gait_synth as gs
import numpy as np
import pandas as pd
import pytest
from scipy.interpolate import CubicSpline

from fccf.exceptions import DataError
from fccf.gait.pipeline import MARKER_ROLES, gait_inverse_dynamics, role_marker_names
from fccf.motion.trials import load_trial, load_winter_trial
from musclealloc import GaitStudy, run
from musclealloc.app.cli import main
from musclealloc.studies.base import StudyError, Subject

GAP_FRAME = 40  # 0-based row of the one-cell gaps (t = 0.572 s, mid-stance)


def _write(d: Path, name: str, markers: dict[str, np.ndarray], labels: dict[str, str] | None = None,
           ) -> Path:
    """Winter's time and rate, ``markers`` (m, sagittal) under ``labels`` (default: the names)."""
    w = load_winter_trial()
    labels = labels or {}
    named = {labels.get(k, k): v for k, v in markers.items()}
    return gs.write_trc(d / name, w.time, named, rate_hz=w.rate_hz,
                        z_mm={m: 0.0 for m in named})


@pytest.fixture(scope="module")
def files(tmp_path_factory) -> Path:
    d = tmp_path_factory.mktemp("marker_inputs")
    w = load_winter_trial()
    _write(d, "walk.trc", w.markers)
    _write(d, "renamed.trc", w.markers, {"knee": "R.Knee", "toe": "R.Toe"})
    gs.write_winter_grf(d / "walk_grf.mot", w)
    # one cell of the knee's X missing at GAP_FRAME: NaN, and an empty cell
    lines = (d / "walk.trc").read_text().split("\n")
    col = 2 + 3 * list(w.markers).index("knee")  # Frame#, Time, then X Y Z per marker
    for name, cell in (("nan_cell.trc", "NaN"), ("empty_cell.trc", "")):
        edited = list(lines)
        cells = edited[6 + GAP_FRAME].split("\t")  # 5 header lines and a blank one
        assert cells[0] == str(GAP_FRAME + 1)
        cells[col] = cell
        edited[6 + GAP_FRAME] = "\t".join(cells)
        (d / name).write_text("\n".join(edited))
    # 11 frames of the heel missing: longer than max_gap_frames = 10
    edited = list(lines)
    col = 2 + 3 * list(w.markers).index("heel")
    for i in range(30, 41):
        cells = edited[6 + i].split("\t")
        cells[col:col + 3] = ["", "", ""]
        edited[6 + i] = "\t".join(cells)
    (d / "long_gap.trc").write_text("\n".join(edited))
    return d


def _study(files: Path, trc: str = "walk.trc", **kw) -> GaitStudy:
    kw.setdefault("allocate", False)
    return GaitStudy(subject=Subject(mass_kg=56.7), markers_file=str(files / trc),
                     grf_file=str(files / "walk_grf.mot"), frames="all", **kw)


def _gap_notices(summary: dict) -> list[str]:
    return [n["message"] for n in summary.get("notices") or [] if n["kind"] == "gap_fill"]


# --------------------------------------------------------------------------------------------
# marker_names
# --------------------------------------------------------------------------------------------
def test_unknown_role_is_named_with_the_roles(files: Path):
    with pytest.raises(StudyError) as info:
        run(_study(files, marker_names={"kne": "knee"}))
    assert info.value.key == "motion.marker_names"
    text = str(info.value)
    assert "\n" not in text
    assert text.startswith("[motion] marker_names: unknown role 'kne' (the roles: "
                           "hip, knee, ankle, heel, toe, met5;")
    assert "did you mean 'knee'?" in text
    # the same in the pipeline's own marker_names, and for several unknown roles
    with pytest.raises(DataError, match=r"unknown roles 'pelvis', 'foot' \(the roles: hip, "
                                        r"knee, ankle, heel, toe, met5;"):
        gait_inverse_dynamics(marker_names={"pelvis": "rib", "foot": "toe", "hip": "hip"})


def test_unknown_role_from_the_command_line_is_one_line(files: Path, tmp_path: Path, capsys):
    s = tmp_path / "role.toml"
    s.write_text(f'[scenario]\nname = "role"\n[subject]\nmass_kg = 56.7\n[motion]\n'
                 f'markers = "{files / "walk.trc"}"\ngrf = "{files / "walk_grf.mot"}"\n'
                 'marker_names = { kne = "knee" }\n[analysis]\nframes = "all"\n'
                 '[output]\nreport = false\n')
    assert main(["run", str(s), "--out", str(tmp_path / "out"), "--quiet"]) == 1
    err = [ln for ln in capsys.readouterr().err.splitlines() if ln.strip()]
    assert len(err) == 1, err
    assert err[0].startswith(f"FAILED role: {s}: [motion] marker_names: unknown role 'kne' "
                             "(the roles: hip, knee, ankle, heel, toe, met5;")
    assert "Traceback" not in err[0]


def test_role_marker_names_keeps_the_default_of_every_role_not_named():
    assert role_marker_names({"knee": "R.Knee"}) == {
        "hip": "hip", "knee": "R.Knee", "ankle": "ankle", "heel": "heel", "toe": "toe",
        "met5": "met5"}
    assert role_marker_names(None) == {r: r for r in MARKER_ROLES}


def test_partial_mapping_equals_the_full_explicit_mapping(files: Path):
    """{knee = "knee"} maps the knee and keeps hip, ankle, ... under their own labels (before
    the fix the trial kept the knee only: "no marker 'hip'; available: knee")."""
    full = run(_study(files, marker_names={r: r for r in MARKER_ROLES})).gait.to_dataframe()
    partial = run(_study(files, marker_names={"knee": "knee"})).gait.to_dataframe()
    plain = run(_study(files)).gait.to_dataframe()
    pd.testing.assert_frame_equal(partial, full, check_exact=True)
    pd.testing.assert_frame_equal(plain, full, check_exact=True)
    # file labels that differ from the roles: only those two are named
    renamed = run(_study(files, "renamed.trc", marker_names={"knee": "R.Knee", "toe": "R.Toe"}))
    explicit = run(_study(files, "renamed.trc", marker_names={
        "hip": "hip", "knee": "R.Knee", "ankle": "ankle", "heel": "heel", "toe": "R.Toe",
        "met5": "met5"}))
    assert renamed.gait.settings["marker_names"] == {r: r for r in MARKER_ROLES}
    pd.testing.assert_frame_equal(renamed.gait.to_dataframe(), explicit.gait.to_dataframe(),
                                  check_exact=True)
    pd.testing.assert_frame_equal(renamed.gait.to_dataframe(), full, check_exact=True)


def test_partial_mapping_of_a_file_without_a_default_label_names_it(files: Path):
    """renamed.trc has no 'toe': mapping the knee only leaves the toe role on its default."""
    with pytest.raises(StudyError) as info:
        run(_study(files, "renamed.trc", marker_names={"knee": "R.Knee"}))
    assert info.value.key == "motion.marker_names"
    assert "marker(s) 'toe' not in the file; available: rib, hip, R.Knee" in str(info.value)


# --------------------------------------------------------------------------------------------
# short marker gaps
# --------------------------------------------------------------------------------------------
@pytest.mark.parametrize("trc", ["nan_cell.trc", "empty_cell.trc"])
def test_one_cell_gap_is_filled_and_noticed(files: Path, tmp_path: Path, trc: str):
    res = run(_study(files, trc))
    (msg,) = _gap_notices(res.summary)
    assert msg == (
        f"marker 'knee': file coordinate X missing at frame {GAP_FRAME} (0-based, t = 0.572 s) "
        f"of {files / trc}; its sagittal forward coordinate filled there by a "
        "not-a-knot cubic spline through the coordinate's valid frames "
        "(fccf.motion.signal.fill_gaps; gaps up to max_gap_frames=10 frames are filled, longer "
        "ones refused)")
    # Otherwise the run is the clean file's with the knee at GAP_FRAME where the spline puts
    # it: that trial, written out without a gap, gives the same results.
    clean = load_trial(markers_path=files / "walk.trc", grf_path=files / "walk_grf.mot")
    knee = clean.markers["knee"].copy()
    keep = np.arange(len(knee)) != GAP_FRAME
    # (X is forward: only the forward coordinate is filled; the measured up one is kept)
    knee[GAP_FRAME, 0] = CubicSpline(np.flatnonzero(keep), knee[keep, 0])(GAP_FRAME)
    assert 1e-3 < abs(knee[GAP_FRAME, 0] - clean.markers["knee"][GAP_FRAME, 0]) < 1e-2
    markers = {**clean.markers, "knee": knee}
    expected = run(dataclasses.replace(
        _study(files), markers_file=str(_write(tmp_path, "spline.trc", markers))))
    np.testing.assert_allclose(res.gait.trial.markers["knee"], knee, rtol=0, atol=1e-9)
    for name, values in clean.markers.items():
        if name != "knee":
            np.testing.assert_array_equal(res.gait.trial.markers[name], values)
    pd.testing.assert_frame_equal(res.gait.to_dataframe(), expected.gait.to_dataframe(),
                                  check_exact=False, rtol=0, atol=1e-6)
    assert _gap_notices(expected.summary) == []


def test_gap_notice_reaches_summary_json_and_the_clean_trial_has_none(files: Path,
                                                                      tmp_path: Path):
    for name, trc in (("gap", "nan_cell.trc"), ("clean", "walk.trc")):
        s = tmp_path / f"{name}.toml"
        s.write_text(f'[scenario]\nname = "{name}"\n[subject]\nmass_kg = 56.7\n[motion]\n'
                     f'markers = "{files / trc}"\ngrf = "{files / "walk_grf.mot"}"\n'
                     '[analysis]\nframes = "all"\n[output]\nreport = false\n')
        assert main(["run", str(s), "--out", str(tmp_path / "out"), "--quiet"]) == 0
    gap = json.loads((tmp_path / "out" / "gap" / "summary.json").read_text())
    clean = json.loads((tmp_path / "out" / "clean" / "summary.json").read_text())
    (msg,) = _gap_notices(gap)
    assert msg.startswith(f"marker 'knee': file coordinate X missing at frame {GAP_FRAME} ")
    assert _gap_notices(clean) == []
    # the other notices are the clean run's
    assert [n for n in gap["notices"] if n["kind"] != "gap_fill"] == clean["notices"]
    assert gap["allocations"].keys() == clean["allocations"].keys()
    for key, a in clean["allocations"].items():
        assert gap["allocations"][key]["frames_by_status"] == a["frames_by_status"]
        assert gap["allocations"][key]["objective_total"] == pytest.approx(
            a["objective_total"], rel=1e-3)


def test_gap_notice_names_the_file_label_of_a_mapped_marker(files: Path, tmp_path: Path):
    w = load_winter_trial()
    knee = w.markers["knee"].copy()
    knee[[20, 21, 22, 60]] = np.nan  # two gaps, both coordinates
    path = _write(tmp_path, "mapped_gap.trc", {**w.markers, "knee": knee}, {"knee": "R.Knee"})
    res = run(dataclasses.replace(_study(files), markers_file=str(path),
                                  marker_names={"knee": "R.Knee"}))
    (msg,) = _gap_notices(res.summary)
    assert msg.startswith("marker 'knee' (file label 'R.Knee'): file coordinates X, Y missing at "
                          "frames 20-22, 60 (0-based, t = 0.286–0.858 s) of ")


def test_long_gap_still_refused(files: Path):
    with pytest.raises(StudyError) as info:
        run(_study(files, "long_gap.trc"))
    assert "\n" not in str(info.value)
    assert "marker 'heel': gap longer than max_gap_frames=10: frames 30–40 (11 frames)" in str(
        info.value)


def test_a_trial_of_one_frame_is_named(files: Path, tmp_path: Path):
    """A .trc of its header and one data row: the file named (it had failed in the event
    detection: "signal 'fy': 1 frames, at least 2 are needed")."""
    lines = (files / "walk.trc").read_text().split("\n")
    keys, values = lines[1].split("\t"), lines[2].split("\t")
    values[keys.index("NumFrames")] = "1"  # (the header says one frame: not a file cut short)
    lines[2] = "\t".join(values)
    first = next(i for i, ln in enumerate(lines) if ln.split("\t")[0] == "1")
    one = tmp_path / "one.trc"
    one.write_text("\n".join(lines[:first + 1]) + "\n")
    with pytest.raises(DataError, match=r"one\.trc: 1 data row\(s\); a gait trial needs at "
                                        r"least 2 frames"):
        load_trial(markers_path=one, grf_path=files / "walk_grf.mot")
