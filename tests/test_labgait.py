"""fccf.gait.lab: the lab pipeline on OpenSim's subject01 (static + walking markers, two plates).

Checks against independent numbers: ``segment_table`` for the subject (masses, CoM and radius-of-
gyration fractions applied to the marker lengths), the OpenSim API's inertial parameters of
the scaled model (``tests/data/opensim/leg_segments.csv``, written through OpenSim by
``benchmarks/opensim_reference.py``, not by the XML parser tested here), hand-worked plate
loads, and numpy's mean/SD. The comparison of the moments with OpenSim's inverse dynamics is in
``tests/test_labgait_subject01.py``.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from fccf.bodies.anthropometry import segment_table
from fccf.exceptions import DataError
from fccf.gait.lab import (
    LegResult,
    foot_loads,
    lab_gait_inverse_dynamics,
    segment_parameters_from_osim,
)
from fccf.gait.pipeline import LEADING_COLUMNS
from fccf.motion.io import ForcePlateData, read_grf_mot, read_trc
from fccf.motion.strides import Contact

DATA = Path(__file__).resolve().parents[1] / "src" / "fccf" / "data" / "opensim_gait10dof18musc"
FIX = Path(__file__).resolve().parent / "data" / "opensim"
STATIC, WALK, GRF = (DATA / f for f in ("subject01_static.trc", "subject01_walk.trc",
                                        "subject01_walk_grf.mot"))
OSIM = DATA / "subject01_scaled.osim"
SUBJECT = {"sex": "male", "height_m": 1.80, "mass_kg": 72.6}  # 72.6 kg: the scaled model's mass


@pytest.fixture(scope="module")
def run():
    return lab_gait_inverse_dynamics(STATIC, WALK, GRF, **SUBJECT)


# ---------------------------------------------------------------------- segment parameters
@pytest.mark.parametrize("age_group", ["child", "adult", "elderly"])
def test_segment_parameters_are_the_subjects_table(age_group):
    """Each leg's masses equal ``segment_table(sex, age_group, height, mass)``; CoM and inertia
    are that table's CoM and radius-of-gyration fractions applied to the segment lengths measured
    from the joint centres (thigh = mean |knee − hip|, leg = mean |ankle − knee|, filtered)."""
    r = lab_gait_inverse_dynamics(STATIC, WALK, GRF, age_group=age_group, **SUBJECT)
    ref = segment_table(sex="male", age_group=age_group, height=1.80, mass=72.6,
                        source="default")
    for leg in r.legs.values():
        tab = leg.gait.table
        mk = leg.gait.markers_filtered
        lengths = {
            "thigh": np.mean(np.linalg.norm(mk["knee"] - mk["hip"], axis=1)),
            "leg": np.mean(np.linalg.norm(mk["ankle"] - mk["knee"], axis=1)),
        }
        for seg in ("thigh", "leg", "foot"):
            assert tab.loc[seg, "mass_kg"] == pytest.approx(ref.loc[seg, "mass_kg"], rel=1e-12)
        for seg, length in lengths.items():
            assert tab.loc[seg, "length_m"] == pytest.approx(length, rel=1e-12)
            m = ref.loc[seg, "mass_kg"]
            assert tab.loc[seg, "inertia_kgm2"] == pytest.approx(
                m * (ref.loc[seg, "rg_fraction"] * length) ** 2, rel=1e-12)
            assert tab.loc[seg, "com_from_proximal_m"] == pytest.approx(
                ref.loc[seg, "com_fraction"] * length, rel=1e-12)
        assert leg.gait.settings["age_group"] == age_group
    assert r.settings["age_group"] == age_group


def test_child_and_adult_tables_differ():
    """The age group is not ignored: a 12-year-old's thigh mass fraction (Jensen 1986) is not the
    adult's, and the leg model uses it."""
    child = segment_table(sex="male", age_group="child", height=1.8, mass=72.6)
    adult = segment_table(sex="male", age_group="adult", height=1.8, mass=72.6)
    assert abs(child.loc["thigh", "mass_kg"] - adult.loc["thigh", "mass_kg"]) > 0.1


