"""Benchmark of the muscle force allocation, near its limit: ms per frame and ratios, one run.

Every row is timed ``--repeat`` times (min / median / max of the wall time of the whole
``allocate()`` call, divided by the frames); ratios use the medians measured in this run. Winter's
rows (section 1) are timed in interleaved rounds, every row once per round, and their ratios are
the median of the rounds' ratios: on this shared machine the speed changes up to 2x within
seconds, and rows timed one after the other had each met another phase. Section 1 ends with the
issue's goals for it (met or missed, on the medians), the machine's speed in the rounds, and the
cold Σa³ figure at the machine's normal speed (each round's sample scaled by the speed read just
before it, to 0.8 µs per numpy call: the part of the figure the code controls).

Every call is timed cold (the multipliers eliminated anew) unless a row says "warm" (the
elimination kept on the problem reused, as for a second criterion or solver on it).

1. **Winter** (the real problem: Winter's 2009 trial, the right-leg FCCF model, the 12 gait2392
   muscles spanning the ankle, the ankle driver balanced, the 70 frames of the stride):
   NATIVE (closed form; cold and warm), the CLARABEL path (block-diagonal solve + exact
   polish), the same without polish, and the cvxpy baseline (one DPP problem compiled once,
   re-solved per frame: ``cvxpy:CLARABEL``); min/max: NATIVE, the HiGHS path (LP + exact
   β* + native tie-break) and its cvxpy baseline. The activations of every row are compared
   with NATIVE's (max |Δa|).
2. **Synthetic, same sizes as whole-leg and whole-body problems**: 18 muscles × 10 balanced DOF
   (the size of OpenSim's gait10dof18musc), 50 × 10 and 200 × 14, at 70, 700 and 7000 frames,
   Σa² and Σa³ by NATIVE (batched projected dual Newton): ms/frame, the 7000/70 per-frame ratio
   (flat in frames?) and the peak memory per frame (tracemalloc).
3. **OpenSim 4.6 StaticOptimization** on gait10dof18musc (151 frames, 18 muscles, 10 DOF; see
   ``opensim_static_optimization.py``), when ``opensim`` is installed: its ms/frame at p = 2 and 3
   against NATIVE on the 18 × 10 synthetic problem at 151 frames, timed just before and just
   after each OpenSim run (the ratio: OpenSim over the mean of those two medians).

   The floor line: LAPACK's batched solve of the elimination alone, the whole elimination, and
   the machine's speed now (one numpy call on a 70 × 12 array: the rest of a cold NATIVE call
   is a fixed number of such calls, and on this shared machine their cost varies up to 2x from
   minute to minute).
4. **min/max with several balanced rows** (18 × 10, 50 × 10, 200 × 14 at 70 frames): NATIVE
   against the HiGHS path, with the number of frames NATIVE left to its LP fallback.

Writes ``benchmarks/out/bench_allocation.json``. Run::

    python benchmarks/bench_allocation.py [--repeat 5] [--no-opensim] [--quick]
    python benchmarks/bench_allocation.py --chunks      # frames per joint solve (crossover)
"""

from __future__ import annotations

import argparse
import json
import sys
import time
import tracemalloc
import warnings
from collections.abc import Callable
from pathlib import Path

import numpy as np

from musclealloc.allocation.core import allocate
from musclealloc.allocation.problem import AllocationProblem
from musclealloc.allocation.solvers import InaccurateSolutionWarning

OUT = Path(__file__).resolve().parent / "out"


def synthetic(n_frames: int, n_m: int, m: int, *, seed: int = 0, extra: int = 3
              ) -> AllocationProblem:
    """A feasible problem with ``m`` balanced driver multipliers and ``extra`` free ones.

    Built backwards (Φ_q = I, so λ = b + χᵀa): moment arms N(0, 3 cm) with 40 % of the
    muscle–joint pairs spanned, F0 in 300–3000 N, f_ce = F0·(0.6–1), f_pe ≤ 2 % F0, and the
    moments those muscles make at activations drawn in 0.05–0.5 (so every frame is feasible).
    """
    rng = np.random.default_rng(seed)
    n_q = m + extra
    f0 = rng.uniform(300.0, 3000.0, n_m)
    f_ce = f0 * rng.uniform(0.6, 1.0, (n_frames, n_m))
    f_pe = f0 * rng.uniform(0.0, 0.02, (n_frames, n_m))
    arms = rng.normal(0.0, 0.03, (m, n_m)) * (rng.uniform(size=(m, n_m)) < 0.4)
    chi = np.zeros((n_frames, n_m, n_q))
    chi[:, :, :m] = (arms[None] * f_ce[:, None, :]).transpose(0, 2, 1)
    chi[:, :, m:] = rng.normal(0.0, 20.0, (n_frames, n_m, extra))
    a_true = rng.uniform(0.05, 0.5, (n_frames, n_m))
    b = -np.einsum("kmq,km->kq", chi, a_true)
    phi = np.broadcast_to(np.eye(n_q), (n_frames, n_q, n_q)).copy()
    return AllocationProblem(phi_q=phi, chi=chi, b=b, f_ce=f_ce, f_pe=f_pe, f0=f0,
                             balanced=list(range(m)))


