"""A researcher's own OpenSim files (QA round 4): variants of the shipped gait10dof18musc files,
each either handled as OpenSim handles it or refused in one line naming the file and the
element. The references are the shipped files themselves (a variant must give the same numbers
as its equivalent) and OpenSim's documented semantics (``appliesForce``, ``locked``)."""

from __future__ import annotations

import shutil
import warnings
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from fccf.bodies.osim import (
    build_fccf_model,
    inverse_dynamics_from_ik,
    read_osim,
)
from fccf.exceptions import DataError
from musclealloc.exceptions import AllocationError, MuscleError
from musclealloc.muscles.osim import read_osim_muscles
from musclealloc.studies.osim_so import build_static_optimization

DATA = Path(__file__).resolve().parents[1] / "src" / "fccf" / "data" / "opensim_gait10dof18musc"
FIX = Path(__file__).resolve().parent / "data" / "opensim"
MODEL, IK, XML = "subject01_scaled.osim", "subject01_walk_IK.mot", "subject01_walk_grf.xml"
ACTS = "gait10dof_Reserve_Actuators.xml"


@pytest.fixture
def files(tmp_path: Path) -> Path:
    shutil.copytree(DATA, tmp_path / "d")
    return tmp_path / "d"


def _edit(path: Path, old: str, new: str, count: int = 1) -> None:
    text = path.read_text()
    assert text.count(old) >= count, old
    path.write_text(text.replace(old, new, count))


def test_grf_data_must_cover_the_frames(files: Path):
    """The GRF file cut to 0.6–1.8 s while the IK runs 0–2.5 s: refused, naming the xml, the
    data file and both spans (the splines had extrapolated: −1.06e9 N·m at the ankle at t = 0,
    in a run called complete); within the GRF's span the frames run."""
    grf = files / "subject01_walk_grf.mot"
    lines = grf.read_text().splitlines()
    head = next(k for k, ln in enumerate(lines) if ln.startswith("time"))
    rows = [ln for ln in lines[head + 1:] if 0.6 <= float(ln.split("\t")[0]) <= 1.8]
    lines = [f"nRows={len(rows)}" if ln.startswith("nRows=") else ln for ln in lines[:head + 1]]
    grf.write_text("\n".join(lines + rows) + "\n")
    with pytest.raises(DataError) as err:
        inverse_dynamics_from_ik(files / MODEL, files / IK, files / XML)
    msg = str(err.value)
    assert msg.startswith(f"{files / XML}: its data file {grf} covers 0.6 to 1.8 s, the inverse "
                          "dynamics' frames -5e-07 to 2.5 s")
    # (frames before the data: OpenSim's first frame is the IK sample at or before the start)
    assert msg.endswith("(OpenSim's filtering starts at the IK sample at or before the range's "
                        "start: start it at an IK sample)")
    ok = inverse_dynamics_from_ik(files / MODEL, files / IK, files / XML, time_range=(0.7, 1.7))
    assert np.isfinite(ok.generalized_forces.to_numpy()).all()


def test_external_forces_applied_to_the_other_foot_are_refused(files: Path):
    """The ExternalLoads' ``applied_to_body`` swapped (the right plate's force on calcn_l, the
    left's on calcn_r): each force's point, the plate's centre of pressure, lies far from the
    foot it is applied to and near the other over its loaded frames (> 50 N); it had been a
    run flagged only by its reserves (70 % of the ankle moment) without the cause. Refused,
    naming the force, both bodies and both distances; the second plate alone on calcn_r (both
    forces on the right foot) is refused naming the left force; the shipped file runs."""
    _edit(files / XML, "<applied_to_body>calcn_r</applied_to_body>",
          "<applied_to_body>TMP</applied_to_body>")
    _edit(files / XML, "<applied_to_body>calcn_l</applied_to_body>",
          "<applied_to_body>calcn_r</applied_to_body>")
    both_right = (files / XML).read_text().replace("<applied_to_body>TMP</applied_to_body>",
                                                  "<applied_to_body>calcn_r</applied_to_body>")
    _edit(files / XML, "<applied_to_body>TMP</applied_to_body>",
          "<applied_to_body>calcn_l</applied_to_body>")
    with pytest.raises(DataError) as err:
        inverse_dynamics_from_ik(files / MODEL, files / IK, files / XML)
    msg = str(err.value)
    assert "\n" not in msg and msg.startswith(
        f"{files / XML}: ExternalForce 'right' is applied to 'calcn_l', but its point "
        "(ground_force_px, y) lies 0.459 m from 'calcn_l' and 0.189 m from 'calcn_r' (medians "
        "over its 95 frames with a force above 50 N): applied_to_body swapped between the sides?")
    (files / XML).write_text(both_right)
    with pytest.raises(DataError, match=r"ExternalForce 'left' is applied to 'calcn_r', but its "
                                        r"point \(1_ground_force_px, y\) lies 0\.481 m from "
                                        r"'calcn_r' and 0\.163 m from 'calcn_l'"):
        inverse_dynamics_from_ik(files / MODEL, files / IK, files / XML)
    ok = inverse_dynamics_from_ik(DATA / MODEL, DATA / IK, DATA / XML, time_range=(0.5, 0.7))
    assert np.isfinite(ok.generalized_forces.to_numpy()).all()


