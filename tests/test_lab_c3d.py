"""C3D from scenarios: markers and analog force-plate channels (corners, origin, calibration).

A known trial is written to C3D here with ``ezc3d``: subject01's static and walking markers (the
``.trc`` values, mm) and its two plates (``subject01_walk_grf.mot``) turned by hand into the raw
channels a plate would record, the inverse of what :func:`fccf.motion.io.read_c3d_force_plates`
computes:

* plate ``FP1`` (the ``.mot``'s first plate), type 2: plate axes ``x = X``, ``y = Z``,
  ``z = x × y = −Y`` (down), sensor 41 mm below the surface, 1.5 / −2 mm off its centre;
* plate ``FP2`` (``1_``), type 4: turned 180° about the vertical (``x = −X``, ``y = −Z``), sensor
  38 mm below the surface, ``ORIGIN`` written as the opposite vector (surface centre → sensor,
  z **positive**: the sign vendors disagree on), a full 6 × 6 calibration matrix, so the channels
  are ``CAL⁻¹ [F; M]``.

For each plate sample with the body load ``F_b`` at ``p`` with free torque ``T_b`` (global,
from the ``.mot``): force on the plate ``F = −F_b``, moment about the surface centre ``c``:
``M_c = (p − c) × F − T_b``; in plate axes ``R^T F``, ``R^T M_c``; about the sensor origin
``M_o = M_c − F × ORIGIN`` (``ORIGIN`` = sensor → surface centre); channels N and N·mm.

References: the ``.mot`` itself (force, CoP, moment about the global origin), ``ezc3d``'s own
force-platform module (``extract_forceplat_data``, an independent implementation), and the
``.trc``/``.mot`` scenario run (same moments).
"""

from __future__ import annotations

import json
import sys
import warnings
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from fccf.exceptions import DataError
from fccf.motion.io import read_c3d_force_plates, read_mot, read_trc
from musclealloc.app.cli import main

ezc3d = pytest.importorskip("ezc3d")

ROOT = Path(__file__).resolve().parents[1]
SCN = ROOT / "scenarios" / "subject01_walk_markers.toml"
DATA = ROOT / "src" / "fccf" / "data" / "opensim_gait10dof18musc"
STATIC, WALK, GRF = (DATA / f for f in ("subject01_static.trc", "subject01_walk.trc",
                                        "subject01_walk_grf.mot"))
X, Y, Z = np.eye(3)
#: prefix -> (name, centre m, x axis, y axis, true ORIGIN m (plate axes), written z sign, CAL)
_CAL = np.eye(6) + 0.02 * np.arange(36).reshape(6, 6) / 36.0
_CAL[0, 1] = _CAL[4, 2] = -0.05
PLATES = {
    "": ("FP1", np.array([0.45, -0.0075, 0.10]), X, Z, np.array([0.0015, -0.002, -0.041]), -1,
         None),
    "1_": ("FP2", np.array([0.95, -0.0075, -0.10]), -X, -Z, np.array([0.0, 0.001, -0.038]), 1,
           _CAL),
}


def _add_int(c3d, group: str, name: str, value) -> None:
    arr = np.asarray(value, dtype=float)
    c3d.add_parameter(group, name, arr)
    c3d["parameters"][group][name]["type"] = ezc3d.ezc3d.INT
    c3d["parameters"][group][name]["value"] = arr.astype(int)


def _points(trc: Path) -> tuple[list[str], np.ndarray, float]:
    m = read_trc(trc)
    assert m.units == "mm"
    names = m.names
    pts = np.ones((4, len(names), m.n_frames))
    for k, n in enumerate(names):
        pts[:3, k, :] = m.positions[n].T
    return names, pts, float(m.rate_hz)


def write_static_c3d(path: Path) -> Path:
    names, pts, rate = _points(STATIC)
    c3d = ezc3d.c3d()
    c3d["parameters"]["POINT"]["RATE"]["value"] = np.array([rate])
    c3d["parameters"]["POINT"]["LABELS"]["value"] = tuple(names)
    c3d["parameters"]["POINT"]["UNITS"]["value"] = ["mm"]
    c3d["data"]["points"] = pts
    c3d.write(str(path))
    return path


def plate_channels(prefix: str, mot: pd.DataFrame) -> tuple[np.ndarray, dict]:
    """(n, 6) channels of one plate (N, N·mm) and its C3D parameters, from the ``.mot``."""
    _, centre, ex, ey, origin, zsign, cal = PLATES[prefix]
    ez = np.cross(ex, ey)
    rot = np.column_stack([ex, ey, ez])
    f_b = mot[[f"{prefix}ground_force_v{a}" for a in "xyz"]].to_numpy()
    p = mot[[f"{prefix}ground_force_p{a}" for a in "xyz"]].to_numpy()
    t_b = mot[[f"{prefix}ground_torque_{a}" for a in "xyz"]].to_numpy()
    f = -f_b
    m_c = np.cross(p - centre, f) - t_b
    f_p, mc_p = f @ rot, m_c @ rot
    m_o = mc_p - np.cross(f_p, origin)
    ch = np.column_stack([f_p, 1e3 * m_o])
    if cal is not None:
        ch = ch @ np.linalg.inv(cal).T
    a, b = 0.25, 0.30
    corners = np.stack([centre + a * ex + b * ey, centre - a * ex + b * ey,
                        centre - a * ex - b * ey, centre + a * ex - b * ey], axis=1)  # (3, 4)
    written = origin if zsign < 0 else -origin  # z > 0: the vector centre -> sensor
    return ch, {"corners_mm": 1e3 * corners, "origin_mm": 1e3 * written, "cal": cal}