def test_segment_parameters_from_osim_match_opensim_api():
    """The XML parse gives the masses, Izz and CoMs that OpenSim's own API reports for the scaled
    model (fixture of benchmarks/opensim_reference.py): thigh/leg CoM along −y, foot combined
    (talus + calcn + toes) with its CoM at the same distance from the ankle."""
    api = pd.read_csv(FIX / "leg_segments.csv", index_col="segment")
    ours = segment_parameters_from_osim(OSIM, side="right")
    for seg in ("thigh", "leg", "foot"):
        assert ours.loc[seg, "mass_kg"] == pytest.approx(api.loc[seg, "mass_kg"], rel=1e-9)
        assert ours.loc[seg, "inertia_kgm2"] == pytest.approx(api.loc[seg, "izz_kgm2"], rel=1e-6)
    for seg in ("thigh", "leg"):
        assert ours.loc[seg, "com_from_proximal_m"] == pytest.approx(-api.loc[seg, "com_y_m"])
    r_ours = np.hypot(ours.loc["foot", "com_d_m"], ours.loc["foot", "com_n_m"])
    r_api = np.hypot(api.loc["foot", "com_x_m"], api.loc["foot", "com_y_m"])
    assert r_ours == pytest.approx(r_api, rel=1e-6)
    left = segment_parameters_from_osim(OSIM, side="left")
    assert left.loc["foot", "mass_kg"] == pytest.approx(ours.loc["foot", "mass_kg"])


def test_osim_parameters_reach_the_leg_models():
    r = lab_gait_inverse_dynamics(STATIC, WALK, GRF, segment_parameters=OSIM, **SUBJECT)
    for side in ("right", "left"):
        osim = segment_parameters_from_osim(OSIM, side=side)
        tab = r.segment_table[side]
        for seg in ("thigh", "leg", "foot"):
            assert tab.loc[seg, "mass_kg"] == osim.loc[seg, "mass_kg"]
            assert tab.loc[seg, "inertia_kgm2"] == osim.loc[seg, "inertia_kgm2"]
        dn = r.legs[side].gait.settings["foot_com_source_dn_m"]  # the foot's "com" landmark
        assert dn == (osim.loc["foot", "com_d_m"], osim.loc["foot", "com_n_m"])
    assert r.settings["anthropometry"] == "segment_parameters"


# ---------------------------------------------------------------------- plates, strides, files
def test_plates_strides_and_files(run, tmp_path):
    """subject01: one clean stride per foot, from the plate heel strikes (docs/jointcentres.md:
    right 0.6183 → 1.8533 s, left 1.2467 → 2.4600 s); stride_pct 0 → 100 inside it, NaN
    outside; files per side with today's leading columns."""
    right, left = run.legs["right"], run.legs["left"]
    assert [(s.start_s, s.end_s) for s in right.strides] == [(0.6183, 1.8533)]
    assert [(s.start_s, s.end_s) for s in left.strides] == [(1.2467, 2.46)]
    t = right.gait.time_s
    inside = (t >= 0.6183) & (t <= 1.8533)
    np.testing.assert_allclose(right.stride_pct[inside], 100 * (t[inside] - 0.6183) / 1.235)
    assert np.isnan(right.stride_pct[~inside]).all()
    assert (right.status[inside] == "stride").all() and (right.status[~inside] == "outside").all()
    # the right foot's load is the unprefixed plate's (assigned by the CoP) at the marker times
    assert {c.plate for c in run.contacts if c.foot == "right"} == {""}
    paths = run.write(tmp_path)
    names = sorted(p.name for p in paths)
    assert "joint_moments_right.csv" in names and "joint_moments_left_mean_sd.csv" in names
    df = pd.read_csv(tmp_path / "joint_moments_left.csv")
    assert tuple(df.columns[: len(LEADING_COLUMNS)]) == LEADING_COLUMNS
    assert len(df) == 151


def test_single_side_writes_joint_moments_csv(tmp_path):
    r = lab_gait_inverse_dynamics(STATIC, WALK, GRF, side="left", **SUBJECT)
    assert list(r.legs) == ["left"]
    names = {p.name for p in r.write(tmp_path)}
    assert names == {"joint_moments.csv", "joint_moments_strides.csv",
                     "joint_moments_mean_sd.csv", "joint_moments.png", "labgait.json"}
    import json

    summary = json.loads((tmp_path / "labgait.json").read_text())
    assert summary["settings"]["age_group"] == "adult"
    assert summary["strides"]["left"][0]["start_s"] == 1.2467
    rows = {row["segment"]: row for row in summary["segment_table"]["left"]}
    assert rows["thigh"]["mass_kg"] == pytest.approx(r.segment_table["left"].loc["thigh",
                                                                                 "mass_kg"])


