"""The gait2392 ankle muscle database, scaling, registry and muscle-set files."""

from __future__ import annotations

import math
from importlib import resources
from pathlib import Path

import numpy as np
import pytest

from musclealloc.exceptions import MuscleError, MuscleSetError
from musclealloc.muscles.mtu import MuscleParameters, mtu_forces
from musclealloc.muscles.sets import (
    MuscleDefinition,
    MuscleSet,
    PathCondition,
    PathPointDef,
    available_muscle_sets,
    generic_segment_lengths,
    load_muscle_set,
    read_muscle_set,
    register_muscle_set,
    scale_muscle_set,
    segment_scale_factors,
    write_muscle_set,
)

BASE_NAMES = [
    "med_gas", "lat_gas", "soleus", "tib_post", "flex_dig", "flex_hal",
    "tib_ant", "per_brev", "per_long", "per_tert", "ext_dig", "ext_hal",
]
PLANTARFLEXORS = {"med_gas", "lat_gas", "soleus", "tib_post", "flex_dig", "flex_hal",
                  "per_brev", "per_long"}
DORSIFLEXORS = {"tib_ant", "ext_dig", "ext_hal", "per_tert"}
# gait2392 (opensim-models 20a888b) values typed in independently of the converted file
GAIT2392_F0 = {"soleus": 3549.0, "med_gas": 1558.0, "lat_gas": 683.0, "tib_ant": 905.0,
               "per_tert": 180.0, "ext_hal": 162.0}


@pytest.fixture(scope="module")
def right() -> MuscleSet:
    return load_muscle_set("gait2392_ankle", side="r")


def base(name: str) -> str:
    return name.rsplit("_", 1)[0]


# ------------------------------------------------------------------------------- contents


def test_twelve_muscles_per_side(right):
    left = load_muscle_set(side="l")
    assert right.names == [f"{n}_r" for n in BASE_NAMES]
    assert left.names == [f"{n}_l" for n in BASE_NAMES]
    assert right.side == "r" and left.side == "l" and len(right) == len(left) == 12
    for mr, ml in zip(right, left, strict=True):  # mirrored: same planar coordinates
        assert mr.path == ml.path
        assert mr.params.max_isometric_force == ml.params.max_isometric_force
    assert "gait2392_ankle" in available_muscle_sets()


def test_parameters_from_gait2392(right):
    for name, f0 in GAIT2392_F0.items():
        assert right[f"{name}_r"].params.max_isometric_force == f0
    sol = right["soleus_r"].params
    assert (sol.optimal_fiber_length, sol.tendon_slack_length) == (0.05, 0.25)
    assert sol.pennation_at_optimal == pytest.approx(25 * math.pi / 180, abs=1e-8)
    assert all(m.params.max_contraction_velocity == 10.0 for m in right)


def test_groups_per_method_paper(right):
    for m in right:
        expected = "plantarflexor" if base(m.name) in PLANTARFLEXORS else "dorsiflexor"
        assert m.muscle_group == expected, m.name
    assert {base(m.name) for m in right.by_group("dorsiflexor")} == DORSIFLEXORS


def test_paths_run_from_leg_or_thigh_to_foot(right):
    for m in right:
        assert m.path[0].segment in ("thigh", "leg"), m.name
        assert m.path[-1].segment == "foot", m.name
        assert len(m.path) >= 2
    gastro = {base(m.name) for m in right if m.path[0].segment == "thigh"}
    assert gastro == {"med_gas", "lat_gas"}


def test_hand_mapped_points(right):
    """Independent hand mapping of two gait2392 points.

    soleus origin, tibia_r (−0.0024, −0.1533): leg d = −y = 0.1533, n = x = −0.0024.
    Achilles insertion, calcn_r (0, 0.031): + subtalar offset (−0.04877, −0.04195) from the ankle
    centre ⇒ foot d = −0.04877, n = −0.01095.
    flex_hal last point, toes_r (0.0562, −0.0102): + mtp (0.1788, −0.002) + subtalar
    ⇒ d = 0.0562 + 0.1788 − 0.04877 = 0.18623, n = −0.0102 − 0.002 − 0.04195 = −0.05415.
    """
    sol = right["soleus_r"].path
    assert (sol[0].segment, sol[0].d, sol[0].n) == ("leg", pytest.approx(0.1533),
                                                     pytest.approx(-0.0024))
    assert (sol[1].d, sol[1].n) == (pytest.approx(-0.04877), pytest.approx(-0.01095))
    fh = right["flex_hal_r"].path[-1]
    assert (fh.d, fh.n) == (pytest.approx(0.18623), pytest.approx(-0.05415))


