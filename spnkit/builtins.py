"""spnkit's built-in plugin (entry point ``builtins`` in group ``spnkit``).

Registers the built-in leaf kinds, generators, partitions and tasks through the
same hooks a third-party plugin uses.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from .options import Choice, Float, Int, IntList
from .generators import (
    DENSE_OPTIONS,
    EXPLICIT_OPTIONS,
    NAIVE_BAYES_OPTIONS,
    RATSPN_OPTIONS,
    generate_dense,
    generate_explicit,
    generate_naive_bayes,
    generate_ratspn,
)
from .hookspecs import hookimpl
from .structure.nodes import Bernoulli, Categorical, Gaussian, Indicator
from .tasks import CompleteTask, LogLikelihoodTask, SampleTask

# -- leaf kinds -------------------------------------------------------------------


def indicator_inputs(var: int, options: dict[str, Any], rng: np.random.Generator) -> list:
    """One indicator per state of the variable."""
    k = options["states"]
    return [Indicator(var, s, k) for s in range(k)]


def categorical_inputs(var: int, options: dict[str, Any], rng: np.random.Generator) -> list:
    """``components`` categorical leaves (Dirichlet(1) random or uniform probabilities)."""
    k = options["states"]
    out = []
    for _ in range(options["components"]):
        p = rng.dirichlet(np.ones(k)) if options["init"] == "random" else np.full(k, 1.0 / k)
        out.append(Categorical(var, p))
    return out


def bernoulli_inputs(var: int, options: dict[str, Any], rng: np.random.Generator) -> list:
    """``components`` Bernoulli leaves with p uniform in [0.1, 0.9] (or 0.5)."""
    n = options["components"]
    ps = rng.uniform(0.1, 0.9, n) if options["init"] == "random" else np.full(n, 0.5)
    return [Bernoulli(var, float(p)) for p in ps]


def gaussian_inputs(var: int, options: dict[str, Any], rng: np.random.Generator) -> list:
    """``components`` Gaussians with means ``mean + std * N(0, 1)`` draws (sorted)."""
    n = options["components"]
    if options["init"] == "random":
        means = np.sort(options["mean"] + options["std"] * rng.standard_normal(n))
    else:
        means = np.full(n, options["mean"])
    return [Gaussian(var, float(m), options["std"]) for m in means]


_INIT = Choice(("random", "uniform"), default="random",
               doc="leaf parameters drawn at random or set to the uniform/default value")


@hookimpl
def spnkit_register_leaf_kinds(register):
    register("indicator", Indicator, inputs=indicator_inputs,
             options={"states": Int(min=1, doc="number of states")},
             num_states=lambda o: o["states"],
             description="lambda[X = state], one per state (missing -> all 1)")
    register("categorical", Categorical, inputs=categorical_inputs,
             options={"states": Int(min=1, doc="number of states"),
                      "components": Int(default=1, min=1, doc="leaves per variable"),
                      "init": _INIT},
             num_states=lambda o: o["states"],
             description="categorical distribution over K states")
    register("bernoulli", Bernoulli, inputs=bernoulli_inputs,
             options={"components": Int(default=1, min=1, doc="leaves per variable"),
                      "init": _INIT},
             num_states=lambda o: 2, description="Bernoulli distribution over {0, 1}")
    register("gaussian", Gaussian, inputs=gaussian_inputs,
             options={"components": Int(default=2, min=1, doc="leaves per variable"),
                      "mean": Float(default=0.0, doc="centre of the initial means"),
                      "std": Float(default=1.0, min=1e-12, doc="initial standard deviation"),
                      "init": _INIT},
             num_states=lambda o: None, description="univariate normal distribution")


# -- generators -------------------------------------------------------------------


@hookimpl
def spnkit_register_generators(register):
    register("dense", generate_dense, options=DENSE_OPTIONS,
             description="LibSPN DenseSPNGenerator: random decompositions, mixtures, products")
    register("ratspn", generate_ratspn, options=RATSPN_OPTIONS,
             description="RAT-SPN: random binary region trees, repetitions, sums per region")
    register("naive_bayes", generate_naive_bayes, options=NAIVE_BAYES_OPTIONS,
             description="mixture of fully factorised components")
    register("explicit", generate_explicit, options=EXPLICIT_OPTIONS,
             description="hand-written nodes listed in the config")


# -- partitions -------------------------------------------------------------------


def partition_contiguous(n: int, options: dict[str, Any], rng: np.random.Generator):
    """Consecutive runs of inputs: ``parts`` balanced runs, or runs of ``size``."""
    parts, size = options["parts"], options["size"]
    if (parts is None) == (size is None):
        raise ValueError("give exactly one of parts or size")
    if parts is None:
        return [list(range(i, min(i + size, n))) for i in range(0, n, size)]
    if parts > n:
        raise ValueError(f"cannot split {n} inputs into {parts} non-empty parts")
    return [c.tolist() for c in np.array_split(np.arange(n), parts)]


def partition_strided(n: int, options: dict[str, Any], rng: np.random.Generator):
    """Input ``i`` goes to part ``i % parts`` (interleaved)."""
    parts = options["parts"]
    if parts > n:
        raise ValueError(f"cannot split {n} inputs into {parts} non-empty parts")
    return [list(range(p, n, parts)) for p in range(parts)]


def partition_random(n: int, options: dict[str, Any], rng: np.random.Generator):
    """A random balanced partition into ``parts`` (seeded)."""
    parts = options["parts"]
    if parts > n:
        raise ValueError(f"cannot split {n} inputs into {parts} non-empty parts")
    perm = rng.permutation(n)
    return [sorted(c.tolist()) for c in np.array_split(perm, parts)]


def partition_index_lists(n: int, options: dict[str, Any], rng: np.random.Generator):
    """Explicit lists of input positions."""
    return [list(g) for g in options["groups"]]


class _GroupList(IntList):
    """A list of lists of non-negative integers."""

    def describe(self) -> str:
        return "a list of lists of integers >= 0"

    def check(self, value, path):
        if not isinstance(value, (list, tuple)) or not value:
            raise self.fail(path, value)
        return [IntList(min=0).check(g, f"{path}[{i}]") for i, g in enumerate(value)]


@hookimpl
def spnkit_register_partitions(register):
    register("contiguous", partition_contiguous,
             options={"parts": Int(default=None, min=1, doc="number of parts"),
                      "size": Int(default=None, min=1, doc="inputs per part")},
             description="consecutive runs of inputs")
    register("strided", partition_strided, options={"parts": Int(min=1)},
             description="input i to part i % parts")
    register("random", partition_random, options={"parts": Int(min=1)},
             description="random balanced partition (seeded)")
    register("index_lists", partition_index_lists, options={"groups": _GroupList()},
             description="explicit lists of input positions")


# -- tasks ------------------------------------------------------------------------


@hookimpl
def spnkit_register_tasks(register):
    register(LogLikelihoodTask())
    register(CompleteTask())
    register(SampleTask())
