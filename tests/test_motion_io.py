"""Tests of fccf.motion.io against values read by eye from the fixture files (tests/data)."""

from __future__ import annotations

import math
import sys
import warnings
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from fccf.exceptions import DataError, FccfError
from fccf.motion.io import (
    ForcePlateData,
    MarkerData,
    OptionalDependencyError,
    check_length_units,
    read_c3d,
    read_c3d_rates,
    read_grf_mot,
    read_mot,
    read_sto,
    read_trc,
    write_sto,
)

DATA = Path(__file__).parent / "data"
TRC = DATA / "subject01_walk_30frames.trc"
GRF = DATA / "subject01_walk_grf_300rows.mot"
IK = DATA / "subject01_walk_IK_30rows.mot"


def _trc_lines() -> list[str]:
    return TRC.read_text().split("\n")


def _write(tmp_path: Path, name: str, lines: list[str]) -> Path:
    path = tmp_path / name
    path.write_text("\n".join(lines))
    return path


# ------------------------------------------------------------------------------------------ trc


def test_read_trc_values_from_file_text():
    data = read_trc(TRC)
    assert isinstance(data, MarkerData)
    assert data.n_frames == 30
    assert data.rate_hz == 60.0
    assert data.units == "mm"
    assert data.axes == ("X", "Y", "Z")
    assert len(data.names) == 41
    assert data.names[0] == "R.ASIS" and data.names[-1] == "Top.Head"
    # Line 7 (frame 1): "1  0.000000  617.247620  1055.275020  170.781980  639.606380 ..."
    np.testing.assert_array_equal(data.marker("R.ASIS")[0], [617.247620, 1055.275020, 170.781980])
    np.testing.assert_array_equal(data.marker("L.ASIS")[0], [639.606380, 1044.258420, -88.909790])
    # Column 48-50 of frame 1 is the 16th marker, R.Heel.
    np.testing.assert_array_equal(data.marker("R.Heel")[0], [156.442760, 113.073070, 104.002570])
    # Last line: frame 30 at 0.483 s.
    assert data.time[-1] == pytest.approx(0.483)
    assert data.frame_numbers[0] == 1 and data.frame_numbers[-1] == 30
    np.testing.assert_array_equal(data.marker("R.ASIS")[-1], [608.147830, 1079.436040, 108.306320])
    # Z is to the subject's right: right ASIS has larger Z than left ASIS.
    assert data.marker("R.ASIS")[0, 2] > data.marker("L.ASIS")[0, 2]


def _cell_by_cell(path: Path) -> MarkerData:
    """``read_trc`` with its vectorised path off: the cell-by-cell parser alone."""
    import fccf.motion.io as mio

    fast = mio._trc_rows_fast
    mio._trc_rows_fast = lambda *a: None
    try:
        return read_trc(path)
    finally:
        mio._trc_rows_fast = fast


