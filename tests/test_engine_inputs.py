"""Input checks of the engine's analyses: each bad argument of
:func:`fccf.engine.kinematics.analyse_kinematics` (and ``solve_positions``,
``solve_velocities``, ``solve_accelerations``), :func:`fccf.engine.inverse.inverse_dynamics` and
:func:`fccf.engine.forward.simulate` gives one clear one-line :class:`~fccf.exceptions.ModelError`
naming the argument and the frame (index and time), never numpy's or LAPACK's message (LAPACK
had printed ``** On entry to DLASCL parameter number 4`` on stderr for a NaN time); valid input
gives the same numbers, to the bit, as with the checks bypassed, and the closed forms of a driven
pendulum (the README's).
"""

from __future__ import annotations

import numpy as np
import pytest
from mechanisms import make_double_pendulum

from fccf import Model, analyse_kinematics, inverse_dynamics
from fccf.bodies.anthropometry import segment_table
from fccf.bodies.human import build_human_model, set_motion
from fccf.engine import inverse as inverse_mod
from fccf.engine import kinematics as kinematics_mod
from fccf.engine.forward import simulate
from fccf.engine.functions import Analytic
from fccf.engine.kinematics import solve_accelerations, solve_positions, solve_velocities
from fccf.exceptions import ConvergenceError, ModelError

T = np.linspace(0.0, 1.0, 101)
AMPLITUDE, FREQUENCY = 0.5, 1.0


def pendulum() -> Model:
    """The README's pendulum: a rod (m = 2 kg, L = 1 m) pinned at one end, its angle from the
    x axis driven as 0.5 sin(2π t)."""
    m = Model("pendulum")
    m.add_body("rod", mass=2.0, inertia=2.0 / 12, points={"pin": (-0.5, 0.0)},
               pose=(0.5, 0.0, 0.0))
    m.add_revolute("pin", body_i="rod", point_i="pin", ground=(0.0, 0.0))
    m.add_absolute_angle_driver("swing", body="rod",
                                angle={"sine": {"amplitude": AMPLITUDE, "frequency": FREQUENCY}})
    return m


@pytest.fixture(scope="module")
def kin():
    return analyse_kinematics(pendulum(), T)


def raises(exc_type, call, *texts: str) -> str:
    """``call()`` raises ``exc_type`` with a one-line message containing every ``texts``."""
    with pytest.raises(exc_type) as got:
        call()
    msg = str(got.value)
    assert "\n" not in msg, msg
    for text in texts:
        assert text in msg, (text, msg)
    return msg


def with_nan(a: np.ndarray, frame: int | list[int], col: int, value: float = np.nan):
    out = np.array(a, dtype=float, copy=True)
    out[frame, col] = value
    return out


# ---------------------------------------------------------------- analyse_kinematics: t
def test_nan_time_names_t_and_the_frame_and_prints_nothing(capfd):
    t = T.copy()
    t[50] = np.nan
    raises(ModelError, lambda: analyse_kinematics(pendulum(), t),
           "analyse_kinematics: t is not finite at frame 50 (t[50] = nan); times must be "
           "finite, s")
    out, err = capfd.readouterr()
    assert err == "" and out == ""


def test_several_non_finite_times_are_listed():
    t = T.copy()
    t[[3, 7, 9, 11, 13, 15, 20]] = [np.inf, np.nan, np.nan, -np.inf, np.nan, np.nan, np.nan]
    raises(ModelError, lambda: analyse_kinematics(pendulum(), t),
           "t is not finite at frames 3, 7, 9, 11, 13 and 2 more (t[3] = inf)")


@pytest.mark.parametrize(("t", "texts"), [
    (np.array([]), ("analyse_kinematics: t is empty; at least 1 frame is needed",
                    "(n_frames,)")),
    (T.reshape(-1, 1), ("analyse_kinematics: t must have shape (n_frames,) (times, s), got "
                        "shape (101, 1)",)),
    (np.zeros((2, 3)), ("t must have shape (n_frames,)", "(2, 3)")),
    ("soon", ("analyse_kinematics: t must be an array of numbers (n_frames,), s, got str",)),
    ([0.0, [0.1, 0.2]], ("t must be an array of numbers", "got list")),
])
def test_bad_time_arrays(t, texts):
    raises(ModelError, lambda: analyse_kinematics(pendulum(), t), *texts)


