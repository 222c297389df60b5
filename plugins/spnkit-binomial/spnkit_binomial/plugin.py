"""Entry point ``binomial`` (group ``spnkit``): registers the ``binomial`` leaf kind."""

from __future__ import annotations

import numpy as np

from spnkit import hookimpl
from spnkit.options import Choice, Int

from .leaf import Binomial


def binomial_inputs(var: int, options: dict, rng: np.random.Generator) -> list[Binomial]:
    """``components`` Binomial leaves with p spread over (0, 1) (random or evenly)."""
    k = options["components"]
    if options["init"] == "random":
        ps = np.sort(rng.uniform(0.05, 0.95, k))
    else:
        ps = (np.arange(k) + 0.5) / k
    return [Binomial(var, options["trials"], float(p)) for p in ps]


@hookimpl
def spnkit_register_leaf_kinds(register):
    register(
        "binomial",
        Binomial,
        inputs=binomial_inputs,
        options={
            "trials": Int(min=1, doc="number of trials n (states 0..n)"),
            "components": Int(default=2, min=1, doc="Binomial leaves per variable"),
            "init": Choice(("random", "even"), default="random",
                           doc="success probabilities drawn at random or spread evenly"),
        },
        num_states=lambda o: o["trials"] + 1,
        description="Binomial(trials, p) counts 0..trials",
    )