def test_the_vectorised_trc_rows_are_the_cell_parsers(tmp_path):
    """The shipped trials, and one with empty cells (a missing marker), a row ending early
    (its last marker's cells not written), trailing tabs and a 'nan' text: every value, NaN and
    time equal to the cell-by-cell parser's to the bit; a cell that is not a number still names
    its line and column (the cell parser takes over)."""
    lines = _trc_lines()
    body = [ln for ln in lines[5:] if ln.strip()][:6]
    cells = [ln.split("\t") for ln in body]
    cells[1][2:5] = ["", "", ""]                # R.ASIS missing in frame 2
    while not cells[2][-1].strip():             # (a line's own trailing empty cells)
        cells[2].pop()
    cells[2] = cells[2][:-3]                     # frame 3 ends before its last marker
    cells[3] = cells[3] + ["", ""]              # trailing tabs
    cells[4][5] = "nan"
    edited = lines[:5] + ["\t".join(c) for c in cells]
    edited[2] = edited[2].replace("\t30\t", "\t6\t", 1)
    path = _write(tmp_path, "edited.trc", edited)
    ship = Path(__file__).resolve().parents[1] / "src" / "fccf" / "data" / "opensim_gait10dof18musc"
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        for f in (TRC, path, ship / "subject01_static.trc", ship / "subject01_walk.trc"):
            a, b = read_trc(f), _cell_by_cell(f)
            assert a.names == b.names and np.array_equal(a.time, b.time), f
            assert np.array_equal(a.frame_numbers, b.frame_numbers)
            for k in a.names:
                assert np.array_equal(a.positions[k], b.positions[k], equal_nan=True), (f, k)
        a = read_trc(path)
    assert np.isnan(a.marker("R.ASIS")[1]).all() and np.isnan(a.marker("Top.Head")[2]).all()
    bad = [c[:] for c in cells]
    bad[0][7] = "1,5"
    path = _write(tmp_path, "bad.trc", lines[:5] + ["\t".join(c) for c in bad])
    with pytest.raises(DataError, match=r"bad.trc, line 6, column 'L.ASIS.Z': not a number"):
        read_trc(path)


def test_a_marker_at_exactly_the_origin_is_taken_as_missing(tmp_path):
    """Some systems write a marker they did not see as 0, 0, 0. Read as a position, a thigh
    marker at the origin in five frames had moved subject01's hip moment by 2 N·m/kg in a
    complete run; it is now missing (NaN), with a warning naming the marker and frames, so
    that the gap checks refuse or skip it as an empty cell. The other markers are untouched."""
    lines = _trc_lines()
    rows = [i for i in range(5, len(lines)) if lines[i].strip()]  # the data lines
    for i in rows[3:5]:  # frames 4 and 5: R.ASIS (the first marker) at 0, 0, 0
        cells = lines[i].split("\t")
        cells[2:5] = ["0", "0", "0"]
        lines[i] = "\t".join(cells)
    with pytest.warns(UserWarning, match=r"marker\(s\) at exactly \(0, 0, 0\), taken as not "
                                         r"seen \(missing\): R.ASIS \(2 frame\(s\) from t = "):
        data = read_trc(_write(tmp_path, "zeros.trc", lines))
    assert np.isnan(data.marker("R.ASIS")[3:5]).all()
    np.testing.assert_array_equal(data.marker("R.ASIS")[:3], read_trc(TRC).marker("R.ASIS")[:3])
    np.testing.assert_array_equal(data.marker("L.ASIS"), read_trc(TRC).marker("L.ASIS"))


def test_trc_to_metres_and_sagittal_projection():
    data = read_trc(TRC)
    metres = data.to_metres()
    assert metres.units == "m"
    np.testing.assert_allclose(metres.marker("R.ASIS")[0], [0.61724762, 1.05527502, 0.17078198])
    sag = data.sagittal()
    assert sag["R.ASIS"].shape == (30, 2)
    np.testing.assert_allclose(sag["R.ASIS"][0], [0.61724762, 1.05527502])
    # A signed axis flips the sign; keeping the file unit is possible.
    back = data.sagittal(forward="-X", up="Y", in_metres=False)
    np.testing.assert_allclose(back["R.ASIS"][0], [-617.247620, 1055.275020])
    with pytest.raises(DataError, match="axis"):
        data.sagittal(forward="W")


def test_missing_marker_names_it():
    data = read_trc(TRC)
    with pytest.raises(DataError, match="'L.Knee'") as info:
        data.marker("L.Knee")
    assert "R.ASIS" in str(info.value)  # lists what is available
    assert str(TRC) in str(info.value)


def test_trc_marker_without_coordinate_columns_is_named(tmp_path):
    lines = _trc_lines()
    # Drop the X41/Y41/Z41 labels and the last three cells of each data row: Top.Head loses its
    # columns while line 4 still names it.
    lines[4] = "\t".join(lines[4].split("\t")[:-4])
    for i in range(6, 36):
        lines[i] = "\t".join(lines[i].split("\t")[:-4])
    path = _write(tmp_path, "broken.trc", lines)
    with pytest.raises(DataError, match="Top.Head"):
        read_trc(path)


