"""Solver registry and backends for the allocation problem.

Every backend takes one :class:`StandardForm` (the optimisation problem over a variable vector
``z: (n,)``) and returns a :class:`SolveOutcome`::

    min  ½ zᵀ P z + cᵀ z
    s.t. l <= A z <= u                  (rows with l == u are equalities; ±inf allowed)
         lb <= z <= ub
         z[pow_t[i]] >= z[pow_x[i]] ** (1 / pow_alpha)   for z[pow_x[i]] >= 0
                                        ((t, 1, x) in the 3-D power cone with exponent alpha)

One module per backend (``clarabel_``, ``osqp_``, ``highs_``, ``scs_``, ``ecos_``, ``cvxpy_``;
the shared standard form and conversions in ``_forms``); they are registered here by guarded
imports (a missing package just makes its solver unavailable):

==========  ==================  ==================  =========================================
name        package             problem classes     how
==========  ==================  ==================  =========================================
NATIVE      (musclealloc)       LP, QP, POW         exact dual Newton / closed form on the
                                                    reduced allocation problem itself
                                                    (:mod:`musclealloc.allocation.native`); the
                                                    default
CLARABEL    ``clarabel``        LP, QP, POW         interior point, native power cones
OSQP        ``osqp``            LP, QP              ADMM (+ solution polishing)
HIGHS       ``highspy``         LP                  dual simplex (its QP solver is not used: it
                                                    fails on the narrow ``|λ*| <= ε`` bounds)
SCS         ``scs``             LP, QP, POW         ADMM conic solver
ECOS        ``ecos``            LP, QP, POW         through cvxpy (power cones as SOCs)
==========  ==================  ==================  =========================================

Each backend's statuses are mapped onto one fixed set, :data:`STATUSES`:
``optimal, optimal_inaccurate, infeasible, unbounded, solver_error``. Settings are passed through
as a dict (keyword names of the backend: e.g. ``{"tol_gap_abs": 1e-10}`` for CLARABEL,
``{"eps_abs": 1e-8}`` for OSQP/SCS, HiGHS option names for HIGHS); they override the defaults in
:data:`DEFAULT_SETTINGS`. An unknown setting raises :class:`~musclealloc.exceptions.SolverError`;
:func:`unknown_settings` finds the unknown names without solving, where the backend's names can
be known (scenario validation uses it).
"""

from __future__ import annotations

import difflib
import importlib
import importlib.metadata
import importlib.util
import time
import warnings
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Any

from musclealloc.allocation.solvers._forms import (  # noqa: F401 - the registry's public surface
    _CLASS_RANK,
    DEFAULT_SETTINGS,
    STATUSES,
    InaccurateSolutionWarning,
    SolveOutcome,
    StandardForm,
    _apply_settings,
    _to_conic,
    _upper_hessian,
    status_from,
)
from musclealloc.allocation.solvers.clarabel_ import (
    _CLARABEL_STATUS,
    _clarabel_setting_names,
    _solve_clarabel,
)
from musclealloc.allocation.solvers.cvxpy_ import _CVXPY_STATUS, solve_with_cvxpy
from musclealloc.allocation.solvers.ecos_ import _solve_ecos
from musclealloc.allocation.solvers.highs_ import (
    _HIGHS_STATUS,
    _highs_setting_names,
    _highs_takes,
    _solve_highs,
)
from musclealloc.allocation.solvers.osqp_ import (
    _OSQP_STATUS,
    _osqp_setting_names,
    _osqp_takes,
    _solve_osqp,
)
from musclealloc.allocation.solvers.scs_ import _SCS_STATUS, _scs_setting_names, _solve_scs
from musclealloc.exceptions import SolverError

__all__ = [
    "DEFAULT_SETTINGS",
    "SOLVER_NAMES",
    "STATUSES",
    "InaccurateSolutionWarning",
    "SolveOutcome",
    "SolverInfo",
    "StandardForm",
    "available_solvers",
    "check_capability",
    "check_criterion",
    "default_solver",
    "get_solver",
    "normalize_status",
    "solve_standard_form",
    "solve_with_cvxpy",
    "solvers_for",
    "unknown_settings",
]

# ---------------------------------------------------------------------------------------------
# Registry
# ---------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class SolverInfo:
    """A registered solver.

    Attributes:
        name: registry name (upper case).
        package: the Python module it needs.
        install: how to install it.
        classes: problem classes it can take (``LP``, ``QP``, ``POW``).
        available: whether the package is installed (found on the path; imported on first use).
        version: the package version when available.
        backend: ``backend(form, settings) -> SolveOutcome``.
        structured: True for the native solver, which takes the reduced allocation problem
            itself (:mod:`musclealloc.allocation.native`) rather than a :class:`StandardForm`.
    """

    name: str
    package: str
    install: str
    classes: frozenset[str]
    available: bool
    version: str | None
    backend: Callable[[StandardForm, Mapping[str, Any]], SolveOutcome]
    structured: bool = False

    def can_take(self, problem_class: str) -> bool:
        """Whether this solver takes problems of the class ``"LP"``, ``"QP"`` or ``"POW"``."""
        return problem_class in self.classes