def test_applies_force_false_turns_a_force_off(files: Path):
    """OpenSim 4 disables a component by ``appliesForce = false``: the left foot's GRF so
    disabled gives the generalized forces of the same force disabled by ``isDisabled`` (it had
    been applied); a muscle so disabled is not read (it had been used)."""
    alt = files / "alt.xml"
    text = (files / XML).read_text()
    k = text.index('<ExternalForce name="left">')
    j = text.index("<isDisabled>false</isDisabled>", k)
    end = j + len("<isDisabled>false</isDisabled>")
    (files / XML).write_text(text[:end] + "<appliesForce>false</appliesForce>" + text[end:])
    alt.write_text(text[:j] + "<isDisabled>true</isDisabled>" + text[end:])
    a = inverse_dynamics_from_ik(files / MODEL, files / IK, files / XML, time_range=(0.5, 0.7))
    b = inverse_dynamics_from_ik(files / MODEL, files / IK, alt, time_range=(0.5, 0.7))
    on = inverse_dynamics_from_ik(DATA / MODEL, DATA / IK, DATA / XML, time_range=(0.5, 0.7))
    np.testing.assert_array_equal(a.generalized_forces.to_numpy(), b.generalized_forces.to_numpy())
    assert np.abs(a.generalized_forces.to_numpy() - on.generalized_forces.to_numpy()).max() > 1.0
    _edit(files / MODEL, '<Millard2012EquilibriumMuscle name="soleus_r">',
          '<Millard2012EquilibriumMuscle name="soleus_r"><appliesForce>false</appliesForce>')
    names = [m.name for m in read_osim_muscles(build_fccf_model(read_osim(files / MODEL)))]
    assert "soleus_r" not in names and len(names) == 17


def _lock_lumbar(files: Path) -> None:
    text = (files / MODEL).read_text()
    k = text.index('<Coordinate name="lumbar_extension"')
    j = text.index("<locked>false</locked>", k)
    (files / MODEL).write_text(text[:j] + "<locked>true</locked>" + text[j + 22:])


def test_a_locked_coordinate_follows_the_ik_in_the_inverse_dynamics(files: Path):
    """``lumbar_extension`` locked: OpenSim's InverseDynamicsTool ignores the lock and follows
    the IK file's lumbar values (``osim_locked_lumbar_id.csv``, OpenSim 4.6 on this model, 0–1
    s: ``tools/make_so_fixtures.py``); so does the package, to 1e-6 N·m in every column, with
    no warning. (It had held the coordinate at its default 0: 108 N·m off at pelvis_tilt.)"""
    _lock_lumbar(files)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        idr = inverse_dynamics_from_ik(files / MODEL, files / IK, files / XML,
                                       time_range=(0.0, 1.0))
    ours = idr.generalized_forces
    ref = pd.read_csv(FIX / "osim_locked_lumbar_id.csv")
    assert list(ours.columns) == list(ref.columns) and ours.shape == ref.shape
    np.testing.assert_allclose(ours.to_numpy(), ref.to_numpy(), rtol=0, atol=1e-6)


def test_a_locked_coordinate_has_no_equation_in_the_static_optimization(files: Path):
    """OpenSim's StaticOptimization on the locked model (``osim_locked_lumbar_so_activation.
    csv``) holds the coordinate at its default and gives it no equation: its reserve is 0 and
    the pelvis residuals are those of the default posture. The package (``mode="opensim"``,
    Σx²): the lumbar reserve 0, FX/FY/MZ within 1e-5 of OpenSim's (the rows that fix them),
    the muscles within 0.01 (IPOPT's tolerance, as on the unlocked model); a warning says the
    IK moves the held coordinate. (The package had kept the lumbar row: a reserve of up to
    67.6 N·m where OpenSim has 0.)"""
    from musclealloc.studies.osim_so import solve_static_optimization

    _lock_lumbar(files)
    with pytest.warns(UserWarning, match=r"coordinate 'lumbar_extension' is locked in model .*: "
                                         r"held at its default 0, as OpenSim's "
                                         r"StaticOptimization holds it, while the IK file's "
                                         r"column spans -?[0-9.]+ to -?[0-9.]+"):
        st = build_static_optimization(files / MODEL, files / IK, files / XML, files / ACTS,
                                       mode="opensim", time_range=(0.0, 1.0))
    res = solve_static_optimization(st, p=2.0, solver="NATIVE")
    assert set(res.status) == {"optimal"}
    ref = pd.read_csv(FIX / "osim_locked_lumbar_so_activation.csv")
    assert ref.shape[0] == res.activations.shape[0]
    x = pd.DataFrame(res.activations, columns=st.names)
    assert (ref["lumbar_extension_reserve"] == 0).all()
    assert (x["lumbar_extension_reserve"] == 0).all()
    for c in ("FX", "FY", "MZ"):
        np.testing.assert_allclose(x[c], ref[c], rtol=0, atol=1e-5)
    np.testing.assert_allclose(x[st.muscle_names], ref[st.muscle_names], rtol=0, atol=0.01)
    assert "lumbar_extension" not in [st.coordinates[k] for k in
                                      np.arange(len(st.coordinates))[
                                          st.problem.balanced_index()]]


