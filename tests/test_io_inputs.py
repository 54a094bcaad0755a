"""Input files read more faithfully: missing marker cells in the sagittal projection
(``MarkerData.sagittal``) and the checks of an IK ``.mot`` read by ``fccf.bodies.modelik``.

Files are built in ``tmp_path`` from the package's shipped data: the OpenSim subject01 walk
(``fccf/data/opensim_gait10dof18musc``) and Winter's (2009) trial written out as a ``.trc`` and a
GRF ``.mot`` by ``tests/gait_synth.py``'s writers.
"""

from __future__ import annotations

import math
import re
from pathlib import Path

import gait_synth as gs
import numpy as np
import pytest
from scipy.interpolate import CubicSpline

from fccf.bodies.modelik import ModelKinematics, coordinates_from_ik_mot
from fccf.bodies.osim import inverse_dynamics_from_ik
from fccf.exceptions import DataError
from fccf.motion.io import read_trc, write_sto
from fccf.motion.trials import load_trial, load_winter_trial

DATA = Path(__file__).resolve().parents[1] / "src" / "fccf" / "data" / "opensim_gait10dof18musc"
TESTDATA = Path(__file__).parent / "data"
WALK_TRC = DATA / "subject01_walk.trc"
MODEL, IK, XML = (DATA / "subject01_scaled.osim", DATA / "subject01_walk_IK.mot",
                  DATA / "subject01_walk_grf.xml")
IK_LABEL_LINE = 11  # the shipped IK files: labels on line 11, rows from line 12
TRC_FIRST_ROW_LINE = 7  # .trc: 5 header lines, a blank line, then the rows
GAP_FRAME = 40  # 0-based row of the one-cell gaps in Winter's trial (t = 0.572 s)


_lines, _with_cell, _write = gs.file_lines, gs.with_cell, gs.write_lines


def _trc_column(path: Path, marker: str, axis: str) -> int:
    """0-based column of ``marker``'s ``axis`` in the rows: line 4 names a marker above its X."""
    return _lines(path)[3].split("\t").index(marker) + "XYZ".index(axis)


# --------------------------------------------------- 1: a missing cell blanks what uses it only


@pytest.mark.parametrize("marker", ["R.Heel", "L.ASIS"])
def test_missing_z_cell_leaves_the_sagittal_view_bit_identical(tmp_path, marker):
    """The sagittal view (X forward, Y up, as load_trial's default for OpenSim trials) does not
    use Z: without one Z cell it is the complete file's, to the bit."""
    frame = 20
    path = _write(tmp_path / "no_z.trc", _with_cell(
        _lines(WALK_TRC), TRC_FIRST_ROW_LINE + frame, _trc_column(WALK_TRC, marker, "Z"), ""))
    full, gap = read_trc(WALK_TRC), read_trc(path)
    assert math.isnan(gap.marker(marker)[frame, 2])
    assert np.isfinite(full.marker(marker)).all()
    a, b = full.sagittal(), gap.sagittal()
    assert a.keys() == b.keys()
    for name in a:
        assert a[name].tobytes() == b[name].tobytes(), name
    # in file units too; the complete file is the matrix product of its X and Y columns
    assert full.sagittal(in_metres=False)[marker].tobytes() == (
        gap.sagittal(in_metres=False)[marker].tobytes())
    np.testing.assert_array_equal(a[marker], full.marker(marker)[:, :2] * 0.001)


def test_missing_x_cell_blanks_the_forward_coordinate_only(tmp_path):
    """Forward = X, up = Y: X is used by the forward coordinate alone, so that one is NaN at the
    frame and the measured up coordinate (the file's Y cell, in m) is kept."""
    frame, marker = 20, "R.Heel"
    col = _trc_column(WALK_TRC, marker, "X")
    path = _write(tmp_path / "no_x.trc", _with_cell(
        _lines(WALK_TRC), TRC_FIRST_ROW_LINE + frame, col, ""))
    y_text = _lines(WALK_TRC)[TRC_FIRST_ROW_LINE + frame - 1].split("\t")[col + 1]
    full, gap = read_trc(WALK_TRC), read_trc(path)
    sag, ref = gap.sagittal()[marker], full.sagittal()[marker]
    assert math.isnan(sag[frame, 0])
    assert sag[frame, 1] == float(y_text) * 0.001 == ref[frame, 1]
    keep = np.arange(gap.n_frames) != frame
    assert sag[keep].tobytes() == ref[keep].tobytes()
    # a projection that uses X for "up" (a Z-up lab's file read with up="X") blanks that one
    turned = gap.sagittal(forward="Z", up="X")[marker]
    assert math.isnan(turned[frame, 1]) and turned[frame, 0] == full.sagittal(
        forward="Z", up="X")[marker][frame, 0]
    # and a signed axis ("-Z" forward) keeps the sign with a gap elsewhere in the row
    back = gap.sagittal(forward="-Z", up="Y")[marker]
    assert back[frame, 0] == -full.marker(marker)[frame, 2] * 0.001
    assert back[frame, 1] == ref[frame, 1]


