"""The ``spnkit-dgsm`` command line.

Each area adds its subcommands through an ``add_commands(subparsers)`` function
listed in :data:`COMMAND_MODULES`; every subcommand sets ``func(args) -> int``.
"""

from __future__ import annotations

import argparse
import importlib
import sys
from pathlib import Path

from spnkit.errors import SpnkitError

__all__ = ["COMMAND_MODULES", "build_parser", "check_outputs", "main"]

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
        check_outputs(args)
        return int(args.func(args) or 0)
    except (ValueError, TypeError, OSError, KeyError, SpnkitError) as err:
        print(f"spnkit-dgsm {args.command}: error: {err}", file=sys.stderr)
        return 2


def check_outputs(args: argparse.Namespace) -> None:
    """Check every output path of a command before it runs (writable, parent a directory).

    A subcommand declares its outputs with ``set_defaults(outputs={"out": "file",
    "map_out": "file"})`` (``"dir"`` for a directory); without a declaration an
    ``--out`` with a suffix is a file and one without is a directory.
    """
    from spnkit.io import check_output_dir, check_output_path

    outputs = getattr(args, "outputs", None)
    if outputs is None:
        out = getattr(args, "out", None)
        outputs = {} if out is None else {"out": "file" if Path(out).suffix else "dir"}
    for attr, kind in outputs.items():
        value = getattr(args, attr, None)
        if value is None:
            continue
        flag = "--" + attr.replace("_", "-")
        if kind == "dir":
            check_output_dir(value, flag)
        else:
            check_output_path(value, flag)


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
