"""The allocation step every study shares: its spec, the plan of (criterion, solver) runs, one
loop over the runs, and the allocation outputs (tables and summary entries).

Arrays are frames first; ``activations``, ``forces``: ``(n_frames, n_muscles)`` (forces in N),
``reserves``: ``(n_frames, n_balanced)`` (N·m), times in s.
"""

from __future__ import annotations

import dataclasses
import math
import warnings
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any, ClassVar

import numpy as np
import pandas as pd

from musclealloc.allocation.tables import allocation_tables
from musclealloc.studies.base import (
    OrFalse,
    Step,
    StudyError,
    StudyErrors,
    check_fields,
    first_line,
    frame_ranges,
    largest_column,
    nanmax,
    repeated,
    setting,
    stage,
    toml_key,
    total_or_none,
)
from musclealloc.studies.keys import FileSettings, unknown

__all__ = [
    "AllocationSpec",
    "IncapableSolver",
    "plan_runs",
    "allocate_all",
    "allocation_key",
    "allocation_tables",
    "allocation_summary",
]

@dataclass(frozen=True)
class AllocationSpec:
    """The muscle allocation (``[allocation]``): criteria, solvers and the problem's options.

    ``runs`` is the plan of ``(criterion, solver)`` pairs; empty: :func:`plan_runs` (the
    scenario parser fills it in, so ``summary.json`` names the solvers chosen).

    A kind whose spec has a field of this type (``section("allocation")``) takes the
    ``[allocation]`` keys (``balanced`` only when the field names it: ``opt_in``), its rules
    (:meth:`check_file`), and the run-health checks of what every allocation's summary reports
    (:attr:`provides`).
    """

    #: the quantities of every allocation's ``summary.json`` entry that the run-health checks
    #: read (:func:`allocation_summary`): a kind with this spec provides them
    provides: ClassVar[tuple[str, ...]] = ("non_optimal_frames", "max_force_over_f0",
                                           "max_eom_residual", "max_bound_violation")

    criteria: tuple[str, ...] = field(default=("cubic", "minmax"), metadata=toml_key(
        "criteria", "criteria to run",
        allowed=("cubic", "quadratic", "polynomial", "minmax")))
    solver: str | None = field(default=None, metadata=toml_key(
        "solver", "one solver for every criterion"))
    solvers: Mapping[str, Any] | None = field(default=None, metadata=toml_key(
        "solvers", "criterion -> solver or [solvers]"))
    solver_settings: Mapping[str, Mapping[str, Any]] | None = field(default=None, metadata=toml_key(
        "solver_settings", "solver -> {setting = value}"))
    balanced: tuple[str, ...] | None = field(default=None, metadata=toml_key(
        "balanced", "joints/drivers the muscles balance (gait default: [ankle])",
        opt_in=True))
    epsilon_Nm: float = field(default=1e-4, metadata=toml_key(
        "epsilon", "|λ*| <= ε (N·m)", minimum=0.0))
    normalization: str = field(default="F0", metadata=toml_key(
        "normalization", "minmax normalisation", allowed=("F0", "strength")))
    p: float = field(default=3.0, metadata=toml_key(
        "p", "exponent of 'polynomial'", minimum=1.0))
    reserve_weight: OrFalse[float] = field(default=None, metadata=toml_key(
        "reserves", "reserve actuators: false | true | penalty weight",
        positive=True, file_default=False))
    reserve_penalty: str = field(default="L1", metadata=toml_key(
        "reserve_penalty", "reserve penalty: L1 (w Σ|ρ|) or quadratic (w Σρ²)",
        allowed=("L1", "quadratic")))
    method: str = field(default="auto", metadata=toml_key(
        "method", "formulation", allowed=("auto", "reduced", "full", "cvxpy")))
    batch: bool = field(default=True, metadata=toml_key(
        "batch", "one block-diagonal solve over frames"))
    polish: bool = field(default=True, metadata=toml_key(
        "polish", "other solvers' answers re-solved exactly on their active set"))
    tie_break: bool = field(default=True, metadata=toml_key(
        "tie_break", "minmax: the least Σa² of the min/max optima"))
    runs: tuple[tuple[str, str], ...] = field(default=(), metadata=setting(
        "runs", lambda runs: tuple((r["criterion"], r["solver"]) for r in runs)))

    def __post_init__(self) -> None:
        """The spec's own fields, as a scenario file's ``[allocation]`` is checked (a spec built
        in Python had been taken as it was and failed inside ``allocate``): each field's form,
        allowed values and bounds (:func:`~musclealloc.studies.base.check_fields`), at least one
        criterion and none twice, ``balanced`` not empty and no name twice, ``solver`` or
        ``solvers``, the plan of runs (:func:`plan_runs`: the solvers' names, each able to take
        its criterion), quadratic reserves not with minmax, and ``solver_settings``: solvers by
        name, tables of settings, the names each used solver takes.

        Raises:
            StudyError: naming the key (and the field where it is the field's alone).
        """
        check_fields(self, "allocation")
        _check_lists(self.criteria, self.balanced, "None")
        if self.solver is not None and self.solvers is not None:
            raise StudyError("allocation.solvers", _SOLVER_OR_SOLVERS)
        _check_reserve_penalty(self.reserve_penalty, self.reserve_weight, self.criteria)
        for run in self.runs:
            if not (isinstance(run, tuple | list) and len(run) == 2
                    and all(isinstance(x, str) for x in run)):
                raise StudyError("allocation.runs", f"must be (criterion, solver) pairs, got "
                                                    f"{run!r} (AllocationSpec.runs)")
        settings = self.solver_settings or {}
        _check_settings_tables(settings)
        if any(k != k.upper() for k in settings):  # solvers by name in any case, as in a file
            # (a lower-case key had been taken and then never looked up: its settings ignored)
            upper: dict[str, Mapping[str, Any]] = {}
            for k, v in settings.items():
                if k.upper() in upper:
                    raise StudyError(f"allocation.solver_settings.{k}",
                                     f"names solver {k.upper()} twice (keys differing in case "
                                     "only) (AllocationSpec.solver_settings)")
                upper[k.upper()] = v
            settings = upper
            object.__setattr__(self, "solver_settings", settings)
        if settings and self.method != "cvxpy":
            _check_settings_of({s for _, s in (self.runs or plan_runs(self))}, settings)
        elif not self.runs:
            plan_runs(self)

    @classmethod
    def check_file(cls, f: FileSettings) -> None:
        """Scenario-file rules of ``[allocation]`` (after the kind's): criteria, solver or
        solvers, the plan of runs (``allocation.runs``: :func:`plan_runs`; a solver that cannot
        take its criterion raises :class:`IncapableSolver`), the solver settings; ``reserves =
        true`` -> the default weight, ``false`` -> None.

        Args:
            f: the file's settings (every key checked on its own), completed in place.

        Raises:
            StudyError: naming the key at fault.
        """
        from musclealloc.allocation.solvers import get_solver

        al = f["allocation"]
        _check_lists(al["criteria"], al.get("balanced"), "omit the key")
        if al["reserves"] is True:
            from musclealloc.allocation.core import DEFAULT_RESERVE_WEIGHT

            al["reserves"] = DEFAULT_RESERVE_WEIGHT
        elif al["reserves"] is False:
            al["reserves"] = None
        _check_reserve_penalty(al["reserve_penalty"], al["reserves"], al["criteria"])
        if {"solver", "solvers"} <= f.given_in("allocation"):
            raise StudyError("allocation.solvers", _SOLVER_OR_SOLVERS)
        spec = cls(criteria=tuple(al["criteria"]), solver=al["solver"], solvers=al["solvers"],
                   p=al["p"], normalization=al["normalization"], method=al["method"])
        runs = [{"criterion": c, "solver": n} for c, n in plan_runs(spec)]
        per = {c: [get_solver(n).name for n in (v if isinstance(v, list) else [v])]
               for c, v in (al["solvers"] or {}).items()}
        if al["solver"] is not None:
            al["solver"] = get_solver(al["solver"]).name
        al["solvers"] = per or None
        settings = al["solver_settings"] or {}
        _check_settings_tables(settings)
        al["solver_settings"] = {k.upper(): dict(v) for k, v in settings.items()} or None
        if al["method"] != "cvxpy":  # (with cvxpy: keyword arguments of cvxpy's solve)
            _check_settings_of({r["solver"] for r in runs}, settings)
        al["runs"] = runs

    def planned(self) -> AllocationSpec:
        """This spec with :attr:`runs` filled in (:func:`plan_runs`) when empty."""
        if self.runs:
            return self
        return dataclasses.replace(self, runs=tuple(plan_runs(self)))

    def settings_of(self, solver: str) -> Mapping[str, Any] | None:
        """The settings given for ``solver`` (or None)."""
        return (self.solver_settings or {}).get(solver)

    def without_effect(self) -> list[str]:
        """One line per setting off its default that no planned run uses (``p`` without
        ``polynomial``, ``normalization`` without ``minmax``, ``reserve_penalty`` without
        reserves, ``polish = false`` when every run is NATIVE's or the cvxpy baseline's,
        ``tie_break = false`` without a minmax run by another solver than NATIVE):
        :func:`allocate_all` warns with each, so the run's summary says so."""
        out = []
        crit = set(self.criteria)
        if self.p != AllocationSpec.p and "polynomial" not in crit:
            out.append(f"allocation.p = {self.p:g} has no effect: only 'polynomial' uses it, "
                       "and allocation.criteria does not name it")
        if self.normalization != AllocationSpec.normalization and "minmax" not in crit:
            out.append(f"allocation.normalization = {self.normalization!r} has no effect: only "
                       "'minmax' uses it, and allocation.criteria does not name it")
        if self.reserve_penalty != AllocationSpec.reserve_penalty and self.reserve_weight is None:
            out.append(f"allocation.reserve_penalty = {self.reserve_penalty!r} has no effect "
                       "without reserves (allocation.reserves is off)")
        runs = self.planned().runs
        dpp = [r for r in runs if self.method == "cvxpy" or r[1].startswith("cvxpy:")]
        polished = [r for r in runs if r[1] != "NATIVE" and r not in dpp]
        if not self.polish and not polished:
            out.append("allocation.polish = false has no effect: only the answers of a solver "
                       "other than NATIVE are polished (not the cvxpy baseline's), and no run "
                       "uses one")
        if not self.tie_break and not any(c == "minmax" for c, _ in polished + dpp):
            out.append("allocation.tie_break = false has no effect: only a minmax run by a "
                       "solver other than NATIVE (which always breaks the tie) can leave it out"
                       + ("" if "minmax" in crit else
                          ", and allocation.criteria does not name minmax"))
        return out


