"""Scenario-file values of the spec fields: the form a field's type annotation gives its key in a
TOML file, the check of a value against it, and what a kind's cross-key rules work with.

A spec field read from a scenario key (:func:`musclealloc.studies.base.toml_key`) is written in
the file as its type annotation says (``None`` dropped from it: a key left out takes the
default)::

    str, bool, int                  the same TOML type
    float                           a finite number (bounds: toml_key minimum, positive)
    OrFalse[float]                  a number or false (None, off); true: the kind's rules decide
    OrFalse[float | str]            a number, a string or false
    int | str                       an integer or a string
    tuple[str, ...]                 a string or an array of strings
    FilePath, tuple[FilePath, ...]  a file path, an array of them (relative to the file's folder,
                                    must exist; made absolute)
    tuple[float, ...]               a series: a number, an array or a range table
    tuple[float, float]             { start = a, stop = b, num = n } (numpy.linspace)
    Mapping[...] (or a tuple of)    a table, checked by the kind's rules
    str | tuple[float, float]       a point: a name or [ξ, η] (m)
    tuple[float, float] | tuple[tuple[float, float], ...]   [fx, fy] or an array of them

Every problem raises :class:`~musclealloc.studies.base.StudyError` naming the dotted key; the
scenario parser prefixes the file. A kind's cross-key rules (a classmethod ``check_file`` of its
spec, run after every key was checked on its own) get the file's settings as a
:class:`FileSettings`.
"""

from __future__ import annotations

import copy
import difflib
import math
import os
import types
import typing
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from numbers import Integral, Real
from pathlib import Path
from typing import Annotated, Any, NamedTuple

from musclealloc.studies.base import FileForm, FilePath, StudyError

__all__ = [
    "FileSettings",
    "check_value",
    "check_spec_value",
    "check_allowed",
    "type_text",
    "is_file_path",
    "is_or_false",
    "is_table",
    "finite_number",
    "numbers",
    "file_path",
    "type_name",
    "allowed_text",
    "unknown",
    "unknown_text",
]


# ---------------------------------------------------------------------------------------------
# Messages
# ---------------------------------------------------------------------------------------------
def type_name(value: Any) -> str:
    """``"a number"``, ``"a string"``, ... of a TOML value, for messages.

    Args:
        value: a value read from a TOML file.
    """
    return {bool: "a boolean", int: "an integer", float: "a number", str: "a string",
            list: "an array", dict: "a table"}.get(type(value), type(value).__name__)


def allowed_text(values: Iterable[Any]) -> str:
    """``"a, b, c"``.

    Args:
        values: the values listed.
    """
    return ", ".join(str(v) for v in values)


def unknown_text(name: Any, allowed: Sequence[str], what: str = "key") -> str:
    """``unknown <what> 'x' (allowed: ...)``, with a "did you mean" when one is close.

    Args:
        name: the unknown name (a key, a value, ...).
        allowed: the names allowed there.
        what: what ``name`` is (``"key"``, ``"value"``, ``"muscle set"``).
    """
    synonym = _SYNONYMS.get(str(name).lower()) if isinstance(name, str) else None
    hint = ([synonym] if synonym in allowed else
            difflib.get_close_matches(name, list(allowed), n=1))
    more = f"; did you mean {hint[0]!r}?" if hint else ""
    return f"unknown {what} {name!r} (allowed: {allowed_text(allowed)}){more}"


#: names a user may write for a key, by meaning rather than spelling (``weight_kg`` had been
#: taken for a misspelt ``height_m``)
_SYNONYMS = {"weight_kg": "mass_kg", "weight": "mass_kg", "body_mass": "mass_kg",
             "mass": "mass_kg", "height": "height_m", "stature": "height_m",
             "stature_m": "height_m", "gender": "sex", "age": "age_group"}


def unknown(key: str, name: Any, allowed: Sequence[str], what: str = "key") -> StudyError:
    """The :class:`StudyError` of :func:`unknown_text` at ``key``.

    Args:
        key: dotted scenario key (``"muscles.set"``).
        name: the unknown name.
        allowed: the names allowed there.
        what: what ``name`` is.
    """
    return StudyError(key, unknown_text(name, allowed, what))


