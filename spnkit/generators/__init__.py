"""Structure generators: pure functions ``generate(inputs, options, rng) -> outputs``.

Each is registered as a plugin (see :mod:`spnkit.builtins`) and used from configs
as ``generator = {kind = "<name>", ...}``; they can also be called directly.
"""

from .common import BuildContext, InputGroup, distinct_partitions, make_sum, random_partition
from .dense import DENSE_OPTIONS, generate_dense
from .explicit import EXPLICIT_OPTIONS, generate_explicit
from .naive_bayes import NAIVE_BAYES_OPTIONS, generate_naive_bayes
from .ratspn import RATSPN_OPTIONS, generate_ratspn

__all__ = [
    "DENSE_OPTIONS",
    "EXPLICIT_OPTIONS",
    "NAIVE_BAYES_OPTIONS",
    "RATSPN_OPTIONS",
    "BuildContext",
    "InputGroup",
    "distinct_partitions",
    "generate_dense",
    "generate_explicit",
    "generate_naive_bayes",
    "generate_ratspn",
    "make_sum",
    "random_partition",
]
