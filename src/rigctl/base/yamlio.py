"""Strict config models and YAML loading whose errors name the file, the field and the rule.

At the bottom of the house so that every section (model, can, sim, control) can define its model and load
its files without importing the assembly in ``rigctl.config``.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any, TypeVar

import yaml
from pydantic import BaseModel, ConfigDict, ValidationError

from rigctl.base.errors import ConfigError

M = TypeVar("M", bound=BaseModel)


class StrictModel(BaseModel):
    """Unknown keys are errors (a typo must not be silently ignored); values are immutable once loaded."""

    model_config = ConfigDict(extra="forbid", frozen=True)


def format_validation_error(err: ValidationError, source: str) -> str:
    """One line per problem: ``source: a.b.c: rule (got value)``."""
    lines = []
    for e in err.errors():
        loc = ".".join(str(p) for p in e["loc"]) or "<root>"
        msg = e["msg"]
        if e["type"] == "extra_forbidden":
            msg = "unknown field (check the spelling; see the documented schema)"
        got = e.get("input")
        got_txt = (
            "" if e["type"] in ("missing", "extra_forbidden") or isinstance(got, dict) else f" (got {got!r})"
        )
        lines.append(f"{source}: {loc}: {msg}{got_txt}")
    return "\n".join(lines)


def validate_data(model: type[M], data: Any, source: str = "<data>") -> M:
    """Validate already-parsed data against ``model``, raising ConfigError with named fields."""
    if data is None:
        data = {}
    if not isinstance(data, dict):
        raise ConfigError(f"{source}: <root>: expected a mapping of fields, got {type(data).__name__}")
    try:
        return model.model_validate(data)
    except ValidationError as err:
        raise ConfigError(format_validation_error(err, source)) from None


def read_yaml(path: str | Path) -> Any:
    p = Path(path)
    try:
        text = p.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise ConfigError(f"{p}: file not found") from None
    except IsADirectoryError:
        raise ConfigError(f"{p}: is a folder, not a YAML file") from None
    except OSError as exc:
        raise ConfigError(f"{p}: cannot read: {exc}") from None
    except UnicodeDecodeError:
        raise ConfigError(f"{p}: not a text file (YAML must be UTF-8 text)") from None
    try:
        return yaml.safe_load(text)
    except yaml.YAMLError as exc:
        raise ConfigError(f"{p}: not valid YAML: {exc}") from None


def load_yaml(model: type[M], path: str | Path) -> M:
    """Read a YAML file and validate it; every error names the file, the field and the rule."""
    return validate_data(model, read_yaml(path), str(path))
