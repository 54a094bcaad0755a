"""Motion-capture file input/output: OpenSim ``.trc``, ``.mot``/``.sto`` and C3D.

Shapes and units
----------------
* :class:`MarkerData` keeps what the file holds: ``time: (n_frames,)`` s, and for every marker
  ``positions[name]: (n_frames, n_axes)`` (3 for ``.trc`` and C3D) **in the file's length unit**
  (:attr:`MarkerData.units`, from the ``Units`` header of a ``.trc`` or ``POINT:UNITS`` of a C3D).
  Missing samples (empty cells) are NaN. :meth:`MarkerData.to_metres` converts to m and
  :meth:`MarkerData.sagittal` projects onto the sagittal plane of the package's convention
  (``x`` forward, ``y`` up, ``docs/conventions.md``), returning ``(n_frames, 2)`` arrays in m.
  OpenSim's walking trials use X forward, Y up, Z to the subject's right, so the default projection
  is ``forward="X", up="Y"``.
* :func:`read_mot` / :func:`read_sto` return a :class:`pandas.DataFrame` with one column per
  label of the file (the first is usually ``time``) and the header in ``DataFrame.attrs``.
* :class:`ForcePlateData` (from :func:`read_grf_mot`) holds one plate: ``time: (n,)`` s,
  ``force: (n, 3)`` N, ``cop: (n, 3)`` m, ``torque: (n, 3)`` N·m (the free moment as stored),
  converted from the length unit of the file's header ``units=`` line when it has one
  (:func:`read_grf_plates`: every plate of a file, read once).

Unit sanity
-----------
Marker coordinates in mm declared as m (or the reverse) are detected from their magnitudes by
:func:`check_length_units`: read with the declared unit, the vertical extent of all markers of one
person must lie between 5 mm and 3 m, and the largest coordinate below 100 m. Outside that range a
:class:`~fccf.exceptions.DataError` names the file, the extent and the unit the values look like.
``read_trc(path, units="mm")`` overrides a wrong header; ``units="auto"`` takes the plausible unit
instead (with a warning when it differs from the header).
A GRF ``.mot`` whose centre of pressure, read in its declared unit (else m), lies over
:data:`GRF_MAX_COP_M` from the origin in its median loaded frame is refused in the same way.

Every error derives from :class:`fccf.exceptions.FccfError`; input errors are
:class:`~fccf.exceptions.DataError` and name the file, the line or column, the marker and frames.
"""

from __future__ import annotations

import importlib
import io
import math
import os
import re
import warnings
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np
import pandas as pd

from fccf.atomic import atomic_write_text
from fccf.exceptions import DataError, FccfError

__all__ = [
    "LENGTH_UNITS",
    "MarkerData",
    "ForcePlateData",
    "OptionalDependencyError",
    "check_length_units",
    "read_trc",
    "read_trc_rate",
    "read_mot",
    "read_sto",
    "read_storage",
    "StorageData",
    "write_sto",
    "grf_plates",
    "read_grf_mot",
    "read_grf_plates",
    "GrfUnitError",
    "GRF_LENGTH_UNITS",
    "GRF_MAX_COP_M",
    "LOADED_FORCE_N",
    "read_c3d",
    "read_c3d_force_plates",
    "read_c3d_rates",
]

#: Length units understood in marker files, as metres per unit.
LENGTH_UNITS: dict[str, float] = {"m": 1.0, "cm": 0.01, "mm": 0.001, "in": 0.0254}

# Plausible range of a person's markers, in metres (see the module docstring).
_MIN_VERTICAL_EXTENT_M = 0.005
_MAX_VERTICAL_EXTENT_M = 3.0
_MAX_COORDINATE_M = 100.0


class GrfUnitError(DataError):
    """A GRF file's length unit: an unknown declared unit, or centres of pressure that are not
    in the unit read (:func:`read_grf_mot`)."""


class OptionalDependencyError(FccfError, ImportError):
    """An optional dependency (e.g. ``ezc3d`` for C3D files) is not installed."""


# --------------------------------------------------------------------------------------------
# Marker data
# --------------------------------------------------------------------------------------------


def _unit_factor(units: str, *, source: str) -> float:
    key = units.strip().lower()
    if key not in LENGTH_UNITS:
        raise DataError(
            f"{source}: unknown length unit {units!r} (known: {', '.join(LENGTH_UNITS)})"
        )
    return LENGTH_UNITS[key]


def _axis_vector(spec: str, axes: tuple[str, ...], *, source: str) -> np.ndarray:
    """Unit vector of an axis given as ``"X"``, ``"-Z"``, ... among ``axes``."""
    text = spec.strip()
    sign = 1.0
    if text[:1] in "+-":
        sign = -1.0 if text[0] == "-" else 1.0
        text = text[1:]
    names = [a.upper() for a in axes]
    if text.upper() not in names:
        raise DataError(f"{source}: unknown axis {spec!r}; the data has axes {', '.join(axes)}")
    vec = np.zeros(len(axes))
    vec[names.index(text.upper())] = sign
    return vec


@dataclass(frozen=True, eq=False)
class MarkerData:
    """Marker trajectories as read from a file (see the module docstring for shapes and units).

    Attributes:
        time: ``(n_frames,)`` s.
        positions: marker name -> ``(n_frames, n_axes)`` coordinates in :attr:`units`;
            NaN = missing.
        units: length unit of :attr:`positions` (``"mm"``, ``"m"``, ...).
        rate_hz: sampling rate (from the file header).
        frame_numbers: ``(n_frames,)`` frame numbers as written in the file.
        axes: names of the coordinate axes (``("X", "Y", "Z")`` for ``.trc``).
        source: file the data came from (for messages).
        header: the file's header fields.
    """

    time: np.ndarray
    positions: dict[str, np.ndarray]
    units: str
    rate_hz: float
    frame_numbers: np.ndarray
    axes: tuple[str, ...] = ("X", "Y", "Z")
    source: str = ""
    header: dict[str, str] = field(default_factory=dict)

    @property
    def names(self) -> list[str]:
        """Marker names, in file order."""
        return list(self.positions)

    @property
    def n_frames(self) -> int:
        """Number of frames."""
        return int(self.time.shape[0])

    def marker(self, name: str) -> np.ndarray:
        """Coordinates ``(n_frames, n_axes)`` of one marker, in :attr:`units`.

        Raises:
            DataError: no marker of that name (the message lists the available ones).
        """
        try:
            return self.positions[name]
        except KeyError:
            raise DataError(
                f"{self.source or 'marker data'}: no marker {name!r}; "
                f"available markers: {', '.join(self.names)}"
            ) from None

    def to_metres(self) -> MarkerData:
        """A copy with every coordinate converted to m (``units == "m"``)."""
        factor = _unit_factor(self.units, source=self.source or "marker data")
        positions = {k: np.asarray(v, dtype=float) * factor for k, v in self.positions.items()}
        return replace(self, positions=positions, units="m")

    def sagittal(
        self, *, forward: str = "X", up: str = "Y", in_metres: bool = True
    ) -> dict[str, np.ndarray]:
        """Project onto the sagittal plane: marker name -> ``(n_frames, 2)`` ``(x forward, y up)``.

        Args:
            forward: file axis pointing in the direction of progression, optionally signed
                (``"X"``, ``"-Z"``, ...). OpenSim trials: ``"X"``.
            up: file axis pointing up. OpenSim trials: ``"Y"``; most C3D labs: ``"Z"``.
            in_metres: convert to m (default) or keep :attr:`units`.

        Missing cells (NaN, and ±inf, which no measurement is): a sagittal coordinate is NaN
        only where the file coordinate it is made of is missing (forward ``"X"``: the X cell); a
        missing cell of another axis (e.g. the lateral Z) leaves it as measured (NaN × 0 or
        inf × 0 would have blanked both).
        """
        source = self.source or "marker data"
        e_fwd = _axis_vector(forward, self.axes, source=source)
        e_up = _axis_vector(up, self.axes, source=source)
        if abs(float(e_fwd @ e_up)) > 0:
            raise DataError(f"{source}: forward axis {forward!r} and up axis {up!r} are the same")
        data = self.to_metres() if in_metres else self
        basis = np.stack([e_fwd, e_up], axis=1)  # (n_axes, 2)
        return {k: _project(np.asarray(v, dtype=float), basis) for k, v in data.positions.items()}


def _project(values: np.ndarray, basis: np.ndarray) -> np.ndarray:
    """``values (n, n_axes) @ basis (n_axes, m)``, aware of missing cells (NaN or ±inf): an
    output coordinate is NaN only where an input coordinate with a nonzero weight in it is
    missing. Rows without a missing cell are the matrix product's; rows with one are the
    product with their missing cells set to 0 (the same numbers: the basis holds one ±1 per
    column, the rest exact zeros), then the coordinates that use a missing cell set to NaN."""
    with np.errstate(invalid="ignore"):  # (inf × 0: those rows are recomputed below)
        out = values @ basis
    missing = ~np.isfinite(values)
    rows = np.flatnonzero(missing.any(axis=1))
    if rows.size:
        gaps = missing[rows]
        fixed = np.where(gaps, 0.0, values[rows]) @ basis
        fixed[(gaps.astype(float) @ (basis != 0.0).astype(float)) > 0.0] = np.nan
        out[rows] = fixed
    return out


def _extents(positions: Mapping[str, np.ndarray], vertical_axis: int, source: str):
    """``(vertical extent, largest |coordinate|)`` in file units, or ``None`` if all NaN."""
    arrays = [np.asarray(v, dtype=float) for v in positions.values()]
    arrays = [a.reshape(a.shape[0], -1) for a in arrays if a.size]
    if not arrays:
        return None
    stacked = np.concatenate(arrays, axis=0)
    if not 0 <= vertical_axis < stacked.shape[1]:
        raise DataError(
            f"{source}: vertical axis {vertical_axis} out of range for {stacked.shape[1]} axes"
        )
    vertical = stacked[:, vertical_axis]
    if not np.isfinite(vertical).any():
        return None
    extent = float(np.nanmax(vertical) - np.nanmin(vertical))
    return extent, float(np.nanmax(np.abs(stacked)))


def _plausible(extent_m: float, largest_m: float) -> bool:
    too_large = extent_m > _MAX_VERTICAL_EXTENT_M or largest_m > _MAX_COORDINATE_M
    # A tiny vertical extent alone is no evidence (a still marker far from the origin); a tiny
    # extent *and* tiny coordinates are.
    too_small = extent_m < _MIN_VERTICAL_EXTENT_M and largest_m < 10 * _MIN_VERTICAL_EXTENT_M
    return not (too_large or too_small)


def _guess_length_unit(extent: float, largest: float) -> str | None:
    """The unit in which ``extent`` (file units) is closest to a 1 m body, among plausible ones."""
    best, best_score = None, math.inf
    for unit, factor in LENGTH_UNITS.items():
        e, m = extent * factor, largest * factor
        if 10 * _MIN_VERTICAL_EXTENT_M <= e <= _MAX_VERTICAL_EXTENT_M and m <= _MAX_COORDINATE_M:
            score = abs(math.log(e))
            if score < best_score:
                best, best_score = unit, score
    return best


