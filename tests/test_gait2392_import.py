"""gait2392 through the ``.osim`` importer: the sagittal projection (``planar="project"``) and
the 12 ankle muscles derived from it (``musclealloc.muscles.sets.muscle_set_from_osim``).

Independent references: OpenSim 4.6 itself (the ``opensim`` package, on the packaged trimmed
gait2392, which OpenSim reads like the full model: ``tools/trim_gait2392.py --check-opensim``
finds the 12 lengths identical over 27 poses); the 3-D moment-arm formula about a tilted axis
written out here; the hand conversion's printed values (the former ``gait2392_ankle.toml``).
"""

from __future__ import annotations

import math
from importlib import resources

import numpy as np
import osim_synth as syn
import pytest

from fccf.bodies.osim import build_fccf_model, parse_osim, read_osim
from fccf.engine.model import Model
from fccf.exceptions import ModelFileError
from musclealloc.muscles.moment_arms import moment_arms
from musclealloc.muscles.osim import OsimMusclePaths, _body_z
from musclealloc.muscles.paths import JointAngle, attach_muscles, path_geometry
from musclealloc.muscles.sets import (
    GAIT2392_OSIM,
    PathPointDef,
    load_muscle_set,
    muscle_set_from_osim,
    read_muscle_set,
    scale_muscle_set,
    write_muscle_set,
)

OSIM = resources.files("musclealloc") / "data" / "muscles" / GAIT2392_OSIM
ANKLE_AXIS = np.array([-0.10501355, -0.17402245, 0.97912632])  # ankle_r rotation1, tibia frame
KNEE = JointAngle("thigh_r", "leg_r", sign=-1.0)
ANKLE = JointAngle("leg_r", "foot_r", sign=1.0, offset=math.pi / 2)
NOT_KNEE = ("soleus", "tib_post", "flex_dig", "flex_hal", "tib_ant", "per_brev", "per_long",
            "per_tert", "ext_dig", "ext_hal")


@pytest.fixture(scope="module")
def projected():
    return build_fccf_model(read_osim(OSIM, planar="project"))


# ------------------------------------------------------------------------------ the projection
def test_projection_names_what_it_holds_and_folds(projected):
    """gait2392 (pelvis + right leg): pelvis list/rotation/tz, hip adduction/rotation, subtalar
    (axis 97° from z) and mtp (35.5°) held at their defaults (0); the ankle's axis (−0.105,
    −0.174, 0.979), 11.727° from z, folded onto z; the rest kept."""
    proj = projected.osim.projection
    assert proj is not None and proj.max_axis_tilt_deg == 20.0
    assert proj.held == {c: 0.0 for c in (
        "pelvis_list", "pelvis_rotation", "pelvis_tz", "hip_adduction_r", "hip_rotation_r",
        "subtalar_angle_r", "mtp_angle_r")}
    assert list(proj.folded) == ["ankle_r"]
    coord, axis, tilt = proj.folded["ankle_r"]
    assert coord == "ankle_angle_r"
    np.testing.assert_allclose(axis, ANKLE_AXIS)
    unit = ANKLE_AXIS / np.linalg.norm(ANKLE_AXIS)
    assert tilt == pytest.approx(math.degrees(math.acos(unit[2])), abs=1e-9)
    assert tilt == pytest.approx(11.727, abs=1e-3)
    assert projected.coordinate_names == ["pelvis_tilt", "pelvis_tx", "pelvis_ty",
                                          "hip_flexion_r", "knee_angle_r", "ankle_angle_r"]
    assert projected.joint_kind["knee_r"] == "coupled"  # the moving knee centre is kept
    assert projected.joint_kind["subtalar_r"] == projected.joint_kind["mtp_r"] == "weld"


def test_strict_reading_of_gait2392_names_the_first_out_of_plane_axis():
    with pytest.raises(ModelFileError, match=r"joint 'ground_pelvis', axis 'rotation2'.*"
                                             r"'pelvis_list'.*out of the sagittal plane"):
        read_osim(OSIM)


def test_a_smaller_tilt_bound_holds_the_ankle_and_hold_names_coordinates():
    m = read_osim(OSIM, planar="project", max_axis_tilt_deg=10.0, hold={"knee_angle_r": -0.5})
    assert m.projection.held["ankle_angle_r"] == 0.0 and not m.projection.folded
    assert m.projection.held["knee_angle_r"] == -0.5
    assert "knee_angle_r" not in m.coordinates


