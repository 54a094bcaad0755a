"""Scaling a generic OpenSim model (:mod:`musclealloc.scaling`) against closed forms worked by
hand and against OpenSim 4.6's ScaleTool (the fixtures of ``benchmarks/opensim_scale_reference.py``
and, with ``-m opensim``, the tool itself).

The hand-worked model is :func:`musclealloc.scaling.pendulum_text` (L = 1 m, m = 2 kg)::

    ground  o----------x  muscle origin (0.2, 0, 0) on the ground
            |  pin   /
            |       /   the muscle: from (0.2, 0) to the rod's tip
        rod |      /    length sqrt(0.2² + L²)
            |     /
            o----      tip marker and insertion at (0, -L) on the rod
"""

from __future__ import annotations

import csv
import math
import warnings
from pathlib import Path

import numpy as np
import pytest
from osim_scale import CASES, DATA, G10, case_folder, numeric_leaves, opensim_scale, reference_csv

from fccf.bodies.osim import parse_osim
from fccf.motion.io import MarkerData
from musclealloc.app.cli import main
from musclealloc.scaling import (
    Measurement,
    ScaleError,
    ScaleSetup,
    ScaleWarning,
    pendulum_text,
    read_scale_setup,
    scale_model,
)

ROD = (Measurement("rod", pairs=(("pivot", "tip"),), bodies=(("rod", "XYZ"),)),)


def _el(text: str, xpath: str) -> list[float]:
    import xml.etree.ElementTree as ET

    el = ET.fromstring(text.encode()).find(xpath)
    assert el is not None, xpath
    return [float(v) for v in el.text.split()]


def _quiet(*args, **kw):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", ScaleWarning)
        return scale_model(*args, **kw)


def test_a_uniform_measurement_scales_every_length_of_the_pendulum():
    """s = 1.1 on the rod: its tip marker and the insertion at y = -1.1, the mass centre at
    -0.55, the inertia × s² (mass kept: no subject mass), the muscle's path from
    sqrt(0.04 + 1) to sqrt(0.04 + 1.21), its optimal fibre and tendon slack lengths by that
    ratio; the ground's muscle origin is not scaled."""
    sm = _quiet(pendulum_text(), ScaleSetup(measurements=ROD,
                                            experimental={("pivot", "tip"): 1.1}))
    assert sm.factors["rod"] == pytest.approx((1.1, 1.1, 1.1), rel=1e-15)
    assert sm.factors["ground"] == (1.0, 1.0, 1.0)
    t = sm.text
    body = ".//Body[@name='rod']"
    assert _el(t, f"{body}/mass_center")[1] == pytest.approx(-0.55, rel=1e-15)
    assert _el(t, f"{body}/mass") == [2.0]
    i = 2.0 / 12.0
    assert _el(t, f"{body}/inertia") == pytest.approx([i * 1.21, 2e-6 * 1.21, i * 1.21, 0, 0, 0],
                                                      rel=1e-14)
    assert sm.marker_location("tip") == pytest.approx((0.0, -1.1, 0.0), rel=1e-15)
    assert _el(t, ".//PathPoint[@name='origin']/location") == [0.2, 0.0, 0.0]
    ratio = math.sqrt(0.04 + 1.21) / math.sqrt(0.04 + 1.0)
    assert sm.length_ratios["flexor"] == pytest.approx(ratio, rel=1e-14)
    mus = ".//Thelen2003Muscle[@name='flexor']"
    assert _el(t, f"{mus}/optimal_fiber_length")[0] == pytest.approx(0.3 * ratio, rel=1e-14)
    assert _el(t, f"{mus}/tendon_slack_length")[0] == pytest.approx(0.5 * ratio, rel=1e-14)
    assert sm.complete and sm.mass_kg == 2.0
    # the scaled file reads back, with the scaled lengths
    assert parse_osim(t).bodies["rod"].mass == 2.0


