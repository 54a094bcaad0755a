"""Golden digests of every scenario's outputs: what ``tests/test_golden.py`` compares.

A *digest* of a run folder ``OUT/<name>/`` is a small JSON-able dict:

* ``files``: the sorted file names (``report.html`` and the ``.png`` figures by name only);
* ``tables``: for every ``.csv`` and ``.sto`` file, its row count, its column names in order and,
  per numeric column, ``[n_nan, min, max, mean, rows...]`` with the values of the rows at
  0, n/4, n/2, 3n/4 and n-1 (full precision, NaN as None); per text column, the count of each
  value;
* ``summary``: every leaf of ``summary.json`` flattened to dotted keys, without what depends on
  the machine, the clock or the folder (timings, start/end, versions, absolute paths, the
  resolved settings and their hash).

Columns and summary keys named in :data:`TIMING` are left out (wall-clock times); those in
:data:`NOISE` are round-off quantities (residuals, duality gaps, KKT errors near 1e-15) and are
compared as "still small" (:func:`compare`), not digit for digit. A number that is compared
with a threshold in the run (a check's ``value`` beside its ``threshold``) is compared at the
threshold's scale, as a table column is at its largest value: a residual check's value is the
KKT band edge ε plus round-off (``1e-4 + 3e-14``), whose last digits carry no meaning.

The scenarios are those of ``scenarios/`` (its sub-folders included, ``scenarios/models/`` holds
model and muscle-set files, not scenarios): :func:`scenario_paths`.
"""

from __future__ import annotations

import json
import math
import re
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

ROOT = Path(__file__).resolve().parents[1]
SCENARIOS = ROOT / "scenarios"
GOLDEN = Path(__file__).resolve().parent / "data" / "golden"

#: wall-clock columns and summary keys (left out of the digests)
TIMING = ("solve_ms", "solve_ms_share", "total_solve_s", "solve_ms_per_frame",
          "max_frame_solve_ms", "timings_s", "elapsed_s", "started", "finished")
#: summary keys left out: machine, folder and provenance (absolute paths)
NOT_COMPARED = ("versions", "source", "data_files", "settings", "settings_hash", "origin")
#: round-off quantities: compared as |new| <= max(NOISE_FLOOR, NOISE_FACTOR |golden|)
NOISE = ("eom_residual", "bound_violation", "duality_gap", "rel_duality_gap",
         "kkt_band_residual_Nm", "kkt_stationarity", "kkt_complementarity",
         "max_eom_residual", "max_bound_violation", "max_rel_duality_gap",
         "inverse_dynamics_residual")
NOISE_FLOOR = 1e-8
#: a number printed at round-off level inside a message (e.g. "6.04e-14 N"), masked when compared
_ROUNDOFF = re.compile(r"\b\d(?:\.\d+)?e-(?:09|[1-9]\d)\b")
NOISE_FACTOR = 100.0
#: relative tolerance of every other number (the CSVs hold 10 significant digits)
RTOL = 1e-9
#: absolute floor of every comparison: a difference this small is round-off of an SI quantity of
#: order one (a position in m, a force in N) whatever the column's own scale (e.g. a coordinate
#: that is zero to 1e-17 m in every frame)
ATOL = 1e-14


def scenario_paths() -> list[Path]:
    """Every scenario and suite file of ``scenarios/`` (recursively; ``models/`` excluded)."""
    return sorted(p for p in SCENARIOS.rglob("*.toml") if "models" not in p.relative_to(
        SCENARIOS).parts)


def _num(x: Any) -> float | None:
    x = float(x)
    return x if math.isfinite(x) else None


def _read_sto(path: Path) -> pd.DataFrame:
    lines = path.read_text(encoding="utf-8").splitlines()
    end = next(i for i, ln in enumerate(lines) if ln.strip().lower() == "endheader")
    header = lines[end + 1].split("\t")
    rows = [[float(v) for v in ln.split("\t")] for ln in lines[end + 2:] if ln.strip()]
    return pd.DataFrame(rows, columns=header)