def test_trc_non_numeric_cell_names_line_and_column(tmp_path):
    lines = _trc_lines()
    cells = lines[8].split("\t")  # frame 3
    cells[2] = "abc"
    lines[8] = "\t".join(cells)
    path = _write(tmp_path, "bad.trc", lines)
    with pytest.raises(DataError, match=r"line 9.*R\.ASIS\.X"):
        read_trc(path)


def test_trc_empty_cells_are_nan(tmp_path):
    lines = _trc_lines()
    cells = lines[10].split("\t")  # frame 5
    cells[2:5] = ["", "", ""]
    lines[10] = "\t".join(cells)
    path = _write(tmp_path, "gap.trc", lines)
    data = read_trc(path)
    assert np.isnan(data.marker("R.ASIS")[4]).all()
    assert np.isfinite(data.marker("R.ASIS")[3]).all()


def test_trc_fewer_rows_than_numframes_is_an_error(tmp_path):
    """A file with fewer rows than its header's NumFrames was cut short: an error naming the
    file and both counts (26 rows of the 30 declared), not a warning and a shorter trial."""
    lines = _trc_lines()[:-5]  # drop 4 frames (last element is the empty string after "\n")
    path = _write(tmp_path, "short.trc", lines)
    with pytest.raises(DataError, match=r"short\.trc: the file ends after 26 data rows but its "
                                        r"header declares NumFrames=30"):
        read_trc(path)


def test_trc_more_rows_than_numframes_warns(tmp_path):
    lines = _trc_lines()
    cells = lines[2].split("\t")
    cells[2] = "28"  # NumFrames
    lines[2] = "\t".join(cells)
    path = _write(tmp_path, "long.trc", lines)
    with pytest.warns(UserWarning, match="NumFrames=28 but the file has 30 rows"):
        data = read_trc(path)
    assert data.n_frames == 30


def test_trc_truncated_last_line(tmp_path):
    """The last row cut in the middle of a marker: the error names the file, its line (6 header
    lines + 30 rows = line 36) and the columns, not a missing marker later on."""
    lines = _trc_lines()
    while lines[-1] == "":
        lines.pop()
    lines[-1] = "\t".join(lines[-1].split("\t")[:9])  # Frame#, Time, 2 markers and a bit
    path = _write(tmp_path, "cut.trc", lines)
    with pytest.raises(DataError, match=r"cut\.trc, line 36: the last line is truncated \(9 of"):
        read_trc(path)


def test_trc_not_a_trc(tmp_path):
    path = _write(tmp_path, "x.trc", ["hello", "a", "b", "c", "d", "e"])
    with pytest.raises(DataError, match="PathFileType"):
        read_trc(path)
    with pytest.raises(DataError, match="not found"):
        read_trc(tmp_path / "nope.trc")


# ---------------------------------------------------------------------------------- unit checks


def _with_units(tmp_path: Path, units: str, scale: float = 1.0) -> Path:
    lines = _trc_lines()
    values = lines[2].split("\t")
    assert values[4] == "mm"
    values[4] = units
    lines[2] = "\t".join(values)
    if scale != 1.0:
        for i in range(6, 36):
            cells = lines[i].split("\t")
            cells[2:] = [f"{float(c) * scale:.9f}" if c.strip() else c for c in cells[2:]]
            lines[i] = "\t".join(cells)
    return _write(tmp_path, f"units_{units}_{scale}.trc", lines)


