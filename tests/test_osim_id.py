"""Inverse dynamics of OpenSim models from IK files
(:func:`fccf.bodies.osim.inverse_dynamics_from_ik`).

References:

* OpenSim 4.6's InverseDynamicsTool on the shipped gait10dof18musc subject01 walk (all 151 frames,
  all 10 coordinates; fixture ``tests/data/opensim/osim_id_opensim.csv``) and the coordinates as
  that tool processes them (``osim_filtered_coordinates.csv``), both written by
  ``benchmarks/opensim_same_work.py``; a live run of the tool when ``opensim`` is importable;
* a pendulum in closed form, ``τ = (m L² + I) θ̈ + m g L sin θ``, from a synthetic ``.osim`` and a
  ``.mot`` in degrees and in radians.

Measured (this commit): OpenSim filter mode vs OpenSim, RMS 2.7e-9 to 3.0e-9 and largest 5.1e-9
(N·m or N) on every coordinate, the ``.sto``'s 8 decimals; the package's filter (2nd-order
Butterworth with the dual-pass correction, SciPy's odd extension) differs by 0.07 % (ankles) to
5.4 % (pelvis_tx) of the peaks, RMS.
"""

from __future__ import annotations

import shutil
import sys
from pathlib import Path

import numpy as np
import osim_synth as syn
import pandas as pd
import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "benchmarks"))
import opensim_reference as opensim_ref  # noqa: E402 - the OpenSim tool set up in one place

from fccf.bodies.osim import (
    build_fccf_model,
    inverse_dynamics_from_ik,
    opensim_coordinate_splines,
    parse_osim,
    read_osim,
)
from fccf.exceptions import DataError
from fccf.motion.io import read_mot, write_sto

DATA = Path(__file__).resolve().parents[1] / "src" / "fccf" / "data" / "opensim_gait10dof18musc"
FIX = Path(__file__).parent / "data" / "opensim"
MODEL, IK, XML = DATA / "subject01_scaled.osim", DATA / "subject01_walk_IK.mot", \
    DATA / "subject01_walk_grf.xml"


@pytest.fixture(scope="module")
def fm():
    return build_fccf_model(read_osim(MODEL))


@pytest.fixture(scope="module")
def opensim_run(fm):
    return inverse_dynamics_from_ik(fm, IK, XML, lowpass_hz=6.0, filter="opensim",
                                    time_range=(0.0, 2.5))


def test_matches_opensim_inverse_dynamics_tool(opensim_run):
    ref = pd.read_csv(FIX / "osim_id_opensim.csv")
    gf = opensim_run.generalized_forces
    assert list(gf.columns) == list(ref.columns)  # OpenSim's names and order
    np.testing.assert_allclose(gf["time"], ref["time"], atol=1e-9)  # incl. t0 = -5e-7 s
    for c in ref.columns[1:]:
        d = gf[c].to_numpy() - ref[c].to_numpy()
        peak = np.max(np.abs(ref[c]))
        assert np.sqrt(np.mean(d**2)) <= 1e-3 * peak, c  # the target: 0.1 % of the peak
        assert np.max(np.abs(d)) < 1e-7, c  # measured 5.1e-9: the fixture's 8 decimals


def test_fccf_filter_what_remains(fm):
    """The package's own filter is a different filter: what it changes, per coordinate."""
    ref = pd.read_csv(FIX / "osim_id_opensim.csv")
    res = inverse_dynamics_from_ik(fm, IK, XML, lowpass_hz=6.0, filter="fccf",
                                   time_range=(0.0, 2.5))
    gf = res.generalized_forces
    assert len(gf) == len(ref)
    np.testing.assert_allclose(gf["time"], ref["time"], atol=5e-6)  # OpenSim resamples
    pct = {}
    for c in ref.columns[1:]:
        d = gf[c].to_numpy() - ref[c].to_numpy()
        pct[c] = 100 * np.sqrt(np.mean(d**2)) / np.max(np.abs(ref[c]))
    assert max(pct.values()) < 6.0 and min(pct.values()) > 0.01  # measured 0.07-5.4 %
    assert pct["ankle_angle_r_moment"] < 0.2


