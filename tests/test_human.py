"""Tests of the planar 15-body human model (:mod:`fccf.bodies.human`).

Standing reference posture (seen from the right, x forward, y up; left and right overlap)::

            o  vertex                       head: u down, origin = neck, CoM above the neck
            |
     neck   +---- shoulder_r/l  (at the neck point)
            |  |                            thorax_abdomen: neck -> lumbar
            |  o elbow                      arm: shoulder -> elbow -> wrist -> hand, hanging
   lumbar   +  |
            |  o wrist                      pelvis: lumbar -> hip
     hip    +  |
            |                               thigh: hip -> knee
     knee   +
            |                               leg: knee -> ankle
    ankle   +                               foot: u forward, origin = ankle (0.25 L_f above
     heel o-+----------o toe                      the sole), heel 0.25 L_f behind, toe L_f ahead
   y = 0 ======================= ground           of the heel; CoM on the heel-toe line
"""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from paper_table1 import paper_table

from fccf.bodies.anthropometry import segment_table
from fccf.bodies.human import (
    FOOT_ANKLE_HEIGHT_FRACTION,
    LOWER_BODY,
    RIGHT_LEG,
    SEGMENT_NAMES,
    build_human_model,
    posture,
    set_motion,
    standing_posture,
)
from fccf.engine.inverse import inverse_dynamics
from fccf.engine.kinematics import analyse_kinematics
from fccf.exceptions import ModelError

G = 9.81



@pytest.fixture(scope="module")
def female_table() -> pd.DataFrame:
    """Segment table of the paper's subject: adult female, 1.63 m, 54 kg."""
    return segment_table(sex="female", age_group="adult", height=1.63, mass=54.0)


@pytest.fixture(scope="module")
def leg_table() -> pd.DataFrame:
    """Round numbers for hand calculations (only the leg rows)."""
    return pd.DataFrame(
        {
            "length_m": [0.40, 0.40, 0.24],
            "mass_kg": [6.0, 3.0, 1.0],
            "com_from_proximal_m": [0.16, 0.18, 0.10],
            "inertia_kgm2": [0.10, 0.04, 0.004],
        },
        index=["thigh", "leg", "foot"],
    )


# ------------------------------------------------------------------------------ full model
def test_full_model_counts_and_assembly(female_table):
    """15 bodies: n_q = 4·15 = 60; scleronomic equations 15 unit vectors + 14·2 revolute = 43;
    DOF = 60 − 43 = 17; drivers: root_position (2) + root_angle (1) + 14 joints = 17 equations."""
    hm = build_human_model(female_table)
    m = hm.model
    assert [b.name for b in m.bodies] == list(SEGMENT_NAMES)
    assert m.n_q == 60
    assert m.n_bodies + sum(c.n_eq for c in m.joints) == 43
    assert len(m.joints) == 14
    assert m.dof == 17
    assert sum(c.n_eq for c in m.drivers) == 17
    assert m.n_c == m.n_q
    assert hm.root == "pelvis" and hm.root_point == "lumbar"
    assert set(hm.joints) == {
        "neck", "lumbar", "shoulder_r", "elbow_r", "wrist_r", "shoulder_l", "elbow_l", "wrist_l",
        "hip_r", "knee_r", "ankle_r", "hip_l", "knee_l", "ankle_l",
    }
    for j in hm.joints.values():
        assert m.constraint(j.driver).kind == "relative_angle"
        assert m.constraint(j.revolute).kind == "revolute"
    res = analyse_kinematics(m, np.array([0.0]))
    assert res.max_position_residual < 1e-10
    np.testing.assert_allclose(res.q[0], standing_posture(hm), atol=1e-10)
    np.testing.assert_allclose(hm.joint_angles(res.q).to_numpy(), 0.0, atol=1e-12)