@pytest.mark.parametrize("filter_, cutoff", [("opensim", 0.0), ("opensim", 40.0),
                                              ("fccf", 40.0)])
def test_a_cutoff_beyond_the_data_is_refused(filter_: str, cutoff: float):
    """The IK at 60 Hz: 0 Hz and 40 Hz (above Nyquist, 30 Hz) are refused for OpenSim's filter
    as for the package's (OpenSim's had run: 5156 N at the pelvis, 167 N at 6 Hz); a negative
    cut-off is OpenSim's "no filtering"."""
    with pytest.raises(DataError) as err:
        inverse_dynamics_from_ik(DATA / MODEL, DATA / IK, DATA / XML, lowpass_hz=cutoff,
                                 filter=filter_, time_range=(0.5, 0.6))
    assert f"lowpass_hz = {cutoff!r} Hz must be between 0 and the IK data's Nyquist frequency 30" \
        in str(err.value)
    a = inverse_dynamics_from_ik(DATA / MODEL, DATA / IK, DATA / XML, lowpass_hz=-1.0,
                                 time_range=(0.5, 0.6))
    b = inverse_dynamics_from_ik(DATA / MODEL, DATA / IK, DATA / XML, lowpass_hz=None,
                                 time_range=(0.5, 0.6))
    np.testing.assert_array_equal(a.generalized_forces.to_numpy(), b.generalized_forces.to_numpy())


def test_an_actuator_named_like_a_muscle_is_refused(files: Path):
    """The knee reserve renamed ``soleus_r``: refused (the outputs had held one ``soleus_r``
    column, the reserve's, and lost the muscle's activations)."""
    _edit(files / ACTS, '<CoordinateActuator name="knee_angle_r_reserve">',
          '<CoordinateActuator name="soleus_r">')
    with pytest.raises(MuscleError) as err:
        build_static_optimization(files / MODEL, files / IK, files / XML, files / ACTS,
                                  time_range=(0.5, 0.6))
    assert str(err.value).startswith(f"{files / ACTS}: actuator 'soleus_r' has the name of a "
                                     "muscle of the model ")


def test_an_actuator_repeated_in_its_file_is_named_as_such(files: Path):
    """The hip reserve renamed ``knee_angle_r_reserve``, the file's own later entry: the clash
    is with an earlier actuator of the file (it had been blamed on "a previous actuator of the
    model", which has none)."""
    _edit(files / ACTS, '<CoordinateActuator name="hip_flexion_r_reserve">',
          '<CoordinateActuator name="knee_angle_r_reserve">')
    with pytest.raises(MuscleError) as err:
        build_static_optimization(files / MODEL, files / IK, files / XML, files / ACTS,
                                  time_range=(0.5, 0.6))
    assert str(err.value) == (f"{files / ACTS}: actuator 'knee_angle_r_reserve' has the name "
                              f"of an earlier actuator of {files / ACTS}: give it another name")


def test_read_osims_result_is_named(files: Path):
    model = read_osim(files / MODEL)
    with pytest.raises(DataError, match=r"takes the \.osim path or build_fccf_model\(\.\.\.\)'s "
                                        r"result, not read_osim\(\.\.\.\)'s"):
        inverse_dynamics_from_ik(model, files / IK, files / XML)
    with pytest.raises(AllocationError, match="pass build_fccf_model"):
        build_static_optimization(model, files / IK, files / XML, files / ACTS)


def test_unmodelled_force_set_components_are_said(files: Path):
    """A SpringGeneralizedForce on the knee in the model's ForceSet: the inverse dynamics
    applies no spring, and says so (OpenSim's tool applies it: up to 121 N·m); the shipped model,
    all muscles, says nothing."""
    spring = ('<SpringGeneralizedForce name="knee_spring"><coordinate>knee_angle_r</coordinate>'
              '<stiffness>100</stiffness><rest_length>0</rest_length><viscosity>0</viscosity>'
              '</SpringGeneralizedForce>')
    text = (files / MODEL).read_text()
    k = text.index("<ForceSet")
    j = text.index("<objects>", k) + len("<objects>")
    (files / MODEL).write_text(text[:j] + spring + text[j:])
    with pytest.warns(UserWarning, match=r"the ForceSet's SpringGeneralizedForce 'knee_spring' "
                                         r"is not modelled"):
        inverse_dynamics_from_ik(files / MODEL, files / IK, files / XML, time_range=(0.5, 0.6))
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        inverse_dynamics_from_ik(DATA / MODEL, DATA / IK, DATA / XML, time_range=(0.5, 0.6))


def test_no_frame_solved_has_no_objective_total():
    """No actuators: the pelvis rows, which no muscle spans, cannot be balanced, so every Σa³
    frame is infeasible; its summary's objective_total is None (it had been 0.0)."""
    from musclealloc.studies import run
    from musclealloc.studies.osim import OsimStudy

    with pytest.warns(UserWarning, match=": no muscle or actuator acts on it"):
        r = run(OsimStudy(model_file=str(DATA / MODEL), ik_file=str(DATA / IK),
                          external_loads_file=str(DATA / XML), actuators_file=None,
                          time_range_s=(0.5, 0.6)))
    cubic = r.summary["allocations"]["cubic__NATIVE"]
    assert cubic["frames_by_status"] == {"infeasible": 7}
    assert cubic["objective_total"] is None