def _hinge(axes: list[str], *, coords=("q",), ori: str = "0 0 0") -> str:
    joint = syn.custom("j1", "ground", "b1", list(coords), axes)
    if ori != "0 0 0":
        joint = joint.replace("<orientation>0 0 0</orientation>",
                              f"<orientation>{ori}</orientation>", 1)
    return syn.document([syn.body("b1")], [joint])


@pytest.mark.parametrize(
    ("text", "match"),
    [
        (_hinge(syn.planar_pendulum_axes(), ori="0.1 0 0"),
         r"joint 'j1', frame 'ground_offset'.*rotates about x or y.*not projectable"),
        (_hinge([syn.transform_axis("rotation1", "q", "0 0 1", syn.linear()),
                 syn.transform_axis("rotation2", "q", "1 0 1", syn.linear())]),
         r"joint 'j1', axis 'rotation2': coordinate 'q' rotates up to -3 rad \(-172°\) over its "
         r"range about an axis 45.0° from z: not projectable \(rotations up to 20° are "
         r"dropped\)"),
        (_hinge([syn.transform_axis("rotation1", "q", "0 0 1", syn.linear()),
                 syn.transform_axis("rotation2", "p", "1 0 0", syn.linear(1.0, 0.1))],
                coords=("q", "p")).replace('<Coordinate name="p"><default_value>0.0<',
                                           '<Coordinate name="p"><default_value>0.2<'),
         r"joint 'j1', axis 'rotation2': coordinate 'p' held at 0.2 rotates 0.3 rad \(17.2°\) "
         r"about an axis not along z: not projectable \(hold it at a value without rotation\) "
         r"\(rotations up to 1° are dropped\)"),
        (_hinge([syn.transform_axis("rotation1", "q", "0 0 1", syn.linear()),
                 syn.transform_axis("rotation2", "", "0 1 0", syn.constant(0.4))]),
         r"joint 'j1', axis 'rotation2': constant rotation 0.4 rad \(22.9°\) about an axis not "
         r"along z: not projectable \(rotations up to 20° are dropped\)"),
        (_hinge([syn.transform_axis("rotation1", "q", "0 0 1", syn.linear()),
                 syn.transform_axis("translation1", "q", "1 0 1", syn.linear())]),
         r"coordinate 'q' translates along an axis with a z component and moves in the plane "
         r"too: not projectable"),
    ],
    ids=["frame-rotated-about-x", "coordinate-in-and-out-of-plane", "held-at-a-rotation",
         "constant-rotation-beyond-the-tilt-bound", "translation-with-z"],
)
def test_joints_that_cannot_be_projected_are_named(text, match):
    with pytest.raises(ModelFileError, match=match):
        parse_osim(text, source="bad.osim", planar="project")


