"""Run one of the run-log/analysis subcommands the way `rigctl` does, without importing every other
subcommand module (so these tests do not depend on the rest of the CLI being importable)."""

from __future__ import annotations

import argparse
import importlib
from collections.abc import Callable

import pytest


def run_subcommand(argv: list[str]) -> int:
    module = importlib.import_module(f"rigctl.cli.{argv[0]}")
    parser = argparse.ArgumentParser(prog="rigctl")
    module.add_parser(parser.add_subparsers(dest="command"))
    args = parser.parse_args(argv)
    return int(args.func(args))


@pytest.fixture
def cli() -> Callable[[list[str]], int]:
    return run_subcommand