# ---------------------------------------------------------------------------------------------
# Values
# ---------------------------------------------------------------------------------------------
def _is_number(value: Any) -> bool:
    return isinstance(value, int | float) and not isinstance(value, bool)


def finite_number(key: str, value: Any, *, minimum: float | None = None,
                  positive: bool = False) -> float:
    """A finite number (int or float, not a boolean) -> float, within the bounds.

    Args:
        key: dotted scenario key, named in the error.
        value: the value read from the file.
        minimum: inclusive lower bound, or None.
        positive: require > 0.

    Raises:
        StudyError: not a number, not finite, or out of bounds.
    """
    if not _is_number(value):
        raise StudyError(key, f"must be a number, got {type_name(value)} {value!r}")
    v = float(value)
    if not math.isfinite(v):
        raise StudyError(key, f"must be finite, got {value!r}")
    if positive and not v > 0:
        raise StudyError(key, f"must be > 0, got {value!r}")
    if minimum is not None and v < minimum:
        raise StudyError(key, f"must be >= {minimum:g}, got {value!r}")
    return v


def numbers(key: str, value: Any, *, minimum: float | None = None,
            positive: bool = False) -> list[float]:
    """A number, an array of numbers or a range table -> list of floats (within the bounds).

    Args:
        key: dotted scenario key, named in the error.
        value: a number, an array of numbers or ``{start, stop, num}`` (``numpy.linspace``).
        minimum: inclusive lower bound of every value, or None.
        positive: require every value > 0.

    Raises:
        StudyError: naming ``key`` (or ``key[i]``, ``key.num``).
    """
    if isinstance(value, Mapping):
        extra = sorted(set(value) - {"start", "stop", "num"})
        if extra or not {"start", "stop", "num"} <= set(value):
            raise StudyError(key, "a range table needs exactly start, stop and num "
                                  f"(got keys {', '.join(sorted(value)) or 'none'})")
        a = finite_number(f"{key}.start", value["start"])
        b = finite_number(f"{key}.stop", value["stop"])
        n = value["num"]
        if not isinstance(n, int) or isinstance(n, bool) or n < 1:
            raise StudyError(f"{key}.num", f"must be an integer >= 1, got {n!r}")
        out = [a] if n == 1 else [a + (b - a) * i / (n - 1) for i in range(n)]
    elif isinstance(value, list):
        if not value:
            raise StudyError(key, "must not be empty")
        out = [finite_number(f"{key}[{i}]", v) for i, v in enumerate(value)]
    else:
        out = [finite_number(key, value)]
    for v in out:
        if positive and not v > 0:
            raise StudyError(key, f"values must be > 0, got {v!r}")
        if minimum is not None and v < minimum:
            raise StudyError(key, f"values must be >= {minimum:g}, got {v!r}")
    return out


def file_path(key: str, value: Any, base_dir: Path) -> str:
    """An existing file: ``~`` expanded, relative to ``base_dir``, normalised, absolute.

    Args:
        key: dotted scenario key, named in the error.
        value: the path as written in the file.
        base_dir: folder a relative path is relative to.

    Raises:
        StudyError: not a string, a folder, or no such file.
    """
    if not isinstance(value, str) or not value.strip():
        raise StudyError(key, f"must be a file path (string), got {value!r}")
    p = Path(value).expanduser()
    if not p.is_absolute():
        p = base_dir / p
    p = Path(os.path.abspath(p))  # (normalised and absolute: the same file from any folder)
    if not p.is_file():
        what = "is a folder, not a file" if p.is_dir() else "file not found"
        raise StudyError(key, f"{what}: {p}")
    return str(p)


# ---------------------------------------------------------------------------------------------
# Forms: a type annotation -> its check and its text in docs/scenarios.md
# ---------------------------------------------------------------------------------------------
class _Bounds(NamedTuple):
    minimum: float | None
    positive: bool


_Check = Callable[[str, Any, Path, _Bounds], Any]


class _Form(NamedTuple):
    check: _Check
    text: str


def _without_none(tp: Any) -> Any:
    """``X | None`` -> ``X`` (also inside ``Annotated``'s first argument's union)."""
    if typing.get_origin(tp) in (typing.Union, types.UnionType):
        args = tuple(a for a in typing.get_args(tp) if a is not type(None))
        if len(args) == 1:
            return args[0]
        return typing.Union[args]  # noqa: UP007 - built from a tuple of types
    return tp


