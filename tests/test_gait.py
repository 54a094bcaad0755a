"""Tests of fccf.gait.pipeline: FCCF gait inverse dynamics from motion capture (Winter's trial by
default).

Independent references:

* a link-segment Newton–Euler computation written here (foot -> leg -> thigh, Winter 2009 ch. 5)
  on Winter's *tabulated* kinematics (Table A.2 filtered markers, Table A.3 segment CoM
  accelerations and angular accelerations) and force plate (Table A.5), with Winter's Table 4.1
  (Dempster) mass fractions and radii of gyration typed in here;
* static postures whose moments are worked out by hand;
* published shape of the ankle moment (Winter 2009).

Sign convention checked throughout: extensor moments positive at hip and knee, plantarflexor
positive at the ankle, support = hip + knee + ankle (Winter 2009).
"""

from __future__ import annotations

import dataclasses
import logging
import math

import numpy as np
import pandas as pd
import pytest

from fccf.exceptions import DataError
from fccf.gait.pipeline import (
    LEADING_COLUMNS,
    MARKER_ROLES,
    GaitResult,
    gait_inverse_dynamics,
    run_default_gait,
)
from fccf.motion.signal import GaitEvents
from fccf.motion.trials import GaitTrial, load_winter_trial, winter_reference_kinematics

G = 9.81  # the engine's gravity, m/s²
BODY_MASS = 56.7  # Winter's subject, kg
#: Winter (2009) Table 4.1 (Dempster): mass fraction, radius of gyration about the CoM / length.
WINTER_FRACTIONS = {"foot": (0.0145, 0.475), "leg": (0.0465, 0.302), "thigh": (0.100, 0.323)}
#: Winter's stride: heel contact at his frames 28 and 97 = 0-based 27 and 96 (inclusive).
STRIDE = np.arange(27, 97)


@pytest.fixture(scope="module")
def winter() -> GaitTrial:
    return load_winter_trial()


@pytest.fixture(scope="module")
def result() -> GaitResult:
    return gait_inverse_dynamics()


@pytest.fixture(scope="module")
def result_corrected_filter() -> GaitResult:
    # The default reproduces Winter's Tables A.2-A.4: a 2nd-order, 6 Hz Butterworth run forward
    # and backward *without* the dual-pass cut-off correction (to 0.1-0.3 mm rms, docs/gait.md);
    # this is the alternative with the correction (-3 dB at 6 Hz).
    return gait_inverse_dynamics(correct_dual_pass=True)


# ----------------------------------------------------------------------- Newton-Euler reference
def _cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    return a[:, 0] * b[:, 1] - a[:, 1] * b[:, 0]


def _xy(df: pd.DataFrame, prefix: str, kind: str = "") -> np.ndarray:
    return df[[f"{prefix}_{kind}x{'_m' if not kind else '_m_s2'}",
               f"{prefix}_{kind}y{'_m' if not kind else '_m_s2'}"]].to_numpy(float)


def newton_euler_winter(
    trial: GaitTrial, com_acc: dict[str, np.ndarray] | None = None
) -> dict[str, np.ndarray]:
    """Winter's link-segment method on his own tabulated kinematics; clinical moments (N·m).

    For each segment, distal to proximal (foot, leg, thigh), with ``F_d`` the force on the segment
    at its distal end (the ground reaction at the CoP for the foot, minus the proximal force of
    the segment below otherwise) and ``M_d`` the moment there:

        F_p = m a_com - F_d - m g
        M_p = I alpha - M_d - (r_d - r_com) x F_d - (r_p - r_com) x F_p

    ``F_p``, ``M_p``: force and CCW moment of the proximal segment on this one at its proximal
    joint (hip = greater trochanter, knee = lateral epicondyle, ankle = lateral malleolus markers
    of Table A.2). ``a_com``, ``alpha``: Table A.3 (alpha is the same for the distal-to-proximal
    line Winter tabulates and for our proximal-to-distal axis). Clinical signs: a CCW moment on the
    foot lifts the toes (dorsiflexor) -> ankle = -M_p(foot); on the leg it swings the leg forward
    (knee extensor) -> knee = +M_p(leg); on the thigh it swings the thigh forward (hip flexor) ->
    hip = -M_p(thigh).

    ``com_acc``: segment name -> ``(n, 2)`` m/s², CoM accelerations to use instead of Table A.3's
    (to attribute a difference to one input).
    """
    ref = winter_reference_kinematics()
    seg, mk = ref.segments, ref.markers
    hip, knee, ankle = _xy(mk, "hip"), _xy(mk, "knee"), _xy(mk, "ankle")
    lengths = {
        "thigh": np.linalg.norm(knee - hip, axis=1).mean(),
        "leg": np.linalg.norm(ankle - knee, axis=1).mean(),
        # Table A.2(d) (met5) is not transcribed: raw Table A.1 markers (the mean is unaffected)
        "foot": np.linalg.norm(trial.markers["met5"] - trial.markers["ankle"], axis=1).mean(),
    }
    contact = np.isfinite(trial.cop).all(axis=1)
    f_d = np.where(contact[:, None], trial.grf, 0.0)
    r_d = np.where(contact[:, None], np.nan_to_num(trial.cop), 0.0)
    m_d = np.zeros(trial.n_frames)
    m_p = {}
    for name, prox in (("foot", ankle), ("leg", knee), ("thigh", hip)):
        frac, rg = WINTER_FRACTIONS[name]
        m = frac * BODY_MASS
        inertia = m * (rg * lengths[name]) ** 2
        com = _xy(seg, f"{name}_com")
        acc = _xy(seg, f"{name}_com", "a") if name not in (com_acc or {}) else com_acc[name]
        alpha = seg[f"{name}_alpha_rad_s2"].to_numpy(float)
        f_p = m * acc - f_d - np.array([0.0, -m * G])
        m_p[name] = inertia * alpha - m_d - _cross(r_d - com, f_d) - _cross(prox - com, f_p)
        f_d, r_d, m_d = -f_p, prox, -m_p[name]
    return {"hip": -m_p["thigh"], "knee": m_p["leg"], "ankle": -m_p["foot"]}


