"""HTML reports of scenario runs (:mod:`musclealloc.app.report`) on synthetic run folders."""

from __future__ import annotations

import base64
import importlib.util
import json
import re
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from musclealloc.app.report import compare_runs, load_run, write_report
from musclealloc.exceptions import MuscleallocError

ROOT = Path(__file__).resolve().parents[1]
SCREENSHOT = ROOT / "benchmarks" / "screenshot_report.py"

N = 11
EVIL = "<b>x</b>"
MUSCLES = [
    {"name": "soleus", "group": "plantarflexor", "f0": 3549.0},
    {"name": "gastrocnemius", "group": "plantarflexor", "f0": 2500.0},
    {"name": "tibialis_anterior", "group": "dorsiflexor", "f0": 905.0},
    {"name": EVIL, "group": "", "f0": 100.0},
]
FAILED_FRAME = 4
STATS = {
    "cubic__CLARABEL": {"criterion": "cubic", "solver": "CLARABEL", "frames": N,
                        "frames_by_status": {"optimal": N}, "max_eom_residual": 3.5e-09,
                        "total_solve_s": 0.0123, "solve_ms_per_frame": 1.118,
                        "objective_total": 42.75},
    "minmax__HIGHS": {"criterion": "minmax", "solver": "HIGHS", "frames": N,
                      "frames_by_status": {"optimal": N - 1, "infeasible": 1},
                      "max_eom_residual": 7.25e-10, "total_solve_s": 0.00456,
                      "solve_ms_per_frame": 0.4145},
}


def _img_count(text: str) -> int:
    return len(re.findall(r"<img\b", text))


def make_run(run_dir: Path, *, scenario: str = "walk", allocations: bool = True,
             moments: bool = True, per_kg: bool = True, stride: bool = True) -> Path:
    """A run folder in the runner's layout with known values."""
    run_dir.mkdir(parents=True)
    pct = np.linspace(0.0, 100.0, N)
    t = np.linspace(0.0, 1.0, N)
    stride_pct = pct if stride else np.full(N, np.nan)
    if moments:
        m = {"time_s": t, "stride_pct": stride_pct, "hip_Nm": 10 * np.sin(t), "knee_Nm": 5 * t,
             "ankle_Nm": 80 * t * (1 - t), "support_Nm": 10 * np.sin(t) + 5 * t + 80 * t * (1 - t)}
        if per_kg:
            m.update({f"{j}_Nm_per_kg": m[f"{j}_Nm"] / 54.0
                      for j in ("hip", "knee", "ankle", "support")})
        m["Fy_N"] = np.full(N, 530.0)
        pd.DataFrame(m).to_csv(run_dir / "joint_moments.csv", index=False)
    summary = {
        "scenario": scenario, "kind": "gait", "status": "complete",
        "settings": {"subject": {"mass_kg": 54.0}, "note": "a & b < c",
                     "criteria": ["cubic", "minmax"]},
        "muscles": MUSCLES, "started": "2024-05-01T10:00:00",
        "finished": "2024-05-01T10:00:03", "elapsed_s": 3.0,
    }
    if allocations:
        summary["allocations"] = STATS
        names = [mm["name"] for mm in MUSCLES]
        for k, key in enumerate(STATS):
            folder = run_dir / "allocation" / key
            folder.mkdir(parents=True)
            act = np.clip(np.outer(t * (1 - t), np.arange(1, 5)) * (1 + k), 0, 1)
            status = ["optimal"] * N
            if key == "minmax__HIGHS":
                status[FAILED_FRAME] = "infeasible"
                act[FAILED_FRAME] = np.nan
            base = {"time_s": t, "stride_pct": stride_pct}
            a = pd.DataFrame({**base, **dict(zip(names, act.T, strict=True))})
            f = pd.DataFrame({**base, **{n: act[:, i] * MUSCLES[i]["f0"]
                                         for i, n in enumerate(names)}})
            a.to_csv(folder / "activations.csv", index=False)
            f.to_csv(folder / "forces.csv", index=False)
            bad = np.array(status) != "optimal"
            pd.DataFrame({**base, "status": status, "objective": np.where(bad, np.nan, 1.0),
                          "eom_residual": np.where(bad, np.nan, 1e-10), "solve_ms": 1.0,
                          "reserve_ankle": np.where(bad, np.nan, 0.0),
                          "reserve_knee": np.full(N, 0.0625 * (k + 1)),
                          "bound_violation": 0.0}).to_csv(folder / "frames.csv", index=False)
    (run_dir / "summary.json").write_text(json.dumps(summary), encoding="utf-8")
    return run_dir