def _reserve_sets() -> dict[str, list]:
    import dataclasses

    from musclealloc.studies.osim_so import read_actuators

    acts = read_actuators(DATA / ACTS)
    return {
        "residuals and the lumbar reserve only":
            [a for a in acts if a.name in ("FX", "FY", "MZ", "lumbar_extension_reserve")],
        "hip_flexion_r_reserve removed": [a for a in acts if a.name != "hip_flexion_r_reserve"],
        "knee_angle_r_reserve within ±2":
            [dataclasses.replace(a, min_control=-2.0, max_control=2.0)
             if a.name == "knee_angle_r_reserve" else a for a in acts],
    }


@pytest.mark.parametrize("variant", list(_reserve_sets()))
def test_reserve_sets_the_unbounded_actuators_cannot_balance_alone(variant: str):
    """Reserve sets OpenSim solves, where the actuators with infinite bounds cannot balance
    every coordinate on their own (they had been refused, with the advice to bound them): the
    stand-in bound now comes from a feasible point of a linear program. Reference: the same
    Σx² problem in cvxpy with the infinite bounds left infinite (no stand-in) and the same
    balance band ``|χᵀx + b| <= ε`` (exact on the rows that no muscle spans, as the package
    solves them directly), Clarabel at tolerance 1e-12, to 1e-6 in every control (the interior-point
    answer's accuracy; the package's is exact)."""
    cp = pytest.importorskip("cvxpy")
    from musclealloc.allocation.core import DEFAULT_EPSILON
    from musclealloc.studies.osim_so import solve_static_optimization

    acts = _reserve_sets()[variant]
    st = build_static_optimization(DATA / MODEL, DATA / IK, DATA / XML, acts, mode="opensim",
                                   time_range=(0.5, 0.6))
    assert np.isfinite(st.bound) and st.bounds_replaced
    res = solve_static_optimization(st, p=2.0, solver="NATIVE")
    assert set(res.status) == {"optimal"}
    pr = st.problem
    lo = np.array([a.min_control if np.isfinite(a.min_control) else -np.inf for a in acts])
    hi = np.array([a.max_control if np.isfinite(a.max_control) else np.inf for a in acts])
    lo = np.concatenate([pr.activation_min[:st.n_muscles], lo])
    hi = np.concatenate([pr.activation_max[:st.n_muscles], hi])
    band = np.array(res.block_rows)  # (the rows solved directly have no band: exact)
    exact = np.setdiff1d(np.arange(pr.n_q), band)
    for k in range(pr.n_frames):
        x = cp.Variable(len(lo))
        fin_lo, fin_hi = np.isfinite(lo), np.isfinite(hi)
        r = pr.chi[k].T @ x + pr.b[k]
        cons = [cp.abs(r[band]) <= DEFAULT_EPSILON, r[exact] == 0,
                x[fin_lo] >= lo[fin_lo], x[fin_hi] <= hi[fin_hi]]
        cp.Problem(cp.Minimize(cp.sum_squares(x)), cons).solve(
            solver=cp.CLARABEL, tol_gap_abs=1e-12, tol_gap_rel=1e-12, tol_feas=1e-12)
        np.testing.assert_allclose(res.activations[k], x.value, atol=1e-6)


def test_frames_no_actuator_can_balance_are_nan_and_named():
    """No actuators file: no column acts on the pelvis coordinates, so every frame is
    infeasible; such frames are NaN everywhere, as allocate's (they had kept the other rows'
    activations, a finite objective and the residual of the unbalanced rows), and a warning
    (the console's and the report's run health: it had been a note only) names each coordinate
    no column acts on (the pelvis' three, the lumbar joint) with its peak generalized force,
    that of the inverse dynamics (no muscle spans them: τ_PE = 0 there)."""
    import warnings

    from musclealloc.studies import run
    from musclealloc.studies.osim import OsimStudy

    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        r = run(OsimStudy(model_file=str(DATA / MODEL), ik_file=str(DATA / IK),
                          external_loads_file=str(DATA / XML), actuators_file=None,
                          time_range_s=(0.5, 0.6)))
    gf = r.inverse_dynamics.generalized_forces
    for key, res in r.allocations.items():
        assert set(res.status) == {"infeasible"}, key
        assert np.isnan(res.activations).all() and np.isnan(res.objective).all()
        assert np.isnan(res.eom_residual).all()
    notes = [str(w.message) for w in caught if "no muscle or actuator acts on it" in
             str(w.message)]
    assert [n.split(":")[0] for n in notes] == ["pelvis_tilt", "pelvis_tx", "pelvis_ty",
                                                "lumbar_extension"]
    for n in notes:
        c = n.split(":")[0]
        col = f"{c}_{'force' if c in ('pelvis_tx', 'pelvis_ty') else 'moment'}"
        assert f"(peak {np.abs(gf[col]).max():.3g} N or N·m)" in n