def check_length_units(
    positions: Mapping[str, np.ndarray],
    *,
    units: str,
    vertical_axis: int = 1,
    source: str = "marker data",
) -> None:
    """Check that marker coordinates are plausible for a person when read in ``units``.

    Rule: converted to metres with ``units``, the data is implausible if the vertical extent of all
    markers over all frames exceeds 3 m, or any coordinate exceeds 100 m (values too large: e.g. mm
    declared as m), or if the vertical extent is below 5 mm *and* every coordinate below 5 cm
    (values too small: e.g. m declared as mm). All-NaN data passes.

    Args:
        positions: marker name -> ``(n_frames, n_axes)`` coordinates in ``units``.
        units: the declared unit (a key of :data:`LENGTH_UNITS`).
        vertical_axis: column of the vertical axis in the coordinate arrays.
        source: file name for messages.

    Raises:
        DataError: the values are implausible; the message gives the extent and the unit the values
            look like.
    """
    factor = _unit_factor(units, source=source)
    sizes = _extents(positions, vertical_axis, source)
    if sizes is None:
        return
    extent, largest = sizes
    if _plausible(extent * factor, largest * factor):
        return
    guess = _guess_length_unit(extent, largest)
    hint = (f"; they look like {guess!r}: correct the file's Units header (or read it with "
            f"units={guess!r})" if guess else "")
    raise DataError(
        f"{source}: implausible marker coordinates for units {units!r}: read as {units!r} the "
        f"vertical extent of the markers is {extent * factor:.4g} m and the largest coordinate "
        f"{largest * factor:.4g} m (a person's markers span 5 mm to 3 m vertically){hint}"
    )


def _resolve_units(
    positions: Mapping[str, np.ndarray],
    *,
    declared: str,
    units: str | None,
    check_units: bool,
    vertical_axis: int,
    source: str,
) -> str:
    """Apply the ``units`` override / ``"auto"`` policy and the sanity check; return the unit."""
    chosen = declared if units is None or units == "auto" else units
    _unit_factor(chosen, source=source)
    if units == "auto":
        sizes = _extents(positions, vertical_axis, source)
        factor = _unit_factor(chosen, source=source)
        if sizes is not None and not _plausible(sizes[0] * factor, sizes[1] * factor):
            guess = _guess_length_unit(*sizes)
            if guess is None:
                check_length_units(
                    positions, units=chosen, vertical_axis=vertical_axis, source=source
                )
            else:
                warnings.warn(
                    f"{source}: header says units {declared!r} but the values look like "
                    f"{guess!r}; using {guess!r}",
                    UserWarning,
                    stacklevel=3,
                )
                chosen = guess
    elif check_units:
        check_length_units(positions, units=chosen, vertical_axis=vertical_axis, source=source)
    return chosen


# --------------------------------------------------------------------------------------------
# .trc
# --------------------------------------------------------------------------------------------


def _read_lines(path: Path) -> list[str]:
    return _read_text(path).splitlines()


def _read_bytes(path: Path) -> bytes:
    try:
        return path.read_bytes()
    except FileNotFoundError:
        raise DataError(f"{path}: file not found") from None
    except OSError as exc:
        raise DataError(f"{path}: cannot read file ({exc})") from None


def _decode(raw: bytes) -> str:
    try:
        return raw.decode("utf-8")
    except UnicodeDecodeError:
        return raw.decode("latin-1")


def _read_text(path: Path) -> str:
    return _decode(_read_bytes(path))


def _to_float(cell: str, *, path: Path, line_no: int, column: str) -> float:
    text = cell.strip()
    if not text:
        return math.nan
    try:
        return float(text)
    except ValueError:
        raise DataError(
            f"{path}, line {line_no}, column {column!r}: not a number: {text!r}"
        ) from None


def _trc_layout(
    name_line: str, coord_line: str, names: list[str], *, path: Path
) -> dict[str, list[int]]:
    """Columns of each marker's coordinates: marker name -> column indices in the data rows.

    Names on line 4 normally sit above their first coordinate column (``R.ASIS<TAB><TAB><TAB>``);
    if they do not, the coordinate labels of line 5 are shared out in order.
    """
    name_cells = name_line.split("\t")
    name_cols = [i for i, c in enumerate(name_cells) if i >= 2 and c.strip()]
    coord_cols = [i for i, c in enumerate(coord_line.split("\t")) if i >= 2 and c.strip()]
    aligned: dict[str, list[int]] = {}
    for k, (name, col) in enumerate(zip(names, name_cols, strict=True)):
        next_col = name_cols[k + 1] if k + 1 < len(name_cols) else None
        aligned[name] = [c for c in coord_cols if c >= col and (next_col is None or c < next_col)]
    counts = [len(c) for c in aligned.values()]
    if counts and min(counts) > 0 and len(set(counts)) == 1:
        return aligned
    if names and coord_cols and len(coord_cols) % len(names) == 0:
        n_ax = len(coord_cols) // len(names)
        return {name: coord_cols[k * n_ax : (k + 1) * n_ax] for k, name in enumerate(names)}
    expected = max(counts, default=3)
    bad = [n for n, c in aligned.items() if len(c) != expected] or names
    raise DataError(
        f"{path}, line 5: marker(s) {', '.join(repr(n) for n in bad)} have no complete set of "
        f"coordinate columns (X/Y/Z labels): {len(coord_cols)} coordinate columns for "
        f"{len(names)} markers"
    )


def _trc_rows_fast(data_lines: list[tuple[int, str]], n_cols: int, cols: list[int]
                   ) -> np.ndarray | None:
    """A ``.trc``'s data rows at once: ``(n_rows, len(cols))``, its columns ``cols`` (Frame#,
    Time, the markers' axes), by pandas' C parser (correctly rounded: the test compares it with
    Python's ``float`` to the bit on the shipped trials), when
    every cell is a number or empty (NaN) and no row has a non-empty cell beyond ``n_cols``;
    None otherwise, and the cell-by-cell parser, which names the line and column at fault,
    takes over (the same values where both apply)."""
    text = "\n".join(ln for _, ln in data_lines)
    try:
        full = pd.read_csv(io.StringIO(text), sep="\t", header=None, dtype=np.float64,
                           keep_default_na=False, na_values=[""], skip_blank_lines=False,
                           low_memory=False).to_numpy()
    except (ValueError, pd.errors.ParserError):
        return None
    if full.ndim != 2 or full.shape[0] != len(data_lines):
        return None
    if full.shape[1] > n_cols and not np.isnan(full[:, n_cols:]).all():
        return None
    if full.shape[1] < n_cols:  # (rows that end early: their missing cells empty)
        full = np.hstack([full, np.full((full.shape[0], n_cols - full.shape[1]), np.nan)])
    return np.ascontiguousarray(full[:, cols])


def _check_last_line(path: Path, data_lines: list[tuple[int, str]], n_cols: int) -> None:
    """A last data row with fewer cells than the rows before it is a truncated file.

    Rows may legitimately end early (empty trailing cells of missing markers are sometimes not
    written), so only a last row shorter than every other row and than the header's columns is
    taken as cut short.

    Raises:
        DataError: naming the file, the line and the column counts.
    """
    if len(data_lines) < 2:
        return
    counts = [len(ln.split("\t")) for _, ln in data_lines]
    last = counts[-1]
    if last < n_cols and last < min(counts[:-1]):
        line_no = data_lines[-1][0]
        raise DataError(
            f"{path}, line {line_no}: the last line is truncated ({last} of the {n_cols} "
            f"columns the header describes; the rows before have {min(counts[:-1])} or more): "
            "the file was cut short; re-export it or delete that line"
        )


#: largest relative difference between a ``.trc``'s ``DataRate`` and its Time column's rate
_RATE_TOLERANCE = 0.01


def _check_rate(path: Path, declared: str, rate_hz: float, time: np.ndarray) -> None:
    """The header's ``DataRate`` must be the Time column's rate ``(n - 1) / (t_end - t_0)``
    (robust to times rounded in the file) within 1 %: the filters take the header's rate, so a
    wrong one moves every cut-off. Not checked with one row.

    Raises:
        DataError: naming the file, the header's rate and the times' rate.
    """
    if time.shape[0] < 2:
        return
    data_rate = (time.shape[0] - 1) / (time[-1] - time[0])
    if not abs(rate_hz - data_rate) <= _RATE_TOLERANCE * data_rate:
        raise DataError(
            f"{path}, line 3: header DataRate={declared} Hz but the Time column gives "
            f"{data_rate:.6g} Hz ({time.shape[0]} rows over {time[-1] - time[0]:.6g} s); "
            "correct DataRate or the times"
        )


def _check_steps(path: Path, time: np.ndarray, rate_hz: float, line_numbers: list[int]
                 ) -> None:
    """Every time step must be one sample of the rate, within half a sample (the filters and
    the derivatives take the rows as evenly spaced: a row left out had moved the hip moment by
    up to 98 N·m beside it, and by 28 N·m across the trial through the filter, in a run called
    complete; times rounded to the millisecond stay well within).

    Raises:
        DataError: naming the file, the line after the gap, the two times and the step in
            samples.
    """
    if time.shape[0] < 2 or not np.isfinite(rate_hz) or rate_hz <= 0:
        return
    steps = np.diff(time) * rate_hz
    bad = np.flatnonzero(np.abs(steps - 1.0) > 0.5)
    if bad.size:
        k = int(bad[0])
        raise DataError(
            f"{path}, line {line_numbers[k + 1]}: the time steps from {time[k]:.6g} s to "
            f"{time[k + 1]:.6g} s, {steps[k]:.3g} samples at the DataRate {rate_hz:g} Hz "
            f"({bad.size} such step{'s' if bad.size > 1 else ''} in the file): rows must be "
            "evenly spaced (a frame missing? re-export the trial with every frame, gaps as "
            "empty cells)")


def _trc_header(path: Path, lines: list[str]) -> tuple[dict[str, str], float]:
    """The header fields of a ``.trc`` (lines 2-3) and its ``DataRate``, Hz."""
    if not lines or not lines[0].startswith("PathFileType"):
        raise DataError(f"{path}, line 1: a .trc file starts with 'PathFileType'")
    if len(lines) < 3:
        raise DataError(f"{path}: not a .trc file (fewer than 5 header lines)")
    keys = [k.strip() for k in lines[1].split("\t")]
    values = [v.strip() for v in lines[2].split("\t")]
    header = {k: v for k, v in zip(keys, values, strict=False) if k}
    for required in ("DataRate", "Units"):
        if required not in header:
            raise DataError(f"{path}, line 2: header field {required!r} missing")
    try:
        rate_hz = float(header["DataRate"])
    except ValueError:
        raise DataError(
            f"{path}, line 3: DataRate {header['DataRate']!r} is not a number"
        ) from None
    return header, rate_hz


def read_trc_rate(path: str | os.PathLike[str]) -> float:
    """The ``DataRate`` (Hz) of a ``.trc`` file's header, reading its first three lines only
    (the rate :func:`read_trc` gives and the filters use; a scenario's cut-off is checked
    against it before the trial is read).

    Args:
        path: the file.

    Raises:
        DataError: as :func:`read_trc` for a header without a numeric ``DataRate``.
    """
    path = Path(path)
    try:
        with path.open("rb") as handle:
            lines = [_decode(handle.readline()).rstrip("\r\n") for _ in range(3)]
    except OSError as exc:
        raise DataError(f"{path}: cannot read file ({exc})") from None
    return _trc_header(path, lines)[1]


