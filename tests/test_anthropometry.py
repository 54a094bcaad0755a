"""Tests of :mod:`fccf.bodies.anthropometry`.

Expected numbers are typed in from the printed sources (the paper's Table 1, de Leva 1996,
Plagenhoef et al. 1983 via Hall 2012, Winter 2009 Table 4.1, Jensen, Pavol et al.) or derived by
hand in the docstrings; they are not read from the package's data files.
"""

from __future__ import annotations

import math
from importlib import resources

import pytest
from paper_table1 import TABLE1

from fccf.bodies import anthropometry as an
from fccf.exceptions import AnthropometryError, FccfError

# Paper, Table 1 (values in tests/paper_table1.py), as printed: the source codes of SL/BH, SW/BW,
# proximal CoM/SL and RoG/SL ("EST" where none is printed).
TABLE1_CODES = {
    "head": ("DL", "H", "DL", "DL"),
    "thorax_abdomen": ("DL", "W", "W", "EST"),
    "pelvis": ("DL", "H", "W", "DL"),
}
LIMBS = ("upper_arm", "forearm", "hand", "thigh", "leg", "foot")
ALL_COMBOS = [
    (sex, age, src)
    for sex in ("female", "male")
    for age in ("child", "adult", "elderly")
    for src in ("default", "deleva", "winter")
]


def _table(**kw):
    args = {"sex": "female", "age_group": "adult", "height": 1.63, "mass": 54.0}
    args.update(kw)
    return an.segment_table(**args)


# ----------------------------------------------------------------------------------------------
# the paper's Table 1
# ----------------------------------------------------------------------------------------------
@pytest.mark.parametrize("segment", list(TABLE1))
def test_reproduces_paper_table1_adult_female(segment):
    """Default adult female = the paper's Table 1, value for value, with its source codes."""
    t = _table(normalize_mass=False)
    sl, sw, com, rog = TABLE1[segment]
    row = t.loc[segment]
    assert row["length_fraction"] == pytest.approx(sl, abs=1e-12)
    assert row["mass_fraction_raw"] == pytest.approx(sw, abs=1e-12)
    assert row["mass_fraction"] == pytest.approx(sw, abs=1e-12)  # not normalised
    assert row["com_fraction"] == pytest.approx(com, abs=1e-12)
    assert row["rg_fraction"] == pytest.approx(rog, abs=1e-12)
    codes = TABLE1_CODES.get(segment, ("DL", "H", "DL", "DL"))
    assert (
        tuple(row[c] for c in ("length_source", "mass_source", "com_source", "rg_source")) == codes
    )


def test_paper_table1_raw_mass_sum():
    """Table 1 mixes sources: 0.082 + 0.355 + 0.142 + 2 (0.029 + 0.0157 + 0.005 + 0.1175 + 0.0535
    + 0.0133) = 0.579 + 2 (0.234) = 1.047."""
    for normalize in (True, False):
        t = _table(normalize_mass=normalize)
        assert t.attrs["mass_fraction_raw_sum"] == pytest.approx(1.047, abs=1e-9)
        assert t.attrs["normalize_mass"] is normalize
    t = _table(normalize_mass=False)
    assert (t["mass_kg"] * t["count"]).sum() == pytest.approx(1.047 * 54.0)


def test_paper_lengths_are_de_leva_lengths_over_female_stature():
    """de Leva's female mean lengths (m) / 1.735 m give Table 1's SL/BH (thorax_abdomen = upper +
    middle trunk 0.1425 + 0.2053; leg = KJC-LMAL 0.4323, which also settles 432.3 vs 423.3 mm)."""
    metres = {
        "head": 0.2002,
        "thorax_abdomen": 0.1425 + 0.2053,
        "pelvis": 0.1815,
        "upper_arm": 0.2751,
        "forearm": 0.2643,
        "hand": 0.0780,
        "thigh": 0.3685,
        "leg": 0.4323,
        "foot": 0.2283,
    }
    t = _table()
    for seg, L in metres.items():
        # Table 1 prints four decimals (truncated for the hand: 0.04496 -> 0.0449)
        assert t.loc[seg, "length_fraction"] == pytest.approx(L / 1.735, abs=1.1e-4)


