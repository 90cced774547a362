"""Where rigctl's data files live: the shipped defaults, and the user's own rig folder over them.

Shipped data (the CAN contract ``drivers/rig.dbc`` and bring-up scripts, the default rig config and
calibration in ``configs/``, example manoeuvres in ``configs/manoeuvres/``, plant scenarios and the paper's
tables in ``sim/``) has one copy in the repository, at the top level where the layout documents it. The data
root holding those three folders is, first found:

1. ``$RIGCTL_ROOT`` (an explicit override, e.g. a checkout used from another install);
2. ``rigctl/data/`` inside the installed package: a wheel carries copies there (``setup.py``'s ``build_py``
   puts them in at build time), so a non-editable install finds them from any working directory;
3. the source checkout the package was imported from (an editable install, or ``PYTHONPATH=src``).

A rig folder (made by ``rigctl init DIR``) holds the user's ``rig.yaml``, ``calibration.yaml``,
``manoeuvres/`` and optionally ``scenarios/``; given with ``--rig DIR`` (or ``--rig DIR/rig.yaml``) or the
environment variable ``RIGCTL_RIG``, it wins over the shipped defaults. The shipped defaults are read-only:
``rigctl calibrate`` writes to a rig folder, never into the package or the checkout's tracked files.

Manoeuvres and scenarios are named by a path, or by a bare name looked up in the rig folder first, then in
the shipped examples (``paper-100kmh-12t`` = ``configs/manoeuvres/paper-100kmh-12t.yaml``).
"""

from __future__ import annotations

import os
from pathlib import Path

from rigctl.base.errors import ConfigError

ENV_ROOT = "RIGCTL_ROOT"
ENV_RIG = "RIGCTL_RIG"
RIG_FILE = "rig.yaml"
CALIBRATION_FILE = "calibration.yaml"
MANOEUVRES = "manoeuvres"
SCENARIOS = "scenarios"

_PACKAGE = Path(__file__).resolve().parent.parent
_PACKAGED_DATA = _PACKAGE / "data"
_rig_override: Path | None = None


def _is_data_root(p: Path) -> bool:
    return (p / "configs").is_dir() and (p / "drivers").is_dir() and (p / "sim").is_dir()


def data_root() -> Path:
    """The folder holding the shipped ``configs/``, ``drivers/`` and ``sim/`` (see the module doc)."""
    env = os.environ.get(ENV_ROOT)
    if env:
        return Path(env)
    if _is_data_root(_PACKAGED_DATA):
        return _PACKAGED_DATA
    for parent in _PACKAGE.parents:
        if _is_data_root(parent) and (parent / "pyproject.toml").is_file():
            return parent
    # Not found: name the place a wheel would have them, so the error says what is missing where.
    return _PACKAGED_DATA


def project_root() -> Path:
    """The data root (kept under its old name: the checkout root in a source tree)."""
    return data_root()


def configs_dir() -> Path:
    return data_root() / "configs"


def default_rig_config() -> Path:
    """The shipped rig configuration (``configs/rig.yaml``)."""
    return configs_dir() / RIG_FILE


def default_calibration() -> Path:
    """The shipped calibration (``configs/calibration.yaml``): nominal scaling, read-only."""
    return configs_dir() / CALIBRATION_FILE


def dbc_path() -> Path:
    return data_root() / "drivers" / "rig.dbc"


def drivers_dir() -> Path:
    """The CAN contract and the bus bring-up scripts (``setup-can0.sh``, ``setup-vcan0.sh``)."""
    return data_root() / "drivers"


def bringup_script(name: str = "setup-can0.sh") -> Path:
    return drivers_dir() / name


def sim_dir() -> Path:
    return data_root() / "sim"


def shipped_manoeuvres_dir() -> Path:
    return configs_dir() / MANOEUVRES


def shipped_scenarios_dir() -> Path:
    return sim_dir() / SCENARIOS


