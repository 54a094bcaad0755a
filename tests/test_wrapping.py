"""Muscle paths over wrap cylinders (:mod:`musclealloc.muscles.wrapping`, read from ``.osim``).

References: closed forms (a pendulum whose muscle wraps over a cylinder at its hinge, a path
round the far side of a one-sided cylinder), a direct numerical minimisation of the path over
the tangent points (the geodesic), central differences of the package's own lengths (the
moment arms), and OpenSim 4.6 on its arm26 model with planar axes (fixture
``tests/data/opensim/arm26_wrap_paths.csv`` by ``benchmarks/opensim_wrap_reference.py``).

Measured against OpenSim: with one wrap on a path OpenSim does not correct its tangent points'
heights and its lengths exceed the geodesic's by up to 2.3e-5 m (BRA), never fall short of it;
with its correction switched on (an inactive second wrap) they agree within 3.5e-7 m, moment
arms within 6.6e-6 m (its 0.1° tangency threshold). At equal heights (a cylinder along z, the
points at one z) both are the same circle problem: 1e-12.
"""

from __future__ import annotations

import contextlib
import warnings
from pathlib import Path

import numpy as np
import osim_synth as syn
import pandas as pd
import pytest

from fccf.bodies.osim import build_fccf_model, parse_osim, read_osim
from musclealloc.exceptions import MuscleError
from musclealloc.muscles.osim import OsimMusclePaths, read_osim_muscles
from musclealloc.muscles.wrapping import WrapCylinder, body_fixed_xyz, quadrant, wrap_cylinder

FIX = Path(__file__).parent / "data" / "opensim"
ARM = FIX / "arm26_planar.osim"
WRAPPED = ("TRIlat", "TRImed", "BRA")


def _cylinder(name: str = "cyl", *, rot: str = "0 0 0", tr: str = "0 0 0", quad: str = "all",
              radius: float = 0.05, length: float = 1.0, kind: str = "WrapCylinder",
              active: str = "true") -> str:
    size = (f"<radius>{radius}</radius><length>{length}</length>" if kind == "WrapCylinder"
            else "<dimensions>0.05 0.05 0.05</dimensions>")
    return (f'<{kind} name="{name}"><active>{active}</active>'
            f"<xyz_body_rotation>{rot}</xyz_body_rotation><translation>{tr}</translation>"
            f"<quadrant>{quad}</quadrant>{size}</{kind}>")


def _pendulum(p: str = "0 0.3 0", s: str = "0 -0.3 0", *, objects: str | None = None,
              wraps: tuple[tuple[str, str], ...] = (("cyl", "-1 -1"),), extra_points: str = ""
              ) -> str:
    """A rod on a hinge at the ground's origin (about z), a muscle from the ground point ``p``
    to the rod point ``s`` (then ``extra_points``), wrapping over the ground's cylinders
    ``objects`` (default: radius 0.05 m along z at the hinge)."""
    doc = syn.document([syn.body("rod")], [syn.pin("p", "ground", "rod", "q")])
    ground = (f'<Ground name="ground"><WrapObjectSet name="wrapobjectset"><objects>'
              f"{_cylinder() if objects is None else objects}</objects></WrapObjectSet></Ground>")
    pts = (f'<PathPoint name="m1-P1"><socket_parent_frame>/ground</socket_parent_frame>'
           f"<location>{p}</location></PathPoint>"
           f'<PathPoint name="m1-P2"><socket_parent_frame>/bodyset/rod</socket_parent_frame>'
           f"<location>{s}</location></PathPoint>{extra_points}")
    pw = "".join(f'<PathWrap name="pw{k}"><wrap_object>{o}</wrap_object><range>{r}</range>'
                 "</PathWrap>" for k, (o, r) in enumerate(wraps))
    force = ('<ForceSet name="forceset"><objects><Thelen2003Muscle name="m1"><GeometryPath>'
             f"<PathPointSet><objects>{pts}</objects></PathPointSet>"
             f"<PathWrapSet><objects>{pw}</objects></PathWrapSet></GeometryPath>"
             "<max_isometric_force>100</max_isometric_force>"
             "<optimal_fiber_length>0.1</optimal_fiber_length>"
             "<tendon_slack_length>0.2</tendon_slack_length></Thelen2003Muscle></objects>"
             "</ForceSet>")
    return doc.replace("<BodySet", ground + "<BodySet").replace("</Model>", force + "</Model>")


def _paths(text: str) -> OsimMusclePaths:
    return OsimMusclePaths(build_fccf_model(parse_osim(text, source="w.osim")))


Q = np.linspace(-1.2, 1.2, 12) + 0.013  # (not q = 0: P, S and the axis in one line)


