"""The SVG line charts of the reports (:mod:`musclealloc.app.svgplot`), on hand-worked cases."""

from __future__ import annotations

import re
import xml.etree.ElementTree as ET

import numpy as np
import pytest

from musclealloc.app.svgplot import Figure, nice_ticks


@pytest.mark.parametrize(("lo", "hi", "nbins", "ticks"), [
    (0.0, 100.0, 4, [0, 25, 50, 75, 100]),      # raw step 25 -> 2.5 x 10
    (-0.27, 5.67, 4, [-2, 0, 2, 4, 6]),         # raw 1.485 -> 2
    (0.0, 1.0, 5, [0, 0.2, 0.4, 0.6, 0.8, 1.0]),  # raw 0.2 -> 2 x 0.1
    (-1.2, 1.6, 4, [-2, -1, 0, 1, 2]),          # raw 0.7 -> 1 (0.5 < 0.7)
])
def test_nice_ticks_hand_worked(lo, hi, nbins, ticks):
    """Step = the smallest of 1, 2, 2.5, 5, 10 × 10^k not below (hi - lo) / nbins; the ticks
    run from the multiple of the step at or below lo to the one at or above hi."""
    np.testing.assert_allclose(nice_ticks(lo, hi, nbins), ticks, atol=1e-12)


def test_svg_is_well_formed_and_nan_breaks_a_line():
    """One panel, one line with a NaN in the middle: a path of two sub-paths (two M commands) of
    2 and 3 points, a legend entry, and XML that parses (so the browser can draw it)."""
    fig = Figure(1, ncols=1)
    (ax,) = fig.axes
    ax.plot([0, 1, 2, 3, 4, 5], [0, 1, np.nan, 3, 4, 5], color="#0067A5", label="a <b>")
    ax.axvline(2.5)
    ax.title, ax.xlabel, ax.ylabel = "t & t", "x", "y"
    assert fig.legend() == 1
    svg = fig.to_svg()
    root = ET.fromstring(svg)
    assert root.tag.endswith("svg")
    (d,) = re.findall(r'<path d="([^"]*)" fill="none" stroke="#0067A5"', svg)
    parts = d.split("M")[1:]
    assert [len(p.split("L")) for p in parts] == [2, 3]
    assert "a &lt;b&gt;" in svg and "t &amp; t" in svg
    # the vertical line sits at x = 2.5 of the 0..5 range: half-way across the plot area
    (line,) = [e for e in root.iter() if e.tag.endswith("line") and e.get("stroke") == "#595959"]
    rect = [e for e in root.iter() if e.tag.endswith("rect") and e.get("stroke") == "#222"][0]
    x0, w = float(rect.get("x")), float(rect.get("width"))
    assert float(line.get("x1")) == pytest.approx(x0 + w / 2, abs=0.06)


def test_long_legend_labels_take_fewer_columns_not_each_others_space():
    """Four labels of 40 characters under two 3.2-inch panels (PX_PER_IN px each): a column
    needs 36 + 6.6 × 40 = 300 px, so the legend takes floor(width / 300) columns, not the 4
    asked for (each 1/4 of the width: the texts had run into each other); every entry's text
    starts at least 300 px after the one to its left in the same row, and the SVG is tall
    enough for the extra rows."""
    from musclealloc.app.svgplot import PX_PER_IN

    fig = Figure(2, ncols=2)
    labels = [f"walk [analysis.cutoff_hz={k}.0] cubic/CLAR" for k in range(4)]
    assert {len(s) for s in labels} == {40}
    for k, lab in enumerate(labels):
        fig.axes[k % 2].plot([0, 1], [k, k + 1], color="#0067A5", label=lab)
    fig.legend(ncols=4)
    svg = fig.to_svg()
    width = 2 * 3.2 * PX_PER_IN
    ncols = int(width // 300.0)
    assert 1 <= ncols < 4
    root = ET.fromstring(svg)
    texts = [(float(e.get("x")), float(e.get("y"))) for e in root.iter()
             if e.tag.endswith("text") and e.text in labels]
    assert len(texts) == 4
    rows: dict[float, list[float]] = {}
    for x, y in texts:
        rows.setdefault(y, []).append(x)
    assert len(rows) == -(-4 // ncols)
    for xs in rows.values():
        xs.sort()
        assert all(b - a >= 300.0 - 1e-9 for a, b in zip(xs, xs[1:], strict=False))
    assert float(root.get("height")) >= max(y for _, y in texts)


def test_a_legend_label_wider_than_the_figure_is_shortened_in_its_middle():
    """One label of 200 characters under one 3.2-inch panel (PX_PER_IN px): one column, and
    the text is cut in its middle to what fits (36 px for the line sample, ~6.6 px a character:
    floor((w − 36) / 6.6) characters with the ``…``), keeping its start and end; the full label
    is the entry's tooltip (``<title>``). It had run 1300 px past the figure's right edge.
    A label that fits is left whole, without a tooltip."""
    from musclealloc.app.svgplot import PX_PER_IN

    fig = Figure(1, ncols=1)
    long = "run-A " + "x" * 188 + " cubic"
    assert len(long) == 200
    fig.axes[0].plot([0, 1], [0, 1], color="#0067A5", label=long)
    fig.axes[0].plot([0, 1], [1, 0], color="#BE0032", label="short")
    fig.legend(ncols=1)
    root = ET.fromstring(fig.to_svg())
    width = 3.2 * PX_PER_IN
    assert float(root.get("width")) == pytest.approx(width, abs=0.5)
    texts = [e for e in root.iter() if e.tag.endswith("text")]
    cut = [e for e in texts if any(c.tag.endswith("title") for c in e)]
    assert len(cut) == 1
    title = next(c for c in cut[0] if c.tag.endswith("title"))
    assert title.text == long
    shown = title.tail
    room = int((width - 36.0) / 6.6 + 1e-9)
    assert len(shown) == room and "…" in shown
    assert shown.startswith("run-A ") and shown.endswith(" cubic")
    # the text ends inside the figure (x of the text + its estimated width)
    assert float(cut[0].get("x")) + 6.6 * len(shown) <= width + 1e-9
    assert [e.text for e in texts if e.text == "short"] == ["short"]
