"""``fccf.engine.constraints.MovingRevolute``: a revolute whose point on body i moves with time.

Independent reference: the same motion written as a :class:`CoupledJoint` (the point moving with
the joint angle, the angle driven in time), a different formulation. Two links, link 1 on the
ground with an absolute angle driver, link 2 on link 1 with a relative angle driver
θ(t) = 0.4 + 0.3 sin(2π 0.6 t) and its joint point sliding on link 1 by w(θ)::

    ground o== link 1 ==o~~> w(θ) (the joint point slides along link 1)
                          \\ link 2

Body 2 is moved by the same forces in both, so the joint force is the same; the moving joint
does work (λ·Φ_t) where the coupled one does not, so the relative driver's moment differs by
the joint force's power on w: ``M_coupled = M_moving + λ·(A_1 w'(θ))``.
"""

from __future__ import annotations

import numpy as np

from fccf.engine.constraints import CoupledJoint, MovingRevolute
from fccf.engine.functions import Analytic
from fccf.engine.inverse import inverse_dynamics
from fccf.engine.kinematics import analyse_kinematics
from fccf.engine.model import Model


def _theta(t, order):
    w = 2 * np.pi * 0.6
    return (0.4 + 0.3 * np.sin(w * t), 0.3 * w * np.cos(w * t), -0.3 * w * w * np.sin(w * t))[order]


def _w(c, order):
    """w(θ) in link 1's axes (m), and its derivatives with respect to θ."""
    c = np.asarray(c, float)
    vals = [np.stack([0.05 * np.sin(2 * c), 0.02 * c * c], -1),
            np.stack([0.1 * np.cos(2 * c), 0.04 * c], -1),
            np.stack([-0.2 * np.sin(2 * c), 0.04 + 0 * c], -1)]
    return vals[order]


def _model(moving: bool) -> Model:
    m = Model("two links")
    m.add_body("l1", mass=2.0, inertia=0.05, points={"o": (-0.25, 0.0), "e": (0.25, 0.0)},
               pose=(0.25, 0.0, 0.0))
    m.add_body("l2", mass=1.0, inertia=0.02, points={"p": (-0.2, 0.0)},
               pose=(0.7, 0.1, 0.4))
    m.add_revolute("o", body_i="l1", point_i="o", ground=(0.0, 0.0))
    m.add_absolute_angle_driver("a1", body="l1", angle={"sine": {"amplitude": 0.3,
                                                                 "frequency": 0.5}})
    m.add_relative_angle_driver("a12", body_i="l1", body_j="l2",
                                angle=Analytic(lambda t: _theta(t, 0), lambda t: _theta(t, 1),
                                               lambda t: _theta(t, 2)))
    i, j = m.index("l1"), m.index("l2")
    if moving:  # w(θ(t)) and its time derivatives by the chain rule
        def wt(t, order):
            th = _theta(t, 0)
            if order == 0:
                return _w(th, 0)
            d1 = _theta(t, 1)[:, None]
            if order == 1:
                return _w(th, 1) * d1
            return _w(th, 2) * d1 * d1 + _w(th, 1) * _theta(t, 2)[:, None]

        c = MovingRevolute("e", body_i=i, local_i=(0.25, 0.0), body_j=j, local_j=(-0.2, 0.0),
                           translation=Analytic(lambda t: wt(t, 0), lambda t: wt(t, 1),
                                                lambda t: wt(t, 2)))
    else:
        c = CoupledJoint("e", body_i=i, local_i=(0.25, 0.0), body_j=j, local_j=(-0.2, 0.0),
                         translation=_w, angle_offset=0.0, angle_scale=1.0)
    m._joints.append(c)
    m._pattern = None
    return m


def test_a_moving_joint_is_the_coupled_joint_in_time():
    t = np.linspace(0.0, 2.0, 81)
    res = {}
    for moving in (True, False):
        m = _model(moving)
        k = analyse_kinematics(m, t)
        assert np.abs(m.phi(k.q, t)).max() < 1e-10
        res[moving] = (m, k, inverse_dynamics(m, k.q, k.qd, k.qdd, t))
    (_, km, rm), (_, kc, rc) = res[True], res[False]
    np.testing.assert_allclose(km.q, kc.q, rtol=0, atol=1e-10)  # (the same motion)
    np.testing.assert_allclose(km.qdd, kc.qdd, rtol=0, atol=1e-7)
    fm_, fc = rm.reactions["e"].force_on_i, rc.reactions["e"].force_on_i
    assert np.abs(fc).max() > 5.0  # (a real joint force: N)
    np.testing.assert_allclose(fm_, fc, rtol=0, atol=1e-8)
    np.testing.assert_allclose(rm.driver_moments["a1"], rc.driver_moments["a1"], rtol=0,
                               atol=1e-8)
    # M_coupled = M_moving + λ·(A_1 w'(θ)), λ = −(force on link 1)
    u1 = km.q[:, 2:4]
    a1w = (_w(_theta(t, 0), 1)[:, 0:1] * u1
           + _w(_theta(t, 0), 1)[:, 1:2] * np.stack([-u1[:, 1], u1[:, 0]], -1))
    lam = -fm_
    np.testing.assert_allclose(rc.driver_moments["a12"],
                               rm.driver_moments["a12"] + np.sum(lam * a1w, axis=1),
                               rtol=0, atol=1e-8)
