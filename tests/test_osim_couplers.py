"""OpenSim CoordinateCouplerConstraints (``fccf.bodies.osim``): a dependent coordinate
``q_d = s · f(q_i)`` made a function of its independent one in its joint's functions.

Independent references: the same mechanism written without the constraint, its knee
translations splines of the knee angle in the joint itself (as gait2392's knee: a different
formulation, equal to rounding); and OpenSim 4.6's InverseDynamicsTool on the model with the
constraint, which does not apply constraints in its inverse dynamics and reports the dependent
coordinates' generalized forces apart: by virtual work the knee moment of the coupled mechanism is
``τ_knee + f_x'(q) τ_tx + s f_y'(q) τ_ty`` of its columns.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import osim_synth as syn
import pytest

from fccf.bodies.osim import (
    ComposedFunction,
    LinearFunction,
    SimmSpline,
    build_fccf_model,
    compose,
    inverse_dynamics_from_ik,
    parse_osim,
)
from fccf.exceptions import ModelFileError
from fccf.motion.io import write_sto

KX = [-2.0, -1.0, -0.5, 0.0, 1.0]  # knots of the spline of the composition test
FX = [0.012, -0.004, -0.006, 0.0, 0.005]
# the couplers: tx = f_x(knee), ty = S f_y(knee) (m), polynomials (highest power first), smooth,
# so that OpenSim's splines of the sampled tx, ty columns are exact to rounding
PX = [0.003, -0.002, 0.004, 0.001]
PY = [-0.001, 0.002, -0.001, 0.0005]
S = 2.0  # the ty constraint's scale_factor


def _spline(xs, ys, tag="SimmSpline") -> str:
    return (f'<{tag} name="function"><x>{" ".join(map(str, xs))}</x>'
            f'<y>{" ".join(map(str, ys))}</y></{tag}>')


def _poly(coefficients) -> str:
    return (f'<PolynomialFunction name="function"><coefficients>'
            f'{" ".join(map(str, coefficients))}</coefficients></PolynomialFunction>')


def _leg(coupled: bool) -> str:
    """Thigh on a pin at (0, 1) m (hip), shank on a CustomJoint 0.4 m below (knee: rotation
    about z by ``knee``); the shank's origin slides on the thigh by (tx, ty)::

        ground --o hip
                 | thigh (7 kg)
                 o knee (+ tx, ty)
                 | shank (3 kg)

    ``coupled``: tx and ty are coordinates of the knee coupled to the knee angle by
    CoordinateCouplerConstraints (tx = f_x, ty = 2 f_y, cubic polynomials); else the knee's
    translations are f_x and 2 f_y of the knee angle itself."""
    if coupled:
        tr = [syn.transform_axis("translation1", "tx", "1 0 0", syn.linear()),
              syn.transform_axis("translation2", "ty", "0 1 0", syn.linear())]
        coords = ["knee", "tx", "ty"]
    else:
        tr = [syn.transform_axis("translation1", "knee", "1 0 0", _poly(PX)),
              syn.transform_axis("translation2", "knee", "0 1 0", _poly([S * v for v in PY]))]
        coords = ["knee"]
    axes = [syn.transform_axis("rotation1", "knee", "0 0 1", syn.linear()),
            syn.transform_axis("rotation2", "", "1 0 0", syn.constant()),
            syn.transform_axis("rotation3", "", "0 1 0", syn.constant()),
            *tr, syn.transform_axis("translation3", "", "0 0 1", syn.constant())]
    doc = syn.document(
        [syn.body("thigh", 7.0, "0.01 -0.2 0", 0.1), syn.body("shank", 3.0, "0 -0.2 0", 0.05)],
        [syn.pin("hip", "ground", "thigh", "hip", p_tr="0 1 0"),
         syn.custom("knee", "thigh", "shank", coords, axes, p_tr="0 -0.4 0")])
    if not coupled:
        return doc

    def coupler(name: str, dep: str, coefficients, scale: float) -> str:
        return (f'<CoordinateCouplerConstraint name="{name}"><isEnforced>true</isEnforced>'
                f"<coupled_coordinates_function>{_poly(coefficients)}"
                "</coupled_coordinates_function>"
                "<independent_coordinate_names>knee</independent_coordinate_names>"
                f"<dependent_coordinate_name>{dep}</dependent_coordinate_name>"
                f"<scale_factor>{scale}</scale_factor></CoordinateCouplerConstraint>")

    return doc.replace("</JointSet>", '</JointSet><ConstraintSet name="constraintset"><objects>'
                       + coupler("c_tx", "tx", PX, 1.0) + coupler("c_ty", "ty", PY, S)
                       + "</objects></ConstraintSet>")


def _motion(tmp_path: Path) -> Path:
    """hip = 0.5 sin(2π 0.8 t), knee = −0.6 − 0.5 sin(2π 1.1 t) rad at 400 Hz for 1 s, and the
    dependent columns as OpenSim's IK writes them (tx = f_x(knee), ty = 2 f_y(knee))."""
    t = np.arange(0.0, 1.0 + 1e-9, 1 / 400)
    knee = -0.6 - 0.5 * np.sin(2 * np.pi * 1.1 * t)
    mot = tmp_path / "leg_ik.mot"
    write_sto(mot, {"time": t, "hip": 0.5 * np.sin(2 * np.pi * 0.8 * t), "knee": knee,
                    "tx": np.polyval(PX, knee), "ty": S * np.polyval(PY, knee)},
              name="Coordinates")
    return mot


