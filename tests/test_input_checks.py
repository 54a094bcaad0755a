"""Input checks at the file readers: each bad file gives one clear ``DataError`` naming the file,
the column and the line; the shipped good files still read, to the same numbers.

* a ``.trc`` whose ``DataRate`` disagrees with its Time column (:func:`fccf.motion.io.read_trc`);
* a ``.mot``/``.sto`` whose ``time`` does not increase (two times swapped, one repeated) or is not
  finite (:func:`fccf.motion.io.read_storage`, :func:`~fccf.motion.io.read_mot`,
  :func:`~fccf.motion.io.read_grf_mot`);
* a NaN in an IK coordinate or in a GRF column of the ExternalLoads, and an IK file in rad whose
  rotational values are degrees (:func:`fccf.bodies.osim.inverse_dynamics_from_ik`, the osim
  ID/SO studies).

The bad files are the package's shipped OpenSim subject01 files (``src/fccf/data``) with one
cell or header field changed, written to ``tmp_path``.
"""

from __future__ import annotations

import math
import re
import shutil
from pathlib import Path

import gait_synth as gs
import numpy as np
import pandas as pd
import pytest

from fccf.bodies import osim as osim_mod
from fccf.bodies.osim import build_fccf_model, inverse_dynamics_from_ik, read_osim
from fccf.exceptions import DataError
from fccf.motion.io import read_grf_mot, read_mot, read_storage, read_trc, write_sto

DATA = Path(__file__).resolve().parents[1] / "src" / "fccf" / "data" / "opensim_gait10dof18musc"
TESTDATA = Path(__file__).parent / "data"
MODEL, IK = DATA / "subject01_scaled.osim", DATA / "subject01_walk_IK.mot"
GRF, XML = DATA / "subject01_walk_grf.mot", DATA / "subject01_walk_grf.xml"
WALK_TRC = DATA / "subject01_walk.trc"
SHIPPED_TRC = [DATA / "subject01_walk.trc", DATA / "subject01_static.trc",
               TESTDATA / "subject01_walk_30frames.trc"]
SHIPPED_MOT = [IK, GRF, TESTDATA / "subject01_walk_IK_30rows.mot",
               TESTDATA / "subject01_walk_grf_300rows.mot",
               TESTDATA / "opensim" / "osim_synthetic_ik.mot",
               TESTDATA / "opensim" / "osim_synthetic_loads.mot"]

# the shipped files' layout: IK labels on line 11 (rows from line 12), GRF labels on line 7
IK_FIRST_ROW_LINE, GRF_FIRST_ROW_LINE = 12, 8


_lines, _with_cell, _write = gs.file_lines, gs.with_cell, gs.write_lines


def _label_index(path: Path, label: str, labels_line: int) -> int:
    cells = [c.strip() for c in _lines(path)[labels_line - 1].split("\t")]
    return cells.index(label)


@pytest.fixture(scope="module")
def fm():
    return build_fccf_model(read_osim(MODEL))


# ------------------------------------------------------------- 1: .trc DataRate vs the times


def _trc_with_rate(tmp_path: Path, rate: str, name: str = "walk.trc") -> Path:
    lines = _lines(WALK_TRC)
    cells = lines[2].split("\t")
    assert cells[0] == "60.00"  # DataRate, line 3
    cells[0] = rate
    lines[2] = "\t".join(cells)
    return _write(tmp_path / name, lines)


def test_trc_rate_disagreeing_with_the_times_is_an_error(tmp_path):
    path = _trc_with_rate(tmp_path, "120")
    with pytest.raises(DataError) as err:
        read_trc(path)
    msg = str(err.value)
    assert "\n" not in msg
    assert msg.startswith(f"{path}, line 3: header DataRate=120 Hz but the Time column gives 60 Hz")
    assert "151 rows over 2.5 s" in msg


def test_trc_rate_of_times_at_70_hz_under_a_120_hz_header(tmp_path):
    """The QA case: times at 1.5 s / 105 steps (69.95 Hz) under DataRate 120."""
    lines = _lines(WALK_TRC)[:5 + 1 + 106]
    for k in range(106):
        lines = _with_cell(lines, 7 + k, 1, f"{k * 1.5 / 105:.6f}")
    lines = _with_cell(_with_cell(lines, 3, 0, "120"), 3, 2, "106")
    path = _write(tmp_path / "rate120.trc", lines)
    with pytest.raises(DataError, match=re.escape(
            f"{path}, line 3: header DataRate=120 Hz but the Time column gives 70 Hz")):
        read_trc(path)