def _marks(tp: Any) -> tuple[Any, tuple[FileForm, ...]]:
    if typing.get_origin(tp) is Annotated:
        base, *meta = typing.get_args(tp)
        return base, tuple(m for m in meta if isinstance(m, FileForm))
    return tp, ()


def _str(key: str, value: Any, base: Path, b: _Bounds) -> Any:
    if not isinstance(value, str):
        raise StudyError(key, f"must be a string, got {type_name(value)} {value!r}")
    return value


def _bool(key: str, value: Any, base: Path, b: _Bounds) -> Any:
    if not isinstance(value, bool):
        raise StudyError(key, f"must be true or false, got {type_name(value)} {value!r}")
    return value


def _int(key: str, value: Any, base: Path, b: _Bounds) -> Any:
    if not isinstance(value, int) or isinstance(value, bool):
        raise StudyError(key, f"must be an integer, got {type_name(value)} {value!r}")
    if b.minimum is not None and value < b.minimum:
        raise StudyError(key, f"must be >= {b.minimum:g}, got {value!r}")
    return value


def _float(key: str, value: Any, base: Path, b: _Bounds) -> Any:
    return finite_number(key, value, minimum=b.minimum, positive=b.positive)


def _or_false(with_str: bool) -> _Check:
    def check(key: str, value: Any, base: Path, b: _Bounds) -> Any:
        if isinstance(value, bool) or (with_str and isinstance(value, str)):
            return value
        return _float(key, value, base, b)

    return check


def _int_or_str(key: str, value: Any, base: Path, b: _Bounds) -> Any:
    if not (isinstance(value, str) or (isinstance(value, int) and not isinstance(value, bool))):
        raise StudyError(key, f"must be an integer or a string, got {type_name(value)}")
    return value


def _str_list(key: str, value: Any, base: Path, b: _Bounds) -> Any:
    items = [value] if isinstance(value, str) else value
    if not isinstance(items, list) or not all(isinstance(v, str) for v in items):
        raise StudyError(key, f"must be a string or an array of strings, got {value!r}")
    return list(items)


def _path(key: str, value: Any, base: Path, b: _Bounds) -> Any:
    return file_path(key, value, base)


def _path_list(key: str, value: Any, base: Path, b: _Bounds) -> Any:
    items = [value] if isinstance(value, str) else value
    if not isinstance(items, list):
        raise StudyError(key, f"must be an array of file paths, got {type_name(value)}")
    return [file_path(f"{key}[{i}]", v, base) for i, v in enumerate(items)]


def _series(key: str, value: Any, base: Path, b: _Bounds) -> Any:
    return numbers(key, value, minimum=b.minimum, positive=b.positive)


def _table(key: str, value: Any, base: Path, b: _Bounds) -> Any:
    if not isinstance(value, Mapping):
        raise StudyError(key, f"must be a table, got {type_name(value)} {value!r}")
    return copy.deepcopy(dict(value))


def _tables(key: str, value: Any, base: Path, b: _Bounds) -> Any:
    """A table or an array of tables (each checked by the kind's rules)."""
    if isinstance(value, Mapping):
        return copy.deepcopy(dict(value))
    if isinstance(value, list) and value and all(isinstance(v, Mapping) for v in value):
        return [copy.deepcopy(dict(v)) for v in value]
    raise StudyError(key, f"must be a table or an array of tables, got {type_name(value)} "
                          f"{value!r}")


def _point(key: str, value: Any, base: Path, b: _Bounds) -> Any:
    if isinstance(value, str):
        return value
    if isinstance(value, list) and len(value) == 2:
        return [finite_number(f"{key}[{i}]", v) for i, v in enumerate(value)]
    raise StudyError(key, f"must be a point name or [xi, eta] (m), got {value!r}")


