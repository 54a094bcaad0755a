"""Inverse dynamics: driver moments and joint reactions against independent derivations."""

import numpy as np
import pytest
from mechanisms import make_double_pendulum

from fccf.engine.functions import Polynomial, Sinusoid
from fccf.engine.inverse import inverse_dynamics
from fccf.engine.kinematics import analyse_kinematics
from fccf.engine.loads import PointForce, PureMoment
from fccf.engine.model import Model
from fccf.exceptions import ModelError

G = 9.81


def test_static_hanging_body_reaction_equals_weight():
    """A 3 kg body hangs at rest from a ground pin; its axis is held vertical by a driver.

        ground pin  o  (0, 0)
                    |
                    |  0.25 m
                    *  CoM, m = 3 kg
                    |
                    v  m g = 29.43 N

    The pin must push up with m g = 29.43 N; the driver moment is zero (the weight passes
    through the pin).
    """
    mod = Model("hanging")
    mod.add_body(
        "b", mass=3.0, inertia=0.02, points={"top": (-0.25, 0.0)}, pose=(0, -0.25, -np.pi / 2)
    )
    mod.add_revolute("pin", body_i="b", point_i="top", ground=(0.0, 0.0))
    mod.add_absolute_angle_driver("hold", body="b", angle=-np.pi / 2)
    t = np.zeros(1)
    k = analyse_kinematics(mod, t)
    r = inverse_dynamics(mod, k.q, k.qd, k.qdd, t)
    np.testing.assert_allclose(r.reactions["pin"].force_on_i[0], [0.0, 3.0 * G], atol=1e-10)
    np.testing.assert_allclose(r.driver_moments["hold"][0], 0.0, atol=1e-10)
    # in the body frame (u points down): the pin pulls along −u (up)
    np.testing.assert_allclose(r.reactions["pin"].force_on_i_local[0], [-3.0 * G, 0.0], atol=1e-10)


def test_driver_moment_sign_horizontal_rod():
    """A 2 kg, 1 m rod pinned at its left end and held horizontal by an absolute driver.

        o=============*=============>  u
        pin         CoM (0.5 m)
                     | 2 g = 19.62 N

    Moments about the pin: the driver must apply +m g L/2 = +9.81 N·m (CCW) to the rod;
    the pin carries the weight: +19.62 N up.
    """
    mod = Model("rod")
    mod.add_body("rod", mass=2.0, inertia=2.0 / 12, points={"pin": (-0.5, 0.0)}, pose=(0.5, 0, 0))
    mod.add_revolute("pin", body_i="rod", point_i="pin", ground=(0.0, 0.0))
    mod.add_absolute_angle_driver("hold", body="rod", angle=0.0)
    t = np.zeros(1)
    k = analyse_kinematics(mod, t)
    r = inverse_dynamics(mod, k.q, k.qd, k.qdd, t)
    assert r.driver_moments["hold"][0] == pytest.approx(9.81, rel=1e-12)
    np.testing.assert_allclose(r.reactions["pin"].force_on_i[0], [0.0, 19.62], atol=1e-10)


def test_simple_pendulum_driver_moment():
    """Rod of mass m, length L pinned at one end, angle φ(t) from +x (CCW).

    About the pin: (J + m L²/4) φ̈ = τ − m g (L/2) cos φ, so τ = J_O φ̈ + m g (L/2) cos φ.
    Pin force on the rod: F = m a_G − m g, with a_G = (L/2)(φ̈ e⊥ − φ̇² e).
    """
    m, L = 2.0, 0.8
    J = m * L**2 / 12
    mod = Model("pendulum")
    mod.add_body("rod", mass=m, inertia=J, points={"pivot": (-L / 2, 0)}, pose=(0.3, -0.3, -0.7))
    mod.add_revolute("pin", body_i="rod", point_i="pivot", ground=(0, 0))
    f = Sinusoid(amplitude=0.5, frequency=1.3, phase=0.2, offset=-1.2)
    mod.add_absolute_angle_driver("drive", body="rod", angle=f)
    t = np.linspace(0, 1.5, 31)
    k = analyse_kinematics(mod, t)
    r = inverse_dynamics(mod, k.q, k.qd, k.qdd, t)
    ph, phd, phdd = f.value(t), f.first(t), f.second(t)
    tau = (J + m * L**2 / 4) * phdd + m * G * L / 2 * np.cos(ph)
    np.testing.assert_allclose(
        r.driver_moments["drive"], tau, rtol=1e-9, atol=1e-9 * abs(tau).max()
    )
    e = np.stack([np.cos(ph), np.sin(ph)], 1)
    ep = np.stack([-np.sin(ph), np.cos(ph)], 1)
    a_g = (L / 2) * (phdd[:, None] * ep - (phd**2)[:, None] * e)
    force = m * a_g - m * np.array([0.0, -G])
    np.testing.assert_allclose(
        r.reactions["pin"].force_on_i, force, rtol=1e-9, atol=1e-9 * abs(force).max()
    )