def assert_self_contained(text: str) -> None:
    assert not re.search(r"""(src|href)\s*=\s*["']?\s*(https?:)?//""", text, re.I)
    assert "http://" not in text and "https://" not in text
    assert not re.search(r"<script\b", text, re.I)
    assert not re.search(r"<link\b", text, re.I)
    assert not re.search(r"@import|url\(", text, re.I)
    for src in re.findall(r"""<img[^>]*\bsrc="([^"]*)\"""", text):
        assert src.startswith("data:image/svg+xml;base64,")
        svg = base64.b64decode(src.split(",", 1)[1]).decode("utf-8")
        assert svg.startswith("<svg ") and svg.rstrip().endswith("</svg>")
        assert not re.search(r"<script\b|<foreignObject\b|href\s*=", svg, re.I)


def test_write_report_full_run(tmp_path):
    run = make_run(tmp_path / "walk")
    out = write_report(run)
    assert out == run / "report.html" and out.is_file()
    text = out.read_text(encoding="utf-8")
    assert_self_contained(text)
    # moments, muscle forces, group forces, activations
    assert _img_count(text) == 4
    assert "N·m/kg" in text
    # criteria x solvers table holds the summary's numbers
    for value in ("0.0123", "1.118", "42.75", "3.5e-09", "0.00456", "0.4145", "7.25e-10",
                  "optimal: 10, infeasible: 1", "optimal: 11", "CLARABEL", "HIGHS"):
        assert value in text, value
    # objective of minmax (not in the summary) comes from frames.csv; max |reserve| per joint
    table = re.search(r'<table class="solvers">(.*?)</table>', text, re.S).group(1)
    minmax = [re.findall(r"<td>(.*?)</td>", r) for r in re.findall(r"<tr>(.*?)</tr>", table)
              if "<td>minmax</td>" in r][0]
    assert minmax[6] == "10" and minmax[8] == "0.125 (knee)"
    assert "0.0625 (knee)" in table
    # the failed frame, with its status
    failed = re.search(r'<table class="failed">(.*?)</table>', text, re.S)
    assert failed is not None
    rows = re.findall(r"<tr>(.*?)</tr>", failed.group(1), re.S)
    assert len(rows) == 2  # header + one failed frame
    cells = re.findall(r"<td>(.*?)</td>", rows[1])
    assert cells[:3] == ["minmax", "HIGHS", str(FAILED_FRAME)] and "infeasible" in cells
    assert "40" in cells  # % stride of the failed frame
    # escaping of strings from the files
    assert EVIL not in text
    assert "&lt;b&gt;x&lt;/b&gt;" in text
    assert "a &amp; b &lt; c" in text
    assert "&quot;mass_kg&quot;: 54.0" in text


def test_write_report_custom_out_and_title(tmp_path):
    run = make_run(tmp_path / "walk")
    out = write_report(run, out=tmp_path / "sub" / "r.html", title="T <1>")
    text = out.read_text(encoding="utf-8")
    assert "<title>T &lt;1&gt;</title>" in text
    assert not (run / "report.html").exists()
    assert not list(out.parent.glob("*.tmp"))


def test_missing_allocations_and_moments(tmp_path):
    run = make_run(tmp_path / "model_only", allocations=False, moments=False)
    text = write_report(run).read_text(encoding="utf-8")
    assert_self_contained(text)
    assert _img_count(text) == 0
    assert "No allocations in this run." in text
    assert "No joint moments" in text
    assert "Scenario settings" in text