@pytest.fixture(scope="module")
def newton_euler(winter) -> dict[str, np.ndarray]:
    return newton_euler_winter(winter)


def _rms_over_peak(res: GaitResult, ne: dict[str, np.ndarray]) -> dict[str, tuple[float, float]]:
    out = {}
    for joint in ("hip", "knee", "ankle"):
        diff = (getattr(res, f"{joint}_Nm") - ne[joint])[STRIDE]
        out[joint] = (float(np.sqrt(np.mean(diff**2))), float(np.max(np.abs(ne[joint][STRIDE]))))
    return out


@pytest.mark.parametrize("which", ["default", "corrected_filter"])
def test_matches_newton_euler_on_winter_tables(
    which, result, result_corrected_filter, newton_euler
):
    """The FCCF pipeline from RAW markers vs Winter's link-segment method on his tabulated
    kinematics: RMS difference over the stride (Winter's frames 28-97; the stride lies well inside
    the 106-frame record, so no end frames need excluding) within 5 % of each joint's peak |M|.

    Observed (N·m): default = Winter's filter (no dual-pass correction) hip 1.48 / 55.0 (2.7 %),
    knee 0.58 / 37.6 (1.6 %), ankle 0.46 / 89.7 (0.52 %); corrected filter (-3 dB at 6 Hz) hip
    2.35 (4.3 %), knee 1.00 (2.7 %), ankle 0.47 (0.52 %). The rest is the rigid constant-length
    model (its knee and ankle are not exactly at the markers).
    """
    res = result_corrected_filter if which == "corrected_filter" else result
    for joint, (rms, peak) in _rms_over_peak(res, newton_euler).items():
        assert peak > 30.0, joint  # sanity: real gait moments
        assert rms < 0.05 * peak, f"{joint}: RMS {rms:.2f} N·m vs peak {peak:.1f} N·m"


#: Toe-offs of the right foot at 0-based frames 0 and 69: one gait cycle is 69 frames.
CYCLE_FRAMES = 69


