"""Strict config models and YAML loading whose errors name the file, the field and the rule.

At the bottom of the house so that every section (model, can, sim, control) can define its model and load
its files without importing the assembly in ``rigctl.config``. Every file rigctl reads as configuration (rig
config, manoeuvres, scenarios, calibration, the paper's tables) goes through :func:`read_yaml`, which never
lets anything but :class:`ConfigError` out, and never takes long, whatever the file holds:

- the file must be a regular file of at most ``MAX_FILE_BYTES`` (a FIFO or ``/dev/zero`` would block or
  never end), text (no NUL byte) and valid UTF-8 (the error gives the byte offset);
- YAML is composed by a :class:`_LimitedLoader`: nesting deeper than ``MAX_DEPTH`` and more than
  ``MAX_ALIASES`` aliases are rejected while composing (before Python's recursion or memory can fail), then
  the node graph is checked in one walk: its size with every alias expanded (``MAX_EXPANDED_NODES``: a
  424-byte "billion laughs" file stands for 10⁹ nodes), recursive aliases, duplicate keys in a mapping
  (YAML says they are an error; PyYAML silently keeps the last) and NaN/infinity in any number, wherever it
  is, named by its path (``faults.2.amplitude``). No config value has a use for NaN or infinity; ``null``
  is how a file says "none". Each typed scalar is constructed in that walk too, so one its tag cannot be
  (``!!float ''``, ``!!int +``, ``!!bool maybe``: PyYAML raises IndexError/KeyError there, not a YAMLError)
  is named by its path like the rest.

Models derive from :class:`StrictModel`: unknown keys are errors, values are frozen and ``allow_inf_nan`` is
off, so a NaN that reaches a model by another route (a string ``"nan"``, a dict built in code) fails there.
"""

from __future__ import annotations

import math
import os
import reprlib
import stat
from pathlib import Path
from typing import Any, TypeVar

import yaml
from pydantic import BaseModel, ConfigDict, ValidationError
from yaml.composer import Composer
from yaml.constructor import SafeConstructor
from yaml.nodes import MappingNode, Node, ScalarNode, SequenceNode
from yaml.resolver import Resolver

from rigctl.base.errors import ConfigError

try:  # libyaml's event parser (10x the pure-Python one); the composer stays Python so it can be limited
    from yaml._yaml import CParser as _Parser
except ImportError:  # pragma: no cover - PyYAML built without libyaml
    from yaml.parser import Parser as _Parser  # type: ignore[assignment]

M = TypeVar("M", bound=BaseModel)

MAX_FILE_BYTES = 256 * 1024
"""The largest config file read (the shipped ones are under 6 kB)."""
MAX_DEPTH = 32
"""Deepest nesting of mappings and sequences, counted through aliases (the shipped files nest 4 deep)."""
MAX_ALIASES = 64
"""Most ``*alias`` references in one file."""
MAX_EXPANDED_NODES = 20_000
"""Most nodes the file stands for with every alias expanded (rig.yaml has ~200)."""

_repr = reprlib.Repr()
_repr.maxstring = 60
_repr.maxother = 60
_repr.maxlist = _repr.maxdict = _repr.maxtuple = _repr.maxset = 4
_repr.maxlevel = 2


class StrictModel(BaseModel):
    """Unknown keys are errors (a typo must not be silently ignored); values are immutable once loaded;
    NaN and infinity are not numbers any field accepts."""

    model_config = ConfigDict(extra="forbid", frozen=True, allow_inf_nan=False)


class _LimitError(yaml.YAMLError):
    """A limit of :class:`_LimitedLoader` was hit at ``mark`` (caught in :func:`read_yaml`)."""

    def __init__(self, field: str, message: str, mark: Any = None) -> None:
        super().__init__(message)
        self.field = field or "<root>"
        self.message = message
        self.mark = mark


class _LimitedLoader(Composer, _Parser, SafeConstructor, Resolver):
    """PyYAML's safe loader with a composer that counts nesting depth and aliases as it goes.

    Composition is the only recursive step of loading (the parser keeps an explicit stack); limiting it here
    keeps a 10,000-deep ``[[[[…`` from reaching Python's recursion limit.
    """

    def __init__(self, text: str) -> None:
        _Parser.__init__(self, text)
        Composer.__init__(self)
        SafeConstructor.__init__(self)
        Resolver.__init__(self)
        self._depth = 0
        self._aliases = 0

    def _mark(self) -> Any:
        event = self.peek_event()
        return None if event is None else event.start_mark

    # -> a Node (or None); Any because types-PyYAML's stub changed its return type (Node | None until
    # 2026-12, Node since) and the override must type-check against either stub
    def compose_node(self, parent: Node | None, index: Any) -> Any:
        if self.check_event(yaml.AliasEvent):
            self._aliases += 1
            if self._aliases > MAX_ALIASES:
                raise _LimitError("", f"more than {MAX_ALIASES} aliases (a YAML alias bomb?)", self._mark())
        self._depth += 1
        try:
            if self._depth > MAX_DEPTH:
                raise _LimitError("", f"nested deeper than {MAX_DEPTH} levels", self._mark())
            return Composer.compose_node(self, parent, index)
        finally:
            self._depth -= 1