def timed(problem: AllocationProblem, repeat: int, *, cold: bool = True,
          cpu: list[float] | None = None, **kw: object) -> tuple[list[float], object]:
    """ms/frame (wall clock) of ``repeat`` calls, and the last result. ``cold``: every call
    eliminates the multipliers anew (the whole cost of a first allocation of a problem); else
    the elimination kept on the problem is reused (a second criterion or solver on the same
    problem). ``cpu``: a list that receives each call's CPU time of the process, ms/frame (all
    its threads: the cost of the call itself, robust to other tenants' load)."""
    out = []
    res = None
    for _ in range(repeat):
        if cold:
            problem.reduced_cache = None
        c0 = time.process_time()
        t0 = time.perf_counter()
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", InaccurateSolutionWarning)
            res = allocate(problem, **kw)
        out.append((time.perf_counter() - t0) * 1e3 / problem.n_frames)
        if cpu is not None:
            cpu.append((time.process_time() - c0) * 1e3 / problem.n_frames)
    return out, res


def mmm(x: list[float]) -> str:
    return f"{min(x):8.4f} {float(np.median(x)):8.4f} {max(x):8.4f}"


def _ok(res: object) -> str:
    c = res.status_counts()
    return f"{c['optimal']}/{res.n_frames}"


#: each Winter row's sample in a round: the median of as many consecutive calls as take about
#: this long (one call for the slow rows; ~10 for NATIVE's ~1 ms)
_ROUND_S = 0.010
#: the machine's normal speed: µs per numpy call on a 70 × 12 array (0.75–0.85 in its normal
#: phase, 1.4–2.0 in its slow one)
_NORMAL_US = 0.8
#: the goals of issue #10 on Winter's problem (ms/frame, median over the rounds)
_WINTER_GOALS = (("cubic/NATIVE", 0.02), ("minmax/NATIVE", 0.05), ("minmax/HIGHS", 0.15))


def _unit_us(x: np.ndarray, n: int = 2000) -> float:
    """The machine's speed now: µs per numpy call on ``x`` (a 70 × 12 array)."""
    t0 = time.perf_counter()
    for _ in range(n):
        x * x
    return (time.perf_counter() - t0) / n * 1e6


