"""Run-health checks beyond non-optimal frames, F/F0 and the GRF (issue 13, item 2): residual and
reserve use against OpenSim's published thresholds, large passive forces, segment lengths
against the anthropometric ratios, and the notices (resamplings, unit guesses, filter edges).

Each check's value is re-derived here from the run's own output files or from the input data,
not from the code that computes it:

* reserve use = max |reserve_<joint>_Nm| of ``frames.csv`` / max |<joint>_Nm| of
  ``joint_moments.csv`` over the stride's rows;
* residual use = max ``eom_residual`` of ``frames.csv``;
* passive force: two allocations of the same frames share the passive force, so with
  ``F = a f_CE + f_PE`` in both, ``f_CE = (F_1 - F_2) / (a_1 - a_2)`` and
  ``f_PE = F_1 - a_1 f_CE`` from ``forces.csv`` and ``activations.csv`` alone;
* segment lengths: mean marker distances of Winter's raw markers over Drillis & Contini's
  fractions of height (Winter 2009 Table 4.1: thigh 0.245 H, leg 0.246 H, foot 0.0845 H), typed
  in here.

OpenSim's thresholds (docs/scenarios.md, ``[checks]``): "Peak reserve actuator torques should
typically be less than 10% of the peak joint torque. Peak residual forces should typically be
less than 10-20 N; peak residual moments, less than 75 Nm" (OpenSim documentation, "Reserves and
Residuals").
"""

from __future__ import annotations

import json
from pathlib import Path

import gait_synth as gs
import numpy as np
import pandas as pd
import pytest
from test_cli_matrix import _grf_columns, _winter_plate

from fccf.motion.trials import load_winter_trial
from musclealloc.app.cli import main

ROOT = Path(__file__).resolve().parents[1]
WINTER = ROOT / "scenarios" / "winter_gait.toml"
KEYS = ("cubic__NATIVE", "minmax__NATIVE")  # the default Winter scenario's allocations
#: Winter (2009) Table 4.1, segment length / height (Drillis & Contini)
DRILLIS_CONTINI = {"thigh": 0.245, "leg": 0.246, "foot": 0.0845}


def _run(tmp: Path, *sets: str) -> tuple[int, dict, Path]:
    args = ["run", str(WINTER), "--out", str(tmp), "--quiet", "--set", "output.report=false"]
    for s in sets:
        args += ["--set", s]
    code = main(args)
    run = tmp / "winter_gait"
    return code, json.loads((run / "summary.json").read_text()), run


def _check(summary: dict, name: str) -> dict:
    (c,) = [c for c in summary["checks"] if c["name"] == name]
    return c


@pytest.fixture(scope="module")
def default_run(tmp_path_factory) -> tuple[int, dict, Path]:
    return _run(tmp_path_factory.mktemp("default"))


def _stride_rows(run: Path) -> pd.DataFrame:
    jm = pd.read_csv(run / "joint_moments.csv")
    return jm[(jm.stride_pct >= 0.0) & (jm.stride_pct <= 100.0)]


# ------------------------------------------------------------------------------ reserves
def test_reserve_use_against_opensims_ten_percent(tmp_path):
    """The ankle muscles made to balance the knee, with reserves: the knee reserve carries most
    of the knee moment, far above OpenSim's 10 %, so the check fails (flagged, exit 3); the
    value is the ratio read back from frames.csv and joint_moments.csv."""
    code, summary, run = _run(tmp_path, "allocation.reserves=true",
                              'allocation.balanced=["knee"]')
    assert code == 3
    knee = _stride_rows(run).knee_Nm.abs().max()
    for key in KEYS:
        frames = pd.read_csv(run / "allocation" / key / "frames.csv")
        (col,) = [c for c in frames.columns if c.startswith("reserve_knee")]
        want = frames[col].abs().max() / knee
        c = _check(summary, f"{key}: reserve {col[len('reserve_'):-len('_Nm')]}")
        assert c["value"] == pytest.approx(want, rel=1e-9)
        assert c["threshold"] == 0.10 and want > 0.10 and not c["pass"]
        assert "% of the peak joint moment" in c["message"]