_SOLVER_OR_SOLVERS = "give either solver (all criteria) or solvers (per criterion)"


def _check_lists(criteria: Sequence[str], balanced: Sequence[str] | None, default: str) -> None:
    """At least one criterion and none twice; ``balanced`` (None: the kind's default) not
    empty, no name twice. ``default``: how the kind's default is asked for (``"omit the
    key"``, ``"None"``).

    Raises:
        StudyError: at ``allocation.criteria`` or ``allocation.balanced``.
    """
    if not criteria:
        raise StudyError("allocation.criteria", "must name at least one criterion")
    if len(set(criteria)) != len(criteria):
        raise StudyError("allocation.criteria", f"has duplicates: {criteria}")
    if balanced is not None and not balanced:
        raise StudyError("allocation.balanced", "must name at least one joint or driver "
                                                f"({default} for the kind's default)")
    twice = repeated(balanced)
    if twice:
        raise StudyError("allocation.balanced", f"names {', '.join(map(repr, twice))} twice")


def _check_reserve_penalty(penalty: str, reserves: Any, criteria: Sequence[str]) -> None:
    """Quadratic reserves do not go with minmax (``allocate`` refuses it when it runs).

    Raises:
        StudyError: at ``allocation.reserve_penalty``.
    """
    if penalty == "quadratic" and reserves not in (None, False) and "minmax" in criteria:
        raise StudyError("allocation.reserve_penalty",
                         "quadratic reserves do not go with minmax (its reserves are "
                         "L1-penalised): use reserve_penalty = \"L1\", or drop minmax from "
                         "allocation.criteria")


