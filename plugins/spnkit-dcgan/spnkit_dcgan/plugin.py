"""spnkit entry point ``dcgan``: registers the DCGAN completion baseline (if torch is there).

The hook is defined by spnkit_dgsm (``spnkit_dgsm.hookspecs``), which its built-in
baselines plugin adds to spnkit's plugin manager.
"""

from __future__ import annotations

from spnkit.hookspecs import hookimpl

from . import torch_available


def _factory(seed: int = 0, quick: bool = False, **options):
    """The paper's DCGAN; ``options`` are :class:`DCGANCompletion` keywords (e.g. width)."""
    from .model import DCGANCompletion

    return DCGANCompletion(seed=seed, quick=quick, **options)


@hookimpl
def spnkit_dgsm_register_completion_baselines(register) -> None:
    """Register ``dcgan`` (Cartesian grids, edge-square mask); nothing without torch."""
    if not torch_available():
        return
    from spnkit_dgsm.baselines.registry import CompletionBaseline

    register(
        "dcgan",
        CompletionBaseline(
            _factory,
            ("cartesian",),
            "DCGAN (D: 3 stride-2 convs 64/128/256 + dense; G mirrored) + inpainting by "
            "optimising z (L1 context + lambda x perceptual; lambda chosen on held-out "
            "training grids)",
            slow=True,
        ),
    )