def _double_pendulum_lagrange(p, th1, th2, d1, d2, dd1, dd2):
    """Joint torques of a double pendulum in relative coordinates (θ1 absolute, θ2 relative).

    M11 = J1 + m1c1² + J2 + m2(l1² + c2² + 2 l1 c2 cos θ2), M12 = J2 + m2(c2² + l1 c2 cos θ2),
    M22 = J2 + m2 c2², h = m2 l1 c2 sin θ2, τ1 = M11 θ̈1 + M12 θ̈2 − h(2 θ̇1 θ̇2 + θ̇2²) + (m1 c1 +
    m2 l1) g cos θ1 + m2 c2 g cos(θ1+θ2), τ2 = M12 θ̈1 + M22 θ̈2 + h θ̇1² + m2 c2 g cos(θ1+θ2).
    """
    m1, m2, l1, c1, c2, j1, j2 = (p[k] for k in ("m1", "m2", "l1", "c1", "c2", "j1", "j2"))
    m11 = j1 + m1 * c1**2 + j2 + m2 * (l1**2 + c2**2 + 2 * l1 * c2 * np.cos(th2))
    m12 = j2 + m2 * (c2**2 + l1 * c2 * np.cos(th2))
    m22 = j2 + m2 * c2**2
    h = m2 * l1 * c2 * np.sin(th2)
    g2 = m2 * c2 * G * np.cos(th1 + th2)
    tau1 = (
        m11 * dd1
        + m12 * dd2
        - h * (2 * d1 * d2 + d2**2)
        + (m1 * c1 + m2 * l1) * G * np.cos(th1)
        + g2
    )
    tau2 = m12 * dd1 + m22 * dd2 + h * d1**2 + g2
    return tau1, tau2


def test_double_pendulum_matches_lagrange_and_newton_euler():
    """FCCF driver moments = relative-coordinate Lagrange torques; elbow and shoulder reactions =
    Newton–Euler on each link (F2 = m2 a2 − m2 g on link 2, F1 = m1 a1 − m1 g + F2 on link 1)."""
    p = dict(m1=1.3, m2=0.8, l1=0.9, l2=0.7, c1=0.4, c2=0.3, j1=0.09, j2=0.04)
    f1 = Sinusoid(amplitude=0.8, frequency=0.7, phase=0.1, offset=-1.0)
    f2 = Polynomial((0.4, 0.9, -1.2, 0.5))
    mod = make_double_pendulum(**p, phi1=f1, phi2rel=f2)
    t = np.linspace(0.0, 2.0, 81)
    k = analyse_kinematics(mod, t)
    r = inverse_dynamics(mod, k.q, k.qd, k.qdd, t)
    th1, d1, dd1 = f1.value(t), f1.first(t), f1.second(t)
    th2, d2, dd2 = f2.value(t), f2.first(t), f2.second(t)
    tau1, tau2 = _double_pendulum_lagrange(p, th1, th2, d1, d2, dd1, dd2)
    for got, ref in ((r.driver_moments["drive1"], tau1), (r.driver_moments["drive2"], tau2)):
        np.testing.assert_allclose(got, ref, rtol=1e-9, atol=1e-9 * np.abs(ref).max())

    # Newton–Euler reactions from absolute angles
    a1, a2 = th1, th1 + th2
    w1, w2 = d1, d1 + d2
    al1, al2 = dd1, dd1 + dd2

    def e(a):
        return np.stack([np.cos(a), np.sin(a)], 1)

    def ep(a):
        return np.stack([-np.sin(a), np.cos(a)], 1)

    acc1 = p["c1"] * (al1[:, None] * ep(a1) - (w1**2)[:, None] * e(a1))
    acc2 = p["l1"] * (al1[:, None] * ep(a1) - (w1**2)[:, None] * e(a1)) + p["c2"] * (
        al2[:, None] * ep(a2) - (w2**2)[:, None] * e(a2)
    )
    gvec = np.array([0.0, -G])
    f_el = p["m2"] * acc2 - p["m2"] * gvec  # on link 2 from link 1
    f_sh = p["m1"] * acc1 - p["m1"] * gvec + f_el  # on link 1 from ground
    scale = np.abs(f_sh).max()
    np.testing.assert_allclose(r.reactions["elbow"].force_on_j, f_el, rtol=1e-9, atol=1e-9 * scale)
    np.testing.assert_allclose(r.reactions["elbow"].force_on_i, -f_el, rtol=1e-9, atol=1e-9 * scale)
    np.testing.assert_allclose(
        r.reactions["shoulder"].force_on_i, f_sh, rtol=1e-9, atol=1e-9 * scale
    )
    # link-frame components of the elbow force on link 2: along u2 and u2⊥
    loc = np.stack([np.sum(f_el * e(a2), 1), np.sum(f_el * ep(a2), 1)], 1)
    np.testing.assert_allclose(
        r.reactions["elbow"].force_on_j_local, loc, rtol=1e-9, atol=1e-9 * scale
    )
    assert r.residual < 1e-9