def test_time_axis_and_plain_moments(tmp_path):
    run = make_run(tmp_path / "walk", per_kg=False, stride=False)
    text = write_report(run).read_text(encoding="utf-8")
    assert _img_count(text) == 4
    assert "in N·m (hip" in text


def test_missing_pieces_inside_allocation(tmp_path):
    run = make_run(tmp_path / "walk")
    (run / "allocation" / "minmax__HIGHS" / "frames.csv").unlink()
    (run / "allocation" / "cubic__CLARABEL" / "forces.csv").unlink()
    extra = run / "allocation" / "linear__OSQP"
    extra.mkdir()
    text = write_report(run).read_text(encoding="utf-8")
    assert "frames.csv is missing" in text
    assert "forces.csv is missing" in text
    assert "linear__OSQP/ is on disk but not in summary.json" in text
    # the summary still says one frame of minmax failed, though frames.csv is gone
    assert "non-optimal frames infeasible: 1" in text


def test_no_summary_is_a_note(tmp_path):
    run = make_run(tmp_path / "walk")
    (run / "summary.json").unlink()
    data = load_run(run)
    assert data.name == "walk" and len(data.allocations) == 2
    text = write_report(run).read_text(encoding="utf-8")
    assert "summary.json is missing" in text
    assert "&lt;b&gt;x&lt;/b&gt;" in text and EVIL not in text


def test_errors_name_the_file(tmp_path):
    with pytest.raises(MuscleallocError, match="nowhere"):
        write_report(tmp_path / "nowhere")
    run = make_run(tmp_path / "walk")
    (run / "summary.json").write_text("{not json", encoding="utf-8")
    with pytest.raises(MuscleallocError, match="summary.json"):
        write_report(run)
    with pytest.raises(MuscleallocError):
        compare_runs([], out=tmp_path / "c.html")


def test_compare_runs(tmp_path):
    a = make_run(tmp_path / "a", scenario="slow")
    b = make_run(tmp_path / "b", scenario="fast")
    c = make_run(tmp_path / "c", scenario="fast", allocations=False)
    out = compare_runs([a, b, c], out=tmp_path / "cmp" / "compare.html")
    text = out.read_text(encoding="utf-8")
    assert_self_contained(text)
    assert _img_count(text) == 2  # moments of every run; group forces per run x criterion
    table = re.search(r'<table class="solvers">(.*?)</table>', text, re.S).group(1)
    rows = re.findall(r"<tr>(.*?)</tr>", table, re.S)[1:]
    assert len(rows) == 4  # 2 runs with allocations x 2 criterion/solver
    labels = [re.findall(r"<td>(.*?)</td>", r)[0] for r in rows]
    assert labels == ["slow", "slow", "fast [b]", "fast [b]"]
    assert "fast [c]" in text  # the run without allocations is still listed
    assert "0.0123" in text and "infeasible" in text
    assert EVIL not in text


def test_compare_runs_labels_runs_by_the_settings_that_differ(tmp_path):
    """Two runs of the same scenario with different cut-offs are labelled by that setting, not
    by a prime or their folders; a third identical run falls back to its folder."""
    runs = []
    for folder, cutoff in (("x", 6.0), ("y", 4.0)):
        run = make_run(tmp_path / folder, scenario="walk")
        s = json.loads((run / "summary.json").read_text())
        s["settings"] = {**s["settings"], "analysis": {"cutoff_hz": cutoff, "frames": "stride"}}
        (run / "summary.json").write_text(json.dumps(s))
        runs.append(run)
    text = compare_runs(runs, out=tmp_path / "c.html").read_text(encoding="utf-8")
    assert "walk [analysis.cutoff_hz=6.0]" in text and "walk [analysis.cutoff_hz=4.0]" in text
    assert "walk'" not in text