def test_coordinates_processed_as_opensim_does():
    ref = pd.read_csv(FIX / "osim_filtered_coordinates.csv")
    ik = read_mot(IK)
    names = [c for c in ik.columns if c != "time"]
    _, sp = opensim_coordinate_splines(ik["time"].to_numpy(), ik[names].to_numpy(), cutoff_hz=6)
    t = ref["time"].to_numpy()
    for order, lab in ((0, ""), (1, "_d1"), (2, "_d2")):
        v = sp.derivative(order)(t) if order else sp(t)
        for k, c in enumerate(names):
            scale = 1.0 if c in ("pelvis_tx", "pelvis_ty") else np.pi / 180
            r = ref[c + lab].to_numpy()
            np.testing.assert_allclose(v[:, k] * scale, r, rtol=0, atol=1e-9 * np.abs(r).max())


def test_sto_written_as_opensim(opensim_run, tmp_path):
    path = opensim_run.to_sto(tmp_path / "inverse_dynamics.sto")
    head = path.read_text().splitlines()[:7]
    assert head[0] == "Inverse Dynamics Generalized Forces" and "inDegrees=no" in head
    back = read_mot(path)
    assert list(back.columns) == list(opensim_run.generalized_forces.columns)
    np.testing.assert_array_equal(back.to_numpy(), opensim_run.generalized_forces.to_numpy())


def test_time_range_selects_frames(fm, opensim_run):
    part = inverse_dynamics_from_ik(fm, IK, XML, time_range=(0.5, 0.8))
    full = opensim_run.generalized_forces
    sel = full[(full["time"] > 0.5 - 1 / 60) & (full["time"] <= 0.8)]
    assert part.t[0] <= 0.5 < part.t[1] and part.t[-1] <= 0.8
    np.testing.assert_allclose(part.generalized_forces.to_numpy(), sel.to_numpy(), atol=1e-9)


# ----------------------------------------------------------------------------- closed form
def _pendulum(tmp_path: Path, in_degrees: bool) -> tuple[Path, Path, np.ndarray, np.ndarray]:
    """A rod on a PinJoint to ground: m = 2 kg, CoM 0.4 m below the pin, Izz = 0.05 kg m²,
    θ(t) = 0.6 sin(2π·0.7 t), sampled at 400 Hz."""
    doc = syn.document([syn.body("rod", 2.0, "0 -0.4 0", 0.05)],
                       [syn.pin("pin", "ground", "rod", "theta", p_tr="0 1 0")],
                       gravity="0 -9.81 0")
    osim = tmp_path / "pendulum.osim"
    osim.write_text(doc)
    t = np.arange(0, 2.0 + 1e-9, 1 / 400)
    th = 0.6 * np.sin(2 * np.pi * 0.7 * t)
    mot = tmp_path / "pendulum_ik.mot"
    write_sto(mot, {"time": t, "theta": np.rad2deg(th) if in_degrees else th},
              in_degrees=in_degrees, name="Coordinates")
    return osim, mot, t, th


@pytest.mark.parametrize("in_degrees", [True, False])
def test_pendulum_closed_form(tmp_path, in_degrees):
    osim, mot, t, th = _pendulum(tmp_path, in_degrees)
    res = inverse_dynamics_from_ik(osim, mot, None, lowpass_hz=None, filter="fccf")
    w = 2 * np.pi * 0.7
    thdd = -0.6 * w**2 * np.sin(w * t)
    tau = (2.0 * 0.4**2 + 0.05) * thdd + 2.0 * 9.81 * 0.4 * np.sin(th)
    inner = slice(10, -10)  # spline end effects
    np.testing.assert_allclose(res.generalized_forces["theta_moment"].to_numpy()[inner],
                               tau[inner], atol=1e-6 * np.abs(tau).max())
    # OpenSim's processing without a filter: natural quintic splines only (their zero 3rd and
    # 4th derivatives at the ends reach a little further in than not-a-knot)
    res2 = inverse_dynamics_from_ik(osim, mot, None, lowpass_hz=None, filter="opensim")
    inner = slice(40, -40)
    np.testing.assert_allclose(res2.generalized_forces["theta_moment"].to_numpy()[inner],
                               tau[inner], atol=1e-6 * np.abs(tau).max())


