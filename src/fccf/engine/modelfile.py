"""Read a model description file (TOML) into a :class:`~fccf.engine.model.Model`.

Format (units SI, angles in rad)::

    [model]
    name = "double pendulum"
    gravity = [0.0, -9.81]            # optional

    [[bodies]]
    name = "upper"
    mass = 1.0                        # kg
    inertia = 0.0833                  # kg m^2 about the centre of mass
    pose = [0.5, 0.0, 0.0]            # optional reference x, y (m), angle of u (rad)
    points = { top = [-0.5, 0.0], bottom = [0.5, 0.0] }   # local (xi, eta), m

    [[joints]]
    name = "shoulder"
    type = "revolute"                 # revolute | point_on_line
    body_i = "upper"
    point_i = "top"
    ground = [0.0, 0.0]               # or body_j = "...", point_j = "..."

    [[drivers]]
    name = "swing"
    type = "absolute_angle"           # absolute_angle | relative_angle | point | fixed_point
    body = "upper"                    # relative_angle: body_i, body_j
    angle = { sine = { amplitude = 0.5, frequency = 1.0 } }   # or a number, or
                                      # { polynomial = [...] }, { time = [...], values = [...] }

Every error raises :class:`~fccf.exceptions.ModelFileError` naming the file and the entry
(e.g. ``joints[1] 'knee'``) and what is wrong with it.
"""

from __future__ import annotations

import tomllib
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from fccf.engine.model import Model
from fccf.exceptions import ModelError, ModelFileError

__all__ = ["load_model", "model_from_dict"]

_BODY_KEYS = {"name", "mass", "inertia", "pose", "points"}
_JOINT_KEYS = {
    "revolute": ({"name", "type", "body_i", "point_i"}, {"body_j", "point_j", "ground"}),
    "point_on_line": ({"name", "type", "body", "point"}, {"origin", "direction"}),
}
_DRIVER_KEYS = {
    "absolute_angle": ({"name", "type", "body", "angle"}, {"offset"}),
    "relative_angle": ({"name", "type", "body_i", "body_j", "angle"}, {"offset"}),
    "point": ({"name", "type", "body", "point", "trajectory"}, set()),
    "fixed_point": ({"name", "type", "body", "point", "position"}, set()),
}


def _entry(section: str, k: int, item: Mapping[str, Any]) -> str:
    name = item.get("name") if isinstance(item, Mapping) else None
    return f"{section}[{k}]" + (f" {name!r}" if name else "")


def _check_keys(
    where: str, item: Mapping[str, Any], required: set[str], optional: set[str]
) -> None:
    missing = sorted(required - set(item))
    if missing:
        raise ModelError(f"{where}: missing key(s) {', '.join(missing)}")
    unknown = sorted(set(item) - required - optional)
    if unknown:
        allowed = ", ".join(sorted(required | optional))
        raise ModelError(f"{where}: unknown key(s) {', '.join(unknown)} (allowed: {allowed})")


def model_from_dict(data: Mapping[str, Any], *, source: str = "<dict>") -> Model:
    """Build a model from the parsed contents of a model file; ``source`` names it in errors.

    Args:
        data: the parsed TOML (sections ``model``, ``bodies``, ``joints``, ``drivers``).
        source: name of the data in error messages.

    Raises:
        ModelFileError: an unknown section or key, an invalid entry (named).
    """
    try:
        return _build(data)
    except ModelFileError:
        raise
    except ModelError as exc:
        raise ModelFileError(f"{source}: {exc}") from None


#: what a value of the wrong type raises inside an entry (named with the entry, never a
#: traceback)
_ENTRY_ERRORS = (TypeError, ValueError, AttributeError, IndexError, KeyError)


def _entries(data: Mapping[str, Any], section: str, required: bool = False) -> list[Any]:
    """The entries of an array-of-tables section (``[[bodies]]``, ...), checked to be tables."""
    items = data.get(section, [])
    if not isinstance(items, list):
        raise ModelError(f"[[{section}]] must be an array of tables ([[{section}]] entries), got "
                         f"{type(items).__name__} {items!r}")
    if required and not items:
        raise ModelError(f"no [[{section}]] defined")
    for k, item in enumerate(items):
        if not isinstance(item, Mapping):
            raise ModelError(f"{section}[{k}] must be a table (name = ..., ...), got {item!r}")
    return items