def test_other_arguments_of_the_position_analysis():
    m = pendulum()
    q0 = m.q_from_poses()
    raises(ModelError, lambda: analyse_kinematics(m, T, q0=with_nan(q0[None], 0, 2)[0]),
           "analyse_kinematics: q0 is not finite at coordinate 2 (body 'rod' u_x) = nan")
    raises(ModelError, lambda: analyse_kinematics(m, T, q0=q0[:3]),
           "q0 must have shape (n_q = 4,) for model 'pendulum', got shape (3,)")
    guess = np.tile(q0, (T.size, 1))
    raises(ModelError, lambda: analyse_kinematics(m, T, q_guess=with_nan(guess, 30, 1)),
           "analyse_kinematics: q_guess is not finite at frame 30 (t = 0.3 s), coordinate 1 "
           "(body 'rod' y) = nan")
    raises(ModelError, lambda: analyse_kinematics(m, T, q_guess=guess[:5]),
           "q_guess must have shape (101, 4)", "got shape (5, 4)")
    for tol in (0.0, -1e-9, np.nan, "1e-9", True):
        raises(ModelError, lambda tol=tol: analyse_kinematics(m, T, tol=tol),
               "analyse_kinematics: tol must be a finite number > 0")
    for max_iter in (-1, 2.5, None):
        raises(ModelError, lambda max_iter=max_iter: analyse_kinematics(m, T, max_iter=max_iter),
               "analyse_kinematics: max_iter must be an integer >= 0")
    raises(ModelError, lambda: solve_positions(m, [0.0, np.nan]),
           "solve_positions: t is not finite at frame 1")


def test_repeated_and_decreasing_times_are_analysed_frame_by_frame(kin, capfd):
    """Each frame is analysed at its own time (no differences between frames): repeated,
    decreasing or shuffled times are legitimate and give every frame's result. Constant times
    had given LAPACK's "SVD did not converge" (a 0/0 extrapolation between the coarse frames)."""
    m = pendulum()
    rng = np.random.default_rng(1)
    for idx in (np.arange(T.size)[::-1], rng.permutation(T.size), np.zeros(T.size, int),
                np.r_[0, 0, 0, np.arange(T.size - 3)], np.repeat(np.arange(13), 8)[:T.size]):
        got = analyse_kinematics(m, T[idx])
        np.testing.assert_allclose(got.q, kin.q[idx], atol=1e-11)
        np.testing.assert_allclose(got.qd, kin.qd[idx], atol=1e-10)
        np.testing.assert_allclose(got.qdd, kin.qdd[idx], atol=1e-9)
    assert capfd.readouterr().err == ""


def test_a_driver_not_finite_at_a_finite_time_is_a_convergence_error(capfd):
    m = pendulum()
    bad = Analytic(lambda t: np.where(t > 0.5, np.nan, 0.1 * t), lambda t: 0.1 + 0 * t,
                   lambda t: 0 * t)
    m.set_driver_function("swing", bad)
    # (the first frame after 0.5 s that the coarse pass solves: every 8th)
    raises(ConvergenceError, lambda: analyse_kinematics(m, T),
           "model 'pendulum': position analysis at frame 56 (t = 0.56 s): the position "
           "equations are not finite in absolute_angle constraint 'swing' (equation 0)")
    assert capfd.readouterr().err == ""


def test_velocities_and_accelerations_check_their_arrays(kin):
    m = pendulum()
    raises(ModelError, lambda: solve_velocities(m, with_nan(kin.q, 7, 3), T),
           "solve_velocities: q is not finite at frame 7 (t = 0.07 s), coordinate 3 "
           "(body 'rod' u_y) = nan")
    raises(ModelError, lambda: solve_accelerations(m, kin.q, with_nan(kin.qd, 9, 0, np.inf), T),
           "solve_accelerations: qd is not finite at frame 9 (t = 0.09 s), coordinate 0 "
           "(body 'rod' x) = inf")
    raises(ModelError, lambda: solve_accelerations(m, kin.q, kin.qd[:, :3], T),
           "solve_accelerations: qd must have shape (101, 4)", "got shape (101, 3)")
    assert np.array_equal(solve_velocities(m, kin.q, T), kin.qd)


# ---------------------------------------------------------------- inverse_dynamics
def test_nan_in_one_frame_of_q_names_q_frame_time_and_coordinate(kin, capfd):
    m = pendulum()
    q = with_nan(kin.q, 5, 0)
    raises(ModelError, lambda: inverse_dynamics(m, q, kin.qd, kin.qdd, T),
           "inverse_dynamics: q is not finite at frame 5 (t = 0.05 s), coordinate 0 "
           "(body 'rod' x) = nan")
    out, err = capfd.readouterr()
    assert err == "" and out == ""


def test_every_array_of_inverse_dynamics_is_checked(kin):
    m = pendulum()
    msg = raises(ModelError,
                 lambda: inverse_dynamics(m, kin.q, with_nan(kin.qd, [40, 41, 60], 2),
                                          kin.qdd, T),
                 "inverse_dynamics: qd is not finite at frame 40 (t = 0.4 s), coordinate 2 "
                 "(body 'rod' u_x) = nan; 3 frames not finite: frames 40, 41, 60")
    assert msg.endswith("frames 40, 41, 60")
    raises(ModelError,
           lambda: inverse_dynamics(m, kin.q, kin.qd, with_nan(kin.qdd, 100, 1, -np.inf), T),
           "qdd is not finite at frame 100 (t = 1 s), coordinate 1 (body 'rod' y) = -inf")
    t = T.copy()
    t[12] = np.nan
    raises(ModelError, lambda: inverse_dynamics(m, kin.q, kin.qd, kin.qdd, t),
           "inverse_dynamics: t is not finite at frame 12 (t[12] = nan)")


