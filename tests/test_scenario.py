"""Scenario and suite files: schema, defaults, one-line errors, suites and sweeps (no runs)."""

from __future__ import annotations

import re
import shutil
import tomllib
from pathlib import Path

import pytest

from musclealloc.app.scenario import (
    KINDS,
    LOAD_KEYS,
    SCHEMA,
    SUITE_SCHEMA,
    InvalidScenario,
    Scenario,
    apply_overrides,
    default_scenario_path,
    expand_paths,
    is_suite_file,
    load_scenario,
    load_suite,
    parse_override,
)
from musclealloc.exceptions import ScenarioError

ROOT = Path(__file__).resolve().parents[1]
SCENARIOS = ROOT / "scenarios"
PACKAGED = ROOT / "src" / "musclealloc" / "data" / "scenarios" / "winter_gait.toml"


def shipped_files() -> list[Path]:
    """Every scenario or suite file under scenarios/ (models/ holds data files)."""
    return sorted(p for p in SCENARIOS.rglob("*.toml") if "models" not in p.parts)


def write(tmp_path: Path, text: str, name: str = "s.toml") -> Path:
    p = tmp_path / name
    p.write_text(text, encoding="utf-8")
    return p


def error_of(path: Path, **kw) -> str:
    with pytest.raises(ScenarioError) as info:
        load_scenario(path, **kw)
    msg = str(info.value)
    assert "\n" not in msg, msg
    assert msg.startswith(str(path)), msg
    return msg


# --------------------------------------------------------------------------------------------
# shipped files
# --------------------------------------------------------------------------------------------
def test_packaged_default_is_identical_to_the_repository_copy():
    assert PACKAGED.read_bytes() == (SCENARIOS / "winter_gait.toml").read_bytes()


def test_default_scenario_path(tmp_path: Path):
    assert default_scenario_path(ROOT) == SCENARIOS / "winter_gait.toml"
    packaged = default_scenario_path(tmp_path)
    assert packaged.name == "winter_gait.toml" and packaged.is_file()
    assert packaged.read_bytes() == PACKAGED.read_bytes()


@pytest.mark.parametrize("path", shipped_files(), ids=lambda p: str(p.relative_to(SCENARIOS)))
def test_every_shipped_file_is_valid(path: Path):
    if is_suite_file(path):
        suite = load_suite(path)
        assert suite.scenarios
        assert not [e for e in suite.entries if isinstance(e, InvalidScenario)]
    else:
        scn = load_scenario(path)
        assert scn.name == path.stem
        assert scn.kind in KINDS


def test_default_scenario_resolved():
    scn = load_scenario(SCENARIOS / "winter_gait.toml")
    assert scn.kind == "gait" and scn.name == "winter_gait"
    assert scn.get("allocation.runs") == [{"criterion": "cubic", "solver": "NATIVE"},
                                          {"criterion": "minmax", "solver": "NATIVE"}]
    assert scn.get("muscles.set") == "gait2392_ankle"
    assert scn.get("allocation.balanced") == ["ankle"]
    assert scn.get("allocation.reserves") is None
    assert scn.get("analysis.cutoff_hz") == 6.0
    assert scn.get("subject.mass_kg") is None  # the trial's
    assert scn.files == {}


def test_defaults_are_filled(tmp_path: Path):
    scn = load_scenario(write(tmp_path, "[scenario]\nkind = 'gait'\n", "bare.toml"))
    assert scn.name == "bare"
    al = scn.settings["allocation"]
    assert al["criteria"] == ["cubic", "minmax"]
    assert al["epsilon"] == 1e-4 and al["normalization"] == "F0" and al["p"] == 3.0
    assert [r["solver"] for r in al["runs"]] == ["NATIVE", "NATIVE"]
    assert scn.get("motion.trial") == "winter2009"
    assert scn.get("output.float_format") == "%.10g"
    # a criterion given as one string, and one solver for every criterion
    scn = load_scenario(write(tmp_path, "[allocation]\ncriteria = 'minmax'\nsolver = 'clarabel'\n"))
    assert scn.get("allocation.runs") == [{"criterion": "minmax", "solver": "CLARABEL"}]


def test_a_fixed_value_in_another_case_is_that_value(tmp_path: Path):
    """``sex = "Female"`` is the anthropometry's ``female`` (the Python API takes either case;
    the scenario had refused it), and ``age_group = "ELDERLY"`` is ``elderly``; a value that is
    none of them in any case is still refused."""
    scn = load_scenario(write(tmp_path, "[scenario]\nkind = 'gait'\n[subject]\nsex = 'Female'\n"
                                        "age_group = 'ELDERLY'\nheight_m = 1.6\n[analysis]\n"
                                        "anthropometry = 'deleva'\n", "f.toml"))
    assert scn.get("subject.sex") == "female" and scn.get("subject.age_group") == "elderly"
    with pytest.raises(ScenarioError, match="unknown value 'woman'"):
        load_scenario(write(tmp_path, "[scenario]\nkind = 'gait'\n[subject]\nsex = 'woman'\n",
                            "w.toml"))


def test_an_unknown_key_lists_the_keys_of_its_kind(tmp_path: Path):
    """A gait file's ``[motion] trail``: the allowed keys are gait's (``trial``, ``markers``,
    ...), not lab_gait's too (``static_markers``, ``marker_set``, ``model`` had been listed)."""
    with pytest.raises(ScenarioError) as err:
        load_scenario(write(tmp_path, "[scenario]\nkind = 'gait'\n[motion]\ntrail = 'x'\n",
                            "t.toml"))
    msg = str(err.value)
    assert "unknown key 'trail' (allowed: trial, markers," in msg and "did you mean 'trial'" in msg
    for key in ("static_markers", "marker_set", "ik_mot", "ik_setup"):
        assert key not in msg, key


