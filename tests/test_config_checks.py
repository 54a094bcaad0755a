"""Configuration errors caught before anything runs (exit 2, nothing written), found by trying
the package as a new user would: a ``--set`` of a key a sweep varies, a suite that includes
itself, an empty ``balanced``, NATIVE asked for p = 1, names a model scenario refers to that its
model does not have; and the same checks on specs built in Python.

Each case is a copy of a shipped scenario with one thing wrong; the expected message names the
key at fault (and the value), as the scenario reference (docs/scenarios.md) promises.
"""

from __future__ import annotations

import io
import shutil
from pathlib import Path

import pytest

import musclealloc
from musclealloc.allocation.core import allocate
from musclealloc.allocation.criteria import make_criterion
from musclealloc.app.cli import _cmd_solvers, main
from musclealloc.exceptions import AllocationError, SolverError
from musclealloc.studies import GaitStudy, OsimStudy
from musclealloc.studies.allocation import AllocationSpec
from musclealloc.studies.base import StudyError

ROOT = Path(__file__).resolve().parents[1]
SCENARIOS = ROOT / "scenarios"


def _shipped(name: str) -> str:
    """A shipped scenario's text with its ``../src/`` paths made absolute (to be written
    elsewhere)."""
    return (SCENARIOS / name).read_text().replace('"../src/', f'"{ROOT / "src"}/')


def _run(capsys, *argv: str) -> tuple[int, list[str]]:
    code = main(list(argv))
    err = [ln for ln in capsys.readouterr().err.splitlines() if ln.strip()]
    return code, err


def test_set_of_a_swept_key_is_an_error(tmp_path: Path, capsys):
    """``--set analysis.cutoff_hz=4`` on the cut-off sweep would run 4 Hz three times, in
    folders named 4, 6 and 8 Hz: refused, naming the swept key, and nothing written."""
    out = tmp_path / "out"
    code, err = _run(capsys, "run", "--set", "analysis.cutoff_hz=4",
                     str(SCENARIOS / "sweeps" / "winter_cutoff.toml"), "--out", str(out))
    assert code == 2 and len(err) == 1, err
    assert "[sweep] parameters.analysis.cutoff_hz: is also set to 4" in err[0]
    assert not out.exists()
    # a key the sweep does not vary still applies to every point
    code, err = _run(capsys, "validate", str(SCENARIOS / "sweeps" / "winter_cutoff.toml"))
    assert code == 0, err


def test_a_suite_that_includes_itself_is_a_cycle(tmp_path: Path, capsys):
    """A suite listing itself, or two suites listing each other: an error naming the cycle (it
    had been dropped silently, or reported as 'lists no scenario')."""
    me = tmp_path / "self.toml"
    me.write_text(f'[suite]\nscenarios = ["self.toml", "{SCENARIOS / "winter_gait.toml"}"]\n')
    code, err = _run(capsys, "validate", str(me))
    assert code == 2 and len(err) == 1, err
    assert "[suite] scenarios:" in err[0] and f"a cycle: {me} -> {me}" in err[0]
    a, b = tmp_path / "a.toml", tmp_path / "b.toml"
    a.write_text('[suite]\nscenarios = ["b.toml"]\n')
    b.write_text('[suite]\nscenarios = ["a.toml"]\n')
    code, err = _run(capsys, "run", str(a), "--out", str(tmp_path / "out"))
    assert code == 2 and f"a cycle: {a} -> {b} -> {a}" in err[0], err
    assert not (tmp_path / "out").exists()
    # a glob that matches the suite file itself is not a cycle (the suite is not its member)
    g = tmp_path / "g"
    g.mkdir()
    shutil.copy(SCENARIOS / "muscle_model" / "passive_stretch.toml", g)
    (g / "all.toml").write_text("[suite]\nglob = '*.toml'\n")
    code, err = _run(capsys, "validate", str(g / "all.toml"))
    assert code == 0, err


def _refused_set(capsys, tmp_path: Path, setting: str) -> str:
    """Winter's scenario run with ``--set setting``: exit 2, one error line (returned), and not
    even the ``--out`` folder made (every scenario invalid)."""
    out = tmp_path / "out"
    code, err = _run(capsys, "run", str(SCENARIOS / "winter_gait.toml"), "--set", setting,
                     "--out", str(out))
    assert code == 2 and len(err) == 1, err
    assert not out.exists()
    return err[0]


