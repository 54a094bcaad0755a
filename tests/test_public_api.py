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


@pytest.mark.parametrize("modname", sorted(set(_modules())))
def test_public_functions_document_their_arguments(modname):
    """Every argument of every public function is named in its docstring (its ``Args:``)."""
    missing = dict(_undocumented_arguments(modname))
    assert not missing, f"{modname}: arguments missing from the docstring: {missing}"