def test_child_age_and_elderly_source_pick_the_mass_table(tmp_path: Path):
    """``[subject] child_age = 6`` builds the model from Jensen's (1989) 6-year table (the
    forearm 0.285 kg of a 22 kg child, against 0.373 kg from the 12-year table every child had
    been given), and the summary states the table; ``child_age`` for an adult and
    ``elderly_source`` for a child are refused."""
    from fccf.bodies.anthropometry import segment_table
    from musclealloc.studies import run

    text = ("[scenario]\nkind = 'model'\n[model]\nsegments = ['forearm_r']\n[subject]\n"
            "age_group = 'child'\nchild_age = 6\nheight_m = 1.2\nmass_kg = 22.0\n"
            "[analysis]\nallocation = false\nmoment_arms = false\n")
    res = run(load_scenario(write(tmp_path, text, "c.toml")).spec)
    ref = segment_table(sex="male", age_group="child", height=1.2, mass=22.0, child_age=6)
    masses = {b.name: b.mass for b in res.model.bodies}
    assert masses["forearm_r"] == pytest.approx(ref.loc["forearm", "mass_kg"], rel=1e-12)
    assert res.summary["anthropometry"]["mass_table"] == "child, 6 years (Jensen 1989)"
    msg = error_of(write(tmp_path, "[scenario]\nkind = 'gait'\n[subject]\nchild_age = 6\n"))
    assert "[subject] child_age: applies only with age_group = 'child'" in msg
    msg = error_of(write(tmp_path, text.replace("child_age = 6", "elderly_source = 'jensen1994'")))
    assert "[subject] elderly_source: applies only with age_group = 'elderly'" in msg


def test_model_scenario_frames_and_loads():
    scn = load_scenario(SCENARIOS / "muscle_model" / "single_flexor.toml")
    assert scn.kind == "model"
    assert scn.get("motion.static") is True
    assert scn.get("motion.n_frames") == 9
    assert scn.get("motion.time_s") == [float(k) for k in range(9)]
    (load,) = scn.settings["loads"]
    assert load["type"] == "point_force" and len(load["force_N"]) == 9
    assert set(scn.files) == {"model.file", "muscles.file"}
    via = load_scenario(SCENARIOS / "muscle_model" / "via_point.toml")
    assert via.get("motion.static") is False
    assert via.get("motion.n_frames") == 86
    assert len(via.get("motion.drivers.elbow")) == 86


def test_mtu_defaults(tmp_path: Path):
    p = write(tmp_path, "[mtu]\nsweep = 'passive'\n[muscles]\nset = 'gait2392_ankle'\n")
    scn = load_scenario(p)
    assert scn.kind == "mtu"
    assert scn.get("mtu.activations") == [0.0]
    assert scn.get("mtu.lm_norm")[0] == 1.0 and scn.get("mtu.lm_norm")[-1] == pytest.approx(1.6)
    assert scn.get("muscles.side") == "r"


def test_an_inline_muscle_number_is_named_by_its_key(tmp_path: Path):
    """A pennation of 25 (degrees) in ``[muscles] parameters``: the error named the dataclass
    field ``pennation_at_optimal``; it now names the file's key."""
    p = write(tmp_path, "[scenario]\nkind = 'mtu'\n[mtu]\nsweep = 'passive'\n[muscles]\n"
                        "parameters = { name = 'x', max_isometric_force_N = 1000.0, "
                        "optimal_fiber_length_m = 0.1, tendon_slack_length_m = 0.2, "
                        "pennation_at_optimal_rad = 25.0 }\n")
    msg = error_of(p)
    assert "[muscles] parameters[0].pennation_at_optimal_rad: muscle 'x': " \
           "'pennation_at_optimal_rad' must be" in msg


# --------------------------------------------------------------------------------------------
# one-line errors naming the file and the key
# --------------------------------------------------------------------------------------------
@pytest.mark.parametrize(
    ("text", "key", "fragment"),
    [
        ("[allocation]\nsolvr = 'SCS'\n", "[allocation] solvr", "did you mean 'solver'"),
        ("[alocation]\ncriteria = ['cubic']\n", "[alocation]", "unknown section"),
        ("[allocation]\ncriteria = ['cubbic']\n", "[allocation] criteria",
         "allowed: cubic, quadratic, polynomial, minmax"),
        ("[allocation]\nsolver = 'FOO'\n", "[allocation] solver", "unknown solver 'FOO'"),
        ("[allocation]\ncriteria = ['cubic']\nsolvers = { cubic = 'HIGHS' }\n",
         "[allocation] solvers.cubic", "cannot take criterion 'cubic'"),
        ("[allocation]\nsolvers = { quadratic = 'SCS' }\n", "[allocation] solvers.quadratic",
         "not in allocation.criteria"),
        ("[allocation]\nepsilon = 'small'\n", "[allocation] epsilon", "must be a number"),
        ("[allocation]\nepsilon = -1.0\n", "[allocation] epsilon", "must be >= 0"),
        ("[allocation]\ncriteria = 3\n", "[allocation] criteria", "array of strings"),
        ("[allocation]\nreserves = 'yes'\n", "[allocation] reserves", "must be a number"),
        ("[allocation]\nbalanced = ['elbow']\n", "[allocation] balanced", "unknown joint"),
        ("[allocation]\nsolver_settings = { GUROBI = {} }\n",
         "[allocation] solver_settings.GUROBI", "unknown solver"),
        ("[analysis]\nmoment_arms = true\n", "[analysis] moment_arms",
         "does not apply to 'gait'"),
        ("[analysis]\nframes = 'some'\n", "[analysis] frames", "allowed: stride, all"),
        ("[motion]\nmarkers = 'missing.trc'\n", "[motion] markers", "file not found"),
        ("[muscles]\nfile = 'missing.toml'\n", "[muscles] file", "file not found"),
        ("[muscles]\nset = 'nope'\n", "[muscles] set", "unknown muscle set"),
        ("[output]\nfloat_format = 'x'\n", "[output] float_format", "printf"),
        ("[scenario]\nkind = 'walk'\n", "[scenario] kind", "allowed: gait, model, mtu"),
        ("[scenario]\nname = 'a b'\n", "[scenario] name", "not a valid folder name"),
        ("[model]\nfile = 'missing.toml'\n", "[model] file", "file not found"),
        ("[mtu]\nsweep = 'force_length'\nactivations = [2.0]\n[muscles]\nset = 'gait2392_ankle'\n",
         "[mtu] activations", "[0, 1]"),
        ("[mtu]\nsweep = 'force_length'\nlm_norm = { start = 1.0, stop = 2.0 }\n"
         "[muscles]\nset = 'gait2392_ankle'\n", "[mtu] lm_norm", "start, stop and num"),
        ("[mtu]\nsweep = 'force_velocity'\nlm_norm = [1.0, 1.1]\n"
         "[muscles]\nset = 'gait2392_ankle'\n", "[mtu] lm_norm", "must be one number"),
    ],
)
def test_bad_scenarios_give_one_line(tmp_path: Path, text: str, key: str, fragment: str):
    msg = error_of(write(tmp_path, text))
    assert f": {key}: " in msg or f": {key}" in msg, msg
    assert fragment in msg, msg