@pytest.mark.parametrize(("args", "texts"), [
    (lambda k: (k.q[:50], k.qd, k.qdd, T),
     ("inverse_dynamics: qd must have shape (50, 4) (the 50 frames of q, n_q = 4 coordinates "
      "of model 'pendulum'), got shape (101, 4)",)),
    (lambda k: (k.q[:, :3], k.qd, k.qdd, T),
     ("inverse_dynamics: q must have shape (n_frames, 4) (frames first, n_q = 4 coordinates of "
      "model 'pendulum'), got shape (101, 3)",)),
    (lambda k: (k.q.T, k.qd, k.qdd, T), ("q must have shape (n_frames, 4)", "(4, 101)")),
    (lambda k: (k.q, k.qd, k.qdd[None], T), ("qdd must have shape (101, 4)", "(1, 101, 4)")),
    (lambda k: (k.q, None, k.qdd, T), ("qd must have shape (101, 4)", "got shape ()")),
    (lambda k: (k.q, k.qd, k.qdd, T[:10]),
     ("inverse_dynamics: t must have shape (101,) (one time per frame of q) or (1,)",
      "got shape (10,)")),
    (lambda k: (k.q, k.qd, k.qdd, T[:, None]), ("t must have shape (n_frames,)", "(101, 1)")),
    (lambda k: (k.q, k.qd, k.qdd, "now"), ("t must be an array of numbers",)),
])
def test_shapes_of_inverse_dynamics(kin, args, texts):
    raises(ModelError, lambda: inverse_dynamics(pendulum(), *args(kin)), *texts)


def test_inverse_dynamics_still_takes_what_it_took(kin):
    """Lists, one configuration ``(n_q,)``, one time for every frame and zero frames."""
    m = pendulum()
    ref = inverse_dynamics(m, kin.q, kin.qd, kin.qdd, T)
    got = inverse_dynamics(m, kin.q.tolist(), kin.qd.tolist(), kin.qdd.tolist(), T.tolist())
    assert np.array_equal(got.multipliers, ref.multipliers)
    one = inverse_dynamics(m, kin.q[3], kin.qd[3], kin.qdd[3], T[3])
    assert np.array_equal(one.multipliers, ref.multipliers[3:4])
    still = np.tile(kin.q[0], (T.size, 1))  # (the pose at t = 0: the driver's target there)
    static = inverse_dynamics(m, still, 0 * kin.qd, 0 * kin.qdd, np.zeros(1))
    assert static.multipliers.shape == (T.size, m.n_c)
    empty = inverse_dynamics(m, np.zeros((0, 4)), np.zeros((0, 4)), np.zeros((0, 4)),
                             np.zeros(0))
    assert empty.multipliers.shape == (0, m.n_c) and empty.residual == 0.0


# ---------------------------------------------------------------- valid input: the same numbers
def _bypass(monkeypatch):
    """The checks replaced by the conversions the functions made before them."""
    def frames(x, name, model, who, n_frames=None):
        return np.atleast_2d(np.asarray(x, float))

    def times(t, who, n_frames=None, name="t"):
        return np.atleast_1d(np.asarray(t, float))

    def newton(model, t, q0, q_guess, tol, max_iter, who):
        return (times(t, who), None if q0 is None else np.asarray(q0, float),
                None if q_guess is None else np.asarray(q_guess, float), tol, max_iter)

    monkeypatch.setattr(inverse_mod, "_check_frames", frames)
    monkeypatch.setattr(inverse_mod, "_check_times", times)
    monkeypatch.setattr(inverse_mod, "_check_finite", lambda *a: None)
    monkeypatch.setattr(kinematics_mod, "_check_newton", newton)


def human_motion(n: int):
    """The 15-body, 17-DOF model driven by sinusoids (``benchmarks/bench_inverse_dynamics.py``)."""
    hm = build_human_model(segment_table(sex="female", age_group="adult", height=1.63,
                                         mass=54.0))
    t = np.linspace(0.0, 1.5, n)
    w = 2.0 * np.pi
    joints = ["neck", "lumbar", "shoulder_r", "elbow_r", "wrist_r", "shoulder_l", "elbow_l",
              "wrist_l", "hip_r", "knee_r", "ankle_r", "hip_l", "knee_l", "ankle_l"]
    angles = {j: (0.6 if j.startswith("knee") else 0.0) + 0.2 * np.sin(w * t + 0.3 * k)
              for k, j in enumerate(joints)}
    set_motion(hm, time=t, root_position=np.stack([1.2 * t, 0.95 + 0.02 * np.sin(2 * w * t)], 1),
               root_angle=-np.pi / 2 + 0.05 * np.sin(w * t), joint_angles=angles)
    return hm.model, t