def read_trc(
    path: str | os.PathLike[str],
    *,
    units: str | None = None,
    check_units: bool = True,
    vertical_axis: int = 1,
) -> MarkerData:
    r"""Read an OpenSim/Motion-Analysis ``.trc`` marker file.

    Layout: line 1 ``PathFileType``; lines 2–3 header keys and values (``DataRate``, ``NumFrames``,
    ``NumMarkers``, ``Units``, ...); line 4 ``Frame#``, ``Time`` and the marker names; line 5 the
    coordinate labels ``X1 Y1 Z1 ...``; then tab-separated rows (an optional blank line first).
    Empty cells (missing markers) become NaN. The times must increase and the header's
    ``DataRate`` must be their rate ``(n - 1) / (t_end - t_0)`` within 1 % (the filters use
    :attr:`MarkerData.rate_hz`).

    Args:
        path: the file.
        units: override the header's ``Units`` (``"mm"``, ``"m"``, ``"cm"``), or ``"auto"`` to take
            the unit the magnitudes indicate when the header's is implausible (warns).
        check_units: run :func:`check_length_units` on the declared unit (default).
        vertical_axis: column of the vertical axis for the unit check (``1`` = Y for OpenSim).

    Returns:
        :class:`MarkerData` in the file's unit (call :meth:`MarkerData.to_metres` or
        :meth:`MarkerData.sagittal`).

    Raises:
        DataError: malformed file (naming the line / marker), non-numeric cell, implausible units,
            time not increasing (naming the line), ``DataRate`` not the times' rate.

    Examples:
        Two markers, two frames at 100 Hz, in mm; the sagittal view is (x forward, y up) in m:

        >>> import tempfile
        >>> from pathlib import Path
        >>> from fccf.motion.io import read_trc
        >>> rows = ["PathFileType\t4\t(X/Y/Z)\twalk.trc",
        ...         "DataRate\tCameraRate\tNumFrames\tNumMarkers\tUnits",
        ...         "100\t100\t2\t2\tmm",
        ...         "Frame#\tTime\tHEEL\t\t\tTOE",
        ...         "\t\tX1\tY1\tZ1\tX2\tY2\tZ2",
        ...         "1\t0.00\t100\t50\t0\t300\t40\t0",
        ...         "2\t0.01\t110\t50\t0\t310\t40\t0"]
        >>> path = Path(tempfile.mkdtemp()) / "walk.trc"
        >>> _ = path.write_text("\n".join(rows) + "\n")
        >>> markers = read_trc(path)
        >>> markers.names, markers.units, markers.rate_hz, markers.n_frames
        (['HEEL', 'TOE'], 'mm', 100.0, 2)
        >>> markers.sagittal()["TOE"]                     # (n_frames, 2), m
        array([[0.3 , 0.04],
               [0.31, 0.04]])
    """
    path = Path(path)
    lines = _read_lines(path)
    if len(lines) < 5:
        raise DataError(f"{path}: not a .trc file (fewer than 5 header lines)")
    header, rate_hz = _trc_header(path, lines)

    name_cells = lines[3].split("\t")
    if len(name_cells) < 2 or name_cells[0].strip() != "Frame#":
        raise DataError(f"{path}, line 4: expected 'Frame#', 'Time' and the marker names")
    names = [c.strip() for c in name_cells[2:] if c.strip()]
    if not names:
        raise DataError(f"{path}, line 4: no marker names")
    if len(set(names)) != len(names):
        dup = sorted({n for n in names if names.count(n) > 1})
        raise DataError(f"{path}, line 4: duplicate marker names {dup}")
    if "NumMarkers" in header:
        try:
            declared_markers = int(float(header["NumMarkers"]))
        except ValueError:
            declared_markers = len(names)
        if declared_markers != len(names):
            raise DataError(
                f"{path}: header NumMarkers={declared_markers} but line 4 names "
                f"{len(names)} markers"
            )
    layout = _trc_layout(lines[3], lines[4], names, path=path)
    n_ax = len(next(iter(layout.values()))) if layout else 3
    first_cols = layout[names[0]] if names else []
    coord_cells = [c.strip() for c in lines[4].split("\t")]
    axes = (
        tuple(re.sub(r"\d+$", "", coord_cells[c]) or f"A{j}" for j, c in enumerate(first_cols))
        if names
        else ("X", "Y", "Z")
    )
    n_cols = max((max(c) for c in layout.values()), default=1) + 1

    rows: list[list[float]] = []
    line_numbers: list[int] = []
    data_lines = [(k, ln) for k, ln in enumerate(lines[5:], start=6) if ln.strip()]
    _check_last_line(path, data_lines, n_cols)
    cols = [0, 1] + [c for name in names for c in layout[name]]
    fast = _trc_rows_fast(data_lines, n_cols, cols)
    if fast is not None:  # (every cell a number or empty: the values of the loop below)
        rows = list(fast)
        line_numbers = [k for k, _ in data_lines]
    for line_no, line in data_lines if fast is None else ():
        cells = line.split("\t")
        if len(cells) < n_cols:
            cells = cells + [""] * (n_cols - len(cells))
        elif len(cells) > n_cols and any(c.strip() for c in cells[n_cols:]):
            raise DataError(
                f"{path}, line {line_no}: {len(cells)} columns, the header describes {n_cols}"
            )
        row = [
            _to_float(cells[0], path=path, line_no=line_no, column="Frame#"),
            _to_float(cells[1], path=path, line_no=line_no, column="Time"),
        ]
        for name in names:
            for j, c in enumerate(layout[name]):
                row.append(
                    _to_float(cells[c], path=path, line_no=line_no, column=f"{name}.{axes[j]}")
                )
        rows.append(row)
        line_numbers.append(line_no)
    if not rows:
        raise DataError(f"{path}: no data rows")
    data = fast if fast is not None else np.asarray(rows, dtype=float)
    time = data[:, 1]
    if np.isnan(time).any():
        bad = int(np.flatnonzero(np.isnan(time))[0])
        raise DataError(f"{path}, line {line_numbers[bad]}: empty Time cell")
    if np.any(np.diff(time) <= 0):
        bad = int(np.flatnonzero(np.diff(time) <= 0)[0]) + 1
        raise DataError(f"{path}, line {line_numbers[bad]}: time does not increase")
    _check_rate(path, header["DataRate"], rate_hz, time)
    _check_steps(path, time, rate_hz, line_numbers)
    if "NumFrames" in header:
        try:
            declared_frames = int(float(header["NumFrames"]))
        except ValueError:
            declared_frames = len(rows)
        if declared_frames > len(rows):
            raise DataError(
                f"{path}: the file ends after {len(rows)} data rows but its header declares "
                f"NumFrames={declared_frames}: the file is cut short (re-export it, or correct "
                "NumFrames on line 3 if the rows are complete)"
            )
        if declared_frames != len(rows):
            warnings.warn(
                f"{path}: header NumFrames={declared_frames} but the file has {len(rows)} rows",
                UserWarning,
                stacklevel=2,
            )
    positions = {
        name: data[:, 2 + k * n_ax : 2 + (k + 1) * n_ax].copy() for k, name in enumerate(names)
    }
    _zeros_as_missing(path, positions, time)
    frame_numbers = data[:, 0]
    frames = (
        frame_numbers.astype(int)
        if np.isfinite(frame_numbers).all()
        else np.arange(1, len(rows) + 1)
    )
    chosen = _resolve_units(
        positions,
        declared=header["Units"],
        units=units,
        check_units=check_units,
        vertical_axis=vertical_axis,
        source=str(path),
    )
    return MarkerData(
        time=time,
        positions=positions,
        units=chosen,
        rate_hz=rate_hz,
        frame_numbers=frames,
        axes=axes,
        source=str(path),
        header=header,
    )


def _zeros_as_missing(path: Path, positions: dict[str, np.ndarray], time: np.ndarray) -> None:
    """A marker at exactly (0, 0, 0) is one some systems write for "not seen" (no marker sits at
    the lab's origin to the last digit): it is made missing (NaN), with a warning naming the
    markers and frames, so that the gap checks see it (read as a position, a thigh marker at 0 in
    five frames had moved the hip moment by 2 N·m/kg in a complete run)."""
    said = []
    for name, xyz in positions.items():
        zero = np.all(xyz == 0.0, axis=1)
        if zero.any():
            xyz[zero] = np.nan
            k = np.flatnonzero(zero)
            said.append(f"{name} ({k.size} frame(s) from t = {time[k[0]]:g} s)")
    if said:
        warnings.warn(f"{path}: marker(s) at exactly (0, 0, 0), taken as not seen (missing): "
                      + ", ".join(said[:6]) + (f" and {len(said) - 6} more" if len(said) > 6
                                               else ""), UserWarning, stacklevel=3)


# --------------------------------------------------------------------------------------------
# OpenSim storage (.sto / .mot)
# --------------------------------------------------------------------------------------------

# Columns that are never angles, whatever inDegrees says: time, translations (``*_tx``), forces,
# centres of pressure / points (``*_px``), torques and moments, speeds of translations.
_NOT_ANGLE = re.compile(
    r"(^time$|_t[xyz]$|force|torque|moment|_p[xyz]$|_v[xyz]$|activation|length|"
    r"^frame)",
    re.IGNORECASE,
)


def _split_cells(line: str) -> list[str]:
    return [c.strip() for c in line.split("\t")] if "\t" in line else line.split()


def _fast_rows(lines: list[str], n_labels: int) -> np.ndarray | None:
    """The data rows parsed in one go when every non-empty line has exactly ``n_labels``
    whitespace-separated numbers (the common case); None otherwise, and the line-by-line parser,
    which names the offending line and column, takes over (same values when both apply)."""
    first = next((ln for ln in lines if ln.strip()), None)
    if first is None:
        return None
    if "\t" in first:
        # the usual OpenSim file: all lines at once, empty lines skipped by the parser; taken
        # only when every non-empty line gave one row (a line of blanks, which the ways below
        # drop, makes the counts differ: those ways then decide)
        n_rows = len(lines) - lines.count("")
        try:
            data = pd.read_csv(io.StringIO("\n".join(lines)), sep="\t", header=None,
                               dtype=np.float64, na_filter=False, low_memory=False).to_numpy()
            if data.shape == (n_rows, n_labels) and not np.isnan(data).any():
                return data
        except (ValueError, pd.errors.ParserError):
            pass
    rows = [ln for ln in lines if ln.strip()]
    text = "\n".join(rows)
    # pandas' C parser (correctly rounded, 3-5x faster); tab-separated rows (what OpenSim
    # writes) split on tabs, which is twice as fast as on any whitespace; anything unusual
    # (a ragged row, a cell that is not a number, a NaN): the next way, then the line parser
    for sep in ("\t", r"\s+") if "\t" in rows[0] else (r"\s+",):
        try:
            data = pd.read_csv(io.StringIO(text), sep=sep, header=None,
                               dtype=np.float64,
                               na_filter=False, low_memory=False).to_numpy()
            if data.shape == (len(rows), n_labels) and not np.isnan(data).any():
                return data
        except (ValueError, pd.errors.ParserError):
            pass
    cells = " ".join(rows).split()
    if len(cells) != len(rows) * n_labels or any(len(r.split()) != n_labels for r in rows):
        return None
    try:
        return np.array(list(map(float, cells))).reshape(len(rows), n_labels)
    except ValueError:
        return None


