"""Baselines DGSM is compared with: SVMs on geometric laser features, MLPs on the polar
grid, a per-class mixture of naive Bayes built with spnkit (:mod:`.nb_mixture`), a
one-class SVM for novelty (:mod:`.novelty`), and completion methods (per-cell mode, KNN
imputation, plugins such as the DCGAN in ``plugins/spnkit-dcgan``).

The report calls three functions, each returning JSON-serialisable rows:

- :func:`run_classification_baselines(train_ds, test_ds, seed, quick)`
- :func:`run_novelty_baselines(train_ds, test_known_ds, novel_ds, seed, quick)`
- :func:`run_completion_baselines(train_ds, test_ds, masks, seed, quick)`

and :func:`make_view_masks` gives the paper's 90-degree view masks for every method.
"""

from importlib import import_module

# Names are imported on first use: registering the baselines plugin (done whenever
# spnkit builds its plugin registry) must not pay for importing scikit-learn.
_EXPORTS = {
    "KNOWN_CLASSES": "classify",
    "NOVEL_CLASSES": "classify",
    "classification_rate": "classify",
    "dataset_features": "common",
    "polar_spectrum": "classify",
    "run_classification_baselines": "classify",
    "run_novelty_baselines": "novelty",
    "NBMixture": "nb_mixture",
    "KNNCompletion": "completion",
    "ModeCompletion": "completion",
    "apply_mask": "completion",
    "check_completion": "completion",
    "completion_accuracy": "completion",
    "make_edge_square_masks": "completion",
    "make_view_masks": "completion",
    "run_completion_baselines": "completion",
    "feature_names": "features",
    "geometric_features": "features",
    "CompletionBaseline": "registry",
    "completion_baselines": "registry",
}


def __getattr__(name: str):
    module = _EXPORTS.get(name)
    if module is None:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    return getattr(import_module(f"{__name__}.{module}"), name)


__all__ = [
    "KNOWN_CLASSES",
    "NOVEL_CLASSES",
    "CompletionBaseline",
    "KNNCompletion",
    "ModeCompletion",
    "NBMixture",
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
