"""Baselines DGSM is compared with: SVMs on geometric laser features, a modern classifier
on the polar grid, and completion methods (per-cell mode, KNN imputation, plugins such
as the DCGAN in ``plugins/spnkit-dcgan``).

The report calls three functions, each returning JSON-serialisable rows:

- :func:`run_classification_baselines(train_ds, test_ds, seed, quick)`
- :func:`run_novelty_baselines(train_ds, test_known_ds, novel_ds, seed, quick)`
- :func:`run_completion_baselines(train_ds, test_ds, masks, seed, quick)`

and :func:`make_view_masks` gives the paper's 90-degree view masks for every method.
"""

from .classify import (
    KNOWN_CLASSES,
    NOVEL_CLASSES,
    classification_rate,
    dataset_features,
    polar_spectrum,
    run_classification_baselines,
    run_novelty_baselines,
)
from .completion import (
    KNNCompletion,
    ModeCompletion,
    apply_mask,
    check_completion,
    completion_accuracy,
    make_edge_square_masks,
    make_view_masks,
    run_completion_baselines,
)
from .features import feature_names, geometric_features
from .registry import CompletionBaseline, completion_baselines

__all__ = [
    "KNOWN_CLASSES",
    "NOVEL_CLASSES",
    "CompletionBaseline",
    "KNNCompletion",
    "ModeCompletion",
    "apply_mask",
    "check_completion",
    "classification_rate",
    "completion_accuracy",
    "completion_baselines",
    "dataset_features",
    "feature_names",
    "geometric_features",
    "make_edge_square_masks",
    "make_view_masks",
    "polar_spectrum",
    "run_classification_baselines",
    "run_completion_baselines",
    "run_novelty_baselines",
]