#: line breaks of str.splitlines besides "\n" (a text with any of them takes the general path)
_OTHER_BREAKS = "\r\x0b\x0c\x1c\x1d\x1e\x85\u2028\u2029"


def _head_end(buf: str | bytes) -> tuple[list[str], int] | None:
    """The lines of a storage file (``buf``: its text, or its bytes when ASCII) up to and
    including its column labels (the first non-blank line after ``endheader``), as str, and the
    offset in ``buf`` of what follows them, when those lines end in ``\n`` only; None otherwise."""
    text = isinstance(buf, str)
    nl = "\n" if text else b"\n"
    lines: list[str] = []
    pos, n, after_end = 0, len(buf), False
    while pos < n:
        j = buf.find(nl, pos)
        if j < 0:
            j = n
        line = buf[pos:j] if text else buf[pos:j].decode("ascii")
        if any(c in line for c in _OTHER_BREAKS):
            return None
        lines.append(line)
        pos = j + 1
        stripped = line.strip()
        if after_end:
            if stripped:
                return lines, pos
        elif stripped.lower() == "endheader":
            after_end = True
    return None


def _storage_head(text: str) -> tuple[list[str], str] | None:
    """The lines of a storage file up to and including its column labels and the text after
    them (:func:`_head_end`); None otherwise (then the whole text is split into lines)."""
    head = _head_end(text)
    return None if head is None else (head[0], text[head[1]:])


#: the line breaks of _OTHER_BREAKS that are ASCII, as bytes
_OTHER_BREAKS_ASCII = tuple(c.encode() for c in _OTHER_BREAKS if c.isascii())


def _fast_bytes(raw: bytes, start: int, n_labels: int) -> np.ndarray | None:
    """The data rows of a storage file from ``raw[start:]`` (the ASCII bytes after its column
    labels), without splitting them into lines or copying them: taken when the rows are
    tab-separated, ``\n`` the only line break and the parse gives ``n_labels`` numbers on every
    line (an empty line, which the parser skips, makes the counts differ: the general way then
    decides); None otherwise."""
    n = len(raw)
    if start >= n or any(raw.find(c, start) >= 0 for c in _OTHER_BREAKS_ASCII):
        return None
    j = raw.find(b"\n", start)
    first = raw[start: n if j < 0 else j].decode("ascii")
    if not first.strip() or "\t" not in first:
        return None
    # the line breaks counted by numpy (bytes.count is a byte-by-byte loop: 5x slower)
    breaks = np.count_nonzero(np.frombuffer(raw, np.uint8, offset=start) == 10)
    n_rows = int(breaks) + (0 if raw.endswith(b"\n") else 1)
    handle = io.BytesIO(raw)
    handle.seek(start)
    data = _tab_rows(handle)
    if data is not None and data.shape == (n_rows, n_labels) and not np.isnan(data).any():
        return data
    return None


def _tab_rows(handle: io.IOBase) -> np.ndarray | None:
    """The tab-separated numbers of ``handle`` (from its position) as ``(n_rows, n_columns)``
    by pandas' C parser, None when it cannot parse them. (Taking the parser's columns without
    the DataFrame ``read_csv`` builds saves ~0.4 ms on the 1501-row GRF file, 2–3 % of the
    OpenSim ID from the files, but needs pandas' private reader API: not done.)"""
    try:
        return pd.read_csv(handle, sep="\t", header=None, dtype=np.float64, na_filter=False,
                           low_memory=False).to_numpy()
    except (ValueError, pd.errors.ParserError):
        return None


@dataclass(frozen=True)
class StorageData:
    """An OpenSim storage file (``.mot``/``.sto``) as read by :func:`read_storage`: the column
    ``labels``, the rows ``data (n_rows, n_columns)`` in the file's units, the table's ``name``,
    the ``header`` ``key=value`` fields, ``in_degrees`` (the header's ``inDegrees``) and the
    ``source`` path; ``label_line`` is the file's line (1-based) of the column labels (0 when
    not known)."""

    labels: list[str]
    data: np.ndarray
    name: str
    header: dict[str, str]
    in_degrees: bool
    source: str
    label_line: int = 0

    def index(self) -> dict[str, int]:
        """Column label -> column of ``data``."""
        return {c: k for k, c in enumerate(self.labels)}

    def line_of(self, row: int) -> int:
        """The file's line (1-based) of data row ``row`` (0-based; blank lines are not rows),
        for error messages: the file is read again (the fast parses keep no line numbers).
        0 when not known (no ``label_line``, the file changed or is gone)."""
        if self.label_line <= 0 or row < 0:
            return 0
        try:
            lines = _read_text(Path(self.source)).splitlines()
        except DataError:
            return 0
        k = -1
        for line_no, line in enumerate(lines[self.label_line:], start=self.label_line + 1):
            if line.strip():
                k += 1
                if k == row:
                    return line_no
        return 0

    def where(self, row: int) -> str:
        """``"line N"`` of data row ``row`` (0-based) for messages, ``"data row k"`` (1-based)
        when the line is not known (:meth:`line_of`)."""
        line_no = self.line_of(row)
        return f"line {line_no}" if line_no else f"data row {row + 1}"


def read_storage(path: str | os.PathLike[str]) -> StorageData:
    """The numbers of an OpenSim storage file without a DataFrame (for code that works on the
    arrays): the format, checks and errors of :func:`read_mot`, values as stored (no angle
    conversion).

    Args:
        path: the ``.mot`` / ``.sto`` file.

    Returns:
        The :class:`StorageData` (labels, rows ``(n_rows, n_columns)``, name, header,
        ``in_degrees``, source).

    Raises:
        DataError: as :func:`read_mot`.
    """
    return _read_storage(Path(path), stacklevel=3)


def _read_storage(path: Path, *, stacklevel: int) -> StorageData:
    path = Path(path)
    raw = _read_bytes(path)
    # an ASCII file (what OpenSim writes): the header decoded alone and the rows parsed from
    # the bytes at once (no copies of the text: less memory to take from the system and give
    # back in every read); anything else, or rows that are not plain: the text below
    head_ascii = _head_end(raw) if raw.isascii() else None
    if head_ascii is not None:
        lines = head_ascii[0]
        end, header, name, label_index, labels = _storage_labels(path, lines)
        data = _fast_bytes(raw, head_ascii[1], len(labels))
        if data is not None:
            return _storage_data(path, labels, data, name, header, stacklevel + 1,
                                 label_index + 1)
    content = _decode(raw)
    # the header and labels as lines; the rows, when plain, parsed from the text at once
    head = _storage_head(content)
    lines, rest = head if head is not None else (content.splitlines(), None)
    end, header, name, label_index, labels = _storage_labels(path, lines)
    rows: list[list[float]] = []
    # (rows that are ASCII after a header that is not: the same parse from their bytes)
    data = (_fast_bytes(rest.encode("ascii"), 0, len(labels))
            if rest is not None and rest.isascii() else None)
    if data is None:
        if rest is not None:  # the general way: every line
            lines = content.splitlines()
        data = _fast_rows(lines[label_index + 1 :], len(labels))
    for line_no, line in enumerate(lines[label_index + 1 :], start=label_index + 2):
        if data is not None:
            break
        if not line.strip():
            continue
        cells = _split_cells(line)
        while len(cells) > len(labels) and not cells[-1]:
            cells.pop()
        if len(cells) != len(labels):
            raise DataError(
                f"{path}, line {line_no}: {len(cells)} values but {len(labels)} column labels"
            )
        rows.append(
            [
                _to_float(c, path=path, line_no=line_no, column=lab)
                for c, lab in zip(cells, labels, strict=True)
            ]
        )
    if data is None:
        data = np.asarray(rows, dtype=float).reshape(len(rows), len(labels))
    return _storage_data(path, labels, data, name, header, stacklevel + 1, label_index + 1)


def _storage_labels(path: Path, lines: list[str]
                    ) -> tuple[int, dict[str, str], str, int, list[str]]:
    """From a storage file's lines up to (at least) its column labels: the ``endheader`` line,
    the header fields, the table name, the labels' line and the labels."""
    end = next((i for i, ln in enumerate(lines) if ln.strip().lower() == "endheader"), None)
    if end is None:
        raise DataError(f"{path}: no 'endheader' line: not an OpenSim storage file")
    header: dict[str, str] = {}
    name = ""
    for i, line in enumerate(lines[:end]):
        text = line.strip()
        if "=" in text:
            key, _, value = text.partition("=")
            header[key.strip()] = value.strip()
        elif i == 0 and text:
            name = text
    label_index = next((i for i in range(end + 1, len(lines)) if lines[i].strip()), None)
    if label_index is None:
        raise DataError(f"{path}: no column labels after 'endheader'")
    labels = [c for c in _split_cells(lines[label_index]) if c]
    if len(set(labels)) != len(labels):
        dup = sorted({c for c in labels if labels.count(c) > 1})
        raise DataError(f"{path}, line {label_index + 1}: duplicate column labels {dup}")
    return end, header, name, label_index, labels


def _row_where(st: StorageData, row: int) -> str:
    """``"<file>, line N"`` of data row ``row`` (:meth:`StorageData.where`)."""
    return f"{st.source}, {st.where(row)}"


def _storage_data(path: Path, labels: list[str], data: np.ndarray, name: str,
                  header: dict[str, str], stacklevel: int, label_line: int) -> StorageData:
    """The :class:`StorageData`, after the header's row and column counts and the ``time``
    column (finite, strictly increasing; naming the line) are checked."""
    for key, actual in (("nRows", data.shape[0]), ("nColumns", len(labels))):
        if key in header:
            try:
                declared = int(float(header[key]))
            except ValueError:
                continue
            if key == "nRows" and declared > actual:
                raise DataError(
                    f"{path}: the file ends after {actual} data rows but its header declares "
                    f"nRows={declared}: the file is cut short (re-export it, or correct nRows if "
                    "the rows are complete)"
                )
            if key == "nRows" and declared < actual:  # (OpenSim reads the first nRows only:
                # the same file would give another trial there)
                raise DataError(
                    f"{path}: its header declares nRows={declared} but the file has {actual} "
                    f"data rows: OpenSim reads only the first {declared}; correct nRows, or cut "
                    "the rows it should not read"
                )
            if declared != actual:
                warnings.warn(
                    f"{path}: header {key}={declared} but the file has {actual}",
                    UserWarning,
                    stacklevel=stacklevel,
                )
    in_degrees = header.get("inDegrees", "no").strip().lower() in ("yes", "true", "1")
    st = StorageData(labels, data, name, header, in_degrees, str(path), label_line)
    if "time" in labels and data.shape[0] > 0:
        time = data[:, labels.index("time")]
        bad = np.flatnonzero(~np.isfinite(time))
        if bad.size:
            raise DataError(f"{_row_where(st, int(bad[0]))}: time is not finite "
                            f"({float(time[bad[0]])!r})")
        bad = np.flatnonzero(np.diff(time) <= 0)
        if bad.size:
            k = int(bad[0]) + 1
            raise DataError(f"{_row_where(st, k)}: time does not increase "
                            f"(t = {float(time[k])!r} s after {float(time[k - 1])!r} s)")
    return st


