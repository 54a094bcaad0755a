"""The command line against bad input, class by class (issue 13, "Why"): every class asserts the
exit code, one line naming the input (file, column, key, frames), and that a finished result in
the output folder is left exactly as it was.

The user trial of these tests is Winter's (2009) Appendix A walk written out as an OpenSim
``.trc`` (mm) and GRF ``.mot`` (``tests/gait_synth.py`` writers). His plate records one stance
(heel strike at frame 27); a second heel strike is added at frame 96, where his tabulated events
put it, by repeating the first stance's opening frames with the CoP moved on by the heel's
displacement, so the trial has one full stride on the plate (frames 27–96)::

    frame   0 ......... 27 ========= stance ========= 69 ......... 96 ==== 105
                        HS1                           TO           HS2 (added)

The expected numbers come from how each file is damaged (the NaN rows, the line cut, the rows
dropped), not from the code under test.
"""

from __future__ import annotations

import hashlib
import json
import shutil
import subprocess
import sys
from pathlib import Path

import gait_synth as gs
import numpy as np
import pandas as pd
import pytest

from fccf.motion.trials import load_winter_trial
from musclealloc.app.cli import main

ROOT = Path(__file__).resolve().parents[1]
WINTER = ROOT / "scenarios" / "winter_gait.toml"
NAME = "trial"  # every scenario of this module writes OUT/trial


# --------------------------------------------------------------------------------------------
# files
# --------------------------------------------------------------------------------------------
def _grf_columns(force: np.ndarray, cop: np.ndarray, free: np.ndarray) -> dict[str, np.ndarray]:
    n = len(force)
    z = np.zeros(n)
    return {"ground_force_vx": force[:, 0], "ground_force_vy": force[:, 1],
            "ground_force_vz": z, "ground_force_px": cop[:, 0], "ground_force_py": cop[:, 1],
            "ground_force_pz": z, "ground_torque_x": z, "ground_torque_y": z,
            "ground_torque_z": free}


def _winter_plate() -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    w = load_winter_trial()
    n = len(w.time)
    force, cop, free = w.grf.copy(), np.nan_to_num(w.cop), w.free_moment.copy()
    k = n - 96
    step = w.markers["heel"][96, 0] - w.markers["heel"][27, 0]
    force[96:] = w.grf[27:27 + k]
    cop[96:, 0] = w.cop[27:27 + k, 0] + step
    return w.time, force, cop, free


@pytest.fixture(scope="module")
def data(tmp_path_factory) -> Path:
    """Good and damaged copies of the trial's files."""
    d = tmp_path_factory.mktemp("matrix_data")
    w = load_winter_trial()
    t, force, cop, free = _winter_plate()
    gs.write_trc(d / "walk.trc", t, w.markers, rate_hz=w.rate_hz,
                 z_mm={m: 0.0 for m in w.markers})
    gs.write_grf_mot(d / "walk_grf.mot", t, _grf_columns(force, cop, free))
    # NaN in the vertical force during stance, frames 45-50
    nan_force = force.copy()
    nan_force[45:51, 1] = np.nan
    gs.write_grf_mot(d / "nan_grf.mot", t, _grf_columns(nan_force, cop, free))
    # the plate sampled at twice the marker rate (interpolated): resampled on load
    t2 = np.linspace(t[0], t[-1], 2 * len(t) - 1)
    fine = [np.column_stack([np.interp(t2, t, a[:, j]) for j in range(a.shape[1])])
            for a in (force, cop)]
    gs.write_grf_mot(d / "fine_grf.mot", t2,
                     _grf_columns(fine[0], fine[1], np.interp(t2, t, free)))
    lines = (d / "walk.trc").read_text().splitlines()
    # 6 header lines (5 + a blank) + 106 rows: the last row is line 112; cut it after 40 chars
    (d / "cut.trc").write_text("\n".join([*lines[:-1], lines[-1][:40]]) + "\n")
    (d / "short.trc").write_text("\n".join(lines[:-10]) + "\n")  # 96 of NumFrames=106 rows
    return d


GOOD_MOTION = 'markers = "walk.trc"\ngrf = "walk_grf.mot"'