def _solve_native_form(form: StandardForm, settings: Mapping[str, Any]) -> SolveOutcome:
    raise SolverError(
        "solver NATIVE takes the reduced allocation problem (musclealloc.allocation.core), not a "
        "generic standard form; use CLARABEL, HIGHS, OSQP or SCS for that"
    )


_SPECS: tuple[tuple[str, str, str, frozenset[str], Callable[..., SolveOutcome]], ...] = (
    ("NATIVE", "musclealloc.allocation.native", "part of musclealloc",
     frozenset({"LP", "QP", "POW"}), _solve_native_form),
    ("CLARABEL", "clarabel", "pip install 'musclealloc[solvers]'  (or: pip install clarabel)",
     frozenset({"LP", "QP", "POW"}), _solve_clarabel),
    ("OSQP", "osqp", "pip install 'musclealloc[solvers]'  (or: pip install osqp)",
     frozenset({"LP", "QP"}), _solve_osqp),
    ("HIGHS", "highspy", "pip install 'musclealloc[solvers]'  (or: pip install highspy)",
     frozenset({"LP"}), _solve_highs),
    ("SCS", "scs", "pip install 'musclealloc[scs]'  (or: pip install scs)",
     frozenset({"LP", "QP", "POW"}), _solve_scs),
    ("ECOS", "ecos", "pip install ecos", frozenset({"LP", "QP", "POW"}), _solve_ecos),
)


#: distribution names (for the version) of the registered packages
_DISTRIBUTIONS = {"clarabel": "clarabel", "osqp": "osqp", "highspy": "highspy", "scs": "scs",
                  "ecos": "ecos"}


def _build_registry() -> dict[str, SolverInfo]:
    """The registry, from what is installed: a package counts as available when Python can find
    it (:func:`importlib.util.find_spec`); it is imported on first use (:func:`get_solver`), so
    importing the package does not load every solver (cvxpy alone takes ~0.2 s)."""
    registry: dict[str, SolverInfo] = {}
    for name, package, install, classes, backend in _SPECS:
        if name == "NATIVE":  # (part of the package: its version)
            available, version = True, _version("musclealloc")
        else:
            needs = (package, "cvxpy") if name == "ECOS" else (package,)
            available = all(_installed(p) for p in needs)
            version = _version(package) if available else None
        registry[name] = SolverInfo(name, package, install, classes, available, version, backend,
                                    structured=name == "NATIVE")
    return registry


def _installed(package: str) -> bool:
    try:
        return importlib.util.find_spec(package) is not None
    except (ImportError, ValueError):  # a blocked import, or a module without a spec
        return False


def _version(package: str) -> str | None:
    try:
        return importlib.metadata.version(_DISTRIBUTIONS.get(package, package))
    except importlib.metadata.PackageNotFoundError:
        return None


#: solvers whose package imported on first use (a found but broken package is reported then)
_IMPORTED: set[str] = {"NATIVE"}


def _ensure_imported(info: SolverInfo) -> None:
    """Import the solver's package the first time it is asked for.

    Raises:
        SolverError: the package is installed but does not import (or, for ECOS, cvxpy does not
            list it).
    """
    if info.name in _IMPORTED:
        return
    try:
        importlib.import_module(info.package)
        if info.name == "ECOS":
            import cvxpy as cp

            if "ECOS" not in cp.installed_solvers():
                raise ImportError("cvxpy does not list ECOS among its installed solvers")
    except ImportError as exc:
        raise SolverError(f"solver {info.name}: package {info.package!r} is installed but does "
                          f"not import ({exc}); {info.install}") from exc
    _IMPORTED.add(info.name)


_REGISTRY: dict[str, SolverInfo] = _build_registry()

#: Every solver name the registry knows (installed or not).
SOLVER_NAMES: tuple[str, ...] = tuple(_REGISTRY)


def available_solvers() -> list[str]:
    """Names of the installed solvers, in registry order."""
    return [name for name, info in _REGISTRY.items() if info.available]


def solvers_for(problem_class: str) -> list[str]:
    """Installed solvers that can take problems of ``problem_class`` (``LP``, ``QP``, ``POW``)."""
    return [n for n, i in _REGISTRY.items() if i.available and problem_class in i.classes]