def test_external_point_force_and_moment():
    """Rod held horizontal (as in the sign test) with a 10 N downward force at its tip (L = 1 m)
    and a pure moment of +2 N·m on it: driver moment = m g L/2 + 10·1 − 2 = 17.81 N·m."""
    mod = Model("rod")
    mod.add_body(
        "rod",
        mass=2.0,
        inertia=1 / 6,
        points={"pin": (-0.5, 0.0), "tip": (0.5, 0.0)},
        pose=(0.5, 0, 0),
    )
    mod.add_revolute("pin", body_i="rod", point_i="pin", ground=(0.0, 0.0))
    mod.add_absolute_angle_driver("hold", body="rod", angle=0.0)
    t = np.zeros(1)
    k = analyse_kinematics(mod, t)
    loads = [PointForce("rod", "tip", (0.0, -10.0)), PureMoment("rod", 2.0)]
    r = inverse_dynamics(mod, k.q, k.qd, k.qdd, t, loads=loads)
    assert r.driver_moments["hold"][0] == pytest.approx(9.81 + 10.0 - 2.0, rel=1e-12)
    np.testing.assert_allclose(r.reactions["pin"].force_on_i[0], [0.0, 29.62], atol=1e-10)


# ---------------------------------------------------------------- q must satisfy Φ(q, t) = 0
def _chain(theta1=0.0):
    """The double pendulum of ``mechanisms`` (link 1: 0.9 m, CoM 0.4 m from the shoulder; link
    2: CoM 0.3 m from the elbow), driven at θ1 = ``theta1`` (absolute) and θ2 − θ1 = 0::

        shoulder o----*----o----*---->
                 (0,0) 0.4  0.9  1.2 m   (horizontal at θ1 = 0)

    The model's length is twice its largest point distance, 2 · 0.5 = 1 m: the tolerance of
    the joints is 1e-4 m, that of the unit vectors and angle drivers 1e-4."""
    return make_double_pendulum(phi1=theta1, phi2rel=0.0)


def test_q_in_millimetres_names_the_joint_furthest_off():
    """Horizontal, q = [0.4, 0, 1, 0, 1.2, 0, 1, 0] in m solves the model; the same in mm
    (centres of mass × 1000) leaves the unit vectors and drivers satisfied, the shoulder off by
    400 − 0.4 = 399.6 m in x and the elbow by (400 + 0.5) − (1200 − 0.3) = −799.2 m in x: the
    elbow is named, with the residual, the tolerance and the likely units."""
    mod = _chain()
    q = np.array([0.4, 0.0, 1.0, 0.0, 1.2, 0.0, 1.0, 0.0])
    z = np.zeros(8)
    ok = inverse_dynamics(mod, q, z, z, 0.0)  # (m: accepted)
    assert ok.driver_moments["drive1"][0] == pytest.approx(
        G * (1.3 * 0.4 + 0.8 * 1.2), rel=1e-12)  # the weights' moments about the shoulder
    mm = q * np.array([1000.0, 1000.0, 1.0, 1.0] * 2)
    np.testing.assert_allclose(mod.phi(mm, 0.0)[0, 2:6], [399.6, 0.0, -799.2, 0.0], atol=1e-9)
    with pytest.raises(ModelError) as got:
        inverse_dynamics(mod, mm, z, z, 0.0)
    assert str(got.value) == (
        "inverse_dynamics: q does not satisfy the constraints of model 'double pendulum' at "
        "frame 0 (t = 0 s): revolute joint 'elbow' is off by -799 m in x (tolerance 0.0001 m): "
        "positions in other units than m (mm?), or of another model? Take q from "
        "analyse_kinematics of this model at t")
    # at the user's risk: no check
    inverse_dynamics(mod, mm, z, z, 0.0, constraint_tol=None)