def read_mot(
    path: str | os.PathLike[str],
    *,
    to_radians: bool = False,
    angle_columns: list[str] | None = None,
) -> pd.DataFrame:
    r"""Read an OpenSim storage file (``.mot`` or ``.sto``) into a DataFrame.

    The header runs up to a line ``endheader``: an optional first line with the table's name,
    then ``key=value`` lines (``version``, ``nRows``, ``nColumns``, ``inDegrees``, ...) and free
    text. The next line holds the column labels; rows are whitespace- or tab-separated numbers.

    Angles: OpenSim writes ``inDegrees=yes`` when its rotational columns are in degrees (the IK
    output ``*_IK.mot`` does). With ``to_radians=True`` and ``inDegrees=yes`` the angle columns are
    converted to rad; otherwise values are returned as stored. Which columns are angles is not in
    the file (OpenSim takes it from the model): pass ``angle_columns``, or by default every column
    is taken as an angle except ``time`` and names that denote translations or loads
    (``*_tx/_ty/_tz``, ``*force*``, ``*torque*``, ``*moment*``, ``*_px/_py/_pz``, ``*_vx/_vy/_vz``,
    ``*activation*``, ``*length*``).

    Returns:
        The table; ``df.attrs`` holds ``name``, ``header`` (dict of the ``key=value`` fields),
        ``source``, ``in_degrees`` (whether the returned angle columns are in degrees) and
        ``converted_columns`` (the columns converted to rad).

    Raises:
        DataError: missing ``endheader``, ragged or non-numeric rows (naming line and column), a
            ``time`` column that is not finite or not strictly increasing (naming the line), an
            unknown column in ``angle_columns``.

    Examples:
        An IK result in degrees: the knee angle is converted (90° = π/2 rad), the pelvis
        translation (``*_tx``) is not:

        >>> import tempfile
        >>> from pathlib import Path
        >>> import numpy as np
        >>> from fccf.motion.io import read_mot
        >>> path = Path(tempfile.mkdtemp()) / "ik.mot"
        >>> _ = path.write_text("ik\nversion=1\nnRows=2\nnColumns=3\ninDegrees=yes\n"
        ...                     "endheader\ntime\tknee_angle_r\tpelvis_tx\n"
        ...                     "0.0\t90\t0.5\n0.01\t45\t0.51\n")
        >>> ik = read_mot(path, to_radians=True)
        >>> ik["knee_angle_r"].to_numpy() / np.pi
        array([0.5 , 0.25])
        >>> ik["pelvis_tx"].to_numpy(), ik.attrs["converted_columns"]
        (array([0.5 , 0.51]), ['knee_angle_r'])
    """
    st = _read_storage(Path(path), stacklevel=3)
    path, labels, header = Path(st.source), st.labels, st.header
    table = pd.DataFrame(st.data, columns=labels)
    in_degrees = st.in_degrees
    converted: list[str] = []
    if angle_columns is not None:
        missing = [c for c in angle_columns if c not in table.columns]
        if missing:
            raise DataError(f"{path}: angle columns {missing} not in the file")
    if to_radians and in_degrees:
        if angle_columns is None:
            angle_columns = [c for c in labels if not _NOT_ANGLE.search(c)]
        for column in angle_columns:
            table[column] = np.deg2rad(table[column].to_numpy())
        converted = list(angle_columns)
        in_degrees = False
    table.attrs.update(
        name=st.name,
        header=header,
        source=str(path),
        in_degrees=in_degrees,
        converted_columns=converted,
    )
    return table

def read_sto(
    path: str | os.PathLike[str],
    *,
    to_radians: bool = False,
    angle_columns: list[str] | None = None,
) -> pd.DataFrame:
    """Read an OpenSim ``.sto`` storage file; same format and arguments as :func:`read_mot`.

    Args:
        path: the ``.sto`` file.
        to_radians: convert the angle columns to rad when the file says ``inDegrees=yes``.
        angle_columns: the columns that are angles (default: :func:`read_mot`'s rule).
    """
    return read_mot(path, to_radians=to_radians, angle_columns=angle_columns)


def write_sto(
    path: str | os.PathLike[str],
    table: pd.DataFrame | Mapping[str, np.ndarray],
    *,
    in_degrees: bool = False,
    name: str | None = None,
) -> Path:
    """Write a table as an OpenSim storage file (``.sto``/``.mot``) readable by OpenSim.

    Header: the table name, ``version=1``, ``nRows``, ``nColumns`` (including ``time``),
    ``inDegrees=yes|no`` (say what the angle columns of ``table`` are in; nothing is converted),
    ``endheader``; then the tab-separated labels and rows. Values are written with the shortest
    representation that reads back to the same float. The file is written to a temporary file in
    the same folder and moved into place with :func:`os.replace`, so a reader never sees half a
    file.

    Args:
        path: destination.
        table: DataFrame (or mapping of column -> ``(n_rows,)`` array) with a ``time`` column
            (or a DataFrame index named ``time``), strictly increasing.
        in_degrees: value of the ``inDegrees`` header field.
        name: table name on the first line (default: the file's stem).

    Returns:
        The path written.

    Raises:
        DataError: no ``time`` column, time not increasing, non-numeric column, label with a tab or
            newline.
    """
    path = Path(path)
    if isinstance(table, pd.DataFrame):
        frame = table.copy()
        if "time" not in frame.columns and frame.index.name == "time":
            frame = frame.reset_index()
    else:
        try:
            frame = pd.DataFrame({k: np.asarray(v) for k, v in table.items()})
        except ValueError as exc:
            raise DataError(f"{path}: columns of different lengths ({exc})") from None
    if "time" not in frame.columns:
        raise DataError(f"{path}: the table has no 'time' column")
    frame = frame[["time"] + [c for c in frame.columns if c != "time"]]
    for column in frame.columns:
        label = str(column)
        if any(ch in label for ch in "\t\r\n") or not label.strip():
            raise DataError(f"{path}: column label {label!r} is empty or contains a tab/newline")
        if not pd.api.types.is_numeric_dtype(frame[column]) or pd.api.types.is_bool_dtype(
            frame[column]
        ):
            raise DataError(f"{path}: column {label!r} is not numeric")
    time = frame["time"].to_numpy(dtype=float)
    if len(time) > 1 and np.any(np.diff(time) <= 0):
        bad = int(np.flatnonzero(np.diff(time) <= 0)[0]) + 1
        raise DataError(f"{path}: time does not increase at row {bad} (t={time[bad]!r})")
    title = name if name is not None else path.stem
    if "\n" in title or "=" in title:
        raise DataError(f"{path}: table name {title!r} contains a newline or '='")
    header = (
        f"{title}\nversion=1\nnRows={len(frame)}\nnColumns={frame.shape[1]}\n"
        f"inDegrees={'yes' if in_degrees else 'no'}\nendheader\n"
    )
    body = frame.to_csv(sep="\t", index=False, lineterminator="\n", na_rep="NaN")
    path.parent.mkdir(parents=True, exist_ok=True)
    atomic_write_text(path, header + body, newline="\n")
    return path


