"""``osim`` scenarios posed by the package's IK (``[osim] markers``, ``ik_setup``) and from a
generic model (``[osim] scale_setup``), against OpenSim.

References:

* OpenSim 4.6's IK of subject01's walk (the shipped ``subject01_walk_IK.mot``, with the weights
  of ``subject01_Setup_IK.xml``): the package's IK minimises the same weighted marker objective,
  so at every frame its pose must do at least as well as OpenSim's (which stops within its
  accuracy), and the inverse dynamics and static optimisation on it must be OpenSim's pipeline's
  to within what that difference makes;
* OpenSim's scaled and placed gait10dof18musc (``osim_scale.opensims_placement``): the run that
  scales the generic model itself gives the moments of the run on OpenSim's model.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from osim_scale import G10, opensims_placement

from fccf.bodies.modelik import ModelKinematics, read_ik_task_weights
from fccf.bodies.osim import read_osim
from fccf.motion.io import read_storage, read_trc
from musclealloc.app.cli import main

ROOT = Path(__file__).resolve().parents[1]
SCN = ROOT / "scenarios" / "gait10dof18musc_walk.toml"
WALK, SETUP_IK = G10 / "subject01_walk.trc", G10 / "subject01_Setup_IK.xml"


def _scenario(tmp: Path, name: str, *, model: Path | None = None, markers: bool = True,
              scale: Path | None = None) -> Path:
    text = SCN.read_text().replace("../src", str(ROOT / "src"))
    text = text.replace('name = "gait10dof18musc_walk"', f'name = "{name}"')
    if markers:
        ik = next(ln for ln in text.splitlines() if ln.startswith("ik = "))
        text = text.replace(ik, f'markers = "{WALK}"\nik_setup = "{SETUP_IK}"')
    if model is not None:
        text = text.replace(str(G10 / "subject01_scaled.osim"), str(model))
    if scale is not None:
        text = text.replace("[osim]\n", f'[osim]\nscale_setup = "{scale}"\n')
    path = tmp / f"{name}.toml"
    path.write_text(text)
    return path


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("osimik")
    out = tmp / "out"
    scns = [_scenario(tmp, "opensim_ik", markers=False), _scenario(tmp, "our_ik")]
    assert main(["run", *map(str, scns), "--out", str(out), "--quiet"]) == 0
    return out


def test_the_ik_does_at_least_as_well_as_opensims_at_every_frame(runs):
    """Σ w |p(q) − m|² (OpenSim's IK objective, its task weights) at the package's pose and at
    OpenSim's, frame by frame, on the same model and markers: never higher."""
    kin = ModelKinematics.from_osim(read_osim(G10 / "subject01_scaled.osim"))
    w = {m: v for m, v in read_ik_task_weights(SETUP_IK).items() if v > 0 and m in kin.markers}
    trial = read_trc(WALK).to_metres()
    ours = read_storage(runs / "our_ik" / "ik.mot")
    theirs = read_storage(G10 / "subject01_walk_IK.mot")

    def cost(st) -> np.ndarray:
        idx = st.index()
        vals = {c: st.data[:, idx[c]] * (np.pi / 180.0 if st.in_degrees and
                                         kin.fccf.osim.coordinates[c].motion == "rotational"
                                         else 1.0)
                for c in kin.coordinates if c in idx}
        pos = kin.marker_positions(vals, list(w))
        total = np.zeros(st.data.shape[0])
        for m, wt in w.items():
            d = pos[m] - trial.positions[m]
            total += wt * np.where(np.isfinite(d).all(axis=1), (d ** 2).sum(axis=1), 0.0)
        return total

    a, b = cost(ours), cost(theirs)
    assert a.shape == b.shape == (151,)
    assert np.all(a <= b * (1 + 1e-9)), np.flatnonzero(a > b)
    assert np.median((b - a) / b) > 0  # (OpenSim's IK stops short of the optimum)


def test_the_inverse_dynamics_and_activations_are_opensims_pipelines(runs):
    """ID of all 10 coordinates within 0.5 N or N·m of the run on OpenSim's IK (measured: 0.21 N
    at pelvis_ty, peak 167 N; the moments within 0.072 N·m), min Σa³ activations within 5e-3
    (measured 8.4e-4); the same frames."""
    a = pd.read_csv(runs / "opensim_ik" / "inverse_dynamics.csv")
    b = pd.read_csv(runs / "our_ik" / "inverse_dynamics.csv")
    assert np.max(np.abs(a["time_s"] - b["time_s"])) < 1e-5  # (the .mot's 8 decimals)
    for c in a.columns[1:]:
        assert np.max(np.abs(a[c] - b[c])) < 0.5, c
    x, y = (pd.read_csv(r / "allocation" / "cubic__NATIVE" / "activations.csv")
            for r in (runs / "opensim_ik", runs / "our_ik"))
    muscles = x.columns[1:19]  # (the 18 muscles; the actuators' controls follow)
    assert muscles[0] == "hamstrings_r" and muscles[-1] == "tib_ant_l"
    assert np.nanmax(np.abs(x[muscles].to_numpy() - y[muscles].to_numpy())) < 5e-3
    s = json.loads((runs / "our_ik" / "summary.json").read_text())
    assert s["ik"]["frames"] == 151 and s["ik"]["file"] == "ik.mot"
    assert all(c["pass"] for c in s["checks"])


def test_the_shipped_scenario_from_markers_gives_opensims_models_moments(tmp_path):
    """``scenarios/gait10dof18musc_from_markers.toml`` (the generic gait10dof18musc, the shipped
    scale setup with its marker placement, the walking markers): complete, every allocation
    frame optimal, the scaled model and the IK written; its moments those of the same run on
    OpenSim's scaled and placed model within 0.5 N or N·m."""
    shipped = ROOT / "scenarios" / "gait10dof18musc_from_markers.toml"
    out = tmp_path / "out"
    assert main(["run", str(shipped), "--out", str(out), "--quiet"]) == 0
    here = out / "gait10dof18musc_from_markers"
    assert (here / "scaled_model.osim").exists() and (here / "ik.mot").exists()
    s = json.loads((here / "summary.json").read_text())
    assert s["status"] == "complete" and s["warnings"] == []
    assert s["scaling"]["issues"] == [] and s["scaling"]["placement"]["moved"] == 39
    assert all(a["non_optimal_frames"]["count"] == 0 for a in s["allocations"].values())
    # the report says how the model was made: its factors (the setup's manual femur scale)
    report = (here / "report.html").read_text()
    assert "Model: scaling and inverse kinematics" in report
    assert "<td>femur_r</td><td>1.14724</td>" in report and "written as ik.mot" in report
    theirs = opensims_placement(here / "scaled_model.osim", tmp_path / "opensim_placed.osim")
    text = shipped.read_text().replace("../src", str(ROOT / "src"))
    text = text.replace(str(G10 / "gait10dof18musc.osim"), str(theirs)).replace(
        'name = "gait10dof18musc_from_markers"', 'name = "opensims"')
    text = "\n".join(ln for ln in text.splitlines() if not ln.startswith("scale_setup"))
    (tmp_path / "opensims.toml").write_text(text)
    assert main(["run", str(tmp_path / "opensims.toml"), "--out", str(out), "--quiet"]) == 0
    a = pd.read_csv(here / "inverse_dynamics.csv")
    b = pd.read_csv(out / "opensims" / "inverse_dynamics.csv")
    worst = max(float(np.max(np.abs(a[c] - b[c]))) for c in a.columns[1:])
    assert worst < 0.5, worst


@pytest.mark.parametrize("edit, message", [
    (lambda t: t.replace("[osim]\n", f'[osim]\nik = "{G10 / "subject01_walk_IK.mot"}"\n'),
     "[osim] ik: and osim.markers are both given"),
    (lambda t: t.replace(f'markers = "{WALK}"', f'ik = "{G10 / "subject01_walk_IK.mot"}"'),
     "[osim] ik_setup: applies with osim.markers only"),
])
def test_bad_ik_keys_are_refused_in_one_line(tmp_path, capsys, edit, message):
    scn = _scenario(tmp_path, "bad")
    scn.write_text(edit(scn.read_text()))
    assert main(["validate", str(scn)]) == 2
    assert message in capsys.readouterr().err