def write_walk_c3d(path: Path) -> Path:
    names, pts, rate = _points(WALK)
    n_frames = pts.shape[2]
    mot = read_mot(GRF)
    ratio = 10
    assert len(mot) == (n_frames - 1) * ratio + 1
    rows = np.minimum(np.arange(n_frames * ratio), len(mot) - 1)  # the last frame's 9 held
    chans, params = [], []
    for prefix in PLATES:
        ch, pr = plate_channels(prefix, mot)
        chans.append(ch[rows])
        params.append(pr)
    analogs = np.concatenate(chans, axis=1).T[None]  # (1, 12, n)
    c3d = ezc3d.c3d()
    c3d["parameters"]["POINT"]["RATE"]["value"] = np.array([rate])
    c3d["parameters"]["POINT"]["LABELS"]["value"] = tuple(names)
    c3d["parameters"]["POINT"]["UNITS"]["value"] = ["mm"]
    c3d["data"]["points"] = pts
    c3d["parameters"]["ANALOG"]["RATE"]["value"] = np.array([rate * ratio])
    labels = [f"{q}{k}" for k in (1, 2) for q in ("Fx", "Fy", "Fz", "Mx", "My", "Mz")]
    c3d["parameters"]["ANALOG"]["LABELS"]["value"] = tuple(labels)
    c3d["parameters"]["ANALOG"]["UNITS"]["value"] = tuple(["N"] * 3 + ["Nmm"] * 3) * 2
    c3d["data"]["analogs"] = analogs
    _add_int(c3d, "FORCE_PLATFORM", "USED", [2])
    _add_int(c3d, "FORCE_PLATFORM", "TYPE", [2, 4])
    _add_int(c3d, "FORCE_PLATFORM", "CHANNEL", np.arange(1, 13).reshape(2, 6).T)
    c3d.add_parameter("FORCE_PLATFORM", "CORNERS",
                      np.stack([p["corners_mm"] for p in params], axis=2))
    c3d.add_parameter("FORCE_PLATFORM", "ORIGIN", np.stack([p["origin_mm"] for p in params], 1))
    c3d.add_parameter("FORCE_PLATFORM", "CAL_MATRIX", np.stack([np.eye(6), _CAL], axis=2))
    c3d.write(str(path))
    return path


@pytest.fixture(scope="module")
def c3d_files(tmp_path_factory) -> tuple[Path, Path]:
    d = tmp_path_factory.mktemp("c3d")
    return write_static_c3d(d / "static.c3d"), write_walk_c3d(d / "walk.c3d")


def test_plates_from_channels_are_the_mot(c3d_files):
    """Force, CoP (loaded, vertical free torque) and the moment about the global origin
    p × F + T equal the ``.mot``'s over its 1501 samples (float32 storage: ~1e-7 relative)."""
    plates = read_c3d_force_plates(c3d_files[1])
    mot = read_mot(GRF)
    assert [p.plate for p in plates] == ["FP1", "FP2"]
    for plate, prefix in zip(plates, PLATES, strict=True):
        n = len(mot)
        np.testing.assert_allclose(plate.time[:n], np.arange(n) / 600.0, atol=1e-12)
        f = mot[[f"{prefix}ground_force_v{a}" for a in "xyz"]].to_numpy()
        p = mot[[f"{prefix}ground_force_p{a}" for a in "xyz"]].to_numpy()
        t = mot[[f"{prefix}ground_torque_{a}" for a in "xyz"]].to_numpy()
        np.testing.assert_allclose(plate.force[:n], f, atol=2e-3)
        loaded = f[:, 1] > 20.0
        # where the .mot's torque is vertical its point is the plate's CoP (in 157 samples of
        # each plate it has x/z torque components: another point, same load)
        vertical = loaded & (np.abs(t[:, [0, 2]]).max(axis=1) < 1e-12)
        assert vertical.sum() > 0.8 * loaded.sum()
        np.testing.assert_allclose(plate.cop[:n][vertical], p[vertical], atol=2e-5)
        m_ref = np.cross(p, f) + t
        m = np.cross(plate.cop[:n], plate.force[:n]) + plate.torque[:n]
        np.testing.assert_allclose(m, m_ref, atol=2e-3)
        # the free torque is vertical where loaded
        np.testing.assert_allclose(plate.torque[:n][loaded][:, [0, 2]], 0.0, atol=1e-3)