def test_trc_rate_within_one_percent_reads_the_same_numbers(tmp_path):
    good = read_trc(WALK_TRC)
    near = read_trc(_trc_with_rate(tmp_path, "60.5"))  # 0.83 % off: times rounded in a file
    assert near.rate_hz == 60.5
    np.testing.assert_array_equal(near.time, good.time)
    for name in good.names:
        np.testing.assert_array_equal(near.positions[name], good.positions[name])
    with pytest.raises(DataError, match="DataRate=60.7 Hz"):  # 1.2 % off
        read_trc(_trc_with_rate(tmp_path, "60.7", "off.trc"))


def test_trc_rate_not_checked_with_one_row(tmp_path):
    lines = _with_cell(_with_cell(_lines(WALK_TRC)[:7], 3, 0, "120"), 3, 2, "1")
    one = read_trc(_write(tmp_path / "one.trc", lines))
    assert one.n_frames == 1 and one.rate_hz == 120.0


@pytest.mark.parametrize("path", SHIPPED_TRC, ids=lambda p: p.name)
def test_shipped_trc_files_read_as_their_text(path):
    data = read_trc(path)
    rows = pd.read_csv(path, sep="\t", skiprows=6, header=None).to_numpy(float)
    rows = rows[:, : 2 + 3 * len(data.names)]
    np.testing.assert_array_equal(data.time, rows[:, 1])
    for k, name in enumerate(data.names):
        np.testing.assert_array_equal(data.positions[name], rows[:, 2 + 3 * k: 5 + 3 * k])
    t = data.time
    assert abs(data.rate_hz - (len(t) - 1) / (t[-1] - t[0])) <= 0.01 * data.rate_hz


# ------------------------------------------------------- 2: .mot / .sto time not increasing


def _grf_with_times(tmp_path: Path, changes: dict[int, str], name: str = "grf.mot") -> Path:
    lines = _lines(GRF)
    for line_no, text in changes.items():
        lines = _with_cell(lines, line_no, 0, text)
    return _write(tmp_path / name, lines)


def _time_cell(path: Path, line_no: int) -> str:
    return _lines(path)[line_no - 1].split("\t")[0]


def test_grf_with_two_times_swapped_names_the_line(tmp_path):
    a, b = 100, 101
    path = _grf_with_times(tmp_path, {a: _time_cell(GRF, b), b: _time_cell(GRF, a)})
    expected = f"{path}, line {b}: time does not increase"
    for reader in (read_grf_mot, read_mot, read_storage):
        with pytest.raises(DataError) as err:
            reader(path)
        assert str(err.value).startswith(expected), str(err.value)
        assert "\n" not in str(err.value)


def test_grf_with_a_repeated_time_names_the_line(tmp_path):
    t = _time_cell(GRF, 299)
    path = _grf_with_times(tmp_path, {300: t})
    with pytest.raises(DataError, match=re.escape(
            f"{path}, line 300: time does not increase (t = {float(t)!r} s after "
            f"{float(t)!r} s)")):
        read_grf_mot(path, plate=1)


def test_storage_time_not_finite_names_the_line(tmp_path):
    path = _grf_with_times(tmp_path, {GRF_FIRST_ROW_LINE + 9: "NaN"})
    with pytest.raises(DataError, match=re.escape(
            f"{path}, line {GRF_FIRST_ROW_LINE + 9}: time is not finite (nan)")):
        read_storage(path)


def test_storage_time_line_counts_blank_lines_and_crlf(tmp_path):
    """The line is the file's own: blank lines among the rows and CRLF line ends (the parsers
    that are not the fast one) keep the count."""
    lines = _lines(GRF)[:40]
    assert lines[2].startswith("nRows=")
    lines[2] = "nRows=33"
    lines = _with_cell(lines, 30, 0, _time_cell(GRF, 29))
    lines[20:20] = ["", ""]  # line 30 becomes line 32
    path = tmp_path / "blank.mot"
    path.write_bytes("\r\n".join(lines).encode())
    with pytest.raises(DataError, match=re.escape(f"{path}, line 32: time does not increase")):
        read_mot(path)


@pytest.mark.parametrize("path", SHIPPED_MOT, ids=lambda p: p.name)
def test_shipped_storage_files_read_as_their_text(path):
    st = read_storage(path)
    head = _lines(path)
    start = next(i for i, ln in enumerate(head) if ln.strip().lower() == "endheader") + 2
    rows = np.loadtxt(path, skiprows=start, ndmin=2)
    np.testing.assert_array_equal(st.data, rows)
    np.testing.assert_array_equal(read_mot(path).to_numpy(), rows)
    assert st.line_of(0) == start + 1 and st.line_of(len(rows) - 1) == start + len(rows)


