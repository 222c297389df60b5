"""spnkit-binomial: a Binomial leaf kind for spnkit (an example third-party plugin)."""

from .leaf import Binomial

__all__ = ["Binomial"]
__version__ = "0.1.0"