@pytest.mark.parametrize("which", ["pendulum", "human"])
def test_valid_input_gives_the_same_numbers_as_without_the_checks(which, monkeypatch, capfd):
    m, t = (pendulum(), T) if which == "pendulum" else human_motion(40)
    kin = analyse_kinematics(m, t)
    idr = inverse_dynamics(m, kin.q, kin.qd, kin.qdd, t)
    idk = inverse_dynamics(m, kin.q, kin.qd, kin.qdd, t, kinematics=kin)
    with monkeypatch.context() as mp:
        _bypass(mp)
        kin0 = analyse_kinematics(m, t)
        idr0 = inverse_dynamics(m, kin0.q, kin0.qd, kin0.qdd, t)
        idk0 = inverse_dynamics(m, kin0.q, kin0.qd, kin0.qdd, t, kinematics=kin0)
    for a, b in ((kin.q, kin0.q), (kin.qd, kin0.qd), (kin.qdd, kin0.qdd),
                 (idr.multipliers, idr0.multipliers), (idk.multipliers, idk0.multipliers)):
        assert np.array_equal(a, b)
    assert (kin.max_position_residual, idr.residual) == (kin0.max_position_residual,
                                                         idr0.residual)
    assert capfd.readouterr().err == ""


def test_pendulum_closed_forms(kin):
    """θ = 0.5 sin(2π t) from the x axis; about the pin τ = J_O θ̈ + m g (L/2) cos θ with
    J_O = m L²/3 (the README's example)."""
    m = pendulum()
    w = 2 * np.pi * FREQUENCY
    theta, thdd = AMPLITUDE * np.sin(w * T), -AMPLITUDE * w * w * np.sin(w * T)
    np.testing.assert_allclose(m.body_angle(kin.q, "rod"), theta, atol=1e-12)
    res = inverse_dynamics(m, kin.q, kin.qd, kin.qdd, T)
    tau = (2.0 / 3.0) * thdd + 2.0 * 9.81 * 0.5 * np.cos(theta)
    np.testing.assert_allclose(res.driver_moments["swing"], tau, atol=1e-9)


# ---------------------------------------------------------------- simulate: the same checks
def test_simulate_checks_the_initial_state_and_times(capfd):
    m = Model("free pendulum")
    m.add_body("rod", mass=2.0, inertia=2.0 / 12, points={"pin": (-0.5, 0.0)},
               pose=(0.5, 0.0, 0.0))
    m.add_revolute("pin", body_i="rod", point_i="pin", ground=(0.0, 0.0))
    q0, qd0 = m.q_from_poses(), np.zeros(4)
    raises(ModelError, lambda: simulate(m, q0=with_nan(q0[None], 0, 0)[0], qd0=qd0,
                                        t_span=(0, 0.1)),
           "simulate: q0 is not finite at coordinate 0 (body 'rod' x) = nan")
    raises(ModelError, lambda: simulate(m, q0=q0, qd0=np.r_[0, 0, np.inf, 0], t_span=(0, 0.1)),
           "simulate: qd0 is not finite at coordinate 2 (body 'rod' u_x) = inf")
    raises(ModelError, lambda: simulate(m, q0=np.r_[1.0, 4.0], qd0=qd0, t_span=(0, 0.1)),
           "simulate: q0 must have shape (4,) (n_q of model 'free pendulum'), got shape (2,)")
    raises(ModelError, lambda: simulate(m, q0=q0, qd0=qd0, t_span=(0, np.nan)),
           "simulate: t_span must be two finite times (start, end), s; got (0, nan)")
    raises(ModelError, lambda: simulate(m, q0=q0, qd0=qd0, t_span=(0, 0.1),
                                        t_eval=np.array([0.0, np.nan, 0.1])),
           "simulate: t_eval is not finite at frame 1 (t_eval[1] = nan)")
    assert capfd.readouterr().err == ""