def winter(repeat: int, report: dict) -> None:
    """Winter's rows timed in ``repeat`` interleaved rounds: every row once per round (its
    sample: the median of the consecutive calls of about :data:`_ROUND_S`), so every row and
    every ratio sees the same phases of the shared machine (its speed changes up to 2x within
    seconds); ratios are the median of the rounds' ratios."""
    from musclealloc.studies.analysis import analyse_gait

    prob = analyse_gait(criteria=()).problem
    print(f"\n1. Winter: {prob.n_frames} frames, {prob.n_m} muscles, {prob.n_balanced} balanced "
          f"DOF (ms/frame: min median max over {repeat} interleaved rounds, wall clock; cpu "
          "med: the median of the same calls' CPU time)")
    rows = [
        ("cubic", "NATIVE", {"cold": False}),
        ("cubic", "NATIVE", {}),
        ("cubic", "CLARABEL", {}),
        ("cubic", "CLARABEL", {"polish": False}),
        ("cubic", "cvxpy:CLARABEL", {}),
        ("minmax", "NATIVE", {"cold": False}),
        ("minmax", "NATIVE", {}),
        ("minmax", "HIGHS", {}),
        ("minmax", "HIGHS", {"polish": False}),
        ("minmax", "cvxpy:HIGHS", {}),
    ]

    def label_of(solver: str, kw: dict) -> str:
        label = solver + (" (no polish)" if kw.get("polish") is False else "")
        return label + (" (warm)" if kw.get("cold") is False else "")

    calls: dict[str, int] = {}
    for crit, solver, kw in rows:  # warm up imports; how many calls make a round's sample
        allocate(prob.subset([0]), criterion=crit, solver=solver,
                 **{k: v for k, v in kw.items() if k != "cold"})
        t, _ = timed(prob, 1, criterion=crit, solver=solver, **kw)
        calls[f"{crit}/{label_of(solver, kw)}"] = max(
            1, min(20, round(_ROUND_S / (t[0] * prob.n_frames * 1e-3))))
    wall: dict[str, list[float]] = {k: [] for k in calls}
    cpu: dict[str, list[float]] = {k: [] for k in calls}
    last: dict[str, object] = {}
    x = np.random.default_rng(0).random((70, 12))
    units = []
    for _ in range(repeat):
        units.append(_unit_us(x))
        for crit, solver, kw in rows:
            key = f"{crit}/{label_of(solver, kw)}"
            c: list[float] = []
            t, last[key] = timed(prob, calls[key], criterion=crit, solver=solver, cpu=c, **kw)
            wall[key].append(float(np.median(t)))
            cpu[key].append(float(np.median(c)))
    print(f"{'criterion':<8}{'solver':<26}{'min':>8} {'median':>8} {'max':>8} {'cpu med':>8}  "
          "optimal   max|Δa| vs NATIVE")
    for crit, solver, kw in rows:
        key = f"{crit}/{label_of(solver, kw)}"
        res = last[key]
        ref = last[f"{crit}/NATIVE"]
        da = float(np.nanmax(np.abs(res.activations - ref.activations)))
        print(f"{crit:<8}{label_of(solver, kw):<26}{mmm(wall[key])} "
              f"{float(np.median(cpu[key])):8.4f}  {_ok(res):<8} {da:9.1e}")
        report.setdefault("winter", {})[key] = {
            "ms_per_frame": wall[key], "cpu_ms_per_frame": cpu[key],
            "calls_per_round": calls[key],
            "optimal": int(res.status_counts()["optimal"]),
            "frames": res.n_frames, "max_abs_da_vs_native": da,
            "max_rel_gap": float(np.nanmax(res.certificate.rel_gap))
            if np.any(np.isfinite(res.certificate.rel_gap)) else None}
    for crit, base in (("cubic", "CLARABEL"), ("cubic", "cvxpy:CLARABEL"),
                       ("minmax", "HIGHS"), ("minmax", "cvxpy:HIGHS")):
        per_round = np.divide(wall[f"{crit}/{base}"], wall[f"{crit}/NATIVE"])
        r = float(np.median(per_round))
        print(f"  ratio {crit}: {base} / NATIVE = {r:.1f}x (rounds {per_round.min():.1f}-"
              f"{per_round.max():.1f})")
        report["winter"][f"ratio {crit} {base}/NATIVE"] = r
    goals = []
    for key, goal in _WINTER_GOALS:
        med = float(np.median(wall[key]))
        goals.append(f"{key} {med:.4f} <= {goal:g} {'met' if med <= goal else 'MISSED'}")
        report["winter"][f"goal {key}"] = {"goal_ms_per_frame": goal, "median": med,
                                           "met": med <= goal}
    print("  goals (medians): " + "; ".join(goals))
    print(f"  the machine in the rounds: one numpy call on a 70 x 12 array {min(units):.2f}-"
          f"{max(units):.2f} µs")
    report["winter"]["numpy_call_us_rounds"] = units
    # each round's Σa³ NATIVE sample (timed right after the round's speed reading) at the
    # machine's normal speed, _NORMAL_US per call: the part of the goal the code controls
    scaled = [w * _NORMAL_US / u for w, u in zip(wall["cubic/NATIVE"], units, strict=True)]
    print(f"  cubic/NATIVE cold at {_NORMAL_US:g} µs per numpy call (each round scaled by its "
          f"reading): median {float(np.median(scaled)):.4f} ({min(scaled):.4f}-"
          f"{max(scaled):.4f})")
    report["winter"]["cubic/NATIVE at normal speed"] = scaled
    floor(prob, repeat, report)


