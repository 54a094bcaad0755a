"""The grouped constraint assembly of :class:`fccf.engine.model.Model` against the per-constraint
methods.

``Model.phi``, ``jacobian``, ``phi_t`` and ``gamma`` evaluate all constraints of one class
together; the reference here is what each constraint's own method returns, concatenated in
equation order (the pattern built from its own ``jacobian_blocks``), as the model used to do.
"""

from dataclasses import dataclass

import numpy as np
import pytest
import scipy.sparse as sp

from fccf.bodies.anthropometry import segment_table
from fccf.bodies.human import build_human_model, set_motion
from fccf.engine.constraints import Constraint, Revolute, _point
from fccf.engine.functions import Analytic, Constant, Polynomial, Sinusoid
from fccf.engine.kinematics import analyse_kinematics, solve_positions
from fccf.engine.model import Jacobian, Model
from fccf.exceptions import ModelError

TOL = 1e-14


# ---------------------------------------------------------------------------- the reference
def ref_pattern(model: Model, t0: float = 0.0) -> tuple[np.ndarray, np.ndarray]:
    rows, cols, k = [], [], 0
    q0 = np.zeros((1, model.n_q))
    q0[:, 2::4] = 1.0
    for c in model.constraints:
        for b, blk in c.jacobian_blocks(q0, np.full(1, t0)):
            ne = blk.shape[1]
            rr, cc = np.meshgrid(np.arange(ne), np.arange(4), indexing="ij")
            rows.append((k + rr).ravel())
            cols.append((4 * b + cc).ravel())
        k += c.n_eq
    return np.concatenate(rows), np.concatenate(cols)


def ref_phi(model, q, t):
    return np.concatenate([c.phi(q, t) for c in model.constraints], axis=1)


def ref_jacobian_values(model, q, t):
    n = q.shape[0]
    return np.concatenate(
        [blk.reshape(n, -1) for c in model.constraints for _, blk in c.jacobian_blocks(q, t)],
        axis=1,
    )


def ref_phi_t(model, q, t):
    return np.concatenate([c.phi_t(q, t) for c in model.constraints], axis=1)


def ref_gamma(model, q, qd, t):
    return np.concatenate([c.gamma(q, qd, t) for c in model.constraints], axis=1)


def assert_matches_reference(model: Model, q: np.ndarray, qd: np.ndarray, t: np.ndarray) -> None:
    rows, cols = ref_pattern(model, t[0])
    jac = model.jacobian(q, t)
    np.testing.assert_array_equal(jac.rows, rows)
    np.testing.assert_array_equal(jac.cols, cols)
    assert jac.shape == (model.n_c, model.n_q)
    for got, want in (
        (model.phi(q, t), ref_phi(model, q, t)),
        (jac.values, ref_jacobian_values(model, q, t)),
        (model.phi_t(q, t), ref_phi_t(model, q, t)),
        (model.gamma(q, qd, t), ref_gamma(model, q, qd, t)),
    ):
        assert got.shape == want.shape
        np.testing.assert_allclose(got, want, rtol=0, atol=TOL)


def assert_jacobian_is_derivative(model: Model, q: np.ndarray, t: np.ndarray) -> None:
    """Φ_q equals central differences of Φ, frame by frame (1e-6)."""
    h = 1e-6
    dense = model.jacobian(q, t).dense()
    for k in range(q.shape[0]):
        fd = np.empty((model.n_c, model.n_q))
        for j in range(model.n_q):
            e = np.zeros(model.n_q)
            e[j] = h
            fd[:, j] = (model.phi(q[k] + e, t[k]) - model.phi(q[k] - e, t[k]))[0] / (2 * h)
        np.testing.assert_allclose(dense[k], fd, rtol=0, atol=1e-6)


def random_states(model: Model, rng, n: int, t_span: tuple[float, float]):
    """Configurations around the reference pose (unit vectors perturbed, not renormalised),
    velocities and times."""
    q = model.q_from_poses() + 0.3 * rng.standard_normal((n, model.n_q))
    qd = rng.standard_normal((n, model.n_q))
    t = rng.uniform(*t_span, size=n)
    return q, qd, t