def _table(frame: pd.DataFrame) -> dict[str, Any]:
    n = len(frame)
    picks = sorted({0, n // 4, n // 2, (3 * n) // 4, n - 1}) if n else []
    cols: dict[str, Any] = {}
    for name in frame.columns:
        if name in TIMING:
            continue
        col = frame[name]
        if pd.api.types.is_bool_dtype(col) or not pd.api.types.is_numeric_dtype(col):
            counts = col.fillna("").astype(str).value_counts()
            cols[name] = {"counts": {str(k): int(v) for k, v in sorted(counts.items())}}
            continue
        x = col.to_numpy(float)
        fin = x[np.isfinite(x)]
        stats = [int(np.count_nonzero(~np.isfinite(x)))]
        stats += ([_num(fin.min()), _num(fin.max()), _num(fin.mean())] if fin.size
                  else [None, None, None])
        stats += [_num(x[i]) for i in picks]
        cols[name] = stats
    return {"rows": n, "columns": [c for c in frame.columns if c not in TIMING], "stats": cols}


def _flatten(value: Any, prefix: str, out: dict[str, Any]) -> None:
    if isinstance(value, Mapping):
        for k, v in value.items():
            if k in TIMING or (not prefix and k in NOT_COMPARED):
                continue
            _flatten(v, f"{prefix}.{k}" if prefix else str(k), out)
    elif isinstance(value, list) and value and all(isinstance(v, Mapping) for v in value):
        for i, v in enumerate(value):
            _flatten(v, f"{prefix}[{i}]", out)
    elif isinstance(value, str):
        out[prefix] = value.replace(str(ROOT), "<root>")
    else:
        out[prefix] = value


def digest(run_dir: Path | str) -> dict[str, Any]:
    """The digest of one finished run folder (see the module docstring)."""
    run = Path(run_dir)
    files = sorted(str(p.relative_to(run)) for p in run.rglob("*") if p.is_file())
    tables: dict[str, Any] = {}
    for rel in files:
        p = run / rel
        if p.suffix == ".csv":
            tables[rel] = _table(pd.read_csv(p))
        elif p.suffix == ".sto":
            tables[rel] = _table(_read_sto(p))
    summary: dict[str, Any] = {}
    _flatten(json.loads((run / "summary.json").read_text(encoding="utf-8")), "", summary)
    return {"files": files, "tables": tables, "summary": summary}


def _leaf(key: str) -> str:
    return key.rsplit(".", 1)[-1].split("[")[0]


def _scale(summary: Mapping[str, Any], key: str) -> float:
    """The scale a summary number is read at: a value's threshold (``<x>.value`` beside a
    numeric ``<x>.threshold``, e.g. a run-health check), else 0 (the number itself)."""
    if not key.endswith(".value"):
        return 0.0
    threshold = summary.get(key[: -len("value")] + "threshold")
    ok = isinstance(threshold, int | float) and not isinstance(threshold, bool)
    return abs(float(threshold)) if ok else 0.0


def _close(new: Any, old: Any, key: str, noise: bool, scale: float = 0.0) -> bool:
    if isinstance(old, bool) or isinstance(new, bool) or not (
            isinstance(old, int | float) and isinstance(new, int | float)):
        if isinstance(old, list) and isinstance(new, list) and len(old) == len(new):
            return all(_close(a, b, key, noise, scale) for a, b in zip(new, old, strict=True))
        if isinstance(old, str) and isinstance(new, str):
            return _ROUNDOFF.sub("~0", new) == _ROUNDOFF.sub("~0", old)
        return new == old
    if noise or max(abs(new), abs(old)) <= NOISE_FLOOR:
        return abs(new) <= max(NOISE_FLOOR, NOISE_FACTOR * abs(old))
    return abs(new - old) <= RTOL * max(abs(old), abs(new), scale) + ATOL


def compare(new: Mapping[str, Any], old: Mapping[str, Any], *, scale_atol: float = RTOL
            ) -> list[str]:
    """Differences between two digests, one line each (empty: the same numbers).

    Numbers agree when ``|new - old| <= RTOL max(|new|, |old|) + scale_atol s + ATOL`` with
    ``s`` the largest finite |value| of the column's golden statistics (so that a value at
    round-off from zero, e.g. an activation of 1e-17, compares with the column's scale and not
    with itself);
    :data:`NOISE` columns and keys only have to stay small.
    """
    out: list[str] = []
    if list(new["files"]) != list(old["files"]):
        out.append(f"files: {new['files']} != {old['files']}")
    for name, ot in old["tables"].items():
        nt = new["tables"].get(name)
        if nt is None:
            out.append(f"{name}: missing")
            continue
        if nt["rows"] != ot["rows"] or nt["columns"] != ot["columns"]:
            out.append(f"{name}: rows/columns {nt['rows']} {nt['columns']} != "
                       f"{ot['rows']} {ot['columns']}")
            continue
        for col, os_ in ot["stats"].items():
            ns = nt["stats"][col]
            if isinstance(os_, Mapping):
                if ns != os_:
                    out.append(f"{name} {col}: {ns} != {os_}")
                continue
            noise = col in NOISE
            finite = [abs(v) for v in os_[1:] if v is not None]
            s = max(finite) if finite else 0.0
            if ns[0] != os_[0]:
                out.append(f"{name} {col}: {ns[0]} NaN != {os_[0]}")
                continue
            for what, a, b in zip(("min", "max", "mean", *[f"row{i}" for i in range(5)]),
                                  ns[1:], os_[1:], strict=False):
                if (a is None) != (b is None):
                    out.append(f"{name} {col} {what}: {a} != {b}")
                elif a is not None:
                    ok = (abs(a) <= max(NOISE_FLOOR, NOISE_FACTOR * abs(b))) if noise else (
                        abs(a - b) <= RTOL * max(abs(a), abs(b)) + scale_atol * s + ATOL)
                    if not ok:
                        out.append(f"{name} {col} {what}: {a!r} != {b!r}")
    for key, ov in old["summary"].items():
        if key not in new["summary"]:
            out.append(f"summary {key}: missing")
            continue
        nv = new["summary"][key]
        if not _close(nv, ov, key, _leaf(key) in NOISE, _scale(old["summary"], key)):
            out.append(f"summary {key}: {nv!r} != {ov!r}")
    for key in new["summary"]:
        if key not in old["summary"]:
            out.append(f"summary {key}: new key")
    return out


def run_all(out: Path | str, *, jobs: int = 1) -> dict[str, Path]:
    """Run every scenario of :func:`scenario_paths` into ``out``; name -> run folder.

    Raises AssertionError naming the scenarios that did not complete.
    """
    from musclealloc.app.runner import Progress, run_scenarios
    from musclealloc.app.scenario import expand_paths

    entries = expand_paths(scenario_paths())
    rep = run_scenarios(entries, out, force=True, jobs=jobs, progress=Progress(enabled=False))
    bad = [o.line() for o in rep.outcomes if o.status != "complete"]
    assert not bad, "\n".join(bad)
    return {o.name: Path(o.run_dir) for o in rep.outcomes}


def golden_file() -> Path:
    """The fixture file: every scenario's digest, by name."""
    return GOLDEN / "digests.json"


def write_golden(out: Path | str) -> Path:
    """Run every scenario into ``out`` and write :func:`golden_file` (compact JSON)."""
    runs = run_all(out)
    data = {name: digest(d) for name, d in sorted(runs.items())}
    path = golden_file()
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(data, separators=(",", ":"), sort_keys=True) + "\n",
                    encoding="utf-8")
    return path