def test_non_uniform_factors_scale_the_inertia_of_the_cylinder_the_body_is_taken_as():
    """A solid cylinder along y (m = 3 kg, r = 0.05 m, L = 0.4 m: I_y = m r²/2, I_x = I_z =
    m (L²/12 + r²/4)) scaled by (0.9, 1.3, 1.1): the cylinder of r² = 0.05² · 0.9 · 1.1 and
    L = 0.4 · 1.3 (OpenSim's rule: the axis is the smallest moment). With the mass scaled by
    volume (``preserve_mass_distribution=False``) the mass is 3 · 0.9 · 1.3 · 1.1 and the
    moments take it; the product of inertia Ixy (0.001) scales by 0.9 · 1.3 and the mass
    factor."""
    m, r, L = 3.0, 0.05, 0.4
    iy, ix = m * r * r / 2, m * (L * L / 12 + r * r / 4)
    text = pendulum_text().replace("<inertia>0.16666666666666666 2e-06 0.16666666666666666 0 0 0",
                                   f"<inertia>{ix!r} {iy!r} {ix!r} 0.001 0 0").replace(
        "<mass>2.0</mass>", "<mass>3.0</mass>")
    s = (0.9, 1.3, 1.1)
    for preserve in (True, False):
        sm = _quiet(text, ScaleSetup(scaling_order=("manualScale",), manual={"rod": s},
                                     preserve_mass_distribution=preserve))
        f = 1.0 if preserve else 0.9 * 1.3 * 1.1
        m2, r2, L2 = m * f, r * r * 0.9 * 1.1, L * 1.3
        want = [m2 * (L2 * L2 / 12 + r2 / 4), m2 * r2 / 2, m2 * (L2 * L2 / 12 + r2 / 4),
                0.001 * 0.9 * 1.3 * f, 0.0, 0.0]
        assert _el(sm.text, ".//Body[@name='rod']/mass")[0] == pytest.approx(m2, rel=1e-15)
        assert _el(sm.text, ".//Body[@name='rod']/inertia") == pytest.approx(want, rel=1e-13)


def test_the_subject_mass_is_shared_in_the_bodies_proportions():
    """Two bodies (2 and 6 kg: the pendulum and a second rod welded to it) scaled to 72 kg:
    18 and 54 kg, each inertia × 9."""
    text = pendulum_text()
    extra = ('<Body name="bob"><mass>6</mass><mass_center>0 -1 0</mass_center>'
             "<inertia>0.1 0.2 0.3 0 0 0</inertia></Body>")
    weld = ('<WeldJoint name="w"><socket_parent_frame>/bodyset/rod</socket_parent_frame>'
            "<socket_child_frame>/bodyset/bob</socket_child_frame></WeldJoint>")
    text = text.replace("</Body>\n</objects></BodySet>", "</Body>\n" + extra +
                        "</objects></BodySet>").replace("</PinJoint>", "</PinJoint>" + weld)
    sm = _quiet(text, ScaleSetup(scaling_order=(), mass_kg=72.0))
    assert _el(sm.text, ".//Body[@name='rod']/mass")[0] == pytest.approx(18.0, rel=1e-15)
    assert _el(sm.text, ".//Body[@name='bob']/mass")[0] == pytest.approx(54.0, rel=1e-15)
    assert _el(sm.text, ".//Body[@name='bob']/inertia") == pytest.approx(
        [0.9, 1.8, 2.7, 0, 0, 0], rel=1e-15)
    assert sm.mass_kg == pytest.approx(72.0, rel=1e-15)


def _trial(dist: list[float], *, gap: int | None = None) -> MarkerData:
    """Frames at 0, 0.1, ... s: pivot at the origin, tip at (0, -d_i, 0) (mm)."""
    n = len(dist)
    tip = np.column_stack([np.zeros(n), -np.asarray(dist) * 1000.0, np.zeros(n)])
    if gap is not None:
        tip[gap] = np.nan
    return MarkerData(time=np.arange(n) * 0.1, positions={"pivot": np.zeros((n, 3)),
                                                          "tip": tip},
                      units="mm", rate_hz=10.0, frame_numbers=np.arange(1, n + 1),
                      source="static.trc")


def test_the_time_range_averages_the_frames_opensim_takes():
    """Distances 1.0, 1.1, ... 2.0 m over t = 0..1 s; time range (0.25, 0.55): OpenSim's frames
    are from the last at or before 0.25 (t = 0.2) to the first at or after 0.55 (t = 0.6), so
    the mean is (1.2 + 1.3 + 1.4 + 1.5 + 1.6) / 5 = 1.4 and the factor 1.4 (model: 1 m)."""
    trial = _trial([1.0 + 0.1 * k for k in range(11)])
    sm = _quiet(pendulum_text(), ScaleSetup(measurements=ROD, time_range=(0.25, 0.55)),
                static=trial)
    assert sm.measurements[0].factor == pytest.approx(1.4, rel=1e-14)
    assert sm.measurements[0].pairs[0][2:] == pytest.approx((1.0, 1.4), rel=1e-14)
    # no time range: every frame, mean 1.5
    sm = _quiet(pendulum_text(), ScaleSetup(measurements=ROD), static=trial)
    assert sm.measurements[0].factor == pytest.approx(1.5, rel=1e-14)


def test_a_missing_value_leaves_the_measurement_out_and_says_so():
    trial = _trial([1.0 + 0.1 * k for k in range(11)], gap=3)
    with pytest.warns(ScaleWarning, match=r"measurement 'rod' not used: markers 'pivot', "
                                          r"'tip' have missing values in static.trc \(1 of"):
        sm = scale_model(pendulum_text(), ScaleSetup(measurements=ROD), static=trial)
    assert not sm.complete and not sm.measurements[0].used
    assert math.isnan(sm.measurements[0].factor) and sm.factors["rod"] == (1.0, 1.0, 1.0)
    missing = (Measurement("rod", pairs=(("pivot", "heel"),), bodies=(("rod", "Y"),)),)
    with pytest.warns(ScaleWarning, match="marker 'heel' is not in the model"):
        sm = scale_model(pendulum_text(), ScaleSetup(measurements=missing), static=trial)
    assert not sm.complete


