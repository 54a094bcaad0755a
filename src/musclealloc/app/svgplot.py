"""Small SVG line charts for the HTML reports (no matplotlib: nothing to import, ~ms to draw).

A :class:`Figure` is a grid of :class:`Axes` panels with a title, an optional legend under the
panels, and fixed margins; :meth:`Figure.to_svg` returns the SVG text. Units are SVG pixels at
100 px per inch (the reports' former PNG resolution): ``Figure(..., panel=(3.2, 2.5))`` makes
320 × 250 px panels. Each panel draws polylines (NaN values break a line), horizontal and vertical
reference lines, shaded x spans, a title, axis labels and "nice" ticks (steps 1, 2, 2.5 or 5
× 10^k, about ``nbins`` of them). Text is drawn by the browser (``font-family: sans-serif``);
every string is XML-escaped.

Arrays follow the package convention: ``x, y: (n,)`` samples of one line.
"""

from __future__ import annotations

import html
import math
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

__all__ = ["Line", "Axes", "Figure", "nice_ticks"]

PX_PER_IN = 100.0
_FONT = "DejaVu Sans, Arial, Helvetica, sans-serif"
#: panel margins (px): room for the y tick labels and label, the title, the x ticks and label
_LEFT, _RIGHT, _TOP, _BOTTOM = 62.0, 14.0, 24.0, 40.0
_DASHES = {"-": None, "--": (6.0, 3.0), "-.": (6.0, 3.0, 1.5, 3.0), ":": (1.5, 2.5)}


def _esc(text: object) -> str:
    return html.escape(str(text), quote=True)


def nice_ticks(lo: float, hi: float, nbins: int = 4) -> np.ndarray:
    """Ticks covering ``[lo, hi]`` with a step of 1, 2, 2.5 or 5 × 10^k (about ``nbins`` steps)."""
    if not (math.isfinite(lo) and math.isfinite(hi)):
        return np.array([0.0])
    if hi <= lo:
        lo, hi = lo - 0.5 * (abs(lo) or 1.0), hi + 0.5 * (abs(hi) or 1.0)
    raw = (hi - lo) / max(nbins, 1)
    mag = 10.0 ** math.floor(math.log10(raw))
    step = next(m * mag for m in (1.0, 2.0, 2.5, 5.0, 10.0) if m * mag >= raw * (1 - 1e-9))
    first = math.floor(lo / step + 1e-9) * step
    last = math.ceil(hi / step - 1e-9) * step
    n = int(round((last - first) / step))
    return first + step * np.arange(n + 1)


def _tick_label(v: float, step: float) -> str:
    decimals = max(0, -math.floor(math.log10(step) + 1e-9)) if step > 0 else 0
    if step > 0 and decimals and abs(round(step * 10**decimals) - step * 10**decimals) > 1e-6:
        decimals += 1  # 2.5 × 10^k
    text = f"{v:.{decimals}f}"
    return "0" if text.strip("-0.") == "" else text


@dataclass
class Line:
    """One polyline of a panel."""

    x: np.ndarray
    y: np.ndarray
    color: str
    ls: str = "-"
    lw: float = 1.4
    label: str | None = None