@pytest.mark.parametrize("method", ["baumgarte", "ali3p"])
def test_simulate_names_a_massless_body_the_constraints_leave_free(method, capfd):
    """The double pendulum of ``mechanisms`` with link 2 hinged at its own centre of mass
    (c2 = 0) and J2 = 0: turning link 2 about the elbow moves no mass and is resisted by no
    inertia, so θ̈2 is undetermined (the augmented matrix singular): the error names link 2
    and its inertia, before integrating. A free body (no joint) of zero mass under gravity:
    its translation; zero mass and inertia: the body::

        shoulder o--------o elbow = link 2's CoM (J2 = 0)       free: [ blob ] m = 0
    """
    dp = make_double_pendulum(c2=0.0, j2=0.0)
    raises(ModelError, lambda: simulate(dp, q0=dp.q_from_poses(), qd0=np.zeros(8),
                                        t_span=(0, 0.1), method=method),
           "simulate: body 'link2' of model 'double pendulum' has zero inertia (J = 0 kg·m²) "
           "and the constraints leave its rotation free at t = 0 s: its acceleration is "
           "undetermined (the augmented matrix is singular); give it J > 0 or constrain it")
    for mass, inertia, text in ((0.0, 0.1, "has zero mass (m = 0 kg) and the constraints "
                                           "leave its translation free"),
                                (0.0, 0.0, "has zero mass and inertia and the constraints "
                                           "leave it free")):
        free = Model("free")
        free.add_body("blob", mass=mass, inertia=inertia, pose=(0.3, 0.2, 0.4))
        raises(ModelError, lambda m=free: simulate(m, q0=m.q_from_poses(), qd0=np.zeros(4),
                                                   t_span=(0, 0.1), method=method),
               f"simulate: body 'blob' of model 'free' {text} at t = 0 s")
    assert capfd.readouterr().err == ""


def test_simulate_runs_a_point_mass_on_a_massless_rod():
    r"""J = 0 is no error where the constraints fix the body's rotation: a rod pinned at one end
    with its mass m = 2 kg at its centre 0.5 m away and J = 0 is a simple pendulum of length
    l = 0.5 m. Released from rest at θ0 = 0.05 rad from the vertical, a quarter period
    T/4 = (π/2) √(l/g) = 0.35463 s later it passes the vertical (the amplitude's lengthening of
    the period, θ0²/16 = 1.6e-4 relative, leaves θ ≈ θ0 · 2.5e-4 = 1.2e-5 rad)::

        pin o
             \  l = 0.5 m
              * m = 2 kg, J = 0
    """
    m = Model("point mass")
    th0 = 0.05
    phi = th0 - np.pi / 2  # the rod's axis from +x (pointing down, 0.05 rad to the right)
    m.add_body("rod", mass=2.0, inertia=0.0, points={"pin": (-0.5, 0.0)},
               pose=(0.5 * np.cos(phi), 0.5 * np.sin(phi), phi))
    m.add_revolute("pin", body_i="rod", point_i="pin", ground=(0.0, 0.0))
    quarter = 0.5 * np.pi * np.sqrt(0.5 / 9.81)
    res = simulate(m, q0=m.q_from_poses(), qd0=np.zeros(4), t_span=(0, quarter),
                   t_eval=np.array([0.0, quarter]))
    theta = m.body_angle(res.q, "rod") + np.pi / 2
    assert theta[0] == pytest.approx(th0, abs=1e-12)
    assert abs(theta[-1]) < 1e-4


def test_simulate_warns_when_it_projects_a_state_far_off_the_constraints():
    """The pinned rod (centre of mass at (0.5, 0), u = (1, 0)) given its centre in mm, a unit
    vector of length 30 or a pin moving at 1 m/s: the projection starts the run from the
    consistent state (0.5, 0, 1, 0) at rest, and now says so, naming the coordinate most moved;
    a state off by rounding (1e-9) is projected quietly."""
    import warnings

    m = Model("free pendulum")
    m.add_body("rod", mass=2.0, inertia=2.0 / 12, points={"pin": (-0.5, 0.0)},
               pose=(0.5, 0.0, 0.0))
    m.add_revolute("pin", body_i="rod", point_i="pin", ground=(0.0, 0.0))
    q0, qd0 = m.q_from_poses(), np.zeros(4)
    for q, qd, text in (
            (np.r_[500.0, 0, 1, 0], qd0, r"^simulate: q0 is not consistent with the constraints:"
                                         r" projected onto them, coordinate 0 \(body 'rod' x\) "
                                         r"moved from 500 to 0\.5 \(m; unit vectors\)"),
            (np.r_[0.5, 0, 30.0, 0], qd0, r"coordinate 2 \(body 'rod' u_x\) moved from 30 to 1 "),
            (q0, np.r_[1.0, 0, 0, 0], r"^simulate: qd0 is not consistent .* coordinate 0 "
                                      r"\(body 'rod' x\) moved from 1 to ")):
        with pytest.warns(UserWarning, match=text):
            res = simulate(m, q0=q, qd0=qd, t_span=(0.0, 0.01))
        np.testing.assert_allclose(res.q[0], [0.5, 0.0, 1.0, 0.0], atol=1e-12)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        simulate(m, q0=q0 + 1e-9, qd0=qd0 + 1e-9, t_span=(0.0, 0.01))