def test_achilles_insertion_behind_ankle(right):
    for name in ("med_gas_r", "lat_gas_r", "soleus_r"):
        ins = right[name].path[-1]
        assert ins.segment == "foot" and ins.d < 0, name


def test_tendons_pass_behind_or_in_front_of_the_ankle(right):
    """Last leg point before the foot: plantarflexor tendons (tibialis posterior, long flexors,
    peronei) pass behind the malleoli (n < 0), dorsiflexor tendons in front (n > 0), near the
    ankle (d > 0.35 m of a 0.43 m leg). Soleus (origin only on the leg) and the gastrocnemii go
    straight to the calcaneus and are covered by the Achilles test."""
    checked = set()
    for m in right:
        leg_points = [p for p in m.path if p.segment == "leg"]
        if len(leg_points) < 2:
            continue
        checked.add(base(m.name))
        last_leg = leg_points[-1]
        assert last_leg.d > 0.35, m.name
        if m.muscle_group == "plantarflexor":
            assert last_leg.n < 0, m.name
        else:
            assert last_leg.n > 0, m.name
    assert checked == set(BASE_NAMES) - {"soleus", "med_gas", "lat_gas"}


def _neutral_global(ms: MuscleSet):
    """Global points in the standing reference posture (all u of thigh/leg = (0, −1), foot (1, 0)):
    thigh (d, n) → (n, −d); leg → (n, −L_thigh − d); foot → (d, −L_thigh − L_leg + n)."""
    lt, ll = ms.generic_lengths["thigh"], ms.generic_lengths["leg"]

    def g(p: PathPointDef) -> np.ndarray:
        if p.segment == "thigh":
            return np.array([p.n, -p.d])
        if p.segment == "leg":
            return np.array([p.n, -lt - p.d])
        return np.array([p.d, -lt - ll + p.n])

    return g, np.array([0.0, -lt - ll])


def test_ankle_moment_arm_signs_in_neutral_posture(right):
    """Moment about the ankle of a unit pull on the foot's first path point toward the previous
    (leg/thigh) point, CCW positive. Dorsiflexion = CCW foot rotation (toes up, facing +x), so
    plantarflexors must give < 0 and dorsiflexors > 0. Soleus and tibialis anterior arms are
    4–5 cm (literature range for the generic adult ankle)."""
    g, ankle = _neutral_global(right)
    arms = {}
    for m in right:
        i = next(k for k, p in enumerate(m.path) if p.segment == "foot")
        r = g(m.path[i]) - ankle
        f = g(m.path[i - 1]) - g(m.path[i])
        f /= np.linalg.norm(f)
        arms[base(m.name)] = r[0] * f[1] - r[1] * f[0]
    for name, arm in arms.items():
        assert (arm < 0) == (name in PLANTARFLEXORS), (name, arm)
    assert 0.04 < -arms["soleus"] < 0.05
    assert 0.04 < arms["tib_ant"] < 0.05


def test_generic_mtu_lengths_are_physiological(right):
    """In the reference posture every MTU is longer than its tendon and 0.6 < l̃ < 1.2."""
    g, _ = _neutral_global(right)
    lmt = []
    for m in right:
        pts = [g(p) for p in m.path]  # conditional points are active at knee flexion 0
        lmt.append(sum(np.linalg.norm(b - a) for a, b in zip(pts[:-1], pts[1:], strict=True)))
    s = mtu_forces(right.parameters, np.array([lmt]), np.zeros((1, 12)))
    assert not s.slack.any()
    assert np.all((s.lm_norm > 0.6) & (s.lm_norm < 1.2))