def test_an_osim_run_with_a_locked_coordinate(files: Path):
    """The osim kind on the locked model: inverse_dynamics follows the IK file as OpenSim's
    InverseDynamicsTool (``osim_locked_lumbar_id.csv`` to 1e-6), while the static optimisation
    holds the coordinate (its reserve 0 in every criterion, as OpenSim's SO)."""
    from musclealloc.studies import run
    from musclealloc.studies.osim import OsimStudy

    _lock_lumbar(files)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # (the held coordinate's warning: tested above)
        r = run(OsimStudy(model_file=str(files / MODEL), ik_file=str(files / IK),
                          external_loads_file=str(files / XML), actuators_file=str(files / ACTS),
                          time_range_s=(0.0, 1.0)))
    ref = pd.read_csv(FIX / "osim_locked_lumbar_id.csv")
    ours = r.inverse_dynamics.generalized_forces
    np.testing.assert_allclose(ours.to_numpy(), ref.to_numpy(), rtol=0, atol=1e-6)
    for key, table in r.activations.items():
        assert (table["lumbar_extension_reserve"] == 0).all(), key


def test_minmax_refuses_actuator_bounds_it_cannot_honour():
    """min/max takes the actuators as unbounded L1 reserves: a reserve with control bounds
    [0.05, 0.1] is refused in one line (it had been put at 0 on every frame, in a complete
    run); Σx² honours the same bounds."""
    import dataclasses

    from musclealloc.studies.osim_so import read_actuators, solve_static_optimization

    acts = [dataclasses.replace(a, optimal_force=100.0, min_control=0.05, max_control=0.1)
            if a.name == "hip_flexion_r_reserve" else a for a in read_actuators(DATA / ACTS)]
    st = build_static_optimization(DATA / MODEL, DATA / IK, DATA / XML, acts,
                                   time_range=(0.5, 0.6))
    with pytest.raises(AllocationError) as err:
        solve_static_optimization(st, criterion="minmax")
    assert str(err.value) == (
        "minmax takes the actuators as unbounded reserves (an L1 penalty), so it would not "
        "honour the control bounds [0.05, 0.1] of CoordinateActuator 'hip_flexion_r_reserve': "
        "use quadratic, cubic or polynomial for this force set, or give it -Inf/Inf")
    x = solve_static_optimization(st, criterion="quadratic").activations
    j = st.names.index("hip_flexion_r_reserve")
    assert (x[:, j] >= 0.05 - 1e-12).all() and (x[:, j] <= 0.1 + 1e-12).all()


def test_a_coordinate_no_actuator_balances_is_named_not_a_stand_in_bound():
    """A reserve file without the lumbar reserve (no muscle spans the lumbar joint): every
    frame is infeasible and a note names lumbar_extension with its peak moment, that of the
    inverse dynamics (it had failed the run: "column 'FX' reached the stand-in bound 1")."""
    from musclealloc.studies.osim_so import read_actuators, solve_static_optimization

    tmp_acts = [a for a in read_actuators(DATA / ACTS) if a.name != "lumbar_extension_reserve"]

    st = build_static_optimization(DATA / MODEL, DATA / IK, DATA / XML, tmp_acts,
                                   time_range=(0.5, 0.6))
    res = solve_static_optimization(st, criterion="cubic")
    peak = np.abs(st.inverse_dynamics.generalized_forces["lumbar_extension_moment"]).max()
    assert set(res.status) == {"infeasible"} and res.unactuated == ["lumbar_extension"]
    assert res.unbalanced["lumbar_extension"] == pytest.approx(peak, rel=1e-12)


def test_muscle_types_and_numbers_it_cannot_use_are_refused(files: Path):
    """A muscle type the reader does not know is refused naming it (a Delp1990Muscle_Deprecated
    had been left out of the allocation silently); out-of-range muscle and actuator numbers are
    one line naming the file and the element (they had reached the solvers: 'SVD did not
    converge', 'A_eq must not contain inf, nan', 'a_min > a_max for muscle ...')."""
    from musclealloc.studies.osim_so import read_actuators

    text = (files / MODEL).read_text()
    k = text.index('<Millard2012EquilibriumMuscle name="tib_ant_l">')
    j = text.index("</Millard2012EquilibriumMuscle>", k)
    (files / "delp.osim").write_text(
        text[:k] + '<Delp1990Muscle_Deprecated name="tib_ant_l">'
        + text[k + len('<Millard2012EquilibriumMuscle name="tib_ant_l">'):j]
        + "</Delp1990Muscle_Deprecated>" + text[j + len("</Millard2012EquilibriumMuscle>"):])
    with pytest.raises(MuscleError, match=r"delp.osim: muscle 'tib_ant_l': type "
                                          r"Delp1990Muscle_Deprecated is not supported"):
        read_osim_muscles(build_fccf_model(read_osim(files / "delp.osim")))
    for tag, value, rule in (("optimal_fiber_length", "0", "> 0"),
                             ("max_isometric_force", "-2700", "> 0")):
        k = text.index('<Millard2012EquilibriumMuscle name="hamstrings_r">')
        i = text.index(f"<{tag}>", k)
        j = text.index(f"</{tag}>", i)
        (files / "bad.osim").write_text(text[:i] + f"<{tag}>{value}" + text[j:])
        with pytest.raises(MuscleError) as err:
            read_osim_muscles(build_fccf_model(read_osim(files / "bad.osim")))
        assert str(err.value) == (f"{files / 'bad.osim'}: muscle 'hamstrings_r': <{tag}> "
                                  f"{float(value)!r} is out of range ({rule})")
    acts = (files / ACTS).read_text()
    (files / "a1.xml").write_text(acts.replace("<optimal_force>1</optimal_force>",
                                               "<optimal_force>NaN</optimal_force>", 1))
    with pytest.raises(MuscleError, match=r"a1.xml: PointActuator 'FX': optimal_force must be "
                                          r"a number > 0, got nan"):
        read_actuators(files / "a1.xml")
    k = acts.index('<CoordinateActuator name="hip_flexion_r_reserve">')
    i = acts.index("<min_control>-Inf</min_control>", k)
    (files / "a2.xml").write_text(acts[:i] + "<min_control>1</min_control>"
                                  + acts[i + len("<min_control>-Inf</min_control>"):])
    text2 = (files / "a2.xml").read_text()
    i = text2.index("<max_control>Inf</max_control>", k)
    (files / "a2.xml").write_text(text2[:i] + "<max_control>-1</max_control>"
                                  + text2[i + len("<max_control>Inf</max_control>"):])
    with pytest.raises(MuscleError) as err:
        read_actuators(files / "a2.xml")
    assert str(err.value) == (f"{files / 'a2.xml'}: CoordinateActuator 'hip_flexion_r_reserve': "
                              "min_control 1.0 and max_control -1.0 must be min_control <= "
                              "max_control (-Inf and Inf allowed)")


