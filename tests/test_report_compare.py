"""``compare_runs`` (:mod:`musclealloc.app.report`) finds every kind's joint moments: a gait
run's ``joint_moments.csv``, a lab_gait run's legs (``summary.json`` ``lab_gait.legs.<side>.file``)
and an osim run's generalized forces (``inverse_dynamics.csv``) mapped to the hip, knee and ankle
in the package's sign convention; what it cannot place is named, per run. Synthetic run folders
(a few frames each), no study is run."""

from __future__ import annotations

import base64
import json
import re
from pathlib import Path

import numpy as np
import pandas as pd

from musclealloc.app.report import _run_moments, compare_runs, load_run, write_report

N = 21
MASS = 70.0
JOINTS = ("hip", "knee", "ankle")
#: gait10dof18musc's ranges (rad): knee flexion negative
KNEE_EXTENSION_POSITIVE = (-2.0943951, 0.17453293)
#: Rajagopal's: knee flexion positive
KNEE_FLEXION_POSITIVE = (0.0, 2.0943951)


def _moments(t: np.ndarray, pct: np.ndarray, scale: float = 1.0) -> dict[str, np.ndarray]:
    m = {"time_s": t, "stride_pct": pct, "hip_Nm": scale * np.sin(6 * t),
         "knee_Nm": scale * 0.5 * np.cos(6 * t), "ankle_Nm": scale * 100 * t * (1 - t)}
    m["support_Nm"] = m["hip_Nm"] + m["knee_Nm"] + m["ankle_Nm"]
    m.update({f"{j}_Nm_per_kg": m[f"{j}_Nm"] / MASS for j in (*JOINTS, "support")})
    return m


def _summary(folder: Path, scenario: str, kind: str, **extra) -> None:
    summary = {"scenario": scenario, "kind": kind, "status": "complete",
               "settings": extra.pop("settings", {}), **extra}
    (folder / "summary.json").write_text(json.dumps(summary), encoding="utf-8")


def gait_run(folder: Path, scenario: str = "walk") -> Path:
    folder.mkdir(parents=True)
    t = np.linspace(0.0, 1.0, N)
    pd.DataFrame(_moments(t, 100 * t)).to_csv(folder / "joint_moments.csv", index=False)
    _summary(folder, scenario, "gait")
    return folder


def lab_gait_run(folder: Path, scenario: str = "lab", strides: int = 1) -> Path:
    """Two legs as the lab_gait study writes them: frames outside the analysed strides have
    no stride_pct (stride -1, status "outside")."""
    folder.mkdir(parents=True)
    legs = {}
    for k, side in enumerate(("right", "left")):
        t = np.linspace(0.0, 1.5, 3 * N)
        pct = np.full(t.size, np.nan)
        stride = np.full(t.size, -1)
        for s in range(strides):
            sel = slice(5 + s * N, 5 + (s + 1) * N)
            pct[sel] = np.linspace(1.0, 99.0, N)
            stride[sel] = s
        m = _moments(t, pct, scale=1.0 + k)
        m.update(stride=stride, status=np.where(stride >= 0, "stride", "outside"))
        pd.DataFrame(m).to_csv(folder / f"joint_moments_{side}.csv", index=False)
        legs[side] = {"file": f"joint_moments_{side}.csv", "strides": []}
    _summary(folder, scenario, "lab_gait", lab_gait={"legs": legs})
    return folder


def _osim_model(path: Path, knee_range: tuple[float, float]) -> Path:
    coords = "".join(
        f'<Coordinate name="{name}_{s}"><range>{lo} {hi}</range></Coordinate>'
        for s in ("r", "l")
        for name, (lo, hi) in (("hip_flexion", (-2.09, 2.09)), ("knee_angle", knee_range),
                               ("ankle_angle", (-1.57, 1.57))))
    path.write_text(f'<OpenSimDocument><Model name="m"><CoordinateSet><objects>{coords}'
                    "</objects></CoordinateSet></Model></OpenSimDocument>", encoding="utf-8")
    return path


