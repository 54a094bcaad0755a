"""Run-health checks of ``osim`` runs: reserve use per muscle-spanned coordinate and the residual
actuators' peaks, against OpenSim's guidelines ("Peak reserve actuator torques should typically
be less than 10% of the peak joint torque. Peak residual forces should typically be less than
10-20 N; peak residual moments, less than 75 Nm": OpenSim documentation, *Reserves and
Residuals*; defaults 10 %, 20 N, 75 N·m).

Each check's value is re-derived here from the run's own files: a residual's peak is
max |column| of the allocation's ``forces.csv`` (control × optimal force, N or N·m); a
coordinate reserve's fraction is max |its column of forces.csv| / max |the coordinate's column
of inverse_dynamics.csv| (a CoordinateActuator's force is its generalized force).
"""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from musclealloc.app.cli import main

ROOT = Path(__file__).resolve().parents[1]
SCN = ROOT / "scenarios" / "gait10dof18musc_walk.toml"
DATA = ROOT / "src" / "fccf" / "data" / "opensim_gait10dof18musc"
#: the residual actuators of gait10dof_Reserve_Actuators.xml and their units
RESIDUALS = {"FX": "N", "FY": "N", "MZ": "N·m"}
#: the coordinate reserves on coordinates the 18 muscles span
SPANNED = ("hip_flexion_r", "knee_angle_r", "ankle_angle_r", "hip_flexion_l", "knee_angle_l",
           "ankle_angle_l")


def _scenario(tmp: Path, *, model: Path | None = None, loads: bool = True,
              checks: str = "") -> Path:
    """The shipped scenario over 0.5–1.0 s, Σa² only, with absolute paths (and its own model,
    no external loads, or other [checks] lines when asked)."""
    text = SCN.read_text().replace("../src", str(ROOT / "src"))
    text = text.replace("time_range_s = [0.0, 2.5]", "time_range_s = [0.5, 1.0]")
    text = text.replace('criteria = ["quadratic", "cubic", "minmax"]', 'criteria = ["quadratic"]')
    text = text.replace("report = true", "report = false")
    if model is not None:
        text = text.replace(str(DATA / "subject01_scaled.osim"), str(model))
    if not loads:
        text = "\n".join(ln for ln in text.splitlines() if not ln.startswith("external_loads"))
    if checks:
        text = text.replace("[checks]\n", "[checks]\n" + checks + "\n")
    path = tmp / "scn.toml"
    path.write_text(text)
    return path


def _run(tmp: Path, scn: Path, *args: str) -> tuple[int, dict, Path]:
    code = main(["run", str(scn), "--out", str(tmp / "out"), "--quiet", *args])
    run = tmp / "out" / "gait10dof18musc_walk"
    return code, json.loads((run / "summary.json").read_text()), run


def _checks(summary: dict) -> dict[str, dict]:
    return {c["name"]: c for c in summary["checks"]}


def _derived(run: Path) -> tuple[dict[str, float], dict[str, float]]:
    """Residual peaks and reserve fractions from forces.csv and inverse_dynamics.csv."""
    forces = pd.read_csv(run / "allocation" / "quadratic__NATIVE" / "forces.csv")
    idm = pd.read_csv(run / "inverse_dynamics.csv")
    peaks = {n: float(np.abs(forces[n]).max()) for n in RESIDUALS}
    fractions = {c: float(np.abs(forces[f"{c}_reserve"]).max() / np.abs(idm[f"{c}_moment"]).max())
                 for c in SPANNED}
    return peaks, fractions


def test_shipped_scenario_declares_its_residuals(tmp_path):
    """subject01's walk without RRA: FX and FY beyond 20 N, declared (200 N) in the shipped
    scenario, so the run is complete; the checks hold the values of its files; the lumbar
    reserve (no muscle spans the lumbar joint) is a note, not a reserve check. With the
    guideline's 20 N the same run is flagged and exits 3, naming FX and FY."""
    code, summary, run = _run(tmp_path, _scenario(tmp_path))
    assert code == 0 and summary["status"] == "complete"
    peaks, fractions = _derived(run)
    ch = _checks(summary)
    for name, unit in RESIDUALS.items():
        c = ch[f"quadratic__NATIVE: residual {name}"]
        assert c["value"] == pytest.approx(peaks[name], rel=1e-9)
        assert c["threshold"] == (200.0 if unit == "N" else 75.0)
    for coord in SPANNED:
        c = ch[f"quadratic__NATIVE: reserve {coord}"]
        assert c["value"] == pytest.approx(fractions[coord], rel=1e-6, abs=1e-12)
        assert c["pass"] and c["threshold"] == 0.1
    assert not any("lumbar" in name for name in ch)
    assert any(n.startswith("lumbar_extension: no muscle spans it") for n in summary["notes"])
    assert peaks["FX"] > 20 and peaks["FY"] > 20 and peaks["MZ"] < 75

    shutil.rmtree(tmp_path / "out")
    code, summary, run = _run(tmp_path, _scenario(tmp_path),
                              "--set", "checks.max_residual_force_N=20")
    assert code == 3 and summary["status"] == "flagged"
    failed = sorted(c["name"] for c in summary["checks"] if not c["pass"])
    assert failed == ["quadratic__NATIVE: residual FX", "quadratic__NATIVE: residual FY"]
    msg = _checks(summary)["quadratic__NATIVE: residual FY"]["message"]
    assert msg.startswith(f"quadratic__NATIVE: the residual actuator FY reaches "
                          f"{peaks['FY']:.3g} N (threshold 20 N; OpenSim: peak residual forces "
                          "below 10-20 N, moments below 75 N·m; the kinematics,")


def test_weak_muscles_put_the_joints_on_the_reserves(tmp_path):
    """Every muscle at 2 % of its F0 (a scaling gone wrong): the reserves carry most of the
    hip, knee and ankle moments; the run had been complete, it is now flagged (exit 3), each
    fraction that of the run's files."""
    model = tmp_path / "weak.osim"
    text = (DATA / "subject01_scaled.osim").read_text()
    import re

    text, n = re.subn(r"<max_isometric_force>([0-9.eE+-]+)</max_isometric_force>",
                      lambda m: f"<max_isometric_force>{0.02 * float(m.group(1))!r}"
                                "</max_isometric_force>", text)
    assert n == 18
    model.write_text(text)
    code, summary, run = _run(tmp_path, _scenario(tmp_path, model=model))
    assert code == 3 and summary["status"] == "flagged"
    _, fractions = _derived(run)
    ch = _checks(summary)
    assert max(fractions.values()) > 0.5
    for coord in SPANNED:
        c = ch[f"quadratic__NATIVE: reserve {coord}"]
        assert c["value"] == pytest.approx(fractions[coord], rel=1e-6)
        assert c["pass"] == (fractions[coord] <= 0.1)


def test_no_external_loads_shows_in_the_residuals(tmp_path):
    """The ExternalLoads left out: the pelvis residual FY carries the body weight the GRF
    should (hundreds of N); flagged, the value that of forces.csv."""
    code, summary, run = _run(tmp_path, _scenario(tmp_path, loads=False))
    assert code == 3 and summary["status"] == "flagged"
    peaks, _ = _derived(run)
    c = _checks(summary)["quadratic__NATIVE: residual FY"]
    assert not c["pass"] and c["value"] == pytest.approx(peaks["FY"], rel=1e-9)
    assert peaks["FY"] > 500
