"""Every public module, class and function of both packages has a docstring (pyomeca's rule)."""

import importlib
import inspect
import pkgutil
import re

import pytest

import fccf
import musclealloc


def _modules():
    for pkg in (fccf, musclealloc):
        yield pkg.__name__
        for info in pkgutil.walk_packages(pkg.__path__, prefix=f"{pkg.__name__}."):
            if not info.name.rpartition(".")[2].startswith("_"):
                yield info.name


@pytest.mark.parametrize("modname", sorted(set(_modules())))
def test_public_objects_have_docstrings(modname):
    """Module docstring, and a docstring on every public function, class and public method
    defined in the module."""
    mod = importlib.import_module(modname)
    assert (mod.__doc__ or "").strip(), f"module {modname} has no docstring"
    missing = []
    for name, obj in vars(mod).items():
        if name.startswith("_") or getattr(obj, "__module__", None) != modname:
            continue
        if inspect.isfunction(obj) or inspect.isclass(obj):
            if not (obj.__doc__ or "").strip():
                missing.append(name)
            if inspect.isclass(obj):
                for mname, meth in vars(obj).items():
                    if mname.startswith("_") or not inspect.isfunction(meth):
                        continue
                    if not (meth.__doc__ or "").strip():
                        missing.append(f"{name}.{mname}")
    assert not missing, f"{modname}: no docstring on {', '.join(missing)}"


def test_the_package_exports_the_study_api():
    """``musclealloc.__all__`` lists every study spec, ``run`` and the result types, and each
    resolves (lazily) to the object of musclealloc.studies."""
    from musclealloc import studies

    kinds = studies.study_kinds()
    names = set(musclealloc.__all__)
    assert "run" in names and musclealloc.run is studies.run
    for cls in kinds.values():
        assert cls.__name__ in names and getattr(musclealloc, cls.__name__) is cls
    for result in ("GaitResult", "LabGaitResult", "ModelResult", "MtuResult", "OsimResult",
                   "StudyResult"):
        assert result in names and getattr(musclealloc, result) is getattr(studies, result)


def _public_api(modname):
    """(name, object) of the module's public functions and classes: its ``__all__`` when it has
    one (re-exports included), else the public names defined in it."""
    mod = importlib.import_module(modname)
    names = getattr(mod, "__all__", None)
    if names is None:
        names = [n for n, o in vars(mod).items()
                 if not n.startswith("_") and getattr(o, "__module__", None) == modname]
    for name in names:
        obj = getattr(mod, name)
        if inspect.isfunction(obj) or inspect.isclass(obj):
            yield name, obj


@pytest.mark.parametrize("modname", sorted(set(_modules())))
def test_every_name_in_all_has_a_docstring(modname):
    """Every function and class a module exports (``__all__``, re-exports included) has a
    docstring; the message lists the offenders."""
    missing = [name for name, obj in _public_api(modname) if not (obj.__doc__ or "").strip()]
    assert not missing, f"{modname}: no docstring on {', '.join(missing)}"


def _undocumented_arguments(modname):
    """(function, [arguments]) of the public functions defined in ``modname`` whose docstring
    does not name every argument (Google style: an ``Args:`` entry; a name in the text counts)."""
    out = []
    for name, obj in _public_api(modname):
        if not inspect.isfunction(obj) or obj.__module__ != modname:
            continue
        doc = obj.__doc__ or ""
        args = [p for p in inspect.signature(obj).parameters if not p.startswith("_")]
        absent = [a for a in args if not re.search(rf"\b{re.escape(a)}\b", doc)]
        if absent:
            out.append((name, absent))
    return out


#: Public functions whose docstrings do not yet name every argument, for the lead to clear
#: (the test fails when one is fixed and still listed, so the list only shrinks). Most are in
#: modules other helpers were editing when this test was written (fccf.engine, fccf.bodies.osim,
#: musclealloc.allocation, muscles.osim/paths/moment_arms/millard, studies.osim_so, app.report);
#: the rest are in modules whose docstrings are yet to be brought to the Args: style.
UNDOCUMENTED_ARGUMENTS: dict[str, tuple[str, ...]] = {
    "musclealloc.studies.allocation": (
        "allocate_all", "allocation_summary", "allocation_tables", "plan_runs",
    ),
    "musclealloc.studies.analysis": (
        "analyse_gait", "build_allocation_problem", "gait_muscle_problem", "scale_muscles_to_model",
    ),
    "musclealloc.studies.base": (
        "frame_ranges", "muscle_table", "section", "setting", "stage", "toml_key",
    ),
    "musclealloc.studies.gait": ("analyse_gait", "run_gait"),
    "musclealloc.studies.lab_gait": ("run_lab_gait",),
    "musclealloc.studies.model": ("run_model",),
    "musclealloc.studies.mtu": ("run_mtu",),
    "musclealloc.studies.osim": ("run_osim",),
    "musclealloc.studies.osim_so": (
        "actuator_generalized_forces", "build_static_optimization", "read_actuators",
        "solve_static_optimization", "write_static_optimization",
    ),
}


@pytest.mark.parametrize("modname", sorted(set(_modules())))
def test_public_functions_document_their_arguments(modname):
    """Every argument of a public function is named in its docstring (its ``Args:``), except
    the functions of the allow-list above."""
    found = dict(_undocumented_arguments(modname))
    allowed = set(UNDOCUMENTED_ARGUMENTS.get(modname, ()))
    new = {f: a for f, a in found.items() if f not in allowed}
    assert not new, f"{modname}: arguments missing from the docstring: {new}"
    fixed = sorted(allowed - set(found))
    assert not fixed, f"{modname}: documented now, remove from UNDOCUMENTED_ARGUMENTS: {fixed}"
