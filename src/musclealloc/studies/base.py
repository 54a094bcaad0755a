"""What every kind of study shares: the spec registry, :func:`run`, errors naming a key, the
muscle source, the result base class.

A *study spec* is a frozen, picklable dataclass holding everything one analysis needs (numbers
in SI units, named in the field names: ``height_m``, ``cutoff_hz``, ``epsilon_Nm``). Each kind
registers its spec class and its pure ``run(spec) -> Result`` with :func:`register_study`;
:func:`run` dispatches on the spec's type. A new kind of study is one spec class and one run
function in a module of :mod:`musclealloc.studies`: the scenario parser (its keys, defaults and
documentation come from the spec fields, :func:`toml_key`) and the runner (which only writes
:meth:`StudyResult.tables` and :meth:`StudyResult.write_files`) need no change.

Field metadata (:func:`toml_key`) ties a field to its scenario key ``section.key``: allowed
values, bounds and a one-line doc; the key's type in the file is the field's type annotation
(``float``, ``tuple[str, ...]``, :data:`FilePath`, ``OrFalse[float]``, ...;
:mod:`musclealloc.studies.keys`). A nested spec (:class:`Subject`, :class:`MuscleSource`,
:class:`~musclealloc.studies.allocation.AllocationSpec`) carries its section: a kind takes the
section's keys because its spec has a field of that type (:func:`section`), and an ``opt_in``
key of it only when that field names it. A key of a section every kind shares (``[checks]``,
``[output]``) may ``need`` a quantity: it applies to the kinds that provide it
(:func:`provided`: the ``provides`` of the kind's result class and of its nested specs). No
module names a kind of study but the kind's own. A kind's cross-key rules of a scenario file
are a classmethod ``check_file`` of its spec.
"""

from __future__ import annotations

import contextlib
import dataclasses
import functools
from collections.abc import Callable, Iterator, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Annotated, Any, ClassVar, TypeVar

import pandas as pd

from musclealloc.exceptions import ScenarioError

__all__ = [
    "StudyError",
    "StudyErrors",
    "StudyResult",
    "check_fields",
    "CheckedSpec",
    "Subject",
    "MuscleSource",
    "OutputOptions",
    "Step",
    "toml_key",
    "FilePath",
    "OrFalse",
    "field_type",
    "section",
    "register_study",
    "study_kinds",
    "spec_class",
    "result_class",
    "provided",
    "run",
    "spec_from_settings",
    "setting",
    "stage",
    "check_marker_cutoff",
    "check_nyquist",
    "c3d_rates",
    "first_line",
    "muscle_table",
    "nanmax",
    "heel_strike_entry",
    "frame_ranges",
]

#: A progress callback: called with a short text per stage (``"inverse dynamics"``).
Step = Callable[[str], None]


def _no_step(text: str) -> None:
    return None


def first_line(text: str) -> str:
    """The first non-blank line of ``text``, stripped ("" if none)."""
    lines = [ln.strip() for ln in str(text).strip().splitlines() if ln.strip()]
    return lines[0] if lines else ""


class StudyError(ScenarioError):
    """A study cannot run: names the spec's scenario key (``"motion.markers"``) and the problem.

    ``str(error)`` is ``"[motion] markers: <problem>"``; the runner prefixes the scenario file.
    """

    def __init__(self, key: str | None, problem: str) -> None:
        self.key = key
        self.problem = problem
        if key is None:
            text = problem
        else:
            sec, _, rest = key.partition(".")
            text = f"[{sec}] {rest}: {problem}" if rest else f"[{sec}]: {problem}"
        super().__init__(text)


class StudyErrors(StudyError):
    """Several :class:`StudyError` of one rule, each its own line (a scenario file reports every
    one, naming its key): ``key`` and ``problem`` are the first's, ``str()`` one line each.

    Args:
        errors: the errors (at least one).
    """

    def __init__(self, errors: Sequence[StudyError]) -> None:
        self.errors = list(errors)
        super().__init__(self.errors[0].key, self.errors[0].problem)
        self.args = ("\n".join(str(e) for e in self.errors),)

    def __str__(self) -> str:
        return self.args[0]

    @staticmethod
    def of(errors: Sequence[StudyError]) -> None:
        """Raise nothing for no error, the error itself for one, else :class:`StudyErrors`."""
        if len(errors) == 1:
            raise errors[0]
        if errors:
            raise StudyErrors(errors)