def get_solver(name: str) -> SolverInfo:
    """The registered, installed solver ``name`` (case-insensitive).

    Raises:
        SolverError: unknown name, or the package is not installed; the message lists the
            installed solvers and, for a missing one, how to install it.
    """
    key = str(name).strip().upper()
    info = _REGISTRY.get(key)
    if info is not None and info.available:  # (the usual case: no message to build)
        _ensure_imported(info)
        return info
    installed = ", ".join(available_solvers()) or "none"
    if key.startswith("CVXPY:"):
        return _cvxpy_solver(key[6:], installed)
    if info is None:
        raise SolverError(
            f"unknown solver {name!r}; installed solvers: {installed} "
            f"(known: {', '.join(SOLVER_NAMES)})"
        )
    if not info.available:
        raise SolverError(
            f"solver {info.name} is not installed ({info.install}); installed solvers: {installed}"
        )
    _ensure_imported(info)
    return info


def _cvxpy_solver(inner: str, installed: str) -> SolverInfo:
    """``cvxpy:NAME``: any solver cvxpy has installed, through cvxpy (the DPP baseline)."""
    try:
        import cvxpy as cp
    except ImportError as exc:
        raise SolverError(f"cvxpy:{inner} needs cvxpy (pip install 'musclealloc[solvers]' or "
                          "pip install cvxpy)") from exc
    have = list(cp.installed_solvers())
    if inner not in have:
        raise SolverError(
            f"cvxpy has no installed solver {inner!r}; cvxpy's installed solvers: "
            f"{', '.join(have)} (musclealloc's: {installed})"
        )

    def backend(form: StandardForm, settings: Mapping[str, Any]) -> SolveOutcome:
        return solve_with_cvxpy(form, solver=inner, settings=settings)

    return SolverInfo(f"cvxpy:{inner}", "cvxpy", "pip install 'musclealloc[solvers]'",
                      frozenset({"LP", "QP", "POW"}), True, str(cp.__version__), backend)


def check_capability(name: str, problem_class: str, *, what: str | None = None) -> SolverInfo:
    """:func:`get_solver`, then check it can take ``problem_class``.

    Args:
        name: a registered solver name (e.g. ``"HIGHS"``, ``"cvxpy:ECOS"``).
        problem_class: ``"LP"``, ``"QP"`` or ``"POW"``.
        what: the problem in the error message (default: ``"<class> problems"``).

    Returns:
        The solver's :class:`SolverInfo`.

    Raises:
        SolverError: unknown/missing solver, or it cannot take the class (the message names the
            installed solvers that can).
    """
    info = get_solver(name)
    if not info.can_take(problem_class):
        label = {"LP": "a linear program", "QP": "a quadratic program",
                 "POW": "power cones"}[problem_class]
        able = ", ".join(solvers_for(problem_class)) or "none installed"
        raise SolverError(
            f"solver {info.name} cannot take {what or problem_class + ' problems'} "
            f"(needs {label}); solvers that can: {able}"
        )
    return info



def check_criterion(name: str, criterion: Any, *, what: str | None = None) -> SolverInfo:
    """:func:`check_capability` for an allocation criterion (a
    :class:`~musclealloc.allocation.criteria.Criterion`): its problem class and, for the
    native solver, p > 1 or min/max (Σa with p = 1 is a plain LP, for the LP solvers).

    Args:
        name: a registered solver name.
        criterion: the criterion (``problem_class``, ``is_minmax``, ``p``, ``describe()``).
        what: the problem in the error message (default: the criterion and its formula).

    Raises:
        SolverError: as :func:`check_capability`, or the native solver asked for p = 1 (the
            message names the installed solvers that can).
    """
    info = check_capability(name, criterion.problem_class,
                            what=what or f"criterion {criterion.name!r} ({criterion.describe()})")
    if info.structured and not criterion.is_minmax and criterion.p <= 1.0:
        able = ", ".join(n for n in solvers_for("LP") if not _REGISTRY[n].structured)
        raise SolverError(f"solver {info.name} takes p > 1 or min/max; for p = 1 use "
                          f"{able or 'an LP solver (none installed)'}")
    return info

#: solver -> (the setting names its backend takes, known without solving; a check of a name not
#: among them, or None: those names are all). A solver not here (ECOS, ``cvxpy:NAME``: keyword
#: arguments of cvxpy's ``solve``) has settings that are known only when it runs.
_SETTINGS: dict[str, tuple[Callable[[], frozenset[str]], Callable[[str, Any], bool] | None]] = {
    "NATIVE": (frozenset, None),  # (its tolerances are fixed: no settings)
    "CLARABEL": (_clarabel_setting_names, None),
    "OSQP": (_osqp_setting_names, _osqp_takes),
    "HIGHS": (_highs_setting_names, _highs_takes),
    "SCS": (_scs_setting_names, None),
}