def _scenario(d: Path, file: str, motion: str = GOOD_MOTION) -> Path:
    p = d / file
    p.write_text(f'[scenario]\nname = "{NAME}"\n[subject]\nmass_kg = 56.7\n'
                 f"[motion]\n{motion}\n[output]\nreport = false\n")
    return p


@pytest.fixture(scope="module")
def finished(data: Path, tmp_path_factory) -> Path:
    """An output folder holding a finished run of the good trial (copied by each test)."""
    out = tmp_path_factory.mktemp("finished") / "out"
    assert main(["run", str(_scenario(data, "good.toml")), "--out", str(out), "--quiet"]) == 0
    assert json.loads((out / NAME / "summary.json").read_text())["status"] == "complete"
    return out


def _snapshot(folder: Path) -> dict[str, str]:
    return {str(p.relative_to(folder)): hashlib.sha256(p.read_bytes()).hexdigest()
            for p in sorted(folder.rglob("*")) if p.is_file()}


@pytest.fixture
def out(finished: Path, tmp_path: Path) -> Path:
    dst = tmp_path / "out"
    shutil.copytree(finished, dst)
    return dst


def _run(capsys, *args: str) -> tuple[int, list[str], str]:
    code = main(list(args))
    cap = capsys.readouterr()
    assert "Traceback" not in cap.err
    return code, [ln for ln in cap.err.splitlines() if ln.strip()], cap.out


def _fails_cleanly(capsys, out: Path, scenario: Path, *expected: str) -> str:
    """Rerun over the finished result with a bad input: exit 1, one line naming the scenario
    and containing every ``expected`` text, the finished result untouched."""
    before = _snapshot(out)
    code, err, _ = _run(capsys, "run", str(scenario), "--out", str(out), "--force")
    assert code == 1, err
    assert len(err) == 1, err
    (line,) = err
    assert line.startswith(f"FAILED {NAME}: {scenario}: ["), line
    for text in expected:
        assert text in line, (text, line)
    assert _snapshot(out) == before
    return line


# --------------------------------------------------------------------------------------------
# data classes
# --------------------------------------------------------------------------------------------
def test_nan_in_the_force_plate_during_stance_is_named(data: Path, out: Path, capsys):
    """Not swing, not a 19-frame stride: the column and the six NaN frames (45-50, t of Winter's
    frames 46 and 51 = 0.643 and 0.715 s) are named."""
    s = _scenario(data, "nan.toml", 'markers = "walk.trc"\ngrf = "nan_grf.mot"')
    _fails_cleanly(capsys, out, s, "[motion] grf", "nan_grf.mot", "column ground_force_vy",
                   "frames 45-50", "t = 0.643–0.715 s")


def test_truncated_last_line_is_named_not_marker_names(data: Path, out: Path, capsys):
    """With a marker mapping given, the error still names the real cause: line 112 cut."""
    roles = "{hip = 'hip', knee = 'knee', ankle = 'ankle', heel = 'heel', toe = 'toe', " \
            "met5 = 'met5'}"
    s = _scenario(data, "cut.toml",
                  f'markers = "cut.trc"\ngrf = "walk_grf.mot"\nmarker_names = {roles}')
    line = _fails_cleanly(capsys, out, s, "[motion] markers", "cut.trc, line 112",
                          "the last line is truncated")
    assert "marker_names" not in line


def test_fewer_rows_than_the_header_says(data: Path, out: Path, capsys):
    s = _scenario(data, "short.toml", 'markers = "short.trc"\ngrf = "walk_grf.mot"')
    _fails_cleanly(capsys, out, s, "[motion] markers", "short.trc",
                   "96 data rows", "NumFrames=106")


def test_wrong_up_axis_says_no_heel_strike(data: Path, out: Path, capsys):
    """up = Z reads the plate's lateral force (0 N in these files) as vertical."""
    s = _scenario(data, "up.toml", 'markers = "walk.trc"\ngrf = "walk_grf.mot"\nup = "Z"')
    _fails_cleanly(capsys, out, s, "[motion] up", "no heel strike found", "walk_grf.mot",
                   "peak is 0 N")


