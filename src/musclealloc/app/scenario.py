"""Scenario and suite files: schema, validation, sweeps.

A *scenario* is one TOML file describing one analysis; a *suite* is a TOML file with a
``[suite]`` table that lists scenario files, globs a folder, or sweeps parameters of a base
scenario. Every key, type, default and allowed value is documented in ``docs/scenarios.md``;
:data:`SCHEMA` is the machine-readable version, derived from the study specs' fields (a key's
type is its field's annotation, checked by :mod:`musclealloc.studies.keys`); the rules that
combine keys are each kind's spec's ``check_file``. Nothing here names a kind of study.

Scenario file layout (sections, all optional except what the kind needs)::

    [scenario]   name, description, kind = "gait" | "model" | "mtu" | "osim"
    [subject]    sex, age_group, height_m, mass_kg
    [model]      file (fccf TOML model) | segments (human sub-model from the subject), gravity
    [osim]       model, ik, external_loads, actuators, lowpass_hz, filter, time_range_s, mode,
                 sto_name (kind "osim": an OpenSim model's ID and static optimisation)
    [motion]     gait: trial | markers + grf (+ plate, side, marker_names, units, forward, up)
                 model: time_s, static, angle_unit, drivers = { name = value(s) }
    [[loads]]    model: type = "point_force" | "moment", body, point, force_N, moment_Nm, name
    [analysis]   kinematics, inverse_dynamics, allocation, anthropometry, cutoff_hz, frames,
                 on_slack, moment_arms
    [muscles]    set | file | parameters, select, side, curves, bodies, origins
    [allocation] criteria, solver, solvers, solver_settings, balanced, epsilon, normalization,
                 p, reserves, method, batch
    [mtu]        sweep = "force_length" | "force_velocity" | "passive", activations, lm_norm,
                 vm_norm
    [checks]     max_non_optimal_frames, max_force_f0, grf_bw_range, max_residual,
                 max_reserve_fraction, max_passive_f0, segment_length_tolerance (run health)
    [output]     report, float_format, lambdas

Units are SI and carried in the key names (``height_m``, ``force_N``, ``moment_Nm``, ``time_s``);
angles are rad unless ``motion.angle_unit = "deg"``. Relative paths are relative to the file that
names them. A numeric series may be a number, an array, or a range table
``{ start = a, stop = b, num = n }`` (``numpy.linspace``, both ends included).

Validation happens on load: every problem raises :class:`musclealloc.exceptions.ScenarioError`
with one line naming the file, the ``[section] key`` and the allowed values, e.g.::

    scenarios/x.toml: [allocation] solver: unknown solver 'FOO' (installed: CLARABEL, ...)

A validated :class:`Scenario` carries the *resolved* settings (every default filled in, paths
absolute, the plan of (criterion, solver) runs) and :attr:`Scenario.settings_hash`, a SHA-256 of
the settings and of the contents of every data file it names (used to skip finished runs).

Suite file layout::

    [suite]      name, description, scenarios = [paths], glob = "pattern" | [patterns], base
    [overrides]  "section.key" = value            (applied to every scenario of the suite)
    [sweep]      mode = "product" | "zip", skip_incapable = true,
                 [sweep.parameters] "section.key" = [values]   (expanded from ``base``)
    [run]        jobs, dask                       (defaults for ``musclealloc run``)

A file path in ``[overrides]`` or ``[sweep.parameters]`` (a key of type ``FilePath``) is relative
to the suite file, as every path is relative to the file that names it (``--set`` paths: to the
scenario file). A sweep point is named ``<base name>__<leaf>-<value>[__...]``; with
``skip_incapable`` the points whose solver cannot take their criterion are dropped (listed in
:attr:`Suite.skipped`).
"""

from __future__ import annotations

import contextlib
import copy
import dataclasses
import difflib
import glob as _glob
import hashlib
import itertools
import json
import re
import tomllib
import typing
from collections.abc import Callable, Iterator, Mapping, Sequence
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path
from typing import Any

from musclealloc.exceptions import ScenarioError
from musclealloc.studies.allocation import IncapableSolver
from musclealloc.studies.base import (
    NO_FILE_DEFAULT,
    FilePath,
    MuscleSource,
    OutputOptions,
    StudyError,
    StudyErrors,
    field_type,
    first_line,
    provided,
    spec_from_settings,
    study_kinds,
)
from musclealloc.studies.keys import (
    FileSettings,
    allowed_text,
    check_value,
    is_file_path,
    type_name,
    type_text,
    unknown_text,
)

__all__ = [
    "KINDS",
    "SCHEMA",
    "LOAD_KEYS",
    "TABLE_ARRAYS",
    "SUITE_SCHEMA",
    "DEFAULT_SCENARIO",
    "Key",
    "Scenario",
    "InvalidScenario",
    "Suite",
    "is_suite_file",
    "load_scenario",
    "scenario_from_dict",
    "load_suite",
    "expand_paths",
    "default_scenario_path",
    "apply_overrides",
    "parse_override",
    "SECTIONS",
    "key_table",
    "doc_tables",
]

#: Kinds of scenario: one per study spec (:func:`musclealloc.studies.study_kinds`, in its order).
KINDS: tuple[str, ...] = tuple(study_kinds())
#: File name of the default scenario (``scenarios/`` in the current directory, else packaged).
DEFAULT_SCENARIO = "winter_gait.toml"

_NAME_RE = re.compile(r"^[A-Za-z0-9][A-Za-z0-9_.+=-]*$")


# ---------------------------------------------------------------------------------------------
# Schema
# ---------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class Key:
    """One key of the schema.

    Attributes:
        type: the value's type, a typing form: the spec field's type annotation (``float``,
            ``tuple[str, ...]``, ``FilePath | None``, ``OrFalse[float]``, ...; how each is
            written in a file: :mod:`musclealloc.studies.keys`).
        default: value when absent (``None``: no default / decided by the kind).
        allowed: allowed values (strings compared case-sensitively), or None.
        kinds: scenario kinds the key applies to.
        doc: one-line description (``docs/scenarios.md`` says more).
        minimum: inclusive lower bound of numbers, or None; ``positive``: strictly > 0.
        kind_defaults: kind -> default, for the kinds whose default differs from ``default``.
        file_suffix: a text that ends with it is a file path (a preset name otherwise:
            ``motion.marker_set``), or None.
    """

    type: Any
    default: Any = None
    allowed: tuple[Any, ...] | None = None
    kinds: tuple[str, ...] = KINDS
    doc: str = ""
    minimum: float | None = None
    positive: bool = False
    kind_defaults: Mapping[str, Any] | None = None
    file_suffix: str | None = None

    def default_for(self, kind: str) -> Any:
        """The default of this key in a scenario of ``kind``."""
        if self.kind_defaults and kind in self.kind_defaults:
            return self.kind_defaults[kind]
        return self.default

    def check(self, key: str, value: Any, base_dir: Path) -> Any:
        """``value`` checked and normalised (:func:`musclealloc.studies.keys.check_value`)."""
        return check_value(key, value, self.type, base_dir=base_dir, allowed=self.allowed,
                           minimum=self.minimum, positive=self.positive)


