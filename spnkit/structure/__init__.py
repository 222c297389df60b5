"""Structure IR (immutable nodes) and the passes that inspect it."""

from .nodes import (
    Bernoulli,
    Categorical,
    Gaussian,
    Indicator,
    Leaf,
    Node,
    Product,
    Sum,
    mask_to_scope,
    topological_order,
)
from .validity import ValidityReport, validate

__all__ = [
    "Bernoulli",
    "Categorical",
    "Gaussian",
    "Indicator",
    "Leaf",
    "Node",
    "Product",
    "Sum",
    "ValidityReport",
    "mask_to_scope",
    "topological_order",
    "validate",
]