def _vectors(key: str, value: Any, base: Path, b: _Bounds) -> Any:
    if isinstance(value, list) and len(value) == 2 and all(_is_number(v) for v in value):
        return [finite_number(key, v) for v in value]
    if isinstance(value, list) and value and all(isinstance(v, list) for v in value):
        out = []
        for i, v in enumerate(value):
            if len(v) != 2:
                raise StudyError(f"{key}[{i}]", f"must be [fx, fy], got {v!r}")
            out.append([finite_number(f"{key}[{i}]", c) for c in v])
        return out
    raise StudyError(key, f"must be [fx, fy] or an array of [fx, fy], got {value!r}")


_PAIR = tuple[float, float]
_UNIONS: dict[frozenset[Any], _Form] = {
    frozenset({int, str}): _Form(_int_or_str, "integer or string"),
    frozenset({str, _PAIR}): _Form(_point, "string or `[ξ, η]`"),
    frozenset({_PAIR, tuple[_PAIR, ...]}): _Form(_vectors, "`[fx, fy]` or array of them"),
}
_SCALARS: dict[Any, _Form] = {str: _Form(_str, "string"), bool: _Form(_bool, "boolean"),
                              int: _Form(_int, "integer"), float: _Form(_float, "number")}
_FORMS: dict[Any, _Form] = {}


def _is_mapping(tp: Any) -> bool:
    return (typing.get_origin(tp) or tp) in (Mapping, dict)


def _form_of(tp: Any) -> _Form:
    base, marks = _marks(_without_none(tp))
    base = _without_none(base)
    names = {m.name for m in marks}
    if "file path" in names:
        return _Form(_path, "path")
    if "or false" in names:
        with_str = str in typing.get_args(base)
        return _Form(_or_false(with_str),
                     "number, string or `false`" if with_str else "number or `false`")
    if base in _SCALARS:
        return _SCALARS[base]
    if _is_mapping(base):
        return _Form(_table, "table")
    origin, args = typing.get_origin(base), typing.get_args(base)
    if origin is tuple and args:
        items = args[:1] if args[-1] is Ellipsis else args
        if all(a is float for a in items):
            return _Form(_series, "series")
        if args == (str, Ellipsis):
            return _Form(_str_list, "array of strings")
        if args == (FilePath, Ellipsis):
            return _Form(_path_list, "array of paths")
        if len(items) == 1 and _is_mapping(items[0]):  # (checked by the kind's rules)
            return _Form(_tables, "table or array of tables")
    if origin in (typing.Union, types.UnionType) and frozenset(args) in _UNIONS:
        return _UNIONS[frozenset(args)]
    raise TypeError(f"no scenario-file form for the type {tp!r} (musclealloc.studies.keys)")


def _form(tp: Any) -> _Form:
    if tp not in _FORMS:
        _FORMS[tp] = _form_of(tp)
    return _FORMS[tp]


def check_value(key: str, value: Any, tp: Any, *, base_dir: Path,
                allowed: Sequence[Any] | None = None, minimum: float | None = None,
                positive: bool = False) -> Any:
    """``value`` read from a file as the type annotation ``tp`` says (see the module
    docstring): checked, normalised (lists, absolute paths, series expanded), within the allowed
    values and bounds.

    Args:
        key: dotted scenario key, named in the error.
        value: the value read from the file.
        tp: the spec field's type annotation (:func:`musclealloc.studies.base.field_type`).
        base_dir: folder relative paths are relative to.
        allowed: the allowed values (of a string, or of each string of a list), or None.
        minimum: inclusive lower bound of numbers, or None.
        positive: require numbers > 0.

    Raises:
        StudyError: naming ``key``, e.g. ``must be a number, got a string 'x'``.
        TypeError: ``tp`` has no file form (an error of the spec).
    """
    out = _form(tp).check(key, value, base_dir, _Bounds(minimum, positive))
    if allowed is not None:
        out = _allowed_case(out, allowed)
        check_allowed(key, out if isinstance(out, list) else [out], allowed)
    return out


# ---------------------------------------------------------------------------------------------
# The same forms on a spec built in Python
# ---------------------------------------------------------------------------------------------
def _accepts_none(tp: Any) -> bool:
    """``tp`` takes None: ``X | None`` (a key left out) or ``OrFalse[...]`` (off)."""
    return is_or_false(tp) or type(None) in typing.get_args(tp)


def _is_path(value: Any) -> bool:
    return isinstance(value, str | os.PathLike)