def test_resampled_grf_warning_reaches_console_and_summary(data: Path, tmp_path: Path, capsys):
    """The data layer's warning is neither swallowed nor fatal: a WARNING line and
    summary.json ``warnings``."""
    s = _scenario(data, "fine.toml", 'markers = "walk.trc"\ngrf = "fine_grf.mot"')
    code, err, _ = _run(capsys, "run", str(s), "--out", str(tmp_path))
    assert code == 0
    lines = [ln for ln in err if "GRF resampled to the marker times" in ln]
    assert len(lines) == 1 and lines[0].startswith(f"WARNING {NAME}: warning: "), err
    summary = json.loads((tmp_path / NAME / "summary.json").read_text())
    assert any("GRF resampled" in w for w in summary["warnings"])


def test_runtime_warnings_are_recorded_not_silenced(tmp_path: Path, capsys, monkeypatch):
    """A numpy RuntimeWarning raised during a scenario (here: log(0) injected before the MTU
    study runs) ends up in summary.json and on the console, with where it came from."""
    import musclealloc.app.runner as runner

    real = runner.run_study

    def noisy(*args, **kwargs):
        np.log(np.zeros(1))  # RuntimeWarning: divide by zero encountered in log
        return real(*args, **kwargs)

    monkeypatch.setattr(runner, "run_study", noisy)
    s = ROOT / "scenarios" / "muscle_model" / "passive_stretch.toml"
    code, err, _ = _run(capsys, "run", str(s), "--out", str(tmp_path), "--set",
                        "output.report=false")
    assert code == 0
    summary = json.loads((tmp_path / "passive_stretch" / "summary.json").read_text())
    (w,) = summary["warnings"]
    assert w.startswith("RuntimeWarning (tests/test_cli_matrix.py:") and "divide by zero" in w
    assert any("divide by zero" in ln and ln.startswith("WARNING passive_stretch:")
               for ln in err)


# --------------------------------------------------------------------------------------------
# run health: infeasible frames, a wrong marker mapping
# --------------------------------------------------------------------------------------------
def _non_optimal(frames_csv: Path) -> list[int]:
    f = pd.read_csv(frames_csv)
    return f.loc[f["status"] != "optimal", "frame"].astype(int).tolist()


def _ranges(idx: list[int]) -> str:
    """Independent of the runner's formatter: split where consecutive frames jump."""
    groups: list[list[int]] = []
    for i in idx:
        if groups and i == groups[-1][-1] + 1:
            groups[-1].append(i)
        else:
            groups.append([i])
    return ", ".join(f"{g[0]}" if len(g) == 1 else f"{g[0]}-{g[-1]}" for g in groups)


def test_infeasible_frames_are_reported_flagged_and_exit_3(tmp_path: Path, capsys):
    """Winter's stride with the muscles balancing the knee (issue 13: 41 of 70 frames
    infeasible): one WARNING line per allocation with the count and the frame ranges read back
    from its frames.csv, the same in summary.json, the run "flagged" (not "complete"), exit 3;
    skipped on a second run, exit 3 again; 0 with --allow-failed-checks, still flagged."""
    args = ["run", str(WINTER), "--out", str(tmp_path), "--set", "output.report=false",
            "--set", 'allocation.balanced=["knee"]']
    code, err, out = _run(capsys, *args)
    assert code == 3
    assert err[-1] == ("musclealloc: 2 run-health checks failed: the runs are flagged, not "
                       "complete (exit 3; --allow-failed-checks exits 0)")
    summary = json.loads((tmp_path / "winter_gait" / "summary.json").read_text())
    assert summary["status"] == "flagged"
    lines = out.splitlines()
    assert lines[0].startswith("flagged  winter_gait -> ") and lines[0].endswith(
        " frames; 2 failed checks)")
    assert lines[-1].startswith("0 complete, 1 flagged, 0 skipped, 0 failed, 2 failed checks")
    failed = [c for c in summary["checks"] if not c["pass"]]
    assert {c["name"] for c in failed} == {"cubic__NATIVE: non-optimal frames",
                                           "minmax__NATIVE: non-optimal frames"}
    for key in ("cubic__NATIVE", "minmax__NATIVE"):
        bad = _non_optimal(tmp_path / "winter_gait" / "allocation" / key / "frames.csv")
        assert len(bad) == 41
        (line,) = [ln for ln in err if ln.startswith(f"WARNING winter_gait: {key}:")]
        assert f"{len(bad)} of 70 frames not optimal" in line and _ranges(bad) in line
        nof = summary["allocations"][key]["non_optimal_frames"]
        assert nof["count"] == 41 and nof["frames"] == _ranges(bad)
    before = _snapshot(tmp_path)
    code, err, out = _run(capsys, *args)  # skipped (finished), its checks still count
    assert code == 3 and out.startswith("skipped  winter_gait -> ")
    assert "(finished before, flagged: 2 failed checks; same settings; --force reruns)" in out
    assert _snapshot(tmp_path) == before
    code, err, _ = _run(capsys, *args, "--allow-failed-checks")
    assert code == 0
    assert err[-1] == "musclealloc: 2 run-health checks failed (--allow-failed-checks: exit 0)"
    assert _snapshot(tmp_path) == before
    code, _, out = _run(capsys, "run", str(WINTER), "--out", str(tmp_path / "ok"), "--set",
                        "output.report=false")
    assert code == 0  # the default stride: every frame optimal, every check passes
    assert out.startswith("complete winter_gait -> ")
    assert json.loads((tmp_path / "ok" / "winter_gait" / "summary.json").read_text())[
        "status"] == "complete"


