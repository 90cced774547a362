"""The loop's row store: the same columns as the tuples it was given, at ~8 bytes per number (issue 11:
a run's memory must not grow ~1 kB per cycle)."""

from __future__ import annotations

import random
import tracemalloc

from rigctl.base import rows as rows_mod
from rigctl.base.rows import RowStore
from rigctl.control.loop import STATE_FIELDS


def _row(i: int, rng: random.Random) -> tuple[object, ...]:
    values: list[object] = [rng.random() * 10 for _ in STATE_FIELDS]
    values[0] = i * 1e-3
    values[1] = ("spinup", "settle", "brake", "release")[i // 2500 % 4]
    values[STATE_FIELDS.index("antiskid_active")] = bool(i % 3)
    values[STATE_FIELDS.index("valid")] = i % 7 != 0
    return tuple(values)


def test_columns_are_the_rows_transposed() -> None:
    rng = random.Random(1)
    store = RowStore(STATE_FIELDS)
    rows = [_row(i, rng) for i in range(3 * rows_mod.CHUNK + 17)]
    for row in rows:
        store.append(row)
    assert len(store) == len(rows) and store.last() == rows[-1]
    cols = store.columns()
    assert list(cols) == list(STATE_FIELDS)
    for j, name in enumerate(STATE_FIELDS):
        assert cols[name] == [r[j] for r in rows], name
        assert [type(v) for v in cols[name]] == [type(r[j]) for r in rows], name


def test_a_column_that_changes_kind_keeps_its_values() -> None:
    store = RowStore(("a", "b"))
    rows = [(float(i), True) for i in range(rows_mod.CHUNK)] + [(None, "x"), (2.5, False)]
    for row in rows:
        store.append(row)
    cols = store.columns()
    assert cols["a"] == [r[0] for r in rows] and cols["b"] == [r[1] for r in rows]


def test_empty_store_has_empty_columns() -> None:
    assert RowStore(("a",)).columns() == {"a": []} and RowStore(("a",)).last() is None


def test_memory_per_cycle_is_a_fraction_of_the_tuples() -> None:
    rng = random.Random(2)
    rows = [_row(i, rng) for i in range(20 * rows_mod.CHUNK)]
    store = RowStore(STATE_FIELDS)
    tracemalloc.start()
    try:
        before, _ = tracemalloc.get_traced_memory()
        for row in rows:
            store.append(tuple(row))  # a fresh tuple, as the loop makes one per cycle
        after, _ = tracemalloc.get_traced_memory()
    finally:
        tracemalloc.stop()
    per_row = (after - before) / len(rows)
    # 17 numbers x 8 B + 2 flags (+ the phase code) and at most one chunk of tuples pending
    assert per_row <= 250, per_row  # measured ~150 B; the tuples with their floats were ~600 B