def test_model_errors(tmp_path: Path):
    model = SCENARIOS / "models" / "forearm.toml"
    muscles = SCENARIOS / "models" / "elbow_muscles.toml"
    base = f"[model]\nfile = '{model}'\n[muscles]\nfile = '{muscles}'\n"
    msg = error_of(write(tmp_path, base + "[allocation]\ncriteria = ['cubic']\n"))
    assert "[allocation] balanced: is required" in msg
    msg = error_of(write(tmp_path, base + "[motion]\ndrivers = { elbow = [1.0, 2.0] }\n"
                                          "[[loads]]\ntype = 'moment'\nbody = 'forearm'\n"
                                          "moment_Nm = [1.0, 2.0, 3.0]\n"
                                          "[allocation]\nbalanced = ['elbow']\n"))
    assert "different lengths" in msg
    msg = error_of(write(tmp_path, base + "[[loads]]\ntype = 'point_force'\nbody = 'forearm'\n"
                                          "moment_Nm = 1.0\n[allocation]\nbalanced = ['elbow']\n"))
    assert "[loads[0]] point: is missing" in msg
    msg = error_of(write(tmp_path, base + "[motion]\nstatic = false\n"
                                          "[allocation]\nbalanced = ['elbow']\n"))
    assert "[motion] time_s: is required" in msg
    msg = error_of(write(tmp_path, base + "[subject]\nsex = 'female'\n"
                                          "[allocation]\nbalanced = ['elbow']\n"))
    assert "[subject] sex: applies only with model.segments" in msg
    msg = error_of(write(tmp_path, "[model]\nsegments = ['forearm_r']\n"))
    assert "[subject] mass_kg: is required" in msg
    # the height too (its 1.70 m default had built every segment of a subject without one)
    msg = error_of(write(tmp_path, "[model]\nsegments = ['forearm_r']\n[subject]\nmass_kg = 60\n"))
    assert "[subject] height_m: is required to build a model from the subject" in msg


def test_gait_user_trial_needs_both_files(tmp_path: Path):
    trc = write(tmp_path, "dummy", "walk.trc")
    msg = error_of(write(tmp_path, f"[motion]\nmarkers = '{trc.name}'\n"))
    assert "[motion] grf: is missing" in msg
    msg = error_of(write(tmp_path, "[motion]\nplate = 1\n"))
    assert "[motion] plate: applies to a user trial" in msg


def test_invalid_toml_and_missing_file(tmp_path: Path):
    msg = error_of(write(tmp_path, "[allocation\ncriteria = 1\n"))
    assert "invalid TOML" in msg
    with pytest.raises(ScenarioError, match="file not found"):
        load_scenario(tmp_path / "nope.toml")
    suite = write(tmp_path, "[suite]\nglob = '*.x'\n", "suite.toml")
    msg = error_of(suite)
    assert "it is a suite file" in msg


# --------------------------------------------------------------------------------------------
# overrides and hashes
# --------------------------------------------------------------------------------------------
def test_parse_and_apply_overrides():
    assert parse_override("allocation.epsilon=1e-3") == ("allocation.epsilon", 1e-3)
    assert parse_override("allocation.solver=SCS") == ("allocation.solver", "SCS")
    assert parse_override("allocation.criteria=['cubic']") == ("allocation.criteria", ["cubic"])
    assert parse_override("output.report=false") == ("output.report", False)
    with pytest.raises(ScenarioError):
        parse_override("epsilon=1")
    doc = apply_overrides({"a": {"b": 1}}, {"a.c.d": 2, "e.f": 3})
    assert doc == {"a": {"b": 1, "c": {"d": 2}}, "e": {"f": 3}}


def test_settings_hash_follows_settings_and_data_files(tmp_path: Path):
    src = SCENARIOS / "muscle_model"
    for name in ("synergists.toml",):
        shutil.copy(src / name, tmp_path / name)
    models = tmp_path.parent / "models"
    shutil.copytree(SCENARIOS / "models", models, dirs_exist_ok=True)
    p = tmp_path / "synergists.toml"
    h1 = load_scenario(p).settings_hash
    assert load_scenario(p).settings_hash == h1
    assert load_scenario(p, overrides={"allocation.epsilon": 1e-3}).settings_hash != h1
    mf = models / "elbow_muscles.toml"
    mf.write_text(mf.read_text() + "\n# a comment changes the content\n")
    assert load_scenario(p).settings_hash != h1


# --------------------------------------------------------------------------------------------
# suites
# --------------------------------------------------------------------------------------------
def test_muscle_model_suite_globs_the_folder():
    suite = load_suite(SCENARIOS / "muscle_model" / "suite.toml")
    names = sorted(s.name for s in suite.scenarios)
    files = sorted(p.stem for p in (SCENARIOS / "muscle_model").glob("*.toml")
                   if p.name != "suite.toml")
    assert names == files


def test_sweeps_expand_to_named_scenarios():
    suite = load_suite(SCENARIOS / "sweeps" / "winter_cutoff.toml")
    assert [s.name for s in suite.scenarios] == [
        "winter_gait__cutoff_hz-4", "winter_gait__cutoff_hz-6", "winter_gait__cutoff_hz-8"]
    assert [s.get("analysis.cutoff_hz") for s in suite.scenarios] == [4.0, 6.0, 8.0]
    assert all(s.get("analysis.allocation") is False for s in suite.scenarios)
    solvers = load_suite(SCENARIOS / "sweeps" / "synergist_solvers.toml")
    runs = {(s.get("allocation.runs")[0]["criterion"], s.get("allocation.runs")[0]["solver"])
            for s in solvers.scenarios}
    assert ("cubic", "CLARABEL") in runs and ("minmax", "HIGHS") in runs
    skipped = dict(solvers.skipped)
    assert "synergists__criteria-cubic__solver-HIGHS" in skipped
    assert "cannot take criterion 'cubic'" in skipped["synergists__criteria-cubic__solver-HIGHS"]


def test_suite_with_an_invalid_entry_keeps_the_others(tmp_path: Path):
    good = write(tmp_path, "[allocation]\ncriteria = ['minmax']\n", "good.toml")
    write(tmp_path, "[allocation]\ncriteria = ['nope']\n", "bad.toml")
    suite = write(tmp_path, "[suite]\nglob = '*.toml'\n[overrides]\n'output.report' = false\n",
                  "suite.toml")
    s = load_suite(suite)
    by_name = {e.name: e for e in s.entries}
    assert set(by_name) == {"good", "bad"}
    assert isinstance(by_name["good"], Scenario)
    assert by_name["good"].get("output.report") is False
    assert isinstance(by_name["bad"], InvalidScenario)
    assert "bad.toml: [allocation] criteria" in by_name["bad"].message
    assert load_scenario(good).get("output.report") is True


