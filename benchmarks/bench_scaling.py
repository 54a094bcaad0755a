"""Speed of the model scaling against OpenSim's ScaleTool, the same setups, one run.

Cases (``tests/osim_scale.py``): gait10dof18musc with the shipped setup (measurements on
subject01's static trial, manual scales, 72.6 kg) without and with its marker placement (the
package's IK of the static pose), gait2354 (3-D, read projected; 54 muscles) and Rajagopal2016
(80 muscles over 40 wrap cylinders) with manual scales. Each is timed ``--repeat`` times, min /
median / max of the wall time: the package's :func:`musclealloc.scaling.scale_model` from the
files to the scaled text, and OpenSim 4.6's ``ScaleTool(setup).run()`` in the same process
(loading, scaling, writing its model file), interleaved. Run::

    python benchmarks/bench_scaling.py [--repeat 5]
"""

from __future__ import annotations

import argparse
import contextlib
import os
import sys
import tempfile
import time
import warnings
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))

from osim_scale import case_folder  # noqa: E402

from musclealloc import scaling  # noqa: E402
from musclealloc.scaling import read_scale_setup, scale_model  # noqa: E402

CASES = ("gait10dof18musc", "gait10dof18musc_placed", "gait2354", "rajagopal")


def _mmm(x: list[float]) -> str:
    return f"{min(x):7.3f} {float(np.median(x)):7.3f} {max(x):7.3f}"


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--repeat", type=int, default=5)
    args = ap.parse_args(argv)
    try:
        import opensim as osim

        osim.Logger.setLevelString("error")
        osim.Logger.removeFileSink()
    except ImportError:
        osim = None
    print(f"{'case':<24}{'package s (min med max)':>26}{'OpenSim s (min med max)':>26}  ratio")
    for case in CASES:
        ours, theirs = [], []
        with tempfile.TemporaryDirectory() as tmp:
            setup = case_folder(case, Path(tmp))
            for _ in range(args.repeat):
                scaling._read_trial.cache_clear()  # (each call reads its trial, as OpenSim does)
                t0 = time.perf_counter()
                with warnings.catch_warnings():
                    warnings.simplefilter("ignore")
                    scale_model(None, read_scale_setup(setup))
                ours.append(time.perf_counter() - t0)
                if osim is not None:
                    cwd = os.getcwd()
                    try:
                        os.chdir(tmp)
                        t0 = time.perf_counter()
                        with contextlib.redirect_stdout(None):
                            osim.ScaleTool(str(setup)).run()
                        theirs.append(time.perf_counter() - t0)
                    finally:
                        os.chdir(cwd)
        ratio = (f"{np.median(theirs) / np.median(ours):5.1f}x" if theirs else "  -")
        print(f"{case:<24}{_mmm(ours):>26}{_mmm(theirs) if theirs else '-':>26}  {ratio}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