def test_a_default_that_tilts_out_of_the_plane_is_held_at_zero_and_small_tilts_dropped():
    """A pendulum on a CustomJoint to ground (rotation q about z) with an out-of-plane
    coordinate p about x and a constant rotation about y. p's default 0.2 rad (11.5°, as
    DynamicJumperModel's hip adduction, −6°) tilts the body out of the plane: p is held at 0,
    where it does not (its default reported in ``zeroed``); the constant −0.8° about y (as
    leg6dof9musc's pelvis) is dropped (``dropped``), and so is p's own tilt held at a default of
    0.5° (at most 1°). Each projected model then equals the same pendulum written without them:
    the same body angle and origin at every q (a different formulation: the model without the
    tilts), and the strict reading names the constant rotation and says the projection drops
    it::

        ground o---- b1   (q about z; p about x held; −0.8° about y dropped)
    """
    def pendulum(p_default: float, const_y: float | None) -> str:
        axes = [syn.transform_axis("rotation1", "q", "0 0 1", syn.linear()),
                syn.transform_axis("rotation2", "p", "1 0 0", syn.linear())]
        if const_y is not None:
            axes.append(syn.transform_axis("rotation3", "", "0 1 0", syn.constant(const_y)))
        joint = syn.custom("j1", "ground", "b1", ["q", "p"], axes, c_tr="-0.4 0.1 0.05")
        joint = joint.replace('<Coordinate name="p"><default_value>0.0<',
                              f'<Coordinate name="p"><default_value>{p_default}<')
        return syn.document([syn.body("b1", com="0.1 -0.2 0")], [joint])

    plain = build_fccf_model(parse_osim(pendulum(0.0, None), source="plain.osim",
                                        planar="project"))
    q = {"q": np.linspace(-1.0, 1.2, 7)}
    ref = plain.body_transforms(q)["b1"]
    m = parse_osim(pendulum(0.2, -0.0139136), source="tilted.osim", planar="project")
    assert m.projection.held == {"p": 0.0} and m.projection.zeroed == {"p": 0.2}
    assert m.projection.dropped == {"j1.rotation3": pytest.approx(math.degrees(-0.0139136))}
    small = parse_osim(pendulum(math.radians(0.5), None), source="small.osim", planar="project")
    assert small.projection.held == {"p": pytest.approx(math.radians(0.5))}
    assert small.projection.dropped == {"j1.rotation2": pytest.approx(0.5)}
    assert not small.projection.zeroed
    for om in (m, small):
        got = build_fccf_model(om).body_transforms(q)["b1"]
        np.testing.assert_allclose(got[0], ref[0], atol=1e-15)
        np.testing.assert_allclose(got[1], ref[1], atol=1e-15)
    with pytest.raises(ModelFileError, match=r"joint 'j1', axis 'rotation2' \(1 0 0\): rotation "
                                             r"driven by coordinate 'p'"):
        parse_osim(pendulum(0.0, -0.0139136), source="tilted.osim")
    text = _hinge([syn.transform_axis("rotation1", "q", "0 0 1", syn.linear()),
                   syn.transform_axis("rotation3", "", "0 1 0", syn.constant(-0.0139136))])
    with pytest.raises(ModelFileError, match=r"axis 'rotation3' \(0 1 0\): constant rotation "
                       r"-0.0139136 rad \(-0.797°\) about an axis not along z: out of the "
                       r'sagittal plane; planar = "project" drops it$'):
        parse_osim(text, source="tilted.osim")


def test_projection_option_errors():
    text = _hinge(syn.planar_pendulum_axes())
    with pytest.raises(ModelFileError, match="planar must be 'strict' or 'project'"):
        parse_osim(text, source="m.osim", planar="flat")
    with pytest.raises(ModelFileError, match=r"hold names unknown coordinates \['nope'\]"):
        parse_osim(text, source="m.osim", planar="project", hold=["nope"])
    with pytest.raises(ModelFileError, match="need planar='project'"):
        parse_osim(text, source="m.osim", hold=["q"])


# ------------------------------------------------------------------ against OpenSim itself
def _opensim_model():
    osim = pytest.importorskip("opensim")
    with resources.as_file(OSIM) as p:
        model = osim.Model(str(p))
    return model, model.initSystem()


def _opensim(model, state, poses, names, coords):
    cs = model.getCoordinateSet()
    lengths = np.zeros((len(poses), len(names)))
    arms = np.zeros((len(poses), len(names), len(coords)))
    for i, pose in enumerate(poses):
        for c, v in pose.items():
            cs.get(c).setValue(state, float(v), False)
        model.realizePosition(state)
        for k, n in enumerate(names):
            mus = model.getMuscles().get(n)
            lengths[i, k] = mus.getLength(state)
            for j, c in enumerate(coords):
                arms[i, k, j] = mus.computeMomentArm(state, cs.get(c))
    return lengths, arms


@pytest.mark.opensim
def test_projected_paths_equal_opensims_where_the_projection_is_exact(projected):
    """24 poses with the folded ankle at 0 (hip flexion −0.5…0.9 rad, knee −2.0…0.1 rad, pelvis
    tilted and moved): the importer's 3-D lengths of the 12 muscles (out-of-plane offsets kept)
    equal OpenSim's to ≤ 0.01 mm (measured 1e-16 m) and the moment arms about hip flexion and
    the knee (the coupled knee: the tibia's translation splines) to ≤ 0.05 mm (measured 1e-9 m).
    """
    paths = OsimMusclePaths(projected)
    rng = np.random.default_rng(2392)
    poses = [{"pelvis_tilt": rng.uniform(-0.2, 0.2), "pelvis_tx": rng.uniform(-1, 1),
              "pelvis_ty": rng.uniform(0.8, 1.0), "hip_flexion_r": rng.uniform(-0.5, 0.9),
              "knee_angle_r": rng.uniform(-2.0, 0.1), "ankle_angle_r": 0.0} for _ in range(24)]
    coords = ["hip_flexion_r", "knee_angle_r"]
    model, state = _opensim_model()
    ref_l, ref_r = _opensim(model, state, poses, paths.names, coords)
    values = {c: np.array([p[c] for p in poses]) for c in poses[0]}
    np.testing.assert_allclose(paths.lengths(values), ref_l, rtol=0, atol=1e-5)
    arms = paths.moment_arms(values)
    idx = [paths.coordinates.index(c) for c in coords]
    np.testing.assert_allclose(arms[:, :, idx], ref_r, rtol=0, atol=5e-5)