#: Sections of a scenario file, in the order of the file layout (and of the documentation).
SECTIONS: tuple[str, ...] = ("scenario", "subject", "model", "motion", "osim", "analysis",
                             "muscles", "allocation", "mtu", "checks", "output")

#: The keys of ``[scenario]``, the file's own (every other key is a field of a spec).
_HEADER: dict[str, Key] = {
    "name": Key(str, None, doc="output folder name (default: the file stem)"),
    "description": Key(str, "", doc="free text, copied to summary.json"),
    "kind": Key(str, None, doc="kind of study (default: inferred)"),
}


def _field_keys(cls: type, kind: str, sec: str | None, out: dict[tuple[str, str], list],
                opt_in: Sequence[str] = ()) -> None:
    """(section, key) -> [(kind, field type, field metadata, default)] of the spec ``cls``: the
    keys of its fields and of its nested specs' (a nested spec's ``opt_in`` keys when its
    field names them); a key that ``needs`` a quantity only if ``kind`` provides one."""
    for i, f in enumerate(dataclasses.fields(cls)):
        md = f.metadata
        if "section" in md:
            nested = (f.default_factory() if f.default_factory is not dataclasses.MISSING
                      else f.default)
            _field_keys(type(nested), kind, md["section"], out, md["opt_in"])
            continue
        if "toml" not in md or (md["opt_in"] and md["toml"] not in opt_in):
            continue
        if md["needs"] is not None and not provided(kind) & set(md["needs"]):
            continue
        section, key = (sec, md["toml"]) if sec is not None else md["toml"].split(".", 1)
        default = f.default if md["file_default"] is NO_FILE_DEFAULT else md["file_default"]
        # a nested spec's keys in its field order; a study spec's in the order first seen
        order = i if sec is not None else len(out)
        out.setdefault((section, key), [(order, None, None, None)]).append(
            (kind, field_type(cls, f), md, default))


def _kinds() -> list[str]:
    return list(study_kinds())


def _schema_from_specs() -> dict[str, dict[str, Key]]:
    """:data:`SCHEMA` from the fields of the study specs (:func:`musclealloc.studies.
    study_kinds`), of :class:`musclealloc.studies.base.OutputOptions` and of
    :class:`musclealloc.app.health.Checks`: a key's type is the field's annotation, its kinds
    the specs that have it (a nested spec's: the specs with a field of its type; a ``[checks]``
    or ``[output]`` key's: the kinds that provide what it needs), its default the field's (per
    kind where they differ), its allowed values the union."""
    from musclealloc.app.health import Checks

    kinds = study_kinds()
    found: dict[tuple[str, str], list] = {}
    order = _kinds()
    for kind in order:
        _field_keys(kinds[kind], kind, None, found)
    for kind in order:
        for options, sec in ((Checks, "checks"), (OutputOptions, "output")):
            _field_keys(options, kind, sec, found)
    sections = [*SECTIONS[:-2], *dict.fromkeys(s for s, _ in found if s not in SECTIONS),
                *SECTIONS[-2:]]  # a new kind's own section goes before [checks], [output]
    schema: dict[str, dict[str, Key]] = {sec: {} for sec in sections}
    schema["scenario"] = {**_HEADER, "kind": dataclasses.replace(
        _HEADER["kind"], allowed=tuple(order), doc=" | ".join(order) + " (default: inferred)")}
    for (sec, key), (_, *uses) in sorted(found.items(), key=lambda kv: (
            sections.index(kv[0][0]), kv[1][0][0])):
        _, tp, md, first = uses[0]
        allowed: list[Any] = []
        for _, t, m, _ in uses:
            if type_text(t) != type_text(tp):  # pragma: no cover - a spec error
                raise AssertionError(f"{sec}.{key}: types {t} and {tp}")
            allowed += [a for a in (m["allowed"] or ()) if a not in allowed]
        defaults = {k: d for k, _, _, d in uses}
        schema[sec][key] = Key(
            tp, first, tuple(allowed) if md["allowed"] is not None else None,
            tuple(k for k, _, _, _ in uses), md["doc"], md["minimum"], md["positive"],
            kind_defaults={k: d for k, d in defaults.items() if d != first} or None,
            file_suffix=md.get("file_suffix"))
    return schema


def _table_arrays() -> dict[str, tuple[tuple[str, ...], type]]:
    """Arrays of tables of a scenario file (``[[loads]]``): the spec fields read from a
    top-level setting whose annotation is ``tuple[<dataclass with toml_key fields>, ...]``;
    name -> (the kinds that have it, the dataclass of one entry)."""
    out: dict[str, tuple[tuple[str, ...], type]] = {}
    for kind in _kinds():
        cls = study_kinds()[kind]
        for f in dataclasses.fields(cls):
            name = f.metadata.get("setting")
            args = typing.get_args(field_type(cls, f))
            if name is None or "." in name or len(args) != 2 or args[1] is not Ellipsis:
                continue
            if dataclasses.is_dataclass(args[0]):
                kinds, _ = out.get(name, ((), args[0]))
                out[name] = ((*kinds, kind), args[0])
    return out


#: Sections -> keys of a scenario file, derived from the spec fields (:func:`_schema_from_specs`).
SCHEMA: dict[str, dict[str, Key]] = _schema_from_specs()
#: Arrays of tables of a scenario file (``[[loads]]``) -> the keys of one entry.
TABLE_ARRAYS: dict[str, dict[str, Key]] = {}
for _name, (_kinds_of, _cls) in _table_arrays().items():
    TABLE_ARRAYS[_name] = {
        f.metadata["toml"]: Key(field_type(_cls, f),
                                None if f.default is dataclasses.MISSING else f.default,
                                f.metadata["allowed"], _kinds_of, doc=f.metadata["doc"])
        for f in dataclasses.fields(_cls) if "toml" in f.metadata}
#: Keys of one ``[[loads]]`` entry (model scenarios).
LOAD_KEYS: dict[str, Key] = TABLE_ARRAYS.get("loads", {})

#: Sections -> keys of a suite file.
SUITE_SCHEMA: dict[str, dict[str, Key]] = {
    "suite": {
        "name": Key(str, None, doc="suite name (default: the file stem)"),
        "description": Key(str, "", doc="free text"),
        "scenarios": Key(tuple[FilePath, ...], (), doc="scenario (or suite) files"),
        "glob": Key(tuple[str, ...], (), doc="glob pattern(s) relative to the suite's folder"),
        "base": Key(FilePath, None, doc="base scenario of the sweep"),
    },
    "overrides": {},  # free: "section.key" = value
    "sweep": {
        "mode": Key(str, "product", ("product", "zip"), doc="combine the parameters"),
        "skip_incapable": Key(bool, True, doc="drop points whose solver cannot take the "
                                              "criterion"),
        "parameters": Key(Mapping[str, Any], None, doc='"section.key" = [values]'),
    },
    "run": {
        "jobs": Key(int, None, doc="parallel processes (default 1)", minimum=1),
        "dask": Key(str, None, doc='Dask scheduler address, or "local"'),
    },
}