def test_pendulum_speeds_spline_accelerations(tmp_path):
    """AnalyzeTool's accelerations (the derivative of a quintic spline through the spline's
    speeds, ``accelerations="speeds_spline"``) give the pendulum's closed-form moment too, and
    differ from the coordinate spline's second derivative only by the splines' error."""
    osim, mot, t, th = _pendulum(tmp_path, False)
    w = 2 * np.pi * 0.7
    tau = (2.0 * 0.4**2 + 0.05) * (-0.6 * w**2 * np.sin(w * t)) + 2.0 * 9.81 * 0.4 * np.sin(th)
    inner = slice(40, -40)
    for filt in ("opensim", "fccf"):
        res = inverse_dynamics_from_ik(osim, mot, None, lowpass_hz=None, filter=filt,
                                       accelerations="speeds_spline")
        np.testing.assert_allclose(res.generalized_forces["theta_moment"].to_numpy()[inner],
                                   tau[inner], atol=1e-6 * np.abs(tau).max())
    with pytest.raises(DataError, match="unknown accelerations 'x'"):
        inverse_dynamics_from_ik(osim, mot, None, accelerations="x")


# ----------------------------------------------------------------------------- bad input
def test_missing_coordinate_in_mot(tmp_path, fm):
    ik = read_mot(IK)
    bad = tmp_path / "ik.mot"
    write_sto(bad, ik.drop(columns=["knee_angle_r"]), in_degrees=True)
    with pytest.raises(DataError, match=r"ik.mot: coordinate 'knee_angle_r' of model .* missing"):
        inverse_dynamics_from_ik(fm, bad, XML)


def _loads_copy(tmp_path: Path, old: str, new: str) -> Path:
    shutil.copy(DATA / "subject01_walk_grf.mot", tmp_path / "subject01_walk_grf.mot")
    xml = tmp_path / "grf.xml"
    xml.write_text(XML.read_text().replace(old, new, 1))
    return xml


def test_misnamed_grf_column(tmp_path, fm):
    xml = _loads_copy(tmp_path, "<force_identifier>ground_force_v",
                      "<force_identifier>ground_force_q")
    with pytest.raises(DataError, match=r"grf.xml: ExternalForce 'right': column "
                                        r"'ground_force_qx' not in .*subject01_walk_grf.mot"):
        inverse_dynamics_from_ik(fm, IK, xml)


def test_body_absent_from_model(tmp_path, fm):
    xml = _loads_copy(tmp_path, "<applied_to_body>calcn_r", "<applied_to_body>calcn_x")
    with pytest.raises(DataError, match=r"grf.xml: ExternalForce 'right': applied_to_body "
                                        r"'calcn_x' is not a body of model"):
        inverse_dynamics_from_ik(fm, IK, xml)


def test_force_expressed_in_an_absent_body(tmp_path, fm):
    xml = _loads_copy(tmp_path, "<force_expressed_in_body>ground",
                      "<force_expressed_in_body>calcn_x")
    with pytest.raises(DataError, match=r"grf.xml: ExternalForce 'right': "
                                        r"force_expressed_in_body 'calcn_x' is not a body"):
        inverse_dynamics_from_ik(fm, IK, xml)


SYN_LOADS = FIX / "osim_synthetic_loads.xml"