def _check_settings_tables(settings: Mapping[str, Any]) -> None:
    """``solver_settings``: each key a solver's name (any case), each value a table.

    Raises:
        StudyError: at ``allocation.solver_settings.<solver>``.
    """
    from musclealloc.allocation.solvers import SOLVER_NAMES

    for sname, opts in settings.items():
        key = f"allocation.solver_settings.{sname}"
        if not isinstance(sname, str) or sname.upper() not in SOLVER_NAMES:
            raise unknown(key, sname, list(SOLVER_NAMES), "solver")
        if not isinstance(opts, Mapping):
            raise StudyError(key, f"must be a table of settings, got {opts!r}")


def _check_settings_of(used: set[str], settings: Mapping[str, Any]) -> None:
    """:func:`_check_setting_names` of every solver in ``used`` that ``settings`` (solver ->
    its settings, as written) gives settings for (an unused solver's package is not imported).

    Raises:
        StudyError: one solver at fault; :class:`~musclealloc.studies.base.StudyErrors`: one
            error per solver at fault (a file reports each on its own line).
    """
    errors: list[StudyError] = []
    for sname, opts in settings.items():
        if sname.upper() in used:
            try:
                _check_setting_names(f"allocation.solver_settings.{sname}", sname, opts)
            except StudyError as exc:
                errors.append(exc)
    StudyErrors.of(errors)


