"""Kinematic analysis against closed-form mechanism kinematics."""

import numpy as np
import pytest

from fccf.engine.functions import Polynomial
from fccf.engine.kinematics import analyse_kinematics, solve_positions
from fccf.engine.model import Model
from fccf.exceptions import ConvergenceError, ModelError

R, L = 0.1, 0.35  # crank and connecting rod lengths (m)


def slider_crank(phi) -> Model:
    """Crank OA (ground pin at O), rod AB, slider B on the x axis.

            A
           / \\
      r   /   \\  l
         /     \\
        O-------B==  (slider on y = 0)

    Each link's CoM at its midpoint, u along the link from its first to its second point.
    """
    mod = Model("slider-crank")
    mod.add_body(
        "crank",
        mass=1.0,
        inertia=1e-3,
        points={"O": (-R / 2, 0), "A": (R / 2, 0)},
        pose=(R / 2 * np.cos(0.5), R / 2 * np.sin(0.5), 0.5),
    )
    mod.add_body(
        "rod",
        mass=2.0,
        inertia=2e-2,
        points={"A": (-L / 2, 0), "B": (L / 2, 0)},
        pose=(0.2, 0.02, -0.1),
    )
    mod.add_body("slider", mass=0.5, inertia=1e-4, points={"B": (0.0, 0.0)}, pose=(0.43, 0.0, 0.0))
    mod.add_revolute("O", body_i="crank", point_i="O", ground=(0.0, 0.0))
    mod.add_revolute("A", body_i="crank", point_i="A", body_j="rod", point_j="A")
    mod.add_revolute("B", body_i="rod", point_i="B", body_j="slider", point_j="B")
    mod.add_point_on_line("guide", body="slider", point="B", origin=(0, 0), direction=(1, 0))
    mod.add_fixed_direction("slider_angle", body="slider", angle=0.0)
    mod.add_absolute_angle_driver("crank_angle", body="crank", angle=phi)
    return mod


def test_slider_crank_closed_form():
    """x_B = r cos φ + D, D = √(l² − s²), s = r sin φ; differentiate twice by hand:

    ẋ = −r sin φ φ̇ − s ṡ / D,   ṡ = r cos φ φ̇,
    ẍ = −r cos φ φ̇² − r sin φ φ̈ − (ṡ² + s s̈)/D − s² ṡ² / D³,   s̈ = −r sin φ φ̇² + r cos φ φ̈.
    Rod angle ψ = atan2(−s, D).
    """
    phi = Polynomial((0.5, 6.0, 3.0))  # accelerating crank
    mod = slider_crank(phi)
    assert mod.dof == 1
    t = np.linspace(0, 1.0, 101)
    k = analyse_kinematics(mod, t)
    p, pd, pdd = phi.value(t), phi.first(t), phi.second(t)
    s = R * np.sin(p)
    sd = R * np.cos(p) * pd
    sdd = -R * np.sin(p) * pd**2 + R * np.cos(p) * pdd
    D = np.sqrt(L**2 - s**2)
    x = R * np.cos(p) + D
    xd = -R * np.sin(p) * pd - s * sd / D
    xdd = -R * np.cos(p) * pd**2 - R * np.sin(p) * pdd - (sd**2 + s * sdd) / D - s**2 * sd**2 / D**3
    sl = mod.q_slice("slider")
    np.testing.assert_allclose(k.q[:, sl.start], x, atol=1e-12)
    np.testing.assert_allclose(k.qd[:, sl.start], xd, rtol=1e-10, atol=1e-10)
    np.testing.assert_allclose(k.qdd[:, sl.start], xdd, rtol=1e-9, atol=1e-9 * np.abs(xdd).max())
    np.testing.assert_allclose(mod.body_angle(k.q, "rod"), np.arctan2(-s, D), atol=1e-12)
    assert k.max_position_residual < 1e-11