def test_gastrocnemius_conditional_point(right):
    """OpenSim knee_angle_r ∈ [−0.785398, 0.174533] (negative = flexion) ⇒ planar knee flexion
    ∈ [−0.174533, 0.785398]."""
    for name in ("med_gas_r", "lat_gas_r"):
        path = right[name].path
        assert [p.condition for p in path] == [
            None, PathCondition("knee", -0.174533, 0.785398), None
        ]
        cond = path[1].condition
        np.testing.assert_array_equal(cond.is_active([-0.2, -0.174533, 0.0, 0.785398, 1.0]),
                                      [False, True, True, True, False])
    assert all(p.condition is None for m in right for p in m.path
               if base(m.name) not in ("med_gas", "lat_gas"))


def test_generic_segment_lengths(right):
    """thigh = |knee centre| = |(−0.0044999, −0.3958207)| = 0.3958463 m, the tibia origin in the
    femur frame at knee_angle_r = 0 as OpenSim 4.6 places it (its SimmSplines; a natural cubic
    spline through the same knots gives 0.395849); leg = 0.43 m;
    foot = heel (calcn origin) → toe tip = 0.1788 + 0.07 = 0.2488 m."""
    lengths = generic_segment_lengths(right)
    assert lengths["thigh"] == pytest.approx(0.3958463, abs=2e-6)
    assert lengths["leg"] == pytest.approx(0.43)
    assert lengths["foot"] == pytest.approx(0.2488)


# ------------------------------------------------------------------------------- scaling


def test_scaling_coordinates_only(right):
    scales = {"thigh": 1.1, "leg": 0.9, "foot": 0.8}
    scaled = scale_muscle_set(right, segment_scales=scales)
    for m0, m1 in zip(right, scaled, strict=True):
        assert m1.params == m0.params  # F0, l_o, l_ts not scaled (paper)
        for p0, p1 in zip(m0.path, m1.path, strict=True):
            k = scales[p0.segment]
            assert (p1.d, p1.n) == (pytest.approx(k * p0.d), pytest.approx(k * p0.n))
            assert p1.condition == p0.condition
    assert scaled.segment_lengths["leg"] == pytest.approx(0.9 * 0.43)
    assert generic_segment_lengths(scaled) == generic_segment_lengths(right)
    assert right["soleus_r"].path[0].d == pytest.approx(0.1533)  # original untouched


def test_scaling_lengths_by_leg_factor(right):
    scaled = scale_muscle_set(right, segment_scales={"thigh": 1, "leg": 0.9, "foot": 1},
                              scale_lengths=True)
    p0, p1 = right["soleus_r"].params, scaled["soleus_r"].params
    assert p1.optimal_fiber_length == pytest.approx(0.045)
    assert p1.tendon_slack_length == pytest.approx(0.225)
    assert p1.max_isometric_force == p0.max_isometric_force
    assert scaled.length_scale == pytest.approx(0.9)


def test_scale_factors_from_subject_lengths(right):
    """Subject 1.63 m female (paper), de Leva fractions 0.2124, 0.2492, 0.1316 of height."""
    subj = {"thigh": 0.2124 * 1.63, "leg": 0.2492 * 1.63, "foot": 0.1316 * 1.63}
    k = segment_scale_factors(right, subj)
    assert k["leg"] == pytest.approx(0.2492 * 1.63 / 0.43)
    assert k["foot"] == pytest.approx(0.1316 * 1.63 / 0.2488)


def test_scaling_errors(right):
    with pytest.raises(MuscleSetError, match="foot"):
        scale_muscle_set(right, segment_scales={"thigh": 1.0, "leg": 1.0})
    with pytest.raises(MuscleSetError, match="shin"):
        scale_muscle_set(right, segment_scales={"thigh": 1.0, "leg": 1.0, "foot": 1, "shin": 1})
    with pytest.raises(MuscleSetError, match="> 0"):
        scale_muscle_set(right, segment_scales={"thigh": 1.0, "leg": -1.0, "foot": 1.0})
    with pytest.raises(MuscleSetError, match="leg"):
        scale_muscle_set(
            MuscleSet("x", [right["med_gas_r"]], generic_lengths={}),
            segment_scales={"thigh": 1.0, "foot": 1.0}, scale_lengths=True,
        )


# ------------------------------------------------------------------------------- registry