def check_nyquist(key: str, cutoff_hz: Any, rate_hz: float, source: str,
                  rate_from: str = "") -> None:
    """A low-pass cut-off below the Nyquist frequency of the data it filters, checked where
    the rate is known without reading the data (a shipped trial's constant, a ``.trc``
    header): the filter refuses it only when the run gets there.

    Args:
        key: the cut-off's dotted scenario key (``analysis.cutoff_hz``).
        cutoff_hz: the cut-off, Hz (None, or not a number: nothing to check).
        rate_hz: the data's sampling rate, Hz.
        source: what was sampled at ``rate_hz``, for the message (a file, a trial).
        rate_from: where the rate was read, for the message (``"its header's DataRate"``).

    Raises:
        StudyError: at ``key``, naming the cut-off, the Nyquist frequency and ``source``.
    """
    if isinstance(cutoff_hz, bool) or not isinstance(cutoff_hz, int | float):
        return
    nyquist = 0.5 * float(rate_hz)
    if cutoff_hz >= nyquist:
        how = f" ({rate_from})" if rate_from else ""
        raise StudyError(key, f"{cutoff_hz:g} Hz is not below the Nyquist frequency "
                              f"{nyquist:g} Hz of {source}, sampled at {rate_hz:g} Hz{how}: "
                              f"give a cut-off below {nyquist:g} Hz, or false for no filtering")


def c3d_rates(path: str | Path) -> tuple[float | None, float | None]:
    """A C3D file's ``POINT:RATE`` and ``ANALOG:RATE`` (Hz) for the validation's Nyquist checks
    (:func:`fccf.motion.io.read_c3d_rates`), read once for the markers and the plates of the
    same file; ``(None, None)`` when ezc3d is not installed or the file cannot be read: that is
    left to the run, which says so naming the file.

    Args:
        path: the ``.c3d`` file (read again when it has changed: its time and size are the
            cache's key).
    """
    p = Path(path)
    try:
        st = p.stat()
    except OSError:
        return None, None
    return _c3d_rates(str(p), st.st_mtime_ns, st.st_size)


@functools.lru_cache(maxsize=16)
def _c3d_rates(path: str, mtime_ns: int, size: int) -> tuple[float | None, float | None]:
    from fccf.exceptions import FccfError
    from fccf.motion.io import read_c3d_rates

    try:  # (OptionalDependencyError, without ezc3d, is an FccfError)
        return read_c3d_rates(path)
    except FccfError:
        return None, None


def check_marker_cutoff(motion: Mapping[str, Any], cutoff_hz: float | None, *,
                        c3d: bool = False) -> None:
    """``analysis.cutoff_hz`` below the markers' Nyquist frequency (:func:`check_nyquist`):
    Winter's trial's rate (``motion["trial"]``, its metadata), a ``.trc``'s header ``DataRate``
    (``motion["markers"]``) or, with ``c3d`` (lab_gait, which reads C3D markers), a ``.c3d``'s
    ``POINT:RATE`` (:func:`c3d_rates`); a header that cannot be read, or a C3D without ezc3d,
    is left to the run, which reports it as that file's error.

    Raises:
        StudyError: at ``analysis.cutoff_hz``.
    """
    if cutoff_hz is None:
        return
    markers = motion.get("markers")
    suffix = str(markers).lower() if markers is not None else ""
    if motion.get("trial") is not None:
        from fccf.motion.trials import winter_rate_hz

        check_nyquist("analysis.cutoff_hz", cutoff_hz, winter_rate_hz(),
                      f"the markers of the trial {motion['trial']!r}")
        return
    if suffix.endswith(".trc"):
        from fccf.exceptions import FccfError
        from fccf.motion.io import read_trc_rate

        try:
            rate = read_trc_rate(markers)
        except FccfError:
            return
        how = "its header's DataRate"
    elif c3d and suffix.endswith(".c3d"):
        rate, how = c3d_rates(markers)[0], "its POINT:RATE"
        if rate is None:
            return
    else:
        return
    check_nyquist("analysis.cutoff_hz", cutoff_hz, rate, f"the markers of {markers}", how)


@contextlib.contextmanager
def stage(key: str | None, what: str | None = None) -> Iterator[None]:
    """Turn any error inside into a one-line :class:`StudyError` naming ``key``.

    Args:
        key: the scenario key to name (``"motion.markers"``), or None.
        what: prefix of the message (what was being done), or None.
    """
    try:
        yield
    except ScenarioError:
        raise
    except (KeyboardInterrupt, SystemExit):
        raise
    except Exception as exc:  # noqa: BLE001 - reported as one line naming the key
        text = first_line(str(exc)) or type(exc).__name__
        pre = f"{what}: " if what else ""
        raise StudyError(key, f"{pre}{type(exc).__name__}: {text}") from exc