def set_rig(path: str | Path | None) -> None:
    """Use ``path`` (a rig folder, or a rig file whose folder is the rig folder) for this process; None
    falls back to ``$RIGCTL_RIG``, then the shipped defaults. The CLI calls it for ``--rig``."""
    global _rig_override
    _rig_override = Path(path) if path is not None else None


def rig_path() -> Path | None:
    """What the user named as the rig (``--rig`` or ``$RIGCTL_RIG``), a folder or a file; None = shipped."""
    if _rig_override is not None:
        return _rig_override
    env = os.environ.get(ENV_RIG)
    return Path(env) if env else None


def rig_dir() -> Path | None:
    """The user's rig folder, or None when the shipped defaults are in use."""
    p = rig_path()
    if p is None:
        return None
    return p if p.is_dir() or p.suffix not in (".yaml", ".yml") else p.parent


def rig_config_file(path: str | Path | None = None) -> Path:
    """The rig configuration to load: ``path`` (file or rig folder), else the user's rig, else shipped."""
    p = Path(path) if path is not None else rig_path()
    if p is None:
        return default_rig_config()
    if not p.exists() and p.suffix not in (".yaml", ".yml"):
        raise ConfigError(f"{p}: no such rig folder (make one with `rigctl init {p}`)")
    if p.is_dir():
        f = p / RIG_FILE
        if not f.is_file():
            raise ConfigError(
                f"{f}: file not found (a rig folder holds {RIG_FILE}, {CALIBRATION_FILE} and {MANOEUVRES}/; "
                f"make one with `rigctl init {p}`)"
            )
        return f
    return p


def is_shipped(path: Path) -> bool:
    """Whether ``path`` is one of the shipped (read-only) data files."""
    try:
        path.resolve().relative_to(data_root().resolve())
    except ValueError:
        return False
    return True


def logs_dir() -> Path:
    """Default output of runs: the rig folder's ``logs/``; in a checkout its (untracked) ``logs/``;
    otherwise ``./logs`` in the working directory."""
    d = rig_dir()
    if d is not None:
        return d / "logs"
    root = data_root()
    if root != _PACKAGED_DATA and (root / "logs").is_dir():
        return root / "logs"
    return Path.cwd() / "logs"


def _search_dirs(kind: str) -> list[Path]:
    shipped = shipped_manoeuvres_dir() if kind == MANOEUVRES else shipped_scenarios_dir()
    d = rig_dir()
    return ([d / kind] if d is not None else []) + [shipped]


def available(kind: str) -> list[str]:
    """Names of the manoeuvres or scenarios that resolve by name (rig folder's first)."""
    names: list[str] = []
    for d in _search_dirs(kind):
        if d.is_dir():
            names.extend(p.stem for p in sorted(d.glob("*.yaml")) if p.stem not in names)
    return names


def resolve_named(kind: str, text: str | Path) -> Path:
    """A manoeuvre (``kind="manoeuvres"``) or scenario (``"scenarios"``) by path or bare name.

    An existing path wins; a bare name (no folder part) is looked up as ``NAME`` or ``NAME.yaml`` in the rig
    folder's ``kind/``, then in the shipped ones. Otherwise a ConfigError lists the names that do resolve.
    """
    p = Path(text)
    if p.exists() or p.parent != Path("."):
        return p
    for d in _search_dirs(kind):
        for candidate in (d / p.name, d / f"{p.name}.yaml"):
            if candidate.is_file():
                return candidate
    what = "manoeuvre" if kind == MANOEUVRES else "scenario"
    raise ConfigError(
        f"{text}: no such {what} file or name (names: {', '.join(available(kind)) or 'none'}; "
        f"searched {', '.join(str(d) for d in _search_dirs(kind))})"
    )


def resolve_manoeuvre(text: str | Path) -> Path:
    return resolve_named(MANOEUVRES, text)


def resolve_scenario(text: str | Path) -> Path:
    return resolve_named(SCENARIOS, text)
