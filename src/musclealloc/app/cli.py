"""The ``musclealloc`` command line.

Usage::

    musclealloc                                   run scenarios/winter_gait.toml into reports/
    musclealloc run [PATH ...] [--out DIR] [--force] [--jobs N] [--dask [ADDRESS]]
                    [--set SECTION.KEY=VALUE ...] [--quiet] [--allow-failed-checks]
                    [--debug]
    musclealloc report DIR ... [--out FILE.html]  report of one run / runs side by side
    musclealloc solvers                           installed solvers and the criteria they take
    musclealloc validate PATH ... [--set SECTION.KEY=VALUE ...]
                                                  check scenario/suite files, list the scenarios

``PATH`` is a scenario file, a suite file or a folder (its ``.toml`` files). With no ``PATH`` the
default scenario ``scenarios/winter_gait.toml`` of the current directory is run, or the packaged
copy when there is none. Every scenario writes ``DIR/<name>/`` (layout in
:mod:`musclealloc.app.runner`); finished scenarios with unchanged settings are skipped unless
``--force``. ``--jobs N`` runs N scenarios in parallel processes; ``--dask`` runs them on Dask
(a local cluster, or the scheduler at ADDRESS, or ``[run] dask`` of a suite, or the environment
variable ``MUSCLEALLOC_DASK_ADDRESS``; needs ``pip install "musclealloc[dask]"``).

Progress goes to stderr when it is a terminal (not with ``--quiet``); one line per scenario to
stdout; errors are one line each on stderr (every configuration error of a file, one line each),
never a traceback unless ``--debug`` asks for it. After a finished scenario, one ``WARNING`` line
per problem goes to stderr: a failed run-health check (non-optimal allocation frames with their
count and frame ranges, muscle forces above ``[checks] max_force_f0``, a peak vertical GRF
outside ``[checks] grf_bw_range``) and every warning of the data layer (unit guesses, resampled
GRF, header mismatches) or of a solver; they are also in ``summary.json`` (``checks``,
``warnings``). A run with a failed check is ``flagged`` (its ``summary.json`` status and its
line), never ``complete``.

Exit codes (:data:`EXIT_CODES`): 0 success; 1 a scenario failed while running (the others ran);
2 bad usage, configuration (a scenario or suite file, ``--set``) or output path (``--out`` an
existing file or a place that cannot be written; nothing is written then); 3 every scenario
finished but one is flagged, a run-health check failed (also one of a skipped, finished run;
``--allow-failed-checks`` exits 0 then, the runs still flagged); 130 interrupted. The first that
applies of 2, 1, 3 is the code.
"""

from __future__ import annotations

import argparse
import contextlib
import importlib
import os
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import Any, TextIO

from fccf.exceptions import FccfError
from musclealloc.exceptions import MuscleallocError

__all__ = ["main", "build_parser", "EXIT_CODES"]

#: Exit codes of the command line.
EXIT_CODES: dict[int, str] = {
    0: "success",
    1: "a scenario failed while running (the others ran)",
    2: "bad usage, configuration or output path (an invalid scenario writes nothing)",
    3: "a run is flagged: a run-health check failed (non-optimal frames, forces > F0 limit, "
       "...; --allow-failed-checks: exit 0)",
    130: "interrupted",
}

_COMMANDS = ("run", "report", "solvers", "validate", "scale")
_DASK_ENV = "MUSCLEALLOC_DASK_ADDRESS"


