"""The ``spnkit-dgsm`` command line.

Each area adds its subcommands through an ``add_commands(subparsers)`` function
listed in :data:`COMMAND_MODULES`; every subcommand sets ``func(args) -> int``.
"""

from __future__ import annotations

import argparse
import importlib
import sys

__all__ = ["COMMAND_MODULES", "build_parser", "main"]

#: modules with an ``add_commands(subparsers)`` function, in help order
COMMAND_MODULES = ["spnkit_dgsm.commands", "spnkit_dgsm.data.cli", "spnkit_dgsm.semantic_map.cli"]


def build_parser() -> argparse.ArgumentParser:
    """The argument parser with the subcommands of every area."""
    parser = argparse.ArgumentParser(
        prog="spnkit-dgsm",
        description="Deep Generative Spatial Models (DGSM) for mobile robots: data, "
                    "experiments and tasks.")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    for name in COMMAND_MODULES:
        importlib.import_module(name).add_commands(sub)
    return parser


def main(argv: list[str] | None = None) -> int:
    """Run the command line; returns the exit status (0 ok, 2 bad input)."""
    parser = build_parser()
    args = parser.parse_args(argv)
    if not getattr(args, "func", None):
        parser.print_help()
        return 1
    try:
        return int(args.func(args) or 0)
    except (ValueError, TypeError, FileNotFoundError, KeyError) as err:
        print(f"spnkit-dgsm {args.command}: error: {err}", file=sys.stderr)
        return 2


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
