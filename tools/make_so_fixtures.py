"""Fixtures of OpenSim 4.6's StaticOptimization and Millard2012 curves (``osim_study`` tests).

Writes into ``tests/data/opensim/``:

* ``so_opensim_p2_activation.csv``, ``so_opensim_p2_force.csv``, ``so_opensim_p3_activation.csv``:
  OpenSim's ``<name>_StaticOptimization_activation.sto`` / ``_force.sto`` from an AnalyzeTool run
  with a StaticOptimization analysis (activation exponent 2 or 3, ``use_muscle_physiology`` on,
  the model's force set plus ``gait10dof_Reserve_Actuators.xml``, IK low-passed at 6 Hz, the
  ExternalLoads ``subject01_walk_grf.xml``, 0–2.5 s, convergence 1e-4, 100 iterations — the
  set-up of ``benchmarks/opensim_static_optimization.py``, whose worker runs it); columns
  ``time`` then OpenSim's column names, 10 significant digits.
* ``so_opensim_p3_strong_residuals_activation.csv``: p = 3 with FX, FY, MZ and the lumbar
  reserve at optimal force 1000 (their forces are fixed by their rows, so the muscles' optimum is
  the same problem's): the test of why OpenSim fails at p = 3 (``so_opensim_runs.json`` has its
  failures).
* ``so_opensim_runs.json``: per exponent the frames, the failed frames' times and the optimizer's
  messages (parsed from OpenSim's console output by that benchmark's ``parse_log``), and the first
  IPOPT lines of a failed frame.
* ``millard_curves.csv``: OpenSim's default ``ActiveForceLengthCurve``, ``FiberForceLengthCurve``
  (``calcValue``) at normalised fibre lengths 0.3–2.0 and ``ForceVelocityCurve`` at normalised
  velocities −1.1–1.1, the curves as a default ``Millard2012EquilibriumMuscle`` builds them, and
  the active curve with ``minimum_value`` 0 (gait10dof18musc's setting).

* ``osim_locked_lumbar_id.csv``, ``osim_locked_lumbar_so_activation.csv``: the model with
  ``lumbar_extension`` locked, 0–1 s: OpenSim's ID (which follows the IK file's lumbar values
  whatever the lock) and its SO at p = 2 (which holds the coordinate at its default 0 and
  gives it no equation: ``lumbar_extension_reserve`` is 0): :func:`run_locked_lumbar`.

Run (needs ``pip install -e ".[opensim]"``, ~1 min; ``--locked-only``: the locked-lumbar
fixtures alone, ~10 s)::

    python tools/make_so_fixtures.py
"""

from __future__ import annotations

import json
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np
import pandas as pd

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "benchmarks"))
sys.path.insert(0, str(ROOT / "src"))

from opensim_static_optimization import DEFAULT_DATA, parse_log  # noqa: E402

from fccf.motion.io import read_mot  # noqa: E402

FIXTURES = ROOT / "tests" / "data" / "opensim"
WORKER = ROOT / "benchmarks" / "opensim_static_optimization.py"


def run_so(p: float, out_dir: Path, convergence: float = 1e-4, max_iterations: int = 100
           ) -> tuple[pd.DataFrame, pd.DataFrame, str]:
    """OpenSim's SO over 0-2.5 s in a worker process; (activations, forces, console text)."""
    cmd = [sys.executable, str(WORKER), "--worker", "--p", f"{p:g}", "--final-time", "2.5",
           "--data", str(DEFAULT_DATA), "--results", str(out_dir),
           "--convergence", f"{convergence:g}", "--max-iterations", str(max_iterations)]
    proc = subprocess.run(cmd, capture_output=True, text=True, check=False)
    text = proc.stdout + proc.stderr
    if proc.returncode != 0:
        raise SystemExit(f"OpenSim SO p={p:g} failed:\n{text[-3000:]}")
    act = read_mot(out_dir / f"so_p{p:g}_StaticOptimization_activation.sto")
    force = read_mot(out_dir / f"so_p{p:g}_StaticOptimization_force.sto")
    return act, force, text