def test_four_bar_closed_form_coupler_angle():
    """Four-bar O2-A-B-O4 with crank a, coupler b, rocker c, ground d along x (Freudenstein).

    For crank angle θ2, the diagonal from A to O4 has length e and angle β; the coupler angle is
    θ3 = β + acos((b² + e² − c²)/(2 b e))·(−1) for the open branch chosen by the initial guess,
    checked here against the position solution, with velocities by finite differences of the
    closed form.
    """
    a, b, c, d = 0.2, 0.5, 0.4, 0.55
    th2 = Polynomial((1.0, 2.0))
    mod = Model("four-bar")
    mod.add_body(
        "crank",
        mass=1,
        inertia=0.01,
        points={"O": (-a / 2, 0), "A": (a / 2, 0)},
        pose=(a / 2 * np.cos(1), a / 2 * np.sin(1), 1.0),
    )
    mod.add_body(
        "coupler",
        mass=1,
        inertia=0.01,
        points={"A": (-b / 2, 0), "B": (b / 2, 0)},
        pose=(0.33, 0.2, -0.2),
    )
    mod.add_body(
        "rocker",
        mass=1,
        inertia=0.01,
        points={"B": (-c / 2, 0), "O": (c / 2, 0)},
        pose=(0.62, 0.17, -1.8),
    )
    mod.add_revolute("O2", body_i="crank", point_i="O", ground=(0, 0))
    mod.add_revolute("A", body_i="crank", point_i="A", body_j="coupler", point_j="A")
    mod.add_revolute("B", body_i="coupler", point_i="B", body_j="rocker", point_j="B")
    mod.add_revolute("O4", body_i="rocker", point_i="O", ground=(d, 0))
    mod.add_absolute_angle_driver("crank_angle", body="crank", angle=th2)
    assert mod.dof == 1
    t = np.linspace(0, 0.5, 51)
    k = analyse_kinematics(mod, t)

    def closed(tt):
        p = th2.value(tt)
        ax, ay = a * np.cos(p), a * np.sin(p)
        ex, ey = d - ax, -ay
        e = np.hypot(ex, ey)
        beta = np.arctan2(ey, ex)
        gam = np.arccos((b**2 + e**2 - c**2) / (2 * b * e))
        return beta + gam  # branch with B above the diagonal

    th3 = closed(t)
    np.testing.assert_allclose(mod.body_angle(k.q, "coupler"), th3, atol=1e-10)
    h = 1e-6
    w3 = (closed(t + h) - closed(t - h)) / (2 * h)
    sl = mod.q_slice("coupler")
    u, ud = k.q[:, sl.start + 2 : sl.start + 4], k.qd[:, sl.start + 2 : sl.start + 4]
    w_fccf = u[:, 0] * ud[:, 1] - u[:, 1] * ud[:, 0]
    np.testing.assert_allclose(w_fccf, w3, rtol=1e-6, atol=1e-6)


def _four_bar(w: float) -> tuple[Model, object]:
    """The four-bar above, its crank at 1 + w t rad, and its coupler's closed form."""
    a, b, c, d = 0.2, 0.5, 0.4, 0.55
    th2 = Polynomial((1.0, w))
    mod = Model("four-bar")
    mod.add_body("crank", mass=1, inertia=0.01, points={"O": (-a / 2, 0), "A": (a / 2, 0)},
                 pose=(a / 2 * np.cos(1), a / 2 * np.sin(1), 1.0))
    mod.add_body("coupler", mass=1, inertia=0.01, points={"A": (-b / 2, 0), "B": (b / 2, 0)},
                 pose=(0.33, 0.2, -0.2))
    mod.add_body("rocker", mass=1, inertia=0.01, points={"B": (-c / 2, 0), "O": (c / 2, 0)},
                 pose=(0.62, 0.17, -1.8))
    mod.add_revolute("O2", body_i="crank", point_i="O", ground=(0, 0))
    mod.add_revolute("A", body_i="crank", point_i="A", body_j="coupler", point_j="A")
    mod.add_revolute("B", body_i="coupler", point_i="B", body_j="rocker", point_j="B")
    mod.add_revolute("O4", body_i="rocker", point_i="O", ground=(d, 0))
    mod.add_absolute_angle_driver("crank_angle", body="crank", angle=th2)

    def closed(tt):
        p = th2.value(tt)
        ex, ey = d - a * np.cos(p), -a * np.sin(p)
        e = np.hypot(ex, ey)
        return np.arctan2(ey, ex) + np.arccos((b**2 + e**2 - c**2) / (2 * b * e))

    return mod, closed