@pytest.mark.parametrize("method", ["baumgarte", "index1", "projection", "ali3p"])
def test_simulate_refuses_times_it_cannot_honour(method):
    """A repeated output time had made ali3p return a wrong trajectory silently (x of the upper
    link 1e-11 m at t = 1 s instead of -0.23, position drift 1.0); an empty or backward span,
    unsorted times and times outside the span had given raw or misleading errors, or been taken
    as they were. Every method now refuses them alike; a valid t_eval still gives every method
    the same state at t = 1 s (the free double pendulum, to the methods' accuracy)."""
    m = make_double_pendulum()  # (no drivers: free)
    q0, z = m.q_from_poses(), np.zeros(8)
    for kw, text in [
            (dict(t_span=(0, 1), t_eval=np.array([0.5, 0.5, 1.0])),
             "simulate: t_eval must increase strictly; t_eval[1] = 0.5 after 0.5"),
            (dict(t_span=(0, 1), t_eval=np.array([0.0, 0.6, 0.3])),
             "simulate: t_eval must increase strictly; t_eval[2] = 0.3 after 0.6"),
            (dict(t_span=(0.0, 0.0)), "simulate: t_span must have end > start, s; got (0.0, 0.0)"),
            (dict(t_span=(1.0, 0.0)), "simulate: t_span must have end > start, s; got (1.0, 0.0)"),
            (dict(t_span=(0, 1), t_eval=np.array([0.0, 0.6, 1.3])),
             "simulate: t_eval must lie within t_span (0.0, 1.0), s; got 0.0 to 1.3")]:
        raises(ModelError, lambda kw=kw: simulate(m, q0=q0, qd0=z, method=method, **kw), text)
    ok = simulate(m, q0=q0, qd0=z, t_span=(0, 1), t_eval=np.array([0.5, 1.0]), method=method)
    ref = simulate(m, q0=q0, qd0=z, t_span=(0, 1), t_eval=np.array([0.5, 1.0]),
                   method="projection")
    assert abs(ok.q[-1, 0] - ref.q[-1, 0]) < 1e-4 and abs(ref.q[-1, 0] + 0.23) < 1e-3


def test_one_time_for_every_frame_gives_each_frame_its_time(kin):
    """``t`` of shape (1,) stands for every frame (as ``Model.jacobian`` takes it): the result
    has one time per frame, so its table has a row per frame (its ``t`` had kept length 1 and
    ``to_dataframe`` failed), and the same multipliers as the times given frame by frame
    (every frame at the pose of t = 0.3 s, frame 30: the driver's target at that time)."""
    m = pendulum()
    q = np.tile(kin.q[30], (len(T), 1))
    one = inverse_dynamics(m, q, kin.qd, kin.qdd, np.array([0.3]))
    each = inverse_dynamics(m, q, kin.qd, kin.qdd, np.full(len(T), 0.3))
    assert one.t.tolist() == [0.3] * len(T)
    np.testing.assert_array_equal(one.multipliers, each.multipliers)
    assert one.to_dataframe().shape == each.to_dataframe().shape == (len(T), 4)


# ---------------------------------------------------------------- QA round 4: the model API
def test_model_inputs_are_checked_before_anything_is_added():
    """Values numpy would have cut, broadcast or coerced are refused, naming the body, joint or
    driver; a failed ``add_body`` leaves no body behind (the body had been added before its
    pose was read)."""
    m = Model("m")
    raises(ModelError, lambda: Model("g", gravity=(0.0, float("nan"))),
           "model 'g': gravity (gx, gy in m/s²) must be finite, got (0.0, nan)")
    raises(ModelError, lambda: Model("g", gravity=(0, -9.81, 0)),
           "model 'g': gravity (gx, gy in m/s²) must be 2 numbers, got (0, -9.81, 0)")
    raises(ModelError, lambda: m.add_body("a7", mass=1, inertia=1, pose=(0, 0)),
           "body 'a7': pose (x, y, angle) must be 3 numbers, got (0, 0)")
    assert m.bodies == [] and "a7" not in m._body_index
    raises(ModelError, lambda: m.add_body("a", mass=True, inertia=1),
           "body 'a': mass must be a number, got True")
    raises(ModelError, lambda: m.add_body("a", mass=1, inertia=1, points={"p": (1, 2, 3)}),
           "body 'a': point 'p' (xi, eta in m) must be 2 numbers, got (1, 2, 3)")
    m.add_body("a", mass=1, inertia=0.1, points={"p": (-0.5, 0.0)}, pose=(0.5, 0.0, 0.0))
    m.add_body("c", mass=1, inertia=0.1, points={"p": (0.0, 0.0)})
    raises(ModelError, lambda: m.add_point_on_line("line", body="a", point="p", origin=(0.5,)),
           "joint 'line': origin (x, y in m) must be 2 numbers, got (0.5,)")
    raises(ModelError, lambda: m.add_point_on_line("line", body="a", point="p",
                                                   direction=(0, 0)),
           "joint 'line': direction must not be zero")
    raises(ModelError, lambda: m.add_revolute("j", body_i="a", point_i="p", body_j="c",
                                              point_j="p", ground=(0, 0)),
           "joint 'j': give body_j (and point_j) or a ground point, not both")
    raises(ModelError, lambda: m.add_absolute_angle_driver("d", body="a", angle=[0.4, 0.5]),
           "driver 'd': needs a function of one value (an angle, rad); [0.4, 0.5] gives values "
           "of shape (2,)")
    raises(ModelError, lambda: m.add_point_driver("pd", body="a", point="p", trajectory=0.5),
           "driver 'pd': needs a function of values of shape (2,); 0.5 gives values of shape ()")
    raises(ModelError, lambda: m.add_absolute_angle_driver("d", body="a", angle="45deg"),
           "driver 'd': cannot read a function of time from '45deg'")
    assert [c.name for c in m.constraints if c.kind != "unit_vector"] == []  # (none added)
    m.add_absolute_angle_driver("d", body="a", angle=np.int64(1))  # (as a float is taken)