def test_pendulum_over_its_hinge_closed_form():
    """The muscle from (0, d) on the ground to (0, −d) on the rod (d = 0.3 m), a cylinder of
    radius R = 0.05 m at the hinge::

              P (0, d)
              |\\
              | \\  ℓ = sqrt(d² − R²)
              (O)  T1 ... arc R θ ... T2
                  \\
                   S = d (sin q, −cos q)

    The straight line passes within R of O while π − |q| > 2 acos(R/d); then L = 2ℓ + R(π − |q|
    − 2 acos(R/d)) and the moment arm −dL/dq = R sign(q); else the straight L = 2 d cos(q/2)
    and its arm d sin(q/2)."""
    d, r = 0.3, 0.05
    lengths, arms = _paths(_pendulum()).evaluate({"q": Q})
    wraps = np.pi - np.abs(Q) > 2 * np.arccos(r / d)
    assert wraps.any() and (~wraps).any()
    closed = np.where(wraps, 2 * np.sqrt(d * d - r * r)
                      + r * (np.pi - np.abs(Q) - 2 * np.arccos(r / d)), 2 * d * np.cos(Q / 2))
    np.testing.assert_allclose(lengths[:, 0], closed, rtol=0, atol=1e-14)
    np.testing.assert_allclose(arms[:, 0, 0], np.where(wraps, r * np.sign(Q), d * np.sin(Q / 2)),
                               rtol=0, atol=1e-14)


def test_heights_unroll():
    """The same pendulum with the ends at heights z = 0.02 and −0.01 m along the axis: unrolled,
    the wrapped path is the hypotenuse sqrt(D² + Δz²) of its planar length D."""
    d, r, dz = 0.3, 0.05, -0.03
    lengths = _paths(_pendulum("0 0.3 0.02", "0 -0.3 -0.01")).lengths({"q": Q})[:, 0]
    wraps = np.pi - np.abs(Q) > 2 * np.arccos(r / d)
    flat = 2 * np.sqrt(d * d - r * r) + r * (np.pi - np.abs(Q) - 2 * np.arccos(r / d))
    straight = np.sqrt((2 * d * np.cos(Q / 2)) ** 2 + dz * dz)
    np.testing.assert_allclose(lengths, np.where(wraps, np.hypot(flat, dz), straight), rtol=0,
                               atol=1e-14)


def test_far_side_of_a_one_sided_cylinder():
    """P = (−0.2, 0.1), S = (0.2, 0.1) above a cylinder of radius 0.05 at the origin: the
    straight line (y = 0.1) misses it. Active on +y (both ends on that side): no wrap. Active on
    −y (neither end there): the path goes round the bottom, counter-clockwise from P's tangent
    point at φ_P + β to S's at φ_S − β (φ the ends' angles, cos β = R/|P|)::

          P ----------- S        (straight, quadrant +y)
           \\    ( O )   /
            `-- arc  --'         (quadrant −y: L = 2ℓ + R θ)
    """
    r = 0.05
    p = np.array([[-0.2, 0.1, 0.0]])
    s = np.array([[0.2, 0.1, 0.0]])
    rot = tuple(map(tuple, np.eye(3)))
    up = wrap_cylinder(p, s, WrapCylinder("c", "ground", (0, 0, 0), rot, r, 1.0, 1, 1))
    assert not up.wraps[0]
    down = wrap_cylinder(p, s, WrapCylinder("c", "ground", (0, 0, 0), rot, r, 1.0, 1, -1))
    rp = np.hypot(0.2, 0.1)
    beta = np.arccos(r / rp)
    theta = (np.arctan2(0.1, 0.2) - beta) - (np.arctan2(0.1, -0.2) + beta) + 2 * np.pi
    assert down.wraps[0] and not down.mandatory[0]
    assert down.length[0] == pytest.approx(2 * np.sqrt(rp * rp - r * r) + r * theta, abs=1e-15)
    assert down.t1[0, 1] < 0 and down.t2[0, 1] < 0  # both tangent points below


def test_short_cylinder_and_inside_points_do_not_wrap():
    p, s = np.array([[-0.2, 0.01, 0.3]]), np.array([[0.2, 0.01, 0.3]])  # at z = 0.3
    rot = tuple(map(tuple, np.eye(3)))
    assert wrap_cylinder(p, s, WrapCylinder("c", "g", (0, 0, 0), rot, 0.05, 1.0)).wraps[0]
    assert not wrap_cylinder(p, s, WrapCylinder("c", "g", (0, 0, 0), rot, 0.05, 0.5)).wraps[0]
    inside = np.array([[0.01, 0.0, 0.0]])
    assert not wrap_cylinder(inside, s, WrapCylinder("c", "g", (0, 0, 0), rot, 0.05, 1.0)).wraps[0]