# ---------------------------------------------------------------------------- the models
def human_model(n_frames: int = 60):
    """The 15-body, 17-DOF model driven by sinusoids through sampled trajectories."""
    hm = build_human_model(segment_table(sex="female", age_group="adult", height=1.63, mass=54))
    t = np.linspace(0.0, 1.5, n_frames)
    w = 2.0 * np.pi
    angles = {
        name: (0.6 if name.startswith("knee") else 0.0) + amp * np.sin(w * t + 0.3 * k)
        for k, (name, amp) in enumerate(
            {"neck": 0.05, "lumbar": 0.08, "shoulder_r": 0.3, "elbow_r": 0.3, "wrist_r": 0.1,
             "shoulder_l": -0.3, "elbow_l": 0.3, "wrist_l": 0.1, "hip_r": 0.4, "knee_r": 0.5,
             "ankle_r": 0.2, "hip_l": -0.4, "knee_l": 0.5, "ankle_l": 0.2}.items()
        )
    }
    root = np.stack([1.2 * t, 0.95 + 0.02 * np.sin(2 * w * t)], axis=1)
    set_motion(hm, time=t, root_position=root, root_angle=-np.pi / 2 + 0.05 * np.sin(w * t),
               joint_angles=angles)
    return hm.model, t


def slider_crank() -> Model:
    """Crank pinned to ground, rod, slider on a point-on-line guide with a fixed direction."""
    r, length = 0.1, 0.35
    mod = Model("slider-crank")
    mod.add_body("crank", mass=1.0, inertia=1e-3, points={"O": (-r / 2, 0), "A": (r / 2, 0)},
                 pose=(r / 2 * np.cos(0.5), r / 2 * np.sin(0.5), 0.5))
    mod.add_body("rod", mass=2.0, inertia=2e-2,
                 points={"A": (-length / 2, 0.01), "B": (length / 2, -0.02)},
                 pose=(0.2, 0.02, -0.1))
    mod.add_body("slider", mass=0.5, inertia=1e-4, points={"B": (0.01, 0.0)}, pose=(0.43, 0, 0))
    mod.add_revolute("O", body_i="crank", point_i="O", ground=(0.02, -0.01))
    mod.add_revolute("A", body_i="crank", point_i="A", body_j="rod", point_j="A")
    mod.add_revolute("B", body_i="rod", point_i="B", body_j="slider", point_j="B")
    mod.add_point_on_line("guide", body="slider", point="B", origin=(0, 0.01), direction=(1, 0.1))
    mod.add_fixed_direction("slider_angle", body="slider", angle=0.05)
    mod.add_absolute_angle_driver("crank_angle", body="crank", angle=Polynomial((0.5, 6.0, 3.0)),
                                  offset=0.1)
    return mod