def test_plates_match_ezc3d_force_platform_module(c3d_files):
    ref = ezc3d.c3d(str(c3d_files[1]), extract_forceplat_data=True)["data"]["platform"]
    for plate, pf in zip(read_c3d_force_plates(c3d_files[1]), ref, strict=True):
        assert pf["unit_moment"] == "Nmm" and pf["unit_position"] == "mm"
        np.testing.assert_allclose(plate.force, -pf["force"].T, atol=1e-6)
        loaded = np.abs(pf["force"][1]) > 20.0
        np.testing.assert_allclose(plate.cop[loaded], 1e-3 * pf["center_of_pressure"].T[loaded],
                                   atol=1e-9)
        np.testing.assert_allclose(plate.torque[loaded], -1e-3 * pf["Tz"].T[loaded], atol=1e-6)


def test_c3d_scenario_gives_the_trc_mot_moments(c3d_files, tmp_path):
    """The shipped scenario with its .trc/.mot replaced by the C3D files: same strides and
    moments (differences: float32 storage and the .mot's times rounded to 0.1 ms)."""
    static, walk = c3d_files
    text = SCN.read_text().replace("../src", str(ROOT / "src"))
    text = text.replace(str(STATIC), str(static)).replace(str(WALK), str(walk))
    text = text.replace(str(GRF), str(walk)).replace("subject01_walk_markers", "c3d")
    scn = tmp_path / "c3d.toml"
    scn.write_text(text)
    out = tmp_path / "out"
    assert main(["run", str(scn), str(SCN), "--out", str(out), "--quiet"]) == 0
    a = json.loads((out / "c3d" / "summary.json").read_text())["lab_gait"]
    b = json.loads((out / "subject01_walk_markers" / "summary.json").read_text())["lab_gait"]
    assert [c["plate"] for c in a["contacts"]] == ["FP1", "FP2"] * 3
    for side in ("right", "left"):
        (sa,), (sb,) = a["legs"][side]["strides"], b["legs"][side]["strides"]
        assert sa["start_s"] == pytest.approx(sb["start_s"], abs=1e-4)
        assert sa["end_s"] == pytest.approx(sb["end_s"], abs=1e-4)
        ma = pd.read_csv(out / "c3d" / f"joint_moments_{side}.csv")
        mb = pd.read_csv(out / "subject01_walk_markers" / f"joint_moments_{side}.csv")
        inside = (ma["status"] == "stride") & (mb["status"] == "stride")
        assert inside.sum() >= 72
        for j in ("hip_Nm", "knee_Nm", "ankle_Nm"):
            diff = np.abs(ma[j] - mb[j])[inside].max()
            assert diff < 0.005 * np.abs(mb[j][inside]).max(), (side, j, diff)


# ----------------------------------------------------------------------- plate types 1, 3, 6, 7
#
# A known load per sample, in the plate's axes (z down into the plate), on the plate: force F (N),
# centre of pressure p = (px, py, 0) (mm, from the surface centre c), free moment Tz (N·mm). Its
# moment about c is M_c = p × F + (0, 0, Tz). Each type's channels are made from it by the inverse
# of the type's equations; reading them back must give the load on the body, in global axes,
# force −R F, CoP c + R p, torque −R (0, 0, Tz) (R: plate → global, from the corners).
#
# Every channel value is a dyadic fraction of a few bits, so float32 storage is exact and the
# read-back is compared at 1e-9.

#: Plate geometry: (centre mm, plate x axis, plate y axis) in the lab (Z up); plate z = x × y = −Z.
GEOMETRY = [(np.array([1000.0, 500.0, 0.0]), X, -Y), (np.array([400.0, 1500.0, 0.0]), Y, X)]
HALF = (300.0, 200.0)  # half length along the plate's x, y (mm)
#: type 2/4: ORIGIN, the vector sensor origin -> surface centre (mm, plate axes)
ORIGIN24 = np.array([2.0, -3.0, -40.0])
#: types 3/6/7: ORIGIN = (a, b, az0): sensor offsets along x and y, depth of the sensor plane
A_S, B_S, AZ0 = 200.0, 150.0, -50.0