def test_suite_errors(tmp_path: Path):
    with pytest.raises(ScenarioError, match=r"\[suite\] glob: pattern '\*.x' matches no file"):
        load_suite(write(tmp_path, "[suite]\nglob = '*.x'\n", "a.toml"))
    with pytest.raises(ScenarioError, match=r"\[suite\] bse: unknown key"):
        load_suite(write(tmp_path, "[suite]\nbse = 'x.toml'\n", "b.toml"))
    base = write(tmp_path, "[allocation]\ncriteria = ['minmax']\n", "base.toml")
    zipped = ("[suite]\nbase = 'base.toml'\n[sweep]\nmode = 'zip'\n[sweep.parameters]\n"
              "'allocation.epsilon' = [1e-4, 1e-3]\n'analysis.cutoff_hz' = [4.0]\n")
    with pytest.raises(ScenarioError, match="equal length"):
        load_suite(write(tmp_path, zipped, "c.toml"))
    no_base = "[suite]\n[sweep]\n[sweep.parameters]\n'allocation.epsilon' = [1e-4]\n"
    with pytest.raises(ScenarioError, match=r"\[suite\] base: is missing"):
        load_suite(write(tmp_path, no_base, "d.toml"))
    assert base.is_file()


def test_a_suite_reports_every_error_it_can(tmp_path: Path):
    """A suite file had reported its first problem only: every key of it at fault is reported,
    one line each, then one line per invalid scenario it lists (checked with its valid
    [overrides]); a file missing from ``scenarios`` leaves the others members."""
    write(tmp_path, "[allocation]\ncriteria = ['minmax']\n", "good.toml")
    write(tmp_path, "[allocation]\nsolvr = 'SCS'\nepsilon = -1.0\n", "bad.toml")
    suite = write(tmp_path, "[suite]\nscenarios = ['good.toml', 'missing.toml', 'bad.toml']\n"
                            "descr = 'x'\n[overrides]\nnosection = 1\n"
                            "'output.float_format' = 'x'\n[run]\njobs = 0\n[extra]\n",
                  "suite.toml")
    with pytest.raises(ScenarioError) as info:
        load_suite(suite)
    given = "(the value 'x' is given by --set or a suite's [overrides], not by the file)"
    assert str(info.value).splitlines() == [
        f"{suite}: [extra]: unknown section 'extra' (allowed: suite, overrides, sweep, run)",
        f"{suite}: [suite] descr: unknown key 'descr' (allowed: name, description, scenarios, "
        "glob, base); did you mean 'description'?",
        f"{suite}: [suite] scenarios[1]: file not found: {tmp_path / 'missing.toml'}",
        f"{suite}: [overrides] nosection: must be a dotted key 'section.key' of a scenario "
        "(sections: scenario, subject, model, motion, osim, analysis, muscles, allocation, mtu, "
        "checks, output)",
        f"{suite}: [run] jobs: must be >= 1, got 0",
        f"{tmp_path / 'good.toml'}: [output] float_format: 'x' is not a printf number format "
        f"(e.g. '%.10g') {given}",
        f"{tmp_path / 'bad.toml'}: [allocation] solvr: unknown key 'solvr' (allowed: criteria, "
        "solver, solvers, solver_settings, balanced, epsilon, normalization, p, reserves, "
        "reserve_penalty, method, batch, polish, tie_break); did you mean 'solver'?",
    ]
    # each swept key at fault, and an invalid base with every other problem
    sweep = write(tmp_path, "[suite]\nbase = 'nobase.toml'\n[sweep]\nmode = 'zipp'\n"
                            "[sweep.parameters]\n'allocation.epsilon' = []\n", "sweep.toml")
    with pytest.raises(ScenarioError) as info:
        load_suite(sweep)
    assert str(info.value).splitlines() == [
        f"{sweep}: [suite] base: file not found: {tmp_path / 'nobase.toml'}",
        f"{sweep}: [sweep] mode: unknown value 'zipp' (allowed: product, zip); did you mean "
        "'zip'?",
    ]
    points = write(tmp_path, "[suite]\nbase = 'good.toml'\n[sweep.parameters]\n"
                             "'allocation.epsilon' = []\nnodot = [1]\n", "points.toml")
    with pytest.raises(ScenarioError) as info:
        load_suite(points)
    assert str(info.value).splitlines() == [
        f"{points}: [sweep] parameters.allocation.epsilon: must be a non-empty array of values",
        f"{points}: [sweep] parameters.nodot: must be a dotted key 'section.key'",
    ]
    # several paths: each one's errors (a run starts none of them)
    with pytest.raises(ScenarioError) as info:
        expand_paths([sweep, tmp_path / "nope.toml", points])
    assert len(str(info.value).splitlines()) == 5
    assert f"{tmp_path / 'nope.toml'}: no such scenario file or folder" in str(info.value)


def test_a_suite_overriding_a_key_it_sweeps_is_an_error(tmp_path: Path, capsys):
    """``[overrides] "allocation.epsilon"`` with ``allocation.epsilon`` swept had been dropped
    without a word (the sweep's values replace it): an error naming the key and the suite file,
    as ``--set`` of a swept key is; a sub-key of it too; an override of another key is not."""
    from musclealloc.app.cli import main

    write(tmp_path, "[allocation]\ncriteria = ['minmax']\n", "base.toml")
    suite = write(tmp_path, "[suite]\nbase = 'base.toml'\n[overrides]\n"
                            "'allocation.epsilon' = 1e-3\n'output.report' = false\n"
                            "[sweep.parameters]\n'allocation.epsilon' = [1e-4, 1e-2]\n",
                  "suite.toml")
    line = (f"{suite}: [sweep] parameters.allocation.epsilon: is also set by this suite's "
            "[overrides] (allocation.epsilon = 0.001), which the sweep's values would replace: "
            "drop one of the two")
    with pytest.raises(ScenarioError) as info:
        load_suite(suite)
    assert str(info.value) == line
    out = tmp_path / "out"
    assert main(["run", str(suite), "--out", str(out)]) == 2
    assert capsys.readouterr().err.splitlines() == [f"musclealloc: error: {line}"]
    assert not out.exists()
    nested = write(tmp_path, "[suite]\nbase = 'base.toml'\n[overrides]\n"
                             "'allocation.solver_settings.SCS.eps_abs' = 1e-9\n"
                             "[sweep.parameters]\n'allocation.solver_settings.SCS' = "
                             "[{ max_iters = 10 }]\n", "nested.toml")
    with pytest.raises(ScenarioError, match=r"\[sweep\] parameters\.allocation\.solver_settings"
                                            r"\.SCS: is also set by this suite's \[overrides\] "
                                            r"\(allocation\.solver_settings\.SCS\.eps_abs"):
        load_suite(nested)
    other = write(tmp_path, suite.read_text().replace("'allocation.epsilon' = 1e-3\n", ""),
                  "other.toml")
    assert [s.get("output.report") for s in load_suite(other).scenarios] == [False, False]