def test_simulate_stops_at_a_non_finite_force_and_checks_its_options(kin):
    """A ``loads`` function returning NaN: one line naming the time and the coordinate, for
    every method (solve_ivp had retried its step for ever; ali3p had returned NaN); bad
    options and wrong shapes of ``loads`` are one-line errors too."""
    free = Model("free pendulum")  # (the README's pendulum without its driver)
    free.add_body("rod", mass=2.0, inertia=2.0 / 12, points={"pin": (-0.5, 0.0)},
                  pose=(0.5, 0.0, 0.0))
    free.add_revolute("pin", body_i="rod", point_i="pin", ground=(0.0, 0.0))
    go = dict(q0=kin.q[0], qd0=np.zeros(4), t_span=(0.0, 0.2))

    def nan_at(t, q, qd):
        return np.full(4, np.nan) if t > 0.05 else np.zeros(4)

    for method in ("baumgarte", "index1", "projection", "ali3p"):
        msg = raises(ModelError, lambda method=method: simulate(free, loads=nan_at,
                                                                method=method, **go),
                     "simulate: loads(t, q, qd) at t = ",
                     " s is not finite at coordinate 0 (body 'rod' x) (nan)")
        assert float(msg.split("t = ")[1].split(" s")[0]) > 0.05
    for kw, text in [
        (dict(loads=lambda t, q, qd: None), "did not return (4,) generalized forces (it "
                                            "returned None)"),
        (dict(loads=lambda t, q, qd: np.zeros(3)), "returned shape (3,); expected (4,)"),
        (dict(integrator="rk45"), "unknown integrator 'rk45'; use one of RK45, RK23, DOP853"),
        (dict(alpha=np.nan), "simulate: alpha must be finite, got nan"),
        (dict(alpha="5"), "simulate: alpha must be a number, got '5'"),
        (dict(rtol=0.0), "simulate: rtol must be > 0, got 0.0"),
        (dict(dt=0.0, method="ali3p"), "simulate: dt must be > 0, got 0.0"),
        (dict(penalty=-1.0, method="ali3p"), "simulate: penalty must be > 0, got -1.0"),
    ]:
        raises(ModelError, lambda kw=kw: simulate(free, **go, **kw), text)


def test_loads_must_be_a_list_of_loads(kin):
    """One load not wrapped in a list, or a tuple in the list: a one-line error (they had been
    a TypeError, 'not iterable', and an AttributeError)."""
    from fccf.engine.loads import PointForce

    m = pendulum()
    load = PointForce(body="rod", point="pin", force=(1.0, 0.0))
    raises(ModelError, lambda: inverse_dynamics(m, kin.q, kin.qd, kin.qdd, T, loads=load),
           "loads must be a list of load objects", "(one load: give [load])")
    raises(ModelError, lambda: inverse_dynamics(m, kin.q, kin.qd, kin.qdd, T, loads=[(0, 1)]),
           "loads[0] is not a load object (fccf.engine.loads: PointForce, ...): got (0, 1)")
    with_one = inverse_dynamics(m, kin.q, kin.qd, kin.qdd, T, loads=[load])
    assert with_one.residual < 1e-9