def test_the_scaling_order_decides_which_factor_a_body_keeps():
    """A Y-only measurement (1.5) and a manual scale (2, 2, 2): the last step wins; with the
    measurement last, only y is replaced."""
    one = (Measurement("rod", pairs=(("pivot", "tip"),), bodies=(("rod", "Y"),)),)
    kw = dict(measurements=one, manual={"rod": (2.0, 2.0, 2.0)},
              experimental={("pivot", "tip"): 1.5})
    sm = _quiet(pendulum_text(), ScaleSetup(scaling_order=("measurements", "manualScale"), **kw))
    assert sm.factors["rod"] == (2.0, 2.0, 2.0)
    sm = _quiet(pendulum_text(), ScaleSetup(scaling_order=("manualScale", "measurements"), **kw))
    assert sm.factors["rod"] == (2.0, 1.5, 2.0)


@pytest.mark.parametrize("kw, message", [
    (dict(scaling_order=("bones",)), "scaling_order 'bones' is not"),
    (dict(mass_kg=-3.0), "mass -3.0 kg is not a positive number"),
    (dict(manual={"rod": (1.0, 0.0, 1.0)}), "manual scale of 'rod'"),
    (dict(time_range=(2.0, 1.0)), "starts after it ends"),
])
def test_a_bad_setup_is_refused_in_one_line(kw, message):
    with pytest.raises(ScaleError, match=message):
        ScaleSetup(**kw)


def test_a_body_the_model_lacks_is_skipped_with_a_warning():
    setup = ScaleSetup(scaling_order=("manualScale",), manual={"patella_r": (1.1, 1.1, 1.1)})
    with pytest.warns(ScaleWarning, match=r"'patella_r' \(manual scale\)"):
        sm = scale_model(pendulum_text(), setup)
    assert sm.factors["rod"] == (1.0, 1.0, 1.0)


def _reference(case: str) -> dict[str, np.ndarray]:
    with reference_csv(case).open(encoding="utf-8") as fh:
        return {r["key"]: np.array([float(v) for v in r["values"].split()])
                for r in csv.DictReader(fh)}


def _ours(case: str, tmp_path: Path):
    setup = case_folder(case, tmp_path)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", ScaleWarning)
        sm = scale_model(None, read_scale_setup(setup))
    return sm, [str(w.message) for w in caught]


#: arm26's muscles over the wrap cylinder TRI: their lengths' ratio is the package's geodesic
#: against OpenSim's wrap (within 2.3e-5 m of it: tests/test_wrapping.py), here 2.8e-6 relative
_WRAPPED = ("BRA", "TRIlat", "TRImed")
#: arm26's muscles over wrap ellipsoids: not read here, their lengths kept (and said)
_ELLIPSOID = ("TRIlong", "BIClong")


def _wraps_per_muscle(case: str) -> dict[str, int]:
    """Rajagopal2016's muscles -> their wrap objects (0, 1 or 2: the gastrocnemii)."""
    if case != "rajagopal":
        return {}
    from fccf.bodies.osim import build_fccf_model, read_osim
    from musclealloc.muscles.osim import read_osim_muscles

    fm = build_fccf_model(read_osim(DATA / "Rajagopal2016_trimmed.osim", planar="project"))
    return {m.name: len(m.wraps) for m in read_osim_muscles(fm)}


#: Rajagopal2016's muscle lengths by their wraps: OpenSim's wrapped lengths are not the geodesic
#: (its single-wrap tangent points uncorrected, its double wraps not its own path:
#: tests/test_wrapping.py), so their ratios differ: measured 6.5e-5 over one cylinder,
#: 1.6e-3 over two (the right gastrocnemii)
_RAJAGOPAL_RTOL = {0: 1e-12, 1: 2e-4, 2: 3e-3}


