"""The ``musclealloc`` command line: the default run, rerun/--force, one-line errors, solvers,
report and validate."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from musclealloc.app.cli import main

ROOT = Path(__file__).resolve().parents[1]
SCENARIOS = ROOT / "scenarios"


@pytest.fixture(scope="module")
def default_run(tmp_path_factory) -> dict:
    """``musclealloc`` with no argument, from a folder without scenarios/: the packaged copy of
    winter_gait.toml runs into ./reports (report included)."""
    cwd = tmp_path_factory.mktemp("cwd")
    old = Path.cwd()
    os.chdir(cwd)
    try:
        t0 = time.perf_counter()
        code = main([])
        seconds = time.perf_counter() - t0
    finally:
        os.chdir(old)
    return {"code": code, "seconds": seconds, "cwd": cwd, "run": cwd / "reports" / "winter_gait"}


def test_default_run_completes_quickly(default_run: dict, capsys):
    assert default_run["code"] == 0
    assert default_run["seconds"] < 30.0  # "well under a minute" (a few seconds here)
    run = default_run["run"]
    s = json.loads((run / "summary.json").read_text())
    assert s["status"] == "complete" and s["scenario"] == "winter_gait" and s["kind"] == "gait"
    assert s["settings"]["scenario"]["name"] == "winter_gait"
    assert s["timings_s"]["total"] < 30.0
    assert set(s["allocations"]) == {"cubic__NATIVE", "minmax__NATIVE"}
    for f in s["files"]:
        assert (run / f).is_file()
    if s["report"]["status"] == "written":
        assert (run / "report.html").stat().st_size > 10_000
    else:  # the report module is not there yet
        assert s["report"]["status"] == "unavailable"


def test_default_run_outputs(default_run: dict):
    """Winter's stride: 70 frames, all solved, the equations of motion satisfied, the 12 ankle
    muscles with their groups and F0, the plantarflexors carrying the push-off."""
    run = default_run["run"]
    s = json.loads((run / "summary.json").read_text())
    jm = pd.read_csv(run / "joint_moments.csv")
    assert list(jm.columns[:6]) == ["time_s", "stride_pct", "hip_Nm", "knee_Nm", "ankle_Nm",
                                    "support_Nm"]
    np.testing.assert_allclose(jm["support_Nm"], jm["hip_Nm"] + jm["knee_Nm"] + jm["ankle_Nm"],
                               atol=1e-6)
    muscles = s["muscles"]
    assert len(muscles) == 12
    groups = {m["name"]: m["group"] for m in muscles}
    assert groups["soleus_r"] == "plantarflexor" and groups["tib_ant_r"] == "dorsiflexor"
    assert {m["name"]: m["f0"] for m in muscles}["soleus_r"] == 3549.0
    pf = [n for n, g in groups.items() if g == "plantarflexor"]
    for key, a in s["allocations"].items():
        assert a["frames"] == 70, key
        assert a["frames_by_status"]["optimal"] == 70, key
        assert a["max_eom_residual"] < 1e-6, key
        assert a["max_bound_violation"] < 1e-6, key
        folder = run / "allocation" / key
        forces = pd.read_csv(folder / "forces.csv")
        act = pd.read_csv(folder / "activations.csv")
        frames = pd.read_csv(folder / "frames.csv")
        assert list(forces.columns) == ["time_s", "stride_pct", *groups]
        # batch solve (the default): each row holds its share of the joint solve, named so
        assert list(frames.columns[:6]) == ["time_s", "stride_pct", "status", "objective",
                                            "eom_residual", "solve_ms_share"]
        assert "reserve_ankle_r_Nm" in frames.columns and "bound_violation" in frames.columns
        assert ((act.iloc[:, 2:] >= -1e-7) & (act.iloc[:, 2:] <= 1 + 1e-7)).all().all()
        assert forces["stride_pct"].between(0, 100).all()
        # push-off (40–60 % stride): the plantarflexors carry the large plantarflexor moment
        push = forces["stride_pct"].between(40, 55)
        assert forces.loc[push, pf].sum(axis=1).min() > 1000.0
    # the time and stride of the allocation frames are those of joint_moments.csv
    stride = jm[jm["stride_pct"].between(0, 100)]
    np.testing.assert_allclose(forces["time_s"], stride["time_s"], rtol=1e-9)


def test_rerun_skips_unless_forced(default_run: dict, capsys, monkeypatch):
    monkeypatch.chdir(default_run["cwd"])
    capsys.readouterr()
    stamp = (default_run["run"] / "summary.json").stat().st_mtime_ns
    assert main(["run", "--set", "output.report=true"]) == 0  # same settings: skipped
    out = capsys.readouterr().out
    assert "skipped  winter_gait" in out and "0 complete, 0 flagged, 1 skipped, 0 failed" in out
    assert (default_run["run"] / "summary.json").stat().st_mtime_ns == stamp
    assert main(["run", "--force", "--quiet", "--set", "output.report=false",
                 "--out", "forced"]) == 0
    assert capsys.readouterr().out == ""
    assert (default_run["cwd"] / "forced" / "winter_gait" / "summary.json").is_file()


def test_repository_default_is_used_in_the_repository(monkeypatch, capsys):
    """From the repository root, `musclealloc` means scenarios/winter_gait.toml (`validate`
    with the same default resolution, without running)."""
    from musclealloc.app.scenario import default_scenario_path

    monkeypatch.chdir(ROOT)
    assert default_scenario_path().resolve() == (SCENARIOS / "winter_gait.toml").resolve()
    assert main(["validate", str(default_scenario_path())]) == 0
    assert f"ok      winter_gait (gait, {ROOT / 'scenarios' / 'winter_gait.toml'})" in \
        capsys.readouterr().out


# --------------------------------------------------------------------------------------------
# errors: one line, no traceback
# --------------------------------------------------------------------------------------------
BAD = {
    "unknown_key.toml": ("[allocation]\ncriterias = ['cubic']\n", "[allocation] criterias"),
    "unknown_criterion.toml": ("[allocation]\ncriteria = ['cubic', 'maxmin']\n",
                               "[allocation] criteria"),
    "unknown_solver.toml": ("[allocation]\nsolver = 'MOSEK9'\n", "[allocation] solver"),
    "missing_file.toml": ("[motion]\nmarkers = 'nowhere.trc'\ngrf = 'nowhere.mot'\n",
                          "[motion] markers"),
    "wrong_type.toml": ("[allocation]\nepsilon = [1]\n", "[allocation] epsilon"),
}


@pytest.mark.parametrize("name", sorted(BAD))
def test_bad_files_give_one_clear_line(tmp_path: Path, capsys, name: str):
    text, key = BAD[name]
    p = tmp_path / name
    p.write_text(text)
    code = main(["run", str(p), "--out", str(tmp_path / "out")])
    captured = capsys.readouterr()
    assert code == 2  # a configuration error (docs/scenarios.md, musclealloc --help)
    lines = [ln for ln in captured.err.splitlines() if ln.strip()]
    assert "Traceback" not in captured.err
    # one line per configuration error: both missing files of missing_file.toml are named
    assert len(lines) == (2 if name == "missing_file.toml" else 1), captured.err
    # (INVALID, as validate says: exit 2; FAILED is a failure while running, exit 1)
    assert all(ln.startswith(f"INVALID {p.stem}: {p}: [") for ln in lines)
    assert lines[0].startswith(f"INVALID {p.stem}: {p}: {key}")
    if name == "missing_file.toml":
        assert lines[1].startswith(f"INVALID {p.stem}: {p}: [motion] grf: file not found")
    assert not (tmp_path / "out" / p.stem).exists()


def test_a_failing_scenario_does_not_stop_the_others(tmp_path: Path, capsys):
    bad = tmp_path / "bad.toml"
    bad.write_text("[allocation]\nsolver = 'NOPE'\n")
    good = SCENARIOS / "muscle_model" / "passive_stretch.toml"
    code = main(["run", str(bad), str(good), "--out", str(tmp_path / "out"),
                 "--set", "output.report=false"])
    captured = capsys.readouterr()
    assert code == 2  # bad.toml is a configuration error; the good one still ran
    assert "INVALID bad:" in captured.err
    assert "complete passive_stretch" in captured.out
    assert "1 complete, 0 flagged, 0 skipped, 0 failed, 1 invalid" in captured.out


def test_configuration_errors_exit_2(tmp_path: Path, capsys):
    assert main(["run", str(tmp_path / "nope.toml")]) == 2
    err = capsys.readouterr().err
    assert err.startswith("musclealloc: error: ") and len(err.strip().splitlines()) == 1
    assert main(["run", str(SCENARIOS / "winter_gait.toml"), "--jobs", "0"]) == 2
    assert "--jobs must be >= 1" in capsys.readouterr().err
    assert main(["run", "--set", "nodot=1"]) == 2
    assert "expected section.key=VALUE" in capsys.readouterr().err
    assert main(["frobnicate-not-a-file"]) == 2  # taken as a path
    capsys.readouterr()


def test_dask_missing_is_one_line(tmp_path: Path, capsys, monkeypatch):
    """Without dask (an import of dask.distributed fails, as on a machine without the extra)."""
    monkeypatch.setitem(sys.modules, "dask.distributed", None)
    monkeypatch.setitem(sys.modules, "distributed", None)
    code = main(["run", str(SCENARIOS / "muscle_model" / "passive_stretch.toml"), "--dask",
                 "--out", str(tmp_path)])
    err = capsys.readouterr().err
    assert code == 2
    assert err.strip() == ("musclealloc: error: the Dask backend needs dask.distributed, which "
                           'is not installed: pip install "musclealloc[dask]"')


def test_subprocess_error_has_no_traceback(tmp_path: Path):
    p = tmp_path / "typo.toml"
    p.write_text("[allocation]\nbalanced = 'ankle'\nepsilon = 'tiny'\n")
    proc = subprocess.run([sys.executable, "-m", "musclealloc.app.cli", "run", str(p), "--out",
                           str(tmp_path / "out")], capture_output=True, text=True, timeout=120)
    assert proc.returncode == 2
    assert "Traceback" not in proc.stderr
    assert proc.stderr.strip().splitlines() == [
        f"INVALID typo: {p}: [allocation] epsilon: must be a number, got a string 'tiny'"]


# --------------------------------------------------------------------------------------------
# solvers, report, validate, jobs
# --------------------------------------------------------------------------------------------
def test_solvers_lists_the_installed_solvers(capsys):
    assert main(["solvers"]) == 0
    out = capsys.readouterr().out
    rows = {ln.split()[0]: ln for ln in out.splitlines() if ln.strip()}
    for name in ("CLARABEL", "HIGHS", "OSQP", "SCS"):
        assert name in rows and rows[name].split()[1] == "yes", out
    assert "cubic" in rows["CLARABEL"] and "minmax" in rows["CLARABEL"]
    assert "minmax" in rows["HIGHS"] and "cubic" not in rows["HIGHS"]
    assert "quadratic" in rows["OSQP"] and "cubic" not in rows["OSQP"]
    assert "cubic" in rows["SCS"]
    assert "NATIVE" in rows and "cubic" in rows["NATIVE"] and "minmax" in rows["NATIVE"]
    # (as allocate picks them: p = 1 is a plain LP, which NATIVE does not take)
    assert ("default: minmax NATIVE, quadratic NATIVE, cubic/polynomial(p>1) NATIVE, "
            "polynomial(p=1) HIGHS") in out


def test_report_compares_runs(default_run: dict, tmp_path: Path, capsys):
    other = SCENARIOS / "muscle_model" / "synergists.toml"
    assert main(["run", str(other), "--out", str(tmp_path), "--quiet",
                 "--set", "output.report=false"]) == 0
    out = tmp_path / "compare.html"
    assert main(["report", str(default_run["run"]), str(tmp_path / "synergists"),
                 "--out", str(out)]) == 0
    assert "wrote" in capsys.readouterr().out
    text = out.read_text()
    assert "winter_gait" in text and "synergists" in text
    single = tmp_path / "single.html"
    assert main(["report", str(tmp_path / "synergists"), "--out", str(single)]) == 0
    assert single.is_file()
    assert main(["report", str(tmp_path / "nothing")]) == 2
    assert "not a finished run" in capsys.readouterr().err


def test_validate(capsys, tmp_path: Path):
    assert main(["validate", str(SCENARIOS / "sweeps" / "synergist_solvers.toml")]) == 0
    out = capsys.readouterr().out
    assert "ok      synergists__criteria-cubic__solver-SCS" in out
    assert "skipped synergists__criteria-cubic__solver-HIGHS" in out
    bad = tmp_path / "bad.toml"
    bad.write_text("[mtu]\nsweep = 'sideways'\n")
    assert main(["validate", str(bad)]) == 2
    assert "INVALID bad:" in capsys.readouterr().err


def test_quadratic_reserves_with_minmax_are_invalid_not_a_failed_run(capsys):
    """``reserve_penalty = "quadratic"`` with min/max: ``allocate`` refuses the pair, so the run
    had failed (exit 1, nothing written, the cubic allocation lost) after ``validate`` said ok;
    it is now a configuration error naming the key (exit 2) before anything runs."""
    args = [str(SCENARIOS / "winter_gait.toml"), "--set", "allocation.reserves=true",
            "--set", 'allocation.reserve_penalty="quadratic"']
    assert main(["validate", *args]) == 2
    err = capsys.readouterr().err
    assert "[allocation] reserve_penalty: quadratic reserves do not go with minmax" in err


def test_jobs_2_from_the_command_line(tmp_path: Path, capsys):
    suite = SCENARIOS / "muscle_model" / "suite.toml"
    args = ["--set", "output.report=false", "--quiet"]
    assert main(["run", str(suite), "--out", str(tmp_path / "a"), *args]) == 0
    assert main(["run", str(suite), "--out", str(tmp_path / "b"), "--jobs", "2", *args]) == 0
    names = sorted(p.name for p in (tmp_path / "a").iterdir())
    assert names == sorted(p.name for p in (tmp_path / "b").iterdir())
    for name in names:
        for f in sorted((tmp_path / "a" / name).rglob("*.csv")):
            rel = f.relative_to(tmp_path / "a")
            da, db = pd.read_csv(f), pd.read_csv(tmp_path / "b" / rel)
            cols = [c for c in da.columns if c not in ("solve_ms", "solve_ms_share")]
            pd.testing.assert_frame_equal(da[cols], db[cols], check_exact=True)


def test_report_timings_are_those_of_summary_json(default_run: dict):
    """One source of truth: every stage time the report shows is the one in summary.json, and it
    shows no total of its own (summary.json's total includes the report)."""
    run = default_run["run"]
    s = json.loads((run / "summary.json").read_text())
    if s["report"]["status"] != "written":
        pytest.skip("no report")
    text = (run / "report.html").read_text()
    stages = {k: v for k, v in s["timings_s"].items() if k not in ("report", "total")}
    assert stages and set(stages) >= {"load", "inverse_dynamics", "allocation"}
    for k, v in stages.items():
        assert f"{k} {v:.3g}" in text, k
    assert f"{sum(stages.values()):.3g} = setup" in text
    assert "<td>elapsed_s</td>" not in text
    assert s["elapsed_s"] == s["timings_s"]["total"]
    # the stages account for the whole run but the first summary.json write (~1 ms; they had
    # left ~30 % out: the study's spec, its first imports, the checks)
    parts = sum(v for k, v in s["timings_s"].items() if k != "total")
    assert parts <= s["elapsed_s"] <= parts + 0.005 + 0.03 * s["elapsed_s"]


def test_report_shows_the_run_health(default_run: dict):
    run = default_run["run"]
    s = json.loads((run / "summary.json").read_text())
    if s["report"]["status"] != "written":
        pytest.skip("no report")
    text = (run / "report.html").read_text()
    assert "Run health" in text and f"All {len(s['checks'])} checks passed." in text
    for c in s["checks"]:
        assert f"<td>{c['name']}</td>" in text


def test_a_closed_stdout_leaves_the_runs_and_the_exit_code(tmp_path: Path):
    """``musclealloc run suite.toml | head -0``: the reader closes the pipe at once; every
    scenario still runs and the exit code is the runs' (it had been "musclealloc: error:
    Broken pipe", exit 2, after the first line)."""
    suite = ROOT / "scenarios" / "muscle_model" / "suite.toml"
    out = tmp_path / "out"
    proc = subprocess.Popen([sys.executable, "-m", "musclealloc.app.cli", "run", str(suite),
                             "--out", str(out), "--set", "output.report=false"],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            env={**os.environ, "PYTHONPATH": str(ROOT / "src")})
    proc.stdout.close()
    err = proc.stderr.read().decode()
    assert proc.wait(timeout=300) == 0, err
    assert "Broken pipe" not in err and "Traceback" not in err
    assert len([d for d in out.iterdir() if (d / "summary.json").is_file()]) == 8


def test_a_misspelt_command_is_named_as_one(capsys, tmp_path: Path, monkeypatch):
    """``musclealloc rnu``: taken as a scenario path, it had said only "no such scenario file or
    folder"; it now suggests the command. A missing .toml is still a missing file."""
    monkeypatch.chdir(tmp_path)
    assert main(["rnu"]) == 2
    assert "rnu: no such scenario file or folder, nor a command; did you mean 'run'?" in \
        capsys.readouterr().err
    assert main(["nothing.toml"]) == 2
    assert capsys.readouterr().err.strip().endswith("nothing.toml: no such scenario file or folder")


def test_settings_no_run_uses_are_warned_about(tmp_path: Path, capsys):
    """``p = 2`` without ``polynomial`` and ``reserve_penalty = "quadratic"`` without reserves
    change nothing: the run says so in summary.json's warnings (they had been taken silently),
    and its numbers are the default run's."""
    base = ["run", str(SCENARIOS / "winter_gait.toml"), "--quiet", "--set", "output.report=false"]
    assert main([*base, "--out", str(tmp_path / "a")]) == 0
    assert main([*base, "--out", str(tmp_path / "b"), "--set", "allocation.p=2",
                 "--set", 'allocation.reserve_penalty="quadratic"']) == 0
    a, b = (json.loads((tmp_path / x / "winter_gait" / "summary.json").read_text("utf-8"))
            for x in "ab")
    assert not any("has no effect" in w for w in a["warnings"])
    said = [w for w in b["warnings"] if "has no effect" in w]
    assert len(said) == 2, b["warnings"]
    assert said[0].startswith("allocation.p = 2 has no effect: only 'polynomial' uses it")
    assert "allocation.reserve_penalty = 'quadratic' has no effect without reserves" in said[1]
    fa, fb = (pd.read_csv(tmp_path / x / "winter_gait" / "allocation" / "cubic__NATIVE"
                          / "activations.csv") for x in "ab")
    pd.testing.assert_frame_equal(fa, fb)


def test_an_output_folder_that_is_not_a_run_is_counted_as_refused(tmp_path: Path, capsys):
    """``--out`` holding a folder of the scenario's name that is not a run (a user's file in
    it): left as it is, exit 2, and the summary line says "1 refused (output folder)" (it had
    said "1 failed", which is exit 1's word)."""
    out = tmp_path / "o"
    (out / "winter_gait").mkdir(parents=True)
    (out / "winter_gait" / "data.txt").write_text("x")
    assert main(["run", str(SCENARIOS / "winter_gait.toml"), "--out", str(out)]) == 2
    text = capsys.readouterr().out
    assert "0 complete, 0 flagged, 0 skipped, 0 failed, 1 refused (output folder)" in text
    assert (out / "winter_gait" / "data.txt").read_text() == "x"



def test_polish_and_tie_break_are_scenario_keys(tmp_path: Path):
    """``allocation.polish = false`` and ``tie_break = false`` reach the solve: min/max by
    HiGHS on Winter's trial then equals ``allocate(..., polish=False, tie_break=False)`` on the
    same problem (the API, not the scenario layer) and its ``raw_status`` no longer says
    "polished"; the default run is polished. With NATIVE alone both keys change nothing, and the
    summary says so (one warning each)."""
    from musclealloc.allocation.core import allocate
    from musclealloc.studies.analysis import analyse_gait

    base = ["run", str(SCENARIOS / "winter_gait.toml"), "--quiet", "--set", "output.report=false",
            "--set", 'allocation.solvers={minmax="HIGHS"}',
            "--set", 'allocation.criteria=["minmax"]']
    assert main([*base, "--out", str(tmp_path / "a")]) == 0
    assert main([*base, "--out", str(tmp_path / "b"), "--set", "allocation.polish=false",
                 "--set", "allocation.tie_break=false"]) == 0
    run_a, run_b = (tmp_path / x / "winter_gait" / "allocation" / "minmax__HIGHS" for x in "ab")
    raw_a = pd.read_csv(run_a / "frames.csv")["raw_status"]
    raw_b = pd.read_csv(run_b / "frames.csv")["raw_status"]
    assert raw_a.str.contains("polished").all()
    assert not raw_b.str.contains("polished").any()
    ref = allocate(analyse_gait(criteria=()).problem, criterion="minmax", solver="HIGHS",
                   polish=False, tie_break=False)
    got = pd.read_csv(run_b / "activations.csv")
    np.testing.assert_allclose(got[list(ref.muscle_names)].to_numpy(), ref.activations,
                               rtol=1e-9, atol=1e-12)
    # (the LP's own vertex differs from the tie-broken answer somewhere)
    tied = pd.read_csv(run_a / "activations.csv")[list(ref.muscle_names)].to_numpy()
    assert np.abs(tied - ref.activations).max() > 1e-3
    native = ["run", str(SCENARIOS / "winter_gait.toml"), "--quiet", "--set",
              "output.report=false", "--out", str(tmp_path / "c"), "--set",
              "allocation.polish=false", "--set", "allocation.tie_break=false"]
    assert main(native) == 0
    s = json.loads((tmp_path / "c" / "winter_gait" / "summary.json").read_text("utf-8"))
    said = sorted(w for w in s["warnings"] if "has no effect" in w)
    assert [w.split(" has no effect")[0] for w in said] == [
        "allocation.polish = false", "allocation.tie_break = false"], s["warnings"]
