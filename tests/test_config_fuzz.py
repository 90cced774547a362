"""Fuzz every config loader with mutations of the shipped files: only ConfigError (or a valid model) comes out.

Issue 11 measured 1,017 tracebacks and 2 hangs over 9,046 fuzzed files, a 424-byte alias bomb taking 47 s
and 3.8 GB, and crashes on non-UTF-8 and deep nesting. Here hypothesis mutates the shipped manoeuvre,
scenario, rig, calibration and paper-table files (wrong types, NaN/inf, huge numbers, deleted / renamed /
unknown keys, nested junk, invalid UTF-8, NUL bytes, duplicate keys, aliases and alias bombs, truncation) and
feeds them to the real loaders. 5,100 examples in all (the per-loader counts below), derandomised so the run
is the same every time; hypothesis's per-example ``deadline`` is the hang detector (a 47 s load fails it, the
~1 ms loads here are far below it), not a wall-clock assert over the run.
"""

from __future__ import annotations

import copy
import functools
import itertools
import math
import random
from collections.abc import Callable
from datetime import timedelta
from pathlib import Path
from typing import Any

import pytest
import yaml
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from pydantic import BaseModel

from rigctl.base.errors import ConfigError
from rigctl.base.paths import configs_dir, sim_dir
from rigctl.can.calibration import load_calibration
from rigctl.config import load_rig_config
from rigctl.control.manoeuvre import load_manoeuvre
from rigctl.model.reference import load_reference
from rigctl.sim.scenario import load_scenario

try:
    _Dumper: Any = yaml.CSafeDumper
    _Loader: Any = yaml.CSafeLoader
except AttributeError:  # pragma: no cover - PyYAML without libyaml
    _Dumper, _Loader = yaml.SafeDumper, yaml.SafeLoader

LOADERS: dict[str, tuple[Callable[[Path], Any], list[Path], int]] = {
    "manoeuvre": (load_manoeuvre, sorted((configs_dir() / "manoeuvres").glob("*.yaml")), 2000),
    "scenario": (load_scenario, sorted((sim_dir() / "scenarios").glob("*.yaml")), 2000),
    "rig": (load_rig_config, [configs_dir() / "rig.yaml"], 600),
    "calibration": (load_calibration, [configs_dir() / "calibration.yaml"], 300),
    "paper_tables": (load_reference, [sim_dir() / "reference" / "paper_tables.yaml"], 200),
}
"""loader, the shipped files it reads, examples: 5,100 in all (fewer of the big files: each costs more)."""

BOMB = b'a: &a ["lol","lol","lol","lol","lol","lol","lol","lol","lol"]\n' + b"".join(
    f"{n}: &{n} [{','.join([f'*{p}'] * 9)}]\n".encode() for p, n in itertools.pairwise("abcdefghi")
)
"""The classic "billion laughs": 9 levels of 9 aliases, 10⁹ strings from ~420 bytes."""

JUNK_VALUES: list[Any] = [
    "text",
    "",
    "nan",
    "1e999",
    True,
    None,
    [],
    {},
    [1, [2, [3, [4]]]],
    {"x": {"y": {"z": [None]}}},
    0,
    -1,
    -0.0,
    1e-300,
    1e308,
    -1e308,
    10**30,
    -(10**30),
    2**63,
    math.nan,
    math.inf,
    -math.inf,
    1.5,
    7,
    [math.nan],
    {"mu0": math.inf},
    "2025-02-30",
]

TEXT_SNIPPETS: list[bytes] = [
    b"\xff\xfe",
    b"\xe9",
    b"\xc3",
    b"\x00",
    b"\x07",
    b"\t",
    b"\xef\xbb\xbf",
    b": :",
    b"- ",
    b"&x ",
    b"*x",
    b"*nope",
    b"!!python/object:os.system ",
    b"!!binary ",
    b"!!float ",
    b"!!int +",
    b"!!bool ",
    b"!!timestamp ",
    b"!!float ''",  # typed scalars PyYAML fails on with IndexError/KeyError/AttributeError
    b".nan",
    b"-.inf",
    b"<<: ",
    b"? ",
    b"---\n",
    b"[" * 200,
    b"{" * 5000,
    b"'",
    b'"\\x',
    b"%YAML 1.1\n",
    b"\n  ",
]


@functools.cache
def _shipped(path: Path) -> Any:
    return yaml.load(path.read_text(encoding="utf-8"), Loader=_Loader)


@functools.cache
def _shipped_bytes(path: Path) -> bytes:
    return path.read_bytes()


def _junk(rnd: random.Random) -> Any:
    """A fresh copy (mutations must never reach the shared list)."""
    return copy.deepcopy(rnd.choice(JUNK_VALUES))


def _paths(data: Any, prefix: tuple[Any, ...] = ()) -> list[tuple[Any, ...]]:
    """Every path into a parsed file (mapping keys and list indices), the root first."""
    out = [prefix]
    if isinstance(data, dict):
        for k, v in data.items():
            out += _paths(v, (*prefix, k))
    elif isinstance(data, list):
        for i, v in enumerate(data):
            out += _paths(v, (*prefix, i))
    return out