def build_parser() -> argparse.ArgumentParser:
    """The argument parser (sub-commands run, report, solvers, validate)."""
    from musclealloc import __version__

    codes = "; ".join(f"{k} {v}" for k, v in EXIT_CODES.items())
    parser = argparse.ArgumentParser(
        prog="musclealloc",
        description="Planar musculoskeletal scenarios: inverse dynamics and muscle force "
                    "allocation. With no command, runs the default scenario "
                    "(scenarios/winter_gait.toml) into reports/.",
        epilog=f"Exit codes: {codes}.",
    )
    parser.add_argument("--version", action="version", version=f"musclealloc {__version__}")
    parser.add_argument("--debug", action="store_true",
                        help="show the Python traceback of an error (any command)")
    sub = parser.add_subparsers(dest="command",
                                metavar="{run,report,solvers,validate,scale}")

    run = sub.add_parser("run", help="run scenarios and suites",
                         description="Run scenario files, suite files or folders of them.",
                         epilog=f"Exit codes: {codes}.")
    run.add_argument("paths", nargs="*", metavar="PATH",
                     help="scenario/suite file or folder (default: scenarios/winter_gait.toml)")
    run.add_argument("--out", "-o", default="reports", metavar="DIR",
                     help="output folder (default: reports)")
    run.add_argument("--force", action="store_true", help="rerun finished scenarios")
    run.add_argument("--jobs", "-j", type=int, default=None, metavar="N",
                     help="run N scenarios in parallel processes")
    run.add_argument("--dask", nargs="?", const="", default=None, metavar="ADDRESS",
                     help="run on Dask: a local cluster, or the scheduler at ADDRESS")
    run.add_argument("--set", action="append", default=[], metavar="SECTION.KEY=VALUE",
                     dest="overrides", help="override a scenario key (TOML value), repeatable")
    run.add_argument("--quiet", "-q", action="store_true",
                     help="no progress, print only failures and warnings")
    run.add_argument("--allow-failed-checks", action="store_true",
                     help="exit 0 even when a run-health check failed (non-optimal allocation "
                          "frames, muscle forces above [checks] max_force_f0, ...); the runs "
                          "still say flagged (default: exit 3, also for skipped finished runs)")
    # (what --strict asked for is now the default: a failed check exits 3; the flag is kept so
    # that scripts passing it still run)
    run.add_argument("--strict", action="store_true", help=argparse.SUPPRESS)
    run.add_argument("--debug", action="store_true",
                     help="show the Python traceback of a failed scenario or an error")

    rep = sub.add_parser("report", help="HTML report of runs, side by side",
                         description="Write an HTML report of one finished run, or compare "
                                     "several side by side.")
    rep.add_argument("dirs", nargs="+", metavar="DIR",
                     help="run folder (OUT/<name>) or an output folder holding several")
    rep.add_argument("--out", "-o", default=None, metavar="FILE.html",
                     help="output file (default: DIR/report.html for one run, else "
                          "comparison.html)")

    sub.add_parser("solvers", help="list the solvers and the criteria they can take")

    val = sub.add_parser("validate", help="check scenario and suite files")
    val.add_argument("paths", nargs="+", metavar="PATH")
    val.add_argument("--set", action="append", default=[], metavar="SECTION.KEY=VALUE",
                     dest="overrides", help="override a scenario key (TOML value), as run takes "
                                            "it, repeatable")
    sc = sub.add_parser(
        "scale", help="scale a generic OpenSim model to a subject (OpenSim's ScaleTool setup)",
        description="Scale a generic OpenSim model as OpenSim's ScaleTool does (its scale step: "
                    "measurements on a static trial, manual scales, the subject's mass) and its "
                    "marker placement (planar models), from its Setup_Scale.xml; writes the "
                    "scaled .osim.",
        epilog="Exit codes: 0 scaled; 2 bad setup, model or trial (nothing written); 3 written "
               "but incomplete (a measurement not used, a path's lengths not scaled: named).")
    sc.add_argument("setup", metavar="SETUP.xml", help="OpenSim ScaleTool setup file")
    sc.add_argument("--model", default=None, metavar="MODEL.osim",
                    help="generic model (default: the setup's model_file)")
    sc.add_argument("--static", default=None, metavar="STATIC.trc",
                    help="static trial (default: the setup's marker_file)")
    sc.add_argument("--mass", type=float, default=None, metavar="KG",
                    help="subject mass (default: the setup's mass)")
    sc.add_argument("--out", "-o", default=None, metavar="FILE.osim",
                    help="scaled model (default: the setup's output_model_file, the "
                         "MarkerPlacer's when it applies)")
    sc.add_argument("--scale-set", default=None, metavar="FILE.xml",
                    help="also write the factors as an OpenSim ScaleSet (default: the setup's "
                         "output_scale_file, if any; with --out, beside it)")
    return parser