def test_the_gait_hip_is_refused_before_the_run(tmp_path: Path, capsys):
    """``balanced = ["hip", ...]`` on the gait leg: its hip is the thigh's root driver (the
    pelvis is not a body), which no muscle can pull on; ``validate`` had said ok and the run
    had failed (exit 1) with "not a joint of model 'gait_right_leg'"."""
    line = _refused_set(capsys, tmp_path, 'allocation.balanced=["hip","ankle"]')
    assert "[allocation] balanced: 'hip' cannot be balanced: the leg model's hip is the " \
           "thigh's root" in line


@pytest.mark.parametrize(("setting", "text"), [
    ("subject.mass_kg=56700", "[subject] mass_kg: mass 56700 kg is implausible; did you give "
                              "grams? use 56.7"),
    ("subject.height_m=170", "[subject] height_m: height 170 m is implausible; did you give "
                             "centimetres? use 1.7")])
def test_an_implausible_subject_is_refused_naming_its_key(tmp_path: Path, capsys, setting, text):
    """A mass in grams or a height in cm: ``validate`` had said ok and the run had failed
    (exit 1) naming ``[analysis]``; now a configuration error naming the ``[subject]`` key."""
    assert text in _refused_set(capsys, tmp_path, setting)


def test_an_empty_muscle_selection_is_refused(tmp_path: Path, capsys):
    """``muscles.select = []`` had selected every muscle (12) in a complete run."""
    line = _refused_set(capsys, tmp_path, "muscles.select=[]")
    assert "[muscles] select: must name at least one muscle (omit the key for every muscle of " \
           "the set)" in line


def test_an_empty_balanced_list_is_refused(tmp_path: Path, capsys):
    """``balanced = []`` had run the gait default (the ankle) while summary.json recorded []."""
    line = _refused_set(capsys, tmp_path, "allocation.balanced=[]")
    assert line.endswith("[allocation] balanced: must name at least one joint or driver "
                         "(omit the key for the kind's default) (the value [] is given by "
                         "--set or a suite's [overrides], not by the file)")


def test_native_is_not_offered_for_p_1(tmp_path: Path, capsys):
    """Σa with p = 1 is an LP: NATIVE takes p > 1 and min/max only. ``validate`` says so (it
    had said ok, and the run failed with exit 1), and ``musclealloc solvers`` no longer lists
    polynomial(p=1) for NATIVE."""
    scn = tmp_path / "p1.toml"
    scn.write_text((SCENARIOS / "muscle_model" / "single_flexor.toml").read_text().replace(
        "../models/", f"{SCENARIOS / 'models'}/") + "\n")
    text = scn.read_text()
    head, _, rest = text.partition("[allocation]")
    scn.write_text(head + '[allocation]\ncriteria = ["polynomial"]\np = 1.0\nsolver = "NATIVE"\n'
                   + "\n".join(ln for ln in rest.splitlines()
                               if not ln.startswith(("criteria", "solver", "p "))))
    code, err = _run(capsys, "validate", str(scn))
    assert code == 2 and len(err) == 1, err
    assert "[allocation] solver: solver NATIVE takes p > 1 or min/max; for p = 1 use " in err[0]
    buf = io.StringIO()
    _cmd_solvers(buf)
    rows = {ln.split()[0]: ln for ln in buf.getvalue().splitlines()[1:] if ln.strip()}
    assert "polynomial(p=1)" not in rows["NATIVE"]
    assert "polynomial(p=2)" in rows["NATIVE"]
    from musclealloc.studies.analysis import analyse_gait

    prob = analyse_gait(criteria=()).problem
    with pytest.raises(SolverError, match="NATIVE takes p > 1 or min/max"):
        allocate(prob, criterion="polynomial", p=1.0, solver="NATIVE")


