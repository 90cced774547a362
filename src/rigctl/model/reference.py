"""The paper's tables as data: ``sim/reference/paper_tables.yaml``, loaded once, validated lightly.

Table values live only in that file; code and tests read them from here.
"""

from __future__ import annotations

from functools import lru_cache
from pathlib import Path
from typing import Any

from rigctl.base.errors import ConfigError
from rigctl.base.paths import sim_dir
from rigctl.base.yamlio import read_yaml

TABLE_KEYS = ("table1", "table2", "table3", "table4", "table5", "table6")


def reference_path() -> Path:
    return sim_dir() / "reference" / "paper_tables.yaml"


@lru_cache(maxsize=4)
def _load(path: str) -> dict[str, Any]:
    data = read_yaml(path)
    if not isinstance(data, dict):
        raise ConfigError(f"{path}: <root>: expected a mapping of tables")
    for key in TABLE_KEYS:
        table = data.get(key)
        if not isinstance(table, dict) or not isinstance(table.get("rows"), list):
            raise ConfigError(f"{path}: {key}: missing, or without a 'rows' list")
    return data


def load_reference(path: str | Path | None = None) -> dict[str, Any]:
    """All six tables (dicts as in the YAML). Rows with ``withheld: true`` carry no paper values."""
    return _load(str(path or reference_path()))


def is_withheld(row: dict[str, Any]) -> bool:
    return bool(row.get("withheld", False))