@pytest.mark.parametrize("times", ["in order", "shuffled", "decreasing"])
def test_four_bar_stays_on_its_branch_at_ten_frames_a_turn(times):
    """The crank at 0.63 rad per frame (10 frames a turn), 40 frames: every frame on the open
    branch of the closed form above. Frames 10–13 had jumped to the crossed branch (every 8th
    frame was solved in sequence, 5 rad apart), and with the times shuffled (allowed) 14 of 31,
    with tiny residuals; the frames are now solved in time order and an angle target that
    changes by more than 0.5 rad is reached in steps."""
    mod, closed = _four_bar(2.0)
    t = np.arange(40.0) * 0.315
    if times == "shuffled":
        t = np.random.default_rng(1).permutation(t)
    elif times == "decreasing":
        t = t[::-1]
    k = analyse_kinematics(mod, t)
    err = np.angle(np.exp(1j * (mod.body_angle(k.q, "coupler") - closed(t))))
    assert np.abs(err).max() < 1e-9


def test_an_oscillating_crank_and_a_long_spin_stay_on_the_branch():
    """The four-bar's crank oscillating, θ₂ = 1 + sin 2πt at 25 frames a period (≤ 0.25 rad a
    frame), 60 frames: every frame on the closed form's open branch (a first version of the
    continuation had skipped the turning points and put frames 18–59 on the crossed branch,
    1.3–1.8 rad off); and the crank spinning at 2 rad/s to t = 1e9 s in 3 frames: the same
    configuration as θ₂ mod 2π, in a moment (the continuation takes wrapped angles: it had
    counted 4e9 steps)."""
    from fccf.engine.functions import Analytic

    mod, closed = _four_bar(2.0)
    a, b, c, d = 0.2, 0.5, 0.4, 0.55

    def closed_at(p):
        ex, ey = d - a * np.cos(p), -a * np.sin(p)
        e = np.hypot(ex, ey)
        return np.arctan2(ey, ex) + np.arccos((b**2 + e**2 - c**2) / (2 * b * e))

    w = 2 * np.pi
    mod.set_driver_function("crank_angle", Analytic(lambda t: 1 + np.sin(w * t),
                                                    lambda t: w * np.cos(w * t),
                                                    lambda t: -w * w * np.sin(w * t)))
    t = np.arange(60) / 25.0
    k = analyse_kinematics(mod, t)
    err = np.angle(np.exp(1j * (mod.body_angle(k.q, "coupler") - closed_at(1 + np.sin(w * t)))))
    assert np.abs(err).max() < 1e-9
    mod, closed = _four_bar(2.0)
    t = np.array([0.0, 5e8, 1e9])
    k = analyse_kinematics(mod, t)
    err = np.angle(np.exp(1j * (mod.body_angle(k.q, "coupler") - closed(t))))
    assert np.abs(err).max() < 1e-6


def test_a_point_driven_arm_keeps_its_elbow():
    """A two-link arm (0.5 m links, shoulder at the origin), its tip driven round a 0.9 m
    circle at 0.4 rad a frame, the pose elbow-down: the relative angle stays
    +acos((r² − 2l²)/(2l²)) = +0.902 rad in every frame (it had flipped to −0.902 in 17 of 30
    frames: a point target moving 0.36 m a frame, 8 frames between the coarse ones, is now
    reached in steps too)."""
    from fccf.engine.functions import Analytic

    l, r = 0.5, 0.9
    q2 = np.arccos((r * r - 2 * l * l) / (2 * l * l))
    q1 = -np.arctan2(l * np.sin(q2), l + l * np.cos(q2))
    mod = Model("arm")
    mod.add_body("l1", mass=1, inertia=l * l / 12, points={"p": (-l / 2, 0), "d": (l / 2, 0)},
                 pose=(l / 2 * np.cos(q1), l / 2 * np.sin(q1), q1))
    mod.add_body("l2", mass=1, inertia=l * l / 12, points={"p": (-l / 2, 0), "tip": (l / 2, 0)},
                 pose=(l * np.cos(q1) + l / 2 * np.cos(q1 + q2),
                       l * np.sin(q1) + l / 2 * np.sin(q1 + q2), q1 + q2))
    mod.add_revolute("sh", body_i="l1", point_i="p", ground=(0, 0))
    mod.add_revolute("el", body_i="l1", point_i="d", body_j="l2", point_j="p")
    mod.add_point_driver("tip", body="l2", point="tip", trajectory=Analytic(
        lambda t: r * np.stack([np.cos(t), np.sin(t)], -1),
        lambda t: r * np.stack([-np.sin(t), np.cos(t)], -1),
        lambda t: -r * np.stack([np.cos(t), np.sin(t)], -1)))
    t = np.arange(30) * 0.4
    k = analyse_kinematics(mod, t)
    rel = np.angle(np.exp(1j * (mod.body_angle(k.q, "l2") - mod.body_angle(k.q, "l1"))))
    np.testing.assert_allclose(rel, q2, atol=1e-9)


