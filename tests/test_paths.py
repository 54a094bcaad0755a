"""Tests of muscle paths on an FCCF model (:mod:`musclealloc.muscles.paths`).

Leg model used here (built by hand, segment lengths = the generic gait2392 lengths of the shipped
muscle set, so the unscaled paths fit; standing, seen from the right, x forward, y up)::

        hip  o  (0, 0.9)       thigh_r: u = hip -> knee (down), CoM 0.17 m below the hip
             |
       knee  o                 leg_r: u = knee -> ankle (down), CoM 0.19 m below the knee
             |
      ankle  o----> u_foot     foot_r: u forward, CoM at (d, n) = (0.05, -0.03) from the ankle,
                               so the ankle point has eta_origin = +0.03 != 0 (tests the offset)

Drivers: hip point, thigh absolute angle, knee relative angle θ = −(knee flexion), ankle relative
angle θ = π/2 + dorsiflexion (docs/conventions.md).
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st

from fccf.engine.inverse import inverse_dynamics
from fccf.engine.model import Model
from musclealloc.exceptions import MuscleError
from musclealloc.muscles.moment_arms import moment_arms
from musclealloc.muscles.mtu import MuscleParameters
from musclealloc.muscles.paths import (
    JointAngle,
    MuscleLoad,
    attach_muscles,
    generalized_muscle_force,
    muscle_generalized_forces,
    muscle_point_forces,
    path_geometry,
)
from musclealloc.muscles.sets import MuscleDefinition, MuscleSet, PathPointDef, load_muscle_set

L_TH, L_LEG = 0.395848, 0.43
C_TH, C_LEG = 0.17, 0.19
FOOT_COM = (0.05, -0.03)
ANKLE = JointAngle("leg_r", "foot_r", sign=1.0, offset=math.pi / 2)
KNEE = JointAngle("thigh_r", "leg_r", sign=-1.0)
BODIES = {"thigh": "thigh_r", "leg": "leg_r", "foot": "foot_r"}


def _rot(a: float, v) -> np.ndarray:
    c, s = math.cos(a), math.sin(a)
    return np.array([c * v[0] - s * v[1], s * v[0] + c * v[1]])


def make_leg(thigh_angle=-math.pi / 2, knee_flex=0.0, dorsi=0.0, hip=(0.0, 0.9)) -> Model:
    """Fully driven thigh/leg/foot model (12 coordinates, 12 equations)."""
    m = Model("leg")
    ank = (-FOOT_COM[0], -FOOT_COM[1])
    m.add_body("thigh_r", mass=7.0, inertia=0.12,
               points={"hip": (-C_TH, 0.0), "knee": (L_TH - C_TH, 0.0)})
    m.add_body("leg_r", mass=3.0, inertia=0.04,
               points={"knee": (-C_LEG, 0.0), "ankle": (L_LEG - C_LEG, 0.0)})
    m.add_body("foot_r", mass=1.0, inertia=0.004,
               points={"ankle": ank, "heel": (ank[0] - 0.05, ank[1] - 0.05),
                       "toe": (ank[0] + 0.2, ank[1] - 0.05)})
    m.add_revolute("knee_joint", body_i="thigh_r", point_i="knee", body_j="leg_r", point_j="knee")
    m.add_revolute("ankle_joint", body_i="leg_r", point_i="ankle", body_j="foot_r",
                   point_j="ankle")
    m.add_point_driver("hip_position", body="thigh_r", point="hip", trajectory=hip)
    m.add_absolute_angle_driver("thigh_angle", body="thigh_r", angle=thigh_angle)
    m.add_relative_angle_driver("knee", body_i="thigh_r", body_j="leg_r", angle=-knee_flex)
    m.add_relative_angle_driver("ankle", body_i="leg_r", body_j="foot_r",
                                angle=math.pi / 2 + dorsi)
    return m


def leg_q(thigh_angle=-math.pi / 2, knee_flex=0.0, dorsi=0.0, hip=(0.0, 0.9)) -> np.ndarray:
    """Coordinates (12,) of a posture by forward kinematics written out by hand."""
    a1 = thigh_angle
    a2 = a1 - knee_flex
    a3 = a2 + math.pi / 2 + dorsi
    hip = np.asarray(hip, float)
    u1, u2, u3 = _rot(a1, (1, 0)), _rot(a2, (1, 0)), _rot(a3, (1, 0))
    knee = hip + L_TH * u1
    ankle = knee + L_LEG * u2
    return np.concatenate([hip + C_TH * u1, u1, knee + C_LEG * u2, u2,
                           ankle + _rot(a3, FOOT_COM), u3])


@pytest.fixture(scope="module")
def leg():
    model = make_leg()
    paths = attach_muscles(load_muscle_set("gait2392_ankle", side="r"), model, bodies=BODIES)
    return model, paths


def test_leg_helper_is_consistent():
    """The hand forward kinematics satisfies every constraint of the model."""
    for args in [(), (-1.2, 0.6, 0.2), (-2.0, 1.2, -0.5)]:
        m = make_leg(*args)
        assert np.max(np.abs(m.phi(leg_q(*args)))) < 1e-14


# --------------------------------------------------------------------------- hand-worked case
def _two_links():
    r"""Two unit links at a right angle, hinged at J; two muscles from link 1 to link 2.

    ::

                 y
                 ^        link2 (u2 = (0, 1)), origin point J, CoM at (1, 0.5)
                 |    p1 o (1, 0.4)            muscle A: p0 = (0.7, 0), p1 = (1, 0.4)
                 |       |  \                  muscle B: p0 = (0.7, 0.1), p1 = (1.1, 0.4)
         O o=====+=====o=J---> x  link1 (u1 = (1, 0)) pinned to ground at O = (0, 0),
           (0,0)    p0  (1, 0)                  CoM at (0.5, 0); θ_rel(u1 -> u2) = 90°

    Muscle A (a = 0.3 along link 1 back from J, b = 0.4 up link 2): l = √(0.3² + 0.4²) = 0.5,
    d = (0.6, 0.8). Law of cosines with the angle at J being π − θ:
    l² = a² + b² + 2ab cos θ, ∂l/∂θ = −ab sin θ / l = −0.24 at θ = 90°, so r = −∂l/∂θ = 0.24 m
    (= the perpendicular distance from J to the line, ab/l).
    Generalized force, F = 1: force +d on p0 (ξ = 0.2, η = 0 on link 1), −d on p1 (ξ = −0.1):
    C_pᵀ f = [f_x, f_y, ξ f_x + η f_y, −η f_x + ξ f_y] gives
    G1 = [0.6, 0.8, 0.12, 0.16], G2 = [−0.6, −0.8, 0.06, 0.08].

    Muscle B (n ≠ 0): p0 = (0.7, 0.1) (ξ = 0.2, η = 0.1), p1 = (1.1, 0.4) (on link 2, u2⊥ =
    (−1, 0), so n = −0.1 is +0.1 in x; ξ = −0.1, η = −0.1). p1 − p0 = (0.4, 0.3): l = 0.5,
    d = (0.8, 0.6). Moment arm = (J − p0) × d = (0.3, −0.1) × (0.8, 0.6) = 0.18 + 0.08 = 0.26.
    G1 = [0.8, 0.6, 0.2·0.8 + 0.1·0.6, −0.1·0.8 + 0.2·0.6] = [0.8, 0.6, 0.22, 0.04],
    G2 = C_p1ᵀ(−d) = [−0.8, −0.6, 0.08 + 0.06, −0.08 + 0.06] = [−0.8, −0.6, 0.14, −0.02].
    """
    m = Model("two links")
    m.add_body("link1", mass=1.0, inertia=0.1, points={"O": (-0.5, 0.0), "J": (0.5, 0.0)},
               pose=(0.5, 0.0, 0.0))
    m.add_body("link2", mass=1.0, inertia=0.1, points={"J": (-0.5, 0.0)},
               pose=(1.0, 0.5, math.pi / 2))
    m.add_revolute("pin", body_i="link1", point_i="O", ground=(0.0, 0.0))
    m.add_revolute("elbow_joint", body_i="link1", point_i="J", body_j="link2", point_j="J")
    m.add_absolute_angle_driver("shoulder", body="link1", angle=0.0)
    m.add_relative_angle_driver("elbow", body_i="link1", body_j="link2", angle=math.pi / 2)
    q = np.array([0.5, 0.0, 1.0, 0.0, 1.0, 0.5, 0.0, 1.0])
    # A: l_mt = 0.5 = l_ts + l_o  -> l~ = 1 (f_L = 1, f_PE = 0); B: l_mt - l_ts = 0.3 = 1.2 l_o
    pa = MuscleParameters("A", 1000.0, 0.1, 0.4, 0.0)
    pb = MuscleParameters("B", 500.0, 0.25, 0.2, 0.0)
    ms = MuscleSet("two", [
        MuscleDefinition(pa, [PathPointDef("thigh", 0.7, 0.0), PathPointDef("leg", 0.4, 0.0)]),
        MuscleDefinition(pb, [PathPointDef("thigh", 0.7, 0.1), PathPointDef("leg", 0.4, -0.1)]),
    ])
    paths = attach_muscles(ms, m, bodies={"thigh": "link1", "leg": "link2"},
                           origins={"thigh": "O", "leg": "J"})
    return m, q, paths


def test_two_links_by_hand():
    m, q, paths = _two_links()
    assert np.max(np.abs(m.phi(q))) < 1e-15
    geo = path_geometry(paths, q)
    np.testing.assert_allclose(geo.l_mt, [[0.5, 0.5]], atol=1e-15)
    np.testing.assert_allclose(geo.points[0][0], [[0.7, 0.0], [1.0, 0.4]], atol=1e-15)
    np.testing.assert_allclose(geo.points[1][0], [[0.7, 0.1], [1.1, 0.4]], atol=1e-15)
    np.testing.assert_allclose(geo.directions[0][0, 0], [0.6, 0.8], atol=1e-15)
    G = geo.unit_forces[0]
    np.testing.assert_allclose(G[0], [0.6, 0.8, 0.12, 0.16, -0.6, -0.8, 0.06, 0.08], atol=1e-14)
    np.testing.assert_allclose(G[1], [0.8, 0.6, 0.22, 0.04, -0.8, -0.6, 0.14, -0.02], atol=1e-14)
    for method in ("fd", "geometric"):
        r = moment_arms(paths, m, q, joint="elbow", method=method)
        np.testing.assert_allclose(r.values, [[0.24, 0.26]], atol=1e-9)
        # an anatomical angle with sign −1 (like knee flexion) flips the sign
        r2 = moment_arms(paths, m, q, joint=JointAngle("link1", "link2"), method=method)
        np.testing.assert_allclose(r2.values, [[-0.24, -0.26]], atol=1e-9)


def test_two_links_velocity_and_inverse_dynamics():
    """Link 2 turning at ω = 2 rad/s about J: ṙ_CoM2 = ω k×(0, 0.5) = (−1, 0), u̇2 = ω u2⊥ =
    (−2, 0); v_mt = −r ω = (−0.48, −0.52) m/s.

    Statics with gravity off and tensions F = (100, 50) N: the elbow driver must hold the muscles'
    moment F·r = 24 + 13 = 37 N·m on link 2, so its moment on link 2 is −37 N·m. Check for A:
    the force on p1 is 100·(−0.6, −0.8) N and (p1 − J) × F = (0, 0.4) × (−60, −80) = +24 N·m.
    """
    m, q, paths = _two_links()
    qd = np.array([0.0, 0.0, 0.0, 0.0, -1.0, 0.0, -2.0, 0.0])
    geo = path_geometry(paths, q, qd)
    np.testing.assert_allclose(geo.v_mt, [[-0.48, -0.52]], atol=1e-14)
    F = np.array([100.0, 50.0])
    res = inverse_dynamics(m, q[None], np.zeros((1, 8)), np.zeros((1, 8)), np.zeros(1),
                           loads=[MuscleLoad(paths, F)], gravity=False)
    np.testing.assert_allclose(res.driver_moments["elbow"], [-37.0], atol=1e-10)
    pf = muscle_point_forces(paths, q, F)
    np.testing.assert_allclose(pf["A"].forces[0], [[60.0, 80.0], [-60.0, -80.0]], atol=1e-12)
    c = np.array([1.0, 0.0])
    arm = pf["A"].positions[0, 1] - c
    f = pf["A"].forces[0, 1]
    assert arm[0] * f[1] - arm[1] * f[0] == pytest.approx(24.0)


def test_two_links_mtu_forces():
    """A: l~ = (0.5 − 0.4)/0.1 = 1 -> f_ce = F0 = 1000 N, f_pe = 0. B: l~ = 0.3/0.25 = 1.2 ->
    f_L = exp(−0.2²/0.45), f_PE = (exp(5·0.2/0.6) − 1)/(exp(5) − 1) (Thelen 2003), cos α = 1."""
    m, q, paths = _two_links()
    mf = muscle_generalized_forces(paths, q)
    fl_b = math.exp(-0.04 / 0.45)
    fpe_b = (math.exp(5 * 0.2 / 0.6) - 1) / (math.exp(5) - 1)
    np.testing.assert_allclose(mf.f_ce, [[1000.0, 500.0 * fl_b]], rtol=1e-12)
    np.testing.assert_allclose(mf.f_pe, [[0.0, 500.0 * fpe_b]], rtol=1e-12)
    gA = np.array([0.6, 0.8, 0.12, 0.16, -0.6, -0.8, 0.06, 0.08])
    gB = np.array([0.8, 0.6, 0.22, 0.04, -0.8, -0.6, 0.14, -0.02])
    np.testing.assert_allclose(mf.chi[0], [1000.0 * gA, 500.0 * fl_b * gB], atol=1e-10)
    np.testing.assert_allclose(mf.g_pe[0], 500.0 * fpe_b * gB, atol=1e-12)
    a = np.array([0.3, 0.7])
    expected = (0.3 * 1000.0) * gA + (0.7 * 500.0 * fl_b + 500.0 * fpe_b) * gB
    np.testing.assert_allclose(mf.generalized_force(a)[0], expected, atol=1e-10)
    np.testing.assert_allclose(mf.forces(a), [[300.0, 0.7 * 500 * fl_b + 500 * fpe_b]])
    np.testing.assert_array_equal(mf.f0, [1000.0, 500.0])


# --------------------------------------------------------------------------- attachment
def test_local_coordinates_follow_the_segment_frames(leg):
    """ξ = ξ_origin + d, η = η_origin + n. The soleus insertion (Achilles, foot d = −0.04877,
    n = −0.01095) is at foot local (−0.05 − 0.04877, 0.03 − 0.01095), and in standing (foot
    u = (1, 0)) at the ankle + (−0.04877, −0.01095); its origin (leg d = 0.1533, n = −0.0024) is
    0.1533 m below the knee and 2.4 mm behind (leg u⊥ = (1, 0) in standing). Out of the plane
    the origin is at w = 0.0071 m, the insertion at 0.00262 m (gait2392's z), so l_mt is the 3-D
    distance."""
    model, paths = leg
    sol = paths.muscles[paths.index("soleus_r")]
    assert sol.points[-1].body == "foot_r"
    assert sol.points[-1].local == pytest.approx((-0.05 - 0.04877, 0.03 - 0.01095))
    assert sol.points[0].local == pytest.approx((-C_LEG + 0.1533, -0.0024))
    q = leg_q()
    geo = path_geometry(paths, q)
    k = paths.index("soleus_r")
    ankle = np.array([0.0, 0.9 - L_TH - L_LEG])
    knee = np.array([0.0, 0.9 - L_TH])
    np.testing.assert_allclose(geo.points[k][0, -1], ankle + [-0.04877, -0.01095], atol=1e-14)
    np.testing.assert_allclose(geo.points[k][0, 0], knee + [-0.0024, -0.1533], atol=1e-14)
    assert geo.l_mt[0, k] == pytest.approx(
        math.sqrt((0.04877 - 0.0024) ** 2 + (0.43 - 0.1533 + 0.01095) ** 2
                  + (0.0071 - 0.00262) ** 2))


def test_default_bodies_from_side_and_the_human_model():
    """Without ``bodies`` the set's side gives thigh_r, leg_r, foot_r; works on
    fccf.bodies.human."""
    import pandas as pd

    from fccf.bodies import human

    table = pd.DataFrame(
        {"length_m": [L_TH, L_LEG, 0.26], "mass_kg": [7.0, 3.0, 1.0],
         "com_from_proximal_m": [0.17, 0.19, 0.11], "inertia_kgm2": [0.1, 0.04, 0.004]},
        index=["thigh", "leg", "foot"],
    )
    hm = human.build_human_model(table, segments=human.RIGHT_LEG)
    paths = attach_muscles(load_muscle_set(side="r"), hm.model)
    assert paths.bodies == {"thigh": "thigh_r", "foot": "foot_r", "leg": "leg_r"}
    q = human.standing_posture(hm)
    geo = path_geometry(paths, q)
    k = paths.index("soleus_r")
    ankle = hm.model.point_position(q, "foot_r", "ankle")[0]
    np.testing.assert_allclose(geo.points[k][0, -1], ankle + [-0.04877, -0.01095], atol=1e-12)
    # same thigh/leg lengths as the hand model: same lengths for the muscles off the foot's CoM
    np.testing.assert_allclose(geo.l_mt, path_geometry(leg_paths(), leg_q()).l_mt, atol=1e-12)


def test_default_bodies_fall_back_to_the_unsided_segment_names():
    """A one-leg model whose bodies are named ``thigh``, ``leg``, ``foot`` (no side): without
    ``bodies`` the right-side set attaches to them, the same paths point for point as the
    sided leg's (the same model but for its body names); a model with neither name is named."""
    sided = make_leg()
    unsided = Model("leg")
    for b in sided.bodies:
        unsided.add_body(b.name.removesuffix("_r"), mass=b.mass, inertia=b.inertia,
                         points=dict(b.points))
    ms = load_muscle_set(side="r")
    paths = attach_muscles(ms, unsided)
    assert paths.bodies == {"thigh": "thigh", "foot": "foot", "leg": "leg"}
    q = leg_q(-1.2, 0.6, 0.2)
    ref = path_geometry(leg_paths(), q[None])
    geo = path_geometry(paths, q[None])
    np.testing.assert_allclose(geo.l_mt, ref.l_mt, rtol=0, atol=1e-15)
    for k in range(len(ms.muscles)):
        np.testing.assert_allclose(geo.points[k], ref.points[k], rtol=0, atol=1e-15)
    other = Model("other")
    other.add_body("femur", mass=7.0, inertia=0.1, points={"hip": (0.0, 0.0)})
    with pytest.raises(MuscleError, match=r"segment 'thigh' maps to body 'thigh_r', which is "
                                          r"not in model 'other' \(bodies: femur\)"):
        attach_muscles(ms, other)


def leg_paths():
    return attach_muscles(load_muscle_set(side="r"), make_leg(), bodies=BODIES)


def test_attach_errors_name_muscle_and_missing_item():
    model = make_leg()
    ms = load_muscle_set(side="r")
    with pytest.raises(MuscleError, match=r"med_gas_r.*segment 'thigh'"):
        attach_muscles(ms, model, bodies={"leg": "leg_r", "foot": "foot_r"})
    with pytest.raises(MuscleError, match=r"med_gas_r.*'femur'.*not in model"):
        attach_muscles(ms, model, bodies={**BODIES, "thigh": "femur"})
    with pytest.raises(MuscleError, match=r"med_gas_r.*thigh_r.*no point 'hip_centre'"):
        attach_muscles(ms, model, bodies=BODIES, origins={"thigh": "hip_centre"})
    with pytest.raises(MuscleError, match=r"med_gas_r.*joint 'knee'.*'thigh_x'"):
        attach_muscles(ms, model, bodies=BODIES, joints={"knee": JointAngle("thigh_x", "leg_r")})
    # a condition on a joint whose segments are not mapped
    p = MuscleParameters("m", 100.0, 0.1, 0.1, 0.0)
    one = MuscleSet("one", [MuscleDefinition(p, [
        PathPointDef("leg", 0.1, 0.0), PathPointDef("leg", 0.2, 0.0, ("hip", -1.0, 1.0)),
        PathPointDef("foot", 0.0, 0.0)])])
    with pytest.raises(MuscleError, match=r"muscle 'm'.*joint 'hip'"):
        attach_muscles(one, model, bodies=BODIES)


# --------------------------------------------------------------------------- properties
def _random_q(rng: np.random.Generator) -> np.ndarray:
    """Any coordinates with unit u (not necessarily satisfying the joints: G = −∂l/∂q and the
    virtual-work identity hold for any q)."""
    q = np.zeros(12)
    for b in range(3):
        a = rng.uniform(-math.pi, math.pi)
        q[4 * b : 4 * b + 4] = [*rng.uniform(-0.3, 0.3, 2), math.cos(a), math.sin(a)]
    return q


@settings(max_examples=40, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), consistent=st.booleans())
def test_virtual_work_of_the_point_forces(seed, consistent):
    """δqᵀ (Σ_m F_m G_m) = Σ_m Σ_p F_p · δr_p with δr_p = C_p δq (computed by the model)."""
    model = make_leg()
    paths = attach_muscles(load_muscle_set(side="r"), model, bodies=BODIES)
    rng = np.random.default_rng(seed)
    if consistent:
        q = leg_q(rng.uniform(-2.5, -0.5), rng.uniform(-0.2, 1.5), rng.uniform(-0.6, 0.4))
    else:
        q = _random_q(rng)
    dq = rng.normal(size=(1, 12))
    F = rng.uniform(0.0, 2000.0, paths.n_muscles)
    lhs = float(dq[0] @ generalized_muscle_force(paths, q, F)[0])
    rhs = 0.0
    pf = muscle_point_forces(paths, q, F)
    for m in paths.muscles:
        for j, p in enumerate(m.points):
            dr = model.point_position(dq, p.body, p.local)[0]
            rhs += float(pf[m.name].forces[0, j] @ dr)
    assert lhs == pytest.approx(rhs, rel=1e-10, abs=1e-9)
    # a muscle's point forces are internal: they sum to zero
    for v in pf.values():
        np.testing.assert_allclose(v.forces[0].sum(axis=0), 0.0, atol=1e-9)