def test_whole_trial_outside_the_filter_edges_matches_newton_euler(result, newton_euler):
    """Winter's trial over EVERY frame not flagged ``filter_edge`` against the Newton–Euler
    check on his tabulated kinematics (Tables A.2-A.3 come from a longer record, so their first
    and last frames have no end effects), compared like for like with the stride.

    The 82 unflagged frames (12-93) are the stride's frames 27-93 plus the first swing, frames
    12-26, which the stride holds one cycle later (frames 81-95, the same number of frames after
    toe-off). The rigid model's error is largest in early swing (see
    ``test_first_swing_excess_is_the_rigid_leg``), so the unflagged set, with more swing in it
    than the stride (49 % against 40 %), has the larger plain RMS (hip 3.06 % against 2.70 %).
    Against the stride's frames at the same phases (frame ``i < 27`` -> ``i + 69``) the
    unflagged RMS is no larger: hip 3.06 % vs 3.20 %, knee 1.73 % vs 1.89 %, ankle 0.482 % vs
    0.483 % of the stride's peak |M| (first swing alone: hip 2.31 vs 2.61 N·m, knee 0.88 vs
    1.10 N·m at frames 12-26 vs 81-95). Also: RMS within the stride test's 5 %, the ankle's
    plain RMS within the stride's (0.48 vs 0.52 %), no unflagged frame worse than the worst
    frame of the stride (+5 %; 5.37 / 2.18 / 1.07 N·m, at frames 83-84 of the stride's own
    swing) and the flagged frames holding the end errors: frames 0-11 and 94-105 (12 at each
    end, 2nd-order 6 Hz at 69.9 Hz, 1 % of the acceleration kernel): hip 17.9 %, knee 11.6 %,
    ankle 0.52 %, several times the rest. Before padding by half the record and flagging, over the
    whole trial: hip 10.0 %, knee
    6.25 %, ankle 0.50 % (frame 0: hip 39 N·m, knee 19 N·m off)."""
    edge = np.asarray(result.filter_edge, bool)
    assert result.settings["filter_edge_frames"] == 12
    np.testing.assert_array_equal(np.flatnonzero(edge),
                                  np.r_[np.arange(12), np.arange(94, 106)])
    keep = ~edge
    kept = np.flatnonzero(keep)
    same_phase = np.where(kept < STRIDE[0], kept + CYCLE_FRAMES, kept)
    assert np.isin(same_phase, STRIDE).all()
    for joint in ("hip", "knee", "ankle"):
        diff = getattr(result, f"{joint}_Nm") - newton_euler[joint]
        peak = float(np.max(np.abs(newton_euler[joint][STRIDE])))
        rms_keep = float(np.sqrt(np.mean(diff[keep] ** 2)))
        rms_stride_same_phase = float(np.sqrt(np.mean(diff[same_phase] ** 2)))
        assert rms_keep <= rms_stride_same_phase, (joint, rms_keep, rms_stride_same_phase)
        assert rms_keep < 0.05 * peak, joint
        assert np.abs(diff[keep]).max() <= 1.05 * np.abs(diff[STRIDE]).max(), joint
        if joint != "ankle":  # the ankle moment is GRF-dominated: no inertial end error
            assert np.sqrt(np.mean(diff[edge] ** 2)) > 3.0 * rms_keep, joint
        else:
            assert rms_keep <= float(np.sqrt(np.mean(diff[STRIDE] ** 2)))
    df = result.to_dataframe()
    np.testing.assert_array_equal(df["filter_edge"].to_numpy(), edge.astype(int))


def test_first_swing_excess_is_the_rigid_leg(result, winter, newton_euler):
    """Why the first swing (frames 12-17) is the worst unflagged stretch: not the force plate (the
    foot is off it, ``contact`` False, GRF 0), not the filter's end (the differences there
    change by at most 0.12 N·m between 9-sample, half-record and quadratic-extrapolation
    padding), but the rigid, constant-length leg. The markers' knee -> ankle distance (lateral
    epicondyle -> malleolus) is not constant: it shortens from 417 mm (its mean, the model's
    length) to 392.5 mm at peak knee flexion in early swing (frame 6; 396 mm at frame 74) and is
    back at 422 mm by frame 17. Winter's Table A.3 CoM accelerations follow the markers (his leg
    CoM acceleration is that of the point 0.433 of the way from the knee to the ankle marker, to
    0.1 m/s²), so they carry the second derivative of that length change (up to 4-6 m/s² at the
    ankle in early swing) which the rigid model cannot. Replacing, in the Newton–Euler check,
    only the foot and leg CoM accelerations of Table A.3 by the model's reproduces the
    pipeline's hip difference at frames 12-17 (up to 4.43 N·m) to 0.10 N·m and the knee's (up to
    1.71 N·m) to 0.14 N·m; every other input alone (masses, inertias, CoM positions, α, the
    thigh) moves them by < 0.1 N·m. The same happens one cycle later, inside the stride (frames
    81-86)."""
    first_swing = np.arange(12, 18)
    assert not result.contact[first_swing].any()
    assert np.all(result.grf[first_swing] == 0.0)
    mk = result.markers_filtered
    leg = np.linalg.norm(mk["ankle"] - mk["knee"], axis=1)
    assert leg.max() - leg.min() > 0.030  # m: the markers' leg is not rigid
    model, kin = result.model.model, result.kinematics
    acc = {name: kin.qdd[:, model.q_slice(body)][:, :2]
           for name, body in (("foot", "foot_r"), ("leg", "leg_r"))}
    hybrid = newton_euler_winter(winter, com_acc=acc)
    for joint, tol in (("hip", 0.2), ("knee", 0.2)):
        diff = (getattr(result, f"{joint}_Nm") - newton_euler[joint])[first_swing]
        explained = (hybrid[joint] - newton_euler[joint])[first_swing]
        assert np.abs(diff).max() > 1.5, joint  # a real difference to explain
        np.testing.assert_allclose(explained, diff, atol=tol, err_msg=joint)