def test_a_locked_muscle_spanned_coordinate_is_not_a_reserve_check(files: Path):
    """knee_angle_l locked: the SO has no equation for it, so its reserve is not checked (it had
    passed as "0 % of the peak joint moment", as if the muscles carried the knee: the lock
    does); a note says it is locked."""
    from musclealloc.studies import run
    from musclealloc.studies.osim import OsimStudy

    text = (files / MODEL).read_text()
    k = text.index('<Coordinate name="knee_angle_l"')
    j = text.index("<locked>false</locked>", k)
    (files / MODEL).write_text(text[:j] + "<locked>true</locked>" + text[j + 22:])
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        r = run(OsimStudy(model_file=str(files / MODEL), ik_file=str(files / IK),
                          external_loads_file=str(files / XML), actuators_file=str(files / ACTS),
                          time_range_s=(0.5, 0.6)))
    for key, a in r.summary["allocations"].items():
        assert "knee_angle_l" not in a["reserve_use"] and "knee_angle_r" in a["reserve_use"], key
    assert any(n.startswith("knee_angle_l: locked, held at its default with no equation")
               for n in r.summary["notes"])


def test_a_millard_min_control_below_its_minimum_activation_is_refused(files: Path):
    """OpenSim 4.6 will not load a Millard muscle whose min_control is below its
    minimum_activation ("Minimum control cannot be less than minimum activation"); the package
    had used the bound as given (0, where OpenSim's floor is 0.01)."""
    _edit(files / MODEL, '<Millard2012EquilibriumMuscle name="soleus_r">',
          '<Millard2012EquilibriumMuscle name="soleus_r"><min_control>0</min_control>')
    with pytest.raises(MuscleError) as err:
        build_static_optimization(files / MODEL, files / IK, files / XML, files / ACTS,
                                  time_range=(0.5, 0.6))
    assert str(err.value) == (f"{files / MODEL}: muscle 'soleus_r': min_control 0 is below its "
                              "minimum_activation 0.01 (OpenSim refuses such a muscle: \"Minimum "
                              "control cannot be less than minimum activation\")")


def test_a_criterion_that_cannot_take_the_force_set_fails_before_any_allocation(files: Path):
    """min/max takes the actuators as unbounded L1 reserves, so a reserve with control bounds
    ([−1, 1] on hip_flexion_r_reserve) is refused. With criteria cubic then minmax the run had
    solved cubic first and failed afterwards (nothing written either way); it now fails at once,
    naming the criterion and the actuator, before the first allocation starts."""
    from musclealloc.studies import run
    from musclealloc.studies.allocation import AllocationSpec
    from musclealloc.studies.base import StudyError
    from musclealloc.studies.osim import OsimStudy

    k = (files / ACTS).read_text().index('<CoordinateActuator name="hip_flexion_r_reserve">')
    text = (files / ACTS).read_text()
    head, tail = text[:k], text[k:]
    tail = tail.replace("<min_control>-Inf</min_control>", "<min_control>-1</min_control>", 1)
    tail = tail.replace("<max_control>Inf</max_control>", "<max_control>1</max_control>", 1)
    (files / ACTS).write_text(head + tail)
    steps: list[str] = []
    spec = OsimStudy(model_file=str(files / MODEL), ik_file=str(files / IK),
                     external_loads_file=str(files / XML), actuators_file=str(files / ACTS),
                     time_range_s=(0.5, 0.6),
                     allocation=AllocationSpec(criteria=("cubic", "minmax"), solver="NATIVE"))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        with pytest.raises(StudyError) as err:
            run(spec, progress=steps.append)
    assert "minmax/NATIVE" in str(err.value)
    assert ("would not honour the control bounds [-1, 1] of CoordinateActuator "
            "'hip_flexion_r_reserve'") in str(err.value)
    assert not [s for s in steps if s.startswith("allocation ")], steps


