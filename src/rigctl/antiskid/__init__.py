"""Anti-skid (wheel slide protection) controllers behind one interface (their bench: ``rigctl.campaign``).

``get_controller(spec)`` returns a fresh controller (call ``reset(ctx)`` before the first ``update``). Built in:

* ``none`` — no anti-skid, the demand passes;
* ``wsp`` — service-style wheel slide protection (EN 15595 / UIC 541-05: thresholds, dump/hold/apply);
* ``wsp-wheelref`` — the same with the reference speed estimated from the wheel alone;
* ``adhesion`` — adhesion-force observer and creep-force peak tracking (see ``adhesion.py``);
* ``adhesion-wheelref`` — the same without the roller signal (reference speed from the wheel, as a train);
* ``default`` — the best of them on the bench (``docs/antiskid.md``);
* ``external`` — a WSP ECU on the bus (``external.py``; the runner attaches its port, ``rigctl.control.ecu``).

Controllers from outside rigctl (``docs/testing.md``), so that a team tests its own logic without editing
rigctl: a spec is also

* the name of an entry point in the group ``rigctl.antiskid`` (a package registers its controllers by being
  installed), or
* an import path ``package.module:Class`` (or a factory function), or
* a YAML file (``*.yaml``/``*.yml``) holding ``controller:`` (any of the above), optional ``params:`` and
  ``name:`` — how the bench's ``--controllers`` takes parameters.

Parameters (``antiskid.params`` in a manoeuvre) are validated by the controller's own schema: the factory's
``Params`` attribute (a pydantic model or a dataclass), which the factory is then called with; or, for a
controller whose instance carries a ``params`` dataclass (the built-ins), the given fields replace the
defaults. A controller with neither takes no parameters. Errors are ``ConfigError`` naming the source and
field; an unknown name lists every available controller with where it came from.
"""

from __future__ import annotations

import dataclasses
import importlib
import importlib.metadata
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from rigctl.antiskid.adhesion import AdhesionParams, AdhesionSeeker
from rigctl.antiskid.base import AntiskidController, ControllerContext, ControllerOutput
from rigctl.antiskid.external import ExternalEcu
from rigctl.antiskid.passthrough import PassThrough
from rigctl.antiskid.wsp import WheelSlideProtection, WspParams
from rigctl.base.errors import ConfigError

DEFAULT_CONTROLLER = "adhesion"
EXTERNAL = "external"
"""The controller that is a WSP ECU on the bus (``external.py``), not a Python class."""
ENTRY_POINT_GROUP = "rigctl.antiskid"
"""Entry-point group through which installed packages register controllers (``name = "pkg.mod:Class"``)."""

_FACTORIES: dict[str, Callable[[], AntiskidController]] = {
    "none": PassThrough,
    "wsp": WheelSlideProtection,
    "wsp-wheelref": lambda: WheelSlideProtection(WspParams(reference="wheel"), name="wsp-wheelref"),
    "adhesion": AdhesionSeeker,
    "adhesion-wheelref": lambda: AdhesionSeeker(AdhesionParams(reference="wheel"), name="adhesion-wheelref"),
}


@dataclass(frozen=True)
class ControllerSource:
    """One available controller name and where it comes from (what an unknown name's error lists)."""

    name: str
    origin: str
    """``rigctl built-in``, or ``entry point of DIST VERSION (VALUE)``."""


def controller_names() -> list[str]:
    """Every built-in name ``get_controller`` accepts, ``default`` included (entry points: ``available``)."""
    return [*_FACTORIES, "default"]


def _entry_points() -> list[importlib.metadata.EntryPoint]:
    return sorted(importlib.metadata.entry_points(group=ENTRY_POINT_GROUP), key=lambda ep: ep.name)


def _ep_origin(ep: importlib.metadata.EntryPoint) -> str:
    dist = getattr(ep, "dist", None)
    who = f"{dist.name} {dist.version}" if dist is not None else "an installed package"
    return f"entry point of {who} ({ep.value})"


def available_controllers() -> list[ControllerSource]:
    """Built-ins first, then every installed entry point of the group (a name taken by a built-in is shadowed,
    and listed so)."""
    out = [ControllerSource(n, "rigctl built-in") for n in controller_names()]
    out.append(ControllerSource(EXTERNAL, "rigctl: a WSP ECU on the bus (WSP_INPUTS / WSP_COMMAND)"))
    for ep in _entry_points():
        shadow = " — shadowed by the built-in name" if ep.name in controller_names() else ""
        out.append(ControllerSource(ep.name, _ep_origin(ep) + shadow))
    return out


def _unknown(spec: str, source: str) -> ConfigError:
    lines = [f"{source}unknown anti-skid controller {spec!r}; available:"]
    lines += [f"  {c.name:20s} {c.origin}" for c in available_controllers()]
    lines.append("  or an import path package.module:Class, or a controller YAML file (controller:, params:)")
    return ConfigError("\n".join(lines))


def _import_path(spec: str, source: str) -> Any:
    mod_name, _, attr = spec.partition(":")
    if not mod_name or not attr:
        raise ConfigError(f"{source}{spec!r}: an import path is package.module:Class")
    try:
        module = importlib.import_module(mod_name)
    except ImportError as exc:
        raise ConfigError(f"{source}{spec!r}: cannot import {mod_name!r}: {exc}") from None
    obj: Any = module
    for part in attr.split("."):
        try:
            obj = getattr(obj, part)
        except AttributeError:
            raise ConfigError(f"{source}{spec!r}: {mod_name!r} has no {attr!r}") from None
    return obj


