"""OpenSim 4.6 StaticOptimization on the Gait10dof18musc walking trial: time per frame, failures.

For each activation exponent p (default 2 and 3) OpenSim's AnalyzeTool runs a StaticOptimization
analysis on ``subject01_scaled.osim`` (18 Millard2012EquilibriumMuscle actuators, 10 DOF) over the
whole walking trial: IK coordinates ``subject01_walk_IK.mot`` low-passed at 6 Hz (as
``walk_Setup_ID.xml``), both feet's GRF (``subject01_walk_grf.xml``), the pipeline's residual and
reserve actuators (``gait10dof_Reserve_Actuators.xml``, appended to the model's forces), muscle
physiology (force–length–velocity) on, OpenSim's default convergence criterion 1e-4 and 100
iterations (IPOPT).

Each run is a separate Python process (``--worker``) whose console output is captured: OpenSim
prints ``time = ... Performance = ... Constraint violation = ...`` for every frame and, when the
optimizer throws, ``StaticOptimization.record: The optimizer could not find a solution at time =
...`` with IPOPT's reason (maximum iterations exceeded, restoration failed, ...). The wall time
of ``AnalyzeTool.run()`` is measured inside the worker; the tool's set-up (model, external loads,
filtering, first realisation) is measured by a run over the first frame only and subtracted:
``ms/frame = (T_full − T_first) / (n − 1)``; the best of ``--repeat`` runs is kept.

Writes ``benchmarks/out/opensim_so.json`` and the logs ``benchmarks/out/opensim_so_p<p>.log``.

Run::

    pip install -e ".[opensim]"
    python benchmarks/opensim_static_optimization.py [--p 2 3] [--repeat 1] [--data DIR]
"""

from __future__ import annotations

import argparse
import json
import os
import re
import subprocess
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
DEFAULT_DATA = Path(
    os.environ.get(
        "GAIT10DOF18MUSC_DIR",
        str(REPO / "src" / "fccf" / "data" / "opensim_gait10dof18musc"),  # shipped copies
    )
)
OUT = REPO / "benchmarks" / "out"

MODEL_FILE = "subject01_scaled.osim"
IK_FILE = "subject01_walk_IK.mot"
GRF_XML = "subject01_walk_grf.xml"
RESERVES = "gait10dof_Reserve_Actuators.xml"
CUTOFF_HZ = 6.0
T_START, T_END = 0.0, 2.5
CONVERGENCE = 1e-4  # OpenSim's default
MAX_ITERATIONS = 100  # OpenSim's default

FRAME_RE = re.compile(
    r"^time = (?P<t>\S+) Performance = (?P<perf>\S+) Constraint violation = (?P<viol>\S+)"
)
FAIL_RE = re.compile(r"could not find a solution at time = (?P<t>[-+0-9.eE]+?)\.?\s*$")
REASON_RE = re.compile(r"Optimizer failed: (?P<reason>.+?)\s*$")


# ------------------------------------------------------------------------------ worker
def worker(p: float, final_time: float, data: Path, results: Path,
           convergence: float = CONVERGENCE, max_iterations: int = MAX_ITERATIONS) -> None:
    """Run one StaticOptimization (in this process) and print ``WALL_S=<seconds>``."""
    import opensim as osim

    osim.Logger.removeFileSink()  # (no opensim.log in the working directory)
    tool = osim.AnalyzeTool()
    tool.setName(f"so_p{p:g}")
    tool.setModelFilename(str(data / MODEL_FILE))
    tool.setCoordinatesFileName(str(data / IK_FILE))
    tool.setLowpassCutoffFrequency(CUTOFF_HZ)
    tool.setExternalLoadsFileName(str(data / GRF_XML))
    force_sets = osim.ArrayStr()
    force_sets.append(str(data / RESERVES))
    tool.setForceSetFiles(force_sets)
    tool.setReplaceForceSet(False)
    tool.setInitialTime(T_START)
    tool.setFinalTime(final_time)
    tool.setResultsDir(str(results))
    so = osim.StaticOptimization()
    so.setName("StaticOptimization")
    so.setActivationExponent(float(p))
    so.setUseModelForceSet(True)
    so.setUseMusclePhysiology(True)
    so.setConvergenceCriterion(convergence)
    so.setMaxIterations(max_iterations)
    so.setStartTime(T_START)
    so.setEndTime(final_time)
    tool.getAnalysisSet().cloneAndAppend(so)
    # a setup file, loaded as a user would: the tool then loads the model, appends the force
    # set and the external loads
    setup = results / f"so_p{p:g}_setup.xml"
    tool.printToXML(str(setup))
    runner = osim.AnalyzeTool(str(setup))
    t0 = time.perf_counter()
    runner.run()
    wall = time.perf_counter() - t0
    sys.stdout.flush()
    print(f"WALL_S={wall:.6f}", flush=True)


# ------------------------------------------------------------------------------ driver
def run_worker(p: float, final_time: float, data: Path, log: Path | None) -> tuple[float, str]:
    """Run a worker process; returns its wall time (s) and its console output."""
    with tempfile.TemporaryDirectory() as tmp:
        cmd = [sys.executable, str(Path(__file__).resolve()), "--worker", "--p", f"{p:g}",
               "--final-time", f"{final_time:.9g}", "--data", str(data), "--results", tmp]
        proc = subprocess.run(cmd, capture_output=True, text=True, check=False)
    text = proc.stdout + proc.stderr
    if log is not None:
        log.write_text(text)
    if proc.returncode != 0:
        raise RuntimeError(f"StaticOptimization worker p={p:g} failed:\n{text[-3000:]}")
    m = re.search(r"WALL_S=([0-9.]+)", text)
    if m is None:
        raise RuntimeError(f"no WALL_S line in the worker output:\n{text[-3000:]}")
    return float(m.group(1)), text