def test_head_com_is_converted_from_vertex_to_proximal():
    """de Leva measures the head CoM from the vertex: 0.5894 (F), 0.5976 (M) -> 1 - x from MIDG."""
    assert _table(source="deleva").loc["head", "com_fraction"] == pytest.approx(1 - 0.5894)
    male = _table(sex="male", source="deleva")
    assert male.loc["head", "com_fraction"] == pytest.approx(1 - 0.5976)
    assert male.loc["head", "proximal_landmark"] == "MIDG"


# ----------------------------------------------------------------------------------------------
# mass sums
# ----------------------------------------------------------------------------------------------
@pytest.mark.parametrize(("sex", "age_group", "source"), ALL_COMBOS)
def test_normalized_masses_sum_to_body_mass(sex, age_group, source):
    for extra in (
        {"child_age": 6},
        {"child_age": 12},
        {"child_age": 15},
        {"elderly_source": "pavol2002"},
        {"elderly_source": "jensen1994"},
    ):
        t = an.segment_table(
            sex=sex, age_group=age_group, height=1.5, mass=47.5, source=source, **extra
        )
        assert (t["mass_kg"] * t["count"]).sum() == pytest.approx(47.5, rel=1e-12)
        assert (t["mass_fraction"] * t["count"]).sum() == pytest.approx(1.0, rel=1e-12)


@pytest.mark.parametrize(("sex", "age_group", "source"), ALL_COMBOS)
def test_raw_fractions_sum_to_one_within_rounding(sex, age_group, source):
    """Single consistent tables sum to 1 within their rounding (Jensen prints 0.1 %: up to 100.2 %).
    The 'default' adult tables mix sources and do not: female 1.047 (paper), male 0.0826 + 0.355 +
    0.142 + 2 (0.0325 + 0.0187 + 0.0065 + 0.105 + 0.0475 + 0.0143) = 1.0286."""
    for extra in (
        {"child_age": 6},
        {"child_age": 12},
        {"child_age": 15},
        {"elderly_source": "pavol2002"},
        {"elderly_source": "jensen1994"},
    ):
        t = an.segment_table(
            sex=sex,
            age_group=age_group,
            height=1.7,
            mass=60,
            source=source,
            normalize_mass=False,
            **extra,
        )
        raw = t.attrs["mass_fraction_raw_sum"]
        assert raw == pytest.approx((t["mass_fraction_raw"] * t["count"]).sum())
        if age_group == "adult" and source == "default":
            assert raw == pytest.approx({"female": 1.047, "male": 1.0286}[sex], abs=1e-9)
        else:
            assert raw == pytest.approx(1.0, abs=0.0025)


# ----------------------------------------------------------------------------------------------
# hand-computed values
# ----------------------------------------------------------------------------------------------
def test_thigh_of_paper_subject_by_hand():
    """1.63 m, 54 kg adult female (the paper's subject), default table, normalised masses.

    mass    = 54 * 0.1175 / 1.047            = 6.060172 kg
    length  = 0.2124 * 1.63                  = 0.346212 m
    CoM     = 0.3612 * 0.346212              = 0.125052 m from the hip
    rg      = 0.369 * 0.346212               = 0.127752 m
    J_com   = 6.060172 * 0.127752**2         = 0.098906 kg m^2
    Raw (normalize_mass=False): 54 * 0.1175 = 6.345 kg, J = 6.345 * 0.127752**2 = 0.103554 kg m^2.
    """
    row = _table().loc["thigh"]
    assert row["mass_kg"] == pytest.approx(6.060172, abs=1e-6)
    assert row["length_m"] == pytest.approx(0.346212, abs=1e-6)
    assert row["com_from_proximal_m"] == pytest.approx(0.125052, abs=1e-6)
    assert row["rg_m"] == pytest.approx(0.127752, abs=1e-6)
    assert row["inertia_kgm2"] == pytest.approx(0.098906, abs=1e-6)
    assert row["count"] == 2
    raw = _table(normalize_mass=False).loc["thigh"]
    assert raw["mass_kg"] == pytest.approx(6.345, abs=1e-9)
    assert raw["inertia_kgm2"] == pytest.approx(0.103554, abs=1e-6)