@dataclass
class Axes:
    """One panel: lines, reference lines and spans, title and labels; limits chosen on drawing
    (``xlim`` when set, else the data range; y: the nice ticks around the data)."""

    lines: list[Line] = field(default_factory=list)
    hlines: list[tuple[float, str, float]] = field(default_factory=list)
    vlines: list[tuple[float, str, str, float]] = field(default_factory=list)
    spans: list[tuple[float, float, str]] = field(default_factory=list)
    notes: list[tuple[float, str, str]] = field(default_factory=list)
    title: str = ""
    xlabel: str = ""
    ylabel: str = ""
    xlim: tuple[float, float] | None = None
    xticks: Sequence[float] | None = None
    show_xticklabels: bool = True
    inner_legend: bool = False

    def plot(self, x: np.ndarray, y: np.ndarray, *, color: str, ls: str = "-", lw: float = 1.4,
             label: str | None = None) -> None:
        """Add a line (``x``, ``y`` of the same length; NaN breaks it)."""
        self.lines.append(Line(np.asarray(x, float), np.asarray(y, float), color, ls, lw, label))

    def axhline(self, y: float, *, color: str = "#999999", lw: float = 0.6) -> None:
        """A horizontal reference line across the panel."""
        self.hlines.append((float(y), color, lw))

    def axvline(self, x: float, *, color: str = "#595959", ls: str = ":", lw: float = 1.0) -> None:
        """A vertical reference line across the panel."""
        self.vlines.append((float(x), color, ls, lw))

    def axvspan(self, x0: float, x1: float, *, color: str = "#ebebeb") -> None:
        """A shaded band ``x0 <= x <= x1`` behind the lines."""
        self.spans.append((float(x0), float(x1), color))

    def note(self, x: float, text: str, *, color: str = "#595959") -> None:
        """Small text at ``x``, at the top of the panel (e.g. ``toe-off``)."""
        self.notes.append((float(x), text, color))

    # -------------------------------------------------------------------------------- drawing
    def _limits(self) -> tuple[float, float, np.ndarray, float, float, np.ndarray]:
        xs = [ln.x[np.isfinite(ln.x)] for ln in self.lines]
        ys = [ln.y[np.isfinite(ln.y) & np.isfinite(ln.x)] for ln in self.lines]
        xs = np.concatenate(xs) if xs else np.array([])
        ys = np.concatenate(ys + [np.array([h[0] for h in self.hlines])]) if ys or self.hlines \
            else np.array([])
        if self.xlim is not None:
            x0, x1 = self.xlim
        elif xs.size:
            x0, x1 = float(xs.min()), float(xs.max())
            if x1 <= x0:
                x0, x1 = x0 - 0.5, x1 + 0.5
        else:
            x0, x1 = 0.0, 1.0
        xt = np.asarray(self.xticks, float) if self.xticks is not None else \
            nice_ticks(x0, x1, 5)
        xt = xt[(xt >= x0 - 1e-9 * abs(x1 - x0)) & (xt <= x1 + 1e-9 * abs(x1 - x0))]
        lo, hi = (float(ys.min()), float(ys.max())) if ys.size else (0.0, 1.0)
        pad = 0.05 * (hi - lo) if hi > lo else 0.5 * (abs(hi) or 1.0)
        y0, y1 = lo - pad, hi + pad
        yt = nice_ticks(y0, y1, 4)
        yt = yt[(yt >= y0) & (yt <= y1)]
        return x0, x1, xt, y0, y1, yt

    def _svg(self, ox: float, oy: float, w: float, h: float) -> list[str]:
        """SVG elements of the panel whose cell's top-left corner is ``(ox, oy)``."""
        x0, x1, xt, y0, y1, yt = self._limits()
        px0, py0 = ox + _LEFT, oy + _TOP
        pw, ph = w - _LEFT - _RIGHT, h - _TOP - _BOTTOM

        def sx(v: np.ndarray | float) -> np.ndarray | float:
            return px0 + (np.asarray(v, float) - x0) / (x1 - x0) * pw

        def sy(v: np.ndarray | float) -> np.ndarray | float:
            return py0 + ph - (np.asarray(v, float) - y0) / (y1 - y0) * ph

        out = [f'<clipPath id="c{int(ox)}_{int(oy)}"><rect x="{px0:.1f}" y="{py0:.1f}" '
               f'width="{pw:.1f}" height="{ph:.1f}"/></clipPath>']
        clip = f'clip-path="url(#c{int(ox)}_{int(oy)})"'
        for a, b, color in self.spans:
            xa, xb = max(float(sx(a)), px0), min(float(sx(b)), px0 + pw)
            if xb > xa:
                out.append(f'<rect x="{xa:.1f}" y="{py0:.1f}" width="{xb - xa:.1f}" '
                           f'height="{ph:.1f}" fill="{color}"/>')
        for y, color, lw in self.hlines:
            if y0 <= y <= y1:
                out.append(f'<line x1="{px0:.1f}" x2="{px0 + pw:.1f}" y1="{sy(y):.1f}" '
                           f'y2="{sy(y):.1f}" stroke="{color}" stroke-width="{lw}"/>')
        for line in self.lines:
            out.extend(_polyline(line, sx, sy, clip))
        for x, color, ls, lw in self.vlines:
            if x0 <= x <= x1:
                dash = _dash_attr(ls, lw)
                out.append(f'<line x1="{sx(x):.1f}" x2="{sx(x):.1f}" y1="{py0:.1f}" '
                           f'y2="{py0 + ph:.1f}" stroke="{color}" stroke-width="{lw}"{dash}/>')
        for x, text, color in self.notes:
            if x0 <= x <= x1:
                out.append(f'<text x="{sx(x) + 3:.1f}" y="{py0 + 10:.1f}" font-size="9" '
                           f'fill="{color}">{_esc(text)}</text>')
        # frame, ticks, labels
        out.append(f'<rect x="{px0:.1f}" y="{py0:.1f}" width="{pw:.1f}" height="{ph:.1f}" '
                   'fill="none" stroke="#222" stroke-width="0.8"/>')
        step_x = float(xt[1] - xt[0]) if len(xt) > 1 else 1.0
        for v in xt:
            x = float(sx(v))
            out.append(f'<line x1="{x:.1f}" x2="{x:.1f}" y1="{py0 + ph:.1f}" '
                       f'y2="{py0 + ph + 4:.1f}" stroke="#222" stroke-width="0.8"/>')
            if self.show_xticklabels:
                out.append(f'<text x="{x:.1f}" y="{py0 + ph + 15:.1f}" font-size="10" '
                           f'text-anchor="middle">{_tick_label(v, step_x)}</text>')
        step_y = float(yt[1] - yt[0]) if len(yt) > 1 else 1.0
        for v in yt:
            y = float(sy(v))
            out.append(f'<line x1="{px0 - 4:.1f}" x2="{px0:.1f}" y1="{y:.1f}" y2="{y:.1f}" '
                       'stroke="#222" stroke-width="0.8"/>')
            out.append(f'<text x="{px0 - 6:.1f}" y="{y + 3.5:.1f}" font-size="10" '
                       f'text-anchor="end">{_tick_label(v, step_y)}</text>')
        if self.title:
            out.append(f'<text x="{px0 + pw / 2:.1f}" y="{py0 - 7:.1f}" font-size="12" '
                       f'text-anchor="middle">{_esc(self.title)}</text>')
        if self.xlabel:
            out.append(f'<text x="{px0 + pw / 2:.1f}" y="{py0 + ph + 30:.1f}" font-size="11" '
                       f'text-anchor="middle">{_esc(self.xlabel)}</text>')
        if self.ylabel:
            cy = py0 + ph / 2
            out.append(f'<text x="{ox + 13:.1f}" y="{cy:.1f}" font-size="11" '
                       f'text-anchor="middle" transform="rotate(-90 {ox + 13:.1f} {cy:.1f})">'
                       f"{_esc(self.ylabel)}</text>")
        if self.inner_legend:
            labelled = [ln for ln in self.lines if ln.label]
            for k, ln in enumerate(labelled):
                y = py0 + 12 + 12 * k
                xr = px0 + pw - 8
                out.append(f'<line x1="{xr - 58:.1f}" x2="{xr - 42:.1f}" y1="{y - 3:.1f}" '
                           f'y2="{y - 3:.1f}" stroke="{ln.color}" stroke-width="{ln.lw}"/>')
                out.append(f'<text x="{xr - 38:.1f}" y="{y:.1f}" font-size="9">'
                           f"{_esc(ln.label)}</text>")
        return out