def _check_setting_names(key: str, solver: str, settings: Mapping[str, Any]) -> None:
    """Refuse a setting the solver does not take, where its names are known without solving
    (:func:`musclealloc.allocation.solvers.unknown_settings`): one error at ``key`` naming each
    unknown name and the closest names the solver takes.

    Raises:
        StudyError: at ``key`` (``allocation.solver_settings.<solver>``).
    """
    from musclealloc.allocation.solvers import get_solver, unknown_settings

    bad = unknown_settings(solver, settings)
    if not bad:
        return
    name = get_solver(solver).name
    if get_solver(solver).structured:
        raise StudyError(key, f"solver {name} takes no settings (got "
                              f"{', '.join(repr(b) for b, _ in bad)}): its tolerances are fixed "
                              "(docs/allocation.md)")
    parts = [f"{b!r} (closest: {', '.join(map(repr, near))})" if near else f"{b!r} (no close name)"
             for b, near in bad]
    if len(bad) == 1:  # (the key itself: allocation.solver_settings.<solver>.<name>)
        raise StudyError(f"{key}.{bad[0][0]}", f"unknown {name} setting {parts[0]}")
    raise StudyError(key, f"unknown {name} settings {', '.join(parts)}")


class IncapableSolver(StudyError):
    """A solver cannot take a criterion (a sweep may skip the point)."""


