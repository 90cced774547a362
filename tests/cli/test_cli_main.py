"""The subcommand table: explicit, lazy, one flag per concept, help on every command."""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
from pathlib import Path

import pytest

from rigctl.cli import main as cli_main
from rigctl.cli.main import BY_NAME, SUBCOMMANDS, Subcommand, build_parser, main

SRC = Path(__file__).resolve().parents[2] / "src"
HEAVY = ("numpy", "scipy", "cantools", "rerun", "matplotlib", "can", "pydantic", "mcap")


def _subparsers(parser: argparse.ArgumentParser) -> dict[str, argparse.ArgumentParser]:
    action = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
    return dict(action.choices)


def test_every_registered_command_builds_its_parser_with_help() -> None:
    parser = build_parser([], full=True)
    subs = _subparsers(parser)
    assert list(subs) == [c.name for c in SUBCOMMANDS]
    for cmd in SUBCOMMANDS:
        assert cmd.help and not cmd.help.startswith(("``", ":")), cmd.name  # plain text, not reST
        assert subs[cmd.name].get_default("func") is not None or cmd.name in ("bench", "model")


def _all_parsers(
    parser: argparse.ArgumentParser, path: str = "rigctl"
) -> list[tuple[str, argparse.ArgumentParser]]:
    out = [(path, parser)]
    for a in parser._actions:
        if isinstance(a, argparse._SubParsersAction):
            for name, sub in a.choices.items():
                out += _all_parsers(sub, f"{path} {name}")
    return out


def test_help_texts_are_plain_text_everywhere() -> None:
    for path, p in _all_parsers(build_parser([], full=True)):
        text = p.format_help()
        assert "``" not in text and ":class:" not in text and ":func:" not in text, path
        assert p.description or path.count(" ") > 1 or path == "rigctl bench", f"{path}: no description"


def test_every_cli_module_is_registered_or_used_by_a_registered_one() -> None:
    """A subcommand module that is neither in the table nor part of one that is, is a command nobody can
    call (helpers: main, common, console, plotting, and a command's own sub-modules such as bench_faults)."""
    cli = SRC / "rigctl" / "cli"
    registered = {c.module or c.name for c in SUBCOMMANDS}
    sources = "\n".join((cli / f"{m}.py").read_text() for m in registered | {"main"})
    for p in cli.glob("*.py"):
        if p.stem in registered or p.stem in ("__init__", "main"):
            continue
        assert f"rigctl.cli.{p.stem}" in sources, f"{p.name} is neither registered nor used"


def test_a_misspelt_module_is_an_error_not_a_missing_command(monkeypatch: pytest.MonkeyPatch) -> None:
    bad = (*SUBCOMMANDS, Subcommand("frobnicate", "no such module", module="frobnicat"))
    monkeypatch.setattr(cli_main, "SUBCOMMANDS", bad)
    monkeypatch.setattr(cli_main, "BY_NAME", {c.name: c for c in bad})
    with pytest.raises(ModuleNotFoundError, match="frobnicat"):
        build_parser(["frobnicate"])


def test_help_imports_no_heavy_package() -> None:
    code = (
        "import sys\n"
        "from rigctl.cli.main import main\n"
        "try:\n    main(['--help'])\nexcept SystemExit:\n    pass\n"
        f"print('LOADED', sorted(m for m in {HEAVY!r} if m in sys.modules))\n"
    )
    out = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, env={"PYTHONPATH": str(SRC)}, check=True
    ).stdout
    assert "LOADED []" in out, out
    assert all(c.name in out for c in SUBCOMMANDS)


def test_run_help_imports_only_what_run_needs() -> None:
    code = (
        "import sys\n"
        "from rigctl.cli.main import main\n"
        "try:\n    main(['run', '--help'])\nexcept SystemExit:\n    pass\n"
        "print('LOADED', sorted(m for m in ('scipy', 'rerun', 'matplotlib') if m in sys.modules))\n"
    )
    out = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, env={"PYTHONPATH": str(SRC)}, check=True
    ).stdout
    assert "LOADED []" in out, out


RIG_COMMANDS = [
    ["run", "paper-50kmh-12t"],
    ["sim"],
    ["check"],
    ["calibrate", "force"],
    ["calibrate", "valve"],
    ["monitor"],
    ["model", "brake", "--v0-kmh", "50", "--torque-nm", "10"],
    ["model", "optimum", "--v0-kmh", "50"],
    ["paper"],
]


@pytest.mark.parametrize("argv", RIG_COMMANDS, ids=lambda a: " ".join(a[:2]))
def test_rig_is_one_flag_everywhere_with_the_old_name_hidden(argv: list[str], tmp_path: Path) -> None:
    parser = build_parser(argv)
    assert parser.parse_args([*argv, "--rig", str(tmp_path)]).rig == tmp_path
    assert parser.parse_args([*argv, "--config", str(tmp_path)]).rig == tmp_path  # old name still works
    sub = _subparsers(parser)[argv[0]]
    if argv[0] in ("calibrate", "model"):
        sub = _subparsers(sub)[argv[1]]
    help_text = sub.format_help()
    assert "--rig" in help_text and "--config" not in help_text


@pytest.mark.parametrize("cmd", ["run", "check", "calibrate"])
def test_one_default_backend_rule(cmd: str, monkeypatch: pytest.MonkeyPatch) -> None:
    from rigctl.cli.common import backend_of

    argv = {"run": ["run", "m"], "check": ["check"], "calibrate": ["calibrate", "force"]}[cmd]
    args = build_parser(argv).parse_args(argv)
    monkeypatch.delenv("RIGCTL_BACKEND", raising=False)
    assert backend_of(args) == "sim"
    monkeypatch.setenv("RIGCTL_BACKEND", "can")
    assert backend_of(args) == "can"
    args = build_parser(argv).parse_args([*argv, "--backend", "sim"])
    assert backend_of(args) == "sim"


def test_bad_backend_environment_is_an_input_error(
    monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    monkeypatch.setenv("RIGCTL_BACKEND", "rig")
    assert main(["check", "--clock", "lockstep"]) == 2
    assert "RIGCTL_BACKEND" in capsys.readouterr().err


def test_no_command_prints_help_and_exits_2(capsys: pytest.CaptureFixture[str]) -> None:
    assert main([]) == 2
    assert "COMMAND" in capsys.readouterr().err


def test_version(capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit) as exc:
        main(["--version"])
    assert exc.value.code == 0
    assert "rigctl" in capsys.readouterr().out


def test_check_json_names_its_backend(
    capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.delenv("RIGCTL_BACKEND", raising=False)
    assert main(["check", "--clock", "lockstep", "--duration", "0.3", "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["backend"] == "sim"


def test_table_names_are_unique() -> None:
    assert len(BY_NAME) == len(SUBCOMMANDS)


@pytest.mark.parametrize(
    ("argv", "usage"),
    [
        (["report", "a.mcap", "b.mcap"], "usage: rigctl report"),
        (["run", "paper-50kmh-12t", "--bogus"], "usage: rigctl run"),
        (["--bogus"], "usage: rigctl [-h]"),
    ],
)
def test_a_stray_argument_is_reported_by_its_command(
    argv: list[str], usage: str, capsys: pytest.CaptureFixture[str]
) -> None:
    with pytest.raises(SystemExit) as exc:
        main(argv)
    assert exc.value.code == 2
    err = capsys.readouterr().err
    assert err.startswith(usage), err
    assert "unrecognized arguments: " + argv[-1] in err
