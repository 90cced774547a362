"""Command line: one module per subcommand (cantools style), each thin: parse, call, print.

A subcommand module defines ``add_parser(subparsers) -> None`` which registers its parser and sets
``func=run`` where ``run(args) -> int`` returns the exit code.
"""