#: every kind of study (a kind registered in musclealloc.studies beyond these comes last)
KINDS = tuple(SCHEMA["scenario"]["kind"].allowed)
_SECTION_ORDER = tuple(SCHEMA)


def _own_sections() -> dict[str, str]:
    """Section (or array of tables) -> the one kind whose spec has every key of it (``[model]``
    -> model): a file with it is of that kind, and it does not apply to another."""
    out = {}
    for sec, keys in (*SCHEMA.items(), *TABLE_ARRAYS.items()):
        kinds = {k for key in keys.values() for k in key.kinds}
        if len(kinds) == 1 and sec not in ("scenario", "checks", "output"):
            out[sec] = kinds.pop()
    return out


#: section -> the kind it belongs to alone (``[model]``, ``[mtu]``, ``[osim]``, ``[[loads]]``)
_OWN_SECTIONS: dict[str, str] = _own_sections()


# ---------------------------------------------------------------------------------------------
# Results
# ---------------------------------------------------------------------------------------------
@dataclass
class Scenario:
    """A validated scenario.

    Attributes:
        name: output folder name.
        kind: one of :data:`KINDS`.
        source: the scenario file (None when built from a dict without one).
        settings: resolved settings, ``{section: {key: value}}`` (JSON-serialisable; paths as
            absolute strings; ``loads`` a list of tables; ``allocation.runs`` the list of
            ``{"criterion", "solver"}`` to run).
        files: dotted key (e.g. ``"motion.markers"``) -> data file it names.
        origin: how it was obtained (``"file"``, ``"suite <path>"``, ``"sweep <path>"``).
        spec: the typed study spec (:mod:`musclealloc.studies`) of the settings; a muscle set
            registered in Python is loaded into it, so it reaches worker processes.
    """

    name: str
    kind: str
    source: Path | None
    settings: dict[str, Any]
    files: dict[str, Path] = field(default_factory=dict)
    origin: str = "file"
    spec: Any = None

    def get(self, dotted: str, default: Any = None) -> Any:
        """A resolved setting by dotted key, e.g. ``get("allocation.epsilon")``; ``default``
        when the key does not apply to this scenario's kind.

        Raises:
            KeyError: ``dotted`` is not a key of the schema (a typo), with a suggestion.
        """
        section, _, rest = dotted.partition(".")
        key = rest.split(".")[0]
        if section in TABLE_ARRAYS and not rest:
            pass
        elif section not in SCHEMA:
            raise KeyError(_suggest(f"no section {section!r}", section,
                                    [*SCHEMA, *TABLE_ARRAYS]))
        elif key and key not in SCHEMA[section] and key not in self.settings.get(section, ()):
            # a key the kind's rules add (allocation.runs, motion.n_frames) is a key too
            raise KeyError(_suggest(f"no key {dotted!r}", key, list(SCHEMA[section])))
        node: Any = self.settings
        for part in dotted.split("."):
            if not isinstance(node, Mapping) or part not in node:
                return default
            node = node[part]
        return node

    @property
    def label(self) -> str:
        """The file that defined it, for messages."""
        return str(self.source) if self.source is not None else f"<scenario {self.name}>"

    def error(self, key: str | None, problem: str) -> ScenarioError:
        """A :class:`ScenarioError` naming this scenario's file and ``key`` (dotted)."""
        return ScenarioError(_message(self.label, key, problem))

    @property
    def settings_hash(self) -> str:
        """SHA-256 of the resolved settings, of the data files' contents (hex) and of what the
        package ships (:func:`package_digest`: its version and its data), so that a run of
        another release, or with other shipped data (Winter's trial, a muscle set), is not
        taken for this one's."""
        h = hashlib.sha256(package_digest())
        h.update(json.dumps(self.settings, sort_keys=True, default=str).encode())
        for key in sorted(self.files):
            h.update(key.encode())
            try:
                h.update(hashlib.sha256(self.files[key].read_bytes()).digest())
            except OSError:
                h.update(b"<unreadable>")
        return h.hexdigest()


def data_roots() -> list[Path]:
    """The folders of the data the packages ship (``fccf/data``, ``musclealloc/data``)."""
    import fccf
    import musclealloc

    return [Path(pkg.__file__).resolve().parent / "data" for pkg in (fccf, musclealloc)]


_PACKAGE_DIGEST: dict[tuple, bytes] = {}


def package_digest() -> bytes:
    """SHA-256 of the package's version and of every shipped data file (:func:`data_roots`;
    relative names and contents, ``.log`` files and caches left out; about 2 MB), hashed again
    only when a file's size or modification time differs from the last call's."""
    import musclealloc

    files = []
    for k, root in enumerate(data_roots()):
        for path in sorted(root.rglob("*")):
            if path.suffix != ".log" and "__pycache__" not in path.parts and path.is_file():
                st = path.stat()
                files.append((f"{k}/{path.relative_to(root).as_posix()}", path,
                              st.st_size, st.st_mtime_ns))
    key = (musclealloc.__version__, *((n, str(p), size, t) for n, p, size, t in files))
    if key not in _PACKAGE_DIGEST:
        h = hashlib.sha256(musclealloc.__version__.encode())
        for name, path, _, _ in files:
            h.update(name.encode())
            h.update(hashlib.sha256(path.read_bytes()).digest())
        _PACKAGE_DIGEST.clear()
        _PACKAGE_DIGEST[key] = h.digest()
    return _PACKAGE_DIGEST[key]


def _suggest(text: str, name: str, allowed: Sequence[str]) -> str:
    hint = difflib.get_close_matches(name, list(allowed), n=1)
    return text + (f"; did you mean {hint[0]!r}?" if hint else f" (known: {', '.join(allowed)})")


@dataclass
class InvalidScenario:
    """A scenario of a suite that failed validation (it is reported, the others still run)."""

    name: str
    source: Path | None
    message: str


@dataclass
class Suite:
    """An expanded suite.

    Attributes:
        name: suite name.
        source: the suite file.
        entries: scenarios in order; invalid ones as :class:`InvalidScenario`.
        skipped: ``(name, reason)`` of sweep points dropped by ``skip_incapable``.
        run: the ``[run]`` table (``jobs``, ``dask``).
        description: free text.
    """

    name: str
    source: Path
    entries: list[Scenario | InvalidScenario]
    skipped: list[tuple[str, str]] = field(default_factory=list)
    run: dict[str, Any] = field(default_factory=dict)
    description: str = ""

    @property
    def scenarios(self) -> list[Scenario]:
        """The valid scenarios."""
        return [e for e in self.entries if isinstance(e, Scenario)]