def test_no_filter_no_edge_frames(winter):
    res = gait_inverse_dynamics(winter, cutoff_hz=None)
    assert res.settings["filter_edge_frames"] == 0 and not res.filter_edge.any()


def test_newton_euler_on_the_models_own_kinematics_is_exact(result):
    """Winter's recursion applied to the model's own q, q̈ (CoM, α, joint points from the analysed
    positions) reproduces the FCCF multipliers to rounding: the engine, the load at the CoP and the
    sign mapping are right; the differences above are kinematic only."""
    model, kin = result.model.model, result.kinematics
    f_d, r_d, m_d = result.grf, result.cop, np.zeros(result.time_s.size)
    m_p = {}
    for name, joint in (("foot_r", "ankle"), ("leg_r", "knee"), ("thigh_r", "hip")):
        body = model.body(name)
        s = model.q_slice(name)
        q, qdd = kin.q[:, s], kin.qdd[:, s]
        com, acc = q[:, :2], qdd[:, :2]
        alpha = _cross(q[:, 2:4], qdd[:, 2:4])  # u x u'' = alpha for a unit vector
        prox = model.point_position(kin.q, name, joint)
        f_p = body.mass * acc - f_d - np.array([0.0, -body.mass * G])
        m_p[name] = body.inertia * alpha - m_d - _cross(r_d - com, f_d) - _cross(prox - com, f_p)
        f_d, r_d, m_d = -f_p, prox, -m_p[name]
    np.testing.assert_allclose(result.ankle_Nm, -m_p["foot_r"], atol=1e-8)
    np.testing.assert_allclose(result.knee_Nm, m_p["leg_r"], atol=1e-8)
    np.testing.assert_allclose(result.hip_Nm, -m_p["thigh_r"], atol=1e-8)
    # the reaction force of the pelvis on the thigh is F_p of the thigh
    np.testing.assert_allclose(result.reactions["hip"].force, -f_d, atol=1e-8)


# ----------------------------------------------------------------------- static hand-worked test
def _static_trial(cop_x: float, force: float, *, n: int = 40, mass: float = 60.0) -> GaitTrial:
    """Standing still: hip, knee, ankle stacked on x = 0 (thigh and leg vertical), foot flat
    (heel, met5 and toe markers at the same height), a vertical GRF ``force`` (N) at ``cop_x``."""
    pts = {
        "hip": (0.0, 0.90),
        "knee": (0.0, 0.50),
        "ankle": (0.0, 0.08),
        "heel": (-0.05, 0.03),
        "met5": (0.12, 0.03),
        "toe": (0.17, 0.03),
    }
    markers = {k: np.tile(np.array(v, float), (n, 1)) for k, v in pts.items()}
    time = np.arange(n) / 100.0
    hs = np.array([5, 35])
    events = GaitEvents(
        heel_strike_frames=hs, toe_off_frames=np.array([], int), heel_strike_times=time[hs],
        toe_off_times=np.array([]),
    )
    return GaitTrial(
        name="static", rate_hz=100.0, time=time, markers=markers,
        grf=np.tile([0.0, force], (n, 1)), cop=np.tile([cop_x, 0.0], (n, 1)),
        free_moment=np.zeros(n), body_mass_kg=mass, events=events,
    )


def _mirrored(trial: GaitTrial) -> GaitTrial:
    """The same trial seen from the other side: every x negated (the subject faces -x)."""
    flip = np.array([-1.0, 1.0])
    return dataclasses.replace(trial, markers={k: v * flip for k, v in trial.markers.items()},
                               grf=trial.grf * flip, cop=trial.cop * flip)


def test_a_trial_facing_minus_x_is_refused_not_given_flipped_moments():
    """The hand-worked standing trial below (GRF 400 N at x = 0.15 m: 59.49 N·m plantarflexor)
    mirrored in x: the anatomical moments are the same, but the pipeline (x forward) had
    returned them with every sign flipped (-59.49), silently. The toe behind the heel
    (0.17 → -0.17 m against -0.05 → 0.05 m) now refuses it, naming both markers."""
    trial = _static_trial(0.15, 400.0)
    assert gait_inverse_dynamics(trial).ankle_Nm[0] == pytest.approx(59.4882, abs=1e-3)
    with pytest.raises(DataError, match=r"trial 'static': the toe marker 'toe' is behind the "
                                        r"heel 'heel' \(median -0.22 m along x\)"):
        gait_inverse_dynamics(_mirrored(trial))


