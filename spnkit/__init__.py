"""spnkit: fast, general Sum-Product Networks (structure DSL, numba kernels, learning)."""

from ._numba_config import purge_stale_cache as purge_stale_numba_cache
from .compiled import CheckedData, CompiledSPN, compile
from .errors import (
    ConfigError,
    InvalidStructureError,
    ModelFileError,
    OutputPathError,
    PluginError,
    SpnkitError,
)
from .hookspecs import hookimpl
from .io import load, save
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
from .tasks import Task

__version__ = "0.1.0"

__all__ = [
    "Bernoulli",
    "Categorical",
    "CheckedData",
    "CompiledSPN",
    "ConfigError",
    "Gaussian",
    "Indicator",
    "InvalidStructureError",
    "Leaf",
    "ModelFileError",
    "Node",
    "OutputPathError",
    "PluginError",
    "Product",
    "SpnkitError",
    "Sum",
    "Task",
    "ValidityReport",
    "compile",
    "hookimpl",
    "load",
    "purge_stale_numba_cache",
    "save",
    "topological_order",
    "validate",
]