def hand_worked_load() -> tuple[np.ndarray, np.ndarray, float]:
    """The hand-worked sample (plate axes): F = (40, −60, 800) N, p = (30, −90) mm, Tz = 1500 N·mm.

    M_c = p × F + Tz e_z = (py Fz, −px Fz, px Fy − py Fx + Tz) = (−72000, −24000, 3300) N·mm.

    Type 3 (a = 200, b = 150, az0 = −50 mm): about the sensor-plane centre
    M_o = M_c − F × (0, 0, az0) = M_c − (Fy az0, −Fx az0, 0) = (−75000, −26000, 3300); the
    vertical sensors share Fz / 4 = 200 with Mx / 4b = −125 and My / 4a = −32.5
    (Mx = b (fz1 + fz2 − fz3 − fz4), My = a (−fz1 + fz2 + fz3 − fz4))::

        fz1 = 200 − 125 + 32.5 = 107.5     fz2 = 200 − 125 − 32.5 = 42.5
        fz3 = 200 + 125 − 32.5 = 292.5     fz4 = 200 + 125 + 32.5 = 357.5

    and the horizontal pairs Fx / 2 ∓ Mz / 4b, Fy / 2 ± Mz / 4a (Mz = b (fx34 − fx12) +
    a (fy14 − fy23) = 150 · 11 + 200 · 8.25 = 3300)::

        fx12 = 14.5, fx34 = 25.5, fy14 = −25.875, fy23 = −34.125

    Back by Kistler's equations: Mx' = Mx + Fy az0 = −72000, My' = My − Fx az0 = −24000,
    px = −My' / Fz = 30, py = Mx' / Fz = −90, Tz = Mz − px Fy + py Fx = 3300 + 1800 − 3600 = 1500.
    """
    return np.array([40.0, -60.0, 800.0]), np.array([30.0, -90.0, 0.0]), 1500.0


