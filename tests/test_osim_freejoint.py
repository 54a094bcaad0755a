"""OpenSim ``FreeJoint``s read projected on the sagittal plane: its rotations about x and y and its
translation along z held (out of the plane), its rotation about z and translations along x, y
kept — the same as a PlanarJoint. References: the closed form of a block thrown in the plane
(m ẍ = F, m ÿ = F − (−m g), J θ̈ = M), and OpenSim 4.6's InverseDynamicsTool on the same model
and motion (``-m opensim``)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import osim_synth as syn
import pytest

from fccf.bodies.osim import build_fccf_model, inverse_dynamics_from_ik, read_osim
from fccf.exceptions import ModelFileError
from fccf.motion.io import write_sto

M, IZZ = 2.5, 0.04
COORDS = ("rx", "ry", "rz", "tx", "ty", "tz")


def _model() -> str:
    """A block (2.5 kg, Izz 0.04, its mass centre 0.1 m along x from its origin) on a FreeJoint
    to the ground."""
    free = ('<FreeJoint name="free"><socket_parent_frame>ground_offset</socket_parent_frame>'
            "<socket_child_frame>block_offset</socket_child_frame>"
            f"<coordinates>{''.join(syn.coordinate(c) for c in COORDS)}</coordinates><frames>"
            f"{syn.frame('ground_offset', '/ground')}"
            f"{syn.frame('block_offset', '/bodyset/block')}</frames></FreeJoint>")
    return syn.document([syn.body("block", mass=M, com="0.1 0 0", izz=IZZ)], [free])


def _motion(tmp: Path) -> tuple[Path, dict[str, np.ndarray]]:
    t = np.linspace(0.0, 1.0, 201)
    q = {c: np.zeros_like(t) for c in COORDS}
    q["rz"] = 0.8 * np.sin(2 * np.pi * t)
    q["tx"] = 0.3 * t + 0.2 * np.sin(3 * t)
    q["ty"] = 1.0 + 0.1 * np.cos(4 * t)
    mot = tmp / "free.mot"
    write_sto(mot, {"time": t, **q}, in_degrees=False, name="Coordinates")
    return mot, {"t": t, **q}


def test_a_free_joint_reads_projected_as_a_planar_joint_and_strict_refuses_it(tmp_path):
    """Projected: rx, ry, tz held; the generalized forces of rz, tx, ty are the block's closed
    form with its mass centre at c = 0.1 m along the turned x: F_x = m (ẍ − c(θ̈ sin θ + θ̇²
    cos θ)), F_y = m (ÿ + c(θ̈ cos θ − θ̇² sin θ) + g), M_z = (J + m c²) θ̈ + m c (ÿ + g) cos θ −
    m c ẍ sin θ (derivatives by central differences of the exact motion, 1e-4)."""
    text = _model()
    with pytest.raises(ModelFileError, match="out of the sagittal plane"):
        read_osim_text(text, tmp_path, planar="strict")
    om = read_osim_text(text, tmp_path, planar="project")
    assert sorted(om.projection.held) == ["rx", "ry", "tz"]
    assert om.coordinates["rz"].motion == "rotational"
    assert om.coordinates["tx"].motion == "translational"
    mot, q = _motion(tmp_path)
    res = inverse_dynamics_from_ik(build_fccf_model(om), mot, None, lowpass_hz=None,
                                   time_range=(0.1, 0.9)).generalized_forces
    t = q["t"]
    d1 = {k: np.gradient(q[k], t) for k in ("rz", "tx", "ty")}
    d2 = {k: np.gradient(d1[k], t) for k in d1}
    c, g = 0.1, 9.81
    th = q["rz"]
    fx = M * (d2["tx"] - c * (d2["rz"] * np.sin(th) + d1["rz"] ** 2 * np.cos(th)))
    fy = M * (d2["ty"] + c * (d2["rz"] * np.cos(th) - d1["rz"] ** 2 * np.sin(th)) + g)
    mz = ((IZZ + M * c * c) * d2["rz"] + M * c * (d2["ty"] + g) * np.cos(th)
          - M * c * d2["tx"] * np.sin(th))
    tt = res["time"].to_numpy()
    for col, want in (("tx_force", fx), ("ty_force", fy), ("rz_moment", mz)):
        np.testing.assert_allclose(res[col].to_numpy(), np.interp(tt, t, want), rtol=0,
                                   atol=2e-3 * np.max(np.abs(want)))


def read_osim_text(text: str, tmp: Path, **kw):
    path = tmp / "free.osim"
    path.write_text(text)
    return read_osim(path, **kw)


@pytest.mark.opensim
def test_a_free_joint_is_opensims(tmp_path):
    """OpenSim's InverseDynamicsTool on the same model and planar motion (unfiltered): the
    package's rz, tx, ty generalized forces equal its columns to 1e-7 (and its rx, ry, tz columns
    are 0: nothing acts out of the plane)."""
    osim = pytest.importorskip("opensim")
    mot, _ = _motion(tmp_path)
    text = _model()
    import sys

    sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "benchmarks"))
    import opensim_reference

    model = tmp_path / "free_os.osim"
    model.write_text(text)
    os_id, _ = opensim_reference.inverse_dynamics_tool(osim, model, mot, tmp_path, "free_os",
                                                       time_range=(0.1, 0.9))
    ours = inverse_dynamics_from_ik(build_fccf_model(read_osim(model, planar="project")), mot,
                                    None, lowpass_hz=None, time_range=(0.1, 0.9)
                                    ).generalized_forces
    for col in ("rz_moment", "tx_force", "ty_force"):
        np.testing.assert_allclose(ours[col].to_numpy(), os_id[col].to_numpy(), rtol=0,
                                   atol=1e-7)
    for col in ("rx_moment", "ry_moment", "tz_force"):
        assert np.max(np.abs(os_id[col].to_numpy())) < 1e-9