def test_wrong_marker_mapping_is_refused(data: Path, tmp_path: Path, capsys):
    """Heel and toe swapped: the toe behind the heel is refused before any moment, one line
    naming both markers (the run had finished with non-optimal frames and exit 3, its moments
    computed on a backward foot); exit 1, nothing written."""
    roles = "{hip = 'hip', knee = 'knee', ankle = 'ankle', heel = 'toe', toe = 'heel', " \
            "met5 = 'met5'}"
    s = _scenario(data, "swap.toml",
                  f'markers = "walk.trc"\ngrf = "walk_grf.mot"\nmarker_names = {roles}')
    code, err, _ = _run(capsys, "run", str(s), "--out", str(tmp_path))
    assert code == 1
    assert len(err) == 1 and err[0].startswith(f"FAILED {NAME}: "), err
    assert "the toe marker 'toe' is behind the heel 'heel'" in err[0]  # (the roles)
    assert "the two are swapped" in err[0]
    assert not (tmp_path / NAME / "allocation").exists()


# --------------------------------------------------------------------------------------------
# configuration and output paths: exit 2, nothing written
# --------------------------------------------------------------------------------------------
def test_two_misspelt_keys_are_both_named(data: Path, out: Path, capsys):
    p = data / "typos.toml"
    p.write_text(f'[scenario]\nname = "{NAME}"\n[allocation]\ncriterias = ["cubic"]\n'
                 "[analysis]\ncutof_hz = 4.0\n")
    before = _snapshot(out)
    code, err, _ = _run(capsys, "run", str(p), "--out", str(out), "--force")
    assert code == 2
    assert len(err) == 2, err
    assert err[0].startswith(f"INVALID typos: {p}: [analysis] cutof_hz: unknown key 'cutof_hz'")
    assert "did you mean 'cutoff_hz'?" in err[0]
    assert err[1].startswith(f"INVALID typos: {p}: [allocation] criterias: unknown key")
    assert _snapshot(out) == before
    code, err, _ = _run(capsys, "validate", str(p))
    assert code == 2 and len(err) == 2 and all(ln.startswith("INVALID typos: ") for ln in err)


def test_out_naming_a_file(tmp_path: Path, capsys):
    f = tmp_path / "results.txt"
    f.write_text("keep me\n")
    code, err, _ = _run(capsys, "run", str(WINTER), "--out", str(f))
    assert code == 2
    assert err == [f"musclealloc: error: --out {f}: exists and is not a folder (give a folder)"]
    assert f.read_text() == "keep me\n"
    code, err, _ = _run(capsys, "run", str(WINTER), "--out", str(f / "sub"))
    assert code == 2
    assert err == [f"musclealloc: error: --out {f / 'sub'}: cannot create the folder "
                   "(Not a directory)"]
    assert f.read_text() == "keep me\n"