def _key_text(node: Node) -> str:
    return str(node.value) if isinstance(node, ScalarNode) else f"<{type(node).__name__}>"


_SCALAR_TAGS = {
    f"tag:yaml.org,2002:{name}": name for name in ("float", "int", "bool", "timestamp", "binary", "null")
}
"""The typed scalars whose PyYAML constructors can fail on their text (an explicit ``!!int +``)."""


def _scalar_problem(loader: _LimitedLoader, node: ScalarNode) -> str | None:
    """What is wrong with a typed scalar as PyYAML would construct it, or None: a value its explicit tag
    cannot be (PyYAML's constructors raise plain Python errors there, not a YAMLError: ``!!float ''`` and
    ``!!int +`` IndexError, ``!!bool x`` KeyError, ``!!timestamp x`` AttributeError), or a float that is not
    finite (``.nan``, ``!!float inf``, ``1.0e999``)."""
    name = _SCALAR_TAGS.get(node.tag)
    if name is None:
        return None
    try:
        value = loader.construct_object(node)
    except Exception as exc:  # whatever the constructor raises is a statement about the text
        # a ValueError says why (``day is out of range for month``); an IndexError's text says nothing
        why = f" ({exc})" if isinstance(exc, ValueError | OverflowError) and str(exc) else ""
        return f"{_repr.repr(node.value)} is not a valid !!{name}{why}"
    if name == "float" and not math.isfinite(value):
        return (
            f"must be a finite number (got {node.value}; NaN and infinity are not accepted anywhere, "
            "use null for 'none')"
        )
    return None


def _check_graph(loader: _LimitedLoader, root: Node) -> None:
    """One walk over the composed node graph: expanded size and depth, cycles, duplicate keys, NaN/inf.

    Shared (aliased) nodes are visited once and remembered with their expanded size and height, so the walk
    is linear in the file, not in the expansion; the recursion is bounded by ``MAX_DEPTH``.
    """
    done: dict[int, tuple[int, int]] = {}  # id(node) -> (expanded size, height)
    active: set[int] = set()
    total = 0

    def visit(node: Node, path: str, depth: int) -> tuple[int, int]:
        nonlocal total
        key = id(node)
        if key in active:
            raise _LimitError(path, "recursive alias (a node that contains itself)", node.start_mark)
        memo = done.get(key)
        if memo is None:
            if depth > MAX_DEPTH:
                raise _LimitError(
                    path, f"nested deeper than {MAX_DEPTH} levels (through aliases)", node.start_mark
                )
            active.add(key)
            size, height = 1, 0
            children: list[tuple[Node, str]] = []
            if isinstance(node, MappingNode):
                seen: dict[str, Any] = {}
                for k, v in node.value:
                    name = _key_text(k)
                    if name == "<<" and k.tag == "tag:yaml.org,2002:merge":
                        children.append((v, path))
                        continue
                    if isinstance(k, ScalarNode):
                        if name in seen:
                            where = f"{path}.{name}" if path else name
                            raise _LimitError(
                                where, f"duplicate key (first at line {seen[name].line + 1})", k.start_mark
                            )
                        seen[name] = k.start_mark
                    children.append((k, path))
                    children.append((v, f"{path}.{name}" if path else name))
            elif isinstance(node, SequenceNode):
                children = [(v, f"{path}.{i}" if path else str(i)) for i, v in enumerate(node.value)]
            elif isinstance(node, ScalarNode) and (problem := _scalar_problem(loader, node)) is not None:
                raise _LimitError(path, problem, node.start_mark)
            for child, child_path in children:
                s, h = visit(child, child_path, depth + 1)
                size += s
                height = max(height, h + 1)
            active.discard(key)
            memo = (size, height)
            done[key] = memo
        elif depth + memo[1] > MAX_DEPTH:
            raise _LimitError(
                path, f"nested deeper than {MAX_DEPTH} levels (through aliases)", node.start_mark
            )
        total += memo[0]
        if total > MAX_EXPANDED_NODES:
            raise _LimitError(
                path,
                f"the file expands to more than {MAX_EXPANDED_NODES} values (aliases of aliases: a YAML alias "
                "bomb?)",
                node.start_mark,
            )
        return memo

    visit(root, "", 1)


def _at(mark: Any) -> str:
    if mark is None or getattr(mark, "line", None) is None:
        return ""
    return f" (line {mark.line + 1}, column {mark.column + 1})"


def _yaml_message(exc: yaml.YAMLError) -> str:
    """A PyYAML error as ``field: rule (line, column)``, without PyYAML's '<unicode string>' noise."""
    if isinstance(exc, _LimitError):
        return f"{exc.field}: {exc.message}{_at(exc.mark)}"
    if isinstance(exc, yaml.MarkedYAMLError):
        parts = [p for p in (exc.context, exc.problem) if p]
        return f"<syntax>: not valid YAML: {'; '.join(parts)}{_at(exc.problem_mark or exc.context_mark)}"
    if isinstance(exc, yaml.reader.ReaderError):
        char = exc.character if isinstance(exc.character, int) else ord(exc.character)
        return f"<text>: not valid YAML: unacceptable character #x{char:04x} (character {exc.position})"
    return f"<syntax>: not valid YAML: {exc}"