def test_an_angle_driver_far_from_the_pose_is_met_at_its_angle_not_its_opposite():
    """A rod (m = 1 kg, L = 1 m, J = 1/12) pinned at its end, driven at θ = 2 + 0.5 sin 2πt,
    no pose given (the guess: angle 0). Its equation sin(θ − θ(t)) = 0 also holds at θ(t) + π,
    where Newton from 0 had landed: the body angle off by π in every frame and the torque off
    by up to 14.5 N·m. Closed form: τ = (J + m L²/4) θ̈ + m g (L/2) cos θ."""
    mod = Model("rod")
    mod.add_body("rod", mass=1.0, inertia=1 / 12, points={"pin": (-0.5, 0.0)})
    mod.add_revolute("pin", body_i="rod", point_i="pin", ground=(0.0, 0.0))
    mod.add_absolute_angle_driver(
        "d", body="rod", angle={"sine": {"amplitude": 0.5, "frequency": 1.0, "offset": 2.0}})
    t = np.linspace(0.0, 1.0, 41)
    k = analyse_kinematics(mod, t)
    th = 2.0 + 0.5 * np.sin(2 * np.pi * t)
    np.testing.assert_allclose(mod.body_angle(k.q, "rod"), th, atol=1e-10)
    from fccf.engine.inverse import inverse_dynamics

    tau = inverse_dynamics(mod, k.q, k.qd, k.qdd, t).driver_moments["d"]
    thdd = -0.5 * (2 * np.pi) ** 2 * np.sin(2 * np.pi * t)
    np.testing.assert_allclose(tau, (1 / 12 + 0.25) * thdd + 9.81 * 0.5 * np.cos(th),
                               atol=1e-8)


def test_a_frame_at_a_singular_configuration_is_said():
    """A parallelogram four-bar (crank = rocker = 0.3 m, coupler = ground = 0.6 m), its crank
    driven through θ = 0, where all links are collinear and Φ_q is singular (a bifurcation).
    The frame at θ = 0 had come out with the rocker turning backwards and a crank torque of
    −4.6e5 N·m between neighbours of 8.8, without a word (its residuals tiny). Its condition
    number (4e7; its neighbours' 1.6e3, a well-posed model's 5–150) is now estimated and the
    frame named in a SingularConfigurationWarning; a model away from it says nothing."""
    import warnings

    from fccf.engine.kinematics import SINGULAR_CONDITION, SingularConfigurationWarning

    a, b = 0.3, 0.6

    def parallelogram(th0: float) -> Model:
        m = Model("par")
        m.add_body("crank", mass=1, inertia=a * a / 12, points={"A": (-a / 2, 0), "B": (a / 2, 0)},
                   pose=(a / 2 * np.cos(th0), a / 2 * np.sin(th0), th0))
        m.add_body("coupler", mass=2, inertia=b * b / 3, points={"B": (-b / 2, 0), "C": (b / 2, 0)},
                   pose=(a * np.cos(th0) + b / 2, a * np.sin(th0), 0))
        m.add_body("rocker", mass=1, inertia=a * a / 12, points={"D": (-a / 2, 0), "C": (a / 2, 0)},
                   pose=(b + a / 2 * np.cos(th0), a / 2 * np.sin(th0), th0))
        m.add_revolute("A", body_i="crank", point_i="A", ground=(0, 0))
        m.add_revolute("B", body_i="crank", point_i="B", body_j="coupler", point_j="B")
        m.add_revolute("C", body_i="coupler", point_i="C", body_j="rocker", point_j="C")
        m.add_revolute("D", body_i="rocker", point_i="D", ground=(b, 0))
        m.add_absolute_angle_driver("drive", body="crank", angle={"polynomial": [th0, 1.0]})
        return m

    t = np.linspace(0.0, 1.0, 101)  # θ = −0.5 + t: θ = 0 at frame 50
    with pytest.warns(SingularConfigurationWarning, match=r"1 frame\(s\) near a singular "
                      r"configuration .* at frame 50, t = 0.5 s"):
        k = analyse_kinematics(parallelogram(-0.5), t)
    assert k.condition[50] > SINGULAR_CONDITION > k.condition[[40, 60]].max()
    with warnings.catch_warnings():
        warnings.simplefilter("error", SingularConfigurationWarning)
        analyse_kinematics(parallelogram(0.2), np.linspace(0.0, 1.0, 11))  # θ in 0.2 .. 1.2