# ---------------------------------------------------------------------------------------------
# Messages
# ---------------------------------------------------------------------------------------------
def _message(label: str, key: str | None, problem: str) -> str:
    if key is None:
        return f"{label}: {problem}"
    section, _, rest = key.partition(".")
    where = f"[{section}] {rest}" if rest else f"[{section}]"
    return f"{label}: {where}: {problem}"


class _Incapable(ScenarioError):
    """A solver cannot take a criterion (sweeps may skip such points)."""


class _Ctx:
    """Error factory for one file; :meth:`collect` gathers errors so a file reports them all."""

    def __init__(self, label: str, overridden: Mapping[str, Any] | None = None) -> None:
        self.label = label
        self.errors: list[ScenarioError] = []
        self.overridden = dict(overridden or {})

    def error(self, key: str | None, problem: str, cls: type[ScenarioError] = ScenarioError):
        outer = [k for k in self.overridden if key is not None and key.startswith(f"{k}.")]
        if key in self.overridden:  # (not the file's value: say where it came from)
            problem = (f"{problem} (the value {self.overridden[key]!r} is given by --set or a "
                       "suite's [overrides], not by the file)")
        elif outer:  # a part of a table --set gave (allocation.solver_settings.SCS.x)
            problem = (f"{problem} ({outer[0]} = {self.overridden[outer[0]]!r} given by --set "
                       "or a suite's [overrides], not by the file)")
        elif key is not None and "." not in key and any(
                k.startswith(key + ".") for k in self.overridden):  # a section --set made
            ks = [k for k in self.overridden if k.startswith(key + ".")]
            problem = (f"{problem} ({', '.join(ks)} given by --set or a suite's [overrides], "
                       "not by the file)")
        elif key is not None:  # a rule between keys: one of them given by --set
            section = key.rsplit(".", 1)[0] if "." in key else ""
            # (the keys a message lists as allowed or suggests are not the rule's keys: an
            # override of allocation.epsilon had been blamed for an unknown key 'solvr')
            named = re.sub(r"\(allowed: [^)]*\)|; did you mean [^?]*\?", "", problem)
            given = [k for k in self.overridden if section and k.rsplit(".", 1)[0] == section
                     and re.search(rf"\b{re.escape(k.rsplit('.', 1)[-1])}\b", named)]
            if given:
                problem = (f"{problem} ({', '.join(f'{k} = {self.overridden[k]!r}' for k in given)}"
                           " given by --set or a suite's [overrides], not by the file)")
        return cls(_message(self.label, key, problem))

    def labelled(self, exc: StudyError) -> ScenarioError:
        """A spec's :class:`StudyError` (naming a key) as this file's error."""
        return self.error(exc.key, exc.problem,
                          _Incapable if isinstance(exc, IncapableSolver) else ScenarioError)

    @contextlib.contextmanager
    def checking(self) -> Iterator[None]:
        """Raise a :class:`StudyError` raised inside as this file's error."""
        try:
            yield
        except StudyError as exc:
            raise self.labelled(exc) from None

    @contextlib.contextmanager
    def collect(self) -> Iterator[None]:
        """Record a :class:`ScenarioError` raised inside instead of propagating it."""
        try:
            yield
        except StudyErrors as exc:  # (several lines of one rule: each its own)
            self.errors.extend(self.labelled(e) for e in exc.errors)
        except StudyError as exc:
            self.errors.append(self.labelled(exc))
        except ScenarioError as exc:
            self.errors.append(exc)

    def raise_errors(self) -> None:
        """Raise the collected errors: the error itself when one, else one line per error."""
        unique = list({str(e): e for e in self.errors}.values())
        if not unique:
            return
        if len(unique) == 1:
            raise unique[0]
        raise ScenarioError("\n".join(str(e) for e in unique))


def _unknown(ctx: _Ctx, key: str, name: str, allowed: Sequence[str], what: str = "key"):
    return ctx.error(key, unknown_text(name, allowed, what))


# ---------------------------------------------------------------------------------------------
# Scenario validation
# ---------------------------------------------------------------------------------------------
def _infer_kind(doc: Mapping[str, Any]) -> str:
    """The kind of a file without ``[scenario] kind``: that of its first section of one kind
    alone (``[osim]``, ``[mtu]``, ``[model]``, ``[[loads]]``), else the first kind whose spec's
    ``file_marks`` (dotted keys, ``motion.static_markers``) the file has, else the first kind."""
    for section in doc:
        if section in _OWN_SECTIONS:
            return _OWN_SECTIONS[section]
    kinds = study_kinds()
    for kind in _kinds():
        for mark in getattr(kinds[kind], "file_marks", ()):
            sec, _, key = mark.partition(".")
            body = doc.get(sec)
            if isinstance(body, Mapping) and (not key or key in body):
                return kind
    return _kinds()[0]


def _check_sections(ctx: _Ctx, doc: Mapping[str, Any]) -> None:
    allowed = [*_SECTION_ORDER, *TABLE_ARRAYS]
    for section, body in doc.items():
        with ctx.collect():
            _check_section(ctx, section, body, allowed)


def _check_section(ctx: _Ctx, section: str, body: Any, allowed: Sequence[str]) -> None:
    if section == "suite":
        raise ctx.error(None, "has a [suite] table: it is a suite file, not a scenario")
    if section not in allowed:
        raise _unknown(ctx, section, section, allowed, "section")
    if section in TABLE_ARRAYS:
        if not isinstance(body, list) or not all(isinstance(b, Mapping) for b in body):
            raise ctx.error(section, f"must be an array of tables ([[{section}]])")
    elif not isinstance(body, Mapping):
        raise ctx.error(section, f"must be a table ([{section}]), got {type_name(body)}")


def _resolve_section(
    ctx: _Ctx, section: str, body: Mapping[str, Any], kind: str, base_dir: Path
) -> tuple[dict[str, Any], set[str]]:
    """Checked values of one section with defaults; also the keys that were given."""
    schema = SCHEMA[section]
    for key in body:
        with ctx.collect():
            if key not in schema:  # (the keys of this kind: a gait file's [motion] had
                # listed lab_gait's keys as allowed)
                raise _unknown(ctx, f"{section}.{key}", key,
                               [k for k, sp in schema.items() if kind in sp.kinds]
                               or list(schema))
            if kind not in schema[key].kinds:
                raise ctx.error(
                    f"{section}.{key}",
                    f"does not apply to {kind!r} scenarios (it applies to: "
                    f"{allowed_text(schema[key].kinds)})",
                )
    out: dict[str, Any] = {}
    for key, spec in schema.items():
        if kind not in spec.kinds:
            continue
        if key in body:
            out[key] = None
            with ctx.collect():
                out[key] = spec.check(f"{section}.{key}", body[key], base_dir)
        else:
            d = spec.default_for(kind)
            out[key] = list(d) if isinstance(d, tuple) else d
    return out, set(body)