def floor(prob: AllocationProblem, repeat: int, report: dict) -> None:
    """What the cold NATIVE call is made of, and the machine's speed now (same run): the
    elimination's LAPACK solve of the frames' ``Φ_qᵀ [λ0, B] = [b, χᵀ]`` alone, the whole
    elimination (with its check), and one numpy call on a ``(70, 12)`` array (the unit of the
    rest of the call, a fixed number of such calls: on this shared machine it varies up to 2x
    from minute to minute, and every ms/frame above with it)."""
    from musclealloc.allocation.elimination import reduce_multipliers

    phi_t = prob.phi_q_dense().transpose(0, 2, 1)
    rhs = np.concatenate([prob.b[:, :, None], prob.chi.transpose(0, 2, 1)], axis=2)

    def per_frame(fn: Callable[[], object], n: int = 20) -> float:
        out = []
        for _ in range(repeat):
            t0 = time.perf_counter()
            for _ in range(n):
                fn()
            out.append((time.perf_counter() - t0) * 1e3 / n / prob.n_frames)
        return float(np.median(out))

    def eliminate() -> None:
        prob.reduced_cache = None
        reduce_multipliers(prob)

    lapack = per_frame(lambda: np.linalg.solve(phi_t, rhs))
    elim = per_frame(eliminate)
    x = np.random.default_rng(0).random((70, 12))
    calls = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        for _ in range(2000):
            x * x
        calls.append((time.perf_counter() - t0) / 2000 * 1e6)
    unit = float(np.median(calls))
    print(f"  floor: LAPACK's solve of the {prob.n_frames} Φ_qᵀ alone {lapack:.4f} ms/frame; the "
          f"whole elimination {elim:.4f}; the machine now: one numpy call on a 70 x 12 array "
          f"{unit:.2f} µs")
    report["winter"]["floor"] = {"lapack_ms_per_frame": lapack, "elimination_ms_per_frame": elim,
                                 "numpy_call_us": unit}


def synthetic_sizes(repeat: int, frames: list[int], report: dict) -> dict[str, float]:
    print(f"\n2. Synthetic (NATIVE; ms/frame min median max over {repeat} runs; memory = "
          "tracemalloc peak / frames)")
    print(f"{'muscles x DOF':<14}{'frames':>7} {'crit':<6}{'min':>8} {'median':>8} {'max':>8}"
          f"  {'optimal':<11}{'KB/frame':>9}")
    out: dict[str, float] = {}
    for n_m, m in ((18, 10), (50, 10), (200, 14)):
        for crit in ("quadratic", "cubic"):
            per = {}
            for nf in frames:
                prob = synthetic(nf, n_m, m)
                t, res = timed(prob, repeat, criterion=crit, solver="NATIVE")
                tracemalloc.start()
                allocate(prob, criterion=crit, solver="NATIVE")
                peak = tracemalloc.get_traced_memory()[1]
                tracemalloc.stop()
                per[nf] = float(np.median(t))
                print(f"{f'{n_m} x {m}':<14}{nf:>7} {crit[:5]:<6}{mmm(t)}  "
                      f"{_ok(res):<11}{peak / nf / 1024:9.1f}")
                report.setdefault("synthetic", {})[f"{n_m}x{m}/{nf}/{crit}"] = {
                    "ms_per_frame": t, "optimal": int(res.status_counts()["optimal"]),
                    "frames": nf, "peak_kb_per_frame": peak / nf / 1024}
            if len(frames) > 1:
                ratio = per[max(frames)] / per[min(frames)]
                print(f"  {n_m} x {m} {crit}: per-frame cost at {max(frames)} / at "
                      f"{min(frames)} frames = {ratio:.2f}")
                report["synthetic"][f"{n_m}x{m}/{crit}/flatness"] = ratio
    # the size of OpenSim's problem: 151 frames, 18 muscles, 10 DOF
    prob = synthetic(151, 18, 10)
    for crit in ("quadratic", "cubic"):
        t, _ = timed(prob, repeat, criterion=crit, solver="NATIVE")
        out[crit] = float(np.median(t))
    return out


def minmax_sizes(repeat: int, report: dict) -> None:
    """min/max with several balanced rows: NATIVE (interior point for the partition, exact β*
    and tie-break, certificate) against the HiGHS path (LP + QP tie-break + exact polish); the
    frames NATIVE could not certify and left to its LP fallback are counted."""
    print(f"\n4. min/max, synthetic, 70 frames (ms/frame min median max over {repeat} runs)")
    print(f"{'muscles x DOF':<14}{'solver':<8}{'min':>8} {'median':>8} {'max':>8}  optimal  "
          "fallback  max|Δa| vs HIGHS path")
    for n_m, m in ((18, 10), (50, 10), (200, 14)):
        prob = synthetic(70, n_m, m)
        tn, rn = timed(prob, repeat, criterion="minmax", solver="NATIVE")
        th, rh = timed(prob, repeat, criterion="minmax", solver="HIGHS")
        fb = sum("fallback" in r for r in rn.raw_status)
        da = float(np.nanmax(np.abs(rn.activations - rh.activations)))
        print(f"{f'{n_m} x {m}':<14}{'NATIVE':<8}{mmm(tn)}  {_ok(rn):<8} {fb:>3}/70    {da:9.1e}")
        print(f"{'':<14}{'HIGHS':<8}{mmm(th)}  {_ok(rh):<8}")
        print(f"  ratio HIGHS path / NATIVE = {np.median(th) / np.median(tn):.1f}x")
        report.setdefault("minmax", {})[f"{n_m}x{m}"] = {
            "native_ms_per_frame": tn, "highs_ms_per_frame": th, "native_fallback": fb,
            "max_abs_da_vs_highs": da}