def test_mm_declared_as_m_is_detected(tmp_path):
    path = _with_units(tmp_path, "m")
    with pytest.raises(DataError, match=r"look like 'mm'") as info:
        read_trc(path)
    assert str(path) in str(info.value)
    # The caller can override the header...
    assert read_trc(path, units="mm").units == "mm"
    # ... or let the magnitudes decide, with a warning.
    with pytest.warns(UserWarning, match="look like 'mm'"):
        auto = read_trc(path, units="auto")
    assert auto.units == "mm"
    np.testing.assert_allclose(auto.sagittal()["R.ASIS"][0], [0.61724762, 1.05527502])


def test_m_declared_as_mm_is_detected(tmp_path):
    path = _with_units(tmp_path, "mm", scale=1e-3)  # values now in metres, header still says mm
    with pytest.raises(DataError, match=r"look like 'm'"):
        read_trc(path)
    data = read_trc(path, units="m")
    np.testing.assert_allclose(data.sagittal()["R.ASIS"][0], [0.61724762, 1.05527502], atol=1e-9)


def test_check_length_units_rule():
    # Winter's markers: heights 2–105 cm. Declared in m they span 1 m vertically, which passes,
    # but their x reaches 260: given in cm and declared as m the vertical extent is 101 m.
    cm = {"rib": np.array([[46.98, 104.41], [257.61, 105.05]]), "toe": np.array([[11.73, 3.63]])}
    with pytest.raises(DataError, match=r"look like 'cm'"):
        check_length_units(cm, units="m")
    check_length_units(cm, units="cm")
    metres = {k: v / 100 for k, v in cm.items()}
    check_length_units(metres, units="m")
    with pytest.raises(DataError, match=r"look like 'm'"):
        check_length_units(metres, units="mm")
    with pytest.raises(DataError, match="unknown length unit"):
        check_length_units(metres, units="furlong")
    # All-NaN data cannot be judged and passes.
    check_length_units({"a": np.full((3, 2), np.nan)}, units="m")


# ------------------------------------------------------------------------------------ .mot/.sto


def test_read_mot_ik_values_and_header():
    table = read_mot(IK)
    assert list(table.columns[:3]) == ["time", "pelvis_tilt", "pelvis_tx"]
    assert len(table) == 30
    assert table.attrs["name"] == "Coordinates"
    assert table.attrs["header"]["inDegrees"] == "yes"
    assert table.attrs["in_degrees"] is True
    # First row of the file: 0.00000000  10.32995988  0.61213494  1.01790250  -29.10815989 ...
    assert table["pelvis_tilt"].iloc[0] == 10.32995988
    assert table["pelvis_tx"].iloc[0] == 0.61213494
    assert table["knee_angle_r"].iloc[0] == -5.12860733
    assert table["time"].iloc[-1] == 0.48333333
    assert table["pelvis_tilt"].iloc[-1] == 6.64689829


def test_read_mot_to_radians_converts_angles_only():
    table = read_mot(IK, to_radians=True)
    assert table.attrs["in_degrees"] is False
    assert table["pelvis_tilt"].iloc[0] == pytest.approx(10.32995988 * math.pi / 180, rel=1e-12)
    assert table["knee_angle_r"].iloc[0] == pytest.approx(-5.12860733 * math.pi / 180, rel=1e-12)
    # Translations and time are untouched.
    assert table["pelvis_tx"].iloc[0] == 0.61213494
    assert table["pelvis_ty"].iloc[0] == 1.01790250
    assert table["time"].iloc[-1] == 0.48333333
    assert "pelvis_tx" not in table.attrs["converted_columns"]
    # Explicit list.
    only = read_mot(IK, to_radians=True, angle_columns=["hip_flexion_r"])
    assert only["pelvis_tilt"].iloc[0] == 10.32995988
    assert only["hip_flexion_r"].iloc[0] == pytest.approx(math.radians(-29.10815989))
    with pytest.raises(DataError, match="hip_flexion_x"):
        read_mot(IK, to_radians=True, angle_columns=["hip_flexion_x"])