# ---------------------------------------------------------------------------------------------
# Field metadata: the scenario key of a field
# ---------------------------------------------------------------------------------------------
#: ``toml_key(file_default=...)`` not given: the key's default is the field's
NO_FILE_DEFAULT = object()


@dataclass(frozen=True)
class FileForm:
    """A mark in a field's :data:`typing.Annotated` type: how the value is written in a file."""

    name: str


#: a file path (``str`` in the spec): relative paths are relative to the scenario's folder, the
#: file must exist (the scenario parser makes it absolute)
FilePath = Annotated[str, FileForm("file path")]
_T = TypeVar("_T")
#: a value, or ``false`` in the file for None (off): ``OrFalse[float]``, ``OrFalse[float | str]``
OrFalse = Annotated[_T | None, FileForm("or false")]


def toml_key(
    key: str,
    doc: str,
    *,
    allowed: Sequence[Any] | None = None,
    minimum: float | None = None,
    positive: bool = False,
    opt_in: bool = False,
    needs: Sequence[str] | None = None,
    file_default: Any = NO_FILE_DEFAULT,
    file_suffix: str | None = None,
) -> dict[str, Any]:
    """Metadata of a spec field read from the scenario key ``key`` (``section.key`` for a field
    of a study spec, ``key`` for a field of a nested spec, whose section is the nested spec's).

    The value's type in the file is the field's type annotation (:func:`field_type`; the forms
    are those of :func:`musclealloc.studies.keys.check_value`). The kinds a key applies to come
    from the specs: a study spec's key is its kind's; a nested spec's key is every kind whose
    spec has a field of the nested type (:func:`section`), an ``opt_in`` one only of the kinds
    whose field names it (``section("muscles", opt_in=("bodies",))``); a key of a section every
    kind shares (``[checks]``, ``[output]``) with ``needs`` is of the kinds that provide one of
    those quantities (:func:`provided`). ``file_default`` is the key's default as written in a
    file when it differs in form from the field's (``reserves = false`` for ``reserve_weight =
    None``).

    Args:
        key: the scenario key (above).
        doc: one-line description of the key.
        allowed: the allowed values, or None.
        minimum: inclusive lower bound of a number, or None.
        positive: a number must be strictly > 0.
        opt_in: a nested spec's key that a kind takes only when its field names it (above).
        needs: the quantities a kind's results must provide (one of them) for the key to
            apply (above), or None: every kind.
        file_default: the key's default in a file (above).
        file_suffix: a text key that is a name or, when it ends with this suffix (``".toml"``),
            a file path (relative to the file that names it, as every path: a suite's
            ``[overrides]`` and sweep values are anchored at the suite file).
    """
    return {"toml": key, "doc": doc,
            "allowed": None if allowed is None else tuple(allowed), "minimum": minimum,
            "positive": positive, "opt_in": bool(opt_in),
            "needs": None if needs is None else tuple(needs), "file_default": file_default,
            "file_suffix": file_suffix}


def field_type(cls: type, f: dataclasses.Field) -> Any:
    """The type annotation of field ``f`` of the dataclass ``cls`` as a typing form (a string
    annotation, ``from __future__ import annotations``, evaluated in the class's module).

    Args:
        cls: a spec dataclass.
        f: one of its fields (:func:`dataclasses.fields`).
    """
    tp = f.type
    if isinstance(tp, str):
        key = (cls, f.name)
        if key not in _FIELD_TYPES:
            import sys
            import typing

            scope = {**vars(typing), **vars(sys.modules[cls.__module__])}
            _FIELD_TYPES[key] = eval(tp, scope)  # the class's own annotation
        tp = _FIELD_TYPES[key]
    return tp


_FIELD_TYPES: dict[tuple[type, str], Any] = {}


def section(name: str, *, opt_in: Sequence[str] = ()) -> dict[str, Any]:
    """Metadata of a nested spec field: its keys live in ``[name]`` of the scenario file, and
    apply to the kind whose spec has the field (a kind takes ``[allocation]`` because its spec
    has an :class:`~musclealloc.studies.allocation.AllocationSpec` field).

    Args:
        name: the section.
        opt_in: the nested spec's ``opt_in`` keys this kind takes too (``("balanced",)``).
    """
    return {"section": name, "opt_in": tuple(opt_in)}