def point_driven() -> Model:
    """Three bodies: point drivers (sampled, analytic), a fixed point, relative angle drivers
    with sinusoidal, analytic and sampled functions, and revolutes."""
    mod = Model("point drivers")
    mod.add_body("a", mass=1.0, inertia=0.1, points={"p": (-0.2, 0.03), "d": (0.2, 0.0)},
                 pose=(0.0, 0.0, 0.1))
    mod.add_body("b", mass=1.0, inertia=0.1, points={"p": (-0.15, 0.0), "d": (0.15, -0.01)},
                 pose=(0.35, 0.0, 0.0))
    mod.add_body("c", mass=1.0, inertia=0.1, points={"p": (-0.1, 0.0)}, pose=(0.6, 0.0, 0.2))
    mod.add_body("d", mass=1.0, inertia=0.1, points={"p": (0.0, 0.05)}, pose=(1.0, 1.0, 0.0))
    ts = np.linspace(0.0, 2.0, 41)
    mod.add_point_driver("a_path", body="a", point="p",
                         trajectory=(ts, np.stack([0.1 * ts, 0.05 * np.sin(ts)], axis=1)))
    mod.add_absolute_angle_driver("a_angle", body="a", angle=Sinusoid(0.2, 0.5, 0.1, 0.1))
    mod.add_revolute("ab", body_i="a", point_i="d", body_j="b", point_j="p")
    mod.add_relative_angle_driver("ab_angle", body_i="a", body_j="b",
                                  angle=(ts, 0.3 * np.cos(ts)), offset=-0.05)
    mod.add_revolute("bc", body_i="b", point_i="d", body_j="c", point_j="p")
    mod.add_relative_angle_driver(
        "bc_angle", body_i="c", body_j="b",
        angle=Analytic(lambda t: 0.2 * t**2, lambda t: 0.4 * t, lambda t: 0.4 + 0 * t),
    )
    mod.add_fixed_point("d_fixed", body="d", point="p", position=(1.0, 1.0))
    mod.add_point_driver(
        "d_path", body="d", point=(0.1, 0.0),
        trajectory=Analytic(lambda t: np.stack([1.1 + 0 * t, 1.0 + 0.1 * t], axis=1),
                            lambda t: np.stack([0 * t, 0.1 + 0 * t], axis=1),
                            lambda t: np.zeros((len(t), 2))),
    )
    mod.add_relative_angle_driver("bd_angle", body_i="b", body_j="d", angle=(ts, 0.1 * ts))
    # two sampled point trajectories on the same sample times (splined as one)
    mod.add_body("e", mass=1.0, inertia=0.1, points={"p": (0.1, 0.02)}, pose=(2.0, 0.0, 0.3))
    mod.add_point_driver("e_path", body="e", point="p",
                         trajectory=(ts, np.stack([2.0 + 0.1 * ts, 0.2 * ts**2], axis=1)))
    mod.add_point_driver("e_path2", body="e", point=(-0.1, 0.0),
                         trajectory=(ts, np.stack([1.8 + 0.1 * np.cos(ts), 0.1 * ts], axis=1)))
    return mod


@dataclass
class Distance(Constraint):
    """|r_Pi − r_Pj|² − L(t)² = 0: a class the grouped assembly does not know."""

    body_i: int = 0
    local_i: tuple[float, float] = (0.0, 0.0)
    body_j: int = 1
    local_j: tuple[float, float] = (0.0, 0.0)

    def __post_init__(self) -> None:
        self.kind = "distance"
        self.n_eq = 1
        self.rheonomic = True

    @property
    def bodies(self):
        return (self.body_i, self.body_j)

    def phi(self, q, t):
        d = _point(q, self.body_i, self.local_i) - _point(q, self.body_j, self.local_j)
        return (np.sum(d * d, axis=-1) - (1.0 + 0.1 * t) ** 2)[:, None]

    def jacobian_blocks(self, q, t):
        d = _point(q, self.body_i, self.local_i) - _point(q, self.body_j, self.local_j)
        out = []
        for b, loc, sign in ((self.body_i, self.local_i, 2.0), (self.body_j, self.local_j, -2.0)):
            cp = np.array([[1.0, 0.0, loc[0], -loc[1]], [0.0, 1.0, loc[1], loc[0]]])
            out.append((b, (sign * d @ cp)[:, None, :]))
        return out

    def phi_t(self, q, t):
        return (-0.2 * (1.0 + 0.1 * t))[:, None]

    def gamma(self, q, qd, t):
        dd = _point(qd, self.body_i, self.local_i) - _point(qd, self.body_j, self.local_j)
        return (-2.0 * np.sum(dd * dd, axis=-1) + 0.02)[:, None]


class ShiftedRevolute(Revolute):
    """A subclass: goes through its own (inherited) methods, not the grouped revolutes."""


def with_foreign_constraints() -> Model:
    mod = point_driven()
    mod.remove_constraint("bd_angle")
    mod._joints.append(Distance("cd", body_i=2, local_i=(0.1, 0.0), body_j=3, local_j=(0.0, 0.0)))
    mod._joints.append(ShiftedRevolute("bd", body_i=1, local_i=(0.0, 0.02), body_j=3,
                                       local_j=(0.05, 0.0)))
    mod._pattern = None
    return mod