def test_reserves_unused_when_the_muscles_can_carry_the_ankle(tmp_path):
    code, summary, run = _run(tmp_path, "allocation.reserves=true")
    ankle = _stride_rows(run).ankle_Nm.abs().max()
    for key in KEYS:
        frames = pd.read_csv(run / "allocation" / key / "frames.csv")
        (col,) = [c for c in frames.columns if c.startswith("reserve_ankle")]
        c = _check(summary, f"{key}: reserve {col[len('reserve_'):-len('_Nm')]}")
        assert c["value"] == pytest.approx(frames[col].abs().max() / ankle, rel=1e-9, abs=1e-12)
        assert c["pass"] and c["value"] < 0.01
    assert code == 0


def test_no_reserve_check_without_reserves(default_run):
    _, summary, _ = default_run
    assert not [c for c in summary["checks"] if ": reserve " in c["name"]]


# ------------------------------------------------------------------------------ residuals
def test_residual_use_is_the_largest_eom_residual_of_frames_csv(default_run, tmp_path):
    code, summary, run = default_run
    assert code == 0 and summary["status"] == "complete"  # the main job passes every check
    for key in KEYS:
        frames = pd.read_csv(run / "allocation" / key / "frames.csv")
        c = _check(summary, f"{key}: residual")
        assert c["value"] == pytest.approx(frames.eom_residual.max(), rel=1e-9, abs=1e-15)
        assert c["threshold"] == 10.0 and c["pass"] and c["value"] < 1e-6
    c = _check(summary, "inverse dynamics residual")
    assert c["pass"] and c["value"] < 1e-6
    # a threshold below what the solvers reach fails every residual check: flagged, exit 3
    code, summary, _ = _run(tmp_path, "checks.max_residual=1e-18")
    assert code == 3 and summary["status"] == "flagged"
    failed = {c["name"] for c in summary["checks"] if not c["pass"]}
    assert {f"{k}: residual" for k in KEYS} <= failed


# ------------------------------------------------------------------------------ passive
def test_largest_passive_force_from_two_allocations(default_run, tmp_path):
    """f_PE re-derived from the two allocations' forces and activations (same frames, same
    passive force); the check's muscle, frame and F0-value agree, and a threshold below it
    fails."""
    _, summary, run = default_run
    muscles = {m["name"]: m["f0"] for m in summary["muscles"]}
    f = [pd.read_csv(run / "allocation" / k / "forces.csv") for k in KEYS]
    a = [pd.read_csv(run / "allocation" / k / "activations.csv") for k in KEYS]
    best = (-np.inf, None, None)
    for name, f0 in muscles.items():
        da = a[0][name].to_numpy() - a[1][name].to_numpy()
        ok = np.abs(da) > 1e-3
        f_ce = (f[0][name].to_numpy() - f[1][name].to_numpy())[ok] / da[ok]
        f_pe = f[0][name].to_numpy()[ok] - a[0][name].to_numpy()[ok] * f_ce
        k = int(np.argmax(f_pe))
        if f_pe[k] / f0 > best[0]:
            best = (f_pe[k] / f0, name, int(np.flatnonzero(ok)[k]))
    for key in KEYS:
        c = _check(summary, f"{key}: max passive F/F0")
        alloc = summary["allocations"][key]
        assert c["pass"] and c["threshold"] == 0.5
        assert alloc["max_passive_muscle"] == best[1]
        assert c["value"] == pytest.approx(best[0], rel=1e-4)
        assert 0.0 < alloc["passive_share_of_total_force"] < 0.1
    limit = 0.5 * best[0]
    code, summary, _ = _run(tmp_path, f"checks.max_passive_f0={limit}")
    assert code == 3
    c = _check(summary, f"{KEYS[0]}: max passive F/F0")
    assert not c["pass"] and best[1] in c["message"]


# ------------------------------------------------------------------------------ segments
def _marker_lengths() -> dict[str, float]:
    m = load_winter_trial().markers
    dist = lambda p, q: float(np.mean(np.linalg.norm(m[q] - m[p], axis=1)))  # noqa: E731
    return {"thigh": dist("hip", "knee"), "leg": dist("knee", "ankle"),
            "foot": dist("ankle", "met5")}


