"""Running scenarios: scheduling and output only, no science.

Each scenario's study runs through :func:`musclealloc.studies.run` (``scn.spec``); the runner
writes the result's tables (CSV) and files (``.sto``, figures), ``summary.json`` with the
run-health checks of :mod:`musclealloc.app.health`, the report; it commits the folder atomically,
skips finished runs, shows progress and runs serially, in processes or on Dask.

Output layout of one scenario, ``OUT/<name>/`` (written to a hidden temporary folder
``OUT/.<name>.tmp-*`` and moved into place with :func:`os.replace` once complete, so an
interrupted run never leaves a half-written result and never damages a finished one)::

    summary.json                  "status": "complete" (every run-health check passed) or
                                  "flagged" (finished, a check failed: see "checks"), scenario,
                                  kind, started/finished (UTC),
                                  elapsed_s, settings (resolved) + settings_hash, muscles
                                  [{name, group, f0 (N)}], allocations {"<crit>__<solver>":
                                  {frames, frames_by_status, max_eom_residual,
                                  max_bound_violation, max_abs_reserve_Nm, total_solve_s,
                                  solve_ms_per_frame, objective_total, ...}}, timings_s per
                                  stage (setup, the study's stages, study_other, outputs,
                                  summary, report; they sum to total), files, report status
    joint_moments.csv             gait: time_s, stride_pct, hip_Nm, knee_Nm, ankle_Nm,
                                  support_Nm, ..., filter_edge
                                  (fccf.gait.pipeline.GaitResult.to_dataframe);
                                  model: time_s, stride_pct (empty), <driver>_Nm (the moment each
                                  angle driver applies to its body, CCW, without muscles)
    joint_moments_stride.csv      gait with a complete stride: the moments time-normalised to
                                  0, 1, ..., 100 % stride (fccf.gait.pipeline.GaitResult.per_stride)
    kinematics.csv                gait: time_s, stride_pct, thigh_angle_deg, knee_flexion_deg,
                                  ankle_dorsiflexion_deg; model: time_s, <body>_x_m, <body>_y_m,
                                  <body>_angle_deg
    muscle_geometry.csv           model: time_s, per muscle <m>_lmt_m, <m>_vmt_m_per_s,
                                  <m>_fce_N, <m>_fpe_N and <m>_r_<driver>_m (moment arm about
                                  each balanced driver, CCW moment on its distal body per N)
    curves.csv                    mtu: the swept variable first (lm_norm, or vm_norm for
                                  force_velocity), activation, the fixed one, l_mt_m,
                                  v_mt_m_per_s, fiber_length_m, fiber_velocity_m_per_s,
                                  cos_alpha, f_L, f_V, f_PE, f_active_N, f_passive_N, force_N,
                                  muscle; one row per muscle × activation × value
    allocation/<criterion>__<solver>/
        activations.csv           time_s, stride_pct, one column per muscle (dimensionless)
        forces.csv                time_s, stride_pct, one column per muscle (N)
        frames.csv                time_s, stride_pct, status, objective, eom_residual,
                                  solve_ms (each frame's own time) or solve_ms_share (its
                                  share of a joint solve or of the native polish),
                                  reserve_<balanced>_Nm..., bound_violation, frame,
                                  formulation, raw_status
        lambdas.csv               (output.lambdas) time_s, one column per multiplier
    report.html                   musclealloc.app.report.write_report (when available)

``stride_pct`` is empty (NaN) for non-gait scenarios. Numbers use ``output.float_format``;
missing values are empty cells.

A run is ``complete`` only when every run-health check of :mod:`musclealloc.app.health`
passed (among them: every allocated frame optimal, unless ``[checks] max_non_optimal_frames``
allows some); a run that finished with a failed check is ``flagged``, its files written as
usual, and the command's exit code says so (3). A scenario whose ``summary.json`` says
``complete`` or ``flagged`` with the same settings hash
(:attr:`musclealloc.app.scenario.Scenario.settings_hash`) is skipped unless ``force`` (its
problems are reported again). A failing
scenario yields a ``failed`` :class:`ScenarioOutcome` whose message is one line naming the
scenario file and the key; the others still run.

Backends (:func:`run_scenarios`): serial; ``jobs > 1`` parallel processes
(:class:`concurrent.futures.ProcessPoolExecutor`, spawn); ``dask`` = ``"local"`` (a
``distributed.LocalCluster``) or a scheduler address (workers must see ``OUT``). Dask is the
optional extra ``musclealloc[dask]``, imported only when asked for.
"""

from __future__ import annotations