def test_write_sto_round_trip(tmp_path):
    rng = np.random.default_rng(1)
    table = pd.DataFrame(
        {
            "time": np.arange(12) / 60.0,
            "hip_flexion_r": rng.normal(size=12),
            "vasti_r": rng.uniform(size=12) * 1e-7,
        }
    )
    table.loc[3, "vasti_r"] = np.nan
    path = write_sto(tmp_path / "out.sto", table, name="activations")
    text = path.read_text().split("\n")
    assert text[:6] == [
        "activations",
        "version=1",
        "nRows=12",
        "nColumns=3",
        "inDegrees=no",
        "endheader",
    ]
    assert text[6] == "time\thip_flexion_r\tvasti_r"
    back = read_sto(path)
    assert list(back.columns) == ["time", "hip_flexion_r", "vasti_r"]
    pd.testing.assert_frame_equal(back, table, check_exact=True)
    assert back.attrs["name"] == "activations"
    assert back.attrs["in_degrees"] is False
    # No temporary file is left behind.
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out.sto"]


def test_write_sto_in_degrees_and_ik_round_trip(tmp_path):
    ik = read_mot(IK)
    path = write_sto(tmp_path / "ik.mot", ik, in_degrees=True)
    assert "inDegrees=yes" in path.read_text().split("\n")
    back = read_mot(path)
    assert back.attrs["in_degrees"] is True
    assert back.attrs["name"] == "ik"
    np.testing.assert_array_equal(back.to_numpy(), ik.to_numpy())


def test_write_sto_errors_leave_existing_file(tmp_path):
    path = tmp_path / "keep.sto"
    write_sto(path, {"time": np.array([0.0, 1.0]), "a": np.array([1.0, 2.0])})
    before = path.read_text()
    with pytest.raises(DataError, match="'time'"):
        write_sto(path, {"a": np.array([1.0, 2.0])})
    with pytest.raises(DataError, match="'label'"):
        write_sto(path, pd.DataFrame({"time": [0.0, 1.0], "label": ["x", "y"]}))
    with pytest.raises(DataError, match="time does not increase"):
        write_sto(path, {"time": np.array([0.0, 0.0]), "a": np.array([1.0, 2.0])})
    assert path.read_text() == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["keep.sto"]


def test_read_mot_malformed(tmp_path):
    no_end = _write(tmp_path, "a.sto", ["name", "version=1", "time\ta", "0\t1"])
    with pytest.raises(DataError, match="endheader"):
        read_mot(no_end)
    ragged = _write(tmp_path, "b.sto", ["x", "endheader", "time\ta\tb", "0\t1\t2", "1\t2"])
    with pytest.raises(DataError, match=r"line 5: 2 values but 3"):
        read_mot(ragged)
    text = _write(tmp_path, "c.sto", ["x", "endheader", "time\ta", "0\tfoo"])
    with pytest.raises(DataError, match=r"line 4, column 'a'"):
        read_mot(text)


def test_read_storage_same_numbers_every_way(tmp_path):
    """The GRF fixture's rows read from the bytes of the ASCII file (tab-separated, ``\\n``)
    are those of the same file read as text (a non-ASCII table name), line by line (``\\r\\n``
    line ends) and of Python's ``float`` of every cell; its labels and header too."""
    from fccf.motion.io import read_storage

    text = GRF.read_text()
    assert text.isascii() and "\r" not in text
    lines = text.split("\n")
    end = [ln.strip() for ln in lines].index("endheader")
    cells = [ln.split("\t") for ln in lines[end + 2:] if ln.strip()]
    expected = np.array([[float(c) for c in row] for row in cells])
    ways = {"bytes": text, "text": "grf \u00e9" + text[text.index("\n"):],
            "lines": text.replace("\n", "\r\n")}
    reads = {}
    for way, content in ways.items():
        path = tmp_path / f"{way}.mot"
        path.write_bytes(content.encode("utf-8"))
        reads[way] = read_storage(path)
    for way, st in reads.items():
        assert st.data.shape == expected.shape, way
        assert np.array_equal(st.data, expected), way
        assert st.labels == reads["bytes"].labels and st.header == reads["bytes"].header, way
    assert reads["text"].name == "grf \u00e9" and reads["bytes"].name == lines[0].strip()