def test_registry():
    def loader(side: str) -> MuscleSet:
        p = MuscleParameters(f"toy_{side}", 100.0, 0.1, 0.1, 0.0)
        path = [PathPointDef("leg", 0.1, 0.0), PathPointDef("foot", 0.05, 0.0)]
        return MuscleSet("toy", [MuscleDefinition(p, path, "dorsiflexor")], side=side)

    register_muscle_set("toy_test_set", loader, overwrite=True)
    assert "toy_test_set" in available_muscle_sets()
    assert load_muscle_set("toy_test_set", side="left").names == ["toy_l"]
    with pytest.raises(MuscleSetError, match="already registered"):
        register_muscle_set("toy_test_set", loader)
    with pytest.raises(MuscleSetError, match="unknown muscle set"):
        load_muscle_set("nope")
    with pytest.raises(MuscleSetError, match="side"):
        load_muscle_set(side="x")


def test_package_data_shipped_and_independent_of_shared_folder():
    root = resources.files("musclealloc").joinpath("data", "muscles")
    assert root.joinpath("gait2392_ankle.toml").is_file()
    assert "gait2392" in root.joinpath("SOURCES.md").read_text(encoding="utf-8")
    pkg = Path(resources.files("musclealloc"))
    for f in ("muscles/sets.py", "muscles/mtu.py", "muscles/curves.py"):
        assert "/work/shared" not in (pkg / f).read_text(encoding="utf-8")


def test_definition_validation():
    p = MuscleParameters("m", 100.0, 0.1, 0.1, 0.0)
    with pytest.raises(MuscleError, match="at least 2"):
        MuscleDefinition(p, [PathPointDef("leg", 0.1, 0.0)])
    with pytest.raises(MuscleError, match="segment"):
        PathPointDef("shin", 0.1, 0.0)
    with pytest.raises(MuscleError, match="joint"):
        PathPointDef("leg", 0.1, 0.0, ("elbowish", 0.0, 1.0))
    with pytest.raises(MuscleError, match="origin and insertion"):
        MuscleDefinition(p, [PathPointDef("leg", 0.1, 0.0, ("knee", 0.0, 1.0)),
                             PathPointDef("foot", 0.0, 0.0)])
    assert PathPointDef("leg", 0, 0, ("knee", -1, 1)).condition == PathCondition("knee", -1.0, 1.0)


# ------------------------------------------------------------------------------- files


@pytest.mark.parametrize("ext", ["toml", "csv"])
def test_file_round_trip(right, tmp_path, ext):
    scaled = scale_muscle_set(right, segment_scales={"thigh": 1.05, "leg": 0.95, "foot": 0.9})
    path = write_muscle_set(scaled, tmp_path / f"set.{ext}", header="test header")
    back = read_muscle_set(path)
    assert back.names == scaled.names and back.side == "r" and back.name == "gait2392_ankle"
    assert [m.params for m in back] == [m.params for m in scaled]
    assert [m.path for m in back] == [m.path for m in scaled]
    assert back.groups == scaled.groups
    # the file records the lengths its coordinates refer to
    assert back.generic_lengths == pytest.approx(scaled.segment_lengths)


MINIMAL_TOML = """
name = "user_set"
[segment_lengths_m]
leg = 0.4
foot = 0.25
[[muscles]]
name = "sol"
group = "plantarflexor"
max_isometric_force_N = 3000.0
optimal_fiber_length_m = 0.05
tendon_slack_length_m = 0.25
pennation_at_optimal_rad = 0.4
path = [
  { segment = "leg", d_m = 0.15, n_m = -0.002 },
  { segment = "foot", d_m = -0.05, n_m = -0.01 },
]
"""

CSV_HEADER = ("muscle,group,max_isometric_force_N,optimal_fiber_length_m,tendon_slack_length_m,"
              "pennation_at_optimal_rad,max_contraction_velocity_lo_per_s,segment,d_m,n_m,"
              "condition_joint,condition_lower_rad,condition_upper_rad\n")
MINIMAL_CSV = (
    "# side: l\n# segment_length_m.leg: 0.4\n" + CSV_HEADER
    + "sol,plantarflexor,3000,0.05,0.25,0.4,,leg,0.15,-0.002,,,\n"
    + "sol,,,,,,,foot,-0.05,-0.01,,,\n"
)


