"""spnkit: fast, general Sum-Product Networks (structure DSL, numba kernels, learning)."""

from .errors import ConfigError, InvalidStructureError, ModelFileError, PluginError, SpnkitError
from .structure import (
    Bernoulli,
    Categorical,
    Gaussian,
    Indicator,
    Leaf,
    Node,
    Product,
    Sum,
    ValidityReport,
    topological_order,
    validate,
)
from .hookspecs import hookimpl
from .tasks import Task

__version__ = "0.1.0"

__all__ = [
    "Bernoulli",
    "Categorical",
    "ConfigError",
    "Gaussian",
    "Indicator",
    "InvalidStructureError",
    "Leaf",
    "ModelFileError",
    "Node",
    "PluginError",
    "Product",
    "SpnkitError",
    "Task",
    "Sum",
    "ValidityReport",
    "hookimpl",
    "topological_order",
    "validate",
]