def _random_wraps(seed: int, n: int = 4000):
    rng = np.random.default_rng(seed)
    p = rng.uniform(-0.3, 0.3, (n, 3)) * [1, 1, 0.3]
    s = rng.uniform(-0.3, 0.3, (n, 3)) * [1, 1, 0.3]
    return p, s


@pytest.mark.parametrize("quad", ["all", "+x", "-y"])
def test_the_path_is_the_geodesic(quad):
    """What makes the path the shortest over the cylinder, checked on 400 random segments:
    both straight parts are tangent to the cross-section's circle at their tangent points (their
    planar direction ⟂ the radius) and the whole path is one straight line when unrolled (the
    same slope dz/ds on the three parts). And no feasible pair of surface points does better:
    a bounded minimisation over the tangent points' angles (only where the straight parts stay
    outside the cylinder: before P's tangent point, after S's) and heights, started 0.05 rad and
    5 mm off, ends no shorter than the closed form (and within 1e-8 m of it)."""
    from scipy.optimize import minimize

    p, s = _random_wraps(1, 400)
    axis, sign = quadrant(quad)
    r = 0.05
    cyl = WrapCylinder("c", "g", (0, 0, 0), tuple(map(tuple, np.eye(3))), r, 10.0, axis, sign)
    res = wrap_cylinder(p, s, cyl)
    w = np.flatnonzero(res.wraps)
    assert w.size >= 30
    for t, e in ((res.t1[w], res.e1[w]), (res.t2[w], res.e2[w])):
        np.testing.assert_allclose((t[:, 0] * e[:, 0] + t[:, 1] * e[:, 1]) / r, 0.0, atol=1e-12)
    ccw = res.t1[w, 0] * res.e1[w, 1] - res.t1[w, 1] * res.e1[w, 0] > 0
    a1 = np.arctan2(res.t1[w, 1], res.t1[w, 0])
    a2 = np.arctan2(res.t2[w, 1], res.t2[w, 0])
    arc = np.mod(np.where(ccw, a2 - a1, a1 - a2), 2 * np.pi)
    slope = (res.t2[w, 2] - res.t1[w, 2]) / (r * arc)
    for e in (res.e1[w], res.e2[w]):
        np.testing.assert_allclose(e[:, 2] / np.hypot(e[:, 0], e[:, 1]), slope, atol=1e-9)
    for n, k in enumerate(w[:12]):
        sg = 1.0 if ccw[n] else -1.0

        def length(x, k=k, n=n, sg=sg):
            b1, b2 = a1[n] + sg * x[0], a1[n] + sg * (arc[n] + x[2])
            t1 = np.array([r * np.cos(b1), r * np.sin(b1), x[1]])
            t2 = np.array([r * np.cos(b2), r * np.sin(b2), x[3]])
            return (np.linalg.norm(t1 - p[k]) + np.hypot(r * (arc[n] + x[2] - x[0]), x[3] - x[1])
                    + np.linalg.norm(s[k] - t2))

        x0 = [-0.05, res.t1[k, 2] + 0.005, 0.05, res.t2[k, 2] - 0.005]
        best = minimize(length, x0, method="L-BFGS-B",
                        bounds=[(-0.5, 0.0), (None, None), (0.0, 0.5), (None, None)],
                        options={"ftol": 1e-15, "gtol": 1e-12})
        assert best.fun >= res.length[k] - 1e-12
        assert best.fun == pytest.approx(res.length[k], abs=1e-8)


def test_moment_arms_are_the_length_derivative():
    """−dL/dq by central differences (h = 1e-6 rad) on tilted, offset, one-sided cylinders:
    within 1e-7 m of the analytic arms (the tangent points held on the cylinder's body)."""
    rng = np.random.default_rng(3)
    q = np.linspace(-2.4, 2.4, 40) + 0.0071
    worst = 0.0
    for quad in ("all", "+x", "-x", "+y", "-y"):
        for _ in range(3):
            rot = " ".join(f"{v:.3f}" for v in rng.normal(0, 0.2, 3) * [1, 1, 5])
            tr = " ".join(f"{v:.3f}" for v in rng.normal(0, 0.01, 3))
            pt = " ".join(f"{v:.4f}" for v in rng.uniform(-0.3, 0.3, 3) * [1, 1, 0.1])
            st = " ".join(f"{v:.4f}" for v in rng.uniform(-0.3, 0.3, 3) * [1, 1, 0.1])
            paths = _paths(_pendulum(pt, st, objects=_cylinder(rot=rot, tr=tr, quad=quad)))
            arm = paths.moment_arms({"q": q})[:, 0, 0]
            h = 1e-6
            fd = -(paths.lengths({"q": q + h}) - paths.lengths({"q": q - h}))[:, 0] / (2 * h)
            # (away from the switches between wrapping and not: the length's kinks)
            smooth = np.abs(fd - arm) < 1e-3
            assert smooth.mean() > 0.8
            worst = max(worst, float(np.abs(fd - arm)[smooth].max()))
    assert worst < 1e-7