# ------------------------------------------------------------------------------------- GRF .mot


def test_read_grf_mot_plates():
    right = read_grf_mot(GRF)
    assert isinstance(right, ForcePlateData)
    assert right.plate == ""
    assert right.force.shape == (300, 3)
    # First data row of the file.
    np.testing.assert_array_equal(right.force[0], [101.5119767, 745.4661142, -47.44870554])
    np.testing.assert_array_equal(right.cop[0], [0.37898285, -0.0075, 0.12774652])
    np.testing.assert_array_equal(right.torque[0], [0.0, 13.53783445, 0.0])
    assert right.time[-1] == 0.4983
    # 1501 rows over 2.5 s in the full file: 600 Hz.
    assert right.rate_hz == pytest.approx(600.0, rel=1e-3)
    left = read_grf_mot(GRF, plate=1)
    np.testing.assert_array_equal(left.force[0], [17.26938127, 20.49185173, -7.46930128])
    np.testing.assert_array_equal(left.torque[0], [1.5550397, -0.75741936, 6.88030347])
    assert left.force[-1, 1] == 661.6501424
    same = read_grf_mot(GRF, plate="1_")
    np.testing.assert_array_equal(same.force, left.force)


def test_grf_sagittal_components():
    left = read_grf_mot(GRF, plate=1)
    force, cop, free = left.sagittal()
    np.testing.assert_array_equal(force[0], [17.26938127, 20.49185173])
    np.testing.assert_array_equal(cop[0], [0.81009656, -0.0075])
    # Free moment about X × Y = Z (to the subject's right): ground_torque_z.
    assert free[0] == 6.88030347


def test_grf_missing_plate_lists_plates():
    with pytest.raises(DataError, match=r"2_ground_force_vx.*'', '1_'"):
        read_grf_mot(GRF, plate=2)


# ------------------------------------------------------------------------------------------ c3d


def test_read_c3d_without_ezc3d(monkeypatch, tmp_path):
    monkeypatch.setitem(sys.modules, "ezc3d", None)  # makes "import ezc3d" fail
    with pytest.raises(OptionalDependencyError, match=r'pip install "musclealloc\[c3d\]"') as info:
        read_c3d(tmp_path / "x.c3d")
    assert isinstance(info.value, FccfError)
    assert isinstance(info.value, ImportError)


def test_read_c3d_with_ezc3d(tmp_path):
    ezc3d = pytest.importorskip("ezc3d")
    c3d = ezc3d.c3d()
    c3d["parameters"]["POINT"]["RATE"]["value"] = [100]
    c3d["parameters"]["POINT"]["LABELS"]["value"] = ("heel", "toe")
    c3d["parameters"]["POINT"]["UNITS"]["value"] = ["mm"]
    points = np.ones((4, 2, 5))
    points[0] = 100.0
    points[1] = 200.0
    points[2] = [[50, 60, 70, 80, 90], [1000, 1010, 1020, 1030, 1040]]
    points[:3, 1, 2] = np.nan
    c3d["data"]["points"] = points
    path = tmp_path / "t.c3d"
    c3d.write(str(path))
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        data = read_c3d(path)
    assert data.names == ["heel", "toe"]
    assert data.units == "mm" and data.rate_hz == 100.0
    np.testing.assert_allclose(data.time, np.arange(5) / 100.0)
    np.testing.assert_allclose(data.marker("heel")[:, 2], [50, 60, 70, 80, 90])
    assert np.isnan(data.marker("toe")[2]).all()
    # C3D labs usually have Z up.
    np.testing.assert_allclose(data.sagittal(forward="X", up="Z")["toe"][0], [0.1, 1.0])
    with pytest.raises(DataError, match="not found"):
        read_c3d(tmp_path / "missing.c3d")


