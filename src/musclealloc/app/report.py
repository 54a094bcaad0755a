"""Self-contained HTML reports of scenario runs, and a report comparing several runs.

A scenario run (:mod:`musclealloc.app.runner`) leaves one folder ``RUN/``; this module reads::

    RUN/summary.json                 {"scenario", "kind", "status", "settings": {...},
                                      "muscles": [{"name", "group", "f0"}],
                                      "allocations": {"<criterion>__<solver>": {"criterion",
                                          "solver", "frames", "frames_by_status": {status: n},
                                          "max_eom_residual", "total_solve_s",
                                          "solve_ms_per_frame", "objective_total"?}},
                                      "<kind>": {...} (the study's own entry), ...,
                                      "started", "finished", "elapsed_s"}
    RUN/joint_moments.csv            time_s, stride_pct, hip_Nm, knee_Nm, ankle_Nm, support_Nm
                                     [, <joint>_Nm_per_kg, reaction columns ...]   (gait runs)
    RUN/allocation/<criterion>__<solver>/
        activations.csv              time_s, stride_pct, <muscle names ...>   (NaN: failed frame)
        forces.csv                   time_s, stride_pct, <muscle names ...>   (N; NaN: failed frame)
        frames.csv                   time_s, stride_pct, status, objective, eom_residual,
                                     solve_ms | solve_ms_share, reserve_<joint> ...,
                                     bound_violation
    RUN/curves.csv                   MTU-only sweeps: free columns, every numeric column is
                                     plotted against the first
    RUN/inverse_dynamics.csv         time_s then OpenSim's generalized-force columns
                                     (``*_moment`` N·m, ``*_force`` N); their activations.csv
                                     holds time_s, the muscles, then the force set's actuators

Every piece is optional: a missing file or key drops its section with a short note. The "Run
health" section shows ``summary.json`` ``checks``, ``warnings`` and ``notices`` (resamplings, unit
guesses, filter-edge frames; :mod:`musclealloc.app.runner`).
Allocation folders found on disk but absent from the summary (and the reverse) are both reported.

:func:`write_report` writes ``RUN/report.html`` (or ``out``): the run table, the run-health
checks, then the sections the kind's result class names in its ``report_sections``
(:func:`report_sections`; names of :data:`SECTIONS`, no kind is named here), in order. A kind
that names none gets :data:`DEFAULT_SECTIONS`: its own summary entries, its CSV tables (rows and
columns), the allocation panels when it has allocations, the settings. The sections: the joint
moments vs % stride (``joint_moments``: method paper Fig. 4, in N·m/kg when the
``*_Nm_per_kg`` columns are there), the strides per leg (``legs``), the generalized forces per
coordinate (``generalized_forces``), the curves of ``curves.csv`` (``curves``), every muscle's
force with the criteria overlaid (``muscle_forces``, Fig. 5), the plantarflexor and dorsiflexor
group forces (``group_forces``, Fig. 6), the activations of each criterion (``activations``) or
each muscle's and each actuator's in its own panel (``activation_panels``,
``actuator_controls``), a criteria × solvers table (``solvers``: solve time, objective, frames by
status, max EOM residual, max reserve), every frame that did not solve optimally with its status
(``frames``), and the scenario's settings (``settings``). :func:`compare_runs` overlays several
runs: joint moments on the same axes (each run's from the moment sections its kind's report names,
:data:`_MOMENT_SOURCES`: a leg, or a side of OpenSim's generalized forces, is one series), group
forces per run × criterion, and one table of every run × criterion × solver.

The x axis is % stride when ``stride_pct`` is there and finite in every frame (the stride's
frames, 0–100 %, with the ``toe_off_pct`` of the study's ``summary.json`` entry as a dotted
line; the whole trial in its own panel against time), else ``time_s``. Lines are coloured from
:data:`PALETTE` (20 colours that stay apart). Figures are SVG drawn by
:mod:`musclealloc.app.svgplot` (no matplotlib: a report renders in milliseconds) and embedded as
base64 ``data:`` images: the HTML file has no external link, stylesheet, font or script. Every
string taken from the run's files is escaped.
"""

from __future__ import annotations

import base64
import csv
import html
import json
import math
import os
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from fccf.atomic import atomic_write_text
from musclealloc.app.svgplot import Axes, Figure
from musclealloc.exceptions import MuscleallocError

__all__ = [
    "AllocationData",
    "RunData",
    "load_run",
    "write_report",
    "write_osim_report",
    "report_sections",
    "SECTIONS",
    "DEFAULT_SECTIONS",
    "compare_runs",
    "JOINTS",
    "GROUPS",
    "PALETTE",
]

#: Joint-moment panels, in the order of the method paper's Fig. 4.
JOINTS: tuple[str, ...] = ("hip", "knee", "ankle", "support")
#: Muscle groups summed in the group-force figure (paper Fig. 6).
GROUPS: tuple[str, ...] = ("plantarflexor", "dorsiflexor")

_SUMMARY = "summary.json"
_MOMENTS = "joint_moments.csv"
_CURVES = "curves.csv"
_ALLOCATION_DIR = "allocation"
_AXIS_COLUMNS = ("time_s", "stride_pct")
_OPTIMAL = "optimal"
_NCOLS = 4
#: Line styles cycled over overlaid series, so that identical curves stay distinguishable.
_STYLES = ("-", "--", "-.", ":")
#: Categorical palette: K. L. Kelly's (1965) twenty colours of maximum contrast (his 22 without
#: white and black), ordered greedily so that every prefix keeps its colours far apart (CIE76
#: ΔE*ab between any two of the first 12 >= 31, of all 20 >= 15; the light ones last). matplotlib's
#: default cycle has 10 colours, so 12 muscles would share two.
PALETTE: tuple[str, ...] = (
    "#0067A5", "#F6A600", "#BE0032", "#008856", "#654522", "#8DB600", "#E68FAC", "#C2B280",
    "#875692", "#E25822", "#848482", "#F99379", "#882D17", "#2B3D26", "#B3446C", "#F38400",
    "#604E97", "#A1CAF1", "#DCD300", "#F3C300",
)
_STRIDE_TICKS = (0, 25, 50, 75, 100)
_TOE_OFF = {"color": "#595959", "ls": ":", "lw": 1.0}


def _color(i: int) -> str:
    return PALETTE[i % len(PALETTE)]


# --------------------------------------------------------------------------------------------
# Reading a run folder
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class AllocationData:
    """One criterion × solver of a run: the summary entry and the three per-frame tables."""

    key: str
    criterion: str
    solver: str
    stats: Mapping[str, Any]
    activations: pd.DataFrame | None
    forces: pd.DataFrame | None
    frames: pd.DataFrame | None
    notes: tuple[str, ...] = ()

    @property
    def label(self) -> str:
        """``criterion / solver`` for legends and tables."""
        return f"{self.criterion} / {self.solver}"


@dataclass(frozen=True)
class RunData:
    """Everything :func:`write_report` reads from one run folder (missing pieces are ``None``)."""

    run_dir: Path
    summary: Mapping[str, Any]
    moments: pd.DataFrame | None
    curves: pd.DataFrame | None
    allocations: tuple[AllocationData, ...]
    notes: tuple[str, ...] = ()

    @property
    def name(self) -> str:
        """The scenario name of the summary, else the folder name."""
        name = self.summary.get("scenario")
        return str(name) if name not in (None, "") else self.run_dir.name

    @property
    def muscles(self) -> list[dict[str, Any]]:
        """Muscles of the summary; else the force/activation columns of the first allocation."""
        listed = self.summary.get("muscles")
        if isinstance(listed, list) and listed:
            out = []
            for m in listed:
                if isinstance(m, Mapping) and m.get("name") is not None:
                    out.append({"name": str(m["name"]), "group": str(m.get("group") or ""),
                                "f0": m.get("f0")})
                elif isinstance(m, str):
                    out.append({"name": m, "group": "", "f0": None})
            if out:
                return out
        for alloc in self.allocations:
            for table in (alloc.forces, alloc.activations):
                if table is not None:
                    return [{"name": c, "group": "", "f0": None} for c in _value_columns(table)]
        return []


def _read_csv(path: Path) -> pd.DataFrame | None:
    """Read a CSV; ``None`` if it does not exist; an error naming the file if it cannot be read."""
    if not path.is_file():
        return None
    try:
        return pd.read_csv(path)
    except pd.errors.EmptyDataError:
        return pd.DataFrame()
    except (pd.errors.ParserError, UnicodeDecodeError, OSError) as exc:
        raise MuscleallocError(f"{path}: cannot read the CSV file: {exc}") from exc


def _read_summary(path: Path) -> dict[str, Any] | None:
    if not path.is_file():
        return None
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except (json.JSONDecodeError, UnicodeDecodeError, OSError) as exc:
        raise MuscleallocError(f"{path}: cannot read the run summary: {exc}") from exc
    if not isinstance(data, dict):
        raise MuscleallocError(f"{path}: the run summary must be a JSON object, "
                               f"got {type(data).__name__}")
    return data


def _split_key(key: str, stats: Mapping[str, Any]) -> tuple[str, str]:
    criterion, sep, solver = key.partition("__")
    return (str(stats.get("criterion") or criterion or key),
            str(stats.get("solver") or (solver if sep else "")))


