"""The house's stairs run one way: a part imports only from parts below it (docs/architecture.md, "Layers").

An AST scan of every module under ``src/rigctl`` (imports inside functions and under ``TYPE_CHECKING``
included: a lazy import is still a dependency). Fails naming the file, the line and the two parts.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

SRC = Path(__file__).resolve().parents[1] / "src" / "rigctl"

LAYERS: dict[str, int] = {
    # bottom: the base and the physics
    "base": 0,
    "model": 1,
    # the bus and the contract
    "can": 2,
    # beside each other, neither knows the other: the rig's devices, the simulated plant, the controllers
    "drivers": 3,
    "sim": 3,
    "antiskid": 3,
    # logs and what reads them
    "runlog": 4,
    "analysis": 5,
    # the assembled rig config (sections of the parts below, plus the loop's and the safety's)
    "config": 6,
    # the manager and its loop
    "control": 7,
    # campaigns above the loop: anti-skid programme, fault insertion, executors
    "campaign": 8,
    # the operator's side, and the test engineer's (rigctl.testing: the pytest plugin)
    "cli": 9,
    "testing": 9,
    "__main__": 10,
    "__init__": 10,
}
SIBLINGS_APART = {
    frozenset({"drivers", "sim"}),
    frozenset({"drivers", "antiskid"}),
    frozenset({"sim", "antiskid"}),
}


def _part(path: Path) -> str:
    rel = path.relative_to(SRC)
    return rel.parts[0] if len(rel.parts) > 1 else rel.stem


def _imports(path: Path) -> list[tuple[int, str]]:
    rel = path.relative_to(SRC)
    pkg = ["rigctl", *rel.parts[:-1]]
    if rel.name == "__init__.py":
        pass
    out: list[tuple[int, str]] = []
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
        if isinstance(node, ast.ImportFrom):
            if node.level:
                base = pkg[: len(pkg) - (node.level - 1)]
                mod = ".".join(base + ([node.module] if node.module else []))
            else:
                mod = node.module or ""
            out.append((node.lineno, mod))
        elif isinstance(node, ast.Import):
            out.extend((node.lineno, a.name) for a in node.names)
    return [(ln, m) for ln, m in out if m == "rigctl" or m.startswith("rigctl.")]


def _edges() -> list[tuple[str, int, str, str]]:
    edges = []
    for path in sorted(SRC.rglob("*.py")):
        src_part = _part(path)
        for line, mod in _imports(path):
            parts = mod.split(".")
            if len(parts) < 2:
                continue
            dst = parts[1]
            if dst != src_part:
                edges.append((str(path.relative_to(SRC)), line, src_part, dst))
    return edges


def test_every_part_has_a_layer() -> None:
    parts = {_part(p) for p in SRC.rglob("*.py")}
    assert parts <= set(LAYERS), (
        f"parts without a layer (add them to LAYERS and the docs): {parts - set(LAYERS)}"
    )


def test_imports_only_point_down() -> None:
    bad = []
    for file, line, src, dst in _edges():
        if dst not in LAYERS:
            bad.append(f"{file}:{line}: imports unknown part rigctl.{dst}")
        elif frozenset({src, dst}) in SIBLINGS_APART:
            bad.append(f"{file}:{line}: {src} imports its sibling {dst} (they meet only in control)")
        elif LAYERS[dst] >= LAYERS[src]:
            bad.append(f"{file}:{line}: {src} (layer {LAYERS[src]}) imports {dst} (layer {LAYERS[dst]})")
    assert not bad, "layer violations:\n" + "\n".join(bad)


def test_no_package_cycle() -> None:
    graph: dict[str, set[str]] = {}
    for _file, _line, src, dst in _edges():
        graph.setdefault(src, set()).add(dst)

    def reach(a: str, seen: set[str]) -> set[str]:
        for b in graph.get(a, ()):
            if b not in seen:
                seen.add(b)
                reach(b, seen)
        return seen

    cycles = sorted(a for a in graph if a in reach(a, set()))
    assert not cycles, f"parts on an import cycle: {cycles}"


@pytest.mark.parametrize(
    ("src", "dst", "ok"),
    [
        ("control", "antiskid", True),
        ("antiskid", "control", False),
        ("sim", "drivers", False),
        ("model", "base", True),
    ],
)
def test_the_rule_itself(src: str, dst: str, ok: bool) -> None:
    """The check would catch a violation (so the scan above cannot pass vacuously)."""
    allowed = frozenset({src, dst}) not in SIBLINGS_APART and LAYERS[dst] < LAYERS[src]
    assert allowed is ok