def _rules(kind: str) -> list[tuple[str | None, Callable[[FileSettings], None]]]:
    """The cross-key rules of ``kind``: its spec's ``check_file``, then those of its nested
    specs (``[allocation]``), with the section each needs (None: always run)."""
    cls = study_kinds()[kind]
    out: list[tuple[str | None, Callable[[FileSettings], None]]] = []
    if hasattr(cls, "check_file"):
        out.append((None, cls.check_file))
    for f in dataclasses.fields(cls):
        if "section" in f.metadata:
            nested = field_type(cls, f)
            if hasattr(nested, "check_file"):
                out.append((f.metadata["section"], nested.check_file))
    return out


def scenario_from_dict(
    doc: Mapping[str, Any],
    *,
    source: Path | str | None = None,
    base_dir: Path | str | None = None,
    name: str | None = None,
    origin: str = "file",
    overridden: Mapping[str, Any] | None = None,
) -> Scenario:
    """Validate a parsed scenario document.

    Args:
        doc: the parsed TOML.
        source: the file it came from (named in errors; its folder is the default ``base_dir``).
        base_dir: folder relative paths are resolved against.
        name: name overriding ``scenario.name`` and the file stem.
        origin: provenance text stored on the scenario.
        overridden: the dotted keys (and values) given from outside the file (``--set``, a
            suite's ``[overrides]``): an error at one of them says so.

    Raises:
        ScenarioError: one line naming the file and the key per problem; every problem of the
            file's keys is reported at once (one line each), then those of their combinations
            (the kind's rules: ``check_file`` of its spec, :mod:`musclealloc.studies.keys`).
    """
    src = None if source is None else Path(source)
    label = str(src) if src is not None else f"<scenario {name or 'dict'}>"
    ctx = _Ctx(label, overridden)
    if base_dir is None:
        base_dir = src.parent if src is not None else Path.cwd()
    base = Path(base_dir)
    if not isinstance(doc, Mapping):
        raise ctx.error(None, "must be a TOML table")
    _check_sections(ctx, doc)
    head = doc.get("scenario", {})
    head = head if isinstance(head, Mapping) else {}
    given_kind = head.get("kind")
    kind = given_kind if isinstance(given_kind, str) and given_kind in KINDS else None
    if given_kind is not None and kind is None:
        with ctx.collect():
            SCHEMA["scenario"]["kind"].check("scenario.kind", given_kind, base)
    kind = kind or _infer_kind(doc)
    for section in doc:
        with ctx.collect():
            owner = _OWN_SECTIONS.get(section, kind)
            if owner != kind:
                raise ctx.error(section, f"does not apply to {kind!r} scenarios ({owner} only)")
    settings: dict[str, Any] = {}
    given: dict[str, set[str]] = {}
    for section in _SECTION_ORDER:
        if _OWN_SECTIONS.get(section, kind) != kind:
            continue
        body = doc.get(section, {})
        settings[section], given[section] = _resolve_section(
            ctx, section, body if isinstance(body, Mapping) else {}, kind, base
        )
    sc = settings["scenario"]
    sc["kind"] = kind
    stem = src.stem if src is not None else "scenario"
    sc["name"] = name or sc.get("name") or stem
    with ctx.collect():
        if not _NAME_RE.match(sc["name"]):
            raise ctx.error("scenario.name", f"{sc['name']!r} is not a valid folder name "
                                             "(letters, digits, '_', '-', '.', '+', '=')")
        if len(sc["name"].encode()) > MAX_NAME_BYTES:
            raise ctx.error("scenario.name", f"is {len(sc['name'].encode())} characters long; "
                                             f"a run folder's name has at most "
                                             f"{MAX_NAME_BYTES}")
    with ctx.collect():
        _check_float_format(ctx, settings["output"]["float_format"])
    # every key checked on its own: report them all before checking their combinations
    ctx.raise_errors()
    files: dict[str, Path] = {}
    for section, body in settings.items():
        for key, spec in SCHEMA[section].items():
            if is_file_path(spec.type) and body.get(key):
                files[f"{section}.{key}"] = Path(body[key])
    checked = FileSettings(settings, given, doc, base)
    for section, rule in _rules(kind):
        if section is None or settings.get(section):
            with ctx.collect():
                rule(checked)
    files.update(checked.files)
    ctx.raise_errors()
    settings = {k: v for k, v in settings.items() if v or k in ("scenario", "output")}
    with ctx.collect():
        spec = _spec(kind, settings)
    ctx.raise_errors()
    if hasattr(spec, "check_names"):  # the names the file refers to, against its model
        with ctx.collect():
            spec.check_names()
        ctx.raise_errors()
    return Scenario(name=sc["name"], kind=kind, source=src, settings=settings, files=files,
                    origin=origin, spec=spec)


def _spec(kind: str, settings: Mapping[str, Any]) -> Any:
    """The study spec of resolved settings, with a registered muscle set loaded into each of its
    :class:`~musclealloc.studies.base.MuscleSource` fields (and their ``select`` checked)."""
    spec = spec_from_settings(kind, settings)
    loaded = {f.name: getattr(spec, f.name).resolved() for f in dataclasses.fields(spec)
              if isinstance(getattr(spec, f.name), MuscleSource)}
    for src in loaded.values():  # muscles.select of a registered set: checked now (its set is
        if src.select and src.muscle_set is not None:  # loaded; a file's, when it is read)
            src.load()
    return dataclasses.replace(spec, **loaded) if loaded else spec


def _check_float_format(ctx: _Ctx, fmt: str) -> None:
    try:
        text = fmt % 1.5
    except (TypeError, ValueError):
        text = ""
    if not text or "1" not in text:
        raise ctx.error("output.float_format", f"{fmt!r} is not a printf number format "
                                               "(e.g. '%.10g')")


# ---------------------------------------------------------------------------------------------
# Files
# ---------------------------------------------------------------------------------------------
def _read_toml(path: Path) -> dict[str, Any]:
    try:
        text = path.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise ScenarioError(f"{path}: file not found") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise ScenarioError(f"{path}: cannot read file ({exc})") from None
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ScenarioError(f"{path}: invalid TOML ({exc})") from None


def is_suite_file(path: Path | str) -> bool:
    """True if the TOML file has a top-level ``[suite]`` table (a suite, not a scenario).

    Args:
        path: the TOML file (unreadable or invalid: False).
    """
    try:
        return "suite" in _read_toml(Path(path))
    except ScenarioError:
        return False