def test_a_trial_whose_y_is_not_up_is_refused():
    """The standing trial with y and a lateral axis swapped (a Y-up file read as Z-up): the hip
    marker 0.1 m "above" the ankle, where a leg is at least 0.2 m (the standing trial's 0.82 m;
    a 6-year-old's ~0.45 m): refused, naming both markers (it had run, with no contact frame)."""
    trial = _static_trial(0.15, 400.0)
    lateral = {"hip": 0.12, "knee": 0.10, "ankle": 0.02, "heel": 0.0, "met5": 0.0, "toe": 0.0}
    markers = {k: np.column_stack([v[:, 0], np.full(len(v), lateral[k])])
               for k, v in trial.markers.items()}
    with pytest.raises(DataError, match=r"^trial 'static': the hip marker 'hip' is 0.1 m above "
                                        r"the ankle 'ankle' \(median along y; a leg is 0.2 m or "
                                        r"more\): y must point up"):
        gait_inverse_dynamics(dataclasses.replace(trial, markers=markers))


@pytest.mark.parametrize(("change", "text"), [
    (dict(time=np.arange(40) * 10.0), r"the times step by 10 s on average but rate_hz 100 Hz "
                                      r"means 0.01 s"),
    (dict(rate_hz=1000.0), r"the times step by 0.01 s on average but rate_hz 1000 Hz"),
    (dict(time=np.r_[np.arange(20), 18.5, np.arange(21, 40)] / 100.0),
     r"time must increase; frame 20 is at 0.185 s after 0.19 s"),
    (dict(grf=np.zeros((2, 40))), r"grf has shape \(2, 40\), expected \(40, 2\)"),
    (dict(cop=np.zeros((39, 2))), r"cop has shape \(39, 2\), expected \(40, 2\)"),
    (dict(free_moment=np.zeros((40, 1))), r"free_moment has shape \(40, 1\), expected \(40,\)"),
    (dict(grf=np.tile([0.0, -400.0], (40, 1))),
     r"the vertical GRF is negative while the foot is on the plate \(median -400 N\)"),
])
def test_bad_trial_arrays_and_units_are_named(change, text):
    """Times in the wrong unit or a wrong rate (Winter's trial in ms had given a hip moment
    peak of 38.7 N·m for 54.8, a 10x rate 184 N·m), times that go back, GRF/CoP/free moment of
    the wrong shape (a numpy broadcast traceback) and a GRF pushing down (the force of the foot
    on the plate) are one-line errors naming the trial."""
    trial = dataclasses.replace(_static_trial(0.15, 400.0), **change)
    with pytest.raises(DataError, match=r"^trial 'static': " + text):
        gait_inverse_dynamics(trial)


def test_a_heel_strike_outside_the_trial_is_refused():
    """A heel strike at 5 s in a 0.39 s trial (stride_pct had been extrapolated to 0-8 %)."""
    trial = _static_trial(0.15, 400.0)
    ev = dataclasses.replace(trial.events, heel_strike_times=np.array([0.05, 5.0]))
    with pytest.raises(DataError, match=r"heel strike at 5 s is outside the trial \(0-0.39 s\)"):
        gait_inverse_dynamics(dataclasses.replace(trial, events=ev))


