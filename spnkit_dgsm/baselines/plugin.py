"""Built-in DGSM baselines, registered through the same hooks a third-party plugin uses.

Entry point ``dgsm_baselines`` (group ``spnkit``). Also carries the DGSM hookspecs
(``spnkit_hookspecs``) so spnkit's plugin manager knows the DGSM hooks.
"""

from __future__ import annotations

from spnkit.hookspecs import hookimpl

from .. import hookspecs as spnkit_hookspecs
from .completion import KNNCompletion, ModeCompletion
from .registry import CompletionBaseline

__all__ = ["spnkit_dgsm_register_completion_baselines", "spnkit_hookspecs"]


@hookimpl
def spnkit_dgsm_register_completion_baselines(register) -> None:
    """Register the per-cell mode and the KNN-imputation completion baselines."""
    register(
        "mode",
        CompletionBaseline(
            ModeCompletion,
            ("polar", "cartesian"),
            "per-cell most frequent training value (no hyper-parameters)",
        ),
    )
    register(
        "knn",
        CompletionBaseline(
            KNNCompletion,
            ("polar", "cartesian"),
            "KNNImputer on one-hot cells, k=10, distance-weighted (fixed), donors: training grids",
        ),
    )