@pytest.mark.parametrize(("edit", "message"), [
    (("drivers = { elbow = 90.0 }", "drivers = { elbw = 90.0 }"),
     "[motion] drivers.elbw: unknown driver 'elbw' of model 'forearm pendulum' (drivers: "
     "upper_arm_angle, elbow)"),
    (('balanced = ["elbow"]', 'balanced = ["elbw"]'),
     "[allocation] balanced: unknown driver 'elbw'"),
    (('body = "forearm"', 'body = "forarm"'),
     "[loads[0]] body: unknown body 'forarm' of model 'forearm pendulum' (bodies: upper_arm, "
     "forearm)"),
    (('point = "hand"', 'point = "hnd"'),
     "[loads[0]] point: body 'forearm' has no point 'hnd' (points: elbow, hand)"),
    (('"flexor2"]', '"flexr2"]'), "[muscles] select: no muscle 'flexr2' in set"),
    (('forearm = "forearm" }', 'forearm = "frearm" }'),
     "[muscles] bodies: cannot attach the muscles: MuscleError: muscle 'flexor': segment "
     "'forearm' maps to body 'frearm'"),
])
def test_names_a_model_scenario_refers_to_are_checked_before_it_runs(tmp_path: Path, capsys,
                                                                     edit, message):
    """A typo in a driver, body, point or muscle name: ``validate`` fails (it had said ok) and
    ``run`` exits 2 with the run's own message, writing nothing (it had exited 1)."""
    text = (SCENARIOS / "muscle_model" / "synergists.toml").read_text().replace(
        "../models/", f"{SCENARIOS / 'models'}/")
    assert text.count(edit[0]) == 1
    scn = tmp_path / "typo.toml"
    scn.write_text(text.replace(*edit))
    code, err = _run(capsys, "validate", str(scn))
    assert code == 2 and len(err) == 1 and message in err[0], err
    code, err = _run(capsys, "run", str(scn), "--out", str(tmp_path / "out"))
    assert code == 2 and message in err[0], err
    assert not (tmp_path / "out").exists()
    (tmp_path / "ok.toml").write_text(text)  # the unedited copy is valid
    assert _run(capsys, "validate", str(tmp_path / "ok.toml"))[0] == 0


def test_specs_built_in_python_are_checked_as_files_are():
    """The keys with a fixed set of values, on a spec built in Python: the file's message
    (``GaitStudy(trial="winter2008")`` had run Winter's trial; a text for ``criteria`` had been
    read letter by letter), where the spec is built (``__post_init__``), naming the field."""
    cases = [
        (lambda: GaitStudy(trial="winter2008"),
         "[motion] trial: unknown value 'winter2008' (allowed: winter2009); did you mean "
         "'winter2009'? (GaitStudy.trial)"),
        (lambda: GaitStudy(side="rigth"),
         "[motion] side: unknown value 'rigth' (allowed: right, left)"),
        (lambda: GaitStudy(allocation=AllocationSpec(criteria="cubic")),
         "[allocation] criteria: must be a list of names, e.g. ('cubic',), got the text "
         "'cubic' (AllocationSpec.criteria)"),
        (lambda: GaitStudy(allocation=AllocationSpec(criteria=("cubic", "minmx"))),
         "[allocation] criteria: unknown value 'minmx'"),
    ]
    for build, message in cases:
        with pytest.raises(StudyError) as info:
            build()
        assert str(info.value).startswith(message), str(info.value)
    with pytest.raises(StudyError, match=r"^\[osim\] model: is missing$"):
        musclealloc.run(OsimStudy())  # (was a TypeError on None)


def test_p_that_is_not_a_number_is_named():
    with pytest.raises(AllocationError, match=r"p must be a number, got \[3\]"):
        make_criterion("polynomial", p=[3])
    assert make_criterion("cubic", p=None).p == 3.0  # (p does not apply to cubic)


def test_a_muscle_select_typo_in_a_registered_set_is_a_configuration_error(tmp_path: Path,
                                                                          capsys):
    """``muscles.select`` naming a muscle the registered set lacks: exit 2 at validation,
    naming the muscles there are (it had failed while running, exit 1)."""
    line = _refused_set(capsys, tmp_path, 'muscles.select=["soleus_r", "gasmed_r"]')
    assert line.endswith("[muscles] select: no muscle 'gasmed_r' in set 'gait2392_ankle' "
                         "(muscles: med_gas_r, lat_gas_r, soleus_r, tib_post_r, flex_dig_r, "
                         "flex_hal_r, tib_ant_r, per_brev_r, per_long_r, per_tert_r, "
                         "ext_dig_r, ext_hal_r) (the value ['soleus_r', 'gasmed_r'] is given "
                         "by --set or a suite's [overrides], not by the file)")