def test_a_wrap_acts_only_on_the_segments_of_its_range():
    """A third point on the rod beyond the second: the cylinder at the hinge deflects segment
    P1–P2, so with range 2 3 (segment P2–P3 only) the path is straight."""
    extra = ('<PathPoint name="m1-P3"><socket_parent_frame>/bodyset/rod</socket_parent_frame>'
             "<location>0 -0.4 0</location></PathPoint>")
    q = np.array([0.2, 0.5])
    all_ = _paths(_pendulum(extra_points=extra)).lengths({"q": q})[:, 0]
    later = _paths(_pendulum(extra_points=extra, wraps=(("cyl", "2 3"),))).lengths({"q": q})[:, 0]
    np.testing.assert_allclose(later, 2 * 0.3 * np.cos(q / 2) + 0.1, atol=1e-14)
    assert all_[0] > later[0] + 1e-3  # (q = 0.2 wraps)


def test_unsupported_wraps_are_refused_by_name():
    ell = _cylinder("ell", kind="WrapEllipsoid")
    fm = build_fccf_model(parse_osim(_pendulum(objects=ell, wraps=(("ell", "-1 -1"),)),
                                     source="w.osim"))
    with pytest.raises(MuscleError, match="w.osim: muscle 'm1', wrap 'pw0': wrap object 'ell' on "
                                          "'ground' is a WrapEllipsoid: only WrapCylinder"):
        read_osim_muscles(fm)
    fm = build_fccf_model(parse_osim(_pendulum(wraps=(("nope", "-1 -1"),)), source="w.osim"))
    with pytest.raises(MuscleError, match="wrap object 'nope' is on no body of the model"):
        read_osim_muscles(fm)
    fm = build_fccf_model(parse_osim(_pendulum(objects=_cylinder(quad="up")), source="w.osim"))
    with pytest.raises(MuscleError, match="wrap object 'cyl' on body 'ground': quadrant 'up'"):
        read_osim_muscles(fm)


def _two_cylinders(quads: tuple[str, str] = ("all", "all")) -> str:
    """The pendulum's muscle from (−0.05, 0.3) on the ground to (0.04, −0.45) on the rod over
    two cylinders: ``a`` (radius 0.05 m) on the ground at the hinge and ``b`` (0.03 m) on the
    rod 0.25 m below it::

          P
          |
         (a)   hinge
          |
         (b)   on the rod
            \
             S
    """
    text = _pendulum("-0.05 0.3 0", "0.04 -0.45 0",
                     objects=_cylinder("a", radius=0.05, quad=quads[0]),
                     wraps=(("a", "-1 -1"), ("b", "-1 -1")))
    on_rod = ('<WrapObjectSet name="wrapobjectset"><objects>'
              f'{_cylinder("b", tr="0 -0.25 0", radius=0.03, quad=quads[1])}</objects>'
              "</WrapObjectSet>")
    return text.replace('<Body name="rod">', '<Body name="rod">' + on_rod)


Q2 = np.linspace(-1.5, 1.5, 31) + 0.011


def _segments_clear_of(nodes: np.ndarray, centre: np.ndarray, r: float) -> float:
    """The least distance (m) from ``centre`` to the straight segments between ``nodes``
    ``(k, 2)`` that do not lie on the circle, less ``r``."""
    worst = np.inf
    for a, b in zip(nodes[:-1], nodes[1:], strict=True):
        on = [abs(np.linalg.norm(v - centre) - r) < 1e-9 for v in (a, b)]
        if all(on):
            continue  # (the arc itself)
        d = b - a
        t = np.clip(np.dot(centre - a, d) / np.dot(d, d), 0.0, 1.0)
        worst = min(worst, np.linalg.norm(a + t * d - centre) - r)
    return worst


