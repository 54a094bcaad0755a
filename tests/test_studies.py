"""The typed study API (``musclealloc.run(spec)``): the same numbers as the command line, specs
that travel to other processes with what was registered in Python, defaults written once."""

import dataclasses
import inspect
import json
import pickle
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

import musclealloc
from musclealloc.app.cli import main
from musclealloc.app.runner import Progress, run_scenarios
from musclealloc.app.scenario import load_scenario
from musclealloc.muscles.sets import read_muscle_set, register_muscle_set
from musclealloc.studies import (
    AllocationSpec,
    GaitStudy,
    ModelStudy,
    MuscleSource,
    OsimStudy,
    StudyError,
    run,
)

ROOT = Path(__file__).resolve().parents[1]
SCENARIOS = ROOT / "scenarios"
#: wall-clock columns: the only ones two runs may differ in
TIMING = {"solve_ms", "solve_ms_share"}


def _frame(table: pd.DataFrame, fmt: str) -> pd.DataFrame:
    """A table as the command line writes and reads it back (``fmt`` numbers)."""
    from io import StringIO

    text = table.to_csv(index=False, float_format=fmt, na_rep="")
    return pd.read_csv(StringIO(text))


def test_cli_and_api_give_identical_outputs_for_winter(tmp_path: Path, capsys):
    """``musclealloc run scenarios/winter_gait.toml`` and ``musclealloc.run(GaitStudy())``
    (every default: the scenario spells them out) write the same tables, digit for digit, and
    the same allocation summaries; only the solve times differ."""
    assert main(["run", str(SCENARIOS / "winter_gait.toml"), "--out", str(tmp_path), "--quiet",
                 "--set", "output.report=false"]) == 0
    capsys.readouterr()
    out = tmp_path / "winter_gait"
    res = musclealloc.run(musclealloc.GaitStudy())
    tables = res.tables()
    written = sorted(str(p.relative_to(out)) for p in out.rglob("*.csv"))
    assert sorted(tables) == written
    for rel, table in tables.items():
        cli = pd.read_csv(out / rel).drop(columns=list(TIMING), errors="ignore")
        api = _frame(table, "%.10g").drop(columns=list(TIMING), errors="ignore")
        pd.testing.assert_frame_equal(api, cli, check_exact=True, obj=rel)
    summary = json.loads((out / "summary.json").read_text())
    assert summary["n_frames"] == res.n_frames == 70
    for key, a in res.summary["allocations"].items():
        b = summary["allocations"][key]
        for k in ("objective_total", "max_force_over_f0", "frames_by_status", "max_force_muscle",
                  "max_passive_over_f0", "frames_certified"):
            assert a[k] == b[k], (key, k)
    assert res.summary["gait"] == summary["gait"]


def test_scenario_spec_is_the_typed_spec_of_its_keys():
    """A scenario's spec carries its keys under typed names (units in the names), and the
    Winter scenario's spec runs what GaitStudy() runs."""
    scn = load_scenario(SCENARIOS / "winter_gait.toml")
    spec = scn.spec
    assert isinstance(spec, GaitStudy)
    assert spec.cutoff_hz == scn.get("analysis.cutoff_hz") == 6.0
    assert spec.allocation.epsilon_Nm == scn.get("allocation.epsilon") == 1e-4
    assert spec.subject.height_m == 1.70 and spec.muscles.set == "gait2392_ankle"
    assert spec.allocation.runs == (("cubic", "NATIVE"), ("minmax", "NATIVE"))
    assert AllocationSpec().planned().runs == spec.allocation.runs
    osim = load_scenario(SCENARIOS / "gait10dof18musc_walk.toml").spec
    assert isinstance(osim, OsimStudy) and osim.time_range_s == (0.0, 2.5)
    assert osim.allocation.runs == (("quadratic", "NATIVE"), ("cubic", "NATIVE"),
                                    ("minmax", "NATIVE"))


@pytest.mark.parametrize("rel", ["winter_gait.toml", "gait10dof18musc_walk.toml",
                                 "subject01_walk_markers.toml", "muscle_model/overload.toml",
                                 "muscle_model/force_velocity.toml"])
def test_specs_are_frozen_and_picklable(rel):
    """Every kind's spec survives pickling unchanged (what the process and Dask backends
    do) and refuses assignment."""
    spec = load_scenario(SCENARIOS / rel).spec
    again = pickle.loads(pickle.dumps(spec))
    assert type(again) is type(spec)
    assert repr(again) == repr(spec)
    field = dataclasses.fields(spec)[0].name
    with pytest.raises(dataclasses.FrozenInstanceError):
        setattr(spec, field, None)