def test_read_minimal_user_files(tmp_path):
    t = tmp_path / "mine.toml"
    t.write_text(MINIMAL_TOML)
    ms = read_muscle_set(t)
    assert ms.name == "user_set" and ms.names == ["sol"]
    assert ms["sol"].params.max_contraction_velocity == 10.0  # default
    assert ms.generic_lengths == {"leg": 0.4, "foot": 0.25}
    c = tmp_path / "mine.csv"
    c.write_text(MINIMAL_CSV)
    mc = read_muscle_set(c, segment_lengths={"foot": 0.25})
    assert mc.name == "mine" and mc.side == "l"
    assert [m.params for m in mc] == [m.params for m in ms]
    assert [m.path for m in mc] == [m.path for m in ms]
    assert mc.generic_lengths == {"leg": 0.4, "foot": 0.25}


BAD_TOML = {
    "missing F0": (MINIMAL_TOML.replace("max_isometric_force_N = 3000.0\n", ""),
                   "max_isometric_force_N", "missing"),
    "negative length": (MINIMAL_TOML.replace("optimal_fiber_length_m = 0.05",
                                             "optimal_fiber_length_m = -0.05"),
                        "optimal_fiber_length_m", "> 0"),
    "unknown segment": (MINIMAL_TOML.replace('segment = "foot"', 'segment = "shoe"'),
                        "path[1].segment", "shoe"),
    "one point": (MINIMAL_TOML.replace('  { segment = "foot", d_m = -0.05, n_m = -0.01 },\n', ""),
                  "path", "at least 2"),
    "bad number": (MINIMAL_TOML.replace("d_m = 0.15", 'd_m = "far"'), "path[0].d_m", "finite"),
}


@pytest.mark.parametrize("case", sorted(BAD_TOML))
def test_bad_toml_names_file_muscle_field(tmp_path, case):
    text, field, problem = BAD_TOML[case]
    f = tmp_path / "bad_set.toml"
    f.write_text(text)
    with pytest.raises(MuscleSetError) as err:
        read_muscle_set(f)
    msg = str(err.value)
    assert str(f) in msg and "'sol'" in msg and f"'{field}'" in msg and problem in msg, msg


BAD_CSV = {
    "missing F0": (MINIMAL_CSV.replace("plantarflexor,3000,", "plantarflexor,,"),
                   "max_isometric_force_N", "missing"),
    "negative length": (MINIMAL_CSV.replace(",0.25,0.4,", ",-0.25,0.4,"),
                        "tendon_slack_length_m", ">= 0"),
    "unknown segment": (MINIMAL_CSV.replace(",foot,", ",hoof,"), "path[1].segment", "hoof"),
    "one point": (MINIMAL_CSV.replace("sol,,,,,,,foot,-0.05,-0.01,,,\n", ""),
                  "path", "at least 2"),
    "conflicting rows": (MINIMAL_CSV.replace("sol,,,,,,,foot", "sol,,3100,,,,,foot"),
                         "max_isometric_force_N", "differs"),
}


@pytest.mark.parametrize("case", sorted(BAD_CSV))
def test_bad_csv_names_file_muscle_field(tmp_path, case):
    text, field, problem = BAD_CSV[case]
    f = tmp_path / "bad_set.csv"
    f.write_text(text)
    with pytest.raises(MuscleSetError) as err:
        read_muscle_set(f)
    msg = str(err.value)
    assert str(f) in msg and "'sol'" in msg and f"'{field}'" in msg and problem in msg, msg


def test_bad_file_type_and_missing_file(tmp_path):
    with pytest.raises(MuscleSetError, match="file type"):
        read_muscle_set(tmp_path / "x.json")
    with pytest.raises(MuscleSetError, match="cannot read"):
        read_muscle_set(tmp_path / "absent.toml")
    (tmp_path / "broken.toml").write_text("name = ")
    with pytest.raises(MuscleSetError, match="broken.toml.*invalid TOML"):
        read_muscle_set(tmp_path / "broken.toml")


