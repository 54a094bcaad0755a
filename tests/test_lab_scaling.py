"""``lab_gait`` with ``[motion] scale_setup``: the generic gait10dof18musc scaled to subject01's
static trial and its markers placed within the run (``musclealloc.scaling``), then posed by the
IK on the walking markers.

The reference is the same scenario on **OpenSim's** scaled and placed model: the package's scaled
file with every marker moved to OpenSim 4.6's placement (the fixture of
``benchmarks/opensim_scale_reference.py``; every other number of the file equals OpenSim's to
8e-16: ``tests/test_scaling.py``). The two models differ only by the placement (markers within
0.32 mm), so the joint moments must agree to within what 0.3 mm of marker does to an IK.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from osim_scale import G10, case_folder, opensims_placement

from musclealloc.app.cli import main

ROOT = Path(__file__).resolve().parents[1]
SCN = ROOT / "scenarios" / "subject01_walk_markers.toml"


def _scenario(tmp_path: Path, name: str, model: Path, setup: Path | None) -> Path:
    text = SCN.read_text().replace("../src", str(ROOT / "src"))
    text = text.replace(str(G10 / "subject01_scaled.osim") + '"\nik_setup',
                        str(model) + '"\n' + (f'scale_setup = "{setup}"\n' if setup else "")
                        + "ik_setup")
    text = text.replace('name = "subject01_walk_markers"', f'name = "{name}"')
    assert ("scale_setup" in text) == (setup is not None)
    path = tmp_path / f"{name}.toml"
    path.write_text(text)
    return path


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("labscale")
    setup = case_folder("gait10dof18musc_placed", tmp)
    out = tmp / "out"
    generic = tmp / "gait10dof18musc.osim"
    assert main(["run", str(_scenario(tmp, "scaled_here", generic, setup)), "--out", str(out),
                 "--quiet"]) == 0
    here = out / "scaled_here"
    theirs = opensims_placement(here / "scaled_model.osim", tmp / "opensim_placed.osim")
    assert main(["run", str(_scenario(tmp, "opensim_model", theirs, None)), "--out", str(out),
                 "--quiet"]) == 0
    return here, out / "opensim_model"


def test_the_run_scales_the_generic_model_and_says_how(runs):
    here, _ = runs
    s = json.loads((here / "summary.json").read_text())
    sc = s["lab_gait"]["scaling"]
    assert sc["factors"]["femur_r"] == [1.14724] * 3 and sc["mass_kg"] == pytest.approx(72.6)
    assert [m["name"] for m in sc["measurements"]] == ["torso", "pelvis", "thigh", "shank",
                                                       "foot"]
    assert sc["placement"]["moved"] == 39 and sc["issues"] == [] and sc["paths_scaled"] == 18
    check = next(c for c in s["checks"] if c["name"] == "model scaling")
    assert check["pass"] and check["value"] == 0
    assert (here / "scaled_model.osim").exists()
    report = (here / "report.html").read_text()
    assert "Model: scaling and inverse kinematics" in report and "Markers placed" in report


def test_the_moments_are_those_of_opensims_scaled_and_placed_model(runs):
    """Both legs, every frame: hip, knee and ankle moments within 0.25 N·m of the run on
    OpenSim's model (peaks 50-131 N·m; measured 0.08 N·m, at the left knee)."""
    here, theirs = runs
    for side in ("right", "left"):
        a = pd.read_csv(here / f"joint_moments_{side}.csv")
        b = pd.read_csv(theirs / f"joint_moments_{side}.csv")
        assert list(a["time_s"]) == list(b["time_s"])
        for j in ("hip_Nm", "knee_Nm", "ankle_Nm"):
            d = np.nanmax(np.abs(a[j].to_numpy() - b[j].to_numpy()))
            peak = np.nanmax(np.abs(b[j].to_numpy()))
            assert d < 0.25 and peak > 30.0, (side, j, d, peak)


def test_a_scale_setup_needs_the_model_kinematics(tmp_path, capsys):
    setup = case_folder("gait10dof18musc_placed", tmp_path)
    scn = _scenario(tmp_path, "wrong", tmp_path / "gait10dof18musc.osim", setup)
    scn.write_text(scn.read_text().replace('kinematics_from = "model_ik"',
                                           'kinematics_from = "markers"').replace(
        'knee_moment = "generalized"', 'knee_moment = "centre"'))
    assert main(["validate", str(scn)]) == 2
    assert "[motion] scale_setup: does not apply" in capsys.readouterr().err


def test_the_segments_can_be_the_scaled_models(tmp_path):
    """``analysis.segments_from_model`` with ``motion.scale_setup``: the thigh, leg and foot
    masses of both legs are OpenSim's scaled model's (the fixture of its ScaleTool: femur,
    tibia, talus + calcn + toes), to 1e-12."""
    import csv

    from osim_scale import reference_csv

    setup = case_folder("gait10dof18musc_placed", tmp_path)
    scn = _scenario(tmp_path, "segments", tmp_path / "gait10dof18musc.osim", setup)
    text = scn.read_text()
    seg = next(ln for ln in text.splitlines() if ln.startswith("segment_parameters"))
    scn.write_text(text.replace(seg, "segments_from_model = true"))
    out = tmp_path / "out"
    assert main(["run", str(scn), "--out", str(out), "--quiet"]) == 0
    s = json.loads((out / "segments" / "summary.json").read_text())
    with reference_csv("gait10dof18musc_placed").open() as fh:
        ref = {r["key"]: float(r["values"]) for r in csv.DictReader(fh)
               if r["key"].endswith("]/mass")}

    def mass(body: str) -> float:
        return ref[f"/OpenSimDocument/Model/BodySet/objects/Body[{body}]/mass"]

    for side in ("right", "left"):
        rows = {r["segment"]: r for r in s["lab_gait"]["legs"][side]["segment_table"]}
        x = side[0]
        assert rows["thigh"]["mass_kg"] == pytest.approx(mass(f"femur_{x}"), rel=1e-12)
        assert rows["leg"]["mass_kg"] == pytest.approx(mass(f"tibia_{x}"), rel=1e-12)
        assert rows["foot"]["mass_kg"] == pytest.approx(
            mass(f"talus_{x}") + mass(f"calcn_{x}") + mass(f"toes_{x}"), rel=1e-12)
    assert s["lab_gait"]["segment_parameters_source"] == "scaled_model.osim"