def run_so_strong_residuals(p: float, tmp: Path, strength: float = 1000.0) -> dict:
    """SO with the residuals FX, FY, MZ and the lumbar reserve (the columns no muscle can
    replace) at optimal force ``strength`` instead of 1-2: their controls become ~0.1 like the
    muscles' activations. Their rows fix their forces, so the muscles' optimum is unchanged.
    Writes the activations (``so_opensim_p3_strong_residuals_activation.csv``); returns
    parse_log's statistics."""
    import re
    import shutil

    data = tmp / "strong"
    shutil.copytree(DEFAULT_DATA, data)
    xml = (data / "gait10dof_Reserve_Actuators.xml").read_text()
    for name in ("FX", "FY", "MZ", "lumbar_extension_reserve"):
        xml = re.sub(rf'(name="{name}">.*?<optimal_force>)[^<]*(</optimal_force>)',
                     rf"\g<1>{strength:g}\g<2>", xml, count=1, flags=re.S)
    (data / "gait10dof_Reserve_Actuators.xml").write_text(xml)
    out = tmp / "strong_out"
    out.mkdir()
    cmd = [sys.executable, str(WORKER), "--worker", "--p", f"{p:g}", "--final-time", "2.5",
           "--data", str(data), "--results", str(out)]
    proc = subprocess.run(cmd, capture_output=True, text=True, check=False)
    text = proc.stdout + proc.stderr
    if proc.returncode != 0:
        raise SystemExit(f"OpenSim SO (strong residuals) failed:\n{text[-3000:]}")
    stats = parse_log(text)
    act = read_mot(out / f"so_p{p:g}_StaticOptimization_activation.sto")
    act.to_csv(FIXTURES / f"so_opensim_p{p:g}_strong_residuals_activation.csv", index=False,
               float_format="%.10g")
    return {k: stats[k] for k in ("frames", "failed", "failure_reasons")}


def curves() -> pd.DataFrame:
    import opensim as osim

    fl, fpe, fv = osim.ActiveForceLengthCurve(), osim.FiberForceLengthCurve(), \
        osim.ForceVelocityCurve()
    fl0 = osim.ActiveForceLengthCurve()
    fl0.setMinValue(0.0)  # gait10dof18musc's muscles set minimum_value 0
    x = np.linspace(0.3, 2.0, 341)
    v = np.linspace(-1.1, 1.1, 341)
    return pd.DataFrame({
        "lm_norm": x,
        "active_force_length": [fl.calcValue(float(a)) for a in x],
        "active_force_length_min0": [fl0.calcValue(float(a)) for a in x],
        "passive_force_length": [fpe.calcValue(float(a)) for a in x],
        "vm_norm": v,
        "force_velocity": [fv.calcValue(float(a)) for a in v],
    })


def lock(text: str, coordinate: str) -> str:
    """An ``.osim`` text with ``coordinate`` locked (its ``<locked>`` element set to true)."""
    i = text.index(f'<Coordinate name="{coordinate}"')
    j = text.index("</Coordinate>", i)
    block = text[i:j]
    if block.count("<locked>false</locked>") != 1:
        raise SystemExit(f"coordinate {coordinate}: no single <locked>false</locked>")
    return text[:i] + block.replace("<locked>false</locked>", "<locked>true</locked>") + text[j:]


