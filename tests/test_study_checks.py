"""The rules of ``mtu`` and ``lab_gait`` scenarios, on a file and on a spec built in Python alike.

A scenario file's cross-key rules (``check_file``) and :func:`musclealloc.run` on a spec built in
Python are one set of checks with one message naming the scenario key; a file's configuration
error is exit 2 before anything runs. Each file is a copy of a shipped scenario (its relative
``../src/...`` paths made absolute) with one thing changed.

* ``mtu``: a spec with no muscles (was an ``AttributeError`` on None), activations outside
  [0, 1] (a Python spec ran them: 4825 N at a = 1.5, −1608 N at a = −0.5), the force_length
  default of ``lm_norm`` (0.4…1.6 started below soleus' fibre thickness h/l_o = sin 25° =
  0.4226 and failed; each muscle now starts at its first value above it, 0.45 for soleus), and a
  given ``lm_norm`` below it (an error saying the value was the user's, now at validation).
* ``lab_gait``: ``knee_moment = "generalized"`` / ``foot_markers = "model"`` with marker
  kinematics (failed at run time naming ``[motion]``), and ``kinematics_from = "ik_mot"`` without
  a static trial (refused by the scenario although the API takes it; the joint moments are those
  of the run with the static trial, to the bit).
"""

from __future__ import annotations

import dataclasses
import json
import re
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

import musclealloc
from musclealloc import MtuStudy
from musclealloc.app.cli import main
from musclealloc.app.scenario import load_scenario
from musclealloc.studies.base import MuscleSource, StudyError

ROOT = Path(__file__).resolve().parents[1]
SCENARIOS = ROOT / "scenarios"
FL = SCENARIOS / "muscle_model" / "isometric_force_length.toml"
LAB = SCENARIOS / "subject01_walk_markers.toml"
IK_MOT = ROOT / "src" / "fccf" / "data" / "opensim_gait10dof18musc" / "subject01_walk_IK.mot"
SOLEUS = MuscleSource(set="gait2392_ankle", side="r", select=("soleus_r",))


def _copy(tmp_path: Path, src: Path, name: str, edit=lambda text: text) -> Path:
    """``src`` with its ``../src/`` paths absolute, edited by ``edit``, as ``tmp_path/name``."""
    text = src.read_text(encoding="utf-8").replace('"../src/', f'"{ROOT / "src"}/')
    path = tmp_path / name
    path.write_text(edit(text), encoding="utf-8")
    return path


def _drop(key: str):
    return lambda text: re.sub(rf"(?m)^{key} = .*\n", "", text)


def _set(key: str, value: str):
    return lambda text: re.sub(rf"(?m)^{key} = .*$", f"{key} = {value}", text)


def _run(capsys, *argv: str) -> tuple[int, str]:
    code = main(list(argv))
    return code, capsys.readouterr().err


def _python_error(spec) -> StudyError:
    """The error of running ``spec``, or of building it (``spec`` a function that builds it:
    a spec's own fields are checked where it is built)."""
    with pytest.raises(StudyError) as info:
        musclealloc.run(spec() if callable(spec) else spec)
    return info.value


# ---------------------------------------------------------------------------------------------
# mtu
# ---------------------------------------------------------------------------------------------
def test_mtu_spec_without_muscles_names_the_files_key(tmp_path: Path, capsys):
    exc = _python_error(MtuStudy(sweep="force_length", activations=(0.5,), lm_norm=(1.0,),
                                 vm_norm=(0.0,)))
    assert exc.key == "muscles.set"
    assert str(exc) == "[muscles] set: is missing: give set, file or parameters"
    path = _copy(tmp_path, FL, "nomuscles.toml",
                 lambda t: re.sub(r"(?ms)^\[muscles\].*?(?=^\[mtu\])", "", t))
    code, err = _run(capsys, "validate", str(path))
    assert code == 2
    assert f"{path}: [muscles] set: is missing: give set, file or parameters" in err


@pytest.mark.parametrize("a", [1.5, -0.5])
def test_mtu_activation_outside_0_1_is_refused_in_python_as_in_a_file(tmp_path: Path, capsys,
                                                                      a: float):
    message = f"[mtu] activations: must lie in [0, 1], got {a!r}"
    exc = _python_error(MtuStudy(sweep="force_length", activations=(a,), lm_norm=(1.0,),
                                 vm_norm=(0.0,), muscles=SOLEUS))
    assert (exc.key, str(exc)) == ("mtu.activations", message)
    path = _copy(tmp_path, FL, "act.toml", _set("activations", f"[{a}]"))
    code, err = _run(capsys, "validate", str(path))
    assert code == 2 and f"{path}: {message}" in err