def osim_run(folder: Path, scenario: str = "sim", *, knee_range=KNEE_EXTENSION_POSITIVE,
             columns=None, reserves: bool = False) -> Path:
    """An osim run: inverse_dynamics.csv (OpenSim's names), the model named in the settings,
    optionally one allocation whose forces.csv holds the muscles then the force set's
    actuators (a residual FX and two coordinate reserves); no reserve column in frames.csv."""
    folder.mkdir(parents=True)
    t = np.linspace(0.0, 2.0, N)
    columns = columns or ["pelvis_tilt_moment", "pelvis_tx_force", "hip_flexion_r_moment",
                          "hip_flexion_l_moment", "knee_angle_r_moment", "knee_angle_l_moment",
                          "ankle_angle_r_moment", "ankle_angle_l_moment"]
    table = {"time_s": t, **{c: (k + 1) * np.sin(t + k) for k, c in enumerate(columns)}}
    pd.DataFrame(table).to_csv(folder / "inverse_dynamics.csv", index=False)
    settings = {"scenario": {"name": scenario}, "osim": {"ik": "walk_IK.mot"}}
    if knee_range is not None:
        model = _osim_model(folder.parent / f"{scenario}.osim", knee_range)
        settings["osim"]["model"] = str(model)
    extra = {}
    if reserves:
        key = "quadratic__NATIVE"
        sub = folder / "allocation" / key
        sub.mkdir(parents=True)
        forces = pd.DataFrame({"time_s": t, "soleus_r": 500 + 0 * t, "FX": -118.0 + 0 * t,
                               "hip_flexion_r_reserve": 2.5 * np.sin(t),
                               "lumbar_extension_reserve": 35.25 + 0 * t})
        forces.to_csv(sub / "forces.csv", index=False)
        (forces.drop(columns="time_s") / 1000).assign(time_s=t).to_csv(
            sub / "activations.csv", index=False)
        pd.DataFrame({"time_s": t, "status": "optimal", "objective": 1.0,
                      "eom_residual": 1e-4}).to_csv(sub / "frames.csv", index=False)
        extra = {"muscles": [{"name": "soleus_r", "group": "plantarflexor", "f0": 3000.0}],
                 "allocations": {key: {"criterion": "quadratic", "solver": "NATIVE",
                                       "frames": N, "frames_by_status": {"optimal": N}}}}
    _summary(folder, scenario, "osim", settings=settings, **extra)
    return folder


def _legend_labels(text: str) -> list[str]:
    """The <text> strings of the joint-moment figures' SVGs."""
    section = re.search(r'<section id="moments">(.*?)</section>', text, re.S).group(1)
    labels = []
    for data in re.findall(r'svg\+xml;base64,([^"]+)', section):
        svg = base64.b64decode(data).decode("utf-8")
        labels += re.findall(r"<text[^>]*>([^<]*)</text>", svg)
    return labels


def _moments_section(text: str) -> str:
    return re.search(r'<section id="moments">(.*?)</section>', text, re.S).group(1)


def _solver_rows(text: str) -> list[list[str]]:
    table = re.search(r'<table class="solvers">(.*?)</table>', text, re.S).group(1)
    return [re.findall(r"<td>(.*?)</td>", r) for r in re.findall(r"<tr>(.*?)</tr>", table)][1:]


def test_compare_finds_the_moments_of_every_kind(tmp_path):
    """The gait run, both lab_gait legs and both osim sides are series of the comparison (the
    legs labelled by leg, on % stride with the gait run; the osim sides against time, their
    conversion stated); the osim columns that are no hip/knee/ankle flexion are named."""
    runs = [gait_run(tmp_path / "walk"), lab_gait_run(tmp_path / "lab"),
            osim_run(tmp_path / "sim")]
    text = compare_runs(runs, out=tmp_path / "cmp.html").read_text(encoding="utf-8")
    assert "No joint moments" not in text and "No run has joint moments" not in text
    labels = _legend_labels(text)
    for series in ("walk", "lab (right)", "lab (left)", "sim (right)", "sim (left)"):
        assert series in labels, series
    section = _moments_section(text)
    assert section.count("<img") == 2  # % stride, and time for the run without a stride
    assert "N·m/kg" in section  # the % stride figure: every table there has the per-kg columns
    assert "hip = −hip_flexion_r_moment" in section
    assert "knee = +knee_angle_r_moment" in section and "+ is extension" in section
    assert "ankle = −ankle_angle_l_moment" in section
    assert "not placed: pelvis_tilt_moment, pelvis_tx_force" in section


def test_osim_sides_in_the_package_sign_convention(tmp_path):
    """ours = sign · OpenSim: hip −, ankle −, knee + when the model's knee range is mostly
    negative (gait10dof18musc), − when mostly positive (Rajagopal); support = the sum."""
    for name, knee_range, knee_sign in (("ext", KNEE_EXTENSION_POSITIVE, 1.0),
                                        ("flex", KNEE_FLEXION_POSITIVE, -1.0)):
        run = load_run(osim_run(tmp_path / name, name, knee_range=knee_range))
        raw = pd.read_csv(run.run_dir / "inverse_dynamics.csv")
        series, notes = _run_moments(run)
        assert [label for label, _ in series] == ["right", "left"]
        for (_, table), s in zip(series, ("r", "l"), strict=True):
            np.testing.assert_allclose(table["hip_Nm"], -raw[f"hip_flexion_{s}_moment"])
            np.testing.assert_allclose(table["knee_Nm"], knee_sign * raw[f"knee_angle_{s}_moment"])
            np.testing.assert_allclose(table["ankle_Nm"], -raw[f"ankle_angle_{s}_moment"])
            np.testing.assert_allclose(table["support_Nm"],
                                       table["hip_Nm"] + table["knee_Nm"] + table["ankle_Nm"])
        assert any("+ is flexion" in n for n in notes) == (knee_sign < 0)


