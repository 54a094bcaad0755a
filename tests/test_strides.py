"""Plates assigned to feet by the centre of pressure, and strides (fccf.motion.strides), on
subject01.

Reference: the vertical force columns of ``subject01_walk_grf.mot`` read directly (threshold
crossings at 20 N computed here with numpy), and the trial's own ExternalLoads file
``subject01_walk_grf.xml`` which applies the unprefixed plate to ``calcn_r`` and ``1_`` to
``calcn_l``. Measured on this commit: contacts of the unprefixed plate have a median CoP distance
to the right heel–toe line of 21-22 mm (to the left one 418-464 mm); plate ``1_`` 15-20 mm to the
left foot. Zeni's kinematic heel strikes precede the force-plate ones by 20-30 ms (right 0.598 and
1.828 s vs 0.618 and 1.853 s; left 1.217 and 2.434 s vs 1.247 and 2.460 s).
"""

from __future__ import annotations

import dataclasses
from pathlib import Path
from xml.etree import ElementTree

import numpy as np
import pytest

from fccf.exceptions import DataError
from fccf.motion.io import read_grf_mot, read_mot, read_trc, write_sto
from fccf.motion.strides import (
    Contact,
    assign_plates,
    find_strides,
    heel_strike_offsets,
    heel_strikes_from_markers,
)

DATA = Path(__file__).resolve().parents[1] / "src" / "fccf" / "data" / "opensim_gait10dof18musc"
GRF = DATA / "subject01_walk_grf.mot"


@pytest.fixture(scope="module")
def walk():
    wk = read_trc(DATA / "subject01_walk.trc").to_metres()
    p = wk.positions
    feet = {"right": (p["R.Heel"], p["R.Toe.Tip"]), "left": (p["L.Heel"], p["L.Toe.Tip"])}
    return wk, feet


def _heel_strikes_from_force(fy: np.ndarray, time: np.ndarray) -> np.ndarray:
    """Times of the first sample >= 20 N after a sample < 20 N (independent of
    fccf.motion.strides)."""
    on = fy >= 20.0
    return time[np.flatnonzero(~on[:-1] & on[1:]) + 1]


def test_subject01_plates_go_to_the_feet_of_the_external_loads_file(walk):
    wk, feet = walk
    plates = [read_grf_mot(GRF, plate=k) for k in (0, 1)]
    contacts = assign_plates(plates, feet, wk.time)
    assert [(c.plate, c.foot) for c in contacts] == [
        ("", "right"), ("1_", "left"), ("", "right"), ("1_", "left"), ("", "right"), ("1_", "left"),
    ]
    for c in contacts:
        other = "left" if c.foot == "right" else "right"
        assert c.distance_m[c.foot] < 0.03 and c.distance_m[other] > 0.35
    root = ElementTree.parse(DATA / "subject01_walk_grf.xml").getroot()
    applied = {
        f.findtext("force_identifier").strip(): f.findtext("applied_to_body").strip()
        for f in root.iter("ExternalForce")
    }
    assert applied == {"ground_force_v": "calcn_r", "1_ground_force_v": "calcn_l"}


def test_swapped_plates_follow_the_centre_of_pressure(walk, tmp_path):
    """The file's plates swapped (unprefixed <-> ``1_``): the assignment follows the CoP."""
    wk, feet = walk
    table = read_mot(GRF)
    swap = {}
    for col in table.columns:
        if col.startswith("1_"):
            swap[col] = col[2:]
        elif col != "time":
            swap[col] = "1_" + col
    swapped = write_sto(tmp_path / "swapped_grf.mot", table.rename(columns=swap))
    plates = [read_grf_mot(swapped, plate=k) for k in (0, 1)]
    contacts = assign_plates(plates, feet, wk.time)
    assert {(c.plate, c.foot) for c in contacts} == {("", "left"), ("1_", "right")}
    strides = find_strides(contacts)
    assert [s.plate for s in strides["right"]] == ["1_"]
    assert [s.plate for s in strides["left"]] == [""]


def test_subject01_strides_per_heel_strike_match_the_vertical_grf(walk):
    wk, feet = walk
    table = read_mot(GRF)
    time = table["time"].to_numpy()
    hs = {
        "right": _heel_strikes_from_force(table["ground_force_vy"].to_numpy(), time),
        "left": _heel_strikes_from_force(table["1_ground_force_vy"].to_numpy(), time),
    }
    np.testing.assert_allclose(hs["right"], [0.6183, 1.8533], atol=1e-4)
    np.testing.assert_allclose(hs["left"], [1.2467, 2.46], atol=1e-4)
    plates = [read_grf_mot(GRF, plate=k) for k in (0, 1)]
    contacts = assign_plates(plates, feet, wk.time)
    kin = {
        f: heel_strikes_from_markers(wk.positions[f"{f[0].upper()}.Heel"],
                                     wk.positions["V.Sacral"], wk.time)
        for f in ("right", "left")
    }
    for foot in ("right", "left"):
        assert len(kin[foot]) == len(hs[foot])
        lead = hs[foot] - kin[foot]
        assert ((lead > 0.0) & (lead < 0.04)).all(), (foot, lead)  # Zeni: 20-30 ms early
    strides = find_strides(contacts, kinematic_heel_strikes=kin)
    for foot in ("right", "left"):
        (stride,) = strides[foot]  # one complete stride per foot in the 2.5 s
        assert (stride.start_s, stride.end_s) == pytest.approx(tuple(hs[foot]), abs=1e-4)
        assert stride.start_source == "plate" and stride.clean
    # Without the markers: the same strides from the plates alone.
    alone = find_strides(contacts)
    assert len(alone["right"]) == 1
    assert (alone["right"][0].start_s, alone["right"][0].end_s) == pytest.approx(tuple(hs["right"]))