@pytest.mark.opensim
def test_the_folded_ankle_error_is_the_axis_tilt(projected):
    """At the reference pose (all coordinates 0, every frame parallel to the ground) the paths
    coincide, but OpenSim's ankle moment arm is about the tilted axis ``a``: for each straight
    segment crossing the ankle, with ``p`` its foot-side end, ``c`` the ankle centre and ``e`` the
    unit pull from ``p`` towards the other end, ``r = e · (a × (p − c))`` (OpenSim) against
    ``e · (ẑ × (p − c))`` (the folded joint, about z). Both equal these closed forms to 1e-9 m;
    their difference, ``e · ((a − ẑ) × (p − c))``, is the error the fold introduces: up to
    6.0 mm here (peroneus brevis; |a − ẑ| = 2 sin(11.73°/2) = 0.204)."""
    paths = OsimMusclePaths(projected)
    tf = projected.body_transforms({})
    z = _body_z(projected)
    foot = {"talus_r", "calcn_r", "toes_r"}
    ankle_c = np.r_[tf["talus_r"][0][0], z["talus_r"]]
    def pos(pt):
        o, a = tf[pt.body]
        c, s = math.cos(a[0]), math.sin(a[0])
        x, y, w = pt.location
        return np.array([o[0, 0] + c * x - s * y, o[0, 1] + s * x + c * y, z[pt.body] + w])
    expect_osim, expect_fold = [], []
    for m in paths.muscles:
        pts = [p for p in m.points if p.kind != "conditional" or p.range[0] <= 0.0 <= p.range[1]]
        r_a = r_z = 0.0
        for p0, p1 in zip(pts[:-1], pts[1:], strict=True):
            if (p0.body in foot) == (p1.body in foot):
                continue
            pf, po = (pos(p1), pos(p0)) if p1.body in foot else (pos(p0), pos(p1))
            e = (po - pf) / np.linalg.norm(po - pf)
            r_a += float(e @ np.cross(ANKLE_AXIS / np.linalg.norm(ANKLE_AXIS), pf - ankle_c))
            r_z += float(e @ np.cross([0.0, 0.0, 1.0], pf - ankle_c))
        expect_osim.append(r_a)
        expect_fold.append(r_z)
    model, state = _opensim_model()
    _, ref_r = _opensim(model, state, [{"ankle_angle_r": 0.0}], paths.names, ["ankle_angle_r"])
    ours = paths.moment_arms({"ankle_angle_r": np.zeros(1)})[0, :,
                                                            paths.coordinates.index("ankle_angle_r")]
    np.testing.assert_allclose(ref_r[0, :, 0], expect_osim, atol=1e-9)
    np.testing.assert_allclose(ours, expect_fold, atol=1e-9)
    err = np.abs(np.subtract(expect_osim, expect_fold))
    assert 1e-3 < err.max() < 0.204 * 0.1  # mm-sized, below |a − ẑ| × 10 cm


# --------------------------------------------------------------- the derived ankle muscle set
def test_packaged_set_is_the_importers_derivation():
    """The packaged ``gait2392_ankle`` is what ``muscle_set_from_osim`` derives from the packaged
    trimmed gait2392 (rounded to 1 µm): same muscles in the same order, parameters, points (d, n,
    w), conditions."""
    derived = muscle_set_from_osim(decimals=6, muscles=[f"{m}_r" for m in (
        "med_gas", "lat_gas", "soleus", "tib_post", "flex_dig", "flex_hal", "tib_ant",
        "per_brev", "per_long", "per_tert", "ext_dig", "ext_hal")])
    shipped = read_muscle_set(resources.files("musclealloc") / "data" / "muscles"
                              / "gait2392_ankle.toml")
    assert [m.name for m in derived.muscles] == [m.name for m in shipped.muscles]
    for a, b in zip(derived.muscles, shipped.muscles, strict=True):
        assert a.params == b.params, a.name
        assert [(p.segment, p.d, p.n, p.w, p.condition) for p in a.path] == [
            (p.segment, p.d, p.n, p.w, p.condition) for p in b.path], a.name
    assert derived.generic_lengths["thigh"] == shipped.generic_lengths["thigh"]
    assert derived.generic_lengths["leg"] == shipped.generic_lengths["leg"]