def test_not_fully_driven_model_is_reported():
    """A free pendulum (1 DOF, no driver) cannot be analysed kinematically: the error says why."""
    mod = Model("free")
    mod.add_body("b", mass=1, inertia=0.1, points={"p": (-0.5, 0)})
    mod.add_revolute("pin", body_i="b", point_i="p", ground=(0, 0))
    with pytest.raises(ModelError, match="not fully driven.*1 DOF"):
        analyse_kinematics(mod, np.zeros(1))


def test_non_convergence_names_frame_and_constraint():
    """A crank (1 m) and rod (0.2 m) whose end must slide on the line y = 3 m: unreachable,
    since the rod end is at most 1.2 m from O. Newton–Raphson fails; the message names the frame,
    the time and the constraint with the largest residual (the guide)."""
    mod = Model("broken")
    mod.add_body("crank", mass=1, inertia=0.01, points={"O": (-0.5, 0), "A": (0.5, 0)})
    mod.add_body("rod", mass=1, inertia=0.01, points={"A": (-0.1, 0), "B": (0.1, 0)})
    mod.add_revolute("O", body_i="crank", point_i="O", ground=(0, 0))
    mod.add_revolute("A", body_i="crank", point_i="A", body_j="rod", point_j="A")
    mod.add_point_on_line("guide", body="rod", point="B", origin=(0.0, 3.0), direction=(1, 0))
    mod.add_absolute_angle_driver("c", body="crank", angle=0.2)
    assert mod.dof == 1
    with pytest.raises(ConvergenceError, match=r"frame 0 \(t = 0 s\).*'guide'"):
        solve_positions(mod, np.zeros(1), max_iter=15)


def _dense_solve(jac, rhs, transpose):
    dense = jac.dense()
    if transpose:
        dense = dense.transpose(0, 2, 1)
    return np.linalg.solve(dense, rhs[:, :, None])[:, :, 0]


@pytest.mark.parametrize("which", ["slider_crank", "human"])
def test_frame_factor_equals_dense_solves(which):
    """FrameFactor (one factorisation for Φ_q x = b and Φ_qᵀ y = b) against numpy's dense solve
    frame by frame, on a closed loop (the slider-crank: one strongly coupled block of its three
    bodies) and on the 15-body tree of the human model (4 x 4 blocks, one per body), and the
    SuperLU path (forced) on the same matrices; Φ_q x and Φ_qᵀ y by its matvec / rmatvec."""
    from fccf.engine import kinematics as K

    if which == "slider_crank":
        mod = slider_crank(Polynomial((0.5, 6.0, 3.0)))
        t = np.linspace(0, 1.0, 41)
        q = analyse_kinematics(mod, t).q
    else:
        from fccf.bodies.anthropometry import segment_table
        from fccf.bodies.human import build_human_model

        mod = build_human_model(segment_table(sex="female", age_group="adult", height=1.63,
                                              mass=54.0)).model
        q = np.tile(mod.q_from_poses(), (5, 1))
        t = np.zeros(5)
    jac = mod.jacobian(q, t)
    rng = np.random.default_rng(3)
    b = rng.standard_normal((q.shape[0], mod.n_q))
    lu = K.factor_frames(jac)
    assert lu._plan is not None  # the block path
    sizes = sorted(len(blk[0]) for blk in lu._plan.blocks)
    if which == "human":
        assert set(sizes) == {4} and len(sizes) == len(mod.bodies)
    for transpose in (False, True):
        x = lu.solve(b, transpose=transpose)
        ref = _dense_solve(jac, b, transpose)
        np.testing.assert_allclose(x, ref, rtol=1e-10, atol=1e-10 * np.abs(ref).max())
        back = lu.rmatvec(x) if transpose else lu.matvec(x)
        np.testing.assert_allclose(back, b, atol=1e-9)
    plans = dict(K._BLOCK_PLANS)
    try:
        K._BLOCK_PLANS.clear()
        K._BLOCK_PLANS[(jac.shape[0], jac.rows.tobytes(), jac.cols.tobytes())] = None
        slu = K.factor_frames(jac)
        assert slu._plan is None and slu._lu is not None  # SuperLU
        for transpose in (False, True):
            np.testing.assert_allclose(slu.solve(b, transpose=transpose),
                                       lu.solve(b, transpose=transpose), rtol=1e-9, atol=1e-9)
    finally:
        K._BLOCK_PLANS.clear()
        K._BLOCK_PLANS.update(plans)