def test_de_leva_reference_male_thigh_by_hand():
    """de Leva's male reference subject (1.741 m, 73 kg): thigh 0.1416 * 73 = 10.3368 kg, length
    0.4222 m (rounding of 0.2425 H: +-0.0001 H), rg 0.329 * 0.4222 = 0.13890 m,
    J = 10.3368 * 0.13890**2 = 0.19944 kg m^2 (de Leva's masses sum to 1.0000)."""
    row = an.segment_table(
        sex="male", age_group="adult", height=1.741, mass=73.0, source="deleva"
    ).loc["thigh"]
    assert row["mass_kg"] == pytest.approx(10.3368, abs=1e-4)
    assert row["length_m"] == pytest.approx(0.4222, abs=2e-4)
    assert row["inertia_kgm2"] == pytest.approx(0.19944, rel=2e-3)


def test_default_male_uses_plagenhoef_limb_masses():
    """Plagenhoef et al. (1983) male percentages (as in Hall 2012): upper arm 3.25, forearm 1.87,
    hand 0.65, thigh 10.50, leg 4.75, foot 1.43, head 8.26 (= whole trunk 55.10 - 46.84)."""
    t = _table(sex="male", normalize_mass=False)
    expected = {
        "upper_arm": 0.0325,
        "forearm": 0.0187,
        "hand": 0.0065,
        "thigh": 0.105,
        "leg": 0.0475,
        "foot": 0.0143,
        "head": 0.0826,
    }
    for seg, frac in expected.items():
        assert t.loc[seg, "mass_fraction_raw"] == pytest.approx(frac, abs=1e-12)
        assert t.loc[seg, "mass_source"] == "H"


def test_de_leva_trunk_composite_reproduces_whole_trunk():
    """Independent check of the DL-C composite: thorax_abdomen (SUPR-OMPH) + pelvis (OMPH-MIDH)
    combined with the parallel-axis theorem must give de Leva's female whole trunk (SUPR-MIDH,
    0.5293 m): mass 0.4257, CoM 0.4151 from SUPR, sagittal rg 0.357 (Table 4)."""
    t = an.segment_table(
        sex="female",
        age_group="adult",
        height=1.735,
        mass=1.0 * 61.9,
        source="deleva",
        normalize_mass=False,
    )
    ta, pe = t.loc["thorax_abdomen"], t.loc["pelvis"]
    m = ta["mass_fraction_raw"] + pe["mass_fraction_raw"]
    x_ta = ta["com_from_proximal_m"]
    x_pe = ta["length_m"] + pe["com_from_proximal_m"]
    c = (ta["mass_fraction_raw"] * x_ta + pe["mass_fraction_raw"] * x_pe) / m
    i = ta["mass_fraction_raw"] * (ta["rg_m"] ** 2 + (x_ta - c) ** 2) + pe["mass_fraction_raw"] * (
        pe["rg_m"] ** 2 + (x_pe - c) ** 2
    )
    total = ta["length_m"] + pe["length_m"]
    assert m == pytest.approx(0.4257, abs=1e-4)
    assert total == pytest.approx(0.5293, abs=3e-4)
    assert c / 0.5293 == pytest.approx(0.4151, abs=2e-3)
    assert math.sqrt(i / m) / 0.5293 == pytest.approx(0.357, abs=2e-3)