def test_an_osim_time_range_beyond_the_ik_data_is_a_configuration_error(tmp_path: Path, capsys):
    """``time_range_s = [3.0, 4.0]`` on subject01's IK file (0–2.5 s): exit 2 at validation,
    naming the key and the data's times (the frames had been the filter's padding, with
    moments of 1e9 N·m, in a run called complete)."""
    text = _shipped("gait10dof18musc_walk.toml")
    assert text.count("time_range_s = [0.0, 2.5]") == 1
    scn = tmp_path / "late.toml"
    scn.write_text(text.replace("time_range_s = [0.0, 2.5]", "time_range_s = [3.0, 4.0]"))
    code, err = _run(capsys, "validate", str(scn))
    assert code == 2 and len(err) == 1, err
    ik = ROOT / "src" / "fccf" / "data" / "opensim_gait10dof18musc" / "subject01_walk_IK.mot"
    assert err[0].endswith(f"[osim] time_range_s: {ik}: time_range (3, 4) s reaches outside "
                           "the IK data's times (0 to 2.5 s); give a range within them")
    (tmp_path / "ok.toml").write_text(text)
    assert _run(capsys, "validate", str(tmp_path / "ok.toml"))[0] == 0


def test_a_name_given_twice_is_refused_at_validation(tmp_path: Path, capsys):
    """``balanced = ["ankle", "ankle"]`` had failed at run time with internal indices
    ("balanced has repeated multipliers: [11, 11]"); a muscle twice in ``select`` had blamed the
    muscle set. Both are configuration errors naming the key (exit 2, nothing written)."""
    line = _refused_set(capsys, tmp_path, 'allocation.balanced=["ankle", "ankle"]')
    assert "[allocation] balanced: names 'ankle' twice" in line
    line = _refused_set(capsys, tmp_path, 'muscles.select=["soleus_r", "soleus_r"]')
    assert "[muscles] select: names 'soleus_r' twice" in line


def test_a_rule_between_keys_names_the_one_given_by_set(tmp_path: Path, capsys):
    """Winter's file gives ``solvers``; ``--set allocation.solver=NATIVE`` conflicts with it:
    the error names the --set key and value (it had pointed at the file's key alone)."""
    line = _refused_set(capsys, tmp_path, "allocation.solver=NATIVE")
    assert line.endswith("[allocation] solvers: give either solver (all criteria) or solvers "
                         "(per criterion) (allocation.solver = 'NATIVE' given by --set or a "
                         "suite's [overrides], not by the file)")


def _synergists(tmp_path: Path, allocation: str, name: str = "settings.toml") -> Path:
    """The synergists scenario with its ``[allocation]`` replaced by ``allocation``."""
    text = (SCENARIOS / "muscle_model" / "synergists.toml").read_text().replace(
        "../models/", f"{SCENARIOS / 'models'}/")
    scn = tmp_path / name
    scn.write_text(text.partition("[allocation]")[0] + "[allocation]\nbalanced = [\"elbow\"]\n"
                   + allocation)
    return scn