def test_body_block_inverses_equal_lapack():
    """The 4 x 4 diagonal blocks of a tree (the human model, configurations off the unit
    circle) inverted by their 2 x 2 blocks equal numpy's LU inverses to round-off; a block with
    three equations in x, y (a body pinned at one point, another point on a line) is left to
    numpy; a singular block (a zero unit vector) makes the factorisation name its frame."""
    from fccf.bodies.anthropometry import segment_table
    from fccf.bodies.human import build_human_model
    from fccf.engine import kinematics as K

    mod = build_human_model(segment_table(sex="male", age_group="adult", height=1.8,
                                          mass=80.0)).model
    rng = np.random.default_rng(7)
    q = mod.q_from_poses() + 0.2 * rng.standard_normal((6, mod.n_q))
    jac = mod.jacobian(q, np.zeros(6))
    plan = K.factor_frames(jac)._plan
    idx = list(range(len(plan.blocks)))
    got = K._body_block_inverse(plan, idx, jac.values)
    want = np.linalg.inv(K._gather(jac.values, np.stack([b[2] for b in plan.blocks])))
    assert got is not None and got.shape == want.shape == (6, len(mod.bodies), 4, 4)
    np.testing.assert_allclose(got, want, rtol=0, atol=1e-12 * np.abs(want).max())

    guided = Model("guided")
    guided.add_body("a", mass=1.0, inertia=0.1, points={"p": (-0.5, 0.0), "d": (0.5, 0.0)},
                    pose=(0.4, 0.3, 0.6))
    guided.add_revolute("pin", body_i="a", point_i="p", ground=(0.0, 0.0))
    guided.add_point_on_line("slot", body="a", point="d", origin=(0.0, 0.6))
    qg = np.tile(guided.q_from_poses(), (3, 1))
    jg = guided.jacobian(qg, np.zeros(3))
    pg = K.factor_frames(jg)._plan
    assert K._body_block_inverse(pg, [0], jg.values) is None

    q[4, 2:4] = 0.0  # the first body's unit vector: its block is singular in frame 4
    with pytest.raises(ModelError, match="frame 4"):
        K.factor_frames(mod.jacobian(q, np.zeros(6)))


def test_complex_times_are_refused():
    """Complex times had been taken with their imaginary part dropped (a numpy warning only)."""
    mod = Model("rod")
    mod.add_body("rod", mass=1.0, inertia=1 / 12, points={"pin": (-0.5, 0.0)})
    mod.add_revolute("pin", body_i="rod", point_i="pin", ground=(0.0, 0.0))
    mod.add_absolute_angle_driver("d", body="rod", angle=0.3)
    with pytest.raises(ModelError, match="t must be real numbers .* got complex ones"):
        analyse_kinematics(mod, np.array([0.0, 1.0 + 1.0j]))


def _arm(l1: float = 0.5, l2: float = 0.5, pin: bool = True, a: float = 0.6) -> Model:
    """Two links (l1, l2 m) hinged at the elbow, link 1 pinned to the ground at the origin
    (``pin``); posed bent, at ±``a`` = 0.6 rad from x (stretched, Newton could not bend it)::

                   el o
                    /   \\
           l1     /       \\   l2
        sh o                * tip
    """
    mod = Model("arm")
    elbow = l1 * np.array([np.cos(a), np.sin(a)])
    mod.add_body("l1", mass=1, inertia=0.02, points={"p": (-l1 / 2, 0), "d": (l1 / 2, 0)},
                 pose=(*(elbow / 2), a))
    mod.add_body("l2", mass=1, inertia=0.02, points={"p": (-l2 / 2, 0), "tip": (l2 / 2, 0)},
                 pose=(*(elbow + l2 / 2 * np.array([np.cos(a), -np.sin(a)])), -a))
    if pin:
        mod.add_revolute("sh", body_i="l1", point_i="p", ground=(0, 0))
    mod.add_revolute("el", body_i="l1", point_i="d", body_j="l2", point_j="p")
    return mod