def test_a_coupled_coordinate_becomes_a_function_of_its_independent_one(tmp_path):
    """The coupled knee (tx, ty by constraints) is read as the knee with splines in its joint:
    tx and ty are no coordinates (``coupled`` names them and their constraints), the knee is a
    coupled joint, every body's pose equals the reference formulation's (the muscle paths' input)
    and so does its inverse dynamics on both coordinates, to 1e-9 N·m (the IK file's tx, ty
    columns are known, not warned about)."""
    import warnings

    om = parse_osim(_leg(True), source="coupled.osim")
    assert list(om.coordinates) == ["hip", "knee"]
    assert om.coupled == {"tx": ("knee", "c_tx"), "ty": ("knee", "c_ty")}
    fm = build_fccf_model(om)
    ref = build_fccf_model(parse_osim(_leg(False), source="ref.osim"))
    assert fm.joint_kind["knee"] == ref.joint_kind["knee"] == "coupled"
    vals = {"hip": np.linspace(-0.5, 0.5, 5), "knee": np.linspace(-1.2, -0.1, 5)}
    for (o, a), (o2, a2) in zip(fm.body_transforms(vals).values(),
                                ref.body_transforms(vals).values(), strict=True):
        np.testing.assert_allclose(o, o2, rtol=0, atol=1e-15)  # (what muscle paths read)
        np.testing.assert_allclose(a, a2, rtol=0, atol=1e-15)
    mot = _motion(tmp_path)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        got = inverse_dynamics_from_ik(fm, mot, None, lowpass_hz=None).generalized_forces
    with warnings.catch_warnings():  # (the reference has no tx, ty: "not used")
        warnings.simplefilter("ignore")
        want = inverse_dynamics_from_ik(ref, mot, None, lowpass_hz=None).generalized_forces
    assert list(got.columns) == list(want.columns) == ["time", "hip_moment", "knee_moment"]
    assert np.abs(want.to_numpy()[:, 1:]).max() > 5.0  # (a real load: ~10 N·m)
    np.testing.assert_allclose(got.to_numpy(), want.to_numpy(), rtol=0, atol=1e-9)


