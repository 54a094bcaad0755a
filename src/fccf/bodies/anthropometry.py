"""Anthropometric segment parameters of the planar human model.

The database gives, for each sex (``"female"``, ``"male"``) and age group (``"child"``,
``"adult"``, ``"elderly"``), the parameters of the nine segment types of the model
(:data:`SEGMENTS`): head, thorax_abdomen, pelvis, upper_arm, forearm, hand, thigh, leg, foot.
The six limb segments exist twice (left and right); the ``count`` column says so.

Units and conventions
---------------------
* Inputs and outputs are SI: body height and lengths in **m**, masses in **kg**, moments of
  inertia in **kg m²** (see ``docs/conventions.md``).
* ``length_fraction`` is the segment length as a fraction of body height; ``mass_fraction`` the
  segment mass as a fraction of body mass; ``com_fraction`` the distance of the centre of mass from
  the segment's *proximal* landmark as a fraction of the segment length; ``rg_fraction`` the
  sagittal radius of gyration **about the centre of mass** as a fraction of the segment length, so
  the moment of inertia about the CoM is ``J = m (rg_fraction * L)**2``.
* "Proximal" follows the paper's Table 1: head from mid-gonion (the neck end) toward the vertex,
  trunk segments from the top down, limb segments from the proximal joint, and the **foot from the
  heel** toward the toe tip (de Leva's landmarks), not from the ankle. Every table row names its
  ``proximal_landmark`` and ``distal_landmark``; the codes are explained in
  ``fccf/data/anthropometry/SOURCES.md`` and ``docs/anthropometry.md``.
* Every value carries a source code: ``DL`` de Leva (1996), ``DL-C`` computed from de Leva's
  sub-segments (parallel-axis theorem), ``H`` Hall (2012) = Plagenhoef et al. (1983), ``W`` Winter
  (2009) (Dempster; Drillis & Contini for lengths), ``J89-6`` / ``J86-12`` / ``J86-15`` Jensen
  (1989, 1986) by age, ``P02`` Pavol et al. (2002), ``JF94`` Jensen & Fletcher (1994), ``EST``
  estimated (see the ``note`` column and ``SOURCES.md``).
* Mass fractions are kept as published (``mass_fraction_raw``); by default they are rescaled so
  that the whole body sums to 1 (``normalize_mass=True``). The raw whole-body sum is reported in
  ``DataFrame.attrs["mass_fraction_raw_sum"]`` (the paper's female Table 1 sums to 1.047).

The data ship with the package (``fccf/data/anthropometry/*.csv``) and are read with
:mod:`importlib.resources`.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from functools import cache
from importlib import resources
from numbers import Real

import numpy as np
import pandas as pd

from fccf.exceptions import AnthropometryError

__all__ = [
    "SEGMENTS",
    "BILATERAL_SEGMENTS",
    "SEXES",
    "AGE_GROUPS",
    "SOURCES",
    "CHILD_AGES",
    "ELDERLY_SOURCES",
    "DEFAULT_CHILD_AGE",
    "DEFAULT_ELDERLY_SOURCE",
    "mass_table_text",
    "check_body_size",
    "HEIGHT_RANGE_M",
    "MASS_RANGE_KG",
    "available_choices",
    "length_fractions",
    "segment_table",
    "winter_table",
]

SEGMENTS: tuple[str, ...] = (
    "head",
    "thorax_abdomen",
    "pelvis",
    "upper_arm",
    "forearm",
    "hand",
    "thigh",
    "leg",
    "foot",
)
"""Segment types of the model, proximal to distal."""

BILATERAL_SEGMENTS: frozenset[str] = frozenset(
    {"upper_arm", "forearm", "hand", "thigh", "leg", "foot"}
)
"""Segments present on both sides of the body (counted twice in the whole-body mass)."""

SEXES: tuple[str, ...] = ("female", "male")
AGE_GROUPS: tuple[str, ...] = ("child", "adult", "elderly")
SOURCES: tuple[str, ...] = ("default", "deleva", "winter")
CHILD_AGES: tuple[int, ...] = (6, 12, 15)
ELDERLY_SOURCES: tuple[str, ...] = ("pavol2002", "jensen1994")
DEFAULT_CHILD_AGE: int = 12
DEFAULT_ELDERLY_SOURCE: str = "pavol2002"
HEIGHT_RANGE_M: tuple[float, float] = (0.5, 2.5)
MASS_RANGE_KG: tuple[float, float] = (5.0, 300.0)
_MAX_SEGMENT_LENGTH_M = 2.5

_CHILD_TABLES = {6: "jensen1989_6yr", 12: "jensen1986_12yr", 15: "jensen1986_15yr"}
_ELDERLY_TABLES = {"pavol2002": "pavol2002", "jensen1994": "jensen_fletcher1994"}
# Segment names of the age tables that map one-to-one onto a model segment.
_DIRECT = {
    "headneck": "head",
    "thoraxabdo": "thorax_abdomen",
    "pelvis": "pelvis",
    "arm": "upper_arm",
    "forearm": "forearm",
    "hand": "hand",
    "thigh": "thigh",
    "leg": "leg",
    "foot": "foot",
}
_SOURCE_COLUMNS = ("length_source", "mass_source", "com_source", "rg_source")


# --------------------------------------------------------------------------------------------
# data access
# --------------------------------------------------------------------------------------------
@cache
def _read(name: str) -> pd.DataFrame:
    """Read one packaged CSV file of ``fccf/data/anthropometry`` (cached; callers copy)."""
    path = resources.files("fccf").joinpath("data", "anthropometry", name)
    with path.open("r", encoding="utf-8") as fh:
        df = pd.read_csv(fh, dtype={"source_code": str, "sex": str, "table": str})
    for col in df.columns:
        if not pd.api.types.is_numeric_dtype(df[col]):
            df[col] = df[col].fillna("").astype(str)
    return df


def _adult_base(source: str, sex: str) -> pd.DataFrame:
    df = _read("adult_segments.csv")
    sel = df[(df["table"] == source) & (df["sex"] == sex)].set_index("segment")
    return sel.loc[list(SEGMENTS)].copy()


def _split_ratios(source: str, sex: str) -> tuple[float, float]:
    df = _read("trunk_split_ratios.csv")
    row = df[(df["table"] == source) & (df["sex"] == sex)].iloc[0]
    return float(row["thorax_abdomen_share_of_trunk"]), float(row["pelvis_share_of_abdomen_pelvis"])


def _age_masses(
    table: str, sex: str, source: str
) -> tuple[dict[str, tuple[float, str, float, str]], bool]:
    """Mass fractions of an age table mapped onto :data:`SEGMENTS`.

    Returns ``{segment: (fraction, code, sd_fraction, note)}`` and whether the table is
    sex-specific.
    Lumped segments are split with the ratio of the adult table ``source`` of the same sex.
    """
    df = _read("mass_fractions_by_age.csv")
    rows = df[df["table"] == table]
    sex_specific = not (rows["sex"] == "both").all()
    if sex_specific:
        rows = rows[rows["sex"] == sex]
    code = str(rows["source_code"].iloc[0])
    values = {
        str(r.source_segment): (float(r.percent_body_mass) / 100.0, _sd(r.sd_percent))
        for r in rows.itertuples()
    }
    both = "" if sex_specific else f"{code} is not by sex; same value for both sexes"
    ta_share, pelvis_share = _split_ratios(source, sex)
    out: dict[str, tuple[float, str, float, str]] = {}
    for name, (frac, sd) in values.items():
        if name in _DIRECT:
            out[_DIRECT[name]] = (frac, code, sd, both)
    if "trunk" in values:
        trunk = values["trunk"][0]
        note = (
            f"{code} trunk {trunk:.4g} split with the adult '{source}' {sex} ratio "
            f"thorax_abdomen/(thorax_abdomen+pelvis) = {ta_share:.4f}"
        )
        if both:
            note += f"; {both}"
        out["thorax_abdomen"] = (trunk * ta_share, "EST", math.nan, note)
        out["pelvis"] = (trunk * (1.0 - ta_share), "EST", math.nan, note)
    if "abdopelvis" in values:
        thorax, abdopelvis = values["thorax"][0], values["abdopelvis"][0]
        note = (
            f"{code} abdomen+pelvis {abdopelvis:.4g} split with the adult '{source}' {sex} ratio "
            f"pelvis/(abdomen+pelvis) = {pelvis_share:.4f}; thorax_abdomen = thorax {thorax:.4g} "
            "+ abdomen part"
        )
        out["thorax_abdomen"] = (thorax + abdopelvis * (1.0 - pelvis_share), "EST", math.nan, note)
        out["pelvis"] = (abdopelvis * pelvis_share, "EST", math.nan, note)
    missing = [s for s in SEGMENTS if s not in out]
    if missing:  # pragma: no cover - guards the packaged data
        raise AnthropometryError(f"mass table {table!r} lacks segments {missing}")
    return out, sex_specific


def _sd(value: object) -> float:
    try:
        v = float(value)  # type: ignore[arg-type]
    except (TypeError, ValueError):
        return math.nan
    return v / 100.0 if math.isfinite(v) else math.nan


# --------------------------------------------------------------------------------------------
# validation
# --------------------------------------------------------------------------------------------
def _choice(name: str, value: object, choices: tuple) -> object:
    key = value.strip().lower() if isinstance(value, str) else value
    if isinstance(key, bool) or key not in choices:
        valid = ", ".join(repr(c) for c in choices)
        raise AnthropometryError(f"unknown {name} {value!r}; valid choices: {valid}")
    return key


def _number(name: str, value: object, unit: str) -> float:
    if isinstance(value, bool) or not isinstance(value, Real | np.number):
        raise AnthropometryError(f"{name} must be a number in {unit}; got {value!r}")
    v = float(value)
    if not math.isfinite(v):
        raise AnthropometryError(f"{name} must be finite; got {v}")
    if v <= 0.0:
        raise AnthropometryError(f"{name} must be positive ({unit}); got {v:g}")
    return v


def _check_height(height: object) -> float:
    h = _number("height", height, "m")
    lo, hi = HEIGHT_RANGE_M
    if lo <= h <= hi:
        return h
    msg = f"height {h:g} m is implausible (expected {lo:g} to {hi:g} m)"
    if 100 * lo <= h <= 100 * hi:
        msg = f"height {h:g} m is implausible; did you give centimetres? use {h / 100:g}"
    elif 1000 * lo <= h <= 1000 * hi:
        msg = f"height {h:g} m is implausible; did you give millimetres? use {h / 1000:g}"
    raise AnthropometryError(msg)


def _check_mass(mass: object) -> float:
    m = _number("mass", mass, "kg")
    lo, hi = MASS_RANGE_KG
    if lo <= m <= hi:
        return m
    msg = f"mass {m:g} kg is implausible (expected {lo:g} to {hi:g} kg)"
    if 1000 * lo <= m <= 1000 * hi:
        msg = f"mass {m:g} kg is implausible; did you give grams? use {m / 1000:g}"
    raise AnthropometryError(msg)


#: body mass index (kg/m²) beyond which a height and mass together are taken as a mistake (each
#: alone in its range: a 2.3 m subject of 9 kg, a 0.6 m one of 290 kg); the extremes of
#: children and adults (severe thinness ~11, class III obesity to ~70) lie within
BMI_RANGE = (8.0, 100.0)


def check_body_size(height_m: float | None = None, mass_kg: float | None = None) -> None:
    """A subject's height and mass, each in its plausible range (:data:`HEIGHT_RANGE_M`,
    :data:`MASS_RANGE_KG`, with the likely unit slip named) and, both given, together
    (:data:`BMI_RANGE`): the checks :func:`segment_table` makes, for a caller that wants them
    before any table (a scenario's ``validate``).

    Args:
        height_m: body height, m (None: not checked).
        mass_kg: body mass, kg (None: not checked).

    Raises:
        AnthropometryError: the first that fails, its message starting with "height" or "mass".

    Example:
        >>> check_body_size(1.8, 72.6)
        >>> try:
        ...     check_body_size(mass_kg=56700)
        ... except AnthropometryError as exc:
        ...     print(exc)
        mass 56700 kg is implausible; did you give grams? use 56.7
    """
    h = None if height_m is None else _check_height(height_m)
    m = None if mass_kg is None else _check_mass(mass_kg)
    if h is not None and m is not None:
        _check_bmi(h, m)


def _check_bmi(height_m: float, mass_kg: float) -> None:
    bmi = mass_kg / height_m**2
    lo, hi = BMI_RANGE
    if not lo <= bmi <= hi:
        raise AnthropometryError(
            f"height {height_m:g} m and mass {mass_kg:g} kg together are implausible (body mass "
            f"index {bmi:.3g} kg/m², expected {lo:g} to {hi:g}): check both, and their units")


def _check_length(segment: str, length: object) -> float:
    L = _number(f"length of {segment!r}", length, "m")
    if L > _MAX_SEGMENT_LENGTH_M:
        if L <= 100 * _MAX_SEGMENT_LENGTH_M:
            hint = f"did you give centimetres (Winter's markers are in cm)? use {L / 100:g}"
        else:
            hint = f"did you give millimetres? use {L / 1000:g}"
        raise AnthropometryError(f"length of {segment!r} {L:g} m is implausible; {hint}")
    return L


# --------------------------------------------------------------------------------------------
# public API
# --------------------------------------------------------------------------------------------
def available_choices() -> dict[str, object]:
    """Valid values of the settings of :func:`segment_table` and :func:`winter_table`.

    Returns:
        dict:
            ``sexes``, ``age_groups``, ``sources``, ``child_ages`` (years), ``elderly_sources``,
            ``segments`` (rows of :func:`segment_table`), ``winter_segments`` (keys accepted by
            :func:`winter_table`) as tuples, and ``defaults``, a dict of the default ``source``,
            ``child_age`` and ``elderly_source``.
    """
    winter = tuple(_read("winter2009_table4_1.csv")["segment"])
    return {
        "sexes": SEXES,
        "age_groups": AGE_GROUPS,
        "sources": SOURCES,
        "child_ages": CHILD_AGES,
        "elderly_sources": ELDERLY_SOURCES,
        "segments": SEGMENTS,
        "winter_segments": winter,
        "defaults": {
            "source": "default",
            "child_age": DEFAULT_CHILD_AGE,
            "elderly_source": DEFAULT_ELDERLY_SOURCE,
        },
    }


def mass_table_text(age_group: str, child_age: int = DEFAULT_CHILD_AGE,
                    elderly_source: str = DEFAULT_ELDERLY_SOURCE) -> str:
    """The mass table :func:`segment_table` uses for an age group, as written in outputs:
    ``"adult"``, ``"child, 12 years (Jensen 1986)"``, ``"elderly (Pavol et al. 2002)"``.

    Args:
        age_group: ``child``, ``adult`` or ``elderly`` (any case).
        child_age: 6, 12 or 15 (children only).
        elderly_source: ``pavol2002`` or ``jensen1994`` (elderly only).
    """
    group = str(age_group).lower()
    if group == "child":
        return f"child, {int(child_age)} years (Jensen {1989 if int(child_age) == 6 else 1986})"
    if group == "elderly":
        return ("elderly (Pavol et al. 2002)" if str(elderly_source).lower() == "pavol2002"
                else "elderly (Jensen & Fletcher 1994)")
    return "adult"


def length_fractions(
    *, source: str = "default", sex: str = "male"
) -> dict[str, tuple[float, str, str]]:
    """Segment length / body height of the adult table of ``source`` and ``sex``, with the
    proximal and distal landmarks: ``segment -> (length_fraction, proximal, distal)``. The same
    fractions :func:`segment_table` multiplies by the height for adults, without building the
    whole table (a lookup in the cached CSV, for checks of measured lengths)."""
    sex = str(_choice("sex", sex, SEXES))
    source = str(_choice("source", source, SOURCES))
    base = _adult_base(source, sex)
    return {seg: (float(base.at[seg, "length_fraction"]), str(base.at[seg, "proximal_landmark"]),
                  str(base.at[seg, "distal_landmark"])) for seg in SEGMENTS}


def segment_table(
    *,
    sex: str,
    age_group: str,
    height: float,
    mass: float,
    source: str = "default",
    child_age: int = DEFAULT_CHILD_AGE,
    elderly_source: str = DEFAULT_ELDERLY_SOURCE,
    normalize_mass: bool = True,
) -> pd.DataFrame:
    """Segment lengths, masses, CoM positions and moments of inertia of a subject.

    Args:
        sex ({"female", "male"}):
            Case-insensitive.
        age_group ({"child", "adult", "elderly"}):
            Case-insensitive.
        height (float):
            Body height in **m** (0.5 to 2.5; a value in centimetres or millimetres is rejected with
            a hint).
        mass (float):
            Body mass in **kg** (5 to 300).
        source ({"default", "deleva", "winter"}):
            Adult table. ``"default"`` is the paper's Table 1 construction (female: the table
            exactly as printed; male: the same mix with de Leva (1996) geometry, Hall
            (2012)/Plagenhoef limb and head masses, Winter (2009) trunk masses and CoMs).
            ``"deleva"`` is de Leva (1996) alone; ``"winter"`` is Winter (2009) Table 4.1 (Dempster)
            with estimated lengths. For children and the elderly the adult table of the same sex
            supplies length, CoM and radius of gyration (marked ``EST``) and the ratio used to split
            lumped trunk masses.
        child_age ({6, 12, 15}):
            Age in years of the child mass table (Jensen 1989 for 6, Jensen 1986 for 12 and 15; not
            by sex). Default 12. Used only when ``age_group="child"`` (always validated).
        elderly_source ({"pavol2002", "jensen1994"}):
            Elderly mass table: Pavol et al. (2002, default) or Jensen & Fletcher (1994), both by
            sex. Used only when ``age_group="elderly"`` (always validated).
        normalize_mass (bool):
            If True (default) the mass fractions are rescaled so that the whole body (limbs counted
            twice) sums to exactly 1, i.e. the segment masses add up to ``mass``; if False the
            published fractions are used as they are.

    Returns:
        pandas.DataFrame:
            Indexed by segment name (:data:`SEGMENTS`), with columns

            * ``count`` - 1, or 2 for left/right segments;
            * ``length_m`` [m], ``mass_kg`` [kg] (one segment), ``com_from_proximal_m`` [m],
              ``rg_m`` [m] and ``inertia_kgm2`` [kg m²] = ``mass_kg * rg_m**2`` (about the CoM, axis
              normal to the sagittal plane);
            * ``length_fraction`` (of height), ``mass_fraction`` (of body mass, normalised or not as
              requested), ``mass_fraction_raw`` (as published), ``mass_fraction_raw_sd`` (SD where
              the source gives one, else NaN), ``com_fraction`` (of length, from proximal),
              ``rg_fraction`` (of length, about the CoM);
            * ``length_source``, ``mass_source``, ``com_source``, ``rg_source`` (source codes),
              ``proximal_landmark``, ``distal_landmark`` and ``note``.

            ``attrs`` holds the settings (``sex``, ``age_group``, ``source``, ``child_age``,
            ``elderly_source``, ``height_m``, ``body_mass_kg``, ``normalize_mass``), ``mass_table``,
            ``mass_sex_specific`` and ``mass_fraction_raw_sum`` (sum of the raw fractions over the
            whole body).

    Raises:
        AnthropometryError:
            Unknown sex, age group, source, child age or elderly source (the message lists the valid
            choices); non-positive or implausible height or mass.

    Examples:
        De Leva (1996)'s reference male is 1.741 m tall and weighs 73.0 kg; his thigh (hip to
        knee joint centre) is 422.2 mm long and 14.16 % of the body mass (10.3368 kg), its CoM
        40.95 % of its length from the hip:

        >>> from fccf.bodies.anthropometry import segment_table
        >>> t = segment_table(sex="male", age_group="adult", height=1.741, mass=73.0,
        ...                   source="deleva", normalize_mass=False)
        >>> thigh = t.loc["thigh"]
        >>> round(float(thigh["length_m"]), 4), round(float(thigh["mass_kg"]), 4)
        (0.4222, 10.3368)
        >>> float(thigh["com_fraction"]), int(thigh["count"])
        (0.4095, 2)

        The paper's female Table 1 sums to 1.047 of the body mass as printed; normalised (the
        default), the segment masses add up to the body mass:

        >>> t = segment_table(sex="female", age_group="adult", height=1.70, mass=60.0)
        >>> t.attrs["mass_fraction_raw_sum"]
        1.047
        >>> round(float((t["mass_kg"] * t["count"]).sum()), 9)
        60.0
    """
    sex = str(_choice("sex", sex, SEXES))
    age_group = str(_choice("age group", age_group, AGE_GROUPS))
    source = str(_choice("source", source, SOURCES))
    child_age = int(_choice("child_age", child_age, CHILD_AGES))  # type: ignore[arg-type]
    elderly_source = str(_choice("elderly_source", elderly_source, ELDERLY_SOURCES))
    if not isinstance(normalize_mass, bool | np.bool_):
        raise AnthropometryError(f"normalize_mass must be True or False; got {normalize_mass!r}")
    height_m = _check_height(height)
    mass_kg = _check_mass(mass)
    _check_bmi(height_m, mass_kg)

    base = _adult_base(source, sex)
    df = pd.DataFrame(index=pd.Index(list(SEGMENTS), name="segment"))
    df["count"] = [2 if s in BILATERAL_SEGMENTS else 1 for s in SEGMENTS]
    for col in ("length_fraction", "com_fraction", "rg_fraction"):
        df[col] = base[col].astype(float)
    notes = base["note"].astype(str).tolist()
    if age_group == "adult":
        mass_table = f"{source} adult {sex}"
        raw = base["mass_fraction"].astype(float)
        sd = pd.Series(math.nan, index=df.index)
        mass_codes = base["mass_source"].astype(str)
        sex_specific = True
        for col in ("length_source", "com_source", "rg_source"):
            df[col] = base[col].astype(str)
    else:
        table = (
            _CHILD_TABLES[child_age] if age_group == "child" else _ELDERLY_TABLES[elderly_source]
        )
        mass_table = table
        masses, sex_specific = _age_masses(table, sex, source)
        raw = pd.Series({s: masses[s][0] for s in SEGMENTS})
        sd = pd.Series({s: masses[s][2] for s in SEGMENTS})
        mass_codes = pd.Series({s: masses[s][1] for s in SEGMENTS})
        for col in ("length_source", "com_source", "rg_source"):
            df[col] = "EST"
        geometry = f"length, CoM, rg: adult '{source}' {sex} values"
        notes = ["; ".join(p for p in (masses[s][3], geometry) if p) for s in SEGMENTS]
    raw_sum = float((raw * df["count"]).sum())
    df["mass_fraction_raw"] = raw.astype(float)
    df["mass_fraction_raw_sd"] = sd.astype(float)
    df["mass_fraction"] = df["mass_fraction_raw"] / raw_sum if normalize_mass else raw
    df["mass_source"] = mass_codes.astype(str)
    df["length_m"] = df["length_fraction"] * height_m
    df["mass_kg"] = df["mass_fraction"] * mass_kg
    df["com_from_proximal_m"] = df["com_fraction"] * df["length_m"]
    df["rg_m"] = df["rg_fraction"] * df["length_m"]
    df["inertia_kgm2"] = df["mass_kg"] * df["rg_m"] ** 2
    df["proximal_landmark"] = base["proximal_landmark"].astype(str)
    df["distal_landmark"] = base["distal_landmark"].astype(str)
    df["note"] = notes
    df = df[
        [
            "count",
            "length_m",
            "mass_kg",
            "com_from_proximal_m",
            "rg_m",
            "inertia_kgm2",
            "length_fraction",
            "mass_fraction",
            "mass_fraction_raw",
            "mass_fraction_raw_sd",
            "com_fraction",
            "rg_fraction",
            *_SOURCE_COLUMNS,
            "proximal_landmark",
            "distal_landmark",
            "note",
        ]
    ]
    df.attrs.update(
        {
            "sex": sex,
            "age_group": age_group,
            "source": source,
            "child_age": child_age if age_group == "child" else None,
            "elderly_source": elderly_source if age_group == "elderly" else None,
            "height_m": height_m,
            "body_mass_kg": mass_kg,
            "normalize_mass": bool(normalize_mass),
            "mass_table": mass_table,
            "mass_sex_specific": bool(sex_specific),
            "mass_fraction_raw_sum": raw_sum,
        }
    )
    return df


def winter_table(*, mass: float, lengths: Mapping[str, float]) -> pd.DataFrame:
    """Winter (2009) Table 4.1 (Dempster's data) applied to measured segment lengths.

    This is the table Winter's own gait numbers use. Segment definitions (proximal / distal):
    foot = lateral malleolus / head of the 2nd metatarsal; leg = femoral condyles / medial
    malleolus; thigh = greater trochanter / femoral condyles; the other rows are listed in
    ``available_choices()["winter_segments"]`` and in ``docs/anthropometry.md``. Mass fractions
    are used as printed (no normalisation: the rows overlap).

    Args:
        mass (float):
            Body mass in **kg** (5 to 300).
        lengths (mapping of str to float):
            Segment length in **m** for each wanted segment (e.g. from marker distances), keyed by
            the names of ``available_choices()["winter_segments"]`` (``"foot"``, ``"leg"``,
            ``"thigh"``, ...). A length above 2.5 m is rejected (probably centimetres).

    Returns:
        pandas.DataFrame:
            One row per requested segment, in the order given, with columns ``length_m`` [m],
            ``mass_kg`` [kg], ``com_from_proximal_m`` and ``com_from_distal_m`` [m], ``rg_m`` [m]
            (about the CoM), ``inertia_kgm2`` (about the CoM), ``inertia_proximal_kgm2`` and
            ``inertia_distal_kgm2`` [kg m²], the fractions ``mass_fraction``, ``com_fraction`` (from
            proximal), ``rg_fraction`` (about the CoM), ``rg_proximal_fraction``,
            ``rg_distal_fraction``, and ``proximal_landmark``, ``distal_landmark``, ``winter_name``,
            ``source`` (``"W"``), ``note``. Values Winter does not print (e.g. radii of the trunk
            parts) are NaN.

    Raises:
        AnthropometryError:
            Unknown segment (the message lists the valid names), empty ``lengths``, non-positive or
            implausible mass or length.

    Examples:
        Winter's thigh is 0.100 of the body mass, its CoM 0.433 of its length from the
        proximal end and its radius of gyration 0.323 of its length: for 80 kg and a 0.40 m
        thigh, m = 8.0 kg, CoM 0.1732 m from the trochanter, J = 8.0 (0.323 · 0.40)² =
        0.133541 kg m².

        >>> from fccf.bodies.anthropometry import winter_table
        >>> w = winter_table(mass=80.0, lengths={"thigh": 0.40})
        >>> row = w.loc["thigh", ["mass_kg", "com_from_proximal_m", "inertia_kgm2"]]
        >>> row.to_numpy(float).round(6)
        array([8.      , 0.1732  , 0.133541])
    """
    mass_kg = _check_mass(mass)
    table = _read("winter2009_table4_1.csv").set_index("segment")
    valid = tuple(table.index)
    if not isinstance(lengths, Mapping) or len(lengths) == 0:
        raise AnthropometryError(
            "lengths must be a non-empty mapping segment -> length in m; valid segments: "
            + ", ".join(repr(v) for v in valid)
        )
    names: list[str] = []
    values: list[float] = []
    for name, length in lengths.items():
        key = str(_choice("Winter segment", name, valid))
        if key in names:  # (two spellings of one segment: 'thigh' and 'Thigh')
            raise AnthropometryError(f"lengths gives segment {key!r} twice (as "
                                     f"{list(lengths)[names.index(key)]!r} and {name!r})")
        names.append(key)
        values.append(_check_length(key, length))
    rows = table.loc[names]
    L = np.asarray(values)
    out = pd.DataFrame(index=pd.Index(names, name="segment"))
    out["length_m"] = L
    out["mass_fraction"] = rows["mass_fraction"].to_numpy(float)
    out["mass_kg"] = out["mass_fraction"] * mass_kg
    out["com_fraction"] = rows["com_from_proximal_fraction"].to_numpy(float)
    out["com_from_proximal_m"] = out["com_fraction"] * L
    out["com_from_distal_m"] = rows["com_from_distal_fraction"].to_numpy(float) * L
    out["rg_fraction"] = rows["rg_com_fraction"].to_numpy(float)
    out["rg_proximal_fraction"] = rows["rg_proximal_fraction"].to_numpy(float)
    out["rg_distal_fraction"] = rows["rg_distal_fraction"].to_numpy(float)
    out["rg_m"] = out["rg_fraction"] * L
    out["inertia_kgm2"] = out["mass_kg"] * out["rg_m"] ** 2
    out["inertia_proximal_kgm2"] = out["mass_kg"] * (out["rg_proximal_fraction"] * L) ** 2
    out["inertia_distal_kgm2"] = out["mass_kg"] * (out["rg_distal_fraction"] * L) ** 2
    for col in ("proximal_landmark", "distal_landmark", "winter_name", "note"):
        out[col] = rows[col].astype(str).to_numpy()
    out["source"] = "W"
    out = out[
        [
            "length_m",
            "mass_kg",
            "com_from_proximal_m",
            "com_from_distal_m",
            "rg_m",
            "inertia_kgm2",
            "inertia_proximal_kgm2",
            "inertia_distal_kgm2",
            "mass_fraction",
            "com_fraction",
            "rg_fraction",
            "rg_proximal_fraction",
            "rg_distal_fraction",
            "proximal_landmark",
            "distal_landmark",
            "winter_name",
            "source",
            "note",
        ]
    ]
    out.attrs.update({"body_mass_kg": mass_kg, "source": "Winter (2009) Table 4.1 (Dempster)"})
    return out