def _compare(ours: dict, ref: dict, case: str) -> float:
    # OpenSim writes every frame's FrameGeometry (defaults) that arm26's file leaves out
    only_ref = [k for k in ref if k not in ours]
    assert all("FrameGeometry" in k for k in only_ref), only_ref[:5]
    wraps = _wraps_per_muscle(case)
    worst = 0.0
    for k, v in ref.items():
        if k not in ours:
            continue
        assert ours[k].shape == v.shape, k
        with np.errstate(invalid="ignore"):
            err = np.abs(ours[k] - v)
        # (equal infinities, both NaN: an actuator's unlimited control)
        same = (ours[k] == v) | (np.isnan(v) & np.isnan(ours[k]))
        tol = 1e-12
        if case == "arm26" and any(f"[{m}]" in k for m in _WRAPPED + _ELLIPSOID):
            if any(f"[{m}]" in k for m in _ELLIPSOID) and "_length" in k:
                continue  # (compared below)
            tol = 1e-5
        elif wraps and k.endswith(("optimal_fiber_length", "tendon_slack_length")):
            tol = _RAJAGOPAL_RTOL[wraps[k.split("Muscle[")[1].split("]")[0]]]
        assert np.all((err <= tol * np.abs(v) + 1e-15) | same), (k, v, ours[k])
        if tol == 1e-12:
            with np.errstate(invalid="ignore"):
                worst = max(worst, float(np.nanmax(err / np.maximum(np.abs(v), 1e-300),
                                                   initial=0.0)))
    return worst


@pytest.mark.parametrize("case", [c for c in CASES if not c.endswith("_placed")])
def test_every_number_of_the_scaled_model_is_opensims(case, tmp_path):
    """OpenSim 4.6's ScaleTool and this on the same setup (``tests/osim_scale.py``): every number
    of the written model — body masses, mass centres and inertias, joint frames, markers, path
    points, the MultiplierFunction scales of the knee's and the moving points' functions, wrap
    cylinders' radii and lengths, the muscles' optimal fibre and tendon slack lengths — within
    1e-12 relative (arithmetic only; measured 8e-16), arm26's muscles over its cylinder within
    1e-5 (their path lengths: the geodesic against OpenSim's wrap); Rajagopal2016 (its walker
    knees' translation functions, its coupled patellae, 40 wrap cylinders) alike, its wrapped
    muscles' lengths as :data:`_RAJAGOPAL_RTOL`."""
    sm, said = _ours(case, tmp_path)
    ref = _reference(case)
    ours = numeric_leaves(sm.text)
    assert len(ref) >= {"gait10dof18musc": 700, "gait2354": 1400, "arm26": 200,
                        "rajagopal": 2600}[case]
    _compare(ours, ref, case)
    if case == "arm26":
        # the two ellipsoid-wrapped muscles keep the generic lengths, and the result says so
        assert sorted(n.split(":")[0] for n in sm.not_scaled) == sorted(_ELLIPSOID)
        assert not sm.complete and any("WrapEllipsoid" in s for s in said)
        generic = numeric_leaves((tmp_path / "arm26_planar.osim").read_text())
        for m in _ELLIPSOID:
            key = f"/OpenSimDocument/Model/ForceSet/objects/Thelen2003Muscle[{m}]/" \
                  "optimal_fiber_length"
            assert ours[key] == pytest.approx(generic[key], rel=0)
    elif case == "rajagopal":
        assert sm.complete and sm.mass_kg == pytest.approx(80.0, rel=1e-14)
    else:
        assert sm.complete and sm.mass_kg == pytest.approx(72.6, rel=1e-14) and not said


def test_a_uniformly_scaled_body_takes_the_measured_distance(tmp_path):
    """The pelvis measurement (R.ASIS–L.ASIS, both on the pelvis, scaled uniformly by it): in the
    scaled model's default pose the pair is as far apart as in the static trial (0.2623 m)."""
    from fccf.bodies.modelik import ModelKinematics

    sm, _ = _ours("gait10dof18musc", tmp_path)
    pelvis = next(m for m in sm.measurements if m.name == "pelvis")
    kin = ModelKinematics.from_osim(parse_osim(sm.text))
    pos = kin.marker_positions({}, ["R.ASIS", "L.ASIS"])
    d = float(np.linalg.norm(pos["R.ASIS"][0] - pos["L.ASIS"][0]))
    assert d == pytest.approx(pelvis.pairs[0][3], rel=1e-14)
    assert d == pytest.approx(0.2623, abs=5e-5)


def test_the_command_line_writes_the_scaled_model(tmp_path, capsys):
    setup = case_folder("gait10dof18musc", tmp_path)
    code = main(["scale", str(setup), "--out", str(tmp_path / "me.osim"),
                 "--scale-set", str(tmp_path / "set.xml")])
    out, err = capsys.readouterr()
    assert code == 0, err
    assert "measurement pelvis: factor 1.024577" in out and "body femur_r: scale 1.147240" in out
    assert err == ""  # (no warning)
    _compare(numeric_leaves((tmp_path / "me.osim").read_text()), _reference("gait10dof18musc"),
             "gait10dof18musc")
    assert "<segment>femur_r</segment>" in (tmp_path / "set.xml").read_text()
    # the setup's own output name, next to the setup file
    assert main(["scale", str(setup)]) == 0
    assert (tmp_path / "scaled.osim").exists()