def test_derived_set_keeps_the_hand_conversion_in_plane_and_adds_the_offsets():
    """In the sagittal plane the importer gives the hand conversion's numbers (its SOURCES.md
    examples: Achilles insertion foot (−0.04877, −0.01095), soleus origin leg (0.1533, −0.0024);
    the gastrocnemius femur points within 1 µm — the hand conversion evaluated the knee splines
    with scipy, the importer with OpenSim's SimmSpline); what differs is w, gait2392's z: soleus
    origin 0.0071 m (its tibia_r z), Achilles 0.00262 m (calcn_r z −0.0053 plus the subtalar
    joint's z offset 0.00792 from the ankle centre), peroneus longus origin 0.0362 m."""
    ms = load_muscle_set()
    sol = ms["soleus_r"]
    assert (sol.path[0].d, sol.path[0].n, sol.path[0].w) == (0.1533, -0.0024, 0.0071)
    assert (sol.path[-1].d, sol.path[-1].n) == (-0.04877, -0.01095)
    assert sol.path[-1].w == pytest.approx(0.00262, abs=1e-6)
    assert ms["per_long_r"].path[0].w == pytest.approx(0.0362, abs=1e-4)
    gas = ms["med_gas_r"].path
    assert gas[0].d == pytest.approx(0.393091, abs=1e-6)
    assert gas[1].n == pytest.approx(-0.025426, abs=1e-6)


def _leg(lengths):
    m = Model("leg")
    m.add_body("thigh_r", mass=7.0, inertia=0.1, points={"hip": (0, 0), "knee": (lengths[0], 0)})
    m.add_body("leg_r", mass=3.0, inertia=0.04, points={"knee": (0, 0), "ankle": (lengths[1], 0)})
    m.add_body("foot_r", mass=1.0, inertia=0.004, points={"ankle": (0, 0)})
    m.add_revolute("knee_joint", body_i="thigh_r", point_i="knee", body_j="leg_r",
                   point_j="knee")
    m.add_revolute("ankle_joint", body_i="leg_r", point_i="ankle", body_j="foot_r",
                   point_j="ankle")
    return m


def _leg_q(lengths, flex, dorsi):
    n = len(flex)
    q = np.zeros((n, 12))
    a1 = np.full(n, -np.pi / 2)
    a2 = a1 - flex
    a3 = a2 + np.pi / 2 + dorsi
    knee = lengths[0] * np.stack([np.cos(a1), np.sin(a1)], 1)
    ankle = knee + lengths[1] * np.stack([np.cos(a2), np.sin(a2)], 1)
    for b, (r, a) in enumerate(((np.zeros((n, 2)), a1), (knee, a2), (ankle, a3))):
        q[:, 4 * b: 4 * b + 2] = r
        q[:, 4 * b + 2] = np.cos(a)
        q[:, 4 * b + 3] = np.sin(a)
    return q


def _planar_lengths(ms, flex, dorsi):
    lengths = (ms.generic_lengths["thigh"], ms.generic_lengths["leg"])
    paths = attach_muscles(ms, _leg(lengths),
                           bodies={"thigh": "thigh_r", "leg": "leg_r", "foot": "foot_r"})
    q = _leg_q(lengths, flex, dorsi)
    return (path_geometry(paths, q).l_mt, moment_arms(paths, None, q, joint=KNEE).values,
            paths.names)