def test_plate_touched_by_both_feet_is_an_error(walk):
    wk, feet = walk
    plate = read_grf_mot(GRF, plate=1)
    cop = plate.cop.copy()
    on = (plate.time > 1.25) & (plate.time < 2.0)
    late = on & (plate.time > 1.6)  # second half of the left stance: CoP under the right foot
    right_mid = 0.5 * (feet["right"][0] + feet["right"][1])
    for k in (0, 2):
        cop[late, k] = np.interp(plate.time[late], wk.time, right_mid[:, k])
    both = dataclasses.replace(plate, cop=cop)
    with pytest.raises(DataError, match=r"plate '1_'.*both feet in contact t = 1.247"):
        assign_plates([both], feet, wk.time)


def test_nan_force_and_cop_far_from_the_feet_are_named_errors(walk):
    wk, feet = walk
    plate = read_grf_mot(GRF, plate=0)
    force = plate.force.copy()
    force[700:705] = np.nan
    with pytest.raises(DataError, match=r"plate ''.*NaN force in 5 sample.*700"):
        assign_plates([dataclasses.replace(plate, force=force)], feet, wk.time)
    cop = plate.cop + np.array([0.0, 0.0, 1.0])  # 1 m to the side of both feet
    with pytest.raises(DataError, match=r"plate ''.*no foot within 100 mm.*right"):
        assign_plates([dataclasses.replace(plate, cop=cop)], feet, wk.time)
    # x and z swapped (a plate exported in other axes): far from both feet, and the error
    # says what to look for
    with pytest.raises(DataError, match=r"no foot within 100 mm.*: the plate's centre of "
                                        r"pressure in other axes.*x and z swapped"):
        assign_plates([dataclasses.replace(plate, cop=plate.cop[:, [2, 1, 0]])], feet, wk.time)


def test_a_foot_on_two_plates_at_once_is_not_a_clean_stride(walk):
    """A copy of the right plate under the right foot as a third plate ("2_", same CoP): the
    stance touches two plates, so the stride is found but not clean."""
    wk, feet = walk
    right = read_grf_mot(GRF, plate=0)
    twin = dataclasses.replace(right, plate="2_")
    contacts = assign_plates([right, read_grf_mot(GRF, plate=1), twin], feet, wk.time)
    strides = find_strides(contacts)
    (stride,) = strides["right"]
    assert (stride.start_s, stride.end_s) == pytest.approx((0.6183, 1.8533), abs=1e-4)
    assert not stride.clean
    assert strides["left"][0].clean


def test_a_contact_loaded_from_the_markers_first_frame_is_not_a_heel_strike(walk, tmp_path):
    """subject01's GRF padded with 0.5 s of zeros before its start (a lab's export aligned to a
    longer recording): the right foot is already on its plate (745 N) when the markers start
    at 0 s. That contact's start is the markers' start, not a heel strike seen in the trial:
    the padding had made it one (a 0–0.62 s "stride" kept as clean). The heel strikes the
    force shows inside the markers' time (threshold crossings computed here) stay."""
    import pandas as pd

    wk, feet = walk
    table = read_mot(GRF)
    dt = float(table["time"].iloc[1] - table["time"].iloc[0])
    pad = pd.DataFrame(0.0, index=range(300), columns=table.columns)
    pad["time"] = table["time"].iloc[0] - dt * np.arange(300, 0, -1)
    padded = write_sto(tmp_path / "padded.mot", pd.concat([pad, table], ignore_index=True))
    plates = [read_grf_mot(padded, plate=k) for k in (0, 1)]
    contacts = assign_plates(plates, feet, wk.time)
    first = min((c for c in contacts if c.foot == "right"), key=lambda c: c.start_s)
    assert first.start_s == pytest.approx(wk.time[0]) and first.start > 0
    assert not first.starts_inside
    strikes = _heel_strikes_from_force(read_grf_mot(GRF, plate=0).force[:, 1],
                                       read_grf_mot(GRF, plate=0).time)
    assert sorted(c.start_s for c in contacts if c.foot == "right" and c.starts_inside) == \
        pytest.approx(list(strikes), abs=1e-9)


def test_heel_strike_offsets_pair_each_plate_heel_strike_with_the_nearest_kinematic_one():
    """Right-foot plate heel strikes at 1.00 s and 2.10 s, one loaded from the first sample
    (0.0 s: no heel strike) and one at 5.0 s with no kinematic heel strike within 0.3 s; a
    left contact at 1.5 s. Kinematic heel strikes: right 0.97, 2.05 and 3.0 s, none left::

        plate     |1.00      |2.10           5.00
        markers  |0.97      |2.05     |3.0
        offsets   +0.03      +0.05    (none: 2.0 s away)

    so right = [0.03, 0.05] s (time order), left = [] (no kinematic heel strike)."""
    def contact(foot: str, t0: float, inside: bool = True) -> Contact:
        return Contact(plate="", foot=foot, start=0, end=1, start_s=t0, end_s=t0 + 0.6,
                       starts_inside=inside, ends_inside=True, distance_m={})

    contacts = [contact("right", 2.10), contact("right", 0.0, inside=False),
                contact("right", 1.00), contact("right", 5.0), contact("left", 1.5)]
    got = heel_strike_offsets(contacts, {"right": np.array([0.97, 2.05, 3.0]),
                                         "left": np.array([])})
    np.testing.assert_allclose(got["right"], [0.03, 0.05], rtol=0, atol=1e-12)
    assert got["left"].size == 0
    assert heel_strike_offsets(contacts, {"right": np.array([0.97])},
                               window_s=0.01)["right"].size == 0