@pytest.mark.parametrize("quads", [("all", "all"), ("+x", "-x")])
def test_two_cylinders_on_one_path(quads):
    """Two wraps on one path, applied in turn until the path settles (Rajagopal2016's
    gastrocnemii wrap the femur's condyles and the shank). Where both touch, the path is the
    geodesic over both: every straight part tangent to the cylinder at its tangent points, none
    entering either cylinder; everywhere the moment arms are the lengths' central differences
    (1e-7 m). The frames where the wraps take turns without settling (the path at the edge of a
    cylinder: here q = −0.19 and −0.09 with both cylinders unconstrained) are named in a warning.
    The path is read back as ``OsimMusclePaths.path_points`` gives it."""
    paths = _paths(_two_cylinders(quads))
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        lengths, arms = paths.evaluate({"q": Q2})
    said = [str(w.message) for w in caught if "do not settle" in str(w.message)]
    unsettled = paths.unsettled.get("m1", np.zeros(0, int))
    if quads[0] == "all":
        np.testing.assert_array_equal(unsettled, [13, 14])
        assert said == ["muscle 'm1': its wraps do not settle at 2 of 31 frames (frames 13, 14): "
                        "its path lies at the edge of one of its cylinders there; the last "
                        "pass's path is used (its length and moment arms may jump there)"]
    else:
        assert not unsettled.size and not said
    h = 1e-6
    with _quiet():
        fd = -(paths.lengths({"q": Q2 + h}) - paths.lengths({"q": Q2 - h}))[:, 0] / (2 * h)
    np.testing.assert_allclose(arms[:, 0, 0], fd, rtol=0, atol=1e-7)
    # the geodesic over both, at the frames where both touch (the path as the package gives it)
    with _quiet():
        pts_all, labels = paths.path_points({"q": Q2})["m1"]
    both = 0
    for f, q in enumerate(Q2):
        if f in unsettled:
            continue
        pts = pts_all[f, :len(labels[f]), :2]
        centres = {"a": np.zeros(2), "b": 0.25 * np.array([np.sin(q), -np.cos(q)])}
        radii = {"a": 0.05, "b": 0.03}
        on = [lab.split(".")[0] if "." in lab else None for lab in labels[f]]
        both += {"a", "b"} <= set(on)
        for i in ("a", "b"):
            assert _segments_clear_of(pts, centres[i], radii[i]) > -1e-9, (f, i)
        for j, i in enumerate(on):
            if i is None:
                continue
            nb = pts[j - 1] if labels[f][j].endswith("T1") else pts[j + 1]
            radial = pts[j] - centres[i]
            assert abs(np.dot(radial / radii[i], (nb - pts[j]) / np.linalg.norm(nb - pts[j]))
                       ) < 1e-9, (f, j)
    assert both >= 1


@contextlib.contextmanager
def _quiet():
    """(The unsettled-wraps warning, tested once above, silenced.)"""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)
        yield


@pytest.mark.opensim
def test_live_opensim_two_cylinders(tmp_path):
    """OpenSim on the two-cylinder path: where at most one cylinder touches it (its current
    path holds at most one wrap), its lengths and moment arms equal the package's to 1e-9.
    Where both touch, OpenSim's reported length is not that of its own current path (up to
    6 mm less: q = 0.011 reports 0.7574 m for a path of 0.7635 m) and is not compared; the
    package's is its path's, the geodesic, within 5e-5 m of OpenSim's path there."""
    osim = pytest.importorskip("opensim")
    text = _two_cylinders()
    model_file = tmp_path / "two.osim"
    model_file.write_text(text)
    model = osim.Model(str(model_file))
    state = model.initSystem()
    mus = model.getMuscles().get(0)
    coord = model.getCoordinateSet().get("q")
    paths = _paths(text)
    with _quiet():
        lengths, arms = paths.evaluate({"q": Q2})
    single = 0
    for f, q in enumerate(Q2):
        if f in paths.unsettled.get("m1", ()):
            continue  # (at a cylinder's edge: OpenSim's passes stop unsettled too)
        coord.setValue(state, float(q))
        model.realizePosition(state)
        cp = mus.getGeometryPath().getCurrentPath(state)
        names = [cp.get(i).getName() for i in range(cp.getSize())]
        if names.count("pwpt1") <= 1:
            single += 1
            assert lengths[f, 0] == pytest.approx(mus.getLength(state), abs=1e-9)
            assert arms[f, 0, 0] == pytest.approx(mus.computeMomentArm(state, coord), abs=1e-9)
        else:
            pts = [cp.get(i).getLocationInGround(state) for i in range(cp.getSize())]
            pts = np.array([[p.get(0), p.get(1)] for p in pts])
            centres = [np.zeros(2), 0.25 * np.array([np.sin(q), -np.cos(q)])]
            total = 0.0
            for i in range(len(pts) - 1):
                if names[i] == "pwpt1" and names[i + 1] == "pwpt2":
                    c = min(centres, key=lambda c, i=i: abs(np.linalg.norm(pts[i] - c)))
                    r = np.linalg.norm(pts[i] - c)
                    u, v = pts[i] - c, pts[i + 1] - c
                    total += r * np.arccos(np.clip(u @ v / (r * np.linalg.norm(v)), -1, 1))
                else:
                    total += np.linalg.norm(pts[i + 1] - pts[i])
            assert lengths[f, 0] == pytest.approx(total, abs=5e-5)
    assert single >= 25 and 31 - 2 - single >= 1