def parse_override(text: str) -> tuple[str, Any]:
    """``"section.key=VALUE"`` -> ``(key, value)``; VALUE is read as a TOML value, else as a
    plain string (``--set allocation.solver=SCS``).

    Args:
        text: the ``--set`` argument.

    Raises:
        ScenarioError: no ``=`` or no ``section.`` in the key.
    """
    key, sep, raw = text.partition("=")
    key = key.strip()
    if not sep or not key or "." not in key:
        raise ScenarioError(f"--set {text!r}: expected section.key=VALUE")
    try:
        value = tomllib.loads(f"v = {raw.strip()}")["v"]
    except tomllib.TOMLDecodeError:
        value = raw.strip()
    return key, value


def apply_overrides(doc: Mapping[str, Any], overrides: Mapping[str, Any] | None) -> dict[str, Any]:
    """A deep copy of ``doc`` with ``{"section.key[.sub...]": value}`` set (tables created).

    Args:
        doc: the parsed scenario TOML.
        overrides: dotted key -> value (e.g. from :func:`parse_override`), or None.

    Raises:
        ScenarioError: a key without a section.
    """
    out = copy.deepcopy(dict(doc))
    for dotted, value in (overrides or {}).items():
        parts = str(dotted).split(".")
        if len(parts) < 2 or not all(parts):
            raise ScenarioError(f"override {dotted!r}: expected 'section.key'")
        node = out
        for part in parts[:-1]:
            nxt = node.get(part)
            if not isinstance(nxt, dict):
                nxt = {}
                node[part] = nxt
            node = nxt
        node[parts[-1]] = copy.deepcopy(value)
    return out


def load_scenario(
    path: Path | str,
    *,
    overrides: Mapping[str, Any] | None = None,
    name: str | None = None,
    origin: str = "file",
) -> Scenario:
    """Read and validate a scenario file (``overrides`` as in :func:`apply_overrides`).

    Args:
        path: the scenario TOML file (relative paths in it are from its folder).
        overrides: dotted key -> value, applied before validation.
        name: name overriding ``scenario.name`` and the file stem.
        origin: provenance text stored on the scenario.

    Raises:
        ScenarioError: unreadable file, invalid TOML, a suite file, or an invalid key/value.
    """
    p = Path(path)
    doc = apply_overrides(_read_toml(p), overrides)
    return scenario_from_dict(doc, source=p, base_dir=p.parent, name=name, origin=origin,
                              overridden=overrides)


def default_scenario_path(cwd: Path | str | None = None) -> Path:
    """``scenarios/winter_gait.toml`` of ``cwd`` if present, else the packaged copy."""
    here = Path(cwd) if cwd is not None else Path.cwd()
    local = here / "scenarios" / DEFAULT_SCENARIO
    if local.is_file():
        return local
    ref = resources.files("musclealloc").joinpath("data", "scenarios", DEFAULT_SCENARIO)
    return Path(str(ref))


# ---------------------------------------------------------------------------------------------
# Suites
# ---------------------------------------------------------------------------------------------
def _suite_section(ctx: _Ctx, doc: Mapping[str, Any], section: str, base: Path) -> dict:
    """The checked keys of one section of a suite file, defaults filled in; every problem is
    collected in ``ctx`` (a key at fault takes its default, so the rest is still checked)."""
    body = doc.get(section, {})
    if not isinstance(body, Mapping):
        with ctx.collect():
            raise ctx.error(section, f"must be a table, got {type_name(body)}")
        body = {}
    schema = SUITE_SCHEMA[section]
    out: dict[str, Any] = {}
    for key in body:
        if key not in schema:
            with ctx.collect():
                raise _unknown(ctx, f"{section}.{key}", key, list(schema))
    for key, spec in schema.items():
        out[key] = list(spec.default) if isinstance(spec.default, tuple) else spec.default
        if key not in body:
            continue
        n_errors = len(ctx.errors)
        with ctx.collect(), ctx.checking():
            out[key] = spec.check(f"{section}.{key}", body[key], base)
        item = typing.get_args(spec.type)
        if len(ctx.errors) > n_errors and isinstance(body[key], list) and item[1:] == (...,):
            # an array of files, one missing: the others are still members (and checked)
            del ctx.errors[n_errors:]
            out[key] = []
            for i, v in enumerate(body[key]):
                with ctx.collect(), ctx.checking():
                    out[key].append(check_value(f"{section}.{key}[{i}]", v, item[0],
                                                base_dir=base))
    return out


#: Longest scenario name (bytes of UTF-8): the run folder's name, and its temporary twin's
#: ``.<name>.tmp-<pid>-<8 hex>`` within the 255 bytes a file name may have.
MAX_NAME_BYTES = 200


def _fit_name(name: str) -> str:
    """A sweep point's name within :data:`MAX_NAME_BYTES`: as it is, or its start and a hash of
    the whole (12 hex digits of SHA-256), so that long values stay apart."""
    if len(name.encode()) <= MAX_NAME_BYTES:
        return name
    digest = hashlib.sha256(name.encode()).hexdigest()[:12]
    head = name.encode()[:MAX_NAME_BYTES - 14].decode(errors="ignore")
    return f"{head}--{digest}"


def _value_label(value: Any) -> str:
    if isinstance(value, list):
        return "+".join(_value_label(v) for v in value)
    if isinstance(value, bool):
        return str(value).lower()
    if isinstance(value, float):  # (%g, unless it loses digits: 6.0000001 is not 6)
        short = f"{value:g}"
        return short if float(short) == value else repr(value)
    if isinstance(value, Mapping):
        return "+".join(f"{k}={_value_label(v)}" for k, v in value.items())
    return re.sub(r"[^A-Za-z0-9_.+=-]", "_", str(value))


