"""Benchmark of the main job: ``musclealloc`` with no argument (the default Winter scenario).

Each run is a fresh Python process started in a clean temporary folder (no ``scenarios/`` there,
so the packaged copy of ``winter_gait.toml`` runs into ``./reports``), exactly what a user gets
from typing ``musclealloc``. Printed: the wall time of the whole process (min / median / max over
the runs) and its phases:

* ``imports``: a separate fresh process timing ``import musclealloc.app.cli`` plus the modules the
  job imports when it runs (runner, scenario, analysis, allocate, report) — what the user pays
  before any computing;
* ``analysis``: ``summary.json`` ``timings_s`` of the run (load + inverse dynamics + allocation +
  its outputs), i.e. ``total - report``;
* ``report``: ``timings_s.report`` (rendering ``report.html``);
* ``outside``: wall - ``timings_s.total`` (interpreter start, imports, scenario validation,
  moving the result into place);
* ``cpu``: user + system CPU time of the process (``getrusage``), which other load on the machine
  inflates far less than the wall time.

A first, uncounted run writes the package's bytecode cache, as a user's first run does (its wall
time is printed apart); ``PYTHONDONTWRITEBYTECODE`` is removed from the runs' environment so
that the cache is written and used.

Run (from the repository, the worktree's ``src`` first on the path)::

    PYTHONPATH=$PWD/src python benchmarks/bench_main_job.py [--runs 5]
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

_IMPORTS = (
    "import time; t = time.perf_counter(); "
    "import musclealloc.app.cli, musclealloc.app.runner, musclealloc.app.scenario, "
    "musclealloc.studies.analysis, "
    "musclealloc.allocation.core, musclealloc.app.report; "
    "print(time.perf_counter() - t)"
)


def _env() -> dict[str, str]:
    env = dict(os.environ)
    src = str(Path(__file__).resolve().parents[1] / "src")
    env["PYTHONPATH"] = src + (os.pathsep + env["PYTHONPATH"] if env.get("PYTHONPATH") else "")
    env.setdefault("MPLBACKEND", "Agg")
    # a user's Python caches the package's bytecode after the first run; a shell that sets
    # PYTHONDONTWRITEBYTECODE (this sandbox does) would have every run recompile it (~0.2 s)
    env.pop("PYTHONDONTWRITEBYTECODE", None)
    return env


def _child_cpu() -> float:
    r = resource.getrusage(resource.RUSAGE_CHILDREN)
    return r.ru_utime + r.ru_stime


def _one_run(env: dict[str, str]) -> dict[str, float]:
    with tempfile.TemporaryDirectory(prefix="bench_main_job_") as d:
        c0 = _child_cpu()
        t0 = time.perf_counter()
        proc = subprocess.run([sys.executable, "-m", "musclealloc.app.cli"], cwd=d, env=env,
                              capture_output=True, text=True)
        wall = time.perf_counter() - t0
        cpu = _child_cpu() - c0
        if proc.returncode != 0:
            raise SystemExit(f"musclealloc exited {proc.returncode}: {proc.stderr.strip()}")
        s = json.loads((Path(d) / "reports" / "winter_gait" / "summary.json").read_text())
    tm = s["timings_s"]
    report = float(tm.get("report", 0.0))
    return {"wall": wall, "cpu": cpu, "analysis": float(tm["total"]) - report, "report": report,
            "outside": wall - float(tm["total"])}


def _imports(env: dict[str, str]) -> float:
    with tempfile.TemporaryDirectory() as d:
        out = subprocess.run([sys.executable, "-c", _IMPORTS], cwd=d, env=env,
                             capture_output=True, text=True, check=True).stdout
    return float(out.strip().splitlines()[-1])


def _stats(values: list[float]) -> str:
    return (f"min {min(values):6.3f}  median {statistics.median(values):6.3f}  "
            f"max {max(values):6.3f} s")


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=5, help="runs of the main job (default 5)")
    args = ap.parse_args(argv)
    env = _env()
    first = _one_run(env)  # warms the file-system cache and writes the bytecode (not counted)
    runs = [_one_run(env) for _ in range(args.runs)]
    imports = [_imports(env) for _ in range(args.runs)]
    print(f"musclealloc (default Winter scenario), {args.runs} runs, clean output folders")
    print(f"  wall      {_stats([r['wall'] for r in runs])}")
    print(f"  cpu       {_stats([r['cpu'] for r in runs])}   (user + system of the process: "
          "robust to other load)")
    print(f"  imports   {_stats(imports)}   (fresh process, the job's modules)")
    print(f"  analysis  {_stats([r['analysis'] for r in runs])}   (summary.json: total - report)")
    print(f"  report    {_stats([r['report'] for r in runs])}   (summary.json: report)")
    print(f"  outside   {_stats([r['outside'] for r in runs])}   (wall - summary.json total)")
    print(f"  first run {first['wall']:6.3f} s wall   (not counted: it compiles and caches the "
          "bytecode, as a user's first run does)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