def test_total_mass_and_standing_com_height(female_table):
    """Stack the standing segments up from the floor (y = 0 at the sole), for the table t:

        ankle  = 0.25 L_foot                  (ankle height fraction of the foot length)
        knee   = ankle + L_leg,   hip = knee + L_thigh,
        lumbar = hip + L_pelvis,  neck = lumbar + L_thorax_abdomen
        CoM heights: foot 0 (on the heel-toe line), leg knee − c_leg, thigh hip − c_thigh,
        pelvis lumbar − c_pelvis, thorax neck − c_thorax, head neck + c_head (the head's c is
        measured up from the neck), upper arm neck − c_ua (shoulder at the neck point),
        forearm neck − L_ua − c_fa, hand neck − L_ua − L_fa − c_hand.

    For the 1.63 m, 54 kg adult female of fccf.bodies.anthropometry (default source): ankle 0.05363,
    knee 0.45982, hip 0.80604, lumbar 0.97653, neck 1.30335 m; CoM heights foot 0, leg 0.28045,
    thigh 0.68098, pelvis 0.95863, thorax 1.09745, head 1.38058, upper arm 1.15460, forearm
    0.93165, hand 0.74188 m; Σ m = 54 kg (masses normalised) and Σ m·y / Σ m = 0.89074 m.
    """
    t = female_table
    L, c, m = t["length_m"], t["com_from_proximal_m"], t["mass_kg"]
    ankle = FOOT_ANKLE_HEIGHT_FRACTION * L["foot"]
    knee = ankle + L["leg"]
    hip = knee + L["thigh"]
    lumbar = hip + L["pelvis"]
    neck = lumbar + L["thorax_abdomen"]
    y = {
        "foot": 0.0,
        "leg": knee - c["leg"],
        "thigh": hip - c["thigh"],
        "pelvis": lumbar - c["pelvis"],
        "thorax_abdomen": neck - c["thorax_abdomen"],
        "head": neck + c["head"],
        "upper_arm": neck - c["upper_arm"],
        "forearm": neck - L["upper_arm"] - c["forearm"],
        "hand": neck - L["upper_arm"] - L["forearm"] - c["hand"],
    }
    count = {s: (1 if s in ("head", "thorax_abdomen", "pelvis") else 2) for s in y}
    mass = sum(count[s] * m[s] for s in y)
    com_y = sum(count[s] * m[s] * y[s] for s in y) / mass

    hm = build_human_model(t)
    q = standing_posture(hm)
    assert hm.total_mass == pytest.approx(mass, rel=1e-12)
    com = hm.whole_body_com(q)
    assert com.shape == (1, 2)
    assert com[0, 1] == pytest.approx(com_y, abs=1e-12)
    if segment_table is not None:
        assert mass == pytest.approx(54.0, rel=1e-12)
        assert com_y == pytest.approx(0.89074, abs=5e-6)
    lm = hm.landmark_positions(q)
    for name, height in (("ankle_r", ankle), ("knee_l", knee), ("hip_r", hip),
                         ("lumbar", lumbar), ("neck", neck), ("shoulder_l", neck)):
        assert lm[name][0, 1] == pytest.approx(height, abs=1e-12), name
    assert lm["vertex"][0, 1] == pytest.approx(neck + L["head"], abs=1e-12)
    for side in "rl":
        assert lm[f"heel_{side}"][0, 1] == pytest.approx(0.0, abs=1e-12)
        assert lm[f"toe_{side}"][0, 1] == pytest.approx(0.0, abs=1e-12)
        # heel 0.25 L behind the ankle, toe L ahead of the heel
        assert lm[f"heel_{side}"][0, 0] == pytest.approx(-0.25 * L["foot"], abs=1e-12)
        assert lm[f"toe_{side}"][0, 0] == pytest.approx(0.75 * L["foot"], abs=1e-12)