def test_an_unreachable_target_names_the_driver():
    """The arm (0.5 m links) whose tip is driven to (1.5, 0) m, beyond its 1 m reach: Newton's
    largest residual is then in a unit vector (8.8e12), which the error had named; it now names
    the driver, its target, the anchor it is measured from and the reach (0.5 + 0.5 m)."""
    mod = _arm()
    mod.add_point_driver("tip", body="l2", point="tip", trajectory=(1.5, 0.0))
    with pytest.raises(ConvergenceError) as got:
        analyse_kinematics(mod, np.array([0.0]))
    assert str(got.value) == (
        "model 'arm': position analysis at frame 0 (t = 0 s): the target (1.5, 0) m of point "
        "driver 'tip' is out of reach: 1.5 m from joint 'sh' at (0, 0) m, beyond the 1 m that "
        "bodies 'l2', 'l1' reach; check the trajectory (in m?) and the model's lengths")


def test_a_start_at_a_singular_configuration_is_said():
    """The arm posed straight along x (``a = 0``: shoulder, elbow and tip in line) with its tip
    driven to (0.5, 0) m, within reach: Φ_q there is singular (the straight arm cannot shorten;
    condition ~1e16), Newton diverges, and the error had said only "a target the model cannot
    reach at this time, or a guess too far from it?". It now says the start was singular and
    what to give. Posed bent, the same target is met at the closed-form elbow angle
    |θ| = acos((d² − l1² − l2²)/(2 l1 l2)) = acos(−0.5) = 2π/3::

        straight (singular):  sh o-----o-----* tip      bent:      o el
                                                                  / \
                                                            sh o     * tip (0.5, 0)
    """
    for pose, bent in ((0.0, False), (0.6, True)):
        mod = _arm(a=pose)
        mod.add_point_driver("tip", body="l2", point="tip", trajectory=(0.5, 0.0))
        if not bent:
            with pytest.raises(ConvergenceError, match=r"position analysis did not converge at "
                               r"frame 0 .* it started from a singular configuration \(the "
                               r"constraint Jacobian's condition number there .*e\+1[2-9].* "
                               r"give the bodies poses bent the way the motion goes$"):
                analyse_kinematics(mod, np.array([0.0]))
            continue
        k = analyse_kinematics(mod, np.array([0.0]))
        rel = mod.body_angle(k.q, "l2") - mod.body_angle(k.q, "l1")
        np.testing.assert_allclose(np.abs(np.angle(np.exp(1j * rel))), 2 * np.pi / 3,
                                   atol=1e-9)


def test_a_target_leaving_the_reach_names_its_first_frame():
    """The tip driven along x = 0.55 + t m, t = 0 … 1 s in 11 frames: within the 1 m reach
    up to t = 0.4 s (0.95 m), out of it from t = 0.5 s (1.05 m): frame 5 is named."""
    mod = _arm()
    t = np.linspace(0.0, 1.0, 11)
    mod.add_point_driver("tip", body="l2", point="tip",
                         trajectory=(t, np.stack([0.55 + t, 0.0 * t], axis=1)))
    analyse_kinematics(mod, t[:5])
    with pytest.raises(ConvergenceError, match=r"at frame 5 \(t = 0\.5 s\): the target "
                                               r"\(1\.05, 0\) m of point driver 'tip' is out "
                                               r"of reach: 1\.05 m from joint 'sh'"):
        analyse_kinematics(mod, t)


