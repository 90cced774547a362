"""The issue's acceptance against the paper's tables (values read from sim/reference, never typed here)."""

from __future__ import annotations

import pytest

from rigctl.model.paper import PaperTable, reproduce
from rigctl.model.reference import load_reference


@pytest.fixture(scope="module")
def tables() -> dict[int, PaperTable]:
    return {t.number: t for t in reproduce()}


def _cells(table: PaperTable, accepted_only: bool = True) -> list[tuple[str, str, float]]:
    out = []
    for r in table.rows:
        if accepted_only and r.acceptance is None:
            continue
        for c in r.cells:
            if c.err_pct is not None:
                out.append((r.label, c.name, c.err_pct))
    return out


def test_table1_reproduced(tables: dict[int, PaperTable]) -> None:
    for label, name, err in _cells(tables[1]):
        tol = 5.0 if name == "t1−ts" else 1.0  # t1−ts of v1 is 0.04 s printed to 2 decimals
        assert abs(err) <= tol, (label, name, err)


def test_table2_periard_and_constant_within_2_percent(tables: dict[int, PaperTable]) -> None:
    rows = {r.label: r for r in tables[2].rows}
    for law in ("periard", "constant"):
        for c in rows[law].cells:
            assert c.err_pct is not None and abs(c.err_pct) <= 2.0, (law, c.name, c.err_pct)


def test_table3_non_sliding_rows_within_3_percent(tables: dict[int, PaperTable]) -> None:
    checked = [x for x in _cells(tables[3]) if x[1] in ("t_stop", "s_stop")]
    assert len(checked) >= 2 * 20  # most of the 25 non-sliding rows (those the model also keeps rolling)
    for label, name, err in checked:
        assert abs(err) <= 3.0, (label, name, err)


def test_table3_sliding_thresholds_within_3_percent_of_the_bracket(tables: dict[int, PaperTable]) -> None:
    th = [r for r in tables[3].rows if r.label.startswith("sliding threshold")]
    assert len(th) == 3
    for r in th:
        (c,) = r.cells
        assert c.paper_range is not None
        assert c.err_pct is not None and abs(c.err_pct) <= 3.0, (r.label, c.model, c.paper_range)


def test_table3_rows_far_from_threshold_agree_on_sliding(tables: dict[int, PaperTable]) -> None:
    """Rows more than 3 % from the paper's bracket slide in the model exactly when they do in the paper."""
    ref = load_reference()["table3"]
    brackets = {r.label.split()[-2]: r.cells[0].paper_range for r in tables[3].rows if "threshold" in r.label}
    for row in ref["rows"]:
        for kmh in ref["v0_kmh"]:
            key = f"v{kmh}"
            if key not in row:
                continue
            lo, hi = brackets[str(kmh)]  # type: ignore[misc]
            c = row["torque_nm"]
            if lo * 0.97 < c < hi * 1.03:
                continue
            label = f"{c:g} Nm, {kmh} km/h"
            (mrow,) = [r for r in tables[3].rows if r.label == label]
            assert ("model slides" in mrow.note) == (key in row.get("slides", [])), label


def test_table4_within_5_percent(tables: dict[int, PaperTable]) -> None:
    cells = _cells(tables[4])
    assert len(cells) == 9
    for label, name, err in cells:
        assert abs(err) <= 5.0, (label, name, err)


def test_withheld_rows_are_predicted_not_compared(tables: dict[int, PaperTable]) -> None:
    withheld = [r for t in (tables[5], tables[6]) for r in t.rows if r.withheld]
    assert len(withheld) == 2 + 6
    for r in withheld:
        assert all(c.paper is None and c.err_pct is None for c in r.cells)
        assert all(c.model > 0 for c in r.cells)


def test_withheld_trends_follow_the_paper_text(tables: dict[int, PaperTable]) -> None:
    """Section 3.3: lower μ0 moves the optimum to lower creepage. Section 3.4: creep force ∝ load,
    optimum slightly towards higher creepage for higher loads."""
    t5 = [r for r in tables[5].rows]
    xi = [r.cells[0].model for r in t5]  # μ0 0.4, 0.2, 0.14
    assert xi[0] > xi[1] > xi[2]
    t6 = {r.label: r for r in tables[6].rows}
    cb96 = t6["12.42 m/s, 96 kg"].cells[0].model
    cb180 = t6["12.42 m/s, 180 kg"].cells[0].model
    assert cb180 / cb96 == pytest.approx(180 / 96, rel=0.05)