def test_composition_is_the_chain_rule_and_stays_linear_when_both_are():
    """``compose(g, f)`` = g(f(x)); derivatives by the chain rule (checked against central
    differences of the value, h = 1e-5: to 1e-8); two linear functions give a linear one (the
    knee rotation stays linear for the coupled joint), and the identity drops out."""
    f = SimmSpline(np.array(KX), np.array(FX))
    g = SimmSpline(np.array([-0.02, 0.0, 0.02]), np.array([0.1, 0.0, 0.3]))
    h = compose(g, f)
    assert isinstance(h, ComposedFunction)
    x = np.linspace(-1.8, 0.8, 9)
    np.testing.assert_allclose(h.evaluate(x), g.evaluate(f.evaluate(x)), rtol=0, atol=0)
    e = 1e-5
    np.testing.assert_allclose(h.evaluate(x, 1), (h.evaluate(x + e) - h.evaluate(x - e)) / (2 * e),
                               rtol=0, atol=1e-8)
    np.testing.assert_allclose(h.evaluate(x, 2), (h.evaluate(x + e, 1) - h.evaluate(x - e, 1))
                               / (2 * e), rtol=0, atol=1e-6)
    assert compose(LinearFunction(2.0, 1.0), LinearFunction(3.0, -1.0)) == LinearFunction(6.0, -1.0)
    assert compose(LinearFunction(1.0, 0.0), f) is f and compose(f, LinearFunction(1.0, 0.0)) is f


@pytest.mark.parametrize(("edit", "match"), [
    (lambda d: d.replace("<independent_coordinate_names>knee<",
                         "<independent_coordinate_names>knee hip<", 1),
     r"constraint 'c_tx' \(CoordinateCouplerConstraint\): 2 independent coordinates "
     r"\['knee', 'hip'\]: one is supported"),
    (lambda d: d.replace("<dependent_coordinate_name>tx<", "<dependent_coordinate_name>tz<", 1),
     r"constraint 'c_tx' \(CoordinateCouplerConstraint\): dependent coordinate 'tz' is not a "
     r"coordinate of the model"),
    (lambda d: d.replace("<dependent_coordinate_name>ty<", "<dependent_coordinate_name>tx<", 1),
     r"constraint 'c_ty' .*: its dependent coordinate 'tx' is already coupled by constraint "
     r"'c_tx'"),
    (lambda d: d.replace("</objects></ConstraintSet>", '<PointConstraint name="pc"><isEnforced>'
                         "true</isEnforced></PointConstraint></objects></ConstraintSet>"),
     r"constraint 'pc' \(PointConstraint\): model constraints are not supported \(but "
     r"CoordinateCouplerConstraint\)"),
], ids=["two-independent", "unknown-dependent", "coupled-twice", "other-constraint"])
def test_couplers_that_cannot_be_applied_are_named(edit, match):
    with pytest.raises(ModelFileError, match=match):
        parse_osim(edit(_leg(True)), source="coupled.osim")


@pytest.mark.opensim
def test_the_coupled_knee_moment_is_opensims_by_virtual_work(tmp_path):
    """OpenSim's InverseDynamicsTool on the model with the constraints (no filtering, 0.1–0.9 s)
    reports hip, knee, tx and ty columns, the constraints not applied; the package's hip moment
    equals OpenSim's hip column and its knee moment ``knee + f_x'(q) tx + 2 f_y'(q) ty`` of
    OpenSim's columns (tx_force reaches 13 N). Tolerance 1e-6 N·m (measured 6e-9 N·m on a knee
    moment of 5.9 N·m: OpenSim re-splines the sampled tx, ty columns where the package takes
    f(q(t)) exactly; the couplers are polynomials, so both are smooth)."""
    osim = pytest.importorskip("opensim")
    mot = _motion(tmp_path)
    os_id, ours = syn.both_inverse_dynamics(osim, _leg(True), mot, tmp_path, "coupled")
    assert len(ours) == len(os_id)
    np.testing.assert_allclose(ours["time"].to_numpy(), os_id["time"].to_numpy(), atol=1e-12)
    q = np.interp(os_id["time"].to_numpy(), *_knee_of(mot))  # (at the file's samples)
    fx1 = np.polyval(np.polyder(PX), q)
    fy1 = np.polyval(np.polyder(PY), q)
    want_knee = (os_id["knee_moment"].to_numpy() + fx1 * os_id["tx_force"].to_numpy()
                 + S * fy1 * os_id["ty_force"].to_numpy())
    np.testing.assert_allclose(ours["hip_moment"].to_numpy(), os_id["hip_moment"].to_numpy(),
                               rtol=0, atol=1e-6)
    np.testing.assert_allclose(ours["knee_moment"].to_numpy(), want_knee, rtol=0, atol=1e-6)