def _items(key: str, value: Any, what: str) -> list[Any]:
    """The items of a list-valued field: a tuple, list or array, not a text or a table."""
    if isinstance(value, str):
        raise StudyError(key, f"must be {what}, e.g. ({value!r},), got the text {value!r}")
    if isinstance(value, Mapping) or not isinstance(value, Iterable):
        raise StudyError(key, f"must be {what}, got {type_name(value)} {value!r}")
    return list(value)


def _python_number(key: str, value: Any, b: _Bounds) -> None:
    if isinstance(value, Real) and not isinstance(value, bool | int | float):
        value = float(value)  # (numpy's numbers; a Python number is named as given)
    finite_number(key, value, minimum=b.minimum, positive=b.positive)


def _python_check(key: str, value: Any, tp: Any, b: _Bounds) -> None:
    """``value`` of a spec field of type ``tp`` (not None), in the Python forms of the file's:
    a tuple, list or array for an array; a path-like for a path; numbers of any real type."""
    form = _form(tp).check
    if is_or_false(tp):
        with_str = str in typing.get_args(_without_none(_marks(_without_none(tp))[0]))
        if with_str and isinstance(value, str):
            return
        if isinstance(value, bool):  # (off is None in a spec; ``false`` is the file's word)
            raise StudyError(key, f"must be a number{', a string' if with_str else ''} or None "
                                  f"(off), got {value!r}")
        _python_number(key, value, b)
    elif form is _path:
        if not _is_path(value):
            raise StudyError(key, f"must be a file path, got {type_name(value)} {value!r}")
    elif form is _path_list:
        for v in _items(key, value, "a list of file paths"):
            if not _is_path(v):
                raise StudyError(key, f"must be a list of file paths, got the item {v!r}")
    elif form is _bool or form is _str:
        form(key, value, Path(), b)
    elif form is _int:
        form(key, int(value) if isinstance(value, Integral)
             and not isinstance(value, bool) else value, Path(), b)
    elif form is _float:
        _python_number(key, value, b)
    elif form is _str_list:
        for v in _items(key, value, "a list of names"):
            if not isinstance(v, str):
                raise StudyError(key, f"must be a list of names (strings), got the item {v!r}")
    elif form is _series:
        if isinstance(value, Real):
            _python_number(key, value, b)
        for i, v in enumerate([] if isinstance(value, Real) else
                              _items(key, value, "a list of numbers")):
            _python_number(f"{key}[{i}]", v, b)  # (the file's key of an item)
    elif form in (_table, _tables):
        if not (isinstance(value, Mapping) or (form is _tables and isinstance(value, list | tuple)
                                               and all(isinstance(v, Mapping) for v in value))):
            raise StudyError(key, f"must be a table (a mapping), got {type_name(value)} "
                                  f"{value!r}")
    elif form is _int_or_str:
        if not (isinstance(value, str) or (isinstance(value, Integral)
                                           and not isinstance(value, bool))):
            raise StudyError(key, f"must be an integer or a string, got {type_name(value)} "
                                  f"{value!r}")


def check_spec_value(key: str, value: Any, tp: Any, *, allowed: Sequence[Any] | None = None,
                     minimum: float | None = None, positive: bool = False) -> None:
    """A spec field's value given in Python, checked as the scenario key's file value is
    (:func:`check_value`: its form, the allowed values, the bounds), in Python's forms (a
    tuple or an array for an array, a path-like for a path, None for a key left out or off).

    Args:
        key: dotted scenario key of the field, named in the error.
        value: the field's value.
        tp: the field's type annotation.
        allowed: the allowed values (of a string, or of each string of a list), or None.
        minimum: inclusive lower bound of numbers, or None.
        positive: require numbers > 0.

    Raises:
        StudyError: naming ``key`` (the file's message where there is one).
    """
    if value is None:
        if not _accepts_none(tp):
            raise StudyError(key, "must be given (None is not a value of it)")
        return
    try:
        _form(tp)
    except TypeError:  # (a form of no file: not checked here)
        return
    _python_check(key, value, tp, _Bounds(minimum, positive))
    if allowed is not None:
        listed = _form(tp).check in (_str_list, _path_list)
        check_allowed(key, list(value) if listed else [value], allowed)