@pytest.mark.parametrize(("cop_x", "plantar"), [(0.15, True), (-0.04, False)])
def test_static_sign_convention_hand_worked(cop_x, plantar):
    """Ankle moment by hand: moments on the foot about the ankle (x = 0) vanish,
    M_leg_on_foot + x_cop F - x_com m_f g = 0 (CCW), and the plantarflexor moment is
    -M_leg_on_foot = x_cop F - x_com m_f g.  Winter's foot CoM is half-way from the malleolus to
    met5; the model puts it on the (horizontal) heel-toe line at the same x: x_com = 0.06 m,
    m_f = 0.0145 * 60 kg. GRF under the toe (x = 0.15 m): 60 - 0.51 = 59.49 N·m plantarflexor;
    under the heel (x = -0.04 m): dorsiflexor (negative).

    Knee and hip (vertical leg and thigh, the CoMs of leg and thigh on x = 0): the CCW moment of
    the thigh on leg + foot about the knee is M_k = -x_cop F + x_com m_f g, an extensor moment;
    the moment of the pelvis on the thigh, M_h = M_k, is a flexor moment, so hip = -M_k.
    """
    force, mass = 400.0, 60.0
    res = gait_inverse_dynamics(_static_trial(cop_x, force, mass=mass))
    m_f = 0.0145 * mass
    x_com = 0.5 * 0.12
    ankle = cop_x * force - x_com * m_f * G
    knee = -cop_x * force + x_com * m_f * G
    hip = -knee
    np.testing.assert_allclose(res.ankle_Nm, ankle, atol=1e-6)
    np.testing.assert_allclose(res.knee_Nm, knee, atol=1e-6)
    np.testing.assert_allclose(res.hip_Nm, hip, atol=1e-6)
    np.testing.assert_allclose(res.support_Nm, hip + knee + ankle, atol=1e-6)
    assert (res.ankle_Nm > 0).all() == plantar
    if plantar:
        assert ankle == pytest.approx(59.4882, abs=1e-3)
    # reactions: leg on foot = -(GRF + foot weight); pelvis on thigh = -(GRF + leg weight)
    m_leg = mass * (0.0145 + 0.0465 + 0.100)
    np.testing.assert_allclose(res.reactions["ankle"].force, [[0.0, -force + m_f * G]] * 40,
                               atol=1e-6)
    np.testing.assert_allclose(res.reactions["hip"].force, [[0.0, -force + m_leg * G]] * 40,
                               atol=1e-6)
    # in the segment frames: foot u forward (horizontal here), thigh u down (compression +)
    np.testing.assert_allclose(res.reactions["ankle"].force_local[:, 0], 0.0, atol=1e-6)
    np.testing.assert_allclose(res.reactions["ankle"].force_local[:, 1], -force + m_f * G,
                               atol=1e-6)
    np.testing.assert_allclose(res.reactions["hip"].force_local[:, 0], force - m_leg * G,
                               atol=1e-6)
    # the posture is the reference one: anatomical angles 0, thigh vertical
    np.testing.assert_allclose(res.joint_angles.to_numpy(), 0.0, atol=1e-9)