_HEAD = ("muscle,group,max_isometric_force_N,optimal_fiber_length_m,tendon_slack_length_m,"
         "pennation_at_optimal_rad,segment,d_m,n_m")
_SOL = ("sol,pf,3549,0.05,0.25,0.436332,leg,0.1533,-0.0024\n"
        "sol,,,,,,foot,-0.0488,-0.011\n")
_TA = "ta,df,905,0.098,0.223,0.087266,leg,0.1794,0.0115\nta,,,,,,foot,0.1166,0.0178\n"
_TOML = """[[muscles]]
name = "sol"
max_isometric_force_N = 3549.0
optimal_fiber_length_m = 0.05
tendon_slack_length_m = 0.25
pennation_at_optimal_rad = 0.436332
path = [{segment = "leg", d_m = 0.1533, n_m = -0.0024},
        {segment = "foot", d_m = -0.0488, n_m = -0.011}]
"""


@pytest.mark.parametrize(("name", "text", "match"), [
    # a muscle's rows apart: they had been merged into one leg -> foot -> leg -> foot path
    ("apart.csv", f"{_HEAD}\n{_SOL}{_TA}{_SOL}", r"muscle 'sol': field 'muscle': its rows are "
                                                 r"not together \(data row 5 follows rows of "
                                                 r"'ta'\)"),
    # unknown columns and keys had been dropped (w for w_m: an offset of 0; condtion: an
    # always-active via point)
    ("w.csv", f"{_HEAD},w\n" + _SOL.replace("\n", ",0.02\n"), r"field 'column w': unknown key"),
    ("typo.toml", _TOML.replace("n_m = -0.0024}", "n_m = -0.0024, condtion = {joint = 'knee', "
                                                  "lower_rad = 0, upper_rad = 1}}"),
     r"field 'path\[0\].condtion': unknown key .*did you mean 'condition'\?"),
    ("key.toml", _TOML.replace("tendon_slack_length_m", "tendon_slack_lenght_m"),
     r"field 'tendon_slack_lenght_m': unknown key .*did you mean 'tendon_slack_length_m'\?"),
    # other units: fibres in cm, F0 in kN, a point in cm, a condition in degrees
    ("cm.toml", _TOML.replace("= 0.05", "= 5.0"), r"optimal_fiber_length_m': 5.0 is "
                                                  r"implausible: longer than any muscle fibre"),
    ("kn.toml", _TOML.replace("3549.0", "3.549"), r"max_isometric_force_N': 3.549 is "
                                                  r"implausible: below 10 N: kN\?"),
    ("pt.toml", _TOML.replace("d_m = 0.1533", "d_m = 15.33"), r"path\[0\].d_m': 15.33 m is "
                                                              r"farther .*cm\?"),
    ("deg.toml", _TOML.replace("n_m = -0.0024}", "n_m = -0.0024, condition = {joint = 'knee', "
                                                 "lower_rad = -10, upper_rad = 45}}"),
     r"condition.lower_rad': -10.0 rad is more than a turn: degrees\?"),
    ("semi.csv", _HEAD.replace(",", ";") + "\n" + _SOL.replace(",", ";"),
     "the header is one column holding ';'"),
])
def test_a_muscle_set_file_that_says_something_else_is_refused(tmp_path, name, text, match):
    """Muscle-set files that had loaded with other numbers than their author meant: each is
    refused, naming the file, the muscle and the field."""
    path = tmp_path / name
    path.write_text(text, encoding="utf-8")
    with pytest.raises(MuscleSetError, match=match):
        read_muscle_set(path)


def test_a_csv_with_a_byte_order_mark_reads(tmp_path):
    """Excel's "CSV UTF-8" starts with a byte-order mark, which had hidden the `muscle` column
    ("column is missing"); it reads as the same file without it."""
    (tmp_path / "bom.csv").write_text("\ufeff" + f"{_HEAD}\n{_SOL}{_TA}", encoding="utf-8")
    (tmp_path / "plain.csv").write_text(f"{_HEAD}\n{_SOL}{_TA}", encoding="utf-8")
    a, b = read_muscle_set(tmp_path / "bom.csv"), read_muscle_set(tmp_path / "plain.csv")
    assert [m.params for m in a.muscles] == [m.params for m in b.muscles]