@settings(max_examples=25, deadline=None)
@given(seed=st.integers(0, 2**32 - 1))
def test_unit_force_is_minus_length_gradient(seed):
    """G_m = −∂l_mt/∂q by central differences in every coordinate (path frozen), and
    v_mt = −G_m · q̇ = d l_mt/dt along q + h q̇."""
    model = make_leg()
    paths = attach_muscles(load_muscle_set(side="r"), model, bodies=BODIES)
    rng = np.random.default_rng(seed)
    q = _random_q(rng)
    qd = rng.normal(size=12)
    geo = path_geometry(paths, q, qd)
    # Random coordinates need not satisfy the joints, so a point of the leg can land next to a
    # point of the foot: with a segment of length L the central-difference error is ~h²/L², so
    # skip near-coincident points (rare) and use a small step.
    shortest = min(float(np.min(length[0][start[0]]))
                   for length, start in zip(geo.segment_lengths, geo.starts, strict=True))
    assume(shortest > 5e-4)
    h = 1e-7
    grad = np.zeros((paths.n_muscles, 12))
    for i in range(12):
        e = np.zeros(12)
        e[i] = h
        lp = path_geometry(paths, q + e, active=geo.active).l_mt[0]
        lm = path_geometry(paths, q - e, active=geo.active).l_mt[0]
        grad[:, i] = (lp - lm) / (2 * h)
    np.testing.assert_allclose(geo.unit_forces[0], -grad, atol=1e-7)
    np.testing.assert_allclose(geo.v_mt[0], -(geo.unit_forces[0] @ qd), atol=1e-12)
    lp = path_geometry(paths, q + h * qd, active=geo.active).l_mt[0]
    lm = path_geometry(paths, q - h * qd, active=geo.active).l_mt[0]
    np.testing.assert_allclose(geo.v_mt[0], (lp - lm) / (2 * h), atol=1e-7)


