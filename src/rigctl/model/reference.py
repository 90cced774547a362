"""The paper's tables as data: ``sim/reference/paper_tables.yaml``, loaded once, validated against a schema.

Table values live only in that file; code and tests read them from here. The schema below holds every key
``rigctl.model.paper`` reads, with the type and range it needs, so an edited table fails at load with the
file, field and rule instead of a KeyError or a non-number in the middle of ``rigctl paper``; the loader
still returns the plain mapping (the builders index it as the YAML has it).
"""

from __future__ import annotations

from functools import lru_cache
from pathlib import Path
from typing import Annotated, Any, Literal

from pydantic import Field, model_validator

from rigctl.base.paths import sim_dir
from rigctl.base.yamlio import StrictModel, read_yaml, validate_data
from rigctl.model.friction import law_names

TABLE_KEYS = ("table1", "table2", "table3", "table4", "table5", "table6")

Pos = Annotated[float, Field(gt=0.0, le=1.0e5)]
"""Every tabulated quantity is a positive number of modest size (times, distances, torques, speeds, N)."""
Ratio = Annotated[float, Field(gt=0.0, le=1.0)]
Mass = Annotated[float, Field(gt=0.0, le=1000.0, description="rig-scale braked mass, kg")]
SpeedKmh = Annotated[float, Field(gt=0.0, le=400.0)]


def _law(name: str) -> str:
    if name not in law_names():
        raise ValueError(f"unknown friction law (valid: {', '.join(law_names())})")
    return name


class _Table(StrictModel):
    title: str
    note: str = ""
    columns: list[str] = Field(default_factory=list)


class _Table1Row(StrictModel):
    label: str
    omega0_deg_s: Pos
    omega1_radps: Pos
    t1_minus_ts_s: Pos
    ts_s: Pos
    ta_s: Pos


class _Table1(_Table):
    inertia_kgm2: Pos
    max_normal_force_n: Pos
    ramp_s: Pos
    rows: list[_Table1Row]


class _Table2Row(StrictModel):
    law: str
    torque_nm: Pos
    force_ratio: Ratio
    t_stop_s: Pos
    s_stop_m: Pos

    @model_validator(mode="after")
    def _known(self) -> _Table2Row:
        _law(self.law)
        return self


class _StopCase(StrictModel):
    t_stop_s: Pos
    s_stop_m: Pos


class _Table2Text(StrictModel):
    optimum_creepage_pct: dict[str, Pos] = Field(default_factory=dict)
    full_sliding_mu: dict[str, Ratio] = Field(default_factory=dict)
    sliding_case: dict[str, _StopCase] = Field(default_factory=dict)

    @model_validator(mode="after")
    def _known(self) -> _Table2Text:
        for name in self.optimum_creepage_pct:
            _law(name)
        return self


class _Table2(_Table):
    mass_kg: Mass
    v0_kmh: SpeedKmh
    mu0: Ratio
    rows: list[_Table2Row]
    text: _Table2Text = Field(default_factory=_Table2Text)


class _Table3Row(StrictModel):
    torque_nm: Pos
    v50: tuple[Pos, Pos] | None = None
    v100: tuple[Pos, Pos] | None = None
    v150: tuple[Pos, Pos] | None = None
    slides: list[Literal["v50", "v100", "v150"]] = Field(default_factory=list)


class _Table3(_Table):
    mass_kg: Mass
    law: str
    mu0: Ratio
    v0_kmh: list[Literal[50, 100, 150]]
    rows: list[_Table3Row]

    @model_validator(mode="after")
    def _known(self) -> _Table3:
        _law(self.law)
        return self


class _OptimumRow(StrictModel):
    withheld: bool = False
    creepage_pct: Pos | None = None
    creep_force_n: Pos | None = None
    force_ratio: Ratio | None = None

    @model_validator(mode="after")
    def _values_unless_withheld(self) -> _OptimumRow:
        if not self.withheld and None in (self.creepage_pct, self.creep_force_n, self.force_ratio):
            raise ValueError("a row that is not withheld needs creepage_pct, creep_force_n and force_ratio")
        return self


class _Table4Row(_OptimumRow):
    v0_kmh: SpeedKmh


class _Table4(_Table):
    mass_kg: Mass
    law: str
    mu0: Ratio
    rows: list[_Table4Row]

    @model_validator(mode="after")
    def _known(self) -> _Table4:
        _law(self.law)
        return self


class _Table5Row(_OptimumRow):
    mu0: Ratio


class _Table5(_Table):
    mass_kg: Mass
    law: str
    v0_kmh: SpeedKmh
    rows: list[_Table5Row]

    @model_validator(mode="after")
    def _known(self) -> _Table5:
        _law(self.law)
        return self


class _Table6Row(StrictModel):
    v0_mps: Annotated[float, Field(gt=0.0, le=50.0)]
    mass_kg: Mass
    withheld: bool = False
    torque_nm: Pos | None = None
    t_stop_s: Pos | None = None
    s_stop_m: Pos | None = None
    decel_mps2: Pos | None = None

    @model_validator(mode="after")
    def _values_unless_withheld(self) -> _Table6Row:
        if not self.withheld and None in (self.torque_nm, self.t_stop_s, self.s_stop_m, self.decel_mps2):
            raise ValueError("a row that is not withheld needs torque_nm, t_stop_s, s_stop_m and decel_mps2")
        return self


class _Table6(_Table):
    law: str
    mu0: Ratio
    rows: list[_Table6Row]

    @model_validator(mode="after")
    def _known(self) -> _Table6:
        _law(self.law)
        return self


class PaperTables(StrictModel):
    """Schema of ``paper_tables.yaml``: the six tables and the paper they come from."""

    source: str = ""
    table1: _Table1
    table2: _Table2
    table3: _Table3
    table4: _Table4
    table5: _Table5
    table6: _Table6


def reference_path() -> Path:
    return sim_dir() / "reference" / "paper_tables.yaml"


@lru_cache(maxsize=4)
def _load(path: str) -> dict[str, Any]:
    data = read_yaml(path)
    validate_data(PaperTables, data, path)
    assert isinstance(data, dict)  # validate_data accepts only a mapping
    return data


def load_reference(path: str | Path | None = None) -> dict[str, Any]:
    """All six tables (dicts as in the YAML). Rows with ``withheld: true`` carry no paper values."""
    return _load(str(path or reference_path()))


def is_withheld(row: dict[str, Any]) -> bool:
    return bool(row.get("withheld", False))
