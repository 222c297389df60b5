"""The authors' configuration and reported numbers (Pronobis & Rao), one source of truth.

:data:`PAPER_PARAMS` are the :class:`~spnkit_dgsm.model.DGSM` parameters of the
authors' training: per-class view networks trained on their class's samples only,
hard EM with sums upward and max downward, the unweighted downward choice, 20
pseudo-counts on every edge that are never reset, no smoothing, full batch, stop
when the mean training log-likelihood changes by at most 0.05, no soft-EM
refinement, no rotation augmentation, MPE completion; classification is argmax_y log P(x | y) + log P(y) with the training
class shares as P(y). ``DGSM.paper()`` builds that model.

:data:`PAPER_RESULTS` are the numbers the paper reports (percent for rates, AUC as a
fraction); the report shows them in its "paper" column on the matching rows.
"""

from __future__ import annotations

from types import MappingProxyType
from typing import Any

__all__ = ["PAPER_PARAMS", "PAPER_RESULTS", "paper_params"]

#: the authors' training settings as DGSM constructor parameters
PAPER_PARAMS: MappingProxyType = MappingProxyType({
    "architecture": "dense",
    "shared_views": False,
    "upward": "sum",
    "weighted": False,
    "initial_count": 20.0,
    "accumulate_counts": True,
    "smoothing": 0.0,
    "smoothing_decay": 0.0,
    "max_iter": 300,
    "tol": 0.05,
    "refine_iter": 0,
    "class_prior": "train",
    # parameters added after the paper: the values that keep the authors' training
    "objective": "generative",
    "augment_shifts": (),
    "augment_mirror": False,
    "invariant": False,
    "completion": "max",
})

#: what the paper reports: (mean, std over folds or None), rates in percent, AUC in [0, 1]
PAPER_RESULTS: MappingProxyType = MappingProxyType({
    "dgsm_classification": (92.7, 6.2),
    "svm_classification": (85.9, 5.4),
    "dgsm_novelty_auc": (0.81, None),
    "ocsvm_novelty_auc": (0.76, None),
    "dgsm_completion": (77.14, 1.0),
    "dcgan_completion": (75.84, 1.5),
})


def paper_params(**overrides: Any) -> dict[str, Any]:
    """A fresh dict of :data:`PAPER_PARAMS`, with ``overrides`` applied (e.g. ``seed``)."""
    return {**PAPER_PARAMS, **overrides}