def plan_runs(spec: AllocationSpec) -> list[tuple[str, str]]:
    """The ``(criterion, solver)`` pairs to run: per criterion the solvers of ``solvers``, else
    ``solver``, else the default solver of its problem class (NATIVE where it applies).

    Args:
        spec: the ``[allocation]`` settings (``criteria``, ``solver``, ``solvers``).

    Raises:
        StudyError: an unknown criterion or solver (naming ``allocation.<key>``).
        IncapableSolver: a solver that cannot take its criterion.
    """
    from musclealloc.allocation.criteria import make_criterion
    from musclealloc.allocation.solvers import check_criterion, default_solver, get_solver
    from musclealloc.exceptions import AllocationError, SolverError

    def solver_name(key: str, name: Any) -> str:
        if not isinstance(name, str):
            raise StudyError(key, f"must be a solver name (string), got {name!r}")
        try:
            return get_solver(name).name
        except SolverError as exc:
            raise StudyError(key, str(exc)) from None

    per: dict[str, list[str]] = {}
    for crit, names in (spec.solvers or {}).items():
        if crit not in spec.criteria:
            import difflib

            hint = difflib.get_close_matches(crit, list(spec.criteria), n=1)
            more = f"; did you mean {hint[0]!r}?" if hint else ""
            raise StudyError(f"allocation.solvers.{crit}",
                             f"unknown criterion (not in allocation.criteria) {crit!r} "
                             f"(allowed: {', '.join(spec.criteria)}){more}")
        items = names if isinstance(names, list | tuple) else [names]
        if not items:
            raise StudyError(f"allocation.solvers.{crit}", "must name at least one solver")
        per[crit] = [solver_name(f"allocation.solvers.{crit}", n) for n in items]
    runs: list[tuple[str, str]] = []
    for crit in spec.criteria:
        try:
            c = make_criterion(crit, p=spec.p, normalization=spec.normalization)
        except AllocationError as exc:
            raise StudyError("allocation.criteria", str(exc)) from None
        if crit in per:
            names, key = per[crit], f"allocation.solvers.{crit}"
        elif spec.solver is not None:
            names, key = [solver_name("allocation.solver", spec.solver)], "allocation.solver"
        else:
            try:
                native_ok = (c.is_minmax or c.p > 1.0) and spec.method != "cvxpy"
                names = [default_solver(c.problem_class, structured=native_ok)]
                key = "allocation.criteria"
            except SolverError as exc:
                raise StudyError("allocation.criteria", str(exc)) from None
        for n in names:
            try:
                check_criterion(n, c, what=f"criterion {crit!r}")
            except SolverError as exc:
                raise IncapableSolver(key, str(exc)) from None
            runs.append((crit, n))
    return runs


def allocation_key(criterion: str, solver: str) -> str:
    """The output folder name of one run, ``<criterion>__<solver>`` (``:`` -> ``-``)."""
    return f"{criterion}__{solver.replace(':', '-')}"


def allocate_all(
    solve: Callable[[str, str, Mapping[str, Any] | None], Any],
    spec: AllocationSpec,
    n_frames: int,
    progress: Step,
) -> list[tuple[str, str, Any, list[str]]]:
    """Run every planned ``(criterion, solver)``: ``solve(criterion, solver, settings)``.

    Every warning a run raises is recorded (first lines, sorted, distinct), none silenced; a
    setting that no run uses (:meth:`AllocationSpec.without_effect`) is warned about first.

    Args:
        solve: ``solve(criterion, solver, settings) -> result``, one allocation.
        spec: the ``[allocation]`` settings (its planned runs and per-solver settings).
        n_frames: frames of each allocation (for the progress text).
        progress: ``progress(text)``, called before and after each run.

    Returns:
        ``[(criterion, solver asked for, result, warnings)]`` in plan order.

    Raises:
        StudyError: naming ``allocation`` and the run, for any error of a solve.
    """
    runs = spec.planned().runs
    for text in spec.without_effect():  # (recorded by the run: summary.json warnings)
        warnings.warn(text, UserWarning, stacklevel=2)
    out = []
    for k, (crit, solver) in enumerate(runs, start=1):
        progress(f"allocation {k}/{len(runs)} {crit}/{solver}: 0/{n_frames} frames")
        with warnings.catch_warnings(record=True) as caught, stage("allocation",
                                                                   f"{crit}/{solver}"):
            warnings.simplefilter("always")
            res = solve(crit, solver, spec.settings_of(solver))
        out.append((crit, solver, res, sorted({first_line(str(w.message)) for w in caught})))
        progress(f"allocation {k}/{len(runs)} {crit}/{solver}: {n_frames}/{n_frames} frames")
    return out