def test_compare_runs_without_anything(tmp_path):
    a = make_run(tmp_path / "a", allocations=False, moments=False)
    text = compare_runs([a], out=tmp_path / "c.html").read_text(encoding="utf-8")
    assert _img_count(text) == 0
    assert "No allocations in any run." in text


def _chromium() -> str | None:
    if Path("/usr/bin/chromium").is_file():
        return "/usr/bin/chromium"
    return shutil.which("chromium") or shutil.which("chromium-browser")


def test_screenshot_helpers_import():
    spec = importlib.util.spec_from_file_location("screenshot_report", SCREENSHOT)
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module  # dataclasses look their module up while being defined
    try:
        spec.loader.exec_module(module)
    finally:
        sys.modules.pop(spec.name, None)
    assert "--headless" in module.CHROMIUM_FLAGS


@pytest.mark.slow
@pytest.mark.skipif(_chromium() is None, reason="needs Chromium (apt-get install -y chromium)")
def test_screenshot_is_not_blank(tmp_path):
    report = write_report(make_run(tmp_path / "walk"))
    png = tmp_path / "shot.png"
    proc = subprocess.run([sys.executable, str(SCREENSHOT), str(report), "--out", str(png)],
                          capture_output=True, text=True, timeout=300, check=False)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert png.is_file() and png.stat().st_size > 10_000
    assert "rendered" in proc.stdout


def test_mtu_sweep_curves(tmp_path):
    run = tmp_path / "sweep"
    run.mkdir()
    lm = np.linspace(0.5, 1.5, 21)
    pd.DataFrame({"norm_length": lm, "active_force": np.exp(-((lm - 1) / 0.45) ** 2),
                  "passive_force": np.clip(lm - 1, 0, None) ** 2, "label": "x"}).to_csv(
        run / "curves.csv", index=False)
    (run / "summary.json").write_text(json.dumps({"scenario": "fl", "kind": "mtu",
                                                  "status": "complete", "settings": {}}))
    text = write_report(run).read_text(encoding="utf-8")
    assert "Musculotendon curves" in text
    assert _img_count(text) == 1
    assert "No allocations in this run." in text


# --------------------------------------------------------------------------------------------
# readable figures: distinct colours, the stride on 0-100 % with toe-off, the whole trial
# --------------------------------------------------------------------------------------------
def _lab(hex_colour: str) -> np.ndarray:
    """sRGB (D65) -> CIE L*a*b*, the textbook formulas (IEC 61966-2-1, CIE 15)."""
    rgb = np.array([int(hex_colour[i:i + 2], 16) / 255.0 for i in (1, 3, 5)])
    lin = np.where(rgb <= 0.04045, rgb / 12.92, ((rgb + 0.055) / 1.055) ** 2.4)
    m = np.array([[0.4124, 0.3576, 0.1805], [0.2126, 0.7152, 0.0722],
                  [0.0193, 0.1192, 0.9505]])
    xyz = m @ lin / np.array([0.95047, 1.0, 1.08883])
    f = np.where(xyz > (6 / 29) ** 3, np.cbrt(xyz), xyz / (3 * (6 / 29) ** 2) + 4 / 29)
    return np.array([116 * f[1] - 16, 500 * (f[0] - f[1]), 200 * (f[1] - f[2])])


def _min_delta_e(colours) -> float:
    labs = [_lab(c) for c in colours]
    return min(float(np.linalg.norm(a - b)) for i, a in enumerate(labs) for b in labs[i + 1:])


def test_palette_is_distinct_for_20_lines():
    """CIE76 ΔE*ab >= 30 between any two of the first 12 colours (12 muscles), >= 15 among all
    20 (a just-noticeable difference is ~2.3); matplotlib's 10-colour cycle would repeat."""
    from musclealloc.app.report import PALETTE

    assert len(PALETTE) == 20 == len(set(PALETTE))
    assert _min_delta_e(PALETTE[:12]) >= 30.0
    assert _min_delta_e(PALETTE) >= 15.0