def _kind(where: str, value: Any, kinds: Mapping[str, Any]) -> str:
    if not isinstance(value, str) or value not in kinds:
        raise ModelError(f"{where}: type {value!r} is not one of {', '.join(kinds)}")
    return value


def _build(data: Mapping[str, Any]) -> Model:
    unknown = sorted(set(data) - {"model", "bodies", "joints", "drivers"})
    if unknown:
        raise ModelError(
            f"unknown section(s) {', '.join(unknown)} (allowed: model, bodies, joints, drivers)"
        )
    head = data.get("model", {})
    if not isinstance(head, Mapping):
        raise ModelError(f"[model] must be a table (name, gravity), got {head!r}")
    _check_keys("[model]", head, set(), {"name", "gravity"})
    model = Model(str(head.get("name", "model")), gravity=head.get("gravity", (0.0, -9.81)))
    for k, b in enumerate(_entries(data, "bodies", required=True)):
        where = _entry("bodies", k, b)
        _check_keys(where, b, {"name", "mass", "inertia"}, _BODY_KEYS)
        try:
            model.add_body(b["name"], mass=b["mass"], inertia=b["inertia"],
                           points=b.get("points", {}), pose=b.get("pose"))
        except ModelError as exc:
            raise ModelError(f"{where}: {exc}") from None
        except _ENTRY_ERRORS as exc:
            raise ModelError(f"{where}: invalid entry ({type(exc).__name__}: {exc})") from None
    for k, j in enumerate(_entries(data, "joints")):
        where = _entry("joints", k, j)
        jtype = _kind(where, j.get("type"), _JOINT_KEYS)
        _check_keys(where, j, *_JOINT_KEYS[jtype])
        try:
            if jtype == "revolute":
                model.add_revolute(
                    j["name"],
                    body_i=j["body_i"],
                    point_i=_pt(j["point_i"]),
                    body_j=j.get("body_j"),
                    point_j=_pt(j.get("point_j")),
                    ground=j.get("ground"),
                )
            else:
                model.add_point_on_line(
                    j["name"],
                    body=j["body"],
                    point=_pt(j["point"]),
                    origin=j.get("origin", (0.0, 0.0)),
                    direction=j.get("direction", (1.0, 0.0)),
                )
        except ModelError as exc:
            raise ModelError(f"{where}: {exc}") from None
        except _ENTRY_ERRORS as exc:
            raise ModelError(f"{where}: invalid entry ({type(exc).__name__}: {exc})") from None
    for k, d in enumerate(_entries(data, "drivers")):
        where = _entry("drivers", k, d)
        dtype = _kind(where, d.get("type"), _DRIVER_KEYS)
        _check_keys(where, d, *_DRIVER_KEYS[dtype])
        try:
            if dtype == "absolute_angle":
                model.add_absolute_angle_driver(
                    d["name"], body=d["body"], angle=d["angle"], offset=d.get("offset", 0.0)
                )
            elif dtype == "relative_angle":
                model.add_relative_angle_driver(
                    d["name"],
                    body_i=d["body_i"],
                    body_j=d["body_j"],
                    angle=d["angle"],
                    offset=d.get("offset", 0.0),
                )
            elif dtype == "point":
                model.add_point_driver(
                    d["name"], body=d["body"], point=_pt(d["point"]), trajectory=d["trajectory"]
                )
            else:
                model.add_fixed_point(
                    d["name"], body=d["body"], point=_pt(d["point"]), position=d["position"]
                )
        except ModelError as exc:
            raise ModelError(f"{where}: {exc}") from None
        except _ENTRY_ERRORS as exc:
            raise ModelError(f"{where}: invalid entry ({type(exc).__name__}: {exc})") from None
    return model


def _pt(p: Any) -> Any:
    """A point name as it is, a coordinate pair as a tuple (checked by the model)."""
    return tuple(p) if isinstance(p, list) else p


def load_model(path: str | Path) -> Model:
    """Read a TOML model description file; errors name the file and the entry.

    Args:
        path: the TOML model file (see the module docstring for its format).

    Raises:
        ModelFileError: unreadable file, invalid TOML, an invalid entry.
    """
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except OSError as exc:
        raise ModelFileError(f"{path}: cannot read model file ({exc.strerror})") from None
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ModelFileError(f"{path}: invalid TOML ({exc})") from None
    return model_from_dict(data, source=str(path))