def parse_yaml_text(text: str, source: str) -> Any:
    """Parse one YAML document under the limits above; every failure is a ConfigError naming ``source``."""
    loader = _LimitedLoader(text)
    try:
        node = loader.get_single_node()
        if node is None:
            return None
        _check_graph(loader, node)
        return loader.construct_document(node)
    except yaml.YAMLError as exc:
        raise ConfigError(f"{source}: {_yaml_message(exc)}") from None
    except Exception as exc:
        # belt and braces: PyYAML's constructors raise plain Python errors, not a YAMLError, on malformed
        # scalars (a timestamp with a day 0, a huge base-60 number; the typed scalars are tried one by one
        # in _check_graph first, to name the field); whatever they raise is a statement about the text, and
        # the limits above keep recursion and memory far from failing
        raise ConfigError(
            f"{source}: <value>: not valid YAML: {type(exc).__name__}: {_repr.repr(str(exc))}"
        ) from None
    finally:
        loader.dispose()


def read_text_file(path: str | Path, max_bytes: int = MAX_FILE_BYTES) -> str:
    """The file's text: a regular file, at most ``max_bytes``, no NUL byte, valid UTF-8 — else ConfigError.

    A path through a dangling symlink reads as "file not found" (``os.stat`` follows links: the target is
    what is read, and it is not there).
    """
    p = Path(path)
    try:
        st = os.stat(p)
    except FileNotFoundError:
        raise ConfigError(f"{p}: file not found") from None
    except (OSError, ValueError) as exc:
        raise ConfigError(f"{p}: cannot read: {exc}") from None
    if not stat.S_ISREG(st.st_mode):
        raise ConfigError(f"{p}: not a regular file (a directory, device or pipe is not a config file)")
    if st.st_size > max_bytes:
        raise ConfigError(f"{p}: file too large ({st.st_size} bytes; a config file is at most {max_bytes})")
    try:
        with open(p, "rb") as fh:
            data = fh.read(max_bytes + 1)
    except OSError as exc:
        raise ConfigError(f"{p}: cannot read: {exc.strerror or exc}") from None
    if len(data) > max_bytes:
        raise ConfigError(f"{p}: file too large (more than {max_bytes} bytes)")
    nul = data.find(b"\x00")
    if nul >= 0:
        raise ConfigError(f"{p}: byte {nul}: binary file (NUL byte), not a YAML text file")
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise ConfigError(
            f"{p}: byte {exc.start}: not valid UTF-8 ({exc.reason}: {data[exc.start : exc.start + 4]!r}); "
            "save the file as UTF-8"
        ) from None


def format_validation_error(err: ValidationError, source: str) -> str:
    """One line per problem: ``source: a.b.c: rule (got value)``."""
    lines = []
    for e in err.errors():
        loc = ".".join(str(p) for p in e["loc"]) or "<root>"
        msg = e["msg"]
        if e["type"] == "extra_forbidden":
            msg = "unknown field (check the spelling; see the documented schema)"
        elif e["type"] == "finite_number":
            msg = "must be a finite number (NaN and infinity are not accepted)"
        elif e["type"] == "value_error":
            msg = msg.removeprefix("Value error, ")  # pydantic's label for our own validators' rules
        got = e.get("input")
        got_txt = (
            ""
            if e["type"] in ("missing", "extra_forbidden") or isinstance(got, dict)
            else f" (got {_repr.repr(got)})"
        )
        lines.append(f"{source}: {loc}: {msg}{got_txt}")
    return "\n".join(lines)


def validate_data(model: type[M], data: Any, source: str = "<data>") -> M:
    """Validate already-parsed data against ``model``, raising ConfigError with named fields."""
    if data is None:
        data = {}
    if not isinstance(data, dict):
        raise ConfigError(f"{source}: <root>: expected a mapping of fields, got {type(data).__name__}")
    bad_key = next((k for k in data if not isinstance(k, str)), None)
    if bad_key is not None:
        raise ConfigError(f"{source}: {_repr.repr(bad_key)}: a field name must be text")
    try:
        return model.model_validate(data)
    except ValidationError as err:
        raise ConfigError(format_validation_error(err, source)) from None
    except (RecursionError, OverflowError, ValueError, TypeError) as exc:  # pragma: no cover - defensive
        raise ConfigError(
            f"{source}: <root>: invalid value: {type(exc).__name__}: {_repr.repr(str(exc))}"
        ) from None


def read_yaml(path: str | Path) -> Any:
    """Read and parse a YAML config file under every limit of this module (only ConfigError escapes)."""
    return parse_yaml_text(read_text_file(path), str(path))


def load_yaml(model: type[M], path: str | Path) -> M:
    """Read a YAML file and validate it; every error names the file, the field and the rule."""
    return validate_data(model, read_yaml(path), str(path))