def test_paths_of_a_suite_are_relative_to_the_suite_file(tmp_path: Path):
    """A file path in a suite's ``[sweep.parameters]`` or ``[overrides]`` is relative to the
    suite file (it had been resolved against the base scenario's folder); the scenario's own
    paths stay relative to the scenario. Suite and base in different folders, a muscle file of
    the same name in both: the suite's is used."""
    models = SCENARIOS / "models"
    base_dir, suite_dir = tmp_path / "base", tmp_path / "suites"
    base_dir.mkdir()
    suite_dir.mkdir()
    for folder in (base_dir, suite_dir):
        shutil.copy(models / "elbow_muscles.toml", folder / "mine.toml")
    shutil.copy(models / "forearm.toml", suite_dir / "arm.toml")
    base = write(base_dir, f"[model]\nfile = '{models / 'forearm.toml'}'\n[motion]\n"
                           "drivers = { elbow = 1.5 }\n[muscles]\nfile = 'mine.toml'\n"
                           "select = ['flexor']\nbodies = { upper_arm = 'upper_arm', "
                           "forearm = 'forearm' }\n[allocation]\ncriteria = ['minmax']\n"
                           "balanced = ['elbow']\n", "base.toml")
    assert load_scenario(base).get("muscles.file") == str(base_dir / "mine.toml")
    suite = write(suite_dir, "[suite]\nbase = '../base/base.toml'\n[overrides]\n"
                             "'model.file' = 'arm.toml'\n[sweep.parameters]\n"
                             "'muscles.file' = ['mine.toml']\n", "sweep.toml")
    (point,) = load_suite(suite).entries
    assert isinstance(point, Scenario), point
    assert point.name == "base__file-mine.toml"
    assert point.get("muscles.file") == str(suite_dir / "mine.toml")
    assert point.get("model.file") == str(suite_dir / "arm.toml")
    assert point.files["muscles.file"] == suite_dir / "mine.toml"
    # [overrides] of the scenarios a suite lists: relative to the suite too
    listed = write(suite_dir, "[suite]\nscenarios = ['../base/base.toml']\n[overrides]\n"
                              "'muscles.file' = 'mine.toml'\n", "listed.toml")
    (scn,) = load_suite(listed).entries
    assert scn.get("muscles.file") == str(suite_dir / "mine.toml")
    # a swept file missing next to the suite is named there (not next to the base)
    (suite_dir / "mine.toml").unlink()
    (bad,) = load_suite(suite).entries
    assert isinstance(bad, InvalidScenario)
    assert bad.message == (f"{base}: [muscles] file: file not found: {suite_dir / 'mine.toml'} "
                           "(sweep point base__file-mine.toml)")


def test_set_wins_over_every_suite_override(tmp_path: Path):
    """Precedence, last wins: the scenario file, the suite's own ``[overrides]``, those of a
    suite that includes it, then ``--set``; a ``--set`` of a sub-key is merged into a table an
    override set (and a whole table from ``--set`` replaces one set key by key)."""
    write(tmp_path, "[allocation]\ncriteria = ['minmax']\nepsilon = 1e-2\n", "scn.toml")
    inner = write(tmp_path, "[suite]\nscenarios = ['scn.toml']\n[overrides]\n"
                            "'allocation.epsilon' = 1e-3\n'output.report' = false\n"
                            "'allocation.solver_settings' = { SCS = { eps_abs = 1e-9 } }\n",
                  "inner.toml")
    outer = write(tmp_path, "[suite]\nscenarios = ['inner.toml']\n[overrides]\n"
                            "'allocation.epsilon' = 2e-3\n", "outer.toml")

    def settings(path: Path, *sets: str) -> tuple:
        (scn,) = expand_paths([path], overrides=dict(parse_override(t) for t in sets))
        return (scn.get("allocation.epsilon"), scn.get("output.report"),
                scn.get("allocation.solver_settings"))

    scs = {"SCS": {"eps_abs": 1e-9}}
    assert settings(tmp_path / "scn.toml") == (1e-2, True, None)
    assert settings(inner) == (1e-3, False, scs)
    assert settings(outer) == (2e-3, False, scs)
    assert settings(inner, "allocation.epsilon=5e-4") == (5e-4, False, scs)
    assert settings(outer, "allocation.epsilon=5e-4") == (5e-4, False, scs)
    assert settings(inner, "allocation.solver_settings.SCS.max_iters=10") == (
        1e-3, False, {"SCS": {"eps_abs": 1e-9, "max_iters": 10}})
    assert settings(inner, "allocation.solver_settings={OSQP={eps_abs=1e-6}}") == (
        1e-3, False, {"OSQP": {"eps_abs": 1e-6}})


def test_expand_paths_folders_and_duplicates(tmp_path: Path):
    write(tmp_path, "[allocation]\ncriteria = ['minmax']\n", "one.toml")
    write(tmp_path, "[scenario]\nname = 'one'\n[allocation]\ncriteria = ['cubic']\n", "two.toml")
    entries = expand_paths([tmp_path])
    assert [e.name for e in entries] == ["one", "one"]
    assert isinstance(entries[0], Scenario)
    assert isinstance(entries[1], InvalidScenario)
    assert "duplicate scenario name 'one'" in entries[1].message
    with pytest.raises(ScenarioError, match="no such scenario file or folder"):
        expand_paths([tmp_path / "nope"])
    # the same file twice is one scenario
    assert len(expand_paths([tmp_path / "one.toml", tmp_path / "one.toml"])) == 1
    # --set reaches the scenarios of suites too
    entries = expand_paths([SCENARIOS / "sweeps" / "winter_cutoff.toml"],
                           overrides={"allocation.epsilon": 1e-3})
    assert {e.get("allocation.epsilon") for e in entries} == {1e-3}


# --------------------------------------------------------------------------------------------
# the reference documentation
# --------------------------------------------------------------------------------------------
def test_every_key_is_documented():
    """docs/scenarios.md names every key of the schema, with its section."""
    doc = (ROOT / "docs" / "scenarios.md").read_text(encoding="utf-8")
    for section, keys in SCHEMA.items():
        assert f"## `[{section}]`" in doc, section
        for key in keys:
            assert re.search(rf"\| `{re.escape(key)}` \|", doc), f"{section}.{key}"
    for key in LOAD_KEYS:
        assert f"| `{key}` |" in doc, key
    for section, keys in SUITE_SCHEMA.items():
        for key in keys:
            assert f"`{section}.{key}" in doc, f"{section}.{key}"


