"""Boundary checks of DGSM parameters and model files (called from :mod:`spnkit_dgsm.model`)."""

from __future__ import annotations

import math
from typing import Any

from spnkit.errors import ModelFileError

__all__ = ["COMPLETION_MODES", "check_completion", "check_loaded"]

#: how ``complete`` fills missing cells: max-product MPE ("max"/"mpe"), sums upward and max
#: downward ("sum"/"marginal_map"), or the per-cell argmax of the posterior ("marginals")
COMPLETION_MODES = ("max", "mpe", "sum", "marginal_map", "marginals")


def check_completion(value: Any) -> str:
    """``completion`` must be one of :data:`COMPLETION_MODES` (checked at construction/fit)."""
    if value not in COMPLETION_MODES:
        raise ValueError(f"completion: expected one of {', '.join(map(repr, COMPLETION_MODES))}, "
                         f"got {value!r}")
    return value


def check_loaded(model: Any, path: Any) -> None:
    """The metadata of a loaded DGSM must describe its network, else ModelFileError.

    Checks: ``classes`` distinct non-empty strings; ``class_var`` a variable of the
    network with exactly one state per class; ``class_prior`` one finite
    non-negative number per class; ``completion`` a known mode.
    """
    net, classes = model.network_, model.classes_
    if not classes or not all(isinstance(c, str) and c for c in classes) \
            or len(set(classes)) != len(classes):
        raise ModelFileError(f"{path}: DGSM metadata 'classes' must be distinct non-empty "
                             f"names, got {classes!r}")
    cv = model.class_var_
    if not 0 <= cv < net.num_vars:
        raise ModelFileError(f"{path}: DGSM metadata class_var = {cv}, but the network has "
                             f"{net.num_vars} variables (0..{net.num_vars - 1})")
    states = int(net.num_states[cv])
    if states != len(classes):
        raise ModelFileError(f"{path}: DGSM metadata lists {len(classes)} classes "
                             f"{classes}, but the network's class variable {cv} has "
                             f"{states} states")
    prior = [float(p) for p in model.class_prior_]
    if len(prior) != len(classes) or not all(math.isfinite(p) and p >= 0 for p in prior):
        raise ModelFileError(f"{path}: DGSM metadata class_prior must be {len(classes)} "
                             f"finite numbers >= 0, got {prior}")
    try:
        check_completion(model.completion)
    except ValueError as exc:
        raise ModelFileError(f"{path}: DGSM metadata params: {exc}") from None