def allocate_problem(problem: Any, spec: AllocationSpec, progress: Step
                     ) -> tuple[dict[tuple[str, str], Any], dict[str, list[str]]]:
    """:func:`allocate_all` of an :class:`~musclealloc.allocation.problem.AllocationProblem` with
    :func:`musclealloc.allocation.core.allocate`: results by ``(criterion, solver used)`` and the
    warnings by :func:`allocation_key`."""
    from musclealloc.allocation.core import allocate

    def solve(crit: str, solver: str, settings: Mapping[str, Any] | None) -> Any:
        return allocate(problem, criterion=crit, solver=solver, epsilon=spec.epsilon_Nm,
                        normalization=spec.normalization, p=spec.p,
                        reserves=spec.reserve_weight, solver_settings=settings,
                        reserve_penalty=spec.reserve_penalty or "L1", method=spec.method,
                        batch=spec.batch, polish=spec.polish, tie_break=spec.tie_break)

    results: dict[tuple[str, str], Any] = {}
    notes: dict[str, list[str]] = {}
    for crit, _asked, res, caught in allocate_all(solve, spec, problem.n_frames, progress):
        notes[allocation_key(crit, res.solver)] = caught
        results[(crit, res.solver)] = res
    return results, notes


# ---------------------------------------------------------------------------------------------
# Outputs of one allocation
# ---------------------------------------------------------------------------------------------
def allocation_summary(
    res: Any,
    notes: Sequence[str],
    settings: Any,
    f0: np.ndarray | None = None,
    f_pe: np.ndarray | None = None,
    joint_peaks: Mapping[str, float] | None = None,
) -> dict[str, Any]:
    """``summary.json`` ``allocations.<criterion>__<solver>`` of one allocation result.

    Args:
        res: the :class:`~musclealloc.allocation.solution.AllocationResult`.
        notes: the warnings of the run (stored as ``warnings``).
        settings: the solver settings used (stored as ``solver_settings``).
        f0: ``(n_m,)`` maximum isometric forces, N: adds the largest force / F0 and its muscle.
        f_pe: ``(n_frames, n_m)`` passive forces, N (with ``f0``): adds the passive share.
        joint_peaks: balanced joint -> peak |joint moment|, N·m: adds each reserve's peak
            against it (with reserves only) and the band ε against it (``epsilon_use``).
    """
    s = res.summary()
    n = max(res.n_frames, 1)
    status = np.asarray(res.status, dtype=object)
    bad = np.flatnonzero(status != "optimal")
    out = {
        "criterion": res.criterion,
        "solver": res.solver,
        "method": res.method,
        "frames": res.n_frames,
        "frames_by_status": s.status_counts,
        "frames_solved": int(np.count_nonzero(res.ok)),
        "max_eom_residual": s.max_eom_residual,
        "max_bound_violation": s.max_bound_violation,
        "max_abs_reserve_Nm": s.max_reserve if res.reserve_weight is not None else None,
        "reserve_weight": res.reserve_weight,
        "epsilon": res.epsilon,
        "objective_total": total_or_none(res.objective),
        "total_solve_s": float(res.total_time),
        "solve_ms_per_frame": float(res.total_time) / n * 1e3,
        "max_frame_solve_ms": s.max_frame_time * 1e3,
        "solve_ms_is_share": bool(getattr(res, "solve_time_shared", True)),
        "frames_certified": int(np.count_nonzero(np.isfinite(res.certificate.rel_gap)))
        if res.certificate is not None else 0,
        "max_rel_duality_gap": nanmax(res.certificate.rel_gap)
        if res.certificate is not None else None,
        "solver_settings": dict(settings or {}),
        "warnings": list(notes),
        "non_optimal_frames": {
            "count": int(bad.size),
            "frames": frame_ranges(bad),
            "by_status": {str(k): int(v) for k, v in s.status_counts.items()
                          if k != "optimal" and v},
        },
    }
    forces = np.asarray(res.forces, float)
    if f0 is not None and forces.size and np.any(np.isfinite(forces)):
        ratio = forces / np.asarray(f0, float)[None, :]
        j = largest_column(ratio)
        names = list(res.muscle_names or [f"muscle{k}" for k in range(forces.shape[1])])
        out["max_force_over_f0"] = nanmax(ratio)
        out["max_force_muscle"] = names[j]
        if f_pe is not None and np.shape(f_pe) == forces.shape:
            out.update(_passive_use(forces, np.asarray(f_pe, float), np.asarray(f0, float),
                                    names))
    if res.reserve_weight is not None and joint_peaks:
        out["reserve_use"] = _reserve_use(res, joint_peaks)
    if joint_peaks:
        out["epsilon_use"] = _epsilon_use(res, joint_peaks)
    return out


