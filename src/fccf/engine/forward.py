"""Forward dynamics in fully Cartesian coordinates.

The index-1 form of the equations of motion,

    [ M    Φ_qᵀ ] [ q̈ ]   [ g                        ]
    [ Φ_q  0    ] [ λ  ] = [ γ − 2α Φ̇ − β² Φ  ],

is solved at every evaluation (Baumgarte stabilisation with parameters α, β; α = β = 0 gives the
plain index-1 form) and integrated with :func:`scipy.integrate.solve_ivp`. With
``method="projection"`` the integration restarts at each output time after projecting q onto
Φ = 0 (Gauss–Newton, minimum-norm correction) and q̇ onto Φ_q q̇ = −Φ_t.

``method="ali3p"`` uses instead the index-3 augmented Lagrangian formulation with velocity and
acceleration projections (Bayo & Ledesma 1996) and the implicit trapezoidal rule with a fixed
step: its leading matrix ``M + (Δt²/4) α Φ_qᵀ Φ_q`` stays positive definite at singular positions
and with redundant constraints, where the index-1 matrix above is singular.

Shapes: state ``y = [q, q̇]``, results ``t: (n_frames,)``, ``q, qd, qdd: (n_frames, n_q)``,
``lam: (n_frames, n_c)``. Units SI. Loads may depend on time and configuration (callables
``loads(t, q, qd) -> (n_q,)`` generalized forces) in addition to the model's gravity.
"""

from __future__ import annotations

import warnings
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from scipy.integrate import solve_ivp

from fccf.engine.body import as_numbers
from fccf.engine.kinematics import _as_float, _check_finite_state, _check_times, _coordinate
from fccf.engine.loads import gravity_forces
from fccf.engine.model import Model
from fccf.exceptions import FccfError, ModelError

__all__ = ["ForwardDynamicsResult", "simulate", "project_state", "mechanical_energy"]


@dataclass
class ForwardDynamicsResult:
    """Trajectory and diagnostics of a forward-dynamics run."""

    t: np.ndarray
    q: np.ndarray
    qd: np.ndarray
    qdd: np.ndarray
    lam: np.ndarray
    position_drift: np.ndarray
    velocity_drift: np.ndarray
    energy: np.ndarray
    method: str
    n_rhs_evaluations: int

    @property
    def max_position_drift(self) -> float:
        """max |Φ| over the run."""
        return float(np.max(self.position_drift))

    @property
    def energy_drift(self) -> float:
        """max |E(t) − E(0)| (J): meaningful when only conservative loads act."""
        return float(np.max(np.abs(self.energy - self.energy[0])))


def mechanical_energy(model: Model, q: np.ndarray, qd: np.ndarray) -> np.ndarray:
    """Kinetic + gravitational potential energy (J), ``(n_frames,)``: ½ q̇ᵀMq̇ − Σ m g·r.

    Args:
        model: the model (masses, inertias and gravity).
        q: coordinates ``(n_frames, n_q)`` or ``(n_q,)`` (m; unit vectors).
        qd: velocities, the shape of ``q`` (m/s; 1/s).
    """
    q, qd = np.atleast_2d(q), np.atleast_2d(qd)
    m = model.mass_diagonal()
    ke = 0.5 * np.sum(m[None, :] * qd * qd, axis=1)
    g = np.asarray(model.gravity)
    pe = np.zeros(q.shape[0])
    for i, b in enumerate(model.bodies):
        pe -= b.mass * (q[:, 4 * i : 4 * i + 2] @ g)
    return ke + pe


def _accelerations(
    model: Model, t: float, q: np.ndarray, qd: np.ndarray, g: np.ndarray, alpha: float, beta: float
) -> tuple[np.ndarray, np.ndarray]:
    tt = np.array([t])
    jac = model.jacobian(q[None, :], tt).frame(0).toarray()
    gam = model.gamma(q[None, :], qd[None, :], tt)[0]
    if alpha or beta:
        phi = model.phi(q[None, :], tt)[0]
        phid = jac @ qd + model.phi_t(q[None, :], tt)[0]
        gam = gam - 2.0 * alpha * phid - beta * beta * phi
    n, nc = model.n_q, jac.shape[0]
    a = np.zeros((n + nc, n + nc))
    a[:n, :n] = np.diag(model.mass_diagonal())
    a[:n, n:] = jac.T
    a[n:, :n] = jac
    try:
        sol = np.linalg.solve(a, np.concatenate([g, gam]))
    except np.linalg.LinAlgError:
        j = _massless_motion(model, jac)
        if j is not None:
            raise ModelError(_massless_message(model, j, t)) from None
        raise FccfError(
            f"model {model.name!r}: the augmented matrix is singular at t = {t:g} s "
            "(redundant constraints or a singular position)"
        ) from None
    return sol[:n], sol[n:]