# ------------------------------------------------------------- 3: NaN in the osim ID inputs


def test_nan_in_the_ik_names_file_column_and_line(tmp_path, fm):
    j = _label_index(IK, "knee_angle_r", IK_FIRST_ROW_LINE - 1)
    line_no = IK_FIRST_ROW_LINE + 45  # t = 0.75 s
    ik = _write(tmp_path / "ik_nan.mot", _with_cell(_lines(IK), line_no, j, "NaN"))
    with pytest.raises(DataError) as err:
        inverse_dynamics_from_ik(fm, ik, XML)
    assert str(err.value) == (f"{ik}: column knee_angle_r is not finite (nan) at line 57 "
                              "(t = 0.75 s)")


def test_nan_in_the_grf_of_the_external_loads_names_file_column_and_line(tmp_path, fm):
    j = _label_index(GRF, "ground_force_vy", GRF_FIRST_ROW_LINE - 1)
    grf = _write(tmp_path / "grf_nan.mot", _with_cell(_lines(GRF), 307, j, "NaN"))
    xml = tmp_path / "grf_nan.xml"
    xml.write_text(XML.read_text().replace("<datafile>subject01_walk_grf.mot",
                                           "<datafile>grf_nan.mot", 1))
    with pytest.raises(DataError) as err:
        inverse_dynamics_from_ik(fm, IK, xml)
    msg = str(err.value)
    assert msg == (f"{grf}: column ground_force_vy is not finite (nan) at line 307 "
                   f"(t = 0.4983 s), a column of the ExternalLoads {xml}")


def test_inf_in_a_grf_column_counts_the_rows(tmp_path, fm):
    j = _label_index(GRF, "1_ground_force_px", GRF_FIRST_ROW_LINE - 1)
    lines = _lines(GRF)
    for line_no in (500, 501, 900):
        lines = _with_cell(lines, line_no, j, "inf")
    _write(tmp_path / "subject01_walk_grf.mot", lines)
    shutil.copy(XML, tmp_path / "grf.xml")
    with pytest.raises(DataError, match=r"subject01_walk_grf.mot: column 1_ground_force_px is "
                                        r"not finite \(inf\) at line 500 \(t = [\d.]+ s\) and 2 "
                                        r"more rows"):
        inverse_dynamics_from_ik(fm, IK, tmp_path / "grf.xml")


def test_repeated_time_in_the_ik_names_the_line(tmp_path, fm):
    lines = _lines(IK)
    line_no = IK_FIRST_ROW_LINE + 50
    ik = _write(tmp_path / "ik_dup.mot",
                _with_cell(lines, line_no, 0, lines[line_no - 2].split("\t")[0]))
    with pytest.raises(DataError, match=re.escape(
            f"{ik}, line {line_no}: time does not increase (t = 0.81666667 s after "
            "0.81666667 s)")):
        inverse_dynamics_from_ik(fm, ik, XML)


def test_static_optimisation_build_gives_the_same_error(tmp_path, fm):
    from musclealloc.studies.osim_so import build_static_optimization

    j = _label_index(IK, "knee_angle_r", IK_FIRST_ROW_LINE - 1)
    ik = _write(tmp_path / "ik_nan.mot", _with_cell(_lines(IK), 57, j, "NaN"))
    with pytest.raises(DataError, match=re.escape(
            f"{ik}: column knee_angle_r is not finite (nan) at line 57 (t = 0.75 s)")):
        build_static_optimization(fm, ik, XML, DATA / "gait10dof_Reserve_Actuators.xml",
                                  mode="opensim")


# ------------------------------------------------------- 4: degrees under inDegrees=no


def test_ik_in_degrees_labelled_radians_is_refused(tmp_path, fm):
    ik = _write(tmp_path / "ik_rad.mot",
                [ln.replace("inDegrees=yes", "inDegrees=no") for ln in _lines(IK)])
    with pytest.raises(DataError) as err:
        inverse_dynamics_from_ik(fm, ik, XML)
    msg = str(err.value)
    assert "\n" not in msg
    assert msg.startswith(f"{ik}: rotational coordinate 'knee_angle_r' is -69.3709 at line 104 "
                          "(t = 1.53333 s), beyond ±2π rad")
    assert msg.endswith("the header says inDegrees=no; if they are degrees, write inDegrees=yes "
                        "in the header")


