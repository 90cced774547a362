"""Whether a dataclass may be built by ``object.__new__`` and one slot store per field instead of its ``__init__``.

A frozen or plain dataclass's generated ``__init__`` costs about twice the slot stores (~1k instructions for a
reading of 15 fields, CPython 3.11), and the loop builds several every cycle. The hot-path builders (the drivers'
readings, the estimator's state, the bus health, the readings bundle) take the cheaper way only where the class is
a plain Python slots class; a compiled build's native class (mypyc) is not one and keeps its constructor. Each
builder's tests hold the two builds equal.
"""

from __future__ import annotations

import types
from collections.abc import Iterable
from dataclasses import fields


def plain_slots(cls: type, names: Iterable[str] | None = None) -> bool:
    """True where ``cls.__new__`` is ``object.__new__`` and each field of ``cls`` (or each of ``names``) is a slot
    (a member descriptor of the class)."""
    wanted = [f.name for f in fields(cls)] if names is None else list(names)
    return cls.__new__ is object.__new__ and all(
        type(vars(cls).get(n)) is types.MemberDescriptorType for n in wanted
    )