def _gait_run(run_dir: Path, n_muscles: int = 12, toe_off: float = 61.0) -> Path:
    """A gait run whose trial extends beyond its stride (-40 ... 113 % as Winter's), with
    ``n_muscles`` muscles allocated over the stride."""
    run_dir.mkdir(parents=True)
    t = np.linspace(0.0, 1.5, 106)
    pct = (t - 0.386) / 0.987 * 100.0
    m = {"time_s": t, "stride_pct": pct}
    for j, joint in enumerate(("hip", "knee", "ankle")):
        m[f"{joint}_Nm"] = np.sin(t * (j + 1))
    m["support_Nm"] = m["hip_Nm"] + m["knee_Nm"] + m["ankle_Nm"]
    pd.DataFrame(m).to_csv(run_dir / "joint_moments.csv", index=False)
    names = [f"m{k:02d}" for k in range(n_muscles)]
    inside = (pct >= 0) & (pct <= 100)
    base = {"time_s": t[inside], "stride_pct": pct[inside]}
    folder = run_dir / "allocation" / "cubic__CLARABEL"
    folder.mkdir(parents=True)
    act = {n: np.linspace(0, 1, inside.sum()) ** (k + 1) for k, n in enumerate(names)}
    pd.DataFrame({**base, **act}).to_csv(folder / "activations.csv", index=False)
    pd.DataFrame({**base, **{n: 100 * v for n, v in act.items()}}).to_csv(
        folder / "forces.csv", index=False)
    summary = {"scenario": "g", "kind": "gait", "status": "complete",
               "muscles": [{"name": n, "group": "plantarflexor", "f0": 100.0} for n in names],
               "allocations": {"cubic__CLARABEL": {"criterion": "cubic", "solver": "CLARABEL"}},
               "gait": {"toe_off_pct": toe_off}}
    (run_dir / "summary.json").write_text(json.dumps(summary))
    return run_dir


def test_figures_distinct_colours_stride_axis_and_toe_off(tmp_path, monkeypatch):
    """Capturing the figures the report draws: the 12 activation lines have 12 different
    colours; every stride panel spans 0-100 % with a vertical line at the summary's toe-off
    (61 %) and draws only the stride's rows; the whole trial has its own time panel."""
    import musclealloc.app.report as report

    figures = {}
    real = report._embed

    def capture(fig, alt, caption):
        figures[alt] = fig
        return real(fig, alt, caption)

    monkeypatch.setattr(report, "_embed", capture)
    text = write_report(_gait_run(tmp_path / "g")).read_text()
    assert set(figures) == {"joint moments", "muscle forces", "group forces", "activations"}
    (act_ax,) = figures["activations"].axes
    colours = [ln.color for ln in act_ax.lines]
    assert len(colours) == 12 == len(set(colours))
    for alt, fig in figures.items():
        stride = [ax for ax in fig.axes if ax.xlabel in ("% stride", "")]
        assert stride, alt
        for ax in stride:
            assert ax.xlim == (0.0, 100.0), alt
            assert [v[0] for v in ax.vlines] == [61.0], alt
            for ln in ax.lines:
                assert ln.x.min() >= 0.0 and ln.x.max() <= 100.0, alt
    whole = [ax for ax in figures["joint moments"].axes if ax.xlabel == "time (s)"]
    assert len(whole) == 1 and whole[0].title.startswith("whole trial")
    x = np.concatenate([ln.x for ln in whole[0].lines])
    assert x.min() == 0.0 and x.max() == 1.5
    # and in the SVG itself: 12 distinct stroke colours among the activation paths
    svgs = [base64.b64decode(m).decode() for m in re.findall(r"svg\+xml;base64,([^\"]+)", text)]
    act_svg = [v for v in svgs if "Activations by criterion" in v][0]
    strokes = set(re.findall(r'<path d="[^"]*" fill="none" stroke="(#[0-9A-Fa-f]{6})"', act_svg))
    assert len(strokes) == 12