def load_suite(
    path: Path | str,
    *,
    overrides: Mapping[str, Any] | None = None,
    _seen: tuple[Path, ...] = (),
) -> Suite:
    """Read a suite file and expand it into scenarios (see the module docstring).

    ``overrides`` (e.g. ``--set``) are applied last, over the suite's ``[overrides]`` and the
    sweep values. A scenario that fails validation becomes an :class:`InvalidScenario` entry
    (reported by the runner; the others still run). Errors in the suite file itself raise
    :class:`ScenarioError`: every one of them, one line each, then the first line of each
    invalid scenario (checked with the valid ``[overrides]``).

    Args:
        path: the suite TOML file (with a ``[suite]`` table).
        overrides: dotted key -> value (above).
    """
    p = Path(path)
    ctx = _Ctx(str(p))
    extra = dict(overrides or {})
    doc = _read_toml(p)
    if "suite" not in doc:
        raise ctx.error(None, "has no [suite] table: it is not a suite file")
    for section in doc:
        if section not in SUITE_SCHEMA:
            with ctx.collect():
                raise _unknown(ctx, section, section, list(SUITE_SCHEMA), "section")
    base_dir = p.parent
    head = _suite_section(ctx, doc, "suite", base_dir)
    overrides = doc.get("overrides", {})
    if not isinstance(overrides, Mapping):
        with ctx.collect():
            raise ctx.error("overrides", "must be a table of \"section.key\" = value")
        overrides = {}
    good: dict[str, Any] = {}  # (the valid ones: the scenarios are still checked with them)
    for key, value in overrides.items():
        section = str(key).split(".")[0]
        if "." not in str(key) or section not in (*_SECTION_ORDER, *TABLE_ARRAYS):
            with ctx.collect():
                raise ctx.error(f"overrides.{key}", "must be a dotted key 'section.key' of a "
                                                    f"scenario (sections: {allowed_text(SCHEMA)})")
        else:
            good[key] = _anchored(key, value, p.parent.absolute())
    overrides = good
    sweep = _suite_section(ctx, doc, "sweep", base_dir) if "sweep" in doc else None
    run = _suite_section(ctx, doc, "run", base_dir)
    name = head["name"] or p.stem
    suite = Suite(name=name, source=p, entries=[], run=run, description=head["description"])
    seen = (*_seen, p.resolve())

    files: list[Path] = []
    for f in (Path(f) for f in head["scenarios"]):  # a suite listed by name inside itself: a
        if f.resolve() in seen:  # cycle, never run
            chain = " -> ".join(str(s) for s in (*seen[seen.index(f.resolve()):], f.resolve()))
            with ctx.collect():
                raise ctx.error("suite.scenarios", f"{f} includes a suite being read (a cycle: "
                                                   f"{chain})")
        else:
            files.append(f)
    for pattern in head["glob"]:
        matches = sorted(_glob.glob(str(base_dir / pattern), recursive=True))
        if not matches:
            with ctx.collect():
                raise ctx.error("suite.glob", f"pattern {pattern!r} matches no file in "
                                              f"{base_dir}")
        for m in matches:
            mp = Path(m)
            if mp.resolve() == p.resolve() or mp.suffix.lower() != ".toml" or not mp.is_file():
                continue
            files.append(mp)
    for f in files:
        if f.resolve() in seen:  # (a glob matching a suite being read: not a member)
            continue
        if is_suite_file(f):
            with ctx.collect():
                sub = load_suite(f, overrides={**overrides, **extra}, _seen=seen)
                suite.entries.extend(sub.entries)
                suite.skipped.extend(sub.skipped)
            continue
        try:
            suite.entries.append(load_scenario(f, overrides={**overrides, **extra},
                                               origin=f"suite {p}"))
        except ScenarioError as exc:
            suite.entries.append(InvalidScenario(f.stem, f, str(exc)))
    given = doc["suite"] if isinstance(doc["suite"], Mapping) else {}
    if "base" in given and head["base"] is None:
        pass  # (a base that is not a file: its error is collected)
    elif sweep is not None:
        with ctx.collect():
            _expand_sweep(ctx, suite, head, sweep, overrides, extra, p)
    elif head["base"] is not None:
        base = Path(head["base"])
        try:
            suite.entries.append(load_scenario(base, overrides={**overrides, **extra},
                                               origin=f"suite {p}"))
        except ScenarioError as exc:
            suite.entries.append(InvalidScenario(base.stem, base, str(exc)))
    if ctx.errors:  # the suite file's own problems, then one line per invalid scenario
        ctx.errors += [ScenarioError(first_line(e.message)) for e in suite.entries
                       if isinstance(e, InvalidScenario)]
        ctx.raise_errors()
    if not suite.entries and not suite.skipped:
        raise ctx.error("suite", "lists no scenario (give scenarios, glob or base + [sweep])")
    return suite


def _expand_sweep(
    ctx: _Ctx,
    suite: Suite,
    head: Mapping[str, Any],
    sweep: Mapping[str, Any],
    overrides: Mapping[str, Any],
    extra: Mapping[str, Any],
    path: Path,
) -> None:
    if head["base"] is None:
        raise ctx.error("suite.base", "is missing: a [sweep] expands a base scenario")
    params = sweep["parameters"]
    if not params:
        raise ctx.error("sweep.parameters", "is missing: \"section.key\" = [values]")
    keys = list(params)
    n_errors = len(ctx.errors)
    for key in keys:
        with ctx.collect():
            _check_swept_key(ctx, key, params[key], overrides, extra)
    if len(ctx.errors) > n_errors:  # (each swept key checked: the points are not expanded)
        return
    if sweep["mode"] == "zip":
        lengths = {len(params[k]) for k in keys}
        if len(lengths) != 1:
            raise ctx.error("sweep.parameters", "zip mode needs arrays of equal length")
        points = list(zip(*(params[k] for k in keys), strict=True))
    else:
        points = list(itertools.product(*(params[k] for k in keys)))
    base = Path(head["base"])
    base_doc = apply_overrides(_read_toml(base), overrides)
    base_name = base_doc.get("scenario", {}).get("name") or base.stem
    folder = path.parent.absolute()  # (a file path swept: relative to the suite file)
    for values in points:
        parts = [f"{k.split('.')[-1]}-{_value_label(v)}" for k, v in zip(keys, values, strict=True)]
        name = _fit_name("__".join([str(base_name), *parts]))
        point = {k: _anchored(k, v, folder) for k, v in zip(keys, values, strict=True)}
        doc = apply_overrides(apply_overrides(base_doc, point), extra)
        try:
            suite.entries.append(scenario_from_dict(doc, source=base, base_dir=base.parent,
                                                    name=name, origin=f"sweep {path}",
                                                    overridden=extra))
        except _Incapable as exc:
            if not sweep["skip_incapable"]:
                suite.entries.append(InvalidScenario(name, base, f"{exc} (sweep {name})"))
            else:
                suite.skipped.append((name, str(exc)))
        except ScenarioError as exc:
            suite.entries.append(InvalidScenario(name, base, f"{exc} (sweep point {name})"))


def _anchored(dotted: str, value: Any, folder: Path) -> Any:
    """``value`` of the scenario key ``dotted`` as written in a suite file in ``folder``: a
    relative file path (a key of type :data:`~musclealloc.studies.base.FilePath`, or a text key
    whose value ends with its ``file_suffix``: a marker-set ``.toml``) made absolute against
    ``folder`` (paths are relative to the file that names them: the suite, not the scenario it
    applies to); any other value (a preset's name) as it is."""
    section, _, key = str(dotted).partition(".")
    spec = SCHEMA.get(section, {}).get(key)
    if spec is None or not isinstance(value, str) or not value.strip():
        return value
    named = spec.file_suffix is not None and value.strip().lower().endswith(spec.file_suffix)
    if not (is_file_path(spec.type) or named):  # (a preset's name: as it is)
        return value
    path = Path(value).expanduser()
    return value if path.is_absolute() else str(folder / path)


