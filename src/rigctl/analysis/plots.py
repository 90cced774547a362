"""PNG plots of one or more runs (matplotlib, Agg backend: no display needed on the rig PC or in CI).

One figure per quantity; with several runs the curves are overlaid with the run's file name as label, which
is what ``rigctl compare --plots`` needs and costs ``rigctl report --plots`` nothing.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np

from rigctl.runlog.reader import Run

PLOT_FILES = ("speeds.png", "creepage.png", "pressure.png", "force.png", "creep_force.png")
WHEELS_PER_WHEELSET = 2
"""``/rig/state`` ``adhesion_force_n`` is the whole wheelset's (both wheels); ``/sim/truth``
``creep_force_n`` is per wheel (the model's unit)."""


def creep_force_series(run: Run) -> list[tuple[str, np.ndarray, np.ndarray]]:
    """(label, creepage, creep force per wheel) of the estimate (brake phase) and of the truth.

    Why per wheel on both: the estimator's force is the wheelset's, the plant's truth a wheel's; drawn as
    they come the estimate looks twice the truth. Both are put on the model's per-wheel footing here."""
    out: list[tuple[str, np.ndarray, np.ndarray]] = []
    st, tr = run.state, run.truth
    if "creepage" in st and "adhesion_force_n" in st:
        braking = np.asarray(st.get("phase", np.array([]))) == "brake"
        sel = braking if braking.any() else np.ones(len(st["creepage"]), dtype=bool)
        force = np.asarray(st["adhesion_force_n"], dtype=float)[sel] / WHEELS_PER_WHEELSET
        out.append(("estimated (brake phase)", np.asarray(st["creepage"], dtype=float)[sel], force))
    if "creepage" in tr and "creep_force_n" in tr:
        out.append(
            ("truth", np.asarray(tr["creepage"], dtype=float), np.asarray(tr["creep_force_n"], dtype=float))
        )
    return out


def _t(run: Run) -> np.ndarray:
    cols = run.state
    if "t_s" in cols:
        return np.asarray(cols["t_s"], dtype=float)
    return (np.asarray(cols["log_time_ns"]) - run.start_ns) * 1e-9


def write_plots(runs: Sequence[Run], out_dir: Path) -> list[Path]:
    """Write the five standard plots of ``runs`` into ``out_dir``; return the files written."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    out_dir.mkdir(parents=True, exist_ok=True)
    many = len(runs) > 1
    written: list[Path] = []

    def series(ax: object, run: Run, x: np.ndarray, field: str, label: str, style: str = "-") -> None:
        if field in run.state:
            name = f"{run.path.stem}: {label}" if many else label
            ax.plot(x, run.state[field], style, label=name, linewidth=1)  # type: ignore[attr-defined]

    specs: list[tuple[str, str, list[tuple[str, str, str]]]] = [
        (
            "speeds.png",
            "speed (m/s)",
            [("roller_speed_mps", "roller", "-"), ("wheel_speed_mps", "wheel", "--")],
        ),
        ("creepage.png", "creepage (–)", [("creepage", "creepage", "-")]),
        (
            "pressure.png",
            "pressure (bar)",
            [("pressure_cmd_bar", "command", "--"), ("pressure_bar", "measured", "-")],
        ),
        (
            "force.png",
            "force (N)",
            [("brake_force_n", "brake force", "-"), ("adhesion_force_n", "adhesion force", "--")],
        ),
    ]
    for filename, ylabel, fields in specs:
        fig, ax = plt.subplots(figsize=(8, 4.5))
        for run in runs:
            t = _t(run)
            for field, label, style in fields:
                series(ax, run, t, field, label, style)
        ax.set_xlabel("run time (s)")
        ax.set_ylabel(ylabel)
        ax.grid(True, alpha=0.3)
        if ax.lines:
            ax.legend(fontsize="small")
        fig.tight_layout()
        path = out_dir / filename
        fig.savefig(path, dpi=110)
        plt.close(fig)
        written.append(path)

    fig, ax = plt.subplots(figsize=(6, 4.5))
    for run in runs:
        for label, creep, force in creep_force_series(run):
            truth = label == "truth"
            ax.plot(
                creep,
                force,
                "," if truth else ".",
                markersize=2,
                alpha=0.5 if truth else 1.0,
                label=f"{run.path.stem}: {label}" if many else label,
            )
    ax.set_xscale("symlog", linthresh=1e-3)
    ax.set_xlabel("creepage (–)")
    ax.set_ylabel("creep force per wheel (N)")
    ax.grid(True, alpha=0.3)
    if ax.lines:
        ax.legend(fontsize="small")
    fig.tight_layout()
    path = out_dir / "creep_force.png"
    fig.savefig(path, dpi=110)
    plt.close(fig)
    written.append(path)
    return written