def _reserves_in_the_model(files: Path) -> Path:
    """The scaled model with the reserve actuators file's actuators (7 CoordinateActuators, 3
    PointActuator residuals) moved into its own ForceSet, after its muscles: a common way to
    carry reserves."""
    import xml.etree.ElementTree as ET

    acts = ET.parse(files / ACTS).getroot().find("ForceSet/objects")
    tree = ET.parse(files / MODEL)
    objects = tree.getroot().find("Model/ForceSet/objects")
    assert len(acts) == 10 and objects is not None
    objects.extend(list(acts))
    out = files / "with_reserves.osim"
    tree.write(out, encoding="UTF-8", xml_declaration=True)
    return out


def test_the_models_own_actuators_are_used_as_opensim_uses_them(files: Path):
    """Reserves carried in the model's ForceSet, no actuators file: OpenSim's StaticOptimization
    uses them (replace_force_set = false: 19 of 19 frames solved on 0.5-0.8 s), the package had
    left them out with a warning and called every frame infeasible. Now the study is the one
    of the same reserves given as a file, to the bit, and a file repeating one of them is
    refused naming the model."""
    from musclealloc.studies.osim_so import solve_static_optimization

    model = _reserves_in_the_model(files)
    span = (0.5, 0.6)
    own = build_static_optimization(model, files / IK, files / XML, None, time_range=span)
    ref = build_static_optimization(files / MODEL, files / IK, files / XML, files / ACTS,
                                    time_range=span)
    assert own.names == ref.names
    a, b = solve_static_optimization(own), solve_static_optimization(ref)
    assert set(a.status) == {"optimal"}
    np.testing.assert_array_equal(a.activations, b.activations)
    with pytest.raises(MuscleError) as err:
        build_static_optimization(model, files / IK, files / XML, files / ACTS, time_range=span)
    assert str(err.value).startswith(f"{files / ACTS}: actuator ")
    assert f"has the name of an actuator of the model's ForceSet ({model})" in str(err.value)


def _with_ik_columns(path: Path, rename: dict[str, str] | None = None,
                     extra: dict[str, float] | None = None) -> Path:
    """The IK file at ``path`` rewritten in place: columns renamed, constant columns appended
    (its nColumns kept true)."""
    lines = path.read_text().splitlines()
    head = next(k for k, ln in enumerate(lines) if ln.startswith("time"))
    labels = [(rename or {}).get(c, c) for c in lines[head].split("\t")] + list(extra or {})
    cells = "".join(f"\t{v}" for v in (extra or {}).values())
    out = [f"nColumns={len(labels)}" if ln.startswith("nColumns=") else ln
           for ln in lines[:head]]
    out += ["\t".join(labels)] + [ln + cells for ln in lines[head + 1:]]
    path.write_text("\n".join(out) + "\n")
    return path


def test_ik_columns_that_are_not_coordinates_are_said(files: Path):
    """An IK file with a typo'd column (``knee_angle_rr``) and a 3-D model's coordinate
    (``hip_adduction_r``): one warning naming the file, both columns and the model coordinate
    close to the typo (they had been ignored without a word); the forces are the shipped
    file's. ``time`` and the model's own columns are not named."""
    _with_ik_columns(files / IK, extra={"knee_angle_rr": 1.0, "hip_adduction_r": 2.0})
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        ours = inverse_dynamics_from_ik(files / MODEL, files / IK, files / XML,
                                        time_range=(0.5, 0.6))
    assert [str(w.message) for w in caught] == [
        f"{files / IK}: columns 'knee_angle_rr' (closest model coordinate 'knee_angle_r'), "
        f"'hip_adduction_r' are not coordinates of model {files / MODEL}: not used"]
    ref = inverse_dynamics_from_ik(DATA / MODEL, DATA / IK, DATA / XML, time_range=(0.5, 0.6))
    pd.testing.assert_frame_equal(ours.generalized_forces, ref.generalized_forces)
    # one column, a 3-D model's whose name is near no model coordinate (pelvis_tilt 0.82)
    one = _with_ik_columns(shutil.copy(DATA / IK, files / "one.mot"), extra={"pelvis_list": 0})
    with pytest.warns(UserWarning) as rec:
        inverse_dynamics_from_ik(files / MODEL, one, files / XML, time_range=(0.5, 0.6))
    assert [str(w.message) for w in rec] == [
        f"{one}: column 'pelvis_list' is not a coordinate of model {files / MODEL}: not used"]


def test_ik_column_warning_reaches_the_summary(files: Path, tmp_path: Path):
    """Through a run: the warning is one of summary.json's warnings, as the data layer's."""
    import json

    from musclealloc.app.runner import run_scenario
    from musclealloc.app.scenario import load_scenario

    _with_ik_columns(files / IK, extra={"knee_angle_rr": 1.0})
    scn = load_scenario(DATA.parents[3] / "scenarios" / "gait10dof18musc_walk.toml", overrides={
        "osim.ik": str(files / IK), "osim.time_range_s": [0.5, 0.6],
        "allocation.criteria": ["quadratic"], "output.report": False})
    res = run_scenario(scn, tmp_path / "out")
    assert res.status == "complete", res.message
    summary = json.loads((tmp_path / "out" / scn.name / "summary.json").read_text())
    assert f"{files / IK}: column 'knee_angle_rr' (closest model coordinate 'knee_angle_r') is " \
           f"not a coordinate of model {DATA / MODEL}: not used" in summary["warnings"]