def test_ik_without_in_degrees_header_is_refused_when_in_degrees(tmp_path, fm):
    ik = _write(tmp_path / "ik.mot", [ln for ln in _lines(IK) if "inDegrees" not in ln])
    with pytest.raises(DataError, match=r"'knee_angle_r' .* the header says no inDegrees "
                                        r"\(rad assumed\)"):
        inverse_dynamics_from_ik(fm, ik, XML)


def test_ik_in_radians_passes_and_equals_the_degrees_file(tmp_path, fm):
    """The shipped file converted to rad (translations unchanged): accepted, the same ID to
    round-off; the gait angles stay far inside ±2π (largest 1.21 rad, knee flexion)."""
    deg = read_mot(IK)
    rot = [c for c in deg.columns if c != "time" and fm.osim.coordinates[c].motion == "rotational"]
    rad = deg.copy()
    rad[rot] = np.deg2rad(deg[rot].to_numpy())
    assert np.abs(rad[rot].to_numpy()).max() < 0.2 * 2 * math.pi
    path = write_sto(tmp_path / "ik_rad.mot", rad, in_degrees=False)
    a = inverse_dynamics_from_ik(fm, IK, XML).generalized_forces.to_numpy()
    b = inverse_dynamics_from_ik(fm, path, XML).generalized_forces.to_numpy()
    np.testing.assert_allclose(b, a, rtol=0, atol=1e-7 * np.abs(a).max())


def test_ik_in_radians_labelled_degrees_is_warned_about(tmp_path, fm):
    """The same file in rad under ``inDegrees=yes``: every angle is read as degrees (the walk
    becomes a near-rigid posture, as OpenSim would read it too); every rotational coordinate
    within ±π as written (largest |knee_angle_r| 1.211) is warned about, naming the file (it
    had been taken silently); the shipped degrees file is not."""
    deg = read_mot(IK)
    rot = [c for c in deg.columns if c != "time" and fm.osim.coordinates[c].motion == "rotational"]
    rad = deg.copy()
    rad[rot] = np.deg2rad(deg[rot].to_numpy())
    path = write_sto(tmp_path / "ik_rad_says_deg.mot", rad, in_degrees=True)
    with pytest.warns(UserWarning, match=re.escape(
            f"{path}: the header says inDegrees=yes but every rotational coordinate stays within "
            "±π as written (the largest, 'knee_angle_r', -1.211): if the values are radians, "
            "write inDegrees=no")):
        inverse_dynamics_from_ik(fm, path, XML)
    import warnings

    with warnings.catch_warnings():
        warnings.simplefilter("error")
        inverse_dynamics_from_ik(fm, IK, XML)


@pytest.mark.parametrize("rows", [0, 1])
def test_an_ik_of_fewer_than_two_rows_is_named(tmp_path, fm, rows):
    """The shipped IK cut to 0 or 1 data rows (nRows corrected): one line naming the file and
    the count (numpy's "zero-size array to reduction operation" or an IndexError had said it)."""
    deg = read_mot(IK)
    path = write_sto(tmp_path / f"ik_{rows}.mot", deg.iloc[:rows], in_degrees=True)
    text = f"{path}: {rows} data row{'s' * (rows != 1)}: inverse dynamics needs a motion of at " \
           "least 2 rows"
    with pytest.raises(DataError, match=re.escape(text)):
        inverse_dynamics_from_ik(fm, path, XML)


def test_translations_are_not_checked_as_angles(tmp_path):
    """A pendulum on a slider: the translation reaches 10 m (in rad, no inDegrees) and is
    accepted; the rotation at 10 rad is not."""
    osim = osim_mod.parse_osim('''<OpenSimDocument Version="40000"><Model name="slider">
      <gravity>0 -9.81 0</gravity>
      <BodySet><objects><Body name="rod"><mass>2</mass><mass_center>0 -0.5 0</mass_center>
        <inertia>0 0 0 0 0 0</inertia></Body></objects></BodySet>
      <JointSet><objects><PlanarJoint name="slide">
        <socket_parent_frame>ground_offset</socket_parent_frame>
        <socket_child_frame>rod_offset</socket_child_frame>
        <coordinates><Coordinate name="rz"/><Coordinate name="tx"/><Coordinate name="ty"/>
        </coordinates>
        <frames>
          <PhysicalOffsetFrame name="ground_offset"><socket_parent>/ground</socket_parent>
          </PhysicalOffsetFrame>
          <PhysicalOffsetFrame name="rod_offset"><socket_parent>/bodyset/rod</socket_parent>
          </PhysicalOffsetFrame>
        </frames></PlanarJoint></objects></JointSet>
    </Model></OpenSimDocument>''', source="slider.osim")
    fm = build_fccf_model(osim)
    motions = [osim.coordinates[c].motion for c in ("rz", "tx", "ty")]
    assert motions == ["rotational", "translational", "translational"]
    t = np.linspace(0.0, 0.1, 11)
    good = write_sto(tmp_path / "good.mot", {"time": t, "rz": np.full(11, 0.5),
                                             "tx": np.linspace(0, 10, 11), "ty": np.zeros(11)})
    res = inverse_dynamics_from_ik(fm, good, lowpass_hz=None, filter="fccf")
    assert np.isfinite(res.generalized_forces.to_numpy()).all()
    bad = write_sto(tmp_path / "bad.mot", {"time": t, "rz": np.full(11, 10.0),
                                           "tx": np.zeros(11), "ty": np.zeros(11)})
    with pytest.raises(DataError, match=re.escape(
            f"{bad}: rotational coordinate 'rz' is 10 at line 8 (t = 0 s)")):
        inverse_dynamics_from_ik(fm, bad, lowpass_hz=None, filter="fccf")