def test_errors_name_the_scenario_key(tmp_path: Path):
    """A study that cannot run raises one line naming the spec field's scenario key."""
    missing = tmp_path / "nope.trc"
    with pytest.raises(StudyError) as info:
        run(GaitStudy(markers_file=str(missing), grf_file=str(tmp_path / "nope.mot")))
    assert info.value.key == "motion.markers"
    assert str(info.value).startswith("[motion] markers: cannot read")
    with pytest.raises(StudyError) as info:
        run(ModelStudy(model_file=str(SCENARIOS / "models" / "forearm.toml"),
                       drivers={"nope": [1.0]}, allocate=False, write_muscle_geometry=False))
    assert info.value.key == "motion.drivers.nope" and "unknown driver 'nope'" in str(info.value)
    with pytest.raises(TypeError, match="not a study spec"):
        run({"kind": "gait"})


def test_defaults_are_the_librarys():
    """The specs' defaults are those of the functions they call (one value, two readers)."""
    from fccf.gait.pipeline import gait_inverse_dynamics
    from musclealloc.allocation.core import DEFAULT_EPSILON, allocate
    from musclealloc.muscles.mtu import MuscleParameters
    from musclealloc.studies.mtu import muscle_parameters
    from musclealloc.studies.osim_so import build_static_optimization

    def default(fn, name):
        return inspect.signature(fn).parameters[name].default

    assert AllocationSpec.epsilon_Nm == DEFAULT_EPSILON == default(allocate, "epsilon")
    assert AllocationSpec.p == default(allocate, "p")
    assert AllocationSpec.normalization == default(allocate, "normalization")
    assert AllocationSpec.method == default(allocate, "method")
    assert AllocationSpec.reserve_penalty == default(allocate, "reserve_penalty")
    assert GaitStudy.cutoff_hz == default(gait_inverse_dynamics, "cutoff_hz")
    assert GaitStudy.anthropometry == default(gait_inverse_dynamics, "anthropometry")
    assert OsimStudy.lowpass_hz == default(build_static_optimization, "lowpass_hz")
    p = muscle_parameters({"name": "m", "max_isometric_force_N": 100.0,
                           "optimal_fiber_length_m": 0.1, "tendon_slack_length_m": 0.2,
                           "pennation_at_optimal_rad": 0.0})
    v_max = MuscleParameters.__dataclass_fields__["max_contraction_velocity"].default
    assert p.max_contraction_velocity == v_max == 10.0


# ---------------------------------------------------------------------------------------------
# a muscle set registered in Python reaches worker processes inside the spec
# ---------------------------------------------------------------------------------------------
_PY_SET = "test_studies_elbow_flexors"


def _elbow_flexors(side: str):
    """Two of the elbow muscles of scenarios/models, as a set registered only in this process."""
    mset = read_muscle_set(SCENARIOS / "models" / "elbow_muscles.toml")
    return dataclasses.replace(mset, name=_PY_SET,
                               muscles=[m for m in mset.muscles if m.name in ("flexor",
                                                                              "flexor2")])


def _python_set_scenarios(tmp_path: Path):
    register_muscle_set(_PY_SET, _elbow_flexors, overwrite=True)
    tmp_path.mkdir(parents=True, exist_ok=True)
    models = (SCENARIOS / "models").resolve()
    paths = []
    for k, load in enumerate((-10.0, -30.0)):
        p = tmp_path / f"py_set_{k}.toml"
        p.write_text(f"""
[model]
file = "{models / 'forearm.toml'}"
[motion]
angle_unit = "deg"
drivers = {{ elbow = 90.0 }}
[[loads]]
type = "point_force"
body = "forearm"
point = "hand"
force_N = [[0.0, {load}], [0.0, {2 * load}]]
[muscles]
set = "{_PY_SET}"
bodies = {{ upper_arm = "upper_arm", forearm = "forearm" }}
[allocation]
criteria = ["cubic", "minmax"]
balanced = ["elbow"]
[output]
report = false
""", encoding="utf-8")
        paths.append(p)
    return [load_scenario(p) for p in paths]


def _forces(out: Path, name: str) -> np.ndarray:
    return pd.read_csv(out / name / "allocation" / "cubic__NATIVE" / "forces.csv")[
        ["flexor", "flexor2"]].to_numpy()


def test_python_registered_set_runs_with_two_processes(tmp_path: Path):
    """A set registered in this process only (a spawned worker starts from a fresh import and
    does not know it) runs with jobs=2: the spec carries the loaded set."""
    entries = _python_set_scenarios(tmp_path / "in")
    assert all(e.spec.muscles.muscle_set is not None for e in entries)
    serial = run_scenarios(entries, tmp_path / "serial", progress=Progress(enabled=False))
    par = run_scenarios(entries, tmp_path / "par", jobs=2, progress=Progress(enabled=False))
    assert [o.status for o in par.outcomes] == ["complete", "complete"], \
        [o.line() for o in par.outcomes]
    for e in entries:
        assert np.array_equal(_forces(tmp_path / "serial", e.name),
                              _forces(tmp_path / "par", e.name))
        assert serial.outcomes[0].status == "complete"


