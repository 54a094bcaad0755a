"""What a run may write over, and when a finished run is recognised (QA round 4): nothing of
the user's is replaced, a changed data file is noticed, and the same run is the same from any
folder.

The scenario of most tests is the muscle-model ``synergists`` (two elbow flexors, four loads;
0.05 s to run), copied to a temporary folder with its model files.
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from musclealloc.app.cli import main
from musclealloc.app.scenario import MAX_NAME_BYTES, expand_paths, load_scenario

ROOT = Path(__file__).resolve().parents[1]
OSIM_DATA = ROOT / "src" / "fccf" / "data" / "opensim_gait10dof18musc"


@pytest.fixture
def synergists(tmp_path: Path) -> Path:
    shutil.copytree(ROOT / "scenarios" / "models", tmp_path / "models")
    text = (ROOT / "scenarios" / "muscle_model" / "synergists.toml").read_text()
    scn = tmp_path / "synergists.toml"
    scn.write_text(text.replace('"../models/', '"models/'))
    return scn


def _run(capsys, *args: str) -> tuple[int, str, str]:
    code = main(list(args))
    cap = capsys.readouterr()
    assert "Traceback" not in cap.err
    return code, cap.out, cap.err


def _tree(folder: Path) -> dict[str, bytes]:
    return {str(p.relative_to(folder)): p.read_bytes() for p in sorted(folder.rglob("*"))
            if p.is_file()}


def test_a_folder_or_file_of_the_users_is_never_replaced(synergists: Path, tmp_path: Path,
                                                         capsys):
    """``--out`` holding a folder named like the scenario that is not its run (notes of the
    user's; it had been replaced by the run and deleted), or a file of that name (it had been
    moved to a hidden ``.old`` name): refused, exit 2, left byte for byte; a run folder is
    replaced by ``--force`` as before."""
    out = tmp_path / "out"
    (out / "synergists").mkdir(parents=True)
    (out / "synergists" / "notes.txt").write_text("precious")
    before = _tree(out)
    code, _, err = _run(capsys, "run", str(synergists), "--out", str(out))
    assert code == 2 and _tree(out) == before
    assert (f"FAILED synergists: {synergists}: {out / 'synergists'} exists and is not a run "
            "of scenario 'synergists' (no summary.json of it): it is left as it is; move it "
            "away or choose another --out") in err
    shutil.rmtree(out / "synergists")
    (out / "synergists").write_text("a file")
    code, _, _ = _run(capsys, "run", str(synergists), "--out", str(out))
    assert code == 2 and (out / "synergists").read_text() == "a file"
    assert [p.name for p in out.iterdir()] == ["synergists"]  # (no hidden .old copy either)
    (out / "synergists").unlink()
    assert _run(capsys, "run", str(synergists), "--out", str(out))[0] == 0
    assert _run(capsys, "run", str(synergists), "--out", str(out), "--force")[0] == 0
    assert json.loads((out / "synergists" / "summary.json").read_text())["scenario"] == \
        "synergists"


def test_a_rerun_keeps_the_users_files_in_the_run_folder(synergists: Path, tmp_path: Path,
                                                         capsys):
    """Notes and a plot the user put in a run folder, one in a subfolder and one named like a
    file the run writes (``report.html``, the user's own copy of it): a rerun with ``--force``
    had deleted them with the old results. They are kept (the clash as ``report.kept.html``),
    listed in ``kept_files``, and the run's own files are the new run's."""
    out = tmp_path / "out"
    assert _run(capsys, "run", str(synergists), "--out", str(out), "--quiet")[0] == 0
    run = out / "synergists"
    first = json.loads((run / "summary.json").read_text())
    assert "report.html" in first["files"]
    (run / "notes.txt").write_text("precious")
    (run / "mine").mkdir()
    (run / "mine" / "fig.svg").write_text("<svg/>")
    (run / "report.html").unlink()  # the run's report, replaced by a file of the user's:
    (run / "report.html").write_text("my edited report")  # kept too, beside the new one
    first["files"].remove("report.html")
    (run / "summary.json").write_text(json.dumps(first))
    assert _run(capsys, "run", str(synergists), "--out", str(out), "--force", "--quiet")[0] == 0
    assert (run / "notes.txt").read_text() == "precious"
    assert (run / "mine" / "fig.svg").read_text() == "<svg/>"
    assert (run / "report.kept.html").read_text() == "my edited report"
    assert (run / "report.html").read_text() != "my edited report"
    second = json.loads((run / "summary.json").read_text())
    assert second["kept_files"] == {"mine/fig.svg": "mine/fig.svg", "notes.txt": "notes.txt",
                                    "report.html": "report.kept.html"}
    assert "notes.txt" not in second["files"]
    # a result the earlier run wrote and the user did not touch is replaced, not kept
    assert not [p for p in run.iterdir() if ".kept" in p.name and p.name != "report.kept.html"]


def test_report_writes_only_html(synergists: Path, tmp_path: Path, capsys):
    """``report --out`` naming the run's own summary.json (it had been overwritten, and the run
    unreadable): refused, exit 2; an .html name is written."""
    out = tmp_path / "out"
    assert _run(capsys, "run", str(synergists), "--out", str(out), "--quiet")[0] == 0
    run = out / "synergists"
    before = _tree(run)
    code, _, err = _run(capsys, "report", str(run), "--out", str(run / "summary.json"))
    assert code == 2 and _tree(run) == before
    assert "--out" in err and "give an .html file" in err
    assert _run(capsys, "report", str(run), "--out", str(tmp_path / "r.html"))[0] == 0


def test_killed_runs_leave_nothing_behind(synergists: Path, tmp_path: Path, capsys):
    """The hidden temporary folder of a run killed before its commit (a process id that no
    longer exists) is removed when the scenario runs again, and ``report OUT`` does not take a
    hidden folder for a run (it had listed ``.synergists.tmp-*`` as a second run)."""
    out = tmp_path / "out"
    assert _run(capsys, "run", str(synergists), "--out", str(out), "--quiet")[0] == 0
    dead = subprocess.run([sys.executable, "-c", "import os; print(os.getpid())"],
                          capture_output=True, text=True, check=True).stdout.strip()
    stale = out / f".synergists.tmp-{dead}-deadbeef"
    shutil.copytree(out / "synergists", stale)
    code, text, _ = _run(capsys, "report", str(out), "--out", str(tmp_path / "c.html"))
    assert code == 0 and "(1 run)" in text
    assert _run(capsys, "run", str(synergists), "--out", str(out), "--force", "--quiet")[0] == 0
    assert not stale.exists() and sorted(p.name for p in out.iterdir()) == ["synergists"]


def test_the_same_run_from_any_folder(synergists: Path, tmp_path: Path, capsys):
    """The scenario run from its folder, then from another with a relative path: the second is
    skipped (paths are stored absolute; relative ones had made the settings hash depend on the
    folder, and the same run was done again)."""
    out = tmp_path / "out"
    here = Path.cwd()
    try:
        os.chdir(tmp_path)
        assert _run(capsys, "run", "synergists.toml", "--out", str(out), "--quiet")[0] == 0
        (tmp_path / "elsewhere").mkdir()
        os.chdir(tmp_path / "elsewhere")
        code, text, _ = _run(capsys, "run", "../synergists.toml", "--out", str(out))
    finally:
        os.chdir(here)
    assert code == 0 and text.startswith("skipped  synergists -> ")
    settings = json.loads((out / "synergists" / "summary.json").read_text())["settings"]
    assert settings["model"]["file"] == str(tmp_path / "models" / "forearm.toml")


def test_sweep_point_names_stay_apart_and_short(synergists: Path, tmp_path: Path, capsys):
    """Sweep values 1e-4 and 1.0000001e-4 (``%g`` had named both ``-0.0001``, and the second was
    refused as a duplicate no one could rename), and a value long enough to pass the 255-byte
    file-name limit (the serial run had stopped at it, naming a temporary folder): distinct
    names, each at most MAX_NAME_BYTES, every point runs."""
    long = "a long description " * 15
    suite = tmp_path / "sweep.toml"
    suite.write_text(
        '[suite]\nname = "sw"\nbase = "synergists.toml"\n[sweep]\nmode = "zip"\n'
        '[sweep.parameters]\n'
        '"allocation.epsilon" = [1e-4, 1.0000001e-4, 2e-4]\n'
        f'"scenario.description" = ["x", "x", "{long}"]\n')
    names = [e.name for e in expand_paths([suite])]
    assert len(set(names)) == 3 and all(len(n.encode()) <= MAX_NAME_BYTES for n in names)
    assert names[0] == "synergists__epsilon-0.0001__description-x"
    assert names[1] == "synergists__epsilon-0.00010000001__description-x"
    assert len(names[2].encode()) == MAX_NAME_BYTES and names[2][-14:-12] == "--"
    code, text, _ = _run(capsys, "run", str(suite), "--out", str(tmp_path / "out"))
    assert code == 0 and "3 complete" in text


def test_a_set_value_is_named_as_such(synergists: Path, capsys):
    """An invalid ``--set`` value is blamed on ``--set``, not on the file (the file has no such
    key), and ``validate`` takes ``--set`` as ``run`` does."""
    want = (f"{synergists}: [allocation] epsilon: must be a number, got a string 'abc' (the "
            "value 'abc' is given by --set or a suite's [overrides], not by the file)")
    code, _, err = _run(capsys, "validate", str(synergists), "--set", "allocation.epsilon=abc")
    assert code == 2 and want in err
    code, text, _ = _run(capsys, "validate", str(synergists), "--set", "allocation.epsilon=1e-3")
    assert code == 0 and text.startswith("ok      synergists (model, ")


def test_the_grf_file_of_the_external_loads_counts_in_the_settings_hash(tmp_path: Path):
    """The osim scenario's ExternalLoads .xml names its GRF .mot (``<datafile>``): a change of
    that file's contents changes the settings hash, so the run is not skipped (the .xml alone
    was hashed, and a stale run with GRF off by 50 % had been kept)."""
    data = tmp_path / "data"
    shutil.copytree(OSIM_DATA, data)
    text = (ROOT / "scenarios" / "gait10dof18musc_walk.toml").read_text()
    scn = tmp_path / "walk.toml"
    scn.write_text(text.replace("../src/fccf/data/opensim_gait10dof18musc/", "data/"))
    first = load_scenario(scn)
    assert first.files["osim.external_loads.datafile"] == data / "subject01_walk_grf.mot"
    before = first.settings_hash  # (read now: the hash reads the files when asked)
    grf = data / "subject01_walk_grf.mot"
    grf.write_text(grf.read_text().replace("\t745.4661142\t", "\t845.4661142\t", 1))
    assert load_scenario(scn).settings_hash != before


def test_other_shipped_data_or_release_is_not_the_same_run(synergists: Path, tmp_path: Path,
                                                           capsys, monkeypatch):
    """The settings hash covers what the package ships: the same scenario is skipped on a
    rerun, but not once a shipped data file differs (here a copy of the shipped data, one
    muscle's F0 edited as an update of the package would) or the release differs (a run with
    another soleus F0 had been kept as finished: 5 frames infeasible in a fresh run)."""
    import musclealloc
    from musclealloc.app import scenario as sc

    out = tmp_path / "out"
    assert _run(capsys, "run", str(synergists), "--out", str(out), "--quiet")[0] == 0
    h0 = load_scenario(synergists).settings_hash
    assert _run(capsys, "run", str(synergists), "--out", str(out))[1].startswith("skipped  ")
    copies = []
    for k, root in enumerate(sc.data_roots()):
        shutil.copytree(root, tmp_path / f"data{k}", ignore=shutil.ignore_patterns("*.log"))
        copies.append(tmp_path / f"data{k}")
    monkeypatch.setattr(sc, "data_roots", lambda: copies)
    assert load_scenario(synergists).settings_hash == h0  # (the same contents: the same hash)
    toml = copies[1] / "muscles" / "gait2392_ankle.toml"
    text = toml.read_text()
    assert "3549" in text
    toml.write_text(text.replace("3549", "1000", 1))
    assert load_scenario(synergists).settings_hash != h0
    code, text, _ = _run(capsys, "run", str(synergists), "--out", str(out))
    assert code == 0 and not text.startswith("skipped")
    monkeypatch.undo()  # (the shipped data again)
    assert load_scenario(synergists).settings_hash == h0
    monkeypatch.setattr(musclealloc, "__version__", "99.0")
    assert load_scenario(synergists).settings_hash != h0


def test_a_failed_rerun_says_the_folder_holds_an_earlier_run(synergists: Path, tmp_path: Path,
                                                             capsys):
    """The muscle file broken after a first run: the rerun fails, and its line says that the
    run folder still holds the earlier run of other settings (it had said only FAILED, and the
    folder kept reading as the current, complete result)."""
    out = tmp_path / "out"
    assert _run(capsys, "run", str(synergists), "--out", str(out), "--quiet")[0] == 0
    muscles = tmp_path / "models" / "elbow_muscles.toml"
    muscles.write_text(muscles.read_text() + "\nbroken = = \n")
    code, _, err = _run(capsys, "run", str(synergists), "--out", str(out))
    assert code == 1
    assert (f"({out / 'synergists'} still holds an earlier run, complete, with other settings: "
            "not this one's results)") in err
    assert json.loads((out / "synergists" / "summary.json").read_text())["status"] == "complete"
