"""Presentation of bench results: the terminal tables (rich) and the PNG (matplotlib, Agg backend)."""

from __future__ import annotations

import math
from typing import Any

from rigctl.campaign.bench import LOCK_LIMIT_S, RATIO_AIM, RATIO_LIMIT, CellResult


def print_tables(results: list[CellResult], summary: dict[str, dict[str, Any]], plant: str) -> None:
    """One row per cell, ratio / lock time / peak creepage / valve travel per controller; then a summary."""
    from rich.table import Table

    from rigctl.base.console import table_console

    console = table_console()
    table = Table(title=f"anti-skid bench ({plant} plant, demand 8 bar)")
    for col in (
        "cell",
        "controller",
        "stop m",
        "ideal m",
        "ratio",
        "lock s",
        "ref",
        "util %",
        "release s",
        "dumps",
        "air l",
        "V0 %",
        "ξmax %",
        "Σ|Δp| bar",
    ):
        table.add_column(col, justify="left" if col in ("cell", "controller") else "right")
    last = None
    for r in results:
        style = "green" if r.passed else "red"
        table.add_row(
            r.cell if r.cell != last else "",
            r.controller,
            f"{r.s_stop_m:.2f}" if r.stopped else "—*",
            f"{r.ideal_s_m:.2f}",
            f"[{style}]{_fmt(r.ratio)}[/{style}]",
            f"{r.wheel_lock_s:.2f}",
            _fmt(r.reference_ratio) if math.isfinite(r.reference_ratio) else "",
            f"{r.adhesion_utilisation_pct:.1f}",
            f"{r.longest_release_s:.2f}",
            f"{r.dumps:.0f}",
            f"{r.free_air_l:.2f}",
            f"{100 * r.v0_error:+.2f}",
            f"{100 * r.max_creepage:.2f}",
            f"{r.pressure_travel_bar:.0f}",
            end_section=False,
        )
        last = r.cell
    console.print(table)
    st = Table(
        title=f"summary (pass: ratio ≤ {RATIO_LIMIT} or ≤ 1.05 × the reference, lock ≤ {LOCK_LIMIT_S} s, "
        "release ≤ 2.0 s, V0 ± 0.2 % in every cell; mean ratio ≤ 1.05)"
    )
    for col in (
        "controller",
        "cells",
        "max ratio",
        "mean ratio",
        "max lock s",
        "max release s",
        "mean util %",
        "passed",
        "verdict",
    ):
        st.add_column(col, justify="right")
    for n, s in summary.items():
        for label, g in [(n, s), *((f"  {n} {k}", v) for k, v in s.get("groups", {}).items())]:
            st.add_row(
                label,
                str(g["cells"]),
                _fmt(g["max_ratio"]),
                _fmt(g["mean_ratio"]),
                f"{g['max_wheel_lock_s']:.2f}",
                f"{g['max_release_s']:.2f}",
                _fmt1(g["mean_utilisation_pct"]),
                f"{g['cells_passed']}/{g['cells']}",
                "[green]PASS[/green]" if g["pass"] else "[red]FAIL[/red]",
            )
    console.print(st)
    console.print("* = did not stop within the bench's brake time (4 × the ideal stop time + 10 s): ratio ∞")


def _fmt(x: float | None) -> str:
    return "∞" if x is None or not math.isfinite(x) else f"{x:.3f}"


def _fmt1(x: float | None) -> str:
    return "—" if x is None or not math.isfinite(x) else f"{x:.1f}"


RATIO_PLOT_CAP = 10.0
"""Runs that did not stop are drawn at this ratio (top of the axis)."""


def plot_bench(results: list[CellResult], path: str) -> None:
    """Distance ratio (log scale) and wheel-lock time per cell, one marker series per controller."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    names = list(dict.fromkeys(r.controller for r in results))
    cells = list(dict.fromkeys(r.cell for r in results))
    x = {c: i for i, c in enumerate(cells)}
    fig, (ax1, ax3, ax2) = plt.subplots(3, 1, figsize=(max(10.0, 0.22 * len(cells) + 4), 11), sharex=True)
    for n in names:
        rs = [r for r in results if r.controller == n]
        ax1.plot(
            [x[r.cell] for r in rs], [min(r.ratio, RATIO_PLOT_CAP) for r in rs], "o", label=n, markersize=4
        )
        ax2.plot([x[r.cell] for r in rs], [r.wheel_lock_s for r in rs], "o", label=n, markersize=4)
        ax3.plot(
            [x[r.cell] for r in rs], [r.adhesion_utilisation_pct for r in rs], "o", label=n, markersize=4
        )
    ax1.axhline(RATIO_LIMIT, color="r", lw=0.8, ls="--", label=f"limit {RATIO_LIMIT}")
    ax1.axhline(RATIO_AIM, color="g", lw=0.8, ls=":", label=f"aim {RATIO_AIM}")
    ax1.set_yscale("log")
    ax1.set_ylabel(f"stop / ideal distance ({RATIO_PLOT_CAP:g} = no stop)")
    ax1.legend(fontsize=8, ncol=3)
    ax1.grid(True, which="both", alpha=0.3)
    ax3.set_ylabel("adhesion utilisation %")
    ax3.grid(True, alpha=0.3)
    n_matrix = sum(1 for c in cells if not any(r.cell == c and r.kind != "matrix" for r in results))
    for ax in (ax1, ax2, ax3):
        ax.axvline(n_matrix - 0.5, color="k", lw=0.8)
    if 0 < n_matrix < len(cells):
        ax1.text(n_matrix - 0.3, 0.95, "programme →", fontsize=8, transform=ax1.get_xaxis_transform())
    ax2.axhline(LOCK_LIMIT_S, color="r", lw=0.8, ls="--")
    ax2.set_yscale("symlog", linthresh=0.1)
    ax2.set_ylim(bottom=0.0)
    ax2.set_ylabel("wheel lock s")
    ax2.set_xticks(range(len(cells)))
    ax2.set_xticklabels(cells, rotation=90, fontsize=7)
    ax2.grid(True, alpha=0.3)
    fig.suptitle("anti-skid bench: today's matrix, then the EN 15595-style programme (demand 8 bar)")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