# --------------------------------------------------------------------------------------------
# Force plates (OpenSim GRF .mot)
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True, eq=False)
class ForcePlateData:
    """One force plate's load from an OpenSim GRF file (global axes of the file).

    Attributes:
        time: ``(n,)`` s.
        force: ``(n, 3)`` N, force applied to the body (``<prefix>ground_force_v[xyz]``).
        cop: ``(n, 3)`` m, point of application / centre of pressure
            (``<prefix>ground_force_p[xyz]``).
        torque: ``(n, 3)`` N·m, the free torque (``<prefix>ground_torque_[xyz]``); zeros if absent.
        plate: the column prefix (``""`` for the first plate, ``"1_"`` for the second).
        source: file name.
        axes: names of the file axes.
    """

    time: np.ndarray
    force: np.ndarray
    cop: np.ndarray
    torque: np.ndarray
    plate: str = ""
    source: str = ""
    axes: tuple[str, ...] = ("X", "Y", "Z")

    @property
    def rate_hz(self) -> float:
        """Mean sampling rate ``(n - 1) / (t_end - t_0)`` (robust to times rounded in the file)."""
        if len(self.time) < 2 or self.time[-1] <= self.time[0]:
            return math.nan
        return float((len(self.time) - 1) / (self.time[-1] - self.time[0]))

    def sagittal(
        self, *, forward: str = "X", up: str = "Y"
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Sagittal components: ``force (n, 2)`` N, ``cop (n, 2)`` m, ``free_moment (n,)`` N·m.

        The free moment is the torque component about ``forward × up`` (the axis to the subject's
        right, towards a viewer on the right side), i.e. counter-clockwise positive as seen from the
        right: for OpenSim's X forward, Y up this is ``ground_torque_z``.
        """
        source = self.source or "force plate"
        e_fwd = _axis_vector(forward, self.axes, source=source)
        e_up = _axis_vector(up, self.axes, source=source)
        if abs(float(e_fwd @ e_up)) > 0:
            raise DataError(f"{source}: forward axis {forward!r} and up axis {up!r} are the same")
        basis = np.stack([e_fwd, e_up], axis=1)
        normal = np.cross(e_fwd, e_up)
        return self.force @ basis, self.cop @ basis, self.torque @ normal


def _plate_prefix(plate: int | str) -> str:
    if isinstance(plate, bool):
        raise DataError(f"plate must be an int or a column prefix, not {plate!r}")
    if isinstance(plate, int):
        if plate < 0:
            raise DataError(f"plate index must be >= 0, not {plate}")
        return "" if plate == 0 else f"{plate}_"
    return plate


_INFIX_PLATE = re.compile(r"^ground_force_([A-Za-z0-9]+)_vx$")


def grf_plates(columns: Sequence[str]) -> list[str]:
    """The plates of a GRF table's ``columns``, as :func:`read_grf_mot` takes them: the prefixes of
    ``<prefix>ground_force_vx`` (OpenSim's ``ground_force_vx``, ``1_ground_force_vx``, ...), then
    ``<id>_`` for each ``ground_force_<id>_vx`` (the side written inside the name, as in
    ``ground_force_r_vx``, ``ground_force_l_vx``), in the columns' order."""
    suffix = "ground_force_vx"
    out = [c[: -len(suffix)] for c in columns if c.endswith(suffix)]
    for c in columns:
        m = _INFIX_PLATE.match(c)
        if m and f"{m.group(1)}_" not in out:
            out.append(f"{m.group(1)}_")
    return out


def _plate_columns(prefix: str, columns: Sequence[str]) -> tuple[list[str], list[str], list[str]]:
    """Force, point and torque column names of the plate ``prefix``: ``<prefix>ground_force_vx``
    ..., or, when those are absent and ``ground_force_<id>_vx`` is there (``prefix = "<id>_"``),
    ``ground_force_<id>_vx, ..., ground_force_<id>_px, ..., ground_torque_<id>_x``."""
    force = [f"{prefix}ground_force_v{a}" for a in "xyz"]
    if force[0] not in columns and prefix.endswith("_") and len(prefix) > 1:
        pid = prefix[:-1]
        infix = f"ground_force_{pid}_vx"
        if infix in columns:
            return ([f"ground_force_{pid}_v{a}" for a in "xyz"],
                    [f"ground_force_{pid}_p{a}" for a in "xyz"],
                    [f"ground_torque_{pid}_{a}" for a in "xyz"])
    return (force, [f"{prefix}ground_force_p{a}" for a in "xyz"],
            [f"{prefix}ground_torque_{a}" for a in "xyz"])


#: Length units a GRF ``.mot`` may declare (its header's ``units=``), as metres per unit: the
#: marker units and their spelled-out names.
GRF_LENGTH_UNITS: dict[str, float] = {
    **LENGTH_UNITS, "meters": 1.0, "metres": 1.0, "meter": 1.0, "metre": 1.0,
    "centimeters": 0.01, "centimetres": 0.01, "millimeters": 0.001, "millimetres": 0.001,
}
#: No force plate's centre of pressure lies this far from the lab origin (m): a file whose
#: loaded frames put it farther is in another length unit.
GRF_MAX_COP_M = 20.0
#: A ground reaction loads its foot when its force exceeds this (N): the frames
#: :data:`GRF_MAX_COP_M`'s test and the osim ExternalForce side check
#: (:mod:`fccf.bodies.osim`) judge the centre of pressure in.
LOADED_FORCE_N = 50.0


def _grf_unit(table: pd.DataFrame, units: str | None, path: Path
              ) -> tuple[str, float, bool]:
    """The length unit of a GRF table's points (``units``, else its header's ``units=`` field,
    any case, else m: OpenSim's S.I. convention), its metres per unit, and whether it was
    declared (given or in the header)."""
    given = units
    if given is None:
        header = table.attrs.get("header", {}) or {}
        given = next((str(v) for k, v in header.items() if str(k).strip().lower() == "units"),
                     None)
        if given is None:
            return "m", 1.0, False
        where = "header units="
    else:
        where = "units="
    key = str(given).strip().lower()
    if key not in GRF_LENGTH_UNITS:
        raise GrfUnitError(f"{path}: unknown length unit {where}{given!r} (known: "
                           f"{', '.join(GRF_LENGTH_UNITS)})")
    return key, GRF_LENGTH_UNITS[key], True


def _check_cop_unit(path: Path, plate: str, force: np.ndarray, cop_m: np.ndarray, unit: str,
                    point_cols: list[str], declared: bool) -> None:
    """Refuse a plate whose centre of pressure, in metres, lies beyond :data:`GRF_MAX_COP_M`
    from the origin in the median loaded frame (a GRF written in mm read as m), naming the
    column, the value and the unit it looks like."""
    with np.errstate(over="ignore", invalid="ignore"):  # (NaN rows: not loaded; inf: loaded)
        loaded = np.linalg.norm(force, axis=1) > LOADED_FORCE_N
    if not loaded.any():
        return
    with np.errstate(invalid="ignore"):
        med = np.nanmedian(np.abs(cop_m[loaded]), axis=0)
    if not np.isfinite(med).any() or np.nanmax(med) <= GRF_MAX_COP_M:
        return
    j = int(np.nanargmax(med))
    factor = GRF_LENGTH_UNITS[unit]
    guess = next((u for u in ("mm", "cm") if np.nanmax(med) / factor * LENGTH_UNITS[u]
                  <= GRF_MAX_COP_M), None)
    how = (f"the file looks to be in {guess!r}: " if guess else "") + (
        "correct its header's units= field" if declared else
        f"declare the unit with a header line 'units={guess or 'mm'}' before endheader")
    raise GrfUnitError(
        f"{path}: plate {plate!r}: centre of pressure {point_cols[j]} {med[j]:.4g} m from the "
        f"origin (median of the {int(loaded.sum())} frames with a force above "
        f"{LOADED_FORCE_N:g} N, "
        f"read in {unit!r}); no plate lies {GRF_MAX_COP_M:g} m away: {how}")


def read_grf_mot(path: str | os.PathLike[str], *, plate: int | str = 0,
                 units: str | None = None) -> ForcePlateData:
    """Read one plate's force, centre of pressure and free torque from an OpenSim GRF ``.mot``.

    OpenSim's GRF files name the first plate's columns ``ground_force_vx, ground_force_vy,
    ground_force_vz, ground_force_px, ..., ground_torque_x, ...`` and the next ones with a prefix
    (``1_ground_force_vx``, ...). In the Gait10dof18musc trial the first plate is applied to the
    right foot (``calcn_r``) and ``1_`` to the left (``subject01_walk_grf.xml``). Files that write
    the plate inside the name (``ground_force_r_vx``, ``ground_force_r_px``, ``ground_torque_r_x``)
    are read with ``plate="r_"`` (:func:`grf_plates` lists a file's plates).

    Units: forces in N; points in m and torques in N·m (OpenSim's S.I. convention), or in the
    length unit the header declares with a ``units=`` line (``mm``, ``cm``, ``m``, ``in`` or
    their names, e.g. ``millimeters``; torques then in N·that unit), converted to m and N·m.
    A plate whose centre of pressure lies more than :data:`GRF_MAX_COP_M` from the origin in
    its median loaded frame (force above 50 N) is refused, naming the unit it looks like: a
    file in mm read as m had failed later, with distances of hundreds of metres.

    Args:
        path: the GRF file.
        plate: ``0`` (no prefix), ``1`` (prefix ``"1_"``), ... or the prefix itself (``"1_"``,
            ``"r_"``).
        units: the points' length unit, overriding the header's (None: the header's, else m).

    Raises:
        DataError: the plate's force or point columns are missing (the message lists the plates
            present); :class:`GrfUnitError`: an unknown unit, a centre of pressure beyond
            :data:`GRF_MAX_COP_M`.
    """
    path = Path(path)
    table = read_mot(path)
    return _plate_from_table(table, path, plate, _grf_unit(table, units, path))


def read_grf_plates(path: str | os.PathLike[str], *, units: str | None = None,
                    table: pd.DataFrame | None = None) -> list[ForcePlateData]:
    """Every plate of an OpenSim GRF ``.mot`` (:func:`grf_plates`' order), the file read once;
    each as :func:`read_grf_mot` reads it (units, checks).

    Args:
        path: the GRF file.
        units: the points' length unit, overriding the header's (None: the header's, else m).
        table: the file as :func:`read_mot` read it, when already read (not read again).

    Raises:
        DataError: no force plate columns, or as :func:`read_grf_mot`.
    """
    path = Path(path)
    table = read_mot(path) if table is None else table
    prefixes = grf_plates(list(table.columns))
    if not prefixes:
        raise DataError(f"{path}: no force plate columns (*ground_force_vx, or "
                        "ground_force_<plate>_vx)")
    unit = _grf_unit(table, units, path)
    return [_plate_from_table(table, path, p, unit) for p in prefixes]


def _plate_from_table(table: pd.DataFrame, path: Path, plate: int | str,
                      unit: tuple[str, float, bool]) -> ForcePlateData:
    """One plate of a read GRF table (:func:`read_grf_mot`), points and torques in m, N·m
    (``unit``: :func:`_grf_unit`'s)."""
    prefix = _plate_prefix(plate)
    force_cols, point_cols, torque_cols = _plate_columns(prefix, list(table.columns))
    missing = [c for c in force_cols + point_cols if c not in table.columns]
    if missing:
        plates = sorted({repr(p) for p in grf_plates(list(table.columns))})
        raise DataError(
            f"{path}: plate {plate!r}: columns {missing} not found; plates present (column "
            f"prefixes): {', '.join(plates) or 'none'}"
        )
    if "time" not in table.columns:
        raise DataError(f"{path}: no 'time' column")
    present_torque = [c in table.columns for c in torque_cols]
    if all(present_torque):
        torque = table[torque_cols].to_numpy(dtype=float)
    elif not any(present_torque):  # (said: a plate's free torque moves the moments, e.g.
        # subject01's left leg by up to 6.9 N·m)
        torque = np.zeros((len(table), 3))
        warnings.warn(f"{path}: plate {plate!r} has no ground_torque columns: its free torque "
                      "is taken as 0", UserWarning, stacklevel=3)
    else:
        absent = [c for c, ok in zip(torque_cols, present_torque, strict=True) if not ok]
        raise DataError(f"{path}: plate {plate!r}: torque columns {absent} missing")
    name, factor, declared = unit
    force = table[force_cols].to_numpy(dtype=float)
    cop = table[point_cols].to_numpy(dtype=float)
    if factor != 1.0:
        cop = cop * factor
        torque = torque * factor
    _check_cop_unit(path, prefix, force, cop, name, point_cols, declared)
    return ForcePlateData(
        time=table["time"].to_numpy(dtype=float),
        force=force,
        cop=cop,
        torque=torque,
        plate=prefix,
        source=str(path),
    )


# --------------------------------------------------------------------------------------------
# C3D (optional dependency ezc3d)
# --------------------------------------------------------------------------------------------


def _import_ezc3d():
    try:
        return importlib.import_module("ezc3d")
    except ImportError:
        raise OptionalDependencyError(
            "reading C3D files needs the optional package 'ezc3d': pip install \"musclealloc[c3d]\""
        ) from None


def _open_c3d(path: Path) -> object:
    """The ezc3d object of ``path``; a missing or unreadable file is a :class:`DataError`."""
    ezc3d = _import_ezc3d()
    if not path.is_file():
        raise DataError(f"{path}: file not found")
    try:
        return ezc3d.c3d(str(path))
    except Exception as exc:  # ezc3d raises plain RuntimeError / IOError
        raise DataError(f"{path}: cannot read C3D file ({exc})") from None


def read_c3d_rates(path: str | os.PathLike[str]) -> tuple[float | None, float | None]:
    """``POINT:RATE`` and ``ANALOG:RATE`` (Hz) of a C3D file, the rates :func:`read_c3d` (the
    markers' ``rate_hz``) and :func:`read_c3d_force_plates` (the plates' sample times) use,
    without reading the markers or the plates (a scenario's cut-offs are checked against them
    before the trial is read; ezc3d itself reads the whole file: it has no header-only reader).

    Args:
        path: the ``.c3d`` file.

    Returns:
        ``(point_rate, analog_rate)``; a parameter that is missing, empty or not > 0 is None.

    Raises:
        OptionalDependencyError: ezc3d is not installed.
        DataError: the file is missing or cannot be read.
    """
    params = _open_c3d(Path(path))["parameters"]
    rate_point, rate_analog = (_c3d_rate(params[g]["RATE"]["value"])
                               if g in params and "RATE" in params[g] else None
                               for g in ("POINT", "ANALOG"))
    return rate_point, rate_analog


def _c3d_rate(value: object) -> float | None:
    """The first value of a ``RATE`` parameter, Hz (None: empty, not a number or not > 0, as
    ezc3d writes ``ANALOG:RATE`` for a file without analogs)."""
    if value is None or not np.size(value):
        return None
    try:
        rate = float(np.ravel(np.asarray(value, dtype=float))[0])
    except (TypeError, ValueError):
        return None
    return rate if math.isfinite(rate) and rate > 0 else None


def read_c3d(
    path: str | os.PathLike[str],
    *,
    units: str | None = None,
    check_units: bool = True,
    vertical_axis: int = 2,
) -> MarkerData:
    """Read the marker trajectories (``POINT`` data) of a C3D file with ``ezc3d``.

    ``ezc3d`` is imported only when this function is called; without it an
    :class:`OptionalDependencyError` says to ``pip install "musclealloc[c3d]"``.

    Labels come from ``POINT:LABELS``, the rate from ``POINT:RATE`` and the unit from
    ``POINT:UNITS`` (``"mm"`` when the parameter is empty, the C3D default). Samples whose residual
    is negative (the C3D mark of an invalid point) become NaN. Time is
    ``(first_frame + i) / rate``; ``frame_numbers`` are 1-based. Analog / force-plate channels are
    not read.

    Args:
        path: the file.
        units: override ``POINT:UNITS`` (or ``"auto"``), as in :func:`read_trc`.
        check_units: run :func:`check_length_units`.
        vertical_axis: column of the vertical axis for the unit check (``2`` = Z, usual in C3D).

    Raises:
        OptionalDependencyError: ezc3d is not installed.
        DataError: the file cannot be read or has no points.
    """
    path = Path(path)
    c3d = _open_c3d(path)
    point = c3d["parameters"]["POINT"]
    labels = [str(x).strip() for x in point["LABELS"]["value"]]
    rate = point["RATE"]["value"]
    rate_hz = float(np.ravel(rate)[0]) if np.size(rate) else math.nan
    unit_values = point.get("UNITS", {}).get("value", [])
    declared = str(unit_values[0]).strip() if len(unit_values) else "mm"
    points = np.asarray(c3d["data"]["points"], dtype=float)  # (4, n_markers, n_frames)
    if points.ndim != 3 or points.shape[1] == 0:
        raise DataError(f"{path}: the C3D file has no marker points")
    if len(labels) < points.shape[1]:
        labels += [f"marker{i + 1}" for i in range(len(labels), points.shape[1])]
    residuals = c3d["data"].get("meta_points", {}).get("residuals")
    xyz = points[:3].copy()
    if residuals is not None and np.size(residuals):
        invalid = np.asarray(residuals, dtype=float)[0] < 0
        xyz[:, invalid] = np.nan
    first = int(c3d["header"]["points"].get("first_frame", 0))
    n_frames = points.shape[2]
    time = (first + np.arange(n_frames)) / rate_hz
    positions: dict[str, np.ndarray] = {}
    for k, label in enumerate(labels[: points.shape[1]]):
        if label in positions:
            raise DataError(f"{path}: duplicate marker label {label!r} in POINT:LABELS")
        positions[label] = xyz[:, k, :].T.copy()
    chosen = _resolve_units(
        positions,
        declared=declared,
        units=units,
        check_units=check_units,
        vertical_axis=vertical_axis,
        source=str(path),
    )
    return MarkerData(
        time=time,
        positions=positions,
        units=chosen,
        rate_hz=rate_hz,
        frame_numbers=first + 1 + np.arange(n_frames),
        axes=("X", "Y", "Z"),
        source=str(path),
        header={"POINT:UNITS": declared, "POINT:RATE": str(rate_hz)},
    )


def _c3d_param(group: Mapping, name: str, path: Path) -> np.ndarray:
    if name not in group:
        raise DataError(f"{path}: no FORCE_PLATFORM:{name} parameter")
    return np.asarray(group[name]["value"])


def _moment_unit_factor(unit: str, length_unit: str, *, source: str, channel: str) -> float:
    """N·m per unit of an analog moment channel (``Nmm``, ``N.mm``, ``Nm``, ...; empty: N times
    the ``POINT:UNITS`` length)."""
    text = unit.strip().replace(".", "").replace("*", "").replace("·", "").replace(" ", "")
    if not text:
        return _unit_factor(length_unit, source=source)
    if text.lower().startswith("n") and text[1:] in LENGTH_UNITS:
        return LENGTH_UNITS[text[1:]]
    raise DataError(f"{source}: analog channel {channel!r}: moment unit {unit!r} not understood "
                    "(N·m, N·mm, ...)")


#: The analog channels of one plate, in ``FORCE_PLATFORM:CHANNEL`` order, for each supported
#: ``FORCE_PLATFORM:TYPE`` (C3D User Guide, "FORCE_PLATFORM:TYPE"; types 6 and 7 as Visual3D's
#: documentation defines them, the C3D guide listing only 1–4).
_PLATE_CHANNELS: dict[int, tuple[str, ...]] = {
    1: ("Fx", "Fy", "Fz", "Px", "Py", "Tz"),
    2: ("Fx", "Fy", "Fz", "Mx", "My", "Mz"),
    3: ("Fx12", "Fx34", "Fy14", "Fy23", "Fz1", "Fz2", "Fz3", "Fz4"),
    4: ("Fx", "Fy", "Fz", "Mx", "My", "Mz"),
    6: tuple(f"F{a}{i}" for i in range(1, 5) for a in "xyz"),
    7: ("Fx12", "Fx34", "Fy14", "Fy23", "Fz1", "Fz2", "Fz3", "Fz4"),
}
#: Size of the square ``CAL_MATRIX`` a type applies to its channels (``W = CAL · V``).
_PLATE_CAL: dict[int, int] = {4: 6, 6: 12, 7: 8}
#: What each channel of a type is: force (N), moment (N·length) or length (type 1's CoP).
_CHANNEL_KIND: dict[int, str] = {1: "FFFLLM", 2: "FFFMMM", 3: "F" * 8, 4: "FFFMMM",
                                 6: "F" * 12, 7: "F" * 8}
_TYPE5 = ("5 (8 channels CZ, DZ, AZ, BZ, YAC, XDC, XAB, YBD with a 6 x 8 CAL_MATRIX) is "
          "not supported: the C3D User Guide does not define it, and the one description found "
          "(Visual3D's) leaves open the point its moments are about and their units")
# Sensor positions (plate axes, units of a, b) of the four corner sensors of types 3, 6, 7:
# 1 (+a, +b), 2 (−a, +b), 3 (−a, −b), 4 (+a, −b), the quadrants of the CORNERS numbering.
_SENSOR_SIGNS = np.array([[1.0, 1.0], [-1.0, 1.0], [-1.0, -1.0], [1.0, -1.0]])


def _plate_origin(fp: Mapping, k: int, name: str, kind: int, path: Path) -> np.ndarray:
    """Plate ``k``'s column of ``FORCE_PLATFORM:ORIGIN`` (``POINT:UNITS``, plate axes)."""
    values = np.asarray(fp["ORIGIN"]["value"], dtype=float) if "ORIGIN" in fp else np.zeros(0)
    what = "a, b, az0: sensor offsets and depth" if kind in (3, 6, 7) else (
        "the sensor origin -> surface centre vector")
    if values.size < 3 * (k + 1) or values.size % 3:
        raise DataError(f"{path}: force plate {name}: type {kind} needs FORCE_PLATFORM:ORIGIN "
                        f"({what}) for plate {k + 1}; the parameter holds {values.size} values")
    return values.reshape(3, -1, order="F")[:, k]


def _plate_cal(fp: Mapping, k: int, name: str, kind: int, path: Path) -> np.ndarray:
    """Plate ``k``'s ``n × n`` ``CAL_MATRIX`` (column order in the file, as the guide says).

    A file mixing types stores the largest size; a smaller type's matrix is then the top-left
    block, the rest of its slice zero."""
    size = _PLATE_CAL[kind]
    cal = np.asarray(fp["CAL_MATRIX"]["value"], dtype=float) if "CAL_MATRIX" in fp else (
        np.zeros(0))
    if cal.ndim == 2:
        cal = cal[:, :, None]
    shape = " x ".join(map(str, cal.shape)) if cal.size else "empty"
    if cal.ndim != 3 or cal.shape[0] < size or cal.shape[1] < size or cal.shape[2] <= k:
        raise DataError(f"{path}: force plate {name}: type {kind} needs FORCE_PLATFORM:CAL_MATRIX "
                        f"({size} x {size}) for plate {k + 1} (the parameter is {shape})")
    block = cal[:, :, k]
    if np.any(block[size:, :]) or np.any(block[:, size:]):
        raise DataError(f"{path}: force plate {name}: FORCE_PLATFORM:CAL_MATRIX is {shape}; a "
                        f"type {kind} plate's values must fill its top-left {size} x {size} "
                        "block (the rest zero)")
    return block[:size, :size]


def _sensor_offsets(origin: np.ndarray, name: str, kind: int, path: Path) -> tuple[float, ...]:
    """``a, b, az0`` of a type 3/6/7 plate (``ORIGIN`` in ``POINT:UNITS``): the sensor offsets
    are distances (their sign ignored), ``az0`` the surface's ``z`` in the sensors' frame,
    negative as the plate's ``z`` points down (a positive one is negated, as for type 2)."""
    a, b, az0 = np.abs(origin[0]), np.abs(origin[1]), -np.abs(origin[2])
    if a == 0.0 or b == 0.0:
        raise DataError(f"{path}: force plate {name}: type {kind}: FORCE_PLATFORM:ORIGIN gives "
                        f"sensor offsets a = {origin[0]:g}, b = {origin[1]:g}; both must be "
                        "non-zero")
    return float(a), float(b), float(az0)


def _sensor_loads(ch: np.ndarray, kind: int) -> tuple[np.ndarray, np.ndarray]:
    """``(n, 3)`` forces per corner sensor summed as the channels give them, for types 3/7
    (``Fx12, Fx34, Fy14, Fy23, Fz1..Fz4``) and 6 (``Fx1, Fy1, Fz1, ..., Fz4``): the force ``F``
    and moment ``M`` (per unit ``a`` and ``b``) about the centre of the sensor plane."""
    if kind == 6:
        per = ch.reshape(-1, 4, 3)  # (n, sensor, xyz)
        fx, fy, fz = per[..., 0], per[..., 1], per[..., 2]
        force = per.sum(axis=1)
        sx, sy = _SENSOR_SIGNS[:, 0], _SENSOR_SIGNS[:, 1]
        # M = Σ r_i × F_i with r_i = (sx a, sy b, 0)
        m_b = np.column_stack([fz @ sy, np.zeros(len(ch)), -(fx @ sy)])  # terms in b
        m_a = np.column_stack([np.zeros(len(ch)), -(fz @ sx), fy @ sx])  # terms in a
        return force, np.stack([m_a, m_b])
    fx12, fx34, fy14, fy23, fz1, fz2, fz3, fz4 = ch.T
    force = np.column_stack([fx12 + fx34, fy14 + fy23, fz1 + fz2 + fz3 + fz4])
    zero = np.zeros(len(ch))
    m_a = np.column_stack([zero, -fz1 + fz2 + fz3 - fz4, fy14 - fy23])
    m_b = np.column_stack([fz1 + fz2 - fz3 - fz4, zero, -fx12 + fx34])
    return force, np.stack([m_a, m_b])


def _check_units(units: list[str], labels: list[str], idx: np.ndarray, kind: int,
                 length_unit: str, *, path: Path, name: str) -> np.ndarray:
    """Factor per channel to N (forces), N·m (moments), m (lengths); ``V`` is accepted where a
    ``CAL_MATRIX`` turns volts into N and N·``POINT:UNITS`` (C3D guide, "CAL_MATRIX")."""
    calibrated = kind in _PLATE_CAL
    factors = np.ones(len(idx))
    for j, (i, what) in enumerate(zip(idx, _CHANNEL_KIND[kind], strict=True)):
        u = units[i] if i < len(units) else ""
        label = labels[i] if i < len(labels) else f"channel {i + 1}"
        volts = calibrated and u.upper() == "V"
        if what == "F":
            if u not in ("", "N") and not volts:
                raise DataError(f"{path}: force plate {name}: channel {label!r} is in {u!r}; "
                                "forces must be in N" + (" (or V before CAL_MATRIX)"
                                                         if calibrated else ""))
        elif what == "M":
            factors[j] = _moment_unit_factor("" if volts else u, length_unit, source=str(path),
                                             channel=label)
        else:
            factors[j] = _unit_factor(u or length_unit, source=f"{path}: force plate {name}: "
                                      f"channel {label!r}")
    return factors


def read_c3d_force_plates(path: str | os.PathLike[str]) -> list[ForcePlateData]:
    """The force plates of a C3D file from their analog channels, in the file's global axes.

    For every plate of ``FORCE_PLATFORM:USED`` (C3D File Format User Guide, C3D.ORG, ch. "The
    FORCE_PLATFORM group" and "FORCE_PLATFORM:TYPE"), the channels named by
    ``FORCE_PLATFORM:CHANNEL`` (``(≥ n, USED)``, 1-based, unused rows zero) give, in the plate's
    own axes (``z`` down into the plate), the force ``F`` on the plate and its moment ``M_c``
    about the centre ``c`` of the working surface:

    * **type 2** (6 channels ``Fx, Fy, Fz, Mx, My, Mz``, moments about the sensor origin) and
      **type 4** (the same after the 6 × 6 ``CAL_MATRIX``: ``[F; M] = CAL · channels``):
      ``ORIGIN`` (``(3, n)``) is the vector from the sensor origin to ``c``, so
      ``M_c = M + F × ORIGIN``. Its ``z`` is negative for a sensor below the surface; a
      positive ``z`` means the file holds the opposite vector (centre → sensor; manufacturers
      write either), which is then negated as a whole, as ``ezc3d``'s force-platform module does;
    * **type 1** (6 channels ``Fx, Fy, Fz, Px, Py, Tz``): the centre of pressure ``(Px, Py)``
      directly, in plate axes **from the centre of the working surface** (the guide ignores
      ``ORIGIN(1:2)`` for this type, so the plate origin lies below ``c``; ``ORIGIN`` is not
      needed), in the channels' length unit (empty: ``POINT:UNITS``), and the free moment ``Tz``
      about the plate's ``z``: ``M_c = (Px, Py, 0) × F + (0, 0, Tz)``;
    * **type 3** (Kistler, 8 channels ``Fx12, Fx34, Fy14, Fy23, Fz1, Fz2, Fz3, Fz4``: the forces
      of the four corner sensors at ``(±a, ±b, 0)``, numbered like the corners, ``1 = (+a, +b)``,
      ``2 = (−a, +b)``, ``3 = (−a, −b)``, ``4 = (+a, −b)``), ``ORIGIN = (a, b, az0)``: ``a``, ``b``
      the sensor offsets, ``az0`` the depth of the sensor plane (the surface's ``z`` in it,
      negative; a positive value is negated). Kistler's equations: ``F = (Fx12 + Fx34,
      Fy14 + Fy23, ΣFz)``, about the sensor-plane centre ``Mx = b (Fz1 + Fz2 − Fz3 − Fz4)``,
      ``My = a (−Fz1 + Fz2 + Fz3 − Fz4)``, ``Mz = b (Fx34 − Fx12) + a (Fy14 − Fy23)``, then
      ``M_c = M + F × (0, 0, az0)`` (``Mx' = Mx + Fy az0``, ``My' = My − Fx az0``). Kistler's
      optional CoP correction polynomial (``FORCE_PLATFORM:FPCOPPOLY``) is not applied (a
      warning says so when the file has one);
    * **type 7**: type 3 after an 8 × 8 ``CAL_MATRIX`` (Visual3D's definition);
    * **type 6** (12 channels ``Fx1, Fy1, Fz1, …, Fx4, Fy4, Fz4``: three components per corner
      sensor, after a 12 × 12 ``CAL_MATRIX``; Visual3D's definition), ``ORIGIN = (a, b, az0)``
      as for type 3: ``M = Σ r_i × F_i`` about the sensor-plane centre, then shifted as type 3;
    * type 5 (Bertec-style ``CZ, DZ, AZ, BZ, YAC, XDC, XAB, YBD`` with a 6 × 8 ``CAL_MATRIX``)
      is refused with a :class:`DataError`: no public definition found pins down the point its
      moments are about or their units.

    Then, common to every type:

    * plate axes from ``CORNERS`` (``(3, 4, n)``, ``POINT:UNITS``, global): ``x`` along corner 2 →
      1, ``y`` along corner 4 → 1 (made orthogonal), ``z = x × y`` (into the plate for the usual
      corner order); ``c`` = the mean of the corners;
    * centre of pressure on the surface ``p = (−M_c,y / F_z, M_c,x / F_z, 0)``, free torque
      ``T = M_c − p × F`` (along ``z``). Where ``|F_z| < 1 N`` the point is ``c`` and ``T`` the
      whole moment about ``c``, so ``p × F + T`` is the plate's moment in every sample.

    Returned like :func:`read_grf_mot`: the load **on the body** (the plate's reading reversed),
    ``force`` N, ``cop`` m, ``torque`` N·m (``(n, 3)``, global axes), ``time`` =
    ``first_frame / POINT:RATE + i / ANALOG:RATE``; plates named ``FP1``, ``FP2``, ... Channel
    values are ``ezc3d``'s (``ANALOG`` scale factors applied); forces must be in N (``ANALOG:UNITS``
    ``N`` or empty; ``V`` for a type with a ``CAL_MATRIX``, whose output is then N and
    N·``POINT:UNITS``), moments in ``Nmm``/``Nm`` (empty: N·``POINT:UNITS``). NaN samples stay
    NaN.

    Args:
        path: the ``.c3d`` file (read with ``ezc3d``).

    Raises:
        OptionalDependencyError: ezc3d is not installed.
        DataError: no plates, unsupported plate type, too few channels, missing ``ORIGIN`` or
            ``CAL_MATRIX``, units; each names the file, the plate and the parameter.
    """
    path = Path(path)
    c3d = _open_c3d(path)
    params = c3d["parameters"]
    fp = params.get("FORCE_PLATFORM")
    used = int(np.ravel(fp["USED"]["value"])[0]) if fp and "USED" in fp else 0
    if used < 1:
        raise DataError(f"{path}: no force plates (FORCE_PLATFORM:USED is 0 or missing)")
    types = np.ravel(_c3d_param(fp, "TYPE", path)).astype(int)
    channels = _c3d_param(fp, "CHANNEL", path).astype(int)
    if channels.ndim < 2:
        channels = channels.reshape(-1, used, order="F") if channels.size % used == 0 else (
            channels.reshape(-1, 1))
    corners = _c3d_param(fp, "CORNERS", path).astype(float)
    if corners.size < 12 * used:
        raise DataError(f"{path}: FORCE_PLATFORM:CORNERS holds {corners.size} values; "
                        f"{used} plates need 3 x 4 each")
    corners = corners.reshape(3, 4, -1, order="F")
    point = params["POINT"]
    unit_values = point.get("UNITS", {}).get("value", [])
    length_unit = str(unit_values[0]).strip() if len(unit_values) else "mm"
    to_m = _unit_factor(length_unit, source=str(path))
    analog = params["ANALOG"]
    labels = [str(x).strip() for x in analog["LABELS"]["value"]]
    units = [str(x).strip() for x in analog.get("UNITS", {}).get("value", [])]
    data = np.asarray(c3d["data"]["analogs"], dtype=float)[0]  # (n_channels, n_samples)
    a_rate = float(np.ravel(analog["RATE"]["value"])[0])
    p_rate = float(np.ravel(point["RATE"]["value"])[0])
    first = int(c3d["header"]["points"].get("first_frame", 0))
    time = first / p_rate + np.arange(data.shape[1]) / a_rate
    out = []
    for k in range(used):
        name = f"FP{k + 1}"
        kind = int(types[k]) if k < types.size else None
        if kind == 5:
            raise DataError(f"{path}: force plate {name}: FORCE_PLATFORM:TYPE {_TYPE5}")
        if kind not in _PLATE_CHANNELS:
            raise DataError(f"{path}: force plate {name}: FORCE_PLATFORM:TYPE {kind} is not "
                            "supported (types 1, 2, 3, 4, 6 and 7)")
        names = _PLATE_CHANNELS[kind]
        n_ch = len(names)
        if channels.shape[0] < n_ch or channels.shape[1] <= k:
            raise DataError(f"{path}: force plate {name}: type {kind} needs {n_ch} channels "
                            f"({', '.join(names)}); FORCE_PLATFORM:CHANNEL is "
                            f"{channels.shape[0]} x {channels.shape[1]}")
        idx = channels[:n_ch, k] - 1
        if idx.min() < 0 or idx.max() >= data.shape[0]:
            raise DataError(f"{path}: force plate {name}: FORCE_PLATFORM:CHANNEL "
                            f"{list(idx + 1)} outside the {data.shape[0]} analog channels")
        factors = _check_units(units, labels, idx, kind, length_unit, path=path, name=name)
        raw = data[idx].T  # (n, n_ch)
        if kind in _PLATE_CAL:
            raw = raw @ _plate_cal(fp, k, name, kind, path).T
        raw = raw * factors
        if kind == 1:
            f_p = raw[:, :3]
            cop = np.column_stack([raw[:, 3], raw[:, 4], np.zeros(len(raw))])
            m_c = np.cross(cop, f_p)
            m_c[:, 2] += raw[:, 5]
        elif kind in (2, 4):
            f_p = raw[:, :3]
            origin = _plate_origin(fp, k, name, kind, path) * to_m
            if origin[2] > 0:
                origin = -origin
            m_c = raw[:, 3:] + np.cross(f_p, origin)
        else:  # 3, 6, 7: corner sensors
            a, b, az0 = _sensor_offsets(_plate_origin(fp, k, name, kind, path) * to_m,
                                        name, kind, path)
            f_p, (m_a, m_b) = _sensor_loads(raw, kind)
            poly = np.ravel(np.asarray(fp["FPCOPPOLY"]["value"], dtype=float), order="F") if (
                "FPCOPPOLY" in fp) else np.zeros(0)
            if kind in (3, 7) and np.any(poly[12 * k: 12 * (k + 1)]):
                warnings.warn(f"{path}: force plate {name}: FORCE_PLATFORM:FPCOPPOLY (Kistler's "
                              "CoP correction polynomial) is not applied", stacklevel=2)
            m_c = a * m_a + b * m_b + np.cross(f_p, np.array([0.0, 0.0, az0]))
        c1, c2, _, c4 = (corners[:, i, k] * to_m for i in range(4))
        ex = c1 - c2
        ey = c1 - c4
        ez = np.cross(ex, ey)
        ey = np.cross(ez, ex)
        rot = np.column_stack([v / np.linalg.norm(v) for v in (ex, ey, ez)])  # plate -> global
        centre = corners[:, :, k].mean(axis=1) * to_m
        loaded = np.abs(f_p[:, 2]) >= 1.0
        fz = np.where(loaded, f_p[:, 2], 1.0)
        cop_p = np.zeros_like(f_p)
        cop_p[:, 0] = np.where(loaded, -m_c[:, 1] / fz, 0.0)
        cop_p[:, 1] = np.where(loaded, m_c[:, 0] / fz, 0.0)
        free_p = m_c - np.cross(cop_p, f_p)
        out.append(ForcePlateData(
            time=time.copy(),
            force=-(f_p @ rot.T),
            cop=centre + cop_p @ rot.T,
            torque=-(free_p @ rot.T),
            plate=name,
            source=str(path),
        ))
    return out