def test_frames_follow_conventions(female_table):
    """u = (0, −1) for all segments but the feet (u = (1, 0)); CoM at the local origin; the
    reference origin of a limb is at ξ = −com_from_proximal, of the head at ξ = +c."""
    hm = build_human_model(female_table)
    q = standing_posture(hm)
    for i, b in enumerate(hm.model.bodies):
        u = q[4 * i + 2 : 4 * i + 4]
        expect = (1.0, 0.0) if b.name.startswith("foot") else (0.0, -1.0)
        np.testing.assert_allclose(u, expect, atol=1e-12)
    t = female_table
    assert hm.model.body("thigh_r").point("hip") == pytest.approx(
        (-t.loc["thigh", "com_from_proximal_m"], 0.0))
    assert hm.model.body("head").point("neck") == pytest.approx(
        (t.loc["head", "com_from_proximal_m"], 0.0))
    # foot: CoM on the heel-toe line at c from the heel -> ankle at
    # (ξ, η) = (0.25 L − c, 0.25 L)
    Lf, cf = t.loc["foot", "length_m"], t.loc["foot", "com_from_proximal_m"]
    assert hm.model.body("foot_l").point("ankle") == pytest.approx((0.25 * Lf - cf, 0.25 * Lf))


# ------------------------------------------------------------------------------ sub-models
def test_sub_models_from_the_same_definition(female_table):
    """Right leg: 3 bodies, 12 coordinates, 3 + 2·2 = 7 scleronomic equations, DOF = 12 − 7 = 5
    = 3 (planar root thigh_r) + 2 (knee, ankle); 5 driver equations. Lower body: 7 bodies, 28
    coordinates, 7 + 6·2 = 19 equations, DOF = 9 = 3 + 6 (hips, knees, ankles)."""
    full = build_human_model(female_table)
    leg = build_human_model(female_table, segments=list(RIGHT_LEG))
    low = build_human_model(female_table, segments=list(LOWER_BODY))
    assert leg.model.n_bodies == 3 and leg.model.n_q == 12
    assert leg.model.n_bodies + sum(c.n_eq for c in leg.model.joints) == 7
    assert leg.model.dof == 5 and sum(c.n_eq for c in leg.model.drivers) == 5
    assert leg.root == "thigh_r" and leg.root_point == "hip"
    assert set(leg.joints) == {"knee_r", "ankle_r"}
    assert low.model.n_bodies == 7 and low.model.n_q == 28
    assert low.model.n_bodies + sum(c.n_eq for c in low.model.joints) == 19
    assert low.model.dof == 9 and low.root == "pelvis"
    # same bodies, same points, same standing poses as in the full model
    for sub in (leg, low):
        for b in sub.model.bodies:
            fb = full.model.body(b.name)
            assert (b.mass, b.inertia) == (fb.mass, fb.inertia)
            assert b.points == fb.points
            np.testing.assert_allclose(sub.model.reference_pose[b.name],
                                       full.model.reference_pose[b.name], atol=1e-14)
        res = analyse_kinematics(sub.model, np.array([0.0]))
        assert res.max_position_residual < 1e-10
    assert leg.landmarks["hip_r"] == ("thigh_r", "hip")
    assert low.landmarks["lumbar"] == ("pelvis", "lumbar")