@pytest.fixture(scope="module")
def winter_files(tmp_path_factory) -> Path:
    """Winter's trial as walk.trc (mm, Z = a constant 100 mm per marker) and walk_grf.mot, and
    the trc with the knee's Z cell, X cell or both Y and Z cells of GAP_FRAME empty."""
    d = tmp_path_factory.mktemp("io_inputs")
    w = load_winter_trial()
    gs.write_trc(d / "walk.trc", w.time, w.markers, rate_hz=w.rate_hz,
                 z_mm={m: 100.0 for m in w.markers})
    gs.write_winter_grf(d / "walk_grf.mot", w)
    lines = _lines(d / "walk.trc")
    x_col = 2 + 3 * list(w.markers).index("knee")  # Frame#, Time, then X Y Z per marker
    line_no = TRC_FIRST_ROW_LINE + GAP_FRAME
    assert lines[line_no - 1].split("\t")[0] == str(GAP_FRAME + 1)
    _write(d / "no_z.trc", _with_cell(lines, line_no, x_col + 2, ""))
    _write(d / "no_x.trc", _with_cell(lines, line_no, x_col, ""))
    _write(d / "no_yz.trc", _with_cell(_with_cell(lines, line_no, x_col + 1, ""),
                                       line_no, x_col + 2, ""))
    return d


def _trial(d: Path, trc: str):
    return load_trial(markers_path=d / trc, grf_path=d / "walk_grf.mot")


def test_load_trial_fills_nothing_for_a_missing_z(winter_files):
    clean, gap = _trial(winter_files, "walk.trc"), _trial(winter_files, "no_z.trc")
    assert gap.notices == () == clean.notices
    for name, values in clean.markers.items():
        assert gap.markers[name].tobytes() == values.tobytes(), name


def test_load_trial_fills_and_names_only_the_forward_coordinate(winter_files):
    d = winter_files
    clean, gap = _trial(d, "walk.trc"), _trial(d, "no_x.trc")
    (notice,) = gap.notices
    assert notice == {"kind": "gap_fill", "message": (
        f"marker 'knee': file coordinate X missing at frame {GAP_FRAME} (0-based, t = 0.572 s) "
        f"of {d / 'no_x.trc'}; its sagittal forward coordinate filled there by a not-a-knot "
        "cubic spline through the coordinate's valid frames (fccf.motion.signal.fill_gaps; gaps "
        "up to max_gap_frames=10 frames are filled, longer ones refused)")}
    knee, ref = gap.markers["knee"], clean.markers["knee"]
    # up: the file's Y as measured; forward: scipy's not-a-knot spline through the other frames
    assert knee[GAP_FRAME, 1] == ref[GAP_FRAME, 1]
    keep = np.arange(len(ref)) != GAP_FRAME
    spline = CubicSpline(np.flatnonzero(keep), ref[keep, 0])(GAP_FRAME)
    assert knee[GAP_FRAME, 0] == pytest.approx(float(spline), abs=1e-12)
    assert 1e-4 < abs(knee[GAP_FRAME, 0] - ref[GAP_FRAME, 0]) < 1e-2  # a real fill
    assert knee[keep].tobytes() == ref[keep].tobytes()
    for name, values in clean.markers.items():
        if name != "knee":
            assert gap.markers[name].tobytes() == values.tobytes(), name


def test_load_trial_with_y_and_z_missing_fills_up_only(winter_files):
    d = winter_files
    clean, gap = _trial(d, "walk.trc"), _trial(d, "no_yz.trc")
    (notice,) = gap.notices
    # (the notice names the file axis the filled coordinate is made of: Y for up, not the
    # lateral Z the sagittal view does not use)
    assert notice["message"].startswith(
        f"marker 'knee': file coordinate Y missing at frame {GAP_FRAME} (0-based, "
        f"t = 0.572 s) of {d / 'no_yz.trc'}; its sagittal up coordinate filled there by ")
    assert gap.markers["knee"][GAP_FRAME, 0] == clean.markers["knee"][GAP_FRAME, 0]
    assert gap.markers["knee"][GAP_FRAME, 1] != clean.markers["knee"][GAP_FRAME, 1]


# ------------------------------------------------ 2: the IK .mot checks in fccf.bodies.modelik


@pytest.fixture(scope="module")
def mk() -> ModelKinematics:
    return ModelKinematics.from_osim(MODEL)


def _ik_column(label: str) -> int:
    return [c.strip() for c in _lines(IK)[IK_LABEL_LINE - 1].split("\t")].index(label)


def test_nan_in_an_ik_coordinate_names_file_column_and_line(tmp_path, mk):
    ik = _write(tmp_path / "ik_nan.mot", _with_cell(_lines(IK), 57, _ik_column("knee_angle_r"),
                                                    "NaN"))
    with pytest.raises(DataError) as err:
        coordinates_from_ik_mot(ik, mk)
    msg = str(err.value)
    assert msg == f"{ik}: column knee_angle_r is not finite (nan) at line 57 (t = 0.75 s)"
    # the message of the osim inverse dynamics on the same file (the same check)
    with pytest.raises(DataError) as err_id:
        inverse_dynamics_from_ik(mk.fccf, ik, XML)
    assert str(err_id.value) == msg


