"""Benchmark of FCCF inverse dynamics: ms per frame.

(a) The gait pipeline (:func:`fccf.gait.pipeline.gait_inverse_dynamics` on Winter's 106-frame
    trial: filter, 3-body leg model, kinematics, inverse dynamics), end to end and per stage.
(b) The full 15-body, 17-DOF human model (``build_human_model(segment_table(...))``) driven by
    sinusoidal root and joint motions (:func:`fccf.bodies.human.set_motion`) over ``--frames``
    frames (default 300): :func:`fccf.engine.kinematics.analyse_kinematics` and
    :func:`fccf.engine.inverse.inverse_dynamics` timed separately, amortised per frame, and the
    inverse dynamics' check of Φ(q, t) = 0 (the call without it, ``constraint_tol=None``).

Target (the issue): inverse dynamics < 0.1 ms/frame for the 17-DOF chain. ``--profile`` prints the
top of a cProfile of each stage of (b).

Run::

    python benchmarks/bench_inverse_dynamics.py [--frames 300] [--repeat 5] [--profile]
"""

from __future__ import annotations

import argparse
import cProfile
import io
import pstats
import time
from collections.abc import Callable

import numpy as np

from fccf.bodies.anthropometry import segment_table
from fccf.bodies.human import build_human_model, set_motion
from fccf.engine.inverse import inverse_dynamics
from fccf.engine.kinematics import analyse_kinematics
from fccf.engine.loads import GlobalPointForce
from fccf.gait.pipeline import gait_inverse_dynamics
from fccf.motion.trials import load_winter_trial

TARGET_ID_MS_PER_FRAME = 0.1


def best_time(fn: Callable[[], object], repeat: int) -> float:
    """Best wall time (s) of ``repeat`` calls."""
    best = np.inf
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t0)
    return float(best)


def full_model_motion(n_frames: int):
    """The 17-DOF model driven by sinusoids (gait-like amplitudes, 1 Hz) over ``n_frames``."""
    table = segment_table(sex="female", age_group="adult", height=1.63, mass=54.0)
    hm = build_human_model(table)
    t = np.linspace(0.0, 1.5, n_frames)
    w = 2.0 * np.pi * 1.0
    root = np.stack([1.2 * t, 0.95 + 0.02 * np.sin(2 * w * t)], axis=1)
    root_angle = -np.pi / 2 + 0.05 * np.sin(w * t)
    amplitudes = {
        "neck": 0.05, "lumbar": 0.08,
        "shoulder_r": 0.3, "elbow_r": 0.3, "wrist_r": 0.1,
        "shoulder_l": -0.3, "elbow_l": 0.3, "wrist_l": 0.1,
        "hip_r": 0.4, "knee_r": 0.5, "ankle_r": 0.2,
        "hip_l": -0.4, "knee_l": 0.5, "ankle_l": 0.2,
    }
    angles = {}
    for k, (name, amp) in enumerate(amplitudes.items()):
        base = 0.6 if name.startswith("knee") else 0.0  # keep the knees flexed
        angles[name] = base + amp * np.sin(w * t + 0.3 * k)
    set_motion(hm, time=t, root_position=root, root_angle=root_angle, joint_angles=angles)
    return hm, t


def profile(fn: Callable[[], object], label: str, lines: int = 12) -> None:
    """Print the top ``lines`` entries (cumulative time) of a cProfile of ``fn``."""
    pr = cProfile.Profile()
    pr.enable()
    fn()
    pr.disable()
    out = io.StringIO()
    pstats.Stats(pr, stream=out).sort_stats("cumulative").print_stats(lines)
    print(f"--- profile: {label}")
    print(out.getvalue())