def _allowed_case(value: Any, allowed: Sequence[Any]) -> Any:
    """A string (or each string of a list) that is one allowed value but for its case, written
    as that value (``sex = "Female"`` is ``female``, as the Python API takes it)."""
    if isinstance(value, list):
        return [_allowed_case(v, allowed) for v in value]
    if isinstance(value, str) and value not in allowed:
        same = [a for a in allowed if isinstance(a, str) and a.casefold() == value.casefold()]
        if len(same) == 1:
            return same[0]
    return value


def check_allowed(key: str, values: Iterable[Any], allowed: Sequence[Any]) -> None:
    """Each of ``values`` one of ``allowed`` (a key's fixed set of values).

    Raises:
        StudyError: naming ``key``, the value and the allowed ones ("did you mean").
    """
    for v in values:
        if v not in allowed:
            raise unknown(key, v, [str(a) for a in allowed], "value")


def type_text(tp: Any) -> str:
    """How a value of type ``tp`` is written, for docs/scenarios.md (``"number or `false`"``).

    Args:
        tp: a spec field's type annotation.
    """
    return _form(tp).text


def is_file_path(tp: Any) -> bool:
    """``tp`` is a :data:`~musclealloc.studies.base.FilePath` (optional or not).

    Args:
        tp: a spec field's type annotation.
    """
    return _form(tp).check is _path


def is_or_false(tp: Any) -> bool:
    """``tp`` is an ``OrFalse[...]``: ``false`` in the file is None in the spec.

    Args:
        tp: a spec field's type annotation.
    """
    return "or false" in {m.name for m in _marks(_without_none(tp))[1]}


def is_table(tp: Any) -> bool:
    """``tp`` is written as a table (kept as it is in the spec, not frozen).

    Args:
        tp: a spec field's type annotation.
    """
    return _form(tp).check in (_table, _tables)


# ---------------------------------------------------------------------------------------------
# A kind's cross-key rules
# ---------------------------------------------------------------------------------------------
@dataclass
class FileSettings:
    """One scenario file's settings while its kind's rules run.

    A kind's spec may have a classmethod ``check_file(cls, f: FileSettings) -> None``: it checks
    the combinations of keys (raising :class:`StudyError` naming a key) and completes the
    settings in place (defaults that depend on other keys, ``false`` -> None where the spec says
    so). A nested spec with a ``check_file`` (``[allocation]``) has its rules run after the
    kind's.

    Attributes:
        settings: ``{section: {key: value}}``, every key of the kind, checked, defaults filled.
        given: section -> the keys written in the file.
        doc: the parsed file.
        base_dir: folder relative paths are resolved against.
        files: dotted key -> data file a rule found (hashed with the settings).
    """

    settings: dict[str, dict[str, Any]]
    given: dict[str, set[str]]
    doc: Mapping[str, Any]
    base_dir: Path
    files: dict[str, Path] = field(default_factory=dict)

    def __getitem__(self, section: str) -> dict[str, Any]:
        return self.settings[section]

    def given_in(self, section: str) -> set[str]:
        """The keys of ``[section]`` written in the file.

        Args:
            section: a section name.
        """
        return self.given.get(section, set())

    def off(self, dotted: str, problem: str, *, false_is_none: bool = True) -> None:
        """An ``OrFalse`` key: ``true`` is an error (``problem``), ``false`` becomes None.

        Args:
            dotted: the key, ``"analysis.cutoff_hz"``.
            problem: the error's text for ``true``.
            false_is_none: off: ``false`` stays (the spec reads it as None).
        """
        sec, key = dotted.split(".", 1)
        value = self.settings[sec][key]
        if value is True:
            raise StudyError(dotted, problem)
        if value is False and false_is_none:
            self.settings[sec][key] = None

    def low_high(self, dotted: str) -> None:
        """A ``[low, high]`` pair with low < high.

        Args:
            dotted: the key, ``"checks.grf_bw_range"``.
        """
        sec, key = dotted.split(".", 1)
        rng = self.settings[sec][key]
        if len(rng) != 2 or not rng[0] < rng[1]:
            raise StudyError(dotted, f"must be [low, high] with low < high, got {rng}")