def test_frames_are_vectorised(leg):
    """Many frames at once equal frame-by-frame results (active sets differ between frames)."""
    model, paths = leg
    rng = np.random.default_rng(3)
    postures = [(rng.uniform(-2.2, -0.8), rng.uniform(-0.3, 1.4), rng.uniform(-0.5, 0.3))
                for _ in range(50)]
    q = np.array([leg_q(*p) for p in postures])
    qd = rng.normal(size=q.shape)
    geo = path_geometry(paths, q, qd)
    assert geo.l_mt.shape == (50, 12) and geo.unit_forces.shape == (50, 12, 12)
    via = geo.active[0][:, 1]  # med_gas femoral via point: on in some frames, off in others
    assert via.any() and not via.all()
    for k in (0, 17, 49):
        one = path_geometry(paths, q[k], qd[k])
        np.testing.assert_allclose(one.l_mt[0], geo.l_mt[k], atol=1e-15)
        np.testing.assert_allclose(one.v_mt[0], geo.v_mt[k], atol=1e-14)
        np.testing.assert_allclose(one.unit_forces[0], geo.unit_forces[k], atol=1e-14)
    big = np.repeat(q, 200, axis=0)  # 10 000 frames
    assert path_geometry(paths, big).l_mt.shape == (10_000, 12)