def test_whole_trial_panel_marks_the_filter_edge_frames(tmp_path, monkeypatch):
    """joint_moments.csv's ``filter_edge`` rows (here the first 12 and last 12 of 106) become two
    shaded bands of the whole-trial panel spanning exactly those rows' times, besides the
    stride's band; the notices reach the Run health section."""
    import musclealloc.app.report as report

    run = _gait_run(tmp_path / "g")
    jm = pd.read_csv(run / "joint_moments.csv")
    edge = np.zeros(len(jm), int)
    edge[:12] = edge[-12:] = 1
    jm["filter_edge"] = edge
    jm.to_csv(run / "joint_moments.csv", index=False)
    summary = json.loads((run / "summary.json").read_text())
    summary["notices"] = [{"kind": "filter_edge", "message": "frames 0-11, 94-105 are edges"}]
    (run / "summary.json").write_text(json.dumps(summary))
    figures = {}
    real = report._embed

    def capture(fig, alt, caption):
        figures[alt] = fig
        return real(fig, alt, caption)

    monkeypatch.setattr(report, "_embed", capture)
    text = write_report(run).read_text()
    (whole,) = [ax for ax in figures["joint moments"].axes if ax.xlabel == "time (s)"]
    t = jm.time_s.to_numpy()
    bands = sorted((a, b) for a, b, colour in whole.spans if colour == report._EDGE_SHADE)
    assert bands == [(t[0], t[11]), (t[94], t[105])]
    assert len(whole.spans) == 3
    assert "filter_edge: frames 0-11, 94-105 are edges" in text


# --------------------------------------------------------------------------------------------
# the sections come from the kind's result class; a kind naming none gets the generic ones
# --------------------------------------------------------------------------------------------
def _anchors(text: str) -> list[str]:
    return re.findall(r'<section id="([^"]+)">', text)


def test_a_kind_without_report_sections_gets_the_generic_ones(tmp_path):
    """A run of a kind no result class declares sections for (here one not even registered)
    gets the run table, its own summary entries, its CSV tables (rows and columns as written
    by make_run: 11 frames; joint_moments.csv has time, % stride, 4 joint moments in N·m and
    per kg and Fy_N = 11 columns), the allocation panels (its muscles are in groups, so the
    group forces too) and the settings; no joint-moment figure although the file is there."""
    run = make_run(tmp_path / "belt")
    summary = json.loads((run / "summary.json").read_text())
    summary.update(kind="belt_walk", belt_walk={"speeds": [1.0, 2.0]},
                   peak_vertical_grf_bw=1.2)
    (run / "summary.json").write_text(json.dumps(summary))
    text = write_report(run).read_text(encoding="utf-8")
    assert_self_contained(text)
    assert "<title>walk (belt_walk)</title>" in text
    assert _anchors(text) == ["run", "study", "tables", "forces", "groups", "activations",
                              "solvers", "frames", "settings"]
    assert _img_count(text) == 3  # forces, groups, activations
    study = re.search(r'<table class="study">(.*?)</table>', text, re.S).group(1)
    rows = [re.findall(r"<td>(.*?)</td>", r) for r in re.findall(r"<tr>(.*?)</tr>", study)][1:]
    assert rows == [["belt_walk.speeds", "[1.0, 2.0]"], ["peak_vertical_grf_bw", "1.2"]]
    tables = re.search(r'<table class="tables">(.*?)</table>', text, re.S).group(1)
    rows = {r[0]: r[1:3] for r in (re.findall(r"<td>(.*?)</td>", r)
                                   for r in re.findall(r"<tr>(.*?)</tr>", tables)) if r}
    assert rows["joint_moments.csv"] == ["11", "11"]
    for key in STATS:  # time, % stride and the 4 muscles; frames.csv: 9 columns
        assert rows[f"allocation/{key}/activations.csv"] == ["11", "6"]
        assert rows[f"allocation/{key}/frames.csv"] == ["11", "9"]
    assert len(rows) == 7