def run_locked_lumbar(tmp: Path, final_time: float = 1.0) -> None:
    """``lumbar_extension`` locked (a one-line edit of ``subject01_scaled.osim``), 0–1 s:
    OpenSim's InverseDynamicsTool (``osim_locked_lumbar_id.csv``; 6 Hz, muscles excluded, as
    ``walk_Setup_ID.xml``) and its StaticOptimization at p = 2
    (``osim_locked_lumbar_so_activation.csv``; the worker's set-up)."""
    import shutil

    from opensim_reference import import_opensim, inverse_dynamics_tool

    data = tmp / "locked"
    shutil.copytree(DEFAULT_DATA, data)
    model = data / "subject01_scaled.osim"
    model.write_text(lock(model.read_text(), "lumbar_extension"))
    osim = import_opensim()
    gf, _ = inverse_dynamics_tool(osim, model, data / "subject01_walk_IK.mot", tmp, "id_locked",
                                  loads_xml=data / "subject01_walk_grf.xml", cutoff_hz=6.0,
                                  time_range=(0.0, final_time), exclude_muscles=True)
    gf.to_csv(FIXTURES / "osim_locked_lumbar_id.csv", index=False, float_format="%.10g")
    out = tmp / "so_locked"
    out.mkdir()
    cmd = [sys.executable, str(WORKER), "--worker", "--p", "2", "--final-time",
           f"{final_time:g}", "--data", str(data), "--results", str(out)]
    proc = subprocess.run(cmd, capture_output=True, text=True, check=False)
    if proc.returncode != 0:
        raise SystemExit("OpenSim SO (locked lumbar) failed:\n"
                         f"{(proc.stdout + proc.stderr)[-3000:]}")
    act = read_mot(out / "so_p2_StaticOptimization_activation.sto")
    act.to_csv(FIXTURES / "osim_locked_lumbar_so_activation.csv", index=False,
               float_format="%.10g")
    print(f"locked lumbar: ID {gf.shape[0]} frames, SO {act.shape[0]} frames")


def main() -> None:
    FIXTURES.mkdir(parents=True, exist_ok=True)
    if "--locked-only" in sys.argv[1:]:
        with tempfile.TemporaryDirectory() as tmp:
            run_locked_lumbar(Path(tmp))
        return
    runs: dict = {}
    with tempfile.TemporaryDirectory() as tmp:
        for p in (2.0, 3.0):
            d = Path(tmp) / f"p{p:g}"
            d.mkdir()
            act, force, text = run_so(p, d)
            (Path(tmp) / f"log{p:g}.txt").write_text(text)
            act.to_csv(FIXTURES / f"so_opensim_p{p:g}_activation.csv", index=False,
                       float_format="%.10g")
            if p == 2.0:
                force.to_csv(FIXTURES / f"so_opensim_p{p:g}_force.csv", index=False,
                             float_format="%.10g")
            stats = parse_log(text)
            lines = text.splitlines()
            ipopt = [ln for ln in lines if "EXIT" in ln or "Optimizer failed" in ln
                     or "IPOPT" in ln.upper()]
            stats["optimizer_messages_first"] = ipopt[:6]
            stats["rows"] = int(act.shape[0])
            runs[f"p={p:g}"] = stats
            print(f"p={p:g}: {stats['frames']} frames, {stats['failed']} failed, "
                  f"reasons {stats['failure_reasons']}")
    # p = 3 with the residuals and the lumbar reserve 1000x stronger: is the badly scaled
    # cost (|FX|^3 ~ 1.6e6 beside a^3 ~ 1e-3) why IPOPT fails?
    with tempfile.TemporaryDirectory() as tmp:
        runs["p=3 residuals and lumbar reserve at optimal force 1000"] = st = \
            run_so_strong_residuals(3.0, Path(tmp))
        print(f"p=3, strong residuals: {st['frames']} frames, {st['failed']} failed")
    with tempfile.TemporaryDirectory() as tmp:
        run_locked_lumbar(Path(tmp))
    import opensim

    runs["opensim_version"] = opensim.__version__
    (FIXTURES / "so_opensim_runs.json").write_text(json.dumps(runs, indent=1))
    curves().to_csv(FIXTURES / "millard_curves.csv", index=False, float_format="%.15g")
    print(f"fixtures written to {FIXTURES}")


if __name__ == "__main__":
    main()
