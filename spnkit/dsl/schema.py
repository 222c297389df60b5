"""Compatibility shim: the option types moved to :mod:`spnkit.options` (import from there)."""

from ..options import *  # noqa: F403
from ..options import __all__  # noqa: F401
