"""spnkit-dcgan: DCGAN semantic inpainting as a DGSM completion baseline (needs torch)."""

from __future__ import annotations

__version__ = "0.1.0"

__all__ = ["DCGANCompletion", "torch_available"]


def torch_available() -> bool:
    """True when PyTorch can be imported."""
    try:
        import torch  # noqa: F401
    except ImportError:
        return False
    return True


def __getattr__(name: str):
    if name == "DCGANCompletion":
        from .model import DCGANCompletion

        return DCGANCompletion
    raise AttributeError(name)