@pytest.mark.parametrize("height", [1.70, 2.40])
def test_segment_lengths_against_drillis_contini(default_run, tmp_path, height):
    """Winter's marker lengths over 0.245 / 0.246 / 0.0845 x height (raw markers here, the run
    uses filtered ones: agreement to 0.5 %); pass = within 1 +- 0.35. At the assumed 1.70 m his
    thigh is 0.75 (passes); at 2.40 m the thigh and foot fail (flagged, exit 3)."""
    if height == 1.70:
        code, summary, _ = default_run
    else:
        code, summary, _ = _run(tmp_path, f"subject.height_m={height}")
    lengths = _marker_lengths()
    any_failed = False
    for seg, frac in DRILLIS_CONTINI.items():
        want = lengths[seg] / (frac * height)
        c = _check(summary, f"{seg} length / anthropometric")
        assert c["value"] == pytest.approx(want, rel=5e-3), seg
        assert c["pass"] == (abs(want - 1.0) <= 0.35), seg
        any_failed |= not c["pass"]
    assert code == (3 if any_failed else 0)
    assert any_failed == (height == 2.40)


# ------------------------------------------------------------------------------ notices
def test_notices_record_the_clock_and_the_filter_edges(default_run):
    """Winter's printed times (rounded to 1 ms) against i / 69.9 Hz, and the 12 filter-edge
    frames at each end of his 106 (fccf.motion.signal.filter_edge_frames, tested against scipy's
    kernel), 3 of them in the stride 27-96."""
    _, summary, _ = default_run
    t = load_winter_trial().time
    dev_ms = 1e3 * np.max(np.abs(t - (t[0] + np.arange(t.size) / 69.9)))
    kinds = {n["kind"]: n["message"] for n in summary["notices"]}
    assert f"by up to {dev_ms:.3g} ms" in kinds["resampling"]
    assert "frames 0-11, 94-105 (12 at each end)" in kinds["filter_edge"]
    assert "3 of the 70 allocated frames are among them (94-96)" in kinds["filter_edge"]


def test_unit_guess_and_grf_resampling_are_notices(tmp_path):
    """A .trc whose header says m while the values are mm, read with units = "auto", and a
    plate at twice the marker rate: one "units" and one "resampling" notice."""
    w = load_winter_trial()
    t, force, cop, free = _winter_plate()
    trc = gs.write_trc(tmp_path / "walk.trc", t, w.markers, rate_hz=w.rate_hz,
                       z_mm={m: 0.0 for m in w.markers})
    lines = trc.read_text().splitlines()
    lines[2] = lines[2].replace("\tmm\t", "\tm\t")
    trc.write_text("\n".join(lines) + "\n")
    t2 = np.linspace(t[0], t[-1], 2 * len(t) - 1)
    fine = [np.column_stack([np.interp(t2, t, x[:, j]) for j in range(x.shape[1])])
            for x in (force, cop)]
    gs.write_grf_mot(tmp_path / "grf.mot", t2,
                     _grf_columns(fine[0], fine[1], np.interp(t2, t, free)))
    scn = tmp_path / "s.toml"
    scn.write_text('[scenario]\nname = "trial"\n[subject]\nmass_kg = 56.7\n[motion]\n'
                   'markers = "walk.trc"\ngrf = "grf.mot"\nunits = "auto"\n'
                   "[output]\nreport = false\n")
    assert main(["run", str(scn), "--out", str(tmp_path / "out"), "--quiet"]) == 0
    summary = json.loads((tmp_path / "out" / "trial" / "summary.json").read_text())
    notices = summary["notices"]
    units = [n["message"] for n in notices if n["kind"] == "units"]
    assert len(units) == 1 and "look like 'mm'" in units[0] and "walk.trc" in units[0]
    res = [n["message"] for n in notices if n["kind"] == "resampling"]
    assert any("GRF resampled to the marker times" in m and "grf.mot" in m for m in res)