def parse_log(text: str) -> dict:
    """Frames, failed frames and their reasons, from OpenSim's console output."""
    frames, failed, reasons = [], [], {}
    pending_reason = None
    for line in text.splitlines():
        if "vtp" in line:
            continue
        m = REASON_RE.search(line)
        if m:
            pending_reason = re.sub(r"\s*\(status .*\)", "", m.group("reason"))
            continue
        m = FAIL_RE.search(line)
        if m:
            failed.append(float(m.group("t")))
            key = pending_reason or "unknown"
            reasons[key] = reasons.get(key, 0) + 1
            pending_reason = None
            continue
        m = FRAME_RE.search(line)
        if m:
            frames.append((float(m.group("t")), float(m.group("perf")), float(m.group("viol"))))
    fail_set = {round(t, 6) for t in failed}
    viol_failed = [v for t, _, v in frames if round(t, 6) in fail_set]
    viol_ok = [v for t, _, v in frames if round(t, 6) not in fail_set]
    return {
        "frames": len(frames),
        "failed": len(fail_set),
        "failed_times_s": sorted(fail_set),
        "failure_reasons": reasons,
        "max_constraint_violation_converged": max(viol_ok) if viol_ok else None,
        "max_constraint_violation_failed": max(viol_failed) if viol_failed else None,
        "failed_with_violation_above_1e-4": sum(v > 1e-4 for v in viol_failed),
        "unsuitable_model_warnings": text.count("appears unsuitable"),
    }


def main(argv: list[str] | None = None) -> dict:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--p", type=float, nargs="+", default=[2.0, 3.0], help="activation exponents")
    ap.add_argument("--repeat", type=int, default=1, help="runs per exponent (best time kept)")
    ap.add_argument("--data", type=Path, default=DEFAULT_DATA, help="Gait10dof18musc folder")
    ap.add_argument("--out", type=Path, default=OUT, help="output folder")
    ap.add_argument("--worker", action="store_true", help=argparse.SUPPRESS)
    ap.add_argument("--final-time", type=float, default=T_END, help=argparse.SUPPRESS)
    ap.add_argument("--results", type=Path, default=None, help=argparse.SUPPRESS)
    ap.add_argument("--convergence", type=float, default=CONVERGENCE, help=argparse.SUPPRESS)
    ap.add_argument("--max-iterations", type=int, default=MAX_ITERATIONS,
                    help=argparse.SUPPRESS)
    args = ap.parse_args(argv)
    if args.worker:
        worker(args.p[0], args.final_time, args.data, args.results, args.convergence,
               args.max_iterations)
        return {}
    try:
        import opensim

        version = opensim.__version__
    except ImportError as exc:  # pragma: no cover - depends on the environment
        raise SystemExit(
            f"this benchmark needs OpenSim: pip install -e '.[opensim]' ({exc})"
        ) from None
    args.out.mkdir(parents=True, exist_ok=True)
    results: dict = {
        "opensim_version": version,
        "model": MODEL_FILE,
        "trial": IK_FILE,
        "time_range_s": [T_START, T_END],
        "lowpass_hz": CUTOFF_HZ,
        "convergence_criterion": CONVERGENCE,
        "max_iterations": MAX_ITERATIONS,
        "reserve_actuators": RESERVES,
        "cpu_count": os.cpu_count(),
        "runs": {},
    }
    for p in args.p:
        # set-up cost: a run over the first frame(s) only
        setup_runs = [run_worker(p, T_START + 1e-3, args.data, None) for _ in range(args.repeat)]
        setup_s = min(w for w, _ in setup_runs)
        setup_frames = parse_log(setup_runs[0][1])["frames"]
        walls, text = [], ""
        for _ in range(args.repeat):
            wall, text = run_worker(p, T_END, args.data, args.out / f"opensim_so_p{p:g}.log")
            walls.append(wall)
        wall = min(walls)
        stats = parse_log(text)
        n = stats["frames"]
        per_frame = 1e3 * (wall - setup_s) / max(n - setup_frames, 1)
        stats.update({
            "wall_s": wall,
            "setup_s": setup_s,
            "setup_run_frames": setup_frames,
            "ms_per_frame": per_frame,
            "ms_per_frame_including_setup": 1e3 * wall / max(n, 1),
        })
        results["runs"][f"p={p:g}"] = stats
        print(f"p = {p:g}: {n} frames, {stats['failed']} failed, {wall:.2f} s "
              f"(set-up {setup_s:.2f} s), {per_frame:.1f} ms/frame", flush=True)

    print()
    print(f"OpenSim {version} StaticOptimization, {MODEL_FILE}, {IK_FILE} "
          f"({T_START:g}–{T_END:g} s, {CUTOFF_HZ:g} Hz), reserves {RESERVES}, "
          f"convergence {CONVERGENCE:g}, max {MAX_ITERATIONS} iterations")
    head = (f"{'p':>3s} {'frames':>6s} {'failed':>6s} {'ms/frame':>9s} {'incl. set-up':>12s} "
            f"{'wall s':>7s}  failure reasons")
    print(head)
    for key, r in results["runs"].items():
        reasons = ", ".join(f"{k}: {v}" for k, v in r["failure_reasons"].items()) or "-"
        print(f"{key[2:]:>3s} {r['frames']:6d} {r['failed']:6d} {r['ms_per_frame']:9.1f} "
              f"{r['ms_per_frame_including_setup']:12.1f} {r['wall_s']:7.2f}  {reasons}")
    path = args.out / "opensim_so.json"
    path.write_text(json.dumps(results, indent=2))
    print(f"wrote {path}")
    return results


if __name__ == "__main__":
    main()