@pytest.mark.parametrize(("allocation", "message"), [
    ('criteria = ["cubic"]\nsolver = "CLARABEL"\nsolver_settings = { CLARABEL = { max_itr = 10 } }',
     "[allocation] solver_settings.CLARABEL.max_itr: unknown CLARABEL setting 'max_itr' "
     "(closest: 'max_iter', 'max_threads')"),
    ('criteria = ["cubic"]\nsolver = "SCS"\nsolver_settings = { scs = { max_iter = 10 } }',
     "[allocation] solver_settings.scs.max_iter: unknown SCS setting 'max_iter' (closest: "
     "'max_iters')"),
    ('criteria = ["polynomial"]\np = 1.0\nsolver = "HIGHS"\n'
     'solver_settings = { HIGHS = { presolv = "off", time_limit = 5.0 } }',
     "[allocation] solver_settings.HIGHS.presolv: unknown HIGHS setting 'presolv' (closest: "
     "'presolve', 'solver')"),
    ('criteria = ["quadratic"]\nsolver = "OSQP"\n'
     'solver_settings = { OSQP = { eps_abss = 1e-9, zzzz = 1, polishing = true } }',
     "[allocation] solver_settings.OSQP: unknown OSQP settings 'eps_abss' (closest: 'eps_abs'), "
     "'zzzz' (no close name)"),
    ('criteria = ["cubic"]\nsolver_settings = { NATIVE = { tol = 1e-9 } }',
     "[allocation] solver_settings.NATIVE: solver NATIVE takes no settings (got 'tol'): its "
     "tolerances are fixed (docs/allocation.md)"),
])
def test_a_misspelt_solver_setting_is_refused_before_the_run(tmp_path: Path, capsys,
                                                             allocation, message):
    """A setting the solver does not take had passed ``validate`` and failed the run (exit 1,
    ``SolverError: unknown CLARABEL setting``): refused at validation, one line naming the file,
    the key, the bad name and the closest names the solver takes; ``run`` writes nothing."""
    solver = allocation.split("solver_settings = { ")[1].split(" ")[0].upper()
    if solver not in musclealloc.available_solvers():
        pytest.skip(f"{solver} is not installed")
    scn = _synergists(tmp_path, allocation)
    code, err = _run(capsys, "validate", str(scn))
    assert (code, err) == (2, [f"INVALID settings: {scn}: {message}"])
    code, err = _run(capsys, "run", str(scn), "--out", str(tmp_path / "out"))
    assert code == 2 and err[0] == f"INVALID settings: {scn}: {message}", err
    assert not (tmp_path / "out").exists()


def test_solver_settings_that_cannot_be_checked_or_are_unused_pass(tmp_path: Path, capsys):
    """Not refused: OSQP's deprecated ``polish`` (its wrapper takes it), the settings of a solver
    no run uses (its package is not imported to check them), and with ``method = "cvxpy"`` (they
    are cvxpy's ``solve`` arguments then); a name unknown to its solver still is."""
    if not {"OSQP", "CLARABEL"} <= set(musclealloc.available_solvers()):
        pytest.skip("needs OSQP and CLARABEL")
    cases = {
        "alias.toml": 'criteria = ["quadratic"]\nsolver = "OSQP"\n'
                      'solver_settings = { OSQP = { polish = true } }',
        "unused.toml": 'criteria = ["cubic"]\nsolver_settings = { CLARABEL = { max_itr = 1 }, '
                       'HIGHS = { bogus = 1 } }',
        "cvxpy.toml": 'criteria = ["cubic"]\nmethod = "cvxpy"\nsolver = "CLARABEL"\n'
                      'solver_settings = { CLARABEL = { max_itr = 1 } }',
    }
    for name, allocation in cases.items():
        code, err = _run(capsys, "validate", str(_synergists(tmp_path, allocation, name)))
        assert code == 0, (name, err)
    code, err = _run(capsys, "validate", str(_synergists(tmp_path, cases["unused.toml"])),
                     "--set", "allocation.solver=CLARABEL")
    assert code == 2 and "solver_settings.CLARABEL.max_itr: unknown CLARABEL setting" in err[0]
    # settings given by --set: the line says so
    scn = _synergists(tmp_path, 'criteria = ["cubic"]\nsolver = "CLARABEL"\n', "set.toml")
    code, err = _run(capsys, "validate", str(scn), "--set",
                     "allocation.solver_settings={CLARABEL={max_itr=1}}")
    assert (code, err) == (2, [
        f"INVALID set: {scn}: [allocation] solver_settings.CLARABEL.max_itr: unknown CLARABEL "
        "setting 'max_itr' (closest: 'max_iter', 'max_threads') (allocation.solver_settings = "
        "{'CLARABEL': {'max_itr': 1}} given by --set or a suite's [overrides], not by the file)"])