def test_static_leg_driver_moments(leg_table):
    """Driven right leg (thigh L 0.40 m, m 6 kg, c 0.16; leg 0.40, 3 kg, 0.18; foot 0.24, 1 kg,
    c 0.10 from the heel), hip fixed, thigh u at −60° (30° of hip flexion), knee flexion 60°,
    ankle dorsiflexion 0: leg u at −120°, foot u at −30°.

    Relative to the knee: leg CoM = 0.18 (cos −120°, sin −120°) → dx = −0.09 m;
    ankle = 0.40 (cos −120°, ·) = (−0.20, −0.3464); foot CoM in the foot frame, from the ankle:
    heel (−0.06, −0.06), CoM = heel + 0.10 (1, 0) = (0.04, −0.06); rotated by −30°:
    0.04 (0.8660, −0.5) − 0.06 (0.5, 0.8660) = (0.004641, −0.071962) → dx = −0.195359 m.

    Leg + foot in equilibrium about the knee: M + Σ (r − r_knee) × (0, −m g) = 0, so the knee
    driver moment on the leg (CCW +) is M = g Σ m dx = 9.81 (3·(−0.09) + 1·(−0.195359))
    = −4.56517 N·m: clockwise, i.e. a knee flexor moment (extensor moment −4.565 N·m, since
    knee flexion = −θ) holding the shank behind the vertical.
    Ankle: M = 9.81 · 1 · 0.004641 = 0.04553 N·m. Hip (root_angle driver, on the thigh): dx
    thigh 0.16 cos(−60°) = 0.08, leg 0.20 − 0.09 = 0.11, foot 0.20 − 0.195359 = 0.004641:
    M = 9.81 (6·0.08 + 3·0.11 + 1·0.004641) = 7.99163 N·m (CCW: a hip flexor moment).
    Hip reaction (root_position driver force on the thigh) = (0, 10 kg · 9.81) = (0, 98.1) N;
    the knee joint carries (0, 4 · 9.81) = (0, 39.24) N up on the leg.
    """
    hm = build_human_model(leg_table, segments=list(RIGHT_LEG))
    assert hm.total_mass == pytest.approx(10.0)
    time = np.linspace(0.0, 1.0, 6)
    hip = np.tile([0.1, 0.9], (6, 1))
    set_motion(
        hm,
        time=time,
        root_position=hip,
        root_angle=np.full(6, np.deg2rad(-60.0)),
        joint_angles={"knee_r": np.full(6, np.deg2rad(60.0)), "ankle_r": np.zeros(6)},
    )
    kin = analyse_kinematics(hm.model, np.array([0.5]))
    assert kin.max_position_residual < 1e-10
    np.testing.assert_allclose(kin.qd, 0.0, atol=1e-10)
    np.testing.assert_allclose(kin.qdd, 0.0, atol=1e-8)
    lm = hm.landmark_positions(kin.q)
    np.testing.assert_allclose(lm["hip_r"][0], [0.1, 0.9], atol=1e-12)
    np.testing.assert_allclose(lm["knee_r"][0], [0.1 + 0.2, 0.9 - 0.4 * np.sin(np.pi / 3)],
                               atol=1e-12)
    idr = inverse_dynamics(hm.model, kin.q, kin.qd, kin.qdd, kin.t)
    assert idr.driver_moments["knee_r"][0] == pytest.approx(
        9.81 * (3 * -0.09 + 1 * (-0.2 + 0.04 * np.cos(np.pi / 6) - 0.06 * 0.5)), rel=1e-10)
    assert idr.driver_moments["knee_r"][0] == pytest.approx(-4.56517, abs=1e-5)
    assert idr.driver_moments["ankle_r"][0] == pytest.approx(0.04553, abs=1e-5)
    assert idr.driver_moments["root_angle"][0] == pytest.approx(7.99163, abs=1e-5)
    np.testing.assert_allclose(idr.driver_forces["root_position"][0], [0.0, 98.1], atol=1e-9)
    knee = idr.reactions["knee_r_joint"]
    assert (knee.body_i, knee.body_j) == ("thigh_r", "leg_r")
    np.testing.assert_allclose(knee.force_on_j[0], [0.0, 4 * G], atol=1e-9)