def test_docs_examples_parse():
    doc = (ROOT / "docs" / "scenarios.md").read_text(encoding="utf-8")
    (block,) = re.findall(r"```toml\n(.*?)```", doc, flags=re.S)
    parsed = tomllib.loads(block)
    assert set(parsed) <= set(SUITE_SCHEMA)


def test_get_refuses_a_mistyped_key():
    """Scenario.get of a key that is no key of the schema raises (with a suggestion) instead
    of returning None; a key of another kind gives the default."""
    scn = load_scenario(SCENARIOS / "winter_gait.toml")
    assert scn.get("allocation.epsilon") == 1e-4
    assert scn.get("mtu.sweep", "none") == "none"  # a key, not of this kind
    with pytest.raises(KeyError, match="did you mean 'epsilon'"):
        scn.get("allocation.epsilom")
    with pytest.raises(KeyError, match="did you mean 'analysis'"):
        scn.get("analysys.cutoff_hz")


def test_doc_key_tables_are_generated_from_the_specs():
    """Every key table of docs/scenarios.md is what the spec fields generate
    (``python tools/scenario_docs.py`` rewrites them)."""
    from musclealloc.app.scenario import doc_tables

    doc = (ROOT / "docs" / "scenarios.md").read_text(encoding="utf-8")
    blocks = dict(re.findall(r"<!-- keys: ([a-z_]+) [^\n]*-->\n(.*?)<!-- /keys -->", doc,
                             flags=re.S))
    assert blocks == doc_tables()


# --------------------------------------------------------------------------------------------
# a new kind of study: one spec (with its rules) and one run, no change to the shared modules
# --------------------------------------------------------------------------------------------
_NEW_KIND = """
import dataclasses, json, sys
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, ClassVar

import numpy as np

from musclealloc.allocation.problem import AllocationProblem
from musclealloc.studies.allocation import AllocationOutputs, AllocationSpec, allocate_problem
from musclealloc.studies.base import (OrFalse, StudyError, StudyResult, register_study,
                                      section, Subject, toml_key)

@dataclass(frozen=True)
class TreadmillStudy:
    speed_m_per_s: float = field(default=1.2, metadata=toml_key(
        "treadmill.speed_m_per_s", "belt speed (m/s)", positive=True))
    speeds_m_per_s: tuple[float, ...] | None = field(default=None, metadata=toml_key(
        "treadmill.speeds_m_per_s", "belt speeds (m/s), default [speed_m_per_s]"))
    cutoff_hz: OrFalse[float] = field(default=6.0, metadata=toml_key(
        "treadmill.cutoff_hz", "low-pass cut-off (Hz); false: none", positive=True))
    subject: Subject = field(default_factory=Subject, metadata=section("subject"))
    allocation: AllocationSpec = field(default_factory=AllocationSpec,
                                       metadata=section("allocation"))

    @classmethod
    def check_file(cls, f):
        tm = f["treadmill"]
        if tm["speeds_m_per_s"] is None:
            tm["speeds_m_per_s"] = [tm["speed_m_per_s"]]
        if max(tm["speeds_m_per_s"]) > 5.0:
            raise StudyError("treadmill.speeds_m_per_s", "must be walking speeds (<= 5 m/s)")

@dataclass
class TreadmillResult(StudyResult):
    provides: ClassVar[tuple[str, ...]] = ("peak_vertical_grf_bw",)
    outputs: Any = None

    def tables(self, *, lambdas=False):
        return self.outputs.tables(lambdas=lambdas)

@register_study("treadmill", TreadmillStudy)
def run_treadmill(spec, *, progress=None) -> TreadmillResult:
    # one knee, two equal flexors (moment arm 0.05 m, F0 = 1000 N, f_ce = F0, no passive
    # force) holding 20 N·m per m/s of belt speed: lambda - 50 (a1 + a2) = -20 v
    v = np.asarray(spec.speeds_m_per_s, float)
    n = v.size
    problem = AllocationProblem(
        phi_q=np.ones((n, 1, 1)), chi=np.full((n, 2, 1), 0.05 * 1000.0),
        b=(-20.0 * v)[:, None], f_ce=np.full((n, 2), 1000.0), f_pe=np.zeros((n, 2)),
        f0=np.full(2, 1000.0), balanced=[0], muscle_names=["flexor_a", "flexor_b"],
        multiplier_names=["knee"])
    results, notes = allocate_problem(problem, spec.allocation, progress)
    outputs = AllocationOutputs(results, notes, v, np.full(n, np.nan))
    return TreadmillResult(kind="treadmill", n_frames=n, allocations=results, outputs=outputs,
                           summary={"allocations": outputs.summaries(spec.allocation, problem.f0),
                                    "treadmill": {"speeds": v.tolist()},
                                    "peak_vertical_grf_bw": float(1.0 + 0.1 * v.max())})

from musclealloc.app import scenario as S
from musclealloc.app.runner import run_scenario
from musclealloc.exceptions import ScenarioError

def parse(doc):
    try:
        return S.scenario_from_dict(doc, name="t")
    except ScenarioError as exc:
        return str(exc)

ok = parse({"treadmill": {"speeds_m_per_s": {"start": 1.0, "stop": 2.0, "num": 3},
                          "cutoff_hz": False}, "subject": {"mass_kg": 70.0},
            "allocation": {"criteria": "cubic", "epsilon": 1e-6}})
walk = parse({"treadmill": {"speeds_m_per_s": [1.0, 1.5, 2.0]},
              "allocation": {"criteria": ["cubic", "minmax"]},
              "checks": {"max_force_f0": 0.3, "grf_bw_range": [0.5, 1.1]}})
outcome = run_scenario(walk, sys.argv[1])
folder = Path(sys.argv[1]) / "t"
summary = json.loads((folder / "summary.json").read_text())
out = {
    "kinds": list(S.KINDS),
    "spec": [list(ok.spec.speeds_m_per_s), ok.spec.cutoff_hz, ok.spec.subject.mass_kg],
    "allocation": [list(ok.spec.allocation.criteria), ok.spec.allocation.epsilon_Nm,
                   [list(r) for r in ok.spec.allocation.runs]],
    "default": list(parse({"treadmill": {}}).spec.speeds_m_per_s),
    "rule": parse({"treadmill": {"speeds_m_per_s": [1.0, 9.0]}}),
    "type": parse({"treadmill": {"speed_m_per_s": "fast", "cutoff_hz": True}}),
    "other": parse({"treadmill": {}, "muscles": {"set": "gait2392_ankle"}}),
    "opt_in": parse({"treadmill": {}, "allocation": {"balanced": ["knee"]}}),
    "alloc_rule": parse({"treadmill": {}, "allocation": {"criteria": []}}),
    "not_provided": parse({"treadmill": {}, "checks": {"segment_length_tolerance": 0.2},
                           "output": {"lambdas": True}}),
    "gait": parse({"treadmill": {}, "scenario": {"kind": "gait"}}),
    "table": S.key_table("treadmill"),
    "tables": {sec: S.key_table(sec) for sec in ("allocation", "checks")},
    "run": {"status": outcome.status, "message": outcome.message,
            "checks": {c["name"]: [c["value"], c["threshold"], c["pass"]]
                       for c in summary["checks"]},
            "treadmill": summary.get("treadmill"),
            "csv": sorted(str(p.relative_to(folder)) for p in folder.rglob("*.csv")),
            "report": summary["report"]},
}
import re
html = (folder / "report.html").read_text()
out["report"] = {
    "sections": re.findall(r'<section id="([^"]+)">', html),
    "title": re.search(r"<title>(.*?)</title>", html).group(1),
    "images": len(re.findall(r"<img\\b", html)),
    "study": [re.findall(r"<td>(.*?)</td>", r) for r in re.findall(
        r"<tr>(.*?)</tr>", re.search(r'<table class="study">(.*?)</table>', html, re.S).group(1))],
    "tables": [re.findall(r"<td>(.*?)</td>", r)[:3] for r in re.findall(
        r"<tr>(.*?)</tr>", re.search(r'<table class="tables">(.*?)</table>', html, re.S).group(1))],
    "solvers": len(re.findall(r"<tr>", re.search(r'<table class="solvers">(.*?)</table>', html,
                                                 re.S).group(1))),
    "checks": html.count("<td>FAIL</td>"),
}
print(json.dumps(out))
"""