def test_unknown_settings_of_several_used_solvers_are_each_reported(tmp_path: Path, capsys):
    """CLARABEL's ``max_itr`` and SCS's ``eps``, both solvers used: one line each (only the
    first solver's had been reported), at validation and by ``run`` (nothing written)."""
    if not {"CLARABEL", "SCS"} <= set(musclealloc.available_solvers()):
        pytest.skip("needs CLARABEL and SCS")
    scn = _synergists(tmp_path, 'criteria = ["cubic", "quadratic"]\n'
                                'solvers = { cubic = "CLARABEL", quadratic = "SCS" }\n'
                                'solver_settings = { CLARABEL = { max_itr = 1 }, '
                                'SCS = { eps = 1 } }\n')
    lines = [f"INVALID settings: {scn}: [allocation] solver_settings.CLARABEL.max_itr: unknown "
             "CLARABEL setting 'max_itr' (closest: 'max_iter', 'max_threads')",
             f"INVALID settings: {scn}: [allocation] solver_settings.SCS.eps: unknown SCS "
             "setting 'eps' (closest: 'eps_rel', 'eps_abs')"]
    assert _run(capsys, "validate", str(scn)) == (2, lines)
    code, err = _run(capsys, "run", str(scn), "--out", str(tmp_path / "out"))
    assert code == 2 and err[:2] == lines, err
    assert not (tmp_path / "out").exists()


def test_a_cut_off_above_the_nyquist_frequency_is_refused_at_validation(tmp_path: Path,
                                                                       capsys):
    """A low-pass cut-off at or above the data's Nyquist frequency had passed ``validate`` and
    failed the run (exit 1, the filter's DataError): refused at validation naming the key, the
    cut-off and the Nyquist frequency, from the rate known without reading the data (Winter's
    trial's constant, the ``.trc`` header's DataRate, the IK ``.mot``'s time column)."""
    data = ROOT / "src" / "fccf" / "data" / "opensim_gait10dof18musc"
    line = _refused_set(capsys, tmp_path, "analysis.cutoff_hz=35")
    assert line.endswith(
        "[analysis] cutoff_hz: 35 Hz is not below the Nyquist frequency 34.95 Hz of the markers "
        "of the trial 'winter2009', sampled at 69.9 Hz: give a cut-off below 34.95 Hz, or false "
        "for no filtering (the value 35 is given by --set or a suite's [overrides], not by the "
        "file)"), line
    assert _run(capsys, "validate", str(SCENARIOS / "winter_gait.toml"), "--set",
                "analysis.cutoff_hz=34.9")[0] == 0
    user = tmp_path / "user.toml"  # a gait scenario of a user .trc: its header's DataRate
    user.write_text(f'[scenario]\nkind = "gait"\n[subject]\nmass_kg = 72.6\n[motion]\n'
                    f'markers = "{data / "subject01_walk.trc"}"\n'
                    f'grf = "{data / "subject01_walk_grf.mot"}"\n[analysis]\ncutoff_hz = 31\n')

    def refused_at_60_hz(scn: Path, cutoff: int) -> tuple[int, list[str]]:
        """validate's answer to a cut-off at or above the 30 Hz of subject01's 60 Hz .trc."""
        return (2, [
            f"INVALID {scn.stem}: {scn}: [analysis] cutoff_hz: {cutoff} Hz is not below the "
            f"Nyquist frequency 30 Hz of the markers of {data / 'subject01_walk.trc'}, sampled "
            "at 60 Hz (its header's DataRate): give a cut-off below 30 Hz, or false for no "
            "filtering"])

    assert _run(capsys, "validate", str(user)) == refused_at_60_hz(user, 31)
    lab = tmp_path / "lab.toml"
    lab.write_text(_shipped("subject01_walk_markers.toml").replace("cutoff_hz = 6.0",
                                                                   "cutoff_hz = 30"))
    assert _run(capsys, "validate", str(lab)) == refused_at_60_hz(lab, 30)
    osim = tmp_path / "osim.toml"
    osim.write_text(_shipped("gait10dof18musc_walk.toml").replace("lowpass_hz = 6.0",
                                                                  "lowpass_hz = 100"))
    assert _run(capsys, "validate", str(osim)) == (2, [
        f"INVALID osim: {osim}: [osim] lowpass_hz: "
        f"{data / 'subject01_walk_IK.mot'}: lowpass_hz = 100.0 Hz must be between 0 and the IK "
        "data's Nyquist frequency 30 Hz (None, or a negative value as OpenSim's, for no "
        "filtering)"])
    code, err = _run(capsys, "run", str(osim), "--out", str(tmp_path / "out"))
    assert code == 2 and not (tmp_path / "out").exists(), err