# ----------------------------------------------------------------------------------------------
# children and elderly
# ----------------------------------------------------------------------------------------------
def test_child_12_jensen_values_and_split():
    """Jensen (1986) 12 yr (% body mass, both sexes): head+neck 10.1, trunk 41.7, arm 3.2,
    forearm 1.7, hand 0.9, thigh 11.0, leg 5.3, foot 2.1. Trunk split with the default table's
    Winter ratio 0.355/0.497: thorax_abdomen 0.417*0.714286 = 0.297857, pelvis 0.119143."""
    for sex in ("female", "male"):
        t = _table(
            sex=sex, age_group="child", height=1.5, mass=40, child_age=12, normalize_mass=False
        )
        for seg, pct in {
            "head": 10.1,
            "upper_arm": 3.2,
            "forearm": 1.7,
            "hand": 0.9,
            "thigh": 11.0,
            "leg": 5.3,
            "foot": 2.1,
        }.items():
            assert t.loc[seg, "mass_fraction_raw"] == pytest.approx(pct / 100)
            assert t.loc[seg, "mass_source"] == "J86-12"
        assert t.loc["thorax_abdomen", "mass_fraction_raw"] == pytest.approx(0.297857, abs=1e-5)
        assert t.loc["pelvis", "mass_fraction_raw"] == pytest.approx(0.119143, abs=1e-5)
        assert t.loc["pelvis", "mass_source"] == "EST"
        assert set(t["length_source"]) == {"EST"} == set(t["rg_source"]) == set(t["com_source"])
        assert t.attrs["mass_sex_specific"] is False
        assert t.attrs["child_age"] == 12
    # geometry is the same-sex adult's
    adult = _table(sex="male")
    child = _table(sex="male", age_group="child", child_age=6)
    assert list(child["length_fraction"]) == list(adult["length_fraction"])
    assert child.loc["head", "mass_fraction_raw"] == pytest.approx(0.182)  # Jensen 1989, 6 yr


def test_child_split_uses_de_leva_ratio_with_deleva_source():
    """With source='deleva' the trunk split follows de Leva's same-sex ratio: female
    (0.1545 + 0.1465) / 0.4257 = 0.70707 -> 0.416 * 0.70707 = 0.294141 (Jensen 1986, 15 yr)."""
    t = _table(age_group="child", child_age=15, source="deleva", normalize_mass=False)
    assert t.loc["thorax_abdomen", "mass_fraction_raw"] == pytest.approx(0.294141, abs=1e-5)


def test_elderly_pavol_by_sex():
    """Pavol et al. (2002): female thorax+abdomen 29.15 % (SD 2.75), pelvis 18.71 %, thigh 11.62 %;
    male thigh 11.27 %."""
    f = _table(age_group="elderly", normalize_mass=False)
    assert f.loc["thorax_abdomen", "mass_fraction_raw"] == pytest.approx(0.2915)
    assert f.loc["thorax_abdomen", "mass_fraction_raw_sd"] == pytest.approx(0.0275)
    assert f.loc["pelvis", "mass_fraction_raw"] == pytest.approx(0.1871)
    assert f.loc["thigh", "mass_source"] == "P02"
    m = _table(sex="male", age_group="elderly", normalize_mass=False)
    assert m.loc["thigh", "mass_fraction_raw"] == pytest.approx(0.1127)
    assert f.attrs["elderly_source"] == "pavol2002" and f.attrs["mass_sex_specific"] is True


def test_elderly_jensen_fletcher_abdopelvis_split():
    """Jensen & Fletcher (1994) female: thorax 15.6, abdomen+pelvis 30.6 %. Split with Winter's
    pelvis/(abdomen+pelvis) = 0.142/0.281: pelvis 0.306*0.142/0.281 = 0.154633,
    thorax_abdomen 0.156 + 0.306*0.139/0.281 = 0.307367."""
    t = _table(age_group="elderly", elderly_source="jensen1994", normalize_mass=False)
    assert t.loc["pelvis", "mass_fraction_raw"] == pytest.approx(0.154633, abs=1e-5)
    assert t.loc["thorax_abdomen", "mass_fraction_raw"] == pytest.approx(0.307367, abs=1e-5)
    assert t.loc["thigh", "mass_fraction_raw"] == pytest.approx(0.128)
    assert t.loc["thigh", "mass_source"] == "JF94"