def osim_model() -> Model:
    """OpenSim's gait10dof18musc imported (fccf.bodies.osim): two coupled knees (CoupledJoint), a
    point
    driver on the pelvis, angle drivers; coordinates moving as sinusoids."""
    from pathlib import Path

    from fccf.bodies.osim import build_fccf_model, read_osim

    data = Path(__file__).resolve().parents[1] / "src" / "fccf" / "data"
    fm = build_fccf_model(read_osim(data / "opensim_gait10dof18musc" / "gait10dof18musc.osim"))
    motion = {}
    for k, c in enumerate(fm.coordinate_names):
        a, w, p = 0.3 + 0.02 * k, 1.0 + 0.3 * k, 0.2 * k
        motion[c] = (lambda t, a=a, w=w, p=p: a * np.sin(w * t + p),
                     lambda t, a=a, w=w, p=p: a * w * np.cos(w * t + p),
                     lambda t, a=a, w=w, p=p: -a * w * w * np.sin(w * t + p))
    fm.set_motion(motion)
    return fm.model


MODELS = {
    "human": lambda: human_model()[0],
    "osim": osim_model,
    "slider_crank": slider_crank,
    "point_drivers": point_driven,
    "foreign": with_foreign_constraints,
}
SPANS = {"human": (0.0, 1.5), "osim": (0.0, 2.0), "slider_crank": (-1.0, 2.0),
         "point_drivers": (0.0, 2.0), "foreign": (0.0, 2.0)}


# ---------------------------------------------------------------------------- the tests
@pytest.mark.parametrize("name", list(MODELS))
@pytest.mark.parametrize("seed", [0, 1, 2])
def test_grouped_assembly_equals_per_constraint_methods(name, seed):
    model = MODELS[name]()
    rng = np.random.default_rng(seed)
    for n in (1, 2, 23):
        q, qd, t = random_states(model, rng, n, SPANS[name])
        assert_matches_reference(model, q, qd, t)


@pytest.mark.parametrize("name", list(MODELS))
def test_jacobian_is_the_derivative_of_phi(name):
    model = MODELS[name]()
    q, _, t = random_states(model, np.random.default_rng(7), 3, SPANS[name])
    assert_jacobian_is_derivative(model, q, t)


def test_one_time_for_many_frames_and_no_time():
    model = point_driven()
    q, qd, _ = random_states(model, np.random.default_rng(3), 5, (0, 2))
    t = np.full(5, 0.7)
    np.testing.assert_allclose(model.phi(q, 0.7), ref_phi(model, q, t), rtol=0, atol=TOL)
    np.testing.assert_allclose(model.gamma(q, qd, 0.7), ref_gamma(model, q, qd, t), atol=TOL)
    np.testing.assert_allclose(model.phi(q), ref_phi(model, q, np.zeros(5)), rtol=0, atol=TOL)
    np.testing.assert_allclose(model.phi(q[0]), ref_phi(model, q[:1], np.zeros(1)), atol=TOL)
    with pytest.raises(ModelError, match="coordinates"):
        model.phi(q[:, :-1], t)


def test_sampled_trajectories_spline_as_one():
    """The human model's angle trajectories share their sample times: the grouped spline gives
    each one's own values and derivatives."""
    model, t = human_model(37)
    asm = model._assembly()
    tq = np.linspace(-0.01, 1.51, 17)
    tt = asm.times(tq)
    for order in range(3):
        got = tt.angle(order)
        for k, c in enumerate(asm.ang_cons):
            f = (c.target, c.angle.first, c.angle.second)[order]
            np.testing.assert_allclose(got[:, k], f(tq), rtol=0, atol=TOL)
    assert len(asm._aplan.groups) == 1 and len(asm._aplan.groups[0][0]) == len(asm.ang_cons)


def test_sampled_point_trajectories_spline_as_one():
    model = point_driven()
    asm = model._assembly()
    tq = np.linspace(0.0, 2.0, 9)
    tt = asm.times(tq)
    for order in range(3):
        got = tt.point(order)
        for k, c in enumerate(asm.pt_cons):
            np.testing.assert_allclose(got[:, k], c._traj(tq, order), rtol=0, atol=TOL)
    assert [len(g[0]) for g in asm._pplan.groups] == [3]  # a_path, e_path, e_path2