def test_loads_expressed_in_bodies_match_opensim(tmp_path):
    """ExternalLoads on the synthetic model expressed in bodies (``benchmarks/opensim_same_work.
    py`` ``synthetic_loads``): a force and torque in ``base`` at a point of ``tip`` applied to
    ``link``; a ground force at a point of the welded ``cap``; a force in ``tip`` at its origin
    (no point). OpenSim's InverseDynamicsTool (fixture ``osim_synthetic_loads_id.csv``): equal
    to the ``.sto``'s decimals (5e-9); the loads change the forces by up to 66 N, and reading
    them as expressed in ground instead misses OpenSim's by more than 1 N·m / N."""
    ref = pd.read_csv(FIX / "osim_synthetic_loads_id.csv")
    model, ik = FIX / "osim_synthetic.osim", FIX / "osim_synthetic_ik.mot"
    gf = inverse_dynamics_from_ik(model, ik, SYN_LOADS, lowpass_hz=None).generalized_forces
    assert list(gf.columns) == list(ref.columns)
    np.testing.assert_allclose(gf.to_numpy(), ref.to_numpy(), rtol=0, atol=1e-8)
    bare = pd.read_csv(FIX / "osim_synthetic_id.csv")
    assert np.abs(ref.to_numpy() - bare.to_numpy()).max() > 50.0
    text = SYN_LOADS.read_text()
    for tag in ("force_expressed_in_body", "point_expressed_in_body"):
        for body in ("base", "tip", "cap"):
            text = text.replace(f"<{tag}>{body}<", f"<{tag}>ground<")
    shutil.copy(FIX / "osim_synthetic_loads.mot", tmp_path / "osim_synthetic_loads.mot")
    (tmp_path / "ground.xml").write_text(text)
    wrong = inverse_dynamics_from_ik(model, ik, tmp_path / "ground.xml",
                                     lowpass_hz=None).generalized_forces
    assert np.abs(wrong.to_numpy() - ref.to_numpy()).max() > 1.0


@pytest.mark.opensim
def test_live_opensim_loads_in_bodies(tmp_path):
    osim = pytest.importorskip("opensim")
    ref, _ = opensim_ref.inverse_dynamics_tool(
        osim, FIX / "osim_synthetic.osim", FIX / "osim_synthetic_ik.mot", tmp_path, "id",
        loads_xml=SYN_LOADS, time_range=(0.2, 0.6))
    ours = inverse_dynamics_from_ik(FIX / "osim_synthetic.osim", FIX / "osim_synthetic_ik.mot",
                                    SYN_LOADS, lowpass_hz=None,
                                    time_range=(0.2, 0.6)).generalized_forces
    assert len(ours) == len(ref) == 41
    np.testing.assert_allclose(ours.to_numpy(), ref.to_numpy(), rtol=0, atol=1e-7)


def test_unknown_filter(fm):
    with pytest.raises(DataError, match="unknown filter 'butter'"):
        inverse_dynamics_from_ik(fm, IK, XML, filter="butter")


def test_locked_coordinate_needs_no_column(tmp_path):
    doc = syn.document([syn.body("rod", 2.0, "0 -0.4 0", 0.05)],
                       [syn.pin("pin", "ground", "rod", "theta")
                        .replace("<default_value>0.0<", "<default_value>0.3<")
                        .replace("<locked>false", "<locked>true")])
    fmod = build_fccf_model(parse_osim(doc))
    mot = tmp_path / "empty.mot"
    write_sto(mot, {"time": np.linspace(0, 1, 11), "other": np.zeros(11)})
    with pytest.warns(UserWarning, match=r"empty.mot: column 'other' is not a coordinate of "
                                         r"model <string>: not used$"):
        res = inverse_dynamics_from_ik(fmod, mot, None, lowpass_hz=None)
    # held at 0.3 rad: τ = m g L sin(0.3)
    np.testing.assert_allclose(res.generalized_forces["theta_moment"], 2 * 9.81 * 0.4
                               * np.sin(0.3), rtol=1e-12)


# ----------------------------------------------------------------------------- live OpenSim
@pytest.mark.opensim
def test_live_opensim_short_range(tmp_path, fm):
    osim = pytest.importorskip("opensim")
    ref, _ = opensim_ref.inverse_dynamics_tool(osim, MODEL, IK, tmp_path, "id", loads_xml=XML,
                                               cutoff_hz=6.0, time_range=(1.0, 1.3),
                                               exclude_muscles=True)
    ours = inverse_dynamics_from_ik(fm, IK, XML, time_range=(1.0, 1.3)).generalized_forces
    assert list(ours.columns) == list(ref.columns) and len(ours) == len(ref) == 19
    np.testing.assert_allclose(ours.to_numpy(), ref.to_numpy(), atol=1e-7)