# ---------------------------------------------------------------------------------------------
# Shared parts of the specs
# ---------------------------------------------------------------------------------------------
class CheckedSpec:
    """The base of the frozen specs: built, a spec checks its fields as a scenario file's keys
    are checked (:func:`check_fields`), in the scenario section :attr:`_section` names (None:
    the study's own), so a spec built in Python is refused where it is built."""

    _section: ClassVar[str | None] = None

    def __post_init__(self) -> None:
        """Its fields checked (:func:`check_fields`).

        Raises:
            StudyError: naming the key and the field.
        """
        check_fields(self, self._section)


@dataclass(frozen=True)
class Subject(CheckedSpec):
    """The subject (``[subject]``): anthropometry inputs."""

    _section: ClassVar[str | None] = "subject"

    sex: str = field(default="male", metadata=toml_key(
        "sex", "anthropometry sex", allowed=("female", "male")))
    age_group: str = field(default="adult", metadata=toml_key(
        "age_group", "age group", allowed=("child", "adult", "elderly")))
    child_age: int = field(default=12, metadata=toml_key(
        "child_age", "age (years) of the child mass table (Jensen 1989: 6; 1986: 12, 15)",
        allowed=(6, 12, 15)))
    elderly_source: str = field(default="pavol2002", metadata=toml_key(
        "elderly_source", "elderly mass table (Pavol et al. 2002; Jensen & Fletcher 1994)",
        allowed=("pavol2002", "jensen1994")))
    height_m: float = field(default=1.70, metadata=toml_key(
        "height_m", "body height (m)", positive=True))
    mass_kg: float | None = field(default=None, metadata=toml_key(
        "mass_kg", "body mass (kg); gait default: the trial's", positive=True))

    @classmethod
    def check_file(cls, f: Any) -> None:
        """Scenario-file rules of ``[subject]``: a plausible height and mass
        (:func:`fccf.bodies.anthropometry.check_body_size`), ``child_age`` only for a child,
        and ``elderly_source`` only for an elderly subject (each picks that group's mass
        table).

        Args:
            f: the file's settings (:class:`~musclealloc.studies.keys.FileSettings`).

        Raises:
            StudyError: naming the key at fault.
        """
        from fccf.bodies.anthropometry import AnthropometryError, check_body_size

        sub = f["subject"]
        given = f.given_in("subject")
        # (the run had failed on them, naming [analysis]: validate names the key now) each
        # alone, then the two together (blamed on the mass)
        height = sub["height_m"] if "height_m" in given else None
        mass = sub.get("mass_kg")
        for key, args in (("height_m", (height, None)), ("mass_kg", (None, mass)),
                          ("mass_kg", (height, mass))):
            try:
                check_body_size(*args)
            except AnthropometryError as exc:
                raise StudyError(f"subject.{key}", str(exc)) from None
        for key, group in (("child_age", "child"), ("elderly_source", "elderly")):
            if key in given and sub["age_group"] != group:
                raise StudyError(f"subject.{key}", f"applies only with age_group = {group!r} "
                                 f"(it picks the {group}'s mass table; age_group is "
                                 f"{sub['age_group']!r})")


def _check_select(select: Sequence[str] | None, default: str) -> None:
    """``muscles.select``: None (every muscle of the set), else at least one name, none twice.
    ``default``: how every muscle is asked for (``"omit the key"``, ``"None"``).

    Raises:
        StudyError: at ``muscles.select``.
    """
    if select is not None and not len(select):  # (it had kept every muscle)
        raise StudyError("muscles.select", f"must name at least one muscle ({default} for every "
                                           "muscle of the set)")
    twice = repeated(select)
    if twice:
        raise StudyError("muscles.select", f"names {', '.join(map(repr, twice))} twice")


