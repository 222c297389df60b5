"""Tasks: named queries or experiments over a trained model, registered by plugins.

A task has a ``name``, a one-line ``description``, ``options`` (a dict of
:mod:`spnkit.options` options with defaults) and ``run(model, data, **options)``
returning a result (a dict of plain values/arrays is the convention). Calling the
task object checks the options first::

    result = registry.tasks["log_likelihood"](net, X)

The built-in tasks here work on anything with spnkit's compiled-network methods
(``log_likelihood(X)``, ``mpe(X)``, ``sample(n, seed=...)``).
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any, ClassVar

import numpy as np

from .options import Bool, Int, Option, check_options

__all__ = ["CompleteTask", "LogLikelihoodTask", "SampleTask", "Task"]


class Task:
    """Base class of tasks. Subclasses set ``name``, ``description``, ``options``, ``run``."""

    name: str = ""
    description: str = ""
    options: ClassVar[Mapping[str, Option]] = {}

    def check_options(self, **options: Any) -> dict[str, Any]:
        """Options with defaults filled in; a bad one raises ConfigError naming it."""
        return check_options(self.options, options, f"task {self.name}", ignore=())

    def run(self, model: Any, data: Any, **options: Any) -> Any:
        """Run the task on ``model`` with ``data``; ``options`` are already checked."""
        raise NotImplementedError

    def __call__(self, model: Any, data: Any = None, **options: Any) -> Any:
        return self.run(model, data, **self.check_options(**options))

    def __repr__(self) -> str:
        return f"{type(self).__name__}(name={self.name!r})"


class LogLikelihoodTask(Task):
    """Per-row log-likelihood of ``data`` (missing = -1 / NaN is marginalised)."""

    name = "log_likelihood"
    description = "log P(x) per row and its mean (missing values marginalised)"
    options: ClassVar[Mapping[str, Option]] = {"per_row": Bool(default=True, doc="include the per-row values")}

    def run(self, model: Any, data: Any, per_row: bool = True) -> dict[str, Any]:
        ll = np.asarray(model.log_likelihood(np.asarray(data)), dtype=np.float64)
        out: dict[str, Any] = {"mean": float(ll.mean()) if ll.size else float("nan"),
                               "n": int(ll.size)}
        if per_row:
            out["log_likelihood"] = ll
        return out


class CompleteTask(Task):
    """Fill missing values (-1 / NaN) by MPE given the observed ones."""

    name = "complete"
    description = "MPE completion of missing values given the observed ones"
    options: ClassVar[Mapping[str, Option]] = {}

    def run(self, model: Any, data: Any) -> dict[str, Any]:
        completed, value = model.mpe(np.asarray(data))
        return {"completed": completed, "log_value": np.asarray(value)}


class SampleTask(Task):
    """Draw samples from the model (ancestral sampling), reproducible from ``seed``."""

    name = "sample"
    description = "draw n samples (optionally conditioned on evidence given as data)"
    options: ClassVar[Mapping[str, Option]] = {"n": Int(default=10, min=1, doc="number of samples"),
               "seed": Int(default=0, min=0, doc="random seed")}

    def run(self, model: Any, data: Any, n: int = 10, seed: int = 0) -> dict[str, Any]:
        if data is None:
            return {"samples": model.sample(n, seed=seed)}
        return {"samples": model.sample(n, evidence=np.asarray(data), seed=seed)}