def test_the_command_line_errors_in_one_line_and_writes_nothing(tmp_path, capsys):
    setup = case_folder("gait10dof18musc", tmp_path)
    (tmp_path / "subject01_static.trc").unlink()
    assert main(["scale", str(setup), "--out", str(tmp_path / "me.osim")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "subject01_static.trc" in err[0], err
    assert not (tmp_path / "me.osim").exists()
    assert main(["scale", str(tmp_path / "none.xml")]) == 2
    assert main(["scale", str(setup), "--out", str(tmp_path / "gait10dof18musc.osim")]) == 2
    assert "is the generic model" in capsys.readouterr().err


def test_an_incomplete_scaling_exits_3(tmp_path, capsys):
    setup = case_folder("arm26", tmp_path)
    assert main(["scale", str(setup)]) == 3
    out, err = capsys.readouterr()
    assert "INCOMPLETE" in out and "TRIlong" in err


@pytest.mark.opensim
def test_opensims_scale_tool_now_gives_the_fixture(tmp_path):
    """OpenSim itself (the installed version) on the gait10dof18musc case: the same numbers as
    the package's, within 1e-12 relative."""
    pytest.importorskip("opensim")
    setup = case_folder("gait10dof18musc", tmp_path)
    ref = numeric_leaves(opensim_scale(setup, tmp_path))
    sm, _ = _ours("gait10dof18musc", tmp_path)
    assert len(ref) >= 700
    _compare(numeric_leaves(sm.text), ref, "gait10dof18musc")


def test_the_shipped_setup_reads_as_opensims_pipeline_wrote_it():
    s = read_scale_setup(G10 / "subject01_Setup_Scale.xml")
    assert s.scaling_order == ("measurements", "manualScale")
    assert [m.name for m in s.measurements] == ["torso", "pelvis", "thigh", "shank", "foot"]
    assert s.manual["femur_r"] == (1.14724, 1.14724, 1.14724) and s.mass_kg == 72.6
    assert s.time_range == (1.0, 2.0) and s.preserve_mass_distribution
    assert s.model_file == G10 / "gait10dof18musc.osim"
    mp = s.marker_placement  # (on: its subtalar and mtp tasks off, gait10dof18musc welds them)
    assert mp is not None and mp.time_range == (1.0, 1.01) and len(mp.marker_weights) == 39
    assert mp.coordinate_tasks == {"lumbar_extension": (0.0, 1000.0)}
    assert mp.marker_weights["R.ASIS"] == 1000.0


# ------------------------------------------------------------------------- marker placement
def _pendulum_with_markers() -> str:
    """The pendulum with three more markers: ``side`` (moves), ``kept`` (``fixed``) and
    ``ghost`` (not in the trial: deleted)."""
    extra = "".join(
        f'<Marker name="{n}"><socket_parent_frame>/bodyset/rod</socket_parent_frame>'
        f"<location>{loc}</location>{fixed}</Marker>"
        for n, loc, fixed in (("side", "0.1 -0.5 0.05", ""),
                              ("kept", "0.05 -0.2 0", "<fixed>true</fixed>"),
                              ("ghost", "0 -0.7 0", "")))
    return pendulum_text().replace("</objects></MarkerSet>", extra + "</objects></MarkerSet>")


def _posed_trial(theta: float, side: tuple[float, float, float]) -> MarkerData:
    """Three frames of the rod turned by ``theta`` (rad) about the pin: pivot at the origin, tip
    at (sin θ, −cos θ, 0), side and kept wherever given (m, written in mm)."""
    pts = {"pivot": (0.0, 0.0, 0.0), "tip": (math.sin(theta), -math.cos(theta), 0.0),
           "side": side, "kept": (0.5, 0.5, 0.5)}
    return MarkerData(time=np.array([0.0, 0.01, 0.02]),
                      positions={k: np.tile(np.asarray(v) * 1000.0, (3, 1)) for k, v in
                                 pts.items()},
                      units="mm", rate_hz=100.0, frame_numbers=np.arange(1, 4),
                      source="static.trc")


def test_marker_placement_moves_each_free_marker_onto_the_trial():
    """The rod posed at θ = 0.3 rad (pivot and tip weighted, the IK's only markers): the IK finds
    θ; ``side``, measured at p = (0.3, −0.4, 0.12), moves to R(−θ) p in the rod's frame,
    (0.3 cos θ − 0.4 sin θ, −0.3 sin θ − 0.4 cos θ, 0.12); ``kept`` (fixed) stays; ``ghost``
    (not in the trial) is deleted, as OpenSim deletes it."""
    from musclealloc.scaling import MarkerPlacement

    th = 0.3
    setup = ScaleSetup(scaling_order=(), marker_placement=MarkerPlacement(
        marker_weights={"pivot": 1.0, "tip": 1.0}))
    sm = _quiet(_pendulum_with_markers(), setup, static=_posed_trial(th, (0.3, -0.4, 0.12)))
    p = sm.placement
    assert p.coordinates["angle"] == pytest.approx(th, abs=1e-9)
    assert p.rms_error_m < 1e-9 and p.deleted == ("ghost",)
    assert sm.marker_location("side") == pytest.approx(
        (0.3 * math.cos(th) - 0.4 * math.sin(th), -0.3 * math.sin(th) - 0.4 * math.cos(th), 0.12),
        abs=1e-9)
    assert sm.marker_location("kept") == (0.05, -0.2, 0.0)
    assert sm.marker_location("tip") == pytest.approx((0.0, -1.0, 0.0), abs=1e-9)
    with pytest.raises(ScaleError, match="no marker 'ghost'"):
        sm.marker_location("ghost")
    assert "markers placed: 3 moved, 1 deleted" in "\n".join(sm.summary())


def test_a_coordinate_task_pulls_the_static_pose_as_its_weight_says():
    """Weight w on ``angle`` (target 0) against the tip marker (weight 1) measured at θ = 0.3:
    the objective |tip(q) − m|² + w q² = 2 − 2 cos(q − θ) + w q² is least where
    sin(q − θ) + w q = 0 (solved here by bracketing)."""
    from scipy.optimize import brentq

    from musclealloc.scaling import MarkerPlacement

    th, w = 0.3, 0.7
    q = brentq(lambda x: math.sin(x - th) + w * x, 0.0, th, xtol=1e-15)
    setup = ScaleSetup(scaling_order=(), marker_placement=MarkerPlacement(
        marker_weights={"pivot": 1.0, "tip": 1.0}, coordinate_tasks={"angle": (0.0, w)}))
    sm = _quiet(_pendulum_with_markers(), setup, static=_posed_trial(th, (0.3, -0.4, 0.12)))
    assert sm.placement.coordinates["angle"] == pytest.approx(q, abs=1e-8)
    bad = ScaleSetup(scaling_order=(), marker_placement=MarkerPlacement(
        coordinate_tasks={"subtalar_angle_r": (None, 1000.0)}))
    with pytest.raises(ScaleError, match="coordinate task 'subtalar_angle_r' is no coordinate"):
        _quiet(_pendulum_with_markers(), bad, static=_posed_trial(th, (0.3, -0.4, 0.12)))


def test_marker_placement_on_gait10dof18musc_against_opensims(tmp_path):
    """The shipped setup with its MarkerPlacer on (its subtalar and mtp tasks off): every number
    but the markers' equals OpenSim's to 1e-12; the static pose minimises the IK's weighted
    objective at least as well as OpenSim's (whose IK stops within its accuracy: its pose is
    up to 5e-4 rad from the optimum, where the objective is 8e-7 higher, relative), so the
    placed markers are within 0.5 mm of OpenSim's (measured 0.32 mm)."""
    from fccf.bodies.modelik import ModelKinematics
    from fccf.motion.io import read_trc

    sm, _ = _ours("gait10dof18musc_placed", tmp_path)
    ref = _reference("gait10dof18musc_placed")
    ours = numeric_leaves(sm.text)
    markers = {k for k in ref if "/Marker[" in k}
    assert len(markers) == 39  # (their locations)
    _compare({k: v for k, v in ours.items() if k not in markers},
             {k: v for k, v in ref.items() if k not in markers
              and not k.startswith("static_pose/")}, "gait10dof18musc")
    loc = [k for k in markers if k.endswith("/location")]
    assert max(float(np.max(np.abs(ours[k] - ref[k]))) for k in loc) < 5e-4
    # the IK objective at both poses, on the scaled model before its markers moved
    setup = read_scale_setup(tmp_path / "setup.xml")
    (tmp_path / "only").mkdir()
    kin = ModelKinematics.from_osim(parse_osim(_ours("gait10dof18musc", tmp_path / "only")[0]
                                               .text))
    data = read_trc(tmp_path / "subject01_static.trc").to_metres()
    rows = (data.time >= 1.0) & (data.time <= 1.01)
    target = {m: np.asarray(v)[rows].mean(axis=0) for m, v in data.positions.items()}
    w = setup.marker_placement.marker_weights

    def cost(q: dict[str, float]) -> float:
        pos = kin.marker_positions({c: np.array([v]) for c, v in q.items()}, list(w))
        return sum(w[m] * float(np.sum((pos[m][0] - target[m]) ** 2)) for m in w) \
            + 1000.0 * q["lumbar_extension"] ** 2

    theirs = {k.split("/")[1]: float(v[0]) for k, v in ref.items() if k.startswith("static_pose/")}
    mine = sm.placement.coordinates
    assert cost(mine) <= cost(theirs)
    assert max(abs(mine[c] - theirs[c]) for c in theirs) < 1e-3


def test_the_command_line_places_the_markers_when_the_setup_says(tmp_path, capsys):
    setup = case_folder("gait10dof18musc_placed", tmp_path)
    assert main(["scale", str(setup)]) == 0
    out = capsys.readouterr().out
    assert "markers placed: 39 moved, 0 deleted" in out and "wrote" in out
    # the MarkerPlacer's output (the placed model), as OpenSim names it
    placed = numeric_leaves((tmp_path / "scaled.osim").read_text())
    ref = _reference("gait10dof18musc_placed")
    key = "/OpenSimDocument/Model/MarkerSet/objects/Marker[R.ASIS]/location"
    assert placed[key] == pytest.approx(ref[key], abs=5e-4)


def test_a_defaults_block_is_no_part_of_the_model():
    """A ``<defaults>`` block holding a default Body and Marker (as OpenSim writes default
    objects): not scaled, not weighed (the pendulum's 2 kg alone is scaled to 4 kg)."""
    text = pendulum_text().replace(
        '<Ground name="ground"/>',
        '<Ground name="ground"/><defaults><Body name="default"><mass>7</mass>'
        "<mass_center>0 0 0</mass_center><inertia>1 1 1 0 0 0</inertia></Body>"
        '<Marker name="default"><location>1 1 1</location></Marker></defaults>')
    sm = _quiet(text, ScaleSetup(measurements=ROD, experimental={("pivot", "tip"): 1.1},
                                 mass_kg=4.0))
    assert _el(sm.text, ".//Body[@name='rod']/mass")[0] == pytest.approx(4.0, rel=1e-15)
    assert _el(sm.text, ".//defaults/Body/mass") == [7.0]
    assert _el(sm.text, ".//defaults/Marker/location") == [1.0, 1.0, 1.0]


def test_a_model_the_reader_refuses_is_scaled_but_its_paths_are_not():
    """A ball joint (not read here): the geometry is scaled all the same (the tip marker to
    -1.1), the muscle's lengths are not and the result says so (incomplete); an OpenSim 3 tag
    scoped by ``::`` is written back as it was."""
    text = pendulum_text().replace("PinJoint", "BallJoint").replace(
        '<ForceSet name="forceset"><objects>',
        '<ForceSet name="forceset"><objects><HuntCrossleyForce name="c">'
        "<HuntCrossleyForce::ContactParametersSet><objects/>"
        "</HuntCrossleyForce::ContactParametersSet></HuntCrossleyForce>")
    assert "HuntCrossleyForce::" in text and "BallJoint" in text
    with pytest.warns(ScaleWarning, match="lengths not scaled .1.: flexor: its path is not read"):
        sm = scale_model(text, ScaleSetup(scaling_order=("manualScale",),
                                          manual={"rod": (1.1, 1.1, 1.1)}))
    assert sm.marker_location("tip") == pytest.approx((0.0, -1.1, 0.0), rel=1e-15)
    assert not sm.complete and "BallJoint" in sm.not_scaled[0]
    assert _el(sm.text.replace("::", "__"), ".//Thelen2003Muscle/optimal_fiber_length") == [0.3]
    assert "<HuntCrossleyForce::ContactParametersSet>" in sm.text


def test_a_projected_default_pose_unlike_opensims_is_said():
    """gait2354 with its left hip adducted 10° by default: the projection holds the adduction at
    0 (out of the plane), so the default pose of the marker distances and path lengths is not
    OpenSim's; the scaling is complete and its notes (and a warning) say so."""
    import re

    text = (DATA / "gait2354_simbody.osim").read_text()
    text, n = re.subn(r'(<Coordinate name="hip_adduction_l">.*?<default_value>)[^<]*(<)',
                      r"\g<1>0.174533\g<2>", text, count=1, flags=re.S)
    assert n == 1
    with pytest.warns(ScaleWarning, match="holds hip_adduction_l .default 0.174533. at 0"):
        sm = scale_model(text, ScaleSetup(scaling_order=("manualScale",),
                                          manual={"pelvis": (1.1, 1.1, 1.1)}))
    assert sm.complete and len(sm.notes) == 1 and "not in OpenSim's default pose" in sm.notes[0]


def test_a_setup_without_a_time_range_takes_the_first_frame_as_opensim_does(tmp_path):
    """OpenSim's ModelScaler time_range defaults to ``-1 -1``: the frames from the last at or
    before -1 s (none: the first) to the first at or after -1 s (the first): frame 0 alone."""
    text = (G10 / "subject01_Setup_Scale.xml").read_text()
    head, tail = text.split("<time_range>", 1)
    setup = tmp_path / "s.xml"
    setup.write_text(head + tail.split("</time_range>", 1)[1])
    s = read_scale_setup(setup)
    assert s.time_range == (-1.0, -1.0)
    trial = _trial([1.3, 1.0, 1.0, 1.0])
    sm = _quiet(pendulum_text(), dataclasses_replace(s, model_file=None, measurements=ROD,
                                                     marker_set_file=None, mass_kg=None,
                                                     marker_placement=None,
                                                     scaling_order=("measurements",)),
                static=trial)
    assert sm.measurements[0].factor == pytest.approx(1.3, rel=1e-14)


def dataclasses_replace(obj, **kw):
    import dataclasses

    return dataclasses.replace(obj, **kw)


@pytest.mark.opensim
def test_opensim_also_takes_the_first_frame_without_a_time_range(tmp_path):
    """OpenSim 4.6's ScaleTool on the shipped setup with its time_range removed (and the
    placement off): every number of its model equals the package's (its pelvis factor 1.02197,
    not the 1.02458 of 1-2 s)."""
    pytest.importorskip("opensim")
    setup = case_folder("gait10dof18musc", tmp_path)
    head, tail = setup.read_text().split("<time_range>", 1)
    setup.write_text(head + tail.split("</time_range>", 1)[1])
    ref = numeric_leaves(opensim_scale(setup, tmp_path))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", ScaleWarning)
        sm = scale_model(None, read_scale_setup(setup))
    assert sm.measurements[1].factor == pytest.approx(1.021967592, abs=1e-9)
    _compare(numeric_leaves(sm.text), ref, "gait10dof18musc")


def test_the_command_line_writes_opensims_outputs_and_flags_a_moving_marker(tmp_path, capsys):
    """The placed case with distinct output names: the placed model, the scale step's model
    (without the placement: its R.ASIS where the scaled generic marker is), the ScaleSet and the
    static pose's ``.mot``; a ``max_marker_movement`` of 0.1 mm flags the markers that move more
    over the averaged frames (a note and a warning, the scaling still complete)."""
    setup = case_folder("gait10dof18musc_placed", tmp_path)
    text = setup.read_text()
    head, tail = text.split("<MarkerPlacer", 1)
    tail = tail.replace("<output_model_file> scaled.osim </output_model_file>",
                        "<output_model_file> placed.osim </output_model_file>")
    tail = tail.replace("<max_marker_movement>      -1.00000000 </max_marker_movement>",
                        "<max_marker_movement> 0.1 </max_marker_movement>")
    assert "placed.osim" in tail and "<max_marker_movement> 0.1" in tail
    setup.write_text(head + "<MarkerPlacer" + tail)
    assert main(["scale", str(setup)]) == 0
    out, err = capsys.readouterr()
    assert "markers moving more than max_marker_movement 0.1 mm" in err
    placed = numeric_leaves((tmp_path / "placed.osim").read_text())
    only = numeric_leaves((tmp_path / "scaled.osim").read_text())
    key = "/OpenSimDocument/Model/MarkerSet/objects/Marker[R.ASIS]/location"
    ref_placed = _reference("gait10dof18musc_placed")[key]
    ref_only = _reference("gait10dof18musc")[key]
    assert placed[key] == pytest.approx(ref_placed, abs=5e-4)
    assert only[key] == pytest.approx(ref_only, rel=1e-12)
    assert (tmp_path / "static_pose.mot").exists()
    assert "note: markers moving more than" in out


def test_a_coupler_of_a_translation_scales_by_its_joints_parent_body():
    """The coupled knee of ``tests/test_osim_couplers.py`` (its translations tx, ty coordinates of
    the knee CustomJoint on the thigh, coupled to the knee angle with scale factors 1 and S):
    OpenSim scales a coupler whose dependent coordinate translates by the factor of the joint's
    parent body — the thigh's 1.2 gives 1.2 and 1.2 S; the shank's factor leaves them; a thigh
    scaled unevenly is refused, as OpenSim refuses it."""
    from test_osim_couplers import S, _leg

    def factors(manual):
        sm = _quiet(_leg(True), ScaleSetup(scaling_order=("manualScale",), manual=manual))
        return {c: _el(sm.text, f".//CoordinateCouplerConstraint[@name='{c}']/scale_factor")[0]
                for c in ("c_tx", "c_ty")}

    assert factors({"thigh": (1.2, 1.2, 1.2)}) == pytest.approx({"c_tx": 1.2, "c_ty": 1.2 * S},
                                                                rel=1e-15)
    assert factors({"shank": (1.3, 1.3, 1.3)}) == pytest.approx({"c_tx": 1.0, "c_ty": S},
                                                                rel=1e-15)
    with pytest.raises(ScaleError, match="constraint 'c_tx'.*scaled non-uniformly"):
        factors({"thigh": (1.2, 1.1, 1.2)})
    # a model that does not read here: the coupler's motion is not known, its factor kept, said
    broken = _leg(True).replace("PinJoint", "BallJoint")
    sm = _quiet(broken, ScaleSetup(scaling_order=("manualScale",),
                                   manual={"thigh": (1.2, 1.2, 1.2)}))
    assert any(n.startswith("c_tx: its dependent coordinate's motion is not known")
               for n in sm.not_scaled) and not sm.complete