def test_inf_in_an_ik_translation_counts_the_rows(tmp_path, mk):
    lines = _lines(IK)
    for line_no in (30, 31):
        lines = _with_cell(lines, line_no, _ik_column("pelvis_ty"), "-inf")
    ik = _write(tmp_path / "ik_inf.mot", lines)
    with pytest.raises(DataError, match=re.escape(
            f"{ik}: column pelvis_ty is not finite (-inf) at line 30 (t = 0.3 s) and 1 more "
            "rows")):
        coordinates_from_ik_mot(ik, mk)


def test_ik_in_degrees_labelled_radians_is_refused(tmp_path, mk):
    ik = _write(tmp_path / "ik_rad.mot",
                [ln.replace("inDegrees=yes", "inDegrees=no") for ln in _lines(IK)])
    with pytest.raises(DataError) as err:
        coordinates_from_ik_mot(ik, mk)
    msg = str(err.value)
    assert "\n" not in msg
    # the largest |value| of a rotational column: knee_angle_r -69.3709 deg on line 104
    assert msg == (f"{ik}: rotational coordinate 'knee_angle_r' is -69.3709 at line 104 "
                   "(t = 1.53333 s), beyond ±2π rad: the values look like degrees but the "
                   "header says inDegrees=no; if they are degrees, write inDegrees=yes in the "
                   "header")
    no_header = _write(tmp_path / "ik_none.mot",
                       [ln for ln in _lines(IK) if "inDegrees" not in ln])
    with pytest.raises(DataError, match=r"'knee_angle_r' .* the header says no inDegrees "
                                        r"\(rad assumed\)"):
        coordinates_from_ik_mot(no_header, mk)


def _expected(path: Path) -> tuple[np.ndarray, dict[str, np.ndarray]]:
    """The file's numbers by numpy's text reader; the model's two translations (pelvis_tx,
    pelvis_ty) as they are, the rotations from degrees to rad (the files say inDegrees=yes)."""
    lines = _lines(path)
    labels = [c.strip() for c in lines[IK_LABEL_LINE - 1].split("\t")]
    rows = np.loadtxt(path, skiprows=IK_LABEL_LINE, ndmin=2)
    vals = {c: rows[:, j] if c in ("pelvis_tx", "pelvis_ty") else np.deg2rad(rows[:, j])
            for j, c in enumerate(labels) if c != "time"}
    return rows[:, 0], vals


@pytest.mark.parametrize("path", [IK, TESTDATA / "subject01_walk_IK_30rows.mot"],
                         ids=lambda p: p.name)
def test_shipped_ik_files_read_as_before(path, mk):
    assert "inDegrees=yes" in _lines(path)
    t, q = coordinates_from_ik_mot(path, mk)
    t_ref, q_ref = _expected(path)
    assert t.tobytes() == t_ref.tobytes()
    assert sorted(q) == sorted(mk.free_coordinates) == sorted(q_ref)
    for c in q:
        assert q[c].tobytes() == q_ref[c].tobytes(), c
    # 151 rows at 60 Hz from 0 s (the excerpt: its first 30)
    assert len(t) == (151 if path == IK else 30) and t[0] == 0.0
    assert t[-1] == pytest.approx((len(t) - 1) / 60.0, abs=1e-8)


def test_ik_file_in_radians_passes(tmp_path, mk):
    """The shipped file converted to rad under inDegrees=no: accepted (|angle| <= 1.21 rad),
    the same coordinates to the file's 1e-12 rounding."""
    t, q = coordinates_from_ik_mot(IK, mk)
    assert max(np.abs(q[c]).max() for c in q if c not in ("pelvis_tx", "pelvis_ty")) < 1.25
    path = write_sto(tmp_path / "ik_rad.mot", {"time": t, **q}, in_degrees=False)
    t2, q2 = coordinates_from_ik_mot(path, mk)
    np.testing.assert_array_equal(t2, t)
    for c in q:
        np.testing.assert_allclose(q2[c], q[c], rtol=1e-12, atol=1e-12, err_msg=c)


def test_an_infinite_cell_is_missing_only_in_the_coordinate_that_uses_it():
    """A marker at (1, 2, 3) mm in frames 0 and 2; frame 1 has an infinite lateral Z (unused by
    the X-forward, Y-up view: the sagittal point is as measured, it had been NaN, NaN from
    inf × 0) and frame 2 an infinite X (forward NaN, up as measured)."""
    from fccf.motion.io import MarkerData

    pos = np.array([[1.0, 2.0, 3.0], [1.0, 2.0, np.inf], [-np.inf, 2.0, 3.0]])
    data = MarkerData(time=np.array([0.0, 0.01, 0.02]), positions={"m": pos}, units="mm",
                      rate_hz=100.0, frame_numbers=np.arange(1, 4))
    got = data.sagittal(forward="X", up="Y")["m"]
    np.testing.assert_array_equal(got[:2], [[0.001, 0.002], [0.001, 0.002]])
    assert np.isnan(got[2, 0]) and got[2, 1] == 0.002