def test_moving_full_model_returns_input_angles(female_table):
    """Sinusoidal knee flexion (and hip, ankle, pelvis motion) through set_motion: position
    analysis at the sample times gives joint_angles(q) equal to the input, and the knee angular
    velocity ω_leg − ω_thigh (ω = u × u̇) equal to −d(knee flexion)/dt."""
    hm = build_human_model(female_table)
    time = np.linspace(0.0, 1.0, 101)
    w = 2 * np.pi
    knee = 0.6 + 0.5 * np.sin(w * time)
    hip = 0.3 * np.sin(w * time + 0.4)
    ankle = 0.2 * np.cos(w * time)
    set_motion(
        hm,
        time=time,
        root_position=np.column_stack([1.2 * time, 0.95 + 0.02 * np.sin(2 * w * time)]),
        root_angle=-np.pi / 2 + 0.05 * np.sin(w * time),
        joint_angles={"knee_r": knee, "hip_r": hip, "ankle_r": ankle, "elbow_l": knee / 2},
    )
    kin = analyse_kinematics(hm.model, time)
    assert kin.max_position_residual < 1e-10
    ang = hm.joint_angles(kin.q)
    np.testing.assert_allclose(ang["knee_r"], knee, atol=1e-10)
    np.testing.assert_allclose(ang["hip_r"], hip, atol=1e-10)
    np.testing.assert_allclose(ang["ankle_r"], ankle, atol=1e-10)
    np.testing.assert_allclose(ang["elbow_l"], knee / 2, atol=1e-10)
    np.testing.assert_allclose(ang["knee_l"], 0.0, atol=1e-10)
    pelvis = hm.model.body("pelvis")
    np.testing.assert_allclose(
        hm.model.point_position(kin.q, "pelvis", pelvis.point("lumbar"))[:, 0], 1.2 * time,
        atol=1e-10)

    def omega(body):
        s = hm.model.q_slice(body)
        u, ud = kin.q[:, s][:, 2:], kin.qd[:, s][:, 2:]
        return u[:, 0] * ud[:, 1] - u[:, 1] * ud[:, 0]

    knee_rate = -(omega("leg_r") - omega("thigh_r"))
    inner = slice(5, -5)  # away from the spline ends
    np.testing.assert_allclose(knee_rate[inner], 0.5 * w * np.cos(w * time[inner]), atol=2e-3)
    # the reference pose was reset to the first frame
    np.testing.assert_allclose(hm.model.q_from_poses(), kin.q[0], atol=1e-10)


def test_posture_forward_kinematics(female_table):
    """posture() places the bodies exactly on the joints with the given anatomical angles."""
    hm = build_human_model(female_table)
    angles = {"hip_r": 0.5, "knee_r": 1.0, "ankle_r": -0.2, "lumbar": 0.3, "neck": -0.1,
              "shoulder_l": 0.7, "wrist_r": 0.4}
    q = posture(hm, root_position=(0.3, 1.0), root_angle=-1.4, joint_angles=angles)
    assert np.max(np.abs(hm.model.phi(q[None, :], 0.0)[0, :43])) < 1e-14
    got = hm.joint_angles(q).iloc[0]
    for k, v in angles.items():
        assert got[k] == pytest.approx(v, abs=1e-12)
    assert hm.model.body_angle(q, "pelvis")[0] == pytest.approx(-1.4)


def test_landmark_overrides(leg_table):
    """Override the foot's heel and toe (d forward, n up from the ankle, m) and add a thigh point:
    heel (−0.05, −0.07), toe (0.19, −0.07): the CoM moves to heel + 0.10 (1, 0) = (0.05, −0.07),
    so the ankle's local coordinates become (−0.05, 0.07)."""
    hm = build_human_model(
        leg_table, segments=list(RIGHT_LEG),
        landmarks={"foot": {"heel": (-0.05, -0.07), "toe": (0.19, -0.07)},
                   "thigh_r": {"lat_epicondyle": (0.38, -0.01)}},
    )
    foot = hm.model.body("foot_r")
    assert foot.point("ankle") == pytest.approx((-0.05, 0.07))
    assert foot.point("heel") == pytest.approx((-0.10, 0.0))
    assert hm.model.body("thigh_r").point("lat_epicondyle") == pytest.approx((0.38 - 0.16, -0.01))
    assert hm.landmarks["lat_epicondyle_r"] == ("thigh_r", "lat_epicondyle")
    q = standing_posture(hm)
    lm = hm.landmark_positions(q)
    assert lm["heel_r"][0, 1] == pytest.approx(0.0, abs=1e-12)
    assert lm["ankle_r"][0, 1] == pytest.approx(0.07, abs=1e-12)
    assert lm["hip_r"][0, 1] == pytest.approx(0.07 + 0.40 + 0.40, abs=1e-12)
    with pytest.raises(ModelError, match="reference origin"):
        build_human_model(leg_table, segments=["foot_r"], landmarks={"foot_r": {"ankle": (0, 0)}})
    with pytest.raises(ModelError, match="unknown segment 'shin'"):
        build_human_model(leg_table, segments=list(RIGHT_LEG), landmarks={"shin": {"x": (0, 0)}})


