"""Registers the DGSM tasks with spnkit (entry point ``dgsm_tasks`` in group ``spnkit``).

Task names carry a ``dgsm.`` prefix (``dgsm.classify``, ``dgsm.novelty``,
``dgsm.generate``, ``dgsm.complete``, ``dgsm.baselines``) so they never clash with
spnkit's generic tasks; ``spnkit-dgsm task classify`` finds ``dgsm.classify``.
``data`` is a :class:`spnkit_dgsm.data.Dataset` or an (N, 21, 56) polar array.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any, ClassVar

import numpy as np

from spnkit import hookimpl
from spnkit.dsl.schema import Bool, Float, Int, Option
from spnkit.tasks import Task

from ..geometry import N_ANGLES
from . import queries

__all__ = ["TASKS"]


def _polar(data: Any) -> np.ndarray:
    if data is None:
        raise ValueError("this task needs data: a Dataset or an (N, 21, 56) polar array")
    return np.asarray(getattr(data, "polar", data))


class ClassifyTask(Task):
    name = "dgsm.classify"
    description = "class posterior P(y|x), its entropy and the predicted class per grid"

    def run(self, model: Any, data: Any) -> dict[str, Any]:
        out = queries.classify(model, _polar(data))
        labels = getattr(data, "label", None)
        if labels is not None:
            from ..metrics import classification_rate

            rate, recalls, _ = classification_rate(labels, out["label"], list(model.classes_))
            out["classification_rate"], out["per_class_recall"] = rate, recalls
        return out


class NoveltyTask(Task):
    name = "dgsm.novelty"
    description = "novelty score log P(x), a threshold from training data, ROC/AUC vs novel classes"
    options: ClassVar[Mapping[str, Option]] = {
        "quantile": Float(default=0.05, min=0.0, max=1.0,
                          doc="threshold = this quantile of the training log P(x)"),
    }

    def run(self, model: Any, data: Any, quantile: float = 0.05) -> dict[str, Any]:
        if hasattr(data, "known_mask") and data.novel_mask().any():
            known = data.subset(data.known_mask())
            novel = data.subset(data.novel_mask())
            return queries.novelty(model, known.polar, novel.polar, quantile=quantile)
        return queries.novelty(model, _polar(data), quantile=quantile)


class GenerateTask(Task):
    name = "dgsm.generate"
    description = "MPE grid per class (prototypes) and optional conditional samples"
    options: ClassVar[Mapping[str, Option]] = {
        "samples": Int(default=0, min=0, doc="conditional samples per class"),
        "seed": Int(default=0, min=0, doc="random seed for the samples"),
    }

    def run(self, model: Any, data: Any = None, samples: int = 0, seed: int = 0) -> dict[str, Any]:
        return queries.generate(model, samples=samples, seed=seed)


class CompleteTask(Task):
    name = "dgsm.complete"
    description = "MPE of a masked random 90-degree view given the rest; accuracy and uncertainty"
    options: ClassVar[Mapping[str, Option]] = {
        "seed": Int(default=0, min=0, doc="seed of the random masks"),
        "bins": Int(default=14, min=1, max=N_ANGLES, doc="masked consecutive angle bins"),
        "uncertainty": Bool(default=True, doc="marginal posterior of every filled cell"),
    }

    def run(self, model: Any, data: Any, seed: int = 0, bins: int = 14,
            uncertainty: bool = True) -> dict[str, Any]:
        return queries.complete(model, _polar(data), seed=seed, bins=bins, uncertainty=uncertainty)


class BaselinesTask(Task):
    name = "dgsm.baselines"
    description = "run the baseline models (SVM, one-class SVM, completion baselines) on a split"
    options: ClassVar[Mapping[str, Option]] = {
        "test_floor": Int(default=0, min=0, doc="floor held out for testing"),
        "seed": Int(default=0, min=0, doc="random seed"),
        "quick": Bool(default=False, doc="small hyper-parameter grids"),
    }

    def run(self, model: Any, data: Any, test_floor: int = 0, seed: int = 0,
            quick: bool = False) -> dict[str, Any]:
        from .. import baselines
        from ..baselines.completion import make_view_masks
        from ..experiment import floor_split

        if not hasattr(data, "floor"):
            raise ValueError("dgsm.baselines needs a Dataset (with floors), got an array")
        train, test, novel = floor_split(data, test_floor)
        if not len(train) or not len(test):
            raise ValueError(f"test_floor {test_floor}: no training or test places on that split")
        masks = make_view_masks(len(test), seed=seed)
        return {
            "classification": baselines.run_classification_baselines(train, test, seed=seed, quick=quick),
            "novelty": baselines.run_novelty_baselines(train, test, novel, seed=seed, quick=quick)
            if len(novel) else [],
            "completion": baselines.run_completion_baselines(train, test, masks, seed=seed, quick=quick),
        }


TASKS = (ClassifyTask, NoveltyTask, GenerateTask, CompleteTask, BaselinesTask)


@hookimpl
def spnkit_register_tasks(register) -> None:
    for cls in TASKS:
        register(cls())