def main(argv: list[str] | None = None) -> dict[str, float]:
    """Run the benchmark, print the figures and return them (ms/frame)."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--frames", type=int, default=300, help="frames of the 17-DOF motion")
    ap.add_argument("--repeat", type=int, default=5, help="repetitions (best time is kept)")
    ap.add_argument("--profile", action="store_true", help="cProfile each stage of (b)")
    args = ap.parse_args(argv)
    figures: dict[str, float] = {}

    # ---------------------------------------------------------------- (a) gait pipeline
    trial = load_winter_trial()
    n_gait = trial.n_frames
    res = gait_inverse_dynamics(trial)
    model, kin = res.model.model, res.kinematics
    loads = [GlobalPointForce("foot_r", position=res.cop, force=res.grf)]
    t_total = best_time(lambda: gait_inverse_dynamics(trial), args.repeat)
    t_kin = best_time(lambda: analyse_kinematics(model, kin.t), args.repeat)
    t_id = best_time(
        lambda: inverse_dynamics(model, kin.q, kin.qd, kin.qdd, kin.t, loads=loads), args.repeat
    )
    figures["gait_total_ms_per_frame"] = 1e3 * t_total / n_gait
    figures["gait_kinematics_ms_per_frame"] = 1e3 * t_kin / n_gait
    figures["gait_id_ms_per_frame"] = 1e3 * t_id / n_gait
    print(f"(a) gait pipeline, Winter's trial: {n_gait} frames, 3 bodies, n_q = {model.n_q}")
    print(f"    whole pipeline        {figures['gait_total_ms_per_frame']:8.4f} ms/frame "
          f"({1e3 * t_total:.1f} ms)")
    print(f"    analyse_kinematics    {figures['gait_kinematics_ms_per_frame']:8.4f} ms/frame")
    print(f"    inverse_dynamics      {figures['gait_id_ms_per_frame']:8.4f} ms/frame")

    # ---------------------------------------------------------------- (b) 17-DOF model
    n = int(args.frames)
    hm, t = full_model_motion(n)
    m = hm.model
    kin17 = analyse_kinematics(m, t)
    t_kin17 = best_time(lambda: analyse_kinematics(m, t), args.repeat)
    t_id17 = best_time(lambda: inverse_dynamics(m, kin17.q, kin17.qd, kin17.qdd, t), args.repeat)
    t_id17_unchecked = best_time(
        lambda: inverse_dynamics(m, kin17.q, kin17.qd, kin17.qdd, t, constraint_tol=None),
        args.repeat,
    )
    figures["full_kinematics_ms_per_frame"] = 1e3 * t_kin17 / n
    figures["full_id_ms_per_frame"] = 1e3 * t_id17 / n
    figures["full_id_check_ms_per_frame"] = 1e3 * (t_id17 - t_id17_unchecked) / n
    print(f"(b) full model: {n} frames, {m.n_bodies} bodies, n_q = {m.n_q}, {m.dof} DOF "
          f"(max position residual {kin17.max_position_residual:.1e})")
    print(f"    analyse_kinematics    {figures['full_kinematics_ms_per_frame']:8.4f} ms/frame "
          f"({1e3 * t_kin17:.1f} ms)")
    ok = figures["full_id_ms_per_frame"] < TARGET_ID_MS_PER_FRAME
    print(f"    inverse_dynamics      {figures['full_id_ms_per_frame']:8.4f} ms/frame "
          f"({1e3 * t_id17:.1f} ms)  target < {TARGET_ID_MS_PER_FRAME} ms/frame: "
          f"{'met' if ok else 'NOT met'}")
    print(f"      its check of Φ(q, t) = 0 {figures['full_id_check_ms_per_frame']:8.4f} ms/frame "
          f"(best with it minus best without, constraint_tol=None)")
    if args.profile:
        profile(lambda: analyse_kinematics(m, t), "analyse_kinematics, 17 DOF")
        profile(
            lambda: inverse_dynamics(m, kin17.q, kin17.qd, kin17.qdd, t), "inverse_dynamics, 17 DOF"
        )
    return figures


if __name__ == "__main__":
    main()