def test_read_c3d_rates(tmp_path, monkeypatch):
    """``POINT:RATE`` and ``ANALOG:RATE`` as written (100 Hz markers, 1000 Hz analogs: the
    rates read_c3d and read_c3d_force_plates give); a file without analogs, whose ANALOG:RATE
    ezc3d writes as 0, has none; a missing file is a DataError; without ezc3d,
    OptionalDependencyError."""
    ezc3d = pytest.importorskip("ezc3d")
    c3d = ezc3d.c3d()
    c3d["parameters"]["POINT"]["RATE"]["value"] = [100]
    c3d["parameters"]["POINT"]["LABELS"]["value"] = ("heel",)
    c3d["data"]["points"] = np.ones((4, 1, 5))
    markers = tmp_path / "markers.c3d"
    c3d.write(str(markers))
    c3d["parameters"]["ANALOG"]["RATE"]["value"] = [1000]
    c3d["parameters"]["ANALOG"]["LABELS"]["value"] = ("Fz",)
    c3d["data"]["analogs"] = np.ones((1, 1, 50))
    both = tmp_path / "both.c3d"
    c3d.write(str(both))
    assert read_c3d_rates(markers) == (100.0, None)
    assert read_c3d_rates(both) == (100.0, 1000.0)
    assert read_c3d(both, check_units=False).rate_hz == 100.0
    with pytest.raises(DataError, match="not found"):
        read_c3d_rates(tmp_path / "missing.c3d")
    monkeypatch.setitem(sys.modules, "ezc3d", None)
    with pytest.raises(OptionalDependencyError, match=r'pip install "musclealloc\[c3d\]"'):
        read_c3d_rates(both)


def test_mot_fewer_rows_than_nrows_is_an_error(tmp_path):
    """The GRF fixture with its last 50 rows dropped: 250 of the nRows=300 declared."""
    lines = GRF.read_text().split("\n")
    while lines[-1] == "":
        lines.pop()
    path = _write(tmp_path, "cut_grf.mot", lines[:-50])
    with pytest.raises(DataError, match=r"cut_grf\.mot: the file ends after 250 data rows but "
                                        r"its header declares nRows=300"):
        read_grf_mot(path)


def test_mot_more_rows_than_nrows_is_an_error(tmp_path):
    """The GRF fixture with nRows=100 over its 300 rows: OpenSim reads the first 100 only (an IK
    so written had given the package's ID 274 N off OpenSim's past them), so the package refuses
    it, naming both counts (it had read every row, with a warning)."""
    lines = GRF.read_text().split("\n")
    k = next(i for i, ln in enumerate(lines) if ln.startswith("nRows="))
    lines[k] = "nRows=100"
    path = _write(tmp_path, "long_grf.mot", lines)
    with pytest.raises(DataError, match=r"long_grf\.mot: its header declares nRows=100 but the "
                                        r"file has 300 data rows: OpenSim reads only the first "
                                        r"100"):
        read_grf_mot(path)


def test_a_plate_without_torque_columns_is_said_to_have_none(tmp_path):
    """The GRF fixture with every ground_torque column removed: each plate's free torque is 0
    (as before) and a warning names the file and the plate (it had been taken silently; on
    subject01 the left plate's torque moves the moments by up to 6.9 N·m)."""
    table = read_mot(GRF)
    path = write_sto(tmp_path / "no_torque.mot",
                     table[[c for c in table.columns if "torque" not in c]], name="grf")
    with pytest.warns(UserWarning, match=r"no_torque\.mot: plate 0 has no ground_torque "
                                         r"columns: its free torque is taken as 0"):
        plate = read_grf_mot(path)
    assert not plate.torque.any()