# ------------------------------------------------------ the good files: the same numbers


@pytest.mark.parametrize("filter", ["opensim", "fccf"])
def test_checks_do_not_change_the_shipped_trial(fm, monkeypatch, filter):
    """The shipped subject01 IK (degrees) and GRF pass, and give the numbers of the run with
    the osim checks switched off, bit for bit."""
    checked = inverse_dynamics_from_ik(fm, IK, XML, filter=filter)
    monkeypatch.setattr(osim_mod, "_check_finite", lambda *a, **k: None)
    monkeypatch.setattr(osim_mod, "_check_radians", lambda *a, **k: None)
    plain = inverse_dynamics_from_ik(fm, IK, XML, filter=filter)
    np.testing.assert_array_equal(checked.generalized_forces.to_numpy(),
                                  plain.generalized_forces.to_numpy())
    np.testing.assert_array_equal(checked.coordinates.to_numpy(), plain.coordinates.to_numpy())


# ------------------------------------------------ 5: a time range beyond the IK data's times
@pytest.mark.parametrize("filter", ["opensim", "fccf"])
@pytest.mark.parametrize("time_range", [(3.0, 4.0), (2.0, 4.0), (-1.0, 0.5)])
def test_time_range_beyond_the_ik_data_is_an_error(fm, filter, time_range):
    """The IK file covers 0–2.5 s. With OpenSim's filtering the frames had been the padded
    storage's beyond the data (3.0–3.75 s for (3, 4): hip moments of -7.6e8 N·m, a run called
    complete); the package's filter had clamped a partial range silently."""
    with pytest.raises(DataError) as err:
        inverse_dynamics_from_ik(fm, IK, XML, filter=filter, time_range=time_range)
    assert str(err.value) == (f"{IK}: time_range ({time_range[0]:g}, {time_range[1]:g}) s "
                              "reaches outside the IK data's times (0 to 2.5 s); give a range "
                              "within them")


def test_time_range_of_the_whole_data_and_within_half_a_sample_still_runs(fm):
    """(0, 2.5) is the file's span; within half a sample (1/120 s) of it is still the data's.
    One sample (1/60 s) past its end, as OpenSim's gait2392 static optimisation asks 0.5–2 s of
    RRA kinematics ending at 1.999 s, gives the same frames with a warning saying so; 1.5
    samples past is an error."""
    import warnings

    whole = inverse_dynamics_from_ik(fm, IK, XML, time_range=(0.0, 2.5))
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        near = inverse_dynamics_from_ik(fm, IK, XML, time_range=(-0.004, 2.504))
    assert whole.generalized_forces.shape[0] == near.generalized_forces.shape[0] == 151
    pd.testing.assert_frame_equal(whole.generalized_forces, near.generalized_forces)
    with pytest.warns(UserWarning, match=r"time_range \(0, 2.51667\) s: end 2.51667 s is 1 "
                      r"sample\(s\) after the data's 2.5 s: the frames keep to the data's span, "
                      r"as OpenSim's tools do"):
        past = inverse_dynamics_from_ik(fm, IK, XML, time_range=(0.0, 2.5 + 1 / 60))
    pd.testing.assert_frame_equal(whole.generalized_forces, past.generalized_forces)
    with pytest.raises(DataError, match="reaches outside the IK data's times"):
        inverse_dynamics_from_ik(fm, IK, XML, time_range=(0.0, 2.5 + 1.5 / 60))