def test_a_coordinate_missing_from_the_ik_file_is_one_line(files: Path, tmp_path: Path):
    """``knee_angle_l`` misspelt ``knee_angle_ll``: one line naming the file, the coordinate
    and the column close to it (through a run too, no traceback); two missing are listed."""
    from musclealloc.app.runner import run_scenario
    from musclealloc.app.scenario import load_scenario

    _with_ik_columns(files / IK, rename={"knee_angle_l": "knee_angle_ll"})
    with pytest.raises(DataError) as err:
        inverse_dynamics_from_ik(files / MODEL, files / IK, files / XML)
    msg = (f"{files / IK}: coordinate 'knee_angle_l' of model {files / MODEL} is missing; the "
           "file has 'knee_angle_ll': every unlocked coordinate of the model needs its column")
    assert str(err.value) == msg
    scn = load_scenario(DATA.parents[3] / "scenarios" / "gait10dof18musc_walk.toml", overrides={
        "osim.ik": str(files / IK), "osim.model": str(files / MODEL), "output.report": False})
    res = run_scenario(scn, tmp_path / "out")
    assert res.status == "failed" and "\n" not in res.message
    assert res.message.endswith(f"cannot build the static optimisation: DataError: {msg}")
    _with_ik_columns(files / IK, rename={"hip_flexion_r": "hip_r"})
    with pytest.raises(DataError) as err:
        inverse_dynamics_from_ik(files / MODEL, files / IK, files / XML)
    assert str(err.value) == (
        f"{files / IK}: coordinate 'hip_flexion_r' of model {files / MODEL} is missing "
        "(missing: hip_flexion_r, knee_angle_l): every unlocked coordinate of the model needs "
        "its column")


def test_the_lab_ik_mot_reader_checks_the_columns_alike(files: Path):
    """:func:`fccf.bodies.modelik.coordinates_from_ik_mot` (lab gait, ``kinematics =
    "ik_mot"``): the same warning and the same error as the osim inverse dynamics."""
    from fccf.bodies.modelik import ModelKinematics, coordinates_from_ik_mot

    mk = ModelKinematics.from_osim(files / MODEL)
    _with_ik_columns(files / IK, extra={"knee_angle_rr": 1.0})
    with pytest.warns(UserWarning) as rec:
        coordinates_from_ik_mot(files / IK, mk)
    assert [str(w.message) for w in rec] == [
        f"{files / IK}: column 'knee_angle_rr' (closest model coordinate 'knee_angle_r') is not "
        f"a coordinate of model {files / MODEL}: not used"]
    _with_ik_columns(files / IK, rename={"knee_angle_r": "knee_angle_x"})  # (rr the closer)
    with pytest.raises(DataError, match=r"coordinate 'knee_angle_r' of model .* is missing; the "
                                        r"file has 'knee_angle_rr': every unlocked"):
        coordinates_from_ik_mot(files / IK, mk)


def test_a_fibre_stretched_beyond_its_range_is_a_warning_in_osim(files: Path):
    """soleus_r's optimal fibre length written 10 times too short (0.00503 m for 0.0503): its
    fibre, sqrt((L − l_ts)² + (l_o sin α_o)²) with the rigid tendon, is ~10 optimal lengths
    in every frame; the warning names it with its largest stretch and that frame's MTU length
    L, which give the stretch back by that formula (l_ts 0.25144 m, α_o 0.43633 rad). The
    shipped model gives no such warning."""
    import math
    import re

    with warnings.catch_warnings():
        warnings.simplefilter("error", UserWarning)
        warnings.filterwarnings("ignore", message="(?!.*optimal lengths)")
        build_static_optimization(DATA / MODEL, DATA / IK, DATA / XML, DATA / ACTS,
                                  time_range=(0.5, 0.7))
    _edit(files / MODEL, "<optimal_fiber_length>0.050288844245806</optimal_fiber_length>",
          "<optimal_fiber_length>0.0050288844245806</optimal_fiber_length>")
    with pytest.warns(UserWarning, match="soleus_r") as got:
        build_static_optimization(files / MODEL, files / IK, files / XML, files / ACTS)
    msg = next(str(w.message) for w in got if "optimal lengths" in str(w.message))
    m = re.match(r"muscle 'soleus_r': fibre up to ([0-9.]+) optimal lengths in 151 frame\(s\) "
                 r"\(MTU length ([0-9.]+) m against l_o \+ l_ts = ([0-9.]+) m\)", msg)
    assert m, msg
    stretch, L = float(m.group(1)), float(m.group(2))
    lo, lts = 0.0050288844245806, 0.25144422122902998
    want = math.hypot(L - lts, lo * math.sin(0.43633231)) / lo
    assert stretch == pytest.approx(want, rel=2e-3)  # (the message's 4 digits)
    assert float(m.group(3)) == pytest.approx(lo + lts, abs=1e-4)