def test_an_inactive_wrap_object_is_skipped():
    """OpenSim skips an inactive wrap object: the path is straight (2 d cos(q/2))."""
    text = _pendulum(objects=_cylinder(active="false"))
    lengths = _paths(text).lengths({"q": Q})[:, 0]
    np.testing.assert_allclose(lengths, 2 * 0.3 * np.cos(Q / 2), atol=1e-14)


def test_body_fixed_xyz_is_rx_ry_rz():
    r = body_fixed_xyz((0.3, 0.0, 0.0))
    np.testing.assert_allclose(r @ [0, 0, 1], [0, -np.sin(0.3), np.cos(0.3)], atol=1e-15)
    r = body_fixed_xyz((0.0, 0.0, 0.4))
    np.testing.assert_allclose(r @ [1, 0, 0], [np.cos(0.4), np.sin(0.4), 0], atol=1e-15)


def _arm26():
    fm = build_fccf_model(read_osim(ARM))
    paths = OsimMusclePaths(fm, read_osim_muscles(fm, names=[*WRAPPED, "BICshort"]))
    ref = pd.read_csv(FIX / "arm26_wrap_paths.csv")
    poses = ref[(ref["variant"] == "single") & (ref["muscle"] == "BRA")]
    vals = {c: poses[c].to_numpy() for c in fm.coordinate_names}
    lengths, arms = paths.evaluate(vals)
    return fm, paths, ref, poses, lengths, arms


def test_arm26_equals_opensim():
    """OpenSim 4.6 on arm26 (planar axes; TRIlat, TRImed, BRA over the humerus's cylinder TRI,
    8° off z; BICshort without wrap) at 24 poses. With its tangency correction (variant
    ``corrected``): lengths within 1e-6 m, moment arms 2e-5 m (measured 3.5e-7 and 6.6e-6).
    As the file is (``single``): OpenSim's lengths are the geodesic's or longer, by at most
    5e-5 m (measured 2.3e-5), arms within 5e-4 m (1.6e-4). BICshort: 1e-12."""
    fm, paths, ref, poses, lengths, arms = _arm26()
    for j, name in enumerate(paths.names):
        for variant, tol_l, tol_r in (("corrected", 1e-6, 2e-5), ("single", 5e-5, 5e-4)):
            r = ref[(ref["variant"] == variant) & (ref["muscle"] == name)].set_index("pose")
            r = r.loc[poses["pose"]]
            if name == "BICshort":
                tol_l = tol_r = 1e-12
            excess = r["length"].to_numpy() - lengths[:, j]
            assert excess.min() >= -1e-12, (name, variant)  # never shorter than the geodesic
            assert excess.max() <= tol_l, (name, variant)
            for k, c in enumerate(fm.coordinate_names):
                np.testing.assert_allclose(arms[:, j, k], r[f"r_{c}"], rtol=0, atol=tol_r,
                                           err_msg=f"{name} {variant} about {c}")
    # the poses exercise wrapping: BRA's excess over the straight line varies
    assert np.ptp(ref[(ref["variant"] == "single") & (ref["muscle"] == "BRA")]["length"]) > 0.03


def test_arm26_unsupported_muscles_are_named():
    fm = build_fccf_model(read_osim(ARM))
    with pytest.raises(MuscleError, match="muscle 'TRIlong', wrap 'TRIlong-wrap-ellipsoid': wrap "
                                          "object 'TRIlonghh' on 'r_humerus' is a WrapEllipsoid"):
        read_osim_muscles(fm)


@pytest.mark.opensim
def test_live_opensim_arm26_paths(tmp_path):
    """OpenSim itself, both variants, at 6 of the fixture's poses."""
    import sys

    sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "benchmarks"))
    import opensim_wrap_reference as ref_script

    osim = pytest.importorskip("opensim")
    fm, paths, _, poses, lengths, arms = _arm26()
    table = poses[["pose", *fm.coordinate_names]].iloc[::4]
    twin = tmp_path / "arm26_corrected.osim"
    twin.write_text(ref_script.corrected_model(ARM.read_text()))
    live = ref_script.opensim_paths(osim, twin, table)
    at = {p: i for i, p in enumerate(poses["pose"])}
    for _, row in live.iterrows():
        j = paths.names.index(row["muscle"])
        i = at[row["pose"]]
        assert lengths[i, j] == pytest.approx(row["length"], abs=1e-6)
        for k, c in enumerate(fm.coordinate_names):
            assert arms[i, j, k] == pytest.approx(row[f"r_{c}"], abs=2e-5)


_ARM_RESERVES = """<?xml version="1.0" encoding="UTF-8" ?>
<OpenSimDocument Version="40000"><ForceSet name="arm_reserves"><objects>
<CoordinateActuator name="shoulder_reserve"><coordinate>r_shoulder_elev</coordinate>
<optimal_force>10</optimal_force><min_control>-100</min_control><max_control>100</max_control>
</CoordinateActuator>
<CoordinateActuator name="elbow_reserve"><coordinate>r_elbow_flex</coordinate>
<optimal_force>1</optimal_force><min_control>-100</min_control><max_control>100</max_control>
</CoordinateActuator></objects><groups /></ForceSet></OpenSimDocument>
"""


