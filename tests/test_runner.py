"""The runner: output files, skipping, atomic writes, failures in suites, parallel backends,
solver swaps, and the shipped sweeps."""

from __future__ import annotations

import io
import json
import shutil
import sys
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from musclealloc.app import runner as runner_module
from musclealloc.app.runner import (
    DASK_INSTALL_HINT,
    Progress,
    ScenarioOutcome,
    is_finished,
    run_scenario,
    run_scenarios,
)
from musclealloc.app.scenario import InvalidScenario, expand_paths, load_scenario, load_suite
from musclealloc.exceptions import MuscleallocError

ROOT = Path(__file__).resolve().parents[1]
SCENARIOS = ROOT / "scenarios"
SUITE = SCENARIOS / "muscle_model" / "suite.toml"
NO_REPORT = {"output.report": False}

#: Where each shipped scenario or suite file has its expectation checked.
EXPECTATIONS = {
    "winter_gait.toml": "tests/test_cli.py::test_default_run_*",
    "gait10dof18musc_walk.toml": "tests/test_osim_scenario.py::test_*",
    "gait10dof18musc_from_markers.toml":
        "tests/test_osim_markers.py::test_the_shipped_scenario_from_markers_*",
    "muscle_model/suite.toml": "tests/test_muscle_model_suite.py::test_every_scenario_*",
    "muscle_model/isometric_force_length.toml":
        "tests/test_muscle_model_suite.py::test_isometric_force_length",
    "muscle_model/force_velocity.toml": "tests/test_muscle_model_suite.py::test_force_velocity",
    "muscle_model/passive_stretch.toml": "tests/test_muscle_model_suite.py::test_passive_stretch",
    "muscle_model/single_flexor.toml":
        "tests/test_muscle_model_suite.py::test_single_flexor_is_determinate",
    "muscle_model/synergists.toml":
        "tests/test_muscle_model_suite.py::test_synergists_closed_forms",
    "muscle_model/antagonists.toml":
        "tests/test_muscle_model_suite.py::test_antagonists_only_the_agonist",
    "muscle_model/via_point.toml": "tests/test_muscle_model_suite.py::test_via_point_moment_arm",
    "muscle_model/overload.toml": "tests/test_muscle_model_suite.py::test_overload_*",
    "sweeps/winter_cutoff.toml": "tests/test_runner.py::test_cutoff_sweep",
    "sweeps/synergist_solvers.toml": "tests/test_runner.py::test_swapping_the_solver_*",
    "subject01_walk_markers.toml":
        "tests/test_lab_scenario.py::test_shipped_scenario_writes_both_legs_every_stride",
}


def test_every_shipped_scenario_has_an_expectation():
    files = sorted(str(p.relative_to(SCENARIOS)) for p in SCENARIOS.rglob("*.toml")
                   if "models" not in p.parts)
    assert files == sorted(EXPECTATIONS)


def entries(overrides=None):
    return expand_paths([SUITE], overrides={**NO_REPORT, **(overrides or {})})


def comparable(run_dir: Path) -> dict[str, object]:
    """Every output of a run except timings (CSV frames; summary without timing fields)."""
    out: dict[str, object] = {}
    for p in sorted(run_dir.rglob("*.csv")):
        df = pd.read_csv(p)
        out[str(p.relative_to(run_dir))] = df.drop(columns=[c for c in df.columns
                                                           if c.startswith("solve_ms")])
    s = json.loads((run_dir / "summary.json").read_text())
    for key in ("started", "finished", "elapsed_s", "timings_s"):
        s.pop(key)
    for a in s["allocations"].values():
        for key in ("total_solve_s", "solve_ms_per_frame", "max_frame_solve_ms"):
            a.pop(key)
    out["summary.json"] = s
    return out


def assert_same(a: dict[str, object], b: dict[str, object]) -> None:
    assert a.keys() == b.keys()
    for k in a:
        if isinstance(a[k], pd.DataFrame):
            pd.testing.assert_frame_equal(a[k], b[k], check_exact=True)
        else:
            assert a[k] == b[k], k


