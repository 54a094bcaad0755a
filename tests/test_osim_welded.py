"""OpenSim bodies welded to the ground (arm26's base, WalkerModel's platform): part of the
ground, their frames placed in it; OpenSim 3 tags scoped by ``::``; SliderJoints (a block on a
rail: the closed form m ẍ + m g sin α).

Independent references: the same arm hinged on the ground at the welded base's joint point
and orientation composed by hand (a different formulation: equal to rounding), and OpenSim 4.6's
InverseDynamicsTool on the welded model.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import osim_synth as syn
import pytest

from fccf.bodies.osim import (
    build_fccf_model,
    inverse_dynamics_from_ik,
    parse_osim,
    read_external_loads,
)
from fccf.exceptions import DataError
from fccf.motion.io import write_sto

A = 0.3  # the base's rotation about z (rad)
P = (0.1, 1.2)  # where the base is welded on the ground (m)
H = (0.05, -0.02)  # the shoulder on the base, in the base's frame (m)


def _weld(name: str, parent: str, child: str, p_tr: str, p_ori: str) -> str:
    parent_path = "/ground" if parent == "ground" else f"/bodyset/{parent}"
    return (f'<WeldJoint name="{name}"><socket_parent_frame>{parent}_offset'
            f"</socket_parent_frame><socket_child_frame>{child}_offset</socket_child_frame>"
            f"<frames>{syn.frame(parent + '_offset', parent_path, p_tr, p_ori)}"
            f"{syn.frame(child + '_offset', '/bodyset/' + child)}</frames></WeldJoint>")


def _arm(welded: bool) -> str:
    """A 2 kg arm on a shoulder pin, centre of mass 0.25 m along −y; ``welded``: the pin on a
    3 kg base welded to the ground at P, turned by A, the shoulder at H on the base; else the
    pin on the ground at P + R(A) H with the frame turned by A::

        ground ==[base]--o shoulder
                         |
                         arm
    """
    arm = syn.body("arm", 2.0, "0 -0.25 0", 0.04)
    if welded:
        return syn.document(
            [syn.body("base", 3.0, "0 0 0", 0.2), arm],
            [_weld("offset", "ground", "base", f"{P[0]} {P[1]} 0", f"0 0 {A}"),
             syn.pin("shoulder", "base", "arm", "q", p_tr=f"{H[0]} {H[1]} 0")])
    c, s = math.cos(A), math.sin(A)
    x, y = P[0] + c * H[0] - s * H[1], P[1] + s * H[0] + c * H[1]
    return syn.document([arm], [syn.pin("shoulder", "ground", "arm", "q", p_tr=f"{x!r} {y!r} 0",
                                        p_ori=f"0 0 {A}")])


def _sine(tmp_path: Path, name: str, coordinate: str, amplitude: float, hz: float) -> Path:
    """``tmp_path/<name>_ik.mot``: ``coordinate(t) = amplitude sin(2π hz t)`` at 400 Hz for 1 s."""
    t = np.arange(0.0, 1.0 + 1e-9, 1 / 400)
    mot = tmp_path / f"{name}_ik.mot"
    write_sto(mot, {"time": t, coordinate: amplitude * np.sin(2 * np.pi * hz * t)},
              name="Coordinates")
    return mot


def _motion(tmp_path: Path) -> Path:
    """The arm's q(t) = 0.8 sin(2π 0.5 t) rad."""
    return _sine(tmp_path, "arm", "q", 0.8, 0.5)


def test_a_body_welded_to_the_ground_is_part_of_it(tmp_path):
    """The welded model reads (it had been "a body welded to the ground is not supported"), its
    base is part of the ground (one FCCF body: the arm), the arm's pose at every q and the
    inverse dynamics equal the hand-composed model's (1e-12 m, 1e-9 N·m)."""
    fm = build_fccf_model(parse_osim(_arm(True), source="welded.osim"))
    ref = build_fccf_model(parse_osim(_arm(False), source="ref.osim"))
    assert fm.body_of["base"] == "ground" and [b.name for b in fm.model.bodies] == ["arm"]
    q = {"q": np.linspace(-1.0, 1.0, 7)}
    (o, a), (o2, a2) = fm.body_transforms(q)["arm"], ref.body_transforms(q)["arm"]
    np.testing.assert_allclose(o, o2, rtol=0, atol=1e-12)
    np.testing.assert_allclose(a, a2, rtol=0, atol=1e-12)
    base = fm.body_transforms(q)["base"]
    np.testing.assert_allclose(base[0], np.broadcast_to(P, (7, 2)), rtol=0, atol=1e-15)
    np.testing.assert_allclose(base[1], A, rtol=0, atol=1e-15)
    mot = _motion(tmp_path)
    got = inverse_dynamics_from_ik(fm, mot, None, lowpass_hz=None).generalized_forces
    want = inverse_dynamics_from_ik(ref, mot, None, lowpass_hz=None).generalized_forces
    assert np.abs(want["q_moment"]).max() > 3.0  # (gravity on the arm: up to 4.4 N·m)
    np.testing.assert_allclose(got.to_numpy(), want.to_numpy(), rtol=0, atol=1e-9)