def test_model_scenario_reserve_and_residual_checks(tmp_path):
    """The muscle-model overload (two flexors, hand loads to 300 N, reserves on): the elbow
    reserve takes M - Σ r F0 of the heaviest load, read back as max |reserve_elbow_Nm| of
    frames.csv over max |elbow_Nm| of joint_moments.csv: 39 %, above OpenSim's 10 % (the
    default: failed, flagged, exit 3), within the 50 % the scenario declares (complete, exit 0);
    the inverse-dynamics residual check of a model scenario passes."""
    scn = ROOT / "scenarios" / "muscle_model" / "overload.toml"
    code = main(["run", str(scn), "--out", str(tmp_path / "declared"), "--quiet",
                 "--set", "output.report=false"])
    assert code == 0
    summary = json.loads((tmp_path / "declared" / "overload" / "summary.json").read_text())
    assert summary["status"] == "complete"
    assert {c["threshold"] for c in summary["checks"] if ": reserve " in c["name"]} == {0.5}
    code = main(["run", str(scn), "--out", str(tmp_path), "--quiet",
                 "--set", "output.report=false", "--set", "checks.max_reserve_fraction=0.1"])
    assert code == 3
    run = tmp_path / "overload"
    summary = json.loads((run / "summary.json").read_text())
    assert summary["status"] == "flagged"
    peak = pd.read_csv(run / "joint_moments.csv").elbow_Nm.abs().max()
    for key in summary["allocations"]:
        frames = pd.read_csv(run / "allocation" / key / "frames.csv")
        want = frames.reserve_elbow_Nm.abs().max() / peak
        c = _check(summary, f"{key}: reserve elbow")
        assert c["value"] == pytest.approx(want, rel=1e-9) and not c["pass"]
        assert 0.3 < want < 0.5
    c = _check(summary, "inverse dynamics residual")
    assert c["pass"] and c["value"] == summary["inverse_dynamics_residual"]


def test_an_allocation_that_solves_no_frame_is_flagged_whatever_is_allowed(tmp_path):
    """The overload's forearm with only loads beyond the flexors' capacity (300 and 400 N at the
    hand: more than Σ r F0 ≈ 56 N·m at the elbow) and no reserves: both frames infeasible. With
    ``max_non_optimal_frames = 2`` allowing them, the residual check still fails (no frame
    solved: nothing is balanced), so the run is flagged and exits 3; the residual had been NaN,
    its check silently left out, and the run complete."""
    src = (ROOT / "scenarios" / "muscle_model" / "overload.toml").read_text()
    head, _, _ = src.partition("[[loads]]")
    model = (ROOT / "scenarios" / "models").as_posix()
    scn = tmp_path / "overload_only.toml"
    scn.write_text(
        head.replace('"../models/', f'"{model}/')
        + '[[loads]]\nname = "hand_load"\ntype = "point_force"\nbody = "forearm"\n'
        'point = "hand"\nforce_N = [[0.0, -300.0], [0.0, -400.0]]\n\n'
        f'[muscles]\nfile = "{model}/elbow_muscles.toml"\nselect = ["flexor", "flexor2"]\n'
        'bodies = { upper_arm = "upper_arm", forearm = "forearm" }\n\n'
        '[allocation]\ncriteria = ["cubic"]\nbalanced = ["elbow"]\nreserves = false\n\n'
        '[checks]\nmax_non_optimal_frames = 2\n\n[output]\nreport = false\n')
    code = main(["run", str(scn), "--out", str(tmp_path / "out"), "--quiet"])
    assert code == 3
    summary = json.loads((tmp_path / "out" / "overload_only" / "summary.json").read_text())
    assert summary["status"] == "flagged"
    assert summary["allocations"]["cubic__NATIVE"]["frames_by_status"]["infeasible"] == 2
    assert _check(summary, "cubic__NATIVE: non-optimal frames")["pass"]  # (allowed)
    c = _check(summary, "cubic__NATIVE: residual")
    assert not c["pass"] and c["value"] is None
    assert c["message"] == ("cubic__NATIVE: no frame solved: the residual of the equations of "
                            "motion is not computed (threshold 10)")


def test_checks_of_non_finite_values():
    """NaN F/F0 and passive force (no frame solved) add no check of their own; inf fails them;
    an inverse dynamics with no finite residual fails its check."""
    from musclealloc.app.health import Checks, checks

    def run(**alloc):
        base = {"non_optimal_frames": {"count": 0}, "frames": 3}
        return {c["name"]: c for c in checks(Checks(), {"allocations": {"k": {**base, **alloc}}})}

    nan, inf = float("nan"), float("inf")
    got = run(max_force_over_f0=nan, max_passive_over_f0=nan, max_eom_residual=0.0)
    assert set(got) == {"k: non-optimal frames", "k: residual"}
    got = run(max_force_over_f0=inf, max_passive_over_f0=inf, max_eom_residual=inf)
    assert not got["k: max F/F0"]["pass"] and not got["k: max passive F/F0"]["pass"]
    assert not got["k: residual"]["pass"]
    (c,) = checks(Checks(), {"gait": {"inverse_dynamics_residual": nan}})
    assert c["name"] == "inverse dynamics residual" and not c["pass"] and c["value"] is None