# ----------------------------------------------------------------------------------------------
# Winter (2009) Table 4.1
# ----------------------------------------------------------------------------------------------
def test_winter_table_lower_limb_by_hand():
    """56.7 kg (Winter's subject); thigh 0.40 m: m = 0.100*56.7 = 5.67 kg, CoM 0.433*0.40 =
    0.1732 m, J = 5.67 (0.323*0.40)^2 = 0.094647 kg m^2; leg 0.43 m: m = 0.0465*56.7 = 2.63655 kg,
    J = 2.63655 (0.302*0.43)^2 = 0.044462; foot 0.15 m: m = 0.0145*56.7 = 0.82215 kg,
    J = 0.82215 (0.475*0.15)^2 = 0.0041737."""
    w = an.winter_table(mass=56.7, lengths={"foot": 0.15, "leg": 0.43, "thigh": 0.40})
    assert list(w.index) == ["foot", "leg", "thigh"]
    assert w.loc["thigh", "mass_kg"] == pytest.approx(5.67)
    assert w.loc["thigh", "com_from_proximal_m"] == pytest.approx(0.1732)
    assert w.loc["thigh", "inertia_kgm2"] == pytest.approx(0.094647, abs=1e-6)
    assert w.loc["leg", "mass_kg"] == pytest.approx(2.63655)
    assert w.loc["leg", "inertia_kgm2"] == pytest.approx(0.044462, abs=1e-6)
    assert w.loc["foot", "mass_kg"] == pytest.approx(0.82215)
    assert w.loc["foot", "inertia_kgm2"] == pytest.approx(0.0041737, abs=1e-7)
    assert w.loc["foot", "proximal_landmark"] == "lateral malleolus"
    assert w.loc["foot", "distal_landmark"] == "head metatarsal II"
    assert w.loc["leg", "proximal_landmark"] == "femoral condyles"
    assert w.loc["leg", "distal_landmark"] == "medial malleolus"
    assert w.loc["thigh", "proximal_landmark"] == "greater trochanter"


def test_winter_radii_obey_parallel_axis_theorem():
    """rg_prox^2 = rg_com^2 + com^2 (and distal likewise) within the table's rounding; this also
    checks the head-neck correction 0.116 -> 1.116 = sqrt(0.495^2 + 1^2)."""
    names = an.available_choices()["winter_segments"]
    w = an.winter_table(mass=70, lengths={n: 0.3 for n in names})
    checked = 0
    for _, r in w.iterrows():
        if math.isnan(r["rg_fraction"]):
            continue
        c = r["com_fraction"]
        assert r["rg_proximal_fraction"] == pytest.approx(math.hypot(r["rg_fraction"], c), abs=0.01)
        if not math.isnan(r["rg_distal_fraction"]):
            d = r["com_from_distal_m"] / r["length_m"]
            assert r["rg_distal_fraction"] == pytest.approx(
                math.hypot(r["rg_fraction"], d), abs=0.01
            )
        checked += 1
    assert checked == 14
    assert w.loc["head", "rg_proximal_fraction"] == pytest.approx(1.116)


def test_winter_whole_body_sums_to_one():
    """Winter Table 4.1: 0.081 + 0.355 + 0.142 + 2 (0.028 + 0.016 + 0.006 + 0.100 + 0.0465 +
    0.0145) = 1.000; the thigh and leg lengths are Drillis & Contini's 0.245 H and 0.246 H."""
    t = an.segment_table(
        sex="male", age_group="adult", height=1.80, mass=80, source="winter", normalize_mass=False
    )
    assert t.attrs["mass_fraction_raw_sum"] == pytest.approx(1.0, abs=1e-12)
    assert t.loc["thigh", "length_m"] == pytest.approx(0.245 * 1.80)
    assert t.loc["leg", "length_m"] == pytest.approx(0.246 * 1.80)
    assert t.loc["foot", "rg_fraction"] == pytest.approx(0.475)
    assert t.loc["foot", "length_source"] == "EST"


# ----------------------------------------------------------------------------------------------
# errors and choices
# ----------------------------------------------------------------------------------------------
def test_bad_age_group_lists_choices():
    with pytest.raises(AnthropometryError) as e:
        _table(age_group="teen")
    msg = str(e.value)
    assert "'teen'" in msg and "age group" in msg
    for choice in ("child", "adult", "elderly"):
        assert choice in msg