def test_a_kind_without_allocations_gets_no_allocation_panels(tmp_path):
    run = make_run(tmp_path / "belt", allocations=False, moments=False)
    summary = json.loads((run / "summary.json").read_text())
    summary["kind"] = "belt_walk"
    (run / "summary.json").write_text(json.dumps(summary))
    text = write_report(run).read_text(encoding="utf-8")
    assert _anchors(text) == ["run", "tables", "settings"]
    assert "No CSV tables in this run." in text


def test_the_shipped_kinds_name_their_sections():
    """Every shipped kind's result class names its report's sections, all of them known."""
    from musclealloc.app.report import SECTIONS, report_sections
    from musclealloc.studies.base import result_class, study_kinds

    for kind in study_kinds():
        declared = result_class(kind).__dict__.get("report_sections")
        assert declared and report_sections(kind) == declared, kind
        assert set(declared) <= set(SECTIONS), kind


def test_an_unknown_section_name_is_an_error_naming_the_class(tmp_path, monkeypatch):
    import musclealloc.studies.base as base
    from musclealloc.studies.base import StudyResult

    class BeltResult(StudyResult):
        report_sections = ("settings", "speed_plot")

    monkeypatch.setattr(base, "result_class", lambda kind: BeltResult)
    with pytest.raises(MuscleallocError, match=r"BeltResult.report_sections: unknown report "
                                               r"section\(s\) 'speed_plot'"):
        write_report(make_run(tmp_path / "walk"))


def test_report_and_health_name_no_kind_of_study():
    """No string constant of app/report.py or app/health.py is the name of a kind: what they
    show and check comes from the result classes and the summaries."""
    import ast

    from musclealloc.studies.base import study_kinds

    kinds = set(study_kinds())
    for name in ("report.py", "health.py"):
        tree = ast.parse((ROOT / "src" / "musclealloc" / "app" / name).read_text())
        named = [n.value for n in ast.walk(tree)
                 if isinstance(n, ast.Constant) and isinstance(n.value, str) and n.value in kinds]
        assert not named, (name, named)


def test_no_reserves_is_a_dash_not_zero(tmp_path):
    """Winter's default run has no reserves (summary ``reserve_weight`` null) and its frames.csv
    reserve column is zeros: the criteria × solvers table says "—" (it had said
    "0 (ankle_r_Nm)", as if a reserve had been there, unused); with reserves on it gives the
    largest |reserve| of frames.csv and its joint. The objective column says it is a sum over
    the solved frames."""
    from musclealloc.app.cli import main

    winter = Path(__file__).resolve().parents[1] / "scenarios" / "winter_gait.toml"

    def rows(*sets: str) -> tuple[list[str], list[list[str]], Path]:
        out = tmp_path / str(len(sets))
        args = ["run", str(winter), "--out", str(out), "--quiet"]
        for s in sets:
            args += ["--set", s]
        assert main(args) in (0, 3)
        run = out / "winter_gait"
        table = re.search(r'<table class="solvers">(.*?)</table>',
                          (run / "report.html").read_text("utf-8"), re.S).group(1)
        head = re.findall(r"<th>(.*?)</th>", table)
        body = [re.findall(r"<td>(.*?)</td>", r) for r in re.findall(r"<tr>(.*?)</tr>", table)]
        return head, [b for b in body if b], run

    head, body, _ = rows()
    k = head.index("max |reserve|")
    assert "objective (Σ solved frames)" in head
    assert [b[k] for b in body] == ["—", "—"]
    head, body, run = rows("allocation.reserves=true")
    frames = pd.read_csv(run / "allocation" / "cubic__NATIVE" / "frames.csv")
    cols = [c for c in frames.columns if c.startswith("reserve_")]
    peak = max(np.abs(frames[c]).max() for c in cols)
    assert body[0][k].split(" (")[0] == f"{peak:.4g}"