def test_centre_of_mass_override(leg_table):
    """The "com" landmark places the foot's CoM at (d, n) = (0.06, 0.03) from the ankle, off the
    heel → toe line: then the ankle's local coordinates are (−0.06, −0.03) and the heel's
    (−0.05 − 0.06, −0.07 − 0.03)."""
    hm = build_human_model(
        leg_table, segments=list(RIGHT_LEG),
        landmarks={"foot": {"heel": (-0.05, -0.07), "toe": (0.19, -0.07), "com": (0.06, 0.03)}},
    )
    foot = hm.model.body("foot_r")
    assert foot.point("ankle") == pytest.approx((-0.06, -0.03))
    assert foot.point("heel") == pytest.approx((-0.11, -0.10))
    assert "com" not in foot.points


# ------------------------------------------------------------------------------ errors
def test_bad_inputs(female_table, leg_table):
    with pytest.raises(ModelError, match="unknown segment 'tibia_r'"):
        build_human_model(female_table, segments=["thigh_r", "tibia_r"])
    with pytest.raises(ModelError, match="not connected.*'foot_r'.*'leg_r'"):
        build_human_model(female_table, segments=["thigh_r", "foot_r"])
    with pytest.raises(ModelError, match="not connected"):
        build_human_model(female_table, segments=["thigh_r", "thigh_l"])
    with pytest.raises(ModelError, match="more than once"):
        build_human_model(female_table, segments=["thigh_r", "thigh_r"])
    with pytest.raises(ModelError, match="segment 'foot_r'.*no row 'foot'"):
        build_human_model(female_table.drop(index="foot"))
    with pytest.raises(ModelError, match="com_from_proximal_m"):
        build_human_model(female_table.drop(columns="com_from_proximal_m"))
    bad = leg_table.copy()
    bad.loc["leg", "mass_kg"] = np.nan
    with pytest.raises(ModelError, match="segment 'leg_r'.*mass_kg"):
        build_human_model(bad, segments=list(RIGHT_LEG))
    with pytest.raises(ModelError, match="root 'pelvis'"):
        build_human_model(leg_table, segments=list(RIGHT_LEG), root="pelvis")
    hm = build_human_model(leg_table, segments=list(RIGHT_LEG))
    with pytest.raises(ModelError, match="unknown joint 'hip_r'"):
        set_motion(hm, time=np.linspace(0, 1, 5), joint_angles={"hip_r": np.zeros(5)})
    with pytest.raises(ModelError, match="shape"):
        set_motion(hm, time=np.linspace(0, 1, 5), joint_angles={"knee_r": np.zeros(4)})
    free = build_human_model(leg_table, segments=list(RIGHT_LEG), drive=False)
    assert free.model.drivers == [] and free.joints["knee_r"].driver is None
    with pytest.raises(ModelError, match="drive=False"):
        set_motion(free, time=np.linspace(0, 1, 5), root_angle=np.zeros(5))