def test_a_constant_angle_beyond_two_pi_warns_of_degrees():
    """Angles are radians: a constant 45 (or an offset of 90) is almost surely degrees — a
    warning naming the driver (it had been taken silently); 0.5 rad and a sine are quiet."""
    m = pendulum()
    m.add_body("b", mass=1.0, inertia=0.1, points={"p": (0.0, 0.0)})
    with pytest.warns(UserWarning, match=r"^driver 'd45': its constant angle is 45 rad, beyond "
                                         r"±2π: angles are in radians \(2578\.31°\); was 45° "
                                         r"meant\?$"):
        m.add_absolute_angle_driver("d45", body="b", angle=45.0)
    with pytest.warns(UserWarning, match="driver 'off': its constant angle is 90.5 rad"):
        m.add_relative_angle_driver("off", body_i="rod", body_j="b", angle=0.5, offset=90.0)
    import warnings

    with warnings.catch_warnings():
        warnings.simplefilter("error")
        m.add_absolute_angle_driver("ok", body="b", angle=0.5)


def test_angles_in_degrees_warn_in_sines_samples_and_replaced_drivers():
    """A sine of amplitude 30, a sine's offset of -90, samples held at 60 or swinging 0 -> 60
    -> 0, and a driver replaced by ``set_driver_function`` (the path of
    ``fccf.bodies.human.set_motion``: a knee flexion of 60 had been reported back as -2.83
    rad) warn of degrees, naming the driver; a crank turning one way through 20 rad, a sine of
    amplitude 0.5 and samples within ±2π are quiet. ``set_driver_function`` refuses a 2-vector
    on an angle driver and a scalar on a point driver, as the ``add_*`` methods do (both had
    been taken and failed in the next analysis with numpy's broadcast error)."""
    import warnings

    tt = np.linspace(0.0, 1.0, 11)
    m = pendulum()
    m.add_body("b", mass=1.0, inertia=0.1, points={"p": (0.0, 0.0)})
    cases = [({"sine": {"amplitude": 30.0, "frequency": 1.0}}, 0.0,
              r"^driver 'd': its sine's amplitude is 30 rad, beyond ±2π"),
             ({"sine": {"amplitude": 0.3, "frequency": 1.0}}, -90.0,
              r"^driver 'd': its sine's offset is -90 rad"),
             ((tt, np.full(11, 60.0)), 0.0, r"^driver 'd': its sampled angle at its largest is "
                                            r"60 rad"),
             ((tt, 60.0 * np.sin(np.pi * tt)), 0.0, r"its sampled angle at its largest is 60 rad")]
    for angle, offset, text in cases:
        with pytest.warns(UserWarning, match=text):
            m.add_absolute_angle_driver("d", body="b", angle=angle, offset=offset)
        m.remove_constraint("d")
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        m.add_absolute_angle_driver("crank", body="b", angle=(tt, 20.0 * tt))
        m.set_driver_function("swing", {"sine": {"amplitude": 0.5, "frequency": 1.0}})
        m.set_driver_function("crank", (tt, 6.0 * np.sin(np.pi * tt)))
    with pytest.warns(UserWarning, match=r"^driver 'swing': its constant angle is 45 rad"):
        m.set_driver_function("swing", 45.0)
    with pytest.raises(ModelError, match=r"^driver 'swing': needs a function of one value"):
        m.set_driver_function("swing", (0.1, 0.2))
    m.add_point_driver("pd", body="b", point="p", trajectory=(0.0, 0.0))
    with pytest.raises(ModelError, match=r"^driver 'pd': needs a function of "):
        m.set_driver_function("pd", 0.3)
    leg = build_human_model(segment_table(sex="male", age_group="adult", height=1.8, mass=75.0),
                            segments=("pelvis", "thigh_r", "leg_r", "foot_r"))
    with pytest.warns(UserWarning, match=r"driver 'knee_r': its sampled angle at its largest is "
                                         r"-60 rad"):
        set_motion(leg, time=tt, joint_angles={"knee_r": np.full(11, 60.0)})


def test_a_pose_angle_beyond_two_pi_warns_of_degrees():
    m = Model("m")
    with pytest.warns(UserWarning, match=r"^body 'a': its pose angle is -34\.4 rad, beyond ±2π: "
                                         r"angles are in radians; was -34\.4° meant\?$"):
        m.add_body("a", mass=1.0, inertia=0.1, pose=(0.0, 0.0, -34.4))


def test_a_one_element_mass_is_a_number_and_a_vanishing_line_direction_is_refused():
    """``mass=np.array([2.0])`` (a value read from a table) is the number 2 (it had raised
    numpy's TypeError); a line direction of (1e-200, 0) is refused as zero (it had been taken,
    with numpy's divide warnings, and its normal stored as [nan, inf])."""
    m = Model("m")
    body = m.add_body("a", mass=np.array([2.0]), inertia=np.array([0.1]), points={"c": (0, 0)})
    assert (body.mass, body.inertia) == (2.0, 0.1) and type(body.mass) is float
    with pytest.raises(ModelError, match=r"^joint 'g': direction must not be zero "
                                         r"\(got \(1e-200, 0\.0\)\)$"):
        m.add_point_on_line("g", body="a", point="c", direction=(1e-200, 0.0))