def test_plot_shows_each_stride_and_the_mean(run):
    """Each panel: one thin line per stride and the mean line, whose data are mean_sd()'s
    divided by the body mass (N·m/kg)."""
    leg = run.legs["right"]
    fig = leg.plot()
    ms = leg.mean_sd()
    for ax, name in zip(fig.axes, ("hip_Nm", "knee_Nm", "ankle_Nm", "support_Nm"), strict=True):
        lines = [ln for ln in ax.get_lines() if ln.get_label() == "mean"]
        assert len(lines) == 1
        np.testing.assert_allclose(lines[0].get_ydata(), ms[f"{name}_mean"] / 72.6)
        assert len(ax.get_lines()) == len(leg.strides) + 2  # strides, mean, zero line


def test_per_stride_and_mean_sd_by_hand(run):
    """Per stride: the moment at 0 % is the moment interpolated at the heel-strike time; with two
    strides (the same leg's stride and a copy shifted by 0.2 s, inside the trial) the mean and
    SD equal numpy's over the two per-stride tables (ddof 1); with one stride SD is NaN."""
    leg = run.legs["right"]
    table = leg.per_stride()[0]
    assert table["hip_Nm"].iloc[0] == pytest.approx(
        np.interp(0.6183, leg.gait.time_s, leg.gait.hip_Nm))
    assert np.isnan(leg.mean_sd()["knee_Nm_sd"]).all()
    s0 = leg.strides[0]
    s1 = dataclasses.replace(s0, start_s=s0.start_s + 0.2, end_s=s0.end_s + 0.2)
    two = LegResult(side="right", gait=leg.gait, strides=[s0, s1], excluded=[],
                    stride=leg.stride, stride_pct=leg.stride_pct, load=leg.load)
    a, b = (t["ankle_Nm"].to_numpy() for t in two.per_stride())
    ms = two.mean_sd()
    np.testing.assert_allclose(ms["ankle_Nm_mean"], (a + b) / 2)
    np.testing.assert_allclose(ms["ankle_Nm_sd"], np.abs(a - b) / np.sqrt(2))
    assert (ms["n_strides"] == 2).all()


def _plate(t, fx, fy, px, py, tz, prefix=""):
    n = len(t)
    return ForcePlateData(
        time=t, force=np.column_stack([fx, fy, np.zeros(n)]),
        cop=np.column_stack([px, py, np.zeros(n)]),
        torque=np.column_stack([np.zeros(n), np.zeros(n), tz]), plate=prefix, source="hand")


def test_foot_loads_hand_worked():
    """Two plates under the right foot at once, constant loads (drawn, x forward, y up):

        plate '' : F = (10, 600) N at p = (0.30, 0.00) m, free torque 2 N·m
        plate '1_': F = (-5, 200) N at p = (0.55, 0.01) m, free torque 0

    Sum F = (5, 800) N; moment about the origin
    M = (0.30·600 − 0·10 + 2) + (0.55·200 − 0.01·(−5) + 0) = 182 + 110.05 = 292.05 N·m.
    Same rate for plates and markers, no filters: the values come through unchanged."""
    t = np.linspace(0.0, 1.0, 101)
    one = np.ones_like(t)
    p0 = _plate(t, 10 * one, 600 * one, 0.30 * one, 0 * one, 2 * one)
    p1 = _plate(t, -5 * one, 200 * one, 0.55 * one, 0.01 * one, 0 * one, "1_")
    contacts = [Contact(plate=p, foot="right", start=0, end=100, start_s=0.0, end_s=1.0,
                        starts_inside=False, ends_inside=False, distance_m={})
                for p in ("", "1_")]
    loads = foot_loads([p0, p1], contacts, t, antialias_hz=None)
    np.testing.assert_allclose(loads["right"].force, np.tile([5.0, 800.0], (101, 1)))
    np.testing.assert_allclose(loads["right"].moment_origin, 292.05)
    np.testing.assert_allclose(loads["right"].cop, np.tile([0.30, 0.0], (101, 1)))  # larger Fy
    assert not loads["left"].contact.any()


# ---------------------------------------------------------------------- bad input
def test_cluster_with_two_visible_markers_is_named():
    walk = read_trc(WALK)
    pos = dict(walk.positions)
    for m in ("R.Thigh.Front", "R.Thigh.Rear"):
        x = pos[m].copy()
        x[50:53] = np.nan
        pos[m] = x
    walk = dataclasses.replace(walk, positions=pos)
    with pytest.raises(DataError, match=r"thigh_r.*fewer than 3 visible.*50, 51, 52"):
        lab_gait_inverse_dynamics(STATIC, walk, GRF, **SUBJECT)