def _knee_of(mot: Path) -> tuple[np.ndarray, np.ndarray]:
    from fccf.motion.io import read_mot

    d = read_mot(mot)
    return d["time"].to_numpy(), d["knee"].to_numpy()


def test_an_osim_study_says_which_coordinates_are_coupled(tmp_path):
    """The osim kind on the coupled leg (two coordinate reserves, no muscles): every frame
    solved, and ``summary.json`` names the coupled coordinates, their independent coordinate
    and constraint, with a note saying where their generalized forces are."""
    import musclealloc
    from musclealloc import AllocationSpec, OsimStudy

    model = tmp_path / "coupled.osim"
    model.write_text(_leg(True))
    acts = tmp_path / "reserves.xml"
    acts.write_text(
        '<OpenSimDocument Version="40000"><ForceSet name="r"><objects>'
        + "".join(f'<CoordinateActuator name="{c}_reserve"><coordinate>{c}</coordinate>'
                  "<optimal_force>100</optimal_force></CoordinateActuator>"
                  for c in ("hip", "knee"))
        + "</objects></ForceSet></OpenSimDocument>")
    res = musclealloc.run(OsimStudy(model_file=model, ik_file=_motion(tmp_path),
                                    actuators_file=acts, lowpass_hz=None,
                                    allocation=AllocationSpec(criteria=("quadratic",))))
    s = res.summary
    assert s["coupled_coordinates"] == {
        "tx": {"independent": "knee", "constraint": "c_tx"},
        "ty": {"independent": "knee", "constraint": "c_ty"}}
    assert any(n.startswith("coordinates coupled by CoordinateCouplerConstraints") and
               "tx = f(knee) (c_tx), ty = f(knee) (c_ty)" in n for n in s["notes"])
    (entry,) = s["allocations"].values()
    assert entry["frames_by_status"] == {"optimal": 401}


# ----------------------------------------------------------------- a patella moved by the knee
PAT_X = [-2.0, -1.5, -1.0, -0.5, 0.0, 0.3]
PAT_ANGLE = [0.30, 0.305, 0.29, 0.22, 0.05, -0.1]  # not monotonic: flat, then falling (rad)
PAT_TX = [0.02, 0.03, 0.04, 0.05, 0.055, 0.056]  # (m, tibia frame)
PAT_TY = [-0.025, -0.023, -0.022, -0.023, -0.025, -0.026]


def _patella_leg(polynomial: bool = False) -> str:
    """Thigh on a hip pin, shank on a knee pin 0.4 m below, and a 0.3 kg patella on the shank
    turned and slid on splines of its coordinate ``pat`` (angle flat over −2…−1 rad, as
    leg6dof9musc's), coupled to the knee angle by ``pat = knee``; ``polynomial``: the splines
    replaced by cubics through the same ends (smooth, for OpenSim's re-splined columns)::

        hip o
            | thigh
       knee o-- patella (turning and sliding with the knee)
            | shank
    """
    def fn(ys):
        if not polynomial:
            return _spline(PAT_X, ys)
        return _poly(np.polyfit(PAT_X, ys, 3).tolist())

    axes = [syn.transform_axis("rotation1", "pat", "0 0 1", fn(PAT_ANGLE)),
            syn.transform_axis("rotation2", "", "1 0 0", syn.constant()),
            syn.transform_axis("rotation3", "", "0 1 0", syn.constant()),
            syn.transform_axis("translation1", "pat", "1 0 0", fn(PAT_TX)),
            syn.transform_axis("translation2", "pat", "0 1 0", fn(PAT_TY)),
            syn.transform_axis("translation3", "", "0 0 1", syn.constant())]
    doc = syn.document(
        [syn.body("thigh", 7.0, "0.01 -0.2 0", 0.1), syn.body("shank", 3.0, "0 -0.2 0", 0.05),
         syn.body("patella", 0.3, "0.005 0.01 0", 0.002)],
        [syn.pin("hip", "ground", "thigh", "hip", p_tr="0 1 0"),
         syn.pin("knee", "thigh", "shank", "knee", p_tr="0 -0.4 0"),
         syn.custom("pat_joint", "shank", "patella", ["pat"], axes)])
    return doc.replace("</JointSet>", '</JointSet><ConstraintSet name="constraintset"><objects>'
                       '<CoordinateCouplerConstraint name="c_pat"><isEnforced>true</isEnforced>'
                       f"<coupled_coordinates_function>{syn.linear()}"
                       "</coupled_coordinates_function>"
                       "<independent_coordinate_names>knee</independent_coordinate_names>"
                       "<dependent_coordinate_name>pat</dependent_coordinate_name>"
                       "</CoordinateCouplerConstraint></objects></ConstraintSet>")