import concurrent.futures as cf
import contextlib
import datetime as _dt
import importlib
import json
import math
import multiprocessing
import os
import platform
import shutil
import sys
import time
import traceback as _traceback
import uuid
import warnings
from collections.abc import Callable, Iterable, Iterator, Mapping, Sequence
from dataclasses import dataclass, field
from glob import escape as glob_escape
from pathlib import Path
from typing import Any, TextIO

import numpy as np
import pandas as pd

from musclealloc.app.health import Checks, checks, logged_warnings, warning_lines, warning_notices
from musclealloc.app.health import problems as problems_of
from musclealloc.app.scenario import InvalidScenario, Scenario
from musclealloc.exceptions import MuscleallocError, ScenarioError
from musclealloc.studies.base import StudyError, StudyResult, first_line, stage
from musclealloc.studies.base import run as run_study

__all__ = [
    "DASK_INSTALL_HINT",
    "Progress",
    "ScenarioOutcome",
    "RunReport",
    "run_scenario",
    "run_scenarios",
    "is_finished",
    "read_summary",
]

#: How to install the Dask backend (named in the error when it is missing).
DASK_INSTALL_HINT = 'pip install "musclealloc[dask]"'

SUMMARY = "summary.json"
#: ``summary.json`` statuses of a run that finished (its files written): ``complete`` (every
#: run-health check passed) and ``flagged`` (a check failed)
FINISHED = ("complete", "flagged")
#: entries of summary.json the runner writes after the study's (a study's ``notices`` are
#: merged into them); every other entry of :attr:`StudyResult.summary` is copied as it is
_RUN_ENTRIES = frozenset({"warnings", "checks", "notices", "timings_s", "report"})


# ---------------------------------------------------------------------------------------------
# Progress
# ---------------------------------------------------------------------------------------------
class Progress:
    """A one-line progress indicator on a stream (stderr by default).

    It prints only when ``enabled`` (default: the stream is a TTY); each update rewrites the
    line (``\\r`` + erase). Updates are throttled to ~10 per second.
    """

    def __init__(self, *, enabled: bool | None = None, stream: TextIO | None = None) -> None:
        self.stream = stream if stream is not None else sys.stderr
        if enabled is None:
            isatty = getattr(self.stream, "isatty", None)
            enabled = bool(isatty and isatty())
        self.enabled = enabled
        self.total = 0
        self.done = 0
        self.frames = 0
        self.prefix = ""
        self._last = 0.0
        self._dirty = False

    def start(self, total: int) -> None:
        """Begin a run of ``total`` scenarios."""
        self.total, self.done, self.frames = total, 0, 0

    def scenario(self, name: str) -> None:
        """A scenario starts (serial runs)."""
        self.prefix = f"[{self.done + 1}/{self.total}] {name}"
        self._write(self.prefix, force=True)

    def step(self, text: str) -> None:
        """A stage of the current scenario."""
        self._write(f"{self.prefix}: {text}")

    def finished(self, outcome: ScenarioOutcome) -> None:
        """A scenario ended (any backend)."""
        self.done += 1
        self.frames += outcome.n_frames
        self._write(f"[{self.done}/{self.total} scenarios, {self.frames} frames] "
                    f"{outcome.name}: {outcome.status}", force=True)

    def close(self) -> None:
        """End the line."""
        if self.enabled and self._dirty:
            self.stream.write("\r\x1b[K")
            self.stream.flush()
            self._dirty = False

    def _write(self, text: str, *, force: bool = False) -> None:
        if not self.enabled:
            return
        now = time.monotonic()
        if not force and now - self._last < 0.1:
            return
        self._last = now
        width = shutil.get_terminal_size((100, 20)).columns - 1
        self.stream.write("\r\x1b[K" + text[:width])
        self.stream.flush()
        self._dirty = True


class _NoProgress(Progress):
    def __init__(self) -> None:
        super().__init__(enabled=False, stream=sys.stderr)