def test_a_new_kind_needs_no_change_of_the_shared_modules(tmp_path):
    """A kind registered with one spec (its keys, types from the annotations, its rules in
    ``check_file``, an ``AllocationSpec`` field) and one run whose result names what it
    provides is a kind of scenario file — its section, inference, checks, defaults, rules and
    key table, the ``[allocation]`` keys and rules, the ``[checks]`` of what it reports — and
    runs through the runner into its tables and ``summary.json`` with its run-health checks,
    and writes its report.html (the generic sections: its summary entries, its tables, the
    allocation panels, the checks, the settings), with no change to studies.allocation,
    studies.base, app.health, app.report, app.scenario or app.runner (in a fresh process, as a
    module of musclealloc.studies would register it before the parser's import).

    The run: two equal flexors (moment arm r = 0.05 m, F0 = 1000 N) balance 20 v N·m at belt
    speeds v = 1, 1.5, 2 m/s, so by symmetry (min Σa³ and min max a alike) a = 20 v / (2 r F0)
    = 0.2 v, largest F/F0 = 0.4 at 2 m/s (to |λ| <= ε = 1e-4 N·m: ± 1e-6); its peak vertical
    GRF, 1 + 0.1 max v = 1.2 body weights, is checked against the file's [checks] range."""
    import json
    import os
    import subprocess
    import sys

    env = {**os.environ, "PYTHONPATH": os.pathsep.join(
        [str(ROOT / "src"), os.environ.get("PYTHONPATH", "")])}
    proc = subprocess.run([sys.executable, "-c", _NEW_KIND, str(tmp_path)], capture_output=True,
                          text=True, env=env, timeout=300, check=False)
    assert proc.returncode == 0, proc.stderr
    out = json.loads(proc.stdout)
    assert out["kinds"][-1] == "treadmill"
    assert out["spec"] == [[1.0, 1.5, 2.0], None, 70.0]
    assert out["allocation"] == [["cubic"], 1e-6, [["cubic", "NATIVE"]]]
    assert out["default"] == [1.2]
    assert out["rule"].endswith("[treadmill] speeds_m_per_s: must be walking speeds (<= 5 m/s)")
    assert "[treadmill] speed_m_per_s: must be a number, got a string 'fast'" in out["type"]
    assert "[treadmill] cutoff_hz" not in out["type"]  # true passes the type; no rule here
    assert "[muscles] set: does not apply to 'treadmill' scenarios" in out["other"]
    assert out["opt_in"].endswith("[allocation] balanced: does not apply to 'treadmill' "
                                  "scenarios (it applies to: gait, model)")
    assert out["alloc_rule"].endswith("[allocation] criteria: must name at least one criterion")
    assert ("[checks] segment_length_tolerance: does not apply to 'treadmill' scenarios (it "
            "applies to: gait)") in out["not_provided"]
    assert "[output] lambdas: does not apply to 'treadmill' scenarios" in out["not_provided"]
    assert "[treadmill]: does not apply to 'gait' scenarios (treadmill only)" in out["gait"]
    assert "| `cutoff_hz` | number or `false` (> 0) | `6.0` | treadmill |" in out["table"]
    assert "| `speed_m_per_s` | number (> 0) | `1.2` | treadmill |" in out["table"]
    tables = out["tables"]
    assert "| `epsilon` | number (≥ 0) | `0.0001` | gait, model, osim, treadmill |" in (
        tables["allocation"])
    assert "| gait, model |" in next(r for r in tables["allocation"].splitlines()
                                     if r.startswith("| `balanced`"))
    assert "| gait, model, osim, treadmill |" in next(
        r for r in tables["checks"].splitlines() if r.startswith("| `max_force_f0`"))
    assert "| gait, lab_gait, treadmill |" in next(
        r for r in tables["checks"].splitlines() if r.startswith("| `grf_bw_range`"))
    run = out["run"]
    assert run["status"] == "flagged", run["message"]  # (3 failed checks, below)
    assert run["treadmill"] == {"speeds": [1.0, 1.5, 2.0]}
    assert run["csv"] == [f"allocation/{k}__NATIVE/{t}.csv" for k in ("cubic", "minmax")
                          for t in ("activations", "forces", "frames")]
    checks = run["checks"]
    for crit in ("cubic", "minmax"):
        value, threshold, passed = checks[f"{crit}__NATIVE: max F/F0"]
        assert value == pytest.approx(0.4, abs=1e-5) and threshold == 0.3 and not passed
        assert checks[f"{crit}__NATIVE: non-optimal frames"] == [0, 0, True]
        value, threshold, passed = checks[f"{crit}__NATIVE: residual"]
        assert value < 1e-6 and threshold == 10.0 and passed
        value, threshold, passed = checks[f"{crit}__NATIVE: bound violation"]
        assert value < 1e-9 and threshold == 1e-3 and passed
    assert checks["peak vertical GRF / body weight"] == [pytest.approx(1.2), [0.5, 1.1], False]
    assert len(checks) == 9
    # its report.html, with no change to app.report: the run table, the checks (3 failed), its
    # own summary entries, its tables (3 speeds = 3 rows; time, % stride and the 2 muscles),
    # the allocation panels (no muscle in a group: no group forces) and the settings
    assert run["report"] == {"file": "report.html", "status": "written"}
    rep = out["report"]
    assert rep["title"] == "t (treadmill)"
    assert rep["sections"] == ["run", "health", "study", "tables", "forces", "activations",
                               "solvers", "frames", "settings"]
    assert rep["images"] == 2 and rep["checks"] == 3
    assert rep["study"][1:] == [["treadmill.speeds", "[1.0, 1.5, 2.0]"],
                                ["peak_vertical_grf_bw", "1.2"]]
    assert [r[0] for r in rep["tables"][1:]] == run["csv"]
    assert all(r[1] == "3" for r in rep["tables"][1:])
    assert [r[2] for r in rep["tables"][1:] if r[0].endswith(("forces.csv", "activations.csv"))
            ] == ["4"] * 4
    assert rep["solvers"] == 3  # header + cubic + minmax