@dataclass(frozen=True)
class MuscleSource:
    """Where the muscles come from (``[muscles]``): a registered set, a file or inline MTU
    parameters; the muscles kept, the side, the curve set, the model bodies.

    ``muscle_set`` holds the :class:`~musclealloc.muscles.sets.MuscleSet` itself: the scenario
    parser loads a registered set into it, so a spec sent to another process (``--jobs``,
    Dask) carries a set registered in Python in this one. A set given here wins over ``set``.
    """

    set: str | None = field(default=None, metadata=toml_key(
        "set", "registered muscle set (gait default: gait2392_ankle)"))
    file: FilePath | None = field(default=None, metadata=toml_key(
        "file", "muscle-set file (.toml or .csv)"))
    parameters: tuple[Mapping[str, Any], ...] | None = field(default=None, metadata=toml_key(
        "parameters", "inline MTU parameters", opt_in=True))
    select: tuple[str, ...] | None = field(default=None, metadata=toml_key(
        "select", "muscles to keep, in this order"))
    side: str | None = field(default=None, metadata=toml_key(
        "side", "side of a registered set", allowed=("r", "l")))
    curves: str = field(default="thelen2003", metadata=toml_key(
        "curves", "curve set", allowed=("thelen2003", "degroote2016")))
    bodies: Mapping[str, str] | None = field(default=None, metadata=toml_key(
        "bodies", "segment -> model body", opt_in=True))
    origins: Mapping[str, str] | None = field(default=None, metadata=toml_key(
        "origins", "segment -> reference-origin point", opt_in=True))
    muscle_set: Any = None

    def __post_init__(self) -> None:
        """Its fields checked as a scenario file's keys are, where it is built
        (:func:`check_fields`), and ``select`` naming at least one muscle, none twice.

        Raises:
            StudyError: naming the key (and the field).
        """
        check_fields(self, "muscles")
        _check_select(self.select, "None")

    @staticmethod
    def check_source(f: Any) -> None:
        """Scenario-file rules of ``[muscles]`` (run by the kinds' rules): one source at most,
        a registered set's name, a ``.toml`` or ``.csv`` file.

        Args:
            f: the file's settings (:class:`~musclealloc.studies.keys.FileSettings`).
        """
        from musclealloc.studies.keys import unknown

        mus = f["muscles"]
        _check_select(mus.get("select"), "omit the key")
        sources = [k for k in ("set", "file", "parameters") if k in f.given_in("muscles")]
        if len(sources) > 1:
            raise StudyError(f"muscles.{sources[1]}", "give only one of set, file or "
                                                      f"parameters (got {', '.join(sources)})")
        if mus.get("set") is not None:
            from musclealloc.muscles.sets import available_muscle_sets

            sets = available_muscle_sets()
            if mus["set"] not in sets:
                raise unknown("muscles.set", mus["set"], sets, "muscle set")
        if mus.get("file") is not None and Path(mus["file"]).suffix.lower() not in (".toml",
                                                                                    ".csv"):
            raise StudyError("muscles.file",
                             f"must be a .toml or .csv muscle-set file: {mus['file']}")

    def resolved(self) -> MuscleSource:
        """This source with ``muscle_set`` loaded when ``set`` names a registered set (in this
        process: call it before sending the spec to another one)."""
        if self.muscle_set is not None or self.set is None:
            return self
        from musclealloc.muscles.sets import load_muscle_set

        with stage("muscles.set"):
            mset = load_muscle_set(self.set, side=self.side or "r")
        return dataclasses.replace(self, muscle_set=mset)

    def load(self) -> Any:
        """The :class:`~musclealloc.muscles.sets.MuscleSet`, restricted to ``select``."""
        from musclealloc.muscles.sets import MuscleSet, read_muscle_set

        if self.muscle_set is not None:
            mset = self.muscle_set
        elif self.file:
            with stage("muscles.file", f"cannot read {self.file}"):
                mset = read_muscle_set(self.file)
        else:
            mset = self.resolved().muscle_set
        if not self.select:
            return mset
        by_name = {m.name: m for m in mset.muscles}
        for n in self.select:
            if n not in by_name:
                raise StudyError("muscles.select", f"no muscle {n!r} in set {mset.name!r} "
                                                   f"(muscles: {', '.join(by_name)})")
        return MuscleSet(name=mset.name, muscles=[by_name[n] for n in self.select],
                         side=mset.side, generic_lengths=dict(mset.generic_lengths),
                         source=mset.source)


@dataclass(frozen=True)
class OutputOptions(CheckedSpec):
    """How a run writes its outputs (``[output]``): not part of the study, read by the runner."""

    _section: ClassVar[str | None] = "output"

    report: bool = field(default=True, metadata=toml_key(
        "report", "write report.html (musclealloc.app.report)"))
    float_format: str = field(default="%.10g", metadata=toml_key(
        "float_format", "printf format of CSV numbers"))
    lambdas: bool = field(default=False, metadata=toml_key(
        "lambdas", "also write lambdas.csv per allocation", needs=("lambdas",)))


def muscle_table(names: Sequence[str], groups: Mapping[str, str], f0: Sequence[float]
                 ) -> list[dict[str, Any]]:
    """``summary.json`` ``muscles``: ``[{name, group, f0 (N)}]``.

    Args:
        names: the muscle names.
        groups: muscle name -> group label (missing or empty: None).
        f0: maximum isometric force of each muscle of ``names``, N.
    """
    return [{"name": n, "group": groups.get(n) or None, "f0": float(f)}
            for n, f in zip(names, f0, strict=True)]