# ---------------------------------------------------------------------------------------------
# Results
# ---------------------------------------------------------------------------------------------
@dataclass
class ScenarioOutcome:
    """What happened to one scenario.

    Attributes:
        name: scenario name.
        status: ``complete`` (every run-health check passed), ``flagged`` (finished with a failed
            check), ``skipped`` (finished before, same settings) or ``failed``.
        run_dir: ``OUT/<name>`` (None if the scenario was invalid before running).
        message: one line (the error for ``failed``).
        seconds: wall time (s).
        n_frames: frames analysed (0 when skipped/failed).
        source: the scenario file.
        more: further error lines (every configuration error of the file, one line each).
        config_error: the scenario was invalid before running, or its output folder is not a
            run of it (exit code 2).
        invalid: the scenario did not validate (its lines say INVALID, as ``validate``'s do).
        problems: one line per problem of a finished run (failed checks, non-optimal frames,
            data and solver warnings), as in ``summary.json`` ``checks`` and ``warnings``.
        checks_failed: number of failed checks (> 0: the command exits 3).
        traceback: the formatted traceback of a failure (shown with ``--debug``).
    """

    name: str
    status: str
    run_dir: Path | None
    message: str = ""
    seconds: float = 0.0
    n_frames: int = 0
    source: str = ""
    more: list[str] = field(default_factory=list)
    config_error: bool = False
    invalid: bool = False
    problems: list[str] = field(default_factory=list)
    checks_failed: int = 0
    traceback: str = ""

    @property
    def ok(self) -> bool:
        """Not failed."""
        return self.status != "failed"

    def line(self) -> str:
        """A one-line report."""
        if self.status == "failed":  # (INVALID: a scenario that did not validate)
            return f"{'INVALID' if self.invalid else 'FAILED'} {self.name}: {self.message}"
        n = self.checks_failed
        bad = f"{n} failed check{'s' if n != 1 else ''}" if n else ""
        if self.status == "skipped":
            extra = (f" (finished before{', flagged: ' + bad if n else ''}; same settings; "
                     "--force reruns)")
        else:
            # (a study of curves, kind mtu, has no frames: no "0 frames")
            frames = f", {self.n_frames} frames" if self.n_frames else ""
            extra = f" ({self.seconds:.2f} s{frames}{'; ' + bad if n else ''})"
        return f"{self.status:8s} {self.name} -> {self.run_dir}{extra}"

    def lines(self) -> list[str]:
        """:meth:`line`, then one line per further error or per problem."""
        if self.status == "failed":
            tag = "INVALID" if self.invalid else "FAILED"
            return [self.line(), *(f"{tag} {self.name}: {m}" for m in self.more)]
        return [self.line(), *(f"WARNING {self.name}: {m}" for m in self.problems)]


@dataclass
class RunReport:
    """Outcomes of :func:`run_scenarios`, in the order the scenarios were given."""

    outcomes: list[ScenarioOutcome] = field(default_factory=list)
    seconds: float = 0.0

    @property
    def failed(self) -> list[ScenarioOutcome]:
        """The failed outcomes."""
        return [o for o in self.outcomes if o.status == "failed"]

    @property
    def exit_code(self) -> int:
        """2 if a scenario was invalid (configuration), else 1 if one failed while running, else
        3 if a finished one (run now or skipped) has a failed run-health check, else 0."""
        if any(o.config_error for o in self.failed):
            return 2
        if self.failed:
            return 1
        return 3 if self.checks_failed else 0

    @property
    def checks_failed(self) -> int:
        """Failed checks over the finished (complete or skipped) scenarios."""
        return sum(o.checks_failed for o in self.outcomes if o.ok)

    def counts(self) -> dict[str, int]:
        """Outcomes per status (``refused``: failed before running, its output folder not
        this run's to write: exit 2, not 1)."""
        out = {"complete": 0, "flagged": 0, "skipped": 0, "failed": 0, "invalid": 0,
               "refused": 0}
        for o in self.outcomes:
            st = o.status
            if o.status == "failed" and o.invalid:
                st = "invalid"
            elif o.status == "failed" and o.config_error:
                st = "refused"
            out[st] = out.get(st, 0) + 1
        return out


# ---------------------------------------------------------------------------------------------
# Helpers
# ---------------------------------------------------------------------------------------------
@contextlib.contextmanager
def _stage(scn: Scenario, key: str, what: str | None = None) -> Iterator[None]:
    """Turn any error inside into a one-line :class:`ScenarioError` naming file and key
    (:func:`musclealloc.studies.base.stage`, with the scenario file)."""
    try:
        with stage(key, what):
            yield
    except StudyError as exc:
        raise scn.error(exc.key, exc.problem) from exc