def test_mtu_python_spec_gets_the_files_value_checks():
    """The other rules of ``[mtu]`` too: a fixed variable of one value, finite numbers."""
    exc = _python_error(MtuStudy(sweep="force_length", vm_norm=(0.0, 0.1), muscles=SOLEUS))
    assert str(exc) == ("[mtu] vm_norm: must be one number for a force_length sweep (the swept "
                        "variable is lm_norm)")
    exc = _python_error(lambda: MtuStudy(sweep="passive", lm_norm=(1.0, float("nan")),
                                         muscles=SOLEUS))
    assert exc.key == "mtu.lm_norm[1]"
    exc = _python_error(MtuStudy(sweep="passive", lm_norm=(0.0, 1.0), muscles=SOLEUS))
    assert str(exc) == "[mtu] lm_norm: values must be > 0"


def test_mtu_default_force_length_range_starts_above_each_muscles_fibre_thickness(
        tmp_path: Path, capsys):
    """Soleus (α_o = 25°, h/l_o = 0.4226) starts at 0.45, the others at 0.4; a notice says so."""
    path = _copy(tmp_path, FL, "fl.toml", _drop("lm_norm"))
    out = tmp_path / "out"
    code, err = _run(capsys, "run", str(path), "--out", str(out), "--quiet")
    assert code == 0, err
    curves = pd.read_csv(out / "fl" / "curves.csv")
    np.testing.assert_allclose(curves["lm_norm"].round(9).unique(), np.linspace(0.45, 1.6, 24),
                               atol=1e-9)
    summary = json.loads((out / "fl" / "summary.json").read_text(encoding="utf-8"))
    assert summary["curves"]["lm_norm"]["start"] == {"soleus_r": pytest.approx(0.45)}
    assert [n["kind"] for n in summary["notices"]] == ["default_range"]
    assert "soleus_r at 0.45 (h/l_o = 0.4226)" in summary["notices"][0]["message"]
    res = musclealloc.run(MtuStudy(sweep="force_length",
                                   muscles=MuscleSource(set="gait2392_ankle", side="r")))
    first = res.curves.groupby("muscle")["lm_norm"].min()
    assert first["soleus_r"] == pytest.approx(0.45)
    np.testing.assert_allclose(first.drop("soleus_r"), 0.4, rtol=1e-12)


def test_mtu_given_lm_norm_below_the_fibre_thickness_is_the_users_error(tmp_path: Path,
                                                                        capsys):
    message = ("[mtu] lm_norm: the given l/l_o = 0.4 is not longer than the fibre thickness of "
               "muscle 'soleus_r' (h/l_o = 0.4226); leave lm_norm out for the default range, "
               "which starts above it")
    exc = _python_error(MtuStudy(sweep="force_length", lm_norm=(0.4, 1.0), muscles=SOLEUS))
    assert (exc.key, str(exc)) == ("mtu.lm_norm", message)
    path = _copy(tmp_path, FL, "fl04.toml",
                 _set("lm_norm", "{ start = 0.4, stop = 1.6, num = 25 }"))
    code, err = _run(capsys, "validate", str(path))
    assert code == 2 and f"{path}: {message}" in err


# ---------------------------------------------------------------------------------------------
# lab_gait
# ---------------------------------------------------------------------------------------------
@pytest.mark.parametrize(("key", "value"), [("knee_moment", "generalized"),
                                            ("foot_markers", "model")])
def test_lab_gait_posed_model_choices_need_posed_kinematics(tmp_path: Path, capsys, key: str,
                                                            value: str):
    message = (f"[analysis] {key}: '{value}' needs kinematics_from = \"model_ik\" or "
               "\"ik_mot\"")

    def edit(text: str) -> str:  # the shipped file: model_ik, knee_moment = "generalized"
        text = _set("knee_moment", '"centre"')(_set("kinematics_from", '"markers"')(text))
        text = _drop(key)(text)
        return text.replace("[analysis]\n", f'[analysis]\n{key} = "{value}"\n', 1)

    path = _copy(tmp_path, LAB, "posed.toml", edit)
    code, err = _run(capsys, "validate", str(path))
    assert code == 2 and f"{path}: {message}" in err
    spec = load_scenario(_copy(tmp_path, LAB, "ok.toml")).spec
    exc = _python_error(dataclasses.replace(spec, kinematics="markers",
                                            **{"knee_moment": "centre", key: value}))
    assert (exc.key, str(exc)) == (f"analysis.{key}", message)