# --------------------------------------------------------------------------- conditional point
def test_gastrocnemius_via_point_switches_at_the_knee_bounds(leg):
    """The femoral-condyle via point of med_gas/lat_gas is in the path for knee flexion in
    [−0.174533, 0.785398] rad (bounds inclusive). Outside, the path is p0 -> insertion, so l_mt
    jumps down by the triangle excess |p1 − p0| + |p2 − p1| − |p2 − p0| (documented behaviour,
    as OpenSim). The excess is computed here from the points' global positions given by the model.
    """
    model, paths = leg
    lo, hi = -0.174533, 0.785398
    for inside, outside in ((hi - 1e-9, hi + 1e-9), (lo + 1e-9, lo - 1e-9)):
        q_in, q_out = leg_q(knee_flex=inside), leg_q(knee_flex=outside)
        np.testing.assert_allclose(KNEE.angle(model, q_in), inside, atol=1e-12)
        for name in ("med_gas_r", "lat_gas_r"):
            k = paths.index(name)
            pts = paths.muscles[k].points
            assert pts[1].condition is not None and pts[1].condition.joint == "knee"
            a_in, a_out = paths.active(q_in)[k][0], paths.active(q_out)[k][0]
            assert a_in.tolist() == [True, True, True]
            assert a_out.tolist() == [True, False, True]
            # 3-D positions: the points' constant out-of-plane offsets w appended
            p = [np.r_[model.point_position(q_out, pt.body, pt.local)[0], pt.w] for pt in pts]
            excess = (np.linalg.norm(p[1] - p[0]) + np.linalg.norm(p[2] - p[1])
                      - np.linalg.norm(p[2] - p[0]))
            l_in = path_geometry(paths, q_in).l_mt[0, k]
            l_out = path_geometry(paths, q_out).l_mt[0, k]
            assert l_in - l_out == pytest.approx(excess, abs=1e-8)
            assert excess >= 0.0
            assert path_geometry(paths, q_out).l_mt[0, k] == pytest.approx(
                np.linalg.norm(p[2] - p[0]), abs=1e-15)
    # continuity inside the range: a small knee change gives a small length change
    l1 = path_geometry(paths, leg_q(knee_flex=0.3)).l_mt[0, 0]
    l2 = path_geometry(paths, leg_q(knee_flex=0.3 + 1e-6)).l_mt[0, 0]
    assert abs(l2 - l1) < 1e-7


