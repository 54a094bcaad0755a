"""A researcher's own OpenSim files (QA round 4): variants of the shipped gait10dof18musc files,
each either handled as OpenSim handles it or refused in one line naming the file and the
element. The references are the shipped files themselves (a variant must give the same numbers
as its equivalent) and OpenSim's documented semantics (``appliesForce``, ``locked``)."""

from __future__ import annotations

import shutil
import warnings
from pathlib import Path

import numpy as np
import pytest

from fccf.bodies.osim import (
    build_fccf_model,
    inverse_dynamics_from_ik,
    read_osim,
)
from fccf.exceptions import DataError
from musclealloc.exceptions import AllocationError, MuscleError
from musclealloc.muscles.osim import read_osim_muscles
from musclealloc.studies.osim_so import build_static_optimization

DATA = Path(__file__).resolve().parents[1] / "src" / "fccf" / "data" / "opensim_gait10dof18musc"
MODEL, IK, XML = "subject01_scaled.osim", "subject01_walk_IK.mot", "subject01_walk_grf.xml"
ACTS = "gait10dof_Reserve_Actuators.xml"


@pytest.fixture
def files(tmp_path: Path) -> Path:
    shutil.copytree(DATA, tmp_path / "d")
    return tmp_path / "d"


def _edit(path: Path, old: str, new: str, count: int = 1) -> None:
    text = path.read_text()
    assert text.count(old) >= count, old
    path.write_text(text.replace(old, new, count))


def test_grf_data_must_cover_the_frames(files: Path):
    """The GRF file cut to 0.6–1.8 s while the IK runs 0–2.5 s: refused, naming the xml, the
    data file and both spans (the splines had extrapolated: −1.06e9 N·m at the ankle at t = 0,
    in a run called complete); within the GRF's span the frames run."""
    grf = files / "subject01_walk_grf.mot"
    lines = grf.read_text().splitlines()
    head = next(k for k, ln in enumerate(lines) if ln.startswith("time"))
    rows = [ln for ln in lines[head + 1:] if 0.6 <= float(ln.split("\t")[0]) <= 1.8]
    lines = [f"nRows={len(rows)}" if ln.startswith("nRows=") else ln for ln in lines[:head + 1]]
    grf.write_text("\n".join(lines + rows) + "\n")
    with pytest.raises(DataError) as err:
        inverse_dynamics_from_ik(files / MODEL, files / IK, files / XML)
    msg = str(err.value)
    assert msg.startswith(f"{files / XML}: its data file {grf} covers 0.6 to 1.8 s, the inverse "
                          "dynamics' frames -5e-07 to 2.5 s")
    ok = inverse_dynamics_from_ik(files / MODEL, files / IK, files / XML, time_range=(0.7, 1.7))
    assert np.isfinite(ok.generalized_forces.to_numpy()).all()


def test_applies_force_false_turns_a_force_off(files: Path):
    """OpenSim 4 disables a component by ``appliesForce = false``: the left foot's GRF so
    disabled gives the generalized forces of the same force disabled by ``isDisabled`` (it had
    been applied); a muscle so disabled is not read (it had been used)."""
    alt = files / "alt.xml"
    text = (files / XML).read_text()
    k = text.index('<ExternalForce name="left">')
    j = text.index("<isDisabled>false</isDisabled>", k)
    end = j + len("<isDisabled>false</isDisabled>")
    (files / XML).write_text(text[:end] + "<appliesForce>false</appliesForce>" + text[end:])
    alt.write_text(text[:j] + "<isDisabled>true</isDisabled>" + text[end:])
    a = inverse_dynamics_from_ik(files / MODEL, files / IK, files / XML, time_range=(0.5, 0.7))
    b = inverse_dynamics_from_ik(files / MODEL, files / IK, alt, time_range=(0.5, 0.7))
    on = inverse_dynamics_from_ik(DATA / MODEL, DATA / IK, DATA / XML, time_range=(0.5, 0.7))
    np.testing.assert_array_equal(a.generalized_forces.to_numpy(), b.generalized_forces.to_numpy())
    assert np.abs(a.generalized_forces.to_numpy() - on.generalized_forces.to_numpy()).max() > 1.0
    _edit(files / MODEL, '<Millard2012EquilibriumMuscle name="soleus_r">',
          '<Millard2012EquilibriumMuscle name="soleus_r"><appliesForce>false</appliesForce>')
    names = [m.name for m in read_osim_muscles(build_fccf_model(read_osim(files / MODEL)))]
    assert "soleus_r" not in names and len(names) == 17