def known_loads(n: int = 40, seed: int = 3) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(n, 3)`` F, ``(n, 3)`` p, ``(n,)`` Tz: the hand-worked sample, an unloaded one, then
    random loads with Fz a multiple of 75 N, Fy of 3 N and Mz of 75 N·mm (so that every channel
    of every type is a dyadic fraction: exact in float32)."""
    rng = np.random.default_rng(seed)
    f = np.zeros((n, 3))
    p = np.zeros((n, 3))
    tz = np.zeros(n)
    f[0], p[0], tz[0] = hand_worked_load()
    f[2:, 0] = rng.integers(-100, 101, n - 2)
    f[2:, 1] = 3 * rng.integers(-30, 31, n - 2)
    f[2:, 2] = 75 * rng.integers(1, 15, n - 2)
    p[2:, 0] = rng.integers(-250, 251, n - 2)
    p[2:, 1] = rng.integers(-150, 151, n - 2)
    mz = p[2:, 0] * f[2:, 1] - p[2:, 1] * f[2:, 0]
    tz[2:] = 75 * rng.integers(-40, 41, n - 2) - mz
    return f, p, tz


def _moment_about_centre(f, p, tz):
    m_c = np.cross(p, f)
    m_c[:, 2] += tz
    return m_c


def _kistler_channels(f, p, tz):
    """(n, 8) Fx12, Fx34, Fy14, Fy23, Fz1..Fz4 (N) of the load (the hand-worked inverse)."""
    m_o = _moment_about_centre(f, p, tz) - np.cross(f, np.array([0.0, 0.0, AZ0]))
    mx, my, mz = m_o.T
    fz = f[:, 2] / 4
    return np.column_stack([
        f[:, 0] / 2 - mz / (4 * B_S), f[:, 0] / 2 + mz / (4 * B_S),
        f[:, 1] / 2 + mz / (4 * A_S), f[:, 1] / 2 - mz / (4 * A_S),
        fz + mx / (4 * B_S) - my / (4 * A_S), fz + mx / (4 * B_S) + my / (4 * A_S),
        fz - mx / (4 * B_S) + my / (4 * A_S), fz - mx / (4 * B_S) - my / (4 * A_S)])


def _cal(n: int, seed: int) -> np.ndarray:
    """A full-rank calibration matrix D (I + N) with an exact dyadic inverse (I − N) D⁻¹: N has
    dyadic cross-talk from the first half of the channels into the second (N² = 0), D powers of
    two. CAL and CAL^T give different outputs, so a transposed reading fails."""
    rng = np.random.default_rng(seed)
    nil = np.zeros((n, n))
    h = n // 2
    nil[h:, :h] = rng.integers(-8, 9, (n - h, h)) / 64.0
    d = np.diag(2.0 ** rng.integers(-1, 3, n))
    return d @ (np.eye(n) + nil)


def _cal_inverse(cal: np.ndarray) -> np.ndarray:
    d = np.diag(np.diag(cal))
    nil = np.linalg.solve(d, cal) - np.eye(len(cal))
    return (np.eye(len(cal)) - nil) @ np.diag(1.0 / np.diag(cal))


def type_channels(kind: int, f, p, tz, cal=None) -> tuple[np.ndarray, list[str]]:
    """(n, channels) values and ANALOG:UNITS of one plate of ``kind`` carrying the load."""
    if kind == 1:
        return np.column_stack([f, p[:, :2], tz]), ["N"] * 3 + ["mm"] * 2 + ["Nmm"]
    if kind in (2, 4):
        m_o = _moment_about_centre(f, p, tz) - np.cross(f, ORIGIN24)
        ch = np.column_stack([f, m_o])
        if kind == 2:
            return ch, ["N"] * 3 + ["Nmm"] * 3
        return ch @ _cal_inverse(cal).T, ["V"] * 6
    k = _kistler_channels(f, p, tz)
    if kind == 3:
        return k, ["N"] * 8
    if kind == 7:
        return k @ _cal_inverse(cal).T, ["V"] * 8
    # type 6: per corner sensor (x, y, z), the pairs split unevenly (±1 N: same moments)
    fx12, fx34, fy14, fy23, fz1, fz2, fz3, fz4 = k.T
    ch = np.column_stack([fx12 / 2 + 1, fy14 / 2 - 1, fz1,
                          fx12 / 2 - 1, fy23 / 2 + 1, fz2,
                          fx34 / 2 + 1, fy23 / 2 - 1, fz3,
                          fx34 / 2 - 1, fy14 / 2 + 1, fz4])
    return ch @ _cal_inverse(cal).T, ["V"] * 12


def _corners(geometry: int) -> np.ndarray:
    centre, ex, ey = GEOMETRY[geometry]
    a, b = HALF
    return np.stack([centre + a * ex + b * ey, centre - a * ex + b * ey,
                     centre - a * ex - b * ey, centre + a * ex - b * ey], axis=1)


def write_plates_c3d(path: Path, plates: list[dict], *, n_frames: int = 4, ratio: int = 10,
                     channel_rows: int | None = None, origin=True, cal=True,
                     copoly=None) -> Path:
    """A C3D file (mm, 100 Hz markers, 1000 Hz analogs) holding ``plates``: dicts with ``type``,
    ``geometry`` (index into GEOMETRY), ``channels`` (n, k), ``units``, optional ``cal``."""
    c3d = ezc3d.c3d()
    c3d["parameters"]["POINT"]["RATE"]["value"] = np.array([100.0])
    c3d["parameters"]["POINT"]["LABELS"]["value"] = ("m1",)
    c3d["parameters"]["POINT"]["UNITS"]["value"] = ["mm"]
    c3d["data"]["points"] = np.ones((4, 1, n_frames))
    c3d["parameters"]["ANALOG"]["RATE"]["value"] = np.array([100.0 * ratio])
    n = n_frames * ratio
    columns, labels, units, chan = [], [], [], []
    rows = channel_rows or max(pl["channels"].shape[1] for pl in plates)
    for i, pl in enumerate(plates):
        ch = pl["channels"]
        assert len(ch) <= n
        assert np.array_equal(ch.astype(np.float32), ch), "not exact in float32"
        full = np.zeros((n, ch.shape[1]))
        full[: len(ch)] = ch
        first = len(columns) + 1
        columns += list(full.T)
        labels += [f"FP{i + 1}ch{j + 1}" for j in range(ch.shape[1])]
        units += pl["units"]
        col = np.zeros(rows, dtype=int)
        m = min(rows, ch.shape[1])
        col[:m] = first + np.arange(m)
        chan.append(col)
    c3d["parameters"]["ANALOG"]["LABELS"]["value"] = tuple(labels)
    c3d["parameters"]["ANALOG"]["UNITS"]["value"] = tuple(units)
    c3d["data"]["analogs"] = np.array(columns)[None]
    _add_int(c3d, "FORCE_PLATFORM", "USED", [len(plates)])
    _add_int(c3d, "FORCE_PLATFORM", "TYPE", [pl["type"] for pl in plates])
    _add_int(c3d, "FORCE_PLATFORM", "CHANNEL", np.stack(chan, axis=1))
    c3d.add_parameter("FORCE_PLATFORM", "CORNERS",
                      np.stack([_corners(pl["geometry"]) for pl in plates], axis=2))
    if origin:
        origins = []
        for pl in plates:
            origins.append(pl.get("origin", ORIGIN24 if pl["type"] in (1, 2, 4)
                                  else np.array([A_S, B_S, AZ0])))
        c3d.add_parameter("FORCE_PLATFORM", "ORIGIN", np.stack(origins, axis=1))
    if copoly is not None:
        c3d.add_parameter("FORCE_PLATFORM", "FPCOPPOLY", np.asarray(copoly, dtype=float))
    if cal:
        size = max([len(pl["cal"]) for pl in plates if pl.get("cal") is not None] or [6])
        mats = np.zeros((size, size, len(plates)))
        for i, pl in enumerate(plates):
            c = pl.get("cal")
            mats[:, :, i] = np.eye(size) if c is None else np.pad(c, (0, size - len(c)))
        c3d.add_parameter("FORCE_PLATFORM", "CAL_MATRIX", mats)
    c3d.write(str(path))
    return path


def _plate(kind: int, geometry: int, f, p, tz, seed: int = 0) -> dict:
    cal = _cal(_PLATE_CAL_SIZE[kind], seed) if kind in _PLATE_CAL_SIZE else None
    ch, units = type_channels(kind, f, p, tz, cal)
    return {"type": kind, "geometry": geometry, "channels": ch, "units": units, "cal": cal}


_PLATE_CAL_SIZE = {4: 6, 6: 12, 7: 8}
TYPES = (1, 2, 3, 4, 6, 7)


def expected_body_load(geometry: int, f, p, tz) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    centre, ex, ey = GEOMETRY[geometry]
    rot = np.column_stack([ex, ey, np.cross(ex, ey)])
    loaded = np.abs(f[:, 2]) >= 1.0
    cop = np.where(loaded[:, None], (centre + p @ rot.T) / 1e3, centre / 1e3)
    free = np.zeros_like(f)
    free[:, 2] = tz
    return -(f @ rot.T), cop, -(free @ rot.T) / 1e3


@pytest.fixture(scope="module")
def typed_plates(tmp_path_factory) -> tuple[Path, tuple]:
    """One file with a plate of each type 1, 2, 3, 4, 6, 7 carrying the same loads, the plates
    alternating between two orientations."""
    loads = known_loads()
    plates = [_plate(kind, i % 2, *loads, seed=i) for i, kind in enumerate(TYPES)]
    path = write_plates_c3d(tmp_path_factory.mktemp("types") / "types.c3d", plates,
                            channel_rows=12)
    return path, loads


def test_hand_worked_kistler_channels():
    """The inverse used to write type 3 gives the channels worked by hand in
    :func:`hand_worked_load`."""
    f, p, tz = hand_worked_load()
    ch = _kistler_channels(f[None], p[None], np.array([tz]))
    np.testing.assert_array_equal(ch[0], [14.5, 25.5, -25.875, -34.125,
                                          107.5, 42.5, 292.5, 357.5])


@pytest.mark.parametrize("i,kind", list(enumerate(TYPES)))
def test_plate_type_reads_back_the_known_load(typed_plates, i, kind):
    path, (f, p, tz) = typed_plates
    plate = read_c3d_force_plates(path)[i]
    assert plate.plate == f"FP{i + 1}"
    force, cop, torque = expected_body_load(i % 2, f, p, tz)
    n = len(f)
    np.testing.assert_allclose(plate.force[:n], force, rtol=0, atol=1e-9)
    np.testing.assert_allclose(plate.cop[:n], cop, rtol=0, atol=1e-12)
    np.testing.assert_allclose(plate.torque[:n], torque, rtol=0, atol=1e-9)
    # the hand-worked sample, in numbers (geometry 0: x = X, y = −Y, z = −Z)
    if i % 2 == 0:
        np.testing.assert_allclose(plate.force[0], [-40.0, -60.0, 800.0], atol=1e-9)
        np.testing.assert_allclose(plate.cop[0], [1.03, 0.59, 0.0], atol=1e-12)
        np.testing.assert_allclose(plate.torque[0], [0.0, 0.0, 1.5], atol=1e-9)


def test_same_load_as_type_2_and_type_3_gives_the_same_plate(tmp_path):
    """Cross-check: one loading written as a type 2 and as a type 3 (and 1, 6, 7) plate at the
    same place: the same ForcePlateData."""
    loads = known_loads(seed=11)
    plates = [_plate(kind, 1, *loads, seed=5) for kind in (2, 3, 1, 6, 7)]
    got = read_c3d_force_plates(write_plates_c3d(tmp_path / "same.c3d", plates))
    ref = got[0]
    for other in got[1:]:
        np.testing.assert_allclose(other.time, ref.time, rtol=0, atol=0)
        for attr in ("force", "cop", "torque"):
            np.testing.assert_allclose(getattr(other, attr), getattr(ref, attr), rtol=0,
                                       atol=1e-9, err_msg=f"{other.plate} {attr}")


@pytest.mark.parametrize("kind", [1, 3])
def test_types_1_and_3_match_ezc3d_force_platform_module(tmp_path, kind):
    """ezc3d's own force-platform module (an independent implementation of types 1–4)."""
    loads = known_loads(seed=7)
    path = write_plates_c3d(tmp_path / f"t{kind}.c3d", [_plate(kind, 1, *loads)])
    ref = ezc3d.c3d(str(path), extract_forceplat_data=True)["data"]["platform"][0]
    ours = read_c3d_force_plates(path)[0]
    loaded = np.abs(ours.force[:, 2]) >= 1.0
    assert loaded.sum() == len(loads[0]) - 1
    np.testing.assert_allclose(ours.force, -ref["force"].T, rtol=0, atol=1e-9)
    np.testing.assert_allclose(ours.cop[loaded], 1e-3 * ref["center_of_pressure"].T[loaded],
                               rtol=0, atol=1e-12)
    np.testing.assert_allclose(ours.torque[loaded], -1e-3 * ref["Tz"].T[loaded], rtol=0,
                               atol=1e-9)