def test_a_gait_subjects_age_group_reaches_the_analysis(tmp_path: Path):
    """``[subject] age_group`` in a gait scenario had been accepted and ignored (a child's run
    byte-identical to the adult's). With de Leva's tables it now reaches the inverse dynamics,
    which then equal the pipeline's own with that age group; with Winter's adult table another
    age group is a configuration error naming the key."""
    import numpy as np

    from fccf.gait.pipeline import gait_inverse_dynamics
    from musclealloc.studies import run

    head = "[scenario]\nkind = 'gait'\n[analysis]\nallocation = false\n"
    msg = error_of(write(tmp_path, head + "[subject]\nage_group = 'child'\n"))
    assert "[subject] age_group: 'child' needs an anthropometry with age groups" in msg
    scn = load_scenario(write(tmp_path, head.replace("allocation = false",
                                                     "allocation = false\nanthropometry = 'deleva'")
                              + "[subject]\nage_group = 'child'\nheight_m = 1.5\n"))
    got = run(scn.spec).gait
    ref = gait_inverse_dynamics(anthropometry="deleva", age_group="child", height=1.5,
                                cutoff_hz=6.0)
    adult = gait_inverse_dynamics(anthropometry="deleva", height=1.5, cutoff_hz=6.0)
    np.testing.assert_allclose(got.hip_Nm, ref.hip_Nm, rtol=0, atol=1e-12)
    assert np.abs(got.hip_Nm - adult.hip_Nm).max() > 1.0


def test_an_unknown_section_made_by_set_says_so(tmp_path: Path):
    """``--set nosection.x=1``: the unknown section's error says the key came from --set, as
    every other --set error does (it had not)."""
    msg = error_of(write(tmp_path, "[scenario]\nkind = 'gait'\n"), overrides={"nosection.x": 1})
    assert "[nosection]: unknown section 'nosection'" in msg
    assert msg.endswith("(nosection.x given by --set or a suite's [overrides], not by the file)")


def test_an_override_is_not_blamed_for_a_key_it_is_only_listed_beside(tmp_path: Path):
    """An unknown key's error lists the allowed keys (``epsilon`` among them) and suggests one:
    an override of ``allocation.epsilon`` had been said to be "given by --set" in the error of
    a misspelt ``solvr`` it has nothing to do with. A rule between keys still names the
    override it involves (``solvers`` in the file with ``solver`` from --set)."""
    text = (SCENARIOS / "winter_gait.toml").read_text(encoding="utf-8")
    assert "[allocation]\n" in text
    bad = tmp_path / "bad.toml"
    bad.write_text(text.replace("[allocation]\n", '[allocation]\nsolvr = "SCS"\n', 1),
                   encoding="utf-8")
    with pytest.raises(ScenarioError) as info:
        load_scenario(bad, overrides={"allocation.epsilon": 1e-3})
    msg = str(info.value)
    assert "unknown key 'solvr'" in msg and "epsilon" in msg
    assert "given by --set" not in msg
    assert "[allocation.solvers]" in text  # (the file gives solvers)
    with pytest.raises(ScenarioError, match=r"allocation\.solver = 'NATIVE' given by --set"):
        load_scenario(SCENARIOS / "winter_gait.toml", overrides={"allocation.solver": "NATIVE"})


def test_a_marker_set_file_in_a_suite_is_relative_to_the_suite_file(tmp_path: Path):
    """``motion.marker_set`` is a preset's name or a marker-set ``.toml`` file: given as a file
    in a suite's ``[overrides]`` or ``[sweep.parameters]`` it is relative to the suite (it had
    been resolved against the base scenario's folder, where a file of that name was another
    one, or none); a preset's name is left as it is."""
    base_dir, suite_dir = tmp_path / "base", tmp_path / "suites"
    base_dir.mkdir()
    suite_dir.mkdir()
    text = (SCENARIOS / "subject01_walk_markers.toml").read_text(encoding="utf-8").replace(
        '"../src/', f'"{ROOT}/src/')
    write(base_dir, text, "walk.toml")
    preset = ROOT / "src" / "fccf" / "data" / "markersets" / "opensim_gait10dof18musc.toml"
    shutil.copy(preset, suite_dir / "lab.toml")
    suite = write(suite_dir, "[suite]\nbase = '../base/walk.toml'\n[sweep.parameters]\n"
                             "'motion.marker_set' = ['lab.toml', 'opensim_gait10dof18musc']\n",
                  "sweep.toml")
    points = load_suite(suite).entries
    assert [type(p).__name__ for p in points] == ["Scenario", "Scenario"], points
    assert points[0].get("motion.marker_set") == str(suite_dir / "lab.toml")
    assert points[1].get("motion.marker_set") == "opensim_gait10dof18musc"
    listed = write(suite_dir, "[suite]\nscenarios = ['../base/walk.toml']\n[overrides]\n"
                              "'motion.marker_set' = 'lab.toml'\n", "listed.toml")
    (scn,) = load_suite(listed).entries
    assert scn.get("motion.marker_set") == str(suite_dir / "lab.toml")
    assert not (base_dir / "lab.toml").exists()