def test_a_force_on_a_welded_body_is_refused(tmp_path):
    model = tmp_path / "welded.osim"
    model.write_text(_arm(True))
    mot = _motion(tmp_path)
    t = np.arange(0.0, 1.0 + 1e-9, 1 / 100)
    write_sto(tmp_path / "grf.mot", {"time": t, **{f"f_v{a}": np.ones_like(t) for a in "xyz"},
                                     **{f"f_p{a}": np.zeros_like(t) for a in "xyz"}})
    xml = tmp_path / "loads.xml"
    xml.write_text(
        '<OpenSimDocument Version="40000"><ExternalLoads name="l"><objects>'
        '<ExternalForce name="push"><applied_to_body>base</applied_to_body>'
        "<force_expressed_in_body>ground</force_expressed_in_body>"
        "<point_expressed_in_body>ground</point_expressed_in_body>"
        "<force_identifier>f_v</force_identifier><point_identifier>f_p</point_identifier>"
        "</ExternalForce></objects><datafile>grf.mot</datafile></ExternalLoads>"
        "</OpenSimDocument>")
    assert read_external_loads(xml)[0][0].body == "base"
    with pytest.raises(DataError, match=r"loads.xml: ExternalForce 'push': applied_to_body "
                                        r"'base' is welded to the ground in model .*welded.osim: "
                                        r"a force on it moves nothing"):
        inverse_dynamics_from_ik(model, mot, xml, lowpass_hz=None)


def test_opensim_3_scoped_tags_are_read():
    """WalkerModel's ForceSet writes ``<HuntCrossleyForce::ContactParametersSet>``, which
    OpenSim reads and XML does not: the model reads, the tag as ``HuntCrossleyForce__...``."""
    doc = _arm(True).replace("</JointSet>", '</JointSet><ForceSet name="forceset"><objects>'
                             '<HuntCrossleyForce name="contact"><HuntCrossleyForce::'
                             'ContactParametersSet name="p"><objects /></HuntCrossleyForce::'
                             "ContactParametersSet></HuntCrossleyForce></objects></ForceSet>")
    om = parse_osim(doc, source="walker.osim")
    force = om.model_set("ForceSet").find("objects")[0]
    assert [c.tag for c in force] == ["HuntCrossleyForce__ContactParametersSet"]


@pytest.mark.opensim
def test_the_welded_arm_matches_opensim(tmp_path):
    """OpenSim's InverseDynamicsTool on the welded model, no filtering, 0.1–0.9 s: the shoulder
    moment to 1e-7 N·m (as the other synthetic models, ``tests/test_osim_id.py``; measured 5e-9
    on a peak of 3.1 N·m)."""
    osim = pytest.importorskip("opensim")
    os_id, ours = syn.both_inverse_dynamics(osim, _arm(True), _motion(tmp_path), tmp_path,
                                            "welded")
    np.testing.assert_allclose(ours["q_moment"].to_numpy(), os_id["q_moment"].to_numpy(),
                               rtol=0, atol=1e-7)


def _slider() -> str:
    """A 1.5 kg block on a SliderJoint to the ground, its frame turned 0.4 rad about z: it slides
    along d = (cos 0.4, sin 0.4) by its coordinate x (m)."""
    return syn.document(
        [syn.body("block", 1.5, "0 0 0", 0.01)],
        ['<SliderJoint name="rail"><socket_parent_frame>ground_offset</socket_parent_frame>'
         "<socket_child_frame>block_offset</socket_child_frame>"
         f"<coordinates>{syn.coordinate('x')}</coordinates><frames>"
         f"{syn.frame('ground_offset', '/ground', '0.2 0.5 0', '0 0 0.4')}"
         f"{syn.frame('block_offset', '/bodyset/block')}</frames></SliderJoint>"])


def _rail_motion(tmp_path: Path) -> Path:
    """The block's x(t) = 0.3 sin(2π 0.7 t) m."""
    return _sine(tmp_path, "rail", "x", 0.3, 0.7)


def test_a_slider_joint_is_a_translation_along_its_frames_x(tmp_path):
    """The block on the rail, x(t) = 0.3 sin(2π 0.7 t): its generalized force is the closed
    form m ẍ + m g sin 0.4 (N) at every frame, to 1e-8 N; its coordinate is translational."""
    om = parse_osim(_slider(), source="rail.osim")
    assert om.coordinates["x"].motion == "translational"
    w = 2 * np.pi * 0.7
    f = inverse_dynamics_from_ik(build_fccf_model(om), _rail_motion(tmp_path), None,
                                 lowpass_hz=None,
                                 time_range=(0.1, 0.9)).generalized_forces
    tt = f["time"].to_numpy()
    want = 1.5 * (-0.3 * w * w * np.sin(w * tt)) + 1.5 * 9.81 * math.sin(0.4)
    np.testing.assert_allclose(f["x_force"].to_numpy(), want, rtol=0, atol=1e-8)


@pytest.mark.opensim
def test_the_slider_matches_opensim(tmp_path):
    """OpenSim's InverseDynamicsTool on the rail: the same force to 1e-7 N."""
    osim = pytest.importorskip("opensim")
    os_id, ours = syn.both_inverse_dynamics(osim, _slider(), _rail_motion(tmp_path), tmp_path,
                                            "rail")
    np.testing.assert_allclose(ours["x_force"].to_numpy(), os_id["x_force"].to_numpy(),
                               rtol=0, atol=1e-7)
