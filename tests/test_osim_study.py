"""Static optimisation of gait10dof18musc (:mod:`musclealloc.studies.osim_so`) against OpenSim 4.6.

References: OpenSim's default Millard2012 curves (``calcValue`` on a grid) and its
StaticOptimization on the shipped subject01 walk, 0–2.5 s, 151 frames, p = 2 and p = 3 (as
shipped, and with the residuals rescaled), fixtures ``tests/data/opensim/so_opensim_*`` and
``millard_curves.csv`` by ``tools/make_so_fixtures.py``. Closed forms for the curves' knots, the
actuators' generalized forces and the determined residuals.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from fccf.bodies.osim import build_fccf_model, read_osim
from fccf.motion.io import read_sto
from musclealloc.exceptions import MuscleError
from musclealloc.muscles.millard import (
    MILLARD2012,
    active_force_length_curve,
    corner_control_points,
    fiber_force_length_curve,
)
from musclealloc.studies.osim_so import (
    actuator_generalized_forces,
    build_static_optimization,
    planar_actuators,
    read_actuators,
    solve_static_optimization,
    write_static_optimization,
)

DATA = Path(__file__).resolve().parents[1] / "src" / "fccf" / "data" / "opensim_gait10dof18musc"
FIX = Path(__file__).parent / "data" / "opensim"
MODEL, IK = DATA / "subject01_scaled.osim", DATA / "subject01_walk_IK.mot"
GRF, RESERVES = DATA / "subject01_walk_grf.xml", DATA / "gait10dof_Reserve_Actuators.xml"


@pytest.fixture(scope="module")
def study():
    return build_static_optimization(MODEL, IK, GRF, RESERVES, mode="opensim",
                                     time_range=(0.0, 2.5))


@pytest.fixture(scope="module")
def solved(study):
    return {p: solve_static_optimization(study, p=p) for p in (2.0, 3.0)}


def _opensim(name: str) -> pd.DataFrame:
    return pd.read_csv(FIX / name)


# ------------------------------------------------------------------------------- curves
def test_millard_curves_equal_opensim():
    """Target 1e-6 over the domains (fibre length 0.3-2.0 l_o, velocity -1.1..1.1 v_max, i.e.
    beyond the Bézier knots into the linear extrapolations); measured ~4e-14."""
    ref = pd.read_csv(FIX / "millard_curves.csv")
    x, v = ref["lm_norm"].to_numpy(), ref["vm_norm"].to_numpy()
    assert np.abs(MILLARD2012.active_force_length(x) - ref["active_force_length"]).max() < 1e-9
    assert np.abs(MILLARD2012.passive_force_length(x) - ref["passive_force_length"]).max() < 1e-9
    assert np.abs(MILLARD2012.force_velocity(v) - ref["force_velocity"]).max() < 1e-9
    fl0 = active_force_length_curve(minimum_value=0.0)
    assert np.abs(fl0(x) - ref["active_force_length_min0"]).max() < 1e-9


def test_millard_curves_at_their_knots():
    """The curves pass through their defining points: f_L(1) = 1 (plateau), f_L = minimum
    value below 0.4441 and above 1.8123; f_V(-1) = 0, f_V(0) = 1, f_V(1) = 1.4 with slope 5 at
    0; f_PE(1) = 0, f_PE(1.7) = 1 and slope 2/0.7 beyond."""
    m = MILLARD2012
    np.testing.assert_allclose(m.active_force_length([1.0, 0.3, 0.4441, 1.8123, 2.0]),
                               [1.0, 0.1, 0.1, 0.1, 0.1], atol=1e-12)
    np.testing.assert_allclose(m.force_velocity([-1.0, 0.0, 1.0]), [0.0, 1.0, 1.4], atol=1e-12)
    h = 1e-6
    slope = (m.force_velocity(h) - m.force_velocity(-h)) / (2 * h)
    assert abs(slope - 5.0) < 1e-5
    np.testing.assert_allclose(m.passive_force_length([0.5, 1.0, 1.7]), [0, 0, 1], atol=1e-12)
    assert abs(m.passive_force_length(1.8) - (1 + 0.1 * 2 / 0.7)) < 1e-12
    with pytest.raises(MuscleError, match="curviness"):
        fiber_force_length_curve(stiffness_at_low_force=0.2, stiffness_at_one_norm_force=3,
                                 curviness=1.5)


def test_corner_control_points_hand_case():
    """(0,0) slope 0 to (1,1) slope 2: the slope lines y = 0 and y = 2x - 1 meet at (0.5, 0);
    with c = 0.5 the inner points are halfway to the corner: (0.25, 0) and (0.75, 0.5)."""
    x, y = corner_control_points(0, 0, 0, 1, 1, 2, 0.5)
    np.testing.assert_allclose(x, [0, 0.25, 0.25, 0.75, 0.75, 1])
    np.testing.assert_allclose(y, [0, 0, 0, 0.5, 0.5, 1])


# ------------------------------------------------------------------------------- actuators
def test_read_reserve_actuators():
    acts = read_actuators(RESERVES)
    assert [a.name for a in acts] == ["FX", "FY", "MZ", "hip_flexion_r_reserve",
                                      "knee_angle_r_reserve", "ankle_angle_r_reserve",
                                      "hip_flexion_l_reserve", "knee_angle_l_reserve",
                                      "ankle_angle_l_reserve", "lumbar_extension_reserve"]
    assert [a.optimal_force for a in acts[:3]] == [1.0, 2.0, 1.0]
    assert all(a.min_control == -np.inf and a.max_control == np.inf for a in acts)


def test_actuator_generalized_forces_closed_form():
    """FX (global x at pelvis point (-0.034, 0)): 1 on pelvis_tx, 0 on ty, on tilt the point's
    -(R p)_y = 0.034 sin θ; FY (optimal 2): 2 on ty, 2 (R p)_x = -0.068 cos θ on tilt; MZ: 1 on
    tilt; a CoordinateActuator: 1 on its coordinate only."""
    fm = build_fccf_model(read_osim(MODEL))
    acts = read_actuators(RESERVES)
    th = np.array([0.0, 0.3, -0.5])
    vals = {c: np.zeros(3) for c in fm.coordinate_names}
    vals["pelvis_tilt"] = th
    vals["hip_flexion_r"] = np.array([0.2, 0.4, -0.1])
    coords = list(fm.tree_coordinates)
    g = actuator_generalized_forces(fm, acts, vals, coords)
    i = {c: coords.index(c) for c in coords}
    np.testing.assert_allclose(g[:, 0, i["pelvis_tx"]], 1.0, atol=1e-9)
    np.testing.assert_allclose(g[:, 0, i["pelvis_ty"]], 0.0, atol=1e-9)
    np.testing.assert_allclose(g[:, 0, i["pelvis_tilt"]], 0.034 * np.sin(th), atol=1e-9)
    np.testing.assert_allclose(g[:, 1, i["pelvis_ty"]], 2.0, atol=1e-9)
    np.testing.assert_allclose(g[:, 1, i["pelvis_tilt"]], -0.068 * np.cos(th), atol=1e-9)
    np.testing.assert_allclose(g[:, 2, i["pelvis_tilt"]], 1.0, atol=1e-9)
    np.testing.assert_allclose(np.delete(g[:, 2], i["pelvis_tilt"], axis=1), 0.0, atol=1e-9)
    e = np.zeros(len(coords))
    e[i["hip_flexion_r"]] = 1.0
    np.testing.assert_allclose(g[:, 3], np.broadcast_to(e, (3, len(coords))), atol=0)


def test_bad_force_set(tmp_path):
    bad = tmp_path / "bad.xml"
    bad.write_text("<OpenSimDocument><ForceSet><objects><PathSpring name='s'/></objects>"
                   "</ForceSet></OpenSimDocument>")
    with pytest.raises(MuscleError, match=r"bad.xml: PathSpring 's': unsupported force type"):
        read_actuators(bad)
    bad.write_text("<OpenSimDocument><ForceSet><objects><CoordinateActuator name='c'>"
                   "<coordinate>nope</coordinate></CoordinateActuator></objects></ForceSet>"
                   "</OpenSimDocument>")
    fm = build_fccf_model(read_osim(MODEL))
    with pytest.raises(MuscleError, match=r"CoordinateActuator 'c': coordinate 'nope'"):
        actuator_generalized_forces(fm, read_actuators(bad), {"pelvis_tx": np.zeros(1)},
                                    list(fm.tree_coordinates), str(bad))
    bad.write_text("<OpenSimDocument><ForceSet><objects><TorqueActuator name='t'>"
                   "<bodyA>pelvis</bodyA><axis>1 0 0</axis></TorqueActuator></objects>"
                   "</ForceSet></OpenSimDocument>")
    with pytest.raises(MuscleError, match=r"bad.xml: TorqueActuator 't': axis .* not along z"):
        planar_actuators(fm, read_actuators(bad), str(bad))  # (a planar model: refused)


# ------------------------------------------------------------------------------- vs OpenSim
def test_muscle_force_per_activation_equals_opensim(study):
    """OpenSim's force.sto / activation.sto per muscle and frame is its optimal force
    calcInextensibleTendonActiveFiberForce(s, 1): ours within 1e-6 relative (the .sto's 8
    decimals of activations near 0.01 limit it to ~5e-7)."""
    act = _opensim("so_opensim_p2_activation.csv")
    frc = _opensim("so_opensim_p2_force.csv")
    names = study.muscle_names
    ratio = frc[names].to_numpy() / act[names].to_numpy()
    np.testing.assert_allclose(act["time"], study.time, rtol=0, atol=1e-12)
    rel = np.abs(study.f_active / ratio - 1.0)
    assert rel.max() < 1e-6


def test_p2_activations_within_001_of_opensim(study, solved):
    res = solved[2.0]
    assert res.activations.shape == (151, 28)
    assert np.all(res.status == "optimal")
    ref = _opensim("so_opensim_p2_activation.csv")[study.names].to_numpy()
    diff = np.abs(res.activations - ref)
    assert diff[:, :18].max() < 0.01  # measured 0.0051
    assert diff[:, 18:].max() < 0.01  # reserves and residuals, measured 3e-4
    # OpenSim stopped at its tolerance 1e-4; ours is the optimum: never a higher cost
    obj_os = (np.abs(ref) ** 2).sum(axis=1)
    assert np.all(res.objective <= obj_os + 1e-9)


def test_p3_solved_on_every_frame(study, solved):
    """OpenSim fails 96 of the 151 frames at p = 3 (IPOPT: restoration failed / maximum
    iterations); the package solves all, balanced to epsilon, and agrees with OpenSim's
    converged frames."""
    res = solved[3.0]
    assert np.all(res.status == "optimal")
    assert res.eom_residual.max() <= 1.01e-4
    runs = json.loads((FIX / "so_opensim_runs.json").read_text())["p=3"]
    assert runs["failed"] >= 90
    ref = _opensim("so_opensim_p3_activation.csv")
    failed = np.isin(np.round(ref["time"].to_numpy(), 6), np.round(runs["failed_times_s"], 6))
    diff = np.abs(res.activations - ref[study.names].to_numpy())
    assert diff[~failed, :18].max() < 0.02  # measured 0.011
    assert np.all(res.activations[:, :18] >= 0.01 - 1e-9)
    assert np.all(res.activations[:, :18] <= 1.0 + 1e-9)


def test_p3_equals_opensim_with_rescaled_residuals(study, solved):
    """The reason OpenSim fails at p = 3: with FX, FY, MZ and the lumbar reserve at optimal
    force 1000 (their forces are fixed by their own rows, so the muscles' problem is unchanged)
    OpenSim converges on all 151 frames; the package's p = 3 activations agree with that run on
    every frame."""
    runs = json.loads((FIX / "so_opensim_runs.json").read_text())
    assert runs["p=3 residuals and lumbar reserve at optimal force 1000"]["failed"] == 0
    ref = _opensim("so_opensim_p3_strong_residuals_activation.csv")
    a = solved[3.0].activations
    cols = [j for j, n in enumerate(study.names)
            if n not in ("FX", "FY", "MZ", "lumbar_extension_reserve")]
    diff = np.abs(a[:, cols] - ref[[study.names[j] for j in cols]].to_numpy())
    assert diff.max() < 0.02  # measured 0.011


def test_determined_columns_closed_form(study, solved):
    """No muscle acts on the pelvis coordinates or on lumbar_extension: FX = τ(pelvis_tx),
    FY = τ(pelvis_ty)/2, the lumbar reserve = τ(lumbar_extension), for every exponent."""
    tau = study.inverse_dynamics.generalized_forces
    for res in solved.values():
        assert set(res.determined) == {"FX", "FY", "MZ", "lumbar_extension_reserve"}
        a = res.activations
        np.testing.assert_allclose(a[:, study.names.index("FX")], tau["pelvis_tx_force"],
                                   atol=1e-9)
        np.testing.assert_allclose(a[:, study.names.index("FY")], tau["pelvis_ty_force"] / 2,
                                   atol=1e-9)
        np.testing.assert_allclose(a[:, study.names.index("lumbar_extension_reserve")],
                                   tau["lumbar_extension_moment"], atol=1e-9)


def test_package_mode_keeps_passive_force():
    """mode='package': F = a f_ce + f_pe balances the joints with the passive force included
    (Σ_m r F + reserves = τ_ID within epsilon), and the passive force is not zero."""
    st = build_static_optimization(MODEL, IK, GRF, RESERVES, time_range=(0.0, 2.5))
    assert st.mode == "package" and st.f_passive.max() > 10.0
    res = solve_static_optimization(st, p=2.0)
    assert np.all(res.status == "optimal")
    pr = st.problem
    forces = res.activations * pr.f_ce + pr.f_pe
    unit = pr.chi / np.where(pr.f_ce > 0, pr.f_ce, 1.0)[:, :, None]
    tau = np.einsum("njk,nj->nk", unit, forces)
    assert np.abs(tau - st.tau).max() < 2e-4


def test_outputs_with_opensim_names(study, solved, tmp_path):
    out = write_static_optimization(study, solved[2.0], tmp_path, name="subject01")
    act = pd.read_csv(tmp_path / "activations.csv")
    assert list(act.columns) == ["time_s"] + study.names
    sto = read_sto(tmp_path / "subject01_StaticOptimization_activation.sto")
    assert list(sto.columns) == ["time"] + study.names
    np.testing.assert_allclose(sto[study.names].to_numpy(), solved[2.0].activations, rtol=1e-12)
    frc = read_sto(tmp_path / "subject01_StaticOptimization_force.sto")
    ref = _opensim("so_opensim_p2_force.csv")
    # muscles' forces as OpenSim's (a f_opt): within 0.01 F0 given the activations' agreement
    f0 = study.problem.f0[:18]
    assert (np.abs(frc[study.muscle_names].to_numpy() - ref[study.muscle_names].to_numpy())
            / f0).max() < 0.01
    assert out.paths["force_sto"].name == "subject01_StaticOptimization_force.sto"


@pytest.mark.opensim
def test_opensim_loads_the_sto(study, solved, tmp_path):
    osim = pytest.importorskip("opensim")
    write_static_optimization(study, solved[2.0], tmp_path, name="subject01")
    s = osim.Storage(str(tmp_path / "subject01_StaticOptimization_activation.sto"))
    labels = s.getColumnLabels()
    assert [labels.get(i) for i in range(labels.getSize())] == ["time"] + study.names
    assert s.getSize() == 151


# ----------------------------------------------------------------------------- Thelen, DeGroote
ONE = FIX / "osim_one_muscle.osim"


def _one_muscle():
    from musclealloc.muscles.osim import read_osim_muscles
    from musclealloc.studies.osim_so import muscle_settings

    fm = build_fccf_model(read_osim(ONE))
    return read_osim_muscles(fm), muscle_settings(fm)


def test_thelen_and_degroote_curves_equal_opensim():
    """The four muscles of ``osim_one_muscle.osim`` (Thelen2003 and DeGrooteFregly2016, default
    and non-default curve properties, read from the file OpenSim wrote): active force-length,
    passive and force-velocity curves against OpenSim 4.6's own evaluations (fixture
    ``osim_muscle_curves.csv`` by ``benchmarks/opensim_same_work.py``, l̃ 0.3-1.9, ṽ ±1.2):
    target 1e-6, measured 8e-14 (curves) and 7e-12 (Thelen's force-velocity, which OpenSim
    inverts by Newton's method to 1e-6 in ṽ)."""
    muscles, settings = _one_muscle()
    assert [s.type for s in settings] == ["Thelen2003Muscle"] * 2 + \
        ["DeGrooteFregly2016Muscle"] * 2
    assert [s.min_control for s in settings] == [0.01, 0.01, 0.0, 0.0]
    ref = pd.read_csv(FIX / "osim_muscle_curves.csv")
    for m, s in zip(muscles, settings, strict=True):
        cv = s.curves
        for curve, fn in (("active", cv.active_force_length),
                          ("passive", cv.passive_force_length),
                          ("velocity", cv.force_velocity)):
            r = ref[(ref["muscle"] == m.name) & (ref["curve"] == curve)]
            assert len(r) > 80
            np.testing.assert_allclose(fn(r["x"].to_numpy()), r["value"], rtol=0, atol=1e-9,
                                       err_msg=f"{m.name} {curve}")


def test_a_degroote_muscle_with_an_optimal_force_is_refused(tmp_path: Path):
    """OpenSim 4.6 will not load a DeGrooteFregly2016Muscle with an ``<optimal_force>`` element,
    even one of 1 ("The optimal_force property is ignored for this Force; use
    max_isometric_force instead", checked by loading such a file in OpenSim); the package had
    read the model."""
    from musclealloc.studies.osim_so import muscle_settings

    text = ONE.read_text()
    tag = '<DeGrooteFregly2016Muscle name="degroote_custom">'
    bad = tmp_path / "one.osim"
    bad.write_text(text.replace(tag, tag + "<optimal_force>1</optimal_force>"))
    with pytest.raises(MuscleError) as err:
        muscle_settings(build_fccf_model(read_osim(bad)))
    assert str(err.value).startswith(f"{bad}: muscle 'degroote_custom': a "
                                     "DeGrooteFregly2016Muscle takes no <optimal_force>")


def test_thelen_and_degroote_force_per_activation_equals_opensim():
    """``muscle_forces(mode="opensim")`` against OpenSim's
    ``calcInextensibleTendonActiveFiberForce(s, 1)`` (what its StaticOptimization multiplies by
    the activation) at 23 path lengths × 13 lengthening speeds (0.2-0.42 m, ±1.2 m/s): fixture
    ``osim_one_muscle_forces.csv``; measured 1.4e-9 N of F0 = 1000 N. It keeps DeGroote's
    negative force of fast shortening (f_V < 0 beyond ṽ = −1), as OpenSim does."""
    from musclealloc.studies.osim_so import muscle_forces

    muscles, settings = _one_muscle()
    ref = pd.read_csv(FIX / "osim_one_muscle_forces.csv")
    for j, m in enumerate(muscles):
        r = ref[ref["muscle"] == m.name]
        L = np.repeat(r["length"].to_numpy()[:, None], len(muscles), axis=1)
        V = np.repeat(r["speed"].to_numpy()[:, None], len(muscles), axis=1)
        f_act, f_pas, *_ = muscle_forces(settings, muscles, L, V, mode="opensim")
        np.testing.assert_allclose(f_act[:, j], r["force"], rtol=0, atol=1e-6, err_msg=m.name)
        assert np.all(f_pas == 0.0)
    assert ref["force"].min() < -50.0  # DeGroote at ṽ < −1


def test_thelen_and_degroote_by_hand():
    """Thelen: f_L(1) = 1, f_V(0) = 1, f_V(−(0.25 + 0.75 a)) = 0 (the concentric asymptote),
    f_V(ṽ) = (k + ṽ)/(k − ṽ/A_f) when shortening (a = 1: k = 1; ṽ = −0.5, A_f = 0.25 → 1/6),
    passive 1 at l̃ = 1 + ε₀ and 0 below 1. DeGroote: f_V(−1) = 0, f_V(0) = 1 (OpenSim chose
    d₁, d₄ for it), f_PE = 1 at l̃ = 1 + ε₀ and 0 at l̃ = 0.2 (its offset)."""
    from musclealloc.muscles.osim_curves import DeGrooteFregly2016Curves, Thelen2003Curves

    th = Thelen2003Curves()
    assert th.active_force_length(1.0) == 1.0
    assert th.force_velocity(0.0) == pytest.approx(1.0, abs=1e-15)
    assert th.force_velocity(-1.0) == pytest.approx(0.0, abs=1e-15)
    assert th.force_velocity(-0.4, activation=0.2) == pytest.approx(0.0, abs=1e-15)
    assert th.force_velocity(-0.5) == pytest.approx(0.5 / 3.0, rel=1e-14)
    assert th.passive_force_length(1.6) == pytest.approx(1.0, rel=1e-14)
    assert th.passive_force_length(0.9) == 0.0
    dg = DeGrooteFregly2016Curves()
    assert dg.force_velocity(-1.0) == pytest.approx(0.0, abs=1e-12)
    assert dg.force_velocity(0.0) == pytest.approx(1.0, abs=1e-12)
    assert dg.passive_force_length(1.6) == pytest.approx(1.0, rel=1e-14)
    assert dg.passive_force_length(0.2) == pytest.approx(0.0, abs=1e-15)


def test_a_model_without_muscles_has_empty_paths():
    """A double pendulum without muscles (as OpenSim's DoublePendulum model): its paths are
    empty arrays of the frames' length, not a numpy broadcast error."""
    import osim_synth as syn

    from fccf.bodies.osim import parse_osim
    from musclealloc.muscles.osim import OsimMusclePaths

    doc = syn.document([syn.body("a"), syn.body("b")],
                       [syn.pin("p1", "ground", "a", "q1"), syn.pin("p2", "a", "b", "q2")])
    paths = OsimMusclePaths(build_fccf_model(parse_osim(doc)))
    q = {"q1": np.zeros(3), "q2": np.ones(3)}
    assert paths.lengths(q).shape == (3, 0)
    assert paths.moment_arms(q).shape == (3, 0, 2)


def test_a_damped_millard_fibres_active_floor_is_zero_as_opensim_makes_it(tmp_path: Path):
    """OpenSim 4.6 sets a Millard2012 muscle's active force-length ``minimum_value`` to 0 when
    its ``fiber_damping`` is > 0 (the default 0.1), whatever the file says: gait10dof18musc
    with soleus_r's floor written 0.1 reads back 0.0 in OpenSim (checked by loading it). The
    package had kept 0.1 (f_L 0.1 instead of 0 at l̃ = 0.3, 19 % high at 0.5); with the damping
    0 the floor stays 0.1, as in OpenSim."""
    from musclealloc.muscles.osim import read_osim_muscles
    from musclealloc.studies.osim_so import muscle_settings

    text = (DATA / "gait10dof18musc.osim").read_text()
    i = text.index('name="soleus_r"')
    j = text.index("<minimum_value>", i)
    k = text.index("</minimum_value>", j)
    text = text[:j] + "<minimum_value>0.1" + text[k:]
    for damping, floor in (("0.1", 0.0), ("0", 0.1)):
        tag = '<Millard2012EquilibriumMuscle name="soleus_r">'
        path = tmp_path / f"g_{damping}.osim"
        path.write_text(text.replace(tag, tag + f"<fiber_damping>{damping}</fiber_damping>"))
        fm = build_fccf_model(read_osim(path))
        names = [m.name for m in read_osim_muscles(fm)]
        sol = muscle_settings(fm)[names.index("soleus_r")]
        assert float(sol.curves.active_force_length(np.array([0.3]))[0]) == pytest.approx(
            floor, abs=1e-12)


_OLD_SET = """<?xml version="1.0" encoding="UTF-8"?>
<ActuatorSet name="old">
  <defaults>
    <Force name="default"><optimal_force> 1000.0 </optimal_force></Force>
    <GeneralizedForce name="default"><optimal_force> 300.0 </optimal_force></GeneralizedForce>
  </defaults>
  <objects>
    <Force name="FX"><optimal_force> 5.0 </optimal_force><body_A> ground </body_A>
      <point_A> 0 0 0 </point_A><direction_A> -1.0 0.0 0.0 </direction_A>
      <body_B> pelvis </body_B><point_B> -0.07 0.01 0.0 </point_B></Force>
    <Torque name="MZ"><optimal_force> 2.0 </optimal_force><body_A> ground </body_A>
      <direction_A> 0.0 0.0 -1.0 </direction_A><body_B> pelvis </body_B></Torque>
    <GeneralizedForce name="hip_flexion_r"><coordinate> hip_flexion_r </coordinate>
    </GeneralizedForce>
  </objects>
</ActuatorSet>
"""


def test_an_opensim_1_actuator_set_is_read_as_opensim_4_converts_it(tmp_path):
    """Hamner's ``Actuators_RRA.xml`` format (OpenSim 1.x ``<ActuatorSet>``): a Force from the
    ground on the pelvis is a PointActuator on the pelvis at point_B along −direction_A in
    ground axes, a Torque a TorqueActuator on the pelvis against the ground about −direction_A,
    a GeneralizedForce a CoordinateActuator (its optimal force left out: 1, as OpenSim 4 reads
    it, not the ``<defaults>`` entry's 300, with a warning saying so); controls unbounded (what
    OpenSim 4.6 reads from it: the next test). A Force from another body than the ground is
    refused. It had been "no <ForceSet><objects>"."""
    path = tmp_path / "old.xml"
    path.write_text(_OLD_SET)
    with pytest.warns(UserWarning, match=r"old.xml: an OpenSim 1.x ActuatorSet: hip_flexion_r "
                      r"\(GeneralizedForce default 300\) without an optimal_force take 1 N or "
                      r"N·m, as OpenSim 4 reads them, not the <defaults> entry's"):
        fx, mz, hip = read_actuators(path)
    assert (fx.kind, fx.body, fx.point, fx.direction, fx.force_is_global, fx.point_is_global,
            fx.optimal_force) == ("PointActuator", "pelvis", (-0.07, 0.01, 0.0),
                                  (1.0, -0.0, -0.0), True, False, 5.0)
    assert (mz.kind, mz.body, mz.body_b, mz.axis, mz.torque_is_global, mz.optimal_force) == (
        "TorqueActuator", "pelvis", "ground", (-0.0, -0.0, 1.0), True, 2.0)
    assert (hip.kind, hip.coordinate, hip.optimal_force) == ("CoordinateActuator",
                                                            "hip_flexion_r", 1.0)
    assert all(a.min_control == -np.inf and a.max_control == np.inf for a in (fx, mz, hip))
    path.write_text(_OLD_SET.replace("<body_A> ground </body_A>\n      <point_A>",
                                     "<body_A> torso </body_A>\n      <point_A>"))
    with pytest.raises(MuscleError, match=r"old.xml: Force 'FX': body_A 'torso' and body_B "
                                          r"'pelvis': only a force or torque from the ground"):
        read_actuators(path)


@pytest.mark.opensim
def test_the_opensim_1_actuator_set_equals_opensims_reading(tmp_path):
    """OpenSim 4.6's ``ForceSet(file)`` on the same file: the same actuators, bodies, points,
    directions, frames, optimal forces and control bounds."""
    osim = pytest.importorskip("opensim")
    path = tmp_path / "old.xml"
    path.write_text(_OLD_SET)
    fs = osim.ForceSet(str(path))
    with pytest.warns(UserWarning, match="not the <defaults> entry's"):
        ours = read_actuators(path)
    assert [fs.get(i).getName() for i in range(fs.getSize())] == [a.name for a in ours]
    fx, mz, hip = ours
    pa = osim.PointActuator.safeDownCast(fs.get("FX"))
    assert (pa.get_body(), tuple(pa.get_point().to_numpy()), tuple(pa.get_direction().to_numpy()),
            pa.get_force_is_global(), pa.get_point_is_global(), pa.get_optimal_force()) == (
        fx.body, fx.point, fx.direction, fx.force_is_global, fx.point_is_global,
        fx.optimal_force)
    ta = osim.TorqueActuator.safeDownCast(fs.get("MZ"))
    assert (ta.get_bodyA(), ta.get_bodyB(), tuple(ta.get_axis().to_numpy()),
            ta.get_torque_is_global(), ta.get_optimal_force()) == (
        mz.body, mz.body_b, mz.axis, mz.torque_is_global, mz.optimal_force)
    ca = osim.CoordinateActuator.safeDownCast(fs.get("hip_flexion_r"))
    assert (ca.get_coordinate(), ca.get_optimal_force()) == (hip.coordinate, hip.optimal_force)
    for a, f in zip(ours, (pa, ta, ca), strict=True):
        assert (f.get_min_control(), f.get_max_control()) == (a.min_control, a.max_control)


_DEFAULTED_SET = """<?xml version="1.0" encoding="UTF-8" ?>
<OpenSimDocument Version="40000"><ForceSet name="reserves"><defaults>
<CoordinateActuator name="default"><optimal_force>300</optimal_force><min_control>-5</min_control>
</CoordinateActuator></defaults><objects>
<CoordinateActuator name="hip_reserve"><coordinate>hip_flexion_r</coordinate></CoordinateActuator>
<CoordinateActuator name="knee_reserve"><coordinate>knee_angle_r</coordinate>
<optimal_force>50</optimal_force></CoordinateActuator>
</objects></ForceSet></OpenSimDocument>
"""


def test_an_actuator_files_defaults_fill_what_an_actuator_leaves_out(tmp_path):
    """An OpenSim 4 force-set file's ``<defaults>``: an actuator that leaves its optimal force
    and min_control out takes 300 and −5 there; one that gives its optimal force keeps it (50)
    and takes the min_control."""
    path = tmp_path / "reserves.xml"
    path.write_text(_DEFAULTED_SET)
    hip, knee = read_actuators(path)
    assert (hip.optimal_force, hip.min_control, knee.optimal_force, knee.min_control) == (
        300.0, -5.0, 50.0, -5.0)


@pytest.mark.opensim
def test_live_opensim_reads_an_actuator_files_defaults_alike(tmp_path):
    """OpenSim 4.6's ``ForceSet(file)`` on it, in a process of its own (OpenSim keeps a file's
    default objects for the rest of its process)."""
    import osim_synth as syn

    pytest.importorskip("opensim")
    path = tmp_path / "reserves.xml"
    path.write_text(_DEFAULTED_SET)
    code = (f"fs = o.ForceSet({str(path)!r}); "
            "a = [o.CoordinateActuator.safeDownCast(fs.get(i)) for i in range(fs.getSize())]; "
            "print(*[v for x in a for v in (x.get_optimal_force(), x.get_min_control())])")
    assert syn.opensim_numbers(code, tmp_path, 4) == (300.0, -5.0, 50.0, -5.0)