def load_run(run_dir: Path) -> RunData:
    """Read one run folder (layout in the module docstring); missing pieces become ``None``.

    Raises :class:`~musclealloc.exceptions.MuscleallocError` naming the path when ``run_dir`` is
    not a folder, or when ``summary.json`` or a CSV file exists but cannot be parsed.
    """
    run_dir = Path(run_dir)
    if not run_dir.is_dir():
        raise MuscleallocError(f"{run_dir}: the run folder does not exist")
    notes: list[str] = []
    summary = _read_summary(run_dir / _SUMMARY)
    if summary is None:
        notes.append(f"{_SUMMARY} is missing: the run's settings and solver statistics are "
                     "unknown.")
        summary = {}
    listed = summary.get("allocations")
    if listed is not None and not isinstance(listed, Mapping):
        raise MuscleallocError(f"{run_dir / _SUMMARY}: 'allocations' must be an object, "
                               f"got {type(listed).__name__}")
    listed = dict(listed or {})
    alloc_root = run_dir / _ALLOCATION_DIR
    on_disk = sorted(p.name for p in alloc_root.iterdir() if p.is_dir()) if alloc_root.is_dir() \
        else []
    keys = list(listed) + [k for k in on_disk if k not in listed]
    allocations = []
    for key in keys:
        stats = listed.get(key)
        a_notes: list[str] = []
        if stats is None:
            a_notes.append(f"{_ALLOCATION_DIR}/{key}/ is on disk but not in {_SUMMARY}.")
            stats = {}
        elif not isinstance(stats, Mapping):
            raise MuscleallocError(f"{run_dir / _SUMMARY}: allocations[{key!r}] must be an "
                                   f"object, got {type(stats).__name__}")
        folder = alloc_root / key
        if not folder.is_dir():
            a_notes.append(f"{_ALLOCATION_DIR}/{key}/ is listed in {_SUMMARY} but missing on "
                           "disk.")
        tables = {}
        for name in ("activations", "forces", "frames"):
            tables[name] = _read_csv(folder / f"{name}.csv")
            if tables[name] is None and folder.is_dir():
                a_notes.append(f"{_ALLOCATION_DIR}/{key}/{name}.csv is missing.")
        criterion, solver = _split_key(key, stats)
        allocations.append(AllocationData(key=key, criterion=criterion, solver=solver,
                                          stats=stats, notes=tuple(a_notes), **tables))
    return RunData(run_dir=run_dir, summary=summary, moments=_read_csv(run_dir / _MOMENTS),
                   curves=_read_csv(run_dir / _CURVES), allocations=tuple(allocations),
                   notes=tuple(notes))


# --------------------------------------------------------------------------------------------
# Numbers and tables
# --------------------------------------------------------------------------------------------


def _value_columns(table: pd.DataFrame) -> list[str]:
    return [str(c) for c in table.columns if c not in _AXIS_COLUMNS]


def _x_axis(table: pd.DataFrame) -> tuple[np.ndarray, str]:
    """% stride when finite in every frame, else time, else the row number."""
    for column, label in (("stride_pct", "% stride"), ("time_s", "time (s)")):
        if column in table.columns:
            x = pd.to_numeric(table[column], errors="coerce").to_numpy(dtype=float)
            if x.size and np.all(np.isfinite(x)):
                return x, label
    return np.arange(len(table), dtype=float), "frame"


def _stride_rows(table: pd.DataFrame) -> tuple[np.ndarray, np.ndarray, str]:
    """``x``, the rows to draw and the axis label: on a % stride axis only the stride's rows
    (0–100 %; the whole trial has its own panel), else every row."""
    x, label = _x_axis(table)
    if label == "% stride":
        return x, (x >= 0.0) & (x <= 100.0), label
    return x, np.ones(len(x), dtype=bool), label


def _stride_axes(axes: Sequence[Axes], xlabel: str, toe_off: float | None) -> str:
    """0–100 % with fixed ticks and the toe-off line on % stride panels; the caption's words
    for the line ("; dotted: toe-off"), or "" when none is drawn (a time axis, no toe-off)."""
    if xlabel != "% stride":
        return ""
    drawn = toe_off is not None and math.isfinite(toe_off) and 0.0 < toe_off < 100.0
    for k, ax in enumerate(axes):
        ax.xlim = (0.0, 100.0)
        ax.xticks = _STRIDE_TICKS
        if drawn:
            ax.axvline(toe_off, **_TOE_OFF)
            if k == 0:
                ax.note(toe_off, "toe-off", color=_TOE_OFF["color"])
    return "; dotted: toe-off" if drawn else ""


def _toe_off(run: RunData) -> float | None:
    """``toe_off_pct`` of the study's own summary entry (:func:`_own_entry`), else of the
    summary's top level; None when neither has a finite one."""
    value = _own_entry(run).get("toe_off_pct", run.summary.get("toe_off_pct"))
    return float(value) if isinstance(value, int | float) and math.isfinite(value) else None


def _numeric(table: pd.DataFrame, column: str) -> np.ndarray:
    return pd.to_numeric(table[column], errors="coerce").to_numpy(dtype=float)


def _fmt(value: Any, spec: str = ".4g") -> str:
    """A number for a table (``—`` when missing); strings pass through (escaped later)."""
    if value is None:
        return "—"
    if isinstance(value, bool):
        return str(value)
    if isinstance(value, (int, np.integer)):
        return str(int(value))
    if isinstance(value, (float, np.floating)):
        v = float(value)
        if math.isnan(v):
            return "nan"
        return format(v, spec)
    return str(value)


def _e(value: Any) -> str:
    return html.escape(str(value), quote=True)


def _statuses(frames: pd.DataFrame | None) -> pd.Series | None:
    if frames is None or "status" not in frames.columns:
        return None
    return frames["status"].astype("string").fillna("missing").str.strip()


def _max_abs(frames: pd.DataFrame | None, columns: Sequence[str]) -> float | None:
    if frames is None or not columns:
        return None
    values = np.abs(np.column_stack([_numeric(frames, c) for c in columns]))
    if not np.any(np.isfinite(values)):
        return None
    return float(np.nanmax(values))


def _allocation_row(alloc: AllocationData, muscles: Sequence[str] | None = None
                    ) -> dict[str, str]:
    """The table row of one criterion × solver; summary values first, frames.csv as fallback.

    The objective is the sum of the per-frame criterion values over the solved frames (NaN
    frames left out; the frames by status say how many). The max |reserve| is of frames.csv's
    ``reserve_<joint>`` columns (N·m), "—" when the allocation had no reserves (its summary's
    ``reserve_weight`` null: those columns are zeros); without them (a
    force set's actuators: the summary holds no reserve figure then), of forces.csv's columns
    that are no muscle of ``muscles``: those named ``<coordinate>_reserve`` when there are
    some (the residual actuators left out), else all of them; named by the column.
    """
    s = alloc.stats
    frames = alloc.frames
    statuses = _statuses(frames)
    n_frames = s.get("frames")
    if n_frames is None and frames is not None:
        n_frames = len(frames)
    by_status = s.get("frames_by_status")
    if not isinstance(by_status, Mapping) and statuses is not None:
        by_status = statuses.value_counts(sort=False).to_dict()
    total_s = s.get("total_solve_s")
    per_frame = s.get("solve_ms_per_frame")
    ms_col = next((c for c in ("solve_ms", "solve_ms_share") if frames is not None
                   and c in frames.columns), None)
    if ms_col is not None:
        ms = _numeric(frames, ms_col)
        if total_s is None and np.any(np.isfinite(ms)):
            total_s = float(np.nansum(ms)) / 1e3
        if per_frame is None and np.any(np.isfinite(ms)):
            per_frame = float(np.nanmean(ms))
    residual = s.get("max_eom_residual")
    if residual is None and frames is not None and "eom_residual" in frames.columns:
        residual = _max_abs(frames, ["eom_residual"])
    objective = s.get("objective_total")
    if objective is None and frames is not None and "objective" in frames.columns:
        obj = _numeric(frames, "objective")
        objective = float(np.nansum(obj)) if np.any(np.isfinite(obj)) else None
    reserves = [c for c in frames.columns if str(c).startswith("reserve_")] \
        if frames is not None else []
    source = frames
    if not reserves and muscles is not None and alloc.forces is not None:
        actuators = [c for c in _value_columns(alloc.forces) if c not in muscles]
        reserves = [c for c in actuators if c.endswith("_reserve")] or actuators
        source = alloc.forces
    max_reserve = _max_abs(source, reserves)
    if "reserve_weight" in s and s["reserve_weight"] is None:  # no reserves: frames.csv's
        max_reserve = None  # reserve_ columns hold zeros, not an unused reserve
    reserve_joint = ""
    if max_reserve is not None:
        per_joint = {c: _max_abs(source, [c]) or 0.0 for c in reserves}
        reserve_joint = max(per_joint, key=lambda c: per_joint[c]).removeprefix("reserve_")
    violation = None
    if frames is not None and "bound_violation" in frames.columns:
        violation = _max_abs(frames, ["bound_violation"])
    status_text = ", ".join(f"{k}: {_fmt(v)}" for k, v in by_status.items()) \
        if isinstance(by_status, Mapping) else "—"
    return {
        "criterion": alloc.criterion,
        "solver": alloc.solver,
        "frames": _fmt(n_frames),
        "frames by status": status_text,
        "solve total (s)": _fmt(total_s),
        "solve (ms/frame)": _fmt(per_frame),
        "objective (Σ solved frames)": _fmt(objective),
        "max EOM residual": _fmt(residual),
        "max |reserve|": _fmt(max_reserve) + (f" ({reserve_joint})" if reserve_joint else ""),
        "max bound violation": _fmt(violation),
    }


def _html_table(rows: Sequence[Mapping[str, str]], *, css: str = "") -> str:
    if not rows:
        return ""
    headers = list(rows[0])
    head = "".join(f"<th>{_e(h)}</th>" for h in headers)
    body = "\n".join("<tr>" + "".join(f"<td>{_e(r.get(h, ''))}</td>" for h in headers) + "</tr>"
                     for r in rows)
    cls = f' class="{_e(css)}"' if css else ""
    return f"<table{cls}>\n<thead><tr>{head}</tr></thead>\n<tbody>\n{body}\n</tbody>\n</table>"


def _note(text: str) -> str:
    return f'<p class="note">{_e(text)}</p>'


# --------------------------------------------------------------------------------------------
# Figures
# --------------------------------------------------------------------------------------------


