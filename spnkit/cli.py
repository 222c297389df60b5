"""The ``spnkit`` command line.

``spnkit info MODEL`` prints counts (nodes, edges, parameters, depth, variables) and
validity; ``spnkit validate MODEL`` checks a model file and exits 0 when valid, 1
when the file holds an invalid or corrupt network. :func:`build_parser` builds the
argparse parser with sub-parsers, so other parts of spnkit (and plugins, through
:mod:`spnkit.cli_plugins`) add their sub-commands to the same parser; each
sub-parser sets ``func`` (``args -> exit code``).
"""

from __future__ import annotations

import argparse
import json
import sys
from typing import Any

__all__ = ["build_parser", "main"]


def _load(path: str):
    from .io import load

    return load(path)


def _info(net: Any) -> dict[str, Any]:
    rep = net.report
    kinds = {0: "unused", 1: "categorical", 2: "real"}
    n_cat = int((net.var_kinds == 1).sum())
    n_real = int((net.var_kinds == 2).sum())
    return {
        "num_vars": net.num_vars,
        "categorical_vars": n_cat,
        "real_vars": n_real,
        "num_nodes": net.num_nodes,
        "num_sums": net.num_sums,
        "num_products": net.num_products,
        "num_leaves": net.num_leaves,
        "num_edges": net.num_edges,
        "num_params": net.num_params,
        "num_weights": int(net.weights.size),
        "depth": net.depth,
        "leaf_types": sorted(net.leaf_types) + (["indicator"] if (net.kind == 0).any() else []),
        "valid": True,
        "selective": bool(rep.is_selective) if rep is not None and rep.is_selective else None,
        "deterministic_sums": rep.deterministic_sums if rep is not None else None,
        "metadata": net.metadata,
        "var_kind_names": kinds,
    }


def _cmd_info(args: argparse.Namespace) -> int:
    from .errors import ModelFileError

    try:
        net = _load(args.model)
    except (ModelFileError, FileNotFoundError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 1
    info = _info(net)
    info.pop("var_kind_names")
    if args.json:
        print(json.dumps(info, indent=2))
        return 0
    print(f"model:      {args.model}")
    print(f"variables:  {info['num_vars']} ({info['categorical_vars']} categorical, "
          f"{info['real_vars']} real)")
    print(f"nodes:      {info['num_nodes']} ({info['num_sums']} sums, "
          f"{info['num_products']} products, {info['num_leaves']} leaves)")
    print(f"edges:      {info['num_edges']}")
    print(f"parameters: {info['num_params']} ({info['num_weights']} sum weights)")
    print(f"depth:      {info['depth']}")
    print(f"leaf types: {', '.join(info['leaf_types'])}")
    sel = "yes" if info["selective"] else "not decided"
    print(f"valid:      yes (complete, decomposable, parameters in range); selective: {sel}")
    if info["metadata"]:
        print(f"metadata:   {json.dumps(info['metadata'])[:200]}")
    return 0


def _cmd_validate(args: argparse.Namespace) -> int:
    from .errors import ModelFileError

    try:
        net = _load(args.model)
    except FileNotFoundError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    except ModelFileError as exc:
        print(f"invalid: {exc}", file=sys.stderr)
        return 1
    print(f"valid: {args.model} ({net.num_nodes} nodes, {net.num_edges} edges, "
          f"{net.num_params} parameters)")
    return 0


def build_parser() -> argparse.ArgumentParser:
    """The ``spnkit`` parser: core sub-commands plus plugin-provided ones."""
    parser = argparse.ArgumentParser(
        prog="spnkit", description="Sum-Product Networks: inspect and check model files."
    )
    from . import __version__

    parser.add_argument("--version", action="version", version=f"spnkit {__version__}")
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    p = sub.add_parser("info", help="counts, depth and validity of a model file")
    p.add_argument("model", metavar="MODEL", help="a model file written by spnkit (.spn)")
    p.add_argument("--json", action="store_true", help="machine-readable output")
    p.set_defaults(func=_cmd_info)
    p = sub.add_parser("validate", help="check a model file (exit 0 = valid, 1 = invalid)")
    p.add_argument("model", metavar="MODEL", help="a model file written by spnkit (.spn)")
    p.set_defaults(func=_cmd_validate)
    try:
        from .cli_plugins import add_plugin_commands
    except ImportError:  # pragma: no cover - plugin CLI not available
        return parser
    add_plugin_commands(sub)
    return parser


def main(argv: list[str] | None = None) -> int:
    """Entry point of the ``spnkit`` console script."""
    from .errors import SpnkitError

    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return int(args.func(args) or 0)
    except (SpnkitError, OSError) as exc:  # expected errors: one line, no traceback
        print(f"spnkit {args.command}: error: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