def test_type_1_needs_no_origin(tmp_path):
    loads = known_loads(n=6)
    path = write_plates_c3d(tmp_path / "t1.c3d", [_plate(1, 0, *loads)], origin=False)
    force, cop, _ = expected_body_load(0, *loads)
    plate = read_c3d_force_plates(path)[0]
    np.testing.assert_allclose(plate.cop[:6], cop, rtol=0, atol=1e-12)
    np.testing.assert_allclose(plate.force[:6], force, rtol=0, atol=1e-9)


def _one_line(info, path: Path, *parts: str) -> None:
    msg = str(info.value)
    assert "\n" not in msg
    for part in (str(path), *parts):
        assert part in msg, (part, msg)


def test_plate_type_errors(tmp_path):
    loads = known_loads(n=6)

    def fails(name, plates, *parts, **kw):
        path = write_plates_c3d(tmp_path / f"{name}.c3d", plates, **kw)
        with pytest.raises(DataError) as info:
            read_c3d_force_plates(path)
        _one_line(info, path, *parts)
        return str(info.value)

    ok = _plate(2, 0, *loads)
    # too few channel rows for a type 3 plate (8 needed)
    fails("rows", [ok, _plate(3, 1, *loads)], "force plate FP2", "type 3 needs 8 channels",
          "FORCE_PLATFORM:CHANNEL is 6 x 2", channel_rows=6)
    # a type 6 plate with 8 channels
    six = _plate(6, 1, *loads)
    six["channels"], six["units"] = six["channels"][:, :8], six["units"][:8]
    fails("six", [six], "force plate FP1", "type 6 needs 12 channels", "FORCE_PLATFORM:CHANNEL")
    # ORIGIN missing (ezc3d's empty default)
    for kind in (2, 3, 4, 6, 7):
        fails(f"origin{kind}", [_plate(kind, 0, *loads)], "force plate FP1",
              f"type {kind} needs FORCE_PLATFORM:ORIGIN", origin=False)
    # CAL_MATRIX missing, or too small for the type
    for kind in (4, 6, 7):
        fails(f"cal{kind}", [_plate(kind, 0, *loads)], "force plate FP1",
              f"type {kind} needs FORCE_PLATFORM:CAL_MATRIX",
              "for plate 1 (the parameter is empty)", cal=False)
    small = _plate(7, 0, *loads)
    small["cal"] = np.eye(6)
    fails("small", [small], "force plate FP1", "type 7 needs FORCE_PLATFORM:CAL_MATRIX (8 x 8)",
          "(the parameter is 6 x 6 x 1)")
    # a type 4 plate in a 12 x 12 CAL_MATRIX with values outside its 6 x 6 block
    mixed = [_plate(4, 0, *loads), _plate(6, 1, *loads)]
    mixed[0]["cal"] = np.full((12, 12), 0.5)
    fails("mixed", mixed, "force plate FP1", "FORCE_PLATFORM:CAL_MATRIX is 12 x 12 x 2",
          "top-left 6 x 6 block")
    # sensor offsets zero
    zero = _plate(3, 0, *loads)
    zero["origin"] = np.array([0.0, B_S, AZ0])
    fails("zero", [zero], "force plate FP1", "FORCE_PLATFORM:ORIGIN gives sensor offsets a = 0")
    # a Kistler channel in N·mm
    units = _plate(3, 0, *loads)
    units["units"] = ["N"] * 7 + ["Nmm"]
    fails("units", [units], "force plate FP1", "'FP1ch8' is in 'Nmm'; forces must be in N")
    # types 5 and 9
    five = _plate(3, 0, *loads)
    five["type"] = 5
    msg = fails("five", [ok, five], "force plate FP2", "FORCE_PLATFORM:TYPE 5",
                "CZ, DZ, AZ, BZ, YAC, XDC, XAB, YBD", "not supported")
    assert "moments are about" in msg
    nine = dict(ok, type=9)
    fails("nine", [nine], "force plate FP1", "FORCE_PLATFORM:TYPE 9 is not supported",
          "types 1, 2, 3, 4, 6 and 7")