# ---------------------------------------------------------------------------------------------
# Results
# ---------------------------------------------------------------------------------------------
@dataclass
class StudyResult:
    """What a study returns: arrays and tables, and the pieces of ``summary.json``.

    A result class names in ``provides`` the quantities its summary reports for the run-health
    checks and the optional outputs it writes (``"segment_lengths"``, ``"lambdas"``; the
    ``needs`` of :class:`musclealloc.app.health.Checks` and :class:`OutputOptions` fields):
    a ``[checks]`` or ``[output]`` key applies to the kinds that provide what it needs. Those
    of the allocation come with an :class:`~musclealloc.studies.allocation.AllocationSpec`
    field (its ``provides``).

    Attributes:
        kind: the kind of study.
        n_frames: frames analysed (allocated frames when there is an allocation).
        summary: the study's entries of ``summary.json`` (``muscles``, ``allocations``,
            ``gait``, ``curves``, ``notes``, ``notices``, ...), JSON-serialisable; every entry
            is written to ``summary.json``.
        allocations: ``(criterion, solver) ->`` the allocation result.
        timings_s: wall time per stage (s).
    """

    provides: ClassVar[tuple[str, ...]] = ()

    kind: str
    n_frames: int = 0
    summary: dict[str, Any] = field(default_factory=dict)
    allocations: dict[tuple[str, str], Any] = field(default_factory=dict)
    timings_s: dict[str, float] = field(default_factory=dict)

    def tables(self, *, lambdas: bool = False) -> dict[str, pd.DataFrame]:
        """The output tables: relative file name (``allocation/cubic__NATIVE/forces.csv``) ->
        table. ``lambdas``: also the multipliers of each allocation."""
        return {}

    def write_files(self, folder: Path) -> list[str]:
        """Write the outputs that are not CSV tables (``.sto``, figures) into ``folder``; the
        relative names written."""
        return []


# ---------------------------------------------------------------------------------------------
# Registry and run
# ---------------------------------------------------------------------------------------------
_STUDIES: dict[str, tuple[type, Callable[..., StudyResult]]] = {}


def register_study(kind: str, spec: type) -> Callable[[Callable[..., StudyResult]],
                                                      Callable[..., StudyResult]]:
    """Decorator registering ``run(spec, *, progress=None) -> StudyResult`` for ``kind``."""

    def deco(fn: Callable[..., StudyResult]) -> Callable[..., StudyResult]:
        if kind in _STUDIES and _STUDIES[kind][0] is not spec:
            raise ValueError(f"study kind {kind!r} is already registered")
        _STUDIES[kind] = (spec, fn)
        return fn

    return deco


#: The modules of :mod:`musclealloc.studies` holding the shipped kinds (each registers its own
#: on import), in the order the kinds are listed (``scenario.kind``'s allowed values, the keys'
#: ``kinds``, ``docs/scenarios.md``); any other registered kind is listed after them.
_KIND_MODULES: tuple[str, ...] = ("gait", "model", "mtu", "osim", "lab_gait")


def _load_kinds() -> None:
    import importlib

    for name in _KIND_MODULES:
        importlib.import_module(f"musclealloc.studies.{name}")


def study_kinds() -> dict[str, type]:
    """Kind -> spec class: the shipped kinds in the order of ``_KIND_MODULES``, then any other
    in registration order."""
    _load_kinds()
    mods = [f"musclealloc.studies.{m}" for m in _KIND_MODULES]

    def rank(item: tuple[int, str]) -> tuple[int, int]:
        mod = _STUDIES[item[1]][0].__module__
        return (mods.index(mod) if mod in mods else len(mods), item[0])

    return {k: _STUDIES[k][0] for _, k in sorted(enumerate(_STUDIES), key=rank)}


def spec_class(kind: str) -> type:
    """The spec class of ``kind`` (``KeyError`` naming the kinds if unknown)."""
    _load_kinds()
    if kind not in _STUDIES:
        raise KeyError(f"unknown study kind {kind!r} (kinds: {', '.join(_STUDIES)})")
    return _STUDIES[kind][0]