def test_unknown_sex_lists_choices():
    with pytest.raises(AnthropometryError, match="unknown sex 'other'") as e:
        _table(sex="other")
    assert "'female'" in str(e.value) and "'male'" in str(e.value)


@pytest.mark.parametrize("mass", [-54.0, 0.0])
def test_non_positive_mass_rejected(mass):
    with pytest.raises(AnthropometryError, match="mass must be positive"):
        _table(mass=mass)


def test_height_in_centimetres_caught():
    with pytest.raises(AnthropometryError) as e:
        _table(height=163)
    assert str(e.value) == "height 163 m is implausible; did you give centimetres? use 1.63"


def test_other_bad_inputs():
    with pytest.raises(AnthropometryError, match="millimetres"):
        _table(height=1630)
    with pytest.raises(AnthropometryError, match="implausible"):
        _table(height=0.3)
    with pytest.raises(AnthropometryError, match="height must be positive"):
        _table(height=-1.6)
    with pytest.raises(AnthropometryError, match="mass 500 kg is implausible"):
        _table(mass=500)
    with pytest.raises(AnthropometryError, match="grams"):
        _table(mass=54000)
    with pytest.raises(AnthropometryError, match="must be a number"):
        _table(mass="54")
    with pytest.raises(AnthropometryError, match="finite"):
        _table(mass=float("nan"))
    with pytest.raises(AnthropometryError, match="6, 12, 15"):
        _table(age_group="child", child_age=9)
    with pytest.raises(AnthropometryError, match="'pavol2002', 'jensen1994'"):
        _table(age_group="elderly", elderly_source="ho2015")
    with pytest.raises(AnthropometryError, match="'default', 'deleva', 'winter'"):
        _table(source="dempster")
    with pytest.raises(AnthropometryError, match="normalize_mass"):
        _table(normalize_mass="yes")
    with pytest.raises(TypeError):
        an.segment_table("female", "adult", 1.63, 54)  # keyword-only


def test_winter_table_errors():
    with pytest.raises(AnthropometryError, match="'leg'"):
        an.winter_table(mass=56.7, lengths={"shank": 0.4})
    with pytest.raises(AnthropometryError, match="centimetres"):
        an.winter_table(mass=56.7, lengths={"thigh": 40.0})
    with pytest.raises(AnthropometryError, match="non-empty"):
        an.winter_table(mass=56.7, lengths={})
    with pytest.raises(AnthropometryError, match="positive"):
        an.winter_table(mass=56.7, lengths={"foot": -0.1})
    with pytest.raises(AnthropometryError, match="mass must be positive"):
        an.winter_table(mass=0, lengths={"foot": 0.1})


def test_error_class_hierarchy_and_case_insensitivity():
    assert issubclass(AnthropometryError, ValueError) and issubclass(AnthropometryError, FccfError)
    t = _table(sex="Female", age_group=" ADULT ")
    assert t.attrs["sex"] == "female" and t.attrs["age_group"] == "adult"


def test_available_choices():
    c = an.available_choices()
    assert c["sexes"] == ("female", "male")
    assert c["age_groups"] == ("child", "adult", "elderly")
    assert c["sources"] == ("default", "deleva", "winter")
    assert c["child_ages"] == (6, 12, 15)
    assert c["elderly_sources"] == ("pavol2002", "jensen1994")
    assert c["segments"] == tuple(TABLE1)
    assert {"foot", "leg", "thigh", "hat"} <= set(c["winter_segments"])
    assert c["defaults"] == {"source": "default", "child_age": 12, "elderly_source": "pavol2002"}


def test_columns_and_attrs():
    t = _table(age_group="child")
    required = {
        "length_m",
        "mass_kg",
        "com_from_proximal_m",
        "inertia_kgm2",
        "length_fraction",
        "mass_fraction",
        "mass_fraction_raw",
        "com_fraction",
        "rg_fraction",
        "length_source",
        "mass_source",
        "com_source",
        "rg_source",
        "count",
    }
    assert required <= set(t.columns)
    assert list(t.index) == list(TABLE1) and t.index.name == "segment"
    assert t.loc[list(LIMBS), "count"].eq(2).all()
    assert t.loc[["head", "thorax_abdomen", "pelvis"], "count"].eq(1).all()
    assert t.attrs["mass_table"] == "jensen1986_12yr"
    assert t.attrs["height_m"] == 1.63 and t.attrs["body_mass_kg"] == 54.0


