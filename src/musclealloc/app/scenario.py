"""Scenario and suite files: schema, validation, sweeps.

A *scenario* is one TOML file describing one analysis; a *suite* is a TOML file with a
``[suite]`` table that lists scenario files, globs a folder, or sweeps parameters of a base
scenario. Every key, type, default and allowed value is documented in ``docs/scenarios.md``;
:data:`SCHEMA` is the machine-readable version.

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

A sweep point is named ``<base name>__<leaf>-<value>[__...]``; with ``skip_incapable`` the points
whose solver cannot take their criterion are dropped (listed in :attr:`Suite.skipped`).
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
import math
import re
import tomllib
from collections.abc import Callable, Iterable, Iterator, Mapping, Sequence
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path
from typing import Any

from musclealloc.exceptions import ScenarioError

__all__ = [
    "KINDS",
    "SCHEMA",
    "LOAD_KEYS",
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

#: Kinds of scenario (one per study spec, :mod:`musclealloc.studies`).
KINDS: tuple[str, ...] = ("gait", "model", "mtu", "osim", "lab_gait")
#: File name of the default scenario (``scenarios/`` in the current directory, else packaged).
DEFAULT_SCENARIO = "winter_gait.toml"

_NAME_RE = re.compile(r"^[A-Za-z0-9][A-Za-z0-9_.+=-]*$")
_ALL = KINDS


# ---------------------------------------------------------------------------------------------
# Schema
# ---------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class Key:
    """One key of the schema.

    Attributes:
        type: ``str``, ``bool``, ``int``, ``float``, ``str_list``, ``path``, ``path_list``,
            ``numbers`` (number, array or range table), ``table`` (free-form, checked by the
            section's resolver), ``float_or_bool``, ``int_or_str``, ``point`` (name or [ξ, η]),
            ``vectors`` ([fx, fy] or an array of them), ``str_or_list``.
        default: value when absent (``None``: no default / decided by the kind).
        allowed: allowed values (strings compared case-sensitively), or None.
        kinds: scenario kinds the key applies to.
        doc: one-line description (``docs/scenarios.md`` says more).
        minimum: inclusive lower bound of numbers, or None; ``positive``: strictly > 0.
        kind_defaults: kind -> default, for the kinds whose default differs from ``default``.
    """

    type: str
    default: Any = None
    allowed: tuple[Any, ...] | None = None
    kinds: tuple[str, ...] = _ALL
    doc: str = ""
    minimum: float | None = None
    positive: bool = False
    kind_defaults: Mapping[str, Any] | None = None

    def default_for(self, kind: str) -> Any:
        """The default of this key in a scenario of ``kind``."""
        if self.kind_defaults and kind in self.kind_defaults:
            return self.kind_defaults[kind]
        return self.default


def _solver_names() -> tuple[str, ...]:
    from musclealloc.allocation.solvers import SOLVER_NAMES

    return SOLVER_NAMES


#: Sections of a scenario file, in the order of the file layout (and of the documentation).
SECTIONS: tuple[str, ...] = ("scenario", "subject", "model", "motion", "osim", "analysis",
                             "muscles", "allocation", "mtu", "checks", "output")
#: Kinds in the order their keys are listed (``Key.kinds``); a kind added later comes last.
_KIND_ORDER: tuple[str, ...] = KINDS

#: The keys of ``[scenario]``, the file's own (every other key is a field of a spec).
_HEADER: dict[str, Key] = {
    "name": Key("str", None, doc="output folder name (default: the file stem)"),
    "description": Key("str", "", doc="free text, copied to summary.json"),
    "kind": Key("str", None, doc="kind of study (default: inferred)"),
}


def _field_keys(cls: type, kind: str, sec: str | None, out: dict[tuple[str, str], list]
                ) -> None:
    """(section, key) -> [(kind, field metadata, default)] of the spec class ``cls``."""
    import dataclasses

    from musclealloc.studies.base import NO_FILE_DEFAULT

    for i, f in enumerate(dataclasses.fields(cls)):
        md = f.metadata
        if "section" in md:
            nested = (f.default_factory() if f.default_factory is not dataclasses.MISSING
                      else f.default)
            _field_keys(type(nested), kind, md["section"], out)
            continue
        if "toml" not in md or (md["kinds"] is not None and kind not in md["kinds"]):
            continue
        section, key = (sec, md["toml"]) if sec is not None else md["toml"].split(".", 1)
        default = f.default if md["file_default"] is NO_FILE_DEFAULT else md["file_default"]
        # a nested spec's keys in its field order; a study spec's in the order first seen
        order = i if sec is not None else len(out)
        out.setdefault((section, key), [(order, None, None)]).append((kind, md, default))


def _schema_from_specs() -> dict[str, dict[str, Key]]:
    """:data:`SCHEMA` from the fields of the study specs (:func:`musclealloc.studies.
    study_kinds`), of :class:`musclealloc.studies.base.OutputOptions` and of
    :class:`musclealloc.app.health.Checks`: a key's kinds are the specs that have it, its default
    the field's (per kind where they differ), its allowed values the union."""
    from musclealloc.app.health import Checks
    from musclealloc.studies.base import OutputOptions, study_kinds

    kinds = study_kinds()
    found: dict[tuple[str, str], list] = {}
    order = [*_KIND_ORDER, *(k for k in kinds if k not in _KIND_ORDER)]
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
        md = uses[0][1]
        allowed: list[Any] = []
        for _, m, _ in uses:
            if m["type"] != md["type"]:  # pragma: no cover - a spec error
                raise AssertionError(f"{sec}.{key}: types {m['type']} and {md['type']}")
            allowed += [a for a in (m["allowed"] or ()) if a not in allowed]
        defaults = {k: d for k, _, d in uses}
        first = uses[0][2]
        schema[sec][key] = Key(
            md["type"], first, tuple(allowed) if md["allowed"] is not None else None,
            tuple(k for k, _, _ in uses), md["doc"], md["minimum"], md["positive"],
            kind_defaults={k: d for k, d in defaults.items() if d != first} or None)
    return schema


#: Sections -> keys of a scenario file, derived from the spec fields (:func:`_schema_from_specs`).
SCHEMA: dict[str, dict[str, Key]] = _schema_from_specs()

#: Keys of one ``[[loads]]`` entry (model scenarios).
LOAD_KEYS: dict[str, Key] = {}


def _load_keys() -> dict[str, Key]:
    """:data:`LOAD_KEYS` from the fields of :class:`musclealloc.studies.model.Load`."""
    from musclealloc.studies.model import Load

    out = {}
    for f in dataclasses.fields(Load):
        md = f.metadata
        default = None if f.default is dataclasses.MISSING else f.default
        out[md["toml"]] = Key(md["type"], default, md["allowed"], ("model",), doc=md["doc"])
    return out


LOAD_KEYS.update(_load_keys())

#: Sections -> keys of a suite file.
SUITE_SCHEMA: dict[str, dict[str, Key]] = {
    "suite": {
        "name": Key("str", None, doc="suite name (default: the file stem)"),
        "description": Key("str", "", doc="free text"),
        "scenarios": Key("path_list", (), doc="scenario (or suite) files"),
        "glob": Key("str_or_list", (), doc="glob pattern(s) relative to the suite's folder"),
        "base": Key("path", None, doc="base scenario of the sweep"),
    },
    "overrides": {},  # free: "section.key" = value
    "sweep": {
        "mode": Key("str", "product", ("product", "zip"), doc="combine the parameters"),
        "skip_incapable": Key("bool", True, doc="drop points whose solver cannot take the "
                                                "criterion"),
        "parameters": Key("table", None, doc='"section.key" = [values]'),
    },
    "run": {
        "jobs": Key("int", None, doc="parallel processes (default 1)", minimum=1),
        "dask": Key("str", None, doc='Dask scheduler address, or "local"'),
    },
}



#: A lab's static + walking marker trials and force plates, both legs, every clean stride.
LAB_GAIT = "lab_gait"
#: every kind of study (a kind registered in musclealloc.studies beyond these comes last)
KINDS = tuple(SCHEMA["scenario"]["kind"].allowed)
_SECTION_ORDER = tuple(SCHEMA)


# ---------------------------------------------------------------------------------------------
# Results
# ---------------------------------------------------------------------------------------------
@dataclass
class Scenario:
    """A validated scenario.

    Attributes:
        name: output folder name.
        kind: ``gait``, ``model`` or ``mtu``.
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
        if section == "loads" and not rest:
            pass
        elif section not in SCHEMA:
            raise KeyError(_suggest(f"no section {section!r}", section, [*SCHEMA, "loads"]))
        elif key and key not in SCHEMA[section] and key not in _RESOLVED_KEYS.get(section, ()):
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
        """SHA-256 of the resolved settings and of the data files' contents (hex)."""
        h = hashlib.sha256()
        h.update(json.dumps(self.settings, sort_keys=True, default=str).encode())
        for key in sorted(self.files):
            h.update(key.encode())
            try:
                h.update(hashlib.sha256(self.files[key].read_bytes()).digest())
            except OSError:
                h.update(b"<unreadable>")
        return h.hexdigest()


#: Keys the resolution adds to the settings (not written in a file).
_RESOLVED_KEYS: dict[str, tuple[str, ...]] = {"allocation": ("runs",), "motion": ("n_frames",)}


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
# Messages and generic checks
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

    def __init__(self, label: str) -> None:
        self.label = label
        self.errors: list[ScenarioError] = []

    def error(self, key: str | None, problem: str, cls: type[ScenarioError] = ScenarioError):
        return cls(_message(self.label, key, problem))

    @contextlib.contextmanager
    def collect(self) -> Iterator[None]:
        """Record a :class:`ScenarioError` raised inside instead of propagating it."""
        try:
            yield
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


def _allowed_text(values: Iterable[Any]) -> str:
    return ", ".join(str(v) for v in values)


def _unknown(ctx: _Ctx, key: str, name: str, allowed: Sequence[str], what: str = "key"):
    hint = difflib.get_close_matches(name, list(allowed), n=1)
    more = f"; did you mean {hint[0]!r}?" if hint else ""
    return ctx.error(key, f"unknown {what} {name!r} (allowed: {_allowed_text(allowed)}){more}")


def _type_name(value: Any) -> str:
    return {bool: "a boolean", int: "an integer", float: "a number", str: "a string",
            list: "an array", dict: "a table"}.get(type(value), type(value).__name__)


def _is_number(value: Any) -> bool:
    return isinstance(value, int | float) and not isinstance(value, bool)


def _finite_number(ctx: _Ctx, key: str, value: Any, spec: Key | None = None) -> float:
    if not _is_number(value):
        raise ctx.error(key, f"must be a number, got {_type_name(value)} {value!r}")
    v = float(value)
    if not math.isfinite(v):
        raise ctx.error(key, f"must be finite, got {value!r}")
    if spec is not None:
        if spec.positive and not v > 0:
            raise ctx.error(key, f"must be > 0, got {value!r}")
        if spec.minimum is not None and v < spec.minimum:
            raise ctx.error(key, f"must be >= {spec.minimum:g}, got {value!r}")
    return v


def _numbers(ctx: _Ctx, key: str, value: Any, spec: Key | None = None) -> list[float]:
    """A number, an array of numbers or a range table -> list of floats."""
    if isinstance(value, Mapping):
        extra = sorted(set(value) - {"start", "stop", "num"})
        if extra or not {"start", "stop", "num"} <= set(value):
            raise ctx.error(key, "a range table needs exactly start, stop and num "
                                 f"(got keys {', '.join(sorted(value)) or 'none'})")
        a = _finite_number(ctx, f"{key}.start", value["start"])
        b = _finite_number(ctx, f"{key}.stop", value["stop"])
        n = value["num"]
        if not isinstance(n, int) or isinstance(n, bool) or n < 1:
            raise ctx.error(f"{key}.num", f"must be an integer >= 1, got {n!r}")
        out = [a] if n == 1 else [a + (b - a) * i / (n - 1) for i in range(n)]
    elif isinstance(value, list):
        if not value:
            raise ctx.error(key, "must not be empty")
        out = [_finite_number(ctx, f"{key}[{i}]", v) for i, v in enumerate(value)]
    else:
        out = [_finite_number(ctx, key, value)]
    if spec is not None:
        for v in out:
            if spec.positive and not v > 0:
                raise ctx.error(key, f"values must be > 0, got {v!r}")
            if spec.minimum is not None and v < spec.minimum:
                raise ctx.error(key, f"values must be >= {spec.minimum:g}, got {v!r}")
    return out


def _check_value(ctx: _Ctx, key: str, spec: Key, value: Any, base_dir: Path) -> Any:
    """Type-check and normalise one value (paths resolved, existence checked)."""
    t = spec.type
    if t == "str":
        if not isinstance(value, str):
            raise ctx.error(key, f"must be a string, got {_type_name(value)} {value!r}")
        out: Any = value
    elif t == "bool":
        if not isinstance(value, bool):
            raise ctx.error(key, f"must be true or false, got {_type_name(value)} {value!r}")
        out = value
    elif t == "int":
        if not isinstance(value, int) or isinstance(value, bool):
            raise ctx.error(key, f"must be an integer, got {_type_name(value)} {value!r}")
        if spec.minimum is not None and value < spec.minimum:
            raise ctx.error(key, f"must be >= {spec.minimum:g}, got {value!r}")
        out = value
    elif t == "float":
        out = _finite_number(ctx, key, value, spec)
    elif t == "float_or_bool":
        out = value if isinstance(value, bool) else _finite_number(ctx, key, value, spec)
    elif t == "float_str_or_bool":
        out = value if isinstance(value, bool | str) else _finite_number(ctx, key, value, spec)
    elif t == "int_or_str":
        if not (isinstance(value, str) or (isinstance(value, int) and not isinstance(value, bool))):
            raise ctx.error(key, f"must be an integer or a string, got {_type_name(value)}")
        out = value
    elif t in ("str_list", "str_or_list"):
        items = [value] if isinstance(value, str) else value
        if not isinstance(items, list) or not all(isinstance(v, str) for v in items):
            raise ctx.error(key, f"must be a string or an array of strings, got {value!r}")
        out = list(items)
    elif t == "path":
        out = _path(ctx, key, value, base_dir)
    elif t == "path_list":
        items = [value] if isinstance(value, str) else value
        if not isinstance(items, list):
            raise ctx.error(key, f"must be an array of file paths, got {_type_name(value)}")
        out = [_path(ctx, f"{key}[{i}]", v, base_dir) for i, v in enumerate(items)]
    elif t == "numbers":
        out = _numbers(ctx, key, value, spec)
    elif t == "table":
        if not isinstance(value, Mapping):
            raise ctx.error(key, f"must be a table, got {_type_name(value)} {value!r}")
        out = copy.deepcopy(dict(value))
    elif t == "point":
        if isinstance(value, str):
            out = value
        elif (isinstance(value, list) and len(value) == 2):
            out = [_finite_number(ctx, f"{key}[{i}]", v) for i, v in enumerate(value)]
        else:
            raise ctx.error(key, f"must be a point name or [xi, eta] (m), got {value!r}")
    elif t == "vectors":
        if (isinstance(value, list) and len(value) == 2 and all(_is_number(v) for v in value)):
            out = [_finite_number(ctx, key, v) for v in value]
        elif isinstance(value, list) and value and all(isinstance(v, list) for v in value):
            out = []
            for i, v in enumerate(value):
                if len(v) != 2:
                    raise ctx.error(f"{key}[{i}]", f"must be [fx, fy], got {v!r}")
                out.append([_finite_number(ctx, f"{key}[{i}]", c) for c in v])
        else:
            raise ctx.error(key, f"must be [fx, fy] or an array of [fx, fy], got {value!r}")
    else:  # pragma: no cover - schema error
        raise AssertionError(t)
    if spec.allowed is not None:
        vals = out if isinstance(out, list) else [out]
        for v in vals:
            if v not in spec.allowed:
                raise _unknown(ctx, key, v, [str(a) for a in spec.allowed], "value")
    return out


def _path(ctx: _Ctx, key: str, value: Any, base_dir: Path) -> str:
    if not isinstance(value, str) or not value.strip():
        raise ctx.error(key, f"must be a file path (string), got {value!r}")
    p = Path(value).expanduser()
    if not p.is_absolute():
        p = base_dir / p
    p = Path(_normpath(p))
    if not p.is_file():
        what = "is a folder, not a file" if p.is_dir() else "file not found"
        raise ctx.error(key, f"{what}: {p}")
    return str(p)


def _normpath(p: Path) -> str:
    import os

    return os.path.normpath(str(p))


# ---------------------------------------------------------------------------------------------
# Scenario validation
# ---------------------------------------------------------------------------------------------
def _infer_kind(doc: Mapping[str, Any]) -> str:
    if "osim" in doc:
        return "osim"
    if "mtu" in doc:
        return "mtu"
    if "model" in doc or "loads" in doc:
        return "model"
    motion = doc.get("motion")
    if isinstance(motion, Mapping) and "static_markers" in motion:
        return LAB_GAIT
    return "gait"


def _check_sections(ctx: _Ctx, doc: Mapping[str, Any]) -> None:
    allowed = [*_SECTION_ORDER, "loads"]
    for section, body in doc.items():
        with ctx.collect():
            _check_section(ctx, section, body, allowed)


def _check_section(ctx: _Ctx, section: str, body: Any, allowed: Sequence[str]) -> None:
    if section == "suite":
        raise ctx.error(None, "has a [suite] table: it is a suite file, not a scenario")
    if section not in allowed:
        raise _unknown(ctx, section, section, allowed, "section")
    if section == "loads":
        if not isinstance(body, list) or not all(isinstance(b, Mapping) for b in body):
            raise ctx.error("loads", "must be an array of tables ([[loads]])")
    elif not isinstance(body, Mapping):
        raise ctx.error(section, f"must be a table ([{section}]), got {_type_name(body)}")


def _resolve_section(
    ctx: _Ctx, section: str, body: Mapping[str, Any], kind: str, base_dir: Path
) -> tuple[dict[str, Any], set[str]]:
    """Checked values of one section with defaults; also the keys that were given."""
    schema = SCHEMA[section]
    for key in body:
        with ctx.collect():
            if key not in schema:
                raise _unknown(ctx, f"{section}.{key}", key, list(schema))
            if kind not in schema[key].kinds:
                raise ctx.error(
                    f"{section}.{key}",
                    f"does not apply to {kind!r} scenarios (it applies to: "
                    f"{_allowed_text(schema[key].kinds)})",
                )
    out: dict[str, Any] = {}
    for key, spec in schema.items():
        if kind not in spec.kinds:
            continue
        if key in body:
            out[key] = None
            with ctx.collect():
                out[key] = _check_value(ctx, f"{section}.{key}", spec, body[key], base_dir)
        else:
            d = spec.default_for(kind)
            out[key] = list(d) if isinstance(d, tuple) else d
    return out, set(body)


def scenario_from_dict(
    doc: Mapping[str, Any],
    *,
    source: Path | str | None = None,
    base_dir: Path | str | None = None,
    name: str | None = None,
    origin: str = "file",
) -> Scenario:
    """Validate a parsed scenario document.

    Args:
        doc: the parsed TOML.
        source: the file it came from (named in errors; its folder is the default ``base_dir``).
        base_dir: folder relative paths are resolved against.
        name: name overriding ``scenario.name`` and the file stem.
        origin: provenance text stored on the scenario.

    Raises:
        ScenarioError: one line naming the file and the key per problem; every problem of the
            file's keys is reported at once (one line each), then those of their combinations.
    """
    src = None if source is None else Path(source)
    label = str(src) if src is not None else f"<scenario {name or 'dict'}>"
    ctx = _Ctx(label)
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
            _check_value(ctx, "scenario.kind", SCHEMA["scenario"]["kind"], given_kind, base)
    kind = kind or _infer_kind(doc)
    for section in doc:
        with ctx.collect():
            if section == "loads" and kind != "model":
                raise ctx.error("loads", f"does not apply to {kind!r} scenarios (model only)")
            if section in ("model", "mtu", "osim") and section != kind:
                raise ctx.error(section, f"does not apply to {kind!r} scenarios ({section} "
                                         "only)")
    settings: dict[str, Any] = {}
    given: dict[str, set[str]] = {}
    for section in _SECTION_ORDER:
        if section in ("model", "mtu", "osim") and section != kind:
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
    with ctx.collect():
        _check_float_format(ctx, settings["output"]["float_format"])
    # every key checked on its own: report them all before checking their combinations
    ctx.raise_errors()
    files: dict[str, Path] = {}
    for section, body in settings.items():
        for key, spec in SCHEMA[section].items():
            if spec.type == "path" and body.get(key):
                files[f"{section}.{key}"] = Path(body[key])
    with ctx.collect():
        resolve = {"gait": _resolve_gait, "model": _resolve_model, "mtu": _resolve_mtu,
                   LAB_GAIT: _resolve_lab_gait, "osim": _resolve_osim}.get(kind)
        if resolve is not None:  # a kind without cross-key rules needs none
            resolve(ctx, settings, given, doc, base)
    if kind == LAB_GAIT and Path(settings["motion"].get("marker_set") or "").is_absolute():
        files["motion.marker_set"] = Path(settings["motion"]["marker_set"])
    if settings.get("allocation"):
        with ctx.collect():
            _resolve_allocation(ctx, settings, given)
    ctx.raise_errors()
    settings = {k: v for k, v in settings.items() if v or k in ("scenario", "output")}
    with ctx.collect():
        spec = _spec(ctx, kind, settings)
    ctx.raise_errors()
    return Scenario(name=sc["name"], kind=kind, source=src, settings=settings, files=files,
                    origin=origin, spec=spec)


def _spec(ctx: _Ctx, kind: str, settings: Mapping[str, Any]) -> Any:
    """The study spec of resolved settings, with a registered muscle set loaded into it."""
    import dataclasses

    from musclealloc.studies.base import StudyError, spec_from_settings

    spec = spec_from_settings(kind, settings)
    if hasattr(spec, "muscles"):
        try:
            spec = dataclasses.replace(spec, muscles=spec.muscles.resolved())
        except StudyError as exc:
            raise ctx.error(exc.key, exc.problem) from None
    return spec


def _check_float_format(ctx: _Ctx, fmt: str) -> None:
    try:
        text = fmt % 1.5
    except (TypeError, ValueError):
        text = ""
    if not text or "1" not in text:
        raise ctx.error("output.float_format", f"{fmt!r} is not a printf number format "
                                               "(e.g. '%.10g')")


def _muscle_source(ctx: _Ctx, mus: dict[str, Any], given: set[str], kind: str) -> None:
    sources = [k for k in ("set", "file", "parameters") if k in given]
    if len(sources) > 1:
        raise ctx.error(f"muscles.{sources[1]}", f"give only one of set, file or parameters "
                                                 f"(got {', '.join(sources)})")
    if mus.get("set") is not None:
        from musclealloc.muscles.sets import available_muscle_sets

        sets = available_muscle_sets()
        if mus["set"] not in sets:
            raise _unknown(ctx, "muscles.set", mus["set"], sets, "muscle set")
    if mus.get("file") is not None and Path(mus["file"]).suffix.lower() not in (".toml", ".csv"):
        raise ctx.error("muscles.file", f"must be a .toml or .csv muscle-set file: {mus['file']}")


def _resolve_gait(
    ctx: _Ctx, s: dict[str, Any], given: dict[str, set[str]], doc: Mapping[str, Any], base: Path
) -> None:
    mo = s["motion"]
    user = [k for k in ("markers", "grf") if mo.get(k) is not None]
    if user:
        if len(user) == 1:
            missing = "grf" if user == ["markers"] else "markers"
            raise ctx.error(f"motion.{missing}", "is missing: a user trial needs markers (.trc) "
                                                 "and grf (.mot)")
        if "trial" in given["motion"]:
            raise ctx.error("motion.trial", "give either a shipped trial or markers + grf")
        mo["trial"] = None
    else:
        for key in ("plate", "side", "marker_names", "units", "forward", "up"):
            if key in given["motion"]:
                raise ctx.error(f"motion.{key}", "applies to a user trial (markers + grf) only")
    if mo["side"] == "both":
        raise ctx.error("motion.side", "'both' needs kind = \"lab_gait\" (a gait scenario "
                                       "analyses one leg: right, left)")
    if mo.get("marker_names") is not None:
        for role, label in mo["marker_names"].items():
            if not isinstance(label, str):
                raise ctx.error(f"motion.marker_names.{role}", f"must be a string, got {label!r}")
    mus = s["muscles"]
    _muscle_source(ctx, mus, given["muscles"], "gait")
    from musclealloc.studies.gait import DEFAULT_BALANCED, DEFAULT_MUSCLE_SET

    if mus["set"] is None and mus["file"] is None:
        mus["set"] = DEFAULT_MUSCLE_SET
    side = "r" if mo["side"] == "right" else "l"
    if mus["side"] is None:
        mus["side"] = side
    elif mus["side"] != side:
        raise ctx.error("muscles.side", f"{mus['side']!r} does not match the trial's side "
                                        f"{mo['side']!r}")
    al = s["allocation"]
    if al["balanced"] is None:
        al["balanced"] = list(DEFAULT_BALANCED)
    for j in al["balanced"]:
        if j not in ("hip", "knee", "ankle"):
            raise _unknown(ctx, "allocation.balanced", j, ["hip", "knee", "ankle"], "joint")
    rng = s["checks"]["grf_bw_range"]
    if len(rng) != 2 or not rng[0] < rng[1]:
        raise ctx.error("checks.grf_bw_range", f"must be [low, high] with low < high, got {rng}")
    an = s["analysis"]
    if an["cutoff_hz"] is True:
        raise ctx.error("analysis.cutoff_hz", "must be a frequency (Hz) or false")
    if an["cutoff_hz"] is False:
        an["cutoff_hz"] = None


def _resolve_lab_gait(
    ctx: _Ctx, s: dict[str, Any], given: dict[str, set[str]], doc: Mapping[str, Any], base: Path
) -> None:
    """Kind ``lab_gait``: required files, the marker set, lab defaults, filter choices."""
    mo, an, sub = s["motion"], s["analysis"], s["subject"]
    for key in ("static_markers", "markers", "grf"):
        if mo.get(key) is None:
            raise ctx.error(f"motion.{key}", "is missing: a lab_gait scenario needs "
                                             "static_markers, markers and grf")
    if sub.get("mass_kg") is None:
        raise ctx.error("subject.mass_kg", "is missing: a lab_gait scenario needs the body "
                                           "mass (kg)")
    name = mo["marker_set"]
    from fccf.motion.markersets import PRESETS

    if name not in PRESETS:
        p = Path(name).expanduser()
        if p.suffix.lower() != ".toml":
            raise _unknown(ctx, "motion.marker_set", name, list(PRESETS),
                           "marker-set preset (or give a .toml file)")
        mo["marker_set"] = _path(ctx, "motion.marker_set", name, base)
    if an.get("segment_parameters") is not None:
        if Path(an["segment_parameters"]).suffix.lower() != ".osim":
            raise ctx.error("analysis.segment_parameters",
                            f"must be an OpenSim .osim model: {an['segment_parameters']}")
        if "anthropometry" in given["analysis"] or "age_group" in given["subject"]:
            key = ("analysis.anthropometry" if "anthropometry" in given["analysis"]
                   else "subject.age_group")
            raise ctx.error(key, "does not apply with analysis.segment_parameters (the segments "
                                 "are the model's)")
    if an["cutoff_hz"] is True:
        raise ctx.error("analysis.cutoff_hz", "must be a frequency (Hz) or false")
    if an["cutoff_hz"] is False:
        an["cutoff_hz"] = None
    for key, word in (("grf_cutoff_hz", "markers"), ("antialias_hz", "auto")):
        v = an[key]
        if v is True or (isinstance(v, str) and v != word):
            raise ctx.error(f"analysis.{key}", f'must be a frequency (Hz), "{word}" or false, '
                                               f"got {v!r}")
        if v is False:
            an[key] = None
    if an["grf_cutoff_hz"] == "markers" and an["cutoff_hz"] is None:
        raise ctx.error("analysis.grf_cutoff_hz", '"markers" needs analysis.cutoff_hz (the '
                                                  "markers are not filtered)")
    for key in ("max_length_change_m", "max_centre_gap_m"):
        if an[key] is True:
            raise ctx.error(f"analysis.{key}", "must be a length (m) or false")
        if an[key] is False:
            an[key] = None
    rng = s["checks"]["grf_bw_range"]
    if len(rng) != 2 or not rng[0] < rng[1]:
        raise ctx.error("checks.grf_bw_range", f"must be [low, high] with low < high, got {rng}")


def _series_value(ctx: _Ctx, key: str, value: Any) -> Any:
    """A driver value: number, array, range table, or a function table (model-file syntax)."""
    if isinstance(value, Mapping) and set(value) <= {"start", "stop", "num"}:
        return _numbers(ctx, key, value)
    if isinstance(value, Mapping):
        fkeys = ({"constant"}, {"polynomial"}, {"sine"}, {"time", "values"},
                 {"time", "values", "degree"})
        if set(value) not in fkeys:
            raise ctx.error(key, "a function table needs one of: constant, polynomial, sine, "
                                 f"time + values (got keys {', '.join(sorted(value))})")
        from fccf.engine.functions import as_time_function
        from fccf.exceptions import FccfError

        try:
            as_time_function(dict(value), where=key)
        except (FccfError, TypeError, ValueError) as exc:
            raise ctx.error(key, f"invalid function: {exc}") from None
        return {"function": copy.deepcopy(dict(value))}
    return _numbers(ctx, key, value)


def _resolve_model(
    ctx: _Ctx, s: dict[str, Any], given: dict[str, set[str]], doc: Mapping[str, Any], base: Path
) -> None:
    md = s["model"]
    if (md["file"] is None) == (md["segments"] is None):
        raise ctx.error("model.file", "give exactly one of file (fccf model file) or segments "
                                      "(human sub-model built from [subject])")
    if md["file"] is not None:
        for key in given["subject"]:
            raise ctx.error(f"subject.{key}", "applies only with model.segments (a human model "
                                              "built from the subject)")
    else:
        from fccf.bodies.human import SEGMENT_NAMES

        for seg in md["segments"]:
            if seg not in SEGMENT_NAMES:
                raise _unknown(ctx, "model.segments", seg, list(SEGMENT_NAMES), "segment")
        if s["subject"]["mass_kg"] is None:
            raise ctx.error("subject.mass_kg", "is required to build a model from the subject")
    mo = s["motion"]
    drivers = mo["drivers"] or {}
    resolved: dict[str, Any] = {}
    lengths = set()
    for dname, value in drivers.items():
        v = _series_value(ctx, f"motion.drivers.{dname}", value)
        resolved[dname] = v
        if isinstance(v, list) and len(v) > 1:
            lengths.add(len(v))
    times = mo["time_s"]
    if times is not None:
        if any(b <= a for a, b in itertools.pairwise(times)):
            raise ctx.error("motion.time_s", "must be strictly increasing")
        lengths.add(len(times))
    loads_raw = doc.get("loads", [])
    loads = [_resolve_load(ctx, k, item) for k, item in enumerate(loads_raw)]
    for ld in loads:
        v = ld.get("force_N") if ld["type"] == "point_force" else ld.get("moment_Nm")
        if ld["type"] == "point_force" and v and isinstance(v[0], list) and len(v) > 1:
            lengths.add(len(v))
        if ld["type"] == "moment" and isinstance(v, list) and len(v) > 1:
            lengths.add(len(v))
    if len(lengths) > 1:
        raise ctx.error("motion.drivers", f"per-frame arrays have different lengths "
                                          f"({', '.join(str(n) for n in sorted(lengths))}); "
                                          "give one value or one per frame")
    n = lengths.pop() if lengths else (len(times) if times else 1)
    if times is None:
        times = [float(k) for k in range(n)]
    if mo["static"] is None:
        mo["static"] = mo["time_s"] is None
    if not mo["static"]:
        if mo["time_s"] is None:
            raise ctx.error("motion.time_s", "is required when static = false (sampled motion)")
        if n < 2:
            raise ctx.error("motion.time_s", "a sampled motion needs >= 2 frames")
    mo["drivers"] = resolved
    mo["time_s"] = times
    mo["n_frames"] = n
    s["loads"] = loads
    mus = s["muscles"]
    _muscle_source(ctx, mus, given["muscles"], "model")
    if s["analysis"]["allocation"] or s["analysis"]["moment_arms"]:
        if mus["set"] is None and mus["file"] is None:
            raise ctx.error("muscles.file", "is missing: give a muscle-set file or a set name")
    for key in ("bodies", "origins"):
        for seg, val in (mus[key] or {}).items():
            if not isinstance(val, str):
                raise ctx.error(f"muscles.{key}.{seg}", f"must be a string, got {val!r}")
    if s["analysis"]["allocation"] and not s["allocation"]["balanced"]:
        raise ctx.error("allocation.balanced", "is required: the drivers the muscles balance")


def _resolve_load(ctx: _Ctx, k: int, item: Mapping[str, Any]) -> dict[str, Any]:
    pre = f"loads[{k}]"
    for key in item:
        if key not in LOAD_KEYS:
            raise _unknown(ctx, f"{pre}.{key}", key, list(LOAD_KEYS))
    out: dict[str, Any] = {}
    for key, spec in LOAD_KEYS.items():
        if key in item:
            out[key] = _check_value(ctx, f"{pre}.{key}", spec, item[key], Path.cwd())
    for key in ("type", "body"):
        if key not in out:
            raise ctx.error(f"{pre}.{key}", "is missing")
    need = ("point", "force_N") if out["type"] == "point_force" else ("moment_Nm",)
    other = ("moment_Nm",) if out["type"] == "point_force" else ("point", "force_N")
    for key in need:
        if key not in out:
            raise ctx.error(f"{pre}.{key}", f"is missing (type {out['type']!r})")
    for key in other:
        if key in out:
            raise ctx.error(f"{pre}.{key}", f"does not apply to type {out['type']!r}")
    out.setdefault("name", f"load{k}")
    return out


def _resolve_mtu(
    ctx: _Ctx, s: dict[str, Any], given: dict[str, set[str]], doc: Mapping[str, Any], base: Path
) -> None:
    m = s["mtu"]
    if m["sweep"] is None:
        raise ctx.error("mtu.sweep", "is missing (allowed: force_length, force_velocity, "
                                     "passive)")
    from musclealloc.studies.mtu import SWEEP_DEFAULTS

    defaults = SWEEP_DEFAULTS[m["sweep"]]
    for key in ("activations", "lm_norm", "vm_norm"):
        if m[key] is None:
            m[key] = _numbers(ctx, f"mtu.{key}", defaults[key])
    for a in m["activations"]:
        if not 0.0 <= a <= 1.0:
            raise ctx.error("mtu.activations", f"must lie in [0, 1], got {a!r}")
    swept = "vm_norm" if m["sweep"] == "force_velocity" else "lm_norm"
    fixed = "lm_norm" if swept == "vm_norm" else "vm_norm"
    if len(m[fixed]) != 1:
        raise ctx.error(f"mtu.{fixed}", f"must be one number for a {m['sweep']} sweep "
                                        f"(the swept variable is {swept})")
    if any(v <= 0 for v in m["lm_norm"]):
        raise ctx.error("mtu.lm_norm", "values must be > 0")
    mus = s["muscles"]
    _muscle_source(ctx, mus, given["muscles"], "mtu")
    if mus["parameters"] is not None:
        params = mus["parameters"]
        items = params if isinstance(params, list) else [params]
        mus["parameters"] = [_resolve_params(ctx, i, p) for i, p in enumerate(items)]
    elif mus["set"] is None and mus["file"] is None:
        raise ctx.error("muscles.set", "is missing: give set, file or parameters")
    if mus["set"] is not None and mus["side"] is None:
        mus["side"] = "r"


def _resolve_osim(
    ctx: _Ctx, s: dict[str, Any], given: dict[str, set[str]], doc: Mapping[str, Any], base: Path
) -> None:
    o = s["osim"]
    for key in ("model", "ik"):
        if o[key] is None:
            raise ctx.error(f"osim.{key}", "is missing")
    tr = o["time_range_s"]
    if tr is not None and (len(tr) != 2 or tr[0] > tr[1]):
        raise ctx.error("osim.time_range_s", f"must be [start, end] with start <= end, got {tr}")
    if o["lowpass_hz"] is True:
        raise ctx.error("osim.lowpass_hz", "must be a cut-off in Hz or false")
    if s["allocation"]["reserves"] not in (False, None):
        raise ctx.error("allocation.reserves", "does not apply to 'osim' scenarios: the "
                                               "reserve actuators come from [osim] actuators")


def _resolve_params(ctx: _Ctx, i: int, p: Any) -> dict[str, Any]:
    from musclealloc.exceptions import MuscleError
    from musclealloc.studies.mtu import PARAMETER_FIELDS, muscle_parameters

    fields = list(PARAMETER_FIELDS)
    key = f"muscles.parameters[{i}]"
    if not isinstance(p, Mapping):
        raise ctx.error(key, "must be a table of muscle parameters")
    for k in p:
        if k not in PARAMETER_FIELDS:
            raise _unknown(ctx, f"{key}.{k}", k, fields)
    for k in fields[:5]:
        if k not in p:
            raise ctx.error(f"{key}.{k}", "is missing")
    out = {"name": p["name"]}
    if not isinstance(p["name"], str):
        raise ctx.error(f"{key}.name", "must be a string")
    for k in fields[1:]:
        if k in p:
            out[k] = _finite_number(ctx, f"{key}.{k}", p[k])
    try:
        muscle_parameters(out)
    except MuscleError as exc:
        raise ctx.error(key, str(exc)) from None
    return out


def _resolve_allocation(ctx: _Ctx, s: dict[str, Any], given: dict[str, set[str]]) -> None:
    from musclealloc.allocation.solvers import get_solver

    al = s["allocation"]
    if not al["criteria"]:
        raise ctx.error("allocation.criteria", "must name at least one criterion")
    if len(set(al["criteria"])) != len(al["criteria"]):
        raise ctx.error("allocation.criteria", f"has duplicates: {al['criteria']}")
    if al["reserves"] is True:
        from musclealloc.allocation.core import DEFAULT_RESERVE_WEIGHT

        al["reserves"] = DEFAULT_RESERVE_WEIGHT
    elif al["reserves"] is False:
        al["reserves"] = None
    if "solver" in given["allocation"] and "solvers" in given["allocation"]:
        raise ctx.error("allocation.solvers", "give either solver (all criteria) or solvers "
                                              "(per criterion)")

    from musclealloc.studies.allocation import AllocationSpec, IncapableSolver, plan_runs
    from musclealloc.studies.base import StudyError

    spec = AllocationSpec(criteria=tuple(al["criteria"]), solver=al["solver"],
                          solvers=al["solvers"], p=al["p"], normalization=al["normalization"],
                          method=al["method"])
    try:
        runs = [{"criterion": c, "solver": n} for c, n in plan_runs(spec)]
    except IncapableSolver as exc:
        raise ctx.error(exc.key, exc.problem, _Incapable) from None
    except StudyError as exc:
        raise ctx.error(exc.key, exc.problem) from None
    per = {c: [get_solver(n).name for n in (v if isinstance(v, list) else [v])]
           for c, v in (al["solvers"] or {}).items()}
    if al["solver"] is not None:
        al["solver"] = get_solver(al["solver"]).name
    al["solvers"] = {k: v for k, v in per.items()} or None
    settings = al["solver_settings"] or {}
    for sname, opts in settings.items():
        key = f"allocation.solver_settings.{sname}"
        if sname.upper() not in _solver_names():
            raise _unknown(ctx, key, sname, list(_solver_names()), "solver")
        if not isinstance(opts, Mapping):
            raise ctx.error(key, f"must be a table of settings, got {opts!r}")
    al["solver_settings"] = {k.upper(): dict(v) for k, v in settings.items()} or None
    al["runs"] = runs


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
    return scenario_from_dict(doc, source=p, base_dir=p.parent, name=name, origin=origin)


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
    body = doc.get(section, {})
    if not isinstance(body, Mapping):
        raise ctx.error(section, f"must be a table, got {_type_name(body)}")
    schema = SUITE_SCHEMA[section]
    out: dict[str, Any] = {}
    for key in body:
        if key not in schema:
            raise _unknown(ctx, f"{section}.{key}", key, list(schema))
    for key, spec in schema.items():
        if key in body:
            out[key] = _check_value(ctx, f"{section}.{key}", spec, body[key], base)
        else:
            out[key] = list(spec.default) if isinstance(spec.default, tuple) else spec.default
    return out


def _value_label(value: Any) -> str:
    if isinstance(value, list):
        return "+".join(_value_label(v) for v in value)
    if isinstance(value, bool):
        return str(value).lower()
    if isinstance(value, float):
        return f"{value:g}"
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
    :class:`ScenarioError`.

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
            raise _unknown(ctx, section, section, list(SUITE_SCHEMA), "section")
    base_dir = p.parent
    head = _suite_section(ctx, doc, "suite", base_dir)
    overrides = doc.get("overrides", {})
    if not isinstance(overrides, Mapping):
        raise ctx.error("overrides", "must be a table of \"section.key\" = value")
    for key in overrides:
        section = str(key).split(".")[0]
        if "." not in str(key) or section not in (*_SECTION_ORDER, "loads"):
            raise ctx.error(f"overrides.{key}", "must be a dotted key 'section.key' of a "
                                                f"scenario (sections: {_allowed_text(SCHEMA)})")
    sweep = _suite_section(ctx, doc, "sweep", base_dir) if "sweep" in doc else None
    run = _suite_section(ctx, doc, "run", base_dir)
    name = head["name"] or p.stem
    suite = Suite(name=name, source=p, entries=[], run=run, description=head["description"])
    seen = (*_seen, p.resolve())

    files: list[Path] = [Path(f) for f in head["scenarios"]]
    for pattern in head["glob"]:
        matches = sorted(_glob.glob(str(base_dir / pattern), recursive=True))
        if not matches:
            raise ctx.error("suite.glob", f"pattern {pattern!r} matches no file in {base_dir}")
        for m in matches:
            mp = Path(m)
            if mp.resolve() == p.resolve() or mp.suffix.lower() != ".toml" or not mp.is_file():
                continue
            files.append(mp)
    for f in files:
        if f.resolve() in seen:
            continue
        if is_suite_file(f):
            sub = load_suite(f, overrides={**overrides, **extra}, _seen=seen)
            suite.entries.extend(sub.entries)
            suite.skipped.extend(sub.skipped)
            continue
        try:
            suite.entries.append(load_scenario(f, overrides={**overrides, **extra},
                                               origin=f"suite {p}"))
        except ScenarioError as exc:
            suite.entries.append(InvalidScenario(f.stem, f, str(exc)))
    if sweep is not None:
        _expand_sweep(ctx, suite, head, sweep, overrides, extra, p)
    elif head["base"] is not None:
        base = Path(head["base"])
        try:
            suite.entries.append(load_scenario(base, overrides={**overrides, **extra},
                                               origin=f"suite {p}"))
        except ScenarioError as exc:
            suite.entries.append(InvalidScenario(base.stem, base, str(exc)))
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
    for key in keys:
        vals = params[key]
        if "." not in key or key.split(".")[0] not in (*_SECTION_ORDER, "loads"):
            raise ctx.error(f"sweep.parameters.{key}", "must be a dotted key 'section.key'")
        if not isinstance(vals, list) or not vals:
            raise ctx.error(f"sweep.parameters.{key}", "must be a non-empty array of values")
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
    for values in points:
        parts = [f"{k.split('.')[-1]}-{_value_label(v)}" for k, v in zip(keys, values, strict=True)]
        name = "__".join([str(base_name), *parts])
        doc = apply_overrides(apply_overrides(base_doc, dict(zip(keys, values, strict=True))),
                              extra)
        try:
            suite.entries.append(scenario_from_dict(doc, source=base, base_dir=base.parent,
                                                    name=name, origin=f"sweep {path}"))
        except _Incapable as exc:
            if not sweep["skip_incapable"]:
                suite.entries.append(InvalidScenario(name, base, f"{exc} (sweep {name})"))
            else:
                suite.skipped.append((name, str(exc)))
        except ScenarioError as exc:
            suite.entries.append(InvalidScenario(name, base, f"{exc} (sweep point {name})"))


def expand_paths(
    paths: Sequence[Path | str],
    *,
    overrides: Mapping[str, Any] | None = None,
    on_suite: Callable[[Suite], None] | None = None,
) -> list[Scenario | InvalidScenario]:
    """Scenarios of files, suite files and folders (every ``.toml`` directly in a folder).

    ``overrides`` (``--set``) apply to every scenario, suites included. A path that does not
    exist raises :class:`ScenarioError`; an invalid scenario becomes an :class:`InvalidScenario`.
    Duplicate names: the first one wins if identical, later different ones become invalid.
    ``on_suite`` is called with every suite loaded (e.g. to read its ``[run]`` table).

    Args:
        paths: scenario files, suite files and folders.
        overrides: dotted key -> value for every scenario (above).
        on_suite: the callback (above), or None.
    """
    out: list[Scenario | InvalidScenario] = []
    for raw in paths:
        p = Path(raw)
        if p.is_dir():
            files = sorted(f for f in p.glob("*.toml") if f.is_file())
            if not files:
                raise ScenarioError(f"{p}: folder has no .toml scenario or suite file")
        elif p.is_file():
            files = [p]
        else:
            raise ScenarioError(f"{p}: no such scenario file or folder")
        for f in files:
            if is_suite_file(f):
                suite = load_suite(f, overrides=overrides)
                if on_suite is not None:
                    on_suite(suite)
                out.extend(suite.entries)
            else:
                try:
                    out.append(load_scenario(f, overrides=overrides))
                except ScenarioError as exc:
                    out.append(InvalidScenario(f.stem, f, str(exc)))
    return _dedupe(out)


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
_TYPE_TEXT = {"str": "string", "bool": "boolean", "int": "integer", "float": "number",
              "float_or_bool": "number or `false`", "float_str_or_bool":
              "number, string or `false`", "int_or_str": "integer or string",
              "str_list": "array of strings", "str_or_list": "string or array of strings",
              "path": "path", "path_list": "array of paths", "numbers": "series",
              "table": "table", "point": "string or `[ξ, η]`",
              "vectors": "`[fx, fy]` or array of them"}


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
    keys = LOAD_KEYS if section == "loads" else SCHEMA[section]
    rows = ["| key | type | default | kinds | meaning |", "|---|---|---|---|---|"]
    for name, k in keys.items():
        typ = _TYPE_TEXT[k.type]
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
    return {**{sec: key_table(sec) for sec in SECTIONS}, "loads": key_table("loads")}