def _arm4_files(tmp_path: Path) -> tuple[Path, Path, Path]:
    """arm26 (planar) without TRIlong and BIClong (their wraps are ellipsoids), its motion (the
    elbow flexing 0.2 → 1.8 rad over 1 s, the shoulder 0.3–0.5 rad; 100 Hz, degrees) and two
    reserves (shoulder 10 N·m, elbow 1 N·m per unit control)."""
    text = ARM.read_text()
    for name in ("TRIlong", "BIClong"):
        i = text.index(f'<Thelen2003Muscle name="{name}"')
        j = text.index("</Thelen2003Muscle>", i) + len("</Thelen2003Muscle>")
        text = text[:i] + text[j:]
    model = tmp_path / "arm4.osim"
    model.write_text(text)
    t = np.round(np.arange(0.0, 1.0001, 0.01), 4)
    elbow = 0.2 + 0.8 * (1 - np.cos(np.pi * t))
    shoulder = 0.3 + 0.2 * np.sin(np.pi * t)
    rows = [f"{a:.4f}\t{np.degrees(b):.10f}\t{np.degrees(c):.10f}"
            for a, b, c in zip(t, shoulder, elbow, strict=True)]
    ik = tmp_path / "arm_ik.mot"
    ik.write_text("arm\nversion=1\nnRows=101\nnColumns=3\ninDegrees=yes\nendheader\n"
                  "time\tr_shoulder_elev\tr_elbow_flex\n" + "\n".join(rows) + "\n")
    act = tmp_path / "arm_reserves.xml"
    act.write_text(_ARM_RESERVES)
    return model, ik, act


@pytest.mark.opensim
def test_live_opensim_static_optimization_over_a_cylinder(tmp_path):
    """OpenSim's StaticOptimization (p = 2, muscle physiology on, convergence 1e-10) and the
    package's osim scenario (``mode = "opensim"``) on the same 4-muscle arm, motion and reserves,
    0.1–0.9 s (81 frames). OpenSim's model is the corrected-wrap twin (its tangent points
    iterated, `benchmarks/opensim_wrap_reference.py`); the package reads the file itself.
    Measured: BRA (over the cylinder; peak 0.253) within 2.1e-4, the triceps and BICshort at their
    lower bound 0.01 both, the reserves' controls within 4e-5. Tolerances 1e-3 and 2e-4."""
    osim = pytest.importorskip("opensim")
    import sys

    sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "benchmarks"))
    import opensim_wrap_reference as ref_script

    from fccf.motion.io import read_sto
    from musclealloc.app.runner import run_scenario
    from musclealloc.app.scenario import load_scenario

    model, ik, act = _arm4_files(tmp_path)
    twin = tmp_path / "arm4_corrected.osim"
    twin.write_text(ref_script.corrected_model(model.read_text()))
    osim.Logger.setLevelString("warn")
    osim.Logger.removeFileSink()
    tool = osim.AnalyzeTool()
    tool.setName("arm")
    tool.setModelFilename(str(twin))
    tool.setCoordinatesFileName(str(ik))
    tool.setLowpassCutoffFrequency(-1)
    sets = osim.ArrayStr()
    sets.append(str(act))
    tool.setForceSetFiles(sets)
    tool.setReplaceForceSet(False)
    tool.setInitialTime(0.1)
    tool.setFinalTime(0.9)
    tool.setResultsDir(str(tmp_path / "opensim"))
    so = osim.StaticOptimization()
    so.setName("StaticOptimization")
    so.setStartTime(0.1)
    so.setEndTime(0.9)
    so.setUseModelForceSet(True)
    so.setActivationExponent(2.0)
    so.setUseMusclePhysiology(True)
    so.setConvergenceCriterion(1e-10)
    so.setMaxIterations(200)
    tool.getAnalysisSet().cloneAndAppend(so)
    setup = tmp_path / "setup.xml"
    tool.printToXML(str(setup))
    osim.AnalyzeTool(str(setup)).run()
    theirs = read_sto(tmp_path / "opensim" / "arm_StaticOptimization_activation.sto")

    scn = _arm_scenario(tmp_path, "arm", model, ik, act)
    run_scenario(load_scenario(scn), tmp_path / "out")
    ours = read_sto(next((tmp_path / "out").rglob("arm_StaticOptimization_activation.sto")))
    assert len(ours) == len(theirs) == 81
    np.testing.assert_allclose(ours["time"], theirs["time"], atol=1e-9)
    for col in ("TRIlat", "TRImed", "BICshort", "BRA"):
        np.testing.assert_allclose(ours[col], theirs[col], rtol=0, atol=1e-3, err_msg=col)
    for col in ("shoulder_reserve", "elbow_reserve"):
        np.testing.assert_allclose(ours[col], theirs[col], rtol=0, atol=2e-4, err_msg=col)
    assert theirs["BRA"].max() > 0.2  # the wrapped muscle carries the elbow