def test_lab_gait_missing_inputs_name_their_keys(tmp_path: Path, capsys):
    path = _copy(tmp_path, LAB, "nostatic.toml", _drop("static_markers"))
    code, err = _run(capsys, "validate", str(path))
    assert code == 2
    assert (f"{path}: [motion] static_markers: is missing: a lab_gait study needs "
            "static_markers, markers and grf (static_markers may be left out with "
            'kinematics_from = "ik_mot")') in err
    path = _copy(tmp_path, LAB, "noikmot.toml", _set("kinematics_from", '"ik_mot"'))
    code, err = _run(capsys, "validate", str(path))
    assert code == 2
    assert (f'{path}: [motion] ik_mot: is missing: kinematics_from = "ik_mot" needs the IK '
            ".mot") in err
    spec = load_scenario(_copy(tmp_path, LAB, "ok.toml")).spec
    exc = _python_error(dataclasses.replace(spec, kinematics="model_calibration", model_file=None,
                                            knee_moment="centre"))
    assert str(exc) == ('[motion] model: is missing: kinematics_from = "model_calibration" needs '
                        "the subject's scaled OpenSim model (.osim), or a generic one and "
                        "motion.scale_setup")


def test_lab_gait_ik_mot_scenario_runs_without_a_static_trial(tmp_path: Path, capsys):
    """The joint moments and segments do not use the static trial with ``ik_mot`` (the model's
    centres and segments): the same to the bit as with it; only the static-vs-walking checks
    and cluster-fit residuals are missing, and a notice says so. A file with ``ik_mot`` and no
    ``[scenario] kind`` is a lab_gait scenario."""
    def ik_mot(text: str) -> str:
        text = _set("kinematics_from", '"ik_mot"')(text)
        return text.replace("[motion]\n", f'[motion]\nik_mot = "{IK_MOT}"\n', 1)

    with_static = _copy(tmp_path, LAB, "with_static.toml",
                        lambda t: _set("name", '"with_static"')(ik_mot(t)))
    without = _copy(tmp_path, LAB, "without.toml", lambda t: _drop("kind")(
        _drop("static_markers")(_set("name", '"without"')(ik_mot(t)))))
    scn = load_scenario(without)
    assert scn.kind == "lab_gait" and scn.spec.static_markers_file is None
    out = tmp_path / "out"
    code, err = _run(capsys, "run", str(with_static), str(without), "--out", str(out), "--quiet")
    assert code == 0, err
    summary = json.loads((out / "without" / "summary.json").read_text(encoding="utf-8"))
    assert summary["status"] == "complete"
    assert [n["kind"] for n in summary["notices"]] == ["no_static_trial"]
    assert summary["lab_gait"]["fit_residual_median_m"] == {}
    ref = json.loads((out / "with_static" / "summary.json").read_text(encoding="utf-8"))
    for side in ("right", "left"):
        assert (summary["lab_gait"]["legs"][side]["segment_table"]
                == ref["lab_gait"]["legs"][side]["segment_table"])
        for name in (f"joint_moments_{side}.csv", f"joint_moments_{side}_mean_sd.csv"):
            pd.testing.assert_frame_equal(pd.read_csv(out / "without" / name),
                                          pd.read_csv(out / "with_static" / name))


def test_mtu_inline_parameters_as_an_array_of_tables(tmp_path: Path):
    """``[[muscles.parameters]]`` (two inline muscles) is taken, as docs/scenarios.md says ("table
    or array of tables"; it had been refused: "must be a table, got an array"); each muscle's
    passive force at l/l_o = 1.05 (no pennation for "b", pennation 0.3 rad for "a") is its F0
    times the same f_PE and cos α of its own geometry: the two muscles' f_PE agree and their
    forces scale as F0 cos α."""
    scn = tmp_path / "two.toml"
    scn.write_text("""[scenario]
kind = "mtu"
[[muscles.parameters]]
name = "a"
max_isometric_force_N = 1000.0
optimal_fiber_length_m = 0.1
tendon_slack_length_m = 0.2
pennation_at_optimal_rad = 0.3
[[muscles.parameters]]
name = "b"
max_isometric_force_N = 500.0
optimal_fiber_length_m = 0.1
tendon_slack_length_m = 0.2
pennation_at_optimal_rad = 0.0
[mtu]
sweep = "passive"
""")
    assert main(["run", str(scn), "--out", str(tmp_path / "out"), "--quiet",
                 "--set", "output.report=false"]) == 0
    c = pd.read_csv(tmp_path / "out" / "two" / "curves.csv")
    assert sorted(set(c["muscle"])) == ["a", "b"]
    a = c[(c["muscle"] == "a") & np.isclose(c["lm_norm"], 1.05)].iloc[0]
    b = c[(c["muscle"] == "b") & np.isclose(c["lm_norm"], 1.05)].iloc[0]
    assert a["f_PE"] == pytest.approx(b["f_PE"], rel=1e-9) and b["cos_alpha"] == 1.0
    h = 0.1 * np.sin(0.3)  # the fibre's constant thickness
    assert a["cos_alpha"] == pytest.approx(np.sqrt(1 - (h / 0.105) ** 2), rel=1e-9)
    assert a["force_N"] / b["force_N"] == pytest.approx(2.0 * a["cos_alpha"], rel=1e-9)  # (%.10g)