def test_batch_columns_evaluate_once_per_order():
    """Angle drivers whose functions are columns of one batch (BatchColumn): the assembly calls
    the batch once per order and set of times, and Φ, Φ_q, Φ_t and γ are those of the same
    functions given one by one (Analytic), and of the per-constraint methods."""
    from fccf.engine.functions import BatchColumn

    w = np.array([1.0, 2.0, -0.5])
    calls = []

    def batch(t, order):  # θ_k = 0.2 k + 0.3 sin(w_k t) and its derivatives
        calls.append(order)
        s, c = np.sin(np.outer(t, w)), np.cos(np.outer(t, w))
        return (0.2 * np.arange(3) + 0.3 * s, 0.3 * w * c, -0.3 * w**2 * s)[order]

    def model(columns: bool) -> Model:
        mod = Model("batch")
        for k in range(3):
            mod.add_body(f"b{k}", mass=1.0, inertia=0.1, points={"p": (-0.2, 0.0)},
                         pose=(0.2 + 0.4 * k, 0.0, 0.0))
            mod.add_revolute(f"j{k}", body_i=f"b{k}", point_i="p",
                             **({"ground": (0.0, 0.0)} if k == 0 else
                                {"body_j": f"b{k - 1}", "point_j": (0.2, 0.0)}))
            f = BatchColumn(batch, k) if columns else Analytic(
                *(lambda t, k=k, o=o: batch(t, o)[:, k] for o in range(3)))
            mod.add_absolute_angle_driver(f"d{k}", body=f"b{k}", angle=f)
        return mod

    with_batch, one_by_one = model(True), model(False)
    q, qd, t = random_states(with_batch, np.random.default_rng(3), 6, (0.0, 1.0))
    asm = with_batch._assembly()
    calls.clear()
    tt = asm.times(t)
    got = [asm.phi(q, tt), asm.jacobian_values(q, tt), asm.phi_t(q, tt), asm.gamma(q, qd, tt)]
    assert sorted(calls) == [0, 1, 2]
    want = [one_by_one.phi(q, t), one_by_one.jacobian(q, t).values, one_by_one.phi_t(q, t),
            one_by_one.gamma(q, qd, t)]
    for a, b in zip(got, want, strict=True):
        np.testing.assert_array_equal(a, b)
    assert_matches_reference(with_batch, q, qd, t)


def test_pattern_does_not_evaluate_the_drivers():
    """Sampled driver functions that do not cover t = 0 (the pattern used to be built from
    Φ_q at t = 0)."""
    mod = Model("late")
    mod.add_body("a", mass=1.0, inertia=1.0, points={"p": (-0.5, 0.0)}, pose=(5.5, 0.0, 0.0))
    mod.add_revolute("pin", body_i="a", point_i="p", ground=(5.0, 0.0))
    ts = np.linspace(5.0, 6.0, 11)
    mod.add_absolute_angle_driver("drive", body="a", angle=(ts, 0.1 * (ts - 5.0)))
    kin = analyse_kinematics(mod, ts)
    np.testing.assert_allclose(mod.body_angle(kin.q, "a"), 0.1 * (ts - 5.0), atol=1e-12)
    q, qd, t = random_states(mod, np.random.default_rng(5), 4, (5.0, 6.0))
    assert_matches_reference(mod, q, qd, t)


def test_out_of_span_times_raise_the_trajectorys_error():
    model, _ = human_model(20)
    q = np.tile(model.q_from_poses(), (2, 1))
    for f in (model.phi, model.jacobian, model.phi_t):
        # (the trajectory named: the first driver asked is the root's)
        with pytest.raises(ModelError, match=r"^set_motion: root_position: samples on \[0, 1\.5\]"
                                             r" s \(extended by one step each side\) were asked "
                                             r"for t in \[0\.5, 3\] s$") as got:
            f(q, np.array([0.5, 3.0]))
        with pytest.raises(ModelError) as want:
            ref_phi_t(model, q, np.array([0.5, 3.0]))
        assert str(got.value) == str(want.value)