def test_other_root_and_root_point(leg_table):
    """A stance-leg model rooted at the foot, driven at its heel (standing: heel at y = 0,
    foot u at 0 rad); a thigh root driven at its CoM:
    y = ankle 0.06 + leg 0.40 + thigh 0.40 − c_thigh 0.16 = 0.70 m."""
    hm = build_human_model(leg_table, segments=list(RIGHT_LEG), root="foot_r", root_point="heel")
    assert hm.root == "foot_r" and hm.standing_root_angle == pytest.approx(0.0)
    assert hm.standing_root_position[1] == pytest.approx(0.0)
    res = analyse_kinematics(hm.model, np.array([0.0]))
    assert res.max_position_residual < 1e-10
    com = build_human_model(leg_table, segments=list(RIGHT_LEG), root_point="com")
    assert com.standing_root_position[1] == pytest.approx(0.06 + 0.40 + 0.40 - 0.16)


@settings(max_examples=25, deadline=None)
@given(st.lists(st.floats(-1.2, 1.2), min_size=14, max_size=14),
       st.floats(-2.0, -1.0), st.floats(-1.0, 1.0), st.floats(0.5, 1.5))
def test_posture_round_trip_property(angles, root_angle, x, y):
    """Any posture built from anatomical angles satisfies every joint exactly and reads back the
    same anatomical angles (joint_angles inverts the sign/offset convention)."""
    hm = build_human_model(paper_table())
    given_angles = dict(zip(hm.joints, angles, strict=True))
    q = posture(hm, root_position=(x, y), root_angle=root_angle, joint_angles=given_angles)
    n_scleronomic = hm.model.n_bodies + sum(c.n_eq for c in hm.model.joints)
    assert np.max(np.abs(hm.model.phi(q[None, :], 0.0)[0, :n_scleronomic])) < 1e-12
    got = hm.joint_angles(q).iloc[0]
    for name, value in given_angles.items():
        assert got[name] == pytest.approx(value, abs=1e-12)


@pytest.mark.parametrize("landmarks, text", [
    ([{"x": 1}], "landmarks must be a mapping segment -> {point: (d, n)}, got list"),
    ({"thigh_r": [1, 2]}, "landmarks['thigh_r'] must be a mapping point -> (d, n) in m, got "
                          "[1, 2]"),
    ({"thigh_r": {"m": (0.3, 0.1, 0.2)}}, "segment 'thigh_r': landmark 'm' (d, n in m) must be "
                                          "2 numbers, got (0.3, 0.1, 0.2)"),
])
def test_landmarks_of_the_wrong_form_are_refused(landmarks, text):
    """QA round 4: a list had raised ``TypeError: unhashable type``, and a third coordinate had
    been dropped silently."""
    table = segment_table(mass=70.0, height=1.75, sex="male", age_group="adult")
    with pytest.raises(ModelError) as err:
        build_human_model(table, landmarks=landmarks)
    assert str(err.value) == text


def test_a_nan_in_a_joint_angle_names_the_joint_and_the_time():
    """set_motion with a NaN knee angle at t = 0.5 s: the message names the joint, its driver
    and the time (it had said "sampled trajectory: non-finite values at samples [2]")."""
    hm = build_human_model(segment_table(mass=70.0, height=1.75, sex="male", age_group="adult"))
    knee = np.full(5, 0.2)
    knee[2] = np.nan
    with pytest.raises(ModelError) as err:
        set_motion(hm, time=np.linspace(0.0, 1.0, 5), joint_angles={"knee_r": knee})
    msg = str(err.value)
    assert msg.startswith("set_motion: joint_angles['knee_r'] (driver ")
    assert msg.endswith("): non-finite values at samples [2] (t = 0.5 s)")