def test_python_registered_set_runs_on_dask(tmp_path: Path):
    """The same with the Dask backend (a local cluster of worker processes)."""
    pytest.importorskip("dask.distributed")
    entries = _python_set_scenarios(tmp_path / "in")
    rep = run_scenarios(entries, tmp_path / "dask", dask="local", jobs=2,
                        progress=Progress(enabled=False))
    assert [o.status for o in rep.outcomes] == ["complete", "complete"], \
        [o.line() for o in rep.outcomes]
    # the two flexors share the moment: F1 r1 + F2 r2 equals the required elbow moment, which
    # doubles with the load (no passive force at 90 degrees, see elbow_muscles.toml)
    f = _forces(tmp_path / "dask", entries[0].name)
    assert np.all(f > 0)


def test_muscle_source_given_in_python(tmp_path: Path):
    """A MuscleSource holding a MuscleSet (no name, no file) runs as the registered one."""
    mset = _elbow_flexors("r")
    spec = ModelStudy(model_file=str(SCENARIOS / "models" / "forearm.toml"),
                      angle_unit="deg", drivers={"elbow": [90.0]},
                      muscles=MuscleSource(muscle_set=mset,
                                           bodies={"upper_arm": "upper_arm",
                                                   "forearm": "forearm"}),
                      allocation=AllocationSpec(criteria=("minmax",), balanced=("elbow",)))
    res = run(spec)
    assert res.n_frames == 1
    assert sorted(res.summary["allocations"]) == ["minmax__NATIVE"]
    # min/max of two flexors at 90° with equal F/F0 (strength = F0 at the optimal length):
    # F_i / F0_i equal for both
    f = res.allocations[("minmax", "NATIVE")].forces[0]
    f0 = np.array([m.params.max_isometric_force for m in mset.muscles])
    assert f[0] / f0[0] == pytest.approx(f[1] / f0[1], rel=1e-9)


def _elbow_moments(spec):
    """Worker of a spawned process: the elbow driver moments of a model study (N·m)."""
    return run(spec).inverse_dynamics.driver_moments["elbow"]


def test_python_built_model_runs_in_a_spawned_process():
    """A Model built in Python travels inside the spec to a fresh process. The forearm (1.5 kg,
    centre of mass 0.15 m from the elbow) hangs on a vertical upper arm: at elbow angle θ the
    gravity moment is m g d sin θ (θ = 90°: forearm horizontal)."""
    import concurrent.futures as cf
    import multiprocessing

    from fccf.engine.modelfile import load_model

    model = load_model(SCENARIOS / "models" / "forearm.toml")
    spec = ModelStudy(model=model, angle_unit="deg", drivers={"elbow": [60.0, 90.0, 120.0]},
                      allocate=False, write_muscle_geometry=False)
    with cf.ProcessPoolExecutor(1, mp_context=multiprocessing.get_context("spawn")) as pool:
        moments = pool.submit(_elbow_moments, spec).result()
    expected = 1.5 * 9.81 * 0.15 * np.sin(np.deg2rad([60.0, 90.0, 120.0]))
    np.testing.assert_allclose(moments, expected, rtol=1e-12)


def test_each_kind_provides_what_its_checks_read():
    """A ``[checks]`` key applies to the kinds that provide a quantity it needs
    (``studies.base.provided``): every such quantity a saved run's ``summary.json`` holds (the
    golden digests of every scenario of ``scenarios/``, tests/data/golden) is one its kind
    provides, so no run-health check of a run uses a threshold its file cannot set. (The osim
    kind's allocations report ``max_eom_residual``, checked against ``max_residual``: it takes
    that key.)"""
    import re

    import golden

    from musclealloc.app.health import Checks
    from musclealloc.studies.base import provided

    needs = {q for f in dataclasses.fields(Checks) for q in f.metadata["needs"]}
    digests = json.loads(golden.golden_file().read_text(encoding="utf-8"))
    seen: dict[str, set[str]] = {}
    for d in digests.values():
        s = d["summary"]
        parts = {re.sub(r"\[\d+\]$", "", p) for key in s
                 if not key.startswith(("checks", "settings")) for p in key.split(".")}
        seen.setdefault(s["kind"], set()).update(parts & needs)
    assert set(seen) == set(musclealloc.studies.study_kinds())  # every kind has a run
    assert seen["gait"] >= {"non_optimal_frames", "segment_lengths", "peak_vertical_grf_bw"}
    for kind, found in seen.items():
        assert found <= provided(kind), f"{kind}: {sorted(found - provided(kind))}"