def _json_safe(value: Any) -> Any:
    if isinstance(value, Mapping):
        return {str(k): _json_safe(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_json_safe(v) for v in value]
    if isinstance(value, np.ndarray):
        return _json_safe(value.tolist())
    if isinstance(value, np.generic):
        return _json_safe(value.item())
    if isinstance(value, float) and not math.isfinite(value):
        return None
    if isinstance(value, Path):
        return str(value)
    return value


def _write_json(path: Path, data: Mapping[str, Any]) -> None:
    text = json.dumps(_json_safe(data), indent=2, sort_keys=False, allow_nan=False)
    tmp = path.with_name(f".{path.name}.tmp")
    tmp.write_text(text + "\n", encoding="utf-8")
    os.replace(tmp, path)


def _write_csv(frame: pd.DataFrame, path: Path, float_format: str) -> None:
    """``frame`` as CSV, negative zeros written as 0 (a solver's −0.0 activation had been
    written ``-0``)."""
    path.parent.mkdir(parents=True, exist_ok=True)
    floats = frame.select_dtypes(include="float").columns
    if len(floats):
        vals = frame[floats].to_numpy()
        if bool((np.signbit(vals) & (vals == 0.0)).any()):
            frame = frame.copy()
            frame[floats] = vals + 0.0  # (−0.0 + 0.0 = +0.0; every other value unchanged)
    frame.to_csv(path, index=False, float_format=float_format, na_rep="")


def read_summary(run_dir: Path | str) -> dict[str, Any] | None:
    """The parsed ``summary.json`` of a run folder, or None if missing/unreadable.

    Args:
        run_dir: the run folder (``out/<scenario name>``).
    """
    try:
        return json.loads((Path(run_dir) / SUMMARY).read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return None


def is_finished(run_dir: Path | str, settings_hash: str) -> bool:
    """True if ``run_dir/summary.json`` says the run finished (``complete`` or ``flagged``) with
    this settings hash and every file it lists is still there (a run whose results were
    deleted is run again, not skipped).

    Args:
        run_dir: the run folder.
        settings_hash: the scenario's :attr:`Scenario.settings_hash`.
    """
    return _finished(read_summary(run_dir), settings_hash, Path(run_dir))


def _finished(summary: Mapping[str, Any] | None, settings_hash: str,
              run_dir: Path | None = None) -> bool:
    """:func:`is_finished` of a summary already read (``run_dir``: also every file it lists
    there)."""
    if not (bool(summary) and summary.get("status") in FINISHED
            and summary.get("settings_hash") == settings_hash):
        return False
    files = summary.get("files") if run_dir is not None else None
    return not files or all((run_dir / str(f)).is_file() for f in files)


# ---------------------------------------------------------------------------------------------
# The study of a scenario, and its outputs
# ---------------------------------------------------------------------------------------------
def _write_outputs(scn: Scenario, tmp: Path, result: StudyResult) -> None:
    """The result's files (``.sto``, figures), then its tables as CSV (``output.float_format``;
    missing values empty)."""
    fmt = scn.get("output.float_format")
    with _stage(scn, "output", "cannot write the files"):
        result.write_files(tmp)
    for rel, table in result.tables(lambdas=bool(scn.get("output.lambdas"))).items():
        with _stage(scn, "output", f"cannot write {rel}"):
            _write_csv(table, tmp / rel, fmt)


def _run_study(scn: Scenario, tmp: Path, progress: Progress, timings: dict[str, Any]
               ) -> StudyResult:
    """Run the scenario's study (:func:`musclealloc.studies.run`) and write its outputs."""
    t0 = time.perf_counter()
    try:
        result = run_study(scn.spec, progress=progress.step)
    except StudyError as exc:
        raise scn.error(exc.key, exc.problem) from exc
    whole = time.perf_counter() - t0
    timings.update(result.timings_s)
    # the study's time outside its own stages: its spec, the first import of its modules in
    # this process, the assembly of its result
    timings["study_other"] = max(whole - sum(result.timings_s.values()), 0.0)
    t0 = time.perf_counter()
    _write_outputs(scn, tmp, result)
    timings["outputs"] = timings.get("outputs", 0.0) + time.perf_counter() - t0
    return result


# ---------------------------------------------------------------------------------------------
# One scenario
# ---------------------------------------------------------------------------------------------
def _absolute_origin(origin: str) -> str:
    """``"suite <path>"`` / ``"sweep <path>"`` with the suite's path absolute (``"file"`` as it
    is)."""
    how, sep, path = origin.partition(" ")
    return f"{how} {os.path.abspath(path)}" if sep and how in ("suite", "sweep") else origin


def _now() -> str:
    return _dt.datetime.now(_dt.UTC).isoformat(timespec="seconds")


def _is_run_of(folder: Path, summary: Mapping[str, Any] | None, name: str) -> bool:
    """``folder`` is a run folder of the scenario ``name``: a folder (not a link) whose
    ``summary.json`` (``summary``, as read) names it (what :func:`_commit` may replace)."""
    if folder.is_symlink() or not folder.is_dir():
        return False
    return isinstance(summary, dict) and summary.get("scenario") == name


def _remove_stale(root: Path, name: str) -> None:
    """Remove the temporary folders of ``name`` left by runs that were killed (``.<name>.tmp-
    <pid>-*`` of a process that no longer exists, ``.<name>.old-*`` of an interrupted commit)."""
    for p in root.glob(f".{glob_escape(name)}.tmp-*"):
        pid = p.name[len(name) + 6:].split("-", 1)[0]
        if pid.isdigit() and not _alive(int(pid)):
            shutil.rmtree(p, ignore_errors=True)
    for p in root.glob(f".{glob_escape(name)}.old-*"):
        shutil.rmtree(p, ignore_errors=True)


def _alive(pid: int) -> bool:
    if pid == os.getpid():
        return True
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except OSError:  # (exists, another user's)
        return True
    return True


def _users_files(final: Path, previous: Mapping[str, Any] | None) -> list[str]:
    """The files of the run folder ``final`` that its run did not write (not in the previous
    summary's ``files``; hidden ones aside): the user's own, kept by a rerun."""
    if previous is None or not final.is_dir() or final.is_symlink():
        return []
    written = set(previous.get("files") or [])
    written.add(SUMMARY)
    return sorted(str(p.relative_to(final)) for p in final.rglob("*")
                  if p.is_file() and not p.is_symlink() and str(p.relative_to(final)) not in written
                  and not any(part.startswith(".") for part in p.relative_to(final).parts))


def _kept_name(folder: Path, rel: str) -> str:
    """``rel`` where the new run wrote no file of that name, else ``<stem>.kept<suffix>`` (or
    ``.kept2``, ...)."""
    if not (folder / rel).exists():
        return rel
    path = Path(rel)
    for k in range(1, 1000):
        cand = str(path.with_name(f"{path.stem}.kept{k if k > 1 else ''}{path.suffix}"))
        if not (folder / cand).exists():
            return cand
    raise OSError(f"no free name to keep {rel}")


def _commit(tmp: Path, final: Path, keep: Sequence[str] = ()) -> None:
    """Move the finished temporary folder into place (the old result is replaced; the files
    ``keep`` of the old folder, the user's own, are moved into the new one first)."""
    for rel in keep:
        dest = tmp / _kept_name(tmp, rel)
        dest.parent.mkdir(parents=True, exist_ok=True)
        shutil.copy2(final / rel, dest)
    old = None
    if final.exists():
        old = final.with_name(f".{final.name}.old-{uuid.uuid4().hex[:8]}")
        os.replace(final, old)
    os.replace(tmp, final)
    if old is not None:
        shutil.rmtree(old, ignore_errors=True)


def _report(tmp: Path, final: Path) -> dict[str, Any]:
    try:
        _report_module = importlib.import_module("musclealloc.app.report")
    except ImportError as exc:
        return {"file": None, "status": "unavailable",
                "note": f"musclealloc.report could not be imported ({exc}); report.html not "
                        "written"}
    try:
        path = _report_module.write_report(tmp, out=tmp / "report.html", folder=str(final))
    except Exception as exc:  # noqa: BLE001 - the results stay; the report status says why
        return {"file": None, "status": "failed",
                "note": f"{type(exc).__name__}: {first_line(str(exc))}"}
    return {"file": Path(path).name, "status": "written"}


def run_scenario(
    scn: Scenario | InvalidScenario,
    out: Path | str,
    *,
    force: bool = False,
    progress: Progress | None = None,
) -> ScenarioOutcome:
    """Run one scenario into ``out/<name>/`` (atomically); never raises for a scenario error.

    Args:
        scn: the scenario, or a suite's scenario that failed validation (reported as failed).
        out: the output root folder.
        force: re-run even when ``out/<name>`` holds a complete run of the same settings hash
            (else it is ``skipped``).
        progress: a progress indicator (default: none).

    Returns:
        :class:`ScenarioOutcome` (``complete``, ``flagged``, ``skipped`` or ``failed`` with a
        one-line message naming the file and the key).
    """
    progress = progress or _NoProgress()
    if isinstance(scn, InvalidScenario):
        lines = [ln.strip() for ln in str(scn.message).strip().splitlines() if ln.strip()]
        return ScenarioOutcome(scn.name, "failed", None, lines[0] if lines else "",
                               source=str(scn.source or ""), more=lines[1:], config_error=True,
                               invalid=True)
    root = Path(out)
    final = root / scn.name
    t_start = time.perf_counter()
    shash = scn.settings_hash
    previous = read_summary(final)  # (read once: the skip, and what a rerun may replace)
    if not force and _finished(previous, shash, final):
        problems, n_failed = problems_of(previous)
        return ScenarioOutcome(scn.name, "skipped", final, source=str(scn.source or ""),
                               problems=problems, checks_failed=n_failed)
    def refuse(message: str) -> ScenarioOutcome:  # (an output-path problem: nothing written)
        return ScenarioOutcome(scn.name, "failed", None, f"{scn.label}: {message}",
                               source=str(scn.source or ""), config_error=True)

    if (final.exists() or final.is_symlink()) and not _is_run_of(final, previous, scn.name):
        return refuse(f"{final} exists and is not a run of scenario {scn.name!r} (no "
                      "summary.json of it): it is left as it is; move it away or choose "
                      "another --out")
    tmp = root / f".{scn.name}.tmp-{os.getpid()}-{uuid.uuid4().hex[:8]}"
    try:
        root.mkdir(parents=True, exist_ok=True)
        _remove_stale(root, scn.name)
        tmp.mkdir()
    except OSError as exc:
        return refuse(f"cannot create {tmp}: {exc.strerror or exc}")
    started = _now()
    timings: dict[str, Any] = {"setup": time.perf_counter() - t_start}  # (the settings hash,
    # the folders)
    try:
        # every warning of the data layer (unit guesses, resampling, header mismatches) and of
        # numpy is recorded for summary.json and the console; none is silenced
        with warnings.catch_warnings(record=True) as caught, logged_warnings() as logged:
            warnings.simplefilter("always")
            study = _run_study(scn, tmp, progress, timings)
        t_summary = time.perf_counter()
        result = {**study.summary, "n_frames": study.n_frames}
        from musclealloc import __version__

        summary: dict[str, Any] = {
            "status": "complete",
            "scenario": scn.name,
            "kind": scn.kind,
            "description": scn.get("scenario.description") or "",
            # (absolute, as every path of the summary: the same from any folder)
            "source": os.path.abspath(scn.source) if scn.source else None,
            "origin": _absolute_origin(scn.origin),
            "settings_hash": shash,
            "settings": scn.settings,
            "data_files": {k: str(v) for k, v in scn.files.items()},
            "started": started,
            "finished": None,
            "elapsed_s": None,
            "versions": {"musclealloc": __version__, "python": platform.python_version(),
                         "numpy": np.__version__},
            "n_frames": result.get("n_frames", 0),
            "muscles": result.get("muscles", []),
            "allocations": result.get("allocations", {}),
        }
        for extra, value in result.items():  # the study's own entries (gait, curves, ...)
            if extra not in summary and extra not in _RUN_ENTRIES:
                summary[extra] = value
        summary["warnings"] = list(dict.fromkeys([*warning_lines(caught), *logged]))
        summary["checks"] = checks(Checks.from_settings(scn.settings.get("checks")), result)
        if not all(c["pass"] for c in summary["checks"]):
            summary["status"] = "flagged"
        summary["notices"] = [*(result.get("notices") or []),
                              *warning_notices(summary["warnings"])]
        summary["timings_s"] = timings
        timings["summary"] = time.perf_counter() - t_summary
        # the report reads this first write: timings_s of the analysis' stages, which the final
        # write below repeats unchanged and completes with "report" and "total" (= elapsed_s)
        _write_json(tmp / SUMMARY, summary)
        if scn.get("output.report"):
            progress.step("report")
            t0 = time.perf_counter()
            summary["report"] = _report(tmp, final)
            timings["report"] = time.perf_counter() - t0
        else:
            summary["report"] = {"file": None, "status": "disabled (output.report = false)"}
        timings["total"] = time.perf_counter() - t_start
        summary["finished"] = _now()
        summary["elapsed_s"] = timings["total"]
        summary["files"] = sorted(str(p.relative_to(tmp)) for p in tmp.rglob("*")
                                  if p.is_file() and not p.name.startswith("."))
        if SUMMARY not in summary["files"]:
            summary["files"].append(SUMMARY)
        # files the user put in the earlier run's folder are kept (not results of this run:
        # they are not in "files"), under their name or, where this run wrote one, .kept
        keep = _users_files(final, previous)
        if keep:
            summary["kept_files"] = {rel: _kept_name(tmp, rel) for rel in keep}
        _write_json(tmp / SUMMARY, summary)
        _commit(tmp, final, keep)
    except BaseException as exc:
        shutil.rmtree(tmp, ignore_errors=True)
        if isinstance(exc, KeyboardInterrupt | SystemExit):
            raise
        if isinstance(exc, ScenarioError):
            msg = first_line(str(exc))
        else:
            msg = first_line(f"{scn.label}: {type(exc).__name__}: {exc}")
        if previous and previous.get("status") in FINISHED:  # (left as it was)
            same = previous.get("settings_hash") == shash
            msg += (f" ({final} still holds an earlier run, {previous.get('status')}, "
                    + ("of the same settings)" if same else
                       "with other settings: not this one's results)"))
        return ScenarioOutcome(scn.name, "failed", final, msg, time.perf_counter() - t_start,
                               source=str(scn.source or ""), traceback=_traceback.format_exc())
    problems, n_failed = problems_of(summary)
    return ScenarioOutcome(scn.name, summary["status"], final, "", time.perf_counter() - t_start,
                           int(result.get("n_frames", 0)), str(scn.source or ""),
                           problems=problems, checks_failed=n_failed)


def _watch_parent(parent: int, every_s: float = 0.5) -> None:
    """A pool worker's initializer: a daemon thread that ends the worker when its parent is
    gone (a ``kill -9`` of ``musclealloc run --jobs 2`` had left the workers running, still
    committing scenarios, then idle for good). What it was writing stays a hidden temporary
    folder, which the next run removes."""
    import threading

    def watch() -> None:
        while True:
            time.sleep(every_s)
            if os.getppid() != parent:
                os._exit(1)

    threading.Thread(target=watch, name="watch-parent", daemon=True).start()


def _worker(scn: Scenario | InvalidScenario, out: str, force: bool) -> ScenarioOutcome:
    """Process/Dask entry point (top level: picklable)."""
    return run_scenario(scn, out, force=force)


# ---------------------------------------------------------------------------------------------
# Many scenarios
# ---------------------------------------------------------------------------------------------
#: how long ``--dask ADDRESS`` waits for its scheduler before the run is refused
DASK_CONNECT_TIMEOUT_S = 10.0


def _dask_client(address: str | None, jobs: int) -> tuple[Any, Any]:
    try:
        from dask.distributed import Client, LocalCluster
    except ImportError:
        raise MuscleallocError(
            f"the Dask backend needs dask.distributed, which is not installed: "
            f"{DASK_INSTALL_HINT}"
        ) from None
    if address in (None, "", "local"):
        cluster = LocalCluster(n_workers=max(jobs, 1), threads_per_worker=1, processes=True)
        return Client(cluster), cluster
    try:
        return Client(address, timeout=f"{DASK_CONNECT_TIMEOUT_S:g}s"), None
    except (OSError, TimeoutError) as exc:  # (distributed raises OSError on a timeout)
        raise MuscleallocError(f"--dask {address}: cannot connect to the scheduler "
                               f"({first_line(str(exc)) or type(exc).__name__})") from None


def run_scenarios(
    entries: Sequence[Scenario | InvalidScenario],
    out: Path | str,
    *,
    force: bool = False,
    jobs: int = 1,
    dask: str | None = None,
    progress: Progress | None = None,
    on_outcome: Callable[[ScenarioOutcome], None] | None = None,
) -> RunReport:
    """Run scenarios into ``out``; failures are reported, never raised.

    Args:
        entries: scenarios (invalid ones are reported as failed).
        out: output root; each scenario writes ``out/<name>/``.
        force: rerun finished scenarios.
        jobs: parallel processes (1: serial, in this process).
        dask: ``None`` (no Dask), ``"local"`` (a local cluster with ``jobs`` workers) or a
            scheduler address (``tcp://host:8786``).
        progress: the progress indicator (default: on stderr when it is a TTY).
        on_outcome: called with each outcome as it arrives.

    Raises:
        MuscleallocError: Dask requested but not installed (the message names
            :data:`DASK_INSTALL_HINT`).
    """
    progress = progress if progress is not None else Progress()
    t0 = time.perf_counter()
    started = _dt.datetime.now(_dt.UTC).replace(microsecond=0)
    entries = list(entries)
    outcomes: list[ScenarioOutcome | None] = [None] * len(entries)
    progress.start(len(entries))

    def record(i: int, o: ScenarioOutcome) -> None:
        outcomes[i] = o
        progress.finished(o)
        if on_outcome is not None:
            progress.close()
            on_outcome(o)

    out_s = str(Path(out))

    def collect(done: Iterable[Any], index: Mapping[Any, int]) -> None:
        """Record each finished future (Dask's or the pool's) as it arrives; one that raised
        (a lost or crashed worker) fails its scenario."""
        for fut in done:
            i = index[fut]
            try:
                o = fut.result()
            except Exception as exc:  # noqa: BLE001 - a lost worker fails its scenario
                o = _crashed(entries[i], out_s, exc)
            record(i, o)

    client = cluster = None
    try:
        # the scheduler first: one that cannot be reached leaves no output folder behind
        if dask is not None:
            client, cluster = _dask_client(dask, jobs)
        if any(not isinstance(e, InvalidScenario) for e in entries):  # (only invalid ones:
            Path(out_s).mkdir(parents=True, exist_ok=True)  # none runs, nothing is written)
        if client is not None:
            futures = {client.submit(_worker, e, out_s, force, pure=False): i
                       for i, e in enumerate(entries)}
            from dask.distributed import as_completed

            collect(as_completed(list(futures)), futures)
        elif jobs > 1 and len(entries) > 1:
            # the runs that finished before (and invalid entries) are said here, at once: no
            # worker process is started for them (every one skipped had still cost ~4 s of
            # pool start-up)
            todo = []
            for i, e in enumerate(entries):
                if isinstance(e, InvalidScenario) or (
                        not force and is_finished(Path(out_s) / e.name, e.settings_hash)):
                    record(i, run_scenario(e, out_s, force=force))
                else:
                    todo.append(i)
            ctx = multiprocessing.get_context("spawn")
            pool = cf.ProcessPoolExecutor(max_workers=max(1, min(jobs, len(todo))), mp_context=ctx,
                                          initializer=_watch_parent, initargs=(os.getpid(),))
            futs: dict[cf.Future, int] = {}
            try:
                futs = {pool.submit(_worker, entries[i], out_s, force): i for i in todo}
                collect(cf.as_completed(futs), futs)
            except KeyboardInterrupt:
                _stop_pool(pool, futs, entries, out_s, outcomes, record, started)
                raise
            pool.shutdown(wait=True)
        else:
            for i, e in enumerate(entries):
                progress.scenario(e.name)
                record(i, run_scenario(e, out_s, force=force, progress=progress))
    finally:
        progress.close()
        if client is not None:
            client.close()
        if cluster is not None:
            cluster.close()
    return RunReport([o for o in outcomes if o is not None], time.perf_counter() - t0)


def _stop_pool(pool: cf.ProcessPoolExecutor, futs: Mapping[cf.Future, int],
               entries: Sequence[Scenario | InvalidScenario], out: str,
               outcomes: list[ScenarioOutcome | None], record: Callable[[int, Any], None],
               started: _dt.datetime) -> None:
    """An interrupted parallel run: no scenario starts any more (the queued ones are
    cancelled, the workers stopped; a scenario they were running leaves no folder, as in a
    serial run: its temporary folder is removed), and the scenarios that finished before are
    recorded (shown) before the interrupt goes on."""
    for fut in futs:
        fut.cancel()
    workers = dict(getattr(pool, "_processes", None) or {})  # (no public way to stop them)
    for proc in workers.values():
        proc.terminate()
    pool.shutdown(wait=True, cancel_futures=True)
    for proc in workers.values():
        proc.join(timeout=5)
    for pid in workers:  # what a stopped worker was writing (run_scenario's temporary folders)
        for e in entries:
            for tmp in Path(out).glob(f".{e.name}.tmp-{pid}-*"):
                shutil.rmtree(tmp, ignore_errors=True)
    for fut, i in futs.items():
        if outcomes[i] is None and fut.done() and not fut.cancelled() \
                and fut.exception() is None:
            record(i, fut.result())
    # a worker stopped between committing its run folder and returning its outcome: the run is
    # there, finished during this run with these settings; it is recorded from its summary
    for i, e in enumerate(entries):
        if outcomes[i] is not None or isinstance(e, InvalidScenario):
            continue
        final = Path(out) / e.name
        summary = read_summary(final)
        if not _finished(summary, e.settings_hash):
            continue
        try:
            when = _dt.datetime.fromisoformat(summary["finished"])
        except (KeyError, TypeError, ValueError):
            continue
        if when >= started:
            problems, n_failed = problems_of(summary)
            record(i, ScenarioOutcome(e.name, summary["status"], final, "", 0.0,
                                      int(summary.get("n_frames", 0)), str(e.source or ""),
                                      problems=problems, checks_failed=n_failed))

def _crashed(entry: Scenario | InvalidScenario, out: str, exc: BaseException) -> ScenarioOutcome:
    src = getattr(entry, "source", None)
    return ScenarioOutcome(entry.name, "failed", Path(out) / entry.name,
                           first_line(f"{src}: worker failed: {type(exc).__name__}: {exc}"),
                           source=str(src or ""))