@pytest.mark.opensim
def test_planar_set_lengths_equal_opensims_at_the_neutral_ankle():
    """The shipped planar set on a generic planar leg (pin knee) against full 3-D OpenSim, ankle
    at 0, 21 knee angles over Winter's range (0–60° flexion): the 10 muscles that do not cross
    the knee have OpenSim's lengths to ≤ 0.01 mm (the offsets w kept; measured 1e-16 m) and
    no knee moment arm; the hand conversion (w dropped) was up to 18.7 mm short (peroneus
    longus, flexor digitorum 9.8 mm at the neutral ankle). The gastrocnemii cross the
    pin knee, which is exact only at knee_angle_r = 0 (gait2392's tibia translates with the
    knee angle)."""
    ms = load_muscle_set()
    flex = np.linspace(0.0, math.radians(60.0), 21)
    dorsi = np.zeros_like(flex)
    lengths, r_knee, names = _planar_lengths(ms, flex, dorsi)
    hand = scale_muscle_set(ms, segment_scales={"thigh": 1.0, "leg": 1.0, "foot": 1.0})
    for m in hand.muscles:
        m.path[:] = [PathPointDef(p.segment, p.d, p.n, p.condition) for p in m.path]
    l_hand, _, _ = _planar_lengths(hand, flex, dorsi)
    # OpenSim knee_angle_r from the planar flexion: the thigh axis (hip -> knee centre) is
    # 0.01137 rad behind the femur's -y axis (the knee centre 4.5 mm behind the hip)
    fm = build_fccf_model(read_osim(OSIM, planar="project"))
    tf = fm.body_transforms({})
    kc = tf["tibia_r"][0][0] - tf["femur_r"][0][0]
    phi = math.atan2(-kc[0], -kc[1])
    assert phi == pytest.approx(0.01137, abs=1e-5)
    model, state = _opensim_model()
    poses = [{"knee_angle_r": -f - phi, "ankle_angle_r": 0.0} for f in flex]
    ref_l, _ = _opensim(model, state, poses, names, [])
    cols = [names.index(f"{m}_r") for m in NOT_KNEE]
    np.testing.assert_allclose(lengths[:, cols], ref_l[:, cols], rtol=0, atol=1e-5)
    np.testing.assert_allclose(r_knee[:, cols], 0.0, atol=1e-9)
    short = ref_l - l_hand
    assert short[:, names.index("per_long_r")].max() > 0.018
    assert short[:, names.index("flex_dig_r")].max() > 0.009
    gas = [names.index("med_gas_r"), names.index("lat_gas_r")]
    l_zero, _, _ = _planar_lengths(ms, np.array([-phi]), np.zeros(1))  # knee_angle_r = 0
    ref_zero, _ = _opensim(model, state, [{"knee_angle_r": 0.0, "ankle_angle_r": 0.0}], names, [])
    np.testing.assert_allclose(l_zero[0, gas], ref_zero[0, gas], rtol=0, atol=1e-5)


def test_out_of_plane_offsets_round_trip_and_scale(tmp_path):
    ms = load_muscle_set()
    for ext in ("toml", "csv"):
        back = read_muscle_set(write_muscle_set(ms, tmp_path / f"set.{ext}"))
        assert [p.w for m in back.muscles for p in m.path] == [
            p.w for m in ms.muscles for p in m.path]
    scaled = scale_muscle_set(ms, segment_scales={"thigh": 1.1, "leg": 0.9, "foot": 1.2})
    assert scaled["soleus_r"].path[0].w == pytest.approx(0.0071 * 0.9)
    assert scaled["soleus_r"].path[-1].w == pytest.approx(ms["soleus_r"].path[-1].w * 1.2)


def test_a_held_coordinate_that_moves_in_the_ik_file_is_said(projected, tmp_path):
    """The projection holds hip_adduction_r at 0; an IK file (in degrees) that moves it −7.5 to
    6° (as OpenSim's gait2354 subject01 walk does) is followed by OpenSim's tools, whose inverse
    dynamics then differ from the package's by up to 15 N·m. The package had dropped the column
    without a word; it now warns, naming it, its held value and its span in rad (−7.5° =
    −0.1309 rad); a held column at its held value says nothing."""
    import warnings

    from fccf.bodies.osim import inverse_dynamics_from_ik
    from fccf.motion.io import write_sto

    t = np.linspace(0.0, 1.0, 51)
    cols = {"time": t}
    for c in projected.coordinate_names:
        cols[c] = np.zeros_like(t)
    cols["pelvis_ty"] = np.full_like(t, 0.9)
    cols["hip_adduction_r"] = -7.5 + 13.5 * t
    cols["pelvis_list"] = np.zeros_like(t)
    ik = write_sto(tmp_path / "ik.mot", cols, in_degrees=True)
    with warnings.catch_warnings(record=True) as w:
        warnings.simplefilter("always")
        inverse_dynamics_from_ik(projected, ik)
    said = [str(x.message) for x in w if "planar projection" in str(x.message)]
    assert len(said) == 1, said
    assert "coordinate 'hip_adduction_r' is held at 0 " in said[0]
    assert f"spans {np.deg2rad(-7.5):g} to {np.deg2rad(6.0):g}" in said[0]
