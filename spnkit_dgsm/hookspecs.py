"""Hooks DGSM adds to spnkit's plugin system (pluggy hook specifications).

The built-in baselines plugin (:mod:`spnkit_dgsm.baselines.plugin`) exposes this module
as ``spnkit_hookspecs``, so spnkit's plugin manager adds these hooks before it
validates the other plugins. A third-party plugin implements them with
:data:`spnkit.hookspecs.hookimpl` (``from spnkit.hookspecs import hookimpl``)::

    from spnkit.hookspecs import hookimpl
    from spnkit_dgsm.baselines.registry import CompletionBaseline

    @hookimpl
    def spnkit_dgsm_register_completion_baselines(register):
        register("my_method", CompletionBaseline(MyCompleter, ("cartesian",), "..."))
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

from spnkit.hookspecs import hookspec

Register = Callable[[str, Any], None]


@hookspec
def spnkit_dgsm_register_completion_baselines(register: Register) -> None:
    """Register methods that fill masked cells of occupancy grids (compared with DGSM).

    Call ``register(name, baseline)`` where ``baseline`` is a
    :class:`spnkit_dgsm.baselines.registry.CompletionBaseline` (or any object with
    its attributes: ``factory``, ``representations``, ``description``, ``slow``),
    or just a factory callable (then it serves the polar grid only).

    ``factory(**params)`` (it receives ``seed=`` and ``quick=`` when it accepts them)
    returns an object with ``fit(train_grids) -> self`` and
    ``complete(grids_with_minus1) -> filled`` (see
    :mod:`spnkit_dgsm.baselines.completion`); ``representations`` lists the grids it
    works on, ``"polar"`` (N, 21, 56) and/or ``"cartesian"`` (N, 36, 36); the DGSM
    report runs it on each. A name registered by two plugins is an error naming both.
    """