def test_q_of_other_times_names_the_driver_and_a_bad_unit_vector_its_body():
    """θ1 = t over 5 frames (t = 0 … 0.4 s). The positions of t given with the times t + 0.1
    meet every driver target 0.1 rad short: the absolute driver is off by sin(−0.1) = −0.0998 in
    all 5 frames. Link 2's unit vector scaled by 1.1 in frame 2 only: |u|² − 1 = 0.21, beyond
    its elbow's 0.03 m (relative to their tolerances, 2100 against 300)."""
    mod = _chain(Polynomial((0.0, 1.0)))
    t = np.linspace(0.0, 0.4, 5)
    k = analyse_kinematics(mod, t)
    inverse_dynamics(mod, k.q, k.qd, k.qdd, t)
    with pytest.raises(ModelError) as got:
        inverse_dynamics(mod, k.q, k.qd, k.qdd, t + 0.1)
    msg = str(got.value)
    assert "\n" not in msg
    assert msg.startswith(
        "inverse_dynamics: q does not satisfy the constraints of model 'double pendulum' at "
        "frame 0 (t = 0.1 s): absolute angle driver 'drive1' is off by -0.0998 (tolerance "
        "0.0001); 5 of 5 frames off (frames 0, 1, 2, 3, 4): q not the positions at these times "
        "t (the drivers' targets), or of another model?"), msg
    q = k.q.copy()
    q[2, 6:8] *= 1.1
    with pytest.raises(ModelError, match=r"at frame 2 \(t = 0\.2 s\): the unit vector of body "
                                         r"'link2' has \|u\|² − 1 = 0\.21 \(tolerance 0\.0001\); "
                                         r"1 of 5 frames off \(frame 2\): u must be"):
        inverse_dynamics(mod, q, k.qd, k.qdd, t)


def test_kinematics_of_another_model_or_state_is_not_trusted():
    """``kinematics=`` had skipped the constraint check and reused its factor whenever its q and
    t were these, whatever model it was solved for. θ1 = t over 5 frames (t = 0 … 0.4 s):

    - the driver changed afterwards to θ1 = 2t (``set_driver_function``): the positions miss
      its target by t − 2t, sin(−0.1) = −0.0998 at frame 1 (frame 0, t = 0, meets it): named;
    - another model whose link 1 is 1.0 m, not 0.9 m: the elbow is off by 0.1 m in x at every
      frame (link 1's distal end, 1.0 m out, against link 2's proximal joint at 0.9 m),
      named; before, its multipliers came from the first model's factor;
    - a second instance of the same model: the answer of no ``kinematics=``, to the bit."""
    mod = _chain(Polynomial((0.0, 1.0)))
    t = np.linspace(0.0, 0.4, 5)
    k = analyse_kinematics(mod, t)
    ref = inverse_dynamics(mod, k.q, k.qd, k.qdd, t, kinematics=k)
    twin = _chain(Polynomial((0.0, 1.0)))
    same = inverse_dynamics(twin, k.q, k.qd, k.qdd, t, kinematics=k)
    np.testing.assert_array_equal(same.multipliers,
                                  inverse_dynamics(twin, k.q, k.qd, k.qdd, t).multipliers)
    np.testing.assert_allclose(same.multipliers, ref.multipliers, rtol=1e-12, atol=1e-12)
    longer = make_double_pendulum(l1=1.0, phi1=Polynomial((0.0, 1.0)), phi2rel=0.0)
    with pytest.raises(ModelError, match=r"at frame 0 \(t = 0 s\): revolute joint 'elbow' is "
                                         r"off by 0\.1 m in x"):
        inverse_dynamics(longer, k.q, k.qd, k.qdd, t, kinematics=k)
    mod.set_driver_function("drive1", Polynomial((0.0, 2.0)))
    with pytest.raises(ModelError, match=r"at frame 1 \(t = 0\.1 s\): absolute angle driver "
                                         r"'drive1' is off by -0\.0998 .*4 of 5 frames off"):
        inverse_dynamics(mod, k.q, k.qd, k.qdd, t, kinematics=k)


def test_legitimate_positions_pass_the_constraint_check():
    """q solved by analyse_kinematics (|Φ| < 1e-12) and the same written with 6 decimals
    (|Φ| ≤ ~2e-6 m here) pass, with multipliers those of no check; constraint_tol is checked."""
    mod = _chain(Sinusoid(amplitude=0.8, frequency=1.0))
    t = np.linspace(0.0, 1.0, 51)
    k = analyse_kinematics(mod, t)
    a = inverse_dynamics(mod, k.q, k.qd, k.qdd, t)
    b = inverse_dynamics(mod, k.q, k.qd, k.qdd, t, constraint_tol=None)
    c = inverse_dynamics(mod, k.q, k.qd, k.qdd, t, kinematics=k)
    assert np.array_equal(a.multipliers, b.multipliers)
    np.testing.assert_allclose(c.multipliers, a.multipliers, rtol=1e-12, atol=1e-10)
    rounded = np.round(k.q, 6)
    assert 1e-7 < np.abs(mod.phi(rounded, t)).max() < 1e-5
    inverse_dynamics(mod, rounded, k.qd, k.qdd, t)
    for bad in (0.0, -1e-4, np.nan, "1e-4", True):
        with pytest.raises(ModelError, match="constraint_tol must be a finite number > 0 or "
                                             "None, got"):
            inverse_dynamics(mod, k.q, k.qd, k.qdd, t, constraint_tol=bad)