def _cmd_scale(args: argparse.Namespace) -> int:
    """``musclealloc scale``: the scaled model written, its summary printed, warnings on
    stderr; 3 when incomplete."""
    import dataclasses
    import warnings
    from pathlib import Path

    from musclealloc.scaling import ScaleError, ScaleWarning, read_scale_setup, scale_model

    setup = read_scale_setup(args.setup)
    if args.mass is not None:
        setup = dataclasses.replace(setup, mass_kg=args.mass)
    placer = setup.marker_placement
    own = placer.output_model_file if placer is not None and placer.output_model_file else \
        setup.output_model_file
    out = Path(args.out) if args.out else own
    if out is None:
        raise ScaleError(f"{args.setup}: no output_model_file: name the scaled model (--out)")
    model = Path(args.model) if args.model else setup.model_file
    if model is not None and out.resolve() == model.resolve():
        raise ScaleError(f"{out}: is the generic model: name another output (--out)")

    def beside(p: Path | None) -> Path | None:  # (the setup's other outputs go beside --out)
        return None if p is None else (out.parent / p.name if args.out else p)

    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", ScaleWarning)
        scaled = scale_model(model, setup, static=args.static)
    for w in caught:
        if issubclass(w.category, ScaleWarning):
            sys.stderr.write(f"musclealloc: warning: {w.message}\n")
    out.parent.mkdir(parents=True, exist_ok=True)
    scaled.write(out)
    written = []
    # with the placement, OpenSim writes the scale step's model too (the ModelScaler's file)
    only = beside(setup.output_model_file) if scaled.scaled_only_text is not None else None
    if only is not None and only.resolve() != out.resolve():
        only.write_text(scaled.scaled_only_text, encoding="utf-8")
        written.append(only)
    sets = Path(args.scale_set) if args.scale_set else beside(setup.output_scale_file)
    if sets is not None:
        sets.write_text(scaled.scale_set_text(), encoding="utf-8")
        written.append(sets)
    pose = beside(placer.output_motion_file) if placer is not None else None
    if pose is not None and scaled.placement is not None and not scaled.placement.why_not:
        from fccf.motion.io import write_sto  # the static pose's coordinates, as OpenSim's

        t0 = placer.time_range[0] if placer.time_range else 0.0
        write_sto(pose, {"time": [t0], **{c: [v] for c, v in
                                          scaled.placement.coordinates.items()}},
                  name="static pose")
        written.append(pose)
    for line in scaled.summary():
        print(line)
    print(f"wrote {out}" + "".join(f" and {p}" for p in written)
          + ("" if scaled.complete else " (INCOMPLETE: see above)"))
    return 0 if scaled.complete else 3


def _err(stream: TextIO, text: str) -> None:
    stream.write(f"musclealloc: error: {text}\n")
    stream.flush()


def _normalise_argv(argv: Sequence[str]) -> list[str]:
    args = list(argv)
    if not args:
        return ["run"]
    first = args[0]
    if first in _COMMANDS or first in ("-h", "--help", "--version"):
        return args
    return ["run", *args]  # `musclealloc PATH ...` and `musclealloc --out X`


def _stdout_to_devnull() -> None:
    """Point stdout at the null device (a reader that closed the pipe, ``| head``): what is
    left to print is dropped, the runs and the exit code are unchanged (Python's own advice for
    SIGPIPE)."""
    try:
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
    except (OSError, ValueError):  # (no file descriptor: a replaced sys.stdout)
        pass


