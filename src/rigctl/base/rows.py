"""A compact store of per-cycle rows: a run's memory grows by ~140 bytes per cycle, not ~600.

Why: the loop keeps every cycle's ``/rig/state`` row for the run summary (and the fault campaign's analysis).
A tuple of 19 fields with its float objects costs ~600 B; a 1 kHz run of ten minutes held ~0.4 GB that way.
Here rows are appended as tuples (the cheapest thing a cycle can do) and every ``CHUNK`` rows packed into one
``array`` per column in a single pass in C-level loops: 8 bytes per number, 1 per flag, 1 per short string
(interned to a small code table: ``phase``). ``columns()`` gives the same lists the tuples would have given.
"""

from __future__ import annotations

from array import array
from collections.abc import Sequence
from typing import Any

CHUNK = 128
"""Rows held as tuples before they are packed: packing 128 rows takes ~0.1 ms, a cycle that does it stays well
inside a 1 ms period (a bigger chunk would make one late cycle a second)."""


class RowStore:
    """Rows of fixed ``fields``; a field's kind (float, bool, str) is taken from the first row packed."""

    def __init__(self, fields: Sequence[str]) -> None:
        self.fields = tuple(fields)
        self.rows: list[tuple[Any, ...]] = []
        """The rows not packed yet (append here: ``store.rows.append(row)``, then call ``maybe_pack``)."""
        self._cols: list[array[Any] | None] = [None] * len(self.fields)
        self._kinds: list[str] = []
        self._codes: list[dict[Any, int]] = [{} for _ in self.fields]
        self._packed = 0

    def __len__(self) -> int:
        return self._packed + len(self.rows)

    def append(self, row: tuple[Any, ...]) -> None:
        rows = self.rows
        rows.append(row)
        if len(rows) >= CHUNK:
            self.pack()

    def pack(self) -> None:
        """Move the pending tuples into the column arrays."""
        rows = self.rows
        if not rows:
            return
        if not self._kinds:
            self._kinds = [_kind(v) for v in rows[0]]
        for i, col in enumerate(zip(*rows, strict=True)):
            kind = self._kinds[i]
            arr = self._cols[i]
            try:
                if kind == "f":
                    packed: array[Any] = array("d", col)
                elif kind == "b":
                    packed = array("b", col)
                else:
                    raise TypeError
            except (TypeError, OverflowError):  # a value of another kind: this column keeps objects' codes
                kind = self._kinds[i] = "o"
                packed = self._encode(i, col)
                if arr is not None and arr.typecode != "l":
                    arr = self._cols[i] = self._recode(i, arr)
            if arr is None:
                self._cols[i] = packed
            else:
                arr.extend(packed)
        self._packed += len(rows)
        self.rows = []

    def _encode(self, i: int, col: Sequence[Any]) -> array[Any]:
        codes = self._codes[i]
        out = array("l")
        for v in col:
            c = codes.get(v)
            if c is None:
                c = codes[v] = len(codes)
            out.append(c)
        return out

    def _recode(self, i: int, arr: array[Any]) -> array[Any]:
        """An already packed numeric or flag column, as codes (a column that turned out to hold objects)."""
        values = [bool(v) for v in arr] if arr.typecode == "b" else list(arr)
        return self._encode(i, values)

    def columns(self) -> dict[str, list[Any]]:
        """Every field as a list of its values, in row order."""
        self.pack()
        out: dict[str, list[Any]] = {}
        for i, name in enumerate(self.fields):
            arr = self._cols[i]
            if arr is None:
                out[name] = []
            elif arr.typecode == "d":
                out[name] = arr.tolist()
            elif arr.typecode == "b":
                out[name] = [bool(v) for v in arr]
            else:
                table = list(self._codes[i])
                out[name] = [table[c] for c in arr]
        return out

    def last(self) -> tuple[Any, ...] | None:
        """The most recent row, or None."""
        if self.rows:
            return self.rows[-1]
        if not self._packed:
            return None
        cols = self.columns()
        return tuple(cols[f][-1] for f in self.fields)


def _kind(value: object) -> str:
    if isinstance(value, bool):
        return "b"
    if isinstance(value, float | int):
        return "f"
    return "o"