def test_out_in_an_unwritable_folder(tmp_path: Path, capsys):
    """An ``--out`` folder that cannot be created: a read-only folder for a user; for root, who
    writes anywhere permissions allow, a folder in Linux's sysfs (``/sys``), where no process may
    create one (``Operation not permitted``)."""
    import os

    if os.geteuid() != 0:
        ro = tmp_path / "ro"
        ro.mkdir()
        ro.chmod(0o500)
        target, parent = ro / "out", ro
    else:
        if not Path("/sys/kernel").is_dir():
            pytest.skip("root without a sysfs: no folder it cannot write")
        ro, target, parent = None, Path("/sys/musclealloc_test_out"), Path("/sys")
    try:
        code, err, _ = _run(capsys, "run", str(WINTER), "--out", str(target))
    finally:
        if ro is not None:
            ro.chmod(0o700)
    assert code == 2 and len(err) == 1, err
    assert err[0].startswith(f"musclealloc: error: --out {parent}"), err
    assert not target.exists()


def test_report_out_problems_exit_2(finished: Path, tmp_path: Path, capsys):
    code, err, _ = _run(capsys, "report", str(finished / NAME), "--out", str(tmp_path))
    assert code == 2 and err == [f"musclealloc: error: --out {tmp_path}: is a folder (give a "
                                 "file name, e.g. comparison.html)"]
    missing = tmp_path / "nowhere" / "r.html"
    code, err, _ = _run(capsys, "report", str(finished / NAME), "--out", str(missing))
    assert code == 2 and err == [f"musclealloc: error: --out {missing}: folder "
                                 f"{missing.parent} does not exist"]


def test_subprocess_out_file_no_traceback_and_debug_shows_it(tmp_path: Path):
    """The console script itself: one line and exit 2; ``--debug`` adds the traceback."""
    f = tmp_path / "file"
    f.write_text("")
    cmd = [sys.executable, "-m", "musclealloc.app.cli", "run", str(WINTER), "--out", str(f)]
    proc = subprocess.run(cmd, capture_output=True, text=True, timeout=120)
    assert proc.returncode == 2
    assert proc.stderr.strip().splitlines() == [
        f"musclealloc: error: --out {f}: exists and is not a folder (give a folder)"]
    proc = subprocess.run([*cmd, "--debug"], capture_output=True, text=True, timeout=120)
    assert proc.returncode != 0 and "Traceback (most recent call last)" in proc.stderr


def test_debug_prints_the_traceback_of_a_failed_scenario(data: Path, tmp_path: Path, capsys):
    s = _scenario(data, "nan_debug.toml", 'markers = "walk.trc"\ngrf = "nan_grf.mot"')
    assert main(["run", str(s), "--out", str(tmp_path), "--debug"]) == 1
    err = capsys.readouterr().err
    assert err.startswith(f"FAILED {NAME}: {s}: [motion] grf")
    assert "Traceback (most recent call last)" in err and "DataError" in err


def test_help_documents_exit_codes_and_allow_failed_checks(capsys):
    assert main(["run", "--help"]) == 0
    text = " ".join(capsys.readouterr().out.split())
    assert "--allow-failed-checks" in text and "exit 3" in text and "--debug" in text
    for code in ("0 success", "1 a scenario failed", "2 bad usage, configuration or output "
                 "path", "3 a run is flagged", "130 interrupted"):
        assert code in text, code
    readme = " ".join((ROOT / "README.md").read_text().split())
    assert "--allow-failed-checks" in readme and "3 a run is flagged" in readme


def _zeni(heel_x: np.ndarray, hip_x: np.ndarray, t: np.ndarray) -> np.ndarray:
    """Heel strikes by hand (Zeni et al. 2008): the interior local maxima of heel_x − hip_x,
    each refined by the vertex of the parabola through it and its neighbours,
    t* = t_i + (dt/2)(d_{i−1} − d_{i+1}) / (d_{i−1} − 2 d_i + d_{i+1})."""
    d = heel_x - hip_x
    dt = t[1] - t[0]
    out = []
    for i in range(1, d.size - 1):
        if d[i] > d[i - 1] and d[i] >= d[i + 1]:
            a, b, c = d[i - 1], d[i], d[i + 1]
            out.append(t[i] + 0.5 * dt * (a - c) / (a - 2 * b + c))
    return np.array(out)