# ----------------------------------------------------------------------- outputs
def test_default_run_writes_csv_and_png(tmp_path):
    res = run_default_gait(tmp_path)
    assert sorted(p.name for p in tmp_path.iterdir()) == [
        "joint_moments.csv", "joint_moments.png", "joint_moments_stride.csv"
    ]
    assert (tmp_path / "joint_moments.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    df = pd.read_csv(tmp_path / "joint_moments.csv")
    assert list(df.columns[:6]) == list(LEADING_COLUMNS)
    assert list(df.columns[:6]) == [
        "time_s", "stride_pct", "hip_Nm", "knee_Nm", "ankle_Nm", "support_Nm"
    ]
    assert len(df) == 106
    stride = df[(df.stride_pct >= 0) & (df.stride_pct <= 100)]
    assert len(stride) == 70  # Winter's frames 28..97
    assert np.isfinite(stride.to_numpy(float)).all()
    for j in ("hip", "knee", "ankle", "support"):
        np.testing.assert_allclose(df[f"{j}_Nm_per_kg"], df[f"{j}_Nm"] / 56.7, rtol=1e-8)
        np.testing.assert_allclose(df[f"{j}_Nm"], getattr(res, f"{j}_Nm"), rtol=1e-8, atol=1e-8)
    for j in ("hip", "knee", "ankle"):
        for c in ("Fx_N", "Fy_N", "Flong_N", "Ftrans_N"):
            assert f"{j}_{c}" in df.columns
    np.testing.assert_allclose(df.time_s, load_winter_trial().time)


def test_write_csv_is_atomic_and_overwrites(tmp_path, result):
    path = tmp_path / "out.csv"
    path.write_text("old")
    assert result.write_csv(path) == path
    assert [p.name for p in tmp_path.iterdir()] == ["out.csv"]  # no temporary left behind
    assert path.read_text().splitlines()[0].startswith(",".join(LEADING_COLUMNS) + ",")


def test_plot_returns_four_panels(tmp_path, result):
    fig = result.plot()
    assert len(fig.axes) == 4
    titles = [ax.get_title() for ax in fig.axes]
    assert any("support" in t for t in titles) and any("plantarflexor" in t for t in titles)
    out = result.plot(tmp_path / "m.png")
    assert (tmp_path / "m.png").stat().st_size > 10_000
    assert len(out.axes) == 4


# ----------------------------------------------------------------------- consistency and shape
def test_support_moment_and_normalisation(result):
    np.testing.assert_allclose(result.support_Nm, result.hip_Nm + result.knee_Nm + result.ankle_Nm)
    assert result.body_mass_kg == 56.7
    np.testing.assert_allclose(result.ankle_Nm_per_kg, result.ankle_Nm / 56.7)
    assert result.settings["max_position_residual"] < 1e-9


def test_stride_percent_from_the_events(result):
    pct = result.stride_pct
    assert pct[27] == pytest.approx(0.0) and pct[96] == pytest.approx(100.0)
    assert (pct[:27] < 0).all() and (pct[97:] > 100).all()
    assert (np.diff(pct) > 0).all()
    assert result.in_stride.sum() == 70
    # Winter's toe-off (his frame 70) at ~61 % of the stride
    assert 58.0 < result.toe_off_pct < 63.0


def test_published_shape_of_the_ankle_moment(result):
    """Winter (2009), natural-cadence walking: the plantarflexor moment peaks at ~1.3-1.6 N·m/kg
    near 45-55 % of the stride and is about zero in swing; the knee shows an extensor moment in
    early stance (~0.5-1 N·m/kg, loading response) and the hip an extensor moment at heel contact.
    This subject: ankle peak 1.56 N·m/kg at 48 %; knee 0.66 N·m/kg at 13 %."""
    pct = result.stride_pct
    inside = result.in_stride
    ankle = np.where(inside, result.ankle_Nm_per_kg, -np.inf)
    k = int(np.argmax(ankle))
    assert 1.2 < ankle[k] < 1.8
    assert 40.0 < pct[k] < 58.0
    swing = (pct > 66.0) & (pct <= 100.0)
    assert np.abs(result.ankle_Nm_per_kg[swing]).max() < 0.1
    early = (pct >= 3.0) & (pct <= 25.0)
    assert 0.4 < result.knee_Nm_per_kg[early].max() < 1.2
    assert result.hip_Nm_per_kg[(pct >= 0.0) & (pct <= 5.0)].max() > 0.3
    # the reaction at the ankle in mid-stance carries about body weight (compressive on the foot)
    mid = (pct > 20.0) & (pct < 40.0)
    assert (result.reactions["ankle"].force[mid, 1] < -300.0).all()


def test_swing_has_no_ground_force_and_finite_dummy_point(result, winter):
    swing = ~winter.contact
    assert swing.sum() > 40
    assert (result.grf[swing] == 0.0).all()
    assert np.isfinite(result.cop).all()
    np.testing.assert_allclose(result.cop[~swing], winter.cop[~swing])


# ----------------------------------------------------------------------- options and errors
@pytest.mark.parametrize("source", ["deleva", "default"])
def test_other_anthropometries_are_close_to_winter(source, result):
    res = gait_inverse_dynamics(anthropometry=source, sex="female", height=1.60)
    assert res.settings["anthropometry"] == source
    assert res.settings["sex"] == "female" and res.settings["height_m"] == 1.60
    inside = result.in_stride
    # the ankle in stance is dominated by the GRF: within a few % of the Winter table
    peak_w = result.ankle_Nm[inside].max()
    assert abs(res.ankle_Nm[inside].max() - peak_w) < 0.05 * peak_w
    # the height is not used (lengths are measured from the markers)
    other = gait_inverse_dynamics(anthropometry=source, sex="female", height=1.80)
    np.testing.assert_allclose(other.hip_Nm, res.hip_Nm)


def test_marker_names_mapping(winter, result):
    renamed = {f"R.{k}": v for k, v in winter.markers.items()}
    trial = GaitTrial(
        name="renamed", rate_hz=winter.rate_hz, time=winter.time, markers=renamed,
        grf=winter.grf, cop=winter.cop, free_moment=winter.free_moment,
        body_mass_kg=winter.body_mass_kg, events=winter.events,
    )
    res = gait_inverse_dynamics(trial, marker_names={r: f"R.{r}" for r in MARKER_ROLES})
    np.testing.assert_allclose(res.hip_Nm, result.hip_Nm, atol=1e-9)


def test_errors(winter):
    with pytest.raises(DataError, match="anthropometry"):
        gait_inverse_dynamics(anthropometry="dempster")
    with pytest.raises(DataError, match="sex"):
        gait_inverse_dynamics(sex="x")
    with pytest.raises(DataError, match="role"):
        gait_inverse_dynamics(marker_names={"pelvis": "rib"})
    no_mass = GaitTrial(
        name="nomass", rate_hz=winter.rate_hz, time=winter.time, markers=winter.markers,
        grf=winter.grf, cop=winter.cop, free_moment=winter.free_moment, body_mass_kg=None,
        events=winter.events,
    )
    with pytest.raises(DataError, match="body mass"):
        gait_inverse_dynamics(no_mass)
    gait_inverse_dynamics(no_mass, body_mass_kg=56.7)  # fine when given
    holes = {k: v.copy() for k, v in winter.markers.items()}
    holes["knee"][10] = np.nan
    gappy = GaitTrial(
        name="gappy", rate_hz=winter.rate_hz, time=winter.time, markers=holes, grf=winter.grf,
        cop=winter.cop, free_moment=winter.free_moment, body_mass_kg=56.7, events=winter.events,
    )
    with pytest.raises(DataError, match=r"'knee'.*frames \[10\]"):
        gait_inverse_dynamics(gappy)
    with pytest.raises(DataError, match="no marker 'met5'"):
        gait_inverse_dynamics(
            GaitTrial(
                name="nomet5", rate_hz=winter.rate_hz, time=winter.time,
                markers={k: v for k, v in winter.markers.items() if k != "met5"},
                grf=winter.grf, cop=winter.cop, free_moment=winter.free_moment,
                body_mass_kg=56.7, events=winter.events,
            )
        )


def test_fewer_than_two_heel_strikes_gives_nan_stride(caplog):
    trial = _static_trial(0.1, 300.0)
    one = GaitEvents(np.array([5]), np.array([], int), trial.time[[5]], np.array([]))
    t2 = GaitTrial(
        name="one", rate_hz=trial.rate_hz, time=trial.time, markers=trial.markers, grf=trial.grf,
        cop=trial.cop, free_moment=trial.free_moment, body_mass_kg=60.0, events=one,
    )
    with caplog.at_level(logging.WARNING, logger="fccf.gait.pipeline"):
        res = gait_inverse_dynamics(t2)
    assert np.isnan(res.stride_pct).all() and "heel strikes" in caplog.text
    assert math.isnan(res.toe_off_pct)
    assert np.isfinite(res.to_dataframe()["hip_Nm"]).all()


def test_left_side_trial_uses_the_left_leg(winter, result):
    from dataclasses import replace

    res = gait_inverse_dynamics(replace(winter, side="left"))
    assert res.model.segments == ["thigh_l", "leg_l", "foot_l"]
    assert res.reactions["ankle"].distal == "foot_l"
    np.testing.assert_allclose(res.ankle_Nm, result.ankle_Nm, atol=1e-9)


def test_residual_analysis_picks_a_cutoff_near_winters(result):
    """cutoff_hz="residual": Winter's residual method per marker (Winter 2009 §3.4.4.3) picks
    cut-offs near the 6 Hz Winter used for this trial (observed 5.0–6.6 Hz), and the ankle
    moment stays within 5 % of the 6 Hz result's peak."""
    res = gait_inverse_dynamics(cutoff_hz="residual")
    chosen = res.settings["cutoff_hz_by_marker"]
    assert set(chosen) == {"hip", "knee", "ankle", "heel", "toe", "met5"}
    assert all(3.0 < fc < 9.0 for fc in chosen.values()), chosen
    inside = res.in_stride
    peak = np.max(np.abs(result.ankle_Nm[inside]))
    assert np.max(np.abs(res.ankle_Nm[inside] - result.ankle_Nm[inside])) < 0.05 * peak
    with pytest.raises(DataError, match="cutoff_hz must be"):
        gait_inverse_dynamics(cutoff_hz="auto")


def test_per_stride_table(result):
    """Time-normalised to the stride: 101 rows 0–100 %; at 0 % and 100 % the values equal the
    heel-strike frames' (Winter's frames 28 and 97, 0-based 27 and 96, exactly at 0 and 100 %);
    support = hip + knee + ankle on the grid too."""
    tab = result.per_stride()
    assert len(tab) == 101 and tab["stride_pct"].iloc[[0, -1]].tolist() == [0.0, 100.0]
    k0, k1 = STRIDE[0], STRIDE[-1]
    assert result.stride_pct[k0] == pytest.approx(0.0, abs=1e-9)
    assert result.stride_pct[k1] == pytest.approx(100.0, abs=1e-9)
    assert tab["ankle_Nm"].iloc[0] == pytest.approx(result.ankle_Nm[k0], abs=1e-9)
    assert tab["ankle_Nm"].iloc[-1] == pytest.approx(result.ankle_Nm[k1], abs=1e-9)
    parts = tab[["hip_Nm", "knee_Nm", "ankle_Nm"]].sum(axis=1)
    np.testing.assert_allclose(tab["support_Nm"], parts, atol=1e-9)
    assert len(result.per_stride(step_pct=2.0)) == 51