def test_a_locked_coordinate_that_the_ik_moves_is_said(files: Path):
    """``lumbar_extension`` locked: held at its default 0 (OpenSim's InverseDynamicsTool uses
    the IK values), and a warning says so with the IK column's span."""
    text = (files / MODEL).read_text()
    k = text.index('<Coordinate name="lumbar_extension"')
    j = text.index("<locked>false</locked>", k)
    (files / MODEL).write_text(text[:j] + "<locked>true</locked>" + text[j + 22:])
    with pytest.warns(UserWarning, match=r"coordinate 'lumbar_extension' is locked in model .*: "
                                         r"held at its default 0, while the IK file's column "
                                         r"spans -?[0-9.]+ to -?[0-9.]+ \(OpenSim's "
                                         "InverseDynamicsTool uses the IK values"):
        inverse_dynamics_from_ik(files / MODEL, files / IK, files / XML, time_range=(0.5, 0.6))


@pytest.mark.parametrize("filter_, cutoff", [("opensim", 0.0), ("opensim", 40.0),
                                              ("fccf", 40.0)])
def test_a_cutoff_beyond_the_data_is_refused(filter_: str, cutoff: float):
    """The IK at 60 Hz: 0 Hz and 40 Hz (above Nyquist, 30 Hz) are refused for OpenSim's filter
    as for the package's (OpenSim's had run: 5156 N at the pelvis, 167 N at 6 Hz); a negative
    cut-off is OpenSim's "no filtering"."""
    with pytest.raises(DataError) as err:
        inverse_dynamics_from_ik(DATA / MODEL, DATA / IK, DATA / XML, lowpass_hz=cutoff,
                                 filter=filter_, time_range=(0.5, 0.6))
    assert f"lowpass_hz = {cutoff!r} Hz must be between 0 and the IK data's Nyquist frequency 30" \
        in str(err.value)
    a = inverse_dynamics_from_ik(DATA / MODEL, DATA / IK, DATA / XML, lowpass_hz=-1.0,
                                 time_range=(0.5, 0.6))
    b = inverse_dynamics_from_ik(DATA / MODEL, DATA / IK, DATA / XML, lowpass_hz=None,
                                 time_range=(0.5, 0.6))
    np.testing.assert_array_equal(a.generalized_forces.to_numpy(), b.generalized_forces.to_numpy())


def test_an_actuator_named_like_a_muscle_is_refused(files: Path):
    """The knee reserve renamed ``soleus_r``: refused (the outputs had held one ``soleus_r``
    column, the reserve's, and lost the muscle's activations)."""
    _edit(files / ACTS, '<CoordinateActuator name="knee_angle_r_reserve">',
          '<CoordinateActuator name="soleus_r">')
    with pytest.raises(MuscleError) as err:
        build_static_optimization(files / MODEL, files / IK, files / XML, files / ACTS,
                                  time_range=(0.5, 0.6))
    assert str(err.value).startswith(f"{files / ACTS}: actuator 'soleus_r' has the name of a "
                                     "muscle of the model ")


def test_read_osims_result_is_named(files: Path):
    model = read_osim(files / MODEL)
    with pytest.raises(DataError, match=r"takes the \.osim path or build_fccf_model\(\.\.\.\)'s "
                                        r"result, not read_osim\(\.\.\.\)'s"):
        inverse_dynamics_from_ik(model, files / IK, files / XML)
    with pytest.raises(AllocationError, match="pass build_fccf_model"):
        build_static_optimization(model, files / IK, files / XML, files / ACTS)


def test_unmodelled_force_set_components_are_said(files: Path):
    """A SpringGeneralizedForce on the knee in the model's ForceSet: the inverse dynamics
    applies no spring, and says so (OpenSim's tool applies it: up to 121 N·m); the shipped model,
    all muscles, says nothing."""
    spring = ('<SpringGeneralizedForce name="knee_spring"><coordinate>knee_angle_r</coordinate>'
              '<stiffness>100</stiffness><rest_length>0</rest_length><viscosity>0</viscosity>'
              '</SpringGeneralizedForce>')
    text = (files / MODEL).read_text()
    k = text.index("<ForceSet")
    j = text.index("<objects>", k) + len("<objects>")
    (files / MODEL).write_text(text[:j] + spring + text[j:])
    with pytest.warns(UserWarning, match=r"the ForceSet's SpringGeneralizedForce 'knee_spring' "
                                         r"is not modelled"):
        inverse_dynamics_from_ik(files / MODEL, files / IK, files / XML, time_range=(0.5, 0.6))
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        inverse_dynamics_from_ik(DATA / MODEL, DATA / IK, DATA / XML, time_range=(0.5, 0.6))


def test_no_frame_solved_has_no_objective_total():
    """No actuators: the pelvis rows, which no muscle spans, cannot be balanced, so every Σa³
    frame is infeasible; its summary's objective_total is None (it had been 0.0)."""
    from musclealloc.studies import run
    from musclealloc.studies.osim import OsimStudy

    r = run(OsimStudy(model_file=str(DATA / MODEL), ik_file=str(DATA / IK),
                      external_loads_file=str(DATA / XML), actuators_file=None,
                      time_range_s=(0.5, 0.6)))
    cubic = r.summary["allocations"]["cubic__NATIVE"]
    assert cubic["frames_by_status"] == {"infeasible": 7}
    assert cubic["objective_total"] is None