def _massless_motion(model: Model, jac: np.ndarray) -> int | None:
    """The coordinate (index in q) of a motion that the constraints allow (Φ_q v = 0) and no
    mass resists (M v = 0: only coordinates of zero mass or inertia), the largest entry of such
    a v, or None: then the augmented matrix ``[[M, Φ_qᵀ], [Φ_q, 0]]`` (``jac``: Φ_q dense,
    ``(n_c, n_q)``) is singular only by redundant constraints."""
    free = np.flatnonzero(model.mass_diagonal() == 0.0)
    if free.size == 0:
        return None
    sub = jac[:, free]
    _, s, vt = np.linalg.svd(sub)
    tol = max(sub.shape) * np.finfo(float).eps * (s[0] if s.size and s[0] > 0 else 1.0)
    rank = int(np.count_nonzero(s > tol))
    if rank == free.size:
        return None
    return int(free[np.argmax(np.abs(vt[rank:]).max(axis=0))])


def _massless_message(model: Model, j: int, t: float) -> str:
    """The one-line error of :func:`simulate` for the coordinate ``j`` of
    :func:`_massless_motion`: the body, what it lacks, what is left free."""
    body = model.bodies[j // 4]
    if body.mass == 0.0 and body.inertia == 0.0:
        lack, free, give = "zero mass and inertia", "it", "m > 0 and J > 0"
    elif j % 4 >= 2:
        lack, free, give = "zero inertia (J = 0 kg·m²)", "its rotation", "J > 0"
    else:
        lack, free, give = "zero mass (m = 0 kg)", "its translation", "m > 0"
    return (f"simulate: body {body.name!r} of model {model.name!r} has {lack} and the "
            f"constraints leave {free} free at t = {t:g} s: its acceleration is undetermined "
            f"(the augmented matrix is singular); give it {give} or constrain it")


def project_state(
    model: Model, t: float, q: np.ndarray, qd: np.ndarray, *, tol: float = 1e-12, max_iter: int = 20
) -> tuple[np.ndarray, np.ndarray]:
    """Project ``q`` onto Φ(q, t) = 0 and ``qd`` onto Φ_q q̇ = −Φ_t (minimum-norm corrections).

    Args:
        model: the model.
        t: time, s.
        q: coordinates ``(n_q,)`` (m; unit vectors).
        qd: velocities ``(n_q,)`` (m/s; 1/s).
        tol: stop the Gauss–Newton position iterations when max |Φ| < ``tol``.
        max_iter: at most this many position iterations (no error when reached).

    Returns:
        The projected ``(q, qd)``, ``(n_q,)`` each.
    """
    tt = np.array([t])
    q = q.copy()
    for _ in range(max_iter):
        phi = model.phi(q[None, :], tt)[0]
        if np.max(np.abs(phi)) < tol:
            break
        jac = model.jacobian(q[None, :], tt).frame(0).toarray()
        q -= np.linalg.lstsq(jac, phi, rcond=None)[0]
    jac = model.jacobian(q[None, :], tt).frame(0).toarray()
    res = jac @ qd + model.phi_t(q[None, :], tt)[0]
    qd = qd - np.linalg.lstsq(jac, res, rcond=None)[0]
    return q, qd


#: a correction of the initial state this large (m, or of a unit vector; per s for velocities,
#: relative to the largest velocity when above 1) is not rounding: it is warned about
PROJECTION_WARN = 1e-3


def _warn_if_projected(model: Model, given: np.ndarray, used: np.ndarray, name: str,
                       units: str) -> None:
    """A warning naming the coordinate most moved when :func:`simulate`'s projection of the
    initial state changes it beyond :data:`PROJECTION_WARN` (a centre of mass in mm, a unit
    vector of length 30, a pin given a velocity: the run had started from another state without
    a word)."""
    delta = np.abs(used - given)
    scale = max(1.0, float(np.abs(given).max())) if name == "qd0" else 1.0
    j = int(np.argmax(delta))
    if delta[j] > PROJECTION_WARN * scale:
        warnings.warn(f"simulate: {name} is not consistent with the constraints: projected "
                      f"onto them, {_coordinate(model, j)} moved from {given[j]:.6g} to "
                      f"{used[j]:.6g} ({units}); give a consistent state (check the units)",
                      UserWarning, stacklevel=3)


def _ali3p(
    model: Model,
    q0: np.ndarray,
    qd0: np.ndarray,
    t_out: np.ndarray,
    g_of: Callable[[float, np.ndarray, np.ndarray], np.ndarray],
    *,
    dt: float,
    penalty: float,
    tol: float = 1e-8,
    max_iter: int = 100,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, int]:
    """Index-3 augmented Lagrangian with velocity and acceleration projections (ALI3-P,
    Bayo & Ledesma 1996; the integrator of the IFToMM/MBS benchmark reference solutions) with
    the implicit trapezoidal rule. Robust through singular positions and redundant constraints,
    because its leading matrix ``M + (Δt²/4) α Φ_qᵀ Φ_q`` stays positive definite.

    Per step, with the trapezoidal predictors ``q̂̇ = (2/Δt) q_n + q̇_n`` and
    ``q̂̈ = (4/Δt²) q_n + (4/Δt) q̇_n + q̈_n``, Newton iterations on
    ``f(q) = M q + (Δt²/4) [Φ_qᵀ (α Φ + λ) − g − M q̂̈] = 0`` with ``λ ← λ + α Φ`` after each;
    then ``q̇`` and ``q̈`` are projected onto ``Φ_q q̇ = −Φ_t`` and ``Φ_q q̈ = γ`` with the same
    leading matrix. Returns ``q, qd, qdd, λ`` at ``t_out`` and the number of Newton iterations.
    """
    n = model.n_q
    mdiag = model.mass_diagonal()
    mmat = np.diag(mdiag)
    c = 0.25 * dt * dt
    slices = model.multiplier_slices()
    units = [(slices[f"{b.name}.unit"].start, i) for i, b in enumerate(model.bodies)]
    unit_rows = np.array([r for r, _ in units], dtype=int)
    unit_u = np.array([[4 * i + 2, 4 * i + 3] for _, i in units], dtype=int).ravel()

    def parts(t: float, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        tt = np.array([t])
        return model.phi(q[None, :], tt)[0], model.jacobian(q[None, :], tt).frame(0).toarray()

    def project(t: float, q: np.ndarray, qd_s: np.ndarray, qdd_s: np.ndarray, jac: np.ndarray):
        tt = np.array([t])
        lead = mmat + c * penalty * (jac.T @ jac)
        phit = model.phi_t(q[None, :], tt)[0]
        qd = np.linalg.solve(lead, mdiag * qd_s - c * penalty * (jac.T @ phit))
        gam = model.gamma(q[None, :], qd[None, :], tt)[0]
        qdd = np.linalg.solve(lead, mdiag * qdd_s + c * penalty * (jac.T @ gam))
        return qd, qdd

    t = float(t_out[0])
    q, qd = q0.copy(), qd0.copy()
    qdd, lam = _accelerations(model, t, q, qd, g_of(t, q, qd), 0.0, 0.0)
    out_q, out_qd, out_qdd, out_l = [q.copy()], [qd.copy()], [qdd.copy()], [lam.copy()]
    iters = 0
    for t_next in t_out[1:]:
        steps = max(1, int(np.ceil((t_next - t) / dt - 1e-9)))
        h = (t_next - t) / steps
        c = 0.25 * h * h
        for _ in range(steps):
            t1 = t + h
            qd_hat = (2.0 / h) * q + qd
            qdd_hat = (4.0 / (h * h)) * q + (4.0 / h) * qd + qdd
            x = q + h * qd + 0.5 * h * h * qdd  # predictor
            lam_k = lam.copy()
            for _it in range(max_iter):
                iters += 1
                phi, jac = parts(t1, x)
                qd_x = (2.0 / h) * x - qd_hat
                g = np.asarray(g_of(t1, x, qd_x), float)
                mult = penalty * phi + lam_k
                f = mdiag * x + c * (jac.T @ mult - g - mdiag * qdd_hat)
                lead = mmat + c * penalty * (jac.T @ jac)
                # geometric stiffness of the unit-vector constraints (Hessian 2I on u): exact
                # Newton for models of revolute joints; other Hessians are left out
                hu = np.zeros(n)
                hu[unit_u] = 2.0 * np.repeat(mult[unit_rows], 2)
                lead[np.diag_indices(n)] += c * hu
                dx = np.linalg.solve(lead, -f)
                x = x + dx
                phi_new = model.phi(x[None, :], np.array([t1]))[0]
                lam_k = lam_k + penalty * phi_new
                step_norm = np.max(np.abs(dx))
                if step_norm < tol * (1.0 + np.max(np.abs(x))):
                    break
            else:
                # near singular positions the multiplier update converges only linearly in the
                # redundant directions; a last correction below 1e-6 (m) is accepted there
                step_norm = step_norm if step_norm >= 1e-6 else 0.0
            if step_norm >= 1e-6:
                raise FccfError(
                    f"model {model.name!r}: ALI3-P Newton iterations did not converge at "
                    f"t = {t1:g} s (step {h:g} s); try a smaller dt"
                )
            _, jac = parts(t1, x)
            qd_s = (2.0 / h) * x - qd_hat
            qdd_s = (4.0 / (h * h)) * x - qdd_hat
            qd, qdd = project(t1, x, qd_s, qdd_s, jac)
            q, lam, t = x, lam_k, t1
        out_q.append(q.copy())
        out_qd.append(qd.copy())
        out_qdd.append(qdd.copy())
        out_l.append(lam.copy())
    return np.array(out_q), np.array(out_qd), np.array(out_qdd), np.array(out_l), iters


def _result(
    model: Model,
    t: np.ndarray,
    q: np.ndarray,
    qd: np.ndarray,
    qdd: np.ndarray,
    lam: np.ndarray,
    method: str,
    evaluations: int,
) -> ForwardDynamicsResult:
    """The trajectory with its constraint drift (|Φ|, |Φ_q q̇ + Φ_t|) and mechanical energy."""
    pdrift = np.max(np.abs(model.phi(q, t)), axis=1)
    jac = model.jacobian(q, t)
    vdrift = np.max(np.abs(jac.matvec(qd) + model.phi_t(q, t)), axis=1)
    return ForwardDynamicsResult(
        t, q, qd, qdd, lam, pdrift, vdrift, mechanical_energy(model, q, qd), method, evaluations
    )


#: the integrators of :func:`scipy.integrate.solve_ivp`
_INTEGRATORS = ("RK45", "RK23", "DOP853", "Radau", "BDF", "LSODA")


def simulate(
    model: Model,
    *,
    q0: np.ndarray,
    qd0: np.ndarray,
    t_span: tuple[float, float],
    t_eval: np.ndarray | None = None,
    loads: Callable[[float, np.ndarray, np.ndarray], np.ndarray] | None = None,
    method: str = "baumgarte",
    alpha: float = 5.0,
    beta: float = 5.0,
    integrator: str = "DOP853",
    rtol: float = 1e-10,
    atol: float = 1e-12,
    dt: float = 1e-3,
    penalty: float = 1e9,
) -> ForwardDynamicsResult:
    """Integrate the equations of motion from ``(q0, qd0)`` over ``t_span``.

    ``method``: ``"baumgarte"`` (α, β), ``"index1"`` (no stabilisation), ``"projection"``
    (coordinate projection at each output time of ``t_eval``) — all three with
    :func:`scipy.integrate.solve_ivp` (``integrator``, ``rtol``, ``atol``) — or ``"ali3p"``: the
    index-3 augmented Lagrangian formulation with projections and the trapezoidal rule (fixed
    step ``dt``, penalty ``penalty``), which goes through singular positions and redundant
    constraints where the index-1 matrix is singular (e.g. the IFToMM N-four-bar).
    ``loads(t, q, qd)`` returns extra generalized forces ``(n_q,)``. The initial state is
    projected onto the constraints first (a warning names the coordinate most moved when the
    correction exceeds :data:`PROJECTION_WARN`: a state given in other units).

    Args:
        model: the model (gravity included).
        q0: initial coordinates ``(n_q,)`` (m; unit vectors).
        qd0: initial velocities ``(n_q,)`` (m/s; 1/s).
        t_span: ``(start, end)`` time, s.
        t_eval: output times ``(n_frames,)`` s (default: 201 from start to end).
        loads: ``loads(t, q, qd) -> (n_q,)`` extra generalized forces (N; N·m), or None.
        method: ``"baumgarte"``, ``"index1"``, ``"projection"`` or ``"ali3p"`` (above).
        alpha: Baumgarte velocity gain α, 1/s (``"baumgarte"`` only): the constraint
            accelerations are corrected by ``−2α Φ̇ − β² Φ``.
        beta: Baumgarte position gain β, 1/s (``"baumgarte"`` only).
        integrator: :func:`scipy.integrate.solve_ivp` method.
        rtol: relative tolerance of ``solve_ivp``.
        atol: absolute tolerance of ``solve_ivp``.
        dt: fixed step of ``"ali3p"``, s.
        penalty: penalty factor of ``"ali3p"``.

    Raises:
        ModelError: unknown method or integrator, ``q0``/``qd0`` not ``(n_q,)`` or not finite,
            ``t_span`` not two finite times with end > start, ``t_eval`` not finite
            ``(n_frames,)``, not strictly increasing or not within ``t_span``; ``alpha``,
            ``beta`` not finite numbers >= 0, ``rtol``, ``atol``, ``dt``, ``penalty`` not
            finite numbers > 0; ``loads`` returning other than ``(n_q,)`` finite forces, or
            accelerations that are not finite (at the time named: the integration stops there
            instead of retrying its step for ever).
    """
    if method not in ("baumgarte", "index1", "projection", "ali3p"):
        raise ModelError(
            f"unknown forward-dynamics method {method!r}; use baumgarte, index1, projection or "
            "ali3p"
        )
    if integrator not in _INTEGRATORS:
        raise ModelError(f"simulate: unknown integrator {integrator!r}; use one of "
                         f"{', '.join(_INTEGRATORS)} (scipy.integrate.solve_ivp)")
    for name, value, positive in (("alpha", alpha, False), ("beta", beta, False),
                                  ("rtol", rtol, True), ("atol", atol, True), ("dt", dt, True),
                                  ("penalty", penalty, True)):
        v = as_numbers(value, 1, f"simulate: {name}")[0]
        if v < 0.0 or (positive and v == 0.0):
            raise ModelError(f"simulate: {name} must be {'> 0' if positive else '>= 0'}, got "
                             f"{value!r}")
    q0 = _as_float(q0, "q0", "simulate", f"({model.n_q},)").copy()
    qd0 = _as_float(qd0, "qd0", "simulate", f"({model.n_q},)").copy()
    for name, x in (("q0", q0), ("qd0", qd0)):
        if x.shape != (model.n_q,):
            raise ModelError(f"simulate: {name} must have shape ({model.n_q},) (n_q of model "
                             f"{model.name!r}), got shape {x.shape}")
    for name, x in (("q0", q0), ("qd0", qd0)):  # (a NaN would reach LAPACK in the projection)
        _check_finite_state(x, name, model, "simulate")
    span = _as_float(t_span, "t_span", "simulate", "(start, end), s")
    if span.shape != (2,) or not np.isfinite(span).all():
        raise ModelError(f"simulate: t_span must be two finite times (start, end), s; got "
                         f"{t_span!r}")
    if not span[1] > span[0]:  # (every method integrates forward in time)
        raise ModelError(f"simulate: t_span must have end > start, s; got {t_span!r}")
    t_span = (float(span[0]), float(span[1]))
    if t_eval is None:
        t_eval = np.linspace(t_span[0], t_span[1], 201)
    t_eval = _check_times(t_eval, "simulate", name="t_eval")
    steps = np.diff(t_eval)
    if (steps <= 0.0).any():  # (ali3p had returned a wrong trajectory on a repeated time)
        k = int(np.flatnonzero(steps <= 0.0)[0]) + 1
        raise ModelError(f"simulate: t_eval must increase strictly; t_eval[{k}] = "
                         f"{float(t_eval[k])!r} after {float(t_eval[k - 1])!r}")
    if t_eval[0] < t_span[0] or t_eval[-1] > t_span[1]:
        raise ModelError(f"simulate: t_eval must lie within t_span {t_span!r}, s; got "
                         f"{float(t_eval[0])!r} to {float(t_eval[-1])!r}")
    n = model.n_q
    g0 = gravity_forces(model, 1)[0]
    a, b = (float(alpha), float(beta)) if method == "baumgarte" else (0.0, 0.0)
    count = [0]

    def forces(t: float, q: np.ndarray, qd: np.ndarray) -> np.ndarray:
        if loads is None:
            return g0
        try:
            got = loads(t, q, qd)
            if got is None:
                raise TypeError("it returned None")
            f = np.asarray(got, float)
        except (TypeError, ValueError) as exc:
            raise ModelError(f"simulate: loads(t, q, qd) at t = {t:.6g} s did not return "
                             f"({n},) generalized forces ({exc})") from None
        if f.shape != (n,):
            raise ModelError(f"simulate: loads(t, q, qd) at t = {t:.6g} s returned shape "
                             f"{f.shape}; expected ({n},) generalized forces (N; N·m)")
        if not np.isfinite(f).all():
            j = int(np.flatnonzero(~np.isfinite(f))[0])
            raise ModelError(f"simulate: loads(t, q, qd) at t = {t:.6g} s is not finite at "
                             f"{_coordinate(model, j)} ({float(f[j])!r})")
        return g0 + f

    def rhs(t: float, y: np.ndarray) -> np.ndarray:
        count[0] += 1
        q, qd = y[:n], y[n:]
        qdd, _ = _accelerations(model, t, q, qd, forces(t, q, qd), a, b)
        if not np.isfinite(qdd).all():  # (solve_ivp would retry its step for ever)
            raise ModelError(f"simulate: the accelerations are not finite at t = {t:.6g} s "
                             "(a singular position, or a state that ran away)")
        return np.concatenate([qd, qdd])

    q_in, qd_in = q0, qd0  # (project_state returns new arrays)
    q0, qd0 = project_state(model, t_span[0], q0, qd0)
    _warn_if_projected(model, q_in, q0, "q0", "m; unit vectors")
    _warn_if_projected(model, qd_in, qd0, "qd0", "m/s; 1/s")
    # a body of zero mass or inertia that the constraints leave free: named before integrating
    # (Φ_q built only when some coordinate has no mass)
    if (model.mass_diagonal() == 0.0).any():
        j = _massless_motion(model, model.jacobian(q0[None, :], t_span[:1]).frame(0).toarray())
        if j is not None:
            raise ModelError(_massless_message(model, j, t_span[0]))
    if method == "ali3p":
        times = np.concatenate([[t_span[0]], t_eval[t_eval > t_span[0]]])

        q, qd, qdd, lam, iters = _ali3p(model, q0, qd0, times, forces, dt=float(dt),
                                        penalty=float(penalty))
        if t_eval[0] > t_span[0]:
            q, qd, qdd, lam = q[1:], qd[1:], qdd[1:], lam[1:]
        T = t_eval
        return _result(model, T, q, qd, qdd, lam, method, iters)
    if method == "projection":
        ys = [np.concatenate([q0, qd0])]
        y = ys[0]
        times = np.concatenate([[t_span[0]], t_eval[t_eval > t_span[0]]])
        for t0, t1 in zip(times[:-1], times[1:], strict=True):
            sol = solve_ivp(rhs, (t0, t1), y, method=integrator, rtol=rtol, atol=atol)
            if not sol.success:
                raise FccfError(f"forward dynamics failed at t = {t0:g} s: {sol.message}")
            qq, vv = project_state(model, t1, sol.y[:n, -1], sol.y[n:, -1])
            y = np.concatenate([qq, vv])
            ys.append(y)
        Y = np.array(ys)
        if t_eval[0] > t_span[0]:
            Y = Y[1:]
        T = t_eval
    else:
        sol = solve_ivp(
            rhs,
            t_span,
            np.concatenate([q0, qd0]),
            method=integrator,
            t_eval=t_eval,
            rtol=rtol,
            atol=atol,
        )
        if not sol.success:
            raise FccfError(f"forward dynamics failed: {sol.message}")
        Y, T = sol.y.T, sol.t
    q, qd = Y[:, :n], Y[:, n:]
    qdd = np.zeros_like(q)
    lam = np.zeros((len(T), model.n_c))
    for k, tk in enumerate(T):
        qdd[k], lam[k] = _accelerations(model, tk, q[k], qd[k], forces(tk, q[k], qd[k]), 0.0,
                                        0.0)
    return _result(model, T, q, qd, qdd, lam, method, count[0])
