"""Options every subcommand spells the same way, and the one default-backend rule.

One flag per concept: ``--rig`` is the rig (a rig folder or a rig file) everywhere (``--config``, its old
name in some commands, is kept as a hidden alias); ``--backend``, ``--interface``, ``--channel``,
``--clock``, ``--scenario`` mean the same in ``run``, ``check`` and ``calibrate``.

The default backend of ``run``, ``check`` and ``calibrate`` is the simulated plant, unless the environment
variable ``RIGCTL_BACKEND`` says ``can`` (set it on the rig PC) or ``--backend can`` is given: nothing talks
to a real bus without being asked to, and the rig PC does not have to say so on every command.
"""

from __future__ import annotations

import argparse
import os
from pathlib import Path
from typing import TYPE_CHECKING

from rigctl.base.errors import ConfigError

if TYPE_CHECKING:
    from rigctl.sim.scenario import Scenario

ENV_BACKEND = "RIGCTL_BACKEND"
BACKENDS = ("sim", "can")


def add_rig_option(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--rig",
        type=Path,
        default=None,
        metavar="DIR|FILE",
        help="your rig folder (rig.yaml, calibration.yaml, manoeuvres/; see `rigctl init`) or a rig file "
        "(default: $RIGCTL_RIG, else the shipped configs/rig.yaml)",
    )
    p.add_argument("--config", dest="rig", type=Path, default=None, help=argparse.SUPPRESS)


def default_backend() -> str:
    """``$RIGCTL_BACKEND`` (sim or can), else sim."""
    env = os.environ.get(ENV_BACKEND, "").strip()
    if not env:
        return "sim"
    if env not in BACKENDS:
        raise ConfigError(f"{ENV_BACKEND}={env!r}: expected one of {', '.join(BACKENDS)}")
    return env


def backend_of(args: argparse.Namespace) -> str:
    return str(args.backend) if args.backend else default_backend()


def add_backend_options(p: argparse.ArgumentParser, *, scenario: bool = True) -> None:
    p.add_argument(
        "--backend",
        choices=BACKENDS,
        default=None,
        help="sim: the simulated plant on an in-process bus; can: the rig's bus "
        f"(default: ${ENV_BACKEND}, else sim)",
    )
    p.add_argument(
        "--interface",
        default=None,
        help="python-can interface for --backend can (default: the rig config's can.interface, socketcan)",
    )
    p.add_argument(
        "--channel", default=None, help="channel for --backend can (default: the rig config's, can0)"
    )
    p.add_argument(
        "--clock",
        choices=("lockstep", "realtime"),
        default="realtime",
        help="sim only: lockstep = simulated time, as fast as the CPU allows; realtime = wall clock (default)",
    )
    if scenario:
        p.add_argument(
            "--scenario",
            default=None,
            metavar="NAME|FILE",
            help="sim only: plant scenario by name (dry, wet, fault-estop...) or file (default dry)",
        )


def check_backend_args(args: argparse.Namespace, backend: str) -> None:
    """Combinations that make no sense, as input errors (exit 2) naming the flag."""
    if backend == "can" and getattr(args, "scenario", None) is not None:
        raise ConfigError("--scenario is for the simulated plant only (--backend sim)")
    if backend == "can" and args.clock == "lockstep":
        raise ConfigError("--clock lockstep needs the simulated plant (--backend sim)")


def load_scenario_arg(text: str | None) -> tuple[Scenario, Path]:
    """The ``--scenario`` value (name or path; None = dry) as a validated Scenario, and its path."""
    from rigctl.base.paths import resolve_scenario, shipped_scenarios_dir
    from rigctl.sim.scenario import load_scenario

    path = resolve_scenario(text) if text is not None else shipped_scenarios_dir() / "dry.yaml"
    return load_scenario(path), path