@contextlib.contextmanager
def _sigterm_as_interrupt():
    """SIGTERM (a batch scheduler's time limit) handled as Ctrl-C while a run goes on: the
    workers stopped, the finished scenarios shown, exit 130 (it had exited 143 with no word,
    the workers left running). Only in the main thread of the main process."""
    import signal

    pid = os.getpid()

    def handler(signum: int, frame: Any) -> None:
        if os.getpid() != pid:  # (a forked child: die as SIGTERM asks)
            signal.signal(signum, signal.SIG_DFL)
            os.kill(os.getpid(), signum)
            return
        raise KeyboardInterrupt

    try:
        previous = signal.signal(signal.SIGTERM, handler)
    except ValueError:  # (not the main thread: leave the signal alone)
        yield
        return
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, previous)


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``musclealloc`` console script; returns the exit code.

    Args:
        argv: the command-line arguments without the program name (default ``sys.argv[1:]``).
    """
    raw = list(sys.argv[1:] if argv is None else argv)
    debug = "--debug" in raw  # any position, any command (`musclealloc --debug` runs too)
    args_list = _normalise_argv([a for a in raw if a != "--debug"])
    parser = build_parser()
    try:
        args = parser.parse_args(args_list)
    except SystemExit as exc:  # argparse printed the usage error (2) or the help (0)
        return int(exc.code or 0)
    args.debug = debug
    try:
        if args.command == "solvers":
            return _cmd_solvers(sys.stdout)
        if args.command == "report":
            return _cmd_report(args)
        if args.command == "validate":
            return _cmd_validate(args)
        if args.command == "scale":
            return _cmd_scale(args)
        with _sigterm_as_interrupt():
            return _cmd_run(args)
    except KeyboardInterrupt:
        sys.stderr.write("\nmusclealloc: interrupted\n")
        return 130
    except FccfError as exc:  # musclealloc and fccf errors: usage, configuration, data
        if debug:
            raise
        for line in _lines(str(exc)):
            _err(sys.stderr, line)
        return 2
    except OSError as exc:  # a file or folder the command line named
        if debug:
            raise
        where = f"{exc.filename}: " if exc.filename else ""
        said = str(exc).strip()
        what = exc.strerror or (said.splitlines()[0] if said else "") or type(exc).__name__
        _err(sys.stderr, f"{where}{what}")
        return 2
    except Exception as exc:  # noqa: BLE001 - a bug: one line unless --debug
        if debug:
            raise
        _err(sys.stderr, f"internal error: {type(exc).__name__}: {_one_line(str(exc))} "
                         "(rerun with --debug for the traceback)")
        return 1


def _lines(text: str) -> list[str]:
    return [ln.strip() for ln in str(text).strip().splitlines() if ln.strip()] or [str(text)]


def _check_out_dir(out: Path) -> None:
    """``--out`` must be a folder that exists or can be created, and be writable.

    Raises:
        MuscleallocError: one line naming ``out`` (exit code 2); nothing is written then.
    """
    if out.exists() and not out.is_dir():
        raise MuscleallocError(f"--out {out}: exists and is not a folder (give a folder)")
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise MuscleallocError(f"--out {out}: cannot create the folder "
                               f"({exc.strerror or type(exc).__name__})") from None
    probe = out / f".musclealloc-write-test-{os.getpid()}"
    try:
        probe.write_bytes(b"")
        probe.unlink()
    except OSError as exc:
        raise MuscleallocError(f"--out {out}: cannot write in the folder "
                               f"({exc.strerror or type(exc).__name__})") from None


def _check_out_file(out: Path) -> None:
    """``report --out`` must be an ``.html`` file path in an existing, writable folder (so that
    it never replaces a run's ``summary.json``, tables or anything else)."""
    if out.suffix.lower() not in (".html", ".htm") and not out.is_dir():
        raise MuscleallocError(f"--out {out}: give an .html file (the report is HTML; another "
                               "file is not replaced)")
    if out.is_dir():
        raise MuscleallocError(f"--out {out}: is a folder (give a file name, e.g. "
                               "comparison.html)")
    parent = out.parent if str(out.parent) else Path(".")
    if not parent.is_dir():
        raise MuscleallocError(f"--out {out}: folder {parent} does not exist")
    if not os.access(parent, os.W_OK) or (out.exists() and not os.access(out, os.W_OK)):
        raise MuscleallocError(f"--out {out}: cannot write there (permission denied)")


def _one_line(text: str) -> str:
    lines = [ln.strip() for ln in text.strip().splitlines() if ln.strip()]
    return lines[0] if lines else text


# ---------------------------------------------------------------------------------------------
# run
# ---------------------------------------------------------------------------------------------
def _overrides(items: Sequence[str]) -> dict[str, Any]:
    from musclealloc.app.scenario import parse_override

    return dict(parse_override(s) for s in items)


def _cmd_run(args: argparse.Namespace) -> int:
    from musclealloc.app.runner import Progress, run_scenarios
    from musclealloc.app.scenario import (
        InvalidScenario,
        Suite,
        default_scenario_path,
        expand_paths,
    )

    overrides = _overrides(args.overrides)
    paths = [Path(p) for p in args.paths] or [default_scenario_path()]
    suite_run: dict[str, Any] = {}

    def on_suite(suite: Suite) -> None:
        for key, value in suite.run.items():
            if value is not None and key not in suite_run:
                suite_run[key] = value

    entries = expand_paths(paths, overrides=overrides, on_suite=on_suite)
    if args.jobs is not None and args.jobs < 1:
        raise MuscleallocError(f"--jobs must be >= 1, got {args.jobs}")
    jobs = args.jobs if args.jobs is not None else int(suite_run.get("jobs") or 1)
    if args.dask is None:
        dask = suite_run.get("dask")
    else:
        dask = args.dask or suite_run.get("dask") or os.environ.get(_DASK_ENV) or "local"
    quiet = bool(args.quiet)
    if any(not isinstance(e, InvalidScenario) for e in entries):  # (else nothing is written:
        _check_out_dir(Path(args.out))  # no folder made either)
    progress = Progress(enabled=False) if quiet else Progress()

    def show(outcome: Any) -> None:
        try:
            _show(outcome)
        except BrokenPipeError:  # (stdout closed early, `| head`: the runs go on unprinted)
            _stdout_to_devnull()

    def _show(outcome: Any) -> None:
        first, *rest = outcome.lines()
        if outcome.status == "failed":
            sys.stderr.write("".join(ln + "\n" for ln in (first, *rest)))
            if args.debug and outcome.traceback:
                sys.stderr.write(outcome.traceback)
            sys.stderr.flush()
            return
        if not quiet:
            sys.stdout.write(first + "\n")
            sys.stdout.flush()
        if rest:
            sys.stderr.write("".join(ln + "\n" for ln in rest))
            sys.stderr.flush()

    report = run_scenarios(entries, Path(args.out), force=args.force, jobs=jobs, dask=dask,
                           progress=progress, on_outcome=show)
    code = report.exit_code
    n_checks = report.checks_failed
    if not quiet:
        c = report.counts()
        checks = f", {n_checks} failed check{'s' if n_checks != 1 else ''}" if n_checks else ""
        where = (f"-> {args.out}" if Path(args.out).is_dir()
                 else f"(nothing written: {args.out} not made)")
        try:
            invalid = f", {c['invalid']} invalid" if c["invalid"] else ""
            if c["refused"]:  # (an output folder that is not a run: exit 2, as the line says)
                invalid += f", {c['refused']} refused (output folder)"
            sys.stdout.write(f"{c['complete']} complete, {c['flagged']} flagged, "
                             f"{c['skipped']} skipped, {c['failed']} failed{invalid}{checks} in "
                             f"{report.seconds:.1f} s {where}\n")
            sys.stdout.flush()
        except BrokenPipeError:
            _stdout_to_devnull()
    if code == 3:
        s = "s" if n_checks != 1 else ""
        if args.allow_failed_checks:
            sys.stderr.write(f"musclealloc: {n_checks} run-health check{s} failed "
                             "(--allow-failed-checks: exit 0)\n")
            return 0
        sys.stderr.write(f"musclealloc: {n_checks} run-health check{s} failed: the runs are "
                         "flagged, not complete (exit 3; --allow-failed-checks exits 0)\n")
    return code


# ---------------------------------------------------------------------------------------------
# report
# ---------------------------------------------------------------------------------------------
def _run_dirs(raw: Sequence[str]) -> list[Path]:
    out: list[Path] = []
    for d in raw:
        p = Path(d)
        if (p / "summary.json").is_file():
            out.append(p)
            continue
        # (not the hidden .<name>.tmp-* and .<name>.old-* folders of runs under way or killed)
        subs = sorted(s for s in p.glob("*") if not s.name.startswith(".")
                      and (s / "summary.json").is_file()) if p.is_dir() else []
        if not subs:
            raise MuscleallocError(f"{p}: not a finished run (no summary.json in it or in its "
                                   "sub-folders)")
        out.extend(subs)
    return out


def _cmd_report(args: argparse.Namespace) -> int:
    dirs = _run_dirs(args.dirs)
    try:
        report_module = importlib.import_module("musclealloc.app.report")
    except ImportError as exc:
        raise MuscleallocError(f"the HTML report module is not available ({exc})") from None
    if len(dirs) == 1:
        out = Path(args.out) if args.out else dirs[0] / "report.html"
        _check_out_file(out)
        path = report_module.write_report(dirs[0], out=out)
    else:
        out = Path(args.out) if args.out else Path("comparison.html")
        _check_out_file(out)
        path = report_module.compare_runs(dirs, out=out)
    sys.stdout.write(f"wrote {path} ({len(dirs)} run{'s' if len(dirs) > 1 else ''})\n")
    return 0


# ---------------------------------------------------------------------------------------------
# solvers
# ---------------------------------------------------------------------------------------------
def _cmd_solvers(stream: TextIO) -> int:
    from musclealloc.allocation import solvers
    from musclealloc.allocation.criteria import CRITERIA, make_criterion

    # criteria with the problem class they need (polynomial: p = 3 cones, p = 2 QP, p = 1 LP)
    needs = [(c, make_criterion(c).problem_class) for c in CRITERIA]
    needs += [("polynomial(p=2)", "QP"), ("polynomial(p=1)", "LP")]
    rows = [("solver", "installed", "version", "classes", "criteria")]
    for name in solvers.SOLVER_NAMES:
        try:
            info = solvers.get_solver(name)
        except MuscleallocError:
            info = None
        registry = getattr(solvers, "_REGISTRY", {})
        known = info or registry.get(name)
        classes = sorted(known.classes, key=("LP", "QP", "POW").index) if known else []
        crits = [c for c, cls in needs if cls in classes
                 and not (known and known.structured and c == "polynomial(p=1)")]  # (p > 1)
        rows.append((name, "yes" if info else "no", (info.version or "?") if info else "-",
                     " ".join(classes), ", ".join(crits) if info else
                     f"(not installed: {known.install})" if known else "(not installed)"))
    widths = [max(len(r[i]) for r in rows) for i in range(4)]
    for r in rows:
        stream.write("  ".join(r[i].ljust(widths[i]) for i in range(4)) + "  " + r[4] + "\n")
    defaults = []  # (as allocate picks them: the structured NATIVE for min/max and p > 1)
    for what, cls, structured in (("minmax", "LP", True), ("quadratic", "QP", True),
                                  ("cubic/polynomial(p>1)", "POW", True),
                                  ("polynomial(p=1)", "LP", False)):
        try:
            defaults.append(f"{what} {solvers.default_solver(cls, structured=structured)}")
        except MuscleallocError:
            defaults.append(f"{what}: none installed")
    stream.write("default: " + ", ".join(defaults) + "\n")
    return 0


# ---------------------------------------------------------------------------------------------
# validate
# ---------------------------------------------------------------------------------------------
def _cmd_validate(args: argparse.Namespace) -> int:
    from musclealloc.app.scenario import InvalidScenario, expand_paths

    skipped: list[tuple[str, str]] = []
    entries = expand_paths([Path(p) for p in args.paths], overrides=_overrides(args.overrides),
                           on_suite=lambda s: skipped.extend(s.skipped))
    bad = 0
    for e in entries:
        if isinstance(e, InvalidScenario):
            bad += 1
            for line in _lines(e.message):
                sys.stderr.write(f"INVALID {e.name}: {line}\n")
        else:
            sys.stdout.write(f"ok      {e.name} ({e.kind}, {e.source}) "
                             f"{e.settings_hash[:12]}\n")
    for name, reason in skipped:
        sys.stdout.write(f"skipped {name}: {_one_line(reason)}\n")
    return 2 if bad else 0


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