def test_a_table_in_cm_and_a_short_root_position_are_refused():
    """Segment lengths ×100 (cm given as m): refused naming the first segment (they had been
    taken: a 20 m head); ``posture(root_position=(0,))`` is refused (it had been broadcast to
    (0, 0))."""
    table = segment_table(mass=70.0, height=1.75, sex="male", age_group="adult")
    cm = table.copy()
    cm["length_m"] *= 100.0
    with pytest.raises(ModelError) as err:
        build_human_model(cm)
    head = table.at["head", "length_m"] * 100.0
    assert str(err.value) == (f"segment 'head': length_m = {head:g} m is longer than any body "
                              "segment (1.5 m): cm or mm? (give metres)")
    with pytest.raises(ModelError) as err:
        posture(build_human_model(table), root_position=(0,))
    assert str(err.value) == "posture: root_position (x, y in m) must be 2 numbers, got (0,)"


def test_a_foot_row_from_the_malleolus_is_refused_unless_its_geometry_is_given():
    """Winter's foot row runs lateral malleolus -> 2nd metatarsal head (0.152 H, CoM midway);
    the model's foot runs heel -> toe tip (0.148 H for de Leva's, CoM from the heel). Read as
    one, the 1.80 m man's foot came out 0.152 m heel to toe (de Leva's: 0.267 m) with the ankle
    0.038 m above the floor, silently. Refused, naming the row's landmarks; a foot whose heel,
    toe and CoM are all given in ``landmarks`` is built as given."""
    from fccf.bodies.anthropometry import winter_table

    w = segment_table(height=1.8, mass=80.0, sex="male", age_group="adult", source="winter")
    with pytest.raises(ModelError, match=r"segment 'foot_r': the table's foot row runs 'LMAL' "
                                         r"-> 'MT2', but the model's foot runs heel -> toe tip"):
        build_human_model(w, segments=RIGHT_LEG)
    t = winter_table(mass=80.0, lengths={"thigh": 0.44, "leg": 0.44, "foot": 0.15})
    with pytest.raises(ModelError, match="'lateral malleolus' -> 'head metatarsal II'"):
        build_human_model(t, segments=RIGHT_LEG)
    feet = {"heel": (-0.05, -0.07), "toe": (0.2, -0.07), "com": (0.075, -0.02)}
    hm = build_human_model(t, segments=RIGHT_LEG, landmarks={"foot_r": feet})
    pts = hm.landmark_positions(standing_posture(hm))
    assert pts["toe_r"][0, 0] - pts["heel_r"][0, 0] == pytest.approx(0.25, abs=1e-12)
    # the heel -> toe tables build: de Leva's foot, 0.1482 H
    d = segment_table(height=1.8, mass=80.0, sex="male", age_group="adult", source="deleva")
    hm = build_human_model(d, segments=RIGHT_LEG)
    pts = hm.landmark_positions(standing_posture(hm))
    assert pts["toe_r"][0, 0] - pts["heel_r"][0, 0] == pytest.approx(0.1482 * 1.8, abs=1e-12)


def test_unit_slips_in_a_users_table_are_named():
    """A thigh of 8000 "kg" (grams: it had made a 16 t body) and an inertia of 1500 (kg·cm²: a
    radius of gyration of 13.6 m on a 0.44 m thigh) are refused naming the segment and the
    likely unit; the table as given builds."""
    t = segment_table(height=1.8, mass=80.0, sex="male", age_group="adult")
    build_human_model(t, segments=RIGHT_LEG)
    grams = t.copy()
    grams.loc["thigh", "mass_kg"] = 8000.0
    with pytest.raises(ModelError, match=r"segment 'thigh_r': mass_kg = 8000 kg .*grams\?"):
        build_human_model(grams, segments=RIGHT_LEG)
    cm2 = t.copy()
    cm2.loc["thigh", "inertia_kgm2"] = 1500.0
    rg = np.sqrt(1500.0 / t.loc["thigh", "mass_kg"])
    with pytest.raises(ModelError, match=rf"radius of gyration of {rg:.3g} m, longer than the "
                                         r"segment .*kg·cm²"):
        build_human_model(cm2, segments=RIGHT_LEG)
