"""The console that rigctl's tables print to.

Rich sizes a console to the terminal, and to 80 columns when stdout is a file or a pipe: a bench or report
table piped into a file or a CI log then comes out squeezed into columns of "de…" and "1.…", unreadable
exactly where it is kept. A console that is not a terminal is made wide instead (unless ``COLUMNS`` says
otherwise, which rich honours), so a piped table has one line per row.
"""

from __future__ import annotations

import os
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from rich.console import Console

PIPED_WIDTH = 220
"""Columns of a table printed to a file or a pipe: the widest table (the anti-skid bench's) fits."""


def table_console(*, stderr: bool = False) -> Console:
    """A rich console for tables: the terminal's width on a terminal, ``PIPED_WIDTH`` (or ``$COLUMNS``) elsewhere."""
    from rich.console import Console

    console = Console(stderr=stderr)
    if not console.is_terminal and not os.environ.get("COLUMNS"):
        console.width = PIPED_WIDTH
    return console