def result_class(kind: str) -> type:
    """The result class of ``kind``: the return annotation of its run function
    (:class:`StudyResult` when it has none).

    Args:
        kind: a registered kind of study.
    """
    spec_class(kind)
    fn = _STUDIES[kind][1]
    tp = getattr(fn, "__annotations__", {}).get("return")
    if isinstance(tp, str):
        import typing

        tp = eval(tp, {**vars(typing), **getattr(fn, "__globals__", {})})  # its own annotation
    return tp if isinstance(tp, type) and issubclass(tp, StudyResult) else StudyResult


def provided(kind: str) -> frozenset[str]:
    """The quantities the results of ``kind`` provide (:attr:`StudyResult.provides`): those of
    its result class (:func:`result_class`) and of the nested specs of its spec's sections
    (``AllocationSpec.provides``: what every allocation's summary reports).

    Args:
        kind: a registered kind of study.
    """
    cls = spec_class(kind)
    out = set(result_class(kind).provides)
    for f in dataclasses.fields(cls):
        if "section" in f.metadata:
            out.update(getattr(field_type(cls, f), "provides", ()))
    return frozenset(out)


def run(spec: Any, *, progress: Step | None = None) -> StudyResult:
    """Run one study: the public Python API (``musclealloc.run(GaitStudy())``).

    Args:
        spec: a study spec (:class:`~musclealloc.studies.GaitStudy`, ``LabGaitStudy``,
            ``ModelStudy``, ``MtuStudy``, ``OsimStudy``).
        progress: called with a short text per stage.

    Returns:
        The kind's result (a :class:`StudyResult`).

    Raises:
        StudyError: one line naming the scenario key of the spec field at fault.
    """
    _load_kinds()
    for _kind, (cls, fn) in _STUDIES.items():
        if type(spec) is cls:  # (its fields were checked when it was built: check_fields)
            return fn(spec, progress=progress or _no_step)
    raise TypeError(f"not a study spec: {type(spec).__name__} (specs: "
                    f"{', '.join(c.__name__ for c, _ in _STUDIES.values())})")


def check_fields(spec: Any, section_name: str | None = None) -> None:
    """A spec's fields checked as a scenario file's keys are, from what their metadata
    (:func:`toml_key`) and annotations already declare: the form (a number, a list of names, a
    path, a table, None where the key may be left out or off), the allowed values, the bounds
    (``minimum``, ``positive``); a nested spec's field holds a spec of its type (which checks its
    own fields). Each spec calls it in ``__post_init__``, so a spec built in Python is refused
    where it is built, naming the key and the field, not deep inside a run (a scenario file's
    keys are checked before its spec is built, so its messages are the file's).

    Args:
        spec: a study spec or a nested spec.
        section_name: the section of a nested spec's keys (None for a study spec).

    Raises:
        StudyError: naming the scenario key, e.g. ``[allocation] epsilon: must be >= 0, got -1
            (AllocationSpec.epsilon_Nm)``.
    """
    from musclealloc.studies.keys import check_spec_value

    cls = type(spec)
    for f in dataclasses.fields(spec):
        md = f.metadata
        value = getattr(spec, f.name)
        if "section" in md:
            nested = field_type(cls, f)
            if isinstance(nested, type) and not isinstance(value, nested):
                raise StudyError(md["section"], f"must be a spec of type {nested.__name__}, got "
                                                f"{type(value).__name__} {value!r} "
                                                f"({cls.__name__}.{f.name})")
            continue
        if "toml" not in md:
            continue
        key = md["toml"] if section_name is None else f"{section_name}.{md['toml']}"
        try:
            check_spec_value(key, value, field_type(cls, f), allowed=md["allowed"],
                             minimum=md["minimum"], positive=md["positive"])
        except StudyError as exc:
            raise type(exc)(exc.key, f"{exc.problem} ({cls.__name__}.{f.name})") from None


# ---------------------------------------------------------------------------------------------
# Small numeric helpers of the summaries
# ---------------------------------------------------------------------------------------------
def nanmax(x: Any) -> float:
    """The largest finite-or-inf value of ``x`` ignoring NaN; NaN when there is none."""
    import numpy as np

    x = np.asarray(x, float)
    return float(np.nanmax(x)) if x.size and np.any(np.isfinite(x)) else float("nan")


def heel_strike_entry(offsets: Any) -> dict[str, Any]:
    """A leg's ``summary.json`` entries of its heel-strike offsets (s; each plate heel strike
    minus the nearest kinematic one, :func:`fccf.motion.strides.heel_strike_offsets`): every
    pair's, ``heel_strike_offsets_s``, and their median, ``heel_strike_offset_s`` (None for
    no pair), the value ``[checks] max_heel_strike_offset_s`` reads."""
    import numpy as np

    off = np.asarray(offsets, float)
    return {"heel_strike_offsets_s": [float(v) for v in off],
            "heel_strike_offset_s": float(np.median(off)) if off.size else None}


