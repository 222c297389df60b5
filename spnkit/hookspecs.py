"""Every hook spnkit calls on its plugins (pluggy hook specifications).

A plugin is a module or object registered under the entry-point group ``spnkit``
that implements some of these functions, marked with :data:`spnkit.hookimpl`::

    from spnkit import hookimpl

    @hookimpl
    def spnkit_register_generators(register):
        register("my_gen", my_generate, options={...}, description="...")

All registration hooks receive a ``register`` callback: the host owns the
registry, so it can reject a name registered twice (naming both plugins) and
record which plugin each entry came from. A hook returns nothing. A plugin that
raises inside any of its hooks is reported by name and none of its registrations
are kept; the other plugins are unaffected.

A plugin package may add hooks of its own: give the plugin module an attribute
``spnkit_hookspecs`` (a module or class holding functions marked with
:data:`hookspec`); spnkit adds them to the manager before ``check_pending()``.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import pluggy

PROJECT_NAME = "spnkit"

hookspec = pluggy.HookspecMarker(PROJECT_NAME)
hookimpl = pluggy.HookimplMarker(PROJECT_NAME)

Register = Callable[..., Any]


@hookspec
def spnkit_register_leaf_kinds(register: Register) -> None:
    """Register leaf kinds usable from configs as ``leaf = "<name>"``.

    Call ``register(name, leaf_class, inputs=None, options=None, description="")``:

    - ``leaf_class``: a :class:`spnkit.Leaf` subclass. Explicit nodes in configs
      (``{kind = "<name>", var = ..., **params}``) are built as
      ``leaf_class(var, **params)``.
    - ``inputs(var, options, rng) -> list[Leaf]``: the leaves that represent one
      variable as an *input group* to a generator (e.g. one indicator per state,
      or ``components`` distributions with random parameters). Optional when the
      leaf kind is used in explicit nodes only.
    - ``options``: ``{key: spnkit.options.Option}`` accepted in a variable
      declaration (``[variables.x] leaf = "<name>", <key> = ...``).
    - ``num_states(options) -> int | None`` may be given as a keyword too (the
      number of discrete values, ``None`` for real-valued variables).
    """


@hookspec
def spnkit_register_generators(register: Register) -> None:
    """Register structure generators usable from configs as ``generator = {kind = "<name>"}``.

    Call ``register(name, generate, options=None, description="")`` where
    ``generate(inputs, options, rng) -> tuple[Node, ...]`` receives

    - ``inputs``: a list of :class:`spnkit.generators.InputGroup`, each a tuple of
      nodes over the same scope (the leaves of one variable, or the output nodes of
      one part of another block);
    - ``options``: the checked options dict (defaults filled in from ``options``);
    - ``rng``: a :class:`numpy.random.Generator` (the only source of randomness, so
      the same seed gives the same network);

    and returns the block's output nodes, all over the union of the input scopes.
    """


@hookspec
def spnkit_register_partitions(register: Register) -> None:
    """Register partition schemes usable from configs as ``partition = {kind = "<name>"}``.

    Call ``register(name, partition, options=None, description="")`` where
    ``partition(n, options, rng) -> list[list[int]]`` receives the number of
    inputs of the block (variables, or parts of another block, in config order) and
    returns disjoint, non-empty lists of input positions (``0 .. n-1``); the block's
    generator is run once per list.
    """


@hookspec
def spnkit_register_tasks(register: Register) -> None:
    """Register tasks: named queries or experiments over a trained model.

    Call ``register(task)`` with an instance of a :class:`spnkit.Task` subclass
    (``name``, ``description``, ``options`` and ``run(model, data, **options)``).
    ``spnkit tasks`` lists them; ``registry.tasks[name]`` retrieves one.
    """


@hookspec
def spnkit_register_cli_commands(register: Register) -> None:
    """Add sub-commands to the ``spnkit`` command line.

    Call ``register(name, configure, run, help="")``: ``configure(parser)`` adds
    arguments to the sub-command's :class:`argparse.ArgumentParser`; ``run(args)``
    executes it and returns an exit code (``int``, 0 for success).
    """