def _plates():
    return [read_grf_mot(GRF, plate=p) for p in ("", "1_")]


def test_plate_touched_by_both_feet_is_an_error():
    """The right plate's CoP, in the second half of its mid-trial contact, moved under the left
    foot (its heel–toe midpoint): the nearest foot changes within one contact."""
    plates = _plates()
    p = plates[0]
    walk = read_trc(WALK).to_metres()
    t = p.time
    loaded = np.flatnonzero((p.force[:, 1] >= 20) & (t > 0.6) & (t < 1.45))
    half = loaded[len(loaded) // 2:]
    mid = 0.5 * (walk.positions["L.Heel"] + walk.positions["L.Toe.Tip"])
    cop = p.cop.copy()
    for k in (0, 2):
        cop[half, k] = np.interp(t[half], walk.time, mid[:, k])
    plates[0] = dataclasses.replace(p, cop=cop)
    with pytest.raises(DataError, match="touched by both feet"):
        lab_gait_inverse_dynamics(STATIC, WALK, plates, **SUBJECT)


def test_nan_in_force_channels_is_named():
    plates = _plates()
    f = plates[1].force.copy()
    f[700:705, 1] = np.nan
    plates[1] = dataclasses.replace(plates[1], force=f)
    with pytest.raises(DataError, match=r"plate '1_'.*NaN force in 5 sample.*from 700"):
        lab_gait_inverse_dynamics(STATIC, WALK, plates, **SUBJECT)


def test_nan_cop_while_loaded_is_named():
    plates = _plates()
    cop = plates[0].cop.copy()
    cop[500, 0] = np.nan  # t = 0.833 s: right foot on the plate
    plates[0] = dataclasses.replace(plates[0], cop=cop)
    with pytest.raises(DataError, match=r"plate ''.*NaN centre of pressure.*from 500"):
        lab_gait_inverse_dynamics(STATIC, WALK, plates, **SUBJECT)


def test_leg_without_a_plate_stride_is_an_error():
    """Only the left plate given: the right foot's strides (from markers) have no force data,
    so no moments are reported for it — an error, not a 'complete' run."""
    with pytest.raises(DataError, match="no clean stride of the right foot"):
        lab_gait_inverse_dynamics(STATIC, WALK, _plates()[1:], **SUBJECT)


def test_bad_choices_are_named():
    with pytest.raises(DataError, match="side"):
        lab_gait_inverse_dynamics(STATIC, WALK, GRF, side="middle", **SUBJECT)
    with pytest.raises(DataError, match="age group"):
        lab_gait_inverse_dynamics(STATIC, WALK, GRF, age_group="teen", **SUBJECT)
    with pytest.raises(DataError, match=r"joint_centres\['hip_r'\]"):
        lab_gait_inverse_dynamics(STATIC, WALK, GRF, joint_centres={"hip_r": np.zeros((3, 3))},
                                  **SUBJECT)
    with pytest.raises(DataError, match="no marker 'nope' .*the model's markers on the right "
                       "foot: R.Heel, R.Midfoot.Sup, R.Midfoot.Lat, R.Toe.Lat, R.Toe.Med, "
                       r"R.Toe.Tip\)$"):
        segment_parameters_from_osim(DATA / "subject01_scaled.osim", side="right",
                                     heel_marker="nope")


def _lab_labels(tmp_path: Path, model_markers: str = "") -> tuple[Path, Path, Path]:
    """subject01's trials with the heel and toe labelled RHEE, RTOE, LHEE, LTOE (not the
    model's names) and the shipped marker set so relabelled (plus ``model_markers``, TOML)."""
    ren = {"R.Heel": "RHEE", "R.Toe.Tip": "RTOE", "L.Heel": "LHEE", "L.Toe.Tip": "LTOE"}
    out = []
    for src in (STATIC, WALK):
        lines = src.read_text().splitlines()
        lines[3] = "\t".join(ren.get(c, c) for c in lines[3].split("\t"))
        out.append(tmp_path / src.name)
        out[-1].write_text("\n".join(lines) + "\n")
    text = (DATA.parent / "markersets" / "opensim_gait10dof18musc.toml").read_text()
    text = text.replace('name = "opensim_gait10dof18musc"', 'name = "lab"')
    for a, b in ren.items():
        text = text.replace(f'"{a}"', f'"{b}"')
    out.append(tmp_path / "lab.toml")
    out[-1].write_text(text + "\n" + model_markers)
    return out[0], out[1], out[2]


_MODEL_FEET = ('[model_markers]\nheel_r = "R.Heel"\ntoe_r = "R.Toe.Tip"\nheel_l = "L.Heel"\n'
               'toe_l = "L.Toe.Tip"\n')


def test_lab_heel_and_toe_labels_that_are_not_the_models_names(tmp_path):
    """The .osim segment parameters' foot frame is the model's heel → toe line: a lab whose
    heel/toe labels are not the model's marker names is told, in one line, the marker set, the
    role, the label, the model and its markers on that foot, and the ``[model_markers]`` entry
    to give (it had been "subject01_scaled.osim: no marker 'RHEE'"); with it, the moments are
    those of the model's own labels, to the bit."""
    static, walk, ms = _lab_labels(tmp_path)
    with pytest.raises(DataError) as exc:
        lab_gait_inverse_dynamics(static, walk, GRF, marker_set=ms,
                                  segment_parameters=OSIM, **SUBJECT)
    assert str(exc.value) == (
        f"marker set 'lab': the heel_r label 'RHEE' is no marker of {OSIM} (the right foot "
        "frame of the .osim segment parameters; its markers on that foot: R.Heel, "
        "R.Midfoot.Sup, R.Midfoot.Lat, R.Toe.Lat, R.Toe.Med, R.Toe.Tip): give the model's name "
        'in the marker set, [model_markers] heel_r = "R.Heel"')
    # (the IK, which runs first, says which model markers it could not pair: RHEE beside R.Heel)
    with pytest.raises(DataError, match=r"^marker set 'lab': the heel_r label 'RHEE' is no "
                       rf"marker of {OSIM} \(the right foot of foot_markers='model'; its "), \
            pytest.warns(UserWarning, match=r"trial labels close to them: 'RHEE' \(model "
                                            r"'R.Heel'\), 'LHEE' \(model 'L.Heel'\)"):
        lab_gait_inverse_dynamics(static, walk, GRF, marker_set=ms, kinematics="model_ik",
                                  model=OSIM, foot_markers="model", **SUBJECT)
    static, walk, ms = _lab_labels(tmp_path, '[model_markers]\nheel_r = "R.Hel"\n')
    with pytest.raises(DataError, match=r"^marker set 'lab': \[model_markers\] heel_r = "
                       f"'R.Hel' is no marker of {OSIM} "):
        lab_gait_inverse_dynamics(static, walk, GRF, marker_set=ms,
                                  segment_parameters=OSIM, **SUBJECT)
    static, walk, ms = _lab_labels(tmp_path, _MODEL_FEET)
    got = lab_gait_inverse_dynamics(static, walk, GRF, marker_set=ms, segment_parameters=OSIM,
                                    **SUBJECT)
    ref = lab_gait_inverse_dynamics(STATIC, WALK, GRF, segment_parameters=OSIM, **SUBJECT)
    for side in ("right", "left"):
        pd.testing.assert_frame_equal(got.segment_table[side], ref.segment_table[side])
        for j in ("hip_Nm", "knee_Nm", "ankle_Nm"):
            np.testing.assert_array_equal(getattr(got.legs[side].gait, j),
                                          getattr(ref.legs[side].gait, j), err_msg=j)


def test_model_markers_table_is_checked(tmp_path):
    from fccf.motion.markersets import load_marker_set

    path = tmp_path / "ms.toml"
    path.write_text('base = "plugin_gait_lower"\n[model_markers]\nheel_r = "R.Heel"\n')
    ms = load_marker_set(path)
    assert ms.model_marker("heel_r") == "R.Heel" and ms.model_marker("toe_r") == "RTOE"
    assert ms.model_marker("psis_r") == "RPSI" and ms.model_marker("thigh_wand_r") == "RTHI"
    for text, message in (('heel_x = "R.Heel"', r"\[model_markers\]: unknown role\(s\) "
                                                r"\['heel_x'\]"),
                          ("heel_r = 3", r"\[model_markers\] heel_r: the model's marker name")):
        path.write_text(f'base = "plugin_gait_lower"\n[model_markers]\n{text}\n')
        with pytest.raises(DataError, match=f"^{path}: {message}"):
            load_marker_set(path)


@pytest.mark.parametrize(
    ("freq", "kwargs", "gain"),
    [
        # the markers' cut-off on the force (Kristianslund et al. 2012): a 2nd-order Butterworth
        # run forward and backward without the dual-pass correction has |H|² = 1/2 at f = fc
        (6.0, {"grf_cutoff_hz": 6.0}, 0.5),
        # the anti-alias filter before 600 Hz -> 60 Hz, -3 dB at 24 Hz (fccf.motion.signal.resample:
        # dual-pass corrected, design tan(π fd/fs) = tan(π·24/600) / C, C = (√2 − 1)^(1/4)): at
        # 50 Hz (above the markers' 30 Hz Nyquist) 1 / (1 + (tan(π·50/600) C / tan(π·24/600))^4)
        # = 0.107
        (50.0, {"antialias_hz": 24.0},
         1.0 / (1.0 + (np.tan(np.pi * 50 / 600) * (np.sqrt(2) - 1) ** 0.25
                       / np.tan(np.pi * 24 / 600)) ** 4)),
    ],
)
def test_grf_filters_have_the_butterworth_gain(freq, kwargs, gain):
    """Vertical force 700 + 100 sin(2π f t) N on one plate at 600 Hz for 4 s; the foot load at
    the marker times (every 10th sample, 60 Hz) keeps the mean and has the sine's amplitude
    times the closed-form zero-lag Butterworth gain (checked away from the ends)."""
    t = np.arange(2401) / 600.0
    one = np.ones_like(t)
    fy = 700.0 + 100.0 * np.sin(2 * np.pi * freq * t)
    plate = _plate(t, 0 * one, fy, 0.3 * one, 0 * one, 0 * one)
    contact = Contact(plate="", foot="left", start=0, end=2400, start_s=0.0, end_s=4.0,
                      starts_inside=False, ends_inside=False, distance_m={})
    # marker times at 60 Hz, offset so that they do not fall on the sine's zeros only
    t_m = np.arange(1.0, 3.0, 1.0 / 60.0) + 0.25 / freq
    load = foot_loads([plate], [contact], t_m, **{"antialias_hz": None, **kwargs})["left"]
    expected = 700.0 + 100.0 * gain * np.sin(2 * np.pi * freq * t_m)
    np.testing.assert_allclose(load.force[:, 1], expected, atol=0.5)
    np.testing.assert_allclose(load.moment_origin, 0.3 * load.force[:, 1], rtol=1e-12)


def test_static_trial_with_other_markers_is_named():
    """The static trial's thigh markers swapped (R.Thigh.Front <-> R.Thigh.Rear, a labelling
    mistake). The thigh triangle is nearly equilateral (121-127 mm sides), so the cluster still
    fits (median residual 3.5 mm, below the 10 mm check), but the knee centre lands 204 mm off
    the right thigh (hip -> knee) is 28 mm shorter than in the static trial (the leg 137 mm
    longer): an error naming the segment and both lengths, not a run."""
    static = read_trc(STATIC)
    pos = dict(static.positions)
    pos["R.Thigh.Front"], pos["R.Thigh.Rear"] = pos["R.Thigh.Rear"], pos["R.Thigh.Front"]
    static = dataclasses.replace(static, positions=pos)
    with pytest.raises(DataError, match=r"right thigh \(hip -> knee centre\) is 425 mm.*but 453"):
        lab_gait_inverse_dynamics(static, WALK, GRF, **SUBJECT)


def test_bad_segment_parameters_are_named():
    params = segment_parameters_from_osim(OSIM, side="left")
    with pytest.raises(DataError, match="no column 'com_d_m'"):
        lab_gait_inverse_dynamics(STATIC, WALK, GRF, side="left", **SUBJECT,
                                  segment_parameters={"left": params.drop(columns="com_d_m")})
    bad = params.copy()
    bad.loc["leg", "mass_kg"] = -1.0
    with pytest.raises(DataError, match="leg mass_kg = -1.0 must be finite and > 0"):
        lab_gait_inverse_dynamics(STATIC, WALK, GRF, side="left", **SUBJECT,
                                  segment_parameters={"left": bad})


def test_a_pelvis_without_asis_is_judged_by_the_toes(tmp_path):
    """A marker set whose pelvis is the sacrum alone (its heading cannot be judged) on the
    trial turned 180° about the vertical, posed by an IK file: the toes behind the heels along
    forward say the walk goes the other way, before the IK file is read (a file that does not
    exist here); the walk as recorded passes the check and fails on that file."""
    from fccf.motion.markersets import load_marker_set

    ms = load_marker_set("opensim_gait10dof18musc")
    ms = dataclasses.replace(ms, name="sacrum_only", markers={
        k: v for k, v in ms.markers.items() if k not in ("asis_r", "asis_l")})
    walk = read_trc(WALK)
    turned = dataclasses.replace(walk, positions={
        k: v * np.array([-1.0, 1.0, -1.0]) for k, v in walk.positions.items()})
    kw = dict(marker_set=ms, kinematics="ik_mot", model=OSIM, ik_mot=tmp_path / "none.mot",
              **SUBJECT)
    with pytest.raises(DataError) as err:
        lab_gait_inverse_dynamics(None, turned, GRF, **kw)
    assert str(err.value) == (
        f"{WALK}: the toe markers are behind the heels along forward = 'X' (medians over the "
        "frames: 'R.Toe.Tip' 0.277 m behind 'R.Heel', 'L.Toe.Tip' 0.273 m behind 'L.Heel'): the "
        "subject walks the other way (forward = \"-X\"), or marker set 'sacrum_only' has the "
        "heel and toe markers swapped")
    with pytest.raises(DataError, match="none.mot"):
        lab_gait_inverse_dynamics(None, walk, GRF, **kw)


def test_a_grf_file_that_writes_the_side_inside_its_column_names(tmp_path):
    """``ground_force_r_vx, ..., ground_force_r_px, ..., ground_torque_r_x`` (the plate written
    inside the name, not as a prefix): the file had been refused ("no force plate columns").
    subject01's GRF with its two plates' columns renamed so (``""`` → ``r``, ``1_`` → ``l``)
    gives the same plates, as ``read_grf_mot(plate="r_")``, and the same moments, to the bit."""
    import re

    from fccf.motion.io import grf_plates, read_mot, write_sto

    table = read_mot(GRF)

    def renamed(c: str) -> str:
        m = re.fullmatch(r"(1_)?ground_(force|torque)_([a-z]+)", c)
        if not m:
            return c
        side = "l" if m.group(1) else "r"
        return f"ground_{m.group(2)}_{side}_{m.group(3)}"

    other = table.rename(columns=renamed)
    assert "ground_force_r_vx" in other.columns and "ground_torque_l_z" in other.columns
    path = tmp_path / "grf_infix.mot"
    write_sto(path, other, name="grf")
    assert grf_plates(list(read_mot(path).columns)) == ["r_", "l_"]
    for ours, theirs in (("r_", 0), ("l_", "1_")):
        a, b = read_grf_mot(path, plate=ours), read_grf_mot(GRF, plate=theirs)
        for f in ("time", "force", "cop", "torque"):
            np.testing.assert_array_equal(getattr(a, f), getattr(b, f), err_msg=f)
    with pytest.raises(DataError, match=r"plates present \(column prefixes\): 'l_', 'r_'"):
        read_grf_mot(path, plate="2_")
    got = lab_gait_inverse_dynamics(STATIC, WALK, path, **SUBJECT)
    ref = lab_gait_inverse_dynamics(STATIC, WALK, GRF, **SUBJECT)
    for side in ("right", "left"):
        for j in ("hip_Nm", "knee_Nm", "ankle_Nm"):
            np.testing.assert_array_equal(getattr(got.legs[side].gait, j),
                                          getattr(ref.legs[side].gait, j), err_msg=j)


def _grf_in(tmp_path: Path, factor: float, header: str | None) -> Path:
    """subject01's GRF with its points and torques multiplied by ``factor`` (1000: mm and
    N·mm), and a ``header`` line (e.g. ``units=mm``) before ``endheader``."""
    from fccf.motion.io import read_mot, write_sto

    table = read_mot(GRF)
    for c in table.columns:
        if "_force_p" in c or "_torque_" in c:
            table[c] = table[c] * factor
    path = write_sto(tmp_path / "grf_units.mot", table, name="grf")
    if header is not None:
        text = path.read_text().replace("endheader", f"{header}\nendheader", 1)
        path.write_text(text)
    return path


@pytest.mark.parametrize("header", ["units=mm", "Units=millimeters", "UNITS = MM"])
def test_a_grf_in_millimetres_is_read_by_its_units_header(tmp_path, header):
    """subject01's GRF written in mm (points ×1000, free torques in N·mm) with a header
    ``units=`` line: the plates are the shipped file's to rounding (×1000 then ×0.001: one
    ulp), and so are the moments; the file read without its header is refused (below)."""
    from fccf.motion.io import read_grf_plates

    path = _grf_in(tmp_path, 1000.0, header)
    mm = read_grf_plates(path)
    assert [p.plate for p in mm] == ["", "1_"]
    for got, plate in zip(mm, ("", "1_"), strict=True):
        ref = read_grf_mot(GRF, plate=plate)
        np.testing.assert_array_equal(got.force, ref.force)
        np.testing.assert_allclose(got.cop, ref.cop, rtol=4e-16, atol=0)
        np.testing.assert_allclose(got.torque, ref.torque, rtol=4e-16, atol=0)
    got = lab_gait_inverse_dynamics(STATIC, WALK, path, **SUBJECT)
    ref = lab_gait_inverse_dynamics(STATIC, WALK, GRF, **SUBJECT)
    for side in ("right", "left"):
        for j in ("hip_Nm", "knee_Nm", "ankle_Nm"):
            np.testing.assert_allclose(getattr(got.legs[side].gait, j),
                                       getattr(ref.legs[side].gait, j), rtol=1e-12,
                                       atol=1e-9, err_msg=j)


def test_a_grf_in_millimetres_without_its_unit_is_refused(tmp_path):
    """The same file without a ``units=`` line is read in m (OpenSim's convention): its centre
    of pressure lies hundreds of metres from the origin (the right plate's px: its median
    |px| over the loaded frames, ×1000). Refused in one line naming the plate, the column, the
    distance and the unit it looks like (the run had failed later: "no foot within 100 mm of
    the centre of pressure", at 339883 mm); ``units="mm"`` reads it; an unknown declared unit
    lists the known ones."""
    from fccf.motion.io import read_grf_plates, read_mot

    path = _grf_in(tmp_path, 1000.0, None)
    t = read_mot(GRF)
    loaded = np.linalg.norm(t[["ground_force_vx", "ground_force_vy", "ground_force_vz"]]
                            .to_numpy(), axis=1) > 50.0
    px = float(np.median(np.abs(t["ground_force_px"].to_numpy()[loaded]))) * 1000.0
    assert px > 20.0  # (hundreds of metres)
    with pytest.raises(DataError) as info:
        read_grf_plates(path)
    msg = str(info.value)
    assert "\n" not in msg and "plate '': centre of pressure ground_force_px" in msg
    assert f"{px:.4g} m from the origin" in msg
    assert "looks to be in 'mm'" in msg and "header line 'units=mm'" in msg
    np.testing.assert_allclose(read_grf_mot(path, units="mm").cop,
                               read_grf_mot(GRF).cop, rtol=4e-16, atol=0)
    bad = _grf_in(tmp_path, 1.0, "units=furlongs")
    with pytest.raises(DataError, match=r"unknown length unit header units='furlongs' "
                                        r"\(known: m, cm, mm, in, meters"):
        read_grf_mot(bad)


def test_a_subject_mass_that_is_not_the_models_is_a_warning():
    """Segments from subject01's scaled .osim, whose bodies weigh 72.6 kg together (its
    <mass> entries summed here from the XML): [subject] mass_kg 36.3 (half) is a warning naming
    both masses, since the GRF per body weight and the moments per kg are divided by it while
    the moments come from the model's masses (unchanged: the same N·m as with 72.6 kg); 72.6
    and 75 (3 % off, within 5 %) are not."""
    import warnings
    import xml.etree.ElementTree as ET

    total = sum(float(b.findtext("mass")) for b in ET.parse(OSIM).iter("Body")
                if b.findtext("mass") is not None)
    assert total == pytest.approx(72.6, abs=1e-9)
    with warnings.catch_warnings():
        warnings.simplefilter("error", UserWarning)
        ref = lab_gait_inverse_dynamics(STATIC, WALK, GRF, segment_parameters=OSIM, **SUBJECT)
        lab_gait_inverse_dynamics(STATIC, WALK, GRF, segment_parameters=OSIM,
                                  **{**SUBJECT, "mass_kg": 75.0})
    with pytest.warns(UserWarning, match=r"\[subject\] mass_kg 36\.3 kg is not the total mass "
                                         r"of .*subject01_scaled\.osim, 72\.6 kg, whose segments"):
        half = lab_gait_inverse_dynamics(STATIC, WALK, GRF, segment_parameters=OSIM,
                                         **{**SUBJECT, "mass_kg": 36.3})
    np.testing.assert_array_equal(half.legs["right"].gait.ankle_Nm, ref.legs["right"].gait.ankle_Nm)