def _get(data: Any, path: tuple[Any, ...]) -> Any:
    for p in path:
        data = data[p]
    return data


@st.composite
def mutated_file(draw: st.DrawFn, files: list[Path]) -> bytes:
    """A shipped file after 0–3 structural mutations, dumped, then 0–2 byte-level mutations.

    The mutations draw from one hypothesis-controlled ``Random`` (derandomised with the run): the choices
    depend on the data drawn so far, which hypothesis's own strategies would have to re-validate each time.
    """
    rnd = draw(st.randoms(use_true_random=False))
    src = rnd.choice(files)
    data = copy.deepcopy(_shipped(src))
    for _ in range(rnd.randint(0, 3)):
        paths = _paths(data)
        path = rnd.choice(paths)
        op = rnd.choice(["replace", "delete", "rename", "add", "wrap", "scale"])
        if not path:
            if op == "replace":
                data = _junk(rnd)
            continue
        parent, key = _get(data, path[:-1]), path[-1]
        if op == "replace":
            parent[key] = _junk(rnd)
        elif op == "delete":
            del parent[key]
        elif op == "rename" and isinstance(parent, dict):
            parent[f"{key}x"] = parent.pop(key)
        elif op == "add" and isinstance(parent, dict):
            parent[rnd.choice(["extra", "v0_kmh", "mu0", "faults", "plant", 1, None])] = _junk(rnd)
        elif op == "wrap":
            parent[key] = [parent[key]]
        elif op == "scale" and isinstance(parent[key], int | float) and not isinstance(parent[key], bool):
            parent[key] = parent[key] * rnd.choice([-1, 0, 1e-9, 1e9, 1e300])
    try:
        text = yaml.dump(data, Dumper=_Dumper, sort_keys=False).encode()
    except (yaml.YAMLError, OverflowError, ValueError):
        text = _shipped_bytes(src)
    for _ in range(rnd.randint(0, 2)):
        op = rnd.choice(["insert", "truncate", "dup_line", "bomb", "recursive", "flip"])
        pos = rnd.randint(0, len(text))
        if op == "insert":
            text = text[:pos] + rnd.choice(TEXT_SNIPPETS) + text[pos:]
        elif op == "truncate":
            text = text[:pos]
        elif op == "dup_line":
            lines = text.splitlines(keepends=True)
            if lines:
                i = rnd.randint(0, len(lines) - 1)
                lines.insert(rnd.randint(0, len(lines)), lines[i])
                text = b"".join(lines)
        elif op == "bomb":
            text = BOMB + text
        elif op == "recursive":
            text = b"loop: &r [*r]\n" + text
        elif op == "flip" and text:
            i = min(pos, len(text) - 1)
            text = text[:i] + bytes([text[i] ^ rnd.choice([0x80, 0x20, 0x01, 0xFF])]) + text[i + 1 :]
    return text


def _finite(value: Any) -> bool:
    if isinstance(value, float):
        return math.isfinite(value)
    if isinstance(value, dict):
        return all(_finite(v) for v in value.values())
    if isinstance(value, list | tuple):
        return all(_finite(v) for v in value)
    return True


def _case(name: str) -> Any:
    loader, files, n = LOADERS[name]
    return pytest.param(name, loader, files, n, id=name)


@pytest.fixture(scope="module")
def fuzz_dir(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return tmp_path_factory.mktemp("fuzz")


_counter = itertools.count()


@pytest.mark.parametrize(("name", "loader", "files", "n"), [_case(k) for k in LOADERS])
def test_loader_never_crashes(
    name: str, loader: Callable[[Path], Any], files: list[Path], n: int, fuzz_dir: Path
) -> None:
    outcomes = {"ok": 0, "config_error": 0}

    @settings(
        max_examples=n,
        derandomize=True,
        database=None,
        deadline=timedelta(seconds=3),
        suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large, HealthCheck.filter_too_much],
    )
    @given(text=mutated_file(files))
    def check(text: bytes) -> None:
        path = fuzz_dir / f"{name}-{next(_counter)}.yaml"  # unique: the paper tables' loader caches by path
        path.write_bytes(text)
        try:
            result = loader(path)
        except ConfigError as exc:
            message = str(exc)
            assert message.startswith(str(path)), message  # names the file
            assert message.count(": ") >= 2, message  # and a field (or position) and the rule
            outcomes["config_error"] += 1
        else:
            dumped = result.model_dump() if isinstance(result, BaseModel) else result
            assert _finite(dumped), f"accepted a NaN/inf: {dumped}"
            outcomes["ok"] += 1
        finally:
            path.unlink()

    check()
    assert sum(outcomes.values()) >= n
    # the mutations are not all rejected (nor all accepted): the fuzz reaches the validators and past them
    assert outcomes["config_error"] > n // 4
    assert outcomes["ok"] > 0 or name == "paper_tables"


def test_fuzz_total_is_at_least_5000() -> None:
    assert sum(n for _, _, n in LOADERS.values()) >= 5000