def test_peak_joint_moment_per_kg_of_winters_stride(default_run):
    """The gait kind checks the peak |hip|, |knee|, |ankle| moment of the stride over the body
    mass too: the value that of joint_moments.csv's stride rows (Winter's peaks: the ankle's
    1.56 N·m/kg, docs/gait.md), within the default 6 N·m/kg."""
    _, summary, run = default_run
    rows = _stride_rows(run)
    mass = summary["gait"]["body_mass_kg"]
    peak = max(np.abs(rows[f"{j}_Nm"]).max() for j in ("hip", "knee", "ankle")) / mass
    c = _check(summary, "peak joint moment / body mass")
    assert c["value"] == pytest.approx(peak, rel=1e-9) and c["pass"] and c["threshold"] == 6.0
    assert 1.5 < peak < 1.6


def test_an_answer_outside_its_bounds_is_flagged_even_where_bad_frames_are_allowed(tmp_path):
    """Winter's cubic by SCS stopped after 2 iterations, with every non-optimal frame allowed
    (``max_non_optimal_frames = 70``): the frames' answers leave up to ~26 N·m of the ankle
    moment beyond ε (the balanced multiplier, here re-read from ``lambdas.csv``) and
    activations below 0. The residual check cannot see it (the balanced multiplier is the
    torque the muscles must replace, not a residual) and the F/F0 check ignores negative
    forces, so the run had been complete with every check passed; the bound-violation check
    (threshold 1e-3) flags it, exit 3."""
    code, summary, run = _run(tmp_path, 'allocation.criteria=["cubic"]',
                              'allocation.solvers={cubic="SCS"}',
                              'allocation.solver_settings={SCS={max_iters=2}}',
                              "checks.max_non_optimal_frames=70", "output.lambdas=true")
    assert code == 3 and summary["status"] == "flagged"
    lam = pd.read_csv(run / "allocation" / "cubic__SCS" / "lambdas.csv")
    act = pd.read_csv(run / "allocation" / "cubic__SCS" / "activations.csv")
    beyond = max(float((lam["ankle_r"].abs() - 1e-4).max()),
                 float(-act.iloc[:, 2:].to_numpy().min()))
    c = _check(summary, "cubic__SCS: bound violation")
    assert not c["pass"] and c["value"] == pytest.approx(beyond, rel=1e-6) and beyond > 1.0
    assert _check(summary, "cubic__SCS: non-optimal frames")["pass"]  # (allowed)


def test_an_epsilon_that_lets_the_muscles_carry_nothing_is_flagged(tmp_path):
    """``allocation.epsilon = 100`` on Winter's stride, whose ankle moment peaks at 88.7 N·m:
    the band takes the whole moment and the muscles carry no active force, yet the run had been
    complete (every other check passes: the balanced multiplier stays inside its band). The
    check compares ε with the peak joint moment of joint_moments.csv over the stride
    (100 / 88.7 = 113 % > 1 %), exit 3; the default ε = 1e-4 N·m is 1.1e-6 of it."""
    code, summary, run = _run(tmp_path, "allocation.epsilon=100")
    assert code == 3 and summary["status"] == "flagged"
    jm = pd.read_csv(run / "joint_moments.csv")
    stride = (jm["stride_pct"] >= 0) & (jm["stride_pct"] <= 100)
    peak = float(jm.loc[stride, "ankle_Nm"].abs().max())
    c = _check(summary, "cubic__NATIVE: epsilon ankle_r")
    assert not c["pass"] and c["value"] == pytest.approx(100.0 / peak, rel=1e-9)
    act = pd.read_csv(run / "allocation" / "cubic__NATIVE" / "activations.csv")
    assert np.abs(act.iloc[:, 2:].to_numpy()).max() < 1e-9  # (no active force at all)
    code, summary, _ = _run(tmp_path / "default")
    assert code == 0
    c = _check(summary, "cubic__NATIVE: epsilon ankle_r")
    assert c["pass"] and c["value"] == pytest.approx(1e-4 / peak, rel=1e-9)