def _patella_motion(tmp_path: Path) -> Path:
    t = np.arange(0.0, 1.0 + 1e-9, 1 / 400)
    knee = -1.0 - 0.6 * np.sin(2 * np.pi * 0.7 * t)
    mot = tmp_path / "pat_ik.mot"
    write_sto(mot, {"time": t, "hip": 0.4 * np.sin(2 * np.pi * 0.5 * t), "knee": knee,
                    "pat": knee}, name="Coordinates")
    return mot


def test_a_patella_moved_by_the_knee_is_a_moving_joint(tmp_path):
    """The patella's angle is not monotonic in the knee angle, so it cannot parametrise its
    translation (the coupled knee's way): its joint is a moving revolute (the point on the shank
    moves with w(q(t))) and its angle a relative angle driver. Its pose equals the OpenSim
    joint's forward kinematics at every frame (the constraints hold to 1e-12), and the knee
    moment carries the patella by virtual work: with the patella's mass (0.3 kg) removed, the
    moments are the two-link leg's (the model without the patella, 1e-9 N·m)."""
    om = parse_osim(_patella_leg(), source="pat.osim")
    fm = build_fccf_model(om)
    assert fm.joint_kind["pat_joint"] == "moving" and om.coupled == {"pat": ("knee", "c_pat")}
    mot = _patella_motion(tmp_path)
    res = inverse_dynamics_from_ik(fm, mot, None, lowpass_hz=None)
    tf = fm.body_transforms({"hip": res.coordinates["hip"].to_numpy(),
                             "knee": res.coordinates["knee"].to_numpy()})
    q = fm.q_from_coordinates({c: res.coordinates[c].to_numpy() for c in ("hip", "knee")})
    assert np.abs(fm.model.phi(q, res.coordinates["time"].to_numpy())).max() < 1e-12
    assert tf["patella"][0].shape == (401, 2)
    light = _patella_leg().replace('<Body name="patella"><mass>0.3</mass>',
                                   '<Body name="patella"><mass>0.0</mass>').replace(
        "<inertia>0.1 0.1 0.002 0 0 0</inertia>", "<inertia>0 0 0 0 0 0</inertia>")
    two = syn.document(
        [syn.body("thigh", 7.0, "0.01 -0.2 0", 0.1), syn.body("shank", 3.0, "0 -0.2 0", 0.05)],
        [syn.pin("hip", "ground", "thigh", "hip", p_tr="0 1 0"),
         syn.pin("knee", "thigh", "shank", "knee", p_tr="0 -0.4 0")])
    import warnings

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # (the two-link leg has no pat column)
        a = inverse_dynamics_from_ik(build_fccf_model(parse_osim(light, source="light.osim")),
                                     mot, None, lowpass_hz=None).generalized_forces
        b = inverse_dynamics_from_ik(build_fccf_model(parse_osim(two, source="two.osim")),
                                     mot, None, lowpass_hz=None).generalized_forces
    np.testing.assert_allclose(a.to_numpy(), b.to_numpy(), rtol=0, atol=1e-9)
    full = res.generalized_forces
    assert np.abs(full["knee_moment"] - a["knee_moment"]).max() > 0.05  # (the patella's load)