def test_kistler_cop_polynomial_is_not_applied_and_says_so(tmp_path):
    loads = known_loads(n=6)
    plates = [_plate(2, 0, *loads), _plate(3, 1, *loads)]
    poly = np.zeros((12, 2))
    quiet = write_plates_c3d(tmp_path / "zero.c3d", plates, copoly=poly)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        read_c3d_force_plates(quiet)
    poly[4, 1] = 1e-6
    path = write_plates_c3d(tmp_path / "poly.c3d", plates, copoly=poly)
    with pytest.warns(UserWarning, match=r"poly\.c3d: force plate FP2: FORCE_PLATFORM:FPCOPPOLY"):
        plate = read_c3d_force_plates(path)[1]
    np.testing.assert_allclose(plate.cop[:6], expected_body_load(1, *loads)[1], atol=1e-12)


# ------------------------------------------------------------------ the cut-offs at validation


def _rates_c3d(path: Path, point_hz: float, analog_hz: float) -> Path:
    """A C3D of one marker sampled at ``point_hz`` and one analog channel at ``analog_hz``
    (``validate`` reads its rates only)."""
    c3d = ezc3d.c3d()
    c3d["parameters"]["POINT"]["RATE"]["value"] = np.array([point_hz])
    c3d["parameters"]["POINT"]["LABELS"]["value"] = ("m1",)
    c3d["data"]["points"] = np.ones((4, 1, 5))
    c3d["parameters"]["ANALOG"]["RATE"]["value"] = np.array([analog_hz])
    c3d["parameters"]["ANALOG"]["LABELS"]["value"] = ("Fz1",)
    c3d["data"]["analogs"] = np.ones((1, 1, 5 * round(analog_hz / point_hz)))
    c3d.write(str(path))
    return path