def test_a_target_too_near_or_beyond_another_driven_point_names_the_driver():
    """Links of 0.7 and 0.3 m fold no nearer than 2 · 0.7 − 1.0 = 0.4 m to the shoulder: a tip
    target at (0.2, 0.1) m, 0.2236 m away, cannot be reached. Without the shoulder pin, link
    1's end driven to (0, 1) m and the tip to (0, −0.2) m: 1.2 m apart, beyond the 1 m of the
    two links; the first driver, 'hip', is named, measured from the other's target."""
    near = _arm(0.7, 0.3)
    near.add_point_driver("tip", body="l2", point="tip", trajectory=(0.2, 0.1))
    with pytest.raises(ConvergenceError, match=r"the target \(0\.2, 0\.1\) m of point driver "
                                               r"'tip' is out of reach: 0\.2236 m from joint "
                                               r"'sh' at \(0, 0\) m, nearer than the 0\.4 m "
                                               r"that bodies 'l2', 'l1' can fold to"):
        analyse_kinematics(near, np.array([0.0]))
    free = _arm(pin=False)
    free.add_point_driver("hip", body="l1", point="p", trajectory=(0.0, 1.0))
    free.add_point_driver("tip", body="l2", point="tip", trajectory=(0.0, -0.2))
    with pytest.raises(ConvergenceError, match=r"the target \(0, 1\) m of point driver 'hip' "
                                               r"is out of reach: 1\.2 m from point driver "
                                               r"'tip''s target at \(0, -0\.2\) m, beyond the "
                                               r"1 m that bodies 'l1', 'l2' reach"):
        analyse_kinematics(free, np.array([0.0]))


def test_a_long_chain_turns_its_last_link_by_all_its_joints():
    """An open chain of 25 links (0.4 m) pinned at the origin, no pose given, link 0 driven at
    0.2 + t and every relative angle at 0.1 + 0.5 t, 21 frames on [0, 1]: the last link's
    absolute angle is 0.2 + t + 24 (0.1 + 0.5 t) (one solution per frame). Each joint's change
    alone had been kept under the continuation's step while the last link turned 5.4 rad: no
    convergence; the change summed along the chain is now stepped."""
    n, L = 25, 0.4
    mod = Model("chain")
    for i in range(n):
        mod.add_body(f"b{i}", mass=1, inertia=L * L / 12,
                     points={"p": (-L / 2, 0), "d": (L / 2, 0)})
    mod.add_revolute("j0", body_i="b0", point_i="p", ground=(0, 0))
    mod.add_absolute_angle_driver("d0", body="b0", angle=Polynomial((0.2, 1.0)))
    for i in range(1, n):
        mod.add_revolute(f"j{i}", body_i=f"b{i - 1}", point_i="d", body_j=f"b{i}", point_j="p")
        mod.add_relative_angle_driver(f"d{i}", body_i=f"b{i - 1}", body_j=f"b{i}",
                                      angle=Polynomial((0.1, 0.5)))
    t = np.linspace(0, 1, 21)
    k = analyse_kinematics(mod, t)
    want = 0.2 + t + (n - 1) * (0.1 + 0.5 * t)
    err = np.angle(np.exp(1j * (mod.body_angle(k.q, f"b{n - 1}") - want)))
    assert np.abs(err).max() < 1e-9


def test_q0_and_q_guess_together_are_refused():
    """``q0`` had been ignored without a word when ``q_guess`` was given too."""
    mod = Model("rod")
    mod.add_body("rod", mass=1.0, inertia=1 / 12, points={"pin": (-0.5, 0.0)})
    mod.add_revolute("pin", body_i="rod", point_i="pin", ground=(0.0, 0.0))
    mod.add_absolute_angle_driver("d", body="rod", angle=0.3)
    t = np.array([0.0, 1.0])
    q = analyse_kinematics(mod, t).q
    with pytest.raises(ModelError, match="give q0 .* or q_guess .*, not both"):
        analyse_kinematics(mod, t, q0=q[0], q_guess=q)


def test_the_sequential_frames_count_their_iterations():
    """The frames solved in sequence (every 8th) had reported 0 Newton iterations, their
    batched pass starting from their own solution; the first frame, solved from the pose 2 rad
    away in steps of at most 0.5 rad, takes several."""
    mod = Model("rod")
    mod.add_body("rod", mass=1.0, inertia=1 / 12, points={"pin": (-0.5, 0.0)})
    mod.add_revolute("pin", body_i="rod", point_i="pin", ground=(0.0, 0.0))
    mod.add_absolute_angle_driver("d", body="rod", angle=2.0)
    k = analyse_kinematics(mod, np.linspace(0.0, 1.0, 17))
    assert k.iterations[0] >= 4 and (k.iterations[1:8] == 0).all()