def test_data_ship_with_package():
    root = resources.files("fccf").joinpath("data", "anthropometry")
    for name in (
        "adult_segments.csv",
        "mass_fractions_by_age.csv",
        "winter2009_table4_1.csv",
        "trunk_split_ratios.csv",
        "SOURCES.md",
    ):
        assert root.joinpath(name).is_file(), name


def test_split_ratios_match_adult_tables():
    """The stored thorax_abdomen share of the trunk equals the adult table's own ratio."""
    for sex in ("female", "male"):
        for src in ("default", "deleva", "winter"):
            t = _table(sex=sex, source=src, normalize_mass=False)
            ta = t.loc["thorax_abdomen", "mass_fraction_raw"]
            ratio = ta / (ta + t.loc["pelvis", "mass_fraction_raw"])
            child = _table(sex=sex, source=src, age_group="child", normalize_mass=False)
            cta = child.loc["thorax_abdomen", "mass_fraction_raw"]
            assert cta / (cta + child.loc["pelvis", "mass_fraction_raw"]) == pytest.approx(
                ratio, abs=1e-4
            )


@pytest.mark.parametrize("source", ["default", "deleva", "winter"])
@pytest.mark.parametrize("sex", ["female", "male"])
def test_length_fractions_are_segment_tables(source, sex):
    """The lookup equals segment_table's length / height and landmarks for every adult table;
    Winter's (Drillis & Contini) thigh 0.245, leg 0.246 as printed in his Table 4.1."""
    table = an.segment_table(sex=sex, age_group="adult", height=1.8, mass=70.0, source=source)
    got = an.length_fractions(source=source, sex=sex)
    assert set(got) == set(an.SEGMENTS)
    for seg, (frac, prox, dist) in got.items():
        assert frac == pytest.approx(table.loc[seg, "length_m"] / 1.8, rel=1e-12)
        assert (prox, dist) == (table.loc[seg, "proximal_landmark"],
                                table.loc[seg, "distal_landmark"])
    if source == "winter":
        assert got["thigh"][0] == 0.245 and got["leg"][0] == 0.246
    with pytest.raises(AnthropometryError, match="source"):
        an.length_fractions(source="nope", sex=sex)


def test_winter_table_refuses_one_segment_given_twice():
    """'thigh' and 'Thigh' name one segment: refused (two thigh rows had been returned)."""
    with pytest.raises(AnthropometryError) as err:
        an.winter_table(mass=70.0, lengths={"thigh": 0.40, "Thigh": 0.45})
    assert str(err.value) == "lengths gives segment 'thigh' twice (as 'thigh' and 'Thigh')"


def test_a_height_and_mass_implausible_together_are_refused():
    """Each in its own range but not together: 2.3 m and 9 kg (body mass index 1.7 kg/m²), 0.6 m
    and 290 kg (806): refused naming both and the index; 1.8 m and 80 kg (24.7) build, and so
    do the extremes of children and adults (1.20 m and 16 kg: 11.1; 1.60 m and 170 kg: 66)."""
    for h, m, bmi in ((2.3, 9.0, "1.7"), (0.6, 290.0, "806")):
        with pytest.raises(AnthropometryError, match=rf"height {h:g} m and mass {m:g} kg "
                                                     rf"together are implausible \(body mass "
                                                     rf"index {bmi} kg/m²"):
            an.segment_table(height=h, mass=m, sex="male", age_group="adult")
    for h, m, group in ((1.8, 80.0, "adult"), (1.2, 16.0, "child"), (1.6, 170.0, "adult")):
        t = an.segment_table(height=h, mass=m, sex="female", age_group=group)
        assert t.loc["thigh", "mass_kg"] == pytest.approx(m * t.loc["thigh", "mass_fraction"])