def _captured(monkeypatch) -> dict:
    """The figures the report draws, by alt text (their captions under ``"<alt> caption"``)."""
    import musclealloc.app.report as report

    figures: dict = {}
    real = report._embed

    def capture(fig, alt, caption):
        figures[alt], figures[f"{alt} caption"] = fig, caption
        return real(fig, alt, caption)

    monkeypatch.setattr(report, "_embed", capture)
    return figures


def test_axis_labels_say_the_unit_of_their_own_panel(tmp_path, monkeypatch):
    """An osim run's generalized forces: pelvis_tx_force sits beside pelvis_tilt_moment in the
    first row; its panel says "force (N)" (it had been left unlabelled under the row's
    "moment (N·m)"), a moment panel beside another moment stays unlabelled. The gait report's
    whole-trial panel states its unit."""
    from test_report_compare import osim_run

    figures = _captured(monkeypatch)
    write_report(osim_run(tmp_path / "o"))
    fig = figures["inverse dynamics"]
    labels = {ax.title: ax.ylabel for ax in fig.axes}
    assert labels["pelvis_tilt_moment"] == "moment (N·m)"
    assert labels["pelvis_tx_force"] == "force (N)"
    row = [ax for k, ax in enumerate(fig.axes) if k // fig.ncols == 1]
    assert any(ax.ylabel == "" for ax in row[1:]), [ax.title for ax in row]
    write_report(_gait_run(tmp_path / "g"))
    (whole,) = [ax for ax in figures["joint moments"].axes if ax.xlabel == "time (s)"]
    assert whole.ylabel == "moment (N·m)"


def test_captions_mention_the_toe_off_line_only_when_it_is_drawn(tmp_path, monkeypatch):
    """With the summary's toe-off at 61 % every stride figure's caption says "dotted: toe-off";
    without one (a treadmill trial with no force plate: toe_off_pct null) no line is drawn and
    no caption mentions it."""
    figures = _captured(monkeypatch)
    write_report(_gait_run(tmp_path / "with"))
    for alt in ("joint moments", "muscle forces", "activations"):
        assert "dotted: toe-off" in figures[f"{alt} caption"], alt
    figures.clear()
    write_report(_gait_run(tmp_path / "without", toe_off=float("nan")))
    for alt in ("joint moments", "muscle forces", "activations"):
        assert "toe-off" not in figures[f"{alt} caption"], alt
        assert all(not ax.vlines for ax in figures[alt].axes), alt


def test_comparison_lists_the_frames_not_solved_in_its_own_section(tmp_path):
    """The comparison's navigation bar leads to its "Frames not solved optimally" section,
    which names the infeasible frame of each run."""
    a = make_run(tmp_path / "a", scenario="slow")
    b = make_run(tmp_path / "b", scenario="fast")
    text = compare_runs([a, b], out=tmp_path / "c.html").read_text(encoding="utf-8")
    assert '<a href="#frames">Frames not solved optimally</a>' in text
    section = re.search(r'<section id="frames">(.*?)</section>', text, re.S).group(1)
    assert "infeasible" in section and "slow" in section and "fast" in section


def test_a_users_html_file_is_not_replaced(tmp_path):
    """``report --out mine.html`` where mine.html is the user's own page: refused, the file
    left as it was (it had been replaced without a word); a report this module wrote there is
    replaced by the next one."""
    from musclealloc.app.cli import main

    run = make_run(tmp_path / "a")
    mine = tmp_path / "mine.html"
    mine.write_text("<html><body>my notes</body></html>\n", encoding="utf-8")
    with pytest.raises(MuscleallocError, match=r"mine\.html: an HTML file that is not a "
                                               r"musclealloc report is not replaced"):
        write_report(run, out=mine)
    assert main(["report", str(run), "--out", str(mine)]) == 2
    assert mine.read_text(encoding="utf-8") == "<html><body>my notes</body></html>\n"
    ours = tmp_path / "ours.html"
    write_report(run, out=ours)
    first = ours.stat().st_mtime_ns
    write_report(run, out=ours, title="again")
    assert "again" in ours.read_text(encoding="utf-8") and ours.stat().st_mtime_ns >= first