@pytest.mark.parametrize(("build", "message"), [
    (lambda: AllocationSpec(solver="CLARABEL", solver_settings={"CLARABEL": {"max_itr": 1}}),
     "[allocation] solver_settings.CLARABEL.max_itr: unknown CLARABEL setting 'max_itr' "
     "(closest: 'max_iter', 'max_threads')"),
    (lambda: AllocationSpec(criteria=()), "[allocation] criteria: must name at least one "
                                          "criterion"),
    (lambda: AllocationSpec(criteria=("cubbic",)),
     "[allocation] criteria: unknown value 'cubbic' (allowed: cubic, quadratic, polynomial, "
     "minmax); did you mean 'cubic'? (AllocationSpec.criteria)"),
    (lambda: AllocationSpec(epsilon_Nm=-1),
     "[allocation] epsilon: must be >= 0, got -1 (AllocationSpec.epsilon_Nm)"),
    (lambda: AllocationSpec(p=0.5), "[allocation] p: must be >= 1, got 0.5 (AllocationSpec.p)"),
    (lambda: AllocationSpec(reserve_weight=True),
     "[allocation] reserves: must be a number or None (off), got True "
     "(AllocationSpec.reserve_weight)"),
    (lambda: AllocationSpec(solver="FOO"), "[allocation] solver: unknown solver 'FOO'; "
                                           "installed solvers: "),
    (lambda: AllocationSpec(balanced=("ankle", "ankle")),
     "[allocation] balanced: names 'ankle' twice"),
    (lambda: AllocationSpec(reserve_weight=1e3, reserve_penalty="quadratic"),
     "[allocation] reserve_penalty: quadratic reserves do not go with minmax (its reserves are "
     "L1-penalised): use reserve_penalty = \"L1\", or drop minmax from allocation.criteria"),
    (lambda: GaitStudy(cutoff_hz=-1), "[analysis] cutoff_hz: must be > 0, got -1 "
                                      "(GaitStudy.cutoff_hz)"),
    (lambda: GaitStudy(allocation={"criteria": ("cubic",)}),
     "[allocation]: must be a spec of type AllocationSpec, got dict {'criteria': ('cubic',)} "
     "(GaitStudy.allocation)"),
    (lambda: OsimStudy(filter="scipy"), "[osim] filter: unknown value 'scipy' (allowed: "
                                        "opensim, fccf) (OsimStudy.filter)"),
    (lambda: musclealloc.MuscleSource(select=()),
     "[muscles] select: must name at least one muscle (None for every muscle of the set)"),
    (lambda: musclealloc.Subject(height_m=0.0),
     "[subject] height_m: must be > 0, got 0.0 (Subject.height_m)"),
])
def test_a_spec_built_in_python_checks_its_own_fields(build, message):
    """A spec built in Python had been taken as it was, to fail (or not) deep inside a study,
    when ``allocate`` ran: its fields are checked where it is built, from what the scenario
    schema declares (their form, allowed values, bounds) and the file's rules, naming the key
    and, for a field's own value, the field."""
    if "CLARABEL" in message and "CLARABEL" not in musclealloc.available_solvers():
        pytest.skip("needs CLARABEL")
    with pytest.raises(StudyError) as info:
        build()
    if message.endswith("installed solvers: "):  # (then the solvers of this installation)
        assert str(info.value).startswith(message), str(info.value)
    else:
        assert str(info.value) == message


