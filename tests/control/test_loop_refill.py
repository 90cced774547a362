"""The loop refills one object per stage value every cycle instead of building it (issue 10, session 12): a
field added to one of them and missed in the refill would silently keep the previous cycle's value. Each
refilled variable in ``control/loop.py`` must be assigned every field of its class."""

from __future__ import annotations

import ast
import dataclasses
from pathlib import Path

import pytest

from rigctl.control.loop import ControlOutput
from rigctl.control.phases import PhaseInputs
from rigctl.drivers.hardware import RigCommand

LOOP = Path(__file__).resolve().parents[2] / "src" / "rigctl" / "control" / "loop.py"


def _assigned(var: str) -> dict[str, set[str]]:
    """Per function of loop.py: the attributes of local ``var`` assigned in it (``var.x = …``, tuples too)."""
    out: dict[str, set[str]] = {}
    for fn in ast.walk(ast.parse(LOOP.read_text(encoding="utf-8"))):
        if not isinstance(fn, ast.FunctionDef):
            continue
        names: set[str] = set()
        for node in ast.walk(fn):
            if isinstance(node, ast.Assign):
                for target in node.targets:
                    elts = target.elts if isinstance(target, ast.Tuple) else [target]
                    for e in elts:
                        if (
                            isinstance(e, ast.Attribute)
                            and isinstance(e.value, ast.Name)
                            and e.value.id == var
                        ):
                            names.add(e.attr)
        if names:
            out[fn.name] = names
    return out


@pytest.mark.parametrize(("var", "cls"), [("inp", PhaseInputs), ("co", ControlOutput), ("rc", RigCommand)])
def test_every_refilled_stage_value_gets_every_field(var: str, cls: type) -> None:
    fields = {f.name for f in dataclasses.fields(cls)}
    per_function = _assigned(var)
    assert per_function, f"no refill of {var} found in loop.py"
    for fn, names in per_function.items():
        assert names == fields, f"loop.py {fn}: {var} ({cls.__name__}) refill misses {sorted(fields - names)}"
