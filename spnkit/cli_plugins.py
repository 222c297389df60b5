"""CLI sub-commands about plugins and configs: ``plugins``, ``tasks``, ``build``, and the
commands plugins add through ``spnkit_register_cli_commands``.

:func:`add_plugin_commands` adds them to an :mod:`argparse` sub-parsers object; each
sub-parser gets ``func=<callable(args) -> int>`` as its default, which the main
``spnkit`` entry point calls.
"""

from __future__ import annotations

import argparse
import json
import sys
from typing import Any

from .plugins import Registry, get_registry, make_registry

__all__ = ["add_plugin_commands", "main"]


def _registry(args: argparse.Namespace, default: Registry | None) -> Registry:
    if default is not None:
        return default
    return make_registry()  # the rules builds use: clashes shown as they behave


def _cmd_plugins(args: argparse.Namespace, registry: Registry | None = None) -> int:
    import warnings

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        reg = _registry(args, registry)
        extra: dict[str, dict[str, list[str]]] = {}  # plugin -> plugin-defined hook -> names
        for hook in _adhoc_hooks(reg):
            try:
                got = reg.collect(hook)
            except Exception:  # noqa: BLE001, S112 - listing must not fail on a broken plugin
                continue
            for entry in got.values():
                extra.setdefault(entry.plugin, {}).setdefault(hook, []).append(entry.name)
    problems = reg.problems + collect_conflicts(reg)
    if getattr(args, "check", False):
        for p in problems:
            print(f"problem: {p}")
        print(f"{len(problems)} problem(s) with {len(reg.plugins)} plugin(s)" if problems
              else f"no problems ({len(reg.plugins)} plugins)")
        return 1 if problems else 0
    if args.json:
        data = [{"name": i.name, "module": i.module, "status": i.status, "error": i.error,
                 "registered": {**i.registered, **extra.get(i.name, {})}}
                for i in reg.plugins.values()]
        print(json.dumps(data, indent=2))
        return 0
    for info in reg.plugins.values():
        print(f"{info.name} ({info.module}): {info.status}")
        if info.error:
            print(f"    error: {info.error}")
        for cat, names in info.registered.items():
            print(f"    {cat.replace('_', ' ')}: {', '.join(names)}")
        for hook, names in extra.get(info.name, {}).items():
            print(f"    {hook}: {', '.join(sorted(names))}")
    for p in problems:
        if not p.startswith("plugin "):  # failures are shown with their plugin above
            print(f"conflict: {p}")
    return 0


def _adhoc_hooks(reg: Registry) -> list[str]:
    """Plugin-defined hooks without a declared category (categories are listed already)."""
    declared = {c.hook for c in reg.categories.values()}
    return [h for h in reg.plugin_hooks() if h not in declared]


def collect_conflicts(reg: Registry) -> list[str]:
    """Ambiguous names of the plugin-defined hooks without a category (one sentence each)."""
    import warnings

    out = []
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        for hook in _adhoc_hooks(reg):
            try:
                table = reg.collect(hook)
            except Exception as exc:  # noqa: BLE001 - listing must not fail
                out.append(f"{hook}: {exc}")
                continue
            out.extend(str(table.conflict_error(k)) for k in table.ambiguous)
    return out


def _cmd_tasks(args: argparse.Namespace, registry: Registry | None = None) -> int:
    reg = _registry(args, registry)
    rows = []
    for name in sorted(reg.tasks):
        t = reg.tasks[name]
        opts = {k: {"default": o.default, "expected": o.describe(), "doc": o.doc}
                for k, o in t.options.items()}
        rows.append({"name": name, "plugin": reg.task_plugins[name],
                     "description": t.description, "options": opts})
    if args.json:
        print(json.dumps(rows, indent=2, default=str))
        return 0
    if not rows:
        print("no tasks registered")
    for r in rows:
        print(f"{r['name']} ({r['plugin']}): {r['description']}")
        for k, o in r["options"].items():
            print(f"    --{k}: {o['expected']} (default {o['default']!r}) {o['doc']}".rstrip())
    return 0


