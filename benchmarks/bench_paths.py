"""Benchmark of muscle path evaluation: lengths and moment arms of every muscle about every
coordinate, ms per frame, the package against OpenSim 4.6 in the same run.

Model: Rajagopal2016 (``tests/data/opensim/Rajagopal2016_trimmed.osim``: 80 muscles, 46 wraps over
40 cylinders), read projected by the package (16 coordinates). Frames: ``--frames`` poses of the
hips, pelvis tilt and lumbar extension (every other coordinate at 0: where the projection leaves
the geometry as OpenSim's, so both compute the same paths).

- package: ``OsimMusclePaths.evaluate`` (all muscles' lengths and moment arms about all 16
  coordinates, vectorised over the frames), cold (a new ``OsimMusclePaths`` each call: its
  build is counted) and warm;
- OpenSim: per frame, set the coordinates, ``realizePosition``, then per muscle ``getLength``
  and ``computeMomentArm`` about the same 16 coordinates (the way a user's script or OpenSim's
  MuscleAnalysis gets them).

Each is timed ``--repeat`` times (min / median / max, wall clock); the ratio is of the medians.
The largest length difference (m) over the muscles with at most one wrap is printed beside,
with OpenSim's tangency correction off (it runs with two wraps only; up to 1.4e-4 m, see
``tests/test_rajagopal.py``).

Run (OpenSim needs ``pip install -e ".[opensim]"``)::

    python benchmarks/bench_paths.py [--frames 151] [--repeat 5]
"""

from __future__ import annotations

import argparse
import time
import warnings
from pathlib import Path

import numpy as np

from fccf.bodies.osim import build_fccf_model, read_osim
from musclealloc.muscles.osim import OsimMusclePaths

MODEL = Path(__file__).resolve().parents[1] / "tests" / "data" / "opensim" / \
    "Rajagopal2016_trimmed.osim"


def poses(n: int) -> dict[str, np.ndarray]:
    """``n`` frames of a gait-like motion of the hips, pelvis tilt and lumbar extension (rad)."""
    t = np.linspace(0.0, 1.0, n)
    w = 2 * np.pi
    return {"hip_flexion_r": 0.5 * np.sin(w * t) + 0.2,
            "hip_flexion_l": -0.5 * np.sin(w * t) + 0.2,
            "pelvis_tilt": 0.1 * np.sin(2 * w * t), "lumbar_extension": 0.1 * np.cos(w * t)}


def mmm(x: list[float]) -> str:
    return f"{min(x):8.3f} {float(np.median(x)):8.3f} {max(x):8.3f}"


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--frames", type=int, default=151)
    ap.add_argument("--repeat", type=int, default=5)
    args = ap.parse_args(argv)
    n = args.frames
    vals = poses(n)
    fm = build_fccf_model(read_osim(MODEL, planar="project"))
    coords = fm.coordinate_names
    warm = OsimMusclePaths(fm)
    warm.evaluate(vals)
    cold_ms, warm_ms = [], []
    for _ in range(args.repeat):
        t0 = time.perf_counter()
        lengths, arms = OsimMusclePaths(fm).evaluate(vals)
        cold_ms.append((time.perf_counter() - t0) * 1e3 / n)
        t0 = time.perf_counter()
        warm.evaluate(vals)
        warm_ms.append((time.perf_counter() - t0) * 1e3 / n)
    print(f"Rajagopal2016 ({len(warm.names)} muscles, {len(coords)} coordinates), {n} frames; "
          "ms/frame min median max")
    print(f"  package evaluate (cold)     {mmm(cold_ms)}")
    print(f"  package evaluate (warm)     {mmm(warm_ms)}")
    try:
        import opensim as osim
    except ImportError:
        print("  OpenSim: not installed (pip install -e '.[opensim]')")
        return
    osim.Logger.setLevelString("warn")
    osim.Logger.removeFileSink()
    model = osim.Model(str(MODEL))
    state = model.initSystem()
    cs = model.getCoordinateSet()
    muscles = [model.getMuscles().get(name) for name in warm.names]
    coord_objs = [cs.get(c) for c in coords]
    os_ms = []
    os_len = np.zeros((n, len(muscles)))
    for _ in range(args.repeat):
        t0 = time.perf_counter()
        for i in range(n):
            for c, v in vals.items():
                cs.get(c).setValue(state, float(v[i]), False)
            model.realizePosition(state)
            for j, mus in enumerate(muscles):
                os_len[i, j] = mus.getLength(state)
                for co in coord_objs:
                    mus.computeMomentArm(state, co)
        os_ms.append((time.perf_counter() - t0) * 1e3 / n)
    print(f"  OpenSim getLength + computeMomentArm {mmm(os_ms)}")
    med = float(np.median(os_ms))
    print(f"  ratio OpenSim / package = {med / float(np.median(cold_ms)):.0f}x cold, "
          f"{med / float(np.median(warm_ms)):.0f}x warm")
    single = [j for j, m in enumerate(warm.muscles) if len(m.wraps) <= 1]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        diff = np.abs(os_len[:, single] - lengths[:, single]).max()
    print(f"  largest length difference, the {len(single)} muscles with at most one wrap: "
          f"{diff:.2e} m (OpenSim's single-wrap tangent heights uncorrected)")


if __name__ == "__main__":
    main()