def _check_swept_key(ctx: _Ctx, key: str, values: Any, overrides: Mapping[str, Any],
                     extra: Mapping[str, Any]) -> None:
    """One ``[sweep.parameters]`` key: a dotted scenario key, a non-empty array, not also set
    by the suite's own ``overrides`` (the sweep's values would replace it: dropped without a
    word) nor from outside the sweep (``extra``: every point would be the same run, each
    under its own name)."""
    if "." not in key or key.split(".")[0] not in (*_SECTION_ORDER, *TABLE_ARRAYS):
        raise ctx.error(f"sweep.parameters.{key}", "must be a dotted key 'section.key'")
    if not isinstance(values, list) or not values:
        raise ctx.error(f"sweep.parameters.{key}", "must be a non-empty array of values")
    own = [k for k in overrides if k == key or str(k).startswith(key + ".")]
    if own:  # (applied before the sweep's values, which replace it)
        raise ctx.error(f"sweep.parameters.{key}",
                        f"is also set by this suite's [overrides] ({own[0]} = "
                        f"{overrides[own[0]]!r}), which the sweep's values would replace: "
                        "drop one of the two")
    outside = [k for k in extra if k == key or key.startswith(str(k) + ".")]
    if outside:  # every point would be the same run, each under its own name
        value = (f"to {extra[key]!r}" if key in extra
                 else f"by {outside[0]} = {extra[outside[0]]!r}")
        raise ctx.error(f"sweep.parameters.{key}",
                        f"is also set {value} from outside the sweep "
                        "(--set, or the [overrides] of a suite that includes this one): "
                        "drop one of the two")


def expand_paths(
    paths: Sequence[Path | str],
    *,
    overrides: Mapping[str, Any] | None = None,
    on_suite: Callable[[Suite], None] | None = None,
) -> list[Scenario | InvalidScenario]:
    """Scenarios of files, suite files and folders (every ``.toml`` directly in a folder).

    ``overrides`` (``--set``) apply to every scenario, suites included. A path that does not
    exist, or a suite file at fault, raises :class:`ScenarioError` once every path is read (one
    line per problem of each); an invalid scenario becomes an :class:`InvalidScenario`.
    Duplicate names: the first one wins if identical, later different ones become invalid.
    ``on_suite`` is called with every suite loaded (e.g. to read its ``[run]`` table).

    Args:
        paths: scenario files, suite files and folders.
        overrides: dotted key -> value for every scenario (above).
        on_suite: the callback (above), or None.
    """
    out: list[Scenario | InvalidScenario] = []
    errors: list[str] = []  # (a path or suite file at fault: every one is reported)
    for raw in paths:
        try:
            out.extend(_expand_path(Path(raw), overrides, on_suite))
        except ScenarioError as exc:
            errors.append(str(exc))
    if errors:
        raise ScenarioError("\n".join(dict.fromkeys(errors)))
    return _dedupe(out)


def _expand_path(
    p: Path,
    overrides: Mapping[str, Any] | None,
    on_suite: Callable[[Suite], None] | None,
) -> list[Scenario | InvalidScenario]:
    """:func:`expand_paths` of one path."""
    out: list[Scenario | InvalidScenario] = []
    if p.is_dir():
        files = sorted(f for f in p.glob("*.toml") if f.is_file())
        if not files:
            raise ScenarioError(f"{p}: folder has no .toml scenario or suite file")
    elif p.is_file():
        files = [p]
    else:
        commands = ("run", "report", "solvers", "validate")
        near = difflib.get_close_matches(str(p), commands, n=1)
        if near and not Path(p).suffix and len(Path(p).parts) == 1:  # (`musclealloc rnu`)
            raise ScenarioError(f"{p}: no such scenario file or folder, nor a command; did "
                                f"you mean {near[0]!r}?")
        raise ScenarioError(f"{p}: no such scenario file or folder")
    errors: list[str] = []  # (a folder's suite files at fault: each one's lines)
    for f in files:
        if is_suite_file(f):
            try:
                suite = load_suite(f, overrides=overrides)
            except ScenarioError as exc:
                errors.append(str(exc))
                continue
            if on_suite is not None:
                on_suite(suite)
            out.extend(suite.entries)
        else:
            try:
                out.append(load_scenario(f, overrides=overrides))
            except ScenarioError as exc:
                out.append(InvalidScenario(f.stem, f, str(exc)))
    if errors:
        raise ScenarioError("\n".join(errors))
    return out


def _dedupe(entries: list[Scenario | InvalidScenario]) -> list[Scenario | InvalidScenario]:
    seen: dict[str, Scenario | InvalidScenario] = {}
    out: list[Scenario | InvalidScenario] = []
    for e in entries:
        prev = seen.get(e.name)
        if prev is None:
            seen[e.name] = e
            out.append(e)
            continue
        if (isinstance(prev, Scenario) and isinstance(e, Scenario)
                and prev.settings_hash == e.settings_hash):
            continue
        out.append(InvalidScenario(
            e.name, e.source,
            f"{e.source}: [scenario] name: duplicate scenario name {e.name!r} (also "
            f"{prev.source}); give one of them another name",
        ))
    return out


# ---------------------------------------------------------------------------------------------
# The key tables of docs/scenarios.md, generated from the schema (i.e. from the spec fields)
# ---------------------------------------------------------------------------------------------
def _value_text(value: Any) -> str:
    if value is None:
        return "—"
    if isinstance(value, bool):
        return f"`{str(value).lower()}`"
    if isinstance(value, str):
        return f'`"{value}"`'
    if isinstance(value, list | tuple):
        return "`[" + ", ".join(_value_text(v).strip("`") for v in value) + "]`"
    return f"`{value!r}`"


def key_table(section: str) -> str:
    """The markdown table of one section's keys: key, type (with its bounds), default (per kind
    where it differs), the kinds it applies to, meaning (with the allowed values)."""
    keys = TABLE_ARRAYS[section] if section in TABLE_ARRAYS else SCHEMA[section]
    rows = ["| key | type | default | kinds | meaning |", "|---|---|---|---|---|"]
    for name, k in keys.items():
        typ = type_text(k.type)
        if k.positive:
            typ += " (> 0)"
        elif k.minimum is not None:
            typ += f" (≥ {k.minimum:g})"
        default = _value_text(k.default)
        if k.kind_defaults:
            default = "; ".join([f"{k.kinds[0]}: {default}", *(
                f"{kind}: {_value_text(v)}" for kind, v in k.kind_defaults.items())])
        kinds = "all" if set(k.kinds) == set(KINDS) else ", ".join(k.kinds)
        meaning = k.doc.replace("|", "\\|")
        if k.allowed is not None and section != "scenario":
            meaning += " (" + ", ".join(f"`{a}`" for a in k.allowed) + ")"
        rows.append(f"| `{name}` | {typ} | {default} | {kinds} | {meaning} |")
    return "\n".join(rows) + "\n"


def doc_tables() -> dict[str, str]:
    """Section -> :func:`key_table`, every section of a scenario file and ``loads``."""
    return {**{sec: key_table(sec) for sec in SCHEMA}, **{a: key_table(a) for a in TABLE_ARRAYS}}