def repeated(values: Any) -> list[Any]:
    """The values that occur more than once in ``values`` (sorted; [] for None)."""
    vals = list(values or ())
    return sorted({v for v in vals if vals.count(v) > 1})


def total_or_none(x: Any) -> float | None:
    """The sum of the finite values of ``x``; None when there is none (a sum over no solved
    frame is not a total of 0)."""
    import numpy as np

    x = np.asarray(x, float)
    return float(np.nansum(x)) if np.isfinite(x).any() else None


def largest_column(x: Any, *, rtol: float = 1e-9) -> int:
    """The column of ``x: (n_frames, n_columns)`` holding the largest finite value; columns whose
    largest value is within ``rtol`` of it count as tied and the first of them is returned (a
    min/max allocation brings many muscles to the same level, equal only to round-off, so the
    plain argmax would name whichever round-off favours)."""
    import numpy as np

    x = np.asarray(x, float)
    col = np.max(np.where(np.isfinite(x), x, -np.inf), axis=0)
    top = col.max()
    return int(np.flatnonzero(col >= top - rtol * abs(top))[0])


def frame_ranges(frames: Sequence[int] | Any) -> str:
    """Frame indices as ranges, ``[3, 4, 5, 9]`` -> ``"3-5, 9"``.

    Args:
        frames: frame indices (any order; sorted here).
    """
    idx = sorted(int(i) for i in frames)
    out: list[str] = []
    start = prev = None
    for i in [*idx, None]:
        if start is not None and (i is None or i != prev + 1):
            out.append(f"{start}" if start == prev else f"{start}-{prev}")
            start = None
        if i is not None and start is None:
            start = i
        prev = i
    return ", ".join(out)


# ---------------------------------------------------------------------------------------------
# Specs from resolved scenario settings
# ---------------------------------------------------------------------------------------------
def setting(path: str, convert: Callable[[Any], Any] | None = None) -> dict[str, Any]:
    """Metadata of a field read from the resolved settings at ``path`` (dotted; relative to the
    section for a nested spec) but not a key of its own (``allocation.runs``, ``loads``).

    Args:
        path: the dotted settings path.
        convert: applied to the value found, or None to take it as it is.
    """
    return {"setting": path, "convert": convert}


def _frozen(value: Any) -> Any:
    """Lists -> tuples (recursively); tables stay tables."""
    if isinstance(value, list | tuple):
        return tuple(_frozen(v) for v in value)
    if isinstance(value, Mapping):
        return {k: _frozen(v) if isinstance(v, list) and all(
            isinstance(x, int | float | str) for x in v) else v for k, v in value.items()}
    return value


def _lookup(settings: Mapping[str, Any], dotted: str) -> tuple[bool, Any]:
    node: Any = settings
    for part in dotted.split("."):
        if not isinstance(node, Mapping) or part not in node:
            return False, None
        node = node[part]
    return True, node


def _build(cls: type, settings: Mapping[str, Any], sec: str | None) -> Any:
    kwargs: dict[str, Any] = {}
    for f in dataclasses.fields(cls):
        md = f.metadata
        if "section" in md:
            kwargs[f.name] = _build(_nested_type(cls, f), settings.get(md["section"]) or {},
                                    md["section"])
            continue
        if "toml" in md:
            path = md["toml"]
            found, value = _lookup(settings, path)
            if not found:
                continue
            from musclealloc.studies.keys import is_or_false, is_table

            tp = field_type(cls, f)
            if is_or_false(tp) and value is False:
                value = None
            kwargs[f.name] = value if is_table(tp) else _frozen(value)
        elif "setting" in md:
            found, value = _lookup(settings, md["setting"])
            if found:
                kwargs[f.name] = md["convert"](value) if md["convert"] else value
    return cls(**kwargs)


def _nested_type(cls: type, f: dataclasses.Field) -> type:
    default = f.default_factory() if f.default_factory is not dataclasses.MISSING else f.default
    return type(default)


def spec_from_settings(kind: str, settings: Mapping[str, Any]) -> Any:
    """The spec of ``kind`` from a scenario's resolved settings (``{section: {key: value}}``,
    :attr:`musclealloc.app.scenario.Scenario.settings`): every field read from its key."""
    return _build(spec_class(kind), settings, None)