def _dash_attr(ls: str, lw: float) -> str:
    pattern = _DASHES.get(ls)
    if not pattern:
        return ""
    return ' stroke-dasharray="' + ",".join(f"{p * max(lw, 1.0):.1f}" for p in pattern) + '"'


def _polyline(line: Line, sx, sy, clip: str) -> list[str]:
    n = min(len(line.x), len(line.y))
    ok = np.isfinite(line.x[:n]) & np.isfinite(line.y[:n])
    if not ok.any():
        return []
    px, py = sx(line.x[:n]), sy(line.y[:n])
    # runs of finite points: a NaN breaks the line
    edges = np.flatnonzero(np.diff(np.concatenate([[0], ok.astype(int), [0]])))
    d = []
    for a, b in zip(edges[::2], edges[1::2], strict=True):
        pts = " L".join(f"{x:.1f},{y:.1f}" for x, y in zip(px[a:b], py[a:b], strict=True))
        d.append(f"M{pts}")
    dash = _dash_attr(line.ls, line.lw)
    return [f'<path d="{" ".join(d)}" fill="none" stroke="{line.color}" '
            f'stroke-width="{line.lw}" stroke-linejoin="round"{dash} {clip}/>']


class Figure:
    """A grid of panels: ``Figure(n_panels, ncols=4, panel=(3.2, 2.5))`` (inches per panel)."""

    def __init__(self, n_panels: int, *, ncols: int = 4,
                 panel: tuple[float, float] = (3.2, 2.5)) -> None:
        self.ncols = max(1, min(ncols, n_panels))
        self.nrows = math.ceil(n_panels / self.ncols)
        self.panel = (panel[0] * PX_PER_IN, panel[1] * PX_PER_IN)
        self.axes = [Axes() for _ in range(n_panels)]
        self.title = ""
        self.legend_entries: list[Line] = []
        self.legend_ncols = 4

    def suptitle(self, text: str) -> None:
        """The figure's title (top centre)."""
        self.title = text

    def legend(self, *, ncols: int = 4) -> int:
        """One legend under the panels with every distinct line label; returns its rows."""
        seen: dict[str, Line] = {}
        for ax in self.axes:
            for ln in ax.lines:
                if ln.label and ln.label not in seen:
                    seen[ln.label] = ln
        self.legend_entries = list(seen.values())
        self.legend_ncols = max(1, min(ncols, len(self.legend_entries) or 1))
        return math.ceil(len(self.legend_entries) / self.legend_ncols)

    def _legend_layout(self, width: float) -> tuple[int, float]:
        """Columns and column width (px) of the legend: at most :attr:`legend_ncols`, fewer
        where the longest label would run into the next column (11 px text, ~6.6 px a
        character, 36 px for the line sample and the gap)."""
        if not self.legend_entries:
            return 1, width
        chars = max(len(str(ln.label)) for ln in self.legend_entries)
        need = 36.0 + 6.6 * chars
        ncols = max(1, min(self.legend_ncols, int(width // need)))
        return ncols, min(need, width / ncols)

    def to_svg(self) -> str:
        """The SVG document."""
        pw, ph = self.panel
        head = 34.0 if self.title else 8.0
        width = pw * self.ncols
        ncols, col_w = self._legend_layout(width)
        rows = math.ceil(len(self.legend_entries) / ncols) if self.legend_entries else 0
        height = head + ph * self.nrows + (rows * 18.0 + 10.0 if rows else 0.0)
        out = [f'<svg xmlns="http://www.w3.org/2000/svg" width="{width:.0f}" '
               f'height="{height:.0f}" viewBox="0 0 {width:.0f} {height:.0f}" '
               f'font-family="{_FONT}" fill="#222">',
               f'<rect width="{width:.0f}" height="{height:.0f}" fill="white"/>']
        if self.title:
            out.append(f'<text x="{width / 2:.1f}" y="22" font-size="14" '
                       f'text-anchor="middle">{_esc(self.title)}</text>')
        for k, ax in enumerate(self.axes):
            r, c = divmod(k, self.ncols)
            out.extend(ax._svg(c * pw, head + r * ph, pw, ph))
        if rows:
            x_start = (width - col_w * ncols) / 2
            y_start = head + ph * self.nrows + 14.0
            for k, ln in enumerate(self.legend_entries):
                r, c = divmod(k, ncols)
                x, y = x_start + c * col_w, y_start + r * 18.0
                dash = _dash_attr(ln.ls, ln.lw)
                out.append(f'<line x1="{x:.1f}" x2="{x + 24:.1f}" y1="{y - 4:.1f}" '
                           f'y2="{y - 4:.1f}" stroke="{ln.color}" stroke-width="{ln.lw}"{dash}/>')
                shown = _fit(str(ln.label), col_w - 36.0)
                tip = f"<title>{_esc(ln.label)}</title>" if shown != str(ln.label) else ""
                out.append(f'<text x="{x + 30:.1f}" y="{y:.1f}" font-size="11">'
                           f"{tip}{_esc(shown)}</text>")
        out.append("</svg>")
        return "\n".join(out)


def _fit(label: str, width: float) -> str:
    """``label`` shortened in its middle (``…``) to the characters that fit in ``width`` px at
    ~6.6 px a character, keeping its start and end (a comparison's labels differ at either);
    as it is when it fits. A legend entry wider than the whole figure (one column) had run
    past its right edge."""
    room = max(int(width / 6.6 + 1e-9), 5)  # (+1e-9: a column made for n characters fits n)
    if len(label) <= room:
        return label
    head = room // 2
    tail = room - 1 - head
    return label[:head] + "…" + (label[-tail:] if tail else "")