def opensim_same_size(native: dict[str, float], repeat: int, report: dict) -> None:
    """OpenSim's StaticOptimization at p = 2 and 3, and NATIVE on the same-size problem (18 ×
    10, 151 frames) timed just before and just after each OpenSim run: the ratio uses the mean
    of those two medians, so that both sides are measured at about the same machine speed (on
    this shared machine it changes up to 2× from minute to minute; section 2's figure is shown
    beside it)."""
    sys.path.insert(0, str(Path(__file__).resolve().parent))
    import opensim_static_optimization as oso

    print("\n3. OpenSim StaticOptimization on gait10dof18musc (151 frames), same run:")
    prob = synthetic(151, 18, 10)
    for p, crit in ((2, "quadratic"), (3, "cubic")):
        before = float(np.median(timed(prob, repeat, criterion=crit, solver="NATIVE")[0]))
        r = oso.main(["--p", str(p)])["runs"][f"p={p}"]
        after = float(np.median(timed(prob, repeat, criterion=crit, solver="NATIVE")[0]))
        adjacent = 0.5 * (before + after)
        ratio = r["ms_per_frame"] / adjacent
        print(f"  p = {p}: OpenSim {r['ms_per_frame']:.2f} ms/frame ({r['failed']} of "
              f"{r['frames']} frames failed); NATIVE 18 x 10 at 151 frames {before:.4f} "
              f"before, {after:.4f} after: {ratio:.0f}x (section 2: {native[crit]:.4f}, "
              f"{r['ms_per_frame'] / native[crit]:.0f}x)")
        report.setdefault("opensim", {})[f"p={p}"] = {
            "opensim_ms_per_frame": r["ms_per_frame"], "opensim_failed": r["failed"],
            "native_ms_per_frame_before": before, "native_ms_per_frame_after": after,
            "native_ms_per_frame_section2": native[crit], "ratio": ratio}


def chunks(repeat: int) -> None:
    """The crossover behind ``musclealloc.allocation.core._chunk_frames``: frames per joint
    solve."""
    import musclealloc.allocation.core as al

    print("\nframes per joint block-diagonal solve (70 frames, no polish; ms/frame, median of "
          f"{repeat}); 'auto' = the package's rule")
    cases = (("cubic", "CLARABEL"), ("quadratic", "CLARABEL"), ("quadratic", "OSQP"),
             ("minmax", "HIGHS"))
    sizes = ((12, 1), (50, 10), (200, 14))
    print(f"{'criterion/solver':<22}{'size':<10}" + "".join(f"{c:>9}" for c in
                                                         ("1", "4", "16", "70", "auto")))
    for crit, solver in cases:
        for n_m, m in sizes:
            prob = synthetic(70, n_m, m)
            row = []
            for chunk in (1, 4, 16, 70, None):
                al._CHUNK_OVERRIDE = chunk
                t, _ = timed(prob, repeat, criterion=crit, solver=solver, polish=False,
                             tie_break=False, batch=chunk != 1)
                row.append(float(np.median(t)))
            al._CHUNK_OVERRIDE = None
            print(f"{crit + '/' + solver:<22}{f'{n_m} x {m}':<10}"
                  + "".join(f"{v:9.3f}" for v in row))


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--no-opensim", action="store_true")
    ap.add_argument("--quick", action="store_true", help="70 and 700 frames only")
    ap.add_argument("--chunks", action="store_true",
                    help="only measure frames per joint solve for the conic/LP backends")
    args = ap.parse_args(argv)
    if args.chunks:
        chunks(args.repeat)
        return
    report: dict = {"repeat": args.repeat}
    winter(args.repeat, report)
    frames = [70, 700] if args.quick else [70, 700, 7000]
    native = synthetic_sizes(args.repeat, frames, report)
    minmax_sizes(args.repeat, report)
    if not args.no_opensim:
        try:
            import opensim  # noqa: F401
        except ImportError:
            print("\n3. OpenSim not installed: skipped (pip install -e '.[opensim]')")
        else:
            opensim_same_size(native, args.repeat, report)
    OUT.mkdir(exist_ok=True)
    (OUT / "bench_allocation.json").write_text(json.dumps(report, indent=1))
    print(f"\nwrote {OUT / 'bench_allocation.json'}")


if __name__ == "__main__":
    main()
