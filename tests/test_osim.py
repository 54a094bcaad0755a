"""The ``.osim`` reader and the FCCF representation of OpenSim models (:mod:`fccf.bodies.osim`).

References: the shipped model files themselves (values typed from the XML), closed forms of the
spline functions, OpenSim 4.6's own kinematics and SimmSpline values (fixtures
``tests/data/opensim/osim_body_poses.csv`` and ``osim_knee_spline.csv``, written by
``benchmarks/opensim_same_work.py``), finite differences for Φ_q and γ of the coupled knee, and
virtual work (static generalized forces = gradient of the potential energy) for the mapping of
driver multipliers to OpenSim generalized forces.
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import osim_synth as syn
import pandas as pd
import pytest

from fccf import inverse_dynamics
from fccf.bodies.osim import (
    LinearFunction,
    MultiplierFunction,
    NaturalCubicSpline,
    PolynomialFunction,
    SimmSpline,
    build_fccf_model,
    parse_function,
    parse_osim,
    read_osim,
)
from fccf.engine.constraints import CoupledJoint
from fccf.engine.model import Model
from fccf.exceptions import ModelFileError

DATA = Path(__file__).resolve().parents[1] / "src" / "fccf" / "data" / "opensim_gait10dof18musc"
FIX = Path(__file__).parent / "data" / "opensim"
COORDS = [
    "pelvis_tilt", "pelvis_tx", "pelvis_ty", "hip_flexion_r", "knee_angle_r", "ankle_angle_r",
    "hip_flexion_l", "knee_angle_l", "ankle_angle_l", "lumbar_extension",
]


@pytest.fixture(scope="module")
def scaled():
    return read_osim(DATA / "subject01_scaled.osim")


@pytest.fixture(scope="module")
def scaled_fccf(scaled):
    return build_fccf_model(scaled)


# ----------------------------------------------------------------------------- reader
def test_reads_the_shipped_scaled_model(scaled):
    assert scaled.coordinate_names() == COORDS
    assert len(scaled.bodies) == 12 and len(scaled.joints) == 12
    assert scaled.gravity == pytest.approx((0.0, -9.80665, 0.0))
    # values typed from subject01_scaled.osim
    assert scaled.bodies["femur_r"].mass == 8.9840382307628808
    assert scaled.bodies["femur_r"].mass_center == (0.0, -0.19503100000000001, 0.0)
    assert scaled.bodies["femur_r"].izz == 0.17950099999999999
    assert scaled.bodies["pelvis"].mass_center[0] == -0.072437799999999997
    kinds = {j.name: j.type for j in scaled.joints}
    assert kinds["knee_r"] == "CustomJoint" and kinds["subtalar_r"] == "WeldJoint"
    assert kinds["hip_r"] == "PinJoint"
    c = scaled.coordinates
    assert c["pelvis_ty"].default_value == 1.0149999999999999
    assert c["pelvis_tx"].motion == "translational" and c["pelvis_tilt"].motion == "rotational"
    assert c["knee_angle_r"].motion == "rotational"
    assert c["hip_flexion_r"].range == (-2.0943950999999998, 2.0943950999999998)
    assert not any(x.locked or x.clamped for x in c.values())
    knee = next(j for j in scaled.joints if j.name == "knee_r")
    t1 = next(a for a in knee.axes if a.name == "translation1")
    assert t1.coordinate == "knee_angle_r" and t1.axis == (1.0, 0.0, 0.0)
    assert isinstance(t1.function, MultiplierFunction) and t1.function.scale == 1.14724
    assert isinstance(t1.function.function, SimmSpline)
    assert t1.function.function.x[0] == -2.0944 and t1.function.function.y[-1] == -0.00525
    hip = next(j for j in scaled.joints if j.name == "hip_r")
    assert hip.parent.body == "pelvis" and hip.child.body == "femur_r"
    assert hip.parent.translation == (-0.072437799999999997, -0.067724699999999999,
                                      0.085552400000000001)


def test_reads_the_generic_model():
    m = read_osim(DATA / "gait10dof18musc.osim")
    assert m.coordinate_names() == COORDS
    assert m.bodies["tibia_r"].mass == pytest.approx(3.7075)
    f = build_fccf_model(m)
    assert f.model.n_bodies == 8 and f.model.dof == 10


def test_coordinate_flags_are_read():
    doc = syn.document(
        [syn.body("rod")],
        [syn.pin("p", "ground", "rod", "q")
         .replace("<locked>false", "<locked>true").replace("<clamped>false", "<clamped>true")],
    )
    c = parse_osim(doc).coordinates["q"]
    assert c.locked and c.clamped and c.range == (-3.0, 3.0)


def test_a_prescribed_coordinate_is_refused_and_the_flag_alone_is_not():
    """A coordinate prescribed by a function of time moves by that function in OpenSim, not by
    the IK file; the package does not read those functions, so such a model is refused naming
    the coordinate (it had been read as a free coordinate). ``<prescribed>true`` without a
    function is ignored, as OpenSim ignores it."""
    pin = syn.pin("p", "ground", "rod", "q")
    flagged = pin.replace("<locked>false", "<prescribed>true</prescribed><locked>false")
    assert parse_osim(syn.document([syn.body("rod")], [flagged])).coordinates["q"]
    fn = ("<prescribed>true</prescribed><prescribed_function>" + syn.linear(2.0) +
          "</prescribed_function><locked>false")
    with pytest.raises(ModelFileError, match=r"coordinate 'q': prescribed by a function of time"):
        parse_osim(syn.document([syn.body("rod")], [pin.replace("<locked>false", fn)]))


# ----------------------------------------------------------------------------- functions
def test_simmspline_equals_opensim():
    """OpenSim's SimmSpline (×1.14724, knee_r translations) on a grid reaching beyond the knots:
    value, first and second derivatives."""
    ref = pd.read_csv(FIX / "osim_knee_spline.csv")
    knee = next(j for j in read_osim(DATA / "subject01_scaled.osim").joints if j.name == "knee_r")
    for ax, name in ((knee.axes[3], "tx"), (knee.axes[4], "ty")):
        for order, lab in ((0, ""), (1, "_d1"), (2, "_d2")):
            got = ax.function.evaluate(ref["x"].to_numpy(), order)
            np.testing.assert_allclose(got, ref[name + lab], rtol=0, atol=1e-12)


def test_simmspline_reproduces_a_cubic():
    """Forsythe-Malcolm-Moler end conditions reproduce a cubic exactly; linear beyond the ends."""
    x = np.array([-1.0, -0.4, 0.1, 0.5, 1.2, 2.0])
    s = SimmSpline(x, x**3 - 2 * x)
    xe = np.linspace(-1, 2, 41)
    np.testing.assert_allclose(s.evaluate(xe, 0), xe**3 - 2 * xe, atol=1e-12)
    np.testing.assert_allclose(s.evaluate(xe, 1), 3 * xe**2 - 2, atol=1e-11)
    np.testing.assert_allclose(s.evaluate(xe, 2), 6 * xe, atol=1e-10)
    assert s.evaluate(np.array([3.0]), 0)[0] == pytest.approx(4.0 + 10.0 * 1.0)  # y(2) + y'(2)·1
    assert s.evaluate(np.array([3.0]), 2)[0] == 0.0


def test_natural_cubic_spline_by_hand():
    """OpenSim 4 reads a NaturalCubicSpline as a SimmSpline. Knots (0,0), (1,1), (2,0): with three
    knots the end conditions are zero third derivatives, so M0 = M1 = M2 and
    2(h0 + h1) M1 = 6(δ1 − δ0) gives M = −2: the parabola s = 2x − x² (the natural spline would
    be 1.5x − 0.5x³ on [0, 1]); linear with the end slope −2 beyond 2."""
    s = NaturalCubicSpline([0.0, 1.0, 2.0], [0.0, 1.0, 0.0])
    assert s.evaluate(np.array([0.5]))[0] == pytest.approx(0.75, abs=1e-15)
    assert s.evaluate(np.array([0.0]), 1)[0] == pytest.approx(2.0, abs=1e-14)
    assert s.evaluate(np.array([1.0]), 2)[0] == pytest.approx(-2.0, abs=1e-14)
    assert s.evaluate(np.array([3.0]))[0] == pytest.approx(-2.0, abs=1e-14)


def test_natural_cubic_spline_equals_opensim():
    """OpenSim 4.6's own values and first and second derivatives of ``<NaturalCubicSpline>``
    elements (2, 3, 4 and 6 uneven knots; on a grid from 1 beyond the first knot to 1 beyond
    the last, and at the knots), fixture ``osim_natural_cubic_spline.csv`` by
    ``benchmarks/opensim_same_work.py``: the same to 1e-12."""
    ref = pd.read_csv(FIX / "osim_natural_cubic_spline.csv")
    assert set(ref["class"]) == {"SimmSpline"}  # what OpenSim made of the element
    for k, r in ref.groupby("set"):
        el = ET.fromstring(f"<NaturalCubicSpline><x>{r['knots_x'].iloc[0]}</x>"
                           f"<y>{r['knots_y'].iloc[0]}</y></NaturalCubicSpline>")
        f = parse_function(el, "test")
        assert isinstance(f, NaturalCubicSpline)
        x = r["x"].to_numpy()
        for order, col in enumerate(("value", "d1", "d2")):
            np.testing.assert_allclose(f.evaluate(x, order), r[col], rtol=0, atol=1e-12,
                                       err_msg=f"knot set {k}, {col}")


@pytest.mark.opensim
def test_natural_cubic_spline_live_opensim(tmp_path):
    """The same against OpenSim itself on 5 knots it has not seen."""
    osim = pytest.importorskip("opensim")
    xk, yk = [-0.7, 0.0, 0.3, 1.1, 1.4], [0.2, -0.1, 0.5, 0.45, -0.3]
    xml = (f"<NaturalCubicSpline name='f'><x>{' '.join(map(repr, xk))}</x>"
           f"<y>{' '.join(map(repr, yk))}</y></NaturalCubicSpline>")
    path = tmp_path / "f.xml"
    path.write_text(f'<?xml version="1.0" encoding="UTF-8" ?>\n<OpenSimDocument '
                    f'Version="40000">{xml}</OpenSimDocument>')
    ref = osim.Function.safeDownCast(osim.OpenSimObject.makeObjectFromFile(str(path)))
    f = parse_function(ET.fromstring(xml), "test")
    # the derivative orders as Python lists: a StdVectorInt is refused once cvxpy (also SWIG,
    # its own std::vector<int>) was imported before opensim
    d1, d2 = [0], [0, 0]
    for x in np.concatenate([np.linspace(-1.5, 2.2, 37), xk]):
        v = osim.Vector(1, float(x))
        for order, want in enumerate((ref.calcValue(v), ref.calcDerivative(d1, v),
                                      ref.calcDerivative(d2, v))):
            assert float(f.evaluate(np.array([x]), order)[0]) == pytest.approx(want, abs=1e-12)


def test_linear_polynomial_multiplier():
    x = np.array([-1.0, 0.5, 2.0])
    np.testing.assert_allclose(LinearFunction(2.0, -1.0).evaluate(x), 2 * x - 1)
    p = PolynomialFunction((3.0, 0.0, -1.0, 2.0))  # 3x³ − x + 2
    np.testing.assert_allclose(p.evaluate(x), 3 * x**3 - x + 2)
    np.testing.assert_allclose(p.evaluate(x, 1), 9 * x**2 - 1)
    np.testing.assert_allclose(p.evaluate(x, 2), 18 * x)
    m = MultiplierFunction(p, 0.5)
    np.testing.assert_allclose(m.evaluate(x, 2), 9 * x)


# ----------------------------------------------------------------------------- bad input
def _bad(doc: str, match: str) -> None:
    with pytest.raises(ModelFileError, match=match):
        build_fccf_model(parse_osim(doc, source="bad.osim"))


def test_a_translation_axis_is_normalised_as_opensim_does():
    """A CustomJoint to ground whose translation1 axis is written ``2 0 0``, driven by its
    coordinate ``tx``: OpenSim normalises every axis, so at tx = 0.5 the body is 0.5 m along x
    (OpenSim 4.6 puts it there, checked by loading such a file); the package had used the axis
    as written, 1.0 m (a model's ID then 192 N off OpenSim's)."""
    axes = syn.planar_pendulum_axes([
        syn.transform_axis("translation1", "tx", "2 0 0", syn.linear()),
        syn.transform_axis("translation2", "", "0 1 0", syn.constant()),
        syn.transform_axis("translation3", "", "0 0 1", syn.constant()),
    ])
    doc = syn.document([syn.body("rod")],
                       [syn.custom("j1", "ground", "rod", ["q", "tx"], axes)])
    fm = build_fccf_model(parse_osim(doc))
    origin, _ = fm.body_transforms({"q": np.array([0.0]), "tx": np.array([0.5])})["rod"]
    np.testing.assert_allclose(origin[0, :2], [0.5, 0.0], atol=1e-15)


def test_collinear_rotation_axes_are_refused_as_opensim_refuses_them():
    """Two rotation axes along z in one CustomJoint: OpenSim 4.6 will not load the model
    ("CustomJoint ... has collinear axes"); the package had summed the rotations."""
    axes = syn.planar_pendulum_axes()
    axes[1] = syn.transform_axis("rotation2", "", "0 0 2", syn.constant())
    doc = syn.document([syn.body("rod")], [syn.custom("j1", "ground", "rod", ["q"], axes)])
    _bad(doc, r"bad.osim: joint 'j1': rotation axes 'rotation1' and 'rotation2' are collinear")


def test_rotation_about_x_driven_by_a_coordinate_is_rejected():
    axes = syn.planar_pendulum_axes()
    axes[1] = syn.transform_axis("rotation2", "q", "1 0 0", syn.linear())
    doc = syn.document([syn.body("rod")], [syn.custom("j1", "ground", "rod", ["q"], axes)])
    _bad(doc, r"bad.osim: joint 'j1', axis 'rotation2' \(1 0 0\): rotation driven by "
              r"coordinate 'q' about an axis not along z")


def test_constant_rotation_about_y_is_rejected():
    axes = syn.planar_pendulum_axes()
    axes[2] = syn.transform_axis("rotation3", "", "0 1 0", syn.constant(0.2))
    doc = syn.document([syn.body("rod")], [syn.custom("j1", "ground", "rod", ["q"], axes)])
    _bad(doc, r"joint 'j1', axis 'rotation3' \(0 1 0\): constant rotation 0.2 rad")


def test_rotated_frame_is_rejected():
    doc = syn.document([syn.body("rod")], [syn.pin("p", "ground", "rod", "q", p_ori="0.3 0 0")])
    _bad(doc, r"joint 'p', frame 'ground_offset': orientation .* rotates about x or y")


def test_translation_along_z_driven_by_a_coordinate_is_rejected():
    axes = syn.planar_pendulum_axes([
        syn.transform_axis("translation1", "", "1 0 0", syn.constant()),
        syn.transform_axis("translation2", "", "0 1 0", syn.constant()),
        syn.transform_axis("translation3", "q", "0 0 1", syn.linear(0.01)),
    ])
    doc = syn.document([syn.body("rod")], [syn.custom("j1", "ground", "rod", ["q"], axes)])
    _bad(doc, r"joint 'j1', axis 'translation3' \(0 0 1\): translation driven by coordinate "
              r"'q' has a z component")


def test_unknown_joint_type_is_rejected():
    doc = syn.document([syn.body("rod")], [
        syn.pin("p", "ground", "rod", "q").replace("PinJoint", "BallJoint")])
    _bad(doc, r"bad.osim: joint 'p': joint type 'BallJoint' is not supported")


def test_unknown_function_type_is_rejected():
    axes = syn.planar_pendulum_axes()
    axes[0] = syn.transform_axis("rotation1", "q", "0 0 1", '<StepFunction name="function"/>')
    doc = syn.document([syn.body("rod")], [syn.custom("j1", "ground", "rod", ["q"], axes)])
    _bad(doc, r"joint 'j1', axis 'rotation1': unknown function type 'StepFunction'")


def test_translation_coordinate_away_from_ground_is_rejected():
    axes = syn.planar_pendulum_axes([
        syn.transform_axis("translation1", "s", "1 0 0", syn.linear()),
        syn.transform_axis("translation2", "", "0 1 0", syn.constant()),
        syn.transform_axis("translation3", "", "0 0 1", syn.constant()),
    ])
    doc = syn.document(
        [syn.body("a"), syn.body("b")],
        [syn.pin("p", "ground", "a", "qa"), syn.custom("slide", "a", "b", ["q", "s"], axes)],
    )
    _bad(doc, r"joint 'slide': translation coordinates \['s'\] are supported only on a joint to "
              "ground")


def test_broken_documents_are_rejected():
    with pytest.raises(ModelFileError, match="bad.osim: not valid XML"):
        parse_osim("<OpenSimDocument><Model>", source="bad.osim")
    old = syn.document([syn.body("rod")], [syn.pin("p", "ground", "rod", "q")])
    with pytest.raises(ModelFileError, match="version 30000: only the OpenSim 4 format"):
        parse_osim(old.replace('Version="40000"', 'Version="30000"'), source="bad.osim")
    unknown = syn.document([syn.body("rod")], [syn.pin("p", "ground", "rod", "q")
                                                .replace("/bodyset/rod", "/bodyset/rot")])
    with pytest.raises(ModelFileError,
                       match="frame 'rod_offset' is attached to 'rot', which is not a body"):
        parse_osim(unknown, source="bad.osim")
    with pytest.raises(ModelFileError, match="nothing.osim: cannot read"):
        read_osim("nothing.osim")


def test_deferred_sets_give_the_whole_document():
    """The ForceSet and MarkerSet are parsed on the first access of ``root``: the document is
    then the one ElementTree parses from the whole file (comments dropped)."""
    text = (DATA / "subject01_scaled.osim").read_text(encoding="utf-8")
    om = parse_osim(text)
    assert om._deferred is not None  # the fast path is taken on the shipped model
    whole = ET.fromstring(text)
    assert ET.tostring(om.root) == ET.tostring(whole)
    assert om._deferred is None and len(list(om.root.iter("Marker"))) > 0
    # a ForceSet only inside a comment, or twice: the whole text is parsed at once
    commented = text.replace("<ForceSet", "<!-- <ForceSet/> --><ForceSet", 1)
    om = parse_osim(commented)
    assert om._deferred is None
    assert ET.tostring(om.root) == ET.tostring(whole)
    twice = text.replace("<MarkerSet", '<ForceSet name="second"/><MarkerSet', 1)
    om = parse_osim(twice)
    assert om._deferred is None and len(om.root.find("Model").findall("ForceSet")) == 2
    # a broken deferred set is still a ModelFileError, on access
    broken = parse_osim(text.replace("</Marker>", "</Markr>", 1), source="b.osim")
    with pytest.raises(ModelFileError, match="b.osim: not valid XML"):
        broken.root  # noqa: B018


def test_model_set_parses_one_deferred_set():
    """``model_set("ForceSet")`` parses that set alone (the MarkerSet stays deferred) and gives
    the element the whole parse gives; ``root`` then completes the same whole document."""
    text = (DATA / "subject01_scaled.osim").read_text(encoding="utf-8")
    whole = ET.fromstring(text)
    om = parse_osim(text)
    fs = om.model_set("ForceSet")
    assert ET.tostring(fs) == ET.tostring(whole.find("Model/ForceSet"))
    assert om._deferred is not None and len(om._deferred[1]) == 1  # the MarkerSet left
    assert om.model_set("ForceSet") is fs and om.model_set("NoSuchSet") is None
    assert ET.tostring(om.root) == ET.tostring(whole) and om._deferred is None
    # a ForceSet that does not parse alone (a tag broken inside it): the whole file decides
    broken = parse_osim(text.replace("</PathPoint>", "</PathPont>", 1), source="b.osim")
    with pytest.raises(ModelFileError, match="b.osim: not valid XML"):
        broken.model_set("ForceSet")


# ----------------------------------------------------------------------------- FCCF model
def test_fccf_model_structure(scaled, scaled_fccf):
    m = scaled_fccf.model
    assert [b.name for b in m.bodies] == [
        "pelvis", "femur_r", "femur_l", "torso", "tibia_r", "tibia_l", "talus_r", "talus_l"]
    assert m.dof == 10 and m.n_c == m.n_q  # fully driven by the 10 coordinates
    assert scaled_fccf.joint_kind["knee_r"] == "coupled"
    assert isinstance(m.constraint("knee_r"), CoupledJoint)
    assert m._assembly().n_cpl == 2  # both knees in the grouped assembly
    assert scaled_fccf.body_of["toes_r"] == "talus_r"
    assert scaled_fccf.body_of["calcn_l"] == "talus_l"
    total = sum(b.mass for b in scaled.bodies.values())
    assert sum(b.mass for b in m.bodies) == pytest.approx(total, rel=1e-14)
    foot = m.body("talus_r")
    # docs/opensim.md (the earlier hand-built foot, through fccf.bodies.human): 1.513 kg, 0.008449
    # kg m²,
    # CoM (0.0614, -0.0186) m in the talus frame
    assert foot.mass == pytest.approx(1.513, abs=5e-4)
    assert foot.inertia == pytest.approx(0.008449, abs=5e-7)
    np.testing.assert_allclose(scaled_fccf.com["talus_r"], (0.0614, -0.0186), atol=5e-5)


@pytest.mark.parametrize("model_file", ["subject01_scaled.osim", "gait10dof18musc.osim"])
def test_body_poses_equal_opensim(model_file):
    """Every body's origin and angle from the FCCF forward kinematics vs OpenSim's at 24 frames of
    the trial (both models; the knee's moving centre included)."""
    ref = pd.read_csv(FIX / "osim_body_poses.csv")
    ref = ref[ref["model"] == model_file]
    fm = build_fccf_model(read_osim(DATA / model_file))
    tf = fm.body_transforms({c: ref[c].to_numpy() for c in COORDS})
    for b in fm.osim.bodies:
        o, a = tf[b]
        np.testing.assert_allclose(o[:, 0], ref[f"{b}_x"], atol=1e-10, err_msg=b)
        np.testing.assert_allclose(o[:, 1], ref[f"{b}_y"], atol=1e-10, err_msg=b)
        np.testing.assert_allclose(np.angle(np.exp(1j * (a - ref[f"{b}_angle"]))), 0, atol=1e-10)
    # the knee's centre does move: tibia origin relative to the femur differs between poses
    d = tf["tibia_r"][0] - tf["femur_r"][0]
    assert np.ptp(np.hypot(d[:, 0], d[:, 1])) > 5e-3


def _hold(fm, pose: dict[str, float]) -> None:
    fm.set_motion({
        c: (lambda t, v=v: np.full(np.shape(t), v), lambda t: np.zeros(np.shape(t)),
            lambda t: np.zeros(np.shape(t)))
        for c, v in pose.items()
    })


def _poses(n: int = 6) -> list[dict[str, float]]:
    ref = pd.read_csv(FIX / "osim_body_poses.csv")
    ref = ref[ref["model"] == "subject01_scaled.osim"].iloc[:: max(1, 24 // n)]
    return [{c: float(r[c]) for c in COORDS} for _, r in ref.iterrows()]


def test_constraints_hold_at_opensim_poses(scaled_fccf):
    """Φ = 0 at the q of the OpenSim-verified forward kinematics with the drivers at the pose."""
    for pose in _poses():
        _hold(scaled_fccf, pose)
        q = scaled_fccf.q_from_coordinates({c: np.array([v]) for c, v in pose.items()})
        assert np.max(np.abs(scaled_fccf.model.phi(q, 0.0))) < 1e-12


def test_static_generalized_forces_are_the_potential_gradient(scaled, scaled_fccf):
    """Holding a pose (q̇ = q̈ = 0, gravity only), the generalized forces from the FCCF driver
    multipliers equal ∂V/∂q_k, V = −Σ m g·r_com, the potential energy from the forward
    kinematics differentiated numerically: the pelvis translations (∂V/∂ty = m g), the knee's
    moving centre (F·∂p/∂q) and the angle drivers are all mapped right."""
    g = np.array(scaled.gravity[:2])

    def potential(pose: dict[str, float]) -> float:
        tf = scaled_fccf.body_transforms({c: np.array([v]) for c, v in pose.items()})
        v = 0.0
        for name, b in scaled.bodies.items():
            o, a = tf[name]
            c, s = np.cos(a[0]), np.sin(a[0])
            mc = b.mass_center
            r = o[0] + np.array([c * mc[0] - s * mc[1], s * mc[0] + c * mc[1]])
            v -= b.mass * float(g @ r)
        return v

    for pose in _poses(4):
        _hold(scaled_fccf, pose)
        q = scaled_fccf.q_from_coordinates({c: np.array([v]) for c, v in pose.items()})
        z = np.zeros_like(q)
        res = inverse_dynamics(scaled_fccf.model, q, z, z, np.zeros(1))
        tau = scaled_fccf.generalized_forces(res, {c: np.array([v]) for c, v in pose.items()})
        h = 1e-6
        for c in COORDS:
            up, dn = dict(pose), dict(pose)
            up[c] += h
            dn[c] -= h
            dvdq = (potential(up) - potential(dn)) / (2 * h)
            assert tau[c][0] == pytest.approx(dvdq, abs=2e-6), c
        assert tau["pelvis_ty"][0] == pytest.approx(
            -sum(b.mass for b in scaled.bodies.values()) * g[1], rel=1e-12)


# ----------------------------------------------------------------------------- coupled joint
def _coupled_pair(rng) -> tuple[Model, CoupledJoint]:
    knee = next(j for j in read_osim(DATA / "subject01_scaled.osim").joints if j.name == "knee_r")
    fx, fy = knee.axes[3].function, knee.axes[4].function

    def w(c, order):
        return np.stack([fx.evaluate(c, order), fy.evaluate(c, order)], axis=1) @ np.array(
            [[np.cos(0.3), np.sin(0.3)], [-np.sin(0.3), np.cos(0.3)]])  # axes rotated by 0.3 rad

    m = Model("pair")
    m.add_body("a", mass=1.0, inertia=0.1)
    m.add_body("b", mass=2.0, inertia=0.2)
    con = CoupledJoint("c", body_i=0, local_i=(0.1, -0.2), body_j=1, local_j=(-0.05, 0.15),
                       translation=w, angle_offset=0.2, angle_scale=-1.3)
    m._joints.append(con)
    m._pattern = None
    return m, con


def test_coupled_joint_jacobian_and_gamma_by_finite_differences(rng):
    m, con = _coupled_pair(rng)
    for _ in range(5):
        q = rng.normal(size=(1, 8))
        q[0, 2:4] *= 1.0 + 0.2 * rng.normal()  # off the unit circle too: Φ_q is exact
        qd, qdd = rng.normal(size=(1, 8)), rng.normal(size=(1, 8))
        t = np.zeros(1)
        jac = np.zeros((2, 8))
        for b, blk in con.jacobian_blocks(q, t):
            jac[:, 4 * b : 4 * b + 4] = blk[0]
        h = 1e-6
        fd = np.stack([(con.phi(q + h * e, t) - con.phi(q - h * e, t))[0] / (2 * h)
                       for e in np.eye(8)], axis=1)
        np.testing.assert_allclose(jac, fd, atol=1e-7)
        # γ: along q(s) = q + s q̇ + s²/2 q̈, Φ̈(0) = Φ_q q̈ − γ
        hs = 1e-4

        def path(s, q=q, qd=qd, qdd=qdd):
            return q + s * qd + 0.5 * s * s * qdd

        phidd = (con.phi(path(hs), t) - 2 * con.phi(path(0.0), t) + con.phi(path(-hs), t)) / hs**2
        gam = con.gamma(q, qd, t)
        np.testing.assert_allclose(jac @ qdd[0] - gam[0], phidd[0], atol=1e-5)
        # the model's grouped assembly gives the constraint's own values
        np.testing.assert_allclose(m.jacobian(q).dense()[0][-2:], jac, atol=1e-15)
        np.testing.assert_allclose(m.gamma(q, qd)[0, -2:], gam[0], atol=1e-15)


def test_coupled_joint_coordinate_recovers_the_angle(rng):
    _, con = _coupled_pair(rng)
    c = np.linspace(-1.0, 1.0, 7)
    th = -1.3 * c + 0.2 + 0.4  # u_i at 0.4 rad
    q = np.zeros((7, 8))
    q[:, 2], q[:, 3] = np.cos(0.4), np.sin(0.4)
    q[:, 6], q[:, 7] = np.cos(th), np.sin(th)
    np.testing.assert_allclose(con.coordinate(q), c, atol=1e-14)


def test_imported_model_jacobian_and_gamma_by_finite_differences(scaled_fccf, rng):
    """The assembled Φ_q and γ of the whole imported model (drivers at a pose) vs finite
    differences of the assembled Φ."""
    pose = _poses(1)[0]
    _hold(scaled_fccf, pose)
    m = scaled_fccf.model
    q = scaled_fccf.q_from_coordinates({c: np.array([v]) for c, v in pose.items()})
    q = q + 1e-3 * rng.normal(size=q.shape)
    qd, qdd = rng.normal(size=q.shape), rng.normal(size=q.shape)
    t = np.zeros(1)
    jac = m.jacobian(q, t).dense()[0]
    h = 1e-6
    fd = np.stack([(m.phi(q + h * e, t) - m.phi(q - h * e, t))[0] / (2 * h)
                   for e in np.eye(m.n_q)], axis=1)
    np.testing.assert_allclose(jac, fd, atol=1e-7)
    hs = 1e-4
    path = [q + s * qd + 0.5 * s * s * qdd for s in (hs, 0.0, -hs)]
    phidd = (m.phi(path[0], t) - 2 * m.phi(path[1], t) + m.phi(path[2], t)) / hs**2
    np.testing.assert_allclose(jac @ qdd[0] - m.gamma(q, qd, t)[0], phidd[0], atol=1e-4)


# ----------------------------------------------------------------------------- synthetic model
SYNTH = FIX / "osim_synthetic.osim"


def test_synthetic_model_poses_equal_opensim():
    """A hand-written model with every frame rotated about z, a PlanarJoint to ground, a
    CustomJoint rotating about −z by 0.8·q + 0.1 with polynomial and SimmSpline translations of q,
    a PinJoint and a WeldJoint: body origins and angles vs OpenSim's at 8 poses."""
    ref = pd.read_csv(FIX / "osim_synthetic_poses.csv")
    fm = build_fccf_model(read_osim(SYNTH))
    assert fm.joint_kind == {"free": "free", "knee": "coupled", "ankle": "revolute",
                             "fix": "weld"}
    assert fm.osim.coordinates["bend"].motion == "coupled"  # as OpenSim (slope 0.8)
    names = fm.coordinate_names
    tf = fm.body_transforms({c: ref[c].to_numpy() for c in names})
    for b in fm.osim.bodies:
        o, a = tf[b]
        np.testing.assert_allclose(o[:, 0], ref[f"{b}_x"], atol=1e-10, err_msg=b)
        np.testing.assert_allclose(o[:, 1], ref[f"{b}_y"], atol=1e-10, err_msg=b)
        np.testing.assert_allclose(np.angle(np.exp(1j * (a - ref[f"{b}_angle"]))), 0, atol=1e-10)
    for _, r in ref.iterrows():  # and the FCCF constraints hold there
        pose = {c: float(r[c]) for c in names}
        _hold(fm, pose)
        q = fm.q_from_coordinates({c: np.array([v]) for c, v in pose.items()})
        assert np.max(np.abs(fm.model.phi(q, 0.0))) < 1e-12


@pytest.mark.parametrize("flag", ["<isEnforced>false</isEnforced>",
                                  "<isDisabled>true</isDisabled>", ""])
def test_a_constraint_that_is_not_enforced_is_no_reason_to_refuse(flag):
    """A CoordinateCouplerConstraint with ``isEnforced`` false (4.x) or ``isDisabled`` (3.x)
    does nothing in OpenSim: the model reads as without it (the same coordinates); an enforced
    one (lumbar_extension = 0.5 pelvis_tilt) removes its dependent coordinate and turns the
    torso by half the pelvis tilt (its angle to the pelvis, less its value at 0)."""
    text = (DATA / "subject01_scaled.osim").read_text(encoding="utf-8")
    coupler = (f'<objects><CoordinateCouplerConstraint name="lumbar_coupler">{flag}'
               '<coupled_coordinates_function name="f">'
               "<LinearFunction><coefficients> 0.5 0</coefficients></LinearFunction>"
               "</coupled_coordinates_function><independent_coordinate_names>pelvis_tilt"
               "</independent_coordinate_names><dependent_coordinate_name>lumbar_extension"
               "</dependent_coordinate_name></CoordinateCouplerConstraint></objects>")
    empty = '<ConstraintSet name="constraintset">\n\t\t\t<objects />'
    assert text.count(empty) == 1
    doc = text.replace(empty, '<ConstraintSet name="constraintset">' + coupler)
    if not flag:
        model = parse_osim(doc, source="c.osim")
        assert model.coupled == {"lumbar_extension": ("pelvis_tilt", "lumbar_coupler")}
        assert "lumbar_extension" not in model.coordinates
        tilt = np.linspace(-0.3, 0.3, 5)
        tf = build_fccf_model(model).body_transforms({"pelvis_tilt": tilt})
        rel = tf["torso"][1] - tf["pelvis"][1]
        np.testing.assert_allclose(rel - rel[2], 0.5 * (tilt - tilt[2]), rtol=0, atol=1e-12)
        return
    model = parse_osim(doc, source="c.osim")
    assert list(model.coordinates) == list(read_osim(DATA / "subject01_scaled.osim").coordinates)