def _parse_set(items: list[str]) -> dict[str, Any]:
    import tomllib

    out: dict[str, Any] = {}
    for item in items or []:
        if "=" not in item:
            raise SystemExit(f"--set {item!r}: expected KEY=VALUE")
        key, text = item.split("=", 1)
        try:
            out[key] = tomllib.loads(f"v = {text}")["v"]
        except tomllib.TOMLDecodeError:
            out[key] = text
    return out


def _cmd_build(args: argparse.Namespace, registry: Registry | None = None) -> int:
    from .dsl import build
    from .errors import SpnkitError
    from .io import check_output_path

    try:
        for opt in ("dot", "save"):  # before building: a bad path must not cost a build
            if getattr(args, opt):
                check_output_path(getattr(args, opt), f"--{opt}")
        net = build(args.config, seed=args.seed, overrides=_parse_set(args.set),
                    registry=registry or get_registry())
    except SpnkitError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    counts = net.counts()
    info = {"name": net.spec.name, "seed": net.seed, "variables": net.num_variables,
            "class_var": net.class_var, "class_names": list(net.class_names), **counts}
    if args.json:
        print(json.dumps(info, indent=2))
    else:
        for k, v in info.items():
            print(f"{k}: {v}")
    if args.dot:
        from .export import write_dot

        write_dot(net.root, args.dot, max_nodes=None)
    if args.save:
        from . import compile as _compile

        _compile(net.root).save(args.save)
    return 0


def add_plugin_commands(subparsers: Any, registry: Registry | None = None) -> None:
    """Add ``plugins``, ``tasks``, ``build`` and every plugin-registered sub-command."""
    p = subparsers.add_parser("plugins", help="list plugins and what each registers")
    p.add_argument("--json", action="store_true", help="machine-readable output")
    p.add_argument("--check", action="store_true",
                   help="list problems only (failed plugins, name clashes); exit 1 if any")
    p.set_defaults(func=lambda a: _cmd_plugins(a, registry))
    p = subparsers.add_parser("tasks", help="list registered tasks and their options")
    p.add_argument("--json", action="store_true", help="machine-readable output")
    p.set_defaults(func=lambda a: _cmd_tasks(a, registry))
    p = subparsers.add_parser("build", help="build a structure config and print its counts")
    p.add_argument("config", help="a .toml, .yaml or .json structure config")
    p.add_argument("--seed", type=int, default=None, help="seed (default: the config's)")
    p.add_argument("--set", action="append", metavar="KEY=VALUE",
                   help='override a value by key path, e.g. blocks[0].generator.mixtures=3')
    p.add_argument("--dot", metavar="PATH", help="also write Graphviz DOT to PATH")
    p.add_argument("--save", metavar="PATH", help="also compile and save the model to PATH")
    p.add_argument("--json", action="store_true", help="machine-readable output")
    p.set_defaults(func=lambda a: _cmd_build(a, registry))
    import warnings

    from .errors import PluginError

    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            reg = registry or get_registry()
    except PluginError as exc:  # a conflict: keep the CLI usable so `plugins` can show it
        print(f"warning: plugin commands unavailable: {exc}", file=sys.stderr)
        return
    for cmd in reg.cli_commands.values():
        sub = subparsers.add_parser(cmd.name, help=f"{cmd.help} [plugin {cmd.plugin}]")
        cmd.configure(sub)
        sub.set_defaults(func=cmd.run)


def main(argv: list[str] | None = None, registry: Registry | None = None) -> int:
    """Run only these sub-commands (used when ``spnkit.cli`` is not available and in tests)."""
    parser = argparse.ArgumentParser(prog="spnkit")
    sub = parser.add_subparsers(dest="command", required=True)
    add_plugin_commands(sub, registry)
    args = parser.parse_args(argv)
    return int(args.func(args) or 0)
