"""Joints whose two frames are turned alike out of the plane (every joint of Rajagopal2016: its
walker knee's frames at (−1.64, 1.45, 1.57) rad, the flexion about their x), rotations out of the
plane coupled to a rotation about z (the walker knee's ab/adduction and tibial rotation, functions
of its flexion), translations along axes tilted out of the plane, and UniversalJoints.

Independent references: the same joint written with unturned frames and its axes turned by hand
(a different formulation: equal to rounding), OpenSim 4.6's InverseDynamicsTool and its body
kinematics on the turned-frame model, and the model written without the dropped rotations.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import osim_synth as syn
import pytest

from fccf.bodies.osim import build_fccf_model, inverse_dynamics_from_ik, parse_osim
from fccf.exceptions import ModelFileError
from fccf.motion.io import write_sto

#: frames turned by −90° about y: their x is the bodies' z, their z the bodies' −x
TURN = f"0 {-math.pi / 2!r} 0"


def _leg(ori: str, axes: list[str], coords: tuple[str, ...] = ("q",)) -> str:
    """A 2 kg shank on a 1 kg thigh pinned to the ground (``h``, about z); the knee a
    CustomJoint with ``axes``, both its frames turned by ``ori``, 0.4 m below the hip::

        ground --o h
                 | thigh (1 kg)
                 o knee (axes in frames turned by ori)
                 | shank (2 kg, CoM 0.2 m below)
    """
    knee = syn.custom("knee", "thigh", "shank", list(coords), axes, p_tr="0 -0.4 0",
                      c_tr="0.01 0.02 0")
    knee = knee.replace("<orientation>0 0 0</orientation>", f"<orientation>{ori}</orientation>")
    return syn.document(
        [syn.body("thigh", 1.0, "0 -0.2 0", 0.02), syn.body("shank", 2.0, "0 -0.2 0", 0.03)],
        [syn.pin("h", "ground", "thigh", "h"), knee])


def _axes(rot: str, tr1: str, tr2: str, *, r2: str = "0 1 0", r3: str = "0 0 1",
          tr3: str = "1 0 0", extra: list[str] | None = None, k1: float = 0.02,
          k2: float = -0.01) -> list[str]:
    """The knee's spatial transform: the flexion ``q`` about ``rot``, constant rotations about
    ``r2``, ``r3`` (or the axes ``extra``), translations ``k1 q`` along ``tr1`` and ``k2 q``
    along ``tr2`` (OpenSim normalises the axes), none along ``tr3``."""
    return [syn.transform_axis("rotation1", "q", rot, syn.linear()),
            *(extra or [syn.transform_axis("rotation2", "", r2, syn.constant()),
                        syn.transform_axis("rotation3", "", r3, syn.constant())]),
            syn.transform_axis("translation1", "q", tr1, syn.linear(k1)),
            syn.transform_axis("translation2", "q", tr2, syn.linear(k2)),
            syn.transform_axis("translation3", "", tr3, syn.constant())]


#: the knee written in frames turned by TURN (flexion about x, translations along y and z), and
#: the same knee in unturned frames, its axes turned by hand (x -> z, y -> y, z -> −x)
TURNED = _leg(TURN, _axes("1 0 0", "0 1 0", "0 0 1"))
PLAIN = _leg("0 0 0", _axes("0 0 1", "0 1 0", "-1 0 0", r3="-1 0 0", tr3="0 0 1"))


def _motion(tmp_path: Path) -> Path:
    t = np.arange(0.0, 1.0 + 1e-9, 1 / 400)
    mot = tmp_path / "leg_ik.mot"
    write_sto(mot, {"time": t, "h": 0.5 * np.sin(2 * np.pi * 0.5 * t),
                    "q": 0.6 + 0.5 * np.sin(2 * np.pi * t)}, name="Coordinates")
    return mot


def test_turned_frames_equal_the_joint_turned_by_hand(tmp_path):
    """Both frames turned by −90° about y (it had been "orientation ... rotates about x or y:
    out of the sagittal plane"): the bodies' poses at every q and the inverse dynamics equal the
    hand-turned joint's (1e-12 m, 1e-9 N·m); read strictly planar, nothing projected."""
    turned = build_fccf_model(parse_osim(TURNED, source="turned.osim"))
    plain = build_fccf_model(parse_osim(PLAIN, source="plain.osim"))
    vals = {"h": np.linspace(-0.5, 0.5, 7), "q": np.linspace(0.1, 1.9, 7)}
    a, b = turned.body_transforms(vals), plain.body_transforms(vals)
    for body in ("thigh", "shank"):
        np.testing.assert_allclose(a[body][0], b[body][0], atol=1e-12)
        np.testing.assert_allclose(a[body][1], b[body][1], atol=1e-12)
    mot = _motion(tmp_path)
    for text, name in ((TURNED, "turned"), (PLAIN, "plain")):
        (tmp_path / f"{name}.osim").write_text(text)
    ours = [inverse_dynamics_from_ik(tmp_path / f"{n}.osim", mot, None, lowpass_hz=None,
                                     time_range=(0.1, 0.9)).generalized_forces
            for n in ("turned", "plain")]
    for c in ("h_moment", "q_moment"):
        np.testing.assert_allclose(ours[0][c], ours[1][c], atol=1e-9)


def test_frames_turned_differently_are_still_refused():
    text = TURNED.replace(f"<orientation>{TURN}</orientation>", "<orientation>0 0 0</orientation>",
                          1)
    with pytest.raises(ModelFileError, match=r"joint 'knee', frame 'shank_offset'.*rotates about "
                                             r"x or y: out of the sagittal plane"):
        parse_osim(text, source="bad.osim")


@pytest.mark.opensim
def test_turned_frames_equal_opensim(tmp_path):
    """OpenSim's InverseDynamicsTool on the turned-frame model: the package within 1e-7 N·m."""
    pytest.importorskip("opensim")
    from osim_synth import both_inverse_dynamics

    os_id, ours = both_inverse_dynamics(__import__("opensim"), TURNED, _motion(tmp_path),
                                        tmp_path, "turned")
    for c in ("h_moment", "q_moment"):
        np.testing.assert_allclose(ours[c], os_id[c], atol=1e-7, err_msg=c)


def _walker(amp2: float, amp3: float) -> str:
    """The turned knee with an ab/adduction (about the frames' z, amplitude ``amp2`` rad) and a
    rotation about the shank's long axis (the frames' y, ``amp3``) coupled to the flexion by
    splines, as Rajagopal2016's walker knee."""
    x = " ".join(f"{v:g}" for v in np.linspace(0.0, 2.0, 9))

    def spline(amp: float) -> str:
        y = " ".join(f"{amp * math.sin(0.8 * v):.9g}" for v in np.linspace(0.0, 2.0, 9))
        return f'<SimmSpline name="function"><x>{x}</x><y>{y}</y></SimmSpline>'

    axes = _axes("1 0 0", "0 1 0", "0 0 1", extra=[
        syn.transform_axis("rotation2", "q", "0 0 1", spline(amp2)),
        syn.transform_axis("rotation3", "q", "0 1 0", spline(amp3))])
    return _leg(TURN, axes).replace("<range>-3 3</range>", "<range>0 2</range>")


def test_coupled_rotations_out_of_the_plane_are_dropped_when_projected():
    """Read strictly, a knee whose flexion also turns it about axes out of the plane is refused;
    projected, those rotations are dropped (up to the tilt bound over the coordinate's range,
    each recorded with its largest angle), and the model equals the knee written without them."""
    text = _walker(0.03, 0.26)
    with pytest.raises(ModelFileError, match="rotation driven by coordinate 'q' about an axis not "
                                             "along z"):
        parse_osim(text, source="walker.osim")
    om = parse_osim(text, source="walker.osim", planar="project")
    proj = om.projection
    assert proj.coupled_dropped == {"knee.rotation2", "knee.rotation3"}
    # (the largest over the range of the spline through 0.26 sin(0.8 q): near its top knot)
    assert proj.dropped["knee.rotation3"] == pytest.approx(math.degrees(0.26 * math.sin(1.6)),
                                                           rel=1e-3)
    assert not proj.held and "knee" not in proj.folded  # (the flexion exactly about z)
    ref = build_fccf_model(parse_osim(TURNED, source="turned.osim"))
    fm = build_fccf_model(om)
    vals = {"h": np.linspace(-0.5, 0.5, 5), "q": np.linspace(0.1, 1.9, 5)}
    a, b = fm.body_transforms(vals), ref.body_transforms(vals)
    np.testing.assert_allclose(a["shank"][0], b["shank"][0], atol=1e-12)
    np.testing.assert_allclose(a["shank"][1], b["shank"][1], atol=1e-12)
    with pytest.raises(ModelFileError, match=r"axis 'rotation3': coordinate 'q' rotates up to "
                                             r"0.5\d* rad \(28.6°\) over its range.*up to 20°"):
        parse_osim(_walker(0.03, 0.5), source="walker.osim", planar="project")


def test_translations_tilted_out_of_the_plane_keep_their_in_plane_part():
    """The knee's translations along the frames' y and z turned 5° out of the plane (the frames'
    x, the flexion axis, stays z): projected, each keeps its in-plane part (the axis's x, y) and
    is recorded with its tilt; the shank equals the hand-written in-plane knee."""
    t = math.radians(5.0)
    tilted = _leg(TURN, _axes("1 0 0", f"{math.sin(t)!r} {math.cos(t)!r} 0",
                              f"{math.sin(t)!r} 0 {math.cos(t)!r}"))
    with pytest.raises(ModelFileError, match="has a z component: out of the sagittal plane"):
        parse_osim(tilted, source="tilted.osim")
    om = parse_osim(tilted, source="tilted.osim", planar="project")
    assert set(om.projection.flattened) == {"knee.translation1", "knee.translation2"}
    assert om.projection.flattened["knee.translation1"] == pytest.approx(5.0, abs=1e-9)
    plain = _leg("0 0 0", _axes("0 0 1", "0 1 0", "-1 0 0", r3="-1 0 0", tr3="0 0 1",
                                k1=0.02 * math.cos(t), k2=-0.01 * math.cos(t)))
    a = build_fccf_model(om).body_transforms({"q": np.linspace(0.1, 1.9, 5)})
    b = build_fccf_model(parse_osim(plain, source="p.osim")).body_transforms(
        {"q": np.linspace(0.1, 1.9, 5)})
    np.testing.assert_allclose(a["shank"][0], b["shank"][0], atol=1e-12)


def test_a_universal_joint_with_its_second_axis_held():
    """A UniversalJoint (about its frames' x, then y) with frames turned so that x is the
    bodies' z: projected, the second coordinate (about an axis in the plane) is held and the
    joint is the pin about z (poses to 1e-12)."""
    uj = ('<UniversalJoint name="u"><socket_parent_frame>thigh_offset</socket_parent_frame>'
          "<socket_child_frame>shank_offset</socket_child_frame><coordinates>"
          f"{syn.coordinate('q')}{syn.coordinate('p')}</coordinates><frames>"
          f"{syn.frame('thigh_offset', '/bodyset/thigh', '0 -0.4 0', TURN)}"
          f"{syn.frame('shank_offset', '/bodyset/shank', '0 0 0', TURN)}</frames>"
          "</UniversalJoint>")
    text = syn.document([syn.body("thigh", 1.0, "0 -0.2 0", 0.02),
                         syn.body("shank", 2.0, "0 -0.2 0", 0.03)],
                        [syn.pin("h", "ground", "thigh", "h"), uj])
    om = parse_osim(text, source="u.osim", planar="project")
    assert om.projection.held == {"p": 0.0}
    pin = syn.document([syn.body("thigh", 1.0, "0 -0.2 0", 0.02),
                        syn.body("shank", 2.0, "0 -0.2 0", 0.03)],
                       [syn.pin("h", "ground", "thigh", "h"),
                        syn.pin("u", "thigh", "shank", "q", p_tr="0 -0.4 0")])
    vals = {"h": np.linspace(-0.5, 0.5, 5), "q": np.linspace(-1, 1, 5)}
    a = build_fccf_model(om).body_transforms(vals)
    b = build_fccf_model(parse_osim(pin, source="pin.osim")).body_transforms(vals)
    np.testing.assert_allclose(a["shank"][0], b["shank"][0], atol=1e-12)
    np.testing.assert_allclose(a["shank"][1], b["shank"][1], atol=1e-12)


def test_a_small_translation_out_of_the_plane_is_dropped():
    """A knee translation along the frames' x, which the turn makes the bodies' z (a tibia's
    mediolateral shift with flexion, RajagopalLaiUhlrich2023's walker knee): within
    PROJECT_MAX_DROPPED_TRANSLATION_M over the coordinate's range it is dropped (its in-plane
    part, none, kept) and recorded with its largest shift (0.002 m/rad over ±3 rad: 6 mm); a
    shift of 0.005 m/rad (15 mm) is refused."""
    from fccf.bodies.osim import PROJECT_MAX_DROPPED_TRANSLATION_M

    def leg(slope: float) -> str:
        axes = _axes("1 0 0", "0 1 0", "0 0 1")
        axes[-1] = syn.transform_axis("translation3", "q", "1 0 0", syn.linear(slope))
        return _leg(TURN, axes)

    assert PROJECT_MAX_DROPPED_TRANSLATION_M == 0.01
    om = parse_osim(leg(0.002), source="shift.osim", planar="project")
    assert om.projection.dropped_z_m["knee.translation3"] == pytest.approx(0.006, abs=1e-12)
    a = build_fccf_model(om).body_transforms({"q": np.linspace(0.1, 1.9, 5)})
    b = build_fccf_model(parse_osim(TURNED, source="t.osim")).body_transforms(
        {"q": np.linspace(0.1, 1.9, 5)})
    np.testing.assert_allclose(a["shank"][0], b["shank"][0], atol=1e-12)
    with pytest.raises(ModelFileError, match="coordinate 'q' translates along an axis with a z "
                                             "component and moves in the plane too"):
        parse_osim(leg(0.005), source="shift.osim", planar="project")
