"""The operator's live console (rich, on stderr) and the printed summary.

The loop only stores a reference to itself each cycle (``on_cycle``); rich's own refresh thread renders at a
few Hz from the latest state, so the console costs the control thread next to nothing.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, Any

from rich.console import Console, Group
from rich.live import Live
from rich.panel import Panel
from rich.progress_bar import ProgressBar
from rich.table import Table
from rich.text import Text

from rigctl.base.console import table_console
from rigctl.control.manoeuvre import Manoeuvre

if TYPE_CHECKING:
    from rigctl.control.loop import ControlLoop

_LEVEL_STYLE = {"info": "cyan", "warning": "yellow", "error": "bold red"}


class LiveConsole:
    def __init__(self, manoeuvre: Manoeuvre, console: Console | None = None) -> None:
        self.m = manoeuvre
        self.console = console or Console(stderr=True)
        self._loop: ControlLoop | None = None
        self._v_brake: float | None = None
        self._live = Live(
            get_renderable=self._render,
            console=self.console,
            refresh_per_second=8,
            transient=False,
            redirect_stdout=False,
            redirect_stderr=False,
        )
        self._printed_events = 0

    def on_cycle(self, loop: ControlLoop) -> None:
        self._loop = loop

    def __enter__(self) -> LiveConsole:
        self._live.__enter__()
        return self

    def __exit__(self, *exc: object) -> None:
        self._live.refresh()
        self._live.__exit__(None, None, None)
        self.console.line()  # the summary (stdout) starts on its own line

    def _render(self) -> Any:
        loop = self._loop
        if loop is None:
            return Text(f"rigctl run {self.m.name}: starting…", style="dim")
        st = loop.last_state
        phase = loop.seq.phase.value
        # warnings as they happen: print new events above the live panel
        while self._printed_events < len(loop.events):
            e = loop.events[self._printed_events]
            self._printed_events += 1
            self.console.print(
                Text(f"[{e.t_s:8.3f} s] {e.level:7s} {e.text}", style=_LEVEL_STYLE.get(e.level, ""))
            )
        t = Table.grid(padding=(0, 2))
        t.add_column(justify="right", style="bold")
        t.add_column()
        t.add_column(justify="right", style="bold")
        t.add_column()
        if st is None:
            return Text(f"phase {phase}")
        v_kmh = st.roller_speed_mps * math.sqrt(5.0) * 3.6
        t.add_row(
            "phase",
            Text(phase, style="bold magenta" if phase != "safe" else "bold red"),
            "t",
            f"{st.t_s:8.3f} s",
        )
        t.add_row(
            "roller",
            f"{st.roller_speed_mps:7.3f} m/s  ({v_kmh:5.1f} km/h full scale)",
            "wheel",
            f"{st.wheel_speed_mps:7.3f} m/s",
        )
        t.add_row("creepage", f"{st.creepage * 100:7.3f} %", "distance", f"{st.distance_m:7.2f} m")
        t.add_row(
            "pressure cmd", f"{st.pressure_cmd_bar:5.2f} bar", "measured", f"{st.pressure_bar:5.2f} bar"
        )
        t.add_row(
            "brake force", f"{st.brake_force_n:7.1f} N", "adhesion est.", f"{st.adhesion_force_n:7.1f} N"
        )
        parts: list[Any] = [t]
        if phase == "brake":
            if self._v_brake is None:
                self._v_brake = max(st.roller_speed_mps, 1e-6)
            frac = min(1.0, max(0.0, 1.0 - st.roller_speed_mps / self._v_brake))
            parts.append(Group(Text("toward stop"), ProgressBar(total=1.0, completed=frac, width=50)))
        elif phase in ("spinup", "settle") and loop.v0_mps > 0:
            frac = min(1.0, max(0.0, st.roller_speed_mps / loop.v0_mps))
            parts.append(Group(Text("spin-up"), ProgressBar(total=1.0, completed=frac, width=50)))
        if loop.cause:
            parts.append(Text(f"SAFE STATE: {loop.cause}", style="bold red"))
        return Panel(Group(*parts), title=f"rigctl run {self.m.name}", border_style="blue")


def print_summary(summary: dict[str, Any], console: Console | None = None) -> None:
    console = console or table_console()
    t = Table(title=f"summary: {summary.get('manoeuvre', '')}", show_header=False)
    t.add_column(style="bold")
    t.add_column(justify="right")
    for key in (
        "result",
        "cause",
        "t_stop_s",
        "s_stop_m",
        "v0_actual_kmh",
        "s_stop_norm_m",
        "mean_decel_mps2",
        "max_creepage",
        "wheel_lock_s",
        "overruns",
        "controller",
        "log",
    ):
        v = summary.get(key)
        if v is None and key in ("cause", "v0_actual_kmh", "s_stop_norm_m"):
            continue  # no fault, or a run that never braked: no row rather than a "None"
        txt = "—" if v is None else f"{v:.4g}" if isinstance(v, float) else str(v)
        t.add_row(key, txt)
    loop = summary.get("loop") or {}
    if loop and summary.get("clock") == "realtime":
        t.add_row(
            "late p50/p99/max",
            f"{loop['late_p50_s'] * 1e3:.2f} / {loop['late_p99_s'] * 1e3:.2f} / "
            f"{loop['late_max_s'] * 1e3:.2f} ms",
        )
    console.print(t)