def _new_figure(n_panels: int, *, ncols: int = _NCOLS, panel: tuple[float, float] = (3.2, 2.5)
                ) -> tuple[Figure, list[Axes]]:
    fig = Figure(n_panels, ncols=ncols, panel=panel)
    return fig, fig.axes


def _inner_labels_off(axes: Sequence[Axes], ncols: int, n_panels: int) -> None:
    """x labels only under the lowest panel of each column, y labels only on the first column
    (a panel whose y label differs from its row's first, e.g. a force beside moments, keeps
    its own)."""
    for k, ax in enumerate(axes):
        if k + ncols < n_panels:
            ax.xlabel = ""
            ax.show_xticklabels = False
        if k % ncols and ax.ylabel == axes[k - k % ncols].ylabel:
            ax.ylabel = ""


def _embed(fig: Figure, alt: str, caption: str) -> str:
    data = base64.b64encode(fig.to_svg().encode("utf-8")).decode("ascii")
    return (f'<figure><img alt="{_e(alt)}" src="data:image/svg+xml;base64,{data}">'
            f"<figcaption>{_e(caption)}</figcaption></figure>")


def _moment_columns(tables: Sequence[pd.DataFrame]) -> tuple[dict[str, str], str]:
    """Columns to plot per joint, in N·m/kg when every table has the per-kg column."""
    per_kg = {j: f"{j}_Nm_per_kg" for j in JOINTS}
    plain = {j: f"{j}_Nm" for j in JOINTS}
    present = [j for j in JOINTS if any(c in t.columns for t in tables
                                        for c in (per_kg[j], plain[j]))]
    if present and all(per_kg[j] in t.columns for t in tables for j in present
                       if plain[j] in t.columns or per_kg[j] in t.columns):
        return {j: per_kg[j] for j in present}, "N·m/kg"
    return {j: plain[j] for j in present}, "N·m"


def _moments_figure(series: Sequence[tuple[str, pd.DataFrame]],
                    toe_off: float | None = None, *, overlay: bool = False) -> str | None:
    """Hip, knee, ankle and support moments over the stride (0–100 %, toe-off marked); one line
    per (label, joint_moments table). With one table whose trial extends beyond the stride, a last
    panel shows the whole trial against time with the stride shaded, unless ``overlay`` (the
    comparison's: every series in the legend, even one)."""
    tables = [t for _, t in series]
    columns, unit = _moment_columns(tables)
    if not columns:
        return None
    whole = None
    if len(series) == 1 and not overlay:
        x, rows, xlabel = _stride_rows(tables[0])
        if xlabel == "% stride" and not rows.all() and "time_s" in tables[0].columns:
            whole = tables[0]
    n = len(columns) + (whole is not None)
    fig, axes = _new_figure(n, ncols=n, panel=(2.9, 2.7))
    xlabels = set()
    for ax, (joint, column) in zip(axes, columns.items(), strict=False):
        for i, (label, table) in enumerate(series):
            if column not in table.columns:
                continue
            x, rows, xlabel = _stride_rows(table)
            xlabels.add(xlabel)
            ax.plot(x[rows], _numeric(table, column)[rows], ls=_STYLES[i % len(_STYLES)],
                    color=_color(i), label=label)
        ax.axhline(0.0)
        ax.title = joint
        ax.ylabel = f"moment ({unit})"
    xlabel = " / ".join(sorted(xlabels))
    stride_axes = axes[:len(columns)]
    for ax in stride_axes:
        ax.xlabel = xlabel
    toe_words = _stride_axes(stride_axes, xlabel, toe_off)
    if whole is not None:
        ax = axes[-1]
        t = _numeric(whole, "time_s")
        pct = _numeric(whole, "stride_pct")
        for i, (joint, column) in enumerate(columns.items()):
            if joint != "support":
                ax.plot(t, _numeric(whole, column), lw=1.2, color=_color(i), label=joint)
        inside = (pct >= 0.0) & (pct <= 100.0)
        if inside.any():
            ax.axvspan(t[inside][0], t[inside][-1])
        edge = (_numeric(whole, "filter_edge") > 0.5 if "filter_edge" in whole.columns
                else np.zeros(t.size, bool))
        for a, b in _true_runs(edge):
            ax.axvspan(t[a], t[b], color=_EDGE_SHADE)
        ax.axhline(0.0)
        ax.title = ("whole trial (grey: stride, pink: edge)" if edge.any()
                    else "whole trial (stride shaded)")
        ax.xlabel = "time (s)"
        ax.ylabel = f"moment ({unit})"
        ax.inner_legend = True
    if len(series) > 1 or overlay:
        fig.legend()
    fig.suptitle("Joint moments (extensor / plantarflexor positive)")
    over = f" over the stride (0–100 %{toe_words})" if xlabel == "% stride" else ""
    return _embed(fig, "joint moments", f"Joint moments in {unit} (hip, knee, ankle and support "
                  f"= hip + knee + ankle; method paper Fig. 4){over}."
                  + (" Last panel: the whole trial against time; pink bands: the frames the "
                     "marker filter's padding still affects (joint_moments.csv filter_edge)."
                     if whole is not None else ""))


#: shade of the filter-edge frames in the whole-trial panel
_EDGE_SHADE = "#f6d5dc"


def _true_runs(mask: np.ndarray) -> list[tuple[int, int]]:
    """Inclusive ``(first, last)`` indices of the runs of True in ``mask``."""
    padded = np.concatenate([[False], np.asarray(mask, bool), [False]]).astype(np.int8)
    edges = np.flatnonzero(np.diff(padded))
    return [(int(a), int(b) - 1) for a, b in zip(edges[::2], edges[1::2], strict=True)]


def _muscle_forces_figure(muscles: Sequence[str], allocations: Sequence[AllocationData],
                          toe_off: float | None = None) -> str:
    fig, axes = _new_figure(len(muscles))
    xlabels = set()
    for ax, muscle in zip(axes, muscles, strict=True):
        for i, alloc in enumerate(allocations):
            t = alloc.forces
            if t is None or muscle not in t.columns:
                continue
            x, rows, xlabel = _stride_rows(t)
            xlabels.add(xlabel)
            ax.plot(x[rows], _numeric(t, muscle)[rows], lw=1.3, ls=_STYLES[i % len(_STYLES)],
                    color=_color(i), label=alloc.label)
            ax.xlabel = xlabel
        ax.title = muscle
        ax.ylabel = "force (N)"
    toe_words = _stride_axes(axes, " / ".join(sorted(xlabels)), toe_off)
    _inner_labels_off(axes, fig.ncols, len(muscles))
    fig.legend()
    fig.suptitle("Muscle forces by criterion")
    return _embed(fig, "muscle forces", "Force of each muscle, criteria overlaid (method paper "
                  f"Fig. 5){toe_words}. Gaps are frames that did not solve.")


def _group_force(forces: pd.DataFrame, names: Sequence[str]) -> np.ndarray | None:
    present = [n for n in names if n in forces.columns]
    if not present:
        return None
    # A failed frame (NaN in any member) stays NaN: no partial sums passed off as totals.
    return np.column_stack([_numeric(forces, n) for n in present]).sum(axis=1)


def _groups(muscles: Sequence[Mapping[str, Any]]) -> dict[str, list[str]]:
    groups: dict[str, list[str]] = {g: [] for g in GROUPS}
    for m in muscles:
        g = str(m.get("group") or "").strip().lower()
        if g in groups:
            groups[g].append(str(m["name"]))
    return {g: names for g, names in groups.items() if names}


def _group_forces_figure(series: Sequence[tuple[str, AllocationData, dict[str, list[str]]]],
                         toe_off: float | None = None) -> str | None:
    """Plantarflexor / dorsiflexor totals; one line per (label, allocation, groups)."""
    present = [g for g in GROUPS if any(g in groups for _, _, groups in series)]
    if not present:
        return None
    fig, axes = _new_figure(len(present), ncols=2, panel=(5.0, 3.0))
    drawn = False
    xlabels = set()
    for ax, group in zip(axes, present, strict=True):
        for i, (label, alloc, groups) in enumerate(series):
            if alloc.forces is None or group not in groups:
                continue
            total = _group_force(alloc.forces, groups[group])
            if total is None:
                continue
            x, rows, xlabel = _stride_rows(alloc.forces)
            xlabels.add(xlabel)
            ax.plot(x[rows], total[rows], ls=_STYLES[i % len(_STYLES)], color=_color(i),
                    label=label)
            ax.xlabel = xlabel
            drawn = True
        ax.title = f"{group} group"
        ax.ylabel = "force (N)"
    if not drawn:
        return None
    _stride_axes(axes, " / ".join(sorted(xlabels)), toe_off)
    fig.legend(ncols=2 if len(series) > 4 else 4)
    fig.suptitle("Group forces (sum of the group's muscle forces)")
    return _embed(fig, "group forces", "Plantarflexor and dorsiflexor group forces (method paper "
                  "Fig. 6).")


