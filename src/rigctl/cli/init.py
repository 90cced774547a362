"""``rigctl init DIR``: write a rig folder to start from — the rig config, its calibration, the manoeuvres.

The files are copies of the shipped defaults (comments included), so every value's source stays documented.
Use the folder with ``--rig DIR`` on any command, or set ``RIGCTL_RIG=DIR`` (the rig PC's profile does).
``rigctl calibrate`` writes the rig's calibration into ``DIR/calibration.yaml``; runs log to ``DIR/logs/``.
A scenario of your own goes in ``DIR/scenarios/`` and is then found by name, like a manoeuvre.
"""

from __future__ import annotations

import argparse
import shutil
import sys
from pathlib import Path
from typing import Any

from rigctl.base.errors import ConfigError
from rigctl.base.outcome import EXIT_OK


def add_parser(subparsers: Any) -> None:
    p = subparsers.add_parser(
        "init", description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    p.add_argument(
        "dir", type=Path, metavar="DIR", help="the rig folder to create (may exist, but not its files)"
    )
    p.add_argument("--force", action="store_true", help="overwrite files that are already there")
    p.set_defaults(func=run)


def plan(dest: Path) -> list[tuple[Path, Path]]:
    """(shipped source, destination) of every file ``rigctl init`` writes."""
    from rigctl.base.paths import (
        CALIBRATION_FILE,
        MANOEUVRES,
        RIG_FILE,
        default_calibration,
        default_rig_config,
        shipped_manoeuvres_dir,
    )

    files = [(default_rig_config(), dest / RIG_FILE), (default_calibration(), dest / CALIBRATION_FILE)]
    files += [(m, dest / MANOEUVRES / m.name) for m in sorted(shipped_manoeuvres_dir().glob("*.yaml"))]
    return files


def run(args: argparse.Namespace) -> int:
    dest: Path = args.dir
    if dest.exists() and not dest.is_dir():
        raise ConfigError(f"{dest}: exists and is not a folder")
    files = plan(dest)
    there = [d for _, d in files if d.exists()]
    if there and not args.force:
        raise ConfigError(
            f"{there[0]}: already exists ({len(there)} of the files are there): nothing written; "
            "--force overwrites them"
        )
    for src, dst in files:
        dst.parent.mkdir(parents=True, exist_ok=True)
        shutil.copyfile(src, dst)
    (dest / "scenarios").mkdir(exist_ok=True)
    print(f"rigctl init: wrote {len(files)} files to {dest}", file=sys.stderr)
    print(f"  use it with --rig {dest}, or: export RIGCTL_RIG={dest.resolve()}", file=sys.stderr)
    return EXIT_OK