def test_osim_knee_without_a_model_is_not_placed_and_said(tmp_path):
    """Without the model the knee's direction is unknown: hip and ankle are placed, the knee
    is named as not placed with the reason; no support moment then."""
    run = osim_run(tmp_path / "sim", knee_range=None)
    series, notes = _run_moments(load_run(run))
    assert [label for label, _ in series] == ["right", "left"]
    assert all("knee_Nm" not in t.columns and "support_Nm" not in t.columns for _, t in series)
    text = compare_runs([run], out=tmp_path / "c.html").read_text(encoding="utf-8")
    section = _moments_section(text)
    assert "knee_angle_r_moment not placed on the knee" in section
    assert "no OpenSim model (.osim) in the run&#x27;s settings" in section
    assert {"sim (right)", "sim (left)"} <= set(_legend_labels(text))


def test_unplaceable_runs_are_named_with_the_reason(tmp_path):
    """An osim run of a model without gait coordinates, a lab_gait run whose leg files are gone
    and a gait run without joint_moments.csv: each is named, with what is missing."""
    good = gait_run(tmp_path / "walk")
    pendulum = osim_run(tmp_path / "pend", "pendulum", columns=["theta_moment"])
    lab = lab_gait_run(tmp_path / "lab")
    for side in ("right", "left"):
        (lab / f"joint_moments_{side}.csv").unlink()
    bare = gait_run(tmp_path / "bare", "bare")
    (bare / "joint_moments.csv").unlink()
    text = compare_runs([good, pendulum, lab, bare], out=tmp_path / "c.html").read_text(
        encoding="utf-8")
    section = _moments_section(text)
    assert "walk" in _legend_labels(text)
    assert "No joint moments in pendulum: not placed: theta_moment" in section
    assert ("No joint moments in lab: right leg: joint_moments_right.csv missing; left leg: "
            "joint_moments_left.csv missing.") in section
    assert "No joint moments in bare: joint_moments.csv missing." in section
    assert "No joint moments in walk" not in section


def test_lab_gait_leg_of_several_strides_is_their_mean(tmp_path):
    run = lab_gait_run(tmp_path / "lab", strides=2)
    series, notes = _run_moments(load_run(run))
    assert [label for label, _ in series] == ["right, mean of 2 strides",
                                              "left, mean of 2 strides"]
    table = series[0][1]
    assert table["stride_pct"].iloc[0] == 0.0 and table["stride_pct"].iloc[-1] == 100.0
    assert np.isfinite(table["hip_Nm"].iloc[1:-1]).all() and not notes
    text = compare_runs([run], out=tmp_path / "c.html").read_text(encoding="utf-8")
    assert "lab (right, mean of 2 strides)" in _legend_labels(text)


def test_osim_max_reserve_from_the_force_sets_reserves(tmp_path):
    """summary.json holds no reserve figure for an osim run and frames.csv no reserve_ column:
    the max |reserve| is of forces.csv's <coordinate>_reserve actuators (the residual FX, larger,
    left out), in the comparison and in the run's own report."""
    run = osim_run(tmp_path / "sim", reserves=True)
    rows = _solver_rows(compare_runs([run], out=tmp_path / "c.html").read_text("utf-8"))
    assert rows[0][0] == "sim" and rows[0][-2] == "35.25 (lumbar_extension_reserve)"
    rows = _solver_rows(write_report(run).read_text("utf-8"))
    assert rows[0][-2] == "35.25 (lumbar_extension_reserve)"


def test_runs_of_one_name_are_labelled_by_what_sets_each_apart(tmp_path):
    """Three winter_gait runs: the default, one with checks.max_force_f0 = 0.3, one with
    another cutoff and solvers. Each label names the keys that part it from the others (the
    first two had both been labelled by the first three differing keys alphabetically, the same
    values, told apart by a trailing '); runs with the same settings get their folder."""
    from types import SimpleNamespace

    from musclealloc.app.report import _unique_labels

    def run(folder: str, **settings) -> SimpleNamespace:
        base = {"analysis": {"cutoff_hz": 6.0},
                "allocation": {"solvers": {"cubic": ["NATIVE"], "minmax": ["NATIVE"]}},
                "checks": {"max_force_f0": 1.5}}
        for key, value in settings.items():
            section, name = key.split("__")
            base[section] = {**base[section], name: value}
        return SimpleNamespace(name="winter_gait", summary={"settings": base},
                               run_dir=tmp_path / folder / "winter_gait")

    runs = [run("a"), run("b", checks__max_force_f0=0.3),
            run("c", analysis__cutoff_hz=4.0,
                allocation__solvers={"cubic": ["CLARABEL"], "minmax": ["HIGHS"]}),
            run("d")]
    labels = _unique_labels(runs)
    assert labels[1] == "winter_gait [checks.max_force_f0=0.3, +3 more]"
    assert labels[2] == 'winter_gait [allocation.solvers.cubic=["CLARABEL"], +3 more]'
    assert labels[0] == ('winter_gait [allocation.solvers.cubic=["NATIVE"], '
                         "checks.max_force_f0=1.5, +2 more, winter_gait]")
    assert labels[3].endswith("d/winter_gait]") and len(set(labels)) == 4