def _activations_figure(allocations: Sequence[AllocationData],
                        toe_off: float | None = None) -> str | None:
    drawn = [a for a in allocations if a.activations is not None
             and _value_columns(a.activations)]
    if not drawn:
        return None
    fig, axes = _new_figure(len(drawn), ncols=2, panel=(5.6, 3.2))
    muscles: list[str] = []  # one colour per muscle, the same in every panel
    for alloc in drawn:
        muscles += [m for m in _value_columns(alloc.activations) if m not in muscles]
    xlabels = set()
    for ax, alloc in zip(axes, drawn, strict=True):
        t = alloc.activations
        x, rows, xlabel = _stride_rows(t)
        xlabels.add(xlabel)
        for muscle in _value_columns(t):
            k = muscles.index(muscle)
            ax.plot(x[rows], _numeric(t, muscle)[rows], lw=1.2, color=_color(k),
                    ls=_STYLES[(k // len(PALETTE)) % len(_STYLES)], label=muscle)
        ax.title = alloc.label
        ax.xlabel = xlabel
        ax.ylabel = "activation"
    toe_words = _stride_axes(axes, " / ".join(sorted(xlabels)), toe_off)
    fig.legend(ncols=6)
    fig.suptitle("Activations by criterion")
    return _embed(fig, "activations", "Activations of every muscle (one colour each), one panel "
                  f"per criterion × solver{toe_words}.")


def _curves_figure(curves: pd.DataFrame) -> str | None:
    if curves.shape[1] < 2:
        return None
    first = curves.columns[0]
    x = _numeric(curves, first)
    columns = [c for c in curves.columns[1:] if np.any(np.isfinite(_numeric(curves, c)))]
    if not columns or not np.any(np.isfinite(x)):
        return None
    # a sweep over several activations (or other settings) is stored as consecutive blocks with
    # the swept variable restarting: draw one line per value of the column that labels them
    group_col = next((c for c in ("activation", "a") if c in curves.columns), None)
    if group_col is not None:
        columns = [c for c in columns if c != group_col]
        keys = _numeric(curves, group_col)
        groups = [(f"{group_col} = {g:g}", keys == g) for g in pd.unique(keys[np.isfinite(keys)])]
    else:
        groups = [("", np.ones(len(x), dtype=bool))]
    if not columns:
        return None
    fig, axes = _new_figure(len(columns), ncols=3, panel=(4.0, 2.8))
    for ax, column in zip(axes, columns, strict=True):
        y = _numeric(curves, column)
        for i, (label, sel) in enumerate(groups):
            xs, ys = x[sel], y[sel].copy()
            ys[1:][np.diff(xs) < 0] = np.nan  # the next muscle's block starts: break the line
            ax.plot(xs, ys, color=_color(i), label=label or None)
        ax.title = str(column)
        ax.xlabel = str(first)
    if len(groups) > 1:
        fig.legend()
    fig.suptitle("Musculotendon curves")
    return _embed(fig, "curves", f"Every numeric column of {_CURVES} against {first}.")


# --------------------------------------------------------------------------------------------
# Sections
# --------------------------------------------------------------------------------------------


def _non_optimal_rows(alloc: AllocationData) -> list[dict[str, str]]:
    frames = alloc.frames
    statuses = _statuses(frames)
    if statuses is None:
        return []
    rows = []
    for i in np.flatnonzero((statuses != _OPTIMAL).to_numpy()):
        row = frames.iloc[int(i)]
        rows.append({
            "criterion": alloc.criterion,
            "solver": alloc.solver,
            "frame": str(int(i)),
            "time (s)": _fmt(row.get("time_s")),
            "% stride": _fmt(row.get("stride_pct")),
            "status": str(statuses.iloc[int(i)]),
            "objective": _fmt(row.get("objective")),
            "EOM residual": _fmt(row.get("eom_residual")),
        })
    return rows


def _status_notes(alloc: AllocationData) -> list[str]:
    """Disagreements between the summary's counts and frames.csv, and unknown statuses."""
    notes = []
    statuses = _statuses(alloc.frames)
    by_status = alloc.stats.get("frames_by_status")
    if statuses is None:
        if isinstance(by_status, Mapping):
            bad = {k: v for k, v in by_status.items() if k != _OPTIMAL and v}
            text = ", ".join(f"{k}: {v}" for k, v in bad.items())
            notes.append(f"{alloc.label}: no per-frame statuses (frames.csv missing or without a "
                         "'status' column); the summary counts "
                         + (f"non-optimal frames {text}." if bad else "every frame optimal."))
        else:
            notes.append(f"{alloc.label}: the frame statuses are unknown.")
        return notes
    if isinstance(by_status, Mapping):
        counted = {str(k): int(v) for k, v in statuses.value_counts().items()}
        summary = {str(k): int(v) for k, v in by_status.items() if v}
        if counted != summary:
            notes.append(f"{alloc.label}: frames.csv counts {counted}, but {_SUMMARY} says "
                         f"{summary}.")
    if alloc.forces is not None:
        values = _value_columns(alloc.forces)
        if values and len(alloc.forces) == len(statuses):
            nan_rows = alloc.forces[values].isna().any(axis=1).to_numpy()
            hidden = np.flatnonzero(nan_rows & (statuses == _OPTIMAL).to_numpy())
            if hidden.size:
                notes.append(f"{alloc.label}: {hidden.size} frame(s) marked optimal have NaN "
                             f"forces (frames {', '.join(str(int(i)) for i in hidden[:20])}"
                             + (", ..." if hidden.size > 20 else "") + ").")
    return notes


def _header(run: RunData, folder: str | None = None) -> str:
    s = run.summary
    timings = s.get("timings_s")
    if isinstance(timings, Mapping) and timings:
        # the stages' times as summary.json has them (the report's own time and the total are
        # added there once the report is written, so they cannot be shown here)
        keys = ("scenario", "kind", "status", "started")
        stages = {k: v for k, v in timings.items() if k not in ("report", "total")}
        extra = [{"field": "analysis time (s)",
                  "value": _fmt(sum(float(v) for v in stages.values()), ".3g") + " = "
                  + " + ".join(f"{k} {_fmt(v, '.3g')}" for k, v in stages.items())
                  + " (summary.json timings_s; the report's time and the total are added "
                    "there after it is written)"}]
    else:
        keys = ("scenario", "kind", "status", "started", "finished", "elapsed_s")
        extra = []
    rows = [{"field": k, "value": _fmt(s.get(k))} for k in keys if k in s] + extra
    rows.append({"field": "folder", "value": folder if folder is not None else str(run.run_dir)})
    parts = [_html_table(rows, css="meta")]
    muscles = run.muscles
    if muscles:
        parts.append("<h3>Muscles</h3>")
        parts.append(_html_table([{"muscle": m["name"], "group": m["group"] or "—",
                                   "F0 (N)": _fmt(m.get("f0"))} for m in muscles]))
    parts.extend(_note(n) for n in run.notes)
    return "\n".join(parts)


def _health(summary: Mapping[str, Any]) -> str:
    """The run's checks (``summary.json`` ``checks``) and warnings, or "" when it has neither."""
    checks = [c for c in summary.get("checks") or [] if isinstance(c, Mapping)]
    warns = [str(w) for w in summary.get("warnings") or []]
    for key, a in (summary.get("allocations") or {}).items():
        if isinstance(a, Mapping):
            warns += [f"{key}: {w}" for w in a.get("warnings") or []]
    notices = [n for n in summary.get("notices") or [] if isinstance(n, Mapping)]
    if not checks and not warns and not notices:
        return ""
    rows = [{"check": str(c.get("name", "")), "value": _fmt(c.get("value"), ".4g"),
             "threshold": _fmt(c.get("threshold")) if not isinstance(c.get("threshold"), list)
             else " – ".join(_fmt(v) for v in c["threshold"]),
             "result": "pass" if c.get("pass") else "FAIL",
             "message": str(c.get("message", ""))} for c in checks]
    failed = sum(1 for c in checks if not c.get("pass"))
    head = (f"<p>{failed} of {len(checks)} checks failed: the run is flagged, not complete "
            "(thresholds: [checks] of the scenario; musclealloc run exits 3).</p>" if failed else
            f"<p>All {len(checks)} checks passed.</p>") if checks else ""
    return (head + _html_table(rows, css="checks")
            + "".join(_note(f"warning: {w}") for w in warns)
            + "".join(_note(f"{n.get('kind', 'notice')}: {n.get('message', '')}")
                      for n in notices))


def _section(anchor: str, heading: str, body: str) -> str:
    return f'<section id="{_e(anchor)}">\n<h2>{_e(heading)}</h2>\n{body}\n</section>'


def _settings_block(settings: Any) -> str:
    text = json.dumps(settings, indent=2, ensure_ascii=False, default=str)
    return f"<pre>{_e(text)}</pre>"


_CSS = """
body { font-family: "DejaVu Sans", Arial, Helvetica, sans-serif; margin: 1.5em auto;
       max-width: 1300px; padding: 0 1em; color: #222; }
h1 { font-size: 1.6em; margin-bottom: 0.2em; }
h2 { font-size: 1.25em; border-bottom: 1px solid #ccc; padding-bottom: 0.2em; margin-top: 1.6em; }
h3 { font-size: 1.05em; } table { border-collapse: collapse; margin: 0.6em 0; font-size: 0.9em; }
th, td { border: 1px solid #ccc; padding: 0.25em 0.6em; text-align: left; vertical-align: top; }
th { background: #f0f0f0; } tr:nth-child(even) td { background: #fafafa; }
figure { margin: 0.8em 0; }
figure img { max-width: 100%; height: auto; }
figcaption { font-size: 0.85em; color: #555; }
p.note { color: #8a5a00; background: #fff8e6; border-left: 3px solid #e0a800;
         padding: 0.3em 0.6em; }
pre { background: #f6f6f6; padding: 0.8em; overflow-x: auto; font-size: 0.85em; }
nav a { margin-right: 1em; }
footer { margin-top: 2em; font-size: 0.8em; color: #777; }
"""


def _page(title: str, sections: Sequence[tuple[str, str, str]], intro: str = "") -> str:
    nav = " ".join(f'<a href="#{_e(a)}">{_e(h)}</a>' for a, h, _ in sections)
    body = "\n".join(_section(a, h, b) for a, h, b in sections)
    return (
        "<!DOCTYPE html>\n<html lang=\"en\">\n<head>\n<meta charset=\"utf-8\">\n"
        f"<title>{_e(title)}</title>\n<style>{_CSS}</style>\n</head>\n<body>\n"
        f"<h1>{_e(title)}</h1>\n{intro}\n<nav>{nav}</nav>\n{body}\n"
        f"<footer>{_FOOTER}; figures are embedded SVG images.</footer>\n"
        "</body>\n</html>\n"
    )


#: the footer every page of this module ends with: an existing file without it is the user's
_FOOTER = "Written by musclealloc.app.report"


def _not_a_report(out: Path) -> bool:
    """``out`` exists and is not a page this module wrote (its footer is not in its last 4 KB):
    a user's own HTML file, which is not replaced (``report --out mine.html`` had replaced it
    without a word)."""
    try:
        with open(out, "rb") as fh:
            fh.seek(0, os.SEEK_END)
            fh.seek(max(0, fh.tell() - 4096))
            tail = fh.read().decode("utf-8", errors="replace")
    except OSError:  # (no file: nothing to keep; another error: the write below says it)
        return False
    return _FOOTER not in tail


def _write_atomic(out: Path, text: str) -> Path:
    if _not_a_report(Path(out)):
        raise MuscleallocError(f"{out}: an HTML file that is not a musclealloc report is not "
                               "replaced (move it away, or give another --out)")
    try:
        return atomic_write_text(Path(out), text)
    except OSError as exc:
        raise MuscleallocError(f"{out}: cannot write the report: {exc}") from exc




def _generalized_forces_figure(table: pd.DataFrame) -> str | None:
    """One panel per coordinate of ``inverse_dynamics.csv`` (``time_s`` then OpenSim's columns,
    ``<coordinate>_moment`` N·m or ``<coordinate>_force`` N) against time."""
    columns = _value_columns(table)
    if not columns or "time_s" not in table.columns:
        return None
    fig, axes = _new_figure(len(columns))
    t = _numeric(table, "time_s")
    for k, (ax, column) in enumerate(zip(axes, columns, strict=True)):
        ax.plot(t, _numeric(table, column), lw=1.3, color=_color(k))
        ax.axhline(0.0)
        ax.title = column
        ax.xlabel = "time (s)"
        ax.ylabel = "force (N)" if column.endswith("_force") else "moment (N·m)"
    _inner_labels_off(axes, fig.ncols, len(columns))
    fig.suptitle("Inverse dynamics: generalized forces")
    return _embed(fig, "inverse dynamics", "Generalized force of every coordinate, named as "
                  "OpenSim's InverseDynamicsTool names them (inverse_dynamics.sto / .csv): "
                  "_moment in N·m, _force in N.")


def _columns_figure(columns: Sequence[str], allocations: Sequence[AllocationData],
                         title: str, ylabel: str, alt: str, caption: str) -> str | None:
    """One panel per column of the allocations' ``activations.csv`` against time, the criteria
    × solvers overlaid."""
    drawn = [a for a in allocations if a.activations is not None]
    columns = [c for c in columns if any(c in a.activations.columns for a in drawn)]
    if not columns:
        return None
    fig, axes = _new_figure(len(columns))
    for ax, column in zip(axes, columns, strict=True):
        for i, alloc in enumerate(drawn):
            table = alloc.activations
            if column not in table.columns:
                continue
            x, _ = _x_axis(table)
            ax.plot(x, _numeric(table, column), lw=1.3, ls=_STYLES[i % len(_STYLES)],
                    color=_color(i), label=alloc.label)
        ax.title = column
        ax.xlabel = "time (s)"
        ax.ylabel = ylabel
    _inner_labels_off(axes, fig.ncols, len(columns))
    fig.legend()
    fig.suptitle(title)
    return _embed(fig, alt, caption)


# --------------------------------------------------------------------------------------------
# Sections: the report of a run is the sections its kind's result class names
# --------------------------------------------------------------------------------------------

#: One section of a page: ``(anchor, heading, body HTML)``.
Section = tuple[str, str, str]
_NO_ALLOC = "No allocations in this run."
#: ``summary.json`` entries the runner writes for every kind (:mod:`musclealloc.app.runner`);
#: the others are the study's own (:func:`_study_section`).
_RUN_ENTRIES = frozenset({
    "status", "scenario", "kind", "description", "source", "origin", "settings_hash",
    "settings", "started", "finished", "elapsed_s", "versions", "n_frames", "muscles",
    "allocations", "warnings", "checks", "notices", "timings_s", "report", "scales"})


def _own_entry(run: RunData) -> Mapping[str, Any]:
    """The study's own ``summary.json`` entry: the one named by its kind (``gait``,
    ``lab_gait``, ...), ``{}`` when there is none."""
    entry = run.summary.get(str(run.summary.get("kind")))
    return entry if isinstance(entry, Mapping) else {}


def _moments_section(run: RunData) -> list[Section]:
    """Joint moments vs % stride (``joint_moments.csv``; method paper Fig. 4)."""
    fig = _moments_figure([(run.name, run.moments)], _toe_off(run)) \
        if run.moments is not None else None
    return [("moments", "Joint moments", fig or _note(
        f"No joint moments ({_MOMENTS} missing or without hip/knee/ankle/support columns)."))]


def _curves_section(run: RunData) -> list[Section]:
    """Every numeric column of ``curves.csv`` against the first (none without the file)."""
    if run.curves is None:
        return []
    fig = _curves_figure(run.curves)
    return [("curves", "Musculotendon curves",
             fig or _note(f"{_CURVES} has no numeric columns to plot."))]


def _muscles_with_forces(run: RunData) -> tuple[list[str], list[AllocationData]]:
    muscles = [m["name"] for m in run.muscles]
    with_forces = [a for a in run.allocations if a.forces is not None]
    out = [m for m in muscles if any(m in a.forces.columns for a in with_forces)]
    for a in with_forces:  # columns of forces.csv that the summary does not list
        out += [c for c in _value_columns(a.forces) if c not in out]
    return out, with_forces


def _muscle_forces_section(run: RunData) -> list[Section]:
    """Every muscle's force with the criteria overlaid (Fig. 5)."""
    allocs = run.allocations
    muscles, with_forces = _muscles_with_forces(run)
    if not allocs:
        body = _note(_NO_ALLOC)
    elif not muscles:
        body = _note("No muscle forces (forces.csv missing in every allocation).")
    else:
        body = _muscle_forces_figure(muscles, with_forces, _toe_off(run))
    return [("forces", "Muscle forces", body)]


def _group_forces_section(run: RunData) -> list[Section]:
    """The plantarflexor and dorsiflexor group forces (Fig. 6)."""
    if not run.allocations:
        return [("groups", "Group forces", _note(_NO_ALLOC))]
    groups = _groups(run.muscles)
    series = [(a.label, a, groups) for a in run.allocations if a.forces is not None]
    return [("groups", "Group forces", _group_forces_figure(series, _toe_off(run)) or _note(
        "No group forces (no muscle is labelled plantarflexor or dorsiflexor, or no forces)."))]


def _activations_section(run: RunData) -> list[Section]:
    """The activations of each criterion × solver, one panel each."""
    allocs = run.allocations
    body = _note(_NO_ALLOC) if not allocs else (_activations_figure(allocs, _toe_off(run)) or
                                                _note("No activations (activations.csv "
                                                      "missing in every allocation)."))
    return [("activations", "Activations", body)]


def _solvers_section(run: RunData) -> list[Section]:
    """The criteria × solvers table (solve time, objective, frames by status, residual,
    reserve), the rows each allocation solved directly, the allocations' notes."""
    allocs = run.allocations
    if not allocs:
        return [("solvers", "Criteria × solvers", _note(_NO_ALLOC))]
    muscles = [m["name"] for m in run.muscles]
    body = _html_table([_allocation_row(a, muscles) for a in allocs], css="solvers")
    body += "".join(_note(f"{a.key}: solved directly (determined by their own rows): "
                          + ", ".join(str(d) for d in a.stats.get("determined") or []))
                    for a in allocs if a.stats.get("determined"))
    body += "".join(_note(n) for a in allocs for n in a.notes)
    return [("solvers", "Criteria × solvers", body)]


def _frames_section(run: RunData) -> list[Section]:
    """Every frame that did not solve optimally, with its status; disagreements of the
    summary's counts and frames.csv."""
    allocs = run.allocations
    if allocs:
        rows = [r for a in allocs for r in _non_optimal_rows(a)]
        notes = [n for a in allocs for n in _status_notes(a)]
        body = (_html_table(rows, css="failed") if rows else
                "<p>Every frame with a recorded status solved optimally.</p>")
        body += "".join(_note(n) for n in notes)
    else:
        body = _note(_NO_ALLOC)
    return [("frames", "Frames not solved optimally", body)]


def _settings_section(run: RunData) -> list[Section]:
    """The scenario's resolved settings (``summary.json`` ``settings``)."""
    settings = run.summary.get("settings")
    return [("settings", "Scenario settings", _settings_block(settings)
             if settings is not None else _note(f"No settings in {_SUMMARY}."))]


def _allocation_sections(run: RunData) -> list[Section]:
    """The allocation panels of a run that has allocations (none otherwise): muscle forces,
    group forces (when a muscle is in a group), activations, criteria × solvers and the frames
    not solved optimally."""
    if not run.allocations:
        return []
    out = _muscle_forces_section(run)
    if _groups(run.muscles):
        out += _group_forces_section(run)
    return out + _activations_section(run) + _solvers_section(run) + _frames_section(run)


def _model_section(run: RunData) -> list[Section]:
    """How the run's model was made (``summary.json`` ``scaling``: a generic model scaled in the
    run, its markers placed; ``ik``: the package's IK of the markers): the factors that are not 1,
    each measurement, the placement's and the IK's marker errors; none when the run did neither."""
    own = _own_entry(run)
    scaling = run.summary.get("scaling") or own.get("scaling")
    ik = run.summary.get("ik")
    if not scaling and not ik:
        return []
    parts = []
    if scaling:
        parts.append(_note(f"Scaled in the run with {scaling.get('setup')} (musclealloc.scaling, "
                           f"as OpenSim's ScaleTool): {scaling.get('mass_kg', float('nan')):.4g} "
                           f"kg, {scaling.get('paths_scaled')} paths' lengths scaled; written as "
                           f"{scaling.get('model_file')}."))
        parts.append(_html_table([{"body": b, "sx": _fmt(f[0], ".6g"), "sy": _fmt(f[1], ".6g"),
                                   "sz": _fmt(f[2], ".6g")}
                                  for b, f in (scaling.get("factors") or {}).items()]))
        parts.append(_html_table([
            {"measurement": m["name"],
             "factor": _fmt(m["factor"]) if m.get("factor") is not None else "not used",
             "marker pairs (model m / trial m)": "; ".join(
                 f"{p['markers'][0]}-{p['markers'][1]} {p['model_m']:.4f} / {p['trial_m']:.4f}"
                 for p in m.get("pairs", [])) or m.get("why_not", "")}
            for m in scaling.get("measurements") or []]))
        pl = scaling.get("placement")
        if pl:
            rms, top = 1e3 * pl["rms_error_m"], 1e3 * pl["max_error_m"]
            parts.append(_note(f"Markers placed on the static pose: {pl['moved']} moved, "
                               f"{len(pl['deleted'])} deleted; its marker errors RMS {rms:.1f} "
                               f"mm, max {top:.1f} mm ({pl['worst_marker']})."))
        for text in list(scaling.get("notes") or []) + list(scaling.get("issues") or []):
            parts.append(_note(text))
    if ik:
        worst = run.summary.get("ik_marker_error_sagittal_max_m") or {}
        mk = max(worst, key=lambda k: worst[k]) if worst else None
        parts.append(_note(
            f"Coordinates by the package's IK of {ik.get('markers_file')} ({ik.get('frames')} "
            f"frames, written as {ik.get('file')}): marker RMS median "
            f"{1e3 * ik.get('rms_error_m_median', float('nan')):.1f} mm (3-D; lateral offset "
            f"{1e3 * ik.get('lateral_offset_m', float('nan')):.1f} mm)"
            + (f", worst sagittal {1e3 * worst[mk]:.1f} mm ({mk})" if mk else "") + "."))
    return [("model_scaling", "Model: scaling and inverse kinematics",
             "\n".join(p for p in parts if p))]


def _study_section(run: RunData) -> list[Section]:
    """The study's own ``summary.json`` entries (those the runner does not write for every
    kind), flattened to ``entry.key`` rows; none when there are none."""
    own = {k: v for k, v in run.summary.items() if k not in _RUN_ENTRIES}
    if not own:
        return []
    rows = [{"entry": k, "value": v} for k, v in _flat(own).items()]
    return [("study", "Study summary", _html_table(rows, css="study"))]


def _csv_shape(path: Path) -> tuple[int, list[str]]:
    """Rows and column names of a CSV file (the header line and a count of lines)."""
    with path.open("rb") as fh:
        header = fh.readline().decode("utf-8", "replace").rstrip("\r\n")
        rows = sum(1 for line in fh if line.strip())
    return rows, next(iter(csv.reader([header])), [])


def _tables_section(run: RunData) -> list[Section]:
    """Every CSV table of the run folder: its rows and columns."""
    rows = []
    for path in sorted(run.run_dir.rglob("*.csv")):
        try:
            n, columns = _csv_shape(path)
        except OSError as exc:
            raise MuscleallocError(f"{path}: cannot read the CSV file: {exc}") from exc
        shown = ", ".join(columns[:12]) + (f", ... (+{len(columns) - 12})"
                                           if len(columns) > 12 else "")
        rows.append({"table": path.relative_to(run.run_dir).as_posix(), "rows": str(n),
                     "columns": str(len(columns)), "names": shown})
    body = _html_table(rows, css="tables") if rows else _note("No CSV tables in this run.")
    return [("tables", "Output tables", body)]


def _legs_section(run: RunData) -> list[Section]:
    """Per leg of the study's own entry (``legs``): the strides found and excluded, the segment
    table used (and its source), the figure ``<leg file>.png`` (every stride, mean, mean ± SD
    band) the study wrote; first the joint-centre fit residuals and the plate contacts."""
    lab = _own_entry(run)
    if not lab.get("legs"):
        return [("lab", "Joint centres and plates",
                 _note(f"No legs in {_SUMMARY} (its {run.summary.get('kind')!s} entry)."))]
    out = []
    med = lab.get("fit_residual_median_m") or {}
    rows = [{"segment": k, "median fit residual (mm)": _fmt(1e3 * v, ".3g"),
             "max (mm)": _fmt(1e3 * (lab.get("fit_residual_max_m") or {}).get(k, math.nan),
                              ".3g")} for k, v in med.items()]
    intro = (f"<p>Marker set {_e(lab.get('marker_set'))}, hip regression "
             f"{_e(lab.get('hip_method'))}. Plate contacts: "
             + _e(", ".join(f"plate {c['plate'] or '0'!s} -> {c['foot']} "
                            f"{c['start_s']:.4g}-{c['end_s']:.4g} s"
                            for c in lab.get("contacts") or [])) + ".</p>")
    out.append(("lab", "Joint centres and plates", intro + _html_table(rows)))
    for side, leg in (lab.get("legs") or {}).items():
        strides = [{"stride": str(k), "heel strike (s)": _fmt(st["start_s"]),
                    "next heel strike (s)": _fmt(st["end_s"]), "plate": _fmt(st["plate"])}
                   for k, st in enumerate(leg.get("strides") or [])]
        excluded = [{"heel strike (s)": _fmt(st["start_s"]), "next (s)": _fmt(st["end_s"]),
                     "reason": _fmt(st["reason"])} for st in leg.get("excluded_strides") or []]
        source = leg.get("segment_source")
        seg_text = (f"the OpenSim model {lab.get('segment_parameters_source')}"
                    if source == "segment_parameters" else
                    f"segment_table ({source}, age group {leg.get('age_group')})")
        seg_rows = [{k: (_fmt(v) if not isinstance(v, str) else v) for k, v in r.items()}
                    for r in leg.get("segment_table") or []]
        body = (f"<p>{len(strides)} clean stride(s) analysed, {len(excluded)} excluded; "
                f"{leg.get('frames_in_strides')} frames in analysed strides, "
                f"{leg.get('frames_outside')} outside (status 'outside' in "
                f"{_e(leg.get('file'))}). Segments: {_e(seg_text)}.</p>"
                + _html_table(strides) + (_html_table(excluded) if excluded else "")
                + _html_table(seg_rows))
        png = run.run_dir / str(leg.get("file", "")).replace(".csv", ".png")
        if png.is_file():
            data = base64.b64encode(png.read_bytes()).decode("ascii")
            body += (f'<figure><img alt="{_e(side)} joint moments" '
                     f'src="data:image/png;base64,{data}"><figcaption>{_e(side)} leg: joint '
                     "moments of every stride (grey), mean and mean ± SD band, extensor / "
                     "plantarflexor positive.</figcaption></figure>")
        else:
            body += _note(f"{png.name} missing.")
        out.append((f"moments_{side}", f"Joint moments, {side} leg", body))
    return out


_GENERALIZED = "inverse_dynamics.csv"


def _generalized_forces_section(run: RunData) -> list[Section]:
    """One panel per coordinate of ``inverse_dynamics.csv`` (OpenSim's generalized forces)."""
    table = _read_csv(run.run_dir / _GENERALIZED)
    fig = _generalized_forces_figure(table) if table is not None else None
    return [("inverse_dynamics", "Inverse dynamics", fig or _note(
        f"No generalized forces ({_GENERALIZED} missing or without columns)."))]


def _actuators(run: RunData) -> list[str]:
    """The columns of the allocations' activations.csv that are not muscles of the summary
    (the force set's actuators: residual and reserve actuators)."""
    muscles = [m["name"] for m in run.muscles]
    others: list[str] = []
    for a in run.allocations:
        if a.activations is not None:
            others += [c for c in _value_columns(a.activations)
                       if c not in muscles and c not in others]
    return others


def _activation_panels_section(run: RunData) -> list[Section]:
    """Each muscle's activation in its own panel against time, the criteria × solvers
    overlaid."""
    allocs = run.allocations
    muscles = [m["name"] for m in run.muscles]
    crit = ", ".join(a.label for a in allocs)
    body = _note(_NO_ALLOC) if not allocs else (_columns_figure(
        muscles, allocs, "Muscle activations by criterion", "activation", "activations",
        f"Activation of each muscle, criteria × solvers overlaid ({crit}). Gaps are frames "
        "that did not solve.") or _note("No muscle activations (activations.csv missing)."))
    return [("activations", "Muscle activations", body)]


def _actuator_controls_section(run: RunData) -> list[Section]:
    """Each actuator's control (the activations.csv columns that are no muscle) in its own
    panel, the criteria overlaid; none when there is no such column."""
    others = _actuators(run)
    if not others:
        return []
    body = _columns_figure(
        others, run.allocations, "Actuator controls by criterion", "control",
        "actuator controls", "Control of each actuator of the force set (its force or moment is "
        "the control times its optimal force; residual and reserve actuators), criteria "
        "overlaid.")
    return [("actuators", "Actuator controls", body or _note(_NO_ALLOC))]


# --------------------------------------------------------------------------------------------
# Joint moments of a run for the comparison: where its kind's report finds them
# --------------------------------------------------------------------------------------------

#: A run's joint-moment series for :func:`compare_runs`: ``(label suffix, table)`` pairs (tables
#: in ``joint_moments.csv``'s columns: ``time_s``, ``stride_pct``, ``<joint>_Nm`` ...), and notes
#: naming what could not be placed and why.
MomentSeries = tuple[list[tuple[str, pd.DataFrame]], list[str]]
#: OpenSim's side suffixes of the gait models' coordinates (``hip_flexion_r``).
_SIDES = {"r": "right", "l": "left"}
#: Per joint the OpenSim coordinate whose generalized force is its flexion moment, and the sign
#: that gives the package's convention (docs/conventions.md: hip and knee extensor, ankle
#: plantarflexor positive; ours = sign · OpenSim, docs/labgait.md): hip_flexion + = flexion and
#: ankle_angle + = dorsiflexion (OpenSim's gait models), so −1; knee_angle's direction differs
#: between models (gait2392 / gait10dof18musc: −120°…10°, + = extension; Rajagopal: 0…120°,
#: + = flexion), so its sign (None here) comes from the model's coordinate range.
_OPENSIM_JOINTS: dict[str, tuple[str, float | None]] = {
    "hip": ("hip_flexion", -1.0), "knee": ("knee_angle", None), "ankle": ("ankle_angle", -1.0)}
_MOMENT_SUFFIXES = ("_Nm", "_Nm_per_kg")


def _own_moments(run: RunData) -> MomentSeries:
    """``joint_moments.csv`` (the ``joint_moments`` section's file)."""
    if run.moments is None:
        return [], [f"{_MOMENTS} missing"]
    if not _moment_columns([run.moments])[0]:
        return [], [f"{_MOMENTS} has no hip/knee/ankle/support column"]
    return [("", run.moments)], []


def _leg_files(run: RunData) -> dict[str, str]:
    """Per leg the joint-moment file the study wrote (its ``summary.json`` entry's
    ``legs.<side>.file``: the ``legs`` section's source)."""
    legs = _own_entry(run).get("legs")
    if not isinstance(legs, Mapping):
        return {}
    return {str(side): str(leg["file"]) for side, leg in legs.items()
            if isinstance(leg, Mapping) and leg.get("file")}


def _stride_frames(table: pd.DataFrame) -> tuple[pd.DataFrame, str]:
    """A leg's frames on % stride: the table when every frame has a finite ``stride_pct`` (or
    none has); else the frames of its analysed stride, or the mean of its strides (``stride``
    column; each interpolated on 0–100 % by 1 %, within its own frames) when it has several.
    Also the label's addition (``mean of 3 strides``) or ""."""
    if "stride_pct" not in table.columns:
        return table, ""
    pct = _numeric(table, "stride_pct")
    inside = np.isfinite(pct)
    if inside.all() or not inside.any():
        return table, ""
    stride = _numeric(table, "stride") if "stride" in table.columns else np.zeros(len(table))
    ids = sorted({float(k) for k in stride[inside] if np.isfinite(k)})
    if len(ids) <= 1:
        return table[inside].reset_index(drop=True), ""
    grid = np.linspace(0.0, 100.0, 101)
    out: dict[str, np.ndarray] = {"stride_pct": grid}
    for column in (str(c) for c in table.columns if str(c).endswith(_MOMENT_SUFFIXES)):
        y = _numeric(table, column)
        rows = []
        for k in ids:
            sel = inside & (stride == k)
            order = np.argsort(pct[sel])
            xs, ys = pct[sel][order], y[sel][order]
            rows.append(np.where((grid >= xs[0]) & (grid <= xs[-1]), np.interp(grid, xs, ys),
                                 np.nan))
        stack = np.vstack(rows)
        n = np.isfinite(stack).sum(axis=0)
        out[column] = np.where(n > 0, np.nansum(stack, axis=0) / np.maximum(n, 1), np.nan)
    return pd.DataFrame(out), f"mean of {len(ids)} strides"


def _leg_moments(run: RunData) -> MomentSeries:
    """Each leg's joint moments (:func:`_leg_files`), labelled by the leg."""
    files = _leg_files(run)
    if not files:
        return [], [f"no legs with a joint-moment file in {_SUMMARY} (its "
                    f"{run.summary.get('kind')!s} entry)"]
    series, notes = [], []
    for side, name in files.items():
        table = _read_csv(run.run_dir / name)
        if table is None:
            notes.append(f"{side} leg: {name} missing")
            continue
        if not _moment_columns([table])[0]:
            notes.append(f"{side} leg: {name} has no hip/knee/ankle/support column")
            continue
        table, how = _stride_frames(table)
        series.append((f"{side}, {how}" if how else side, table))
    return series, notes


def _osim_models(settings: Any) -> list[str]:
    """The OpenSim model files (values ending in ``.osim``) of a run's settings."""
    if isinstance(settings, Mapping):
        return [m for v in settings.values() for m in _osim_models(v)]
    if isinstance(settings, list):
        return [m for v in settings for m in _osim_models(v)]
    return [settings] if isinstance(settings, str) and settings.lower().endswith(".osim") else []


def _coordinate_ranges(run: RunData) -> tuple[dict[str, tuple[float, float]], str]:
    """The rotational coordinates' ranges (rad) of the run's OpenSim model (its settings' one
    ``.osim`` file), or ``{}`` and why not."""
    import xml.etree.ElementTree as ET

    models = sorted(set(_osim_models(run.summary.get("settings"))))
    if len(models) != 1:
        return {}, (f"{len(models)} OpenSim models in the run's settings" if models else
                    "no OpenSim model (.osim) in the run's settings")
    try:
        root = ET.parse(models[0]).getroot()
    except (OSError, ET.ParseError) as exc:
        return {}, f"cannot read the model {models[0]}: {exc}"
    ranges = {}
    for coord in root.iter("Coordinate"):
        text = (coord.findtext("range") or "").split()
        try:
            lo, hi = (float(v) for v in text)
        except ValueError:
            continue
        ranges[str(coord.get("name"))] = (lo, hi)
    return ranges, models[0]


def _knee_sign(coordinate: str, ranges: Mapping[str, tuple[float, float]],
               source: str) -> tuple[float | None, str]:
    """The sign giving the knee extensor moment from ``coordinate``'s generalized force: +1
    when the range is mostly negative (flexion negative), −1 when mostly positive; None (and
    why) when the model does not tell."""
    if coordinate not in ranges:
        return None, (f"its sign depends on the model's {coordinate} range, and {source}"
                      if not ranges else f"{coordinate} has no range in {source}")
    lo, hi = ranges[coordinate]
    deg = f"{math.degrees(lo):.0f}°…{math.degrees(hi):.0f}°"
    if -lo >= 3.0 * max(hi, 0.0) and lo < 0.0:
        return 1.0, f"{coordinate} {deg}: + is extension"
    if hi >= 3.0 * max(-lo, 0.0) and hi > 0.0:
        return -1.0, f"{coordinate} {deg}: + is flexion"
    return None, f"{coordinate} range {deg} does not tell flexion from extension"


def _generalized_moments(run: RunData) -> MomentSeries:
    """OpenSim's generalized forces (``inverse_dynamics.csv``, the ``generalized_forces``
    section's file) placed on the joints where the coordinate is a side's hip, knee or ankle
    flexion (:data:`_OPENSIM_JOINTS`), in the package's sign convention; against time (the
    file has no stride). The columns not placed are named."""
    table = _read_csv(run.run_dir / _GENERALIZED)
    if table is None:
        return [], [f"{_GENERALIZED} missing"]
    columns = _value_columns(table)
    if "time_s" not in table.columns or not columns:
        return [], [f"{_GENERALIZED} has no time_s or no generalized-force column"]
    ranges: tuple[dict[str, tuple[float, float]], str] | None = None
    series, notes, used = [], [], set()
    for s, side in _SIDES.items():
        out: dict[str, np.ndarray] = {"time_s": _numeric(table, "time_s")}
        how = []
        for joint, (coordinate, sign) in _OPENSIM_JOINTS.items():
            column = f"{coordinate}_{s}_moment"
            if column not in columns:
                continue
            why = ""
            if sign is None:
                ranges = ranges or _coordinate_ranges(run)
                sign, why = _knee_sign(f"{coordinate}_{s}", *ranges)
                if sign is None:
                    notes.append(f"{column} not placed on the {joint}: {why}")
                    continue
            out[f"{joint}_Nm"] = sign * _numeric(table, column)
            used.add(column)
            how.append(f"{joint} = {'−' if sign < 0 else '+'}{column}"
                       + (f" ({why})" if why else ""))
        if not how:
            continue
        if all(f"{j}_Nm" in out for j in ("hip", "knee", "ankle")):
            out["support_Nm"] = out["hip_Nm"] + out["knee_Nm"] + out["ankle_Nm"]
        series.append((side, pd.DataFrame(out)))
        notes.append(f"{side}: OpenSim's generalized forces ({_GENERALIZED}) in the package's "
                     "convention (extensor / plantarflexor positive): " + ", ".join(how)
                     + "; against time (the run has no stride events)")
    rest = [c for c in columns if c not in used]
    if rest:
        notes.append("not placed: " + ", ".join(rest) + " (not a hip, knee or ankle flexion "
                     "coordinate of a side: " + ", ".join(
                         f"{c}_{s}" for c, _ in _OPENSIM_JOINTS.values() for s in _SIDES) + ")")
    return series, notes


#: Where a run finds its joint moments, by the report section that shows them (a kind's
#: ``report_sections``, :func:`report_sections`): the one source of :func:`compare_runs`.
_MOMENT_SOURCES: dict[str, Callable[[RunData], MomentSeries]] = {
    "joint_moments": _own_moments,
    "legs": _leg_moments,
    "generalized_forces": _generalized_moments,
}


def _run_moments(run: RunData) -> MomentSeries:
    """A run's joint-moment series and notes from the moment sections its kind's report names
    (:data:`_MOMENT_SOURCES`); ``joint_moments.csv`` for a kind that names none."""
    names = [n for n in report_sections(run.summary.get("kind")) if n in _MOMENT_SOURCES]
    series: list[tuple[str, pd.DataFrame]] = []
    notes: list[str] = []
    for name in names or ["joint_moments"]:
        got, said = _MOMENT_SOURCES[name](run)
        series += got
        notes += said
    return series, notes


#: The sections a report is made of, by name: each a function of the run (:class:`RunData`)
#: returning its sections (none when it has nothing to show). A study's result class names
#: its report's sections, in order, in ``report_sections`` (:func:`report_sections`).
SECTIONS: dict[str, Callable[[RunData], list[Section]]] = {
    "joint_moments": _moments_section,
    "legs": _legs_section,
    "generalized_forces": _generalized_forces_section,
    "curves": _curves_section,
    "muscle_forces": _muscle_forces_section,
    "group_forces": _group_forces_section,
    "activations": _activations_section,
    "activation_panels": _activation_panels_section,
    "actuator_controls": _actuator_controls_section,
    "solvers": _solvers_section,
    "frames": _frames_section,
    "allocations": _allocation_sections,
    "model_scaling": _model_section,
    "study": _study_section,
    "tables": _tables_section,
    "settings": _settings_section,
}
#: The sections of a kind whose result class names none (after the run table and the checks,
#: which every report has): its own summary entries, its tables, the allocation panels when it
#: has allocations, the settings.
DEFAULT_SECTIONS: tuple[str, ...] = ("study", "tables", "allocations", "settings")


def report_sections(kind: Any) -> tuple[str, ...]:
    """The names of the sections (:data:`SECTIONS`) of a run of ``kind``: its result class's
    ``report_sections`` (:func:`musclealloc.studies.base.result_class`), else
    :data:`DEFAULT_SECTIONS` (an unknown kind too).

    Args:
        kind: the run's ``summary.json`` ``kind``.

    Raises:
        MuscleallocError: a name that is not a section of :data:`SECTIONS`.
    """
    from musclealloc.studies.base import result_class

    try:
        cls = result_class(str(kind))
    except KeyError:
        return DEFAULT_SECTIONS
    names = tuple(getattr(cls, "report_sections", None) or DEFAULT_SECTIONS)
    unknown = [n for n in names if n not in SECTIONS]
    if unknown:
        raise MuscleallocError(f"{cls.__name__}.report_sections: unknown report section(s) "
                               f"{', '.join(map(repr, unknown))} (sections: "
                               f"{', '.join(SECTIONS)})")
    return names


# --------------------------------------------------------------------------------------------
# Public API
# --------------------------------------------------------------------------------------------


def write_report(
    run_dir: Path,
    *,
    out: Path | None = None,
    title: str | None = None,
    folder: str | None = None,
) -> Path:
    """Write a self-contained HTML report of one scenario run and return its path.

    ``run_dir`` is a run folder (layout in the module docstring); ``out`` defaults to
    ``run_dir/report.html`` and is written atomically (temporary file + :func:`os.replace`);
    ``title`` defaults to ``"<scenario> (<kind>)"``; ``folder`` is the folder shown in the run
    table (default ``run_dir``: the runner passes the final folder while it writes into a
    temporary one). The page: the run table, the run-health checks, then the sections the
    kind's result class names (:func:`report_sections`). Missing pieces are skipped with a note.
    """
    run = load_run(run_dir)
    out = Path(out) if out is not None else run.run_dir / "report.html"
    kind = run.summary.get("kind")
    title = title if title is not None else (f"{run.name} ({kind})" if kind else run.name)
    sections: list[Section] = [("run", "Run", _header(run, folder))]
    health = _health(run.summary)
    if health:
        sections.append(("health", "Run health", health))
    for name in report_sections(kind):
        sections += SECTIONS[name](run)
    return _write_atomic(out, _page(title, sections))


def write_osim_report(run_dir: Path, *, out: Path | None = None, title: str | None = None,
                      folder: str | None = None) -> Path:
    """:func:`write_report` (kept for callers of the former ``osim`` report: the sections of a
    run come from its kind's result class now).

    Args:
        run_dir: the run's folder (with ``summary.json``).
        out: the HTML file (default ``run_dir/report.html``).
        title: the page title (default ``"<name> (<kind>)"``).
        folder: the folder named in the run table (default the run's own).

    Returns:
        The path written.
    """
    return write_report(run_dir, out=out, title=title, folder=folder)


def _flat(settings: Any, prefix: str = "") -> dict[str, str]:
    """``{"section.key": value}`` of a settings tree (values as compact JSON)."""
    if not isinstance(settings, Mapping):
        return {prefix: json.dumps(settings, sort_keys=True, default=str)} if prefix else {}
    out: dict[str, str] = {}
    for k, v in settings.items():
        out.update(_flat(v, f"{prefix}.{k}" if prefix else str(k)))
    return out


#: settings that differ between runs without telling them apart in a label
_LABEL_SKIP = ("allocation.runs", "scenario.name", "scenario.description")


def _unique_labels(runs: Sequence[RunData]) -> list[str]:
    """Scenario names; runs sharing a name are told apart by the settings that set each apart
    from the others (``winter_gait [analysis.cutoff_hz=4]``: per run, the differing keys its
    value shares with the fewest other runs first, each kept only if it parts the run from
    some run not yet parted; at most 3 shown, ``+N more`` for the other differing keys), else
    (the same settings) by their folder."""
    names = [r.name for r in runs]
    labels = []
    for run, name in zip(runs, names, strict=True):
        if names.count(name) == 1:
            label = name
        else:
            same = [r for r in runs if r.name == name]
            flats = [_flat(r.summary.get("settings") or {}) for r in same]
            keys = sorted({k for f in flats for k in f})
            differ = [k for k in keys if not k.startswith(_LABEL_SKIP)
                      and len({f.get(k) for f in flats}) > 1]
            mine = _flat(run.summary.get("settings") or {})
            others = [f for r, f in zip(same, flats, strict=True) if r is not run]
            order = sorted(differ, key=lambda k: (sum(f.get(k) == mine.get(k) for f in others),
                                                  k))
            chosen, left = [], others
            for k in order:
                if left and any(f.get(k) != mine.get(k) for f in left):
                    chosen.append(k)
                    left = [f for f in left if f.get(k) == mine.get(k)]
            shown = chosen[:3]
            parts = [f"{k}={mine.get(k, '—')}" for k in shown]
            if len(differ) > len(shown):
                parts.append(f"+{len(differ) - len(shown)} more")
            label = (f"{name} [{', '.join(parts)}]" if chosen and not left
                     else f"{name} [{', '.join([*parts, run.run_dir.name])}]")
        while label in labels:
            where = f"{run.run_dir.parent.name}/{run.run_dir.name}"
            label = f"{label} [{where}]" if where not in label else label + "'"
        labels.append(label)
    return labels


def _compare_moments(runs: Sequence[RunData], labels: Sequence[str]) -> str:
    """The joint moments of every run (:func:`_run_moments`: a leg, or a side of OpenSim's
    generalized forces, is one series ``"<run> (<side>)"``): those on % stride on the same axes,
    those against time (no stride) on a second figure of the same panels; then per run what
    could not be placed, and why."""
    on_stride: list[tuple[str, pd.DataFrame]] = []
    on_time: list[tuple[str, pd.DataFrame]] = []
    notes = []
    for lab, run in zip(labels, runs, strict=True):
        series, said = _run_moments(run)
        for suffix, table in series:
            target = on_stride if _x_axis(table)[1] == "% stride" else on_time
            target.append((f"{lab} ({suffix})" if suffix else lab, table))
        if not series:
            notes.append(f"No joint moments in {lab}: " + "; ".join(said or ["none found"])
                         + ".")
        else:
            notes += [f"{lab}: {n}." for n in said]
    figures = [f for f in (_moments_figure(on_stride, overlay=True) if on_stride else None,
                           _moments_figure(on_time, overlay=True) if on_time else None) if f]
    if on_stride and on_time and len(figures) == 2:
        figures[1] = ("<p>Against time: the series without % stride ("
                      + _e(", ".join(lab for lab, _ in on_time)) + "), same panels and "
                      "sign convention.</p>" + figures[1])
    body = "".join(figures) or _note("No run has joint moments.")
    return body + "".join(_note(n) for n in notes)


def compare_runs(run_dirs: Sequence[Path], *, out: Path, title: str | None = None) -> Path:
    """Write one HTML report overlaying several runs and return its path.

    Joint moments of every run on the same axes (:func:`_compare_moments`; what a run cannot
    place is named); group forces per run × criterion × solver; one table with one row per
    run × criterion × solver. Runs are labelled by scenario name; runs
    that share one by the settings that differ between them (else their folder). ``out`` is
    written atomically.

    Args:
        run_dirs: the run folders (each with its ``summary.json``); at least one.
        out: the HTML file to write.
        title: the page title (default ``"Comparison: "`` and the run labels).
    """
    if not run_dirs:
        raise MuscleallocError(f"{out}: compare_runs needs at least one run folder")
    runs = [load_run(Path(d)) for d in run_dirs]
    labels = _unique_labels(runs)
    title = title if title is not None else "Comparison: " + ", ".join(labels)

    overview = _html_table([{"run": lab, "kind": _fmt(r.summary.get("kind")),
                             "status": _fmt(r.summary.get("status")),
                             "allocations": str(len(r.allocations)),
                             "folder": str(r.run_dir)} for lab, r in zip(labels, runs,
                                                                         strict=True)])
    overview += "".join(_note(f"{lab}: {n}") for lab, r in zip(labels, runs, strict=True)
                        for n in r.notes)
    sections = [("runs", "Runs", overview)]

    sections.append(("moments", "Joint moments", _compare_moments(runs, labels)))

    series = [(f"{lab}: {a.label}", a, _groups(r.muscles))
              for lab, r in zip(labels, runs, strict=True) for a in r.allocations
              if a.forces is not None]
    body = (_group_forces_figure(series) if series else None) or _note(
        "No group forces in any run.")
    sections.append(("groups", "Group forces", body))

    rows = []
    for lab, r in zip(labels, runs, strict=True):
        for a in r.allocations:
            rows.append({"run": lab, **_allocation_row(a, [m["name"] for m in r.muscles])})
    body = _html_table(rows, css="solvers") if rows else _note("No allocations in any run.")
    sections.append(("solvers", "Criteria × solvers", body))
    failed = [{"run": lab, **row} for lab, r in zip(labels, runs, strict=True)
              for a in r.allocations for row in _non_optimal_rows(a)]
    if rows:
        sections.append(("frames", "Frames not solved optimally",
                         _html_table(failed, css="failed") if failed else
                         "<p>Every frame with a recorded status solved optimally.</p>"))
    return _write_atomic(Path(out), _page(title, sections))