def unknown_settings(name: str, settings: Mapping[str, Any]
                     ) -> list[tuple[str, list[str]]] | None:
    """The names of ``settings`` that the installed solver ``name`` does not take, each with the
    closest names it takes (:func:`difflib.get_close_matches`, up to 3), found without solving
    (CLARABEL: ``DefaultSettings``' fields; HIGHS: its option names; OSQP: ``OSQPSettings``'
    fields and a set-up of a 1-variable problem; SCS: its setup and solve settings; NATIVE takes
    none); None when they cannot be known before the solve (ECOS, ``cvxpy:NAME``).

    Args:
        name: a registered solver name (case-insensitive); its package is imported.
        settings: setting name -> value, as for the backend.

    Raises:
        SolverError: unknown or missing solver (:func:`get_solver`).
    """
    info = get_solver(name)
    if info.name not in _SETTINGS:
        return None
    names_of, takes = _SETTINGS[info.name]
    valid = names_of() if settings else frozenset()
    return [(str(k), difflib.get_close_matches(str(k), sorted(valid), n=3))
            for k, v in settings.items()
            if k not in valid and (takes is None or not takes(str(k), v))]


#: Preferred solvers per problem class (first installed one is the default); chosen by
#: ``benchmarks/bench_allocation.py``.
_PREFERRED: dict[str, tuple[str, ...]] = {
    "LP": ("NATIVE", "HIGHS", "CLARABEL", "OSQP", "SCS", "ECOS"),
    "QP": ("NATIVE", "CLARABEL", "OSQP", "SCS", "ECOS"),
    "POW": ("NATIVE", "CLARABEL", "SCS", "ECOS"),
}


def default_solver(problem_class: str, *, structured: bool = True) -> str:
    """The default solver for a problem class: NATIVE for the allocation criteria, else HIGHS for
    LP and CLARABEL for QP and POW (``structured=False``: the default for a generic
    :class:`StandardForm`).

    Args:
        problem_class: ``"LP"``, ``"QP"`` or ``"POW"``.
        structured: allow the solvers that take only the allocation criteria (NATIVE).

    Returns:
        The first installed solver of the preference list.

    Raises:
        SolverError: no installed solver can take the class.
    """
    for name in _PREFERRED[problem_class]:
        if _REGISTRY[name].structured and not structured:
            continue
        if _REGISTRY[name].available:
            return name
    raise SolverError(
        f"no installed solver can take {problem_class} problems; install one of: "
        + "; ".join(_REGISTRY[n].install for n in _PREFERRED[problem_class])
    )


def normalize_status(solver: str, raw: object) -> str:
    """Map a backend's own status (string name or int code) onto :data:`STATUSES`.

    Unknown statuses map to ``"solver_error"``.

    Args:
        solver: the backend (``CLARABEL``, ``SCS``, ``OSQP``, ``HIGHS``; any other name: cvxpy's
            status strings).
        raw: the backend's status.
    """
    key = str(solver).upper()
    table: Mapping[Any, str] = {
        "CLARABEL": _CLARABEL_STATUS,
        "SCS": _SCS_STATUS,
        "OSQP": _OSQP_STATUS,
        "HIGHS": _HIGHS_STATUS,
    }.get(key, _CVXPY_STATUS)
    return status_from(table, raw)


def solve_standard_form(
    name: str,
    form: StandardForm,
    *,
    settings: Mapping[str, Any] | None = None,
    warn: bool = True,
) -> SolveOutcome:
    """Solve ``form`` with the solver ``name``; backend errors become ``solver_error``.

    Args:
        name: a registered, installed solver able to take ``form.problem_class``.
        form: the problem.
        settings: backend settings, overriding :data:`DEFAULT_SETTINGS`.
        warn: emit an :class:`InaccurateSolutionWarning` when the status is
            ``optimal_inaccurate``.

    Raises:
        SolverError: unknown/missing/incapable solver or invalid settings.
    """
    info = check_capability(name, form.problem_class)
    t0 = time.perf_counter()
    try:
        out = info.backend(form, dict(settings or {}))
    except SolverError:
        raise
    except Exception as exc:  # noqa: BLE001 - a crashing backend is a failed solve, not a crash
        out = SolveOutcome("solver_error", None, float("nan"), f"exception: {exc!r}",
                           time.perf_counter() - t0)
    if warn and out.status == "optimal_inaccurate":
        warnings.warn(
            f"{info.name} returned an inaccurate solution ({out.raw_status})",
            InaccurateSolutionWarning,
            stacklevel=2,
        )
    return out