def _arm_scenario(tmp_path: Path, name: str, model: Path, ik: Path, act: Path,
                  extra: str = "") -> Path:
    scn = tmp_path / f"{name}.toml"
    scn.write_text(f"""[scenario]
name = "{name}"
kind = "osim"
[osim]
model = "{model}"
{extra}
ik = "{ik}"
actuators = "{act}"
lowpass_hz = false
mode = "opensim"
time_range_s = [0.1, 0.9]
sto_name = "arm"
[allocation]
criteria = ["quadratic"]
solver = "NATIVE"
[output]
report = false
""")
    return scn


def test_muscles_left_out_by_the_scenario(tmp_path):
    """arm26 with ``osim.exclude_muscles = ["TRIlong", "BIClong"]`` (their ellipsoid wraps are
    not read) runs as the same file with those muscles cut out (activations equal to 1e-12), the
    summary naming them; a name that is no muscle of the model is refused at validation, with
    the closest name."""
    from fccf.motion.io import read_sto
    from musclealloc.app.runner import run_scenario
    from musclealloc.app.scenario import load_scenario
    from musclealloc.exceptions import ScenarioError

    model, ik, act = _arm4_files(tmp_path)
    runs = {}
    for name, path, extra in (("cut", model, ""),
                              ("left_out", ARM, 'exclude_muscles = ["TRIlong", "BIClong"]')):
        with _quiet():
            run_scenario(load_scenario(_arm_scenario(tmp_path, name, path, ik, act, extra)),
                         tmp_path / "out")
        runs[name] = read_sto(next((tmp_path / "out" / name).rglob(
            "arm_StaticOptimization_activation.sto")))
    assert list(runs["cut"].columns) == list(runs["left_out"].columns)
    for c in runs["cut"].columns:
        np.testing.assert_allclose(runs["left_out"][c], runs["cut"][c], rtol=0, atol=1e-12)
    import json

    summary = json.loads((tmp_path / "out" / "left_out" / "summary.json").read_text())
    assert summary["excluded_muscles"] == ["TRIlong", "BIClong"]
    bad = _arm_scenario(tmp_path, "bad", ARM, ik, act, 'exclude_muscles = ["BIClng"]')
    with pytest.raises(ScenarioError, match=r"\[osim\] exclude_muscles: 'BIClng': no muscle of "
                                            r".*arm26_planar.osim so named \('BIClng': did you "
                                            r"mean 'BIClong'\?\)"):
        load_scenario(bad)


def test_path_points_describe_the_path():
    """``path_points``: the active points and the tangent points in order, labelled; their
    straight segments and the helix between a wrap's tangent points add up to the length
    (the pendulum over its hinge: at q = 0.213 it wraps, at 1.0 it does not)."""
    paths = _paths(_pendulum())
    q = np.array([0.213, 1.0])
    pts, labels = paths.path_points({"q": q})["m1"]
    assert labels == [["m1-P1", "cyl.T1", "cyl.T2", "m1-P2"], ["m1-P1", "m1-P2"]]
    assert np.isnan(pts[1, 2:]).all()
    d, r = 0.3, 0.05
    arc = r * (np.pi - 0.213 - 2 * np.arccos(r / d))
    seg = np.linalg.norm(np.diff(pts[0], axis=0), axis=1)
    np.testing.assert_allclose(seg[0] + arc + seg[2], paths.lengths({"q": q})[0, 0], atol=1e-14)
    np.testing.assert_allclose(np.linalg.norm(pts[1, 1] - pts[1, 0]),
                               paths.lengths({"q": q})[1, 0], atol=1e-14)


def test_a_frame_without_coordinates_is_nan_and_quiet():
    """A NaN coordinate gives that frame NaN lengths and moment arms (no warning: neither the
    unsettled-wraps one nor numpy's), the other frames as without it."""
    for text in (_pendulum(), _two_cylinders()):
        paths = _paths(text)
        with warnings.catch_warnings():
            warnings.simplefilter("error")
            lengths, arms = paths.evaluate({"q": np.array([0.011, np.nan, 0.3])})
        assert np.isnan(lengths[1]).all() and np.isnan(arms[1]).all()
        ref, ref_arms = paths.evaluate({"q": np.array([0.011, 0.3])})
        np.testing.assert_array_equal(lengths[[0, 2]], ref)
        np.testing.assert_array_equal(arms[[0, 2]], ref_arms)