def test_synthetic_model_matches_opensim():
    """The hand-written model (rotated frames, PlanarJoint, a coupled CustomJoint about −z with
    slope 0.8, polynomial and spline translations, a weld) through OpenSim's InverseDynamicsTool
    without filtering or loads: all 5 generalized forces, OpenSim's labels (``bend_force``: a
    coupled coordinate)."""
    ref = pd.read_csv(FIX / "osim_synthetic_id.csv")
    res = inverse_dynamics_from_ik(FIX / "osim_synthetic.osim", FIX / "osim_synthetic_ik.mot",
                                   None, lowpass_hz=None, filter="opensim")
    gf = res.generalized_forces
    assert list(gf.columns) == list(ref.columns)
    assert list(ref.columns) == ["time", "rz_moment", "tx_force", "ty_force", "bend_force",
                                 "flex_moment"]
    np.testing.assert_allclose(gf.to_numpy(), ref.to_numpy(), rtol=0, atol=2e-7)


def test_read_mot_plain_rows_and_general_way_agree(tmp_path):
    """The GRF file's rows parsed from the text at once (tab-separated, ``\\n`` only) give the
    table the line-by-line way gives: the same file with CRLF line ends, an empty line among the
    rows, or a blank-separated row (each sends the reader the general way) reads the same."""
    text = (DATA / "subject01_walk_grf.mot").read_text()
    plain = read_mot(DATA / "subject01_walk_grf.mot")
    lines = text.split("\n")
    k = next(i for i, ln in enumerate(lines) if ln.startswith("time")) + 5
    variants = {
        "crlf": text.replace("\n", "\r\n"),
        "empty_line": "\n".join(lines[:k] + [""] + lines[k:]),
        "blanks": "\n".join(lines[:k] + [lines[k].replace("\t", "  ")] + lines[k + 1:]),
    }
    for name, body in variants.items():
        path = tmp_path / f"{name}.mot"
        path.write_bytes(body.encode())
        other = read_mot(path)
        assert list(other.columns) == list(plain.columns), name
        assert np.array_equal(other.to_numpy(), plain.to_numpy()), name
    bad = tmp_path / "bad.mot"
    bad.write_text("\n".join(lines[:k] + [lines[k].replace("\t", "\tx", 1)] + lines[k + 1:]))
    with pytest.raises(DataError, match=rf"bad.mot, line {k + 1}, column 'ground_force_vx': "
                                        "not a number: 'x"):
        read_mot(bad)


def test_with_accelerations_equals_a_new_run():
    """``with_accelerations`` (positions, velocities, the factorisation and the loads reused)
    gives the numbers of a new inverse_dynamics_from_ik call with those accelerations, both
    ways round."""
    args = (DATA / "subject01_scaled.osim", DATA / "subject01_walk_IK.mot",
            DATA / "subject01_walk_grf.xml")
    kw = dict(lowpass_hz=6.0, time_range=(0.4, 1.6))
    by = {a: inverse_dynamics_from_ik(*args, accelerations=a, **kw)
          for a in ("spline", "speeds_spline")}
    for a, b in (("speeds_spline", "spline"), ("spline", "speeds_spline")):
        other = by[a].with_accelerations(b)
        assert other.accelerations_from == b
        for name in ("generalized_forces", "coordinates", "speeds", "accelerations"):
            assert np.array_equal(getattr(other, name).to_numpy(),
                                  getattr(by[b], name).to_numpy()), (a, b, name)
        assert not np.array_equal(other.generalized_forces.to_numpy(),
                                  by[a].generalized_forces.to_numpy())
    assert by["spline"].with_accelerations("spline") is by["spline"]
    with pytest.raises(DataError, match="unknown accelerations 'x'"):
        by["spline"].with_accelerations("x")