# --------------------------------------------------------------------------- MTU forces
def test_muscle_generalized_forces_on_the_leg(leg):
    model, paths = leg
    q = np.array([leg_q(), leg_q(-1.4, 0.5, 0.2)])
    qd = np.random.default_rng(0).normal(size=q.shape) * 0.5
    mf = muscle_generalized_forces(paths, q, qd)
    geo = path_geometry(paths, q, qd)
    np.testing.assert_allclose(mf.l_mt, geo.l_mt)
    np.testing.assert_allclose(mf.v_mt, geo.v_mt)
    np.testing.assert_allclose(mf.chi, mf.f_ce[..., None] * geo.unit_forces)
    a = np.random.default_rng(1).uniform(0, 1, (2, 12))
    g = generalized_muscle_force(paths, q, a * mf.f_ce + mf.f_pe)
    np.testing.assert_allclose(mf.generalized_force(a), g, atol=1e-9)
    assert np.all(mf.f_ce >= 0) and np.all(mf.f_pe >= 0)
    # static by default: v_mt = 0, f_V = 1, so every muscle can pull
    static = muscle_generalized_forces(paths, q)
    np.testing.assert_allclose(static.v_mt, 0.0)
    assert np.all(static.f_ce > 0)


def test_slack_mtu_is_reported_or_zeroed():
    """At 52° of plantarflexion the soleus MTU (l_ts = 0.25 m) is 2 mm shorter than its tendon."""
    model = make_leg()
    paths = attach_muscles(load_muscle_set(side="r"), model, bodies=BODIES)
    q = leg_q(dorsi=-0.9)
    geo = path_geometry(paths, q)
    slack = geo.l_mt[0] <= np.array([p.tendon_slack_length for p in paths.parameters])
    assert slack.tolist() == [name == "soleus_r" for name in paths.names]
    with pytest.raises(MuscleError, match="slack"):
        muscle_generalized_forces(paths, q)
    mf = muscle_generalized_forces(paths, q, on_slack="zero")
    np.testing.assert_array_equal(mf.chi[0][slack], 0.0)
    np.testing.assert_array_equal(mf.state.slack[0], slack)


def test_muscle_load_checks_the_model(leg):
    _, paths = leg
    other = make_leg()
    with pytest.raises(MuscleError, match="attached"):
        MuscleLoad(paths, np.ones(12)).generalized(other, leg_q()[None], np.zeros(1))
    with pytest.raises(MuscleError, match="shape"):
        generalized_muscle_force(paths, leg_q(), np.ones(5))