def _epsilon_use(res: Any, joint_peaks: Mapping[str, float]) -> dict[str, dict[str, Any]]:
    """Per balanced joint: the band ε (N·m) the muscles may leave unbalanced against the
    joint's peak |moment| (``allocation.epsilon = 100`` on Winter's ankle, peak 88.7 N·m, had
    let the muscles carry nothing in a complete run)."""
    names = list(res.balanced_names or [])
    eps = float(res.epsilon)
    out: dict[str, dict[str, Any]] = {}
    for name in names:
        peak = joint_peaks.get(name)
        if peak is None or not math.isfinite(peak):
            continue
        out[name] = {"epsilon_Nm": eps, "peak_joint_moment_Nm": float(peak),
                     "fraction": eps / peak if peak > 0 else (0.0 if eps == 0 else math.inf)}
    return out


def _passive_use(forces: np.ndarray, f_pe: np.ndarray, f0: np.ndarray,
                 names: Sequence[str]) -> dict[str, Any]:
    """The largest passive force in F0 (muscle, frame) and the passive share of that muscle's
    force there; the passive share of all the muscles' force over the allocated frames."""
    ratio = np.where(np.isfinite(f_pe), f_pe, -np.inf) / f0[None, :]
    k, j = np.unravel_index(int(np.argmax(ratio)), ratio.shape)
    total = float(np.nansum(np.abs(forces)))
    return {
        "max_passive_over_f0": float(ratio[k, j]),
        "max_passive_muscle": str(names[j]),
        "max_passive_frame": int(k),
        "max_passive_share_of_force": float(f_pe[k, j] / forces[k, j])
        if np.isfinite(forces[k, j]) and forces[k, j] > 0 else None,
        "passive_share_of_total_force": float(np.nansum(f_pe) / total) if total > 0 else None,
    }


def _reserve_use(res: Any, joint_peaks: Mapping[str, float]) -> dict[str, dict[str, Any]]:
    """Per balanced joint: the peak |reserve| against the peak |joint moment| it stands in for
    (OpenSim: peak reserve torques below 10 % of the peak joint torque)."""
    names = list(res.balanced_names or [f"balanced{j}" for j in range(res.reserves.shape[1])])
    out: dict[str, dict[str, Any]] = {}
    for j, name in enumerate(names):
        peak_joint = joint_peaks.get(name)
        peak_res = nanmax(np.abs(np.asarray(res.reserves, float)[:, j]))
        if peak_joint is None or not (math.isfinite(peak_res) and math.isfinite(peak_joint)):
            continue
        out[name] = {"peak_reserve_Nm": peak_res, "peak_joint_moment_Nm": float(peak_joint),
                     "fraction": peak_res / peak_joint if peak_joint > 0 else math.inf}
    return out


@dataclass
class AllocationOutputs:
    """The allocations of a study with what their tables and summaries need."""

    results: dict[tuple[str, str], Any]
    notes: dict[str, list[str]]
    time_s: np.ndarray
    stride_pct: np.ndarray

    def tables(self, *, lambdas: bool = False) -> dict[str, pd.DataFrame]:
        """``allocation/<key>/<file>`` -> table, for every allocation."""
        out: dict[str, pd.DataFrame] = {}
        for (crit, solver), res in self.results.items():
            key = allocation_key(crit, solver)
            for name, table in allocation_tables(res, self.time_s, self.stride_pct,
                                                 lambdas=lambdas).items():
                out[f"allocation/{key}/{name}"] = table
        return out

    def summaries(self, spec: AllocationSpec, f0: np.ndarray | None = None,
                  f_pe: np.ndarray | None = None,
                  joint_peaks: Mapping[str, float] | None = None) -> dict[str, Any]:
        """``summary.json`` ``allocations``: key -> :func:`allocation_summary`."""
        ss = spec.solver_settings or {}
        return {allocation_key(crit, solver): allocation_summary(
                    res, self.notes.get(allocation_key(crit, solver), []), ss.get(solver), f0,
                    f_pe, joint_peaks)
                for (crit, solver), res in self.results.items()}