@pytest.mark.opensim
def test_the_patella_knee_moment_is_opensims_by_virtual_work(tmp_path):
    """OpenSim's InverseDynamicsTool on the patella leg (cubic patella paths, no filtering,
    0.1–0.9 s) reports hip, knee and pat columns (``pat_force``: OpenSim calls a coordinate
    driving splines "coupled"), the coupler not applied: the package's hip moment is OpenSim's
    hip column and its knee moment knee + pat (the coupler's slope is 1), to 1e-6 N·m
    (measured 5e-9 and 1e-8 N·m on peaks of 3.9 and 5.2 N·m; the pat column reaches 0.06)."""
    osim = pytest.importorskip("opensim")
    os_id, ours = syn.both_inverse_dynamics(osim, _patella_leg(polynomial=True),
                                            _patella_motion(tmp_path), tmp_path, "pat")
    np.testing.assert_allclose(ours["hip_moment"].to_numpy(), os_id["hip_moment"].to_numpy(),
                               rtol=0, atol=1e-6)
    np.testing.assert_allclose(ours["knee_moment"].to_numpy(),
                               (os_id["knee_moment"] + os_id["pat_force"]).to_numpy(),
                               rtol=0, atol=1e-6)


def test_a_coupled_column_off_its_coupler_is_said(tmp_path):
    """The IK file's tx column 5 mm off tx = f_x(knee) from row 101 on (as an IK of another
    model would write it): a warning naming the column, the constraint, the largest offset and
    the first row off; the inverse dynamics uses the coupler's value (equal to the consistent
    file's)."""
    import warnings

    from fccf.motion.io import read_mot

    fm = build_fccf_model(parse_osim(_leg(True), source="coupled.osim"))
    good = _motion(tmp_path)
    d = read_mot(good)
    d.loc[100:, "tx"] += 0.005
    bad = tmp_path / "off_ik.mot"
    write_sto(bad, d, name="Coordinates")
    with pytest.warns(UserWarning, match=r"off_ik.mot: column 'tx' is up to 0.005 m off the "
                      r"value its CoordinateCouplerConstraint 'c_tx' gives from 'knee' \(from data "
                      r"row 101\): the package uses the constraint's value"):
        got = inverse_dynamics_from_ik(fm, bad, None, lowpass_hz=None).generalized_forces
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        want = inverse_dynamics_from_ik(fm, good, None, lowpass_hz=None).generalized_forces
    np.testing.assert_array_equal(got.to_numpy(), want.to_numpy())


def test_an_actuator_on_a_coupled_coordinate_is_refused(tmp_path):
    """A CoordinateActuator on tx (coupled to the knee): refused where the study is built and
    at validation, naming the constraint and the coordinate to put it on."""
    from musclealloc import OsimStudy
    from musclealloc.exceptions import MuscleError
    from musclealloc.studies.base import StudyError
    from musclealloc.studies.osim_so import build_static_optimization

    model = tmp_path / "coupled.osim"
    model.write_text(_leg(True))
    acts = tmp_path / "reserves.xml"
    acts.write_text('<OpenSimDocument Version="40000"><ForceSet name="r"><objects>'
                    '<CoordinateActuator name="tx_reserve"><coordinate>tx</coordinate>'
                    "</CoordinateActuator></objects></ForceSet></OpenSimDocument>")
    msg = (r"CoordinateActuator 'tx_reserve': coordinate 'tx' is coupled to 'knee' by "
           r"constraint 'c_tx': an actuator on it is not taken \(put it on 'knee'\)")
    with pytest.raises(MuscleError, match=msg):
        build_static_optimization(model, _motion(tmp_path), None, acts, lowpass_hz=None)
    spec = OsimStudy(model_file=model, ik_file=_motion(tmp_path), actuators_file=acts,
                     lowpass_hz=None)
    with pytest.raises(StudyError, match=r"\[osim\] actuators: .*" + msg):
        spec.check_names()