def test_a_plate_out_of_sync_with_the_markers_is_a_failed_check(data: Path, tmp_path: Path,
                                                                capsys):
    """The shipped Winter trial: its tabulated heel strikes (0.386 and 1.373 s) come +39 and
    +42 ms after the markers' (the heel farthest forward of the hip marker, by hand below):
    the check passes. Its plate as a user file, delayed by 6 frames (its times kept, 14 or 15
    ms apart: written to 1 ms): every plate heel strike moves by those 6 steps, 84-90 ms (the
    same force values 6 frames later), so the offsets are the undelayed file's plus as much,
    and the run is flagged by the check (beyond ±80 ms)."""
    w = load_winter_trial()
    kin = _zeni(w.markers["heel"][:, 0], w.markers["hip"][:, 0], w.time)
    want = [float(h - kin[np.argmin(np.abs(kin - h))]) for h in w.events.heel_strike_times]
    np.testing.assert_allclose(want, [0.0394, 0.0417], atol=1e-4)
    ok = tmp_path / "shipped"
    assert main(["run", str(ROOT / "scenarios" / "winter_gait.toml"), "--out", str(ok),
                 "--quiet", "--set", "output.report=false"]) == 0
    leg = json.loads((ok / "winter_gait" / "summary.json").read_text())["gait"]["legs"]["right"]
    np.testing.assert_allclose(leg["heel_strike_offsets_s"], want, rtol=0, atol=1e-9)
    user = tmp_path / "user"
    assert main(["run", str(_scenario(data, "good.toml")), "--out", str(user), "--quiet"]) == 0
    s0 = json.loads((user / NAME / "summary.json").read_text())
    t = pd.read_csv(data / "walk_grf.mot", sep="\t", skiprows=6)
    cols = [c for c in t.columns if c != "time"]
    t[cols] = np.roll(t[cols].to_numpy(), 6, axis=0)
    head = (data / "walk_grf.mot").read_text().splitlines()[:6]
    late = data / "late_grf.mot"
    late.write_text("\n".join(head) + "\n" + t.to_csv(sep="\t", index=False))
    s = _scenario(data, "late.toml", GOOD_MOTION.replace("walk_grf.mot", "late_grf.mot"))
    code, err, _ = _run(capsys, "run", str(s), "--out", str(tmp_path / "late"))
    assert code == 3, err
    s1 = json.loads((tmp_path / "late" / NAME / "summary.json").read_text())
    a = s0["gait"]["legs"]["right"]["heel_strike_offsets_s"]
    b = s1["gait"]["legs"]["right"]["heel_strike_offsets_s"]
    shift = np.array(b) - np.array(a[:len(b)])  # (6 of the file's 14-15 ms steps)
    assert np.all((shift >= 6 * 0.014 - 1e-9) & (shift <= 6 * 0.015 + 1e-9)), shift
    failed = [c for c in s1["checks"] if not c["pass"]]
    assert [c["name"] for c in failed] == ["right leg: plate vs kinematic heel strikes"]


def test_a_user_plate_in_millimetres_is_refused_at_validation(data: Path, tmp_path: Path,
                                                              capsys):
    """Winter's plate as a user file with its centre of pressure ×1000 (mm) and no ``units=``
    line: ``validate`` refuses it at ``[motion] grf`` naming the unit it looks like (exit 2);
    the same file with ``units=mm`` before ``endheader`` validates."""
    lines = (data / "walk_grf.mot").read_text().splitlines()
    end = next(k for k, ln in enumerate(lines) if ln.strip().lower() == "endheader")
    cols = lines[end + 1].split("\t")
    pts = [j for j, c in enumerate(cols) if "_force_p" in c or "_torque_" in c]
    rows = []
    for ln in lines[end + 2:]:
        cells = ln.split("\t")
        for j in pts:
            cells[j] = repr(float(cells[j]) * 1000.0)
        rows.append("\t".join(cells))
    mm = data / "mm_grf.mot"
    mm.write_text("\n".join(lines[:end + 2] + rows) + "\n")
    s = _scenario(data, "mm.toml", GOOD_MOTION.replace("walk_grf.mot", "mm_grf.mot"))
    code, err, _ = _run(capsys, "validate", str(s))
    assert code == 2
    assert any("[motion] grf: " in e and "looks to be in 'mm'" in e for e in err), err
    declared = data / "mm_units_grf.mot"
    declared.write_text("\n".join(lines[:end] + ["units=mm"] + lines[end:end + 2] + rows) + "\n")
    s2 = _scenario(data, "mm2.toml", GOOD_MOTION.replace("walk_grf.mot", "mm_units_grf.mot"))
    code, err, _ = _run(capsys, "validate", str(s2))
    assert code == 0, err