def test_a_python_spec_takes_solver_settings_by_name_in_any_case():
    """``AllocationSpec(solver_settings={"clarabel": ...})``: a file's solver names are taken in
    any case; a spec's lower-case key had been accepted and never looked up (the run asks for
    ``settings_of("CLARABEL")``), its settings silently ignored. Now the same settings as
    ``"CLARABEL"``, reaching the solve (an unknown name is refused as for the upper-case key);
    two keys that differ in case only are refused."""
    if "CLARABEL" not in musclealloc.available_solvers():
        pytest.skip("needs CLARABEL")
    lower = AllocationSpec(solver="CLARABEL", solver_settings={"clarabel": {"max_iter": 7}})
    assert lower.settings_of("CLARABEL") == {"max_iter": 7}
    assert lower.solver_settings == AllocationSpec(
        solver="CLARABEL", solver_settings={"CLARABEL": {"max_iter": 7}}).solver_settings
    with pytest.raises(StudyError, match=r"solver_settings\.CLARABEL\.max_itr: unknown CLARABEL "
                                         r"setting 'max_itr'"):
        AllocationSpec(solver="CLARABEL", solver_settings={"clarabel": {"max_itr": 1}})
    with pytest.raises(StudyError) as info:
        AllocationSpec(solver_settings={"clarabel": {}, "CLARABEL": {}})
    assert str(info.value) == ("[allocation] solver_settings.CLARABEL: names solver CLARABEL "
                               "twice (keys differing in case only) "
                               "(AllocationSpec.solver_settings)")


def test_a_static_posture_in_degrees_given_as_radians_is_refused(tmp_path: Path, capsys):
    """The single-flexor scenario's elbow postures (60, 90, 120) with ``angle_unit = "rad"``:
    it had run (a forearm at 120 rad, two frames infeasible, one warning) — a static posture
    beyond a full turn is degrees; ``validate`` and ``run`` refuse it naming the driver's key,
    nothing written. The same values in degrees, and a sampled motion (a crank may turn several
    times), are not refused."""
    text = (SCENARIOS / "muscle_model" / "single_flexor.toml").read_text().replace(
        "../models/", f"{SCENARIOS / 'models'}/")
    assert text.count('angle_unit = "deg"') == 1
    scn = tmp_path / "slip.toml"
    scn.write_text(text.replace('angle_unit = "deg"', 'angle_unit = "rad"'))
    want = (f"{scn}: [motion] drivers.elbow: a static posture at 120 rad, beyond a full turn "
            '(2π), was probably meant in degrees: set [motion] angle_unit = "deg" (or give the '
            "angle within ±2π)")
    code, err = _run(capsys, "validate", str(scn))
    assert code == 2 and err == [f"INVALID slip: {want}"], err
    code, err = _run(capsys, "run", str(scn), "--out", str(tmp_path / "out"))
    assert code == 2 and want in err[0], err
    assert not (tmp_path / "out").exists()
    ok = tmp_path / "ok.toml"
    ok.write_text(text)
    assert _run(capsys, "validate", str(ok))[0] == 0


def test_the_plate_cut_offs_are_checked_against_the_grf_rate_at_validation(tmp_path: Path,
                                                                            capsys):
    """subject01's GRF is sampled at 600 Hz (1501 rows over 2.5 s): ``grf_cutoff_hz = 400`` and
    ``antialias_hz = 300`` filter at that rate beyond (at) its 300 Hz Nyquist frequency. The
    run had refused them only when it got there (after the joint centres); ``validate`` and
    ``run`` refuse them now, naming the key and the file; 250 Hz passes."""
    data = ROOT / "src" / "fccf" / "data" / "opensim_gait10dof18musc"
    text = _shipped("subject01_walk_markers.toml")
    assert text.count("grf_cutoff_hz = false") == 1 and text.count('antialias_hz = "auto"') == 1
    grf = data / "subject01_walk_grf.mot"
    for edit, key, value in ((("grf_cutoff_hz = false", "grf_cutoff_hz = 400"),
                              "grf_cutoff_hz", 400),
                             (('antialias_hz = "auto"', "antialias_hz = 300"),
                              "antialias_hz", 300)):
        lab = tmp_path / "lab.toml"
        lab.write_text(text.replace(*edit))
        want = (f"INVALID lab: {lab}: [analysis] {key}: {value} Hz is not below the Nyquist "
                f"frequency 300 Hz of the GRF of {grf}, sampled at 600 Hz (its times): give a "
                "cut-off below 300 Hz, or false for no filtering")
        assert _run(capsys, "validate", str(lab)) == (2, [want])
        code, err = _run(capsys, "run", str(lab), "--out", str(tmp_path / "out"))
        assert code == 2 and not (tmp_path / "out").exists(), err
    lab.write_text(text.replace('antialias_hz = "auto"', "antialias_hz = 250"))
    assert _run(capsys, "validate", str(lab))[0] == 0