def test_caches_follow_model_changes():
    model = point_driven()
    rng = np.random.default_rng(11)
    q, qd, t = random_states(model, rng, 4, (0, 2))
    assert_matches_reference(model, q, qd, t)
    # a driver function replaced through the model ...
    model.set_driver_function("ab_angle", Polynomial((0.1, 0.2, 0.3)))
    model.set_driver_function("a_path", (0.4, 0.5))
    assert_matches_reference(model, q, qd, t)
    # ... or directly on the constraint
    model.constraint("a_angle").angle = Constant(0.3)
    model.constraint("bc_angle").offset = 0.2
    assert_matches_reference(model, q, qd, t)
    # constraints removed and added
    model.remove_constraint("bc_angle")
    assert_matches_reference(model, q, qd, t)
    model.add_relative_angle_driver("ca_angle", body_i="c", body_j="a", angle=0.4)
    model.add_revolute("d_pin", body_i="d", point_i=(0.0, 0.0), ground=(1.0, 1.0))
    assert_matches_reference(model, q, qd, t)
    # a body added: q gains columns
    model.add_body("f", mass=1.0, inertia=0.1, pose=(0.0, 0.0, 0.0))
    model.add_revolute("cf", body_i="c", point_i=(0.0, 0.0), body_j="f", point_j=(0.1, 0.0))
    q2, qd2, _ = random_states(model, rng, 4, (0, 2))
    assert_matches_reference(model, q2, qd2, t)
    with pytest.raises(ModelError, match="coordinates"):
        model.phi(q, t)


@pytest.mark.parametrize("transpose", [False, True])
def test_block_diagonal_is_the_coo_assembly(transpose):
    """The CSC arrays built directly are those of scipy's COO -> CSC conversion (so the sparse
    LU is unchanged); a pattern with repeated entries still sums them."""
    model = with_foreign_constraints()
    q, _, t = random_states(model, np.random.default_rng(2), 6, (0, 2))
    jacs = [model.jacobian(q, t)]
    j = jacs[0]
    jacs.append(Jacobian(np.append(j.rows, j.rows[:3]), np.append(j.cols, j.cols[:3]),
                         np.hstack([j.values, j.values[:, :3]]), j.shape))
    for jac in jacs:
        n, (nr, nc) = jac.n_frames, jac.shape
        k = np.repeat(np.arange(n), len(jac.rows))
        r, c = np.tile(jac.rows, n) + k * nr, np.tile(jac.cols, n) + k * nc
        if transpose:
            want = sp.csc_matrix((jac.values.ravel(), (c, r)), shape=(n * nc, n * nr))
        else:
            want = sp.csc_matrix((jac.values.ravel(), (r, c)), shape=(n * nr, n * nc))
        got = jac.block_diagonal(transpose=transpose)
        assert got.shape == want.shape
        np.testing.assert_array_equal(got.indptr, want.indptr)
        np.testing.assert_array_equal(got.indices, want.indices)
        np.testing.assert_array_equal(got.data, want.data)


def test_multiplier_layout_is_unchanged():
    model = slider_crank()
    slices = model.multiplier_slices()
    k = 0
    for c in model.constraints:
        assert slices[c.name] == slice(k, k + c.n_eq)
        for r in range(c.n_eq):
            assert model.equation_owner(k + r) == (c, r)
        k += c.n_eq
    assert k == model.n_c


def test_kinematics_of_the_human_model():
    """Positions solve Φ = 0 frame by frame; velocities and accelerations satisfy their
    equations, with the reference Φ_t and γ."""
    model, t = human_model(41)
    kin = analyse_kinematics(model, t)
    assert kin.max_position_residual < 1e-11
    assert np.max(np.abs(ref_phi(model, kin.q, t))) < 1e-11
    jac = model.jacobian(kin.q, t)
    np.testing.assert_allclose(jac.matvec(kin.qd), -ref_phi_t(model, kin.q, t), atol=1e-9)
    np.testing.assert_allclose(jac.matvec(kin.qdd), ref_gamma(model, kin.q, kin.qd, t), atol=1e-7)
    # frame by frame from the previous solution: the same branch and the same positions
    q_seq, _ = solve_positions(model, t[:5], q_guess=kin.q[:5] + 1e-3)
    np.testing.assert_allclose(q_seq, kin.q[:5], atol=1e-10)