def test_driver_batches_equal_each_drivers_own_function():
    """The drivers' functions of time evaluated in batches (angle drivers vectorised, point
    drivers from the motion table) give, at the frames and order by order, the numbers of each
    driver's own function (``_driver_function``), and the same after ``set_motion`` (the
    batches then call those functions); a new motion is not answered from the old one."""
    from fccf.bodies import osim as osim_mod

    fm = build_fccf_model(read_osim(MODEL))
    res = inverse_dynamics_from_ik(fm, IK, XML, lowpass_hz=6.0, filter="opensim",
                                   time_range=(0.0, 2.5))
    t = res.t
    drivers = {d.name: d for d in fm.drivers}
    funcs = {c.name: (c.angle if hasattr(c, "angle") and c.angle is not None else c.trajectory)
             for c in fm.model.drivers if c.name in drivers}
    assert {type(f).__name__ for f in funcs.values()} == {"BatchColumn"}

    def own_values():
        out = {}
        for name, d in drivers.items():
            f = osim_mod._driver_function(d, fm._motion, fm.osim)
            out[name] = [np.asarray(g(t)) for g in (f.value, f.first, f.second)]
        return out

    def batch_values():
        return {name: [np.asarray(g(t)) for g in (f.value, f.first, f.second)]
                for name, f in funcs.items()}

    own, got = own_values(), batch_values()
    for name in drivers:
        for a, b in zip(got[name], own[name], strict=True):
            np.testing.assert_array_equal(a, b)
    # the same functions given through set_motion: no table, the batches call them
    motion = {c: tuple(fs) for c, fs in fm._motion.items()}
    fm.set_motion(motion)
    assert fm._motion_table is None
    for name, vals in batch_values().items():
        for a, b in zip(vals, own[name], strict=True):
            np.testing.assert_array_equal(a, b)
    # a different motion: every coordinate's value doubled
    fm.set_motion({c: tuple((lambda tt, g=g: 2.0 * g(tt)) for g in fs)
                   for c, fs in motion.items()})
    moved = batch_values()
    pelvis = next(n for n, d in drivers.items() if d.kind == "angle"
                  and d.terms[0].coordinate == "pelvis_tilt")
    np.testing.assert_allclose(moved[pelvis][0], 2.0 * own[pelvis][0], rtol=1e-12, atol=1e-14)


def _knee_about_minus_z(tmp_path: Path) -> Path:
    """The shipped scaled model with knee_l's rotation written about -z with a slope -1
    LinearFunction: the same joint (a turn of -q about -z is a turn of q about z)."""
    text = MODEL.read_text(encoding="utf-8")
    start = text.index('<CustomJoint name="knee_l"')
    head, tail = text[:start], text[start:]
    rot = tail.index('<TransformAxis name="rotation1">')
    piece = tail[rot:tail.index("</TransformAxis>", rot)]
    assert "<axis>0 0 1</axis>" in piece and "<coefficients> 1 0</coefficients>" in piece
    new = piece.replace("<axis>0 0 1</axis>", "<axis>0 0 -1</axis>").replace(
        "<coefficients> 1 0</coefficients>", "<coefficients> -1 0</coefficients>")
    out = tmp_path / "knee_about_minus_z.osim"
    out.write_text(head + tail[:rot] + new + tail[rot + len(piece):], encoding="utf-8")
    return out


@pytest.mark.opensim
def test_a_rotation_with_slope_minus_one_is_rotational_as_in_opensim(tmp_path):
    """A knee written about -z with slope -1 is the same joint: OpenSim 4.6 calls its coordinate
    Rotational (checked live below), so the degrees IK is converted and the ID column is
    ``knee_angle_l_moment``. It had been "coupled": -50° used as -50 rad (vasti 27 F0) and the
    column named ``_force``. The ID equals the shipped model's to 1e-9 N·m."""
    path = _knee_about_minus_z(tmp_path)
    assert read_osim(path).coordinates["knee_angle_l"].motion == "rotational"
    span = (0.6, 0.9)
    ref = inverse_dynamics_from_ik(MODEL, IK, XML, time_range=span).generalized_forces
    got = inverse_dynamics_from_ik(path, IK, XML, time_range=span).generalized_forces
    assert list(got.columns) == list(ref.columns) and "knee_angle_l_moment" in got.columns
    np.testing.assert_allclose(got.to_numpy(), ref.to_numpy(), rtol=0, atol=1e-9)
    osim = pytest.importorskip("opensim")
    model = osim.Model(str(path))
    model.initSystem()
    rotational = osim.Coordinate.Rotational
    assert model.getCoordinateSet().get("knee_angle_l").getMotionType() == rotational