@pytest.fixture(scope="module")
def serial(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("serial")
    report = run_scenarios(entries(), out, progress=Progress(enabled=False))
    assert report.exit_code == 0, [o.line() for o in report.failed]
    return out


# --------------------------------------------------------------------------------------------
# outputs
# --------------------------------------------------------------------------------------------
def test_output_layout(serial: Path):
    run = serial / "synergists"
    s = json.loads((run / "summary.json").read_text())
    assert s["status"] == "complete"
    assert s["settings_hash"] == load_scenario(SCENARIOS / "muscle_model" / "synergists.toml",
                                               overrides=NO_REPORT).settings_hash
    assert [m["name"] for m in s["muscles"]] == ["flexor", "flexor2"]
    assert [m["f0"] for m in s["muscles"]] == [1000.0, 600.0]
    assert {m["group"] for m in s["muscles"]} == {"flexor"}
    assert set(s["allocations"]) == {"cubic__NATIVE", "minmax__NATIVE"}
    a = s["allocations"]["cubic__NATIVE"]
    assert a["frames"] == 4 and a["frames_by_status"]["optimal"] == 4
    assert a["max_eom_residual"] < 1e-8
    assert a["total_solve_s"] > 0 and a["solve_ms_per_frame"] > 0
    assert s["settings"]["allocation"]["solver_settings"] == {
        "CLARABEL": {"tol_gap_abs": 1e-12, "tol_gap_rel": 1e-12}}
    assert s["report"]["status"].startswith("disabled")
    assert set(s["timings_s"]) >= {"load", "kinematics", "allocation", "total"}
    for f in s["files"]:
        assert (run / f).is_file(), f
    frames = pd.read_csv(run / "allocation" / "minmax__NATIVE" / "frames.csv")
    assert list(frames.columns[:6]) == ["time_s", "stride_pct", "status", "objective",
                                        "eom_residual", "solve_ms_share"]
    assert list(frames.columns[6:8]) == ["reserve_elbow_Nm", "bound_violation"]
    act = pd.read_csv(run / "allocation" / "minmax__NATIVE" / "activations.csv")
    assert list(act.columns) == ["time_s", "stride_pct", "flexor", "flexor2"]
    assert act["stride_pct"].isna().all()
    jm = pd.read_csv(run / "joint_moments.csv")
    assert list(jm.columns) == ["time_s", "stride_pct", "upper_arm_angle_Nm", "elbow_Nm"]
    assert not any(p.name.startswith(".") for p in serial.iterdir())


def test_jobs_2_gives_the_same_outputs(serial: Path, tmp_path: Path):
    report = run_scenarios(entries(), tmp_path, jobs=2, progress=Progress(enabled=False))
    assert report.exit_code == 0
    assert [o.name for o in report.outcomes] == [e.name for e in entries()]
    for o in report.outcomes:
        assert_same(comparable(serial / o.name), comparable(tmp_path / o.name))


def test_dask_local_cluster_gives_the_same_outputs(serial: Path, tmp_path: Path):
    """With the optional ``dask`` extra installed, the distributed backend (a local cluster)
    writes the same outputs as the serial run."""
    pytest.importorskip("dask.distributed")
    report = run_scenarios(entries(), tmp_path, dask="local", progress=Progress(enabled=False))
    assert report.exit_code == 0
    assert sorted(o.name for o in report.outcomes) == sorted(e.name for e in entries())
    for o in report.outcomes:
        assert_same(comparable(serial / o.name), comparable(tmp_path / o.name))


# --------------------------------------------------------------------------------------------
# skipping, forcing, atomic writes
# --------------------------------------------------------------------------------------------
def test_a_finished_run_whose_files_were_deleted_is_run_again(tmp_path: Path):
    """A rerun had said "finished before" and exited 0 with a CSV of the run deleted (the
    folder left incomplete although summary.json lists the file): it runs again and the file
    is back, the same bytes; with every file there it is skipped."""
    scn = load_scenario(SCENARIOS / "muscle_model" / "single_flexor.toml", overrides=NO_REPORT)
    assert run_scenario(scn, tmp_path).status == "complete"
    forces = tmp_path / scn.name / "allocation" / "cubic__NATIVE" / "forces.csv"
    text = forces.read_bytes()
    forces.unlink()
    again = run_scenario(scn, tmp_path)
    assert again.status == "complete" and forces.read_bytes() == text
    assert run_scenario(scn, tmp_path).status == "skipped"


def test_rerun_skips_finished_scenarios_unless_forced(tmp_path: Path):
    scn = load_scenario(SCENARIOS / "muscle_model" / "passive_stretch.toml", overrides=NO_REPORT)
    first = run_scenario(scn, tmp_path)
    assert first.status == "complete"
    stamp = (tmp_path / scn.name / "summary.json").stat().st_mtime_ns
    again = run_scenario(scn, tmp_path)
    assert again.status == "skipped" and "finished before" in again.line()
    assert (tmp_path / scn.name / "summary.json").stat().st_mtime_ns == stamp
    forced = run_scenario(scn, tmp_path, force=True)
    assert forced.status == "complete"
    assert (tmp_path / scn.name / "summary.json").stat().st_mtime_ns != stamp
    # different settings: not finished any more
    changed = load_scenario(SCENARIOS / "muscle_model" / "passive_stretch.toml",
                            overrides={**NO_REPORT, "mtu.lm_norm": [1.0, 1.2]})
    assert not is_finished(tmp_path / scn.name, changed.settings_hash)
    assert run_scenario(changed, tmp_path).status == "complete"
    # a summary without "complete" is not finished
    summary = tmp_path / scn.name / "summary.json"
    data = json.loads(summary.read_text())
    data["status"] = "running"
    summary.write_text(json.dumps(data))
    assert not is_finished(tmp_path / scn.name, changed.settings_hash)


def test_summary_source_is_absolute_and_old_relative_ones_still_work(tmp_path: Path,
                                                                      monkeypatch):
    """``summary.json`` ``source`` (the scenario file) had been stored as given, relative to
    the folder of the command; file paths are stored absolute (``source``, and the suite of
    ``origin``). A summary of an earlier release with a relative ``source`` is still a
    finished run (skipped) and still makes a report."""
    from musclealloc.app.report import write_report

    here = tmp_path / "project"
    shutil.copytree(SCENARIOS / "muscle_model", here / "muscle_model")
    shutil.copytree(SCENARIOS / "models", here / "models")
    monkeypatch.chdir(here)
    scn = load_scenario(Path("muscle_model") / "single_flexor.toml", overrides=NO_REPORT)
    assert run_scenario(scn, tmp_path / "out").status == "complete"
    summary = tmp_path / "out" / scn.name / "summary.json"
    data = json.loads(summary.read_text())
    assert data["source"] == str(here / "muscle_model" / "single_flexor.toml")
    assert data["origin"] == "file"
    suite = here / "muscle_model" / "mine.toml"
    suite.write_text("[suite]\nscenarios = ['passive_stretch.toml']\n")
    (point,) = load_suite(Path("muscle_model") / "mine.toml", overrides=NO_REPORT).entries
    assert run_scenario(point, tmp_path / "out").status == "complete"
    other = json.loads((tmp_path / "out" / point.name / "summary.json").read_text())
    assert other["source"] == str(here / "muscle_model" / "passive_stretch.toml")
    assert other["origin"] == f"suite {suite}"
    # an old summary: relative source; from another folder, the same run is skipped
    data["source"] = "muscle_model/single_flexor.toml"
    summary.write_text(json.dumps(data))
    monkeypatch.chdir(here / "muscle_model")
    again = load_scenario("single_flexor.toml", overrides=NO_REPORT)
    assert run_scenario(again, tmp_path / "out").status == "skipped"
    page = write_report(tmp_path / "out" / scn.name)
    assert page.is_file() and "single_flexor" in page.read_text()


def test_a_failure_while_writing_keeps_the_previous_result(tmp_path: Path, monkeypatch):
    scn = load_scenario(SCENARIOS / "muscle_model" / "synergists.toml", overrides=NO_REPORT)
    assert run_scenario(scn, tmp_path).status == "complete"
    before = comparable(tmp_path / scn.name)

    calls = {"n": 0}
    original = runner_module._write_csv

    def flaky(*args, **kwargs):
        calls["n"] += 1
        if calls["n"] == 2:
            raise OSError("disk full")
        return original(*args, **kwargs)

    monkeypatch.setattr(runner_module, "_write_csv", flaky)
    out = run_scenario(scn, tmp_path, force=True)
    assert out.status == "failed"
    assert "disk full" in out.message and "[output]" in out.message
    assert_same(before, comparable(tmp_path / scn.name))
    assert [p.name for p in tmp_path.iterdir()] == [scn.name]  # no temporary folder left
    # a scenario that never finished leaves nothing at all
    other = load_scenario(SCENARIOS / "muscle_model" / "antagonists.toml", overrides=NO_REPORT)
    calls["n"] = 1
    assert run_scenario(other, tmp_path).status == "failed"
    assert not (tmp_path / other.name).exists()


def test_unreadable_data_file_fails_one_scenario_only(tmp_path: Path):
    """One scenario of a suite names a muscle-set file that exists but cannot be read: it fails
    with one line naming the scenario, its file and the key; the others complete."""
    models = tmp_path / "models"
    shutil.copytree(SCENARIOS / "models", models)
    suite_dir = tmp_path / "suite"
    suite_dir.mkdir()
    for name in ("single_flexor", "synergists"):
        shutil.copy(SCENARIOS / "muscle_model" / f"{name}.toml", suite_dir / f"{name}.toml")
    broken = models / "broken_muscles.toml"
    broken.write_text("[[muscles]]\nname = 'flexor'\nmax_isometric_force_N = 'many'\n")
    text = (suite_dir / "single_flexor.toml").read_text()
    (suite_dir / "single_flexor.toml").write_text(
        text.replace("../models/elbow_muscles.toml", "../models/broken_muscles.toml"))
    (suite_dir / "suite.toml").write_text("[suite]\nglob = '*.toml'\n[overrides]\n"
                                          "'output.report' = false\n")
    suite = load_suite(suite_dir / "suite.toml")
    report = run_scenarios(suite.entries, tmp_path / "out", progress=Progress(enabled=False))
    status = {o.name: o for o in report.outcomes}
    assert status["synergists"].status == "complete"
    failed = status["single_flexor"]
    assert failed.status == "failed" and report.exit_code == 1
    line = failed.line()
    assert "\n" not in line
    assert line.startswith("FAILED single_flexor: ")
    assert str(suite_dir / "single_flexor.toml") in line
    assert "[muscles] file" in line and "broken_muscles.toml" in line
    assert not (tmp_path / "out" / "single_flexor").exists()


def test_invalid_entries_are_reported_not_run(tmp_path: Path):
    bad = InvalidScenario("bad", tmp_path / "bad.toml", "bad.toml: [allocation] solver: nope")
    report = run_scenarios([bad], tmp_path, progress=Progress(enabled=False))
    (o,) = report.outcomes
    assert o.status == "failed" and o.line() == "INVALID bad: bad.toml: [allocation] solver: nope"
    assert o.config_error
    assert report.exit_code == 2  # a configuration error


def test_report_module_missing_is_noted(tmp_path: Path, monkeypatch):
    import musclealloc

    monkeypatch.setitem(sys.modules, "musclealloc.app.report", None)  # import raises ImportError
    monkeypatch.delattr(musclealloc, "report", raising=False)
    scn = load_scenario(SCENARIOS / "muscle_model" / "passive_stretch.toml")
    assert scn.get("output.report") is True
    assert run_scenario(scn, tmp_path).status == "complete"
    s = json.loads((tmp_path / scn.name / "summary.json").read_text())
    assert s["status"] == "complete"
    assert s["report"]["status"] == "unavailable" and s["report"]["file"] is None
    assert not (tmp_path / scn.name / "report.html").exists()


def test_report_written_when_available(tmp_path: Path):
    scn = load_scenario(SCENARIOS / "muscle_model" / "synergists.toml")
    assert run_scenario(scn, tmp_path).status == "complete"
    s = json.loads((tmp_path / scn.name / "summary.json").read_text())
    assert s["report"] == {"file": "report.html", "status": "written"}
    assert "report.html" in s["files"]
    assert (tmp_path / scn.name / "report.html").read_text().lstrip().startswith("<!")


# --------------------------------------------------------------------------------------------
# backends and progress
# --------------------------------------------------------------------------------------------
def test_dask_missing_names_the_extra(tmp_path: Path, monkeypatch):
    """Without dask (an import of dask.distributed fails, as on a machine without the extra)."""
    monkeypatch.setitem(sys.modules, "dask.distributed", None)
    monkeypatch.setitem(sys.modules, "distributed", None)
    with pytest.raises(MuscleallocError) as info:
        run_scenarios(entries()[:1], tmp_path, dask="local", progress=Progress(enabled=False))
    assert DASK_INSTALL_HINT in str(info.value)
    assert 'pip install "musclealloc[dask]"' in str(info.value)


class _Tty(io.StringIO):
    def isatty(self) -> bool:
        return True


def test_progress_only_on_a_tty(tmp_path: Path):
    scn = load_scenario(SCENARIOS / "muscle_model" / "single_flexor.toml", overrides=NO_REPORT)
    tty = _Tty()
    run_scenarios([scn], tmp_path / "a", progress=Progress(stream=tty))
    text = tty.getvalue()
    assert "\r" in text and "single_flexor" in text and "frames" in text
    plain = io.StringIO()
    run_scenarios([scn], tmp_path / "b", progress=Progress(stream=plain))
    assert plain.getvalue() == ""
    quiet = _Tty()
    run_scenarios([scn], tmp_path / "c", progress=Progress(enabled=False, stream=quiet))
    assert quiet.getvalue() == ""


def test_outcome_lines():
    ok = ScenarioOutcome("x", "complete", Path("r/x"), seconds=1.5, n_frames=3)
    assert ok.line().startswith("complete x -> r/x (1.50 s, 3 frames)")
    # a study of curves (kind mtu) has no frames: its line does not say "0 frames"
    curves = ScenarioOutcome("c", "complete", Path("r/c"), seconds=0.25, n_frames=0)
    assert curves.line() == "complete c -> r/c (0.25 s)"
    assert ok.ok and not ScenarioOutcome("x", "failed", None, "boom").ok


# --------------------------------------------------------------------------------------------
# solver swaps and the shipped sweeps
# --------------------------------------------------------------------------------------------
def test_swapping_the_solver_changes_only_timings(tmp_path: Path):
    """The criterion × solver sweep of the synergists: every solver gives the same statuses,
    objectives and activations (within its tolerance); the only outputs that differ are the
    timings. (Both criteria have a unique minimiser here: Σa³ is strictly convex, and with two
    synergists min/max makes both ratios bind.)"""
    suite = load_suite(SCENARIOS / "sweeps" / "synergist_solvers.toml", overrides=NO_REPORT)
    report = run_scenarios(suite.entries, tmp_path, progress=Progress(enabled=False))
    assert report.exit_code == 0
    by_crit: dict[str, list[tuple[str, Path]]] = {}
    for scn in suite.scenarios:
        (run,) = scn.get("allocation.runs")
        by_crit.setdefault(run["criterion"], []).append((run["solver"], tmp_path / scn.name))
    assert {s for s, _ in by_crit["cubic"]} == {"CLARABEL", "SCS"}
    assert {s for s, _ in by_crit["minmax"]} >= {"CLARABEL", "HIGHS", "OSQP", "SCS"}
    for crit, runs in by_crit.items():
        ref_solver, ref = runs[0]
        ref_act = pd.read_csv(ref / "allocation" / f"{crit}__{ref_solver}" / "activations.csv")
        ref_fr = pd.read_csv(ref / "allocation" / f"{crit}__{ref_solver}" / "frames.csv")
        ref_jm = pd.read_csv(ref / "joint_moments.csv")
        for solver, run in runs[1:]:
            folder = run / "allocation" / f"{crit}__{solver}"
            act = pd.read_csv(folder / "activations.csv")
            fr = pd.read_csv(folder / "frames.csv")
            assert list(act.columns) == list(ref_act.columns)
            np.testing.assert_allclose(act.iloc[:, 2:], ref_act.iloc[:, 2:], rtol=1e-4,
                                       atol=1e-5, err_msg=f"{crit} {solver}")
            np.testing.assert_allclose(fr["objective"], ref_fr["objective"], rtol=1e-4,
                                       atol=1e-7)
            assert list(fr["status"]) == list(ref_fr["status"])
            pd.testing.assert_frame_equal(pd.read_csv(run / "joint_moments.csv"), ref_jm)


def test_swapping_the_solver_on_the_gait(tmp_path: Path):
    """Winter's gait with cubic on SCS and minmax on CLARABEL instead of NATIVE: every answer is
    polished to the exact optimum (min/max with its tie-break, which makes it unique), so the
    statuses, objectives and activations agree to 1e-9."""
    base = load_scenario(SCENARIOS / "winter_gait.toml", overrides=NO_REPORT)
    swap = load_scenario(SCENARIOS / "winter_gait.toml", name="winter_gait_swapped",
                         overrides={**NO_REPORT, "allocation.solvers.cubic": "SCS",
                                    "allocation.solvers.minmax": "CLARABEL"})
    report = run_scenarios([base, swap], tmp_path, progress=Progress(enabled=False))
    assert report.exit_code == 0
    a, b = tmp_path / base.name, tmp_path / swap.name
    pd.testing.assert_frame_equal(pd.read_csv(a / "joint_moments.csv"),
                                  pd.read_csv(b / "joint_moments.csv"))
    for (crit, s1), s2 in zip((("cubic", "NATIVE"), ("minmax", "NATIVE")), ("SCS", "CLARABEL"),
                              strict=True):
        fa, fb = a / "allocation" / f"{crit}__{s1}", b / "allocation" / f"{crit}__{s2}"
        ra, rb = pd.read_csv(fa / "frames.csv"), pd.read_csv(fb / "frames.csv")
        assert list(ra["status"]) == list(rb["status"]) == ["optimal"] * len(ra)
        np.testing.assert_allclose(ra["objective"], rb["objective"], rtol=1e-9, atol=1e-12)
        np.testing.assert_allclose(pd.read_csv(fa / "activations.csv").iloc[:, 2:],
                                   pd.read_csv(fb / "activations.csv").iloc[:, 2:], atol=1e-9)
    sa = json.loads((a / "summary.json").read_text())
    sb = json.loads((b / "summary.json").read_text())
    assert sa["muscles"] == sb["muscles"] and sa["n_frames"] == sb["n_frames"]


def test_cutoff_sweep(tmp_path: Path):
    """Joint moments of Winter's trial at 4, 6 and 8 Hz: the same frames and shape (the stride's
    ankle moment peaks near push-off at ~1.4–1.7 N·m/kg), smoother with a lower cut-off."""
    suite = load_suite(SCENARIOS / "sweeps" / "winter_cutoff.toml", overrides=NO_REPORT)
    report = run_scenarios(suite.entries, tmp_path, progress=Progress(enabled=False))
    assert report.exit_code == 0
    peaks, roughness = [], []
    for scn in suite.scenarios:
        run = tmp_path / scn.name
        s = json.loads((run / "summary.json").read_text())
        assert s["allocations"] == {} and not (run / "allocation").exists()
        jm = pd.read_csv(run / "joint_moments.csv")
        stride = jm[(jm["stride_pct"] >= 0) & (jm["stride_pct"] <= 100)]
        peaks.append(stride["ankle_Nm_per_kg"].max())
        roughness.append(np.abs(np.diff(stride["ankle_Nm"], 2)).mean())
    assert all(1.2 < p < 1.9 for p in peaks), peaks
    assert max(peaks) - min(peaks) < 0.15
    assert roughness[0] < roughness[1] < roughness[2]


def test_run_scenarios_keeps_the_given_order(tmp_path: Path, monkeypatch):
    """The order of the entries is kept; with ``--jobs 2`` the runs that finished before are
    said at once, no worker is given one (every skip had still cost a worker's start)."""
    import concurrent.futures as cf

    es = entries()
    report = run_scenarios(es, tmp_path, jobs=1, progress=Progress(enabled=False))
    assert [o.name for o in report.outcomes] == [e.name for e in es]
    submitted = []
    real = cf.ProcessPoolExecutor.submit
    monkeypatch.setattr(cf.ProcessPoolExecutor, "submit",
                        lambda self, *a, **k: submitted.append(a) or real(self, *a, **k))
    again = run_scenarios(es, tmp_path, jobs=2, progress=Progress(enabled=False))
    assert not submitted
    assert [o.name for o in again.outcomes] == [e.name for e in es]
    assert {o.status for o in again.outcomes} == {"skipped"}
    assert again.counts() == {"complete": 0, "flagged": 0, "skipped": len(es), "failed": 0,
                              "invalid": 0, "refused": 0}


def test_frame_solve_times_are_each_frames_own_or_named_a_share(tmp_path: Path):
    """Frames solved one by one (the cvxpy baseline, ``allocation.method = "cvxpy"``):
    ``solve_ms`` is each frame's own time (they differ, and add up to at most the allocation's
    total); one batched or vectorised solve (NATIVE, the default): the column is
    ``solve_ms_share`` and holds the joint solve split evenly."""
    src = SCENARIOS / "muscle_model" / "synergists.toml"
    for batch in (False, True):
        out = tmp_path / str(batch)
        method = {"allocation.method": "cvxpy"} if not batch else {}
        (scn,) = expand_paths([src], overrides={**NO_REPORT, **method})
        assert run_scenario(scn, out).status == "complete"
        s = json.loads((out / scn.name / "summary.json").read_text())
        for key, a in s["allocations"].items():
            frames = pd.read_csv(out / scn.name / "allocation" / key / "frames.csv")
            assert len(frames) == a["frames"] > 1
            col = "solve_ms_share" if batch else "solve_ms"
            other = ({"solve_ms", "solve_ms_share"} - {col}).pop()
            assert col in frames.columns and other not in frames.columns
            ms = frames[col].to_numpy()
            assert np.all(ms > 0)
            assert ms.sum() <= a["total_solve_s"] * 1e3 * (1 + 1e-9)
            if not batch:
                assert len(np.unique(ms)) > 1  # not one average copied into every row


def test_an_interrupted_parallel_run_starts_nothing_more_and_leaves_no_partial_folder(
        tmp_path: Path):
    """Ctrl-C during ``--jobs 2`` (here: the first outcome's callback raises the interrupt):
    the queued scenarios are cancelled and the workers stopped, so nothing is written after the
    interrupt; every folder left is a complete run that was reported; no temporary folder is
    left. (The pool had kept starting queued scenarios for seconds and reported none of those
    that finished.)"""
    names = ("single_flexor", "synergists", "via_point", "antagonists", "passive_stretch")
    entries = [load_scenario(SCENARIOS / "muscle_model" / f"{n}.toml",
                             overrides={"output.report": False}) for n in names]
    shown: list[str] = []

    def on_outcome(o):
        shown.append(o.name)
        if len(shown) == 1:
            raise KeyboardInterrupt

    out = tmp_path / "out"
    with pytest.raises(KeyboardInterrupt):
        run_scenarios(entries, out, jobs=2, progress=Progress(enabled=False),
                      on_outcome=on_outcome)
    left = sorted(p.name for p in out.iterdir())
    assert not [n for n in left if n.startswith(".")], left  # no temporary folder
    assert set(left) <= set(shown) and shown[0] in left
    for n in left:
        assert json.loads((out / n / "summary.json").read_text())["status"] == "complete"
    import time

    time.sleep(2.0)  # a worker left running would still write
    assert sorted(p.name for p in out.iterdir()) == left


def test_an_unreachable_dask_scheduler_is_one_line(tmp_path: Path, monkeypatch):
    """``--dask tcp://127.0.0.1:1`` (nothing listens): refused naming the address and the cause
    (it had said only "OSError" after ~30 s), and no output folder is left behind (an empty
    one had been)."""
    pytest.importorskip("dask.distributed")
    import musclealloc.app.runner as runner

    monkeypatch.setattr(runner, "DASK_CONNECT_TIMEOUT_S", 1.0)
    out = tmp_path / "out"
    with pytest.raises(MuscleallocError) as info:
        run_scenarios(entries()[:1], out, dask="tcp://127.0.0.1:1",
                      progress=Progress(enabled=False))
    assert str(info.value).startswith("--dask tcp://127.0.0.1:1: cannot connect to the "
                                      "scheduler (")
    assert not out.exists()


def test_a_run_committed_by_a_stopped_worker_is_reported(tmp_path: Path):
    """The race behind an interrupted ``--jobs`` run: a worker commits its run folder, then is
    stopped before its outcome reaches the parent. The folder (finished during this run, with
    these settings) is recorded from its summary, so every folder left is a reported run; one
    finished before the run started is not taken for this run's."""
    import concurrent.futures as cf
    import datetime as dt

    from musclealloc.app.runner import _stop_pool, run_scenario

    e = load_scenario(SCENARIOS / "muscle_model" / "single_flexor.toml",
                      overrides={"output.report": False})
    before = dt.datetime.now(dt.UTC).replace(microsecond=0)
    assert run_scenario(e, tmp_path, progress=Progress(enabled=False)).status == "complete"
    got: list = []
    outcomes = [None]

    def record(i, o):
        outcomes[i] = o
        got.append(o)

    pool = cf.ProcessPoolExecutor(max_workers=1)
    _stop_pool(pool, {}, [e], str(tmp_path), outcomes, record, before)
    assert [(o.name, o.status) for o in got] == [("single_flexor", "complete")]
    got.clear()
    outcomes[0] = None
    later = dt.datetime.now(dt.UTC).replace(microsecond=0) + dt.timedelta(seconds=5)
    _stop_pool(cf.ProcessPoolExecutor(max_workers=1), {}, [e], str(tmp_path), outcomes, record,
               later)
    assert got == []


def test_sigterm_is_handled_as_an_interrupt_while_a_run_goes_on():
    """A batch scheduler's SIGTERM during ``musclealloc run`` raises KeyboardInterrupt, so the
    run stops as with Ctrl-C (workers stopped, exit 130); it had exited 143 with no word and
    left the workers running. The previous handler is restored afterwards."""
    import os
    import signal

    from musclealloc.app.cli import _sigterm_as_interrupt

    before = signal.getsignal(signal.SIGTERM)
    with pytest.raises(KeyboardInterrupt), _sigterm_as_interrupt():
        os.kill(os.getpid(), signal.SIGTERM)  # (the handler runs at the next bytecode)
    assert signal.getsignal(signal.SIGTERM) is before


def test_a_pool_worker_ends_when_its_parent_is_gone():
    """The pool's initializer watches the parent: a worker whose parent is not the one it was
    started by (as after ``kill -9`` of ``musclealloc run --jobs 2``) exits 1 within a few
    polls instead of running on (here pid 1 stands for the vanished parent)."""
    import subprocess
    import sys

    code = ("import time\nfrom musclealloc.app.runner import _watch_parent\n"
            "_watch_parent(1, every_s=0.02)\ntime.sleep(30)\n")
    done = subprocess.run([sys.executable, "-c", code], timeout=20)
    assert done.returncode == 1


def test_negative_zeros_are_written_as_zero(tmp_path: Path):
    """A −0.0 (min/max on Winter's trial leaves exact −0.0 activations in 8 cells) is written
    ``0``, and every other number as before (a tiny negative keeps its sign)."""
    import re

    from musclealloc.app.runner import _write_csv

    df = pd.DataFrame({"a": [-0.0, 1.5, np.nan, -1e-17], "n": ["x", "y", "z", "w"]})
    _write_csv(df, tmp_path / "t.csv", "%.10g")
    assert (tmp_path / "t.csv").read_text().splitlines() == [
        "a,n", "0,x", "1.5,y", ",z", "-1e-17,w"]
    assert np.signbit(df["a"].to_numpy()[0])  # (the caller's frame is not changed)
    report = run_scenarios(expand_paths([SCENARIOS / "winter_gait.toml"], overrides=NO_REPORT),
                           tmp_path / "out", progress=Progress(enabled=False))
    assert report.exit_code == 0
    run = tmp_path / "out" / "winter_gait"
    files = sorted(run.rglob("*.csv"))
    assert any("minmax" in str(p) for p in files)
    for p in files:
        assert not re.search(r"(^|,)-0(\.0*)?(e[+-]?0+)?(,|$)", p.read_text(), re.M), p