def _validate_params(schema: Any, params: Mapping[str, Any], base: Any, where: str) -> Any:
    """``params`` as an instance of ``schema`` (pydantic model or dataclass; ``base`` gives the defaults)."""
    from pydantic import BaseModel, TypeAdapter, ValidationError

    from rigctl.base.yamlio import format_validation_error

    if not isinstance(params, Mapping):
        raise ConfigError(f"{where}: expected a mapping of parameters, got {type(params).__name__}")
    if isinstance(schema, type) and issubclass(schema, BaseModel):
        data = {**(base.model_dump() if base is not None else {}), **params}
        try:
            return schema.model_validate(data)
        except ValidationError as err:
            raise ConfigError(format_validation_error(err, where)) from None
    if dataclasses.is_dataclass(schema):
        known = {f.name for f in dataclasses.fields(schema)}
        extra = sorted(set(params) - known)
        if extra:
            raise ConfigError(
                "\n".join(
                    f"{where}.{k}: unknown parameter (one of: {', '.join(sorted(known))})" for k in extra
                )
            )
        data = {
            **({f.name: getattr(base, f.name) for f in dataclasses.fields(base)} if base else {}),
            **params,
        }
        try:
            return TypeAdapter(schema).validate_python(data)
        except ValidationError as err:
            raise ConfigError(format_validation_error(err, where)) from None
    raise ConfigError(f"{where}: the controller's Params is neither a pydantic model nor a dataclass")


def _build(factory: Any, params: Mapping[str, Any] | None, label: str, source: str) -> AntiskidController:
    """Call ``factory`` with its validated parameters (see the module docstring for the two schemas)."""
    at = _loc(source, "controller")
    ploc = _loc(source, "params")
    if not callable(factory):
        raise ConfigError(f"{at}: {label!r} is not a class or a factory ({factory!r})")
    schema = getattr(factory, "Params", None)
    try:
        if schema is not None:
            ctrl = factory(_validate_params(schema, params or {}, None, ploc))
        else:
            ctrl = factory()
            if params:
                own = getattr(ctrl, "params", None)
                if own is None or not (dataclasses.is_dataclass(own) or hasattr(own, "model_dump")):
                    raise ConfigError(f"{ploc}: controller {label!r} takes no parameters (no Params schema)")
                ctrl.params = _validate_params(type(own), params, own, ploc)
    except ConfigError:
        raise
    except Exception as exc:  # user code: a failing constructor is bad input, not a crash
        raise ConfigError(f"{at}: {label!r} could not be created: {exc!r}") from None
    for attr in ("reset", "update"):
        if not callable(getattr(ctrl, attr, None)):
            raise ConfigError(f"{at}: {label!r} has no {attr}() (see rigctl.antiskid.base)")
    if not isinstance(getattr(ctrl, "name", None), str):
        try:
            ctrl.name = label
        except AttributeError:
            raise ConfigError(f"{at}: {label!r} has no settable name") from None
    return ctrl


def _loc(source: str, field: str) -> str:
    """``M.yaml: antiskid`` + ``controller`` → ``M.yaml: antiskid.controller``; ``C.yaml:`` + f → ``C.yaml: f``."""
    if not source:
        return field
    return f"{source} {field}".rstrip() if source.endswith(":") else f"{source}.{field}"


def _from_file(path: Path, params: Mapping[str, Any] | None) -> AntiskidController:
    from rigctl.base.yamlio import read_yaml

    data = read_yaml(path)
    if not isinstance(data, dict) or not isinstance(data.get("controller"), str):
        raise ConfigError(
            f"{path}: controller: a controller file needs `controller:` (a name or import path)"
        )
    extra = sorted(set(data) - {"controller", "params", "name"})
    if extra:
        raise ConfigError(f"{path}: {extra[0]}: unknown field (controller, params, name)")
    merged = {**(data.get("params") or {}), **(params or {})}
    ctrl = get_controller(data["controller"], merged, source=f"{path}:")
    name = data.get("name") or path.stem
    ctrl.name = str(name)
    return ctrl


def get_controller(
    spec: str, params: Mapping[str, Any] | None = None, *, source: str = ""
) -> AntiskidController:
    """A new controller from a spec (built-in name, entry point, ``package.module:Class``, or controller YAML
    file) with optional parameters; bad specs and parameters raise ConfigError prefixed with ``source``
    (e.g. ``"M.yaml: antiskid"``)."""
    src = _loc(source, "controller") + ": "
    if spec.endswith((".yaml", ".yml")):
        return _from_file(Path(spec), params)
    if spec == EXTERNAL:
        if params:
            raise ConfigError(f"{_loc(source, 'params')}: the external ECU takes no parameters from rigctl")
        return ExternalEcu()
    key = DEFAULT_CONTROLLER if spec == "default" else spec
    if key in _FACTORIES:
        ctrl = _build(_FACTORIES[key], params, spec, source)
        if spec == "default":
            ctrl.name = "default"
        return ctrl
    if ":" in spec:
        return _build(_import_path(spec, src), params, spec, source)
    for ep in _entry_points():
        if ep.name == spec:
            try:
                factory = ep.load()
            except Exception as exc:
                raise ConfigError(f"{src}{spec!r} ({_ep_origin(ep)}) failed to load: {exc!r}") from None
            return _build(factory, params, spec, source)
    raise _unknown(spec, src)


def check_controller(spec: str, params: Mapping[str, Any] | None = None, *, source: str = "") -> None:
    """Validate a spec and its parameters before a run starts (raises ConfigError like ``get_controller``)."""
    get_controller(spec, params, source=source)


__all__ = [
    "DEFAULT_CONTROLLER",
    "ENTRY_POINT_GROUP",
    "EXTERNAL",
    "AntiskidController",
    "ControllerContext",
    "ControllerOutput",
    "ControllerSource",
    "available_controllers",
    "check_controller",
    "controller_names",
    "get_controller",
]