def _c3d_lab(tmp_path: Path, walk: Path, *edits: tuple[str, str]) -> Path:
    """The shipped lab scenario with ``walk`` as its markers and its GRF, then ``edits``."""
    text = SCN.read_text().replace("../src", str(ROOT / "src"))
    text = text.replace(str(WALK), str(walk)).replace(str(GRF), str(walk))
    for old, new in edits:
        assert text.count(old) == 1, old
        text = text.replace(old, new)
    scn = tmp_path / "lab.toml"
    scn.write_text(text)
    return scn


def _validate(capsys, *argv: str) -> tuple[int, list[str]]:
    code = main(list(argv))
    return code, [ln for ln in capsys.readouterr().err.splitlines() if ln.strip()]


def test_a_c3d_trial_s_cut_offs_are_checked_at_validation(tmp_path: Path, capsys):
    """A C3D walking trial (markers and plates in one file) at POINT:RATE 100 Hz and
    ANALOG:RATE 1000 Hz: the markers' Nyquist frequency is 100 / 2 = 50 Hz, the plates'
    1000 / 2 = 500 Hz. ``cutoff_hz = 60`` (and 50, at it), ``grf_cutoff_hz = 600`` and
    ``antialias_hz = 500`` are refused by ``validate`` and by ``run`` before it starts, naming
    the key, the Nyquist frequency, the rate and the file; they had passed ``validate`` (the
    .trc and .mot only were checked). 6 Hz, 49 Hz, "markers" (6 Hz at the plates) and 400 Hz
    pass."""
    walk = _rates_c3d(tmp_path / "walk.c3d", 100.0, 1000.0)
    tail = "give a cut-off below {0} Hz, or false for no filtering"
    for edit, key, value, nyquist, rate, what in (
            ("cutoff_hz = 6.0", "cutoff_hz", 60, 50, 100, "markers"),
            ("cutoff_hz = 6.0", "cutoff_hz", 50, 50, 100, "markers"),
            ("grf_cutoff_hz = false", "grf_cutoff_hz", 600, 500, 1000, "GRF"),
            ('antialias_hz = "auto"', "antialias_hz", 500, 500, 1000, "GRF")):
        lab = _c3d_lab(tmp_path, walk, (edit, f"{key} = {value}"))
        how = "its POINT:RATE" if what == "markers" else "its ANALOG:RATE"
        want = (f"INVALID lab: {lab}: [analysis] {key}: {value} Hz is not below the Nyquist "
                f"frequency {nyquist} Hz of the {what} of {walk}, sampled at {rate} Hz ({how}): "
                + tail.format(nyquist))
        assert _validate(capsys, "validate", str(lab)) == (2, [want])
        code, err = _validate(capsys, "run", str(lab), "--out", str(tmp_path / "out"))
        assert (code, err) == (2, [want])
        assert not (tmp_path / "out").exists()
    for edits in ((), (("cutoff_hz = 6.0", "cutoff_hz = 49"),),
                  (("grf_cutoff_hz = false", 'grf_cutoff_hz = "markers"'),),
                  (('antialias_hz = "auto"', "antialias_hz = 400"),)):
        lab = _c3d_lab(tmp_path, walk, *edits)
        assert _validate(capsys, "validate", str(lab)) == (0, []), edits


def test_a_c3d_trial_s_cut_offs_without_ezc3d_are_left_to_the_run(tmp_path: Path, capsys,
                                                                  monkeypatch):
    """Without ezc3d a C3D's rates cannot be read: ``validate`` does not refuse the scenario
    for that (nor for its 60 Hz cut-off, 50 Hz Nyquist); the run says what to install."""
    from musclealloc.studies import base

    walk = _rates_c3d(tmp_path / "walk.c3d", 100.0, 1000.0)
    lab = _c3d_lab(tmp_path, walk, ("cutoff_hz = 6.0", "cutoff_hz = 60"))
    monkeypatch.setitem(sys.modules, "ezc3d", None)  # makes "import ezc3d" fail
    base._c3d_rates.cache_clear()
    try:
        assert _validate(capsys, "validate", str(lab)) == (0, [])
        code, err = _validate(capsys, "run", str(lab), "--out", str(tmp_path / "out"))
    finally:
        base._c3d_rates.cache_clear()
    assert code == 1 and len(err) == 1, err
    assert err[0].startswith(f"FAILED subject01_walk_markers: {lab}: [motion] markers: cannot "
                             f"read {walk}: OptionalDependencyError: "), err
    assert err[0].endswith('pip install "musclealloc[c3d]"'), err
